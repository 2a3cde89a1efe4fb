"""Tests of modalctl.kalman_filter and modalctl.modal_filter (loop/estimators.py).

The Kalman filter is checked against quantities built here independently of
the module: its design model from the full plant's output rows and the mode
shapes, its Riccati solution from scipy's solver on the problem with the
cross term transformed away (A - N R^-1 C, Q - N R^-1 N^T), `control.lqe`
where the cross term vanishes, and its error covariance from a Lyapunov
solve of the error dynamics. The modal filter is checked against the modal
coordinates of random states of the full plant.
"""

import math
import warnings

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import modalctl as mc

S0 = 0.0159      # (m/s^2)^2 s, the paper's ground-acceleration PSD


@pytest.fixture(scope="module")
def ctrl(six):
    return mc.mimsc(six, 2, 1e5, 1e5, 0.1)


@pytest.fixture(scope="module")
def irregular():
    """Non-uniform masses and stiffnesses, an actuator at every floor, modal damping."""
    return mc.shear_building([3e5, 2.5e5, 2e5, 1.8e5, 1.5e5], [5e8, 4e8, 3e8, 2e8, 1e8],
                             damping=mc.modal_damping(0.03))


@pytest.fixture(scope="module")
def imsc_irregular(irregular):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.SpilloverWarning)
        return mc.imsc(irregular, 2, [1e3, 1.0], 0.1)


def noise_inputs(kf):
    """[G, [0; I]] and [H, 0]: how w = [a_g; modal forces] enters x' and y."""
    k = len(kf.modes)
    Gw = np.hstack([kf.G[:, None], np.vstack([np.zeros((k, k)), np.eye(k)])])
    Hw = np.hstack([kf.H[:, None], np.zeros((kf.sensors.p, k))])
    return Gw, Hw


def riccati_by_hand(A, C, Gw, Hw, W, V):
    """P, L of the filter with correlated noise, with scipy: the cross term
    N removed by the transformation A - N R^-1 C, Q - N R^-1 N^T."""
    Q, N, R = Gw @ W @ Gw.T, Gw @ W @ Hw.T, Hw @ W @ Hw.T + V
    Ri = np.linalg.inv(R)
    Qt = Q - N @ Ri @ N.T
    P = sla.solve_continuous_are((A - N @ Ri @ C).T, C.T, 0.5 * (Qt + Qt.T), R)
    return P, (P @ C.T + N) @ Ri, Q, N, R


def riccati_residual(kf):
    """Relative residual of A P + P A^T - (P C^T + N) R^-1 (C P + N^T) + Q = 0."""
    Gw, Hw = noise_inputs(kf)
    W, V = 2 * math.pi * np.diag(np.concatenate([[kf.S0], kf.process_noise])), \
        2 * math.pi * np.diag(kf.sensors.noise)
    Q, N, R = Gw @ W @ Gw.T, Gw @ W @ Hw.T, Hw @ W @ Hw.T + V
    A, C, P = kf.A, kf.C, kf.P
    X = P @ C.T + N
    terms = [A @ P, X @ np.linalg.solve(R, X.T), Q]
    res = A @ P + P @ A.T - X @ np.linalg.solve(R, X.T) + Q
    return np.abs(res).max() / max(np.abs(t).max() for t in terms)


def error_covariance(A, C, L, Q, N, R):
    """Steady covariance of e' = (A - L C) e + (G w - L (H w + n))."""
    Ae = A - L @ C
    Qe = Q - L @ N.T - N @ L.T + L @ R @ L.T
    return sla.solve_continuous_lyapunov(Ae, -0.5 * (Qe + Qe.T))


def modal_rows(structure, mm, modes, S):
    """The sensors' rows of the design model from the full plant: C_plant
    blkdiag(Phi_k, Phi_k) (exact for classical damping)."""
    P = mc.plant(structure, sensors=S)
    phi = mm.Phi[:, list(modes)]
    Z = np.zeros_like(phi)
    T = np.block([[phi, Z], [Z, phi]])
    return np.asarray(P.C)[-S.p:] @ T


class TestKalmanDesignModel:
    def test_design_model_from_the_full_plant(self, six, ctrl):
        S = mc.sensors(six, ["a[2]", "z[5]", "v[0]", "drift[3]"], [1e-5, 1e-8, 1e-7, 1e-8])
        kf = mc.kalman_filter(ctrl, S, S0=S0, process_noise=1e-3, extra_modes=[4])
        mm = ctrl.modal_model
        modes = [0, 1, 4]
        assert kf.modes == (0, 1, 4)
        phi = mm.Phi[:, modes]
        M = np.asarray(six.M)
        mstar = np.diag(phi.T @ M @ phi)
        gamma = phi.T @ M @ six.r / mstar
        w, xi = mm.omega[modes], mm.xi[modes]
        np.testing.assert_allclose(kf.A, np.block([[np.zeros((3, 3)), np.eye(3)],
                                                   [-np.diag(w ** 2), -np.diag(2 * xi * w)]]),
                                   rtol=1e-12, atol=1e-12 * w.max() ** 2)
        np.testing.assert_allclose(kf.B[3:], (phi.T @ six.D) / mstar[:, None], rtol=1e-12)
        np.testing.assert_allclose(kf.G, np.concatenate([np.zeros(3), -gamma]), rtol=1e-12)
        np.testing.assert_allclose(kf.C, modal_rows(six, mm, modes, S), rtol=1e-10,
                                   atol=1e-10 * np.abs(kf.C).max())
        # only the accelerometer has feed-throughs: u through the kept modes,
        # a_g the part of r the kept modes do not carry
        H = np.zeros(4)
        H[0] = six.r[2] - phi[2] @ gamma
        np.testing.assert_allclose(kf.H, H, rtol=1e-12, atol=1e-15)
        Du = np.zeros((4, six.m))
        Du[0] = phi[2] @ ((phi.T @ six.D) / mstar[:, None])
        np.testing.assert_allclose(kf.D, Du, rtol=1e-12, atol=1e-18)

    def test_all_modes_estimated_the_model_is_the_plant(self, six, ctrl):
        """With every mode estimated, the accelerometer feed-throughs are the
        full plant's: M^-1 D from u, none from a_g."""
        S = mc.sensors(six, ["a[1]", "a[4]"], 1e-5)
        kf = mc.kalman_filter(ctrl, S, S0=S0, process_noise=1e-3, extra_modes=[2, 3, 4, 5])
        P = mc.plant(six, sensors=S)
        np.testing.assert_allclose(kf.D, np.asarray(P.D)[-2:, :six.m], rtol=1e-10,
                                   atol=1e-10 * np.abs(kf.D).max())
        assert np.abs(kf.H).max() < 1e-12
        assert kf.observation_spillover.shape == (12, 0)


class TestKalmanGain:
    @pytest.mark.parametrize("channels, pn", [
        (["a[2]", "a[5]"], 1e-3),          # the correlated case
        (["a[5]"], None),                  # ground acceleration only
        (["a[0]", "z[3]", "v[5]"], [1e-3, 2e-3]),
    ])
    def test_gain_against_the_riccati_equation_by_hand(self, six, ctrl, channels, pn):
        S = mc.sensors(six, channels, [1e-5, 1e-8, 1e-6][:len(channels)])
        kf = mc.kalman_filter(ctrl, S, S0=S0, process_noise=pn)
        Gw, Hw = noise_inputs(kf)
        W = 2 * math.pi * np.diag(np.concatenate([[S0], np.zeros(2) if pn is None
                                                  else np.broadcast_to(pn, (2,))]))
        V = 2 * math.pi * np.diag(S.noise)
        P, L, Q, N, R = riccati_by_hand(kf.A, kf.C, Gw, Hw, W, V)
        np.testing.assert_allclose(kf.P, P, rtol=1e-7, atol=1e-9 * np.abs(P).max())
        np.testing.assert_allclose(kf.L, L, rtol=1e-7, atol=1e-9 * np.abs(L).max())
        # python-control's QN, RN and the cross term N of the Riccati equation
        np.testing.assert_allclose(kf.QN, W, rtol=1e-15)
        np.testing.assert_allclose(kf.RN, V, rtol=1e-15)
        np.testing.assert_allclose(kf.NN, N, rtol=1e-13, atol=1e-300)
        assert riccati_residual(kf) < 1e-9

    def test_cross_term_vanishes_without_accelerometers_and_lqe_agrees(self, six, ctrl):
        S = mc.sensors(six, ["z[2]", "v[5]", "drift[3]"], [1e-7, 1e-6, 1e-8])
        kf = mc.kalman_filter(ctrl, S, S0=S0, process_noise=1e-3)
        assert not np.any(kf.NN) and not np.any(kf.H) and not np.any(kf.D)
        Gw, _ = noise_inputs(kf)
        L, P, E = ct.lqe(kf.A, Gw, kf.C, kf.QN, kf.RN)
        np.testing.assert_allclose(kf.L, L, rtol=1e-7, atol=1e-9 * np.abs(L).max())
        np.testing.assert_allclose(kf.P, P, rtol=1e-7, atol=1e-9 * np.abs(P).max())
        # lqe returns its poles in single precision (complex64)
        np.testing.assert_allclose(np.sort_complex(kf.error_poles), np.sort_complex(E),
                                   rtol=1e-6)

    def test_cross_term_present_with_accelerometers(self, six, ctrl):
        """The case control.lqe refuses: the accelerometers read a_g too."""
        S = mc.sensors(six, ["a[2]", "a[5]"], 1e-5)
        kf = mc.kalman_filter(ctrl, S, S0=S0)
        assert np.abs(kf.NN).max() > 0
        Gw, Hw = noise_inputs(kf)
        with pytest.raises(ct.ControlNotImplemented):
            ct.lqe(kf.A, Gw, kf.C, kf.QN, kf.RN + Hw @ kf.QN @ Hw.T, kf.QN @ Hw.T)

    def test_error_poles_are_those_of_A_minus_LC_and_stable(self, six, ctrl):
        S = mc.sensors(six, ["a[2]", "a[5]"], 1e-5)
        kf = mc.kalman_filter(ctrl, S, S0=S0, process_noise=1e-3)
        np.testing.assert_allclose(np.sort_complex(kf.error_poles),
                                   np.sort_complex(np.linalg.eigvals(kf.A - kf.L @ kf.C)),
                                   rtol=1e-12)
        assert kf.error_poles.shape == (4,) and np.all(kf.error_poles.real < 0)

    @pytest.mark.parametrize("channels", [["a[2]", "a[5]"], ["z[5]", "v[2]"]])
    def test_P_is_the_error_covariance(self, six, ctrl, channels):
        """P solves the Lyapunov equation of the error dynamics driven by the
        process and measurement noise, cross term included."""
        S = mc.sensors(six, channels, [1e-5, 1e-6])
        kf = mc.kalman_filter(ctrl, S, S0=S0, process_noise=1e-3)
        Gw, Hw = noise_inputs(kf)
        Q, N = Gw @ kf.QN @ Gw.T, Gw @ kf.QN @ Hw.T
        R = Hw @ kf.QN @ Hw.T + kf.RN
        Pe = error_covariance(kf.A, kf.C, kf.L, Q, N, R)
        np.testing.assert_allclose(kf.P, Pe, rtol=1e-7, atol=1e-9 * np.abs(Pe).max())
        np.testing.assert_array_equal(kf.P, kf.P.T)
        assert np.linalg.eigvalsh(kf.P).min() >= -1e-12 * np.abs(kf.P).max()

    def test_the_gain_is_optimal(self, six, ctrl):
        """No other gain gives a smaller error variance (trace of the Lyapunov P)."""
        S = mc.sensors(six, ["a[2]", "a[5]"], 1e-5)
        kf = mc.kalman_filter(ctrl, S, S0=S0, process_noise=1e-3)
        Gw, Hw = noise_inputs(kf)
        Q, N = Gw @ kf.QN @ Gw.T, Gw @ kf.QN @ Hw.T
        R = Hw @ kf.QN @ Hw.T + kf.RN
        best = np.trace(error_covariance(kf.A, kf.C, kf.L, Q, N, R))
        rng = np.random.default_rng(0)
        for _ in range(5):
            L = kf.L * (1 + 0.05 * rng.standard_normal(kf.L.shape))
            if np.all(np.linalg.eigvals(kf.A - L @ kf.C).real < 0):
                assert np.trace(error_covariance(kf.A, kf.C, L, Q, N, R)) > best

    def test_noisier_sensors_trust_the_model_more(self, six, ctrl):
        quiet = mc.kalman_filter(ctrl, mc.sensors(six, ["a[5]"], 1e-6), S0=S0,
                                 process_noise=1e-3)
        noisy = mc.kalman_filter(ctrl, mc.sensors(six, ["a[5]"], 1e-2), S0=S0,
                                 process_noise=1e-3)
        assert np.linalg.norm(noisy.L) < np.linalg.norm(quiet.L)
        assert np.trace(noisy.P) > np.trace(quiet.P)

    def test_imsc_controller_and_mass_normalised_modes(self, irregular, imsc_irregular):
        S = mc.sensors(irregular, ["a[1]", "a[4]"], 1e-5)
        kf = mc.kalman_filter(imsc_irregular, S, S0=S0, process_noise=1e-3)
        assert riccati_residual(kf) < 1e-9
        c = mc.mimsc(irregular, 2, 1e5, 1e5, 0.1, normalization="mass")
        kf = mc.kalman_filter(c, S, S0=S0, process_noise=1e-3)
        assert riccati_residual(kf) < 1e-9
        np.testing.assert_allclose(kf.C, modal_rows(irregular, c.modal_model, (0, 1), S),
                                   rtol=1e-10, atol=1e-10 * np.abs(kf.C).max())


class TestKalmanAttributes:
    def test_fields(self, six, ctrl):
        S = mc.sensors(six, ["a[2]", "a[5]"], 1e-5)
        kf = mc.kalman_filter(ctrl, S, S0=S0, process_noise=[1e-3, 2e-3])
        assert kf.controller is ctrl and kf.sensors is S
        assert kf.kind == "Kalman filter" and kf.n_states == 4
        assert kf.state_labels == ["qhat[0]", "qhat[1]", "dqhat[0]", "dqhat[1]"]
        assert kf.L.shape == (4, 2) and kf.P.shape == (4, 4)
        assert kf.S0 == S0
        np.testing.assert_array_equal(kf.process_noise, [1e-3, 2e-3])
        for name in ("L", "P", "error_poles", "A", "C", "QN", "NN"):
            assert not getattr(kf, name).flags.writeable, name
        text = repr(kf)
        assert text.startswith("KalmanFilter(modes [0, 1] of the MIMSC design, 2 sensors")
        assert text.count("rad/s") == 2

    def test_repr_shows_real_error_poles(self, six, ctrl):
        """Overdamped error poles are real: each is shown, not every other one."""
        kf = mc.kalman_filter(ctrl, mc.sensors(six, ["z[2]", "v[5]", "drift[3]"],
                                                [1e-7, 1e-6, 1e-8]),
                              S0=S0, process_noise=1e-3)
        n_real = int(np.sum(kf.error_poles.imag == 0))
        n_pairs = int(np.sum(kf.error_poles.imag > 0))
        assert n_real > 0
        assert repr(kf).count("rad/s") == n_real + n_pairs

    def test_extra_modes(self, six, ctrl):
        S = mc.sensors(six, ["a[2]", "a[5]"], 1e-5)
        kf = mc.kalman_filter(ctrl, S, S0=S0, process_noise=1e-3, extra_modes=[3, 2])
        assert kf.modes == (0, 1, 3, 2)
        assert kf.state_labels[:4] == ["qhat[0]", "qhat[1]", "qhat[3]", "qhat[2]"]
        assert kf.L.shape == (8, 2) and kf.observation_spillover.shape == (8, 4)
        # an int is one mode index (not a count as for a controller's modes)
        assert mc.kalman_filter(ctrl, S, S0=S0, process_noise=1e-3,
                                extra_modes=2).modes == (0, 1, 2)

    def test_observation_spillover_is_L_C_u(self, six, ctrl):
        S = mc.sensors(six, ["a[2]", "z[5]"], [1e-5, 1e-8])
        kf = mc.kalman_filter(ctrl, S, S0=S0, process_noise=1e-3)
        Cu = modal_rows(six, ctrl.modal_model, [2, 3, 4, 5], S)
        np.testing.assert_allclose(kf.observation_spillover, kf.L @ Cu, rtol=1e-9,
                                   atol=1e-9 * np.abs(kf.L @ Cu).max())

    def test_S0_zero_with_process_noise(self, six, ctrl):
        kf = mc.kalman_filter(ctrl, mc.sensors(six, ["a[5]"], 1e-5), S0=0.0,
                              process_noise=1e-3)
        assert not np.any(kf.NN) and np.all(kf.error_poles.real < 0)


class TestKalmanErrors:
    def test_types(self, six, ctrl):
        S = mc.sensors(six, ["a[5]"], 1e-5)
        with pytest.raises(TypeError, match="controller must be a ModalController"):
            mc.kalman_filter("c", S, S0=S0)
        with pytest.raises(TypeError, match="sensors must be a modalctl.Sensors"):
            mc.kalman_filter(ctrl, ["a[5]"], S0=S0)
        with pytest.raises(TypeError, match="S0 must be a real number"):
            mc.kalman_filter(ctrl, S, S0="x")
        with pytest.raises(TypeError, match="process_noise must be"):
            mc.kalman_filter(ctrl, S, S0=S0, process_noise="1e-3")

    def test_sensors_for_another_size(self, ctrl):
        S = mc.sensors(mc.shear_building(1e5, 1e8, n=3), ["a[2]"], 1e-5)
        with pytest.raises(ValueError, match="made for a 3-DOF structure, this one has 6"):
            mc.kalman_filter(ctrl, S, S0=S0)

    def test_zero_noise(self, six, ctrl):
        S = mc.sensors(six, ["a[2]", "a[5]"], [1e-5, 0.0])
        with pytest.raises(ValueError, match=r"not positive definite: sensor 1 \(a\[5\]\) "
                                             r"has zero noise"):
            mc.kalman_filter(ctrl, S, S0=S0)

    @pytest.mark.parametrize("kw, message", [
        (dict(S0=-1.0), "S0 must be >= 0"),
        (dict(S0=np.nan), "S0 must be finite"),
        (dict(S0=0.0), "no process noise"),
        (dict(S0=0.0, process_noise=0.0), "no process noise"),
        (dict(S0=S0, process_noise=-1e-3), "process_noise must be finite PSDs >= 0"),
        (dict(S0=S0, process_noise=[1e-3, np.inf]), "process_noise must be finite PSDs"),
        (dict(S0=S0, process_noise=[1e-3] * 3),
         r"one value or one per estimated mode \(2\), got shape \(3,\)"),
        (dict(S0=S0, extra_modes=[1]), "extra_modes: mode 1 is controlled already"),
        (dict(S0=S0, extra_modes=[6]), r"extra_modes: mode index 6 is out of range 0\.\.5"),
        (dict(S0=S0, extra_modes=[2, 2]), "extra_modes must not repeat a mode"),
    ])
    def test_bad_values(self, six, ctrl, kw, message):
        with pytest.raises(ValueError, match=message):
            mc.kalman_filter(ctrl, mc.sensors(six, ["a[5]"], 1e-5), **kw)

    def test_every_sensor_at_a_node(self):
        """A symmetric chain: the antisymmetric mode 1 has a node at the middle DOF."""
        s = mc.Structure(np.eye(3), np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0],
                                              [0.0, -1.0, 2.0]]),
                         damping=mc.modal_damping(0.02))
        c = mc.mimsc(s, [0, 1], 1.0, 1.0, 0.1)
        for channels in (["a[1]"], ["z[1]", "v[1]"]):
            with pytest.raises(ValueError, match=r"mode 1 cannot be estimated: every "
                                                 r"sensor .* is at a node of it"):
                mc.kalman_filter(c, mc.sensors(s, channels, 1e-4), S0=S0,
                                 process_noise=1e-3)
        # a second sensor off the node makes it detectable
        kf = mc.kalman_filter(c, mc.sensors(s, ["a[1]", "a[0]"], 1e-4), S0=S0,
                              process_noise=1e-3)
        assert np.all(kf.error_poles.real < 0)
        # drift sensors see the drift shape: mode 0's drifts at 1 and 2 are
        # opposite, not zero, so a drift sensor there sees every mode
        mc.kalman_filter(c, mc.sensors(s, ["drift[1]"], 1e-8), S0=S0, process_noise=1e-3)

    def test_undamped_mode_that_nothing_excites(self):
        """Ground acceleration does not excite an antisymmetric mode; undamped,
        its estimation error would never decay."""
        s = mc.Structure(np.eye(3), np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0],
                                              [0.0, -1.0, 2.0]]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mc.StabilityWarning)
            c = mc.mimsc(s, [0, 1], 1.0, 1.0, 0.1)
        S = mc.sensors(s, ["a[0]"], 1e-4)
        with pytest.raises(ValueError, match=r"does not stabilise the estimation error "
                                             r"of mode 1: it is undamped and neither the "
                                             r"ground acceleration \(participation factor "
                                             r"0\) nor process_noise excites it"):
            mc.kalman_filter(c, S, S0=S0)
        with pytest.raises(ValueError, match="of mode 0: it is undamped .*S0 = 0"):
            mc.kalman_filter(c, S, S0=0.0, process_noise=[0.0, 1e-3])
        kf = mc.kalman_filter(c, S, S0=S0, process_noise=1e-3)
        assert np.all(kf.error_poles.real < 0)


# ---------------------------------------------------------------------------
# modal filter

def modal_coordinates(mm, x):
    """[q; q'] of every mode from the full state x = [z; v]: q = Phi^-1 z."""
    n = mm.Phi.shape[0]
    return np.linalg.solve(mm.Phi, x[:n]), np.linalg.solve(mm.Phi, x[n:])


class TestModalFilter:
    def test_exact_when_every_mode_is_controlled(self, irregular):
        c = mc.mimsc(irregular, 5, 1e5, 1e5, 0.1)
        S = mc.sensors(irregular, [f"z[{i}]" for i in range(5)] + [f"v[{i}]" for i in range(5)],
                       0.0)
        mf = mc.modal_filter(c, S)
        assert mf.uncontrolled_modes == () and mf.observation_spillover.shape == (10, 0)
        assert mf.observation_spillover_norm == 0.0
        x = np.random.default_rng(1).standard_normal(10)
        y = (np.asarray(mc.plant(irregular, sensors=S).C) @ x)[-10:]
        q, dq = modal_coordinates(c.modal_model, x)
        np.testing.assert_allclose(mf.F @ y, np.concatenate([q, dq]), rtol=1e-9)

    def test_exact_when_the_sensors_do_not_see_the_uncontrolled_modes(self):
        """Uniform masses: the modes are orthogonal in the Euclidean sense, so
        least squares on every floor separates the controlled ones exactly."""
        b = mc.shear_building(2e5, 3e8, n=5, damping=mc.modal_damping(0.02))
        c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
        S = mc.sensors(b, [f"z[{i}]" for i in range(5)] + [f"v[{i}]" for i in range(5)], 0.0)
        mf = mc.modal_filter(c, S)
        assert mf.observation_spillover_norm < 1e-12
        assert mf.condition_number == pytest.approx(1.0)
        x = np.random.default_rng(2).standard_normal(10)
        y = (np.asarray(mc.plant(b, sensors=S).C) @ x)[-10:]
        q, dq = modal_coordinates(c.modal_model, x)
        np.testing.assert_allclose(mf.F @ y, np.concatenate([q[:2], dq[:2]]), rtol=1e-9)

    def test_observation_spillover_against_a_projection(self, irregular):
        c = mc.mimsc(irregular, 2, 1e5, 1e5, 0.1)
        S = mc.sensors(irregular, ["z[4]", "drift[1]", "v[4]", "v[2]", "z[0]"], 0.0)
        mf = mc.modal_filter(c, S)
        assert mf.uncontrolled_modes == (2, 3, 4)
        assert mf.observation_spillover.shape == (4, 6)
        assert mf.observation_spillover_norm > 0.1
        C = np.asarray(mc.plant(irregular, sensors=S).C)[-5:]
        for seed in range(3):
            x = np.random.default_rng(seed).standard_normal(10)
            q, dq = modal_coordinates(c.modal_model, x)
            expected = np.concatenate([q[:2], dq[:2]]) \
                + mf.observation_spillover @ np.concatenate([q[2:], dq[2:]])
            np.testing.assert_allclose(mf.F @ (C @ x), expected, rtol=1e-9, atol=1e-12)

    def test_observation_spillover_along_a_simulation(self, irregular):
        """Along a ground-motion response of the full plant the estimate is the
        controlled modes' coordinates plus F C_u times the uncontrolled ones."""
        c = mc.mimsc(irregular, 2, 1e5, 1e5, 0.1)
        S = mc.sensors(irregular, ["z[4]", "z[1]", "v[4]", "v[2]"], 0.0)
        mf = mc.modal_filter(c, S)
        P = mc.plant(irregular, sensors=S)
        t = np.linspace(0.0, 1.0, 201)
        ag = np.sin(20 * t) * np.exp(-t)
        U = np.zeros((P.ninputs, t.size))
        U[P.input_labels.index("ag")] = ag
        res = ct.forced_response(P, t, U, return_x=True)
        y = res.outputs[-S.p:]
        q = np.linalg.solve(c.modal_model.Phi, res.states[:5])
        dq = np.linalg.solve(c.modal_model.Phi, res.states[5:])
        estimate = mf.F @ y
        expected = np.vstack([q[:2], dq[:2]]) + mf.observation_spillover @ np.vstack(
            [q[2:], dq[2:]])
        np.testing.assert_allclose(estimate, expected, atol=1e-9 * np.abs(expected).max())
        # and the spillover is not negligible here
        assert np.abs(estimate[:2] - q[:2]).max() > 1e-3 * np.abs(q[:2]).max()

    def test_F_is_the_least_squares_inverse(self, irregular):
        c = mc.mimsc(irregular, 2, 1e5, 1e5, 0.1)
        S = mc.sensors(irregular, ["v[4]", "z[4]", "z[2]", "v[1]", "z[0]"], 0.0)
        mf = mc.modal_filter(c, S)
        phi = c.modal_model.Phi[:, :2]
        Cz = phi[[4, 2, 0]]
        Cv = phi[[4, 1]]
        np.testing.assert_allclose(mf.F[:2, [1, 2, 4]], np.linalg.pinv(Cz), rtol=1e-10)
        np.testing.assert_allclose(mf.F[2:, [0, 3]], np.linalg.pinv(Cv), rtol=1e-10)
        assert not np.any(mf.F[:2, [0, 3]]) and not np.any(mf.F[2:, [1, 2, 4]])
        assert mf.condition_number == pytest.approx(
            max(np.linalg.cond(Cz), np.linalg.cond(Cv)), rel=1e-10)

    def test_fields(self, six):
        c = mc.mimsc(six, 1, 1e5, 1e5, 0.1)
        S = mc.sensors(six, ["z[5]", "v[5]"], [1e-8, 0.0])
        mf = mc.modal_filter(c, S)
        assert mf.kind == "modal filter" and mf.n_states == 0
        assert mf.controller is c and mf.sensors is S and mf.modes == (0,)
        assert mf.F.shape == (2, 2) and not mf.F.flags.writeable
        assert repr(mf).startswith("ModalFilter(modes [0] of the MIMSC design from 2 sensors")

    def test_errors(self, six):
        c = mc.mimsc(six, 2, 1e5, 1e5, 0.1)
        with pytest.raises(ValueError, match=r"displacement and velocity sensors only, got "
                                             r"accelerometer\(s\) \['a\[5\]'\]; use kalman_filter"):
            mc.modal_filter(c, mc.sensors(six, ["z[5]", "z[3]", "v[5]", "v[3]", "a[5]"], 0.0))
        with pytest.raises(ValueError, match=r"R = 2 controlled modes needs at least 2 "
                                             r"displacement \(or drift\) sensors, got 1"):
            mc.modal_filter(c, mc.sensors(six, ["z[5]", "v[5]", "v[3]"], 0.0))
        with pytest.raises(ValueError, match="needs at least 2 velocity sensors, got 1"):
            mc.modal_filter(c, mc.sensors(six, ["z[5]", "drift[2]", "v[5]"], 0.0))
        with pytest.raises(ValueError, match=r"cannot separate the controlled modes \[0, 1\]"):
            mc.modal_filter(c, mc.sensors(six, ["z[5]", "z[5]", "v[5]", "v[3]"], 0.0))
        with pytest.raises(TypeError, match="controller must be a ModalController"):
            mc.modal_filter(None, mc.sensors(six, ["z[5]", "v[5]"], 0.0))
        with pytest.raises(TypeError, match="sensors must be a modalctl.Sensors"):
            mc.modal_filter(c, ("z[5]", "v[5]"))
        with pytest.raises(ValueError, match="made for a 3-DOF structure"):
            mc.modal_filter(c, mc.sensors(mc.shear_building(1.0, 1.0, n=3),
                                          ["z[0]", "z[1]", "v[0]", "v[1]"], 0.0))

    def test_node_of_a_controlled_mode(self):
        s = mc.Structure(np.eye(3), np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0],
                                              [0.0, -1.0, 2.0]]),
                         damping=mc.modal_damping(0.02))
        c = mc.mimsc(s, [1], 1.0, 1.0, 0.1)
        with pytest.raises(ValueError, match=r"cannot separate the controlled modes \[1\]"):
            mc.modal_filter(c, mc.sensors(s, ["z[1]", "v[0]"], 0.0))


class TestCheckEstimator:
    """check_estimator (internal, shared by output_feedback and closed_loop)."""

    def test_same_design_accepted_another_refused(self, six, ctrl):
        from modalctl.loop.estimators import check_estimator
        kf = mc.kalman_filter(ctrl, mc.sensors(six, ["a[5]"], 1e-5), S0=S0)
        check_estimator(ctrl, kf)
        check_estimator(mc.mimsc(six, 2, 1e5, 1e5, 0.1), kf)     # the same design again
        for other in (mc.mimsc(six, 2, 1e5, 1e5, 0.2), mc.mimsc(six, 3, 1e5, 1e5, 0.1),
                      mc.imsc(six, 2, [1e5, 1.0], 0.1)):
            with pytest.raises(ValueError, match="the estimator was built for another "
                                                 "controller"):
                check_estimator(other, kf)
        with pytest.raises(TypeError, match="estimator must be a KalmanFilter or ModalFilter"):
            check_estimator(ctrl, "kf")


# ---------------------------------------------------------------------------
# properties over random structures and sensors

@st.composite
def building_and_sensors(draw):
    n = draw(st.integers(3, 6))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    b = mc.shear_building(1e4 * 10 ** rng.uniform(0, 2, n), 1e7 * 10 ** rng.uniform(0, 2, n),
                          damping=mc.modal_damping(rng.uniform(0.005, 0.1, n)))
    p = int(rng.integers(1, 4))
    groups = rng.choice(["a", "a", "z", "v", "drift"], p)
    channels = [f"{g}[{int(rng.integers(0, n))}]" for g in groups]
    scale = {"a": 1e-5, "z": 1e-9, "v": 1e-7, "drift": 1e-9}
    noise = [scale[g] * 10 ** rng.uniform(-1, 1) for g in groups]
    R = int(rng.integers(1, min(3, n - 1) + 1))
    pn = None if rng.uniform() < 0.3 else 10 ** rng.uniform(-5, -2)
    return b, mc.sensors(b, channels, noise), R, 10 ** rng.uniform(-3, -1), pn


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(building_and_sensors())
def test_kalman_filter_invariants(case):
    b, S, R, s0, pn = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.RepeatedFrequencyWarning)
        c = mc.mimsc(b, R, 1e5, 1e5, 0.1)
    try:
        kf = mc.kalman_filter(c, S, S0=s0, process_noise=pn)
    except ValueError as err:        # a sensor at a node of a mode: documented
        assert "cannot be estimated" in str(err)
        return
    assert riccati_residual(kf) < 1e-7
    np.testing.assert_array_equal(kf.P, kf.P.T)
    assert np.linalg.eigvalsh(kf.P).min() >= -1e-9 * np.abs(kf.P).max()
    assert np.all(kf.error_poles.real < 0)
    Gw, Hw = noise_inputs(kf)
    X = kf.P @ kf.C.T + Gw @ kf.QN @ Hw.T
    R_ = Hw @ kf.QN @ Hw.T + kf.RN
    np.testing.assert_allclose(kf.L, np.linalg.solve(R_, X.T).T, rtol=1e-8,
                               atol=1e-10 * np.abs(kf.L).max())


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(building_and_sensors())
def test_kalman_P_is_the_error_covariance(case):
    b, S, R, s0, pn = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.RepeatedFrequencyWarning)
        c = mc.mimsc(b, R, 1e5, 1e5, 0.1)
    try:
        kf = mc.kalman_filter(c, S, S0=s0, process_noise=pn)
    except ValueError as err:
        assert "cannot be estimated" in str(err)
        return
    Gw, Hw = noise_inputs(kf)
    Q, N = Gw @ kf.QN @ Gw.T, Gw @ kf.QN @ Hw.T
    Pe = error_covariance(kf.A, kf.C, kf.L, Q, N, Hw @ kf.QN @ Hw.T + kf.RN)
    np.testing.assert_allclose(kf.P, Pe, rtol=1e-5, atol=1e-7 * np.abs(Pe).max())


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(3, 7), st.integers(0, 2 ** 32 - 1))
def test_modal_filter_is_a_left_inverse(n, seed):
    """F recovers the controlled modes exactly from their own sensor readings,
    and F y = [q_c; q_c'] + (observation spillover) [q_u; q_u'] for any state."""
    rng = np.random.default_rng(seed)
    b = mc.shear_building(1e4 * 10 ** rng.uniform(0, 2, n), 1e7 * 10 ** rng.uniform(0, 2, n),
                          damping=mc.modal_damping(rng.uniform(0.005, 0.1, n)))
    R = int(rng.integers(1, n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.RepeatedFrequencyWarning)
        c = mc.mimsc(b, R, 1e5, 1e5, 0.1)
    disp = [f"{g}[{i}]" for g, i in zip(rng.choice(["z", "drift"], n), rng.permutation(n))]
    vel = [f"v[{i}]" for i in rng.permutation(n)]
    p_d, p_v = int(rng.integers(R, n + 1)), int(rng.integers(R, n + 1))
    S = mc.sensors(b, disp[:p_d] + vel[:p_v], 0.0)
    try:
        mf = mc.modal_filter(c, S)
    except ValueError as err:      # a sensor set at a node: documented
        assert "cannot separate" in str(err)
        return
    mm = c.modal_model
    C = np.asarray(mc.plant(b, sensors=S).C)[-S.p:]
    Z = np.zeros((n, n))
    T = np.block([[mm.Phi, Z], [Z, mm.Phi]])      # x = T [q; q']
    FCT = mf.F @ C @ T
    ctrl_cols = list(range(R)) + list(range(n, n + R))
    unc_cols = list(range(R, n)) + list(range(n + R, 2 * n))
    scale = max(1.0, mf.condition_number)
    np.testing.assert_allclose(FCT[:, ctrl_cols], np.eye(2 * R), atol=1e-10 * scale)
    np.testing.assert_allclose(FCT[:, unc_cols], mf.observation_spillover,
                               atol=1e-10 * scale * max(1.0, np.abs(FCT).max()))


def test_badly_scaled_model_is_solved_on_the_balanced_problem(six):
    # All six modes from accelerometers and one displacement sensor: the
    # unscaled modal problem made both Riccati solvers' Schur reordering fail.
    c = mc.mimsc(six, 6, 1e5, 1e5, 0.1)
    S = mc.sensors(six, ["a[1]", "a[3]", "a[5]", "z[5]"], 1e-5)
    kf = mc.kalman_filter(c, S, S0=0.0159, process_noise=1e-3)
    A, C, L, P = kf.A, kf.C, kf.L, kf.P
    Gt = np.hstack([kf.G[:, None], np.vstack([np.zeros((6, 6)), np.eye(6)])])
    Ht = np.hstack([kf.H[:, None], np.zeros((4, 6))])
    Rt = Ht @ kf.QN @ Ht.T + kf.RN
    N = Gt @ kf.QN @ Ht.T
    res = A @ P + P @ A.T - (P @ C.T + N) @ np.linalg.solve(Rt, (C @ P + N.T)) \
        + Gt @ kf.QN @ Gt.T
    assert np.abs(res).max() <= 1e-8 * np.abs(Gt @ kf.QN @ Gt.T).max()
    assert np.allclose(L, (P @ C.T + N) @ np.linalg.inv(Rt), rtol=1e-8, atol=0)
    assert np.all(kf.error_poles.real < 0)
