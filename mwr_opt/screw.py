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
    "end_twist_function",
    "joint_screws",
    "joint_screws_function",
    "linear_rates",
    "linear_rates_expr",
    "linear_rates_function",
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
    t1, t2, t3 = q[1], q[2], q[3]
    if omega1 is not None:
        points = _symbolic_points(geometry, q)
        radial = ca.dot(points["tcp"] - points["base"], ca.vertcat(ca.cos(t1), ca.sin(t1), 0))
        v = v - omega1 * radial * points["n"]
    radial_rate = v[0] / ca.cos(t1)
    vertical_rate = v[2]
    vehicle_rate = v[1] - radial_rate * ca.sin(t1)
    s3 = ca.sin(t3)
    omega2 = (ca.sin(t2 + t3) * radial_rate + ca.cos(t2 + t3) * vertical_rate) / (geometry.a2 * s3)
    omega23 = -(ca.sin(t2) * radial_rate + ca.cos(t2) * vertical_rate) / (geometry.a3 * s3)
    if omega1 is None:
        return ca.vertcat(vehicle_rate, 0, omega2, omega23 - omega2, -omega23, 0)
    roll = ca.cos(q[2] + q[3] + q[4]) * omega1
    return ca.vertcat(vehicle_rate, omega1, omega2, omega23 - omega2, -omega23, roll)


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
) -> SpeedInterval:
    """Interval of feasible speeds along ``direction`` (3,) at q under the velocity box.

    One row of the vectorised Eq. 4 (:func:`mwr_opt.feasibility.speed_profile`)
    with the screw model's rates per unit speed, qdot = s·r(q, d).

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
    rates = linear_rates(geometry, q, direction / norm, tolerance)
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
