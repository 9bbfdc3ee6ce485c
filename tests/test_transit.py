"""Free-space moves between seams, rest to rest and time-synchronised (mwr_opt/transit.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ruckig import InputParameter, Result, Ruckig, Trajectory

from mwr_opt import interpolate, transit
from mwr_opt.errors import InputError
from mwr_opt.problem import Limits
from mwr_opt.transit import FreeMove, TransitError, free_move

PERIOD = 1e-3  # [s]
SLACK = 1 + 1e-6
"""Relative slack for the sampled limits (Ruckig's round-off; the jerk by finite differences)."""

ROUND_OFF = 1e-12
"""Absolute round-off of positions [m, rad] of a few metres or radians."""

START = np.array([0.2, 0.1, -0.4, 0.9, 0.4, -0.5])
GOAL = np.array([1.4, -0.8, -0.4, 1.6, -0.3, 0.7])  # θ2 does not move


def _limits(**changes: np.ndarray) -> Limits:
    values = {
        "velocity_min": np.array([-0.5, -1.0, -0.8, -1.2, -2.0, -2.0]),
        "velocity_max": np.array([0.5, 1.0, 0.8, 1.2, 2.0, 2.0]),
        "acceleration": np.array([1.0, 2.0, 2.0, 3.0, 4.0, 4.0]),
        "jerk": np.array([5.0, 10.0, 10.0, 20.0, 30.0, 30.0]),
        "position_min": np.array([-2.0, -3.0, -2.0, -2.5, -3.0, -3.0]),
        "position_max": np.array([2.0, 3.0, 2.0, 2.5, 3.0, 3.0]),
    }
    values.update(changes)
    return Limits(**values)


def _one_dof_duration(start: float, goal: float, joint: int, limits: Limits) -> float:
    """The joint's own time-optimal rest-to-rest duration [s], by Ruckig in 1 DoF."""
    parameters = InputParameter(1)
    parameters.current_position = [float(start)]
    parameters.target_position = [float(goal)]
    parameters.max_velocity = [float(limits.velocity_max[joint])]
    parameters.min_velocity = [float(limits.velocity_min[joint])]
    parameters.max_acceleration = [float(limits.acceleration[joint])]
    parameters.max_jerk = [float(limits.jerk[joint])]
    trajectory = Trajectory(1)
    assert Ruckig(1).calculate(parameters, trajectory) == Result.Working
    return trajectory.duration


def _assert_within_limits(move: FreeMove, limits: Limits, period: float) -> None:
    """Every sample keeps the limits; qd and qdd are the rates of q and qd (trapezoids)."""
    q, qd, qdd = move.q, move.qd, move.qdd
    np.testing.assert_allclose(np.diff(move.t), period, rtol=1e-9)
    assert np.all(q >= limits.position_min) and np.all(q <= limits.position_max)
    span = np.maximum(-limits.velocity_min, limits.velocity_max) * (SLACK - 1)
    assert np.all(qd >= limits.velocity_min - span)
    assert np.all(qd <= limits.velocity_max + span)
    assert np.all(np.abs(qdd) <= limits.acceleration * SLACK)
    assert np.all(np.abs(np.diff(qdd, axis=0)) / period <= limits.jerk * SLACK)
    # trapezoids: |error| <= p³/12·max|q⃛| for q (qd is C¹), p²/4·max|q⃛| for qd (qdd has
    # kinks); plus round-off (Ruckig's own end misses the goal by up to ~1e-14, snapped)
    third, second = limits.jerk * period**3 / 12, limits.jerk * period**2 / 4
    trapezoid = np.diff(q, axis=0) - (qd[1:] + qd[:-1]) / 2 * period
    assert np.all(np.abs(trapezoid) <= third * SLACK + ROUND_OFF)
    trapezoid = np.diff(qd, axis=0) - (qdd[1:] + qdd[:-1]) / 2 * period
    assert np.all(np.abs(trapezoid) <= second * SLACK + ROUND_OFF)


def test_the_ends_are_the_start_and_the_goal_at_rest():
    move = free_move(START, GOAL, _limits(), PERIOD)
    assert move.t[0] == 0.0
    np.testing.assert_array_equal(move.q[0], START)
    np.testing.assert_array_equal(move.q[-1], GOAL)
    for rates in (move.qd, move.qdd):
        np.testing.assert_array_equal(rates[0], 0.0)
        np.testing.assert_array_equal(rates[-1], 0.0)
    assert move.q.shape == move.qd.shape == move.qdd.shape == (len(move.t), 6)
    np.testing.assert_array_equal(move.t, np.arange(len(move.t)) * PERIOD)
    assert move.duration_s == move.t[-1]


def test_the_samples_are_ruckigs_trajectory_at_every_time():
    """The vectorised sampling against Trajectory.at_time, sample by sample."""
    limits = _limits()
    move = free_move(START, GOAL, limits, PERIOD)
    parameters = InputParameter(6)
    parameters.current_position, parameters.target_position = START.tolist(), GOAL.tolist()
    parameters.max_velocity, parameters.min_velocity = limits.velocity_max, limits.velocity_min
    parameters.max_acceleration, parameters.max_jerk = limits.acceleration, limits.jerk
    trajectory = Trajectory(6)
    assert Ruckig(6).calculate(parameters, trajectory) == Result.Working
    held = np.minimum(move.t, trajectory.duration)
    expected = np.array([trajectory.at_time(float(t))[:3] for t in held])  # (S, 3, 6)
    np.testing.assert_allclose(move.q, expected[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(move.qd, expected[:, 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(move.qdd, expected[:, 2], rtol=0, atol=1e-12)


def test_all_coordinates_start_and_arrive_together():
    limits = _limits()
    move = free_move(START, GOAL, limits, PERIOD)
    step = GOAL - START
    moving = step != 0
    assert moving.sum() == 5
    # every moving coordinate has left at the first servo step and not arrived one before the end
    assert np.all(np.sign(move.qd[1, moving]) == np.sign(step[moving]))
    assert np.all(np.abs(move.q[1, moving] - START[moving]) > 0)
    assert np.all(np.sign(move.qd[-2, moving]) == np.sign(step[moving]))
    assert np.all(np.abs(GOAL[moving] - move.q[-2, moving]) > 0)
    assert np.all(move.q[:, ~moving] == START[~moving])
    # the slowest coordinate's own time-optimal duration, within one period (the grid)
    own = [_one_dof_duration(START[i], GOAL[i], i, limits) for i in range(6)]
    slowest = max(own)
    assert slowest <= move.duration_s < slowest + PERIOD
    # a coordinate with time to spare is slowed down, not finished early
    fastest = int(np.argmin(np.where(moving, own, np.inf)))
    assert own[fastest] < 0.8 * slowest
    assert np.max(np.abs(move.qd[:, fastest])) < 0.9 * max(
        -limits.velocity_min[fastest], limits.velocity_max[fastest]
    )


def test_the_duration_matches_the_closed_form_of_the_slowest_coordinate():
    """The 1-DoF durations above, once more by the closed form of interpolate."""
    limits = _limits()
    move = free_move(START, GOAL, limits, PERIOD)
    own = []
    for i in np.flatnonzero(GOAL != START):
        step = GOAL[i] - START[i]
        speed = limits.velocity_max[i] if step > 0 else -limits.velocity_min[i]
        own.append(
            interpolate.rest_to_rest_duration(
                abs(step), speed, limits.acceleration[i], limits.jerk[i]
            )
        )
    assert max(own) - 1e-9 <= move.duration_s < max(own) + PERIOD


def test_asymmetric_velocity_limits_are_honoured_in_each_direction():
    limits = _limits(
        velocity_min=np.array([-0.1, -1.0, -0.8, -1.2, -2.0, -2.0]),
        velocity_max=np.array([0.6, 1.0, 0.8, 1.2, 2.0, 2.0]),
    )
    start, goal = np.zeros(6), np.zeros(6)
    goal[0] = 1.5
    forward = free_move(start, goal, limits, PERIOD)
    back = free_move(goal, start, limits, PERIOD)
    _assert_within_limits(forward, limits, PERIOD)
    _assert_within_limits(back, limits, PERIOD)
    assert forward.qd[:, 0].max() == pytest.approx(0.6, rel=1e-9)  # cruises at velocity_max
    assert back.qd[:, 0].min() == pytest.approx(-0.1, rel=1e-9)  # and back at velocity_min
    assert back.duration_s > 4 * forward.duration_s
    own = _one_dof_duration(1.5, 0.0, 0, limits)
    assert own <= back.duration_s < own + PERIOD


def test_a_zero_move_is_one_sample_at_rest():
    move = free_move(START, START.copy(), _limits(), PERIOD)
    assert len(move.t) == 1 and move.duration_s == 0.0
    np.testing.assert_array_equal(move.q, [START])
    np.testing.assert_array_equal(move.qd, np.zeros((1, 6)))
    np.testing.assert_array_equal(move.qdd, np.zeros((1, 6)))


def test_a_move_too_small_to_time_still_ends_at_the_goal():
    """Ends 7e-198 rad apart (hypothesis found it): Ruckig's duration is 0, and the move is
    the start and then the goal, one period later, at rest."""
    start = START.copy()
    start[5] = 0.0
    goal = start.copy()
    goal[5] = 7.440953363516051e-198
    move = free_move(start, goal, _limits(), PERIOD)
    assert len(move.t) == 2 and move.duration_s == PERIOD
    np.testing.assert_array_equal(move.q, [start, goal])
    np.testing.assert_array_equal(move.qd, np.zeros((2, 6)))


def test_angles_are_not_wrapped():
    """θ1 from −3 to +3 rad goes the long way (6 rad), as given, not 0.28 rad across ±π."""
    start, goal = np.zeros(6), np.zeros(6)
    start[1], goal[1] = -3.0, 3.0
    move = free_move(start, goal, _limits(), PERIOD)
    assert np.all(np.diff(move.q[:, 1]) >= 0)
    assert move.duration_s > 6.0 / 1.0  # 6 rad at most 1 rad/s


def test_a_start_or_goal_at_the_position_limits_stays_inside_them():
    limits = _limits()
    start, goal = limits.position_min.copy(), limits.position_max.copy()
    move = free_move(start, goal, limits, PERIOD)
    _assert_within_limits(move, limits, PERIOD)
    np.testing.assert_array_equal(move.q[-1], goal)


def _random_moves():
    """start, goal inside random position boxes, with random asymmetric limits and period."""
    positive = st.floats(0.05, 5.0)

    def build(values):
        lows, widths, starts, goals, vmin, vmax, acc, jerk, still, period = values
        low, width = np.array(lows), np.array(widths)
        start = low + width * np.array(starts)
        goal = low + width * np.array(goals)
        goal[np.array(still)] = start[np.array(still)]
        limits = Limits(
            velocity_min=-np.array(vmin),
            velocity_max=np.array(vmax),
            acceleration=np.array(acc),
            jerk=np.array(jerk),
            position_min=low,
            position_max=low + width,
        )
        return start, goal, limits, period

    six = st.lists
    return st.tuples(
        six(st.floats(-3.0, 1.0), min_size=6, max_size=6),
        six(st.floats(0.01, 2.0), min_size=6, max_size=6),
        six(st.floats(0.0, 1.0), min_size=6, max_size=6),
        six(st.floats(0.0, 1.0), min_size=6, max_size=6),
        six(positive, min_size=6, max_size=6),
        six(positive, min_size=6, max_size=6),
        six(st.floats(0.1, 20.0), min_size=6, max_size=6),
        six(st.floats(0.5, 200.0), min_size=6, max_size=6),
        six(st.booleans(), min_size=6, max_size=6),
        st.sampled_from([1e-3, 2e-3, 4e-3, 8e-3]),
    ).map(build)


@settings(max_examples=60, deadline=None)
@given(_random_moves())
def test_every_sample_keeps_the_limits(move_case):
    start, goal, limits, period = move_case
    move = free_move(start, goal, limits, period, label="random")
    _assert_within_limits(move, limits, period)
    np.testing.assert_array_equal(move.q[0], start)
    np.testing.assert_array_equal(move.q[-1], goal)
    own = max(_one_dof_duration(start[i], goal[i], i, limits) for i in range(6))
    assert own - 1e-9 <= move.duration_s < own + period


@pytest.mark.parametrize("end", ["start", "goal"])
def test_an_end_outside_the_position_limits_is_a_transit_error(end: str):
    outside = START.copy()
    outside[3] = 2.7  # theta3 limits [-2.5, 2.5]
    ends = {"start": outside, "goal": GOAL} if end == "start" else {"start": START, "goal": outside}
    expected = rf"home → seam 1: the {end} has theta3 = 2\.7 rad"
    with pytest.raises(TransitError, match=expected) as info:
        free_move(ends["start"], ends["goal"], _limits(), PERIOD, label="home → seam 1")
    message = str(info.value)
    assert "[-2.5, 2.5] rad" in message and "position_min/position_max[3]" in message


def test_a_velocity_box_without_zero_is_a_transit_error():
    limits = _limits(
        velocity_min=np.array([-0.5, -1.0, -0.8, 0.1, -2.0, -2.0]),
        velocity_max=np.array([0.5, 1.0, 0.8, 1.2, 2.0, 2.0]),
    )
    with pytest.raises(TransitError, match=r"velocity limits of theta3, \[0\.1, 1\.2\] rad/s"):
        free_move(START, GOAL, limits, PERIOD)


def test_a_zero_velocity_bound_toward_the_goal_is_a_transit_error():
    limits = _limits(velocity_min=np.array([0.0, -1.0, -0.8, -1.2, -2.0, -2.0]))
    back = START.copy()
    back[0] = -0.5
    with pytest.raises(TransitError, match=r"y must move by -0\.7 m but its velocity_min is 0"):
        free_move(START, back, limits, PERIOD)
    forward = free_move(START, GOAL, limits, PERIOD)  # +y is allowed
    _assert_within_limits(forward, limits, PERIOD)


def test_too_many_samples_is_a_transit_error(monkeypatch):
    move = free_move(START, GOAL, _limits(), PERIOD)
    count = len(move.t)
    monkeypatch.setattr(interpolate, "MAX_SERVO_SAMPLES", count)
    assert len(free_move(START, GOAL, _limits(), PERIOD).t) == count  # exactly at the bound
    with pytest.raises(TransitError, match=rf"{count + 1} samples at the servo period"):
        free_move(START, GOAL, _limits(), PERIOD * (count - 1) / count)
    with pytest.raises(TransitError, match="MAX_SERVO_SAMPLES"):
        free_move(START, GOAL, _limits(), 1e-7)


def test_a_ruckig_failure_is_a_transit_error_in_words(monkeypatch):
    class Failing:
        def __init__(self, dofs: int) -> None:
            pass

        def calculate(self, parameters, trajectory):
            return Result.ErrorSynchronizationCalculation

    monkeypatch.setattr(transit, "Ruckig", Failing)
    with pytest.raises(TransitError, match="could not be time-synchronised"):
        free_move(START, GOAL, _limits(), PERIOD, label="retract 2 → approach 3")


def test_a_passed_limit_is_a_transit_error_not_an_assertion(monkeypatch):
    """The sample check raises; here fed samples with a velocity over the limit."""
    original = transit._evaluate

    def faster(trajectory, times):
        q, qd, qdd = original(trajectory, times)
        return q, qd * 1.01, qdd

    monkeypatch.setattr(transit, "_evaluate", faster)
    monkeypatch.setattr(transit, "_spot_check", lambda *args: None)
    with pytest.raises(TransitError, match="the velocity of y is"):
        free_move(START, GOAL, _limits(), PERIOD)


@pytest.mark.parametrize(
    ("argument", "values"),
    [("start", {"start": np.zeros(5)}), ("goal", {"goal": [0, 0, 0, 0, 0, np.nan]}),
     ("period", {"period": 0.0}), ("period", {"period": float("inf")})],
)  # fmt: skip
def test_bad_arguments_are_input_errors(argument: str, values: dict):
    arguments = {"start": START, "goal": GOAL, "period": PERIOD} | values
    with pytest.raises(InputError, match=f"argument {argument}"):
        free_move(arguments["start"], arguments["goal"], _limits(), arguments["period"])
