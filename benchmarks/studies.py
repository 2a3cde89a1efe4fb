"""Study benchmarks: the batched kernel and `modalctl.study` against loops of single runs.

``python -m benchmarks --studies`` (or ``python -m benchmarks.studies``) runs

(a) **Table 1 over 1000 realisations**: the six-story building, the Example 1
    IMSC and Example 2 MIMSC designs and the uncontrolled structure, under
    1000 pre-generated band-limited white-noise motions (S0 = 0.0159
    m^2/s^3, 10 Hz, 20 s at 0.01 s), every study column: `modalctl.study`
    on the synchronous scheduler, on one core (threadpoolctl: one BLAS
    thread), against a loop of `control.forced_response` over the same
    3000 runs (one call per realisation, python-control's ordinary use) of
    the dense closed loops with the 14 outputs the columns need (roof z,
    the drifts, roof a, the forces), with the same metrics computed from
    its outputs; measured in the same run. Goal: under 2 s, at least 50x
    (aim 100x).
(b) **Throughput** (runs per second) of the batched kernel
    (`modalctl.loop.batched.batch_time_response`) against a loop of
    `modalctl.simulate` and a loop of `control.forced_response`, at n = 6,
    100 and 2000 (the benchmark building, MIMSC; the loop of
    `closed_loop(method="auto")`, dense below about 50 DOFs, else modal;
    `forced_response` on the dense 2n-state loop, timed on fewer runs where
    it is slow).
(c) **Scaling**: one study (the six-story building with a Kalman filter
    from three accelerometers, first-order actuators, 10 % stiffness
    uncertainty) on a `distributed.LocalCluster` of 1 and of 2 workers
    (``threads_per_worker=1``), on a study that takes more than 20 s on
    one. Target: a speed-up of at least 1.6x; the two DataFrames are
    checked to be equal.
(d) **A large model**: a 20,000-DOF shear building (sparse, Rayleigh
    damping 2 % at modes 0 and 1, an actuator at every floor), MIMSC of 10
    modes, 20 motions x 10 structure samples (5 % stiffness uncertainty;
    each sample its own modes), 10 s records, on a LocalCluster of 2
    workers (20 motions per task): wall time, the CPU time and peak
    resident memory of each worker process
    (``resource.getrusage(RUSAGE_SELF)`` in the worker; ru_maxrss counts
    everything the process ever held, numpy and LAPACK included), the load
    average during the run, and the agreement of the rows of one run
    (controlled and uncontrolled) with `simulate`.

Results go to their own section of ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

SECTION = "## Studies: batched kernel, study engine, Dask scaling"
TARGETS = {"table1_seconds": 2.0, "table1_ratio": 50.0, "scaling": 1.6}
S0, F_MAX = 0.0159, 10.0
DT, DURATION = 0.01, 20.0


def _six_story_designs():
    import modalctl as mc
    b = mc.examples.six_story()
    return b, {"IMSC": mc.imsc(b, 1, np.diag([57.2, 1.0]), 2.0),
               "MIMSC": mc.mimsc(b, 1, 1e5, 1e5, 0.1)}


def _white_noise(count: int, duration: float = DURATION):
    import modalctl as mc
    return mc.synthetic_suite("white_noise", count, seed=0, duration=duration, dt=DT,
                              S0=S0, f_max=F_MAX)


def _table1_outputs(n: int) -> list:
    """The outputs Table 1's columns need: roof z, every drift, roof a, every u."""
    return ([f"z[{n - 1}]"] + [f"drift[{i}]" for i in range(n)] + [f"a[{n - 1}]"]
            + [f"u[{i}]" for i in range(n)])


def _metrics_of(y: np.ndarray, n: int) -> dict:
    """The study's metrics of one forced_response (the outputs `_table1_outputs`)."""
    z, drift, a, u = y[0], y[1:n + 1], y[n + 1], y[n + 2:]
    return {"peak_roof_displacement": float(np.max(np.abs(z))),
            "rms_roof_displacement": float(np.sqrt(np.mean(z * z))),
            "peak_drift": float(np.max(np.abs(drift))),
            "peak_roof_acceleration": float(np.max(np.abs(a))),
            "peak_force": float(np.max(np.abs(u))) if u.size else 0.0,
            "rms_force": float(np.sqrt(np.mean(np.sum(u * u, axis=0)))) if u.size else 0.0}


def _forced_response_loop(loops: dict, motions, n: int, runs: int) -> tuple[float, dict]:
    """Seconds for `runs` motions per loop through control.forced_response, and the metrics."""
    import control as ct
    out = {}
    t0 = time.perf_counter()
    for name, sys in loops.items():
        for k in range(runs):
            gm = motions[k]
            resp = ct.forced_response(sys, gm.time, gm.acceleration)
            out[name, k] = _metrics_of(np.atleast_2d(resp.outputs), n)
    return time.perf_counter() - t0, out


def _loadavg() -> str:
    try:
        with open("/proc/loadavg") as f:
            return " ".join(f.read().split()[:3])
    except OSError:
        return ""


def table1(runs: int = 1000, loop_runs: int | None = None, duration: float = DURATION,
           repeats: int = 1, log=print) -> dict:
    """(a): the study of Table 1 over `runs` motions against a forced_response loop.

    `loop_runs` (default `runs`) motions per loop are timed through
    `control.forced_response`; its time is scaled to `runs` when fewer.
    `repeats` pairs (the study, then the loop) are timed one after the
    other; the ratio reported is the median of the pairs' ratios, the
    times the medians (the machine is shared: a pair sees one load).
    """
    import modalctl as mc
    from threadpoolctl import threadpool_limits
    b, designs = _six_story_designs()
    motions = _white_noise(runs, duration)
    loop_runs = runs if loop_runs is None else min(loop_runs, runs)
    pairs, loads = [], []
    with threadpool_limits(limits=1):
        mc.study(b, designs, motions[:2], scheduler="synchronous")    # warm-up
        # the ordinary use of python-control: the dense closed loop with the
        # outputs the columns need, one forced_response per realisation
        outputs = _table1_outputs(b.n)
        loops = {"uncontrolled": mc.closed_loop(b, method="direct")[outputs, ["ag"]]}
        loops.update({k: mc.closed_loop(b, c, method="direct")[outputs, ["ag"]]
                      for k, c in designs.items()})
        for _ in range(max(1, int(repeats))):
            loads.append(_loadavg())
            t0 = time.perf_counter()
            df = mc.study(b, designs, motions, scheduler="synchronous", progress=False)
            t_study = time.perf_counter() - t0
            log(f"table 1: study of {len(df)} runs in {t_study:.2f} s (load {loads[-1]})")
            t_loop, ref = _forced_response_loop(loops, motions, b.n, loop_runs)
            log(f"table 1: forced_response loop of {len(ref)} runs in {t_loop:.2f} s")
            pairs.append((t_study, t_loop))
    ratios = [t_loop * runs / loop_runs / t_study for t_study, t_loop in pairs]
    t_study = float(np.median([p[0] for p in pairs]))
    t_loop = float(np.median([p[1] for p in pairs]))
    t_loop_all = t_loop * runs / loop_runs
    worst = 0.0
    by = df.set_index(["design", "motion_index"])
    for (name, k), m in ref.items():
        row = by.loc[(name, k)]
        for key, value in m.items():
            if value:
                worst = max(worst, abs(float(row[key]) - value) / abs(value))
    means = df.groupby("design", sort=False)["reduction_peak_drift"].mean()
    return {"runs": len(df), "motions": runs, "study": t_study, "loop": t_loop_all,
            "loop_runs": loop_runs * len(loops), "loop_measured": t_loop,
            "ratio": float(np.median(ratios)), "ratios": ratios, "loads": loads,
            "agreement": worst,
            "mean_reduction": {k: float(v) for k, v in means.items() if k != "uncontrolled"}}


def _benchmark_loop(n: int):
    import modalctl as mc
    b = mc.shear_building(3.456e5, 3.405e8, n=n, damping=mc.modal_damping(0.02),
                          sparse=n >= 1000)
    c = mc.mimsc(b, min(10, max(1, n // 2)), 1e5, 1e5, 0.1)
    return b, c


def throughput(sizes=(6, 100, 2000), batch: int | dict = 64, loops: int | dict = 16,
               generic_runs: int | dict = 8, duration: float = DURATION, log=print) -> list:
    """(b): runs per second of the batched kernel, simulate and forced_response."""
    import control as ct
    import modalctl as mc
    from modalctl.loop.batched import batch_time_response
    from threadpoolctl import threadpool_limits

    def per(value, n):
        return value[n] if isinstance(value, dict) else value

    rows = []
    for n in sizes:
        b, c = _benchmark_loop(n)
        loop = mc.closed_loop(b, c)
        outputs = [f"z[{n - 1}]", "drift[0]", f"a[{n - 1}]", f"u[{n - 1}]"]
        motions = _white_noise(max(per(batch, n), per(loops, n), per(generic_runs, n)),
                               duration)
        t = motions[0].time
        R = per(batch, n)
        U = np.stack([gm.acceleration for gm in motions[:R]])[:, None, :]
        with threadpool_limits(limits=1):
            batch_time_response(loop, t, U[:1], outputs)            # warm-up
            t0 = time.perf_counter()
            resp = batch_time_response(loop, t, U, outputs)
            t_batch = (time.perf_counter() - t0) / R
            L = per(loops, n)
            # simulate computes every output of its loop: give it the same four
            one = loop[outputs, ["ag"]] if isinstance(loop, ct.StateSpace) \
                else mc.closed_loop(b, c, outputs=outputs)
            t0 = time.perf_counter()
            sims = [mc.simulate(one, gm) for gm in motions[:L]]
            t_sim = (time.perf_counter() - t0) / L
            G = per(generic_runs, n)
            dense = mc.closed_loop(b, c, method="direct")
            dense = dense[outputs, ["ag"]]
            t0 = time.perf_counter()
            gen = [ct.forced_response(dense, gm.time, gm.acceleration) for gm in motions[:G]]
            t_gen = (time.perf_counter() - t0) / G
        agree = max(float(np.max(np.abs(resp.outputs[0, i] - np.atleast_2d(gen[0].outputs)[i]))
                          / np.max(np.abs(np.atleast_2d(gen[0].outputs)[i])))
                    for i in range(len(outputs)))
        agree_sim = max(float(np.max(np.abs(resp.outputs[0, i] - sims[0].signals[o]))
                              / np.max(np.abs(sims[0].signals[o])))
                        for i, o in enumerate(outputs))
        rows.append({"n": n, "route": type(loop).__name__, "batch": R, "loops": L,
                     "generic_runs": G, "batched": 1 / t_batch, "simulate": 1 / t_sim,
                     "forced_response": 1 / t_gen, "agreement": agree,
                     "agreement_simulate": agree_sim})
        log(f"throughput n = {n}: batched {1 / t_batch:.1f} runs/s, simulate "
            f"{1 / t_sim:.1f}, forced_response {1 / t_gen:.2f} (agreement {agree:.1e})")
    return rows


def _scaling_study(motions: int, samples: int):
    import modalctl as mc
    b, designs = _six_story_designs()
    opts = mc.StudyOptions(sensors=["a[1]", "a[3]", "a[5]"], sensor_noise=1e-6, S0=S0,
                           process_noise=1e-3, actuator=0.01)
    u = mc.uncertainty(stiffness=0.1, samples=samples, seed=0)
    return b, designs, _white_noise(motions), u, opts


def scaling(motions: int = 200, samples: int = 40, workers=(1, 2), log=print) -> dict:
    """(c): one study on LocalClusters of 1 and 2 single-threaded workers."""
    import modalctl as mc
    from distributed import Client, LocalCluster
    b, designs, suite, u, opts = _scaling_study(motions, samples)
    times, frames = {}, {}
    for w in workers:
        with LocalCluster(n_workers=w, threads_per_worker=1, dashboard_address=None,
                          processes=True) as cluster, Client(cluster) as client:
            mc.study(b, designs, suite[:1], options=opts, scheduler=client)   # warm-up
            t0 = time.perf_counter()
            frames[w] = mc.study(b, designs, suite, uncertainty=u, options=opts,
                                 scheduler=client, batch_size=16)
            times[w] = time.perf_counter() - t0
        log(f"scaling: {w} worker(s): {len(frames[w])} runs in {times[w]:.1f} s")
    same = frames[workers[0]].equals(frames[workers[-1]])
    return {"runs": len(frames[workers[0]]), "times": times,
            "speedup": times[workers[0]] / times[workers[-1]], "same": same}


def _worker_usage() -> tuple[int, float]:
    """Peak resident memory (bytes; Linux reports KiB) and CPU seconds of this process."""
    import resource
    use = resource.getrusage(resource.RUSAGE_SELF)
    return use.ru_maxrss * 1024, use.ru_utime + use.ru_stime


class _LoadSampler:
    """The 1-minute load average every `period` seconds while a block runs."""

    def __init__(self, period: float = 10.0):
        import threading
        self.period, self.samples = period, []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        import os
        while True:
            self.samples.append(os.getloadavg()[0])
            if self._stop.wait(self.period):
                return

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def _large_agreement(b, c, u, gm, roof: int, df) -> float:
    """Largest relative difference of the study's rows (motion 0, sample 0)
    against `simulate` of the same runs, over the response and force metrics.

    `simulate` runs with one BLAS thread, as the study's tasks do: at this
    size the modal model itself differs in the last digits between BLAS
    thread counts (up to 4e-9 in the controlled roof displacement, measured
    2026-12-25), which is not the kernel's difference.
    """
    import modalctl as mc
    from threadpoolctl import threadpool_limits
    sample = u.sample(b, 0)
    worst = 0.0
    for name, ctrl in (("uncontrolled", None), ("MIMSC", c)):
        with threadpool_limits(limits=1):
            loop = mc.closed_loop(sample, ctrl, outputs=[f"z[{roof}]", "drift",
                                                         f"a[{roof}]", "u"])
            r = mc.simulate(loop, gm)
        f = r.control_forces
        ref = {"peak_roof_displacement": r.peak[f"z[{roof}]"],
               "rms_roof_displacement": r.rms[f"z[{roof}]"],
               "peak_drift": float(np.max(r.peak_of("drift"))),
               "peak_roof_acceleration": r.peak[f"a[{roof}]"],
               "peak_force": float(np.max(np.abs(f))) if f.size else 0.0,
               "rms_force": float(np.sqrt(np.mean(np.sum(f * f, axis=0)))) if f.size
               else 0.0}
        row = df[(df.design == name) & (df.motion_index == 0) & (df["sample"] == 0)].iloc[0]
        for key, value in ref.items():
            if value:
                worst = max(worst, abs(float(row[key]) - value) / abs(value))
    return worst


def large(n: int = 20_000, motions: int = 20, samples: int = 10, workers: int = 2,
          duration: float = 10.0, batch_size: int = 20, memory_limit: str = "6GB",
          check: bool = True, log=print) -> dict:
    """(d): a 20,000-DOF building, motions x samples runs on a LocalCluster.

    `check`: one controlled and one uncontrolled row (motion 0, sample 0)
    compared with `simulate` of the same runs afterwards (not timed).
    """
    import modalctl as mc
    from distributed import Client, LocalCluster
    # Rayleigh damping (2 % at modes 0 and 1): C = a0 M + a1 K stays sparse.
    # (Modal damping works too: the study's fingerprint hashes the damping
    # specification, never the dense C that cannot be formed at this size.)
    b = mc.shear_building(3.456e5, 3.405e8, n=n, damping=mc.rayleigh_damping(0.02),
                          sparse=True)
    t0 = time.perf_counter()
    c = mc.mimsc(b, 10, 1e5, 1e5, 0.1)
    t_design = time.perf_counter() - t0
    suite = _white_noise(motions, duration)
    u = mc.uncertainty(stiffness=0.05, samples=samples, seed=0)
    # all motions of a (design, sample) in one task: each task builds its
    # loop (the sample's own modes) once; its memory is a few hundred MB
    # (the modal coordinates of its runs, the output rows of one chunk)
    with LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None,
                      processes=True, memory_limit=memory_limit) as cluster, \
            Client(cluster) as client:
        with _LoadSampler() as load:
            t0 = time.perf_counter()
            df = mc.study(b, {"MIMSC": c}, suite, uncertainty=u, scheduler=client,
                          batch_size=batch_size)
            elapsed = time.perf_counter() - t0
        usage = client.run(_worker_usage)
    rss = sorted(v[0] for v in usage.values())
    cpu = sorted(v[1] for v in usage.values())
    log(f"large: n = {n}, {len(df)} runs in {elapsed:.1f} s, worker peak RSS "
        f"{max(rss) / 2 ** 20:.0f} MiB, worker CPU {sum(cpu):.0f} s, load "
        f"{min(load.samples):.1f}-{max(load.samples):.1f}")
    agreement = _large_agreement(b, c, u, suite[0], n - 1, df) if check else None
    if check:
        log(f"large: agreement with simulate (motion 0, sample 0) {agreement:.1e}")
    return {"n": n, "runs": len(df), "motions": motions, "samples": samples,
            "workers": workers, "duration": duration, "design": t_design,
            "batch_size": batch_size, "memory_limit": memory_limit,
            "time": elapsed, "rss": rss, "cpu": cpu, "load": list(load.samples),
            "agreement": agreement, "errors": int((df["error"] != "").sum()),
            "stable": bool(df["stable"].all())}


def markdown(result: dict, machine: dict) -> str:
    """The RESULTS.md section of a `run`."""
    lines = [SECTION, "",
             f"Run: {machine.get('date', '')}, `python -m benchmarks --studies`, load average "
             f"{machine.get('load average (start)', '')} at the start. The machine (2 cores) "
             f"was shared with other helpers' work while this ran: times are indicative, "
             f"ratios measured in the same run.", ""]
    t1 = result.get("table1")
    if t1:
        ok_t = t1["study"] < TARGETS["table1_seconds"]
        ok_r = t1["ratio"] >= TARGETS["table1_ratio"]
        loop_note = "" if t1["loop_runs"] == t1["runs"] else \
            (f" (measured on {t1['loop_runs']} runs, {t1['loop_measured']:.1f} s, scaled "
             f"to {t1['runs']})")
        lines += ["**(a) Table 1 over 1000 white-noise realisations** (six-story building, "
                  "Example 1 IMSC, Example 2 MIMSC and the uncontrolled structure, 20 s at "
                  "0.01 s, every study column; one core, one BLAS thread; `forced_response` "
                  "on the dense closed loop with the 14 outputs the columns need):", "",
                  "| runs | `study` (synchronous) | loop of `forced_response` | ratio | "
                  "agreement |", "|---:|---:|---:|---:|---:|",
                  f"| {t1['runs']} | {t1['study']:.2f} s | {t1['loop']:.1f} s{loop_note} | "
                  f"{t1['ratio']:,.0f}x | {t1['agreement']:.1e} |", ""]
        if len(t1.get("ratios", ())) > 1:
            lines += [f"Median of {len(t1['ratios'])} pairs (the study, then the loop, "
                      f"timed one after the other); the pairs' ratios "
                      + ", ".join(f"{r:.0f}x" for r in t1["ratios"])
                      + "; 1-minute load averages at their starts "
                      + "; ".join(t1.get("loads", ())) + ".", ""]
        lines += [f"Targets: under {TARGETS['table1_seconds']:g} s "
                  f"({'met' if ok_t else 'NOT met'}), at least "
                  f"{TARGETS['table1_ratio']:g}x ({'met' if ok_r else 'NOT met'}; aim 100x). "
                  f"Mean drift reduction: " + ", ".join(
                      f"{k} {100 * v:.1f} %" for k, v in t1["mean_reduction"].items()) + ".",
                  ""]
    tp = result.get("throughput")
    if tp:
        lines += ["**(b) Throughput** (runs per second; MIMSC on the benchmark building, "
                  "20 s at 0.01 s, outputs roof z, drift[0], roof a, roof u; one BLAS "
                  "thread):", "",
                  "| n | route | batched kernel | loop of `simulate` | loop of "
                  "`forced_response` (dense) | batched / simulate | batched / "
                  "forced_response | agreement |",
                  "|---:|---|---:|---:|---:|---:|---:|---:|"]
        for r in tp:
            lines.append(f"| {r['n']} | {r['route']} | {r['batched']:.1f} | "
                         f"{r['simulate']:.1f} | {r['forced_response']:.3g} | "
                         f"{r['batched'] / r['simulate']:.1f}x | "
                         f"{r['batched'] / r['forced_response']:,.0f}x | "
                         f"{r['agreement_simulate']:.1e}, {r['agreement']:.1e} |")
        lines += ["", "Batches of " + ", ".join(f"{r['batch']}" for r in tp) + " runs; "
                  "forced_response timed on " + ", ".join(f"{r['generic_runs']}" for r in tp)
                  + " runs (agreement: largest difference of run 0 against "
                  "simulate and forced_response, relative to the peak).", ""]
    sc = result.get("scaling")
    if sc:
        ok = sc["speedup"] >= TARGETS["scaling"]
        times = ", ".join(f"{w} worker{'s' if w > 1 else ''} {t:.1f} s"
                          for w, t in sc["times"].items())
        lines += [f"**(c) Scaling** (six-story building, IMSC and MIMSC with a Kalman filter "
                  f"from 3 accelerometers, first-order actuators, 10 % stiffness uncertainty; "
                  f"{sc['runs']} runs; LocalCluster, threads_per_worker=1): {times}; speed-up "
                  f"{sc['speedup']:.2f}x (target >= {TARGETS['scaling']:g}x: "
                  f"{'met' if ok else 'NOT met'}); the two DataFrames are "
                  f"{'equal' if sc['same'] else 'NOT equal'}.", ""]
    lg = result.get("large")
    if lg:
        rss = ", ".join(f"{r / 2 ** 20:.0f}" for r in lg["rss"])
        cpu = ", ".join(f"{t:.0f}" for t in lg.get("cpu", ()))
        loads = lg.get("load") or [math.nan]
        controlled = lg["motions"] * lg["samples"]
        agree = "" if lg.get("agreement") is None else \
            (f" The rows of motion 0, sample 0 (controlled and uncontrolled) agree with "
             f"`simulate` of the same runs (one BLAS thread, as the study's tasks) to "
             f"{lg['agreement']:.1e} (relative, every metric).")
        lines += [f"**(d) A large model**: a {lg['n']:,}-DOF shear building (sparse, Rayleigh "
                  f"damping 2 % at modes 0 and 1; an actuator at every floor), MIMSC "
                  f"of 10 modes (designed in {lg['design']:.1f} s), {lg['motions']} motions x "
                  f"{lg['samples']} structure samples (5 % stiffness uncertainty; each sample "
                  f"its own modes), {lg['duration']:g} s at 0.01 s, every study column "
                  f"(peak_drift over {lg['n']:,} drifts, peak_force over {lg['n']:,} "
                  f"forces): {controlled} controlled runs and the uncontrolled run of "
                  f"each, {lg['runs']} rows, on a LocalCluster of {lg['workers']} workers "
                  f"(threads_per_worker=1, {lg.get('batch_size', 1)} motions per task, "
                  f"memory_limit {lg.get('memory_limit', '')} per worker): "
                  f"**{lg['time']:.1f} s** wall; CPU per worker {cpu} s; peak resident "
                  f"memory per worker (getrusage ru_maxrss in each worker process) {rss} MiB; "
                  f"1-minute load average {min(loads):.1f}-{max(loads):.1f} during the run "
                  f"(sampled every 10 s; the 2 cores were shared with other helpers' work); "
                  f"{lg['errors']} errors, all stable: {lg['stable']}.{agree}", ""]
    return "\n".join(lines)


def run(which=("table1", "throughput", "scaling", "large"), quick: bool = False,
        log=print) -> dict:
    """The benchmarks named in `which`; `quick`: small sizes (a smoke run)."""
    out: dict = {}
    if "table1" in which:
        out["table1"] = table1(20 if quick else 1000, loop_runs=5 if quick else None,
                               repeats=1 if quick else 3, log=log)
    if "throughput" in which:
        out["throughput"] = throughput(
            (6, 20) if quick else (6, 100, 2000),
            batch={6: 8, 20: 4} if quick else {6: 256, 100: 64, 2000: 8},
            loops={6: 4, 20: 2} if quick else {6: 32, 100: 16, 2000: 4},
            generic_runs={6: 2, 20: 1} if quick else {6: 32, 100: 8, 2000: 1},
            duration=2.0 if quick else DURATION, log=log)
    if "scaling" in which:
        out["scaling"] = scaling(4, 2, log=log) if quick else scaling(log=log)
    if "large" in which:
        out["large"] = large(200, 2, 2, duration=2.0, batch_size=2, log=log) if quick \
            else large(log=log)
    return out


def main(argv=None) -> int:
    """Command line: ``python -m benchmarks --studies [--only NAME ...] [--quick]``."""
    from . import _write_switch_section, machine_info
    parser = argparse.ArgumentParser(prog="python -m benchmarks --studies",
                                     description="Study benchmarks (benchmarks/studies.py).")
    parser.add_argument("--only", nargs="+",
                        choices=("table1", "throughput", "scaling", "large"),
                        default=("table1", "throughput", "scaling", "large"))
    parser.add_argument("--quick", action="store_true", help="tiny sizes (a smoke run)")
    parser.add_argument("--output", type=Path,
                        default=Path(__file__).resolve().parent / "RESULTS.md")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    machine = machine_info()
    section = markdown(run(tuple(args.only), args.quick), machine)
    print(section)
    if not args.no_write:
        _write_switch_section(args.output, section, SECTION)
        print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
