"""Singular values of the multi-output transfer from ``ag``, designs overlaid.
"""

from __future__ import annotations

import control as ct
import numpy as np

from .._core import config
from .._core.signals import signal_group
from ..loop.interface import ClosedLoop
from ..loop.plant import system_name
from .frequency import _frequency_label, _omega_grid, _outputs, _plot, _systems
from .units import gain_unit

__all__ = ['singular_values_comparison']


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
