"""Wall time of ``plan()`` here and in another checkout of mwr-opt, side by side in one run.

A change that should not slow the planner down is measured against the commit
before it: make a worktree of that commit with its own virtual environment
(``git worktree add ../base COMMIT && python -m venv ../base/.venv &&
../base/.venv/bin/pip install -e ../base``), then

    python benchmarks/against.py --baseline ../base [--rounds 4] [--markdown]

Each round runs one process of the baseline's Python (its package) and then one
of this checkout's, alternating, so both sides see the same load on a shared
machine. Each process plans, after one warm-up, the cases below ``--repeat``
times and prints the median wall time of ``plan(problem, strategy)`` [ms]; the
table gives the median over the rounds of both sides and their ratio (this /
baseline). Only API both versions share is used (``load_problem``, ``plan``,
``mwr_opt.problem.with_values``), and the problem files are this checkout's.

Cases: paper_line with each strategy; paper_line at the peer seam (``planner.step
= 0.01`` s, ``error_threshold = 1e-9`` m: 5001 points) with screw and hybrid;
the other bundled problems with optimal.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from tables import format_table  # benchmarks/tables.py: the scripts run from this folder

REPO = Path(__file__).resolve().parents[1]

CASES = (
    ("paper_line", "ik", {}),
    ("paper_line", "screw", {}),
    ("paper_line", "hybrid", {}),
    ("paper_line", "optimal", {}),
    ("paper_line", "screw", {"planner.step": 0.01, "planner.error_threshold": 1e-9}),
    ("paper_line", "hybrid", {"planner.step": 0.01, "planner.error_threshold": 1e-9}),
    ("diagonal_seam", "optimal", {}),
    ("long_seam_y", "optimal", {}),
    ("vertical_seam", "optimal", {}),
)

_MEASURE = """
import json, statistics, sys, time
from mwr_opt.problem import load_problem, with_values
from mwr_opt.strategies import plan
root, cases, repeat = sys.argv[1], json.loads(sys.argv[2]), int(sys.argv[3])
for name, strategy, changes in cases:
    problem = load_problem(f"{root}/problems/{name}.toml")
    if changes:
        problem = with_values(problem, changes)
    plan(problem, strategy)
    walls = []
    for _ in range(repeat if strategy in ("screw", "hybrid") else max(3, repeat // 6)):
        started = time.perf_counter()
        plan(problem, strategy)
        walls.append(time.perf_counter() - started)
    print(json.dumps(statistics.median(walls) * 1e3))
"""


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of this script."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", required=True, help="the other checkout (a folder)")
    parser.add_argument(
        "--python",
        help="the baseline's Python (default: BASELINE/.venv/bin/python)",
    )
    parser.add_argument("--rounds", type=int, default=4, help="alternating rounds (default 4)")
    parser.add_argument("--repeat", type=int, default=30, help="timed plans per case (default 30)")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    parser.add_argument(
        "--peer", action="store_true", help="only the peer seam cases (screw and hybrid)"
    )
    return parser


def _measure(python: str, root: Path, repeat: int, cases: Sequence[tuple] = CASES) -> list[float]:
    """One process of ``python`` in checkout ``root`` measuring every case (median wall time
    [ms] each). It runs in ``root``: ``python -c`` puts the working folder first on the
    module path, so a process started elsewhere in a checkout would import that one."""
    listed = json.dumps([list(case) for case in cases])
    result = subprocess.run(
        [python, "-c", _MEASURE, str(REPO), listed, str(repeat)],
        capture_output=True,
        text=True,
        check=True,
        cwd=root,
    )
    return [float(line) for line in result.stdout.split()]


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    baseline = Path(args.baseline).resolve()
    python = args.python or str(baseline / ".venv" / "bin" / "python")
    cases = [case for case in CASES if case[2]] if args.peer else list(CASES)
    sides: dict[str, list[list[float]]] = {"baseline": [], "this": []}
    for _ in range(args.rounds):
        sides["baseline"].append(_measure(python, baseline, args.repeat, cases))
        sides["this"].append(_measure(sys.executable, REPO, args.repeat, cases))
    header = ("case", "strategy", "baseline [ms]", "this [ms]", "this / baseline")
    rows = []
    for index, (name, strategy, changes) in enumerate(cases):
        before = statistics.median(run[index] for run in sides["baseline"])
        after = statistics.median(run[index] for run in sides["this"])
        label = name + (" (step 0.01 s, threshold 1e-9 m)" if changes else "")
        rows.append((label, strategy, f"{before:.3f}", f"{after:.3f}", f"{after / before:.3f}"))
    print(
        f"plan() wall time, median of {args.repeat} calls per process (optimal: fewer) and of "
        f"{args.rounds} alternating rounds; baseline {baseline}"
    )
    print(format_table(header, rows, left=2, markdown=args.markdown))
    return 0


if __name__ == "__main__":
    sys.exit(main())
