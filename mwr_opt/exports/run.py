"""``export_solution()``: a solution's servo trajectory in a controller's format.

Formats (:data:`FORMATS`) and the paths they take:

- ``csv`` (``.csv``) and ``parquet`` (``.parquet``): the sample table of
  :mod:`mwr_opt.exports.tables`; by default every servo sample;
- ``jtraj-yaml`` (``.yaml``/``.yml``): a ``trajectory_msgs/msg/JointTrajectory``
  (:mod:`mwr_opt.exports.ros`); by default at :data:`DEFAULT_RATE_HZ` (100 Hz);
- ``ros2-bag`` (a new folder, no file suffix): a rosbag2 with MCAP storage and the topics
  of :data:`mwr_opt.exports.ros.BAG_TOPICS`; by default at 100 Hz.

A rate keeps the servo samples of :func:`mwr_opt.exports.decimate.knot_indices` and is
judged by the controller's quintic replay (:func:`~mwr_opt.exports.decimate.decimate`);
a refused rate writes nothing. Files are written to a temporary name beside the target
and renamed (a bag folder likewise), so a failure or an interrupt leaves nothing behind.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mwr_opt import text
from mwr_opt.coordinates import JOINT_NAMES, JOINT_UNITS
from mwr_opt.exports.decimate import Decimation, decimate, servo_rate_hz
from mwr_opt.exports.errors import ExportError
from mwr_opt.exports.ros import trajectory_yaml, write_bag
from mwr_opt.exports.tables import COLUMN_UNITS, sample_columns, write_csv, write_parquet
from mwr_opt.files import atomic_write
from mwr_opt.problem import Problem
from mwr_opt.robot import contract_points
from mwr_opt.solution import ARC_ON, PHASES, ServoSamples, Solution

__all__ = [
    "DEFAULT_RATE_HZ",
    "FORMATS",
    "ExportReport",
    "check_export_path",
    "export_solution",
]

FORMATS = ("csv", "parquet", "jtraj-yaml", "ros2-bag")
"""The export formats."""

_SUFFIXES = {"csv": (".csv",), "parquet": (".parquet",), "jtraj-yaml": (".yaml", ".yml")}
_FILE_SUFFIXES = (".csv", ".parquet", ".yaml", ".yml", ".json", ".npz", ".mcap", ".db3")

DEFAULT_RATE_HZ = 100.0
"""The rate of ``jtraj-yaml`` and ``ros2-bag`` when none is given [Hz] (at most the servo
rate); ``csv`` and ``parquet`` keep every servo sample."""

_GEOMETRY_TOLERANCE = 1e-6
"""How far [m] the solution's TCP may lie from the FK of its q on the problem's robot."""

EXPORT_SCHEME = "mwr_opt.exports/1"
"""Names the layout of the provenance JSON (Parquet schema metadata, bag custom data)."""


@dataclass(frozen=True)
class ExportReport:
    """What :func:`export_solution` wrote.

    path: the file or bag folder; format: one of :data:`FORMATS`; decimation: the rate,
    its knots and its replay error; servo_samples: S; size_bytes: the file's size (the
    bag folder's files together); seconds: the time it took [s], judging included;
    problem_matches: whether the problem hashes as the one the solution was planned for
    (False: planned with ``--set`` or a changed file; its limits were used all the same).
    """

    path: Path
    format: str
    decimation: Decimation
    servo_samples: int
    size_bytes: int
    seconds: float
    problem_matches: bool

    def to_text(self) -> str:
        """The report as ``mwr-opt export`` prints it (three or four lines)."""
        d = self.decimation
        rate = (
            f"every servo sample ({text.number(d.servo_rate_hz)} Hz)"
            if d.full_rate
            else f"{text.number(d.rate_hz)} Hz of {self.servo_samples} servo samples at "
            f"{text.number(d.servo_rate_hz)} Hz"
        )
        errors = ", ".join(
            f"{name} {value:.3g} {unit}"
            for name, value, unit in zip(JOINT_NAMES, d.max_joint_error, JOINT_UNITS, strict=True)
        )
        velocity, acceleration = (
            int(np.argmax(d.velocity_usage)),
            int(np.argmax(d.acceleration_usage)),
        )
        lines = [
            f"exported  {self.format}: {self.path} ({len(d.knots)} points, {rate}; "
            f"{_size(self.size_bytes)} in {self.seconds:.3g} s)",
            f"replay    quintic between points, max joint error: {errors}",
            f"          TCP within {text.length(d.max_tcp_deviation_m)} of the servo TCP, "
            f"{text.length(d.max_arc_on_tcp_deviation_m)} with the arc on "
            f"(threshold {text.length(d.threshold_m)})",
            f"limits    replay at most {100 * d.velocity_usage[velocity]:.4g} % of "
            f"{JOINT_NAMES[velocity]}'s velocity limit, "
            f"{100 * d.acceleration_usage[acceleration]:.4g} % of "
            f"{JOINT_NAMES[acceleration]}'s acceleration limit",
        ]
        if not self.problem_matches:
            lines.append(
                "note      the problem differs from the one the solution was planned for "
                "(problem_hash): its limits and threshold were used"
            )
        return "\n".join(lines)


def _size(size: int) -> str:
    for scale, unit in ((2**20, "MiB"), (2**10, "KiB")):
        if size >= scale:
            return f"{size / scale:.3g} {unit}"
    return f"{size} B"


def check_export_path(path: str | Path, format: str) -> Path:
    """``path`` as a Path if it fits ``format`` and can be written.

    Raises:
        ExportError: an unknown format, a suffix of another format (csv ``.csv``, parquet
            ``.parquet``, jtraj-yaml ``.yaml``/``.yml``, ros2-bag a folder name without a
            file suffix), a missing folder, a bag folder that exists already, or a file
            path that is a folder.
    """
    if format not in FORMATS:
        raise ExportError(f"unknown export format {format!r}; choose one of {', '.join(FORMATS)}")
    try:
        path = Path(path)
    except TypeError:
        raise ExportError(f"export path: expected a file name, got {path!r}") from None
    suffix = path.suffix.lower()
    if format == "ros2-bag":
        if suffix in _FILE_SUFFIXES:
            raise ExportError(
                f"{path}: a ROS 2 bag is a folder (metadata.yaml and {path.stem}.mcap), not a "
                f"{suffix} file; give a folder name without a suffix, e.g. {path.stem}"
            )
    elif suffix not in _SUFFIXES[format]:
        wanted = " or ".join(_SUFFIXES[format])
        raise ExportError(
            f"{path}: format {format} writes a {wanted} file, not "
            f"{suffix or 'one without a suffix'}; change the suffix or the format"
        )
    parent = path.parent
    if not parent.is_dir():
        raise ExportError(f"{path}: folder {str(parent)!r} does not exist")
    if format == "ros2-bag" and (path.exists() or path.is_symlink()):
        raise ExportError(
            f"{path}: exists already; a bag is written to a new folder (as ros2 bag record "
            "does): remove it or choose another name"
        )
    if format != "ros2-bag" and path.is_dir():
        raise ExportError(f"{path}: is a folder; give a file name")
    return path


def export_solution(
    solution: Solution,
    path: str | Path,
    format: str,
    *,
    problem: Problem,
    rate_hz: float | None = None,
) -> ExportReport:
    """Write the servo trajectory of ``solution`` to ``path`` in ``format``; return the report.

    problem: the problem the solution was planned for: its robot gives the TCP and torch
    direction (contract FK), its limits and ``planner.error_threshold`` judge the rate.
    rate_hz: the rate [Hz] of the exported points, at most the servo rate (default: every
    servo sample for csv and parquet, :data:`DEFAULT_RATE_HZ` for jtraj-yaml and ros2-bag).

    Raises:
        ExportError: an unknown format, a path that does not fit it, a solution without
            servo samples (strategies ik, screw, hybrid, or a file saved without them), a
            problem of another robot, or writing failed.
        RateError: the rate is out of range or its quintic replay breaks a limit or leaves
            the servo TCP with the arc on by more than the threshold (nothing is written).
    """
    started = time.perf_counter()
    out = check_export_path(path, format)
    servo = _servo(solution)
    _check_robot(solution, problem)
    if rate_hz is None and format in ("jtraj-yaml", "ros2-bag"):
        rate_hz = min(DEFAULT_RATE_HZ, servo_rate_hz(servo.t))
    decimation = decimate(servo, problem, rate_hz)
    rows = decimation.knots
    from mwr_opt.fingerprint import problem_hash

    matches = problem_hash(problem) == solution.metadata.get("problem_hash")
    provenance = _provenance(solution, decimation)
    try:
        if format in ("csv", "parquet"):
            columns = sample_columns(servo, problem.geometry, rows)
            if format == "csv":
                write_csv(out, columns)
            else:
                write_parquet(out, columns, {**provenance, "units": COLUMN_UNITS})
        elif format == "jtraj-yaml":
            comments = [
                "trajectory_msgs/msg/JointTrajectory (the trajectory of a "
                "control_msgs/action/FollowJointTrajectory goal)",
                # !a (ascii): a name from a file may hold a line break, which would end the comment
                f"written by mwr-opt {provenance['package_version']!a} from "
                f"{solution.problem_name!a} ({solution.strategy!a})",
                f"{len(rows)} points at {text.number(decimation.rate_hz)} Hz of the "
                f"{text.number(decimation.servo_rate_hz)} Hz servo trajectory; quintic replay: "
                f"max joint error {float(decimation.max_joint_error.max()):.3g}, TCP within "
                f"{text.length(decimation.max_tcp_deviation_m)}",
                "units: m, rad, m/s, rad/s, m/s^2, rad/s^2 (joint y prismatic, theta1..5 revolute)",
            ]
            atomic_write(out, lambda handle: trajectory_yaml(servo, rows, comments, handle))
        else:
            write_bag(out, servo, problem.geometry, rows, provenance)
    except OSError as error:
        raise ExportError(f"{out}: cannot write the {format} export ({error})") from error
    return ExportReport(
        path=out,
        format=format,
        decimation=decimation,
        servo_samples=len(servo.t),
        size_bytes=_bytes(out),
        seconds=time.perf_counter() - started,
        problem_matches=matches,
    )


def _servo(solution: Solution) -> ServoSamples:
    """The servo samples of ``solution``, or an ExportError saying how to get them."""
    if not isinstance(solution, Solution):
        raise ExportError(f"expected a Solution, got {type(solution).__name__}")
    servo = solution.servo
    if servo is None:
        raise ExportError(
            f"the solution of strategy {solution.strategy!r} has no servo trajectory (only "
            "the 'optimal' strategy samples one, at the servo period); plan with "
            '--strategy optimal (planner.strategy = "optimal") and export that solution'
        )
    if servo.omitted:
        raise ExportError(
            "the solution file holds only the summary of its servo trajectory (saved with "
            "servo=False); save the plan with its servo samples and export that file"
        )
    return servo


def _check_robot(solution: Solution, problem: Problem) -> None:
    """The solution's recorded TCP must be the FK of its q on ``problem``'s robot."""
    if not isinstance(problem, Problem):
        raise ExportError(f"problem: expected a Problem, got {type(problem).__name__}")
    recorded = np.asarray(solution.tcp_position, dtype=float)
    tcp = contract_points(problem.geometry, solution.q)["tcp"]
    offset = float(np.max(np.linalg.norm(recorded - tcp, axis=1))) if len(tcp) else 0.0
    if not offset <= _GEOMETRY_TOLERANCE:
        raise ExportError(
            f"the solution's TCP lies up to {text.length(offset)} from what the robot of "
            f"problem {problem.name!r} gives for its joint path: it was planned for another "
            "robot; give the problem it was planned for"
        )


def _provenance(solution: Solution, decimation: Decimation) -> dict[str, Any]:
    """The JSON provenance of an export (Parquet schema metadata, bag custom data)."""
    metadata = solution.metadata
    return {
        "scheme": EXPORT_SCHEME,
        "package_version": str(metadata.get("package_version", "")),
        "problem_name": solution.problem_name,
        "source": str(metadata.get("source", "")),
        "problem_hash": str(metadata.get("problem_hash", "")),
        "strategy": solution.strategy,
        "joint_names": list(JOINT_NAMES),
        "joint_units": list(JOINT_UNITS),
        "phases": list(PHASES),
        "arc_on_phases": [PHASES[code] for code in sorted(ARC_ON)],
        "decimation": decimation.summary(),
    }


def _bytes(path: Path) -> int:
    if path.is_dir():
        return sum(entry.stat().st_size for entry in os.scandir(path) if entry.is_file())
    return path.stat().st_size
