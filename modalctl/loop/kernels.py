r"""Numerical kernels of the modal closed loop, vectorised over modes.

Pure functions of arrays (no modalctl objects): exact first-order-hold
discretisation, stacked matrix exponentials, the discrete-time recursion,
Sylvester and Lyapunov solutions for 2x2 companion blocks, and the
resolvent of a dense block, and the node logic of a delay's method of
steps (shared by the dense `DelayedLoop` and the modal
`ModalImplementedLoop`). `ModalClosedLoop` builds on them; they are kept
here so that they can be tested, cached and reused on their own.

Every 2x2 mode is the companion block

.. math::

    A_i = \begin{bmatrix} 0 & 1 \\ -a_i & -c_i \end{bmatrix},
    \qquad a_i = \omega_i^2, \quad c_i = 2 \xi_i \omega_i,

of :math:`q_i'' + c_i q_i' + a_i q_i = f_i`, states :math:`[q_i, q_i']`.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

__all__ = ["companion_roots", "companion_sylvester", "pair_quadratic", "foh",
           "foh_companion", "expm_stack", "DenseStep", "CompanionStep", "propagate",
           "core_frequency", "decoupled_covariance", "SEPARABLE_MIN_C2A", "delay_grid",
           "internal_inputs", "method_of_steps"]

# The pairwise covariance terms use separable (matrix-product) forms when
# every 2x2 mode has c^2 / a = 4 xi^2 at least this (xi >= 1e-3): their
# cancellation then costs at most ~1e-10 relative.
SEPARABLE_MIN_C2A = 4e-6


def companion_roots(a: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Roots (nd x 2) of s^2 + c s + a, the poles of each 2x2 mode.

    s = -c/2 +- sqrt(c^2/4 - a) (complex; real for overdamped modes).
    """
    disc = np.sqrt((c * c / 4 - a).astype(complex))
    return np.stack([-c / 2 + disc, -c / 2 - disc], axis=-1)


def companion_sylvester(a: np.ndarray, c: np.ndarray, B: np.ndarray,
                         R: np.ndarray) -> np.ndarray:
    """X_i (2 x p) with A_i X_i + X_i B = R_i, A_i = [[0, 1], [-a_i, -c_i]].

    scipy's solve_sylvester would run one Bartels-Stewart per mode; here
    the Schur form B = U T U^H is computed once and the triangular system
    is solved column by column for every mode at once (a 2x2 solve each),
    O(nd p^2). Solvable when no eigenvalue of -B is a pole of mode i.
    """
    nd, p = a.size, B.shape[0]
    if nd == 0 or p == 0:
        return np.zeros((nd, 2, p))
    T, U = sla.schur(B.astype(complex), output="complex")
    Rt = R.astype(complex) @ U
    Xt = np.zeros((nd, 2, p), dtype=complex)
    for k in range(p):
        rhs = Rt[:, :, k] - (Xt[:, :, :k] @ T[:k, k] if k else 0.0)
        t = T[k, k]
        # (A_i + t I)^-1 = [[t - c, -1], [a, t]] / (t (t - c) + a)
        det = t * (t - c) + a
        Xt[:, 0, k] = ((t - c) * rhs[:, 0] - rhs[:, 1]) / det
        Xt[:, 1, k] = (a * rhs[:, 0] + t * rhs[:, 1]) / det
    return (Xt @ U.conj().T).real


def pair_quadratic(a, c, beta, intensity, Cq, Cv) -> np.ndarray:
    """sum_ik C_i X_ik C_k^T over pairs of 2x2 modes, X_ik in closed form.

    X_ik solves A_i X + X A_k^T + intensity beta_i beta_k^T = 0: the
    stationary cross-covariance of modes i and k driven by the same white
    noise. Eliminating x21 = -q11 - x12 and x22 = a_k x11 + c_k x12 - q12
    leaves 2x2 equations in x11, x12 whose determinant

        det_ik = alpha (alpha - gamma c_k) + gamma^2 a_k,
        alpha = a_k - a_i,  gamma = c_i + c_k,

    is the Sylvester operator's (non-zero for stable modes). Only x11 and
    x12 are formed, in row blocks that bound the memory. The numerators
    (and det) are sums of 10, 8 (and 7) separable terms f(i) g(k), so each
    is one thin matrix product; that sum cancels where a_i ~ a_k by up to
    ~1 / (2 xi^2), so for modes with xi < 1e-3 the elementwise formulas
    are used instead.
    """
    nd = a.size
    b0, b1 = beta[:, 0], beta[:, 1]
    u, v, one = b1 + c * b0, c * b1 + a * b0, np.ones(nd)
    separable = bool(np.min(c * c / a) >= SEPARABLE_MIN_C2A)
    r1 = [(b0, b1), (-u, b0)]
    r2 = [(-u, b1), (-b0, v)]
    m22 = [(one, a - c * c), (-a, one), (-c, c)]
    gam = [(c, one), (one, c)]
    alpha = [(one, a), (-a, one)]
    gam_a = [(c, a), (one, c * a)]

    def mul(P, Q, sign=1.0):
        return [(sign * f1 * f2, g1 * g2) for f1, g1 in P for f2, g2 in Q]

    def stack(terms):
        return tuple(np.stack([t[i] for t in terms], axis=1) for i in (0, 1))

    F11, G11 = stack(mul(r1, m22) + mul(gam, r2, -1.0))
    F12, G12 = stack(mul(alpha, r2) + mul(gam_a, r1))
    Fd, Gd = stack([(one, a * a), (-2 * a, a), (a * a, one), (c, a * c), (a * c, c),
                    (a, c * c), (c * c, a)])
    k = Cq.shape[0]
    out = np.zeros((k, k))
    Cva, Cvc = Cv * a, Cv * c
    step = max(1, int(2e6 // max(nd, 1)))
    ak, ck = a[None, :], c[None, :]
    for lo in range(0, nd, step):
        hi = min(nd, lo + step)
        if separable:
            det = Fd[lo:hi] @ Gd.T
            X11, X12 = F11[lo:hi] @ G11.T, F12[lo:hi] @ G12.T
        else:
            ai, ci = a[lo:hi, None], c[lo:hi, None]
            al, ga = ak - ai, ci + ck
            det = al * (al - ga * ck) + ga * ga * ak
            q = [np.outer(x[lo:hi], y) for x, y in ((b0, b0), (b0, b1), (b1, b0), (b1, b1))]
            s1 = q[1] - q[2] - ci * q[0]
            s2 = -q[3] - ga * q[1] - ak * q[0]
            X11 = s1 * (al - ga * ck) - ga * s2
            X12 = al * s2 + ga * ak * s1
        np.reciprocal(det, out=det)
        det *= intensity
        L = np.vstack([Cq[:, lo:hi], Cv[:, lo:hi]])
        X11 *= det
        LX = L @ X11
        out += LX[:k] @ Cq.T + LX[k:] @ Cva.T
        X12 *= det
        LX = L @ X12
        out += LX[:k] @ Cv.T - LX[k:] @ Cq.T + LX[k:] @ Cvc.T
    # The separable parts: -Cv q11 Cq^T - Cv q12 Cv^T.
    vb0 = Cv @ b0
    out -= intensity * (np.outer(vb0, Cq @ b0) + np.outer(vb0, Cv @ b1))
    return out


def foh(A: np.ndarray, b: np.ndarray, dt: float):
    r"""Exact first-order-hold discretisation of x' = A x + b u.

    With u linear between the samples u[k] = u(k dt) (first-order hold),
    the exact solution over one step is

    .. math::

        x_{k+1} = A_d x_k + B_0 u_k + B_1 u_{k+1},

    read from one augmented exponential (as `control.forced_response` does):

    .. math::

        \exp\left(\begin{bmatrix} A\,dt & b\,dt & 0 \\ 0 & 0 & 1 \\
        0 & 0 & 0 \end{bmatrix}\right) =
        \begin{bmatrix} A_d & \Gamma_0 & \Gamma_1 \\ 0 & 1 & 1 \\
        0 & 0 & 1 \end{bmatrix},
        \qquad B_1 = \Gamma_1, \quad B_0 = \Gamma_0 - \Gamma_1.

    Parameters
    ----------
    A : (n, n) ndarray
        State matrix (1/s).
    b : (n,) or (n, k) ndarray
        Input vector (or k input columns, discretised at once).
    dt : float
        Time step (s).

    Returns
    -------
    Ad : (n, n) ndarray
    B0, B1 : (n,) or (n, k) ndarray

    Examples
    --------
    >>> import numpy as np
    >>> Ad, B0, B1 = foh(np.array([[-1.0]]), np.array([1.0]), 0.1)
    >>> bool(np.isclose(Ad[0, 0], np.exp(-0.1)))
    True
    """
    n = A.shape[0]
    b = np.asarray(b, dtype=float)
    cols = b.reshape(n, -1)
    k = cols.shape[1]
    Mx = np.zeros((n + 2 * k, n + 2 * k))
    Mx[:n, :n] = A * dt
    Mx[:n, n:n + k] = cols * dt
    Mx[n:n + k, n + k:] = np.eye(k)
    E = sla.expm(Mx)
    B1 = E[:n, n + k:]
    B0 = E[:n, n:n + k] - B1
    if b.ndim == 1:
        return E[:n, :n], B0[:, 0], B1[:, 0]
    return E[:n, :n], B0, B1


def foh_companion(a, c, beta, dt):
    """Exact first-order-hold discretisation of every 2x2 mode at once.

    For w_i' = A_i w_i + beta_i u with the companion block A_i (see the
    module docstring) and u linear between samples, as `foh` does for one
    system: w_i[k+1] = Phi_i w_i[k] + G0_i u[k] + G1_i u[k+1], every mode's
    4x4 augmented exponential from one `expm_stack`.

    Parameters
    ----------
    a, c : (nd,) ndarray
        omega_i^2 (1/s^2) and 2 xi_i omega_i (1/s) of each mode.
    beta : (nd, 2) ndarray
        Input vector of each mode.
    dt : float
        Time step (s).

    Returns
    -------
    Phi : (nd, 2, 2) ndarray
    G0, G1 : (nd, 2) ndarray
    """
    nd = a.size
    Mx = np.zeros((nd, 4, 4))
    Mx[:, 0, 1] = dt
    Mx[:, 1, 0] = -a * dt
    Mx[:, 1, 1] = -c * dt
    Mx[:, :2, 2] = beta * dt
    Mx[:, 2, 3] = 1.0
    E = expm_stack(Mx)
    B1 = E[:, :2, 3]
    return E[:, :2, :2], E[:, :2, 2] - B1, B1


def expm_stack(X: np.ndarray) -> np.ndarray:
    """exp of every matrix of a stack (nd, p, p), vectorised over the stack.

    scipy.linalg.expm accepts a stack but runs one Pade approximation per
    matrix in a Python loop (0.2 s for 1000 4x4 matrices); here: scaling
    so that each ||X / 2^s||_inf <= 1/4, a degree-16 Taylor polynomial
    (truncation error below 1e-26) by Horner's rule, then squaring, all
    as stacked matmuls.
    """
    nd, p, _ = X.shape
    if nd == 0:
        return np.zeros_like(X)
    norm = np.abs(X).sum(axis=2).max(axis=1)
    sq = np.maximum(0, np.ceil(np.log2(np.maximum(norm, 1e-300) / 0.25))).astype(int)
    Xs = X / np.ldexp(1.0, sq)[:, None, None]
    eye = np.broadcast_to(np.eye(p), X.shape)
    E = eye.copy()
    for k in range(16, 0, -1):
        E = eye + (Xs @ E) / k
    for r in range(int(sq.max(initial=0))):
        more = sq > r
        E[more] = E[more] @ E[more]
    return E


class DenseStep:
    """x -> Ad x for a stack of row states (the dense core)."""

    def __init__(self, Ad: np.ndarray):
        self.Ad = Ad

    def apply(self, X):            # rows of (Ad x)^T
        return X @ self.Ad.T

    def rapply(self, R):           # rows of R Ad
        return R @ self.Ad

    def power(self, s: int) -> "DenseStep":
        return DenseStep(np.linalg.matrix_power(self.Ad, s))


class CompanionStep:
    """x -> Phi x for 2x2 blocks, states laid out as [q-parts, v-parts]."""

    def __init__(self, Phi: np.ndarray):
        self.Phi = Phi
        self.p = Phi[:, 0, 0], Phi[:, 0, 1], Phi[:, 1, 0], Phi[:, 1, 1]
        self.nd = Phi.shape[0]

    def apply(self, X):
        p00, p01, p10, p11 = self.p
        x0, x1 = X[..., :self.nd], X[..., self.nd:]
        return np.concatenate([p00 * x0 + p01 * x1, p10 * x0 + p11 * x1], axis=-1)

    def rapply(self, R):
        p00, p01, p10, p11 = self.p
        r0, r1 = R[..., :self.nd], R[..., self.nd:]
        return np.concatenate([r0 * p00 + r1 * p10, r0 * p01 + r1 * p11], axis=-1)

    def power(self, s: int) -> "CompanionStep":
        result = np.broadcast_to(np.eye(2), self.Phi.shape).copy()
        base, k = self.Phi.copy(), s
        while k:                   # binary powering of every 2x2 block
            if k & 1:
                result = result @ base
            base = base @ base
            k >>= 1
        return CompanionStep(result)


def propagate(step, B0: np.ndarray, B1: np.ndarray, C: np.ndarray,
              u: np.ndarray) -> np.ndarray:
    """y = C x (k x nt) for x[j+1] = Phi x[j] + B0 u[j] + B1 u[j+1], x[0] = 0.

    The time loop is blocked so that Python iterates ~2 sqrt(nt) times, not
    nt: with blocks of s samples, the state at each block start follows
    x_{b+1} = Phi^s x_b + g_b (g_b from the inputs of block b, one matrix
    product for all blocks), and within a block the outputs are

        y[bs + j] = C Phi^j x_b + sum_{l<j} C Phi^(j-1-l) (B0 u[bs+l] + B1 u[bs+l+1]),

    a product with the Markov rows C Phi^j and a Toeplitz product with the
    Markov parameters. With many outputs (s k > nt) the states of every
    step are formed instead and y = C x. This is the same recursion as
    `control.forced_response`'s, regrouped: the results agree to round-off.

    One input: B0, B1 of shape (nx,) and u (nt,); several: (nx, ni) and
    (ni, nt), which share the Markov rows and the block recursion.
    """
    u = np.asarray(u, dtype=float)
    U = u.reshape(-1, u.shape[-1])
    ni, nt = U.shape
    k, nx = C.shape[0], C.shape[1]
    Bm0, Bm1 = np.reshape(B0, (nx, ni)), np.reshape(B1, (nx, ni))
    s = max(1, int(round(math.sqrt(nt))))
    nb = -(-nt // s)
    up = np.zeros((ni, nb * s + 1))
    up[:, :nt] = U
    U0, U1 = up[:, :-1].reshape(ni, nb, s), up[:, 1:].reshape(ni, nb, s)
    # Phi^(s-1-l) B0, Phi^(s-1-l) B1: the inputs' effect at a block's end.
    Q = np.empty((s, 2 * ni, nx))
    Q[s - 1] = np.vstack([Bm0.T, Bm1.T])
    for l in range(s - 2, -1, -1):
        Q[l] = step.apply(Q[l + 1])
    U0t = U0.transpose(1, 0, 2).reshape(nb, ni * s)        # columns (input, l)
    U1t = U1.transpose(1, 0, 2).reshape(nb, ni * s)
    g = U0t @ Q[:, :ni].transpose(1, 0, 2).reshape(ni * s, nx) \
        + U1t @ Q[:, ni:].transpose(1, 0, 2).reshape(ni * s, nx)
    X = np.zeros((nb, nx))
    big = step.power(s)
    for b in range(nb - 1):
        X[b + 1] = big.apply(X[b]) + g[b]
    if s * k <= nt:
        Mc = np.empty((s, k, nx))
        Mc[0] = C
        for j in range(1, s):
            Mc[j] = step.rapply(Mc[j - 1])
        h0, h1 = Mc @ Bm0, Mc @ Bm1                             # s x k x ni
        Y = (X @ Mc.reshape(s * k, nx).T).reshape(nb, s, k)
        # Toeplitz: T[input, l, j] = h[j - 1 - l] for l < j.
        jj, ll = np.tril_indices(s, -1)
        T0, T1 = np.zeros((ni, s, s, k)), np.zeros((ni, s, s, k))
        T0[:, ll, jj] = h0[jj - 1 - ll].transpose(2, 0, 1)
        T1[:, ll, jj] = h1[jj - 1 - ll].transpose(2, 0, 1)
        Y += (U0t @ T0.reshape(ni * s, s * k)
              + U1t @ T1.reshape(ni * s, s * k)).reshape(nb, s, k)
        return Y.reshape(nb * s, k)[:nt].T
    states = np.empty((nb, s, nx))
    Z = X
    for j in range(s):
        states[:, j] = Z
        Z = step.apply(Z) + U0[:, :, j].T @ Bm0.T + U1[:, :, j].T @ Bm1.T
    return C @ states.reshape(nb * s, nx)[:nt].T


def decoupled_covariance(A_core: np.ndarray, b_core: np.ndarray, C_core: np.ndarray,
                         a: np.ndarray, c: np.ndarray, beta: np.ndarray,
                         Cq: np.ndarray, Cv: np.ndarray, intensity: float) -> np.ndarray:
    """Stationary covariance of y = C_core x + Cq q + Cv q' under one white noise.

    The loop in decoupled form: a dense core x' = A_core x + b_core w and
    independent 2x2 modes [q_i; q_i'] driven by beta_i w, all by the same
    white noise w of the given intensity (E[w(t) w(t')] = intensity
    delta(t - t')). The three parts are the core's Lyapunov equation,
    the batched Sylvester equations A_i X_i + X_i A_core^T + intensity
    beta_i b_core^T = 0 between the modes and the core (`companion_sylvester`)
    and the closed-form pairs of modes (`pair_quadratic`). For several
    independent inputs the covariances add.
    """
    k = C_core.shape[0]
    cov = np.zeros((k, k))
    nd = a.size
    if A_core.shape[0] and np.any(b_core):
        Xcc = sla.solve_continuous_lyapunov(A_core, -intensity * np.outer(b_core, b_core))
        cov += C_core @ Xcc @ C_core.T
        if nd and np.any(beta):
            R = -intensity * beta[:, :, None] * b_core[None, None, :]
            Xdc = companion_sylvester(a, c, A_core.T, R)
            cross = (Cq @ Xdc[:, 0, :] + Cv @ Xdc[:, 1, :]) @ C_core.T
            cov += cross + cross.T
    if nd and np.any(beta):
        cov += pair_quadratic(a, c, beta, intensity, Cq, Cv)
    return cov


def core_frequency(A: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(sI - A)^-1 b for every s (n_freq x n): batched solves, or eigenvectors."""
    n = A.shape[0]
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e6:   # the usual case: distinct closed-loop poles
        coef = np.linalg.solve(V, b.astype(complex))
        return (coef[None, :] / (s[:, None] - lam[None, :])) @ V.T
    if n <= 64:                    # near-defective: batched solves
        M = s[:, None, None] * np.eye(n) - A
        return np.linalg.solve(M, np.broadcast_to(b, (s.size, n))[..., None])[..., 0]
    out = np.empty((s.size, n), dtype=complex)
    for k, sk in enumerate(s):  # a defective core: one solve per frequency
        out[k] = np.linalg.solve(sk * np.eye(n) - A, b)
    return out


def delay_grid(h: float, delay: float, substeps: int | None) -> tuple:
    """(p, hi, N, f): the internal grid of the method of steps for a delay (s).

    p internal steps per record step h (default the fewest with hi = h / p
    at most the delay), and the delay as N whole internal steps plus the
    fraction f (0 <= f < 1) of one, where each step is split.

    Raises
    ------
    ValueError
        If `substeps` is not a positive integer or leaves the internal step
        longer than the delay.
    """
    if substeps is not None and (isinstance(substeps, (bool, np.bool_))
                                 or not isinstance(substeps, (int, np.integer))
                                 or substeps < 1):
        raise ValueError(f"substeps must be a positive integer (internal steps per "
                         f"record step), got {substeps!r}")
    p = max(1, math.ceil(h / delay - 1e-12)) if substeps is None else int(substeps)
    if h / p > delay * (1 + 1e-12):
        raise ValueError(f"substeps must make the step at most the delay: "
                         f"{h} / {p} s > {delay} s")
    hi = h / p
    N = int(math.floor(delay / hi + 1e-9))
    f = delay / hi - N
    return p, hi, N, (0.0 if f < 1e-9 else f)


def internal_inputs(W: np.ndarray, p: int) -> np.ndarray:
    """Inputs (runs, nw, nt) on the record's grid -> (nti, nw, runs) on the
    internal grid of p steps per record step (linear between samples: exact)."""
    runs, nw, nt = W.shape
    if p == 1:
        return np.ascontiguousarray(W.transpose(2, 1, 0))
    a, b = W[:, :, :-1], W[:, :, 1:]
    th = np.arange(p) / p
    Wi = a[..., None] + (b - a)[..., None] * th                 # (runs, nw, nt-1, p)
    Wi = np.concatenate([Wi.reshape(runs, nw, (nt - 1) * p), W[:, :, -1:]], axis=2)
    return np.ascontiguousarray(Wi.transpose(2, 1, 0))


def method_of_steps(advance, command, Wi: np.ndarray, N: int, f: float, limits, m: int,
                    p: int, record) -> np.ndarray:
    """The node logic of the delay differential equation's method of steps.

    The signal entering the actuators is s(t) = clip(u_cmd)(t - delay), the
    commands linear between the internal nodes (the delay is N internal
    steps and the fraction f of one). Over internal step k-1 -> k, s is
    then linear on [k-1, k-1+f] and on [k-1+f, k] and known (N >= 1), so
    the integrator advances each part exactly, and the command at node k
    follows from the state there. Every array carries a last axis of runs.

    Parameters
    ----------
    advance : callable
        ``advance(part, s0, w0, s1, w1)`` advances the integrator's state
        over part 0 (length f hi) or 1 ((1 - f) hi) of a step with s and w
        linear from (s0, w0) to (s1, w1).
    command : callable
        ``command(k, s, w)`` -> (m, runs): u_cmd at node k (the state there,
        s and w its applied signal and inputs).
    Wi : (nti, nw, runs) ndarray
        The inputs at the internal nodes (`internal_inputs`).
    N, f
        From `delay_grid`.
    limits : (m,) ndarray or None
        Force limits (N) of the clipping, None for none.
    m : int
        Number of command channels.
    p : int
        Internal steps per record step.
    record : callable
        ``record(j, s)`` at record sample j (node j p), s the applied signal.

    Returns
    -------
    (nti, m, runs) ndarray
        The commands u_cmd at the internal nodes.
    """
    nti, _, runs = Wi.shape
    zero = np.zeros((m, runs))
    ucmd = np.zeros((nti, m, runs))
    clipped = np.zeros((nti, m, runs))
    lim = None if limits is None else np.asarray(limits, dtype=float)[:, None]

    def s_at(k_float):
        """clip(u_cmd) at internal time index k_float, linear between nodes."""
        if k_float < -1e-12:
            return zero
        k0 = int(math.floor(k_float + 1e-12))
        th = k_float - k0
        if th < 1e-12:
            return clipped[k0]
        return (1 - th) * clipped[k0] + th * clipped[k0 + 1]

    for k in range(nti):
        if k > 0:
            # step [k-1, k]: s(t) = clip(u_cmd)(t - delay), kink at (k-1) + f
            sa = s_at(k - 1 - N - f)
            wa = Wi[k - 1]
            if f > 0:
                # at (k-1) + f the delayed time is the node k-1-N
                sm = clipped[k - N - 1] if k - N - 1 >= 0 else zero
                wm = wa + f * (Wi[k] - wa)
                advance(0, sa, wa, sm, wm)
                sa, wa = sm, wm
            s0 = s_at(k - N - f)
            advance(1, sa, wa, s0, Wi[k])
        else:
            s0 = zero
        ucmd[k] = command(k, s0, Wi[k])
        clipped[k] = ucmd[k] if lim is None else np.clip(ucmd[k], -lim, lim)
        if k % p == 0:
            record(k // p, s0)
    return ucmd
