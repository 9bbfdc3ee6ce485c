"""D-H inverse kinematics: round trips through FK, redundancy rules, and named failures."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import PAPER_GEOMETRY, regular_configurations
from hypothesis import given, settings
from hypothesis import strategies as st

from mwr_opt.ik import IKStatus, solve_ik
from mwr_opt.kinematics import arm_position_ik
from mwr_opt.ops import FLOAT_OPS, SYMBOLIC_OPS
from mwr_opt.problem import Limits
from mwr_opt.robot import robot_model

PAPER_START = np.array([0.0, 0.0, -np.pi / 3, np.pi / 3, 0.0, 0.0])


def _pose(geometry, q):
    pose = robot_model(geometry).tcp_pose(q)
    return pose.translation.copy(), pose.rotation.copy()


def test_ik_round_trips_fk_on_random_reachable_poses(geometry):
    rng = np.random.default_rng(7)
    for q in regular_configurations(rng, 500, margin=0.05):
        position, rotation = _pose(geometry, q)
        seed = q + rng.normal(scale=0.1, size=6)
        result = solve_ik(geometry, position, rotation, seed)
        assert result.status is IKStatus.SOLVED, result.message
        reached, reached_rotation = _pose(geometry, result.q)
        assert np.linalg.norm(reached - position) < 1e-10
        assert np.abs(reached_rotation - rotation).max() < 1e-10
        # a tilted torch leaves no redundancy: with the seed's elbow, q itself comes back
        if abs(np.sin(q[2] + q[3] + q[4])) > 0.05 and np.sign(seed[3]) == np.sign(q[3]):
            np.testing.assert_allclose(result.q, q, atol=1e-8)


@settings(max_examples=100, deadline=None)
@given(
    x=st.floats(-0.7, 0.7), y=st.floats(-0.5, 0.5), z=st.floats(-0.3, 0.9), roll=st.floats(-3, 3)
)
def test_ik_property_vertical_torch_keeps_theta1(x, y, z, roll):
    """With the torch vertical the paper's rule keeps θ1; any position in reach is solved."""
    rotation = robot_model(PAPER_GEOMETRY).tcp_pose(np.array([0, 0, 0, 0.5, -0.5, roll])).rotation
    result = solve_ik(PAPER_GEOMETRY, np.array([x, y, z]), rotation, PAPER_START)
    if result.status is IKStatus.SOLVED:
        assert result.q[1] == PAPER_START[1]
        assert result.position_error < 1e-10
    else:
        assert result.status in (IKStatus.OUT_OF_REACH, IKStatus.SINGULAR)
        assert result.message


def test_vertical_torch_with_fixed_vehicle_turns_theta1():
    position, rotation = _pose(PAPER_GEOMETRY, PAPER_START)
    target = position + np.array([0.0, 0.05, 0.0])
    kept_theta1 = solve_ik(PAPER_GEOMETRY, target, rotation, PAPER_START)
    assert kept_theta1.found and kept_theta1.q[0] == pytest.approx(0.05, abs=1e-12)
    kept_vehicle = solve_ik(PAPER_GEOMETRY, target, rotation, PAPER_START, y=0.0)
    assert kept_vehicle.found and kept_vehicle.q[0] == 0.0 and kept_vehicle.q[1] != 0.0
    assert np.linalg.norm(_pose(PAPER_GEOMETRY, kept_vehicle.q)[0] - target) < 1e-10


def test_out_of_reach_is_named():
    position, rotation = _pose(PAPER_GEOMETRY, PAPER_START)
    result = solve_ik(PAPER_GEOMETRY, position + np.array([-1.0, 0, 0]), rotation, PAPER_START)
    assert result.status is IKStatus.OUT_OF_REACH
    assert "the arm reaches [0.05, 0.75] m" in result.message
    assert not result.found


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("far", [[1e200, 0, 0], [1e155, 1e155, 1e155], [-1.7e308, 0, 0]])
def test_a_target_far_out_is_out_of_reach_without_a_numpy_warning(far):
    """R² in the closed form and the pose-error norm overflowed with a RuntimeWarning;
    the error is now the finite distance (math.hypot scales)."""
    _, rotation = _pose(PAPER_GEOMETRY, PAPER_START)
    result = solve_ik(PAPER_GEOMETRY, np.array(far, dtype=float), rotation, PAPER_START)
    assert result.status is IKStatus.OUT_OF_REACH and "m from J2" in result.message
    assert result.position_error == pytest.approx(math.hypot(*far), rel=1e-9)


def test_tilted_torch_with_inconsistent_vehicle_is_unreachable():
    q = np.array([0.1, 0.3, -0.6, 1.2, -0.2, 0.4])
    position, rotation = _pose(PAPER_GEOMETRY, q)
    result = solve_ik(PAPER_GEOMETRY, position, rotation, q, y=0.5)
    assert result.status is IKStatus.OUT_OF_REACH
    assert "fixes the vehicle" in result.message


def test_position_limit_is_named():
    q = np.array([0.0, 0.3, -0.6, 1.2, -0.2, 0.4])
    position, rotation = _pose(PAPER_GEOMETRY, q)
    limits = Limits(
        velocity_min=-np.ones(6),
        velocity_max=np.ones(6),
        acceleration=np.ones(6),
        jerk=np.ones(6),
        position_min=np.array([-1, -1, -1, -1, -1, -1.0]),
        position_max=np.array([1, 1, 1, 1.0, 1, 1]),
    )
    result = solve_ik(PAPER_GEOMETRY, position, rotation, q, limits=limits)
    assert result.status is IKStatus.POSITION_LIMIT
    assert result.message.startswith("theta3 = 1.2 outside its position limits [-1, 1]")


def test_solution_on_a_singular_set_is_reported():
    q = np.array([0.0, 0.2, -0.4, 0.0, 0.4, 0.0])  # stretched elbow
    position, rotation = _pose(PAPER_GEOMETRY, q)
    result = solve_ik(PAPER_GEOMETRY, position, rotation, q)
    assert result.status is IKStatus.SINGULAR
    assert "sin_theta3" in result.message


def test_symbolic_and_float_closed_forms_agree():
    import casadi as ca

    rng = np.random.default_rng(7)
    q_sym = ca.SX.sym("q", 6)
    tcp_sym = ca.SX.sym("p", 3)
    values = arm_position_ik(
        SYMBOLIC_OPS, PAPER_GEOMETRY, q_sym[1], q_sym[2] + q_sym[3] + q_sym[4], q_sym[5], tcp_sym, 1
    )
    function = ca.Function("ik", [q_sym, tcp_sym], [ca.vertcat(*values)])
    for q in regular_configurations(rng, 50):
        q[3] = abs(q[3])
        position, _ = _pose(PAPER_GEOMETRY, q)
        phi = q[2] + q[3] + q[4]
        floats = arm_position_ik(FLOAT_OPS, PAPER_GEOMETRY, q[1], phi, q[5], position, 1)
        symbolic = np.asarray(function(q, position)).ravel()
        np.testing.assert_allclose(symbolic, floats, atol=1e-12)
        # both reproduce the configuration's pose (elbow up, θ1 and φ given)
        reached, _ = _pose(PAPER_GEOMETRY, np.array(floats))
        np.testing.assert_allclose(reached, position, atol=1e-12)
