"""The ``mwr-opt`` command line: ``main(argv)`` plus a separate argument parser.

Exit codes (stable, see README): 0 success; 1 the problem is valid but its
requested motion is not feasible; 2 invalid input (a named mwr-opt error).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from mwr_opt.errors import MwrError

EXIT_OK = 0
EXIT_INFEASIBLE = 1
EXIT_INVALID = 2


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mwr-opt`` and its subcommands."""
    parser = argparse.ArgumentParser(
        prog="mwr-opt", description="Plan welding motions for a mobile welding robot."
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    check = commands.add_parser(
        "check",
        help="validate a problem file and show the model at its start",
        description="Validate PROBLEM and print the D-H table, the start TCP pose, the "
        "linear-motion rates at the start and the Eq. 4 speed interval along the seam.",
    )
    check.add_argument("problem", help="problem file (TOML)")
    check.add_argument("--json", action="store_true", help="print JSON instead of text")
    return parser


def _run_check(args: argparse.Namespace) -> int:
    from mwr_opt.check import check_problem
    from mwr_opt.problem import load_problem

    report = check_problem(load_problem(args.problem))
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(report.to_text())
    return EXIT_OK if report.speed_feasible else EXIT_INFEASIBLE


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``mwr-opt`` with ``argv`` (default: the process arguments); return the exit code."""
    args = build_parser().parse_args(argv)
    runners = {"check": _run_check}
    try:
        return runners[args.command](args)
    except MwrError as error:
        print(f"mwr-opt {args.command}: error: {error}", file=sys.stderr)
        return EXIT_INVALID


if __name__ == "__main__":
    sys.exit(main())
