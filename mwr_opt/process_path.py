"""The path of a weld as a process: run-in and run-out, weaving, approach and retract.

Each is a :class:`~mwr_opt.path.SeamPath` wrapping the seam's own path, so every
stage (the step loops, Eq. 4, the NLP, TOPP-RA, Ruckig) reads it unchanged:

- :class:`ExtendedPath`: the seam with its tangent extended ``run_in`` [m] before
  its start and ``run_out`` after its end (a flying start and end: the TCP crosses
  the seam's ends at weld speed). Its path coordinate σ runs from 0 at the
  run-in's start; the bead is σ ∈ [run_in, run_in + L]; places are named in the
  seam's own s ("the run-in, 5 mm before the seam start").
- :class:`WovenPath`: the TCP's target p(s) + w(s)·y_s(s), the weave w
  (:mod:`mwr_opt.weave`) across the seam along the seam frame's y_s, the torch
  direction still d(s); its tangent p'(s) + w'·y_s + w·y_s' is no unit vector (the
  TCP moves faster than the travel along the seam).
- :func:`approach_line`, :func:`retract_line`: the straight moves along the torch
  axis to the seam start and from its end, at the start's (end's) orientation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mwr_opt import text
from mwr_opt.curves import Piece
from mwr_opt.ops import ARRAY_OPS
from mwr_opt.path import (
    AngleProfile,
    LinePath,
    SeamPath,
    rotation_along,
    seam_path,
    torch_direction,
    torch_direction_rate,
)
from mwr_opt.problem import Problem
from mwr_opt.weave import Weave

__all__ = ["ExtendedPath", "WovenPath", "approach_line", "retract_line", "weld_path"]


@dataclass(frozen=True, eq=False)
class ExtendedPath(SeamPath):
    """``inner`` (the seam, s ∈ [0, L]) with straight extensions of its end tangents:
    ``run_in`` [m] before its start and ``run_out`` [m] after its end, at the end's frame;
    ``angles``: the torch angles along σ where they vary (the NLP's, over the whole σ)."""

    inner: SeamPath
    run_in: float
    run_out: float
    angles: AngleProfile | None = None

    @property
    def length(self) -> float:  # type: ignore[override]
        return self.run_in + float(self.inner.length) + self.run_out

    @property
    def orientation(self) -> str:  # type: ignore[override]
        return self.inner.orientation

    @property
    def vertical(self) -> bool:  # type: ignore[override]
        return self.inner.vertical

    @property
    def feature_length(self) -> float | None:
        return self.inner.feature_length

    @property
    def bead(self) -> tuple[float, float]:
        """(start, end) of the seam itself in the path coordinate σ [m]."""
        return self.run_in, self.run_in + float(self.inner.length)

    def _split(
        self, s: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(s on the seam, clipped; before the start; after the end; the overshoot [m])."""
        along = np.asarray(s, dtype=float) - self.run_in
        length = float(self.inner.length)
        inside = np.clip(along, 0.0, length)
        return inside, along < 0.0, along > length, along - inside

    def position(self, s: np.ndarray | float) -> np.ndarray:
        inside, _, _, beyond = self._split(s)
        return self.inner.position(inside) + beyond[..., None] * self.inner.tangent(inside)

    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        return self.inner.tangent(self._split(s)[0])

    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        inside, before, after, _ = self._split(s)
        outside = (before | after)[..., None]
        return np.where(outside, 0.0, self.inner.curvature(inside))

    def direction(self, s: np.ndarray | float) -> np.ndarray:
        inside, before, after, _ = self._split(s)
        if self.angles is None:
            return self.inner.direction(inside)
        frame = self.inner.frame(inside)
        extended = torch_direction(ARRAY_OPS, *frame[:3], *self.angles.at(s)[:2])
        outside = (before | after)[..., None]
        return np.where(outside, extended, self.inner.direction(inside))

    def direction_rate(self, s: np.ndarray | float) -> np.ndarray:
        inside, before, after, _ = self._split(s)
        outside = (before | after)[..., None]
        if self.angles is None:
            return np.where(outside, 0.0, self.inner.direction_rate(inside))
        axes = self.inner.frame(inside)[:3]
        still = np.zeros_like(axes[0])
        extended = torch_direction_rate(ARRAY_OPS, (*axes, still, still, still), *self.angles.at(s))
        return np.where(outside, extended, self.inner.direction_rate(inside))

    def rotation(self, s: np.ndarray | float) -> np.ndarray:
        if self.orientation == "hold" or self.angles is None:
            return self.inner.rotation(self._split(s)[0])
        return rotation_along(self.direction(s), self.frame(s)[0])

    def frame(self, s: np.ndarray | float) -> tuple[np.ndarray, ...]:
        inside, before, after, _ = self._split(s)
        outside = (before | after)[..., None]
        frame = self.inner.frame(inside)
        return (*frame[:3], *(np.where(outside, 0.0, rate) for rate in frame[3:]))

    def angles_at(self, s: np.ndarray | float) -> tuple[np.ndarray, ...]:
        if self.angles is not None:
            return self.angles.at(s)
        inside, before, after, _ = self._split(s)
        alpha, beta, alpha_rate, beta_rate = self.inner.angles_at(inside)
        outside = before | after
        return alpha, beta, np.where(outside, 0.0, alpha_rate), np.where(outside, 0.0, beta_rate)

    def with_angles(self, angles: AngleProfile) -> ExtendedPath:
        shifted = AngleProfile(angles.arc - self.run_in, angles.alpha, angles.beta)
        return ExtendedPath(self.inner.with_angles(shifted), self.run_in, self.run_out, angles)

    def pieces(self) -> tuple[Piece, ...]:
        shifted = tuple(
            Piece(piece.name, piece.start + self.run_in, piece.end + self.run_in)
            for piece in self.inner.pieces()
        )
        start, end = self.bead
        before = (Piece("run-in", 0.0, start),) if self.run_in > 0 else ()
        after = (Piece("run-out", end, self.length),) if self.run_out > 0 else ()
        return (*before, *shifted, *after)

    def where(self, s: float) -> str:
        start, end = self.bead
        if s < start:
            return f"the run-in, {text.length(start - s)} before the seam start"
        if s > end:
            return f"the run-out, {text.length(s - end)} after the seam end"
        return self.inner.where(s - start)


@dataclass(frozen=True, eq=False)
class WovenPath(SeamPath):
    """``inner`` with the TCP's target moved across the seam by the weave: p + w·y_s.

    origin: the path coordinate [m] where the pattern's phase is 0 (the seam start:
    an :class:`ExtendedPath`'s run_in), so the weave crosses the seam start at w = 0.
    """

    inner: SeamPath
    weave: Weave
    origin: float = 0.0

    @property
    def length(self) -> float:  # type: ignore[override]
        return float(self.inner.length)

    @property
    def orientation(self) -> str:  # type: ignore[override]
        return self.inner.orientation

    @property
    def vertical(self) -> bool:  # type: ignore[override]
        return self.inner.vertical

    @property
    def feature_length(self) -> float | None:
        return self.weave.wavelength

    def offset(self, s: np.ndarray | float) -> np.ndarray:
        """w(s) [m]: the weave's offset along y_s at s."""
        return self.weave.offset(np.asarray(s, dtype=float) - self.origin)

    def _lateral(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(y_s, y_s', y_s'') at s: the weave's direction and its rates [1/m, 1/m²]."""
        s = np.asarray(s, dtype=float)
        frame = self.inner.frame(s)
        step = 1e-5 * min(1.0, self.length)
        after = np.minimum(s + step, self.length)
        before = np.maximum(after - 2 * step, 0.0)
        rise = self.inner.frame(after)[4] - self.inner.frame(before)[4]
        return frame[1], frame[4], rise / np.asarray(after - before)[..., None]

    def _woven(self, s: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """(w, w', w'') at s as columns against (..., 3) vectors."""
        phase = np.asarray(s, dtype=float) - self.origin
        weave = self.weave
        return tuple(
            np.asarray(values)[..., None]
            for values in (
                weave.offset(phase),
                weave.offset_rate(phase),
                weave.offset_curvature(phase),
            )
        )

    def position(self, s: np.ndarray | float) -> np.ndarray:
        w = self._woven(s)[0]
        return self.inner.position(s) + w * self.inner.frame(s)[1]

    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        w, w_rate, _ = self._woven(s)
        frame = self.inner.frame(s)
        return self.inner.tangent(s) + w_rate * frame[1] + w * frame[4]

    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        w, w_rate, w_curvature = self._woven(s)
        lateral, lateral_rate, lateral_curvature = self._lateral(s)
        return (
            self.inner.curvature(s)
            + w_curvature * lateral
            + 2.0 * w_rate * lateral_rate
            + w * lateral_curvature
        )

    def direction(self, s: np.ndarray | float) -> np.ndarray:
        return self.inner.direction(s)

    def direction_rate(self, s: np.ndarray | float) -> np.ndarray:
        return self.inner.direction_rate(s)

    def direction_acceleration(self, s: np.ndarray | float) -> np.ndarray:
        return self.inner.direction_acceleration(s)

    def rotation(self, s: np.ndarray | float) -> np.ndarray:
        return self.inner.rotation(s)

    def orientation_error(self, rotations: np.ndarray, s: np.ndarray) -> np.ndarray:
        return self.inner.orientation_error(rotations, s)

    def frame(self, s: np.ndarray | float) -> tuple[np.ndarray, ...]:
        return self.inner.frame(s)

    def angles_at(self, s: np.ndarray | float) -> tuple[np.ndarray, ...]:
        return self.inner.angles_at(s)

    def with_angles(self, angles: AngleProfile) -> WovenPath:
        return WovenPath(self.inner.with_angles(angles), self.weave, self.origin)

    def pieces(self) -> tuple[Piece, ...]:
        return self.inner.pieces()

    def where(self, s: float) -> str:
        return self.inner.where(s)


def weld_path(problem: Problem) -> SeamPath:
    """The path the weld of ``problem``'s (first) seam follows: the seam
    (:func:`~mwr_opt.path.seam_path`), extended by the process's run-in and run-out,
    woven by its weave."""
    path = seam_path(problem)
    process = problem.process
    if process.run_in > 0 or process.run_out > 0:
        path = ExtendedPath(path, process.run_in, process.run_out)
    if problem.weave is not None:
        path = WovenPath(path, problem.weave, process.run_in)
    return path


def approach_line(
    point: np.ndarray, direction: np.ndarray, distance: float, rotation: np.ndarray
) -> LinePath:
    """The approach: ``distance`` [m] along the torch ``direction`` (3,) to ``point`` (3,) [m]
    (the seam start), at the start's tool ``rotation`` (3, 3)."""
    start = np.asarray(point, dtype=float) - distance * np.asarray(direction, dtype=float)
    return _frozen_line(start, np.asarray(direction, dtype=float), distance, rotation)


def retract_line(
    point: np.ndarray, direction: np.ndarray, distance: float, rotation: np.ndarray
) -> LinePath:
    """The retract: ``distance`` [m] from ``point`` (3,) [m] (the seam end) back along the
    torch ``direction`` (3,), at the end's tool ``rotation`` (3, 3)."""
    return _frozen_line(
        np.asarray(point, dtype=float), -np.asarray(direction, dtype=float), distance, rotation
    )


def _frozen_line(
    start: np.ndarray, tangent: np.ndarray, length: float, rotation: np.ndarray
) -> LinePath:
    arrays = [
        np.array(start, dtype=float),
        np.array(tangent, dtype=float),
        np.array(rotation, dtype=float),
    ]
    for array in arrays:
        array.setflags(write=False)
    return LinePath(arrays[0], arrays[1], float(length), arrays[2])
