"""Lumped masses from a stiffness matrix and measured periods.

The paper's UCLA building (Section 7) prints its five "masses" as a copy of
the five periods, so the true masses are lost. `identify_masses` recovers a
diagonal mass matrix that reproduces given periods with a given K: an
inverse eigenvalue problem whose solution is not unique.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.optimize import least_squares

from .._core import validation as val

__all__ = ["identify_masses"]


def identify_masses(K, periods, *, initial=None, rtol: float = 1e-10) -> np.ndarray:
    """Diagonal (lumped) masses that give a stiffness matrix the given periods.

    Solves K phi_j = (2 pi / T_j)^2 diag(m) phi_j for the n masses m (one
    per DOF, n = number of periods). The problem has in general several
    solutions; the rule used here picks one deterministically: Gauss-Newton
    (scipy.optimize.least_squares, analytic Jacobian
    d ln(omega_j^2) / d ln(m_i) = -m_i phi_ij^2 for mass-normalised phi) on
    the log-masses, started from the uniform mass whose fundamental period
    equals T_1 (or from `initial`). It thus returns the solution reached
    from a uniform distribution, which is the one closest to uniform in the
    usual case. The result is checked: every period is reproduced to `rtol`.

    Parameters
    ----------
    K : (n, n) array_like
        Stiffness matrix (N/m), symmetric positive definite.
    periods : (n,) array_like
        Target natural periods (s), one per DOF, in any order (sorted
        descending internally).
    initial : (n,) array_like, optional
        Starting masses (kg).
    rtol : float, optional
        Required relative accuracy of the reproduced periods.

    Returns
    -------
    masses : (n,) ndarray
        Lumped masses (kg), DOF order of K.

    Raises
    ------
    ValueError
        If K is not symmetric positive definite, the number of periods is
        not n, a period is not positive, two periods are equal, or no
        positive masses reproduce the periods to `rtol`.

    See Also
    --------
    modal_analysis : the frequencies of a known structure.
    shear_building

    Examples
    --------
    >>> import numpy as np, modalctl
    >>> K = np.array([[2e8, -1e8], [-1e8, 1e8]])
    >>> m = modalctl.identify_masses(K, [0.5, 0.2])
    >>> b = modalctl.Structure(np.diag(m), K)
    >>> np.round(modalctl.modal_analysis(b).periods, 6)
    array([0.5, 0.2])
    """
    K = val.as_matrix(K, "K", allow_sparse=False)
    n = val.check_square(K, "K")
    val.check_symmetric(K, "K")
    val.check_positive_definite(K, "K")
    T = val.as_vector(periods, "periods", length=n)
    if np.any(T <= 0):
        raise ValueError(f"periods must be positive, got {T.tolist()}")
    T = np.sort(T)[::-1]
    if np.any(np.diff(T) >= 0):
        raise ValueError("periods must be distinct")
    target = np.log((2 * np.pi / T) ** 2)
    if initial is None:
        lam1 = sla.eigh(K, eigvals_only=True)[0]
        m0 = np.full(n, lam1 / (2 * np.pi / T[0]) ** 2)
    else:
        m0 = val.as_vector(initial, "initial", length=n)
        if np.any(m0 <= 0):
            raise ValueError("initial masses must be positive")

    def eig(logm):
        lam, phi = sla.eigh(K, np.diag(np.exp(logm)))
        return lam, phi

    def resid(logm):
        lam, _ = eig(logm)
        return np.log(np.maximum(lam, 1e-300)) - target

    def jac(logm):
        _, phi = eig(logm)
        return -(np.exp(logm)[None, :] * (phi.T ** 2))

    sol = least_squares(resid, np.log(m0), jac=jac, method="lm", xtol=1e-15,
                        ftol=1e-15, gtol=1e-15, max_nfev=2000)
    masses = np.exp(sol.x)
    lam = sla.eigh(K, np.diag(masses), eigvals_only=True)
    got = 2 * np.pi / np.sqrt(lam)
    err = np.max(np.abs(np.sort(got)[::-1] / T - 1))
    if not err <= rtol:
        raise ValueError(f"no positive lumped masses reproducing the periods "
                         f"were found (best relative period error {err:.3g}); "
                         f"the periods may be inconsistent with K")
    return masses
