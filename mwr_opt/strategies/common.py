"""What every strategy shares: the step schedule, the bounds on work, the limit checks."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mwr_opt.coordinates import JOINT_NAMES, JOINT_UNITS
from mwr_opt.errors import ProblemError
from mwr_opt.path import SeamPath
from mwr_opt.problem import Limits, Problem
from mwr_opt.singularity import SINGULAR_TOLERANCE
from mwr_opt.solution import PlanStatus

__all__ = [
    "MAX_STEPS",
    "Violation",
    "check_step_count",
    "finite_or_zero",
    "first_violation",
    "step_of",
    "step_times",
    "too_much_work",
]

SLIVER = 1e-6
"""A last step shorter than this fraction of the step is no step: the one before takes it
(two samples a few picometres apart would leave no spline through them)."""

MAX_STEPS = 2_000_000
"""Most steps a step loop takes along one seam (its split steps included)."""


def too_much_work(problem: Problem, key: str, count: float, most: int, what: str) -> ProblemError:
    """The ProblemError of a plan that would need ``count`` of ``what`` (more than ``most``).

    key: the entry to change first (e.g. ``"planner.step"``); the message names the
    count, the bound and the other entries that set it.
    """
    value: object = problem.planner
    for name in key.split(".")[1:]:
        value = getattr(value, name, None)
    return ProblemError(
        problem.source,
        key,
        value,
        f"a value giving at most {most} {what}; this plan would need {count:.3g} (raise "
        f"{key}, or shorten the seam, or weld it faster)",
    )


def check_step_count(problem: Problem, path: SeamPath, speed: float, step: float) -> None:
    """Raise ProblemError when the seam at ``speed`` [m/s] takes more than MAX_STEPS of ``step``."""
    steps = path.length / speed / step
    if steps > MAX_STEPS:
        raise too_much_work(problem, "planner.step", steps, MAX_STEPS, "steps along the seam")


STEPS_PER_WAVELENGTH = 16
"""Fewest step-loop steps per wavelength of a woven seam: the spline through the knots then
stays within 1e-7 of an amplitude-2-mm sine (the error falls as the fourth power)."""


def step_of(problem: Problem, path: SeamPath, speed: float) -> float:
    """The step time [s] of the step loops at ``speed`` [m/s]: ``planner.step`` at the
    problem's speed (the same step length along the seam at any speed), at most
    1/:data:`STEPS_PER_WAVELENGTH` of a weave's wavelength."""
    step = problem.planner.step * (problem.seam.speed / speed)
    feature = path.feature_length
    if feature is not None:
        step = min(step, feature / STEPS_PER_WAVELENGTH / speed)
    return step


def step_times(duration: float, step: float) -> np.ndarray:
    """Sample times [s] from 0 to ``duration`` every ``step``; the last step may be shorter."""
    full = math.floor(duration / step * (1 + 1e-12))
    times = np.arange(full + 1) * step
    if not full or duration - times[-1] > SLIVER * step:  # a sliver: the last full step takes it
        times = np.append(times, duration)
    else:
        times[-1] = duration
    return times


@dataclass(frozen=True)
class Violation:
    """Why and where a plan must stop: status, sample index and a message."""

    status: PlanStatus
    sample: int
    message: str


def first_violation(
    limits: Limits,
    path: SeamPath,
    speed: float,
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray | None,
) -> Violation | None:
    """The earliest sample that is non-finite, singular, or outside a position/velocity limit.

    Samples at times t (N,) [s] along ``path`` welded at ``speed`` [m/s] (s = speed·t);
    q: (N, 6); qd: (N, 6) or None (rates not checked).
    """
    candidates: list[Violation] = []

    def where(k: int) -> str:
        return f"at t = {t[k]:.6g} s, {path.where(speed * t[k])} (sample {k})"

    with np.errstate(invalid="ignore"):
        cos1, sin3 = np.cos(q[:, 1]), np.sin(q[:, 3])
        near = (np.abs(cos1) < SINGULAR_TOLERANCE) | (np.abs(sin3) < SINGULAR_TOLERANCE)
        # a step across a singular set (the sign flips between two samples) that
        # lands on neither side within the tolerance passes through it all the same
        crossed = np.zeros(len(q), dtype=bool)
        crossed[1:] = (cos1[1:] * cos1[:-1] < 0) | (sin3[1:] * sin3[:-1] < 0)
        low = q < limits.position_min
        high = q > limits.position_max
    singular = near | crossed
    # a singular sample comes first: its rates are not finite because it is singular
    if singular.any():
        k = int(np.argmax(singular))
        if near[k]:
            kind = "cos θ1" if abs(cos1[k]) < SINGULAR_TOLERANCE else "sin θ3"
            what = f"reaches a singularity ({kind} ≈ 0)"
        else:
            kind = "cos θ1" if cos1[k] * cos1[k - 1] < 0 else "sin θ3"
            what = f"passes through a singularity ({kind} changes sign after sample {k - 1})"
        candidates.append(Violation(PlanStatus.SINGULARITY, k, f"the arm {what} {where(k)}"))
    # the rows only where a value is not finite (the whole-array check is the fast one)
    if not (np.isfinite(q).all() and (qd is None or np.isfinite(qd).all())):
        lost = ~np.all(np.isfinite(q), axis=1)
        bad = lost.copy()
        if qd is not None:
            bad |= ~np.all(np.isfinite(qd), axis=1)
        k = int(np.argmax(bad))
        point = path.position(speed * t[k])
        what = (
            "no configuration puts the TCP on the seam point"
            if lost[k]
            else "the rates are not finite at the seam point"
        )
        candidates.append(
            Violation(
                PlanStatus.UNREACHABLE,
                k,
                f"the seam point is out of the arm's reach {where(k)}: {what} "
                f"({point[0]:.6g}, {point[1]:.6g}, {point[2]:.6g}) m",
            )
        )
    outside = low | high
    if outside.any():
        k = int(np.argmax(outside.any(axis=1)))
        joint = int(np.argmax(outside[k]))
        bound = limits.position_min[joint] if low[k, joint] else limits.position_max[joint]
        side = "position_min" if low[k, joint] else "position_max"
        candidates.append(
            Violation(
                PlanStatus.POSITION_LIMIT,
                k,
                f"{JOINT_NAMES[joint]} = {q[k, joint]:.6g} {JOINT_UNITS[joint]} passes "
                f"{side} = {bound:.6g} {where(k)}",
            )
        )
    if qd is not None:
        tolerance = 1e-9 * np.maximum(np.abs(limits.velocity_min), np.abs(limits.velocity_max))
        with np.errstate(invalid="ignore"):
            slow = qd < limits.velocity_min - tolerance
            fast = qd > limits.velocity_max + tolerance
        exceeded = slow | fast
        if exceeded.any():
            k = int(np.argmax(exceeded.any(axis=1)))
            joint = int(np.argmax(exceeded[k]))
            side = "velocity_min" if slow[k, joint] else "velocity_max"
            bound = limits.velocity_min[joint] if slow[k, joint] else limits.velocity_max[joint]
            candidates.append(
                Violation(
                    PlanStatus.VELOCITY_LIMIT,
                    k,
                    f"{JOINT_NAMES[joint]} needs {qd[k, joint]:.6g} {JOINT_UNITS[joint]}/s, beyond "
                    f"{side} = {bound:.6g}, to hold {speed:.6g} m/s {where(k)}",
                )
            )
    return min(candidates, key=lambda v: v.sample, default=None)


def finite_or_zero(values: np.ndarray) -> np.ndarray:
    """``values`` with every NaN or ±inf replaced by 0 (a copy).

    For the rates of the samples a stopped plan keeps: only the first sample of
    a plan that stops at once (a singular start) can have undefined rates, and
    a Solution holds no NaN; its status and message say why it stopped.
    """
    return np.where(np.isfinite(values), values, 0.0)
