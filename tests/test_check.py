"""``check``: the model at the start and the whole seam (issue items 11 and 15).

The numbers are checked against independent computations: the arm's reach in
closed form, the D-H IK (:func:`mwr_opt.ik.solve_ik`) at points of the seam,
and Eq. 4 at one configuration (:func:`mwr_opt.screw.speed_interval`) on those
IK solutions; the verdicts against the planner's own (``plan(..., "hybrid")``).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from conftest import PROBLEM_FILES

from mwr_opt.check import SeamBinding, SeamInterval, check_problem
from mwr_opt.cli import EXIT_INFEASIBLE, EXIT_INVALID, EXIT_OK, main
from mwr_opt.errors import ProblemError
from mwr_opt.ik import solve_ik
from mwr_opt.path import seam_path
from mwr_opt.problem import Problem, load_problem
from mwr_opt.screw import SpeedInterval, speed_interval
from mwr_opt.solution import PlanStatus
from mwr_opt.strategies import plan
from mwr_opt.strategies.common import MAX_STEPS

PROBLEMS = {path.stem: path for path in PROBLEM_FILES}
PAPER = str(PROBLEMS["paper_line"])
LIMIT = str(PROBLEMS["runs_into_limit"])

OUTWARD = {"seam.velocity": [-0.12, 0.0, 0.0], "seam.length": 0.1}
"""The paper's start, 100 mm away from the base at 0.12 m/s: inside the Eq. 4 interval at
the start (0.175 m/s), but the stretching elbow needs ever faster θ3 rates."""


def _strict_json(text: str) -> dict:
    """``text`` parsed as strict JSON: Infinity, -Infinity and NaN are errors."""

    def reject(constant: str) -> None:
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=reject)


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _ik_along(problem: Problem, s: np.ndarray) -> np.ndarray:
    """(N, 6) IK configurations at arc lengths s (N,) [m], each seeded with the one before."""
    path = seam_path(problem)
    q = problem.start_q
    found = []
    for place in s:
        result = solve_ik(problem.geometry, path.position(place), path.rotation(place), q)
        assert result.found, result.message
        q = result.q
        found.append(q)
    return np.array(found)


def _upper_bounds(problem: Problem, s: np.ndarray) -> tuple[np.ndarray, list[SpeedInterval]]:
    """Eq. 4 at the IK configurations of the seam points at s: the upper ends and intervals."""
    path, limits = seam_path(problem), problem.limits
    intervals = [
        speed_interval(
            problem.geometry, q, path.tangent(place), limits.velocity_min, limits.velocity_max
        )
        for q, place in zip(_ik_along(problem, s), s, strict=True)
    ]
    return np.array([i.upper for i in intervals]), intervals


# --------------------------------------------------------------------------- leaving the workspace


def test_a_seam_out_of_reach_is_not_feasible_and_says_where(capsys):
    """paper_line 5 m long runs out of reach where the wrist, at the start's height, is
    a2 + a3 from J2: x = sqrt((a2 + a3)² − (z_wrist − a1)²) in front of the base."""
    problem = load_problem(PAPER).with_values({"seam.length": 5.0})
    g, start = problem.geometry, seam_path(problem).position(0.0)
    wrist_height = start[2] + g.d5  # the torch points straight down
    s_out = math.sqrt((g.a2 + g.a3) ** 2 - (wrist_height - g.a1) ** 2) - start[0]

    report = check_problem(problem)
    assert report.status is PlanStatus.UNREACHABLE and not report.reachable
    assert not report.feasible and not report.speed_feasible
    assert report.speed_feasible_at_start  # the start alone looks fine
    step_arc = problem.seam.speed * problem.planner.step
    assert report.reached_m < s_out <= report.reached_m + step_arc
    assert report.fastest_speed_m_s is None and report.seam_interval is None
    assert report.status is plan(problem, "hybrid").status

    code, out, _ = _run(["check", PAPER, "--set", "seam.length=5"], capsys)
    assert code == EXIT_INFEASIBLE
    assert "leaves the workspace (unreachable): the seam point is out of the arm's reach" in out
    assert "s = 856.3 mm" in out and "verdict   NOT feasible" in out


def test_runs_into_limit_stops_where_theta4_passes_its_position_limit(capsys):
    """θ4 along the seam by the IK; its crossing of position_min by bisection."""
    problem = load_problem(LIMIT)
    bound = problem.limits.position_min[4]
    low, high = 0.0, problem.seam.length
    for _ in range(40):
        middle = 0.5 * (low + high)
        theta4 = _ik_along(problem, np.linspace(0.0, middle, 50))[-1, 4]
        low, high = (middle, high) if theta4 > bound else (low, middle)

    report = check_problem(problem)
    assert report.status is PlanStatus.POSITION_LIMIT and not report.feasible
    step_arc = problem.seam.speed * problem.planner.step
    assert report.reached_m < high <= report.reached_m + step_arc
    assert "theta4" in report.message and "position_min = -0.45" in report.message
    assert report.status is plan(problem, "hybrid").status

    code, out, _ = _run(["check", LIMIT], capsys)
    assert code == EXIT_INFEASIBLE
    assert "leaves the workspace (position limit): theta4 = " in out
    assert "s = 175 mm along the seam" in out


# --------------------------------------------------------------------------- Eq. 4 along the seam


def test_a_velocity_limit_that_binds_past_the_start_makes_check_exit_1(capsys):
    problem = load_problem(PAPER).with_values(OUTWARD)
    speed = problem.seam.speed
    s = np.linspace(0.0, problem.seam.length, 201)
    upper, intervals = _upper_bounds(problem, s)
    assert intervals[0].contains(speed) and upper.min() < speed  # fine at the start only

    report = check_problem(problem)
    assert report.reachable and report.speed_feasible_at_start
    assert not report.feasible and not report.speed_feasible
    assert report.fastest_speed_m_s == pytest.approx(upper.min(), rel=1e-6)
    violation = report.speed_violation
    assert violation is not None
    # the first reference sample past the independent crossing of the requested speed
    crossing = s[np.argmax(upper < speed)]
    step = s[1] - s[0]
    assert crossing - step <= violation.s <= crossing + speed * problem.planner.step
    assert violation.speed == pytest.approx(np.interp(violation.s, s, upper), rel=1e-4)
    assert violation.speed < speed
    there = intervals[int(np.argmin(np.abs(s - violation.s)))].binding_upper
    assert (violation.joint, violation.side) == (there.joint, there.side) == (3, "min")

    code, out, _ = _run(
        ["check", PAPER, "--set", "seam.velocity[0]=-0.12", "--set", "seam.length=0.1"],
        capsys,
    )
    assert code == EXIT_INFEASIBLE
    assert "requested speed 120 mm/s is inside the interval at the start" in out
    assert "the requested 120 mm/s leaves the Eq. 4 interval first at s = " in out
    assert "theta3 velocity_min = -0.5 allows at most" in out
    fastest = report.fastest_speed_m_s * 1e3
    assert f"fastest constant speed along the seam: {fastest:.4g} mm/s" in out


def test_the_requested_speed_below_a_lower_end_is_not_feasible():
    """θ3 must turn at 0.01 rad/s or more; at the start it turns at v / a3, so the seam
    needs v >= 0.01 · a3 = 3.5 mm/s and 1 mm/s is too slow."""
    problem = load_problem(PAPER).with_values({"limits.velocity_min[3]": 0.01})
    report = check_problem(problem)
    violation = report.speed_violation
    assert not report.feasible and violation is not None
    assert (violation.name, violation.side, violation.s) == ("theta3", "min", 0.0)
    assert violation.speed == pytest.approx(0.01 * problem.geometry.a3, rel=1e-12)
    assert "needs at least 3.5 mm/s there" in report.to_text()


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=[p.stem for p in PROBLEM_FILES])
def test_bundled_problems_check_agrees_with_plan_and_independent_eq4(path, capsys):
    problem = load_problem(path)
    report = check_problem(problem)
    assert report.feasible is plan(problem, "hybrid").complete
    code, out, _ = _run(["check", str(path), "--json"], capsys)
    data = _strict_json(out)
    assert code == (EXIT_OK if report.feasible else EXIT_INFEASIBLE)
    assert data["feasible"] is report.feasible and data["seam"]["reachable"] is report.reachable
    assert data["seam"]["status"] == report.status.value
    if not report.reachable:
        assert data["seam"]["speed_interval_m_s"] is None
        assert data["seam"]["fastest_speed_m_s"] is None
        assert data["seam"]["message"] == report.message
        return
    s = np.linspace(0.0, problem.seam.length, 41)
    upper, _ = _upper_bounds(problem, s)
    assert report.fastest_speed_m_s == pytest.approx(upper.min(), rel=1e-4)
    assert data["seam"]["fastest_speed_m_s"] == report.fastest_speed_m_s
    binding = data["seam"]["speed_interval_m_s"]["binding_upper"]
    assert binding["speed_m_s"] == report.fastest_speed_m_s
    assert 0.0 <= binding["s_m"] <= problem.seam.length * (1 + 1e-9)


def test_text_labels_the_start_and_the_seam_apart(capsys):
    code, out, _ = _run(["check", PAPER], capsys)
    assert code == EXIT_OK
    assert "Eq. 4 speed interval at the start: [-175, +175] mm/s" in out
    assert "rates at the start" in out and "the interval at the start" in out
    assert "reachable along the whole seam (50 mm)" in out
    assert "Eq. 4 speed interval along the seam: [-175, +175] mm/s" in out
    assert "verdict   feasible: 1 mm/s holds along the whole seam" in out


# --------------------------------------------------------------------------- strict JSON


def test_a_joint_that_must_move_but_must_stay_at_rest_gives_strict_json(capsys):
    """θ1 with velocity_min = 0.1 rad/s on a line that needs θ1 at rest: no speed works,
    at the start or along the seam; the empty intervals' ends are null, not ±Infinity."""
    argv = ["check", PAPER, "--json", "--set", "limits.velocity_min[1]=0.1"]
    code, out, _ = _run(argv, capsys)
    assert code == EXIT_INFEASIBLE
    data = _strict_json(out)
    start = data["speed_interval_m_s"]
    assert (start["lower"], start["upper"], start["empty"]) == (None, None, True)
    assert start["binding_lower"] == "theta1 velocity_min = 0.1"
    seam = data["seam"]["speed_interval_m_s"]
    assert (seam["lower"], seam["upper"], seam["empty"]) == (None, None, True)
    assert seam["binding_upper"]["joint"] == "theta1" and seam["binding_upper"]["speed_m_s"] is None
    assert data["seam"]["fastest_speed_m_s"] is None
    assert data["seam"]["speed_violation"]["joint"] == "theta1"
    assert data["feasible"] is False and data["speed_feasible_at_start"] is False
    text = check_problem(load_problem(PAPER).with_values({"limits.velocity_min[1]": 0.1})).to_text()
    assert "no speed is feasible there (theta1 velocity_min = 0.1 excludes zero)" in text


def test_unbounded_interval_ends_are_null():
    """An end no limit bounds (±inf, no binding) is null in the JSON, and the text says so."""
    report = check_problem(load_problem(PAPER))
    binding = SeamBinding(joint=3, side="max", limit=0.5, s=0.0, t=0.0, speed=math.inf)
    unbounded = dataclasses.replace(
        report,
        interval=SpeedInterval(-math.inf, math.inf, None, None, report.interval.rates_per_speed),
        seam_interval=SeamInterval(-math.inf, math.inf, None, None),
        speed_violation=binding,
    )
    data = unbounded.to_dict()
    json.dumps(data, allow_nan=False)
    assert data["speed_interval_m_s"] == {
        "lower": None,
        "upper": None,
        "empty": False,
        "binding_lower": None,
        "binding_upper": None,
    }
    assert data["seam"]["speed_interval_m_s"]["lower"] is None
    assert data["seam"]["speed_interval_m_s"]["binding_upper"] is None
    assert data["seam"]["fastest_speed_m_s"] is None
    assert data["seam"]["speed_violation"]["speed_m_s"] is None
    assert "unbounded (no limit binds)" in unbounded.to_text()


def test_json_of_a_seam_out_of_reach_is_strict(capsys):
    code, out, _ = _run(["check", PAPER, "--json", "--set", "seam.length=5"], capsys)
    assert code == EXIT_INFEASIBLE
    data = _strict_json(out)
    assert data["seam"]["status"] == "unreachable" and data["feasible"] is False
    assert data["seam"]["speed_interval_m_s"] is None
    assert data["seam"]["reached_m"] < 0.8564 < data["seam"]["length_m"]
    assert "s = 856.3 mm" in data["seam"]["message"]


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("expression", "key", "words"),
    [
        ("planner.step=1e-6", "planner.step", f"at most {MAX_STEPS} steps along the seam"),
        ("planner.step=1e-7", "planner.step", "from 1e-06 to 10000 [s]"),
        ("planner.max_step_angle=1e-9", "planner.max_step_angle", "from 1e-06 to 3.2 [rad]"),
    ],
)
def test_a_reference_too_long_to_trace_is_one_line_and_exit_2(expression, key, words, capsys):
    code, out, err = _run(["check", PAPER, "--set", expression], capsys)
    assert code == EXIT_INVALID and out == ""
    assert err.startswith(f"mwr-opt check: error: {PAPER}: {key} = ")
    assert words in err and err.count("\n") == 1
    with pytest.raises(ProblemError) as raised:
        problem = load_problem(PAPER)
        check_problem(problem.with_values({key: float(expression.split("=")[1])}))
    assert raised.value.key == key


def test_check_takes_one_value_per_set(capsys):
    code, out, err = _run(["check", PAPER, "--set", "seam.length=0.1:0.2:3"], capsys)
    assert code == EXIT_INVALID and out == ""
    assert err.startswith("mwr-opt check: error: ") and "check takes one value per --set" in err
    assert err.count("\n") == 1
