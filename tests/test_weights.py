"""The track objective's weights do what their names say; θ1 can be kept fixed.

On long_seam_y (a vertical torch: θ1 and the vehicle can each carry the weld
across the arm plane) every term of the track objective, computed here from
the NLP's rates as docs/pipeline.md writes it, never gets worse as its own
weight grows, and gets strictly better from weight 0 to a large one. With the
default weights effort, vehicle and margin all turn θ1 to its clearance bound
(the plan is then the same whichever of them is zeroed: the other two still
pull it there); ``planner.theta1_redundancy = "fixed"`` keeps θ1 still.
"""

from __future__ import annotations

import itertools
from functools import cache

import numpy as np
import pytest
from conftest import REPO

from mwr_opt.nlp import solve_weld_nlp
from mwr_opt.path import seam_path
from mwr_opt.problem import load_problem
from mwr_opt.strategies import plan
from mwr_opt.strategies.reference import reference_path

BASE = {  # every term off but a little smoothness, so that the optimum is unique
    "planner.weights.effort": 0.0,
    "planner.weights.vehicle": 0.0,
    "planner.weights.theta1": 0.0,
    "planner.weights.margin": 0.0,
    "planner.weights.smoothness": 0.1,
}


@cache
def _problem():
    return load_problem(REPO / "problems" / "long_seam_y.toml")


@cache
def _reference():
    problem = _problem()
    return reference_path(problem, seam_path(problem), problem.seam.speed)


def _solve(changes: dict[str, float]):
    problem = _problem().with_values({**BASE, **changes})
    reference = _reference()
    return problem, solve_weld_nlp(
        problem,
        seam_path(problem),
        problem.seam.speed,
        reference.arc,
        reference.tracked.q,
        "track",
    )


def _terms(problem, result) -> dict[str, float]:
    """The objective's terms from the NLP's rates (independent of the NLP's own code)."""
    limits = problem.limits
    scale = np.maximum(np.abs(limits.velocity_min), np.abs(limits.velocity_max))
    normalised = result.qd / scale
    delta = np.diff(result.arc)
    change = result.speed * np.diff(result.qd, axis=0) / (limits.acceleration * delta[:-1, None])
    segments = len(result.qd)
    return {
        "effort": float(np.sum(normalised**2) / segments),
        "vehicle": float(np.sum(normalised[:, 0] ** 2) / segments),
        "theta1": float(np.sum(normalised[:, 1] ** 2) / segments),
        "smoothness": float(np.sum(change**2) / max(segments - 1, 1)),
        "margin": float(np.abs(normalised).max()),  # μ: the largest normalised rate
    }


@pytest.mark.parametrize("weight", ["effort", "vehicle", "theta1", "smoothness", "margin"])
def test_each_weight_improves_its_own_term(weight: str):
    values = (0.0, 1.0, 1000.0) if weight != "smoothness" else (0.001, 0.1, 1000.0)
    terms = []
    for value in values:
        problem, result = _solve({f"planner.weights.{weight}": value})
        assert result.success
        terms.append(_terms(problem, result)[weight])
    for lower, higher in itertools.pairwise(terms):
        assert higher <= lower * (1 + 1e-6) + 1e-12  # a larger weight never makes it worse
    assert terms[-1] < terms[0] * (1 - 1e-3)  # and it acts: from small to large it improves


def test_the_weights_move_the_vehicle_and_theta1_in_their_directions():
    _, neutral = _solve({})
    _, prefer_arm = _solve({"planner.weights.vehicle": 1000.0})
    _, prefer_vehicle = _solve({"planner.weights.theta1": 1000.0})

    def travel(result):
        return abs(result.q[-1, 0] - result.q[0, 0]), np.ptp(result.q[:, 1])

    vehicle_neutral, theta1_neutral = travel(neutral)
    vehicle_arm, theta1_arm = travel(prefer_arm)
    vehicle_vehicle, theta1_vehicle = travel(prefer_vehicle)
    assert vehicle_arm < vehicle_neutral and theta1_arm > theta1_neutral
    assert vehicle_vehicle > vehicle_neutral and theta1_vehicle < theta1_neutral


def test_theta1_redundancy_fixed_keeps_theta1_at_its_start():
    problem = _problem().with_values({"planner.theta1_redundancy": "fixed"})
    solution = plan(problem, "optimal")
    assert solution.complete and solution.weld.theta1_redundancy is False
    start = problem.start_q[1]
    assert np.abs(solution.servo.q[:, 1] - start).max() < 1e-12
    assert np.abs(solution.q[:, 1] - start).max() < 1e-12
    used = plan(_problem(), "optimal")
    assert used.weld.theta1_redundancy is True and np.ptp(used.q[:, 1]) > 0.5
    # with θ1 fixed the vehicle carries the weld across: v_wl = v_y − v_x·tan θ1 (contract)
    vx, vy, _ = problem.seam.velocity
    expected = (vy - vx * np.tan(start)) * problem.seam.duration
    assert solution.q[-1, 0] - solution.q[0, 0] == pytest.approx(expected, rel=1e-4)
