r"""One fixed-step scheme for every force-limited (saturated) loop.

A force limit clips the signal entering the actuators, s = clip(u_c) with
u_c the (delayed) command. Written with the *clipping deficit*

.. math::

    d = \mathrm{clip}(u_c, -F, F) - u_c,

the saturated loop is the unsaturated (linear) loop driven by one more
input, d, through the actuators' input matrix:

.. math::

    x' = A x + B_w w + B_d d, \qquad u_c = C_c x + D_c w,

where A is the closed unsaturated loop (s = u_c). d vanishes while no
channel saturates. (A command that reads the applied force at the same
instant, as a modal filter through a truncated model's static correction,
has u_c = C_c x + D_c w + D_d d too: `FixedStep.Dd`.) One step h of the scheme is the exact first-order-hold
propagator of that linear system (one matrix exponential, cached per step
length: `fixed_step`) with w and d both held linear over the step:

.. math::

    x_1 = \Phi x_0 + G_0 [w_0; d_0] + G_1 [w_1; d_1].

The end value d_1 is implicit: u_c1 = c + J d_1 (c from x_0, w and d_0; J =
C_c G_{1,d} + D_d, m x m) and d_1 = clip(c + J d_1) - (c + J d_1), piecewise
linear in d_1, solved exactly by an active-set iteration (`deficit`):
saturated channels satisfy d_i + (J d)_i = sign_i F_i - c_i, the others d_i =
0, the set updated until it repeats.

*Error.* A step on which no channel is saturated at either end is exact
(d = 0): a limit above the peak command gives the linear loop's response
to round-off. Over a step saturated at both ends the true deficit is
-u_c(t) +- F, smooth, so holding it linear errs by O(h^2) in d and O(h^3)
in the state per step; a step with an entry into or an exit from the limit
has a kink of d inside it: O(h^2) locally. The global error is O(h^2) in
the step h (the record step divided by ``substeps``), with the constant
set by how fast the command reacts to the clipping, omega_c (the fastest
pole of the actuators and of the controller's dynamics): the default
``substeps`` keeps h omega_c <= `STEP_RATE` (`default_substeps`).

*First-order actuators: the projection.* The signal entering the actuators
equals the clipped command at every step's end, but between the ends the
linear hold of d lets it leave the limits by O(h^2), and a first-order
actuator's force, which truly never leaves them, overshot them by that
much (up to 11 % on the six-story building with tau = 0.05 s at the default
step, whose omega_c = 20 rad/s understates how fast the command moves). A state whose row is x_i' = -a_i x_i + b_i s_j (a first-order lag of
one clipped channel: the state of `modalctl.first_order_actuator`, found
from the matrices by `bounded_states`) obeys |x_i| <= (|b_i| / a_i) F_j
exactly; after every step `integrate` projects such states onto that bound
(`FixedStep.bounded`). Projecting onto a set that holds the true solution
never moves a state away from it, so the order stays O(h^2), and the
applied force of a first-order actuator is within its limit at every
sample to round-off. Measured on the six-story building (full-state MIMSC,
R = 1 and 2, tau = 0.01 and 0.05 s, limits 1.5e3 to 2.5e4 N, 2 s of
band-limited white noise) against `control.input_output_response` (Radau,
rtol 1e-8) at the default step: the overshoot 0.07-11 % before, none after;
the displacements' largest error 7.5e-6 to 2.0e-4 of their peak before,
8.7e-6 to 7.0e-5 after, their peaks within 1.1e-4 before and 1.8e-5 after;
the cost (one clip of the actuator states per step) is not measurable. Other actuators (higher order, or MIMO) are not
projected: their force may overshoot (so may the true one). Not chosen:
the exact deficit of a channel saturated through a step is a state
feedback (d = +-F - u_c(t)), so its exact propagator is that of the loop
cut at the saturated channels, one matrix exponential per saturated set
(the former scheme; about 2 s each for the 606-state dense loop at n =
200, against 0.5 s for all 2000 steps of a 5 s record), and no
polynomial hold of d over the unsaturated loop's propagator is exact; a
smaller default step (the overshoot falls as h^2: 4x the steps for 0.07 %)
would break the n = 200 benchmark's 100x margin and does not bound the
overshoot for a command faster than omega_c.

The scheme runs on a batch of runs at once: states (nx, runs), the
active-set solve vectorised over the runs (only the channels saturated in
some run take part), so that one run and a batch share the code
(`integrate`) and agree to round-off. Each step costs one product of the
propagator with the states (O(nx^2) per run for a dense loop, O(nx) for
the 2x2 blocks of a modal one) and, on saturated steps, one m_s x m_s
solve per run (m_s the channels saturated).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .kernels import foh

__all__ = ["FixedStep", "fixed_step", "bounded_states", "deficit", "integrate", "time_saturated",
           "default_substeps", "fastest_rate", "STEP_RATE", "grid", "record_inputs",
           "batch_inputs"]

#: Default internal step: at most STEP_RATE / omega_c, omega_c (rad/s) the
#: fastest pole of the actuators and the controller's own dynamics (the
#: rate at which the command reacts to the clipping). The deficit's linear
#: hold errs by O((h omega_c)^2): at h omega_c = 0.25 the six-story
#: building's peaks agree with LSODA (rtol 1e-9) to 1e-5 (a first-order
#: actuator's force is kept within its limit by the projection, see above).
STEP_RATE = 0.25


def default_substeps(h: float, omega_c: float) -> int:
    """Internal steps per record step h (s) for the command rate omega_c (rad/s)."""
    if not h > 0 or not omega_c > 0:
        return 1
    return max(1, int(np.ceil(h * omega_c / STEP_RATE - 1e-9)))


def fastest_rate(*matrices) -> float:
    """Largest |eigenvalue| (rad/s) over small state matrices (0 for none)."""
    rates = [float(np.max(np.abs(np.linalg.eigvals(A)))) for A in matrices
             if A is not None and np.size(A)]
    return max(rates, default=0.0)


@dataclass(frozen=True)
class FixedStep:
    """One step h of x' = A x + B_w w + B_d d with w, d linear over the step.

    x_1 = step(x_0) + G0 [w_0; d_0] + G1 [w_1; d_1]; the clipped signal's
    unclipped value u_c = Cc x + Dc w + Dd d.

    Attributes
    ----------
    h : float
        The step (s).
    step : callable
        (nx, runs) -> (nx, runs): the state transition Phi x.
    G0, G1 : (nx, nw + m) ndarray
        Input matrices of the step's start and end values, the w columns
        then the m deficit columns.
    Cc : (m, nx) ndarray
    Dc : (m, nw) ndarray
    bounded : tuple, optional
        (states, channels, gains[, R]), (k,) arrays and an optional (k, nx)
        matrix: the states x_i with x_i' = -a_i x_i + b_i s_j, s_j the
        clipped signal of channel j, so that |x_i| <= gain_i F_j (gain_i =
        |b_i| / a_i) holds exactly (`bounded_states`); `integrate` projects
        them onto that bound after every step. With R (a transformed state:
        x_i = R_i X, R_i one at the state's own index) the correction is
        added to that index.
    Dd : (m, m) ndarray, optional
        The command's feed-through of the deficit (a command that reads
        the applied force at the same instant, e.g. through the static
        correction of a modal loop's truncated modes); default none.
    """

    h: float
    step: Callable
    G0: np.ndarray
    G1: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray
    bounded: tuple | None = None
    Dd: np.ndarray | None = None


def bounded_states(A: np.ndarray, Bs: np.ndarray, Bw: np.ndarray | None = None,
                   states=None) -> tuple:
    """The states whose bound the clipping makes exact: first-order lags of one channel.

    A state x_i whose row is x_i' = -a_i x_i + b_i s_j (a_i > 0, no other
    state or input: the state of a first-order actuator, e.g.
    `modalctl.first_order_actuator`, whose force is c_i x_i) stays within
    |x_i| <= (|b_i| / a_i) F_j when |s_j| <= F_j, from rest.

    Parameters
    ----------
    A : (nx, nx) ndarray
        The system cut at the clipped signals s (not closed).
    Bs : (nx, m) ndarray
        The input columns of s.
    Bw : (nx, nw) ndarray, optional
        The other inputs' columns.
    states : sequence of int, optional
        The rows to consider (default every row).

    Returns
    -------
    tuple of three (k,) ndarrays
        (states, channels, gains), for `FixedStep.bounded`.
    """
    rows = range(A.shape[0]) if states is None else states
    idx, ch, gain = [], [], []
    for i in rows:
        a = A[i, i]
        others = np.count_nonzero(A[i]) - (a != 0)
        cols = np.flatnonzero(Bs[i])
        if not a < 0 or others or cols.size != 1 or \
                (Bw is not None and np.any(Bw[i])):
            continue
        idx.append(i)
        ch.append(int(cols[0]))
        gain.append(abs(Bs[i, cols[0]]) / -a)
    return (np.array(idx, dtype=int), np.array(ch, dtype=int), np.array(gain, dtype=float))


def fixed_step(A: np.ndarray, Bw: np.ndarray, Bd: np.ndarray, Cc: np.ndarray,
               Dc: np.ndarray, h: float, bounded: tuple | None = None,
               Dd: np.ndarray | None = None) -> FixedStep:
    """The `FixedStep` of a dense system (one matrix exponential).

    Parameters
    ----------
    A : (nx, nx) ndarray
        The closed unsaturated loop (1/s).
    Bw : (nx, nw) ndarray
    Bd : (nx, m) ndarray
        The deficit's input matrix (the actuators' input columns).
    Cc : (m, nx) ndarray
    Dc : (m, nw) ndarray
    h : float
        Step (s), > 0.
    bounded : tuple, optional
        `FixedStep.bounded` (from `bounded_states` of the open system).
    Dd : (m, m) ndarray, optional
        `FixedStep.Dd`.
    """
    Phi, G0, G1 = foh(A, np.hstack([Bw, Bd]), h)
    return FixedStep(float(h), lambda X: Phi @ X, G0, G1, Cc, Dc, bounded, Dd)


def deficit(c: np.ndarray, J: np.ndarray, lim: np.ndarray,
            previous: np.ndarray | None = None) -> np.ndarray:
    """d with d = clip(c + J d) - (c + J d), for every run (column) of c.

    Piecewise linear; an active-set solve: the channels saturated take
    d_i + (J d)_i = sign_i F_i - c_i, the others d_i = 0; the set (and the
    signs) follow from u = c + J d until they repeat (exact for this
    model once they do; after 2 m + 10 rounds the last iterate is kept).

    Parameters
    ----------
    c : (m, runs) ndarray
        The command with no deficit at the step's end.
    J : (m, m) ndarray
        Its sensitivity to the end deficit.
    lim : (m,) ndarray
        The limits (> 0; inf for none).
    previous : (m, runs) ndarray, optional
        The deficit of the step before: its saturated set (and signs) is
        the first guess (usually the answer: one solve per step).

    Returns
    -------
    (m, runs) ndarray
    """
    m, runs = c.shape
    d = np.zeros((m, runs))
    F = lim[:, None]
    sat = np.abs(c) > F
    sign = np.sign(c)
    if previous is not None:
        held = previous != 0
        sat = sat | held
        sign = np.where(held, -np.sign(previous), sign)
    cols = np.flatnonzero(sat.any(axis=0))
    if not cols.size:
        return d
    c_all = c
    c = c[:, cols]
    sat = sat[:, cols]
    sign = sign[:, cols]
    dd = np.zeros_like(c)
    todo = np.arange(cols.size)
    for _ in range(2 * m + 10):
        ch = np.flatnonzero(sat[:, todo].any(axis=1))       # channels in play
        dd[:, todo] = 0.0
        if ch.size:
            s_, sg = sat[np.ix_(ch, todo)], sign[np.ix_(ch, todo)]
            Jc = J[np.ix_(ch, ch)]
            M = np.eye(ch.size)[None] + (s_.T[:, :, None] & s_.T[:, None, :]) * Jc[None]
            rhs = np.where(s_, sg * F[ch] - c[np.ix_(ch, todo)], 0.0).T
            dd[np.ix_(ch, todo)] = np.linalg.solve(M, rhs[:, :, None])[:, :, 0].T
        u = c[:, todo] + J @ dd[:, todo]
        new = np.abs(u) > F * (1 + 1e-12)
        new_sign = np.where(new, np.sign(u), sign[:, todo])
        same = np.all(new == sat[:, todo], axis=0) & np.all(
            np.where(new, new_sign == sign[:, todo], True), axis=0)
        sat[:, todo], sign[:, todo] = new, new_sign
        todo = todo[~same]
        if not todo.size:
            break
    d[:, cols] = dd
    if todo.size and previous is not None:
        # A wrong first guess can cycle between two sets (J of order 1, a
        # step long against the loop's time scales): start those runs again
        # from the sets of c alone.
        redo = cols[todo]
        d[:, redo] = deficit(c_all[:, redo], J, lim)
    return d


def integrate(disc: FixedStep, limits: np.ndarray, W: np.ndarray, substeps: int = 1,
              record=None):
    """States and commands of a batch of saturated runs from rest.

    Parameters
    ----------
    disc : FixedStep
        The step of the internal grid (record step / `substeps`).
    limits : (m,) ndarray
        Force limits (N).
    W : (runs, nw, nt) ndarray
        The inputs on the record's grid (linear between samples).
    substeps : int
        Internal steps per record step.
    record : callable, optional
        ``record(k, X)`` is called at every record sample k with the states
        (nx, runs) (to read outputs without storing them); default: the
        states are returned.

    Returns
    -------
    X : (nt, nx, runs) ndarray or None
        The states at the record's samples (None with `record`).
    Uc : (runs, m, nt) ndarray
        The unclipped commands at the samples (the clipped signal is
        ``clip(Uc)``).
    """
    runs, nw, nt = W.shape
    nx = disc.G0.shape[0]
    m = disc.Cc.shape[0]
    G0w, G0d = disc.G0[:, :nw], disc.G0[:, nw:]
    G1w, G1d = disc.G1[:, :nw], disc.G1[:, nw:]
    J = disc.Cc @ G1d
    Cc, Dc = disc.Cc, disc.Dc
    Dd = disc.Dd if disc.Dd is not None and np.any(disc.Dd) else None
    if Dd is not None:
        J = J + Dd                      # the end deficit also reaches u_c directly
    lim = np.asarray(limits, dtype=float)
    bi = None
    if disc.bounded is not None and disc.bounded[0].size:
        bi, bch, bgain = disc.bounded[:3]
        bR = disc.bounded[3] if len(disc.bounded) > 3 else None
        bmax = (bgain * lim[bch])[:, None]
        if np.all(np.isinf(bmax)):
            bi = None
    Wt = np.ascontiguousarray(W.transpose(2, 1, 0))          # (nt, nw, runs)
    X = np.zeros((nx, runs))
    Xrec = None if record is not None else np.empty((nt, nx, runs))
    Uc = np.empty((nt, m, runs))
    u0 = Dc @ Wt[0]
    if Dd is None:
        d0 = np.clip(u0, -lim[:, None], lim[:, None]) - u0
    else:
        d0 = deficit(u0, Dd, lim)
        u0 = u0 + Dd @ d0
    Uc[0] = u0
    if record is not None:
        record(0, X)
    else:
        Xrec[0] = X
    p = int(substeps)
    for k in range(1, nt):
        wa, wb = Wt[k - 1], Wt[k]
        for i in range(p):
            w0 = wa if i == 0 else wa + (wb - wa) * (i / p)
            w1 = wb if i == p - 1 else wa + (wb - wa) * ((i + 1) / p)
            base = disc.step(X) + G0w @ w0 + G1w @ w1
            if d0.any():
                base += G0d @ d0
            c = Cc @ base + Dc @ w1
            d0 = deficit(c, J, lim, d0)
            X = base + G1d @ d0 if d0.any() else base
            if bi is not None:
                # project the first-order lags of the clipped signal onto their
                # exact bound (the linear hold of d may leave it by O(h^2))
                if bR is None:
                    X[bi] = np.clip(X[bi], -bmax, bmax)
                else:
                    xb = bR @ X
                    X[bi] += np.clip(xb, -bmax, bmax) - xb
        Uc[k] = Cc @ X + Dc @ wb if Dd is None else Cc @ X + Dc @ wb + Dd @ d0
        if record is not None:
            record(k, X)
        else:
            Xrec[k] = X
    return Xrec, Uc.transpose(2, 1, 0)


def time_saturated(Uc: np.ndarray, limits: np.ndarray, h: float) -> np.ndarray:
    """Time (s) each command spends beyond its limit, linear between samples.

    Parameters
    ----------
    Uc : (..., m, nt) ndarray
    limits : (m,) ndarray
    h : float
        The sample step (s).

    Returns
    -------
    (..., m) ndarray
    """
    Uc = np.asarray(Uc, dtype=float)
    if Uc.shape[-1] < 2 or h == 0:
        return np.zeros(Uc.shape[:-1])
    excess = np.abs(Uc) - np.asarray(limits, dtype=float)[:, None]
    a, b = excess[..., :-1], excess[..., 1:]
    frac = np.where((a > 0) & (b > 0), 1.0, 0.0)
    cross = (a > 0) != (b > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        part = np.where(a > 0, a / (a - b), b / (b - a))
    frac = frac + np.where(cross, np.nan_to_num(part), 0.0)
    return h * frac.sum(axis=-1)


# ----------------------------------------------------------------------
# the argument checks the saturated loops share
# ----------------------------------------------------------------------
def grid(t) -> tuple[np.ndarray, float]:
    """(t, h): an equally spaced grid of times (s) and its step (0 for one sample).

    Raises
    ------
    ValueError
        If `t` is not 1-D, empty, or not equally spaced and increasing.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 1:
        raise ValueError(f"t must be a 1-D array of times (s), got shape {t.shape}")
    if t.size == 1:
        return t, 0.0
    h = float(t[1] - t[0])
    if not h > 0 or not np.allclose(np.diff(t), h, rtol=1e-9, atol=0):
        raise ValueError("t must be an equally spaced grid of increasing times (s)")
    return t, h


def record_inputs(W, nw: int, nt: int) -> np.ndarray:
    """One run's inputs as (nw, nt) ((nt,) for one input).

    Raises
    ------
    ValueError
        If the shape is not (nw, nt).
    """
    W = np.asarray(W, dtype=float)
    W = W.reshape(1, -1) if W.ndim == 1 else W
    if W.shape != (nw, nt):
        raise ValueError(f"inputs must have shape ({nw}, {nt}), got {W.shape}")
    return W


def batch_inputs(inputs, nw: int, nt: int) -> np.ndarray:
    """A batch's inputs as (runs, nw, nt), finite.

    Raises
    ------
    ValueError
        If the shape is not (runs, nw, nt) or a value is not finite.
    """
    W = np.asarray(inputs, dtype=float)
    if W.ndim != 3 or W.shape[1:] != (nw, nt) or W.shape[0] < 1:
        raise ValueError(f"inputs must have shape (runs, {nw}, {nt}), got {W.shape}")
    if not np.all(np.isfinite(W)):
        raise ValueError("inputs must be finite")
    return W
