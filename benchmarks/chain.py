"""The 20,000-DOF chain with an estimator, actuator lag and saturation (issue 13).

``python -m benchmarks --chain`` builds and simulates the loop of a uniform
shear chain of n = 20,000 floors (3.456e5 kg each, story stiffness chosen so
that T1 = 2 s), interstory actuators at stories 0, 6000 and 13000,
accelerometers at floors 999, 4999, 9999, 14999 and 19999, IMSC R = 3, a
Kalman filter, first-order actuators (tau = 0.01 s) and a force limit, under
a 20 s record: target, build and simulate in under 5 s. The loop takes the
modal route (`ModalSaturatedLoop`); the times are split by step.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings
from pathlib import Path

import numpy as np

__all__ = ["chain", "chain_markdown", "main", "CHAIN_SECTION", "CHAIN_TARGET"]

CHAIN_SECTION = "## Saturated 20,000-DOF chain: estimator, actuators, force limits"
CHAIN_TARGET = 5.0                  # s, build + simulate
MASS = 3.456e5                      # kg per floor
PERIOD = 2.0                        # s, T1
STORIES = (0, 6000, 13000)
FLOORS = (999, 4999, 9999, 14999, 19999)
DURATION, DT = 20.0, 0.01
NOISE = 1.0                         # (m/s^2)^2 s, each accelerometer's PSD
N_MODES = 40                        # evaluation modes (mode 40: 39 Hz, 4 x the band)


def story_stiffness(n: int, mass: float = MASS, period: float = PERIOD) -> float:
    """k (N/m) of the uniform chain whose first period is `period` (s).

    omega_1 = 2 sqrt(k / m) sin(pi / (2 (2 n + 1))) for n equal floors on
    equal springs, fixed at the base.
    """
    w1 = 2 * math.pi / period
    return mass * (w1 / (2 * math.sin(math.pi / (4 * n + 2)))) ** 2


def _scaled(indices, n: int, full: int = 20_000) -> list:
    return sorted({min(n - 1, int(round(i * n / full))) for i in indices})


def chain(n: int = 20_000, duration: float = DURATION, limit: float | None = None,
          fraction: float = 0.5, log=print) -> dict:
    """Build and simulate the saturated chain; the times of each step (s).

    The force limit is `limit` (N) or `fraction` times the peak command of
    the unsaturated loop on the same record (that linear run untimed). For
    n < 20,000 the actuator stories and sensor floors are scaled.
    """
    import modalctl as mc
    from modalctl.excitation.ground_motion import band_limited_white_noise

    stories, floors = _scaled(STORIES, n), _scaled(FLOORS, n)
    motion = band_limited_white_noise(0.0159, 10.0, duration, DT, seed=0)
    times = {}
    t = time.perf_counter()
    b = mc.shear_building(MASS, story_stiffness(n), n=n, damping=mc.modal_damping(0.02),
                          actuators=mc.interstory_actuators(n, stories))
    times["structure"] = time.perf_counter() - t
    t = time.perf_counter()
    # IMSC: three actuators allocate the three modal forces exactly (MIMSC's
    # least-squares allocation leaves a spillover index of 8e5 here)
    c = mc.imsc(b, 3, Q=[57.2, 1.0], R=2.0)
    times["IMSC design (modal analysis)"] = time.perf_counter() - t
    t = time.perf_counter()
    # noisier sensors (a lower-gain filter): with 1e-6 or 1e-2 the observation
    # and control spillover of the modes near 30-40 Hz destabilise the loop
    S = mc.sensors(b, [f"a[{i}]" for i in floors], NOISE)
    kf = mc.kalman_filter(c, S, S0=0.0159, process_noise=1e-3)
    times["sensors + Kalman filter"] = time.perf_counter() - t
    act = mc.first_order_actuator(0.01)
    if limit is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mc.ModalctlWarning)
            lin = mc.simulate(mc.closed_loop(b, c, estimator=kf, actuator=act,
                                             n_modes=min(n, N_MODES)), motion)
        limit = fraction * float(np.abs(lin.group("u_cmd")).max())
    t = time.perf_counter()
    loop = mc.closed_loop(b, c, estimator=kf, actuator=act, force_limit=limit,
                          n_modes=min(n, N_MODES))
    times["closed_loop"] = time.perf_counter() - t
    t = time.perf_counter()
    res = mc.simulate(loop, motion)
    times["simulate"] = time.perf_counter() - t
    total = sum(times.values())          # the linear run for the limit left out
    log(f"  chain n={n}: " + ", ".join(f"{k} {v:.3f} s" for k, v in times.items())
        + f"; total {total:.3f} s")
    return {"n": n, "stories": stories, "floors": floors, "limit": limit,
            "times": times, "total": total, "loop": type(loop).__name__,
            "n_modes": getattr(loop, "n_modes", None),
            "core": len(getattr(loop.linear, "core", ())) if hasattr(loop, "linear") else None,
            "time_saturated": np.asarray(res.time_saturated),
            "peak_u": np.abs(res.group("u")).max(axis=1),
            "steps": motion.time.size - 1, "duration": float(motion.time[-1]),
            "stable": loop.unstable_pole() is None,
            "top_mode_hz": float(np.max(loop.modal_model.omega)) / (2 * math.pi),
            "T1": 2 * math.pi / float(c.modal_model.omega[0])}


def chain_markdown(result: dict, machine: dict) -> str:
    """The RESULTS.md section of `chain`."""
    total = result["total"]
    met = "met" if total < CHAIN_TARGET else "NOT met"
    lines = [CHAIN_SECTION, "",
             f"Run: {machine.get('date', '')}, `python -m benchmarks --chain`, load "
             f"average {machine.get('load average (start)', '')} (2 cores shared: times "
             f"are indicative). A uniform shear chain of n = {result['n']:,} floors "
             f"({MASS:g} kg each, story stiffness for T1 = {PERIOD:g} s; computed T1 = "
             f"{result['T1']:.4f} s), 2 % modal damping, interstory actuators at stories "
             f"{', '.join(map(str, result['stories']))}, accelerometers at floors "
             f"{', '.join(map(str, result['floors']))} (noise {NOISE:g} (m/s^2)^2 s), IMSC "
             f"R = 3 (Q = [57.2, 1], R = 2, pinv allocation), Kalman filter (S0 = 0.0159, process "
             f"noise 1e-3), first-order actuators tau = 0.01 s, force limit "
             f"{result['limit']:.4g} N (half the unsaturated loop's peak command), "
             f"{result['duration']:g} s of band-limited white noise ({result['steps']} "
             f"steps of {DT} s). `closed_loop(...)` returns a {result['loop']}"
             + (f" ({result['n_modes']} evaluation modes up to "
                f"{result['top_mode_hz']:.1f} Hz, static correction; "
                f"{'stable' if result['stable'] else 'NOT stable'} without the limits)"
                if result.get("n_modes") else "")
             + f"; time_saturated (s): "
             f"{', '.join(f'{x:.2f}' for x in result['time_saturated'])}; peak applied "
             f"forces (N): {', '.join(f'{x:.4g}' for x in result['peak_u'])}.", "",
             "| step | time |", "|---|---:|"]
    for k, v in result["times"].items():
        lines.append(f"| {k} | {v:.3f} s |")
    lines += [f"| **build + simulate** | **{total:.3f} s** |", "",
              f"Target: build and simulate in under {CHAIN_TARGET:g} s: {met}.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    """``python -m benchmarks --chain [--n N] [--no-write]``."""
    from . import _write_switch_section, machine_info
    parser = argparse.ArgumentParser(prog="python -m benchmarks --chain")
    parser.add_argument("--n", type=int, default=20_000)
    parser.add_argument("--output", type=Path,
                        default=Path(__file__).resolve().parent / "RESULTS.md")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    machine = machine_info()
    section = chain_markdown(chain(args.n), machine)
    print(section)
    if not args.no_write:
        _write_switch_section(args.output, section, CHAIN_SECTION)
        print(f"wrote {args.output}")
    return 0
