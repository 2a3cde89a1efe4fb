"""Modal analysis: natural frequencies, mode shapes and modal quantities.

The modal representation (paper Eqs. 2-3) is the core of modalctl: every
design and most responses are computed mode by mode, which is what makes
large models cheap.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .eigensolvers import eigh_generalized, warn_ill_conditioned
from .damping import ModalDamping, RayleighDamping
from .._core.exceptions import (DampingCouplingWarning, OverdampedModeWarning,
                         RepeatedFrequencyWarning)
from .structure import Structure
from .._core import config

__all__ = ["ModalModel", "modal_analysis", "NORMALIZATIONS"]

NORMALIZATIONS = ("unit", "mass", "max")

# Two modes count as repeated when their eigenvalues omega^2 differ by no
# more than the eigensolver's accuracy (a few eps lambda_max for the dense
# solver, plus ARPACK's tolerance for Lanczos, a few eps relative for a
# chain; see _eigen.EigenInfo): then their order, and the basis of their
# common eigenspace, are arbitrary. Distinct close frequencies are not warned.
REPEATED_ERR_FACTOR = 4.0


@dataclass(frozen=True, eq=False)
class ModalModel:
    """The first N modes of a structure (paper Eqs. 2-3).

    Attributes
    ----------
    structure : Structure
        The structure analysed.
    omega : (N,) ndarray
        Undamped natural circular frequencies omega_j (rad/s), ascending.
    xi : (N,) ndarray
        Modal damping ratios xi_j (dimensionless), c_j* / (2 m_j* omega_j).
    Phi : (n, N) ndarray
        Mode shapes (dimensionless), normalised as `normalization` says.
    m_star, k_star, c_star : (N,) ndarray
        Modal masses m_j* = phi_j^T M phi_j (kg), stiffnesses (N/m) and
        damping (N s/m) (Eq. 3c-d). Their units assume dimensionless Phi,
        as for ``"unit"`` and ``"max"``; for ``"mass"`` m* = 1.
    C_modal : (N, N) ndarray
        Phi^T C Phi (N s/m), including any off-diagonal (non-classical)
        terms, which modal space control neglects.
    damping_coupling : float
        max_{i != j} |C_modal[i, j]| / sqrt(C_modal[i, i] C_modal[j, j]);
        zero for classical damping.
    participation : (N,) ndarray
        Participation factors Gamma_j = phi_j^T M r / m_j* for the base
        excitation (dimensionless for dimensionless Phi).
    effective_mass : (N,) ndarray
        Effective modal masses (phi_j^T M r)^2 / m_j* (kg), independent of
        the normalisation; they add up to r^T M r over all n modes.
    normalization : str
        ``"unit"`` (columns of unit length, so Phi^T Phi = I when M is a
        multiple of I, the paper's Appendix A), ``"mass"``
        (Phi^T M Phi = I) or ``"max"`` (largest |component| = 1).

    See Also
    --------
    modal_analysis : builds one.
    modal_plant : its state-space form.

    Notes
    -----
    Sign convention: each mode shape's component of largest magnitude
    (the first such, scanning from DOF 0, among components within 1e-6 of
    the largest) is positive. For a shear building that makes the first
    mode positive at every floor.
    """

    structure: Structure
    omega: np.ndarray
    xi: np.ndarray
    Phi: np.ndarray
    m_star: np.ndarray
    k_star: np.ndarray
    c_star: np.ndarray
    C_modal: np.ndarray
    damping_coupling: float
    participation: np.ndarray
    effective_mass: np.ndarray
    normalization: str

    @property
    def n_modes(self) -> int:
        """Number of modes N held."""
        return self.omega.size

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies f_j = omega_j / (2 pi) (Hz)."""
        return self.omega / (2 * np.pi)

    @property
    def periods(self) -> np.ndarray:
        """Natural periods T_j = 2 pi / omega_j (s); inf for rigid-body modes."""
        with np.errstate(divide="ignore"):
            return 2 * np.pi / self.omega

    @property
    def omega_squared(self) -> np.ndarray:
        """omega_j^2 = k_j* / m_j* (rad^2/s^2)."""
        return self.omega ** 2

    @property
    def two_xi_omega(self) -> np.ndarray:
        """2 xi_j omega_j = c_j* / m_j* (1/s), as in Eq. (2)."""
        return 2 * self.xi * self.omega

    @property
    def is_complete(self) -> bool:
        """True when all n modes are held."""
        return self.n_modes == self.structure.n

    def table(self) -> list[dict]:
        """One dict per mode: mode, f (Hz), T (s), omega^2, xi, m*, k*, eff. mass.

        ``mode`` is the zero-based index the API takes (mode 0 is the paper's
        "mode 1"); the values are plain Python floats.
        """
        total = self.structure.total_mass
        return [dict(mode=j, omega=float(self.omega[j]),
                     f_hz=float(self.frequencies_hz[j]),
                     period=float(self.periods[j]),
                     omega2=float(self.omega[j] ** 2), xi=float(self.xi[j]),
                     m_star=float(self.m_star[j]), k_star=float(self.k_star[j]),
                     gamma=float(self.participation[j]),
                     eff_mass_pct=float(100 * self.effective_mass[j] / total)
                     if total > 0 else float("nan"))
                for j in range(self.n_modes)]

    def __repr__(self) -> str:
        head = (f"ModalModel({self.n_modes} of {self.structure.n} modes, "
                f"normalization={self.normalization!r}"
                + (f", damping coupling {self.damping_coupling:.2g}"
                   if self.damping_coupling > 0 else "") + ")")
        lines = [head, " mode     f (Hz)      T (s)   omega^2 (1/s^2)   xi (%)"
                       "         m* (kg)        k* (N/m)   eff. mass (%)"]
        for row in self.table()[:12]:
            lines.append(f" {row['mode']:4d} {row['f_hz']:10.4f} {row['period']:10.4f}"
                         f" {row['omega2']:17.6g} {100 * row['xi']:8.3f}"
                         f" {row['m_star']:15.6g} {row['k_star']:15.6g}"
                         f" {row['eff_mass_pct']:15.2f}")
        if self.n_modes > 12:
            lines.append(f" ... ({self.n_modes - 12} more modes)")
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        rows = "".join(
            f"<tr><td>{r['mode']}</td><td>{r['f_hz']:.4f}</td>"
            f"<td>{r['period']:.4f}</td><td>{r['omega2']:.6g}</td>"
            f"<td>{100 * r['xi']:.3f}</td><td>{r['m_star']:.6g}</td>"
            f"<td>{r['k_star']:.6g}</td><td>{r['eff_mass_pct']:.2f}</td></tr>"
            for r in self.table()[:50])
        return ("<table><caption>Modal model: "
                f"{self.n_modes} of {self.structure.n} modes, "
                f"normalization '{self.normalization}'</caption>"
                "<tr><th>mode</th><th>f (Hz)</th><th>T (s)</th>"
                "<th>&omega;&sup2; (1/s&sup2;)</th><th>&xi; (%)</th>"
                "<th>m* (kg)</th><th>k* (N/m)</th><th>eff. mass (%)</th></tr>"
                f"{rows}</table>")


def modal_analysis(structure: Structure, n_modes: int | None = None,
                   normalization: str = "unit", *, solver: str = "auto") -> ModalModel:
    """Natural frequencies, mode shapes and modal quantities of a structure.

    Solves K phi = omega^2 M phi for the `n_modes` lowest modes and forms the
    modal matrices of Eq. (3): M* = Phi^T M Phi, K* = Phi^T K Phi,
    C* = Phi^T C Phi.

    Parameters
    ----------
    structure : Structure
    n_modes : int, optional
        Number of modes N to compute (default all n). For a sparse model with
        N much smaller than n only those modes are computed (shift-invert
        Lanczos, or a tridiagonal solver for a chain with diagonal M).
    normalization : {"unit", "mass", "max"}, optional
        ``"unit"``: each column of unit Euclidean length (Phi^T Phi = I
        only when M is a multiple of I), the paper's convention (Appendix
        A), under which m_j* = m for a uniform building; ``"mass"``:
        Phi^T M Phi = I; ``"max"``: largest component 1.
        MIMSC designs depend on this choice through the weights (see `mimsc`).
    solver : {"auto", "dense", "tridiagonal", "lanczos"}, optional
        Eigensolver; "auto" takes "tridiagonal" for every shear-building
        chain, else picks by size and sparsity.

    Returns
    -------
    ModalModel

    Raises
    ------
    TypeError
        If `structure` is not a `Structure`.
    ValueError
        If `n_modes` is not in 1..n or `normalization` is unknown.

    Warns
    -----
    RepeatedFrequencyWarning
        When two eigenvalues omega^2 agree to within the eigensolver's
        accuracy (mode order and shapes ambiguous): their gap is at most 4
        times the sum of their error estimates, 8 eps lambda_max each for
        the dense solver, that plus ARPACK's tolerance eps |lambda| for
        Lanczos, 64 eps |lambda| for a chain. Distinct close frequencies
        (63.245475 and 63.245534 rad/s) are not warned.
    IllConditioningWarning
        When lambda_0 / lambda_max is below 1e3 eps and the model is not a
        shear-building chain (a structure that is nearly a mechanism): the
        message gives the estimated relative error of omega_0,
        0.5 eps lambda_max / lambda_0. Chains (diagonal M, K = L^T diag(k) L,
        dense or sparse, any size) always take the tridiagonal path, whose
        eigenvalues are accurate to a few eps relative.
    OverdampedModeWarning
        When Rayleigh damping or an explicit C gives a mode a damping ratio
        xi >= 1 (the message names the modes and their xi).
    DampingCouplingWarning
        When Phi^T C Phi has off-diagonal terms above 1e-3 of its diagonal.

    See Also
    --------
    ModalModel : the result.
    imsc, mimsc : the designs that take it (or the structure).
    identify_masses : masses from measured frequencies.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.shear_building(3.456e5, 3.405e8, n=6)
    >>> mm = modalctl.modal_analysis(b)
    >>> round(float(mm.omega[0] ** 2), 2)
    57.26
    """
    if not isinstance(structure, Structure):
        raise TypeError(f"structure must be a modalctl.Structure, got "
                        f"{type(structure).__name__}")
    n = structure.n
    if n_modes is None:
        n_modes = n
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)):
        raise TypeError(f"n_modes must be an integer, got {n_modes!r}")
    if not 1 <= n_modes <= n:
        raise ValueError(f"n_modes must be in 1..{n} (the number of DOFs), got "
                         f"{n_modes}")
    if normalization not in NORMALIZATIONS:
        raise ValueError(f"normalization must be one of {NORMALIZATIONS}, got "
                         f"{normalization!r}")
    M, K = structure.M, structure.K
    lam, phi, info = eigh_generalized(
        M, K, int(n_modes), method=solver,
        stiffnesses=getattr(structure, "_story_stiffnesses", None),
        return_info=True)
    scale_k = max(abs(lam).max(), 1e-300)
    if np.any(lam < -1e-9 * scale_k):
        raise ValueError(f"K must be positive semi-definite: the eigenvalue "
                         f"problem gave omega^2 = {lam.min():.6g}")
    lam = np.maximum(lam, 0.0)
    omega = np.sqrt(lam)
    warn_ill_conditioned(lam, info, stacklevel=2)
    _warn_repeated(lam, REPEATED_ERR_FACTOR * info.abs_err)

    # phi is M-orthonormal here; rescale to the requested normalisation and
    # fix the sign so that the largest component is positive.
    absphi = np.abs(phi)
    big = absphi >= (1 - 1e-6) * absphi.max(axis=0)
    lead = np.argmax(big, axis=0)
    sign = np.sign(phi[lead, np.arange(phi.shape[1])])
    sign[sign == 0] = 1.0
    if normalization == "mass":
        factor = np.ones(phi.shape[1])
    elif normalization == "unit":
        factor = 1.0 / np.linalg.norm(phi, axis=0)
    else:
        factor = 1.0 / absphi.max(axis=0)
    phi = phi * (sign * factor)

    Mphi = M @ phi
    m_star = np.einsum("ij,ij->j", phi, Mphi)
    k_star = m_star * lam
    C_modal, xi = _modal_damping(structure, phi, omega, m_star, lam)
    _warn_overdamped(xi, structure)
    diag = np.sqrt(np.abs(np.outer(np.diag(C_modal), np.diag(C_modal))))
    off = C_modal - np.diag(np.diag(C_modal))
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(diag > 0, np.abs(off) / np.where(diag > 0, diag, 1), 0.0)
    coupling = float(rel.max()) if rel.size else 0.0
    if coupling > config.get("damping_coupling_warning"):
        # the first pair at the maximum: a rank-one C couples every pair
        # equally, and argmax alone would pick one by round-off
        first = int(np.flatnonzero(rel.ravel() >= coupling * (1 - 1e-9))[0])
        i, j = np.unravel_index(first, rel.shape)
        warnings.warn(f"damping is non-classical: Phi^T C Phi couples modes "
                      f"{i} and {j} with |c_ij| / sqrt(c_ii c_jj) = {coupling:.3g}; "
                      f"modal space control neglects this coupling "
                      f"(ModalModel.C_modal keeps it)", DampingCouplingWarning,
                      stacklevel=2)
    Mr = phi.T @ (M @ structure.r)
    participation = Mr / m_star
    effective_mass = Mr ** 2 / m_star
    arrays = [omega, xi, phi, m_star, k_star, np.diag(C_modal).copy(), C_modal,
              participation, effective_mass]
    for arr in arrays:
        arr.flags.writeable = False
    return ModalModel(structure, omega, xi, phi, m_star, k_star, arrays[5],
                      C_modal, coupling, participation, effective_mass,
                      normalization)


def _modal_damping(structure: Structure, phi, omega, m_star, lam):
    """Phi^T C Phi and the damping ratios, without forming C where avoidable."""
    spec = structure.damping
    N = omega.size
    if structure.C_given is None and isinstance(spec, ModalDamping):
        xi = spec.ratio(N)
        return np.diag(2 * xi * omega * m_star), xi
    if structure.C_given is None and isinstance(spec, RayleighDamping):
        c = spec.a0 * m_star + spec.a1 * m_star * lam
    elif structure.C_given is None:
        return np.zeros((N, N)), np.zeros(N)
    else:
        C = structure.C_given
        Cm = phi.T @ (C @ phi)
        Cm = 0.5 * (Cm + Cm.T)
        c = np.diag(Cm)
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = np.where(omega > 0, c / (2 * m_star * np.where(omega > 0, omega, 1)),
                          0.0)
        return Cm, xi
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = np.where(omega > 0, c / (2 * m_star * np.where(omega > 0, omega, 1)), 0.0)
    return np.diag(c), xi


def _warn_overdamped(xi: np.ndarray, structure: Structure) -> None:
    """OverdampedModeWarning for modes with xi >= 1 (Rayleigh or explicit C).

    Modal damping ratios are checked to lie in [0, 1) when given; a Rayleigh
    fit or a damping matrix can still make high (or very low) modes
    critically damped or overdamped: they then do not oscillate.
    """
    over = np.flatnonzero(xi >= 1)
    if not over.size:
        return
    source = "an explicit damping matrix C" if structure.C_given is not None \
        else repr(structure.damping)
    shown = ", ".join(f"mode {int(j)}: xi = {xi[j]:.4g}" for j in over[:10])
    more = f" and {over.size - 10} more" if over.size > 10 else ""
    warnings.warn(f"{over.size} mode(s) critically damped or overdamped (xi >= 1) "
                  f"by {source}: {shown}{more}; they do not oscillate (two "
                  f"real poles each)", OverdampedModeWarning, stacklevel=3)


def _warn_repeated(lam: np.ndarray, tol: np.ndarray) -> None:
    """RepeatedFrequencyWarning for eigenvalues equal to the solver's accuracy."""
    if lam.size < 2:
        return
    gap = np.diff(lam)
    close = np.flatnonzero(gap <= tol[:-1] + tol[1:])
    if close.size:
        j = int(close[0])
        omega = np.sqrt(lam)
        warnings.warn(f"modes {j} and {j + 1} have equal or nearly equal "
                      f"frequencies ({omega[j]:.8g} and {omega[j + 1]:.8g} rad/s, "
                      f"omega^2 differing by {gap[j]:.3g} rad^2/s^2, within the "
                      f"eigensolver's accuracy {tol[j] + tol[j + 1]:.3g}): their "
                      f"order and shapes within the shared eigenspace are "
                      f"arbitrary (an M-orthogonal basis is returned)",
                      RepeatedFrequencyWarning, stacklevel=3)
