"""The three kinematic descriptions agree: the contract (docs/design.md), D-H table, Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import PAPER_GEOMETRY, random_configurations

from mwr_opt.kinematics import tcp_and_tool_rotation
from mwr_opt.robot import (
    contract_points,
    contract_tcp_pose,
    contract_tool_rotation,
    dh_forward_kinematics,
    dh_table,
    orientation_errors,
    robot_model,
)


def test_dh_contract_and_pinocchio_agree_on_random_configurations(geometry):
    rng = np.random.default_rng(7)
    robot = robot_model(geometry)
    worst = 0.0
    for q in random_configurations(rng, 1000):
        contract = contract_tcp_pose(geometry, q)
        dh = dh_forward_kinematics(geometry, q)
        pinocchio = robot.tcp_transform(q)
        worst = max(worst, np.abs(dh - contract).max(), np.abs(pinocchio - contract).max())
    assert worst < 1e-12


def test_the_servo_evaluations_tcp_and_rotation_are_pinocchios(geometry):
    """The fused TCP and tool rotation of the servo samples' evaluation, on many
    configurations at once, against Pinocchio's placement of the tool frame one by one."""
    rng = np.random.default_rng(11)
    q = np.array(list(random_configurations(rng, 500)))
    tcp, rotation = tcp_and_tool_rotation(geometry, q)
    robot = robot_model(geometry)
    expected = np.array([robot.tcp_transform(row) for row in q])
    assert np.abs(tcp - expected[:, :3, 3]).max() < 1e-12
    assert np.abs(rotation - expected[:, :3, :3]).max() < 1e-12
    assert tcp.shape == (500, 3) and rotation.shape == (500, 3, 3)


@pytest.mark.parametrize("scale", [1.0, 1e-3, 1e-9])
def test_orientation_errors_are_scipys_rotation_angles(scale):
    """The angle of referenceᵀ·rotation, for one reference and for one per rotation, large
    and tiny, against scipy's rotation vectors."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(5)
    reference = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    turns = rng.normal(size=(300, 3)) * scale
    rotations = reference @ Rotation.from_rotvec(turns).as_matrix()
    norm = np.linalg.norm(turns, axis=1)
    expected = np.minimum(norm % (2 * np.pi), 2 * np.pi - norm % (2 * np.pi))  # in [0, π]
    one = orientation_errors(rotations, reference)
    np.testing.assert_allclose(one, expected, rtol=1e-9, atol=1e-15)
    each = orientation_errors(rotations, np.broadcast_to(reference, rotations.shape).copy())
    np.testing.assert_allclose(each, expected, rtol=1e-9, atol=1e-15)
    laid_out = contract_tool_rotation(rng.normal(size=(300, 6)))  # element-major rotations
    angle = Rotation.from_matrix(np.swapaxes(reference, 0, 1) @ laid_out).magnitude()
    np.testing.assert_allclose(orientation_errors(laid_out, reference), angle, atol=1e-12)


def test_paper_start_tcp_matches_closed_form():
    q = np.array([0.0, 0.0, -np.pi / 3, np.pi / 3, 0.0, 0.0])
    g = PAPER_GEOMETRY
    expected = [-g.a2 * np.sin(np.pi / 3), 0.0, g.a1 + g.a2 * np.cos(np.pi / 3) + g.a3 - g.d5]
    np.testing.assert_allclose(robot_model(g).tcp_position(q), expected, atol=1e-15)
    # torch points straight down: tool z axis is -world z
    np.testing.assert_allclose(robot_model(g).tcp_transform(q)[:3, 2], [0, 0, -1], atol=1e-15)


def test_tool_z_axis_is_the_torch_axis(geometry):
    rng = np.random.default_rng(7)
    for q in random_configurations(rng, 50):
        points = contract_points(geometry, q)
        np.testing.assert_allclose(contract_tcp_pose(geometry, q)[:3, 2], points["t"], atol=1e-14)
        np.testing.assert_allclose(
            points["tcp"] - points["p4"], geometry.d5 * points["t"], atol=1e-14
        )


def test_vehicle_joint_translates_along_world_y(geometry):
    q = np.array([0.0, 0.3, -0.8, 1.1, 0.2, -0.4])
    moved = q.copy()
    moved[0] += 0.7
    robot = robot_model(geometry)
    np.testing.assert_allclose(
        robot.tcp_position(moved) - robot.tcp_position(q), [0, 0.7, 0], atol=1e-14
    )


def test_dh_table_has_one_row_per_coordinate_vehicle_prismatic(geometry):
    table = dh_table(geometry)
    assert [row.kind for row in table] == ["P", "R", "R", "R", "R", "R"]
    assert [row.joint for row in table] == ["y", "theta1", "theta2", "theta3", "theta4", "theta5"]


def test_tcp_jacobian_matches_finite_differences(geometry):
    rng = np.random.default_rng(7)
    robot = robot_model(geometry)
    step = 1e-6
    for q in random_configurations(rng, 20):
        jacobian = robot.tcp_jacobian(q)
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = step
            plus, minus = robot.tcp_pose(q + dq).copy(), robot.tcp_pose(q - dq).copy()
            linear = (plus.translation - minus.translation) / (2 * step)
            angular = pin.log3(plus.rotation @ minus.rotation.T) / (2 * step)
            np.testing.assert_allclose(jacobian[:3, i], linear, atol=1e-8)
            np.testing.assert_allclose(jacobian[3:, i], angular, atol=1e-8)


def test_full_jacobian_determinant_closed_form(geometry):
    """det J_tcp = a2·a3·sin θ3·cos θ1·sin(θ2+θ3+θ4): the three singular sets."""
    rng = np.random.default_rng(7)
    robot = robot_model(geometry)
    for q in random_configurations(rng, 200):
        t1, t2, t3, t4 = q[1:5]
        expected = geometry.a2 * geometry.a3 * np.sin(t3) * np.cos(t1) * np.sin(t2 + t3 + t4)
        assert np.isclose(np.linalg.det(robot.tcp_jacobian(q)), expected, rtol=1e-9, atol=1e-14)


def test_vertical_torch_jacobian_has_rank_five():
    q = np.array([0.0, 0.0, -np.pi / 3, np.pi / 3, 0.0, 0.0])
    assert np.linalg.matrix_rank(robot_model(PAPER_GEOMETRY).tcp_jacobian(q), tol=1e-10) == 5


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_contract_points_keeps_non_finite_rows_to_themselves():
    """sin(inf) and sums near 1e308 warned from numpy (found by the long fuzz run)."""
    q = np.array([[np.inf] * 6, [8.98e307] * 6, [0.0, 0.3, -1.0, 1.0, 0.0, 0.0]])
    points = contract_points(PAPER_GEOMETRY, q)
    assert np.all(np.isnan(points["tcp"][:2]))
    np.testing.assert_array_equal(points["tcp"][2], contract_points(PAPER_GEOMETRY, q[2])["tcp"])
    assert np.all(np.isfinite(points["tcp"][2]))
