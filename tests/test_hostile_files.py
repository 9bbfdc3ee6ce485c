"""Hostile solution files, and the mode of every file mwr-opt writes (issue 10, classes 5, 16).

Solution files: deep JSON, an archive member declaring a trillion rows, bad
provenance, format-1 files with a broken servo summary, an NLP summary of the
wrong size, unknown fields, and files that are not regular files are each a
named SolutionError raised before the harm (a recursion, an allocation, a
blocking read, a crash in compare). Written files: one atomic-write helper gives
every writer the umask's mode for a new file and the old file's mode for a
replaced one, and leaves no temporary file behind, written or failed.
"""

from __future__ import annotations

import copy
import io
import json
import math
import os
import stat
import subprocess
import sys
import zipfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import REPO
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from mwr_opt.cli import EXIT_INVALID, main
from mwr_opt.problem import Problem, load_problem
from mwr_opt.solution import Solution, SolutionError, load_solution
from mwr_opt.strategies import plan
from mwr_opt.testing import compare_solutions

PAPER = REPO / "problems" / "paper_line.toml"
GOLDEN = REPO / "tests" / "golden"
V1_GOLDEN = GOLDEN / "v1" / "paper_line.npz"


@pytest.fixture(scope="module")
def paper() -> Problem:
    return load_problem(PAPER)


@pytest.fixture(scope="module")
def hybrid(paper: Problem) -> Solution:
    return plan(paper, "hybrid")


@pytest.fixture
def saved(tmp_path: Path, hybrid: Solution) -> dict[str, Path]:
    """The hybrid plan of paper_line saved as .json and as .npz."""
    return {suffix: hybrid.save(tmp_path / f"hybrid{suffix}") for suffix in (".json", ".npz")}


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as archive:
        return {name: archive[name] for name in archive.files}


def _header(arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    return json.loads(str(arrays["header"]))


def _with_header(arrays: dict[str, np.ndarray], header: dict[str, Any]) -> dict[str, np.ndarray]:
    return {**arrays, "header": np.array(json.dumps(header))}


def _savez(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)
    return path


def _in_a_child(code: str, *args: str) -> subprocess.CompletedProcess[str]:
    """``code`` in a fresh Python (the tests' environment), killed after 30 s."""
    return subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=30
    )


LOAD = """
import sys
from mwr_opt.solution import SolutionError, load_solution
for path in sys.argv[1:]:
    try:
        load_solution(path)
    except SolutionError as error:
        print(error)
    else:
        sys.exit(f"{path} loaded")
"""
"""Load each file named by the arguments; print each one's SolutionError (one a line)."""


# --------------------------------------------------------------------------- file kinds


def test_a_fifo_or_a_device_is_refused_before_it_is_read(tmp_path: Path) -> None:
    """Opening a FIFO blocked until a writer came; /dev/zero was read without end."""
    fifo, zero = tmp_path / "fifo.json", tmp_path / "zero.npz"
    os.mkfifo(fifo)
    zero.symlink_to("/dev/zero")
    child = _in_a_child(LOAD, str(fifo), str(zero))
    assert child.returncode == 0, child.stderr
    assert child.stdout.splitlines() == [
        f"{path}: not a readable solution file (not a regular file (a FIFO, socket or device))"
        for path in (fifo, zero)
    ]


@pytest.mark.parametrize("opening", ["[", '{"a":'])
def test_json_nested_100000_deep_is_a_solution_error(tmp_path: Path, opening: str) -> None:
    closing = {"[": "]", '{"a":': "}"}[opening]
    path = tmp_path / "deep.json"
    path.write_text(opening * 100_000 + ("1" if closing == "}" else "") + closing * 100_000)
    with pytest.raises(SolutionError, match="nested too deeply"):
        load_solution(path)


def test_an_npz_header_nested_100000_deep_is_a_solution_error(
    saved: dict[str, Path], tmp_path: Path
) -> None:
    arrays = _arrays(saved[".npz"])
    arrays["header"] = np.array("[" * 100_000 + "]" * 100_000)
    path = _savez(tmp_path / "deep.npz", arrays)
    with pytest.raises(SolutionError, match="header: JSON nested too deeply"):
        load_solution(path)


def _declaring(source: Path, path: Path, member: str, shape: tuple[int, ...]) -> Path:
    """``source`` with ``member`` replaced by a .npy header declaring ``shape`` and 64 bytes."""
    npy = io.BytesIO()
    header = {"descr": "<f8", "fortran_order": False, "shape": shape}
    np.lib.format.write_array_header_1_0(npy, header)
    npy.write(bytes(64))
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(path, "w") as new:
        for name in old.namelist():
            new.writestr(name, npy.getvalue() if name == f"{member}.npy" else old.read(name))
    return path


LOAD_IN_1_GB = (
    "import resource\n"
    "resource.setrlimit(resource.RLIMIT_AS, (2**30, 2**30))  # 10¹² rows need 8 TB\n" + LOAD
)

HUGE = {"t": (10**12,), "q": (10**12, 6), "ik_corrections.sample": (10**12,)}
"""Members and the shapes their .npy headers declare (the data: 64 bytes)."""


def test_an_npz_member_declaring_a_trillion_rows_is_refused_before_allocation(
    saved: dict[str, Path], tmp_path: Path
) -> None:
    """numpy allocated the declared shape before reading (MemoryError, or the machine's
    memory); the shape is checked against the header's sample count (501) first."""
    paths = [
        _declaring(saved[".npz"], tmp_path / f"huge_{member}.npz", member, shape)
        for member, shape in HUGE.items()
    ]
    child = _in_a_child(LOAD_IN_1_GB, *map(str, paths))
    assert child.returncode == 0, child.stderr
    lines = child.stdout.splitlines()
    assert len(lines) == len(HUGE)
    for line, path, (member, shape) in zip(lines, paths, HUGE.items(), strict=True):
        assert line.startswith(f"{path}: {member}: expected at most 501 rows")
        assert line.endswith(f"got shape {shape}")


# --------------------------------------------------------------------------- fields


def _edited_json(saved: dict[str, Path], path: Path, edit: Callable[[dict], None]) -> Path:
    data = json.loads(saved[".json"].read_text(encoding="utf-8"))
    edit(data)
    path.write_text(json.dumps(data), encoding="utf-8")  # NaN and Infinity as Python writes them
    return path


def _set_metadata(key: str, value: Any) -> Callable[[dict], None]:
    return lambda data: data["metadata"].__setitem__(key, value)


def _set_setting(key: str, value: Any) -> Callable[[dict], None]:
    return lambda data: data["metadata"]["solver_settings"].__setitem__(key, value)


NESTED: dict = {"a": {"b": {"c": {"d": {"e": {"f": 1.0}}}}}}


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (_set_metadata("problem_hash", "not a hash"), "metadata.problem_hash"),
        (_set_metadata("problem_hash", "AC" * 32), "metadata.problem_hash"),
        (_set_metadata("problem_hash", 5), "metadata.problem_hash"),
        (_set_setting("step", math.nan), "metadata.solver_settings"),
        (_set_setting("step", math.inf), "metadata.solver_settings"),
        (_set_setting("step", 10**400), "metadata.solver_settings"),
        (_set_setting("weights", NESTED), "metadata.solver_settings"),
        (_set_setting("strategy", None), "metadata.solver_settings"),
        (_set_metadata("solver_settings", [1, 2]), "metadata.solver_settings"),
        (_set_metadata("package_version", 1.0), "metadata.package_version"),
        (lambda data: data.__setitem__("metadata", []), "metadata"),
    ],
    ids=[
        "hash_text",
        "hash_upper_case",
        "hash_number",
        "setting_nan",
        "setting_inf",
        "setting_400_digits",
        "settings_6_deep",
        "setting_null",
        "settings_list",
        "version_number",
        "metadata_list",
    ],
)
def test_bad_metadata_is_a_named_solution_error(
    saved: dict[str, Path], tmp_path: Path, edit: Callable[[dict], None], key: str
) -> None:
    path = _edited_json(saved, tmp_path / "edited.json", edit)
    with pytest.raises(SolutionError) as raised:
        load_solution(path)
    assert str(raised.value).startswith(f"{path}: {key}: expected")


_JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=3), inner),
    max_leaves=8,
)


@settings(
    deadline=None, max_examples=30, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@example(key="solver_settings", setting="step", value=math.nan)
@example(key="solver_settings", setting="weights", value={"effort": [math.inf]})
@given(
    key=st.sampled_from(["problem_hash", "solver_settings", "package_version", "remark"]),
    setting=st.sampled_from([None, "step", "weights", "new"]),
    value=_JSON_VALUES,
)
def test_a_file_that_loads_compares_equal_with_itself(
    saved: dict[str, Path], tmp_path: Path, key: str, setting: str | None, value: Any
) -> None:
    """A NaN in the solver settings made a file differ from itself ("actual nan vs golden
    nan"); now a loaded file is always equal to itself."""
    edit = _set_metadata(key, value) if setting is None else _set_setting(setting, value)
    path = _edited_json(saved, tmp_path / "edited.json", edit)
    try:
        load_solution(path)
    except SolutionError:
        return
    assert compare_solutions(path, path) == []


@pytest.mark.parametrize(
    "path", [*sorted(GOLDEN.glob("*.npz")), V1_GOLDEN], ids=lambda path: path.stem
)
def test_compare_of_a_golden_file_with_itself_is_equal(
    path: Path, capsys: pytest.CaptureFixture
) -> None:
    assert main(["compare", str(path), str(path)]) == 0
    assert capsys.readouterr().out == "equal\n"


def test_unknown_top_level_fields_are_refused_alike_in_json_and_npz(
    saved: dict[str, Path], tmp_path: Path
) -> None:
    """A JSON file took an unknown field, an archive refused it; now both refuse alike."""
    json_path = _edited_json(saved, tmp_path / "extra.json", lambda data: data.update(extra=1))
    arrays = _arrays(saved[".npz"])
    header = _header(arrays)
    header["extra"] = 1
    npz_path = _savez(tmp_path / "extra.npz", _with_header(arrays, header))
    messages = []
    for path in (json_path, npz_path):
        with pytest.raises(SolutionError) as raised:
            load_solution(path)
        messages.append(str(raised.value).removeprefix(f"{path}: "))
    assert messages[0] == messages[1]
    assert messages[0].startswith("'extra': expected a field of a solution file (format_version")
    member_path = _savez(tmp_path / "member.npz", {**arrays, "extra": np.zeros(3)})
    with pytest.raises(SolutionError) as raised:
        load_solution(member_path)
    assert str(raised.value).startswith(f"{member_path}: extra: not an array of a solution file")


@pytest.fixture(scope="module")
def v1_data() -> dict[str, Any]:
    """tests/golden/v1/paper_line.npz (format 1, servo samples omitted) as JSON-ready data."""
    arrays = _arrays(V1_GOLDEN)
    data = _header(arrays)
    data.update({name: array.tolist() for name, array in arrays.items() if name != "header"})
    assert data["format_version"] == 1 and data["metadata"]["servo_omitted"] is True
    return data


def _v1_file(v1_data: dict[str, Any], path: Path, key: str, value: Any) -> Path:
    data = copy.deepcopy(v1_data)
    if value is _MISSING:
        del data["metadata"][key]
    elif key:
        data["metadata"][key] = value
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


_MISSING = object()


def test_a_format_1_file_with_its_servo_summary_loads(v1_data: dict, tmp_path: Path) -> None:
    solution = load_solution(_v1_file(v1_data, tmp_path / "v1.json", "", None))
    assert solution.servo is not None and solution.servo.omitted
    assert (solution.servo.samples, solution.servo.duration_s) == (50027, 50.026)


@pytest.mark.parametrize(
    ("key", "value", "named"),
    [
        ("servo_omitted", "yes", "metadata.servo_omitted"),
        ("servo_omitted", 1, "metadata.servo_omitted"),
        ("servo_omitted", None, "metadata.servo_omitted"),
        ("servo_samples", _MISSING, "servo.samples"),
        ("servo_samples", 10**400, "servo.samples"),
        ("servo_samples", 5.5, "servo.samples"),
        ("servo_duration_s", "long", "servo.duration_s"),
        ("servo_duration_s", math.nan, "servo.duration_s"),
        ("servo_duration_s", 10**400, "servo.duration_s"),
        ("servo_q_end", [0.0] * 5, "servo.q_end"),
        ("servo_q_end", [10**400] * 6, "servo.q_end"),
        ("servo_qd_max_abs", [math.nan] * 6, "servo.qd_max_abs"),
        ("servo_qd_max_abs", [-1.0] * 6, "servo.qd_max_abs"),
    ],
)
def test_a_format_1_servo_summary_that_is_wrong_is_a_named_error(
    v1_data: dict, tmp_path: Path, key: str, value: Any, named: str
) -> None:
    """Format-1 files kept the summary of omitted servo samples in the metadata, unread."""
    path = _v1_file(v1_data, tmp_path / "v1.json", key, value)
    with pytest.raises(SolutionError) as raised:
        load_solution(path)
    assert str(raised.value).startswith(f"{path}: {named}: expected")


@pytest.mark.parametrize("version", [1, 2])
def test_an_nlp_arc_of_the_wrong_length_is_refused_at_load(
    tmp_path: Path, version: int, capsys: pytest.CaptureFixture
) -> None:
    """The file loaded and compare crashed (operands could not be broadcast together)."""
    golden = V1_GOLDEN if version == 1 else GOLDEN / "paper_line.npz"
    arrays = _arrays(golden)
    name = "step_arc" if version == 1 else "nlp.arc"
    arrays[name] = arrays[name][:-5]
    path = _savez(tmp_path / "short_arc.npz", arrays)
    with pytest.raises(SolutionError, match=r"nlp\.arc: expected 101 segment ends"):
        load_solution(path)
    assert main(["compare", str(path), str(golden)]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert err.startswith("mwr-opt compare: error: ") and err.count("\n") == 1


# --------------------------------------------------------------------------- file modes


class _Broken(Exception):
    """Raised inside a writer, half way through writing."""


def _broken(*args: object, **keywords: object) -> None:
    raise _Broken


@dataclass(frozen=True)
class Writer:
    """A way mwr-opt writes a file: ``write(path, problem, solution)``, something inside the
    write to break (module or class, attribute) and the other files it leaves beside it."""

    suffix: str
    write: Callable[[Path, Problem, Solution], object]
    inside: tuple[str, str]
    beside: tuple[str, ...] = ()


def _figure(path: Path, problem: Problem, solution: Solution) -> None:
    from matplotlib.figure import Figure

    from mwr_opt.plots import save_figure

    save_figure(Figure(figsize=(1, 1)), path)


def _gif(path: Path, problem: Problem, solution: Solution) -> None:
    from mwr_opt.animate import animate_solution

    animate_solution(solution, problem, path, frames=2, dpi=10)


def _sweep(path: Path, problem: Problem, solution: Solution) -> None:
    from mwr_opt.sweeps import sweep

    sweep(
        problem,
        {"limits.velocity[3]": [0.5]},
        feasibility_only=True,
        executor="serial",
        out=path,
        resume=path.exists(),  # the results file is replaced at the end of a resumed sweep
        force=not path.exists(),  # a journal without results: start over
        progress=False,
    )


def _urdf(path: Path, problem: Problem, solution: Solution) -> None:
    from mwr_opt.urdf import write_urdf

    write_urdf(problem, path)


WRITERS = {
    "solution_json": Writer(
        ".json", lambda p, _, s: s.save(p), ("mwr_opt.solution_files", "solution_to_dict")
    ),
    "solution_npz": Writer(
        ".npz", lambda p, _, s: s.save(p), ("mwr_opt.solution_files", "solution_to_dict")
    ),
    "figure": Writer(".png", _figure, ("matplotlib.figure.Figure", "savefig")),
    "gif": Writer(".gif", _gif, ("matplotlib.animation.PillowWriter", "grab_frame")),
    "sweep_csv": Writer(
        ".csv", _sweep, ("pandas.DataFrame", "to_csv"), beside=("written.csv.jsonl",)
    ),
    "sweep_parquet": Writer(
        ".parquet",
        _sweep,
        ("pandas.DataFrame", "to_parquet"),
        beside=("written.parquet.jsonl",),
    ),
    "urdf": Writer(".urdf", _urdf, ("mwr_opt.urdf", "_write_text")),
}


@contextmanager
def _umask(mask: int) -> Iterator[None]:
    previous = os.umask(mask)
    try:
        yield
    finally:
        os.umask(previous)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def _names(folder: Path) -> set[str]:
    return {path.name for path in folder.iterdir()}


@pytest.mark.parametrize(("mask", "mode"), [(0o022, 0o644), (0o077, 0o600)], ids=["022", "077"])
@pytest.mark.parametrize("name", sorted(WRITERS))
def test_a_new_file_gets_the_mode_of_the_umask(
    tmp_path: Path, paper: Problem, hybrid: Solution, name: str, mask: int, mode: int
) -> None:
    """Every file was 0600 (the temporary file's mode), whatever the umask."""
    writer = WRITERS[name]
    path = tmp_path / f"written{writer.suffix}"
    with _umask(mask):
        writer.write(path, paper, hybrid)
    assert _mode(path) == mode
    assert _names(tmp_path) == {path.name, *writer.beside}


@pytest.mark.parametrize("name", sorted(WRITERS))
def test_a_replaced_file_keeps_its_mode(
    tmp_path: Path, paper: Problem, hybrid: Solution, name: str
) -> None:
    writer = WRITERS[name]
    path = tmp_path / f"written{writer.suffix}"
    writer.write(path, paper, hybrid)
    path.chmod(0o664)
    with _umask(0o077):
        writer.write(path, paper, hybrid)
    assert _mode(path) == 0o664
    assert _names(tmp_path) == {path.name, *writer.beside}


@pytest.mark.parametrize("name", sorted(WRITERS))
def test_a_write_broken_inside_leaves_the_old_file_and_no_temporary(
    tmp_path: Path, paper: Problem, hybrid: Solution, name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    writer = WRITERS[name]
    path = tmp_path / f"written{writer.suffix}"
    writer.write(path, paper, hybrid)
    before = path.read_bytes()
    monkeypatch.setattr(".".join(writer.inside), _broken)
    with pytest.raises(_Broken):
        writer.write(path, paper, hybrid)
    assert _names(tmp_path) == {path.name, *writer.beside}
    assert path.read_bytes() == before
    path.unlink()
    with pytest.raises(_Broken):
        writer.write(path, paper, hybrid)
    assert _names(tmp_path) == set(writer.beside)
