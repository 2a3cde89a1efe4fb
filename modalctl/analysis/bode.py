"""Bode magnitude (and phase) of closed loops from ``ag``, designs overlaid.

Computing and drawing are separate, as in python-control
(`control.frequency_response` returns data, `control.bode_plot` draws it):
`bode_comparison_response` returns a `BodeComparisonResponse`, and
`bode_comparison` draws one (computing it first when given the systems).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import control as ct
import numpy as np

from ..loop.plant import system_name
from .frequency import (_data_or_compute, _freeze, _frequency_label, _frequency_response,
                        _grid_text, _magnitude_label, _omega_grid, _outputs, _plot,
                        _roof_defaults, _systems)
from .units import gain_unit

__all__ = ["bode_comparison", "bode_comparison_response", "BodeComparisonResponse"]


@dataclass(frozen=True, eq=False)
class BodeComparisonResponse:
    """Frequency responses from ``ag`` of the closed loops compared: what
    `bode_comparison` draws.

    Attributes
    ----------
    designs : tuple of str
        Labels of the systems, in order.
    outputs : tuple of str
        Output names (prefixes resolved), the same for every design.
    units : tuple of str
        SI unit of each output's gain |G| = output / ag (`gain_unit`), e.g.
        ``"s^2"`` (m per m/s^2) for a displacement, ``"1"`` for an absolute
        acceleration, ``"N s^2/m"`` for a force.
    omega : (n_omega,) ndarray
        Frequencies (rad/s), increasing.
    response : (n_designs, n_outputs, n_omega) complex ndarray
        G(i omega) from ``ag`` (m/s^2) to each output, in `units`.

    See Also
    --------
    bode_comparison_response : computes it.
    bode_comparison : draws it.
    control.FrequencyResponseData : python-control's own frequency response.
    """

    designs: tuple
    outputs: tuple
    units: tuple
    omega: np.ndarray
    response: np.ndarray

    def __post_init__(self):
        _freeze(self, ("omega",), float)
        _freeze(self, ("response",), complex)

    @property
    def magnitude(self) -> np.ndarray:
        """|G(i omega)| (in `units`), shaped as `response`."""
        return np.abs(self.response)

    @property
    def phase(self) -> np.ndarray:
        """Phase of G(i omega) (rad), unwrapped along frequency."""
        return np.unwrap(np.angle(self.response), axis=-1)

    def frequency_responses(self) -> list[ct.FrequencyResponseData]:
        """One python-control `FrequencyResponseData` per design, labelled by its design."""
        out = []
        for label, r in zip(self.designs, self.response):
            frd = ct.frd(r[:, None, :], self.omega, inputs=["ag"],
                         outputs=list(self.outputs), name=system_name(label))
            # the legend shows the label as given ("IMSC (Ex. 1)"), which
            # python-control would refuse as a system name
            frd.sysname = label
            out.append(frd)
        return out

    def __repr__(self) -> str:
        return (f"BodeComparisonResponse(designs={list(self.designs)}, "
                f"outputs={list(self.outputs)}, {_grid_text(self.omega)})")


def bode_comparison_response(systems, outputs: Sequence[str] | None = None,
                             omega=None) -> BodeComparisonResponse:
    r"""Frequency responses from ``ag`` to chosen outputs, per design (the data
    of `bode_comparison`).

    For each closed loop the transfer function G(s) from the ground
    acceleration to each output is evaluated on the imaginary axis,

    .. math::

        G(i\omega) = C (i\omega I - A)^{-1} B + D,

    by `control.frequency_response` for a StateSpace and by modal
    superposition for a ModalClosedLoop
    (`ModalClosedLoop.frequency_response`, no dense model).

    Parameters
    ----------
    systems : mapping {label: StateSpace or ModalClosedLoop} or sequence
        Closed loops to compare, all with input ``ag`` (m/s^2); the two
        kinds may be mixed.
    outputs : sequence of str, optional
        Output names or prefixes; default roof displacement ``z[n-1]`` (m),
        roof absolute acceleration ``a[n-1]`` (m/s^2) and first-story drift
        ``drift[0]`` (m).
    omega : array_like, optional
        Frequencies (rad/s); default log-spaced a decade beyond the poles,
        with the damped natural frequencies added so peaks are resolved.

    Returns
    -------
    BodeComparisonResponse
        G(i omega) in SI units (output unit per m/s^2), one row per design.

    Raises
    ------
    TypeError, ValueError
        For systems that are neither StateSpace nor ModalClosedLoop,
        outputs that do not exist, non-positive frequencies, or outputs
        that resolve to other channels in one system than in another.

    See Also
    --------
    bode_comparison : draws the result.
    singular_values_comparison_response : the norm of a vector of outputs.
    pole_zero_comparison_response : the poles and zeros of the same loops.
    h2_table : the H2 norm, the RMS of G over all frequencies.
    control.frequency_response : python-control's own.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> data = modalctl.bode_comparison_response({"uncontrolled": modalctl.closed_loop(b)},
    ...                                          ["z[5]"], omega=[1.0, 10.0])
    >>> data
    BodeComparisonResponse(designs=['uncontrolled'], outputs=['z[5]'], 2 frequencies 1..10 rad/s)
    >>> data.response.shape, data.units
    ((1, 1, 2), ('s^2',))
    """
    sysd = _systems(systems)
    first = next(iter(sysd.values()))
    names = outputs if outputs is not None else _roof_defaults(first)
    outs = {k: _outputs(s, names) for k, s in sysd.items()}
    channels = outs[next(iter(outs))]
    for label, o in outs.items():
        if o != channels:
            raise ValueError(f"outputs must be the same channels in every system: "
                             f"{next(iter(outs))!r} has {channels}, {label!r} has {o}")
    w = _omega_grid(sysd, omega)
    resp = [np.asarray(_frequency_response(s, outs[k], w, k).frdata)[:, 0, :]
            for k, s in sysd.items()]
    return BodeComparisonResponse(tuple(sysd), tuple(channels),
                                  tuple(gain_unit(c) for c in channels), w,
                                  np.stack(resp))


def bode_comparison(systems, outputs: Sequence[str] | None = None,
                    omega=None, *, phase: bool = False, title: str | None = None,
                    ax=None, **kwargs) -> ct.ControlPlot:
    """Bode magnitude (and phase) from ``ag`` to chosen outputs, designs overlaid.

    Parameters
    ----------
    systems : mapping {label: StateSpace or ModalClosedLoop}, sequence, or BodeComparisonResponse
        Closed loops to compare (e.g. ``{"uncontrolled": closed_loop(b),
        "IMSC": ..., "MIMSC": ...}``), all with input ``ag`` (m/s^2); the
        two kinds may be mixed. A ModalClosedLoop's response is its modal
        superposition (`ModalClosedLoop.frequency_response`). Or the data
        of `bode_comparison_response`, drawn as it is (compute once, draw
        many times); `outputs` and `omega` are then left out.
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
        outputs that do not exist, or `ax` of the wrong kind or number;
        TypeError for `outputs` or `omega` given with data.

    See Also
    --------
    bode_comparison_response : the data drawn here.
    singular_values_comparison, pole_zero_comparison, h2_table
    control.bode_plot : python-control's own, which draws here.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> axes = Figure().subplots(3, 1, squeeze=False)     # drawn without pyplot
    >>> cp = modalctl.bode_comparison({"uncontrolled": modalctl.closed_loop(b)}, ax=axes)
    >>> cp.axes.shape
    (3, 1)
    >>> data = modalctl.bode_comparison_response({"uncontrolled": modalctl.closed_loop(b)})
    >>> modalctl.bode_comparison(data, ax=Figure().subplots(3, 1, squeeze=False)).axes.shape
    (3, 1)
    """
    data = _data_or_compute(systems, BodeComparisonResponse,
                            lambda: bode_comparison_response(systems, outputs, omega),
                            outputs=outputs, omega=omega)
    # bode_plot's `label` keyword fails for non-square MIMO data in
    # python-control 0.10.2 (labels indexed (system, output, input) but
    # shaped (system, input, output)); the system name labels each line.
    resp = data.frequency_responses()
    labels = data.outputs
    nrows = len(labels) * (2 if phase else 1)
    cplt = _plot(ct.bode_plot, resp, ax, (nrows, 1),
                 title or "Ground acceleration to response: " + ", ".join(data.designs),
                 (7.0, 2.2 * nrows + 0.8), plot_phase=phase, **kwargs)
    axs = np.asarray(cplt.axes).reshape(nrows, 1)
    step = 2 if phase else 1
    for i, name in enumerate(labels):
        axs[step * i, 0].set_ylabel(_magnitude_label(name, kwargs))
        if phase:
            axs[step * i + 1, 0].set_ylabel(f"phase {name}/ag (deg)")
    axs[-1, 0].set_xlabel(_frequency_label(kwargs))
    return cplt
