"""`mwr-opt animate`: a GIF of the robot (vehicle, arm, torch) moving along the seam."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mwr_opt.solution import Solution


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Add the ``animate`` subparser."""
    parser = commands.add_parser(
        "animate",
        help="draw the robot moving along the seam into a GIF",
        description="Draw the vehicle, the arm and the torch of a planned SOLUTION moving "
        "along the seam (3D, equal scale, fixed axes), with the ideal seam dashed, the TCP "
        "trace and the position error in each frame's title, and write an animated GIF. "
        "The frames are evenly spaced in time over the servo samples of an 'optimal' plan, "
        "or over the knots of the other strategies.",
    )
    parser.add_argument("solution", help="solution file (.json or .npz) from 'mwr-opt plan --out'")
    parser.add_argument("--out", required=True, metavar="FILE", help="the GIF to write (.gif)")
    parser.add_argument(
        "--problem",
        metavar="PROBLEM",
        help="problem file (TOML) the solution was planned for, for the robot's geometry "
        "(default: the file the solution names; a relative name is taken from the "
        "current folder)",
    )
    parser.add_argument(
        "--fps", type=int, default=20, help="frames per second, 1..100 (default: 20)"
    )
    parser.add_argument("--frames", type=int, default=120, help="number of frames (default: 120)")
    parser.add_argument(
        "--dpi",
        type=float,
        default=80.0,
        help="resolution; a frame is 8 × 6 inches, 640 × 480 pixels at the default 80",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``mwr-opt animate``; return the exit code."""
    from mwr_opt.animate import animate_solution, check_animation_options, check_animation_path
    from mwr_opt.problem import load_problem
    from mwr_opt.solution import load_solution

    out = check_animation_path(args.out)
    check_animation_options(args.frames, args.fps, args.dpi)
    solution = load_solution(args.solution)
    problem_file = args.problem if args.problem is not None else _recorded_problem(solution, args)
    problem = load_problem(problem_file)
    path = animate_solution(solution, problem, out, frames=args.frames, fps=args.fps, dpi=args.dpi)
    print(
        f"saved     animation: {path} ({args.frames} frames at {args.fps} fps, "
        f"{args.frames / args.fps:.3g} s)"
    )
    return 0


def _recorded_problem(solution: Solution, args: argparse.Namespace) -> str:
    """The problem file the solution names (metadata["source"]), if it still exists."""
    from mwr_opt.animate import AnimationError

    source = solution.metadata.get("source")
    if not isinstance(source, str) or not source or source.startswith("<"):
        raise AnimationError(
            f"{args.solution}: the solution names no problem file (source {source!r}); "
            "pass --problem PROBLEM"
        )
    if not Path(source).is_file():
        raise AnimationError(
            f"{args.solution}: the problem file it was planned from, {source!r}, is gone; "
            "pass --problem PROBLEM"
        )
    return source
