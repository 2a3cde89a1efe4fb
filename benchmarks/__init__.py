"""Benchmarks: modalctl's structured (modal) path against python-control's generic one.

Run with ``python -m benchmarks`` (``--quick`` for a short run); see
`main`. Every comparison is made in one run, on the same model and the
same inputs, and the results of both paths are checked against each other
where both ran.

The model is the uniform shear building of the paper's examples (floor
mass 3.456e5 kg, story stiffness 3.405e8 N/m, 2 % modal damping, an
actuator at every floor, D = I; M and K scipy.sparse from 1000 DOFs), with
R = min(10, n / 2) controlled modes:

- design: MIMSC (Q1 = Q2 = 1e5, R1 = 0.1) from the modal model, against
  `control.lqr` on the full 2n-state plant with the same weights,
  Q = T^T blockdiag(Q_j) T (T the modal filter of the controlled modes)
  and R = R1 M^-1; the two optimal gains are the same (the Riccati
  equation decouples), so K is compared. IMSC (Q = diag(57.2, 1), R = 2)
  is timed too;
- closed loop: ``closed_loop(method="direct")`` (a dense 2n-state
  StateSpace) against ``method="modal"``;
- time history: 2000 steps of 0.01 s of seeded band-limited white noise
  (S0 = 0.0159 m^2/s^3, 10 Hz), `control.forced_response` against
  `ModalClosedLoop.forced_response`;
- H2 norm: ``control.norm(sys, 2)`` (slycot) against the modal closed form;
- frequency response: `StateSpace.frequency_response` at 1000 points
  against `ModalClosedLoop.frequency_response`;

all for the outputs roof displacement, roof absolute acceleration,
first-story drift and first actuator force. Generic steps are skipped when
an O(n^3) extrapolation of their time at n = 200 exceeds a minute
(``--budget``); their time is then that estimate, marked as such. Large models (5000,
20,000 and a sparse 100,000-DOF building, 200 evaluation modes) run the
structured path alone, as a whole pipeline.

``python -m benchmarks --output-feedback`` measures only the loop with a
Kalman filter at n = 1000 (see `output_feedback`): MIMSC (R = 10) with a
Kalman filter from 5 accelerometers, built and simulated by the modal
route (``closed_loop(..., estimator=kf, method="modal")`` and `simulate`,
seeded sensor noise) against ``control.interconnect([plant(b,
sensors=S), output_feedback(c, kf)])`` and `control.forced_response` on
the same inputs (all modes kept: the same loop); it rewrites only its own
section of RESULTS.md.

``python -m benchmarks --saturated`` measures only the saturated loop (see
`saturated`): a Kalman filter, first-order actuators and a force limit,
the modal route (`ModalSaturatedLoop`) and the dense `SaturatedLoop` +
`simulate` against the same loop as a `control.nlsys` in
`control.input_output_response` (Radau, rtol 1e-6); it rewrites only its
own section of RESULTS.md. ``python -m benchmarks --chain`` runs
benchmarks/chain.py (the saturated 20,000-DOF chain) and rewrites its
section.

``python -m benchmarks --switch`` measures only the route switch of
``closed_loop(method="auto")`` (see `route_switch`): the time and peak
memory of the last size built densely and the first built modally, for a
controlled (MIMSC) and an uncontrolled loop, the step ratios between them
(issue 10 asks for at most 1.5x), and the sizes 2000 / 2001 around the
former fixed switch; it rewrites only its own section of RESULTS.md.

Peak memory is measured with `tracemalloc` (allocations made through
Python and numpy, including numpy work arrays of LAPACK and slycot calls;
memory that compiled code allocates itself is not seen), the peak above
the level at the start of each step. Timings are wall-clock
(`time.perf_counter`) with tracemalloc active for both paths; a step that
takes under 0.5 s is run three times and the median kept.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import statistics
import sys
import time
import tracemalloc
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

__all__ = ["Row", "run", "format_table", "results_markdown", "machine_info", "main",
           "route_switch", "switch_markdown", "output_feedback", "output_feedback_markdown",
           "implemented", "implemented_markdown", "saturated", "saturated_markdown"]

MASS, STIFFNESS, XI = 3.456e5, 3.405e8, 0.02
S0, F_MAX, DT, STEPS = 0.0159, 10.0, 0.01, 2000
N_FREQ = 1000
BUDGET = 60.0            # s: longest generic step that is run, not extrapolated
REPEAT_BELOW = 0.5       # s: shorter steps are timed three times (median)
ALWAYS_RUN = 200         # DOFs: generic steps up to this size always run

#: Targets of issue 6 at n = 1000 (ratios generic / structured).
TARGETS = {"design": 1e4, "time history": 100.0, "H2 norm": 1000.0,
           "frequency response": 1000.0}
PIPELINE_TARGETS = {20000: 5.0, 100000: 30.0}
STEP_TARGET = 1.5        # largest time / memory step across the route switch (issue 10)
SWITCH_SECTION = "## Route switch of closed_loop(method=\"auto\")"
OF_SECTION = "## Output feedback: the loop with a Kalman filter"
OF_TARGETS = {"ratio": 100.0, "agreement": 1e-8}    # issue 12, at n = 1000
IMPL_SECTION = "## Implementation effects: Kalman filter, first-order actuators, delay"
IMPL_TARGETS = {"ratio": 100.0, "agreement": 1e-8}  # issue 13, at n = 1000
TAU, DELAY = 0.01, 0.005                            # s: actuator lag, common delay


@dataclass
class Row:
    """One benchmark step at one size."""

    n: int
    step: str
    structured: float | None = None        # s
    structured_mb: float | None = None
    generic: float | None = None           # s (measured or estimated)
    generic_mb: float | None = None
    estimated: bool = False                # generic skipped: `generic` is `predicted`
    agreement: float | None = None         # relative difference of the results
    predicted: float | None = None         # s: O(n^3) extrapolation from n = 200
    note: str = ""

    @property
    def ratio(self) -> float | None:
        if self.structured and self.generic:
            return self.generic / self.structured
        return None


@dataclass
class Result:
    rows: list = field(default_factory=list)
    machine: dict = field(default_factory=dict)
    quick: bool = False
    budget: float = BUDGET
    total: float = 0.0
    pipelines: dict = field(default_factory=dict)   # n -> (total s, peak MB)


_PEAK = [0.0]   # highest traced memory seen by _measure (bytes), for pipelines


def _measure(fun: Callable, repeat: bool = True):
    """(value, seconds, peak MB above the start) of fun(); median of 3 if quick."""
    times, value, peak = [], None, 0.0
    for k in range(3 if repeat else 1):
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        t0 = time.perf_counter()
        value = fun()
        times.append(time.perf_counter() - t0)
        top = tracemalloc.get_traced_memory()[1]
        _PEAK[0] = max(_PEAK[0], top)
        peak = max(peak, (top - base) / 1e6)
        if times[0] >= REPEAT_BELOW:
            break
    return value, statistics.median(times), peak


def _rel(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    scale = np.max(np.abs(b))
    return float(np.max(np.abs(a - b)) / scale) if scale > 0 else float(np.max(np.abs(a)))


def _rows_rel(a, b) -> float:
    """Largest error of each output row relative to that row's peak."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    scale = np.maximum(np.abs(b).max(axis=-1), 1e-300)
    return float((np.abs(a - b).max(axis=-1) / scale).max())


def _building(n: int):
    import modalctl as mc
    # scipy.sparse M and K from 1000 DOFs on (the generic path densifies them).
    return mc.shear_building(MASS, STIFFNESS, n=n, damping=mc.modal_damping(XI),
                             sparse=n >= 1000)


def _excitation():
    from modalctl.excitation.ground_motion import band_limited_white_noise
    gm = band_limited_white_noise(S0, F_MAX, STEPS * DT, DT, seed=0)
    return gm.time[:STEPS].copy(), gm.acceleration[:STEPS].copy()


def _outputs(n: int) -> list:
    return [f"z[{n - 1}]", f"a[{n - 1}]", "drift[0]", "u[0]"]


def _exact_omega2(n: int, count: int) -> np.ndarray:
    j = np.arange(1, count + 1)
    return 4 * STIFFNESS / MASS * np.sin((2 * j - 1) * np.pi / (2 * (2 * n + 1))) ** 2


class _Extrapolator:
    """Predicts a generic step's time at n from its largest measured smaller n."""

    def __init__(self, budget: float):
        self.budget = budget
        self.seen: dict[str, tuple[int, float]] = {}

    def predict(self, step: str, n: int) -> float | None:
        # Up to 200 DOFs every generic step runs (their times there are
        # dominated by fixed overheads, which an n^3 law would inflate).
        if n <= ALWAYS_RUN or step not in self.seen:
            return None
        n0, t0 = self.seen[step]
        return t0 * (n / n0) ** 3

    def record(self, step: str, n: int, seconds: float) -> None:
        self.seen[step] = (n, seconds)


def _generic_step(ex: _Extrapolator, step: str, n: int, fun: Callable | None, log):
    """(value, s, MB, estimated, prediction): run fun unless its estimate is too long."""
    guess = ex.predict(step, n)
    if fun is None or guess is not None and guess > ex.budget:
        log(f"    {step}: generic skipped, O(n^3) estimate {guess:.0f} s")
        return None, guess, None, True, guess
    log(f"    {step}: generic running" + ("" if guess is None else
                                          f" (O(n^3) estimate {guess:.0f} s)"))
    value, seconds, mb = _measure(fun)
    if n <= ALWAYS_RUN:
        ex.record(step, n, seconds)
    return value, seconds, mb, False, guess


def compare_size(n: int, ex: _Extrapolator, log=print) -> list:
    """Structured against generic at one size n (dense model, all modes kept)."""
    import control as ct
    import modalctl as mc

    rows = []
    R = min(10, max(1, n // 2))
    outs = _outputs(n)
    t, ag = _excitation()
    w = np.logspace(-1, 2.5, N_FREQ)                 # rad/s
    b = _building(n)
    mm, t_modes, mb_modes = _measure(lambda: mc.modal_analysis(b))
    rows.append(Row(n, "modes (all n)", t_modes, mb_modes,
                    agreement=_rel(mm.omega ** 2, _exact_omega2(n, n)),
                    note="agreement: omega^2 against the closed form"))
    ci, t_i, mb_i = _measure(lambda: mc.imsc(mm, R, (57.2, 1.0), 2.0))
    rows.append(Row(n, f"IMSC design (R={R})", t_i, mb_i, note="structured only"))
    cm, t_m, mb_m = _measure(lambda: mc.mimsc(mm, R, 1e5, 1e5, 0.1))

    def lqr(method=None):
        P = mc.plant(b)
        A, Bu = np.asarray(P.A), np.asarray(P.B)[:, :n]
        F = np.asarray(cm.modal_filter)
        Qq = F.T @ (1e5 * F)
        Qx = np.zeros((2 * n, 2 * n))
        Qx[:n, :n], Qx[n:, n:] = Qq, Qq
        Ru = 0.1 * np.diag(1.0 / np.asarray(b.M.diagonal()))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            K, _, _ = ct.lqr(A, Bu, 0.5 * (Qx + Qx.T), Ru, method=method)
        return np.asarray(K)
    K, t_g, mb_g, est, pred = _generic_step(ex, "design", n, lqr, log)
    note = "agreement: max |K_lqr - K_MIMSC| / max |K_MIMSC| (slycot)"
    if K is not None and n <= ALWAYS_RUN:
        # slycot's solution is the less accurate one on physical units:
        # scipy's Riccati solver (not timed) agrees far better.
        Ks = lqr(method="scipy")
        note += f"; with control.lqr(method='scipy'): {_rel(Ks, cm.K):.1e}"
    rows.append(Row(n, f"MIMSC design (R={R}) vs full-order lqr", t_m, mb_m, t_g, mb_g, est,
                    None if K is None else _rel(K, cm.K), note=note, predicted=pred))
    c = cm   # the loops are evaluated with the MIMSC design
    modal, t_cl, mb_cl = _measure(lambda: mc.closed_loop(b, c, method="modal"))
    ss, t_ss, mb_ss, est, pred = _generic_step(
        ex, "closed loop", n, lambda: mc.closed_loop(b, c, method="direct"), log)
    rows.append(Row(n, "closed loop build", t_cl, mb_cl, t_ss, mb_ss, est, predicted=pred))
    sub = ss[outs, :] if ss is not None else None
    (Y, _), t_y, mb_y = _measure(lambda: modal.forced_response(t, ag, outs))
    r, t_yg, mb_yg, est, pred = _generic_step(
        ex, "time history", n, None if sub is None else (lambda: ct.forced_response(sub, t, ag)), log)
    rows.append(Row(n, "time history (2000 steps)", t_y, mb_y, t_yg, mb_yg, est,
                    None if r is None else _rows_rel(Y, r.outputs), predicted=pred))
    h, t_h, mb_h = _measure(lambda: modal.h2_norm(outs))

    def norm2():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return float(ct.norm(sub, 2))
    hg, t_hg, mb_hg, est, pred = _generic_step(ex, "H2 norm", n, None if sub is None else norm2, log)
    rows.append(Row(n, "H2 norm", t_h, mb_h, t_hg, mb_hg, est,
                    None if hg is None else abs(h - hg) / abs(hg), predicted=pred))
    H, t_f, mb_f = _measure(lambda: modal.frequency_response(w, outs))
    Hg, t_fg, mb_fg, est, pred = _generic_step(
        ex, "frequency response", n, None if sub is None else (lambda: sub.frequency_response(w)), log)
    rows.append(Row(n, f"frequency response ({N_FREQ} pts)", t_f, mb_f, t_fg, mb_fg,
                    est, None if Hg is None else _rows_rel(
                        np.asarray(H.complex).reshape(len(outs), -1),
                        np.asarray(Hg.complex).reshape(len(outs), -1)), predicted=pred))
    for row in rows:
        log("  " + _line(row))
    return rows


def pipeline(n: int, n_modes: int = 200, log=print) -> tuple:
    """The structured path alone, end to end, on a sparse n-DOF building."""
    import modalctl as mc

    rows = []
    R = 10
    outs = _outputs(n)
    t, ag = _excitation()
    w = np.logspace(-1, 2.5, N_FREQ)
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    _PEAK[0] = base
    t0 = time.perf_counter()
    b, ts, mb = _measure(lambda: _building(n), repeat=False)
    rows.append(Row(n, "building (sparse M, K; D = I sparse)", ts, mb))
    mm, ts, mb = _measure(lambda: mc.modal_analysis(b, n_modes), repeat=False)
    rows.append(Row(n, f"modes ({n_modes} of {n})", ts, mb,
                    agreement=_rel(mm.omega ** 2, _exact_omega2(n, n_modes)),
                    note="agreement: omega^2 against the closed form"))
    ci, ts, mb = _measure(lambda: mc.imsc(mm, R, (57.2, 1.0), 2.0), repeat=False)
    rows.append(Row(n, f"IMSC design (R={R})", ts, mb))
    cm, ts, mb = _measure(lambda: mc.mimsc(mm, R, 1e5, 1e5, 0.1), repeat=False)
    rows.append(Row(n, f"MIMSC design (R={R})", ts, mb))
    for key, c in (("IMSC", ci), ("MIMSC", cm)):
        cl, ts, mb = _measure(lambda: mc.closed_loop(b, c, outputs=outs), repeat=False)
        rows.append(Row(n, f"{key} closed loop (N={cl.n_modes}, static corr.)", ts, mb))
        _, ts, mb = _measure(lambda: cl.forced_response(t, ag), repeat=False)
        rows.append(Row(n, f"{key} 20 s response, dt = 0.01", ts, mb))
        _, ts, mb = _measure(lambda: cl.rms(outs[0], S0=S0), repeat=False)
        rows.append(Row(n, f"{key} roof RMS (white noise)", ts, mb))
        _, ts, mb = _measure(lambda: cl.frequency_response(w), repeat=False)
        rows.append(Row(n, f"{key} frequency response ({N_FREQ} pts)", ts, mb))
    total = time.perf_counter() - t0
    peak = (_PEAK[0] - base) / 1e6
    for row in rows:
        log("  " + _line(row))
    log(f"  total {total:.2f} s, peak {peak:.0f} MB")
    return rows, total, peak


@dataclass
class SwitchRow:
    """closed_loop(method="auto") at one size: the route, time and peak memory."""

    case: str
    n: int
    route: str
    seconds: float
    mb: float
    estimate: tuple = ()     # route_costs: (dense s, dense MB, modal s, modal MB)


def _switch_case(n: int, controlled: bool):
    import modalctl as mc
    b = _building(n)
    c = mc.mimsc(b, min(10, max(1, n // 2)), 1e5, 1e5, 0.1) if controlled else None
    return b, c


def _auto_is_modal(n: int, controlled: bool) -> bool:
    from modalctl.loop.closed_loop import _auto_route
    b, c = _switch_case(n, controlled)
    return _auto_route(b, c, None) == "modal"


def _switch_measure(case: str, n: int, controlled: bool, repeat: bool = True,
                    method: str = "auto", design=None) -> SwitchRow:
    import modalctl as mc
    from modalctl.loop.closed_loop import route_costs
    b, c = design or _switch_case(n, controlled)

    def build():
        b.__dict__.pop("C", None)     # as on a first call: C not yet formed
        return mc.closed_loop(b, c, method=method)
    est = route_costs(b, c)
    # Memory from one run under tracemalloc; time with tracemalloc stopped (it
    # slows the modal route's many small allocations more than the dense
    # route's few large ones), the fastest of 7 runs when short: on a shared
    # machine a millisecond step is often preempted.
    cl, _, mb = _measure(build, repeat=False)
    tracing = tracemalloc.is_tracing()
    tracemalloc.stop()
    try:
        times = []
        for _ in range(7 if repeat else 1):
            t0 = time.perf_counter()
            build()
            times.append(time.perf_counter() - t0)
            if times[0] >= REPEAT_BELOW:
                break
        seconds = min(times)
    finally:
        if tracing:
            tracemalloc.start()
    route = "modal" if isinstance(cl, mc.ModalClosedLoop) else "dense"
    return SwitchRow(case, n, route, seconds, mb,
                     (est["dense"][0], est["dense"][1] / 1e6,
                      est["modal"][0], est["modal"][1] / 1e6))


def route_switch(log=print, former: bool = True) -> list:
    """closed_loop(method="auto") on either side of its route switch.

    For the benchmark building (an actuator at every floor, MIMSC with R =
    min(10, n/2), and the uncontrolled loop) the switch size n* (the first
    modal one) is found by bisection on `closed_loop.route_costs`; the last
    dense size n* - 1 and n* are then timed (median of 3 when short) and
    their tracemalloc peaks taken, as is the first call of a user (the
    damping matrix not yet formed). With `former`, sizes 2000 and 2001
    (the former fixed switch, where the dense route took 17 s and 3 GB)
    run once each, for the controlled loop.
    """
    rows = []
    started = tracemalloc.is_tracing()
    if not started:
        tracemalloc.start()
    try:
        for case, controlled in (("MIMSC", True), ("uncontrolled", False)):
            lo, hi = 2, 500
            if _auto_is_modal(lo, controlled) or not _auto_is_modal(hi, controlled):
                log(f"  {case}: no switch in {lo}..{hi}")
                continue
            while hi - lo > 1:
                mid = (lo + hi) // 2
                lo, hi = (lo, mid) if _auto_is_modal(mid, controlled) else (mid, hi)
            for n in (lo, hi):
                row = _switch_measure(case, n, controlled)
                rows.append(row)
                log(f"  {case} n = {n}: {row.route} {_fmt_t(row.seconds)} {row.mb:.2f} MB")
        if former:
            for n in (2000, 2001):
                design = _switch_case(n, True)
                row = _switch_measure("MIMSC", n, True, repeat=False, design=design)
                rows.append(row)
                log(f"  MIMSC n = {n}: {row.route} {_fmt_t(row.seconds)} {row.mb:.2f} MB")
                if n == 2000:   # the dense route, which auto took here before
                    row = _switch_measure("MIMSC, method='direct'", n, True,
                                          repeat=False, method="direct", design=design)
                    rows.append(row)
                    log(f"  MIMSC direct n = {n}: {_fmt_t(row.seconds)} {row.mb:.2f} MB")
    finally:
        if not started:
            tracemalloc.stop()
    return rows


def _steps(rows: list) -> list:
    """(case, n_dense, n_modal, time step, memory step) across each switch."""
    out = []
    for case in dict.fromkeys(r.case for r in rows):
        pair = [r for r in rows if r.case == case and r.n <= 500]
        if len(pair) == 2 and pair[0].route != pair[1].route:
            a, b = pair
            out.append((case, a.n, b.n, max(a.seconds, b.seconds) / min(a.seconds, b.seconds),
                        max(a.mb, b.mb) / max(min(a.mb, b.mb), 1e-6)))
    return out


def switch_markdown(rows: list, machine: dict) -> str:
    """The RESULTS.md section of `route_switch`."""
    lines = [SWITCH_SECTION, "",
             f"Run: {machine.get('date', '')}, `python -m benchmarks --switch`, load "
             f"average {machine.get('load average (start)', '')} (2 cores shared: "
             f"times are indicative). `closed_loop(b, c)` with the default "
             f"`method=\"auto\"`, which takes the dense `StateSpace` or the "
             f"`ModalClosedLoop` by the estimate of `closed_loop.route_costs`; "
             f"first call (the damping matrix not formed yet), controller's modal "
             f"model reused. Time: fastest of 7 runs (one above 0.5 s) with "
             f"tracemalloc stopped, one BLAS thread (OPENBLAS_NUM_THREADS="
             f"{machine.get('OPENBLAS_NUM_THREADS', '')}). MB: tracemalloc peak "
             f"above the start, in a separate run. *est.*: the cost "
             f"model's time and memory of the two routes.", "",
             "| case | n | route | time | MB | est. dense | est. modal |",
             "|---|---:|---|---:|---:|---:|---:|"]
    for r in rows:
        ds, dm, ms, mm = r.estimate
        lines.append(f"| {r.case} | {r.n} | {r.route} | {_fmt_t(r.seconds)} | {r.mb:.2f} | "
                     f"{_fmt_t(ds)}, {dm:.2f} MB | {_fmt_t(ms)}, {mm:.2f} MB |")
    lines += ["", f"Steps across the switch (larger / smaller; target <= {STEP_TARGET:g}x):", ""]
    for case, na, nb, ts, ms in _steps(rows):
        lines.append(f"- {case}, n = {na} -> {nb}: time {ts:.2f}x "
                     f"({'met' if ts <= STEP_TARGET else 'NOT met'}), memory {ms:.2f}x "
                     f"({'met' if ms <= STEP_TARGET else 'NOT met'})")
    lines += ["", NOTES_SWITCH, ""]
    return "\n".join(lines)


NOTES_SWITCH = (
    "The time step is what the cost model controls: `closed_loop` keeps the dense "
    "StateSpace until the modal route is estimated 1.25x faster (`DENSE_PREFERENCE`). "
    "The memory step cannot be brought under 1.5x by the choice of route: the "
    "StateSpace holds 8 (4n^2 + 2n(4n + m)) bytes (held once: the direct route fills "
    "python-control's own copies of A and C), 1.4-1.7x what the modal route "
    "holds already at 5-6 DOFs (the paper's buildings) and 2x from about 20 DOFs "
    "on; a switch meeting 1.5x in memory would return a ModalClosedLoop for the "
    "paper's buildings too. In absolute terms the step at "
    "the switch is below 1 MB. From 2000 to 2001 DOFs both sizes take the modal "
    "route; the time rises there because `mimsc` computes every mode up to 2000 "
    "DOFs (`controller.ALL_MODES_LIMIT`) and only the controlled ones above, so at "
    "2001 the closed loop computes its 200 evaluation modes itself. "
    "`method='direct'` at 2000 DOFs (what `auto` took there before: 17 s and 3 GB "
    "in the issue) now assembles A and C from the factored gains in O(n^2 R) and "
    "holds them once; its time is the O(n^3) modal-damping matrix C.")


def output_feedback(n: int = 1000, log=print) -> dict:
    """The loop with a Kalman filter: modal route against python-control's.

    The benchmark building with MIMSC (R = 10, Q1 = Q2 = 1e5, R1 = 0.1) and a
    Kalman filter of its modes (S0, process noise 1e-3) from accelerometers
    at five floors up to the roof (noise 1e-6 (m/s^2)^2 s). Modal:
    ``closed_loop(b, c, estimator=kf, method="modal", outputs=...)`` and
    ``simulate(loop, motion)`` (its seeded noise, seed 0); generic:
    ``control.interconnect`` of `plant` with the sensors and
    `output_feedback`, then `control.forced_response` with the same noise
    samples. The damping matrix C (which only the generic plant needs) is
    formed before timing. Outputs: roof displacement and acceleration,
    first-story drift, u[0] and every measurement y[k].
    """
    import control as ct
    import modalctl as mc
    from modalctl.excitation.ground_motion import GroundMotion

    R = min(10, max(1, n // 2))
    b = _building(n)
    c = mc.mimsc(b, R, 1e5, 1e5, 0.1)
    floors = [int(round(k * n / 5)) - 1 for k in range(1, 6)]
    S = mc.sensors(b, [f"a[{i}]" for i in floors], 1e-6)
    kf = mc.kalman_filter(c, S, S0=S0, process_noise=1e-3)
    _, ag = _excitation()
    motion = GroundMotion(DT, ag, name="band-limited white noise")
    t = motion.time
    outs = _outputs(n) + S.labels
    noise = S.noise_samples(t.size, DT, seed=0)
    _ = b.C                               # the generic plant's C, formed untimed
    started = tracemalloc.is_tracing()
    if not started:
        tracemalloc.start()
    try:
        def build():
            return mc.closed_loop(b, c, estimator=kf, method="modal", outputs=outs)
        loop, t_mb, mb_mb = _measure(build)
        # each simulation on a fresh loop: its first run decouples and
        # discretises (a loop keeps both for its next runs)
        fresh = [build() for _ in range(3)]
        res, t_ms, mb_ms = _measure(lambda: mc.simulate(fresh.pop(), motion))
        _, t_mt, mb_mt = _measure(lambda: mc.simulate(build(), motion))
        log(f"  modal: build {_fmt_t(t_mb)}, simulate {_fmt_t(t_ms)}, both {_fmt_t(t_mt)}")
        sys, t_gb, mb_gb = _measure(lambda: ct.interconnect(
            [mc.plant(b, sensors=S), mc.output_feedback(c, kf)],
            inputs=["ag"] + S.noise_labels, outputs=outs, check_unused=False),
            repeat=False)
        log(f"  generic: build {_fmt_t(t_gb)}")
        resp, t_gs, mb_gs = _measure(lambda: ct.forced_response(
            sys, t, np.vstack([ag, noise])), repeat=False)
        log(f"  generic: simulate {_fmt_t(t_gs)}")
    finally:
        if not started:
            tracemalloc.stop()
    agree = _rows_rel(res.y, resp.y)
    same_noise = bool(np.array_equal(np.asarray(res.u)[1:], noise))
    return {"n": n, "R": R, "sensors": S.channels, "core": 2 * len(loop.core) + kf.n_states,
            "coupling": f"{loop.coupling} ({loop.block_coupling})",
            "rows": [Row(n, "build", t_mb, mb_mb, t_gb, mb_gb),
                     Row(n, f"simulate ({STEPS} steps)", t_ms, mb_ms, t_gs, mb_gs,
                         agreement=agree),
                     Row(n, "build + simulate", t_mt, mb_mt,
                         t_gb + t_gs, max(mb_gb, mb_gs), agreement=agree)],
            "same_noise": same_noise, "outputs": outs}


def _loop_table(rows, total: Row, targets: dict) -> list[str]:
    """Lines of a loop benchmark's table and its targets line (modal vs generic)."""
    lines = ["| n | step | modal | MB | generic | MB | ratio | agree |",
             "|---:|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r.n} | {r.step} | {_fmt_t(r.structured)} | "
                     f"{_fmt_mb(r.structured_mb)} | {_fmt_t(r.generic)} | "
                     f"{_fmt_mb(r.generic_mb)} | {r.ratio:,.0f}x | "
                     f"{'-' if r.agreement is None else f'{r.agreement:.1e}'} |")
    ratio_ok = total.ratio >= targets["ratio"]
    agree_ok = total.agreement <= targets["agreement"]
    return lines + ["", f"Targets: build + simulate ratio {total.ratio:,.0f}x (needs >= "
                        f"{targets['ratio']:g}x: {'met' if ratio_ok else 'NOT met'}), "
                        f"agreement {total.agreement:.1e} (needs <= "
                        f"{targets['agreement']:g}: {'met' if agree_ok else 'NOT met'}).",
                    ""]


def output_feedback_markdown(result: dict, machine: dict) -> str:
    """The RESULTS.md section of `output_feedback`."""
    total = result["rows"][-1]
    lines = [OF_SECTION, "",
             f"Run: {machine.get('date', '')}, `python -m benchmarks --output-feedback`, "
             f"load average {machine.get('load average (start)', '')} (2 cores shared: "
             f"times are indicative). n = {result['n']} (the benchmark building, an "
             f"actuator at every floor), MIMSC R = {result['R']}, Kalman filter of the "
             f"controlled modes from accelerometers {', '.join(result['sensors'])} "
             f"(noise 1e-6 (m/s^2)^2 s), {STEPS} steps of {DT} s of band-limited "
             f"white noise with seeded sensor noise (seed 0). Modal: "
             f"`closed_loop(b, c, estimator=kf, method=\"modal\")` ({result['coupling']} "
             f"coupling, dense core {result['core']} states, all {result['n']} modes "
             f"kept) and `simulate`; generic: `control.interconnect([plant(b, "
             f"sensors=S), output_feedback(c, kf)])` and `control.forced_response` on "
             f"the same ground motion and noise samples "
             f"({'identical' if result['same_noise'] else 'NOT identical'}). Outputs "
             f"{', '.join(result['outputs'])}. Modal steps: median of 3 when under "
             f"0.5 s, every simulation on a freshly built loop (its first run "
             f"decouples and discretises); generic: one run; tracemalloc active for "
             f"both. *agree*: largest error of an output relative to its peak. The "
             f"generic build is mostly `control.interconnect`'s work on the 2n + 2k "
             f"= {2 * result['n'] + result['core'] - 2 * result['R']}-state loop.", "",
             ] + _loop_table(result["rows"], total, OF_TARGETS)
    return "\n".join(lines)


SAT_SECTION = "## Saturated loop: force limits"
SAT_TARGETS = {"ratio": 100.0, "agreement": 1e-4}    # issue 13, at n = 200
SAT_DURATION = 5.0         # s of record
SAT_SENSORS = (49, 99, 149, 199)


def saturated(n: int = 200, duration: float = SAT_DURATION, limit_fraction: float = 0.5,
              methods: tuple = ("Radau",), rtol: float = 1e-6,
              log=print) -> dict:
    """The saturated loop: modalctl's fixed-step scheme against python-control's.

    The benchmark building (n DOFs, an actuator at every floor), MIMSC (R = 3,
    Q1 = Q2 = 1e5, R1 = 0.1), a Kalman filter from accelerometers at
    `SAT_SENSORS` (scaled), first-order actuators (tau = 0.01 s) and a force
    limit F = `limit_fraction` times the peak command of the unsaturated loop
    on the same record. Modal: ``closed_loop(b, c, estimator=kf,
    actuator=first_order_actuator(0.01), force_limit=F)`` (a
    `ModalSaturatedLoop` above 100 DOFs: the modal route) and `simulate`;
    dense: the same with ``method="direct"`` (a `SaturatedLoop`, the same
    fixed-step scheme, loop/saturation.py); generic: the dense loop as a
    `control.nlsys` (its linear part the loop's own open-loop matrices cut at
    the actuator inputs, closed through ``clip(u_cmd, -F, F)``) and
    `control.input_output_response` with `solve_ivp_method` in `methods`
    (rtol `rtol`, atol 1e-9 of the peak state scale), on the same ground
    motion (linear between samples in both) and sensor-noise samples.
    Agreement: max over z[n-1], drift[0], u[0] of |peak - peak_generic| /
    peak_generic. All times of one run.
    """
    import control as ct
    import modalctl as mc
    from modalctl.excitation.ground_motion import band_limited_white_noise

    scale = n / 200
    floors = sorted({min(n - 1, int(round(s * scale))) for s in SAT_SENSORS})
    # an actuator at every floor: with fewer (e.g. three) MIMSC leaves
    # control spillover and the loop with the Kalman filter is unstable
    b = _building(n)
    acts = "every floor"
    R = min(3, n)
    c = mc.mimsc(b, R, 1e5, 1e5, 0.1)
    S = mc.sensors(b, [f"a[{i}]" for i in floors], 1e-6)
    kf = mc.kalman_filter(c, S, S0=S0, process_noise=1e-3)
    motion = band_limited_white_noise(S0, F_MAX, duration, DT, seed=0)
    t = motion.time
    noise = S.noise_samples(t.size, DT, seed=0)
    act = mc.first_order_actuator(0.01)
    outs = [f"z[{n - 1}]", "drift[0]", "u[0]"]
    _ = b.C                               # the damping matrix, formed untimed
    lin = mc.simulate(mc.closed_loop(b, c, estimator=kf, actuator=act, method="direct"),
                      motion)
    F = limit_fraction * float(np.abs(lin.group("u_cmd")).max())

    def build(method="auto"):
        return mc.closed_loop(b, c, estimator=kf, actuator=act, force_limit=F,
                              method=method)
    loop, t_mb, _ = _measure(build)
    res, t_ms, _ = _measure(lambda: mc.simulate(build(), motion))
    t_ms = max(t_ms - t_mb, 0.0) or t_ms       # simulate alone (the build subtracted)
    log(f"  {type(loop).__name__}: build {_fmt_t(t_mb)}, simulate {_fmt_t(t_ms)}")
    dense, t_db, _ = _measure(lambda: build("direct"))
    res_d, t_ds, _ = _measure(lambda: mc.simulate(build("direct"), motion))
    t_ds = max(t_ds - t_db, 0.0) or t_ds
    log(f"  SaturatedLoop (dense): build {_fmt_t(t_db)}, simulate {_fmt_t(t_ds)}")
    same_noise = bool(np.array_equal(np.asarray(res.u)[1:], noise))
    H = dense._open                        # the loop's own matrices (cut at the actuators)
    Bs, Bw, Co, Cu, Dos, Dow, Dus, Duw = H.split()
    lim = dense.force_limit
    rows = [H.o_labels.index(s) for s in outs]
    Ao, Cr, Dsr, Dwr = H.A, Co[rows], Dos[rows], Dow[rows]

    def updfcn(_t, x, w, _params):
        return Ao @ x + Bs @ np.clip(Cu @ x + Duw @ w, -lim, lim) + Bw @ w

    def outfcn(_t, x, w, _params):
        return Cr @ x + Dsr @ np.clip(Cu @ x + Duw @ w, -lim, lim) + Dwr @ w

    sys = ct.nlsys(updfcn, outfcn, inputs=H.w_labels, outputs=outs,
                   states=H.A.shape[0], name="saturated loop")
    W = np.vstack([motion.acceleration[:t.size], noise])
    xscale = max(float(np.abs(lin.group("z")).max()), 1e-12)
    generic = {}
    peak_m = np.array([np.abs(res.outputs[s]).max() for s in outs])
    peak_d = np.array([np.abs(res_d.outputs[s]).max() for s in outs])
    for meth in methods:
        resp, t_g, _ = _measure(lambda: ct.input_output_response(
            sys, t, W, solve_ivp_method=meth,
            solve_ivp_kwargs=dict(rtol=rtol, atol=1e-9 * xscale)), repeat=False)
        peak_g = np.abs(resp.outputs).max(axis=1)
        generic[meth] = (t_g, float(np.max(np.abs(peak_m - peak_g) / peak_g)),
                         bool(resp.success),
                         float(np.max(np.abs(peak_d - peak_g) / peak_g)))
        log(f"  generic {meth}: {_fmt_t(t_g)}, peaks modal {generic[meth][1]:.1e}, "
            f"dense {generic[meth][3]:.1e}")
    return {"n": n, "R": R, "actuators": acts, "sensors": S.channels, "F": F,
            "states": H.A.shape[0], "time_saturated": np.asarray(res.time_saturated),
            "duration": float(t[-1]), "steps": t.size - 1, "build": t_mb,
            "simulate": t_ms, "dense_build": t_db, "dense_simulate": t_ds,
            "loop": type(loop).__name__, "n_modes": getattr(loop, "n_modes", None),
            "substeps": _substeps(loop, DT), "generic": generic,
            "same_noise": same_noise, "outputs": outs, "rtol": rtol,
            "fraction": limit_fraction}


def _substeps(loop, h: float) -> int:
    from modalctl.loop.saturation import default_substeps
    return loop.substeps or default_substeps(h, loop.command_rate)


def saturated_markdown(result: dict, machine: dict) -> str:
    """The RESULTS.md section of `saturated`."""
    ts = result["time_saturated"]
    lines = [SAT_SECTION, "",
             f"Run: {machine.get('date', '')}, `python -m benchmarks --saturated`, "
             f"load average {machine.get('load average (start)', '')} (2 cores shared: "
             f"times are indicative). n = {result['n']} (the benchmark building), "
             f"actuators at {result['actuators']}, MIMSC R = {result['R']}, "
             f"Kalman filter from {', '.join(result['sensors'])}, first-order "
             f"actuators tau = 0.01 s, force limit F = {result['F']:.4g} N "
             f"({result['fraction']:g} x the unsaturated loop's peak command), "
             f"{result['duration']:g} s of band-limited white noise ({result['steps']} "
             f"steps of {DT} s, {result['substeps']} internal steps each) with seeded "
             f"sensor noise ({'identical' if result['same_noise'] else 'NOT identical'} "
             f"samples on both sides); the dense loop has {result['states']} states. "
             f"time_saturated (s): 0 to {np.max(ts):.2f} over the actuators (mean "
             f"{np.mean(ts):.2f}). Modal: `closed_loop(b, c, estimator=kf, "
             f"actuator=first_order_actuator(0.01), force_limit=F)` (a {result['loop']}"
             + (f", {result['n_modes']} modes" if result.get("n_modes") else "")
             + f") and `simulate`: build {_fmt_t(result['build'])}, simulate "
             f"{_fmt_t(result['simulate'])}; dense: the same with method=\"direct\" (a "
             f"SaturatedLoop, the same fixed-step scheme): build "
             f"{_fmt_t(result['dense_build'])}, simulate "
             f"{_fmt_t(result['dense_simulate'])} (each on a fresh loop). Generic: the "
             f"dense loop's own open-loop matrices closed through clip(u_cmd, -F, F) as a "
             f"`control.nlsys`, `control.input_output_response` (rtol {result['rtol']:g}; "
             f"inputs linear between samples, as in modalctl). *peaks*: max over "
             f"{', '.join(result['outputs'])} of |peak - peak_generic| / peak_generic. "
             f"All times of one run.", "",
             "| solver | generic | modal simulate | ratio | peaks | dense simulate | "
             "ratio | peaks | met |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for meth, (t_g, agree, ok, agree_d) in result["generic"].items():
        ratio = t_g / result["simulate"]
        ratio_d = t_g / result["dense_simulate"]
        met = ratio >= SAT_TARGETS["ratio"] and agree <= SAT_TARGETS["agreement"] and ok
        lines.append(f"| {meth} | {_fmt_t(t_g)} | {_fmt_t(result['simulate'])} | "
                     f"{ratio:,.0f}x | {agree:.1e} | {_fmt_t(result['dense_simulate'])} | "
                     f"{ratio_d:,.0f}x | {agree_d:.1e} | {'yes' if met else 'NOT met'} |")
    lines += ["", f"Targets (the modal route): ratio >= {SAT_TARGETS['ratio']:g}x, peaks <= "
                  f"{SAT_TARGETS['agreement']:g}.", ""]
    return "\n".join(lines)


def _write_switch_section(path: Path, section: str, title: str = SWITCH_SECTION) -> None:
    text = path.read_text() if path.exists() else "# Benchmark results\n"
    start = text.find(title)
    if start >= 0:
        end = text.find("\n## ", start + len(title))
        text = text[:start] + section + ("\n" + text[end + 1:] if end >= 0 else "")
    else:
        marker = text.find("\n## Machine and versions")
        text = (text[:marker + 1] + section + "\n" + text[marker + 1:]) if marker >= 0 \
            else text.rstrip("\n") + "\n\n" + section
    path.write_text(text)


def run(quick: bool = False, budget: float = BUDGET, log=print) -> Result:
    """Run every benchmark; returns the rows, machine data and pipeline totals."""
    result = Result(machine=machine_info(), quick=quick, budget=budget)
    ex = _Extrapolator(budget)
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        for n in ((6, 50, 200) if quick else (6, 50, 200, 1000)):
            log(f"n = {n}: structured and generic")
            result.rows += compare_size(n, ex, log)
        for n in ((5000,) if quick else (5000, 20000, 100000)):
            log(f"n = {n}: structured pipeline")
            rows, total, peak = pipeline(n, log=log)
            result.rows += rows
            result.pipelines[n] = (total, peak)
    finally:
        tracemalloc.stop()
    result.total = time.perf_counter() - t0
    result.machine["load average (end)"] = _loadavg()
    try:
        import resource
        result.machine["max RSS (MB)"] = round(
            resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    except ImportError:  # not on this platform
        pass
    return result


# ----------------------------------------------------------------------
# reporting
# ----------------------------------------------------------------------
def _fmt_t(x) -> str:
    if x is None:
        return "-"
    return f"{x * 1e3:.2f} ms" if x < 1 else f"{x:.2f} s"


def _fmt_mb(x) -> str:
    return "-" if x is None else f"{x:.1f}"


def _line(row: Row) -> str:
    ratio = row.ratio
    return (f"{row.step:44s} {_fmt_t(row.structured):>10s} {_fmt_mb(row.structured_mb):>8s}"
            f" {(_fmt_t(row.generic) + (' est.' if row.estimated else '')):>14s}"
            f" {_fmt_mb(row.generic_mb):>8s}"
            f" {('-' if ratio is None else f'{ratio:,.0f}x'):>10s}"
            f" {('-' if row.agreement is None else f'{row.agreement:.1e}'):>9s}"
            f" {_fmt_t(row.predicted):>10s}")


def format_table(result: Result) -> str:
    """Plain-text table of every row, grouped by size."""
    head = (f"{'step':44s} {'modal':>10s} {'MB':>8s} {'generic':>14s} {'MB':>8s}"
            f" {'ratio':>10s} {'agree':>9s} {'n^3 est.':>10s}")
    lines = []
    for n in dict.fromkeys(r.n for r in result.rows):
        lines += [f"n = {n}", head]
        lines += [_line(r) for r in result.rows if r.n == n]
    return "\n".join(lines)


def target_checks(result: Result) -> list:
    """(target, required, achieved, met, estimated) at n = 1000 and for the pipelines."""
    out = []
    keys = {"design": "MIMSC design", "time history": "time history",
            "H2 norm": "H2 norm", "frequency response": "frequency response"}
    for name, need in TARGETS.items():
        row = next((r for r in result.rows if r.n == 1000
                    and r.step.startswith(keys[name])), None)
        if row is None or row.ratio is None:
            continue
        out.append((f"{name} at n = 1000 (ratio)", f">= {need:,.0f}x",
                    f"{row.ratio:,.0f}x", row.ratio >= need, row.estimated))
    for n, limit in PIPELINE_TARGETS.items():
        if n in result.pipelines:
            total = result.pipelines[n][0]
            out.append((f"whole pipeline at n = {n}", f"< {limit:g} s",
                        f"{total:.2f} s", total < limit, False))
    return out


def results_markdown(result: Result) -> str:
    """RESULTS.md: the table, the targets, the machine and the versions."""
    m = result.machine
    lines = ["# Benchmark results", "",
             f"Latest run: {m.get('date', '')}, `python -m benchmarks"
             f"{' --quick' if result.quick else ''}"
             f"{'' if result.budget == BUDGET else f' --budget {result.budget:g}'}`, "
             f"total {result.total:.0f} s.",
             "", "Structured (modal) path against python-control's generic path on the "
             "same uniform shear building (see `benchmarks/__init__.py`). Times are "
             "wall-clock. A generic step at n > 200 runs only when its O(n^3) "
             "extrapolation from n = 200 (last column) is at most the budget, "
             f"{result.budget:g} s in this run (the default, 60 s, is the issue's rule); "
             "otherwise it is skipped and *est.* marks that extrapolation in its place. "
             "Timings run with tracemalloc active, for both paths alike; steps "
             "under 0.5 s are the median of three runs. "
             "MB: peak memory of the step above "
             "its start, by `tracemalloc` (Python/numpy allocations only). *agree*: "
             "largest relative difference between the two paths' results (for the "
             "modes, of omega^2 against the closed form of the uniform building).",
             "", "| n | step | modal | MB | generic | MB | ratio | agree | O(n^3) est. |",
             "|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in result.rows:
        ratio = r.ratio
        lines.append(
            f"| {r.n} | {r.step} | {_fmt_t(r.structured)} | {_fmt_mb(r.structured_mb)} | "
            f"{_fmt_t(r.generic)}{' est.' if r.estimated else ''} | {_fmt_mb(r.generic_mb)} | "
            f"{'-' if ratio is None else f'{ratio:,.0f}x'}"
            f"{' (est.)' if ratio is not None and r.estimated else ''} | "
            f"{'-' if r.agreement is None else f'{r.agreement:.1e}'} | "
            f"{_fmt_t(r.predicted)} |")
    notes = [f"- n = {r.n}, {r.step}: {r.note}" for r in result.rows if r.note
             and "slycot" in r.note]
    if notes:
        lines += ["", "Design agreement (python-control's default `lqr` uses slycot):", ""]
        lines += notes
    lines += ["", "## Targets", "", "| target | required | achieved | met |",
              "|---|---|---|---|"]
    for name, need, got, ok, est in target_checks(result):
        lines.append(f"| {name} | {need} | {got}{' (generic time estimated)' if est else ''}"
                     f" | {'yes' if ok else 'no'}{' (estimate)' if est else ''} |")
    for n, (total, peak) in result.pipelines.items():
        lines.append(f"\nPipeline n = {n}: {total:.2f} s in all (every step above, "
                     f"in one go), peak {peak:.0f} MB above its start (tracemalloc).")
    lines += ["", "## Machine and versions", ""]
    lines += [f"- {k}: {v}" for k, v in m.items()]
    lines.append("")
    return "\n".join(lines)


def _loadavg() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def machine_info() -> dict:
    """CPU, cores, RAM, load, BLAS and package versions."""
    import control
    import scipy
    import modalctl
    info: dict = {"date": _dt.datetime.now().isoformat(timespec="seconds")}
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        cpu = platform.processor() or "unknown"
    info["CPU"] = cpu
    info["nproc"] = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") \
        else os.cpu_count()
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                info["RAM"] = f"{int(line.split()[1]) / 2 ** 20:.1f} GiB"
                break
    except OSError:
        pass
    info["load average (start)"] = _loadavg()
    info["python"] = platform.python_version()
    info["numpy"] = np.__version__
    info["scipy"] = scipy.__version__
    info["control"] = control.__version__
    try:
        import slycot
        info["slycot"] = getattr(slycot, "__version__", "installed")
    except ImportError:
        info["slycot"] = "not installed"
    info["modalctl"] = modalctl.__version__
    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        info["BLAS"] = f"{blas.get('name')} {blas.get('version')}"
    except Exception:  # show_config's layout differs between numpy versions
        pass
    for var in ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
        info[var] = os.environ.get(var, "(unset)")
    try:
        import threadpoolctl
        info["threadpools"] = "; ".join(
            f"{p['internal_api']} {p.get('version')} {p['num_threads']} threads"
            for p in threadpoolctl.threadpool_info())
    except ImportError:
        info["threadpools"] = "threadpoolctl not installed"
    return info


def main(argv=None) -> int:
    """Command line: ``python -m benchmarks [--quick] [--budget S] [--output PATH]``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--studies" in argv:
        # its own options (--only, --quick, ...): benchmarks/studies.py
        from .studies import main as studies_main
        return studies_main([a for a in argv if a != "--studies"])
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks",
        description="Time modalctl's structured path against python-control's generic "
                    "path and write benchmarks/RESULTS.md.")
    parser.add_argument("--quick", action="store_true",
                        help="sizes 6, 50, 200 and a 5000-DOF pipeline only")
    parser.add_argument("--budget", type=float, default=BUDGET,
                        help="longest generic step to run, in s (default 60); longer "
                             "ones are extrapolated")
    parser.add_argument("--output", type=Path,
                        default=Path(__file__).resolve().parent / "RESULTS.md",
                        help="Markdown file to write (default benchmarks/RESULTS.md)")
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument("--switch", action="store_true",
                        help="only the route switch of closed_loop(method='auto'); "
                             "rewrites its section of RESULTS.md")
    parser.add_argument("--no-former", action="store_true",
                        help="with --switch: skip sizes 2000 and 2001")
    parser.add_argument("--output-feedback", action="store_true",
                        help="only the loop with a Kalman filter at n = 1000; "
                             "rewrites its section of RESULTS.md")
    parser.add_argument("--implemented", action="store_true",
                        help="only the loop with a Kalman filter, first-order actuators "
                             "and a delay at n = 1000; rewrites its section of RESULTS.md")
    parser.add_argument("--n", type=int, default=1000,
                        help="with --implemented: the number of DOFs (default 1000); "
                             "with --chain (default 20,000)")
    parser.add_argument("--saturated", action="store_true",
                        help="only the saturated loop at n = 200 against "
                             "control.input_output_response; rewrites its section")
    parser.add_argument("--studies", action="store_true",
                        help="only the study benchmarks (benchmarks/studies.py, its own "
                             "options: --only, --quick); rewrites its section")
    parser.add_argument("--chain", action="store_true",
                        help="only the saturated 20,000-DOF chain (benchmarks/chain.py); "
                             "rewrites its section")
    args, rest = parser.parse_known_args(argv)
    if args.chain:
        from .chain import main as chain_main
        given_n = any(a == "--n" or a.startswith("--n=") for a in (argv or sys.argv[1:]))
        return chain_main(rest + (["--no-write"] if args.no_write else [])
                          + (["--n", str(args.n)] if given_n else [])
                          + ["--output", str(args.output)])
    if rest:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    if args.saturated:
        machine = machine_info()
        section = saturated_markdown(saturated(), machine)
        print(section)
        if not args.no_write:
            _write_switch_section(args.output, section, SAT_SECTION)
            print(f"wrote {args.output}")
        return 0
    if args.implemented:
        machine = machine_info()
        section = implemented_markdown(implemented(args.n), machine)
        print(section)
        if not args.no_write:
            _write_switch_section(args.output, section, IMPL_SECTION)
            print(f"wrote {args.output}")
        return 0
    if args.output_feedback:
        machine = machine_info()
        section = output_feedback_markdown(output_feedback(), machine)
        print(section)
        if not args.no_write:
            _write_switch_section(args.output, section, OF_SECTION)
            print(f"wrote {args.output}")
        return 0
    if args.switch:
        machine = machine_info()
        rows = route_switch(former=not args.no_former)
        section = switch_markdown(rows, machine)
        print(section)
        if not args.no_write:
            _write_switch_section(args.output, section)
            print(f"wrote {args.output}")
        return 0
    if not args.budget > 0:
        parser.error("--budget must be positive")
    result = run(quick=args.quick, budget=args.budget)
    print()
    print(format_table(result))
    print()
    for name, need, got, ok, est in target_checks(result):
        print(f"target {name}: {got} (needs {need}) -> {'met' if ok else 'NOT met'}"
              f"{' (generic time estimated)' if est else ''}")
    print(f"total {result.total:.0f} s")
    if not args.no_write:
        args.output.write_text(results_markdown(result))
        print(f"wrote {args.output}")
    return 0


# the implemented-loop benchmark lives in its own module (it needs the helpers above)
from .implemented import implemented, implemented_markdown  # noqa: E402
