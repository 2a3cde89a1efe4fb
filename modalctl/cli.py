"""Command-line interface: ``modalctl reproduce`` and ``modalctl design``."""

from __future__ import annotations

import argparse
import sys

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``modalctl`` console command."""
    parser = argparse.ArgumentParser(prog="modalctl", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="reproduce the paper's examples")
    rep.add_argument("--out", default="report", help="output folder")
    args = parser.parse_args(argv)
    if args.command == "reproduce":
        import modalctl
        b = modalctl.examples.six_story()
        print(modalctl.modal_analysis(b))
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
