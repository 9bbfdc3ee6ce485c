"""Shared fixtures: the bundled problems and the paper geometry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from mwr_opt.path import seam_path
from mwr_opt.problem import Geometry, Problem, with_values
from mwr_opt.strategies.results import TrackedPath
from mwr_opt.strategies.stepping import track_steps

REPO = Path(__file__).resolve().parents[1]
PROBLEM_FILES = sorted((REPO / "problems").glob("*.toml"))

PAPER_GEOMETRY = Geometry(a1=0.20, a2=0.40, a3=0.35, d5=0.20)
OFFSET_GEOMETRY = Geometry(a1=0.25, a2=0.45, a3=0.30, d5=0.15, base_offset=(0.12, -0.07, 0.31))


@pytest.fixture(params=[PAPER_GEOMETRY, OFFSET_GEOMETRY], ids=["paper", "offset"])
def geometry(request: pytest.FixtureRequest) -> Geometry:
    """The paper's assumed geometry and one with other lengths and a base offset."""
    return request.param


def contract_fk(geometry: Geometry, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(TCP (N, 3), torch axis t (N, 3)) of q (N, 6) from the contract, written here."""
    q = np.atleast_2d(q)
    y, t1, t2, t3, t4 = (q[:, i] for i in range(5))

    def u(phi: np.ndarray) -> np.ndarray:
        return np.stack([np.sin(phi) * np.cos(t1), np.sin(phi) * np.sin(t1), np.cos(phi)], 1)

    base = np.stack([np.zeros_like(y), y, np.zeros_like(y)], 1) + geometry.base_offset
    p2 = base + np.array([0.0, 0.0, geometry.a1])
    p4 = p2 + geometry.a2 * u(t2) + geometry.a3 * u(t2 + t3)
    axis = -u(t2 + t3 + t4)
    return p4 + geometry.d5 * axis, axis


def random_configurations(rng: np.random.Generator, count: int) -> np.ndarray:
    """(count, 6) configurations: y in [-2, 2] m, angles in [-π, π]."""
    q = rng.uniform(-np.pi, np.pi, size=(count, 6))
    q[:, 0] = rng.uniform(-2.0, 2.0, size=count)
    return q


def regular_configurations(
    rng: np.random.Generator, count: int, margin: float = 0.05
) -> np.ndarray:
    """Random configurations with |cos θ1| and |sin θ3| at least ``margin``."""
    q = random_configurations(rng, 4 * count)
    keep = (np.abs(np.cos(q[:, 1])) >= margin) & (np.abs(np.sin(q[:, 3])) >= margin)
    return q[keep][:count]


def lp_speed_range(jacobian, direction, lower, upper):
    """min and max s subject to J·qdot = (s·d, 0), lower <= qdot <= upper (independent LP)."""
    a_eq = np.hstack([jacobian, -np.r_[direction, 0, 0, 0][:, None]])
    bounds = [(lower[i], upper[i]) for i in range(6)] + [(None, None)]
    results = []
    for sign in (1.0, -1.0):
        cost = np.zeros(7)
        cost[6] = sign
        result = linprog(cost, A_eq=a_eq, b_eq=np.zeros(6), bounds=bounds, method="highs")
        results.append(result)
    if results[0].status == 2:
        return None
    assert results[0].status == 0 and results[1].status == 0
    return results[0].x[6], results[1].x[6]


def reference_of(
    problem: Problem, *, correct: bool = True, check_velocity: bool = False
) -> TrackedPath:
    """The problem's seam by the step loop at the requested speed (by default the hybrid
    reference path of the optimal pipeline: IK-corrected, velocity limits off)."""
    return track_steps(
        problem,
        seam_path(problem),
        problem.seam.speed,
        problem.planner.step,
        correct=correct,
        check_velocity=check_velocity,
    )


def with_seam_velocity(problem: Problem, velocity) -> Problem:
    """``problem`` with the seam's TCP velocity [m/s] changed, its length kept."""
    velocity = [float(v) for v in velocity]
    return with_values(problem, {"seam.velocity": velocity, "seam.length": problem.seam.length})
