"""Pole-zero maps of closed loops from ``ag`` to one output.
"""

from __future__ import annotations

import control as ct
import numpy as np

from .frequency import _outputs, _plot, _roof_defaults, _systems

__all__ = ['pole_zero_comparison']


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
