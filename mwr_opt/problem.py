"""Planning problems: frozen value types, TOML loading and validation.

A problem file (TOML, SI units) describes the robot geometry, the joint limits,
the start configuration, the seam and the planner settings. Loading validates
everything once and raises :class:`~mwr_opt.errors.ProblemError` naming the
file, the key path, the bad value and what is expected.
"""

from __future__ import annotations

import contextvars
import dataclasses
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
from mwr_opt.job_spec import (
    PROCESS_KEYS,
    JobSeam,
    Process,
    load_process,
    load_weave,
    process_mapping,
    weave_mapping,
)
from mwr_opt.problem_values import (
    VALID_RANGES,
)
from mwr_opt.problem_values import ValueEquality as _ValueEquality
from mwr_opt.problem_values import choice as _choice
from mwr_opt.problem_values import count as _count
from mwr_opt.problem_values import did_you_mean as _did_you_mean
from mwr_opt.problem_values import fail as _fail
from mwr_opt.problem_values import frozen_array as _frozen_array
from mwr_opt.problem_values import joint_array as _joint_array
from mwr_opt.problem_values import number as _number
from mwr_opt.problem_values import required as _required
from mwr_opt.problem_values import required_table as _required_table
from mwr_opt.problem_values import table_of as _table
from mwr_opt.problem_values import text_value as _text
from mwr_opt.problem_values import vector as _vector
from mwr_opt.seam_spec import (
    SHAPE_KEYS,
    START_OPTION_KEYS,
    SeamShape,
    StartOptions,
    Torch,
    load_shape,
    load_start_options,
    load_torch,
    shape_mapping,
    start_options_mapping,
    torch_mapping,
)
from mwr_opt.singularity import check_not_singular
from mwr_opt.weave import Weave

__all__ = [
    "KEY_PATH",
    "PATH_ALIASES",
    "VALID_RANGES",
    "Geometry",
    "Limits",
    "PlannerSettings",
    "Problem",
    "Seam",
    "SeamShape",
    "StartOptions",
    "Torch",
    "Weights",
    "load_problem",
    "problem_from_mapping",
    "problem_to_mapping",
    "with_values",
]

STRATEGIES = ("optimal", "ik", "screw", "hybrid")
OBJECTIVES = ("track", "min_time")
REDUNDANCY_CHOICES = ("use", "fixed")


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
    jerk: [m/s³, rad/s³] (symmetric); position_min/max: [m, rad]; effort: the
    drives' force and torque limits [N, N·m], or None (the problem gives none): only
    the URDF and joint limits file carry them, the planner does not read them.
    """

    velocity_min: np.ndarray
    velocity_max: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    position_min: np.ndarray
    position_max: np.ndarray
    effort: np.ndarray | None = None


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
    angle_threshold: with ``torch.orientation = "seam"``, the angle between the
    torch and its direction d(s) that triggers one too [rad];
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
    angle_threshold: float = 1e-6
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

    A weld job (docs/design.md, "The weld as a process"): ``seam``, ``torch``,
    ``weave`` and ``process`` are those of its first seam, ``later_seams`` the
    seams welded after it (``[[seams]]``), ``home`` the configuration it starts
    from and returns to (None: it starts at the first approach point).
    """

    name: str
    description: str
    geometry: Geometry
    limits: Limits
    start_q: np.ndarray | None
    seam: Seam | SeamShape
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    source: str = "<mapping>"
    torch: Torch = field(default_factory=Torch)
    start: StartOptions = field(default_factory=StartOptions)
    weave: Weave | None = None
    process: Process = field(default_factory=Process)
    home: np.ndarray | None = None
    later_seams: tuple[JobSeam, ...] = ()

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

    @property
    def seams(self) -> tuple[JobSeam, ...]:
        """Every seam of the job in the order welded (the first one first)."""
        if not isinstance(self.seam, SeamShape):
            return ()  # the paper's form: one seam, from start.q (``seam`` itself)
        return (JobSeam(self.seam, self.torch, self.weave, self.process), *self.later_seams)

    def seam_problem(self, index: int) -> Problem:
        """The problem of the job's seam ``index`` alone: its seam, torch, weave and process,
        the file's robot, limits, start options and planner (no home, no other seams)."""
        seam = self.seams[index] if self.seams else None
        token = _LOADING.set(True)
        try:
            if seam is None:  # the paper's form: one seam
                return dataclasses.replace(self, home=None, later_seams=())
            return dataclasses.replace(
                self,
                seam=seam.seam,
                torch=seam.torch,
                weave=seam.weave,
                process=seam.process,
                home=None,
                later_seams=(),
            )
        finally:
            _LOADING.reset(token)

    @property
    def is_job(self) -> bool:
        """Whether the plan is more than one seam's weld: several seams, a home, approach,
        dwells, run-in or run-out (only the optimal strategy plans those)."""
        return bool(self.later_seams) or self.home is not None or not self.process.plain

    def with_values(self, assignments: Mapping[str, object]) -> Problem:
        """This problem with entries changed, validated again: see :func:`with_values`."""
        return with_values(self, assignments)

    def starting_at(self, q: np.ndarray) -> Problem:
        """This problem with the start ``q`` (6,) [m, rad] the planner found by IK.

        The start options (which found it) are then spent: the result holds the
        default ones. ``q`` must already be checked (:mod:`mwr_opt.start` puts it on
        the seam, inside the position limits, off the singular sets).
        """
        token = _LOADING.set(True)
        try:
            return dataclasses.replace(
                self, start_q=_frozen_array(q, (_N_COORDS,)), start=StartOptions()
            )
        finally:
            _LOADING.reset(token)


# --- loading -------------------------------------------------------------------------------

MAX_FILE_BYTES = 1_000_000
"""Largest problem file accepted [bytes]; bigger files are refused before parsing."""

_N_COORDS = 6  # (y, θ1..θ5)
_FILE_KEY = "<file>"
_ROOT_KEY = "<root>"

_TOP_KEYS = (
    "name",
    "description",
    "robot",
    "limits",
    "start",
    "seam",
    "seams",
    "torch",
    "weave",
    "process",
    "planner",
)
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
    "effort",
)
_START_KEYS = ("q", "q_deg", *START_OPTION_KEYS)
_PAPER_SEAM_KEYS = ("velocity", "duration", "length")
_SEAM_KEYS = (*_PAPER_SEAM_KEYS, *SHAPE_KEYS)
_PLANNER_UNITS = {
    "step": "[s]",
    "error_threshold": "[m]",
    "angle_threshold": "[rad]",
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
    process_table = _table(root.get("process", {}), "process", source, PROCESS_KEYS)
    home = _home(process_table, limits, source)
    file_process = load_process(process_table, "process", source)
    if "seams" in root:
        if "seam" in root:
            raise _fail(
                source, "seams", "[[seams]]", "either [seam] or [[seams]] (a job), not both"
            )
        first, later, options = _job_seams(root, file_process, source)
        seam: Seam | SeamShape
        seam, torch, weave, process, start_q = (
            first.seam,
            first.torch,
            first.weave,
            first.process,
            None,
        )
    else:
        seam, torch, start_q, options = _single_seam(root, limits, source)
        weave = load_weave(root.get("weave"), "weave", source)
        process, later = file_process, ()
    planner = _planner(root, source)
    token = _LOADING.set(True)
    try:
        return Problem(
            name=name,
            description=description,
            geometry=robot,
            limits=limits,
            start_q=None if start_q is None else _frozen_array(start_q, (_N_COORDS,)),
            seam=seam,
            planner=planner,
            source=source,
            torch=torch,
            start=options,
            weave=weave,
            process=process,
            home=None if home is None else _frozen_array(home, (_N_COORDS,)),
            later_seams=later,
        )
    finally:
        _LOADING.reset(token)


def _single_seam(
    root: Mapping[str, Any], limits: Limits, source: str
) -> tuple[Seam | SeamShape, Torch, tuple[float, ...] | None, StartOptions]:
    """[seam] (the paper's form or by its geometry), [torch] and [start] of a one-seam file."""
    seam_table = _required_table(root, "seam", source, _SEAM_KEYS)
    paper = "velocity" in seam_table or (
        "kind" not in seam_table and any(key in seam_table for key in _PAPER_SEAM_KEYS)
    )
    torch = load_torch(root.get("torch"), source, "hold" if paper else "seam")
    if paper and torch.orientation == "seam":
        raise _fail(
            source,
            "torch.orientation",
            "seam",
            "'hold' with the paper's form of a seam (seam.velocity, from start.q); to weld "
            "at torch angles give the seam by its geometry (seam.kind = 'line', start, end, "
            "speed)",
        )
    if paper:
        start_table = _required_table(root, "start", source, _START_KEYS)
    else:
        start_table = _table(root.get("start", {}), "start", source, _START_KEYS)
    start_q = _start_q(start_table, limits, source, required=paper)
    options = load_start_options(start_table, source)
    if start_q is not None:
        _no_start_options(start_table, source)
    elif torch.orientation == "hold":
        raise _fail(
            source,
            "start.q",
            None,
            "6 numbers (y, θ1..θ5) [m, rad] with torch.orientation = 'hold' (the start's "
            "orientation is kept along the seam); or set torch.orientation = 'seam' with "
            "travel and work angles, and the planner finds the start by IK",
        )
    if not paper and torch.orientation == "hold" and "normal" in seam_table and "weave" not in root:
        raise _fail(
            source,
            "seam.normal",
            seam_table["normal"],
            "no seam.normal with torch.orientation = 'hold': the torch keeps the start's "
            "orientation, and the normal only sets the frame of torch angles ('seam') or a "
            "weave's direction; leave it out, or set torch.orientation = 'seam'",
        )
    seam = _seam(seam_table, source) if paper else load_shape(seam_table, source, torch.orientation)
    return seam, torch, start_q, options


_JOB_SEAM_KEYS = (*SHAPE_KEYS, "torch", "weave", "process")


def _job_seams(
    root: Mapping[str, Any], file_process: Process, source: str
) -> tuple[JobSeam, tuple[JobSeam, ...], StartOptions]:
    """[[seams]]: every seam with its torch, weave and process over the file's; the start
    options (each seam's start is found by IK)."""
    entries = root["seams"]
    if not isinstance(entries, list | tuple) or not entries:
        raise _fail(source, "seams", entries, "an array of seam tables ([[seams]]), at least one")
    start_table = _table(root.get("start", {}), "start", source, _START_KEYS)
    for key in ("q", "q_deg"):
        if key in start_table:
            raise _fail(
                source,
                f"start.{key}",
                start_table[key],
                "no start.q in a job of [[seams]]: the planner finds each seam's start by IK "
                "(the start options apply to every seam); plan a single [seam] to give its start",
            )
    options = load_start_options(start_table, source)
    file_torch = load_torch(root.get("torch"), source, "seam")
    file_weave = load_weave(root.get("weave"), "weave", source)
    seams = []
    for index, entry in enumerate(entries):
        prefix = f"seams[{index}]"
        entry = _table(entry, prefix, source, _JOB_SEAM_KEYS)
        torch = load_torch(entry.get("torch"), source, "seam", f"{prefix}.torch", file_torch)
        if torch.orientation == "hold":
            raise _fail(
                source,
                f"{prefix}.torch.orientation",
                "hold",
                "'seam' in a job of [[seams]]: 'hold' keeps the orientation of a given start.q, "
                "and each seam of a job starts where the IK puts it",
            )
        shape = {key: value for key, value in entry.items() if key in SHAPE_KEYS}
        seams.append(
            JobSeam(
                load_shape(shape, source, torch.orientation, prefix),
                torch,
                load_weave(entry.get("weave"), f"{prefix}.weave", source, file_weave),
                load_process(entry.get("process"), f"{prefix}.process", source, file_process),
            )
        )
    return seams[0], tuple(seams[1:]), options


def _home(table: Mapping[str, Any], limits: Limits, source: str) -> tuple[float, ...] | None:
    """process.home: the configuration the job starts from and returns to, inside the limits."""
    if "home" not in table:
        return None
    home = _vector(table["home"], "process.home", source, _N_COORDS, unit="[m, rad]")
    _check_within_limits(home, home, "process.home", limits, source, in_degrees=False)
    return home


# --- back to a mapping; changed values -----------------------------------------------------

_PATH_KEY = "<key path>"
"""The key of a ProblemError whose value is a key path that names no entry of the problem."""

KEY_PATH = re.compile(r"[A-Za-z0-9_-]+(?:\[\d+\])?(?:\.[A-Za-z0-9_-]+(?:\[\d+\])?)*")
"""A key path's form: dotted keys, each maybe indexed (``seams[1].weave.amplitude``)."""
_SEGMENT = re.compile(r"([A-Za-z0-9_-]+)(?:\[(\d+)\])?")
_PATH_EXAMPLES = "e.g. limits.velocity[3], planner.step, seam.velocity[0], planner.weights.vehicle"
PATH_ALIASES = {"planner.nlp_steps": "planner.nlp_segments"}
"""Older key paths that name the same entry as a newer one (older name → newer name)."""

_OTHER_FORMS = (
    "start.q",
    *(f"start.{option}" for option in START_OPTION_KEYS),
    "limits.velocity_min",
    "limits.velocity_max",
    "seam.length",
    "seam.duration",
    "seam.speed",
    "start.q_deg",
    "planner.nlp_steps",
    "limits.effort",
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
    data: dict[str, Any] = {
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
            **({} if limits.effort is None else {"effort": _plain(limits.effort)}),
        },
        "start": (
            {"q": _plain(problem.start_q)}
            if problem.start_q is not None
            else start_options_mapping(problem.start)
        ),
        "seam": (
            shape_mapping(problem.seam)
            if isinstance(problem.seam, SeamShape)
            else {
                "velocity": _plain(problem.seam.velocity),
                "duration": _plain(problem.seam.duration),
            }
        ),
        "torch": torch_mapping(problem.torch),
        "planner": {
            "strategy": planner.strategy,
            "step": _plain(planner.step),
            "error_threshold": _plain(planner.error_threshold),
            "angle_threshold": _plain(planner.angle_threshold),
            "max_step_angle": _plain(planner.max_step_angle),
            "servo_period": _plain(planner.servo_period),
            "objective": planner.objective,
            "theta1_redundancy": planner.theta1_redundancy,
            "nlp_segments": planner.nlp_segments,
            "weights": {name: _plain(getattr(planner.weights, name)) for name in _WEIGHT_KEYS},
        },
    }
    process = process_mapping(problem.process)
    if problem.home is not None:
        process["home"] = _plain(problem.home)
    if problem.later_seams:  # a job: every seam with its own torch, weave and process
        del data["seam"], data["torch"]
        data["seams"] = [_job_seam_mapping(seam) for seam in problem.seams]
        process = {"home": process["home"]} if "home" in process else {}
    elif problem.weave is not None:
        data["weave"] = weave_mapping(problem.weave)
    data["process"] = process
    return data


def _job_seam_mapping(seam: JobSeam) -> dict[str, Any]:
    """One seam of ``[[seams]]`` as plain values, its torch, weave and process with it."""
    data: dict[str, Any] = {**shape_mapping(seam.seam), "torch": torch_mapping(seam.torch)}
    if seam.weave is not None:
        data["weave"] = weave_mapping(seam.weave)
    data["process"] = process_mapping(seam.process)
    return data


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
    duration), ``seam.speed`` [m/s] of a seam given by its velocity (the velocity
    scaled, its direction kept) and ``start.q_deg`` [m, deg]. A seam keeps its
    length when its velocity or speed changes: the speed is not the geometry.
    Assignments apply in order; the result keeps ``problem.source``.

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
    """Set ``value`` at key path ``path`` of the mapping ``data`` (in place).

    A path is names joined by dots, each optionally indexed: ``limits.velocity[3]``,
    ``seams[1].speed``, ``seams[0].torch.work_angle``.
    """
    if not (isinstance(path, str) and KEY_PATH.fullmatch(path)):
        raise _fail(source, _PATH_KEY, path, f"a key path ({_PATH_EXAMPLES})")
    segments = [(match.group(1), match.group(2)) for match in _SEGMENT.finditer(path)]
    names = [name for name, _ in segments]
    index = segments[-1][1]
    if all(inner is None for _, inner in segments[:-1]):
        _use_form(data, names, path, index is not None, source)
    table: object = data
    for depth, (name, inner) in enumerate(segments[:-1]):
        table = table.get(name) if isinstance(table, dict) else None
        if inner is not None:
            at = _element(table, inner, path, ".".join(names[: depth + 1]), source)
            assert isinstance(table, list)
            table = table[at]
    last = names[-1]
    paper_speed = path == "seam.speed" and isinstance(table, dict) and "velocity" in table
    if not (isinstance(table, dict) and (last in table or paper_speed)):
        raise _unknown_path(data, path, source)
    if index is None and paper_speed:
        assert isinstance(table, dict)
        table["velocity"] = _paper_velocity(table["velocity"], value, source)
        return
    if index is None:
        table[last] = value
        return
    table[last][_element(table[last], index, path, ".".join(names), source)] = value


def _element(array: object, index: str, path: str, name: str, source: str) -> int:
    """The index (its digits ``index``) into ``array`` of a key path, or ProblemError naming
    the valid indices."""
    if not isinstance(array, list):
        raise _fail(source, _PATH_KEY, path, f"a key path; {name} is not an array")
    digits = index.lstrip("0") or "0"  # int() refuses more than 4300 digits
    if len(digits) > 9 or int(digits) >= len(array):
        raise _fail(source, _PATH_KEY, path, f"an index from 0 to {len(array) - 1} into {name}")
    return int(digits)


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
    elif key == "limits.effort" and "effort" not in table:
        if indexed:
            raise _fail(
                source,
                _PATH_KEY,
                path,
                "limits.effort as a whole (6 numbers [N, N·m]): this problem gives no "
                "effort limits to change one of",
            )
        table["effort"] = None
    elif key == "seam.length" and "length" not in table:
        table.pop("duration", None)
        table["length"] = None
    elif key == "seam.duration" and "duration" not in table and "velocity" in table:
        table.pop("length", None)
        table["duration"] = None
    elif key in ("seam.velocity", "seam.speed") and "velocity" in table and "duration" in table:
        # the speed is not the geometry: a seam keeps its length when its velocity changes
        velocity, duration = table["velocity"], table.pop("duration")
        table["length"] = math.hypot(*velocity) * duration
    elif key == "planner.nlp_steps" and "nlp_steps" not in table:
        table["nlp_steps"] = table.pop("nlp_segments", None)
    elif key in ("start.q", "start.q_deg") and not {"q", "q_deg"} & set(table):
        # a start given where the planner found one: the options that found it are spent
        for option in START_OPTION_KEYS:
            table.pop(option, None)
        table[names[1]] = None
    elif names[0] == "start" and names[1] in START_OPTION_KEYS and names[1] not in table:
        if not {"q", "q_deg"} & set(table):  # the planner finds the start: its options
            table[names[1]] = None
    elif key == "start.q_deg" and "q_deg" not in table:
        q = table.pop("q", None)
        table["q_deg"] = (
            [q[0], *(math.degrees(angle) for angle in q[1:])] if isinstance(q, list) else None
        )


def _paper_velocity(velocity: list[float], speed: object, source: str) -> list[float]:
    """The paper seam's velocity at weld speed ``speed`` [m/s], in the same direction."""
    checked = _number(speed, "seam.speed", source, positive=True, unit="[m/s]")
    size = math.hypot(*velocity)
    return [component * checked / size for component in velocity]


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
            for index, item in enumerate(value):
                paths.append(f"{path}[{index}]")
                if isinstance(item, Mapping):  # a seam of [[seams]]
                    paths.extend(_key_paths(item, f"{path}[{index}]."))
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
    effort = None
    if "effort" in table:
        effort = _joint_array(table, "effort", source, positive=True, unit="[N, N·m]")
    shape = (_N_COORDS,)
    return Limits(
        velocity_min=_frozen_array(velocity_min, shape),
        velocity_max=_frozen_array(velocity_max, shape),
        acceleration=_frozen_array(acceleration, shape),
        jerk=_frozen_array(jerk, shape),
        position_min=_frozen_array(position_min, shape),
        position_max=_frozen_array(position_max, shape),
        effort=None if effort is None else _frozen_array(effort, shape),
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


def _start_q(
    table: Mapping[str, Any], limits: Limits, source: str, *, required: bool
) -> tuple[float, ...] | None:
    """[start]: q [m, rad] or q_deg [m, deg], within the position limits and not singular.

    required: the paper form of a seam starts at the TCP of start.q; a seam given by
    its geometry may leave it out (the planner then finds the start by IK).
    """
    if "q" in table and "q_deg" in table:
        raise _fail(
            source,
            "start.q_deg",
            table["q_deg"],
            "either start.q [m, rad] or start.q_deg [m, deg], not both",
        )
    if "q" not in table and "q_deg" not in table:
        if not required:
            return None
        raise _fail(
            source,
            "start.q",
            None,
            "6 numbers (y, θ1..θ5) [m, rad], or start.q_deg [m, deg]: the seam given by "
            "seam.velocity starts at the TCP of start.q (required)",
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


def _no_start_options(table: Mapping[str, Any], source: str) -> None:
    """With start.q given, the options that would find a start by IK do not apply."""
    for key in START_OPTION_KEYS:
        if key in table:
            raise _fail(
                source,
                f"start.{key}",
                table[key],
                "no IK option with start.q given (start.q is the start); leave start.q out "
                "for the planner to find the start, or leave this option out",
            )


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
    """[seam] in the paper's form: world TCP velocity [m/s] and duration [s] or length [m]."""
    for key in table:
        if key not in _PAPER_SEAM_KEYS:
            what = (
                "either seam.speed or seam.velocity, not both (velocity is the paper's form: "
                "a line from the TCP of start.q)"
                if key == "speed"
                else f"no seam.{key} with seam.velocity (the paper's form: a line from the TCP "
                "of start.q); give seam.kind with its geometry and seam.speed instead"
            )
            raise _fail(source, f"seam.{key}", table[key], what)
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
