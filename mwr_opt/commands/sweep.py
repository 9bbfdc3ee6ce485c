"""``mwr-opt sweep``: plan, or only check, a problem over a grid or a random sample of its values.

Exit codes: 0 when the sweep ran (even if some points failed, timed out or
lost their worker process: their rows say why); 2 on bad input (a bad
``--set``, an unknown key path, a results file in the way) and when an output
file cannot be written (a full disk, no permission: the journaled points are
kept, ``--resume`` finishes once there is room); 130 when interrupted by
Ctrl-C (the finished points are saved; ``--resume`` finishes the sweep).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

    from mwr_opt.problem import Problem
    from mwr_opt.sweeps import Parameter

EXIT_INTERRUPTED = 130
"""Exit code after Ctrl-C (128 + SIGINT), the shell's convention."""

_LISTED_FAILURES = 3
"""Distinct failure messages the summary shows."""


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` subparser."""
    from mwr_opt.problem import OBJECTIVES, STRATEGIES
    from mwr_opt.sweeps import EXECUTORS, MODES

    parser = commands.add_parser(
        "sweep",
        help="plan or check a problem over a grid or a random sample of limits and settings",
        description="Set entries of PROBLEM at key paths to the values of a grid (every "
        "combination) or a random sample, plan every point (or, with --feasibility-only, "
        "only evaluate Eq. 4 along the reference path, far faster) and write one row per "
        "point: the values, feasible or not, the fastest weld speed, duration, tracking "
        "error, IK calls, the binding limit, the solve time, and the error of a point that "
        "failed. Every finished row goes at once to the journal OUT.jsonl, so an "
        "interrupted sweep loses no finished point and --resume runs only the rest. A point "
        "past --timeout, or whose worker process dies, is a failed row and the sweep goes "
        "on. Exit code 0 when the sweep ran (also with failed points), 2 on bad input or an "
        "output file that cannot be written (disk full), 130 after Ctrl-C.",
    )
    parser.add_argument("problem", help="problem file (TOML)")
    parser.add_argument(
        "--set",
        dest="assignments",
        action="append",
        required=True,
        metavar="PATH=VALUES",
        help="a swept entry, repeatable: PATH=START:STOP:COUNT (evenly spaced; "
        "START:STOP:COUNT:log geometric), PATH=A,B,C, or PATH=VALUE; PATH is a key of the "
        "problem file such as limits.velocity[3], planner.step, seam.velocity[0], "
        "seam.length, planner.weights.vehicle",
    )
    parser.add_argument(
        "--mode",
        choices=MODES,
        default="grid",
        help="grid: every combination (default); random: --samples independent draws, "
        "uniform over START:STOP (log-uniform with :log), or one of a list",
    )
    parser.add_argument("--samples", type=int, help="number of points of --mode random")
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of --mode random (default 0; an error with a grid)",
    )
    parser.add_argument(
        "--feasibility-only",
        action="store_true",
        help="no NLP: the reference path and Eq. 4 along it (fastest speed, binding limit)",
    )
    parser.add_argument(
        "--strategy",
        choices=STRATEGIES,
        help="planning strategy of every point (default: the problem's planner.strategy)",
    )
    parser.add_argument(
        "--objective",
        choices=OBJECTIVES,
        help="objective of the optimal strategy (default: the problem's planner.objective)",
    )
    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="process",
        help="where points run: local processes (default), this process (serial), or a "
        "Dask cluster (--scheduler, else a local one)",
    )
    parser.add_argument(
        "--workers", type=int, help="local processes (default: every CPU this process may use)"
    )
    parser.add_argument(
        "--timeout",
        type=float,
        metavar="SECONDS",
        help="the longest one point may run; a point past it is a failed row with status "
        "'timeout' (its worker process is killed and replaced) and the sweep goes on "
        "(default: no limit; not with --executor dask)",
    )
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://10.0.0.5:8786"
    )
    parser.add_argument(
        "--out", required=True, metavar="FILE", help="results file (.parquet or .csv)"
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue an interrupted sweep from its journal"
    )
    parser.add_argument(
        "--force", action="store_true", help="start over: overwrite FILE and its journal"
    )
    parser.add_argument(
        "--plot",
        metavar="FILE",
        help="draw the fastest weld speed over the swept parameters (one: a line plot; two: "
        "a heatmap with the binding limits) to FILE (.png, .pdf, .svg, ...)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``mwr-opt sweep``; return the exit code."""
    from mwr_opt.problem import load_problem
    from mwr_opt.sweeps import SweepError, SweepInterrupted, journal_path, parse_assignment, sweep

    parameters = [parse_assignment(text, args.mode) for text in args.assignments]
    axes = [parameter.path for parameter in parameters if parameter.varies]
    if args.plot:
        from mwr_opt.plots import check_figure_path

        check_figure_path(args.plot)
        if not 1 <= len(axes) <= 2:
            raise SweepError(
                f"--plot draws one or two swept parameters; this sweep varies {len(axes)}"
                + (f" ({', '.join(axes)})" if axes else "")
            )
    problem = load_problem(args.problem)
    try:
        frame = sweep(
            problem,
            parameters,
            mode=args.mode,
            samples=args.samples,
            seed=args.seed,
            strategy=args.strategy,
            objective=args.objective,
            feasibility_only=args.feasibility_only,
            executor=args.executor,
            workers=args.workers,
            scheduler=args.scheduler,
            out=args.out,
            resume=args.resume,
            force=args.force,
            progress=not args.quiet,
            timeout=args.timeout,
        )
    except SweepInterrupted as interrupted:
        done, total = len(interrupted.frame), interrupted.frame.attrs.get("points", "?")
        print(
            f"mwr-opt sweep: interrupted: {done} of {total} points finished, saved in "
            f"{args.out} (journal {journal_path(args.out)}); run the same command with "
            "--resume to finish",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    print(summary(problem, parameters, frame))
    print(f"saved     results: {args.out} (journal {journal_path(args.out)})")
    if args.plot:
        from mwr_opt.plots import save_figure, sweep_figure

        figure = sweep_figure(frame, axes[0], axes[1] if len(axes) > 1 else None)
        print(f"saved     figure: {save_figure(figure, args.plot)}")
    return 0


def summary(problem: Problem, parameters: Sequence[Parameter], frame: pd.DataFrame) -> str:
    """The report of a finished sweep: points, feasible, failed, time, fastest, binding limits."""
    attrs = frame.attrs
    ok = frame["ok"].astype(bool)
    feasible = frame["feasible"].fillna(False).astype(bool)
    new, resumed = attrs.get("new_points", len(frame)), attrs.get("resumed_points", 0)
    wall = float(attrs.get("wall_time_s", math.nan))
    how = "feasibility only (Eq. 4 along the reference path)"
    if not attrs.get("feasibility_only", False):
        how = "full plans"
    executor = attrs.get("executor", "?")
    workers = attrs.get("workers")
    if workers is not None:
        executor += f", {workers} worker{'s' if workers != 1 else ''}"
    rate = f"{new / wall:.4g} points/s" if new and wall > 0 else "nothing left to run"
    lines = [
        f"problem   {problem.name}  ({problem.source})",
        f"sweep     {attrs.get('mode', 'grid')} of {len(frame)} points, {how}",
        *(f"          {_describe(parameter)}" for parameter in parameters),
        f"points    {new} run now, {resumed} from the journal: {int(feasible.sum())} feasible, "
        f"{int((ok & ~feasible).sum())} infeasible, {int((~ok).sum())} failed",
        f"time      {wall:.3g} s, {rate} ({executor})",
    ]
    speeds = frame["fastest_speed_m_s"].where(ok)
    if speeds.notna().any():
        best = frame.loc[speeds.idxmax()]
        where = ", ".join(f"{p.path} = {_number(best[p.path])}" for p in parameters if p.varies)
        binding = _binding(best)
        lines.append(
            f"fastest   {best['fastest_speed_m_s'] * 1e3:.6g} mm/s"
            + (f" at {where}" if where else "")
            + (f" (binding {binding})" if binding else "")
        )
    counts = Counter(_binding(row, at=False) for _, row in frame[ok].iterrows())
    counts.pop("", None)
    if counts:
        seen = ", ".join(
            f"{name} ({count} point{'s' if count != 1 else ''})"
            for name, count in counts.most_common()
        )
        lines.append(f"binding   {seen}")
    lines.extend(_failures(frame[~ok], parameters))
    return "\n".join(lines)


def _describe(parameter: Parameter) -> str:
    """``limits.velocity[3] = 0.05 … 0.5 (200 values)`` and the like."""
    if parameter.is_range:
        spacing = ", geometric" if parameter.log else ""
        assert parameter.start is not None and parameter.stop is not None
        ends = f"{_number(parameter.start)} … {_number(parameter.stop)}"
        if parameter.count is None:
            return f"{parameter.path} drawn from {ends}{spacing}"
        return f"{parameter.path} = {ends} ({parameter.count} values{spacing})"
    values = ", ".join(_number(value) for value in parameter.values[:6])
    more = ", …" if len(parameter.values) > 6 else ""
    return f"{parameter.path} = {values}{more}"


def _number(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def _binding(row: Any, at: bool = True) -> str:
    """``theta3 velocity_max`` (``at s = 12 mm`` with ``at``), or "" when none is known."""
    if not row["binding_joint"]:
        return ""
    text = f"{row['binding_joint']} velocity_{row['binding_side']}"
    if at and row.get("binding_place"):
        text += f" at {row['binding_place']}"
    elif at and math.isfinite(row["binding_s_m"]):
        text += f" at s = {row['binding_s_m'] * 1e3:.4g} mm"
    return text


def _failures(failed: pd.DataFrame, parameters: Sequence[Parameter]) -> list[str]:
    """The failed points: how many of each error, and the first few distinct messages."""
    if failed.empty:
        return []
    kinds = Counter(failed["error_type"])
    lines = [
        f"failed    {len(failed)} point{'s' if len(failed) != 1 else ''}: "
        + ", ".join(f"{name} × {count}" for name, count in kinds.most_common())
    ]
    for message, group in list(failed.groupby("message", sort=False))[:_LISTED_FAILURES]:
        first = group.iloc[0]
        where = ", ".join(f"{p.path} = {_number(first[p.path])}" for p in parameters)
        lines.append(f"          point {first['index']} ({where}): {message}")
    return lines
