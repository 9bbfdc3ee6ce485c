"""The ``optimal`` strategy: NLP → hybrid tracking with IK fallback → TOPP-RA → Ruckig.

1. The seam's path: the hybrid step loop at the requested speed, velocity
   limits not yet applied (the path's geometry does not depend on the speed).
2. Eq. 4 along that path (:mod:`mwr_opt.feasibility`): the feasible speed at
   every sample and the limits that bind.
3. The weld NLP (:mod:`mwr_opt.nlp`): velocities per segment with the limits as
   bounds, the redundancy chosen by the objective; ``min_time`` finds the
   fastest constant weld speed. When the requested speed cannot be held,
   :class:`~mwr_opt.feasibility.InfeasibleError` names the limit and the place.
4. Hybrid tracking at the NLP's speed, following its redundancy choice, with
   the IK correction as the fallback.
5. TOPP-RA: the time-optimal motion from rest to rest with the weld speed as a
   cap on the TCP speed (constant-speed weld, optimal ramps).
6. Ruckig: the path interpolated at the servo period under velocity,
   acceleration and jerk limits, in pieces with their own bounds
   (:mod:`mwr_opt.interpolate`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np
from scipy.interpolate import PchipInterpolator

from mwr_opt.feasibility import (
    InfeasibleError,
    SpeedProfile,
    require_speed,
    speed_profile,
    velocity_use,
)
from mwr_opt.ik import ARRAY_OPS, arm_position_ik
from mwr_opt.interpolate import interpolate_path
from mwr_opt.nlp import NLPError, NLPResult, solve_weld_nlp
from mwr_opt.problem import Problem
from mwr_opt.retime import require_rest, retime
from mwr_opt.solution import PHASES, Solution, build_solution
from mwr_opt.strategies.common import SeamReference
from mwr_opt.strategies.stepping import plan_by_steps

__all__ = ["plan_optimal"]

TRACKING_HEADROOM = 1e-4
"""Relative speed reserve of a ``min_time`` weld below the tracker's own limit."""

RETIME_KNOTS = 11
"""Fewest knots handed to TOPP-RA (a step longer than the seam leaves two)."""

REDUNDANCY_RADIANS = 1e-9
"""An NLP segment turning θ1 by more than this [rad] uses the vertical torch's redundancy."""


def plan_optimal(
    problem: Problem,
    progress: Callable[[float], None] | None = None,
    objective: str | None = None,
) -> Solution:
    """Plan the seam with the full pipeline; see the module docstring.

    Raises:
        InfeasibleError: the limits cannot hold the requested speed (``track``).
        NLPError: IPOPT failed for another reason.
        RetimeError, InterpolationError: a velocity box excludes 0 (no start from rest), or
            TOPP-RA or Ruckig failed.
    """
    objective = problem.planner.objective if objective is None else objective
    started = time.perf_counter()
    times: dict[str, float] = {}

    def lap(name: str, since: float) -> float:
        now = time.perf_counter()
        times[name] = now - since
        return now

    require_rest(problem.limits)  # before the NLP: the weld starts and ends at rest
    speed = problem.seam.speed
    reference = plan_by_steps(problem, correct=True, check_velocity=False)
    clock = lap("reference", started)
    if not reference.complete:
        # the valid part: the same loop with the velocity limits checked as well
        checked = plan_by_steps(problem, correct=True)
        metadata = {**checked.metadata, "strategy": "optimal"}
        return dataclasses.replace(checked, strategy="optimal", metadata=metadata)
    arc = speed * reference.t
    profile = speed_profile(
        arc,
        reference.t,
        reference.qd / speed,
        problem.limits.velocity_min,
        problem.limits.velocity_max,
    )
    fallback = None
    try:
        nlp = solve_weld_nlp(problem, arc, reference.q, objective)
    except NLPError:
        if objective != "track":
            raise
        # a speed inside the limits but not inside the NLP's VELOCITY_HEADROOM is feasible:
        # weld it along the min_time NLP's path (the tracking checks the full limits)
        fallback = _diagnose(problem, arc, reference.q, profile)
        if fallback is None:
            raise
        nlp = fallback
    clock = lap("nlp", clock)
    if progress is not None:
        progress(0.3)

    weld_speed = speed if fallback is not None else _trackable_speed(problem, nlp)
    weld = _at_speed(problem, weld_speed)
    theta1_rate = _theta1_rate(weld, nlp)
    tracked = plan_by_steps(weld, correct=True, theta1_rate=theta1_rate)
    if not tracked.complete and theta1_rate is not None and profile.fastest >= weld_speed:
        # the NLP's use of the J1/J5 redundancy could not be tracked to the end (it can
        # turn θ1 into a corner of the workspace on long seams): keep θ1, the paper's rule
        fixed = plan_by_steps(weld, correct=True)
        if fixed.complete or len(fixed.t) > len(tracked.t):
            tracked, theta1_rate = fixed, None
    clock = lap("tracking", clock)
    if not tracked.complete:  # keep the valid part, and what the NLP found
        partial = {
            "objective": objective,
            "weld_speed_m_s": weld_speed,
            "nlp_status": nlp.status,
            "min_speed_margin": nlp.min_margin,
            "binding": nlp.binding_summary,
        }
        metadata = {**tracked.metadata, "strategy": "optimal", "pipeline": partial}
        return dataclasses.replace(tracked, strategy="optimal", metadata=metadata)
    if progress is not None:
        progress(0.6)

    tracked_arc, tracked_q, index = _enough_knots(weld_speed * tracked.t, tracked.q)
    path = _onto_seam(problem, tracked_arc, tracked_q)
    retimed = retime(tracked_arc, path, problem.limits, weld_speed)
    clock = lap("retime", clock)
    servo = interpolate_path(retimed, problem.limits, problem.planner.servo_period, weld_speed)
    clock = lap("interpolation", clock)
    if progress is not None:
        progress(1.0)

    seam = SeamReference.of(problem)
    corrections = None
    if len(tracked.correction_sample):
        corrections = {
            "sample": index[tracked.correction_sample],
            "error_before": tracked.correction_error_before,
            "jump": tracked.correction_jump,
            "q_jump": tracked.correction_q_jump,
        }
    extra = {
        "servo_t": servo.t,
        "servo_q": servo.q,
        "servo_qd": servo.qd,
        "servo_qdd": servo.qdd,
        "step_arc": nlp.arc,
        "step_margin": nlp.margin,
        "step_binding": nlp.binding.astype(np.int64),
        "step_binding_max": nlp.binding_side == "max",
    }
    metadata = {
        "pipeline": {
            "objective": objective,
            "weld_speed_m_s": weld_speed,
            "nlp_speed_m_s": nlp.speed,
            "requested_speed_m_s": speed,
            "nlp_status": nlp.status,
            "nlp_iterations": nlp.iterations,
            "theta1_redundancy": theta1_rate is not None,
            "nlp_segments": len(nlp.qd),
            "nlp_duration_s": float(problem.seam.length / nlp.speed),
            "weld_duration_s": float(problem.seam.length / weld_speed),
            "retimed_duration_s": retimed.duration,
            "servo_duration_s": float(servo.t[-1]),
            "servo_samples": len(servo.t),
            "min_speed_margin": nlp.min_margin,
            "binding": nlp.binding_summary,
            "eq4_fastest_speed_m_s": profile.fastest,
            # only when used: the track NLP failed inside its headroom (see _diagnose)
            **({"nlp_fallback": "min_time"} if fallback is not None else {}),
        }
    }
    solution = build_solution(
        problem,
        "optimal",
        tracked.status,
        tracked.message,
        retimed.t,
        retimed.q,
        retimed.qd,
        retimed.qdd,
        np.full(len(retimed.t), PHASES.index("seam")),
        np.isin(np.arange(len(retimed.t)), index[tracked.ik_used]),
        seam.start + np.multiply.outer(tracked_arc, problem.seam.direction),
        corrections,
        compute_time_s=0.0,
        phase_times_s={},
        ik_calls=tracked.stats.ik_calls,
        extra=extra,
        metadata=metadata,
    )
    lap("evaluation", clock)
    stats = dataclasses.replace(
        solution.stats, compute_time_s=time.perf_counter() - started, phase_times_s=times
    )
    return dataclasses.replace(solution, stats=stats)


def _enough_knots(arc: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(arc, q, index): at least ``RETIME_KNOTS`` knots, the tracked ones at ``index``.

    A step longer than the seam leaves two knots, both at rest after TOPP-RA:
    the weld would take no time (0/0). Knots are added evenly between them,
    q interpolated linearly; :func:`_onto_seam` puts them on the seam.
    """
    if len(arc) >= RETIME_KNOTS:
        return arc, q, np.arange(len(arc))
    dense = np.union1d(arc, np.linspace(arc[0], arc[-1], RETIME_KNOTS))
    dense_q = np.column_stack([np.interp(dense, arc, q[:, i]) for i in range(6)])
    return dense, dense_q, np.searchsorted(dense, arc)


def _onto_seam(problem: Problem, arc: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The tracked knots moved exactly onto the seam by the closed-form IK, all at once.

    The hybrid's knots lie within the error threshold, and each IK correction
    leaves a kink: a spline through them would demand accelerations q''·σ̇²
    far beyond the limits at a fast weld. With θ1, φ and θ5 kept (the NLP's
    redundancy choice, the torch orientation) and the elbow of each knot, the
    same closed form as the correction puts every knot on the seam.
    """
    points = SeamReference.of(problem).start + np.multiply.outer(arc, problem.seam.direction)
    phi = q[:, 2] + q[:, 3] + q[:, 4]
    exact = arm_position_ik(
        ARRAY_OPS, problem.robot, q[:, 1], phi, q[:, 5], points.T, np.sign(q[:, 3])
    )
    return np.column_stack(exact)


def _diagnose(
    problem: Problem, arc: np.ndarray, q: np.ndarray, profile: SpeedProfile
) -> NLPResult | None:
    """Raise :class:`InfeasibleError` if the requested speed is beyond what the limits allow.

    The fastest feasible weld comes from the ``min_time`` NLP, which may use
    the vertical torch's redundancy and beat the θ1-fixed Eq. 4 bound; the
    Eq. 4 profile along the seam is the fallback when that NLP fails too.
    The NLP keeps ``VELOCITY_HEADROOM`` of each velocity box free; the speed
    the full limits allow on its path is its speed times (1 + its margin).
    Returns the ``min_time`` result when the requested speed is feasible
    (within the full limits), None when that NLP failed and Eq. 4 allows the speed.
    """
    speed = problem.seam.speed
    try:
        fastest = solve_weld_nlp(problem, arc, q, "min_time")
    except NLPError:
        require_speed(profile, speed)
        return None
    k = int(np.argmin(fastest.margin))
    fastest_full = fastest.speed * (1 + float(fastest.margin[k]))
    if fastest_full >= speed * (1 - 1e-9):
        return fastest  # the speed is feasible: the track NLP failed for another reason
    joint, side = int(fastest.binding[k]), str(fastest.binding_side[k])
    limits = problem.limits
    limit = limits.velocity_max[joint] if side == "max" else limits.velocity_min[joint]
    where = float(fastest.arc[k])
    raise InfeasibleError(
        joint=joint,
        side=side,
        limit=float(limit),
        s=where,
        t=where / speed,
        fastest=fastest_full,
        requested=speed,
        fastest_overall=fastest_full,
    )


def _trackable_speed(problem: Problem, nlp: NLPResult) -> float:
    """The NLP's speed, lowered where the tracker's instantaneous rates would pass a limit.

    The NLP bounds each segment's mean rates; the step loop uses the screw
    model's instantaneous ones, a little larger on a curved joint path. Rates
    scale with the speed on a fixed path, so one trial run gives the factor.
    """
    if nlp.objective != "min_time":
        return nlp.speed
    limits = problem.limits
    speed = nlp.speed
    for _ in range(_SPEED_TRIALS):
        trial_problem = _at_speed(problem, speed)
        trial = plan_by_steps(
            trial_problem,
            correct=True,
            check_velocity=False,
            theta1_rate=_theta1_rate(trial_problem, nlp),
        )
        use = velocity_use(trial.qd, limits.velocity_min, limits.velocity_max)
        excess = float(np.max(np.where(np.isfinite(use), use, 0.0)))
        if excess <= 1.0:
            return speed
        # near a singular end of the path the rates are not quite linear in the speed
        # (the IK corrections fall elsewhere): try again at the lowered speed
        speed /= excess * (1 + TRACKING_HEADROOM)
    return speed


_SPEED_TRIALS = 4


def _at_speed(problem: Problem, speed: float) -> Problem:
    """The same seam welded at ``speed`` [m/s] (same length, same step length along the seam)."""
    seam = problem.seam
    ratio = seam.speed / speed
    return dataclasses.replace(
        problem,
        seam=dataclasses.replace(
            seam, velocity=seam.direction * speed, duration=seam.length / speed
        ),
        planner=dataclasses.replace(problem.planner, step=problem.planner.step * ratio),
    )


def _theta1_rate(weld: Problem, nlp: NLPResult) -> Callable[[np.ndarray, float], np.ndarray] | None:
    """The NLP's θ1 profile as a rate for the step loop, or None where θ1 stays fixed.

    Only a vertical torch leaves this redundancy (J1 and J5 counter-rotating,
    the vehicle and the arm making up the rest of the TCP velocity, see
    :func:`mwr_opt.screw.linear_rates_expr`). θ1(σ) is the shape-preserving
    C¹ cubic (PCHIP) through the NLP's knots, the rate its slope times the
    weld speed: θ1 passes through the knots, moves monotonically between them
    where they are monotone, and its rate has no kink at a knot. (The
    per-segment secant Δθ1/Δσ had one at every knot, whose curvature terms
    made the servo weld of long_seam_y at min_time 1.31× TOPP-RA's.)
    """
    if np.abs(np.diff(nlp.q[:, 1])).max(initial=0.0) <= REDUNDANCY_RADIANS:
        return None  # θ1 does not turn: the screw model's rates as they are
    theta1 = PchipInterpolator(nlp.arc, nlp.q[:, 1])  # [rad] over σ [m]
    slope = theta1.derivative()
    speed, first, last = weld.seam.speed, nlp.arc[0], nlp.arc[-1]

    def rate(t: np.ndarray, h: float) -> np.ndarray:
        start = np.clip(speed * np.asarray(t), first, last)
        if h <= 0:
            return speed * slope(start)
        # the step's mean rate: θ1 then lands on the curve at every step's end
        return (theta1(np.clip(start + speed * h, first, last)) - theta1(start)) / h

    return rate
