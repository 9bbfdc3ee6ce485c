"""Jerk-limited interpolation of the weld with Ruckig, sampled at the servo period.

Ruckig plans the motion in the **path coordinate** σ (arc length along the
seam, the retimed path's own parameter) from rest to rest, with σ's velocity,
acceleration and jerk bounded by what every joint allows along the whole
path (``v_i / |q_i'(σ)|`` and alike, with a safety factor for the curvature
terms), σ̇ ≥ 0 and the weld speed as a cap. The joints follow by the chain
rule, ``q̇ = q'·σ̇``, ``q̈ = q''·σ̇² + q'·σ̈``, so every servo sample lies on
the path and keeps the torch orientation (the spline preserves the linear
invariants of the knots). Interpolating each joint and each step on its own,
as first built, let the TCP leave the seam by up to 3 mm wherever the jerk
limit stretched a step (docs/pipeline.md). This replaces the paper's
polynomial interpolation of step (4); the ``ik`` strategy keeps its quintics
(:meth:`mwr_opt.solution.Solution.interpolate`).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from mwr_opt.errors import MwrError
from mwr_opt.feasibility import speed_profile, velocity_use
from mwr_opt.problem import Limits
from mwr_opt.retime import Retimed

__all__ = ["InterpolationError", "ServoTrajectory", "interpolate_path"]

SAFETY = 0.9
"""Fraction of the joint limits mapped onto σ; the rest covers the curvature terms q''·σ̇²."""

_UNBOUNDED = 1e6


class InterpolationError(MwrError):
    """Ruckig found no motion for a step (the step index and time are in the message)."""


@dataclass(frozen=True)
class ServoTrajectory:
    """Servo samples every ``period`` [s]: t (S,); arc (S,) σ [m]; q, qd, qdd (S, 6).

    duration: Ruckig's duration of the weld [s] (the last sample holds the end);
    compute_time_s: time spent in Ruckig and sampling.
    """

    period: float
    t: np.ndarray
    arc: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    duration: float
    compute_time_s: float


def _path_limits(
    first: np.ndarray, limits: Limits, speed_cap: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """σ's velocity, acceleration and jerk bounds at each grid point from q'(σ) (N, 6).

    The velocity bound is Eq. 4 with q' as the rates per unit speed.
    """
    arc = np.zeros(len(first))
    fastest = speed_profile(arc, arc, first, limits.velocity_min, limits.velocity_max).upper
    with np.errstate(divide="ignore"):
        scale = 1.0 / np.abs(first)
    v = np.minimum(SAFETY * fastest, speed_cap)
    a = SAFETY * (limits.acceleration * scale).min(axis=1)
    j = SAFETY * (limits.jerk * scale).min(axis=1)
    return v, np.minimum(a, _UNBOUNDED), np.minimum(j, _UNBOUNDED)


def interpolate_path(
    retimed: Retimed, limits: Limits, period: float, speed_cap: float
) -> ServoTrajectory:
    """The weld from rest to rest along the retimed path, jerk-limited, sampled every ``period``.

    Ruckig plans σ(t) from (0, 0, 0) to (L, 0, 0) under the tightest of the
    joints' limits over the whole path mapped onto σ (and the weld speed cap),
    so the cruise speed is feasible at every point of the seam. The samples
    are then checked joint by joint, curvature terms included; where a limit
    is passed, σ's bound for that order is tightened by the excess and the
    motion planned again (at most ``_TIGHTENINGS`` times).

    Raises:
        InterpolationError: Ruckig finds no trajectory, or the limits still do
            not hold after tightening.
    """
    started = time.perf_counter()
    arc = retimed.arc
    v_lim, a_lim, j_lim = _path_limits(retimed.path(arc, 1)[:, :6], limits, speed_cap)
    bounds = np.array([v_lim.min(), a_lim.min(), j_lim.min()])
    for _ in range(_TIGHTENINGS):
        servo = _sample(retimed, period, bounds)
        excess = _excess(servo, limits, period)
        if not np.isfinite(excess[0]):
            raise InterpolationError(
                "the retimed path moves a joint against a one-sided velocity limit "
                "(velocity_min >= 0 or velocity_max <= 0); no speed along it keeps that limit"
            )
        if excess.max() <= 1.0:
            return dataclasses.replace(servo, compute_time_s=time.perf_counter() - started)
        # the curvature terms grow with σ̇² (acceleration) and σ̇³ (jerk): the speed
        # bound comes down with them, each order's own bound by its excess
        velocity, acceleration, jerk = np.maximum(excess, 1.0)
        bounds = (
            bounds
            / np.array([max(velocity, np.sqrt(acceleration), np.cbrt(jerk)), acceleration, jerk])
            * (1 - 1e-3)
        )
    raise InterpolationError(
        "the joint limits still do not hold along the path after tightening the path "
        f"bounds {_TIGHTENINGS} times (excess velocity/acceleration/jerk: {excess})"
    )


_TIGHTENINGS = 8


def _excess(servo: ServoTrajectory, limits: Limits, period: float) -> np.ndarray:
    """Largest ratio to its limit of the joints' velocity, acceleration and jerk (3,)."""
    velocity = velocity_use(servo.qd, limits.velocity_min, limits.velocity_max)
    acceleration = np.abs(servo.qdd) / limits.acceleration
    jerk = np.abs(np.diff(servo.qdd, axis=0)) / period / limits.jerk
    return np.array([velocity.max(), acceleration.max(), jerk.max(initial=0.0)])


def _evaluate(trajectory: Trajectory, times: np.ndarray) -> tuple[np.ndarray, ...]:
    """Position, velocity, acceleration of a 1-DOF Ruckig trajectory at many times at once.

    Ruckig's profile is seven phases of constant jerk with the state at each
    phase start; this evaluates the cubic pieces with numpy instead of one
    ``at_time`` call per servo sample.
    """
    profile = trajectory.profiles[0][0]
    if profile.brake.duration > 0 or profile.accel.duration > 0:  # not from rest: no shortcut
        states = np.array([trajectory.at_time(float(t)) for t in times])[:, :, 0]
        return states[:, 0], states[:, 1], states[:, 2]
    durations = np.asarray(profile.t)
    starts = np.concatenate([[0.0], np.cumsum(durations)])
    phase = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(durations) - 1)
    dt = times - starts[phase]
    jerk = np.asarray(profile.j)[phase]
    a0, v0, p0 = (np.asarray(x)[phase] for x in (profile.a, profile.v, profile.p))
    position = p0 + v0 * dt + a0 * dt**2 / 2 + jerk * dt**3 / 6
    velocity = v0 + a0 * dt + jerk * dt**2 / 2
    acceleration = a0 + jerk * dt
    return position, velocity, acceleration


def _sample(retimed: Retimed, period: float, bounds: np.ndarray) -> ServoTrajectory:
    """Ruckig in σ under ``bounds`` = (velocity, acceleration, jerk), sampled every ``period``."""
    arc = retimed.arc
    otg = Ruckig(1)
    trajectory = Trajectory(1)
    parameters = InputParameter(1)
    parameters.current_position = [float(arc[0])]
    parameters.target_position = [float(arc[-1])]
    parameters.max_velocity = [float(bounds[0])]
    parameters.min_velocity = [0.0]
    parameters.max_acceleration = [float(bounds[1])]
    parameters.max_jerk = [float(bounds[2])]
    try:
        result = otg.calculate(parameters, trajectory)
    except RuckigError as error:
        raise InterpolationError(f"Ruckig found no trajectory along the path: {error}") from error
    if result not in (Result.Working, Result.Finished):
        raise InterpolationError(f"Ruckig found no trajectory along the path: {result.name}")
    count = int(np.floor(trajectory.duration / period)) + 2
    times = np.arange(count) * period
    s, s_dot, s_ddot = _evaluate(trajectory, np.minimum(times, trajectory.duration))
    s = np.clip(s, arc[0], arc[-1])
    s_dot = np.maximum(s_dot, 0.0)  # σ̇ ≥ 0 is Ruckig's bound; below it is round-off (1e-18)
    first_path = retimed.path(s, 1)[:, :6]
    return ServoTrajectory(
        period=period,
        t=times,
        arc=s,
        q=retimed.path(s)[:, :6],
        qd=first_path * s_dot[:, None],
        qdd=retimed.path(s, 2)[:, :6] * s_dot[:, None] ** 2 + first_path * s_ddot[:, None],
        duration=float(trajectory.duration),
        compute_time_s=0.0,
    )
