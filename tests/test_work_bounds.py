"""Bounds on work and memory, and the servo period's range (issue 10, classes 2 and 3).

A plan whose step loop or servo trajectory would not fit in memory is a
ProblemError naming the entry to change and the count, raised before the work
(the step loops, the NLP, the servo samples) starts. The servo period is at most
0.1 s, and at that period a seam shorter than a few periods is still welded on
the seam, ending at rest at its end. The seam points are checked with the
contract FK of docs/design.md written here, not the library's.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from conftest import REPO
from hypothesis import given, settings
from hypothesis import strategies as st
from ruckig import InputParameter, Result, Ruckig, Trajectory

from mwr_opt import interpolate
from mwr_opt.check import check_problem
from mwr_opt.cli import EXIT_INVALID, main
from mwr_opt.errors import ProblemError
from mwr_opt.problem import Problem, load_problem, with_values
from mwr_opt.strategies import common, optimal, plan, stepping

PAPER = REPO / "problems" / "paper_line.toml"
STRATEGIES = ("ik", "screw", "hybrid", "optimal")


@pytest.fixture(scope="module")
def paper() -> Problem:
    return load_problem(PAPER)


def _plan_or_check(problem: Problem, what: str) -> None:
    """Plan ``problem`` with strategy ``what``, or ``"check"`` it."""
    if what == "check":
        check_problem(problem)
    else:
        plan(problem, what)


def _reference(problem: Problem) -> Any:
    """The reference path of ``problem`` at its speed (complete: with its Eq. 4 profile)."""
    from mwr_opt.path import seam_path
    from mwr_opt.strategies.reference import reference_path

    reference = reference_path(problem, seam_path(problem), problem.seam.speed)
    assert reference.profile is not None
    return reference


def _needed(error: ProblemError) -> float:
    """The count a too_much_work error says the plan would need."""
    found = re.search(r"this plan would need ([0-9.e+]+)", str(error))
    assert found, str(error)
    return float(found.group(1))


# --------------------------------------------------------------------------- steps


@pytest.mark.parametrize("what", [*STRATEGIES, "check"])
def test_a_step_giving_too_many_steps_is_refused_with_the_count(paper: Problem, what: str) -> None:
    """50 s in steps of 1 µs: 5e7 steps (the old loops allocated them all)."""
    problem = with_values(paper, {"planner.step": 1e-6})
    with pytest.raises(ProblemError) as raised:
        _plan_or_check(problem, what)
    assert raised.value.key == "planner.step" and raised.value.value == 1e-6
    assert f"at most {common.MAX_STEPS} steps along the seam" in str(raised.value)
    assert _needed(raised.value) == pytest.approx(5e7, rel=1e-9)


def test_check_on_the_command_line_names_the_step_count(capsys: pytest.CaptureFixture) -> None:
    assert main(["check", str(PAPER), "--set", "planner.step=1e-6"]) == EXIT_INVALID
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert "planner.step = 1e-06" in captured.err and "would need 5e+07" in captured.err


@pytest.mark.parametrize("what", ["screw", "hybrid", "optimal", "check"])
def test_split_steps_beyond_the_bound_name_max_step_angle(
    paper: Problem, what: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """500 nominal steps pass the step count; split by θ3's 2.9e-4 rad a step into pieces of
    at most 1 µrad they are 1.4e5 steps, past a bound lowered to 1000."""
    monkeypatch.setattr(stepping, "MAX_STEPS", 1000)
    problem = with_values(paper, {"planner.max_step_angle": 1e-6})
    with pytest.raises(ProblemError) as raised:
        _plan_or_check(problem, what)
    assert raised.value.key == "planner.max_step_angle" and raised.value.value == 1e-6
    message = str(raised.value)
    assert "at most 1000 steps (each θ2/θ3 change at most planner.max_step_angle" in message
    assert 1000 < _needed(raised.value) <= 1000 + stepping.CHUNK


# --------------------------------------------------------------------------- servo samples


class _NLPReached(Exception):
    """Raised in place of the weld NLP: the plan got past the bounds on work."""


def _no_nlp(*args: object, **keywords: object) -> None:
    raise _NLPReached


SLOW_RAMPS = {"limits.acceleration": [1e-4] * 6, "planner.servo_period": 1e-5, "seam.length": 0.09}
"""90 s at 1 mm/s with 10 µs servo samples: 9e6 samples, within the bound; accelerations of
1e-4 rad/s² add a ramp of ≈ 29 s (the servo samples then number ≈ 1.19e7)."""


@pytest.mark.parametrize(
    ("values", "needed"),
    [
        ({"planner.servo_period": 1e-5, "seam.length": 0.2}, 2e7),  # 200 s in steps of 10 µs
        (SLOW_RAMPS, 1.19e7),
    ],
    ids=["servo_period", "accelerations"],
)
def test_too_many_servo_samples_are_refused_before_the_nlp(
    paper: Problem, values: dict, needed: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(optimal, "solve_weld_nlp", _no_nlp)
    with pytest.raises(ProblemError) as raised:
        plan(with_values(paper, values), "optimal")
    assert raised.value.key == "planner.servo_period"
    assert raised.value.value == values["planner.servo_period"]
    assert f"at most {interpolate.MAX_SERVO_SAMPLES} servo samples" in str(raised.value)
    assert _needed(raised.value) == pytest.approx(needed, rel=0.01)


def test_the_same_seam_with_fast_ramps_reaches_the_nlp(
    paper: Problem, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The accelerations, not the seam or the period, made the case above too long."""
    monkeypatch.setattr(optimal, "solve_weld_nlp", _no_nlp)
    fast = {key: value for key, value in SLOW_RAMPS.items() if key != "limits.acceleration"}
    with pytest.raises(_NLPReached):
        plan(with_values(paper, fast), "optimal")


@pytest.mark.parametrize(
    ("values", "objective"),
    [
        ({"limits.jerk": [1e-3] * 6}, "track"),
        ({"limits.jerk": [1e-3] * 6}, "min_time"),
        ({"limits.acceleration": [1e-4] * 6}, "track"),
    ],
    ids=["tiny_jerk_track", "tiny_jerk_min_time", "tiny_acceleration_track"],
)
def test_the_servo_estimate_is_close_below_what_the_plan_has(
    paper: Problem, values: dict, objective: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The estimate is Ruckig's duration for one motion under the path's bounds, a few
    percent below the samples of Ruckig's pieces. (Each jerk-limited ramp taken as
    v/a + a/j, 2000 s with a tiny jerk, refused the tiny-jerk weld at 0.1 ms for a
    claimed 4.05e7 samples: it has 5.4e5.)"""
    monkeypatch.setattr(optimal, "MAX_SERVO_SAMPLES", 100_000)  # admits up to 1e5
    problem = with_values(paper, values)
    solution = plan(problem, "optimal", objective=objective)
    assert solution.complete, solution.message
    reference = _reference(problem)
    speed = problem.seam.speed if objective == "track" else None
    estimate = optimal._servo_sample_estimate(problem, reference, reference.profile, speed)
    assert solution.servo.samples / 1.06 <= estimate <= solution.servo.samples


def _ruckig_duration(length: float, speed: float, acceleration: float, jerk: float) -> float:
    """Ruckig's time-optimal motion over ``length`` from rest to rest (one coordinate)."""
    parameters = InputParameter(1)
    parameters.current_position, parameters.target_position = [0.0], [length]
    parameters.current_velocity = parameters.current_acceleration = [0.0]
    parameters.target_velocity = parameters.target_acceleration = [0.0]
    parameters.max_velocity = [speed]
    parameters.max_acceleration = [acceleration]
    parameters.max_jerk = [jerk]
    trajectory = Trajectory(1)
    assert Ruckig(1).calculate(parameters, trajectory) == Result.Working
    return trajectory.duration


@settings(deadline=None, max_examples=200)
@given(
    length=st.floats(1e-6, 1e3),
    speed=st.floats(1e-6, 10.0),
    acceleration=st.floats(1e-4, 1e4),
    jerk=st.floats(1e-3, 1e6),
)
def test_rest_to_rest_duration_is_ruckigs(
    length: float, speed: float, acceleration: float, jerk: float
) -> None:
    """Every regime: cruise or none, the acceleration bound reached or not."""
    expected = _ruckig_duration(length, speed, acceleration, jerk)
    duration = interpolate.rest_to_rest_duration(length, speed, acceleration, jerk)
    assert duration == pytest.approx(expected, rel=1e-7)


@pytest.fixture(scope="module")
def scaling_benchmark() -> ModuleType:
    """benchmarks/scaling.py as a module (its ``tables`` import resolved, then undone)."""
    folder = REPO / "benchmarks"
    saved_path, saved_tables = list(sys.path), sys.modules.get("tables")
    sys.path.insert(0, str(folder))
    try:
        spec = importlib.util.spec_from_file_location("scaling_benchmark", folder / "scaling.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path[:] = saved_path
        sys.modules.pop("tables", None)
        if saved_tables is not None:
            sys.modules["tables"] = saved_tables
    return module


def test_the_20_m_seam_of_the_scaling_benchmark_is_admitted(scaling_benchmark: ModuleType) -> None:
    """Its plan has 2,500,068 servo samples (README); the estimate on its reference path."""
    problem = scaling_benchmark.scaled_problem(20.0)
    reference = _reference(problem)
    assert reference.arc[-1] == pytest.approx(20.0)
    estimate = optimal._servo_sample_estimate(
        problem, reference, reference.profile, problem.seam.speed
    )
    assert estimate == pytest.approx(2_500_068, rel=1e-3)
    optimal._check_servo_samples(problem, reference, reference.profile, problem.seam.speed)


def test_the_interpolation_bounds_its_samples_before_sampling(
    paper: Problem, monkeypatch: pytest.MonkeyPatch
) -> None:
    """What the estimate misses, the interpolation refuses from Ruckig's duration."""
    monkeypatch.setattr(interpolate, "MAX_SERVO_SAMPLES", 1000)
    with pytest.raises(interpolate.InterpolationError) as raised:
        plan(paper, "optimal")
    message = str(raised.value)
    assert "5e+04 servo samples at the servo period 0.001 s, more than 1000" in message
    assert "raise planner.servo_period" in message


# --------------------------------------------------------------------------- servo period


@pytest.mark.parametrize("period", [49.0, 60.0])
def test_a_servo_period_longer_than_the_motion_is_refused(
    paper: Problem, period: float, capsys: pytest.CaptureFixture
) -> None:
    """49 s gave three samples 49 s apart on a 50 s weld, 60 s two."""
    with pytest.raises(ProblemError) as raised:
        with_values(paper, {"planner.servo_period": period})
    assert raised.value.key == "planner.servo_period"
    assert "from 1e-05 to 0.1 [s]" in str(raised.value)
    argv = ["plan", str(PAPER), "--set", f"planner.servo_period={period:g}"]
    assert main(argv) == EXIT_INVALID
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert f"planner.servo_period = {period:g}: expected" in captured.err
    assert "from 1e-05 to 0.1 [s]" in captured.err


def _unit(phi: np.ndarray, theta1: np.ndarray) -> np.ndarray:
    """u(φ) of docs/design.md, (N, 3)."""
    return np.column_stack(
        [np.sin(phi) * np.cos(theta1), np.sin(phi) * np.sin(theta1), np.cos(phi)]
    )


def _tcp(problem: Problem, q: np.ndarray) -> np.ndarray:
    """The contract TCP (N, 3) [m] of q (N, 6), from docs/design.md's table."""
    g = problem.geometry
    y, t1, t2, t3, t4 = (q[:, i] for i in range(5))
    base = np.column_stack([np.zeros_like(y), y, np.zeros_like(y)]) + np.asarray(g.base_offset)
    p2 = base + np.array([0.0, 0.0, g.a1])
    p3 = p2 + g.a2 * _unit(t2, t1)
    p4 = p3 + g.a3 * _unit(t2 + t3, t1)
    return p4 - g.d5 * _unit(t2 + t3 + t4, t1)


@pytest.mark.parametrize("length", [2e-4, 2e-3])
def test_the_largest_servo_period_welds_a_short_seam_on_the_seam(
    paper: Problem, length: float
) -> None:
    """0.1 s servo samples on a weld of 0.2 s (two periods) and 2 s."""
    problem = with_values(paper, {"planner.servo_period": 0.1, "seam.length": length})
    solution = plan(problem, "optimal")
    assert solution.complete, solution.message
    servo = solution.servo
    np.testing.assert_allclose(np.diff(servo.t), 0.1, rtol=1e-9)
    assert servo.t[-1] >= length / problem.seam.speed  # at most the weld speed
    start = _tcp(problem, problem.start_q[None, :])[0]
    direction = problem.seam.velocity / np.linalg.norm(problem.seam.velocity)
    offset = _tcp(problem, servo.q) - start
    along = offset @ direction
    across = np.linalg.norm(offset - np.outer(along, direction), axis=1)
    threshold = problem.planner.error_threshold
    assert np.all(across <= threshold)
    assert np.all(np.diff(along) >= -threshold) and np.all(along >= -threshold)
    assert abs(along[-1] - length) <= threshold  # the end of the seam
    np.testing.assert_allclose(servo.qd[-1], 0.0, atol=1e-12)  # at rest
    np.testing.assert_allclose(servo.qdd[-1], 0.0, atol=1e-12)
