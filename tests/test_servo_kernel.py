"""The servo kernel (mwr_opt.servo_kernel): the compiled evaluation gives numpy's samples.

The kernel is compared with :func:`evaluate_numpy` (numpy and scipy) on every bundled
problem's servo motion and on hypothesis-drawn motions and sample numbers, and with an
evaluation written here from the tables (the formulas of the compact form); where it
cannot be built the plan falls back to numpy and gives the same plan. Every test with a
cache of its own clears the in-process kernel before and after.
"""

from __future__ import annotations

import os
import platform
import shutil

import numpy as np
import pytest
from conftest import REPO
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from mwr_opt import compiled, servo_kernel
from mwr_opt.problem import load_problem
from mwr_opt.servo_store import PathMotion
from mwr_opt.strategies import plan

needs_compiler = pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler")
NAMES = ("t", "arc", "path_speed", "path_acceleration", "q", "qd", "qdd")
PROBLEMS = sorted((REPO / "problems").glob("*.toml"))
ULPS = 0 if platform.machine().lower() in ("x86_64", "amd64") else 2
"""Largest difference the kernel may have from numpy, in units in the last place: none
on x86-64 (the same operations in the same order, no fused multiply-add on either side);
elsewhere scipy's build may fuse a multiply-add in its polynomial evaluation."""


@pytest.fixture
def own_cache(tmp_path, monkeypatch):
    """An empty cache directory; the in-process kernel cleared before and after."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    servo_kernel.kernel.cache_clear()
    yield tmp_path / "xdg" / "mwr-opt"
    servo_kernel.kernel.cache_clear()


def _compiled() -> servo_kernel.ServoKernel:
    kernel = servo_kernel.kernel()
    assert kernel is not None, "a C compiler is present but the servo kernel was not built"
    return kernel


def _assert_same(got, want) -> None:
    for name, a, b in zip(NAMES, got, want, strict=True):
        assert a.shape == b.shape, name
        np.testing.assert_array_max_ulp(a, b, maxulp=ULPS)


def _motion(stem: str) -> PathMotion:
    solution = plan(load_problem(REPO / "problems" / f"{stem}.toml"), "optimal")
    assert solution.servo is not None and solution.servo.compact is not None
    return solution.servo.compact.motions[0]


@needs_compiler
@pytest.mark.parametrize("stem", ["paper_line", "diagonal_seam", "long_seam_y"])
def test_the_kernel_gives_numpys_samples_of_a_plan(stem: str):
    motion = _motion(stem)
    samples = np.arange(motion.samples + 5)  # past the end too: held at rest
    _assert_same(
        _compiled().evaluate(motion, samples), servo_kernel.evaluate_numpy(motion, samples)
    )


@needs_compiler
def test_the_kernel_equals_an_evaluation_written_from_the_tables():
    """σ from the phase (constant jerk), clipped; q, q', q'' of the cubic of σ's interval;
    the chain rule: written here with numpy's polynomial evaluation, to 1e-12."""
    motion = _motion("paper_line")
    rng = np.random.default_rng(7)
    samples = rng.integers(0, motion.samples + 10, 2000)
    t, arc, speed, acceleration, q, qd, qdd = _compiled().evaluate(motion, samples)
    held = np.minimum(samples * motion.period, motion.duration)
    row = np.clip(np.searchsorted(motion.phases[:, 0], held, side="right") - 1, 0, None)
    start, jerk, p0, v0, a0 = motion.phases[row].T
    dt = held - start
    sigma = np.clip(p0 + v0 * dt + a0 * dt**2 / 2 + jerk * dt**3 / 6, *motion.knots[[0, -1]])
    sigma_dot = np.maximum(v0 + a0 * dt + jerk * dt**2 / 2, 0.0)
    sigma_ddot = a0 + jerk * dt
    cell = np.clip(np.searchsorted(motion.knots, sigma, side="right") - 1, 0, len(motion.knots) - 2)
    c = motion.coefficients[:, cell, :]  # (4, S, 6), highest power first
    s = (sigma - motion.knots[cell])[:, None]
    position = ((c[0] * s + c[1]) * s + c[2]) * s + c[3]
    first = (3 * c[0] * s + 2 * c[1]) * s + c[2]
    second = 6 * c[0] * s + 2 * c[1]
    np.testing.assert_array_equal(t, samples * motion.period)
    for got, want in (
        (arc, sigma),
        (speed, sigma_dot),
        (acceleration, sigma_ddot),
        (q, position),
        (qd, first * sigma_dot[:, None]),
        (qdd, second * sigma_dot[:, None] ** 2 + first * sigma_ddot[:, None]),
    ):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


@st.composite
def _motions(draw):
    """A random phase table (1 to 9 phases, some starting after 0) and cubic spline (2 to
    12 knots), and the samples to evaluate: any order, repeats, before and past the end."""
    phases = draw(st.integers(1, 9))
    values = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
    table = np.array(
        draw(st.lists(st.lists(values, min_size=5, max_size=5), min_size=phases, max_size=phases))
    )
    table[:, 0] = np.sort(np.abs(table[:, 0]))
    knots = np.cumsum(draw(st.lists(st.floats(1e-3, 1.0), min_size=2, max_size=12)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    spline = CubicSpline(knots, rng.uniform(-2.0, 2.0, (len(knots), 6)))
    period = draw(st.floats(1e-4, 0.05))
    duration = draw(st.floats(period, 20.0))
    motion = PathMotion.of(period, duration, table, spline)
    samples = np.array(
        draw(st.lists(st.integers(0, motion.samples + 50), min_size=1, max_size=200))
    )
    return motion, samples


@needs_compiler
@settings(max_examples=60, deadline=None)
@given(_motions())
def test_the_kernel_gives_numpys_samples_of_any_motion(drawn):
    motion, samples = drawn
    kernel = _compiled()
    _assert_same(kernel.evaluate(motion, samples), servo_kernel.evaluate_numpy(motion, samples))
    state = kernel.evaluate(motion, samples, joints=False)
    assert all(state[i].shape == (len(samples), 0) for i in (4, 5, 6))
    _assert_same(state, servo_kernel.evaluate_numpy(motion, samples, joints=False))


@needs_compiler
@settings(max_examples=40, deadline=None)
@given(_motions(), st.integers(1, 40))
def test_the_kernels_rate_extremes_are_numpys_of_every_sample(drawn, block):
    """Taken in block by block (of any size), the kernel's largest and smallest q̇, q̈ and
    step of q̈ are those of the whole arrays, written here."""
    motion, _ = drawn
    samples = np.arange(min(motion.samples, 400))
    extremes = servo_kernel.Extremes()
    kernel = _compiled()
    for start in range(0, len(samples), block):
        kernel.evaluate(motion, samples[start : start + block], extremes=extremes)
    *_, qd, qdd = servo_kernel.evaluate_numpy(motion, samples)
    steps = np.diff(qdd, axis=0)
    for row, rates in enumerate((qd, qdd, steps)):
        if len(rates):
            np.testing.assert_array_equal(extremes.high[row], rates.max(axis=0))
            np.testing.assert_array_equal(extremes.low[row], rates.min(axis=0))
        else:  # a single sample: no step yet
            assert np.all(extremes.high[row] == -np.inf) and np.all(extremes.low[row] == np.inf)
    assert extremes.taken[0] == len(samples)
    np.testing.assert_array_equal(extremes.previous, qdd[-1])
    added = servo_kernel.Extremes()  # numpy's reductions, as the fallback takes them in
    for start in range(0, len(samples), block):
        added.add(qd[start : start + block], qdd[start : start + block])
    np.testing.assert_array_equal(added.values, extremes.values)
    assert added.taken[0] == extremes.taken[0]


@needs_compiler
def test_the_kernel_refuses_extremes_it_cannot_write():
    motion = _motion("paper_line")
    frozen = servo_kernel.Extremes()
    frozen.values.setflags(write=False)
    with pytest.raises(ValueError, match="writeable"):
        _compiled().evaluate(motion, np.arange(10), extremes=frozen)
    with pytest.raises(ValueError, match=r"sample numbers \(B,\)"):
        _compiled().evaluate(motion, np.arange(10).reshape(2, 5))


def test_rate_extremes_need_the_joints():
    motion = _motion("paper_line")
    with pytest.raises(ValueError, match="need the joints"):
        servo_kernel.evaluate(motion, np.arange(3), joints=False, extremes=servo_kernel.Extremes())


@needs_compiler
def test_the_kernel_refuses_tables_it_cannot_read():
    motion = _motion("paper_line")
    kernel = _compiled()

    class Broken:
        period, duration, knots = motion.period, motion.duration, motion.knots
        phases = np.zeros((0, 5))
        stacked = motion.stacked

    with pytest.raises(ValueError, match=r"phases \(P ≥ 1, 5\)"):
        kernel.evaluate(Broken(), np.arange(3))


@needs_compiler
def test_not_a_number_propagates_as_in_numpy():
    """A phase whose finite numbers overflow (inf − inf in σ and σ̇) gives NaN samples
    where numpy's clip and maximum give them, not finite values clipped onto the path."""
    knots = np.array([0.0, 0.5, 1.0])
    spline = CubicSpline(knots, np.random.default_rng(5).uniform(-1.0, 1.0, (3, 6)))
    phases = np.array(
        [[0.0, 0.0, 0.0, 0.01, 0.0], [1.0, 1e308, 0.01, 1e308, -1e308], [5.0, 0.0, 0.0, 0.0, 0.0]]
    )
    motion = PathMotion.of(0.01, 6.0, phases, spline)
    samples = np.arange(motion.samples + 3)
    with np.errstate(all="ignore"):
        got = _compiled().evaluate(motion, samples)
        want = servo_kernel.evaluate_numpy(motion, samples)
    assert np.isnan(want[1]).any() and np.isnan(want[2]).any() and np.isfinite(want[1]).any()
    for name, a, b in zip(NAMES, got, want, strict=True):
        np.testing.assert_array_equal(a, b, err_msg=name)  # NaN where NaN, inf where inf


def test_a_path_motion_refuses_tables_it_cannot_evaluate():
    motion = _motion("paper_line")
    good = (motion.period, motion.duration, motion.phases, motion.knots, motion.coefficients)
    for index, bad, message in (
        (2, motion.phases[:, :4].copy(), "phases"),
        (3, motion.knots[::-1].copy(), "knots increase"),
        (4, np.zeros((6, len(motion.knots) - 1, 6)), "cubic"),
        (4, motion.coefficients.astype(complex), "float64"),
        (0, float("nan"), "period > 0"),
        (1, np.array([motion.duration]), "duration"),
        (
            2,
            np.where(
                np.arange(motion.phases.size).reshape(motion.phases.shape) == 7,
                np.inf,
                motion.phases,
            ),
            "finite",
        ),
    ):
        fields = list(good)
        fields[index] = bad
        with pytest.raises(ValueError, match=message):
            PathMotion(*fields)


@needs_compiler
def test_the_kernel_reads_tables_of_any_layout():
    """Phase and knot tables that are views with strides (a slice of a larger table) are
    read as numpy reads them."""
    motion = _motion("paper_line")
    wide = np.zeros((len(motion.phases), 10))
    wide[:, ::2] = motion.phases

    class Strided:
        period, duration, stacked = motion.period, motion.duration, motion.stacked
        phases = wide[:, ::2]
        knots = np.repeat(motion.knots, 2)[::2]

    assert not Strided.phases.flags.c_contiguous
    samples = np.arange(0, motion.samples, 5)
    _assert_same(
        _compiled().evaluate(Strided(), samples), servo_kernel.evaluate_numpy(motion, samples)
    )


@needs_compiler
def test_the_kernel_is_built_once_and_then_loaded(own_cache):
    first = _compiled()
    assert first.path.parent == own_cache and first.path.is_file()
    built = first.path.stat().st_mtime_ns
    servo_kernel.kernel.cache_clear()  # as a new process would
    again = _compiled()
    assert again.path == first.path and again.path.stat().st_mtime_ns == built


@needs_compiler
def test_a_damaged_cached_kernel_is_rebuilt(own_cache):
    path = _compiled().path
    servo_kernel.kernel.cache_clear()
    damaged = path.with_name(path.name + ".new")  # a new file: never into a loaded library
    damaged.write_bytes(b"not a shared library")
    os.replace(damaged, path)
    rebuilt = _compiled()
    assert rebuilt.path == path and path.read_bytes()[:4] == b"\x7fELF"


def test_without_a_compiler_the_plan_is_numpys_and_the_same(own_cache, monkeypatch):
    problem = load_problem(REPO / "problems" / "paper_line.toml")
    servo_kernel.kernel.cache_clear()
    with_kernel = plan(problem, "optimal")
    monkeypatch.setattr(compiled, "compiler", lambda: None)
    servo_kernel.kernel.cache_clear()
    assert servo_kernel.kernel() is None
    without = plan(problem, "optimal")
    for name in ("t", "q", "qd", "qdd"):
        np.testing.assert_array_max_ulp(
            getattr(without.servo, name), getattr(with_kernel.servo, name), maxulp=ULPS
        )
    for name in ("max_position_error_m", "max_orientation_error_rad", "peak_speed_m_s"):
        assert getattr(without.servo, name) == pytest.approx(
            getattr(with_kernel.servo, name), rel=1e-12
        )


@needs_compiler
def test_a_failing_compiler_leaves_numpy(own_cache, monkeypatch):
    monkeypatch.setenv("CC", shutil.which("false") or "false")
    assert servo_kernel.kernel() is None
    motion = _motion("paper_line")
    samples = np.arange(100)
    _assert_same(
        servo_kernel.evaluate(motion, samples), servo_kernel.evaluate_numpy(motion, samples)
    )
