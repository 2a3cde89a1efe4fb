"""Generalised symmetric eigensolver K phi = omega^2 M phi.

Kept apart from `modal_analysis` so that `Structure` can resolve Rayleigh
damping anchors without importing the modal module.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla
from scipy.linalg.lapack import dgtsv

from ._validation import is_diagonal

__all__: list[str] = []

# Above this size a sparse model is never densified: only the requested modes
# are computed by shift-invert Lanczos (ARPACK) or the tridiagonal solver
# (bisection, inverse iteration and Rayleigh-Ritz; see _tridiagonal_modes).
DENSE_LIMIT = 2000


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


def _chain_stiffnesses(d: np.ndarray, e: np.ndarray):
    """Story stiffnesses k if K = L^T diag(k) L (a shear-building chain), else None.

    L is the drift operator (L z)_i = z_i - z_{i-1}, z_{-1} = 0: then
    K[i, i+1] = -k[i+1] and K[i, i] = k[i] + k[i+1] with k[n] = 0.
    """
    k = np.empty(d.size)
    k[1:] = -e
    k[0] = d[0] - (k[1] if d.size > 1 else 0.0)
    if np.any(k <= 0) or not np.all(
            np.abs(k + np.append(k[1:], 0.0) - d) <= 1e-12 * np.abs(d)):
        return None
    return k


def _tridiagonal_modes(m, d, e, n_modes: int):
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
    """
    n = m.size
    n_sub = min(n, n_modes + max(RITZ_EXTRA, n_modes // 10))
    s = 1.0 / np.sqrt(m)
    a, b = d * s * s, e * s[:-1] * s[1:]          # M^-1/2 K M^-1/2
    if n_sub > n // 4:
        # Most of the spectrum: LAPACK's own vectors are as cheap.
        lam, y = sla.eigh_tridiagonal(a, b, select="i",
                                      select_range=(0, n_modes - 1))
        return lam, y * s[:, None]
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
    k = _chain_stiffnesses(d, e)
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
    return lam, np.ascontiguousarray((V.T @ Y).T)


def eigh_generalized(M, K, n_modes: int, *, method: str = "auto"):
    """Lowest `n_modes` eigenpairs of K phi = lam M phi, Phi M-orthonormal.

    Returns (lam, Phi) with lam ascending (rad^2/s^2) and Phi^T M Phi = I.
    method: "auto", "dense", "tridiagonal" or "lanczos".
    """
    n = M.shape[0]
    sparse = sps.issparse(M) or sps.issparse(K)
    if method == "auto":
        if not sparse or n <= DENSE_LIMIT and n_modes > n // 4 or n <= 200:
            method = "dense"
        elif _tridiagonal_parts(M, K) is not None:
            method = "tridiagonal"
        else:
            method = "lanczos"
    if method == "lanczos" and n_modes >= n - 1:
        method = "dense"  # ARPACK needs k < n - 1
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
        return _tridiagonal_modes(*parts, n_modes)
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
