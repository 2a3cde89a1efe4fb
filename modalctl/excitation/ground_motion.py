"""Ground-motion records and synthetic earthquake excitations.

`GroundMotion` holds a uniformly sampled ground acceleration a_g(t), the
input of the paper's Eq. (1). The generators below produce synthetic
records by the spectral representation method of Shinozuka:

* `band_limited_white_noise` -- stationary, nearly Gaussian noise with a
  flat two-sided power spectral density S0 between `f_min` and `f_max`
  (tapered at both ends, see below);
* `kanai_tajimi` -- Kanai-Tajimi filtered white noise (a soil layer on
  bedrock), optionally modulated by a `jennings_envelope`;
* `near_fault_substitute` -- a clearly named synthetic stand-in for the
  Northridge 1994 Rinaldi record of the paper, which cannot be shipped.

The spectral sum does not vanish at t = 0: a stationary record would start
with a step of the ground acceleration from rest (seed 0 of the paper's
noise: -1.21 m/s^2 at t = 0). Records without an envelope are therefore
tapered: the first and last `DEFAULT_TAPER` = 1 s are multiplied by a
raised-cosine (half-cosine) ramp, w(t) = (1 - cos(pi t / T)) / 2 for
0 <= t < T and its mirror image at the end (T at most half the record), so
that a_g is 0 at both ends and rises smoothly; ``taper=`` sets T (s) and
``taper=0`` or ``None`` turns it off. Records with an envelope (which itself
starts at 0) are not tapered by default. The taper lowers the mean responses
of Table 1 by 0.6-2.6 % and its reductions by less than 0.9 percentage points
(seeds 0-99 of 20 s; docs/errata.md has the table).

All quantities are SI: time in s, acceleration in m/s^2, frequencies in Hz
(``f_*``) or rad/s (``omega_*``), and power spectral densities two-sided in
m^2/s^3 per rad/s (that is (m/s^2)^2 / (rad/s)). Records read from files are
in `modalctl.excitation.records`.
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass
from fractions import Fraction
from functools import partial
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import resample_poly

from .._core.exceptions import ModalctlWarning
from .._core.validation import check_scalar

__all__ = ["G", "GroundMotion", "band_limited_white_noise", "kanai_tajimi",
           "kanai_tajimi_psd", "jennings_envelope", "near_fault_substitute",
           "DEFAULT_TAPER", "MAX_SAMPLES"]

#: Standard acceleration of gravity (m/s^2).
G = 9.80665

#: Default length (s) of the raised-cosine ramps at both ends of synthetic
#: records without an envelope (see `band_limited_white_noise`).
DEFAULT_TAPER = 1.0

#: Most samples a generated or resampled record may have (8e8 bytes per
#: array; 11.6 days at 0.01 s): a mistyped dt must fail with a clear error,
#: not with a MemoryError after minutes.
MAX_SAMPLES = 100_000_000

# No temporary array built while summing the spectral representation may
# exceed this many bytes (a full N x n_samples cosine table can be GBs).
_MAX_TEMP_BYTES = 50_000_000

# Resampling uses a polyphase filter only when dt_old/dt_new is this close to
# a fraction with denominator <= _MAX_DENOMINATOR; otherwise the time grid
# would drift and linear interpolation is used instead.
_MAX_DENOMINATOR = 1000
_RATIO_RTOL = 1e-9


# ---------------------------------------------------------------------------
# argument checks

# The package's scalar checks (_core.validation), as ground motions word them:
# numbers only (no bools, strings or 0-d arrays), bounds in words with units.
_check_real = partial(check_scalar, strict=True)
_check_positive = partial(check_scalar, bound="positive", strict=True)
_check_nonnegative = partial(check_scalar, bound="non-negative", strict=True)


def _check_str(value: Any, name: str) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a str, got {type(value).__name__}")
    return value


def _as_time_array(t: ArrayLike, name: str = "t") -> np.ndarray:
    try:
        arr = np.asarray(t, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a number or an array of real "
                        f"numbers (s): {exc}") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite values (s)")
    return arr


def _join(prefix: str, suffix: str, sep: str = ", ") -> str:
    return f"{prefix}{sep}{suffix}" if prefix else suffix


# ---------------------------------------------------------------------------
# the record

@dataclass(frozen=True, eq=False, repr=False)
class GroundMotion:
    """A uniformly sampled ground-acceleration record a_g(t).

    Parameters
    ----------
    dt : float
        Sampling interval (s), finite and positive.
    acceleration : (n,) array_like
        Ground acceleration (m/s^2) at times 0, dt, ..., (n-1) dt; finite,
        at least 2 samples. A read-only private copy is stored.
    name : str, optional
        Short name of the record, e.g. ``"RRS228"``.
    source : str, optional
        Where the record came from: a file path, or ``"synthetic: ..."``
        with the generator and its parameters.

    Attributes
    ----------
    time : (n,) ndarray
        Sample times (s), ``arange(n) * dt``.
    n_samples : int
        Number of samples n.
    duration : float
        Record length (n - 1) dt (s).
    pga : float
        Peak ground acceleration max |a_g| (m/s^2).
    pga_g : float
        Peak ground acceleration in units of g = 9.80665 m/s^2.

    Raises
    ------
    TypeError
        If `dt` is not a real number, `acceleration` is not numeric, or
        `name` / `source` are not strings.
    ValueError
        If `dt` is not finite and positive (or so small that 1/dt
        overflows), or `acceleration` is not 1-D, has fewer than 2 samples
        or contains NaN or inf.

    See Also
    --------
    read_record : a recorded motion from a file.
    band_limited_white_noise, kanai_tajimi, near_fault_substitute : synthetic motions.

    Examples
    --------
    >>> import numpy as np
    >>> gm = GroundMotion(0.01, np.sin(2 * np.pi * np.arange(501) * 0.01),
    ...                   name="sine")
    >>> gm
    GroundMotion(name='sine', dt=0.01 s, n=501, duration=5.00 s, PGA=1 m/s^2 (0.102 g))
    >>> gm.scaled_to_pga(0.3, units="g").pga_g
    0.3
    """

    dt: float
    acceleration: np.ndarray
    name: str = ""
    source: str = ""

    def __post_init__(self):
        dt = _check_positive(self.dt, "dt", " s")
        if not math.isfinite(1.0 / dt):
            raise ValueError(f"dt = {dt:g} s is too small: the sampling rate "
                             f"1/dt overflows")
        if np.iscomplexobj(self.acceleration):
            raise TypeError("acceleration must be real (m/s^2), got a "
                            "complex array")
        try:
            acc = np.array(self.acceleration, dtype=float, copy=True)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"acceleration must be a 1-D array of real "
                            f"numbers (m/s^2): {exc}") from None
        if acc.ndim != 1:
            raise ValueError(f"acceleration must be 1-D, got shape "
                             f"{acc.shape}")
        if acc.size < 2:
            raise ValueError(f"acceleration must have at least 2 samples, "
                             f"got {acc.size}")
        bad = np.flatnonzero(~np.isfinite(acc))
        if bad.size:
            raise ValueError(f"acceleration must be finite: sample "
                             f"{bad[0]} is {acc[bad[0]]}")
        if not math.isfinite((acc.size - 1) * dt):
            raise ValueError(f"duration (n - 1) * dt overflows: n = "
                             f"{acc.size}, dt = {dt:g} s")
        _check_str(self.name, "name")
        _check_str(self.source, "source")
        acc.flags.writeable = False
        # frozen dataclass: normalised values must be set behind its back
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "acceleration", acc)

    # -- derived quantities ------------------------------------------------

    @property
    def n_samples(self) -> int:
        """Number of samples n."""
        return int(self.acceleration.size)

    @property
    def time(self) -> np.ndarray:
        """Sample times ``arange(n) * dt`` (s)."""
        return np.arange(self.n_samples) * self.dt

    @property
    def duration(self) -> float:
        """Record length (n - 1) dt (s)."""
        return (self.n_samples - 1) * self.dt

    @property
    def pga(self) -> float:
        """Peak ground acceleration max |a_g| (m/s^2)."""
        return float(np.max(np.abs(self.acceleration)))

    @property
    def pga_g(self) -> float:
        """Peak ground acceleration in g (g = 9.80665 m/s^2)."""
        return self.pga / G

    def to_array(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the record as arrays.

        Returns
        -------
        t : (n,) ndarray
            Sample times (s).
        a : (n,) ndarray
            Ground acceleration (m/s^2), a writable copy.
        """
        return self.time, self.acceleration.copy()

    # -- transformations ---------------------------------------------------

    def scaled(self, factor: float) -> GroundMotion:
        """Return the record multiplied by `factor`.

        Parameters
        ----------
        factor : float
            Dimensionless scale factor (finite; negative flips polarity).

        Returns
        -------
        GroundMotion
            New record with acceleration ``factor * a_g`` (m/s^2).

        Raises
        ------
        TypeError, ValueError
            If `factor` is not a finite real number.

        Examples
        --------
        >>> gm = GroundMotion(0.01, [0.0, 1.0, -2.0])
        >>> gm.scaled(0.5).pga
        1.0
        """
        factor = _check_real(factor, "factor")
        return GroundMotion(self.dt, factor * self.acceleration,
                            name=_join(self.name, f"x{factor:.4g}"),
                            source=_join(self.source,
                                         f"scaled by {factor:.6g}", "; "))

    def scaled_to_pga(self, pga: float, *,
                      units: str = "m/s2") -> GroundMotion:
        """Return the record scaled so that its PGA equals `pga`.

        Parameters
        ----------
        pga : float
            Target peak ground acceleration, positive, in `units`.
        units : {"m/s2", "g"}, optional
            Units of `pga`: m/s^2 (default) or g = 9.80665 m/s^2.

        Returns
        -------
        GroundMotion
            New record with max |a_g| = `pga` (acceleration in m/s^2).

        Raises
        ------
        ValueError
            If `pga` is not positive and finite, `units` is unknown, or the
            record is identically zero (it cannot be scaled).

        Examples
        --------
        >>> gm = GroundMotion(0.01, [0.0, 1.0, -2.0])
        >>> round(gm.scaled_to_pga(0.5, units="g").pga, 6)
        4.903325
        """
        pga = _check_positive(pga, "pga")
        if units == "m/s2":
            target, label = pga, f"{pga:.4g} m/s^2"
        elif units == "g":
            target, label = pga * G, f"{pga:.4g} g"
        else:
            raise ValueError(f"units must be 'm/s2' or 'g', got {units!r}")
        current = self.pga
        if current == 0.0:
            raise ValueError("cannot scale an all-zero record to a PGA")
        factor = target / current
        return GroundMotion(self.dt, self.acceleration * factor,
                            name=_join(self.name, f"scaled to {label}"),
                            source=_join(self.source,
                                         f"scaled by {factor:.6g} to PGA "
                                         f"{label}", "; "))

    def truncated(self, duration: float | None = None, *,
                  start: float = 0.0) -> GroundMotion:
        """Return the part of the record from `start` to `start + duration`.

        Samples at times t with start <= t <= start + duration are kept (to
        a tolerance of 1e-6 dt), and the new record's time origin is moved
        to the first kept sample.

        Parameters
        ----------
        duration : float, optional
            Length of the kept window (s), positive. Default: up to the end.
        start : float, optional
            Start of the window (s), default 0.

        Returns
        -------
        GroundMotion
            The windowed record (acceleration in m/s^2).

        Raises
        ------
        ValueError
            If the window is not inside the record [0, self.duration] or
            keeps fewer than 2 samples.

        Examples
        --------
        >>> import numpy as np
        >>> gm = GroundMotion(0.01, np.ones(2001))
        >>> gm.truncated(15.0).duration
        15.0
        """
        start = _check_nonnegative(start, "start", " s")
        tol = 1e-6 * self.dt
        if start > self.duration + tol:
            raise ValueError(f"start = {start:g} s is after the end of the "
                             f"record ({self.duration:g} s)")
        if duration is None:
            end = self.duration
        else:
            duration = _check_positive(duration, "duration", " s")
            end = start + duration
            if end > self.duration + tol:
                raise ValueError(
                    f"start + duration = {end:g} s is past the end of the "
                    f"record ({self.duration:g} s)")
        i0 = math.ceil(start / self.dt - 1e-6)
        i1 = min(math.floor(end / self.dt + 1e-6), self.n_samples - 1)
        if i1 - i0 + 1 < 2:
            raise ValueError(f"the window [{start:g}, {end:g}] s keeps fewer "
                             f"than 2 samples (dt = {self.dt:g} s)")
        window = f"{i0 * self.dt:g}-{i1 * self.dt:g} s"
        return GroundMotion(self.dt, self.acceleration[i0:i1 + 1],
                            name=_join(self.name, f"[{window}]"),
                            source=_join(self.source, f"truncated to {window}",
                                         "; "))

    def resampled(self, dt: float) -> GroundMotion:
        """Return the record resampled to a new sampling interval.

        When dt_old / dt_new is (to a relative 1e-9) a fraction up/down with
        denominator at most 1000, the record is resampled band-limited with
        `scipy.signal.resample_poly` (a polyphase FIR filter that also
        removes content above the new Nyquist frequency when downsampling;
        the record is taken as zero outside its ends). Otherwise it is
        linearly interpolated, which is noted in `source`; when this
        downsamples, there is no anti-alias filter and a `ModalctlWarning` is
        issued. The new record keeps the samples inside [0, duration].

        Parameters
        ----------
        dt : float
            New sampling interval (s), positive.

        Returns
        -------
        GroundMotion
            The resampled record (acceleration in m/s^2).

        Raises
        ------
        ValueError
            If `dt` is not positive and finite, or the record would have
            fewer than 2 samples (dt longer than the record) or more than
            `MAX_SAMPLES`.

        Warns
        -----
        ModalctlWarning
            If linear interpolation is used to downsample.

        Examples
        --------
        >>> import numpy as np
        >>> gm = GroundMotion(0.01, np.sin(2 * np.pi * np.arange(1001) * 0.01))
        >>> gm.resampled(0.005).n_samples
        2001
        """
        dt = _check_positive(dt, "dt", " s")
        ratio = self.dt / dt  # new samples per old sample
        if not (self.n_samples - 1) * ratio + 1 <= MAX_SAMPLES:
            raise ValueError(
                f"resampling to dt = {dt:g} s gives more than MAX_SAMPLES = "
                f"{MAX_SAMPLES:.0e} samples for a {self.duration:g} s record")
        # tolerance: (n-1) * ratio should be an integer when dt divides evenly
        n_new = math.floor((self.n_samples - 1) * ratio + 1e-6) + 1
        if n_new < 2:
            raise ValueError(f"resampling to dt = {dt:g} s leaves fewer than "
                             f"2 samples in a {self.duration:g} s record")
        frac = Fraction(ratio).limit_denominator(_MAX_DENOMINATOR)
        if (frac.numerator > 0
                and abs(float(frac) - ratio) <= _RATIO_RTOL * ratio):
            up, down = frac.numerator, frac.denominator
            acc = resample_poly(self.acceleration, up, down)[:n_new]
            how = f"resampled to dt={dt:g} s (polyphase filter, up={up}, " \
                  f"down={down})"
        else:
            t_new = np.arange(n_new) * dt
            acc = np.interp(t_new, self.time, self.acceleration)
            how = (f"resampled to dt={dt:g} s by linear interpolation (note: "
                   f"dt ratio {ratio:.6g} is not a simple fraction)")
            if dt > self.dt:
                warnings.warn(
                    f"resampling from dt={self.dt:g} s to dt={dt:g} s by "
                    f"linear interpolation: no anti-alias filter, content "
                    f"above {0.5 / dt:g} Hz aliases", ModalctlWarning,
                    stacklevel=2)
        return GroundMotion(dt, acc, name=_join(self.name, f"dt={dt:g} s"),
                            source=_join(self.source, how, "; "))

    # -- dunder ------------------------------------------------------------

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GroundMotion):
            return NotImplemented
        return (self.dt == other.dt and self.name == other.name
                and self.source == other.source
                and np.array_equal(self.acceleration, other.acceleration))

    __hash__ = None  # mutable-looking array content: not hashable

    def __repr__(self) -> str:
        return (f"GroundMotion(name={self.name!r}, dt={self.dt:g} s, "
                f"n={self.n_samples}, duration={self.duration:.2f} s, "
                f"PGA={self.pga:.3g} m/s^2 ({self.pga_g:.3g} g))")


# ---------------------------------------------------------------------------
# spectral representation

def _check_duration_dt(duration: Any, dt: Any) -> tuple[float, float, int]:
    duration = _check_positive(duration, "duration", " s")
    dt = _check_positive(dt, "dt", " s")
    if dt > duration:
        raise ValueError(f"dt = {dt:g} s must not exceed duration = "
                         f"{duration:g} s")
    if not duration / dt + 1 <= MAX_SAMPLES:
        raise ValueError(f"duration = {duration:g} s at dt = {dt:g} s gives "
                         f"more than MAX_SAMPLES = {MAX_SAMPLES:.0e} samples")
    # tolerance so that e.g. 15 s at 0.01 s gives 1501 samples, not 1500
    n = math.floor(duration / dt + 1e-6) + 1
    return duration, dt, n


def _check_nyquist(f_max: float, dt: float) -> None:
    nyquist = 0.5 / dt
    if f_max >= nyquist:
        raise ValueError(f"f_max = {f_max:g} Hz must be below the Nyquist "
                         f"frequency 1/(2 dt) = {nyquist:g} Hz")


def _check_taper(taper: Any) -> float:
    """Return the ramp length (s) of `taper`: a number >= 0 or None (0)."""
    if taper is None:
        return 0.0
    return _check_nonnegative(taper, "taper", " s")


def _taper_window(n: int, dt: float, taper: float) -> np.ndarray | None:
    """Raised-cosine ramps of length `taper` (s) at both ends of n samples.

    w = (1 - cos(pi t / T)) / 2 for t < T, 1 in the middle, mirrored at the
    end, with T = min(taper, duration / 2); None when T = 0. w is 0 at the
    first and last sample and has a continuous slope where the ramps meet
    the plateau.
    """
    ramp = min(taper, 0.5 * (n - 1) * dt)
    if ramp <= 0:
        return None
    t = np.arange(n) * dt
    w = np.ones(n)
    rising = t < ramp
    w[rising] = 0.5 * (1.0 - np.cos(np.pi * t[rising] / ramp))
    return np.minimum(w, w[::-1])  # the same ramp, mirrored, at the end


def _apply_taper(acc: np.ndarray, n: int, dt: float, taper: float) -> np.ndarray | None:
    """Multiply `acc` in place by `_taper_window`; return the window (None: none)."""
    window = _taper_window(n, dt, taper)
    if window is not None:
        acc *= window
        acc += 0.0  # -0.0 where w = 0 would print as "-0"
    return window


def _taper_text(window: np.ndarray | None, taper: float, n: int,
                dt: float) -> str:
    if window is None:
        return "no taper"
    return (f"raised-cosine taper {min(taper, 0.5 * (n - 1) * dt):g} s at "
            f"each end")


def _n_frequencies(n_frequencies: Any, duration: float, f_min: float,
                   f_max: float) -> int:
    if n_frequencies is None:
        # period of the sum is 2 pi / d_omega = N / (f_max - f_min) s; make
        # it at least twice the record so the record does not repeat
        return max(1024, math.ceil(2.0 * duration * (f_max - f_min)))
    if isinstance(n_frequencies, bool) or not isinstance(n_frequencies,
                                                         numbers.Integral):
        raise TypeError(f"n_frequencies must be an int, got "
                        f"{type(n_frequencies).__name__}")
    n_frequencies = int(n_frequencies)
    if n_frequencies < 1:
        raise ValueError(f"n_frequencies must be at least 1, got "
                         f"{n_frequencies}")
    period = n_frequencies / (f_max - f_min)
    if period < duration:
        warnings.warn(f"n_frequencies = {n_frequencies} makes the simulated "
                      f"record periodic with period {period:g} s, shorter "
                      f"than duration = {duration:g} s", ModalctlWarning,
                      stacklevel=3)
    return n_frequencies


def _spectral_sum(amplitudes: np.ndarray, omegas: np.ndarray,
                  phases: np.ndarray, dt: float, n: int) -> np.ndarray:
    """Return sum_k amplitudes_k cos(omegas_k t + phases_k), t = arange(n) dt.

    Summing the N x n cosine table directly costs N n cosines. Writing t =
    t_b + tau_j (block start plus offset in a block of B samples),

        cos(w t_b + p + w tau) = cos(w t_b + p) cos(w tau)
                                 - sin(w t_b + p) sin(w tau),

    needs only N (n/B + B) cosines and sines and turns the sum into two
    matrix products; frequencies are processed in chunks so that no
    temporary other than the (record-sized) products exceeds
    _MAX_TEMP_BYTES.
    """
    block = max(1, math.isqrt(n))
    n_blocks = -(-n // block)
    t_block = np.arange(n_blocks) * (block * dt)
    tau = np.arange(block) * dt
    out = np.zeros((n_blocks, block))
    f_chunk = max(1, _MAX_TEMP_BYTES // (8 * max(n_blocks, block)))
    for j in range(0, omegas.size, f_chunk):
        w = omegas[j:j + f_chunk]
        a = amplitudes[j:j + f_chunk]
        arg = np.multiply.outer(t_block, w)
        arg += phases[j:j + f_chunk]
        cos_b, sin_b = a * np.cos(arg), a * np.sin(arg)
        del arg
        arg = np.multiply.outer(w, tau)
        out += cos_b @ np.cos(arg)
        out -= sin_b @ np.sin(arg)
    return out.ravel()[:n]


def _simulate(psd: Callable[[np.ndarray], np.ndarray], omega_l: float,
              omega_u: float, n_freq: int, dt: float, n: int,
              seed: Any) -> np.ndarray:
    """Shinozuka's spectral representation (paper Eq. 30) of a 2-sided PSD."""
    d_omega = (omega_u - omega_l) / n_freq
    omegas = omega_l + (np.arange(n_freq) + 0.5) * d_omega
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0.0, 2.0 * np.pi, n_freq)
    # a_k ~ N(0, 4 S(omega_k) d_omega): E[a_k^2 cos^2] = 2 S d_omega, the
    # power of the two bands of width d_omega around +omega_k and -omega_k
    sigma = np.sqrt(4.0 * psd(omegas) * d_omega)
    amplitudes = sigma * rng.standard_normal(n_freq)
    return _spectral_sum(amplitudes, omegas, phases, dt, n)


def band_limited_white_noise(S0: float, f_max: float, duration: float,
                             dt: float, *, f_min: float = 0.0,
                             n_frequencies: int | None = None,
                             seed: Any = None,
                             taper: float | None = DEFAULT_TAPER
                             ) -> GroundMotion:
    """Band-limited white noise ground acceleration (stationary between its tapers).

    The record is simulated by Shinozuka's spectral representation (the
    paper's Eq. 30)

        a_g(t) = sum_{k=0}^{N-1} a_k cos(omega_k t + phi_k),

    with omega_l = 2 pi f_min, omega_u = 2 pi f_max, d_omega = (omega_u -
    omega_l) / N, omega_k = omega_l + (k + 1/2) d_omega, phases phi_k uniform
    on [0, 2 pi) and amplitudes a_k ~ Normal(0, 4 S0 d_omega). The two-sided
    PSD is then S0 for omega_l < |omega| < omega_u and zero elsewhere, and the
    variance is 2 S0 (omega_u - omega_l). With many terms the process is
    close to Gaussian. The record is then tapered at both ends (see
    `taper`) so that it starts and ends at rest, a_g = 0.

    Parameters
    ----------
    S0 : float
        Two-sided power spectral density (m^2/s^3 per rad/s), positive.
    f_max : float
        Upper band edge (Hz); must be below the Nyquist frequency 1/(2 dt).
    duration : float
        Record length (s); the record has floor(duration/dt) + 1 samples.
    dt : float
        Sampling interval (s).
    f_min : float, optional
        Lower band edge (Hz), 0 <= f_min < f_max; default 0.
    n_frequencies : int, optional
        Number N of frequency intervals. Default: enough for the record not
        to repeat within twice its duration, ``max(1024, ceil(2 duration
        (f_max - f_min)))``. A smaller N whose period N / (f_max - f_min) is
        shorter than `duration` gives a `ModalctlWarning`.
    seed : int, numpy.random.Generator or None, optional
        Seed for `numpy.random.default_rng`; the same seed gives the same
        record.
    taper : float or None, optional
        Length T (s) of the raised-cosine ramps w(t) = (1 - cos(pi t / T)) / 2
        that multiply the start of the record and, mirrored, its end;
        default `DEFAULT_TAPER` = 1 s, at most half the record. 0 or None:
        no taper (the record starts with a step from rest).

    Returns
    -------
    GroundMotion
        The simulated ground acceleration (m/s^2).

    Raises
    ------
    TypeError
        If an argument has the wrong type.
    ValueError
        If `S0`, `duration` or `dt` are not positive and finite, `dt`
        exceeds `duration`, the record would have more than `MAX_SAMPLES`
        samples, the band is empty, `f_max` is not below the Nyquist
        frequency or `taper` is negative or not finite.

    See Also
    --------
    kanai_tajimi : filtered (coloured) noise.
    near_fault_substitute : a pulse-like motion.

    Notes
    -----
    The generator ``numpy.random.default_rng(seed)`` first draws the N phases
    and then the N standard normal variates of the amplitudes, so a record
    can be rebuilt term by term. The sum is evaluated exactly (to rounding)
    in blocks; apart from arrays the size of the record, no temporary
    exceeds about 50 MB.

    Examples
    --------
    >>> gm = band_limited_white_noise(0.0159, 10.0, 20.0, 0.01, seed=1)
    >>> gm.n_samples, gm.name
    (2001, 'band-limited white noise S0=0.0159 m^2/s^3, 0-10 Hz, seed=1')
    """
    S0 = _check_positive(S0, "S0", " m^2/s^3")
    f_max = _check_positive(f_max, "f_max", " Hz")
    f_min = _check_nonnegative(f_min, "f_min", " Hz")
    if f_min >= f_max:
        raise ValueError(f"f_min = {f_min:g} Hz must be below f_max = "
                         f"{f_max:g} Hz")
    duration, dt, n = _check_duration_dt(duration, dt)
    _check_nyquist(f_max, dt)
    taper = _check_taper(taper)
    n_freq = _n_frequencies(n_frequencies, duration, f_min, f_max)
    acc = _simulate(lambda w: np.full(w.shape, S0), 2 * np.pi * f_min,
                    2 * np.pi * f_max, n_freq, dt, n, seed)
    window = _apply_taper(acc, n, dt, taper)
    band = f"{f_min:g}-{f_max:g} Hz"
    return GroundMotion(
        dt, acc,
        name=f"band-limited white noise S0={S0:.3g} m^2/s^3, {band}, "
             f"seed={seed}",
        source=f"synthetic: spectral representation (Shinozuka), two-sided "
               f"S0={S0:.6g} m^2/s^3 per rad/s on {band}, N={n_freq} "
               f"frequencies, duration={duration:g} s, dt={dt:g} s, "
               f"{_taper_text(window, taper, n, dt)}, seed={seed}")


def kanai_tajimi_psd(omega: ArrayLike, S0: float, omega_g: float,
                     xi_g: float) -> np.ndarray:
    """Two-sided Kanai-Tajimi power spectral density of ground acceleration.

        S(omega) = S0 (omega_g^4 + 4 xi_g^2 omega_g^2 omega^2)
                   / ((omega_g^2 - omega^2)^2 + 4 xi_g^2 omega_g^2 omega^2)

    is the PSD of the absolute acceleration of a SDOF soil filter (frequency
    omega_g, damping ratio xi_g) driven by bedrock white noise of two-sided
    PSD S0.

    Parameters
    ----------
    omega : array_like
        Circular frequencies (rad/s).
    S0 : float
        Bedrock white-noise two-sided PSD (m^2/s^3 per rad/s), positive.
    omega_g : float
        Soil frequency (rad/s), positive.
    xi_g : float
        Soil damping ratio (dimensionless), positive.

    Returns
    -------
    ndarray
        S(omega) (m^2/s^3 per rad/s), same shape as `omega`.

    Raises
    ------
    ValueError
        If a parameter is not positive and finite or `omega` is not finite.

    See Also
    --------
    kanai_tajimi : a motion with this spectral density.

    Examples
    --------
    >>> float(kanai_tajimi_psd(0.0, 0.01, 15.6, 0.6))
    0.01
    """
    S0 = _check_positive(S0, "S0", " m^2/s^3")
    omega_g = _check_positive(omega_g, "omega_g", " rad/s")
    xi_g = _check_positive(xi_g, "xi_g")
    w2 = _as_time_array(omega, "omega") ** 2
    wg2 = omega_g ** 2
    damping_term = 4.0 * xi_g ** 2 * wg2 * w2
    return S0 * (wg2 ** 2 + damping_term) / ((wg2 - w2) ** 2 + damping_term)


def jennings_envelope(t: ArrayLike, t_rise: float, t_strong: float,
                      decay: float) -> np.ndarray:
    """Jennings-type amplitude envelope of a non-stationary record.

        e(t) = (t / t_rise)^2                  for 0 <= t < t_rise,
               1                               for t_rise <= t <= t_2,
               exp(-decay (t - t_2))           for t > t_2,

    with t_2 = t_rise + t_strong,

    and 0 for t < 0 (Jennings, Housner and Tsai, 1968).

    Parameters
    ----------
    t : array_like
        Times (s).
    t_rise : float
        Length of the quadratic build-up (s), >= 0.
    t_strong : float
        Length of the strong-motion plateau (s), >= 0.
    decay : float
        Exponential decay rate of the coda (1/s), >= 0.

    Returns
    -------
    ndarray
        Envelope values in [0, 1] (dimensionless), same shape as `t`.

    Raises
    ------
    ValueError
        If a parameter is negative or not finite.

    Examples
    --------
    >>> jennings_envelope([0.0, 1.0, 2.0, 6.0], 2.0, 3.0, 0.5).tolist()
    [0.0, 0.25, 1.0, 0.6065306597126334]
    """
    t = _as_time_array(t)
    t1 = _check_nonnegative(t_rise, "t_rise", " s")
    t2 = t1 + _check_nonnegative(t_strong, "t_strong", " s")
    decay = _check_nonnegative(decay, "decay", " 1/s")
    env = np.zeros(t.shape)
    if t1 > 0:
        rise = (t >= 0) & (t < t1)
        env[rise] = (t[rise] / t1) ** 2
    env[(t >= t1) & (t <= t2)] = 1.0
    coda = t > t2
    env[coda] = np.exp(-decay * (t[coda] - t2))
    return env


def _envelope_values(envelope: Any, t: np.ndarray) -> tuple[np.ndarray, str]:
    if callable(envelope):
        values = np.asarray(envelope(t), dtype=float)
        if values.shape != t.shape:
            raise ValueError(f"envelope(t) must return an array of shape "
                             f"{t.shape}, got {values.shape}")
        if not np.all(np.isfinite(values)):
            raise ValueError("envelope(t) must return finite values")
        name = getattr(envelope, "__name__", type(envelope).__name__)
        return values, f"envelope {name}"
    if isinstance(envelope, (tuple, list)):
        if len(envelope) != 3:
            raise ValueError(f"envelope must be a (t_rise, t_strong, decay) "
                             f"tuple, got {len(envelope)} values")
        t_rise, t_strong, decay = envelope
        return (jennings_envelope(t, t_rise, t_strong, decay),
                f"Jennings envelope t_rise={float(t_rise):g} s, "
                f"t_strong={float(t_strong):g} s, decay={float(decay):g} 1/s")
    raise TypeError(f"envelope must be None, a (t_rise, t_strong, decay) "
                    f"tuple or a callable of t, got {type(envelope).__name__}")


def kanai_tajimi(S0: float, duration: float, dt: float, *,
                 omega_g: float = 15.6, xi_g: float = 0.6, seed: Any = None,
                 f_max: float | None = None,
                 envelope: tuple[float, float, float]
                 | Callable[[np.ndarray], ArrayLike] | None = None,
                 taper: float | None | str = "auto") -> GroundMotion:
    """Kanai-Tajimi filtered white-noise ground acceleration.

    The ground acceleration is the absolute acceleration of a SDOF soil
    filter (frequency `omega_g`, damping ratio `xi_g`) on bedrock shaken by
    white noise of two-sided PSD `S0`. It is simulated by the spectral
    representation (see `band_limited_white_noise`) with the PSD
    `kanai_tajimi_psd` on 0 < |omega| < 2 pi f_max, amplitudes a_k ~ Normal(0,
    4 S(omega_k) d_omega) and N = max(1024, ceil(2 duration f_max))
    frequencies, then optionally multiplied by an envelope e(t). A record
    without an envelope is tapered at both ends by default (see `taper`).

    Parameters
    ----------
    S0 : float
        Bedrock white-noise two-sided PSD (m^2/s^3 per rad/s), positive.
    duration : float
        Record length (s).
    dt : float
        Sampling interval (s).
    omega_g : float, optional
        Soil frequency (rad/s), default 15.6 (firm soil).
    xi_g : float, optional
        Soil damping ratio (dimensionless), default 0.6.
    seed : int, numpy.random.Generator or None, optional
        Seed for `numpy.random.default_rng`.
    f_max : float, optional
        Cut-off frequency (Hz) of the simulation; default min(25 Hz,
        0.45 / dt). Must be below the Nyquist frequency 1/(2 dt).
    envelope : None, (t_rise, t_strong, decay) tuple or callable, optional
        None (default) gives a stationary record; a tuple gives
        `jennings_envelope` with those parameters (s, s, 1/s); a callable is
        called with the time array (s) and must return an array of the same
        shape.
    taper : float, None or "auto", optional
        Length T (s) of the raised-cosine ramps at both ends, as in
        `band_limited_white_noise` (at most half the record); 0 or None: no
        taper. "auto" (default): `DEFAULT_TAPER` = 1 s when `envelope` is
        None, no taper when an envelope is given.

    Returns
    -------
    GroundMotion
        The simulated ground acceleration (m/s^2).

    Raises
    ------
    TypeError
        If an argument has the wrong type.
    ValueError
        If a parameter is out of range (`dt` not positive and finite or
        longer than `duration`, more than `MAX_SAMPLES` samples, `taper`
        negative) or `f_max` is not below Nyquist.

    See Also
    --------
    kanai_tajimi_psd : its spectral density.
    band_limited_white_noise : white noise.

    Examples
    --------
    >>> gm = kanai_tajimi(0.01, 20.0, 0.01, seed=3, envelope=(2.0, 8.0, 0.3))
    >>> gm.n_samples
    2001
    """
    S0 = _check_positive(S0, "S0", " m^2/s^3")
    omega_g = _check_positive(omega_g, "omega_g", " rad/s")
    xi_g = _check_positive(xi_g, "xi_g")
    duration, dt, n = _check_duration_dt(duration, dt)
    if f_max is None:
        f_max = min(25.0, 0.45 / dt)
    else:
        f_max = _check_positive(f_max, "f_max", " Hz")
        _check_nyquist(f_max, dt)
    if isinstance(taper, str):
        if taper != "auto":
            raise ValueError(f"taper must be a length in s, None or 'auto', "
                             f"got {taper!r}")
        taper = DEFAULT_TAPER if envelope is None else 0.0
    taper = _check_taper(taper)
    n_freq = _n_frequencies(None, duration, 0.0, f_max)
    t = np.arange(n) * dt
    env, env_text = (None, "stationary") if envelope is None else \
        _envelope_values(envelope, t)
    acc = _simulate(lambda w: kanai_tajimi_psd(w, S0, omega_g, xi_g), 0.0,
                    2 * np.pi * f_max, n_freq, dt, n, seed)
    if env is not None:
        acc *= env
    window = _apply_taper(acc, n, dt, taper)
    params = f"S0={S0:.3g} m^2/s^3, omega_g={omega_g:g} rad/s, xi_g={xi_g:g}"
    return GroundMotion(
        dt, acc,
        name=f"Kanai-Tajimi {params}, seed={seed}"
             + ("" if env is None else ", enveloped"),
        source=f"synthetic: Kanai-Tajimi spectral representation, two-sided "
               f"{params}, 0-{f_max:g} Hz, N={n_freq} frequencies, "
               f"duration={duration:g} s, dt={dt:g} s, {env_text}, "
               f"{_taper_text(window, taper, n, dt)}, seed={seed}")


# ---------------------------------------------------------------------------
# near-fault substitute for the paper's Rinaldi record

# Parameters of `near_fault_substitute`. They are chosen to look like a
# forward-directivity record, not fitted to the Rinaldi accelerogram.
_NF_OMEGA_G = 15.6           # rad/s, Kanai-Tajimi soil frequency
_NF_XI_G = 0.6               # Kanai-Tajimi soil damping ratio
_NF_ENVELOPE = (1.0, 4.0, 0.35)  # Jennings t_rise (s), t_strong (s),
                                 # decay (1/s)
_NF_PULSE_PERIOD = 1.0       # s, pulse period Tp = 1 / f_p
_NF_PULSE_GAMMA = 1.8        # pulse oscillatory character (> 1)
_NF_PULSE_NU = np.pi / 2     # rad, pulse phase (two-sided velocity pulse)
_NF_PULSE_PEAK_TIME = 3.0    # s, pulse centre t0
_NF_NOISE_WEIGHT = 0.6       # peak of noise part / peak of pulse part


def _mp_pulse_acceleration(t: np.ndarray, fp: float, gamma: float, nu: float,
                           t0: float) -> np.ndarray:
    """Acceleration of the Mavroeidis-Papageorgiou (2003) velocity pulse.

    With unit amplitude the velocity is v(t) = 1/2 [1 + cos(2 pi fp (t - t0)
    / gamma)] cos(2 pi fp (t - t0) + nu) for |t - t0| <= gamma / (2 fp), zero
    elsewhere; this returns dv/dt (1/s per unit velocity), which is
    continuous and vanishes at both ends of the pulse.
    """
    theta = 2 * np.pi * fp * (t - t0)
    inside = np.abs(theta / gamma) <= np.pi
    th = theta[inside]
    acc = np.zeros(t.shape)
    acc[inside] = -np.pi * fp * (np.sin(th / gamma) * np.cos(th + nu) / gamma
                                 + (1 + np.cos(th / gamma)) * np.sin(th + nu))
    return acc


def near_fault_substitute(pga: float = 0.58 * G, duration: float = 15.0,
                          dt: float = 0.01, *, seed: Any = 0) -> GroundMotion:
    """Synthetic near-fault record standing in for the paper's Rinaldi record.

    The paper excites its building with the Northridge 1994 Rinaldi record
    (PGA 0.58 g, 15 s), which cannot be shipped. This function builds a
    clearly named substitute; it is NOT the recorded motion. It is the sum of

    * a Kanai-Tajimi record (omega_g = 15.6 rad/s, xi_g = 0.6, up to
      min(25 Hz, 0.45/dt)) multiplied by a Jennings envelope with t_rise =
      1 s, t_strong = 4 s and decay = 0.35 1/s, normalised to a peak of 0.6;
    * the acceleration of a Mavroeidis-Papageorgiou (2003) velocity pulse
      with period Tp = 1.0 s, gamma = 1.8, nu = pi/2 and centre t0 = 3 s,
      normalised to a peak of 1,

    and the sum is scaled so that its PGA is exactly `pga`. To use the real
    record instead, read ``RRS228.AT2`` with `modalctl.read_record`
    and apply ``scaled_to_pga(0.58, units="g").truncated(15.0)``.

    Parameters
    ----------
    pga : float, optional
        Peak ground acceleration (m/s^2), default 0.58 g = 5.688 m/s^2.
    duration : float, optional
        Record length (s), default 15.
    dt : float, optional
        Sampling interval (s), default 0.01.
    seed : int, numpy.random.Generator or None, optional
        Seed of the Kanai-Tajimi part, default 0 (deterministic).

    Returns
    -------
    GroundMotion
        The substitute ground acceleration (m/s^2), named ``"substitute for
        Rinaldi (synthetic near-fault record, not the recorded motion)"``;
        its `source` lists the generation parameters.

    Raises
    ------
    ValueError
        If `pga`, `duration` or `dt` are not positive and finite.

    See Also
    --------
    read_record : the recorded motion it substitutes.
    band_limited_white_noise, kanai_tajimi

    Examples
    --------
    >>> gm = near_fault_substitute()
    >>> round(gm.pga_g, 12), round(gm.duration, 12)
    (0.58, 15.0)
    """
    pga = _check_positive(pga, "pga", " m/s^2")
    duration, dt, _ = _check_duration_dt(duration, dt)
    # the S0 of the noise is irrelevant: the part is normalised below
    noise = kanai_tajimi(1.0, duration, dt, omega_g=_NF_OMEGA_G,
                         xi_g=_NF_XI_G, seed=seed, envelope=_NF_ENVELOPE)
    t = noise.time
    pulse = _mp_pulse_acceleration(t, 1.0 / _NF_PULSE_PERIOD, _NF_PULSE_GAMMA,
                                   _NF_PULSE_NU, _NF_PULSE_PEAK_TIME)
    acc = _NF_NOISE_WEIGHT * noise.acceleration / noise.pga
    pulse_peak = np.max(np.abs(pulse))
    if pulse_peak > 0:  # the pulse lies outside very short records
        acc = acc + pulse / pulse_peak
    acc *= pga / np.max(np.abs(acc))
    t_rise, t_strong, decay = _NF_ENVELOPE
    return GroundMotion(
        dt, acc,
        name="substitute for Rinaldi (synthetic near-fault record, not the "
             "recorded motion)",
        source=(f"synthetic: Kanai-Tajimi noise (omega_g={_NF_OMEGA_G:g} "
                f"rad/s, xi_g={_NF_XI_G:g}, 0-{min(25.0, 0.45 / dt):g} Hz, "
                f"seed={seed}) x Jennings envelope (t_rise={t_rise:g} s, "
                f"t_strong={t_strong:g} s, decay={decay:g} 1/s), peak "
                f"{_NF_NOISE_WEIGHT:g}, + Mavroeidis-Papageorgiou velocity "
                f"pulse acceleration (Tp={_NF_PULSE_PERIOD:g} s, "
                f"gamma={_NF_PULSE_GAMMA:g}, nu={_NF_PULSE_NU:.4g} rad, "
                f"t0={_NF_PULSE_PEAK_TIME:g} s), peak 1; sum scaled to PGA "
                f"{pga:.6g} m/s^2 ({pga / G:.4g} g), duration={duration:g} s, "
                f"dt={dt:g} s; not the recorded Northridge 1994 Rinaldi "
                f"motion"))
