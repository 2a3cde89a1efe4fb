"""Tests of modalctl.modal_analysis, including the paper's Appendix A."""

import warnings

import numpy as np
import pytest
import scipy.sparse as sps

import modalctl as mc
from modalctl import DampingCouplingWarning, RepeatedFrequencyWarning, examples

# Paper, Appendix A (six-story building, unit-length mode shapes).
PAPER_OMEGA2 = np.array([57.2, 495.4, 1271.4, 2207.4, 3088.9, 3714.2])    # 1/s^2
PAPER_OMEGA2_UNIT = np.array([0.1, 0.1, 0.1, 0.1, 0.1, 0.1])               # last digit
PAPER_KSTAR_1E9 = np.array([0.0198, 0.1712, 0.4394, 0.7629, 1.0675, 1.2836])  # 1e9 N/m
PAPER_MSTAR = 3.456e5                                                       # kg
PAPER_2XIW = np.array([0.1513, 0.6677, 1.4263, 2.3491, 3.3347, 4.2261])    # 1/s
# Appendix A's Phi, verbatim (column signs are arbitrary there).
PAPER_PHI = np.array([
    [0.1327, 0.3678, -0.5178, -0.5507, 0.4565, 0.2578],
    [0.2578, 0.5507, -0.3678, 0.1372, -0.5178, -0.4565],
    [0.3678, 0.4565, 0.2578, 0.5178, 0.1327, 0.5507],
    [0.4565, 0.1327, 0.5507, -0.2578, 0.3678, -0.5178],
    [0.5178, -0.2578, 0.1327, -0.4565, -0.5507, 0.3678],
    [0.5507, -0.5178, -0.4565, 0.3678, 0.2578, -0.1327]])


def uniform_omega2(k, m, n, j=None):
    """Closed form 4 (k/m) sin^2((2j-1) pi / (2(2n+1))) of a uniform shear building."""
    j = np.arange(1, n + 1) if j is None else np.asarray(j)
    return 4 * k / m * np.sin((2 * j - 1) * np.pi / (2 * (2 * n + 1))) ** 2


def assert_paper(computed, paper, rtol, what, atol=0.0):
    """Compare with the paper's value printed beside the computed one."""
    computed, paper = np.atleast_1d(computed), np.atleast_1d(paper)
    for j, (c, p) in enumerate(zip(computed, paper)):
        tol = rtol * abs(p) + np.atleast_1d(atol)[j % np.size(atol)]
        assert abs(c - p) <= tol, (f"{what}[{j}]: computed {c:.6g}, paper {p:.6g} "
                                   f"(difference {abs(c - p):.3g} > {tol:.3g})")


class TestAppendixA:
    """Six-story building, m = 3.456e5 kg, k = 3.405e8 N/m, unit-length modes."""

    def test_omega2_closed_form(self, six_modal):
        exact = uniform_omega2(examples.SIX_STORY_STIFFNESS, examples.SIX_STORY_MASS, 6)
        np.testing.assert_allclose(six_modal.omega ** 2, exact, rtol=1e-10)
        np.testing.assert_allclose(six_modal.omega ** 2, [57.2587, 495.556, 1271.74,
                                                    2208.00, 3089.85, 3715.26],
                                   rtol=2e-6)

    def test_omega2_against_paper(self, six_modal):
        """omega^2 to 0.05 % plus half a unit in the paper's last printed digit.

        The paper prints omega_1^2 = 57.2 (three figures: 57.26 truncated),
        so its resolution alone is 0.09 %; modes 2-6 agree to 0.032 %. The
        systematic 0.03 % offset is explained by `test_paper_used_k_3404`.
        """
        assert_paper(six_modal.omega ** 2, PAPER_OMEGA2, 5e-4, "omega^2 (1/s^2)",
                     atol=0.5 * PAPER_OMEGA2_UNIT)
        # Without the print-resolution allowance, modes 2-6 still pass 0.05 %.
        assert_paper(six_modal.omega[1:] ** 2, PAPER_OMEGA2[1:], 5e-4, "omega^2 modes 2-6")

    def test_modal_mass(self, six_modal):
        np.testing.assert_allclose(six_modal.m_star, PAPER_MSTAR, rtol=1e-12,
                                   err_msg=f"m* vs paper {PAPER_MSTAR:g} kg")

    def test_modal_stiffness(self, six_modal):
        """k_j* to 0.1 %: the paper's k* are its omega^2 times m*, printed to
        4 decimals of 1e9 N/m; k_1* = 0.0198e9 has three figures (resolution
        0.25 %), and all inherit the paper's 0.03 % low omega^2."""
        np.testing.assert_allclose(six_modal.k_star, six_modal.m_star * six_modal.omega ** 2,
                                   rtol=1e-14)
        assert_paper(six_modal.k_star / 1e9, PAPER_KSTAR_1E9, 1e-3, "k* (1e9 N/m)")

    def test_two_xi_omega(self, six_modal):
        """2 xi_j omega_j: modes 1-5 to 0.05 %; the sixth is a paper erratum.

        The paper prints 2 xi_6 omega_6 = 4.2261; 2 x 0.035 x sqrt(3715.26)
        = 4.2667 (4.2661 with the paper's own omega_6^2 = 3714.2): the
        printed value has a wrong digit (4.2261 for 4.2661), 1 % off.
        """
        assert_paper(six_modal.two_xi_omega[:5], PAPER_2XIW[:5], 5e-4, "2 xi omega (1/s)")
        np.testing.assert_allclose(six_modal.two_xi_omega,
                                   2 * np.array(examples.SIX_STORY_DAMPING) * six_modal.omega,
                                   rtol=1e-14)
        c6 = six_modal.two_xi_omega[5]
        assert c6 == pytest.approx(4.2667, abs=1e-4)
        assert abs(c6 / PAPER_2XIW[5] - 1) > 0.009, (
            f"2 xi_6 omega_6: computed {c6:.5g}, paper {PAPER_2XIW[5]} (erratum)")
        from_paper_omega = 2 * 0.035 * np.sqrt(PAPER_OMEGA2[5])
        assert from_paper_omega == pytest.approx(4.2661, abs=5e-5), (
            f"paper's own omega_6^2 gives {from_paper_omega:.5g}, printed 4.2261")

    def test_paper_used_k_3404(self, six_modal):
        """Appendix A was computed with k = 3.404e5 kN/m, not the 3.405e5 stated.

        With the eight-story building's k = 3.404e5 kN/m of Yang et al.
        (1987), every printed omega^2, k* and 2 xi omega (but the erratum
        2 xi_6 omega_6) is reproduced to half a unit in its last digit;
        with the stated 3.405e5 kN/m the omega^2 of modes 2-6 are 0.03 % high.
        """
        b = mc.shear_building(3.456e5, 3.404e8, n=6,
                              damping=mc.modal_damping(examples.SIX_STORY_DAMPING))
        mm = mc.modal_analysis(b)
        assert_paper(mm.omega ** 2, PAPER_OMEGA2, 0.0, "omega^2 (k=3.404e8)", atol=0.05)
        assert_paper(mm.k_star / 1e9, PAPER_KSTAR_1E9, 0.0, "k* (k=3.404e8)", atol=5e-5)
        assert_paper(mm.two_xi_omega[:5], PAPER_2XIW[:5], 0.0, "2 xi omega (k=3.404e8)",
                     atol=5e-5)
        stated = six_modal
        with pytest.raises(AssertionError):
            assert_paper(stated.omega[1:] ** 2, PAPER_OMEGA2[1:], 0.0, "omega^2",
                         atol=0.05)

    def test_mode_shapes(self, six_modal):
        """Phi up to column signs, to 1e-4 (the paper prints 4 decimals).

        Appendix A has misprints: every 0.5178 should be 0.5187 (the uniform
        building's mode shapes are sin((2j-1) i pi / 13) / norm, whose
        entries are a permutation of one set of six values, containing
        0.5187 and no 0.5178), and the entry 0.1372 (floor 2, mode 4) should
        be 0.1327.
        """
        signs = np.sign(np.sum(six_modal.Phi * PAPER_PHI, axis=0))
        computed = six_modal.Phi * signs
        corrected = np.where(PAPER_PHI == 0.5178, 0.5187, PAPER_PHI)
        corrected = np.where(np.abs(corrected) == 0.5178, -0.5187, corrected)
        corrected[1, 3] = 0.1327
        diff = np.abs(computed - corrected)
        i, j = np.unravel_index(np.argmax(diff), diff.shape)
        assert diff.max() < 1e-4, (f"Phi[{i}, {j}]: computed {computed[i, j]:.5f}, "
                                   f"paper (corrected) {corrected[i, j]:.4f}")
        # The misprints are exactly the entries where the verbatim paper differs.
        bad = np.argwhere(np.abs(computed - PAPER_PHI) > 1e-4)
        expected = np.argwhere((np.abs(PAPER_PHI) == 0.5178) | (PAPER_PHI == 0.1372))
        np.testing.assert_array_equal(bad, expected)
        assert len(bad) == 7

    def test_mode_shapes_closed_form(self, six_modal):
        i = np.arange(1, 7)[:, None]
        j = np.arange(1, 7)[None, :]
        phi = np.sin((2 * j - 1) * i * np.pi / 13)
        phi = phi / np.linalg.norm(phi, axis=0)
        signs = np.sign(np.sum(six_modal.Phi * phi, axis=0))
        np.testing.assert_allclose(six_modal.Phi * signs, phi, atol=1e-12)

    def test_table_and_repr(self, six_modal):
        rows = six_modal.table()
        # zero-based, as the API takes them (mode 0 is the paper's "mode 1")
        assert [r["mode"] for r in rows] == [0, 1, 2, 3, 4, 5]
        assert rows[0]["omega2"] == pytest.approx(57.2587, rel=1e-5)
        # plain numbers, not np.float64(...) in a printed table
        assert all(type(v) in (int, float) for r in rows for v in r.values())
        assert "np.float64" not in repr(rows)
        lines = repr(six_modal).splitlines()
        assert lines[2].split()[0] == "0" and lines[-1].split()[0] == "5"
        assert "<tr><td>0</td>" in six_modal._repr_html_()
        assert "<td>6</td>" not in six_modal._repr_html_()
        assert "6 of 6 modes" in repr(six_modal) and "<table>" in six_modal._repr_html_()
        np.testing.assert_allclose(six_modal.periods, 2 * np.pi / six_modal.omega)
        np.testing.assert_allclose(six_modal.frequencies_hz, six_modal.omega / (2 * np.pi))
        assert six_modal.is_complete and six_modal.n_modes == 6


@pytest.fixture(scope="module")
def building():
    """A four-story building with non-uniform masses and stiffnesses."""
    return mc.shear_building([2e5, 1.5e5, 1.2e5, 1e5], [4e8, 3e8, 2e8, 1e8],
                             damping=mc.modal_damping(0.02))


class TestNormalization:
    def test_unit(self, building, six_modal):
        mm = mc.modal_analysis(building, normalization="unit")
        np.testing.assert_allclose(np.linalg.norm(mm.Phi, axis=0), 1.0, rtol=1e-14)
        Mstar = mm.Phi.T @ building.M @ mm.Phi
        np.testing.assert_allclose(Mstar, np.diag(mm.m_star), atol=1e-10 * mm.m_star.max())
        # Phi^T Phi = I holds for M a multiple of I (the paper's case) ...
        np.testing.assert_allclose(six_modal.Phi.T @ six_modal.Phi, np.eye(6), atol=1e-14)
        # ... but not for non-uniform masses.
        assert np.abs(mm.Phi.T @ mm.Phi - np.eye(4)).max() > 1e-2

    def test_mass(self, building):
        mm = mc.modal_analysis(building, normalization="mass")
        np.testing.assert_allclose(mm.Phi.T @ building.M @ mm.Phi, np.eye(4), atol=1e-13)
        np.testing.assert_allclose(mm.m_star, 1.0, rtol=1e-13)
        np.testing.assert_allclose(mm.k_star, mm.omega ** 2, rtol=1e-13)

    def test_max(self, building):
        mm = mc.modal_analysis(building, normalization="max")
        np.testing.assert_allclose(np.abs(mm.Phi).max(axis=0), 1.0, rtol=1e-14)
        np.testing.assert_allclose(mm.Phi.max(axis=0), 1.0, rtol=1e-14)

    def test_invariants_do_not_depend_on_normalization(self, building):
        mms = [mc.modal_analysis(building, normalization=k) for k in ("unit", "mass", "max")]
        for mm in mms[1:]:
            np.testing.assert_allclose(mm.omega, mms[0].omega, rtol=1e-13)
            np.testing.assert_allclose(mm.xi, mms[0].xi, rtol=1e-12)
            np.testing.assert_allclose(mm.effective_mass, mms[0].effective_mass, rtol=1e-11)
            # Same shapes up to a positive factor per column (same sign convention).
            ratio = mm.Phi / mms[0].Phi
            np.testing.assert_allclose(ratio, np.broadcast_to(ratio[0], ratio.shape),
                                       rtol=1e-10)
            assert np.all(ratio > 0)
        assert [mm.normalization for mm in mms] == ["unit", "mass", "max"]

    def test_sign_convention(self, building):
        for norm in ("unit", "mass", "max"):
            phi = mc.modal_analysis(building, normalization=norm).Phi
            lead = np.argmax(np.abs(phi), axis=0)
            assert np.all(phi[lead, np.arange(4)] > 0)
            assert np.all(phi[:, 0] > 0)  # fundamental mode of a shear building

    def test_participation_and_effective_mass(self, building):
        mm = mc.modal_analysis(building)
        r = building.r
        np.testing.assert_allclose(mm.participation,
                                   mm.Phi.T @ building.M @ r / mm.m_star, rtol=1e-13)
        np.testing.assert_allclose(mm.effective_mass.sum(), building.total_mass, rtol=1e-12)
        np.testing.assert_allclose(mm.Phi @ mm.participation, r, atol=1e-12)
        assert sum(row["eff_mass_pct"] for row in mm.table()) == pytest.approx(100.0)
        part = mc.modal_analysis(building, 2)
        assert part.effective_mass.sum() < building.total_mass


@pytest.fixture(scope="module")
def tall():
    return mc.shear_building(1e5, 1e8, n=3000)


class TestSparse:
    @pytest.mark.parametrize("solver", ["tridiagonal", "lanczos", "auto"])
    def test_closed_form(self, tall, solver):
        assert tall.is_sparse
        mm = mc.modal_analysis(tall, 10, solver=solver)
        exact = np.sqrt(uniform_omega2(1e8, 1e5, 3000, np.arange(1, 11)))
        np.testing.assert_allclose(mm.omega, exact, rtol=1e-8)
        np.testing.assert_allclose(np.linalg.norm(mm.Phi, axis=0), 1.0, rtol=1e-12)
        np.testing.assert_allclose(mm.Phi.T @ mm.Phi, np.eye(10), atol=1e-10)
        assert not mm.is_complete and mm.Phi.shape == (3000, 10)

    def test_sparse_dense_agree(self):
        masses = np.linspace(1e5, 2e5, 40)
        dense = mc.shear_building(masses, 1e8, damping=mc.modal_damping(0.02))
        sparse = mc.shear_building(masses, 1e8, damping=mc.modal_damping(0.02),
                                   sparse=True)
        ref = mc.modal_analysis(dense, 5)
        for solver in ("dense", "tridiagonal", "lanczos"):
            mm = mc.modal_analysis(sparse, 5, solver=solver)
            np.testing.assert_allclose(mm.omega, ref.omega, rtol=1e-10)
            np.testing.assert_allclose(mm.Phi, ref.Phi, atol=1e-9)
            np.testing.assert_allclose(mm.effective_mass, ref.effective_mass, rtol=1e-8)

    def test_tridiagonal_needs_a_chain(self):
        M = sps.identity(3, format="csr")
        K = sps.csr_matrix(np.array([[2.0, -1.0, -0.5], [-1.0, 2.0, -1.0],
                                     [-0.5, -1.0, 2.0]]))
        with pytest.raises(ValueError, match="tridiagonal solver needs a diagonal M and "
                                             "a tridiagonal K"):
            mc.modal_analysis(mc.Structure(M, K), 1, solver="tridiagonal")


class TestSpecialCases:
    def test_repeated_frequencies(self):
        """Two identical uncoupled oscillators: warned, basis still M-orthogonal."""
        s = mc.Structure(np.diag([2.0, 2.0]), np.diag([8.0, 8.0]))
        with pytest.warns(RepeatedFrequencyWarning, match="modes 0 and 1 have equal"):
            mm = mc.modal_analysis(s, normalization="mass")
        np.testing.assert_allclose(mm.omega, [2.0, 2.0], rtol=1e-14)
        np.testing.assert_allclose(mm.Phi.T @ s.M @ mm.Phi, np.eye(2), atol=1e-14)
        np.testing.assert_allclose(s.K @ mm.Phi, s.M @ mm.Phi * mm.omega ** 2, atol=1e-13)

    def test_distinct_frequencies_do_not_warn(self, six):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            mc.modal_analysis(six)

    def test_non_classical_damping(self, three_story):
        b0 = three_story
        C = np.diag([2e5, 0.0, 0.0])  # one damper at the first floor
        b = mc.shear_building(1e5, 1e8, n=3, damping=C)
        with pytest.warns(DampingCouplingWarning, match="non-classical"):
            mm = mc.modal_analysis(b)
        phi = mc.modal_analysis(b0).Phi
        np.testing.assert_allclose(mm.C_modal, phi.T @ C @ phi, rtol=1e-12, atol=1e-9)
        off = mm.C_modal - np.diag(np.diag(mm.C_modal))
        assert np.abs(off).max() > 0.1 * np.abs(mm.C_modal).max()
        assert mm.damping_coupling > 1e-3
        np.testing.assert_allclose(mm.c_star, np.diag(mm.C_modal))
        np.testing.assert_allclose(mm.xi, mm.c_star / (2 * mm.m_star * mm.omega))

    def test_classical_explicit_damping_does_not_warn(self, three_story):
        b = three_story
        C = 0.3 * b.M + 1e-3 * b.K
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            mm = mc.modal_analysis(mc.shear_building(1e5, 1e8, n=3, damping=C))
        assert mm.damping_coupling < 1e-12
        np.testing.assert_allclose(mm.xi, 0.3 / (2 * mm.omega) + 1e-3 * mm.omega / 2,
                                   rtol=1e-12)

    def test_zero_damping(self, three_story):
        mm = mc.modal_analysis(three_story)
        np.testing.assert_array_equal(mm.xi, 0.0)
        np.testing.assert_array_equal(mm.C_modal, 0.0)
        assert mm.damping_coupling == 0.0

    def test_rigid_body_mode(self):
        s = mc.Structure(np.diag([1.0, 1.0]), [[1.0, -1.0], [-1.0, 1.0]],
                         damping=mc.modal_damping(0.05))
        mm = mc.modal_analysis(s)
        assert mm.omega[0] == pytest.approx(0.0, abs=1e-7)
        assert mm.omega[1] == pytest.approx(np.sqrt(2.0), rel=1e-12)
        assert np.isinf(mm.periods[0])


class TestErrors:
    def test_arguments(self, six):
        b = six
        with pytest.raises(TypeError, match="structure must be a modalctl.Structure"):
            mc.modal_analysis(np.eye(2))
        with pytest.raises(ValueError, match=r"n_modes must be in 1..6"):
            mc.modal_analysis(b, 0)
        with pytest.raises(ValueError, match=r"n_modes must be in 1..6"):
            mc.modal_analysis(b, 7)
        with pytest.raises(TypeError, match="n_modes must be an integer"):
            mc.modal_analysis(b, True)
        with pytest.raises(TypeError, match="n_modes must be an integer"):
            mc.modal_analysis(b, 2.0)
        with pytest.raises(ValueError, match="normalization must be one of"):
            mc.modal_analysis(b, normalization="euclid")
        with pytest.raises(ValueError, match="unknown eigensolver method 'qr'"):
            mc.modal_analysis(b, solver="qr")

    def test_results_read_only(self, six_modal):
        with pytest.raises(ValueError, match="read-only"):
            six_modal.omega[0] = 1.0
        with pytest.raises(ValueError, match="read-only"):
            six_modal.Phi[0, 0] = 1.0


# ---------------------------------------------------------------------------
# Nearly-a-mechanism structures and the accuracy of the eigensolvers

def _sturm_lowest(stiffnesses, masses, digits=60):
    """Lowest eigenvalue of a shear-building chain by bisection in Decimal.

    An independent high-precision reference: the Sturm count of
    M^-1/2 K M^-1/2 - x I (LDL^T pivots, evaluated in 60 digits on the
    exact decimal data) is bisected 400 times.
    """
    from decimal import Decimal, localcontext
    with localcontext() as ctx:
        ctx.prec = digits
        k = [Decimal(str(v)) for v in stiffnesses]
        m = [Decimal(str(v)) for v in masses]
        n = len(k)
        a = [(k[i] + (k[i + 1] if i + 1 < n else 0)) / m[i] for i in range(n)]
        b2 = [k[i] ** 2 / (m[i - 1] * m[i]) for i in range(1, n)]

        def below(x):
            count, q = 0, a[0] - x
            count += q < 0
            for i in range(1, n):
                q = a[i] - x - b2[i - 1] / (q if q != 0 else Decimal("1e-90"))
                count += q < 0
            return count

        lo, hi = Decimal(0), max(a) * 4
        for _ in range(400):
            mid = (lo + hi) / 2
            lo, hi = (lo, mid) if below(mid) >= 1 else (mid, hi)
        return float(hi)


NEAR_K = [1e-15, 1.0, 1.0, 1.0, 1.0, 1.0]   # base spring 1e-15 of the others


class TestNearlyAMechanism:
    @pytest.mark.parametrize("sparse", [False, True])
    @pytest.mark.parametrize("scale", [(1.0, 1.0), (3.456e5, 3.405e8)])
    def test_chain_fundamental_frequency_exact(self, sparse, scale):
        """A 6-DOF chain, base spring 1e-15 of the others: omega_0 to 1e-12.

        The dense and Lanczos solvers were off by -11 % and +29 % here (their
        eigenvalue error eps lambda_max exceeds lambda_0); a chain now always
        takes the tridiagonal path, whose eigenvalues are drift Rayleigh
        quotients with the story stiffnesses shear_building keeps.
        """
        m, k = scale
        stiff = [k * s for s in NEAR_K]
        b = mc.shear_building(m, stiff, sparse=sparse)
        exact = np.sqrt(_sturm_lowest(stiff, [m] * 6))
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no warning: the result is right
            mm = mc.modal_analysis(b)
        assert mm.omega[0] == pytest.approx(exact, rel=1e-12, abs=0)
        # the higher modes of the nearly free chain, to the same accuracy
        free = np.sqrt(uniform_omega2(k, m, 6))  # fixed base, for comparison
        assert np.all(mm.omega[1:] > free[:-1])
        np.testing.assert_allclose(mm.Phi.T @ b.M @ mm.Phi, np.diag(mm.m_star),
                                   atol=1e-12 * m)

    @pytest.mark.parametrize("solver", ["dense", "lanczos"])
    def test_chain_forced_onto_another_solver_warns(self, solver):
        b = mc.shear_building(1.0, NEAR_K + [1.0] * 4, sparse=True)
        with pytest.warns(mc.IllConditioningWarning, match=f"the {solver} eigensolver"):
            mc.modal_analysis(b, 2, solver=solver)

    def test_chains_always_take_the_tridiagonal_path(self, six):
        # internal: the path the eigensolver takes is only visible in its info
        from modalctl.model.eigensolvers import eigh_generalized
        for b in (six, mc.shear_building(1.0, 1.0, n=50),
                  mc.shear_building(1.0, 1.0, n=50, sparse=True)):
            *_, info = eigh_generalized(b.M, b.K, b.n, return_info=True)
            assert info.method == "tridiagonal" and info.chain
        *_, info = eigh_generalized(b.M, b.K, 3, return_info=True)
        assert info.method == "tridiagonal"

    def test_free_chain_rigid_body_mode_is_exact(self):
        # K = L^T diag(k) L with k_0 = 0 is a chain too: omega_0 = 0 exactly
        s = mc.Structure(np.eye(3), K_FREE_CHAIN)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            mm = mc.modal_analysis(s)
        assert mm.omega[0] < 1e-12
        np.testing.assert_allclose(mm.omega[1:] ** 2, [1.0, 3.0], rtol=1e-14)

    def test_non_chain_warns_with_the_estimated_error(self):
        # a small brace between DOFs 0 and 2: K no longer tridiagonal
        b = mc.shear_building(1.0, NEAR_K)
        brace = np.zeros((6, 6))
        brace[np.ix_([0, 2], [0, 2])] = 1e-3 * np.array([[1.0, -1.0], [-1.0, 1.0]])
        s = mc.Structure(b.M, b.K + brace)
        with pytest.warns(mc.IllConditioningWarning,
                          match=r"nearly a mechanism.*lambda_0 / lambda_max = "
                                r".* is below 1e3 eps.*dense eigensolver.*"
                                r"estimated (relative|absolute) error of") as rec:
            mm = mc.modal_analysis(s)
        assert issubclass(mc.IllConditioningWarning, mc.ModalctlWarning)
        # lambda_0 ~ 1.7e-16 is below the error eps lambda_max ~ 8e-16 that
        # the message states: the computed omega_0 is not to be trusted
        msg = str(rec[0].message)
        err = float(msg.split("eps lambda_max = ")[1].split(" ")[0])
        assert err == pytest.approx(np.finfo(float).eps * mm.omega[-1] ** 2, rel=0.5)
        assert err > 1e-16

    def test_lanczos_path_warns(self):
        n = 300
        kv = np.ones(n)
        kv[0] = 1e-15
        K = sps.diags([-kv[1:], kv + np.append(kv[1:], 0.0), -kv[1:]], [-1, 0, 1],
                      format="lil")
        K[0, 2] = K[2, 0] = -1e-3           # a brace: not tridiagonal
        K[0, 0] += 1e-3
        K[2, 2] += 1e-3
        s = mc.Structure(sps.identity(n, format="csr"), K.tocsr())
        with pytest.warns(mc.IllConditioningWarning, match="lanczos eigensolver"):
            mc.modal_analysis(s, 3)

    def test_well_conditioned_non_chain_does_not_warn(self):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            mc.modal_analysis(examples.ucla_math_science())


K_FREE_CHAIN = np.array([[1.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]])


class TestRepeatedFrequencies:
    def test_distinct_close_frequencies_do_not_warn(self):
        """63.245475 and 63.245534 rad/s are distinct (gap 100 000 times the
        dense solver's accuracy): no RepeatedFrequencyWarning."""
        w = np.array([63.245475, 63.245534])
        s = mc.Structure(np.eye(2), np.diag(w ** 2))
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            mm = mc.modal_analysis(s)
        np.testing.assert_allclose(mm.omega, w, rtol=1e-14)

    def test_distinct_close_frequencies_lanczos(self):
        n = 400
        w2 = np.linspace(1.0, 4.0, n)
        w2[1] = w2[0] * (1 + 2e-6)           # omega 1e-6 apart, relative
        K = sps.diags(w2, format="csr")
        K = K + sps.csr_matrix(([1e-9, 1e-9, -1e-9, -1e-9], ([0, 5, 0, 5], [0, 5, 5, 0])),
                               shape=(n, n))
        s = mc.Structure(sps.identity(n, format="csr"), K)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            mm = mc.modal_analysis(s, 4, solver="lanczos")
        assert mm.omega[1] / mm.omega[0] - 1 == pytest.approx(1e-6, rel=1e-3)

    def test_truly_repeated_in_a_symmetric_non_chain_model(self):
        """A ring of four masses with ground springs: cyclic symmetry gives an
        exactly repeated pair (omega^2 = g + 2), which is warned."""
        g = 0.5
        K = (2 + g) * np.eye(4) - np.roll(np.eye(4), 1, axis=1) \
            - np.roll(np.eye(4), -1, axis=1)
        s = mc.Structure(np.eye(4), K)
        with pytest.warns(RepeatedFrequencyWarning,
                          match=r"modes 1 and 2 have equal or nearly equal "
                                r"frequencies .*within the eigensolver's accuracy"):
            mm = mc.modal_analysis(s)
        np.testing.assert_allclose(mm.omega ** 2, [g, g + 2, g + 2, g + 4], rtol=1e-13)

    def test_truly_repeated_lanczos(self):
        n = 400
        g = 0.5
        ring = sps.diags([-np.ones(n - 1), np.full(n, 2 + g), -np.ones(n - 1)],
                         [-1, 0, 1], format="lil")
        ring[0, n - 1] = ring[n - 1, 0] = -1.0
        s = mc.Structure(sps.identity(n, format="csr"), ring.tocsr())
        with pytest.warns(RepeatedFrequencyWarning, match="modes 1 and 2"):
            mc.modal_analysis(s, 5, solver="lanczos")


class TestOverdamped:
    def test_rayleigh_overdamped_modes_warn(self):
        b = examples.six_story(damping=mc.rayleigh_damping(a0=0.05, a1=0.05))
        with pytest.warns(mc.OverdampedModeWarning,
                          match=r"mode\(s\) critically damped or overdamped .*"
                                r"RayleighDamping.*mode 3: xi = ") as rec:
            mm = mc.modal_analysis(b)
        over = np.flatnonzero(mm.xi >= 1)
        assert over.size and over[0] == 3
        msg = str(rec[0].message)
        assert "mode 2:" not in msg and f"{over.size} mode(s)" in msg

    def test_explicit_C_overdamped_warns(self):
        b0 = mc.shear_building(1.0, 1.0, n=3)
        b = mc.shear_building(1.0, 1.0, n=3, damping=10.0 * b0.K)
        with pytest.warns(mc.OverdampedModeWarning, match="explicit damping matrix C"):
            mc.modal_analysis(b)

    def test_underdamped_does_not_warn(self):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            mc.modal_analysis(examples.ucla_math_science())
