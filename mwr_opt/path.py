"""The seam path: the TCP's target along a seam by arc length, one object for every stage.

A :class:`SeamPath` gives, at arc lengths s ∈ [0, L] [m] (vectorised: s (N,)
gives (N, 3) and (N, 3, 3) arrays), the TCP position p(s), the unit tangent
p'(s) (the travel direction) and p''(s), the torch direction d(s) (the
contract's t, wrist → tip) and its rate d'(s), and the tool orientation R(s)
where the path holds it. A stage at path speed ṡ moves the TCP at p'(s)·ṡ and
turns the torch at d'(s)·ṡ. The weld speed is not part of the path: the stages
take it beside the path, so the geometry never changes with the speed.

Kinds: :class:`LinePath`, a straight line held at one orientation (the paper's
seam); :class:`CurvePath`, any seam curve (:mod:`mwr_opt.curves`: line, arc,
blended polyline, fitted points) with the torch held (``orientation = "hold"``)
or at travel and work angles relative to the seam frame (``"seam"``).

The seam frame at s (docs/design.md): x_s = p'(s); z_s = the normal with its x_s
part removed, normalised; y_s = z_s × x_s. The torch direction at travel angle
α and work angle β: d = sin α·x_s + cos α·sin β·y_s − cos α·cos β·z_s
(:func:`torch_direction`, written once for numpy and CasADi).
"""

from __future__ import annotations

import abc
import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import PchipInterpolator

from mwr_opt import text
from mwr_opt.curves import ArcCurve, Curve, Piece
from mwr_opt.errors import ProblemError
from mwr_opt.ops import ARRAY_OPS
from mwr_opt.problem import Problem, SeamShape, Torch
from mwr_opt.robot import contract_points, contract_tool_rotation, orientation_errors
from mwr_opt.seam_spec import seam_curve

__all__ = [
    "ORIENTATIONS",
    "AngleProfile",
    "CurvePath",
    "LinePath",
    "PathSamples",
    "SeamPath",
    "describe_seam",
    "rotation_along",
    "seam_path",
    "torch_direction",
    "torch_direction_rate",
    "torch_of",
    "vertical_angles",
]

_DOWN = np.array([0.0, 0.0, -1.0])
_DOWN.setflags(write=False)

ORIENTATIONS = ("hold", "seam")
"""How the torch is held: "hold" keeps the full tool orientation R(s); "seam" holds
the torch direction d(s) and leaves the roll about it free."""


def torch_direction(ops: Any, x: Any, y: Any, z: Any, alpha: Any, beta: Any) -> Any:
    """d = sin α·x_s + cos α·sin β·y_s − cos α·cos β·z_s, the torch direction in the seam frame.

    ops: :data:`~mwr_opt.ops.ARRAY_OPS` (x, y, z (..., 3) arrays, angles (...,)) or
    :data:`~mwr_opt.ops.SYMBOLIC_OPS` (3×1 columns and scalars).
    """
    sa, ca_, sb, cb = (
        _per_row(v) for v in (ops.sin(alpha), ops.cos(alpha), ops.sin(beta), ops.cos(beta))
    )
    return sa * x + ca_ * sb * y - ca_ * cb * z


def torch_direction_rate(
    ops: Any,
    frame: tuple[Any, ...],
    alpha: Any,
    beta: Any,
    alpha_rate: Any,
    beta_rate: Any,
) -> Any:
    """d'(s) [1/m]: the torch direction's rate along the seam, as :func:`torch_direction`.

    frame: (x_s, y_s, z_s, x_s', y_s', z_s') (:meth:`CurvePath.frame`); the angles'
    rates α', β' [rad/m]. d' = d(x_s', y_s', z_s'; α, β) + ∂d/∂α·α' + ∂d/∂β·β' with
    ∂d/∂α = cos α·x_s − sin α·sin β·y_s + sin α·cos β·z_s and
    ∂d/∂β = cos α·(cos β·y_s + sin β·z_s).
    """
    x, y, z, x_rate, y_rate, z_rate = frame
    sa, ca_, sb, cb = (
        _per_row(v) for v in (ops.sin(alpha), ops.cos(alpha), ops.sin(beta), ops.cos(beta))
    )
    turning = torch_direction(ops, x_rate, y_rate, z_rate, alpha, beta)
    by_alpha = ca_ * x - sa * sb * y + sa * cb * z
    by_beta = ca_ * (cb * y + sb * z)
    return turning + _per_row(alpha_rate) * by_alpha + _per_row(beta_rate) * by_beta


def rotation_along(direction: np.ndarray, tangent: np.ndarray) -> np.ndarray:
    """A tool orientation (..., 3, 3) whose z axis is the torch ``direction`` (..., 3), its x
    axis toward the seam's ``tangent`` (the roll is free: one of the orientations it allows)."""
    across = np.cross(direction, tangent)  # the tangent is never along d: |α| < 90°
    across /= np.linalg.norm(across, axis=-1, keepdims=True)
    return np.stack([np.cross(across, direction), across, direction], axis=-1)


def _per_row(value: Any) -> Any:
    """An array of one number per row as a column against (..., 3) vectors; else as it is."""
    return value[..., None] if isinstance(value, np.ndarray) and value.ndim else value


@dataclass(frozen=True)
class PathSamples:
    """The path at arc lengths s (N,) [m]: position, tangent, curvature (p''), direction and
    direction_rate (d'), each (N, 3), from one evaluation (:meth:`SeamPath.samples`)."""

    position: np.ndarray
    tangent: np.ndarray
    curvature: np.ndarray
    direction: np.ndarray
    direction_rate: np.ndarray


class SeamPath(abc.ABC):
    """The TCP along a seam by arc length s ∈ [0, ``length``] [m] (see the module docstring)."""

    length: float
    """Arc length of the seam [m]."""

    orientation: str
    """One of :data:`ORIENTATIONS`."""

    @abc.abstractmethod
    def position(self, s: np.ndarray | float) -> np.ndarray:
        """TCP target p(s) [m]: (3,) for a number, (N, 3) for s (N,)."""

    @abc.abstractmethod
    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        """Unit tangent p'(s), the TCP velocity per unit path speed: (3,) or (N, 3)."""

    @abc.abstractmethod
    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        """p''(s) [1/m]: (3,) or (N, 3)."""

    @abc.abstractmethod
    def direction(self, s: np.ndarray | float) -> np.ndarray:
        """Unit torch direction d(s) (wrist → tip): (3,) or (N, 3)."""

    @abc.abstractmethod
    def direction_rate(self, s: np.ndarray | float) -> np.ndarray:
        """d'(s), the torch direction's rate per unit path speed [1/m]: (3,) or (N, 3)."""

    def samples(self, s: np.ndarray) -> PathSamples:
        """Everything a step loop reads at arc lengths s (N,) [m], evaluated once."""
        return PathSamples(
            self.position(s),
            self.tangent(s),
            self.curvature(s),
            self.direction(s),
            self.direction_rate(s),
        )

    def direction_acceleration(self, s: np.ndarray | float) -> np.ndarray:
        """d''(s) [1/m²]: (3,) or (N, 3), by central differences of d'(s) inside the seam."""
        s = np.asarray(s, dtype=float)
        step = 1e-5 * min(1.0, self.length)
        after = np.minimum(s + step, self.length)
        before = np.maximum(after - 2 * step, 0.0)
        rise = self.direction_rate(after) - self.direction_rate(before)
        return rise / np.asarray(after - before)[..., None]

    @abc.abstractmethod
    def rotation(self, s: np.ndarray | float) -> np.ndarray:
        """A tool orientation at s whose z axis is d(s): (3, 3) or (N, 3, 3).

        The held orientation for ``orientation = "hold"``; for ``"seam"`` one of
        the orientations the free roll allows (see :meth:`orientation_error`).
        """

    def orientation_error(self, rotations: np.ndarray, s: np.ndarray) -> np.ndarray:
        """(N,) angle [rad] of tool orientations (N, 3, 3) from the path's at s (N,).

        "hold": the whole rotation's angle; "seam": the angle between the torch
        axis (the z column) and d(s), the roll being free.
        """
        if self.orientation == "hold":
            return orientation_errors(rotations, self.rotation(s))
        axis, wanted = rotations[..., :, 2], self.direction(s)
        cross = np.linalg.norm(np.cross(axis, wanted), axis=-1)
        return np.arctan2(cross, np.sum(axis * wanted, axis=-1))

    def where(self, s: float) -> str:
        """The place ``s`` [m] in words, e.g. ``"s = 12.5 mm along the seam"``."""
        return f"s = {text.length(s)} along the seam"

    vertical: bool = False
    """Whether the torch is held exactly vertical (J1 ∥ J5: θ1 a free choice)."""

    @property
    def feature_length(self) -> float | None:
        """The shortest length [m] the path's shape repeats over (a weave's wavelength), which
        the step loops must resolve; None for a seam without one."""
        return None

    def pieces(self) -> tuple[Piece, ...]:
        """The seam's pieces (name, start, end [m]) in order: one for a line."""
        return (Piece("line", 0.0, float(self.length)),)

    def frame(self, s: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """(x_s, y_s, z_s, x_s', y_s', z_s'): the seam frame (docs/design.md) and its rate."""
        raise NotImplementedError(f"{type(self).__name__} has no seam frame")

    def angles_at(self, s: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """(α, β, α', β') at s [rad, rad/m]: the torch angles and their rates (0 by default)."""
        shape = np.shape(s)
        return tuple(np.zeros(shape) for _ in range(4))

    def with_angles(self, angles: AngleProfile) -> SeamPath:
        """This path with the torch angles varying along ``angles`` (the NLP's choice)."""
        raise TypeError(f"{type(self).__name__} has no torch angles to vary")


@dataclass(frozen=True, eq=False)
class LinePath(SeamPath):
    """A straight seam from ``start`` (3,) [m] along the unit ``tangent_vector`` (3,) for
    ``length`` [m], with the tool held at ``held_rotation`` (3, 3) (the paper's seam)."""

    start: np.ndarray
    tangent_vector: np.ndarray
    length: float
    held_rotation: np.ndarray
    orientation: str = "hold"

    def position(self, s: np.ndarray | float) -> np.ndarray:
        return self.start + np.multiply.outer(np.asarray(s, dtype=float), self.tangent_vector)

    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        return np.broadcast_to(self.tangent_vector, (*np.shape(s), 3))

    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        return np.zeros((*np.shape(s), 3))

    def direction(self, s: np.ndarray | float) -> np.ndarray:
        return np.broadcast_to(self.held_rotation[:, 2], (*np.shape(s), 3))

    def direction_rate(self, s: np.ndarray | float) -> np.ndarray:
        return np.zeros((*np.shape(s), 3))

    def direction_acceleration(self, s: np.ndarray | float) -> np.ndarray:
        return np.zeros((*np.shape(s), 3))

    def samples(self, s: np.ndarray) -> PathSamples:
        still = np.zeros((len(s), 3))
        return PathSamples(
            self.position(s),
            self.tangent(s),
            still,
            self.direction(s),
            still,
        )

    def rotation(self, s: np.ndarray | float) -> np.ndarray:
        return np.broadcast_to(self.held_rotation, (*np.shape(s), 3, 3))

    def frame(self, s: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """The seam frame of the paper's line: the normal +z (constant, no rate).

        Raises:
            ValueError: the line runs within 5° of vertical (the normal leaves no frame).
        """
        tangent = self.tangent_vector
        up = np.array([0.0, 0.0, 1.0])
        z = up - (up @ tangent) * tangent
        if np.linalg.norm(z) < math.sin(math.radians(5.0)):
            raise ValueError("the seam runs within 5° of vertical: the normal +z leaves no frame")
        z = z / np.linalg.norm(z)
        shape = (*np.shape(s), 3)
        axes = (tangent, np.cross(z, tangent), z)
        still = np.zeros(shape)
        return (*(np.broadcast_to(axis, shape) for axis in axes), still, still, still)


@dataclass(frozen=True, eq=False)
class AngleProfile:
    """Travel and work angles varying along the seam: knots ``arc`` (K,) [m], ``alpha``,
    ``beta`` (K,) [rad], joined by shape-preserving cubics (PCHIP, C¹)."""

    arc: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    _alpha: Any = field(init=False, repr=False)
    _beta: Any = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_alpha", PchipInterpolator(self.arc, self.alpha))
        object.__setattr__(self, "_beta", PchipInterpolator(self.arc, self.beta))

    def at(self, s: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """(α, β, α', β') at s [rad, rad/m]."""
        s = np.clip(np.asarray(s, dtype=float), self.arc[0], self.arc[-1])
        return (
            self._alpha(s),
            self._beta(s),
            self._alpha.derivative()(s),
            self._beta.derivative()(s),
        )


@dataclass(frozen=True, eq=False)
class CurvePath(SeamPath):
    """A seam curve with a torch: held at ``held_rotation``, or at travel and work angles.

    curve: the seam (:mod:`mwr_opt.curves`); normal: (3,) unit reference direction,
    or "outward"/"inward" (radial, for an :class:`~mwr_opt.curves.ArcCurve`);
    orientation: "hold" (``held_rotation`` (3, 3) kept) or "seam" (the torch at
    ``travel_angle``/``work_angle`` [rad], or along ``angles`` where they vary;
    ``vertical``: straight down, the angles those that point it so).
    """

    curve: Curve
    normal: np.ndarray | str
    orientation: str
    travel_angle: float = 0.0
    work_angle: float = 0.0
    held_rotation: np.ndarray | None = None
    angles: AngleProfile | None = None
    vertical: bool = False

    @property
    def length(self) -> float:  # type: ignore[override]
        return float(self.curve.length)

    def position(self, s: np.ndarray | float) -> np.ndarray:
        return self.curve.position(s)

    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        return self.curve.tangent(s)

    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        return self.curve.curvature(s)

    def frame(self, s: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """(x_s, y_s, z_s, x_s', y_s', z_s'), each (3,) or (N, 3): the seam frame and its rate."""
        tangent, bend = self.curve.tangent(s), self.curve.curvature(s)
        normal, normal_rate = self._normal(s)
        along = np.sum(normal * tangent, axis=-1, keepdims=True)
        along_rate = np.sum(normal_rate * tangent + normal * bend, axis=-1, keepdims=True)
        z = normal - along * tangent
        z_rate = normal_rate - along_rate * tangent - along * bend
        size = np.linalg.norm(z, axis=-1, keepdims=True)
        z_unit = z / size
        z_unit_rate = (z_rate - np.sum(z_unit * z_rate, axis=-1, keepdims=True) * z_unit) / size
        y = np.cross(z_unit, tangent)
        y_rate = np.cross(z_unit_rate, tangent) + np.cross(z_unit, bend)
        return tangent, y, z_unit, bend, y_rate, z_unit_rate

    def samples(self, s: np.ndarray) -> PathSamples:
        if self.orientation == "hold" or self.vertical:
            return super().samples(s)
        frame = self.frame(s)
        angles = self.angles_at(s)
        return PathSamples(
            self.curve.position(s),
            frame[0],
            frame[3],
            torch_direction(ARRAY_OPS, *frame[:3], *angles[:2]),
            torch_direction_rate(ARRAY_OPS, frame, *angles),
        )

    def _normal(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """The reference normal and its rate at s."""
        if isinstance(self.normal, str):
            curve = self.curve
            assert isinstance(curve, ArcCurve)  # the loader allows words for arcs only
            sign = 1.0 if self.normal == "outward" else -1.0
            return sign * curve.radial(s), sign * curve.radial_rate(s)
        shape = (*np.shape(s), 3)
        return np.broadcast_to(self.normal, shape), np.zeros(shape)

    def angles_at(self, s: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """(α, β, α', β') at s [rad, rad/m]: the torch angles and their rates."""
        if self.vertical:
            along = np.atleast_1d(np.asarray(s, dtype=float))
            alpha, beta = vertical_angles(self, along)
            rate = 1e-6 * max(self.length, 1e-3)
            after, before = (vertical_angles(self, along + sign * rate) for sign in (1, -1))
            values = (
                alpha,
                beta,
                (after[0] - before[0]) / (2 * rate),
                (after[1] - before[1]) / (2 * rate),
            )
            return tuple(value.reshape(np.shape(s)) for value in values)
        if self.angles is not None:
            return self.angles.at(s)
        shape = np.shape(s)
        alpha, beta = np.full(shape, self.travel_angle), np.full(shape, self.work_angle)
        return alpha, beta, np.zeros(shape), np.zeros(shape)

    def direction(self, s: np.ndarray | float) -> np.ndarray:
        if self.orientation == "hold":
            assert self.held_rotation is not None
            return np.broadcast_to(self.held_rotation[:, 2], (*np.shape(s), 3))
        if self.vertical:
            return np.broadcast_to(_DOWN, (*np.shape(s), 3))
        x, y, z = self.frame(s)[:3]
        alpha, beta = self.angles_at(s)[:2]
        return torch_direction(ARRAY_OPS, x, y, z, alpha, beta)

    def direction_rate(self, s: np.ndarray | float) -> np.ndarray:
        if self.orientation == "hold" or self.vertical:
            return np.zeros((*np.shape(s), 3))
        return torch_direction_rate(ARRAY_OPS, self.frame(s), *self.angles_at(s))

    def direction_acceleration(self, s: np.ndarray | float) -> np.ndarray:
        if self.orientation == "hold" or self.vertical:
            return np.zeros((*np.shape(s), 3))
        return super().direction_acceleration(s)

    def rotation(self, s: np.ndarray | float) -> np.ndarray:
        if self.orientation == "hold":
            assert self.held_rotation is not None
            return np.broadcast_to(self.held_rotation, (*np.shape(s), 3, 3))
        return rotation_along(self.direction(s), self.frame(s)[0])

    def with_angles(self, angles: AngleProfile) -> CurvePath:
        """This path with the torch angles varying along ``angles`` (the NLP's choice)."""
        return dataclasses.replace(self, angles=angles, vertical=False)

    def pieces(self) -> tuple[Piece, ...]:
        return self.curve.pieces()

    def where(self, s: float) -> str:
        """The place in words: ``"blend 1 of the polyline, s = 390 mm"`` on a seam of several
        pieces, ``"s = 40 mm along the arc"`` on one of a single piece."""
        pieces = self.curve.pieces()
        if len(pieces) == 1:
            return f"s = {text.length(s)} along the {pieces[0].name}"
        return self.curve.where(s)


START_TOLERANCE = 1e-6
"""How far a given ``start.q`` may put the TCP from the seam start [m] and the torch
from its direction there [rad]."""

VERTICAL_TOLERANCE = 1e-9
"""Largest horizontal part of a torch direction that counts as vertical (J1 ∥ J5)."""

VERTICAL_SNAP = 1e-7
"""Largest lean [rad] of a torch at its angles that is held exactly vertical instead: a
fitted flat seam's ripple of 1e-11 m tilts it by nanoradians, far inside the 1e-6 rad the
torch direction is held to, but enough to fix θ1 (and the vehicle) by its azimuth."""


def seam_path(problem: Problem) -> SeamPath:
    """The seam of ``problem`` as a path.

    The paper form (``seam.velocity`` with ``duration`` or ``length``): the line
    from the TCP of ``start.q`` (contract FK) along the velocity's direction,
    ``seam.length`` long, at the start's tool orientation. A seam given by its
    geometry: its curve with the torch (:func:`torch_of`); a "hold" torch keeps
    the orientation of ``start.q``.

    Raises:
        ProblemError: a given ``start.q`` does not put the TCP on the seam start with
            the torch along its direction (within :data:`START_TOLERANCE`).
    """
    seam, q = problem.seam, problem.start_q
    if not isinstance(seam, SeamShape):
        assert q is not None  # the paper form requires start.q (problem validation)
        start = contract_points(problem.geometry, q)["tcp"]
        rotation = contract_tool_rotation(q)
        for array in (start, rotation):
            array.setflags(write=False)
        return LinePath(start, seam.direction, seam.length, rotation)
    curve = _curve(seam)
    held = None
    if problem.torch.orientation == "hold":
        assert q is not None  # a held torch requires start.q (problem validation)
        held = contract_tool_rotation(q)
        held.setflags(write=False)
    path = torch_of(
        CurvePath(curve, seam.normal, problem.torch.orientation, held_rotation=held), problem.torch
    )
    if q is not None:
        _check_start(problem, path, q)
    return path


def torch_of(path: CurvePath, torch: Torch) -> CurvePath:
    """``path`` with the torch of ``torch``: its angles, or vertical where they allow it.

    A torch whose direction is vertical everywhere (within :data:`VERTICAL_SNAP`),
    or whose angle tolerances admit the vertical direction at every place along the
    seam, is held exactly vertical: θ1 and the vehicle are then one freedom (the
    paper's J1 ∥ J5 redundancy), and a y-seam with a slight (measured) slope stays
    weldable off the base axis (docs/model.md, "Torch angles").
    """
    if path.orientation == "hold":
        return path
    angled = dataclasses.replace(
        path, travel_angle=torch.travel_angle, work_angle=torch.work_angle, vertical=False
    )
    s = _dense(path.curve)
    lean = np.linalg.norm(angled.direction(s)[:, :2], axis=1)
    if lean.max() < VERTICAL_SNAP:
        return dataclasses.replace(angled, vertical=True)
    if torch.travel_angle_tolerance == 0.0 and torch.work_angle_tolerance == 0.0:
        return angled
    alpha, beta = vertical_angles(angled, s)
    inside = (np.abs(alpha - torch.travel_angle) <= torch.travel_angle_tolerance + 1e-12) & (
        np.abs(beta - torch.work_angle) <= torch.work_angle_tolerance + 1e-12
    )
    return dataclasses.replace(angled, vertical=True) if inside.all() else angled


def vertical_angles(path: CurvePath, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(α, β) (N,) [rad] that point the torch straight down at s (N,) in the seam frame.

    From d = −z: sin α = d·x_s = −x_s,z and tan β = (d·y_s) / (−d·z_s) = −y_s,z / z_s,z.
    """
    x, y, z = path.frame(s)[:3]
    return np.arcsin(np.clip(-x[:, 2], -1.0, 1.0)), np.arctan2(-y[:, 2], z[:, 2])


def _dense(curve: Curve, count: int = 2001) -> np.ndarray:
    """Arc lengths along ``curve`` for checks of the whole seam: evenly spaced, and every
    piece's ends (where a blend meets a line)."""
    ends = [value for piece in curve.pieces() for value in (piece.start, piece.end)]
    return np.union1d(np.linspace(0.0, curve.length, count), np.clip(ends, 0.0, curve.length))


def _check_start(problem: Problem, path: SeamPath, q: np.ndarray) -> None:
    """A given start.q must put the TCP on the seam start with the torch along d(0)."""
    tcp = contract_points(problem.geometry, q)["tcp"]
    distance = float(np.linalg.norm(tcp - path.position(0.0)))
    angle = float(path.orientation_error(contract_tool_rotation(q)[None], np.zeros(1))[0])
    if distance > START_TOLERANCE or angle > START_TOLERANCE:
        torch = (
            ""  # a held torch keeps the start's orientation: only the place can be off
            if path.orientation == "hold"
            else f" and its torch {angle:.3g} rad from the torch direction there"
        )
        raise ProblemError(
            problem.source,
            "start.q",
            np.asarray(q).tolist(),
            f"a start on the seam: its TCP is {text.length(distance)} from the seam start "
            f"{np.round(path.position(0.0), 9).tolist()} m{torch} (at most "
            f"{START_TOLERANCE:g} m and rad); leave start.q out and the planner finds the "
            "start by IK",
        )


def describe_seam(problem: Problem) -> str:
    """The seam and its torch in words, e.g. ``"arc, length 471.2 mm, weld speed 5 mm/s,
    duration 94.25 s; torch at travel angle 10°, work angle 0° (its roll free)"``."""
    seam = problem.seam
    if not isinstance(seam, SeamShape):
        return text.seam(seam.velocity, seam.length, seam.duration) + "; torch held"
    curve = _curve(seam)
    pieces = curve.pieces()
    kinds = f" of {text.count(len(pieces), 'piece')}" if len(pieces) > 1 else ""
    torch = problem.torch
    if torch.orientation == "hold":
        held = "torch held at the start orientation"
    elif torch_of(CurvePath(curve, seam.normal, "seam"), torch).vertical and (
        torch.travel_angle_tolerance or torch.work_angle_tolerance
    ):
        held = (
            f"torch held vertical, within its tolerances of travel angle "
            f"{text.angle(torch.travel_angle)} ± {text.angle(torch.travel_angle_tolerance)} and "
            f"work angle {text.angle(torch.work_angle)} ± {text.angle(torch.work_angle_tolerance)}"
            ", its roll free"
        )
    else:
        held = (
            f"torch at travel angle {text.angle(torch.travel_angle)}, work angle "
            f"{text.angle(torch.work_angle)}"
        )
        tolerances = (torch.travel_angle_tolerance, torch.work_angle_tolerance)
        if any(tolerances):
            held += f" (± {text.angle(tolerances[0])}, ± {text.angle(tolerances[1])})"
        held += ", its roll free"
    words = (
        f"{seam.kind}{kinds}, length {text.length(curve.length)}, weld speed "
        f"{text.speed(seam.speed)}, duration {text.duration(seam.duration)}; {held}"
    )
    weave = problem.weave
    if weave is not None:
        words += (
            f"; weave {weave.pattern} {text.length(weave.amplitude)} amplitude, "
            f"{text.length(weave.wavelength)} wavelength"
        )
    process = problem.process
    steps = [
        f"{name} {value}"
        for name, value, on in (
            ("approach", text.length(process.approach), process.approach > 0),
            ("start dwell", text.duration(process.start_dwell), process.start_dwell > 0),
            ("run-in", text.length(process.run_in), process.run_in > 0),
            ("run-out", text.length(process.run_out), process.run_out > 0),
            ("end dwell", text.duration(process.end_dwell), process.end_dwell > 0),
        )
        if on
    ]
    return words + (f"; {', '.join(steps)}" if steps else "")


@functools.lru_cache(maxsize=16)
def _curve(shape: SeamShape) -> Curve:
    """The curve of a seam shape, built once per shape (a fitted curve is costly)."""
    return seam_curve(shape)
