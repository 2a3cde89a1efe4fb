"""closed_loop with actuator dynamics, a delay and force limits (loop/implemented.py)."""

import warnings

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import linear_sum_assignment

import modalctl as mc
# internal: the signal-name helper, to spell the expected names
from modalctl._core.signals import signal_names

GM = mc.band_limited_white_noise(0.0159, 10.0, 4.0, 0.01, seed=0)


@pytest.fixture(scope="module")
def design(six):
    return mc.mimsc(six, 2, 1e5, 1e5, 0.1)


@pytest.fixture(scope="module")
def kf(six, design):
    S = mc.sensors(six, ["a[2]", "a[5]"], 1e-5)
    return mc.kalman_filter(design, S, S0=0.0159, process_noise=1e-3)


def _bank(siso, m, inputs, outputs):
    """m copies of a SISO block on named channels (for the hand-built loops)."""
    sys = ct.append(*([ct.ss(siso)] * m))
    return ct.ss(sys.A, sys.B, sys.C, sys.D, inputs=signal_names(inputs, m),
                 outputs=signal_names(outputs, m))


def _pade(delay, m, order=5):
    num, den = ct.pade(delay, order)
    return _bank(ct.tf(num, den), m, "u_cmd", "u_del")


def _same_poles(a, b, rtol=1e-8):
    """Equal pole sets, paired by a minimum-distance assignment (a sort would
    pair repeated poles' conjugates differently)."""
    pa, pb = np.asarray(a, dtype=complex), np.asarray(b, dtype=complex)
    assert pa.shape == pb.shape
    rows, cols = linear_sum_assignment(np.abs(pa[:, None] - pb[None, :]))
    np.testing.assert_allclose(pa[rows], pb[cols], rtol=rtol,
                               atol=1e-8 * np.max(np.abs(pb)))


def _uncontrolled_pole_shift(loop, structure, controller):
    """Largest relative distance of an uncontrolled mode's pole from the loop's poles."""
    free = np.sort_complex(mc.closed_loop(structure, method="direct").poles())
    omega = controller.modal_model.omega[list(controller.modes)]
    poles = loop.poles()
    return max(np.min(np.abs(poles - q)) / abs(q) for q in free
               if not np.any(np.isclose(abs(q), omega, rtol=1e-6)))


# ----------------------------------------------------------------------
# equal to hand-built interconnects
# ----------------------------------------------------------------------
def test_full_state_loop_with_actuators_equals_interconnect(six, design):
    act = mc.first_order_actuator(0.01)
    cl = mc.closed_loop(six, design, actuator=act, method="direct")
    ref = ct.interconnect([mc.plant(six), design.feedback_block(outputs="u_cmd"),
                           _bank(act, 6, "u_cmd", "u")], inputs="ag",
                          outputs=cl.output_labels, check_unused=False)
    assert isinstance(cl, mc.StateSpaceLoop) and cl.is_linear
    assert cl.output_labels[-12:] == signal_names("u", 6) + signal_names("u_cmd", 6)
    _same_poles(cl.poles(), ref.poles())
    w = np.logspace(0, 2, 15)
    np.testing.assert_allclose(cl.frequency_response(w).frdata,
                               ref.frequency_response(w).frdata, rtol=1e-8, atol=1e-6)


def test_estimator_loop_with_actuators_and_delay_equals_interconnect(six, design, kf):
    act = mc.first_order_actuator(0.01)
    cl = mc.closed_loop(six, design, estimator=kf, actuator=act, delay=0.004,
                        method="direct")
    K = mc.output_feedback(design, kf, outputs="u_cmd", applied="u")
    ref = ct.interconnect([mc.plant(six, sensors=kf.sensors), K, _pade(0.004, 6),
                           _bank(act, 6, "u_del", "u")], inputs=cl.input_labels,
                          outputs=cl.output_labels, check_unused=False)
    assert isinstance(cl, mc.DelayedLoop)
    assert cl.input_labels == ["ag", "noise[0]", "noise[1]"]
    assert cl.output_labels[-2:] == ["y[0]", "y[1]"]
    assert cl.nstates == 12 + 6 + 30 + kf.n_states
    _same_poles(cl.poles(), ref.poles())


def test_user_mimo_actuator_equals_interconnect(six, design):
    # a 6 x 6 second-order actuator with DC gain 1 (coupled through its B)
    rng = np.random.default_rng(3)
    A = -np.diag(rng.uniform(50, 150, 6))
    act = ct.ss(A, -A, np.eye(6), np.zeros((6, 6)))
    cl = mc.closed_loop(six, design, actuator=act, method="direct")
    named = ct.ss(act.A, act.B, act.C, act.D, inputs=signal_names("u_cmd", 6),
                  outputs=signal_names("u", 6))
    ref = ct.interconnect([mc.plant(six), design.feedback_block(outputs="u_cmd"), named],
                          inputs="ag", outputs=cl.output_labels, check_unused=False)
    _same_poles(cl.poles(), ref.poles())


def test_ideal_actuators_and_zero_delay_give_the_plain_loop(six, design):
    cl = mc.closed_loop(six, design, delay=0.0, method="direct")
    plain = mc.closed_loop(six, design, method="direct")
    _same_poles(cl.poles(), plain.poles(), rtol=1e-10)
    np.testing.assert_allclose(cl.select("u").D, 0.0)
    sim, ref = mc.simulate(cl, GM), mc.simulate(plain, GM)
    np.testing.assert_allclose(sim.group("u"), ref.group("u"), rtol=1e-9, atol=1e-6)
    np.testing.assert_array_equal(sim.group("u"), sim.group("u_cmd"))


def test_uncontrolled_with_options_is_the_structure(six):
    cl = mc.closed_loop(six, None, actuator=mc.first_order_actuator(0.01), delay=0.01,
                        force_limit=1e3, method="direct")
    assert cl.is_linear and cl.nstates == 12
    assert cl.output_labels[-6:] == signal_names("u_cmd", 6)
    _same_poles(cl.poles(), mc.closed_loop(six, method="direct").poles(), rtol=1e-12)
    assert np.all(mc.simulate(cl, GM).group("u_cmd") == 0)


def test_the_modal_route_of_a_modal_filter_is_the_loop_on_the_modes(six, design):
    # (its agreement with the dense loop: tests/test_modal_saturated.py)
    mf = mc.modal_filter(design, mc.sensors(six, ["z[2]", "z[5]", "v[2]", "v[5]"], 1e-5))
    cl = mc.closed_loop(six, design, estimator=mf, actuator=mc.first_order_actuator(0.01),
                        method="modal")
    assert isinstance(cl, mc.StateSpaceLoop) and cl.state_labels[0] == "q[0]"
    assert cl.input_labels == ["ag"] + [f"noise[{k}]" for k in range(4)]
    assert cl.sensors is mf.sensors


def test_auto_takes_the_dense_route(six, design):
    cl = mc.closed_loop(six, design, actuator=mc.first_order_actuator(0.01))
    assert isinstance(cl, mc.StateSpaceLoop)


# ----------------------------------------------------------------------
# stability: always checked
# ----------------------------------------------------------------------
def test_a_slow_actuator_destabilises_and_warns(six):
    # a lightly damped 2nd-order actuator (50 rad/s, 20 %) under high gains
    strong = mc.mimsc(six, 3, 1e7, 1e7, 1e-4)
    with pytest.warns(mc.StabilityWarning, match="with its actuators is not"):
        mc.closed_loop(six, strong, actuator=ct.tf([2500.0], [1.0, 20.0, 2500.0]),
                       method="direct")


def test_a_long_delay_destabilises_and_warns(six):
    strong = mc.mimsc(six, 3, 1e7, 1e7, 1e-4)
    with pytest.warns(mc.StabilityWarning, match=r"delay \(Pade\)"):
        mc.closed_loop(six, strong, delay=0.2, method="direct")


def test_a_mild_implementation_does_not_warn(six, design):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mc.closed_loop(six, design, actuator=mc.first_order_actuator(0.005),
                       delay=0.002, method="direct")


# ----------------------------------------------------------------------
# MIMSC's block-triangular property
# ----------------------------------------------------------------------
@pytest.mark.parametrize("options", [
    dict(actuator=mc.first_order_actuator(0.01)),
    dict(delay=0.01),
    dict(actuator=mc.first_order_actuator(0.01), delay=0.005),
    dict(actuator=ct.tf([1.0], [1e-4, 0.014, 1.0])),        # identical 2nd order
])
def test_mimsc_block_triangular_survives_identical_actuators_and_delay(six, design, kf,
                                                                       options):
    # With an estimator the uncontrolled modes feed the controller (observation
    # spillover); MIMSC keeps them undriven (no control spillover), so their
    # poles are those of the uncontrolled structure.
    loop = mc.closed_loop(six, design, estimator=kf, method="direct", **options)
    assert _uncontrolled_pole_shift(loop, six, design) < 1e-9


def test_mimsc_block_triangular_does_not_survive_per_actuator_lags(six, design, kf):
    lags = mc.first_order_actuator([0.01, 0.02, 0.03, 0.01, 0.02, 0.05])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.StabilityWarning)
        loop = mc.closed_loop(six, design, estimator=kf, actuator=lags, method="direct")
    assert _uncontrolled_pole_shift(loop, six, design) > 1e-3


def test_per_actuator_lags_cause_control_spillover(six, design):
    # full-state MIMSC: the uncontrolled modes are driven (their modal
    # response to ag changes) only when the actuators differ
    mm = mc.modal_analysis(six)
    filt = (np.asarray(six.M @ mm.Phi).T / mm.m_star[:, None])[2:]   # uncontrolled modes
    w = np.linspace(5.0, 60.0, 12)

    def modes(loop):
        return filt @ loop.frequency_response(w, outputs="z").frdata[:, 0, :]

    free = modes(mc.closed_loop(six, method="direct"))
    same = modes(mc.closed_loop(six, design, actuator=mc.first_order_actuator(0.02),
                                method="direct"))
    lags = modes(mc.closed_loop(six, design, method="direct",
                                actuator=mc.first_order_actuator([0.01, 0.02, 0.03,
                                                                  0.01, 0.02, 0.05])))
    # (the projection onto a higher mode cancels most of z: the frequency
    # response of the loop, with states in m and N, carries ~1e-9 of z)
    assert np.max(np.abs(same - free) / np.abs(free)) < 1e-3
    assert np.max(np.abs(lags - free) / np.abs(free)) > 0.1


# ----------------------------------------------------------------------
# the delay: Pade for LTI analysis, exact in simulation
# ----------------------------------------------------------------------
def test_delayed_loop_says_its_poles_are_pade(six, design):
    cl = mc.closed_loop(six, design, delay=0.01, pade_order=3, method="direct")
    assert cl.delay == 0.01 and cl.pade_order == 3
    assert cl.delay_approximation == "Pade order 3"
    assert cl.nstates == 12 + 18
    assert "Pade" in type(cl).poles.__doc__


def test_pade_order_changes_the_lti_model(six, design):
    p3 = mc.closed_loop(six, design, delay=0.01, pade_order=3, method="direct")
    p5 = mc.closed_loop(six, design, delay=0.01, method="direct")
    assert p5.nstates - p3.nstates == 12


def test_exact_delay_simulation_converges_at_second_order(six, design):
    cl = mc.closed_loop(six, design, actuator=mc.first_order_actuator(0.01),
                        delay=0.007, method="direct")
    t, ag = GM.time, GM.acceleration
    z = {p: np.asarray(cl.time_response(t, ag, "z[5]", substeps=p).y)[0]
         for p in (2, 4, 8, 32)}
    e2, e4, e8 = (np.max(np.abs(z[p] - z[32])) for p in (2, 4, 8))
    assert e4 < e2 / 2.5 and e8 < e4 / 2.5           # ~ 4 per halving
    assert e2 < 1e-3 * np.max(np.abs(z[32]))


def test_exact_delay_agrees_with_pade(six, design):
    cl = mc.closed_loop(six, design, actuator=mc.first_order_actuator(0.01),
                        delay=0.004, method="direct")
    exact = mc.simulate(cl, GM)
    pade = cl.time_response(GM.time, GM.acceleration, exact_delay=False)
    z = exact.group("z")
    np.testing.assert_allclose(np.asarray(pade.y)[:6], z, atol=1e-3 * np.max(np.abs(z)))
    np.testing.assert_allclose(exact.group("u"), np.asarray(pade.y)[24:30],
                               atol=2e-3 * np.max(np.abs(exact.group("u"))))


def test_exact_delay_shifts_the_applied_force(six):
    # ideal actuators: u(t) = u_cmd(t - delay) on the grid when the delay is
    # a multiple of the step
    c = mc.mimsc(six, 1, 1e5, 1e5, 0.1)
    r = mc.simulate(mc.closed_loop(six, c, delay=0.03, method="direct"), GM)
    np.testing.assert_allclose(r.group("u")[:, 3:], r.group("u_cmd")[:, :-3],
                               rtol=1e-9, atol=1e-9 * np.max(np.abs(r.group("u"))))
    assert np.all(r.group("u")[:, :3] == 0)


def test_substeps_must_keep_the_step_below_the_delay(six, design):
    cl = mc.closed_loop(six, design, delay=0.002, method="direct")
    with pytest.raises(ValueError, match="at most the delay"):
        cl.time_response(GM.time, GM.acceleration, substeps=2)


# ----------------------------------------------------------------------
# force limits
# ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def linear_run(six, design):
    loop = mc.closed_loop(six, design, actuator=mc.first_order_actuator(0.01),
                          method="direct")
    return mc.simulate(loop, GM)


def test_saturated_loop_interface(six, design, linear_run):
    loop = mc.closed_loop(six, design, actuator=mc.first_order_actuator(0.01),
                          force_limit=5e4, method="direct")
    assert isinstance(loop, mc.SaturatedLoop) and isinstance(loop, mc.ClosedLoop)
    assert not loop.is_linear and loop.dt == 0 and loop.modal_model is None
    assert loop.output_labels == list(linear_run.labels)
    np.testing.assert_array_equal(loop.force_limit, np.full(6, 5e4))
    assert "5e+04" in repr(loop) or "50000" in repr(loop)
    for call in (loop.poles, loop.h2_norm, lambda: loop.frequency_response([1.0]),
                 loop.to_statespace):
        with pytest.warns(mc.SaturationWarning, match="without its force limits"):
            call()
    with pytest.warns(mc.SaturationWarning):
        _same_poles(loop.poles(), loop.linear.poles(), rtol=1e-14)


def test_limit_above_the_peak_equals_the_linear_loop(six, design, linear_run):
    peak = linear_run.peak_of("u_cmd").max()
    loop = mc.closed_loop(six, design, actuator=mc.first_order_actuator(0.01),
                          force_limit=1.01 * peak, method="direct")
    r = mc.simulate(loop, GM)
    np.testing.assert_allclose(r.y, linear_run.y, rtol=1e-9,
                               atol=1e-9 * np.max(np.abs(linear_run.y)))
    np.testing.assert_array_equal(r.time_saturated, np.zeros(6))


def test_first_order_actuator_keeps_the_force_within_the_limit(six, design, linear_run):
    peaks = linear_run.peak_of("u_cmd")
    limit = 0.3 * peaks.max()
    loop = mc.closed_loop(six, design, actuator=mc.first_order_actuator(0.01),
                          force_limit=limit, method="direct")
    r = mc.simulate(loop, GM)
    # within the limit at every sample (the actuator states are projected onto
    # their exact bound, loop/saturation.py), to round-off
    assert np.max(np.abs(r.group("u"))) <= limit * (1 + 1e-9)
    assert np.max(np.abs(r.group("u_cmd"))) > 1.2 * limit      # it did saturate
    sat = r.time_saturated
    assert sat.shape == (6,) and np.all(sat >= 0) and sat.max() > 0.1
    # actuators whose linear command stayed below the limit never saturate
    assert np.all(sat[peaks < 0.25 * peaks.max()] == 0)
    assert np.all(sat <= GM.time[-1])


def test_per_actuator_limits_and_the_delay(six, design, linear_run):
    limits = 0.4 * linear_run.peak_of("u_cmd")
    loop = mc.closed_loop(six, design, actuator=mc.first_order_actuator(0.01),
                          delay=0.005, force_limit=limits, method="direct")
    r = mc.simulate(loop, GM)
    assert np.all(np.max(np.abs(r.group("u")), axis=1) <= limits * (1 + 1e-9))
    assert np.all(r.time_saturated > 0)


def test_saturated_simulation_converges(six, design, linear_run):
    limit = 0.3 * linear_run.peak_of("u_cmd").max()
    loop = mc.closed_loop(six, design, actuator=mc.first_order_actuator(0.01),
                          force_limit=limit, method="direct")
    z = {}
    for p in (1, 2, 4, 16):
        loop.substeps = p
        z[p] = np.asarray(loop.time_response(GM.time, GM.acceleration, "z[5]").y)[0]
    e1, e2, e4 = (np.max(np.abs(z[p] - z[16])) for p in (1, 2, 4))
    assert e4 < e2 < e1 < 1e-3 * np.max(np.abs(z[16]))


def test_saturated_select_and_outputs(six, design):
    loop = mc.closed_loop(six, design, actuator=mc.first_order_actuator(0.01),
                          force_limit=3e4, method="direct")
    sub = loop.select(["z[5]", "u"])
    assert sub.output_labels == ["z[5]"] + signal_names("u", 6)
    full = loop.time_response(GM.time, GM.acceleration)
    part = sub.time_response(GM.time, GM.acceleration)
    np.testing.assert_array_equal(np.asarray(part.y)[0],
                                  np.asarray(full.y)[full.output_labels.index("z[5]")])
    assert mc.simulate(sub, GM).time_saturated.shape == (6,)


def test_saturated_estimator_loop_simulates(six, design, kf):
    loop = mc.closed_loop(six, design, estimator=kf, actuator=mc.first_order_actuator(
        0.01), force_limit=2e4, method="direct")
    r = loop.time_response(GM.time, np.vstack([GM.acceleration,
                                               np.zeros((2, GM.time.size))]))
    u = np.asarray(r.y)[[r.output_labels.index(s) for s in signal_names("u", 6)]]
    # heavily saturated (the command up to 33 x the limit): within the limit
    # to round-off at every step (the projection of the actuator states), and
    # the force reaches it
    assert np.max(np.abs(u)) <= 2e4 * (1 + 1e-9)
    assert np.max(np.abs(u)) >= 2e4 * (1 - 1e-6)
    assert loop.sensors is kf.sensors
    peaks = []
    for p in (8, 16, 32):
        loop.substeps = p
        r = loop.time_response(GM.time, np.vstack([GM.acceleration,
                                                   np.zeros((2, GM.time.size))]))
        u = np.asarray(r.y)[[r.output_labels.index(s) for s in signal_names("u", 6)]]
        assert np.max(np.abs(u)) <= 2e4 * (1 + 1e-9)
        peaks.append(np.max(np.abs(np.asarray(r.y)[r.output_labels.index("z[5]")])))
    # the scheme converges as O(h^2) in the step
    assert abs(peaks[1] - peaks[2]) < abs(peaks[0] - peaks[2]) / 2.5


def test_linear_simulation_reports_no_saturation(six, design):
    r = mc.simulate(mc.closed_loop(six, design, method="direct"), GM)
    np.testing.assert_array_equal(r.time_saturated, np.zeros(6))


@settings(max_examples=8, deadline=None)
@given(st.floats(0.05, 2.0), st.floats(0.002, 0.05))
def test_time_saturated_never_exceeds_the_record(scale, tau):
    b = mc.examples.six_story()
    c = mc.mimsc(b, 1, 1e5, 1e5, 0.1)
    gm = mc.band_limited_white_noise(0.0159, 10.0, 1.0, 0.01, seed=1)
    loop = mc.closed_loop(b, c, actuator=mc.first_order_actuator(tau),
                          force_limit=scale * 3e4, method="direct")
    r = mc.simulate(loop, gm)
    assert np.all((r.time_saturated >= 0) & (r.time_saturated <= gm.time[-1] + 1e-12))
    assert np.max(np.abs(r.group("u"))) <= scale * 3e4 * (1 + 1e-9)


def test_saturated_loop_in_the_frequency_tables(six, design, kf):
    loop = mc.closed_loop(six, design, estimator=kf, actuator=mc.first_order_actuator(
        0.01), force_limit=2e4, method="direct")
    with pytest.warns(mc.SaturationWarning):
        value = mc.h2_norm(loop.select("z[5]", "ag"))
    assert value == pytest.approx(loop.linear.select("z[5]", "ag").h2_norm(), rel=1e-12)
    sub = loop.select("z[5]", "ag")
    assert sub.input_labels == ["ag"]
    r = sub.time_response(GM.time, GM.acceleration)
    full = loop.time_response(GM.time, np.vstack([GM.acceleration,
                                                  np.zeros((2, GM.time.size))]))
    np.testing.assert_array_equal(np.asarray(r.y)[0],
                                  np.asarray(full.y)[full.output_labels.index("z[5]")])


def test_above_the_dense_limit_it_says_so(six, design):
    with mc.config.override(dense_plant_limit=5):
        with pytest.raises(NotImplementedError, match="dense route only"):
            mc.closed_loop(six, design, delay=0.01)


def test_delayed_loop_str_says_pade(six, design):
    cl = mc.closed_loop(six, design, delay=0.01, method="direct")
    assert "Pade order 5 in these matrices and the poles" in str(cl)


@settings(max_examples=5, deadline=None)
@given(st.floats(1e-3, 0.05), st.floats(1e-3, 0.02), st.integers(1, 6))
def test_random_actuator_and_delay_equal_interconnect(tau, delay, order):
    b = mc.examples.six_story()
    c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
    act = mc.first_order_actuator(tau)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.StabilityWarning)
        cl = mc.closed_loop(b, c, actuator=act, delay=delay, pade_order=order,
                            method="direct")
    ref = ct.interconnect([mc.plant(b), c.feedback_block(outputs="u_cmd"),
                           _pade(delay, 6, order), _bank(act, 6, "u_del", "u")],
                          inputs="ag", outputs=cl.output_labels, check_unused=False)
    _same_poles(cl.poles(), ref.poles())


def test_delayed_saturated_loop_with_a_high_limit_equals_the_delayed_loop(six, design, kf):
    act = mc.first_order_actuator(0.01)
    lin = mc.closed_loop(six, design, estimator=kf, actuator=act, delay=0.006,
                         method="direct")
    sat = mc.closed_loop(six, design, estimator=kf, actuator=act, delay=0.006,
                         force_limit=1e9, method="direct")
    W = np.vstack([GM.acceleration, np.zeros((2, GM.time.size))])
    a, b = lin.time_response(GM.time, W), sat.time_response(GM.time, W)
    np.testing.assert_array_equal(np.asarray(a.y), np.asarray(b.y))
    low = mc.closed_loop(six, design, estimator=kf, actuator=act, delay=0.006,
                         force_limit=1e4, method="direct")
    r = low.time_response(GM.time, W)
    u = np.asarray(r.y)[[r.output_labels.index(s) for s in signal_names("u", 6)]]
    assert np.max(np.abs(u)) <= 1e4 * (1 + 1e-12) and r.time_saturated.max() > 0


def test_saturated_simulation_against_solve_ivp(six, design):
    # independent check: the clipped loop written as an ODE for scipy's LSODA
    from scipy.integrate import solve_ivp
    gm = mc.band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=0)
    limit, tau = 2.5e4, 0.01
    P = mc.plant(six)
    A, B, K = np.asarray(P.A), np.asarray(P.B), np.asarray(design.K)

    def rhs(t, x):
        s = np.clip(-K @ x[:12], -limit, limit)
        ag = np.interp(t, gm.time, gm.acceleration)
        return np.r_[A @ x[:12] + B[:, :6] @ x[12:] + B[:, 6] * ag, (s - x[12:]) / tau]

    ref = solve_ivp(rhs, (0, gm.time[-1]), np.zeros(18), t_eval=gm.time, method="LSODA",
                    rtol=1e-9, atol=1e-13, max_step=0.005).y
    loop = mc.closed_loop(six, design, actuator=mc.first_order_actuator(tau),
                          force_limit=limit, method="direct")
    r = mc.simulate(loop, gm)
    assert r.time_saturated.max() > 0.1
    peaks = np.max(np.abs(ref[:6]), axis=1)
    np.testing.assert_allclose(r.peak_of("z"), peaks, rtol=1e-4)
    assert np.max(np.abs(r.group("z") - ref[:6])) < 1e-4 * peaks.max()
    assert np.max(np.abs(r.group("u") - ref[12:])) < 1e-2 * limit
