"""Tests of modalctl.imsc (and the shared ModalController)."""

import warnings

import control as ct
import numpy as np
import pytest

import modalctl as mc
from modalctl import DesignError, StabilityWarning, examples

Q_EX1 = [[57.2, 0.0], [0.0, 1.0]]
R_EX1 = 2.0



def modal_L(c):
    """L_c = M_c*^-1 Phi_c^T D of a controller's design model."""
    mm, idx = c.modal_model, list(c.modes)
    return (mm.Phi[:, idx].T @ c.structure.D) / mm.m_star[idx][:, None]


class TestExample1:
    def test_gains(self, six):
        """V_c1 = -0.2492 q1 - 0.8593 q1' (paper -0.2517, -0.8606).

        gamma = 0.004352 and beta = 5.6777 (paper 0.0044, 5.6881): the paper
        carried its rounded gamma (0.0044 x 57.2 = 0.2517) and its beta
        (5.6881 x 0.1513 = 0.8606) forward into the printed gains.
        """
        c = mc.imsc(six, 1, Q=Q_EX1, R=R_EX1)
        g1, g2 = c.g1[0], c.g2[0]
        assert g1 == pytest.approx(0.249201, abs=1e-6), f"g1 {g1:.6g}, paper 0.2517"
        assert g2 == pytest.approx(0.859258, abs=1e-6), f"g2 {g2:.6g}, paper 0.8606"
        assert abs(g1 / 0.2517 - 1) < 0.011, f"g1 {g1:.6g}, paper 0.2517 (1.0 %)"
        assert abs(g2 / 0.8606 - 1) < 0.0016, f"g2 {g2:.6g}, paper 0.8606 (0.15 %)"
        w, xi = c.modal_model.omega[0], c.modal_model.xi[0]
        assert g1 / w ** 2 == pytest.approx(0.004352, abs=5e-7), "gamma, paper 0.0044"
        assert g2 / (2 * xi * w) == pytest.approx(5.6777, abs=5e-5), "beta, paper 5.6881"
        assert c.kind == "IMSC" and c.modes == (0,) and c.s is None and c.d is None

    def test_designed_closed_loop_mode(self, six):
        """Eq. (20): omega_cl^2 = omega^2 (1 + gamma), 2 xi_cl omega_cl = 2 xi omega (1 + beta)."""
        c = mc.imsc(six, 1, Q=Q_EX1, R=R_EX1)
        mm = c.modal_model
        assert c.closed_loop_omega[0] ** 2 == pytest.approx(mm.omega[0] ** 2 + c.g1[0])
        assert 2 * c.closed_loop_xi[0] * c.closed_loop_omega[0] == pytest.approx(
            mm.two_xi_omega[0] + c.g2[0])
        p = c.closed_loop_poles
        np.testing.assert_allclose(np.sort_complex(p), np.sort_complex(
            np.roots([1.0, mm.two_xi_omega[0] + c.g2[0], mm.omega[0] ** 2 + c.g1[0]])),
            rtol=1e-12)
        assert "IMSC" in repr(c) and "<table>" in c._repr_html_()
        assert c.table()[0]["mode"] == 0


class TestTablesAndReprs:
    def test_zero_based_indices_and_plain_floats(self, six):
        """Reprs and tables print the indices the API takes: modes (0, 1, 2)."""
        c = mc.imsc(six, 3, Q_EX1, R_EX1)
        assert c.modes == (0, 1, 2)
        text = repr(c)
        assert "modes [0, 1, 2] of 6" in text, text
        assert [r["mode"] for r in c.table()] == [0, 1, 2]
        first_column = [line.split()[0] for line in text.splitlines()[2:]]
        assert first_column == ["0", "1", "2"]
        html = c._repr_html_()
        assert "<tr><td>0</td>" in html and "<tr><td>3</td>" not in html
        for row in c.table():
            for key, value in row.items():
                assert type(value) is (int if key == "mode" else float), (key, type(value))
        assert "np.float64" not in str(c.table())
        # a subset keeps its own indices
        sub = mc.imsc(six, [1, 4], Q_EX1, R_EX1)
        assert "modes [1, 4] of 6" in repr(sub)
        assert [r["mode"] for r in sub.table()] == [1, 4]

    def test_mimsc_table(self, six):
        c = mc.mimsc(six, [0, 2], 1e5, 1e5, 0.1)
        assert "modes [0, 2] of 6" in repr(c)
        rows = c.table()
        assert [r["mode"] for r in rows] == [0, 2]
        assert type(rows[0]["s"]) is float and type(rows[0]["d"]) is float
        assert "np.float64" not in str(rows)


class TestSpilloverWarning:
    """One threshold, config key spillover_warning_index, for IMSC and MIMSC."""

    def interstory(self, stories=(0, 1, 2)):
        return examples.six_story(actuators=mc.interstory_actuators(6, list(stories)))

    def test_imsc_warns_above_the_threshold(self):
        b = self.interstory()
        with pytest.warns(mc.SpilloverWarning,
                          match=r"IMSC allocation 'pinv' .*spillover index 30\.8 \(> "
                                r"spillover_warning_index = 0\.1"):
            c = mc.imsc(b, 3, Q_EX1, R_EX1)
        assert c.spillover_index == pytest.approx(30.769, abs=1e-3)

    def test_imsc_quiet_below_the_threshold(self, six, irregular):
        with warnings.catch_warnings():
            warnings.simplefilter("error", mc.SpilloverWarning)
            mc.imsc(six, 3, Q_EX1, R_EX1)  # equal masses, D = I: no spillover
            c = mc.imsc(mc.examples.ucla_math_science(), 1, [1e3, 1.0], 1.0)
        assert 1e-8 < c.spillover_index < 0.1

    @pytest.mark.parametrize("stories", [(0, 1, 2), (2, 4, 5), (0, 3, 5)])
    def test_square_layout_imsc_and_mimsc_warn_alike(self, stories):
        """m = R: the allocations are the same unique inverse, so are the warnings."""
        b = self.interstory(stories)
        for threshold in (0.1, 1e3):
            with mc.config.override(spillover_warning_index=threshold):
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    ci = mc.imsc(b, 3, Q_EX1, R_EX1)
                    cm = mc.mimsc(b, 3, 1e5, 1e5, 0.1)
            kinds = ["MIMSC" if str(w.message).startswith("MIMSC") else "IMSC"
                     for w in caught if issubclass(w.category, mc.SpilloverWarning)]
            assert ci.spillover_index == pytest.approx(cm.spillover_index, rel=1e-9)
            expected = ci.spillover_index > threshold
            assert ("IMSC" in kinds) == expected and ("MIMSC" in kinds) == expected, \
                (threshold, ci.spillover_index, kinds)


class TestClosedFormAgainstLqr:
    def test_three_modes(self, six):
        kw = dict(Q=[[57.2, 1.0], [100.0, 2.0], [10.0, 0.0]], R=[2.0, 1.0, 0.5])
        cf = mc.imsc(six, 3, **kw)
        lq = mc.imsc(six, 3, method="lqr", **kw)
        np.testing.assert_allclose(lq.g1, cf.g1, rtol=1e-9)
        np.testing.assert_allclose(lq.g2, cf.g2, rtol=1e-9)
        np.testing.assert_allclose(lq.G1, cf.G1, rtol=1e-9, atol=1e-9 * np.abs(cf.G1).max())
        assert cf.riccati_residual == 0.0 and 0 < lq.riccati_residual < 1e-9
        assert lq.design["method"] == "lqr"

    def test_non_diagonal_Q_needs_lqr(self, six):
        Q = [[57.2, 3.0], [3.0, 1.0]]
        with pytest.raises(ValueError, match="needs a diagonal Q; use method='lqr'"):
            mc.imsc(six, 1, Q=Q, R=2.0)
        c = mc.imsc(six, 1, Q=Q, R=2.0, method="lqr")
        mm = c.modal_model
        A = np.array([[0.0, 1.0], [-mm.omega[0] ** 2, -mm.two_xi_omega[0]]])
        K, _, _ = ct.lqr(A, [[0.0], [1.0]], Q, [[2.0]], method="scipy")
        np.testing.assert_allclose([c.g1[0], c.g2[0]], np.ravel(K), rtol=1e-9)


# the irregular building's pinv allocations spill over (index 0.13-0.16)
@pytest.mark.filterwarnings("ignore::modalctl.SpilloverWarning")
class TestAllocation:
    def test_pinv_is_minimum_norm_right_inverse(self, irregular):
        c = mc.imsc(irregular, 2, Q=[1e3, 1.0], R=1.0)
        L = modal_L(c)
        np.testing.assert_allclose(L @ c.P, np.eye(2), atol=1e-12)
        np.testing.assert_allclose(c.P, np.linalg.pinv(L), rtol=1e-12)
        # Any other right inverse P + N (L N = 0) has a larger norm.
        N = np.linalg.svd(L)[2][2:].T @ np.ones((3, 2))
        assert np.linalg.norm(c.P + N) > np.linalg.norm(c.P)
        np.testing.assert_allclose(c.G1, c.P * c.g1, rtol=1e-14)
        np.testing.assert_allclose(c.G2, c.P * c.g2, rtol=1e-14)

    def test_pinv_uniform_mass_D_identity(self, six):
        """With D = I and uniform masses the minimum-norm inverse is M Phi_c."""
        c = mc.imsc(six, 2, Q=[1.0, 1.0], R=1.0)
        mm = c.modal_model
        np.testing.assert_allclose(c.P, six.M @ mm.Phi[:, :2], rtol=1e-12)
        assert c.spillover_index < 1e-12

    def test_weighted(self, irregular):
        W = np.diag([1.0, 2.0, 3.0, 4.0, 5.0])
        c = mc.imsc(irregular, 2, Q=[1e3, 1.0], R=1.0, allocation="weighted", weight=W)
        L = modal_L(c)
        np.testing.assert_allclose(L @ c.P, np.eye(2), atol=1e-12)
        Wi = np.linalg.inv(W)
        np.testing.assert_allclose(c.P, Wi @ L.T @ np.linalg.inv(L @ Wi @ L.T), rtol=1e-10)
        same = mc.imsc(irregular, 2, Q=[1e3, 1.0], R=1.0, allocation="weighted",
                       weight=np.eye(5))
        np.testing.assert_allclose(same.P, mc.imsc(irregular, 2, Q=[1e3, 1.0], R=1.0).P,
                                   rtol=1e-10)
        assert c.design["weight"] == W.tolist()

    def test_mass_allocation_equals_mimsc(self, irregular):
        """allocation='mass' (W = D^T M^-1 D) is the MIMSC allocation: P = M Phi_c."""
        c = mc.imsc(irregular, 2, Q=[1e3, 1.0], R=1.0, allocation="mass")
        np.testing.assert_allclose(c.P, irregular.M @ c.modal_model.Phi[:, :2], rtol=1e-12)
        assert c.spillover_index < 1e-12
        assert mc.imsc(irregular, 2, Q=[1e3, 1.0], R=1.0).spillover_index > 1e-3

    def test_physical_gain(self, irregular):
        """u = -K [z; v] = -G1 q_c - G2 q_c' with q_c = F z the modal filter."""
        c = mc.imsc(irregular, [0, 2], Q=[1e3, 1.0], R=1.0)
        mm = c.modal_model
        F = c.modal_filter
        np.testing.assert_allclose(F @ mm.Phi[:, [0, 2]], np.eye(2), atol=1e-12)
        np.testing.assert_allclose(F @ mm.Phi[:, [1, 3, 4]], 0.0, atol=1e-12)
        np.testing.assert_allclose(c.K, np.hstack([c.G1 @ F, c.G2 @ F]), rtol=1e-14)
        blk = c.statespace
        assert blk.nstates == 0 and blk.input_labels[0] == "z[0]"
        assert blk.output_labels == ["u[0]", "u[1]", "u[2]", "u[3]", "u[4]"]
        np.testing.assert_allclose(blk.D, -c.K)

    def test_fewer_actuators(self, six):
        b = examples.six_story(actuators=[0, 2, 5])
        c = mc.imsc(b, 2, Q=Q_EX1, R=R_EX1)
        np.testing.assert_allclose(modal_L(c) @ c.P, np.eye(2), atol=1e-12)
        assert c.P.shape == (3, 2)
        assert c.spillover_index > 0.1


# the irregular building's pinv allocations spill over (index 0.13-0.16)
@pytest.mark.filterwarnings("ignore::modalctl.SpilloverWarning")
class TestWeightsAndOptions:
    def test_weight_forms(self, six):
        ref = mc.imsc(six, 3, Q=np.diag([5.0, 1.0]), R=2.0)
        for Q in ([5.0, 1.0], [[5.0, 1.0]] * 3, [np.diag([5.0, 1.0])] * 3):
            c = mc.imsc(six, 3, Q=Q, R=[2.0, 2.0, 2.0])
            np.testing.assert_array_equal(c.g1, ref.g1)
            np.testing.assert_array_equal(c.Q, ref.Q)
        assert ref.Q.shape == (3, 2, 2) and ref.R.shape == (3,)

    def test_two_by_two_Q_with_two_modes_is_a_matrix(self, six):
        """With R = 2 a (2, 2) Q is the shared 2x2 weight, not two diagonals."""
        c = mc.imsc(six, 2, Q=[[5.0, 0.0], [0.0, 1.0]], R=2.0)
        np.testing.assert_array_equal(c.Q, [np.diag([5.0, 1.0])] * 2)
        with pytest.raises(ValueError, match="must be symmetric"):
            mc.imsc(six, 2, Q=[[5.0, 1.0], [3.0, 1.0]], R=2.0)

    def test_per_mode_weights(self, six):
        c = mc.imsc(six, [0, 3, 4], Q=[[57.2, 1.0], [1e3, 1.0], [1.0, 1.0]],
                    R=[2.0, 0.5, 1.0])
        single = mc.imsc(six, [3], Q=[1e3, 1.0], R=0.5)
        assert c.g1[1] == pytest.approx(single.g1[0], rel=1e-14)
        assert c.modes == (0, 3, 4)

    def test_gain_does_not_depend_on_normalization(self, irregular):
        """q_j and V_j scale alike with the mode shape, so Q and R mean the same."""
        ref = mc.imsc(irregular, 2, Q=[1e3, 1.0], R=1.0)
        for norm in ("mass", "max"):
            c = mc.imsc(irregular, 2, Q=[1e3, 1.0], R=1.0, normalization=norm)
            assert c.modal_model.normalization == norm
            np.testing.assert_allclose(c.K, ref.K, rtol=1e-12, atol=1e-12 * abs(ref.K).max())
            np.testing.assert_allclose(c.g1, ref.g1, rtol=1e-12)

    def test_modal_model_input(self, irregular):
        mm = mc.modal_analysis(irregular, normalization="max")
        c = mc.imsc(mm, 1, Q=[1e3, 1.0], R=1.0)
        assert c.modal_model is mm
        with pytest.raises(ValueError, match="normalization 'unit' differs from the given "
                                             "ModalModel's 'max'"):
            mc.imsc(mm, 1, Q=[1e3, 1.0], R=1.0, normalization="unit")

    def test_zero_damping(self, three_story):
        """An undamped structure: g2 = sqrt(2 g1 + Q2 / R) is finite."""
        b = three_story
        c = mc.imsc(b, 3, Q=[1.0, 1.0], R=1.0)
        assert np.all(np.isfinite(c.g2)) and np.all(c.g2 > 0)
        np.testing.assert_allclose(c.g2, np.sqrt(2 * c.g1 + 1.0), rtol=1e-14)

    def test_uncontrolled_undamped_mode_warns(self, three_story):
        b = three_story
        with pytest.warns(StabilityWarning, match="uncontrolled mode 1"):
            mc.imsc(b, 1, Q=[1.0, 1.0], R=1.0)

    def test_zero_q2_on_damped_mode_is_fine(self, six):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            c = mc.imsc(six, 1, Q=[0.0, 0.0], R=1.0)
        np.testing.assert_allclose([c.g1[0], c.g2[0]], 0.0, atol=1e-15)


class TestErrors:
    def test_modes(self, six):
        Q, R = [1.0, 1.0], 1.0
        with pytest.raises(ValueError, match=r"mode index 6 is out of range 0..5"):
            mc.imsc(six, [6], Q, R)
        with pytest.raises(ValueError, match=r"number of controlled modes must be in 1..6"):
            mc.imsc(six, 7, Q, R)
        with pytest.raises(ValueError, match=r"number of controlled modes must be in 1..6"):
            mc.imsc(six, 0, Q, R)
        with pytest.raises(ValueError, match=r"must not repeat a mode: got \[0, 0\]"):
            mc.imsc(six, [0, 0], Q, R)
        with pytest.raises(TypeError, match="modes must be a count or a sequence"):
            mc.imsc(six, True, Q, R)
        with pytest.raises(TypeError, match="sequence of integer mode indices"):
            mc.imsc(six, [True], Q, R)
        with pytest.raises(TypeError, match="sequence of integer mode indices"):
            mc.imsc(six, [0.5], Q, R)
        with pytest.raises(ValueError, match="must name at least one mode"):
            mc.imsc(six, [], Q, R)

    def test_weights(self, six):
        with pytest.raises(ValueError, match="Q of controlled mode 0 must be positive "
                                             "semi-definite"):
            mc.imsc(six, 1, [[1.0, 2.0], [2.0, 1.0]], 1.0)
        with pytest.raises(ValueError, match="Q of controlled mode 1 must be positive "
                                             "semi-definite"):
            mc.imsc(six, 3, [[1.0, 1.0], [-1.0, 1.0], [1.0, 1.0]], 1.0)
        with pytest.raises(ValueError, match=r"Q must be 2x2, a pair, or one per controlled "
                                             r"mode \(1\), got shape \(3, 3\)"):
            mc.imsc(six, 1, np.eye(3), 1.0)
        with pytest.raises(ValueError, match="Q of controlled mode 0 must be symmetric"):
            mc.imsc(six, 1, [[1.0, 0.1], [0.0, 1.0]], 1.0, method="lqr")
        with pytest.raises(ValueError, match="Q .* must contain only finite values"):
            mc.imsc(six, 1, [np.nan, 1.0], 1.0)
        with pytest.raises(ValueError, match="R must be positive: R = 0 for controlled "
                                             "mode 0"):
            mc.imsc(six, 1, [1.0, 1.0], 0.0)
        with pytest.raises(ValueError, match="R must be positive: R = -1 for controlled "
                                             "mode 1"):
            mc.imsc(six, 2, [1.0, 1.0], [1.0, -1.0])
        with pytest.raises(ValueError, match="R must have 2 entries, got 3"):
            mc.imsc(six, 2, [1.0, 1.0], [1.0, 1.0, 1.0])

    @pytest.mark.parametrize("Q,R,what", [
        ([57.2 + 1j, 1.0], 2.0, "Q .*got a complex value"),
        (np.array([57.2 + 0j, 1.0]), 2.0, "Q .*got complex values"),
        (np.diag([57.2, 1.0]).astype(complex), 2.0, "Q .*got complex values"),
        ([True, 1.0], 2.0, "Q .*got a boolean"),
        (["57.2", "1"], 2.0, "Q .*got a string"),
        ([57.2, 1.0], 2.0 + 0j, "R must be a real number .*got a complex value"),
        ([57.2, 1.0], np.complex128(2.0), "R must be a real number .*got a complex value"),
        ([57.2, 1.0], "2", "R must be a real number or one per controlled mode, got a "
                           "string in '2'"),
        ([57.2, 1.0], True, "R must be a real number .*got a boolean in True"),
        ([57.2, 1.0], [2.0, np.True_], "R must be a real number .*got a boolean"),
    ])
    def test_weights_must_be_real_numbers(self, six, Q, R, what):
        """numpy would read these as numbers (dropping an imaginary part with a
        ComplexWarning at most); they are refused."""
        n = 2 if np.ndim(R) == 1 else 1
        with pytest.raises(TypeError, match=what):
            mc.imsc(six, n, Q, R)

    def test_complex_weight_matrix(self, six):
        with pytest.raises(TypeError, match="weight must be real numbers, got complex"):
            mc.imsc(six, 1, Q_EX1, R_EX1, allocation="weighted",
                    weight=np.eye(6, dtype=complex))

    def test_non_finite_mode_index(self, six):
        for modes in ([np.inf], [0, np.nan], [-np.inf]):
            with pytest.raises(TypeError, match=r"modes must be a count or a sequence "
                                                r"of integer mode indices"):
                mc.imsc(six, modes, Q_EX1, R_EX1)
        with pytest.raises(ValueError, match=r"mode index 1e\+300 is out of range 0\.\.5"):
            mc.imsc(six, [1e300], Q_EX1, R_EX1)

    def test_options(self, six):
        with pytest.raises(ValueError, match=r"method must be one of \('closed-form', "
                                             r"'lqr'\), got 'riccati'"):
            mc.imsc(six, 1, [1.0, 1.0], 1.0, method="riccati")
        with pytest.raises(ValueError, match="allocation must be 'pinv', 'weighted' or "
                                             "'mass', got 'lsq'"):
            mc.imsc(six, 1, [1.0, 1.0], 1.0, allocation="lsq")
        with pytest.raises(ValueError, match="normalization must be one of"):
            mc.imsc(six, 1, [1.0, 1.0], 1.0, normalization="l2")
        with pytest.raises(ValueError, match="allocation='weighted' needs weight="):
            mc.imsc(six, 1, [1.0, 1.0], 1.0, allocation="weighted")
        with pytest.raises(ValueError, match="weight is used only with "
                                             "allocation='weighted', not 'pinv'"):
            mc.imsc(six, 1, [1.0, 1.0], 1.0, weight=np.eye(6))
        with pytest.raises(ValueError, match="weight must be a scalar, a vector of 6 or a "
                                             "6 x 6 matrix"):
            mc.imsc(six, 1, [1.0, 1.0], 1.0, allocation="weighted", weight=np.eye(5))
        with pytest.raises(ValueError, match="weight must be positive definite"):
            mc.imsc(six, 1, [1.0, 1.0], 1.0, allocation="weighted",
                    weight=np.diag([1.0, 1, 1, 1, 1, 0]))
        with pytest.raises(TypeError, match="structure must be a modalctl.Structure or "
                                            "ModalModel"):
            mc.imsc(np.eye(6), 1, [1.0, 1.0], 1.0)

    def test_fewer_actuators_than_modes(self):
        b = examples.six_story(actuators=[0])
        with pytest.raises(DesignError, match="1 actuators cannot control 2 modes: modal "
                                              "space control needs m >= R"):
            mc.imsc(b, 2, [1.0, 1.0], 1.0)

    def test_actuator_cannot_reach_mode(self):
        """Two uncoupled oscillators, one actuator on the first: mode 1 is unreachable."""
        s = mc.Structure(np.eye(2), np.diag([1.0, 4.0]), D=[[1.0], [0.0]],
                         damping=mc.modal_damping(0.02))
        with pytest.raises(DesignError, match="cannot excite the controlled modes"):
            mc.imsc(s, [1], [1.0, 1.0], 1.0)
        mc.imsc(s, [0], [1.0, 1.0], 1.0)

    def test_zero_weight_on_undamped_mode_is_unstable(self, three_story):
        b = three_story
        with pytest.raises(DesignError, match="leaves controlled mode 0 unstable or "
                                              "marginally stable"):
            mc.imsc(b, 3, [0.0, 0.0], 1.0)
