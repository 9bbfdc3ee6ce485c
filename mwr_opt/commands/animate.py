"""`mwr-opt animate`: a GIF of the robot (vehicle, arm, torch) moving along the seam."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mwr_opt.problem import Problem
    from mwr_opt.solution import Solution

_SHOWN_PATH_CHARS = 300
"""Longest file name an error shows (a solution's recorded name may be anything)."""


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
    from mwr_opt.animate import animate_solution, check_animation_options, check_animation_path
    from mwr_opt.problem import load_problem
    from mwr_opt.solution import load_solution

    out = check_animation_path(args.out)
    check_animation_options(args.frames, args.fps, args.dpi)
    solution = load_solution(args.solution)
    if args.problem is not None:
        problem = load_problem(args.problem)
    else:
        problem = _recorded_problem(solution, args.solution)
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


def _recorded_problem(solution: Solution, solution_file: str) -> Problem:
    """The problem of the file the solution names (``metadata["source"]``).

    A relative name is looked for next to the solution file, then in the current
    folder (a solution keeps the name as it was given to ``plan``). Only a file that
    loads as a problem is used, the one whose content matches the solution's
    ``problem_hash`` first; nothing of a file that does not load is shown (the
    name may point anywhere).

    Raises:
        AnimationError: the solution names no file, or none of the places holds a
            problem file; the message lists where it looked and what it found.
    """
    from mwr_opt.animate import AnimationError
    from mwr_opt.errors import ProblemError, _short_repr
    from mwr_opt.fingerprint import problem_hash
    from mwr_opt.problem import load_problem

    source = solution.metadata.get("source")
    if not isinstance(source, str) or not source.strip() or source.startswith("<"):
        raise AnimationError(
            f"{solution_file}: the solution names no problem file (source "
            f"{_short_repr(source)}); pass --problem PROBLEM"
        )
    looked: list[str] = []
    loaded: list[Problem] = []
    for candidate in _candidates(source, solution_file):
        shown = _short_repr(os.path.abspath(candidate), _SHOWN_PATH_CHARS)
        try:
            found, exists = candidate.is_file(), candidate.exists()
        except (OSError, ValueError):  # a name too long, a NUL byte
            found = exists = False
        if not found:
            looked.append(f"{shown} ({'not a regular file' if exists else 'no such file'})")
            continue
        try:
            problem = load_problem(candidate)
        except ProblemError:
            looked.append(f"{shown} (not a valid problem file; mwr-opt check says why)")
            continue
        if problem_hash(problem) == solution.metadata.get("problem_hash"):
            return problem
        loaded.append(problem)
    if loaded:
        return loaded[0]  # planned with --set, or the file changed: the robot check decides
    raise AnimationError(
        f"{solution_file}: the problem file it was planned from, recorded as "
        f"{_short_repr(source, _SHOWN_PATH_CHARS)}, was looked for at {' and '.join(looked)}; "
        "pass --problem PROBLEM"
    )


def _candidates(source: str, solution_file: str) -> list[Path]:
    """Where a recorded problem file may be: as given if absolute, else beside the solution
    file and in the current folder (each place once)."""
    recorded = Path(source)
    if recorded.is_absolute():
        return [recorded]
    places = [Path(solution_file).parent / recorded, recorded]
    unique: list[Path] = []
    for place in places:
        if all(os.path.abspath(place) != os.path.abspath(seen) for seen in unique):
            unique.append(place)
    return unique
