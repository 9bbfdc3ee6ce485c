"""The compiled step loop (mwr_opt.compiled): keyed cache, rebuilds, fallbacks, same results.

Every test runs with its own empty cache directory (``XDG_CACHE_HOME``) and clears the
in-process caches of compiled loops and step runners before and after.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from mwr_opt import compiled
from mwr_opt.problem import load_problem, with_values
from mwr_opt.strategies import plan, stepping

PAPER = REPO / "problems" / "paper_line.toml"
SEAM = REPO / "problems" / "seams" / "arc_work_angle.toml"
PEER = {"planner.step": 0.01, "planner.error_threshold": 1e-9}

needs_compiler = pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler")


def _clear() -> None:
    compiled.compiled_loop.cache_clear()
    stepping._runner.cache_clear()


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    """A fresh, empty cache directory for the test; the in-process caches cleared."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    _clear()
    yield tmp_path / "xdg" / "mwr-opt"
    _clear()


def _libraries(directory):
    return sorted(directory.glob("*.so")) if directory.is_dir() else []


def _step(geometry, orientation="hold"):
    return stepping.step_function(geometry, orientation)


def _mapaccum_reference(function, x0, inputs):
    """The n steps by CasADi's own evaluation (mapaccum), rows per step."""
    n = len(inputs[0])
    states, info = function.mapaccum("reference", n)(x0, *(u.T for u in inputs))
    return np.asarray(states).T, np.asarray(info).T


def _random_inputs(function, n, rng):
    widths = [function.nnz_in(i) for i in range(1, function.n_in())]
    x0 = np.concatenate([rng.uniform(-1.0, 1.0, 6), [0.0]])
    return x0, [np.ascontiguousarray(rng.uniform(-1.0, 1.0, (n, w))) for w in widths]


def _run(loop, function, x0, inputs):
    n = len(inputs[0])
    states = np.zeros((n, function.nnz_out(0)))
    info = np.zeros((n, function.nnz_out(1)))
    loop.run(n, x0, inputs, states, info)
    return states, info


def test_cache_directory_follows_xdg_cache_home(cache):
    assert compiled.cache_directory() == cache


@needs_compiler
@pytest.mark.parametrize("orientation", ["hold", "seam"])
def test_compiled_loop_matches_casadi_at_random_inputs(orientation, cache):
    rng = np.random.default_rng(7)
    function = _step(load_problem(PAPER).geometry, orientation)
    loop = compiled.compiled_loop(function)
    assert loop is not None and loop.path.parent == cache
    x0, inputs = _random_inputs(function, 50, rng)
    states, info = _run(loop, function, x0, inputs)
    want_states, want_info = _mapaccum_reference(function, x0, inputs)
    np.testing.assert_allclose(states, want_states, rtol=1e-12, atol=1e-12, equal_nan=True)
    np.testing.assert_allclose(info, want_info, rtol=1e-12, atol=1e-12, equal_nan=True)


@needs_compiler
def test_another_geometry_gets_its_own_library(cache):
    rng = np.random.default_rng(11)
    geometry = load_problem(PAPER).geometry
    longer = dataclasses.replace(geometry, a2=geometry.a2 + 0.01)
    first = compiled.compiled_loop(_step(geometry))
    second = compiled.compiled_loop(_step(longer))
    other_orientation = compiled.compiled_loop(_step(geometry, "seam"))
    assert first is not None and second is not None and other_orientation is not None
    assert len({first.path, second.path, other_orientation.path}) == 3
    assert len(_libraries(cache)) == 3
    # each library computes its own geometry: the arm's reach differs
    function = _step(longer)
    x0, inputs = _random_inputs(function, 5, rng)
    mine, _ = _run(second, function, x0, inputs)
    theirs, _ = _run(first, function, x0, inputs)
    want, _ = _mapaccum_reference(function, x0, inputs)
    np.testing.assert_allclose(mine, want, rtol=1e-12, atol=1e-12)
    assert not np.allclose(theirs, want, rtol=1e-9, atol=1e-9)


@needs_compiler
def test_a_second_process_reuses_the_library(cache):
    function = _step(load_problem(PAPER).geometry)
    first = compiled.compiled_loop(function)
    assert first is not None
    stamp = first.path.stat().st_mtime_ns
    compiled.compiled_loop.cache_clear()  # as a new process would
    again = compiled.compiled_loop(function)
    assert again is not None and again.path == first.path
    assert again.path.stat().st_mtime_ns == stamp  # loaded, not rebuilt
    assert len(_libraries(cache)) == 1


_FRESH_PROCESS = """
import json, sys
import numpy as np
from mwr_opt import compiled
from mwr_opt.problem import load_problem
from mwr_opt.strategies.stepping import step_function
geometry = load_problem(sys.argv[1]).geometry
function = step_function(geometry, "hold")
loop = compiled.compiled_loop(function)
rng = np.random.default_rng(3)
x0 = np.concatenate([rng.uniform(-1, 1, 6), [0.0]])
inputs = [np.ascontiguousarray(rng.uniform(-1, 1, (4, w))) for w in loop.widths]
states, info = np.zeros((4, 7)), np.zeros((4, 15))
loop.run(4, x0, inputs, states, info)
want = np.asarray(function.mapaccum("m", 4)(x0, *(u.T for u in inputs))[0]).T
agrees = np.allclose(states, want, rtol=1e-12, atol=1e-12, equal_nan=True)
finite = int(np.isfinite(want).sum())
print(json.dumps({"path": str(loop.path), "agrees": bool(agrees), "finite": finite}))
"""


def _in_fresh_process(cache):
    """compiled_loop for paper_line's geometry in a new process (a library that is loaded
    here cannot be replaced under this process): its library, whether it agrees with
    CasADi's own evaluation at a random input, and how many state values are finite."""
    environment = {**os.environ, "XDG_CACHE_HOME": str(cache.parent)}
    result = subprocess.run(
        [sys.executable, "-c", _FRESH_PROCESS, str(PAPER)],
        capture_output=True,
        text=True,
        check=True,
        env=environment,
    )
    return json.loads(result.stdout.splitlines()[-1])


def _replace(path, content: bytes) -> None:
    """Write ``content`` as a new file under ``path`` (never into a loaded library)."""
    new = path.with_name(path.name + ".new")
    new.write_bytes(content)
    os.replace(new, path)


@needs_compiler
def test_a_corrupted_library_is_rebuilt(cache):
    first = compiled.compiled_loop(_step(load_problem(PAPER).geometry))
    assert first is not None
    _replace(first.path, b"\x7fELF this is no longer a shared library")
    answer = _in_fresh_process(cache)
    assert answer == {"path": str(first.path), "agrees": True, "finite": answer["finite"]}
    assert answer["finite"] > 0
    assert not first.path.read_bytes().startswith(b"\x7fELF this")
    assert len(_libraries(cache)) == 1 and not list(cache.glob(".*"))  # no temporary left


@needs_compiler
def test_a_library_that_loads_but_computes_another_geometry_is_rebuilt(cache):
    geometry = load_problem(PAPER).geometry
    mine = compiled.compiled_loop(_step(geometry))
    theirs = compiled.compiled_loop(_step(dataclasses.replace(geometry, d5=geometry.d5 + 0.05)))
    assert mine is not None and theirs is not None
    _replace(mine.path, theirs.path.read_bytes())  # a library under the wrong name
    answer = _in_fresh_process(cache)
    assert answer == {"path": str(mine.path), "agrees": True, "finite": answer["finite"]}
    assert answer["finite"] > 0
    assert mine.path.read_bytes() != theirs.path.read_bytes()


@needs_compiler
def test_a_missing_cache_directory_is_created(cache):
    assert not cache.exists()
    assert compiled.compiled_loop(_step(load_problem(PAPER).geometry)) is not None
    assert len(_libraries(cache)) == 1


def test_an_unwritable_cache_location_falls_back(tmp_path, monkeypatch):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the cache directory's parent should be")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    assert compiled.compiled_loop(_step(load_problem(PAPER).geometry)) is None


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes anywhere")
def test_a_read_only_cache_directory_falls_back(cache):
    cache.mkdir(parents=True)
    cache.chmod(0o500)
    try:
        assert compiled.compiled_loop(_step(load_problem(PAPER).geometry)) is None
    finally:
        cache.chmod(0o700)


def test_no_compiler_falls_back(monkeypatch, cache):
    monkeypatch.setattr(compiled, "compiler", lambda: None)
    assert compiled.compiled_loop(_step(load_problem(PAPER).geometry)) is None
    assert _libraries(cache) == []


@needs_compiler
def test_a_failing_compiler_falls_back(monkeypatch, cache):
    monkeypatch.setenv("CC", shutil.which("false") or "false")
    assert compiled.compiler() == shutil.which("false")
    assert compiled.compiled_loop(_step(load_problem(PAPER).geometry)) is None
    assert _libraries(cache) == [] and not list(cache.glob(".*"))


@needs_compiler
def test_bind_refuses_arrays_that_do_not_fit(cache):
    function = _step(load_problem(PAPER).geometry)
    loop = compiled.compiled_loop(function)
    assert loop is not None
    x0, inputs = _random_inputs(function, 4, np.random.default_rng(1))
    states, info = np.zeros((4, 7)), np.zeros((4, 15))
    with pytest.raises(ValueError, match="inputs of n rows"):
        loop.bind(5, x0, inputs, np.zeros((5, 7)), np.zeros((5, 15)))
    with pytest.raises(ValueError, match="C-contiguous float64"):
        loop.bind(4, x0, [inputs[0], inputs[1].T, *inputs[2:]], states, info)
    with pytest.raises(ValueError, match="states"):
        loop.bind(4, x0, inputs, np.zeros((3, 7)), info)


@pytest.fixture
def runners(monkeypatch):
    """The step runners the plans of a test ask for (to see whether they ran compiled)."""
    asked: list = []
    cached = stepping._runner

    def recording(geometry, orientation, steps):
        runner = cached(geometry, orientation, steps)
        asked.append(runner)
        return runner

    recording.cache_clear = cached.cache_clear  # type: ignore[attr-defined]
    monkeypatch.setattr(stepping, "_runner", recording)
    return asked


def _plans(problem, strategy, runners, monkeypatch):
    """The plan with the compiled loop and without it (CasADi's own evaluation)."""
    with_library = plan(problem, strategy)
    assert runners and all(runner.compiled for runner in runners)
    _clear()
    runners.clear()
    monkeypatch.setattr(compiled, "compiler", lambda: None)
    without = plan(problem, strategy)
    assert runners and not any(runner.compiled for runner in runners)
    return with_library, without


@needs_compiler
@pytest.mark.parametrize(
    ("path", "changes", "strategy"),
    [
        (PAPER, PEER, "hybrid"),
        (PAPER, PEER, "screw"),
        (PAPER, {}, "optimal"),
        (SEAM, {}, "hybrid"),
        (SEAM, {}, "optimal"),
    ],
)
def test_plans_are_identical_with_and_without_the_compiled_loop(
    path, changes, strategy, runners, monkeypatch
):
    problem = with_values(load_problem(path), changes) if changes else load_problem(path)
    compiled_plan, casadi_plan = _plans(problem, strategy, runners, monkeypatch)
    assert compiled_plan.status is casadi_plan.status
    for name in ("t", "q", "qd", "qdd", "ik_used", "tcp_position", "position_error"):
        np.testing.assert_array_equal(getattr(compiled_plan, name), getattr(casadi_plan, name))
    np.testing.assert_array_equal(
        compiled_plan.ik_corrections.q_jump, casadi_plan.ik_corrections.q_jump
    )
