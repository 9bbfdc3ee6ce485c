"""The paper's three strategies on the paper problem: drift, corrections, records, limits."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO

from mwr_opt.errors import ProblemError
from mwr_opt.problem import load_problem, with_values
from mwr_opt.robot import contract_points
from mwr_opt.screw import linear_rates
from mwr_opt.solution import PlanStatus
from mwr_opt.strategies import plan


@pytest.fixture(scope="module")
def paper():
    return load_problem(REPO / "problems" / "paper_line.toml")


@pytest.fixture(scope="module")
def solutions(paper):
    return {name: plan(paper, name) for name in ("ik", "screw", "hybrid")}


def _with_planner(problem, **changes):
    return with_values(problem, {f"planner.{key}": value for key, value in changes.items()})


def test_all_strategies_cover_the_seam(paper, solutions):
    for solution in solutions.values():
        assert solution.status is PlanStatus.COMPLETE
        assert solution.t[-1] == pytest.approx(paper.seam.duration, abs=1e-9)
        assert len(solution.t) == 501
        assert solution.stats.max_orientation_error_rad < 1e-12


def test_ik_strategy_is_exact_at_its_points(solutions):
    ik = solutions["ik"]
    assert ik.stats.max_position_error_m < 1e-12
    assert ik.stats.ik_calls == 500


def test_screw_strategy_drifts_mostly_in_z(paper, solutions):
    screw = solutions["screw"]
    assert screw.stats.ik_calls == 0
    assert screw.stats.max_position_error_m > paper.planner.error_threshold
    # the error grows along the seam
    assert screw.position_error[-1] == screw.position_error.max()
    deviation = np.abs(screw.tcp_position - screw.ideal_position)[-1]
    assert deviation[2] > 5 * deviation[0] and deviation[1] < 1e-15


def test_hybrid_corrects_when_the_threshold_is_passed(paper, solutions):
    hybrid, screw = solutions["hybrid"], solutions["screw"]
    threshold = paper.planner.error_threshold
    assert hybrid.stats.max_position_error_m <= threshold
    assert hybrid.stats.ik_calls == len(hybrid.ik_corrections.sample) >= 1
    first = hybrid.ik_corrections.sample[0]
    # identical to the screw strategy, bit for bit, until the first correction
    np.testing.assert_array_equal(hybrid.q[:first], screw.q[:first])
    np.testing.assert_array_equal(np.flatnonzero(hybrid.ik_used), hybrid.ik_corrections.sample)
    for correction in hybrid.corrections:
        assert correction.error_before > threshold
        # the correction lands on the ideal point, so it jumps by the error it removes
        assert correction.jump == pytest.approx(correction.error_before, abs=1e-12)
        assert hybrid.position_error[correction.sample] < 1e-12
    assert hybrid.stats.max_correction_jump_m == pytest.approx(max(hybrid.ik_corrections.jump))


def test_hybrid_at_fine_steps_holds_a_nanometre(paper):
    fine = _with_planner(paper, step=0.01, error_threshold=1e-9)
    solution = plan(fine, "hybrid")
    assert solution.complete and len(solution.t) == 5001
    assert solution.stats.max_position_error_m <= 1e-9
    assert solution.stats.ik_calls > 100


def test_step_larger_than_the_seam_is_one_step(paper):
    solution = plan(_with_planner(paper, step=80.0, max_step_angle=1.0), "hybrid")
    assert solution.complete
    np.testing.assert_allclose(solution.t, [0.0, 50.0])


def test_last_step_is_shortened_to_end_on_the_seam_end(paper):
    solution = plan(_with_planner(paper, step=0.3), "screw")
    assert solution.t[-1] == pytest.approx(50.0, abs=1e-9)
    assert np.diff(solution.t)[-1] == pytest.approx(50.0 - 166 * 0.3, abs=1e-9)


def test_step_adapts_so_no_theta2_theta3_increment_exceeds_the_maximum(paper):
    limit = 1e-4
    solution = plan(_with_planner(paper, max_step_angle=limit), "screw")
    increments = np.abs(np.diff(solution.q[:, 2:4], axis=0))
    assert increments.max() <= limit * (1 + 1e-9)
    assert len(solution.t) > 501  # smaller steps were taken
    assert solution.complete


def test_speed_beyond_a_velocity_limit_stops_at_the_first_sample(paper):
    fast = with_values(paper, {"seam.velocity": [0.3, 0.0, 0.0]})  # the same duration
    for strategy in ("screw", "hybrid"):
        solution = plan(fast, strategy)
        assert solution.status is PlanStatus.VELOCITY_LIMIT
        assert len(solution.t) == 1
        assert "theta3 needs" in solution.message and "velocity_max = 0.5" in solution.message


def test_plans_are_deterministic(paper):
    first, second = plan(paper, "hybrid"), plan(paper, "hybrid")
    np.testing.assert_array_equal(first.q, second.q)
    np.testing.assert_array_equal(first.qd, second.qd)


def test_rates_and_accelerations_are_those_of_the_screw_flow(paper, solutions):
    """q̇ at each sample moves the TCP with the seam velocity; q̈ matches finite differences."""
    screw = solutions["screw"]
    h = 1e-2  # [s]: large enough that rounding (1e-16 m / h) stays far below 1e-12 m/s
    for k in (0, 250, 499):
        tcp_ahead = contract_points(paper.geometry, screw.q[k] + h * screw.qd[k])["tcp"]
        tcp_behind = contract_points(paper.geometry, screw.q[k] - h * screw.qd[k])["tcp"]
        velocity = (tcp_ahead - tcp_behind) / (2 * h)
        np.testing.assert_allclose(velocity, paper.seam.velocity, atol=1e-13)
        # q̈ = d/dt q̇(q(t)) along the flow, by central differences of the rates
        ahead = linear_rates(paper.geometry, screw.q[k] + h * screw.qd[k], paper.seam.velocity)
        behind = linear_rates(paper.geometry, screw.q[k] - h * screw.qd[k], paper.seam.velocity)
        np.testing.assert_allclose(screw.qdd[k], (ahead - behind) / (2 * h), rtol=1e-6, atol=1e-16)


def test_unknown_strategy_is_a_problem_error(paper):
    with pytest.raises(ProblemError, match="strategy"):
        plan(paper, "fastest")
