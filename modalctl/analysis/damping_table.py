"""Closed-loop natural frequencies and damping ratios, one row per mode.

`modal_damping_table` matches the poles of a closed loop to the modes of
the structure (designed poles for the controlled modes, open-loop ones for
the others) and returns a `ModalDampingTable`; `format_poles` writes a
mode's two poles as text.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..design.controller import ModalController
from ..loop.interface import ClosedLoop
from ..model.modal_analysis import modal_analysis
from .frequency import _check_system

__all__ = ["modal_damping_table", "ModalDampingTable", "format_poles"]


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
    r"""Closed-loop frequency and damping of every mode, marking controlled ones.

    Each mode's two poles :math:`p_1, p_2` are read as those of
    :math:`\ddot q + 2 \zeta \omega_n \dot q + \omega_n^2 q = 0`:

    .. math::

        \omega_n = \sqrt{p_1 p_2}, \qquad \zeta = -\frac{p_1 + p_2}{2 \omega_n}.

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

    See Also
    --------
    pole_zero_comparison_response : the same poles, with zeros.
    bode_comparison_response : the resonances these frequencies make.
    h2_table
    control.damp : python-control's own (for a StateSpace; no mode matching).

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
