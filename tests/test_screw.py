"""The CasADi screw model against Pinocchio, the closed-form rates and Eq. 4 against an LP."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER_GEOMETRY, lp_speed_range, random_configurations, regular_configurations
from hypothesis import given, settings
from hypothesis import strategies as st

from mwr_opt.errors import SingularityError
from mwr_opt.robot import robot_model
from mwr_opt.screw import (
    end_twist_function,
    joint_screws,
    linear_rates,
    speed_interval,
)

PAPER_START = np.array([0.0, 0.0, -np.pi / 3, np.pi / 3, 0.0, 0.0])


def _as_screw_order(pinocchio_columns: np.ndarray) -> np.ndarray:
    """Pinocchio's rows are (v_O; ω); screws are (ω; v_O)."""
    return np.vstack([pinocchio_columns[3:], pinocchio_columns[:3]])


def test_joint_screws_equal_pinocchio_world_jacobian_columns(geometry):
    rng = np.random.default_rng(7)
    robot = robot_model(geometry)
    worst = 0.0
    for q in random_configurations(rng, 1000):
        expected = _as_screw_order(robot.joint_jacobian_world(q))
        worst = max(worst, np.abs(joint_screws(geometry, q) - expected).max())
    assert worst < 1e-12


def test_end_twist_is_jacobian_times_rates(geometry):
    rng = np.random.default_rng(7)
    robot = robot_model(geometry)
    twist = end_twist_function(geometry)
    for q in random_configurations(rng, 100):
        qdot = rng.normal(size=6)
        expected = _as_screw_order(robot.joint_jacobian_world(q) @ qdot[:, None]).ravel()
        np.testing.assert_allclose(np.asarray(twist(q, qdot)).ravel(), expected, atol=1e-12)


def test_vehicle_screw_is_pure_translation_along_y(geometry):
    screws = joint_screws(geometry, np.array([0.4, 0.1, 0.2, 0.3, 0.4, 0.5]))
    np.testing.assert_array_equal(screws[:, 0], [0, 0, 0, 0, 1, 0])


def test_linear_rates_reproduce_requested_velocity(geometry):
    rng = np.random.default_rng(7)
    robot = robot_model(geometry)
    for q in regular_configurations(rng, 1000):
        velocity = rng.normal(size=3) * 0.01
        qdot = linear_rates(geometry, q, velocity)
        twist = robot.tcp_jacobian(q) @ qdot
        scale = max(1.0, float(np.abs(qdot).max()))
        np.testing.assert_allclose(twist[:3], velocity, atol=1e-12 * scale)
        np.testing.assert_allclose(twist[3:], 0.0, atol=1e-12 * scale)
        assert qdot[1] == 0.0 and qdot[5] == 0.0
        assert abs(qdot[2] + qdot[3] + qdot[4]) < 1e-15 * scale


def test_linear_rates_at_the_paper_start():
    qdot = linear_rates(PAPER_GEOMETRY, PAPER_START, [0.001, 0.0, 0.0])
    np.testing.assert_allclose(qdot, [0, 0, 0, 0.001 / 0.35, -0.001 / 0.35, 0], atol=1e-18)
    assert abs(qdot[3] - 2.857142857142857e-3) < 1e-15


def test_vehicle_rate_is_vy_minus_vx_tan_theta1(geometry):
    q = np.array([0.0, 0.3, -0.9, 1.2, -0.3, 0.1])
    qdot = linear_rates(geometry, q, [0.004, 0.008, 0.0])
    assert qdot[0] == pytest.approx(0.008 - 0.004 * np.tan(0.3), abs=1e-16)


@settings(max_examples=200, deadline=None)
@given(
    theta=st.lists(st.floats(-3.0, 3.0), min_size=5, max_size=5),
    y=st.floats(-3.0, 3.0),
    velocity=st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3),
)
def test_linear_rates_property(theta, y, velocity):
    q = np.array([y, *theta])
    distance = min(abs(np.cos(q[1])), abs(np.sin(q[3])))
    if distance < 1e-6:
        with pytest.raises(SingularityError):
            linear_rates(PAPER_GEOMETRY, q, velocity)
        return
    qdot = linear_rates(PAPER_GEOMETRY, q, velocity)
    twist = robot_model(PAPER_GEOMETRY).tcp_jacobian(q) @ qdot
    scale = max(1.0, float(np.abs(qdot).max()))
    np.testing.assert_allclose(twist, [*velocity, 0, 0, 0], atol=1e-12 * scale)


# --------------------------------------------------------------------------- singularities


@pytest.mark.parametrize(
    ("q", "kind"),
    [
        ([0.0, np.pi / 2, -0.5, 1.0, -0.5, 0.0], "cos_theta1"),
        ([0.0, -np.pi / 2, -0.5, 1.0, -0.5, 0.0], "cos_theta1"),
        ([0.0, 0.2, -0.5, 0.0, 0.5, 0.0], "sin_theta3"),
        ([0.0, 0.2, -0.5, np.pi, 0.5, 0.0], "sin_theta3"),
        ([0.0, 0.2, -0.5, 1e-9, 0.5, 0.0], "sin_theta3"),
        ([0.0, float("nan"), -0.5, 1.0, 0.5, 0.0], "cos_theta1"),
    ],
)
def test_singular_configurations_raise_named_error(q, kind):
    with pytest.raises(SingularityError) as raised:
        linear_rates(PAPER_GEOMETRY, q, [0.001, 0.0, 0.0])
    assert raised.value.kind == kind
    assert "singular configuration" in str(raised.value)
    with pytest.raises(SingularityError):
        speed_interval(PAPER_GEOMETRY, q, [1, 0, 0], -np.ones(6), np.ones(6))


@pytest.mark.parametrize("distance", [1e-5, 1e-4, 1e-3, 1e-2])
def test_near_singular_rates_are_finite_and_exact(distance):
    robot = robot_model(PAPER_GEOMETRY)
    for q in (
        np.array([0.0, np.pi / 2 - distance, -0.5, 1.0, -0.5, 0.0]),
        np.array([0.0, 0.2, -0.5, distance, 0.5, 0.0]),
    ):
        velocity = np.array([0.001, 0.0005, -0.0003])
        qdot = linear_rates(PAPER_GEOMETRY, q, velocity)
        assert np.all(np.isfinite(qdot))
        # rates grow like 1/distance as the singular set is approached
        assert np.abs(qdot).max() > 1e-4 / distance * 0.1
        twist = robot.tcp_jacobian(q) @ qdot
        np.testing.assert_allclose(twist, [*velocity, 0, 0, 0], atol=1e-13 * np.abs(qdot).max())


# --------------------------------------------------------------------------- Eq. 4 vs LP


def test_speed_interval_matches_independent_lp(geometry):
    rng = np.random.default_rng(7)
    robot = robot_model(geometry)
    configurations = regular_configurations(rng, 400, margin=0.1)
    infeasible = 0
    for k, q in enumerate(configurations):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        lower = -rng.uniform(0.01, 1.0, 6)
        upper = rng.uniform(0.01, 1.0, 6)
        if k % 3 == 0:  # one joint that must move in one sense only (zero excluded)
            joint = rng.integers(0, 6)
            lower[joint] = rng.uniform(1e-3, 0.1)
            upper[joint] = lower[joint] + rng.uniform(0.01, 1.0)
        interval = speed_interval(geometry, q, direction, lower, upper)
        expected = lp_speed_range(robot.tcp_jacobian(q), direction, lower, upper)
        if expected is None:
            infeasible += 1
            assert not interval.feasible
            continue
        assert interval.feasible
        assert interval.lower == pytest.approx(expected[0], rel=1e-7, abs=1e-10)
        assert interval.upper == pytest.approx(expected[1], rel=1e-7, abs=1e-10)
        # the binding limits are active at the ends
        ends = ((interval.lower, interval.binding_lower), (interval.upper, interval.binding_upper))
        for speed, binding in ends:
            rate = speed * interval.rates_per_speed[binding.joint]
            assert rate == pytest.approx(binding.limit, rel=1e-9)
    assert 10 < infeasible < len(configurations) // 2


def test_speed_interval_at_paper_start_names_theta3_and_theta4():
    velocity = 0.5 * np.ones(6)
    velocity[0] = 0.05
    interval = speed_interval(PAPER_GEOMETRY, PAPER_START, [1, 0, 0], -velocity, velocity)
    # ω3 = s/a3 and ω4 = -s/a3: both reach 0.5 rad/s at s = 0.5·a3
    assert interval.upper == pytest.approx(0.5 * 0.35, rel=1e-12)
    assert interval.lower == pytest.approx(-0.5 * 0.35, rel=1e-12)
    assert interval.binding_upper.name in ("theta3", "theta4")
    assert interval.contains(0.001)
    assert not interval.contains(0.2)


def test_speed_interval_empty_when_a_fixed_joint_must_move():
    lower = -np.ones(6)
    upper = np.ones(6)
    lower[1] = 0.01  # θ1 must turn forwards, but linear motion keeps ω1 = 0
    upper[1] = 0.02
    interval = speed_interval(PAPER_GEOMETRY, PAPER_START, [1, 0, 0], lower, upper)
    assert not interval.feasible
    assert interval.binding_lower.name == "theta1"
    assert interval.binding_lower.side == "min"
