"""Beyond the paper: output feedback and implementation effects.

`output_feedback_study` computes, through the library's public functions
only, what notebook 05 shows and the section "Beyond the paper: output
feedback and implementation" of `modalctl reproduce` reports: a 10-story
building with unequal floor masses, accelerometers at three floors, a
Kalman filter, IMSC and MIMSC with the same weights, first-order actuators,
a sampled controller, force limits, disk and delay margins and the
response to a ground motion. Both the notebook and the report call it, so
they show the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .document import ReportTable, _Document

__all__ = ["OutputFeedbackStudy", "output_feedback_study", "plot_output_feedback_study"]

#: The study's building: floor masses (kg), story stiffness (N/m), damping ratio.
MASSES = 3e5 * np.array([1, 1, 1, 1, 3, 1, 1, 1, 1, 2.5])
STIFFNESS = 3.4e8
XI = 0.02
SENSORS = ("a[2]", "a[5]", "a[9]")
SENSOR_NOISE = 1e-6          # (m/s^2)^2 s, two-sided per rad/s
S0 = 0.0159                  # m^2/s^3
PROCESS_NOISE = 1e-3

#: The report's controller: 200 Hz. At 100 Hz (notebook 05) the library warns
#: (6.6 samples per period of the compensator's fastest pole), and the report
#: prints no warnings.
REPORT_SAMPLE_TIME = 0.005

#: The implementation cases, in the order of the table.
CASES = ("Kalman filter", "+ actuators", "+ actuators, sampled",
         "+ actuators, force limit")


@dataclass(frozen=True)
class OutputFeedbackStudy:
    """The results of `output_feedback_study` (SI units).

    Attributes
    ----------
    building : Structure
        The 10-story building.
    designs : dict
        ``{"IMSC": ModalController, "MIMSC": ModalController}``.
    filters : dict
        The Kalman filter of each design (`KalmanFilter`).
    error_poles : numpy.ndarray
        The MIMSC filter's error poles (rad/s; the same for IMSC: its design
        model does not depend on the gains).
    max_real : dict
        ``{design: {case: largest real part of the loop's poles (1/s)}}``
        for the LTI cases (``"Kalman filter"``, ``"+ actuators"``; the
        sampled case ``"+ actuators, sampled"`` as Re ln(z) / sample_time);
        a design unstable with the Kalman filter alone has that case only.
    stable : dict
        ``{design: bool}``, the loop with filter and actuators (False
        when the loop with the filter alone is unstable).
    disk : dict
        ``{design: DiskMargins}`` of the loop with filter and actuators, for
        the stable designs only.
    delay : dict
        ``{design: DelayMargin}``, the same loops.
    responses : dict
        ``{design: {case: SimulationResult}}`` under `record`, stable
        designs only; ``responses["uncontrolled"]`` the open building's.
    record : GroundMotion
    tau, sample_time, force_limit, Q1 : float
        The actuator time constant (s), the controller's sample time (s),
        the force limit (N) and the weight Q1.
    """

    building: Any
    designs: dict
    filters: dict
    error_poles: np.ndarray
    max_real: dict
    stable: dict
    disk: dict
    delay: dict
    responses: dict
    record: Any
    tau: float
    sample_time: float
    force_limit: float
    Q1: float

    def peaks(self, design: str, case: str) -> tuple[float, float, float]:
        """Peaks of one response: roof displacement (m), force (N), saturation (s).

        The saturation is the largest total time an actuator spent at its limit
        (0 for a linear loop).
        """
        r = self.responses[design][case]
        sat = getattr(r, "time_saturated", None)
        return (float(np.max(np.abs(r.signals["z[9]"]))),
                float(np.max(np.abs(r.control_forces))),
                0.0 if sat is None else float(np.max(sat)))


def output_feedback_study(record: Any = None, *, Q1: float = 1e8, tau: float = 0.01,
                          sample_time: float = 0.01,
                          force_limit: float | None = None) -> OutputFeedbackStudy:
    """Output feedback with actuators, sampling and force limits, IMSC vs MIMSC.

    The building of notebook 05 (ten floors of 300 t, a 900 t floor 4 and a
    750 t roof, stories 3.4e8 N/m, 2 % damping, a force at every floor),
    accelerometers at floors 2, 5 and 9 (noise 1e-6 (m/s^2)^2 s), a Kalman
    filter (S0 = 0.0159 m^2/s^3) and IMSC and MIMSC of modes 0 and 1 with
    Q = diag(Q1, Q1 / 100) and the same modal force weights.

    Parameters
    ----------
    record : GroundMotion, optional
        The excitation; default `near_fault_substitute()`. Its time step must
        be a divisor of `sample_time`.
    Q1 : float, optional
        Weight of the modal displacements (default 1e8).
    tau : float, optional
        Time constant of the first-order actuators (s, default 0.01).
    sample_time : float, optional
        Sample time of the digital controller (s, default 0.01: 100 Hz).
    force_limit : float, optional
        Force limit of every actuator (N); default half the largest peak
        force of the MIMSC loop with actuators (unsaturated).

    Returns
    -------
    OutputFeedbackStudy

    Examples
    --------
    >>> from modalctl.paper.beyond import output_feedback_study
    >>> st = output_feedback_study()                      # doctest: +SKIP
    >>> st.stable                                          # doctest: +SKIP
    {'IMSC': False, 'MIMSC': True}
    """
    from ..analysis.margins import delay_margin, disk_margins
    from ..analysis.simulate import simulate
    from ..analysis.spillover import spillover
    from .._core import config
    from ..design.imsc import imsc
    from ..design.mimsc import mimsc
    from ..excitation.ground_motion import near_fault_substitute
    from ..loop.actuators import first_order_actuator
    from ..loop.closed_loop import closed_loop
    from ..loop.estimators import kalman_filter
    from ..loop.sensors import sensors
    from ..model.damping import modal_damping
    from ..model.structure import shear_building

    if record is None:
        record = near_fault_substitute()
    b = shear_building(MASSES, STIFFNESS, damping=modal_damping(XI),
                       name="10-story, plant floor and heavy roof")
    sens = sensors(b, list(SENSORS), SENSOR_NOISE)
    c_m = mimsc(b, 2, Q1, Q1 / 100, 1.0)
    # the same modal weights as MIMSC's R = R1 M^-1: they differ only in the
    # allocation. IMSC's spillover is the point of the study, so its design
    # warning is not repeated (a context-local override, not process state).
    with config.override(spillover_warning_index=np.inf):
        c_i = imsc(b, 2, [[Q1, 0], [0, Q1 / 100]], c_m.modal_model.m_star[:2])
    designs = {"IMSC": c_i, "MIMSC": c_m}
    filters = {k: kalman_filter(c, sens, S0=S0, process_noise=PROCESS_NOISE)
               for k, c in designs.items()}
    act = first_order_actuator(tau)
    max_real, stable, disk, delay, responses = {}, {}, {}, {}, {}
    loops = {}
    for k, c in designs.items():
        kf = filters[k]
        # the spillover report's poles are those of closed_loop(..., estimator=kf),
        # found without the loop constructor's warning for an unstable loop
        max_real[k] = {"Kalman filter": float(np.max(
            spillover(b, c, S0, estimator=kf).poles.real))}
        if max_real[k]["Kalman filter"] >= 0:
            stable[k] = False
            continue
        lti = {"Kalman filter": closed_loop(b, c, estimator=kf),
               "+ actuators": closed_loop(b, c, estimator=kf, actuator=act)}
        max_real[k]["+ actuators"] = float(np.max(lti["+ actuators"].poles().real))
        stable[k] = max_real[k]["+ actuators"] < 0
        if not stable[k]:
            continue
        sampled = closed_loop(b, c, estimator=kf, actuator=act, sample_time=sample_time)
        # s = ln(z) / sample_time: the same reading as the continuous loops
        max_real[k]["+ actuators, sampled"] = float(np.max(sampled.poles().real))
        disk[k] = disk_margins(b, c, estimator=kf, actuator=act)
        delay[k] = delay_margin(b, c, estimator=kf, actuator=act)
        loops[k] = (lti, sampled)
    responses["uncontrolled"] = simulate(closed_loop(b), record)
    for k, (lti, sampled) in loops.items():
        responses[k] = {case: simulate(sys, record) for case, sys in lti.items()}
        responses[k]["+ actuators, sampled"] = simulate(sampled, record)
    if force_limit is None:
        ref = "MIMSC" if "MIMSC" in loops else next(iter(loops), None)
        force_limit = (0.5 * float(np.max(np.abs(
            responses[ref]["+ actuators"].control_forces))) if ref else 1e6)
    for k in loops:
        c, kf = designs[k], filters[k]
        sat = closed_loop(b, c, estimator=kf, actuator=act, force_limit=force_limit)
        responses[k]["+ actuators, force limit"] = simulate(sat, record)
    return OutputFeedbackStudy(b, designs, filters, np.asarray(filters["MIMSC"].error_poles),
                               max_real, stable, disk, delay, responses, record,
                               float(tau), float(sample_time), float(force_limit), float(Q1))


def plot_output_feedback_study(study: OutputFeedbackStudy, design: str = "MIMSC", *, ax):
    """Roof displacement and roof actuator force of `design` in every case.

    Parameters
    ----------
    study : OutputFeedbackStudy
    design : str, optional
        ``"MIMSC"`` (default) or ``"IMSC"`` (if its loop is stable).
    ax : sequence of two matplotlib Axes
        Drawn on (no pyplot here): the roof displacement z[9] (m), with the
        uncontrolled building's, and the roof force u[9] (kN).

    Returns
    -------
    sequence of Axes
        `ax`.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> from modalctl.paper.beyond import output_feedback_study, plot_output_feedback_study
    >>> axes = Figure().subplots(2, 1)
    >>> plot_output_feedback_study(output_feedback_study(), ax=axes)  # doctest: +SKIP
    """
    top, bottom = ax[0], ax[1]
    unc = study.responses["uncontrolled"]
    top.plot(unc.time, unc.signals["z[9]"], lw=0.8, color="0.6", label="uncontrolled")
    for case, r in study.responses[design].items():
        top.plot(r.time, r.signals["z[9]"], lw=0.8, label=case)
        bottom.plot(r.time, 1e-3 * np.asarray(r.control_forces)[9], lw=0.8, label=case)
    for sign in (1, -1):
        bottom.axhline(sign * 1e-3 * study.force_limit, color="k", lw=0.5, ls="--")
    top.set_ylabel("roof displacement z[9] (m)")
    bottom.set_ylabel("roof force u[9] (kN)")
    bottom.set_xlabel("time (s)")
    top.legend(fontsize="small", ncol=2)
    for a in (top, bottom):
        a.grid(True, linewidth=0.3)
    return ax


def _fmt(x: float, digits: int = 4) -> str:
    return "inf" if np.isinf(x) else f"{x:.{digits}g}"


def study_table(study: OutputFeedbackStudy) -> ReportTable:
    """The section's table: one row per design and case (text cells).

    Parameters
    ----------
    study : OutputFeedbackStudy

    Returns
    -------
    ReportTable
        Key ``"beyond"``; cells blank where a quantity does not apply (no
        margins or responses for an unstable loop, no poles for the
        nonlinear force-limited loop); a last row "uncontrolled".

    Examples
    --------
    >>> from modalctl.paper.beyond import output_feedback_study, study_table
    >>> study_table(output_feedback_study()).rows[0][:4]   # doctest: +SKIP
    ('IMSC', 'Kalman filter', '1.236', 'UNSTABLE')
    """
    rows = []
    for k in study.designs:
        for case in CASES:
            mr = study.max_real[k].get(case)
            stable = "" if mr is None else ("stable" if mr < 0 else "UNSTABLE")
            cells = [k, case, "" if mr is None else f"{mr:.4g}", stable]
            if case == "+ actuators" and k in study.disk:
                d, dm = study.disk[k], study.delay[k]
                cells += [f"{d.disk_margin:.3g}", _fmt(d.gain_margin, 3),
                          _fmt(d.phase_margin, 3), _fmt(1e3 * dm.delay)]
            else:
                cells += ["", "", "", ""]
            if k in study.responses and case in study.responses[k]:
                z, u, sat = study.peaks(k, case)
                cells += [f"{100 * z:.4g}", f"{1e-3 * u:.4g}", f"{sat:.3g}"]
            else:
                cells += ["", "", ""]
            rows.append(tuple(cells))
    unc = study.responses["uncontrolled"]
    rows.append(("uncontrolled", "", "", "", "", "", "", "",
                 f"{100 * float(np.max(np.abs(unc.signals['z[9]']))):.4g}", "", ""))
    return ReportTable(
        "beyond", "10-story building, accelerometers at floors 2, 5, 9, Kalman filter: "
                  f"IMSC and MIMSC (Q1 = {study.Q1:g}) with first-order actuators "
                  f"(tau = {1e3 * study.tau:g} ms), a {1 / study.sample_time:g} Hz "
                  f"controller and a force limit of {1e-3 * study.force_limit:.4g} kN, "
                  f"under {study.record.name!r}",
        ("design", "loop", "max Re pole (1/s)", "stability", "disk margin alpha",
         "gain margin (dB)", "phase margin (deg)", "delay margin (ms)",
         "peak roof displacement (cm)", "peak force (kN)",
         "time saturated (s, max over actuators)"),
        tuple(rows),
        "Disk margins (simultaneous, skew 0) and the delay margin of the continuous "
        "loop with the Kalman filter and the actuators. The sampled loop's poles are "
        "read as Re ln(z) / sample time; its response is at the sample instants "
        "(inter-sample ripple not shown). The force limit clips the command before the "
        "actuator (a continuous controller: the library does not combine force limits "
        "with sampling). Responses are computed for the stable loops only.")


def _section_beyond(doc: _Document, figure, record: Any = None) -> OutputFeedbackStudy:
    """The report section "Beyond the paper: output feedback and implementation"."""
    st = output_feedback_study(record, sample_time=REPORT_SAMPLE_TIME)
    doc.heading(2, "Beyond the paper: output feedback and implementation")
    poles = ", ".join(f"{p.real:.4g} {p.imag:+.4g}j" for p in st.error_poles
                      if p.imag >= 0)
    verdict = ", ".join(f"{k} {'stable' if v else 'UNSTABLE'}" for k, v in st.stable.items())
    doc.para("Not in the paper: the controller reads three floor accelerations "
             "(floors 2, 5 and 9 of a 10-story building with a 900 t floor 4 and a "
             "750 t roof) and acts on a Kalman filter's estimate of modes 0 and 1 "
             f"(error poles {poles} rad/s). IMSC and MIMSC use the same modal weights, "
             "so they differ only in the allocation of the modal forces. With "
             f"first-order actuators the loops are: {verdict}. IMSC combines control "
             "and observation spillover (Balas 1978); MIMSC with a force at every floor "
             "has no control spillover, so its loop is block triangular. Notebook "
             "05_output_feedback.ipynb computes the same study "
             "(`modalctl.paper.beyond.output_feedback_study`).")
    doc.table(study_table(st))
    from .figures import _canvas
    design = "MIMSC" if "MIMSC" in st.disk else next(iter(st.disk), None)
    if design is not None:
        _, axes = _canvas(2, 1, height=2.4)
        plot_output_feedback_study(st, design, ax=axes)
        figure(axes[0].figure, "beyond_output_feedback",
               f"10-story building, {design} with a Kalman filter: roof displacement "
               f"and roof force under {st.record.name!r}, with first-order actuators, "
               f"sampled at {1 / st.sample_time:g} Hz and with a force limit (dashed)")
    return st
