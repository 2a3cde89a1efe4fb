"""Batched time responses: many excitations of one loop advanced together.

A study runs one loop under hundreds of ground motions (or noise
realisations). `batch_time_response` gives the responses of a batch of
inputs at once: the loop's own ``batch_response`` method where it has one
(the linear loops of this package, and the saturated ones, which share one
fixed-step scheme with `simulate`), else one ``loop.time_response`` per run
(correct, slow). Run r of a batch equals ``loop.time_response(t,
inputs[r])`` to round-off (1e-10 of the peak).

The linear loops are advanced by `propagate_batch`, `kernels.propagate`
generalised to a leading axis of runs: the exact first-order-hold
recursion x[j+1] = Phi x[j] + B0 u[j] + B1 u[j+1] of `control.forced_response`,
regrouped into blocks of s samples so that Python iterates about nt / s +
s times for the whole batch, and every other operation is one matrix
product over all runs.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from .kernels import CompanionStep, DenseStep, foh

__all__ = ["BatchResponse", "batch_time_response", "propagate_batch",
           "BatchStatistics", "batch_statistics", "propagate_batch_statistics",
           "statespace_batch_statistics", "modal_batch_statistics",
           "statistics_in_output_chunks",
           "statespace_batch", "modal_batch", "estimator_batch", "check_batch",
           "fallback_batch", "uniform_step"]


@dataclass(frozen=True)
class BatchResponse:
    """The responses of one loop to a batch of inputs (contract 1 of issue 14).

    Attributes
    ----------
    time : (nt,) ndarray
        Times (s).
    outputs : (runs, noutputs, nt) ndarray
        Output r, k at the times (SI units of each output).
    output_labels : tuple of str
        Names of the outputs, in the order of axis 1.
    time_saturated : (runs, m) ndarray or None
        Time (s) each actuator's command exceeded its force limit in each
        run (saturated loops); None for a linear loop.
    """

    time: np.ndarray
    outputs: np.ndarray
    output_labels: tuple
    time_saturated: np.ndarray | None = None


def check_batch(loop, t, inputs) -> tuple[np.ndarray, np.ndarray]:
    """`t` as a (nt,) float array and `inputs` as (runs, ninputs, nt).

    Raises
    ------
    ValueError
        If `t` is not 1-D, or `inputs` does not have one row per input of
        the loop and one column per time.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t must be a 1-D array of at least two times (s), got "
                         f"shape {t.shape}")
    U = np.asarray(inputs, dtype=float)
    ni = len(loop.input_labels)
    if U.ndim == 2 and ni == 1:
        U = U[:, None, :]
    if U.ndim != 3 or U.shape[1:] != (ni, t.size):
        raise ValueError(f"inputs must have shape (runs, {ni}, {t.size}): one "
                         f"(ninputs, nt) array per run, inputs "
                         f"{list(loop.input_labels)}, got {U.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(U))):
        raise ValueError("t and inputs must be finite")
    return t, U


def batch_time_response(loop, t, inputs, outputs=None) -> BatchResponse:
    """The responses of `loop` to a batch of inputs on one time grid.

    Parameters
    ----------
    loop : ClosedLoop
        A loop of `closed_loop` (or any object of the loop interface).
    t : (nt,) array_like
        Uniform times (s).
    inputs : (runs, ninputs, nt) array_like
        One input array per run, rows in the loop's input order (``ag``
        first, then ``noise[k]``); (runs, nt) for a loop with one input.
    outputs : str or sequence of str, optional
        Output names or prefixes (default the loop's outputs).

    Returns
    -------
    BatchResponse
        Run r equals ``loop.time_response(t, inputs[r], outputs)`` to
        round-off.

    Raises
    ------
    ValueError
        If `inputs` does not match `t` and the loop's inputs.

    See Also
    --------
    simulate : one run, with its statistics.
    study : many runs over designs, motions and structure samples.

    Examples
    --------
    >>> import numpy as np, modalctl
    >>> b = modalctl.examples.six_story()
    >>> cl = modalctl.closed_loop(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1))
    >>> t = np.arange(0, 2, 0.01)
    >>> ag = np.random.default_rng(0).standard_normal((3, 1, t.size))
    >>> r = modalctl.batch_time_response(cl, t, ag, outputs=["z[5]", "u"])
    >>> r.outputs.shape, r.output_labels[:2]
    ((3, 7, 200), ('z[5]', 'u[0]'))
    """
    own = getattr(loop, "batch_response", None)
    if callable(own):
        return own(t, inputs, outputs)
    return fallback_batch(loop, t, inputs, outputs)


@dataclass(frozen=True)
class BatchStatistics:
    """The peak and mean square over time of every output of a batch.

    Attributes
    ----------
    output_labels : tuple of str
        Names of the outputs, in the order of axis 1.
    peak : (runs, noutputs) ndarray
        max over time of |y_rk(t)| (SI units of each output).
    mean_square : (runs, noutputs) ndarray
        Mean over the samples of y_rk(t)^2.
    time_saturated : (runs, m) ndarray or None
        As `BatchResponse.time_saturated`.
    """

    output_labels: tuple
    peak: np.ndarray
    mean_square: np.ndarray
    time_saturated: np.ndarray | None = None


def batch_statistics(loop, t, inputs, outputs=None, *,
                     chunk_bytes: int = 2 ** 23) -> BatchStatistics:
    """The peak and mean square of every output of `batch_time_response`.

    What a study needs of each run, without the (runs, noutputs, nt)
    outputs: a linear continuous-time `StateSpaceLoop` reduces its outputs
    a few runs at a time while they are in cache
    (`statespace_batch_statistics`); a linear state-feedback
    `ModalClosedLoop` advances its modal coordinates once and reduces any
    number of outputs in chunks (`modal_batch_statistics`); any other loop
    reduces the outputs of `batch_time_response`. Either way the values are
    those of the outputs of `batch_time_response` to round-off.

    Parameters
    ----------
    loop, t, inputs, outputs
        As `batch_time_response`.
    chunk_bytes : int, optional
        Bytes of the outputs of `batch_time_response` formed at once for a
        loop without the reduced kernel (the runs are simulated in chunks).

    Returns
    -------
    BatchStatistics

    Raises
    ------
    ValueError
        If `inputs` does not match `t` and the loop's inputs.

    Examples
    --------
    >>> import numpy as np, modalctl
    >>> from modalctl.loop.batched import batch_statistics
    >>> b = modalctl.examples.six_story()
    >>> cl = modalctl.closed_loop(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1))
    >>> t = np.arange(0, 2, 0.01)
    >>> ag = np.random.default_rng(0).standard_normal((3, 1, t.size))
    >>> s = batch_statistics(cl, t, ag, outputs=["z[5]", "u"])
    >>> s.peak.shape, s.output_labels[0]
    ((3, 7), 'z[5]')
    """
    # interface imports this module (StateSpaceLoop.batch_response): a loop
    # of that class means its module is loaded, so look it up, not import it
    iface = sys.modules.get(__name__.rpartition(".")[0] + ".interface")
    StateSpaceLoop = getattr(iface, "StateSpaceLoop", None)
    cls = type(loop)
    if StateSpaceLoop is not None and isinstance(loop, StateSpaceLoop) \
            and getattr(cls, "batch_response", None) is StateSpaceLoop.batch_response \
            and cls.time_response is StateSpaceLoop.time_response and loop.isctime():
        t, U = check_batch(loop, t, inputs)
        ss = loop.to_statespace(outputs)
        peak, mean_square = statespace_batch_statistics(ss.A, ss.B, ss.C, ss.D, t, U)
        return BatchStatistics(tuple(ss.output_labels), peak, mean_square)
    if statistics_in_output_chunks(loop):
        return modal_batch_statistics(loop, t, inputs, outputs)
    t, U = check_batch(loop, t, inputs)
    runs = U.shape[0]
    nout = len(getattr(loop, "output_labels", None) or ()) or 1
    step = max(1, int(chunk_bytes) // (8 * t.size * nout))
    parts = []
    for lo in range(0, runs, step) if runs else [0]:
        r = batch_time_response(loop, t, U[lo:lo + step], outputs)
        Y = np.ascontiguousarray(r.outputs)
        # + 0.0: a signal identically zero has the peak 0.0, not -0.0
        peak = np.maximum(np.max(Y, axis=2), -np.min(Y, axis=2)) + 0.0 if Y.size \
            else np.zeros(Y.shape[:2])
        mean_square = np.einsum("rkt,rkt->rk", Y, Y) / Y.shape[2]
        parts.append((peak, mean_square, r.time_saturated))
    saturated = None if parts[0][2] is None else np.concatenate([p[2] for p in parts])
    return BatchStatistics(tuple(r.output_labels), np.concatenate([p[0] for p in parts]),
                           np.concatenate([p[1] for p in parts]), saturated)


def statistics_in_output_chunks(loop) -> bool:
    """Whether `batch_statistics` reduces any number of outputs of `loop` in chunks.

    True for a linear `ModalClosedLoop` (state feedback or none): its modal
    states are advanced once for the batch and every output is a row on
    them (`modal_batch_statistics`), so the memory does not grow with the
    outputs asked for and a caller need not simulate them in groups.
    """
    module = sys.modules.get(__name__.rpartition(".")[0] + ".modal_closed_loop")
    ModalClosedLoop = getattr(module, "ModalClosedLoop", None)
    cls = type(loop)
    return ModalClosedLoop is not None and isinstance(loop, ModalClosedLoop) \
        and cls.batch_response is ModalClosedLoop.batch_response \
        and cls.time_response is ModalClosedLoop.time_response


def fallback_batch(loop, t, inputs, outputs=None) -> BatchResponse:
    """One ``loop.time_response`` per run, stacked (any loop)."""
    t, U = check_batch(loop, t, inputs)
    runs = U.shape[0]
    labels = tuple(loop.resolve_outputs(outputs)) if hasattr(loop, "resolve_outputs") \
        else None
    Y, saturated = None, None
    for r in range(runs):
        u = U[r, 0] if U.shape[1] == 1 else U[r]
        resp = loop.time_response(t, u, outputs)
        y = np.asarray(resp.y, dtype=float).reshape(len(resp.output_labels), t.size)
        if Y is None:
            Y = np.empty((runs,) + y.shape)
            labels = tuple(resp.output_labels)
        Y[r] = y
        ts = getattr(resp, "time_saturated", None)
        if ts is not None:
            if saturated is None:
                saturated = np.zeros((runs, np.size(ts)))
            saturated[r] = ts
    if Y is None:
        Y = np.zeros((0, len(labels or ()), t.size))
    return BatchResponse(t, Y, tuple(labels or ()), saturated)


def uniform_step(t: np.ndarray) -> float:
    """The step of a uniform grid (s), as the modal loops check it.

    Raises
    ------
    ValueError
        If `t` is not increasing and equally spaced.
    """
    steps = np.diff(t)
    dt = float(steps.mean())
    if dt <= 0 or np.max(np.abs(steps - dt)) > 1e-9 * max(abs(dt), abs(t).max()):
        raise ValueError("t must be increasing and equally spaced (the exact "
                         "discretisation holds the inputs linear between samples)")
    return dt


def _block_size(nt: int, nx: int, k: int, ni: int) -> int:
    """Samples per block: few Python iterations, small Toeplitz products."""
    root = max(1, int(round(np.sqrt(nt))))
    return max(1, min(root, 16))


def _operators(step, B0, B1, C, D, s: int):
    """The block operators of `propagate_batch` for blocks of `s` samples.

    Returns Q0, Q1 (ni s, nx): the inputs' effect at a block's end; the
    step Phi^s; T (ni s, s k): the Toeplitz matrix of the Markov
    parameters (with D on its diagonal); Mr (nx, s k): the Markov rows.
    """
    k, nx = C.shape
    ni = B0.shape[1]
    # Phi^(s-1-l) B: the inputs' effect at a block's end
    Q = np.empty((s, 2 * ni, nx))
    Q[s - 1] = np.vstack([B0.T, B1.T])
    for l in range(s - 2, -1, -1):
        Q[l] = step.apply(Q[l + 1])
    Q0 = Q[:, :ni].transpose(1, 0, 2).reshape(ni * s, nx)
    Q1 = Q[:, ni:].transpose(1, 0, 2).reshape(ni * s, nx)
    big = step.power(s)
    Mc = np.empty((s, k, nx))
    Mc[0] = C
    for j in range(1, s):
        Mc[j] = step.rapply(Mc[j - 1])
    h0, h1 = Mc @ B0, Mc @ B1                                # s x k x ni
    T = np.zeros((ni, s, s, k))                              # (input, m, j, output)
    jj, mm = np.tril_indices(s, -1)                          # m < j
    T[:, mm, jj] = h0[jj - 1 - mm].transpose(2, 0, 1)
    jj, mm = np.tril_indices(s, 0)                           # 1 <= m <= j
    keep = mm >= 1
    jj, mm = jj[keep], mm[keep]
    T[:, mm, jj] += h1[jj - mm].transpose(2, 0, 1)
    if D is not None:
        diag = np.arange(s)
        T[:, diag, diag] += np.reshape(D, (k, ni)).T[:, None, :]
    T = T.reshape(ni * s, s * k)
    Mr = np.ascontiguousarray(Mc.reshape(s * k, nx).T)
    return Q0, Q1, big, T, Mr


def _block_states(U, nb: int, s: int, Q0, Q1, big, nx: int) -> np.ndarray:
    """The states at the block starts, (runs, nb, nx) (a view)."""
    runs = U.shape[0]
    chunk = max(1, min(runs, int(_CHUNK_BYTES // (8 * U.shape[2] * (nx + 2 * U.shape[1])))))
    G = np.empty((nb, runs, nx))
    # u[bs + l + 1] is u[bs + l'] of the same block for l' = l + 1 < s, so
    # one product with Q0[l] + Q1[l - 1] and the block's next sample
    # u[(b + 1) s] through Q1[s - 1] = B1^T
    ni = U.shape[1]
    Qa = Q0.reshape(ni, s, nx).copy()
    Qa[:, 1:] += Q1.reshape(ni, s, nx)[:, :-1]
    Qa = Qa.reshape(ni * s, nx)
    B1T = Q1.reshape(ni, s, nx)[:, s - 1]
    for lo in range(0, runs, chunk):
        hi = min(runs, lo + chunk)
        U0, _ = _block_inputs(U[lo:hi], nb, s, both=False)
        nxt = np.zeros((hi - lo, nb, ni))
        nxt[:, :-1] = U0.reshape(hi - lo, nb, ni, s)[:, 1:, :, 0]
        g = U0 @ Qa
        g += nxt.reshape(-1, ni) @ B1T
        G[:, lo:hi] = g.reshape(hi - lo, nb, nx).transpose(1, 0, 2)
    X = np.zeros((nb, runs, nx))
    for b in range(nb - 1):
        X[b + 1] = big.apply(X[b])
        X[b + 1] += G[b]
    return X.transpose(1, 0, 2)


def _state_operators(Q0, Q1, big, nb: int, ni: int, s: int):
    """What `_block_columns` uses for every group of runs (formed once per call).

    Returns QB (nx, ni s + ni): a block's own samples' effect at its end
    (Q0[l] + Q1[l - 1], since u[bs + l + 1] is the block's sample l + 1 for
    l + 1 < s) beside the next block's first sample's (Q1[s - 1] = B1^T);
    Phi = Phi^s (nx, nx); m, the blocks per group of the two-level
    recursion, and Phi^(s m).
    """
    nx = Q0.shape[1]
    Qa = Q0.reshape(ni, s, nx).copy()
    Qa[:, 1:] += Q1.reshape(ni, s, nx)[:, :-1]
    B1T = Q1.reshape(ni, s, nx)[:, s - 1]
    QB = np.ascontiguousarray(np.hstack([Qa.reshape(ni * s, nx).T, B1T.T]))
    Phi = np.ascontiguousarray(big.apply(np.eye(nx)).T)      # Phi^s
    m = max(1, int(round(np.sqrt(nb))))
    return QB, Phi, m, np.linalg.matrix_power(Phi, m)


def _block_columns(U: np.ndarray, nb: int, s: int, operators) -> np.ndarray:
    """[x_b; u_b] of every run and block: (nx + ni s, runs, L), L >= nb.

    Rows: the state at the start of block b, then the block's inputs
    u[bs + l] in (input, l) order; columns (run, block). Blocks nb, ..., L
    - 1 (whole groups of the recursion) are to be ignored. `operators` from
    `_state_operators`; U (runs, ni, nt).
    """
    runs, ni, nt = U.shape
    QB, Phi, m, Phi_m = operators
    nx = Phi.shape[0]
    # Two levels, so that Python iterates about 3 sqrt(nb) times, not nb:
    # groups of m blocks (block b = c m + i); the groups' input effects by
    # Horner's rule (all groups at once), the group starts by the recursion
    # with Phi^(s m), then the block starts inside every group at once.
    # The recursion's columns are (run, group), so that its results reach
    # the (run, block) columns by one transpose of (m, ...) to (..., m).
    nc = -(-nb // m)
    L = nc * m
    XU = np.empty((nx + ni * s, runs, L))
    u = np.zeros((runs, ni, L * s + 1))        # zeros past nt (and u[L s] for B1)
    u[:, :, :nt] = U
    XU[nx:].reshape(ni, s, runs, L)[...] = \
        u[:, :, :L * s].reshape(runs, ni, L, s).transpose(1, 3, 0, 2)
    # the inputs again in the recursion's columns (i, run, c), with the next
    # block's first sample u[(b + 1) s]: every block's input effect in one product
    V = np.empty((ni * s + ni, m, runs, nc))
    V[:ni * s].reshape(ni * s, m, runs, nc)[...] = \
        XU[nx:].reshape(ni * s, runs, nc, m).transpose(0, 3, 1, 2)
    V[ni * s:] = u[:, :, s::s].reshape(runs, ni, nc, m).transpose(1, 3, 0, 2)
    G = (QB @ V.reshape(ni * s + ni, m * runs * nc)).reshape(nx, m, runs * nc)
    acc, tmp = np.zeros((nx, runs * nc)), np.empty((nx, runs * nc))
    for i in range(m):
        np.matmul(Phi, acc, out=tmp)
        np.add(tmp, G[:, i], out=acc)
    acc = np.ascontiguousarray(acc.reshape(nx, runs, nc).transpose(2, 0, 1))
    starts = np.zeros((nc, nx, runs))
    for c in range(nc - 1):
        np.matmul(Phi_m, starts[c], out=starts[c + 1])
        starts[c + 1] += acc[c]
    X = np.empty((m, nx, runs * nc))
    X[0].reshape(nx, runs, nc)[...] = starts.transpose(1, 2, 0)
    for i in range(m - 1):
        np.matmul(Phi, X[i], out=X[i + 1])
        X[i + 1] += G[:, i]
    XU[:nx].reshape(nx, runs, nc, m)[...] = X.reshape(m, nx, runs, nc).transpose(1, 2, 3, 0)
    return XU


def _empty_case(U, k, ni, D):
    runs, _, nt = U.shape
    out = np.zeros((runs, k, nt))
    if D is not None and k:
        out += np.matmul(np.reshape(D, (k, ni)), U)
    return out


def propagate_batch(step, B0: np.ndarray, B1: np.ndarray, C: np.ndarray,
                    U: np.ndarray, block: int | None = None,
                    D: np.ndarray | None = None) -> np.ndarray:
    """y_r = C x_r + D u_r (runs, k, nt) for x[j+1] = Phi x[j] + B0 u[j] + B1 u[j+1].

    `kernels.propagate` for a batch: every run r starts from rest and is
    driven by its inputs U[r] (ni, nt); the runs share the step, the Markov
    rows and the block recursion, so Python iterates per block, never per
    run. With blocks of s samples the state at block starts follows
    X_{b+1} = Phi^s X_b + G_b (one product for all runs and blocks), and
    inside a block y[bs + j] = C Phi^j X_b + sum_m T[m, j] u[bs + m], with
    the one Toeplitz matrix T[m, j] = h0[j-1-m] (m < j) + h1[j-m] (1 <= m
    <= j) of the Markov parameters h_i[l] = C Phi^l B_i.

    Parameters
    ----------
    step : DenseStep or CompanionStep
        x -> Phi x.
    B0, B1 : (nx, ni) ndarray
    C : (k, nx) ndarray
    U : (runs, ni, nt) ndarray
    block : int, optional
        Samples per block (default from the sizes).
    D : (k, ni) ndarray, optional
        Feed-through (on the Toeplitz diagonal: no extra pass over y).

    Returns
    -------
    (runs, k, nt) ndarray
    """
    runs, ni, nt = U.shape
    k, nx = C.shape
    B0, B1 = np.reshape(B0, (nx, ni)), np.reshape(B1, (nx, ni))
    if runs == 0 or k == 0 or nx == 0:
        return _empty_case(U, k, ni, D)
    s = block or _block_size(nt, nx, k, ni)
    nb = -(-nt // s)
    Q0, Q1, big, T, Mr = _operators(step, B0, B1, C, D, s)
    X = _block_states(U, nb, s, Q0, Q1, big, nx)
    out = np.empty((runs, nb * s, k))          # the blocks' layout (run, time, output)
    # Runs in chunks whose temporaries stay in cache (a 1000-run batch at
    # once is several times slower: its arrays are only touched once).
    chunk = max(1, min(runs, int(_CHUNK_BYTES // (8 * nt * (k + nx + 2 * ni)))))
    for lo in range(0, runs, chunk):
        hi = min(runs, lo + chunk)
        r = hi - lo
        U0, _ = _block_inputs(U[lo:hi], nb, s, both=False)
        Y = out[lo:hi].reshape(r * nb, s * k)                 # a view of out
        np.matmul(X[lo:hi].reshape(r * nb, nx), Mr, out=Y)
        Y += U0 @ T
    # (runs, k, nt) contiguous: reductions over time then run on the last axis
    return np.ascontiguousarray(out[:, :nt].transpose(0, 2, 1))


def propagate_batch_statistics(step, B0: np.ndarray, B1: np.ndarray, C: np.ndarray,
                               U: np.ndarray, block: int | None = None,
                               D: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The peak and mean square over time of every output of `propagate_batch`.

    The same recursion and block operators as `propagate_batch`, but the
    outputs are reduced a few runs at a time, while they are in cache, and
    never stored for the whole batch. An output whose row of [C D] is zero
    or a multiple of an earlier output's (`_output_sources`: a loop's
    forces u = -K x of one controlled mode, the uncontrolled structure's
    forces) is not simulated: its peak and mean square are the source's,
    scaled.

    Run r's values depend on U[r] alone, bit for bit, not on the other runs
    or their number: the runs are always columns of the matrix products,
    never fewer than two (a group of an odd number of runs gets a run of
    zeros), and the BLAS products of two or more columns (OpenBLAS here;
    tests/test_batched.py checks it) do not depend on the columns beside
    them (a one-column product is a matrix-vector product, summed in
    another order; the rows of a product do depend on their number).

    Returns
    -------
    peak, mean_square : (runs, k) ndarray
        max_t |y_rk(t)| and mean_t y_rk(t)^2.
    """
    runs, ni, nt = U.shape
    k, nx = C.shape
    B0, B1 = np.reshape(B0, (nx, ni)), np.reshape(B1, (nx, ni))
    if runs == 0 or k == 0 or nx == 0:
        Y = _empty_case(U, k, ni, D)
        return _reduce(Y.transpose(0, 2, 1))
    keep, source, factor = _output_sources(C, D)
    if keep.size < k:
        if keep.size == 0:
            return np.zeros((runs, k)), np.zeros((runs, k))
        peak, mean_square = propagate_batch_statistics(
            step, B0, B1, C[keep], U, block, None if D is None else np.reshape(D, (k, ni))[keep])
        # + 0.0: a zero factor gives the peak 0.0, not -0.0
        return (peak[:, source] * np.abs(factor) + 0.0,
                mean_square[:, source] * (factor * factor))
    s = block or _stat_block_size(nt, nx, k, ni)
    nb = -(-nt // s)
    Q0, Q1, big, T, Mr = _operators(step, B0, B1, C, D, s)
    operators = _state_operators(Q0, Q1, big, nb, ni, s)
    # Outputs laid out (j, output, run, block): time split into the block
    # (the contiguous axis) and the sample in the block, so that the
    # reductions run along the contiguous axis (along a short output axis
    # numpy's reductions are about ten times slower).
    # One product [C Phi^j | T] [x_b; u_b] per chunk: no second pass over y
    W = np.ascontiguousarray(np.hstack([Mr.T, T.T]))        # s k x (nx + ni s)
    tail = nt - (nb - 1) * s                                 # samples of the last block
    peak, mean_square = np.empty((k, runs)), np.empty((k, runs))
    # even chunks and groups: no one-column product (see above)
    chunk = int(_STAT_CHUNK_BYTES // (8 * nb * s * (k + ni)))
    chunk = max(2, chunk - chunk % 2)
    L = -(-nb // operators[2]) * operators[2]               # blocks of `_block_columns`
    buf = np.empty((s * k, chunk * L))
    # Groups of runs whose block states stay in cache too
    group = max(chunk, _STAT_GROUP_RUNS)
    for glo in range(0, runs, group):
        ghi = min(runs, glo + group)
        g = ghi - glo
        Ug = U[glo:ghi]
        if g % 2:
            Ug = np.concatenate([Ug, np.zeros((1, ni, nt))])
            g += 1
        XU = _block_columns(Ug, nb, s, operators)             # depth x runs x L
        depth = XU.shape[0]
        for lo in range(0, g, chunk):
            hi = min(g, lo + chunk)
            r = hi - lo
            Y = buf[:, :r * L]
            np.matmul(W, XU[:, lo:hi].reshape(depth, r * L), out=Y)
            Y4 = Y.reshape(s, k, r, L)
            last = Y4[:tail, :, :, nb - 1]                        # the padded block
            top, bottom = np.max(last, axis=0), np.min(last, axis=0)
            square = np.einsum("jkr,jkr->kr", last, last)
            if nb > 1:
                full = Y4[:, :, :, :nb - 1]
                np.maximum(top, np.max(full, axis=3).max(axis=0), out=top)
                np.minimum(bottom, np.min(full, axis=3).min(axis=0), out=bottom)
                square += np.einsum("jkrb,jkrb->kr", full, full)
            hi = min(hi, ghi - glo)                              # not the run of zeros
            peak[:, glo + lo:glo + hi] = np.maximum(top, -bottom)[:, :hi - lo]
            mean_square[:, glo + lo:glo + hi] = square[:, :hi - lo]
    # + 0.0: a signal identically zero has the peak 0.0, not -0.0
    return peak.T + 0.0, mean_square.T / nt


#: Relative difference, entry by entry, below which an output row of [C D]
#: counts as a multiple of another (`_output_sources`): a few ulps of the
#: products that form a gain K = b g^T, far below the 1e-10 to which the
#: kernels agree with `simulate`.
_SAME_ROW_RTOL = 64 * np.finfo(float).eps
#: Largest k^2 (nx + ni) for which `_output_sources` compares the rows.
_SAME_ROW_WORK = 2 ** 22


def _output_sources(C: np.ndarray, D: np.ndarray | None):
    """The output rows to simulate, and every output as a multiple of one.

    Row i of R = [C D] is zero (its output is 0) or, entry by entry to
    `_SAME_ROW_RTOL`, ``factor[i]`` times the row ``keep[source[i]]``
    (itself for a kept row, factor 1). Rows are compared only for k^2 (nx +
    ni) up to `_SAME_ROW_WORK` (else every nonzero row is kept).

    Returns
    -------
    keep : (nk,) int ndarray
        The rows simulated, in order.
    source : (k,) int ndarray
        Index into `keep` of each output's source (0 for a zero row).
    factor : (k,) ndarray
        y_i = factor[i] y_keep[source[i]] (0.0 for a zero row).
    """
    k = C.shape[0]
    R = C if D is None else np.hstack([C, np.reshape(D, (k, -1))])
    source, factor = np.zeros(k, dtype=np.intp), np.ones(k)
    keep: list = []
    if k * k * R.shape[1] > _SAME_ROW_WORK:
        nonzero = np.flatnonzero(np.any(R != 0, axis=1))
        source[nonzero] = np.arange(nonzero.size)
        factor[np.all(R == 0, axis=1)] = 0.0
        return nonzero, source, factor
    for i in range(k):
        row = R[i]
        p = int(np.argmax(np.abs(row)))
        if row[p] == 0:                                  # a zero row
            factor[i] = 0.0
            continue
        if keep:
            kept = R[keep]
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                c = row[p] / kept[:, p]             # inf or NaN: not a multiple
                same = np.isfinite(c) & np.all(
                    np.abs(row - c[:, None] * kept) <= _SAME_ROW_RTOL * np.abs(row), axis=1)
            if np.any(same):
                j = int(np.argmax(same))
                source[i], factor[i] = j, c[j]
                continue
        source[i] = len(keep)
        keep.append(i)
    return np.asarray(keep, dtype=np.intp), source, factor


def _reduce(Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """max |y| and mean y^2 over axis 1 of (runs, nt, k)."""
    # + 0.0: a signal identically zero has the peak 0.0, not -0.0
    peak = np.maximum(np.max(Y, axis=1), -np.min(Y, axis=1)) + 0.0
    return peak, np.einsum("rtk,rtk->rk", Y, Y) / Y.shape[1]


def _block_inputs(U: np.ndarray, nb: int, s: int, both: bool):
    """Rows (run, block), columns (input, l): u[bs + l] (and u[bs + l + 1])."""
    r, ni, nt = U.shape
    up = np.zeros((r, ni, nb * s + 1))
    up[:, :, :nt] = U
    U0 = up[:, :, :-1].reshape(r, ni, nb, s).transpose(0, 2, 1, 3).reshape(r * nb, ni * s)
    if not both:
        return U0, None
    U1 = up[:, :, 1:].reshape(r, ni, nb, s).transpose(0, 2, 1, 3).reshape(r * nb, ni * s)
    return U0, U1


#: Bytes of the per-chunk arrays of `propagate_batch` (about the L2/L3 cache).
_CHUNK_BYTES = 2 ** 22
#: Bytes of the outputs of one chunk of `propagate_batch_statistics` (in L2).
_STAT_CHUNK_BYTES = 2 ** 20
_STAT_BLOCK = 8
#: Runs whose block states `propagate_batch_statistics` forms at once.
_STAT_GROUP_RUNS = 16


def _stat_block_size(nt: int, nx: int, k: int, ni: int) -> int:
    return max(1, min(_STAT_BLOCK, nt))


def statespace_batch(A, B, C, D, t, U) -> np.ndarray:
    """Outputs (runs, k, nt) of x' = A x + B u, y = C x + D u from rest.

    The first-order hold of `control.forced_response` (one augmented
    exponential, `kernels.foh`), advanced for every run by `propagate_batch`.
    """
    A, B, C, D = (np.asarray(x, dtype=float) for x in (A, B, C, D))
    dt = uniform_step(t)
    Ad, B0, B1 = foh(A, B, dt) if A.shape[0] else (A, B, B)
    return propagate_batch(DenseStep(Ad), B0, B1, C, U, D=D if np.any(D) else None)


def statespace_batch_statistics(A, B, C, D, t, U) -> tuple[np.ndarray, np.ndarray]:
    """`statespace_batch`'s outputs reduced: (peak, mean_square), each (runs, k)."""
    A, B, C, D = (np.asarray(x, dtype=float) for x in (A, B, C, D))
    dt = uniform_step(t)
    Ad, B0, B1 = foh(A, B, dt) if A.shape[0] else (A, B, B)
    return propagate_batch_statistics(DenseStep(Ad), B0, B1, C, U,
                                      D=D if np.any(D) else None)


def modal_batch(loop, t, inputs, outputs=None) -> BatchResponse:
    """`ModalClosedLoop.forced_response` for a batch of ground motions.

    The same rows, decoupling and cached step discretisations as the loop's
    own `forced_response` (so the same numbers up to the regrouping of the
    recursion), advanced by `propagate_batch`.
    """
    t, U = check_batch(loop, t, inputs)
    dt = uniform_step(t)
    labels = tuple(loop.resolve_outputs(outputs))
    C_core, Cdq, Cdv, dg = loop._split_rows(labels)
    ag = U[:, :1]
    Y = dg[None, :, None] * ag
    Yd, beta = loop._decoupling
    if beta.shape[0]:
        Phi_d, G0, G1 = loop._steps(dt)["driven"]
        C_core = C_core + Cdq @ Yd[:, 0, :] + Cdv @ Yd[:, 1, :]
        Y += propagate_batch(CompanionStep(Phi_d), G0.T.reshape(-1), G1.T.reshape(-1),
                             np.hstack([Cdq, Cdv]), ag)
    if loop._parts["A_core"].shape[0]:
        Ad, B0, B1 = loop._steps(dt)["core"]
        Y += propagate_batch(DenseStep(Ad), B0, B1, C_core, ag)
    return BatchResponse(t, Y, labels)


def estimator_batch(loop, t, inputs, outputs=None) -> BatchResponse:
    """`ModalEstimatorLoop` (and `ModalImplementedLoop`) responses for a batch.

    Mirrors the loop's `_forced`: every input column (ground motion and
    sensor noise) through the core and the 2x2 blocks, for all runs at once.
    """
    t, U = check_batch(loop, t, inputs)
    dt = uniform_step(t)
    runs = U.shape[0]
    full = np.zeros((runs, len(loop.all_inputs), t.size))
    full[:, loop._input_columns()] = U
    labels = tuple(loop.resolve_outputs(outputs))
    C_core, Cbq, Cbv, dg, dn = loop._decoupled_rows(labels)
    Y = dg[None, :, None] * full[:, :1] + np.einsum("kp,rpt->rkt", dn, full[:, 1:])
    steps = loop._steps(dt)
    dec = loop._decoupling
    live = np.any(full, axis=(0, 2))
    core = live & np.any(dec["B"], axis=0)
    if "core" in steps and np.any(core):
        Ad, B0, B1 = steps["core"]
        Y += propagate_batch(DenseStep(Ad), B0[:, core], B1[:, core], C_core,
                             full[:, core])
    if "blocks" in steps:
        Phi_d, G0, G1, cols = steps["blocks"]
        on = live[cols]
        if np.any(on):
            B0 = G0[on].transpose(0, 2, 1).reshape(int(on.sum()), -1).T
            B1 = G1[on].transpose(0, 2, 1).reshape(int(on.sum()), -1).T
            Y += propagate_batch(CompanionStep(Phi_d), B0, B1, np.hstack([Cbq, Cbv]),
                                 full[:, cols[on]])
    return BatchResponse(t, Y, labels)


#: Bytes of the outputs (runs x samples x outputs) that `modal_batch_statistics`
#: forms at once: in L2/L3 while they are reduced.
_MODAL_CHUNK_BYTES = 2 ** 21


def _modal_coordinates(loop, dt: float, ag: np.ndarray) -> np.ndarray:
    """[q', q, v, a_g] of every run and sample, (runs, nt, 2N + R + 1).

    q (N) are the evaluation modes' coordinates, v (R) the modal control
    forces v = g1 T q + g2 T q' (u = -P v): every output of the loop is a
    row on them and a_g (`ModalClosedLoop._plant_rows`). The core's states
    and the 2x2 blocks' decoupled states w_i come from the same cached
    discretisations as `modal_batch` (the core by `propagate_batch` with C
    = I, the blocks by their elementwise recursion, `_companion_states`);
    q_i = w_i + Y_i x_core restores the coupling.
    """
    p = loop._parts
    N = loop.n_modes
    runs, _, nt = ag.shape
    core, drv = p["core_idx"], p["drv"]
    nc, nd = core.size, drv.size
    R = 0 if p["T"] is None else p["T"].shape[0]
    Z = np.zeros((runs, nt, 2 * N + R + 1))
    Z[:, :, -1] = ag[:, 0]
    Yd, beta = loop._decoupling
    xc = None
    if p["A_core"].shape[0]:
        Ad, B0, B1 = loop._steps(dt)["core"]
        xc = propagate_batch(DenseStep(Ad), B0, B1, np.eye(2 * nc), ag).transpose(0, 2, 1)
        Z[:, :, core] = xc[:, :, nc:]
        Z[:, :, N + core] = xc[:, :, :nc]
    if beta.shape[0]:
        w = _companion_states(*loop._steps(dt)["driven"], ag[:, 0])
        if xc is not None:
            w = w + xc @ np.vstack([Yd[:, 0, :], Yd[:, 1, :]]).T
        Z[:, :, drv] = w[:, :, nd:]
        Z[:, :, N + drv] = w[:, :, :nd]
    if R:
        T = p["T"]
        Z[:, :, 2 * N:2 * N + R] = (Z[:, :, N:2 * N] @ (T.T * p["g1"])
                                    + Z[:, :, :N] @ (T.T * p["g2"]))
    return Z


def _companion_states(Phi, G0, G1, u: np.ndarray) -> np.ndarray:
    """States [q-parts, v-parts] (runs, nt, 2 nd) of independent 2x2 modes from rest.

    w_i[j+1] = Phi_i w_i[j] + G0_i u[j] + G1_i u[j+1] for every mode and run
    at once, one step at a time: elementwise, O(runs nt nd), where the block
    recursion with C = I would multiply by a dense (2 nd)^2 Markov row.
    """
    runs, nt = u.shape
    nd = Phi.shape[0]
    W = np.zeros((runs, nt, 2 * nd))
    # the inputs' share of every step, for all steps at once
    F = u[:, :-1, None, None] * G0 + u[:, 1:, None, None] * G1   # runs, nt-1, nd, 2
    p00, p01, p10, p11 = Phi[:, 0, 0], Phi[:, 0, 1], Phi[:, 1, 0], Phi[:, 1, 1]
    q, v = np.zeros((runs, nd)), np.zeros((runs, nd))
    for j in range(nt - 1):
        q, v = p00 * q + p01 * v + F[:, j, :, 0], p10 * q + p11 * v + F[:, j, :, 1]
        W[:, j + 1, :nd], W[:, j + 1, nd:] = q, v
    return W


def modal_batch_statistics(loop, t, inputs, outputs=None) -> BatchStatistics:
    """`batch_statistics` of a linear `ModalClosedLoop`, any number of outputs.

    The modal coordinates [q', q, v, a_g] of every run are advanced once
    (`_modal_coordinates`: O(runs nt N^2)); each output is then a row on
    them, y = Cv q' + Cq q - Cu v + dg a_g. The outputs are taken in
    groups that read the same columns (a drift or a displacement reads q,
    v and a_g, a force v alone, a velocity q'), a few hundred at a time,
    and reduced to their peak and mean square while in cache: work O(runs
    nt outputs x columns read), memory O(runs nt (N + R)) plus one chunk,
    for 20,000 drifts and forces as for one. The numbers are those of
    `modal_batch` to round-off.
    """
    t, U = check_batch(loop, t, inputs)
    dt = uniform_step(t)
    labels = tuple(loop.resolve_outputs(outputs))
    runs, nt, k = U.shape[0], t.size, len(labels)
    peak, mean_square = np.zeros((runs, k)), np.zeros((runs, k))
    if not (runs and k):
        return BatchStatistics(labels, peak, mean_square)
    Cq, Cv, Cu, dg = loop._plant_rows(labels)
    blocks = (Cv, Cq, -Cu, dg[:, None])              # the columns of [q', q, v, a_g]
    Z = _modal_coordinates(loop, dt, U[:, :1])
    edges = np.cumsum([0] + [b.shape[1] for b in blocks])
    reads = np.stack([np.any(b != 0, axis=1) for b in blocks], axis=1)
    groups: dict = {}
    for i, key in enumerate(map(tuple, reads)):
        groups.setdefault(key, []).append(i)
    width = max(1, int(_MODAL_CHUNK_BYTES // (8 * nt)))
    for key, rows in groups.items():
        on = np.flatnonzero(key)
        if not on.size:                              # an output identically zero
            continue
        lo, hi = int(edges[on[0]]), int(edges[on[-1] + 1])
        rows = np.asarray(rows)
        per = min(rows.size, width)                  # outputs per chunk
        step = max(1, width // per)                  # runs per chunk
        for o in range(0, rows.size, per):
            sel = rows[o:o + per]
            W = np.hstack([b[sel] for b in blocks])[:, lo:hi].T
            for r0 in range(0, runs, step):
                r1 = min(runs, r0 + step)
                Y = Z[r0:r1, :, lo:hi] @ W               # (runs, nt, outputs)
                peak[r0:r1, sel] = np.maximum(Y.max(axis=1), -Y.min(axis=1))
                mean_square[r0:r1, sel] = np.einsum("rtk,rtk->rk", Y, Y)
    # + 0.0: a signal identically zero has the peak 0.0, not -0.0
    return BatchStatistics(labels, peak + 0.0, mean_square / nt)
