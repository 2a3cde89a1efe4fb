"""Tests of modalctl.spillover with implementation effects (actuator, delay).

Independent references: the dense loops of ``closed_loop(..., method="direct")``
with the same options (their poles, and their stationary covariance from a
balanced Lyapunov solve), and the open-loop poles of the uncontrolled modes
(the block-triangular theorem of docs/output-feedback.md).
"""

import warnings

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import modalctl as mc
from test_spillover_estimator import CHANNELS, MASSES, NOISE, S0, match_poles

pytestmark = pytest.mark.filterwarnings("ignore::modalctl.SpilloverWarning")

ACT = mc.first_order_actuator(0.01)          # tau = 10 ms on every channel
TAUS = list(np.linspace(0.002, 0.02, 10))    # a different lag per actuator


@pytest.fixture(scope="module")
def ten_story():
    return mc.shear_building(MASSES, 3.4e8, damping=mc.modal_damping(0.02))


@pytest.fixture(scope="module")
def mimsc_kf(ten_story):
    c = mc.mimsc(ten_story, 2, 1e7, 1e5, 1.0)
    kf = mc.kalman_filter(c, mc.sensors(ten_story, CHANNELS, NOISE), S0=S0,
                          process_noise=1e-3)
    return c, kf


def dense(b, c, est, **opts):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.StabilityWarning)
        return mc.closed_loop(b, c, estimator=est, method="direct", **opts)


def open_loop_poles(c, unc):
    mm = c.modal_model
    return [np.roots([1.0, mm.two_xi_omega[j], mm.omega[j] ** 2]) for j in unc]


def distances(rep, poles):
    """Each pole's distance to the report's nearest pole, relative to |pole|."""
    return np.array([np.min(np.abs(rep.poles - p)) / abs(p) for p in np.ravel(poles)])


OPTIONS = [dict(actuator=ACT), dict(delay=0.005), dict(actuator=ACT, delay=0.004, pade_order=3),
           dict(actuator=mc.first_order_actuator(TAUS))]


@pytest.mark.parametrize("estimator", [False, True])
@pytest.mark.parametrize("opts", OPTIONS, ids=["actuator", "delay", "both", "lags"])
def test_poles_equal_the_dense_loop_with_the_same_options(ten_story, mimsc_kf, estimator,
                                                          opts):
    c, kf = mimsc_kf
    est = kf if estimator else None
    rep = mc.spillover(ten_story, c, S0, estimator=est, **opts)
    loop = dense(ten_story, c, est, **opts)
    match_poles(loop.poles(), rep.poles)
    assert rep.stable is (loop.unstable_pole() is None)
    assert rep.verdict.startswith("stable" if rep.stable else "unstable")
    assert rep.pole_shares.shape == (rep.poles.size, ten_story.n + 2)
    np.testing.assert_allclose(rep.pole_shares.sum(axis=1), 1.0, rtol=1e-10)
    assert rep.delay == opts.get("delay", 0.0)


def test_variances_equal_the_dense_covariance(ten_story, mimsc_kf):
    c, kf = mimsc_kf
    rep = mc.spillover(ten_story, c, S0, estimator=kf, actuator=ACT, delay=0.004)
    sys = dense(ten_story, c, kf, actuator=ACT, delay=0.004).to_statespace()
    A, B, C = (np.asarray(x) for x in (sys.A, sys.B, sys.C))
    # forces (N) next to displacements (m): solve in balanced states
    _, (sc, _) = sla.matrix_balance(A, permute=False, separate=True)
    Ab, Bb, Cb = A / sc[:, None] * sc[None, :], B / sc[:, None], C * sc
    labels = list(sys.input_labels)
    W = np.array([S0 if s == "ag" else NOISE for s in labels]) * 2 * np.pi
    X = sla.solve_continuous_lyapunov(Ab, -(Bb * W) @ Bb.T)
    out = list(sys.output_labels)
    rows = [out.index(f"u[{j}]") for j in range(ten_story.m)]
    var_u = np.einsum("ij,jk,ik->i", Cb[rows], X, Cb[rows])
    np.testing.assert_allclose(rep.of_var_u["total"], var_u, rtol=1e-6)
    assert np.all(rep.of_var_q["total"] > 0) and np.all(np.isfinite(rep.of_var_dq["total"]))


@pytest.mark.parametrize("estimator", [False, True])
@pytest.mark.parametrize("opts", OPTIONS[:3], ids=["actuator", "delay", "both"])
def test_mimsc_stays_block_triangular_with_identical_actuators_and_one_delay(
        ten_story, mimsc_kf, estimator, opts):
    c, kf = mimsc_kf
    rep = mc.spillover(ten_story, c, S0, estimator=kf if estimator else None, **opts)
    unc = [j for j in range(ten_story.n) if j not in c.modes]
    # the uncontrolled modes' open-loop poles are there unchanged, each labelled
    # with its mode (not wholly: the actuator states mix the commanded
    # directions, which the estimate of x_u drives, with the m - R uncommanded
    # ones, which drive x_u, so the participation has an actuator part)
    assert distances(rep, open_loop_poles(c, unc)).max() < 1e-8
    for j, pair in zip(unc, open_loop_poles(c, unc)):
        for p in pair:
            k = int(np.argmin(np.abs(rep.poles - p)))
            assert rep.pole_modes[k] == j and rep.pole_shares[k, j] > 0.9
    # the controlled modes' poles do move (the actuators are not ideal)
    assert distances(rep, c.closed_loop_poles).max() > 1e-4


def test_per_actuator_lags_break_the_block_triangular_property(ten_story, mimsc_kf):
    c, kf = mimsc_kf
    rep = mc.spillover(ten_story, c, S0, estimator=kf, actuator=mc.first_order_actuator(TAUS))
    unc = [j for j in range(ten_story.n) if j not in c.modes]
    moved = distances(rep, open_loop_poles(c, unc))
    # different lags turn the force out of MIMSC's direction: control spillover
    # returns, and with the observation spillover of the estimator every
    # uncontrolled mode's poles move, far above round-off
    assert moved.min() > 1e-6, moved


def test_per_actuator_lags_spill_over_but_full_state_keeps_the_poles(ten_story, mimsc_kf):
    """Balas: control spillover alone cannot move a pole. With full-state
    feedback through the exact modal filter nothing reads the uncontrolled
    modes, so their poles stay; but the lags put force into them, which the
    variances show (identical actuators do not)."""
    c, _ = mimsc_kf
    unc = [j for j in range(ten_story.n) if j not in c.modes]
    lags = mc.spillover(ten_story, c, S0, actuator=mc.first_order_actuator(TAUS))
    same = mc.spillover(ten_story, c, S0, actuator=ACT, delay=0.004)
    assert distances(lags, open_loop_poles(c, unc)).max() < 1e-8
    without = same.var_q["without"]          # no control force on the uncontrolled modes
    np.testing.assert_allclose(same.of_var_q["ag"][unc], without, rtol=1e-6)
    change = np.abs(lags.of_var_q["ag"][unc] / without - 1)
    assert change.max() > 1e-3, change      # round-off: ~1e-7


@st.composite
def mimsc_actuated(draw):
    """A random shear building (n = 3..6, D = I, classical modal damping), an
    MIMSC design of random modes and weights, a random common actuator lag
    and delay, and a Kalman filter on random accelerometers (or none)."""
    n = draw(st.integers(3, 6))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    s = mc.shear_building(1e4 * 10 ** rng.uniform(0, 2, n), 1e7 * 10 ** rng.uniform(0, 2, n),
                          damping=mc.modal_damping(rng.uniform(0.005, 0.1, n)))
    R = draw(st.integers(1, n - 1))
    modes = sorted(rng.choice(n, size=R, replace=False).tolist())
    c = mc.mimsc(s, modes, 10 ** rng.uniform(2, 6, R), 10 ** rng.uniform(0, 3, R),
                 10 ** rng.uniform(-3, 0))
    kf = None
    if draw(st.booleans()):
        S = mc.sensors(s, [f"a[{i}]" for i in range(n)], 1e-6)
        kf = mc.kalman_filter(c, S, S0=S0, process_noise=1e-3)
    opts = {}
    if draw(st.booleans()):
        opts["actuator"] = mc.first_order_actuator(10 ** rng.uniform(-3, -1.5))
    if not opts or draw(st.booleans()):
        opts["delay"] = 10 ** rng.uniform(-3.5, -2)
        opts["pade_order"] = draw(st.integers(1, 6))
    return s, c, kf, opts


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mimsc_actuated())
def test_identical_actuators_and_a_common_delay_keep_the_open_loop_poles(case):
    s, c, kf, opts = case
    rep = mc.spillover(s, c, S0, estimator=kf, **opts)
    unc = [j for j in range(s.n) if j not in c.modes]
    assert distances(rep, open_loop_poles(c, unc)).max() < 1e-8
    match_poles(dense(s, c, kf, **opts).poles(), rep.poles, rtol=1e-7)


def test_force_limit_is_refused(ten_story, mimsc_kf):
    c, kf = mimsc_kf
    with pytest.raises(ValueError, match="spillover is an LTI analysis: force_limit"):
        mc.spillover(ten_story, c, S0, estimator=kf, force_limit=1e5)
    with pytest.raises(ValueError, match="force_limit is refused"):
        mc.spillover(ten_story, c, S0, actuator=ACT, sample_time=0.005, force_limit=1e5)


# ----------------------------------------------------------------------
# sampled controllers: the discrete equivalent at the sample instants
# ----------------------------------------------------------------------
H = 0.004           # s


def finite(poles, h):
    """The poles s = ln(z) / h whose z is not nearly dead-beat (|z| > 1e-3;
    ln of a z near 0 is ill-conditioned)."""
    poles = np.asarray(poles)
    return poles[np.abs(np.exp(poles * h)) > 1e-3]


def u_labels(m):
    return [f"u[{j}]" for j in range(m)]


SAMPLED = [dict(sample_time=H), dict(sample_time=H, computation_delay=True),
           dict(sample_time=H, actuator=ACT, delay=0.006)]


@pytest.mark.parametrize("estimator", ["none", "kalman", "modal"])
@pytest.mark.parametrize("opts", SAMPLED, ids=["current", "predictor", "actuator-delay"])
def test_sampled_poles_and_variances_equal_the_sampled_loop(ten_story, mimsc_kf, estimator,
                                                            opts):
    c, kf = mimsc_kf
    est = dict(none=None, kalman=kf, modal=mc.modal_filter(c, mc.sensors(
        ten_story, ["z[0]", "z[4]", "z[9]", "v[0]", "v[4]", "v[9]"], 1e-12)))[estimator]
    rep = mc.spillover(ten_story, c, S0, estimator=est, **opts)
    loop = dense(ten_story, c, est, **opts)
    match_poles(finite(loop.poles(), H), finite(rep.poles, H), rtol=1e-7)
    assert rep.stable is (loop.unstable_pole() is None) and rep.sample_time == H
    # the ground acceleration's part at the sample instants: SampledLoop.h2_norm
    h2 = loop.select(u_labels(ten_story.m), inputs=["ag"]).h2_norm()
    np.testing.assert_allclose(rep.of_var_u["ag"].sum(), 2 * np.pi * S0 * h2 ** 2,
                               rtol=1e-6)


def test_sampled_mimsc_keeps_the_open_loop_poles_in_z(ten_story, mimsc_kf):
    """Held commands stay in the range of P: the sampled MIMSC loop keeps the
    uncontrolled modes' open-loop poles, z = e^(lambda h) (above the Nyquist
    frequency s = ln(z) / h folds back, so compare z)."""
    c, kf = mimsc_kf
    unc = [j for j in range(ten_story.n) if j not in c.modes]
    for opts in SAMPLED:
        rep = mc.spillover(ten_story, c, S0, estimator=kf, **opts)
        z = np.exp(rep.poles * H)
        for lam in np.ravel(open_loop_poles(c, unc)):
            assert np.min(np.abs(z - np.exp(lam * H))) < 1e-8
    lags = mc.spillover(ten_story, c, S0, estimator=kf, sample_time=H,
                        actuator=mc.first_order_actuator(TAUS))
    z = np.exp(lags.poles * H)
    assert max(np.min(np.abs(z - np.exp(lam * H)))
               for lam in np.ravel(open_loop_poles(c, unc))) > 1e-6


def test_sampled_report_converges_to_the_continuous_one(ten_story, mimsc_kf):
    c, kf = mimsc_kf
    cont = mc.spillover(ten_story, c, S0, estimator=kf)
    errors = []
    for h in (4e-3, 1e-3):
        rep = mc.spillover(ten_story, c, S0, estimator=kf, sample_time=h)
        errors.append(np.abs(rep.of_var_q["total"][:2] / cont.of_var_q["total"][:2] - 1).max())
    assert errors[1] < errors[0] / 2 and errors[1] < 0.05, errors


def test_sampling_checks(ten_story, mimsc_kf):
    c, kf = mimsc_kf
    with pytest.raises(ValueError, match="computation_delay needs a sample_time"):
        mc.spillover(ten_story, c, S0, computation_delay=True)
    with pytest.raises(ValueError, match="cannot be sampled"):
        mc.spillover(ten_story, c, S0, sample_time=1.0)
    with pytest.warns(mc.SamplingWarning, match="samples per period"):
        mc.spillover(ten_story, c, S0, estimator=kf, sample_time=0.012)


def test_bad_options_get_closed_loops_errors(ten_story, mimsc_kf):
    c, _ = mimsc_kf
    with pytest.raises(ValueError, match="delay must be >= 0"):
        mc.spillover(ten_story, c, S0, delay=-1.0)
    with pytest.raises(ValueError, match="pade_order"):
        mc.spillover(ten_story, c, S0, delay=0.01, pade_order=0)


def test_no_options_leave_the_report_unchanged(ten_story, mimsc_kf):
    c, kf = mimsc_kf
    a = mc.spillover(ten_story, c, S0, estimator=kf)
    b = mc.spillover(ten_story, c, S0, estimator=kf, delay=0.0)
    np.testing.assert_array_equal(a.poles, b.poles)
    assert a.pole_shares.shape[1] == ten_story.n + 1 and a.actuator is None
    assert mc.spillover(ten_story, c, S0).poles is None


def test_actuator_label_and_rows(ten_story, mimsc_kf):
    c, kf = mimsc_kf
    rep = mc.spillover(ten_story, c, S0, estimator=kf, actuator=ACT)
    # the m - R actuator directions MIMSC never commands keep the lag's pole -1/tau
    k = [i for i, p in enumerate(rep.poles) if abs(p + 100.0) < 1e-6]
    assert len(k) >= ten_story.m - len(c.modes)
    assert all(rep.pole_modes[i] == "actuator" for i in k)
    rows = rep.pole_rows()
    assert any(r["mode"] == "actuator" and r["share"] > 0.99 for r in rows)
    assert "actuator" in repr(rep)
