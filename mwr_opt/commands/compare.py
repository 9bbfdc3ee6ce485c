"""``mwr-opt compare A B``: does solution A match the golden solution B within tolerances?

Prints ``equal``, or one line per differing quantity (what, the worst sample,
its time, the joint, actual vs golden and the difference); ``--json`` prints
``{"equal": ..., "differences": [...]}`` instead. Exit codes: 0 equal, 1
different, 2 a file is unreadable or not a valid solution (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import math

EXIT_EQUAL = 0
EXIT_DIFFERENT = 1


def _tolerance(text: str) -> float:
    """A finite number >= 0 (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return value


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Add the ``compare`` subparser."""
    from mwr_opt import testing as defaults  # light: numpy only

    parser = commands.add_parser(
        "compare",
        help="compare a solution with a golden one; exit 1 when they differ",
        description="Compare solution file ACTUAL with the golden solution file GOLDEN "
        "(.json or .npz, as written by 'mwr-opt plan --out') and list what differs beyond "
        "the tolerances: the quantity, the worst sample, its time, the joint or axis, the "
        "values and the difference. Exit code 0 when equal, 1 when they differ, 2 when a "
        "file is unreadable or invalid. docs/regression.md explains the default tolerances.",
    )
    parser.add_argument("actual", metavar="ACTUAL", help="solution file to check")
    parser.add_argument("golden", metavar="GOLDEN", help="the golden solution file")
    options = (
        ("--atol-position", "M", defaults.ATOL_POSITION, "TCP positions and errors [m]"),
        ("--atol-q", "RAD", defaults.ATOL_Q, "q and TCP angles [m for y, rad]"),
        ("--atol-qd", "RAD_S", defaults.ATOL_QD, "joint rates [m/s, rad/s]"),
        ("--atol-qdd", "RAD_S2", defaults.ATOL_QDD, "joint accelerations [m/s², rad/s²]"),
        ("--atol-time", "S", defaults.ATOL_TIME, "time stamps and durations [s]"),
        ("--rtol-stats", "REL", defaults.RTOL_STATS, "summary stats and margins (relative)"),
    )
    for flag, metavar, default, what in options:
        parser.add_argument(
            flag,
            type=_tolerance,
            default=default,
            metavar=metavar,
            help=f"tolerance of {what} (default {default:g})",
        )
    parser.add_argument(
        "--ignore-metadata",
        action="store_true",
        help="do not compare problem_hash and solver_settings",
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``mwr-opt compare``; return the exit code.

    Raises:
        SolutionError: a file is unreadable or invalid (``mwr-opt`` exits with 2).
    """
    from mwr_opt.solution import SolutionError, load_solution
    from mwr_opt.testing import compare_solutions, format_differences

    solutions = []
    for path in (args.actual, args.golden):
        try:
            solutions.append(load_solution(path))
        except SolutionError as error:  # keep the message on one line
            raise SolutionError(" ".join(str(error).split())) from error
    actual, golden = solutions
    differences = compare_solutions(
        actual,
        golden,
        atol_position=args.atol_position,
        atol_q=args.atol_q,
        atol_qd=args.atol_qd,
        atol_qdd=args.atol_qdd,
        atol_time=args.atol_time,
        rtol_stats=args.rtol_stats,
        check_metadata=not args.ignore_metadata,
    )
    if args.json:
        report = {
            "actual": args.actual,
            "golden": args.golden,
            "equal": not differences,
            "differences": [difference.to_dict() for difference in differences],
        }
        print(json.dumps(report, indent=2, ensure_ascii=False))
    elif differences:
        title = f"{args.actual} ({actual.problem_name}, {actual.strategy})"
        print(format_differences(differences, title, args.golden))
    else:
        print("equal")
    return EXIT_DIFFERENT if differences else EXIT_EQUAL
