"""Compute time of the ``optimal`` pipeline by phase, and of the weld NLP alone.

1. Every problem in ``problems/*.toml`` whose ``optimal`` plan completes, in one
   process: one warm-up ``plan(problem, "optimal")``, then ``--repeat`` timed
   plans. Reported: the median of each phase of ``stats.phase_times_s``
   (reference, nlp, tracking, retime, interpolation, evaluation) and of
   ``stats.compute_time_s`` (end to end), the tracking steps (``len(solution.t)``),
   NLP segments and iterations, servo samples and the Ruckig time per servo
   cycle (interpolation time / servo samples).
2. ``plan(paper_line, "optimal")`` timed by the wall clock together with what its
   report and its save then need (so that work left lazy is not just moved):
   :func:`mwr_opt.report.plan_summary` and ``report_lines``, then
   ``Solution.save`` to an ``.npz`` (the servo samples as their compact form); the
   medians of ``--repeat`` rounds after one warm-up, each part and the sum.
3. The NLP alone (:func:`mwr_opt.nlp.solve_weld_nlp`) on ``paper_line`` with
   ``planner.step`` = 0.05 s (a 1001-sample hybrid guess) and
   ``planner.nlp_segments`` = 100 and 500, both objectives. "Cold" is the first
   solve of a new problem size: the solver cache is cleared first, so the
   CasADi/IPOPT build is included (the CasADi functions reported separately from the
   solve; the IPOPT solvers of the reduced NLP are built inside the first solve);
   "warm" is the median of ``--repeat`` further solves with the built solver.

Prints the tables (plain text, or Markdown with ``--markdown``) and the
targets with a pass/fail word each, computed from the measured numbers.

``--baseline BASE`` measures only item 2, here and in the checkout BASE (its own
package, run with this Python unless ``--python``), in ``--rounds`` alternating
rounds of one fresh process per side, so both sides see the same load on a
shared machine: the medians over the rounds of each side's medians, with the
servo stages (``interpolation``, ``servo_evaluation``) of the same plans.

Usage: ``python benchmarks/pipeline.py [--repeat N] [--markdown] [--baseline BASE
[--rounds N] [--python PYTHON]]``
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tables import format_table  # benchmarks/tables.py: the scripts run from this folder

REPO = Path(__file__).resolve().parents[1]
PROBLEMS = REPO / "problems"
PAPER = PROBLEMS / "paper_line.toml"
PHASES = (
    "reference",
    "nlp",
    "tracking",
    "retime",
    "interpolation",
    "servo_evaluation",
    "evaluation",
)

NLP_STEP = 0.05  # [s]: the reference has 1001 samples, enough knots for 500 segments
NLP_SEGMENTS = (100, 500)
NLP_OBJECTIVES = ("track", "min_time")

END_TO_END_TARGET_S = 0.1  # paper_line, optimal, median of stats.compute_time_s
WALL_TARGET_S = 30e-3  # paper_line, optimal: plan + report + save, median wall clock
RUCKIG_TARGET_S = 20e-6  # per servo cycle, every problem
NLP_WARM_TARGET_S = 50e-3  # warm solve with 500 segments, both objectives

PIPELINE_HEADER = (
    "problem",
    "objective",
    *(f"{phase} [ms]" for phase in PHASES),
    "end to end [ms]",
    "tracking steps",
    "NLP segments",
    "NLP iterations",
    "servo samples",
    "Ruckig [µs/cycle]",
)
WALL_HEADER = ("plan [ms]", "report [ms]", "save .npz [ms]", "plan + report + save [ms]")
NLP_HEADER = (
    "segments",
    "objective",
    "status",
    "iterations",
    "cold build [ms]",
    "cold solve [ms]",
    "warm solve median [ms]",
    "warm solve min [ms]",
    "warm call median [ms]",
)


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of this script."""
    parser = argparse.ArgumentParser(
        description="Time the optimal pipeline on problems/*.toml and the weld NLP alone."
    )
    parser.add_argument(
        "--repeat", type=int, default=3, help="timed calls per measurement (default: 3)"
    )
    parser.add_argument("--markdown", action="store_true", help="print Markdown tables")
    parser.add_argument(
        "--baseline", help="another checkout: the wall clock of plan + report + save, both sides"
    )
    parser.add_argument("--rounds", type=int, default=4, help="alternating rounds (default 4)")
    parser.add_argument("--python", help="the baseline's Python (default: this one)")
    return parser


# --------------------------------------------------------------------------- measurements


def measure_pipeline(path: Path, repeat: int) -> dict[str, Any]:
    """One warm-up plan and ``repeat`` timed plans of ``path``; a row, or one with ``skipped``."""
    from mwr_opt.errors import MwrError
    from mwr_opt.problem import load_problem
    from mwr_opt.strategies import plan

    problem = load_problem(path)
    row: dict[str, Any] = {"problem": problem.name, "objective": problem.planner.objective}
    try:
        warm_up = plan(problem, "optimal")
    except MwrError as error:
        return {**row, "skipped": f"{type(error).__name__}: {error}"}
    if not warm_up.complete:
        return {**row, "skipped": f"{warm_up.status.value}: {warm_up.message}"}
    solutions = [plan(problem, "optimal") for _ in range(repeat)]
    last = solutions[-1]
    phases = {
        phase: statistics.median(s.stats.phase_times_s[phase] for s in solutions)
        for phase in PHASES
    }
    return {
        **row,
        "phases_s": phases,
        "compute_time_s": statistics.median(s.stats.compute_time_s for s in solutions),
        "tracking_steps": len(last.t),
        "nlp_segments": last.nlp.segments,
        "nlp_iterations": last.nlp.iterations,
        "servo_samples": last.servo.samples,
        "ruckig_s_per_cycle": phases["interpolation"] / last.servo.samples,
    }


_WALL = """
import json, statistics, sys, tempfile, time
from pathlib import Path
from mwr_opt.problem import load_problem
from mwr_opt.report import plan_summary, report_lines
from mwr_opt.strategies import plan
problem, repeat = load_problem(sys.argv[1]), int(sys.argv[2])
rounds = []
with tempfile.TemporaryDirectory(prefix="mwr-opt-bench-") as folder:
    target = Path(folder) / "paper_line.npz"
    for _ in range(repeat + 1):
        begun = time.perf_counter()
        solution = plan(problem, "optimal")
        planned = time.perf_counter()
        report_lines(plan_summary(solution, problem.seam.speed))
        reported = time.perf_counter()
        solution.save(target)
        saved = time.perf_counter()
        phases = solution.stats.phase_times_s
        rounds.append({
            "plan_s": planned - begun,
            "report_s": reported - planned,
            "save_s": saved - reported,
            "total_s": saved - begun,
            "interpolation_s": phases["interpolation"],
            "servo_evaluation_s": phases["servo_evaluation"],
        })
timed = rounds[1:]
print(json.dumps({key: statistics.median(r[key] for r in timed) for key in timed[0]}))
"""
"""One process's wall-clock measurement (see :func:`measure_wall`); JSON on its last line."""

WALL_KEYS = ("plan_s", "report_s", "save_s", "total_s", "interpolation_s", "servo_evaluation_s")


def measure_wall(repeat: int, python: str = sys.executable, root: Path = REPO) -> dict[str, float]:
    """Wall clock [s] of ``plan(paper_line, "optimal")``, its report and its NPZ save (medians
    of ``repeat`` rounds after one warm-up), of the three together, and the plans' servo
    stages; measured in a fresh process of ``python`` in checkout ``root`` (``python -c``
    imports the package of its working folder) on this checkout's paper_line."""
    result = subprocess.run(
        [python, "-c", _WALL, str(PAPER), str(repeat)],
        capture_output=True,
        text=True,
        check=True,
        cwd=root,
    )
    measured: dict[str, float] = json.loads(result.stdout.strip().splitlines()[-1])
    return measured


def compare_wall(baseline: Path, python: str, rounds: int, repeat: int, markdown: bool) -> None:
    """Print item 2 here and in ``baseline``, ``rounds`` alternating rounds (see the module)."""
    sides: dict[str, list[dict[str, float]]] = {"baseline": [], "this": []}
    for _ in range(rounds):
        sides["baseline"].append(measure_wall(repeat, python, baseline))
        sides["this"].append(measure_wall(repeat))
    rows = []
    for key in WALL_KEYS:
        before = statistics.median(run[key] for run in sides["baseline"])
        after = statistics.median(run[key] for run in sides["this"])
        rows.append((key.removesuffix("_s"), _ms(before), _ms(after), f"{after / before:.3f}"))
    print(
        f'plan(paper_line, "optimal"), its report and its .npz save, wall clock: medians of '
        f"{repeat} rounds per process and of {rounds} alternating processes per side; "
        f"baseline {baseline}"
    )
    print()
    header = ("measured", "baseline [ms]", "this [ms]", "this / baseline")
    print(format_table(header, rows, 1, markdown))


def measure_nlp(repeat: int) -> list[dict[str, Any]]:
    """Cold (build + first solve) and warm solves of paper_line's NLP, per size and objective."""
    import time

    from mwr_opt import nlp
    from mwr_opt.path import seam_path
    from mwr_opt.problem import load_problem
    from mwr_opt.strategies.reference import reference_path

    base = load_problem(PAPER)
    rows = []
    for segments in NLP_SEGMENTS:
        problem = base.with_values({"planner.step": NLP_STEP, "planner.nlp_segments": segments})
        path, speed = seam_path(problem), problem.seam.speed
        reference = reference_path(problem, path, speed).tracked
        guess_arc, guess_q = speed * reference.t, reference.q
        for objective in NLP_OBJECTIVES:
            nlp.build_weld_nlp.cache_clear()
            nlp._slot_solver.cache_clear()  # the IPOPT solvers (built inside the first solve)
            cold = nlp.solve_weld_nlp(problem, path, speed, guess_arc, guess_q, objective)
            warm, calls = [], []
            for _ in range(repeat):
                started = time.perf_counter()
                warm.append(nlp.solve_weld_nlp(problem, path, speed, guess_arc, guess_q, objective))
                calls.append(time.perf_counter() - started)
            solves = [result.solve_time_s for result in warm]
            rows.append(
                {
                    "segments": len(cold.qd),
                    "reference_samples": len(reference.t),
                    "objective": objective,
                    "status": warm[-1].status,
                    "iterations": warm[-1].iterations,
                    "cold_build_s": cold.build_time_s,
                    "cold_solve_s": cold.solve_time_s,
                    "warm_solve_median_s": statistics.median(solves),
                    "warm_solve_min_s": min(solves),
                    "warm_call_median_s": statistics.median(calls),
                }
            )
    return rows


# --------------------------------------------------------------------------- output


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.3f}"


def pipeline_cells(row: dict[str, Any]) -> tuple[str, ...]:
    """One row of the pipeline table."""
    return (
        row["problem"],
        row["objective"],
        *(_ms(row["phases_s"][phase]) for phase in PHASES),
        _ms(row["compute_time_s"]),
        str(row["tracking_steps"]),
        str(row["nlp_segments"]),
        str(row["nlp_iterations"]),
        str(row["servo_samples"]),
        f"{row['ruckig_s_per_cycle'] * 1e6:.2f}",
    )


def nlp_cells(row: dict[str, Any]) -> tuple[str, ...]:
    """One row of the NLP table."""
    return (
        str(row["segments"]),
        row["objective"],
        row["status"],
        str(row["iterations"]),
        _ms(row["cold_build_s"]),
        _ms(row["cold_solve_s"]),
        _ms(row["warm_solve_median_s"]),
        _ms(row["warm_solve_min_s"]),
        _ms(row["warm_call_median_s"]),
    )


def targets(
    pipeline_rows: list[dict[str, Any]],
    nlp_rows: list[dict[str, Any]],
    wall: dict[str, float] | None = None,
) -> list[tuple[str, bool, str]]:
    """(target, passed, measured) for the README's targets, from the measured rows."""
    results = []
    if wall is not None:
        results.append(
            (
                f'plan(paper_line, "optimal") + report + save <= {WALL_TARGET_S * 1e3:g} ms '
                "(wall, median)",
                wall["total_s"] <= WALL_TARGET_S,
                f"{wall['total_s'] * 1e3:.1f} ms",
            )
        )
    paper = [
        row for row in pipeline_rows if row["problem"] == "paper_line" and "skipped" not in row
    ]
    if paper:
        seconds = paper[0]["compute_time_s"]
        measured = f"{seconds * 1e3:.1f} ms"
        results.append(
            (
                f"paper problem end to end < {END_TO_END_TARGET_S:g} s",
                seconds < END_TO_END_TARGET_S,
                measured,
            )
        )
    else:
        results.append(
            (f"paper problem end to end < {END_TO_END_TARGET_S:g} s", False, "did not complete")
        )
    planned = [row for row in pipeline_rows if "skipped" not in row]
    if planned:
        worst = max(planned, key=lambda row: row["ruckig_s_per_cycle"])
        per_cycle = worst["ruckig_s_per_cycle"]
        results.append(
            (
                f"Ruckig < {RUCKIG_TARGET_S * 1e6:g} µs per servo cycle (every problem)",
                per_cycle < RUCKIG_TARGET_S,
                f"worst {per_cycle * 1e6:.2f} µs ({worst['problem']}), "
                + ", ".join(f"{r['problem']} {r['ruckig_s_per_cycle'] * 1e6:.2f}" for r in planned),
            )
        )
    large = [row for row in nlp_rows if row["segments"] == max(NLP_SEGMENTS)]
    warm = {row["objective"]: row["warm_solve_median_s"] for row in large}
    results.append(
        (
            f"NLP warm solve < {NLP_WARM_TARGET_S * 1e3:g} ms for {max(NLP_SEGMENTS)} segments "
            "(median, both objectives)",
            bool(large) and all(seconds < NLP_WARM_TARGET_S for seconds in warm.values()),
            ", ".join(f"{name} {seconds * 1e3:.1f} ms" for name, seconds in warm.items()),
        )
    )
    return results


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; return 0 (the targets are reported, not enforced)."""
    args = build_parser().parse_args(argv)
    if args.repeat < 1:
        build_parser().error("--repeat must be at least 1")
    if args.baseline is not None:
        compare_wall(
            Path(args.baseline).resolve(),
            args.python or sys.executable,
            args.rounds,
            args.repeat,
            args.markdown,
        )
        return 0
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    from mwr_opt import __version__

    pipeline_rows = [
        measure_pipeline(path, args.repeat) for path in sorted(PROBLEMS.glob("*.toml"))
    ]
    wall = measure_wall(args.repeat)
    nlp_rows = measure_nlp(args.repeat)
    bullet = "- " if args.markdown else "  "

    print(
        f"mwr-opt {__version__}, Python {platform.python_version()} on {platform.machine()}; "
        f"one process, medians of {args.repeat} timed calls after one warm-up."
    )
    print()
    print('Pipeline: plan(problem, "optimal") on problems/*.toml, times by phase')
    print()
    planned = [row for row in pipeline_rows if "skipped" not in row]
    print(format_table(PIPELINE_HEADER, [pipeline_cells(r) for r in planned], 2, args.markdown))
    for row in pipeline_rows:
        if "skipped" in row:
            print(f"{bullet}skipped {row['problem']}: {row['skipped']}")
    print()
    print('Wall clock of plan(paper_line, "optimal"), its report and its .npz save')
    print()
    print(
        format_table(
            WALL_HEADER,
            [tuple(_ms(wall[key]) for key in ("plan_s", "report_s", "save_s", "total_s"))],
            0,
            args.markdown,
        )
    )
    print()
    print(
        f"NLP alone: solve_weld_nlp on paper_line, planner.step {NLP_STEP:g} s "
        f"({nlp_rows[0]['reference_samples']} reference samples); cold = solver cache "
        "cleared first (build, then the first solve), warm = later solves (IPOPT time; "
        "'call' includes the Python set-up)"
    )
    print()
    print(format_table(NLP_HEADER, [nlp_cells(r) for r in nlp_rows], 3, args.markdown))
    print()
    print("Targets:")
    for text, passed, value in targets(pipeline_rows, nlp_rows, wall):
        print(f"{bullet}{'PASS' if passed else 'FAIL'}  {text}: measured {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
