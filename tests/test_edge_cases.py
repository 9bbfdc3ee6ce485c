"""Numerical edge cases (issue 6): singularities, limits, reach, speed boundaries, solver limits.

Every strategy on problems built from ``problems/paper_line.toml``. Each case
must end with a clear status (which sample, which joint, why), keep the valid
part of the plan, and leave no NaN or inf anywhere in the Solution. The speed
boundary is checked against an LP that knows nothing of the screw model.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from conftest import REPO, lp_speed_range, reference_of
from hypothesis import given, settings
from hypothesis import strategies as st

import mwr_opt.nlp as nlp_module
import mwr_opt.strategies.ik_points as ik_points
from mwr_opt.errors import ProblemError
from mwr_opt.feasibility import InfeasibleError, speed_profile
from mwr_opt.ik import solve_ik
from mwr_opt.nlp import NLPError
from mwr_opt.path import seam_path
from mwr_opt.problem import STRATEGIES, Limits, Problem, load_problem, with_values
from mwr_opt.robot import contract_points, robot_model
from mwr_opt.screw import speed_interval
from mwr_opt.singularity import SINGULAR_TOLERANCE
from mwr_opt.solution import PlanStatus, Solution
from mwr_opt.strategies import plan
from mwr_opt.strategies.common import first_violation

STOPPED = {PlanStatus.SINGULARITY, PlanStatus.UNREACHABLE, PlanStatus.VELOCITY_LIMIT}
"""How a seam that runs the arm out straight may end (whichever the strategy sees first)."""

A2_PLUS_A3 = 0.75
"""Reach of the paper geometry's wrist from J2 [m] (a2 + a3)."""


@functools.cache
def _paper() -> Problem:
    return load_problem(REPO / "problems" / "paper_line.toml")


@functools.cache
def _solution(case: str, strategy: str) -> Solution:
    return plan(CASES[case](), strategy)


def _stretch_minus_x() -> Problem:
    """The paper start, 200 mm along −x: the wrist leaves the reach at s ≈ 0.164 m."""
    return with_values(_paper(), {"seam.velocity": [-0.001, 0.0, 0.0], "seam.length": 0.2})


def _up_fast_limits() -> Problem:
    """300 mm straight up, velocity limits so wide that only the reach can stop the plan."""
    return with_values(
        _paper(),
        {"seam.velocity": [0.0, 0.0, 0.001], "seam.length": 0.3, "limits.velocity": [100.0] * 6},
    )


def _into_limit() -> Problem:
    """problems/runs_into_limit.toml rebuilt: θ4 ∈ [−0.45, 0.45] rad passed at s ≈ 0.175 m."""
    return with_values(
        _paper(),
        {
            "limits.position_min[4]": -0.45,
            "limits.position_max[4]": 0.45,
            "seam.velocity": [0.002, 0.0, 0.0],
            "seam.length": 0.3,
        },
    )


def _near_cos_theta1() -> Problem:
    """θ1 = π/2 − 1e-3: the arm plane almost along the vehicle axis, the seam along x."""
    return with_values(_paper(), {"start.q[1]": math.pi / 2 - 1e-3})


CASES = {
    "stretch_minus_x": _stretch_minus_x,
    "up_fast_limits": _up_fast_limits,
    "into_limit": _into_limit,
    "near_cos_theta1": _near_cos_theta1,
}


# --------------------------------------------------------------------------- helpers


def _floats(value: Any, path: str) -> Iterator[tuple[str, float]]:
    """Every float in a (nested) metadata / stats value, with its path."""
    if isinstance(value, (float, np.floating)):
        yield path, float(value)
    elif isinstance(value, dict):
        for key, item in value.items():
            yield from _floats(item, f"{path}.{key}")
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield from _floats(item, f"{path}[{i}]")
    elif isinstance(value, np.ndarray) and value.dtype.kind == "f":
        for i, item in enumerate(value.ravel()):
            yield f"{path}[{i}]", float(item)


def non_finite_fields(solution: Solution) -> list[str]:
    """Names of the Solution's float arrays, stats and metadata numbers holding NaN or inf."""
    found = []
    for item in dataclasses.fields(solution):
        value = getattr(solution, item.name)
        if isinstance(value, np.ndarray):
            if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
                found.append(item.name)
        elif item.name in ("stats", "metadata"):
            data = vars(value) if item.name == "stats" else value
            found += [path for path, x in _floats(data, item.name) if not math.isfinite(x)]
    return found


def assert_all_finite(solution: Solution) -> None:
    """No NaN/inf in any array, stat or metadata number; the JSON form is strict JSON too."""
    assert non_finite_fields(solution) == []
    json.dumps(solution.to_dict(), allow_nan=False)


def assert_valid_part(problem: Problem, solution: Solution) -> None:
    """Every kept sample is finite, regular and inside the position and velocity limits."""
    limits = problem.limits
    q, qd = solution.q, solution.qd
    assert np.all((limits.position_min <= q) & (q <= limits.position_max))
    assert np.all(np.abs(np.cos(q[:, 1])) >= SINGULAR_TOLERANCE)
    assert np.all(np.abs(np.sin(q[:, 3])) >= SINGULAR_TOLERANCE)
    slack = 1e-9 * np.maximum(np.abs(limits.velocity_min), np.abs(limits.velocity_max))
    assert np.all((limits.velocity_min - slack <= qd) & (qd <= limits.velocity_max + slack))
    assert np.all(np.diff(solution.t) > 0)


def assert_stop_message(solution: Solution, *words: str) -> None:
    """The message says where (time, arc length, sample) and whatever else is asked."""
    for word in ("at t = ", " s = ", "sample", *words):
        assert word in solution.message, solution.message


# --------------------------------------------------------------------------- (a) sin θ3 → 0


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_stretching_the_arm_stops_before_sin_theta3_vanishes(strategy: str):
    problem, solution = _stretch_minus_x(), _solution("stretch_minus_x", strategy)
    assert solution.status in STOPPED, solution.message
    assert_stop_message(solution)
    if solution.status is PlanStatus.VELOCITY_LIMIT:
        assert "needs" in solution.message and "velocity_" in solution.message  # which joint
    assert solution.stats.samples > 1
    assert_valid_part(problem, solution)
    assert_all_finite(solution)
    # it stops close to where the wrist leaves the reach (x = −√(0.75² − 0.55²)), not early
    start_x = contract_points(problem.geometry, problem.start_q)["tcp"][0]
    end = start_x + math.sqrt(A2_PLUS_A3**2 - 0.55**2)
    s_stop = problem.seam.speed * solution.t[-1]
    assert 0.9 * end <= s_stop <= end + (1e-3 if strategy == "screw" else 0.0)  # screw drifts
    if strategy != "screw":  # the samples kept stay on the seam
        assert solution.stats.max_position_error_m < 1e-5


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_out_of_reach_with_wide_velocity_limits_is_unreachable_or_singular(strategy: str):
    """With velocity limits that never bind, only the reach (or the singular set) stops it."""
    problem, solution = _up_fast_limits(), _solution("up_fast_limits", strategy)
    assert solution.status in (PlanStatus.UNREACHABLE, PlanStatus.SINGULARITY), solution.message
    assert_stop_message(solution)
    if strategy == "ik":
        assert "IK failed" in solution.message and "the arm reaches" in solution.message
    elif strategy == "screw":  # the Euler steps jump across sin θ3 = 0: still caught
        assert "passes through a singularity (sin θ3" in solution.message
    else:  # the closed-form correction finds no configuration
        assert "out of the arm's reach" in solution.message
    assert solution.stats.samples > 1
    assert_valid_part(problem, solution)
    assert_all_finite(solution)
    assert 0.1 < problem.seam.speed * solution.t[-1] < 0.12


def test_a_step_across_the_singular_set_is_a_singularity():
    """A configuration path whose sin θ3 changes sign between two samples passed sin θ3 = 0."""
    problem = _paper()
    t = np.array([0.0, 1.0, 2.0])
    q = np.tile(problem.start_q, (3, 1))
    q[:, 3] = [0.3, 0.1, -0.1]
    violation = first_violation(problem.limits, seam_path(problem), problem.seam.speed, t, q, None)
    assert violation is not None
    assert violation.status is PlanStatus.SINGULARITY and violation.sample == 2
    assert "sin θ3 changes sign" in violation.message


# --------------------------------------------------------------------------- (b) cos θ1 → 0


def test_a_start_on_cos_theta1_zero_is_rejected_by_the_loader():
    with pytest.raises(ProblemError, match="non-singular start") as raised:
        with_values(_paper(), {"start.q[1]": math.pi / 2})
    assert "cos θ1" in str(raised.value)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_near_cos_theta1_zero_the_seam_across_the_arm_plane_needs_a_fast_vehicle(strategy: str):
    """A linear seam keeps θ1 (ω1 = 0): cos θ1 → 0 is met at the start only; v_wl = −v_x·tan θ1."""
    solution = _solution("near_cos_theta1", strategy)
    assert solution.status is PlanStatus.VELOCITY_LIMIT, solution.message
    assert_stop_message(solution, "y needs", "velocity_min = -0.05")
    assert solution.stats.samples == 1  # nothing is valid beyond the start
    assert_all_finite(solution)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_near_cos_theta1_zero_a_seam_in_the_arm_plane_plans(strategy: str):
    problem = with_values(_near_cos_theta1(), {"seam.velocity": [0.0, 0.001, 0.0]})
    solution = plan(problem, strategy)
    assert solution.complete, solution.message
    assert_all_finite(solution)
    if strategy in ("screw", "hybrid"):
        assert np.all(solution.q[:, 1] == problem.start_q[1])  # θ1 never moves


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize(
    "start", [[0.0, math.pi / 2, -1.0, 1.0, 0.0, 0.0], [0, 0, -1.0, 0, 1.0, 0]]
)
def test_a_singular_start_cannot_bypass_the_loader(strategy: str, start: list[float]):
    """dataclasses.replace once skipped validation (the plan then stopped at sample 0); a
    Problem now validates itself on construction, so no strategy ever sees it."""
    with pytest.raises(ProblemError, match=r"start\.q = .*a non-singular start"):
        dataclasses.replace(_paper(), start_q=np.array(start, dtype=float))


# --------------------------------------------------------------------------- (c) position limit


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_position_limit_mid_seam_names_the_joint(strategy: str):
    problem, solution = _into_limit(), _solution("into_limit", strategy)
    assert solution.status is PlanStatus.POSITION_LIMIT, solution.message
    assert_stop_message(solution, "theta4")
    assert solution.stats.samples > 1
    assert_valid_part(problem, solution)
    assert_all_finite(solution)
    assert problem.seam.speed * solution.t[-1] == pytest.approx(0.175, abs=1e-3)


# --------------------------------------------------------------------------- (e) speed boundary


@functools.cache
def _eq4_bound() -> float:
    """The fastest θ1-fixed speed along paper_line's hybrid path (Eq. 4 at every sample)."""
    problem = _paper()
    reference = reference_of(problem)
    speed = problem.seam.speed
    limits = problem.limits
    profile = speed_profile(
        speed * reference.t,
        reference.t,
        reference.qd / speed,
        limits.velocity_min,
        limits.velocity_max,
    )
    return profile.fastest


def _at(factor: float) -> Problem:
    """paper_line at ``factor`` × the Eq. 4 bound, same seam and step length along it."""
    problem, speed = _paper(), _eq4_bound() * factor
    return with_values(
        problem,
        {
            "seam.velocity": list(problem.seam.direction * speed),
            "seam.length": problem.seam.length,
            "planner.step": problem.planner.step * problem.seam.speed / speed,
        },
    )


def test_eq4_bound_of_paper_line_is_the_lp_bound_at_the_binding_start():
    """The bound binds at the start; there the independent LP (θ1 held) gives the same number."""
    problem = _paper()
    bound = _eq4_bound()
    assert bound == pytest.approx(0.5 * problem.geometry.a3, rel=1e-12)  # ω3 = s / a3
    jacobian = robot_model(problem.geometry).tcp_jacobian(problem.start_q)
    lo, hi = problem.limits.velocity_min.copy(), problem.limits.velocity_max.copy()
    free = lp_speed_range(jacobian, problem.seam.direction, lo, hi)
    lo[1] = hi[1] = 0.0  # θ1 held, as the paper's strategies and Eq. 4 hold it
    held = lp_speed_range(jacobian, problem.seam.direction, lo, hi)
    assert free is not None and held is not None
    assert held[1] == pytest.approx(bound, rel=1e-9)
    # the vertical torch's J1/J5 redundancy does not help here: 1.001 × bound is infeasible
    assert free[1] == pytest.approx(bound, rel=1e-9)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_speed_just_below_the_eq4_bound_plans_completely(strategy: str):
    problem = _at(1 - 1e-3)
    solution = plan(problem, strategy)
    assert solution.complete, solution.message
    assert_all_finite(solution)


@pytest.mark.parametrize("factor", [1 - 1e-4, 1 - 1e-6])
def test_optimal_welds_a_speed_inside_the_nlp_headroom(factor: float):
    """Regression: the NLP keeps 1e-3 of every box free; a speed in that band is still feasible."""
    solution = plan(_at(factor), "optimal")
    assert solution.complete, solution.message
    assert solution.nlp.fallback == "min_time"
    assert_all_finite(solution)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_speed_just_above_the_eq4_bound_is_infeasible(strategy: str):
    problem = _at(1 + 1e-3)
    if strategy == "optimal":
        with pytest.raises(InfeasibleError) as raised:
            plan(problem, strategy)
        error = raised.value
        assert error.joint in (3, 4)
        assert error.fastest_overall < error.requested
        assert error.fastest_overall == pytest.approx(_eq4_bound(), rel=1e-3)
        return
    solution = plan(problem, strategy)
    assert solution.status is PlanStatus.VELOCITY_LIMIT, solution.message
    assert_stop_message(solution, "theta3 needs", "velocity_max = 0.5")
    assert solution.stats.samples == 1  # it binds at the start
    assert_all_finite(solution)


ANGLES = st.floats(-math.pi, math.pi, allow_nan=False)
LIMITS = st.lists(st.floats(0.01, 1.0), min_size=6, max_size=6)


@settings(max_examples=80, deadline=None)
@given(
    theta1=ANGLES.filter(lambda a: abs(math.cos(a)) >= 0.1),
    theta2=ANGLES,
    theta3=ANGLES.filter(lambda a: abs(math.sin(a)) >= 0.1),
    theta4=ANGLES,
    theta5=ANGLES,
    direction=st.lists(
        st.floats(-1.0, 1.0).map(lambda x: round(x, 6)), min_size=3, max_size=3
    ).filter(lambda d: np.linalg.norm(d) >= 0.1),
    lower=LIMITS,
    upper=LIMITS,
)
def test_a_speed_the_lp_allows_is_never_reported_infeasible(
    theta1, theta2, theta3, theta4, theta5, direction, lower, upper
):
    """speed_interval and speed_profile against the LP at s = bound·(1 ± 1e-9).

    Configurations keep |cos θ1|, |sin θ3| and |sin(θ2+θ3+θ4)| at least 0.1:
    there the Jacobian is regular and the θ1-fixed Eq. 4 is the whole story
    (with a vertical torch the LP may use J1/J5 and exceed it; see the test above).
    """
    if abs(math.sin(theta2 + theta3 + theta4)) < 0.1:
        return
    q = np.array([0.0, theta1, theta2, theta3, theta4, theta5])
    d = np.asarray(direction) / np.linalg.norm(direction)
    lo, hi = -np.asarray(lower), np.asarray(upper)
    geometry = _paper().geometry
    lp = lp_speed_range(robot_model(geometry).tcp_jacobian(q), d, lo, hi)
    assert lp is not None  # zero is inside every box: s = 0 is always feasible
    interval = speed_interval(geometry, q, d, lo, hi)
    profile = speed_profile(np.zeros(1), np.zeros(1), interval.rates_per_speed[None], lo, hi)
    assert interval.upper == pytest.approx(lp[1], rel=1e-7)
    assert interval.lower == pytest.approx(lp[0], rel=1e-7)
    for bound in (lp[1], interval.upper):
        inside = bound * (1 - 1e-9)
        assert interval.contains(inside)
        assert profile.upper[0] >= inside
        assert not interval.contains(interval.upper * (1 + 1e-9))
    # and the strategies' own check at that speed: q̇ = s·r passes first_violation
    wide = np.full(6, 10.0)
    paper = _paper()
    limits = Limits(lo, hi, paper.limits.acceleration, paper.limits.jerk, -wide, wide)
    rates = interval.upper * (1 - 1e-9) * interval.rates_per_speed
    path = seam_path(paper)
    assert (
        first_violation(limits, path, paper.seam.speed, np.zeros(1), q[None], rates[None]) is None
    )


# --------------------------------------------------------------------------- (f) step > seam


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("max_step_angle", [0.01, 1.0])
def test_a_step_larger_than_the_seam(strategy: str, max_step_angle: float):
    problem = with_values(
        _paper(), {"planner.step": 80.0, "planner.max_step_angle": max_step_angle}
    )
    solution = plan(problem, strategy)
    assert solution.complete, solution.message
    assert_all_finite(solution)
    end = contract_points(problem.geometry, problem.start_q)["tcp"] + 0.05 * problem.seam.direction
    if strategy != "screw":
        np.testing.assert_allclose(solution.tcp_position[-1], end, atol=1e-5)
    if strategy == "optimal":  # TOPP-RA gets enough knots to move between rest and rest
        assert len(solution.t) >= 5 and solution.t[-1] > problem.seam.duration
        assert len(solution.servo.t) > 0


# --------------------------------------------------------------------------- (g) IK failures


def test_ik_strategy_out_of_reach_mid_seam_keeps_the_ik_message():
    """Big steps: the point after the last reachable one is beyond the wrist's reach."""
    problem = with_values(_stretch_minus_x(), {"seam.length": 0.3, "planner.step": 60.0})
    solution = plan(problem, "ik")
    assert solution.status is PlanStatus.UNREACHABLE
    assert_stop_message(solution, "IK failed", "the wrist is", "the arm reaches")
    assert solution.stats.samples == 3
    assert_all_finite(solution)


def test_ik_that_does_not_converge_mid_seam_is_ik_failed(monkeypatch: pytest.MonkeyPatch):
    problem = _paper()
    start = contract_points(problem.geometry, problem.start_q)["tcp"]

    def stubborn(geometry, position, rotation, seed, **options):
        if position[0] - start[0] > 0.02:  # from 20 mm on, Newton is given no chance
            options.update(tolerance=1e-300, max_iterations=0)
        return solve_ik(geometry, position, rotation, seed, **options)

    monkeypatch.setattr(ik_points, "solve_ik", stubborn)
    solution = plan(problem, "ik")
    assert solution.status is PlanStatus.IK_FAILED, solution.message
    assert_stop_message(solution, "IK failed", "Newton refinement stopped")
    assert problem.seam.speed * solution.t[-1] == pytest.approx(0.02, abs=2e-4)
    assert_valid_part(problem, solution)
    assert_all_finite(solution)


# --------------------------------------------------------------------------- (h) NLP iterations


@pytest.mark.parametrize("objective", ["track", "min_time"])
def test_nlp_iteration_limit_is_a_clear_nlp_error(monkeypatch: pytest.MonkeyPatch, objective: str):
    """Decision: an NLP that stops at its iteration limit raises NLPError, no partial Solution.

    (The NLP answers for the whole seam at once: there is no valid part to keep.)
    """
    monkeypatch.setattr(nlp_module, "MAX_ITERATIONS", 1)
    # long_seam_y: its guess θ1 is not the optimum (paper_line's start is certified optimal
    # and needs no iterations: test_nlp_reduced.py)
    with pytest.raises(NLPError) as raised:
        plan(load_problem(REPO / "problems" / "long_seam_y.toml"), "optimal", objective=objective)
    error = raised.value
    assert error.status == "Maximum_Iterations_Exceeded"
    assert "Maximum_Iterations_Exceeded" in str(error) and "MAX_ITERATIONS = 1" in str(error)
    assert objective in str(error)
