"""The weld NLP alone: the reduced formulation against the full one it replaced.

On ``paper_line`` (a vertical torch: θ1 is the redundancy the NLP may use) with
``planner.step`` = 0.05 s (a 1001-sample hybrid reference path, enough knots) and
``planner.nlp_segments`` = 100 and 500, both objectives, and with ``--problems``
also the other problems at their own settings. For each case the full NLP
(:func:`mwr_opt.nlp_full.solve_weld_nlp`, "before") and the reduced one
(:func:`mwr_opt.nlp.solve_weld_nlp`, "after") are built and solved once (the
warm-up: solver builds are cached per process), then solved ``--repeat`` times
each, alternating, so that both see the same load on the shared machine.
Reported: the wall time of the whole call (inputs, solve, result) [ms], min and
median, IPOPT's iterations (all rounds of the screened solve; 0 for the closed
form), the ratio of the medians, and the answers' differences: the weld speed
(relative), the segments' fastest speeds ``(1 + margin)·speed`` (the largest
relative difference) and the knots (the largest difference [m, rad]), each against
the full formulation converged to the reduced one's IPOPT tolerance
(``nlp.TOLERANCE``, one more untimed solve: at its shipped 1e-9 the full NLP's
min_time segments on long_seam_y are 2e-5 from their converged speeds, see
docs/pipeline.md). "iterations after" is 0 where no solver ran: the closed form
(``fixed``) or a start certified a strict local minimum (paper_line).

Prints a plain-text table (Markdown with ``--markdown``) and the targets
(≤ 50 ms at 500 segments, ≤ 10 ms at 100, both objectives, the answers within
1e-6 relative) with a pass/fail word each, from the measured numbers.

Usage: ``python benchmarks/nlp.py [--repeat N] [--markdown] [--problems]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tables import format_table  # benchmarks/tables.py: the scripts run from this folder

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "problems" / "paper_line.toml"
STEP = 0.05  # [s]: a 1001-sample reference path on paper_line
SEGMENTS = (100, 500)
OBJECTIVES = ("track", "min_time")
TARGETS_S = {100: 10e-3, 500: 50e-3}
ANSWER_TOLERANCE = 1e-6
OTHER_PROBLEMS = (
    "long_seam_y",
    "vertical_seam",
    "diagonal_seam",
    "seams/arc_work_angle",
    "seams/line_y_work_angle",
)

HEADER = (
    "problem",
    "segments",
    "objective",
    "before min [ms]",
    "before median [ms]",
    "after min [ms]",
    "after median [ms]",
    "before / after",
    "iterations before",
    "iterations after",
    "speed rel",
    "fastest rel",
    "q diff",
)


def _case(problem: Any) -> tuple[Any, ...]:
    """(problem, path, speed, guess arc, guess q): the NLP's arguments as the pipeline's."""
    from mwr_opt.start import started
    from mwr_opt.strategies.reference import reference_path

    ready = started(problem)  # the start found by IK where the file leaves it out
    problem, path, speed = ready.problem, ready.path, problem.seam.speed
    reference = reference_path(problem, path, speed).tracked
    return problem, path, speed, speed * reference.t, reference.q


def _timed(solve: Callable[..., Any], args: tuple[Any, ...], objective: str) -> tuple[Any, float]:
    started = time.perf_counter()
    result = solve(*args, objective)
    return result, time.perf_counter() - started


def measure(name: str, problem: Any, objective: str, repeat: int) -> dict[str, Any]:
    """One row: before and after, alternating, on the same arguments."""
    from mwr_opt import nlp, nlp_full

    args = _case(problem)
    solvers = {"before": nlp_full.solve_weld_nlp, "after": nlp.solve_weld_nlp}
    results = {key: _timed(solve, args, objective)[0] for key, solve in solvers.items()}
    times: dict[str, list[float]] = {key: [] for key in solvers}
    for _ in range(repeat):
        for key, solve in solvers.items():
            results[key], elapsed = _timed(solve, args, objective)
            times[key].append(elapsed)
    before, after = results["before"], results["after"]
    converged = nlp_full.solve_weld_nlp(*args, objective, tolerance=nlp.TOLERANCE)
    fastest_converged = (1 + converged.margin) * converged.speed
    fastest_after = (1 + after.margin) * after.speed
    return {
        "problem": name,
        "segments": len(after.qd),
        "objective": objective,
        "before_min_s": min(times["before"]),
        "before_median_s": statistics.median(times["before"]),
        "after_min_s": min(times["after"]),
        "after_median_s": statistics.median(times["after"]),
        "iterations_before": before.iterations,
        "iterations_after": after.iterations,
        "speed_rel": abs(after.speed / converged.speed - 1),
        "fastest_rel": float(np.max(np.abs(fastest_after / fastest_converged - 1))),
        "q_diff": float(np.max(np.abs(after.q - converged.q))),
    }


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.2f}"


def _cells(row: dict[str, Any]) -> list[str]:
    return [
        row["problem"],
        str(row["segments"]),
        row["objective"],
        _ms(row["before_min_s"]),
        _ms(row["before_median_s"]),
        _ms(row["after_min_s"]),
        _ms(row["after_median_s"]),
        f"{row['before_median_s'] / row['after_median_s']:.1f}",
        str(row["iterations_before"]),
        str(row["iterations_after"]),
        f"{row['speed_rel']:.1e}",
        f"{row['fastest_rel']:.1e}",
        f"{row['q_diff']:.1e}",
    ]


def targets(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The targets' lines, each with pass or FAIL from the measured paper_line rows."""
    lines = []
    for row in rows:
        if row["problem"] != "paper_line":
            continue
        target = TARGETS_S[row["segments"]]
        word = "pass" if row["after_median_s"] <= target else "FAIL"
        lines.append(
            f"{word}: paper_line {row['segments']} segments {row['objective']}: median "
            f"{_ms(row['after_median_s'])} ms (target ≤ {_ms(target)} ms)"
        )
    worst = max(max(row["speed_rel"], row["fastest_rel"]) for row in rows)
    word = "pass" if worst <= ANSWER_TOLERANCE else "FAIL"
    lines.append(f"{word}: answers within {ANSWER_TOLERANCE:g} relative (worst {worst:.1e})")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="timed solves of each (7)")
    parser.add_argument("--markdown", action="store_true", help="print Markdown tables")
    parser.add_argument("--problems", action="store_true", help="the other problems too")
    options = parser.parse_args(argv)
    if options.repeat < 1:
        parser.error("--repeat must be at least 1")

    from mwr_opt.problem import load_problem

    base = load_problem(PAPER)
    rows = []
    for segments in SEGMENTS:
        problem = base.with_values({"planner.step": STEP, "planner.nlp_segments": segments})
        for objective in OBJECTIVES:
            rows.append(measure("paper_line", problem, objective, options.repeat))
    if options.problems:
        for name in OTHER_PROBLEMS:
            problem = load_problem(REPO / "problems" / f"{name}.toml")
            for objective in OBJECTIVES:
                rows.append(measure(name, problem, objective, options.repeat))
    print(format_table(HEADER, [_cells(row) for row in rows], 3, options.markdown))
    print()
    print("\n".join(targets(rows)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
