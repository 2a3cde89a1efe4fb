"""disk_margins and delay_margin of the loop broken at the actuator inputs."""

from __future__ import annotations

import dataclasses
import math

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import modalctl
# internal: actuated_plant builds the Pade reference loop by hand, and the
# default grid is checked on its own
from modalctl.loop.actuators import actuated_plant
from modalctl.analysis.margins import margin_frequencies


@pytest.fixture(scope="module")
def design(six):
    return modalctl.mimsc(six, 2, 1e5, 1e5, 0.1)


@pytest.fixture(scope="module")
def kf(six, design):
    S = modalctl.sensors(six, ["a[2]", "a[5]"], 1e-5)
    return modalctl.kalman_filter(design, S, S0=0.0159)


# ----------------------------------------------------------------------
# delay margin
# ----------------------------------------------------------------------
@settings(max_examples=25, deadline=None)
@given(st.floats(0.1, 50.0), st.floats(1.05, 20.0))
def test_delay_margin_first_order_analytic(a, ratio):
    # L = k / (s + a), k > a: |L(jw)| = 1 at w = sqrt(k^2 - a^2), arg L = -atan(w / a)
    k = ratio * a
    dm = modalctl.delay_margin(ct.tf([k], [1.0, a]))
    w = math.sqrt(k * k - a * a)
    assert dm.frequency == pytest.approx(w, rel=1e-9)
    assert dm.delay == pytest.approx((math.pi - math.atan(w / a)) / w, rel=1e-9)


def test_delay_margin_infinite_without_crossing():
    dm = modalctl.delay_margin(ct.tf([0.5], [1.0, 1.0]))
    assert dm.delay == math.inf and math.isnan(dm.frequency)


def test_delay_margin_one_dof_structure():
    # One DOF, L(s) = (k1 + k2 s) b / (s^2 + 2 xi w0 s + w0^2): the crossings
    # solve a quadratic in w^2, independently of the grid and the root finder.
    s = modalctl.shear_building(2e5, 4e7, n=1, damping=modalctl.modal_damping(0.02))
    c = modalctl.mimsc(s, 1, 1e8, 1e8, 1e-2)
    dm = modalctl.delay_margin(s, c)
    P = modalctl.plant(s)
    A, b = np.asarray(P.A), np.asarray(P.B)[:, 0]
    k1, k2 = np.asarray(c.K)[0]
    kk, cc, bb = -A[1, 0], -A[1, 1], b[1]
    # |bb (k1 + j k2 w)|^2 = (kk - w^2)^2 + (cc w)^2, a quadratic in x = w^2
    roots = np.roots([1.0, cc * cc - 2 * kk - (bb * k2) ** 2, kk * kk - (bb * k1) ** 2])
    taus = []
    for x in roots[(abs(roots.imag) < 1e-9) & (roots.real > 0)].real:
        w = math.sqrt(x)
        lam = bb * (k1 + 1j * k2 * w) / (kk - w * w + 1j * cc * w)
        taus.append((((math.pi + np.angle(lam)) % (2 * math.pi)) / w, w))
    assert taus, "the design must reach |L| = 1"
    tau, w = min(taus)
    assert dm.delay == pytest.approx(tau, rel=1e-9)
    assert dm.frequency == pytest.approx(w, rel=1e-9)


def _pade_unstable(structure, controller, actuator, d, estimator=None):
    """Is the loop with the delay d (Pade, order 8) unstable? Built by hand."""
    sensors = None if estimator is None else estimator.sensors
    P = actuated_plant(modalctl.plant(structure, sensors=sensors), structure.m, actuator,
                       d, pade_order=8)
    K = controller.feedback_block(outputs="u_cmd") if estimator is None else \
        modalctl.output_feedback(controller, estimator, outputs="u_cmd", applied="u")
    loop = ct.interconnect([P, K], inputs="ag", outputs="z[0]", check_unused=False)
    return float(np.max(loop.poles().real)) >= 0


@pytest.fixture(scope="module")
def spill():
    # three actuators, one controlled mode, two accelerometers: control and
    # observation spillover make the estimator's margin far smaller
    b = modalctl.examples.six_story(actuators=[1, 3, 5])
    with pytest.warns(modalctl.SpilloverWarning):
        c = modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)
    kf = modalctl.kalman_filter(c, modalctl.sensors(b, ["a[2]", "a[5]"], 1e-5), S0=0.0159)
    return b, c, kf


@pytest.mark.parametrize("case", ["full state", "actuator", "estimator"])
def test_delay_margin_against_pade_bisection(six, design, spill, case):
    act, est, s, c = None, None, six, design
    if case == "actuator":
        act = modalctl.first_order_actuator(0.01)
    elif case == "estimator":
        s, c, est = spill
    dm = modalctl.delay_margin(s, c, actuator=act, estimator=est)
    assert 0 < dm.delay < 1
    lo, hi = 0.5 * dm.delay, 1.5 * dm.delay
    assert not _pade_unstable(s, c, act, lo, est) and _pade_unstable(s, c, act, hi, est)
    while hi - lo > 1e-6 * dm.delay:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _pade_unstable(s, c, act, mid, est) else (mid, hi)
    # the Pade approximation of order 8 is accurate to far better than this
    # at omega tau ~ 2 rad
    assert dm.delay == pytest.approx(0.5 * (lo + hi), rel=1e-5)


def test_delay_option_is_treated_exactly(six, design):
    act = modalctl.first_order_actuator(0.01)
    base = modalctl.delay_margin(six, design, actuator=act)
    more = modalctl.delay_margin(six, design, actuator=act, delay=0.2 * base.delay)
    assert more.delay == pytest.approx(0.8 * base.delay, rel=1e-12)
    assert more.frequency == base.frequency
    with pytest.raises(ValueError, match="with the delay .* the loop is unstable"):
        modalctl.delay_margin(six, design, actuator=act, delay=1.2 * base.delay)


def test_delay_margin_common_delay_sees_eigenvalues_only(six, design, kf, spill):
    # The estimator is fed the force applied: along the controller's own
    # allocation the estimate is exact, so the eigenvalues of L(jw), and
    # with them the margin for a common delay, are the full-state ones.
    a = modalctl.delay_margin(six, design)
    b = modalctl.delay_margin(six, design, estimator=kf)
    assert b.delay == pytest.approx(a.delay, rel=1e-7)
    # with control spillover (three actuators) the estimate is not exact
    # along P and the estimator's margin is far smaller
    s, c, est = spill
    full, with_est = modalctl.delay_margin(s, c), modalctl.delay_margin(s, c, estimator=est)
    assert with_est.delay < 0.5 * full.delay


def test_delay_margin_feedthrough_of_modulus_one_is_zero():
    # 1 + 1.5 e^{-s tau} = 0 has roots with Re s = ln(1.5) / tau > 0 for every tau > 0
    dm = modalctl.delay_margin(ct.ss([[-1.0]], [[1.0]], [[0.1]], [[1.5]]))
    assert dm == modalctl.DelayMargin(0.0, math.inf)


def test_delay_margin_unstable_nominal_loop():
    with pytest.raises(ValueError, match=r"needs a stable nominal loop: the closed loop "
                                         r"has the pole 0\.5"):
        modalctl.delay_margin(ct.tf([0.5], [1.0, -1.0]))


def test_delay_margin_discrete_analytic():
    # L = 0.9 / (z - 0.5): |L| = 1 at cos(w T) = 0.44, arg L = -arg(e^{jwT} - 0.5)
    T = 0.1
    dm = modalctl.delay_margin(ct.tf([0.9], [1.0, -0.5], T))
    wT = math.acos(0.44)
    arg = -math.atan2(math.sin(wT), math.cos(wT) - 0.5)
    assert dm.frequency == pytest.approx(wT / T, rel=1e-10)
    assert dm.delay == pytest.approx((math.pi + arg) / (wT / T), rel=1e-10)
    assert dm.sample_time == T and dm.samples == pytest.approx(dm.delay / T)
    # whole samples: one extra sample stable, two unstable (z^-N L closed)
    assert np.max(np.abs(np.roots([1.0, -0.5, 0.9]))) < 1
    assert np.max(np.abs(np.roots([1.0, -0.5, 0.0, 0.9]))) > 1
    assert "samples of T=0.1 s" in repr(dm) and "samples" in dm._repr_html_()


@pytest.mark.parametrize("with_estimator", [False, True])
def test_delay_margin_of_sampled_loop_against_extra_samples(six, design, kf,
                                                            with_estimator):
    # N whole samples of extra delay (the exact sampled loop of loop_transfer's
    # delay option): N T < tau stable, N T > tau unstable
    T, act = 0.004, modalctl.first_order_actuator(0.01)
    est = kf if with_estimator else None
    dm = modalctl.delay_margin(six, design, estimator=est, sample_time=T, actuator=act)
    assert 0 < dm.delay < math.inf and 0 < dm.frequency < math.pi / T

    def radius(d):
        L = modalctl.loop_transfer(six, design, estimator=est, sample_time=T,
                                   actuator=act, delay=d)
        A, B, C = (np.asarray(x) for x in (L.A, L.B, L.C))   # D = 0: u_in = -u_out
        return np.max(np.abs(np.linalg.eigvals(A - B @ C)))
    N = math.floor(dm.samples)
    assert radius(N * T) < 1 < radius((N + 1) * T)
    if with_estimator:
        # between whole samples (the exact fractional delay) it is close too
        assert radius(dm.delay * (1 - 1e-4)) < 1 < radius(dm.delay * (1 + 1e-4))
    # a delay given as an option is part of L: the margin is what can be added
    more = modalctl.delay_margin(six, design, estimator=est, sample_time=T,
                                 actuator=act, delay=2 * T)
    assert more.delay == pytest.approx(dm.delay - 2 * T, rel=1e-3)


def test_delay_margin_of_sampled_loop_converges_to_continuous(six, design):
    cont = modalctl.delay_margin(six, design)
    gaps = [abs(modalctl.delay_margin(six, design, sample_time=T).delay - cont.delay)
            for T in (2e-3, 1e-3, 5e-4)]
    assert gaps[2] < gaps[1] < gaps[0] and gaps[2] < 0.02 * cont.delay


def test_delay_margin_result():
    dm = modalctl.DelayMargin(0.1, 20.0)
    assert "0.1 s" in repr(dm) and "20 rad/s" in repr(dm)
    assert "0.1 s" in dm._repr_html_()
    with pytest.raises(dataclasses.FrozenInstanceError):
        dm.delay = 1.0


# ----------------------------------------------------------------------
# disk margins
# ----------------------------------------------------------------------
def _siso_disk(alpha):
    """Gain (dB) and phase (degrees) margins of a skew-0 disk of size alpha."""
    gm = math.inf if alpha >= 2 else 20 * math.log10((2 + alpha) / (2 - alpha))
    return gm, math.degrees(2 * math.atan(alpha / 2))


def test_disk_margins_siso_closed_forms():
    # L = k w0^2 / (s^2 + 2 xi w0 s + w0^2): alpha = min 1 / |S - 1/2| on a fine grid
    L = ct.tf([3.0 * 100.0], [1.0, 2 * 0.05 * 10.0, 100.0])
    r = modalctl.disk_margins(L)
    w = np.linspace(0.1, 100.0, 200001)
    S = 1.0 / (1.0 + L(1j * w))
    alpha = 1.0 / np.abs(S - 0.5)
    k = int(np.argmin(alpha))
    assert r.disk_margin == pytest.approx(alpha[k], rel=1e-4)
    assert r.frequency == pytest.approx(w[k], rel=1e-3)
    gm, pm = _siso_disk(r.disk_margin)
    assert r.gain_margin == pytest.approx(gm, rel=1e-9)
    assert r.phase_margin == pytest.approx(pm, rel=1e-9)
    assert r.loop_disk_margin[0] == pytest.approx(r.disk_margin, rel=1e-6)


def test_disk_margins_decoupled_loops():
    La = ct.tf([300.0], [1.0, 1.0, 100.0])
    Lb = ct.tf([2.0], [1.0, 1.0])
    L = ct.append(ct.ss(La), ct.ss(Lb))
    r = modalctl.disk_margins(L)
    ra, rb = modalctl.disk_margins(La, omega=r.omega), modalctl.disk_margins(Lb, omega=r.omega)
    np.testing.assert_allclose(r.loop_disk_margin, [ra.disk_margin, rb.disk_margin],
                               rtol=1e-6)
    assert r.disk_margin == pytest.approx(min(ra.disk_margin, rb.disk_margin), rel=1e-6)


def test_disk_margins_of_structure(six, design, kf):
    r = modalctl.disk_margins(six, design, estimator=kf)
    assert r.channels == tuple(f"u_in[{j}]" for j in range(six.m))
    assert r.loop_disk_margin.shape == (six.m,)
    # the simultaneous margin is never larger than any loop-at-a-time one
    assert r.disk_margin <= r.loop_disk_margin.min() * (1 + 1e-9)
    assert 0 < r.gain_margin < math.inf and 0 < r.phase_margin < 90
    L = modalctl.loop_transfer(six, design, estimator=kf)
    # the grid's worst, refined between grid points: never above it, and
    # control.disk_margins' value at the critical frequency
    near = r.omega[np.abs(r.omega / r.frequency - 1) < 0.05]
    grid = ct.disk_margins(L, near)[0]
    assert grid * (1 - 1e-3) < r.disk_margin <= grid
    dm, gm, pm = ct.disk_margins(L, np.array([r.frequency]))
    assert (r.disk_margin, r.gain_margin, r.phase_margin) == pytest.approx((dm, gm, pm),
                                                                          rel=1e-9)
    # loop at a time: channel 2 broken, the others closed
    E = np.eye(six.m)
    E[2, 2] = 0.0
    L2 = ct.feedback(L, E)[2, 2]
    w = np.linspace(0.99, 1.01, 101) * r.loop_frequency[2]
    assert ct.disk_margins(L2, w)[0] == pytest.approx(r.loop_disk_margin[2], rel=1e-6)
    dm, gm, pm = ct.disk_margins(L2, np.array([r.loop_frequency[2]]))
    assert (r.loop_gain_margin[2], r.loop_phase_margin[2]) == pytest.approx((gm, pm),
                                                                            rel=1e-9)


def test_disk_margins_sampled_loop(six, design, kf):
    r = modalctl.disk_margins(six, design, sample_time=1e-3)
    assert r.omega.max() < math.pi / 1e-3
    assert r.disk_margin > 0
    with pytest.raises(ValueError, match="Nyquist frequency"):
        modalctl.disk_margins(six, design, sample_time=1e-3, omega=[1.0, 4000.0])
    # with the discrete Kalman filter: the structured singular value of
    # S - I/2 with S = (I + L(z))^-1 from a plain solve at z = e^{j w T}
    # (control.disk_margins evaluates S from the realisation of
    # feedback(I, L), which is ill-conditioned here: cond(zI - A) ~ 1e17)
    from slycot import ab13md
    T = 2e-3
    L = modalctl.loop_transfer(six, design, estimator=kf, sample_time=T)
    r = modalctl.disk_margins(L)
    A, B, C = (np.asarray(x) for x in (L.A, L.B, L.C))
    z = np.exp(1j * r.frequency * T)
    Sz = np.linalg.inv(np.eye(six.m) + C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B))
    mu = ab13md(Sz - 0.5 * np.eye(six.m), np.ones(six.m, dtype=int),
                np.full(six.m, 2, dtype=int))[0]
    assert r.disk_margin == pytest.approx(1.0 / mu, rel=1e-4)   # ab13md: a bound
    j = 2
    zj = np.exp(1j * r.loop_frequency[j] * T)
    Sj = np.linalg.inv(np.eye(six.m) + C @ np.linalg.solve(zj * np.eye(A.shape[0]) - A, B))
    assert r.loop_disk_margin[j] == pytest.approx(1.0 / abs(Sj[j, j] - 0.5), rel=1e-9)


def test_disk_margins_of_a_discrete_loop_equal_python_control():
    L = ct.ss(ct.tf([0.9], [1.0, -0.5], 0.1))
    r = modalctl.disk_margins(L)
    w = r.omega
    dm, gm, pm = ct.disk_margins(L, w, skew=0.0)
    assert r.disk_margin == pytest.approx(dm, rel=1e-6)
    assert r.gain_margin == pytest.approx(gm, rel=1e-5)
    assert r.phase_margin == pytest.approx(pm, rel=1e-5)


def test_disk_margins_result_display(six, design):
    r = modalctl.disk_margins(six, design)
    # full-state MIMSC with an actuator at every floor: alpha is 2 to
    # round-off, reported as 2 with an infinite gain margin (not ~200 dB)
    assert r.disk_margin == 2.0 and r.gain_margin == math.inf and r.phase_margin == 90.0
    text = repr(r)
    assert "gain margin (dB)" in text and "phase margin (deg)" in text
    assert "frequency (rad/s)" in text and "u_in[5]" in text
    assert "<table>" in r._repr_html_() and "u_in[0]" in r._repr_html_()
    assert len(r.rows()) == six.m + 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.disk_margin = 1.0


def test_default_grid(six, design):
    L = modalctl.loop_transfer(six, design)
    w = margin_frequencies(L)
    omega = modalctl.modal_analysis(six).omega
    assert w[0] == pytest.approx(0.1 * omega.min(), rel=1e-2)
    assert w[-1] == pytest.approx(10 * omega.max(), rel=1e-2)
    assert np.all(np.diff(w) > 0)
    # densified around the lightly damped first mode
    p = L.poles()
    p0 = p[np.argmin(np.abs(p))]
    near = w[np.abs(w - abs(p0.imag)) < 2 * abs(p0.real)]
    assert near.size >= 8


def test_disk_margins_errors(six, design):
    with pytest.raises(TypeError, match="give no controller or options"):
        modalctl.disk_margins(ct.tf([1.0], [1.0, 1.0]), design)
    with pytest.raises(ValueError, match="must be square"):
        modalctl.disk_margins(ct.ss([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]]))
    with pytest.raises(ValueError, match="needs a stable nominal loop"):
        modalctl.disk_margins(ct.tf([0.5], [1.0, -1.0]))
    with pytest.raises(ValueError, match="omega must hold finite frequencies"):
        modalctl.disk_margins(ct.tf([1.0], [1.0, 1.0]), omega=[-1.0, 1.0])
    with pytest.raises(ValueError, match="non-empty 1-D"):
        modalctl.disk_margins(ct.tf([1.0], [1.0, 1.0]), omega=[])


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_simultaneous_margin_is_the_grid_minimum(seed):
    # the pruning by 1 / sigma_max(S - I/2) never skips the grid's minimum
    rng = np.random.default_rng(seed)
    A = np.diag(-rng.uniform(0.05, 0.5, 4)) + np.diag(rng.uniform(1, 10, 3), 1) \
        - np.diag(rng.uniform(1, 10, 3), -1)
    L = ct.ss(A, rng.normal(size=(4, 2)), rng.normal(size=(2, 4)), np.zeros((2, 2)))
    try:
        r = modalctl.disk_margins(L)
    except ValueError:
        return          # an unstable closed loop: no margin to compare
    # (the refinement between grid points may only lower it)
    assert 0 < r.disk_margin <= ct.disk_margins(L, r.omega)[0] * (1 + 1e-12)


def test_large_loop_response_by_eigenvectors():
    # _Response evaluates loops above 60 states by A's eigenvectors; it must
    # equal python-control's own frequency response
    # internal: the evaluator itself is tested
    from modalctl.analysis.margins import _Response
    b = modalctl.shear_building(3.456e5, 3.4e8, n=40, actuators=[0, 20],
                                damping=modalctl.modal_damping(0.02))
    with pytest.warns(modalctl.SpilloverWarning):
        c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    L = modalctl.loop_transfer(b, c, actuator=modalctl.first_order_actuator(0.01))
    resp = _Response(L)
    assert resp.modal is not None
    w = np.array([0.3, 2.6, 17.0, 140.0])
    ref = np.asarray(L(1j * w, squeeze=False))
    np.testing.assert_allclose(resp(w), ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())


def test_sampled_margins_converge_to_continuous(six, design):
    # the hold adds about T/2 of delay: the sampled margins approach the
    # continuous loop's (delay by Pade) as T shrinks
    act = modalctl.first_order_actuator(0.01)
    cont = modalctl.disk_margins(six, design, actuator=act, delay=0.005)
    errors = [abs(modalctl.disk_margins(six, design, actuator=act, delay=0.005,
                                        sample_time=T).disk_margin - cont.disk_margin)
              for T in (2e-3, 5e-4)]
    assert errors[1] < errors[0] and errors[1] < 0.01 * cont.disk_margin
