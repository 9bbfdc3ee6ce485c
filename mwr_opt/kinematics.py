"""The contract kinematics, written once over a math namespace (:mod:`mwr_opt.ops`).

docs/design.md's robot model: with ``u(φ) = (sin φ cos θ1, sin φ sin θ1, cos φ)``
the arm base sits at world ``(0, y, 0) + base_offset``, J2 at
``p2 = base + (0, 0, a1)``, J3 at ``p3 = p2 + a2·u(θ2)``, the wrist at
``p4 = p3 + a3·u(θ2+θ3)``, the torch axis is ``t = −u(θ2+θ3+θ4)`` and the TCP
``p4 + d5·t``. The same source gives the numpy FK of many configurations
(:func:`mwr_opt.robot.contract_points`) and the CasADi expressions of the
screw model, the step loop and the NLP (:mod:`mwr_opt.screw`).

The closed-form position IK (:func:`arm_position_ik`) inverts the same
geometry for a given θ1, φ = θ2+θ3+θ4 and θ5; it is used on floats by
:func:`mwr_opt.ik.solve_ik`, on arrays by the optimal pipeline and
symbolically by the compiled step loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mwr_opt.problem import Geometry

__all__ = [
    "arm_position_ik",
    "contract_points",
    "tcp_and_tool_rotation",
    "tool_rotation",
    "torch_angles",
    "wrist_in_arm_plane",
]


def contract_points(ops: Any, geometry: Geometry, q: Sequence[Any]) -> dict[str, Any]:
    """Joint points and axes of the contract from the components ``q = (y, θ1, .., θ5)``.

    ops: :data:`~mwr_opt.ops.ARRAY_OPS` (components (N,) arrays: (N, 3) results) or
    :data:`~mwr_opt.ops.SYMBOLIC_OPS` (CasADi scalars: 3×1 columns). Returns
    ``base``, ``p2``, ``p3``, ``p4`` (the wrist), ``tcp`` [m] and the unit axes ``n``
    (J2–J4) and ``t`` (the torch axis, J5).
    """
    y, t1, t2, t3, t4 = q[0], q[1], q[2], q[3], q[4]
    c1, s1 = ops.cos(t1), ops.sin(t1)

    def u(phi: Any) -> Any:
        sin_phi = ops.sin(phi)
        return ops.vector(sin_phi * c1, sin_phi * s1, ops.cos(phi))

    zero = ops.zeros_like(y)
    bx, by, bz = geometry.base_offset
    base = ops.vector(zero + bx, y + by, zero + bz)
    p2 = ops.vector(zero + bx, y + by, zero + bz + geometry.a1)
    p3 = p2 + geometry.a2 * u(t2)
    p4 = p3 + geometry.a3 * u(t2 + t3)
    t = -u(t2 + t3 + t4)
    n = ops.vector(-s1, c1, zero)
    return {"base": base, "p2": p2, "p3": p3, "p4": p4, "tcp": p4 + geometry.d5 * t, "n": n, "t": t}


def tool_rotation(q: np.ndarray) -> np.ndarray:
    """The tool orientation ``Rz(θ1)·Ry(θ2+θ3+θ4)·Ry(π)·Rz(θ5)``: (3, 3) or (N, 3, 3) at q."""
    q = np.asarray(q, dtype=float)
    t1, phi, t5 = q[..., 1], q[..., 2] + q[..., 3] + q[..., 4], q[..., 5]
    return _rotation(np.cos(t1), np.sin(t1), np.cos(phi), np.sin(phi), np.cos(t5), np.sin(t5))


def tcp_and_tool_rotation(geometry: Geometry, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The TCP (N, 3) [m] and the tool orientation (N, 3, 3) at q (N, 6), sharing their sines.

    The TCP of :func:`contract_points` with its terms gathered: the arm plane's radius
    ``a2·sin θ2 + a3·sin(θ2+θ3) − d5·sin φ`` along (cos θ1, sin θ1) and the height
    ``a1 + a2·cos θ2 + a3·cos(θ2+θ3) − d5·cos φ`` (equal to it within a few units in
    the last place); the orientation is :func:`tool_rotation`'s. For the servo samples'
    evaluation, where these two are all that is needed.
    """
    t1, t2, t23 = q[:, 1], q[:, 2], q[:, 2] + q[:, 3]
    phi = t23 + q[:, 4]
    c1, s1, cp, sp = np.cos(t1), np.sin(t1), np.cos(phi), np.sin(phi)
    radius = geometry.a2 * np.sin(t2) + geometry.a3 * np.sin(t23) - geometry.d5 * sp
    bx, by, bz = geometry.base_offset
    tcp = np.empty((len(q), 3))
    tcp[:, 0] = bx + radius * c1
    tcp[:, 1] = q[:, 0] + by + radius * s1
    tcp[:, 2] = (
        bz + geometry.a1 + geometry.a2 * np.cos(t2) + geometry.a3 * np.cos(t23) - geometry.d5 * cp
    )
    return tcp, _rotation(c1, s1, cp, sp, np.cos(q[:, 5]), np.sin(q[:, 5]))


def _rotation(
    c1: np.ndarray, s1: np.ndarray, cp: np.ndarray, sp: np.ndarray, c5: np.ndarray, s5: np.ndarray
) -> np.ndarray:
    """``Rz(θ1)·Ry(φ)·Ry(π)·Rz(θ5)`` (..., 3, 3) from the cosines and sines of θ1, φ, θ5.

    Filled element by element into a (3, 3, ...) array and returned as its (..., 3, 3)
    view: each element's values lie side by side, which the fill and the orientation
    errors read fastest.
    """
    # Rz(θ1)·Ry(φ)·Ry(π) = Rz(θ1)·[[−cφ, 0, −sφ], [0, 1, 0], [sφ, 0, −cφ]], then ·Rz(θ5):
    # columns x = c5·a + s5·b, y = −s5·a + c5·b, z = c, filled row by row
    a = (-c1 * cp, -s1 * cp, sp)
    b = (-s1, c1, np.zeros_like(c1))
    c = (-c1 * sp, -s1 * sp, -cp)
    rotation = np.empty((3, 3, *np.shape(c1)))
    for row in range(3):
        rotation[row, 0] = c5 * a[row] + s5 * b[row]
        rotation[row, 1] = -s5 * a[row] + c5 * b[row]
        rotation[row, 2] = c[row]
    return np.moveaxis(rotation, (0, 1), (-2, -1))


def torch_angles(
    ops: Any, direction: Any, theta1_reference: Any, phi_reference: Any
) -> tuple[Any, Any]:
    """(θ1, φ = θ2+θ3+θ4) that put the torch axis t = −u(φ) along the unit ``direction``.

    θ1 turns the arm plane from ``theta1_reference`` the least way (less than a
    quarter turn) to contain the torch; φ is the torch's angle in that plane,
    within half a turn of ``phi_reference``. A vertical direction leaves θ1 free:
    it keeps ``theta1_reference`` (J1 ∥ J5). With u = −direction, u_r and u_n its
    parts along the reference plane and its normal: θ1 = θ1_ref + atan(u_n / u_r),
    sin φ = u_r·cos δ + u_n·sin δ (signed: the side of J1 the torch leans to),
    cos φ = u_z. direction: indexable by 0, 1, 2 (floats, arrays, CasADi).
    """
    ux, uy, uz = -direction[0], -direction[1], -direction[2]
    c_ref, s_ref = ops.cos(theta1_reference), ops.sin(theta1_reference)
    radial = ux * c_ref + uy * s_ref
    normal = -ux * s_ref + uy * c_ref
    # atan(u_n / u_r) in (−π/2, π/2), and 0 for a vertical torch (u_r = u_n = 0)
    turn = ops.atan2(normal * radial, radial * radial)
    sin_phi = radial * ops.cos(turn) + normal * ops.sin(turn)
    c_phi_ref, s_phi_ref = ops.cos(phi_reference), ops.sin(phi_reference)
    phi = phi_reference + ops.atan2(
        sin_phi * c_phi_ref - uz * s_phi_ref, uz * c_phi_ref + sin_phi * s_phi_ref
    )
    return theta1_reference + turn, phi


def wrist_in_arm_plane(
    ops: Any, geometry: Geometry, theta1: Any, phi: Any, tcp: Any
) -> tuple[Any, Any, Any, Any]:
    """(y, R, Z, D): vehicle, wrist radius and height in the arm plane, D = cos θ3 needed.

    The wrist p4 = TCP − d5·t with t = −u(φ); the vehicle coordinate follows
    from θ1 because the arm plane must contain the wrist. |D| > 1 means the
    wrist is out of the arm's reach. tcp: indexable by 0, 1, 2 (a (3,) or (3, N)
    array, or a CasADi column).
    """
    bx, by, bz = geometry.base_offset
    c1, s1 = ops.cos(theta1), ops.sin(theta1)
    sin_phi = ops.sin(phi)
    wx = tcp[0] + geometry.d5 * sin_phi * c1
    wy = tcp[1] + geometry.d5 * sin_phi * s1
    wz = tcp[2] + geometry.d5 * ops.cos(phi)
    y = wy - by - ops.tan(theta1) * (wx - bx)
    radial = c1 * (wx - bx) + s1 * (wy - y - by)
    vertical = wz - bz - geometry.a1
    a2, a3 = geometry.a2, geometry.a3
    cos_t3 = (radial * radial + vertical * vertical - a2 * a2 - a3 * a3) / (2 * a2 * a3)
    return y, radial, vertical, cos_t3


def arm_position_ik(
    ops: Any,
    geometry: Geometry,
    theta1: Any,
    phi: Any,
    theta5: Any,
    tcp: Any,
    elbow: Any,
) -> list[Any]:
    """Closed-form (y, θ1..θ5) placing the TCP at ``tcp`` with θ1, φ = θ2+θ3+θ4, θ5 given.

    ``elbow`` (±1) picks the sign of θ3. Works on floats (``FLOAT_OPS``, which
    clips cos θ3 into [−1, 1]: check reach with :func:`wrist_in_arm_plane`
    first), arrays (``ARRAY_OPS``) and CasADi expressions (``SYMBOLIC_OPS``:
    out of reach gives NaN).
    """
    y, radial, vertical, cos_t3 = wrist_in_arm_plane(ops, geometry, theta1, phi, tcp)
    a2, a3 = geometry.a2, geometry.a3
    theta3 = elbow * ops.acos(cos_t3)
    theta2 = ops.atan2(radial, vertical) - ops.atan2(
        a3 * ops.sin(theta3), a2 + a3 * ops.cos(theta3)
    )
    return [y, theta1, theta2, theta3, phi - theta2 - theta3, theta5]
