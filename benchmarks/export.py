"""Controller exports: time and size of each format for the paper problem and the two-seam job.

For ``problems/paper_line.toml`` and ``problems/jobs/two_seams.toml``: plan once
(optimal), then ``export_solution`` in each format at its default rate (csv, parquet:
every servo sample; jtraj-yaml, ros2-bag: 100 Hz) and, for the formats that decimate, at the
full servo rate too. A refused rate is a row that says why (a quintic replay of fewer
points overshoots a motion that rides its limits; a job's free moves keep 1 % below
them). Time is the wall time of one export (judging the rate included); size the file or
the bag folder. Ratios are within one run (the machine is shared).

Usage: ``python benchmarks/export.py [--markdown]``
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tables import format_table  # benchmarks/tables.py: the scripts run from this folder

REPO = Path(__file__).resolve().parents[1]
PROBLEMS = (REPO / "problems" / "paper_line.toml", REPO / "problems" / "jobs" / "two_seams.toml")
CASES = (
    ("csv", None, "csv"),
    ("parquet", None, "parquet"),
    ("jtraj-yaml", None, "yaml"),
    ("jtraj-yaml", 1000.0, "yaml"),
    ("ros2-bag", None, ""),
    ("ros2-bag", 1000.0, ""),
)
"""(format, rate [Hz] or None for the default, file suffix)."""

HEADER = (
    "problem",
    "format",
    "rate [Hz]",
    "points",
    "time [s]",
    "size [MiB]",
    "bytes / point",
    "max joint error",
    "TCP deviation [m]",
)


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of this script."""
    parser = argparse.ArgumentParser(description="Export time and size per format.")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    return parser


def measure(path: Path, folder: Path) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The rows of one problem and its plan's numbers (servo samples, solution file size)."""
    from mwr_opt.exports import RateError, export_solution
    from mwr_opt.problem import load_problem
    from mwr_opt.strategies import plan

    problem = load_problem(path)
    solution = plan(problem, "optimal")
    saved = solution.save(folder / f"{problem.name}.npz")
    rows: list[dict[str, Any]] = []
    for index, (format, rate, suffix) in enumerate(CASES):
        out = folder / f"{problem.name}_{index}{'.' + suffix if suffix else ''}"
        row: dict[str, Any] = {"problem": problem.name, "format": format, "rate": rate}
        try:
            report = export_solution(solution, out, format, problem=problem, rate_hz=rate)
        except RateError as error:
            rows.append({**row, "refused": str(error)})
            continue
        d = report.decimation
        rows.append(
            {
                **row,
                "rate": d.rate_hz,
                "points": len(d.knots),
                "seconds": report.seconds,
                "bytes": report.size_bytes,
                "joint_error": float(d.max_joint_error.max()),
                "tcp": d.max_tcp_deviation_m,
            }
        )
    plan_info = {
        "problem": problem.name,
        "samples": solution.servo.samples,
        "npz_bytes": saved.stat().st_size,
    }
    return rows, plan_info


def cells(row: dict[str, Any]) -> tuple[str, ...]:
    """One row of the table."""
    return (
        row["problem"],
        row["format"],
        f"{row['rate']:g}",
        str(row["points"]),
        f"{row['seconds']:.2f}",
        f"{row['bytes'] / 2**20:.2f}",
        f"{row['bytes'] / row['points']:.0f}",
        f"{row['joint_error']:.3g}",
        f"{row['tcp']:.3g}",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Print the table; return 0."""
    args = build_parser().parse_args(argv)
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    rows: list[dict[str, Any]] = []
    plans: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as folder:
        for path in PROBLEMS:
            found, info = measure(path, Path(folder))
            rows += found
            plans.append(info)
    written = [row for row in rows if "refused" not in row]
    print(format_table(HEADER, [cells(row) for row in written], 2, args.markdown))
    bullet = "- " if args.markdown else "  "
    for info in plans:
        print(
            f"{bullet}{info['problem']}: {info['samples']} servo samples, solution file "
            f"(.npz) {info['npz_bytes'] / 2**20:.2f} MiB"
        )
    for row in rows:
        if "refused" in row:
            rate = "default rate" if row["rate"] is None else f"{row['rate']:g} Hz"
            print(f"{bullet}{row['problem']} {row['format']} at the {rate}: {row['refused']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
