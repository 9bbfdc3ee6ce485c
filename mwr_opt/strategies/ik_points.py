"""The traditional strategy: the seam sampled into points, D-H IK at every point.

Each point's IK (closed form refined on Pinocchio, :func:`mwr_opt.ik.solve_ik`)
is seeded by the previous point's solution. Joint velocities and accelerations
at the points come from finite differences of the IK solutions (second order),
as a point-to-point planner without a velocity model would have them; the
quintic polynomials through (q, q̇, q̈) at the points interpolate between them
(:meth:`mwr_opt.solution.Solution.interpolate`). No screw model is used.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from mwr_opt.ik import IKStatus, solve_ik
from mwr_opt.problem import Problem
from mwr_opt.solution import PHASES, PlanStatus, Solution, build_solution
from mwr_opt.strategies.common import SeamReference, Violation, first_violation, step_times

__all__ = ["plan_by_ik"]

_STATUS_OF_IK = {
    IKStatus.OUT_OF_REACH: PlanStatus.UNREACHABLE,
    IKStatus.POSITION_LIMIT: PlanStatus.POSITION_LIMIT,
    IKStatus.SINGULAR: PlanStatus.SINGULARITY,
    IKStatus.NOT_CONVERGED: PlanStatus.IK_FAILED,
}

_PROGRESS_EVERY = 200


def plan_by_ik(problem: Problem, progress: Callable[[float], None] | None = None) -> Solution:
    """Plan the seam by IK at every step point; see the module docstring."""
    started = time.perf_counter()
    seam = SeamReference.of(problem)
    times = step_times(seam.duration, problem.planner.step)
    points = seam.point(times)
    q = np.empty((len(times), 6))
    q[0] = problem.start_q
    failure: Violation | None = None
    calls = 0
    for k in range(1, len(times)):
        result = solve_ik(problem.robot, points[k], seam.rotation, q[k - 1], limits=problem.limits)
        calls += 1
        if not result.found:
            where = (
                f"at t = {times[k]:.6g} s, s = {problem.seam.speed * times[k]:.6g} m (sample {k})"
            )
            failure = Violation(
                _STATUS_OF_IK[result.status], k, f"IK failed {where}: {result.message}"
            )
            break
        q[k] = result.q
        if progress is not None and k % _PROGRESS_EVERY == 0:
            progress(times[k] / seam.duration)
    ik_time = time.perf_counter() - started
    count = len(times) if failure is None else failure.sample
    times, q = times[:count], q[:count]
    qd, qdd = _finite_differences(times, q)
    violation = first_violation(problem, times, q, qd)
    if violation is not None:
        failure = violation
        times, q, qd, qdd = (a[: max(1, violation.sample)] for a in (times, q, qd, qdd))
    if progress is not None:
        progress(times[-1] / seam.duration)
    return build_solution(
        problem,
        "ik",
        PlanStatus.COMPLETE if failure is None else failure.status,
        "" if failure is None else failure.message,
        times,
        q,
        qd,
        qdd,
        np.full(len(times), PHASES.index("seam")),
        np.ones(len(times), dtype=bool),
        seam.point(times),
        None,
        compute_time_s=time.perf_counter() - started,
        phase_times_s={"ik": ik_time, "evaluation": time.perf_counter() - started - ik_time},
        ik_calls=calls,
    )


def _finite_differences(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q̇ and q̈ at the samples by second-order finite differences (zeros for one sample)."""
    if len(t) < 3:
        if len(t) == 1:
            return np.zeros_like(q), np.zeros_like(q)
        rate = (q[1] - q[0]) / (t[1] - t[0])
        return np.vstack([rate, rate]), np.zeros_like(q)
    qd = np.gradient(q, t, axis=0, edge_order=2)
    return qd, np.gradient(qd, t, axis=0, edge_order=2)
