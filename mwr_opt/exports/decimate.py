"""Decimating the servo trajectory for a controller, judged the way the controller replays it.

A joint trajectory controller (ros2_control's ``joint_trajectory_controller``) given
points with positions, velocities and accelerations interpolates each joint between
two points with the quintic polynomial that matches all six values at both ends. The
knots of a rate ``f`` [Hz] are the servo samples nearest to ``t0 + k / f``, plus the first
and the last sample and both samples of every phase change (the arc switching on and off,
approach, transit, ...). The quintic replay through those knots
(:func:`mwr_opt.solution.Solution.interpolate`'s formula) is evaluated at every servo
sample and judged against:

- the problem's limits: ``position_min`` ≤ q ≤ ``position_max``, ``velocity_min`` ≤ q̇ ≤
  ``velocity_max``, |q̈| ≤ ``acceleration`` [m, rad, /s, /s²], each within a relative
  :data:`LIMIT_TOLERANCE` (the rounding of the servo trajectory, which runs at its limits
  in time-optimal transits);
- the TCP: with the arc on (dwell, weld) the replay's TCP (contract FK) stays within
  ``planner.error_threshold`` [m] of the servo TCP.

A refused rate raises :class:`~mwr_opt.exports.errors.RateError` naming the bound, the
joint, the time and phase, and the lowest rate ``servo rate / n`` (n whole) found to hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mwr_opt import text
from mwr_opt.coordinates import JOINT_NAMES, JOINT_UNITS
from mwr_opt.exports.errors import ExportError, RateError
from mwr_opt.problem import Problem
from mwr_opt.robot import contract_points
from mwr_opt.solution import ARC_ON, PHASES, ServoSamples, _quintic

__all__ = ["LIMIT_TOLERANCE", "Decimation", "decimate", "knot_indices", "servo_rate_hz"]

LIMIT_TOLERANCE = 1e-9
"""Relative slack on each limit: a replay value beyond ``bound·(1 + LIMIT_TOLERANCE)`` breaks it."""

_BLOCK = 65536
"""Servo samples replayed at once (the temporaries stay a few tens of MB)."""

_RATE_SLACK = 1e-6
"""A rate within this relative distance of the servo rate is the servo rate."""


@dataclass(frozen=True, eq=False)
class Decimation:
    """A rate's knots and how far the controller's quintic replay of them is from the servo.

    rate_hz: the rate [Hz] (the servo rate when nothing is left out); servo_rate_hz [Hz];
    knots: (K,) indices of the servo samples kept, increasing, first and last included;
    max_joint_error: (6,) the largest |q_replay − q_servo| of each joint over all servo
    samples [m, rad]; max_tcp_deviation_m: the largest distance of the replay's TCP from the
    servo TCP [m]; max_arc_on_tcp_deviation_m: the same over the arc-on samples (the
    judged one) [m]; threshold_m: ``planner.error_threshold`` [m]; velocity_usage,
    acceleration_usage: (6,) the replay's largest velocity and |acceleration| as a fraction
    of the limit on that side (1.0 = at the limit).
    """

    rate_hz: float
    servo_rate_hz: float
    knots: np.ndarray
    max_joint_error: np.ndarray
    max_tcp_deviation_m: float
    max_arc_on_tcp_deviation_m: float
    threshold_m: float
    velocity_usage: np.ndarray
    acceleration_usage: np.ndarray

    @property
    def full_rate(self) -> bool:
        """Whether every servo sample is a knot (nothing to replay)."""
        return self.rate_hz == self.servo_rate_hz

    def summary(self) -> dict[str, object]:
        """Plain JSON-ready data: rate_hz, servo_rate_hz, points, the errors and usages."""
        return {
            "rate_hz": self.rate_hz,
            "servo_rate_hz": self.servo_rate_hz,
            "points": len(self.knots),
            "replay": "quintic Hermite between points (positions, velocities, accelerations)",
            "max_joint_error": dict(
                zip(JOINT_NAMES, map(float, self.max_joint_error), strict=True)
            ),
            "max_tcp_deviation_m": self.max_tcp_deviation_m,
            "max_arc_on_tcp_deviation_m": self.max_arc_on_tcp_deviation_m,
            "threshold_m": self.threshold_m,
            "velocity_usage": dict(zip(JOINT_NAMES, map(float, self.velocity_usage), strict=True)),
            "acceleration_usage": dict(
                zip(JOINT_NAMES, map(float, self.acceleration_usage), strict=True)
            ),
        }


def servo_rate_hz(t: np.ndarray) -> float:
    """The servo rate [Hz] of sample times ``t`` (S,) [s]: (S − 1) / duration, to nine
    significant digits (1000 Hz, not the 999.9999999999999 of the sum of 1 ms steps)."""
    if len(t) < 2 or not t[-1] > t[0]:
        raise ExportError("the servo trajectory has fewer than two samples; nothing to export")
    return float(f"{(len(t) - 1) / (t[-1] - t[0]):.9g}")


def knot_indices(t: np.ndarray, phase: np.ndarray, seam: np.ndarray, rate_hz: float) -> np.ndarray:
    """(K,) the servo samples kept at ``rate_hz``: nearest to ``t0 + k/rate``, the first, the last
    and both samples of every change of phase or seam.

    t: (S,) [s], evenly spaced; phase, seam: (S,) codes.
    """
    count = len(t)
    step = (t[-1] - t[0]) / (count - 1)
    grid = np.arange(0.0, (t[-1] - t[0]) * rate_hz * (1 + 1e-12) + 1.0) / rate_hz
    nearest = np.clip(np.rint(grid / step).astype(np.int64), 0, count - 1)
    changes = np.flatnonzero((phase[1:] != phase[:-1]) | (seam[1:] != seam[:-1]))
    return np.unique(np.concatenate([nearest, [0, count - 1], changes, changes + 1]))


@dataclass
class _Breach:
    """The first place the replay breaks a bound: sample, what, the value and the bound."""

    sample: int
    what: str
    value: str


@dataclass
class _Judgement:
    joint_error: np.ndarray
    tcp: float
    arc_on_tcp: float
    velocity_usage: np.ndarray
    acceleration_usage: np.ndarray
    breach: _Breach | None


def _judge(
    servo: ServoSamples, phase: np.ndarray, problem: Problem, knots: np.ndarray
) -> _Judgement:
    """Replay ``knots`` at every servo sample and measure it (in blocks of :data:`_BLOCK`)."""
    t, q, qd, qdd = servo.t, servo.q, servo.qd, servo.qdd
    limits, geometry = problem.limits, problem.geometry
    threshold = problem.planner.error_threshold
    full = len(knots) == len(t)
    arc_on = np.isin(phase, sorted(ARC_ON))
    joint_error = np.zeros(6)
    tcp_max = arc_max = 0.0
    velocity_usage = np.zeros(6)
    acceleration_usage = np.zeros(6)
    breach: _Breach | None = None
    slack = 1.0 + LIMIT_TOLERANCE
    low_v = np.where(limits.velocity_min < 0, limits.velocity_min, -np.inf)
    for start in range(0, len(t), _BLOCK):
        block = slice(start, start + _BLOCK)
        if full:
            q_r, qd_r, qdd_r = q[block], qd[block], qdd[block]
        else:
            q_r, qd_r, qdd_r = _quintic(t[knots], q[knots], qd[knots], qdd[knots], t[block])
        joint_error = np.maximum(joint_error, np.abs(q_r - q[block]).max(axis=0))
        deviation = np.linalg.norm(
            contract_points(geometry, q_r)["tcp"] - contract_points(geometry, q[block])["tcp"],
            axis=1,
        )
        tcp_max = max(tcp_max, float(deviation.max()))
        on = arc_on[block]
        if on.any():
            arc_max = max(arc_max, float(deviation[on].max()))
        with np.errstate(divide="ignore", invalid="ignore"):
            usage = np.where(qd_r >= 0, qd_r / limits.velocity_max, qd_r / low_v)
        velocity_usage = np.maximum(velocity_usage, np.nan_to_num(usage).max(axis=0))
        acceleration_usage = np.maximum(
            acceleration_usage, (np.abs(qdd_r) / limits.acceleration).max(axis=0)
        )
        if breach is None:
            breach = _first_breach(
                start, q_r, qd_r, qdd_r, deviation, on, problem, threshold, slack
            )
    return _Judgement(joint_error, tcp_max, arc_max, velocity_usage, acceleration_usage, breach)


def _first_breach(
    start: int,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    deviation: np.ndarray,
    arc_on: np.ndarray,
    problem: Problem,
    threshold: float,
    slack: float,
) -> _Breach | None:
    """The earliest breach in one block (samples from ``start``), or None."""
    limits = problem.limits

    def beyond(value: np.ndarray, bound: np.ndarray, upper: bool) -> np.ndarray:
        if upper:  # the bound moved outwards by the relative slack
            return value > np.where(bound >= 0, bound * slack, bound / slack)
        return value < np.where(bound <= 0, bound * slack, bound / slack)

    checks = [
        ("position_min", q, limits.position_min, False, JOINT_UNITS),
        ("position_max", q, limits.position_max, True, JOINT_UNITS),
        ("velocity_min", qd, limits.velocity_min, False, [f"{u}/s" for u in JOINT_UNITS]),
        ("velocity_max", qd, limits.velocity_max, True, [f"{u}/s" for u in JOINT_UNITS]),
        ("acceleration", np.abs(qdd), limits.acceleration, True, [f"{u}/s²" for u in JOINT_UNITS]),
    ]
    found: list[_Breach] = []
    for name, values, bound, upper, units in checks:
        broken = beyond(values, bound, upper)
        if broken.any():
            row = int(np.argmax(broken.any(axis=1)))
            joint = int(np.argmax(broken[row]))
            value = float(values[row, joint])
            shown = "|q̈|" if name == "acceleration" else ("q̇" if "velocity" in name else "q")
            found.append(
                _Breach(
                    start + int(row),
                    f"{JOINT_NAMES[joint]} {name}",
                    f"{shown} = {value:.6g} {units[joint]} beyond the limit "
                    f"{float(bound[joint]):.6g} {units[joint]}",
                )
            )
    off = arc_on & (deviation > threshold)
    if off.any():
        row = int(np.argmax(off))
        found.append(
            _Breach(
                start + row,
                "arc-on TCP deviation",
                f"the TCP {text.length(float(deviation[row]))} from the servo TCP, more than "
                f"planner.error_threshold = {text.length(threshold)}",
            )
        )
    return min(found, key=lambda breach: breach.sample) if found else None


def decimate(servo: ServoSamples, problem: Problem, rate_hz: float | None = None) -> Decimation:
    """The knots of ``rate_hz`` [Hz] (default: every servo sample) and their replay's errors.

    servo: the servo samples of a solution (not omitted); problem: the problem it was planned
    for (its limits, ``planner.error_threshold`` and geometry).

    Raises:
        RateError: the rate is not a positive finite number, lies above the servo rate, or
            its replay breaks a limit or moves the arc-on TCP off the servo TCP by more than
            the threshold (the message names which, where, and a rate that holds).
    """
    rate = servo_rate_hz(servo.t)
    phase = servo.phases()
    seam = np.zeros(len(servo.t), dtype=np.int64) if servo.seam is None else servo.seam
    requested = rate if rate_hz is None else _checked_rate(rate_hz, rate)
    if requested >= rate * (1 - _RATE_SLACK):
        requested = rate
        knots = np.arange(len(servo.t))
    else:
        knots = knot_indices(servo.t, phase, seam, requested)
    judged = _judge(servo, phase, problem, knots)
    if judged.breach is not None:
        raise _refusal(servo, phase, seam, problem, requested, rate, len(knots), judged.breach)
    return Decimation(
        rate_hz=requested,
        servo_rate_hz=rate,
        knots=knots,
        max_joint_error=judged.joint_error,
        max_tcp_deviation_m=judged.tcp,
        max_arc_on_tcp_deviation_m=judged.arc_on_tcp,
        threshold_m=problem.planner.error_threshold,
        velocity_usage=judged.velocity_usage,
        acceleration_usage=judged.acceleration_usage,
    )


def _checked_rate(rate_hz: object, servo_rate: float) -> float:
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, int | float | np.number):
        raise RateError(
            f"rate: expected a number of Hz, got {type(rate_hz).__name__}", math.nan, "range"
        )
    rate = float(rate_hz)
    if not (math.isfinite(rate) and rate > 0):
        raise RateError(f"rate {rate:g} Hz: expected a positive finite number of Hz", rate, "range")
    if rate > servo_rate * (1 + _RATE_SLACK):
        raise RateError(
            f"rate {text.number(rate)} Hz lies above the servo rate {text.number(servo_rate)} Hz "
            "of the solution: a rate only leaves samples out; give at most "
            f"{text.number(servo_rate)} Hz (or leave --rate out for csv and parquet)",
            rate,
            "servo rate",
        )
    return rate


def _refusal(
    servo: ServoSamples,
    phase: np.ndarray,
    seam: np.ndarray,
    problem: Problem,
    rate: float,
    servo_rate: float,
    points: int,
    breach: _Breach,
) -> RateError:
    """The RateError of ``breach``, with the lowest rate servo_rate / n found to hold."""
    suggested = _lowest_rate_that_holds(servo, phase, seam, problem, rate, servo_rate)
    time_s = float(servo.t[breach.sample])
    where = f"at t = {time_s:.6g} s ({PHASES[int(phase[breach.sample])]})"
    if suggested is None:
        advice = "even the servo trajectory itself breaks it: plan again with the limits"
    elif suggested == servo_rate:
        advice = f"only the servo rate {text.number(servo_rate)} Hz holds (every sample)"
    else:
        advice = (
            f"{text.number(suggested)} Hz holds (the servo rate / {round(servo_rate / suggested)})"
        )
    what = "the quintic replay" if rate != servo_rate else "the servo trajectory"
    return RateError(
        f"rate {text.number(rate)} Hz: {what} of its {points} points breaks {breach.what} "
        f"{where}: {breach.value}; {advice}",
        rate,
        breach.what,
        time_s,
        suggested,
    )


def _lowest_rate_that_holds(
    servo: ServoSamples,
    phase: np.ndarray,
    seam: np.ndarray,
    problem: Problem,
    rate: float,
    servo_rate: float,
) -> float | None:
    """The lowest ``servo_rate / n`` above ``rate`` whose replay holds (a bisection over n,
    taking the errors to grow with n), or None when the servo trajectory itself breaks a bound."""

    def holds(n: int) -> bool:
        knots = (
            np.arange(len(servo.t))
            if n == 1
            else knot_indices(servo.t, phase, seam, servo_rate / n)
        )
        return _judge(servo, phase, problem, knots).breach is None

    if rate == servo_rate or not holds(1):
        return None
    good, bad = 1, max(2, math.floor(servo_rate / rate))
    while bad - good > 1:
        middle = (good + bad) // 2
        good, bad = (middle, bad) if holds(middle) else (good, middle)
    return servo_rate / good
