"""Structural models M z'' + C z' + K z = D u - M r a_g (paper Eq. 1).

`Structure` holds the matrices of a linear structure with n degrees of
freedom (DOFs) and m actuators; `shear_building` builds the lumped-mass
shear building of the paper's examples, and `floor_actuators` /
`interstory_actuators` give the usual actuator layouts.

All quantities are SI: masses in kg, stiffness in N/m, damping in N s/m,
displacements in m, time in s. The external load of the paper's Eq. (1) is
the base excitation F(t) = -M r a_g(t), with r the influence vector.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Sequence

import numpy as np
import scipy.sparse as sps

from .._core import validation as val
from .eigensolvers import eigh_generalized, warn_ill_conditioned
from .damping import ModalDamping, RayleighDamping
from .._core import config

__all__ = ["Structure", "shear_building", "floor_actuators",
           "interstory_actuators"]

# Range of the eigenvalue problem's scale max_i K_ii / M_ii (rad^2/s^2, an
# estimate of omega_max^2) accepted. Outside it omega^2 or omega^4 (which the
# designs' closed forms square again) overflow or underflow, and LAPACK fails
# deep inside; rescaling the units (e.g. t and kN) brings a model back.
OMEGA2_SCALE_RANGE = (1e-150, 1e150)


@dataclass(frozen=True, eq=False)
class Structure:
    """A linear structure M z'' + C z' + K z = D u - M r a_g (paper Eq. 1).

    Parameters
    ----------
    M : (n, n) array_like or sparse matrix
        Mass matrix (kg), symmetric positive definite.
    K : (n, n) array_like or sparse matrix
        Stiffness matrix (N/m), symmetric positive semi-definite.
    C : (n, n) array_like or sparse matrix, optional
        Damping matrix (N s/m), symmetric positive semi-definite. Give either
        `C` or `damping`; with neither the structure is undamped.
    damping : ModalDamping or RayleighDamping, optional
        Damping specification (see `modal_damping`, `rayleigh_damping`).
    D : (n, m) array_like, optional
        Actuator location matrix (dimensionless): column j is the pattern of
        nodal forces produced by a unit force of actuator j. Default I (a force
        at every DOF, the paper's case), held as a scipy.sparse identity above
        2000 DOFs. Must have full column rank.
    r : (n,) array_like, optional
        Base-excitation influence vector (dimensionless), default ones.
    dof_names : sequence of str, optional
        Descriptive DOF names (default ``"DOF 0"``, ``"DOF 1"``, ...,
        zero-based like every index of the API).
    actuator_names : sequence of str, optional
        Descriptive actuator names (default ``"actuator 0"``, ...).
    name : str, optional
        Name of the structure.

    Attributes
    ----------
    M, K, D, r : arrays (sparse for M, K when given sparse)
    C : array or sparse matrix
        The damping matrix (N s/m). For a modal damping specification it is
        formed on first access from all n modes.
    n : int
        Number of DOFs.
    m : int
        Number of actuators.

    Raises
    ------
    ValueError
        For wrong shapes, non-finite values, non-symmetric matrices, M not
        positive definite, K or C not positive semi-definite, damping ratios
        outside [0, 1), more modal damping ratios than the n modes, D
        without full column rank, or a scale out of range: a mass below the
        smallest normal float (2.2e-308 kg), or max_i K_ii / M_ii (about
        omega_max^2) outside [1e-150, 1e150] rad^2/s^2 (rescale the units).

    Warns
    -----
    IllConditioningWarning
        When Rayleigh damping is fitted to the frequencies of a structure
        that is nearly a mechanism (see `modal_analysis`).
    TypeError
        For arguments that are not arrays of numbers, or an unknown damping
        specification.

    See Also
    --------
    shear_building : a chain of floors built from masses and stiffnesses.
    modal_analysis : its modes, the model the designs use.

    Examples
    --------
    >>> import numpy as np, modalctl
    >>> s = modalctl.Structure(np.diag([2.0, 1.0]), [[600.0, -200.0], [-200.0, 200.0]],
    ...                        damping=modalctl.modal_damping(0.02))
    >>> s.n, s.m
    (2, 2)
    """

    M: Any
    K: Any
    C_given: Any = field(default=None, repr=False)
    damping: ModalDamping | RayleighDamping | None = None
    D: Any = None
    r: Any = None
    dof_names: tuple = ()
    actuator_names: tuple = ()
    name: str = ""

    def __init__(self, M, K, *, C=None, damping=None, D=None, r=None,
                 dof_names: Sequence[str] | None = None,
                 actuator_names: Sequence[str] | None = None, name: str = "",
                 _story_stiffnesses=None):
        # _story_stiffnesses: a chain's story stiffnesses (N/m), passed by
        # shear_building so that the eigensolver need not read them back
        # from K's diagonal k_i + k_{i+1}, which rounds a tiny k_0 away.
        M = val.as_matrix(M, "M")
        n = val.check_square(M, "M")
        K = val.as_matrix(K, "K")
        val.check_square(K, "K", n)
        val.check_symmetric(M, "M")
        val.check_symmetric(K, "K")
        if not sps.issparse(M) and np.any(np.diag(M) <= 0):
            i = int(np.flatnonzero(np.diag(M) <= 0)[0])
            raise ValueError(f"M must have positive diagonal entries (masses): "
                             f"M[{i}, {i}] = {M[i, i]:g}")
        if sps.issparse(M) and np.any(M.diagonal() <= 0):
            i = int(np.flatnonzero(M.diagonal() <= 0)[0])
            raise ValueError(f"M must have positive diagonal entries (masses): "
                             f"M[{i}, {i}] = {M.diagonal()[i]:g}")
        _check_scale(M, K)
        val.check_positive_definite(M, "M")
        val.check_positive_semidefinite(K, "K")

        if C is not None and damping is not None:
            raise ValueError("give either an explicit damping matrix C or a "
                             "damping specification, not both")
        if C is not None:
            C = val.as_matrix(C, "C")
            val.check_square(C, "C", n)
            val.check_symmetric(C, "C")
            val.check_positive_semidefinite(C, "C")
        if damping is not None and not isinstance(
                damping, (ModalDamping, RayleighDamping)):
            raise TypeError(f"damping must come from modal_damping() or "
                            f"rayleigh_damping(), got {type(damping).__name__}; "
                            f"pass a matrix as C=")
        if isinstance(damping, ModalDamping) and damping.ratios.size > n:
            raise ValueError(f"damping: modal damping gives {damping.ratios.size} "
                             f"ratios but the structure has only {n} modes; "
                             f"give at most one ratio per mode (or a single "
                             f"ratio for all)")

        D = _actuator_matrix(D, n)
        m = D.shape[1]
        r = np.ones(n) if r is None else val.as_vector(r, "r", length=n)

        dof_names = _names(dof_names, n, "DOF", "dof_names")
        actuator_names = _names(actuator_names, m, "actuator", "actuator_names")
        for arr in (r,) + (() if sps.issparse(D) else (D,)) \
                + (() if sps.issparse(M) else (M,)) \
                + (() if sps.issparse(K) else (K,)):
            arr.flags.writeable = False
        if C is not None and not sps.issparse(C):
            C.flags.writeable = False

        set_ = object.__setattr__
        set_(self, "M", M)
        set_(self, "K", K)
        set_(self, "C_given", C)
        set_(self, "D", D)
        set_(self, "r", r)
        set_(self, "dof_names", dof_names)
        set_(self, "actuator_names", actuator_names)
        set_(self, "name", str(name))
        set_(self, "_story_stiffnesses", None if _story_stiffnesses is None
             else val.readonly(_story_stiffnesses, dtype=float))
        if isinstance(damping, RayleighDamping) and not damping.resolved:
            k = max(i for i, _ in damping.anchors) + 1
            if k > n:
                raise ValueError(f"Rayleigh damping anchors mode {k - 1} but the "
                                 f"structure has only {n} modes")
            lam, _, info = eigh_generalized(
                M, K, k, stiffnesses=self._story_stiffnesses, return_info=True)
            warn_ill_conditioned(lam, info, stacklevel=3)
            damping = damping.resolve(np.sqrt(np.maximum(lam, 0.0)))
        set_(self, "damping", damping)

    @property
    def n(self) -> int:
        """Number of degrees of freedom."""
        return self.M.shape[0]

    @property
    def m(self) -> int:
        """Number of actuators."""
        return self.D.shape[1]

    @property
    def is_sparse(self) -> bool:
        """True when M or K is a scipy.sparse matrix."""
        return sps.issparse(self.M) or sps.issparse(self.K)

    @cached_property
    def C(self):
        """Damping matrix (N s/m), formed from the specification if needed."""
        if self.C_given is not None:
            return self.C_given
        if self.damping is None:
            return sps.csr_matrix((self.n, self.n)) if self.is_sparse \
                else _readonly(np.zeros((self.n, self.n)))
        if isinstance(self.damping, RayleighDamping):
            C = self.damping.a0 * self.M + self.damping.a1 * self.K
            return C if sps.issparse(C) else _readonly(np.asarray(C))
        # Modal damping: C = M Phi diag(2 xi omega) Phi^T M with Phi^T M Phi = I.
        if self.n > config.get("dense_damping_limit"):
            raise ValueError(f"forming the {self.n} x {self.n} damping matrix of "
                             f"a modal damping specification needs every mode; "
                             f"use the modal representation (modal_analysis) "
                             f"for models above {config.get('dense_damping_limit')} DOFs")
        lam, phi, info = eigh_generalized(
            self.M, self.K, self.n, stiffnesses=self._story_stiffnesses,
            return_info=True)
        warn_ill_conditioned(lam, info, stacklevel=3)
        omega = np.sqrt(np.maximum(lam, 0.0))
        xi = self.damping.ratio(self.n)
        Mphi = self.M @ phi
        C = (Mphi * (2 * xi * omega)) @ Mphi.T
        return _readonly(0.5 * (C + C.T))

    def __repr__(self) -> str:
        label = f"{self.name!r}, " if self.name else ""
        if self.C_given is not None:
            damp = "explicit C"
        elif self.damping is None:
            damp = "undamped"
        else:
            damp = repr(self.damping)
        kind = "sparse" if self.is_sparse else "dense"
        return (f"Structure({label}n={self.n} DOF, m={self.m} actuators, "
                f"{damp}, {kind}, total mass {self.total_mass:.6g} kg)")

    @property
    def total_mass(self) -> float:
        """r^T M r (kg): the mass excited by the base motion."""
        return float(self.r @ (self.M @ self.r))


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.flags.writeable = False
    return arr


def _check_scale(M, K) -> None:
    """Masses and omega^2 inside the range floating point can handle."""
    md = np.asarray(M.diagonal(), dtype=float)
    tiny = np.finfo(float).tiny
    small = np.flatnonzero((md > 0) & (md < tiny))
    if small.size:
        i = int(small[0])
        raise ValueError(f"M: the mass M[{i}, {i}] = {md[i]:.3g} kg is below the "
                         f"smallest normal float {tiny:.3g}: its scale is out of "
                         f"range; rescale the units (e.g. t instead of kg)")
    if np.any(md <= 0):
        return  # reported by the positive-mass check
    kd = np.asarray(K.diagonal(), dtype=float)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        q = kd / md
    i = int(np.argmax(q))
    lo, hi = OMEGA2_SCALE_RANGE
    if q[i] > 0 and not lo <= q[i] <= hi:  # q <= 0: the PSD check reports K
        raise ValueError(f"K, M: the scale of the eigenvalue problem is out of "
                         f"range: max_i K_ii / M_ii = K[{i}, {i}] / M[{i}, {i}] = "
                         f"{kd[i]:.3g} / {md[i]:.3g} = {q[i]:.3g} rad^2/s^2 "
                         f"(about omega_max^2) must lie in [{lo:g}, {hi:g}]; "
                         f"rescale the units of masses and stiffnesses")


def _actuator_matrix(D, n: int):
    """The checked actuator matrix D (n x m, full column rank); identity if None."""
    if D is None:
        return sps.identity(n, format="csr") if n > config.get("dense_influence_limit") else np.eye(n)
    D = val.as_matrix(D, "D", allow_sparse=False)
    if D.ndim == 2 and D.shape[0] != n:
        raise ValueError(f"D must have n = {n} rows (one per DOF), got "
                         f"shape {D.shape}")
    if D.shape[1] == 0:
        raise ValueError("D must have at least one column (actuator)")
    # One nonzero per column, in distinct rows (floor actuators, D = I)
    # is full rank by inspection: an SVD of a 3000 x 3000 D takes ~30 s.
    nz = D != 0
    rows = np.argmax(nz, axis=0)
    if np.all(nz.sum(axis=0) == 1) and np.unique(rows).size == D.shape[1]:
        rank = D.shape[1]
    else:
        rank = np.linalg.matrix_rank(D)
    if rank < D.shape[1]:
        raise ValueError(f"D must have full column rank: its {D.shape[1]} "
                         f"actuator columns have rank {rank} (two "
                         f"actuators act in the same pattern)")
    return D


def _names(names, count: int, prefix: str, argname: str) -> tuple:
    if names is None:
        return tuple(f"{prefix} {i}" for i in range(count))
    if isinstance(names, str):  # would be split into characters
        raise TypeError(f"{argname} must be a sequence of str, got the single "
                        f"str {names!r}")
    names = tuple(str(s) for s in names)
    if len(names) != count:
        raise ValueError(f"{argname} must have {count} entries, got {len(names)}")
    return names


def floor_actuators(n: int, floors: Sequence[int] | None = None) -> np.ndarray:
    """Location matrix D for one actuator force at each of the given floors.

    Parameters
    ----------
    n : int
        Number of floors (DOFs).
    floors : sequence of int, optional
        Zero-based floor indices (0 = first floor above ground); default every
        floor, giving D = I (the paper's layout).

    Returns
    -------
    D : (n, m) ndarray
        D[floors[j], j] = 1.

    Raises
    ------
    ValueError
        If a floor index is out of range or repeated.
    TypeError
        If `n` or a floor index is not an integer (``0.5``, or a bool:
        ``[True]`` is not floor 1).

    See Also
    --------
    interstory_actuators : forces between neighbouring floors.
    shear_building

    Examples
    --------
    >>> from modalctl import floor_actuators
    >>> floor_actuators(3, [0, 2])
    array([[1., 0.],
           [0., 0.],
           [0., 1.]])
    """
    floors = _check_floors(n, floors, "floors")
    D = np.zeros((n, len(floors)))
    D[floors, np.arange(len(floors))] = 1.0
    return D


def interstory_actuators(n: int, stories: Sequence[int] | None = None) -> np.ndarray:
    """Location matrix D for actuators acting between adjacent floors.

    Actuator j in story s pushes floor s up by +1 and the floor below by -1
    (equal and opposite forces); in story 0 the reaction is on the ground.

    Parameters
    ----------
    n : int
        Number of floors.
    stories : sequence of int, optional
        Zero-based story indices (story s lies below floor s); default all.

    Returns
    -------
    D : (n, m) ndarray

    Raises
    ------
    ValueError
        If a story index is out of range or repeated.

    See Also
    --------
    floor_actuators : forces between each floor and the ground.
    shear_building

    Examples
    --------
    >>> from modalctl import interstory_actuators
    >>> interstory_actuators(2)
    array([[ 1., -1.],
           [ 0.,  1.]])
    """
    stories = _check_floors(n, stories, "stories")
    D = np.zeros((n, len(stories)))
    for j, s in enumerate(stories):
        D[s, j] = 1.0
        if s > 0:
            D[s - 1, j] = -1.0
    return D


def _check_floors(n: int, floors, name: str) -> list[int]:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise TypeError(f"n must be an integer number of floors, got {n!r}")
    if n < 1:
        raise ValueError(f"n must be a positive number of floors, got {n}")
    if floors is None:
        return list(range(n))
    try:
        arr = np.atleast_1d(floors)
        # 0.5 would silently become 0, True floor 1
        if arr.dtype == bool or any(isinstance(f, (bool, np.bool_)) or int(f) != f
                                    for f in arr):
            raise TypeError
        floors = [int(f) for f in arr]
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a sequence of integer indices, got "
                        f"{floors!r}") from None
    if not floors:
        raise ValueError(f"{name} must not be empty")
    bad = [f for f in floors if not 0 <= f < n]
    if bad:
        raise ValueError(f"{name} must be in 0..{n - 1}: got {bad[0]}")
    if len(set(floors)) != len(floors):
        raise ValueError(f"{name} must not repeat an index: got {floors}")
    return floors


def shear_building(masses, stiffnesses, n: int | None = None, *, damping=None,
                   actuators: Any = "floors", r=None, sparse: bool | None = None,
                   name: str = "shear building") -> Structure:
    """Lumped-mass shear building with floor 0 at the bottom.

    Its DOFs are named ``"floor 0"`` (the first floor above the ground),
    ``"floor 1"``, ..., zero-based like the signal names ``z[0]``, ...

    Parameters
    ----------
    masses : float or array_like
        Floor masses (kg), bottom floor first; a scalar for every floor.
    stiffnesses : float or array_like
        Interstory stiffnesses (N/m); entry i connects floor i to the one
        below it (entry 0 to the ground).
    n : int, optional
        Number of floors when both `masses` and `stiffnesses` are scalars.
    damping : ModalDamping, RayleighDamping or (n, n) array_like, optional
        Damping specification or explicit damping matrix (N s/m).
    actuators : str, sequence of int or (n, m) array_like, optional
        ``"floors"`` (default: a force at every floor, D = I), ``"interstory"``
        (an actuator in every story), a sequence of zero-based floor indices,
        ``("interstory", stories)``, or an explicit location matrix D.
    r : array_like, optional
        Influence vector (default ones).
    sparse : bool, optional
        Store M and K as scipy.sparse matrices; default when n > 1000.
    name : str, optional

    Returns
    -------
    Structure

    Raises
    ------
    ValueError
        If a mass or stiffness is not positive and finite, the sizes disagree
        (the message names the shorter list), `n` is missing for scalar
        input, or the scale is out of range (see `Structure`).
    TypeError
        If `masses` or `stiffnesses` are not numbers.

    See Also
    --------
    Structure : any M, K, C, D model.
    floor_actuators, interstory_actuators : actuator layouts.
    modal_damping, rayleigh_damping : damping specifications.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.shear_building(3.456e5, 3.405e8, n=6)
    >>> b.K[0, :2]
    array([ 6.810e+08, -3.405e+08])
    """
    # Read both lists first, so a non-numeric entry is reported by name.
    m_arr = val.as_vector(masses, "masses")
    k_arr = val.as_vector(stiffnesses, "stiffnesses")
    lengths = {label: a.size for label, a, given in (
        ("masses", m_arr, masses), ("stiffnesses", k_arr, stiffnesses))
        if np.ndim(given)}
    if n is not None:
        if isinstance(n, bool) or not isinstance(n, numbers.Real) \
                or not float(n).is_integer() or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        lengths["n"] = int(n)
    if not lengths:
        raise ValueError("n is required when masses and stiffnesses are scalars")
    if len(set(lengths.values())) > 1:
        # name the list that is shorter than the others
        short = min(lengths, key=lambda key: (lengths[key], key == "n"))
        rest = ", ".join(f"{key} {'=' if key == 'n' else 'has'} {size}"
                         for key, size in lengths.items() if key != short)
        what = f"n = {lengths[short]}" if short == "n" \
            else f"{short} has only {lengths[short]} entries"
        raise ValueError(f"masses, stiffnesses and n disagree on the number of "
                         f"floors: {sorted(set(lengths.values()))}: {what} but "
                         f"{rest}; give one mass and one story stiffness per "
                         f"floor")
    n = next(iter(lengths.values()))
    mvec = val.as_vector(masses, "masses", length=n)
    kvec = val.as_vector(stiffnesses, "stiffnesses", length=n)
    for arr, label in ((mvec, "masses"), (kvec, "stiffnesses")):
        bad = np.flatnonzero(arr <= 0)
        if bad.size:
            raise ValueError(f"{label} must be positive: {label}[{bad[0]}] = "
                             f"{arr[bad[0]]:g}")
    main = kvec + np.append(kvec[1:], 0.0)
    off = -kvec[1:]
    if sparse is None:
        sparse = n > 1000
    K = sps.diags([off, main, off], [-1, 0, 1], format="csr")
    M = sps.diags(mvec, 0, format="csr")
    if not sparse:
        K, M = K.toarray(), M.toarray()

    C = None
    if damping is not None and not isinstance(damping,
                                              (ModalDamping, RayleighDamping)):
        if np.ndim(damping) < 2:  # a ratio, not a matrix: say how to give one
            raise TypeError(f"damping must be modal_damping(...), "
                            f"rayleigh_damping(...) or a damping matrix of "
                            f"shape ({n}, {n}) (N s/m), got {damping!r}; for a ratio "
                            f"write damping=modal_damping({damping!r})")
        C, damping = damping, None
    if isinstance(actuators, str):
        if actuators == "floors":
            D = None  # D = I, sparse for large n (see Structure)
        elif actuators == "interstory":
            D = interstory_actuators(n)
        else:
            raise ValueError(f"actuators must be 'floors', 'interstory', floor "
                             f"indices or a matrix, got {actuators!r}")
    elif isinstance(actuators, tuple) and len(actuators) == 2 \
            and actuators[0] == "interstory":
        D = interstory_actuators(n, actuators[1])
    else:
        arr = np.asarray(actuators)
        D = arr if arr.ndim == 2 else floor_actuators(n, arr)
    return Structure(M, K, C=C, damping=damping, D=D, r=r,
                     dof_names=[f"floor {i}" for i in range(n)], name=name,
                     _story_stiffnesses=kvec)
