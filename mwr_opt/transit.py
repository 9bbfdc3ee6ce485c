"""Free-space moves of a weld job: rest to rest, time-optimal, jerk-limited, at the servo period.

Between seams the robot moves without a path to follow (retract point → next
approach point, home → first approach, last retract → home). :func:`free_move`
plans such a move with Ruckig in all six coordinates at once, time-synchronised
(every coordinate that moves starts at t = 0 and arrives with the slowest one,
so the duration is the slowest coordinate's own time-optimal duration), under
the velocity box ``[velocity_min, velocity_max]`` (asymmetric allowed) and the
symmetric acceleration and jerk limits. The coordinates are taken as given:
angles are not wrapped.

The samples lie on the uniform grid ``t_k = k·period`` from 0 up to the first
grid time at or after Ruckig's duration; that last sample is the goal exactly,
at rest (so ``duration_s`` exceeds Ruckig's duration by less than one period,
and the servo period stays constant to the end). Ruckig's profiles (seven
phases of constant jerk per coordinate) are evaluated with numpy at all grid
times at once, the same formulas as ``Trajectory.at_time``, which spot checks
them. Every sample is then checked against the limits; a rest-to-rest
time-optimal Ruckig move stays between its start and its goal in every
coordinate up to round-off (measured: 7e-12 of the move length over 20 000
random moves; Ruckig's community version does not enforce position limits),
so positions outside that hull by round-off are clipped back into it, and
anything else outside the position limits raises, as does any other passed
limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Synchronization, Trajectory

from mwr_opt import interpolate
from mwr_opt.coordinates import JOINT_NAMES, JOINT_UNITS
from mwr_opt.errors import InputError, MwrError
from mwr_opt.problem import Limits
from mwr_opt.text import number

__all__ = ["SLACK", "FreeMove", "TransitError", "free_move"]

SLACK = 1e-6
"""Relative slack of the sample checks (velocity, acceleration, finite-difference jerk)."""

_ROUND_OFF = 1e-9
"""Relative distance outside a coordinate's start–goal hull that counts as round-off."""

_SPOT_CHECKS = 17
"""Sample times compared with Ruckig's own ``Trajectory.at_time``."""

_RESULT_WORDS = {
    Result.Error: "an unspecified error",
    Result.ErrorInvalidInput: "invalid input (a limit or a state Ruckig does not accept)",
    Result.ErrorPositionalLimits: "the motion would pass the position limits",
    Result.ErrorExecutionTimeCalculation: "no time-optimal profile for some coordinate",
    Result.ErrorSynchronizationCalculation: "the coordinates could not be time-synchronised",
}


class TransitError(MwrError):
    """A free-space move cannot be planned or sampled within the limits (the message says
    what, where, the move's label and what would fix it)."""


@dataclass(frozen=True)
class FreeMove:
    """A free-space move sampled at the servo period: t (S,) [s] from 0, q, qd, qdd (S, 6);
    duration_s.

    q [m, rad], qd [m/s, rad/s], qdd [m/s², rad/s²] in the order (y, θ1..θ5);
    ``t[k] = k·period``; q[0] is the start and q[-1] the goal, both at rest.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @property
    def duration_s(self) -> float:
        """The time of the last sample [s] (0 for a zero move)."""
        return float(self.t[-1])


def free_move(
    start: np.ndarray, goal: np.ndarray, limits: Limits, period: float, *, label: str = "transit"
) -> FreeMove:
    """Rest-to-rest, time-optimal, jerk-limited (Ruckig, 6 DoF, time-synchronised: all
    coordinates start and arrive together), sampled every ``period`` [s] including both ends
    exactly (the last sample at the goal, at rest).

    start, goal: (6,) [m, rad]; velocity limits are velocity_min/velocity_max
    (asymmetric allowed: Ruckig's min_velocity), acceleration and jerk symmetric.
    The last sample is the first multiple of ``period`` at or after Ruckig's
    duration; a zero move (start == goal) is one sample, and a move too small for Ruckig to
    time (a duration of 0, ends a few ulps apart) two: the start, and the goal a period later.

    Raises:
        InputError: start or goal is not 6 finite numbers, period not a positive finite
            number, limits not a Limits.
        TransitError: start or goal outside the position limits (the joint, the value, the
            limits and ``label``); a velocity box without 0, or with 0 as its bound toward
            the goal (a move from rest is impossible); an acceleration or jerk limit that is
            not positive; more samples than ``interpolate.MAX_SERVO_SAMPLES``; Ruckig finds
            no motion (its result in words); a sample passes a limit (it should not).
    """
    start, goal, period = _checked_arguments(start, goal, limits, period)
    _check_limits(start, goal, limits, label)
    trajectory = _plan(start, goal, limits, label)
    planned = float(trajectory.duration)
    last = max(math.ceil(planned / period - _ROUND_OFF), 0)
    if last == 0 and not np.array_equal(start, goal):  # ends too close for Ruckig to time
        last = 1  # two samples: the start, then the goal one period later
    if last + 1 > interpolate.MAX_SERVO_SAMPLES:
        raise TransitError(
            f"{label}: the move takes {number(planned)} s, {last + 1} samples at the servo "
            f"period {number(period)} s, more than interpolate.MAX_SERVO_SAMPLES = "
            f"{interpolate.MAX_SERVO_SAMPLES}; use a longer period, split the move at a via "
            "point, or raise the velocity, acceleration and jerk limits"
        )
    t = np.arange(last + 1) * period
    q, qd, qdd = _evaluate(trajectory, np.minimum(t, planned))
    _spot_check(trajectory, t, q, qd, qdd, planned, label)
    arrived = t >= planned - _ROUND_OFF * period
    arrived[-1] = True
    q[arrived], qd[arrived], qdd[arrived] = goal, 0.0, 0.0
    q[0] = start
    q = _into_hull(q, start, goal)
    _check_samples(t, q, qd, qdd, limits, period, label)
    _check_extrema(trajectory, start, goal, limits, label)
    return FreeMove(t=t, q=q, qd=qd, qdd=qdd)


def _checked_arguments(
    start: object, goal: object, limits: object, period: object
) -> tuple[np.ndarray, np.ndarray, float]:
    """start, goal as (6,) float arrays and period as a float, or InputError."""
    arrays = []
    for name, value in (("start", start), ("goal", goal)):
        try:
            array = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(name, value, "6 finite numbers (y, θ1..θ5) [m, rad]") from None
        if array.shape != (6,) or not np.all(np.isfinite(array)):
            raise InputError(name, value, "6 finite numbers (y, θ1..θ5) [m, rad]")
        arrays.append(array)
    if not isinstance(limits, Limits):
        raise InputError("limits", limits, "a mwr_opt.problem.Limits", type(limits).__name__)
    if isinstance(period, bool) or not isinstance(period, int | float | np.floating | np.integer):
        raise InputError("period", period, "a positive finite number [s]", type(period).__name__)
    if not (math.isfinite(period) and period > 0):
        raise InputError("period", period, "a positive finite number [s]")
    return arrays[0], arrays[1], float(period)


def _value(joint: int, value: float) -> str:
    return f"{number(value)} {JOINT_UNITS[joint]}"


def _check_limits(start: np.ndarray, goal: np.ndarray, limits: Limits, label: str) -> None:
    """TransitError for an end outside the position limits or limits no move from rest keeps."""
    low, high = limits.position_min, limits.position_max
    for end, q in (("start", start), ("goal", goal)):
        for joint in map(int, np.flatnonzero((q < low) | (q > high))):
            raise TransitError(
                f"{label}: the {end} has {JOINT_NAMES[joint]} = {_value(joint, q[joint])}, "
                f"outside its position limits [{number(low[joint])}, {number(high[joint])}] "
                f"{JOINT_UNITS[joint]}; move the {end} inside them or widen "
                f"limits.position_min/position_max[{joint}]"
            )
    for joint in range(6):
        name, rate = JOINT_NAMES[joint], f"{JOINT_UNITS[joint]}/s"
        vmin, vmax = limits.velocity_min[joint], limits.velocity_max[joint]
        if not vmin <= 0.0 <= vmax:
            raise TransitError(
                f"{label}: the velocity limits of {name}, [{number(vmin)}, {number(vmax)}] "
                f"{rate}, do not contain 0, so no move can start or end at rest; set "
                f"limits.velocity_min[{joint}] <= 0 <= limits.velocity_max[{joint}]"
            )
        step = goal[joint] - start[joint]
        toward = vmax if step > 0 else vmin if step < 0 else 1.0
        if toward == 0.0:
            side = "max" if step > 0 else "min"
            raise TransitError(
                f"{label}: {name} must move by {_value(joint, step)} but its "
                f"velocity_{side} is 0, so it cannot move that way from rest; allow a "
                f"velocity that way in limits.velocity_{side}[{joint}]"
            )
        for kind, value in (("acceleration", limits.acceleration), ("jerk", limits.jerk)):
            if not (math.isfinite(value[joint]) and value[joint] > 0):
                raise TransitError(
                    f"{label}: the {kind} limit of {name} is {number(value[joint])}; a "
                    f"jerk-limited move needs a positive finite limits.{kind}[{joint}]"
                )


def _plan(start: np.ndarray, goal: np.ndarray, limits: Limits, label: str) -> Trajectory:
    """Ruckig's time-synchronised rest-to-rest trajectory of the six coordinates."""
    parameters = InputParameter(6)
    parameters.current_position = start.tolist()
    parameters.current_velocity = [0.0] * 6
    parameters.current_acceleration = [0.0] * 6
    parameters.target_position = goal.tolist()
    parameters.target_velocity = [0.0] * 6
    parameters.target_acceleration = [0.0] * 6
    parameters.max_velocity = np.asarray(limits.velocity_max, dtype=float).tolist()
    parameters.min_velocity = np.asarray(limits.velocity_min, dtype=float).tolist()
    parameters.max_acceleration = np.asarray(limits.acceleration, dtype=float).tolist()
    parameters.max_jerk = np.asarray(limits.jerk, dtype=float).tolist()
    parameters.synchronization = Synchronization.Time
    trajectory = Trajectory(6)
    try:
        result = Ruckig(6).calculate(parameters, trajectory)
    except RuckigError as error:
        reason = " ".join(str(error).split()[:12])
        raise TransitError(
            f"{label}: Ruckig rejected the move ({reason} ...); check that the limits are "
            "finite, the velocity boxes contain 0 and acceleration and jerk are positive"
        ) from None
    if result not in (Result.Working, Result.Finished):
        words = _RESULT_WORDS.get(result, "an unknown result")
        raise TransitError(
            f"{label}: Ruckig found no motion: {result.name} ({words}); check the limits, "
            "or split the move at a via point"
        )
    return trajectory


def _evaluate(trajectory: Trajectory, times: np.ndarray) -> tuple[np.ndarray, ...]:
    """q, qd, qdd (S, 6) of Ruckig's trajectory at ``times`` (S,) [s] within its duration.

    Per coordinate, Ruckig's profile is an optional brake pre-profile of two
    phases and seven phases of constant jerk, each given with its state at its
    start; this evaluates the cubic of the phase each time falls in (what
    ``Trajectory.at_time`` does one time at a time). A post-profile ``accel``
    exists only for a target acceleration outside the limits (never: 0 here).
    """
    count = len(times)
    q, qd, qdd = (np.empty((count, 6)) for _ in range(3))
    for joint, profile in enumerate(trajectory.profiles[0]):
        brake = profile.brake
        durations = np.array([*brake.t, *profile.t])
        jerk = np.array([*brake.j, *profile.j])
        p0 = np.array([*brake.p, *profile.p[:7]])
        v0 = np.array([*brake.v, *profile.v[:7]])
        a0 = np.array([*brake.a, *profile.a[:7]])
        keep = durations > 0
        if not keep.any():  # a coordinate at rest throughout
            q[:, joint], qd[:, joint], qdd[:, joint] = profile.p[7], 0.0, 0.0
            continue
        ends = np.cumsum(durations)
        starts = (ends - durations)[keep]
        jerk, p0, v0, a0 = jerk[keep], p0[keep], v0[keep], a0[keep]
        held = np.minimum(times, ends[-1])  # no cubic beyond the profile's end (round-off)
        phase = np.clip(np.searchsorted(starts, held, side="right") - 1, 0, len(starts) - 1)
        dt = held - starts[phase]
        j, a, v = jerk[phase], a0[phase], v0[phase]
        q[:, joint] = p0[phase] + dt * (v + dt * (a / 2 + dt * j / 6))
        qd[:, joint] = v + dt * (a + dt * j / 2)
        qdd[:, joint] = a + dt * j
    return q, qd, qdd


def _spot_check(
    trajectory: Trajectory,
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    planned: float,
    label: str,
) -> None:
    """The evaluated samples agree with ``Trajectory.at_time`` at a few of them."""
    for k in np.unique(np.linspace(0, len(t) - 1, _SPOT_CHECKS).round().astype(int)):
        expected = np.array(trajectory.at_time(min(float(t[k]), planned))[:3])
        got = np.array([q[k], qd[k], qdd[k]])
        scale = 1.0 + np.abs(expected)
        if np.any(np.abs(got - expected) > _ROUND_OFF * scale):
            raise TransitError(
                f"{label}: the sampled motion differs from Ruckig's at t = {number(t[k])} s "
                f"by {number(float(np.abs(got - expected).max()))}; this Ruckig version's "
                "profiles are not read as expected (a bug: report it)"
            )


def _into_hull(q: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """q (S, 6) with values outside each coordinate's [start, goal] hull by round-off
    clipped into it (larger excursions are left for the position check)."""
    low, high = np.minimum(start, goal), np.maximum(start, goal)
    tolerance = _ROUND_OFF * (1.0 + np.abs(start) + np.abs(goal))
    near = (q >= low - tolerance) & (q <= high + tolerance)
    return np.where(near, np.clip(q, low, high), q)


def _check_samples(
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    limits: Limits,
    period: float,
    label: str,
) -> None:
    """TransitError at the first sample that passes a limit (within ``SLACK``)."""
    speed = np.maximum(np.abs(limits.velocity_min), np.abs(limits.velocity_max)) * SLACK
    jerk = np.abs(np.diff(qdd, axis=0)) / period
    checks = (
        ("position", q < limits.position_min, q > limits.position_max, q),
        ("velocity", qd < limits.velocity_min - speed, qd > limits.velocity_max + speed, qd),
        ("acceleration", np.abs(qdd) > limits.acceleration * (1 + SLACK), None, qdd),
        ("jerk", jerk > limits.jerk * (1 + SLACK), None, jerk),
    )
    for kind, below, above, values in checks:
        passed = below if above is None else below | above
        if passed.any():
            sample, joint = np.argwhere(passed)[0]
            bounds = {
                "position": (limits.position_min[joint], limits.position_max[joint]),
                "velocity": (limits.velocity_min[joint], limits.velocity_max[joint]),
                "acceleration": (-limits.acceleration[joint], limits.acceleration[joint]),
                "jerk": (-limits.jerk[joint], limits.jerk[joint]),
            }[kind]
            raise TransitError(
                f"{label}: the {kind} of {JOINT_NAMES[joint]} is "
                f"{number(float(values[sample, joint]))} at t = {number(float(t[sample]))} s, "
                f"outside [{number(bounds[0])}, {number(bounds[1])}] (a bug in the planning: "
                "report it; lower limits leave more margin)"
            )


def _check_extrema(
    trajectory: Trajectory, start: np.ndarray, goal: np.ndarray, limits: Limits, label: str
) -> None:
    """TransitError where the continuous motion leaves the position limits between samples."""
    tolerance = _ROUND_OFF * (1.0 + np.abs(start) + np.abs(goal))
    for joint, extremum in enumerate(trajectory.position_extrema):
        low, high = limits.position_min[joint], limits.position_max[joint]
        if extremum.min < low - tolerance[joint] or extremum.max > high + tolerance[joint]:
            raise TransitError(
                f"{label}: between samples {JOINT_NAMES[joint]} reaches "
                f"[{number(extremum.min)}, {number(extremum.max)}] {JOINT_UNITS[joint]}, "
                f"outside its position limits [{number(low)}, {number(high)}]; move the start "
                "or goal away from the limit, or add a via point"
            )
