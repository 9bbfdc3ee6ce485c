"""Solution files: round trips, the JSON keys users rely on, and validation of bad files."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mwr_opt.problem import load_problem
from mwr_opt.solution import SolutionError, load_solution
from mwr_opt.strategies import plan


@pytest.fixture(scope="module")
def hybrid():
    return plan(load_problem(REPO / "problems" / "paper_line.toml"), "hybrid")


ARRAYS = (
    "t", "q", "qd", "qdd", "phase", "ik_used", "tcp_position", "tcp_angles", "ideal_position",
    "position_error", "orientation_error",
)  # fmt: skip
CORRECTIONS = ("sample", "error_before", "jump", "q_jump")


@pytest.mark.parametrize("suffix", [".json", ".npz"])
def test_round_trip_is_exact(hybrid, tmp_path: Path, suffix):
    path = hybrid.save(tmp_path / f"solution{suffix}")
    loaded = load_solution(path)
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(hybrid, name), err_msg=name)
    for name in CORRECTIONS:
        actual, expected = (
            getattr(loaded.ik_corrections, name),
            getattr(hybrid.ik_corrections, name),
        )
        np.testing.assert_array_equal(actual, expected, err_msg=name)
    assert loaded.stats == hybrid.stats
    assert loaded.status is hybrid.status and loaded.strategy == "hybrid"
    assert loaded.corrections == hybrid.corrections
    assert [p.name for p in tmp_path.iterdir()] == [f"solution{suffix}"]  # no temp file left


def test_json_has_the_documented_keys(hybrid, tmp_path: Path):
    data = json.loads(hybrid.save(tmp_path / "s.json").read_text(encoding="utf-8"))
    assert len(data["t"]) == len(hybrid.t)
    assert all(len(row) == 6 for row in data["q"])
    assert data["strategy"] == "hybrid"
    for key in ("compute_time_s", "max_position_error_m", "max_orientation_error_rad"):
        assert isinstance(data["stats"][key], float)
    assert data["stats"]["ik_calls"] == len(hybrid.ik_corrections.sample)


def _edited(tmp_path: Path, hybrid, edit) -> Path:
    data = hybrid.to_dict()
    edit(data)
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["q"][3].pop(), "q: expected an array of numbers"),
        (lambda d: d["t"].reverse(), "strictly increasing"),
        (lambda d: d.__setitem__("format_version", 99), "format_version"),
        (lambda d: d.pop("qd"), "qd: expected an array (missing)"),
        (lambda d: d["q"].__setitem__(2, ["a"] * 6), "q: expected an array of numbers"),
        (lambda d: d.__setitem__("status", "done"), "status: expected one of"),
        (lambda d: d["stats"].pop("ik_calls"), "missing ['ik_calls']"),
        (lambda d: d["stats"].__setitem__("samples", 3), "stats.samples"),
        (lambda d: d["phase"].__setitem__(0, 7), "phase"),
        (lambda d: d["ik_corrections"].__setitem__("sample", [10**6]), "ik_corrections.sample"),
    ],
    ids=["short_row", "time_reversed", "version", "missing", "strings", "status", "stats",
         "count", "phase", "correction_index"],
)  # fmt: skip
def test_edited_files_are_rejected_with_the_key(hybrid, tmp_path: Path, edit, message):
    with pytest.raises(SolutionError, match=re.escape(message)):
        load_solution(_edited(tmp_path, hybrid, edit))


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("phase", 1.5, "phase: expected an array of numbers (whole numbers from -128 to 127 only"),
        ("phase", 300, "whole numbers from -128 to 127 only, found 300"),
        ("ik_used", 0.5, "ik_used: expected an array of numbers (0 or 1 only, found 0.5)"),
        ("ik_used", 2, "0 or 1 only, found 2"),
        (
            "ik_corrections.sample",
            float("nan"),
            "ik_corrections.sample: expected an array of numbers",
        ),
    ],
)
def test_a_flag_or_index_that_a_cast_would_change_is_rejected(
    hybrid, tmp_path: Path, name, value, message
):
    """numpy casts 1.5 to 1, 300 to int8 44 and NaN to any integer (with only a warning)."""
    arrays = {
        key: np.asarray(array) for key, array in np.load(hybrid.save(tmp_path / "s.npz")).items()
    }
    edited = arrays[name].astype(float if isinstance(value, float) else np.int64)
    edited.flat[0] = value
    arrays[name] = edited
    path = tmp_path / "edited.npz"
    np.savez(path, **arrays)
    with pytest.raises(SolutionError, match=re.escape(message)):
        load_solution(path)


def test_nan_in_a_file_is_rejected(hybrid, tmp_path: Path):
    path = hybrid.save(tmp_path / "s.json")
    data = json.loads(path.read_text(encoding="utf-8"))
    data["q"][3][2] = float("nan")
    path.write_text(json.dumps(data), encoding="utf-8")  # Python writes it as NaN
    assert "NaN" in path.read_text(encoding="utf-8")
    with pytest.raises(SolutionError, match="q: expected finite"):
        load_solution(path)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(fraction=st.floats(0.0, 0.999))
def test_truncated_files_are_rejected(hybrid, tmp_path: Path, fraction):
    for suffix in (".json", ".npz"):
        path = hybrid.save(tmp_path / f"full{suffix}")
        data = path.read_bytes()
        cut = tmp_path / f"cut{suffix}"
        cut.write_bytes(data[: int(len(data) * fraction)])
        with pytest.raises(SolutionError):
            load_solution(cut)


def test_npz_with_pickled_objects_is_refused(tmp_path: Path):
    path = tmp_path / "evil.npz"
    np.savez(path, header=np.array([{"a": 1}], dtype=object))
    with pytest.raises(SolutionError, match="never read"):
        load_solution(path)


def test_unknown_suffix_and_unwritable_place(hybrid, tmp_path: Path):
    with pytest.raises(SolutionError, match=r"use \.json or \.npz"):
        hybrid.save(tmp_path / "s.csv")
    with pytest.raises(SolutionError, match="does not exist"):
        hybrid.save(tmp_path / "missing" / "s.json")
    with pytest.raises(SolutionError, match="no such solution file"):
        load_solution(tmp_path / "absent.json")


def test_interpolation_hits_the_samples_and_rejects_outside_times(hybrid):
    q, qd, qdd = hybrid.interpolate(hybrid.t)
    np.testing.assert_allclose(q, hybrid.q, atol=1e-14)
    np.testing.assert_allclose(qd, hybrid.qd, atol=1e-14)
    np.testing.assert_allclose(qdd, hybrid.qdd, atol=1e-12)
    with pytest.raises(SolutionError, match="within"):
        hybrid.interpolate(np.array([60.0]))


def test_arrays_are_read_only(hybrid):
    with pytest.raises(ValueError):
        hybrid.q[0, 0] = 1.0
