"""Damping specifications: modal damping ratios and Rayleigh damping.

A `Structure` takes its damping either as an explicit matrix C (N s/m) or as
one of the specifications made here. A specification is resolved against the
structure's undamped modes: modal analysis then uses the ratios directly
(never forming an n x n C for a large model), and `Structure.C` builds the
equivalent matrix only when it is asked for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._core.validation import as_vector

__all__ = ["ModalDamping", "RayleighDamping", "modal_damping", "rayleigh_damping"]


@dataclass(frozen=True)
class ModalDamping:
    """Modal (classical) damping given by a ratio per mode.

    Attributes
    ----------
    ratios : ndarray
        Critical damping ratios xi_j (dimensionless, in [0, 1)), mode 0
        first. A single value applies to every mode.

    See Also
    --------
    modal_damping : builds one.
    RayleighDamping
    """

    ratios: np.ndarray

    def __post_init__(self):
        ratios = as_vector(self.ratios, "damping ratios")
        if ratios.size == 0:
            raise ValueError("damping ratios must not be empty")
        _check_ratios(ratios, "damping ratios")
        ratios.flags.writeable = False
        object.__setattr__(self, "ratios", ratios)

    def ratio(self, n_modes: int) -> np.ndarray:
        """Ratios of the first `n_modes` modes (a single ratio is repeated)."""
        if self.ratios.size == 1:
            return np.full(n_modes, self.ratios[0])
        if self.ratios.size < n_modes:
            raise ValueError(f"modal damping gives {self.ratios.size} ratios but "
                             f"{n_modes} modes need one each; give one ratio per "
                             f"mode or a single ratio for all modes")
        return np.array(self.ratios[:n_modes])

    def __repr__(self) -> str:
        pct = ", ".join(f"{100 * x:g} %" for x in self.ratios)
        return f"ModalDamping({pct})"


@dataclass(frozen=True)
class RayleighDamping:
    """Rayleigh damping C = a0 M + a1 K.

    Attributes
    ----------
    a0 : float
        Mass-proportional coefficient (1/s).
    a1 : float
        Stiffness-proportional coefficient (s).
    anchors : tuple or None
        ``((mode_i, xi_i), (mode_j, xi_j))`` when the coefficients were fitted
        to two modes' ratios; resolved into a0, a1 by `Structure`.

    Raises
    ------
    TypeError
        Without anchors and without both coefficients (``RayleighDamping()``,
        ``RayleighDamping(a0=1.0)``), for a coefficient that is not a real
        number, or for anchors that are not two (integer mode, ratio) pairs.
    ValueError
        For a negative or non-finite coefficient, an anchor ratio outside
        [0, 1), or two equal anchor modes.

    See Also
    --------
    rayleigh_damping : builds one.
    ModalDamping
    """

    a0: float | None = None
    a1: float | None = None
    anchors: tuple | None = None

    def __post_init__(self):
        for name in ("a0", "a1"):
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, (bool, np.bool_)) or not isinstance(
                    value, (int, float, np.integer, np.floating)):
                raise TypeError(f"Rayleigh coefficient {name} must be a real "
                                f"number, got {value!r}")
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"Rayleigh coefficient {name} must be finite "
                                 f"and >= 0, got {value}")
            object.__setattr__(self, name, float(value))
        if self.anchors is None and (self.a0 is None or self.a1 is None):
            missing = " and ".join(k for k in ("a0", "a1")
                                   if getattr(self, k) is None)
            raise TypeError(f"RayleighDamping needs both coefficients a0 (1/s) "
                            f"and a1 (s), or anchors; {missing} missing (or use "
                            f"rayleigh_damping(ratios, modes))")
        if self.anchors is not None:
            object.__setattr__(self, "anchors", _check_anchors(self.anchors))

    @property
    def resolved(self) -> bool:
        """True once a0 and a1 are known."""
        return self.a0 is not None and self.a1 is not None

    def resolve(self, omega: np.ndarray) -> "RayleighDamping":
        """Fit a0, a1 to the anchor modes' ratios, given the frequencies (rad/s).

        xi = a0 / (2 omega) + a1 omega / 2 at the two anchor modes.
        """
        if self.resolved:
            return self
        (i, xi_i), (j, xi_j) = self.anchors
        if max(i, j) >= omega.size:
            raise ValueError(f"Rayleigh damping anchors modes {i} and {j} but "
                             f"the structure has {omega.size} modes")
        wi, wj = omega[i], omega[j]
        if not wi > 0 or not wj > 0:
            raise ValueError("Rayleigh damping needs positive frequencies at its "
                             "anchor modes (the structure has a rigid-body mode)")
        mat = np.array([[1 / (2 * wi), wi / 2], [1 / (2 * wj), wj / 2]])
        a0, a1 = np.linalg.solve(mat, [xi_i, xi_j])
        # A negative coefficient makes C = a0 M + a1 K indefinite: the modes
        # far from the anchors would get negative damping (an unstable model).
        for coef, value, side in ((a0, "a0", "below"), (a1, "a1", "above")):
            if coef < 0:
                raise ValueError(
                    f"Rayleigh damping with ratios {xi_i:g} at mode {i} and "
                    f"{xi_j:g} at mode {j} needs {value} = {coef:.6g} < 0, which "
                    f"gives negative damping to modes {side} them; from the "
                    f"lower anchor mode to the higher, xi / omega must not "
                    f"increase and xi * omega must not decrease")
        return RayleighDamping(float(a0), float(a1), self.anchors)

    def ratio(self, omega: np.ndarray) -> np.ndarray:
        """Damping ratios at circular frequencies `omega` (rad/s)."""
        if not self.resolved:
            raise ValueError("Rayleigh damping is not resolved to a0, a1 yet")
        with np.errstate(divide="ignore"):
            return self.a0 / (2 * omega) + self.a1 * omega / 2

    def __repr__(self) -> str:
        if self.resolved:
            return f"RayleighDamping(a0={self.a0:.6g} 1/s, a1={self.a1:.6g} s)"
        (i, xi_i), (j, xi_j) = self.anchors
        return (f"RayleighDamping(xi={100 * xi_i:g} % at mode {i}, "
                f"{100 * xi_j:g} % at mode {j})")


def _mode_index(value, name: str) -> int:
    """A zero-based mode index: an int (not a bool, not 2.5), >= 0."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, np.integer, float, np.floating)) \
            or not float(value).is_integer():
        raise TypeError(f"{name} must be a pair of integer mode indices, got "
                        f"{value!r} in it")
    return int(value)


def _check_anchors(anchors) -> tuple:
    """((mode_i, xi_i), (mode_j, xi_j)) checked: integer modes, ratios in [0, 1)."""
    try:
        (i, xi_i), (j, xi_j) = anchors
    except (TypeError, ValueError):
        raise TypeError(f"anchors must be ((mode_i, xi_i), (mode_j, xi_j)), got "
                        f"{anchors!r}") from None
    i, j = _mode_index(i, "anchors"), _mode_index(j, "anchors")
    xi = as_vector([xi_i, xi_j], "anchors ratios")
    _check_ratios(xi, "anchors ratios")
    if i == j or min(i, j) < 0:
        raise ValueError(f"anchors must name two different non-negative mode "
                         f"indices, got {i} and {j}")
    return ((i, float(xi[0])), (j, float(xi[1])))


def _check_ratios(ratios: np.ndarray, name: str) -> None:
    bad = np.flatnonzero((ratios < 0) | (ratios >= 1))
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"{name} must lie in [0, 1): {name}[{k}] = {ratios[k]:g}")


def modal_damping(ratios) -> ModalDamping:
    """Classical damping given by a critical damping ratio per mode.

    Parameters
    ----------
    ratios : float or array_like
        Ratios xi_j (dimensionless, 0 <= xi < 1) of modes 0, 1, ... in order
        of increasing frequency; a single value applies to every mode.

    Returns
    -------
    ModalDamping

    Raises
    ------
    ValueError
        If a ratio is outside [0, 1) or not finite.

    See Also
    --------
    rayleigh_damping : damping proportional to M and K.
    shear_building

    Examples
    --------
    >>> import modalctl
    >>> modalctl.modal_damping([0.01, 0.015, 0.02])
    ModalDamping(1 %, 1.5 %, 2 %)
    """
    return ModalDamping(ratios)


def rayleigh_damping(ratios=None, modes=(0, 1), *, a0=None, a1=None) -> RayleighDamping:
    """Rayleigh damping C = a0 M + a1 K, from two modes' ratios or coefficients.

    Parameters
    ----------
    ratios : float or pair of float, optional
        Damping ratios (dimensionless, in [0, 1)) at the two modes in
        `modes`; a single value is used for both.
    modes : pair of int, optional
        Zero-based indices of the modes at which `ratios` hold (default the
        first two modes).
    a0 : float, optional
        Mass-proportional coefficient (1/s), instead of `ratios`.
    a1 : float, optional
        Stiffness-proportional coefficient (s), instead of `ratios`.

    Returns
    -------
    RayleighDamping

    Raises
    ------
    ValueError
        If both or neither of `ratios` and (`a0`, `a1`) are given, a ratio is
        outside [0, 1), a coefficient is negative, or the two modes are equal.
    TypeError
        If `modes` is not a pair of integer indices (``(0, 2.5)``, ``True``).

    See Also
    --------
    modal_damping : a ratio per mode.
    shear_building

    Examples
    --------
    >>> import modalctl
    >>> modalctl.rayleigh_damping(0.02)
    RayleighDamping(xi=2 % at mode 0, 2 % at mode 1)
    >>> modalctl.rayleigh_damping(a0=0.1, a1=0.001)
    RayleighDamping(a0=0.1 1/s, a1=0.001 s)
    """
    if ratios is not None and (a0 is not None or a1 is not None):
        raise ValueError("give either ratios or the coefficients a0, a1, not both")
    if ratios is None:
        if a0 is None and a1 is None:
            raise ValueError("rayleigh_damping needs ratios or a0 and a1")
        a0 = 0.0 if a0 is None else a0
        a1 = 0.0 if a1 is None else a1
        coeffs = as_vector([a0, a1], "Rayleigh coefficients (a0, a1)")
        if np.any(coeffs < 0):
            raise ValueError(f"Rayleigh coefficients must be >= 0, got a0={a0}, "
                             f"a1={a1}")
        return RayleighDamping(float(coeffs[0]), float(coeffs[1]))
    xi = as_vector(ratios, "ratios")
    if xi.size == 1:
        xi = np.repeat(xi, 2)
    if xi.size != 2:
        raise ValueError(f"ratios must be one value or two, got {xi.size}")
    _check_ratios(xi, "ratios")
    try:
        pair = tuple(modes)
    except TypeError:
        raise TypeError(f"modes must be a pair of mode indices, got {modes!r}") \
            from None
    if len(pair) != 2:
        raise TypeError(f"modes must be a pair of mode indices, got {modes!r}")
    i, j = (_mode_index(k, "modes") for k in pair)
    if i == j or min(i, j) < 0:
        raise ValueError(f"modes must be two different non-negative mode "
                         f"indices, got {modes!r}")
    return RayleighDamping(anchors=((i, float(xi[0])), (j, float(xi[1]))))
