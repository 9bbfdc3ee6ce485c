"""The MWR's rigid-body model three ways: the contract (docs/design.md), a D-H table, Pinocchio.

Coordinates everywhere: ``q = (y, θ1, θ2, θ3, θ4, θ5)`` [m, rad]. ``y`` is the
vehicle's travel along world y (prismatic); θ1..θ5 are the arm's revolute
joints. The three descriptions agree to machine precision (tests/test_robot.py):

- :func:`contract_points` / :func:`contract_tcp_pose`: the closed-form geometry
  of docs/design.md (:mod:`mwr_opt.kinematics`, written once for numpy and CasADi);
- :func:`dh_table` / :func:`dh_forward_kinematics`: classic (distal) D-H,
  ``T_i = Rz(θ_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)``, preceded by a fixed base
  transform;
- :class:`RobotModel`: a Pinocchio model built programmatically, with a
  ``torch`` frame at the TCP, used for FK, Jacobians and the IK correction.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mwr_opt import kinematics
from mwr_opt.arguments import check_array, check_geometry
from mwr_opt.coordinates import JOINT_NAMES
from mwr_opt.ops import ARRAY_OPS
from mwr_opt.problem import Geometry

__all__ = [
    "DHRow",
    "RobotModel",
    "contract_points",
    "contract_tcp_and_rotation",
    "contract_tcp_pose",
    "contract_tool_rotation",
    "dh_base_transform",
    "dh_forward_kinematics",
    "dh_table",
    "fixed_xyz_angles",
    "orientation_errors",
    "robot_model",
]

TORCH_FRAME = "torch"

_RY_PI = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])


def _rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = translation
    return transform


# --------------------------------------------------------------------------- contract


def contract_points(geometry: Geometry, q: np.ndarray) -> dict[str, np.ndarray]:
    """Joint points and axes of the contract (:mod:`mwr_opt.kinematics`), in world coordinates.

    q: (6,) or (N, 6) [m, rad]. Returns a dict of (3,) or (N, 3) arrays:
    ``base``, ``p2``, ``p3``, ``p4`` (the wrist), ``tcp`` [m]; ``n`` (the common
    J2–J4 axis) and ``t`` (the torch axis, J5) as unit vectors. A row of q with
    NaN or ±inf gives NaN or ±inf points in that row (no numpy warning).
    """
    check_geometry(geometry)
    q = check_array(q, "q", ((6,), (-1, 6)), finite="any")
    with np.errstate(invalid="ignore", over="ignore"):
        return kinematics.contract_points(ARRAY_OPS, geometry, [q[..., i] for i in range(6)])


def contract_tool_rotation(q: np.ndarray) -> np.ndarray:
    """(3, 3) or (N, 3, 3) tool orientation ``Rz(θ1)·Ry(θ2+θ3+θ4)·Ry(π)·Rz(θ5)``."""
    return kinematics.tool_rotation(q)


def contract_tcp_and_rotation(geometry: Geometry, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The TCP (N, 3) [m] and tool orientation (N, 3, 3) at q (N, 6), from one set of sines
    (:func:`mwr_opt.kinematics.tcp_and_tool_rotation`; q is taken as checked)."""
    return kinematics.tcp_and_tool_rotation(geometry, q)


def orientation_errors(rotations: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(N,) rotation angle [rad] between each of (N, 3, 3) ``rotations`` and ``reference``.

    reference: (3, 3), or (N, 3, 3) one per rotation.
    """
    reference = np.asarray(reference, dtype=float)
    if reference.ndim == 3 and reference.strides[0] == 0:  # one reference, broadcast
        reference = reference[0]
    if reference.ndim == 2:  # one reference: referenceᵀ·rotation as one matrix product
        # (3, 3, N): element-major, as contract_tool_rotation lays its rotations out
        m = np.tensordot(reference, np.moveaxis(rotations, 0, -1), axes=([0], [0]))
        x, y, z = m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]
        cosine = (m[0, 0] + m[1, 1] + m[2, 2] - 1.0) / 2.0
        return np.arctan2(np.sqrt(x * x + y * y + z * z) / 2.0, cosine)

    def relative(i: int, j: int) -> np.ndarray:
        """Element (i, j) of referenceᵀ·rotation, (N,)."""
        return (
            reference[..., 0, i] * rotations[:, 0, j]
            + reference[..., 1, i] * rotations[:, 1, j]
            + reference[..., 2, i] * rotations[:, 2, j]
        )

    skew = np.empty((len(rotations), 3))
    skew[:, 0] = relative(2, 1) - relative(1, 2)
    skew[:, 1] = relative(0, 2) - relative(2, 0)
    skew[:, 2] = relative(1, 0) - relative(0, 1)
    cosine = (relative(0, 0) + relative(1, 1) + relative(2, 2) - 1.0) / 2.0
    return np.arctan2(np.linalg.norm(skew, axis=1) / 2.0, cosine)


def contract_tcp_pose(geometry: Geometry, q: np.ndarray) -> np.ndarray:
    """(4, 4) or (N, 4, 4) world pose of the torch from the contract's closed form."""
    q = np.asarray(q, dtype=float)
    pose = np.zeros((*q.shape[:-1], 4, 4))
    pose[..., :3, :3] = contract_tool_rotation(q)
    pose[..., :3, 3] = contract_points(geometry, q)["tcp"]
    pose[..., 3, 3] = 1.0
    return pose


# --------------------------------------------------------------------------- D-H


@dataclass(frozen=True)
class DHRow:
    """One row of the classic D-H table: ``Rz(θ)·Tz(d)·Tx(a)·Rx(α)``.

    For a revolute joint θ = q_i + ``theta_offset`` and d = ``d``; for the
    prismatic vehicle joint d = q_i + ``d`` and θ = ``theta_offset``.
    Lengths in [m], angles in [rad].
    """

    joint: str
    kind: str  # "P" prismatic or "R" revolute
    theta_offset: float
    d: float
    a: float
    alpha: float

    def transform(self, value: float) -> np.ndarray:
        """(4, 4) link transform for the joint value ``value`` [m or rad]."""
        theta = self.theta_offset + (value if self.kind == "R" else 0.0)
        d = self.d + (value if self.kind == "P" else 0.0)
        rz = _homogeneous(_rot_z(theta), np.zeros(3))
        tz_tx = _homogeneous(np.eye(3), np.array([self.a, 0.0, d]))
        rx = _homogeneous(_rot_x(self.alpha), np.zeros(3))
        return rz @ tz_tx @ rx


def dh_table(geometry: Geometry) -> tuple[DHRow, ...]:
    """The MWR's classic D-H table, vehicle first (see docs/model.md)."""
    half_pi = math.pi / 2
    return (
        DHRow("y", "P", 0.0, 0.0, 0.0, half_pi),
        DHRow("theta1", "R", 0.0, geometry.a1, 0.0, -half_pi),
        DHRow("theta2", "R", -half_pi, 0.0, geometry.a2, 0.0),
        DHRow("theta3", "R", 0.0, 0.0, geometry.a3, 0.0),
        DHRow("theta4", "R", half_pi, 0.0, 0.0, -half_pi),
        DHRow("theta5", "R", math.pi, geometry.d5, 0.0, 0.0),
    )


def dh_base_transform(geometry: Geometry) -> np.ndarray:
    """(4, 4) fixed world → D-H frame 0 transform: z0 along world y, at the base offset."""
    return _homogeneous(_rot_x(-math.pi / 2), np.asarray(geometry.base_offset, dtype=float))


def dh_forward_kinematics(geometry: Geometry, q: np.ndarray) -> np.ndarray:
    """(4, 4) world pose of the torch from the D-H table; q: (6,) [m, rad]."""
    pose = dh_base_transform(geometry)
    for row, value in zip(dh_table(geometry), q, strict=True):
        pose = pose @ row.transform(float(value))
    return pose


# --------------------------------------------------------------------------- Pinocchio


def build_pinocchio_model(geometry: Geometry) -> tuple[pin.Model, int]:
    """A Pinocchio model of the MWR and the id of its ``torch`` frame.

    Joints in q order: ``vehicle_y`` (prismatic along world y), ``theta1`` (about
    z), ``theta2``..``theta4`` (about the local y axis, the contract's n),
    ``theta5`` (about the torch axis). The ``torch`` frame sits at the TCP with
    the contract's tool orientation.
    """
    model = pin.Model()
    model.name = "mwr"
    identity = np.eye(3)
    offset = np.asarray(geometry.base_offset, dtype=float)
    placements = [
        (pin.JointModelPY(), pin.SE3(identity, np.zeros(3))),
        (pin.JointModelRZ(), pin.SE3(identity, offset)),
        (pin.JointModelRY(), pin.SE3(identity, np.array([0.0, 0.0, geometry.a1]))),
        (pin.JointModelRY(), pin.SE3(identity, np.array([0.0, 0.0, geometry.a2]))),
        (pin.JointModelRY(), pin.SE3(identity, np.array([0.0, 0.0, geometry.a3]))),
        (pin.JointModelRZ(), pin.SE3(_RY_PI, np.zeros(3))),
    ]
    parent = 0
    for name, (joint_model, placement) in zip(JOINT_NAMES, placements, strict=True):
        parent = model.addJoint(parent, joint_model, placement, name)
    torch = pin.Frame(
        TORCH_FRAME,
        parent,
        model.getFrameId(JOINT_NAMES[-1]),
        pin.SE3(identity, np.array([0.0, 0.0, geometry.d5])),
        pin.FrameType.OP_FRAME,
    )
    frame_id = model.addFrame(torch)
    return model, frame_id


class RobotModel:
    """Pinocchio kinematics of one MWR geometry: FK and Jacobians.

    Build once per geometry (:func:`robot_model` caches) and call many times;
    the instance owns a ``pin.Data`` workspace, so use one instance per thread.
    """

    def __init__(self, geometry: Geometry) -> None:
        self.geometry = geometry
        self.model, self.torch_frame_id = build_pinocchio_model(geometry)
        self.data = self.model.createData()

    def __repr__(self) -> str:
        g = self.geometry
        return (
            f"RobotModel(a1={g.a1}, a2={g.a2}, a3={g.a3}, d5={g.d5}, base_offset={g.base_offset})"
        )

    def tcp_pose(self, q: np.ndarray) -> pin.SE3:
        """World pose of the torch frame at q: (6,) [m, rad]."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.torch_frame_id]

    def tcp_transform(self, q: np.ndarray) -> np.ndarray:
        """(4, 4) world pose of the torch at q."""
        return self.tcp_pose(q).homogeneous

    def tcp_position(self, q: np.ndarray) -> np.ndarray:
        """(3,) world position of the TCP [m] at q."""
        return self.tcp_pose(q).translation.copy()

    def joint_placements(self, q: np.ndarray) -> np.ndarray:
        """(6, 4, 4) world poses of the six joints' frames at q: (6,) [m, rad].

        Row i is the frame joint i moves, the child link of joint i in the URDF
        (:mod:`mwr_opt.urdf`): the vehicle, then link1 .. link5; translations [m].
        """
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return np.stack([self.data.oMi[i].homogeneous for i in range(1, self.model.njoints)])

    def joint_jacobian_world(self, q: np.ndarray) -> np.ndarray:
        """(6, 6) world-frame joint Jacobian, rows (v_O; ω) as Pinocchio orders them.

        Column i is the spatial velocity, at the world origin, produced by unit
        rate of joint i: in the screw model's order it is (s_i; p_i × s_i).
        """
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(self.model, self.data, q)
        return pin.getJointJacobian(
            self.model, self.data, self.model.njoints - 1, pin.ReferenceFrame.WORLD
        ).copy()

    def tcp_jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, 6) TCP Jacobian in world-aligned axes at the TCP: rows (v_tcp [m/s]; ω [rad/s])."""
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(
            self.model, self.data, self.torch_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).copy()


def robot_model(geometry: Geometry) -> RobotModel:
    """The cached :class:`RobotModel` of ``geometry`` (built once per geometry and process).

    Raises:
        InputError: ``geometry`` is not a :class:`~mwr_opt.problem.Geometry`.
    """
    return _robot_model(check_geometry(geometry))


@functools.lru_cache(maxsize=32)
def _robot_model(geometry: Geometry) -> RobotModel:
    return RobotModel(geometry)


def fixed_xyz_angles(rotation: np.ndarray) -> np.ndarray:
    """Fixed X-Y-Z angles (α, β, γ) [rad] of rotation matrices, the paper's formulas.

    β = atan2(−r31, √(r11² + r21²)), α = atan2(r21, r11), γ = atan2(r32, r33)
    (the paper divides both atan2 arguments by cos β > 0, which changes nothing).
    At cos β = 0 (gimbal lock) α = 0 and γ = ±atan2(r12, r22), Craig's convention.

    rotation: (..., 3, 3). Returns (..., 3) in the order (α, β, γ).
    """
    r = np.asarray(rotation, dtype=float)
    cos_beta = np.hypot(r[..., 0, 0], r[..., 1, 0])
    beta = np.arctan2(-r[..., 2, 0], cos_beta)
    locked = cos_beta < 1e-12
    angles = np.empty((*beta.shape, 3))
    angles[..., 0] = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    angles[..., 1] = beta
    angles[..., 2] = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    if np.any(locked):  # (the gimbal-lock rows only)
        angles[..., 0] = np.where(locked, 0.0, angles[..., 0])
        angles[..., 2] = np.where(
            locked, np.sign(beta) * np.arctan2(r[..., 0, 1], r[..., 1, 1]), angles[..., 2]
        )
    return angles
