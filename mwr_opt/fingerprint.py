"""Fingerprints of a problem: a content hash and the planner settings as plain data.

:func:`problem_hash` is the SHA-256 of a canonical JSON of everything in a
:class:`~mwr_opt.problem.Problem` except where it was read from
(:attr:`~mwr_opt.problem.Problem.source`): the same problem read from another
path, or built from a mapping, hashes the same; changing any limit, the start,
the seam, the geometry or a planner setting changes the hash. Solutions record
it in ``metadata["problem_hash"]`` so a regression comparison can say "the
problem changed" instead of only "the numbers moved".
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from typing import Any

import numpy as np

from mwr_opt.job_spec import Process
from mwr_opt.problem import PlannerSettings, Problem, StartOptions, Torch

__all__ = [
    "HASH_SCHEME",
    "LATER_FIELDS",
    "default_settings",
    "planner_settings",
    "problem_content",
    "problem_hash",
]

HASH_SCHEME = "mwr_opt.problem/1"
"""Hashed together with the content; bumped when the canonical form changes."""


_PERSISTED_NAMES = {"geometry": "robot", "nlp_segments": "nlp_steps"}
"""Python field names whose hashed (and ``solver_settings``) name is the one files always had.

The canonical form does not follow renames in the code, so a problem hashes
the same across versions and old golden files keep matching."""


LATER_FIELDS = (
    "planner.theta1_redundancy",
    "planner.weights.theta1",
    "planner.angle_threshold",
    "torch",
    "start",
    "weave",
    "process",
    "home",
    "later_seams",
    "limits.effort",
)
"""Fields added after the canonical form of HASH_SCHEME was fixed, by their path in it.

Each is hashed only where it differs from its default, so a problem that does not
use it keeps the hash it always had (and golden files keep matching); the
comparison of ``solver_settings`` likewise takes a missing one as its default."""


def problem_content(problem: Problem) -> dict[str, Any]:
    """All fields of ``problem`` except ``source`` as JSON-ready data (arrays as lists).

    A field of :data:`LATER_FIELDS` at its default value is left out.
    """
    content = _fields(problem)
    del content["source"]
    defaults: dict[str, Any] = {
        "planner": planner_settings(PlannerSettings()),
        "torch": _fields(Torch()),
        "start": _fields(StartOptions()),
        "weave": None,
        "process": _fields(Process()),
        "home": None,
        "later_seams": [],
        "limits": {"effort": None},
    }
    for path in LATER_FIELDS:
        *tables, name = path.split(".")
        table: dict[str, Any] = content
        default: dict[str, Any] = defaults
        for key in tables:
            table, default = table[key], default[key]
        if name in table and table[name] == default[name]:
            del table[name]
    return content


def default_settings() -> dict[str, Any]:
    """:func:`planner_settings` of the default planner settings."""
    return planner_settings(PlannerSettings())


def problem_hash(problem: Problem) -> str:
    """SHA-256 (64 hex digits) of the canonical JSON of :func:`problem_content`.

    Canonical: keys sorted, no whitespace, floats as Python's shortest
    round-trip repr (the same double gives the same text on every platform).
    Problems are immutable and hash by value, so the digest is kept per problem.
    """
    return _problem_hash(problem)


@functools.lru_cache(maxsize=64)
def _problem_hash(problem: Problem) -> str:
    text = json.dumps(
        {"scheme": HASH_SCHEME, "problem": problem_content(problem)},
        sort_keys=True,
        separators=(",", ":"),
        ensure_ascii=False,
        allow_nan=False,
    )
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def planner_settings(settings: PlannerSettings) -> dict[str, Any]:
    """The planner settings as a plain dict (the ``solver_settings`` of a solution's metadata).

    Keys: strategy, step [s], error_threshold [m], max_step_angle [rad],
    servo_period [s], objective, theta1_redundancy, nlp_steps (the NLP's segments,
    under the name solution files always had), weights (a dict of the weights).
    """
    return _fields(settings)


def _fields(value: Any) -> dict[str, Any]:
    """The fields of a dataclass instance as a dict of plain values, under their persisted names
    (provenance fields left out: :data:`mwr_opt.problem_values.PROVENANCE`)."""
    return {
        _PERSISTED_NAMES.get(item.name, item.name): _plain(getattr(value, item.name))
        for item in dataclasses.fields(value)
        if not item.metadata.get("provenance")
    }


def _plain(value: Any) -> Any:
    """Dataclasses → dicts, arrays and tuples → lists, numpy scalars → Python numbers."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _fields(value)
    if isinstance(value, np.ndarray):
        return [_plain(item) for item in value.tolist()]
    if isinstance(value, list | tuple):
        return [_plain(item) for item in value]
    if isinstance(value, dict):
        return {str(key): _plain(item) for key, item in value.items()}
    if isinstance(value, bool | str) or value is None:
        return value
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) + 0.0  # -0.0 and 0.0 are the same limit
    raise TypeError(f"cannot fingerprint a {type(value).__name__}")
