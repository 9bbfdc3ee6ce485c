"""The servo trajectory in its exact compact form: what regenerates t, q, q̇, q̈ bit for bit.

The ``optimal`` strategy's servo samples are a deterministic function of a small
table (:mod:`mwr_opt.interpolate`): Ruckig plans the path coordinate σ(t) as
phases of constant jerk, and the joints follow the retimed path's cubic spline
q(σ) by the chain rule. A :class:`PathMotion` keeps exactly that: the phase
table, the spline's knots and coefficients, the servo period and Ruckig's
duration; :meth:`PathMotion.materialise` and :meth:`~PathMotion.at` evaluate
samples (σ and its rates, q, q̇, q̈) by :func:`mwr_opt.servo_kernel.evaluate`, in C
where the kernel is compiled and with numpy otherwise. The plan's limit check and
its evaluation along the seam call those same methods block by block and keep no
sample, and every operation is elementwise, so any block materialised later, from
the same tables, is equal to what they saw (``np.array_equal``) on the same builds
(where the kernel is missing, or another scipy or compiler build rounds a last bit
differently, the values agree to that last bit). A :class:`ServoStore` strings motions
and raw arrays together as segments (a weld job: free moves and dwells as raw
arrays, approach, weld and retract as motions) and materialises any block of its
samples on demand. Solution files keep the store instead of the arrays
(:mod:`mwr_opt.solution_files`).

Sample k of a motion lies at ``t_k = k·period``; σ is held at its end after
Ruckig's duration. Segment samples are timed ``(source time − base) + offset``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol

import numpy as np
from scipy.interpolate import PPoly

from mwr_opt.servo_kernel import Extremes, evaluate, evaluate_phases, stacked_spline

__all__ = [
    "BLOCK",
    "RAW",
    "MotionBlock",
    "PathMotion",
    "PathState",
    "SampleObserver",
    "Segment",
    "ServoStore",
    "evaluate_phases",
    "motion_samples",
]

RAW = -1
"""The ``motion`` of a :class:`Segment` whose samples are rows of the store's raw arrays."""

BLOCK = 8192
"""Samples evaluated at once by default (their temporaries: a few MB, cache-sized)."""


def _ranges(count: int, size: int) -> list[tuple[int, int]]:
    """Consecutive (start, stop) ranges of at most ``size`` of ``count`` samples."""
    return [(start, min(start + size, count)) for start in range(0, count, size)]


def motion_samples(duration: float, period: float) -> int:
    """Servo samples of a motion of ``duration`` [s] every ``period`` [s]: 0 … past the end."""
    return int(np.floor(duration / period)) + 2


class SampleObserver(Protocol):
    """What watches a motion's samples as a check evaluates them, block by block."""

    def add(self, state: PathState, q: np.ndarray) -> None:
        """Take in the samples of ``state`` with their configurations q (B, 6)."""


@dataclass(frozen=True)
class PathState:
    """The path coordinate at samples of a motion: t (B,) [s], arc (B,) σ [m], path_speed (B,)
    σ̇ [m/s], path_acceleration (B,) σ̈ [m/s²]."""

    t: np.ndarray
    arc: np.ndarray
    path_speed: np.ndarray
    path_acceleration: np.ndarray


@dataclass(frozen=True)
class MotionBlock:
    """Samples of a motion: t (B,) [s], arc (B,) σ [m], path_speed (B,) σ̇ [m/s],
    path_acceleration (B,) σ̈ [m/s²], q, qd, qdd (B, 6) [m, rad, /s, /s²]."""

    t: np.ndarray
    arc: np.ndarray
    path_speed: np.ndarray
    path_acceleration: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @property
    def state(self) -> PathState:
        """The samples' t, σ, σ̇, σ̈."""
        return PathState(self.t, self.arc, self.path_speed, self.path_acceleration)


@dataclass(frozen=True, eq=False)
class PathMotion:
    """A jerk-limited motion along a cubic joint path, sampled every ``period``.

    period: the servo period [s]; duration: Ruckig's duration [s] (σ holds its
    end after it); phases: (P, 5) the constant-jerk phases of σ(t) (see
    :func:`evaluate_phases`); knots: (N,) the spline's breakpoints σ [m],
    increasing (σ is clipped into [knots[0], knots[-1]]); coefficients: (4, N−1, 6)
    the cubic of each interval and joint, highest power first, in σ − knots[k]
    (scipy's ``PPoly`` layout).
    """

    period: float
    duration: float
    phases: np.ndarray
    knots: np.ndarray
    coefficients: np.ndarray

    def __post_init__(self) -> None:
        phases, knots, coefficients = self.phases, self.knots, self.coefficients
        arrays = (phases, knots, coefficients)
        if not (
            all(isinstance(a, np.ndarray) and a.dtype == np.float64 for a in arrays)
            and phases.ndim == 2
            and phases.shape[1] == 5
            and len(phases) >= 1
            and knots.ndim == 1
            and len(knots) >= 2
            and coefficients.shape == (4, len(knots) - 1, 6)
        ):
            raise ValueError(
                "a path motion takes float64 phases (P ≥ 1, 5), knots (N ≥ 2,) and cubic "
                "coefficients (4, N − 1, 6)"
            )
        if not (
            isinstance(self.period, float)
            and isinstance(self.duration, float)
            and math.isfinite(self.period)
            and math.isfinite(self.duration)
            and self.period > 0
            and self.duration >= 0
        ):
            raise ValueError(
                f"a path motion takes a period > 0 and a duration ≥ 0 [s] (floats), got "
                f"{self.period!r} and {self.duration!r}"
            )
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise ValueError("a path motion's phases, knots and coefficients are finite")
        if np.any(np.diff(phases[:, 0]) < 0) or np.any(np.diff(knots) <= 0):
            raise ValueError(
                "a path motion's phase start times are in order and its knots increase"
            )
        for array in arrays:
            array.setflags(write=False)

    @classmethod
    def of(cls, period: float, duration: float, phases: np.ndarray, spline: PPoly) -> PathMotion:
        """From the phase table and the path's spline (its first 6 coordinates are kept)."""
        coefficients = np.ascontiguousarray(spline.c[:, :, :6], dtype=float)
        return cls(
            float(period),
            float(duration),
            np.array(phases, dtype=float),
            np.array(spline.x, dtype=float),
            coefficients,
        )

    @property
    def samples(self) -> int:
        """The motion's sample count (the last sample at or after its end)."""
        return motion_samples(self.duration, self.period)

    @cached_property
    def stacked(self) -> PPoly:
        """q(σ), q'(σ) and q''(σ) side by side (18 columns; :func:`stacked_spline`)."""
        return stacked_spline(self.coefficients, self.knots)

    def path_state(self, times: np.ndarray) -> tuple[np.ndarray, ...]:
        """σ [m], σ̇ [m/s], σ̈ [m/s²], σ⃛ [m/s³], each (S,), at ``times`` (S,) [s].

        After the end, the path holds its end at rest.
        """
        times = np.asarray(times, dtype=float)
        held = np.minimum(times, self.duration)
        position, speed, acceleration, jerk = evaluate_phases(self.phases, held)
        return position, speed, acceleration, np.where(times < self.duration, jerk, 0.0)

    def blocks(self, size: int = 0) -> list[tuple[int, int]]:
        """Consecutive (start, stop) ranges of at most ``size`` samples (0: ``BLOCK``) covering
        the motion."""
        return _ranges(self.samples, size or BLOCK)

    def state(self, start: int, stop: int) -> PathState:
        """t, σ, σ̇, σ̈ of samples ``start`` to ``stop`` (exclusive), t from ``start·period``."""
        return self.state_of(np.arange(start, stop))

    def state_of(self, samples: np.ndarray) -> PathState:
        """t, σ, σ̇, σ̈ of the samples numbered ``samples`` (B,) (integers), t = k·period.

        σ is clipped onto the path and σ̇ ≥ 0 (below it is Ruckig's round-off). Evaluated
        as :meth:`at` evaluates it.
        """
        t, arc, speed, acceleration, *_ = evaluate(self, samples, joints=False)
        return PathState(t, arc, speed, acceleration)

    def materialise(self, start: int, stop: int, extremes: Extremes | None = None) -> MotionBlock:
        """Samples ``start`` to ``stop`` (exclusive) of the motion, t from ``start·period``
        (:meth:`at`)."""
        return self.at(np.arange(start, stop), extremes)

    def at(self, samples: np.ndarray, extremes: Extremes | None = None) -> MotionBlock:
        """The samples numbered ``samples`` (B,) (integers), by
        :func:`mwr_opt.servo_kernel.evaluate` (in C where it is compiled, else numpy),
        their rates taken into ``extremes`` where given (in sample order).

        Every value is elementwise: equal to the same sample of any block. The plan's
        checks and its evaluation along the seam call this too, so every value equals
        what they saw.
        """
        return MotionBlock(*evaluate(self, samples, extremes=extremes))


@dataclass(frozen=True)
class Segment:
    """A run of a store's samples: samples ``first`` to ``stop`` (exclusive) of motion
    ``motion`` (or, for :data:`RAW`, rows of the raw arrays), timed
    ``(source time − base) + offset`` [s]."""

    motion: int
    first: int
    stop: int
    base: float = 0.0
    offset: float = 0.0

    @property
    def samples(self) -> int:
        """How many samples the segment holds."""
        return self.stop - self.first


@dataclass(frozen=True, eq=False)
class ServoStore:
    """Servo samples t (S,), q, qd, qdd (S, 6) as consecutive segments of motions and raw rows.

    motions: the :class:`PathMotion` objects segments refer to; segments: in
    sample order; raw_t (R,) [s], raw_q, raw_qd, raw_qdd (R, 6): the rows raw
    segments take (free moves, dwells). See the module docstring.
    """

    motions: tuple[PathMotion, ...]
    segments: tuple[Segment, ...]
    raw_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    raw_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    raw_qd: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    raw_qdd: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))

    def __post_init__(self) -> None:
        for array in (self.raw_t, self.raw_q, self.raw_qd, self.raw_qdd):
            array.setflags(write=False)

    @classmethod
    def of_motion(cls, motion: PathMotion) -> ServoStore:
        """Every sample of one motion (one seam's weld)."""
        return cls((motion,), (Segment(0, 0, motion.samples),))

    @property
    def samples(self) -> int:
        """The sample count S."""
        return sum(segment.samples for segment in self.segments)

    def materialise(self, start: int = 0, stop: int | None = None) -> tuple[np.ndarray, ...]:
        """t (B,), q, qd, qdd (B, 6) of samples ``start`` to ``stop`` (exclusive; None: the end).

        Raises:
            IndexError: the range is not inside [0, S].
        """
        count = self.samples
        stop = count if stop is None else stop
        if not 0 <= start <= stop <= count:
            raise IndexError(f"samples {start}..{stop} are not inside 0..{count}")
        t = np.empty(stop - start)
        q, qd, qdd = (np.empty((stop - start, 6)) for _ in range(3))
        begin = 0
        for segment in self.segments:
            end = begin + segment.samples
            low, high = max(start, begin), min(stop, end)
            if low < high:
                first, last = segment.first + low - begin, segment.first + high - begin
                rows = slice(low - start, high - start)
                if segment.motion == RAW:
                    times = self.raw_t[first:last]
                    q[rows], qd[rows], qdd[rows] = (
                        array[first:last] for array in (self.raw_q, self.raw_qd, self.raw_qdd)
                    )
                    t[rows] = (times - segment.base) + segment.offset
                else:  # in blocks: the temporaries stay a few MB
                    for at in range(first, last, BLOCK):
                        block = self.motions[segment.motion].materialise(at, min(at + BLOCK, last))
                        part = slice(
                            rows.start + at - first, rows.start + at - first + len(block.t)
                        )
                        t[part] = (block.t - segment.base) + segment.offset
                        q[part], qd[part], qdd[part] = block.q, block.qd, block.qdd
            begin = end
        return t, q, qd, qdd

    def blocks(self, size: int = 0) -> list[tuple[int, int]]:
        """Consecutive (start, stop) ranges of at most ``size`` samples (0: ``BLOCK``) covering
        the store."""
        return _ranges(self.samples, size or BLOCK)
