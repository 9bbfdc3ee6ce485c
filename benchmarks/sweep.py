"""Points per second of a sweep, serial against local processes.

The sweep: ``paper_line`` over a 40 × 25 grid of θ3's and θ4's velocity limits
(``limits.velocity[3]`` = 0.05…0.5 rad/s, ``limits.velocity[4]`` = 0.05…0.5 rad/s),
``feasibility_only`` (the reference path and Eq. 4 along it, no NLP), with a
results file and its journal (one fsynced line per point), as ``mwr-opt sweep``
runs it. Each run is a fresh Python process, so the CasADi compilation of the
first point and the start of the worker processes are counted, as for the
command line; the interpreter start and the imports are not. Reported: the
median of ``--repeat`` runs of the sweep's wall time and the best of them, the
CPU time of the sweep's process and its workers during the sweep (median; on a
shared machine it moves less with the others' load than the wall time),
points per second (from the median), the speed-up of each executor over
``serial`` and the mean solve time per point.

``--full``: the sweep of issue 14's target instead, 200 full plans (``optimal``, the
problem's ``track`` objective) of ``paper_line`` over ``limits.velocity[3]`` = 0.05…0.5
rad/s, worker start-up included.

``--baseline DIR``: the same runs with another checkout's package (first on the
module path; this script and this checkout's problem file; ``--python``, default
this Python), alternating with this one run for run, so that both see the same
load; the table gives both sides and this / baseline (points per second).

Usage: ``python benchmarks/sweep.py [--full] [--repeat N] [--workers N ...]
[--baseline DIR [--python PYTHON]] [--markdown]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tables import format_table  # benchmarks/tables.py: the scripts run from this folder

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "problems" / "paper_line.toml"
PARAMETERS = ("limits.velocity[3]=0.05:0.5:40", "limits.velocity[4]=0.05:0.5:25")
POINTS = 40 * 25
FULL_PARAMETERS = ("limits.velocity[3]=0.05:0.5:200",)
FULL_POINTS = 200

HEADER = (
    "executor",
    "workers",
    "points",
    "wall [s]",
    "best [s]",
    "CPU [s]",
    "points/s",
    "vs serial",
    "per point [ms]",
)
BASELINE_HEADER = (
    "executor",
    "workers",
    "points",
    "baseline wall [s]",
    "wall [s]",
    "baseline best [s]",
    "best [s]",
    "baseline CPU [s]",
    "CPU [s]",
    "baseline points/s",
    "points/s",
    "this / baseline",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per executor (median)")
    parser.add_argument(
        "--workers",
        type=int,
        nargs="*",
        help="process counts to measure (default: every CPU this process may use)",
    )
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    parser.add_argument(
        "--full", action="store_true", help="200 full plans instead of 1000 feasibility points"
    )
    parser.add_argument(
        "--baseline", type=Path, help="another checkout to measure alternately (a folder)"
    )
    parser.add_argument("--python", help="the baseline's Python (default: this one)")
    parser.add_argument("--one", nargs=2, metavar=("EXECUTOR", "WORKERS"), help=argparse.SUPPRESS)
    return parser


def _cpu_s() -> float:
    """CPU time [s] of this process and of its children waited for (the sweep's workers)."""
    own, children = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def run_once(executor: str, workers: int, full: bool = False) -> dict[str, Any]:
    """One sweep in this process: its wall time, the CPU time of this process and its
    workers during it, the mean solve time per point and where mwr_opt was imported from."""
    import mwr_opt
    from mwr_opt.problem import load_problem
    from mwr_opt.sweeps import sweep

    problem = load_problem(PAPER)
    points = FULL_POINTS if full else POINTS
    cpu = _cpu_s()
    with tempfile.TemporaryDirectory() as folder:
        frame = sweep(
            problem,
            list(FULL_PARAMETERS if full else PARAMETERS),
            feasibility_only=not full,
            executor=executor,
            workers=None if executor == "serial" else workers,
            out=Path(folder) / "results.parquet",
            progress=False,
        )
    if len(frame) != points or not frame["ok"].all():
        raise SystemExit(f"the sweep gave {len(frame)} rows, {int((~frame['ok']).sum())} failed")
    return {
        "wall_s": frame.attrs["wall_time_s"],
        "cpu_s": _cpu_s() - cpu,
        "solve_s": float(frame["solve_time_s"].mean()),
        "workers": frame.attrs["workers"],
        "package": str(Path(mwr_opt.__file__).resolve().parents[1]),
    }


def _run(root: Path, python: str, executor: str, workers: int, full: bool) -> dict[str, Any]:
    """One sweep in a fresh interpreter with checkout ``root``'s package (this script, this
    checkout's problem file). It runs in ``root``, ``root`` first on the module path."""
    result = subprocess.run(
        [python, __file__, "--one", executor, str(workers)] + (["--full"] if full else []),
        capture_output=True,
        text=True,
        check=True,
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(root)},
    )
    run: dict[str, Any] = json.loads(result.stdout.strip().splitlines()[-1])
    if Path(run["package"]) != root:
        raise SystemExit(f"{python} imported mwr_opt from {run['package']}, not from {root}")
    return run


def _summary(executor: str, runs: Sequence[dict[str, Any]], full: bool) -> dict[str, Any]:
    wall = statistics.median(run["wall_s"] for run in runs)
    return {
        "executor": executor,
        "workers": runs[0]["workers"],
        "wall_s": wall,
        "best_s": min(run["wall_s"] for run in runs),
        "cpu_s": statistics.median(run["cpu_s"] for run in runs),
        "rate": (FULL_POINTS if full else POINTS) / wall,
        "solve_s": statistics.median(run["solve_s"] for run in runs),
    }


def measure(
    executor: str,
    workers: int,
    repeat: int,
    full: bool = False,
    baseline: tuple[Path, str] | None = None,
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The median of ``repeat`` runs, each in a fresh interpreter; with a baseline (its
    checkout and Python), its runs too, alternating with these."""
    runs, base = [], []
    for _ in range(repeat):
        if baseline is not None:
            base.append(_run(*baseline, executor, workers, full))
        runs.append(_run(REPO, sys.executable, executor, workers, full))
    return _summary(executor, runs, full), _summary(executor, base, full) if base else None


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and print the table; return 0."""
    args = build_parser().parse_args(argv)
    if args.one:
        print(json.dumps(run_once(args.one[0], int(args.one[1]), args.full)))
        return 0
    if args.repeat < 1:
        build_parser().error("--repeat must be at least 1")
    counts = args.workers or [_cpus()]
    if any(count < 1 for count in counts):
        build_parser().error("--workers must be at least 1")
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    from mwr_opt import __version__

    if args.python and not args.baseline:
        build_parser().error("--python is the baseline's: give --baseline too")
    if args.baseline and not (args.baseline / "benchmarks" / "sweep.py").is_file():
        build_parser().error(f"--baseline {args.baseline}: no benchmarks/sweep.py there")
    baseline = (args.baseline.resolve(), args.python or sys.executable) if args.baseline else None
    pairs = [measure("serial", 1, args.repeat, args.full, baseline)]
    pairs += [measure("process", count, args.repeat, args.full, baseline) for count in counts]
    points, parameters = (FULL_POINTS, FULL_PARAMETERS) if args.full else (POINTS, PARAMETERS)
    serial = pairs[0][0]["rate"]
    if baseline is None:
        header = HEADER
        cells = [
            (
                row["executor"],
                str(row["workers"]),
                str(points),
                f"{row['wall_s']:.3f}",
                f"{row['best_s']:.3f}",
                f"{row['cpu_s']:.2f}",
                f"{row['rate']:.0f}",
                f"{row['rate'] / serial:.2f}×",
                f"{row['solve_s'] * 1e3:.2f}",
            )
            for row, _ in pairs
        ]
    else:
        header = BASELINE_HEADER
        cells = [
            (
                row["executor"],
                str(row["workers"]),
                str(points),
                f"{base['wall_s']:.3f}",
                f"{row['wall_s']:.3f}",
                f"{base['best_s']:.3f}",
                f"{row['best_s']:.3f}",
                f"{base['cpu_s']:.2f}",
                f"{row['cpu_s']:.2f}",
                f"{base['rate']:.1f}",
                f"{row['rate']:.1f}",
                f"{row['rate'] / base['rate']:.2f}×",
            )
            for row, base in pairs
            if base is not None
        ]
    against = f"; baseline {baseline[0]}, alternating run for run" if baseline else ""
    print(
        f"mwr-opt {__version__}, Python {platform.python_version()} on {platform.machine()}, "
        f"{_cpus()} CPUs; median of {args.repeat} runs, each in a fresh process{against}."
    )
    print()
    kind = "Full-plan (optimal)" if args.full else "Feasibility"
    print(
        f"{kind} sweep of paper_line, {points} points ({' × '.join(parameters)}), "
        "results file and journal written"
    )
    print()
    print(format_table(header, cells, 1, args.markdown))
    return 0


if __name__ == "__main__":
    sys.exit(main())
