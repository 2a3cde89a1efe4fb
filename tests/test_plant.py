"""Tests of modalctl.plant: the full and modal state-space plants."""

import control as ct
import numpy as np
import pytest

import modalctl as mc
# internal: the one signal-name builder the plant's labels follow
from modalctl._core.signals import signal_names
# internal: the plant's output map and names are tested directly
from modalctl.loop.plant import drift_matrix, output_names

W = np.logspace(-0.5, 2.5, 40)  # rad/s, around the six-story band (7.6-61 rad/s)



@pytest.fixture(scope="module")
def irregular():
    """conftest's five-story building, with three actuators and Rayleigh damping."""
    return mc.shear_building([3e5, 2.5e5, 2e5, 1.8e5, 1.5e5], [5e8, 4e8, 3e8, 2e8, 1e8],
                             damping=mc.rayleigh_damping(0.03), actuators=[0, 2, 4])


def physical_part(modal):
    """The z, v, a, drift outputs of a modal plant, in the plant's order."""
    n = (modal.noutputs - modal.nstates) // 4  # outputs: q, dq, then 4 n
    names = output_names(n)
    return modal[[modal.output_labels.index(s) for s in names], :]


def assert_same_response(sys1, sys2, rtol=1e-10):
    """Frequency responses equal, entry by entry relative to each channel's peak."""
    h1 = sys1.frequency_response(W).complex
    h2 = sys2.frequency_response(W).complex
    peak = np.abs(h1).max(axis=-1, keepdims=True)
    err = np.abs(h1 - h2) / np.where(peak > 0, peak, 1.0)
    i, j, k = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() <= rtol, (f"output {sys1.output_labels[i]}, input "
                               f"{sys1.input_labels[j]} at {W[k]:.3g} rad/s: "
                               f"{h1[i, j, k]:.6g} vs {h2[i, j, k]:.6g}")


class TestPlant:
    def test_signal_names(self, irregular):
        P = mc.plant(irregular)
        n, m = 5, 3
        assert P.input_labels == ["u[0]", "u[1]", "u[2]", "ag"]
        assert P.state_labels == signal_names("z", n) + signal_names("v", n)
        assert P.output_labels == (signal_names("z", n) + signal_names("v", n)
                                   + signal_names("a", n) + signal_names("drift", n))
        assert (P.nstates, P.ninputs, P.noutputs) == (2 * n, m + 1, 4 * n)
        assert mc.plant(irregular, name="x.y").name == "xy"

    def test_poles_equal_modal_poles(self, six):
        mm = mc.modal_analysis(six)
        w, xi = mm.omega, mm.xi
        expected = np.concatenate([-xi * w + 1j * w * np.sqrt(1 - xi ** 2),
                                   -xi * w - 1j * w * np.sqrt(1 - xi ** 2)])
        poles = ct.poles(mc.plant(six))
        for p in expected:
            assert np.min(np.abs(poles - p)) < 1e-10 * abs(p), f"modal pole {p} missing"

    def test_state_equations(self, irregular):
        """x' = [[0, I], [-M^-1 K, -M^-1 C]] x + [[0, 0], [M^-1 D, -r]] [u; a_g]."""
        s = irregular
        P = mc.plant(s)
        rng = np.random.default_rng(0)
        z, v, u, ag = rng.normal(size=5), rng.normal(size=5), rng.normal(size=3) * 1e5, 0.7
        x, inp = np.r_[z, v], np.r_[u, ag]
        dx = P.A @ x + P.B @ inp
        acc_rel = np.linalg.solve(s.M, s.D @ u - s.K @ z - s.C @ v) - s.r * ag
        np.testing.assert_allclose(dx, np.r_[v, acc_rel], rtol=1e-12, atol=1e-12)
        y = P.C @ x + P.D @ inp
        np.testing.assert_allclose(y[:5], z, rtol=1e-14)
        np.testing.assert_allclose(y[5:10], v, rtol=1e-14)

    def test_absolute_acceleration(self, irregular):
        """a = z'' + r a_g = M^-1 (D u - K z - C v), no feed-through from a_g."""
        s = irregular
        P = mc.plant(s)
        rng = np.random.default_rng(1)
        z, v, u = rng.normal(size=5), rng.normal(size=5), rng.normal(size=3) * 1e5
        for ag in (0.0, 3.0):
            y = P.C @ np.r_[z, v] + P.D @ np.r_[u, ag]
            expected = np.linalg.solve(s.M, s.D @ u - s.K @ z - s.C @ v)
            np.testing.assert_allclose(y[10:15], expected, rtol=1e-11,
                                       atol=1e-12 * np.abs(expected).max())
        np.testing.assert_array_equal(P.D[10:15, 3], 0.0)

    def test_drift(self, irregular):
        P = mc.plant(irregular)
        z = np.array([1.0, 3.0, 6.0, 10.0, 15.0])
        y = P.C @ np.r_[z, np.zeros(5)]
        np.testing.assert_allclose(y[15:], [1.0, 2.0, 3.0, 4.0, 5.0])
        np.testing.assert_array_equal(drift_matrix(3), [[1, 0, 0], [-1, 1, 0], [0, -1, 1]])

    def test_static_response(self):
        """A static base acceleration a_g is the load -M r a_g: z = -K^-1 M r a_g."""
        b = mc.shear_building([2.0, 1.0], [300.0, 100.0], damping=mc.modal_damping(0.05))
        P = mc.plant(b)
        dc = ct.dcgain(P[["z[0]", "z[1]"], "ag"])
        np.testing.assert_allclose(np.ravel(dc), -np.linalg.solve(b.K, b.M @ b.r),
                                   rtol=1e-12)

    def test_sparse_structure(self):
        masses = np.linspace(1e5, 2e5, 8)
        dense = mc.shear_building(masses, 1e8, damping=mc.modal_damping(0.02))
        sparse = mc.shear_building(masses, 1e8, damping=mc.modal_damping(0.02),
                                   sparse=True)
        Pd, Ps = mc.plant(dense), mc.plant(sparse)
        for a, b in ((Pd.A, Ps.A), (Pd.B, Ps.B), (Pd.C, Ps.C), (Pd.D, Ps.D)):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10 * np.abs(a).max())

    def test_errors(self):
        with pytest.raises(TypeError, match="structure must be a modalctl.Structure"):
            mc.plant(np.eye(2))


class TestModalPlant:
    @pytest.mark.parametrize("fixture", ["six", "irregular"])
    def test_all_modes_equal_full_plant(self, fixture, request):
        s = request.getfixturevalue(fixture)
        mm = mc.modal_analysis(s)
        assert_same_response(mc.plant(s), physical_part(mc.modal_plant(mm)), rtol=1e-10)

    def test_all_modes_any_normalization(self, irregular):
        P = mc.plant(irregular)
        for norm in ("mass", "max"):
            mm = mc.modal_analysis(irregular, normalization=norm)
            assert_same_response(P, physical_part(mc.modal_plant(mm)), rtol=1e-10)

    def test_signals_and_subsets(self, six):
        mm = mc.modal_analysis(six)
        Pm = mc.modal_plant(mm, [0, 2])
        assert Pm.state_labels == ["q[0]", "q[1]", "dq[0]", "dq[1]"]
        assert Pm.output_labels[:4] == ["q[0]", "q[1]", "dq[0]", "dq[1]"]
        assert Pm.output_labels[4:] == output_names(6)
        assert Pm.input_labels == signal_names("u", 6) + ["ag"]
        assert mc.modal_plant(mm, 2).nstates == 4
        assert mc.modal_plant(mm).nstates == 12
        poles = np.sort_complex(ct.poles(Pm))
        w, xi = mm.omega[[0, 2]], mm.xi[[0, 2]]
        expected = np.sort_complex(np.concatenate([
            -xi * w + 1j * w * np.sqrt(1 - xi ** 2), -xi * w - 1j * w * np.sqrt(1 - xi ** 2)]))
        np.testing.assert_allclose(poles, expected, rtol=1e-12)

    def test_one_mode_is_a_sdof(self, six):
        """q'' + 2 xi w q' + w^2 q = -Gamma a_g: DC gain -Gamma / w^2."""
        mm = mc.modal_analysis(six)
        Pm = mc.modal_plant(mm, 1)
        dc = float(np.real(ct.dcgain(Pm["q[0]", "ag"])))
        assert dc == pytest.approx(-mm.participation[0] / mm.omega[0] ** 2, rel=1e-12)

    def test_truncated_acceleration_keeps_rigid_part(self, six):
        """With one mode kept the a_g feed-through is r - phi_1 Gamma_1 (not zero)."""
        mm = mc.modal_analysis(six)
        Pm = mc.modal_plant(mm, 1)
        D = Pm[["a[0]", "a[5]"], "ag"].D
        expected = six.r - mm.Phi[:, 0] * mm.participation[0]
        np.testing.assert_allclose(np.ravel(D), expected[[0, 5]], rtol=1e-12)

    def test_errors(self, six):
        mm = mc.modal_analysis(six)
        with pytest.raises(TypeError, match="modal_model must be a ModalModel"):
            mc.modal_plant(six)
        with pytest.raises(ValueError, match="mode index 6 is out of range"):
            mc.modal_plant(mm, [6])
        with pytest.raises(ValueError, match="must not repeat a mode"):
            mc.modal_plant(mm, [1, 1])


class TestPlantWithSensors:
    CHANNELS = ["a[4]", "z[0]", "v[2]", "drift[3]", "a[1]"]

    def sensors(self, s):
        return mc.sensors(s, self.CHANNELS, [1e-5, 1e-8, 1e-7, 1e-8, 2e-5])

    def test_y_rows_are_the_channels_plus_noise(self, irregular):
        S = self.sensors(irregular)
        P0, P = mc.plant(irregular), mc.plant(irregular, sensors=S)
        n, m, p = 5, 3, 5
        assert P.input_labels == P0.input_labels + ["noise[0]", "noise[1]", "noise[2]",
                                                    "noise[3]", "noise[4]"]
        assert P.output_labels == P0.output_labels + S.labels
        assert P.state_labels == P0.state_labels
        np.testing.assert_array_equal(P.A, P0.A)
        rows = [P0.output_labels.index(c) for c in self.CHANNELS]
        np.testing.assert_array_equal(P.C[:4 * n], P0.C)
        np.testing.assert_array_equal(P.C[4 * n:], P0.C[rows])
        np.testing.assert_array_equal(P.D[4 * n:, :m + 1], P0.D[rows])
        np.testing.assert_array_equal(P.D[4 * n:, m + 1:], np.eye(p))
        np.testing.assert_array_equal(P.D[:4 * n, :m + 1], P0.D)
        assert not np.any(P.D[:4 * n, m + 1:]) and not np.any(P.B[:, m + 1:])
        np.testing.assert_array_equal(P.B[:, :m + 1], P0.B)

    def test_y_in_a_simulation(self, irregular):
        """y[k] is the channel's output plus noise[k], sample by sample."""
        S = self.sensors(irregular)
        P = mc.plant(irregular, sensors=S)
        t = np.linspace(0.0, 0.5, 101)
        U = np.zeros((P.ninputs, t.size))
        U[P.input_labels.index("ag")] = np.sin(15 * t)
        U[P.input_labels.index("u[1]")] = 1e4 * np.cos(9 * t)
        noise = S.noise_samples(t.size, t[1] - t[0], seed=4)
        U[-5:] = noise
        out = ct.forced_response(P, t, U).outputs
        for k, c in enumerate(self.CHANNELS):
            np.testing.assert_allclose(out[P.output_labels.index(f"y[{k}]")],
                                       out[P.output_labels.index(c)] + noise[k],
                                       rtol=1e-12, atol=1e-12 * np.abs(out).max())

    def test_accelerometer_feeds_through_u_only(self, irregular):
        P = mc.plant(irregular, sensors=self.sensors(irregular))
        D = P[["y[0]", "y[4]"], ["u[0]", "u[1]", "u[2]", "ag"]].D
        np.testing.assert_allclose(D[:, :3], np.linalg.solve(irregular.M, irregular.D)[[4, 1]],
                                   rtol=1e-14)
        assert not np.any(D[:, 3])
        assert not np.any(P[["y[1]", "y[2]", "y[3]"], ["u[0]", "ag"]].D)

    @pytest.mark.parametrize("norm", ["unit", "mass"])
    def test_modal_plant_with_all_modes_equals_the_plant(self, irregular, norm):
        """Classical damping: the same transfer from u, ag and noise to every y."""
        S = self.sensors(irregular)
        mm = mc.modal_analysis(irregular, normalization=norm)
        Pm = mc.modal_plant(mm, sensors=S)
        assert Pm.input_labels[-5:] == S.noise_labels and Pm.output_labels[-5:] == S.labels
        assert_same_response(mc.plant(irregular, sensors=S)[S.labels, :], Pm[S.labels, :],
                             rtol=1e-9)

    def test_truncated_modal_plant_accelerometer_ag_feedthrough(self, six):
        S = mc.sensors(six, ["a[5]", "z[5]", "a[0]", "v[3]"], 1e-5)
        mm = mc.modal_analysis(six)
        for modes in ([0], [0, 2]):
            Pm = mc.modal_plant(mm, modes, sensors=S)
            phi = mm.Phi[:, modes]
            M = np.asarray(six.M)
            mstar = np.diag(phi.T @ M @ phi)
            gamma = phi.T @ M @ six.r / mstar
            expected = six.r - phi @ gamma
            D = np.ravel(Pm[S.labels, "ag"].D)
            np.testing.assert_allclose(D[[0, 2]], expected[[5, 0]], rtol=1e-12)
            assert D[1] == 0 and D[3] == 0
            assert abs(D[0]) > 0.1       # not negligible with one or two modes
            # from u: the kept modes' part phi (M*^-1 phi^T D) of M^-1 D
            Du = Pm["y[0]", [f"u[{j}]" for j in range(6)]].D
            np.testing.assert_allclose(np.ravel(Du), phi[5] @ ((phi.T @ six.D) / mstar[:, None]),
                                       rtol=1e-12)

    def test_truncated_modal_plant_tends_to_the_plant_at_low_frequency(self, six):
        """With the ag feed-through the truncated model's accelerometer keeps
        the rigid-body part, so below the first mode it matches the plant."""
        S = mc.sensors(six, ["a[3]"], 1e-5)
        Pm = mc.modal_plant(mc.modal_analysis(six), 2, sensors=S)["y[0]", "ag"]
        P = mc.plant(six, sensors=S)["y[0]", "ag"]
        w = np.array([0.05, 0.2])
        np.testing.assert_allclose(Pm.frequency_response(w).complex.ravel(),
                                   P.frequency_response(w).complex.ravel(), rtol=1e-3)

    def test_errors(self, six, irregular):
        S = self.sensors(irregular)
        for make in (lambda s: mc.plant(s, sensors=S),
                     lambda s: mc.modal_plant(mc.modal_analysis(s), sensors=S)):
            with pytest.raises(ValueError, match="sensors were made for a 5-DOF structure, "
                                                 "this one has 6 DOFs"):
                make(six)
        with pytest.raises(TypeError, match="sensors must be a modalctl.Sensors"):
            mc.plant(six, sensors=["a[0]"])
        with pytest.raises(TypeError, match="sensors must be a modalctl.Sensors"):
            mc.modal_plant(mc.modal_analysis(six), sensors="a[0]")
