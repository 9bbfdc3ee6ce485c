"""Compute time and accuracy of the ``ik``, ``screw`` and ``hybrid`` strategies.

Plans ``problems/paper_line.toml`` with each strategy in one process (one
warm-up call each, then ``--repeat`` timed calls; the median and the minimum
of ``stats.compute_time_s`` are reported), then the same problem with a 0.01 s
step and a 1e-9 m error threshold (5001 points); then the hybrid strategy on
the seams given by their geometry (``problems/seams``: a line, arcs, the blended
polyline, the measured seam), its cost per step and where the time goes (the
start by IK, the seam path's evaluation, the compiled steps, the FK metrics).
Prints the tables (plain text, or Markdown with ``--markdown``), the paper's
timings for comparison and the targets with a pass/fail word each; ``--save``
also writes the rows as JSON to ``benchmarks/results/strategies.json``.

Usage: ``python benchmarks/strategies.py [--repeat N] [--markdown] [--save]``
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tables import format_table  # benchmarks/tables.py: the scripts run from this folder

REPO = Path(__file__).resolve().parents[1]
PROBLEM = REPO / "problems" / "paper_line.toml"
RESULTS = REPO / "benchmarks" / "results" / "strategies.json"
STRATEGIES = ("ik", "screw", "hybrid")

FINE_STEP = 0.01  # [s]
FINE_THRESHOLD = 1e-9  # [m]
FINE_POINTS = 5001

PAPER_TIMES_S = {"ik": 4.8723, "screw": 1.4029, "hybrid": 1.6356}
"""The paper's compute times for its simulation [s]."""

SEAMS = ("line_y_work_angle", "arc_work_angle", "pipe_half_circle", "l_polyline", "measured_seam")
"""The hybrid's seam kinds (problems/seams); the first is the line the others compare with."""
ARC_STEP_TARGET = 1.5  # the hybrid's cost per step on an arc ≤ 1.5 × the line's
ARC = "arc_work_angle"

HYBRID_RATIO_TARGET = 0.15  # hybrid median ≤ 0.15 × ik median (paper_line)
FINE_HYBRID_TARGET_S = 11e-3  # 5001-point hybrid median [s]

HEADER = (
    "row set",
    "strategy",
    "status",
    "points",
    "median [ms]",
    "min [ms]",
    "ratio to ik",
    "max pos. error [µm]",
    "RMS pos. error [µm]",
    "max orient. error [rad]",
    "IK calls",
    "max corr. jump [µm]",
)


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of this script."""
    parser = argparse.ArgumentParser(
        description="Time the ik, screw and hybrid strategies on problems/paper_line.toml."
    )
    parser.add_argument(
        "--repeat", type=int, default=7, help="timed calls per strategy (default: 7)"
    )
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    parser.add_argument(
        "--save", action="store_true", help=f"write the rows as JSON to {RESULTS.relative_to(REPO)}"
    )
    return parser


def row_sets() -> list[tuple[str, Any]]:
    """(label, problem) pairs: paper_line as bundled, and with the fine step and threshold."""
    from mwr_opt.problem import load_problem

    problem = load_problem(PROBLEM)
    fine = problem.with_values(
        {"planner.step": FINE_STEP, "planner.error_threshold": FINE_THRESHOLD}
    )
    return [
        (
            f"{problem.name} (step {problem.planner.step:g} s, threshold "
            f"{problem.planner.error_threshold:g} m)",
            problem,
        ),
        (f"{problem.name} (step {FINE_STEP:g} s, threshold {FINE_THRESHOLD:g} m)", fine),
    ]


def measure(label: str, problem: Any, strategy: str, repeat: int) -> dict[str, Any]:
    """Plan ``repeat`` + 1 times (the first is a warm-up) and collect times and stats."""
    from mwr_opt.strategies import plan

    plan(problem, strategy)
    solutions = [plan(problem, strategy) for _ in range(repeat)]
    times = [solution.stats.compute_time_s for solution in solutions]
    solution = solutions[-1]
    stats = solution.stats
    return {
        "row_set": label,
        "strategy": strategy,
        "status": solution.status.value,
        "points": stats.samples,
        "step_s": problem.planner.step,
        "error_threshold_m": problem.planner.error_threshold,
        "median_time_s": statistics.median(times),
        "min_time_s": min(times),
        "times_s": times,
        "max_position_error_m": stats.max_position_error_m,
        "rms_position_error_m": stats.rms_position_error_m,
        "max_orientation_error_rad": stats.max_orientation_error_rad,
        "ik_calls": stats.ik_calls,
        "max_correction_jump_m": stats.max_correction_jump_m,
    }


def add_ratios(rows: list[dict[str, Any]]) -> None:
    """Set each row's ``ratio_to_ik``: its median time over the ik median of its row set."""
    ik = {row["row_set"]: row["median_time_s"] for row in rows if row["strategy"] == "ik"}
    for row in rows:
        row["ratio_to_ik"] = row["median_time_s"] / ik[row["row_set"]]


SEAM_HEADER = (
    "seam",
    "kind",
    "torch",
    "steps",
    "median [ms]",
    "per step [µs]",
    "ratio to the line",
    "start [ms]",
    "seam path [ms]",
    "stepping [ms]",
    "evaluation [ms]",
    "max pos. error [µm]",
    "max torch error [rad]",
)


def measure_seam(name: str, repeat: int) -> dict[str, Any]:
    """The hybrid on ``problems/seams/<name>.toml``: median time, per step and by phase."""
    from mwr_opt.problem import load_problem
    from mwr_opt.strategies import plan

    problem = load_problem(REPO / "problems" / "seams" / f"{name}.toml")
    plan(problem, "hybrid")
    solutions = [plan(problem, "hybrid") for _ in range(repeat)]
    times = [solution.stats.compute_time_s for solution in solutions]
    middle = sorted(range(repeat), key=lambda k: times[k])[repeat // 2]
    solution = solutions[middle]
    steps = solution.stats.samples - 1
    phases = solution.stats.phase_times_s
    torch = problem.torch
    return {
        "seam": name,
        "kind": problem.seam.kind,
        "torch": "vertical"
        if torch.travel_angle == torch.work_angle == 0.0
        else f"α {torch.travel_angle:.3g}, β {torch.work_angle:.3g} rad",
        "status": solution.status.value,
        "steps": steps,
        "median_time_s": statistics.median(times),
        "per_step_s": (phases["seam path"] + phases["stepping"]) / steps,
        "phases_s": phases,
        "max_position_error_m": solution.stats.max_position_error_m,
        "max_orientation_error_rad": solution.stats.max_orientation_error_rad,
    }


def _seam_cells(row: dict[str, Any], line: dict[str, Any]) -> tuple[str, ...]:
    phases = row["phases_s"]
    return (
        row["seam"],
        row["kind"],
        row["torch"],
        str(row["steps"]),
        f"{row['median_time_s'] * 1e3:.3f}",
        f"{row['per_step_s'] * 1e6:.3f}",
        f"{row['per_step_s'] / line['per_step_s']:.3f}",
        *(f"{phases.get(name, 0.0) * 1e3:.3f}" for name in ("start", "seam path", "stepping")),
        f"{phases['evaluation'] * 1e3:.3f}",
        f"{row['max_position_error_m'] * 1e6:.4g}",
        f"{row['max_orientation_error_rad']:.3g}",
    )


def _cells(row: dict[str, Any]) -> tuple[str, ...]:
    return (
        row["row_set"],
        row["strategy"],
        row["status"],
        str(row["points"]),
        f"{row['median_time_s'] * 1e3:.3f}",
        f"{row['min_time_s'] * 1e3:.3f}",
        f"{row['ratio_to_ik']:.4f}",
        f"{row['max_position_error_m'] * 1e6:.4g}",
        f"{row['rms_position_error_m'] * 1e6:.4g}",
        f"{row['max_orientation_error_rad']:.3g}",
        str(row["ik_calls"]),
        f"{row['max_correction_jump_m'] * 1e6:.4g}",
    )


def table(rows: list[dict[str, Any]], markdown: bool) -> str:
    """The rows as an aligned plain-text table or as a Markdown table."""
    return format_table(HEADER, [_cells(row) for row in rows], 3, markdown)


def targets(rows: list[dict[str, Any]], coarse: str, fine: str) -> list[tuple[str, bool, str]]:
    """(target, passed, measured) for the two targets, from the measured rows."""
    by = {(row["row_set"], row["strategy"]): row for row in rows}
    hybrid, fine_hybrid = by[coarse, "hybrid"], by[fine, "hybrid"]
    ratio_ok = (
        hybrid["status"] == "complete"
        and hybrid["ratio_to_ik"] <= HYBRID_RATIO_TARGET
        and hybrid["max_position_error_m"] <= hybrid["error_threshold_m"]
    )
    fine_ok = (
        fine_hybrid["status"] == "complete"
        and fine_hybrid["points"] == FINE_POINTS
        and fine_hybrid["median_time_s"] <= FINE_HYBRID_TARGET_S
        and fine_hybrid["max_position_error_m"] <= FINE_THRESHOLD
    )
    return [
        (
            f"hybrid median ≤ {HYBRID_RATIO_TARGET:g} × ik median at max error ≤ threshold "
            f"({hybrid['error_threshold_m']:g} m)",
            ratio_ok,
            f"{hybrid['ratio_to_ik']:.4f} × ik, max error {hybrid['max_position_error_m']:.4g} m",
        ),
        (
            f"{FINE_POINTS}-point hybrid median ≤ {FINE_HYBRID_TARGET_S * 1e3:g} ms at max "
            f"error ≤ {FINE_THRESHOLD:g} m",
            fine_ok,
            f"{fine_hybrid['median_time_s'] * 1e3:.3f} ms, {fine_hybrid['points']} points, "
            f"max error {fine_hybrid['max_position_error_m']:.4g} m",
        ),
    ]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; return 0 (the targets are reported, not enforced)."""
    args = build_parser().parse_args(argv)
    if args.repeat < 1:
        build_parser().error("--repeat must be at least 1")
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    from mwr_opt import __version__

    sets = row_sets()
    rows = [measure(label, problem, s, args.repeat) for label, problem in sets for s in STRATEGIES]
    add_ratios(rows)

    print(
        f"Strategies on {PROBLEM.relative_to(REPO)}: median (and min) of stats.compute_time_s "
        f"over {args.repeat} calls after one warm-up; errors over the seam samples."
    )
    print()
    print(table(rows, args.markdown))
    print()
    ik = PAPER_TIMES_S["ik"]
    paper = " : ".join(f"{name} {PAPER_TIMES_S[name]:.4f} s" for name in STRATEGIES)
    ratios = " : ".join(f"{PAPER_TIMES_S[name] / ik:.3g}" for name in STRATEGIES)
    coarse_label, fine_label = (label for label, _ in sets)
    measured = {
        row["strategy"]: row["ratio_to_ik"] for row in rows if row["row_set"] == coarse_label
    }
    ours = " : ".join(f"{measured[name]:.3g}" for name in STRATEGIES)
    bullet = "- " if args.markdown else "  "
    print("Paper's anchor (its simulation of the same seam):")
    print(f"{bullet}{paper}; ratios {ratios}")
    print(f"{bullet}measured ratios here (ik : screw : hybrid, first row set): {ours}")
    print()
    print("Targets:")
    for text, passed, value in targets(rows, coarse_label, fine_label):
        print(f"{bullet}{'PASS' if passed else 'FAIL'}  {text}: measured {value}")

    seam_rows = [measure_seam(name, args.repeat) for name in SEAMS]
    line, arc = seam_rows[0], next(row for row in seam_rows if row["seam"] == ARC)
    print()
    print(
        "The hybrid on the seams given by their geometry (problems/seams): time per step is "
        "(seam path + stepping) / steps, of the median call."
    )
    print()
    print(
        format_table(SEAM_HEADER, [_seam_cells(row, line) for row in seam_rows], 3, args.markdown)
    )
    ratio = arc["per_step_s"] / line["per_step_s"]
    seam_target = (
        f"hybrid cost per step on an arc ({ARC}) ≤ {ARC_STEP_TARGET:g} × the line's "
        f"({line['seam']})",
        arc["status"] == "complete" and ratio <= ARC_STEP_TARGET,
        f"{ratio:.3f} ×",
    )
    print()
    verdict = "PASS" if seam_target[1] else "FAIL"
    print(f"{bullet}{verdict}  {seam_target[0]}: measured {seam_target[2]}")

    if args.save:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        data = {
            "benchmark": "strategies",
            "problem": str(PROBLEM.relative_to(REPO)),
            "repeat": args.repeat,
            "package_version": __version__,
            "python": platform.python_version(),
            "machine": platform.machine(),
            "paper_times_s": PAPER_TIMES_S,
            "targets": [
                {"target": text, "passed": passed, "measured": value}
                for text, passed, value in targets(rows, coarse_label, fine_label)
            ],
            "rows": rows,
            "seam_rows": seam_rows,
            "seam_target": {
                "target": seam_target[0],
                "passed": seam_target[1],
                "measured": seam_target[2],
            },
        }
        RESULTS.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        print(f"\nwrote {RESULTS.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
