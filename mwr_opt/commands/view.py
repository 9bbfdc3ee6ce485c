"""``mwr-opt view SOLUTION --html FILE.html``: an interactive 3D view of a plan in one HTML file.

The robot (the URDF's visuals posed by FK), the seam, the TCP trace coloured by speed
or speed margin, the phases, a time slider and Play (:mod:`mwr_opt.view3d`). The
file opens offline: plotly.js is embedded. Exit codes: 0 written; 2 invalid
input (an option out of range, a solution without servo samples or planned for
another robot, an output path that is not .html in an existing folder; one line
on stderr, no file written).
"""

from __future__ import annotations

import argparse


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Add the ``view`` subparser (its choices and ranges are :mod:`mwr_opt.view3d`'s, written
    out here so that building the parser imports no plotting library; a test checks them)."""
    parser = commands.add_parser(
        "view",
        help="write an interactive 3D view of a plan (HTML, opens offline)",
        description="Write an interactive 3D view of a planned SOLUTION to one HTML file "
        "that opens offline in a browser (plotly.js embedded): the robot (the visuals of "
        "its URDF, posed by FK) moving along the plan, the seam, the TCP trace coloured by "
        "its speed or its speed margin (how much faster the motion could run before a "
        "velocity limit), a marker where each phase begins, a time slider and Play. The "
        "frames are evenly spaced in time over the servo samples of an 'optimal' plan, or "
        "over the knots of the other strategies.",
    )
    parser.add_argument("solution", help="solution file (.json or .npz) from 'mwr-opt plan --out'")
    parser.add_argument(
        "--html", required=True, metavar="FILE", help="the HTML file to write (.html)"
    )
    parser.add_argument(
        "--problem",
        metavar="PROBLEM",
        help="problem file (TOML) the solution was planned for, for the robot's geometry and "
        "velocity limits (default: the file the solution names, if it loads as a problem; a "
        "relative name is looked for next to the solution file, then in the current folder)",
    )
    parser.add_argument(
        "--colour",
        choices=("speed", "margin"),
        default="speed",
        help="what colours the TCP trace: its speed [mm/s] or its speed margin, the factor "
        "by which the limits would let it run faster (default: speed)",
    )
    parser.add_argument(
        "--frames",
        type=int,
        default=100,
        help="number of animation frames, 1..500 (default: 100); each adds about 10 kB to the file",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``mwr-opt view``; return the exit code.

    Raises:
        ViewError: an option is out of range, the output path is not .html in an existing
            folder, the solution cannot be viewed, or writing failed (``mwr-opt`` exits 2).
        SolutionError, ProblemError: the solution or problem file is invalid (exit 2).
    """
    import os

    from mwr_opt.commands.recorded import recorded_problem
    from mwr_opt.problem import load_problem
    from mwr_opt.solution import load_solution
    from mwr_opt.view3d import ViewError, check_view_options, check_view_path, write_view

    out = check_view_path(args.html)
    check_view_options(args.frames, args.colour)
    solution = load_solution(args.solution)
    if args.problem is not None:
        problem = load_problem(args.problem)
    else:
        problem = recorded_problem(solution, args.solution, ViewError)
    path = write_view(solution, problem, out, colour=args.colour, frames=args.frames)
    size = os.path.getsize(path)
    print(f"saved     view: {path} ({size / 1e6:.3g} MB, trace coloured by {args.colour})")
    return 0
