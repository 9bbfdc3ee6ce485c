"""The ``optimal`` strategy: NLP → hybrid tracking with IK fallback → TOPP-RA → Ruckig.

1. The reference path (:mod:`mwr_opt.strategies.reference`): the hybrid step
   loop at the requested speed, velocity limits not yet applied (the path's
   geometry does not depend on the speed), and Eq. 4 along it
   (:mod:`mwr_opt.feasibility`): the feasible speed at every sample and the
   limits that bind.
2. The weld NLP (:mod:`mwr_opt.nlp`): velocities per segment with the limits as
   bounds, the redundancy chosen by the objective; ``min_time`` finds the
   fastest constant weld speed. When the requested speed cannot be held,
   :class:`~mwr_opt.feasibility.InfeasibleError` names the limit and the place.
3. Hybrid tracking at the NLP's speed, following its redundancy choice, with
   the IK correction as the fallback.
4. TOPP-RA: the time-optimal motion from rest to rest with the weld speed as a
   cap on the TCP speed (constant-speed weld, optimal ramps).
5. Ruckig: the path interpolated at the servo period under velocity,
   acceleration and jerk limits, in pieces with their own bounds
   (:mod:`mwr_opt.interpolate`).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from scipy.interpolate import PchipInterpolator

from mwr_opt.feasibility import (
    InfeasibleError,
    SpeedProfile,
    first_minimum,
    require_speed,
    velocity_use,
)
from mwr_opt.interpolate import MAX_SERVO_SAMPLES, interpolate_path, rest_to_rest_duration
from mwr_opt.kinematics import arm_position_ik, torch_angles
from mwr_opt.nlp import NLPError, NLPResult, solve_weld_nlp
from mwr_opt.ops import ARRAY_OPS
from mwr_opt.path import AngleProfile, SeamPath
from mwr_opt.problem import Problem
from mwr_opt.retime import require_rest, retime
from mwr_opt.solution import AlongSeam, RetimedSummary, WeldSummary, servo_samples
from mwr_opt.strategies.common import step_of, too_much_work
from mwr_opt.strategies.reference import Reference, reference_path
from mwr_opt.strategies.results import PlanOptions, StrategyResult, TrackedPath
from mwr_opt.strategies.stepping import Theta1Rate, track_steps

__all__ = ["plan_optimal"]

TRACKING_HEADROOM = 1e-4
"""Relative speed reserve of a ``min_time`` weld below the tracker's own limit."""

RETIME_KNOTS = 11
"""Fewest knots handed to TOPP-RA (a step longer than the seam leaves two)."""

REDUNDANCY_RADIANS = 1e-9
"""An NLP segment turning θ1 by more than this [rad] uses the vertical torch's redundancy."""

_SPEED_TRIALS = 4

T = TypeVar("T")


class _Clock:
    """Compute time by stage [s]: ``clock.run("nlp", f, ...)`` times one stage."""

    def __init__(self) -> None:
        self.times: dict[str, float] = {}

    def run(self, stage: str, function: Callable[..., T], *args: Any, **keywords: Any) -> T:
        started = time.perf_counter()
        try:
            return function(*args, **keywords)
        finally:
            self.times[stage] = self.times.get(stage, 0.0) + time.perf_counter() - started


@dataclass(frozen=True)
class _WeldNLP:
    """The NLP's answer and whether it is the min_time fallback of a failed track NLP."""

    result: NLPResult
    fallback: bool


@dataclass(frozen=True)
class _Tracking:
    """The tracked weld: its samples, the speed [m/s] and whether θ1 follows the NLP."""

    tracked: TrackedPath
    speed: float
    theta1_redundancy: bool


def plan_optimal(problem: Problem, path: SeamPath, options: PlanOptions) -> StrategyResult:
    """Plan the seam with the full pipeline; see the module docstring.

    Raises:
        InfeasibleError: the limits cannot hold the requested speed (``track``).
        NLPError: IPOPT failed for another reason.
        RetimeError, InterpolationError: a velocity box excludes 0 (no start from rest), or
            TOPP-RA or Ruckig failed.
    """
    objective = options.objective or problem.planner.objective
    speed, limits = problem.seam.speed, problem.limits
    clock = _Clock()
    require_rest(limits)  # before the NLP: the weld starts and ends at rest
    reference = clock.run("reference", reference_path, problem, path, speed)
    if reference.profile is None:  # the valid part, velocity limits checked as well
        checked = clock.run(
            "stepping",
            track_steps,
            problem,
            path,
            speed,
            step_of(problem, path, speed),
            correct=True,
        )
        return StrategyResult(checked, speed * checked.t, checked.ik_calls, clock.times)
    _check_servo_samples(
        problem, reference, reference.profile, speed if objective == "track" else None
    )
    nlp = clock.run("nlp", _weld_nlp, problem, path, speed, reference, objective)
    options.report(0.3)
    path = _followed(path, nlp.result)
    tracking = clock.run("tracking", _track, problem, path, nlp, reference.profile)
    weld = WeldSummary(
        objective=objective,
        requested_speed_m_s=speed,
        speed_m_s=tracking.speed,
        eq4_fastest_speed_m_s=reference.profile.fastest,
        theta1_redundancy=tracking.theta1_redundancy,
    )
    fallback = "min_time" if nlp.fallback else ""
    parts: dict[str, Any] = {"weld": weld, "nlp": nlp.result.summary(fallback)}
    tracked = tracking.tracked
    if not tracked.complete:  # the valid part, and what the NLP found
        return StrategyResult(
            tracked, tracking.speed * tracked.t, tracked.ik_calls, clock.times, parts, path
        )
    options.report(0.6)
    arc, q, index = _enough_knots(tracking.speed * tracked.t, tracked.q)
    knots = _onto_seam(problem, path, arc, q)
    retimed = clock.run("retime", retime, arc, knots, limits, tracking.speed)
    servo = clock.run(
        "interpolation",
        interpolate_path,
        retimed,
        limits,
        problem.planner.servo_period,
        tracking.speed,
        observer=functools.partial(AlongSeam, problem.geometry, path),
    )
    options.report(1.0)
    parts["retimed"] = RetimedSummary(retimed.duration)
    parts["servo"] = clock.run(
        "servo_evaluation",
        servo_samples,
        problem.geometry,
        path,
        servo.motion,
        servo.qd_max_abs,
        servo.peak_path_speed,
        servo.observed,
    )
    samples = TrackedPath(
        t=retimed.t,
        q=retimed.q,
        qd=retimed.qd,
        qdd=retimed.qdd,
        ik_used=np.isin(np.arange(len(retimed.t)), index[tracked.ik_used]),
        corrections=tracked.corrections.at(index[tracked.corrections.sample]),
        status=tracked.status,
        message=tracked.message,
    )
    return StrategyResult(samples, arc, tracked.ik_calls, clock.times, parts, path, servo)


def _followed(path: SeamPath, nlp: NLPResult) -> SeamPath:
    """The path the weld follows: with the torch angles the NLP chose, where it chose them."""
    if nlp.angles is None:
        return path
    return path.with_angles(AngleProfile(nlp.arc, nlp.angles[0], nlp.angles[1]))


def _check_servo_samples(
    problem: Problem, reference: Reference, profile: SpeedProfile, speed: float | None
) -> None:
    """Refuse a plan whose servo trajectory would exceed MAX_SERVO_SAMPLES, before the NLP.

    See :func:`_servo_sample_estimate`; the interpolation's own bound
    (:data:`~mwr_opt.interpolate.MAX_SERVO_SAMPLES` on Ruckig's duration, before
    sampling) catches what the estimate misses.
    """
    samples = _servo_sample_estimate(problem, reference, profile, speed)
    if samples > MAX_SERVO_SAMPLES:
        raise too_much_work(
            problem, "planner.servo_period", samples, MAX_SERVO_SAMPLES, "servo samples"
        )


def _servo_sample_estimate(
    problem: Problem, reference: Reference, profile: SpeedProfile, speed: float | None
) -> float:
    """The servo samples the weld along the reference path would take, estimated.

    The weld at ``speed`` [m/s] (None: the fastest Eq. 4 allows along the reference,
    the min_time estimate) as one jerk-limited motion from rest to rest
    (:func:`~mwr_opt.interpolate.rest_to_rest_duration`) under the path's acceleration
    and jerk bounds (the joint limits over the largest |q'(σ)| of the reference path),
    over the servo period. Ruckig's pieces, under a share of those bounds, take a
    little longer (measured on the bundled problems and on paper_line with tiny
    accelerations or jerks, track and min_time: 0.005 to 5.4 % more samples).
    """
    fastest = profile.fastest
    weld = min(speed, fastest) if speed is not None else fastest
    rates = np.abs(reference.tracked.qd) / problem.seam.speed  # q'(σ) along the path
    largest = np.maximum(rates.max(axis=0), 1e-300)
    limits = problem.limits
    acceleration = float((limits.acceleration / largest).min())
    jerk = float((limits.jerk / largest).min())
    length = float(reference.arc[-1] - reference.arc[0])
    duration = rest_to_rest_duration(length, weld, acceleration, jerk)
    return duration / problem.planner.servo_period


def _weld_nlp(
    problem: Problem, path: SeamPath, speed: float, reference: Reference, objective: str
) -> _WeldNLP:
    """The weld NLP from the reference path; a ``track`` NLP that fails is diagnosed."""
    arc, q = reference.arc, reference.tracked.q
    try:
        return _WeldNLP(solve_weld_nlp(problem, path, speed, arc, q, objective), False)
    except NLPError:
        if objective != "track" or reference.profile is None:
            raise
        # a speed inside the limits but not inside the NLP's VELOCITY_HEADROOM is feasible:
        # weld it along the min_time NLP's path (the tracking checks the full limits)
        fallback = _diagnose(problem, path, speed, arc, q, reference.profile)
        if fallback is None:
            raise
        return _WeldNLP(fallback, True)


def _track(problem: Problem, path: SeamPath, nlp: _WeldNLP, profile: SpeedProfile) -> _Tracking:
    """The hybrid loop at the weld speed, following the NLP's θ1 where it turns θ1."""
    requested = problem.seam.speed
    weld_speed = requested if nlp.fallback else _trackable_speed(problem, path, nlp.result)
    step = step_of(problem, path, weld_speed)
    theta1_rate = _theta1_rate(weld_speed, nlp.result)
    tracked = track_steps(problem, path, weld_speed, step, correct=True, theta1_rate=theta1_rate)
    if not tracked.complete and theta1_rate is not None and profile.fastest >= weld_speed:
        # the NLP's use of the J1/J5 redundancy could not be tracked to the end (it can
        # turn θ1 into a corner of the workspace on long seams): keep θ1, the paper's rule
        fixed = track_steps(problem, path, weld_speed, step, correct=True)
        if fixed.complete or len(fixed.t) > len(tracked.t):
            tracked, theta1_rate = fixed, None
    return _Tracking(tracked, weld_speed, theta1_rate is not None)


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


def _onto_seam(problem: Problem, path: SeamPath, arc: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The tracked knots moved exactly onto the seam by the closed-form IK, all at once.

    The hybrid's knots lie within the error threshold, and each IK correction
    leaves a kink: a spline through them would demand accelerations q''·σ̇²
    far beyond the limits at a fast weld. With θ5 and the elbow of each knot,
    and θ1 and φ kept (orientation "hold": the NLP's redundancy choice, the torch
    orientation) or turned onto the torch direction d(σ) (orientation "seam",
    :func:`mwr_opt.kinematics.torch_angles`), the same closed form as the
    correction puts every knot on the seam.
    """
    points = path.position(arc)
    theta1, phi = q[:, 1], q[:, 2] + q[:, 3] + q[:, 4]
    if path.orientation == "seam":
        theta1, phi = torch_angles(ARRAY_OPS, path.direction(arc).T, theta1, phi)
    exact = arm_position_ik(
        ARRAY_OPS, problem.geometry, theta1, phi, q[:, 5], points.T, np.sign(q[:, 3])
    )
    return np.column_stack(exact)


def _diagnose(
    problem: Problem,
    path: SeamPath,
    speed: float,
    arc: np.ndarray,
    q: np.ndarray,
    profile: SpeedProfile,
) -> NLPResult | None:
    """Raise :class:`InfeasibleError` if the requested ``speed`` is beyond what the limits allow.

    The fastest feasible weld comes from the ``min_time`` NLP, which may use
    the vertical torch's redundancy and beat the θ1-fixed Eq. 4 bound; the
    Eq. 4 profile along the seam is the fallback when that NLP fails too.
    The NLP keeps ``VELOCITY_HEADROOM`` of each velocity box free; the speed
    the full limits allow on its path is its speed times (1 + its margin).
    Returns the ``min_time`` result when the requested speed is feasible
    (within the full limits), None when that NLP failed and Eq. 4 allows the speed.
    """
    try:
        fastest = solve_weld_nlp(problem, path, speed, arc, q, "min_time")
    except NLPError:
        require_speed(profile, speed, path.where)
        return None
    k = first_minimum(fastest.margin)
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
        place=path.where(where),
    )


def _trackable_speed(problem: Problem, path: SeamPath, nlp: NLPResult) -> float:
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
        trial = track_steps(
            problem,
            path,
            speed,
            step_of(problem, path, speed),
            correct=True,
            check_velocity=False,
            theta1_rate=_theta1_rate(speed, nlp),
        )
        use = velocity_use(trial.qd, limits.velocity_min, limits.velocity_max)
        excess = float(np.max(np.where(np.isfinite(use), use, 0.0)))
        if excess <= 1.0:
            return speed
        # near a singular end of the path the rates are not quite linear in the speed
        # (the IK corrections fall elsewhere): try again at the lowered speed
        speed /= excess * (1 + TRACKING_HEADROOM)
    return speed


def _theta1_rate(speed: float, nlp: NLPResult) -> Theta1Rate | None:
    """The NLP's θ1 profile as a rate for the step loop at ``speed`` [m/s], or None.

    Only a vertical torch leaves this redundancy (J1 and J5 counter-rotating,
    the vehicle and the arm making up the rest of the TCP velocity, see
    :func:`mwr_opt.screw.linear_rates_expr`); None where θ1 stays fixed.
    θ1(σ) is the shape-preserving C¹ cubic (PCHIP) through the NLP's knots,
    the rate its slope times the weld speed: θ1 passes through the knots,
    moves monotonically between them where they are monotone, and its rate has
    no kink at a knot. (The per-segment secant Δθ1/Δσ had one at every knot,
    whose curvature terms made the servo weld of long_seam_y at min_time 1.31×
    TOPP-RA's.)
    """
    turns = np.abs(np.diff(nlp.q[:, 1])).max(initial=0.0) > REDUNDANCY_RADIANS
    if not (nlp.theta1_free and turns):
        return None  # θ1 follows the torch or does not turn: the screw model's rates as they are
    theta1 = PchipInterpolator(nlp.arc, nlp.q[:, 1])  # [rad] over σ [m]
    slope = theta1.derivative()
    first, last = nlp.arc[0], nlp.arc[-1]

    def rate(t: np.ndarray, h: float) -> np.ndarray:
        start = np.clip(speed * np.asarray(t), first, last)
        if h <= 0:
            return speed * slope(start)
        # the step's mean rate: θ1 then lands on the curve at every step's end
        return (theta1(np.clip(start + speed * h, first, last)) - theta1(start)) / h

    return rate
