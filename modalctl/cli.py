"""Command-line interface: ``modalctl reproduce`` and ``modalctl design``.

``modalctl reproduce --out DIR`` runs the paper's examples end to end and
writes ``DIR/report.md`` and ``DIR/report.html`` (see `modalctl.reproduce`).
``modalctl design MODEL.toml`` designs the controllers a design file asks
for and prints the gains, the spillover report and the closed-loop modes
(format: ``docs/design-file.md``); ``--out DIR`` also writes a report.
"""

from __future__ import annotations

import argparse
import sys
import warnings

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
                     help="white-noise realisations for Table 1 (default 20)")
    rep.add_argument("--quiet", action="store_true", help="no progress lines")

    des = sub.add_parser(
        "design", help="design controllers from a TOML design file",
        description="Read a design file (docs/design-file.md), print the gains, "
                    "the spillover report and the closed-loop modes.")
    des.add_argument("model", metavar="MODEL.toml", help="the design file")
    des.add_argument("--out", metavar="DIR",
                     help="also write report.md and report.html to DIR")
    des.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser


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
        printed to stderr), 2 for a usage error.
    """
    parser = _parser()
    args = parser.parse_args(argv)
    if args.version:
        from .report import _versions
        for name, ver in _versions().items():
            print(f"{name} {ver}")
        return 0
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    import matplotlib
    matplotlib.use("Agg")      # the commands write files; never open a window
    try:
        if args.command == "reproduce":
            return _reproduce(args)
        return _design(args)
    except (ValueError, OSError) as exc:
        # Bad input (file, record, design) is reported, not traced back.
        print(f"modalctl {args.command}: error: {exc}", file=sys.stderr)
        return 1


def _reproduce(args) -> int:
    from .report import DEFAULT_SEEDS, reproduce
    record = None
    if args.record is not None:
        from .records import read_record
        record = read_record(args.record, dt=args.record_dt, units=args.record_units)
    elif args.record_dt is not None or args.record_units is not None:
        raise ValueError("--record-dt and --record-units need --record FILE")
    seeds = DEFAULT_SEEDS if args.seeds is None else args.seeds
    rep = reproduce(args.out, record=record, scale_record=not args.as_recorded,
                    seeds=seeds, progress=not args.quiet)
    print(f"{rep.markdown}\n{rep.html}")
    return 0


def _design(args) -> int:
    from .closed_loop import closed_loop
    from .design_file import _no_stationary_variance, load_design_file
    from .exceptions import ModalctlWarning
    from .frequency import h2_table, modal_damping_table
    from .modal_analysis import modal_analysis
    from .spillover import spillover

    design = load_design_file(args.model)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ModalctlWarning)
        controllers = design.design()
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    st = design.structure
    print(f"{design.name}: {st!r}")
    print(modal_analysis(st, normalization=design.normalization))
    systems = {"uncontrolled": closed_loop(st)}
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
            print(spillover(st, c, design.S0, f_max=design.f_max))
        cl = closed_loop(st, c)
        systems[kind] = cl
        print(modal_damping_table(cl, c))
    print()
    print(h2_table(systems, S0=design.S0))
    if args.out:
        from .report import design_report
        rep = design_report(design, args.out, progress=not args.quiet)
        print(f"\n{rep.markdown}\n{rep.html}")
    return 0


def _matrix(a) -> str:
    return "\n".join("  " + "  ".join(f"{x:12.5g}" for x in row) for row in a)


if __name__ == "__main__":
    sys.exit(main())
