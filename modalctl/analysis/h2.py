"""H2 norms from ``ag`` and the white-noise RMS and variances they imply.

For white-noise ground acceleration of two-sided intensity S0 (m^2/s^3 per
rad/s, the convention of `spillover`) the stationary variance of a channel
with transfer function G is

    sigma^2 = integral of |G(i w)|^2 S0 dw over the real line = 2 pi S0 ||G||_2^2,

so the H2 norm is the RMS response per unit sqrt(2 pi S0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import control as ct
import numpy as np
import scipy.linalg as sla

from .._core import validation as val
from .._core.signals import UNITS, signal_group
from ..design.controller import ModalController
from ..loop.arguments import check_structure_and_controller
from ..loop.interface import ClosedLoop, unstable_message
from ..model.modal_analysis import modal_analysis
from ..model.structure import Structure
from .frequency import (_check_system, _force_defaults, _outputs, _roof_defaults,
                        _systems, select_channels)
from .units import h2_unit

__all__ = ["h2_table", "H2Table", "h2_variance_check", "H2VarianceCheck", "h2_norm_checked"]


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
    control.norm : python-control's own, used for a StateSpace.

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
    r"""H2 norms from ``ag`` and the white-noise RMS they imply, per design.

    The H2 norm of the channel G from ``ag`` (the vector of channels for a
    bare prefix) is the RMS of G over all frequencies, computed from the
    controllability Gramian P of a StateSpace [1]_,

    .. math::

        \|G\|_2^2 = \frac{1}{2\pi} \int_{-\infty}^{\infty}
        \operatorname{tr}\big(G(i\omega)^H G(i\omega)\big)\, d\omega
        = \operatorname{tr}(C P C^T), \qquad A P + P A^T + B B^T = 0,

    and the RMS response to ground acceleration of two-sided PSD S0 on the
    whole real frequency line is

    .. math::

        \sigma = \sqrt{2 \pi S_0}\, \|G\|_2

    (the RMS of the paper's band-limited 0-10 Hz noise is slightly lower
    for channels with content above 10 Hz, chiefly acceleration).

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

    See Also
    --------
    h2_norm_checked : the norm of one loop.
    h2_variance_check : the same variances from Lyapunov solutions.
    bode_comparison_response : |G(i omega)|, whose mean square this is.
    singular_values_comparison_response : the same for a vector of outputs.
    pole_zero_comparison_response : the poles (the norm is finite only when
        all are in the left half-plane).
    spillover : the modal variances.

    References
    ----------
    .. [1] S. Skogestad, I. Postlethwaite, Multivariable Feedback Control:
       Analysis and Design, 2nd ed., Wiley, 2005, Sec. 4.10.1.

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
    r"""Check sigma^2 = 2 pi S0 ||G||_2^2 against Lyapunov solutions.

    For a channel y = C x of the loop x' = A x + B ag under white noise of
    two-sided PSD S0 the stationary variance is, two ways,

    .. math::

        \sigma^2 = 2 \pi S_0 \|G\|_2^2 = C X C^T, \qquad
        A X + X A^T + 2 \pi S_0 B B^T = 0.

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

    See Also
    --------
    h2_table, h2_norm_checked, spillover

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
