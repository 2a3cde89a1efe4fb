"""The implemented-loop benchmark of issue 13: Kalman filter, first-order actuators, delay.

``python -m benchmarks --implemented [--n N]`` (or ``python -m
benchmarks.implemented``) times the loop with a Kalman filter, first-order
actuators on every channel and one common delay (Pade of order 5) on the
benchmark building: modalctl's modal route (``closed_loop(...,
method="modal")`` + `simulate`) against python-control's generic path on
the same loop (``control.interconnect`` of the plant with its sensors, the
Pade bank, the actuator bank and `output_feedback`, then
`control.forced_response`), both run in full at n, and rewrites its section
of RESULTS.md.

Actuator layout. The issue's "Large models" are models with few sensors and
actuators. Here the R = 10 actuators are *modal actuator groups*: actuator
j drives every floor in the pattern M phi_j (D = M Phi_R, phi_j the mass-
normalised controlled modes), so MIMSC allocates exactly (P = I, spillover
index 0) and one command per controlled mode reaches the structure. With
identical actuators and one common delay on every channel, this is the
same physical loop as the building with an actuator at every floor (MIMSC
there applies u = M Phi_R f, and the lag and delay commute with that fixed
allocation); the benchmark checks it (the structural outputs and the
measurements of the two layouts' modal routes agree to round-off). What
changes is the generic realisation: 2n + 2k + 6R states (2080 at n = 1000)
instead of 2n + 2k + 6n (8020), whose 6(n - R) extra bank states only
carry commands confined to an R-dimensional subspace. Physical few-actuator
layouts were tried and rejected (2026-12-25, n = 1000): on this building
10 interstory or floor actuators with MIMSC or IMSC, and 3 interstory ones
with IMSC, make this loop unstable through spillover (closed_loop's
stability check: poles with real parts up to 1e4 rad/s; displacement
sensors instead of accelerometers did not help); the chain's stable layout
(benchmarks/chain.py scaled to n = 1000: 3 interstory actuators, IMSC,
sensor noise 1) drives and observes every mode, so the modal route's dense
core is the whole loop (2024 states, no decoupled blocks; its build alone
took 80-100 s) and it has nothing to gain over the interconnect.

Why the generic path is slow. ``control.interconnect`` of StateSpace blocks
returns a `LinearICSystem`, which linearises the interconnection
numerically (``InterconnectedSystem.linearize``): for each of its states
and inputs it evaluates ``_rhs`` and ``_out``, each running
``_compute_static_io`` (up to len(syslist) + 1 passes over every block's
dense ``C x + D u`` until the signals stop changing, then a dense
``connect_map`` product of (total inputs) x (total outputs)). With the
plant's 4n + p outputs that is O(n^2) per column and O(n^3) in all, most
of it the plant's output matrix and the connection map; then
`control.forced_response` takes one dense `scipy.linalg.expm` of the
(states + 2 inputs) augmented matrix and steps 2000 dense products.

The every-floor layout (m = n, D = I, the benchmark building of the other
sections) is kept at the sizes `FLOOR_SIZES` (default 100 and 200), both
routes run in full: there its generic loop has 2n + 2k + 6n states and its
connection map is O(n) x O(n), so it grows much faster (interconnect 18 s
at n = 200 on an idle machine in a profile, so some 40 minutes at n = 1000
by n^3; not run).

Agreement. The target reads the modal route's time response of the Pade
model (``loop.time_response(..., exact_delay=False)`` where the loop has
that option) against `control.forced_response` of the interconnect,
directly, relative to each output's peak. Beside it: the same against
`control.forced_response` of the modal loop's own realisation
(``loop.to_statespace()``, every mode kept), and, when the direct
agreement misses the target, how much each route's result moves when the
record step is halved (inputs interpolated linearly, which both routes
assume between samples): a route whose result moves by more than the
target cannot be compared to it. With the actuator groups the
interconnect's realisation agrees to ~1e-9; with an actuator at every
floor (1200 bank states at n = 200, Pade poles near 6000 rad/s) it
misses the target by 1e-8 to 1e-7, and the same step-halving check is
listed beside those rows: in the run of 2026-12-25 the generic result
moved by only 4e-10 (n = 100) and 5e-9 (n = 200) with the step halved,
so that gap is not the record step; its cause is not established here.
"""

from __future__ import annotations

import argparse
import inspect
import tracemalloc
from pathlib import Path

import numpy as np

from . import (DELAY, DT, IMPL_SECTION, IMPL_TARGETS, MASS, S0, STEPS, STIFFNESS, TAU, XI,
               Row, _building, _excitation, _fmt_t, _loop_table, _measure, _outputs,
               _rows_rel, _write_switch_section, machine_info)

__all__ = ["implemented", "implemented_markdown", "main", "FLOOR_SIZES"]

#: Sizes (DOFs) at which the every-floor layout (m = n) runs, both routes in full.
FLOOR_SIZES = (100, 200)


def _pade_kw(loop) -> dict:
    """Keyword arguments that make `loop.time_response` simulate the Pade model."""
    params = inspect.signature(loop.time_response).parameters
    return {"exact_delay": False} if "exact_delay" in params else {}


def _structure(n: int, layout: str):
    """The benchmark building with `layout` "floors" (D = I) or "groups" (D = M Phi_R)."""
    import modalctl as mc

    b = _building(n)
    if layout == "floors":
        return b
    Phi = np.asarray(mc.modal_analysis(b, _controlled(n)).Phi)
    return mc.shear_building(MASS, STIFFNESS, n=n, damping=mc.modal_damping(XI),
                             actuators=np.asarray(b.M @ Phi), sparse=n >= 1000)


def _controlled(n: int) -> int:
    return min(10, max(1, n // 2))


def _case(n: int, pade_order: int, layout: str = "groups") -> dict:
    import modalctl as mc
    from modalctl.excitation.ground_motion import GroundMotion

    R = _controlled(n)
    b = _structure(n, layout)
    c = mc.mimsc(b, R, 1e5, 1e5, 0.1)
    floors = [int(round(k * n / 5)) - 1 for k in range(1, 6)]
    S = mc.sensors(b, [f"a[{i}]" for i in floors], 1e-6)
    kf = mc.kalman_filter(c, S, S0=S0, process_noise=1e-3)
    _, ag = _excitation()
    motion = GroundMotion(DT, ag, name="band-limited white noise")
    t = motion.time
    noise = S.noise_samples(t.size, DT, seed=0)
    _ = b.C                               # the generic plant's C, formed untimed
    return dict(n=n, R=R, b=b, c=c, S=S, kf=kf, act=mc.first_order_actuator(TAU),
                motion=motion, t=t, W=np.vstack([ag, noise]), noise=noise, layout=layout,
                outs=_outputs(n) + ["u_cmd[0]"] + S.labels, pade_order=pade_order)


def _timed(fun, repeat: bool = True):
    """(value, seconds, peak MB) of fun(): the clock with tracemalloc stopped,
    the memory from one more, traced run.

    tracemalloc hooks every allocation, so it slows the modal route's
    Python-level stepping (about 2x at n = 1000) far more than the generic
    path's large array products: timing with it active would bias the ratio.
    """
    tracemalloc.stop()
    try:
        value, seconds, _ = _measure(fun, repeat)
    finally:
        tracemalloc.start()
    _, _, peak = _measure(fun, repeat=False)
    return value, seconds, peak


def _modal_loop(case: dict):
    import modalctl as mc
    return mc.closed_loop(case["b"], case["c"], estimator=case["kf"], actuator=case["act"],
                          delay=DELAY, pade_order=case["pade_order"], method="modal",
                          outputs=case["outs"])


def _modal(case: dict, log) -> dict:
    import modalctl as mc

    loop, t_b, mb_b = _timed(lambda: _modal_loop(case))
    # each simulation on a fresh loop: its first run decouples and discretises
    # (three timed runs at most, one traced)
    fresh = [_modal_loop(case) for _ in range(4)]
    res, t_s, mb_s = _timed(lambda: mc.simulate(fresh.pop(), case["motion"]))
    _, t_t, mb_t = _timed(lambda: mc.simulate(_modal_loop(case), case["motion"]))
    # the Pade model's response (what the generic path simulates), untimed
    y = np.asarray(loop.time_response(case["t"], case["W"], outputs=case["outs"],
                                      **_pade_kw(loop)).y)
    log(f"  n = {case['n']} {case['layout']} modal: build {_fmt_t(t_b)}, simulate "
        f"{_fmt_t(t_s)}, both {_fmt_t(t_t)}")
    return dict(loop=loop, y=y, times=(t_b, t_s, t_t), mb=(mb_b, mb_s, mb_t),
                simulate_vs_pade=_rows_rel(np.asarray(res.y), y),
                same_noise=bool(np.array_equal(np.asarray(res.u)[1:], case["noise"])))


def _same_model(case: dict, modal: dict, log) -> float:
    """The modal route against control.forced_response of its own realisation."""
    import control as ct
    sys = modal["loop"].to_statespace(case["outs"])
    resp = ct.forced_response(sys, case["t"], case["W"])
    agree = _rows_rel(modal["y"], resp.y)
    log(f"  n = {case['n']} same model ({sys.nstates} states, modal coordinates): "
        f"agreement {agree:.1e}")
    return agree


def _interconnect(case: dict):
    import control as ct
    import modalctl as mc
    from modalctl.loop.actuators import actuator_bank, delay_bank

    b, m, S, order = case["b"], case["b"].m, case["S"], case["pade_order"]
    return ct.interconnect(
        [mc.plant(b, sensors=S),
         delay_bank(DELAY, m, order=order, inputs="u_cmd", outputs="u_del"),
         actuator_bank(case["act"], m, inputs="u_del", outputs="u"),
         mc.output_feedback(case["c"], case["kf"], outputs="u_cmd", applied="u")],
        inputs=["ag"] + S.noise_labels, outputs=case["outs"], check_unused=False)


def _generic(case: dict, modal: dict, log) -> dict:
    import control as ct

    sys, t_b, mb_b = _timed(lambda: _interconnect(case), repeat=False)
    resp, t_s, mb_s = _timed(lambda: ct.forced_response(sys, case["t"], case["W"]),
                               repeat=False)
    agree = _rows_rel(modal["y"], resp.y)
    log(f"  n = {case['n']} {case['layout']} generic: build {_fmt_t(t_b)} "
        f"({sys.nstates} states), simulate {_fmt_t(t_s)}, agreement {agree:.1e}")
    return dict(times=(t_b, t_s), mb=(mb_b, mb_s), states=sys.nstates, agreement=agree,
                sys=sys, y=np.asarray(resp.y))


def _refined(case: dict, modal: dict, generic: dict, log) -> dict:
    """How much each route's result moves with the record step halved."""
    import control as ct

    t = case["t"]
    t2 = np.linspace(t[0], t[-1], 2 * t.size - 1)
    W2 = np.vstack([np.interp(t2, t, w) for w in case["W"]])
    yg = np.asarray(ct.forced_response(generic["sys"], t2, W2).y)[:, ::2]
    ym = np.asarray(modal["loop"].time_response(t2, W2, outputs=case["outs"],
                                                **_pade_kw(modal["loop"])).y)[:, ::2]
    out = dict(generic=_rows_rel(yg, generic["y"]), modal=_rows_rel(ym, modal["y"]),
               refined_agreement=_rows_rel(ym, yg))
    log(f"  n = {case['n']} step halved: generic moves {out['generic']:.1e}, modal "
        f"{out['modal']:.1e}; agreement at h/2 {out['refined_agreement']:.1e}")
    return out


def _layouts_agree(case: dict, modal: dict, log) -> float:
    """The groups layout's modal route against the every-floor layout's, same inputs.

    Compared on the outputs both layouts share (displacement, acceleration,
    drift, measurements), not the actuator channels (u[0] is a floor's force
    in one and a group's command in the other).
    """
    floors = _case(case["n"], case["pade_order"], "floors")
    loop = _modal_loop(floors)
    shared = [k for k, name in enumerate(case["outs"]) if not name.startswith("u")]
    y = np.asarray(loop.time_response(floors["t"], floors["W"], outputs=floors["outs"],
                                      **_pade_kw(loop)).y)
    rel = _rows_rel(modal["y"][shared], y[shared])
    log(f"  n = {case['n']} groups against every-floor layout (modal routes): {rel:.1e}")
    return rel


def implemented(n: int = 1000, pade_order: int = 5, log=print,
                floor_sizes: tuple = FLOOR_SIZES) -> dict:
    """The loop with a Kalman filter, first-order actuators and a delay.

    The benchmark building with R = 10 modal actuator groups (D = M Phi_R,
    see the module docstring), MIMSC (R = 10, Q1 = Q2 = 1e5, R1 = 0.1), a
    Kalman filter of its modes (S0, process noise 1e-3) from accelerometers
    at five floors up to the roof (noise 1e-6 (m/s^2)^2 s), a first-order
    actuator (tau = `TAU`) on every channel and one common delay `DELAY`
    (Pade of `pade_order`), `STEPS` steps of band-limited white noise with
    seeded sensor noise; both routes in full at n. The every-floor layout
    (D = I) runs at `floor_sizes` (those not above n), both routes in full.
    """
    started = tracemalloc.is_tracing()
    if not started:
        tracemalloc.start()
    try:
        case = _case(n, pade_order)
        modal = _modal(case, log)
        same = _same_model(case, modal, log)
        generic = _generic(case, modal, log)
        refined = (_refined(case, modal, generic, log)
                   if generic["agreement"] > IMPL_TARGETS["agreement"] else None)
        layouts = _layouts_agree(case, modal, log)
        floor_runs = {}
        for k in sorted(s for s in floor_sizes if s <= n):
            small = _case(k, pade_order, "floors")
            sm = _modal(small, log)
            sg = _generic(small, sm, log)
            floor_runs[k] = dict(modal=sm["times"], generic=sg["times"],
                                 states=sg["states"], agreement=sg["agreement"],
                                 refined=(_refined(small, sm, sg, log) if sg["agreement"]
                                          > IMPL_TARGETS["agreement"] else None))
    finally:
        if not started:
            tracemalloc.stop()
    t_b, t_s, t_t = modal["times"]
    mb_b, mb_s, mb_t = modal["mb"]
    (g_b, g_s), (gmb_b, gmb_s) = generic["times"], generic["mb"]
    agree = generic["agreement"]
    rows = [Row(n, "build", t_b, mb_b, g_b, gmb_b),
            Row(n, f"simulate ({STEPS} steps)", t_s, mb_s, g_s, gmb_s, agreement=agree),
            Row(n, "build + simulate", t_t, mb_t, g_b + g_s, max(gmb_b, gmb_s),
                agreement=agree)]
    return {"n": n, "R": case["R"], "m": case["b"].m, "sensors": case["S"].channels,
            "core": modal["loop"]._parts["A_core"].shape[0],
            "coupling": f"{modal['loop'].coupling} ({modal['loop'].block_coupling})",
            "generic_states": generic["states"], "pade_order": pade_order, "rows": rows,
            "same_noise": modal["same_noise"], "outputs": case["outs"],
            "same_model_agreement": same, "simulate_vs_pade": modal["simulate_vs_pade"],
            "refined": refined, "layouts_agreement": layouts, "floors": floor_runs}


def implemented_markdown(result: dict, machine: dict) -> str:
    """The RESULTS.md section of `implemented`."""
    total = result["rows"][-1]
    n, R = result["n"], result["R"]
    lines = [IMPL_SECTION, "",
             f"Run: {machine.get('date', '')}, `python -m benchmarks --implemented`, "
             f"load average {machine.get('load average (start)', '')} (2 cores shared: "
             f"times are indicative; the ratio is measured in one run; "
             f"OPENBLAS_NUM_THREADS {machine.get('OPENBLAS_NUM_THREADS', '(unset)')}). "
             f"n = {n}, "
             f"{result.get('m', R)} modal actuator groups (D = M Phi_R: group j drives "
             f"every floor in the pattern M phi_j; see benchmarks/implemented.py), MIMSC "
             f"R = {R}, Kalman filter from accelerometers {', '.join(result['sensors'])}, "
             f"first-order actuators tau = {TAU} s, delay {DELAY} s (Pade order "
             f"{result['pade_order']}), {STEPS} steps of {DT} s, seeded sensor noise "
             f"({'identical' if result['same_noise'] else 'NOT identical'} samples). "
             f"Modal: `closed_loop(b, c, estimator=kf, actuator=..., delay=..., "
             f"method=\"modal\")` ({result['coupling']} coupling, dense core "
             f"{result['core']} states, all {n} modes kept) and `simulate`; generic, run "
             f"in full: `control.interconnect` of the plant with sensors, the Pade and "
             f"actuator banks and `output_feedback(c, kf, outputs=\"u_cmd\", "
             f"applied=\"u\")` ({result['generic_states']} states), then "
             f"`control.forced_response`. Outputs {', '.join(result['outputs'])}; "
             f"*agree*: largest error of an output relative to its peak, the modal "
             f"route's time response of the Pade model against the generic "
             f"`control.forced_response`. Times with tracemalloc stopped (it slows the "
             f"modal route's Python-level stepping far more than the generic path's "
             f"array products); MB from one more, traced run of each step.", ""]
    lines += _loop_table(result["rows"], total, IMPL_TARGETS)
    if "same_model_agreement" in result:
        lines.append(f"- same realisation: the modal route against "
                     f"`control.forced_response` of its own realisation "
                     f"(`loop.to_statespace()`, every mode kept): "
                     f"{result['same_model_agreement']:.1e}.")
    if "simulate_vs_pade" in result:
        lines.append(f"- `simulate` (timed) against the Pade model's time response "
                     f"(compared): {result['simulate_vs_pade']:.1e}.")
    ref = result.get("refined")
    if ref:
        lines.append(f"- record step halved (inputs linear between samples): the "
                     f"generic result moves by {ref['generic']:.1e}, the modal route's "
                     f"by {ref['modal']:.1e}; agreement at h/2 "
                     f"{ref['refined_agreement']:.1e}.")
    if "layouts_agreement" in result:
        lines.append(f"- same physical loop: the structural outputs and measurements "
                     f"of this layout against the every-floor layout (D = I, MIMSC "
                     f"u = M Phi_R f), both by the modal route: "
                     f"{result['layouts_agreement']:.1e}.")
    for k, f in sorted(result.get("floors", {}).items()):
        ratio = sum(f["generic"]) / f["modal"][2]
        lines.append(f"- every-floor layout (m = n = {k}), both in full: modal build "
                     f"{_fmt_t(f['modal'][0])}, simulate {_fmt_t(f['modal'][1])}, both "
                     f"{_fmt_t(f['modal'][2])}; generic build {_fmt_t(f['generic'][0])}, "
                     f"simulate {_fmt_t(f['generic'][1])} ({f['states']} states); ratio "
                     f"{ratio:,.0f}x, agreement {f['agreement']:.1e}"
                     + (f" (record step halved: the generic result moves by "
                        f"{f['refined']['generic']:.1e}, the modal route's by "
                        f"{f['refined']['modal']:.1e})" if f.get("refined") else "") + ".")
    lines += ["", NOTES]
    return "\n".join(lines + [""])


NOTES = (
    "Layout: the issue's large models have few sensors and actuators. With a few physical "
    "actuators (10 interstory or floor actuators, or 3) this loop is unstable through "
    "spillover, and the chain's stable layout (3 interstory actuators, IMSC, noisier "
    "sensors) couples every mode both ways, so the modal route's dense core is the whole "
    "loop. The R modal actuator groups are the every-floor loop with one channel per "
    "controlled mode (checked above), so the generic loop has 2n + 2k + 6R states instead "
    "of 2n + 2k + 6n. Generic times: `control.interconnect` of StateSpace blocks "
    "linearises the interconnection numerically (two evaluations of every block and of "
    "the dense connection map per state and input, O(n^3) with the plant's 4n + p "
    "outputs); `control.forced_response` is one dense `expm` of the augmented matrix and "
    "2000 dense steps. Every generic time above is measured, none extrapolated. Under "
    "load on the shared cores a threaded OpenBLAS slows the modal route's small dense "
    "factorisations (the core's Schur form) far more than the generic path's large "
    "products, so the BLAS thread setting of the run is stated.")


def main(argv=None) -> int:
    """``python -m benchmarks.implemented [--n N] [--no-write] [--output PATH]``."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.implemented",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000, help="DOFs (default 1000)")
    parser.add_argument("--output", type=Path,
                        default=Path(__file__).resolve().parent / "RESULTS.md")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    section = implemented_markdown(implemented(args.n), machine_info())
    print(section)
    if not args.no_write:
        _write_switch_section(args.output, section, IMPL_SECTION)
        print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
