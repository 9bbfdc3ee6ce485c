"""The optimal pipeline: NLP bounds, square-case rates, min_time, infeasibility, servo limits."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest
from conftest import PROBLEM_FILES, REPO, reference_of, with_seam_velocity
from hypothesis import given, settings
from hypothesis import strategies as st

from mwr_opt.feasibility import InfeasibleError, speed_profile, velocity_use
from mwr_opt.ik import solve_ik
from mwr_opt.nlp import (
    SINGULARITY_CLEARANCE,
    VELOCITY_HEADROOM,
    _branch_bounds,
    solve_weld_nlp,
)
from mwr_opt.path import seam_path
from mwr_opt.problem import Problem, load_problem, with_values
from mwr_opt.retime import RetimeError
from mwr_opt.robot import contract_points, contract_tool_rotation
from mwr_opt.screw import linear_rates
from mwr_opt.solution import PlanStatus
from mwr_opt.strategies import plan

COMPLETE = [p for p in PROBLEM_FILES if p.stem != "runs_into_limit"]
SERVO_TOLERANCE = 1e-6
"""Relative slack for finite differences of Ruckig's samples (its own numerical tolerance)."""


@cache
def _problem(stem: str) -> Problem:
    return load_problem(REPO / "problems" / f"{stem}.toml")


@cache
def _nlp(stem: str, objective: str):
    problem = _problem(stem)
    reference = reference_of(problem)
    speed = problem.seam.speed
    return problem, solve_weld_nlp(
        problem, seam_path(problem), speed, speed * reference.t, reference.q, objective
    )


@cache
def _optimal(stem: str, objective: str = "track"):
    return plan(_problem(stem), "optimal", objective=objective)


def _with(problem: Problem, velocity=None, **weights) -> Problem:
    if velocity is not None:
        problem = with_seam_velocity(problem, velocity)
    return with_values(problem, {f"planner.weights.{k}": v for k, v in weights.items()})


@pytest.mark.parametrize("objective", ["track", "min_time"])
@pytest.mark.parametrize("stem", [p.stem for p in COMPLETE])
def test_nlp_solution_satisfies_every_constraint(stem: str, objective: str):
    problem, result = _nlp(stem, objective)
    limits, tol = problem.limits, 1e-9
    assert result.success
    assert np.all(result.qd >= limits.velocity_min - tol) and np.all(
        result.qd <= limits.velocity_max + tol
    )
    assert np.all(result.q >= limits.position_min - tol) and np.all(
        result.q <= limits.position_max + tol
    )
    seam = seam_path(problem)
    tcp = contract_points(problem.geometry, result.q)["tcp"]
    np.testing.assert_allclose(tcp, seam.position(result.arc), atol=1e-9)
    rotations = contract_tool_rotation(result.q)
    assert np.abs(rotations - seam.rotation(result.arc)).max() < 1e-9
    delta = np.diff(result.arc)
    np.testing.assert_allclose(
        delta[:, None] * result.qd, result.speed * np.diff(result.q, axis=0), atol=1e-11
    )
    changes = result.speed * np.abs(np.diff(result.qd, axis=0))
    assert np.all(changes <= limits.acceleration * delta[:-1, None] + tol)
    if objective == "track":
        assert result.speed == problem.seam.speed


def test_square_problem_reproduces_the_closed_form_rates():
    """Tilted torch: the seam fixes every knot, the NLP's rates are the screw model's."""
    problem, result = _nlp("diagonal_seam", "track")
    seam = seam_path(problem)
    robot, rotation = problem.geometry, seam.rotation(0.0)
    for k in range(0, len(result.qd), 7):
        middle = 0.5 * (result.arc[k] + result.arc[k + 1])
        ik = solve_ik(robot, seam.position(middle), rotation, result.q[k])
        assert ik.found
        expected = linear_rates(robot, ik.q, problem.seam.velocity)
        np.testing.assert_allclose(result.qd[k], expected, rtol=1e-5, atol=1e-12)


def test_min_time_speed_is_the_eq4_bound_along_the_seam():
    """Independent check: IK at the NLP's knots, their secant and instantaneous rates, Eq. 4
    minimum over the seam."""
    problem, result = _nlp("diagonal_seam", "min_time")
    seam = seam_path(problem)
    rotation = seam.rotation(0.0)
    knots = [problem.start_q]
    for arc in result.arc[1:]:
        ik = solve_ik(problem.geometry, seam.position(arc), rotation, knots[-1])
        assert ik.found
        knots.append(ik.q)
    secants = np.diff(np.array(knots), axis=0) / np.diff(result.arc)[:, None]
    # min_time also bounds the instantaneous rates at the knots (the closed form per unit speed)
    at_knots = np.array([linear_rates(problem.geometry, q, problem.seam.direction) for q in knots])
    rates_per_speed = np.vstack([secants, at_knots])
    arc = np.concatenate([result.arc[:-1], result.arc])
    lo, hi = problem.limits.velocity_min, problem.limits.velocity_max
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * (1 - VELOCITY_HEADROOM)
    profile = speed_profile(arc, arc, rates_per_speed, centre - half, centre + half)
    assert result.speed == pytest.approx(profile.fastest, rel=1e-6)
    # the limits bind, less the headroom the NLP keeps for the tracking
    assert result.min_margin == pytest.approx(1 / (1 - VELOCITY_HEADROOM) - 1, abs=1e-6)
    k = int(np.argmin(profile.upper))
    assert result.binding[int(np.argmin(result.margin))] == profile.joint_upper[k]


@pytest.mark.parametrize(
    ("stem", "factor", "joint"),
    [("paper_line", 1.1, (3, 4)), ("diagonal_seam", 1.1, (0,)), ("vertical_seam", 1.1, (2, 3, 4))],
)
def test_infeasible_speed_names_the_binding_limit(stem: str, factor: float, joint: tuple[int, ...]):
    problem = _problem(stem)
    reference = reference_of(problem)
    fastest = speed_profile(
        problem.seam.speed * reference.t, reference.t, reference.qd / problem.seam.speed,
        problem.limits.velocity_min, problem.limits.velocity_max,
    ).fastest  # fmt: skip
    too_fast = _with(problem, velocity=problem.seam.direction * fastest * factor)
    with pytest.raises(InfeasibleError) as raised:
        plan(too_fast, "optimal")
    error = raised.value
    assert error.joint in joint
    # the min_time NLP (its secant rates, its redundancy) agrees with Eq. 4 to its discretisation
    assert error.fastest_overall == pytest.approx(fastest, rel=5e-3)
    assert error.requested == pytest.approx(fastest * factor)
    assert "infeasible weld speed" in str(error) and "binds at s =" in str(error)


@pytest.mark.parametrize("objective", ["track", "min_time"])
def test_a_vehicle_that_only_drives_forward_keeps_its_one_sided_limit(objective: str):
    """velocity_min[0] = 0: the NLP's margin rows once forced the vehicle to stand still
    (IPOPT: infeasible) and the servo check divided by the zero limit (Ruckig: no motion)."""
    problem = with_values(_problem("long_seam_y"), {"limits.velocity_min[0]": 0.0})
    solution = plan(problem, "optimal", objective=objective)
    assert solution.complete and solution.nlp.status == "Solve_Succeeded"
    limits, period = problem.limits, problem.planner.servo_period
    velocity = np.diff(solution.servo.q, axis=0) / period
    assert velocity[:, 0].min() >= -1e-12 and velocity[:, 0].max() > 0.5 * problem.seam.speed
    assert np.all(velocity <= limits.velocity_max * (1 + SERVO_TOLERANCE))
    assert np.all(velocity >= limits.velocity_min * (1 + SERVO_TOLERANCE) - 1e-12)
    if objective == "min_time":  # with the vehicle at its forward limit
        assert "y velocity_max" in solution.nlp.binding_text


@settings(max_examples=300, deadline=None)
@given(st.floats(-10, 10), st.floats(-1, 0) | st.floats(0, 1), st.floats(0, 1) | st.floats(-1, 0))
def test_velocity_use_is_at_most_one_exactly_inside_the_box(rate, bound_a, bound_b):
    lo, hi = min(bound_a, bound_b), max(bound_a, bound_b)
    use = float(velocity_use(np.array([rate]), np.array([lo]), np.array([hi]))[0])
    assert use >= 0.0 or rate == 0.0
    if rate == 0.0:
        assert use == 0.0
    elif (rate > 0 and hi <= 0) or (rate < 0 and lo >= 0):
        assert use == np.inf  # that direction is not allowed at all
    elif lo <= rate <= hi:
        assert use <= 1.0 + 1e-15
    elif lo <= 0.0 <= hi:  # a box that allows rest: past the limit it moves towards
        assert use > 1.0
    else:  # a box that demands motion: a rate short of the minimum is not a "use" above 1
        assert use <= 1.0 or (rate > hi > 0 or rate < lo < 0)


def test_a_5m_vertical_torch_seam_keeps_the_theta1_redundancy_to_the_end():
    """The track NLP turns θ1 towards −π/2 on a long seam. Its knots once jumped across
    cos θ1 = 0 within one segment (θ1 −0.90 → −2.20 rad), a plan no tracker could follow,
    so the pipeline fell back to θ1 fixed; SINGULARITY_CLEARANCE keeps them on this side."""
    problem = with_values(
        _problem("long_seam_y"), {"seam.length": 5.0, "limits.position_max[0]": 6.0}
    )
    reference = reference_of(problem)
    speed = problem.seam.speed
    result = solve_weld_nlp(
        problem, seam_path(problem), speed, speed * reference.t, reference.q, "track"
    )
    theta1 = result.q[:, 1]
    assert theta1.min() < problem.start_q[1] - 1.0  # the redundancy is used ...
    assert np.all(np.cos(theta1) >= np.sin(SINGULARITY_CLEARANCE) - 1e-9)  # ... this side
    solution = plan(problem, "optimal")
    assert solution.complete and solution.weld.theta1_redundancy is True
    assert np.all(np.cos(solution.q[:, 1]) > 0)


@settings(max_examples=200, deadline=None)
@given(st.floats(-10, 10), st.floats(-10, 10))
def test_branch_bounds_keep_the_start_side_of_both_singular_sets(theta1, theta3):
    start = np.array([0.0, theta1, 0.0, theta3, 0.0, 0.0])
    lower, upper = _branch_bounds(start)
    assert np.all(lower <= start) and np.all(start <= upper)
    inside = np.linspace(lower[[1, 3]], upper[[1, 3]], 101)
    cos1, sin3 = np.cos(inside[:, 0]), np.sin(inside[:, 1])
    clear = np.sin(SINGULARITY_CLEARANCE) * (1 - 1e-9)
    if abs(np.cos(theta1)) >= clear:  # a start clear of the set: the whole range is
        assert np.all(np.sign(cos1) == np.sign(np.cos(theta1))) and np.all(abs(cos1) >= clear)
    if abs(np.sin(theta3)) >= clear:
        assert np.all(np.sign(sin3) == np.sign(np.sin(theta3))) and np.all(abs(sin3) >= clear)


def test_vertical_torch_redundancy_welds_faster_than_the_theta1_fixed_bound():
    """long_seam_y: the vehicle limit binds with θ1 fixed; turning θ1 lets the arm help."""
    problem = _problem("long_seam_y")
    reference = reference_of(problem)
    fastest_fixed = speed_profile(
        problem.seam.speed * reference.t, reference.t, reference.qd / problem.seam.speed,
        problem.limits.velocity_min, problem.limits.velocity_max,
    ).fastest  # fmt: skip
    faster = _with(problem, velocity=problem.seam.direction * fastest_fixed * 1.1)
    solution = plan(faster, "optimal")
    assert solution.complete
    assert np.all(solution.servo.qd[:, 0] <= problem.limits.velocity_max[0] * (1 + 1e-6))
    with pytest.raises(InfeasibleError) as raised:
        plan(_with(problem, velocity=problem.seam.direction * fastest_fixed * 20), "optimal")
    assert raised.value.fastest_overall > fastest_fixed * 1.1


def test_min_time_with_the_redundancy_welds_at_the_nlps_own_speed():
    """long_seam_y: the NLP bounded the segments' mean rates only; θ3's rate grows fast
    towards sin θ3 = 0 at the seam's end, and the tracker had to lower the NLP's 90.7 mm/s
    to 78.4 mm/s. With the instantaneous rates at the knots bounded too it holds the NLP's."""
    solution = _optimal("long_seam_y", "min_time")
    weld = solution.weld
    assert weld.theta1_redundancy is True
    assert weld.speed_m_s == pytest.approx(solution.nlp.speed_m_s, rel=1e-12)
    assert weld.speed_m_s > 1.7 * weld.eq4_fastest_speed_m_s  # θ1 fixed: 51


def test_min_time_pipeline_welds_at_the_fastest_speed_the_limits_allow():
    solution = _optimal("paper_line", "min_time")
    assert solution.complete
    assert solution.weld.speed_m_s == pytest.approx(0.175, rel=2e-3)
    assert solution.weld.speed_m_s <= solution.nlp.speed_m_s
    assert "theta3" in solution.nlp.binding_text or "theta4" in solution.nlp.binding_text


@pytest.mark.parametrize("objective", ["track", "min_time"])
@pytest.mark.parametrize("path", COMPLETE, ids=[p.stem for p in COMPLETE])
def test_servo_samples_respect_velocity_acceleration_and_jerk_limits(path: Path, objective: str):
    solution = _optimal(path.stem, objective)
    limits = _problem(path.stem).limits
    period = _problem(path.stem).planner.servo_period
    assert solution.complete
    np.testing.assert_allclose(np.diff(solution.servo.t), period, rtol=1e-9)
    slack = 1 + SERVO_TOLERANCE
    velocity = np.diff(solution.servo.q, axis=0) / period
    assert np.all(velocity <= limits.velocity_max * slack) and np.all(
        velocity >= limits.velocity_min * slack
    )
    acceleration = np.abs(np.diff(solution.servo.qd, axis=0)) / period
    assert np.all(acceleration <= limits.acceleration * slack)
    jerk = np.abs(np.diff(solution.servo.qdd, axis=0)) / period
    assert np.all(jerk <= limits.jerk * slack)
    # third differences of the positions themselves: Ruckig's steps are chained continuously
    jerk_from_positions = np.abs(np.diff(solution.servo.q, 3, axis=0)) / period**3
    assert np.all(jerk_from_positions <= limits.jerk * (1 + 1e-3))
    assert np.all(np.abs(solution.servo.qd[[0, -1]]) < 1e-9)  # from rest to rest


@pytest.mark.parametrize("path", COMPLETE, ids=[p.stem for p in COMPLETE])
def test_retimed_path_stays_on_the_seam(path: Path):
    problem, solution = _problem(path.stem), _optimal(path.stem)
    seam = seam_path(problem)
    tcp = contract_points(problem.geometry, solution.servo.q)["tcp"]
    offset = tcp - seam.position(0.0)
    direction = seam.tangent(0.0)
    along = offset @ direction
    across = np.linalg.norm(offset - np.outer(along, direction), axis=1)
    # the knots lie within the threshold; the spline through them overshoots a little
    # next to an IK correction, and the servo samples pass exactly through the knots
    assert across.max() <= problem.planner.error_threshold * 1.2
    assert along[-1] == pytest.approx(problem.seam.length, abs=problem.planner.error_threshold)
    assert np.all(np.diff(along) > -1e-9)  # never backwards along the seam
    rotations = contract_tool_rotation(solution.servo.q)
    assert np.abs(rotations - seam.rotation(0.0)).max() < 1e-9


def test_ik_correction_is_no_longer_a_position_jump():
    problem, solution = _problem("paper_line"), _optimal("paper_line")
    assert len(solution.ik_corrections.sample) >= 1
    tcp = contract_points(problem.geometry, solution.servo.q)["tcp"]
    speed = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / problem.planner.servo_period
    weld_speed = solution.weld.speed_m_s
    # the 5 µm correction is spread over its step: at most a few % above the weld speed
    assert speed.max() <= 1.1 * weld_speed


def test_weld_section_runs_at_the_capped_speed():
    solution = _optimal("paper_line")
    speed = np.linalg.norm(np.diff(solution.tcp_position, axis=0), axis=1) / np.diff(solution.t)
    middle = speed[len(speed) // 4 : 3 * len(speed) // 4]
    np.testing.assert_allclose(middle, solution.weld.speed_m_s, rtol=0.06)
    nlp_duration = solution.nlp.duration_s
    assert nlp_duration < solution.retimed.duration_s < 1.1 * nlp_duration


def test_redundancy_lets_the_arm_take_over_the_vehicle_share():
    """Vertical torch, seam along y: with a high vehicle weight θ1 turns instead."""
    problem = _with(
        _problem("paper_line"),
        velocity=[0.0, 0.002, 0.0],
        effort=1.0,
        vehicle=100.0,
        smoothness=0.1,
        margin=0.0,
    )
    solution = plan(problem, "optimal")
    assert solution.complete and solution.stats.max_position_error_m <= 5e-6
    assert abs(solution.q[-1, 1] - solution.q[0, 1]) > 0.01  # θ1 turned
    vehicle_share = abs(solution.q[-1, 0] - solution.q[0, 0]) / problem.seam.length
    assert vehicle_share < 0.1
    paper = plan(problem, "hybrid")  # the paper's rule keeps θ1: the vehicle drives it all
    assert abs(paper.q[-1, 0] - paper.q[0, 0]) == pytest.approx(problem.seam.length, rel=1e-6)


def test_limited_problem_keeps_the_valid_part():
    solution = plan(_problem("runs_into_limit"), "optimal")
    assert solution.status is PlanStatus.POSITION_LIMIT and "theta4" in solution.message
    assert len(solution.t) > 1


def test_optimal_solution_round_trips_with_servo_arrays(tmp_path: Path):
    from mwr_opt.solution import load_solution

    solution = _optimal("vertical_seam")
    loaded = load_solution(solution.save(tmp_path / "s.npz"))
    np.testing.assert_array_equal(loaded.servo.q, solution.servo.q)
    np.testing.assert_array_equal(loaded.nlp.margin, solution.nlp.margin)
    assert loaded.weld == solution.weld and loaded.retimed == solution.retimed
    assert loaded.nlp.binding_text == solution.nlp.binding_text


@pytest.mark.parametrize(
    ("assignment", "message"),
    [
        ({"limits.velocity_min[0]": 0.005}, "limits.velocity_min[0] = 0.005 m/s keeps y from"),
        (
            {"limits.velocity_min[3]": -0.5, "limits.velocity_max[3]": -0.01},
            "limits.velocity_max[3] = -0.01 rad/s keeps theta3 from",
        ),
    ],
)
def test_a_velocity_box_without_rest_is_a_named_error_before_the_nlp(assignment, message):
    """The optimal weld starts and ends at rest; TOPP-RA once said only "no feasible time
    parametrisation". The hybrid strategy (constant speed, no ramps) still plans it."""
    problem = with_values(_problem("long_seam_y"), assignment)
    with pytest.raises(RetimeError, match="starts and ends at rest") as raised:
        plan(problem, "optimal")
    assert message in str(raised.value) and "strategy 'hybrid'" in str(raised.value)
    if "velocity_min[0]" in assignment:
        assert plan(problem, "hybrid").complete
