"""Figures in the style of the paper's time-history plots (matplotlib).

- `plot_time_histories`: uncontrolled and controlled responses overlaid
  (Figs. 3-5, 12-13);
- `plot_higher_mode_contributions`: the part of a response carried by the
  uncontrolled modes, IMSC against MIMSC against the uncontrolled structure
  (Figs. 6-8);
- `plot_ground_motion`: the excitation (Figs. 2, 11).

Computing and drawing are separate, as in python-control: the data come
from `simulate`, `compare`, `higher_mode_response` and
`higher_mode_contributions_response` (results that are
`control.TimeResponseData`) or are a `GroundMotion`, and these functions
only draw them (`plot_higher_mode_contributions` computes its data first
when it is given the structure). Every function returns a `control.ControlPlot` (``.figure``,
``.axes``, ``.lines``, ``.legend``); axes are labelled with units. Each
takes ``ax=`` (axes of a figure the caller owns, e.g. a
`matplotlib.figure.Figure` made without pyplot); only without it is
`matplotlib.pyplot` imported, to make a new figure. By default responses
are drawn in the engineering display units of tables
(``_core.signals.DISPLAY_UNITS``: cm, cm/s, cm/s^2, kN);
``units="SI"`` draws m, m/s, m/s^2, N.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import control as ct
import numpy as np

from ..design.controller import ModalController
from ..excitation.ground_motion import G, GroundMotion
from .._core.signals import DISPLAY_UNITS, UNITS as SIGNAL_UNITS, split_signal
from .simulate import (Comparison, SimulationResult, _check_controllers, _design_labels,
                       higher_mode_response)
from .frequency import _data_or_compute

__all__ = ["plot_time_histories", "plot_higher_mode_contributions",
           "plot_ground_motion", "higher_mode_contributions_response",
           "HigherModeContributionsResponse"]

# Words for the y-axis labels of each signal group.
_QUANTITY = {"z": "displacement", "v": "velocity",
             "a": "absolute acceleration", "drift": "interstory drift",
             "u": "control force"}

_UNIT_SYSTEMS = ("table", "SI")


def _scale(group: str, units: str) -> tuple[float, str]:
    """(factor from SI, unit text) of a signal group."""
    if units not in _UNIT_SYSTEMS:
        raise ValueError(f"units must be 'table' (cm, cm/s, cm/s^2, kN) or 'SI', "
                         f"got {units!r}")
    if units == "SI" or group not in DISPLAY_UNITS:
        return 1.0, SIGNAL_UNITS.get(group, "")
    factor, unit, _ = DISPLAY_UNITS[group]
    return factor, unit


def _ylabel(signal: str, unit: str) -> str:
    group, _ = split_signal(signal)
    return f"{_QUANTITY.get(group, group)} {signal} ({unit})" if unit else signal


def _signals(signal: Any) -> list[str]:
    try:
        items = [signal] if isinstance(signal, str) else list(signal)
    except TypeError:  # not iterable, e.g. an int
        items = []
    if not items or not all(isinstance(s, str) for s in items):
        raise TypeError(f"signal must be a signal name such as 'z[5]' or a "
                        f"sequence of them, got {signal!r}")
    return items


def _axes(ax: Any, count: int, height: float = 2.6):
    """`count` stacked axes sharing time, or the given ones."""
    if ax is None:
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(count, 1, sharex=True, squeeze=False,
                                 figsize=(7.0, 0.6 + height * count),
                                 layout="constrained")
        return fig, list(axes[:, 0])
    axes = [ax] if hasattr(ax, "plot") else list(ax)
    if len(axes) != count:
        raise ValueError(f"ax must provide one Axes per signal ({count}), got "
                         f"{len(axes)}")
    return axes[0].figure, axes


def _control_plot(axes: list, legends: list) -> ct.ControlPlot:
    """python-control's plot object of stacked `axes` (one column)."""
    ax_array = np.empty((len(axes), 1), dtype=object)
    lines = np.empty((len(axes), 1), dtype=object)
    legend = np.empty((len(axes), 1), dtype=object)
    for i, a in enumerate(axes):
        ax_array[i, 0], lines[i, 0], legend[i, 0] = a, list(a.get_lines()), legends[i]
    return ct.ControlPlot(lines, ax_array, axes[0].figure, legend=legend)


def _window(time: np.ndarray, t_max: float | None) -> np.ndarray:
    if t_max is None:
        return np.ones(time.shape, dtype=bool)
    t_max = float(t_max)
    if not t_max > 0:
        raise ValueError(f"t_max must be positive (s), got {t_max}")
    return time <= t_max + 1e-9


def _named_results(data: Any, labels: Any) -> list[tuple[str, SimulationResult]]:
    if isinstance(data, Comparison):
        pairs = list(data.results.items())
    elif isinstance(data, SimulationResult):
        pairs = [(data.name or "response", data)]
    elif isinstance(data, Mapping):
        pairs = list(data.items())
    else:
        try:
            items = list(data)
        except TypeError:
            items = None
        if not items or not all(isinstance(r, SimulationResult) for r in items):
            raise TypeError(f"results_or_comparison must be a Comparison, a "
                            f"SimulationResult, or a sequence or mapping of "
                            f"SimulationResult, got {type(data).__name__}")
        pairs = [(r.name or f"response {k + 1}", r) for k, r in enumerate(items)]
    for label, r in pairs:
        if not isinstance(r, SimulationResult):
            raise TypeError(f"{label!r} is not a SimulationResult")
    if labels is not None:
        labels = [labels] if isinstance(labels, str) else list(labels)
        if len(labels) != len(pairs):
            raise ValueError(f"labels must give one name per response "
                             f"({len(pairs)}), got {len(labels)}")
        pairs = [(str(lab), r) for lab, (_, r) in zip(labels, pairs)]
    return pairs


def _style(k: int) -> dict:
    """The first curve (uncontrolled) thin grey, then distinct colours."""
    if k == 0:
        return dict(color="0.55", linewidth=0.9)
    return dict(color=f"C{(k - 1) % 10}", linewidth=1.1)


def plot_time_histories(results_or_comparison: Comparison | SimulationResult
                        | Sequence[SimulationResult] | Mapping[str, SimulationResult],
                        signal: str | Sequence[str] = "z[5]", *,
                        labels: Sequence[str] | None = None,
                        t_max: float | None = None, units: str = "table",
                        ax=None, title: str | None = None) -> ct.ControlPlot:
    """Overlay the time histories of one or more simulations (Figs. 3-5, 12-13).

    Parameters
    ----------
    results_or_comparison : Comparison, SimulationResult, or sequence / mapping of them
        A `Comparison` draws the uncontrolled response and every design; a
        sequence draws each result (named by its ``name``); a mapping draws
        each value with its key as legend entry.
    signal : str or sequence of str, optional
        Signal name, e.g. ``"z[5]"`` (roof displacement of the six-story
        building) or ``"a[-1]"`` (roof acceleration); a sequence draws one
        stacked axes per signal. Default ``"z[5]"``.
    labels : sequence of str, optional
        Legend entries replacing the default names, one per response.
    t_max : float, optional
        Draw only t <= t_max (s).
    units : {"table", "SI"}, optional
        ``"table"`` (default): the display units of `compare`'s tables,
        cm, cm/s, cm/s^2, kN; ``"SI"``: m, m/s, m/s^2, N.
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw in (one per signal); default a new figure.
    title : str, optional
        Title of the (first) axes.

    Returns
    -------
    control.ControlPlot
        ``axes`` and ``lines`` of shape (n_signals, 1), one line per
        response in each axes; ``figure``; ``legend`` per axes.

    Raises
    ------
    TypeError
        If the data or signal have the wrong type.
    KeyError
        If a result lacks the signal.
    ValueError
        If `labels`, `ax` or `units` do not fit.

    See Also
    --------
    simulate, compare : the data drawn here.
    control.TimeResponseData.plot : python-control's own plot of one result.

    Examples
    --------
    >>> import modalctl                                      # doctest: +SKIP
    >>> cmp = modalctl.compare(b, design, motion)            # doctest: +SKIP
    >>> cp = plot_time_histories(cmp, ["a[5]", "v[5]", "z[5]"])  # doctest: +SKIP
    >>> cp.axes.shape                                         # doctest: +SKIP
    (3, 1)
    """
    pairs = _named_results(results_or_comparison, labels)
    signals = _signals(signal)
    _, axes = _axes(ax, len(signals))
    legends = []
    for a, sig in zip(axes, signals):
        factor, unit = _scale(split_signal(sig)[0], units)
        for k, (label, r) in enumerate(pairs):
            keep = _window(r.time, t_max)
            a.plot(r.time[keep], factor * r.signals[sig][keep], label=label,
                   **_style(k))
        a.set_ylabel(_ylabel(sig, unit))
        a.grid(True, linewidth=0.3)
        legends.append(a.legend(loc="upper right", fontsize="small"))
    axes[-1].set_xlabel("time (s)")
    if title is not None:
        axes[0].set_title(title)
    return _control_plot(axes, legends)


@dataclass(frozen=True, eq=False)
class HigherModeContributionsResponse:
    """The responses of the uncontrolled modes per design: what
    `plot_higher_mode_contributions` draws.

    Attributes
    ----------
    modes : tuple of int
        Zero-based indices of the modes kept (by default those no
        controller controls).
    results : mapping {label: SimulationResult}
        Read-only; the uncontrolled structure's first (``"uncontrolled"``)
        when included, then each design's `higher_mode_response`: signals
        in SI units (m, m/s, m/s^2 absolute, N), time in s.
    include_uncontrolled : bool
        Whether `results` starts with the uncontrolled structure.

    See Also
    --------
    higher_mode_contributions_response : computes it.
    plot_higher_mode_contributions : draws it.
    """

    modes: tuple
    results: Mapping[str, SimulationResult]
    include_uncontrolled: bool = True

    def __post_init__(self):
        object.__setattr__(self, "modes", tuple(int(k) for k in self.modes))
        object.__setattr__(self, "results", MappingProxyType(dict(self.results)))

    def __repr__(self) -> str:
        return (f"HigherModeContributionsResponse(modes={list(self.modes)}, "
                f"results={list(self.results)})")


def higher_mode_contributions_response(structure, controllers: ModalController
                                       | Sequence[ModalController], motion: GroundMotion,
                                       *, modes: Sequence[int] | None = None,
                                       labels: Sequence[str] | None = None,
                                       include_uncontrolled: bool = True
                                       ) -> HigherModeContributionsResponse:
    """The contribution of the uncontrolled modes to the response, per design
    (the data of `plot_higher_mode_contributions`, Figs. 6-8).

    ``{label: higher_mode_response(structure, c, motion, modes=modes)}``
    for each design, after the uncontrolled structure's.

    Parameters
    ----------
    structure : Structure
        The structure.
    controllers : ModalController or sequence of ModalController
        The designs (e.g. IMSC and MIMSC).
    motion : GroundMotion
        Ground acceleration (m/s^2).
    modes : sequence of int, optional
        Zero-based indices of the modes to keep; default every mode that no
        controller controls.
    labels : sequence of str, optional
        Names of the designs (default their kind).
    include_uncontrolled : bool, optional
        Also compute the uncontrolled structure's higher-mode response
        (default True).

    Returns
    -------
    HigherModeContributionsResponse

    Raises
    ------
    TypeError, ValueError
        As `higher_mode_response`; ValueError if the controllers leave no
        mode uncontrolled.

    See Also
    --------
    plot_higher_mode_contributions : draws the result.
    higher_mode_response : the response of one design.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)
    >>> motion = modalctl.near_fault_substitute()
    >>> modalctl.higher_mode_contributions_response(b, c, motion, labels=["MIMSC"])
    HigherModeContributionsResponse(modes=[1, 2, 3, 4, 5], results=['uncontrolled', 'MIMSC'])
    """
    items = _check_controllers(controllers)
    names = _design_labels(items, labels)
    if modes is None:
        controlled = set().union(*(set(c.modes) for c in items))
        modes = [k for k in range(structure.n) if k not in controlled]
        if not modes:
            raise ValueError("the controllers leave no mode uncontrolled; pass "
                             "modes=...")
    results: dict[str, SimulationResult] = {}
    if include_uncontrolled:
        results["uncontrolled"] = higher_mode_response(structure, None, motion,
                                                       modes=modes)
    for c, label in zip(items, names):
        results[label] = higher_mode_response(structure, c, motion, modes=modes)
    return HigherModeContributionsResponse(tuple(modes), results, include_uncontrolled)


def plot_higher_mode_contributions(structure, controllers: ModalController
                                   | Sequence[ModalController] | None = None,
                                   motion: GroundMotion | None = None,
                                   *, signals: str | Sequence[str] = ("a[-1]", "v[-1]", "z[-1]"),
                                   modes: Sequence[int] | None = None,
                                   labels: Sequence[str] | None = None,
                                   t_max: float | None = 5.0,
                                   include_uncontrolled: bool | None = None,
                                   units: str = "table", ax=None,
                                   title: str | None = None) -> ct.ControlPlot:
    """The contribution of the uncontrolled modes to a response (Figs. 6-8).

    For the uncontrolled structure and each design the response of the
    higher (uncontrolled) modes is rebuilt by `higher_mode_response` and
    drawn over the first `t_max` seconds (the paper shows 5 s). With MIMSC
    (D = I) the curve coincides with the uncontrolled one; IMSC with
    control spillover departs from it.

    Parameters
    ----------
    structure : Structure or HigherModeContributionsResponse
        The structure; or the data of `higher_mode_contributions_response`,
        drawn as it is (compute once, draw many times): `controllers`,
        `motion`, `modes`, `labels` and `include_uncontrolled` are then
        those of the data and left out.
    controllers : ModalController or sequence of ModalController
        The designs (e.g. IMSC and MIMSC); required with a structure.
    motion : GroundMotion
        Ground acceleration (m/s^2); required with a structure.
    signals : str or sequence of str, optional
        Signals, one stacked axes each; default roof acceleration (absolute,
        see `higher_mode_response`), velocity and displacement.
    modes : sequence of int, optional
        Zero-based indices of the modes to keep; default every mode that no
        controller controls.
    labels : sequence of str, optional
        Names of the designs (default their kind).
    t_max : float or None, optional
        Draw t <= t_max (s); default 5 s, None for the whole record.
    include_uncontrolled : bool, optional
        Also draw the uncontrolled structure's higher-mode response
        (default True).
    units : {"table", "SI"}, optional
        Units of the curves (default cm, cm/s, cm/s^2).
    ax : matplotlib Axes or sequence of Axes, optional
        Axes to draw in, one per signal.
    title : str, optional
        Title of the first axes (default names the modes).

    Returns
    -------
    control.ControlPlot
        As `plot_time_histories`: one row of axes per signal.

    Raises
    ------
    TypeError, ValueError
        As `higher_mode_response` and `plot_time_histories`; ValueError if
        the controllers leave no mode uncontrolled; TypeError for data
        given with arguments that choose what is computed, or a structure
        without controllers and motion.

    See Also
    --------
    higher_mode_contributions_response : the data; this function draws
        ``{label: higher_mode_response(structure, c, motion, modes=modes)}``
        (and the uncontrolled structure's) with `plot_time_histories`.

    Examples
    --------
    >>> cp = plot_higher_mode_contributions(b, [imsc_design, mimsc_design],
    ...                                     motion)           # doctest: +SKIP
    """
    def compute() -> HigherModeContributionsResponse:
        if controllers is None or motion is None:
            raise TypeError("controllers and motion are required with a structure "
                            "(or pass a HigherModeContributionsResponse)")
        return higher_mode_contributions_response(
            structure, controllers, motion, modes=modes, labels=labels,
            include_uncontrolled=True if include_uncontrolled is None
            else include_uncontrolled)

    data = _data_or_compute(structure, HigherModeContributionsResponse, compute,
                            controllers=controllers, motion=motion, modes=modes,
                            labels=labels, include_uncontrolled=include_uncontrolled)
    modes, results = data.modes, dict(data.results)
    if title is None:
        title = f"contribution of modes {', '.join(str(k) for k in modes)}"
    cplt = plot_time_histories(results, signals, t_max=t_max, units=units, ax=ax,
                               title=title)
    if not data.include_uncontrolled:
        # _style greys the first curve: recolour so every design is distinct
        for i, a in enumerate(cplt.axes[:, 0]):
            for k, line in enumerate(a.get_lines()):
                line.set_color(f"C{k % 10}")
            cplt.legend[i, 0] = a.legend(loc="upper right", fontsize="small")
    return cplt


def plot_ground_motion(motion: GroundMotion, *, units: str = "m/s2", ax=None,
                       title: str | None = None) -> ct.ControlPlot:
    """The ground acceleration against time (Figs. 2, 11).

    Parameters
    ----------
    motion : GroundMotion
        The record.
    units : {"m/s2", "g", "cm/s2"}, optional
        Units of the acceleration axis (default m/s^2).
    ax : matplotlib Axes, optional
        Axes to draw in; default a new figure.
    title : str, optional
        Title (default the record's name and PGA).

    Returns
    -------
    control.ControlPlot
        One axes (shape (1, 1)) with one line.

    Raises
    ------
    TypeError
        If `motion` is not a GroundMotion.
    ValueError
        If `units` is unknown.

    Examples
    --------
    >>> from modalctl import near_fault_substitute
    >>> from matplotlib.figure import Figure
    >>> cp = plot_ground_motion(near_fault_substitute(), units="g",
    ...                         ax=Figure().add_subplot())
    >>> cp.axes[0, 0].get_ylabel()
    'ground acceleration (g)'
    """
    if not isinstance(motion, GroundMotion):
        raise TypeError(f"motion must be a GroundMotion, got {type(motion).__name__}")
    factors = {"m/s2": (1.0, "m/s^2"), "g": (1.0 / G, "g"), "cm/s2": (100.0, "cm/s^2")}
    if units not in factors:
        raise ValueError(f"units must be 'm/s2', 'g' or 'cm/s2', got {units!r}")
    factor, unit = factors[units]
    _, (a,) = _axes(ax, 1, height=2.8)
    a.plot(motion.time, factor * motion.acceleration, color="k", linewidth=0.7,
           label=motion.name or "ground acceleration")
    a.set_xlabel("time (s)")
    a.set_ylabel(f"ground acceleration ({unit})")
    a.grid(True, linewidth=0.3)
    legend = a.legend(loc="upper right", fontsize="small")
    if title is None:
        title = (f"{motion.name or 'ground motion'}: PGA {motion.pga:.3g} m/s^2 "
                 f"({motion.pga_g:.3g} g)")
    a.set_title(title, fontsize="medium")
    return _control_plot([a], [legend])
