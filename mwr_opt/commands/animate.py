"""`mwr-opt animate`: a GIF of the robot (vehicle, arm, torch) moving along the seam."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager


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
        "(default: the file the solution names, if it loads as a problem; a relative name "
        "is looked for next to the solution file, then in the current folder)",
    )
    parser.add_argument(
        "--fps", type=int, default=20, help="frames per second, 1..100 (default: 20)"
    )
    parser.add_argument(
        "--frames", type=int, default=120, help="number of frames, 1..100000 (default: 120)"
    )
    parser.add_argument(
        "--dpi",
        type=float,
        default=80.0,
        help="resolution, 10..300; a frame is 8 × 6 inches, 640 × 480 pixels at the default 80",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``mwr-opt animate``; return the exit code."""
    from mwr_opt.animate import (
        AnimationError,
        animate_solution,
        check_animation_options,
        check_animation_path,
    )
    from mwr_opt.commands.recorded import recorded_problem
    from mwr_opt.problem import load_problem
    from mwr_opt.solution import load_solution

    out = check_animation_path(args.out)
    check_animation_options(args.frames, args.fps, args.dpi)
    solution = load_solution(args.solution)
    if args.problem is not None:
        problem = load_problem(args.problem)
    else:
        problem = recorded_problem(solution, args.solution, AnimationError)
    show_progress = not args.quiet and sys.stderr.isatty()
    with _progress_bar(args.frames, enabled=show_progress) as progress:
        path = animate_solution(
            solution,
            problem,
            out,
            frames=args.frames,
            fps=args.fps,
            dpi=args.dpi,
            progress=progress,
        )
    print(
        f"saved     animation: {path} ({args.frames} frames at {args.fps} fps, "
        f"{args.frames / args.fps:.3g} s)"
    )
    return 0


@contextmanager
def _progress_bar(frames: int, enabled: bool) -> Iterator[Callable[[float], None] | None]:
    """A tqdm bar on stderr counting the written frames; None when disabled."""
    if not enabled:
        yield None
        return
    from tqdm.auto import tqdm

    with tqdm(
        total=frames,
        desc="animating",
        unit="frame",
        file=sys.stderr,
        leave=False,
        bar_format="{desc}: {n_fmt}/{total_fmt} frames|{bar}| [{elapsed}<{remaining}]",
    ) as bar:

        def update(fraction: float) -> None:
            done = round(min(max(fraction, 0.0), 1.0) * (frames + 1))  # + 1: writing the file
            bar.update(min(done, frames) - bar.n)

        yield update
