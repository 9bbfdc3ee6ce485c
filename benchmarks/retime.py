"""Retiming: TOPP-RA on the ramps (the cruise at the cap in closed form) against the whole grid.

For every bundled problem whose ``optimal`` plan gets as far as the retiming
(``problems/*.toml``, ``problems/seams/*.toml``), the path the pipeline retimes
(its arc lengths, knots, limits and weld speed, taken from one plan) is retimed
by :func:`mwr_opt.retime.retime` (the split) and by ``retime(..., whole_grid=True)``
(TOPP-RA on every grid point, as before issue 14), alternating, ``--repeat``
times each, in this one process. Reported: grid points, the points TOPP-RA ran
on, the median time of each side, their ratio, and the largest difference
between the two answers (t, path_speed, path_acceleration, qd, qdd), relative to
each field's largest magnitude.

Usage: ``python benchmarks/retime.py [--repeat N] [--markdown]``
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tables import format_table  # benchmarks/tables.py: the scripts run from this folder

REPO = Path(__file__).resolve().parents[1]
FIELDS = ("t", "path_speed", "path_acceleration", "qd", "qdd")
HEADER = (
    "problem",
    "grid points",
    "TOPP-RA points",
    "whole grid [ms]",
    "split [ms]",
    "whole / split",
    "largest difference",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=20, help="timed calls per side (median)")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    return parser


def pipeline_inputs(path: Path) -> tuple[Any, ...] | None:
    """What ``plan(problem, "optimal")`` retimes for ``path``, or None (it stops before)."""
    import mwr_opt.strategies.optimal as optimal
    from mwr_opt.errors import MwrError
    from mwr_opt.problem import load_problem
    from mwr_opt.strategies import plan

    captured: list[tuple[Any, ...]] = []
    original = optimal.retime

    def capture(*args: Any) -> Any:
        captured.append(args)
        return original(*args)

    optimal.retime = capture  # type: ignore[assignment]
    try:
        plan(load_problem(path), "optimal")
    except MwrError:
        pass
    finally:
        optimal.retime = original
    return captured[0] if captured else None


def measure(inputs: tuple[Any, ...], repeat: int) -> dict[str, Any]:
    """Both sides, alternating; medians [s], the points and the largest difference."""
    import numpy as np

    from mwr_opt.retime import retime

    split, whole = retime(*inputs), retime(*inputs, whole_grid=True)
    difference = max(
        float(np.max(np.abs(getattr(split, name) - getattr(whole, name))))
        / max(float(np.max(np.abs(getattr(whole, name)))), 1e-300)
        for name in FIELDS
    )
    times: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(repeat):
        for whole_grid in (True, False):
            started = time.perf_counter()
            retime(*inputs, whole_grid=whole_grid)
            times[whole_grid].append(time.perf_counter() - started)
    return {
        "points": len(inputs[0]),
        "toppra_points": split.toppra_points,
        "whole_s": statistics.median(times[True]),
        "split_s": statistics.median(times[False]),
        "difference": difference,
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and print the table; return 0."""
    args = build_parser().parse_args(argv)
    if args.repeat < 1:
        build_parser().error("--repeat must be at least 1")
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    from mwr_opt import __version__

    paths = sorted((REPO / "problems").glob("*.toml")) + sorted(
        (REPO / "problems" / "seams").glob("*.toml")
    )
    cells = []
    for path in paths:
        inputs = pipeline_inputs(path)
        if inputs is None:
            continue
        row = measure(inputs, args.repeat)
        cells.append(
            (
                path.stem,
                str(row["points"]),
                str(row["toppra_points"]),
                f"{row['whole_s'] * 1e3:.2f}",
                f"{row['split_s'] * 1e3:.2f}",
                f"{row['whole_s'] / row['split_s']:.1f}×",
                f"{row['difference']:.1e}",
            )
        )
    print(
        f"mwr-opt {__version__}, Python {platform.python_version()} on {platform.machine()}; "
        f"median of {args.repeat} calls per side, alternating, in one process."
    )
    print()
    print(format_table(HEADER, cells, 1, args.markdown))
    return 0


if __name__ == "__main__":
    sys.exit(main())
