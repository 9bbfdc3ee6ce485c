"""What a plan did, as people and programs read it: the report of ``mwr-opt plan``.

:func:`plan_summary` reduces a :class:`~mwr_opt.solution.Solution` to its
headline: what the robot would execute. For ``optimal`` that is the servo
trajectory (its speed along the seam, its duration, its distance from the
seam); the NLP's speed and TOPP-RA's retimed duration are intermediate stages
and are labelled so. For the paper's strategies the samples themselves are the
motion. The text report (:func:`report_lines`), ``mwr-opt plan --json`` and the
sweep rows all read this one summary; quantities are written by
:mod:`mwr_opt.text`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from mwr_opt import text
from mwr_opt.solution import PHASES, JobSummary, Solution, StartSummary

__all__ = ["Intermediate", "PlanSummary", "plan_summary", "report_lines", "start_text"]


@dataclass(frozen=True)
class Intermediate:
    """The optimal pipeline's stages before the executed trajectory (not what the robot does).

    objective: "track" or "min_time"; requested_speed_m_s: the problem's speed;
    nlp_speed_m_s: the NLP's constant speed (no ramps) and nlp_duration_s its
    duration; tracked_speed_m_s: the speed the tracking and TOPP-RA cap use;
    eq4_fastest_speed_m_s: the fastest constant speed by Eq. 4 along the
    reference (θ1 fixed); speed_headroom: how many times the NLP's speed the
    limits allow where they bind first (1 + its smallest margin), binding: that
    limit and where; nlp_status, nlp_iterations, nlp_segments; retimed_duration_s:
    TOPP-RA's time-optimal duration (acceleration jumps allowed); theta1_redundancy.
    """

    objective: str
    requested_speed_m_s: float
    nlp_speed_m_s: float
    nlp_duration_s: float
    tracked_speed_m_s: float
    eq4_fastest_speed_m_s: float
    speed_headroom: float
    binding: str
    nlp_status: str
    nlp_iterations: int
    nlp_segments: int
    retimed_duration_s: float | None
    theta1_redundancy: bool


@dataclass(frozen=True)
class PlanSummary:
    """The headline of a plan: what the executed trajectory does (SI units).

    executed: "servo" (the optimal pipeline's servo samples) or "samples" (the
    paper strategies' samples); weld_speed_m_s: the fastest speed along the seam
    of the executed trajectory; duration_s and samples: its duration and sample
    count; sample_period_s: its sample period; max_position_error_m,
    max_orientation_error_rad: its largest distance from the seam and angle from
    the seam's tool orientation; ik_calls, corrections, max_correction_jump_m:
    the IK of the step loop (for optimal: of its tracking stage, whose knots are
    then put on the seam exactly); intermediate: the optimal stages (None
    otherwise); start: how the IK found the start (None when the problem gives it);
    job: a weld job's seams and phases (None for one seam's weld).
    """

    problem: str
    strategy: str
    status: str
    message: str
    executed: str
    weld_speed_m_s: float
    duration_s: float
    samples: int
    sample_period_s: float | None
    max_position_error_m: float
    max_orientation_error_rad: float
    ik_calls: int
    corrections: int
    max_correction_jump_m: float
    compute_time_s: float
    phase_times_s: dict[str, float]
    intermediate: Intermediate | None
    start: StartSummary | None = None
    job: JobSummary | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready data (``null`` where a number is unknown)."""
        data = asdict(self)
        return _finite(data)


def _finite(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, np.ndarray):
        return _finite(value.tolist())
    if isinstance(value, list):
        return [_finite(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def plan_summary(
    solution: Solution, seam_speed: float, where: Callable[[float], str] | None = None
) -> PlanSummary:
    """The headline of ``solution``; seam_speed: the problem's weld speed [m/s] (the speed
    the paper strategies' samples move at); where: a place along the seam in words from
    s [m] (the seam path's ``where``: the segment of a polyline, say)."""
    s = solution.stats
    common: dict[str, Any] = {
        "start": solution.start,
        "job": solution.job,
        "problem": solution.problem_name,
        "strategy": solution.strategy,
        "status": solution.status.value,
        "message": solution.message,
        "ik_calls": s.ik_calls,
        "corrections": len(solution.ik_corrections),
        "max_correction_jump_m": s.max_correction_jump_m,
        "compute_time_s": s.compute_time_s,
        "phase_times_s": dict(s.phase_times_s),
    }
    servo, weld, nlp = solution.servo, solution.weld, solution.nlp
    intermediate = None
    if weld is not None and nlp is not None:
        intermediate = Intermediate(
            objective=weld.objective,
            requested_speed_m_s=weld.requested_speed_m_s,
            nlp_speed_m_s=nlp.speed_m_s,
            nlp_duration_s=nlp.duration_s,
            tracked_speed_m_s=weld.speed_m_s,
            eq4_fastest_speed_m_s=weld.eq4_fastest_speed_m_s,
            speed_headroom=1.0 + nlp.min_margin,
            binding=nlp.binding_text if where is None else _binding(nlp, where),
            nlp_status=nlp.status,
            nlp_iterations=nlp.iterations,
            nlp_segments=nlp.segments,
            retimed_duration_s=solution.retimed.duration_s if solution.retimed else None,
            theta1_redundancy=weld.theta1_redundancy,
        )
    if servo is not None and servo.peak_speed_m_s is not None:
        period = None if servo.omitted else servo.period
        return PlanSummary(
            **common,
            executed="servo",
            weld_speed_m_s=servo.peak_speed_m_s,
            duration_s=servo.duration_s,
            samples=servo.samples,
            sample_period_s=period,
            max_position_error_m=servo.max_position_error_m or 0.0,
            max_orientation_error_rad=servo.max_orientation_error_rad or 0.0,
            intermediate=intermediate,
        )
    period = float(solution.t[1] - solution.t[0]) if len(solution.t) > 1 else None
    speed = weld.speed_m_s if weld is not None else seam_speed  # the samples' constant speed
    return PlanSummary(
        **common,
        executed="samples",
        weld_speed_m_s=speed if len(solution.t) > 1 else 0.0,
        duration_s=s.duration_s,
        samples=s.samples,
        sample_period_s=period,
        max_position_error_m=s.max_position_error_m,
        max_orientation_error_rad=s.max_orientation_error_rad,
        intermediate=intermediate,
    )


def _binding(nlp: Any, where: Callable[[float], str]) -> str:
    """The limit that stops a faster weld and its place along the seam, in words."""
    k = nlp.binding_segment
    side = "max" if nlp.binding_max[k] else "min"
    middle = 0.5 * (nlp.arc[k] + nlp.arc[k + 1])
    return f"{text.limit_name(int(nlp.binding[k]), side)} at {where(middle)}"


def start_text(start: StartSummary) -> str:
    """How the start was found, e.g. ``found by IK: θ1 branch azimuth, elbow up (auto: Eq. 4
    allows 12.3 mm/s along the seam on it, 8.1 mm/s on the opposite branch)``."""
    words = f"found by IK: θ1 branch {start.theta1_branch}, elbow {start.elbow}"
    if not start.chosen_automatically:
        return words + " (as start.theta1_branch asks)"
    other = "opposite" if start.theta1_branch == "azimuth" else "azimuth"
    if start.eq4_fastest_speed_m_s is None:
        return (
            f"{words} (auto: no branch holds the whole seam; the {other} branch: "
            f"{start.other_branch_reason})"
        )
    mine = f"Eq. 4 allows {text.speed(start.eq4_fastest_speed_m_s)} along the seam on it"
    if start.other_branch_fastest_m_s is not None:
        theirs = f"{text.speed(start.other_branch_fastest_m_s)} on the {other} branch"
    else:
        theirs = f"the {other} branch does not hold the seam: {start.other_branch_reason}"
    return f"{words} (auto: {mine}, {theirs})"


def report_lines(summary: PlanSummary) -> list[str]:
    """The text report of one plan (``mwr-opt plan``), headline first."""
    status = summary.status + ("" if summary.status == "complete" else f": {summary.message}")
    strategy = summary.strategy
    i = summary.intermediate
    if i is not None:
        strategy += f"  (objective {i.objective})"
    lines = [f"strategy  {strategy}", f"status    {status}"]
    if summary.start is not None:
        lines.append(f"start     {start_text(summary.start)}")
    lines += _weld_lines(summary) if summary.job is None else _job_lines(summary, summary.job)
    lines.append(
        f"on seam   TCP within {text.length(summary.max_position_error_m)} of the seam, "
        f"torch orientation within {text.angle(summary.max_orientation_error_rad)}"
    )
    ik = (
        f"IK        {text.count(summary.ik_calls, 'call')}, "
        f"{text.count(summary.corrections, 'correction')} "
        f"(max jump {text.length(summary.max_correction_jump_m)})"
    )
    if summary.job is not None:
        ik = (
            f"tracking  {text.count(summary.ik_calls, 'IK correction')} in the seams' tracking, "
            "the knots then put on the seams exactly (intermediate)"
        )
    elif summary.executed == "servo":
        ik = (
            f"tracking  {text.count(summary.corrections, 'IK correction')} (max jump "
            f"{text.length(summary.max_correction_jump_m)}), the knots then put on the seam "
            "exactly (intermediate)"
        )
    lines.append(ik)
    if i is not None:
        lines += _intermediate_lines(i)
    phases = ", ".join(
        f"{name} {text.number(seconds * 1e3)}" for name, seconds in summary.phase_times_s.items()
    )
    lines.append(f"compute   {text.number(summary.compute_time_s * 1e3)} ms ({phases} ms)")
    return lines


def _weld_lines(summary: PlanSummary) -> list[str]:
    """The headline: the executed trajectory's speed along the seam, duration and samples."""
    period = summary.sample_period_s
    every = f" every {text.duration(period)}" if period is not None else ""
    what = "servo samples" if summary.executed == "servo" else "samples"
    lines = [
        f"weld      {text.speed(summary.weld_speed_m_s)} along the seam at its fastest, "
        f"{text.duration(summary.duration_s)} ({summary.samples} {what}{every})"
    ]
    i = summary.intermediate
    if i is None:
        return lines
    short = summary.weld_speed_m_s < i.tracked_speed_m_s * (1 - 1e-3)
    if short:
        lines.append(
            f"          the constant {text.speed(i.tracked_speed_m_s)} the limits allow is not "
            "reached: the jerk-limited ramps take the whole seam"
        )
    allowed = i.nlp_speed_m_s * i.speed_headroom
    lines.append(
        f"limits    allow {text.times(allowed / max(summary.weld_speed_m_s, 1e-300))} the weld "
        f"speed ({text.speed(allowed)}), bound first by {i.binding}; requested "
        f"{text.speed(i.requested_speed_m_s)}"
    )
    return lines


def _job_lines(summary: PlanSummary, job: JobSummary) -> list[str]:
    """A weld job: its time by phase, and each seam's bead, arc-on time, weave and speeds."""
    period = summary.sample_period_s
    every = f" every {text.duration(period)}" if period is not None else ""
    phases = ", ".join(
        f"{name} {text.duration(float(seconds))}"
        for name, seconds in zip(PHASES, job.phase_time_s, strict=True)
        if seconds > 0
    )
    lines = [
        f"job       {text.count(job.seams, 'seam')} in {text.duration(summary.duration_s)} "
        f"({summary.samples} servo samples{every}): {phases}"
    ]
    for k in range(job.seams):
        ramps = [
            f"{text.length(float(length))} {side}"
            for length, side in ((job.ramp_in_m[k], "in"), (job.ramp_out_m[k], "out"))
            if length > 0
        ]
        ramp = f" after the ramps ({', '.join(ramps)})" if ramps else " (the whole bead)"
        words = (
            f"seam {k + 1:<4} bead {text.length(float(job.bead_length_m[k]))}: "
            f"{text.length(float(job.bead_at_speed_m[k]))} at "
            f"{text.speed(float(job.weld_speed_m_s[k]))}{ramp}; arc on "
            f"{text.duration(float(job.arc_on_s[k]))}"
        )
        if job.weave_wavelength_m[k] == 0 and job.weave_amplitude_m[k] > 0:
            words += (
                f"; weave shorter than one period: {text.length(float(job.weave_amplitude_m[k]))}"
                " largest offset (measured); Eq. 4 "
                f"allows {text.speed(float(job.fastest_speed_m_s[k]))} woven, "
                f"{text.speed(float(job.fastest_unwoven_m_s[k]))} without"
            )
        elif job.weave_wavelength_m[k] > 0:
            words += (
                f"; weave {text.length(float(job.weave_amplitude_m[k]))} amplitude, "
                f"{text.length(float(job.weave_wavelength_m[k]))} wavelength (measured); Eq. 4 "
                f"allows {text.speed(float(job.fastest_speed_m_s[k]))} woven, "
                f"{text.speed(float(job.fastest_unwoven_m_s[k]))} without"
            )
        else:
            words += f"; Eq. 4 allows {text.speed(float(job.fastest_speed_m_s[k]))}"
        lines.append(words)
    return lines


def _intermediate_lines(i: Intermediate) -> list[str]:
    retimed = (
        f"; TOPP-RA {text.duration(i.retimed_duration_s)} (acceleration jumps allowed)"
        if i.retimed_duration_s is not None
        else ""
    )
    redundancy = ", θ1 turned (vertical torch)" if i.theta1_redundancy else ""
    return [
        f"intermediate  NLP {text.speed(i.nlp_speed_m_s)} for {text.duration(i.nlp_duration_s)} "
        f"without ramps ({i.nlp_status}, {i.nlp_iterations} iterations, {i.nlp_segments} "
        f"segments{redundancy}){retimed}; Eq. 4 with θ1 fixed: "
        f"{text.speed(i.eq4_fastest_speed_m_s)}"
    ]
