"""The first plan after import, in fresh processes: this checkout, and another one side by side.

Each process imports the package (``import mwr_opt``, ``from mwr_opt import
load_problem, plan``: timed apart, not part of the first plan), then times
``plan(load_problem("problems/paper_line.toml"))`` (the first plan: the lazily
imported strategy modules, CasADi function and IPOPT solver builds, the step loop's
compiled library loaded from the cache directory) and one more plan (warm). The
phases of the first plan come from its ``stats.phase_times_s``.

"this (cold cache)" runs with ``XDG_CACHE_HOME`` set to a new empty folder, so the
first plan also compiles the step loop (the cost paid once per package version,
CasADi version and geometry); "this" uses the cache the cold run left there.

    python benchmarks/first_plan.py [--baseline ../base] [--rounds 5] [--markdown]

``--baseline`` (a checkout of an earlier commit with its own ``.venv``, see
``benchmarks/against.py``; or ``--python``) adds its processes, alternating with this
checkout's so both see the same load; the table gives the median over the rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from tables import format_table  # benchmarks/tables.py: the scripts run from this folder

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "problems" / "paper_line.toml"
TARGET_S = 0.3  # the first plan after import, paper_line (issue 14)
PHASES = ("reference", "nlp", "tracking", "retime", "interpolation", "servo_evaluation")

_MEASURE = """
import json, sys, time
begun = time.perf_counter()
import mwr_opt
from mwr_opt import load_problem, plan
imported = time.perf_counter()
solution = plan(load_problem(sys.argv[1]))
first = time.perf_counter()
plan(load_problem(sys.argv[1]))
second = time.perf_counter()
print(json.dumps({
    "import_s": imported - begun,
    "first_s": first - imported,
    "warm_s": second - first,
    "phases_s": solution.stats.phase_times_s,
}))
"""


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of this script."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", help="another checkout (a folder) to measure alongside")
    parser.add_argument(
        "--python", help="the baseline's Python (default: BASELINE/.venv/bin/python)"
    )
    parser.add_argument("--rounds", type=int, default=5, help="processes per side (default 5)")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    return parser


def measure(python: str, root: Path, cache: str | None = None) -> dict[str, object]:
    """One fresh process of ``python`` in checkout ``root`` (``python -c`` puts the working
    folder first on the path): its import, first-plan and warm-plan times."""
    environment = dict(os.environ)
    if cache is not None:
        environment["XDG_CACHE_HOME"] = cache
    result = subprocess.run(
        [python, "-c", _MEASURE, str(PAPER)],
        capture_output=True,
        text=True,
        check=True,
        env=environment,
        cwd=root,
    )
    measured: dict[str, object] = json.loads(result.stdout.splitlines()[-1])
    return measured


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    sides: dict[str, list[dict[str, object]]] = {}
    python, baseline = None, REPO
    if args.baseline:
        baseline = Path(args.baseline).resolve()
        python = args.python or str(baseline / ".venv" / "bin" / "python")
        sides["baseline"] = []
    sides["this (cold cache)"], sides["this"] = [], []
    for _ in range(args.rounds):
        if python is not None:
            sides["baseline"].append(measure(python, baseline))
        with tempfile.TemporaryDirectory(prefix="mwr-opt-first-plan-") as cache:
            sides["this (cold cache)"].append(measure(sys.executable, REPO, cache))
            sides["this"].append(measure(sys.executable, REPO, cache))
    header = ("side", "import [s]", "first plan [s]", *(f"{p} [ms]" for p in PHASES))
    header += ("warm plan [s]", "first / baseline")
    rows, firsts = [], {}
    for name, runs in sides.items():
        first = statistics.median(float(run["first_s"]) for run in runs)  # type: ignore[arg-type]
        firsts[name] = first
        phases = [
            statistics.median(float(run["phases_s"].get(p, 0.0)) for run in runs)  # type: ignore[attr-defined]
            for p in PHASES
        ]
        ratio = f"{first / firsts['baseline']:.3f}" if "baseline" in firsts else ""
        rows.append(
            (
                name,
                f"{statistics.median(float(run['import_s']) for run in runs):.3f}",  # type: ignore[arg-type]
                f"{first:.3f}",
                *(f"{1e3 * value:.1f}" for value in phases),
                f"{statistics.median(float(run['warm_s']) for run in runs):.3f}",  # type: ignore[arg-type]
                ratio,
            )
        )
    print(f"paper_line, plan(load_problem(...)) in fresh processes, median of {args.rounds}")
    print(format_table(header, rows, left=1, markdown=args.markdown))
    verdict = "met" if firsts["this"] <= TARGET_S else "missed"
    print(f"\nfirst plan after import ≤ {TARGET_S} s: {firsts['this']:.3f} s ({verdict})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
