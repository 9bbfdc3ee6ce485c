"""The Python API under hostile use (issue 10, classes 7, 14 and 17 in part).

Wrong argument types are named MwrErrors (not AttributeError or TypeError from
inside); problems compare by value and cannot be made invalid; limits that tie
name the lowest joint index everywhere a binding limit is reported; and
``Solution.interpolate`` of an optimal plan follows the servo trajectory, the
one the robot executes, compared here with scipy's quintic Hermite.
"""

from __future__ import annotations

import copy
import dataclasses
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import PROBLEM_FILES, REPO
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BPoly

import mwr_opt
from mwr_opt import feasibility
from mwr_opt.check import check_problem
from mwr_opt.cli import EXIT_OK, main
from mwr_opt.errors import InputError, MwrError, ProblemError
from mwr_opt.problem import Problem, load_problem, with_values
from mwr_opt.solution import Solution, load_solution
from mwr_opt.strategies import plan

PAPER = REPO / "problems" / "paper_line.toml"


@pytest.fixture(scope="module")
def paper() -> Problem:
    return load_problem(PAPER)


@pytest.fixture(scope="module")
def hybrid(paper: Problem) -> Solution:
    return plan(paper, "hybrid")


# --------------------------------------------------------------------------- argument types


def _sweep_to_a_number(problem: Problem, solution: Solution) -> object:
    from mwr_opt.sweeps import sweep

    return sweep(
        problem,
        {"limits.velocity[3]": [0.5]},
        feasibility_only=True,
        executor="serial",
        out=123,
        progress=False,
    )


WRONG_CALLS: dict[str, tuple[Callable[[Problem, Solution], object], str]] = {
    "with_values_none": (lambda p, s: with_values(p, None), "assignments"),
    "method_with_values_list": (lambda p, s: p.with_values([("planner.step", 1)]), "assignments"),
    "check_problem_path": (lambda p, s: check_problem(str(PAPER)), "problem"),
    "check_problem_none": (lambda p, s: check_problem(None), "problem"),
    "sweep_out_number": (_sweep_to_a_number, "out"),
    "load_solution_none": (lambda p, s: load_solution(None), "path"),
    "save_none": (lambda p, s: s.save(None), "path"),
    "interpolate_text": (lambda p, s: s.interpolate("abc"), "times"),
    "interpolate_nan": (lambda p, s: s.interpolate([np.nan]), "times"),
    "interpolate_2d": (lambda p, s: s.interpolate([[1.0, 2.0]]), "times"),
}
"""Calls with an argument of the wrong type or value, and the argument's name. Before:
AttributeError ('NoneType' object has no attribute 'items'; 'str' object has no attribute
'robot'), TypeError (expected str, bytes or os.PathLike object), ValueError (could not
convert string to float), or no error at all (a NaN time interpolated to NaN)."""


@pytest.mark.parametrize("name", sorted(WRONG_CALLS))
def test_a_wrong_argument_is_a_named_input_error(
    paper: Problem, hybrid: Solution, name: str
) -> None:
    call, argument = WRONG_CALLS[name]
    with pytest.raises(InputError) as raised:
        call(paper, hybrid)
    assert isinstance(raised.value, MwrError) and raised.value.argument == argument
    assert str(raised.value).startswith(f"argument {argument}: expected ")
    assert "\n" not in str(raised.value)


@pytest.mark.parametrize("objective", ["track", "min_time"])
@pytest.mark.parametrize("strategy", ["ik", "screw", "hybrid"])
def test_an_objective_for_a_strategy_without_one_is_a_problem_error(
    paper: Problem, strategy: str, objective: str
) -> None:
    """plan(p, "hybrid", objective="min_time") planned a hybrid weld and dropped it."""
    with pytest.raises(ProblemError) as raised:
        plan(paper, strategy, objective=objective)
    assert raised.value.key == "objective" and raised.value.value == objective
    assert f"expected no objective with strategy {strategy!r}" in str(raised.value)


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=lambda path: path.stem)
def test_two_loads_of_a_bundled_problem_are_equal_and_hash_alike(path: Path) -> None:
    """Through a str and a Path, and after a copy or a pickle (as sweeps send it)."""
    a, b = load_problem(path), load_problem(str(path))
    others = [b, copy.deepcopy(a), pickle.loads(pickle.dumps(a)), with_values(a, {})]
    for other in others:
        assert other == a and hash(other) == hash(a)
    assert len({a, *others}) == 1
    assert a != with_values(a, {"planner.step": a.planner.step * 2})


_L = dataclasses.replace  # the changes below, on the parts of paper_line


INVALID_REPLACEMENTS: dict[str, tuple[Callable[[Problem], dict[str, Any]], str]] = {
    "velocity_min_above_max": (
        lambda p: {"limits": _L(p.limits, velocity_min=np.full(6, 0.6))},
        "limits.velocity_min[0]",
    ),
    "position_min_above_max": (
        lambda p: {"limits": _L(p.limits, position_min=p.limits.position_max + 1.0)},
        "limits.position_min[0]",
    ),
    "acceleration_negative": (
        lambda p: {"limits": _L(p.limits, acceleration=-p.limits.acceleration)},
        "limits.acceleration[0]",
    ),
    "start_outside_the_limits": (
        lambda p: {"start_q": [0.0, 0.0, -1.047, 1.047, 3.0, 0.0]},
        "start.q[4]",
    ),
    "start_singular": (lambda p: {"start_q": [0.0, 0.0, -1.047, 0.0, 0.0, 0.0]}, "start.q"),
    "start_of_five": (lambda p: {"start_q": np.zeros(5)}, "start.q"),
    "link_negative": (lambda p: {"geometry": _L(p.geometry, a2=-0.4)}, "robot.a2"),
    "base_offset_nan": (
        lambda p: {"geometry": _L(p.geometry, base_offset=(np.nan, 0.0, 0.0))},
        "robot.base_offset[0]",
    ),
    "servo_period_60_s": (
        lambda p: {"planner": _L(p.planner, servo_period=60.0)},
        "planner.servo_period",
    ),
    "strategy_unknown": (lambda p: {"planner": _L(p.planner, strategy="fast")}, "planner.strategy"),
    "weight_negative": (
        lambda p: {"planner": _L(p.planner, weights=_L(p.planner.weights, effort=-1.0))},
        "planner.weights.effort",
    ),
    "duration_negative": (lambda p: {"seam": _L(p.seam, duration=-1.0)}, "seam.duration"),
    "name_a_number": (lambda p: {"name": 5}, "name"),
}
"""dataclasses.replace changes of paper_line that tests/test_architecture.py does not make
(it changes the seam velocity to NaN, the step to 0 and the seam to a string)."""


@pytest.mark.parametrize("name", sorted(INVALID_REPLACEMENTS))
def test_a_problem_replaced_with_invalid_parts_is_a_problem_error(
    paper: Problem, name: str
) -> None:
    change, key = INVALID_REPLACEMENTS[name]
    with pytest.raises(ProblemError) as raised:
        dataclasses.replace(paper, **change(paper))
    assert raised.value.key == key


# --------------------------------------------------------------------------- ties


NEAR = 1e-13
"""θ4's velocity box narrowed by this (relative): its speed bounds lie 1e-13 below θ3's."""


@pytest.fixture(params=[0.0, NEAR], ids=["exact_tie", "near_tie"])
def tied(request: pytest.FixtureRequest, paper: Problem) -> Problem:
    """paper_line, whose start has ω3 = −ω4: θ3 and θ4 bound the speed alike at both ends."""
    narrower = 0.5 * (1 - request.param)
    return with_values(
        paper, {"limits.velocity_min[4]": -narrower, "limits.velocity_max[4]": narrower}
    )


def test_speed_interval_at_the_start_names_theta3(tied: Problem) -> None:
    limits = tied.limits
    interval = mwr_opt.speed_interval(
        tied.geometry, tied.start_q, tied.seam.direction, limits.velocity_min, limits.velocity_max
    )
    assert interval.rates_per_speed[3] == -interval.rates_per_speed[4] != 0
    assert interval.binding_upper is not None and interval.binding_lower is not None
    assert (interval.binding_upper.name, interval.binding_upper.side) == ("theta3", "max")
    assert (interval.binding_lower.name, interval.binding_lower.side) == ("theta3", "min")


def test_speed_profile_at_the_start_names_theta3(tied: Problem) -> None:
    from mwr_opt.path import seam_path
    from mwr_opt.strategies.reference import reference_path

    reference = reference_path(tied, seam_path(tied), tied.seam.speed)
    limits = tied.limits
    rates = reference.tracked.qd / tied.seam.speed
    profile = feasibility.speed_profile(
        reference.arc, reference.tracked.t, rates, limits.velocity_min, limits.velocity_max
    )
    assert feasibility.first_minimum(profile.upper) == 0  # the seam's fastest speed: at s = 0
    assert (profile.joint_upper[0], profile.side_upper[0]) == (3, "max")
    assert (profile.joint_lower[0], profile.side_lower[0]) == (3, "min")


def test_check_names_theta3(tied: Problem, capsys: pytest.CaptureFixture) -> None:
    report = check_problem(tied)
    assert report.interval.binding_upper is not None and report.seam_interval is not None
    assert report.interval.binding_upper.name == "theta3"
    assert report.seam_interval.binding_upper is not None
    assert report.seam_interval.binding_upper.name == "theta3"
    assert report.seam_interval.binding_upper.s == 0.0
    narrower = float(tied.limits.velocity_max[4])
    argv = ["check", str(PAPER), "--set", f"limits.velocity_min[4]={-narrower!r}"]
    argv += ["--set", f"limits.velocity_max[4]={narrower!r}"]
    assert main(argv) == EXIT_OK
    out = capsys.readouterr().out
    assert "theta4 velocity" not in out
    assert "(lower end: theta3 velocity_min = -0.5; upper end: theta3 velocity_max = 0.5)" in out
    assert "175 mm/s (theta3 velocity_max = 0.5 binds at s = 0 m" in out


def test_a_feasibility_only_sweep_row_names_theta3(paper: Problem, tied: Problem) -> None:
    from mwr_opt.sweeps import sweep

    narrower = float(tied.limits.velocity_max[4])
    rows = sweep(
        paper,
        {"limits.velocity_min[4]": [-narrower], "limits.velocity_max[4]": [narrower]},
        feasibility_only=True,
        executor="serial",
        progress=False,
    )
    assert rows.loc[0, ["binding_joint", "binding_side", "binding_s_m"]].tolist() == [
        "theta3",
        "max",
        0.0,
    ]


_SPEEDS = st.floats(1e-3, 10.0)
_LIMITS = st.floats(0.1, 10.0)


@settings(deadline=None, max_examples=200)
@given(
    pair=st.lists(st.integers(0, 5), min_size=2, max_size=2, unique=True).map(sorted),
    bound=_SPEEDS,
    relative=st.floats(-1e-12, 1e-12),
    limits=st.lists(_LIMITS, min_size=6, max_size=6),
    signs=st.lists(st.sampled_from([-1.0, 1.0]), min_size=6, max_size=6),
    slack=st.lists(st.floats(2.0, 1e3) | st.just(np.inf), min_size=6, max_size=6),
)
def test_bounds_that_tie_within_1e_12_name_the_lower_index(
    pair: list[int],
    bound: float,
    relative: float,
    limits: list[float],
    signs: list[float],
    slack: list[float],
) -> None:
    """Two joints bound the speed within 1e-12 (relative) of each other, at both ends
    (symmetric boxes); every other joint at least twice as far, or not at all (rate 0)."""
    first, second = pair
    high = np.array(limits)
    bounds = bound * np.array(slack)  # each joint's |speed bound|
    bounds[first], bounds[second] = bound, bound * (1 + relative)
    rates = np.array(signs) * high / bounds  # |rate| = limit / bound; 0 where unbounded
    profile = feasibility.speed_profile(np.zeros(1), np.zeros(1), rates[None, :], -high, high)
    assert profile.joint_upper[0] == first and profile.joint_lower[0] == first
    assert profile.upper[0] == pytest.approx(bound * (1 + min(relative, 0.0)), rel=1e-14)
    values = np.array(slack) * bound
    values[first], values[second] = bound, bound * (1 + relative)
    assert feasibility.first_minimum(values) == first
    assert feasibility.TIE >= 1e-12  # the ties drawn here are ties by the library's measure


# --------------------------------------------------------------------------- interpolation


@pytest.fixture(scope="module")
def optimal(paper: Problem) -> Solution:
    solution = plan(paper, "optimal")
    assert solution.servo is not None and not solution.servo.omitted
    return solution


def test_interpolate_returns_the_servo_samples_at_their_times(optimal: Solution) -> None:
    """The knots' TOPP-RA timing differs from Ruckig's: interpolating the knots missed the
    servo q by 2.5e-4 rad at the servo times."""
    servo = optimal.servo
    assert servo is not None
    q, qd, qdd = optimal.interpolate(servo.t)
    np.testing.assert_allclose(q, servo.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(qd, servo.qd, rtol=0, atol=1e-12)
    np.testing.assert_allclose(qdd, servo.qdd, rtol=0, atol=1e-12)


@pytest.mark.parametrize("start", [0, 25_000, -12], ids=["ramp_up", "cruise", "ramp_down"])
def test_interpolate_between_servo_samples_is_their_quintic_hermite(
    optimal: Solution, start: int
) -> None:
    servo = optimal.servo
    assert servo is not None
    rows = slice(start, start + 12 if start + 12 != 0 else None)
    t = servo.t[rows]
    rng = np.random.default_rng(7)
    times = np.sort(np.concatenate([(t[:-1] + t[1:]) / 2, rng.uniform(t[0], t[-1], 40)]))
    q, qd, qdd = optimal.interpolate(times)
    for joint in range(6):
        knots = np.column_stack(
            [servo.q[rows, joint], servo.qd[rows, joint], servo.qdd[rows, joint]]
        )
        quintic = BPoly.from_derivatives(t, knots)
        scale = max(1.0, float(np.abs(knots).max()))
        np.testing.assert_allclose(q[:, joint], quintic(times), rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(qd[:, joint], quintic(times, 1), rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(qdd[:, joint], quintic(times, 2), rtol=0, atol=1e-7 * scale)
