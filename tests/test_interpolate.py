"""The servo trajectory: Ruckig piece by piece under local path bounds (mwr_opt/interpolate.py)."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from conftest import PROBLEM_FILES, REPO
from hypothesis import given, settings
from hypothesis import strategies as st
from ruckig import InputParameter, Result, Ruckig, Trajectory

from mwr_opt import interpolate
from mwr_opt.errors import InputError
from mwr_opt.feasibility import velocity_use
from mwr_opt.interpolate import (
    ServoTrajectory,
    _phase_table,
    _reachable,
    interpolate_path,
)
from mwr_opt.problem import Limits, Problem, load_problem
from mwr_opt.retime import Retimed, retime
from mwr_opt.robot import contract_points
from mwr_opt.servo_kernel import Extremes
from mwr_opt.servo_store import evaluate_phases
from mwr_opt.strategies import plan

COMPLETE = [p.stem for p in PROBLEM_FILES if p.stem != "runs_into_limit"]
SLACK = 1 + 1e-6
"""Relative slack for finite differences of Ruckig's samples (its own numerical tolerance)."""

PERIOD = 1e-3  # [s]
SPOT_CAP = 0.04  # [m/s]: weld speed cap of the synthetic path


@cache
def _optimal(stem: str, objective: str):
    return plan(_problem(stem), "optimal", objective=objective)


@cache
def _problem(stem: str) -> Problem:
    return load_problem(REPO / "problems" / f"{stem}.toml")


@cache
def _limits() -> Limits:
    return _problem("long_seam_y").limits


@cache
def _slow_spot() -> Retimed:
    """A 1 m path that the vehicle drives along; θ2 turns by 0.2 rad within ≈ 1 cm at 0.5 m.

    There θ2's velocity limit allows ≈ 0.02 m/s, elsewhere the cap of 0.04 m/s holds.
    """
    arc = np.linspace(0.0, 1.0, 401)
    q = np.zeros((len(arc), 6))
    q[:, 0] = arc
    q[:, 2] = 0.1 * np.tanh((arc - 0.5) / 0.005)
    return retime(arc, q, _limits(), SPOT_CAP)


@cache
def _spot_servo(most_pieces: int) -> ServoTrajectory:
    return interpolate_path(_slow_spot(), _limits(), PERIOD, SPOT_CAP, most_pieces=most_pieces)


def _assert_within_limits(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, limits: Limits):
    """Every servo sample (q, qd, qdd: (S, 6)) keeps the limits by finite differences."""
    velocity = np.diff(q, axis=0) / PERIOD
    assert np.all(velocity <= limits.velocity_max * SLACK)
    assert np.all(velocity >= limits.velocity_min * SLACK)
    assert np.all(np.abs(np.diff(qd, axis=0)) / PERIOD <= limits.acceleration * SLACK)
    assert np.all(np.abs(np.diff(qdd, axis=0)) / PERIOD <= limits.jerk * SLACK)
    assert np.all(np.abs(np.diff(q, 3, axis=0)) / PERIOD**3 <= limits.jerk * (1 + 1e-3))
    assert np.all(np.abs(qd[[0, -1]]) < 1e-9)


@pytest.mark.parametrize("objective", ["track", "min_time"])
@pytest.mark.parametrize("stem", COMPLETE)
def test_servo_weld_takes_at_most_1_1_times_the_retimed_duration(stem: str, objective: str):
    """long_seam_y at min_time: 2.07× while Ruckig planned one motion under the whole
    path's tightest bounds; 1.31× in pieces while θ1's rate kinked at every NLP knot
    (its secants); 0.99× with θ1 along the PCHIP through the knots, 1.07× at the
    faster weld of the knot-rate NLP (docs/pipeline.md)."""
    solution = _optimal(stem, objective)
    assert solution.servo.duration_s <= 1.1 * solution.retimed.duration_s


def test_long_seam_min_time_servo_reaches_the_weld_speed_where_the_path_allows_it():
    """One motion under the whole path's tightest bounds cruised at 48 % of the weld speed."""
    problem, solution = _problem("long_seam_y"), _optimal("long_seam_y", "min_time")
    tcp = contract_points(problem.geometry, solution.servo.q)["tcp"]
    speed = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / PERIOD
    assert speed.max() >= 0.85 * solution.weld.speed_m_s


def test_a_slow_spot_slows_only_its_piece():
    local, single = _spot_servo(50), _spot_servo(1)
    assert len(single.piece_bounds) == 1 and len(local.piece_bounds) > 1
    assert local.duration < 0.7 * single.duration
    assert local.duration < 1.1 * _slow_spot().duration
    speed = local.path_state(local.t)[1]
    spot = np.abs(local.arc - 0.5) < 0.005
    assert speed[spot].max() < 0.6 * speed.max()
    for servo in (local, single):
        _assert_within_limits(servo.q, servo.qd, servo.qdd, _limits())


def test_slow_spot_servo_samples_lie_on_the_path_at_the_servo_period():
    servo, path = _spot_servo(50), _slow_spot().path
    np.testing.assert_allclose(np.diff(servo.t), PERIOD, rtol=1e-9)
    np.testing.assert_array_equal(servo.q, path(servo.arc)[:, :6])
    assert np.all(np.diff(servo.arc) >= 0)
    assert servo.arc[0] == 0.0 and servo.arc[-1] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("case", ["slow spot", "long_seam_y min_time"])
def test_junctions_keep_path_velocity_and_acceleration_continuous(case: str):
    servo = _spot_servo(50) if case == "slow spot" else _long_seam_servo()
    acceleration, jerk = servo.piece_bounds[:, 1].max(), servo.piece_bounds[:, 2].max()
    _, path_speed, path_acceleration, _ = servo.path_state(servo.t)
    assert len(servo.piece_t) > 3
    for when, speed in zip(servo.piece_t[1:-1], servo.piece_speed[1:-1], strict=True):
        k = int(np.searchsorted(servo.t, when))  # the first sample after the junction
        around = slice(k - 3, k + 3)
        sigma = servo.arc[around]
        assert np.abs(np.diff(sigma, 2)).max() / PERIOD**2 <= acceleration * SLACK
        assert np.abs(np.diff(sigma, 3)).max() / PERIOD**3 <= jerk * (1 + 1e-3)
        assert np.abs(np.diff(path_acceleration[around])).max() / PERIOD <= jerk * SLACK
        assert path_speed[k] == pytest.approx(speed, abs=acceleration * PERIOD)
        assert abs(path_acceleration[k]) <= jerk * PERIOD * SLACK  # zero at the junction


def _long_seam_servo() -> ServoTrajectory:
    """long_seam_y at min_time, retimed again from the solution's knots (it keeps no Retimed)."""
    problem, solution = _problem("long_seam_y"), _optimal("long_seam_y", "min_time")
    speed = solution.weld.speed_m_s
    arc = np.linalg.norm(solution.tcp_position - solution.tcp_position[0], axis=1)
    retimed = retime(arc, solution.q, problem.limits, speed)
    return interpolate_path(retimed, problem.limits, PERIOD, speed)


def _ruckig(current: tuple[float, float, float], target: tuple[float, float], bounds) -> Trajectory:
    """Ruckig from (σ, σ̇, σ̈) ``current`` to (σ, σ̇) ``target`` at rest acceleration, σ̇ ≥ 0."""
    parameters = InputParameter(1)
    parameters.current_position, parameters.current_velocity = [current[0]], [current[1]]
    parameters.current_acceleration = [current[2]]
    parameters.target_position, parameters.target_velocity = [target[0]], [target[1]]
    parameters.max_velocity, parameters.min_velocity = [bounds[0]], [0.0]
    parameters.max_acceleration, parameters.max_jerk = [bounds[1]], [bounds[2]]
    trajectory = Trajectory(1)
    assert Ruckig(1).calculate(parameters, trajectory) in (Result.Working, Result.Finished)
    return trajectory


@pytest.mark.parametrize(
    ("current", "target"),
    [
        ((0.0, 0.0, 0.0), (0.05, 0.0)),  # rest to rest
        ((0.0, 0.03, 0.0), (0.05, 0.01)),  # moving at both ends
        ((0.0, 0.03, 0.2), (0.05, 0.04)),  # accelerating at the start
        ((0.0, 0.08, 0.0), (0.05, 0.02)),  # above max_velocity: a brake pre-profile first
    ],
)
def test_numpy_evaluation_matches_ruckig_at_time(current, target):
    first = _ruckig(current, target, (0.07, 0.3, 3.0))
    second = _ruckig((target[0], target[1], 0.0), (0.08, 0.0), (0.05, 0.5, 5.0))
    piece_t = np.array([0.0, first.duration, first.duration + second.duration])
    times = np.linspace(0.0, piece_t[-1], 997)
    phases = _phase_table([first, second], piece_t)
    position, velocity, acceleration, _ = evaluate_phases(phases, times)
    in_first = times < piece_t[1]
    expected = np.array(
        [
            (first.at_time(float(t)) if early else second.at_time(float(t - piece_t[1])))
            for t, early in zip(times, in_first, strict=True)
        ]
    )[:, :, 0]
    np.testing.assert_allclose(position, expected[:, 0], atol=1e-12)
    np.testing.assert_allclose(velocity, expected[:, 1], atol=1e-12)
    np.testing.assert_allclose(acceleration, expected[:, 2], atol=1e-10)
    if current[1] > 0.07:
        assert first.profiles[0][0].brake.duration > 0


def test_a_block_inside_one_phase_gives_the_samples_of_any_other_block_bit_for_bit():
    """Times within one phase are evaluated with that phase's numbers as scalars: the same
    samples, evaluated in a block that spans several phases, are equal to the last bit."""
    first = _ruckig((0.0, 0.0, 0.0), (0.05, 0.0), (0.07, 0.3, 3.0))
    phases = _phase_table([first], np.array([0.0, first.duration]))
    assert len(phases) > 2
    middle = (phases[1, 0] + phases[2, 0]) / 2
    inside = middle + np.linspace(-1e-3, 1e-3, 101) * (phases[2, 0] - phases[1, 0])
    spanning = np.concatenate([[0.0], inside, [first.duration]])
    alone = evaluate_phases(phases, inside)
    among = evaluate_phases(phases, spanning)
    for single, mixed in zip(alone, among, strict=True):
        assert np.array_equal(single, mixed[1:-1])
        assert single.shape == inside.shape


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0.0, 0.2) | st.floats(0.0, 1e-150),
    st.floats(1e-3, 1.0),
    st.floats(0.1, 10.0),
    st.floats(1.0, 100.0),
)
def test_reachable_speed_is_a_monotone_ramp_over_the_length_that_ruckig_plans(
    speed, length, acceleration, jerk
):
    """Zero acceleration at both ends; braking over the same length allows the same speed.

    Speeds up to 0.2 m/s over pieces from 1 mm (a seam of 5 cm in 50 pieces) to 1 m.
    """
    top = _reachable(speed, length, acceleration, jerk)
    change = top - speed
    assert change > 0
    ramp = 2 * np.sqrt(change / jerk) if change <= acceleration**2 / jerk else None
    ramp = change / acceleration + acceleration / jerk if ramp is None else ramp
    assert (speed + top) / 2 * ramp == pytest.approx(length, rel=1e-6)
    bounds = (2 * top + 1, acceleration, jerk)
    _ruckig((0.0, speed, 0.0), (length, top * (1 - 1e-9)), bounds)
    _ruckig((0.0, top * (1 - 1e-9), 0.0), (length, speed), bounds)


def test_most_pieces_below_one_is_an_input_error():
    with pytest.raises(InputError, match="most_pieces"):
        interpolate_path(_slow_spot(), _limits(), PERIOD, SPOT_CAP, most_pieces=0)


def _in_blocks(qd: np.ndarray, qdd: np.ndarray, size: int):
    """q̇, q̈ (S, 6) as consecutive blocks of ``size`` rows, the way the check reads them."""
    return [(qd[k : k + size], qdd[k : k + size]) for k in range(0, len(qd), size)]


def _ratios(qd: np.ndarray, qdd: np.ndarray, limits: Limits) -> np.ndarray:
    """Each sample's largest ratio to the velocity, acceleration and jerk limits (S, 3), from
    the whole arrays at once (the jerk between two samples counts at both)."""
    between = np.max(np.abs(np.diff(qdd, axis=0)) / PERIOD / limits.jerk, axis=1)
    return np.column_stack(
        [
            np.max(velocity_use(qd, limits.velocity_min, limits.velocity_max), axis=1),
            np.max(np.abs(qdd) / limits.acceleration, axis=1),
            np.maximum(np.append(between, 0.0), np.insert(between, 0, 0.0)),
        ]
    )


def _checked(blocks, limits: Limits):
    """The limit check's maxima of q̇, q̈ blocks, taken in as the plan takes them."""
    extremes = Extremes()
    for qd, qdd in blocks:
        extremes.add(qd, qdd)
    return interpolate._checked(extremes, limits, PERIOD)


@pytest.mark.parametrize("block", [1, 7, 64, 65, 10_000])
def test_blockwise_limit_check_equals_the_whole_array_check(block):
    """The check reads the samples in blocks; the jerk pairs across block edges count, and
    its maxima (only the extremes are reduced) are exactly those of every sample's ratios."""
    rng = np.random.default_rng(7)
    count, limits = 500, _limits()
    qd = rng.normal(size=(count, 6)) * limits.velocity_max
    qdd = rng.normal(size=(count, 6)) * limits.acceleration
    expected = _ratios(qd, qdd, limits)
    blocks = _in_blocks(qd, qdd, block)
    np.testing.assert_array_equal(interpolate._excess_at(blocks, count, limits, PERIOD), expected)
    checked = _checked(blocks, limits)
    np.testing.assert_array_equal(checked.excess, expected.max(axis=0))
    np.testing.assert_array_equal(checked.qd_max_abs, np.abs(qd).max(axis=0))


@pytest.mark.parametrize("where", ["velocity", "acceleration", "jerk"])
@pytest.mark.parametrize("block", [64, 100])
def test_one_sample_past_a_limit_at_a_block_edge_is_caught(where: str, block: int):
    """Samples well inside the limits but one, at the first row of a block (the jerk: the
    step from the last row of the block before): the check finds its ratio exactly."""
    count, limits = 1000, _limits()
    qd = np.tile(0.5 * limits.velocity_max, (count, 1))
    qdd = np.tile(0.5 * limits.acceleration, (count, 1))
    k = 3 * block  # the first row of the fourth block
    if where == "velocity":
        qd[k, 3] = 1.25 * limits.velocity_max[3]
    elif where == "acceleration":
        qdd[k, 2] = -1.25 * limits.acceleration[2]
    else:  # the step q̈[k] − q̈[k−1] crosses the block edge, within the acceleration limit
        qdd[k, 4] = qdd[k - 1, 4] - 1.25 * limits.jerk[4] * PERIOD
    expected = _ratios(qd, qdd, limits)
    row = ("velocity", "acceleration", "jerk").index(where)
    assert expected[k, row] == pytest.approx(1.25) and expected.max(axis=0)[row] > 1.0
    checked = _checked(_in_blocks(qd, qdd, block), limits)
    np.testing.assert_array_equal(checked.excess, expected.max(axis=0))
    at = interpolate._excess_at(_in_blocks(qd, qdd, block), count, limits, PERIOD)
    np.testing.assert_array_equal(at, expected)
    assert k in np.flatnonzero(at[:, row] > 1.0)


def test_blockwise_sampling_equals_sampling_at_once(monkeypatch):
    """The plan checks the samples block by block; smaller blocks find the same maxima, and
    the arrays materialised afterwards are the same."""
    retimed = _slow_spot()
    whole = interpolate_path(retimed, _limits(), PERIOD, SPOT_CAP)
    monkeypatch.setattr(interpolate, "_BLOCK", 1000)  # the weld has ≈ 37,000 samples
    blocks = interpolate_path(retimed, _limits(), PERIOD, SPOT_CAP)
    assert blocks.samples > 10 * 1000
    for name in ("excess", "qd_max_abs", "peak_path_speed"):
        np.testing.assert_array_equal(getattr(blocks, name), getattr(whole, name), err_msg=name)
    for name in ("t", "arc", "q", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(blocks, name), getattr(whole, name), err_msg=name)
    np.testing.assert_array_equal(blocks.excess, _ratios(whole.qd, whole.qdd, _limits()).max(0))
    np.testing.assert_array_equal(whole.qd_max_abs, np.abs(whole.qd).max(axis=0))
    assert whole.peak_path_speed == whole.path_speed.max()
    pieces = list(blocks.blocks())
    assert len(pieces) == -(-blocks.samples // 1000)
    for name in ("t", "arc", "path_speed", "q", "qd", "qdd"):
        joined = np.concatenate([getattr(piece, name) for piece in pieces])
        np.testing.assert_array_equal(joined, getattr(whole, name), err_msg=name)
