"""A URDF of the MWR, and the ros2_control / MoveIt joint limits file beside it.

The URDF reproduces the joint placements and axes of
:func:`mwr_opt.robot.build_pinocchio_model` (itself tested against the
contract of docs/design.md, :func:`~mwr_opt.robot.contract_points`):

=========== ========== =========== ============================ ==========================
joint       type       parent      origin in the parent [m]     axis (the contract's)
=========== ========== =========== ============================ ==========================
``y``       prismatic  ``world``   0                            world y
``theta1``  revolute   ``vehicle`` ``base_offset``              z through the arm base
``theta2``  revolute   ``link1``   (0, 0, a1): p2               y: n = (−s1, c1, 0)
``theta3``  revolute   ``link2``   (0, 0, a2): p3               y: n
``theta4``  revolute   ``link3``   (0, 0, a3): p4, the wrist    y: n
``theta5``  revolute   ``link4``   0, rpy (0, π, 0)             z: the torch axis t
``tcp``     fixed      ``link5``   (0, 0, d5): the torch tip    (a frame, no axis)
=========== ========== =========== ============================ ==========================

Joint names are :data:`mwr_opt.coordinates.JOINT_NAMES`, in q order; links are
``world``, ``vehicle``, ``link1`` .. ``link5`` and ``tcp``, whose pose is the
contract's TCP with the tool orientation ``Rz(θ1)·Ry(θ2+θ3+θ4)·Ry(π)·Rz(θ5)``.
Visuals: a box for the vehicle, cylinders for the links and the torch, a
sphere at the wrist, three named materials.

Limits (each ``<limit>`` element, and the joint limits file):

- position: ``lower``/``upper`` (``min_position``/``max_position``) are
  ``limits.position_min``/``position_max`` [m, rad];
- velocity: URDF, ros2_control and MoveIt velocity limits are symmetric
  (MoveIt's ``min_velocity is assumed to be -max_velocity``), so each joint gets
  the conservative ``min(|velocity_min|, velocity_max)`` [m/s, rad/s] of the
  problem's (possibly asymmetric) bounds; 0 if the problem's bounds exclude 0
  (then no symmetric limit but 0 lies inside them). An XML comment per joint
  shows the problem's bounds;
- effort: ``limits.effort`` [N for y, N·m for θ1..θ5] where the problem gives it
  (then ``has_effort_limits: true`` and ``max_effort`` in the joint limits file);
  otherwise URDF still requires the attribute: :data:`EFFORT_PLACEHOLDER` (1000 N
  or N·m, not a rating: chosen so that it never binds), said in an XML comment, and
  the joint limits file has ``has_effort_limits: false``;
- acceleration and jerk (joint limits file only, URDF has no place for them):
  ``limits.acceleration`` and ``limits.jerk``, symmetric already.

The joint limits file (``write_urdf(..., limits_yaml=True)``) is
``<stem>.joint_limits.yaml`` beside the URDF: a ``joint_limits:`` mapping with
one entry per joint holding ``has_position_limits``, ``min_position``,
``max_position``, ``has_velocity_limits``, ``max_velocity``,
``has_acceleration_limits``, ``max_acceleration``, ``has_jerk_limits``,
``max_jerk`` and ``has_effort_limits``. The key names and layout follow
ros2_control's ``joint_limits::get_joint_limits`` (docs.ros.org/en/humble/p/
joint_limits, "Populate a JointLimits instance from the node parameters", the
``joint_limits: foo_joint: has_position_limits: ...`` example), the
``joint_limits::JointLimits`` struct (control.ros.org: URDF ``lower`` →
``min_position``, ``upper`` → ``max_position``, ``velocity`` → ``max_velocity``,
``effort`` → ``max_effort``), MoveIt's ``moveit_msgs/JointLimits`` message and
the MoveIt configs' ``config/joint_limits.yaml`` (e.g. moveit_resources'
panda_moveit_config). As a ros2_control node parameter file it goes under
``<node_name>: ros__parameters:``; MoveIt reads the mapping as it is.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import IO

import numpy as np
import yaml

from mwr_opt.arguments import check_array, check_geometry
from mwr_opt.coordinates import JOINT_NAMES, JOINT_UNITS
from mwr_opt.errors import InputError, MwrError
from mwr_opt.files import atomic_write
from mwr_opt.problem import Geometry, Limits, Problem

__all__ = [
    "EFFORT_PLACEHOLDER",
    "LINK_NAMES",
    "TCP_LINK",
    "URDFError",
    "check_urdf_path",
    "joint_limits_path",
    "joint_limits_yaml",
    "symmetric_velocity_limits",
    "urdf_text",
    "write_urdf",
]

EFFORT_PLACEHOLDER = 1000.0
"""The ``effort`` of every URDF ``<limit>`` [N for y, N·m for θ1..θ5] where the problem
gives no ``limits.effort``: a placeholder (URDF requires the attribute). 1000 is no rating,
it is chosen so that it never binds.
"""

LINK_NAMES = ("world", "vehicle", "link1", "link2", "link3", "link4", "link5")
"""The parent link of each joint of :data:`~mwr_opt.coordinates.JOINT_NAMES`, then its child."""

TCP_LINK = "tcp"
"""The link (and Pinocchio frame) at the torch tip, fixed to ``link5`` by ``tcp_joint``."""

URDF_SUFFIX = ".urdf"
JOINT_LIMITS_SUFFIX = ".joint_limits.yaml"

_HEADER = """
  Written by mwr-opt (mwr_opt.urdf). q = (y, theta1, ..., theta5) [m, rad], SI units.
  Joint placements and axes as mwr_opt.robot.build_pinocchio_model; the tcp link is the
  torch tip with the tool orientation Rz(theta1)*Ry(theta2+theta3+theta4)*Ry(pi)*Rz(theta5).
  limit lower/upper: the problem's limits.position_min/position_max.
  limit velocity: URDF and ros2_control velocity limits are symmetric, so each joint gets
    the conservative min(|velocity_min|, velocity_max) of the problem's bounds.
  limit effort [N for y, N*m for theta1..theta5]: the problem's limits.effort.
"""

_PLACEHOLDER_NOTE = f"""
  limit effort: a placeholder, {EFFORT_PLACEHOLDER!r} (N for y, N*m for theta1..theta5): the
    problem has no effort limits (limits.effort). It is no rating; it is chosen so that it
    never binds.
"""

_Triple = tuple[float, float, float]

_ROBOT_NAME_EXPECTED = "a non-empty robot name without control characters"

_MATERIALS = {
    "vehicle_grey": (0.45, 0.47, 0.50, 1.0),
    "arm_orange": (0.95, 0.55, 0.10, 1.0),
    "joint_dark": (0.15, 0.15, 0.17, 1.0),
    "torch_copper": (0.72, 0.45, 0.20, 1.0),
}
_VEHICLE_SIZE = (0.42, 0.55, 0.2)  # × reach (a1 + a2 + a3), as mwr_opt.animate draws it
_LINK_RADIUS = 0.03  # × reach
_TORCH_RADIUS = 0.012  # × reach


class URDFError(MwrError, ValueError):
    """A URDF or its joint limits file cannot be written (file type, folder, I/O)."""


# --------------------------------------------------------------------------- limits


def symmetric_velocity_limits(limits: Limits) -> np.ndarray:
    """(6,) symmetric velocity limits [m/s, rad/s]: ``min(|velocity_min|, velocity_max)``.

    The largest v with ``[-v, v]`` inside ``[velocity_min, velocity_max]``, per
    joint; 0 for a joint whose bounds exclude 0 (both positive or both negative).
    """
    _check_limits(limits)
    low = np.asarray(limits.velocity_min, dtype=float)
    high = np.asarray(limits.velocity_max, dtype=float)
    return np.maximum(0.0, np.minimum(-low, high))


def _check_limits(limits: object) -> Limits:
    """``limits`` if it is a Limits of six finite numbers per field (one built by hand is not
    validated, as a problem's are), else InputError."""
    if not isinstance(limits, Limits):
        raise InputError("limits", limits, "a mwr_opt.problem.Limits", type(limits).__name__)
    for item in dataclasses.fields(limits):
        value = getattr(limits, item.name)
        if not (item.name == "effort" and value is None):
            check_array(value, f"limits.{item.name}", ((6,),))
    return limits


def _number(value: float) -> str:
    """``value`` as the shortest text that reads back as the same float."""
    return repr(float(value))


def _numbers(*values: float) -> str:
    return " ".join(_number(value) for value in values)


# --------------------------------------------------------------------------- URDF


def urdf_text(geometry: Geometry, limits: Limits, *, name: str = "mwr") -> str:
    """The URDF (XML text) of the MWR with ``geometry`` and ``limits``.

    geometry: link lengths and base offset [m]; limits: position [m, rad] and
    velocity [m/s, rad/s] limits go into each joint's ``<limit>``, the velocity as
    :func:`symmetric_velocity_limits`, the effort ``limits.effort`` or
    :data:`EFFORT_PLACEHOLDER` (see the module docstring). name: the ``<robot name>``.

    Raises:
        InputError: geometry, limits or name is not valid.
    """
    check_geometry(geometry)
    _check_limits(limits)
    if not (isinstance(name, str) and name.strip() and all(ch.isprintable() for ch in name)):
        raise InputError("name", name, _ROBOT_NAME_EXPECTED)
    velocity = symmetric_velocity_limits(limits)

    robot = ET.Element("robot", name=name)
    robot.append(ET.Comment(_HEADER + ("" if limits.effort is not None else _PLACEHOLDER_NOTE)))
    for material, rgba in _MATERIALS.items():
        ET.SubElement(
            ET.SubElement(robot, "material", name=material), "color", rgba=_numbers(*rgba)
        )

    a1, a2, a3, d5 = (float(getattr(geometry, link)) for link in ("a1", "a2", "a3", "d5"))
    x, y, z = (float(value) for value in geometry.base_offset)
    reach = a1 + a2 + a3
    radius = _LINK_RADIUS * reach
    box = tuple(size * reach for size in _VEHICLE_SIZE)
    # the visual of each joint's child link: shape, its size attributes, origin xyz, material;
    # a URDF cylinder is centred on its origin along z
    visuals: list[tuple[str, dict[str, str], _Triple, str]] = [
        ("box", {"size": _numbers(*box)}, (x, y, z - box[2] / 2), "vehicle_grey"),
        ("cylinder", _cylinder(radius, a1), (0, 0, a1 / 2), "arm_orange"),
        ("cylinder", _cylinder(radius, a2), (0, 0, a2 / 2), "arm_orange"),
        ("cylinder", _cylinder(radius, a3), (0, 0, a3 / 2), "arm_orange"),
        ("sphere", {"radius": _number(1.3 * radius)}, (0, 0, 0), "joint_dark"),
        ("cylinder", _cylinder(_TORCH_RADIUS * reach, d5), (0, 0, d5 / 2), "torch_copper"),
    ]
    # each joint in its parent link (as build_pinocchio_model): type, origin xyz, rpy, axis
    joints: list[tuple[str, _Triple, _Triple, _Triple]] = [
        ("prismatic", (0, 0, 0), (0, 0, 0), (0, 1, 0)),
        ("revolute", (x, y, z), (0, 0, 0), (0, 0, 1)),
        ("revolute", (0, 0, a1), (0, 0, 0), (0, 1, 0)),
        ("revolute", (0, 0, a2), (0, 0, 0), (0, 1, 0)),
        ("revolute", (0, 0, a3), (0, 0, 0), (0, 1, 0)),
        ("revolute", (0, 0, 0), (0, math.pi, 0), (0, 0, 1)),
    ]

    ET.SubElement(robot, "link", name=LINK_NAMES[0])
    for index, joint_name in enumerate(JOINT_NAMES):
        kind, xyz, rpy, axis = joints[index]
        shape, size, visual_xyz, material = visuals[index]
        link = ET.SubElement(robot, "link", name=LINK_NAMES[index + 1])
        visual = ET.SubElement(link, "visual")
        ET.SubElement(visual, "origin", xyz=_numbers(*visual_xyz), rpy=_numbers(0, 0, 0))
        ET.SubElement(ET.SubElement(visual, "geometry"), shape, size)
        ET.SubElement(visual, "material", name=material)

        robot.append(ET.Comment(_velocity_comment(limits, index, float(velocity[index]))))
        joint = ET.SubElement(robot, "joint", name=joint_name, type=kind)
        ET.SubElement(joint, "parent", link=LINK_NAMES[index])
        ET.SubElement(joint, "child", link=LINK_NAMES[index + 1])
        ET.SubElement(joint, "origin", xyz=_numbers(*xyz), rpy=_numbers(*rpy))
        ET.SubElement(joint, "axis", xyz=_numbers(*axis))
        ET.SubElement(
            joint,
            "limit",
            lower=_number(limits.position_min[index]),
            upper=_number(limits.position_max[index]),
            velocity=_number(velocity[index]),
            effort=_number(EFFORT_PLACEHOLDER if limits.effort is None else limits.effort[index]),
        )

    ET.SubElement(robot, "link", name=TCP_LINK)
    robot.append(
        ET.Comment(" tcp: the torch tip, d5 from the wrist along the torch axis t (link5's z). ")
    )
    tcp = ET.SubElement(robot, "joint", name=f"{TCP_LINK}_joint", type="fixed")
    ET.SubElement(tcp, "parent", link=LINK_NAMES[-1])
    ET.SubElement(tcp, "child", link=TCP_LINK)
    ET.SubElement(tcp, "origin", xyz=_numbers(0, 0, d5), rpy=_numbers(0, 0, 0))

    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def _cylinder(radius: float, length: float) -> dict[str, str]:
    return {"radius": _number(radius), "length": _number(length)}


def _velocity_comment(limits: Limits, index: int, written: float) -> str:
    unit = f"{JOINT_UNITS[index]}/s"
    low, high = float(limits.velocity_min[index]), float(limits.velocity_max[index])
    text = f" {JOINT_NAMES[index]}: problem velocity [{low!r}, {high!r}] {unit}, "
    if low <= 0 <= high:
        text += f"symmetric limit min(|{low!r}|, {high!r}) = {written!r} {unit}"
    else:
        text += "which excludes 0: no symmetric limit other than 0 fits, 0 written"
    return text + " "


# --------------------------------------------------------------------------- joint limits


def joint_limits_yaml(limits: Limits) -> str:
    """The ros2_control / MoveIt ``joint_limits.yaml`` text of ``limits`` (see the module doc).

    One ``joint_limits`` entry per joint of :data:`~mwr_opt.coordinates.JOINT_NAMES`:
    position [m, rad], symmetric velocity [m/s, rad/s] (:func:`symmetric_velocity_limits`),
    acceleration [m/s², rad/s²], jerk [m/s³, rad/s³], effort [N, N·m] where the problem
    gives ``limits.effort`` (else ``has_effort_limits: false``).

    Raises:
        InputError: limits is not a :class:`~mwr_opt.problem.Limits` of six finite numbers
            per field.
    """
    velocity = symmetric_velocity_limits(limits)
    entries = {
        joint: {
            "has_position_limits": True,
            "min_position": float(limits.position_min[i]),
            "max_position": float(limits.position_max[i]),
            "has_velocity_limits": True,
            "max_velocity": float(velocity[i]),
            "has_acceleration_limits": True,
            "max_acceleration": float(limits.acceleration[i]),
            "has_jerk_limits": True,
            "max_jerk": float(limits.jerk[i]),
            "has_effort_limits": limits.effort is not None,
            **({} if limits.effort is None else {"max_effort": float(limits.effort[i])}),
        }
        for i, joint in enumerate(JOINT_NAMES)
    }
    header = (
        "# Joint limits of the MWR, written by mwr-opt (mwr_opt.urdf); SI units, y in m, "
        "theta1..theta5 in rad.\n"
        "# max_velocity: the symmetric, conservative min(|velocity_min|, velocity_max) of the "
        "problem\n"
        "# (ros2_control and MoveIt velocity limits are symmetric).\n"
        + (
            "# No effort limits: the problem has none (limits.effort), the URDF's effort = "
            f"{_number(EFFORT_PLACEHOLDER)} is a placeholder.\n"
            if limits.effort is None
            else "# max_effort: the problem's limits.effort [N for y, N*m for theta1..theta5].\n"
        )
    )
    body = yaml.safe_dump({"joint_limits": entries}, sort_keys=False, default_flow_style=False)
    return header + body


def joint_limits_path(path: str | Path) -> Path:
    """The joint limits file beside the URDF ``path``: ``mwr.urdf`` → ``mwr.joint_limits.yaml``."""
    path = Path(path)
    return path.with_name(path.stem + JOINT_LIMITS_SUFFIX)


# --------------------------------------------------------------------------- files


def _write_text(text: str, handle: IO[bytes]) -> None:
    handle.write(text.encode("utf-8"))


def check_urdf_path(path: str | Path) -> Path:
    """``path`` as a Path if a URDF can be written there; check before other work.

    Raises:
        InputError: path is not a str or os.PathLike.
        URDFError: the suffix is not ``.urdf`` or the folder does not exist.
    """
    if not isinstance(path, str | os.PathLike):
        raise InputError(
            "path", path, "a URDF file path (str or pathlib.Path)", type(path).__name__
        )
    path = Path(path)
    if path.suffix.lower() != URDF_SUFFIX:
        raise URDFError(f"{path}: unknown robot description file type {path.suffix!r}; use .urdf")
    if not path.parent.is_dir():
        raise URDFError(f"{path}: folder {str(path.parent)!r} does not exist")
    return path


def write_urdf(problem: Problem, path: str | Path, *, limits_yaml: bool = False) -> list[Path]:
    """Write the URDF of ``problem``'s robot and limits to ``path``; return the files written.

    limits_yaml: also write the ros2_control / MoveIt joint limits file
    :func:`joint_limits_path` beside it. Every file is written to a temporary file
    in the same folder first and then renamed over its target
    (:func:`mwr_opt.files.atomic_write`), so an error leaves no half-written file.

    Raises:
        InputError: problem is not a :class:`~mwr_opt.problem.Problem`, or path not a path.
        URDFError: the suffix is not ``.urdf``, the folder does not exist, or writing failed.
    """
    if not isinstance(problem, Problem):
        raise InputError("problem", problem, "a mwr_opt.problem.Problem", type(problem).__name__)
    path = check_urdf_path(path)
    texts = {path: urdf_text(problem.geometry, problem.limits)}
    if limits_yaml:
        texts[joint_limits_path(path)] = joint_limits_yaml(problem.limits)
    for target, text in texts.items():
        try:
            atomic_write(target, functools.partial(_write_text, text))
        except OSError as error:
            raise URDFError(f"{target}: writing failed ({error.strerror or error})") from error
    return list(texts)
