"""ROS 2 outputs: a ``trajectory_msgs/msg/JointTrajectory`` as YAML and a rosbag2 (MCAP) bag.

The JointTrajectory (its fields as in ROS 2's ``trajectory_msgs``, the same since Foxy):
``header`` (``stamp`` {sec, nanosec} zero: start on receipt; ``frame_id`` empty),
``joint_names`` (:data:`mwr_opt.coordinates.JOINT_NAMES`, the URDF's), and one point per
exported sample with ``positions``, ``velocities``, ``accelerations`` [m, rad, /s, /s²],
an empty ``effort`` and ``time_from_start`` {sec, nanosec} (the sample's time from the start
rounded to the nanosecond). It is the ``trajectory`` of a
``control_msgs/action/FollowJointTrajectory`` goal, which a joint trajectory controller
replays with quintic splines between the points (positions, velocities, accelerations).

The bag (a folder holding ``metadata.yaml`` and ``<folder name>.mcap``: rosbag2 format 9,
MCAP storage with zstd-compressed chunks, CDR serialisation, ROS 2 Humble's message
definitions, written by rosbags) has four topics, stamped from 0 at the motion's start
(header stamps equal the log times):

- ``/mwr/joint_trajectory`` (``trajectory_msgs/msg/JointTrajectory``): one message at t = 0,
  the whole motion, as the YAML;
- ``/joint_states`` (``sensor_msgs/msg/JointState``): one message per exported point at its
  time: ``name``, ``position``, ``velocity``, no ``effort``;
- ``/mwr/tcp_path`` (``nav_msgs/msg/Path``): one message at t = 0 in frame ``world`` (the
  URDF's root link), a pose per point (the TCP, the tool orientation as a quaternion x, y,
  z, w; its z axis is the torch direction) stamped at the point's time;
- ``/mwr/arc_on`` (``std_msgs/msg/Bool``): the arc state at t = 0 and at every change, at
  the first servo sample of the new state (the arc burns in the dwell and weld phases).

The bag's ``custom_data`` key ``mwr_opt`` holds the same JSON provenance as the Parquet
schema metadata.
"""

from __future__ import annotations

import json
import secrets
import shutil
from pathlib import Path
from typing import IO, Any

import numpy as np

from mwr_opt.coordinates import JOINT_NAMES
from mwr_opt.problem import Geometry
from mwr_opt.robot import contract_points, contract_tool_rotation
from mwr_opt.solution import ARC_ON, ServoSamples

__all__ = [
    "BAG_TOPICS",
    "WORLD_FRAME",
    "duration",
    "joint_trajectory",
    "trajectory_yaml",
    "write_bag",
]

WORLD_FRAME = "world"
"""The frame of the TCP path: the URDF's root link."""

BAG_TOPICS = {
    "/mwr/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/mwr/tcp_path": "nav_msgs/msg/Path",
    "/mwr/arc_on": "std_msgs/msg/Bool",
}
"""The bag's topics and their message types."""


def duration(seconds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sec, nanosec) of times [s] ≥ 0 as ``builtin_interfaces`` Duration/Time (nanoseconds
    rounded): two int64 arrays."""
    total = np.rint(np.asarray(seconds, dtype=float) * 1e9).astype(np.int64)
    return total // 1_000_000_000, total % 1_000_000_000


def joint_trajectory(servo: ServoSamples, rows: np.ndarray) -> dict[str, Any]:
    """The JointTrajectory of the servo samples ``rows`` (R,) as plain data (YAML-ready)."""
    sec, nanosec = duration(servo.t[rows] - servo.t[0])
    q, qd, qdd = servo.q[rows].tolist(), servo.qd[rows].tolist(), servo.qdd[rows].tolist()
    points = [
        {
            "positions": q[k],
            "velocities": qd[k],
            "accelerations": qdd[k],
            "effort": [],
            "time_from_start": {"sec": int(sec[k]), "nanosec": int(nanosec[k])},
        }
        for k in range(len(rows))
    ]
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "joint_names": list(JOINT_NAMES),
        "points": points,
    }


def trajectory_yaml(
    servo: ServoSamples, rows: np.ndarray, comments: list[str], handle: IO[bytes]
) -> None:
    """Write the JointTrajectory of the servo samples ``rows`` as YAML to ``handle``.

    The text is what ``yaml.safe_dump(joint_trajectory(servo, rows), default_flow_style=None,
    sort_keys=False)`` gives (floats as PyYAML writes them: the shortest round-trip repr,
    ``1.0e-05`` for ``1e-05``), ``comments`` first, written in blocks of points without
    PyYAML's emitter (a 221 075-point job takes it minutes).
    """
    handle.write("".join(f"# {line}\n" for line in comments).encode("utf-8"))
    head = (
        "header:\n  stamp: {sec: 0, nanosec: 0}\n  frame_id: ''\n"
        f"joint_names: [{', '.join(JOINT_NAMES)}]\npoints:\n"
    )
    handle.write(head.encode("utf-8"))
    sec, nanosec = duration(servo.t[rows] - servo.t[0])
    for start in range(0, len(rows), _YAML_BLOCK):
        block = rows[start : start + _YAML_BLOCK]
        q, qd, qdd = (values[block].tolist() for values in (servo.q, servo.qd, servo.qdd))
        seconds = sec[start : start + _YAML_BLOCK].tolist()
        nanoseconds = nanosec[start : start + _YAML_BLOCK].tolist()
        lines = [
            f"- positions: {_floats(q[k])}\n  velocities: {_floats(qd[k])}\n"
            f"  accelerations: {_floats(qdd[k])}\n  effort: []\n"
            f"  time_from_start: {{sec: {seconds[k]}, nanosec: {nanoseconds[k]}}}\n"
            for k in range(len(block))
        ]
        handle.write("".join(lines).encode("utf-8"))


_YAML_BLOCK = 8192
"""Points written to the YAML file at once."""


def _floats(values: list[float]) -> str:
    """A YAML flow sequence of finite floats, each as PyYAML's SafeDumper writes it."""
    return "[" + ", ".join(map(_float, values)) + "]"


def _float(value: float) -> str:
    text = repr(value)
    return text.replace("e", ".0e", 1) if "e" in text and "." not in text else text


def write_bag(
    path: Path,
    servo: ServoSamples,
    geometry: Geometry,
    rows: np.ndarray,
    custom: dict[str, Any],
) -> None:
    """Write the bag of the servo samples ``rows`` to the folder ``path`` (which must not exist).

    Written in a temporary folder beside ``path`` and renamed to it at the end, so an error
    or an interrupt leaves nothing.
    """
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    messages = _messages(types, servo, geometry, rows)
    parent = path.with_name(f".{path.name}.{secrets.token_hex(8)}.tmp")
    parent.mkdir()
    try:
        staged = parent / path.name
        writer = Writer(staged, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)  # MCAP chunks
        writer.set_custom_data("mwr_opt", json.dumps(custom, allow_nan=False))
        writer.open()
        try:
            connections = {
                topic: writer.add_connection(topic, msgtype, typestore=store)
                for topic, msgtype in BAG_TOPICS.items()
            }
            for stamp, topic, message in messages:
                writer.write(
                    connections[topic], stamp, store.serialize_cdr(message, BAG_TOPICS[topic])
                )
        finally:
            writer.close()
        staged.rename(path)
    finally:
        shutil.rmtree(parent, ignore_errors=True)


def _messages(
    types: dict[str, Any], servo: ServoSamples, geometry: Geometry, rows: np.ndarray
) -> list[tuple[int, str, Any]]:
    """(log time [ns], topic, message) of every message, in time order."""
    time_type, duration_type = (
        types["builtin_interfaces/msg/Time"],
        types["builtin_interfaces/msg/Duration"],
    )
    header_type = types["std_msgs/msg/Header"]
    point_type = types["trajectory_msgs/msg/JointTrajectoryPoint"]
    sec, nanosec = duration(servo.t[rows] - servo.t[0])
    stamps = (sec * 1_000_000_000 + nanosec).tolist()
    sec_list, nanosec_list = sec.tolist(), nanosec.tolist()
    q, qd, qdd = servo.q[rows], servo.qd[rows], servo.qdd[rows]
    no_effort = np.zeros(0)

    def header(k: int | None, frame: str = "") -> Any:
        stamp = (
            time_type(sec=0, nanosec=0)
            if k is None
            else time_type(sec=sec_list[k], nanosec=nanosec_list[k])
        )
        return header_type(stamp=stamp, frame_id=frame)

    points = [
        point_type(
            positions=q[k].copy(),
            velocities=qd[k].copy(),
            accelerations=qdd[k].copy(),
            effort=no_effort,
            time_from_start=duration_type(sec=sec_list[k], nanosec=nanosec_list[k]),
        )
        for k in range(len(rows))
    ]
    trajectory = types["trajectory_msgs/msg/JointTrajectory"](
        header=header(None), joint_names=list(JOINT_NAMES), points=points
    )
    messages: list[tuple[int, str, Any]] = [(0, "/mwr/joint_trajectory", trajectory)]
    messages.append((0, "/mwr/tcp_path", _path(types, header, geometry, q)))
    state_type = types["sensor_msgs/msg/JointState"]
    names = list(JOINT_NAMES)
    messages += [
        (
            stamps[k],
            "/joint_states",
            state_type(
                header=header(k),
                name=names,
                position=q[k].copy(),
                velocity=qd[k].copy(),
                effort=no_effort,
            ),
        )
        for k in range(len(rows))
    ]
    arc_on = np.isin(servo.phases(), sorted(ARC_ON))
    changes = np.r_[0, np.flatnonzero(arc_on[1:] != arc_on[:-1]) + 1]
    change_sec, change_nanosec = duration(servo.t[changes] - servo.t[0])
    bool_type = types["std_msgs/msg/Bool"]
    messages += [
        (int(s) * 1_000_000_000 + int(n), "/mwr/arc_on", bool_type(data=bool(arc_on[k])))
        for k, s, n in zip(changes, change_sec, change_nanosec, strict=True)
    ]
    messages.sort(key=lambda item: item[0])  # stable: t = 0's trajectory and path first
    return messages


def _path(types: dict[str, Any], header: Any, geometry: Geometry, q: np.ndarray) -> Any:
    """The nav_msgs/Path of the TCP poses at q (R, 6), in :data:`WORLD_FRAME`."""
    from scipy.spatial.transform import Rotation

    tcp = contract_points(geometry, q)["tcp"].tolist()
    quaternions = Rotation.from_matrix(contract_tool_rotation(q)).as_quat().tolist()  # x y z w
    point_type, quaternion_type = (
        types["geometry_msgs/msg/Point"],
        types["geometry_msgs/msg/Quaternion"],
    )
    pose_type, stamped_type = (
        types["geometry_msgs/msg/Pose"],
        types["geometry_msgs/msg/PoseStamped"],
    )
    poses = [
        stamped_type(
            header=header(k, WORLD_FRAME),
            pose=pose_type(
                position=point_type(x=p[0], y=p[1], z=p[2]),
                orientation=quaternion_type(x=r[0], y=r[1], z=r[2], w=r[3]),
            ),
        )
        for k, (p, r) in enumerate(zip(tcp, quaternions, strict=True))
    ]
    return types["nav_msgs/msg/Path"](header=header(None, WORLD_FRAME), poses=poses)
