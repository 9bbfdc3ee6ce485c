"""What a sweep sets: ``--set`` expressions, parameters and the points (:func:`make_points`).

A sweep sets entries of a problem at key paths (:func:`mwr_opt.problem.with_values`,
e.g. ``"limits.velocity[3]"``) to values from a grid (every combination) or a
random sample (:data:`MODES`). Each :class:`Point` has an id made of its index
and a hash of its values, the same in every run of the same sweep, by which
the journal knows the points done.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mwr_opt.problem import KEY_PATH, PATH_ALIASES, Problem, problem_to_mapping
from mwr_opt.sweeps.columns import RESULT_COLUMNS
from mwr_opt.sweeps.errors import SweepError, _check_choice, _short_repr

MODES = ("grid", "random")
"""How points are made: every combination of the values, or independent random draws."""

MAX_POINTS = 1_000_000
"""Most points one sweep may have."""

_MAX_DIGITS = 100
"""Longest whole number of a ``--set`` value [digits] (every entry's range is far smaller)."""
_INTEGER = re.compile(r"[+-]?\d+")
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


@dataclass(frozen=True)
class Parameter:
    """One swept entry of a problem.

    path: key path (see :func:`mwr_opt.problem.with_values`); values: explicit
    values (a list, or one fixed value), empty for a range; start, stop: the
    range's ends; count: its number of grid values (None: random draws only);
    log: geometric spacing, log-uniform draws; expression: the text as given.
    """

    path: str
    values: tuple[Any, ...] = ()
    start: float | None = None
    stop: float | None = None
    count: int | None = None
    log: bool = False
    expression: str = ""

    @property
    def is_range(self) -> bool:
        """Whether the values come from START:STOP (else from :attr:`values`)."""
        return self.start is not None

    @property
    def varies(self) -> bool:
        """Whether the parameter takes more than one value."""
        return self.is_range or len(set(map(_canonical, self.values))) > 1

    def grid(self, integer: bool = False) -> tuple[Any, ...]:
        """The grid values: the range's COUNT values (whole numbers if ``integer``), or the list.

        Raises:
            SweepError: a range without COUNT, or one whose values are not whole for an
                entry that takes whole numbers.
        """
        if not self.is_range:
            return self.values
        if self.count is None:
            raise SweepError(
                "a grid needs COUNT values from START to STOP", self.expression, forms=True
            )
        assert self.start is not None and self.stop is not None
        spaced = np.geomspace if self.log else np.linspace
        values = spaced(self.start, self.stop, self.count)
        if not integer:
            return tuple(float(value) for value in values)
        whole = np.round(values)
        if not np.allclose(values, whole, rtol=0.0, atol=1e-9):
            raise SweepError(
                f"{self.path} takes whole numbers, but this range gives "
                f"{_first_fraction(values)}; choose START, STOP and COUNT with whole steps",
                self.expression,
            )
        return tuple(int(value) for value in whole)

    def draw(self, rng: np.random.Generator, integer: bool = False) -> Any:
        """One random value: uniform (log-uniform) over the range, or one of the values."""
        if not self.is_range:
            return self.values[int(rng.integers(len(self.values)))]
        assert self.start is not None and self.stop is not None
        low, high = sorted((self.start, self.stop))
        if integer and self.log:  # log-uniform over [low, high], rounded into it
            value = math.exp(rng.uniform(math.log(low), math.log(high)))
            return int(min(max(round(value), math.ceil(low)), math.floor(high)))
        if integer:
            return int(rng.integers(math.ceil(low), math.floor(high) + 1))
        if self.log:
            return float(math.exp(rng.uniform(math.log(low), math.log(high))))
        return float(rng.uniform(low, high))


def parse_assignment(text: str, mode: str = "grid") -> Parameter:
    """A ``--set`` expression: ``PATH=START:STOP:COUNT[:log]``, ``PATH=A,B,C`` or ``PATH=VALUE``.

    Values are numbers, ``true``/``false``, or text (``track``, or JSON-quoted
    ``"a:b"``). In ``random`` mode a range may leave out COUNT: ``PATH=START:STOP``.

    Raises:
        SweepError: what is wrong and the accepted forms.
    """
    _check_choice(mode, MODES, "mode")
    if not isinstance(text, str) or "=" not in text:
        raise SweepError("expected PATH=VALUES", str(text), forms=True)
    path, spec = (part.strip() for part in text.split("=", 1))
    if not KEY_PATH.fullmatch(path):
        raise SweepError(
            f"{_short_repr(path)} is not a key path (like limits.velocity[3], planner.step "
            "or seams[1].weave.amplitude)",
            text,
            forms=True,
        )
    if not spec:
        raise SweepError(f"no values after {path}=", text, forms=True)
    if spec.startswith('"') and spec.endswith('"') and len(spec) >= 2:
        return Parameter(path, (_value(spec, text),), expression=text)
    if ":" in spec:
        return _parse_range(path, spec, text, mode)
    items = [item.strip() for item in spec.split(",")]
    if any(not item for item in items):
        raise SweepError("an empty item in the list", text, forms=True)
    values = tuple(_value(item, text) for item in items)
    _check_kinds(values, text)
    return Parameter(path, values, expression=text)


def _parse_range(path: str, spec: str, text: str, mode: str) -> Parameter:
    parts = [part.strip() for part in spec.split(":")]
    log = len(parts) in (3, 4) and parts[-1].lower() == "log"
    if log:
        parts = parts[:-1]
    if len(parts) not in (2, 3):
        raise SweepError(f"{_short_repr(spec)} is not a range", text, forms=True)
    ends = []
    for name, part in zip(("START", "STOP"), parts[:2], strict=True):
        if not _NUMBER.fullmatch(part) or not math.isfinite(float(part)):
            raise SweepError(
                f"{name} = {_short_repr(part)} is not a finite number", text, forms=True
            )
        ends.append(float(part))
    start, stop = ends
    if start == stop:
        raise SweepError(
            f"START = STOP = {parts[0]}: for a fixed value write {path}={parts[0]}", text
        )
    if log and not (start > 0 and stop > 0):
        raise SweepError("a geometric (:log) range needs START > 0 and STOP > 0", text)
    count = None
    if len(parts) == 3:
        digits = parts[2].lstrip("+-0")  # int() refuses more than 4300 digits
        if (
            not _INTEGER.fullmatch(parts[2])
            or len(digits) > 7
            or not 2 <= int(parts[2]) <= MAX_POINTS
        ):
            raise SweepError(
                f"COUNT = {_short_repr(parts[2])} is not a whole number from 2 to {MAX_POINTS}",
                text,
                forms=True,
            )
        count = int(parts[2])
    elif mode == "grid":
        raise SweepError(
            "a grid range needs a COUNT (START:STOP:COUNT); --mode random draws from START:STOP",
            text,
            forms=True,
        )
    return Parameter(path, (), start, stop, count, log, text)


def _value(item: str, text: str) -> Any:
    """A number, a bool, JSON-quoted text or bare text."""
    if _INTEGER.fullmatch(item):
        if len(item.lstrip("+-0")) > _MAX_DIGITS:
            raise SweepError(
                f"a whole number of {len(item.lstrip('+-0'))} digits, more than any entry takes",
                text,
            )
        return int(item)
    if _NUMBER.fullmatch(item):
        return float(item)
    if item in ("true", "false"):
        return item == "true"
    if item.startswith('"'):
        try:
            value = json.loads(item)
        except ValueError:
            raise SweepError(
                f"{_short_repr(item)} is not a JSON-quoted string", text, forms=True
            ) from None
        if not isinstance(value, str):
            raise SweepError(f"{_short_repr(item)} is not a JSON-quoted string", text, forms=True)
        return value
    return item


def _check_kinds(values: Sequence[Any], text: str) -> None:
    """Every value of one parameter a number, or every one a bool, or every one text."""
    kinds = {
        "bool" if isinstance(v, bool) else "text" if isinstance(v, str) else "number"
        for v in values
    }
    if len(kinds) > 1:
        raise SweepError(
            f"mixed values ({', '.join(sorted(kinds))}); one parameter takes one kind of value",
            text,
        )


def _first_fraction(values: np.ndarray) -> str:
    fraction = values[np.abs(values - np.round(values)) > 1e-9][0]
    return f"{fraction:.6g}"


def _parameter(path: str, values: object, mode: str) -> Parameter:
    """A Parameter from a mapping entry: an expression string, a sequence or one value."""
    expression = f"{path}={values}" if isinstance(values, str) else path
    if isinstance(values, str):
        if ":" in values or "," in values:
            return parse_assignment(f"{path}={values}", mode)
        return Parameter(path, (_value(values.strip(), expression),), expression=expression)
    if isinstance(values, np.ndarray):
        values = values.tolist()
    if isinstance(values, Sequence):
        items = tuple(_plain(value, path) for value in values)
        if not items:
            raise SweepError(f"no values for {path}", path)
    else:
        items = (_plain(values, path),)
    _check_kinds(items, path)
    return Parameter(path, items, expression=expression)


def _plain(value: object, path: str) -> Any:
    """A JSON-ready scalar (numpy scalars become Python numbers)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return value
    raise SweepError(
        f"{value!r} ({type(value).__name__}) is not a number, a bool or a string", path
    )


def _parameters(
    parameters: Mapping[str, object] | Sequence[str | Parameter], mode: str
) -> list[Parameter]:
    """Parameters from a mapping path → values, or from ``--set`` expressions / Parameters."""
    if isinstance(parameters, Mapping):
        result = [_parameter(str(path), values, mode) for path, values in parameters.items()]
    elif isinstance(parameters, Sequence) and not isinstance(parameters, str):
        result = [
            item if isinstance(item, Parameter) else parse_assignment(item, mode)
            for item in parameters
        ]
    else:
        raise SweepError(
            f"parameters must be a mapping path → values or a list of PATH=VALUES "
            f"expressions, got {type(parameters).__name__}"
        )
    if not result:
        raise SweepError("no parameters to sweep: give at least one PATH=VALUES", forms=True)
    seen: set[str] = set()
    for parameter in result:
        if parameter.path in seen:
            raise SweepError(f"{parameter.path} is set twice", parameter.expression)
        if parameter.path in ("point_id", "index", *RESULT_COLUMNS):
            raise SweepError(f"{parameter.path} is a result column", parameter.expression)
        seen.add(parameter.path)
    return result


# --------------------------------------------------------------------------- points


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its position, a stable id and the values at each key path.

    point_id: ``"000017-3f2a9c01d4"``, the index and a hash of the values, the
    same in every run of the same sweep.
    """

    index: int
    point_id: str
    values: Mapping[str, Any]


def make_points(
    problem: Problem,
    parameters: Sequence[Parameter],
    mode: str = "grid",
    samples: int | None = None,
    seed: int | None = None,
) -> list[Point]:
    """The sweep's points: the grid in order (the last parameter fastest), or ``samples`` draws.

    Entries that hold whole numbers (``planner.nlp_segments``) get whole numbers.
    The same arguments give the same points and ids.

    Raises:
        SweepError: a bad mode or sample count, a range without COUNT in a grid, or
            more than ``MAX_POINTS`` points.
    """
    _check_choice(mode, MODES, "mode")
    mapping = problem_to_mapping(problem)
    integer = [_holds_integer(mapping, parameter.path) for parameter in parameters]
    if mode == "grid":
        if samples is not None:
            raise SweepError(
                f"samples = {_short_repr(samples)}: a sample count needs mode 'random'"
            )
        if seed is not None:
            raise SweepError(
                f"seed = {_short_repr(seed)}: a seed needs mode 'random' (a grid draws nothing)"
            )
        grids = [p.grid(whole) for p, whole in zip(parameters, integer, strict=True)]
        total = math.prod(len(values) for values in grids)
        if total > MAX_POINTS:
            raise SweepError(f"the grid has {total} points, more than {MAX_POINTS}")
        combinations: Iterable[tuple[Any, ...]] = itertools.product(*grids)
    else:
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise SweepError(
                f"samples = {_short_repr(samples)}: mode 'random' needs a sample count from 1 "
                f"to {MAX_POINTS}"
            )
        if samples > MAX_POINTS:
            raise SweepError(f"samples = {_short_repr(samples)}: more than {MAX_POINTS} points")
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0
        ):
            raise SweepError(f"seed = {_short_repr(seed)}: expected a whole number >= 0")
        rng = np.random.default_rng(0 if seed is None else seed)
        combinations = [
            tuple(p.draw(rng, whole) for p, whole in zip(parameters, integer, strict=True))
            for _ in range(samples)
        ]
    paths = [parameter.path for parameter in parameters]
    points = []
    for index, combination in enumerate(combinations):
        values = dict(zip(paths, combination, strict=True))
        points.append(Point(index, _point_id(index, values), values))
    return points


def _point_id(index: int, values: Mapping[str, Any]) -> str:
    digest = hashlib.sha256(json.dumps(list(values.items())).encode()).hexdigest()
    return f"{index:06d}-{digest[:10]}"


def _holds_integer(mapping: Mapping[str, Any], path: str) -> bool:
    """Whether the entry at ``path`` of a problem mapping holds a whole number (not a bool)."""
    path = PATH_ALIASES.get(path, path)
    match = re.fullmatch(r"(.+?)(?:\[(\d+)\])?", path)
    assert match is not None
    value: Any = mapping
    for name in match.group(1).split("."):
        value = value.get(name) if isinstance(value, Mapping) else None
    if match.group(2) is not None:
        digits = match.group(2).lstrip("0") or "0"  # int() refuses more than 4300 digits
        index = int(digits) if len(digits) <= 9 else -1
        value = value[index] if isinstance(value, list) and 0 <= index < len(value) else None
    return isinstance(value, int) and not isinstance(value, bool)


def _canonical(value: Any) -> str:
    return json.dumps(value)
