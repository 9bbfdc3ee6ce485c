"""Time-optimal retiming of a joint path with TOPP-RA: velocity, acceleration, TCP speed.

The path is given by configurations at arc lengths σ along the seam. TOPP-RA
finds the fastest path velocity σ̇(σ) that keeps every joint inside its
velocity and acceleration limits, starting and ending at rest. The weld speed
cap enters as a seventh path coordinate equal to σ itself, with velocity limit
= the cap: since the seam is straight, σ̇ *is* the TCP speed, so the weld
section runs at the cap and the ramps at both ends are time-optimal.

Where the cap binds along the middle of the path (the bundled problems: the
joints could go 174 times faster on the paper seam), TOPP-RA runs on the two
ends only, and the cruise between them, where its forward pass would give every
grid point the same squared speed, is written in closed form; the checks that
make it so are in :func:`_cruise_split`, which falls back to the whole grid
when one fails. The answer is whole-grid TOPP-RA's (tests/test_retime.py).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass

import numpy as np

from mwr_opt.coordinates import JOINT_NAMES, JOINT_UNITS
from mwr_opt.deferred import pyplot_deferred
from mwr_opt.errors import MwrError
from mwr_opt.problem import Limits

with pyplot_deferred():  # toppra imports pyplot for its plotting helpers only
    import toppra
    import toppra.algorithm
    import toppra.constraint

__all__ = ["RetimeError", "Retimed", "require_rest", "retime"]

SAFETY = 0.98
"""Fraction of the limits TOPP-RA plans with, so discretisation stays inside them."""

TCP_ACCELERATION = 1.0
"""Path acceleration bound [m/s²] of the TCP coordinate; the joints' limits bind first."""

_SUFFIX_REACHED = 1e-12
"""Relative shortfall allowed of TOPP-RA's controllable speed² at the stop ramp's first
point below the cap's: smaller, and the ramp starts inside the cruise."""


class RetimeError(MwrError):
    """TOPP-RA found no feasible parametrisation of the path."""


@dataclass(frozen=True)
class Retimed:
    """A time-parametrised path, at the path's own samples (the TOPP-RA grid points).

    t: (N,) [s]; arc: (N,) [m]; path_speed: (N,) σ̇ [m/s] (the TCP speed);
    path_acceleration: (N,) σ̈ [m/s²] of the segment starting at each point
    (zero at both ends, at rest); q, qd, qdd: (N, 6) [m, rad, /s, /s²];
    path: the cubic spline q(σ) (7 coordinates, the last is σ itself);
    solve_time_s: TOPP-RA time (the whole retiming); toppra_points: the grid
    points TOPP-RA ran on, over all its runs (N on the whole grid; fewer where
    the cruise at the cap is in closed form, see :func:`_cruise_split`).
    """

    t: np.ndarray
    arc: np.ndarray
    path_speed: np.ndarray
    path_acceleration: np.ndarray
    path: toppra.SplineInterpolator
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    solve_time_s: float
    toppra_points: int

    @property
    def duration(self) -> float:
        """Total duration [s], ramps included."""
        return float(self.t[-1])


def _jerk_feasible_ends(arc: np.ndarray, first: np.ndarray, limits: Limits) -> np.ndarray:
    """The fastest σ̇ a jerk-limited start from rest (and stop to rest) allows at each grid point.

    TOPP-RA assumes acceleration can jump. To reach path speed v from rest
    and arrive with zero acceleration, jerk j and acceleration a need at least
    the distance σ(v) = v·(2a/j + t_a)/2 with t_a = max(0, (v − a²/j)/a) (for
    v ≤ a²/j: σ = v·√(v/j)); the speed allowed at a distance Δσ from either end
    is the inverse. The joint limits map onto σ through q'(σ), with the
    retiming's safety factor.
    """
    with np.errstate(divide="ignore", over="ignore"):  # a joint at rest: no bound (inf)
        scale = 1.0 / np.abs(first)
        jerk = SAFETY * float((limits.jerk * scale).min())
        acceleration = SAFETY * float((limits.acceleration * scale).min())
    top = np.sqrt(2 * acceleration * (arc[-1] - arc[0])) + acceleration**2 / jerk
    speed = np.linspace(0.0, top, 2000)
    short = speed <= acceleration**2 / jerk
    hold = np.maximum(0.0, (speed - acceleration**2 / jerk) / acceleration)
    distance = np.where(
        short, speed * np.sqrt(speed / jerk), speed * (2 * acceleration / jerk + hold) / 2
    )
    from_start = np.interp(arc - arc[0], distance, speed, right=np.inf)
    to_end = np.interp(arc[-1] - arc, distance, speed, right=np.inf)
    return np.minimum(from_start, to_end)


def require_rest(limits: Limits) -> None:
    """Raise :class:`RetimeError` unless every velocity box holds 0 (a motion from rest to rest).

    A box such as ``velocity_min[0] = 0.005`` (the vehicle never slower than
    5 mm/s) can hold a constant-speed weld but no start from rest.
    """
    for index, (low, high) in enumerate(zip(limits.velocity_min, limits.velocity_max, strict=True)):
        if low > 0 or high < 0:
            name, unit = JOINT_NAMES[index], JOINT_UNITS[index]
            side, value = ("velocity_min", low) if low > 0 else ("velocity_max", high)
            raise RetimeError(
                f"limits.{side}[{index}] = {value:g} {unit}/s keeps {name} from ever resting, "
                "but the retimed weld starts and ends at rest: widen that limit to include 0, "
                "or plan with strategy 'hybrid' (constant speed from the first sample, no ramps)"
            )


def retime(
    arc: np.ndarray, q: np.ndarray, limits: Limits, speed_cap: float, *, whole_grid: bool = False
) -> Retimed:
    """Retime the path q (N, 6) at arc lengths ``arc`` (N,) [m] with TCP speed ≤ ``speed_cap``.

    whole_grid: TOPP-RA on every grid point, the cruise at the cap not split off
    (the same answer, slower: the reference of tests/test_retime.py and
    benchmarks/retime.py).

    Raises:
        RetimeError: a velocity box excludes 0 (:func:`require_rest`), or TOPP-RA
            reports the path infeasible or stuck (a path speed of 0 between the ends,
            e.g. a joint would have to move against a velocity limit of 0).
    """
    require_rest(limits)
    started = time.perf_counter()
    arc = np.asarray(arc, dtype=float)
    waypoints = np.hstack([np.asarray(q, dtype=float), arc[:, None]])
    path = toppra.SplineInterpolator(arc, waypoints)
    bounds = _Bounds.of(limits, speed_cap)
    first7, second7 = path(arc, 1), path(arc, 2)
    split = None if whole_grid else _cruise_split(path, arc, first7, second7, bounds)
    if split is not None:
        sd, points = split
    else:
        whole = _toppra(path, arc, bounds, 0.0, 0.0)
        if whole is None:
            raise RetimeError(
                "TOPP-RA found no feasible time parametrisation of the path under the velocity "
                "and acceleration limits"
            )
        sd, points = whole[0], len(arc)
    stuck = np.flatnonzero(sd[1:-1] <= 0.0)
    if stuck.size:  # TOPP-RA's answer to a joint that must move where its box holds only 0
        raise RetimeError(
            "TOPP-RA found no feasible time parametrisation of the path under the velocity "
            f"and acceleration limits: the path speed is 0 at σ = {arc[stuck[0] + 1]:.6g} m, "
            "where a joint would have to move against a velocity limit of 0"
        )
    steps = np.diff(arc)
    first, second = first7[:, :6], second7[:, :6]
    sd = np.minimum(sd, _jerk_feasible_ends(arc, first, limits))
    # constant path acceleration on each segment between the grid points
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * steps)
    # constant path acceleration on each segment: Δt = 2·Δσ / (σ̇_i + σ̇_{i+1})
    durations = 2.0 * steps / (sd[:-1] + sd[1:])
    t = np.concatenate([[0.0], np.cumsum(durations)])
    accel = np.concatenate([[0.0], sdd[1:], [0.0]])  # at rest at both ends, no jump from/to rest
    return Retimed(
        t=t,
        arc=arc,
        path_speed=sd,
        path_acceleration=accel,
        path=path,
        q=np.asarray(q, dtype=float),
        qd=first * sd[:, None],
        qdd=second * sd[:, None] ** 2 + first * accel[:, None],
        solve_time_s=time.perf_counter() - started,
        toppra_points=points,
    )


@dataclass(frozen=True)
class _Bounds:
    """TOPP-RA's boxes of the 7 path coordinates (6 joints, then σ itself).

    velocity: (7, 2) [m/s, rad/s] (min, max): the joints' at SAFETY, the weld speed
    cap exact; acceleration: (7, 2) [m/s², rad/s²]: the joints' at SAFETY, then
    ±TCP_ACCELERATION.
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    constraints: tuple[
        toppra.constraint.JointVelocityConstraint, toppra.constraint.JointAccelerationConstraint
    ] = dataclasses.field(init=False, repr=False)

    def __post_init__(self) -> None:
        constraints = _constraints(self.velocity.tobytes(), self.acceleration.tobytes())
        object.__setattr__(self, "constraints", constraints)

    @classmethod
    def of(cls, limits: Limits, speed_cap: float) -> _Bounds:
        """The boxes of ``limits`` and the weld speed cap [m/s]."""
        velocity = np.vstack(
            [
                SAFETY * np.column_stack([limits.velocity_min, limits.velocity_max]),
                [-speed_cap, speed_cap],
            ]
        )
        acceleration = np.vstack(
            [
                SAFETY * np.column_stack([-limits.acceleration, limits.acceleration]),
                [-TCP_ACCELERATION, TCP_ACCELERATION],
            ]
        )
        return cls(velocity, acceleration)

    def speed(self, first: np.ndarray) -> np.ndarray:
        """The fastest σ̇ [m/s] each coordinate's velocity box allows, (n, 7), from q'(σ) (n, 7).

        TOPP-RA's velocity constraint: ``q'·σ̇`` within the box, σ̇ ≥ 0; inf where q' = 0.
        """
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return np.where(
                first > 0,
                self.velocity[:, 1] / first,
                np.where(first < 0, self.velocity[:, 0] / first, np.inf),
            )

    def hold(self, first: np.ndarray, second: np.ndarray, x: np.ndarray, u: np.ndarray) -> bool:
        """Whether every ``q'·u + q''·x`` is inside the acceleration box.

        first, second: q'(σ), q''(σ) (n, 7) at n grid points; x: σ̇² (n,) [m²/s²];
        u: σ̈ (n,) [m/s²]: TOPP-RA's acceleration constraint at those points.
        """
        value = first * u[:, None] + second * x[:, None]
        return bool(
            np.all(value >= self.acceleration[:, 0]) and np.all(value <= self.acceleration[:, 1])
        )


@functools.lru_cache(maxsize=8)
def _constraints(
    velocity: bytes, acceleration: bytes
) -> tuple[
    toppra.constraint.JointVelocityConstraint, toppra.constraint.JointAccelerationConstraint
]:
    """TOPP-RA's constraints of the boxes (7, 2) given as float64 bytes, built once per boxes.

    Building one costs more than TOPP-RA on the ramps (it formats its limits as
    text); the constraints hold no state of a solve, so a plan of the same limits
    reuses them.
    """
    return (
        toppra.constraint.JointVelocityConstraint(np.frombuffer(velocity).reshape(7, 2)),
        toppra.constraint.JointAccelerationConstraint(np.frombuffer(acceleration).reshape(7, 2)),
    )


def _stages_hold(
    first: np.ndarray,
    second: np.ndarray,
    steps: np.ndarray,
    bounds: _Bounds,
    x: np.ndarray,
    x_next: np.ndarray,
) -> bool:
    """Whether TOPP-RA's stages from squared speeds ``x`` to ``x_next`` keep the accelerations.

    first, second: (n + 1, 7) at the stages' grid points; steps: (n,) Δσ [m];
    x, x_next: (n,) σ̇² [m²/s²] at each stage's first and second point. The
    acceleration constraint is TOPP-RA's "interpolation" form: at both points of
    the stage, with the stage's constant σ̈ = (x_next − x) / (2Δσ).
    """
    u = (x_next - x) / (2.0 * steps)
    return bounds.hold(first[:-1], second[:-1], x, u) and bounds.hold(
        first[1:], second[1:], x_next, u
    )


def _cruise_split(
    path: toppra.SplineInterpolator,
    arc: np.ndarray,
    first: np.ndarray,
    second: np.ndarray,
    bounds: _Bounds,
) -> tuple[np.ndarray, int] | None:
    """Whole-grid TOPP-RA's σ̇ (N,) [m/s] from TOPP-RA on a start and a stop ramp only, with the
    grid points TOPP-RA ran on; None where that does not hold (then TOPP-RA runs on the whole grid).

    first, second: q'(σ), q''(σ) (N, 7) at the grid points. Let x = σ̇² and
    x_cap(σ) = (cap / σ'(σ))², the squared speed the cap allows. TOPP-RA's
    backward pass gives the controllable sets [0, K_i]; its forward pass from
    x_0 = 0 takes at each stage the largest σ̈ that lands in the next set, and
    shrinks the landing a little (x ↦ max(x − 1e-8, 0.9999·x), its guard against
    rounding). Along a stretch where

    1. the cap is the binding velocity bound at every point (closed form, ``speed``)
       and TOPP-RA's bound x_cap the same at every point (it rounds σ̇ to float32), and
    2. holding x = x_cap (σ̈ ≈ 0, q̈ = q''·x_cap) keeps every acceleration (closed form),

    K_i = x_cap(σ_i), every forward step lands on K_{i+1} and is shrunk by the same
    guard: the cruise speed x_c, the same at every point. So TOPP-RA runs on

    - a start ramp, grid points 0…k, ending anywhere in [0, x_cap(σ_k)] (the
      cruise's controllable set, :class:`_OpenEnd`): its speeds are the whole
      grid's if its last step lands on the cap (checked: the step to x_cap is
      within the accelerations); x_c is its last x;
    - a stop ramp, grid points m…N−1, from x_c to rest: its speeds are the whole
      grid's if its first controllable set is the cap's (checked against
      x_cap(σ_m) within :data:`_SUFFIX_REACHED`), i.e. the stop does not reach
      back into the cruise;

    and every cruise stage must take x_c up to x_cap within the accelerations.
    A ramp that falls short is doubled; when the ramps meet, the cruise is too
    short for the split to pay.
    """
    count = len(arc)
    steps = np.diff(arc)
    speed = bounds.speed(first)
    binds = speed[:, :6].min(axis=1) >= speed[:, 6]
    # TOPP-RA's own bound of x at each point (its velocity constraint rounds σ̇ to float32)
    cap_x = bounds.constraints[0].compute_constraint_params(path, arc)[-1][:, 1]
    cap_speed = np.sqrt(cap_x)
    stage_ok = binds[:-1] & binds[1:] & (cap_x[:-1] == cap_x[1:])
    if count < 8 or not stage_ok.any():
        return None
    # the longest stretch of stages where 1. holds; 2. is checked on it below
    edges = np.flatnonzero(np.diff(np.concatenate([[0], stage_ok.astype(np.int8), [0]])))
    runs = edges.reshape(-1, 2)
    start, stop = runs[int(np.argmax(runs[:, 1] - runs[:, 0]))]  # stages start…stop−1
    if not _stages_hold(
        first[start : stop + 1],
        second[start : stop + 1],
        steps[start:stop],
        bounds,
        cap_x[start:stop],
        cap_x[start + 1 : stop + 1],
    ):
        return None
    # a first guess of the ramps: twice the distance to the cap at the slowest path
    # acceleration the joints allow anywhere (q'' left out; a short ramp is doubled)
    with np.errstate(divide="ignore", over="ignore"):
        slowest = min(
            TCP_ACCELERATION, float(np.min(bounds.acceleration[:6, 1] / np.abs(first[:, :6])))
        )
    reach = float(cap_x.max()) / slowest
    k = max(start, int(np.searchsorted(arc - arc[0], reach)) + 2)
    m = min(stop, count - 1 - (int(np.searchsorted(arc[-1] - arc[::-1], reach)) + 2))
    points = 0
    while True:  # the start ramp: grid points 0…k
        if m - k < 2:
            return None
        head = _toppra(path, arc[: k + 1], bounds, 0.0, float(cap_speed[k]), open_end=True)
        if head is None:
            return None
        points += k + 1
        x_head = head[0] ** 2
        if _stages_hold(
            first[k - 1 : k + 1],
            second[k - 1 : k + 1],
            steps[k - 1 : k],
            bounds,
            x_head[-2:-1],
            cap_x[k : k + 1],
        ):
            break
        k = 2 * k
    cruise = x_head[-1]
    while True:  # the stop ramp: grid points m…N−1
        if m - k < 2 or not _stages_hold(
            first[k : m + 1],
            second[k : m + 1],
            steps[k:m],
            bounds,
            np.full(m - k, cruise),
            cap_x[k + 1 : m + 1],
        ):
            return None
        tail = _toppra(path, arc[m:], bounds, float(np.sqrt(cruise)), 0.0)
        if tail is None:
            return None
        points += count - m
        if tail[1][0, 1] >= cap_x[m] * (1.0 - _SUFFIX_REACHED):
            break
        m = count - 1 - 2 * (count - 1 - m)
    sd = np.concatenate([head[0], np.full(m - k - 1, np.sqrt(cruise)), tail[0]])
    return sd, points


class _Piece(toppra.interpolator.AbstractGeometricPath):
    """The stretch [start, end] [m] of a path, for TOPP-RA on some of its grid points.

    Evaluated by the whole path's spline, so a stage of a ramp sees the same
    q'(σ), q''(σ) as on the whole grid.
    """

    def __init__(self, path: toppra.SplineInterpolator, start: float, end: float) -> None:
        self._path = path
        self._interval = np.array([start, end])

    def __call__(self, path_positions: np.ndarray, order: int = 0) -> np.ndarray:
        return self._path(path_positions, order)

    @property
    def dof(self) -> int:
        return int(self._path.dof)

    @property
    def path_interval(self) -> np.ndarray:
        return self._interval


class _OpenEnd(toppra.algorithm.TOPPRA):
    """TOPP-RA whose path may end at any speed up to ``sd_end``, not at ``sd_end`` exactly.

    The start ramp ends where the cruise begins, whose controllable set is
    [0, x_cap]: with that set as its last one, the ramp's backward and forward
    passes are the whole grid's.
    """

    def compute_controllable_sets(self, sdmin: float, sdmax: float) -> np.ndarray:
        return super().compute_controllable_sets(0.0, sdmax)


def _toppra(
    path: toppra.SplineInterpolator,
    grid: np.ndarray,
    bounds: _Bounds,
    sd_start: float,
    sd_end: float,
    open_end: bool = False,
) -> tuple[np.ndarray, np.ndarray] | None:
    """TOPP-RA on ``grid`` (n,) [m] of ``path``, from σ̇ = ``sd_start`` to ``sd_end`` [m/s].

    Returns σ̇ (n,) [m/s] at the grid points and the controllable sets K (n, 2)
    [m²/s²], or None where TOPP-RA finds no parametrisation. open_end: end at
    any σ̇ ≤ ``sd_end`` (:class:`_OpenEnd`).
    """
    whole = grid[0] == path.path_interval[0] and grid[-1] == path.path_interval[1]
    piece = path if whole else _Piece(path, float(grid[0]), float(grid[-1]))
    algorithm = _OpenEnd if open_end else toppra.algorithm.TOPPRA
    # seidel: the solver TOPP-RA picks itself (the first available), named so that it
    # does not look for the others at every call
    instance = algorithm(list(bounds.constraints), piece, gridpoints=grid, solver_wrapper="seidel")
    sdd, sd, _, controllable = instance.compute_parameterization(sd_start, sd_end, return_data=True)
    if sd is None or sdd is None or not np.all(np.isfinite(sd)):
        return None
    return np.maximum(np.asarray(sd, dtype=float), 0.0), controllable
