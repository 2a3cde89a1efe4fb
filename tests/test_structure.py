"""Tests of modalctl.structure: Structure, shear_building and actuator layouts."""

import re

import numpy as np
import pytest
import scipy.sparse as sps

import modalctl as mc
from modalctl import Structure, floor_actuators, interstory_actuators, shear_building

M2 = np.diag([2.0, 1.0])                       # kg
K2 = np.array([[600.0, -200.0], [-200.0, 200.0]])  # N/m


class TestStructure:
    def test_defaults(self):
        s = Structure(M2, K2)
        assert (s.n, s.m) == (2, 2)
        np.testing.assert_array_equal(s.D, np.eye(2))
        np.testing.assert_array_equal(s.r, np.ones(2))
        np.testing.assert_array_equal(s.C, np.zeros((2, 2)))
        assert s.dof_names == ("DOF 0", "DOF 1")  # zero-based, like z[0]
        assert s.actuator_names == ("actuator 0", "actuator 1")
        assert s.total_mass == pytest.approx(3.0)
        assert "n=2 DOF" in repr(s) and "undamped" in repr(s)

    def test_arrays_are_read_only(self):
        s = Structure(M2, K2, C=0.01 * K2)
        for arr in (s.M, s.K, s.C, s.D, s.r):
            with pytest.raises(ValueError, match="read-only"):
                arr[(0,) * arr.ndim] = 1.0
        # The caller's arrays are copied, not frozen.
        K = K2.copy()
        Structure(M2, K)
        K[0, 0] = 1.0

    def test_integer_input_is_float(self):
        s = Structure([[2, 0], [0, 1]], [[600, -200], [-200, 200]])
        assert s.M.dtype == float and s.K.dtype == float

    def test_total_mass_uses_influence_vector(self):
        s = Structure(M2, K2, r=[1.0, 0.0])
        assert s.total_mass == pytest.approx(2.0)

    def test_modal_damping_matrix(self):
        """C from a modal specification is diagonal in the modes with 2 xi omega m*."""
        xi = [0.02, 0.05]
        s = Structure(M2, K2, damping=mc.modal_damping(xi))
        mm = mc.modal_analysis(s, normalization="mass")
        Cm = mm.Phi.T @ s.C @ mm.Phi
        np.testing.assert_allclose(Cm, np.diag(2 * np.array(xi) * mm.omega),
                                   rtol=1e-12, atol=1e-12 * np.abs(Cm).max())
        np.testing.assert_array_equal(s.C, s.C.T)

    def test_rayleigh_damping_matrix(self):
        s = Structure(M2, K2, damping=mc.rayleigh_damping(0.05))
        d = s.damping
        assert d.resolved
        np.testing.assert_allclose(s.C, d.a0 * M2 + d.a1 * K2, rtol=1e-14)
        np.testing.assert_allclose(mc.modal_analysis(s).xi, [0.05, 0.05], rtol=1e-12)

    def test_sparse_input_kept_sparse(self):
        b = shear_building(1e5, 1e8, n=5, sparse=True)
        assert b.is_sparse and sps.issparse(b.M) and sps.issparse(b.K)
        assert sps.issparse(b.C) and b.C.nnz == 0
        assert "sparse" in repr(b)


class TestStructureValidation:
    def test_shapes(self):
        with pytest.raises(ValueError, match=r"K must be 3 x 3 to match M"):
            Structure(np.eye(3), K2)
        with pytest.raises(ValueError, match=r"M must be square, got shape \(2, 3\)"):
            Structure(np.ones((2, 3)), K2)
        with pytest.raises(ValueError, match=r"M must be a 2-D array, got 3-D"):
            Structure(np.ones((2, 2, 2)), K2)
        with pytest.raises(ValueError, match=r"C must be 2 x 2 to match M"):
            Structure(M2, K2, C=np.eye(3))
        with pytest.raises(TypeError, match=r"M must be a 2-D array"):
            Structure(None, K2)
        with pytest.raises(TypeError, match=r"K must be a 2-D array of real numbers"):
            Structure(M2, [["a", "b"], ["c", "d"]])

    @pytest.mark.parametrize("arg", ["M", "K", "C"])
    def test_non_symmetric_names_entries(self, arg):
        mats = dict(M=M2.copy(), K=K2.copy(), C=0.01 * K2)
        mats[arg][0, 1] += 0.5 * abs(mats[arg]).max()
        with pytest.raises(ValueError, match=rf"{arg} must be symmetric: "
                                             rf"{arg}\[0, 1\] = .* but {arg}\[1, 0\] = "):
            Structure(mats["M"], mats["K"], C=mats["C"])

    def test_symmetry_tolerates_round_off(self):
        K = K2.copy()
        K[0, 1] *= 1 + 1e-12
        Structure(M2, K)

    def test_mass_not_positive_definite(self):
        with pytest.raises(ValueError, match="M must be positive definite: its smallest "
                                             "eigenvalue is -1"):
            Structure([[1.0, 2.0], [2.0, 1.0]], K2)

    def test_stiffness_not_psd(self):
        with pytest.raises(ValueError, match="K must be positive semi-definite"):
            Structure(M2, [[1.0, 2.0], [2.0, 1.0]])
        with pytest.raises(ValueError, match="C must be positive semi-definite"):
            Structure(M2, K2, C=[[1.0, 2.0], [2.0, 1.0]])

    def test_sparse_definiteness(self):
        """Sparse matrices are tested by the pivots of a symmetric factorisation."""
        indefinite = sps.csr_matrix(np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0],
                                              [0.0, 0.0, 1.0]]))
        chain = sps.csr_matrix(np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0],
                                         [0.0, -1.0, 1.0]]))
        with pytest.raises(ValueError, match=r"M must be positive definite: its smallest "
                                             r"pivot \(LDL\^T\) is -3"):
            Structure(indefinite, chain)
        with pytest.raises(ValueError, match="K must be positive semi-definite: a negative "
                                             "pivot"):
            Structure(sps.identity(3, format="csr"), indefinite)
        free = sps.csr_matrix(np.array([[1.0, -1.0, 0.0], [-1.0, 2.0, -1.0],
                                        [0.0, -1.0, 1.0]]))
        Structure(sps.identity(3, format="csr"), free)  # singular PSD is fine

    def test_singular_stiffness_is_allowed(self):
        """A free-floating structure (rigid-body mode) has a PSD, singular K."""
        s = Structure(M2, [[1.0, -1.0], [-1.0, 1.0]])
        assert mc.modal_analysis(s).omega[0] == pytest.approx(0.0, abs=1e-7)

    @pytest.mark.parametrize("mass", [0.0, -1.0])
    def test_zero_or_negative_mass(self, mass):
        with pytest.raises(ValueError, match=r"M must have positive diagonal entries "
                                             r"\(masses\): M\[1, 1\] ="):
            Structure(np.diag([1.0, mass]), K2)
        with pytest.raises(ValueError, match=r"M must have positive diagonal"):
            Structure(sps.diags([1.0, mass]).tocsr(), K2)

    @pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
    def test_non_finite(self, bad):
        K = K2.copy()
        K[1, 0] = K[0, 1] = bad
        with pytest.raises(ValueError, match=r"K must contain only finite values: K\[0, 1\]"):
            Structure(M2, K)
        with pytest.raises(ValueError, match=r"M must contain only finite values"):
            Structure(sps.csr_matrix(np.diag([1.0, bad])), K2)
        with pytest.raises(ValueError, match=r"r must contain only finite values"):
            Structure(M2, K2, r=[1.0, bad])

    def test_D_rank_deficient(self):
        with pytest.raises(ValueError, match=r"D must have full column rank: its 2 actuator "
                                             r"columns have rank 1"):
            Structure(M2, K2, D=[[1.0, 2.0], [1.0, 2.0]])

    def test_D_wrong_rows(self):
        with pytest.raises(ValueError, match=r"D must have n = 2 rows \(one per DOF\), "
                                             r"got shape \(3, 1\)"):
            Structure(M2, K2, D=np.ones((3, 1)))
        with pytest.raises(ValueError, match=r"D must be a 2-D array, got 1-D"):
            Structure(M2, K2, D=np.ones(2))
        with pytest.raises(ValueError, match=r"D must have at least one column"):
            Structure(M2, K2, D=np.ones((2, 0)))
        with pytest.raises(TypeError, match=r"D must be a dense array"):
            Structure(M2, K2, D=sps.eye(2))

    def test_names_and_r(self):
        with pytest.raises(ValueError, match=r"dof_names must have 2 entries, got 1"):
            Structure(M2, K2, dof_names=["a"])
        with pytest.raises(ValueError, match=r"actuator_names must have 1 entries, got 2"):
            Structure(M2, K2, D=[[1.0], [0.0]], actuator_names=["a", "b"])
        with pytest.raises(ValueError, match=r"r must have 2 entries, got 3"):
            Structure(M2, K2, r=[1.0, 1.0, 1.0])

    def test_damping_arguments(self):
        with pytest.raises(ValueError, match="either an explicit damping matrix C or a "
                                             "damping specification, not both"):
            Structure(M2, K2, C=np.eye(2), damping=mc.modal_damping(0.02))
        with pytest.raises(TypeError, match="damping must come from modal_damping"):
            Structure(M2, K2, damping=0.02)
        with pytest.raises(ValueError, match="Rayleigh damping anchors mode 2 but the "
                                             "structure has only 2 modes"):
            Structure(M2, K2, damping=mc.rayleigh_damping(0.02, modes=(0, 2)))


class TestShearBuilding:
    def test_matrices(self):
        b = shear_building([1.0, 2.0, 3.0], [10.0, 20.0, 30.0])
        np.testing.assert_array_equal(b.M, np.diag([1.0, 2.0, 3.0]))
        np.testing.assert_array_equal(b.K, [[30.0, -20.0, 0.0],
                                            [-20.0, 50.0, -30.0],
                                            [0.0, -30.0, 30.0]])
        assert b.dof_names == ("floor 0", "floor 1", "floor 2")  # zero-based
        assert not b.is_sparse

    def test_scalars_need_n(self):
        b = shear_building(3.456e5, 3.405e8, n=6)
        assert b.n == 6
        np.testing.assert_array_equal(b.K[0, :2], [6.81e8, -3.405e8])
        with pytest.raises(ValueError, match="n is required when masses and stiffnesses "
                                             "are scalars"):
            shear_building(1.0, 1.0)

    def test_sizes_disagree(self):
        with pytest.raises(ValueError, match=r"disagree on the number of floors: \[2, 3\]"):
            shear_building([1.0, 1.0], [1.0, 1.0, 1.0])
        with pytest.raises(ValueError, match=r"disagree on the number of floors: \[2, 4\]"):
            shear_building([1.0, 1.0], 1.0, n=4)
        with pytest.raises(ValueError, match=r"n must be a positive integer, got 0"):
            shear_building(1.0, 1.0, n=0)

    @pytest.mark.parametrize("label,masses,stiff", [
        ("masses", [1.0, 0.0], [1.0, 1.0]),
        ("masses", [1.0, -2.0], [1.0, 1.0]),
        ("stiffnesses", [1.0, 1.0], [1.0, 0.0]),
        ("stiffnesses", [1.0, 1.0], [-1.0, 1.0])])
    def test_non_positive(self, label, masses, stiff):
        with pytest.raises(ValueError, match=rf"{label} must be positive: {label}\["):
            shear_building(masses, stiff)

    def test_non_finite(self):
        with pytest.raises(ValueError, match=r"masses must contain only finite values"):
            shear_building([1.0, np.nan], [1.0, 1.0])

    def test_sparse_default_above_1000(self):
        assert shear_building(1.0, 1.0, n=1001).is_sparse
        assert not shear_building(1.0, 1.0, n=1000).is_sparse
        b = shear_building([1.0, 2.0], [3.0, 4.0], sparse=True)
        np.testing.assert_array_equal(b.K.toarray(), [[7.0, -4.0], [-4.0, 4.0]])

    def test_actuator_layouts(self):
        assert shear_building(1.0, 1.0, n=3).D.shape == (3, 3)
        np.testing.assert_array_equal(shear_building(1.0, 1.0, n=3, actuators=[0, 2]).D,
                                      floor_actuators(3, [0, 2]))
        np.testing.assert_array_equal(shear_building(1.0, 1.0, n=3, actuators=1).D,
                                      [[0.0], [1.0], [0.0]])
        np.testing.assert_array_equal(
            shear_building(1.0, 1.0, n=3, actuators="interstory").D,
            interstory_actuators(3))
        np.testing.assert_array_equal(
            shear_building(1.0, 1.0, n=3, actuators=("interstory", [1])).D,
            [[-1.0], [1.0], [0.0]])
        D = np.array([[1.0], [1.0], [1.0]])
        np.testing.assert_array_equal(shear_building(1.0, 1.0, n=3, actuators=D).D, D)
        with pytest.raises(ValueError, match="actuators must be 'floors', 'interstory'"):
            shear_building(1.0, 1.0, n=3, actuators="roof")

    def test_damping_matrix_or_spec(self):
        C = 0.01 * shear_building(1.0, 100.0, n=2).K
        b = shear_building(1.0, 100.0, n=2, damping=C)
        np.testing.assert_array_equal(b.C, C)
        assert b.damping is None
        b = shear_building(1.0, 100.0, n=2, damping=mc.modal_damping(0.02))
        assert isinstance(b.damping, mc.ModalDamping)


class TestActuators:
    def test_floor_actuators(self):
        np.testing.assert_array_equal(floor_actuators(3, [0, 2]),
                                      [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
        np.testing.assert_array_equal(floor_actuators(2), np.eye(2))

    def test_interstory_actuators(self):
        np.testing.assert_array_equal(interstory_actuators(2), [[1.0, -1.0], [0.0, 1.0]])
        np.testing.assert_array_equal(interstory_actuators(3, [2]), [[0.0], [-1.0], [1.0]])

    @pytest.mark.parametrize("fun,name", [(floor_actuators, "floors"),
                                          (interstory_actuators, "stories")])
    def test_errors(self, fun, name):
        with pytest.raises(ValueError, match=rf"{name} must be in 0..2: got 3"):
            fun(3, [3])
        with pytest.raises(ValueError, match=rf"{name} must be in 0..2: got -1"):
            fun(3, [-1])
        with pytest.raises(ValueError, match=rf"{name} must not repeat an index"):
            fun(3, [1, 1])
        with pytest.raises(ValueError, match=rf"{name} must not be empty"):
            fun(3, [])
        with pytest.raises(TypeError, match=rf"{name} must be a sequence of integer"):
            fun(3, ["a"])
        with pytest.raises(TypeError, match=rf"{name} must be a sequence of integer"):
            fun(3, [0.5])


class TestSilentAcceptances:
    """Inputs that were accepted (or failed deep inside scipy) and are now refused."""

    @pytest.mark.parametrize("floors", [[True], [False, True], np.array([True])])
    def test_bools_are_not_floor_indices(self, floors):
        with pytest.raises(TypeError, match="floors must be a sequence of integer "
                                            "indices"):
            floor_actuators(3, floors)

    def test_subnormal_mass(self):
        with pytest.raises(ValueError, match=r"M: the mass M\[0, 0\] = 1e-320 kg is "
                                             r"below the smallest normal float .* "
                                             r"scale is out of range"):
            shear_building(1e-320, 1.0, n=3)

    def test_omega2_scale_out_of_range(self):
        with pytest.raises(ValueError, match=r"K, M: the scale of the eigenvalue problem "
                                             r"is out of range: max_i K_ii / M_ii = "
                                             r".* = inf rad\^2/s\^2"):
            shear_building(1e-300, 1e300, n=3)
        with pytest.raises(ValueError, match=r"scale of the eigenvalue problem is out "
                                             r"of range.*1e-160"):
            Structure(np.eye(2), 1e-160 * np.eye(2))
        # an undamped free body (K = 0) is fine, and so are realistic scales
        Structure(np.eye(2), np.zeros((2, 2)))
        shear_building(1e-3, 1e9, n=3)

    def test_masses_not_numbers(self):
        with pytest.raises(TypeError, match=r"masses must be a number or a 1-D array "
                                            r"of numbers"):
            shear_building(["a", "b"], 1)
        with pytest.raises(TypeError, match=r"stiffnesses must be a number or a 1-D "
                                            r"array of numbers"):
            shear_building(1.0, ["a", "b"])

    @pytest.mark.parametrize("masses,stiff,n,short", [
        ([1.0, 1.0], [1.0, 1.0, 1.0], None, "masses has only 2 entries"),
        ([1.0, 1.0, 1.0], [1.0, 1.0], None, "stiffnesses has only 2 entries"),
        ([1.0, 1.0], 1.0, 3, "masses has only 2 entries but n = 3"),
        (1.0, [1.0, 1.0, 1.0], 2, "n = 2 but stiffnesses has 3")])
    def test_sizes_name_the_shorter_list(self, masses, stiff, n, short):
        with pytest.raises(ValueError, match=re.escape(short)):
            shear_building(masses, stiff, n)


class TestStoryStiffnesses:
    def test_tiny_base_spring_kept_for_the_eigensolver(self):
        """K's diagonal k_0 + k_1 rounds a base spring of 1e-15 k to 1.11e-15 k:
        shear_building keeps the story stiffnesses so that modal analysis uses
        the spring the user gave (omega_0^2 = k_0 / 6 m to first order)."""
        b = shear_building(1.0, [1e-15, 1.0, 1.0, 1.0, 1.0, 1.0])
        read_back = b.K[0, 0] - 1.0
        assert abs(read_back / 1e-15 - 1) > 0.1
        mm = mc.modal_analysis(b, 1)
        assert mm.omega[0] ** 2 == pytest.approx(1e-15 / 6, rel=1e-12, abs=0)

    def test_rayleigh_fit_on_a_nearly_free_non_chain_warns(self):
        """The Rayleigh anchors use omega_0: on a non-chain model that is nearly
        a mechanism the fit is warned about (a chain is solved accurately)."""
        K = np.array([[1.001, -1.0, -1e-3], [-1.0, 2.0, -1.0],
                      [-1e-3, -1.0, 1.001]]) + 1e-15 * np.diag([1.0, 0.0, 0.0])
        with pytest.warns(mc.IllConditioningWarning, match="nearly a mechanism"):
            Structure(np.eye(3), K, damping=mc.rayleigh_damping(0.02))
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            shear_building(1.0, [1e-15, 1.0, 1.0], damping=mc.rayleigh_damping(0.02))
