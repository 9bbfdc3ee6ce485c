"""The reference path of a seam and Eq. 4 along it: the feasible weld speed at every sample.

The hybrid step loop at the requested speed with the velocity limits off
gives the path's geometry (which does not depend on the speed: the rates are
linear in it); Eq. 4 at every sample (:func:`mwr_opt.feasibility.speed_profile`)
gives the interval of feasible speeds and the limit that binds. The optimal
pipeline starts from it, the sweeps' ``--feasibility-only`` points are it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mwr_opt.feasibility import SpeedProfile, speed_profile
from mwr_opt.path import SeamPath
from mwr_opt.problem import Problem
from mwr_opt.strategies.common import step_of
from mwr_opt.strategies.results import TrackedPath
from mwr_opt.strategies.stepping import track_steps

__all__ = ["Reference", "reference_path"]


@dataclass(frozen=True)
class Reference:
    """The reference path (``tracked``), its samples' arc length ``arc`` (N,) [m] and,
    when the path reached the end, the Eq. 4 ``profile`` along it (else None)."""

    tracked: TrackedPath
    arc: np.ndarray
    profile: SpeedProfile | None


def reference_path(problem: Problem, path: SeamPath, speed: float) -> Reference:
    """The hybrid loop along ``path`` at ``speed`` [m/s] (velocity limits off), and Eq. 4 on it."""
    tracked = track_steps(
        problem, path, speed, step_of(problem, path, speed), correct=True, check_velocity=False
    )
    arc = speed * tracked.t
    if not tracked.complete:
        return Reference(tracked, arc, None)
    limits = problem.limits
    profile = speed_profile(
        arc, tracked.t, tracked.qd / speed, limits.velocity_min, limits.velocity_max
    )
    return Reference(tracked, arc, profile)
