"""Servo trajectory duration against TOPP-RA's retimed duration, every problem, both objectives.

For every problem in ``problems/*.toml`` and both objectives (``track``,
``min_time``): ``plan(problem, "optimal", objective=...)``, then from
the solution's ``retimed`` and ``servo`` parts the TOPP-RA and Ruckig durations,
their ratio and the servo samples. The retimed path, retimed again from the
solution's knots, is interpolated once more for the number of Ruckig pieces
(the same servo duration) and in one piece under the tightest bounds of the
whole path (``interpolate_path(..., most_pieces=1)``), for comparison. The
interpolation time per servo cycle is that of the one plan
(``benchmarks/pipeline.py`` reports medians).

Usage: ``python benchmarks/servo.py [--markdown]``
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tables import format_table  # benchmarks/tables.py: the scripts run from this folder

REPO = Path(__file__).resolve().parents[1]
PROBLEMS = REPO / "problems"
OBJECTIVES = ("track", "min_time")

HEADER = (
    "problem",
    "objective",
    "TOPP-RA [s]",
    "servo [s]",
    "servo / TOPP-RA",
    "one piece [s]",
    "pieces",
    "servo samples",
    "interpolation [µs/cycle]",
)


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of this script."""
    parser = argparse.ArgumentParser(
        description="Servo (Ruckig) against retimed (TOPP-RA) durations on problems/*.toml."
    )
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    return parser


def measure(path: Path, objective: str) -> dict[str, Any]:
    """One plan of ``path`` with ``objective``: a row, or one with ``skipped``."""
    import numpy as np

    from mwr_opt.errors import MwrError
    from mwr_opt.interpolate import interpolate_path
    from mwr_opt.problem import load_problem
    from mwr_opt.retime import retime
    from mwr_opt.strategies import plan

    problem = load_problem(path)
    row: dict[str, Any] = {"problem": problem.name, "objective": objective}
    try:
        solution = plan(problem, "optimal", objective=objective)
    except MwrError as error:
        return {**row, "skipped": f"{type(error).__name__}: {error}"}
    if not solution.complete:
        return {**row, "skipped": f"{solution.status.value}: {solution.message}"}
    speed = solution.weld.speed_m_s
    arc = np.linalg.norm(solution.tcp_position - solution.tcp_position[0], axis=1)
    retimed = retime(arc, solution.q, problem.limits, speed)
    period = problem.planner.servo_period
    again = interpolate_path(retimed, problem.limits, period, speed)
    single = interpolate_path(retimed, problem.limits, period, speed, most_pieces=1)
    if abs(again.t[-1] - solution.servo.duration_s) > 1e-9:
        return {**row, "skipped": "retimed again from the knots, the path is not the pipeline's"}
    return {
        **row,
        "retimed_s": solution.retimed.duration_s,
        "servo_s": solution.servo.duration_s,
        "single_s": float(single.t[-1]),
        "pieces": len(again.piece_bounds),
        "samples": solution.servo.samples,
        "per_cycle_s": solution.stats.phase_times_s["interpolation"] / solution.servo.samples,
    }


def cells(row: dict[str, Any]) -> tuple[str, ...]:
    """One row of the table."""
    return (
        row["problem"],
        row["objective"],
        f"{row['retimed_s']:.3f}",
        f"{row['servo_s']:.3f}",
        f"{row['servo_s'] / row['retimed_s']:.3f}",
        f"{row['single_s']:.3f}",
        str(row["pieces"]),
        str(row["samples"]),
        f"{row['per_cycle_s'] * 1e6:.2f}",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Print the table; return 0."""
    args = build_parser().parse_args(argv)
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    rows = [measure(path, o) for path in sorted(PROBLEMS.glob("*.toml")) for o in OBJECTIVES]
    planned = [row for row in rows if "skipped" not in row]
    print(format_table(HEADER, [cells(row) for row in planned], 2, args.markdown))
    for row in rows:
        if "skipped" in row:
            bullet = "- " if args.markdown else "  "
            print(f"{bullet}skipped {row['problem']} ({row['objective']}): {row['skipped']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
