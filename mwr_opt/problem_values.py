"""Checking the values of a problem file: named ProblemErrors, valid ranges, value equality.

The loaders of every table (:mod:`mwr_opt.problem`, :mod:`mwr_opt.seam_spec`) read
their entries through these checkers, so every entry is refused the same way: a
:class:`~mwr_opt.errors.ProblemError` with the file, the key path, the value and
what would be accepted (:data:`VALID_RANGES` holds the physical range of every
number).
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from mwr_opt.errors import ProblemError

__all__ = [
    "MAX_NLP_STEPS",
    "N_COORDS",
    "PROVENANCE",
    "ROOT_KEY",
    "VALID_RANGES",
    "ValidRange",
    "ValueEquality",
    "choice",
    "count",
    "did_you_mean",
    "fail",
    "frozen_array",
    "identity_fields",
    "join_key",
    "joint_array",
    "number",
    "range_key",
    "required",
    "required_table",
    "table_of",
    "text_value",
    "vector",
]

N_COORDS = 6  # (y, θ1..θ5)
ROOT_KEY = "<root>"
MAX_NLP_STEPS = 100_000
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_LINK_KEYS = ("a1", "a2", "a3", "d5")
_WEIGHT_KEYS = ("effort", "vehicle", "theta1", "smoothness", "margin")


def frozen_array(values: object, shape: tuple[int, ...]) -> np.ndarray:
    array = np.array(values, dtype=float).reshape(shape)
    array.setflags(write=False)
    return array


class ValueEquality:
    """``==`` and ``hash`` by value for frozen dataclasses that hold numpy arrays.

    Arrays compare by shape and values (``-0.0`` equals ``0.0`` and hashes alike);
    other fields by ``==``. Two loads of the same file are equal and hash alike.
    """

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(
            _same(getattr(self, item.name), getattr(other, item.name))
            for item in identity_fields(self)
        )

    def __hash__(self) -> int:
        return hash(tuple(_hash_key(getattr(self, item.name)) for item in identity_fields(self)))


PROVENANCE = {"provenance": True}
"""Field metadata of an entry that says where a value came from, not what it is (the CSV a
seam's points were read from): it takes no part in equality, hashes or fingerprints."""


def identity_fields(value: object) -> list[dataclasses.Field[Any]]:
    """The dataclass fields of ``value`` that make its identity (all but provenance)."""
    return [
        item
        for item in dataclasses.fields(value)  # type: ignore[arg-type]
        if not item.metadata.get("provenance")
    ]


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


# --- values --------------------------------------------------------------------------------


def required_table(
    root: Mapping[str, Any], name: str, source: str, allowed: tuple[str, ...]
) -> Mapping[str, Any]:
    """The top-level table ``[name]``, which must exist and hold only ``allowed`` keys."""
    value = required(root, name, "", source, f"a [{name}] table with keys {', '.join(allowed)}")
    return table_of(value, name, source, allowed)


def required(table: Mapping[str, Any], name: str, path: str, source: str, expected: str) -> Any:
    """``table[name]``, or ProblemError (value None) naming ``path.name`` when it is missing."""
    if name not in table:
        raise fail(source, join_key(path, name), None, f"{expected} (required)")
    return table[name]


def table_of(value: object, path: str, source: str, allowed: tuple[str, ...]) -> Mapping[str, Any]:
    """``value`` as a table whose keys are all in ``allowed`` (unknown keys get a suggestion)."""
    if not isinstance(value, Mapping):
        where = f"[{path}] " if path else ""
        raise fail(
            source, path or ROOT_KEY, value, f"a {where}table with keys {', '.join(allowed)}"
        )
    for key, item in value.items():
        if not (isinstance(key, str) and key in allowed):
            raise fail(
                source,
                join_key(path, key),
                item,
                f"a known key, one of: {', '.join(allowed)}{did_you_mean(key, allowed)}",
            )
    return value


def vector(
    value: object, key: str, source: str, length: int, *, positive: bool = False, unit: str
) -> tuple[float, ...]:
    """An array of ``length`` finite numbers (each > 0 if ``positive``) as floats."""
    if isinstance(value, np.ndarray) and value.shape == (length,):
        value = value.tolist()
    kind = "positive finite numbers" if positive else "finite numbers"
    if not isinstance(value, list | tuple) or len(value) != length:
        raise fail(source, key, value, f"an array of {length} {kind} {unit}")
    return tuple(
        number(item, f"{key}[{index}]", source, positive=positive, unit=unit)
        for index, item in enumerate(value)
    )


def joint_array(
    table: Mapping[str, Any], name: str, source: str, *, positive: bool = False, unit: str
) -> tuple[float, ...]:
    """``limits.<name>``: required, 6 numbers in the order (y, θ1..θ5)."""
    kind = "positive numbers" if positive else "numbers"
    value = required(table, name, "limits", source, f"{N_COORDS} {kind} {unit}")
    return vector(value, f"limits.{name}", source, N_COORDS, positive=positive, unit=unit)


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
    "planner.angle_threshold": ValidRange(1e-12, 1e-2, "a picoradian to 10 mrad"),
    "planner.max_step_angle": ValidRange(1e-6, 3.2, "a microradian to half a turn"),
    "planner.servo_period": ValidRange(1e-5, 0.1, "servo rates of 10 Hz to 100 kHz"),
    "seam.speed": ValidRange(1e-6, 10.0, "weld and travel speeds of 1 µm/s to 10 m/s"),
    **{
        f"seam.{key}": ValidRange(-1e4, 1e4, "points within 10 km", 1e-12)
        for key in ("start", "end", "via", "vertices", "points")
    },
    "seam.blend_radius": ValidRange(0.0, 100.0, "blends of up to 100 m", 1e-9),
    "seam.fit_tolerance": ValidRange(1e-9, 0.1, "a nanometre to 10 cm"),
    "seam.normal": ValidRange(-1e6, 1e6, "a direction", 1e-12),
    "process.home": ValidRange(-1e4, 1e4, "travel within 10 km", 1e-12),
    "process.start_dwell": ValidRange(0.0, 3600.0, "dwells up to an hour"),
    "process.end_dwell": ValidRange(0.0, 3600.0, "dwells up to an hour"),
    "process.run_in": ValidRange(0.0, 10.0, "up to 10 m", 1e-9),
    "process.run_out": ValidRange(0.0, 10.0, "up to 10 m", 1e-9),
    "process.approach": ValidRange(0.0, 5.0, "up to 5 m", 1e-9),
    "weave.amplitude": ValidRange(1e-6, 0.1, "a micrometre to 10 cm"),
    "weave.wavelength": ValidRange(1e-5, 10.0, "10 µm to 10 m"),
    "weave.edge_hold": ValidRange(0.0, 0.499, "a fraction of the period below one half"),
    "weave.corner_tolerance": ValidRange(1e-9, 0.01, "a nanometre to a centimetre"),
    "torch.travel_angle": ValidRange(-1.5, 1.5, "a torch tilted less than 86° from the normal"),
    "torch.work_angle": ValidRange(-1.5, 1.5, "a torch tilted less than 86° from the normal"),
    "torch.travel_angle_tolerance": ValidRange(0.0, 0.8, "up to 45°"),
    "torch.work_angle_tolerance": ValidRange(0.0, 0.8, "up to 45°"),
    "torch.max_angle_rate": ValidRange(1e-3, 1e3, "a mrad to a thousand rad per m of travel"),
    "start.theta5": ValidRange(-100.0, 100.0, "any roll, a few turns"),
    "start.vehicle_y": ValidRange(-1e4, 1e4, "travel within 10 km"),
    **{
        f"planner.weights.{name}": ValidRange(0.0, 1e6, "relative weights", 1e-12)
        for name in _WEIGHT_KEYS
    },
}
"""The valid range of every number of a problem file, by key path (array elements share
their array's range). A mobile welding robot, a seam of micrometres to hundreds of metres:
the solvers work inside these ranges, and values outside them are refused at loading."""

_INDEX = re.compile(r"\[\d+\]")
_SEAM_TABLE = re.compile(r"^seams\.(?:(torch|weave|process)\.)?")


def range_key(key: str) -> str:
    """The :data:`VALID_RANGES` key of an entry: indices dropped, and a seam of a job's
    ``[[seams]]`` read as ``[seam]`` (its own ``torch``, ``weave``, ``process`` as the file's)."""
    plain = _INDEX.sub("", key)
    return _SEAM_TABLE.sub(lambda match: f"{match.group(1) or 'seam'}.", plain)


def number(value: object, key: str, source: str, *, positive: bool = False, unit: str) -> float:
    """A finite real number (not a bool, not a string) as float; > 0 if ``positive``; inside
    the key's :data:`VALID_RANGES` entry."""
    expected = f"{'a positive' if positive else 'a'} finite number {unit}"
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise fail(source, key, value, f"{expected} (got {type(value).__name__})")
    try:
        number = float(value)
    except OverflowError:
        raise fail(source, key, value, f"{expected} (too large for a float)") from None
    if not math.isfinite(number) or (positive and not number > 0):
        raise fail(source, key, value, expected)
    valid = VALID_RANGES.get(range_key(key))
    if valid is not None and not valid.holds(number):
        raise fail(source, key, value, f"a number {valid.text(unit)}")
    return number


def count(value: object, key: str, source: str) -> int:
    """A whole number in 1..MAX_NLP_STEPS (not a bool, not a float)."""
    expected = f"a whole number from 1 to {MAX_NLP_STEPS}"
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise fail(source, key, value, f"{expected} (got {type(value).__name__})")
    if not 1 <= value <= MAX_NLP_STEPS:
        raise fail(source, key, value, expected)
    return int(value)


def text_value(value: object, key: str, source: str, *, nonempty: bool = False) -> str:
    """A string (with visible characters if ``nonempty``)."""
    if not isinstance(value, str) or (nonempty and not value.strip()):
        raise fail(source, key, value, "a non-empty string" if nonempty else "a string")
    return value


def choice(value: object, key: str, source: str, choices: tuple[str, ...]) -> str:
    """One of ``choices`` (a suggestion is offered for a near miss)."""
    if not (isinstance(value, str) and value in choices):
        listed = ", ".join(repr(choice) for choice in choices)
        raise fail(source, key, value, f"one of {listed}{did_you_mean(value, choices)}")
    return value


# --- messages ------------------------------------------------------------------------------


def fail(source: str, key: str, value: object, expected: str) -> ProblemError:
    """A ProblemError whose message is one line (arrays shown as lists)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return ProblemError(source, key, value, " ".join(expected.split()))


def join_key(path: str, key: object) -> str:
    """Key path ``path.key``; keys that are not bare TOML keys are shown quoted."""
    if isinstance(key, str) and _BARE_KEY.fullmatch(key):
        text = key if len(key) <= 80 else key[:77] + "..."
    elif isinstance(key, str):
        text = json.dumps(key[:80])
    else:
        text = " ".join(repr(key)[:80].split())
    return f"{path}.{text}" if path else text


def did_you_mean(word: object, choices: tuple[str, ...]) -> str:
    """`` (did you mean 'x'?)`` for the closest choice, or ``""``."""
    if not isinstance(word, str):
        return ""
    matches = difflib.get_close_matches(word[:100], choices, n=1)
    return f" (did you mean {matches[0]!r}?)" if matches else ""
