"""The implemented-loop benchmark of issue 13: Kalman filter, first-order actuators, delay.

``python -m benchmarks --implemented [--n N]`` (or ``python -m
benchmarks.implemented``) times the loop with a Kalman filter, first-order
actuators on every channel and one common delay (Pade of order 5) on the
benchmark building: modalctl's modal route (``closed_loop(...,
method="modal")`` + `simulate`) against python-control's generic path on
the same loop (``control.interconnect`` of the plant with its sensors, the
Pade bank, the actuator bank and `output_feedback`, then
`control.forced_response`), and rewrites its section of RESULTS.md.

The generic path grows fast: at n DOFs its loop has 2n + 2k + 6m states
(8020 at n = 1000), ``control.interconnect`` linearises it numerically (one
evaluation of every block per state and input) and
`control.forced_response` takes a dense matrix exponential of it. It runs
in full at the sizes `GENERIC_SIZES` (default 100 and 200); at a larger n
its times are extrapolated from the two largest of them with the exponent
measured between them (at least 3), and the table says so.

Agreement. Both routes simulate the same Pade model with the inputs linear
between samples, but `control.forced_response` of the interconnect's
physical-coordinates realisation (states in m, m/s and N, Pade states of
6000 rad/s) carries round-off of ~1e-8 to 1e-7 of the peaks: its result
moves by that much when the step is refined, or when the same loop is
written in other coordinates, while the modal route's does not (1e-13 with
the step halved). So the agreement that the target reads is
`control.forced_response` on the modal loop's own realisation
(``loop.to_statespace()``, every mode kept: the same model, in coordinates
that python-control's exponential handles well), at n itself; the
agreement with the interconnect is reported beside it at the sizes where
that ran.
"""

from __future__ import annotations

import argparse
import math
import tracemalloc
from pathlib import Path

import numpy as np

from . import (DELAY, DT, IMPL_SECTION, IMPL_TARGETS, S0, STEPS, TAU, Row, _building,
               _excitation, _fmt_t, _loop_table, _measure, _outputs, _rows_rel,
               _write_switch_section, machine_info)

__all__ = ["implemented", "implemented_markdown", "main", "GENERIC_SIZES"]

#: Sizes (DOFs) at which the generic path runs in full when n is larger.
GENERIC_SIZES = (100, 200)


def _case(n: int, pade_order: int) -> dict:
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
    noise = S.noise_samples(t.size, DT, seed=0)
    _ = b.C                               # the generic plant's C, formed untimed
    return dict(n=n, R=R, b=b, c=c, S=S, kf=kf, act=mc.first_order_actuator(TAU),
                motion=motion, t=t, W=np.vstack([ag, noise]), noise=noise,
                outs=_outputs(n) + ["u_cmd[0]"] + S.labels, pade_order=pade_order)


def _modal(case: dict, log) -> dict:
    import modalctl as mc

    def build():
        return mc.closed_loop(case["b"], case["c"], estimator=case["kf"],
                              actuator=case["act"], delay=DELAY,
                              pade_order=case["pade_order"], method="modal",
                              outputs=case["outs"])
    loop, t_b, mb_b = _measure(build)
    # each simulation on a fresh loop: its first run decouples and discretises
    fresh = [build() for _ in range(3)]
    res, t_s, mb_s = _measure(lambda: mc.simulate(fresh.pop(), case["motion"]))
    _, t_t, mb_t = _measure(lambda: mc.simulate(build(), case["motion"]))
    log(f"  n = {case['n']} modal: build {_fmt_t(t_b)}, simulate {_fmt_t(t_s)}, "
        f"both {_fmt_t(t_t)}")
    return dict(loop=loop, y=np.asarray(res.y), times=(t_b, t_s, t_t),
                mb=(mb_b, mb_s, mb_t),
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


def _generic(case: dict, modal: dict, log) -> dict:
    import control as ct
    import modalctl as mc
    from modalctl.loop.actuators import actuator_bank, delay_bank

    b, m, S, order = case["b"], case["b"].m, case["S"], case["pade_order"]
    sys, t_b, mb_b = _measure(lambda: ct.interconnect(
        [mc.plant(b, sensors=S),
         delay_bank(DELAY, m, order=order, inputs="u_cmd", outputs="u_del"),
         actuator_bank(case["act"], m, inputs="u_del", outputs="u"),
         mc.output_feedback(case["c"], case["kf"], outputs="u_cmd", applied="u")],
        inputs=["ag"] + S.noise_labels, outputs=case["outs"], check_unused=False),
        repeat=False)
    resp, t_s, mb_s = _measure(lambda: ct.forced_response(sys, case["t"], case["W"]),
                               repeat=False)
    agree = _rows_rel(modal["y"], resp.y)
    log(f"  n = {case['n']} generic: build {_fmt_t(t_b)} ({sys.nstates} states), "
        f"simulate {_fmt_t(t_s)}, agreement {agree:.1e}")
    return dict(times=(t_b, t_s), mb=(mb_b, mb_s), states=sys.nstates, agreement=agree)


def _bank_states(case: dict, pade_order: int) -> int:
    """States of the delay and actuator banks: m (pade_order + 1)."""
    return case["b"].m * (pade_order + 1)


def implemented(n: int = 1000, pade_order: int = 5, log=print,
                generic_sizes: tuple = GENERIC_SIZES) -> dict:
    """The loop with a Kalman filter, first-order actuators and a delay.

    The benchmark building (an actuator at every floor), MIMSC (R = 10,
    Q1 = Q2 = 1e5, R1 = 0.1), a Kalman filter of its modes (S0, process
    noise 1e-3) from accelerometers at five floors up to the roof (noise
    1e-6 (m/s^2)^2 s), a first-order actuator (tau = `TAU`) on every
    channel and one common delay `DELAY` (Pade of `pade_order`), `STEPS`
    steps of band-limited white noise with seeded sensor noise. See the
    module docstring for the generic path, its extrapolation above
    `generic_sizes` and the agreement measures.
    """
    started = tracemalloc.is_tracing()
    if not started:
        tracemalloc.start()
    try:
        case = _case(n, pade_order)
        modal = _modal(case, log)
        same = _same_model(case, modal, log)
        sizes = [n] if n <= max(generic_sizes) else sorted(generic_sizes)[-2:]
        generic = {}
        for k in sizes:
            small = case if k == n else _case(k, pade_order)
            gm = modal if k == n else _modal(small, log)
            generic[k] = _generic(small, gm, log)
    finally:
        if not started:
            tracemalloc.stop()
    if n in generic:
        g_times, g_mb, estimated = generic[n]["times"], generic[n]["mb"], None
        g_states = generic[n]["states"]
    else:
        lo, hi = sizes
        exps = [max(3.0, math.log(generic[hi]["times"][i] / generic[lo]["times"][i])
                    / math.log(hi / lo)) for i in range(2)]
        g_times = tuple(generic[hi]["times"][i] * (n / hi) ** exps[i] for i in range(2))
        g_mb = (None, None)
        g_states = 2 * n + 2 * len(case["kf"].modes) + _bank_states(case, pade_order)
        estimated = dict(base=hi, exponents=exps, sizes=sizes)
    t_b, t_s, t_t = modal["times"]
    mb_b, mb_s, mb_t = modal["mb"]
    tag = "" if estimated is None else " (generic est.)"
    rows = [Row(n, "build" + tag, t_b, mb_b, g_times[0], g_mb[0]),
            Row(n, f"simulate ({STEPS} steps)" + tag, t_s, mb_s, g_times[1], g_mb[1],
                agreement=same),
            Row(n, "build + simulate" + tag, t_t, mb_t, g_times[0] + g_times[1],
                None if g_mb[0] is None else max(g_mb), agreement=same)]
    return {"n": n, "R": case["R"], "sensors": case["S"].channels,
            "core": modal["loop"]._parts["A_core"].shape[0],
            "coupling": f"{modal['loop'].coupling} ({modal['loop'].block_coupling})",
            "generic_states": g_states, "pade_order": pade_order, "rows": rows,
            "same_noise": modal["same_noise"], "outputs": case["outs"],
            "same_model_agreement": same, "generic": generic, "estimated": estimated}


def implemented_markdown(result: dict, machine: dict) -> str:
    """The RESULTS.md section of `implemented`."""
    total = result["rows"][-1]
    lines = [IMPL_SECTION, "",
             f"Run: {machine.get('date', '')}, `python -m benchmarks --implemented`, "
             f"load average {machine.get('load average (start)', '')} (2 cores shared: "
             f"times are indicative). n = {result['n']} (an actuator at every floor), "
             f"MIMSC R = {result['R']}, Kalman filter from accelerometers "
             f"{', '.join(result['sensors'])}, first-order actuators tau = {TAU} s, "
             f"delay {DELAY} s (Pade order {result['pade_order']}), {STEPS} steps of "
             f"{DT} s, seeded sensor noise ({'identical' if result['same_noise'] else 'NOT identical'} "
             f"samples). Modal: `closed_loop(b, c, estimator=kf, actuator=..., delay=..., "
             f"method=\"modal\")` ({result['coupling']} coupling, dense core "
             f"{result['core']} states: the actuators and the delay act on the R modal "
             f"commands; all {result['n']} modes kept) and `simulate` (the Pade model); "
             f"generic: `control.interconnect` of the plant with sensors, the Pade and "
             f"actuator banks and `output_feedback(c, kf, outputs=\"u_cmd\", "
             f"applied=\"u\")` ({result['generic_states']} states), then "
             f"`control.forced_response`. Outputs {', '.join(result['outputs'])}; "
             f"*agree*: largest error of an output relative to its peak, of the modal "
             f"route against `control.forced_response` of the same loop in the modal "
             f"route's own realisation (`loop.to_statespace()`; see benchmarks/"
             f"implemented.py for why not the interconnect's).", ""]
    lines += _loop_table(result["rows"], total, IMPL_TARGETS)
    est = result.get("estimated")
    for k, g in sorted(result.get("generic", {}).items()):
        lines.append(f"- generic path run in full at n = {k}: build "
                     f"{_fmt_t(g['times'][0])}, simulate {_fmt_t(g['times'][1])} "
                     f"({g['states']} states); modal route against it: "
                     f"{g['agreement']:.1e}.")
    if est:
        lines.append(f"- *generic est.*: the generic times at n = {result['n']} are NOT "
                     f"measured: extrapolated from n = {est['base']} as n^p with p "
                     f"measured between n = {est['sizes'][0]} and {est['sizes'][1]} "
                     f"(at least 3): build p = {est['exponents'][0]:.2f}, simulate "
                     f"p = {est['exponents'][1]:.2f}.")
    return "\n".join(lines + [""])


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
