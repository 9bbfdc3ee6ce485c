"""The ``optimal`` pipeline on short and long seams (issue 6; speed only in benchmarks/scaling.py).

The problems are ``long_seam_y`` scaled in length as in ``benchmarks/scaling.py``:
the vehicle's travel limit widened, the lateral drift held at the original
78 mm, the torch tilted (θ4 = −0.3 rad at the start).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mwr_opt.problem import Problem, load_problem, with_values
from mwr_opt.strategies import plan

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "long_seam_y.toml"
ORIGINAL_LENGTH = 1.2  # [m]


def scaled(length: float) -> Problem:
    """long_seam_y with a seam of ``length`` [m] (as the scaling benchmark builds it)."""
    base = load_problem(PROBLEM)
    lateral = float(base.seam.velocity[0]) * min(1.0, ORIGINAL_LENGTH / length)
    return with_values(
        base,
        {
            "start.q[4]": -0.3,
            "seam.velocity[0]": lateral,
            "seam.length": length,
            "limits.position_min[0]": -1.0,
            "limits.position_max[0]": max(2.0, length + 5.0),
        },
    )


@pytest.mark.parametrize("length", [0.05, 2.0])
def test_short_and_long_seams_complete_within_the_limits(length: float) -> None:
    problem = scaled(length)
    solution = plan(problem, "optimal")
    assert solution.complete, solution.message
    # the tracking has ~ L / (speed · step) steps, the servo ~ duration / period samples
    steps = problem.seam.duration / problem.planner.step
    assert abs(len(solution.t) - steps) <= 0.01 * steps + 2
    servo_t = solution.servo.t
    assert solution.servo.samples == len(servo_t)
    assert len(servo_t) >= problem.seam.duration / problem.planner.servo_period
    np.testing.assert_allclose(np.diff(servo_t), problem.planner.servo_period, rtol=1e-9)
    limits, slack = problem.limits, 1e-6
    q, qd, qdd = solution.servo.q, solution.servo.qd, solution.servo.qdd
    assert np.all(q >= limits.position_min) and np.all(q <= limits.position_max)
    assert np.all(qd <= limits.velocity_max * (1 + slack))
    assert np.all(qd >= limits.velocity_min * (1 + slack))
    assert np.all(np.abs(qdd) <= limits.acceleration * (1 + slack))
    # the vehicle carries the weld: it travels (almost) the whole seam length along y
    travel = q[-1, 0] - q[0, 0]
    assert travel == pytest.approx(problem.seam.velocity[1] / problem.seam.speed * length, rel=0.1)
    # the weld runs at the requested speed (track objective)
    assert solution.weld.speed_m_s == pytest.approx(problem.seam.speed, rel=1e-9)
