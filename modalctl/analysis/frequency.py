"""What the frequency-domain comparisons share: channel selection, the frequency grid, axes.

Every comparison (`bode`, `singular_values`, `pole_zero`, `damping_table`,
`h2` in this package) takes the closed loops to compare as a mapping
``{label: closed loop}`` (for instance the uncontrolled structure, IMSC and
MIMSC from `closed_loop`) and selects the channels to compare by signal
name (``"z[5]"``, ``"a[5]"``, ``"drift[0]"``, ``"u[0]"``; a bare prefix such
as ``"drift"`` stands for all its channels). The input is the ground
acceleration ``ag`` (m/s^2), so magnitudes are in m per m/s^2 (displacement,
drift), (m/s^2) per (m/s^2) (absolute acceleration) and N per m/s^2
(actuator force).

A closed loop is anything `as_closed_loop` accepts: a loop of
`closed_loop` (a `control.StateSpace` subclass on the dense route, a
`ModalClosedLoop` on the modal one, the default where it is cheaper), or a
plain python-control system; one call may mix them. Each uses only the `ClosedLoop` interface (loop/interface.py). A
`ModalClosedLoop` is never converted to a StateSpace: its frequency
responses, poles and H2 norms come from its own modal closed forms, so a 20,000-DOF model costs what its N evaluation modes
cost. Its output names are resolved by the loop itself, so any ``z[i]``,
``v[i]``, ``a[i]``, ``drift[i]`` or ``u[j]`` may be asked for, not only its
default `outputs`.

This module holds what they share (the checks of the systems, the default
channels, the frequency grid, the axes); the units are in `units`.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import control as ct
import numpy as np

from .._core import validation as val
from ..loop.interface import ClosedLoop, as_closed_loop, is_system
from .._core import config
from .units import gain_unit

__all__ = ["select_channels"]




def _check_system(sys, label: str) -> ClosedLoop:
    """`sys` as a continuous-time `ClosedLoop` (see `as_closed_loop`)."""
    loop = as_closed_loop(sys, name=f"system {label!r}")
    # a sampled loop (SampledLoop.hybrid) gives its poles in rad/s
    if loop.dt not in (0, None) and not getattr(loop, "hybrid", False):
        raise ValueError(f"system {label!r} must be continuous time")
    return loop


def _from_ground(loop: ClosedLoop) -> ClosedLoop:
    """The loop from ``ag`` alone: a loop with an estimator also has ``noise[k]``."""
    if len(loop.input_labels) > 1 and "ag" in loop.input_labels:
        return loop.select(list(loop.resolve_outputs(None)), "ag")
    return loop


def _outputs(sys: ClosedLoop, names) -> list[str]:
    """Output names of `sys` from names or prefixes.

    A ModalClosedLoop resolves them against the whole structure (any DOF or
    actuator), not only against its default outputs; listing every signal
    of a 20,000-DOF model to search it is avoided.
    """
    return list(sys.resolve_outputs(names))


def select_channels(sys: ClosedLoop, outputs, inputs="ag") -> ClosedLoop:
    """The subsystem from `inputs` to `outputs`, selected by signal name.

    Parameters
    ----------
    sys : StateSpace or ModalClosedLoop
        A system with named signals (`plant`, `closed_loop`).
    outputs : str or sequence of str
        Output names (``"z[5]"``) or bare prefixes (``"drift"`` for every
        ``drift[i]``). For a ModalClosedLoop any output of its structure,
        not only its default `outputs`.
    inputs : str or sequence of str, optional
        Input names (default ``"ag"``, the ground acceleration; the only
        input of a ModalClosedLoop).

    Returns
    -------
    StateSpace or ModalClosedLoop
        A StateSpace: same states, the chosen outputs and inputs
        (python-control's indexing by signal name, ``sys[outputs,
        inputs]``). A ModalClosedLoop: the same loop with the chosen names
        as its default `outputs` (nothing is recomputed or converted).

    Raises
    ------
    TypeError
        If `sys` is neither a StateSpace nor a ModalClosedLoop, or a name
        is not a str.
    ValueError
        If a name matches no signal (the message lists the prefixes).

    Examples
    --------
    >>> import modalctl
    >>> cl = modalctl.closed_loop(modalctl.examples.six_story())
    >>> modalctl.select_channels(cl, ["z[5]", "drift"]).output_labels[:2]
    ['z[5]', 'drift[0]']
    """
    loop = _check_system(sys, getattr(sys, "name", "sys"))
    return loop.select(outputs, inputs)


def _has_output(sys: ClosedLoop, name: str) -> bool:
    try:
        sys.resolve_outputs([name])
    except ValueError:
        return False
    return True


def _roof_defaults(sys: ClosedLoop) -> tuple[str, ...]:
    """Roof displacement, roof absolute acceleration, first-story drift."""
    try:
        z = sys.resolve_outputs("z")
    except ValueError:
        raise ValueError("the system has no 'z[i]' outputs: give outputs "
                         "explicitly") from None
    roof = len(z) - 1
    names = [f"z[{roof}]", f"a[{roof}]", "drift[0]"]
    return tuple(s for s in names if _has_output(sys, s))


def _force_defaults(sys: ClosedLoop) -> list[str]:
    """Each actuator force u[j] (up to config "force_channels") and the vector u."""
    try:
        forces = list(sys.resolve_outputs("u"))
    except ValueError:
        return []
    return (forces if len(forces) <= config.get("force_channels") else []) + ["u"]


def _systems(systems) -> dict[str, ClosedLoop]:
    """``{label: closed loop}`` from a mapping or a sequence of systems."""
    if is_system(systems):
        systems = [systems]
    if isinstance(systems, Mapping):
        items = [(str(k), v) for k, v in systems.items()]
    else:
        try:
            items = [(getattr(s, "name", None) or f"system {i}", s)
                     for i, s in enumerate(systems)]
        except TypeError:
            raise TypeError(f"systems must be a mapping {{label: closed loop}} "
                            f"or a sequence of closed loops (StateSpace or "
                            f"ModalClosedLoop), got "
                            f"{type(systems).__name__}") from None
    if not items:
        raise ValueError("systems must contain at least one system")
    return {label: _from_ground(_check_system(sys, label)) for label, sys in items}


def _omega_grid(systems: Mapping[str, ClosedLoop], omega) -> np.ndarray:
    """The user's grid, or log-spaced around all poles plus their frequencies."""
    if omega is not None:
        w = val.as_vector(omega, "omega")
        if np.any(w <= 0):
            raise ValueError(f"omega must be positive (rad/s), got min {w.min():g}")
        return np.unique(w)
    poles = np.concatenate([np.asarray(s.poles(), dtype=complex)
                            for s in systems.values()])
    wn = np.abs(poles)
    wn = wn[wn > 0]
    if wn.size == 0:
        return np.logspace(-1, 2, config.get("frequency_points"))
    lo, hi = math.floor(np.log10(wn.min()) - 1), math.ceil(np.log10(wn.max()) + 1)
    peaks = np.sort(np.abs(poles.imag))
    peaks = peaks[(peaks > 10.0 ** lo) & (peaks < 10.0 ** hi)]
    # Conjugate poles from a dense eigensolver differ in the last digits:
    # keep one frequency per pair.
    keep = np.concatenate([[True], np.diff(peaks) > 1e-10 * peaks[1:]])[:peaks.size]
    return np.unique(np.concatenate([np.logspace(lo, hi, config.get("frequency_points")),
                                     peaks[keep]]))


def _frequency_response(sys: ClosedLoop, outputs: list[str], w: np.ndarray,
                        label: str) -> ct.FrequencyResponseData:
    """Response from ``ag`` to `outputs` at `w`, named `label`.

    `ClosedLoop.frequency_response`: a ModalClosedLoop evaluates its modal
    superposition (an FRD, which python-control's plots take as response
    data); a StateSpace goes through `control.frequency_response`.
    """
    resp = sys.frequency_response(w, outputs=outputs)
    resp.sysname = label
    return resp


def _new_figure(figsize):
    import matplotlib.pyplot as plt
    # python-control draws on the current figure when it is empty.
    return plt.figure(figsize=figsize)


def _given_axes(ax, shape: tuple[int, int]) -> np.ndarray:
    """`ax` (one Axes or an array of them) reshaped to `shape`."""
    axs = np.empty(1, dtype=object)
    if hasattr(ax, "plot"):
        axs[0] = ax
    else:
        axs = np.ravel(np.asarray(ax, dtype=object))
        if axs.size == 0 or not all(hasattr(a, "plot") for a in axs):
            raise TypeError(f"ax must be a matplotlib Axes or an array of them, "
                            f"got {type(ax).__name__}")
    if axs.size != shape[0] * shape[1]:
        raise ValueError(f"ax must provide {shape[0] * shape[1]} Axes "
                         f"({shape[0]} x {shape[1]}), got {axs.size}")
    return axs.reshape(shape)


def _plot(fun, data, ax, shape, title: str, figsize, **kwargs) -> ct.ControlPlot:
    """Call a python-control plot on new pyplot axes, or on the given `ax`.

    With `ax` the figure is the caller's (possibly one made without
    pyplot): the title is set here, because python-control's own title
    handling calls ``pyplot.tight_layout`` on pyplot's current figure.
    """
    if ax is None:
        _new_figure(figsize)
        return fun(data, title=title, **kwargs)
    axs = _given_axes(ax, shape)
    cplt = fun(data, ax=axs if shape != (1, 1) else axs[0, 0], title=False, **kwargs)
    axs[0, 0].figure.suptitle(title)
    return cplt


def _frequency_label(kwargs: Mapping) -> str:
    return "frequency (Hz)" if kwargs.get("Hz") else "frequency (rad/s)"


def _magnitude_label(signal: str, kwargs: Mapping) -> str:
    unit = gain_unit(signal) or "SI"
    if kwargs.get("dB"):
        return f"|{signal}/ag| (dB re 1 {unit})"
    return f"|{signal}/ag| ({unit})"


# ---------------------------------------------------------------------------
# Response data (compute once, draw many times)
# ---------------------------------------------------------------------------

def _freeze(obj, fields: Sequence[str], dtype=None) -> None:
    """Replace the array `fields` of a frozen dataclass by read-only copies."""
    for f in fields:
        arr = np.array(getattr(obj, f), dtype=dtype)
        arr.flags.writeable = False
        object.__setattr__(obj, f, arr)


def _grid_text(omega: np.ndarray) -> str:
    """'800 frequencies 0.1..1000 rad/s' for a repr."""
    if omega.size == 0:
        return "no frequencies"
    return f"{omega.size} frequencies {omega.min():.4g}..{omega.max():.4g} rad/s"


def _data_or_compute(systems, cls: type, compute, **given):
    """`systems` itself when it is already the data `cls`, else ``compute()``.

    The arguments in `given` choose what is computed, so with data they
    must be left out: the data's own are drawn.
    """
    if not isinstance(systems, cls):
        return compute()
    passed = [k for k, v in given.items() if v is not None]
    if passed:
        raise TypeError(f"{', '.join(passed)} cannot be given with a {cls.__name__}: "
                        f"the data's own are drawn")
    return systems
