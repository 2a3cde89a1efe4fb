"""Tests of modalctl.examples: the structures of the paper's examples."""

import numpy as np
import pytest

import modalctl as mc
from modalctl import examples

# Paper, Eq. (54): MIMSC design of the UCLA building (kN/m), xi1 = 1 %.
PAPER_UCLA_S1_KN = 4.718e3
PAPER_UCLA_D1_KN = {0.01: 1.053e4, 0.02: 1.051e4}


class TestSixStory:
    def test_data(self):
        b = examples.six_story()
        assert (b.n, b.m) == (6, 6)
        np.testing.assert_array_equal(b.M, 3.456e5 * np.eye(6))
        assert b.K[0, 0] == 2 * 3.405e8 and b.K[5, 5] == 3.405e8
        np.testing.assert_array_equal(b.D, np.eye(6))
        np.testing.assert_allclose(mc.modal_analysis(b).xi,
                                   [0.01, 0.015, 0.02, 0.025, 0.03, 0.035], rtol=1e-14)

    def test_paper_floor_mass_misprint(self):
        """The text's 3.456e3 kg cannot give the Appendix's omega_1^2 = 57.2 (paper)."""
        wrong = mc.shear_building(3.456e3, 3.405e8, n=6)
        w2 = mc.modal_analysis(wrong).omega[0] ** 2
        assert w2 == pytest.approx(5725.87, rel=1e-5), f"omega_1^2 {w2:.6g}, paper 57.2"
        assert examples.SIX_STORY_MASS == 3.456e5

    def test_options(self):
        b = examples.six_story(damping=mc.rayleigh_damping(0.02), actuators=[0, 5])
        assert b.m == 2
        np.testing.assert_allclose(mc.modal_analysis(b).xi[:2], 0.02, rtol=1e-12)
        b = examples.six_story(damping=[0.05] * 6)
        np.testing.assert_allclose(mc.modal_analysis(b).xi, 0.05)


class TestUCLA:
    def test_stiffness(self):
        K = examples.UCLA_K
        np.testing.assert_array_equal(K, K.T)
        assert np.linalg.eigvalsh(K)[0] > 0
        assert K[0, 0] == pytest.approx(4.7875e8)
        with pytest.raises(ValueError, match="read-only"):
            K[0, 0] = 1.0

    def test_default_masses_reproduce_periods(self):
        b = examples.ucla_math_science()
        mm = mc.modal_analysis(b)
        np.testing.assert_allclose(mm.periods, examples.UCLA_PERIODS, rtol=1e-8)
        np.testing.assert_allclose(mm.xi[:2], 0.01, rtol=1e-12)
        assert b.dof_names[-1] == "roof" and b.m == 5
        # zero-based like the signal names z[0] ... z[4]: floor 0 is the first
        assert b.dof_names == ("floor 0", "floor 1", "floor 2", "floor 3", "roof")

    def test_six_story_names_are_zero_based(self):
        b = examples.six_story()
        assert b.dof_names == tuple(f"floor {i}" for i in range(6))

    @pytest.mark.parametrize("xi1", [0.01, 0.02])
    def test_mimsc_design_against_paper(self, xi1):
        """s_1, d_1 of Eq. (54) to 1 % and 3 %.

        The paper's masses are lost (it prints the periods in their place),
        so the identified masses give a design near, not at, the paper's:
        s_1 = 4.676e3 kN/m (0.9 % low) and d_1 2.4 % low. The paper's
        1 % -> 2 % change of d_1 (-0.19 %) is reproduced to 0.01 %.
        R1 = 1e-4 in SI is the paper's 0.1 in kN, t, s units.
        """
        b = examples.ucla_math_science(xi1)
        c = mc.mimsc(b, 1, 1e5, 1e5, examples.UCLA_R1_SI)
        s1, d1 = c.s[0] / 1e3, c.d[0] / 1e3  # kN/m, kN s/m
        assert s1 == pytest.approx(4676.17, rel=1e-5)
        assert abs(s1 / PAPER_UCLA_S1_KN - 1) < 0.01, f"s1 {s1:.5g}, paper 4.718e3 kN/m"
        assert abs(d1 / PAPER_UCLA_D1_KN[xi1] - 1) < 0.03, \
            f"d1 {d1:.5g}, paper {PAPER_UCLA_D1_KN[xi1]:g} kN s/m"
        other = mc.mimsc(examples.ucla_math_science(0.03 - xi1), 1, 1e5, 1e5,
                         examples.UCLA_R1_SI).d[0] / 1e3
        ratio = d1 / other if xi1 == 0.01 else other / d1
        assert ratio == pytest.approx(1.053 / 1.051, abs=1e-4), \
            f"d1(1 %) / d1(2 %) = {ratio:.5f}, paper {1.053 / 1.051:.5f}"

    def test_masses_from_gains(self):
        """Masses implied by the printed G1: T_1 and the shape of G1 come back,
        the higher periods do not (0.2114 s ... against 0.2198 s ...)."""
        masses = examples.ucla_masses_from_gains()
        np.testing.assert_allclose(masses / 1e3, [82.1, 105.9, 107.3, 107.7, 102.6],
                                   atol=0.05)
        b = examples.ucla_math_science(masses="gains")
        mm = mc.modal_analysis(b)
        assert mm.periods[0] == pytest.approx(0.6828, rel=1e-12)
        np.testing.assert_allclose(mm.periods[1:], [0.2114, 0.1210, 0.0840, 0.0684],
                                   atol=5e-5)
        c = mc.mimsc(b, 1, 1e5, 1e5, examples.UCLA_R1_SI)
        G1 = c.G1[:, 0] / 1e3
        paper = np.array(examples.UCLA_G1)
        np.testing.assert_allclose(G1 / np.linalg.norm(G1), paper / np.linalg.norm(paper),
                                   rtol=1e-12)
        # The scale follows s_1: 0.9 % below the printed gains (to the 1e-4
        # that the printed G1 and s_1 are consistent with each other).
        np.testing.assert_allclose(G1 / paper, c.s[0] / 1e3 / PAPER_UCLA_S1_KN, rtol=1e-4)
        assert c.s[0] / 1e3 == pytest.approx(4676.04, rel=1e-5)

    def test_explicit_masses_and_errors(self):
        b = examples.ucla_math_science(masses=np.full(5, 1e5))
        np.testing.assert_array_equal(b.M, 1e5 * np.eye(5))
        with pytest.raises(ValueError, match="masses must be 'periods', 'gains'"):
            examples.ucla_math_science(masses="paper")
        with pytest.raises(ValueError, match="array of 5 floor masses"):
            examples.ucla_math_science(masses=[1e5, 1e5])
