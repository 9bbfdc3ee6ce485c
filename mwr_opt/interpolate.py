"""Jerk-limited interpolation of each step with Ruckig, sampled at the servo period.

Between consecutive states (q, q̇, q̈) of a timed path, Ruckig computes the
motion that reaches the next state exactly, within the velocity (asymmetric),
acceleration and jerk limits, taking at least the step's planned duration
(longer only where the jerk limit needs it). The motions are chained, so the
servo samples are continuous in position, velocity and acceleration. This
replaces the paper's polynomial interpolation of step (4); the ``ik`` strategy
keeps its quintic polynomials (:meth:`mwr_opt.solution.Solution.interpolate`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from mwr_opt.errors import MwrError
from mwr_opt.problem import Limits

__all__ = ["InterpolationError", "ServoTrajectory", "interpolate_steps"]


def _calculate(
    otg: Ruckig,
    parameters: InputParameter,
    trajectory: Trajectory,
    target_acceleration: np.ndarray,
    step: int,
    start: float,
) -> None:
    """Ruckig for one step; if the target's acceleration cannot be reached, reach it at rest.

    TOPP-RA's accelerations switch between bounds from one grid point to the
    next; where Ruckig cannot meet one within the jerk limit, the step ends
    with zero acceleration instead (the velocity and position are still met).
    """
    for acceleration in (target_acceleration, np.zeros(6)):
        parameters.target_acceleration = acceleration.tolist()
        try:
            result = otg.calculate(parameters, trajectory)
        except RuckigError:
            continue
        if result in (Result.Working, Result.Finished):
            return
    raise InterpolationError(
        f"Ruckig found no motion for step {step} (t = {start:.6g} s) within the velocity, "
        "acceleration and jerk limits"
    )


def _reachable_accelerations(qd: np.ndarray, qdd: np.ndarray, limits: Limits) -> np.ndarray:
    """Accelerations the jerk limit can bring to zero before a velocity limit is passed.

    A state moving towards its velocity limit v_lim with acceleration a needs
    a²/(2·j) of velocity headroom to stop accelerating. TOPP-RA's piecewise
    constant accelerations can lack it near the limits; there the acceleration
    is reduced to √(2·j·headroom), and Ruckig takes the step a little slower.
    """
    headroom_up = np.maximum(limits.velocity_max - qd, 0.0)
    headroom_down = np.maximum(qd - limits.velocity_min, 0.0)
    cap_up = np.sqrt(2.0 * limits.jerk * headroom_up)
    cap_down = np.sqrt(2.0 * limits.jerk * headroom_down)
    return np.clip(qdd, -cap_down, cap_up)


class InterpolationError(MwrError):
    """Ruckig rejected a step (its result code and the step index are in the message)."""


@dataclass(frozen=True)
class ServoTrajectory:
    """Servo samples: t (S,) [s] every ``period``; q, qd, qdd (S, 6); step (S,) index of the step.

    step_durations: (N−1,) the duration Ruckig gave each step [s];
    compute_time_s: time spent in Ruckig and sampling.
    """

    period: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    step: np.ndarray
    step_durations: np.ndarray
    compute_time_s: float


def interpolate_steps(
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    limits: Limits,
    period: float,
) -> ServoTrajectory:
    """Chain Ruckig motions through the states at ``t`` (N,) and sample them every ``period`` [s].

    The path must start and end at rest (q̇ = q̈ = 0 at both ends), as a
    TOPP-RA retiming does; the end state is held until the next servo tick.
    """
    started = time.perf_counter()
    otg = Ruckig(6)
    trajectory = Trajectory(6)
    parameters = InputParameter(6)
    parameters.max_velocity = limits.velocity_max.tolist()
    parameters.min_velocity = limits.velocity_min.tolist()
    parameters.max_acceleration = limits.acceleration.tolist()
    parameters.max_jerk = limits.jerk.tolist()
    qdd = _reachable_accelerations(qd, qdd, limits)
    durations = np.empty(len(t) - 1)
    capacity = int(np.ceil(t[-1] / period * 1.5)) + 16
    times = np.empty(capacity)
    positions = np.empty((capacity, 6))
    velocities = np.empty((capacity, 6))
    accelerations = np.empty((capacity, 6))
    steps = np.empty(capacity, dtype=np.int64)
    clock = 0.0  # start time of the current step
    count = 0
    parameters.current_position = q[0].tolist()
    parameters.current_velocity = qd[0].tolist()
    parameters.current_acceleration = qdd[0].tolist()
    for k in range(len(t) - 1):
        parameters.target_position = q[k + 1].tolist()
        parameters.target_velocity = qd[k + 1].tolist()
        parameters.minimum_duration = float(t[k + 1] - t[k])
        _calculate(otg, parameters, trajectory, qdd[k + 1], k, t[k])
        qdd[k + 1] = parameters.target_acceleration
        duration = trajectory.duration
        durations[k] = duration
        end = clock + duration
        if count + int(duration / period) + 2 > capacity:
            capacity = 2 * capacity + int(duration / period) + 2
            times, positions, velocities, accelerations, steps = (
                np.resize(a, (capacity, *a.shape[1:]))
                for a in (times, positions, velocities, accelerations, steps)
            )
        while count * period < end - 1e-12:
            position, velocity, acceleration = trajectory.at_time(count * period - clock)
            times[count] = count * period
            positions[count] = position
            velocities[count] = velocity
            accelerations[count] = acceleration
            steps[count] = k
            count += 1
        clock = end
        # chain from where Ruckig actually ended (its targets are met to ~1e-8 only)
        position, velocity, acceleration = trajectory.at_time(duration)
        parameters.current_position = position
        parameters.current_velocity = velocity
        parameters.current_acceleration = acceleration
    # the path ends at rest: hold the end state until the next servo tick
    times[count], positions[count] = count * period, parameters.current_position
    velocities[count], accelerations[count] = parameters.current_velocity, qdd[-1]
    steps[count] = len(t) - 2
    count += 1
    return ServoTrajectory(
        period=period,
        t=times[:count].copy(),
        q=positions[:count].copy(),
        qd=velocities[:count].copy(),
        qdd=accelerations[:count].copy(),
        step=steps[:count].copy(),
        step_durations=durations,
        compute_time_s=time.perf_counter() - started,
    )
