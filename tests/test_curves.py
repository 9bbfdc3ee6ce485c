"""Tests of mwr_opt.curves: every kind against finite differences and fine polylines, the
arc against an independent circumcircle, the polyline's blends against their geometry,
the fitted curve against the points it was fitted to and the seam they were measured on.

Every reference is computed here, from the curve's inputs or its public evaluations.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from mwr_opt.curves import (
    ArcCurve,
    Curve,
    CurveError,
    LineCurve,
    PointsCurve,
    PolylineCurve,
)

EPS = np.finfo(float).eps
L_SHAPE = np.array([[0.45, 0.0, 0.05], [0.45, 0.4, 0.05], [0.65, 0.4, 0.05]])
BLEND = 0.02  # [m]
NOISE = 1e-4  # ±0.1 mm, uniform [m]
FIT_TOLERANCE = 2.5e-4  # [m]


# ---- the curves every generic test runs on ------------------------------------------------


@dataclass(frozen=True)
class Case:
    curve: Curve
    start: np.ndarray  # where position(0) must be
    end: np.ndarray  # where position(length) must be
    end_tolerance: float  # [m]
    bend: float | None  # the largest curvature [1/m] of a curve made of circles; None: a fit


def _circumcircle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre and radius of the triangle abc by barycentric weights and R = abc / (4 area)."""
    la, lb, lc = np.linalg.norm(b - c), np.linalg.norm(c - a), np.linalg.norm(a - b)
    wa = la**2 * (lb**2 + lc**2 - la**2)
    wb = lb**2 * (lc**2 + la**2 - lb**2)
    wc = lc**2 * (la**2 + lb**2 - lc**2)
    centre = (wa * a + wb * b + wc * c) / (wa + wb + wc)
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a))
    return centre, float(la * lb * lc / (4 * area))


def _noisy(points: np.ndarray, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return points + rng.uniform(-NOISE, NOISE, size=points.shape)


ARC_CENTRE = np.array([0.5, 0.1, 0.05])
ARC_RADIUS = 0.15


def _true_arc(count: int) -> np.ndarray:
    angle = np.linspace(0.0, 2 * np.pi / 3, count)
    return ARC_CENTRE + ARC_RADIUS * np.c_[np.cos(angle), np.sin(angle), np.zeros(count)]


def _true_line(count: int) -> np.ndarray:
    return np.linspace([0.45, 0.0, 0.05], [0.5, 0.4, 0.12], count)


def _cases() -> dict[str, Case]:
    arc_points = np.array([[0.6, 0.1, 0.0], [0.5, 0.25, 0.1], [0.3, 0.2, 0.05]])
    _, arc_radius = _circumcircle(*arc_points)
    polyline = np.array(
        [
            [0, 0, 0],
            [0.2, 0, 0],
            [0.3, 0.1, 0.05],
            [0.4, 0.2, 0.1],
            [0.4, 0.3, 0.3],
            [0.1, 0.3, 0.3],
        ]
    )  # vertex 2 goes straight on: it has no blend
    arc_fit = _noisy(_true_arc(60), seed=7)
    wiggly = _noisy(_true_line(40), seed=8)  # a tolerance below the noise: no line fits
    return {
        "line": Case(LineCurve(L_SHAPE[0], L_SHAPE[1]), L_SHAPE[0], L_SHAPE[1], 0.0, 0.0),
        "arc": Case(ArcCurve(*arc_points), arc_points[0], arc_points[2], 0.0, 1 / arc_radius),
        "L-shape": Case(PolylineCurve(L_SHAPE, BLEND), L_SHAPE[0], L_SHAPE[-1], 0.0, 1 / BLEND),
        "polyline": Case(PolylineCurve(polyline, 0.03), polyline[0], polyline[-1], 0.0, 1 / 0.03),
        "fitted arc": Case(
            PointsCurve(arc_fit, FIT_TOLERANCE), arc_fit[0], arc_fit[-1], FIT_TOLERANCE, None
        ),
        "fitted noise": Case(PointsCurve(wiggly, 5e-5), wiggly[0], wiggly[-1], 5e-5, None),
    }


CASES = _cases()
KINDS = list(CASES)


@pytest.fixture(params=KINDS)
def case(request: pytest.FixtureRequest) -> Case:
    return CASES[request.param]


def _inside_pieces(curve: Curve, count: int, margin: float) -> np.ndarray:
    """``count`` s spread over the curve, none within ``margin`` of a piece boundary."""
    s = np.linspace(0.0, curve.length, count)
    bounds = np.array([piece.start for piece in curve.pieces()] + [curve.length])
    far = np.abs(s[:, None] - bounds[None, :]).min(axis=1) > margin
    return s[far]


def _curvature_rate_bound(case: Case) -> float:
    """A bound on |d curvature/ds| [1/m²]: κ² for circles; for a fit, twice the largest
    difference quotient of the curvature on a fine grid."""
    if case.bend is not None:
        return case.bend**2
    s = np.linspace(0.0, case.curve.length, 20001)
    quotient = np.linalg.norm(np.diff(case.curve.curvature(s), axis=0), axis=1) / np.diff(s)
    return 2.0 * float(quotient.max())


def _central_difference(function, s: np.ndarray, h: float) -> np.ndarray:
    ahead, behind = s + h, s - h
    return (function(ahead) - function(behind)) / (ahead - behind)[:, None]


# ---- every kind -------------------------------------------------------------------------------


def test_the_ends_are_the_given_points(case: Case):
    curve = case.curve
    scale = max(1.0, float(np.abs(case.start).max()), float(np.abs(case.end).max()))
    allowed = case.end_tolerance + 4 * EPS * scale
    assert np.linalg.norm(curve.position(0.0) - case.start) <= allowed
    assert np.linalg.norm(curve.position(curve.length) - case.end) <= allowed


def test_the_tangent_is_unit_and_the_derivative_of_position(case: Case):
    curve = case.curve
    h = 1e-6
    s = _inside_pieces(curve, 2001, 3 * h)
    tangent = curve.tangent(s)
    np.testing.assert_allclose(np.linalg.norm(tangent, axis=1), 1.0, rtol=0, atol=4 * EPS)
    scale = float(np.abs(curve.position(s)).max())
    # Taylor: |FD − p'| ≤ h²/6 max|p'''|, p''' = d curvature/ds; rounding ≤ 8 ε |p| / h
    allowed = h**2 / 6 * _curvature_rate_bound(case) + 8 * EPS * scale / h
    error = np.linalg.norm(_central_difference(curve.position, s, h) - tangent, axis=1)
    assert error.max() <= allowed


def test_the_curvature_is_the_derivative_of_the_tangent(case: Case):
    curve = case.curve
    if case.bend is not None:  # circles: T''' has |T'''| = κ³, Taylor to second order
        h = 2e-7
        allowed = h**2 / 6 * case.bend**3 + 8 * EPS / h
    else:  # a cubic spline's curvature has kinks: |FD − T'| ≤ h/2 max|T''|
        h = 1e-8
        allowed = h / 2 * _curvature_rate_bound(case) + 8 * EPS / h
    s = _inside_pieces(curve, 2001, 3 * h)
    error = np.linalg.norm(_central_difference(curve.tangent, s, h) - curve.curvature(s), axis=1)
    assert error.max() <= allowed


def test_the_curvature_is_perpendicular_to_the_tangent(case: Case):
    curve = case.curve
    s = np.linspace(0.0, curve.length, 5001)
    curvature = curve.curvature(s)
    along = np.einsum("ij,ij->i", curvature, curve.tangent(s))
    assert np.all(np.abs(along) <= 1e-12 * (1 + np.linalg.norm(curvature, axis=1)))


def _polyline_length(curve: Curve, lower: float, upper: float, count: int) -> float:
    """The arc length between two s by fine polylines through position(s), Richardson
    extrapolated (a chord errs by κ²Δ³/24)."""

    def chords(n: int) -> float:
        points = curve.position(np.linspace(lower, upper, n + 1))
        return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())

    return (4 * chords(2 * count) - chords(count)) / 3


def test_the_arc_length_between_s_values_is_the_length_of_the_curve(case: Case):
    """Line, arc and polyline are exact by construction; the fitted curve is held to the
    same 1e-9 relative (its arc length comes from quadrature and Newton's method)."""
    curve = case.curve
    rng = np.random.default_rng(11)
    assert abs(_polyline_length(curve, 0.0, curve.length, 100_000) - curve.length) <= (
        1e-9 * curve.length
    )
    for lower, upper in np.sort(rng.uniform(0.0, curve.length, size=(5, 2)), axis=1):
        measured = _polyline_length(curve, lower, upper, 20_000)
        assert abs(measured - (upper - lower)) <= 1e-9 * curve.length


def test_position_lies_at_arc_length_s(case: Case):
    """The cumulative polyline length at every sample is its s (to 1e-9 of the length)."""
    curve = case.curve
    s = np.linspace(0.0, curve.length, 200_001)
    cumulative = np.concatenate(
        [[0.0], np.cumsum(np.linalg.norm(np.diff(curve.position(s), axis=0), axis=1))]
    )
    assert np.abs(cumulative - s).max() <= 1e-9 * curve.length


def test_vectorised_calls_equal_scalar_calls(case: Case):
    curve = case.curve
    rng = np.random.default_rng(5)
    s = np.concatenate([[0.0, curve.length], rng.uniform(0.0, curve.length, 30)])
    for method in (curve.position, curve.tangent, curve.curvature):
        vectorised = method(s)
        assert vectorised.shape == (len(s), 3)
        scalar = np.array([method(float(value)) for value in s])
        assert all(method(float(value)).shape == (3,) for value in s[:3])
        np.testing.assert_allclose(vectorised, scalar, rtol=0, atol=1e-12)
        grid = method(s[:30].reshape(5, 6))
        assert grid.shape == (5, 6, 3)
        np.testing.assert_allclose(grid.reshape(30, 3), vectorised[:30], rtol=0, atol=1e-12)


def test_s_outside_the_curve_is_a_value_error(case: Case):
    curve = case.curve
    for s in (-1e-6, curve.length * (1 + 1e-6), math.nan, [0.0, 2 * curve.length]):
        with pytest.raises(ValueError, match="arc lengths in"):
            curve.position(s)
    # within the tolerance of the ends: the ends
    np.testing.assert_array_equal(
        curve.position(curve.length * (1 + 1e-12)), curve.position(curve.length)
    )
    np.testing.assert_array_equal(curve.position(-1e-13 * curve.length), curve.position(0.0))


def test_the_pieces_cover_the_curve_in_order(case: Case):
    pieces = case.curve.pieces()
    assert pieces[0].start == 0.0 and pieces[-1].end == case.curve.length
    for before, after in itertools.pairwise(pieces):
        assert before.end == after.start and before.start < before.end


def test_where_names_the_piece(case: Case):
    for piece in case.curve.pieces():
        middle = 0.5 * (piece.start + piece.end)
        assert case.curve.where(middle).startswith(piece.name + ", s = ")


# ---- line -------------------------------------------------------------------------------------


def test_a_line_of_coincident_points_is_a_curve_error():
    with pytest.raises(CurveError, match="coincide") as error:
        LineCurve([0.1, 0.2, 0.3], [0.1, 0.2, 0.3 + 1e-10])
    assert error.value.index == 1 and not isinstance(error.value, ArithmeticError)
    with pytest.raises(CurveError, match="finite"):
        LineCurve([0.1, 0.2, math.nan], [0.1, 0.2, 0.3])


def test_the_line_is_straight():
    line = CASES["line"].curve
    s = np.linspace(0.0, line.length, 11)
    direction = (L_SHAPE[1] - L_SHAPE[0]) / np.linalg.norm(L_SHAPE[1] - L_SHAPE[0])
    np.testing.assert_allclose(line.position(s), L_SHAPE[0] + np.outer(s, direction), atol=1e-15)
    assert np.all(line.curvature(s) == 0) and line.where(0.1) == "line, s = 100 mm"


# ---- arc --------------------------------------------------------------------------------------


def _angle_at(vertex: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    u, v = a - vertex, b - vertex
    return math.atan2(float(np.linalg.norm(np.cross(u, v))), float(u @ v))


def _check_arc(start: np.ndarray, via: np.ndarray, end: np.ndarray) -> None:
    arc = ArcCurve(start, via, end)
    centre, radius = _circumcircle(start, via, end)
    scale = float(np.abs([start, via, end]).max()) + radius
    np.testing.assert_allclose(arc.radius, radius, rtol=1e-9)
    np.testing.assert_allclose(arc.centre, centre, rtol=0, atol=1e-9 * scale)
    # inscribed angle: the arc through via spans 2π − 2·(the angle at via)
    sweep = 2 * math.pi - 2 * _angle_at(via, start, end)
    np.testing.assert_allclose(arc.length, radius * sweep, rtol=1e-9)
    s = np.linspace(0.0, arc.length, 2001)
    points = arc.position(s)
    np.testing.assert_allclose(np.linalg.norm(points - centre, axis=1), radius, rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(arc.curvature(s), axis=1), 1 / radius, rtol=1e-9)
    np.testing.assert_allclose(arc.position(arc.length), end, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(arc.position(0.0), start, rtol=0, atol=1e-15 * scale)
    # through via: the arc from start to via (without end) spans 2·(the angle at end)
    at_via = radius * 2 * _angle_at(end, start, via)
    np.testing.assert_allclose(arc.position(at_via), via, rtol=0, atol=1e-9 * scale)
    # the axis is right-handed with the travel; radial and its rate
    radial = arc.radial(s)
    np.testing.assert_allclose(radial, (points - arc.centre) / arc.radius, atol=1e-12)
    np.testing.assert_allclose(
        np.cross(radial, arc.tangent(s)), np.tile(arc.axis, (2001, 1)), atol=1e-12
    )
    h = 1e-6 * arc.length
    inner = s[(s > 2 * h) & (s < arc.length - 2 * h)]
    rate = (arc.radial(inner + h) - arc.radial(inner - h)) / (2 * h)
    np.testing.assert_allclose(rate, arc.radial_rate(inner), atol=1e-6 / radius)


def test_an_arc_through_three_points_of_a_half_circle():
    start, via, end = np.array([1.0, 0, 0]), np.array([0.0, 1, 0]), np.array([-1.0, 0, 0])
    arc = ArcCurve(start, via, end)
    np.testing.assert_allclose(arc.axis, [0, 0, 1], atol=1e-15)
    assert arc.length == pytest.approx(math.pi, rel=1e-15)
    np.testing.assert_allclose(arc.position(math.pi / 2), via, atol=1e-15)
    # the other way round: the same circle, travelled the other way
    back = ArcCurve(end, via, start)
    np.testing.assert_allclose(back.axis, [0, 0, -1], atol=1e-15)
    # via on the far side: the long arc, three quarters of the circle
    long = ArcCurve(start, np.array([-1.0, 0, 0]), np.array([0.0, 1, 0]))
    assert long.length == pytest.approx(1.5 * math.pi, rel=1e-14)
    assert arc.where(1.0) == "arc, s = 1 m"


_coordinate = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
_point = st.tuples(_coordinate, _coordinate, _coordinate).map(np.array)


@settings(max_examples=60, deadline=None)
@given(_point, _point, _point)
def test_random_arcs_are_the_circumcircle(start, via, end):
    sides = [np.linalg.norm(via - start), np.linalg.norm(end - via), np.linalg.norm(end - start)]
    assume(min(sides) > 1e-2)
    angles = [_angle_at(start, via, end), _angle_at(via, start, end), _angle_at(end, start, via)]
    assume(min(angles) > math.radians(2))  # not nearly collinear: a well-conditioned circle
    _check_arc(start, via, end)


@pytest.mark.parametrize(
    ("points", "index", "words"),
    [
        ([[0, 0, 0], [0.1, 0.1, 0.1], [0.3, 0.3, 0.3]], 1, "collinear"),
        ([[0, 0, 0], [0.3, 0.3, 0.3], [0.1, 0.1, 0.1]], 1, "collinear"),  # via beyond end
        ([[0, 0, 0], [0, 0, 1e-10], [0.3, 0.3, 0.3]], 1, "start and via coincide"),
        ([[0, 0, 0], [0.3, 0.3, 0.3], [0.3, 0.3, 0.3]], 2, "via and end coincide"),
        ([[0, 0, 0], [0.3, 0.1, 0.3], [0, 0, 0]], 2, "start and end coincide"),
    ],
)
def test_collinear_or_coincident_arc_points_are_a_curve_error(points, index, words):
    with pytest.raises(CurveError, match=words) as error:
        ArcCurve(*points)
    assert error.value.index == index


# ---- polyline ---------------------------------------------------------------------------------


def _turns(vertices: np.ndarray) -> np.ndarray:
    """The turn [rad] at every interior vertex: |u − v| = 2 sin(turn/2) for the unit chords."""
    chords = np.diff(vertices, axis=0)
    unit = chords / np.linalg.norm(chords, axis=1)[:, None]
    return 2 * np.arcsin(np.clip(np.linalg.norm(unit[1:] - unit[:-1], axis=1) / 2, 0.0, 1.0))


def _largest_radius(vertices: np.ndarray) -> np.ndarray:
    """The largest blend radius at every interior vertex: each adjacent segment must hold
    the tangent lengths r·tan(turn/2) of the blends at both its ends."""
    turns = _turns(vertices)
    tans = np.r_[0.0, np.where(turns > 1e-9, np.tan(turns / 2), 0.0), 0.0]  # else straight
    lengths = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    with np.errstate(divide="ignore"):
        per_segment = np.where(tans[:-1] + tans[1:] > 0, lengths / (tans[:-1] + tans[1:]), np.inf)
    return np.minimum(per_segment[:-1], per_segment[1:])


def _check_blends(curve: PolylineCurve, vertices: np.ndarray, radius: float) -> None:
    """Length, tangent continuity, curvature per piece and each blend's distance from its
    vertex, r (1/cos(turn/2) − 1), all from the vertices and the radius."""
    turns = _turns(vertices)
    bent = turns > 1e-9
    lengths = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    expected = lengths.sum() + np.sum(radius * turns[bent] - 2 * radius * np.tan(turns[bent] / 2))
    np.testing.assert_allclose(curve.length, expected, rtol=1e-12)
    pieces = curve.pieces()
    for after in pieces[1:]:
        left = np.nextafter(after.start, -np.inf)
        np.testing.assert_allclose(curve.tangent(left), curve.tangent(after.start), atol=1e-12)
        np.testing.assert_allclose(curve.position(left), curve.position(after.start), atol=1e-12)
    blends = [piece for piece in pieces if piece.name.startswith("blend")]
    assert [int(piece.name.split()[1]) for piece in blends] == [k + 1 for k in np.flatnonzero(bent)]
    for piece in pieces:
        s = np.linspace(piece.start, piece.end, 9)[1:-1]
        bend = np.linalg.norm(curve.curvature(s), axis=1)
        if piece.name.startswith("blend"):
            k = int(piece.name.split()[1])
            np.testing.assert_allclose(
                piece.end - piece.start, radius * turns[k - 1], rtol=1e-12, atol=1e-15
            )
            np.testing.assert_allclose(bend, 1 / radius, rtol=1e-12)
            middle = curve.position(0.5 * (piece.start + piece.end))
            np.testing.assert_allclose(
                np.linalg.norm(middle - vertices[k]),
                radius * (1 / math.cos(turns[k - 1] / 2) - 1),
                rtol=1e-9,
                atol=1e-14,
            )
        else:
            assert piece.name.startswith("segment") and np.all(bend == 0)


def test_the_l_shape_with_a_20_mm_blend():
    curve = CASES["L-shape"].curve
    assert isinstance(curve, PolylineCurve)
    assert [piece.name for piece in curve.pieces()] == [
        "segment 1 of the polyline",
        "blend 1 of the polyline",
        "segment 2 of the polyline",
    ]
    blend = curve.pieces()[1]
    assert blend.end - blend.start == pytest.approx(BLEND * math.pi / 2, rel=1e-15)
    assert blend.start == pytest.approx(0.4 - BLEND, rel=1e-15)
    _check_blends(curve, L_SHAPE, BLEND)
    assert curve.where(0.39) == "blend 1 of the polyline, s = 390 mm"
    assert curve.where(0.0).startswith("segment 1 of the polyline")
    assert curve.where(curve.length).startswith("segment 2 of the polyline")
    assert curve.where(blend.start).startswith("blend 1")  # a boundary: the piece starting there


def test_a_polyline_with_a_straight_through_vertex():
    case = CASES["polyline"]
    curve = case.curve
    assert isinstance(curve, PolylineCurve)
    names = [piece.name for piece in curve.pieces()]
    assert "blend 2 of the polyline" not in names  # vertex 2 goes straight on
    assert names[:5] == [
        "segment 1 of the polyline",
        "blend 1 of the polyline",
        "segment 2 of the polyline",
        "segment 3 of the polyline",
        "blend 3 of the polyline",
    ]
    _check_blends(curve, curve.vertices, 0.03)
    straight = PolylineCurve([[0, 0, 0], [0.1, 0.1, 0], [0.3, 0.3, 0]], 0.0)  # radius 0 is fine
    np.testing.assert_allclose(straight.tangent([0.01, 0.3]), [[2**-0.5, 2**-0.5, 0]] * 2)


def _stated_largest(message: str) -> float:
    found = re.search(
        r"the largest blend_radius that fits at vertex \d+ is ([\d.]+) (mm|m|µm)", message
    )
    assert found, message
    return float(found.group(1)) * {"m": 1.0, "mm": 1e-3, "µm": 1e-6}[found.group(2)]


def test_a_blend_too_large_names_the_vertex_and_the_largest_radius_that_fits():
    with pytest.raises(CurveError, match="vertex 1") as error:
        PolylineCurve(L_SHAPE, 0.25)  # segment 2 is 0.2 m long: at most 0.2 m at 90°
    assert error.value.index == 1
    largest = _stated_largest(str(error.value))
    assert 0.2 * (1 - 1e-3) <= largest <= 0.2 * (1 + 1e-12)
    PolylineCurve(L_SHAPE, largest)  # the radius stated fits
    # two corners sharing a short segment: the first whose blend does not fit is named
    vertices = np.array([[0, 0, 0], [0.5, 0, 0], [0.5, 0.1, 0], [0.0, 0.1, 0.0], [0, 0.5, 0]])
    limits = _largest_radius(vertices)  # 0.05, 0.05, 0.05 (the 0.1 m segments)
    with pytest.raises(CurveError) as error:
        PolylineCurve(vertices, 0.06)
    assert error.value.index == 1 and "vertices 1 and 2" in str(error.value)
    assert limits[0] * (1 - 1e-3) <= _stated_largest(str(error.value)) <= limits[0] * (1 + 1e-12)
    # vertex 1 fits, vertices 2 and 3 share a 0.1 m segment: vertex 2 is named
    vertices = np.array([[0, 0, 0], [0.5, 0, 0], [0.5, 0.5, 0], [0.4, 0.5, 0], [0.4, 1.0, 0]])
    limits = _largest_radius(vertices)  # 0.25, 0.05, 0.05
    with pytest.raises(CurveError) as error:
        PolylineCurve(vertices, 0.1)
    assert error.value.index == 2 and "vertices 2 and 3 need 200 mm of segment 3" in str(
        error.value
    )
    assert limits[1] * (1 - 1e-3) <= _stated_largest(str(error.value)) <= limits[1] * (1 + 1e-12)
    PolylineCurve(vertices, _stated_largest(str(error.value)))


@pytest.mark.parametrize(
    ("vertices", "radius", "index", "words"),
    [
        (L_SHAPE, 0.0, 1, "sharp corner at vertex 1"),
        ([[0, 0, 0], [0.2, 0, 0], [0.1, 0, 0]], 0.01, 1, "turns back on itself at vertex 1"),
        ([[0, 0, 0], [0.2, 0, 0], [0.2, 0, 0], [0.3, 0.1, 0]], 0.01, 2, "vertices 1 and 2"),
        ([[0, 0, 0], [0.2, 0, math.inf]], 0.01, 1, r"vertices\[1\]"),
        ([[0, 0, 0]], 0.01, None, "at least 2 vertices"),
        ([[0, 0], [0.2, 0]], 0.01, None, "shape"),
        (L_SHAPE, -0.01, None, "blend_radius"),
    ],
)
def test_impossible_polylines_are_curve_errors(vertices, radius, index, words):
    with pytest.raises(CurveError, match=words) as error:
        PolylineCurve(vertices, radius)
    assert error.value.index == index


@st.composite
def _polylines(draw) -> tuple[np.ndarray, float]:
    """Random polylines of 2–6 vertices: steps of 5–50 cm turning by less than 160°, and a
    feasible radius between 5 % and 95 % of the largest that fits (at most 1 m)."""
    count = draw(st.integers(2, 6))
    vertices = [draw(_point)]
    for _ in range(count - 1):
        step = draw(_point)
        size = float(np.linalg.norm(step))
        assume(size > 1e-2)
        vertices.append(vertices[-1] + step / size * draw(st.floats(0.05, 0.5)))
    polyline = np.array(vertices)
    assume(np.all(_turns(polyline) < math.radians(160)))
    largest = float(np.min(_largest_radius(polyline), initial=1.0))
    return polyline, draw(st.floats(0.05, 0.95)) * min(largest, 1.0)


@settings(max_examples=60, deadline=None)
@given(_polylines())
def test_random_polylines_with_feasible_radii(polyline):
    vertices, radius = polyline
    curve = PolylineCurve(vertices, radius)
    np.testing.assert_allclose(curve.position(0.0), vertices[0], atol=1e-15)
    np.testing.assert_allclose(curve.position(curve.length), vertices[-1], atol=1e-12)
    _check_blends(curve, vertices, radius)
    s = np.linspace(0.0, curve.length, 501)
    np.testing.assert_allclose(np.linalg.norm(curve.tangent(s), axis=1), 1.0, atol=4 * EPS)
    limits = _largest_radius(vertices)
    if len(vertices) > 2 and np.isfinite(limits).any():
        with pytest.raises(CurveError, match="does not fit"):
            PolylineCurve(vertices, float(np.min(limits)) * 1.01)


# ---- fitted points ----------------------------------------------------------------------------


def _distances_to_curve(curve: Curve, points: np.ndarray) -> np.ndarray:
    """Each point's distance from the curve: from dense samples of it (every 2 µm), the
    distance to the two chords beside the nearest sample (a chord sags κΔ²/8 ≈ 1e-12 m)."""
    s = np.linspace(0.0, curve.length, int(curve.length / 2e-6) + 1)
    samples = curve.position(s)
    nearest = cKDTree(samples).query(points)[1]
    best = np.linalg.norm(samples[nearest] - points, axis=1)
    for a in (np.maximum(nearest - 1, 0), nearest):
        b = np.minimum(a + 1, len(samples) - 1)
        chord = samples[b] - samples[a]
        length = np.maximum(np.einsum("ij,ij->i", chord, chord), 1e-300)
        w = np.clip(np.einsum("ij,ij->i", points - samples[a], chord) / length, 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(samples[a] + w[:, None] * chord - points, axis=1))
    return best


def _largest_curvature_step(curve: Curve, spacing: float) -> float:
    """The largest change of |curvature| [1/m] between samples ``spacing`` [m] apart."""
    s = np.linspace(0.0, curve.length, int(curve.length / spacing) + 1)
    return float(np.abs(np.diff(np.linalg.norm(curve.curvature(s), axis=1))).max())


def _curvature_is_continuous(curve: Curve) -> bool:
    """No step above 2e-3 1/m between samples 2 µm apart, and steps shrinking with the
    spacing (a jump does not: the L-shape's blend steps by 1/r = 50 1/m at any spacing)."""
    coarse, fine = _largest_curvature_step(curve, 2e-5), _largest_curvature_step(curve, 2e-6)
    return fine <= 2e-3 and fine <= coarse / 5


@pytest.mark.parametrize(
    ("seam", "tolerance"),
    [("line", FIT_TOLERANCE), ("arc", FIT_TOLERANCE), ("arc", 1e-3), ("line", 5e-5)],
)
def test_a_fit_passes_within_the_tolerance_of_every_noisy_point(seam: str, tolerance: float):
    true = _true_line(40) if seam == "line" else _true_arc(60)
    points = _noisy(true, seed=3)
    curve = PointsCurve(points, tolerance)
    distance = _distances_to_curve(curve, points)
    assert distance.max() <= tolerance + 1e-11  # the sampling's own error is ~1e-12 m
    assert curve.max_distance <= tolerance
    for end, point in ((0.0, points[0]), (curve.length, points[-1])):
        assert np.linalg.norm(curve.position(end) - point) <= tolerance
    # |dp/ds| = 1: central differences, h = 3 µm (their own error ≤ 4e-10 here)
    h = 3e-6
    s = np.linspace(h, curve.length - h, 3001)
    speed = np.linalg.norm(_central_difference(curve.position, s, h), axis=1)
    assert np.abs(speed - 1).max() <= 1e-9
    assert _curvature_is_continuous(curve)


def test_the_continuity_check_sees_a_jump():
    assert not _curvature_is_continuous(CASES["L-shape"].curve)


def test_points_on_a_line_fit_the_line():
    """±0.1 mm of noise leaves every point within 0.25 mm of the line: the fit is straight."""
    points = _noisy(_true_line(40), seed=3)
    curve = PointsCurve(points, FIT_TOLERANCE)
    s = np.linspace(0.0, curve.length, 101)
    assert np.all(curve.curvature(s) == 0) and curve.smoothing == math.inf
    true = _true_line(2)
    direction = (true[1] - true[0]) / np.linalg.norm(true[1] - true[0])
    assert abs(curve.tangent(0.0) @ direction) > 1 - 1e-6


def test_points_on_an_arc_fit_close_to_the_arc_with_a_steady_curvature():
    """The fit follows the seam better than the noise, its curvature within 10 % of 1/R
    everywhere (also at the ends: the penalty on the change of curvature frees them)."""
    points = _noisy(_true_arc(60), seed=3)
    curve = PointsCurve(points, FIT_TOLERANCE)
    s = np.linspace(0.0, curve.length, 2001)
    on_seam = curve.position(s)
    off = np.abs(np.linalg.norm(on_seam[:, :2] - ARC_CENTRE[:2], axis=1) - ARC_RADIUS)
    assert off.max() <= NOISE
    np.testing.assert_allclose(np.linalg.norm(curve.curvature(s), axis=1), 1 / ARC_RADIUS, rtol=0.1)
    # the ends lie within the tolerance of the end points, themselves within the noise
    ends = 2 * (FIT_TOLERANCE + math.sqrt(3) * NOISE)
    assert abs(curve.length - ARC_RADIUS * 2 * math.pi / 3) <= ends


def test_dense_points_noisier_than_their_spacing_fit_the_arc():
    """A laser's 10 000 points, 0.03 mm apart with ±0.1 mm of noise: their chords are
    4× longer than the seam between them. The fit moves each point's parameter to its
    foot on the curve; fitted in the chord lengths alone, the curvature would range over
    4.7–10 1/m instead of 1/R = 6.67 1/m."""
    points = _noisy(_true_arc(10_000), seed=3)
    curve = PointsCurve(points, FIT_TOLERANCE)
    assert _distances_to_curve(curve, points).max() <= FIT_TOLERANCE + 1e-11
    s = np.linspace(0.0, curve.length, 2001)
    off = np.abs(np.linalg.norm(curve.position(s)[:, :2] - ARC_CENTRE[:2], axis=1) - ARC_RADIUS)
    assert off.max() <= NOISE
    np.testing.assert_allclose(np.linalg.norm(curve.curvature(s), axis=1), 1 / ARC_RADIUS, rtol=0.1)
    assert _curvature_is_continuous(curve)


def test_two_points_are_the_line_through_them_and_few_points_fit():
    two = PointsCurve(L_SHAPE[:2], 1e-4)
    np.testing.assert_array_equal(two.position(0.0), L_SHAPE[0])
    np.testing.assert_allclose(two.position(two.length), L_SHAPE[1], atol=1e-15)
    assert two.pieces()[0].name == "fitted curve" and two.where(0.2).startswith("fitted curve")
    for count in (3, 4, 5):
        points = _true_arc(count)
        curve = PointsCurve(points, 1e-5)
        assert _distances_to_curve(curve, points).max() <= 1e-5 + 1e-11


@pytest.mark.parametrize(
    ("points", "index", "words"),
    [
        ([[0, 0, 0], [0.1, math.nan, 0], [0.2, 0, 0]], 1, r"points\[1\]"),
        ([[0, 0, 0], [0.1, 0, 0], [0.2, 0, -math.inf]], 2, r"points\[2\]"),
        ([[0, 0, 0]], None, "at least 2 points"),
        (np.zeros((0, 3)), None, "at least 2 points"),
        ([[0, 0, 0], [0.1, 0, 0], [0.1, 0, 0], [0.2, 0, 0]], 2, "points 1 and 2 coincide"),
        ([[0, 0, 0, 0], [0.1, 0, 0, 0]], None, "shape"),
        ([[0, 0, 0], [0.1, 0, "x"]], None, "numbers"),
    ],
)
def test_bad_points_are_curve_errors(points, index, words):
    with pytest.raises(CurveError, match=words) as error:
        PointsCurve(points, FIT_TOLERANCE)
    assert error.value.index == index


@pytest.mark.parametrize("tolerance", [0.0, -1e-4, math.nan, math.inf])
def test_a_fit_tolerance_that_is_not_positive_is_a_curve_error(tolerance):
    with pytest.raises(CurveError, match="fit_tolerance"):
        PointsCurve(_true_arc(10), tolerance)
