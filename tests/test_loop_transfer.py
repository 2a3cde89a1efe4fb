"""loop_transfer: the loop broken at the actuator inputs (negative feedback)."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import modalctl
# internal: actuated_plant builds the hand-made reference interconnects
from modalctl.loop.actuators import actuated_plant


@pytest.fixture(scope="module")
def design(six):
    return modalctl.mimsc(six, 2, 1e5, 1e5, 0.1)


@pytest.fixture(scope="module")
def kf(six, design):
    S = modalctl.sensors(six, ["a[2]", "a[5]"], 1e-5)
    return modalctl.kalman_filter(design, S, S0=0.0159)


def _same_poles(a, b, rtol=1e-8):
    a, b = np.sort_complex(np.asarray(a)), np.sort_complex(np.asarray(b))
    assert a.shape == b.shape
    # match each pole of a to its nearest in b (sorting alone can pair
    # conjugates or near-equal real parts differently)
    left = list(b)
    for x in a:
        k = int(np.argmin([abs(x - y) for y in left]))
        assert abs(x - left[k]) <= rtol * max(1.0, abs(x)), (x, left[k])
        left.pop(k)


def _closed(L):
    return ct.feedback(L, np.eye(L.ninputs)).poles()


def test_signals_and_states(six, design):
    L = modalctl.loop_transfer(six, design)
    assert L.input_labels == [f"u_in[{j}]" for j in range(six.m)]
    assert L.output_labels == [f"u_out[{j}]" for j in range(six.m)]
    assert L.nstates == 2 * six.n and L.dt == 0


def test_full_state_is_k_resolvent_b(six, design):
    L = modalctl.loop_transfer(six, design)
    P = modalctl.plant(six)
    A, Bu = np.asarray(P.A), np.asarray(P.B)[:, :six.m]
    K = np.asarray(design.K)
    for w in (0.5, 7.5, 22.0, 80.0):
        expected = K @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, Bu)
        np.testing.assert_allclose(L(1j * w), expected, rtol=1e-10,
                                   atol=1e-12 * np.abs(expected).max())


def test_closing_reproduces_closed_loop(six, design, example1):
    for c in (design, example1):
        _same_poles(_closed(modalctl.loop_transfer(six, c)),
                    modalctl.closed_loop(six, c, method="direct").poles())


def test_closing_reproduces_estimator_loop(six, design, kf):
    L = modalctl.loop_transfer(six, design, estimator=kf)
    assert L.nstates == 2 * six.n + kf.n_states
    _same_poles(_closed(L), modalctl.closed_loop(six, design, estimator=kf,
                                                 method="direct").poles())


def test_closing_reproduces_modal_filter_loop(six, design):
    S = modalctl.sensors(six, [f"z[{i}]" for i in range(6)] + [f"v[{i}]" for i in range(6)],
                         1e-8)
    mf = modalctl.modal_filter(design, S)
    L = modalctl.loop_transfer(six, design, estimator=mf)
    _same_poles(_closed(L), modalctl.closed_loop(six, design, estimator=mf,
                                                 method="direct").poles())


@pytest.mark.parametrize("with_estimator", [False, True])
def test_actuators_and_delay_equal_hand_built_loop(six, design, kf, with_estimator):
    act, d = modalctl.first_order_actuator(0.02), 0.01
    m = six.m
    est = kf if with_estimator else None
    L = modalctl.loop_transfer(six, design, estimator=est, actuator=act, delay=d,
                               pade_order=4)
    P = actuated_plant(modalctl.plant(six, sensors=kf.sensors if est else None), m, act,
                       d, pade_order=4)
    K = modalctl.output_feedback(design, kf, outputs="u_cmd", applied="u") if est \
        else design.feedback_block(outputs="u_cmd")
    hand = ct.interconnect([P, K], inputs="ag", outputs="z[5]", check_unused=False)
    assert L.nstates == hand.nstates
    _same_poles(_closed(L), hand.poles())


def test_sampled_converges_to_continuous(six, design):
    exact = modalctl.closed_loop(six, design, method="direct").poles()
    errors = []
    for T in (4e-3, 1e-3, 2.5e-4):
        Ld = modalctl.loop_transfer(six, design, sample_time=T)
        assert Ld.dt == T
        s = np.log(_closed(Ld).astype(complex)) / T
        errors.append(max(min(abs(x - y) for y in exact) for x in s))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 2e-3 * np.abs(exact).max()


def test_sampled_is_zero_order_hold_of_continuous(six, design):
    T = 2e-3
    Ld = modalctl.loop_transfer(six, design, sample_time=T)
    ref = ct.c2d(modalctl.loop_transfer(six, design), T, method="zoh")
    for w in (1.0, 20.0, 300.0):
        np.testing.assert_allclose(Ld(np.exp(1j * w * T)), ref(np.exp(1j * w * T)),
                                   rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("samples", [1, 2])
def test_sampled_whole_sample_delay_is_z_power(six, design, samples):
    T = 2e-3
    Ld = modalctl.loop_transfer(six, design, sample_time=T, delay=samples * T)
    L0 = modalctl.loop_transfer(six, design, sample_time=T)
    assert Ld.nstates == L0.nstates + samples * six.m
    for w in (2.0, 30.0):
        z = np.exp(1j * w * T)
        np.testing.assert_allclose(Ld(z), L0(z) * z ** -samples, rtol=1e-9, atol=1e-12)


def test_sampled_fractional_delay_matches_pade(six, design):
    # ZOH of a continuous loop with a (high-order Pade) delay of 0.4 T.
    T, d = 2e-3, 8e-4
    Ld = modalctl.loop_transfer(six, design, sample_time=T, delay=d)
    ref = ct.c2d(modalctl.loop_transfer(six, design, delay=d, pade_order=8), T, "zoh")
    for w in (1.0, 20.0, 200.0):
        z = np.exp(1j * w * T)
        np.testing.assert_allclose(Ld(z), ref(z), rtol=1e-7,
                                   atol=1e-9 * np.abs(ref(z)).max())


def test_computation_delay_is_one_more_sample(six, design):
    T = 1e-3
    a = modalctl.loop_transfer(six, design, sample_time=T, delay=3e-4,
                               computation_delay=True)
    b = modalctl.loop_transfer(six, design, sample_time=T, delay=1.3e-3)
    z = np.exp(1j * 10.0 * T)
    np.testing.assert_allclose(a(z), b(z), rtol=1e-10)


def test_sampled_with_actuator(six, design):
    act = modalctl.first_order_actuator(0.01)
    T = 1e-3
    Ld = modalctl.loop_transfer(six, design, actuator=act, sample_time=T)
    ref = ct.c2d(modalctl.loop_transfer(six, design, actuator=act), T, "zoh")
    z = np.exp(1j * 15.0 * T)
    np.testing.assert_allclose(Ld(z), ref(z), rtol=1e-9, atol=1e-12)


_TWO = modalctl.shear_building(1e5, 1e8, n=2, damping=modalctl.modal_damping(0.02))
_TWO_DESIGN = modalctl.mimsc(_TWO, 1, 1e5, 1e5, 0.1)
_TWO_L = modalctl.loop_transfer(_TWO, _TWO_DESIGN)


@settings(max_examples=20, deadline=None)
@given(st.floats(0.1, 500.0))
def test_negative_feedback_convention(w):
    # at every frequency u_out = +K x of the plant driven by u_in (the
    # controller commands -K x): L is the loop of negative feedback
    b, c, L = _TWO, _TWO_DESIGN, _TWO_L
    P = modalctl.plant(b)
    A, Bu = np.asarray(P.A), np.asarray(P.B)[:, :b.m]
    x = np.linalg.solve(1j * w * np.eye(4) - A, Bu)
    np.testing.assert_allclose(L(1j * w), np.asarray(c.K) @ x, rtol=1e-9, atol=1e-15)


def test_errors(six, design, kf):
    with pytest.raises(TypeError, match="structure must be"):
        modalctl.loop_transfer("six", design)
    with pytest.raises(TypeError, match="controller must be"):
        modalctl.loop_transfer(six, None)
    with pytest.raises(ValueError, match="delay must be >= 0"):
        modalctl.loop_transfer(six, design, delay=-1.0)
    with pytest.raises(ValueError, match="sample_time must be > 0"):
        modalctl.loop_transfer(six, design, sample_time=0.0)
    with pytest.raises(TypeError, match="sample_time must be a time"):
        modalctl.loop_transfer(six, design, sample_time="1 ms")
    with pytest.raises(ValueError, match="computation_delay needs a sample_time"):
        modalctl.loop_transfer(six, design, computation_delay=True)
    with pytest.raises(ValueError, match="cannot be sampled"):
        modalctl.loop_transfer(six, design, estimator=kf, sample_time=0.05)
    other = modalctl.mimsc(six, 1, 1e5, 1e5, 0.1)
    with pytest.raises(ValueError, match="another controller"):
        modalctl.loop_transfer(six, other, estimator=kf)


# ----------------------------------------------------------------------
# the sampled loop with an estimator
# ----------------------------------------------------------------------
def _nonzero(p):
    p = np.asarray(p)
    return p[np.abs(p) > 1e-6]       # dead-beat states (z = 0) of the buffers


@pytest.mark.parametrize("estimator", ["kalman", "modal"])
@pytest.mark.parametrize("options", [
    dict(), dict(computation_delay=True), dict(delay=0.003),
    dict(delay=0.006, actuator=[0.008, 0.009, 0.01, 0.011, 0.012, 0.013]),
    dict(delay=0.004, computation_delay=True, actuator=0.01)])
def test_sampled_estimator_closing_reproduces_sampled_loop(six, design, kf, estimator,
                                                           options):
    # u_in = -u_out gives the z-plane poles of closed_loop(..., sample_time=T)
    T = 0.004
    if estimator == "modal":
        est = modalctl.modal_filter(design, modalctl.sensors(
            six, ["z[2]", "z[5]", "v[2]", "v[5]"], 1e-9))
    else:
        est = kf
    options = dict(options)
    if "actuator" in options:    # distinct lags: no repeated (ill-conditioned) poles
        options["actuator"] = modalctl.first_order_actuator(options["actuator"])
    L = modalctl.loop_transfer(six, design, estimator=est, sample_time=T, **options)
    assert L.dt == T and L.input_labels[0] == "u_in[0]"
    assert np.all(np.asarray(L.D) == 0)              # no feed-through at a sample
    loop = modalctl.closed_loop(six, design, estimator=est, sample_time=T, **options)
    _same_poles(_nonzero(_closed(L)), _nonzero(loop.z_poles()), rtol=1e-9)


def test_sampled_modal_filter_converges_to_continuous(six, design):
    # a static filter has no memory of the command: the cut is the same as
    # the continuous loop's, and L converges as T shrinks
    mf = modalctl.modal_filter(design, modalctl.sensors(
        six, ["z[2]", "z[5]", "v[2]", "v[5]"], 1e-9))
    w = np.array([5.0, 12.0, 30.0])
    Lc = modalctl.loop_transfer(six, design, estimator=mf)
    errors = []
    for T in (2e-3, 1e-3, 5e-4):
        Ld = modalctl.loop_transfer(six, design, estimator=mf, sample_time=T)
        errors.append(np.max(np.abs(Ld(np.exp(1j * w * T)) - Lc(1j * w))))
    assert errors[2] < errors[1] < errors[0]
    assert errors[2] < 0.02 * np.max(np.abs(Lc(1j * w)))


def test_sampled_kalman_filter_predicts_on_the_controller_side(six, design, kf):
    # the digital filter predicts with its own command: a gain on u_in does
    # not reach its prediction, so L differs from the continuous L (whose
    # filter is fed the applied force) even for a short sample time, while
    # both close to the same loop (the poles above)
    T = 5e-4
    w = np.array([1.0])
    Ld = modalctl.loop_transfer(six, design, estimator=kf, sample_time=T)
    Lc = modalctl.loop_transfer(six, design, estimator=kf)
    gap = np.max(np.abs(Ld(np.exp(1j * w * T)) - Lc(1j * w)))
    assert gap > 0.05 * np.max(np.abs(Lc(1j * w)))
