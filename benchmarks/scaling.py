"""Compute time and peak memory of the ``optimal`` pipeline against the seam length.

The problem is ``problems/long_seam_y.toml`` (the vehicle carries the weld at
about 8 mm/s, step 0.1 s, servo period 1 ms) with the seam length set to each
``--lengths`` value and the vehicle's position limits widened to [−1, L + 5] m.
Up to the original 1.2 m the seam keeps its small x component (0.5 mm/s);
beyond, that component shrinks as 1.2/L so the arm's radial drift stays the
78 mm of the original seam (the arm cannot reach a drift growing with the
length). The torch is tilted by θ4 = −0.3 rad at the start (long_seam_y's is
vertical), as in the first runs recorded in docs/reliability.md, so the numbers
compare; ``--vertical`` keeps the vertical torch, where the ``track`` NLP uses
the J1/J5 redundancy (it completes at every length since the NLP's knots keep
clear of cos θ1 = 0; docs/reliability.md, Scale). Tracking
steps grow as L / (speed · step), 25,000 at 20 m, and servo samples as
L / (speed · period), 2.5 million at 20 m.

Each length is planned in a **fresh subprocess**, so the peak resident set
size (``resource.getrusage(RUSAGE_SELF).ru_maxrss``) is that plan's alone; a
baseline child that only imports the package and loads the problem gives the
memory subtracted from it. Reported per length: ``stats.compute_time_s``
(the pipeline from the reference path to the Solution), the wall time of the
``plan`` call, the peak RSS above the baseline, tracking steps, NLP segments
and servo samples. The exponents b of ``time ∝ L^b`` and ``memory ∝ L^b`` are
fitted by least squares in log-log, over the lengths ≥ 1 m (where the
length-proportional work dominates) and over all lengths; "peak RSS above
shortest" fits the memory less that of the shortest plan (the CasADi/IPOPT
solvers and TOPP-RA's setup, a constant ≈ 25 MB), i.e. the samples' share.
``wall`` includes building the NLP solver (≈ 0.6 s, once per process).

Usage: ``python benchmarks/scaling.py [--vertical] [--lengths 0.05 0.2 1 5 20] [--markdown]``
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tables import format_table  # benchmarks/tables.py: the scripts run from this folder

REPO = Path(__file__).resolve().parents[1]
PROBLEM = REPO / "problems" / "long_seam_y.toml"
LENGTHS = (0.05, 0.2, 1.0, 5.0, 20.0)
ORIGINAL_LENGTH = 1.2  # [m] long_seam_y's seam
TILT = -0.3  # [rad] θ4 at the start: a tilted torch (see the module docstring)
THETA4 = 4
FIT_FROM = 1.0  # [m]: the "long" fit uses the lengths from here on

HEADER = (
    "length [m]",
    "compute [s]",
    "wall [s]",
    "peak RSS [MB]",
    "tracking steps",
    "NLP segments",
    "servo samples",
    "time / servo sample [µs]",
)


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of this script."""
    parser = argparse.ArgumentParser(
        description="Time and peak memory of the optimal pipeline against the seam length."
    )
    parser.add_argument(
        "--lengths",
        type=float,
        nargs="+",
        default=list(LENGTHS),
        help=f"seam lengths [m] (default: {' '.join(map(str, LENGTHS))})",
    )
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    parser.add_argument(
        "--vertical",
        action="store_true",
        help="keep long_seam_y's vertical torch (the NLP uses the J1/J5 redundancy)",
    )
    parser.add_argument("--child", type=float, help=argparse.SUPPRESS)  # one length, JSON out
    parser.add_argument("--baseline", action="store_true", help=argparse.SUPPRESS)
    return parser


# --------------------------------------------------------------------------- the child


def scaled_problem(length: float, vertical: bool = False) -> Any:
    """long_seam_y with a seam of ``length`` [m] and room for the vehicle to carry it.

    vertical: keep the problem's vertical torch instead of tilting it by ``TILT``.
    """
    from mwr_opt.problem import load_problem, with_values

    base = load_problem(PROBLEM)
    lateral = float(base.seam.velocity[0]) * min(1.0, ORIGINAL_LENGTH / length)
    tilt = {} if vertical else {f"start.q[{THETA4}]": TILT}
    return with_values(
        base,
        {
            **tilt,
            "seam.velocity[0]": lateral,
            "seam.length": length,
            "limits.position_min[0]": -1.0,
            "limits.position_max[0]": max(2.0, length + 5.0),
        },
    )


def _peak_rss_bytes() -> int:
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak if sys.platform == "darwin" else peak * 1024)  # Linux reports KiB


def child(length: float | None, vertical: bool = False) -> dict[str, Any]:
    """Plan one length (None: only import and load, the baseline); the row as a dict."""
    import time

    from mwr_opt.strategies import plan

    if length is None:
        scaled_problem(1.0)
        return {"peak_rss_bytes": _peak_rss_bytes()}
    problem = scaled_problem(length, vertical)
    started = time.perf_counter()
    solution = plan(problem, "optimal")
    wall = time.perf_counter() - started
    return {
        "length_m": length,
        "status": solution.status.value,
        "compute_time_s": solution.stats.compute_time_s,
        "wall_time_s": wall,
        "phase_times_s": solution.stats.phase_times_s,
        "peak_rss_bytes": _peak_rss_bytes(),
        "tracking_steps": len(solution.t),
        "nlp_segments": solution.nlp.segments if solution.nlp else 0,
        "servo_samples": solution.servo.samples if solution.servo else 0,
        "weld_speed_m_s": solution.weld.speed_m_s if solution.weld else math.nan,
        "theta1_redundancy": solution.weld.theta1_redundancy if solution.weld else None,
    }


def run_child(arguments: Sequence[str]) -> dict[str, Any]:
    """This script in a fresh interpreter with ``arguments``; its JSON answer."""
    done = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), *arguments],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"child {arguments} failed:\n{done.stderr}")
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


# --------------------------------------------------------------------------- the fit


def exponent(lengths: Sequence[float], values: Sequence[float]) -> float:
    """b of ``value ∝ length^b`` by least squares in log-log (NaN with fewer than 2 points)."""
    pairs = [(math.log(x), math.log(y)) for x, y in zip(lengths, values, strict=True) if y > 0]
    if len(pairs) < 2:
        return math.nan
    mean_x = sum(x for x, _ in pairs) / len(pairs)
    mean_y = sum(y for _, y in pairs) / len(pairs)
    sxx = sum((x - mean_x) ** 2 for x, _ in pairs)
    sxy = sum((x - mean_x) * (y - mean_y) for x, y in pairs)
    return sxy / sxx if sxx > 0 else math.nan


def exponents(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Fitted exponents of compute time, wall time and memory, long lengths and all."""
    fits: dict[str, dict[str, float]] = {}
    for name, chosen in (
        (f"L >= {FIT_FROM:g} m", [r for r in rows if r["length_m"] >= FIT_FROM]),
        ("all lengths", list(rows)),
    ):
        lengths = [r["length_m"] for r in chosen]
        fixed = min(r["memory_bytes"] for r in rows)  # the shortest plan: solvers, no samples
        fits[name] = {
            "compute time": exponent(lengths, [r["compute_time_s"] for r in chosen]),
            "wall time": exponent(lengths, [r["wall_time_s"] for r in chosen]),
            "peak RSS": exponent(lengths, [r["memory_bytes"] for r in chosen]),
            "peak RSS above shortest": exponent(
                lengths, [r["memory_bytes"] - fixed for r in chosen]
            ),
        }
    return fits


# --------------------------------------------------------------------------- output


def format_rows(rows: Sequence[dict[str, Any]]) -> list[tuple[str, ...]]:
    """The table's cells."""
    cells = []
    for r in rows:
        servo = r["servo_samples"]
        cells.append(
            (
                f"{r['length_m']:g}",
                f"{r['compute_time_s']:.2f}",
                f"{r['wall_time_s']:.2f}",
                f"{r['memory_bytes'] / 1e6:.1f}",
                str(r["tracking_steps"]),
                str(r["nlp_segments"]),
                f"{servo:,}",
                f"{1e6 * r['compute_time_s'] / servo:.2f}" if servo else "-",
            )
        )
    return cells


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark (or, with the hidden ``--child``, one measurement)."""
    args = build_parser().parse_args(argv)
    if args.baseline or args.child is not None:
        print(json.dumps(child(None if args.baseline else args.child, args.vertical)))
        return 0
    baseline = run_child(["--baseline"])["peak_rss_bytes"]
    rows = []
    for length in sorted(args.lengths):
        row = run_child(["--child", repr(length), *(["--vertical"] if args.vertical else [])])
        row["memory_bytes"] = row["peak_rss_bytes"] - baseline
        rows.append(row)
        print(
            f"# {length:g} m: {row['status']}, {row['compute_time_s']:.2f} s, "
            f"{row['memory_bytes'] / 1e6:.1f} MB, θ1 redundancy {row['theta1_redundancy']}",
            file=sys.stderr,
            flush=True,
        )
    print(
        f"optimal pipeline on long_seam_y scaled in length; {platform.python_version()}, "
        f"{platform.machine()}; baseline RSS (imports + problem) {baseline / 1e6:.1f} MB"
    )
    print()
    print(format_table(HEADER, format_rows(rows), 0, args.markdown))
    print()
    fits = exponents(rows)
    quantities = ("compute time", "wall time", "peak RSS", "peak RSS above shortest")
    cells = [(name, *(f"{fit[q]:.2f}" for q in quantities)) for name, fit in fits.items()]
    print(format_table(("fitted exponent b (∝ L^b)", *quantities), cells, 1, args.markdown))
    phases = sorted({p for r in rows for p in r["phase_times_s"]})
    print()
    phase_cells = [
        (f"{r['length_m']:g}", *(f"{r['phase_times_s'].get(p, 0.0):.3f}" for p in phases))
        for r in rows
    ]
    print(
        format_table(("length [m]", *(f"{p} [s]" for p in phases)), phase_cells, 0, args.markdown)
    )
    incomplete = [r["length_m"] for r in rows if r["status"] != "complete"]
    if incomplete:
        print(f"\nincomplete plans at {incomplete} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
