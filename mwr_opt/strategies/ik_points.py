"""The traditional strategy: the seam sampled into points, D-H IK at every point.

Each point's IK (closed form refined on Pinocchio, :func:`mwr_opt.ik.solve_ik`)
is seeded by the previous point's solution. Joint velocities and accelerations
at the points come from finite differences of the IK solutions (second order),
as a point-to-point planner without a velocity model would have them; the
quintic polynomials through (q, q̇, q̈) at the points interpolate between them
(:meth:`mwr_opt.solution.Solution.interpolate`). No screw model is used.
The points and the tool orientation at them come from the seam path; with
``orientation = "seam"`` the orientation is the one along the torch direction
that keeps θ5 (the roll about the torch is free).
"""

from __future__ import annotations

import time

import numpy as np

from mwr_opt.ik import IKStatus, solve_ik
from mwr_opt.kinematics import tool_rotation, torch_angles
from mwr_opt.ops import FLOAT_OPS
from mwr_opt.path import SeamPath
from mwr_opt.problem import Problem
from mwr_opt.solution import Corrections, PlanStatus
from mwr_opt.strategies.common import (
    Violation,
    check_step_count,
    first_violation,
    step_of,
    step_times,
)
from mwr_opt.strategies.results import PlanOptions, StrategyResult, TrackedPath

__all__ = ["plan_by_ik"]

_STATUS_OF_IK = {
    IKStatus.OUT_OF_REACH: PlanStatus.UNREACHABLE,
    IKStatus.POSITION_LIMIT: PlanStatus.POSITION_LIMIT,
    IKStatus.SINGULAR: PlanStatus.SINGULARITY,
    IKStatus.NOT_CONVERGED: PlanStatus.IK_FAILED,
}

_PROGRESS_EVERY = 200


def plan_by_ik(problem: Problem, path: SeamPath, options: PlanOptions) -> StrategyResult:
    """Plan the seam by IK at every step point; see the module docstring."""
    started = time.perf_counter()
    speed = problem.seam.speed
    step = step_of(problem, path, speed)
    check_step_count(problem, path, speed, step)
    duration = path.length / speed
    times = step_times(duration, step)
    arc = speed * times
    points = path.position(arc)
    held = path.rotation(arc) if path.orientation == "hold" else None
    directions = path.direction(arc)
    q = np.empty((len(times), 6))
    assert problem.start_q is not None  # plan() has found the start
    q[0] = problem.start_q
    failure: Violation | None = None
    calls = 0
    for k in range(1, len(times)):
        rotation = held[k] if held is not None else _torch_rotation(directions[k], q[k - 1])
        result = solve_ik(problem.geometry, points[k], rotation, q[k - 1], limits=problem.limits)
        calls += 1
        if not result.found:
            where = f"at t = {times[k]:.6g} s, {path.where(arc[k])} (sample {k})"
            failure = Violation(
                _STATUS_OF_IK[result.status], k, f"IK failed {where}: {result.message}"
            )
            break
        q[k] = result.q
        if k % _PROGRESS_EVERY == 0:
            options.report(times[k] / duration)
    count = len(times) if failure is None else failure.sample
    times, q = times[:count], q[:count]
    qd, qdd = _finite_differences(times, q)
    violation = first_violation(problem.limits, path, speed, times, q, qd)
    if violation is not None:
        failure = violation
        times, q, qd, qdd = (a[: max(1, violation.sample)] for a in (times, q, qd, qdd))
    options.report(times[-1] / duration)
    tracked = TrackedPath(
        t=times,
        q=q,
        qd=qd,
        qdd=qdd,
        ik_used=np.ones(len(times), dtype=bool),
        corrections=Corrections.none(),
        status=PlanStatus.COMPLETE if failure is None else failure.status,
        message="" if failure is None else failure.message,
        loop_time_s=time.perf_counter() - started,
    )
    return StrategyResult(
        samples=tracked,
        arc=speed * times,
        ik_calls=calls,
        phase_times_s={"ik": tracked.loop_time_s},
    )


def _torch_rotation(direction: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """The tool orientation with its torch axis along ``direction`` and θ5 kept.

    The roll about the torch is free with ``orientation = "seam"``: of the
    orientations along ``direction``, the one the arm reaches with θ1 and φ nearest
    the previous sample's and θ5 unchanged (θ1 kept where the torch is vertical).
    """
    phi = previous[2] + previous[3] + previous[4]
    theta1, phi = torch_angles(FLOAT_OPS, direction, previous[1], phi)
    return tool_rotation(np.array([0.0, theta1, phi, 0.0, 0.0, previous[5]]))


def _finite_differences(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q̇ and q̈ at the samples by second-order finite differences (zeros for one sample)."""
    if len(t) < 3:
        if len(t) == 1:
            return np.zeros_like(q), np.zeros_like(q)
        rate = (q[1] - q[0]) / (t[1] - t[0])
        return np.vstack([rate, rate]), np.zeros_like(q)
    qd = np.gradient(q, t, axis=0, edge_order=2)
    return qd, np.gradient(qd, t, axis=0, edge_order=2)
