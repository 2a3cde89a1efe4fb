"""Frequency-domain comparison of designs: Bode, singular values, poles, H2 norms.

Every function here takes the closed loops to compare as a mapping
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
plain python-control system; one call may mix them. Every function here
uses only the `ClosedLoop` interface (loop/interface.py). A
`ModalClosedLoop` is never converted to a StateSpace: its frequency responses, poles and H2 norms come from its own
modal closed forms, so a 20,000-DOF model costs what its N evaluation modes
cost. Its output names are resolved by the loop itself, so any ``z[i]``,
``v[i]``, ``a[i]``, ``drift[i]`` or ``u[j]`` may be asked for, not only its
default `outputs`.

For white-noise ground acceleration of two-sided intensity S0 (m^2/s^3 per
rad/s, the convention of `spillover`) the stationary variance of a channel
with transfer function G is

    sigma^2 = integral of |G(i w)|^2 S0 dw over the real line = 2 pi S0 ||G||_2^2,

so the H2 norm is the RMS response per unit sqrt(2 pi S0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import control as ct
import numpy as np
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

from .._core import validation as val
from ..design.controller import ModalController
from ..model.modal_analysis import modal_analysis
from ..loop.interface import ClosedLoop, as_closed_loop, expand_names, is_system
from ..loop.interface import unstable_message
from ..loop.arguments import check_structure_and_controller
from ..loop.plant import system_name
from ..model.structure import Structure
from .._core import config
from .._core.signals import UNITS, signal_group

__all__ = ["bode_comparison", "singular_values_comparison",
           "pole_zero_comparison", "modal_damping_table", "ModalDampingTable",
           "h2_table", "H2Table", "h2_variance_check", "H2VarianceCheck",
           "select_channels", "h2_norm_checked", "gain_unit", "h2_unit",
           "format_poles"]


# The same units as exponents of the base units, from which the units of
# |G| (output unit per m/s^2 of ground acceleration) and of ||G||_2 (|G|
# times s^-1/2: the norm integrates |G|^2 over frequency) are derived.
_EXPONENTS = {"m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s^2": {"m": 1, "s": -2},
              "N": {"N": 1}}
_INPUT_UNIT = "m/s^2"       # ground acceleration ag


def _unit_text(exponents: Mapping[str, float]) -> str:
    """'N s^1.5/m' from {'N': 1, 's': 1.5, 'm': -1}; '1' when dimensionless."""
    def power(base, e):
        return base if e == 1 else f"{base}^{e:g}"
    order = ("N", "m", "s")
    num = [power(b, exponents[b]) for b in order if exponents.get(b, 0) > 0]
    den = [power(b, -exponents[b]) for b in order if exponents.get(b, 0) < 0]
    if not num:
        # no numerator: negative exponents written out (s^-0.5, not 1/s^0.5)
        return " ".join(power(b, exponents[b]) for b in order
                        if exponents.get(b, 0) < 0) or "1"
    return " ".join(num) + ("/" + " ".join(den) if den else "")


def gain_unit(signal: str, extra_s: float = 0.0) -> str:
    """SI unit of the transfer from ``ag`` (m/s^2) to `signal`, times s^extra_s.

    ``gain_unit("z[5]")`` is ``"s^2"`` (m per m/s^2); ``extra_s=-0.5``
    gives the unit of the H2 norm: ``"s^1.5"`` for displacement and drift,
    ``"s^0.5"`` for velocity, ``"s^-0.5"`` for absolute acceleration and
    ``"N s^1.5/m"`` for a force. '' for an unknown signal prefix.
    """
    unit = UNITS.get(signal_group(signal))
    if unit is None:
        return ""
    exps: dict[str, float] = dict(_EXPONENTS[unit])
    for base, e in _EXPONENTS[_INPUT_UNIT].items():
        exps[base] = exps.get(base, 0) - e
    exps["s"] = exps.get("s", 0) + extra_s
    return _unit_text(exps)


def h2_unit(signal: str) -> str:
    """SI unit of the H2 norm from ``ag`` to `signal` (|G| times s^-1/2)."""
    return gain_unit(signal, -0.5)


# ---------------------------------------------------------------------------
# Channel selection
# ---------------------------------------------------------------------------

# Signal names from exact names or bare prefixes ("drift" -> drift[0..]).
_expand = expand_names


def _check_system(sys, label: str) -> ClosedLoop:
    """`sys` as a continuous-time `ClosedLoop` (see `as_closed_loop`)."""
    loop = as_closed_loop(sys, name=f"system {label!r}")
    if loop.dt not in (0, None):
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
# Plots
# ---------------------------------------------------------------------------

def bode_comparison(systems, outputs: Sequence[str] | None = None,
                    omega=None, *, phase: bool = False, title: str | None = None,
                    ax=None, **kwargs) -> ct.ControlPlot:
    """Bode magnitude (and phase) from ``ag`` to chosen outputs, designs overlaid.

    Parameters
    ----------
    systems : mapping {label: StateSpace or ModalClosedLoop} or sequence
        Closed loops to compare (e.g. ``{"uncontrolled": closed_loop(b),
        "IMSC": ..., "MIMSC": ...}``), all with input ``ag`` (m/s^2); the
        two kinds may be mixed. A ModalClosedLoop's response is its modal
        superposition (`ModalClosedLoop.frequency_response`).
    outputs : sequence of str, optional
        Output names; default roof displacement ``z[n-1]`` (m), roof
        absolute acceleration ``a[n-1]`` (m/s^2) and first-story drift
        ``drift[0]`` (m). One row of axes per output.
    omega : array_like, optional
        Frequencies (rad/s); default log-spaced a decade beyond the poles,
        with the damped natural frequencies added so peaks are resolved.
    phase : bool, optional
        Also plot the phase (default magnitude only).
    title : str, optional
        Figure title.
    ax : array of matplotlib Axes, optional
        Axes to draw in, one row per output (two, magnitude and phase, with
        `phase`), e.g. ``Figure().subplots(3, 1, squeeze=False)``: the
        figure is then the caller's and pyplot is not used. Default a new
        pyplot figure.
    **kwargs
        Passed to `control.bode_plot` (e.g. ``Hz=True``, ``dB=True``).

    Returns
    -------
    ControlPlot
        python-control's plot object (``.figure``, ``.axes``, ``.lines``).
        Magnitude axes are labelled with the output and the unit of
        |G| = output / ag, e.g. ``|z[5]/ag| (s^2)`` (m per m/s^2),
        ``|a[5]/ag| (1)``, ``|u[0]/ag| (N s^2/m)``; frequencies in rad/s
        (Hz with ``Hz=True``).

    Raises
    ------
    TypeError, ValueError
        For systems that are neither StateSpace nor ModalClosedLoop,
        outputs that do not exist, or `ax` of the wrong kind or number.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> axes = Figure().subplots(3, 1, squeeze=False)     # drawn without pyplot
    >>> cp = modalctl.bode_comparison({"uncontrolled": modalctl.closed_loop(b)}, ax=axes)
    >>> cp.axes.shape
    (3, 1)
    """
    sysd = _systems(systems)
    first = next(iter(sysd.values()))
    names = outputs if outputs is not None else _roof_defaults(first)
    outs = {k: _outputs(s, names) for k, s in sysd.items()}
    w = _omega_grid(sysd, omega)
    # bode_plot's `label` keyword fails for non-square MIMO data in
    # python-control 0.10.2 (labels indexed (system, output, input) but
    # shaped (system, input, output)); the system name labels each line.
    resp = [_frequency_response(s, outs[k], w, k) for k, s in sysd.items()]
    labels = outs[next(iter(outs))]
    nrows = len(labels) * (2 if phase else 1)
    cplt = _plot(ct.bode_plot, resp, ax, (nrows, 1),
                 title or "Ground acceleration to response: " + ", ".join(sysd),
                 (7.0, 2.2 * nrows + 0.8), plot_phase=phase, **kwargs)
    axs = np.asarray(cplt.axes).reshape(nrows, 1)
    step = 2 if phase else 1
    for i, name in enumerate(labels):
        axs[step * i, 0].set_ylabel(_magnitude_label(name, kwargs))
        if phase:
            axs[step * i + 1, 0].set_ylabel(f"phase {name}/ag (deg)")
    axs[-1, 0].set_xlabel(_frequency_label(kwargs))
    return cplt


def _norm_response(sys: ClosedLoop, outputs: list[str], w: np.ndarray,
                   label: str) -> ct.FrequencyResponseData:
    """|G(i w)| of the output vector of a closed loop, as a 1 x 1 FRD.

    With the single input ``ag`` the one singular value of the k x 1
    response is the Euclidean norm of the column, so the k outputs are
    summed in groups and never held at once for all frequencies.
    """
    total = np.zeros(w.size)
    chunk = config.get("modal_output_chunk")
    for lo in range(0, len(outputs), chunk):
        part = sys.frequency_response(w, outputs=outputs[lo:lo + chunk])
        total += np.sum(np.abs(np.asarray(part.frdata)[:, 0, :]) ** 2, axis=0)
    return ct.frd(np.sqrt(total)[None, None, :], w, inputs=["ag"],
                  outputs=["|y|"], name=system_name(label))


def singular_values_comparison(systems, outputs="drift", omega=None, *,
                               title: str | None = None, ax=None,
                               **kwargs) -> ct.ControlPlot:
    """Singular values of the multi-output transfer from ``ag``, designs overlaid.

    With the single input ``ag`` the one singular value is the Euclidean
    norm of the output vector, e.g. of all interstory drifts (m per m/s^2):
    a single curve that summarises every story.

    Parameters
    ----------
    systems : mapping {label: StateSpace or ModalClosedLoop} or sequence
        Closed loops, the two kinds mixed if wished. For a ModalClosedLoop
        the norm of the output vector is summed from its modal frequency
        responses in groups of outputs, so ``"drift"`` on a 20,000-DOF
        model does not hold a 20,000 x n_freq array.
    outputs : str or sequence of str, optional
        Output names or prefixes (default ``"drift"``: every story drift).
    omega : array_like, optional
        Frequencies (rad/s); default as in `bode_comparison`.
    title : str, optional
    ax : matplotlib Axes, optional
        Axes to draw in (a figure the caller owns; pyplot is then not
        used); default a new pyplot figure.
    **kwargs
        Passed to `control.singular_values_plot`.

    Returns
    -------
    ControlPlot
        The y axis is labelled with the unit of the outputs per m/s^2 when
        they share one (``s^2`` for drifts), the x axis in rad/s.

    Raises
    ------
    TypeError, ValueError
        As `bode_comparison`.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> cp = modalctl.singular_values_comparison([modalctl.closed_loop(b)],
    ...                                          ax=Figure().subplots())
    >>> cp.axes.shape
    (1, 1)
    """
    sysd = _systems(systems)
    outs = {k: _outputs(s, outputs) for k, s in sysd.items()}
    w = _omega_grid(sysd, omega)
    data = [_norm_response(s, outs[k], w, k) for k, s in sysd.items()]
    names = outs[next(iter(outs))]
    prefix = sorted({signal_group(s) for s in names})
    # python-control evaluates StateSpace entries at w and reads an FRD's
    # data at the same points, so both kinds share one call.
    svd = ct.singular_values_response(data, omega=w)
    cplt = _plot(ct.singular_values_plot, svd, ax, (1, 1),
                 title or f"Singular values, ag to {', '.join(prefix)} "
                 f"({len(names)} outputs)", (7.0, 4.0), label=list(sysd), **kwargs)
    units = {gain_unit(n) for n in names}
    unit = units.pop() if len(units) == 1 else "SI"
    a = np.ravel(cplt.axes)[0]
    what = prefix[0] if len(prefix) == 1 else "y"
    a.set_ylabel(f"sigma({what}/ag) (dB re 1 {unit})" if kwargs.get("dB")
                 else f"sigma({what}/ag) ({unit})")
    a.set_xlabel(_frequency_label(kwargs))
    return cplt


def pole_zero_comparison(systems, output: str | None = None, *,
                         title: str | None = None, ax=None,
                         **kwargs) -> ct.ControlPlot:
    """Pole-zero map of the closed loops, from ``ag`` to one output.

    Poles (x) are those of the closed loop; zeros (o) those of the channel
    ``ag`` -> `output` (default the roof displacement). A ModalClosedLoop
    contributes its poles only (`ModalClosedLoop.poles`, those of its N
    evaluation modes): its transmission zeros would need the dense 2N-state
    model, which is not formed; the default title then says "poles only".

    Parameters
    ----------
    systems : mapping {label: StateSpace or ModalClosedLoop} or sequence
    output : str, optional
        Output name (default ``z[n-1]``, the roof displacement).
    title : str, optional
    ax : matplotlib Axes, optional
        Axes to draw in (a figure the caller owns; pyplot is then not
        used); default a new pyplot figure.
    **kwargs
        Passed to `control.pole_zero_plot` (e.g. ``xlim``, ``ylim``).

    Returns
    -------
    ControlPlot
        ``lines`` has one row per system, [poles, zeros] (an empty list of
        zeros for a ModalClosedLoop).

    Raises
    ------
    TypeError
        If `output` is not a str, or a system is of another kind.
    ValueError
        If the output does not exist or is a prefix of several signals.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> cp = modalctl.pole_zero_comparison([modalctl.closed_loop(b)], ax=Figure().subplots())
    >>> cp.axes.shape
    (1, 1)
    """
    sysd = _systems(systems)
    first = next(iter(sysd.values()))
    out = output if output is not None else _roof_defaults(first)[0]
    if not isinstance(out, str):
        raise TypeError(f"output must be one signal name, got {out!r}")
    data, modal = [], []
    for label, sys in sysd.items():
        names = _outputs(sys, [out])
        if len(names) != 1:
            raise ValueError(f"output must be one signal name, got the prefix "
                            f"{out!r} ({len(names)} signals)")
        if sys.modal_model is not None:     # its zeros need the dense model
            modal.append(label)
            data.append(ct.PoleZeroData(np.asarray(sys.poles(), dtype=complex),
                                        np.zeros(0, dtype=complex), dt=0,
                                        sysname=label))
        else:
            pz = ct.pole_zero_map(sys.to_statespace(names))
            pz.sysname = label
            data.append(pz)
    if title is None:
        title = f"Poles and zeros, ag to {out}"
        if modal:
            title += f" (poles only: {', '.join(modal)})"
    cplt = _plot(ct.pole_zero_plot, data, ax, (1, 1), title, (7.0, 5.0),
                 label=list(sysd), **kwargs)
    a = np.ravel(cplt.axes)[0]
    a.set_xlabel("real part (rad/s)")
    a.set_ylabel("imaginary part (rad/s)")
    return cplt


# ---------------------------------------------------------------------------
# Closed-loop modal frequencies and damping
# ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ModalDampingTable:
    """Closed-loop natural frequencies and damping ratios, one row per mode.

    Attributes
    ----------
    name : str
        Name of the closed loop.
    mode : (N,) ndarray of int
        Zero-based index of the structure's mode the poles belong to (the
        index the API takes; mode 0 is the paper's "mode 1").
    wn : (N,) ndarray
        Closed-loop natural frequency (rad/s): sqrt(p1 p2) of the mode's
        two poles. For an `overdamped` mode it is a parameter of
        q'' + 2 zeta wn q' + wn^2 q = 0, not a frequency of oscillation
        (there is none); tables show its real poles instead.
    zeta : (N,) ndarray
        Closed-loop damping ratio -(p1 + p2) / (2 wn); above 1 for an
        overdamped mode (``control.damp`` reports such a mode as two real
        poles, each with zeta = 1).
    controlled : (N,) ndarray of bool
        True for the modes the controller was designed on.
    wn_open, zeta_open : (N,) ndarray
        Open-loop (uncontrolled) frequency (rad/s) and damping ratio of the
        mode in the controller's design model; NaN without a controller.
        When the loop is evaluated on another structure (model error) these
        are the nominal values, not that structure's own.
    wn_design, zeta_design : (N,) ndarray
        Designed closed-loop values of the controlled modes (rad/s); NaN for
        the uncontrolled ones.
    poles : (N, 2) ndarray of complex
        The two closed-loop poles of each mode (rad/s).
    overdamped : (N,) ndarray of bool
        True for a mode whose two poles are real and distinct (zeta > 1):
        it decays without oscillating. Its `f` is NaN.
    """

    name: str
    mode: np.ndarray
    wn: np.ndarray
    zeta: np.ndarray
    controlled: np.ndarray
    wn_open: np.ndarray
    zeta_open: np.ndarray
    wn_design: np.ndarray
    zeta_design: np.ndarray
    poles: np.ndarray
    overdamped: np.ndarray = None

    def __post_init__(self):
        if self.overdamped is None:
            object.__setattr__(self, "overdamped", _is_overdamped(self.poles))
        for f in ("mode", "wn", "zeta", "controlled", "wn_open", "zeta_open",
                  "wn_design", "zeta_design", "poles", "overdamped"):
            arr = np.array(getattr(self, f))
            arr.flags.writeable = False
            object.__setattr__(self, f, arr)

    @property
    def f(self) -> np.ndarray:
        """Closed-loop natural frequencies (Hz); NaN for an overdamped mode."""
        return np.where(self.overdamped, np.nan, self.wn / (2 * np.pi))

    def rows(self) -> list[dict]:
        """One dict per mode: mode (zero-based), wn (rad/s), f (Hz), zeta, ...

        Also ``overdamped`` and ``poles``: the two closed-loop poles (rad/s)
        as Python complex numbers (real for an overdamped mode).
        """
        return [dict(mode=int(self.mode[k]), wn=float(self.wn[k]),
                     f=float(self.f[k]), zeta=float(self.zeta[k]),
                     controlled=bool(self.controlled[k]),
                     wn_open=float(self.wn_open[k]),
                     zeta_open=float(self.zeta_open[k]),
                     wn_design=float(self.wn_design[k]),
                     zeta_design=float(self.zeta_design[k]),
                     overdamped=bool(self.overdamped[k]),
                     poles=tuple(complex(p) for p in self.poles[k]))
                for k in range(len(self.mode))]

    def __repr__(self) -> str:
        lines = [f"ModalDampingTable({self.name!r})",
                 " mode  controlled  wn (rad/s)    f (Hz)  zeta (%)"
                 "  open wn  open zeta (%)"]
        for r in self.rows():
            if r["overdamped"]:
                cl = f"  overdamped: real poles {format_poles(r['poles'])} rad/s"
                lines.append(f" {r['mode']:4d}  "
                             f"{'yes' if r['controlled'] else 'no':>10}{cl}"
                             f"  (open wn {r['wn_open']:.5g}, zeta "
                             f"{100 * r['zeta_open']:.3f} %)")
                continue
            lines.append(f" {r['mode']:4d}  {'yes' if r['controlled'] else 'no':>10}"
                         f"  {r['wn']:10.5g} {r['f']:9.4g} {100 * r['zeta']:9.3f}"
                         f" {r['wn_open']:8.5g} {100 * r['zeta_open']:14.3f}")
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        head = ("<tr><th>mode</th><th>controlled</th><th>&omega;<sub>n</sub> "
                "(rad/s)</th><th>f (Hz)</th><th>&zeta; (%)</th><th>open-loop "
                "&omega;<sub>n</sub></th><th>open-loop &zeta; (%)</th>"
                "<th>designed &omega;<sub>n</sub></th><th>designed &zeta; (%)"
                "</th></tr>")
        def closed(r):
            if r["overdamped"]:
                return (f"<td colspan='3'>overdamped: real poles "
                        f"{format_poles(r['poles'])} rad/s</td>")
            return (f"<td>{r['wn']:.5g}</td><td>{r['f']:.4g}</td>"
                    f"<td>{100 * r['zeta']:.3f}</td>")
        body = "".join(
            f"<tr><td>{r['mode']}</td><td>{'yes' if r['controlled'] else 'no'}"
            f"</td>{closed(r)}<td>{_nan(r['wn_open'], '.5g')}</td>"
            f"<td>{_nan(100 * r['zeta_open'], '.3f')}</td>"
            f"<td>{_nan(r['wn_design'], '.5g')}</td>"
            f"<td>{_nan(100 * r['zeta_design'], '.3f')}</td></tr>"
            for r in self.rows())
        return (f"<table><caption>Closed-loop modes of {self.name}</caption>"
                f"{head}{body}</table>")


def _nan(x: float, fmt: str) -> str:
    return "&ndash;" if not np.isfinite(x) else format(x, fmt)


def _is_overdamped(poles: np.ndarray) -> np.ndarray:
    """(N,) True where a mode's two poles are real and distinct."""
    poles = np.asarray(poles, dtype=complex).reshape(-1, 2)
    scale = np.maximum(np.abs(poles).max(axis=1), 1e-300)
    real = np.all(np.abs(poles.imag) <= 1e-9 * scale[:, None], axis=1)
    distinct = np.abs(poles[:, 0].real - poles[:, 1].real) > 1e-6 * scale
    return real & distinct & np.all(np.isfinite(poles), axis=1)


def format_poles(poles, digits: int = 4) -> str:
    """Two poles as text: ``-1.336, -96.66`` (real) or ``-0.123 ± 7.56i``."""
    p = [complex(x) for x in poles]
    if all(abs(x.imag) <= 1e-9 * max(abs(x), 1e-300) for x in p):
        return ", ".join(f"{x.real:.{digits}g}" for x in sorted(p, key=lambda x: -x.real))
    x = p[0]
    return f"{x.real:.{digits}g} ± {abs(x.imag):.{digits}g}i"


def _mode_poles(wn, zeta) -> np.ndarray:
    """(N, 2) poles of q'' + 2 zeta wn q' + wn^2 q = 0."""
    wn, zeta = np.asarray(wn, float), np.asarray(zeta, float)
    disc = np.sqrt((zeta ** 2 - 1).astype(complex))
    return np.stack([wn * (-zeta + disc), wn * (-zeta - disc)], axis=1)


def _pair_poles(poles: np.ndarray) -> np.ndarray:
    """Group poles into (N, 2) conjugate (or real) pairs, by frequency."""
    tol = 1e-9 * max(1.0, float(np.abs(poles).max(initial=0.0)))
    upper = poles[poles.imag > tol]
    real = np.sort(poles[np.abs(poles.imag) <= tol].real)
    pairs = [(p, np.conj(p)) for p in upper]
    # Real poles (overdamped modes) are paired in order; the pairing of
    # unrelated real poles is arbitrary without a controller to match to.
    pairs += [(real[k], real[k + 1] if k + 1 < real.size else np.nan)
              for k in range(0, real.size, 2)]
    out = np.array(pairs, dtype=complex).reshape(-1, 2)
    return out[np.argsort(np.sqrt(np.abs(out[:, 0] * out[:, 1])))]


def modal_damping_table(sys: ClosedLoop,
                        controller: ModalController | None = None) -> ModalDampingTable:
    """Closed-loop frequency and damping of every mode, marking controlled ones.

    The poles come from `control.damp` (a StateSpace) or
    `ModalClosedLoop.poles` (a ModalClosedLoop: the poles of its N
    evaluation modes, one row per mode, no dense eigenproblem). With a
    controller each pole is matched to a mode of the structure by an
    optimal assignment (scipy's `linear_sum_assignment`) on the relative
    distance to the expected poles: the designed closed-loop poles of the
    controlled modes and the open-loop poles of the uncontrolled ones. With
    the exact modal filter of the design model the closed loop is
    block-triangular in modal coordinates, so control spillover alone
    leaves the uncontrolled poles in place; they move when the controller
    acts on a structure other than its design model (modelling error,
    observation spillover).

    Parameters
    ----------
    sys : StateSpace or ModalClosedLoop
        A closed loop of the structure (`closed_loop`); a StateSpace has 2n
        states, a ModalClosedLoop 2N (its first N modes).
    controller : ModalController, optional
        The controller of the loop; without it the modes are numbered by
        increasing frequency and none is marked controlled (also for a
        ModalClosedLoop, whose own controller is not looked at, so that
        both kinds give the same table).

    Returns
    -------
    ModalDampingTable
        One row per mode: n rows for a StateSpace, N for a ModalClosedLoop.

    Raises
    ------
    TypeError
        If `sys` is neither a StateSpace nor a ModalClosedLoop, or
        `controller` is not a ModalController.
    ValueError
        If the number of states is not twice the controller's number of
        DOFs (StateSpace), or the ModalClosedLoop's structure has another
        number of DOFs than the controller's.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)
    >>> t = modalctl.modal_damping_table(modalctl.closed_loop(b, c), c)
    >>> bool(t.controlled[0]), round(float(t.zeta[0]), 4)
    (True, 0.1138)
    """
    sys = _check_system(sys, getattr(sys, "name", "sys"))
    if controller is not None and not isinstance(controller, ModalController):
        raise TypeError(f"controller must be a ModalController or None, got "
                        f"{type(controller).__name__}")
    # the poles control.damp reports; a loop in modal form has those of its
    # N evaluation modes (its `modal_model`)
    poles = np.asarray(sys.poles(), dtype=complex)
    evaluation = sys.modal_model
    name = getattr(sys, "name", "") or "closed loop"
    if controller is None:
        pairs = _pair_poles(poles)
        N = pairs.shape[0]
        wn, zeta = _pair_wn_zeta(pairs)
        nan = np.full(N, np.nan)
        return ModalDampingTable(name, np.arange(N), wn, zeta,
                                 np.zeros(N, bool), nan, nan, nan, nan, pairs)
    st = controller.structure
    if evaluation is not None:
        if evaluation.structure.n != st.n:
            raise ValueError(f"sys is a ModalClosedLoop of a structure with "
                             f"n = {evaluation.structure.n} DOFs but the "
                             f"controller's structure has n = {st.n} DOFs")
        N = evaluation.n_modes
        wn_open, zeta_open = _design_modes(controller, N, evaluation)
    else:
        if poles.size < 2 * st.n:        # an estimator adds its error poles
            raise ValueError(f"sys has {poles.size} poles but the controller's "
                             f"structure has n = {st.n} DOFs (2n = {2 * st.n} "
                             f"expected)")
        N = st.n
        wn_open, zeta_open = _design_modes(controller, N)
    ctrl = np.zeros(N, bool)
    ctrl[list(controller.modes)] = True
    wn_design, zeta_design = np.full(N, np.nan), np.full(N, np.nan)
    wn_design[list(controller.modes)] = controller.closed_loop_omega
    zeta_design[list(controller.modes)] = controller.closed_loop_xi
    target_wn = np.where(ctrl, wn_design, wn_open)
    target_z = np.where(ctrl, zeta_design, zeta_open)
    targets = _mode_poles(target_wn, target_z).ravel()   # mode k -> 2k, 2k+1
    scale = np.maximum(np.abs(targets), 1e-12 * max(1.0, np.abs(targets).max()))
    cost = np.abs(poles[:, None] - targets[None, :]) / scale[None, :]
    rows, cols = linear_sum_assignment(cost)
    assigned = np.empty(targets.size, dtype=complex)
    assigned[cols] = poles[rows]
    pairs = assigned.reshape(N, 2)
    wn, zeta = _pair_wn_zeta(pairs)
    return ModalDampingTable(name, np.arange(N), wn, zeta, ctrl, wn_open,
                             zeta_open, wn_design, zeta_design, pairs)


def _design_modes(controller: ModalController, N: int,
                  evaluation=None) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop omega (rad/s) and xi of the first N modes of the design model.

    The controller's own modal model when it has them; else the evaluation
    modes of a ModalClosedLoop of that same structure; else a new modal
    analysis of N modes (sparse for a large model).
    """
    mm = controller.modal_model
    st = controller.structure
    if mm.n_modes < N:
        if evaluation is not None and evaluation.structure is st \
                and evaluation.n_modes >= N:
            mm = evaluation
        else:
            mm = modal_analysis(st, N, mm.normalization)
    return (np.array(mm.omega[:N], dtype=float), np.array(mm.xi[:N], dtype=float))


def _pair_wn_zeta(pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """wn = sqrt(p1 p2), zeta = -(p1 + p2) / (2 wn) of each pole pair."""
    prod = (pairs[:, 0] * pairs[:, 1]).real
    wn = np.sqrt(np.abs(prod))
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = -(pairs[:, 0] + pairs[:, 1]).real / (2 * wn)
    single = ~np.isfinite(pairs[:, 1])          # an unpaired real pole
    wn[single] = np.abs(pairs[single, 0])
    zeta[single] = 1.0
    return wn, zeta


# ---------------------------------------------------------------------------
# H2 norms and white-noise RMS
# ---------------------------------------------------------------------------

def h2_norm_checked(sys: ClosedLoop) -> float:
    """H2 norm of a continuous closed loop (inf when it does not exist).

    ``as_closed_loop(sys).h2_norm()``, the one H2 norm of the package (see
    `h2_norm`), for continuous-time systems. A StateSpace goes through
    `control.norm` (slycot's AB13BD when installed); if python-control
    returns inf for a system whose norm exists (its scipy fallback does for
    many stable systems of about 100 states and more) the norm is
    recomputed from the Gramian.

    A ModalClosedLoop uses its own closed forms (`ModalClosedLoop.h2_norm`)
    on its default `outputs` jointly, summed over groups of outputs when
    there are many; with truncated modes the feed-through of the static
    correction is left out, as that method does, instead of making the
    norm infinite.

    Parameters
    ----------
    sys : ClosedLoop, StateSpace or ModalClosedLoop

    Returns
    -------
    float
        ||G||_2 (output unit per input unit times s^-1/2, see `h2_unit`);
        inf for a system that is not asymptotically stable (the stability
        policy: a stationary quantity in a result is inf) or a StateSpace
        with direct feed-through D != 0 (e.g. the absolute acceleration of
        a truncated modal model).

    Raises
    ------
    TypeError
        If `sys` is not a system (see `as_closed_loop`).
    ValueError
        If `sys` is discrete time.

    See Also
    --------
    h2_norm, h2_table

    Examples
    --------
    >>> import control as ct, modalctl
    >>> round(modalctl.h2_norm_checked(ct.ss([[-1.0]], [[1.0]], [[1.0]], 0)), 6)
    0.707107
    """
    return _check_system(sys, getattr(sys, "name", "sys")).h2_norm()


@dataclass(frozen=True, eq=False)
class H2Table:
    """H2 norms and white-noise RMS responses per channel and design.

    Attributes
    ----------
    designs : tuple of str
        Labels of the systems, in order.
    channels : tuple of str
        Output names; a bare prefix (``"u"``) is the vector of all its
        channels (||G||_2 of the vector is the root sum of squares).
    units : tuple of str
        SI unit of each channel's RMS value.
    h2 : (designs, channels) ndarray
        ||G||_2 from ``ag``, in `h2_units`.
    rms : (designs, channels) ndarray
        sqrt(2 pi S0) ||G||_2: stationary RMS under white-noise ground
        acceleration of two-sided intensity S0 (unit of the channel).
    S0 : float
        Two-sided PSD of the ground acceleration (m^2/s^3 per rad/s).
    h2_units : tuple of str
        SI unit of each channel's H2 norm: the channel's unit per m/s^2
        of ``ag``, times s^-1/2 (`h2_unit`): s^1.5 for displacement and
        drift, s^0.5 for velocity, s^-0.5 for absolute acceleration,
        N s^1.5/m for a force. Derived from `channels` when not given.

    Notes
    -----
    The absolute acceleration of a truncated modal model (fewer modes than
    DOFs) has a direct feed-through from ``ag`` (the truncated modes' share
    of the ground motion), so its H2 norm is infinite; a ModalClosedLoop
    with truncated modes reports the norm of its N-mode part without that
    term (see `h2_norm_checked`). With every mode kept there is no
    feed-through and the norm is finite.
    """

    designs: tuple
    channels: tuple
    units: tuple
    h2: np.ndarray
    rms: np.ndarray
    S0: float
    h2_units: tuple = ()

    def __post_init__(self):
        for f in ("h2", "rms"):
            arr = np.array(getattr(self, f), dtype=float)
            arr.flags.writeable = False
            object.__setattr__(self, f, arr)
        if not self.h2_units:
            object.__setattr__(self, "h2_units",
                               tuple(h2_unit(str(c)) for c in self.channels))

    def value(self, design: str, channel: str, kind: str = "rms") -> float:
        """One entry: `kind` is ``"rms"`` or ``"h2"``."""
        if kind not in ("rms", "h2"):
            raise ValueError(f"kind must be 'rms' or 'h2', got {kind!r}")
        try:
            i, j = self.designs.index(design), self.channels.index(channel)
        except ValueError:
            raise KeyError(f"no entry ({design!r}, {channel!r}); designs "
                           f"{list(self.designs)}, channels "
                           f"{list(self.channels)}") from None
        return float(getattr(self, kind)[i, j])

    def rows(self) -> list[dict]:
        """One dict per (design, channel): design, channel, unit, h2, h2_unit, rms."""
        return [dict(design=d, channel=c, unit=u, h2=float(self.h2[i, j]),
                     h2_unit=self.h2_units[j], rms=float(self.rms[i, j]))
                for i, d in enumerate(self.designs)
                for j, (c, u) in enumerate(zip(self.channels, self.units))]

    def __repr__(self) -> str:
        width = max(12, *(len(d) for d in self.designs)) + 2
        head = f"{'channel':<10} {'unit':<6}" + "".join(
            f"{d:>{width}}" for d in self.designs)
        lines = [f"H2Table(RMS = sqrt(2 pi S0) ||G||_2, S0 = {self.S0:g} "
                 f"m^2/s^3 two-sided)", head]
        for j, (c, u) in enumerate(zip(self.channels, self.units)):
            lines.append(f"{c:<10} {u:<6}" + "".join(
                f"{self.rms[i, j]:>{width}.4g}" for i in range(len(self.designs))))
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        head = ("<tr><th>channel</th><th>RMS unit</th><th>||G||<sub>2</sub> unit"
                "</th>" + "".join(
                    f"<th>{d} ||G||<sub>2</sub></th><th>{d} RMS</th>"
                    for d in self.designs) + "</tr>")
        body = "".join(
            f"<tr><td>{c}</td><td>{u}</td><td>{hu}</td>" + "".join(
                f"<td>{self.h2[i, j]:.4g}</td><td>{self.rms[i, j]:.4g}</td>"
                for i in range(len(self.designs))) + "</tr>"
            for j, (c, u, hu) in enumerate(zip(self.channels, self.units,
                                               self.h2_units)))
        return (f"<table><caption>H2 norms from a<sub>g</sub> and RMS under "
                f"white noise, S<sub>0</sub> = {self.S0:g} m&sup2;/s&sup3; "
                f"(two-sided)</caption>{head}{body}</table>")


def h2_table(systems, outputs: Sequence[str] | None = None, *,
             S0: float) -> H2Table:
    """H2 norms from ``ag`` and the white-noise RMS they imply, per design.

    sigma = sqrt(2 pi S0) ||G||_2 for ground acceleration of two-sided PSD
    S0 on the whole real frequency line (the RMS of the paper's
    band-limited 0-10 Hz noise is slightly lower for channels with content
    above 10 Hz, chiefly acceleration).

    Parameters
    ----------
    systems : mapping {label: StateSpace or ModalClosedLoop} or sequence
        Closed loops (`closed_loop`) with input ``ag``, the two kinds mixed
        if wished. A ModalClosedLoop's norms come from its modal closed
        forms (`ModalClosedLoop.h2_norm`); with truncated modes they leave
        out the feed-through of the static correction (see
        `h2_norm_checked`).
    outputs : sequence of str, optional
        Channels: output names, or a bare prefix for the vector of all its
        channels (``"u"``: every actuator force at once). Default the roof
        displacement and absolute acceleration, the first-story drift, each
        actuator force ``u[j]`` (when there are at most 10 actuators) and
        the force vector ``u``, so a design comparison always shows what
        the control costs.
    S0 : float
        Two-sided PSD of the ground acceleration (m^2/s^3 per rad/s),
        required (keyword); the paper's is ``modalctl.paper.PAPER_S0`` =
        0.0159.

    Returns
    -------
    H2Table
        Norms in `H2Table.h2_units`; a channel with feed-through (the
        absolute acceleration of a truncated StateSpace) has an inf entry.

    Raises
    ------
    ValueError
        If S0 is not positive, a channel does not exist, or a loop is not
        asymptotically stable (the message names its unstable pole: no
        stationary variance exists).

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)
    >>> t = modalctl.h2_table({"MIMSC": modalctl.closed_loop(b, c)}, ["z[5]"], S0=0.0159)
    >>> round(t.value("MIMSC", "z[5]") * 100, 2)  # RMS roof displacement, cm
    2.87
    """
    S0 = val.check_positive_scalar(S0, "S0")
    sysd = _systems(systems)
    first = next(iter(sysd.values()))
    if outputs is None:
        outputs = list(_roof_defaults(first)) + _force_defaults(first)
    elif isinstance(outputs, str):
        outputs = [outputs]
    channels = [str(c) for c in outputs]
    units = [UNITS.get(signal_group(c), "") for c in channels]
    h2 = np.empty((len(sysd), len(channels)))
    for i, (label, sys) in enumerate(sysd.items()):
        for j, c in enumerate(channels):
            h2[i, j] = sys.h2_norm(_outputs(sys, [c]))
        if not np.all(np.isfinite(h2[i])):
            # the stability policy: a table of stationary quantities refuses
            # an unstable loop (a feed-through alone leaves inf entries)
            pole = sys.unstable_pole()
            if pole is not None:
                raise ValueError(unstable_message(pole, f"the closed loop {label!r}")
                                 + ": no stationary variance or H2 norm exists")
    rms = np.sqrt(2 * np.pi * S0) * h2
    return H2Table(tuple(sysd), tuple(channels), tuple(units), h2, rms, S0,
                   tuple(h2_unit(c) for c in channels))


@dataclass(frozen=True, eq=False)
class H2VarianceCheck:
    """Stationary variances from H2 norms beside direct Lyapunov solutions.

    Attributes
    ----------
    kind : str
        The controller's kind.
    S0 : float
        Two-sided PSD (m^2/s^3 per rad/s).
    quantities : tuple of str
        What each row is (roof displacement, modal coordinates of the
        uncontrolled modes).
    units : tuple of str
        Unit of each variance.
    from_h2 : ndarray
        2 pi S0 ||G||_2^2 from `control.norm` on the physical closed loop.
    from_lyapunov : ndarray
        Roof: C X C^T with A X + X A^T + 2 pi S0 B B^T = 0 on the same loop;
        modes: the variances of `spillover` (its modal Lyapunov solution).
    """

    kind: str
    S0: float
    quantities: tuple
    units: tuple
    from_h2: np.ndarray
    from_lyapunov: np.ndarray

    @property
    def relative_difference(self) -> np.ndarray:
        """|H2 - Lyapunov| / |Lyapunov| for every row."""
        ref = np.abs(self.from_lyapunov)
        return np.abs(self.from_h2 - self.from_lyapunov) / np.where(ref > 0, ref, 1.0)

    def rows(self) -> list[dict]:
        """One dict per quantity: quantity, unit, h2, lyapunov, rel_diff."""
        rd = self.relative_difference
        return [dict(quantity=q, unit=u, h2=float(a), lyapunov=float(b),
                     rel_diff=float(r))
                for q, u, a, b, r in zip(self.quantities, self.units,
                                         self.from_h2, self.from_lyapunov, rd)]

    def __repr__(self) -> str:
        width = max(len(f"{q} ({u})") for q, u in zip(self.quantities, self.units))
        lines = [f"H2VarianceCheck({self.kind}, S0 = {self.S0:g} m^2/s^3)",
                 f"{'quantity':<{width}} {'2 pi S0 |G|^2':>14} {'Lyapunov':>14} "
                 f"{'rel. diff':>10}"]
        for r in self.rows():
            lines.append(f"{r['quantity'] + ' (' + r['unit'] + ')':<{width}} "
                         f"{r['h2']:14.6g} {r['lyapunov']:14.6g} "
                         f"{r['rel_diff']:10.2e}")
        return "\n".join(lines)


def h2_variance_check(structure: Structure, controller: ModalController,
                      S0: float, *,
                      spillover_report=None) -> H2VarianceCheck:
    """Check sigma^2 = 2 pi S0 ||G||_2^2 against Lyapunov solutions.

    Rows: the roof displacement (physical closed loop, Lyapunov solve of
    its 2n states) and the modal coordinate q_i of every uncontrolled mode
    (output q_i = phi_i^T M z / m_i* added to the physical closed loop;
    Lyapunov value from `spillover`, which solves the modal closed loop).
    Agreement to round-off ties the frequency-domain tables to the
    spillover report.

    Parameters
    ----------
    structure : Structure
    controller : ModalController
    S0 : float
        Two-sided PSD of the ground acceleration (m^2/s^3 per rad/s).
    spillover_report : SpilloverReport, optional
        `spillover(structure, controller, S0)` if already computed (it
        integrates PSDs and takes a fraction of a second).

    Returns
    -------
    H2VarianceCheck

    Raises
    ------
    ValueError
        If `spillover_report` is for another controller kind or S0.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> chk = modalctl.h2_variance_check(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1), 0.0159)
    >>> bool(chk.relative_difference.max() < 1e-6)
    True
    """
    from ..loop.closed_loop import closed_loop
    from .spillover import spillover
    check_structure_and_controller(structure, controller)
    S0 = val.check_positive_scalar(S0, "S0")
    cl = closed_loop(structure, controller)
    n = structure.n
    roof = select_channels(cl, [f"z[{n - 1}]"])
    A, B, C = (np.asarray(x) for x in (roof.A, roof.B, roof.C))
    X = sla.solve_continuous_lyapunov(A, -2 * np.pi * S0 * (B @ B.T))
    quantities = [f"roof displacement z[{n - 1}] variance"]
    units = ["m^2"]
    h2 = [2 * np.pi * S0 * h2_norm_checked(roof) ** 2]
    lyap = [float((C @ X @ C.T)[0, 0])]

    rep = spillover_report
    if rep is None:
        rep = spillover(structure, controller, S0)
    elif rep.kind != controller.kind or rep.S0 != S0 \
            or tuple(rep.controlled) != tuple(controller.modes):
        raise ValueError(f"spillover_report is for {rep.kind} with S0 = {rep.S0:g} "
                         f"and modes {list(rep.controlled)}, not for this "
                         f"{controller.kind} controller with S0 = {S0:g}")
    mm = controller.modal_model
    if not (mm.structure is structure and mm.is_complete):
        mm = modal_analysis(structure, structure.n, mm.normalization)
    F = np.asarray((structure.M @ mm.Phi).T) / mm.m_star[:, None]   # q = F z
    Cq = np.hstack([F, np.zeros_like(F)])
    for k, i in enumerate(rep.uncontrolled):
        sys_q = ct.ss(cl.A, cl.B, Cq[i:i + 1], 0.0)
        quantities.append(f"uncontrolled mode {i} q variance")
        units.append("m^2" if mm.normalization != "mass" else "kg m^2")
        h2.append(2 * np.pi * S0 * h2_norm_checked(sys_q) ** 2)
        lyap.append(float(rep.var_q["with"][k]))
    return H2VarianceCheck(controller.kind, S0, tuple(quantities), tuple(units),
                           np.array(h2), np.array(lyap))
