"""Tests of mwr_opt.problem: the bundled paper problem, the mapping API and the broken files.

Every file in tests/data/broken/ is broken in one way; its first line says which key the
error must name (``# expect: limits.velocity[3]``).
"""

from __future__ import annotations

import copy
import json
import math
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mwr_opt.errors import ProblemError, SingularityError
from mwr_opt.problem import (
    MAX_FILE_BYTES,
    OBJECTIVES,
    STRATEGIES,
    PlannerSettings,
    Problem,
    load_problem,
    problem_from_mapping,
    with_values,
)

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "problems" / "paper_line.toml"
BROKEN = sorted((ROOT / "tests" / "data" / "broken").glob("*.toml"))

ARRAY_FIELDS = (
    "limits.velocity_min",
    "limits.velocity_max",
    "limits.acceleration",
    "limits.jerk",
    "limits.position_min",
    "limits.position_max",
    "start_q",
    "seam.velocity",
)
TABLE_KEYS = {
    "": ("name", "description", "robot", "limits", "start", "seam", "planner"),
    "robot": ("a1", "a2", "a3", "d5", "base_offset"),
    "limits": (
        "velocity",
        "velocity_min",
        "velocity_max",
        "acceleration",
        "jerk",
        "position_min",
        "position_max",
    ),
    "start": ("q", "q_deg"),
    "seam": ("velocity", "duration", "length"),
    "planner": (
        "strategy",
        "step",
        "error_threshold",
        "max_step_angle",
        "servo_period",
        "objective",
    ),
}
OPTIONAL_KEYS = {"robot.base_offset", "planner", *(f"planner.{k}" for k in TABLE_KEYS["planner"])}
STRING_KEYS = {"name", "description", "planner.strategy", "planner.objective"}
POSITIVE_KEYS = {
    "robot.a1", "robot.a2", "robot.a3", "robot.d5", "seam.duration",
    "planner.step", "planner.error_threshold", "planner.max_step_angle", "planner.servo_period",
    *(f"limits.{name}[{i}]" for name in ("velocity", "acceleration", "jerk") for i in range(6)),
}  # fmt: skip


@pytest.fixture(scope="module")
def paper_mapping() -> dict:
    """problems/paper_line.toml parsed by tomllib (shared: deep-copy before changing it)."""
    with PAPER.open("rb") as stream:
        return tomllib.load(stream)


def _key_text(path: tuple) -> str:
    """("limits", "velocity", 3) -> "limits.velocity[3]"."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text


def _nodes(value: object, path: tuple = ()) -> list[tuple]:
    """Paths of every table, array and value below ``value`` (not the root itself)."""
    if isinstance(value, dict):
        children = value.items()
    elif isinstance(value, list):
        children = enumerate(value)
    else:
        return []
    found = []
    for part, child in children:
        found.append((*path, part))
        found += _nodes(child, (*path, part))
    return found


def _replaced(mapping: dict, path: tuple, value: object) -> dict:
    """A deep copy of ``mapping`` with the entry at ``path`` set to ``value``."""
    data = copy.deepcopy(mapping)
    parent = data
    for part in path[:-1]:
        parent = parent[part]
    parent[path[-1]] = value
    return data


def _get(obj: object, dotted: str) -> object:
    for name in dotted.split("."):
        obj = getattr(obj, name)
    return obj


def _assert_one_line_naming(error: ProblemError, key: str, source: str = "<mapping>") -> None:
    message = str(error)
    assert len(message.splitlines()) == 1, message
    assert error.key == key, message
    assert message.startswith(f"{source}: {key} = "), message


def _expected_key(path: Path) -> str:
    first = path.read_bytes().split(b"\n", 1)[0].decode()
    assert first.startswith("# expect: "), f"{path.name}: first line must be '# expect: KEY'"
    return first.removeprefix("# expect: ").strip()


def _toml_value(value: object) -> str:
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    return repr(value)


def _dump_toml(mapping: dict) -> str:
    """Minimal TOML writer for problem mappings (top-level values, then one level of tables)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in mapping.items() if not isinstance(v, dict)]
    for name, table in mapping.items():
        if isinstance(table, dict):
            lines += ["", f"[{name}]", *(f"{k} = {_toml_value(v)}" for k, v in table.items())]
    return "\n".join(lines) + "\n"


NODES = _nodes(tomllib.loads(PAPER.read_text(encoding="utf-8")))
"""Paths of every table, array and value of the paper problem, e.g. ("limits", "velocity", 3)."""
KEYS = [_key_text(path) for path in NODES if not isinstance(path[-1], int) and len(path) <= 2]
NON_STRING_NODES = [path for path in NODES if _key_text(path) not in STRING_KEYS]
STRING_NODES = [path for path in NODES if _key_text(path) in STRING_KEYS]


# --- the bundled paper problem -------------------------------------------------------------


def test_paper_problem_has_the_values_of_its_file(paper_mapping: dict) -> None:
    problem = load_problem(PAPER)
    robot, limits = paper_mapping["robot"], paper_mapping["limits"]
    assert problem.name == paper_mapping["name"] == "paper_line"
    assert problem.description == paper_mapping["description"]
    assert (problem.geometry.a1, problem.geometry.a2, problem.geometry.a3, problem.geometry.d5) == (
        robot["a1"], robot["a2"], robot["a3"], robot["d5"],
    )  # fmt: skip
    assert problem.geometry.base_offset == tuple(robot["base_offset"])
    np.testing.assert_array_equal(problem.limits.velocity_max, limits["velocity"])
    np.testing.assert_array_equal(problem.limits.velocity_min, -np.array(limits["velocity"]))
    for name in ("acceleration", "jerk", "position_min", "position_max"):
        np.testing.assert_array_equal(getattr(problem.limits, name), limits[name], err_msg=name)
    np.testing.assert_array_equal(problem.start_q, paper_mapping["start"]["q"])
    np.testing.assert_array_equal(problem.seam.velocity, paper_mapping["seam"]["velocity"])
    assert problem.seam.duration == paper_mapping["seam"]["duration"]
    assert problem.planner == PlannerSettings(**paper_mapping["planner"])


def test_paper_problem_is_the_paper_simulation() -> None:
    problem = load_problem(PAPER)
    assert (problem.geometry.a1, problem.geometry.a2, problem.geometry.a3, problem.geometry.d5) == (
        0.20, 0.40, 0.35, 0.20,
    )  # fmt: skip
    assert "ASSUMED" in problem.description
    np.testing.assert_allclose(problem.start_q, [0, 0, -math.pi / 3, math.pi / 3, 0, 0])
    np.testing.assert_allclose(problem.seam.direction, [1.0, 0.0, 0.0])
    assert problem.seam.speed == pytest.approx(1e-3)
    assert problem.seam.length == pytest.approx(0.05)
    assert problem.planner.error_threshold == pytest.approx(5e-6)
    assert problem.planner.strategy == "optimal"


@pytest.mark.parametrize("path", [PAPER, str(PAPER)], ids=["Path", "str"])
def test_source_is_the_path_as_a_string(path: str | Path) -> None:
    assert load_problem(path).source == str(path)


@pytest.mark.parametrize("name", ARRAY_FIELDS)
def test_arrays_are_read_only(name: str) -> None:
    array = _get(load_problem(PAPER), name)
    assert isinstance(array, np.ndarray) and array.dtype == float
    assert not array.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        array[0] = 1.0


def test_base_offset_is_a_tuple_of_floats(paper_mapping: dict) -> None:
    data = _replaced(paper_mapping, ("robot", "base_offset"), [1, 0.5, -2])
    offset = problem_from_mapping(data).geometry.base_offset
    assert offset == (1.0, 0.5, -2.0)
    assert isinstance(offset, tuple) and all(type(value) is float for value in offset)


# --- alternative forms ---------------------------------------------------------------------


def test_q_deg_is_converted_to_radians_except_the_vehicle(paper_mapping: dict) -> None:
    q_deg = [0.25, 10.0, -60.0, 60.0, 20.0, -30.0]
    data = _replaced(paper_mapping, ("start",), {"q_deg": q_deg})
    q = problem_from_mapping(data).start_q
    assert q[0] == 0.25
    np.testing.assert_allclose(q[1:], np.deg2rad(q_deg[1:]), rtol=1e-15, atol=0)


@pytest.mark.parametrize(
    ("velocity", "length", "duration"),
    [([0.0, 0.002, 0.0], 0.05, 25.0), ([0.003, 0.0, -0.004], 0.05, 10.0)],
)
def test_seam_length_gives_duration(
    paper_mapping: dict, velocity: list, length: float, duration: float
) -> None:
    data = _replaced(paper_mapping, ("seam",), {"velocity": velocity, "length": length})
    seam = problem_from_mapping(data).seam
    assert seam.duration == pytest.approx(duration, rel=1e-12)
    assert seam.length == pytest.approx(length, rel=1e-12)


def test_asymmetric_velocity_bounds_load(paper_mapping: dict) -> None:
    low = [0.001, -0.5, -0.4, -0.3, 0.1, -0.1]  # vehicle drives forwards only; θ4 too
    high = [0.05, -0.1, 0.5, 0.3, 0.4, 0.2]
    limits = dict(paper_mapping["limits"], velocity_min=low, velocity_max=high)
    del limits["velocity"]
    problem = problem_from_mapping(_replaced(paper_mapping, ("limits",), limits))
    np.testing.assert_array_equal(problem.limits.velocity_min, low)
    np.testing.assert_array_equal(problem.limits.velocity_max, high)


def test_missing_planner_gives_defaults(paper_mapping: dict) -> None:
    data = copy.deepcopy(paper_mapping)
    del data["planner"]
    planner = problem_from_mapping(data).planner
    assert planner == PlannerSettings()
    assert (planner.strategy, planner.step, planner.error_threshold) == ("optimal", 0.1, 5e-6)
    assert (planner.servo_period, planner.objective) == (1e-3, "track")


def test_partial_planner_keeps_other_defaults(paper_mapping: dict) -> None:
    data = _replaced(paper_mapping, ("planner",), {"objective": "min_time", "step": 1})
    planner = problem_from_mapping(data).planner
    assert planner == PlannerSettings(objective="min_time", step=1.0)
    assert type(planner.step) is float


def test_missing_base_offset_defaults_to_zero(paper_mapping: dict) -> None:
    data = copy.deepcopy(paper_mapping)
    del data["robot"]["base_offset"]
    assert problem_from_mapping(data).geometry.base_offset == (0.0, 0.0, 0.0)


def test_integers_are_accepted_as_floats(paper_mapping: dict) -> None:
    data = _replaced(paper_mapping, ("robot", "a2"), 1)
    data["seam"]["duration"] = 20
    problem = problem_from_mapping(data)
    assert type(problem.geometry.a2) is float and problem.geometry.a2 == 1.0
    assert type(problem.seam.duration) is float and problem.seam.duration == 20.0


def test_numpy_arrays_are_accepted_in_a_mapping(paper_mapping: dict) -> None:
    velocity = np.array([0.1, 1.0, 1.0, 1.0, 1.0, 1.0])
    data = _replaced(paper_mapping, ("limits", "velocity"), velocity)
    np.testing.assert_array_equal(problem_from_mapping(data).limits.velocity_max, velocity)


def test_mapping_source_is_kept(paper_mapping: dict) -> None:
    assert problem_from_mapping(copy.deepcopy(paper_mapping)).source == "<mapping>"
    problem = problem_from_mapping(copy.deepcopy(paper_mapping), source="sweep #3")
    assert isinstance(problem, Problem) and problem.source == "sweep #3"


def test_variant_file_loads(tmp_path: Path, paper_mapping: dict) -> None:
    data = copy.deepcopy(paper_mapping)
    del data["planner"]
    data["start"] = {"q_deg": [0.0, 0.0, -60.0, 60.0, 0.0, 0.0]}
    data["seam"] = {"velocity": [0.001, 0.0, 0.0], "length": 0.05}
    text = _dump_toml(data)
    assert tomllib.loads(text) == data  # the test's writer is faithful
    path = tmp_path / "variant.toml"
    path.write_text(text, encoding="utf-8")
    problem = load_problem(path)
    np.testing.assert_allclose(problem.start_q, paper_mapping["start"]["q"], rtol=1e-15)
    assert problem.seam.duration == pytest.approx(50.0, rel=1e-12)
    assert problem.planner == PlannerSettings()


def test_byte_order_mark_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + PAPER.read_bytes())
    assert load_problem(path).name == "paper_line"


# --- the broken files ----------------------------------------------------------------------


def test_there_are_enough_broken_files() -> None:
    assert len(BROKEN) >= 12


@pytest.mark.parametrize("path", BROKEN, ids=[path.stem for path in BROKEN])
def test_broken_file_names_its_key(path: Path) -> None:
    key = _expected_key(path)
    with pytest.raises(ProblemError) as caught:
        load_problem(path)
    assert caught.value.source == str(path)
    _assert_one_line_naming(caught.value, key, source=str(path))


def test_broken_files_are_broken_in_distinct_ways() -> None:
    found = {}
    for path in BROKEN:
        with pytest.raises(ProblemError) as caught:
            load_problem(path)
        found[path.stem] = (caught.value.key, caught.value.expected)
    assert len(set(found.values())) == len(found), found


# --- file-level errors ---------------------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nowhere.toml"
    with pytest.raises(ProblemError, match="not found") as caught:
        load_problem(path)
    _assert_one_line_naming(caught.value, "<file>", source=str(path))


def test_directory_is_not_a_problem_file(tmp_path: Path) -> None:
    with pytest.raises(ProblemError, match="a folder, not a file") as caught:
        load_problem(tmp_path)
    _assert_one_line_naming(caught.value, "<file>", source=str(tmp_path))


@pytest.mark.parametrize("not_a_path", [3, None, 2.5, b"\x00"])
def test_not_a_path(not_a_path: object) -> None:
    with pytest.raises(ProblemError) as caught:
        load_problem(not_a_path)  # type: ignore[arg-type]
    assert caught.value.key == "<file>"


def test_oversized_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "big.toml"
    text = PAPER.read_bytes()
    path.write_bytes(text + b"#" * (MAX_FILE_BYTES - len(text)) + b"\n")
    with pytest.raises(ProblemError, match=f"more than the {MAX_FILE_BYTES} accepted") as caught:
        load_problem(path)
    _assert_one_line_naming(caught.value, "<file>", source=str(path))


def test_file_of_exactly_the_maximum_size_loads(tmp_path: Path) -> None:
    path = tmp_path / "full.toml"
    text = PAPER.read_bytes()
    path.write_bytes(text + b"#" * (MAX_FILE_BYTES - len(text) - 1) + b"\n")
    assert path.stat().st_size == MAX_FILE_BYTES
    assert load_problem(path).name == "paper_line"


def test_toml_error_gives_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\ndescription = 3 3\n', encoding="utf-8")
    with pytest.raises(ProblemError, match=r"line 2, column \d+") as caught:
        load_problem(path)
    assert caught.value.value == "description = 3 3"


@pytest.mark.parametrize(
    "text",
    ["a1 = 1" + "0" * 5000, "q = " + "[" * 3000 + "]" * 3000],
    ids=["integer-literal-too-long", "nested-too-deeply"],
)
def test_pathological_toml_is_a_problem_error(tmp_path: Path, text: str) -> None:
    path = tmp_path / "odd.toml"
    path.write_text(text + "\n", encoding="utf-8")
    with pytest.raises(ProblemError) as caught:
        load_problem(path)
    _assert_one_line_naming(caught.value, "<file>", source=str(path))


# --- specific messages ---------------------------------------------------------------------


def test_unknown_key_suggests_the_closest(paper_mapping: dict) -> None:
    data = copy.deepcopy(paper_mapping)
    data["limits"]["velocty"] = data["limits"].pop("velocity")
    with pytest.raises(ProblemError, match=r"did you mean 'velocity'\?") as caught:
        problem_from_mapping(data)
    _assert_one_line_naming(caught.value, "limits.velocty")
    assert caught.value.expected.startswith("a known key, one of: velocity, velocity_min")


def test_unknown_strategy_lists_the_choices(paper_mapping: dict) -> None:
    data = _replaced(paper_mapping, ("planner", "strategy"), "scre")
    with pytest.raises(ProblemError, match=r"did you mean 'screw'\?") as caught:
        problem_from_mapping(data)
    assert all(repr(choice) in caught.value.expected for choice in STRATEGIES)


def test_min_not_below_max_says_the_max(paper_mapping: dict) -> None:
    data = _replaced(paper_mapping, ("limits", "position_max", 4), -2.7)
    with pytest.raises(ProblemError, match=r"limits\.position_max\[4\] = -2\.7") as caught:
        problem_from_mapping(data)
    _assert_one_line_naming(caught.value, "limits.position_min[4]")
    assert caught.value.value == -2.6


def test_start_outside_limits_says_the_interval(paper_mapping: dict) -> None:
    data = _replaced(paper_mapping, ("start", "q", 0), 5.5)
    with pytest.raises(ProblemError, match=r"\[-5\.0, 5\.0\] m") as caught:
        problem_from_mapping(data)
    _assert_one_line_naming(caught.value, "start.q[0]")


def test_start_outside_limits_in_degrees_names_q_deg(paper_mapping: dict) -> None:
    data = _replaced(paper_mapping, ("start",), {"q_deg": [0.0, 0.0, -60.0, 160.0, 0.0, 0.0]})
    with pytest.raises(ProblemError, match=r"\[-148\.969, 148\.969\] deg") as caught:
        problem_from_mapping(data)
    _assert_one_line_naming(caught.value, "start.q_deg[3]")


def test_singular_start_is_a_problem_error(paper_mapping: dict) -> None:
    data = _replaced(paper_mapping, ("start", "q", 1), math.pi / 2)  # cos θ1 = 0
    with pytest.raises(ProblemError, match="cos θ1") as caught:
        problem_from_mapping(data)
    _assert_one_line_naming(caught.value, "start.q")
    assert isinstance(caught.value.__cause__, SingularityError)


def test_missing_key_has_value_none(paper_mapping: dict) -> None:
    data = copy.deepcopy(paper_mapping)
    del data["limits"]["jerk"]
    with pytest.raises(ProblemError, match="required") as caught:
        problem_from_mapping(data)
    _assert_one_line_naming(caught.value, "limits.jerk")
    assert caught.value.value is None


@pytest.mark.parametrize("root", [None, [], "paper", 3])
def test_root_that_is_not_a_table(root: object) -> None:
    with pytest.raises(ProblemError) as caught:
        problem_from_mapping(root)  # type: ignore[arg-type]
    _assert_one_line_naming(caught.value, "<root>")


CORRUPTIONS = [
    (("limits", "velocity", 3), "fast"),
    (("limits", "jerk", 0), math.nan),
    (("limits", "acceleration", 5), -math.inf),
    (("robot", "a1"), True),
    (("robot", "base_offset", 1), math.inf),
    (("start", "q", 4), None),
    (("seam", "velocity", 2), [0.0]),
    (("seam", "duration"), -50.0),
    (("planner", "servo_period"), 0),
    (("planner", "objective"), "fastest"),
    (("name",), 7),
    (("limits", "position_max"), [5.0] * 7),
    (("robot", "d5"), 10**400),
]


@pytest.mark.parametrize(
    ("path", "value"), CORRUPTIONS, ids=[_key_text(path) for path, _ in CORRUPTIONS]
)
def test_single_corrupted_value_names_its_key(
    paper_mapping: dict, path: tuple, value: object
) -> None:
    with pytest.raises(ProblemError) as caught:
        problem_from_mapping(_replaced(paper_mapping, path, value))
    _assert_one_line_naming(caught.value, _key_text(path))


@pytest.mark.parametrize("dotted", KEYS)
def test_deleting_a_key(paper_mapping: dict, dotted: str) -> None:
    """Required keys are named when missing; optional ones fall back to defaults."""
    path = tuple(dotted.split("."))
    data = copy.deepcopy(paper_mapping)
    del (data if len(path) == 1 else data[path[0]])[path[-1]]
    if dotted in OPTIONAL_KEYS:
        assert isinstance(problem_from_mapping(data), Problem)
        return
    with pytest.raises(ProblemError, match=r"\(required\)$") as caught:
        problem_from_mapping(data)
    _assert_one_line_naming(caught.value, dotted)
    assert caught.value.value is None


# --- properties of the mapping API ---------------------------------------------------------


_not_a_number = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=20),
    st.sampled_from([math.nan, math.inf, -math.inf, 10**400, -(10**400)]),
    st.lists(st.text(max_size=5), max_size=7),
    st.lists(st.lists(st.floats(allow_nan=False), max_size=2), min_size=1, max_size=7),
    st.dictionaries(st.text(max_size=8).map(lambda key: "zz" + key), st.integers(), min_size=1),
)
_not_a_choice = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.floats(),
    st.lists(st.sampled_from(STRATEGIES + OBJECTIVES), max_size=3),
    st.text(max_size=20).filter(lambda text: text not in STRATEGIES + OBJECTIVES),
)
_anything = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=10),
    lambda children: (
        st.lists(children, max_size=7) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=20,
)


def _is_at_or_below(found: str, key: str) -> bool:
    return found == key or found.startswith((f"{key}.", f"{key}["))


@settings(deadline=None)
@given(path=st.sampled_from(NON_STRING_NODES), value=_not_a_number)
def test_wrong_type_nan_or_inf_is_a_problem_error_at_that_key(
    paper_mapping: dict, path: tuple, value: object
) -> None:
    with pytest.raises(ProblemError) as caught:
        problem_from_mapping(_replaced(paper_mapping, path, value))
    assert _is_at_or_below(caught.value.key, _key_text(path)), str(caught.value)
    assert len(str(caught.value).splitlines()) == 1


@settings(deadline=None)
@given(path=st.sampled_from(STRING_NODES), value=_not_a_choice)
def test_wrong_string_is_a_problem_error_at_that_key(
    paper_mapping: dict, path: tuple, value: object
) -> None:
    key = _key_text(path)
    if key == "description" and isinstance(value, str):
        return  # any string is a valid description
    if key == "name" and isinstance(value, str) and value.strip():
        return  # any visible string is a valid name
    with pytest.raises(ProblemError) as caught:
        problem_from_mapping(_replaced(paper_mapping, path, value))
    _assert_one_line_naming(caught.value, key)


@settings(deadline=None)
@given(
    key=st.sampled_from(sorted(POSITIVE_KEYS)),
    value=st.floats(max_value=0.0, allow_nan=False) | st.integers(max_value=0),
)
def test_non_positive_where_positive_is_required(
    paper_mapping: dict, key: str, value: float
) -> None:
    path = next(path for path in NODES if _key_text(path) == key)
    with pytest.raises(ProblemError) as caught:
        problem_from_mapping(_replaced(paper_mapping, path, value))
    _assert_one_line_naming(caught.value, key)
    assert caught.value.value == value


@settings(deadline=None)
@given(
    table=st.sampled_from(sorted(TABLE_KEYS)),
    name=st.from_regex(r"[a-z_][a-z0-9_]{0,11}", fullmatch=True),
    value=_anything,
)
def test_unknown_key_is_a_problem_error(
    paper_mapping: dict, table: str, name: str, value: object
) -> None:
    if name in TABLE_KEYS[table]:
        return
    data = copy.deepcopy(paper_mapping)
    (data[table] if table else data)[name] = value
    with pytest.raises(ProblemError, match="a known key, one of: ") as caught:
        problem_from_mapping(data)
    _assert_one_line_naming(caught.value, f"{table}.{name}" if table else name)


@settings(deadline=None)
@given(path=st.sampled_from(NODES), value=_anything)
def test_any_value_anywhere_gives_a_problem_or_a_problem_error(
    paper_mapping: dict, path: tuple, value: object
) -> None:
    try:
        problem = problem_from_mapping(_replaced(paper_mapping, path, value))
    except ProblemError as error:
        assert len(str(error).splitlines()) == 1
    else:
        assert isinstance(problem, Problem)
        assert np.all(np.isfinite(problem.start_q))


@pytest.mark.parametrize("special", ["fifo", "/dev/zero", "/dev/null"])
def test_a_special_file_is_refused_before_it_is_opened(tmp_path: Path, special: str) -> None:
    """A FIFO blocked the read forever, /dev/zero read without end (then hit the size cap)."""
    if special == "fifo":
        path = tmp_path / "problem.toml"
        os.mkfifo(path)  # opening it for reading would block until a writer comes
    else:
        path = Path(special)
    with pytest.raises(ProblemError, match="not a regular file") as caught:
        load_problem(path)
    assert caught.value.key == "<file>"


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("seam.duration", 1e-12, "from 1e-06 to 1e+07 [s]"),
        ("planner.step", 1e12, "from 1e-06 to 10000 [s]"),
        ("planner.step", 5e-324, "from 1e-06 to 10000 [s]"),
        ("planner.step", 0.0, "a positive finite number"),
        ("robot.base_offset[0]", 1e308, "from -100 to 100 [m]"),
        ("robot.a2", 1e-300, "from 0.001 to 10 [m]"),
        ("limits.velocity[3]", 1e-300, "from 1e-06 to 100"),
        ("limits.velocity_max[0]", 1e-300, "either 0 or at least 1e-06"),
        ("limits.acceleration[0]", 1e308, "from 0.0001 to 10000"),
        ("limits.jerk[2]", 1e-12, "from 0.001 to 1e+06"),
        ("planner.servo_period", 49.0, "from 1e-05 to 0.1 [s]"),
        ("planner.servo_period", 1e-9, "from 1e-05 to 0.1 [s]"),
        ("planner.max_step_angle", 1e-300, "from 1e-06 to 3.2 [rad]"),
        ("planner.error_threshold", 1.0, "from 1e-12 to 0.01 [m]"),
        ("planner.weights.margin", 1e300, "from 0 to 1e+06"),
        ("seam.length", 1e9, "from 1e-06 to 1000 [m]"),
        ("seam.velocity", [1e-9, 0.0, 0.0], "at least 1e-06 m/s"),
    ],
)
def test_values_outside_the_physical_range_are_named(key: str, value, words: str) -> None:
    """Values the loader took and the solvers could not use (tracebacks, NaN floods, 373 GiB)."""
    problem = load_problem(PAPER)
    with pytest.raises(ProblemError) as caught:
        with_values(problem, {key: value})
    assert caught.value.key == key and words in str(caught.value)
    assert "\n" not in str(caught.value)
