"""``mwr-opt urdf PROBLEM --out FILE.urdf [--limits]``: a URDF of the problem's robot.

Writes the URDF (joint placements and axes as :mod:`mwr_opt.robot`'s Pinocchio
model, the problem's position and velocity limits, simple visuals) and, with
``--limits``, the ros2_control / MoveIt ``<stem>.joint_limits.yaml`` beside it.
Exit codes: 0 written; 2 invalid problem or output path (one line on stderr,
no file written).
"""

from __future__ import annotations

import argparse


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Add the ``urdf`` subparser."""
    parser = commands.add_parser(
        "urdf",
        help="write a URDF of the robot (and a ros2_control joint_limits.yaml)",
        description="Write a URDF of the robot of PROBLEM: the vehicle's prismatic joint "
        "along world y, the five revolute joints, a 'tcp' link at the torch tip with the "
        "tool orientation, the problem's position limits and its velocity limits made "
        "symmetric (min(|velocity_min|, velocity_max)), a placeholder effort, and simple "
        "visuals. With --limits also the ros2_control / MoveIt joint limits (position, "
        "velocity, acceleration, jerk) as STEM.joint_limits.yaml beside it.",
    )
    parser.add_argument("problem", help="problem file (TOML)")
    parser.add_argument("--out", required=True, metavar="FILE", help="the URDF to write (.urdf)")
    parser.add_argument(
        "--limits",
        action="store_true",
        help="also write the joint limits file beside it (mwr.urdf -> mwr.joint_limits.yaml)",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``mwr-opt urdf``; return the exit code.

    Raises:
        ProblemError: the problem file is invalid (``mwr-opt`` exits with 2).
        URDFError: the output path is not a .urdf file in an existing folder, or
            writing failed (``mwr-opt`` exits with 2).
    """
    from mwr_opt.problem import load_problem
    from mwr_opt.urdf import check_urdf_path, write_urdf

    out = check_urdf_path(args.out)
    problem = load_problem(args.problem)
    for path in write_urdf(problem, out, limits_yaml=args.limits):
        what = "URDF" if path == out else "joint limits"
        print(f"saved     {what}: {path}")
    return 0
