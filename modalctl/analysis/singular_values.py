"""Singular values of the multi-output transfer from ``ag``, designs overlaid.

Computing and drawing are separate, as in python-control
(`control.singular_values_response` returns data,
`control.singular_values_plot` draws it):
`singular_values_comparison_response` returns a
`SingularValuesComparisonResponse`, and `singular_values_comparison` draws
one (computing it first when given the systems).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from .._core import config
from .._core.signals import signal_group
from ..loop.interface import ClosedLoop
from ..loop.plant import system_name
from .frequency import (_data_or_compute, _freeze, _frequency_label, _grid_text,
                        _omega_grid, _outputs, _plot, _systems)
from .units import gain_unit

__all__ = ["singular_values_comparison", "singular_values_comparison_response",
           "SingularValuesComparisonResponse"]


@dataclass(frozen=True, eq=False)
class SingularValuesComparisonResponse:
    """The singular value from ``ag`` of each closed loop's output vector: what
    `singular_values_comparison` draws.

    Attributes
    ----------
    designs : tuple of str
        Labels of the systems, in order.
    outputs : tuple of tuple of str
        The outputs of each design's vector (prefixes resolved; e.g. every
        ``drift[i]``, whose number may differ between structures).
    unit : str
        SI unit of sigma: the outputs' unit per m/s^2 of ``ag`` when the
        first design's outputs share one (``"s^2"`` for drifts,
        `gain_unit`), else ``"SI"``.
    omega : (n_omega,) ndarray
        Frequencies (rad/s), increasing.
    sigma : (n_designs, n_omega) ndarray
        The one singular value of the k x 1 transfer G(i omega) from
        ``ag`` (m/s^2) to the output vector, in `unit`.

    See Also
    --------
    singular_values_comparison_response : computes it.
    singular_values_comparison : draws it.
    """

    designs: tuple
    outputs: tuple
    unit: str
    omega: np.ndarray
    sigma: np.ndarray

    def __post_init__(self):
        _freeze(self, ("omega", "sigma"), float)

    def frequency_responses(self) -> list[ct.FrequencyResponseData]:
        """One 1 x 1 python-control `FrequencyResponseData` of sigma per design."""
        return [ct.frd(sig[None, None, :], self.omega, inputs=["ag"], outputs=["|y|"],
                       name=system_name(label))
                for label, sig in zip(self.designs, self.sigma)]

    def __repr__(self) -> str:
        counts = ", ".join(str(len(o)) for o in self.outputs)
        return (f"SingularValuesComparisonResponse(designs={list(self.designs)}, "
                f"outputs per design: {counts}, unit={self.unit!r}, "
                f"{_grid_text(self.omega)})")


def _norm_response(sys: ClosedLoop, outputs: list[str], w: np.ndarray) -> np.ndarray:
    """|G(i w)| of the output vector of a closed loop, at each frequency.

    With the single input ``ag`` the one singular value of the k x 1
    response is the Euclidean norm of the column, so the k outputs are
    summed in groups and never held at once for all frequencies.
    """
    total = np.zeros(w.size)
    chunk = config.get("modal_output_chunk")
    for lo in range(0, len(outputs), chunk):
        part = sys.frequency_response(w, outputs=outputs[lo:lo + chunk])
        total += np.sum(np.abs(np.asarray(part.frdata)[:, 0, :]) ** 2, axis=0)
    return np.sqrt(total)


def singular_values_comparison_response(systems, outputs=None,
                                        omega=None) -> SingularValuesComparisonResponse:
    r"""The singular value of the transfer from ``ag`` to a vector of outputs,
    per design (the data of `singular_values_comparison`).

    The singular values of G(i omega) are the square roots of the
    eigenvalues of :math:`G^H G`; with the single input ``ag`` G is a
    k x 1 column and has one, its Euclidean norm [1]_:

    .. math::

        \sigma(\omega) = \sqrt{\lambda_{\max}\big(G(i\omega)^H G(i\omega)\big)}
        = \Big(\sum_{k} |G_k(i\omega)|^2\Big)^{1/2},

    e.g. over all interstory drifts (m per m/s^2).

    Parameters
    ----------
    systems : mapping {label: StateSpace or ModalClosedLoop} or sequence
        Closed loops, the two kinds mixed if wished. For a ModalClosedLoop
        the norm is summed from its modal frequency responses in groups of
        outputs, so ``"drift"`` on a 20,000-DOF model does not hold a
        20,000 x n_freq array.
    outputs : str or sequence of str, optional
        Output names or prefixes (default ``"drift"``: every story drift).
    omega : array_like, optional
        Frequencies (rad/s); default as in `bode_comparison_response`.

    Returns
    -------
    SingularValuesComparisonResponse
        sigma in SI units (output unit per m/s^2), one row per design.

    Raises
    ------
    TypeError, ValueError
        For systems that are neither StateSpace nor ModalClosedLoop,
        outputs that do not exist, or non-positive frequencies.

    See Also
    --------
    singular_values_comparison : draws the result.
    bode_comparison_response : the response of each output.
    pole_zero_comparison_response, h2_table
    control.singular_values_response : python-control's own.

    References
    ----------
    .. [1] S. Skogestad, I. Postlethwaite, Multivariable Feedback Control:
       Analysis and Design, 2nd ed., Wiley, 2005, Sec. 3.3.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> data = modalctl.singular_values_comparison_response([modalctl.closed_loop(b)],
    ...                                                     omega=[1.0, 10.0])
    >>> data.sigma.shape, data.unit, len(data.outputs[0])
    ((1, 2), 's^2', 6)
    """
    if outputs is None:
        outputs = "drift"
    sysd = _systems(systems)
    outs = {k: _outputs(s, outputs) for k, s in sysd.items()}
    w = _omega_grid(sysd, omega)
    sigma = [_norm_response(s, outs[k], w) for k, s in sysd.items()]
    units = {gain_unit(n) for n in outs[next(iter(outs))]}
    unit = units.pop() if len(units) == 1 else "SI"
    return SingularValuesComparisonResponse(
        tuple(sysd), tuple(tuple(o) for o in outs.values()), unit, w, np.stack(sigma))


def singular_values_comparison(systems, outputs=None, omega=None, *,
                               title: str | None = None, ax=None,
                               **kwargs) -> ct.ControlPlot:
    """Singular values of the multi-output transfer from ``ag``, designs overlaid.

    With the single input ``ag`` the one singular value is the Euclidean
    norm of the output vector, e.g. of all interstory drifts (m per m/s^2):
    a single curve that summarises every story.

    Parameters
    ----------
    systems : mapping {label: StateSpace or ModalClosedLoop}, sequence, or SingularValuesComparisonResponse
        Closed loops, the two kinds mixed if wished. For a ModalClosedLoop
        the norm of the output vector is summed from its modal frequency
        responses in groups of outputs, so ``"drift"`` on a 20,000-DOF
        model does not hold a 20,000 x n_freq array. Or the data of
        `singular_values_comparison_response`, drawn as it is; `outputs`
        and `omega` are then left out.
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

    See Also
    --------
    singular_values_comparison_response : the data drawn here.
    bode_comparison, pole_zero_comparison, h2_table
    control.singular_values_plot : python-control's own, which draws here.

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
    data = _data_or_compute(
        systems, SingularValuesComparisonResponse,
        lambda: singular_values_comparison_response(systems, outputs, omega),
        outputs=outputs, omega=omega)
    names = data.outputs[0]
    prefix = sorted({signal_group(s) for s in names})
    # python-control reads an FRD's data at the points of omega
    svd = ct.singular_values_response(data.frequency_responses(), omega=data.omega)
    cplt = _plot(ct.singular_values_plot, svd, ax, (1, 1),
                 title or f"Singular values, ag to {', '.join(prefix)} "
                 f"({len(names)} outputs)", (7.0, 4.0), label=list(data.designs), **kwargs)
    unit = data.unit
    a = np.ravel(cplt.axes)[0]
    what = prefix[0] if len(prefix) == 1 else "y"
    a.set_ylabel(f"sigma({what}/ag) (dB re 1 {unit})" if kwargs.get("dB")
                 else f"sigma({what}/ag) ({unit})")
    a.set_xlabel(_frequency_label(kwargs))
    return cplt
