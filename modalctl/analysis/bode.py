"""Bode magnitude (and phase) of closed loops from ``ag``, designs overlaid.
"""

from __future__ import annotations

from typing import Sequence

import control as ct
import numpy as np

from .frequency import (_frequency_label, _frequency_response, _magnitude_label,
                        _omega_grid, _outputs, _plot, _roof_defaults, _systems)

__all__ = ['bode_comparison']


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
