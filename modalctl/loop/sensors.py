"""Sensors: which plant outputs a controller measures, and how noisily.

A building's controller measures a few channels (floor accelerations
mostly), each with additive white noise. `sensors` names the channels as
the plant's outputs (``"a[2]"``, ``"z[9]"``, ``"v[4]"``, ``"drift[0]"``)
and gives each one a noise intensity S as a two-sided power spectral
density per rad/s, the convention of the ground-motion intensity S0:

.. math::

    E[n_k(t) n_k(t')] = 2 \\pi S_k \\delta(t - t'),

so that python-control's measurement covariance is RN = 2 pi diag(S).
Units of S: (m/s^2)^2 s for accelerometers, m^2 s for displacement and
drift sensors, (m/s)^2 s for velocity sensors. `psd_from_datasheet`
converts a datasheet's one-sided value per Hz (or its noise density per
sqrt(Hz)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .._core.signals import UNITS, parse_output, signal_names
from .._core.validation import readonly
from ..model.structure import Structure

__all__ = ["Sensors", "sensors", "psd_from_datasheet", "SENSOR_GROUPS"]

#: The plant outputs a sensor can measure: displacement, velocity, absolute
#: acceleration, interstory drift.
SENSOR_GROUPS = ("z", "v", "a", "drift")

_KIND = {"z": "displacement", "v": "velocity", "a": "acceleration",
         "drift": "drift"}


@dataclass(frozen=True, eq=False)
class Sensors:
    """Measured channels of a structure and their noise (see `sensors`).

    Attributes
    ----------
    channels : tuple of str
        The measured plant outputs in order, e.g. ``("a[2]", "a[5]")``;
        sensor k measures ``channels[k]`` and is the output ``y[k]``.
    noise : (p,) ndarray
        Two-sided noise PSD of each sensor per rad/s ((m/s^2)^2 s, m^2 s or
        (m/s)^2 s by channel kind).
    n : int
        DOFs of the structure the channels refer to.
    groups : tuple of str
        The group of each channel (``"z"``, ``"v"``, ``"a"``, ``"drift"``).
    indices : tuple of int
        The zero-based DOF (or story) of each channel.
    """

    channels: tuple
    noise: np.ndarray
    n: int
    groups: tuple
    indices: tuple

    @property
    def p(self) -> int:
        """Number of sensors."""
        return len(self.channels)

    @property
    def labels(self) -> list[str]:
        """The measured outputs' names ``y[0]`` ... ``y[p-1]``."""
        return signal_names("y", self.p)

    @property
    def noise_labels(self) -> list[str]:
        """The noise inputs' names ``noise[0]`` ... ``noise[p-1]``."""
        return signal_names("noise", self.p)

    @property
    def units(self) -> tuple[str, ...]:
        """SI unit of each sensor's measurement."""
        return tuple(UNITS[g] for g in self.groups)

    @property
    def noise_covariance(self) -> np.ndarray:
        """RN = 2 pi diag(S), the covariance intensity of the noise (python-control's RN)."""
        return 2.0 * math.pi * np.diag(self.noise)

    @property
    def has_acceleration(self) -> bool:
        """True if any sensor is an accelerometer."""
        return "a" in self.groups

    def noise_samples(self, n_samples: int, dt: float,
                      seed: int | np.random.SeedSequence | None = 0) -> np.ndarray:
        """Seeded samples of the sensor noise at time step `dt` (s).

        White noise of two-sided intensity S per rad/s sampled every `dt`
        has the variance 2 pi S / dt (its PSD is then S up to the Nyquist
        frequency pi / dt); the samples are independent Gaussians with that
        variance, drawn from ``numpy.random.default_rng(seed)``, so the
        same seed gives the same noise on every machine.

        Parameters
        ----------
        n_samples : int
        dt : float
            Time step (s), > 0.
        seed : int or numpy.random.SeedSequence, optional
            Default 0.

        Returns
        -------
        (p, n_samples) ndarray
            In the units of the channels.

        Raises
        ------
        TypeError
            If `dt` is not a number.
        ValueError
            If `n_samples` is not a non-negative integer or `dt` is not a
            finite time step > 0.

        Examples
        --------
        >>> import modalctl
        >>> b = modalctl.shear_building(1e5, 1e8, n=3)
        >>> S = modalctl.sensors(b, ["a[2]"], 1e-4)
        >>> S.noise_samples(4, 0.01, seed=1).shape
        (1, 4)
        """
        if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) \
                or n_samples < 0:
            raise ValueError(f"n_samples must be a non-negative integer, got {n_samples!r}")
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            raise TypeError(f"dt must be a time step in s, got {dt!r}") from None
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite time step > 0 s, got {dt}")
        rng = np.random.default_rng(seed)
        sigma = np.sqrt(2.0 * math.pi * self.noise / dt)
        return sigma[:, None] * rng.standard_normal((self.p, int(n_samples)))

    def __repr__(self) -> str:
        parts = ", ".join(f"{c} ({s:.3g} {UNITS[g]}^2 s)" if "/" not in UNITS[g]
                          else f"{c} ({s:.3g} ({UNITS[g]})^2 s)"
                          for c, s, g in zip(self.channels, self.noise, self.groups))
        return f"Sensors({self.p} of a {self.n}-DOF structure: {parts})"

    def _repr_html_(self) -> str:
        rows = "".join(f"<tr><td>y[{k}]</td><td>{c}</td><td>{_KIND[g]}</td>"
                       f"<td>{s:.4g}</td></tr>"
                       for k, (c, s, g) in enumerate(zip(self.channels, self.noise,
                                                         self.groups)))
        return ("<table><caption>Sensors (noise: two-sided PSD per rad/s, "
                "unit of the channel squared times s)</caption><tr><th>output</th>"
                "<th>channel</th><th>kind</th><th>noise S</th></tr>"
                f"{rows}</table>")


def sensors(structure: Structure, channels: str | Sequence[str],
            noise: float | Sequence[float]) -> Sensors:
    """Sensors measuring some outputs of a structure's plant, with white noise.

    Parameters
    ----------
    structure : Structure
        The structure (only its number of DOFs n is used: the sensors fit
        any structure of the same size, e.g. a perturbed one).
    channels : str or sequence of str
        Plant outputs measured, in order: ``"a[i]"`` (absolute acceleration,
        m/s^2), ``"z[i]"`` (displacement, m), ``"v[i]"`` (velocity, m/s),
        ``"drift[i]"`` (interstory drift, m), i zero-based. A channel may be
        measured twice (redundant sensors).
    noise : float or sequence of float
        Two-sided noise PSD per rad/s of each sensor, or one value for
        all: (m/s^2)^2 s for accelerometers, m^2 s for displacement and
        drift, (m/s)^2 s for velocity, so that E[n(t) n(t')] = 2 pi S
        delta(t - t'). Zero is allowed here (a modal filter needs no noise
        model) but a Kalman filter needs every sensor noisy. See
        `psd_from_datasheet` for datasheet values.

    Returns
    -------
    Sensors

    Raises
    ------
    TypeError
        If `structure` is not a Structure or a channel is not a str.
    ValueError
        If a channel names no plant output (wrong group, index out of
        range), no channel is given, or a noise value is negative, not
        finite or of the wrong count.

    See Also
    --------
    plant : the plant with the sensors' outputs ``y[k]`` and noise inputs.
    kalman_filter, modal_filter : estimators of the modal states from them.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.shear_building(1e5, 1e8, n=4)
    >>> S = modalctl.sensors(b, ["a[1]", "a[3]"], 1e-4)
    >>> S.labels, S.noise_covariance.diagonal().round(6).tolist()
    (['y[0]', 'y[1]'], [0.000628, 0.000628])
    """
    if not isinstance(structure, Structure):
        raise TypeError(f"structure must be a modalctl.Structure, got "
                        f"{type(structure).__name__}")
    n = structure.n
    if isinstance(channels, str):
        channels = [channels]
    try:
        channels = list(channels)
    except TypeError:
        raise TypeError(f"channels must be plant output names such as 'a[2]', "
                        f"got {channels!r}") from None
    if not channels:
        raise ValueError("channels must name at least one plant output to measure")
    groups, indices = [], []
    for c in channels:
        if not isinstance(c, str):
            raise TypeError(f"channels must be plant output names (str) such as "
                            f"'a[2]', got {c!r}")
        parsed = parse_output(c)
        if parsed is None or parsed[0] not in SENSOR_GROUPS or parsed[1] is None:
            raise ValueError(f"sensor channel {c!r} is not a plant output: use "
                             f"'z[i]', 'v[i]', 'a[i]' or 'drift[i]' with a "
                             f"zero-based index i in 0..{n - 1}")
        if parsed[1] >= n:
            raise ValueError(f"sensor channel {c!r}: index {parsed[1]} is out of "
                             f"range 0..{n - 1} for a {n}-DOF structure")
        groups.append(parsed[0])
        indices.append(parsed[1])
    S = _noise(noise, len(channels), channels)
    return Sensors(tuple(channels), readonly(S), n, tuple(groups), tuple(indices))


def _noise(noise: Any, p: int, channels: list) -> np.ndarray:
    return psd_values(noise, "noise", count=p, each="sensor", labels=channels)


def psd_values(value: Any, name: str, *, count: int | None = None, each: str = "entry",
               labels: Sequence[str] | None = None) -> np.ndarray:
    """`value` as finite PSDs >= 0: one per `each` (`count` of them, a scalar
    broadcast), or any shape when `count` is None; errors name `name`, and
    the offending `each` with its label where `labels` are given."""
    if value is None or isinstance(value, (bool, str)) or np.iscomplexobj(value):
        raise TypeError(f"{name} must be real PSD values, got {value!r}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number or one number per {each}, got "
                        f"{value!r}") from None
    if count is not None:
        if arr.ndim == 0:
            arr = np.full(count, float(arr))
        if arr.shape != (count,):
            raise ValueError(f"{name} must be one value or one per {each} ({count}), "
                             f"got shape {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr) | (arr < 0))
    if bad.size:
        if labels is not None:
            k = int(bad[0])
            raise ValueError(f"{name} of {each} {k} ({labels[k]}) must be a finite PSD "
                             f">= 0, got {arr[k]}")
        raise ValueError(f"{name} must be finite PSDs >= 0, got {value!r}")
    return arr


def psd_from_datasheet(value: float | Sequence[float], *,
                       density: str = "psd") -> np.ndarray | float:
    """A sensor's two-sided noise PSD per rad/s from a one-sided datasheet value.

    A datasheet gives the noise as a one-sided PSD G per Hz (unit^2/Hz) or
    as its square root, the noise density per sqrt(Hz). Equal variances,

    .. math::

        \\int_0^\\infty G(f) \\, df = \\int_{-\\infty}^{\\infty} S(\\omega)
        \\, d\\omega = 4 \\pi \\int_0^\\infty S(2 \\pi f) \\, df,

    give S = G / (4 pi).

    Parameters
    ----------
    value : float or sequence of float
        G (unit^2/Hz) or the density sqrt(G) (unit/sqrt(Hz)), >= 0.
    density : {"psd", "asd"}, optional
        ``"psd"`` (default): `value` is G; ``"asd"``: `value` is sqrt(G).

    Returns
    -------
    float or ndarray
        S (unit^2 s), two-sided per rad/s, for `sensors`.

    Raises
    ------
    TypeError
        If a value is not a real number.
    ValueError
        If `density` is unknown or a value is negative or not finite.

    Examples
    --------
    >>> import modalctl
    >>> # an accelerometer of 1e-4 (m/s^2)/sqrt(Hz)
    >>> float(modalctl.psd_from_datasheet(1e-4, density="asd"))  # doctest: +ELLIPSIS
    7.957...e-10
    """
    if density not in ("psd", "asd"):
        raise ValueError(f"density must be 'psd' (unit^2/Hz) or 'asd' "
                         f"(unit/sqrt(Hz)), got {density!r}")
    G = psd_values(value, "value")
    if density == "asd":
        G = G * G
    S = G / (4.0 * math.pi)
    return float(S) if S.ndim == 0 else S


def check_sensors(sens: Any, n: int, name: str = "sensors") -> Sensors:
    """`sens` if it is a `Sensors` for n DOFs, else a TypeError / ValueError."""
    if not isinstance(sens, Sensors):
        raise TypeError(f"{name} must be a modalctl.Sensors (see modalctl.sensors), "
                        f"got {type(sens).__name__}")
    if sens.n != n:
        raise ValueError(f"{name} were made for a {sens.n}-DOF structure, this one "
                         f"has {n} DOFs")
    return sens


def plant_rows(sens: Sensors) -> np.ndarray:
    """Row of each channel among the plant outputs z, v, a, drift (4n of them)."""
    offset = {g: k * sens.n for k, g in enumerate(SENSOR_GROUPS)}
    return np.array([offset[g] + i for g, i in zip(sens.groups, sens.indices)], dtype=int)


def modal_sensor_matrices(phi: np.ndarray, w2: np.ndarray, cw: np.ndarray,
                          L: np.ndarray, gamma: np.ndarray, r: np.ndarray,
                          sens: Sensors) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """y = C [q; q'] + Du u + Dg a_g (+ noise) on k kept modes.

    `phi` (n, k) are the kept mode shapes, `w2`, `cw` their omega^2 and
    2 xi omega, `L` (k, m) = M*^-1 Phi^T D, `gamma` (k,) the participation
    factors and `r` (n,) the influence vector. An accelerometer reads
    a = Phi q'' + r a_g with q'' = -w2 q - cw q' + L u - gamma a_g, so on a
    truncated model it has feed-throughs from u and from a_g
    ((r - Phi gamma) a_g, the ground motion the kept modes do not carry).
    """
    k = phi.shape[1]
    p = sens.p
    C = np.zeros((p, 2 * k))
    Du = np.zeros((p, L.shape[1]))
    Dg = np.zeros(p)
    for row, (g, i) in enumerate(zip(sens.groups, sens.indices)):
        if g == "z":
            C[row, :k] = phi[i]
        elif g == "v":
            C[row, k:] = phi[i]
        elif g == "drift":
            C[row, :k] = phi[i] - (phi[i - 1] if i > 0 else 0.0)
        else:
            C[row, :k] = -phi[i] * w2
            C[row, k:] = -phi[i] * cw
            Du[row] = phi[i] @ L
            Dg[row] = r[i] - phi[i] @ gamma
    return C, Du, Dg
