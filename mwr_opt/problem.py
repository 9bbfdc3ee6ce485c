"""Planning problems: frozen value types, TOML loading and validation.

A problem file (TOML, SI units) describes the robot geometry, the joint limits,
the start configuration, the seam and the planner settings. Loading validates
everything once and raises :class:`~mwr_opt.errors.ProblemError` naming the
file, the key path, the bad value and what is expected.
"""

from __future__ import annotations

import contextvars
import dataclasses
import difflib
import json
import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mwr_opt.errors import InputError, ProblemError, SingularityError
from mwr_opt.files import FileProblem, regular_file_size
from mwr_opt.singularity import check_not_singular

__all__ = [
    "PATH_ALIASES",
    "VALID_RANGES",
    "Geometry",
    "Limits",
    "PlannerSettings",
    "Problem",
    "Seam",
    "Weights",
    "load_problem",
    "problem_from_mapping",
    "problem_to_mapping",
    "with_values",
]

STRATEGIES = ("optimal", "ik", "screw", "hybrid")
OBJECTIVES = ("track", "min_time")
REDUNDANCY_CHOICES = ("use", "fixed")


def _frozen_array(values: object, shape: tuple[int, ...]) -> np.ndarray:
    array = np.array(values, dtype=float).reshape(shape)
    array.setflags(write=False)
    return array


class _ValueEquality:
    """``==`` and ``hash`` by value for frozen dataclasses that hold numpy arrays.

    Arrays compare by shape and values (``-0.0`` equals ``0.0`` and hashes alike);
    other fields by ``==``. Two loads of the same file are equal and hash alike.
    """

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(
            _same(getattr(self, item.name), getattr(other, item.name))
            for item in dataclasses.fields(self)  # type: ignore[arg-type]
        )

    def __hash__(self) -> int:
        return hash(
            tuple(_hash_key(getattr(self, item.name)) for item in dataclasses.fields(self))  # type: ignore[arg-type]
        )


def _same(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.shape == b.shape
            and np.array_equal(a, b)
        )
    return bool(a == b)


def _hash_key(value: object) -> object:
    if isinstance(value, np.ndarray):
        return value.shape, (value + 0.0).tobytes()
    return value


@dataclass(frozen=True)
class Geometry:
    """Link lengths of the arm [m] and the fixed offset of its base on the vehicle [m].

    The arm base sits at world ``(0, y, 0) + base_offset``; see docs/design.md.
    """

    a1: float
    a2: float
    a3: float
    d5: float
    base_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True, eq=False)
class Limits(_ValueEquality):
    """Joint limits, each a read-only (6,) array in the order (y, θ1..θ5).

    velocity_min/max: [m/s, rad/s]; acceleration: [m/s², rad/s²] (symmetric);
    jerk: [m/s³, rad/s³] (symmetric); position_min/max: [m, rad].
    """

    velocity_min: np.ndarray
    velocity_max: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    position_min: np.ndarray
    position_max: np.ndarray


@dataclass(frozen=True, eq=False)
class Seam(_ValueEquality):
    """A straight seam: the TCP moves at constant world ``velocity`` [m/s] for ``duration`` [s]."""

    velocity: np.ndarray
    duration: float

    @property
    def speed(self) -> float:
        """Weld speed |velocity| [m/s]."""
        return float(np.linalg.norm(self.velocity))

    @property
    def direction(self) -> np.ndarray:
        """Unit (3,) direction of travel."""
        return self.velocity / self.speed

    @property
    def length(self) -> float:
        """Seam length [m]."""
        return self.speed * self.duration


@dataclass(frozen=True)
class Weights:
    """Weights of the ``track`` objective (dimensionless, each >= 0).

    effort: joint and vehicle rates, normalised by their limits; vehicle: the
    vehicle rate once more (prefer the arm); theta1: θ1's rate once more (prefer
    the vehicle: with a vertical torch θ1 and the vehicle can each carry the weld
    across the arm plane); smoothness: rate changes between segments,
    normalised by the acceleration limits; margin: the largest normalised rate
    over the seam (its inverse is the speed margin). The optimum of a term never
    gets worse as its weight grows.
    """

    effort: float = 1.0
    vehicle: float = 1.0
    smoothness: float = 0.1
    margin: float = 1.0
    theta1: float = 0.0


@dataclass(frozen=True)
class PlannerSettings:
    """How to plan.

    strategy: "optimal" (NLP, hybrid tracking, TOPP-RA, Ruckig), or the paper's
    "ik", "screw" or "hybrid"; step: step time [s]; error_threshold:
    TCP distance to the ideal seam point that triggers an IK correction [m];
    max_step_angle: largest θ2/θ3 change in one step [rad], smaller steps are
    taken where it would be exceeded; servo_period: servo sample time [s];
    objective: "track" (hold the seam speed) or "min_time" (the fastest
    constant weld speed); theta1_redundancy: "use" (with a vertical torch the NLP
    may turn θ1, J1 and J5 counter-rotating, where its objective gains) or "fixed"
    (θ1 keeps its start value, the paper's rule: the vehicle does the rest);
    nlp_segments: segments of the seam in the NLP of the ``optimal`` strategy
    (TOML ``planner.nlp_segments``, or its older name ``planner.nlp_steps``);
    weights: of the ``track`` objective. A *step* is
    always one step of the step loops (``step``), a *segment* one piece of the NLP.
    """

    strategy: str = "optimal"
    step: float = 0.1
    error_threshold: float = 5e-6
    max_step_angle: float = 0.01
    servo_period: float = 1e-3
    objective: str = "track"
    theta1_redundancy: str = "use"
    nlp_segments: int = 100
    weights: Weights = field(default_factory=Weights)


_LOADING: contextvars.ContextVar[bool] = contextvars.ContextVar("_LOADING", default=False)
"""True while :func:`problem_from_mapping` builds a Problem from entries it has checked."""


@dataclass(frozen=True, eq=False)
class Problem(_ValueEquality):
    """A complete, validated planning problem (immutable, SI units).

    Built by :func:`load_problem` or :func:`problem_from_mapping` and changed by
    :func:`with_values` (or :meth:`with_values`). A Problem built any other way,
    ``dataclasses.replace`` included, is validated the same way on construction
    (its parts converted to the file's structure and checked), so an invalid
    Problem cannot exist: :class:`~mwr_opt.errors.ProblemError` names the entry.
    Equal problems (same content and source) compare equal and hash alike.
    """

    name: str
    description: str
    geometry: Geometry
    limits: Limits
    start_q: np.ndarray
    seam: Seam
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    source: str = "<mapping>"

    def __post_init__(self) -> None:
        if _LOADING.get():
            return
        try:
            data = problem_to_mapping(self)
        except (AttributeError, TypeError, ValueError, IndexError) as error:
            source = self.source if isinstance(self.source, str) else "<problem>"
            raise _fail(
                source,
                _ROOT_KEY,
                None,
                "a Problem whose parts are mwr_opt.problem types (build it with load_problem, "
                f"problem_from_mapping or with_values): {' '.join(str(error).split())[:200]}",
            ) from None
        checked = problem_from_mapping(data, self.source if isinstance(self.source, str) else "")
        for item in dataclasses.fields(self):
            object.__setattr__(self, item.name, getattr(checked, item.name))

    def with_values(self, assignments: Mapping[str, object]) -> Problem:
        """This problem with entries changed, validated again: see :func:`with_values`."""
        return with_values(self, assignments)


# --- loading -------------------------------------------------------------------------------

MAX_FILE_BYTES = 1_000_000
"""Largest problem file accepted [bytes]; bigger files are refused before parsing."""

_N_COORDS = 6  # (y, θ1..θ5)
_FILE_KEY = "<file>"
_ROOT_KEY = "<root>"

_TOP_KEYS = ("name", "description", "robot", "limits", "start", "seam", "planner")
_LINK_KEYS = ("a1", "a2", "a3", "d5")
_ROBOT_KEYS = (*_LINK_KEYS, "base_offset")
_LIMIT_KEYS = (
    "velocity",
    "velocity_min",
    "velocity_max",
    "acceleration",
    "jerk",
    "position_min",
    "position_max",
)
_START_KEYS = ("q", "q_deg")
_SEAM_KEYS = ("velocity", "duration", "length")
_PLANNER_UNITS = {
    "step": "[s]",
    "error_threshold": "[m]",
    "max_step_angle": "[rad]",
    "servo_period": "[s]",
}
_PLANNER_CHOICES = {
    "strategy": STRATEGIES,
    "objective": OBJECTIVES,
    "theta1_redundancy": REDUNDANCY_CHOICES,
}
_PLANNER_KEYS = (
    "strategy",
    *_PLANNER_UNITS,
    "objective",
    "theta1_redundancy",
    "nlp_segments",
    "nlp_steps",
    "weights",
)
_WEIGHT_KEYS = ("effort", "vehicle", "theta1", "smoothness", "margin")
MAX_NLP_STEPS = 100_000
SEAM_SPEED_MIN = 1e-6
"""Slowest weld speed |seam.velocity| [m/s] accepted."""

_VELOCITY_UNIT = "[m/s, rad/s]"
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_TOML_POSITION = re.compile(r"\(at line (\d+), column \d+\)")


def load_problem(path: str | Path) -> Problem:
    """Load and validate a problem file (TOML, SI units; see ``problems/paper_line.toml``).

    path: the file; it becomes :attr:`Problem.source` and the ``source`` of any error.

    Raises:
        ProblemError: the file is missing, unreadable, larger than ``MAX_FILE_BYTES``,
            not UTF-8, not TOML, or any entry is invalid. Its key is ``"<file>"`` for
            problems with the file as a whole, else the dotted key path of the bad entry.
    """
    source = _path_text(path)
    text = _read_text(source)
    return problem_from_mapping(_parse_toml(text, source), source)


def problem_from_mapping(data: Mapping[str, Any], source: str = "<mapping>") -> Problem:
    """Validate a parsed problem (the TOML structure as a dict) and build a :class:`Problem`.

    data: tables and values as ``tomllib`` returns them (lists may also be tuples or 1-D
        numpy arrays). source: names the origin in errors and in :attr:`Problem.source`.

    Raises:
        ProblemError: an entry is missing, unknown, of the wrong type or out of range.
    """
    root = _table(data, "", source, _TOP_KEYS)
    name = _text(
        _required(root, "name", "", source, "a non-empty string"), "name", source, nonempty=True
    )
    description = _text(
        _required(root, "description", "", source, "a string"), "description", source
    )
    robot = _geometry(_required_table(root, "robot", source, _ROBOT_KEYS), source)
    limits = _limits(_required_table(root, "limits", source, _LIMIT_KEYS), source)
    start_q = _start_q(_required_table(root, "start", source, _START_KEYS), limits, source)
    seam = _seam(_required_table(root, "seam", source, _SEAM_KEYS), source)
    planner = _planner(root, source)
    token = _LOADING.set(True)
    try:
        return Problem(
            name=name,
            description=description,
            geometry=robot,
            limits=limits,
            start_q=_frozen_array(start_q, (_N_COORDS,)),
            seam=seam,
            planner=planner,
            source=source,
        )
    finally:
        _LOADING.reset(token)


# --- back to a mapping; changed values -----------------------------------------------------

_PATH_KEY = "<key path>"
"""The key of a ProblemError whose value is a key path that names no entry of the problem."""

_KEY_PATH = re.compile(r"([A-Za-z0-9_-]+(?:\.[A-Za-z0-9_-]+)*)(?:\[(\d+)\])?")
_PATH_EXAMPLES = "e.g. limits.velocity[3], planner.step, seam.velocity[0], planner.weights.vehicle"
PATH_ALIASES = {"planner.nlp_steps": "planner.nlp_segments"}
"""Older key paths that name the same entry as a newer one (older name → newer name)."""

_OTHER_FORMS = (
    "limits.velocity_min",
    "limits.velocity_max",
    "seam.length",
    "start.q_deg",
    "planner.nlp_steps",
)
"""Entries :func:`with_values` can set although :func:`problem_to_mapping` writes the other form."""


def problem_to_mapping(problem: Problem) -> dict[str, Any]:
    """The TOML structure of ``problem``, which :func:`problem_from_mapping` turns back into it.

    Plain Python values (floats, ints, strings, lists), every table and planner
    setting written out: velocity limits as ``velocity`` when symmetric
    (``velocity_min == -velocity_max``, all positive), else as ``velocity_min``
    and ``velocity_max``; the start as ``q`` [m, rad]; the seam as ``velocity``
    [m/s] and ``duration`` [s]; the planner with its nested ``weights``.
    """
    robot, limits, planner = problem.geometry, problem.limits, problem.planner
    velocity: dict[str, list[Any]]
    velocity_min, velocity_max = _plain(limits.velocity_min), _plain(limits.velocity_max)
    if velocity_min == [-value for value in velocity_max] and all(
        value > 0 for value in velocity_max
    ):
        velocity = {"velocity": velocity_max}
    else:
        velocity = {"velocity_min": velocity_min, "velocity_max": velocity_max}
    return {
        "name": problem.name,
        "description": problem.description,
        "robot": {
            **{name: _plain(getattr(robot, name)) for name in _LINK_KEYS},
            "base_offset": _plain(robot.base_offset),
        },
        "limits": {
            **velocity,
            "acceleration": _plain(limits.acceleration),
            "jerk": _plain(limits.jerk),
            "position_min": _plain(limits.position_min),
            "position_max": _plain(limits.position_max),
        },
        "start": {"q": _plain(problem.start_q)},
        "seam": {
            "velocity": _plain(problem.seam.velocity),
            "duration": _plain(problem.seam.duration),
        },
        "planner": {
            "strategy": planner.strategy,
            "step": _plain(planner.step),
            "error_threshold": _plain(planner.error_threshold),
            "max_step_angle": _plain(planner.max_step_angle),
            "servo_period": _plain(planner.servo_period),
            "objective": planner.objective,
            "theta1_redundancy": planner.theta1_redundancy,
            "nlp_segments": planner.nlp_segments,
            "weights": {name: _plain(getattr(planner.weights, name)) for name in _WEIGHT_KEYS},
        },
    }


def _plain(value: Any) -> Any:
    """Numbers and arrays as plain Python values (floats, lists) for the mapping.

    Anything else is passed on unchanged, for :func:`problem_from_mapping` to judge.
    """
    if isinstance(value, np.ndarray | list | tuple):
        return [_plain(item) for item in np.asarray(value, dtype=object).tolist()]
    if isinstance(value, np.generic):
        return value.item()
    return value


def with_values(problem: Problem, assignments: Mapping[str, object]) -> Problem:
    """``problem`` with the entries at key paths set to new values, validated again.

    assignments: key path → value, e.g. ``{"limits.velocity[3]": 0.2, "planner.step": 0.05,
    "seam.velocity[0]": 0.002, "planner.weights.vehicle": 2.0}``; a path names an
    entry of :func:`problem_to_mapping` (a table, an array or, with ``[i]``, one
    array element), or the other form of one: ``limits.velocity_min``/``velocity_max``
    (symmetric limits become a min/max pair), ``seam.length`` [m] (replaces the
    duration: the seam keeps its length when its velocity changes) and
    ``start.q_deg`` [m, deg]. Assignments apply in order; the result keeps
    ``problem.source``.

    Raises:
        ProblemError: a path names no entry (key ``"<key path>"``, the path as the
            value, with the closest path as a suggestion), or the new problem is
            invalid (the key of the bad entry, as :func:`problem_from_mapping`).
    """
    if not isinstance(problem, Problem):
        raise InputError("problem", problem, "a mwr_opt.problem.Problem", type(problem).__name__)
    if not isinstance(assignments, Mapping):
        raise InputError(
            "assignments",
            assignments,
            'a mapping of key paths to values, e.g. {"limits.velocity[3]": 0.2}',
            type(assignments).__name__,
        )
    data = problem_to_mapping(problem)
    for path, value in assignments.items():
        _assign(data, path, value, problem.source)
    return problem_from_mapping(data, problem.source)


def _assign(data: dict[str, Any], path: object, value: object, source: str) -> None:
    """Set ``value`` at key path ``path`` of the mapping ``data`` (in place)."""
    match = _KEY_PATH.fullmatch(path) if isinstance(path, str) else None
    if match is None or not isinstance(path, str):
        raise _fail(source, _PATH_KEY, path, f"a key path ({_PATH_EXAMPLES})")
    names, index = match.group(1).split("."), match.group(2)
    _use_form(data, names, path, index is not None, source)
    table: object = data
    for name in names[:-1]:
        table = table.get(name) if isinstance(table, dict) else None
    last = names[-1]
    if not (isinstance(table, dict) and last in table):
        raise _unknown_path(data, path, source)
    if index is None:
        table[last] = value
        return
    array = table[last]
    if not isinstance(array, list):
        raise _fail(source, _PATH_KEY, path, f"a key path; {match.group(1)} is not an array")
    digits = index.lstrip("0") or "0"  # int() refuses more than 4300 digits
    if len(digits) > 9 or int(digits) >= len(array):
        raise _fail(
            source,
            _PATH_KEY,
            path,
            f"an index from 0 to {len(array) - 1} into {match.group(1)}",
        )
    array[int(digits)] = value


def _use_form(
    data: dict[str, Any], names: list[str], path: str, indexed: bool, source: str
) -> None:
    """Switch an entry to the form ``names`` refers to (min/max limits, seam length, degrees)."""
    table = data.get(names[0]) if len(names) == 2 else None
    if not isinstance(table, dict):
        return
    key = ".".join(names)
    if key in ("limits.velocity_min", "limits.velocity_max") and "velocity" in table:
        speed = table["velocity"]
        if isinstance(speed, list):
            del table["velocity"]
            table["velocity_min"] = [-value for value in speed]
            table["velocity_max"] = list(speed)
    elif key == "limits.velocity" and "velocity" not in table:
        if indexed:
            raise _fail(
                source,
                _PATH_KEY,
                path,
                "limits.velocity_min[i] or limits.velocity_max[i]: the velocity limits of "
                "this problem are not symmetric",
            )
        table.pop("velocity_min", None)
        table.pop("velocity_max", None)
        table["velocity"] = None
    elif key == "seam.length" and "length" not in table:
        table.pop("duration", None)
        table["length"] = None
    elif key == "planner.nlp_steps" and "nlp_steps" not in table:
        table["nlp_steps"] = table.pop("nlp_segments", None)
    elif key == "start.q_deg" and "q_deg" not in table:
        q = table.pop("q", None)
        table["q_deg"] = (
            [q[0], *(math.degrees(angle) for angle in q[1:])] if isinstance(q, list) else None
        )


def _unknown_path(data: Mapping[str, Any], path: str, source: str) -> ProblemError:
    """A ProblemError for a path that names no entry, suggesting the closest one."""
    known = (*_key_paths(data, ""), *_OTHER_FORMS)
    return _fail(
        source,
        _PATH_KEY,
        path,
        f"a key path of the problem ({_PATH_EXAMPLES}){_did_you_mean(path, known)}",
    )


def _key_paths(table: Mapping[str, Any], prefix: str) -> list[str]:
    """Every key path of a mapping: tables, entries and array elements ``name[i]``."""
    paths = []
    for name, value in table.items():
        path = f"{prefix}{name}"
        paths.append(path)
        if isinstance(value, Mapping):
            paths.extend(_key_paths(value, f"{path}."))
        elif isinstance(value, list):
            paths.extend(f"{path}[{index}]" for index in range(len(value)))
    return paths


# --- the file ------------------------------------------------------------------------------


def _path_text(path: object) -> str:
    """The path as a string, or ProblemError when ``path`` is not a path."""
    if isinstance(path, str | os.PathLike):
        try:
            return os.fsdecode(path)
        except (TypeError, ValueError):
            pass
    raise _fail("<path>", _FILE_KEY, path, "a file path (str or os.PathLike)")


def _read_text(source: str) -> str:
    """The file's text: a regular file of at most ``MAX_FILE_BYTES`` bytes of UTF-8.

    FIFOs, devices and folders are refused before the file is opened (a FIFO
    would block the read, ``/dev/zero`` never end it).
    """
    try:
        regular_file_size(source, MAX_FILE_BYTES)
        with open(source, "rb") as stream:
            raw = stream.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise _fail(source, _FILE_KEY, source, "an existing problem file (not found)") from None
    except FileProblem as problem:
        raise _fail(source, _FILE_KEY, source, f"a problem file ({problem})") from None
    except (OSError, ValueError) as error:
        reason = getattr(error, "strerror", None) or str(error)
        raise _fail(source, _FILE_KEY, source, f"a readable UTF-8 TOML file ({reason})") from None
    if len(raw) > MAX_FILE_BYTES:  # it grew while being read
        raise _fail(
            source,
            _FILE_KEY,
            source,
            f"a problem file of at most {MAX_FILE_BYTES} bytes (this one is larger)",
        )
    try:
        return raw.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as error:
        line = raw.count(b"\n", 0, error.start) + 1
        column = error.start - raw.rfind(b"\n", 0, error.start)
        raise _fail(
            source,
            _FILE_KEY,
            source,
            f"a UTF-8 TOML file (byte {raw[error.start]:#04x} at line {line}, "
            f"column {column} is not UTF-8)",
        ) from None


def _parse_toml(text: str, source: str) -> dict[str, Any]:
    """Parse TOML; the error's value is the offending line when the parser names one."""
    try:
        return tomllib.loads(text)
    except ValueError as error:  # TOMLDecodeError, or an integer literal too long to convert
        raise _fail(
            source, _FILE_KEY, _offending_line(text, str(error)), f"a valid TOML file: {error}"
        ) from None
    except RecursionError:
        raise _fail(
            source, _FILE_KEY, None, "a valid TOML file: arrays or inline tables nested too deeply"
        ) from None


def _offending_line(text: str, message: str) -> str | None:
    """The line that a tomllib message ``... (at line N, column M)`` points to, if any."""
    match = _TOML_POSITION.search(message)
    if match is None:
        return None
    lines = text.splitlines()
    number = int(match.group(1))
    return lines[number - 1] if 0 < number <= len(lines) else None


# --- the tables ----------------------------------------------------------------------------


def _geometry(table: Mapping[str, Any], source: str) -> Geometry:
    """[robot]: link lengths a1, a2, a3, d5 [m] (> 0) and an optional base offset [m]."""
    lengths = {
        name: _number(
            _required(table, name, "robot", source, "a positive number [m]"),
            f"robot.{name}",
            source,
            positive=True,
            unit="[m]",
        )
        for name in _LINK_KEYS
    }
    offset = (0.0, 0.0, 0.0)
    if "base_offset" in table:
        x, y, z = _vector(table["base_offset"], "robot.base_offset", source, 3, unit="[m]")
        offset = (x, y, z)
    return Geometry(**lengths, base_offset=offset)


def _limits(table: Mapping[str, Any], source: str) -> Limits:
    """[limits]: six-entry arrays in the order (y, θ1..θ5), checked and frozen."""
    velocity_min, velocity_max = _velocity_bounds(table, source)
    acceleration = _joint_array(table, "acceleration", source, positive=True, unit="[m/s², rad/s²]")
    jerk = _joint_array(table, "jerk", source, positive=True, unit="[m/s³, rad/s³]")
    position_min = _joint_array(table, "position_min", source, unit="[m, rad]")
    position_max = _joint_array(table, "position_max", source, unit="[m, rad]")
    _check_ordered(position_min, position_max, "position", source)
    shape = (_N_COORDS,)
    return Limits(
        velocity_min=_frozen_array(velocity_min, shape),
        velocity_max=_frozen_array(velocity_max, shape),
        acceleration=_frozen_array(acceleration, shape),
        jerk=_frozen_array(jerk, shape),
        position_min=_frozen_array(position_min, shape),
        position_max=_frozen_array(position_max, shape),
    )


def _velocity_bounds(
    table: Mapping[str, Any], source: str
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(velocity_min, velocity_max) [m/s, rad/s] from ``velocity`` or from the min/max pair."""
    bounded = [key for key in ("velocity_min", "velocity_max") if key in table]
    if "velocity" in table and bounded:
        raise _fail(
            source,
            f"limits.{bounded[0]}",
            table[bounded[0]],
            "either limits.velocity or limits.velocity_min with limits.velocity_max, "
            "not both forms",
        )
    if "velocity" in table:
        speed = _joint_array(table, "velocity", source, positive=True, unit=_VELOCITY_UNIT)
        return tuple(-value for value in speed), speed
    if not bounded:
        raise _fail(
            source,
            "limits.velocity",
            None,
            f"6 positive numbers {_VELOCITY_UNIT}, or limits.velocity_min with "
            "limits.velocity_max (required)",
        )
    if len(bounded) == 1:
        missing = "velocity_max" if bounded == ["velocity_min"] else "velocity_min"
        raise _fail(
            source,
            f"limits.{missing}",
            None,
            f"6 numbers {_VELOCITY_UNIT} (required together with limits.{bounded[0]})",
        )
    low = _joint_array(table, "velocity_min", source, unit=_VELOCITY_UNIT)
    high = _joint_array(table, "velocity_max", source, unit=_VELOCITY_UNIT)
    _check_ordered(low, high, "velocity", source)
    return low, high


def _check_ordered(low: tuple[float, ...], high: tuple[float, ...], name: str, source: str) -> None:
    """Require ``limits.<name>_min[i] < limits.<name>_max[i]`` for every i."""
    for index, (lo, hi) in enumerate(zip(low, high, strict=True)):
        if not lo < hi:
            raise _fail(
                source,
                f"limits.{name}_min[{index}]",
                lo,
                f"less than limits.{name}_max[{index}] = {hi!r}",
            )


def _start_q(table: Mapping[str, Any], limits: Limits, source: str) -> tuple[float, ...]:
    """[start]: q [m, rad] or q_deg [m, deg], within the position limits and not singular."""
    if "q" in table and "q_deg" in table:
        raise _fail(
            source,
            "start.q_deg",
            table["q_deg"],
            "either start.q [m, rad] or start.q_deg [m, deg], not both",
        )
    if "q" not in table and "q_deg" not in table:
        raise _fail(
            source,
            "start.q",
            None,
            "6 numbers (y, θ1..θ5) [m, rad], or start.q_deg [m, deg] (required)",
        )
    in_degrees = "q_deg" in table
    key = "start.q_deg" if in_degrees else "start.q"
    unit = "[m, deg]" if in_degrees else "[m, rad]"
    given = _vector(table["q_deg" if in_degrees else "q"], key, source, _N_COORDS, unit=unit)
    q = (given[0], *(math.radians(angle) for angle in given[1:])) if in_degrees else given
    _check_within_limits(q, given, key, limits, source, in_degrees=in_degrees)
    try:
        check_not_singular(q)
    except SingularityError as error:
        raise _fail(source, key, list(given), f"a non-singular start: {error}") from error
    return q


def _check_within_limits(
    q: tuple[float, ...],
    given: tuple[float, ...],
    key: str,
    limits: Limits,
    source: str,
    *,
    in_degrees: bool,
) -> None:
    """Require position_min[i] <= q[i] <= position_max[i]; errors show the units as given."""
    for index, value in enumerate(q):
        lo, hi = float(limits.position_min[index]), float(limits.position_max[index])
        if lo <= value <= hi:
            continue
        if index == 0:
            interval = f"[{lo!r}, {hi!r}] m"
        elif in_degrees:
            interval = f"[{math.degrees(lo):.6g}, {math.degrees(hi):.6g}] deg"
        else:
            interval = f"[{lo!r}, {hi!r}] rad"
        raise _fail(
            source,
            f"{key}[{index}]",
            given[index],
            f"a value within {interval} (limits.position_min/position_max[{index}])",
        )


def _seam(table: Mapping[str, Any], source: str) -> Seam:
    """[seam]: world TCP velocity [m/s] (finite, non-zero) and duration [s] or length [m]."""
    velocity = _vector(
        _required(table, "velocity", "seam", source, "3 numbers [m/s]"),
        "seam.velocity",
        source,
        3,
        unit="[m/s]",
    )
    array = _frozen_array(velocity, (3,))
    speed = float(np.linalg.norm(array))
    if not speed >= SEAM_SPEED_MIN:
        raise _fail(
            source,
            "seam.velocity",
            list(velocity),
            f"a TCP velocity [m/s] of at least {SEAM_SPEED_MIN:g} m/s (a weld speed)",
        )
    duration = _seam_duration(table, speed, source)
    length = VALID_RANGES["seam.length"]
    if not length.holds(speed * duration):
        key = "seam.length" if "length" in table else "seam.duration"
        raise _fail(
            source,
            key,
            table.get("length", duration),
            f"a seam {length.text('[m]')} long; at {speed:g} m/s this one is "
            f"{speed * duration:g} m",
        )
    return Seam(velocity=array, duration=duration)


def _seam_duration(table: Mapping[str, Any], speed: float, source: str) -> float:
    """seam.duration [s], or seam.length [m] / speed [m/s]; exactly one must be given."""
    if "duration" in table and "length" in table:
        raise _fail(
            source,
            "seam.length",
            table["length"],
            "either seam.duration [s] or seam.length [m], not both",
        )
    if "length" in table:
        length = _number(table["length"], "seam.length", source, positive=True, unit="[m]")
        return length / speed
    value = _required(
        table, "duration", "seam", source, "a positive number [s], or seam.length [m]"
    )
    return _number(value, "seam.duration", source, positive=True, unit="[s]")


def _planner(root: Mapping[str, Any], source: str) -> PlannerSettings:
    """[planner] (optional): every key optional, defaults from :class:`PlannerSettings`."""
    if "planner" not in root:
        return PlannerSettings()
    table = _table(root["planner"], "planner", source, _PLANNER_KEYS)
    settings: dict[str, Any] = {}
    for name, choices in _PLANNER_CHOICES.items():
        if name in table:
            settings[name] = _choice(table[name], f"planner.{name}", source, choices)
    for name, unit in _PLANNER_UNITS.items():
        if name in table:
            settings[name] = _number(
                table[name], f"planner.{name}", source, positive=True, unit=unit
            )
    if "nlp_segments" in table and "nlp_steps" in table:
        raise _fail(
            source,
            "planner.nlp_steps",
            table["nlp_steps"],
            "either planner.nlp_segments or its older name planner.nlp_steps, not both",
        )
    for key in ("nlp_segments", "nlp_steps"):
        if key in table:
            settings["nlp_segments"] = _count(table[key], f"planner.{key}", source)
    if "weights" in table:
        weights = _table(table["weights"], "planner.weights", source, _WEIGHT_KEYS)
        values = {}
        for name in _WEIGHT_KEYS:
            if name in weights:
                key = f"planner.weights.{name}"
                value = _number(weights[name], key, source, unit="(dimensionless)")
                if value < 0:
                    raise _fail(source, key, value, "a non-negative weight")
                values[name] = value
        settings["weights"] = Weights(**values)
    return PlannerSettings(**settings)


# --- values --------------------------------------------------------------------------------


def _required_table(
    root: Mapping[str, Any], name: str, source: str, allowed: tuple[str, ...]
) -> Mapping[str, Any]:
    """The top-level table ``[name]``, which must exist and hold only ``allowed`` keys."""
    value = _required(root, name, "", source, f"a [{name}] table with keys {', '.join(allowed)}")
    return _table(value, name, source, allowed)


def _required(table: Mapping[str, Any], name: str, path: str, source: str, expected: str) -> Any:
    """``table[name]``, or ProblemError (value None) naming ``path.name`` when it is missing."""
    if name not in table:
        raise _fail(source, _join(path, name), None, f"{expected} (required)")
    return table[name]


def _table(value: object, path: str, source: str, allowed: tuple[str, ...]) -> Mapping[str, Any]:
    """``value`` as a table whose keys are all in ``allowed`` (unknown keys get a suggestion)."""
    if not isinstance(value, Mapping):
        where = f"[{path}] " if path else ""
        raise _fail(
            source, path or _ROOT_KEY, value, f"a {where}table with keys {', '.join(allowed)}"
        )
    for key, item in value.items():
        if not (isinstance(key, str) and key in allowed):
            raise _fail(
                source,
                _join(path, key),
                item,
                f"a known key, one of: {', '.join(allowed)}{_did_you_mean(key, allowed)}",
            )
    return value


def _vector(
    value: object, key: str, source: str, length: int, *, positive: bool = False, unit: str
) -> tuple[float, ...]:
    """An array of ``length`` finite numbers (each > 0 if ``positive``) as floats."""
    if isinstance(value, np.ndarray) and value.shape == (length,):
        value = value.tolist()
    kind = "positive finite numbers" if positive else "finite numbers"
    if not isinstance(value, list | tuple) or len(value) != length:
        raise _fail(source, key, value, f"an array of {length} {kind} {unit}")
    return tuple(
        _number(item, f"{key}[{index}]", source, positive=positive, unit=unit)
        for index, item in enumerate(value)
    )


def _joint_array(
    table: Mapping[str, Any], name: str, source: str, *, positive: bool = False, unit: str
) -> tuple[float, ...]:
    """``limits.<name>``: required, 6 numbers in the order (y, θ1..θ5)."""
    kind = "positive numbers" if positive else "numbers"
    value = _required(table, name, "limits", source, f"{_N_COORDS} {kind} {unit}")
    return _vector(value, f"limits.{name}", source, _N_COORDS, positive=positive, unit=unit)


@dataclass(frozen=True)
class ValidRange:
    """The values a problem entry may take [its unit]: ``low <= value <= high`` and, with
    ``tiny``, |value| either 0 or at least ``tiny``; ``why`` says where the range comes from."""

    low: float
    high: float
    why: str
    tiny: float | None = None

    def holds(self, value: float) -> bool:
        """Whether ``value`` lies in the range."""
        if not self.low <= value <= self.high:
            return False
        return self.tiny is None or value == 0 or abs(value) >= self.tiny

    def text(self, unit: str) -> str:
        """The range in words, e.g. ``"from 0.001 to 10 [m]"``."""
        words = f"from {self.low:g} to {self.high:g} {unit}"
        if self.tiny is not None:
            words += f", either 0 or at least {self.tiny:g} away from it"
        return f"{words} ({self.why})"


_ARM = "an arm of 1 mm to 10 m links"
VALID_RANGES: dict[str, ValidRange] = {
    **{f"robot.{name}": ValidRange(1e-3, 10.0, _ARM) for name in _LINK_KEYS},
    "robot.base_offset": ValidRange(-100.0, 100.0, "a base within 100 m of the vehicle", 1e-9),
    "limits.velocity": ValidRange(1e-6, 100.0, "joint speeds of 1 µm/s (µrad/s) to 100 m/s"),
    "limits.velocity_min": ValidRange(-100.0, 100.0, "joint speeds up to 100 m/s", 1e-6),
    "limits.velocity_max": ValidRange(-100.0, 100.0, "joint speeds up to 100 m/s", 1e-6),
    "limits.acceleration": ValidRange(1e-4, 1e4, "what drives reach, 0.1 mm/s² to 10 km/s²"),
    "limits.jerk": ValidRange(1e-3, 1e6, "what drives reach"),
    "limits.position_min": ValidRange(-1e4, 1e4, "travel within 10 km, angles any turns", 1e-12),
    "limits.position_max": ValidRange(-1e4, 1e4, "travel within 10 km, angles any turns", 1e-12),
    "start.q": ValidRange(-1e4, 1e4, "travel within 10 km", 1e-12),
    "seam.velocity": ValidRange(-10.0, 10.0, "weld and travel speeds up to 10 m/s", 1e-12),
    "seam.duration": ValidRange(1e-6, 1e7, "a seam welded in 1 µs to 4 months"),
    "seam.length": ValidRange(1e-6, 1e3, "seams of a micrometre to a kilometre"),
    "planner.step": ValidRange(1e-6, 1e4, "steps of a microsecond to hours"),
    "planner.error_threshold": ValidRange(1e-12, 1e-2, "a picometre to a centimetre"),
    "planner.max_step_angle": ValidRange(1e-6, 3.2, "a microradian to half a turn"),
    "planner.servo_period": ValidRange(1e-5, 0.1, "servo rates of 10 Hz to 100 kHz"),
    **{
        f"planner.weights.{name}": ValidRange(0.0, 1e6, "relative weights", 1e-12)
        for name in _WEIGHT_KEYS
    },
}
"""The valid range of every number of a problem file, by key path (array elements share
their array's range). A mobile welding robot, a seam of micrometres to hundreds of metres:
the solvers work inside these ranges, and values outside them are refused at loading."""

_INDEX = re.compile(r"\[\d+\]$")


def _number(value: object, key: str, source: str, *, positive: bool = False, unit: str) -> float:
    """A finite real number (not a bool, not a string) as float; > 0 if ``positive``; inside
    the key's :data:`VALID_RANGES` entry."""
    expected = f"{'a positive' if positive else 'a'} finite number {unit}"
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise _fail(source, key, value, f"{expected} (got {type(value).__name__})")
    try:
        number = float(value)
    except OverflowError:
        raise _fail(source, key, value, f"{expected} (too large for a float)") from None
    if not math.isfinite(number) or (positive and not number > 0):
        raise _fail(source, key, value, expected)
    valid = VALID_RANGES.get(_INDEX.sub("", key))
    if valid is not None and not valid.holds(number):
        raise _fail(source, key, value, f"a number {valid.text(unit)}")
    return number


def _count(value: object, key: str, source: str) -> int:
    """A whole number in 1..MAX_NLP_STEPS (not a bool, not a float)."""
    expected = f"a whole number from 1 to {MAX_NLP_STEPS}"
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise _fail(source, key, value, f"{expected} (got {type(value).__name__})")
    if not 1 <= value <= MAX_NLP_STEPS:
        raise _fail(source, key, value, expected)
    return int(value)


def _text(value: object, key: str, source: str, *, nonempty: bool = False) -> str:
    """A string (with visible characters if ``nonempty``)."""
    if not isinstance(value, str) or (nonempty and not value.strip()):
        raise _fail(source, key, value, "a non-empty string" if nonempty else "a string")
    return value


def _choice(value: object, key: str, source: str, choices: tuple[str, ...]) -> str:
    """One of ``choices`` (a suggestion is offered for a near miss)."""
    if not (isinstance(value, str) and value in choices):
        listed = ", ".join(repr(choice) for choice in choices)
        raise _fail(source, key, value, f"one of {listed}{_did_you_mean(value, choices)}")
    return value


# --- messages ------------------------------------------------------------------------------


def _fail(source: str, key: str, value: object, expected: str) -> ProblemError:
    """A ProblemError whose message is one line (arrays shown as lists)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return ProblemError(source, key, value, " ".join(expected.split()))


def _join(path: str, key: object) -> str:
    """Key path ``path.key``; keys that are not bare TOML keys are shown quoted."""
    if isinstance(key, str) and _BARE_KEY.fullmatch(key):
        text = key if len(key) <= 80 else key[:77] + "..."
    elif isinstance(key, str):
        text = json.dumps(key[:80])
    else:
        text = " ".join(repr(key)[:80].split())
    return f"{path}.{text}" if path else text


def _did_you_mean(word: object, choices: tuple[str, ...]) -> str:
    """`` (did you mean 'x'?)`` for the closest choice, or ``""``."""
    if not isinstance(word, str):
        return ""
    matches = difflib.get_close_matches(word[:100], choices, n=1)
    return f" (did you mean {matches[0]!r}?)" if matches else ""
