"""Tests of ModalController.feedback_block (design/controller.py): the static
full-state block u = -K [z; v] with its outputs named by a prefix."""

import control as ct
import numpy as np
import pytest

import modalctl as mc


def signal_names(prefix, count):
    return [f"{prefix}[{i}]" for i in range(count)]


@pytest.fixture(scope="module")
def ctrl(six):
    return mc.mimsc(six, 2, 1e5, 1e5, 0.1)


def test_names_and_matrices(ctrl):
    blk = ctrl.feedback_block()
    assert blk.nstates == 0
    assert blk.input_labels == signal_names("z", 6) + signal_names("v", 6)
    assert blk.output_labels == signal_names("u", 6)
    np.testing.assert_array_equal(blk.D, -ctrl.K)
    cmd = ctrl.feedback_block(outputs="u_cmd")
    assert cmd.output_labels == signal_names("u_cmd", 6)
    np.testing.assert_array_equal(cmd.D, -ctrl.K)
    # .statespace is the default block
    assert ctrl.statespace.output_labels == blk.output_labels


def test_closes_the_plant_by_names(six, ctrl):
    cl = ct.interconnect([mc.plant(six), ctrl.feedback_block()], inputs="ag",
                         outputs=["z[5]", "u[0]"], check_unused=False)
    ref = mc.closed_loop(six, ctrl, method="direct")
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(cl.A)),
                               np.sort_complex(np.linalg.eigvals(ref.A)), rtol=1e-9)


def test_u_cmd_through_an_actuator_block(six, ctrl):
    """A first-order actuator u' = (u_cmd - u) / tau between controller and
    plant, by names alone; a fast one gives almost the ideal loop."""
    tau = 1e-4
    act = ct.ss(-np.eye(6) / tau, np.eye(6) / tau, np.eye(6), np.zeros((6, 6)),
                inputs=signal_names("u_cmd", 6), outputs=signal_names("u", 6),
                states=signal_names("f", 6), name="actuators")
    cl = ct.interconnect([mc.plant(six), ctrl.feedback_block(outputs="u_cmd"), act],
                         inputs="ag", outputs=["z[5]"], check_unused=False)
    assert cl.nstates == 18
    ideal = mc.closed_loop(six, ctrl, method="direct").select("z[5]")
    w = np.array([5.0, 10.0, 20.0])
    h = cl.frequency_response(w).complex.ravel()
    h0 = ideal.frequency_response(w).complex.ravel()
    np.testing.assert_allclose(h, h0, rtol=1e-2)


@pytest.mark.parametrize("prefix", ["u[0]", "", "u-cmd", 1, None])
def test_bad_prefix(ctrl, prefix):
    with pytest.raises(ValueError, match="outputs must be a signal-name prefix such as "
                                         "'u' or 'u_cmd'"):
        ctrl.feedback_block(outputs=prefix)


@pytest.mark.parametrize("prefix", ["z", "v", "a", "drift", "y", "ag", "noise"])
def test_prefix_of_plant_signals(ctrl, prefix):
    with pytest.raises(ValueError, match=f"outputs: '{prefix}' names signals of the plant"):
        ctrl.feedback_block(outputs=prefix)
