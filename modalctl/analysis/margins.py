"""Stability margins of a modal control loop: disk margins and the delay margin.

Both work on the loop transfer L of `loop_transfer` (broken at the actuator
inputs, negative feedback), given directly or built from a structure, a
controller and the options of `loop_transfer`. The nominal loop must be
stable: a margin measures the distance to instability of a stable loop.

Frequency grid (`margin_frequencies`): 100 points per decade from
0.1 omega_1 to 10 omega_max, omega_1 and omega_max the lowest and highest
non-zero pole frequencies |p| of L (for the loop of a structure they
include every mode's, and the actuators', delay's and estimator's poles),
plus 41 points over +-10 |Re p| around the damped frequency |Im p| of every
lightly damped pole (damping ratio below 0.2), whose resonance is narrower
than the logarithmic spacing; a sampled L's grid stops below the Nyquist
frequency pi / T.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np
import scipy.optimize as sopt

from ..loop.loop_transfer import loop_transfer

__all__ = ["DiskMargins", "DelayMargin", "disk_margins", "delay_margin",
           "margin_frequencies"]

_PER_DECADE = 100        # logarithmic points per decade of the default grid
_LIGHT_DAMPING = 0.2     # poles below this damping ratio get a dense patch
_PATCH = np.linspace(-10.0, 10.0, 41)   # patch, in units of |Re p| about |Im p|


def _loop(system: Any, controller: Any, options: dict) -> ct.StateSpace:
    """L from an LTI system or from a structure, a controller and options."""
    if isinstance(system, (ct.StateSpace, ct.TransferFunction)):
        if controller is not None or options:
            raise TypeError("with a loop transfer L give no controller or options "
                            "(they are those of loop_transfer(structure, controller, "
                            "...))")
        L = ct.ss(system)
        if L.ninputs != L.noutputs:
            raise ValueError(f"the loop transfer must be square (inputs = outputs), "
                             f"got {L.noutputs} x {L.ninputs}")
        return L
    return loop_transfer(system, controller, **options)


def _closed_loop_poles(L: ct.StateSpace) -> np.ndarray:
    return np.asarray(ct.feedback(L, np.eye(L.ninputs)).poles())


def _check_stable(L: ct.StateSpace, what: str) -> None:
    poles = _closed_loop_poles(L)
    if not poles.size:
        return
    if L.isdtime(strict=True):
        worst = poles[np.argmax(np.abs(poles))]
        if abs(worst) >= 1.0:
            raise ValueError(f"the {what} needs a stable nominal loop: the closed "
                             f"loop has the pole {complex(worst):.4g} (|z| >= 1)")
        return
    worst = poles[np.argmax(poles.real)]
    if worst.real >= 0:
        raise ValueError(f"the {what} needs a stable nominal loop: the closed loop "
                         f"has the pole {complex(worst):.4g} rad/s")


def _continuous_poles(L: ct.StateSpace) -> np.ndarray:
    p = np.asarray(L.poles(), dtype=complex)
    if L.isdtime(strict=True):
        p = p[np.abs(p) > 0]
        p = np.log(p) / L.dt
    return p


def margin_frequencies(L: ct.StateSpace) -> np.ndarray:
    """The default frequency grid (rad/s) of `disk_margins` and `delay_margin`.

    Parameters
    ----------
    L : control.StateSpace or control.TransferFunction
        A loop transfer (continuous or discrete).

    Returns
    -------
    numpy.ndarray
        Increasing frequencies (rad/s): 100 per decade from 0.1 omega_1 to
        10 omega_max (the lowest and highest non-zero pole frequencies of
        L; 0.01 to 100 rad/s without any), and 41 points over
        |Im p| +- 10 |Re p| around each pole of damping ratio below 0.2;
        for a sampled L only those below the Nyquist frequency pi / T.

    Examples
    --------
    >>> import control as ct
    >>> from modalctl.analysis.margins import margin_frequencies
    >>> w = margin_frequencies(ct.tf([1], [1, 0.2, 100]))
    >>> round(float(w[0]), 9), round(float(w[-1]), 9)
    (1.0, 100.0)
    """
    L = ct.ss(L)
    p = _continuous_poles(L)
    mag = np.abs(p)
    mag = mag[mag > 0]
    lo, hi = (0.1 * mag.min(), 10.0 * mag.max()) if mag.size else (1e-2, 1e2)
    decades = max(math.log10(hi / lo), 1e-3)
    grid = [np.logspace(math.log10(lo), math.log10(hi),
                        int(math.ceil(decades * _PER_DECADE)) + 1)]
    for pole in p:
        r = abs(pole)
        if r > 0 and -pole.real / r < _LIGHT_DAMPING and pole.imag > 0:
            grid.append(pole.imag + abs(pole.real) * _PATCH)
            grid.append([r])
    patches = np.concatenate(grid[1:]) if len(grid) > 1 else np.zeros(0)
    w = np.unique(np.concatenate([grid[0], patches[(patches > lo) & (patches < hi)]]))
    if L.isdtime(strict=True):
        w = w[w < math.pi / L.dt]
    return w


def _check_omega(omega: Any, L: ct.StateSpace) -> np.ndarray:
    if omega is None:
        return margin_frequencies(L)
    try:
        w = np.asarray(omega, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"omega must be frequencies in rad/s, got {omega!r}") from None
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"omega must be a non-empty 1-D array of frequencies, got "
                         f"shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError("omega must hold finite frequencies >= 0 rad/s")
    if L.isdtime(strict=True) and np.any(w >= math.pi / L.dt):
        raise ValueError(f"omega must lie below the Nyquist frequency pi / T = "
                         f"{math.pi / L.dt:.4g} rad/s of the sampled loop")
    return np.sort(w)


# ----------------------------------------------------------------------
# disk margins
# ----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class DiskMargins:
    """Disk margins (skew 0) of a loop broken at the actuator inputs.

    The loop stays stable for every simultaneous, independent complex gain
    perturbation of the channels inside the disk of size `disk_margin`
    (alpha): gains within +-`gain_margin` dB together with phases within
    +-`phase_margin` degrees. The loop-at-a-time margins perturb one
    channel with the others closed.

    Attributes
    ----------
    disk_margin : float
        alpha of the simultaneous (MIMO) margin (1, dimensionless).
    gain_margin : float
        Disk-based gain margin (dB): gains in [-gain_margin, +gain_margin] dB
        (``inf`` for alpha >= 2; alpha within 1e-9 of 2 counts as 2, the
        round-off of the structured singular value's bound).
    phase_margin : float
        Disk-based phase margin (degrees).
    frequency : float
        Critical frequency of the simultaneous margin (rad/s).
    loop_disk_margin, loop_gain_margin, loop_phase_margin, loop_frequency : numpy.ndarray
        The same per channel j, loop-at-a-time ((m,); 1, dB, degrees, rad/s).
    channels : tuple of str
        The channels (inputs of L, ``u_in[j]``).
    omega : numpy.ndarray
        The frequency grid evaluated (rad/s).
    """

    disk_margin: float
    gain_margin: float
    phase_margin: float
    frequency: float
    loop_disk_margin: np.ndarray
    loop_gain_margin: np.ndarray
    loop_phase_margin: np.ndarray
    loop_frequency: np.ndarray
    channels: tuple
    omega: np.ndarray

    def rows(self) -> list[dict]:
        """One dict per row of the table: ``"all"`` (simultaneous), then each channel."""
        out = [dict(channel="all (simultaneous)", disk_margin=self.disk_margin,
                    gain_margin_db=self.gain_margin, phase_margin_deg=self.phase_margin,
                    frequency=self.frequency)]
        for j, ch in enumerate(self.channels):
            out.append(dict(channel=ch, disk_margin=float(self.loop_disk_margin[j]),
                            gain_margin_db=float(self.loop_gain_margin[j]),
                            phase_margin_deg=float(self.loop_phase_margin[j]),
                            frequency=float(self.loop_frequency[j])))
        return out

    _HEAD = ("channel", "alpha", "gain margin (dB)", "phase margin (deg)",
             "frequency (rad/s)")

    def _cells(self) -> list[tuple]:
        return [(r["channel"], f"{r['disk_margin']:.4g}", f"{r['gain_margin_db']:.3g}",
                 f"{r['phase_margin_deg']:.3g}", f"{r['frequency']:.4g}")
                for r in self.rows()]

    def __repr__(self) -> str:
        cells = [self._HEAD] + self._cells()
        widths = [max(len(c[i]) for c in cells) for i in range(len(self._HEAD))]
        lines = ["DiskMargins (skew 0; simultaneous, then loop-at-a-time)"]
        for c in cells:
            lines.append("  ".join(x.ljust(wd) for x, wd in zip(c, widths)).rstrip())
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        head = "".join(f"<th>{html.escape(h)}</th>" for h in self._HEAD)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(x)}</td>" for x in c)
                       + "</tr>" for c in self._cells())
        return (f"<table><caption>Disk margins (skew 0)</caption><thead><tr>{head}"
                f"</tr></thead><tbody>{body}</tbody></table>")


class _Response:
    """L at s = j w (or z = e^{j w T}) as a complex (p, m, N) array.

    Above `_MODAL_STATES` states, and when A's eigenvectors are well
    conditioned, L is evaluated from A = V diag(lambda) V^-1 computed once,
    C V (s - lambda)^-1 V^-1 B + D: O(states) per frequency and channel pair
    instead of python-control's O(states^2), which matters for the
    thousands of frequencies of a building with hundreds of modes.
    """

    def __init__(self, L: ct.StateSpace):
        self.L = L
        self.discrete = L.isdtime(strict=True)
        self.modal = None
        if L.nstates > _MODAL_STATES:
            A = np.asarray(L.A, dtype=float)
            lam, V = np.linalg.eig(A)
            if np.linalg.cond(V) < _MODAL_COND:
                self.modal = (lam, np.asarray(L.C) @ V,
                              np.linalg.solve(V, np.asarray(L.B, dtype=complex)),
                              np.asarray(L.D, dtype=float))

    def __call__(self, w) -> np.ndarray:
        w = np.atleast_1d(np.asarray(w, dtype=float))
        x = np.exp(1j * w * self.L.dt) if self.discrete else 1j * w
        if self.modal is None and self.discrete:
            # one LU solve per frequency: python-control's evaluation loses
            # about 1e-7 (relative) for a fast-sampled loop, whose poles
            # crowd near z = 1
            A, B, C, D = (np.asarray(v, dtype=float) for v in
                          (self.L.A, self.L.B, self.L.C, self.L.D))
            eye = np.eye(A.shape[0])
            out = np.empty((C.shape[0], B.shape[1], x.size), dtype=complex)
            for k, xk in enumerate(x):
                out[:, :, k] = C @ np.linalg.solve(xk * eye - A, B) + D
            return out
        if self.modal is None:
            return np.asarray(self.L(x, squeeze=False))
        lam, CV, VB, D = self.modal
        out = np.empty((CV.shape[0], VB.shape[1], x.size), dtype=complex)
        for start in range(0, x.size, 256):       # bounded work arrays
            xs = x[start:start + 256]
            R = 1.0 / (xs[None, :] - lam[:, None])
            out[:, :, start:start + 256] = np.einsum("ik,kn,kj->ijn", CV, R, VB) \
                + D[:, :, None]
        return out


_MODAL_STATES = 60       # states above which L is evaluated by its eigenvectors
_MODAL_COND = 1e6        # ... when their condition number is below this


def _margins_of(alpha: float, x: float) -> tuple:
    """(alpha, gain margin dB, phase margin degrees, x) of a skew-0 disk.

    The closed forms of `control.disk_margins` for skew 0: the disk meets
    the real axis at gamma = (1 -+ alpha/2) / (1 +- alpha/2), so the gain
    margin is 20 log10((2 + alpha) / (2 - alpha)) dB and the phase margin
    2 arctan(alpha / 2); alpha >= 2 (alpha within 1e-9 of 2 counts as 2,
    the round-off of the structured singular value's bound) gives an
    infinite gain margin and 90 degrees.
    """
    if alpha >= 2.0 * (1 - 1e-9):
        return max(float(alpha), 2.0), math.inf, 90.0, float(x)
    return (float(alpha), 20.0 * math.log10((2.0 + alpha) / (2.0 - alpha)),
            math.degrees(2.0 * math.atan(alpha / 2.0)), float(x))


def _mu_alphas(resp: "_Response", x) -> np.ndarray:
    """Simultaneous alpha = 1 / mu(S - I/2) at the frequencies x.

    mu's upper bound over m complex scalar blocks by slycot's ``ab13md``,
    exactly as `control.disk_margins` computes it, on modalctl's own
    frequency response (`_Response`, fast for hundreds of states).
    """
    from slycot import ab13md
    S = _sensitivity(resp, x)
    m = S.shape[1]
    half = S - 0.5 * np.eye(m)
    ones, twos = np.ones(m, dtype=int), np.full(m, 2, dtype=int)
    return np.array([1.0 / ab13md(h, ones, twos)[0] for h in half])


def _sensitivity(resp: _Response, w) -> np.ndarray:
    """S = (I + L)^-1 at the frequencies w, (N, m, m).

    Its diagonal S_jj is the sensitivity of channel j broken with the other
    channels closed, 1 / (1 + L_j): the loop-at-a-time margins come from one
    MIMO frequency response instead of one closed loop per channel.
    """
    H = np.moveaxis(resp(w), -1, 0)
    return np.linalg.inv(np.eye(H.shape[1]) + H)


def _simultaneous_grid(resp: "_Response", w: np.ndarray, S: np.ndarray,
                       upper: np.ndarray) -> np.ndarray:
    """The simultaneous alpha on the grid where it can be the smallest.

    1 / sigma_max(S - I/2) is a lower bound of the simultaneous alpha (the
    structured singular value is at most the largest singular value):
    frequencies whose bound exceeds the smallest alpha found so far cannot
    hold the minimum and are skipped (+inf), so the costly structured
    singular value is computed in the places that matter. `upper` (the
    loop-at-a-time alphas' minimum) bounds alpha from above.
    """
    half = S - 0.5 * np.eye(S.shape[1])
    lower = 1.0 / np.linalg.norm(half, ord=2, axis=(1, 2))
    order = np.argsort(lower)
    out = np.full(w.size, math.inf)
    best = float(np.min(upper))
    for start in range(0, w.size, 32):
        idx = order[start:start + 32]
        if lower[idx[0]] > best:
            break
        out[idx] = _mu_alphas(resp, w[idx])
        best = min(best, float(np.min(out[idx])))
    return out


def _worst(w: np.ndarray, alphas, grid: np.ndarray) -> tuple:
    """(alpha, dB, degrees, rad/s) at the smallest alpha: the grid's, refined.

    `alphas(x)` gives alpha at the frequencies x and `grid` its values on `w`.
    """
    k = int(np.argmin(grid))
    best = _margins_of(float(grid[k]), w[k])
    if w.size < 3 or grid[k] >= 2.0 * (1 - 1e-9):
        return best      # alpha >= 2: gain margin infinite, phase margin 90 degrees
    # the minimum lies between the neighbouring grid points: refine it there
    lo, hi = w[max(k - 1, 0)], w[min(k + 1, w.size - 1)]
    res = sopt.minimize_scalar(lambda x: float(alphas(x)[0]), bounds=(lo, hi),
                               method="bounded", options=dict(xatol=1e-7 * hi))
    if res.fun < grid[k]:
        best = _margins_of(float(res.fun), float(res.x))
    return best


def disk_margins(system, controller=None, *, omega=None, **options) -> DiskMargins:
    """Disk margins (skew 0) of the loop at the actuator inputs, as `control.disk_margins`.

    The simultaneous margin bounds the structured singular value of
    S - I/2 (S = (I + L)^-1) over independent complex perturbations of
    every channel at once (slycot's ``ab13md``, the upper bound
    `control.disk_margins` uses); the loop-at-a-time margins break one
    channel j with the other channels closed (alpha = 1 / |S_jj - 1/2|).
    The values are `control.disk_margins`' (skew 0) at the critical
    frequencies; they are computed on modalctl's own frequency response,
    which a loop of hundreds of states needs (python-control's costs
    O(states^2) per frequency and loop), and the structured singular value
    only where 1 / sigma_max(S - I/2), its bound, allows a new minimum. Each is the worst over the frequency
    grid (the default of `margin_frequencies`, see the module docstring),
    refined between the grid points next to the grid's worst by a bounded
    scalar minimisation; a grid too coarse to show a dip can only
    overestimate a margin.

    Parameters
    ----------
    system : Structure or control.StateSpace or control.TransferFunction
        The structure (then `controller` and `options` are those of
        `loop_transfer`) or a loop transfer L (negative feedback, square).
    controller : ModalController, optional
        With a structure: the controller.
    omega : array_like, optional
        Frequencies (rad/s, >= 0); default `margin_frequencies(L)`.
    **options
        With a structure: `loop_transfer`'s keywords (estimator, actuator,
        delay, pade_order, sample_time, computation_delay).

    Returns
    -------
    DiskMargins
        alpha, gain margins (dB), phase margins (degrees), critical
        frequencies (rad/s).

    Raises
    ------
    TypeError
        If an L is given with a controller or options, or `omega` is not
        numeric.
    ValueError
        If L is not square, the nominal loop is unstable (naming the
        closed-loop pole) or `omega` is not a 1-D array of frequencies
        >= 0 (below pi / T for a sampled loop).

    See Also
    --------
    delay_margin : the delay margin of the same loop.
    loop_transfer : L.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> dm = modalctl.disk_margins(b, modalctl.mimsc(b, 2, 1e5, 1e5, 0.1))
    >>> dm.gain_margin > 0, dm.phase_margin > 0, len(dm.loop_disk_margin)
    (True, True, 6)
    """
    L = _loop(system, controller, options)
    w = _check_omega(omega, L)
    _check_stable(L, "disk margin")
    m = L.ninputs
    resp = _Response(L)
    S = _sensitivity(resp, w)
    # a single complex block: alpha = 1 / |S_jj - 1/2| exactly
    diag = 1.0 / np.abs(np.diagonal(S, axis1=1, axis2=2) - 0.5)

    def channel(j):
        return lambda x: 1.0 / np.abs(_sensitivity(resp, x)[:, j, j] - 0.5)
    if m == 1:
        simultaneous = _worst(w, channel(0), diag[:, 0])
    else:
        simultaneous = _worst(w, lambda x: _mu_alphas(resp, x),
                              _simultaneous_grid(resp, w, S, diag.min(axis=1)))
    per = np.zeros((m, 4))
    for j in range(m):
        per[j] = simultaneous if m == 1 else _worst(w, channel(j), diag[:, j])
    return DiskMargins(*simultaneous, per[:, 0].copy(), per[:, 1].copy(),
                       per[:, 2].copy(), per[:, 3].copy(), tuple(L.input_labels),
                       w)


# ----------------------------------------------------------------------
# delay margin
# ----------------------------------------------------------------------
@dataclass(frozen=True)
class DelayMargin:
    """The smallest common delay at the actuators that destabilises the loop.

    Attributes
    ----------
    delay : float
        The delay margin (s); ``inf`` when no eigenvalue of L(j omega)
        reaches the unit circle.
    frequency : float
        The frequency (rad/s) of the closed-loop poles that reach the
        imaginary axis (the unit circle, z = e^{j omega T}, for a sampled
        loop) at that delay (``nan`` with an infinite margin).
    sample_time : float or None
        T (s) of a sampled loop, None for a continuous one; `samples` is
        then delay / T.
    """

    delay: float
    frequency: float
    sample_time: float | None = None

    @property
    def samples(self) -> float | None:
        """The margin in sample periods, delay / T, for a sampled loop (None
        for a continuous one): the loop stays stable with any extra delay
        of N whole samples, N < `samples`."""
        if self.sample_time is None:
            return None
        return self.delay / self.sample_time

    def __repr__(self) -> str:
        extra = "" if self.sample_time is None else \
            f", {self.samples:.4g} samples of T={self.sample_time:g} s"
        return (f"DelayMargin(delay={self.delay:.6g} s, frequency={self.frequency:.6g} "
                f"rad/s{extra})")

    def _repr_html_(self) -> str:
        extra = "" if self.sample_time is None else \
            f" ({self.samples:.4g} samples of {self.sample_time:g} s)"
        return (f"<p>Delay margin: <b>{self.delay:.6g} s</b>{extra} at "
                f"{self.frequency:.6g} rad/s</p>")


def _moduli(resp: _Response, w: np.ndarray) -> tuple:
    """Eigenvalues of L(j w) (N, m) and their moduli sorted decreasingly."""
    lam = np.linalg.eigvals(np.moveaxis(resp(w), -1, 0))
    return lam, -np.sort(-np.abs(lam), axis=1)


def delay_margin(system, controller=None, *, omega=None, **options) -> DelayMargin:
    """The delay margin: the smallest common delay at the actuators that destabilises.

    With a delay tau on every channel the loop closes through
    e^{-s tau} L(s); a closed-loop pole reaches j omega when an eigenvalue
    lambda_k of L(j omega) has |lambda_k| = 1 and omega tau =
    (pi + arg lambda_k) mod 2 pi, so

    .. math::

        \\tau = \\min_{k,\\ |\\lambda_k(j\\omega)| = 1}
        \\frac{(\\pi + \\arg\\lambda_k) \\bmod 2\\pi}{\\omega} .

    The crossings are located on the frequency grid (the default of
    `margin_frequencies`, extended upwards while some |lambda_k| is still
    above 1) by the sign changes of the sorted moduli minus one, and each
    is refined by `scipy.optimize.brentq` on the exact frequency response
    (no Pade approximation). A `delay` option is treated exactly too: the
    margin is then the delay that can be added to it (the margin of the
    loop without it, minus it). Stability intervals beyond the first
    (delays at which an unstable loop regains stability) are not sought.

    A sampled loop (a discrete L, dt = T, e.g. ``sample_time=T``) is
    evaluated at z = e^{j omega T}, the crossings sought on
    0 < omega < pi / T, with the same formula. An extra delay of N whole
    samples is z^{-N} = e^{-j omega N T} there, so the formula is exact at
    whole samples: the loop stays stable with N extra samples for every
    N T < tau (the result's `samples` = tau / T; N = ceil(tau / T)
    samples reach or pass the crossing). Between whole samples a delay
    also changes the hold (the fractional split of `loop_transfer`), which
    e^{-j omega tau} does not describe: read tau of a sampled loop in
    multiples of T. A `delay` option of a sampled loop is part of L
    exactly (its buffer and split), so the margin is the delay that can be
    added to it, from L's own crossings.

    Parameters
    ----------
    system : Structure or control.StateSpace or control.TransferFunction
        The structure (then `controller` and `options` are those of
        `loop_transfer`) or a loop transfer L (negative feedback, square;
        continuous, or discrete for a sampled loop).
    controller : ModalController, optional
        With a structure: the controller.
    omega : array_like, optional
        Frequencies (rad/s) where crossings are looked for; default
        `margin_frequencies(L)`.
    **options
        With a structure: `loop_transfer`'s keywords (estimator, actuator,
        delay, pade_order, sample_time, computation_delay).

    Returns
    -------
    DelayMargin
        ``delay`` (s; ``inf`` when there is no crossing, 0 when the
        feed-through of a continuous L already has an eigenvalue of
        modulus >= 1), ``frequency`` (rad/s), ``sample_time`` (s, a sampled
        loop's T, else None).

    Raises
    ------
    TypeError
        If an L is given with a controller or options, or `omega` is not
        numeric.
    ValueError
        If L is not square, the nominal loop is unstable (naming the
        closed-loop pole), unstable with the given `delay`, or `omega` is
        not a 1-D array of frequencies >= 0 (below pi / T for a sampled
        loop).

    See Also
    --------
    disk_margins : the disk margins of the same loop.
    loop_transfer : L.

    Examples
    --------
    >>> import control as ct, modalctl
    >>> dm = modalctl.delay_margin(ct.tf([2.0], [1.0, 1.0]))   # L = 2 / (s + 1)
    >>> round(dm.frequency, 6), round(dm.delay, 6)              # sqrt(3), 2 pi / (3 sqrt 3)
    (1.732051, 1.2092)

    A sampled loop, L = 0.9 / (z - 0.5) at T = 0.1 s: stable with one extra
    sample of delay (z^2 - 0.5 z + 0.9, |z| = 0.95), unstable with two
    (z^3 - 0.5 z^2 + 0.9 has |z| = 1.04):

    >>> dm = modalctl.delay_margin(ct.tf([0.9], [1.0, -0.5], 0.1))
    >>> round(dm.frequency, 4), round(dm.samples, 4)
    (11.152, 1.3487)
    """
    options = dict(options)
    extra = 0.0
    if not isinstance(system, (ct.StateSpace, ct.TransferFunction)):
        if options.get("delay") is not None and options.get("sample_time") is None:
            from ..loop.actuators import check_delay
            extra = check_delay(options.pop("delay"))
    L = _loop(system, controller, options)
    discrete = L.isdtime(strict=True)
    w = _check_omega(omega, L)
    _check_stable(L, "delay margin")
    T = float(L.dt) if discrete else None
    D = np.asarray(L.D, dtype=float)
    if not discrete and D.size and np.max(np.abs(np.linalg.eigvals(D))) >= 1.0:
        # |lambda_k| stays >= 1 as omega -> inf: any small delay destabilises
        return DelayMargin(0.0, math.inf)
    w = w[w > 0]
    if discrete and omega is None:
        # up to the Nyquist frequency itself (less its round-off)
        w = np.unique(np.append(w, math.pi / T * (1 - 1e-9)))
    resp = _Response(L)
    lam, mod = _moduli(resp, w)
    while not discrete and mod[-1, 0] >= 1.0:
        top = np.logspace(math.log10(w[-1]), math.log10(w[-1]) + 1, _PER_DECADE + 1)[1:]
        if top[-1] > 1e12:
            break
        lt, mt = _moduli(resp, top)
        w, lam, mod = np.concatenate([w, top]), np.vstack([lam, lt]), np.vstack([mod, mt])
    best = (math.inf, math.nan)
    for k in range(mod.shape[1]):
        g = mod[:, k] - 1.0
        for i in np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) <= 0):
            if g[i] == 0 and i > 0:
                continue        # a grid point on the circle: counted once
            wc = w[i] if g[i] == 0 else sopt.brentq(
                lambda x: _moduli(resp, [x])[1][0, k] - 1.0, w[i], w[i + 1],
                xtol=1e-14 * w[i + 1], rtol=4 * np.finfo(float).eps)
            lk = _moduli(resp, [wc])[0][0]
            arg = float(np.angle(lk[np.argmin(np.abs(np.abs(lk) - 1.0))]))
            tau = ((math.pi + arg) % (2 * math.pi)) / wc
            if tau < best[0]:
                best = (tau, float(wc))
    if extra > 0:
        if best[0] <= extra:
            raise ValueError(f"the delay margin needs a stable nominal loop: with the "
                             f"delay {extra:.6g} s the loop is unstable (its delay "
                             f"margin without it is {best[0]:.6g} s)")
        return DelayMargin(best[0] - extra, best[1])
    return DelayMargin(*best, sample_time=T)
