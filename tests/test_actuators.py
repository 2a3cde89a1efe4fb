"""Actuator blocks and the delay (loop/actuators.py).

actuator_bank, delay_bank, check_delay and actuated_plant are internals of the
loop layer (closed_loop uses them); they are tested here directly because the
sampled-controller and margin code build on them too.
"""

import math
import warnings

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import modalctl as mc
from modalctl.loop.actuators import (DEFAULT_PADE_ORDER, actuated_plant, actuator_bank,
                                     check_delay, delay_bank)


@settings(max_examples=25, deadline=None)
@given(st.floats(1e-4, 1.0))
def test_first_order_actuator_is_a_unit_lag(tau):
    a = mc.first_order_actuator(tau)
    assert float(a.dcgain()) == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(a.poles(), [-1.0 / tau], rtol=1e-12)
    # -3 dB at 1 / tau
    assert abs(complex(a(1j / tau))) == pytest.approx(1 / math.sqrt(2), rel=1e-12)


def test_first_order_actuator_per_channel():
    a = mc.first_order_actuator([0.01, 0.02, 0.05])
    assert a.input_labels == ["u_cmd[0]", "u_cmd[1]", "u_cmd[2]"]
    assert a.state_labels == ["xa[0]", "xa[1]", "xa[2]"]
    np.testing.assert_allclose(np.sort(a.poles().real), [-100.0, -50.0, -20.0])
    np.testing.assert_allclose(a.dcgain(), np.eye(3), atol=1e-12)


def test_bank_replicates_a_siso_actuator():
    bank = actuator_bank(mc.first_order_actuator(0.01), 4, inputs="c", outputs="f")
    assert bank.input_labels == [f"c[{j}]" for j in range(4)]
    assert bank.output_labels == [f"f[{j}]" for j in range(4)]
    np.testing.assert_allclose(bank.A, -100.0 * np.eye(4))


def test_bank_takes_a_transfer_function_and_a_static_gain():
    bank = actuator_bank(ct.tf([1.0], [1e-4, 0.014, 1.0]), 2)
    assert bank.nstates == 4
    static = actuator_bank(ct.ss([], [], [], np.eye(3)), 3)
    assert static.nstates == 0
    np.testing.assert_array_equal(static.D, np.eye(3))


@pytest.mark.parametrize("actuator, match", [
    (mc.first_order_actuator([0.01, 0.02]), r"SISO \(used on every channel\) or 3 x 3"),
    (ct.tf([1.0, 0.0, 0.0], [1.0, 1.0]), "must be proper"),
    (ct.tf([1.0], [1.0, -1.0]), "asymptotically stable"),
    (ct.tf([1.0], [1.0, 0.0]), "asymptotically stable"),
    (ct.ss([[0.5]], [[0.5]], [[1.0]], [[0.0]], dt=0.01), "continuous-time"),
])
def test_bank_refuses_bad_actuators(actuator, match):
    with pytest.raises(ValueError, match=match):
        actuator_bank(actuator, 3)


def test_bank_refuses_non_systems():
    with pytest.raises(TypeError, match="python-control StateSpace or TransferFunction"):
        actuator_bank(0.01, 3)


def test_bank_warns_on_dc_gain():
    with pytest.warns(mc.ActuatorGainWarning, match="DC gain is not 1"):
        actuator_bank(ct.tf([2.0], [0.01, 1.0]), 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        actuator_bank(ct.tf([1.0], [0.01, 1.0]), 2)


@pytest.mark.parametrize("value", [0, 0.0, 1e-3, 2])
def test_check_delay_accepts(value):
    assert check_delay(value) == float(value)


@pytest.mark.parametrize("value, error", [(-1e-3, ValueError), (math.inf, ValueError),
                                          (math.nan, ValueError), ("0.01", TypeError),
                                          (None, TypeError), (True, TypeError)])
def test_check_delay_refuses(value, error):
    with pytest.raises(error, match="delay must be"):
        check_delay(value)


@settings(max_examples=20, deadline=None)
@given(st.floats(1e-3, 0.1), st.integers(1, 8))
def test_delay_bank_is_an_all_pass_with_the_delay_phase(delay, order):
    d = delay_bank(delay, 2, order=order)
    assert d.nstates == 2 * order
    np.testing.assert_allclose(d.dcgain(), np.eye(2), atol=1e-9)
    w = 0.5 / delay                        # well inside the approximation's band
    g = complex(d(1j * w)[0, 0])
    assert abs(g) == pytest.approx(1.0, rel=1e-9)
    assert abs(np.angle(g) + w * delay) < 0.02


def test_delay_bank_refuses_zero_and_bad_orders():
    with pytest.raises(ValueError, match="delay must be > 0 s for a Pade block"):
        delay_bank(0.0, 2)
    for order in (0, 11, 2.5, True):
        with pytest.raises(ValueError, match="pade_order must be an integer in 1..10"):
            delay_bank(0.01, 2, order=order)
    assert DEFAULT_PADE_ORDER == 5


def test_actuated_plant_equals_an_interconnect(six):
    P = mc.plant(six)
    act = mc.first_order_actuator(0.01)
    G = actuated_plant(P, six.m, act, 0.005, pade_order=3)
    assert G.input_labels[:6] == [f"u_cmd[{j}]" for j in range(6)]
    assert G.input_labels[6:] == ["ag"]
    assert G.output_labels[-6:] == [f"u[{j}]" for j in range(6)]
    assert G.nstates == 12 + 18 + 6
    ref = ct.interconnect([P, delay_bank(0.005, 6, order=3, inputs="u_cmd",
                                         outputs="u_del"),
                           actuator_bank(act, 6, inputs="u_del", outputs="u")],
                          inputs=G.input_labels, outputs=G.output_labels,
                          check_unused=False)
    w = np.logspace(0, 2.5, 9)
    fr, fr_ref = G.frequency_response(w).frdata, ref.frequency_response(w).frdata
    # per output: the zero channels carry the solver's round-off
    scale = np.max(np.abs(fr_ref), axis=(1, 2), keepdims=True)
    np.testing.assert_array_less(np.abs(fr - fr_ref), 1e-9 * (scale + np.abs(fr_ref)))


def test_actuated_plant_ideal_actuators_pass_the_command(six):
    G = actuated_plant(mc.plant(six), six.m)
    assert G.nstates == 12
    np.testing.assert_array_equal(G[[f"u[{j}]" for j in range(6)],
                                    [f"u_cmd[{j}]" for j in range(6)]].D, np.eye(6))
