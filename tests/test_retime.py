"""Retiming (mwr_opt/retime.py): TOPP-RA on the ramps only equals TOPP-RA on the whole grid.

The reference is written here from retime's contract: TOPP-RA (toppra, its own
solver) on every grid point of the cubic spline through (q, σ), the joints at
``SAFETY`` of their velocity and acceleration limits, σ's velocity at the weld
speed cap and its acceleration at ``TCP_ACCELERATION``, from rest to rest; then
σ̇ capped near the ends by the jerk-limited start (``_jerk_feasible_ends``, not
what is tested here), the times Δt = 2Δσ / (σ̇_i + σ̇_{i+1}), σ̈ of each segment
from Δ(σ̇²) / 2Δσ (0 at both ends), q̇ = q'σ̇ and q̈ = q''σ̇² + q'σ̈.

Measured: the split and the whole grid agree to 1.4e-16 relative (diagonal_seam;
bit for bit on the others); the tests allow :data:`TOLERANCE`.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest
import toppra
import toppra.algorithm
import toppra.constraint
from hypothesis import given, settings
from hypothesis import strategies as st

import mwr_opt.strategies.optimal as optimal
from mwr_opt import load_problem, plan
from mwr_opt.problem import Limits
from mwr_opt.retime import (
    SAFETY,
    TCP_ACCELERATION,
    Retimed,
    RetimeError,
    _jerk_feasible_ends,
    retime,
)

REPO = Path(__file__).resolve().parents[1]
SEAMS = sorted((REPO / "problems" / "seams").glob("*.toml"))
UNPLANNED = {"push_along_y"}  # no start by IK (tests/test_seams.py says why)
PROBLEMS = [
    REPO / "problems" / f"{stem}.toml"
    for stem in ("paper_line", "long_seam_y", "diagonal_seam", "vertical_seam")
] + [path for path in SEAMS if path.stem not in UNPLANNED]

TOLERANCE = 1e-12
"""Largest difference allowed, relative to the largest magnitude of the field."""

FIELDS = ("t", "path_speed", "path_acceleration", "qd", "qdd")


def _whole_grid(
    arc: np.ndarray, q: np.ndarray, limits: Limits, cap: float
) -> dict[str, np.ndarray]:
    """The Retimed fields from TOPP-RA on every grid point (the contract above)."""
    path = toppra.SplineInterpolator(arc, np.hstack([q, arc[:, None]]))
    velocity = np.vstack(
        [SAFETY * np.column_stack([limits.velocity_min, limits.velocity_max]), [-cap, cap]]
    )
    acceleration = np.vstack(
        [
            SAFETY * np.column_stack([-limits.acceleration, limits.acceleration]),
            [-TCP_ACCELERATION, TCP_ACCELERATION],
        ]
    )
    instance = toppra.algorithm.TOPPRA(
        [
            toppra.constraint.JointVelocityConstraint(velocity),
            toppra.constraint.JointAccelerationConstraint(acceleration),
        ],
        path,
        gridpoints=arc,
    )
    _, sd, _ = instance.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise RetimeError("whole-grid TOPP-RA: infeasible")
    first, second = path(arc, 1)[:, :6], path(arc, 2)[:, :6]
    sd = np.minimum(np.maximum(sd, 0.0), _jerk_feasible_ends(arc, first, limits))
    steps = np.diff(arc)
    t = np.concatenate([[0.0], np.cumsum(2.0 * steps / (sd[:-1] + sd[1:]))])
    segment = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * steps)
    sdd = np.concatenate([[0.0], segment[1:], [0.0]])
    return {
        "t": t,
        "path_speed": sd,
        "path_acceleration": sdd,
        "qd": first * sd[:, None],
        "qdd": second * sd[:, None] ** 2 + first * sdd[:, None],
    }


def _assert_equal(retimed: Retimed, reference: dict[str, np.ndarray]) -> None:
    for name in FIELDS:
        value, expected = getattr(retimed, name), reference[name]
        assert value.shape == expected.shape, name
        scale = max(float(np.max(np.abs(expected))), 1e-300)
        assert np.max(np.abs(value - expected)) <= TOLERANCE * scale, name


@cache
def _pipeline_inputs(path: Path) -> tuple[np.ndarray, np.ndarray, Limits, float]:
    """What the optimal pipeline retimes for ``path``: arc, knots, limits, weld speed."""
    captured = []

    def capture(arc, q, limits, speed_cap):
        captured.append((np.array(arc), np.array(q), limits, speed_cap))
        return retime(arc, q, limits, speed_cap)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(optimal, "retime", capture)
        plan(load_problem(path), "optimal")
    (inputs,) = captured
    return inputs


@pytest.mark.parametrize("path", PROBLEMS, ids=lambda path: path.stem)
def test_the_bundled_problems_retime_on_their_ramps_as_on_the_whole_grid(path: Path):
    arc, q, limits, cap = _pipeline_inputs(path)
    retimed = retime(arc, q, limits, cap)
    _assert_equal(retimed, _whole_grid(arc, q, limits, cap))
    # the cruise at the cap is in closed form: TOPP-RA ran on a few points at each end
    assert retimed.toppra_points <= 20 < len(arc)
    cruise = retimed.path_speed[3:-3]
    assert np.all(cruise <= cap) and np.ptp(cruise) <= 1e-15 * cap


def _line(count: int, length: float, wiggle: float) -> tuple[np.ndarray, np.ndarray]:
    """A path the vehicle drives along while θ1..θ5 sway by ``wiggle`` [rad]: arc (N,), q (N, 6)."""
    rng = np.random.default_rng(count)
    arc = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, count - 1))])
    arc *= length / arc[-1]
    q = np.zeros((count, 6))
    q[:, 0] = arc
    for joint in range(1, 6):
        q[:, joint] = wiggle * np.sin(2 * np.pi * arc / length * joint + rng.uniform(0, 2 * np.pi))
    return arc, q


def _limits(velocity: float, acceleration: float, jerk: float, low: float = 1.0) -> Limits:
    """Limits the same for every joint; the velocity box [−low·velocity, velocity]."""
    ones = np.ones(6)
    return Limits(
        velocity_min=-low * velocity * ones,
        velocity_max=velocity * ones,
        acceleration=acceleration * ones,
        jerk=jerk * ones,
        position_min=-10 * ones,
        position_max=10 * ones,
    )


@pytest.mark.parametrize("count", [40, 301, 1200])
def test_a_path_where_the_cap_binds_is_split_and_equals_the_whole_grid(count: int):
    arc, q = _line(count, 0.5, 0.05)
    limits, cap = _limits(0.5, 2.0, 20.0), 0.01
    retimed = retime(arc, q, limits, cap)
    _assert_equal(retimed, _whole_grid(arc, q, limits, cap))
    assert retimed.toppra_points < count


def test_a_cap_that_never_binds_runs_topp_ra_on_the_whole_grid():
    arc, q = _line(200, 0.5, 0.3)
    limits, cap = _limits(0.2, 2.0, 20.0), 10.0  # the joints bind everywhere
    retimed = retime(arc, q, limits, cap)
    assert retimed.toppra_points == len(arc)
    _assert_equal(retimed, _whole_grid(arc, q, limits, cap))
    assert np.all(retimed.path_speed < 0.9 * cap)


def test_a_slow_spot_in_the_middle_runs_topp_ra_on_the_whole_grid():
    """θ2 turns by 0.2 rad within ≈ 1 cm at 0.5 m: there its velocity limit binds, not the cap."""
    arc = np.linspace(0.0, 1.0, 401)
    q = np.zeros((len(arc), 6))
    q[:, 0] = arc
    q[:, 2] = 0.1 * np.tanh((arc - 0.5) / 0.005)
    limits, cap = _limits(0.4, 2.0, 20.0), 0.04
    retimed = retime(arc, q, limits, cap)
    _assert_equal(retimed, _whole_grid(arc, q, limits, cap))
    assert retimed.toppra_points == len(arc)
    assert retimed.path_speed[200] < 0.5 * cap  # the spot is slow


def test_a_path_topp_ra_cannot_parametrise_still_raises():
    arc, q = _line(100, 0.5, 0.05)
    limits = _limits(0.5, 2.0, 20.0, low=0.0)  # velocity_min = 0: a joint may not turn back
    q[:, 3] = -arc  # … but θ3 turns back along the whole path
    with pytest.raises(RetimeError, match="no feasible time parametrisation"):
        retime(arc, q, limits, 0.01)


@settings(max_examples=60, deadline=None)
@given(
    count=st.integers(10, 400),
    length=st.floats(0.02, 3.0),
    wiggle=st.floats(0.0, 0.5),
    velocity=st.floats(0.02, 2.0),
    low=st.floats(0.1, 1.0),
    acceleration=st.floats(0.05, 5.0),
    jerk=st.floats(0.5, 50.0),
    cap=st.floats(1e-4, 1.0),
)
def test_random_paths_retime_as_on_the_whole_grid(
    count, length, wiggle, velocity, low, acceleration, jerk, cap
):
    arc, q = _line(count, length, wiggle)
    limits = _limits(velocity, acceleration, jerk, low)
    try:
        reference = _whole_grid(arc, q, limits, cap)
    except RetimeError:
        with pytest.raises(RetimeError):
            retime(arc, q, limits, cap)
        return
    retimed = retime(arc, q, limits, cap)
    _assert_equal(retimed, reference)
    assert 0 < retimed.toppra_points <= count
