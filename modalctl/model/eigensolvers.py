"""Generalised symmetric eigensolver K phi = omega^2 M phi.

Kept apart from `modal_analysis` so that `Structure` can resolve Rayleigh
damping anchors without importing the modal module.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla
from scipy.linalg.lapack import dgtsv

from .._core.validation import is_diagonal
from .._core.exceptions import IllConditioningWarning
from .._core import config

__all__: list[str] = []

EPS = np.finfo(float).eps

# A lowest eigenvalue below this fraction of the largest is within a factor
# 1e3 of the dense and Lanczos solvers' round-off (absolute error ~ eps
# lambda_max): IllConditioningWarning. Shear-building chains are exempt: the
# tridiagonal path computes their eigenvalues to high relative accuracy.
ILL_CONDITIONED_RATIO = 1e3 * EPS

# Accuracy of the computed eigenvalues, used to tell repeated eigenvalues
# from distinct close ones: the dense and Lanczos solvers are backward
# stable, |error| <~ DENSE_ERR_FACTOR eps lambda_max; ARPACK's own
# convergence tolerance (eps, tol=0) adds LANCZOS_TOL |lambda|; the
# chain solver's eigenvalues are Rayleigh quotients summed from drifts,
# relative error <~ CHAIN_ERR_FACTOR eps.
DENSE_ERR_FACTOR = 8.0
LANCZOS_TOL = EPS
CHAIN_ERR_FACTOR = 64.0


@dataclass(frozen=True)
class EigenInfo:
    """How the eigenpairs were computed and how accurate they are.

    method : the solver used ("dense", "tridiagonal" or "lanczos").
    chain : True for a shear-building chain solved from its drifts.
    lam_max : estimate of the largest eigenvalue of the whole problem
        (rad^2/s^2): max(computed, max_i K_ii / M_ii), a lower bound.
    abs_err : (N,) estimated absolute error of each eigenvalue (rad^2/s^2).
    """

    method: str
    chain: bool
    lam_max: float
    abs_err: np.ndarray




def _tridiagonal_parts(M, K):
    """(m, d, e) when M is diagonal and K tridiagonal, else None."""
    if not (is_diagonal(M)):
        return None
    Kc = sps.csr_matrix(K) if not sps.issparse(K) else K.tocsr()
    coo = Kc.tocoo()
    if coo.nnz and np.max(np.abs(coo.row - coo.col)) > 1:
        return None
    m = np.asarray(M.diagonal(), dtype=float)
    return m, np.asarray(Kc.diagonal(), dtype=float), \
        np.asarray(Kc.diagonal(1), dtype=float)


# The tridiagonal solver computes this many eigenpairs beyond those asked
# for (at least), so that the Rayleigh-Ritz step that fixes the wanted ones
# also holds their nearest neighbours.
RITZ_EXTRA = 10


def _chain_stiffnesses(d: np.ndarray, e: np.ndarray, *,
                       free_base: bool = False):
    """Story stiffnesses k if K = L^T diag(k) L (a shear-building chain), else None.

    L is the drift operator (L z)_i = z_i - z_{i-1}, z_{-1} = 0: then
    K[i, i+1] = -k[i+1] and K[i, i] = k[i] + k[i+1] with k[n] = 0.
    With `free_base` the base spring k[0] may be exactly 0 (a free chain).
    """
    k = np.empty(d.size)
    k[1:] = -e
    k[0] = d[0] - (k[1] if d.size > 1 else 0.0)
    if np.any(k[1:] <= 0) or k[0] < 0 or (k[0] == 0 and not free_base) \
            or not np.all(
            np.abs(k + np.append(k[1:], 0.0) - d) <= 1e-12 * np.abs(d)):
        return None
    return k


def _tridiagonal_modes(m, d, e, n_modes: int, k=None):
    """Lowest eigenpairs of a diagonal-M, tridiagonal-K problem in O(n n_modes).

    LAPACK's inverse iteration (dstein) reorthogonalises every cluster of
    close eigenvalues, and for a long chain the lowest hundreds of
    eigenvalues of M^-1/2 K M^-1/2 all fall into one cluster (they are
    below 1e-3 of its norm): 9 s for 200 modes of a 20,000-DOF chain, and
    its eigenvalues carry an absolute error eps ||K||, i.e. 1e-6 relative
    for the first mode of a 100,000-DOF chain. Here instead: bisection for
    the eigenvalues (shifts only), two steps of inverse iteration per
    eigenvalue from a seeded random start, then one Rayleigh-Ritz step on
    the span of all those vectors. For a shear-building chain the Ritz
    matrix z^T K z = sum k_i (z_i - z_{i-1})^2 is formed from drifts, which
    keeps the low eigenvalues accurate to ~1e-11 relative at any n.

    For a chain (story stiffnesses `k`, K = L^T diag(k) L) every returned
    eigenvalue is finally the Rayleigh quotient of its vector, summed from
    the drifts: sum k_i (z_i - z_{i-1})^2 / z^T M z has no cancellation, and
    its error is quadratic in the vector's, so it is accurate to a few eps
    relative even when lambda_min / lambda_max is far below eps (a nearly
    free base), where any solver working on K itself is off by eps ||K||.
    """
    n = m.size
    n_sub = min(n, n_modes + max(RITZ_EXTRA, n_modes // 10))
    s = 1.0 / np.sqrt(m)
    a, b = d * s * s, e * s[:-1] * s[1:]          # M^-1/2 K M^-1/2
    if n_sub > n // 4:
        # Most of the spectrum: LAPACK's own vectors are as cheap.
        if n_modes == n:
            # every mode: MRRR (stemr), 8x faster than bisection plus
            # inverse iteration at n = 2000 (orthogonal to ~1e-13 there)
            lam, y = sla.eigh_tridiagonal(a, b)
        else:
            lam, y = sla.eigh_tridiagonal(a, b, select="i",
                                          select_range=(0, n_modes - 1))
        return _chain_rayleigh(lam, y * s[:, None], m, k)
    shifts = sla.eigh_tridiagonal(a, b, select="i", select_range=(0, n_sub - 1),
                                  eigvals_only=True)
    rng = np.random.default_rng(0)  # seeded: the result is reproducible
    Y = np.empty((n_sub, n))
    tiny = 8 * np.finfo(float).eps * max(np.abs(a).max(), 1e-300)
    for j, sigma in enumerate(shifts):
        y = rng.standard_normal(n)
        for _ in range(2):
            shift = sigma
            for _retry in range(3):
                _, _, _, x, info = dgtsv(b, a - shift, b, y)
                if info == 0:
                    break
                shift = shift + tiny  # an exactly singular pivot: nudge
            # Scale by the largest entry (no BLAS call: this loop runs once
            # per eigenvalue, where threaded BLAS start-up would dominate).
            y = x / np.abs(x).max()
        Y[j] = y
    G = Y @ Y.T                                   # Gram matrix (near I)
    Y *= s                                        # now z = M^-1/2 y, in place
    if k is not None:
        Dz = np.diff(Y, axis=1, prepend=0.0)
        Dz *= np.sqrt(k)
        H = Dz @ Dz.T                             # Z K Z^T from the drifts
        del Dz
    else:
        KZ = Y * d
        KZ[:, :-1] += Y[:, 1:] * e
        KZ[:, 1:] += Y[:, :-1] * e
        H = Y @ KZ.T
        del KZ
    H = 0.5 * (H + H.T)
    lam, V = sla.eigh(H, 0.5 * (G + G.T), subset_by_index=[0, n_modes - 1])
    return _chain_rayleigh(lam, np.ascontiguousarray((V.T @ Y).T), m, k)


def _chain_rayleigh(lam, Z, m, k):
    """Eigenvalues as drift Rayleigh quotients of the columns of Z (a chain).

    Without `k` (not a chain) `lam` is returned as it is. The columns are
    renormalised so that Z^T M Z has a unit diagonal.
    """
    if k is None:
        return lam, Z
    num = np.empty(Z.shape[1])
    for c in range(0, Z.shape[1], 256):  # bounded scratch for all n modes
        Dz = np.diff(Z[:, c:c + 256], axis=0, prepend=0.0)
        num[c:c + 256] = np.einsum("ij,ij,i->j", Dz, Dz, k)
    den = np.einsum("ij,ij,i->j", Z, Z, m)
    lam = num / den
    order = np.argsort(lam, kind="stable")
    return lam[order], Z[:, order] / np.sqrt(den[order])


def chain_stiffnesses(M, K, stiffnesses=None):
    """Story stiffnesses (N/m) of a shear-building chain M, K, else None.

    A chain has a diagonal M and K = L^T diag(k) L with k_i > 0 for i >= 1
    and k_0 >= 0 (the base spring; 0 for a free chain). `stiffnesses`, when
    given (`shear_building` keeps them), are used instead of the k read
    back from K, whose diagonal k_0 + k_1 may have rounded a tiny k_0 away;
    they must agree with K to 1e-12 relative.
    """
    parts = _tridiagonal_parts(M, K)
    if parts is None:
        return None
    _, d, e = parts
    k = _chain_stiffnesses(d, e, free_base=True)
    if k is None or stiffnesses is None:
        return k
    k_given = np.asarray(stiffnesses, dtype=float)
    if k_given.shape != k.shape or np.any(k_given < 0) or not np.all(
            np.abs(k_given + np.append(k_given[1:], 0.0) - d) <= 1e-12 * np.abs(d)) \
            or not np.all(np.abs(k_given[1:] + e) <= 1e-12 * np.abs(e)):
        return k
    return k_given


def lam_max_estimate(M, K, lam) -> float:
    """max(largest computed eigenvalue, max_i K_ii / M_ii) (rad^2/s^2).

    Each K_ii / M_ii is the Rayleigh quotient of a unit vector, so this is a
    lower bound of lambda_max, within a small factor of it for the
    diagonally dominant matrices of structures.
    """
    kd = np.asarray(K.diagonal(), dtype=float)
    md = np.asarray(M.diagonal(), dtype=float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        q = np.where(md > 0, kd / np.where(md > 0, md, 1.0), 0.0)
    return float(max(np.max(q) if q.size else 0.0,
                     np.max(lam) if np.size(lam) else 0.0, 0.0))


def warn_ill_conditioned(lam, info: EigenInfo, stacklevel: int) -> None:
    """IllConditioningWarning when lambda_0 is within 1e3 of round-off.

    Not for chains, whose eigenvalues are accurate to a few eps relative.
    """
    if info.chain or np.size(lam) == 0 or not info.lam_max > 0:
        return
    lam0 = max(float(lam[0]), 0.0)
    ratio = lam0 / info.lam_max
    if ratio >= ILL_CONDITIONED_RATIO:
        return
    err = EPS * info.lam_max
    if lam0 > 0:
        detail = (f"omega_0 = {np.sqrt(lam0):.6g} rad/s an estimated relative "
                  f"error of {0.5 * err / lam0:.2g}")
    else:
        detail = (f"omega_0 = 0 rad/s (a rigid-body mode, or nearly one) an "
                  f"estimated absolute error of sqrt(eps lambda_max) = "
                  f"{np.sqrt(err):.3g} rad/s")
    warnings.warn(
        f"ill-conditioned eigenvalue problem (the structure is nearly a "
        f"mechanism): lambda_0 / lambda_max = {ratio:.3g} is below 1e3 eps = "
        f"{ILL_CONDITIONED_RATIO:.3g}; the {info.method} eigensolver's absolute "
        f"eigenvalue error of about eps lambda_max = {err:.3g} rad^2/s^2 gives "
        f"{detail}; a shear-building chain (diagonal M, K = L^T diag(k) L) is "
        f"solved accurately from its story stiffnesses",
        IllConditioningWarning, stacklevel=stacklevel + 1)


def eigh_generalized(M, K, n_modes: int, *, method: str = "auto",
                     stiffnesses=None, return_info: bool = False):
    """Lowest `n_modes` eigenpairs of K phi = lam M phi, Phi M-orthonormal.

    Returns (lam, Phi) with lam ascending (rad^2/s^2) and Phi^T M Phi = I,
    or (lam, Phi, EigenInfo) with `return_info`.
    method: "auto", "dense", "tridiagonal" or "lanczos". "auto" takes the
    tridiagonal path for every shear-building chain (dense or sparse, any
    size: it alone is accurate for a nearly free base), else the dense
    solver for small or dense models and Lanczos for large sparse ones.
    stiffnesses: a chain's story stiffnesses (N/m), if known exactly.
    """
    n = M.shape[0]
    sparse = sps.issparse(M) or sps.issparse(K)
    k_chain = chain_stiffnesses(M, K, stiffnesses)
    if method == "auto":
        if k_chain is not None:
            method = "tridiagonal"
        elif not sparse or n <= config.get("dense_eigen_limit") and n_modes > n // 4 \
                or n <= config.get("dense_eigen_small"):
            method = "dense"
        elif _tridiagonal_parts(M, K) is not None:
            method = "tridiagonal"
        else:
            method = "lanczos"
    if method == "lanczos" and n_modes >= n - 1:
        method = "dense"  # ARPACK needs k < n - 1
    lam, phi = _solve(M, K, n_modes, method, k_chain)
    if not return_info:
        return lam, phi
    chain = method == "tridiagonal" and k_chain is not None
    lam_max = lam_max_estimate(M, K, lam)
    if chain:
        abs_err = CHAIN_ERR_FACTOR * EPS * np.abs(lam)
    else:
        abs_err = np.full(lam.size, DENSE_ERR_FACTOR * EPS * lam_max)
        if method == "lanczos":
            abs_err = abs_err + LANCZOS_TOL * np.abs(lam)
    return lam, phi, EigenInfo(method, chain, lam_max, abs_err)


def _solve(M, K, n_modes: int, method: str, k_chain):
    n = M.shape[0]
    if method == "dense":
        Md = M.toarray() if sps.issparse(M) else np.asarray(M)
        Kd = K.toarray() if sps.issparse(K) else np.asarray(K)
        if n_modes == n:
            lam, phi = sla.eigh(Kd, Md, driver="gvd")
        else:
            lam, phi = sla.eigh(Kd, Md, subset_by_index=[0, n_modes - 1],
                                driver="gvx")
        return lam, phi
    if method == "tridiagonal":
        parts = _tridiagonal_parts(M, K)
        if parts is None:
            raise ValueError("the tridiagonal solver needs a diagonal M and a "
                             "tridiagonal K")
        return _tridiagonal_modes(*parts, n_modes, k_chain)
    if method == "lanczos":
        Ms = sps.csc_matrix(M)
        Ks = sps.csc_matrix(K)
        # Shift slightly below zero so a singular (free-floating) K still
        # factorises; the shift is far below the first elastic eigenvalue.
        scale = abs(Ks).max() / max(abs(Ms).max(), 1e-300)
        sigma = -1e-9 * scale
        lam, phi = spla.eigsh(Ks, k=n_modes, M=Ms, sigma=sigma, which="LM",
                              ncv=min(n - 1, max(2 * n_modes + 1, 20)))
        order = np.argsort(lam)
        lam, phi = lam[order], phi[:, order]
        # ARPACK returns M-orthonormal vectors; renormalise against round-off.
        mm = np.einsum("ij,ij->j", phi, Ms @ phi)
        return lam, phi / np.sqrt(mm)
    raise ValueError(f"unknown eigensolver method {method!r}; use 'auto', "
                     f"'dense', 'tridiagonal' or 'lanczos'")
