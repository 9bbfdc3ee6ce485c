"""``mwr-opt export SOLUTION --format F [--rate HZ] --out PATH``: the servo trajectory for a
controller (CSV, Parquet, a JointTrajectory as YAML, a ROS 2 bag).

The problem the solution was planned for (its robot, limits and error threshold) is
``--problem``, or the file the solution names (as ``mwr-opt animate`` finds it). Prints
what was written and the decimation's error (the quintic replay's largest joint error and
TCP deviation, its use of the limits). Exit codes: 0 written; 2 invalid input, a solution
without servo samples, or a refused rate (one line on stderr, nothing written).
"""

from __future__ import annotations

import argparse


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Add the ``export`` subparser."""
    from mwr_opt.exports.run import DEFAULT_RATE_HZ, FORMATS

    parser = commands.add_parser(
        "export",
        help="write the servo trajectory for a controller (csv, parquet, JointTrajectory "
        "YAML, ROS 2 bag)",
        description="Write the servo trajectory of a planned SOLUTION (strategy 'optimal') "
        "as a CSV or Parquet table (t, q, q̇, q̈ per joint with units, phase, arc on, seam, "
        "TCP and torch direction), a trajectory_msgs/msg/JointTrajectory as YAML (the "
        "trajectory of a FollowJointTrajectory goal), or a ROS 2 bag with MCAP storage "
        "(/mwr/joint_trajectory, /joint_states, /mwr/tcp_path, /mwr/arc_on). --rate keeps "
        "fewer points; it is judged as a joint trajectory controller replays it (quintic "
        "between points) and refused when that breaks a limit or moves the TCP with the arc "
        "on farther from the servo TCP than planner.error_threshold.",
    )
    parser.add_argument("solution", help="solution file (.json or .npz) from 'mwr-opt plan --out'")
    parser.add_argument("--format", required=True, choices=FORMATS, help="the export format")
    parser.add_argument(
        "--out",
        required=True,
        metavar="PATH",
        help="the file to write (.csv, .parquet, .yaml), or for ros2-bag a new folder",
    )
    parser.add_argument(
        "--rate",
        type=float,
        default=None,
        metavar="HZ",
        help=f"points per second, at most the servo rate (default: {DEFAULT_RATE_HZ:g} Hz for "
        "jtraj-yaml and ros2-bag, every servo sample for csv and parquet)",
    )
    parser.add_argument(
        "--problem",
        metavar="PROBLEM",
        help="problem file (TOML) the solution was planned for (default: the file the "
        "solution names, looked for next to the solution file, then in the current folder)",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``mwr-opt export``; return the exit code.

    Raises:
        ExportError: a path that does not fit the format, a solution without servo
            samples, a problem of another robot (``mwr-opt`` exits with 2).
        RateError: a refused rate (``mwr-opt`` exits with 2).
    """
    from mwr_opt.commands.recorded import recorded_problem
    from mwr_opt.exports.errors import ExportError
    from mwr_opt.exports.run import check_export_path, export_solution
    from mwr_opt.problem import load_problem
    from mwr_opt.solution import load_solution

    out = check_export_path(args.out, args.format)
    solution = load_solution(args.solution)
    if args.problem is not None:
        problem = load_problem(args.problem)
    else:
        problem = recorded_problem(solution, args.solution, ExportError)
    report = export_solution(solution, out, args.format, problem=problem, rate_hz=args.rate)
    print(report.to_text())
    return 0
