"""Command-line interface: ``modalctl reproduce``, ``modalctl design``, ``modalctl study``.

``modalctl reproduce --out DIR`` runs the paper's examples end to end and
writes ``DIR/report.md`` and ``DIR/report.html`` (see `modalctl.reproduce`).
``modalctl design MODEL.toml`` designs the controllers a design file asks
for and prints the gains, the spillover report and the closed-loop modes
(format: ``docs/design-file.md``), with ``[sensors]`` the output-feedback
verdict of each design (estimator error poles, observation spillover,
stability of the loop with the estimator), and with ``[implementation]`` the
stability of each design's loop with its actuators, delay, sampling and force
limits; ``--out DIR`` also writes a report. ``modalctl study STUDY.toml --out
DIR`` runs a study file (format: ``docs/study-file.md``) and writes its
DataFrame (Parquet and CSV) and a report with its figures.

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

    stu = sub.add_parser(
        "study", help="run a study (designs x motions x structure samples) from a "
                      "TOML study file",
        description="Read a study file (docs/study-file.md), run every (design, "
                    "motion, structure sample) and write study.parquet, study.csv, "
                    "report.md and report.html (figures embedded) to --out; "
                    "an interrupted study resumes from its checkpoints in --out.")
    stu.add_argument("study", metavar="STUDY.toml", help="the study file")
    stu.add_argument("--out", required=True, metavar="DIR", help="output folder")
    stu.add_argument("--no-resume", action="store_true",
                     help="ignore the checkpoints of an earlier run of the same study")
    stu.add_argument("--quiet", action="store_true", help="no progress on stderr")
    stu.add_argument("--force", action="store_true",
                     help="overwrite a file at one of the study's own paths "
                          "(study.parquet, study.csv, report.md, report.html, its "
                          "figures) that modalctl did not write; other files are "
                          "never deleted")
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
        if args.command == "study":
            return _study(args)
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


def _study(args) -> int:
    from .io.study_file import load_study_file
    from .paper.study_report import study_output_dir, study_report, study_summary_table

    study_file = load_study_file(args.study)
    # The folder is locked from before the work until the data and the report
    # are published (a foreign file at one of the study's paths, another
    # run's lock: refused before the work starts). The checkpoints
    # .modalctl-study-<fingerprint>/ are written inside it meanwhile.
    with study_output_dir(args.out, args.force) as dest:
        df, suite, trade = _run_study(study_file, args.out, resume=not args.no_resume,
                                      progress=not args.quiet)
        rep = study_report(study_file, df, args.out, suite=suite, tradeoff=trade,
                           progress=not args.quiet, dest=dest)
    print(f"{study_file.name}: {len(df)} runs")
    print(study_summary_table(df))
    print(f"\n{Path(args.out) / 'study.parquet'}\n{Path(args.out) / 'study.csv'}\n"
          f"{rep.markdown}\n{rep.html}")
    return 0


def _run_study(study_file, out, *, resume: bool, progress: bool):
    """The study of a study file: (DataFrame, suite, tradeoff DataFrame or None).

    A scheduler address ``tcp://host:port`` connects a `distributed.Client`
    for the run (closed afterwards). A sweep of the uncertainty level runs
    one study per level, concatenated with the level in a ``cov`` column.
    """
    from .analysis.study import FORCE_METRICS, RESPONSE_METRICS, StudyOptions, study
    from .io.study_file import DesignFileError
    try:
        options = StudyOptions.from_mapping(study_file.options)
    except (ValueError, TypeError) as exc:
        raise DesignFileError(f"{study_file.path}: [options] {exc}") from None
    keep = study_file.metrics["keep"]
    known = RESPONSE_METRICS + FORCE_METRICS
    bad = [m for m in keep or () if m not in known]
    if bad:
        raise DesignFileError(f"{study_file.path}: [metrics] keep: unknown metric "
                              f"{bad[0]!r} (the metrics are {', '.join(known)})")
    controllers = study_file.controllers()
    suite = study_file.suite()
    scheduler, client = study_file.scheduler, None
    if scheduler.startswith("tcp://"):
        from distributed import Client
        client = Client(scheduler)
        scheduler = client
    try:
        levels = study_file.uncertainties() or [None]
        swept = study_file.swept_cov
        frames = []
        for k, u in enumerate(levels):
            if progress and len(levels) > 1:
                print(f"modalctl study: uncertainty level {k + 1}/{len(levels)}: "
                      f"{u.describe(study_file.structure)}", file=sys.stderr)
            df = study(study_file.structure, controllers, suite, uncertainty=u,
                       options=options,
                       metrics=None if keep is None else list(keep),
                       roof=study_file.metrics["roof"], scheduler=scheduler, out=out,
                       resume=resume, batch_size=study_file.batch_size,
                       progress=progress, noise_seed=study_file.noise_seed)
            if swept is not None:
                df.insert(len(df.columns), "cov", getattr(u, swept))
            frames.append(df)
        df = _concat(frames)
        trade = None
        if study_file.tradeoff is not None:
            from .analysis.tuning import tradeoff
            spec = study_file.tradeoff
            trade = tradeoff(study_file.structure, list(spec["kinds"]),
                             {k: list(w) for k, w in spec["weights"].items()}, suite,
                             statistic=spec["statistic"], options=options,
                             scheduler=scheduler,
                             design_weights=study_file.tradeoff_weights() or None)
    finally:
        if client is not None:
            client.close()
    return df, suite, trade


def _concat(frames):
    """One DataFrame of the studies of a sweep (the first one's attrs, with
    every fingerprint)."""
    if len(frames) == 1:
        return frames[0]
    import pandas as pd
    attrs = dict(frames[0].attrs)
    df = pd.concat(frames, ignore_index=True)
    attrs["fingerprint"] = ",".join(str(f.attrs.get("fingerprint", "")) for f in frames)
    df.attrs = attrs
    return df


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
