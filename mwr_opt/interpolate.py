"""Jerk-limited interpolation of the weld with Ruckig, sampled at the servo period.

Ruckig plans the motion in the **path coordinate** σ (arc length along the
seam, the retimed path's own parameter), piece by piece. σ's velocity,
acceleration and jerk bounds come from the joints' limits at every grid point
(``v_i / |q_i'(σ)|`` and alike, with a safety factor for the curvature terms;
the speed also at most what the curvature terms of a cruise allow, and the
weld speed as a cap). The path is split where these bounds change (at most
``MOST_PIECES`` pieces), each piece keeps the tightest bounds inside it, and
the pieces meet at junction speeds that every piece can reach within its
length, with zero path acceleration at the junctions and σ̇ ≥ 0 throughout.
A low bound at one place of the seam therefore slows only its piece, not the
whole weld (one motion under the tightest bounds of the whole path made
long_seam_y at min_time twice as slow as TOPP-RA's retiming). The joints
follow by the chain rule, ``q̇ = q'·σ̇``, ``q̈ = q''·σ̇² + q'·σ̈``, so every
servo sample lies on the path and keeps the torch orientation (the spline
preserves the linear invariants of the knots). Interpolating each joint and
each step on its own, as first built, let the TCP leave the seam by up to
3 mm wherever the jerk limit stretched a step (docs/pipeline.md). This
replaces the paper's polynomial interpolation of step (4); the ``ik``
strategy keeps its quintics (:meth:`mwr_opt.solution.Solution.interpolate`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from mwr_opt.errors import InputError, MwrError
from mwr_opt.feasibility import speed_profile, velocity_use
from mwr_opt.problem import Limits
from mwr_opt.retime import Retimed
from mwr_opt.servo_kernel import Extremes
from mwr_opt.servo_store import MotionBlock, PathMotion, PathState, SampleObserver

__all__ = [
    "MAX_SERVO_SAMPLES",
    "MOST_PIECES",
    "InterpolationError",
    "ServoTrajectory",
    "interpolate_path",
    "rest_to_rest_duration",
]

SAFETY = 0.9
"""Fraction of the joint limits mapped onto σ; the rest covers the curvature terms q''·σ̇²."""

CRUISE = 0.999
"""σ̇ bound: this fraction of the speed at which a cruise's q''·σ̇² or q'''·σ̇³ meets a limit."""

CURVATURE_SHARE = 0.9
"""Most of a joint limit the curvature terms keep where the tightening lowers σ̈ or σ⃛ bounds."""

MAX_SERVO_SAMPLES = 10_000_000
"""Most servo samples of one trajectory (a 20 m seam at 8 mm/s has 2.5 M; ~150 bytes each)."""

MOST_PIECES = 50
"""Most pieces with their own σ bounds; each is at least 1/MOST_PIECES of the path long."""

PIECE_TOLERANCE = 0.1
"""Relative spread of σ's bounds up to which a piece grows beyond its least length."""

_UNBOUNDED = 1e6
_TIGHTENINGS = 12
_REPLANS = 50
_LOWERING = 0.99
"""Factor on a junction speed Ruckig found no motion for (then planned again)."""
_PRECISION = 1e-12
"""Relative miss of a piece's end state beyond which the junctions would not chain (jerk)."""
_BLOCK = 8192
"""Servo samples evaluated and checked at once (their temporaries: a few MB, cache-sized)."""


class InterpolationError(MwrError):
    """Ruckig found no motion along the path (the piece and the reason are in the message)."""


@dataclass(frozen=True)
class ServoTrajectory:
    """Servo samples every ``period`` [s], held as their exact compact form ``motion``.

    motion: the samples' exact compact form (:class:`~mwr_opt.servo_store.PathMotion`:
    Ruckig's phases and the path's spline, from which any block of samples is
    evaluated); samples: their count S; duration: Ruckig's duration of the weld [s]
    (the last sample holds the end); compute_time_s: time spent in Ruckig and the
    checks. What the limit check found at every sample: excess (3,) the largest
    ratio to its limit of a joint velocity, acceleration and jerk (jerk by
    differences of consecutive q̈); qd_max_abs (6,) the largest |q̇| of each joint;
    peak_path_speed the largest σ̇ [m/s]. The K pieces Ruckig planned: piece_t
    (K+1,) their start times and the end [s], piece_arc (K+1,) σ there [m],
    piece_speed (K+1,) σ̇ there [m/s] (0 at both ends; σ̈ is 0 at every junction),
    piece_bounds (K, 3) each piece's bound on σ̇, σ̈, σ⃛ [m/s, m/s², m/s³],
    trajectories: Ruckig's trajectory of each piece. observed: what watched the samples
    as they were checked (``interpolate_path``'s ``observer``), or None.

    The arrays t (S,), arc (S,) σ [m], path_speed (S,) σ̇ [m/s] (24 bytes a sample)
    and q, qd, qdd (S, 6) (144 bytes a sample) are materialised from ``motion`` on
    first access, each group at once; the plan itself reads them block by block
    (:meth:`blocks`).
    """

    period: float
    samples: int
    duration: float
    compute_time_s: float
    excess: np.ndarray
    qd_max_abs: np.ndarray
    peak_path_speed: float
    piece_t: np.ndarray
    piece_arc: np.ndarray
    piece_speed: np.ndarray
    piece_bounds: np.ndarray
    trajectories: tuple[Trajectory, ...]
    motion: PathMotion
    observed: SampleObserver | None = None

    def path_state(self, times: np.ndarray) -> tuple[np.ndarray, ...]:
        """σ [m], σ̇ [m/s], σ̈ [m/s²], σ⃛ [m/s³], each (S,), at ``times`` (S,) [s].

        After the end, the path holds its end at rest.
        """
        return self.motion.path_state(times)

    def blocks(self) -> Iterator[MotionBlock]:
        """The samples in consecutive blocks (:meth:`PathMotion.materialise`)."""
        for start, stop in self.motion.blocks(_BLOCK):
            yield self.motion.materialise(start, stop)

    @cached_property
    def _state(self) -> PathState:
        return self.motion.state(0, self.samples)

    @cached_property
    def _joints(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        block = self.motion.materialise(0, self.samples)
        return block.q, block.qd, block.qdd

    @property
    def t(self) -> np.ndarray:
        """(S,) sample times [s] (materialised on first access, with arc and path_speed)."""
        return self._state.t

    @property
    def arc(self) -> np.ndarray:
        """(S,) σ of each sample [m] (materialised on first access)."""
        return self._state.arc

    @property
    def path_speed(self) -> np.ndarray:
        """(S,) σ̇ of each sample [m/s] (materialised on first access)."""
        return self._state.path_speed

    @property
    def q(self) -> np.ndarray:
        """(S, 6) [m, rad] (materialised on first access, with qd and qdd)."""
        return self._joints[0]

    @property
    def qd(self) -> np.ndarray:
        """(S, 6) [m/s, rad/s] (materialised on first access)."""
        return self._joints[1]

    @property
    def qdd(self) -> np.ndarray:
        """(S, 6) [m/s², rad/s²] (materialised on first access)."""
        return self._joints[2]


def rest_to_rest_duration(length: float, speed: float, acceleration: float, jerk: float) -> float:
    """The shortest motion [s] over ``length`` [m] from rest to rest in one coordinate.

    Under bounds on the speed [m/s], acceleration [m/s²] and jerk [m/s³]: the
    time-optimal jerk-limited profile (what Ruckig plans for one motion). A ramp
    from rest to the speed v takes v/a + a/j when it reaches the acceleration
    bound (v ≥ a²/j), else 2·√(v/j), and covers half of v times its time; a
    length too short for the ramps to reach the speed bound peaks lower.
    """

    def ramp(peak: float) -> float:
        if peak * jerk >= acceleration**2:
            return peak / acceleration + acceleration / jerk
        return 2.0 * math.sqrt(peak / jerk)

    if length >= speed * ramp(speed):  # up, cruise, down
        return length / speed + ramp(speed)
    # no cruise: the two ramps to the peak v cover the length, v·ramp(v) = length
    if length <= 2.0 * acceleration**3 / jerk**2:  # the peak needs no constant acceleration
        peak = (length * math.sqrt(jerk) / 2.0) ** (2.0 / 3.0)
    else:  # v²/a + v·a/j = length
        ratio = acceleration / jerk
        peak = acceleration / 2.0 * (math.sqrt(ratio**2 + 4.0 * length / acceleration) - ratio)
    return 2.0 * ramp(peak)


def _path_limits(
    arc: np.ndarray, first: np.ndarray, second: np.ndarray, limits: Limits, speed_cap: float
) -> np.ndarray:
    """σ's velocity, acceleration and jerk bounds (N, 3) at the grid points arc (N,) [m].

    From q'(σ) and q''(σ) (N, 6) there: the velocity bound is Eq. 4 with q' as
    the rates per unit speed, and at most the speed at which the curvature
    terms of a cruise (σ̈ = 0: q̈ = q''·σ̇², q⃛ = q'''·σ̇³) reach the limits.
    """
    rest = np.zeros(len(first))
    fastest = speed_profile(rest, rest, first, limits.velocity_min, limits.velocity_max).upper
    third = _third(arc, second)
    third = np.maximum(np.vstack([third[:1], third]), np.vstack([third, third[-1:]]))
    with np.errstate(divide="ignore", over="ignore"):  # a joint at rest: no bound (inf)
        scale = 1.0 / np.abs(first)
        cruise = np.minimum(
            np.sqrt(limits.acceleration / np.abs(second)), np.cbrt(limits.jerk / third)
        ).min(axis=1)
        a = SAFETY * (limits.acceleration * scale).min(axis=1)
        j = SAFETY * (limits.jerk * scale).min(axis=1)
    v = np.minimum(np.minimum(SAFETY * fastest, CRUISE * cruise), speed_cap)
    return np.minimum(np.column_stack([v, a, j]), _UNBOUNDED)


def _third(arc: np.ndarray, second: np.ndarray) -> np.ndarray:
    """|q'''| (N−1, 6) between the grid points arc (N,) [m] from q'' (N, 6) at them.

    The path is a cubic spline: q'' is linear between its knots, q''' constant.
    """
    return np.abs(np.diff(second, axis=0)) / np.diff(arc)[:, None]


def interpolate_path(
    retimed: Retimed,
    limits: Limits,
    period: float,
    speed_cap: float,
    most_pieces: int = MOST_PIECES,
    observer: Callable[[], SampleObserver] | None = None,
) -> ServoTrajectory:
    """The weld from rest to rest along the retimed path, jerk-limited, sampled every ``period``.

    σ's bounds at the grid points split the path into at most
    ``most_pieces`` pieces (``most_pieces=1``: one motion under the tightest
    bounds of the whole path); a junction inside a speed ramp is left out
    where that makes the weld shorter. Ruckig plans each piece. The samples
    are then checked joint by joint, curvature terms included; where a limit
    is passed, the bounds of that piece are tightened by the excess and the
    motion planned again (at most ``_TIGHTENINGS`` times). ``observer`` makes a
    :class:`~mwr_opt.servo_store.SampleObserver` for each sampling; it sees every block
    of samples as the check evaluates them, and the one of the samples returned is the
    trajectory's ``observed`` (what the plan reports of them, without a second pass).

    Raises:
        InputError: ``most_pieces`` is below 1.
        InterpolationError: Ruckig finds no trajectory, or the limits still do
            not hold after tightening.
    """
    if most_pieces < 1:
        raise InputError("most_pieces", most_pieces, "an integer of at least 1")
    started = time.perf_counter()
    arc = retimed.arc
    first, second = retimed.path(arc, 1)[:, :6], retimed.path(arc, 2)[:, :6]
    bounds = _path_limits(arc, first, second, limits, speed_cap)
    if not np.all(bounds[:, 0] > 0):
        raise _one_sided()
    planner = _Planner()
    edges = _merged(arc, bounds, _split(arc, bounds, most_pieces), planner)
    piece_bounds = _piece_bounds(bounds, edges)
    for _ in range(_TIGHTENINGS):
        watcher = observer() if observer is not None else None
        servo = _sample(retimed, period, arc[edges], piece_bounds, planner, limits, watcher)
        excess = servo.excess
        if not np.isfinite(excess[0]):
            raise _one_sided()
        if excess.max() <= 1.0:
            return dataclasses.replace(servo, compute_time_s=time.perf_counter() - started)
        ratios = _excess_at(_rate_blocks(servo.motion), servo.samples, limits, period)
        piece_bounds = _tightened(retimed, servo, ratios, limits)
    raise InterpolationError(
        "the joint limits still do not hold along the path after tightening the path "
        f"bounds {_TIGHTENINGS} times (largest ratio to the velocity/acceleration/jerk "
        f"limits: {np.round(excess, 4)}); a lower weld speed (objective 'track' with a lower "
        "seam.speed, where 'min_time' chose it) or higher acceleration and jerk limits leave "
        "Ruckig more room"
    )


def _one_sided() -> InterpolationError:
    return InterpolationError(
        "the retimed path moves a joint against a one-sided velocity limit "
        "(velocity_min >= 0 or velocity_max <= 0); no speed along it keeps that limit"
    )


def _split(arc: np.ndarray, bounds: np.ndarray, most: int) -> np.ndarray:
    """Grid indices (K+1,) of the piece edges, 0 first and N−1 last, K ≤ ``most``.

    A piece grows along the grid (arc (N,) [m]) at least to 1/``most`` of the
    path and further while σ's bounds (N, 3) inside it stay within
    ``PIECE_TOLERANCE`` of each other; the remainder shorter than that least
    length joins the last piece.
    """
    least = (arc[-1] - arc[0]) / most
    spread = np.log1p(PIECE_TOLERANCE)
    logs = np.log(bounds)
    last = len(arc) - 1
    edges = [0]
    while edges[-1] < last:
        start = edges[-1]
        window = logs[start:]
        wide = np.any(np.maximum.accumulate(window) - np.minimum.accumulate(window) > spread, 1)
        similar = start + (int(np.argmax(wide)) - 1 if wide.any() else last - start)
        long_enough = int(np.searchsorted(arc, arc[start] + least))
        end = max(similar, long_enough, start + 1)
        edges.append(last if end >= last or arc[last] - arc[end] < least else end)
    return np.array(edges)


def _piece_bounds(bounds: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The tightest of the grid bounds (N, 3) over each piece, both edges included (K, 3)."""
    inner = np.minimum.reduceat(bounds, edges[:-1], axis=0)
    return np.minimum(inner, bounds[edges[1:]])


def _reachable(speed: float, length: float, acceleration: float, jerk: float) -> float:
    """The fastest σ̇ [m/s] a monotone ramp from σ̇ = ``speed`` reaches within ``length`` [m].

    At rest acceleration at both ends, a speed change Δv takes T = 2·√(Δv/j)
    for Δv ≤ a²/j and T = Δv/a + a/j above, over the distance (2v + Δv)/2 · T
    (the profile is symmetric, so braking from that speed back to ``speed``
    over the same length works too). Solved for Δv: a cubic in √Δv, else a
    quadratic. Ruckig may reach a little more by slowing down first; these
    speeds are always feasible.
    """
    p = 2.0 * speed
    change = _cubic_root(p, length * np.sqrt(jerk)) ** 2
    if change > acceleration**2 / jerk:
        b = p * jerk + acceleration**2
        c = p * acceleration**2 - 2 * length * acceleration * jerk
        change = -2 * c / (b + np.sqrt(b**2 - 4 * jerk * c))
    return float(speed + change)


def _cubic_root(p: float, q: float) -> float:
    """The real root of x³ + p·x = q for p, q ≥ 0, without overflow or cancellation."""
    if 4 * p**3 > 27 * q**2:  # the hyperbolic form (its argument is below 1 here)
        return float(2 * np.sqrt(p / 3) * np.sinh(np.arcsinh(1.5 * q / p * np.sqrt(3 / p)) / 3))
    u = np.cbrt(q / 2 + np.sqrt(q**2 / 4 + p**3 / 27))  # Cardano: u − p/(3u) keeps ≥ 44 % of u
    return float(u - p / (3 * u)) if u > 0 else 0.0


def _junction_speeds(lengths: np.ndarray, bounds: np.ndarray, caps: np.ndarray) -> np.ndarray:
    """σ̇ (K+1,) at the piece edges: at most ``caps`` (K+1,), reachable in every piece.

    lengths (K,) [m], bounds (K, 3); a forward pass lowers each speed to what
    the piece before can accelerate to, a backward pass to what the piece
    after can brake from.
    """
    speeds = caps.astype(float)
    for k in range(len(lengths)):
        reach = _reachable(speeds[k], lengths[k], bounds[k, 1], bounds[k, 2])
        speeds[k + 1] = min(speeds[k + 1], reach)
    for k in reversed(range(len(lengths))):
        reach = _reachable(speeds[k + 1], lengths[k], bounds[k, 1], bounds[k, 2])
        speeds[k] = min(speeds[k], reach)
    return speeds


class _Planner:
    """Ruckig for the pieces; each distinct piece (ends, speeds, bounds) is planned once."""

    def __init__(self) -> None:
        self._otg, self._parameters = Ruckig(1), InputParameter(1)
        self._planned: dict[tuple[float, ...], Trajectory | str] = {}

    def plan(
        self, piece_arc: np.ndarray, bounds: np.ndarray
    ) -> tuple[list[Trajectory], np.ndarray]:
        """One trajectory per piece (edges piece_arc (K+1,) [m], bounds (K, 3)) and σ̇ (K+1,).

        Where Ruckig finds no motion for a piece, the faster of its two
        junction speeds is lowered by ``_LOWERING`` and the speeds chosen again.

        Raises:
            InterpolationError: no motion even from rest to rest, or after ``_REPLANS`` tries.
        """
        caps = np.concatenate([[0.0], np.minimum(bounds[:-1, 0], bounds[1:, 0]), [0.0]])
        for _ in range(_REPLANS):
            speeds = _junction_speeds(np.diff(piece_arc), bounds, caps)
            trajectories: list[Trajectory] = []
            for k in range(len(bounds)):
                planned = self._piece(piece_arc[k : k + 2], speeds[k : k + 2], bounds[k])
                if isinstance(planned, str):
                    break
                trajectories.append(planned)
            else:
                return trajectories, speeds
            faster = k if speeds[k] > speeds[k + 1] else k + 1
            if speeds[faster] == 0.0:
                raise InterpolationError(
                    f"Ruckig found no trajectory along the path from σ = {piece_arc[k]:.6g} m "
                    f"to {piece_arc[k + 1]:.6g} m from rest to rest: {planned}"
                )
            caps[faster] = speeds[faster] * _LOWERING
        raise InterpolationError(
            f"Ruckig found no trajectory along the path from σ = {piece_arc[k]:.6g} m to "
            f"{piece_arc[k + 1]:.6g} m after lowering its junction speeds {_REPLANS} times: "
            f"{planned}"
        )

    def duration(self, piece_arc: np.ndarray, bounds: np.ndarray) -> float:
        """The planned duration [s] of the pieces (as :meth:`plan`), inf where none is found."""
        try:
            trajectories, _ = self.plan(piece_arc, bounds)
        except InterpolationError:
            return np.inf
        return float(sum(trajectory.duration for trajectory in trajectories))

    def _piece(self, arc: np.ndarray, speed: np.ndarray, bounds: np.ndarray) -> Trajectory | str:
        """Ruckig from (arc[0], speed[0], 0) to (arc[1], speed[1], 0) under ``bounds`` (3,), σ̇ ≥ 0.

        Returns the trajectory, or Ruckig's reason when it found none.
        """
        key = (*arc, *speed, *bounds)
        if key not in self._planned:
            self._planned[key] = self._calculate(arc, speed, bounds)
        return self._planned[key]

    def _calculate(
        self, arc: np.ndarray, speed: np.ndarray, bounds: np.ndarray
    ) -> Trajectory | str:
        parameters = self._parameters
        parameters.current_position = [float(arc[0])]
        parameters.current_velocity = [float(speed[0])]
        parameters.current_acceleration = [0.0]
        parameters.target_position = [float(arc[1])]
        parameters.target_velocity = [float(speed[1])]
        parameters.target_acceleration = [0.0]
        parameters.max_velocity = [float(bounds[0])]
        parameters.min_velocity = [0.0]
        parameters.max_acceleration = [float(bounds[1])]
        parameters.max_jerk = [float(bounds[2])]
        trajectory = Trajectory(1)
        try:
            result = self._otg.calculate(parameters, trajectory)
        except RuckigError as error:
            return str(error)
        if result not in (Result.Working, Result.Finished):
            return result.name
        profile = trajectory.profiles[0][0]
        end = np.array([profile.p[-1], profile.v[-1], profile.a[-1]])
        if np.any(np.abs(end - [arc[1], speed[1], 0.0]) > _PRECISION * max(1.0, abs(arc[1]))):
            return f"the motion ends at (σ, σ̇, σ̈) = {end}, not at ({arc[1]}, {speed[1]}, 0)"
        return trajectory


def _merged(
    arc: np.ndarray, bounds: np.ndarray, edges: np.ndarray, planner: _Planner
) -> np.ndarray:
    """The piece edges (K+1,) into arc (N,) without the junctions that only slow the weld.

    A junction whose speed is below both pieces' speed bounds lies in a ramp,
    which must pass it at zero path acceleration; without it the two pieces
    are one under the tighter of their bounds (N, 3). Each such junction is
    left out if the planned weld gets shorter.
    """
    piece_bounds = _piece_bounds(bounds, edges)
    trajectories, speeds = planner.plan(arc[edges], piece_bounds)
    best = sum(trajectory.duration for trajectory in trajectories)
    caps = np.minimum(piece_bounds[:-1, 0], piece_bounds[1:, 0])
    for junction in edges[1:-1][speeds[1:-1] < caps * (1 - 1e-9)]:
        trial = edges[edges != junction]
        duration = planner.duration(arc[trial], _piece_bounds(bounds, trial))
        if duration < best:
            edges, best = trial, duration
    return edges


def _rate_blocks(motion: PathMotion) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """q̇, q̈ (B, 6) of the motion's samples in consecutive blocks of ``_BLOCK``."""
    for start, stop in motion.blocks(_BLOCK):
        block = motion.materialise(start, stop)
        yield block.qd, block.qdd


@dataclass(frozen=True)
class _Checked:
    """What :func:`_checked` found: excess (3,) the largest ratios to the velocity,
    acceleration and jerk limits; qd_max_abs (6,) the largest |q̇| of each joint."""

    excess: np.ndarray
    qd_max_abs: np.ndarray


def _checked(extremes: Extremes, limits: Limits, period: float) -> _Checked:
    """The largest ratios to the limits, and |q̇|, of samples whose rates' extremes these are.

    The maxima of :func:`_excess_at`, exactly: each ratio is monotone in the rate on
    either side of 0 (:func:`~mwr_opt.feasibility.velocity_use`, |q̈|/a, |Δq̈|/T/j),
    so its largest value over the samples is its value at a joint's largest or
    smallest rate, and only those extremes are kept.
    """
    high, low = extremes.high, extremes.low
    seen = ~(np.isinf(high[:, 0]) & (high[:, 0] < 0))  # rows with samples (pairs for the jerk)
    high, low = np.where(seen[:, None], high, 0.0), np.where(seen[:, None], low, 0.0)
    largest = np.maximum(np.abs(high), np.abs(low))
    rates = np.vstack([high[0], low[0]])
    velocity = velocity_use(rates, limits.velocity_min, limits.velocity_max).max()
    acceleration = (largest[1] / limits.acceleration).max()
    jerk = (largest[2] / period / limits.jerk).max()
    return _Checked(np.array([velocity, acceleration, jerk]), largest[0])


def _excess_at(
    rates: Iterable[tuple[np.ndarray, np.ndarray]], count: int, limits: Limits, period: float
) -> np.ndarray:
    """Ratio to its limit (S, 3) of the largest joint velocity, acceleration, jerk at each sample.

    rates: q̇, q̈ (B, 6) of consecutive blocks of the ``count`` samples. The jerk
    between two samples (a difference) counts at both, across block edges too.
    """
    ratios = np.zeros((count, 3))
    between = np.zeros(max(count - 1, 0))
    start = 0
    previous: np.ndarray | None = None
    for qd, qdd in rates:
        block = slice(start, start + len(qd))
        ratios[block, 0] = _largest(velocity_use(qd, limits.velocity_min, limits.velocity_max))
        ratios[block, 1] = _largest(np.abs(qdd) / limits.acceleration)
        ahead = qdd if previous is None else np.vstack([previous, qdd])
        first = start if previous is None else start - 1
        between[first : first + len(ahead) - 1] = _largest(
            np.abs(np.diff(ahead, axis=0)) / period / limits.jerk
        )
        previous = qdd[-1:] if len(qdd) else previous
        start = block.stop
    ratios[:-1, 2] = between
    ratios[1:, 2] = np.maximum(ratios[1:, 2], between)
    return ratios


def _largest(ratios: np.ndarray) -> np.ndarray:
    """Row maxima (S,) of (S, 6), column by column (numpy reduces a short last axis slowly)."""
    return np.maximum.reduce([ratios[:, i] for i in range(ratios.shape[1])])


def _tightened(
    retimed: Retimed,
    servo: ServoTrajectory,
    excess: np.ndarray,
    limits: Limits,
) -> np.ndarray:
    """The pieces' bounds (K, 3) lowered where a sample inside passes a limit.

    A joint's acceleration q''·σ̇² + q'·σ̈ and jerk q'''·σ̇³ + 3·q''·σ̇·σ̈ + q'·σ⃛
    have a curvature part, which only a lower speed reduces, and a ramp part,
    which σ's acceleration or jerk bound reduces. Lowering those costs little
    time (the speed changes a little at a junction, or at the ends), so they
    take the excess (S, 3) while the curvature part stays within
    ``CURVATURE_SHARE`` of the limit; beyond, the speed comes down as well.
    """
    arc = retimed.arc
    over = np.flatnonzero(excess.max(axis=1) > 1.0)
    state = servo.motion.state_of(over)
    s = state.arc
    cell = np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(arc) - 2)
    first, second = np.abs(retimed.path(s, 1)[:, :6]), np.abs(retimed.path(s, 2)[:, :6])
    third = _third(arc, retimed.path(arc, 2)[:, :6])[cell]
    v, a, j = (np.abs(x[:, None]) for x in servo.path_state(state.t)[1:])
    speed_a, ramp_a = _shares(second * v**2, first * a, limits.acceleration, excess[over, 1], 2)
    speed_j, ramp_j = _shares(
        third * v**3 + 3 * second * v * a, first * j, limits.jerk, excess[over, 2], 3
    )
    speed = np.max([excess[over, 0], speed_a, speed_j], axis=0)
    factor = np.maximum(np.column_stack([speed, ramp_a, ramp_j]), 1.0)
    piece = _piece_index(servo.piece_t, state.t)
    lowered = np.where(factor > 1.0, servo.piece_bounds[piece] / factor * (1 - 1e-3), np.inf)
    tightened = servo.piece_bounds.copy()
    np.minimum.at(tightened, piece, lowered)
    return tightened


def _shares(
    curvature: np.ndarray, ramp: np.ndarray, limit: np.ndarray, excess: np.ndarray, power: int
) -> tuple[np.ndarray, np.ndarray]:
    """Factors (M,), (M,) on σ's speed bound and on its acceleration or jerk bound.

    curvature, ramp: (M, 6) magnitudes of the two parts of each joint's
    acceleration or jerk [rad/s², rad/s³]; limit (6,); excess (M,) the
    measured largest ratio to the limit, to which the parts are scaled; the
    curvature part falls with σ̇ to the ``power``.
    """
    k, r = curvature / limit, ramp / limit
    total = (k + r).max(axis=1, keepdims=True)
    known = total > 0
    scale = excess[:, None] / np.where(known, total, 1.0)
    k, r = np.where(known, k * scale, excess[:, None]), np.where(known, r * scale, 0.0)
    within = k <= CURVATURE_SHARE
    speed = np.where(within, 1.0, (k / CURVATURE_SHARE) ** (1 / power))
    ramp_factor = r / (1 - np.minimum(k, CURVATURE_SHARE))
    return speed.max(axis=1), ramp_factor.max(axis=1)


def _piece_index(piece_t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The piece (S,) each time falls into, from the piece start times and end (K+1,) [s]."""
    return np.clip(np.searchsorted(piece_t, times, side="right") - 1, 0, len(piece_t) - 2)


def _phase_table(trajectories: Sequence[Trajectory], piece_t: np.ndarray) -> np.ndarray:
    """The constant-jerk phases (P, 5) of consecutive 1-DOF Ruckig trajectories.

    Piece k starts at piece_t[k] (K+1,) [s]. Ruckig's profile is seven phases
    of constant jerk with the state at each phase start, from any start state;
    where that state is outside the limits, a brake pre-profile of two such
    phases comes first (``Profile.brake``; the ``accel`` post-profile exists
    only for a target acceleration outside the limits, and the targets here
    have none). Each row: start time [s], jerk, σ, σ̇, σ̈ at the start
    (:mod:`mwr_opt.servo_kernel` evaluates them for all the servo samples at once
    instead of one ``at_time`` call per sample); phases of zero duration are left
    out.
    """
    rows = []
    for trajectory in trajectories:
        profile = trajectory.profiles[0][0]
        brake = profile.brake
        rows.append(
            [
                [*brake.t, *profile.t],
                [*brake.j, *profile.j],
                [*brake.p, *profile.p[:7]],
                [*brake.v, *profile.v[:7]],
                [*brake.a, *profile.a[:7]],
            ]
        )
    table = np.array(rows)  # (K, 5, 9): duration, jerk, start state of each phase
    durations = table[:, 0]
    keep = durations > 0
    starts = (piece_t[:-1, None] + np.cumsum(durations, axis=1) - durations)[keep]
    return np.column_stack([starts, *(table[:, i][keep] for i in range(1, 5))])


def _sample(
    retimed: Retimed,
    period: float,
    piece_arc: np.ndarray,
    bounds: np.ndarray,
    planner: _Planner,
    limits: Limits,
    observer: SampleObserver | None = None,
) -> ServoTrajectory:
    """Ruckig in σ, piece k from piece_arc[k] to [k+1] (K+1,) [m] under bounds[k] (K, 3), sampled.

    The samples lie every ``period`` across the piece boundaries; they are checked
    against ``limits`` block by block (each block also given to ``observer``) and kept
    as their compact form.
    """
    trajectories, speeds = planner.plan(piece_arc, bounds)
    piece_t = np.concatenate([[0.0], np.cumsum([t.duration for t in trajectories])])
    duration = float(piece_t[-1])
    if duration / period > MAX_SERVO_SAMPLES:
        raise InterpolationError(
            f"the jerk-limited weld takes {duration:.6g} s: {duration / period:.3g} servo "
            f"samples at the servo period {period:g} s, more than {MAX_SERVO_SAMPLES} (raise "
            "planner.servo_period, or the acceleration and jerk limits)"
        )
    motion = PathMotion.of(period, duration, _phase_table(trajectories, piece_t), retimed.path.cspl)
    peak = 0.0

    extremes = Extremes()
    for start, stop in motion.blocks(_BLOCK):
        block = motion.materialise(start, stop, extremes)
        peak = max(peak, float(block.path_speed.max()))
        if observer is not None:
            observer.add(block.state, block.q)
    checked = _checked(extremes, limits, period)
    return ServoTrajectory(
        period=period,
        samples=motion.samples,
        duration=duration,
        compute_time_s=0.0,
        excess=checked.excess,
        qd_max_abs=checked.qd_max_abs,
        peak_path_speed=peak,
        piece_t=piece_t,
        piece_arc=piece_arc,
        piece_speed=speeds,
        piece_bounds=bounds,
        trajectories=tuple(trajectories),
        motion=motion,
        observed=observer,
    )
