"""Fuzzing of every input a user hands mwr-opt: problem files, ``--set`` expressions,
solution files and the arguments of the public functions.

Each property says that hostile input gives a result or a *named* mwr-opt error
with a one-line message, never a crash, a hang or an exception from a
dependency (numpy, casadi, pinocchio, tomllib, json, zipfile).

The number of examples per property is ``MWR_FUZZ_EXAMPLES`` (default 30, the
CI run); the long run is::

    MWR_FUZZ_EXAMPLES=3000 python -m pytest tests/test_fuzz_inputs.py   # about 5 minutes

docs/reliability.md ("Bad input") lists what is fuzzed and what was found.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import tempfile
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from mwr_opt.cli import main
from mwr_opt.errors import InputError, MwrError, ProblemError
from mwr_opt.ik import IKResult, solve_ik
from mwr_opt.problem import (
    MAX_FILE_BYTES,
    STRATEGIES,
    Geometry,
    Problem,
    load_problem,
    with_values,
)
from mwr_opt.robot import contract_points, contract_tool_rotation, robot_model
from mwr_opt.screw import SpeedInterval, linear_rates, speed_interval
from mwr_opt.solution import Solution, SolutionError, load_solution
from mwr_opt.strategies import plan
from mwr_opt.sweeps import MODES, Parameter, SweepError, parse_assignment

REPO = Path(__file__).resolve().parents[1]
PAPER_FILE = REPO / "problems" / "paper_line.toml"
PAPER_MAPPING: dict[str, Any] = tomllib.loads(PAPER_FILE.read_text(encoding="utf-8"))
PAPER_GEOMETRY = Geometry(a1=0.20, a2=0.40, a3=0.35, d5=0.20)

EXAMPLES = int(os.environ.get("MWR_FUZZ_EXAMPLES", "30"))
"""Examples per property: 30 in CI, e.g. 3000 for the long run."""

FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.filter_too_much,
    ],
)


def _one_line_error(message: str) -> None:
    """A useful message: not empty, one line, no traceback."""
    assert message.strip(), "empty error message"
    assert "\n" not in message.strip(), f"multi-line message: {message!r}"
    assert "Traceback" not in message


# --------------------------------------------------------------------------- TOML writing


def _toml_key(key: str) -> str:
    return json.dumps(key, ensure_ascii=False)


def _toml_value(value: Any) -> str:
    """``value`` as a TOML literal: inline tables and arrays, nan/inf, any int size."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    if isinstance(value, dict):
        items = (f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items())
        return "{" + ", ".join(items) + "}"
    raise TypeError(type(value))


def _toml_document(mapping: dict[str, Any]) -> str:
    """A TOML document: one ``key = value`` line per top-level entry (tables inline)."""
    return "".join(f"{_toml_key(k)} = {_toml_value(v)}\n" for k, v in mapping.items())


def test_toml_writer_round_trips_the_paper_problem():
    assert tomllib.loads(_toml_document(PAPER_MAPPING)) == PAPER_MAPPING


# --------------------------------------------------------------------------- mutations

_FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, -1.0, 1e-300, 1e300, -1e300, 5e-324]),
)
_INTS = st.one_of(
    st.integers(-10, 10),
    st.integers(),
    st.sampled_from([2**63, -(2**63) - 1, 10**400, -(10**400), 10**4000]),
)
_TEXT = st.text(max_size=40)
_SCALARS = st.one_of(st.booleans(), _INTS, _FLOATS, _TEXT)
TOML_VALUES = st.recursive(
    _SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=8),
        st.dictionaries(
            st.one_of(_TEXT, st.sampled_from(["q", "a1", "velocity"])), inner, max_size=4
        ),
    ),
    max_leaves=20,
)


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path into a tree of dicts and lists (the root is ``()``)."""
    found = [prefix]
    if isinstance(node, dict):
        for key, value in node.items():
            found += _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            found += _paths(value, (*prefix, index))
    return found


def _get(node: Any, path: tuple[Any, ...]) -> Any:
    for part in path:
        node = node[part]
    return node


def _set(root: Any, path: tuple[Any, ...], value: Any) -> Any:
    """``root`` with the entry at ``path`` replaced (the root itself when path is ``()``)."""
    if not path:
        return value
    _get(root, path[:-1])[path[-1]] = value
    return root


def _nest(value: Any, depth: int, kind: str) -> Any:
    for _ in range(depth):
        value = [value] if kind == "array" else {"x": value}
    return value


@st.composite
def mutated_mapping(draw: st.DrawFn, base: dict[str, Any]) -> Any:
    """``base`` with 1-3 random mutations at random key paths."""
    data: Any = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        path = draw(st.sampled_from(paths))
        target = _get(data, path)
        kind = draw(
            st.sampled_from(
                ["replace", "delete", "unknown_key", "negate", "zero", "swap", "nest", "huge"]
            )
        )
        if kind == "replace":
            data = _set(data, path, draw(TOML_VALUES))
        elif kind == "delete" and path:
            del _get(data, path[:-1])[path[-1]]
        elif kind == "unknown_key":
            table = target if isinstance(target, dict) else data
            if isinstance(table, dict):
                table[draw(st.one_of(_TEXT, st.sampled_from(["velocity_mix", "a4", "Name"])))] = (
                    draw(TOML_VALUES)
                )
        elif kind in ("negate", "zero", "huge") and isinstance(target, int | float):
            new = {"negate": -target, "zero": 0 * target, "huge": draw(_INTS) * 10**30}[kind]
            data = _set(data, path, new)
        elif kind == "swap" and isinstance(data, dict) and isinstance(data.get("limits"), dict):
            limits = data["limits"]
            if "position_min" in limits and "position_max" in limits:
                limits["position_min"], limits["position_max"] = (
                    limits["position_max"],
                    limits["position_min"],
                )
            if isinstance(limits.get("velocity"), list):
                speed = limits.pop("velocity")
                limits["velocity_min"] = speed
                limits["velocity_max"] = [-v if isinstance(v, int | float) else v for v in speed]
        elif kind == "nest":
            depth = draw(st.sampled_from([1, 2, 10, 100, 200]))
            data = _set(data, path, _nest(target, depth, draw(st.sampled_from(["array", "table"]))))
    return data


@st.composite
def problem_file_bytes(draw: st.DrawFn) -> bytes:
    """A problem file: a mutated paper problem, then perhaps damaged as text or bytes."""
    data = draw(mutated_mapping(PAPER_MAPPING))
    if not isinstance(data, dict):
        data = {"value": data}
    raw = _toml_document(data).encode("utf-8")
    damage = draw(
        st.sampled_from(["none", "none", "flip", "insert", "truncate", "bom", "deep", "big"])
    )
    if damage == "flip" and raw:
        index = draw(st.integers(0, len(raw) - 1))
        raw = raw[:index] + bytes([raw[index] ^ draw(st.integers(1, 255))]) + raw[index + 1 :]
    elif damage == "insert":
        index = draw(st.integers(0, len(raw)))
        junk = draw(
            st.one_of(
                st.binary(min_size=1, max_size=16),
                st.sampled_from([b"\xff\xfe", b"\xc3\x28", b"\xed\xa0\x80", b"\x00", b"\x80"]),
            )
        )
        raw = raw[:index] + junk + raw[index:]
    elif damage == "truncate":
        raw = raw[: draw(st.integers(0, len(raw)))]
    elif damage == "bom":
        raw = b"\xef\xbb\xbf" + raw
    elif damage == "deep":  # nesting up to the size limit
        depth = draw(st.sampled_from([999, 10_000, MAX_FILE_BYTES // 2 - 20]))
        opener, closer = draw(st.sampled_from([(b"[", b"]"), (b"{a=", b"}")]))
        raw += b"deep = " + opener * depth + b"1" + closer * depth + b"\n"
    elif damage == "big":
        raw += b"#" * (MAX_FILE_BYTES + 1 - len(raw) + draw(st.integers(-2, 2))) + b"\n"
    return raw


@pytest.fixture(scope="module")
def fuzz_dir() -> Iterator[Path]:
    """A folder of this module's own: pytest's basetemp folders are deleted by later
    pytest runs (it keeps three), which a long run on a shared machine outlives."""
    with tempfile.TemporaryDirectory(prefix="mwr-fuzz-") as folder:
        yield Path(folder)


def _run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


# --------------------------------------------------------------------------- (1) problem files


@FUZZ
@given(raw=problem_file_bytes())
def test_fuzzed_problem_file_gives_problem_or_problem_error(fuzz_dir, raw):
    path = fuzz_dir / "problem.toml"
    path.write_bytes(raw)
    try:
        problem = load_problem(path)
    except ProblemError as error:
        _one_line_error(str(error))
        assert str(error).startswith(str(path))
        ok = False
    else:
        assert isinstance(problem, Problem)
        ok = True
    code, _, err = _run_cli(["check", str(path)])
    assert code in (0, 1, 2)
    if not ok:
        assert code == 2
    if code == 2:
        assert err.startswith("mwr-opt check: error: ")
        _one_line_error(err)


@FUZZ
@given(data=mutated_mapping(PAPER_MAPPING))
def test_fuzzed_mapping_gives_problem_or_problem_error(data):
    from mwr_opt.problem import problem_from_mapping

    try:
        problem = problem_from_mapping(data)
    except ProblemError as error:
        _one_line_error(str(error))
    else:
        assert isinstance(problem, Problem)


@pytest.mark.parametrize(
    "raw",
    [
        b"",
        b"\xff\xfe\x00",
        b"name = nan\n",
        b"a = " + b"[" * 100_000 + b"]" * 100_000,
        b"a = " + b"{b=" * 50_000 + b"1" + b"}" * 50_000,
        b"x = 1" + b"0" * 5000,
        b"[" + b"a." * 10_000 + b"b]\n",
        b"#" * (MAX_FILE_BYTES + 1),
    ],
    ids=[
        "empty",
        "utf16_bom",
        "nan_name",
        "deep_arrays",
        "deep_tables",
        "int_5000_digits",
        "long_dotted_table",
        "over_limit",
    ],
)
def test_hostile_problem_files(fuzz_dir, raw):
    path = fuzz_dir / "hostile.toml"
    path.write_bytes(raw)
    with pytest.raises(ProblemError) as raised:
        load_problem(path)
    _one_line_error(str(raised.value))
    code, _, err = _run_cli(["check", str(path)])
    assert code == 2
    _one_line_error(err)


# --------------------------------------------------------------------------- (2) --set expressions

_SET_PIECES = st.sampled_from(
    [
        "limits.velocity[3]",
        "planner.step",
        "seam.velocity[0]",
        "planner.weights.vehicle",
        "seam.length",
        "start.q_deg",
        "limits",
        "a..b",
        "x[",
        "[0]",
        "robot.a1[99999999999]",
        "=",
        ":",
        ",",
        "log",
        "LOG",
        '"',
        "'",
        " ",
        "nan",
        "inf",
        "-inf",
        "1e999",
        "0",
        "-1",
        "1",
        "2",
        "0.5",
        "1e-300",
        "99999999999999999999",
        "true",
        "false",
        "track",
        "\x00",
        "é",
        "🙂",
        "\n",
        "[",
        "]",
        "1_000",
        "0x10",
        "+",
        "--",
    ]
)
SET_TEXT = st.one_of(
    st.text(max_size=60),
    st.lists(_SET_PIECES, max_size=12).map("".join),
    st.tuples(_SET_PIECES, st.text(max_size=20)).map(lambda p: f"{p[0]}={p[1]}"),
)


@pytest.fixture(scope="module")
def paper() -> Problem:
    return load_problem(PAPER_FILE)


@FUZZ
@given(
    text=st.one_of(SET_TEXT, st.none(), st.integers(), st.binary(max_size=10)),
    mode=st.one_of(st.sampled_from(MODES), st.text(max_size=8), st.just(None)),
)
def test_fuzzed_set_expression_gives_parameter_or_sweep_error(paper, text, mode):
    try:
        parameter = parse_assignment(text, mode) if mode is not None else parse_assignment(text)
    except SweepError as error:
        _one_line_error(str(error).splitlines()[0])
        return
    assert isinstance(parameter, Parameter)
    for value in parameter.values[:3]:  # what a sweep point does with it
        try:
            assert isinstance(with_values(paper, {parameter.path: value}), Problem)
        except ProblemError as error:
            _one_line_error(str(error))


# --------------------------------------------------------------------------- (3) solution files


@pytest.fixture(scope="module")
def saved(paper, fuzz_dir) -> dict[str, Path]:
    """The paper seam planned with ``hybrid``, saved as .json and .npz."""
    solution = plan(paper, strategy="hybrid")
    return {suffix: solution.save(fuzz_dir / f"golden{suffix}") for suffix in (".json", ".npz")}


JSON_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), _INTS, _FLOATS, _TEXT),
    lambda inner: st.one_of(st.lists(inner, max_size=6), st.dictionaries(_TEXT, inner, max_size=4)),
    max_leaves=12,
)


@st.composite
def edited_json(draw: st.DrawFn, data: dict[str, Any]) -> Any:
    """A solution's JSON tree edited by hand: values replaced, keys deleted, nesting changed."""
    data = copy.deepcopy(data)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(_paths(data)))
        target = _get(data, path)
        kind = draw(st.sampled_from(["replace", "delete", "wrap", "unwrap", "add"]))
        if kind == "replace":
            data = _set(data, path, draw(JSON_VALUES))
        elif kind == "delete" and path:
            del _get(data, path[:-1])[path[-1]]
        elif kind == "wrap":
            data = _set(data, path, [target])
        elif kind == "unwrap" and isinstance(target, list) and target:
            data = _set(data, path, target[0])
        elif kind == "add" and isinstance(target, dict):
            target[draw(_TEXT)] = draw(JSON_VALUES)
    return data


def _check_solution_file(path: Path, golden: Path) -> None:
    """load_solution gives a Solution or SolutionError; compare exits 0, 1 or (invalid) 2."""
    try:
        solution = load_solution(path)
    except SolutionError as error:
        _one_line_error(" ".join(str(error).split()))
        valid = False
    else:
        assert isinstance(solution, Solution)
        valid = True
    code, _, err = _run_cli(["compare", str(path), str(golden)])
    if valid:
        assert code in (0, 1), err
    else:
        assert code == 2
        assert err.startswith("mwr-opt compare: error: ")
        _one_line_error(err)


@st.composite
def damaged_bytes(draw: st.DrawFn, raw: bytes) -> bytes:
    kind = draw(st.sampled_from(["flip", "truncate", "insert", "flips"]))
    if kind == "truncate":
        return raw[: draw(st.integers(0, len(raw) - 1))]
    if kind == "insert":
        index = draw(st.integers(0, len(raw)))
        return raw[:index] + draw(st.binary(min_size=1, max_size=32)) + raw[index:]
    data = bytearray(raw)
    for _ in range(draw(st.integers(1, 1 if kind == "flip" else 20))):
        index = draw(st.integers(0, len(data) - 1))
        data[index] ^= draw(st.integers(1, 255))
    return bytes(data)


@FUZZ
@given(data=st.data(), suffix=st.sampled_from([".json", ".npz"]))
def test_damaged_solution_bytes(saved, fuzz_dir, data, suffix):
    raw = data.draw(damaged_bytes(saved[suffix].read_bytes()))
    path = fuzz_dir / f"damaged{suffix}"
    path.write_bytes(raw)
    _check_solution_file(path, saved[suffix])


@FUZZ
@given(data=st.data())
def test_hand_edited_solution_json(saved, fuzz_dir, data):
    tree = json.loads(saved[".json"].read_text(encoding="utf-8"))
    edited = data.draw(edited_json(tree))
    path = fuzz_dir / "edited.json"
    path.write_text(json.dumps(edited), encoding="utf-8")  # NaN/Infinity literals included
    _check_solution_file(path, saved[".json"])


_NPZ_ARRAYS = st.one_of(
    hnp.arrays(
        st.sampled_from([np.float64, np.int8, np.int64, np.bool_, np.complex128, np.float32]),
        hnp.array_shapes(min_dims=0, max_dims=3, max_side=8),
    ),
    hnp.arrays(hnp.unicode_string_dtypes(max_len=4), hnp.array_shapes(max_dims=2, max_side=4)),
    st.just(np.array([{"a": 1}, None], dtype=object)),
    st.just(np.array(b"raw bytes")),
    st.just(np.zeros(3, dtype="datetime64[s]")),
)


@FUZZ
@given(data=st.data())
def test_edited_solution_npz(saved, fuzz_dir, data):
    with np.load(saved[".npz"], allow_pickle=False) as archive:
        arrays = {name: archive[name] for name in archive.files}
    header = json.loads(str(arrays["header"]))
    kind = data.draw(st.sampled_from(["header", "array", "extra", "pickled_header", "drop"]))
    if kind == "header":
        arrays["header"] = np.array(json.dumps(data.draw(edited_json(header))))
    elif kind == "array":
        name = data.draw(st.sampled_from(sorted(arrays)))
        arrays[name] = data.draw(_NPZ_ARRAYS)
    elif kind == "extra":  # an array named like a header field
        name = data.draw(st.sampled_from([*sorted(header), "x"]))
        arrays[name] = data.draw(_NPZ_ARRAYS)
    elif kind == "pickled_header":
        arrays["header"] = np.array([header], dtype=object)
    else:
        del arrays[data.draw(st.sampled_from(sorted(arrays)))]
    path = fuzz_dir / "edited.npz"
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)  # object arrays are pickled: load_solution must refuse them
    _check_solution_file(path, saved[".npz"])


def _edited(saved: dict[str, Path], fuzz_dir: Path, suffix: str, edit: Any) -> Path:
    """A copy of the saved solution with ``edit(tree_or_arrays)`` applied."""
    path = fuzz_dir / f"known{suffix}"
    if suffix == ".json":
        tree = json.loads(saved[".json"].read_text(encoding="utf-8"))
        edit(tree)
        path.write_text(json.dumps(tree), encoding="utf-8")
        return path
    with np.load(saved[".npz"], allow_pickle=False) as archive:
        arrays = {name: archive[name] for name in archive.files}
    edit(arrays)
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)
    return path


def _set_stats(name: str, value: Any) -> Any:
    return lambda tree: tree["stats"].__setitem__(name, value)


SCHEMA_GAPS = {
    "S1_npz_header_not_object": (".npz", lambda a: a.__setitem__("header", np.array("null"))),
    "S2_npz_array_shadows_header": (
        ".npz",
        lambda a: a.__setitem__("format_version", np.array([1, 2])),
    ),
    "S3_margin_huge_int": (".json", _set_stats("position_margin", [10**400] * 6)),
    "S4_ik_calls_text": (".json", _set_stats("ik_calls", "many")),
    "S5_stats_duration_text": (".json", _set_stats("duration_s", "long")),
    "S6_velocity_margin_short": (".json", _set_stats("velocity_margin", [0.0])),
    "S7_npz_array_header_damaged": (".npz", None),
    "S8_npz_complex_q": (".npz", lambda a: a.__setitem__("q", a["q"] * (1 + 1j))),
}


@pytest.mark.parametrize("gap", sorted(SCHEMA_GAPS))
def test_solution_schema_gaps_are_named_errors(saved, fuzz_dir, gap):
    suffix, edit = SCHEMA_GAPS[gap]
    if edit is None:  # S7: a '{' of the .npy header in the archive replaced by a newline
        # (in the archive stored as np.savez writes it: the writer deflates its members)
        raw = _edited(saved, fuzz_dir, ".npz", lambda arrays: None).read_bytes()
        start = raw.index(b"{'descr'")
        path = fuzz_dir / "known_header.npz"
        path.write_bytes(raw[:start] + b"\n" + raw[start + 1 :])
    else:
        path = _edited(saved, fuzz_dir, suffix, edit)
    with pytest.raises(SolutionError):
        load_solution(path)


def test_pickled_npz_is_refused_without_unpickling(fuzz_dir):
    with open(fuzz_dir / "evil.npz", "wb") as handle:
        np.savez(handle, header=np.array([Exploding()], dtype=object))
    Exploding.unpickled = False
    with pytest.raises(SolutionError, match="pickles are never read"):
        load_solution(fuzz_dir / "evil.npz")
    assert not Exploding.unpickled


class Exploding:
    """Records being unpickled: load_solution must never unpickle."""

    unpickled = False

    def __reduce__(self) -> tuple[Any, ...]:
        return (_mark_unpickled, ())


def _mark_unpickled() -> None:
    Exploding.unpickled = True


# --------------------------------------------------------------------------- (4) API arguments

_FINITE = st.floats(-10.0, 10.0)
_ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)


def _vectors(length: int) -> st.SearchStrategy[Any]:
    """Good and bad vectors: right and wrong shapes, NaN/inf, text, objects, ragged lists."""
    return st.one_of(
        st.lists(_FINITE, min_size=length, max_size=length).map(np.array),
        hnp.arrays(np.float64, st.just((length,)), elements=_ANY_FLOAT),
        hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=3, max_side=7)),
        st.lists(st.one_of(_ANY_FLOAT, _TEXT, st.none(), _INTS), max_size=length + 1),
        st.sampled_from(["abc", None, object(), {"q": 1}, 1j, [[1.0], [1.0, 2.0]], [1j] * length]),
    )


def _named_or_result(call: Any, result_type: type) -> Any:
    """``call()``'s result of ``result_type``, or None after a named mwr-opt error."""
    try:
        result = call()
    except MwrError as error:
        _one_line_error(str(error))
        return None
    assert isinstance(result, result_type)
    return result


GEOMETRIES = st.one_of(
    st.just(PAPER_GEOMETRY),
    st.builds(
        Geometry,
        a1=_ANY_FLOAT,
        a2=_ANY_FLOAT,
        a3=_ANY_FLOAT,
        d5=_ANY_FLOAT,
        base_offset=st.one_of(st.tuples(_ANY_FLOAT, _ANY_FLOAT, _ANY_FLOAT), st.just([0, 0, 0])),
    ),
    st.sampled_from([None, "paper", 3.0]),
)


@FUZZ
@given(
    geometry=GEOMETRIES,
    q=_vectors(6),
    velocity=_vectors(3),
    tolerance=st.one_of(st.just(1e-6), _ANY_FLOAT, st.sampled_from([None, "1e-6", True])),
)
def test_linear_rates_arguments(geometry, q, velocity, tolerance):
    rates = _named_or_result(lambda: linear_rates(geometry, q, velocity, tolerance), np.ndarray)
    if rates is not None:
        assert rates.shape == (6,)
        assert np.all(np.isfinite(rates))


@FUZZ
@given(geometry=GEOMETRIES, q=_vectors(6), direction=_vectors(3), low=_vectors(6), high=_vectors(6))
def test_speed_interval_arguments(geometry, q, direction, low, high):
    interval = _named_or_result(
        lambda: speed_interval(geometry, q, direction, low, high), SpeedInterval
    )
    if interval is not None:
        assert not (math.isnan(interval.lower) or math.isnan(interval.upper))


_START = load_problem(PAPER_FILE).start_q
_ROTATION = contract_tool_rotation(_START)
_POSITION = contract_points(PAPER_GEOMETRY, _START)["tcp"]


@FUZZ
@given(
    geometry=GEOMETRIES,
    position=st.one_of(st.just(_POSITION), _vectors(3)),
    rotation=st.one_of(
        st.just(_ROTATION),
        hnp.arrays(np.float64, st.just((3, 3)), elements=_ANY_FLOAT),
        hnp.arrays(np.float64, hnp.array_shapes(max_dims=3, max_side=4)),
        st.sampled_from([None, "R", [[1, 0, 0], [0, 1]]]),
    ),
    seed=st.one_of(st.just(_START), _vectors(6)),
    y=st.one_of(st.none(), _ANY_FLOAT, st.just("0")),
    tolerance=st.one_of(st.just(1e-10), _ANY_FLOAT, st.just(None)),
    max_iterations=st.one_of(st.just(20), st.integers(-5, 50), st.sampled_from([2.5, "20", None])),
    limits=st.sampled_from([None, "limits", load_problem(PAPER_FILE).limits]),
)
def test_solve_ik_arguments(
    geometry, position, rotation, seed, y, tolerance, max_iterations, limits
):
    result = _named_or_result(
        lambda: solve_ik(
            geometry,
            position,
            rotation,
            seed,
            y=y,
            limits=limits,
            tolerance=tolerance,
            max_iterations=max_iterations,
        ),
        IKResult,
    )
    if result is not None:
        assert result.q.shape == (6,)


@FUZZ
@given(q=_vectors(6), geometry=GEOMETRIES)
def test_contract_points_and_robot_model_arguments(q, geometry):
    points = _named_or_result(lambda: contract_points(geometry, q), dict)
    if points is not None:
        assert points["tcp"].shape[-1] == 3
    _named_or_result(lambda: robot_model(geometry), object)


@FUZZ
@given(
    strategy=st.one_of(
        _TEXT.filter(lambda text: text not in STRATEGIES),
        _INTS,
        st.sampled_from([[], {}, b"ik", ("ik",), object(), np.array(["ik", "ik"]), np.array(1)]),
    ),
    objective=st.one_of(st.none(), _TEXT, st.sampled_from([[], np.array(["track", "x"])])),
)
def test_plan_rejects_bad_strategy(paper, strategy, objective):
    with pytest.raises(ProblemError) as raised:
        plan(paper, strategy=strategy, objective=objective)
    _one_line_error(str(raised.value))


@pytest.mark.parametrize("problem", [None, "problems/paper_line.toml", PAPER_MAPPING, 1])
def test_plan_rejects_a_non_problem(problem):
    with pytest.raises(InputError, match=r"argument problem: expected a mwr_opt\.problem\.Problem"):
        plan(problem, strategy="ik")


@pytest.mark.parametrize("progress", [3, "bar", [print]])
def test_plan_rejects_a_non_callable_progress(paper, progress):
    with pytest.raises(InputError, match="argument progress"):
        plan(paper, strategy="ik", progress=progress)


def test_input_error_is_a_named_value_error():
    error = InputError("q", [1.0], "an array of shape (6,) of finite numbers", "shape (1,)")
    assert isinstance(error, MwrError)
    assert isinstance(error, ValueError)
    assert (error.argument, error.given) == ("q", "shape (1,)")
    assert (
        str(error)
        == "argument q: expected an array of shape (6,) of finite numbers, got shape (1,)"
    )


def test_valid_arguments_are_unchanged(paper):
    """The validation does not touch good input: the start rates and IK as before."""
    rates = linear_rates(paper.geometry, paper.start_q, paper.seam.velocity)
    assert rates.shape == (6,)
    result = solve_ik(paper.geometry, _POSITION, _ROTATION, paper.start_q)
    assert result.found


@pytest.mark.parametrize(
    ("path", "value"),
    [
        (("robot", "a1"), 10**5000),  # repr() of this int raises ValueError
        (("limits", "jerk"), [[[[[[[[[[1.0]]]]]]]]]] * 6),
        (("seam",), {"x": {"x": {"x": {"x": {"x": {"x": {"x": {}}}}}}}}),
    ],
    ids=["int_5001_digits", "nested_jerk", "nested_seam"],
)
def test_error_messages_survive_huge_and_deep_values(path, value):
    from mwr_opt.problem import problem_from_mapping

    data = copy.deepcopy(PAPER_MAPPING)
    _set(data, path, value)
    with pytest.raises(ProblemError) as raised:
        problem_from_mapping(data)
    _one_line_error(str(raised.value))
    assert len(str(raised.value)) < 400


@pytest.mark.parametrize(
    "q",
    [[np.inf] * 6, [0.0, np.inf, -0.5, 1.0, 0.5, 0.0], [0.0, 0.2, -0.5, -np.inf, 0.5, 0.0]],
    ids=["all_inf", "theta1_inf", "theta3_inf"],
)
def test_linear_rates_inf_configuration_is_an_input_error(q):
    """Found by the long run: math.cos(inf) raised ValueError in the singularity check."""
    with pytest.raises(InputError, match=r"argument q: .* got -?inf at index"):
        linear_rates(PAPER_GEOMETRY, q, [0.001, 0.0, 0.0])
