"""The bundled problems as a suite: every problem, every strategy, checked independently.

Each problem in ``problems/*.toml`` is loaded, checked (Eq. 4 at the start) and
planned with ``ik``, ``screw`` and ``hybrid``; the samples must respect the
limits, the hybrid must hold the error threshold, and a saved-and-reloaded
hybrid solution must match a Pinocchio FK recomputation of its tracking errors.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
import pytest

from mwr_opt.check import check_problem
from mwr_opt.problem import STRATEGIES, Problem, load_problem, with_values
from mwr_opt.robot import robot_model
from mwr_opt.solution import WELD, PlanStatus, Solution, load_solution
from mwr_opt.strategies import plan

PROBLEMS_DIR = Path(__file__).resolve().parents[1] / "problems"
PROBLEM_FILES = sorted(PROBLEMS_DIR.glob("*.toml"))
PROBLEM_IDS = [path.stem for path in PROBLEM_FILES]

EXPECTED_STOPS = {"runs_into_limit": (PlanStatus.POSITION_LIMIT, "theta4")}
"""Problems that must not plan completely: (status, joint named in the message)."""

COMPLETE_FILES = [path for path in PROBLEM_FILES if path.stem not in EXPECTED_STOPS]
VELOCITY_RTOL = 1e-9
FK_TOLERANCE = 1e-12  # [m]


@functools.cache
def _problem(path: Path) -> Problem:
    return load_problem(path)


@functools.cache
def _solution(path: Path, strategy: str) -> Solution:
    return plan(_problem(path), strategy)


def _one_step_drift(path: Path) -> float:
    """Largest increase of the screw strategy's TCP error over one step [m]."""
    errors = _solution(path, "screw").position_error
    return float(np.diff(errors).max(initial=0.0))


def test_suite_has_the_expected_problems():
    assert {"paper_line", *EXPECTED_STOPS} <= set(PROBLEM_IDS)
    assert len(COMPLETE_FILES) >= 4


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=PROBLEM_IDS)
def test_problem_loads_and_its_speed_is_feasible_at_the_start(path: Path):
    problem = _problem(path)
    assert problem.name == path.stem
    assert problem.description.strip()
    report = check_problem(problem)
    assert report.speed_feasible_at_start, report.to_text()


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("path", PROBLEM_FILES, ids=PROBLEM_IDS)
def test_samples_respect_limits_and_are_finite(path: Path, strategy: str):
    problem, solution = _problem(path), _solution(path, strategy)
    limits = problem.limits
    for item in dataclasses.fields(solution):
        value = getattr(solution, item.name)
        if isinstance(value, np.ndarray) and value.dtype.kind == "f":
            assert np.all(np.isfinite(value)), f"{item.name} has NaN or inf"
    stats = solution.stats
    assert np.all(
        np.isfinite(
            [
                stats.max_position_error_m,
                stats.rms_position_error_m,
                stats.max_orientation_error_rad,
                stats.max_correction_jump_m,
                *stats.position_margin,
                *stats.velocity_margin,
            ]
        )
    )
    qd, q = solution.qd, solution.q
    assert np.all(qd >= limits.velocity_min - VELOCITY_RTOL * np.abs(limits.velocity_min))
    assert np.all(qd <= limits.velocity_max + VELOCITY_RTOL * np.abs(limits.velocity_max))
    assert np.all(q >= limits.position_min)
    assert np.all(q <= limits.position_max)
    assert len(solution.t) == solution.stats.samples == len(q)


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("path", COMPLETE_FILES, ids=[p.stem for p in COMPLETE_FILES])
def test_problem_plans_complete(path: Path, strategy: str):
    problem, solution = _problem(path), _solution(path, strategy)
    assert solution.status is PlanStatus.COMPLETE, solution.message
    assert solution.message == ""
    if strategy == "optimal":  # retimed from rest to rest: the ramps take a little longer
        assert solution.ideal_position[-1] == pytest.approx(
            solution.ideal_position[0] + problem.seam.velocity * problem.seam.duration, abs=1e-12
        )
        assert problem.seam.duration < solution.t[-1] < 1.1 * problem.seam.duration
    else:
        assert solution.t[-1] == pytest.approx(problem.seam.duration, rel=1e-12)
    assert solution.stats.samples <= 2001  # keep the suite cheap


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=PROBLEM_IDS)
def test_hybrid_error_within_threshold_plus_one_step_drift(path: Path):
    threshold = _problem(path).planner.error_threshold
    hybrid = _solution(path, "hybrid")
    assert hybrid.stats.max_position_error_m <= threshold + _one_step_drift(path)


def test_screw_drift_grows_with_step():
    problem = _problem(PROBLEMS_DIR / "paper_line.toml")
    errors = []
    for step in (0.05, 0.1, 0.2):
        changed = with_values(problem, {"planner.step": step})
        solution = plan(changed, "screw")
        assert solution.complete, solution.message
        errors.append(solution.stats.max_position_error_m)
    assert errors[0] < errors[1] < errors[2], errors


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=PROBLEM_IDS)
def test_reloaded_hybrid_solution_matches_pinocchio_fk(path: Path, tmp_path: Path):
    problem = _problem(path)
    saved = _solution(path, "hybrid").save(tmp_path / f"{path.stem}.json")
    solution = load_solution(saved)
    model = robot_model(problem.geometry)
    tcp = np.array([model.tcp_position(q) for q in solution.q])
    ideal = model.tcp_position(problem.start_q) + np.outer(solution.t, problem.seam.velocity)
    errors = np.linalg.norm(tcp - ideal, axis=1)[solution.phase == WELD]
    np.testing.assert_allclose(tcp, solution.tcp_position, rtol=0, atol=FK_TOLERANCE)
    assert abs(errors.max() - solution.stats.max_position_error_m) <= FK_TOLERANCE
    rms = float(np.sqrt(np.mean(errors**2)))
    assert abs(rms - solution.stats.rms_position_error_m) <= FK_TOLERANCE


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("stem", sorted(EXPECTED_STOPS))
def test_limited_problem_stops_and_keeps_the_valid_part(stem: str, strategy: str):
    path = PROBLEMS_DIR / f"{stem}.toml"
    problem, solution = _problem(path), _solution(path, strategy)
    status, joint = EXPECTED_STOPS[stem]
    assert solution.status is status, solution.message
    assert joint in solution.message and " s = " in solution.message  # which joint, where
    assert solution.stats.samples > 1
    assert 0.0 < solution.t[-1] < problem.seam.duration
    last = solution.q[-1]
    limits = problem.limits
    assert np.all((limits.position_min <= last) & (last <= limits.position_max))
