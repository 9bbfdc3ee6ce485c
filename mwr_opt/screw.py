"""The screw-theory model of the MWR in CasADi, the linear-motion rates and Eq. 4 bounds.

Screws are written ``S = (s; p × s)`` (axis direction, moment about the world
origin), the paper's order. Joint i's screw times its rate, summed with the
vehicle's, is the end twist ``S_m = v_wl·S_wl + Σ ω_i·S_i`` (the paper's
Eq. 1); its moment part is the velocity of the body point at the world origin,
which equals the TCP velocity exactly when the angular part is zero.

All formulas are derived from the contract (docs/design.md); docs/model.md lists where
they differ from the paper's printed ones. Symbolic expressions are built once
per geometry and compiled into named ``casadi.Function`` objects.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from mwr_opt import kinematics
from mwr_opt.arguments import check_array, check_geometry, check_number
from mwr_opt.coordinates import JOINT_NAMES
from mwr_opt.errors import InputError
from mwr_opt.feasibility import speed_profile
from mwr_opt.ops import SYMBOLIC_OPS
from mwr_opt.problem import Geometry
from mwr_opt.singularity import SINGULAR_TOLERANCE, check_not_singular

Symbolic = Any
"""A CasADi expression (SX or MX); CasADi's stubs do not type its operators."""

__all__ = [
    "Binding",
    "SpeedInterval",
    "direction_rates_expr",
    "direction_rates_function",
    "end_twist_function",
    "joint_screws",
    "joint_screws_function",
    "linear_rates",
    "linear_rates_expr",
    "linear_rates_function",
    "path_rates_expr",
    "path_rates_function",
    "speed_interval",
    "tcp_position_expr",
]


# --------------------------------------------------------------------------- symbolic geometry


def _symbolic_points(geometry: Geometry, q: Symbolic) -> dict[str, Symbolic]:
    """Contract points and axes as CasADi expressions of q (:mod:`mwr_opt.kinematics`)."""
    return kinematics.contract_points(SYMBOLIC_OPS, geometry, [q[i] for i in range(6)])


def tcp_position_expr(geometry: Geometry, q: Symbolic) -> Symbolic:
    """(3,) TCP position [m] as a CasADi expression of q (SX or MX)."""
    return _symbolic_points(geometry, q)["tcp"]


def _screw(axis: Symbolic, point: Symbolic) -> Symbolic:
    return ca.vertcat(axis, ca.cross(point, axis))


def joint_screws_expr(geometry: Geometry, q: Symbolic) -> Symbolic:
    """(6, 6) matrix whose columns are S_wl, S_1..S_5, each (s; p × s), as expressions of q."""
    points = _symbolic_points(geometry, q)
    vehicle = ca.vertcat(0, 0, 0, 0, 1, 0)
    z_axis = ca.vertcat(0, 0, 1)
    columns = [
        vehicle,
        _screw(z_axis, points["base"]),
        _screw(points["n"], points["p2"]),
        _screw(points["n"], points["p3"]),
        _screw(points["n"], points["p4"]),
        _screw(points["t"], points["p4"]),
    ]
    return ca.horzcat(*columns)


@functools.lru_cache(maxsize=32)
def joint_screws_function(geometry: Geometry) -> ca.Function:
    """``joint_screws(q[6]) -> S[6x6]``: columns S_wl, S_1..S_5 in the order (s; p × s)."""
    q = ca.SX.sym("q", 6)
    return ca.Function("joint_screws", [q], [joint_screws_expr(geometry, q)], ["q"], ["S"])


@functools.lru_cache(maxsize=32)
def end_twist_function(geometry: Geometry) -> ca.Function:
    """``end_twist(q[6], qdot[6]) -> S_m[6]``, the paper's Eq. 1: S_m = Σ qdot_i·S_i.

    S_m = (ω; v_O): ω the torch's angular velocity [rad/s], v_O the velocity
    [m/s] of the body point at the world origin (the TCP velocity when ω = 0).
    """
    q = ca.SX.sym("q", 6)
    qdot = ca.SX.sym("qdot", 6)
    twist = ca.mtimes(joint_screws_expr(geometry, q), qdot)
    return ca.Function("end_twist", [q, qdot], [twist], ["q", "qdot"], ["S_m"])


def joint_screws(geometry: Geometry, q: np.ndarray) -> np.ndarray:
    """(6, 6) numeric joint screws at q: (6,) [m, rad]; see :func:`joint_screws_function`."""
    return np.asarray(joint_screws_function(geometry)(np.asarray(q, dtype=float)))


# --------------------------------------------------------------------------- linear motion


def linear_rates_expr(
    geometry: Geometry, q: Symbolic, v: Symbolic, omega1: Symbolic | None = None
) -> Symbolic:
    """(6,) joint rates that translate the torch with world velocity v (3,) [m/s], no rotation.

    The corrected Eqs. 2–3: θ1 stays fixed (ω1 = 0), the torch keeps its
    orientation (ω2 + ω3 + ω4 = 0, ω5 = 0). With R, Z the wrist's radial and
    vertical position in the arm plane,

        Ṙ = v_x / cos θ1,  v_wl = v_y − v_x·tan θ1,  Ż = v_z,
        [Ṙ; Ż] = [[a2·c2, a3·c23], [−a2·s2, −a3·s23]] · [ω2; ω2 + ω3]

    whose determinant is −a2·a3·sin θ3. Singular at cos θ1 = 0 and sin θ3 = 0;
    the expression does not guard them (see :func:`linear_rates`).

    omega1: with a vertical torch (θ2+θ3+θ4 = 0 or π) J1 and J5 are parallel,
    and turning θ1 at ω1 with θ5 at cos φ·ω1 moves the TCP, without turning
    the torch, by ω1·R·n (R the TCP's distance from the J1 axis, n the arm
    plane's normal). Given ω1, the rest of v is made by the θ1-fixed rates.
    Meaningless for a tilted torch (it would turn the torch).
    """
    t1 = q[1]
    if omega1 is not None:
        points = _symbolic_points(geometry, q)
        radial = ca.dot(points["tcp"] - points["base"], ca.vertcat(ca.cos(t1), ca.sin(t1), 0))
        v = v - omega1 * radial * points["n"]
    vehicle_rate, omega2, omega23 = _arm_plane_rates(geometry, q, v)
    if omega1 is None:
        return ca.vertcat(vehicle_rate, 0, omega2, omega23 - omega2, -omega23, 0)
    roll = ca.cos(q[2] + q[3] + q[4]) * omega1
    return ca.vertcat(vehicle_rate, omega1, omega2, omega23 - omega2, -omega23, roll)


def _arm_plane_rates(geometry: Geometry, q: Symbolic, w: Symbolic) -> tuple[Symbolic, ...]:
    """(vehicle rate, ω2, ω2 + ω3) that move the wrist with world velocity w (3,), θ1 fixed.

    The arm plane holds the wrist's radius R and height Z: Ṙ = w_x / cos θ1, the
    vehicle makes up the rest along y, v_wl = w_y − Ṙ·sin θ1, Ż = w_z, and the
    2×2 in-plane system [Ṙ; Ż] = [[a2·c2, a3·c23], [−a2·s2, −a3·s23]]·[ω2; ω2 + ω3]
    (determinant −a2·a3·sin θ3) gives the rest.
    """
    t1, t2, t3 = q[1], q[2], q[3]
    radial_rate = w[0] / ca.cos(t1)
    vertical_rate = w[2]
    vehicle_rate = w[1] - radial_rate * ca.sin(t1)
    s3 = ca.sin(t3)
    omega2 = (ca.sin(t2 + t3) * radial_rate + ca.cos(t2 + t3) * vertical_rate) / (geometry.a2 * s3)
    omega23 = -(ca.sin(t2) * radial_rate + ca.cos(t2) * vertical_rate) / (geometry.a3 * s3)
    return vehicle_rate, omega2, omega23


VERTICAL_SINE = 1e-9
"""|sin φ| below which the torch counts as vertical in the rates (θ1 is then a free choice)."""


def direction_rates_expr(
    geometry: Geometry,
    q: Symbolic,
    v: Symbolic,
    direction_rate: Symbolic,
    omega1: Symbolic = 0.0,
) -> Symbolic:
    """(6,) joint rates moving the TCP with velocity v (3,) [m/s] while the torch direction
    turns at ``direction_rate`` ḋ (3,) [1/s], θ5 held (the roll about the torch is free).

    The torch direction is t = −u(φ, θ1) with φ = θ2+θ3+θ4, so
    u̇ = φ̇·e_φ + θ̇1·sin φ·n with e_φ = (cos φ·cos θ1, cos φ·sin θ1, −sin φ) and
    n the arm plane's normal: φ̇ = u̇·e_φ and θ̇1 = u̇·n / sin φ for u̇ = −ḋ. The
    wrist p4 = TCP − d5·t then moves at v − d5·ḋ, of which θ1 carries
    θ̇1·R·n (R the wrist's radius from the J1 axis); the arm plane and the vehicle
    the rest (:func:`_arm_plane_rates`), and ω4 = φ̇ − ω2 − ω3, ω5 = 0.

    With ḋ = 0 these are :func:`linear_rates_expr`'s rates (θ1 fixed). Singular
    at cos θ1 = 0 and sin θ3 = 0. At a vertical torch (|sin φ| < :data:`VERTICAL_SINE`,
    J1 ∥ J5) ḋ·n must be 0 and θ1 is a free choice: its rate is then ``omega1``
    [rad/s] (the optimal pipeline's use of the redundancy; 0 keeps θ1).
    """
    t1 = q[1]
    phi = q[2] + q[3] + q[4]
    c1, s1, c_phi, s_phi = ca.cos(t1), ca.sin(t1), ca.cos(phi), ca.sin(phi)
    u_rate = -direction_rate
    phi_rate = c_phi * (u_rate[0] * c1 + u_rate[1] * s1) - s_phi * u_rate[2]
    vertical = ca.fabs(s_phi) < VERTICAL_SINE
    lean_rate = (-u_rate[0] * s1 + u_rate[1] * c1) / ca.if_else(vertical, 1.0, s_phi)
    theta1_rate = ca.if_else(vertical, omega1, lean_rate)
    points = _symbolic_points(geometry, q)
    wrist_radius = ca.dot(points["p4"] - points["base"], ca.vertcat(c1, s1, 0))
    w = v - geometry.d5 * direction_rate - theta1_rate * wrist_radius * points["n"]
    vehicle_rate, omega2, omega23 = _arm_plane_rates(geometry, q, w)
    return ca.vertcat(vehicle_rate, theta1_rate, omega2, omega23 - omega2, phi_rate - omega23, 0)


@functools.lru_cache(maxsize=32)
def direction_rates_function(geometry: Geometry) -> ca.Function:
    """``direction_rates(q[6], v[3], ddot[3]) -> qdot[6]``: see :func:`direction_rates_expr`
    (θ1 kept where the torch is vertical)."""
    q = ca.SX.sym("q", 6)
    v = ca.SX.sym("v", 3)
    ddot = ca.SX.sym("ddot", 3)
    return ca.Function(
        "direction_rates",
        [q, v, ddot],
        [direction_rates_expr(geometry, q, v, ddot)],
        ["q", "v", "ddot"],
        ["qdot"],
    )


def path_rates_expr(
    geometry: Geometry,
    orientation: str,
    q: Symbolic,
    v: Symbolic,
    direction_rate: Symbolic,
    omega1: Symbolic,
) -> Symbolic:
    """The joint rates that follow a seam path: TCP velocity v (3,) [m/s], the torch turning
    at ``direction_rate`` (3,) [1/s], ``omega1`` the θ1 rate a vertical torch may take.

    orientation "hold" (the tool orientation held, ω = 0: :func:`linear_rates_expr`,
    the direction rate is 0) or "seam" (the direction followed, the roll free:
    :func:`direction_rates_expr`).
    """
    if orientation == "hold":
        return linear_rates_expr(geometry, q, v, omega1)
    return direction_rates_expr(geometry, q, v, direction_rate, omega1)


@functools.lru_cache(maxsize=32)
def path_rates_function(geometry: Geometry, orientation: str) -> ca.Function:
    """``path_rates(q[6], v[3], ddot[3], omega1) -> qdot[6]``: see :func:`path_rates_expr`."""
    q = ca.SX.sym("q", 6)
    v = ca.SX.sym("v", 3)
    ddot = ca.SX.sym("ddot", 3)
    omega1 = ca.SX.sym("omega1")
    return ca.Function(
        "path_rates",
        [q, v, ddot, omega1],
        [ca.densify(path_rates_expr(geometry, orientation, q, v, ddot, omega1))],
        ["q", "v", "ddot", "omega1"],
        ["qdot"],
    )


@functools.lru_cache(maxsize=32)
def linear_rates_function(geometry: Geometry) -> ca.Function:
    """``linear_rates(q[6], v[3]) -> qdot[6]``: see :func:`linear_rates_expr`."""
    q = ca.SX.sym("q", 6)
    v = ca.SX.sym("v", 3)
    return ca.Function(
        "linear_rates", [q, v], [linear_rates_expr(geometry, q, v)], ["q", "v"], ["qdot"]
    )


def linear_rates(
    geometry: Geometry,
    q: np.ndarray,
    velocity: np.ndarray,
    tolerance: float = SINGULAR_TOLERANCE,
) -> np.ndarray:
    """(6,) rates [m/s, rad/s] moving the TCP with ``velocity`` (3,) [m/s], orientation fixed.

    Raises:
        SingularityError: |cos θ1| or |sin θ3| is below ``tolerance`` (or is NaN).
        InputError: an argument has the wrong type or shape, ``q`` or ``velocity`` holds
            NaN or inf, ``tolerance`` is not a finite number > 0, or ``velocity`` is so
            large that the rates overflow.
    """
    check_geometry(geometry)
    q = check_array(q, "q", ((6,),), finite="any")
    velocity = check_array(velocity, "velocity", ((3,),))
    if not check_number(tolerance, "tolerance", minimum=0.0) > 0.0:
        raise InputError("tolerance", tolerance, "a finite number > 0")
    if np.any(np.isinf(q)):  # math.cos(inf) raises; NaN still counts as singular below
        check_array(q, "q", ((6,),))
    check_not_singular(q, tolerance)
    check_array(q, "q", ((6,),))
    rates = np.asarray(linear_rates_function(geometry)(q, velocity)).reshape(6)
    if not np.all(np.isfinite(rates)):
        raise InputError(
            "velocity",
            velocity.tolist(),
            "a TCP velocity [m/s] whose joint rates at q are finite "
            f"(they overflow: {rates.tolist()})",
        )
    return rates


# --------------------------------------------------------------------------- Eq. 4


@dataclass(frozen=True)
class Binding:
    """A velocity limit that bounds the seam speed: joint index, its name and which side."""

    joint: int
    side: str  # "min" or "max"
    limit: float  # the limit's value [m/s or rad/s]

    @property
    def name(self) -> str:
        """The joint's name, e.g. ``"theta3"``."""
        return JOINT_NAMES[self.joint]

    def __str__(self) -> str:
        return f"{self.name} velocity_{self.side} = {self.limit:.6g}"


@dataclass(frozen=True)
class SpeedInterval:
    """Feasible signed speeds s along a seam direction d at one configuration (Eq. 4, corrected).

    The TCP velocity s·d is feasible for ``lower <= s <= upper`` [m/s]. ``feasible``
    is False when no s (not even 0) satisfies every limit; then ``lower > upper``.
    ``rates_per_speed`` (6,) are the joint rates per unit speed [rad/m, m/m].
    """

    lower: float
    upper: float
    binding_lower: Binding | None
    binding_upper: Binding | None
    rates_per_speed: np.ndarray

    @property
    def feasible(self) -> bool:
        """Whether some speed (possibly zero) satisfies every velocity limit."""
        return bool(self.lower <= self.upper)

    def contains(self, speed: float) -> bool:
        """Whether the signed ``speed`` [m/s] lies in the interval."""
        return bool(self.lower <= speed <= self.upper)


def speed_interval(
    geometry: Geometry,
    q: np.ndarray,
    direction: np.ndarray,
    velocity_min: np.ndarray,
    velocity_max: np.ndarray,
    tolerance: float = SINGULAR_TOLERANCE,
    direction_rate: np.ndarray | None = None,
) -> SpeedInterval:
    """Interval of feasible speeds along ``direction`` (3,) at q under the velocity box.

    One row of the vectorised Eq. 4 (:func:`mwr_opt.feasibility.speed_profile`)
    with the screw model's rates per unit speed, qdot = s·r(q, d): with the tool
    orientation held (:func:`linear_rates`), or, given ``direction_rate`` (3,) (the
    torch direction's turn per unit of the same speed [1/m]), with the torch
    following its direction and θ5 held (:func:`direction_rates_expr`).

    Raises:
        SingularityError: the configuration is singular (see :func:`linear_rates`).
        InputError: an argument has the wrong type or shape, ``direction`` is not finite
            and non-zero, or a velocity limit is NaN (see :func:`linear_rates`).
    """
    direction = check_array(direction, "direction", ((3,),))
    with np.errstate(over="ignore"):
        norm = float(np.linalg.norm(direction))
    if not (math.isfinite(norm) and norm > 0.0):
        raise InputError(
            "direction", direction.tolist(), "a (3,) direction with a finite, non-zero norm"
        )
    velocity_min = check_array(velocity_min, "velocity_min", ((6,),), finite="no_nan")
    velocity_max = check_array(velocity_max, "velocity_max", ((6,),), finite="no_nan")
    if direction_rate is None:
        rates = linear_rates(geometry, q, direction / norm, tolerance)
    else:
        turn = check_array(direction_rate, "direction_rate", ((3,),))
        q = check_array(q, "q", ((6,),))
        check_not_singular(q, tolerance)
        function = direction_rates_function(geometry)
        rates = np.asarray(function(q, direction / norm, turn / norm), dtype=float).ravel()
    row = speed_profile(np.zeros(1), np.zeros(1), rates[None, :], velocity_min, velocity_max)
    rates.setflags(write=False)
    lower, upper = float(row.lower[0]), float(row.upper[0])

    def binding(
        joint: np.ndarray, side: np.ndarray, limit: np.ndarray, end: float
    ) -> Binding | None:
        if math.isinf(end) and not lower > upper:  # no limit sets this end
            return None
        return Binding(int(joint[0]), str(side[0]), float(limit[0]))

    return SpeedInterval(
        lower,
        upper,
        binding(row.joint_lower, row.side_lower, row.limit_lower, lower),
        binding(row.joint_upper, row.side_upper, row.limit_upper, upper),
        rates,
    )
