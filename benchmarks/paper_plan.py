"""Wall time of ``plan(paper_line, "optimal")`` with what its report and ``save`` then need.

Issue 14's target: ≤ 30 ms warm, timed "together with what the report and save
then need, so that lazy work does not just move elsewhere". Each process plans
once (warm-up) and then ``--repeat`` times:

- ``plan``: ``plan(problem, "optimal")``;
- ``report``: ``plan_summary`` and ``report_lines`` of that solution (what
  ``mwr-opt plan`` prints);
- ``save``: ``solution.save`` to an NPZ file in a temporary folder (what
  ``mwr-opt plan --out x.npz`` writes);
- ``total``: the three together, one after the other, per plan;

plus the median of each phase of ``stats.phase_times_s``. ``--baseline`` (another
checkout with its own ``.venv``, see ``benchmarks/against.py``) adds its processes,
alternating with this checkout's so both see the same load; the table gives the
median over the rounds.

    python benchmarks/paper_plan.py [--baseline ../base] [--rounds 3] [--repeat 20] [--markdown]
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
TARGET_S = 0.030  # plan + report + save, paper_line, optimal (issue 14)
PARTS = ("plan", "report", "save", "total")

_MEASURE = """
import json, statistics, sys, tempfile, time
from pathlib import Path
from mwr_opt.problem import load_problem
from mwr_opt.report import plan_summary, report_lines
from mwr_opt.strategies import plan
root, repeat = sys.argv[1], int(sys.argv[2])
problem = load_problem(f"{root}/problems/paper_line.toml")
plan(problem, "optimal")
parts = {name: [] for name in ("plan", "report", "save", "total")}
phases = {}
with tempfile.TemporaryDirectory() as folder:
    target = Path(folder) / "paper.npz"
    for _ in range(repeat):
        started = time.perf_counter()
        solution = plan(problem, "optimal")
        planned = time.perf_counter()
        lines = report_lines(plan_summary(solution, problem.seam.speed))
        reported = time.perf_counter()
        solution.save(target)
        saved = time.perf_counter()
        assert lines and target.stat().st_size > 0
        parts["plan"].append(planned - started)
        parts["report"].append(reported - planned)
        parts["save"].append(saved - reported)
        parts["total"].append(saved - started)
        for name, seconds in solution.stats.phase_times_s.items():
            phases.setdefault(name, []).append(seconds)
print(json.dumps({
    "parts": {name: statistics.median(values) for name, values in parts.items()},
    "phases": {name: statistics.median(values) for name, values in phases.items()},
    "samples": solution.servo.samples,
}))
"""


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of this script."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", help="another checkout (a folder) measured alongside")
    parser.add_argument(
        "--python", help="the baseline's Python (default: BASELINE/.venv/bin/python)"
    )
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds (default 3)")
    parser.add_argument("--repeat", type=int, default=20, help="timed plans per process")
    parser.add_argument("--markdown", action="store_true", help="print Markdown tables")
    return parser


def _measure(python: str, root: Path, repeat: int) -> dict:
    """One process of ``python`` in checkout ``root`` (it runs there: ``python -c`` puts the
    working folder first on the module path)."""
    result = subprocess.run(
        [python, "-c", _MEASURE, str(REPO), str(repeat)],
        capture_output=True,
        text=True,
        check=True,
        cwd=root,
    )
    return json.loads(result.stdout)


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.2f}"


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; return 0 (the target is reported, not enforced)."""
    args = build_parser().parse_args(argv)
    sides: dict[str, tuple[str, Path]] = {}
    if args.baseline:
        baseline = Path(args.baseline).resolve()
        sides["baseline"] = (args.python or str(baseline / ".venv" / "bin" / "python"), baseline)
    sides["this"] = (sys.executable, REPO)
    runs: dict[str, list[dict]] = {side: [] for side in sides}
    for _ in range(args.rounds):
        for side, (python, root) in sides.items():
            runs[side].append(_measure(python, root, args.repeat))

    def median(side: str, group: str, name: str) -> float:
        return statistics.median(run[group].get(name, 0.0) for run in runs[side])

    names = list(sides)
    phases = sorted({name for run in runs["this"] for name in run["phases"]}, key=str)
    header = ("part", *(f"{side} [ms]" for side in names))
    rows = [(name, *(_ms(median(side, "parts", name)) for side in names)) for name in PARTS]
    rows += [
        (f"phase: {name}", *(_ms(median(side, "phases", name)) for side in names))
        for name in phases
    ]
    print(
        f"plan(paper_line, 'optimal') with report and save: medians of {args.repeat} plans "
        f"per process and of {args.rounds} rounds ({runs['this'][0]['samples']} servo samples)"
    )
    print(format_table(header, rows, left=1, markdown=args.markdown))
    total = median("this", "parts", "total")
    word = "pass" if total <= TARGET_S else "FAIL"
    print(f"\n{word}: plan + report + save {_ms(total)} ms (target ≤ {_ms(TARGET_S)} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
