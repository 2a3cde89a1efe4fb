"""Tests of modalctl.output_feedback (loop/compensator.py): the controller with its
estimator as one python-control block that closes the loop by signal names."""

import warnings

import control as ct
import numpy as np
import pytest

import modalctl as mc

S0 = 0.0159


@pytest.fixture(scope="module")
def ctrl(six):
    return mc.mimsc(six, 2, 1e5, 1e5, 0.1)


@pytest.fixture(scope="module")
def kf(six, ctrl):
    return mc.kalman_filter(ctrl, mc.sensors(six, ["a[2]", "a[5]"], 1e-5), S0=S0,
                            process_noise=1e-3)


def sorted_poles(sys):
    return np.sort_complex(np.linalg.eigvals(np.asarray(sys.A)))


def assert_same_poles(expected, actual, rtol=1e-8):
    """Each expected pole found, to rtol of the largest pole, one to one."""
    expected, actual = list(expected), list(actual)
    assert len(expected) == len(actual)
    scale = max(abs(p) for p in expected)
    for p in expected:
        k = int(np.argmin(np.abs(np.array(actual) - p)))
        assert abs(actual[k] - p) <= rtol * scale, f"pole {p} missing (nearest {actual[k]})"
        actual.pop(k)


class TestKalmanCompensator:
    def test_matrices(self, ctrl, kf):
        K = mc.output_feedback(ctrl, kf)
        Km = np.zeros((6, 4))
        Km[:, :2], Km[:, 2:] = ctrl.G1, ctrl.G2
        np.testing.assert_allclose(K.A, kf.A - kf.B @ Km - kf.L @ (kf.C - kf.D @ Km),
                                   rtol=1e-13)
        np.testing.assert_array_equal(K.B, kf.L)
        np.testing.assert_allclose(K.C, -Km, rtol=1e-15)
        assert not np.any(K.D)

    def test_signal_names(self, ctrl, kf):
        K = mc.output_feedback(ctrl, kf)
        assert K.input_labels == ["y[0]", "y[1]"]
        assert K.output_labels == [f"u[{j}]" for j in range(6)]
        assert K.state_labels == ["qhat[0]", "qhat[1]", "dqhat[0]", "dqhat[1]"]
        assert K.name == "MIMSC with Kalman filter"
        assert mc.output_feedback(ctrl, kf, name="K").name == "K"
        Kc = mc.output_feedback(ctrl, kf, outputs="u_cmd")
        assert Kc.output_labels == [f"u_cmd[{j}]" for j in range(6)]

    def test_extra_modes_get_no_gain(self, six, ctrl):
        kf = mc.kalman_filter(ctrl, mc.sensors(six, ["a[2]", "a[5]"], 1e-5), S0=S0,
                              process_noise=1e-3, extra_modes=[2])
        K = mc.output_feedback(ctrl, kf)
        assert K.state_labels == ["qhat[0]", "qhat[1]", "qhat[2]", "dqhat[0]", "dqhat[1]",
                                  "dqhat[2]"]
        np.testing.assert_allclose(K.C[:, [0, 1, 3, 4]], -np.hstack([ctrl.G1, ctrl.G2]))
        assert not np.any(K.C[:, [2, 5]])

    def test_separation_on_the_design_model(self, six, ctrl, kf):
        """On its own design model (the truncated modal plant of the estimated
        modes, which has the same sensor rows) the loop's poles are the
        designed ones and the estimator's error poles."""
        design = mc.modal_plant(ctrl.modal_model, list(kf.modes), sensors=kf.sensors)
        cl = ct.interconnect([design, mc.output_feedback(ctrl, kf)], inputs="ag",
                             outputs=["q[0]", "u[0]"], check_unused=False)
        assert cl.nstates == 8
        mm = ctrl.modal_model
        designed = []
        for j in range(2):
            a = np.array([[0.0, 1.0], [-mm.omega[j] ** 2 - ctrl.g1[j],
                                       -mm.two_xi_omega[j] - ctrl.g2[j]]])
            designed += list(np.linalg.eigvals(a))
        assert_same_poles(designed + list(kf.error_poles), sorted_poles(cl))

    def test_closes_the_full_plant_by_names(self, six, ctrl, kf):
        P = mc.plant(six, sensors=kf.sensors)
        K = mc.output_feedback(ctrl, kf)
        cl = ct.interconnect([P, K], inputs="ag", outputs=["z[5]", "u[0]", "y[1]"],
                             check_unused=False)
        assert cl.nstates == 16 and cl.ninputs == 1
        ref = mc.closed_loop(six, ctrl, estimator=kf, method="direct")
        assert_same_poles(sorted_poles(ref), sorted_poles(cl))

    def test_a_block_between_controller_and_plant(self, six, ctrl, kf):
        """outputs='u_cmd' lets an actuator model sit between the two: here a
        unit gain, which must give the same loop as the direct connection."""
        K = mc.output_feedback(ctrl, kf, outputs="u_cmd")
        act = ct.ss(np.zeros((0, 0)), np.zeros((0, 6)), np.zeros((6, 0)), np.eye(6),
                    inputs=[f"u_cmd[{j}]" for j in range(6)],
                    outputs=[f"u[{j}]" for j in range(6)], name="actuators")
        P = mc.plant(six, sensors=kf.sensors)
        cl = ct.interconnect([P, K, act], inputs="ag", outputs=["z[5]"], check_unused=False)
        ref = ct.interconnect([P, mc.output_feedback(ctrl, kf)], inputs="ag",
                              outputs=["z[5]"], check_unused=False)
        assert_same_poles(sorted_poles(ref), sorted_poles(cl))


class TestModalFilterCompensator:
    def test_static_block(self, six, ctrl):
        S = mc.sensors(six, ["z[5]", "z[2]", "v[5]", "v[2]"], 0.0)
        mf = mc.modal_filter(ctrl, S)
        K = mc.output_feedback(ctrl, mf)
        assert K.nstates == 0 and K.input_labels == S.labels
        assert K.name == "MIMSC with modal filter"
        np.testing.assert_allclose(K.D, -np.hstack([ctrl.G1, ctrl.G2]) @ mf.F, rtol=1e-14)

    def test_exact_filter_gives_the_full_state_loop(self):
        """With every mode controlled and z, v at every floor the modal filter is
        exact, so the loop is the full-state loop."""
        b = mc.shear_building([3e5, 2e5, 1.5e5], [5e8, 3e8, 2e8],
                              damping=mc.modal_damping(0.02))
        c = mc.mimsc(b, 3, 1e5, 1e5, 0.1)
        S = mc.sensors(b, ["z[0]", "z[1]", "z[2]", "v[0]", "v[1]", "v[2]"], 0.0)
        K = mc.output_feedback(c, mc.modal_filter(c, S))
        np.testing.assert_allclose(K.D @ np.asarray(mc.plant(b, sensors=S).C)[-6:], -c.K,
                                   rtol=1e-9, atol=1e-9 * np.abs(c.K).max())


class TestErrors:
    def test_estimator_for_another_controller(self, six, ctrl, kf):
        other = mc.mimsc(six, 2, 1e5, 1e5, 0.2)
        with pytest.raises(ValueError, match=r"the estimator was built for another "
                                             r"controller \(MIMSC, modes \[0, 1\]\) than "
                                             r"this MIMSC design"):
            mc.output_feedback(other, kf)
        # the same design made again is the same controller
        mc.output_feedback(mc.mimsc(six, 2, 1e5, 1e5, 0.1), kf)

    def test_types(self, ctrl, kf):
        with pytest.raises(TypeError, match="controller must be a ModalController"):
            mc.output_feedback(kf, kf)
        with pytest.raises(TypeError, match="estimator must be a KalmanFilter or ModalFilter"):
            mc.output_feedback(ctrl, None)

    @pytest.mark.parametrize("prefix", ["u[0]", "", "1u", "u cmd", 3, None])
    def test_bad_prefix(self, ctrl, kf, prefix):
        with pytest.raises(ValueError, match="outputs must be a signal-name prefix"):
            mc.output_feedback(ctrl, kf, outputs=prefix)

    @pytest.mark.parametrize("prefix", ["y", "z", "a", "drift", "noise", "ag"])
    def test_prefix_of_plant_signals(self, ctrl, kf, prefix):
        with pytest.raises(ValueError, match=f"outputs: '{prefix}' names signals of the plant"):
            mc.output_feedback(ctrl, kf, outputs=prefix)


def test_no_warning_for_a_stable_design(six, ctrl, kf):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mc.output_feedback(ctrl, kf)
