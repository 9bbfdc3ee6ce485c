"""A weld job: every seam approached, ignited, welded, filled and retracted; free moves between.

The ``optimal`` strategy plans a problem that is more than one seam's weld
(:attr:`~mwr_opt.problem.Problem.is_job`: several seams, a home, an approach,
dwells, a run-in or run-out) as a sequence of phases, every one sampled at the
servo period and at rest where it meets the next (docs/design.md, "The weld as a
process"):

    transit (from home, or none) → approach → dwell (ignition) → run-in → weld →
    run-out → dwell (crater fill) → retract → transit (to the next seam's approach,
    or home)

- **weld**, **run-in**, **run-out**: the seam's weld path (:func:`~mwr_opt.process_path.weld_path`:
  run-in and run-out extensions, weaving) by the whole optimal pipeline
  (:func:`~mwr_opt.strategies.optimal.plan_optimal`); between arc-on and arc-off the
  TCP travels at the weld speed to within :data:`SPEED_TOLERANCE` but for the
  jerk-limited ramps, which a run-in and run-out keep out of the bead (else the
  ramp inside the bead is measured and reported);
- **approach**, **retract**: straight along the torch axis at the seam start's
  (end's) orientation (:func:`~mwr_opt.process_path.approach_line`), time-optimal
  from rest to rest (TOPP-RA, Ruckig);
- **dwell**: at rest with the arc on;
- **transit**: a free-space move of all six coordinates, time-optimal and
  jerk-limited (:func:`mwr_opt.transit.free_move`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mwr_opt import text
from mwr_opt.coordinates import JOINT_NAMES
from mwr_opt.errors import MwrError
from mwr_opt.interpolate import InterpolationError, ServoTrajectory, interpolate_path
from mwr_opt.kinematics import arm_position_ik
from mwr_opt.ops import ARRAY_OPS
from mwr_opt.path import SeamPath
from mwr_opt.problem import Problem
from mwr_opt.process_path import ExtendedPath, WovenPath, approach_line, retract_line
from mwr_opt.retime import retime
from mwr_opt.robot import contract_points, contract_tool_rotation
from mwr_opt.servo_store import BLOCK, RAW, PathMotion, Segment, ServoStore
from mwr_opt.singularity import SINGULAR_TOLERANCE
from mwr_opt.solution import (
    PHASES,
    Corrections,
    JobSummary,
    PlanStatus,
    SamplePiece,
    ServoSamples,
    WeldSummary,
)
from mwr_opt.start import StartError, started
from mwr_opt.strategies.optimal import plan_optimal
from mwr_opt.strategies.reference import reference_path
from mwr_opt.strategies.results import PlanOptions, StrategyResult, TrackedPath
from mwr_opt.transit import free_move
from mwr_opt.weave import measured

__all__ = ["SPEED_TOLERANCE", "ProcessError", "plan_job"]

SPEED_TOLERANCE = 1e-3
"""Relative speed error within which the TCP travels at the weld speed (the bead at speed)."""

LINE_KNOTS = 41
"""Knots of an approach or retract line handed to TOPP-RA."""

LINE_SPEED_CAP = 0.5
"""Fastest TCP speed of an approach or retract [m/s] (the joint limits usually bind first)."""

TRANSIT_SHARE = 0.99
"""Share of the velocity and acceleration limits a free move uses: a time-optimal move rides
its limits, and a controller replaying it from fewer points (a 100 Hz JointTrajectory,
quintic between them: mwr-opt export) overshoots them by up to about 0.2 %."""


class ProcessError(MwrError):
    """The weld process cannot be planned as asked: a run-in too short for the weld speed, an
    approach out of reach, a weld that would slow down inside its bead (what, where, and what
    would fix it).

    fastest: the fastest weld speed the limits allow along the bead [m/s], where that is
    what stops the plan (else None); seam: the index of the seam it stops at (None: not
    one seam's).
    """

    def __init__(self, message: str, fastest: float | None = None, seam: int | None = None) -> None:
        super().__init__(message)
        self.fastest, self.seam = fastest, seam


@dataclass(frozen=True)
class _Piece:
    """Servo samples of one phase: the phase's name, the seam's index, and where the S
    samples lie: arc (S,) along ``path`` (None for a free move). The samples: samples
    ``first`` to ``first + S`` of ``motion`` (their exact compact form, not materialised),
    timed ``motion time − base`` [s]; or, without a motion (a free move, a dwell), the
    arrays ``raw``: t (S,) from 0 every period, q, qd, qdd (S, 6). fastest: (6,) the
    largest |q̇| of each joint over the samples."""

    phase: str
    seam: int
    arc: np.ndarray
    path: SeamPath | None
    fastest: np.ndarray
    motion: PathMotion | None = None
    first: int = 0
    base: float = 0.0
    raw: tuple[np.ndarray, ...] | None = None

    @property
    def count(self) -> int:
        """The number of samples S."""
        return len(self.arc)

    def rows(self, rows: np.ndarray) -> tuple[np.ndarray, ...]:
        """t (from the piece's start) (R,), q, qd, qdd (R, 6) of the samples ``rows`` (R,)."""
        if self.raw is not None:
            return tuple(array[rows] for array in self.raw)
        assert self.motion is not None
        block = self.motion.at(self.first + np.asarray(rows, dtype=np.int64))
        return block.t - self.base, block.q, block.qd, block.qdd

    def q_at(self, row: int) -> np.ndarray:
        """q (6,) of sample ``row`` (−1: the last)."""
        return self.rows(np.array([row % self.count]))[1][0]

    @property
    def duration(self) -> float:
        """The time from the first sample to the last [s]."""
        return float(self.rows(np.array([self.count - 1]))[0][0])

    def after_first(self) -> _Piece:
        """The piece without its first sample."""
        raw = None if self.raw is None else tuple(array[1:] for array in self.raw)
        return dataclasses.replace(self, arc=self.arc[1:], first=self.first + 1, raw=raw)


@dataclass(frozen=True)
class _SeamWeld:
    """What the job reports of one seam (see :class:`~mwr_opt.solution.JobSummary`)."""

    bead_length_m: float
    bead_at_speed_m: float
    ramp_in_m: float
    ramp_out_m: float
    arc_on_s: float
    weld_speed_m_s: float
    fastest_speed_m_s: float
    fastest_unwoven_m_s: float
    weave_amplitude_m: float
    weave_wavelength_m: float


def plan_job(problem: Problem, options: PlanOptions) -> StrategyResult:
    """Plan the weld job of ``problem`` with the optimal pipeline; see the module docstring.

    Raises:
        ProcessError: the process cannot be welded as asked (the message says why).
        InfeasibleError, StartError, TransitError, ...: from the stages.
    """
    clock: dict[str, float] = {}
    pieces: list[_Piece] = []
    welds: list[_SeamWeld] = []
    count = max(1, len(problem.seams))
    current = None if problem.home is None else np.array(problem.home)
    parts: dict[str, object] = {}
    ik_calls = 0
    servo_errors = [0.0, 0.0]
    for index in range(count):
        sub = problem.seam_problem(index)
        begun = time.perf_counter()
        try:
            ready = started(sub)
        except StartError as error:  # name the seam of the job
            raise StartError(sub, error.candidates, f"seam {index + 1} of {count}") from None
        _add(clock, "start", time.perf_counter() - begun)
        seam_options = PlanOptions(_scaled(options, index, count), options.objective)
        try:
            weld = _seam_weld(ready.problem, ready.path, seam_options, clock)
        except InterpolationError as error:  # Ruckig cannot follow this seam's weld
            raise ProcessError(f"seam {index + 1}: {error}", seam=index) from error
        ik_calls += weld.ik_calls
        servo = weld.parts.get("servo")
        trajectory = weld.servo_path
        if not weld.samples.complete or not isinstance(servo, ServoSamples) or trajectory is None:
            message = f"seam {index + 1} of {count}: {weld.samples.message}"
            path = ready.path if weld.path is None else weld.path
            return _partial(weld, path, message, clock, ik_calls)
        path = ready.path if weld.path is None else weld.path
        begun = time.perf_counter()
        try:
            seam_pieces, row = _seam_phases(ready.problem, index, path, servo, trajectory, weld)
        except ProcessError as error:
            error.seam = index
            raise
        held = [piece for piece in seam_pieces if piece.count]  # no approach: the weld's
        start_q = held[0].q_at(0)
        if current is not None:
            pieces.append(_transit(current, start_q, sub, index, "transit"))
        pieces.extend(seam_pieces)
        current = held[-1].q_at(-1)
        welds.append(row)
        servo_errors = [
            max(servo_errors[0], servo.max_position_error_m or 0.0),
            max(servo_errors[1], servo.max_orientation_error_rad or 0.0),
        ]
        if count == 1:
            parts.update({k: v for k, v in weld.parts.items() if k in ("weld", "nlp", "retimed")})
        _add(clock, "process", time.perf_counter() - begun)
    if problem.home is not None and current is not None:
        pieces.append(_transit(current, np.array(problem.home), problem, count - 1, "transit"))
    pieces = [piece for piece in pieces if piece.count]
    return _assembled(problem, pieces, welds, parts, clock, ik_calls, servo_errors)


def _seam_weld(
    problem: Problem, path: SeamPath, options: PlanOptions, clock: dict[str, float]
) -> StrategyResult:
    """The optimal pipeline's weld of one seam (``problem`` started, along ``path``).

    min_time: where the jerk-limited weld cannot cruise along the whole bead at the NLP's
    speed (the joints' acceleration and jerk over the path's curvature, a weave's above
    all, bound it lower somewhere), the weld is planned again at the fastest speed the
    whole bead holds (objective ``track`` at that speed), so that the bead is welded at
    the speed the plan reports.
    """
    weld = plan_optimal(problem, path, options)
    for stage, seconds in weld.phase_times_s.items():
        _add(clock, stage, seconds)
    summary, trajectory = weld.parts.get("weld"), weld.servo_path
    if not isinstance(summary, WeldSummary) or summary.objective != "min_time":
        return weld
    if trajectory is None or not weld.samples.complete:
        return weld
    cap = _bead_cap(trajectory, _bead_of(path if weld.path is None else weld.path))[0]
    if cap >= float(trajectory.path_speed.max()) * (1 - SPEED_TOLERANCE):
        return weld
    slower = problem.with_values({"seam.speed": cap * (1 - SPEED_TOLERANCE / 2)})
    again = _seam_weld(slower, path, PlanOptions(options.progress, "track"), clock)
    held = again.parts.get("weld")
    if not isinstance(held, WeldSummary):
        return again
    as_asked = dataclasses.replace(  # still the min_time weld the user asked for
        held, objective="min_time", requested_speed_m_s=summary.requested_speed_m_s
    )
    return dataclasses.replace(again, parts={**again.parts, "weld": as_asked})


def _bead_cap(trajectory: ServoTrajectory, bead: tuple[float, float]) -> tuple[float, int]:
    """The lowest speed bound [m/s] of the servo stage's pieces along ``bead`` (start, end)
    [m of the path coordinate], and that piece (inf, -1: none)."""
    edges, bounds = trajectory.piece_arc, trajectory.piece_bounds[:, 0]
    inside = np.flatnonzero((edges[1:] > bead[0] + 1e-12) & (edges[:-1] < bead[1] - 1e-12))
    if not inside.size:
        return math.inf, -1
    k = int(inside[np.argmin(bounds[inside])])
    return float(bounds[k]), k


def _scaled(options: PlanOptions, index: int, count: int) -> Callable[[float], None] | None:
    """The progress callback of seam ``index`` of ``count``, as a share of the whole job."""
    if options.progress is None:
        return None
    report = options.progress

    def progress(fraction: float) -> None:
        report((index + min(max(fraction, 0.0), 1.0)) / count)

    return progress


def _add(clock: dict[str, float], stage: str, seconds: float) -> None:
    clock[stage] = clock.get(stage, 0.0) + seconds


# --------------------------------------------------------------------------- one seam


def _seam_phases(
    problem: Problem,
    index: int,
    path: SeamPath,
    servo: ServoSamples,
    trajectory: ServoTrajectory,
    weld: StrategyResult,
) -> tuple[list[_Piece], _SeamWeld]:
    """approach, dwell, run-in, weld, run-out, dwell, retract of seam ``index``."""
    process, period = problem.process, problem.planner.servo_period
    arc, speed = trajectory.arc, trajectory.path_speed
    start, end = path.bead if isinstance(path, ExtendedPath) else _bead_of(path)
    weld_speed = float(speed.max())
    _require_bead_speed(problem, index, path, servo, trajectory, weld, (start, end))
    ramp_in, ramp_out = _bead_speed(problem, index, path, arc, speed, start, end, weld_speed)
    motion = trajectory.motion
    q0, q1 = (
        motion.materialise(0, 1).q[0],
        motion.materialise(motion.samples - 1, motion.samples).q[0],
    )
    approach = _line_piece(problem, index, "approach", path, 0.0, q0)
    retract = _line_piece(problem, index, "retract", path, path.length, q1)
    pieces = [
        approach,
        _dwell(q0, process.start_dwell, period, index, path, 0.0),
        *_weld_pieces(trajectory, index, path, start, end),
        _dwell(q1, process.end_dwell, period, index, path, path.length),
        retract,
    ]
    weld_time = float(np.count_nonzero((arc >= start) & (arc <= end))) * period
    row = _SeamWeld(
        bead_length_m=end - start,
        bead_at_speed_m=(end - start) - ramp_in - ramp_out,
        ramp_in_m=ramp_in,
        ramp_out_m=ramp_out,
        arc_on_s=process.start_dwell + weld_time + process.end_dwell,
        weld_speed_m_s=weld_speed,
        fastest_speed_m_s=float(weld.parts["weld"].eq4_fastest_speed_m_s),
        fastest_unwoven_m_s=_fastest_unwoven(problem, path, weld),
        **_measured_weave(problem, path, motion, arc, start, end),
    )
    return pieces, row


def _require_bead_speed(
    problem: Problem,
    index: int,
    path: SeamPath,
    servo: ServoSamples,
    trajectory: ServoTrajectory,
    weld: StrategyResult,
    bead: tuple[float, float],
) -> None:
    """ProcessError unless the jerk-limited weld can cruise at the weld speed (track: the
    requested; min_time: the servo trajectory's) along the whole bead ``bead`` (start,
    end) [m of the path coordinate].

    The servo stage bounds the speed along each of its pieces by what the joints'
    acceleration and jerk allow at a cruise over the path's curvature (a weave's above
    all): a bead piece bounded below the weld speed would be welded slower there.
    """
    summary = weld.parts["weld"]
    target = summary.requested_speed_m_s
    if summary.objective == "min_time":  # the speed the servo trajectory welds at
        target = float(trajectory.path_speed.max())
    cap, k = _bead_cap(trajectory, bead)
    if cap >= target * (1 - SPEED_TOLERANCE):
        return
    edges = trajectory.piece_arc
    middle = 0.5 * (edges[k] + edges[k + 1])
    woven = isinstance(path, WovenPath)
    raise ProcessError(
        f"seam {index + 1}: the weld speed {text.speed(target)} cannot be held along the "
        f"bead: at {path.where(middle)} the {_binding_limit(problem, servo, trajectory, k)} "
        f"limit allows at most {text.speed(cap)} along this path (its curvature"
        f"{', the weave' if woven else ''}); lower seam.speed to {text.speed(cap)} or less"
        f"{', the weave amplitude, or lengthen its wavelength' if woven else ''}, or raise "
        "the acceleration and jerk limits",
        fastest=cap,
    )


def _binding_limit(
    problem: Problem, servo: ServoSamples, trajectory: ServoTrajectory, piece: int
) -> str:
    """The joint and limit ("theta2 acceleration") nearest its bound in the servo samples of
    ``piece`` of ``trajectory``."""
    arc, limits = trajectory.arc, problem.limits
    inside = (arc >= trajectory.piece_arc[piece]) & (arc <= trajectory.piece_arc[piece + 1])
    if np.count_nonzero(inside) < 2:
        inside = np.ones(len(arc), dtype=bool)
    qdd = servo.qdd[inside]
    acceleration = np.abs(qdd).max(axis=0) / limits.acceleration
    jerk = np.abs(np.diff(qdd, axis=0)).max(axis=0) / problem.planner.servo_period / limits.jerk
    if acceleration.max() >= jerk.max():
        return f"{JOINT_NAMES[int(np.argmax(acceleration))]} acceleration"
    return f"{JOINT_NAMES[int(np.argmax(jerk))]} jerk"


def _bead_of(path: SeamPath) -> tuple[float, float]:
    """(start, end) of the bead along ``path``'s coordinate: its ends, or an extension's bead."""
    inner = path.inner if isinstance(path, WovenPath) else path
    if isinstance(inner, ExtendedPath):
        return inner.bead
    return 0.0, float(path.length)


def _bead_speed(
    problem: Problem,
    index: int,
    path: SeamPath,
    arc: np.ndarray,
    speed: np.ndarray,
    start: float,
    end: float,
    weld_speed: float,
) -> tuple[float, float]:
    """(ramp_in, ramp_out) [m]: the bead's lengths inside the jerk-limited ramps.

    With a run-in (run-out) the bead must be at speed from its start (to its end).
    Between the ramps the speed must hold; otherwise ProcessError says where.
    """
    process = problem.process
    low = weld_speed * (1 - SPEED_TOLERANCE)
    at_speed = speed >= low
    in_bead = (arc >= start - 1e-12) & (arc <= end + 1e-12)
    reached = arc[at_speed]
    if not reached.size:
        raise ProcessError(f"seam {index + 1}: the weld never reaches its speed")
    first, last = float(reached.min()), float(reached.max())
    if process.run_in > 0 and first > start + 1e-9:
        raise ProcessError(
            f"seam {index + 1}: process.run_in = {process.run_in:g} m is too short to reach the "
            f"weld speed {text.speed(weld_speed)} before the seam start: it is reached "
            f"{text.length(first - start)} after it; make run_in at least "
            f"{math.ceil((first + 1e-4) * 1e4) / 1e4:g} m"
        )
    if process.run_out > 0 and last < end - 1e-9:
        need = path.length - last
        raise ProcessError(
            f"seam {index + 1}: process.run_out = {process.run_out:g} m is too short to stop "
            f"after the seam end at the weld speed {text.speed(weld_speed)}: it slows "
            f"{text.length(end - last)} before it; make run_out at least "
            f"{math.ceil((need + 1e-4) * 1e4) / 1e4:g} m"
        )
    cruise = in_bead & (arc >= first) & (arc <= last)
    slow = cruise & ~at_speed
    if slow.any():
        k = int(np.argmax(slow))
        raise ProcessError(
            f"seam {index + 1}: the weld slows to {text.speed(float(speed[k]))} at "
            f"{path.where(float(arc[k]))}, below the weld speed {text.speed(weld_speed)}: the "
            "joints' acceleration and jerk limits cannot follow the path's curvature there at "
            "that speed (lower seam.speed, or raise those limits)"
        )
    return max(0.0, first - start), max(0.0, end - last)


def _weld_pieces(
    trajectory: ServoTrajectory, index: int, path: SeamPath, start: float, end: float
) -> list[_Piece]:
    """The weld's servo samples split into run-in, weld and run-out by the path coordinate.

    Each piece after the first starts at the last sample of the one before (as every
    piece of the job starts where the one before ended: :func:`_joined` drops that
    shared first sample), so no sample is lost and the time axis runs on.
    """
    arc, motion = trajectory.arc, trajectory.motion
    phases = np.where(arc < start - 1e-12, 1, np.where(arc > end + 1e-12, 2, 0))
    names = ("weld", "run-in", "run-out")
    pieces = []
    edges = np.flatnonzero(np.diff(phases)) + 1
    for begin, stop in zip(np.r_[0, edges], np.r_[edges, len(arc)], strict=True):
        first = max(int(begin) - 1, 0)
        pieces.append(
            _Piece(
                names[int(phases[stop - 1])],
                index,
                arc[first:stop],
                path,
                trajectory.qd_max_abs,  # over the motion: each piece's at most that
                motion,
                first,
                float(trajectory.t[first]),
            )
        )
    return pieces


def _dwell(
    q: np.ndarray, seconds: float, period: float, index: int, path: SeamPath, at: float
) -> _Piece:
    """At rest at ``q`` for ``seconds`` [s] (rounded up to whole periods); none for 0."""
    count = 0 if seconds <= 0 else math.ceil(seconds / period - 1e-9) + 1
    still = np.zeros((count, 6))
    raw = (np.arange(count) * period, np.tile(q, (count, 1)), still, still.copy())
    return _Piece("dwell", index, np.full(count, at), path, np.zeros(6), raw=raw)


def _line_piece(
    problem: Problem, index: int, phase: str, path: SeamPath, at: float, q: np.ndarray
) -> _Piece:
    """The approach to ``path`` at ``at`` (its start) or the retract from it (its end): a
    straight line ``process.approach`` long along the torch axis at the orientation of
    ``q``, time-optimal from rest to rest; an empty piece without an approach."""
    distance = problem.process.approach
    if distance <= 0:
        empty = np.zeros((0, 6))
        raw = (np.zeros(0), np.tile(q, (1, 1))[:0], empty, empty)
        return _Piece(phase, index, np.zeros(0), None, np.zeros(6), raw=raw)
    geometry = problem.geometry
    point, direction = path.position(at), contract_points(geometry, q)["t"]
    rotation = contract_tool_rotation(q)
    make = approach_line if phase == "approach" else retract_line
    line = make(point, direction, distance, rotation)
    arc = np.linspace(0.0, distance, LINE_KNOTS)
    phi = q[2] + q[3] + q[4]
    knots = np.column_stack(
        arm_position_ik(
            ARRAY_OPS,
            geometry,
            np.full(LINE_KNOTS, q[1]),
            np.full(LINE_KNOTS, phi),
            np.full(LINE_KNOTS, q[5]),
            line.position(arc).T,
            np.sign(q[3]),
        )
    )
    _check_line(problem, index, phase, knots, arc)
    limits, period = problem.limits, problem.planner.servo_period
    retimed = retime(arc, knots, limits, LINE_SPEED_CAP)
    servo = interpolate_path(retimed, limits, period, LINE_SPEED_CAP)
    return _Piece(phase, index, servo.arc, line, servo.qd_max_abs, servo.motion)


def _check_line(
    problem: Problem, index: int, phase: str, knots: np.ndarray, arc: np.ndarray
) -> None:
    """The line's knots must be in reach, inside the position limits and regular."""
    limits = problem.limits
    with np.errstate(invalid="ignore"):
        bad = np.isnan(knots).any(axis=1)
        bad |= np.any((knots < limits.position_min) | (knots > limits.position_max), axis=1)
        bad |= np.abs(np.cos(knots[:, 1])) < SINGULAR_TOLERANCE
        bad |= np.abs(np.sin(knots[:, 3])) < SINGULAR_TOLERANCE
    if bad.any():
        k = int(np.argmax(bad))
        where = (
            f"{text.length(arc[k])} along it"
            if phase == "retract"
            else (f"{text.length(arc[-1] - arc[k])} before the seam start")
        )
        raise ProcessError(
            f"seam {index + 1}: the {phase} along the torch axis leaves the reach, the position "
            f"limits or a regular pose {where} (shorten process.approach = "
            f"{problem.process.approach:g} m)"
        )


def _transit(
    start: np.ndarray, goal: np.ndarray, problem: Problem, index: int, label: str
) -> _Piece:
    """A free-space move from ``start`` to ``goal``, at rest at both, within
    :data:`TRANSIT_SHARE` of the velocity and acceleration limits."""
    period, limits = problem.planner.servo_period, problem.limits
    share = dataclasses.replace(
        limits,
        velocity_min=limits.velocity_min * TRANSIT_SHARE,
        velocity_max=limits.velocity_max * TRANSIT_SHARE,
        acceleration=limits.acceleration * TRANSIT_SHARE,
    )
    move = free_move(start, goal, share, period, label=label)
    t = move.t
    if len(t) > 1 and not math.isclose(t[-1] / period, round(t[-1] / period), abs_tol=1e-9):
        t = np.r_[
            t[:-1], math.ceil(t[-1] / period - 1e-9) * period
        ]  # the goal, at rest, on the grid
    raw = (t, move.q, move.qd, move.qdd)
    return _Piece("transit", index, np.zeros(len(t)), None, np.abs(move.qd).max(axis=0), raw=raw)


def _fastest_unwoven(problem: Problem, path: SeamPath, weld: StrategyResult) -> float:
    """The fastest constant speed Eq. 4 allows along the seam without its weave [m/s]."""
    fastest = float(weld.parts["weld"].eq4_fastest_speed_m_s)
    if not isinstance(path, WovenPath):
        return fastest
    reference = reference_path(problem, path.inner, problem.seam.speed)
    return fastest if reference.profile is None else reference.profile.fastest


def _measured_weave(
    problem: Problem,
    path: SeamPath,
    motion: PathMotion,
    arc: np.ndarray,
    start: float,
    end: float,
) -> dict[str, float]:
    """The weave's amplitude and wavelength [m] as the servo trajectory welds it: the TCP's
    offset from the unwoven seam along y_s, measured over the bead (over the whole weld
    path, run-in and run-out too, where the bead is shorter than two periods). Where that
    is too, the largest offset and wavelength 0 (not measurable). 0 and 0 for a
    seam without weave."""
    if not isinstance(path, WovenPath):
        return {"weave_amplitude_m": 0.0, "weave_wavelength_m": 0.0}
    bead = (arc >= start) & (arc <= end)
    wavelength = path.weave.wavelength
    if end - start < 2.0 * wavelength:  # two upward crossings: a whole period between
        bead = np.ones(len(arc), dtype=bool)
    s, rows = arc[bead], np.flatnonzero(bead)
    offset = np.empty(len(rows))
    for begin in range(0, len(rows), BLOCK):  # the servo samples' q, block by block
        block = slice(begin, begin + BLOCK)
        q = motion.at(rows[block]).q
        tcp = contract_points(problem.geometry, q)["tcp"]
        lateral = path.inner.frame(s[block])[1]
        offset[block] = np.sum((tcp - path.inner.position(s[block])) * lateral, axis=1)
    if s[-1] - s[0] < 2.0 * wavelength:
        return {"weave_amplitude_m": float(np.abs(offset).max()), "weave_wavelength_m": 0.0}
    amplitude, measured_wavelength = measured(s - path.origin, offset)
    return {"weave_amplitude_m": amplitude, "weave_wavelength_m": measured_wavelength}


# --------------------------------------------------------------------------- the job


def _joined(pieces: list[_Piece]) -> tuple[list[_Piece], list[float], ServoStore]:
    """The pieces on one time axis: each starts where the previous ended (the previous
    piece's last sample is the next one's first, at rest, so the next drops it); each
    kept piece's offset on the job's time axis [s], and the job's servo samples in their
    exact compact form."""
    kept, offsets = [], []
    offset = 0.0
    for k, piece in enumerate(pieces):
        kept.append(piece.after_first() if k else piece)
        offsets.append(offset)
        offset += piece.duration
    return kept, offsets, _store(kept, offsets)


def _store(pieces: list[_Piece], offsets: list[float]) -> ServoStore:
    """The joined pieces' samples as a :class:`~mwr_opt.servo_store.ServoStore`: a motion's
    samples as a segment of it, a free move's or a dwell's as raw rows, each timed from its
    offset [s] on the job's time axis."""
    motions: list[PathMotion] = []
    segments: list[Segment] = []
    raw: list[tuple[np.ndarray, ...]] = []
    rows = 0
    for piece, offset in zip(pieces, offsets, strict=True):
        count = piece.count
        if count == 0:
            continue
        if piece.motion is None:
            assert piece.raw is not None
            segments.append(Segment(RAW, rows, rows + count, 0.0, offset))
            raw.append(piece.raw)
            rows += count
            continue
        if not any(piece.motion is known for known in motions):
            motions.append(piece.motion)
        number = next(i for i, known in enumerate(motions) if known is piece.motion)
        segments.append(Segment(number, piece.first, piece.first + count, piece.base, offset))
    arrays = [
        np.concatenate([arrays[k] for arrays in raw]) if raw else np.zeros((0, *tail))
        for k, tail in enumerate(((), (6,), (6,), (6,)))
    ]
    return ServoStore(tuple(motions), tuple(segments), *arrays)


def _assembled(
    problem: Problem,
    pieces: list[_Piece],
    welds: list[_SeamWeld],
    parts: dict[str, object],
    clock: dict[str, float],
    ik_calls: int,
    servo_errors: list[float],
) -> StrategyResult:
    """The job's servo samples (as their compact form, not materialised), its Solution
    samples (every ``stride``-th servo sample of each piece and its ends, evaluated from
    the pieces as the store evaluates them) and the job part."""
    kept, offsets, store = _joined(pieces)
    phase = np.concatenate([np.full(p.count, PHASES.index(p.phase), np.int8) for p in kept])
    seam = np.concatenate([np.full(p.count, p.seam, np.int16) for p in kept])
    weld_speeds = [row.weld_speed_m_s for row in welds]
    parts["servo"] = ServoSamples.of_store(
        store,
        np.max([piece.fastest for piece in kept], axis=0),
        peak_speed_m_s=max(weld_speeds),
        max_position_error_m=servo_errors[0],
        max_orientation_error_rad=servo_errors[1],
        phase=phase,
        seam=seam,
    )
    parts["job"] = JobSummary.of(
        welds,
        {
            name: float(np.count_nonzero(phase == code)) * problem.planner.servo_period
            for code, name in enumerate(PHASES)
        },
    )
    stride = max(1, round(problem.planner.step / problem.planner.servo_period))
    columns: list[list[np.ndarray]] = [[], [], [], []]
    sample_pieces, arcs = [], []
    stop = 0
    for piece, offset in zip(kept, offsets, strict=True):
        chosen = np.unique(np.r_[np.arange(0, piece.count, stride), piece.count - 1])
        t, q, qd, qdd = piece.rows(chosen)
        for column, values in zip(columns, (t + offset, q, qd, qdd), strict=True):
            column.append(values)
        arcs.append(piece.arc[chosen])
        stop += len(chosen)
        sample_pieces.append(SamplePiece(stop, piece.phase, piece.path))
    samples = TrackedPath(
        t=np.concatenate(columns[0]),
        q=np.vstack(columns[1]),
        qd=np.vstack(columns[2]),
        qdd=np.vstack(columns[3]),
        ik_used=np.zeros(stop, dtype=bool),
        corrections=Corrections.none(),
        status=PlanStatus.COMPLETE,
        message="",
    )
    return StrategyResult(
        samples,
        np.concatenate(arcs),
        ik_calls,
        clock,
        parts,
        pieces=tuple(sample_pieces),
    )


def _partial(
    weld: StrategyResult,
    path: SeamPath,
    message: str,
    clock: dict[str, float],
    ik_calls: int,
) -> StrategyResult:
    """A job that stopped at a seam: that seam's valid part, and why (the seams before it are
    planned but not kept: a job is executed whole or not at all)."""
    stopped = dataclasses.replace(weld.samples, message=message)
    return StrategyResult(stopped, weld.arc, ik_calls, clock, {}, path)
