"""The reduced weld NLP against the full formulation it replaced, and against the contract.

Each case takes the NLP's arguments as the optimal pipeline passes them (the hybrid
reference path as the guess, captured from a plan) and solves both formulations:
:mod:`mwr_opt.nlp_full` (knots, velocities, speed and μ all variables, the seam and
the motion as equalities) is the reference, converged to the reduced NLP's IPOPT
tolerance (at its own former 1e-9 its min_time segments on long_seam_y were 2e-5
from their converged speeds; benchmarks/nlp.py compares the two as shipped). The
weld speed and each segment's fastest speed (1 + margin)·speed agree within 1e-6
relative. (The margins themselves are compared through the fastest speeds: at
``min_time`` the binding segments' margins are the headroom's 0.1 %, where 1e-6
relative would ask 1e-9 of IPOPT's own tolerance.)

Independently of both, from the contract: the knots lie on the seam (the contract FK
in conftest), the velocities move each segment in its time, and every velocity is
inside the box the NLP plans in (limits less the headroom).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from conftest import REPO, contract_fk

from mwr_opt import nlp, nlp_full
from mwr_opt.nlp import VELOCITY_HEADROOM, NLPError, kind_of, orientation_of
from mwr_opt.problem import Problem, load_problem, with_values
from mwr_opt.solution import load_solution
from mwr_opt.strategies import optimal, plan
from mwr_opt.testing import assert_solution_close

RELATIVE = 1e-6
TOLERANCE_ANGLES = {"torch.travel_angle_tolerance": 0.03, "torch.work_angle_tolerance": 0.03}


def _problem(case: str) -> Problem:
    if case == "arc_work_angle_tolerances":
        base = load_problem(REPO / "problems" / "seams" / "arc_work_angle.toml")
        return with_values(base, TOLERANCE_ANGLES)
    if case == "woven":
        return load_problem(REPO / "problems" / "jobs" / "two_seams.toml")
    return load_problem(REPO / "problems" / f"{case}.toml")


@cache
def _arguments(case: str) -> tuple:
    """The (problem, path, speed, guess arc, guess q) of the case's weld NLP, from a plan
    (the woven seam: the job's second seam, the one with the weave)."""
    calls: list[tuple] = []
    solve = optimal.solve_weld_nlp

    def record(*arguments, **keywords):
        calls.append(arguments[:5])
        return solve(*arguments, **keywords)

    optimal.solve_weld_nlp = record
    try:
        plan(_problem(case))
    finally:
        optimal.solve_weld_nlp = solve
    woven = [c for c in calls if c[1].feature_length is not None]
    return woven[0] if case == "woven" else calls[0]


@cache
def _both(case: str, objective: str):
    arguments = _arguments(case)
    return (
        nlp_full.solve_weld_nlp(*arguments, objective, tolerance=nlp.TOLERANCE),
        nlp.solve_weld_nlp(*arguments, objective),
    )


CASES = [
    ("paper_line", "theta1"),  # a vertical torch: θ1 free
    ("long_seam_y", "theta1"),
    ("vertical_seam", "fixed"),
    ("diagonal_seam", "fixed"),
    ("arc_work_angle_tolerances", "angles"),
    ("woven", "fixed"),
]


@pytest.mark.parametrize("objective", ["track", "min_time"])
@pytest.mark.parametrize(("case", "kind"), CASES)
def test_reduced_nlp_gives_the_full_nlps_speed_and_margins(case, kind, objective):
    old, new = _both(case, objective)
    problem, path, _, guess_arc, guess_q = _arguments(case)
    arc, knots = nlp.nlp_knots(problem, path, guess_arc, guess_q)
    assert kind_of(orientation_of(problem, path, arc, knots)) == kind
    np.testing.assert_array_equal(new.arc, old.arc)
    assert new.speed == pytest.approx(old.speed, rel=RELATIVE)
    fastest_old = (1 + old.margin) * old.speed
    fastest_new = (1 + new.margin) * new.speed
    np.testing.assert_allclose(fastest_new, fastest_old, rtol=RELATIVE)
    assert new.min_margin == pytest.approx(old.min_margin, rel=RELATIVE, abs=RELATIVE)


@pytest.mark.parametrize("objective", ["track", "min_time"])
@pytest.mark.parametrize(("case", "kind"), CASES)
def test_reduced_nlp_answer_keeps_the_contract(case, kind, objective):
    """The knots on the seam (contract FK), the velocities the knots' secants times the
    speed, every velocity inside the headroom box, the start the first knot."""
    _, new = _both(case, objective)
    problem, path = _arguments(case)[:2]
    tcp, axis = contract_fk(problem.geometry, new.q)
    np.testing.assert_allclose(tcp[1:], path.position(new.arc[1:]), atol=1e-9)
    if path.orientation == "hold":  # the torch keeps the start's direction
        np.testing.assert_allclose(axis, np.broadcast_to(axis[0], axis.shape), atol=1e-9)
    np.testing.assert_array_equal(new.q[0], problem.start_q)
    secants = new.speed * np.diff(new.q, axis=0) / np.diff(new.arc)[:, None]
    np.testing.assert_allclose(new.qd, secants, rtol=1e-12, atol=1e-15)
    lo, hi = problem.limits.velocity_min, problem.limits.velocity_max
    centre, half = (lo + hi) / 2, (hi - lo) / 2 * (1 - VELOCITY_HEADROOM)
    slack = 1e-9 * half
    assert np.all(new.qd <= centre + half + slack) and np.all(new.qd >= centre - half - slack)


def test_fixed_track_too_fast_is_an_nlp_error():
    """A tilted torch's knots are fixed: a speed beyond the box is infeasible, said by name."""
    arguments = list(_arguments("diagonal_seam"))
    fastest = _both("diagonal_seam", "min_time")[1].speed
    arguments[2] = 1.5 * fastest
    with pytest.raises(NLPError) as raised:
        nlp.solve_weld_nlp(*arguments, "track")
    assert raised.value.status == "Infeasible_Problem_Detected"
    assert "closed form" in str(raised.value)
    with pytest.raises(NLPError):  # the full formulation agrees
        nlp_full.solve_weld_nlp(*arguments, "track")


def test_screened_rows_are_checked_after_the_solve(monkeypatch: pytest.MonkeyPatch):
    """With every block screened out at the start, the answer is still the full one:
    the rows violated after a solve enter the solver and it solves again."""
    monkeypatch.setattr(nlp, "SCREEN_SLACK", -1.0)  # no row counts as near its bound
    arguments = _arguments("long_seam_y")
    screened = nlp.solve_weld_nlp(*arguments, "min_time")
    _, reference = _both("long_seam_y", "min_time")
    assert screened.speed == pytest.approx(reference.speed, rel=RELATIVE)


def _fastest(result) -> np.ndarray:
    return (1 + result.margin) * result.speed


@pytest.mark.parametrize("objective", ["track", "min_time"])
def test_a_certified_start_is_ipopts_answer(monkeypatch: pytest.MonkeyPatch, objective):
    """paper_line's start (θ1 = 0 where the seam's mirror symmetry puts the optimum, the
    speed or μ the closed form's there) is certified a strict local minimum: returned
    without an iteration; IPOPT from the same start (the certificate switched off)
    returns it within 1e-9."""
    arguments = _arguments("paper_line")
    certified = nlp.solve_weld_nlp(*arguments, objective)
    assert certified.iterations == 0 and certified.status == "Solve_Succeeded"
    monkeypatch.setattr(nlp, "_certified_start", lambda built, inputs: False)
    solved = nlp.solve_weld_nlp(*arguments, objective)
    assert solved.iterations > 0
    assert certified.speed == pytest.approx(solved.speed, rel=1e-9)
    np.testing.assert_allclose(_fastest(certified), _fastest(solved), rtol=1e-9)
    np.testing.assert_allclose(certified.q, solved.q, rtol=0, atol=1e-9)


def test_a_certified_start_is_ipopts_answer_at_other_limits(monkeypatch: pytest.MonkeyPatch):
    """paper_line with its velocity limits scaled (0.3–3×, each joint ±10 %) and other
    requested speeds, at 16 seeded draws: wherever the start is certified, IPOPT from
    the same start returns it (1e-9); at least half are (the others: the acceleration
    rows bind and θ1 = 0 is a saddle, test_a_saddle_of_paper_line_is_not_certified)."""
    problem, path, speed, guess_arc, guess_q = _arguments("paper_line")
    rng = np.random.default_rng(7)
    certified_count = 0
    for draw in range(16):
        factors = rng.uniform(0.3, 3.0) * rng.uniform(0.9, 1.1, 6)
        requested = speed * rng.uniform(0.5, 20.0)
        limits = (problem.limits.velocity_max * factors).tolist()
        arguments = (
            with_values(problem, {"limits.velocity": limits}),
            path,
            requested,
            guess_arc,
            guess_q,
            ("track", "min_time")[draw % 2],
        )
        certified = nlp.solve_weld_nlp(*arguments)
        if certified.iterations > 0:
            continue
        certified_count += 1
        with monkeypatch.context() as patch:
            patch.setattr(nlp, "_certified_start", lambda built, inputs: False)
            solved = nlp.solve_weld_nlp(*arguments)
        assert solved.iterations > 0
        assert certified.speed == pytest.approx(solved.speed, rel=1e-9)
        np.testing.assert_allclose(_fastest(certified), _fastest(solved), rtol=1e-9)
        np.testing.assert_allclose(certified.q, solved.q, rtol=0, atol=1e-9)
    assert certified_count >= 8


def test_a_saddle_of_paper_line_is_not_certified():
    """With the vehicle's velocity limit 1.34× and the joints' 0.3× (track, 0.5 mm/s), θ1 = 0
    is a saddle: the certificate refuses it, and IPOPT, whose symmetric start keeps θ1's
    gradient at exactly 0, returns it; from a guess with θ1 moved off 0 IPOPT finds a
    larger minimum speed margin (so θ1 = 0 is not a minimum)."""
    problem, path, speed, guess_arc, guess_q = _arguments("paper_line")
    limits = (problem.limits.velocity_max * np.array([1.3364, 0.3, 0.3, 0.3, 0.3, 0.3])).tolist()
    problem = with_values(problem, {"limits.velocity": limits})
    symmetric = nlp.solve_weld_nlp(problem, path, 0.5 * speed, guess_arc, guess_q, "track")
    assert symmetric.iterations > 0 and np.all(symmetric.q[:, 1] == 0)
    moved = guess_q.copy()
    moved[1:, 1] += 0.01
    broken = nlp.solve_weld_nlp(problem, path, 0.5 * speed, guess_arc, moved, "track")
    assert broken.min_margin > symmetric.min_margin * (1 + 1e-4)


@pytest.mark.parametrize("objective", ["track", "min_time"])
def test_a_start_off_the_optimum_is_not_certified(objective):
    """paper_line with the guess's θ1 moved off 0 (all knots but the start): no certificate,
    IPOPT iterates from there to the certified answer (1e-6 relative, 1e-6 rad)."""
    problem, path, speed, guess_arc, guess_q = _arguments("paper_line")
    moved = guess_q.copy()
    moved[1:, 1] += 0.05 * np.sin(np.linspace(0, np.pi, len(moved) - 1))
    off = nlp.solve_weld_nlp(problem, path, speed, guess_arc, moved, objective)
    certified = nlp.solve_weld_nlp(problem, path, speed, guess_arc, guess_q, objective)
    assert off.iterations > 0 and certified.iterations == 0
    assert off.speed == pytest.approx(certified.speed, rel=RELATIVE)
    np.testing.assert_allclose(_fastest(off), _fastest(certified), rtol=RELATIVE)
    np.testing.assert_allclose(off.q, certified.q, rtol=0, atol=1e-6)


def test_a_start_ipopt_needs_to_move_is_not_certified():
    """long_seam_y's guess θ1 is not its optimum: IPOPT iterates (the answer against the
    full formulation is test_reduced_nlp_gives_the_full_nlps_speed_and_margins)."""
    for objective in ("track", "min_time"):
        assert _both("long_seam_y", objective)[1].iterations > 0


GOLDEN = REPO / "tests" / "golden"


@pytest.mark.parametrize(
    "name", ["diagonal_seam", "long_seam_y", "paper_line", "runs_into_limit", "vertical_seam"]
)
def test_regenerated_goldens_are_within_the_tolerance_of_the_full_nlps(name):
    """tests/golden/full_nlp/ keeps the goldens as the full NLP planned them; the goldens
    regenerated with the reduced NLP are within 1e-6 rad of them at every sample (the
    comparison's own tolerances, tighter, too) and weld at the same speed (1e-6 relative),
    the NLP segments' fastest speeds within 1e-6 relative."""
    new = load_solution(GOLDEN / f"{name}.npz")
    old = load_solution(GOLDEN / "full_nlp" / f"{name}.npz")
    assert_solution_close(new, old, check_metadata=False)
    assert new.q.shape == old.q.shape
    np.testing.assert_allclose(new.q, old.q, rtol=0, atol=1e-6)
    assert (new.weld is None) == (old.weld is None)
    if new.weld is not None:
        assert new.weld.speed_m_s == pytest.approx(old.weld.speed_m_s, rel=RELATIVE)
    if new.nlp is not None:
        np.testing.assert_allclose(
            (1 + new.nlp.margin) * new.nlp.speed_m_s,
            (1 + old.nlp.margin) * old.nlp.speed_m_s,
            rtol=RELATIVE,
        )
