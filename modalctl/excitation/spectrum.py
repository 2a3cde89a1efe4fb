"""Elastic response spectra of ground motions.

`response_spectrum` computes the peak response of linear single-degree-of-
freedom (SDOF) oscillators

    u'' + 2 xi omega u' + omega^2 u = -a_g(t),    omega = 2 pi / T,

at rest at t = 0, to a `GroundMotion` a_g (u is the displacement relative to
the ground). The excitation is taken as linear between its samples and the
response is advanced by the exact recurrence for such an input (Nigam and
Jennings, 1969): no time-step error, whatever the period. The recurrence is
written in the oscillator's complex modal coordinate q (u = 2 Re q), a
first-order recursion

    q_{k+1} = lambda q_k + c (beta_0 a_k + beta_1 a_{k+1}),
    lambda = exp(s dt),  s = -xi omega + i omega_d,  c = i / (2 omega_d),

with beta_1 = (e^{s dt} - 1 - s dt) / (s^2 dt) and beta_0 = (e^{s dt} - 1) / s
- beta_1 the integrals of the two hat functions (omega_d = omega sqrt(1 -
xi^2)); it is the same recurrence as Nigam and Jennings' real 2 x 2 form,
with coefficients computed for all periods at once and each period's
recursion run in compiled code (`scipy.signal.lfilter`).

All quantities are SI: periods in s, displacement in m, velocity in m/s,
acceleration in m/s^2; the damping ratio is dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import lfilter

from .._core.validation import check_scalar
from .ground_motion import GroundMotion

__all__ = ["ResponseSpectrum", "response_spectrum"]


@dataclass(frozen=True, eq=False, repr=False)
class ResponseSpectrum:
    """Elastic response spectrum of one ground motion at one damping ratio.

    Attributes
    ----------
    periods : (p,) ndarray
        Oscillator periods T (s), as given (read-only).
    damping : float
        Damping ratio xi of every oscillator (dimensionless, in [0, 1)).
    sd : (p,) ndarray
        Spectral displacement max_k |u(t_k)| (m), the peak over the samples
        of the displacement relative to the ground; 0 at T = 0.
    sv : (p,) ndarray
        Pseudo-spectral velocity omega * sd (m/s); 0 at T = 0.
    sa : (p,) ndarray
        Pseudo-spectral acceleration omega^2 * sd (m/s^2); at T = 0 (a rigid
        oscillator) the peak ground acceleration, its limit as T -> 0.
    name : str
        Name of the ground motion.

    See Also
    --------
    response_spectrum : computes one.

    Examples
    --------
    >>> import modalctl
    >>> gm = modalctl.GroundMotion(0.01, [0.0, 1.0, 0.0, -1.0, 0.0], name="pulse")
    >>> modalctl.response_spectrum(gm, [0.0, 1.0]).sa[0]
    np.float64(1.0)
    """

    periods: np.ndarray
    damping: float
    sd: np.ndarray
    sv: np.ndarray
    sa: np.ndarray
    name: str = ""

    def __repr__(self) -> str:
        p = self.periods
        span = f"T = {p[0]:g} s" if p.size == 1 else \
            f"{p.size} periods {p.min():g}-{p.max():g} s"
        k = int(np.argmax(self.sa))
        label = f"{self.name!r}, " if self.name else ""
        return (f"ResponseSpectrum({label}{100 * self.damping:g} % damping, "
                f"{span}, peak Sa = {self.sa[k]:.4g} m/s^2 at T = {p[k]:g} s)")


def _check_periods(periods: ArrayLike) -> np.ndarray:
    if np.iscomplexobj(periods):
        raise TypeError("periods must be real numbers (s), got complex values")
    try:
        arr = np.array(periods, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"periods must be a number or a 1-D array of numbers "
                        f"(s), got {periods!r}") from None
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"periods must be a number or a non-empty 1-D array "
                         f"(s), got shape {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr) | (arr < 0))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"periods must be finite and >= 0 s (0: the PGA): "
                         f"periods[{i}] = {arr[i]:g}")
    arr.flags.writeable = False
    return arr


def _check_damping(damping) -> float:
    xi = check_scalar(damping, "damping", strict=True)
    if not 0.0 <= xi < 1.0:
        raise ValueError(f"damping must be a ratio in [0, 1), got {xi:g}")
    return xi


def _peak_displacements(acc: np.ndarray, dt: float, omega: np.ndarray,
                        xi: float) -> np.ndarray:
    """max_k |u_k| of each oscillator omega (rad/s, > 0) under `acc` (m/s^2)."""
    wd = omega * np.sqrt(1.0 - xi * xi)
    s = -xi * omega + 1j * wd
    x = s * dt
    em1 = np.expm1(x)                  # e^{s dt} - 1 without cancellation
    lam = em1 + 1.0
    beta1 = (em1 - x) / (x * s)        # = (e^{s dt} - 1 - s dt) / (s^2 dt)
    beta0 = em1 / s - beta1
    # modal input of the forcing -a_g: row 0 of V^-1 (V = [[1, 1], [s, s_bar]])
    # applied to (0, -a_g) gives a_g / (s_bar - s) = a_g i / (2 wd)
    c = 1j / (2.0 * wd)
    sd = np.empty(omega.size)
    for j in range(omega.size):
        b = [c[j] * beta1[j], c[j] * beta0[j]]
        # at rest at t = 0 (q_0 = 0): the filter's initial state cancels b0 a_0
        q, _ = lfilter(b, [1.0, -lam[j]], acc, zi=[-b[0] * acc[0]])
        sd[j] = 2.0 * np.max(np.abs(q.real))
    return sd


def response_spectrum(motion: GroundMotion, periods: ArrayLike, *,
                      damping: float = 0.05) -> ResponseSpectrum:
    """Elastic response spectrum: peak SDOF responses to a ground motion.

    Each oscillator u'' + 2 xi omega u' + omega^2 u = -a_g(t) (omega = 2 pi /
    T, at rest at t = 0) is advanced by the exact recurrence for an
    excitation linear between samples (Nigam and Jennings, 1969; see the
    module description), and the peak of |u| is taken over the samples.

    Parameters
    ----------
    motion : GroundMotion
        The ground acceleration a_g (m/s^2).
    periods : float or (p,) array_like
        Oscillator periods T (s), finite and >= 0. T = 0 stands for a rigid
        oscillator: sd = sv = 0 and sa = the PGA.
    damping : float, optional
        Damping ratio xi of the oscillators (dimensionless), in [0, 1);
        default 0.05 (5 %).

    Returns
    -------
    ResponseSpectrum
        ``sd`` (m), ``sv = omega sd`` (m/s), ``sa = omega^2 sd`` (m/s^2,
        pseudo-spectral acceleration) at each period.

    Raises
    ------
    TypeError
        If `motion` is not a `GroundMotion`, or `periods` / `damping` are not
        real numbers.
    ValueError
        If a period is negative or not finite, `periods` is empty or not
        1-D, or `damping` is outside [0, 1).

    See Also
    --------
    record_suite : scales the motions of a suite to a spectral acceleration.
    GroundMotion

    Notes
    -----
    The recurrence has no time-step error for the piecewise-linear
    excitation; the peak is taken over the samples t_k = k dt only, so for
    periods shorter than a few dt it can miss the peak between samples.

    Examples
    --------
    >>> import modalctl
    >>> gm = modalctl.near_fault_substitute()
    >>> rs = modalctl.response_spectrum(gm, [0.0, 0.5, 1.0])
    >>> rs.sa.shape, round(float(rs.sa[0] / gm.pga), 12)
    ((3,), 1.0)
    """
    if not isinstance(motion, GroundMotion):
        raise TypeError(f"motion must be a GroundMotion, got "
                        f"{type(motion).__name__}")
    T = _check_periods(periods)
    xi = _check_damping(damping)
    sd = np.zeros(T.size)
    flexible = T > 0
    omega = np.zeros(T.size)
    omega[flexible] = 2.0 * np.pi / T[flexible]
    if np.any(flexible):
        sd[flexible] = _peak_displacements(motion.acceleration, motion.dt,
                                           omega[flexible], xi)
    sv = omega * sd
    sa = omega * sv
    sa[~flexible] = motion.pga
    for arr in (sd, sv, sa):
        arr.flags.writeable = False
    return ResponseSpectrum(T, xi, sd, sv, sa, motion.name)
