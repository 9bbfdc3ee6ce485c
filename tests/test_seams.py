"""Seams given by their geometry (issue 11), checked against the contract written here.

Every check recomputes what it judges from the contract (docs/design.md), not from
the planner's own metrics: the TCP and the torch axis by the contract FK in
:func:`_fk`, the seam curve of a line, an arc and a blended polyline from their
points by :class:`_Reference`, the seam frame and the torch direction
d = sin α·x_s + cos α·sin β·y_s − cos α·cos β·z_s from the tangent and the normal.
Only a measured seam's fitted curve is the planner's (the fit is tested in
tests/test_curves.py).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import PAPER_GEOMETRY, REPO, contract_fk, regular_configurations
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog
from scipy.spatial import cKDTree

from mwr_opt.errors import ProblemError
from mwr_opt.feasibility import InfeasibleError
from mwr_opt.path import CurvePath, seam_path
from mwr_opt.problem import Problem, load_problem, problem_from_mapping, with_values
from mwr_opt.robot import robot_model
from mwr_opt.screw import direction_rates_function, linear_rates, speed_interval
from mwr_opt.solution import Solution
from mwr_opt.start import StartError, started
from mwr_opt.strategies import plan

SEAMS = REPO / "problems" / "seams"
SEAM_FILES = sorted(SEAMS.glob("*.toml"))
UNHOLDABLE = {"push_along_y"}
"""Bundled seams that cannot be held: planning them is an error that says why."""
PLANNABLE = [path for path in SEAM_FILES if path.stem not in UNHOLDABLE]
STRATEGIES_ON_SEAM = ("ik", "hybrid", "optimal")
ANGLE = 1e-6  # [rad], the contract's torch direction tolerance
SLACK = 1 + 1e-6


# --------------------------------------------------------------------------- the contract


class _Reference:
    """The seam of a problem sampled densely from its own geometry: points, tangents, the
    normal's direction and, by nearest point, the place of any TCP along it."""

    def __init__(self, problem: Problem, spacing: float = 2e-5) -> None:
        seam = problem.seam
        kind = seam.kind
        if kind == "line":
            a, b = np.asarray(seam.start), np.asarray(seam.end)
            s = np.arange(0.0, np.linalg.norm(b - a) + spacing, spacing)
            s = np.minimum(s, np.linalg.norm(b - a))
            tangent = (b - a) / np.linalg.norm(b - a)
            points, tangents = a + s[:, None] * tangent, np.tile(tangent, (len(s), 1))
        elif kind == "arc":
            points, tangents, centre = _arc_samples(seam.start, seam.via, seam.end, spacing)
        elif kind == "polyline":
            points, tangents = _polyline_samples(seam.vertices, seam.blend_radius, spacing)
        else:  # measured points: the fitted curve is the seam (its fit: tests/test_curves.py)
            path = seam_path(problem)
            s = np.linspace(0.0, path.length, int(path.length / spacing) + 2)
            points, tangents = path.position(s), path.tangent(s)
        keep = np.r_[True, np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-15]
        self.points, self.tangents = points[keep], tangents[keep]  # pieces share their ends
        if isinstance(seam.normal, str):  # an arc's radial normal, "outward" or "inward"
            radial = self.points - centre
            sign = 1.0 if seam.normal == "outward" else -1.0
            self.normals = sign * radial / np.linalg.norm(radial, axis=1)[:, None]
        else:
            self.normals = np.tile(np.asarray(seam.normal, dtype=float), (len(self.points), 1))
        self.tree = cKDTree(self.points)

    def nearest(self, tcp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(distance (N,) [m], tangent, normal (N, 3)) of each TCP from the seam, at its foot
        on the chord between the nearest samples (the sampling adds < spacing²·κ/8), the
        tangent and the normal interpolated there."""
        _, index = self.tree.query(tcp)
        best = np.full(len(tcp), np.inf)
        tangent = self.tangents[index].copy()
        normal = self.normals[index].copy()
        for other in (index - 1, index + 1):
            other = np.clip(other, 0, len(self.points) - 1)
            a, b = self.points[index], self.points[other]
            chord = b - a
            length2 = np.maximum(np.sum(chord * chord, axis=1), 1e-300)
            along = np.clip(np.sum((tcp - a) * chord, axis=1) / length2, 0.0, 1.0)
            distance = np.linalg.norm(tcp - (a + along[:, None] * chord), axis=1)
            closer = distance < best
            weight = along[:, None]
            tangent[closer] = ((1 - weight) * self.tangents[index] + weight * self.tangents[other])[
                closer
            ]
            normal[closer] = ((1 - weight) * self.normals[index] + weight * self.normals[other])[
                closer
            ]
            best = np.minimum(best, distance)
        unit = tangent / np.linalg.norm(tangent, axis=1)[:, None]
        return best, unit, normal / np.linalg.norm(normal, axis=1)[:, None]

    def frame(
        self, tangent: np.ndarray, normal: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The seam frame (x_s, y_s, z_s) for unit tangents and normals (N, 3), the contract's."""
        x = tangent
        z = normal - np.sum(x * normal, axis=1)[:, None] * x
        z /= np.linalg.norm(z, axis=1)[:, None]
        return x, np.cross(z, x), z


def _curved_spacing(spacing: float, radius: float) -> float:
    """The sample spacing on a circle of ``radius`` [m] whose chords stay within 1e-11 m."""
    return min(spacing, math.sqrt(8e-11 * radius))


def _arc_samples(start, via, end, spacing):
    """Points and unit tangents along the circle through three points, start to end."""
    a, b, c = (np.asarray(p, dtype=float) for p in (start, via, end))
    ab, ac = b - a, c - a
    normal = np.cross(ab, ac)
    # the circumcentre: a + (|ac|²·(n × ab)... ) / (2|n|²), written out
    centre = a + (np.dot(ac, ac) * np.cross(normal, ab) + np.dot(ab, ab) * np.cross(ac, normal)) / (
        2.0 * np.dot(normal, normal)
    )
    radius = np.linalg.norm(a - centre)
    axis = normal / np.linalg.norm(normal)
    e1 = (a - centre) / radius
    e2 = np.cross(axis, e1)
    angle_end = math.atan2(np.dot(c - centre, e2), np.dot(c - centre, e1)) % (2 * math.pi)
    step = _curved_spacing(spacing, radius)
    angles = np.linspace(0.0, angle_end, int(radius * angle_end / step) + 2)
    points = centre + radius * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2)
    tangents = -np.sin(angles)[:, None] * e1 + np.cos(angles)[:, None] * e2
    return points, tangents, centre


def _polyline_samples(vertices, radius, spacing):
    """Points and tangents of segments joined by circular blends of ``radius`` at each corner."""
    v = np.asarray(vertices, dtype=float)
    pieces_p, pieces_t = [], []
    current = v[0]
    for k in range(1, len(v)):
        direction = (v[k] - v[k - 1]) / np.linalg.norm(v[k] - v[k - 1])
        if k < len(v) - 1:
            following = (v[k + 1] - v[k]) / np.linalg.norm(v[k + 1] - v[k])
            turn = math.acos(np.clip(np.dot(direction, following), -1.0, 1.0))
            cut = radius * math.tan(turn / 2)
            corner_in, corner_out = v[k] - cut * direction, v[k] + cut * following
        else:
            corner_in = v[k]
        length = np.linalg.norm(corner_in - current)
        s = np.linspace(0.0, length, int(length / spacing) + 2)
        pieces_p.append(current + s[:, None] * direction)
        pieces_t.append(np.tile(direction, (len(s), 1)))
        if k < len(v) - 1:
            inward = following - np.dot(following, direction) * direction
            centre = corner_in + radius * inward / np.linalg.norm(inward)
            e1 = (corner_in - centre) / radius
            e2 = direction
            step = _curved_spacing(spacing, radius)
            angles = np.linspace(0.0, turn, int(radius * turn / step) + 2)
            pieces_p.append(
                centre + radius * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2)
            )
            pieces_t.append(-np.sin(angles)[:, None] * e1 + np.cos(angles)[:, None] * e2)
            current = corner_out
    return np.vstack(pieces_p), np.vstack(pieces_t)


def _torch_angles_of(reference: _Reference, foot: tuple, axis: np.ndarray):
    """(α, β) (N,) of the torch axes (N, 3) in the seam frame at their feet (tangent, normal)."""
    x, y, z = reference.frame(*foot)
    alpha = np.arcsin(np.clip(np.sum(axis * x, axis=1), -1.0, 1.0))
    beta = np.arctan2(np.sum(axis * y, axis=1), -np.sum(axis * z, axis=1))
    return alpha, beta


def _direction(reference: _Reference, foot: tuple, alpha: float, beta: float):
    """The contract's torch direction at α, β [rad] in the seam frame at the feet."""
    x, y, z = reference.frame(*foot)
    return (
        math.sin(alpha) * x
        + math.cos(alpha) * math.sin(beta) * y
        - math.cos(alpha) * math.cos(beta) * z
    )


def _angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.sum(a * b, axis=1))


@functools.cache
def _problem(path: Path) -> Problem:
    return load_problem(path)


@functools.cache
def _reference(path: Path) -> _Reference:
    return _Reference(_problem(path))


@functools.cache
def _plan(path: Path, strategy: str) -> Solution:
    return plan(_problem(path), strategy)


def _assert_on_seam(problem: Problem, reference: _Reference, q: np.ndarray, threshold: float):
    """The TCP of every q (N, 6) within ``threshold`` of the seam, the torch along d(s)
    (within 1e-6 rad, or each angle within its tolerance), θ5 constant."""
    tcp, axis = contract_fk(problem.geometry, q)
    distance, *foot = reference.nearest(tcp)
    assert distance.max() <= threshold, f"TCP {distance.max():.3g} m from the seam"
    torch = problem.torch
    if torch.travel_angle_tolerance or torch.work_angle_tolerance:
        alpha, beta = _torch_angles_of(reference, foot, axis)
        assert np.all(np.abs(alpha - torch.travel_angle) <= torch.travel_angle_tolerance + ANGLE)
        assert np.all(np.abs(beta - torch.work_angle) <= torch.work_angle_tolerance + ANGLE)
    else:
        wanted = _direction(reference, foot, torch.travel_angle, torch.work_angle)
        angle = _angle_between(axis, wanted)
        assert angle.max() <= ANGLE, f"torch {angle.max():.3g} rad from d(s)"
    np.testing.assert_allclose(q[:, 5], q[0, 5], atol=1e-12)


# --------------------------------------------------------------------------- the bundled seams


def test_the_bundled_seams_are_the_kinds_the_issue_asks_for():
    kinds = {path.stem: _problem(path).seam.kind for path in SEAM_FILES}
    assert sorted(kinds.values()).count("arc") == 2 and "polyline" in kinds.values()
    assert kinds["measured_seam"] == "points" and (SEAMS / "measured_seam.csv").is_file()
    assert all(_problem(path).start_q is None for path in SEAM_FILES)


@pytest.mark.parametrize("strategy", STRATEGIES_ON_SEAM)
@pytest.mark.parametrize("path", PLANNABLE, ids=lambda p: p.stem)
def test_plans_that_complete_hold_the_seam_by_an_independentcontract_fk(path: Path, strategy: str):
    problem = _problem(path)
    solution = _plan(path, strategy)
    assert solution.complete, solution.message
    threshold = problem.planner.error_threshold * SLACK if strategy == "hybrid" else 1e-9
    _assert_on_seam(problem, _reference(path), solution.q, threshold)


@pytest.mark.parametrize("path", PLANNABLE, ids=lambda p: p.stem)
def test_the_servo_samples_hold_the_seam_and_the_limits_at_every_sample(path: Path):
    problem = _problem(path)
    servo = _plan(path, "optimal").servo
    assert servo is not None
    _assert_on_seam(problem, _reference(path), servo.q, problem.planner.error_threshold)
    limits, period = problem.limits, problem.planner.servo_period
    assert np.all(servo.qd <= limits.velocity_max * SLACK)
    assert np.all(servo.qd >= limits.velocity_min * SLACK)
    assert np.all(np.abs(servo.qdd) <= limits.acceleration * SLACK)
    assert np.all(np.abs(np.diff(servo.qdd, axis=0)) / period <= limits.jerk * SLACK)


@pytest.mark.parametrize("path", PLANNABLE, ids=lambda p: p.stem)
def test_the_weld_runs_at_the_seam_speed(path: Path):
    """The servo TCP's speed, from the contract FK, is seam.speed while it welds."""
    problem = _problem(path)
    servo = _plan(path, "optimal").servo
    assert servo is not None
    tcp, _ = contract_fk(problem.geometry, servo.q)
    speed = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / np.diff(servo.t)
    assert speed.max() == pytest.approx(problem.seam.speed, rel=1e-4)
    cruising = speed > 0.999 * problem.seam.speed
    assert cruising.mean() > 0.9  # the ramps are a small share of the weld


def test_the_push_along_y_off_the_base_axis_cannot_be_held_and_says_why():
    problem = _problem(SEAMS / "push_along_y.toml")
    for strategy in STRATEGIES_ON_SEAM:
        with pytest.raises(StartError) as caught:
            plan(problem, strategy)
        message = str(caught.value)
        assert "leans 10° along the vehicle axis" in message
        assert "θ1 = ±90°" in message and "500 mm from the TCP" in message
        assert "work angle" in message
    # a work angle turns the arm plane off the axis: θ1 = atan2(sin α, −cos α·sin β)
    alpha, beta = math.radians(10), math.radians(20)
    tilted = with_values(problem, {"torch.work_angle": beta})
    solution = plan(tilted, "hybrid")
    assert solution.complete
    theta1 = math.atan2(math.sin(alpha), -math.cos(alpha) * math.sin(beta))
    assert math.remainder(solution.q[0, 1] - theta1, math.pi) == pytest.approx(0.0, abs=1e-9)
    # and the vehicle stands where the arm plane through the TCP meets the vehicle axis
    tcp = np.asarray(tilted.seam.start)
    assert solution.q[0, 0] == pytest.approx(tcp[1] - tcp[0] * math.tan(theta1), abs=1e-9)


def test_a_speed_the_limits_do_not_allow_names_the_limit_the_place_and_the_fastest():
    problem = with_values(_problem(SEAMS / "l_polyline.toml"), {"seam.speed": 0.2})
    with pytest.raises(InfeasibleError) as caught:
        plan(problem, "optimal")
    error = caught.value
    assert error.requested == 0.2 and 0 < error.fastest < 0.2
    assert "of the polyline, s = " in error.place and error.place in str(error)
    assert "velocity_max" in str(error)


def test_screw_drifts_and_says_so_truthfully():
    path = SEAMS / "pipe_half_circle.toml"
    problem, solution = _problem(path), _plan(path, "screw")
    tcp, _ = contract_fk(problem.geometry, solution.q)
    distance, _, _ = _reference(path).nearest(tcp)
    assert distance.max() > 10 * problem.planner.error_threshold  # the arc bends away
    # the reported error (to the seam point of the sample's time) includes the lag along it
    assert solution.stats.max_position_error_m >= distance.max() * (1 - 1e-9)


# --------------------------------------------------------------------------- the start by IK


def _line_problem(first, last, alpha, beta, **extra) -> Problem:
    """A line seam from ``first`` to ``last`` [m] at torch angles α, β [rad], the paper's
    robot with wide position limits; ``extra``: more tables (e.g. ``start``)."""
    mapping = {
        "name": "random",
        "description": "",
        "robot": {"a1": 0.2, "a2": 0.4, "a3": 0.35, "d5": 0.2, "base_offset": [0.0, 0.0, 0.0]},
        "limits": {
            "velocity": [0.05, 0.5, 0.5, 0.5, 0.5, 0.5],
            "acceleration": [0.5, 2, 2, 2, 2, 2],
            "jerk": [5.0, 20, 20, 20, 20, 20],
            "position_min": [-50.0, -10.0, -10.0, -10.0, -10.0, -10.0],
            "position_max": [50.0, 10.0, 10.0, 10.0, 10.0, 10.0],
        },
        "seam": {"kind": "line", "start": list(first), "end": list(last), "speed": 0.005},
        "torch": {"travel_angle": alpha, "work_angle": beta},
        **extra,
    }
    return problem_from_mapping(mapping)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    y=st.floats(-2.0, 2.0),
    theta1=st.floats(-1.2, 1.2),
    theta2=st.floats(-1.5, 1.5),
    theta3=st.floats(0.2, 2.5),
    elbow=st.sampled_from([1.0, -1.0]),
    phi=st.floats(-1.2, 1.2),
    theta5=st.floats(-3.0, 3.0),
    heading=st.floats(-math.pi, math.pi),
)
@example(y=0.0, theta1=0.0, theta2=0.0, theta3=1.0, elbow=1.0, phi=1.0, theta5=0.0, heading=1e-11)
def test_the_start_found_by_ik_is_on_the_seam_start(
    y, theta1, theta2, theta3, elbow, phi, theta5, heading
):
    """A random configuration's TCP and torch (pointing down, φ = θ2+θ3+θ4 within ±1.2)
    make a seam start on a line of random heading; the IK finds a start there."""
    q = np.array([y, theta1, theta2, elbow * theta3, 0.0, theta5])
    q[4] = phi - q[2] - q[3]
    tcp, axis = contract_fk(PAPER_GEOMETRY, q[None])
    tcp, axis = np.round(tcp[0], 12), axis[0]  # a problem file's points: 0 or ≥ 1e-12 m
    tangent = np.round([math.cos(heading), math.sin(heading), 0.0], 12)
    z = np.array([0.0, 0.0, 1.0])
    alpha = math.asin(float(np.clip(axis @ tangent, -1, 1)))
    beta = math.atan2(float(axis @ np.cross(z, tangent)), float(-(axis @ z)))
    assume(abs(alpha) < 1.45 and abs(beta) < 1.45)  # the valid range of the torch angles
    assume(abs(math.sin(phi)) > 1e-6)  # a lean below path.VERTICAL_SNAP is held vertical
    problem = _line_problem(
        tcp,
        np.round(tcp + 0.01 * tangent, 12),  # the end too: a file's points are 0 or ≥ 1e-12 m
        alpha,
        beta,
        start={"elbow": "up" if elbow > 0 else "down", "theta5": float(q[5])},
    )
    try:
        ready = started(problem)
    except StartError as error:  # only where every branch leaves the limits or leans along y
        assert "limits" in str(error) or "along the vehicle axis" in str(error)
        return
    found = ready.problem.start_q
    assert found is not None
    found_tcp, found_axis = contract_fk(PAPER_GEOMETRY, found[None])
    assert np.linalg.norm(found_tcp[0] - tcp) <= 1e-9 + 1e-11
    assert _angle_between(found_axis, axis[None])[0] <= 1e-9
    assert found[5] == pytest.approx(q[5], abs=1e-12) and np.sign(found[3]) == elbow


def test_a_start_out_of_reach_says_so():
    problem = _line_problem([2.0, 0.0, 0.05], [2.0, 0.1, 0.05], 0.0, 0.2)
    with pytest.raises(StartError, match=r"out of reach: the wrist is .* from J2"):
        started(problem)


def test_auto_takes_the_branch_eq4_prefers_and_an_explicit_branch_is_kept():
    path = SEAMS / "radial_push.toml"
    solution = _plan(path, "hybrid")
    start = solution.start
    assert start is not None and start.chosen_automatically
    fastest = start.eq4_fastest_speed_m_s
    other = start.other_branch_fastest_m_s
    assert fastest is not None and (other is None or fastest >= other * (1 - 1e-9))
    other_branch = "opposite" if start.theta1_branch == "azimuth" else "azimuth"
    forced = plan(with_values(_problem(path), {"start.theta1_branch": other_branch}), "hybrid")
    assert forced.start is not None and forced.start.theta1_branch == other_branch
    assert not forced.start.chosen_automatically


def test_a_given_start_must_be_on_the_seam_start():
    problem = _problem(SEAMS / "radial_push.toml")
    q = started(problem).problem.start_q
    assert q is not None
    on_seam = with_values(problem, {"start.q": q.tolist()})
    assert plan(on_seam, "hybrid").complete
    off = q.copy()
    off[0] += 1e-3
    with pytest.raises(ProblemError, match=r"start\.q.*1 mm from the seam start"):
        plan(with_values(problem, {"start.q": off.tolist()}), "hybrid")
    turned = q.copy()
    turned[4] += 1e-3  # the wrist turns the torch: the TCP moves too
    with pytest.raises(ProblemError, match=r"torch 0\.001 rad from the torch direction"):
        plan(with_values(problem, {"start.q": turned.tolist()}), "hybrid")


# --------------------------------------------------------------------------- the screw model


def test_direction_rates_match_pinocchio_and_are_the_linear_rates_without_turning(geometry):
    rng = np.random.default_rng(11)
    robot = robot_model(geometry)
    function = direction_rates_function(geometry)
    for q in regular_configurations(rng, 200, margin=0.1):
        if abs(math.sin(q[2] + q[3] + q[4])) < 0.05:
            continue  # near a vertical torch θ1's rate is the free choice
        _, axis = contract_fk(geometry, q[None])
        axis = axis[0]
        v = rng.normal(size=3) * 0.01
        turn = np.cross(rng.normal(size=3) * 0.1, axis)  # ḋ ⊥ d
        qdot = np.asarray(function(q, v, turn)).ravel()
        twist = robot.tcp_jacobian(q) @ qdot
        np.testing.assert_allclose(twist[:3], v, atol=1e-12 * max(1.0, np.abs(qdot).max()))
        np.testing.assert_allclose(
            np.cross(twist[3:], axis), turn, atol=1e-12 * max(1.0, np.abs(qdot).max())
        )
        assert qdot[5] == 0.0  # θ5 held
        still = np.asarray(function(q, v, np.zeros(3))).ravel()
        np.testing.assert_allclose(still, linear_rates(geometry, q, v), rtol=1e-12, atol=1e-15)


def test_the_speed_interval_of_a_turning_torch_matches_an_independent_lp():
    rng = np.random.default_rng(5)
    robot = robot_model(PAPER_GEOMETRY)
    checked = 0
    for q in regular_configurations(rng, 300, margin=0.1):
        if abs(math.sin(q[2] + q[3] + q[4])) < 0.05:
            continue
        _, axis = contract_fk(PAPER_GEOMETRY, q[None])
        axis = axis[0]
        tangent = rng.normal(size=3)
        tangent /= np.linalg.norm(tangent)
        turn = np.cross(rng.normal(size=3), axis)  # per unit speed [1/m]
        lower, upper = -rng.uniform(0.01, 1.0, 6), rng.uniform(0.01, 1.0, 6)
        interval = speed_interval(PAPER_GEOMETRY, q, tangent, lower, upper, direction_rate=turn)
        # the LP: v = s·p', the torch's angular velocity across d is s·(d × ḋ), θ5 at rest
        jacobian = robot.tcp_jacobian(q)
        e1 = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        across = np.cross(axis, turn)
        rows = [*jacobian[:3], e1 @ jacobian[3:], e2 @ jacobian[3:], np.eye(6)[5]]
        wanted = [*tangent, e1 @ across, e2 @ across, 0.0]
        a_eq = np.hstack([np.array(rows), -np.array(wanted)[:, None]])
        ends = []
        for sign in (1.0, -1.0):
            cost = np.zeros(7)
            cost[6] = sign
            bounds = [(lower[i], upper[i]) for i in range(6)] + [(None, None)]
            result = linprog(cost, A_eq=a_eq, b_eq=np.zeros(6), bounds=bounds, method="highs")
            assert result.status == 0
            ends.append(result.x[6])
        assert interval.lower == pytest.approx(ends[0], rel=1e-7, abs=1e-10)
        assert interval.upper == pytest.approx(ends[1], rel=1e-7, abs=1e-10)
        checked += 1
    assert checked > 100


def test_a_vertical_torch_on_a_horizontal_arc_does_not_turn():
    path = seam_path(_problem(SEAMS / "pipe_half_circle.toml"))
    assert isinstance(path, CurvePath) and path.vertical
    s = np.linspace(0.0, path.length, 101)
    np.testing.assert_array_equal(path.direction(s), np.tile([0.0, 0.0, -1.0], (101, 1)))
    assert np.all(path.direction_rate(s) == 0.0)


def test_a_tilted_torch_on_an_arc_turns_with_the_tangent():
    """d'(s) of the path against finite differences of the contract's d(s), and θ1 follows
    the lean's azimuth round the arc with the vehicle still (the arc is centred on J1)."""
    file = SEAMS / "arc_work_angle.toml"
    problem = _problem(file)
    path = seam_path(problem)
    s = np.linspace(0.01, path.length - 0.01, 50)
    h = 1e-6
    numeric = (path.direction(s + h) - path.direction(s - h)) / (2 * h)
    np.testing.assert_allclose(path.direction_rate(s), numeric, atol=1e-7)
    assert np.linalg.norm(path.direction_rate(s), axis=1).min() > 0.1  # ω ≠ 0
    solution = _plan(file, "hybrid")
    tcp, _ = contract_fk(problem.geometry, solution.q)
    azimuth = np.arctan2(tcp[:, 1], tcp[:, 0])
    np.testing.assert_allclose(np.cos(solution.q[:, 1] - azimuth), 1.0, atol=1e-9)
    np.testing.assert_allclose(solution.q[:, 0], solution.q[0, 0], atol=1e-9)


# --------------------------------------------------------------------------- angle tolerances


def test_the_nlp_varies_the_angles_within_their_tolerances_for_a_better_margin():
    file = SEAMS / "arc_work_angle.toml"
    fixed = _plan(file, "optimal")
    tolerance = math.radians(3)
    problem = with_values(
        _problem(file),
        {"torch.work_angle_tolerance": tolerance, "torch.travel_angle_tolerance": tolerance},
    )
    free = plan(problem, "optimal")
    assert free.complete and free.nlp is not None and fixed.nlp is not None
    assert free.nlp.min_margin > fixed.nlp.min_margin * 1.01
    reference = _Reference(problem)
    _assert_on_seam(problem, reference, free.q, 1e-9)
    assert free.servo is not None
    _assert_on_seam(problem, reference, free.servo.q, problem.planner.error_threshold)
    # and the angles change at most max_angle_rate per metre of travel (between knots)
    tcp, axis = contract_fk(problem.geometry, free.q)
    _, *foot = reference.nearest(tcp)
    alpha, beta = _torch_angles_of(reference, foot, axis)
    travelled = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(tcp, axis=0), axis=1))]
    for angle in (alpha, beta):
        change = np.abs(np.diff(angle)) / np.maximum(np.diff(travelled), 1e-12)
        assert change.max() <= 3 * problem.torch.max_angle_rate  # PCHIP: within 3× a secant


def test_zero_tolerances_hold_the_angles_exactly():
    file = SEAMS / "arc_work_angle.toml"
    solution = _plan(file, "optimal")
    assert solution.nlp is not None
    problem = _problem(file)
    _assert_on_seam(problem, _reference(file), solution.q, 1e-9)


def test_the_measured_seam_is_held_vertical_within_its_tolerances():
    file = SEAMS / "measured_seam.toml"
    problem = _problem(file)
    path = seam_path(problem)
    assert isinstance(path, CurvePath) and path.vertical
    solution = _plan(file, "hybrid")
    _, axis = contract_fk(problem.geometry, solution.q)
    np.testing.assert_allclose(axis, np.tile([0.0, 0.0, -1.0], (len(axis), 1)), atol=1e-9)
    # without tolerances the slope of the fitted seam leans the torch along y: no start
    exact = with_values(
        problem, {"torch.travel_angle_tolerance": 0.0, "torch.work_angle_tolerance": 0.0}
    )
    with pytest.raises(StartError, match="along the vehicle axis"):
        plan(exact, "hybrid")


# --------------------------------------------------------------------------- problem files


def _mapping(**seam_and_more) -> dict:
    mapping = {
        "name": "t",
        "description": "",
        "robot": {"a1": 0.2, "a2": 0.4, "a3": 0.35, "d5": 0.2},
        "limits": {
            "velocity": [0.05, 0.5, 0.5, 0.5, 0.5, 0.5],
            "acceleration": [0.5, 2, 2, 2, 2, 2],
            "jerk": [5.0, 20, 20, 20, 20, 20],
            "position_min": [-5.0, -3.2, -2.0, -2.6, -2.6, -3.2],
            "position_max": [5.0, 3.2, 2.0, 2.6, 2.6, 3.2],
        },
        "seam": {"kind": "line", "start": [0.5, 0, 0.05], "end": [0.5, 0.1, 0.05], "speed": 0.005},
    }
    for key, value in seam_and_more.items():
        mapping[key] = value
    return mapping


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        (
            {
                "seam": {"velocity": [0.001, 0, 0], "speed": 0.001, "duration": 1.0},
                "start": {"q": [0, 0, -1.0, 1.0, 0, 0]},
            },
            "seam.speed",
            "not both",
        ),
        (
            {
                "seam": {
                    "kind": "line",
                    "start": [0.5, 0, 0.05],
                    "end": [0.5, 0.1, 0.05],
                    "speed": 0.005,
                    "normal": [0, 1, 0.05],
                }
            },
            "seam.normal",
            "5° from the seam's tangent",
        ),
        (
            {
                "seam": {
                    "kind": "arc",
                    "start": [0.5, 0, 0.05],
                    "via": [0.5, 0.05, 0.05],
                    "end": [0.5, 0.1, 0.05],
                    "speed": 0.005,
                }
            },
            "seam.via",
            "collinear",
        ),
        (
            {
                "seam": {
                    "kind": "polyline",
                    "vertices": [[0.5, 0, 0.05], [0.5, 0.02, 0.05], [0.52, 0.02, 0.05]],
                    "blend_radius": 0.05,
                    "speed": 0.005,
                }
            },
            "seam.vertices[1]",
            "",
        ),
        (
            {"seam": {"kind": "points", "points": [[0.5, 0, 0.05]], "speed": 0.005}},
            "seam.points",
            "at least 2",
        ),
        (
            {
                "start": {"q": [0, 0, -1.0, 1.0, 0, 0]},
                "torch": {"orientation": "seam"},
                "seam": {"velocity": [0.001, 0, 0], "duration": 1.0},
            },
            "torch.orientation",
            "'hold' with the paper's form",
        ),
        ({"torch": {"orientation": "hold"}}, "start.q", "torch.orientation = 'hold'"),
        (
            {
                "torch": {"orientation": "hold", "travel_angle": 0.1},
                "start": {"q": [0, 0, -1.0, 1.0, 0, 0]},
            },
            "torch.travel_angle",
            "no torch angles",
        ),
        (
            {"start": {"q": [0, 0, -1.0, 1.0, 0, 0], "elbow": "down"}},
            "start.elbow",
            "no IK option with start.q",
        ),
        ({"torch": {"travel_angle": 2.0}}, "torch.travel_angle", "from -1.5 to 1.5"),
    ],
)
def test_bad_seams_are_named_problem_errors(change: dict, key: str, words: str):
    mapping = _mapping(**change)
    with pytest.raises(ProblemError) as caught:
        problem_from_mapping(mapping)
    assert caught.value.key == key, str(caught.value)
    if words:
        assert words in str(caught.value)
    assert len(str(caught.value).splitlines()) == 1


def test_the_paper_form_keeps_the_start_orientation():
    paper = load_problem(REPO / "problems" / "paper_line.toml")
    assert paper.torch.orientation == "hold" and paper.start_q is not None
    path = seam_path(paper)
    assert path.orientation == "hold" and not isinstance(path, CurvePath)


def test_a_vehicle_position_for_a_tilted_torch_does_not_apply():
    problem = _line_problem([0.5, 0, 0.05], [0.5, 0.1, 0.05], 0.0, 0.2, start={"vehicle_y": 0.3})
    with pytest.raises(ProblemError, match=r"no start\.vehicle_y: the torch leans"):
        started(problem)


def test_a_vertical_torch_stands_the_vehicle_where_asked():
    problem = with_values(_problem(SEAMS / "pipe_half_circle.toml"), {"start.vehicle_y": 0.25})
    q = started(problem).problem.start_q
    assert q is not None and q[0] == pytest.approx(0.25, abs=1e-12)
    tcp, _ = contract_fk(problem.geometry, q[None])
    np.testing.assert_allclose(tcp[0], problem.seam.start, atol=1e-12)


@pytest.mark.parametrize("rows", ["", "# only a comment\n", "x,y,z\n0.5,0,0.05\n"])
def test_a_csv_with_fewer_than_two_points_is_refused(tmp_path: Path, rows: str):
    (tmp_path / "seam.csv").write_text(rows)
    (tmp_path / "p.toml").write_text(_toml_with_file("seam.csv"))
    with pytest.raises(ProblemError, match="at least 2 points"):
        load_problem(tmp_path / "p.toml")


def test_a_csv_with_nan_names_the_line(tmp_path: Path):
    (tmp_path / "seam.csv").write_text("x,y,z\n0.5,0,0.05\n0.5,nan,0.05\n0.5,0.2,0.05\n")
    (tmp_path / "p.toml").write_text(_toml_with_file("seam.csv"))
    with pytest.raises(ProblemError, match="on line 3"):
        load_problem(tmp_path / "p.toml")


def test_a_missing_csv_names_where_it_was_looked_for(tmp_path: Path):
    (tmp_path / "p.toml").write_text(_toml_with_file("nowhere.csv"))
    with pytest.raises(ProblemError, match=r"looked for .*nowhere\.csv"):
        load_problem(tmp_path / "p.toml")


def _toml_with_file(name: str) -> str:
    text = (SEAMS / "measured_seam.toml").read_text()
    return text.replace('file = "measured_seam.csv"', f'file = "{name}"')


def test_the_speed_is_not_the_geometry():
    problem = _problem(SEAMS / "l_polyline.toml")
    faster = with_values(problem, {"seam.speed": 0.01})
    assert faster.seam.length == problem.seam.length
    np.testing.assert_array_equal(faster.seam.vertices, problem.seam.vertices)
    paper = load_problem(REPO / "problems" / "paper_line.toml")
    quick = with_values(paper, {"seam.velocity[0]": 0.5})
    assert quick.seam.length == pytest.approx(paper.seam.length, rel=1e-15)  # not 25 m
    assert with_values(paper, {"seam.speed": 0.002}).seam.length == pytest.approx(0.05)


# --------------------------------------------------------------------------- figures


def test_the_seam_figure_draws_every_piece_the_torch_and_the_margin(tmp_path: Path):
    from mwr_opt.check import check_problem
    from mwr_opt.plots import save_figure, seam_figure

    file = SEAMS / "l_polyline.toml"
    problem = _problem(file)
    report = check_problem(problem)
    solution = _plan(file, "optimal")
    figure = seam_figure(
        report.path,
        report.profile,
        problem.seam.speed,
        solution=solution,
        geometry=problem.geometry,
    )
    space, along = figure.axes
    labels = [line.get_label() for line in space.get_lines()]
    assert {
        "segment 1 of the polyline",
        "blend 1 of the polyline",
        "segment 2 of the polyline",
    } <= set(labels)
    torch = [line for line in space.get_lines() if line.get_color() == "tab:gray"]
    assert len(torch) >= 20  # every few centimetres along 0.54 m
    # each torch segment runs from its tip back along −d(s): vertical here, upward
    x, y, z = torch[3].get_data_3d()
    assert x[0] == pytest.approx(x[1]) and y[0] == pytest.approx(y[1]) and z[0] > z[1]
    (allowed,) = [line for line in along.get_lines() if line.get_label() == "Eq. 4 allows"]
    assert report.profile is not None
    np.testing.assert_allclose(allowed.get_ydata(), report.profile.upper * 1e3)
    assert any(
        "least margin" in t.get_text() and "of the polyline" in t.get_text() for t in along.texts
    )
    assert save_figure(figure, tmp_path / "seam.png").stat().st_size > 10_000


def test_check_plot_writes_the_seam_figure(tmp_path: Path):
    import subprocess
    import sys

    out = tmp_path / "pipe.png"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "mwr_opt.cli",
            "check",
            str(SEAMS / "pipe_half_circle.toml"),
            "--plot",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert out.stat().st_size > 10_000 and f"saved     figure: {out}" in result.stdout


# --------------------------------------------------------------------------- more seams


def _girth(**torch) -> Problem:
    """A quarter of a girth weld round a pipe along y (r = 0.1 m), the torch radial."""
    mapping = _mapping(
        seam={
            "kind": "arc",
            "start": [0.5, 0.3, 0.2],
            "via": [
                0.5 - 0.1 * (1 - math.cos(math.pi / 4)),
                0.3,
                0.2 + 0.1 * math.sin(math.pi / 4),
            ],
            "end": [0.4, 0.3, 0.3],
            "normal": "outward",
            "speed": 0.005,
        },
        torch={"orientation": "seam", **torch},
    )
    return problem_from_mapping(mapping)


@pytest.mark.parametrize("strategy", STRATEGIES_ON_SEAM)
@pytest.mark.parametrize(
    "torch",
    [{}, {"travel_angle": -0.1745}, {"travel_angle": -0.1745, "travel_angle_tolerance": 0.05}],
    ids=["radial", "drag", "drag-tolerance"],
)
def test_a_girth_weld_holds_the_torch_radial_at_the_tcp_own_place(strategy: str, torch: dict):
    """On a tight arc (r = 0.1 m) the hybrid's lag along the seam turns d(s) under the torch:
    the torch is held to its direction at the TCP's own place, within 1e-6 rad."""
    problem = _girth(**torch)
    if strategy != "optimal" and torch.get("travel_angle_tolerance"):
        return  # only the optimal strategy varies the angles
    solution = plan(problem, strategy)
    assert solution.complete, solution.message
    reference = _Reference(problem)
    threshold = problem.planner.error_threshold * SLACK if strategy == "hybrid" else 1e-9
    _assert_on_seam(problem, reference, solution.q, threshold)
    if solution.servo is not None:
        _assert_on_seam(problem, reference, solution.servo.q, problem.planner.error_threshold)


def test_a_flat_measured_seam_is_held_vertical(tmp_path: Path):
    """Exact points on a plane z = 0.05 leave a fitted ripple of picometres: the torch is
    held vertical, not leaned by nanoradians (which would fix θ1 and the vehicle)."""
    y = np.linspace(0.0, 0.4, 201)
    rows = "\n".join(f"{0.5 + 0.03 * math.sin(2 * math.pi * v / 0.4):.9f},{v:.9f},0.05" for v in y)
    (tmp_path / "seam.csv").write_text("x,y,z\n" + rows + "\n")
    text_ = (SEAMS / "measured_seam.toml").read_text()
    text_ = text_.replace('file = "measured_seam.csv"', 'file = "seam.csv"')
    text_ = "\n".join(
        line for line in text_.splitlines() if "tolerance =" not in line or "fit" in line
    )
    (tmp_path / "p.toml").write_text(text_)
    problem = load_problem(tmp_path / "p.toml")
    assert problem.torch.travel_angle_tolerance == 0.0
    path = seam_path(problem)
    assert isinstance(path, CurvePath) and path.vertical
    assert plan(problem, "hybrid").complete


def test_a_normal_with_a_held_torch_does_not_apply():
    mapping = _mapping(
        seam={
            "kind": "line",
            "start": [0.5, 0, 0.05],
            "end": [0.5, 0.1, 0.05],
            "speed": 0.005,
            "normal": [0, 0, 1],
        },
        torch={"orientation": "hold"},
        start={"q": [0, 0, -1.0, 1.0, 0, 0]},
    )
    with pytest.raises(ProblemError, match=r"no seam\.normal with torch\.orientation = 'hold'"):
        problem_from_mapping(mapping)


def test_a_lean_that_fixes_the_vehicle_out_of_reach_is_named():
    problem = _line_problem([0.5, 0.0, 0.05], [0.5, 0.1, 0.05], 0.0, 0.2, start={})
    far = with_values(problem, {"seam.start": [0.5, 0.0, 0.6], "seam.end": [0.5, 0.1, 0.6]})
    with pytest.raises(StartError) as caught:
        started(far)
    message = str(caught.value)
    assert "out of reach" in message and "fixes θ1" in message and "stands the vehicle" in message
