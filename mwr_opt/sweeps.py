"""Parameter sweeps: plan, or only check, a problem at every point of a grid or a random sample.

A sweep sets entries of a problem at key paths (:func:`mwr_opt.problem.with_values`,
e.g. ``"limits.velocity[3]"``) to values from a grid (every combination) or a
random sample, and evaluates every point:

- ``feasibility_only``: the seam's path by the hybrid step loop with the velocity
  limits off (:func:`~mwr_opt.strategies.stepping.plan_by_steps`), then Eq. 4
  along it (:func:`~mwr_opt.feasibility.speed_profile`): the fastest constant
  weld speed, the limit that binds and where; no NLP, about a millisecond a point.
- otherwise the full plan (:func:`mwr_opt.strategies.plan`): its duration,
  tracking error and IK calls as well; the fastest speed is the weld speed for
  ``min_time`` and the Eq. 4 bound along the seam for ``track``.

Each point gives one row (:data:`RESULT_COLUMNS` after the parameters). A
point that fails (an invalid value, a solver error, anything) gives a row with
``ok = False`` and the message; it never stops the sweep.

Points run on local processes (default, all cores), serially, or on a Dask
cluster. With an output file every finished row is appended at once to a
journal ``OUT.jsonl`` (flushed and fsynced), so an interrupt or a crash loses
no finished point and ``resume`` runs only the missing ones; ``OUT`` itself
(.parquet or .csv) is written atomically at the end and on an interrupt.

Faults: a point that runs past ``timeout`` gives a "timeout" row and one whose
worker process dies (SIGKILL, a crash) a "worker_died" row; the worker is
replaced and the sweep goes on. An output file that cannot be written (a full
disk, no permission) stops the sweep with a :class:`SweepIOError` naming the
file; the rows journaled before are kept. Worker processes run with one
OpenMP/BLAS thread each; a point's row does not depend on the executor or the
number of workers (docs/reliability.md).
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import errno
import hashlib
import itertools
import json
import logging
import math
import os
import re
import signal
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Generator, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mwr_opt.errors import MwrError, ProblemError
from mwr_opt.problem import (
    _PATH_KEY,
    OBJECTIVES,
    STRATEGIES,
    Problem,
    problem_to_mapping,
    with_values,
)

if TYPE_CHECKING:
    from multiprocessing.connection import Connection

    import pandas as pd

    from mwr_opt.feasibility import SpeedProfile
    from mwr_opt.solution import Solution

__all__ = [
    "EXECUTORS",
    "MODES",
    "RESULT_COLUMNS",
    "TIMEOUT_STATUS",
    "WORKER_DIED_STATUS",
    "Parameter",
    "Point",
    "PointSettings",
    "SweepError",
    "SweepIOError",
    "SweepInterrupted",
    "evaluate_point",
    "journal_path",
    "make_points",
    "parse_assignment",
    "read_journal",
    "results_frame",
    "sweep",
]

logger = logging.getLogger(__name__)

MODES = ("grid", "random")
"""How points are made: every combination of the values, or independent random draws."""

EXECUTORS = ("process", "serial", "dask")
"""Where points run: local worker processes, this process, or a Dask cluster."""

RESULT_SUFFIXES = (".parquet", ".csv")
JOURNAL_SUFFIX = ".jsonl"
JOURNAL_FORMAT = 1
"""Version of the journal layout; a journal of another version is not resumed."""

MAX_POINTS = 1_000_000
"""Most points one sweep may have."""

FORMS = (
    "PATH=START:STOP:COUNT (COUNT evenly spaced values; START:STOP:COUNT:log spaces them "
    "geometrically; --mode random draws from START:STOP or START:STOP:log), PATH=A,B,C "
    "(a list) or PATH=VALUE"
)
"""The accepted forms of a ``--set`` expression, for error messages."""

RESULT_COLUMNS = (
    "ok",
    "feasible",
    "status",
    "requested_speed_m_s",
    "fastest_speed_m_s",
    "weld_speed_m_s",
    "duration_s",
    "max_error_m",
    "ik_calls",
    "binding_joint",
    "binding_side",
    "binding_s_m",
    "solve_time_s",
    "error_type",
    "message",
)
"""The columns of a result row after ``point_id``, ``index`` and the parameters.

ok: the point was evaluated (False: it failed, see error_type and message);
feasible: the requested weld speed can be held (missing when not ok); status:
"feasible", "infeasible" (the limits cannot hold the speed), the status of a
plan that stopped early (e.g. "position_limit") or "error";
requested_speed_m_s: the seam speed [m/s]; fastest_speed_m_s: the fastest
constant weld speed [m/s]: Eq. 4 along the reference path (θ1 fixed) for
``feasibility_only``, ``track`` plans and the paper's strategies, the weld
speed of ``min_time`` plans, the fastest speed an InfeasibleError names;
weld_speed_m_s: the speed the plan welds at [m/s] (full plans only);
duration_s: the plan's duration [s] (full plans only); max_error_m: the
largest TCP distance to the seam [m] (feasibility only: of the reference
path at the requested speed); ik_calls: IK corrections; binding_joint,
binding_side ("min"/"max"), binding_s_m: the velocity limit that stops a
faster weld and where along the seam [m] (``optimal`` plans: the NLP segment
with the smallest speed margin, its middle); solve_time_s: wall time of the
point [s]; error_type: the exception's class name when not ok; message: the
error, or why the point is infeasible.

Eq. 4 with θ1 fixed is what ``feasibility_only`` decides on; a ``track`` NLP
that turns θ1 (a vertical torch's redundancy) can hold a speed above it, so a
full plan may be feasible where ``feasibility_only`` says infeasible.
"""

_FLOAT_COLUMNS = (
    "requested_speed_m_s",
    "fastest_speed_m_s",
    "weld_speed_m_s",
    "duration_s",
    "max_error_m",
    "binding_s_m",
    "solve_time_s",
)
_TEXT_COLUMNS = (
    "point_id",
    "status",
    "binding_joint",
    "binding_side",
    "error_type",
    "message",
)
_HEADER_KEYS = (
    "problem",
    "problem_hash",
    "parameters",
    "mode",
    "samples",
    "seed",
    "points",
    "points_hash",
    "feasibility_only",
    "strategy",
    "objective",
)
"""What identifies a sweep in its journal; a journal is resumed only if all of them match."""

_INTEGER = re.compile(r"[+-]?\d+")
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_PATH = re.compile(r"[A-Za-z0-9_.-]+(?:\[\d+\])?")
_WINDOW_PER_WORKER = 4
"""Points in flight per Dask thread: enough to keep it busy, few enough to stop quickly."""


class SweepError(MwrError, ValueError):
    """A sweep cannot run: a bad ``--set`` expression or argument, or an output file in the way.

    Attributes:
        expression: the expression or argument at fault (e.g. ``"limits.velocity[3]=1:2"``),
            or None when the problem is a file.
        reason: what is wrong, without the expression.
    """

    def __init__(self, reason: str, expression: str | None = None, forms: bool = False) -> None:
        self.expression = expression
        self.reason = reason
        where = f"--set {expression!r}: " if expression is not None else ""
        super().__init__(f"{where}{reason}" + (f"; accepted forms: {FORMS}" if forms else ""))


class SweepIOError(MwrError):
    """A sweep's output file cannot be written (disk full, no permission, folder gone).

    The sweep stops at once; every row journaled before stays in the journal,
    and ``resume`` runs the rest once the file can be written.

    Attributes:
        path: the file that could not be written (the journal or the results file).
        errno: the OSError's error number (e.g. ``errno.ENOSPC``), or None.
        reason: the OSError's text, e.g. ``"No space left on device"``.
        kept: rows in the journal when the sweep stopped (None: not known).
    """

    def __init__(
        self, path: Path, error: OSError, doing: str, kept: int | None = None, hint: str = ""
    ) -> None:
        self.path = path
        self.errno = error.errno
        self.reason = error.strerror or str(error)
        self.kept = kept
        code = f" [{errno.errorcode.get(error.errno, error.errno)}]" if error.errno else ""
        super().__init__(f"{path}: cannot {doing} ({self.reason}{code}){hint}")


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by Ctrl-C (KeyboardInterrupt); the finished points are kept.

    Attributes:
        frame: the finished rows (a DataFrame, as :func:`sweep` returns);
        out: the results file written with them, or None; journal: the journal
        to resume from, or None.
    """

    def __init__(self, frame: pd.DataFrame, out: Path | None, journal: Path | None) -> None:
        self.frame, self.out, self.journal = frame, out, journal
        saved = f"; they are saved in {out}, resume to finish" if out is not None else ""
        super().__init__(f"sweep interrupted after {len(frame)} finished points{saved}")


# --------------------------------------------------------------------------- parameters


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
    if not _PATH.fullmatch(path):
        raise SweepError(
            f"{path!r} is not a key path (like limits.velocity[3] or planner.step)",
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
        raise SweepError(f"{spec!r} is not a range", text, forms=True)
    ends = []
    for name, part in zip(("START", "STOP"), parts[:2], strict=True):
        if not _NUMBER.fullmatch(part) or not math.isfinite(float(part)):
            raise SweepError(f"{name} = {part!r} is not a finite number", text, forms=True)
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
        if not _INTEGER.fullmatch(parts[2]) or not 2 <= int(parts[2]) <= MAX_POINTS:
            raise SweepError(
                f"COUNT = {parts[2]!r} is not a whole number from 2 to {MAX_POINTS}",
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
        return int(item)
    if _NUMBER.fullmatch(item):
        return float(item)
    if item in ("true", "false"):
        return item == "true"
    if item.startswith('"'):
        try:
            value = json.loads(item)
        except ValueError:
            raise SweepError(f"{item} is not a JSON-quoted string", text, forms=True) from None
        if not isinstance(value, str):
            raise SweepError(f"{item} is not a JSON-quoted string", text, forms=True)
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
    seed: int = 0,
) -> list[Point]:
    """The sweep's points: the grid in order (the last parameter fastest), or ``samples`` draws.

    Entries that hold whole numbers (``planner.nlp_steps``) get whole numbers.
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
            raise SweepError(f"samples = {samples!r}: a sample count needs mode 'random'")
        grids = [p.grid(whole) for p, whole in zip(parameters, integer, strict=True)]
        total = math.prod(len(values) for values in grids)
        if total > MAX_POINTS:
            raise SweepError(f"the grid has {total} points, more than {MAX_POINTS}")
        combinations: Iterable[tuple[Any, ...]] = itertools.product(*grids)
    else:
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise SweepError(
                f"samples = {samples!r}: mode 'random' needs a sample count from 1 to {MAX_POINTS}"
            )
        if samples > MAX_POINTS:
            raise SweepError(f"samples = {samples}: more than {MAX_POINTS} points")
        rng = np.random.default_rng(seed)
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
    match = re.fullmatch(r"(.+?)(?:\[(\d+)\])?", path)
    assert match is not None
    value: Any = mapping
    for name in match.group(1).split("."):
        value = value.get(name) if isinstance(value, Mapping) else None
    if match.group(2) is not None:
        index = int(match.group(2))
        value = value[index] if isinstance(value, list) and index < len(value) else None
    return isinstance(value, int) and not isinstance(value, bool)


def _canonical(value: Any) -> str:
    return json.dumps(value)


# --------------------------------------------------------------------------- one point


@dataclass(frozen=True)
class PointSettings:
    """How every point is evaluated: Eq. 4 only, or a full plan with this strategy/objective."""

    feasibility_only: bool = False
    strategy: str | None = None
    objective: str | None = None


def evaluate_point(problem: Problem, point: Point, settings: PointSettings) -> dict[str, Any]:
    """The result row of one point: ``point_id``, ``index``, the values, :data:`RESULT_COLUMNS`.

    Never raises (but for KeyboardInterrupt and SystemExit): an exception
    becomes a row with ``ok = False``, ``status = "error"``, its class name and message.
    """
    started = time.perf_counter()
    row = _blank_row(point)
    try:
        changed = with_values(problem, point.values)
        row["requested_speed_m_s"] = changed.seam.speed
        if settings.feasibility_only:
            row.update(_feasibility(changed))
        else:
            row.update(_full_plan(changed, settings))
    except Exception as error:
        row = _failed_row(point, error)
    row["solve_time_s"] = time.perf_counter() - started
    return row


def _blank_row(point: Point) -> dict[str, Any]:
    """The row of a point before it is evaluated: ok, nothing known yet."""
    return {
        "point_id": point.point_id,
        "index": point.index,
        **point.values,
        "ok": True,
        "feasible": None,
        "status": "",
        **dict.fromkeys(_FLOAT_COLUMNS, math.nan),
        "ik_calls": None,
        "binding_joint": "",
        "binding_side": "",
        "error_type": "",
        "message": "",
    }


def _failed_row(point: Point, error: BaseException) -> dict[str, Any]:
    """The row of a point that failed: ok False, the error's class name and one-line message."""
    return {
        **_blank_row(point),
        "ok": False,
        "status": "error",
        "error_type": type(error).__name__,
        "message": " ".join(str(error).split()) or repr(error),
    }


def _feasibility(problem: Problem) -> dict[str, Any]:
    """Eq. 4 along the reference path (the hybrid loop, velocity limits off); no NLP."""
    from mwr_opt.feasibility import InfeasibleError, require_speed, speed_profile
    from mwr_opt.strategies.stepping import plan_by_steps

    reference = plan_by_steps(problem, True, check_velocity=False)
    row: dict[str, Any] = {
        "max_error_m": reference.stats.max_position_error_m,
        "ik_calls": reference.stats.ik_calls,
    }
    if not reference.complete:
        return {
            **row,
            "feasible": False,
            "status": reference.status.value,
            "message": reference.message,
        }
    speed = problem.seam.speed
    profile = speed_profile(
        speed * reference.t,
        reference.t,
        reference.qd / speed,
        problem.limits.velocity_min,
        problem.limits.velocity_max,
    )
    row.update(_profile_binding(profile))
    try:
        require_speed(profile, speed)
    except InfeasibleError as error:
        return {**row, "feasible": False, "status": "infeasible", "message": str(error)}
    return {**row, "feasible": True, "status": "feasible"}


def _full_plan(problem: Problem, settings: PointSettings) -> dict[str, Any]:
    """The full plan; InfeasibleError is an infeasible row with the fastest speed it names."""
    from mwr_opt.coordinates import JOINT_NAMES
    from mwr_opt.feasibility import InfeasibleError
    from mwr_opt.strategies import plan

    try:
        solution = plan(problem, settings.strategy, objective=settings.objective)
    except InfeasibleError as error:
        return {
            "feasible": False,
            "status": "infeasible",
            "fastest_speed_m_s": error.fastest_overall,
            "binding_joint": JOINT_NAMES[error.joint],
            "binding_side": error.side,
            "binding_s_m": error.s,
            "message": str(error),
        }
    row: dict[str, Any] = {
        "feasible": solution.complete,
        "status": "feasible" if solution.complete else solution.status.value,
        "message": solution.message,
        "ik_calls": solution.stats.ik_calls,
        "max_error_m": solution.stats.max_position_error_m,
    }
    if solution.complete:
        row["duration_s"] = solution.stats.duration_s
    row.update(_plan_speeds(problem, solution))
    speed = problem.seam.speed
    if solution.complete and row["weld_speed_m_s"] < speed * (1 - 1e-9):  # min_time, too slow
        row.update(
            feasible=False,
            status="infeasible",
            message=f"the fastest weld speed {row['weld_speed_m_s']:.6g} m/s the limits allow "
            f"is below the requested {speed:.6g} m/s",
        )
    return row


def _plan_speeds(problem: Problem, solution: Solution) -> dict[str, Any]:
    """Weld speed, fastest speed and binding limit of a plan."""
    from mwr_opt.coordinates import JOINT_NAMES
    from mwr_opt.feasibility import speed_profile

    pipeline = solution.metadata.get("pipeline")
    if isinstance(pipeline, dict):  # the optimal strategy
        weld = float(pipeline["weld_speed_m_s"])
        if pipeline["objective"] == "min_time":
            fastest = weld
        else:
            fastest = float(pipeline.get("eq4_fastest_speed_m_s", math.nan))
        row: dict[str, Any] = {"weld_speed_m_s": weld, "fastest_speed_m_s": fastest}
        margin = np.asarray(solution.step_margin)
        if margin.size:
            k = int(np.argmin(margin))
            row["binding_joint"] = JOINT_NAMES[int(solution.step_binding[k])]
            row["binding_side"] = "max" if solution.step_binding_max[k] else "min"
            row["binding_s_m"] = float(0.5 * (solution.step_arc[k] + solution.step_arc[k + 1]))
        return row
    speed = problem.seam.speed
    row = {"weld_speed_m_s": speed}
    if solution.complete and len(solution.t) > 1:  # a paper strategy: Eq. 4 along its path
        profile = speed_profile(
            speed * solution.t,
            solution.t,
            solution.qd / speed,
            problem.limits.velocity_min,
            problem.limits.velocity_max,
        )
        row.update(_profile_binding(profile))
    return row


def _profile_binding(profile: SpeedProfile) -> dict[str, Any]:
    from mwr_opt.coordinates import JOINT_NAMES

    k = int(np.argmin(profile.upper))
    return {
        "fastest_speed_m_s": max(0.0, profile.fastest),
        "binding_joint": JOINT_NAMES[int(profile.joint_upper[k])],
        "binding_side": str(profile.side_upper[k]),
        "binding_s_m": float(profile.arc[k]),
    }


# --------------------------------------------------------------------------- executors

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Thread counts pinned to 1 in every worker process (see :func:`_pin_threads`)."""

_PARENT_POLL_S = 0.5
"""How often a worker process checks that the sweep's process still lives [s]."""

_POINTS_PER_WORKER = 2
"""Points sent ahead to one worker: the next one waits in its pipe while it runs one."""

_STOP_WAIT_S = 5.0
"""How long an idle worker may take to exit after the sweep ends [s], before it is killed."""

TIMEOUT_STATUS = "timeout"
"""The status of a point that ran longer than the sweep's ``timeout``."""

WORKER_DIED_STATUS = "worker_died"
"""The status of a point whose worker process died under it (killed, crashed, out of memory)."""

_FAULT_HOOK: Callable[[Point], None] | None = None
"""Test hook: called with each point just before it is evaluated (in the worker process).

Tests set it (with the fork start method the workers inherit it) to make one
point hang, raise or kill its worker; None in normal use.
"""


class _PointTimeout(BaseException):
    """Raised in the serial executor by the timer when a point runs too long.

    A BaseException, so that :func:`evaluate_point` does not turn it into an error row.
    """


def _pin_threads() -> None:
    """One thread per worker for OpenMP, OpenBLAS and MKL: N workers use N cores, not N².

    The variables reach the libraries a worker loads after this call (CasADi's
    plugins with a fork start method, everything with spawn); BLAS loaded
    already (numpy, in a forked worker) is limited through threadpoolctl when it
    is installed. The results do not depend on the thread count (measured: see
    docs/reliability.md), so this is about speed and about ruling it out.
    """
    for name in _THREAD_VARIABLES:
        os.environ[name] = "1"
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(1)


def _start_worker() -> None:
    """Set up a worker process: threads pinned, Ctrl-C is the parent's, exit when the parent dies.

    A worker blocked on its pipe may never see EOF when the parent is killed
    (its siblings, forked later, hold the parent's end open), so a daemon thread
    watches the parent.
    """
    _pin_threads()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(_PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="mwr-sweep-parent-watch", daemon=True).start()


def _evaluate(problem: Problem, point: Point, settings: PointSettings) -> dict[str, Any]:
    """:func:`evaluate_point`, after the test hook."""
    if _FAULT_HOOK is not None:
        _FAULT_HOOK(point)
    return evaluate_point(problem, point, settings)


def _worker_main(connection: Connection, problem: Problem, settings: PointSettings) -> None:
    """A worker process: evaluate the points that come through ``connection``, in order.

    Each point's row goes back through ``connection``; None or EOF ends the worker.
    """
    _start_worker()
    while True:
        try:
            point = connection.recv()
        except (EOFError, OSError):
            return
        if point is None:
            return
        row = _evaluate(problem, point, settings)
        try:
            connection.send(row)
        except (EOFError, OSError):
            return
        except Exception as error:  # the row does not pickle
            connection.send(_failed_row(point, error))


def _fault_row(point: Point, status: str, error_type: str, message: str, seconds: float) -> dict:
    """The row of a point the executor gave up on: ok False, ``status``, why."""
    return {
        **_failed_row(point, RuntimeError(message)),
        "status": status,
        "error_type": error_type,
        "solve_time_s": seconds,
    }


def _timeout_row(point: Point, timeout: float, seconds: float, killed: bool) -> dict[str, Any]:
    what = "its worker process was killed and replaced" if killed else "it was stopped"
    logger.warning("sweep point %d timed out after %.3g s", point.index, seconds)
    return _fault_row(
        point,
        TIMEOUT_STATUS,
        "PointTimeout",
        f"the point ran longer than the timeout of {timeout:g} s; {what}, the sweep went on",
        seconds,
    )


def _run_serial(
    problem: Problem, points: Sequence[Point], settings: PointSettings, timeout: float | None
) -> Generator[dict[str, Any], None, None]:
    """Rows of the points evaluated one after another in this process.

    With a timeout, a real-time timer (SIGALRM) stops a point that runs too long;
    it acts when control returns to Python, so a long call into IPOPT ends first.
    """
    if timeout is None:
        for point in points:
            yield _evaluate(problem, point, settings)
        return

    def expire(signum: int, frame: object) -> None:
        raise _PointTimeout

    previous = signal.signal(signal.SIGALRM, expire)
    try:
        for point in points:
            started = time.perf_counter()
            try:
                signal.setitimer(signal.ITIMER_REAL, timeout)
                try:
                    row = _evaluate(problem, point, settings)
                finally:
                    signal.setitimer(signal.ITIMER_REAL, 0)
            except _PointTimeout:
                row = _timeout_row(point, timeout, time.perf_counter() - started, killed=False)
            yield row
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@dataclass(eq=False)
class _Worker:
    """A worker process, its pipe, the points sent to it (the first one running) and since when."""

    process: Any
    connection: Connection
    points: collections.deque[Point] = dataclasses.field(default_factory=collections.deque)
    started: float = 0.0


def _run_processes(
    problem: Problem,
    points: Sequence[Point],
    settings: PointSettings,
    workers: int,
    timeout: float | None = None,
) -> Generator[dict[str, Any], None, None]:
    """Rows as ``workers`` local processes finish them; a dead or timed-out worker is replaced.

    Each worker has its own pipe and at most :data:`_POINTS_PER_WORKER` points
    sent ahead, so the sweep knows which point each one runs and since when: a
    point past ``timeout`` [s] (counted from when its worker takes it) has its
    worker killed (SIGKILL) and gives a "timeout" row; a worker that dies under
    a point (killed from outside, a crash) gives a "worker_died" row. Either way
    a new worker takes over and the points sent ahead run again, so no other
    point is lost or run twice into the journal.
    """
    import multiprocessing
    from multiprocessing.connection import wait

    # the platform's start method: fork on Linux up to Python 3.13 (no re-import, no
    # __main__ guard needed in scripts), spawn or forkserver elsewhere
    context = multiprocessing.get_context()
    queue = collections.deque(points)
    pool: list[_Worker] = []

    def start() -> _Worker:
        parent_end, child_end = context.Pipe()
        process = context.Process(
            target=_worker_main,
            args=(child_end, problem, settings),
            name="mwr-sweep-worker",
            daemon=True,
        )
        process.start()
        child_end.close()
        return _Worker(process, parent_end)

    def feed() -> None:
        for worker in pool:
            while queue and len(worker.points) < _POINTS_PER_WORKER:
                point = queue.popleft()
                try:
                    worker.connection.send(point)
                except OSError:  # the worker is gone: its sentinel says so next
                    queue.appendleft(point)
                    break
                if not worker.points:
                    worker.started = time.monotonic()
                worker.points.append(point)

    def retire(worker: _Worker) -> tuple[Point, float]:
        """Kill ``worker``, put its waiting points back, start another if work is left."""
        point = worker.points.popleft()
        seconds = time.monotonic() - worker.started
        queue.extendleft(reversed(worker.points))
        _stop_worker(worker, kill=True)
        pool.remove(worker)
        if queue:
            pool.append(start())
        feed()
        return point, seconds

    try:
        pool.extend(start() for _ in range(min(workers, len(queue))))
        feed()
        while any(worker.points for worker in pool):
            busy = [worker for worker in pool if worker.points]
            limit = None
            if timeout is not None:
                now = time.monotonic()
                limit = max(0.0, min(w.started + timeout - now for w in busy))
            wait([w.connection for w in busy] + [w.process.sentinel for w in busy], timeout=limit)
            for worker in busy:
                row = _receive(worker)
                if row is not None:
                    worker.points.popleft()
                    worker.started = time.monotonic()
                    feed()
                    yield row
                elif not worker.process.is_alive():
                    code = worker.process.exitcode
                    point, seconds = retire(worker)
                    logger.warning(
                        "sweep point %d: its worker process died (%s)", point.index, _exit(code)
                    )
                    yield _fault_row(
                        point,
                        WORKER_DIED_STATUS,
                        "WorkerDied",
                        f"the worker process running this point died ({_exit(code)}); a new "
                        "worker took its place, the sweep went on",
                        seconds,
                    )
                elif timeout is not None and time.monotonic() - worker.started >= timeout:
                    point, seconds = retire(worker)
                    yield _timeout_row(point, timeout, seconds, killed=True)
    finally:
        for worker in pool:
            _stop_worker(worker, kill=bool(worker.points))


def _receive(worker: _Worker) -> dict[str, Any] | None:
    """The row ``worker`` sent, or None (none yet, or the pipe broke)."""
    try:
        if worker.connection.poll():
            row: dict[str, Any] = worker.connection.recv()
            return row
    except (EOFError, OSError):
        pass
    return None


def _stop_worker(worker: _Worker, kill: bool) -> None:
    """End a worker: ask an idle one to exit, kill a busy one (its points are not journaled)."""
    process = worker.process
    if kill:
        process.kill()
    else:
        with contextlib.suppress(OSError):
            worker.connection.send(None)
    process.join(_STOP_WAIT_S)
    if process.is_alive():
        process.kill()
        process.join()
    worker.connection.close()
    process.close()


def _exit(code: int | None) -> str:
    """How a process ended: ``"killed by SIGKILL"``, ``"exit code 1"``."""
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def _run_dask(
    problem: Problem,
    points: Sequence[Point],
    settings: PointSettings,
    scheduler: object,
    workers: int | None,
) -> Generator[dict[str, Any], None, None]:
    """Rows as the Dask workers finish them (``scheduler``: an address, a Client, or None)."""
    try:
        import distributed
    except ImportError as error:
        raise SweepError(
            "executor 'dask' needs dask.distributed: pip install 'mwr-opt[dask]'"
        ) from error

    own_client = not isinstance(scheduler, distributed.Client)
    cluster = None
    try:
        if isinstance(scheduler, distributed.Client):
            client = scheduler
        elif scheduler is None:
            cluster = distributed.LocalCluster(
                n_workers=workers or _default_workers(), threads_per_worker=1, processes=True
            )
            client = distributed.Client(cluster)
        else:
            client = distributed.Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as error:
        raise SweepError(f"cannot connect to the Dask scheduler {scheduler!r}: {error}") from error
    run = uuid.uuid4().hex[:8]
    submitted: dict[str, tuple[Any, Point]] = {}  # key → (future, point), while in flight
    try:
        shared = client.scatter(problem, broadcast=True, hash=False)
        threads = max(1, sum(client.nthreads().values()))
        queue = iter(points)

        def submit(point: Point) -> Any:
            key = f"mwr-sweep-{run}-{point.point_id}"
            future = client.submit(evaluate_point, shared, point, settings, key=key, pure=False)
            submitted[key] = (future, point)
            return future

        finished = distributed.as_completed(
            [submit(point) for point in itertools.islice(queue, threads * _WINDOW_PER_WORKER)]
        )
        for future in finished:
            _, point = submitted.pop(future.key)
            try:
                row = future.result()
            except Exception as error:  # the worker died or the task was lost
                row = _failed_row(point, error)
            future.release()
            yield row
            following = next(queue, None)
            if following is not None:
                finished.add(submit(following))
    finally:
        client.cancel([future for future, _ in submitted.values()])
        if own_client:
            client.close()
        if cluster is not None:
            cluster.close()


def _default_workers() -> int:
    """The CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


# --------------------------------------------------------------------------- files


def journal_path(out: str | Path) -> Path:
    """The journal of a results file: ``OUT.jsonl`` next to it."""
    out = Path(out)
    return out.with_name(out.name + JOURNAL_SUFFIX)


def read_journal(path: str | Path) -> tuple[dict[str, Any] | None, list[dict[str, Any]], int]:
    """(header, rows, valid bytes) of a journal; a torn last line (no newline) is left out.

    Rows keep their first occurrence per point_id. valid bytes: the length of the
    complete lines, where appending may continue.

    Raises:
        SweepError: the file cannot be read, or a complete line is not a JSON object.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise SweepError(f"{path}: cannot read the journal ({error.strerror or error})") from error
    end = data.rfind(b"\n") + 1  # what follows the last newline is a torn line
    header: dict[str, Any] | None = None
    rows: dict[str, dict[str, Any]] = {}
    for number, line in enumerate(data[:end].splitlines(), start=1):
        try:
            record = json.loads(line)
        except ValueError:
            record = None
        if not isinstance(record, dict):
            raise SweepError(
                f"{path}: line {number} is not a JSON object; the journal is damaged "
                "(start over with --force, or remove that line)"
            )
        if number == 1:
            if record.get("journal") != "mwr-opt sweep":
                raise SweepError(f"{path}: not a journal of mwr-opt sweep (line 1)")
            header = record
        elif "point_id" in record:
            rows.setdefault(str(record["point_id"]), record)
    return header, list(rows.values()), end if header is not None else 0


def results_frame(rows: Sequence[Mapping[str, Any]], paths: Sequence[str]) -> pd.DataFrame:
    """Rows as a DataFrame ordered by index: point_id, index, the parameters, RESULT_COLUMNS."""
    import pandas as pd

    columns = ["point_id", "index", *paths, *RESULT_COLUMNS]
    frame = pd.DataFrame.from_records(list(rows), columns=columns)
    frame = frame.astype(
        {
            "index": "int64",
            "ok": "bool",
            "feasible": "boolean",
            "ik_calls": "Int64",
            **dict.fromkeys(_FLOAT_COLUMNS, "float64"),
            **dict.fromkeys(_TEXT_COLUMNS, "str"),
        }
    )
    return frame.sort_values("index", kind="stable").reset_index(drop=True)


def _write_results(frame: pd.DataFrame, path: Path) -> None:
    """Write ``frame`` to ``path`` (.parquet or .csv) through a temporary file and os.replace."""
    try:
        descriptor, temporary = tempfile.mkstemp(
            dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix
        )
    except OSError as error:
        raise SweepIOError(path, error, "write the results") from error
    try:
        with os.fdopen(descriptor, "wb") as handle:
            os.chmod(temporary, 0o666 & ~_umask())  # mkstemp's file is private (0600)
            if path.suffix.lower() == ".csv":
                frame.to_csv(handle, index=False)
            else:
                frame.to_parquet(handle, index=False, engine="pyarrow")
        os.replace(temporary, path)
    except BaseException as error:
        Path(temporary).unlink(missing_ok=True)
        if isinstance(error, OSError):
            raise SweepIOError(path, error, "write the results") from error
        raise


def _json_scalar(value: object) -> Any:
    """numpy scalars as Python numbers in the journal."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def _umask() -> int:
    """The process's file creation mask (reading it means setting it for a moment)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class _Journal:
    """The append-only journal: one JSON line per finished row, flushed and fsynced.

    A write that fails (disk full, the file gone read-only) is a SweepIOError
    naming the file; what it may have left is a torn last line, which
    :func:`read_journal` leaves out, so every row written before stays readable.
    """

    def __init__(self, path: Path, header: dict[str, Any], keep: int, rows: int) -> None:
        self.path = path
        self.rows = rows
        new = keep == 0
        try:
            self.handle = open(path, "r+b" if not new else "wb")
            self.handle.truncate(keep)  # drop a torn last line before appending
            self.handle.seek(keep)
        except OSError as error:
            raise SweepIOError(path, error, "write the journal", rows) from error
        if new:
            self._write(header)
            self.rows = 0

    def _write(self, record: Mapping[str, Any]) -> None:
        line = json.dumps(record, default=_json_scalar).encode("utf-8") + b"\n"
        try:
            self.handle.write(line)
            self.handle.flush()
            os.fsync(self.handle.fileno())
        except OSError as error:
            raise SweepIOError(
                self.path,
                error,
                "append to the journal",
                self.rows,
                f"; the sweep stopped, the {self.rows} rows journaled before are kept, "
                "resume (--resume) once the file can be written",
            ) from error

    def append(self, row: Mapping[str, Any]) -> None:
        self._write(row)
        self.rows += 1

    def close(self) -> None:
        with contextlib.suppress(OSError):  # a full disk may fail the last flush too
            self.handle.close()


def _prepare_output(
    out: str | Path | None, header: dict[str, Any], resume: bool, force: bool
) -> tuple[Path | None, Path | None, list[dict[str, Any]], int]:
    """(results path, journal path, rows done, valid journal bytes) after the file checks."""
    if out is None:
        if resume:
            raise SweepError("resume needs the results file (out) of the sweep to resume")
        return None, None, [], 0
    path = Path(out)
    if path.suffix.lower() not in RESULT_SUFFIXES:
        raise SweepError(
            f"{path}: unknown results file type {path.suffix!r}; use {' or '.join(RESULT_SUFFIXES)}"
        )
    if not path.parent.is_dir():
        raise SweepError(f"{path}: folder {str(path.parent)!r} does not exist")
    journal = journal_path(path)
    if resume and force:
        raise SweepError("resume and force exclude each other: continue, or start over")
    if not resume:
        existing = [str(p) for p in (path, journal) if p.exists()]
        if existing and not force:
            raise SweepError(
                f"{' and '.join(existing)} already exist; resume (--resume) to continue that "
                "sweep, or force (--force) to start over"
            )
        for old_file in (journal, path):
            try:
                old_file.unlink(missing_ok=True)
            except OSError as error:
                raise SweepIOError(old_file, error, "remove the old file") from error
        return path, journal, [], 0
    if not journal.exists():
        if path.exists():
            raise SweepError(
                f"{path} exists but its journal {journal} does not, so there is nothing to "
                "resume from; start over with --force or choose another --out"
            )
        return path, journal, [], 0
    old, rows, keep = read_journal(journal)
    if old is not None:
        differences = [
            f"{key} {header[key]!r} here, {old.get(key)!r} in the journal"
            for key in ("format", *_HEADER_KEYS)
            if header[key] != old.get(key)
        ]
        if differences:
            raise SweepError(
                f"{journal} belongs to another sweep ({'; '.join(differences)}); run the same "
                "sweep to resume it, or start over with --force"
            )
    return path, journal, rows, keep


# --------------------------------------------------------------------------- the sweep


def sweep(
    problem: Problem,
    parameters: Mapping[str, object] | Sequence[str | Parameter],
    mode: str = "grid",
    samples: int | None = None,
    seed: int = 0,
    strategy: str | None = None,
    objective: str | None = None,
    feasibility_only: bool = False,
    executor: str = "process",
    workers: int | None = None,
    scheduler: object = None,
    out: str | Path | None = None,
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
    timeout: float | None = None,
) -> pd.DataFrame:
    """Evaluate ``problem`` at every point of a sweep: one row per point, as a DataFrame.

    parameters: key path → values, each a sequence (a list, a numpy array), one
    value, or an expression string ``"0.05:0.5:20"`` (see :func:`parse_assignment`);
    or a list of ``"PATH=VALUES"`` expressions. mode: "grid" (every combination,
    the last parameter fastest) or "random" (``samples`` independent draws, from
    ``seed``). feasibility_only: Eq. 4 along the reference path instead of a full
    plan with ``strategy`` and ``objective`` (defaults: the problem's).
    executor: "process" (``workers`` local processes, default all CPUs),
    "serial", or "dask" (``scheduler``: an address such as "tcp://host:8786", a
    ``distributed.Client``, or None for a local cluster of ``workers`` processes).
    out: results file (.parquet or .csv), written at the end; each finished row
    goes at once to the journal ``OUT.jsonl``. resume: run only the points the
    journal lacks (an existing journal or results file is otherwise an error,
    unless ``force`` starts over). progress: a tqdm bar on stderr (terminals only).
    timeout: the longest a point may run [s] (None: no limit); a point that runs
    longer gives a row with ``ok = False`` and status :data:`TIMEOUT_STATUS`, and
    the sweep goes on (process executor: its worker is killed and replaced;
    serial: a timer stops it when control returns to Python; not for Dask).
    A worker process that dies under a point (killed, crashed) gives that point
    a row with status :data:`WORKER_DIED_STATUS`; a new worker runs the rest.

    Returns the rows of every point, ordered by index; ``frame.attrs`` holds the
    problem name, the swept paths, the mode, the executor and its number of
    workers (None: a Dask cluster's), the number of points run now and taken
    from the journal, and the wall time [s].

    Raises:
        SweepError: a bad argument or expression, a results file in the way, or a journal
            of another sweep.
        SweepIOError: the journal or the results file cannot be written (a full disk, no
            permission); the sweep stops, the journaled rows are kept.
        ProblemError: a key path names no entry of the problem.
        SweepInterrupted: (a KeyboardInterrupt) Ctrl-C; the finished rows are in the
            results file and the journal.
    """
    started = time.perf_counter()
    settings = _settings(feasibility_only, strategy, objective)
    _check_choice(executor, EXECUTORS, "executor")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise SweepError(f"workers = {workers!r}: expected a whole number of at least 1")
    if scheduler is not None and executor != "dask":
        raise SweepError(f"a scheduler is for executor 'dask', not {executor!r}")
    _check_timeout(timeout, executor)
    swept = _parameters(parameters, mode)
    points = make_points(problem, swept, mode, samples, seed)
    _check_paths(problem, points[0])
    paths = [parameter.path for parameter in swept]
    header = _header(problem, swept, mode, samples, seed, points, settings)
    path, journal_file, done, keep = _prepare_output(out, header, resume, force)
    known = {point.point_id for point in points}
    rows = [row for row in done if row.get("point_id") in known]
    finished = {str(row["point_id"]) for row in rows}
    todo = [point for point in points if point.point_id not in finished]
    resumed = len(rows)
    count = min(workers or _default_workers(), max(len(todo), 1))

    def frame_now() -> pd.DataFrame:
        frame = results_frame(rows, paths)
        frame.attrs.update(
            problem=problem.name,
            source=problem.source,
            parameters=paths,
            mode=mode,
            feasibility_only=feasibility_only,
            executor=executor,
            workers=_worker_count(executor, count, workers, scheduler),
            points=len(points),
            new_points=len(rows) - resumed,
            resumed_points=resumed,
            wall_time_s=time.perf_counter() - started,
        )
        return frame

    journal = _Journal(journal_file, header, keep, len(done)) if journal_file is not None else None
    bar = _progress_bar(len(points), resumed, progress)
    failed = sum(not row.get("ok", False) for row in rows)
    infeasible = sum(row.get("feasible") is False for row in rows)
    try:
        if executor == "serial":
            results = _run_serial(problem, todo, settings, timeout)
        elif executor == "process":
            results = _run_processes(problem, todo, settings, count, timeout)
        else:
            results = _run_dask(problem, todo, settings, scheduler, workers)
        with contextlib.closing(results):
            for row in results:
                rows.append(row)  # first, so a Ctrl-C during the journal write cannot drop it
                if journal is not None:
                    try:
                        journal.append(row)
                    except SweepIOError:
                        rows.pop()  # the results file holds exactly the journaled rows
                        raise
                failed += not row["ok"]
                infeasible += row["feasible"] is False
                bar(failed, infeasible)
    except KeyboardInterrupt as interrupt:
        frame = frame_now()
        if path is not None:
            _write_results(frame, path)
        logger.warning("sweep interrupted: %d of %d points finished", len(frame), len(points))
        raise SweepInterrupted(frame, path, journal_file) from interrupt
    except SweepIOError as error:
        logger.error("sweep stopped: %s", error)
        if path is not None and rows and error.path != path:
            with contextlib.suppress(SweepIOError):  # the disk may be full for it, too
                _write_results(frame_now(), path)
        raise
    except BaseException:
        if path is not None and rows:
            _write_results(frame_now(), path)
        raise
    finally:
        bar.close()
        if journal is not None:
            journal.close()
    frame = frame_now()
    if path is not None:
        _write_results(frame, path)
    return frame


def _worker_count(executor: str, count: int, workers: int | None, scheduler: object) -> int | None:
    """Processes that ran the points; None for a Dask cluster started elsewhere."""
    if executor == "serial":
        return 1
    if executor == "process":
        return count
    return (workers or _default_workers()) if scheduler is None else None


def _check_timeout(timeout: object, executor: str) -> None:
    if timeout is None:
        return
    if (
        isinstance(timeout, bool)
        or not isinstance(timeout, int | float)
        or not math.isfinite(timeout)
        or timeout <= 0
    ):
        raise SweepError(f"timeout = {timeout!r}: expected a number of seconds above 0")
    if executor == "dask":
        raise SweepError(
            "a timeout is for executors 'process' and 'serial'; a Dask task cannot be "
            "stopped once it runs (use distributed's worker lifetime options instead)"
        )
    if executor == "serial" and threading.current_thread() is not threading.main_thread():
        raise SweepError(
            "a timeout with executor 'serial' needs the main thread (it uses SIGALRM); "
            "use executor 'process'"
        )


def _settings(feasibility_only: bool, strategy: str | None, objective: str | None) -> PointSettings:
    if feasibility_only and (strategy is not None or objective is not None):
        raise SweepError(
            "a strategy or an objective is for full plans; feasibility_only "
            "(--feasibility-only) plans nothing"
        )
    if strategy is not None:
        _check_choice(strategy, STRATEGIES, "strategy")
    if objective is not None:
        _check_choice(objective, OBJECTIVES, "objective")
    return PointSettings(bool(feasibility_only), strategy, objective)


def _check_choice(value: object, choices: Sequence[str], name: str) -> None:
    if value not in choices:
        raise SweepError(f"{name} = {value!r}: expected one of {', '.join(map(repr, choices))}")


def _check_paths(problem: Problem, point: Point) -> None:
    """Raise the ProblemError of a key path that names no entry; bad values fail their point."""
    try:
        with_values(problem, point.values)
    except ProblemError as error:
        if error.key == _PATH_KEY:
            raise


def _header(
    problem: Problem,
    parameters: Sequence[Parameter],
    mode: str,
    samples: int | None,
    seed: int,
    points: Sequence[Point],
    settings: PointSettings,
) -> dict[str, Any]:
    """The journal's first line: what the sweep is, compared on resume."""
    mapping = json.dumps(problem_to_mapping(problem), sort_keys=True)
    ids = "\n".join(point.point_id for point in points)
    return {
        "journal": "mwr-opt sweep",
        "format": JOURNAL_FORMAT,
        "problem": problem.name,
        "problem_hash": hashlib.sha256(mapping.encode()).hexdigest()[:16],
        "parameters": [parameter.path for parameter in parameters],
        "mode": mode,
        "samples": samples,
        "seed": seed if mode == "random" else None,
        "points": len(points),
        "points_hash": hashlib.sha256(ids.encode()).hexdigest()[:16],
        **dataclasses.asdict(settings),
    }


class _Bar:
    """A tqdm bar (points done, failed, infeasible, time left), or nothing."""

    def __init__(self, bar: Any) -> None:
        self._bar = bar

    def __call__(self, failed: int, infeasible: int) -> None:
        if self._bar is not None:
            self._bar.set_postfix_str(f"failed {failed}, infeasible {infeasible}", refresh=False)
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _progress_bar(total: int, done: int, enabled: bool) -> _Bar:
    if not enabled:
        return _Bar(None)
    from tqdm import tqdm

    class Quiet(tqdm):
        """No monitor thread: worker processes may be forked after the bar starts."""

        monitor_interval = 0

    return _Bar(
        Quiet(
            total=total,
            initial=done,
            desc="sweep",
            unit="pt",
            file=sys.stderr,
            disable=None,  # on a terminal only
            dynamic_ncols=True,
            smoothing=0.1,
        )
    )
