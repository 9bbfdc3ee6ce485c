"""Time-optimal retiming of a joint path with TOPP-RA: velocity, acceleration, TCP speed.

The path is given by configurations at arc lengths σ along the seam. TOPP-RA
finds the fastest path velocity σ̇(σ) that keeps every joint inside its
velocity and acceleration limits, starting and ending at rest. The weld speed
cap enters as a seventh path coordinate equal to σ itself, with velocity limit
= the cap: since the seam is straight, σ̇ *is* the TCP speed, so the weld
section runs at the cap and the ramps at both ends are time-optimal.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from mwr_opt.coordinates import JOINT_NAMES, JOINT_UNITS
from mwr_opt.deferred import pyplot_deferred
from mwr_opt.errors import MwrError
from mwr_opt.problem import Limits

with pyplot_deferred():  # toppra imports pyplot for its plotting helpers only
    import toppra
    import toppra.algorithm
    import toppra.constraint

__all__ = ["RetimeError", "Retimed", "require_rest", "retime"]

SAFETY = 0.98
"""Fraction of the limits TOPP-RA plans with, so discretisation stays inside them."""

TCP_ACCELERATION = 1.0
"""Path acceleration bound [m/s²] of the TCP coordinate; the joints' limits bind first."""


class RetimeError(MwrError):
    """TOPP-RA found no feasible parametrisation of the path."""


@dataclass(frozen=True)
class Retimed:
    """A time-parametrised path, at the path's own samples (the TOPP-RA grid points).

    t: (N,) [s]; arc: (N,) [m]; path_speed: (N,) σ̇ [m/s] (the TCP speed);
    path_acceleration: (N,) σ̈ [m/s²] of the segment starting at each point
    (zero at both ends, at rest); q, qd, qdd: (N, 6) [m, rad, /s, /s²];
    path: the cubic spline q(σ) (7 coordinates, the last is σ itself);
    solve_time_s: TOPP-RA time.
    """

    t: np.ndarray
    arc: np.ndarray
    path_speed: np.ndarray
    path_acceleration: np.ndarray
    path: toppra.SplineInterpolator
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    solve_time_s: float

    @property
    def duration(self) -> float:
        """Total duration [s], ramps included."""
        return float(self.t[-1])


def _jerk_feasible_ends(arc: np.ndarray, first: np.ndarray, limits: Limits) -> np.ndarray:
    """The fastest σ̇ a jerk-limited start from rest (and stop to rest) allows at each grid point.

    TOPP-RA assumes acceleration can jump. To reach path speed v from rest
    and arrive with zero acceleration, jerk j and acceleration a need at least
    the distance σ(v) = v·(2a/j + t_a)/2 with t_a = max(0, (v − a²/j)/a) (for
    v ≤ a²/j: σ = v·√(v/j)); the speed allowed at a distance Δσ from either end
    is the inverse. The joint limits map onto σ through q'(σ), with the
    retiming's safety factor.
    """
    with np.errstate(divide="ignore", over="ignore"):  # a joint at rest: no bound (inf)
        scale = 1.0 / np.abs(first)
        jerk = SAFETY * float((limits.jerk * scale).min())
        acceleration = SAFETY * float((limits.acceleration * scale).min())
    top = np.sqrt(2 * acceleration * (arc[-1] - arc[0])) + acceleration**2 / jerk
    speed = np.linspace(0.0, top, 2000)
    short = speed <= acceleration**2 / jerk
    hold = np.maximum(0.0, (speed - acceleration**2 / jerk) / acceleration)
    distance = np.where(
        short, speed * np.sqrt(speed / jerk), speed * (2 * acceleration / jerk + hold) / 2
    )
    from_start = np.interp(arc - arc[0], distance, speed, right=np.inf)
    to_end = np.interp(arc[-1] - arc, distance, speed, right=np.inf)
    return np.minimum(from_start, to_end)


def require_rest(limits: Limits) -> None:
    """Raise :class:`RetimeError` unless every velocity box holds 0 (a motion from rest to rest).

    A box such as ``velocity_min[0] = 0.005`` (the vehicle never slower than
    5 mm/s) can hold a constant-speed weld but no start from rest.
    """
    for index, (low, high) in enumerate(zip(limits.velocity_min, limits.velocity_max, strict=True)):
        if low > 0 or high < 0:
            name, unit = JOINT_NAMES[index], JOINT_UNITS[index]
            side, value = ("velocity_min", low) if low > 0 else ("velocity_max", high)
            raise RetimeError(
                f"limits.{side}[{index}] = {value:g} {unit}/s keeps {name} from ever resting, "
                "but the retimed weld starts and ends at rest: widen that limit to include 0, "
                "or plan with strategy 'hybrid' (constant speed from the first sample, no ramps)"
            )


def retime(arc: np.ndarray, q: np.ndarray, limits: Limits, speed_cap: float) -> Retimed:
    """Retime the path q (N, 6) at arc lengths ``arc`` (N,) [m] with TCP speed ≤ ``speed_cap``.

    Raises:
        RetimeError: a velocity box excludes 0 (:func:`require_rest`), or TOPP-RA
            reports the path infeasible (e.g. a joint would have to move at rest).
    """
    require_rest(limits)
    started = time.perf_counter()
    arc = np.asarray(arc, dtype=float)
    waypoints = np.hstack([np.asarray(q, dtype=float), arc[:, None]])
    path = toppra.SplineInterpolator(arc, waypoints)
    # the joints plan with SAFETY of their limits; the weld speed cap holds exactly
    velocity = np.vstack(
        [
            SAFETY * np.column_stack([limits.velocity_min, limits.velocity_max]),
            [-speed_cap, speed_cap],
        ]
    )
    acceleration = np.vstack(
        [
            SAFETY * np.column_stack([-limits.acceleration, limits.acceleration]),
            [-TCP_ACCELERATION, TCP_ACCELERATION],
        ]
    )
    constraints = [
        toppra.constraint.JointVelocityConstraint(velocity),
        toppra.constraint.JointAccelerationConstraint(acceleration),
    ]
    instance = toppra.algorithm.TOPPRA(
        constraints, path, gridpoints=arc, parametrizer="ParametrizeConstAccel"
    )
    sdd, sd, _ = instance.compute_parameterization(0.0, 0.0)
    if sd is None or sdd is None or not np.all(np.isfinite(sd)):
        raise RetimeError(
            "TOPP-RA found no feasible time parametrisation of the path under the velocity "
            "and acceleration limits"
        )
    sd = np.maximum(np.asarray(sd, dtype=float), 0.0)
    steps = np.diff(arc)
    first = path(arc, 1)[:, :6]
    sd = np.minimum(sd, _jerk_feasible_ends(arc, first, limits))
    # constant path acceleration on each segment between the grid points
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * steps)
    # constant path acceleration on each segment: Δt = 2·Δσ / (σ̇_i + σ̇_{i+1})
    durations = 2.0 * steps / (sd[:-1] + sd[1:])
    t = np.concatenate([[0.0], np.cumsum(durations)])
    second = path(arc, 2)[:, :6]
    accel = np.concatenate([[0.0], sdd[1:], [0.0]])  # at rest at both ends, no jump from/to rest
    return Retimed(
        t=t,
        arc=arc,
        path_speed=sd,
        path_acceleration=accel,
        path=path,
        q=np.asarray(q, dtype=float),
        qd=first * sd[:, None],
        qdd=second * sd[:, None] ** 2 + first * accel[:, None],
        solve_time_s=time.perf_counter() - started,
    )
