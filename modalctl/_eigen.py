"""Generalised symmetric eigensolver K phi = omega^2 M phi.

Kept apart from `modal_analysis` so that `Structure` can resolve Rayleigh
damping anchors without importing the modal module.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from ._validation import is_diagonal

__all__: list[str] = []

# Above this size a sparse model is never densified: only the requested modes
# are computed by shift-invert Lanczos (ARPACK) or the tridiagonal solver.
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
        m, d, e = parts
        # M^-1/2 K M^-1/2 is symmetric tridiagonal; LAPACK's bisection plus
        # inverse iteration returns just the requested eigenpairs in O(n).
        s = 1.0 / np.sqrt(m)
        lam, y = sla.eigh_tridiagonal(d * s * s, e * s[:-1] * s[1:],
                                      select="i",
                                      select_range=(0, n_modes - 1))
        return lam, y * s[:, None]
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
