"""Typed results between the planning stages, and what a strategy hands to :func:`plan`.

A step loop (the paper's ``screw`` and ``hybrid``, the ``ik`` point loop, the
tracking of the optimal pipeline) returns a :class:`TrackedPath`; a strategy
returns a :class:`StrategyResult`, which :func:`mwr_opt.strategies.plan` alone
turns into a :class:`~mwr_opt.solution.Solution`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from mwr_opt.path import SeamPath
from mwr_opt.solution import Corrections, PlanStatus, SamplePiece

if TYPE_CHECKING:  # interpolate imports TOPP-RA, which imports matplotlib
    from mwr_opt.interpolate import ServoTrajectory

__all__ = ["PlanOptions", "StrategyResult", "TrackedPath"]


@dataclass(frozen=True)
class PlanOptions:
    """What a caller may ask of a strategy beyond the problem.

    progress: called with the planned fraction (0..1), or None; objective:
    "track" or "min_time" for ``optimal`` (None: the problem's ``planner.objective``).
    """

    progress: Callable[[float], None] | None = None
    objective: str | None = None

    def report(self, fraction: float) -> None:
        """Pass the planned fraction to the progress callback, if there is one."""
        if self.progress is not None:
            self.progress(fraction)


@dataclass(frozen=True)
class TrackedPath:
    """Samples along the seam and how far they got.

    t: (N,) [s]; q, qd, qdd: (N, 6) [m, rad, /s, /s²]; ik_used: (N,) whether the IK
    placed the sample; corrections: the IK corrections (for the step loops, the
    screw step each one replaced); status and message: the whole seam, or where
    and why the loop stopped; loop_time_s: the time spent in the loop [s], of which
    path_time_s evaluating the seam path (the step loops).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    ik_used: np.ndarray
    corrections: Corrections
    status: PlanStatus
    message: str
    loop_time_s: float = 0.0
    path_time_s: float = 0.0

    @property
    def complete(self) -> bool:
        """Whether the whole seam was planned."""
        return self.status is PlanStatus.COMPLETE

    @property
    def ik_calls(self) -> int:
        """How many samples the IK placed."""
        return int(np.count_nonzero(self.ik_used))


@dataclass(frozen=True)
class StrategyResult:
    """What a strategy planned: the Solution's samples, where they lie, and its typed parts.

    samples: the samples the Solution holds; arc: (N,) their arc length along the
    seam [m] (the ideal points are the path's there); ik_calls: IK solves made;
    phase_times_s: compute time by phase [s]; parts: the Solution's optional
    parts by name (``weld``, ``nlp``, ``retimed``, ``servo``); path: the path the
    samples follow where the strategy chose one within the torch's tolerances (the
    NLP's angles), None for the problem's own; servo_path: the servo trajectory in
    the path coordinate (``optimal``: its σ and σ̇ at every servo sample); pieces: a
    weld job's runs of samples and their phase and reference (None: one seam's weld).
    """

    samples: TrackedPath
    arc: np.ndarray
    ik_calls: int
    phase_times_s: dict[str, float]
    parts: dict[str, Any] = field(default_factory=dict)
    path: SeamPath | None = None
    servo_path: ServoTrajectory | None = None
    pieces: tuple[SamplePiece, ...] | None = None
