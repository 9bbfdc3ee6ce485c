"""Seam geometry as welders give it: space curves parameterised by arc length.

A :class:`Curve` gives, at arc lengths s ∈ [0, ``length``] [m] (vectorised: s of
shape (N,) gives (N, 3)), the position p(s) [m], the unit tangent p'(s) and the
curvature vector p''(s) = dT/ds [1/m] (perpendicular to the tangent, of length
1/radius). Torch frames and directions are built on top of these; a curve knows
nothing of the robot.

Kinds:

- :class:`LineCurve`: a straight line between two points.
- :class:`ArcCurve`: the circular arc from ``start`` through ``via`` to ``end``.
- :class:`PolylineCurve`: straight segments between vertices, each corner rounded
  by a circular blend of one radius, tangent to both segments.
- :class:`PointsCurve`: a smooth (C2) curve fitted to measured points, passing
  within a tolerance of every one of them.

Line, arc and polyline are parameterised by arc length in closed form (exact to
rounding). The fitted curve is a cubic spline f(u) reparameterised by its arc
length: on every knot span (split in halves where needed) the speed |f'(u)| is a
Chebyshev series whose integral agrees with Gauss–Legendre to 1e-14; its
integral s(u) is inverted by Newton's method from a cubic Hermite guess, so
that |dp/ds| = 1 and p(s) lies at arc length s to ~1e-15 relative.

:meth:`Curve.pieces` lists a curve's pieces along s: curvature is continuous
inside a piece and may jump between pieces (a line meeting a blend).
Geometry that cannot be built raises :class:`CurveError` (what, which vertex or
point, and what would fix it); an s outside [0, length] raises
:class:`~mwr_opt.errors.InputError` (a ValueError).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev, legendre
from scipy import sparse
from scipy.interpolate import BSpline, CubicSpline
from scipy.linalg import LinAlgError, solveh_banded

from mwr_opt import text
from mwr_opt.errors import InputError

__all__ = [
    "COINCIDENT",
    "STRAIGHT",
    "S_TOLERANCE",
    "ArcCurve",
    "Curve",
    "CurveError",
    "LineCurve",
    "Piece",
    "PointsCurve",
    "PolylineCurve",
]

COINCIDENT = 1e-9
"""Points closer than this [m] coincide (a line's ends, an arc's points, consecutive vertices)."""

STRAIGHT = 1e-12
"""A polyline corner that turns by at most this [rad] is straight: it has no blend."""

S_TOLERANCE = 1e-9
"""Relative tolerance on s: s ∈ [−tol·L, (1 + tol)·L] is accepted (and clipped to [0, L])."""


class CurveError(ValueError):
    """A seam's geometry cannot be built: what, where (which vertex or point) and what would fix it.

    Not an :class:`~mwr_opt.errors.MwrError`: the problem loader turns it into a
    :class:`~mwr_opt.errors.ProblemError` naming the key.

    Attributes:
        index: the vertex or point index (0-based row) it concerns, or ``None``.
    """

    def __init__(self, message: str, index: int | None = None) -> None:
        super().__init__(message)
        self.index = index


@dataclass(frozen=True)
class Piece:
    """One piece of a curve along s: curvature is continuous inside it.

    Attributes:
        name: e.g. ``"line"``, ``"arc"``, ``"segment 1 of the polyline"``,
            ``"blend 2 of the polyline"``, ``"fitted curve"``.
        start: s where it starts [m].
        end: s where it ends [m].
    """

    name: str
    start: float
    end: float


class Curve(abc.ABC):
    """A space curve by arc length s ∈ [0, ``length``] [m] (see the module docstring).

    Every method takes a number (giving (3,)) or an array of s of any shape
    (giving shape + (3,)).
    """

    length: float
    """Arc length [m]."""

    @abc.abstractmethod
    def position(self, s: np.ndarray | float) -> np.ndarray:
        """p(s) [m]: (3,) for a number, (N, 3) for s (N,)."""

    @abc.abstractmethod
    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        """The unit tangent p'(s): (3,) or (N, 3)."""

    @abc.abstractmethod
    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        """p''(s) = dT/ds [1/m], perpendicular to the tangent, |p''| = 1/radius: (3,) or (N, 3).

        At a piece boundary where it jumps, the value of the piece that starts there.
        """

    @abc.abstractmethod
    def pieces(self) -> tuple[Piece, ...]:
        """The curve's pieces in order along s, from 0 to ``length``."""

    def where(self, s: float) -> str:
        """The place ``s`` [m] in words, e.g. ``"blend 2 of the polyline, s = 512 mm"``."""
        value = float(self._s(s))
        pieces = self.pieces()
        starts = np.array([piece.start for piece in pieces])
        piece = pieces[max(int(np.searchsorted(starts, value, side="right")) - 1, 0)]
        return f"{piece.name}, s = {text.length(value)}"

    def _s(self, s: np.ndarray | float) -> np.ndarray:
        """``s`` as floats, checked to lie in [0, length] (within S_TOLERANCE), clipped to it."""
        values = np.asarray(s, dtype=float)
        if not values.size:
            return values
        slack = S_TOLERANCE * self.length
        lowest, highest = values.min(), values.max()  # NaN if any is NaN
        if lowest >= 0 and highest <= self.length:
            return values
        if not (lowest >= -slack and highest <= self.length + slack):
            bad = ~((values >= -slack) & (values <= self.length + slack))  # NaN is bad too
            first, count = float(values[bad].flat[0]), int(bad.sum())
            raise InputError(
                "s",
                s,
                f"arc lengths in [0, {self.length!r}] m (the curve's length)",
                given=f"s = {first!r}" + (f" and {count - 1} more" if count > 1 else ""),
            )
        return np.asarray(np.clip(values, 0.0, self.length))


def _points(values: object, name: str, rows: int | None = None) -> np.ndarray:
    """``values`` as a read-only float array of shape (rows, 3) ((3,) when rows is None)."""
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError) as error:
        raise CurveError(f"{name} must be numbers, an array of shape (M, 3): {error}") from None
    expected = (3,) if rows is None else (rows, 3)
    if array.ndim != len(expected) or array.shape[-1] != 3:
        shape = "(3,)" if rows is None else "(M, 3)"
        raise CurveError(f"{name} must have shape {shape} [m], got shape {array.shape}")
    if rows is None:
        if not np.isfinite(array).all():
            raise CurveError(f"{name} = {array.tolist()} must be finite [m]")
    else:
        for row in range(len(array)):
            if not np.isfinite(array[row]).all():
                raise CurveError(
                    f"{name}[{row}] = {array[row].tolist()} must be finite [m]", index=row
                )
    array.setflags(write=False)
    return array


def _down(value: float, digits: int = 4) -> float:
    """``value`` > 0 rounded down to ``digits`` significant digits (a bound that still holds)."""
    if not math.isfinite(value) or value <= 0:
        return value
    scale = 10.0 ** (math.floor(math.log10(value)) - digits + 1)
    return math.floor(value / scale * (1 + 1e-15)) * scale * (1 - 1e-15)


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


class _CircularPieces(Curve):
    """Lines and circular arcs along s, in closed form.

    Piece k starts at s = ``_starts[k]`` at ``_vectors[0, k]`` heading ``_vectors[1, k]``
    and bends towards the unit normal ``_vectors[2, k]`` with curvature
    ``_bends[k]`` = 1/radius (0 for a line):
    p = o + sin(κu)/κ · d + 2 sin²(κu/2)/κ · n with u = s − start.
    """

    _starts: np.ndarray
    _vectors: np.ndarray
    _bends: np.ndarray
    _pieces: tuple[Piece, ...]

    def _set_pieces(
        self,
        pieces: list[tuple[Piece, np.ndarray, np.ndarray, np.ndarray, float]],
    ) -> None:
        self._pieces = tuple(piece for piece, *_ in pieces)
        self._starts = _frozen(np.array([piece.start for piece in self._pieces]))
        vectors = np.array([vectors for _, *vectors, _ in pieces])  # (piece, 3, 3)
        self._vectors = _frozen(np.ascontiguousarray(vectors.transpose(1, 0, 2)))
        self._bends = _frozen(np.array([bend for *_, bend in pieces]))
        self._bent = bool((self._bends > 0).any())
        self.length = self._pieces[-1].end

    def pieces(self) -> tuple[Piece, ...]:
        return self._pieces

    def _locate(
        self, s: np.ndarray | float
    ) -> tuple[np.ndarray | float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(κ, u = s − the piece's start, its origin, direction, normal) for every s: κ
        a float and the vectors (3,) for a curve of one piece, else per s."""
        values = self._s(s)
        if len(self._starts) == 1:
            return float(self._bends[0]), values, *self._vectors[:, 0]
        found = np.searchsorted(self._starts, values, side="right") - 1
        index = np.clip(found, 0, len(self._starts) - 1)
        origins, directions, normals = np.take(self._vectors, index, axis=1)  # faster than [:, i]
        bends, starts = np.take(self._bends, index), np.take(self._starts, index)
        return bends, values - starts, origins, directions, normals

    def position(self, s: np.ndarray | float) -> np.ndarray:
        bend, u, origin, direction, normal = self._locate(s)
        if not self._bent:
            return origin + u[..., None] * direction
        curved = bend > 0
        safe = np.where(curved, bend, 1.0)
        angle = safe * u
        along = np.where(curved, np.sin(angle) / safe, u)
        across = np.where(curved, 2.0 * np.sin(0.5 * angle) ** 2 / safe, 0.0)
        return origin + along[..., None] * direction + across[..., None] * normal

    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        bend, u, _, direction, normal = self._locate(s)
        if not self._bent:
            return np.broadcast_to(direction, (*u.shape, 3)).copy()
        angle = bend * u
        return np.cos(angle)[..., None] * direction + np.sin(angle)[..., None] * normal

    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        bend, u, _, direction, normal = self._locate(s)
        if not self._bent:
            return np.zeros((*u.shape, 3))
        angle = bend * u
        return np.asarray(bend)[..., None] * (
            np.cos(angle)[..., None] * normal - np.sin(angle)[..., None] * direction
        )


class LineCurve(_CircularPieces):
    """The straight line from ``start`` (3,) to ``end`` (3,) [m]; one piece, ``"line"``.

    Attributes:
        start, end: as given. direction: the unit tangent (3,).

    Raises:
        CurveError: the points are not finite or closer than :data:`COINCIDENT`.
    """

    def __init__(self, start: object, end: object) -> None:
        self.start = _points(start, "start")
        self.end = _points(end, "end")
        chord = self.end - self.start
        length = float(np.linalg.norm(chord))
        if length < COINCIDENT:
            raise CurveError(
                f"the line's start and end coincide ({text.length(length)} apart): "
                "give two distinct points",
                index=1,
            )
        self.direction = _frozen(chord / length)
        self._set_pieces(
            [(Piece("line", 0.0, length), self.start, self.direction, np.zeros(3), 0.0)]
        )

    def __repr__(self) -> str:
        return f"LineCurve(start={self.start.tolist()}, end={self.end.tolist()})"


class ArcCurve(_CircularPieces):
    """The circular arc from ``start`` through ``via`` to ``end`` (3,) [m]; one piece, ``"arc"``.

    The circle through the three points; the arc is the one of its two arcs
    between start and end that contains via.

    Attributes:
        start, via, end: as given. centre: (3,) [m]. radius [m]. axis: the unit
            normal of the arc's plane, right-handed with the sense of travel
            (radial × tangent). angle: the angle the arc sweeps, in (0, 2π) [rad].

    Raises:
        CurveError: two points coincide (closer than :data:`COINCIDENT`), or via
            lies within :data:`COINCIDENT` of the line through start and end
            (``index`` names the point).
    """

    def __init__(self, start: object, via: object, end: object) -> None:
        self.start = _points(start, "start")
        self.via = _points(via, "via")
        self.end = _points(end, "end")
        for (first, a), (second, b), index in (
            (("start", self.start), ("via", self.via), 1),
            (("via", self.via), ("end", self.end), 2),
            (("start", self.start), ("end", self.end), 2),
        ):
            apart = float(np.linalg.norm(b - a))
            if apart < COINCIDENT:
                raise CurveError(
                    f"the arc's {first} and {second} coincide ({text.length(apart)} apart): "
                    "an arc needs three distinct points",
                    index=index,
                )
        a = self.via - self.start
        b = self.end - self.start
        normal = np.cross(a, b)
        twice_area = float(np.linalg.norm(normal))
        offset = twice_area / float(np.linalg.norm(b))  # via's distance from the line start–end
        if offset < COINCIDENT:
            raise CurveError(
                f"the arc's three points are collinear: via lies {text.length(offset)} from "
                "the line through start and end, and no circle passes through three points "
                "on a line; move via off that line, or use a line",
                index=1,
            )
        # circumcentre: start + (|a|² b×n + |b|² n×a) / (2|n|²), n = a×b
        self.centre = _frozen(
            self.start
            + (np.dot(a, a) * np.cross(b, normal) + np.dot(b, b) * np.cross(normal, a))
            / (2.0 * twice_area**2)
        )
        self.axis = _frozen(normal / twice_area)
        first = self.start - self.centre
        self.radius = float(np.linalg.norm(first))
        e1 = first / self.radius
        e2 = np.cross(self.axis, e1)
        rel = self.end - self.centre
        angle = math.atan2(float(rel @ e2), float(rel @ e1))
        self.angle = angle if angle > 0 else angle + 2.0 * math.pi
        self._e1 = _frozen(e1)
        self._set_pieces(
            [(Piece("arc", 0.0, self.radius * self.angle), self.start, e2, -e1, 1.0 / self.radius)]
        )

    def radial(self, s: np.ndarray | float) -> np.ndarray:
        """The unit vector from the centre to p(s): (3,) or (N, 3)."""
        _, u, *_ = self._locate(s)
        angle = u / self.radius
        return np.cos(angle)[..., None] * self._e1 + np.sin(angle)[..., None] * self._vectors[1, 0]

    def radial_rate(self, s: np.ndarray | float) -> np.ndarray:
        """d radial/ds = tangent/radius [1/m]: (3,) or (N, 3)."""
        return self.tangent(s) / self.radius

    def __repr__(self) -> str:
        return (
            f"ArcCurve(start={self.start.tolist()}, via={self.via.tolist()}, "
            f"end={self.end.tolist()})"
        )


class PolylineCurve(_CircularPieces):
    """Straight segments between ``vertices`` (M, 3) [m], M ≥ 2, each interior corner
    rounded by the circular arc of ``blend_radius`` [m] tangent to both segments.

    Pieces: segment k runs from vertex k − 1 to vertex k (k = 1 … M − 1, the part
    the blends leave of it; a part of zero length is left out), blend k rounds
    vertex k: ``"segment 1 of the polyline"``, ``"blend 1 of the polyline"``,
    ``"segment 2 of the polyline"`` … A corner that goes straight on (turning by
    at most :data:`STRAIGHT`) has no blend.

    Attributes:
        vertices, blend_radius: as given. turns: (M,) the turn at every vertex [rad],
            0 at the ends.

    Raises:
        CurveError: vertices not finite, fewer than 2, or consecutive ones
            coinciding; a corner that turns back (180°); a corner that is not
            straight with ``blend_radius = 0`` (it would have no tangent); a blend
            that does not fit (the tangent points of neighbouring blends overlap or
            leave a segment), naming the vertex and the largest ``blend_radius``
            that fits there. ``index`` is the vertex.
    """

    def __init__(self, vertices: object, blend_radius: float) -> None:
        self.vertices = _points(vertices, "vertices", rows=-1)
        radius = float(blend_radius)
        if not (math.isfinite(radius) and radius >= 0):
            raise CurveError(f"blend_radius = {blend_radius!r} must be a finite number >= 0 [m]")
        self.blend_radius = radius
        points = self.vertices
        if len(points) < 2:
            raise CurveError(f"a polyline needs at least 2 vertices, got {len(points)}")
        chords = np.diff(points, axis=0)
        lengths = np.linalg.norm(chords, axis=1)
        for k, apart in enumerate(lengths):
            if apart < COINCIDENT:
                raise CurveError(
                    f"vertices {k} and {k + 1} coincide ({text.length(float(apart))} apart): "
                    "remove one of them",
                    index=k + 1,
                )
        directions = chords / lengths[:, None]
        corners = len(points) - 2
        turns = np.zeros(len(points))  # the turn at every vertex [rad], 0 at the ends
        if corners:
            incoming, outgoing = directions[:-1], directions[1:]
            turns[1:-1] = np.arctan2(
                np.linalg.norm(np.cross(incoming, outgoing), axis=1),
                np.einsum("ij,ij->i", incoming, outgoing),
            )
        bent = turns > STRAIGHT
        reversal = math.pi - turns < STRAIGHT
        # tangent distance per unit radius, tan(turn / 2), 0 where straight
        tans = np.where(bent & ~reversal, np.tan(0.5 * np.where(reversal, 0.0, turns)), 0.0)
        # the largest radius each segment takes, and each vertex (its two segments)
        with np.errstate(divide="ignore"):
            segment_max = np.where(
                tans[:-1] + tans[1:] > 0, lengths / (tans[:-1] + tans[1:]), np.inf
            )
        vertex_max = np.full(len(points), np.inf)
        vertex_max[1:-1] = np.minimum(segment_max[:-1], segment_max[1:])
        overall = float(segment_max.min())
        for k in range(1, len(points) - 1):
            if reversal[k]:
                raise CurveError(
                    f"the polyline turns back on itself at vertex {k} "
                    f"({text.angle(float(turns[k]))}): no blend can round a reversal; "
                    "remove the vertex or move it off the line of its neighbours",
                    index=k,
                )
        for k in range(1, len(points) - 1):
            if bent[k] and radius == 0:
                raise CurveError(
                    f"the polyline has a sharp corner at vertex {k} (it turns by "
                    f"{text.angle(float(turns[k]))}) and blend_radius = 0: a path has no "
                    "tangent at a sharp corner; give a blend_radius > 0 (the largest that "
                    f"fits at vertex {k} is {text.length(_down(float(vertex_max[k])))})",
                    index=k,
                )
        for k in range(1, len(points) - 1):
            if bent[k] and radius > vertex_max[k] * (1 + 1e-12):
                segment = k if segment_max[k - 1] <= segment_max[k] else k + 1
                ends = [j for j in (segment - 1, segment) if tans[j] > 0]
                needed = radius * float(tans[segment - 1] + tans[segment])
                blends = (
                    f"the blends at vertices {ends[0]} and {ends[1]} need"
                    if len(ends) == 2
                    else f"the blend at vertex {ends[0]} needs"
                )
                raise CurveError(
                    f"blend_radius = {text.length(radius)} does not fit at vertex {k}: "
                    f"{blends} {text.length(needed)} of segment {segment} (vertices "
                    f"{segment - 1} to {segment}), which is "
                    f"{text.length(float(lengths[segment - 1]))} long; the largest "
                    f"blend_radius that fits at vertex {k} is "
                    f"{text.length(_down(float(vertex_max[k])))} (on the whole polyline "
                    f"{text.length(_down(overall))})",
                    index=k,
                )
        cut = radius * tans  # tangent distance at every vertex [m]
        pieces: list[tuple[Piece, np.ndarray, np.ndarray, np.ndarray, float]] = []
        s = 0.0
        for k in range(1, len(points)):
            direction = directions[k - 1]
            straight = float(lengths[k - 1] - cut[k - 1] - cut[k])
            if straight > 1e-12 * lengths[k - 1]:  # else the blends meet: no straight part
                origin = points[k - 1] + cut[k - 1] * direction
                name = f"segment {k} of the polyline"
                pieces.append((Piece(name, s, s + straight), origin, direction, np.zeros(3), 0.0))
                s += straight
            if k < len(points) - 1 and bent[k]:
                outgoing = directions[k]
                towards = outgoing - math.cos(float(turns[k])) * direction
                normal = towards / np.linalg.norm(towards)
                arc = radius * float(turns[k])
                origin = points[k] - cut[k] * direction
                name = f"blend {k} of the polyline"
                pieces.append((Piece(name, s, s + arc), origin, direction, normal, 1.0 / radius))
                s += arc
        self.turns = _frozen(turns)
        self._set_pieces(pieces)

    def __repr__(self) -> str:
        return (
            f"PolylineCurve(vertices={self.vertices.tolist()}, blend_radius={self.blend_radius!r})"
        )


_DEGREE = 8
"""Degree of the Chebyshev series of the speed |dp/dt| per arc-length interval."""

_NODES = np.cos(np.pi * (np.arange(_DEGREE + 1) + 0.5) / (_DEGREE + 1))
"""Chebyshev points of the first kind on [-1, 1]."""

_TO_SERIES = (2.0 / (_DEGREE + 1)) * np.cos(
    np.pi * np.outer(np.arange(_DEGREE + 1) + 0.5, np.arange(_DEGREE + 1)) / (_DEGREE + 1)
)
_TO_SERIES[:, 0] *= 0.5
"""Values at :data:`_NODES` (…, D + 1) @ this = the Chebyshev coefficients (…, D + 1)."""

_GAUSS_NODES, _GAUSS_WEIGHTS = legendre.leggauss(2 * (_DEGREE + 1))
"""Gauss–Legendre rule on [-1, 1], exact for polynomials of degree 4D + 3."""

_SERIES_INTEGRALS = np.array(
    [2.0 / (1.0 - m * m) if m % 2 == 0 else 0.0 for m in range(_DEGREE + 1)]
)
"""∫ T_m over [-1, 1]."""

_QUADRATURE = 1e-14
"""Relative agreement of the series and Gauss–Legendre on every interval (else it is split)."""

_SMOOTHING_STEP = 1.02
"""The fit's smoothing parameter is searched to within this factor."""

_REPARAMETERISATIONS = 2
"""How many times the fit moves the points' parameters to their feet on the curve."""

_CACHED = 16384
"""A PointsCurve keeps the located s of its last call up to this many values (a planner
asks for position, tangent and curvature at the same s)."""

# rows of PointsCurve._table, one column per arc-length interval
_START, _SPAN, _SLOPES, _ARC = 0, 1, 2, 4  # s at its start, its arc length, dt/dσ at ±1, A(t)
_CUBIC = _ARC + _DEGREE + 2  # P0, P1, P2, P3 (3 rows each): p = Σ P_m t^m
_DOUBLE = _CUBIC + 12  # 2 P2
_TRIPLE = _DOUBLE + 3  # 3 P3


class PointsCurve(Curve):
    """A smooth curve fitted to measured ``points`` (M, 3) [m], M ≥ 2, ordered along the
    seam, passing within ``fit_tolerance`` [m] of every point; one piece, ``"fitted curve"``.

    The fit, smoothest first:

    - the line, if one passes within the tolerance of every point: the
      total-least-squares line, from the first point's projection on it to the
      last's (for 2 points, the line through them);
    - else a cubic spline f(u) minimising Σ|f(u_i) − x_i|² + λ ∫|f‴(u)|² du: the
      penalty is on the change of curvature (a circle costs little, a wiggle much; the
      ends are free, no zero curvature is forced there), and λ is the largest
      (bisection on log λ, to within 2 %) for which every point lies within the
      tolerance of the curve. A point's distance from the curve is measured from its
      foot on it (Newton's method on |f(u) − x|² from the point's parameter; never
      more than the distance at that parameter); for the first and last points, from
      the curve's ends, so that the curve starts and ends within the tolerance of them.
      The knots are equally spaced in u, a tolerance apart (at most one span per
      point; doubled while no λ fits). The parameters u_i start as the chord
      lengths between the points and are then moved, twice, to the arc length of each
      point's foot on the fitted curve, and the curve fitted again (dense noisy points
      have chords much longer than the seam between them).

    The spline is C2 (its curvature is continuous; the change of curvature may jump
    at the knots) and is reparameterised by arc length (see the module docstring).

    Attributes:
        points, fit_tolerance: as given.
        max_distance: the largest distance [m] of a point from the curve, as
            measured for the fit (≤ fit_tolerance).
        smoothing: λ [m⁵]; ``inf`` for the line; 0 if no λ fits even with a span
            per point, and the curve is the natural cubic spline through the points.

    Raises:
        CurveError: points not finite, fewer than 2 or consecutive ones coinciding
            (``index`` names the row); a fit_tolerance that is not a positive number.
    """

    def __init__(self, points: object, fit_tolerance: float) -> None:
        self.points = _points(points, "points", rows=-1)
        tolerance = float(fit_tolerance)
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise CurveError(f"fit_tolerance = {fit_tolerance!r} must be a finite number > 0 [m]")
        self.fit_tolerance = tolerance
        points = self.points
        if len(points) < 2:
            raise CurveError(
                f"a fitted curve needs at least 2 points, got {len(points)}: "
                "give the seam's measured points in order along it",
            )
        chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
        for k, apart in enumerate(chords):
            if apart < COINCIDENT:
                raise CurveError(
                    f"points {k} and {k + 1} coincide ({text.length(float(apart))} apart): "
                    "remove the repeated point",
                    index=k + 1,
                )
        self._line: LineCurve | None = None
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # the last s located
        line = _line_fit(points, tolerance)
        if line is not None:
            self._line, self.max_distance = line
            self.smoothing = math.inf
            self.length = self._line.length
            self._pieces = (Piece("fitted curve", 0.0, self.length),)
            return
        spline, fitted = _fit_points(points, tolerance)
        self.smoothing = 0.0 if fitted is None else fitted.smoothing
        self.max_distance = 0.0 if fitted is None else fitted.largest
        breaks = np.unique(spline.t) if isinstance(spline, BSpline) else spline.x
        self._build_table(spline, breaks)
        self._pieces = (Piece("fitted curve", 0.0, self.length),)

    def _build_table(self, spline: BSpline | CubicSpline, breaks: np.ndarray) -> None:
        """The arc-length table: the knot spans, split where the speed's series needs it.

        Interval i covers u ∈ [c_i − h_i, c_i + h_i], t = (u − c_i)/h_i ∈ [−1, 1]:
        p = P0 + t P1 + t² P2 + t³ P3 (the spline's cubic there) and the arc length
        from its start A_i(t) = Σ a_m T_m(t), the integral of g = |dp/dt|.
        """
        lower, upper = breaks[:-1], breaks[1:]
        done_lower, done_upper = [], []
        for _ in range(40):
            centre, half = 0.5 * (lower + upper), 0.5 * (upper - lower)
            cubic = _cubic(spline, centre, half)
            nodes = _speed(cubic, np.broadcast_to(_NODES, (len(centre), _DEGREE + 1)))
            series = nodes @ _TO_SERIES
            gauss = _speed(cubic, np.broadcast_to(_GAUSS_NODES, (len(centre), len(_GAUSS_NODES))))
            by_gauss = gauss @ _GAUSS_WEIGHTS
            good = (np.abs(series @ _SERIES_INTEGRALS - by_gauss) <= _QUADRATURE * by_gauss) & (
                np.abs(series[:, -2:]).sum(axis=1) <= _QUADRATURE * np.abs(series[:, 0])
            )
            done_lower.append(lower[good])
            done_upper.append(upper[good])
            if good.all():
                break
            lower, upper = lower[~good], upper[~good]
            middle = 0.5 * (lower + upper)
            lower, upper = np.concatenate([lower, middle]), np.concatenate([middle, upper])
        else:
            raise CurveError(  # a cusp: the speed vanishes (the smoothing keeps it away)
                "the fitted curve's arc length cannot be integrated to 1e-14 near "
                f"u = {float(lower[0])!r} m of its parameter (a cusp); give more points "
                "or a smaller fit_tolerance there"
            )
        order = np.argsort(np.concatenate(done_lower))
        lower = np.concatenate(done_lower)[order]
        upper = np.concatenate(done_upper)[order]
        centre, half = 0.5 * (lower + upper), 0.5 * (upper - lower)
        cubic = _cubic(spline, centre, half)
        series = _speed(cubic, np.broadcast_to(_NODES, (len(centre), _DEGREE + 1))) @ _TO_SERIES
        gauss = _speed(cubic, np.broadcast_to(_GAUSS_NODES, (len(centre), len(_GAUSS_NODES))))
        spans = gauss @ _GAUSS_WEIGHTS  # arc length of every interval (Gauss–Legendre)
        starts = np.concatenate([[0.0], np.cumsum(spans)])
        arc = chebyshev.chebint(series, lbnd=-1, axis=1)  # A_i(t), A_i(-1) = 0
        ends = _speed(cubic, np.broadcast_to([-1.0, 1.0], (len(centre), 2)))
        # Newton converges quadratically: after a step with residual r the error is
        # about |g'| / (2 g²) r²; stop once that is below rounding
        speed, rate = _speed_and_rate(cubic, np.broadcast_to(_NODES, (len(centre), _DEGREE + 1)))
        gain = float(np.max(np.abs(rate) / speed**2))
        self.length = float(starts[-1])
        self._newton_stop = math.sqrt(2e-16 * self.length / max(gain, 1e-300))
        p0, p1, p2, p3 = cubic
        self._table = _frozen(
            np.concatenate(
                [
                    starts[None, :-1],
                    spans[None],
                    (spans[:, None] / ends).T,  # dt/dσ at t = -1, 1 (the Hermite guess)
                    arc.T,
                    p0.T,
                    p1.T,
                    p2.T,
                    p3.T,
                    2 * p2.T,
                    3 * p3.T,
                ]
            )
        )

    def _locate(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
        """(the table's rows (C, N) of every s's interval, t (N,), s's shape): Newton's
        method on A_i(t) = s − start_i from a cubic Hermite guess."""
        values = self._s(s)
        shape = values.shape
        values = values.reshape(-1)
        cached = self._last
        if cached is not None and np.array_equal(cached[0], values):
            return cached[1], cached[2], shape  # position, tangent, curvature at the same s
        index = np.searchsorted(self._table[_START], values, side="right") - 1
        np.clip(index, 0, self._table.shape[1] - 1, out=index)
        rows = np.take(self._table, index, axis=1)
        target = values - rows[_START]
        sigma = target / rows[_SPAN]
        # t(σ) with t(0) = -1, t(1) = 1 and dt/dσ = span / g at both ends
        t = (
            2 * (3 - 2 * sigma) * sigma**2
            - 1
            + sigma * (sigma - 1) ** 2 * rows[_SLOPES]
            + sigma**2 * (sigma - 1) * rows[_SLOPES + 1]
        )
        arc = rows[_ARC : _ARC + _DEGREE + 2]
        for _ in range(12):
            residual = _clenshaw(arc, t) - target
            velocity = _velocity(rows, t)
            t = np.clip(t - residual / np.sqrt(np.einsum("ij,ij->j", velocity, velocity)), -1, 1)
            if not residual.size or np.max(np.abs(residual)) <= self._newton_stop:
                break
        if values.size <= _CACHED:
            self._last = (values.copy(), rows, t)
        return rows, t, shape

    def position(self, s: np.ndarray | float) -> np.ndarray:
        if self._line is not None:
            return self._line.position(s)
        rows, t, shape = self._locate(s)
        p0, p1, p2, p3 = (rows[_CUBIC + 3 * m : _CUBIC + 3 * m + 3] for m in range(4))
        return _points_out(p0 + t * (p1 + t * (p2 + t * p3)), shape)

    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        if self._line is not None:
            return self._line.tangent(s)
        rows, t, shape = self._locate(s)
        velocity = _velocity(rows, t)
        return _points_out(velocity / np.sqrt(np.einsum("ij,ij->j", velocity, velocity)), shape)

    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        if self._line is not None:
            return self._line.curvature(s)
        rows, t, shape = self._locate(s)
        velocity = _velocity(rows, t)
        acceleration = rows[_DOUBLE : _DOUBLE + 3] + (2 * t) * rows[_TRIPLE : _TRIPLE + 3]
        squared = np.einsum("ij,ij->j", velocity, velocity)
        along = np.einsum("ij,ij->j", acceleration, velocity)
        return _points_out((acceleration - (along / squared) * velocity) / squared, shape)

    def pieces(self) -> tuple[Piece, ...]:
        return self._pieces

    def __repr__(self) -> str:
        return f"PointsCurve(<{len(self.points)} points>, fit_tolerance={self.fit_tolerance!r})"


def _cubic(
    spline: BSpline | CubicSpline, centre: np.ndarray, half: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The spline's cubic in t = (u − centre)/half on each interval: P0..P3, each (I, 3)."""
    h = half[:, None]
    return (
        spline(centre),
        spline(centre, 1) * h,
        spline(centre, 2) * h**2 / 2,
        spline(centre, 3) * h**3 / 6,
    )


def _speed(cubic: tuple[np.ndarray, ...], t: np.ndarray) -> np.ndarray:
    """g = |dp/dt| at t (I, n) on each interval: (I, n)."""
    _, p1, p2, p3 = (c[:, None, :] for c in cubic)
    t = t[..., None]
    return np.linalg.norm(p1 + t * (2 * p2 + 3 * t * p3), axis=-1)


def _speed_and_rate(cubic: tuple[np.ndarray, ...], t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """g = |dp/dt| and dg/dt at t (I, n) on each interval: (I, n) each."""
    _, p1, p2, p3 = (c[:, None, :] for c in cubic)
    t = t[..., None]
    velocity = p1 + t * (2 * p2 + 3 * t * p3)
    speed = np.linalg.norm(velocity, axis=-1)
    return speed, np.einsum("...i,...i->...", velocity, 2 * p2 + 6 * t * p3) / speed


def _clenshaw(series: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Σ_m series[m] T_m(t), per point: series (n, *t.shape), t any shape."""
    b1 = np.zeros_like(t)
    b2 = np.zeros_like(t)
    twice = 2.0 * t
    for m in range(len(series) - 1, 0, -1):
        b1, b2 = twice * b1 - b2 + series[m], b1
    return t * b1 - b2 + series[0]


def _line_fit(points: np.ndarray, tolerance: float) -> tuple[LineCurve, float] | None:
    """The total-least-squares line through ``points`` as a curve from the first point's
    projection to the last's, and the largest distance of a point from it, if that is
    within ``tolerance``; for 2 points the line through them."""
    if len(points) == 2:
        return LineCurve(points[0], points[1]), 0.0
    centroid = points.mean(axis=0)
    direction = np.linalg.svd(points - centroid, full_matrices=False)[2][0]
    along = (points - centroid) @ direction
    if along[-1] < along[0]:
        direction, along = -direction, -along
    if along[-1] - along[0] < COINCIDENT:
        return None
    clipped = np.clip(along, along[0], along[-1])  # the distance to the segment, not the line
    distance = np.linalg.norm(points - centroid - clipped[:, None] * direction, axis=1)
    largest = float(distance.max())
    if largest > tolerance:
        return None
    start, end = centroid + along[0] * direction, centroid + along[-1] * direction
    return LineCurve(start, end), largest


def _projections(
    spline: BSpline, parameter: np.ndarray, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each point's distance from the curve (M,) [m] and the parameter of its foot (M,).

    The first and last points: from the curve's ends. The others: projected on the
    curve by Newton's method on |f(u) − x|² from their own parameter, within the
    curve's parameter range; where that ends farther, the point at its parameter.
    """
    low, high = parameter[0], parameter[-1]
    at_parameter = np.linalg.norm(spline(parameter) - points, axis=1)
    u = parameter[1:-1].copy()
    x = points[1:-1]
    for _ in range(6):
        offset = spline(u) - x
        velocity = spline(u, 1)
        slope = np.einsum("ij,ij->i", velocity, offset)
        curvature = np.einsum("ij,ij->i", velocity, velocity) + np.einsum(
            "ij,ij->i", spline(u, 2), offset
        )
        step = np.where(curvature > 0, slope / np.where(curvature > 0, curvature, 1.0), 0.0)
        u = np.clip(u - step, low, high)
    projected = np.linalg.norm(spline(u) - x, axis=1)
    closer = projected < at_parameter[1:-1]
    distance = at_parameter.copy()
    distance[1:-1] = np.where(closer, projected, at_parameter[1:-1])
    feet = parameter.copy()
    feet[1:-1] = np.where(closer, u, parameter[1:-1])
    return distance, feet


def _penalised_spline(
    parameter: np.ndarray, points: np.ndarray, spans: int
) -> Callable[[float], BSpline]:
    """The cubic splines f(u) on ``spans`` equal knot spans over the range of ``parameter``
    (M,) [m] minimising Σ|f(u_i) − x_i|² + λ ∫|f‴(u)|² du, as a function of λ > 0 [m⁵].

    The normal equations (BᵀB + λG) c = Bᵀx are banded (bandwidth 3): B is the
    B-spline basis at the parameters (in any order), G the penalty's Gram matrix; f‴
    is constant on every knot span, D c its values there (three difference steps of the
    coefficients).
    """
    grid = np.linspace(parameter[0], parameter[-1], spans + 1)
    knots = np.concatenate([[grid[0]] * 3, grid, [grid[-1]] * 3])
    size = len(knots) - 4  # spans + 3 coefficients
    basis = BSpline.design_matrix(np.clip(parameter, grid[0], grid[-1]), knots, 3)
    normal = (basis.T @ basis).tocsr()
    right = basis.T @ points
    # f‴ on every span: the derivative of a degree-p spline has the coefficients
    # p (c[i+1] − c[i]) / (t[i+p+1] − t[i+1]) on the knots t[1:-1]
    derivative = sparse.identity(size, format="csr")
    t = knots
    for degree in (3, 2, 1):
        scale = degree / (t[degree + 1 : len(t) - 1] - t[1 : len(t) - degree - 1])
        rows = len(scale)
        difference = sparse.diags([-scale, scale], [0, 1], shape=(rows, rows + 1), format="csr")
        derivative = difference @ derivative
        t = t[1:-1]
    gram = (derivative.T @ sparse.diags(np.diff(grid)) @ derivative).tocsr()  # |i − j| ≤ 3
    upper_normal = np.zeros((4, size))
    upper_gram = np.zeros((4, size))
    for offset in range(4):
        upper_normal[3 - offset, offset:] = normal.diagonal(offset)
        upper_gram[3 - offset, offset:] = gram.diagonal(offset)

    def fit(smoothing: float) -> BSpline:
        coefficients = solveh_banded(upper_normal + smoothing * upper_gram, right)
        return BSpline(knots, coefficients, 3)

    return fit


@dataclass(frozen=True)
class _Fit:
    spline: BSpline
    smoothing: float  # λ [m⁵]
    largest: float  # the largest distance of a point [m]
    feet: np.ndarray  # the parameter of every point's foot on the curve (M,)


def _smoothing_fit(parameter: np.ndarray, points: np.ndarray, tolerance: float) -> _Fit | None:
    """The smoothest spline in ``parameter`` (M,) [m] within ``tolerance`` of every point,
    or None if none is (see :class:`PointsCurve`).

    The distance grows with λ; small λ may chase the noise into near-cusps (the speed
    |f'(u)| far below its median), which do not count as fits. So λ is scanned upwards
    by factors of 10 until the distance passes the tolerance (downwards if no λ fitted),
    then bisected between the largest that fitted and the next one up.
    """
    extent = float(parameter[-1] - parameter[0])
    spans = max(2, min(len(points) - 1, math.ceil(extent / tolerance)))
    while True:  # knots a tolerance apart; more where a corner needs them, up to one per point
        fitted = _smoothing_search(parameter, points, tolerance, spans)
        if fitted is not None or spans >= len(points) - 1:
            return fitted
        spans = min(2 * spans, len(points) - 1)


def _smoothing_search(
    parameter: np.ndarray, points: np.ndarray, tolerance: float, spans: int
) -> _Fit | None:
    """:func:`_smoothing_fit` on ``spans`` knot spans."""
    extent = float(parameter[-1] - parameter[0])
    penalised = _penalised_spline(parameter, points, spans)
    samples = np.linspace(parameter[0], parameter[-1], 4 * spans + 1)

    def fit(smoothing: float) -> tuple[_Fit | None, float]:
        """(the fit, unless it has a near-cusp; its largest distance from a point)."""
        try:
            spline = penalised(smoothing)
        except LinAlgError:  # λ too small for the factorisation to be positive definite
            return None, 0.0
        distance, feet = _projections(spline, parameter, points)
        largest = float(distance.max())
        speed = np.linalg.norm(spline(samples, 1), axis=1)
        if speed.min() < 0.1 * np.median(speed):
            return None, largest
        return _Fit(spline, smoothing, largest, feet), largest

    spacing = extent / spans
    start = spacing**5 * 1e-3  # λ of the order spacing⁵ smooths over about one span
    ceiling = extent**5 * 1e12  # beyond it: as smooth as a parabola in u
    best: _Fit | None = None
    smoothing = start
    while smoothing <= ceiling:
        trial, largest = fit(smoothing)
        if largest > tolerance:
            break
        best = trial or best
        smoothing *= 10
    else:
        if best is not None:
            return best
    smoothing = start / 10
    while best is None and smoothing >= spacing**5 * 1e-12:
        trial, largest = fit(smoothing)
        if largest <= tolerance:
            best = trial
        smoothing /= 10
    if best is None:
        return None
    lower, upper = best.smoothing, best.smoothing * 10
    while upper / lower > _SMOOTHING_STEP:
        middle = math.sqrt(lower * upper)
        trial, largest = fit(middle)
        if trial is not None and largest <= tolerance:
            lower, best = middle, trial
        else:
            upper = middle
    return best


def _arc_length_at(spline: BSpline, low: float, high: float, u: np.ndarray) -> np.ndarray:
    """The arc length of ``spline`` from ``low`` to every ``u`` (approximate, for a parameter:
    chords of 16 samples per knot span)."""
    spans = len(np.unique(spline.t)) - 1
    grid = np.linspace(low, high, 16 * spans + 1)
    chords = np.linalg.norm(np.diff(spline(grid), axis=0), axis=1)
    return np.interp(u, grid, np.concatenate([[0.0], np.cumsum(chords)]))


def _fit_points(points: np.ndarray, tolerance: float) -> tuple[BSpline | CubicSpline, _Fit | None]:
    """The spline of :class:`PointsCurve` (and its fit; None for the fallback through the
    points): chord-length parameters first, then each point's parameter moved to the arc
    length of its foot on the fitted curve, twice (dense noisy points have chords far longer
    than the seam between them)."""
    chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
    parameter = np.concatenate([[0.0], np.cumsum(chords)])
    fitted = _smoothing_fit(parameter, points, tolerance)
    if fitted is None:  # the spline through the points, a limit of the fit as λ → 0
        return CubicSpline(parameter, points, bc_type="natural"), None
    for _ in range(_REPARAMETERISATIONS):
        corrected = _arc_length_at(fitted.spline, parameter[0], parameter[-1], fitted.feet)
        if np.max(np.abs(corrected - parameter)) <= 1e-3 * tolerance:
            break
        again = _smoothing_fit(corrected, points, tolerance)
        if again is None:
            break
        parameter, fitted = corrected, again
    return fitted.spline, fitted


def _velocity(rows: np.ndarray, t: np.ndarray) -> np.ndarray:
    """dp/dt = P1 + t (2 P2 + t 3 P3) from the table's rows: (3, N)."""
    return rows[_CUBIC + 3 : _CUBIC + 6] + t * (
        rows[_DOUBLE : _DOUBLE + 3] + t * rows[_TRIPLE : _TRIPLE + 3]
    )


def _points_out(values: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """(3, N) as (*shape, 3)."""
    return np.ascontiguousarray(values.T).reshape(*shape, 3)
