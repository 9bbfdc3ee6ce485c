"""Compact solution files (issue 13, part 3): the servo samples' exact compact form.

An NPZ file keeps the ``optimal`` servo samples as Ruckig's phase table and the
path's spline (mwr_opt/servo_store.py) and regenerates them bit for bit; a weld
job adds raw rows for its free moves and dwells. Checked here: the round trip
is bit-identical on every bundled problem and on a job; the tables mean what the
format says (an independent evaluation from the file's members); the size per
servo sample on a long seam; the save's peak memory; the JSON cap; older files;
hostile compact members (wrong shapes, huge counts, NaN, tables that disagree).
"""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys
import tracemalloc
import zipfile
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import PROBLEM_FILES, REPO
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mwr_opt import solution_files
from mwr_opt.cli import EXIT_INVALID, main
from mwr_opt.problem import load_problem, with_values
from mwr_opt.solution import Solution, SolutionError, load_solution
from mwr_opt.solution_files import JSONTooLargeError, solution_to_dict
from mwr_opt.strategies import plan
from mwr_opt.testing import compare_solutions

JOB = REPO / "problems" / "jobs" / "two_seams.toml"
GOLDEN = REPO / "tests" / "golden"
V1_GOLDEN = GOLDEN / "v1" / "paper_line.npz"
SERVO = ("t", "q", "qd", "qdd")
PLANS = [p.stem for p in PROBLEM_FILES if p.stem != "runs_into_limit"] + ["two_seams"]
EXACT = {
    "atol_position": 0.0,
    "atol_q": 0.0,
    "atol_qd": 0.0,
    "atol_qdd": 0.0,
    "atol_time": 0.0,
    "rtol_stats": 0.0,
}


@cache
def _planned(name: str) -> Solution:
    path = JOB if name == "two_seams" else REPO / "problems" / f"{name}.toml"
    return plan(load_problem(path), "optimal")


@cache
def _long_seam() -> Solution:
    """long_seam_y 0.4 m long: the 2 m seam of the issue, scaled down for test time."""
    problem = with_values(
        load_problem(REPO / "problems" / "long_seam_y.toml"),
        {"seam.length": 0.4, "limits.position_max[0]": 5.0, "limits.position_min[0]": -5.0},
    )
    return plan(problem, "optimal")


def _members(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as archive:
        return {name: archive[name] for name in archive.files}


def _savez(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)
    return path


# --------------------------------------------------------------------------- round trip


@pytest.mark.parametrize("name", PLANS)
def test_the_npz_round_trip_is_bit_identical(name: str, tmp_path: Path) -> None:
    solution = _planned(name)
    path = solution.save(tmp_path / "s.npz")
    members = _members(path)
    assert not any(f"servo.{key}" in members for key in SERVO)  # the compact form instead
    assert "servo.compact.phases" in members
    loaded = load_solution(path)
    assert loaded.servo is not None and solution.servo is not None
    for key in (*SERVO, "phase", "seam", "q_end", "qd_max_abs"):
        actual, planned = getattr(loaded.servo, key), getattr(solution.servo, key)
        assert (actual is None) == (planned is None), key
        if planned is not None:
            assert actual.dtype == planned.dtype and np.array_equal(actual, planned), key
    for key in ("t", "q", "qd", "qdd", "tcp_position", "position_error"):
        assert np.array_equal(getattr(loaded, key), getattr(solution, key)), key
    assert compare_solutions(loaded, solution, **EXACT) == []
    try:  # against the same plan as JSON (the arrays as text), where it is small enough
        other = solution.save(tmp_path / "s.json")
    except JSONTooLargeError:
        other = solution.save(tmp_path / "s.json", servo=False)
    assert main(["compare", str(path), str(other)]) == 0


def test_small_members_are_stored_and_the_rest_deflated(tmp_path: Path) -> None:
    """Members up to STORED_BYTES are kept as they are (deflating them costs more than it
    saves), larger ones deflated; numpy's own reader reads both."""
    path = _planned("paper_line").save(tmp_path / "s.npz")
    with zipfile.ZipFile(path) as archive:
        kinds = {info.filename: (info.compress_type, info.file_size) for info in archive.infolist()}
    assert {kind for kind, size in kinds.values() if size <= solution_files.STORED_BYTES} == {
        zipfile.ZIP_STORED
    }
    assert {kind for kind, size in kinds.values() if size > solution_files.STORED_BYTES + 128} == {
        zipfile.ZIP_DEFLATED
    }
    with np.load(path) as plain:
        assert plain["servo.q_end"].shape == (6,) and plain["q"].shape[1] == 6


def test_saved_again_the_file_is_the_same(tmp_path: Path) -> None:
    """A loaded file keeps its compact form: saved again, the members are equal."""
    first = _planned("two_seams").save(tmp_path / "a.npz")
    again = load_solution(first).save(tmp_path / "b.npz")
    a, b = _members(first), _members(again)
    assert a.keys() == b.keys()
    assert all(np.array_equal(a[key], b[key]) for key in a if key != "header")


@pytest.mark.parametrize("name", ["paper_line", "two_seams"])
def test_any_block_materialises_as_the_slice_of_the_samples(name: str) -> None:
    servo = _planned(name).servo
    assert servo is not None and servo.compact is not None
    rng = np.random.default_rng(7)
    count = servo.samples
    for start, stop in [(0, 1), (count - 1, count), *np.sort(rng.integers(0, count, (20, 2)))]:
        block = servo.compact.materialise(int(start), int(stop))
        for key, values in zip(SERVO, block, strict=True):
            assert np.array_equal(values, getattr(servo, key)[start:stop]), (key, start, stop)
    with pytest.raises(IndexError):
        servo.compact.materialise(0, count + 1)


def test_the_file_tables_mean_what_the_format_says(tmp_path: Path) -> None:
    """From the members alone (no mwr_opt code): σ(t) from the phase table, q(σ) from the
    cubic coefficients, the chain rule; equal to the servo samples to round-off."""
    solution = _planned("vertical_seam")
    members = _members(solution.save(tmp_path / "s.npz"))
    header = json.loads(str(members["header"]))
    compact = header["servo"]["compact"]
    period = compact["period"]
    phases = members["servo.compact.phases"]
    knots = members["servo.compact.knots"]
    coefficients = members["servo.compact.coefficients"].reshape(-1, 4, 6)
    duration = members["servo.compact.durations"][0]
    k = np.arange(0, compact["samples"], 97)
    t = np.minimum(k * period, duration)
    row = np.searchsorted(phases[:, 0], t, side="right") - 1
    dt = t - phases[row, 0]
    jerk, p0, v0, a0 = phases[row, 1], phases[row, 2], phases[row, 3], phases[row, 4]
    sigma = np.clip(p0 + v0 * dt + a0 * dt**2 / 2 + jerk * dt**3 / 6, knots[0], knots[-1])
    speed = np.maximum(v0 + a0 * dt + jerk * dt**2 / 2, 0.0)
    acceleration = a0 + jerk * dt
    cell = np.clip(np.searchsorted(knots, sigma, side="right") - 1, 0, len(knots) - 2)
    x = (sigma - knots[cell])[:, None]
    c3, c2, c1, c0 = (coefficients[cell, i] for i in range(4))
    q = ((c3 * x + c2) * x + c1) * x + c0
    first = (3 * c3 * x + 2 * c2) * x + c1
    second = 6 * c3 * x + 2 * c2
    servo = solution.servo
    assert servo is not None
    np.testing.assert_allclose(k * period, servo.t[k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(q, servo.q[k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(first * speed[:, None], servo.qd[k], rtol=0, atol=1e-12)
    expected = second * speed[:, None] ** 2 + first * acceleration[:, None]
    np.testing.assert_allclose(expected, servo.qdd[k], rtol=0, atol=1e-10)


# --------------------------------------------------------------------------- size, memory


def test_a_long_seam_takes_a_few_bytes_per_servo_sample(tmp_path: Path) -> None:
    """The target (2 m seam, 249 638 servo samples, at most 10 MB) is 40 bytes a sample;
    the arrays alone are 152 (t, q, q̇, q̈ in float64)."""
    solution = _long_seam()
    assert solution.servo is not None
    size = solution.save(tmp_path / "long.npz").stat().st_size
    assert solution.servo.samples > 45_000
    assert size / solution.servo.samples < 10.0


def _array_bytes(solution: Solution) -> int:
    servo = solution.servo
    total = sum(getattr(solution, name).nbytes for name in solution_files.SAMPLE_ARRAYS)
    if servo is not None:
        total += sum(getattr(servo, key).nbytes for key in SERVO)
    return total


@pytest.mark.parametrize(
    ("name", "suffix", "compact"),
    [("long", ".npz", True), ("long", ".npz", False), ("two_seams", ".npz", True)],
    ids=["compact", "arrays", "job"],
)
def test_saving_takes_at_most_twice_the_arrays(
    name: str, suffix: str, compact: bool, tmp_path: Path
) -> None:
    import dataclasses

    solution = _long_seam() if name == "long" else _planned(name)
    if not compact:
        assert solution.servo is not None
        solution = dataclasses.replace(
            solution, servo=dataclasses.replace(solution.servo, compact=None)
        )
    tracemalloc.start()
    try:
        solution.save(tmp_path / f"s{suffix}")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 2 * _array_bytes(solution)


# --------------------------------------------------------------------------- JSON


def test_a_json_file_is_the_solution_as_data(tmp_path: Path) -> None:
    """Written block by block, the file is the data json.dumps would have written."""
    solution = _planned("vertical_seam")
    path = solution.save(tmp_path / "s.json")
    assert json.loads(path.read_text(encoding="utf-8")) == solution_to_dict(solution)


def test_a_json_file_above_the_cap_is_refused_and_nothing_is_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    solution = _planned("paper_line")
    monkeypatch.setattr(solution_files, "MAX_JSON_BYTES", 1_000_000)
    with pytest.raises(JSONTooLargeError) as raised:
        solution.save(tmp_path / "big.json")
    error = raised.value
    assert isinstance(error, SolutionError) and error.limit == 1_000_000
    assert error.servo_samples == 50027 and "big.npz" in str(error) and "1 MB" in str(error)
    assert list(tmp_path.iterdir()) == []
    small = solution.save(tmp_path / "small.json", servo=False)  # without the servo samples
    assert small.stat().st_size < 1_000_000


def test_plan_out_json_above_the_cap_is_a_one_line_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.setattr(solution_files, "MAX_JSON_BYTES", 1_000_000)
    out = tmp_path / "paper.json"
    problem = str(REPO / "problems" / "paper_line.toml")
    assert main(["plan", problem, "--quiet", "--out", str(out)]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ".npz" in err and "more than 1 MB as JSON" in err
    assert list(tmp_path.iterdir()) == []
    assert main(["plan", problem, "--quiet", "--out", str(out.with_suffix(".npz"))]) == 0


def test_the_default_cap_keeps_the_paper_plan_and_refuses_long_seam_y(tmp_path: Path) -> None:
    """20 MB: the paper problem's optimal plan (50 027 servo samples) is 13.4 MB as JSON;
    the bundled long_seam_y (149 795) would be about 40 MB."""
    paper = _planned("paper_line").save(tmp_path / "paper.json")
    assert 10e6 < paper.stat().st_size <= solution_files.MAX_JSON_BYTES == 20_000_000
    with pytest.raises(JSONTooLargeError, match="more than 20 MB as JSON"):
        _planned("long_seam_y").save(tmp_path / "long.json")
    assert [path.name for path in tmp_path.iterdir()] == ["paper.json"]


# --------------------------------------------------------------------------- older files


@pytest.mark.parametrize(
    "path",
    [*sorted(GOLDEN.glob("*.npz")), V1_GOLDEN],
    ids=lambda path: path.parent.name + path.stem,
)
def test_older_files_still_read(path: Path) -> None:
    header = json.loads(str(_members(path)["header"]))
    assert header["format_version"] in (1, 2)
    solution = load_solution(path)
    assert solution.servo is None or solution.servo.compact is None


def test_a_format_2_file_with_servo_arrays_reads_as_the_plan(tmp_path: Path) -> None:
    """The layout format 2 wrote: an uncompressed archive, the servo samples as arrays."""
    solution = _planned("vertical_seam")
    header = solution_to_dict(solution, lists=False)
    header["format_version"] = 2
    arrays: dict[str, Any] = {name: header.pop(name) for name in solution_files.SAMPLE_ARRAYS}
    for part, specs in solution_files._PART_ARRAYS.items():
        if header.get(part) is not None:
            for key in specs:
                value = header[part].pop(key)
                if value is not None:
                    arrays[f"{part}.{key}"] = value
    path = _savez(tmp_path / "v2.npz", {"header": np.array(json.dumps(header)), **arrays})
    loaded = load_solution(path)
    assert loaded.servo is not None and loaded.servo.compact is None
    assert compare_solutions(loaded, solution, **EXACT) == []


# --------------------------------------------------------------------------- hostile


@pytest.fixture(scope="module")
def compact_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _planned("two_seams").save(tmp_path_factory.mktemp("compact") / "job.npz")


def _edited(source: Path, path: Path, edit: Any) -> Path:
    """``source`` with ``edit(header, members)`` applied (members as arrays)."""
    members = _members(source)
    header = json.loads(str(members.pop("header")))
    edit(header, members)
    return _savez(path, {"header": np.array(json.dumps(header)), **members})


def _count(key: str, value: Any) -> Any:
    return lambda header, members: header["servo"]["compact"].__setitem__(key, value)


def _member(key: str, change: Any) -> Any:
    def edit(header: dict, members: dict) -> None:
        name = f"servo.compact.{key}"
        members[name] = change(np.array(members[name]))

    return edit


def _nan_at(array: np.ndarray) -> np.ndarray:
    array.flat[3] = math.nan
    return array


def _shift_offsets(array: np.ndarray) -> np.ndarray:
    array[-1] += 1
    return array


def _past_motion(array: np.ndarray) -> np.ndarray:
    motion = np.flatnonzero(array[:, 0] >= 0)[0]
    array[motion, 2] += 10**9
    return array


def _other_coefficients(array: np.ndarray) -> np.ndarray:
    return array * (1 + 1e-9)


def _arrays_too(header: dict, members: dict) -> None:
    members["servo.t"] = np.zeros(header["servo"]["samples"])


def _format_2(header: dict, members: dict) -> None:
    header["format_version"] = 2


HOSTILE = {
    "phases_4_columns": (_member("phases", lambda a: a[:, :4]), "servo.compact.phases: expected"),
    "knots_short": (_member("knots", lambda a: a[:-1]), "servo.compact.knots: expected"),
    "samples_10_12": (_count("samples", 10**12), "servo.compact.samples: expected a whole"),
    "motions_10_9": (_count("motions", 10**9), "servo.compact.motions: expected a whole"),
    "period_nan": (_count("period", math.nan), "servo.compact.period: expected a finite"),
    "period_text": (_count("period", "1 ms"), "servo.compact.period: expected a finite"),
    "unknown_key": (_count("extra", 1), "servo.compact.'extra': expected a field"),
    "phases_nan": (_member("phases", _nan_at), "servo.compact.phases: expected finite"),
    "raw_nan": (_member("raw_q", _nan_at), "servo.compact.raw_q: expected finite"),
    "phases_overflowing": (
        _member("phases", lambda a: a * np.array([1, 1e306, 1, 1e306, 1])),
        "servo.q",  # q or q̇: inf or NaN after the overflow
    ),
    "offsets_off": (
        _member("knot_offsets", _shift_offsets),
        "servo.compact.knot_offsets: expected",
    ),
    "segment_past_its_motion": (
        _member("segments", _past_motion),
        "servo.compact.segments: expected sample ranges",
    ),
    "motion_index_out": (
        _member("segments", lambda a: a + np.array([50, 0, 0])),
        "servo.compact.segments: expected motion indices",
    ),
    "other_coefficients": (
        _member("coefficients", _other_coefficients),
        "servo.qd_max_abs: expected the value of the servo samples",
    ),
    "arrays_beside": (_arrays_too, "servo.t: expected no array beside servo.compact"),
    "compact_in_format_2": (_format_2, "servo.compact: expected no compact form"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_a_hostile_compact_form_is_a_named_solution_error(
    case: str, compact_file: Path, tmp_path: Path
) -> None:
    edit, message = HOSTILE[case]
    path = _edited(compact_file, tmp_path / f"{case}.npz", edit)
    with pytest.raises(SolutionError) as raised:
        load_solution(path)
    assert str(raised.value).startswith(f"{path}: {message}"), str(raised.value)


@pytest.mark.parametrize("key", ["q_end", "qd_max_abs"])
def test_a_stated_summary_a_few_ulps_off_loads_and_a_real_difference_does_not(
    key: str, compact_file: Path, tmp_path: Path
) -> None:
    """A file written by another build, or before the servo kernel (σ's cube from ``pow``),
    regenerates its samples within a few units in the last place: its stated summary still
    matches; a difference of 1e-9 relative is a real one and is refused."""

    def nudged(steps: int, scale: float = 1.0) -> Any:
        def edit(header: dict, members: dict) -> None:
            value = np.array(members[f"servo.{key}"], dtype=float)
            for _ in range(steps):
                value = np.nextafter(value, np.inf)
            members[f"servo.{key}"] = value * scale

        return edit

    close = _edited(compact_file, tmp_path / "close.npz", nudged(3))
    loaded = load_solution(close)
    expected = np.array(_members(compact_file)[f"servo.{key}"], dtype=float)
    assert loaded.servo is not None and not np.array_equal(getattr(loaded.servo, key), expected)
    far = _edited(compact_file, tmp_path / "far.npz", nudged(0, 1 + 1e-9))
    with pytest.raises(SolutionError, match=f"servo.{key}: expected the value of the servo"):
        load_solution(far)


def test_a_compact_member_declaring_a_trillion_rows_is_refused_before_allocation(
    compact_file: Path, tmp_path: Path
) -> None:
    path = tmp_path / "huge.npz"
    npy = io.BytesIO()
    header = {"descr": "<f8", "fortran_order": False, "shape": (10**12, 5)}
    np.lib.format.write_array_header_1_0(npy, header)
    npy.write(bytes(64))
    with zipfile.ZipFile(compact_file) as old, zipfile.ZipFile(path, "w") as new:
        for name in old.namelist():
            data = npy.getvalue() if name == "servo.compact.phases.npy" else old.read(name)
            new.writestr(name, data)
    code = (
        "import resource, sys\n"
        "resource.setrlimit(resource.RLIMIT_AS, (2**30, 2**30))\n"
        "from mwr_opt.solution import SolutionError, load_solution\n"
        "try:\n    load_solution(sys.argv[1])\nexcept SolutionError as error:\n    print(error)\n"
    )
    child = subprocess.run(
        [sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=60
    )
    assert child.returncode == 0, child.stderr
    assert child.stdout.startswith(f"{path}: servo.compact.phases: expected at most")
    assert child.stdout.rstrip().endswith("got shape (1000000000000, 5)")


@pytest.mark.parametrize("change", ["q", "fewer"])
def test_arrays_replaced_since_the_plan_are_written_as_they_are(
    change: str, tmp_path: Path
) -> None:
    """A compact form that no longer regenerates the arrays is not written: the arrays are,
    and they read back as they were saved."""
    import dataclasses

    solution = _planned("paper_line")
    servo = solution.servo
    assert servo is not None and servo.compact is not None
    if change == "q":
        q = np.array(servo.q)
        q[1234, 2] += 1e-15
        edited = dataclasses.replace(servo, q=q)
    else:
        edited = dataclasses.replace(
            servo.of(servo.t[:5], servo.q[:5], servo.qd[:5], servo.qdd[:5]),
            compact=servo.compact,
        )
    path = dataclasses.replace(solution, servo=edited).save(tmp_path / "edited.npz")
    members = _members(path)
    assert "servo.q" in members and "servo.compact.phases" not in members
    loaded = load_solution(path)
    assert loaded.servo is not None and loaded.servo.compact is None
    assert all(np.array_equal(getattr(loaded.servo, k), getattr(edited, k)) for k in SERVO)


_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**62), 2**62),
    st.sampled_from([0, -1, 1, 2**31, 1e300, -1e-300]),
)


@settings(
    max_examples=15,  # each example regenerates the job's 221 075 servo samples
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_a_compact_member_with_any_value_changed_loads_or_is_a_solution_error(
    compact_file: Path, tmp_path: Path, data: st.DataObject
) -> None:
    """One entry of one table replaced by any number: a Solution whose servo samples are
    finite and in time order, or a one-line SolutionError; never another error."""
    members = _members(compact_file)
    names = sorted(name for name in members if name.startswith("servo.compact."))
    name = data.draw(st.sampled_from(names))
    array = np.array(members[name])
    index = data.draw(st.integers(0, array.size - 1))
    value = data.draw(_VALUES)
    with np.errstate(all="ignore"):
        try:
            array.flat[index] = value
        except (OverflowError, ValueError):  # not representable in the member's dtype
            return
    members[name] = array
    path = _savez(tmp_path / "changed.npz", members)
    try:
        loaded = load_solution(path)
    except SolutionError as error:
        assert "\n" not in str(error)
        return
    assert loaded.servo is not None and loaded.servo.samples == len(loaded.servo.t)
    assert all(np.all(np.isfinite(getattr(loaded.servo, key))) for key in SERVO)
    assert np.all(np.diff(loaded.servo.t) > 0)
