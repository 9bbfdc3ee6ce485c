"""D-H inverse kinematics of the MWR: closed form, then Newton refinement on Pinocchio.

The closed form follows the contract (docs/model.md, "Inverse kinematics"):

1. the torch axis t = R[:, 2] = −u(φ) gives φ = θ2+θ3+θ4 and, unless the torch
   is vertical, θ1;
2. the wrist p4 = TCP − d5·t must lie in the arm plane: that fixes y from θ1
   (``y = p4_y − b_y − tan θ1·(p4_x − b_x)``), or, with a vertical torch, θ1
   from y (the redundancy: J1 ∥ J5, one of y / θ1 is chosen by a rule);
3. a planar two-link solve gives θ3 = ±acos(D) (the elbow sign of the seed)
   and θ2; then θ4 = φ − θ2 − θ3 and θ5 from the remaining roll.

The position core (:func:`mwr_opt.kinematics.arm_position_ik`), written once
over a math namespace, is used here on floats, by the optimal pipeline on
arrays and, symbolically, by the compiled hybrid step loop.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from mwr_opt.arguments import check_array, check_geometry, check_number
from mwr_opt.coordinates import JOINT_NAMES
from mwr_opt.errors import InputError
from mwr_opt.kinematics import arm_position_ik, wrist_in_arm_plane
from mwr_opt.ops import FLOAT_OPS
from mwr_opt.problem import Geometry, Limits
from mwr_opt.robot import robot_model
from mwr_opt.singularity import SINGULAR_TOLERANCE, singularity_measures

__all__ = ["IKResult", "IKStatus", "solve_ik"]

VERTICAL_TOLERANCE = 1e-9
"""|sin φ| below this counts as a vertical torch (J1 ∥ J5): θ1 is then a free choice."""


class IKStatus(enum.Enum):
    """Outcome of :func:`solve_ik`."""

    SOLVED = "solved"
    OUT_OF_REACH = "out_of_reach"
    POSITION_LIMIT = "position_limit"
    SINGULAR = "singular"
    NOT_CONVERGED = "not_converged"


@dataclass(frozen=True)
class IKResult:
    """An IK answer: status, the configuration found (6,) [m, rad] and its residuals.

    ``q`` is the best configuration found (the seed when nothing could be
    computed); ``position_error`` [m] and ``orientation_error`` [rad] are
    measured on Pinocchio; ``message`` says why when the status is not SOLVED.
    """

    status: IKStatus
    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int
    message: str = ""

    @property
    def found(self) -> bool:
        """Whether a configuration within tolerance and limits was found."""
        return self.status is IKStatus.SOLVED


def _nearest_turn(angle: float, reference: float) -> float:
    """``angle`` shifted by a multiple of 2π to lie within π of ``reference``."""
    return angle + 2 * math.pi * round((reference - angle) / (2 * math.pi))


def _nearest_of_axis(angle: float, reference: float) -> float:
    """``angle`` or ``angle + π`` (the same line), whichever is nearer ``reference``."""
    candidates = (_nearest_turn(angle, reference), _nearest_turn(angle + math.pi, reference))
    return min(candidates, key=lambda value: abs(value - reference))


def _orientation_angles(rotation: np.ndarray, seed: np.ndarray) -> tuple[float, float, bool]:
    """(θ1, φ, vertical) from the torch axis t = R[:, 2]; θ1 is the seed's when vertical."""
    t = rotation[:, 2]
    horizontal = math.hypot(t[0], t[1])
    if horizontal < VERTICAL_TOLERANCE:
        phi = 0.0 if t[2] < 0 else math.pi
        return float(seed[1]), _nearest_turn(phi, seed[2] + seed[3] + seed[4]), True
    theta1 = _nearest_of_axis(math.atan2(-t[1], -t[0]), seed[1])
    phi = math.atan2(horizontal, -t[2])
    if abs(math.remainder(theta1 - math.atan2(-t[1], -t[0]), 2 * math.pi)) > 1.0:
        phi = -phi  # θ1 flipped by π: the same axis with sin φ < 0
    return theta1, _nearest_turn(phi, seed[2] + seed[3] + seed[4]), False


def _roll(rotation: np.ndarray, theta1: float, phi: float) -> float:
    """θ5 such that Rz(θ1)·Ry(φ)·Ry(π)·Rz(θ5) = rotation (its roll about the torch axis)."""
    c1, s1, cp, sp = math.cos(theta1), math.sin(theta1), math.cos(phi), math.sin(phi)
    base = np.array([[c1, -s1, 0.0], [s1, c1, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
        [[-cp, 0.0, -sp], [0.0, 1.0, 0.0], [sp, 0.0, -cp]]
    )
    local = base.T @ rotation
    return math.atan2(local[1, 0], local[0, 0])


def _residual(robot: Any, q: np.ndarray, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """(6,) pose error (position [m]; world rotation vector [rad]) of the torch at q."""
    pose = robot.tcp_pose(q)
    return np.concatenate([position - pose.translation, pin.log3(rotation @ pose.rotation.T)])


def _limit_violation(q: np.ndarray, limits: Limits | None) -> str:
    if limits is None:
        return ""
    for joint in range(6):
        lo, hi = limits.position_min[joint], limits.position_max[joint]
        if not lo <= q[joint] <= hi:
            name, value = JOINT_NAMES[joint], q[joint]
            return f"{name} = {value:.6g} outside its position limits [{lo:.6g}, {hi:.6g}]"
    return ""


def solve_ik(
    geometry: Geometry,
    position: np.ndarray,
    rotation: np.ndarray,
    seed: np.ndarray,
    *,
    y: float | None = None,
    limits: Limits | None = None,
    tolerance: float = 1e-10,
    max_iterations: int = 20,
) -> IKResult:
    """Configuration placing the torch at ``position`` (3,) [m] with ``rotation`` (3, 3).

    Redundancy: with a vertical torch (J1 ∥ J5) one of y and θ1 is free. By
    default θ1 keeps the seed's value and y follows (the paper's rule); pass
    ``y`` to fix the vehicle instead and let θ1 follow. With a tilted torch the
    pose fixes both, and a given ``y`` that disagrees makes the pose unreachable.
    Angles are chosen within π of the seed; the elbow keeps the seed's sign.

    The closed form is then refined by damped Newton steps on the Pinocchio
    model until the position error is below ``tolerance`` [m] (and the rotation
    error below ``tolerance`` [rad]).

    Raises:
        InputError: an argument has the wrong type or shape, or holds NaN or inf
            (``tolerance`` must be > 0, ``max_iterations`` a whole number >= 0).
    """
    check_geometry(geometry)
    position = check_array(position, "position", ((3,),))
    rotation = check_array(rotation, "rotation", ((3, 3),))
    seed = check_array(seed, "seed", ((6,),))
    if y is not None:
        y = check_number(y, "y")
    if limits is not None and not isinstance(limits, Limits):
        raise InputError(
            "limits", limits, "None or a mwr_opt.problem.Limits", type(limits).__name__
        )
    if not check_number(tolerance, "tolerance", minimum=0.0) > 0.0:
        raise InputError("tolerance", tolerance, "a finite number > 0")
    check_number(max_iterations, "max_iterations", minimum=0, integer=True)
    robot = robot_model(geometry)

    def failure(status: IKStatus, message: str, q: np.ndarray = seed) -> IKResult:
        error = _residual(robot, q, position, rotation)
        return IKResult(status, q.copy(), *_error_norms(error), 0, message)

    theta1, phi, vertical = _orientation_angles(rotation, seed)
    t = -np.array(
        [math.sin(phi) * math.cos(theta1), math.sin(phi) * math.sin(theta1), math.cos(phi)]
    )
    wrist = position - geometry.d5 * t
    bx, by, _ = geometry.base_offset
    if vertical and y is not None:
        theta1 = _nearest_of_axis(math.atan2(wrist[1] - y - by, wrist[0] - bx), seed[1])
    if abs(math.cos(theta1)) < SINGULAR_TOLERANCE:
        if abs(wrist[0] - bx) > tolerance:
            return failure(
                IKStatus.SINGULAR,
                f"the torch orientation puts the arm plane along the vehicle axis (cos θ1 = "
                f"{math.cos(theta1):.2g}) but the wrist is {wrist[0] - bx:.3g} m off that plane",
            )
        theta1 = math.copysign(math.pi / 2, math.sin(theta1))
    elbow = 1.0 if seed[3] >= 0 else -1.0
    with np.errstate(over="ignore", invalid="ignore"):  # a target 1e200 m away: out of reach
        _, radial, height, cos_t3 = wrist_in_arm_plane(FLOAT_OPS, geometry, theta1, phi, position)
    if not -1.0 - 1e-12 <= cos_t3 <= 1.0 + 1e-12:
        reach = math.hypot(radial, height)  # the wrist's distance from J2, without overflow
        return failure(
            IKStatus.OUT_OF_REACH,
            f"the wrist is {reach:.6g} m from J2; the arm reaches "
            f"[{abs(geometry.a2 - geometry.a3):.6g}, {geometry.a2 + geometry.a3:.6g}] m",
        )
    theta5 = _roll(rotation, theta1, phi)
    q = np.array(arm_position_ik(FLOAT_OPS, geometry, theta1, phi, theta5, position, elbow))
    if vertical and y is not None:
        q[0] = y  # the plane through the wrist was chosen to contain this y
    for joint in (2, 3, 4, 5):
        q[joint] = _nearest_turn(q[joint], seed[joint])
    if y is not None and not vertical and abs(q[0] - y) > tolerance:
        return failure(
            IKStatus.OUT_OF_REACH,
            f"the tilted torch fixes the vehicle at y = {q[0]:.6g} m, not the requested {y:.6g} m",
            q,
        )
    q, error, iterations = _refine(
        robot, q, position, rotation, tolerance, max_iterations, free=_free_joints(vertical, y)
    )
    position_error, orientation_error = _error_norms(error)
    if position_error > tolerance or orientation_error > tolerance:
        return IKResult(
            IKStatus.NOT_CONVERGED,
            q,
            position_error,
            orientation_error,
            iterations,
            f"Newton refinement stopped at {position_error:.3g} m, {orientation_error:.3g} rad "
            f"after {iterations} iterations",
        )
    violation = _limit_violation(q, limits)
    if violation:
        return IKResult(
            IKStatus.POSITION_LIMIT, q, position_error, orientation_error, iterations, violation
        )
    measures = singularity_measures(q)
    singular = [kind for kind, value in measures.items() if value < SINGULAR_TOLERANCE]
    if singular:
        return IKResult(
            IKStatus.SINGULAR,
            q,
            position_error,
            orientation_error,
            iterations,
            f"the solution lies on a singular set ({', '.join(singular)} ≈ 0)",
        )
    return IKResult(IKStatus.SOLVED, q, position_error, orientation_error, iterations)


def _free_joints(vertical: bool, y: float | None) -> list[int]:
    """Coordinates the refinement may move: all six, less the one the redundancy rule fixes."""
    if not vertical:
        return list(range(6))
    return [1, 2, 3, 4, 5] if y is not None else [0, 2, 3, 4, 5]


def _error_norms(error: np.ndarray) -> tuple[float, float]:
    """(position [m], orientation [rad]) norms of a pose error (6,).

    ``math.hypot`` scales: no overflow (nor numpy's warning) for errors past 1e154.
    """
    return math.hypot(*error[:3]), math.hypot(*error[3:])


def _refine(
    robot: Any,
    q: np.ndarray,
    position: np.ndarray,
    rotation: np.ndarray,
    tolerance: float,
    max_iterations: int,
    free: list[int],
    damping: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Damped least-squares Newton steps on the free coordinates until the pose error is small."""
    error = _residual(robot, q, position, rotation)
    iterations = 0
    while iterations < max_iterations and max(_error_norms(error)) > tolerance:
        jacobian = robot.tcp_jacobian(q)[:, free]
        step = np.linalg.solve(
            jacobian.T @ jacobian + damping * np.eye(len(free)), jacobian.T @ error
        )
        q = q.copy()
        q[free] += step
        error = _residual(robot, q, position, rotation)
        iterations += 1
    return q, error, iterations
