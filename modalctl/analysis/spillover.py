"""Spillover of modal control forces into the uncontrolled modes (Eqs. 9-12, 23-29, 35b).

For white-noise base excitation of two-sided intensity S0 (m^2/s^3 per
rad/s, so that E[a_g(t) a_g(t + tau)] = 2 pi S0 delta(tau) and the PSD is
S0 on -inf < omega < inf) the stationary variances of every uncontrolled
mode are computed with and without the control forces acting on it, two
ways: exactly from the Lyapunov equation of the modal closed loop, and by
integrating the PSD of Eq. (27), generalised to R controlled modes, over
frequency. The modal acceleration variance is band-limited to |omega| <
omega_u (it is infinite for ideal white noise).

With an estimator (`kalman_filter`, `modal_filter`) the report adds the
output-feedback loop of the same modes: the observation spillover (what
the modes the estimator does not model put into the sensors and the
estimate), the closed-loop poles labelled by modal energy, the stationary
variances with the sensor noise, and a stability verdict (see
docs/output-feedback.md for the theory).
"""

from __future__ import annotations

import html
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import control as ct
import numpy as np
import scipy.linalg as sla
from scipy.integrate import quad_vec

from .._core import validation as val
from ..design.controller import ModalController
from ..loop.arguments import check_structure_and_controller
from ..loop.closed_loop import close_output_feedback
from ..loop.actuators import DEFAULT_PADE_ORDER, actuated_plant, actuator_bank, \
    check_delay, delay_bank
from ..loop.compensator import compensator_matrices, output_feedback
from ..loop.sampled import (SampledLoop, _discrete_gramian, check_sample_time,
                            check_sampling, discrete_compensator, sampled_noise)
from ..loop.estimators import KalmanFilter, check_estimator
from ..loop.sensors import check_sensors, modal_sensor_matrices
from ..loop.modal_assembly import evaluation_modes, modal_loop_matrices, modal_loop_terms
from ..model.modal_analysis import ModalModel
from ..model.structure import Structure
from .._core import config

__all__ = ["SpilloverReport", "spillover", "modal_closed_loop_matrices"]


@dataclass(frozen=True, eq=False)
class SpilloverReport:
    """Spillover of a modal controller into the uncontrolled modes.

    Attributes
    ----------
    kind : str
        ``"IMSC"`` or ``"MIMSC"``.
    controlled, uncontrolled : tuple of int
        Zero-based mode indices.
    HcG1, HcG2 : (R, R) ndarray
        H_c G1, H_c G2 (N/m, N s/m; diagonal s, d for MIMSC, Eq. 36).
    HrG1, HrG2 : (N - R, R) ndarray
        The spillover matrices H_r G1, H_r G2 of Eq. (35b).
    relative_G1, relative_G2 : float
        ||H_r G|| / ||H_c G|| (Frobenius).
    lam : (N - R, R) ndarray
        Modal spillover coefficients Lambda = L_r P: the modal force on each
        uncontrolled mode per unit modal control force V_c (V_r = Lambda V_c,
        Eq. 11). For R = 1 this is lambda_i of Eq. (26) (with the paper's
        invalid (phi_1 phi_1^T)^-1 read as (phi_1^T phi_1)^-1 and the sign of
        Eq. 25 folded in).
    spillover_index : float
        The controller's normalisation-free spillover index.
    S0 : float
        Two-sided white-noise intensity of a_g (m^2/s^3).
    omega_u : float
        Upper band limit (rad/s) of the acceleration variances.
    var_q, var_dq, var_ddq : dict of str to (N - R,) ndarray
        Variances of modal displacement (m^2 for dimensionless Phi), velocity
        (m^2/s^2) and band-limited acceleration (m^2/s^4) of the uncontrolled
        modes under keys ``"without"`` (no control force on the mode),
        ``"with"`` (the full closed loop) and ``"control_only"`` (the part
        driven by the control forces alone, the paper's Eq. 29a-c).
        q and dq from the Lyapunov equation, ddq from the PSD integral.
    psd_var_q, psd_var_dq : dict
        The same displacement and velocity variances by PSD integration.

    The fields below are set only for ``spillover(..., estimator=...)``
    (None or empty otherwise); the ones above always describe the
    full-state loop through the exact modal filter.

    estimator_kind : str or None
        ``"Kalman filter"`` or ``"modal filter"``.
    sensor_channels : tuple of str
        The measured channels, in the order of ``y[k]``.
    estimated, unestimated : tuple of int
        The evaluation modes the estimator models, and the others (the
        uncontrolled ones unless it was given ``extra_modes``).
    sensor_spillover : (p, 2 Nu) ndarray
        What the unestimated modes put into the sensors: the rows C_u of y
        per unit of their [q; q'] (sensor unit per m, per m/s).
    feedthrough_spillover : (p, R) ndarray
        The sensors' reading per unit modal control force V_c through the
        unestimated modes' accelerations, Phi_u W_u (only accelerometers
        have it; zero for an exact MIMSC design, which puts no force into
        those modes).
    estimate_spillover : (2k, 2Nu) ndarray
        What the unestimated modes put into the estimate: L C_u (into its
        derivative, 1/s and 1/s^2) for a Kalman filter, F C_u (into the
        estimate itself, dimensionless) for a modal filter.
    estimate_feedthrough : (2k, R) ndarray
        L or F times `feedthrough_spillover`.
    relative_observation : float
        ||estimate_spillover|| / ||the same for the estimated modes||
        (Frobenius): observation spillover relative to what the estimator
        is meant to see.
    poles : (2N + 2k,) ndarray
        Poles of the output-feedback loop (rad/s), largest real part first.
    pole_modes : tuple
        For each pole the structural mode (int) or ``"estimator"`` holding
        the largest share of it (`pole_shares`; see `spillover`, Notes).
    pole_shares : (2N + 2k, N + 1) ndarray
        Each pole's share per evaluation mode, the last column the
        estimator error's: the modal energy of its eigenvector weighted by
        the left eigenvector (rows sum to 1).
    pole_energy : (2N + 2k, N + 1) ndarray
        The right eigenvector's modal energy shares alone.
    stable : bool or None
        Whether every pole has a negative real part.
    worst_pole : complex or None
        The pole of largest real part (rad/s), and `worst_mode` its label.
    worst_mode : int, str or None
    of_var_q, of_var_dq : dict of str to (N,) ndarray
        Stationary variances of every evaluation mode's q (m^2 for
        dimensionless Phi) and q' (m^2/s^2) in the output-feedback loop,
        under ``"total"``, ``"ag"`` (ground acceleration of PSD S0 alone)
        and ``"noise"`` (sensor noise of PSD S alone); inf when the loop
        is unstable.
    of_var_u : dict of str to (m,) ndarray
        The same for the actuator forces (N^2; inf also for a modal filter
        with noisy sensors, whose forces carry white noise).
    actuator, delay, pade_order, sample_time, computation_delay
        The implementation options the loop fields were computed with
        (``spillover(..., actuator=, delay=, sample_time=)``; None, 0 s,
        None, None, False without). With `sample_time` the loop fields are
        the discrete equivalent's at the sample instants (see `spillover`).
        With either, the loop fields above describe the loop with the
        delay (Pade of `pade_order`) and the actuators, also without an
        estimator; `pole_shares` and `pole_energy` then have N + 2
        columns, the last the delay's and actuators' states (label
        ``"actuator"``), and a pole is labelled ``"actuator"`` when those
        states hold most of it.

    See Also
    --------
    spillover : builds one.
    """

    kind: str
    controlled: tuple
    uncontrolled: tuple
    HcG1: np.ndarray
    HcG2: np.ndarray
    HrG1: np.ndarray
    HrG2: np.ndarray
    relative_G1: float
    relative_G2: float
    lam: np.ndarray
    spillover_index: float
    S0: float
    omega_u: float
    var_q: dict = field(repr=False)
    var_dq: dict = field(repr=False)
    var_ddq: dict = field(repr=False)
    psd_var_q: dict = field(repr=False)
    psd_var_dq: dict = field(repr=False)
    estimator_kind: str | None = None
    sensor_channels: tuple = ()
    estimated: tuple = ()
    unestimated: tuple = ()
    sensor_spillover: np.ndarray | None = field(default=None, repr=False)
    feedthrough_spillover: np.ndarray | None = field(default=None, repr=False)
    estimate_spillover: np.ndarray | None = field(default=None, repr=False)
    estimate_feedthrough: np.ndarray | None = field(default=None, repr=False)
    relative_observation: float | None = None
    poles: np.ndarray | None = field(default=None, repr=False)
    pole_modes: tuple = field(default=(), repr=False)
    pole_shares: np.ndarray | None = field(default=None, repr=False)
    pole_energy: np.ndarray | None = field(default=None, repr=False)
    stable: bool | None = None
    worst_pole: complex | None = None
    worst_mode: int | str | None = None
    of_var_q: dict | None = field(default=None, repr=False)
    of_var_dq: dict | None = field(default=None, repr=False)
    of_var_u: dict | None = field(default=None, repr=False)
    actuator: object = field(default=None, repr=False)
    delay: float = 0.0
    pade_order: int | None = None
    sample_time: float | None = None
    computation_delay: bool = False

    @property
    def change_pct(self) -> dict:
        """Percentage change of each variance caused by the control forces."""
        out = {}
        for key, var in (("q", self.var_q), ("dq", self.var_dq),
                         ("ddq", self.var_ddq)):
            with np.errstate(divide="ignore", invalid="ignore"):
                out[key] = 100 * (var["with"] - var["without"]) / var["without"]
        return out

    def rows(self) -> list[dict]:
        """One dict per uncontrolled mode: its zero-based ``mode`` index and plain floats."""
        ch = self.change_pct
        return [dict(mode=int(i), lam=self.lam[k].tolist(),
                     var_q_without=float(self.var_q["without"][k]),
                     var_q_with=float(self.var_q["with"][k]),
                     change_q=float(ch["q"][k]),
                     var_dq_without=float(self.var_dq["without"][k]),
                     var_dq_with=float(self.var_dq["with"][k]),
                     change_dq=float(ch["dq"][k]),
                     var_ddq_without=float(self.var_ddq["without"][k]),
                     var_ddq_with=float(self.var_ddq["with"][k]),
                     change_ddq=float(ch["ddq"][k]))
                for k, i in enumerate(self.uncontrolled)]

    @property
    def verdict(self) -> str | None:
        """The output-feedback loop's stability in words (None without an estimator)."""
        if self.stable is None:
            return None
        if self.stable:
            return (f"stable (largest real part: pole {_fmt_pole(self.worst_pole)} "
                    f"of {_fmt_label(self.worst_mode)})")
        return (f"unstable: pole {_fmt_pole(self.worst_pole)} of "
                f"{_fmt_label(self.worst_mode)}")

    def pole_rows(self) -> list[dict]:
        """One dict per pole of the output-feedback loop with Im >= 0 (worst first).

        Keys ``pole`` (complex, rad/s), ``omega_n`` (rad/s), ``xi``
        (damping ratio), ``mode`` (int or ``"estimator"``) and ``share``
        (the label's share of the pole). Empty without an estimator.
        """
        if self.poles is None:
            return []
        rows = []
        for lam, label, share in zip(self.poles, self.pole_modes, self.pole_shares):
            if lam.imag < 0:
                continue
            wn = abs(lam)
            N = len(self.controlled) + len(self.uncontrolled)
            col = {"estimator": N, "actuator": N + 1}.get(label, label)
            rows.append(dict(pole=complex(lam), omega_n=float(wn),
                             xi=float(-lam.real / wn) if wn > 0 else 1.0,
                             mode=label, share=float(share[col])))
        return rows

    def _of_lines(self) -> list[str]:
        obs = (f" Output feedback, {self.estimator_kind} of modes "
               f"{list(self.estimated)} from {list(self.sensor_channels)}: "
               f"observation spillover {self.relative_observation:.3g} (relative), "
               f"feed-through {float(np.abs(self.feedthrough_spillover).max(initial=0)):.3g}"
               f" (m/s^2 per unit modal force); {self.verdict}")
        lines = [obs, "     pole (rad/s)              omega_n    xi %    mode  share %"
                      "     var q (total)   var q (noise)"]
        rows = self.pole_rows()
        for r in rows[:_REPR_POLES]:
            mode = r["mode"]
            vq = vn = ""
            if not isinstance(mode, str):
                vq = f"{self.of_var_q['total'][mode]:15.6g}"
                vn = f"{self.of_var_q['noise'][mode]:15.6g}"
            lines.append(f" {_fmt_pole(r['pole']):>26} {r['omega_n']:10.4g} "
                         f"{100 * r['xi']:7.3g} {str(mode):>9} {100 * r['share']:7.3g}  "
                         f"{vq} {vn}".rstrip())
        if len(rows) > _REPR_POLES:
            lines.append(f" ... {len(rows) - _REPR_POLES} more poles (pole_rows())")
        return lines

    def __repr__(self) -> str:
        lines = [f"SpilloverReport({self.kind}, controlled modes "
                 f"{[int(j) for j in self.controlled]}, ||HrG1||/||HcG1|| = "
                 f"{self.relative_G1:.3g}, ||HrG2||/||HcG2|| = "
                 f"{self.relative_G2:.3g}, index {self.spillover_index:.3g}, "
                 f"S0 = {self.S0:g} m^2/s^3)",
                 " mode   var q without     var q with   change %  "
                 " var dq change %  var ddq change %"]
        for r in self.rows():
            lines.append(f" {r['mode']:4d} {r['var_q_without']:15.6g} "
                         f"{r['var_q_with']:14.6g} {r['change_q']:10.4g} "
                         f"{r['change_dq']:17.4g} {r['change_ddq']:17.4g}")
        if not self.uncontrolled:
            lines.append(" (every mode is controlled: no spillover)")
        if self.estimator_kind is not None:
            lines.extend(self._of_lines())
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        head = ("<tr><th>mode</th><th>&sigma;&sup2;<sub>q</sub> without</th>"
                "<th>&sigma;&sup2;<sub>q</sub> with</th><th>change (%)</th>"
                "<th>&sigma;&sup2;<sub>q&#775;</sub> without</th>"
                "<th>&sigma;&sup2;<sub>q&#775;</sub> with</th><th>change (%)</th>"
                "<th>&sigma;&sup2;<sub>q&#776;</sub> without</th>"
                "<th>&sigma;&sup2;<sub>q&#776;</sub> with</th><th>change (%)</th></tr>")
        body = "".join(
            f"<tr><td>{r['mode']}</td><td>{r['var_q_without']:.5g}</td>"
            f"<td>{r['var_q_with']:.5g}</td><td>{r['change_q']:.3g}</td>"
            f"<td>{r['var_dq_without']:.5g}</td><td>{r['var_dq_with']:.5g}</td>"
            f"<td>{r['change_dq']:.3g}</td><td>{r['var_ddq_without']:.5g}</td>"
            f"<td>{r['var_ddq_with']:.5g}</td><td>{r['change_ddq']:.3g}</td></tr>"
            for r in self.rows())
        table = (f"<table><caption>{self.kind} spillover: ||H<sub>r</sub>G<sub>1</sub>"
                 f"||/||H<sub>c</sub>G<sub>1</sub>|| = {self.relative_G1:.3g}, "
                 f"index {self.spillover_index:.3g}, S<sub>0</sub> = {self.S0:g} "
                 f"m&sup2;/s&sup3;, acceleration band {self.omega_u:.4g} rad/s"
                 f"</caption>{head}{body}</table>")
        if self.estimator_kind is None:
            return table
        return table + self._of_html()

    def _of_html(self) -> str:
        head = ("<tr><th>pole (rad/s)</th><th>&omega;<sub>n</sub> (rad/s)</th>"
                "<th>&xi; (%)</th><th>mode</th><th>share (%)</th>"
                "<th>&sigma;&sup2;<sub>q</sub> total</th>"
                "<th>&sigma;&sup2;<sub>q</sub> from noise</th></tr>")
        body = []
        for r in self.pole_rows()[:_HTML_POLES]:
            mode = r["mode"]
            var = ("<td></td><td></td>" if isinstance(mode, str) else
                   f"<td>{self.of_var_q['total'][mode]:.5g}</td>"
                   f"<td>{self.of_var_q['noise'][mode]:.5g}</td>")
            body.append(f"<tr><td>{_fmt_pole(r['pole'])}</td><td>{r['omega_n']:.4g}</td>"
                        f"<td>{100 * r['xi']:.3g}</td><td>{mode}</td>"
                        f"<td>{100 * r['share']:.3g}</td>{var}</tr>")
        verdict = html.escape(self.verdict)
        return (f"<table><caption>Output feedback, {self.estimator_kind} of modes "
                f"{list(self.estimated)} from {html.escape(str(list(self.sensor_channels)))}:"
                f" observation spillover {self.relative_observation:.3g} (relative); "
                f"<b>{verdict}</b></caption>{head}{''.join(body)}</table>")


#: Poles shown by the report's text and HTML tables (all are in `pole_rows`).
_REPR_POLES = 30
_HTML_POLES = 200


def _fmt_pole(lam: complex) -> str:
    return f"{lam.real:.4g} {'+' if lam.imag >= 0 else '-'} {abs(lam.imag):.4g}j"


def _fmt_label(label) -> str:
    if isinstance(label, str):
        return f"the {label}s" if label == "actuator" else f"the {label}"
    return f"mode {label}"



def _evaluation_modal_model(structure: Structure, controller: ModalController,
                            n_modes: int | None) -> ModalModel:
    """The modes the report covers: all of them, or the first `n_modes`."""
    if n_modes is None:
        n_modes = structure.n if structure.n <= config.get("all_modes_limit") \
            else min(structure.n, config.get("default_modes"))
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)):
        raise TypeError(f"n_modes must be an integer, got {n_modes!r}")
    top = max(controller.modes) + 1
    # every controlled mode, and an uncontrolled one unless there is none
    # (R = n: the report is empty) or one lies below the highest controlled
    every = len(controller.modes) == structure.n
    low = top if every or len(controller.modes) < top else top + 1
    if not low <= n_modes <= structure.n:
        raise ValueError(f"n_modes must be in {low}..{structure.n} (the controlled "
                         f"modes, up to mode {top - 1}, and an uncontrolled "
                         f"one), got {n_modes}")
    return evaluation_modes(structure, controller, int(n_modes))


def modal_closed_loop_matrices(mm: ModalModel, controller: ModalController, *,
                               spill: bool = True, direct: bool = True):
    """(A, B) of the modal closed loop over all modes of `mm`, input a_g.

    States [q; q'] of every mode. ``spill=False`` removes the control
    forces from the uncontrolled modes; ``direct=False`` removes the ground
    excitation of the uncontrolled modes (leaving what the control forces
    alone drive in them).

    The controller sees q_c = F z through its own (nominal) modal filter F;
    in the modes of `mm` that is T q with T = F Phi, which is the selection
    of the controlled modes on the design model and a full R x N coupling
    on any other structure (observation spillover, and a possibly flipped
    mode-shape sign, both kept). Non-classical damping (off-diagonal
    Phi^T C Phi) is kept. The assembly is the modal loop's
    (`modalctl.loop.modal_assembly`), so both describe the same model.
    """
    return _case_matrices(modal_loop_terms(mm.structure, controller, mm),
                          controller, spill=spill, direct=direct)


def _case_matrices(terms: dict, controller: ModalController, *, spill: bool,
                   direct: bool):
    """(A, B) of one spillover case from the loop's terms."""
    N = terms["a"].size
    unc = np.setdiff1d(np.arange(N), list(controller.modes))
    terms = dict(terms)
    if not spill:
        terms["W"] = terms["W"].copy()
        terms["W"][unc] = 0.0
    if not direct:
        terms["gamma"] = terms["gamma"].copy()
        terms["gamma"][unc] = 0.0
    A, b = modal_loop_matrices(terms)
    return A, b[:, None]


def _is_design_case(terms: dict, controller: ModalController) -> bool:
    """True when T selects the controlled modes and the damping is classical.

    Only then does the closed form of Eq. (27) describe the loop (the
    tolerances are the modal loop's, see `modalctl.loop.modal_assembly`).
    """
    return bool(terms["coupling"] == "triangular" and terms["Cd"] is None
                and list(terms["picked"]) == list(controller.modes))


def _check_options(structure, actuator, delay, pade_order, sample_time,
                   computation_delay, force_limit) -> tuple[float, float | None]:
    """The implementation options, checked as by `closed_loop`: (delay, h)."""
    if force_limit is not None:
        raise ValueError("spillover is an LTI analysis: force_limit is refused (the "
                         "saturated loop has no poles or stationary variances); give "
                         "it to closed_loop and simulate")
    if computation_delay and sample_time is None:
        raise ValueError("computation_delay needs a sample_time (a sampled controller)")
    h = None if sample_time is None else check_sample_time(sample_time)
    if not isinstance(computation_delay, (bool, np.bool_)):
        raise TypeError(f"computation_delay must be True or False, got "
                        f"{computation_delay!r}")
    delay_s = 0.0 if delay is None else check_delay(delay)
    if delay_s > 0:
        delay_bank(delay_s, 1, order=pade_order)      # check the order up front
    if actuator is not None:
        actuator_bank(actuator, structure.m)          # the same checks as closed_loop
    return delay_s, h


def spillover(structure: Structure, controller: ModalController, S0: float,
              *, estimator=None, actuator=None, delay: float | None = None,
              pade_order: int = DEFAULT_PADE_ORDER, sample_time: float | None = None,
              computation_delay: bool = False, force_limit=None,
              f_max: float = 10.0, n_modes: int | None = None) -> SpilloverReport:
    """Spillover matrices and uncontrolled-mode variances of a design.

    Parameters
    ----------
    structure : Structure
        The structure the controller acts on (its modes are recomputed with
        the controller's normalisation if it is not the design model). On a
        structure other than the design model the controller still measures
        its modes through its own nominal modal filter, so the report
        includes that observation spillover (exact when all modes are kept).
    controller : ModalController
    S0 : float
        Two-sided PSD of the white-noise ground acceleration (m^2/s^3 per
        rad/s), required; the paper's Example 1 uses
        ``modalctl.paper.PAPER_S0`` = 0.0159.
    estimator : KalmanFilter or ModalFilter, optional
        Output feedback: the report then also describes the loop of
        ``closed_loop(structure, controller, estimator=estimator)`` (the
        structure's N evaluation modes, the controller acting on the
        estimate, the estimator fed the force it commands): observation
        spillover, its poles labelled by mode, the stationary variances
        with the sensors' noise (PSDs S, as given to `sensors`), and a
        stability verdict (`SpilloverReport.verdict`). An unstable loop
        is reported (``stable=False``, infinite variances), not refused.
    actuator : LTI system, optional
        Actuator dynamics u_cmd -> u (`first_order_actuator`, or a stable,
        proper LTI system, SISO on every channel or m x m), as for
        `closed_loop`. The report's loop fields (`poles`, `pole_modes`,
        `pole_shares`, `stable`, `verdict`, `of_var_q`, `of_var_dq`,
        `of_var_u`) then describe the loop with the actuators, the
        estimator fed the force applied; also without an estimator (the
        full-state loop with actuators, always checked, never assumed
        stable). The full-state fields above (H_r G, Lambda, `var_q`, ...)
        stay those of ideal actuators.
    delay : float, optional
        One common delay (s) at the actuators, as for `closed_loop`, by its
        Pade approximation of `pade_order` (default 5) in the loop fields.
    pade_order : int, optional
    sample_time : float, optional
        A sampled controller of sample time h (s), as
        ``closed_loop(..., sample_time=h)`` (with its checks and warnings;
        the delay then exact): the loop fields describe its discrete
        equivalent at the sample instants, the poles as s = ln(z) / h
        (rad/s, z = 0 left out, as `SampledLoop.poles`; stable: |z| < 1),
        the variances at the sample instants from the discrete Lyapunov
        equation with the sampled noise covariance (the inter-sample
        ripple is not included).
    computation_delay : bool, optional
        One sample of computation delay (with `sample_time`).
    force_limit : optional
        Refused (ValueError): the report is an LTI analysis; a saturated
        loop has no poles or stationary variances.
    f_max : float, optional
        Band limit (Hz) of the modal acceleration variances (default 10 Hz,
        the paper's band).
    n_modes : int, optional
        Number N of modes the report covers (default all n up to 2000 DOFs,
        else the first 200); it must cover every controlled mode and at
        least one uncontrolled mode. The spillover matrices and variances
        are those of the uncontrolled modes among the first N;
        `spillover_index` always covers every mode. A design that controls
        every mode (R = n) gets an empty report: no uncontrolled mode,
        relative spillover and spillover index 0.

    Returns
    -------
    SpilloverReport

    Raises
    ------
    TypeError
        If the arguments are of the wrong types, or the estimator is not a KalmanFilter or ModalFilter.
    ValueError
        If S0 or f_max is not positive, the controller does not fit the
        structure, the full-state closed loop is unstable (no stationary
        variance), the estimator was built for another controller, or it
        models a mode beyond the first `n_modes`, `force_limit` is given, or
        the options are refused as by `closed_loop` (a delay < 0, a sample
        time of at least pi / omega_max, an unstable actuator, ...).

    Warns
    -----
    SamplingWarning, AliasingWarning
        As `closed_loop` with `sample_time`.

    See Also
    --------
    imsc, mimsc : the designs it judges.
    SpilloverReport : the result.
    h2_variance_check : the same variances from the H2 norm.

    Notes
    -----
    Variances are stationary values of the modal coordinates q_i (Phi in
    the controller's normalisation): sigma^2 = integral of S_q(omega) over
    the whole real line (two-sided), computed both from A X + X A^T +
    2 pi S0 B B^T = 0 and by quadrature of |T_i(omega)|^2 S0 with

        T_i = H_i [-Gamma_i + sum_j Lambda_ij (g1_j + i omega g2_j)
                   Gamma_j H_j^cl]

    (Eq. 27 for R modes; H_j^cl the controlled mode's closed-loop receptance).
    Where Eq. (27) does not describe the loop (a structure other than the
    design model, non-classical damping) the quadrature uses the modal
    loop's own frequency response instead.
    The paper's Eqs. (28b)-(29) use S_w = phi^T phi S0 / m*^2, which
    describes uncorrelated forces at every DOF, not base excitation, and
    add the parts due to control force and excitation as if uncorrelated;
    here the modal excitation is -Gamma_i a_g and the parts are added
    coherently (see docs/errata.md).

    With an estimator the loop's states are [q; q'] of the N evaluation
    modes and the estimator's errors e = [q_j - q_hat_j; q_j' - q_hat_j']
    on the modes j it estimates (the same poles as the dense loop of
    `closed_loop`: a change of coordinates, exact when all modes are
    kept). Each pole is labelled with the group of states holding the
    largest share of it: a structural mode i (states q_i, q_i') or the
    estimator (every error state). The share is the eigenvector's modal
    energy weighted by the left eigenvector: with the right eigenvector
    r, scaled to energy coordinates (sqrt(m*_i / 2) omega_i q_i,
    sqrt(m*_i / 2) q_i', and the same with the estimated mode's m*_j,
    omega_j for e_j), and the left eigenvector l (l^T r = 1), the group's
    share is sum |l_s r_s| over its states, normalised (the modal
    participation factor; it does not depend on how the states are
    scaled). The right eigenvector's energy alone (E_i = m*_i
    (omega_i^2 |q_i|^2 + |q_i'|^2) / 2, `SpilloverReport.pole_energy`)
    would credit an uncontrolled mode's pole to the estimator error it
    drives through the observation spillover; the weighted share puts
    every pole of a block-triangular loop (see docs/output-feedback.md)
    entirely in its own block. The variances solve A X + X A^T + B W
    B^T = 0 with W = 2 pi diag(S0, S_0, ..., S_{p-1}), once for the
    ground acceleration and once for the noise.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> rep = modalctl.spillover(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1), 0.0159)
    >>> float(abs(rep.HrG1).max()) < 1e-6
    True

    With a Kalman filter on two accelerometers:

    >>> c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    >>> S = modalctl.sensors(b, ["a[2]", "a[5]"], 1e-5)
    >>> kf = modalctl.kalman_filter(c, S, S0=0.0159, process_noise=1e-3)
    >>> rep = modalctl.spillover(b, c, 0.0159, estimator=kf)
    >>> rep.stable, rep.pole_modes[:6]
    (True, (2, 2, 0, 0, 1, 1))
    """
    check_structure_and_controller(structure, controller)
    delay_s, h = _check_options(structure, actuator, delay, pade_order, sample_time,
                                computation_delay, force_limit)
    implemented = actuator is not None or delay_s > 0 or h is not None
    if estimator is not None:
        check_estimator(controller, estimator)
        check_sensors(estimator.sensors, structure.n, "the estimator's sensors")
    if h is not None:
        _check_sampling(structure, controller, estimator, h)
    S0 = val.check_positive_scalar(S0, "S0")
    f_max = val.check_positive_scalar(f_max, "f_max")
    cs = controller.structure
    if (cs.n, cs.m) != (structure.n, structure.m):
        raise ValueError(f"the controller was designed for n={cs.n}, m={cs.m}; "
                         f"the structure has n={structure.n}, m={structure.m}")
    mm = _evaluation_modal_model(structure, controller, n_modes)
    ctrl = tuple(controller.modes)
    unc = tuple(int(i) for i in np.setdiff1d(np.arange(mm.n_modes), ctrl))
    H = mm.Phi.T @ structure.D
    Hc, Hr = H[list(ctrl)], H[list(unc)]
    HcG1, HcG2 = Hc @ controller.G1, Hc @ controller.G2
    HrG1, HrG2 = Hr @ controller.G1, Hr @ controller.G2
    rel1 = _ratio(HrG1, HcG1)
    rel2 = _ratio(HrG2, HcG2)
    lam = (Hr / mm.m_star[list(unc)][:, None]) @ controller.P
    omega_u = 2 * np.pi * f_max

    var_q, var_dq, psd_q, psd_dq, var_ddq = {}, {}, {}, {}, {}
    cases = {"with": dict(spill=True, direct=True),
             "without": dict(spill=False, direct=True),
             "control_only": dict(spill=True, direct=False)}
    N = mm.n_modes
    terms = modal_loop_terms(structure, controller, mm)
    design_case = _is_design_case(terms, controller)
    for key, opts in cases.items():
        if not unc:  # every mode is controlled: nothing spills over
            q = dq = ddq = np.zeros(0)
            var_q[key], var_dq[key] = q.copy(), dq.copy()
            psd_q[key], psd_dq[key], var_ddq[key] = q.copy(), dq.copy(), ddq.copy()
            continue
        A, B = _case_matrices(terms, controller, **opts)
        eig = np.linalg.eigvals(A)
        if np.max(eig.real) >= 0:
            raise ValueError(f"the {controller.kind} closed loop is not "
                             f"asymptotically stable (pole at {eig[np.argmax(eig.real)]:.4g}"
                             f" rad/s): no stationary variance exists")
        X = sla.solve_continuous_lyapunov(A, -2 * np.pi * S0 * (B @ B.T))
        var_q[key] = np.diag(X)[:N][list(unc)].copy()
        var_dq[key] = np.diag(X)[N:][list(unc)].copy()
        if design_case:
            q, dq, ddq = _psd_variances(mm, controller, unc, S0, omega_u, **opts)
        else:
            q, dq, ddq = _psd_variances_general(A, B, unc, S0, omega_u)
        psd_q[key], psd_dq[key], var_ddq[key] = q, dq, ddq
    for d in (var_q, var_dq, var_ddq, psd_q, psd_dq):
        for arr in d.values():
            arr.flags.writeable = False
    report = SpilloverReport(controller.kind, ctrl, unc, HcG1, HcG2, HrG1, HrG2,
                             rel1, rel2, lam, controller.spillover_index, S0,
                             omega_u, var_q, var_dq, var_ddq, psd_q, psd_dq)
    if estimator is not None:
        report = replace(report, **_output_feedback(structure, controller, estimator,
                                                    mm, terms, S0))
    if not implemented:
        return report
    if h is not None:
        return replace(report, **_sampled_feedback(
            structure, controller, estimator, mm, terms, S0, actuator, delay_s, h,
            bool(computation_delay)))
    return replace(report, **_implemented_feedback(structure, controller, estimator, mm,
                                                   terms, S0, actuator, delay_s,
                                                   pade_order))


def _output_feedback(structure: Structure, controller: ModalController, estimator,
                     mm: ModalModel, terms: dict, S0: float) -> dict:
    """The report's output-feedback fields (see `SpilloverReport`).

    The loop is assembled in the modal coordinates of the N evaluation
    modes (every mode of a structure up to ``all_modes_limit`` DOFs, so
    then it is the dense loop of ``closed_loop(..., estimator=...)`` in
    other coordinates), with the estimator's states replaced by its errors
    e = S x - x_hat on the modes it estimates.
    """
    N = mm.n_modes
    modes = [int(j) for j in estimator.modes]
    if max(modes) >= N:
        raise ValueError(f"the estimator models mode {max(modes)}, but the report "
                         f"covers modes 0..{N - 1}: give n_modes > {max(modes)}")
    sens = estimator.sensors
    p, m = sens.p, structure.m
    Phi, Cy, plant_A, plant_B, plant_D = _modal_plant(structure, mm, terms, sens)
    Ac, Bc, Cc, Dc = compensator_matrices(controller, estimator)
    # close_output_feedback reads only A, B, C, D (and the compensator's ninputs)
    A, B, C, D = close_output_feedback(
        SimpleNamespace(A=plant_A, B=plant_B, C=Cy, D=plant_D),
        SimpleNamespace(A=Ac, B=Bc, C=Cc, D=Dc, ninputs=p), m)
    k = len(modes) if isinstance(estimator, KalmanFilter) else 0
    if k:       # states [x; x_hat] -> [x; e], e = S x - x_hat (an involution)
        Tr = np.eye(2 * N + 2 * k)
        Tr[2 * N:, 2 * N:] = -np.eye(2 * k)
        Tr[2 * N + np.arange(k), modes] = 1.0
        Tr[2 * N + k + np.arange(k), N + np.asarray(modes)] = 1.0
        A, B, C = Tr @ A @ Tr, Tr @ B, C @ Tr
    lam, V = np.linalg.eig(A)
    shares, energy = _energy_shares(V, mm, modes, N, k)
    order = np.lexsort((-lam.imag, -lam.real))
    lam, shares, energy = lam[order], shares[order], energy[order]
    labels = tuple(int(i) if i < N else "estimator" for i in np.argmax(shares, axis=1))
    stable = bool(lam.real.max() < 0)
    # what the modes the estimator does not model put into y and the estimate
    unest = [j for j in range(N) if j not in modes]
    both = lambda idx: np.hstack([Cy[:, idx], Cy[:, [N + j for j in idx]]])  # noqa: E731
    C_u, C_e = both(unest), both(modes)
    feed = np.zeros((p, controller.n_controlled))
    for row, (g, i) in enumerate(zip(sens.groups, sens.indices)):
        if g == "a" and unest:
            feed[row] = Phi[i, unest] @ terms["W"][unest]
    gain = np.asarray(estimator.L if k else estimator.F)
    est_spill = gain @ C_u
    var = _of_variances(A, B, C[:m], D[:m], S0, sens, N, stable)
    return dict(estimator_kind=estimator.kind, sensor_channels=tuple(sens.channels),
                estimated=tuple(modes), unestimated=tuple(unest),
                sensor_spillover=_readonly(C_u), feedthrough_spillover=_readonly(feed),
                estimate_spillover=_readonly(est_spill),
                estimate_feedthrough=_readonly(gain @ feed),
                relative_observation=_ratio(est_spill, gain @ C_e),
                poles=_readonly(lam), pole_modes=labels, pole_shares=_readonly(shares),
                pole_energy=_readonly(energy),
                stable=stable, worst_pole=complex(lam[0]), worst_mode=labels[0], **var)


def _modal_plant(structure: Structure, mm: ModalModel, terms: dict, sens):
    """The structure in the N evaluation modes: (Phi, C, A, B, D).

    States [q; q'], inputs [u (m); a_g; noise (p)]; outputs the sensors'
    y (with `sens`) or, with ``sens=None``, z = Phi q and v = Phi q' (what
    a full-state controller reads, no noise inputs).
    """
    N, m = mm.n_modes, structure.m
    a, c, gamma, Cd = terms["a"], terms["c"], terms["gamma"], terms["Cd"]
    Phi = np.asarray(mm.Phi)
    Lm = np.asarray(structure.D.T @ Phi).T / mm.m_star[:, None]      # N x m
    lower_v = -np.diag(c)
    if Cd is not None:
        lower_v = lower_v - Cd
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-np.diag(a), lower_v]])
    p = 0 if sens is None else sens.p
    B = np.zeros((2 * N, m + 1 + p))
    B[N:, :m] = Lm
    B[N:, m] = -gamma
    if sens is None:
        n = Phi.shape[0]
        C = np.block([[Phi, np.zeros_like(Phi)], [np.zeros_like(Phi), Phi]])
        return Phi, C, A, B, np.zeros((2 * n, m + 1))
    Cy, Du, Dg = modal_sensor_matrices(Phi, a, c, Lm, gamma,
                                       np.asarray(structure.r, dtype=float), sens)
    if Cd is not None:
        acc = [row for row, g in enumerate(sens.groups) if g == "a"]
        # the accelerometer rows read q'' = ... - Cd q' too
        Cy[acc, N:] -= Phi[[sens.indices[row] for row in acc]] @ Cd
    return Phi, Cy, A, B, np.hstack([Du, Dg[:, None], np.eye(p)])


def _implemented_feedback(structure: Structure, controller: ModalController, estimator,
                          mm: ModalModel, terms: dict, S0: float, actuator,
                          delay: float, pade_order: int) -> dict:
    """The report's loop fields for the loop with actuators and a delay.

    The modal plant (`_modal_plant`) is driven through the delay (Pade of
    `pade_order`) and the actuators by `actuated_plant`, the loop `closed_loop`
    builds with the same options, in other coordinates: states [q; q'] of
    the N evaluation modes, the delay's and actuators' states (labelled
    ``"actuator"``), then the estimator's errors e = S x - x_hat. The
    estimator is fed the force applied; the loop is always checked.
    """
    N, m = mm.n_modes, structure.m
    sens = None if estimator is None else estimator.sensors
    Phi, Cp, Ap, Bp, Dp = _modal_plant(structure, mm, terms, sens)
    p = 0 if sens is None else sens.p
    ins = [f"u[{j}]" for j in range(m)] + ["ag"] + [f"noise[{k}]" for k in range(p)]
    if sens is None:
        n = Phi.shape[0]
        outs = [f"z[{i}]" for i in range(n)] + [f"v[{i}]" for i in range(n)]
        K = controller.feedback_block(outputs="u_cmd")
        modes, k = [], 0
    else:
        outs = list(sens.labels)
        K = output_feedback(controller, estimator, outputs="u_cmd", applied="u")
        modes = [int(j) for j in estimator.modes]
        k = len(modes) if isinstance(estimator, KalmanFilter) else 0
    G = actuated_plant(ct.ss(Ap, Bp, Cp, Dp, inputs=ins, outputs=outs), m, actuator,
                       delay, pade_order=pade_order)
    Ag, Bg, Cg, Dg = (np.asarray(x, dtype=float) for x in (G.A, G.B, G.C, G.D))
    Ac, Bc, Cc, Dc = (np.asarray(x, dtype=float) for x in (K.A, K.B, K.C, K.D))
    olab = list(G.output_labels)
    meas = [olab.index(s) for s in K.input_labels]
    urow = [olab.index(f"u[{j}]") for j in range(m)]
    Gu, Gw = Bg[:, :m], Bg[:, m:]
    Cm, Dmu, Dmw = Cg[meas], Dg[meas, :m], Dg[meas, m:]
    # u_cmd = Ux x + Uc xc + Uw w, solved through any feed-through
    E = np.eye(m) - Dc @ Dmu
    Ux, Uc, Uw = (np.linalg.solve(E, X) for X in (Dc @ Cm, Cc, Dc @ Dmw))
    A = np.block([[Ag + Gu @ Ux, Gu @ Uc], [Bc @ (Cm + Dmu @ Ux), Ac + Bc @ Dmu @ Uc]])
    B = np.vstack([Gw + Gu @ Uw, Bc @ (Dmw + Dmu @ Uw)])
    Cu = np.hstack([Cg[urow] + Dg[urow, :m] @ Ux, Dg[urow, :m] @ Uc])
    Du = Dg[urow, m:] + Dg[urow, :m] @ Uw
    nf = Ag.shape[0] - 2 * N
    if k:       # x_hat -> e = S x - x_hat (an involution)
        o = 2 * N + nf
        Tr = np.eye(A.shape[0])
        Tr[o:, o:] = -np.eye(2 * k)
        Tr[o + np.arange(k), modes] = 1.0
        Tr[o + k + np.arange(k), N + np.asarray(modes)] = 1.0
        A, B, Cu = Tr @ A @ Tr, Tr @ B, Cu @ Tr
    lam, V = np.linalg.eig(A)
    shares, energy = _energy_shares(V, mm, modes, N, k, nf)
    order = np.lexsort((-lam.imag, -lam.real))
    lam, shares, energy = lam[order], shares[order], energy[order]
    names = {N: "estimator", N + 1: "actuator"}
    labels = tuple(names.get(int(i), int(i)) for i in np.argmax(shares, axis=1))
    stable = bool(lam.real.max() < 0)
    noise = sens if sens is not None else SimpleNamespace(noise=np.zeros(0))
    var = _of_variances(A, B, Cu, Du, S0, noise, N, stable, balance=True)
    return dict(poles=_readonly(lam), pole_modes=labels, pole_shares=_readonly(shares),
                pole_energy=_readonly(energy), stable=stable, worst_pole=complex(lam[0]),
                worst_mode=labels[0], actuator=actuator, delay=delay,
                pade_order=int(pade_order) if delay > 0 else None, **var)


def _check_sampling(structure, controller, estimator, h: float) -> None:
    """The sampled loop's checks (as `closed_loop(..., sample_time=h)`)."""
    check_sampling(structure, controller, estimator, h, stacklevel=4)


def _sampled_feedback(structure: Structure, controller: ModalController, estimator,
                      mm: ModalModel, terms: dict, S0: float, actuator, delay: float,
                      h: float, computation_delay: bool) -> dict:
    """The report's loop fields for the sampled loop: its discrete equivalent.

    The modal plant (with its actuators) under the sampled controller of
    `closed_loop(..., sample_time=h)` (`SampledLoop`, the delay exact),
    at the sample instants: poles s = ln(z) / h (z = 0 left out, as
    `SampledLoop.poles`), labelled by the shares of the discrete
    eigenvectors (the actuators', the held commands' and a static
    controller's states in the ``"actuator"`` group, the Kalman filter's
    as errors e = S x - x_hat), variances at the sample instants from the
    discrete Lyapunov equation with the sampled noise covariance (no
    inter-sample ripple).
    """
    N, m = mm.n_modes, structure.m
    sens = None if estimator is None else estimator.sensors
    Phi, Cp, Ap, Bp, Dp = _modal_plant(structure, mm, terms, sens)
    p = 0 if sens is None else sens.p
    ins = [f"u[{j}]" for j in range(m)] + ["ag"] + [f"noise[{k}]" for k in range(p)]
    n = Phi.shape[0]
    outs = ([f"z[{i}]" for i in range(n)] + [f"v[{i}]" for i in range(n)]
            if sens is None else list(sens.labels))
    P = ct.ss(Ap, Bp, Cp, Dp, inputs=ins, outputs=outs)
    if actuator is not None:
        P = actuated_plant(P, m, actuator, 0.0)
    A0, B0, C0, D0 = (np.asarray(x, dtype=float) for x in (P.A, P.B, P.C, P.D))
    labels = list(P.output_labels)
    if actuator is None:
        C0 = np.vstack([C0, np.zeros((m, A0.shape[0]))])
        D0 = np.vstack([D0, np.hstack([np.eye(m), np.zeros((m, B0.shape[1] - m))])])
        labels += [f"u[{j}]" for j in range(m)]
    read = list(range(len(outs))) + ([] if sens is None else
                                     [labels.index(f"u[{j}]") for j in range(m)])
    comp = discrete_compensator(controller, estimator, h, computation_delay)
    loop = SampledLoop(name="spillover", h=h, Ap=A0, Bp=B0, Cp=C0, Dp=D0,
                       plant_outputs=labels, inputs=ins[m:], n_u=m, read_rows=read,
                       comp=comp, delay=delay, computation_delay=computation_delay,
                       cmd_outputs=False, dkf=comp[4], states=list(P.state_labels))
    d = loop._lifted()     # the discrete equivalent: states [x; xa; xi; U]
    A, B, C, D, Bproc = d["A"], d["B"], d["C"], d["D"], d["Bproc"]
    nx, nc = d["nx"], d["nc"]
    modes = [int(j) for j in estimator.modes] if estimator is not None else []
    k = len(modes) if comp[4] is not None else 0
    # reorder to [x; xa; U (and a static controller's state); xi (filter)]
    idx = np.arange(A.shape[0])
    xi = idx[nx:nx + nc] if k else idx[:0]
    rest = np.setdiff1d(idx[nx:], xi)
    perm = np.concatenate([idx[:nx], rest, xi])
    A, B, C, Bproc = A[np.ix_(perm, perm)], B[perm], C[:, perm], Bproc[perm]
    nf = A.shape[0] - 2 * N - 2 * k
    stable = bool(np.max(np.abs(np.linalg.eigvals(A)), initial=0.0) < 1)
    urow = [labels.index(f"u[{j}]") for j in range(m)]
    # the variances before the error coordinates (the sampled process noise
    # enters the plant's states x only)
    var = _sampled_variances(A, B, Bproc, C[urow], D[urow], A0, B0[:, m], S0, sens,
                             N, h, stable)
    if k:       # x_hat -> e = S x - x_hat (an involution)
        o = 2 * N + nf
        Tr = np.eye(A.shape[0])
        Tr[o:, o:] = -np.eye(2 * k)
        Tr[o + np.arange(k), modes] = 1.0
        Tr[o + k + np.arange(k), N + np.asarray(modes)] = 1.0
        A = Tr @ A @ Tr
    z, V = np.linalg.eig(A)
    keep = np.abs(z) >= 1e-6          # dead-beat states: no finite s
    shares, energy = _energy_shares(V, mm, modes, N, k, nf)
    lam = np.log(z[keep].astype(complex)) / h
    shares, energy = shares[keep], energy[keep]
    order = np.lexsort((-lam.imag, -lam.real))
    lam, shares, energy = lam[order], shares[order], energy[order]
    names = {N: "estimator", N + 1: "actuator"}
    labels_p = tuple(names.get(int(i), int(i)) for i in np.argmax(shares, axis=1))
    return dict(poles=_readonly(lam), pole_modes=labels_p, pole_shares=_readonly(shares),
                pole_energy=_readonly(energy), stable=stable, worst_pole=complex(lam[0]),
                worst_mode=labels_p[0], actuator=actuator, delay=delay, sample_time=h,
                computation_delay=computation_delay, **var)


def _sampled_variances(A, B, Bproc, Cu, Du, Ap, bg, S0: float, sens, N: int, h: float,
                       stable: bool) -> dict:
    """Variances at the sample instants: X = A X A^T + Q, Q the sampled noise.

    As `SampledLoop.h2_norm`: ``ag`` (two-sided PSD S0) drives the plant
    over each sample with 2 pi S0 int_0^h e^{As} b_g b_g^T e^{A^T s} ds,
    its sampled feed-through and the sensor noise (PSDs S) enter with
    variance 2 pi S / h.
    """
    m = Cu.shape[0]
    psd = np.asarray(sens.noise, dtype=float) if sens is not None else np.zeros(0)
    nx = Ap.shape[0]
    out = {name: {} for name in ("of_var_q", "of_var_dq", "of_var_u")}
    for key, cols, w in (("ag", [0], np.array([S0])),
                         ("noise", list(range(1, B.shape[1])), psd)):
        if not stable:
            q, dq, u = np.full(N, np.inf), np.full(N, np.inf), np.full(m, np.inf)
        else:
            W = 2 * np.pi * w
            Bf = (B - Bproc)[:, cols]
            Q = (Bf * W) @ Bf.T / h
            if key == "ag":
                Q[:nx, :nx] += W[0] * sampled_noise(Ap, np.outer(bg, bg), h)
            X = _discrete_gramian(A, 0.5 * (Q + Q.T))
            dg = np.maximum(np.diag(X), 0.0)
            q, dq = dg[:N].copy(), dg[N:2 * N].copy()
            Dk = Du[:, cols]
            u = np.maximum(np.einsum("ij,jk,ik->i", Cu, X, Cu)
                           + np.einsum("ij,j,ij->i", Dk, W, Dk) / h, 0.0)
        out["of_var_q"][key], out["of_var_dq"][key], out["of_var_u"][key] = q, dq, u
    for name in out:
        out[name]["total"] = out[name]["ag"] + out[name]["noise"]
        for arr in out[name].values():
            arr.flags.writeable = False
    return out


def _energy_shares(V: np.ndarray, mm: ModalModel, modes: list, N: int,
                   k: int, nf: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Each eigenvector's share per mode and for the estimator error.

    Returns ``(shares, energy)``, both (npoles, N + 1) with rows summing
    to 1: `energy` the right eigenvector's modal energy E_i = m*_i
    (omega_i^2 |q_i|^2 + |q_i'|^2) / 2 per evaluation mode i and the same
    sum over the estimated modes' error components (e_j, e_j'); `shares`
    that energy weighted by the left eigenvector, the participation
    sum_s |l_s r_s| over each group's states (l^T r = 1).
    With ``nf > 0`` delay and actuator states sit between the structural
    and the error states (weight 1 in `energy`: they hold no modal
    energy) and form one more group, the last column (N + 2 columns).
    """
    ms, w2 = np.asarray(mm.m_star), np.asarray(mm.omega) ** 2
    idx = np.asarray(modes, dtype=int)
    weight = np.concatenate([ms * w2, ms, np.full(nf, 2.0), ms[idx] * w2[idx],
                             ms[idx]])[:V.shape[0]] / 2
    group = np.concatenate([np.arange(N), np.arange(N), np.full(nf, N + 1),
                            np.full(2 * k, N)])
    ncol = N + 2 if nf else N + 1
    E = np.zeros((V.shape[1], ncol))
    Pt = np.zeros((V.shape[1], ncol))
    np.add.at(E.T, group, weight[:, None] * np.abs(V) ** 2)
    try:
        left = np.linalg.solve(V, np.eye(V.shape[0]))    # rows: l_i with l_i r_i = 1
    except np.linalg.LinAlgError:   # a defective eigenbasis: least-squares left vectors
        left = np.linalg.pinv(V)
    np.add.at(Pt.T, group, np.abs(left.T * V))
    return tuple(X / np.where(X.sum(axis=1, keepdims=True) > 0,
                              X.sum(axis=1, keepdims=True), 1.0) for X in (Pt, E))


def _of_variances(A, B, Cu, Du, S0: float, sens, N: int, stable: bool,
                  balance: bool = False) -> dict:
    """Stationary variances of the loop's q, q' and u: total, ag and noise parts.

    A X + X A^T + B W B^T = 0 with W = 2 pi diag(S0, S) (two-sided PSDs
    per rad/s), one solve for the ground acceleration, one for the noise.
    ``balance=True`` solves it in diagonally balanced states (forces in N
    next to displacements in m: the Schur solver otherwise perturbs it).
    """
    if balance and A.size:
        _, (scale, _) = sla.matrix_balance(A, permute=False, separate=True)
        Ab = A * (1 / scale)[:, None] * scale[None, :]
        out = _of_variances(Ab, B / scale[:, None], Cu * scale, Du, S0, sens,
                            A.shape[0], stable)
        for key in ("ag", "noise", "total"):   # every state's variance, unscaled
            d = out["of_var_q"][key] * scale ** 2
            for name, part in (("of_var_q", d[:N]), ("of_var_dq", d[N:2 * N])):
                out[name][key] = _readonly(part)
        return out
    m = Cu.shape[0]
    out = {name: {} for name in ("of_var_q", "of_var_dq", "of_var_u")}
    parts = {"ag": (B[:, :1], Du[:, :1], np.array([S0])),
             "noise": (B[:, 1:], Du[:, 1:], np.asarray(sens.noise, dtype=float))}
    for key, (Bk, Dk, psd) in parts.items():
        if not stable:
            q, dq, u = np.full(N, np.inf), np.full(N, np.inf), np.full(m, np.inf)
        else:
            W = 2 * np.pi * psd
            X = sla.solve_continuous_lyapunov(A, -(Bk * W) @ Bk.T)
            d = np.maximum(np.diag(X), 0.0)     # round-off below zero
            q, dq = d[:N].copy(), d[N:2 * N].copy()
            u = np.maximum(np.einsum("ij,jk,ik->i", Cu, X, Cu), 0.0)
            # a white-noise feed-through into a force: infinite variance
            u = np.where(np.any((Dk != 0) & (W > 0), axis=1), np.inf, u)
        out["of_var_q"][key], out["of_var_dq"][key], out["of_var_u"][key] = q, dq, u
    for name in out:
        out[name]["total"] = out[name]["ag"] + out[name]["noise"]
        for arr in out[name].values():
            arr.flags.writeable = False
    return out


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr)
    arr.flags.writeable = False
    return arr


def _ratio(a: np.ndarray, b: np.ndarray) -> float:
    nb = np.linalg.norm(b)
    return float(np.linalg.norm(a) / nb) if nb > 0 else 0.0


def _psd_edges(peaks: np.ndarray, upper: float) -> list[tuple[float, float]]:
    """Integration intervals on [0, upper) split at the resonances."""
    top = 20 * peaks[-1]
    pts = [p for p in peaks if p < upper]
    edges = [0.0] + pts + ([upper] if np.isfinite(upper) else [top])
    pairs = list(zip(edges[:-1], edges[1:]))
    if not np.isfinite(upper):
        pairs.append((top, np.inf))
    return pairs


def _psd_variances_general(A: np.ndarray, B: np.ndarray, unc, S0: float,
                           omega_u: float):
    """Variances by quadrature of the modal loop's own frequency response.

    Used where Eq. (27) does not hold (a structure other than the design
    model, non-classical damping): q(omega) = (i omega I - A)^-1 B, all
    uncontrolled modes at once with scipy's vector quadrature.
    """
    N = A.shape[0] // 2
    idx = np.asarray(unc)
    eye = np.eye(2 * N)
    poles = np.linalg.eigvals(A)
    peaks = np.unique(np.round(np.abs(poles.imag[poles.imag > 0]), 12))
    peaks = peaks if peaks.size else np.array([np.max(np.abs(poles))])

    def mag2(om):
        x = np.linalg.solve(1j * om * eye - A, B[:, 0])
        return np.abs(x[idx]) ** 2

    def integrate(fun, upper):
        total = sum(quad_vec(fun, a, b, epsabs=0.0, epsrel=1e-10, limit=400)[0]
                    for a, b in _psd_edges(peaks, upper))
        return 2.0 * S0 * total

    return (integrate(mag2, np.inf),
            integrate(lambda om: om ** 2 * mag2(om), np.inf),
            integrate(lambda om: om ** 4 * mag2(om), omega_u))


def _psd_variances(mm: ModalModel, controller: ModalController, unc, S0: float,
                   omega_u: float, *, spill: bool, direct: bool):
    """Variances of q, q' (whole line) and q'' (|omega| < omega_u) by quadrature.

    Every uncontrolled mode at once with scipy's vector quadrature (the
    per-mode scalar quadrature this replaces cost O(N^2) integrals). Its
    error test bounds the largest component's error, so each component is
    divided by an estimate of its own integral first (`_psd_scales`): a
    small component is then integrated to the same relative accuracy as a
    large one.
    """
    ctrl = list(controller.modes)
    u = np.asarray(unc, dtype=int)
    w, cw, gam = mm.omega, mm.two_xi_omega, mm.participation
    lam = (mm.Phi[:, u].T @ mm.structure.D / mm.m_star[u][:, None]) @ controller.P \
        if spill else np.zeros((len(u), len(ctrl)))
    g1, g2 = controller.g1, controller.g2
    wc2 = w[ctrl] ** 2 + g1
    cc = cw[ctrl] + g2
    gc = g1 * gam[ctrl], g2 * gam[ctrl]
    direct_force = -gam[u] if direct else np.zeros(len(u))
    wu2, cwu = w[u] ** 2, cw[u]
    # resonances and their half-power widths (2 xi omega), for the break
    # points and the scales
    peaks = np.concatenate([w[u], np.sqrt(wc2)])
    widths = np.concatenate([cwu, cc])
    order = np.argsort(peaks)
    peaks, widths = peaks[order], widths[order]

    def mag2(om: float) -> np.ndarray:
        """|T_i(omega)|^2 of every uncontrolled mode (Eq. 27 for R modes)."""
        hcl = 1.0 / (wc2 - om * om + 1j * om * cc)
        force = direct_force + lam @ ((gc[0] + 1j * om * gc[1]) * hcl)
        return np.abs(force / (wu2 - om * om + 1j * om * cwu)) ** 2

    def qdq(om: float) -> np.ndarray:   # q and q' share the whole line
        m = mag2(om)
        return np.concatenate([m, om * om * m])

    def ddq(om: float) -> np.ndarray:
        return om ** 4 * mag2(om)

    def integrate(fun, upper):
        inside = peaks < upper
        scale = _psd_scales(fun, peaks[inside], widths[inside], upper)
        total = 0.0
        for a, b, pts in _psd_pieces(peaks, upper):
            total = total + quad_vec(lambda om: fun(om) / scale, a, b, epsabs=0.0,
                                     epsrel=1e-11, norm="max", points=pts,
                                     limit=10000)[0]
        return 2.0 * S0 * scale * total  # even integrand: twice the half line

    n = len(u)
    both = integrate(qdq, np.inf)
    return both[:n], both[n:], integrate(ddq, omega_u)


def _psd_scales(fun, peaks: np.ndarray, widths: np.ndarray, upper: float) -> np.ndarray:
    """Rough integral of each component of `fun` over [0, upper): the scale to divide by.

    A resonance at omega_r of half-power width c contributes about
    (pi / 2) c times the integrand's value at omega_r (exact for a single
    mode); a band edge `upper` below a resonance contributes about
    upper / 5 times the value there (an integrand growing like omega^4).
    Only the order of magnitude matters: it keeps every component O(1).
    """
    est = sum(np.pi / 2 * c * fun(p) for p, c in zip(peaks, widths))
    if np.isfinite(upper):
        est = est + upper / 5 * fun(upper)
    est = np.asarray(est, dtype=float)
    # a component that vanishes identically (no spillover) keeps scale 1
    return np.where(np.isfinite(est) & (est > 0), est, 1.0)


def _psd_pieces(peaks: np.ndarray, upper: float) -> list[tuple[float, float, tuple]]:
    """[0, upper) as quad_vec pieces: a finite one broken at the resonances, a tail."""
    pts = tuple(float(p) for p in peaks if p < upper)
    if np.isfinite(upper):
        return [(0.0, float(upper), pts)]
    top = 20 * float(peaks[-1])
    return [(0.0, top, pts), (top, np.inf, None)]
