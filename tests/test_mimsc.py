"""Tests of modalctl.mimsc, including the paper's Example 2."""

import re
import warnings

import numpy as np
import pytest

import modalctl as mc
from modalctl import DesignError, SpilloverWarning, examples
# internal: control.lqr with a residual check, the reference for the closed form
from modalctl.design.modal_lqr import lqr_checked

# Paper, Example 2 (Q1 = Q2 = 1e5, R1 = 0.1, first mode, D = I).
PAPER_S1 = 8.725e3        # N/m
PAPER_D1 = 5.396e5        # N s/m
PAPER_G1 = np.array([1158, 2249, 3209, 3983, 4525, 4805], dtype=float)
PAPER_G2 = np.array([71610, 13912, 19848, 24634, 27991, 29717], dtype=float)
# Appendix A's first mode shape (no misprints in this column).
PAPER_PHI1 = np.array([0.1327, 0.2578, 0.3678, 0.4565, 0.5187, 0.5507])



class TestExample2:
    def test_modal_gains(self, example2):
        """s1 = 8730 (paper 8725, 0.06 %), d1 = 5.430e5 (paper 5.396e5).

        d1 differs from the paper's by 0.63 %: the paper's Eq. (51) drops a
        factor 2 (its own formula gives 5.404e5, see test_modal_lqr), and it
        prints a value that matches neither.
        """
        s1, d1 = example2.s[0], example2.d[0]
        assert s1 == pytest.approx(8730.365, rel=1e-6)
        assert abs(s1 / PAPER_S1 - 1) < 7e-4, f"s1 {s1:.6g}, paper {PAPER_S1:g}"
        assert d1 == pytest.approx(5.42987e5, rel=1e-5)
        assert abs(d1 / PAPER_D1 - 1) < 7e-3, f"d1 {d1:.6g}, paper {PAPER_D1:g}"
        assert example2.kind == "MIMSC"
        np.testing.assert_allclose(example2.g1, example2.s / 3.456e5, rtol=1e-14)
        np.testing.assert_allclose(example2.R, [0.1 * 3.456e5], rtol=1e-14)

    def test_G1(self, example2):
        """G1 = M phi_1 s1 / m1* (Eq. 40) against the paper to 0.1 %."""
        G1 = example2.G1[:, 0]
        for i, (g, p) in enumerate(zip(G1, PAPER_G1)):
            assert abs(g / p - 1) < 1e-3, f"G1[{i}]: computed {g:.6g}, paper {p:g}"
        np.testing.assert_allclose(G1, [1158.94, 2250.53, 3211.33, 3985.49, 4528.04,
                                        4807.43], rtol=1e-5)

    def test_G2(self, example2):
        """G2 = M phi_1 d1 / m1*: the paper's entries 2-6 lost a digit.

        Computed G2 = 72081, 139972, 199729, 247879, 281622, 298999 N s/m.
        The paper prints 71610, 13912, 19848, 24634, 27991, 29717: the first
        is 0.66 % below ours (its d1 is 0.63 % low), the other five are ten
        times smaller still. All six are the paper's own d1 x phi_i1 (from
        its Appendix A) with entries 2-6 divided by ten, to 0.02 %: a
        transcription error, not a different design.
        """
        G2 = example2.G2[:, 0]
        np.testing.assert_allclose(G2, [72081, 139972, 199729, 247879, 281622, 298999],
                                   rtol=1e-5)
        assert abs(G2[0] / PAPER_G2[0] - 1) < 7e-3, \
            f"G2[0]: computed {G2[0]:.6g}, paper {PAPER_G2[0]:g}"
        for i in range(1, 6):
            assert abs(G2[i] / (10 * PAPER_G2[i]) - 1) < 7e-3, (
                f"G2[{i}]: computed {G2[i]:.6g}, paper {PAPER_G2[i]:g} (x10 = "
                f"{10 * PAPER_G2[i]:g})")
        paper_own = PAPER_D1 * PAPER_PHI1 * np.r_[1.0, [0.1] * 5]
        np.testing.assert_allclose(PAPER_G2, paper_own, rtol=2e-4)
        # The printed G1 is consistent with the printed s1 in the same way, undivided.
        np.testing.assert_allclose(PAPER_G1, PAPER_S1 * PAPER_PHI1, rtol=5e-4)

    def test_eq38_and_decoupling(self, six, example2):
        """D G1 = M Phi_c M_c*^-1 s, H G1 = [s; 0] (Eqs. 36, 38)."""
        c = mc.mimsc(six, 3, Q1=1e5, Q2=1e5, R1=0.1)
        mm = c.modal_model
        phic = mm.Phi[:, :3]
        np.testing.assert_allclose(six.D @ c.G1, six.M @ phic * (c.s / mm.m_star[:3]),
                                   rtol=1e-12)
        H = mm.Phi.T @ six.D
        HG1, HG2 = H @ c.G1, H @ c.G2
        np.testing.assert_allclose(HG1[:3], np.diag(c.s), atol=1e-9 * c.s.max())
        np.testing.assert_allclose(HG2[:3], np.diag(c.d), atol=1e-9 * c.d.max())
        np.testing.assert_allclose(HG1[3:], 0.0, atol=1e-12 * c.s.max())
        np.testing.assert_allclose(HG2[3:], 0.0, atol=1e-12 * c.d.max())
        assert c.spillover_index < 1e-12
        assert "MIMSC" in repr(c) and "s (N/m)" in c._repr_html_()
        assert set(c.table()[0]) >= {"s", "d", "g1", "g2"}


class TestAgainstLqr:
    def test_closed_form_equals_lqr(self, six):
        kw = dict(Q1=[1e5, 1e4, 1e3], Q2=[1e5, 1e3, 0.0], R1=0.1)
        cf = mc.mimsc(six, 3, **kw)
        lq = mc.mimsc(six, 3, method="lqr", **kw)
        np.testing.assert_allclose(lq.s, cf.s, rtol=1e-9)
        np.testing.assert_allclose(lq.d, cf.d, rtol=1e-9)
        np.testing.assert_allclose(lq.G2, cf.G2, rtol=1e-9, atol=1e-9 * np.abs(cf.G2).max())
        assert lq.riccati_residual < 1e-9 and cf.riccati_residual == 0.0

    @pytest.mark.parametrize("fixture", ["six", "irregular"])
    def test_full_order_riccati(self, fixture, request):
        """control.lqr on the 2R-state system of Eq. (41) with R = R1 M^-1.

        Y = (q_c, q_c'), B = [0; M_c*^-1 Phi_c^T], Q = diag(Q1, Q2),
        u = -R^-1 B^T P Y (Eq. 43): the gain is MIMSC's [G1, G2] (R = 2).
        slycot's solution is off by ~1e-6 here; lqr_checked takes control.lqr's
        scipy solution after checking the Riccati residual, which agrees to
        ~1e-11.
        """
        s = request.getfixturevalue(fixture)
        nR, Q1, Q2, R1 = 2, 1e5, 1e4, 0.1
        c = mc.mimsc(s, nR, Q1=Q1, Q2=Q2, R1=R1)
        mm = c.modal_model
        phic, mc_star = mm.Phi[:, :nR], mm.m_star[:nR]
        A = np.block([[np.zeros((nR, nR)), np.eye(nR)],
                      [-np.diag(mm.omega[:nR] ** 2), -np.diag(mm.two_xi_omega[:nR])]])
        B = np.vstack([np.zeros((nR, s.n)), phic.T / mc_star[:, None]])
        Q = np.diag([Q1] * nR + [Q2] * nR)
        K, res = lqr_checked(A, B, Q, R1 * np.linalg.inv(s.M))
        assert res < 1e-9
        full = np.hstack([c.G1, c.G2])
        err = np.abs(K - full) / np.abs(full).max(axis=0)  # relative to each column
        assert err.max() < 1e-9, f"full-order gain differs from MIMSC's by {err.max():.2g}"



class TestActuatorLayouts:
    def test_fewer_actuators_warns(self):
        b = examples.six_story(actuators=mc.floor_actuators(6, [0, 2, 5]))
        with pytest.warns(SpilloverWarning, match=r"spillover index of 0\.97"):
            c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
        assert c.spillover_index == pytest.approx(0.972, abs=5e-4)
        # The controlled modes are still exactly as designed: L_c P = I.
        mm = c.modal_model
        L = mm.Phi[:, :2].T @ b.D / mm.m_star[:2, None]
        np.testing.assert_allclose(L @ c.P, np.eye(2), atol=1e-12)
        with pytest.raises(DesignError, match="cannot eliminate spillover"):
            mc.mimsc(b, 2, 1e5, 1e5, 0.1, strict=True)

    def test_invertible_D_is_exact(self, irregular):
        """Any square invertible D holds every M phi_j in its range: no warning."""
        D = np.triu(np.ones((5, 5)))  # interstory-like, invertible
        b = mc.Structure(irregular.M, irregular.K, damping=mc.modal_damping(0.02), D=D)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            c = mc.mimsc(b, 2, 1e5, 1e5, 0.1, strict=True)
        assert c.spillover_index < 1e-10
        np.testing.assert_allclose(D @ c.P, b.M @ c.modal_model.Phi[:, :2], rtol=1e-9,
                                   atol=1e-9 * np.abs(b.M).max())

    def test_normalization_changes_design(self, irregular):
        """Q1, Q2 weigh q (which scales with the shapes), R1 the force u (which does not)."""
        unit = mc.mimsc(irregular, 1, 1e5, 1e5, 0.1)
        mass = mc.mimsc(irregular, 1, 1e5, 1e5, 0.1, normalization="mass")
        assert abs(mass.K[0, 0] / unit.K[0, 0] - 1) > 0.1
        mm = mc.modal_analysis(irregular, normalization="mass")
        np.testing.assert_allclose(mc.mimsc(mm, 1, 1e5, 1e5, 0.1).K, mass.K, rtol=1e-12)


class TestSpilloverThreshold:
    """The warning follows config key spillover_warning_index; strict=True does not."""

    @staticmethod
    def nearly_exact(six, eps):
        """One actuator pattern M phi_0 + eps phi_5 (unit masses): spillover index eps."""
        mm = mc.modal_analysis(six)
        d = np.asarray(six.M @ mm.Phi[:, 0]) / examples.SIX_STORY_MASS + eps * mm.Phi[:, 5]
        return mc.Structure(six.M, six.K, D=d[:, None], damping=six.damping)

    def test_below_threshold_is_quiet_but_not_exact(self, six):
        b = self.nearly_exact(six, 0.05)
        with warnings.catch_warnings():
            warnings.simplefilter("error", SpilloverWarning)
            c = mc.mimsc(b, 1, 1e5, 1e5, 0.1)
        assert c.spillover_index == pytest.approx(0.05, rel=1e-9)
        with pytest.raises(DesignError, match="cannot eliminate spillover"):
            mc.mimsc(b, 1, 1e5, 1e5, 0.1, strict=True)
        with mc.config.override(spillover_warning_index=0.01):
            with pytest.warns(SpilloverWarning, match=r"spillover index of 0\.05.*above "
                                                      r"spillover_warning_index = 0\.01"):
                mc.mimsc(b, 1, 1e5, 1e5, 0.1)


class TestSpecialCases:
    def test_zero_damping(self, three_story):
        """c* = 0: d_j = sqrt((2 R1 s_j + Q2) m_j* / R1), the limit of Eq. (50b)."""
        b = three_story
        c = mc.mimsc(b, 3, 1e5, 1e5, 0.1)
        ms = c.modal_model.m_star
        np.testing.assert_allclose(c.d, np.sqrt((2 * 0.1 * c.s + 1e5) * ms / 0.1),
                                   rtol=1e-14)
        lq = mc.mimsc(b, 3, 1e5, 1e5, 0.1, method="lqr")
        np.testing.assert_allclose(lq.d, c.d, rtol=1e-9)

    def test_zero_weight_on_undamped_mode_is_unstable(self, three_story):
        b = three_story
        with pytest.raises(DesignError, match="MIMSC design leaves controlled mode 0 "
                                              "unstable"):
            mc.mimsc(b, 3, 0.0, 0.0, 0.1)

    def test_per_mode_weights(self, six):
        c = mc.mimsc(six, [0, 2], Q1=[1e5, 1e3], Q2=[1e5, 0.0], R1=0.1)
        alone = mc.mimsc(six, [2], Q1=1e3, Q2=0.0, R1=0.1)
        assert c.s[1] == pytest.approx(alone.s[0], rel=1e-14)
        assert c.design["Q1"] == [1e5, 1e3] and c.design["R1"] == 0.1


class TestErrors:
    def test_weights(self, six):
        with pytest.raises(ValueError, match=r"Q1 must be >= 0 \(a weight\): Q1 = -1 for "
                                             r"controlled mode 0"):
            mc.mimsc(six, 1, -1.0, 1.0, 0.1)
        with pytest.raises(ValueError, match=r"Q2 must be >= 0 \(a weight\): Q2 = -5 for "
                                             r"controlled mode 1"):
            mc.mimsc(six, 2, 1.0, [1.0, -5.0], 0.1)
        with pytest.raises(ValueError, match="Q1 must have 2 entries, got 3"):
            mc.mimsc(six, 2, [1.0, 1.0, 1.0], 1.0, 0.1)
        with pytest.raises(ValueError, match="R1 must be > 0, got 0.0"):
            mc.mimsc(six, 1, 1.0, 1.0, 0.0)
        with pytest.raises(ValueError, match="R1 must be > 0, got -0.1"):
            mc.mimsc(six, 1, 1.0, 1.0, -0.1)
        with pytest.raises(ValueError, match="R1 must be finite"):
            mc.mimsc(six, 1, 1.0, 1.0, np.inf)
        with pytest.raises(TypeError, match="R1 must be a real number"):
            mc.mimsc(six, 1, 1.0, 1.0, "0.1x")

    @pytest.mark.parametrize("Q1,Q2,R1,what", [
        (1e5 + 1j, 1e5, 0.1, "Q1 .*got a complex value"),
        (1e5, np.array([1e5 + 0j]), 0.1, "Q2 .*got complex values"),
        (True, 1e5, 0.1, "Q1 .*got a boolean"),
        (1e5, "1e5", 0.1, "Q2 .*got a string"),
        (1e5, 1e5, 0.1 + 0j, "R1 must be a real number, got a complex value"),
        (1e5, 1e5, True, "R1 must be a real number, got a boolean in True"),
        (1e5, 1e5, "0.1", "R1 must be a real number, got a string in '0.1'"),
    ])
    def test_weights_must_be_real_numbers(self, six, Q1, Q2, R1, what):
        with pytest.raises(TypeError, match=what):
            mc.mimsc(six, 1, Q1, Q2, R1)

    @pytest.mark.parametrize("strict", ["yes", 1, 0, None, "False"])
    def test_strict_must_be_a_bool(self, six, strict):
        with pytest.raises(TypeError, match=f"strict must be True or False, got "
                                            f"{re.escape(repr(strict))}"):
            mc.mimsc(six, 1, 1e5, 1e5, 0.1, strict=strict)
        c = mc.mimsc(six, 1, 1e5, 1e5, 0.1, strict=np.True_)  # numpy bools are fine
        assert c.design["strict"] is True

    def test_options_and_modes(self, six):
        with pytest.raises(ValueError, match="method must be one of"):
            mc.mimsc(six, 1, 1.0, 1.0, 0.1, method="care")
        with pytest.raises(ValueError, match="normalization must be one of"):
            mc.mimsc(six, 1, 1.0, 1.0, 0.1, normalization="l1")
        with pytest.raises(ValueError, match="mode index 9 is out of range"):
            mc.mimsc(six, [9], 1.0, 1.0, 0.1)
        with pytest.raises(ValueError, match="must not repeat a mode"):
            mc.mimsc(six, [2, 2], 1.0, 1.0, 0.1)
        with pytest.raises(TypeError, match="modes must be a count"):
            mc.mimsc(six, False, 1.0, 1.0, 0.1)

    def test_fewer_actuators_than_modes(self):
        b = examples.six_story(actuators=[0, 5])
        with pytest.raises(DesignError, match="2 actuators cannot control 3 modes"):
            mc.mimsc(b, 3, 1.0, 1.0, 0.1)
