"""A sampled controller with force limits: closed_loop(..., sample_time=h, force_limit=F).

Independent checks: a per-sample loop written here (the commands clipped
at the samples, the plant stepped over each sample by `scipy.signal.lsim`
with the held command and ag linear, a Kalman filter updated by hand with
the clipped command), and the loop without limits (a limit far above the
peak command gives `SampledLoop`'s response exactly).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.signal as sig
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import modalctl as mc
# an internal tested on purpose: the Kalman filter's gain on its modes, to
# write the filter's update by hand
from modalctl.loop.estimators import gain_matrix

H = 0.004
TAU = 0.01


@pytest.fixture(scope="module")
def ctrl(six):
    return mc.mimsc(six, 2, 1e5, 1e5, 0.1)


@pytest.fixture(scope="module")
def kf(six, ctrl):
    S = mc.sensors(six, ["a[2]", "a[5]"], 1e-5)
    return mc.kalman_filter(ctrl, S, S0=0.0159, process_noise=1e-3)


@pytest.fixture(scope="module")
def motion():
    return mc.band_limited_white_noise(0.0159, 10.0, 1.0, H, seed=3)


def rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


def step(A, B, x, u0, u1):
    """x after one sample: the input linear from u0 to u1 (scipy's own integrator)."""
    sys = sig.StateSpace(A, B, np.eye(A.shape[0]), np.zeros((A.shape[0], B.shape[1])))
    _, _, xs = sig.lsim(sys, np.vstack([u0, u1]), [0.0, H], X0=x)
    return xs[-1]


def actuated(six):
    """[z; v; xa] with first-order actuators by hand: inputs [u_cmd; ag]."""
    P = mc.plant(six)
    n, m = six.n, six.m
    A, B = np.asarray(P.A), np.asarray(P.B)
    Aa = np.block([[A, B[:, :m]], [np.zeros((m, 2 * n)), -np.eye(m) / TAU]])
    Ba = np.vstack([np.hstack([np.zeros((2 * n, m)), B[:, m:]]),
                    np.hstack([np.eye(m) / TAU, np.zeros((m, 1))])])
    return Aa, Ba


def test_full_state_with_actuators_equals_a_loop_by_hand(six, ctrl, motion):
    n, m = six.n, six.m
    t, ag = motion.time[:101], motion.acceleration[:101]     # 0.4 s: lsim is slow
    F = 3e4
    loop = mc.closed_loop(six, ctrl, sample_time=H, force_limit=F,
                          actuator=mc.first_order_actuator(TAU))
    r = mc.simulate(loop, mc.GroundMotion(H, ag))
    A, B = actuated(six)
    x = np.zeros(2 * n + m)
    Z, U, Ucmd = [], [], []
    K = np.asarray(ctrl.K)
    for k in range(t.size):
        cmd = -K @ x[:2 * n]
        Z.append(x[n - 1]), U.append(x[2 * n:]), Ucmd.append(cmd)
        if k + 1 < t.size:
            held = np.clip(cmd, -F, F)
            x = step(A, B, x, np.append(held, ag[k]), np.append(held, ag[k + 1]))
    Ucmd = np.array(Ucmd)
    assert np.abs(Ucmd).max() > 2 * F                  # the limits are reached
    assert rel(r.outputs[f"z[{n - 1}]"], Z) < 1e-9
    assert rel(r.group("u").T, U) < 1e-9
    assert rel(r.group("u_cmd").T, Ucmd) < 1e-12
    # every command held h beyond its limit, the last one (at t[-1]) not at all
    over = (np.abs(Ucmd[:-1]) > F).sum(axis=0) * H
    np.testing.assert_allclose(r.time_saturated, over, rtol=0, atol=1e-12)
    assert np.abs(r.group("u")).max() <= F * (1 + 1e-12)   # first order: within


def test_kalman_filter_predicts_with_the_clipped_command(six, ctrl, kf, motion):
    n, m = six.n, six.m
    t, ag = motion.time[:101], motion.acceleration[:101]     # 0.4 s: lsim is slow
    F = 2e4
    loop = mc.closed_loop(six, ctrl, sample_time=H, force_limit=F, estimator=kf)
    r = mc.simulate(loop, mc.GroundMotion(H, ag), noise_seed=None)
    dkf = loop.discrete_filter
    P = mc.plant(six, sensors=kf.sensors)
    A, B = np.asarray(P.A), np.asarray(P.B)[:, :m + 1]
    rows = [P.output_labels.index(s) for s in kf.sensors.labels]
    Cy, Dy = np.asarray(P.C)[rows], np.asarray(P.D)[rows]
    C, D = np.asarray(kf.C), np.asarray(kf.D)
    Km = gain_matrix(ctrl, len(kf.modes))
    x, xi, applied = np.zeros(2 * n), np.zeros(C.shape[1]), np.zeros(m)
    Z, Ucmd = [], []
    for k in range(t.size):
        y = Cy @ x + Dy[:, :m] @ applied + Dy[:, m] * ag[k]     # read at t_k^-
        innov = y - C @ xi - D @ applied
        cmd = -Km @ (xi + dkf.M @ innov)                         # current form
        applied = np.clip(cmd, -F, F)
        xi = dkf.Ad @ xi + dkf.Bd @ applied + dkf.Lp @ innov
        Z.append(x[n - 1]), Ucmd.append(cmd)
        if k + 1 < t.size:
            x = step(A, B, x, np.append(applied, ag[k]), np.append(applied, ag[k + 1]))
    Ucmd = np.array(Ucmd)
    assert np.abs(Ucmd).max() > 2 * F
    assert rel(r.outputs[f"z[{n - 1}]"], Z) < 1e-9
    assert rel(r.group("u_cmd").T, Ucmd) < 1e-9
    assert np.abs(r.group("u")).max() <= F * (1 + 1e-12)


@pytest.mark.parametrize("options", [
    dict(), dict(actuator=mc.first_order_actuator(TAU)), dict(delay=0.007),
    dict(computation_delay=True, delay=0.002), dict(estimator="kf"),
    dict(estimator="kf", computation_delay=True, actuator=mc.first_order_actuator(TAU),
         delay=0.003)])
def test_a_limit_above_the_peak_gives_the_sampled_loop(six, ctrl, kf, motion, options):
    if options.get("estimator") == "kf":
        options = dict(options, estimator=kf)
    lin = mc.closed_loop(six, ctrl, sample_time=H, **options)
    sat = mc.closed_loop(six, ctrl, sample_time=H, force_limit=1e12, **options)
    r0, r1 = mc.simulate(lin, motion), mc.simulate(sat, motion)
    for name in r0.labels:
        np.testing.assert_allclose(r1.outputs[name], r0.outputs[name], rtol=0,
                                   atol=1e-12 * max(np.abs(r0.outputs[name]).max(),
                                                    1e-300))
    assert np.all(r1.time_saturated == 0.0)
    assert r1.time_saturated.shape == (six.m,)


def test_per_actuator_limits_and_a_coarser_record(six, ctrl):
    # record step 2 h: the commands are still held h each, ag linear between
    gm = mc.band_limited_white_noise(0.0159, 10.0, 1.0, 2 * H, seed=1)
    limits = np.linspace(1e4, 6e4, six.m)
    loop = mc.closed_loop(six, ctrl, sample_time=H, force_limit=limits)
    r = mc.simulate(loop, gm)
    assert np.all(np.abs(r.group("u")) <= limits[:, None] * (1 + 1e-12))
    assert np.all(r.time_saturated <= gm.time[-1] + 1e-12)
    # a coarser record reads the same samples: every other output of a fine record
    fine = mc.band_limited_white_noise(0.0159, 10.0, 1.0, H, seed=1)
    ag = np.interp(fine.time, gm.time, gm.acceleration)
    rf = loop.time_response(fine.time, ag)
    coarse = np.vstack([r.outputs[name] for name in r.labels])
    np.testing.assert_allclose(np.asarray(rf.y)[:, ::2], coarse, rtol=0,
                               atol=1e-9 * np.abs(rf.y).max())
    np.testing.assert_allclose(rf.time_saturated, r.time_saturated, atol=1e-12)


def test_frequency_tools_analyse_the_unsaturated_loop(six, ctrl):
    lin = mc.closed_loop(six, ctrl, sample_time=H)
    sat = mc.closed_loop(six, ctrl, sample_time=H, force_limit=1e4)
    assert type(sat).__name__ == "SampledSaturatedLoop" and not sat.is_linear
    assert sat.dt == H and sat.hybrid and sat.sample_time == H
    with pytest.warns(mc.SaturationWarning, match="without its force limits"):
        p = sat.poles()
    np.testing.assert_allclose(np.sort_complex(p), np.sort_complex(lin.poles()))
    with pytest.warns(mc.SaturationWarning):
        assert sat.h2_norm("z[5]") == pytest.approx(lin.h2_norm("z[5]"), rel=1e-12)
    with pytest.warns(mc.SaturationWarning):
        f = sat.frequency_response([1.0, 10.0], outputs="z[5]")
    np.testing.assert_allclose(f.frdata, lin.frequency_response([1.0, 10.0],
                                                                outputs="z[5]").frdata)
    with pytest.warns(mc.SaturationWarning):
        ss = sat.to_statespace("u")
    assert ss.dt == H and ss.noutputs == six.m
    with pytest.warns(mc.SaturationWarning):
        sat.z_poles()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert sat.unstable_pole() is None            # simulate's check: silent


def test_select_and_labels(six, ctrl, motion):
    sat = mc.closed_loop(six, ctrl, sample_time=H, force_limit=1e4)
    assert sat.output_labels[-six.m:] == [f"u_cmd[{j}]" for j in range(six.m)]
    sub = sat.select(["z[5]", "u"])
    assert sub.output_labels == ["z[5]"] + [f"u[{j}]" for j in range(six.m)]
    r, rs = mc.simulate(sat, motion), mc.simulate(sub, motion)
    np.testing.assert_array_equal(rs.outputs["z[5]"], r.outputs["z[5]"])
    np.testing.assert_array_equal(rs.time_saturated, r.time_saturated)
    assert "SampledSaturatedLoop" in repr(sat) and "force limits" in repr(sat)


def test_bad_force_limits_are_refused(six, ctrl):
    with pytest.raises(ValueError, match="force_limit must be > 0"):
        mc.closed_loop(six, ctrl, sample_time=H, force_limit=0.0)
    with pytest.raises(ValueError, match="one per actuator"):
        mc.closed_loop(six, ctrl, sample_time=H, force_limit=[1e4, 2e4])
    with pytest.raises(TypeError, match="force_limit must be a force"):
        mc.closed_loop(six, ctrl, sample_time=H, force_limit="big")


@settings(max_examples=8, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(limit=st.floats(5e3, 2e5), seed=st.integers(0, 1000),
       delay=st.sampled_from([0.0, 0.002, 0.006]))
def test_first_order_actuators_stay_within_the_limits(six, ctrl, limit, seed, delay):
    gm = mc.band_limited_white_noise(0.0159, 10.0, 0.6, H, seed=seed)
    loop = mc.closed_loop(six, ctrl, sample_time=H, force_limit=limit, delay=delay,
                          actuator=mc.first_order_actuator(TAU))
    r = mc.simulate(loop, gm)
    assert np.abs(r.group("u")).max() <= limit * (1 + 1e-12)
    ucmd = r.group("u_cmd")
    # the held commands beyond the limit, whole samples (the last one cut at t_end)
    over = (np.abs(ucmd[:, :-1]) > limit).sum(axis=1) * H
    np.testing.assert_allclose(r.time_saturated, over, atol=1e-12)
    assert np.all(r.time_saturated <= gm.time[-1] + 1e-12)
