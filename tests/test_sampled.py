"""The sampled controller: closed_loop(..., sample_time=h) and SampledLoop.

Independent checks: the ZOH matrices against `control.c2d`, the discrete
Kalman gain against `control.dare` solved by hand and `control.dlqe`, the
hybrid time response against `control.forced_response` of a loop
discretised by hand (scipy's first-order hold for ag), and convergence to
the continuous loop as the sample time shrinks.
"""

from __future__ import annotations

import math
import warnings

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import simpson

import modalctl as mc
# internals tested on purpose: the discrete filter, the ZOH helper and the
# sampled loop with actuators and delay, which closed_loop's own keywords
# (another part of issue 13) will reach
from modalctl.loop.sampled import (discrete_kalman_filter, sampled_loop, sampled_noise,
                                   zoh)


@pytest.fixture(scope="module")
def ctrl(six):
    return mc.mimsc(six, 2, 1e5, 1e5, 0.1)


@pytest.fixture(scope="module")
def kf(six, ctrl):
    S = mc.sensors(six, ["a[2]", "a[5]"], 1e-5)
    return mc.kalman_filter(ctrl, S, S0=0.0159, process_noise=1e-3)


@pytest.fixture(scope="module")
def kf_disp(six, ctrl):
    S = mc.sensors(six, ["z[2]", "z[5]"], 1e-9)
    return mc.kalman_filter(ctrl, S, S0=0.0159, process_noise=1e-3)


def quiet(fun, *args, **kwargs):
    """Call without the sampling warnings (tests that look at other things)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.SamplingWarning)
        return fun(*args, **kwargs)


def pole_distance(a: np.ndarray, b: np.ndarray) -> float:
    """max over b of the distance to the nearest pole of a."""
    return float(max(np.min(np.abs(a - p)) for p in b))


def record(h: float, duration: float = 1.0, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration / h) + 1) * h
    return t, rng.standard_normal(t.size) * (t < 0.6 * duration)


# ----------------------------------------------------------------------
# the loop and its interface
# ----------------------------------------------------------------------
def test_sampled_loop_implements_the_interface(six, ctrl):
    loop = mc.closed_loop(six, ctrl, sample_time=0.002)
    assert isinstance(loop, mc.SampledLoop) and isinstance(loop, mc.ClosedLoop)
    assert loop.dt == loop.sample_time == 0.002 and loop.is_linear
    assert loop.input_labels == ["ag"]
    assert loop.output_labels == mc.closed_loop(six, ctrl, method="direct").output_labels
    assert loop.unstable_pole() is None
    assert np.all(np.abs(loop.z_poles()) < 1)
    sub = loop.select(["z[5]", "u"])
    assert sub.output_labels == ["z[5]"] + [f"u[{j}]" for j in range(6)]
    ss = loop.to_statespace("z[5]")
    assert ss.dt == 0.002 and ss.output_labels == ["z[5]"]


def test_estimator_loop_labels(six, ctrl, kf):
    loop = mc.closed_loop(six, ctrl, estimator=kf, sample_time=0.002)
    assert loop.input_labels == ["ag", "noise[0]", "noise[1]"]
    assert loop.output_labels[-2:] == ["y[0]", "y[1]"]
    assert loop.discrete_filter is not None
    assert loop.sensors is kf.sensors                 # simulate draws the noise from them
    assert mc.closed_loop(six, ctrl, sample_time=0.002).sensors is None
    assert "qhat[0]" in loop.to_statespace().state_labels


# ----------------------------------------------------------------------
# ZOH and the discrete Kalman filter
# ----------------------------------------------------------------------
def test_zoh_equals_control_c2d(kf):
    h = 0.003
    d = ct.c2d(ct.ss(kf.A, kf.B, kf.C, kf.D), h, method="zoh")
    Phi, Gam = zoh(kf.A, kf.B, h)
    np.testing.assert_allclose(Phi, d.A, rtol=0, atol=1e-12)
    np.testing.assert_allclose(Gam, d.B, rtol=0, atol=1e-12 * np.abs(d.B).max())
    dkf = discrete_kalman_filter(kf, h)
    np.testing.assert_allclose(dkf.Ad, d.A, atol=1e-12)
    np.testing.assert_allclose(dkf.Bd, d.B, atol=1e-12 * np.abs(d.B).max())


def test_sampled_noise_is_the_integral():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    Q = np.array([[0.0, 0.0], [0.0, 2.0]])
    h = 0.05
    s = np.linspace(0.0, h, 101)
    vals = np.array([sla.expm(A * x) @ Q @ sla.expm(A * x).T for x in s])
    expected = simpson(vals, x=s, axis=0)
    np.testing.assert_allclose(sampled_noise(A, Q, h), expected, rtol=1e-6, atol=1e-12)
    # diagonal A: the closed form Q_ij (1 - e^{-(a_i + a_j) h}) / (a_i + a_j)
    a = np.array([1.0, 3.0, 20.0])
    Q = np.array([[1.0, 0.5, 0.2], [0.5, 2.0, 0.1], [0.2, 0.1, 3.0]])
    s2 = a[:, None] + a[None, :]
    np.testing.assert_allclose(sampled_noise(-np.diag(a), Q, 0.1),
                               Q * (1 - np.exp(-s2 * 0.1)) / s2, rtol=1e-12)


def test_discrete_kalman_gain_against_dare_by_hand(kf):
    """With accelerometers: the cross term, solved unbalanced with control.dare."""
    h = 0.002
    dkf = discrete_kalman_filter(kf, h)
    k = len(kf.modes)
    Gt = np.hstack([kf.G[:, None], np.vstack([np.zeros((k, k)), np.eye(k)])])
    Ht = np.hstack([kf.H[:, None], np.zeros((kf.C.shape[0], k))])
    Ad = sla.expm(kf.A * h)
    Gam = np.linalg.solve(kf.A, (Ad - np.eye(2 * k)))        # int_0^h e^{As} ds
    Rd = (Ht @ kf.QN @ Ht.T + kf.RN) / h
    Rd = 0.5 * (Rd + Rd.T)
    Sd = Gam @ kf.NN / h
    s = np.linspace(0.0, h, 101)
    E = [sla.expm(kf.A * x) @ Gt for x in s]
    Qd = simpson(np.array([e @ kf.QN @ e.T for e in E]), x=s, axis=0)
    np.testing.assert_allclose(dkf.Qd, Qd, rtol=1e-6, atol=1e-9 * np.abs(Qd).max())
    assert np.abs(Sd).max() > 0                               # the cross term is there
    np.testing.assert_allclose(dkf.Sd, Sd, rtol=1e-8, atol=0)
    np.testing.assert_allclose(dkf.Rd, Rd, rtol=1e-12)
    X, _, G = ct.dare(Ad.T, kf.C.T, dkf.Qd, Rd, Sd)
    np.testing.assert_allclose(dkf.P, X, rtol=1e-6, atol=1e-9 * np.abs(X).max())
    np.testing.assert_allclose(dkf.Lp, G.T, rtol=1e-6, atol=1e-8 * np.abs(G).max())
    assert np.all(np.abs(dkf.error_poles) < 1)


def test_discrete_kalman_gain_against_dlqe_without_cross_term(kf_disp):
    h = 0.002
    dkf = discrete_kalman_filter(kf_disp, h)
    assert not np.any(dkf.Sd)
    L, P, _ = ct.dlqe(dkf.Ad, np.eye(dkf.Ad.shape[0]), kf_disp.C, dkf.Qd, dkf.Rd)
    np.testing.assert_allclose(dkf.Lp, L, rtol=1e-6, atol=1e-8 * np.abs(L).max())
    np.testing.assert_allclose(dkf.P, P, rtol=1e-6, atol=1e-9 * np.abs(P).max())
    # the current-form update gain: M = P C^T (C P C^T + Rd)^-1, Lp = Ad M (no cross term)
    np.testing.assert_allclose(dkf.Ad @ dkf.M, dkf.Lp, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("which", ["kf", "kf_disp"])
def test_discrete_gain_converges_to_the_continuous_one(which, request):
    """Lp / h -> L (first order in h): Rd = R / h is the consistent convention."""
    est = request.getfixturevalue(which)
    errs = []
    for h in (1e-3, 1e-4):
        dkf = discrete_kalman_filter(est, h)
        errs.append(np.abs(dkf.Lp / h - est.L).max() / np.abs(est.L).max())
    assert errs[1] < 0.02
    assert errs[1] < errs[0] / 5


# ----------------------------------------------------------------------
# the discrete equivalent
# ----------------------------------------------------------------------
def test_discrete_equivalent_equals_c2d_loop_closed_by_hand(six, ctrl):
    h = 0.004
    loop = mc.closed_loop(six, ctrl, sample_time=h)
    P = ct.c2d(mc.plant(six), h, method="zoh")
    m = six.m
    K = ctrl.K
    Acl = P.A - P.B[:, :m] @ K
    np.testing.assert_allclose(loop.to_statespace().A, Acl, rtol=0,
                               atol=1e-10 * np.abs(Acl).max())
    z = np.sort_complex(np.linalg.eigvals(Acl))
    np.testing.assert_allclose(np.sort_complex(loop.z_poles()), z, atol=1e-10)
    # outputs at the samples: C x + D_u u_k with u_k = -K x_k
    cl = ct.ss(Acl, P.B[:, m:], P.C - P.D[:, :m] @ K, P.D[:, m:], h)
    w = np.linspace(0.5, 0.9 * math.pi / h, 7)
    ref = cl.frequency_response(w).complex[:, 0, :]
    got = loop.frequency_response(w).complex[:, 0, :]
    i = loop.output_labels.index("z[5]")
    np.testing.assert_allclose(got[i], ref[i], rtol=1e-9)


def test_poles_converge_to_the_continuous_loop(six, ctrl, kf):
    """s = ln(z) / h of the sampled loop -> the continuous poles, first order in h."""
    for est in (None, kf):
        cont = mc.closed_loop(six, ctrl, estimator=est, method="direct")
        cp = np.linalg.eigvals(cont.A)
        errs = []
        for h in (6e-4, 6e-5):
            loop = quiet(mc.closed_loop, six, ctrl, estimator=est, sample_time=h)
            errs.append(pole_distance(loop.poles(), cp) / np.abs(cp).max())
        assert errs[1] < 1e-4
        assert 5 < errs[0] / errs[1] < 20          # rate 1: a ZOH delays by h / 2


def test_h2_converges_to_the_continuous_loop(six, ctrl):
    cont = mc.closed_loop(six, ctrl, method="direct")
    ref = cont.h2_norm("z[5]")
    errs = [abs(mc.closed_loop(six, ctrl, sample_time=h).h2_norm("z[5]") - ref) / ref
            for h in (2e-3, 2e-4)]
    assert errs[1] < 1e-3 and errs[1] < errs[0] / 5


def test_h2_is_the_discrete_lyapunov_variance(six, ctrl, kf):
    """h2^2 = trace(C X C^T) + trace(D D^T) / h, X = A X A^T + Q by scipy's
    direct solver, Q the sampled ag covariance plus the sampled noise."""
    h = 0.002
    loop = mc.closed_loop(six, ctrl, estimator=kf, sample_time=h)
    ss = loop.to_statespace("y[0]")
    nx = 2 * six.n
    Pl = mc.plant(six)
    bg = np.asarray(Pl.B)[:, six.m]
    Q = np.zeros(ss.A.shape)
    Q[:nx, :nx] = sampled_noise(np.asarray(Pl.A), np.outer(bg, bg), h)
    Bn = ss.B[:, 1:]
    Q += Bn @ Bn.T / h
    # balanced first: the states range from m to N, and the unbalanced
    # Kronecker solve loses the small ones
    As, T = sla.matrix_balance(ss.A, permute=False, separate=False)
    Ti = np.linalg.inv(T)
    X = T @ sla.solve_discrete_lyapunov(As, Ti @ Q @ Ti.T, method="direct") @ T.T
    expected = np.sqrt(np.trace(ss.C @ X @ ss.C.T) + np.trace(ss.D @ ss.D.T) / h)
    assert loop.h2_norm("y[0]") == pytest.approx(expected, rel=1e-8)


# ----------------------------------------------------------------------
# the time response
# ----------------------------------------------------------------------
def _foh_loop(six, ctrl, h):
    """The sampled full-state loop discretised by hand: u by ZOH (control.c2d),
    ag by scipy's first-order hold (state xi = x - Gamma2 ag_k, so that the
    structure at rest is xi_0 = -Gamma2 ag_0)."""
    P = mc.plant(six)
    m = six.m
    A, B, C, D = (np.asarray(x) for x in (P.A, P.B, P.C, P.D))
    Pu = ct.c2d(ct.ss(A, B[:, :m], C, D[:, :m]), h, method="zoh")
    nx = A.shape[0]
    _, bd, _, dd, _ = sig.cont2discrete((A, B[:, m:], np.eye(nx), np.zeros((nx, 1))),
                                        h, method="foh")
    gamma2 = dd                                     # C = I: dd = Gamma2 B_g
    K = ctrl.K
    Acl = Pu.A - Pu.B @ K
    Bcl = bd - Pu.B @ K @ gamma2
    Cx = C - D[:, :m] @ K
    Cu = -K
    Cfull = np.vstack([Cx, Cu])
    return ct.ss(Acl, Bcl, Cfull, Cfull @ gamma2, h), gamma2[:, 0]


def test_time_response_equals_forced_response_of_the_discretised_loop(six, ctrl):
    h = 0.005
    loop = mc.closed_loop(six, ctrl, sample_time=h)
    t, ag = record(h)
    sys, gamma2 = _foh_loop(six, ctrl, h)
    ref = ct.forced_response(sys, t, ag, initial_state=-gamma2 * ag[0]).y
    names = mc.plant(six).output_labels + [f"u[{j}]" for j in range(six.m)]
    got = loop.time_response(t, ag, names).y
    scale = np.abs(ref).max(axis=1, keepdims=True)
    assert np.all(scale > 0)
    assert np.all(np.abs(got - ref) < 1e-9 * scale)
    # a finer record (the same ag, linear between the coarse instants): the same
    # samples, and the ripple in between
    tf = np.arange((t.size - 1) * 5 + 1) * (h / 5)
    fine = loop.time_response(tf, np.interp(tf, t, ag), "z[5]").y[0]
    i = names.index("z[5]")
    np.testing.assert_allclose(fine[::5], ref[i], rtol=0, atol=1e-9 * scale[i, 0])
    assert np.abs(np.diff(fine)).max() > 0


def test_record_step_a_multiple_of_the_sample_time(six, ctrl):
    """dt = 4 h: the controller runs four times per record step."""
    h = 0.001
    loop = mc.closed_loop(six, ctrl, sample_time=h)
    t, ag = record(4 * h, 0.5)
    coarse = loop.time_response(t, ag, "z[5]").y[0]
    tf = np.arange((t.size - 1) * 4 + 1) * h
    fine = loop.time_response(tf, np.interp(tf, t, ag), "z[5]").y[0]
    np.testing.assert_allclose(coarse, fine[::4], rtol=0, atol=1e-12)


def test_commensurability(six, ctrl):
    loop = mc.closed_loop(six, ctrl, sample_time=0.01 * (1 + 1e-12))
    t = np.arange(11) * 0.01
    loop.time_response(t, np.zeros(11))                      # within 1e-9: accepted
    loop = mc.closed_loop(six, ctrl, sample_time=0.003)
    with pytest.raises(ValueError, match="not commensurate"):
        loop.time_response(np.arange(11) * 0.002, np.zeros(11))
    with pytest.raises(ValueError, match="not commensurate"):
        loop.time_response(np.arange(11) * 0.0045, np.zeros(11))
    loop.time_response(np.arange(11) * 0.009, np.zeros(11))   # 3 h
    loop.time_response(np.arange(11) * 0.001, np.zeros(11))   # h / 3


def test_time_response_converges_to_the_continuous_loop(six, ctrl, kf):
    t = np.arange(1001) * 1e-3
    ag = np.sin(9.0 * t) * (t < 0.7)
    for est in (None, kf):
        cont = mc.closed_loop(six, ctrl, estimator=est, method="direct")
        inputs = np.zeros((len(cont.input_labels), t.size))
        inputs[0] = ag
        ref = cont.time_response(t, inputs, "z[5]").y[0]
        errs = []
        for h in (1e-2, 1e-3):
            loop = quiet(mc.closed_loop, six, ctrl, estimator=est, sample_time=h)
            errs.append(np.abs(loop.time_response(t, inputs, "z[5]").y[0] - ref).max()
                        / np.abs(ref).max())
        assert errs[1] < 5e-3 and errs[1] < errs[0] / 5


def test_simulate_accepts_the_sampled_loop(six, ctrl):
    loop = mc.closed_loop(six, ctrl, sample_time=0.005)
    gm = mc.band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=1)
    r = mc.simulate(loop, gm)
    direct = loop.time_response(gm.time, gm.acceleration, "z[5]").y[0]
    np.testing.assert_array_equal(r.outputs["z[5]"], direct)


# ----------------------------------------------------------------------
# computation delay and the delay at the actuators
# ----------------------------------------------------------------------
def test_predictor_form_full_state_is_one_sample_late(six, ctrl):
    """u_k = -K x(t_{k-1}) with computation_delay, -K x(t_k) without."""
    h = 0.005
    t, ag = record(h, 0.5)
    names = [f"z[{i}]" for i in range(6)] + [f"v[{i}]" for i in range(6)] + \
        [f"u[{j}]" for j in range(6)]
    for delayed in (False, True):
        loop = mc.closed_loop(six, ctrl, sample_time=h, computation_delay=delayed)
        y = loop.time_response(t, ag, names).y
        x, u = y[:12], y[12:]
        expected = -ctrl.K @ x
        if delayed:
            expected = np.hstack([np.zeros((6, 1)), expected[:, :-1]])
        np.testing.assert_allclose(u, expected, rtol=0, atol=1e-9 * np.abs(u).max())


def test_computation_delay_equals_one_sample_of_actuator_delay(six, ctrl):
    """One sample computed late is the same plant input as a delay of h."""
    h = 0.004
    t, ag = record(h, 0.5)
    a = mc.closed_loop(six, ctrl, sample_time=h, computation_delay=True)
    b = sampled_loop(six, ctrl, sample_time=h, delay=h)
    ya, yb = (x.time_response(t, ag, ["z", "u"]).y for x in (a, b))
    np.testing.assert_allclose(ya, yb, rtol=0, atol=1e-10 * np.abs(ya).max())
    za = np.sort_complex(a.z_poles()[np.abs(a.z_poles()) > 1e-6])
    zb = np.sort_complex(b.z_poles()[np.abs(b.z_poles()) > 1e-6])
    np.testing.assert_allclose(za, zb, atol=1e-9)


def test_predictor_form_kalman_reacts_one_sample_later(six, ctrl, kf):
    """A noise impulse on sensor 0 at sample k0: the current form's command
    moves at k0, the predictor form's not before k0 + 1."""
    h = 0.002
    t = np.arange(41) * h
    U = np.zeros((3, t.size))
    k0 = 10
    U[1, k0] = 1.0
    cur = mc.closed_loop(six, ctrl, estimator=kf, sample_time=h).time_response(
        t, U, "u[0]").y[0]
    pred = mc.closed_loop(six, ctrl, estimator=kf, sample_time=h,
                          computation_delay=True).time_response(t, U, "u[0]").y[0]
    assert np.all(cur[:k0] == 0) and cur[k0] != 0
    assert np.all(pred[:k0 + 1] == 0) and pred[k0 + 1] != 0


def test_fractional_delay_is_exact_on_any_record_grid(six, ctrl):
    """A delay of 0.62 h splits each step: the same samples whether the record
    step is h or h / 5 (where the split falls at another fraction)."""
    h = 0.005
    loop = sampled_loop(six, ctrl, sample_time=h, delay=0.62 * h,
                        actuator=mc.first_order_actuator(0.003))
    assert "u_cmd[0]" in loop.output_labels
    t, ag = record(h, 0.5)
    tf = np.arange((t.size - 1) * 5 + 1) * (h / 5)
    coarse = loop.time_response(t, ag, ["z[5]", "u[0]"]).y
    fine = loop.time_response(tf, np.interp(tf, t, ag), ["z[5]", "u[0]"]).y[:, ::5]
    np.testing.assert_allclose(coarse, fine, rtol=0,
                               atol=1e-10 * np.abs(coarse).max())


def test_discrete_equivalent_holds_the_fractional_delay(six, ctrl, kf):
    """Sensor noise enters only at the samples, so the discrete equivalent and
    the hybrid time response agree exactly for it, delay split and actuator
    lag included."""
    h = 0.004
    loop = sampled_loop(six, ctrl, estimator=kf, sample_time=h, delay=1.37 * h,
                        actuator=mc.first_order_actuator(0.002))
    t = np.arange(151) * h
    rng = np.random.default_rng(3)
    U = np.zeros((3, t.size))
    U[1:] = rng.standard_normal((2, t.size)) * 1e-3
    names = ["z[5]", "u[0]", "u_cmd[0]", "y[1]"]
    got = loop.time_response(t, U, names).y
    ref = ct.forced_response(loop.to_statespace(names), t, U).y
    for g, r in zip(got, ref):
        np.testing.assert_allclose(g, r, rtol=0, atol=1e-9 * np.abs(r).max())


# ----------------------------------------------------------------------
# checks and warnings
# ----------------------------------------------------------------------
def test_fast_sampling_does_not_warn(six, ctrl, kf):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mc.closed_loop(six, ctrl, sample_time=0.001)
        mc.closed_loop(six, ctrl, estimator=kf, sample_time=0.001)


def test_too_slow_sampling_is_unstable_but_passes_the_nyquist_check(six):
    c = mc.mimsc(six, 1, 1e8, 1e7, 0.1)
    w = max(np.abs(c.closed_loop_poles).max(), c.modal_model.omega[0])
    h = 0.14
    assert h < math.pi / w
    with pytest.warns(mc.StabilityWarning, match="not asymptotically stable"):
        loop = quiet(mc.closed_loop, six, c, sample_time=h)
    assert np.abs(loop.z_poles()).max() > 1
    assert loop.unstable_pole().real > 0
    assert loop.h2_norm("z[5]") == math.inf
    gm = mc.band_limited_white_noise(0.0159, 3.0, 2.8, 0.14, seed=0)
    with pytest.warns(mc.StabilityWarning, match=r"pole at .* rad/s"):
        mc.simulate(loop, gm)
    # the continuous design itself is stable
    assert np.all(c.closed_loop_poles.real < 0)


def test_sample_time_at_the_limit_raises(six, ctrl):
    w = max(np.abs(ctrl.closed_loop_poles).max(), ctrl.modal_model.omega[1])
    with pytest.raises(ValueError, match="cannot be sampled"):
        mc.closed_loop(six, ctrl, sample_time=math.pi / w)
    with pytest.raises(ValueError, match="sample_time must be > 0"):
        mc.closed_loop(six, ctrl, sample_time=-0.01)


def test_modal_filter_is_sampled(six, ctrl):
    S = mc.sensors(six, ["z[2]", "z[5]", "v[2]", "v[5]"], 0.0)
    mf = mc.modal_filter(ctrl, S)
    cont = mc.closed_loop(six, ctrl, estimator=mf, method="direct")
    cp = np.linalg.eigvals(cont.A)
    errs = [pole_distance(mc.closed_loop(six, ctrl, estimator=mf, sample_time=h)
                          .poles(), cp) / np.abs(cp).max()
            for h in (2e-3, 2e-4)]
    assert errs[1] < 2e-3 and errs[1] < errs[0] / 5


def test_noise_h2_converges_to_the_continuous_loop(six, ctrl, kf):
    """The sensor noise read with the variance RN / h: the variance it causes
    at the samples tends to the continuous loop's."""
    cont = mc.closed_loop(six, ctrl, estimator=kf, method="direct")
    ref = cont.select("u[0]", "noise").h2_norm()
    errs = [abs(mc.closed_loop(six, ctrl, estimator=kf, sample_time=h)
                .select("u[0]", "noise").h2_norm() - ref) / ref for h in (1e-3, 1e-4)]
    assert errs[1] < 5e-3 and errs[1] < errs[0] / 5


# ----------------------------------------------------------------------
# the analysis tables take it through the interface
# ----------------------------------------------------------------------
def test_tables_accept_the_sampled_loop(six, ctrl):
    cont = mc.closed_loop(six, ctrl, method="direct")
    loop = mc.closed_loop(six, ctrl, sample_time=1e-3)
    bode = mc.bode_comparison_response({"c": cont, "s": loop}, ["z[5]"],
                                       omega=[1.0, 7.5, 22.0])
    np.testing.assert_allclose(np.abs(bode.response[1]), np.abs(bode.response[0]),
                               rtol=2e-3)
    h2 = mc.h2_table({"c": cont, "s": loop}, ["z[5]"], S0=0.0159)
    assert h2.value("s", "z[5]") == pytest.approx(h2.value("c", "z[5]"), rel=1e-3)
    table = mc.modal_damping_table(loop, ctrl)
    np.testing.assert_allclose(table.zeta[:2], ctrl.closed_loop_xi, rtol=5e-3)
    pz = mc.pole_zero_comparison_response({"c": cont, "s": loop})
    assert pz.poles_only == ("s",)
    assert pole_distance(pz.poles[1], pz.poles[0]) < 0.02


@settings(max_examples=12, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(delay=st.floats(0.0, 2.5), ratio=st.integers(1, 4), coarse=st.booleans())
def test_the_record_grid_does_not_change_the_samples(six, ctrl, delay, ratio, coarse):
    """Invariant: any commensurate record grid (the same ag, linear between the
    coarse instants) gives the same values at the common instants, for any
    delay (in samples) at the actuators."""
    h = 0.004
    loop = sampled_loop(six, ctrl, sample_time=h, delay=delay * h)
    step = h * ratio if coarse else h / ratio
    t = np.arange(61) * step
    ag = np.cos(7.0 * t) * (t < 30 * step)
    tf = np.arange((t.size - 1) * ratio + 1) * (step / ratio)
    a = loop.time_response(t, ag, ["z[5]", "u[1]"]).y
    b = loop.time_response(tf, np.interp(tf, t, ag), ["z[5]", "u[1]"]).y[:, ::ratio]
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-10 * max(np.abs(x).max(), 1e-300))
