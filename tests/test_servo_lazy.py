"""Servo samples held as their exact compact form (issue 14): materialised only on demand.

The ``optimal`` plan keeps its servo samples as Ruckig's phase table and the path's
spline (mwr_opt/servo_store.py); the limit checks and the along-the-seam evaluation
read them block by block. Checked here: a plan allocates far less than the arrays
(tracemalloc) and holds none of them; the arrays, materialised on first access, equal
an evaluation written in this test from the phase table and the spline, and the
summary (qd_max_abs, peak speed, the TCP's distance from the seam) equals the same
numbers computed here from them; NPZ and JSON files are written and read without
materialising and give the same arrays back.
"""

from __future__ import annotations

import dataclasses
import json
import tracemalloc
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, contract_fk

from mwr_opt.path import seam_path
from mwr_opt.problem import Problem, load_problem
from mwr_opt.solution import ServoSamples, Solution, load_solution, servo_samples
from mwr_opt.strategies import plan

SERVO = ("t", "q", "qd", "qdd")
BYTES_PER_SAMPLE = 8 * (1 + 3 * 6)  # t, q, q̇, q̈ in float64


@cache
def _problem(stem: str) -> Problem:
    return load_problem(REPO / "problems" / f"{stem}.toml")


@cache
def _planned(stem: str) -> Solution:
    return plan(_problem(stem), "optimal")


def _servo(stem: str) -> ServoSamples:
    """A fresh copy of the plan's servo part (its arrays not yet materialised)."""
    servo = _planned(stem).servo
    assert servo is not None and servo.from_compact
    return servo.replaced()


def _evaluated(servo: ServoSamples, rows: np.ndarray) -> dict[str, np.ndarray]:
    """t, σ̇, q, q̇, q̈ of samples ``rows`` from the compact form's tables, written here:
    σ(t) from the constant-jerk phases, q(σ) from the cubic coefficients, the chain rule."""
    assert servo.compact is not None and len(servo.compact.motions) == 1
    motion = servo.compact.motions[0]
    t = rows * motion.period
    held = np.minimum(t, motion.duration)
    phases = motion.phases
    row = np.clip(np.searchsorted(phases[:, 0], held, side="right") - 1, 0, len(phases) - 1)
    dt = held - phases[row, 0]
    jerk, p0, v0, a0 = (phases[row, i] for i in range(1, 5))
    knots = motion.knots
    sigma = np.clip(p0 + v0 * dt + a0 * dt**2 / 2 + jerk * dt**3 / 6, knots[0], knots[-1])
    speed = np.maximum(v0 + a0 * dt + jerk * dt**2 / 2, 0.0)
    acceleration = a0 + jerk * dt
    cell = np.clip(np.searchsorted(knots, sigma, side="right") - 1, 0, len(knots) - 2)
    x = (sigma - knots[cell])[:, None]
    c3, c2, c1, c0 = (motion.coefficients[i][cell] for i in range(4))
    first = (3 * c3 * x + 2 * c2) * x + c1
    second = 6 * c3 * x + 2 * c2
    return {
        "t": t,
        "arc": sigma,
        "speed": speed,
        "q": ((c3 * x + c2) * x + c1) * x + c0,
        "qd": first * speed[:, None],
        "qdd": second * speed[:, None] ** 2 + first * acceleration[:, None],
    }


def test_a_plan_holds_no_servo_array():
    servo = _servo("paper_line")
    assert not servo.materialised
    assert not any(name in vars(servo) for name in SERVO)
    assert servo.samples == servo.compact.samples > 50_000
    assert servo.period == _problem("paper_line").planner.servo_period
    assert "qd_max_abs=" in repr(servo) and "qdd=" not in repr(servo)
    assert not servo.materialised  # the repr does not materialise either


def test_a_plan_allocates_far_less_than_its_servo_arrays():
    """long_seam_y (1.2 m, ≈ 150,000 servo samples, 23 MB of arrays): the plan's peak of
    traced allocations stays below half of that (the 20 m seam: benchmarks/scaling.py)."""
    problem = _problem("long_seam_y")
    plan(problem, "optimal")  # the solvers built, outside the measurement
    tracemalloc.start()
    try:
        solution = plan(problem, "optimal")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    servo = solution.servo
    assert servo is not None and not servo.materialised
    arrays = servo.samples * BYTES_PER_SAMPLE
    assert arrays > 20e6
    assert peak < 0.5 * arrays, (peak, arrays)


@pytest.mark.parametrize("stem", ["paper_line", "vertical_seam"])
def test_materialised_arrays_equal_an_independent_evaluation(stem: str):
    servo = _servo(stem)
    rows = np.arange(servo.samples)
    expected = _evaluated(servo, rows)
    assert not servo.materialised
    q = servo.q  # the first access materialises all four arrays, and keeps them
    assert servo.materialised and servo.q is q and not q.flags.writeable
    np.testing.assert_allclose(servo.t, expected["t"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(servo.q, expected["q"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(servo.qd, expected["qd"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(servo.qdd, expected["qdd"], rtol=0, atol=1e-10)


@pytest.mark.parametrize("stem", ["paper_line", "diagonal_seam"])
def test_the_summary_is_what_the_samples_do(stem: str):
    """qd_max_abs, the peak speed, the last sample, the duration and the TCP's largest
    distance from the seam, computed here from the independently evaluated samples."""
    problem, servo = _problem(stem), _servo(stem)
    expected = _evaluated(servo, np.arange(servo.samples))
    np.testing.assert_allclose(servo.qd_max_abs, np.abs(expected["qd"]).max(axis=0), atol=1e-15)
    assert servo.peak_speed_m_s == pytest.approx(expected["speed"].max(), rel=1e-12)
    np.testing.assert_allclose(servo.q_end, expected["q"][-1], rtol=0, atol=1e-12)
    assert servo.duration_s == pytest.approx(expected["t"][-1], abs=1e-12)
    tcp = contract_fk(problem.geometry, expected["q"])[0]
    distance = np.linalg.norm(tcp - seam_path(problem).position(expected["arc"]), axis=1)
    assert servo.max_position_error_m == pytest.approx(distance.max(), rel=1e-6, abs=1e-12)
    assert not servo.materialised  # the summary needed no array


@pytest.mark.parametrize("stem", ["paper_line", "diagonal_seam"])
def test_the_check_pass_sees_along_the_seam_what_a_pass_of_its_own_sees(stem: str):
    """The plan takes the along-the-seam numbers from the limit check's pass over the
    samples (its observer); a separate pass over the compact form gives the same."""
    problem, servo = _problem(stem), _servo(stem)
    assert servo.compact is not None and len(servo.compact.motions) == 1
    again = servo_samples(
        problem.geometry,
        seam_path(problem),
        servo.compact.motions[0],
        servo.qd_max_abs,
        servo.peak_speed_m_s,
    )
    assert again.max_position_error_m == servo.max_position_error_m
    assert again.max_orientation_error_rad == servo.max_orientation_error_rad
    assert servo.max_position_error_m > 0 and servo.max_orientation_error_rad >= 0


def test_blocks_give_the_arrays_without_materialising():
    servo = _servo("paper_line")
    whole = _servo("paper_line")
    rng = np.random.default_rng(7)
    size = int(rng.integers(1000, 5000))
    starts = []
    for start, block in servo.blocks(size):
        starts.append(start)
        for name, values in zip(SERVO, block, strict=True):
            np.testing.assert_array_equal(values, getattr(whole, name)[start : start + size])
    assert starts == list(range(0, servo.samples, size))
    assert not servo.materialised


def test_npz_save_and_load_keep_the_compact_form(tmp_path: Path):
    solution = _planned("paper_line")
    servo = solution.servo
    assert servo is not None
    fresh = dataclasses.replace(solution, servo=servo.replaced())
    path = fresh.save(tmp_path / "s.npz")
    assert not fresh.servo.materialised
    with np.load(path, allow_pickle=False) as archive:
        assert not any(f"servo.{name}.npy" in archive.zip.namelist() for name in SERVO)
    loaded = load_solution(path)
    assert loaded.servo is not None and not loaded.servo.materialised
    assert loaded.servo.samples == servo.samples
    for name in SERVO:
        assert np.array_equal(getattr(loaded.servo, name), getattr(servo, name)), name
    # saved again from the loaded (materialised) plan: the same compact tables
    again = load_solution(loaded.save(tmp_path / "again.npz"))
    assert again.servo is not None and not again.servo.materialised


def test_json_is_written_from_blocks_and_reads_back_the_arrays(tmp_path: Path):
    solution = _planned("vertical_seam")
    servo = solution.servo
    assert servo is not None
    fresh = dataclasses.replace(solution, servo=servo.replaced())
    path = fresh.save(tmp_path / "s.json")
    assert not fresh.servo.materialised
    data = json.loads(path.read_text())
    assert len(data["servo"]["q"]) == servo.samples
    loaded = load_solution(path)
    assert loaded.servo is not None and loaded.servo.materialised  # JSON holds the arrays
    for name in SERVO:
        assert np.array_equal(getattr(loaded.servo, name), getattr(servo, name)), name


def test_samples_held_as_a_compact_form_need_one():
    with pytest.raises(ValueError, match="compact form"):
        ServoSamples(
            t=None,  # type: ignore[arg-type]
            q=None,  # type: ignore[arg-type]
            qd=None,  # type: ignore[arg-type]
            qdd=None,  # type: ignore[arg-type]
            samples=2,
            duration_s=1.0,
            q_end=np.zeros(6),
            qd_max_abs=np.zeros(6),
        )


def test_a_weld_job_holds_its_servo_samples_as_their_compact_form():
    """two_seams: free moves and dwells as raw rows, the rest as pieces of the seams'
    motions; the plan holds no array, and the Solution's samples are servo samples."""
    solution = plan(load_problem(REPO / "problems" / "jobs" / "two_seams.toml"))
    servo = solution.servo
    assert servo is not None and servo.from_compact and not servo.materialised
    assert len(servo.compact.motions) >= 6 and len(servo.compact.raw_t) > 0
    fresh = servo.replaced()
    k = np.searchsorted(fresh.t, solution.t)  # materialises the copy only
    assert not servo.materialised
    np.testing.assert_array_equal(fresh.t[k], solution.t)
    for name in ("q", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(fresh, name)[k], getattr(solution, name))
    np.testing.assert_array_equal(fresh.qd_max_abs, np.abs(fresh.qd).max(axis=0))
    np.testing.assert_array_equal(fresh.q_end, fresh.q[-1])
    assert fresh.duration_s == fresh.t[-1] - fresh.t[0]
    assert len(fresh.phase) == len(fresh.t) == fresh.samples


def test_a_pickled_plan_keeps_the_compact_form():
    """Sweep workers send plans back pickled: the form travels, not the arrays."""
    import pickle

    solution = _planned("paper_line")
    servo = solution.servo
    assert servo is not None
    fresh = dataclasses.replace(solution, servo=servo.replaced())
    data = pickle.dumps(fresh)
    assert len(data) < 0.2 * servo.samples * BYTES_PER_SAMPLE
    back = pickle.loads(data).servo
    assert back.from_compact and not back.materialised
    for name in SERVO:
        assert np.array_equal(getattr(back, name), getattr(servo, name)), name
