"""Numerical evidence for docs/model.md: the paper's printed formulas vs the contract.

Each paper formula is transcribed as printed (base at the world origin, y = 0)
and compared with Pinocchio, which is built from the contract independently of
the screw model. Run ``python tests/test_paper_departures.py`` for the table.
"""

from __future__ import annotations

import numpy as np
from conftest import PAPER_GEOMETRY, regular_configurations

from mwr_opt.robot import robot_model
from mwr_opt.screw import joint_screws, linear_rates

G = PAPER_GEOMETRY


def paper_screws(q: np.ndarray) -> np.ndarray:
    """The paper's S_wl, S_1..S_5 as printed in Sect. 3.1, columns (s; moment)."""
    a1, a2, a3 = G.a1, G.a2, G.a3
    _, t1, t2, t3, _, _ = q
    s1, c1, s2, c2, s3 = np.sin(t1), np.cos(t1), np.sin(t2), np.cos(t2), np.sin(t3)
    s23, c23 = np.sin(t2 + t3), np.cos(t2 + t3)
    columns = [
        [0, 0, 0, 0, 1, 0],
        [0, 0, 1, 0, 0, 0],
        [-s1, c1, 0, 0, 0, a1],
        [-s1, c1, 0, a2 * c1 * s2, a2 * s1 * s2, a1 + a2 * c2],
        [
            -s1,
            c1,
            0,
            c1 * (a3 * s2 * s3 + a2 * s2),
            s1 * (a3 * s2 * s3 + a2 * s2),
            a1 + a3 * c2 * s3 + a2 * c2,
        ],
        [
            -s23 * c1,
            -s23 * s1,
            -c23,
            -s1 * (a1 * c23 + a2 * np.cos(t3)),
            c1 * (a1 * c23 + a2 * np.cos(t3)),
            0,
        ],
    ]
    return np.array(columns, dtype=float).T


def paper_linear_rates(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The paper's closed-form solution of Eq. 3, with ω5 = 0 so that ω4 = ω45."""
    a2, a3 = G.a2, G.a3
    _, t1, t2, t3, _, _ = q
    vx, vy, vz = v
    c1, s2, c2, s3 = np.cos(t1), np.sin(t2), np.cos(t2), np.sin(t3)
    s23, c23 = np.sin(t2 + t3), np.cos(t2 + t3)
    omega3 = -(vx * a3 * c23 + vx * a2 * c2 - vz * c1 * (a3 * s23 + a2 * s2)) / (a2 * a3 * c1 * s3)
    omega45 = (vx * c2 - vz * c1 * s2) / (a3 * c1 * s3)
    return np.array([vy - vx * np.tan(t1), 0.0, -omega3 - omega45, omega3, omega45, 0.0])


def _configurations(count: int = 200) -> np.ndarray:
    q = regular_configurations(np.random.default_rng(7), count, margin=0.1)
    q[:, 0] = 0.0  # the paper's formulas assume the vehicle at y = 0
    return q


def screw_deviations() -> dict[str, tuple[float, float]]:
    """Worst |paper − Pinocchio| and |ours − Pinocchio| per screw over random q."""
    robot = robot_model(G)
    names = ["S_wl", "S_1", "S_2", "S_3", "S_4", "S_5"]
    paper = {name: 0.0 for name in names}
    ours = {name: 0.0 for name in names}
    for q in _configurations():
        jacobian = robot.joint_jacobian_world(q)
        reference = np.vstack([jacobian[3:], jacobian[:3]])
        for i, name in enumerate(names):
            paper[name] = max(paper[name], np.abs(paper_screws(q)[:, i] - reference[:, i]).max())
            ours[name] = max(ours[name], np.abs(joint_screws(G, q)[:, i] - reference[:, i]).max())
    return {name: (paper[name], ours[name]) for name in names}


def rate_residuals() -> tuple[float, float]:
    """Worst relative |J·qdot − (v, 0)| / |v| for the paper's and our Eq. 3 solutions."""
    robot = robot_model(G)
    rng = np.random.default_rng(11)
    worst_paper = worst_ours = 0.0
    for q in _configurations():
        v = rng.normal(size=3) * 1e-3
        target = np.r_[v, 0, 0, 0]
        jacobian = robot.tcp_jacobian(q)
        scale = np.linalg.norm(v)
        worst_paper = max(
            worst_paper, np.abs(jacobian @ paper_linear_rates(q, v) - target).max() / scale
        )
        worst_ours = max(
            worst_ours, np.abs(jacobian @ linear_rates(G, q, v) - target).max() / scale
        )
    return worst_paper, worst_ours


def test_paper_screws_s1_and_s_wl_hold_at_y0_the_others_do_not():
    deviations = screw_deviations()
    assert deviations["S_wl"][0] == 0.0
    assert deviations["S_1"][0] < 1e-15
    for name in ("S_2", "S_3", "S_4", "S_5"):
        assert deviations[name][0] > 0.1, name
    assert all(ours < 1e-12 for _, ours in deviations.values())


def test_paper_eq3_solution_misses_the_velocity_ours_hits_it():
    worst_paper, worst_ours = rate_residuals()
    assert worst_paper > 0.5
    assert worst_ours < 1e-9


def test_paper_s1_omits_the_vehicle_position():
    q = np.array([0.8, 0.3, -0.5, 1.0, -0.5, 0.0])
    jacobian = robot_model(G).joint_jacobian_world(q)
    # S_1 = (e_z; b × e_z) with b = (0, y, 0): moment (y, 0, 0), not 0
    np.testing.assert_allclose(jacobian[:3, 1], [0.8, 0.0, 0.0], atol=1e-15)


if __name__ == "__main__":
    print(f"{'screw':<6} {'paper vs Pinocchio':>20} {'ours vs Pinocchio':>20}")
    for name, (paper, ours) in screw_deviations().items():
        print(f"{name:<6} {paper:>20.3e} {ours:>20.3e}")
    paper, ours = rate_residuals()
    print(f"Eq. 3 relative residual |J qdot - (v,0)|/|v|: paper {paper:.3e}, ours {ours:.3e}")
