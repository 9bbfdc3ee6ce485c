"""Planning time of a weld job by phase, against its number of seams.

The job is ``problems/jobs/two_seams.toml``'s robot, home and process with N seams
(``--seams``, default 1 4 16): lines of ``--length`` (default 50 mm) along world y at
x = 0.5 m, 0.5 m apart, each like the file's second seam (a sine weave, run-in and
run-out; ``--plain``: like its first, dwells and no weave). Each N is planned warm in this
process (one plan of one seam first, so that the solvers are built), ``--repeat`` times
(default 2), the fastest kept. Reported per N: the wall time of ``plan``, the time per
seam, the compute time of each stage (``stats.phase_times_s``: start, reference, nlp,
tracking, retime, interpolation, servo_evaluation, process, transit, evaluation) and the
job's planned duration. The last row is the fit b of ``time ∝ N^b`` (least squares in
log-log): linear scaling is b ≈ 1.

Usage: ``cd benchmarks && python job.py [--seams 1 4 16] [--length 0.05] [--repeat 2]
[--markdown]``
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path
from typing import Any

from tables import format_table  # benchmarks/tables.py: the scripts run from this folder

REPO = Path(__file__).resolve().parents[1]
JOB = REPO / "problems" / "jobs" / "two_seams.toml"
SPACING = 0.5  # [m] between the seams' starts along y


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of this script."""
    parser = argparse.ArgumentParser(description="Planning time of a weld job by phase.")
    parser.add_argument("--seams", type=int, nargs="+", default=[1, 4, 16])
    parser.add_argument("--length", type=float, default=0.05, help="seam length [m]")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--plain", action="store_true", help="unwoven seams with dwells")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    return parser


def job_problem(count: int, length: float, plain: bool = False) -> Any:
    """The two-seam job's robot, home and process with ``count`` seams of ``length`` [m],
    each like its second (woven) seam, or its first with ``plain``."""
    import tomllib

    from mwr_opt.problem import problem_from_mapping

    with JOB.open("rb") as handle:
        data = tomllib.load(handle)
    first, woven = data["seams"]
    seams = []
    for k in range(count):
        seam = dict(first if plain else woven)
        y = k * SPACING
        seam["start"], seam["end"] = [0.5, y, 0.05], [0.5, y + length, 0.05]
        seams.append(seam)
    data["seams"] = seams
    data["limits"]["position_max"][0] = max(5.0, count * SPACING + 1.0)
    data["name"] = f"job_{count}_seams"
    return problem_from_mapping(data, source=f"<{count} seams>")


def measure(count: int, length: float, repeat: int, plain: bool) -> dict[str, Any]:
    """The fastest of ``repeat`` plans of the job of ``count`` seams."""
    from mwr_opt.strategies import plan

    problem = job_problem(count, length, plain)
    best: dict[str, Any] | None = None
    for _ in range(repeat):
        started = time.perf_counter()
        solution = plan(problem)
        wall = time.perf_counter() - started
        if not solution.complete:
            sys.exit(f"{count} seams: {solution.status.value}: {solution.message}")
        if best is None or wall < best["wall"]:
            best = {
                "wall": wall,
                "phases": dict(solution.stats.phase_times_s),
                "duration": solution.stats.duration_s,
            }
    assert best is not None
    return best


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    measure(1, args.length, 1, args.plain)  # build the solvers
    rows = {count: measure(count, args.length, args.repeat, args.plain) for count in args.seams}
    stages = sorted({stage for row in rows.values() for stage in row["phases"]})
    header = ["seams", "wall [s]", "per seam [s]", *[f"{s} [ms]" for s in stages], "job [s]"]
    cells = [
        [
            str(count),
            f"{row['wall']:.3f}",
            f"{row['wall'] / count:.3f}",
            *[f"{row['phases'].get(stage, 0.0) * 1e3:.1f}" for stage in stages],
            f"{row['duration']:.1f}",
        ]
        for count, row in rows.items()
    ]
    counts = list(rows)
    if len(counts) >= 2:
        x = [math.log(c) for c in counts]
        y = [math.log(rows[c]["wall"]) for c in counts]
        mx, my = sum(x) / len(x), sum(y) / len(y)
        b = sum((a - mx) * (c - my) for a, c in zip(x, y, strict=True)) / sum(
            (a - mx) ** 2 for a in x
        )
        cells.append(["fit", f"time ∝ N^{b:.2f}", *[""] * (len(header) - 2)])
    print(
        f"weld jobs of N {'plain' if args.plain else 'woven'} seams of {args.length * 1e3:g} mm, "
        f"fastest of {args.repeat} warm plans "
        f"({platform.python_version()}, {platform.machine()})"
    )
    print(format_table(header, cells, left=1, markdown=args.markdown))


if __name__ == "__main__":
    main()
