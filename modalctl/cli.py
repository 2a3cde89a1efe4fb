"""Command-line interface: ``modalctl reproduce`` and ``modalctl design``.

``modalctl reproduce --out DIR`` runs the paper's examples end to end and
writes ``DIR/report.md`` and ``DIR/report.html`` (see `modalctl.reproduce`).
``modalctl design MODEL.toml`` designs the controllers a design file asks
for and prints the gains, the spillover report and the closed-loop modes
(format: ``docs/design-file.md``), with ``[sensors]`` the output-feedback
verdict of each design (estimator error poles, observation spillover,
stability of the loop with the estimator), and with ``[implementation]`` the
stability of each design's loop with its actuators, delay, sampling and force
limits; ``--out DIR`` also writes a report.

Exit status: 0 success; 1 invalid input (a bad record, design file or
option value; the message is printed); 2 usage error, or the output folder
cannot be written safely: a file at one of the report's paths was not
written by modalctl (``--force`` overwrites it), or another run holds the
folder's lock; 130 interrupted (Ctrl-C). Output-folder rules:
``docs/errors.md`` (CLI section).

`main` changes no process-wide state: it does not select a matplotlib
backend (the report draws on figures it owns) and does not touch the
warnings filters (warnings go through Python's normal mechanism to stderr).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="modalctl",
        description="Modal space control (IMSC, MIMSC of Fang, Li & Jeary 2003) "
                    "built on python-control.")
    parser.add_argument("--version", action="store_true",
                        help="print the versions of modalctl and its dependencies")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    rep = sub.add_parser(
        "reproduce", help="reproduce the paper's examples into a report",
        description="Run Examples 1 and 2 and the UCLA building of the paper and "
                    "write report.md and report.html (figures embedded) to --out.")
    rep.add_argument("--out", default="report", metavar="DIR",
                     help="output folder (default: report)")
    rep.add_argument("--record", metavar="FILE",
                     help="ground-motion record for the UCLA case (PEER .AT2, USGS "
                          ".smc or text; see modalctl.read_record); default a "
                          "clearly named synthetic substitute for Rinaldi")
    rep.add_argument("--record-dt", type=float, metavar="S",
                     help="time step (s) of a one-column text record")
    rep.add_argument("--record-units", metavar="UNITS",
                     help="acceleration units of a text record (e.g. g, m/s2, cm/s2)")
    rep.add_argument("--as-recorded", action="store_true",
                     help="use the record as it is, instead of scaling it to the "
                          "paper's PGA 0.58 g and keeping its first 15 s")
    rep.add_argument("--seeds", type=int, default=None, metavar="N",
                     help="white-noise realisations for Table 1 (default 100: "
                          "seeds 0-99)")
    rep.add_argument("--quiet", action="store_true", help="no progress lines")
    rep.add_argument("--force", action="store_true", help=_FORCE_HELP)

    des = sub.add_parser(
        "design", help="design controllers from a TOML design file",
        description="Read a design file (docs/design-file.md), print the gains, "
                    "the spillover report and the closed-loop modes, with "
                    "[sensors] the output-feedback verdict of each design, and "
                    "with [implementation] the stability of each design's loop "
                    "with its actuators, delay, sampling and force limits.")
    des.add_argument("model", metavar="MODEL.toml", help="the design file")
    des.add_argument("--out", metavar="DIR",
                     help="also write report.md and report.html to DIR")
    des.add_argument("--quiet", action="store_true", help="no progress lines")
    des.add_argument("--force", action="store_true", help=_FORCE_HELP)
    return parser


_FORCE_HELP = ("overwrite a file at one of the report's own paths (report.md, "
               "report.html, its figures) that modalctl did not write; other "
               "files are never deleted")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``modalctl`` console command.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 on success, 1 for invalid input (the message is
        printed to stderr), 2 for a usage error or an output folder that
        cannot be written safely (a foreign file at one of the report's
        paths, or another run's lock), 130 when interrupted (Ctrl-C).
    """
    from .io.output import OutputConflictError, OutputLockedError
    parser = _parser()
    args = parser.parse_args(argv)
    if args.version:
        from .paper.report import _versions
        for name, ver in _versions().items():
            print(f"{name} {ver}")
        return 0
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        if args.command == "reproduce":
            return _reproduce(args)
        return _design(args)
    except (OutputConflictError, OutputLockedError) as exc:
        # Not bad input: the folder holds something this run must not touch.
        print(f"modalctl {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, OSError) as exc:
        # Bad input (file, record, design) is reported, not traced back.
        print(f"modalctl {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        # The output folder is as it was before the run (staged writing).
        print(f"modalctl {args.command}: interrupted", file=sys.stderr)
        return 130


def _reproduce(args) -> int:
    from .paper.report import DEFAULT_SEEDS, reproduce
    record = None
    if args.record is not None:
        from .excitation.records import read_record
        try:
            record = read_record(args.record, dt=args.record_dt,
                                 units=args.record_units)
        except ValueError as exc:
            raise _with_cli_options(exc) from None
    elif args.record_dt is not None or args.record_units is not None:
        raise ValueError("--record-dt and --record-units need --record FILE")
    seeds = DEFAULT_SEEDS if args.seeds is None else args.seeds
    rep = reproduce(args.out, record=record, scale_record=not args.as_recorded,
                    seeds=seeds, progress=not args.quiet, force=args.force)
    print(f"{rep.markdown}\n{rep.html}")
    return 0


def _design(args) -> int:
    from .loop.closed_loop import closed_loop
    from .io.design_file import (_no_stationary_variance, implementation_check,
                                 load_design_file, output_feedback_check)
    from .analysis.damping_table import modal_damping_table
    from .analysis.h2 import h2_table
    from .model.modal_analysis import modal_analysis
    from .analysis.spillover import spillover

    design = load_design_file(args.model)
    if args.out:
        # Fail before the work on a folder the report cannot be written to
        # (a foreign report file, another run's lock); checked again on writing.
        from .paper.report import _output_dir
        with _output_dir(Path(args.out), args.force):
            pass
    # Warnings (spillover, stability, ...) reach stderr through Python's
    # normal mechanism: capturing them would change process-wide state.
    controllers = design.design()
    estimators = design.estimators(controllers)
    st = design.structure
    # the analysis covers design.evaluation_modes modes ([evaluation] modes):
    # all of them on a small model, the work bounded on a large one
    N = design.evaluation_modes
    few = N < st.n
    loop_opts = {"n_modes": N} if few else {}
    print(f"{design.name}: {st!r}")
    if few:
        print(f"evaluation: the first {N} of {st.n} modes ([evaluation] modes; the "
              f"closed loops add the static correction of the others)")
    print(modal_analysis(st, N if few else None, normalization=design.normalization))
    systems = {"uncontrolled": closed_loop(st, **loop_opts)}
    for kind, c in controllers.items():
        print()
        print(c)
        print("G1 (N/m), rows = actuators, columns = controlled modes:")
        print(_matrix(c.G1))
        print("G2 (N s/m):")
        print(_matrix(c.G2))
        why = _no_stationary_variance(c)
        if why is not None:
            print(f"spillover: cannot be computed: {why}")
        elif len(c.modes) < st.n:
            print(spillover(st, c, design.S0, f_max=design.f_max, n_modes=N))
        cl = closed_loop(st, c, **loop_opts)
        systems[kind] = cl
        print(modal_damping_table(cl, c))
        if kind in estimators:
            # the loop with the estimator: on the full structure when the
            # evaluation covers every mode, else on the N evaluation modes
            print(output_feedback_check(st, c, estimators[kind],
                                        N if few else None))
        if design.implementation is not None:
            # the loop as built: actuators, delay, sampling, force limits
            # (and the estimator, with [sensors]), always checked for stability
            check = implementation_check(design, kind, c, estimators.get(kind))
            print(check)
            _print_margins(design, kind, c, estimators.get(kind))
    print()
    try:
        print(h2_table(systems, S0=design.S0))
    except ValueError as exc:        # the stability policy: no stationary norm
        print(f"H2 norms: cannot be computed: {exc}")
    if args.out:
        from .paper.report import design_report
        rep = design_report(design, args.out, progress=not args.quiet,
                            force=args.force)
        print(f"\n{rep.markdown}\n{rep.html}")
    return 0


def _print_margins(design, kind: str, controller, estimator) -> None:
    """Print the disk and delay margins of a design with its implementation.

    The loop is broken at the actuator inputs (`loop_transfer`) with the
    design's estimator and the ``[implementation]`` options; a force limit
    is left out (margins are of the unsaturated loop) and says so. A margin
    that cannot be computed here (an unstable nominal loop) is printed as
    such, never raised.
    """
    from .analysis.margins import delay_margin, disk_margins
    from .loop.loop_transfer import loop_transfer
    options = dict(design.closed_loop_options())
    if not options:
        return
    limited = options.pop("force_limit", None) is not None
    note = " (of the unsaturated loop)" if limited else ""
    try:
        L = loop_transfer(controller.structure, controller, estimator=estimator, **options)
        dm = disk_margins(L)
        print(f"  {kind} margins{note}: disk margin {dm.disk_margin:.3g} (gain +-"
              f"{dm.gain_margin:.3g} dB, phase +-{dm.phase_margin:.3g} deg at "
              f"{dm.frequency:.4g} rad/s, all channels at once)")
        tau = delay_margin(L)
        print(f"  {kind} delay margin{note}: {tau.delay:.4g} s more delay at every "
              f"actuator (poles reach the axis at {tau.frequency:.4g} rad/s)")
    except (ValueError, NotImplementedError) as exc:
        print(f"  {kind} margins: not computed: {exc}")


def _with_cli_options(exc: ValueError) -> ValueError:
    """The same error, naming the command's options instead of `read_record`'s
    keyword arguments (``units=...`` is ``--record-units``)."""
    msg = re.sub(r"\bunits=(\.\.\.)?", "--record-units UNITS", str(exc))
    msg = re.sub(r"\bdt=(\.\.\.)?", "--record-dt S", msg)
    if msg == str(exc):
        return exc
    try:
        return type(exc)(msg)
    except TypeError:           # a subclass with another signature
        return ValueError(msg)


def _matrix(a) -> str:
    return "\n".join("  " + "  ".join(f"{x:12.5g}" for x in row) for row in a)


if __name__ == "__main__":
    sys.exit(main())
