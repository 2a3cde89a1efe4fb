"""Pole-zero maps of closed loops from ``ag`` to one output.

Computing and drawing are separate, as in python-control
(`control.pole_zero_map` returns data, `control.pole_zero_plot` draws it):
`pole_zero_comparison_response` returns a `PoleZeroComparisonResponse`, and
`pole_zero_comparison` draws one (computing it first when given the
systems).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from .frequency import _data_or_compute, _outputs, _plot, _roof_defaults, _systems

__all__ = ["pole_zero_comparison", "pole_zero_comparison_response",
           "PoleZeroComparisonResponse"]


def _read_only(arrays) -> tuple:
    out = []
    for a in arrays:
        a = np.array(a, dtype=complex).ravel()
        a.flags.writeable = False
        out.append(a)
    return tuple(out)


@dataclass(frozen=True, eq=False)
class PoleZeroComparisonResponse:
    """Closed-loop poles and the zeros from ``ag`` to one output, per design:
    what `pole_zero_comparison` draws.

    Attributes
    ----------
    designs : tuple of str
        Labels of the systems, in order.
    output : str
        The output of the zeros (one signal name).
    poles : tuple of (n_poles,) complex ndarray
        Poles of each closed loop (rad/s).
    zeros : tuple of (n_zeros,) complex ndarray
        Transmission zeros of each channel ``ag`` -> `output` (rad/s);
        empty for a design in `poles_only`.
    poles_only : tuple of str
        The designs whose zeros were not computed: ModalClosedLoops, whose
        zeros would need the dense 2N-state model.

    See Also
    --------
    pole_zero_comparison_response : computes it.
    pole_zero_comparison : draws it.
    control.PoleZeroData : python-control's own, one per system.
    """

    designs: tuple
    output: str
    poles: tuple
    zeros: tuple
    poles_only: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "poles", _read_only(self.poles))
        object.__setattr__(self, "zeros", _read_only(self.zeros))

    def pole_zero_data(self) -> list[ct.PoleZeroData]:
        """One python-control `PoleZeroData` per design (continuous time)."""
        return [ct.PoleZeroData(p, z, dt=0, sysname=label)
                for label, p, z in zip(self.designs, self.poles, self.zeros)]

    def __repr__(self) -> str:
        counts = ", ".join(f"{d}: {p.size} poles, {z.size} zeros"
                           for d, p, z in zip(self.designs, self.poles, self.zeros))
        return f"PoleZeroComparisonResponse(ag to {self.output}; {counts})"


def pole_zero_comparison_response(systems, output: str | None = None
                                  ) -> PoleZeroComparisonResponse:
    r"""Closed-loop poles, and zeros from ``ag`` to one output, per design (the
    data of `pole_zero_comparison`).

    The poles are the eigenvalues of the closed loop's A (`control.poles`);
    the zeros those of the channel G(s) from ``ag`` to `output`, the
    values of s where the system matrix loses rank [1]_,

    .. math::

        \operatorname{rank}\begin{bmatrix} A - sI & B \\ C & D \end{bmatrix}
        < n + 1

    (`control.zeros`). A ModalClosedLoop contributes its poles only
    (`ModalClosedLoop.poles`, those of its N evaluation modes): its zeros
    would need the dense 2N-state model, which is not formed.

    Parameters
    ----------
    systems : mapping {label: StateSpace or ModalClosedLoop} or sequence
        Closed loops, the two kinds mixed if wished.
    output : str, optional
        Output name (default ``z[n-1]``, the roof displacement).

    Returns
    -------
    PoleZeroComparisonResponse
        Poles and zeros in rad/s.

    Raises
    ------
    TypeError
        If `output` is not a str, or a system is of another kind.
    ValueError
        If the output does not exist or is a prefix of several signals.

    See Also
    --------
    pole_zero_comparison : draws the result.
    bode_comparison_response, singular_values_comparison_response
    modal_damping_table : the same poles as frequencies and damping ratios.
    h2_table
    control.pole_zero_map : python-control's own.

    References
    ----------
    .. [1] S. Skogestad, I. Postlethwaite, Multivariable Feedback Control:
       Analysis and Design, 2nd ed., Wiley, 2005, Sec. 4.5.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> data = modalctl.pole_zero_comparison_response({"uncontrolled": modalctl.closed_loop(b)})
    >>> data
    PoleZeroComparisonResponse(ag to z[5]; uncontrolled: 12 poles, 10 zeros)
    """
    sysd = _systems(systems)
    first = next(iter(sysd.values()))
    out = output if output is not None else _roof_defaults(first)[0]
    if not isinstance(out, str):
        raise TypeError(f"output must be one signal name, got {out!r}")
    poles, zeros, modal = [], [], []
    for label, sys in sysd.items():
        names = _outputs(sys, [out])
        if len(names) != 1:
            raise ValueError(f"output must be one signal name, got the prefix "
                            f"{out!r} ({len(names)} signals)")
        # a modal loop's zeros need the dense model; a sampled loop's are
        # those of its discrete equivalent, not mapped to the s-plane
        if sys.modal_model is not None or getattr(sys, "hybrid", False):
            modal.append(label)
            poles.append(np.asarray(sys.poles(), dtype=complex))
            zeros.append(np.zeros(0, dtype=complex))
        else:
            pz = ct.pole_zero_map(sys.to_statespace(names))
            poles.append(pz.poles)
            zeros.append(pz.zeros)
    return PoleZeroComparisonResponse(tuple(sysd), out, tuple(poles), tuple(zeros),
                                      tuple(modal))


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
    systems : mapping {label: StateSpace or ModalClosedLoop}, sequence, or PoleZeroComparisonResponse
        Closed loops, or the data of `pole_zero_comparison_response`, drawn
        as it is (`output` is then left out).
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

    See Also
    --------
    pole_zero_comparison_response : the data drawn here.
    bode_comparison, singular_values_comparison, modal_damping_table, h2_table
    control.pole_zero_plot : python-control's own, which draws here.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> cp = modalctl.pole_zero_comparison([modalctl.closed_loop(b)], ax=Figure().subplots())
    >>> cp.axes.shape
    (1, 1)
    """
    data = _data_or_compute(systems, PoleZeroComparisonResponse,
                            lambda: pole_zero_comparison_response(systems, output),
                            output=output)
    if title is None:
        title = f"Poles and zeros, ag to {data.output}"
        if data.poles_only:
            title += f" (poles only: {', '.join(data.poles_only)})"
    cplt = _plot(ct.pole_zero_plot, data.pole_zero_data(), ax, (1, 1), title, (7.0, 5.0),
                 label=list(data.designs), **kwargs)
    a = np.ravel(cplt.axes)[0]
    a.set_xlabel("real part (rad/s)")
    a.set_ylabel("imaginary part (rad/s)")
    return cplt
