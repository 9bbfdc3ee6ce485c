"""Solution files: JSON (``.json``) and NumPy archives (``.npz``), written atomically, read safely.

Format version 3 (:data:`~mwr_opt.solution.FORMAT_VERSION`): the Solution's
header fields, ``stats`` and ``metadata``, the per-sample arrays, and its typed
parts ``ik_corrections``, ``weld``, ``nlp``, ``retimed`` and ``servo`` as
nested objects. An ``.npz`` holds the same: a JSON ``header`` member with everything
but the arrays, and one deflated member per array, named by its path (``t``,
``servo.q``, ``ik_corrections.sample``, …); where the servo samples have their exact
compact form (:class:`~mwr_opt.servo_store.ServoStore`), the archive keeps it
instead of ``servo.t/q/qd/qdd``: the counts in ``header["servo"]["compact"]`` and
the tables as members ``servo.compact.<name>`` (docs/regression.md). Neither writing
nor reading materialises them: reading keeps the form, checked block by block, and
the arrays it regenerates bit for bit are materialised on first access. A ``.json``
file is written block by block and refused above ``MAX_JSON_BYTES``
(:class:`JSONTooLargeError`). Version-2 files (the same without the compact form,
members stored) read as they are; version-1 files (flat ``servo_*``, ``step_*`` and
``correction_*`` arrays, the NLP and durations in ``metadata["pipeline"]``, the
servo summary of a file saved without servo samples in the metadata) are read and
converted to the same parts.

Reading trusts nothing: only regular files of at most ``MAX_FILE_BYTES``
(FIFOs, devices, folders refused before opening), pickles never, JSON nested
too deeply refused, an archive member's declared shape and type checked
against the header's counts before its data is read, every field type-,
shape- and range-checked, unknown fields refused in both formats alike; a
compact form's counts are capped (``MAX_COMPACT_SAMPLES``) and its tables
checked against each other before it regenerates anything (block by block).
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import re
import tokenize
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path
from typing import IO, Any

import numpy as np

from mwr_opt.errors import InputError
from mwr_opt.files import FileProblem, atomic_write, regular_file_size
from mwr_opt.servo_store import RAW, PathMotion, Segment, ServoStore
from mwr_opt.solution import (
    FORMAT_VERSION,
    LEGACY_PHASES,
    PARTS,
    PHASES,
    SAMPLE_ARRAYS,
    Corrections,
    JobSummary,
    NLPSummary,
    PlanStatus,
    RetimedSummary,
    ServoSamples,
    Solution,
    SolutionError,
    SolutionStats,
    StartSummary,
    WeldSummary,
)

__all__ = [
    "COMPRESSION_LEVEL",
    "MAX_COMPACT_SAMPLES",
    "MAX_FILE_BYTES",
    "MAX_JSON_BYTES",
    "MAX_SAMPLES",
    "STORED_BYTES",
    "JSONTooLargeError",
    "read_solution",
    "save_solution",
    "solution_to_dict",
]

MAX_FILE_BYTES = 4 * 2**30
"""Largest solution file read [bytes] (refused before reading)."""

MAX_SAMPLES = 50_000_000
"""Most rows any array of a solution file may declare (a 20 m seam has 2.5 M servo samples)."""

MAX_JSON_BYTES = 20_000_000
"""Largest JSON solution file written [bytes] (20 MB; larger plans go to .npz)."""

MAX_COMPACT_SAMPLES = 10_000_000
"""Most servo samples a file's compact form may regenerate (1.5 GB of arrays): the most
one servo trajectory has (:data:`mwr_opt.interpolate.MAX_SERVO_SAMPLES`). A solution with
more is written with its arrays."""

STORED_BYTES = 1024
"""NPZ members of at most this many bytes are stored as they are: setting up a deflate
stream for each costs more time than the few bytes it saves (paper_line's 34 members:
save 4.0 -> 3.75 ms, 105 -> 108 kB)."""

BUFFERED_BYTES = 1 << 20
"""NPZ members of at most this many bytes are written from one buffer (one deflate call:
paper_line's save 4.11 -> 3.87 ms); larger ones are streamed into the archive, so that a
save never holds a second copy of a large array."""

REGENERATED_RTOL, REGENERATED_ATOL = 1e-12, 1e-15
"""How close the summary a file states (``servo.q_end``, ``qd_max_abs``) must be to the
one its compact form regenerates (relative, and absolute [m, rad, /s]): equal on the
builds that wrote it, within a few units in the last place on another build or from a
file written before the servo kernel (whose σ took its cube from ``pow``); any real
change of the tables moves it far more."""

COMPRESSION_LEVEL = 1
"""zlib level of the NPZ members (lossless deflate): 1 saves in half the time of 6 for
3 % more bytes (benchmarks/files.py measures the levels; docs/regression.md)."""

_MOST_MOTIONS = 100_000
"""Most motions, segments of a compact form (a job has a few per seam)."""

_MOST_PHASES = 10_000_000
"""Most constant-jerk phases of a compact form's motions (9 per Ruckig piece)."""

SUFFIXES = (".json", ".npz")

_TOP_FIELDS = (
    "format_version",
    "phase_names",
    "problem_name",
    "strategy",
    "status",
    "message",
    "stats",
    "metadata",
    *SAMPLE_ARRAYS,
    "ik_corrections",
    *PARTS,
)

# name → (count, shape after the first axis, dtype); counts name a row count of the file
_ArraySpec = tuple[str, tuple[int, ...], type]
_PART_ARRAYS: dict[str, dict[str, _ArraySpec]] = {
    "ik_corrections": {
        "sample": ("corrections", (), np.int64),
        "error_before": ("corrections", (), float),
        "jump": ("corrections", (), float),
        "q_jump": ("corrections", (6,), float),
    },
    "nlp": {
        "arc": ("segment ends", (), float),
        "margin": ("segments", (), float),
        "binding": ("segments", (), np.int64),
        "binding_max": ("segments", (), bool),
    },
    "servo": {
        "t": ("servo samples", (), float),
        "q": ("servo samples", (6,), float),
        "qd": ("servo samples", (6,), float),
        "qdd": ("servo samples", (6,), float),
        "q_end": ("six", (), float),
        "qd_max_abs": ("six", (), float),
        "phase": ("servo samples", (), np.int8),
        "seam": ("servo samples", (), np.int16),
    },
    "start": {},
    "job": {
        **{
            name: ("seams", (), float)
            for name in (
                "bead_length_m",
                "bead_at_speed_m",
                "ramp_in_m",
                "ramp_out_m",
                "arc_on_s",
                "weld_speed_m_s",
                "fastest_speed_m_s",
                "fastest_unwoven_m_s",
                "weave_amplitude_m",
                "weave_wavelength_m",
            )
        },
        "phase_time_s": ("phases", (), float),
    },
    "weld": {},
    "retimed": {},
}
_PART_TYPES: dict[str, type] = {"ik_corrections": Corrections, **PARTS}

_COMPACT_ARRAYS: dict[str, _ArraySpec] = {
    "durations": ("motions", (), float),
    "phase_offsets": ("motion ends", (), np.int64),
    "knot_offsets": ("motion ends", (), np.int64),
    "phases": ("phase_rows", (5,), float),
    "knots": ("knot_rows", (), float),
    "coefficients": ("coefficient rows", (6,), float),
    "segments": ("segment_rows", (3,), np.int64),
    "segment_times": ("segment_rows", (2,), float),
    "raw_t": ("raw_rows", (), float),
    "raw_q": ("raw_rows", (6,), float),
    "raw_qd": ("raw_rows", (6,), float),
    "raw_qdd": ("raw_rows", (6,), float),
}
"""The members ``servo.compact.<name>`` of the servo samples' compact form (version 3)."""

_COMPACT_COUNTS = ("samples", "motions", "phase_rows", "knot_rows", "segment_rows", "raw_rows")
"""The counts of the header's ``servo.compact`` object (with its ``period``)."""

OPTIONAL_ARRAYS = frozenset({"servo.phase", "servo.seam"})
"""Arrays a file may leave out (null in JSON, no member in NPZ): the part's default."""

_HEX = re.compile(r"[0-9a-f]{64}")


def _fail(source: str, key: str, expected: str) -> SolutionError:
    return SolutionError(f"{source}: {key}: expected {expected}")


# --------------------------------------------------------------------------- writing


def solution_to_dict(solution: Solution, *, lists: bool = True) -> dict[str, Any]:
    """The file format's plain JSON-ready data of ``solution`` (lists, numbers, text).

    lists: False keeps the arrays as numpy arrays (for the writers, which encode
    them block by block). The servo samples' compact form is not part of it: the
    data holds the arrays (an NPZ file stores the compact form instead).
    """
    array = (lambda value: value.tolist()) if lists else (lambda value: value)
    data: dict[str, Any] = {
        "format_version": FORMAT_VERSION,
        "phase_names": list(PHASES),
        "problem_name": solution.problem_name,
        "strategy": solution.strategy,
        "status": solution.status.value,
        "message": solution.message,
        "stats": {
            **vars(solution.stats),
            "position_margin": list(solution.stats.position_margin),
            "velocity_margin": list(solution.stats.velocity_margin),
        },
        "metadata": solution.metadata,
    }
    for name in SAMPLE_ARRAYS:
        data[name] = array(getattr(solution, name))
    for name in _PART_TYPES:
        part = getattr(solution, name)
        if part is not None:
            data[name] = {
                item.name: _plain(_field(part, item.name, lists), array)
                for item in fields(part)
                if item.name != "compact"
            }
    return data


def _field(part: Any, name: str, lists: bool) -> Any:
    """A part's field; servo samples held as their compact form stay so for the writers (a
    :class:`_ServoRows` of the array), which encode them block by block."""
    if isinstance(part, ServoSamples) and name in _SERVO and not (lists or part.materialised):
        return _ServoRows(part, name)
    return getattr(part, name)


_SERVO = ("t", "q", "qd", "qdd")


@dataclasses.dataclass(frozen=True)
class _ServoRows:
    """Servo array ``name`` of samples held as their compact form, regenerated block by block
    for a writer (see :func:`_encode`), never whole."""

    servo: ServoSamples
    name: str

    def blocks(self, size: int) -> Any:
        column = _SERVO.index(self.name)
        for _, block in self.servo.blocks(size):
            yield block[column]


def _plain(value: Any, array: Callable[[np.ndarray], Any]) -> Any:
    if isinstance(value, np.ndarray):
        return array(value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def save_solution(solution: Solution, path: str | Path) -> Path:
    """Write ``solution`` to ``path`` (``.json`` or ``.npz``) atomically; return the path.

    Raises:
        JSONTooLargeError: a ``.json`` file would be larger than ``MAX_JSON_BYTES``
            (nothing is written; ``.npz`` holds any solution).
        SolutionError: the suffix is neither ``.json`` nor ``.npz``, the folder is
            missing, or writing failed (nothing is left behind).
    """
    path = _path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise SolutionError(f"{path}: unknown solution file type {suffix!r}; use .json or .npz")
    if not path.parent.is_dir():
        raise SolutionError(f"{path}: folder {str(path.parent)!r} does not exist")

    def write(handle: IO[bytes]) -> None:
        if suffix == ".json":
            _write_json(handle, solution, path)
        else:
            _write_npz(handle, solution)

    try:
        return atomic_write(path, write)
    except SolutionError:
        raise
    except OSError as error:
        raise SolutionError(f"{path}: writing failed ({error.strerror or error})") from error
    except (ValueError, TypeError) as error:  # metadata that is not strict JSON
        reason = " ".join(str(error).split())[:200]
        raise SolutionError(f"{path}: cannot be written as a solution file ({reason})") from None


class JSONTooLargeError(SolutionError):
    """A solution is too large for a JSON file (more than ``limit`` bytes); NPZ holds it.

    Attributes: path, the file refused; limit [bytes]; samples, servo_samples: the
    solution's sample and servo sample counts.
    """

    def __init__(self, path: Path, limit: int, samples: int, servo_samples: int) -> None:
        self.path, self.limit = path, limit
        self.samples, self.servo_samples = samples, servo_samples
        super().__init__(
            f"{path}: the solution takes more than {limit / 1e6:g} MB as JSON ({samples} "
            f"samples, {servo_samples} servo samples), the most a .json solution file may "
            f"hold; save it as .npz instead ({path.with_suffix('.npz').name}: the servo "
            "samples in their exact compact form, read back bit for bit), or leave the "
            "servo samples out (Solution.save(path, servo=False)); nothing was written"
        )


_JSON_ROWS = 4096
"""Rows of an array encoded at once when writing JSON (bounds the temporary text)."""


class _CappedWriter:
    """Text written as UTF-8 to ``handle``, refused once it passes ``limit`` bytes."""

    def __init__(self, handle: IO[bytes], limit: int, refuse: Callable[[], Exception]) -> None:
        self.handle, self.limit, self.refuse, self.size = handle, limit, refuse, 0

    def write(self, text: str) -> None:
        data = text.encode("utf-8")
        self.size += len(data)
        if self.size > self.limit:
            raise self.refuse()
        self.handle.write(data)


def _write_json(handle: IO[bytes], solution: Solution, path: Path) -> None:
    """The solution as JSON (as ``json.dumps`` writes it), arrays encoded in blocks of rows,
    refused with :class:`JSONTooLargeError` once the text passes ``MAX_JSON_BYTES``."""
    servo = solution.servo
    out = _CappedWriter(
        handle,
        MAX_JSON_BYTES,
        lambda: JSONTooLargeError(
            path,
            MAX_JSON_BYTES,
            len(solution.t),
            0 if servo is None or servo.omitted else servo.samples,
        ),
    )
    _encode(solution_to_dict(solution, lists=False), out)


def _encode(value: Any, out: _CappedWriter) -> None:
    if isinstance(value, dict):
        out.write("{")
        for k, (key, item) in enumerate(value.items()):
            out.write(("" if k == 0 else ", ") + json.dumps(key) + ": ")
            _encode(item, out)
        out.write("}")
    elif isinstance(value, np.ndarray) and value.ndim:
        out.write("[")
        for start in range(0, len(value), _JSON_ROWS):
            rows = json.dumps(value[start : start + _JSON_ROWS].tolist(), allow_nan=False)
            out.write(("" if start == 0 else ", ") + rows[1:-1])
        out.write("]")
    elif isinstance(value, _ServoRows):
        out.write("[")
        for k, block in enumerate(value.blocks(_JSON_ROWS)):
            rows = json.dumps(block.tolist(), allow_nan=False)
            out.write(("" if k == 0 else ", ") + rows[1:-1])
        out.write("]")
    else:
        out.write(json.dumps(_plain(value, lambda array: array.tolist()), allow_nan=False))


def _path(value: object) -> Path:
    """``value`` as a Path, or InputError when it is not a path (str or os.PathLike)."""
    if isinstance(value, str | os.PathLike):
        try:
            return Path(value)
        except TypeError:
            pass
    raise InputError(
        "path", value, "a solution file path (str or pathlib.Path)", type(value).__name__
    )


def _write_npz(handle: IO[bytes], solution: Solution) -> None:
    """The header and one member per array, deflated; the servo samples as their exact
    compact form where the solution has one (see the module docstring)."""
    header = solution_to_dict(solution, lists=False)
    arrays: dict[str, np.ndarray] = {}
    for name in SAMPLE_ARRAYS:
        arrays[name] = header.pop(name)
    for part_name, specs in _PART_ARRAYS.items():
        part = getattr(solution, part_name)
        if part is None:
            continue
        for name in specs:
            value = header[part_name].pop(name)
            if value is not None:  # an optional array left out (the servo phases of one seam)
                arrays[f"{part_name}.{name}"] = value
    servo = solution.servo
    compact = None if servo is None or servo.omitted else servo.compact
    if servo is not None and compact is not None and _compactable(compact, servo):
        for name in _SERVO:
            del arrays[f"servo.{name}"]
        counts, tables = _compact_tables(compact)
        header["servo"]["compact"] = counts
        arrays.update({f"servo.compact.{name}": table for name, table in tables.items()})
    elif servo is not None:  # no compact form to store: the arrays (materialised here)
        arrays.update({f"servo.{name}": getattr(servo, name) for name in _SERVO})
    members = {"header": np.array(json.dumps(header, allow_nan=False)), **arrays}
    with zipfile.ZipFile(
        handle, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=COMPRESSION_LEVEL
    ) as archive:
        for name, array in members.items():
            array = np.asanyarray(array)
            if array.nbytes > BUFFERED_BYTES:  # streamed: no second copy in memory
                with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, array, allow_pickle=False)
                continue
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, array, allow_pickle=False)
            # deflating a member of at most STORED_BYTES costs more than it saves
            stored = array.nbytes <= STORED_BYTES
            compression = zipfile.ZIP_STORED if stored else zipfile.ZIP_DEFLATED
            archive.writestr(f"{name}.npy", buffer.getvalue(), compression)


_CHECK_BLOCK = 1024
"""Servo samples regenerated at once when checking a compact form before saving it."""


def _compactable(store: ServoStore, servo: ServoSamples) -> bool:
    """Whether the file may keep ``store`` instead of the servo arrays: motions of one servo
    period, not too many samples to regenerate on reading, and it regenerates the arrays
    exactly (block by block; arrays replaced since the plan are written as they are)."""
    periods = {motion.period for motion in store.motions}
    if len(periods) != 1 or not store.samples == servo.samples <= MAX_COMPACT_SAMPLES:
        return False
    if servo.from_compact:  # the arrays are (or will be) what the store regenerates
        return True
    with np.errstate(all="ignore"):
        for start, stop in store.blocks(_CHECK_BLOCK):
            block = store.materialise(start, stop)
            for values, name in zip(block, ("t", "q", "qd", "qdd"), strict=True):
                if not np.array_equal(values, getattr(servo, name)[start:stop]):
                    return False
    return True


def _compact_tables(store: ServoStore) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The header counts and the member arrays of a :class:`ServoStore` (the file layout)."""
    motions = store.motions
    phase_offsets = np.cumsum([0, *(len(m.phases) for m in motions)], dtype=np.int64)
    knot_offsets = np.cumsum([0, *(len(m.knots) for m in motions)], dtype=np.int64)

    def joined(arrays: list[np.ndarray], tail: tuple[int, ...]) -> np.ndarray:
        return np.concatenate(arrays) if arrays else np.zeros((0, *tail))

    tables = {
        "durations": np.array([m.duration for m in motions], dtype=float),
        "phase_offsets": phase_offsets,
        "knot_offsets": knot_offsets,
        "phases": joined([m.phases for m in motions], (5,)),
        "knots": joined([m.knots for m in motions], ()),
        "coefficients": joined(
            [m.coefficients.transpose(1, 0, 2).reshape(-1, 6) for m in motions], (6,)
        ),
        "segments": np.array(
            [[s.motion, s.first, s.stop] for s in store.segments], dtype=np.int64
        ).reshape(-1, 3),
        "segment_times": np.array(
            [[s.base, s.offset] for s in store.segments], dtype=float
        ).reshape(-1, 2),
        "raw_t": store.raw_t,
        "raw_q": store.raw_q,
        "raw_qd": store.raw_qd,
        "raw_qdd": store.raw_qdd,
    }
    counts = {
        "period": motions[0].period,
        "samples": store.samples,
        "motions": len(motions),
        "phase_rows": int(phase_offsets[-1]),
        "knot_rows": int(knot_offsets[-1]),
        "segment_rows": len(store.segments),
        "raw_rows": len(store.raw_t),
    }
    return counts, tables


# --------------------------------------------------------------------------- reading


def read_solution(path: str | Path) -> Solution:
    """Read and validate a solution file (format 1, 2 or 3); see the module docstring.

    Raises:
        SolutionError: what is wrong, and where in the file.
    """
    path = _path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise SolutionError(f"{path}: unknown solution file type {suffix!r}; use .json or .npz")
    try:
        regular_file_size(path, MAX_FILE_BYTES)
    except FileNotFoundError:
        raise SolutionError(f"{path}: no such solution file") from None
    except FileProblem as problem:
        raise SolutionError(f"{path}: not a readable solution file ({problem})") from None
    try:
        data = _read_npz(path) if suffix == ".npz" else _read_json(path)
    except SolutionError:
        raise
    # a damaged .npy header fails in numpy's header parser (SyntaxError, TokenError)
    except (
        OSError,
        ValueError,
        KeyError,
        EOFError,
        TypeError,
        SyntaxError,
        MemoryError,
        tokenize.TokenError,
        zipfile.BadZipFile,
        zlib.error,  # a deflated member damaged
    ) as error:
        reason = " ".join(str(error).split())[:200] or type(error).__name__
        if isinstance(error, MemoryError):  # its text is empty
            reason = "not enough memory to read it"
        raise SolutionError(f"{path}: not a readable solution file ({reason})") from None
    return solution_from_dict(data, source=str(path))


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except RecursionError:
        raise SolutionError(f"{path}: JSON nested too deeply for a solution file") from None


def _read_npz(path: Path) -> dict[str, Any]:
    with zipfile.ZipFile(path) as archive:
        members = {name.removesuffix(".npy"): name for name in archive.namelist()}
        if "header" not in members:
            raise SolutionError(f"{path}: header: expected a JSON header member (missing)")
        header_array = _member(archive, members["header"], path, "header", None)
        try:
            data = json.loads(str(header_array))
        except RecursionError:
            raise SolutionError(f"{path}: header: JSON nested too deeply") from None
        if not isinstance(data, dict):
            raise _fail(str(path), "header", "a JSON object")
        limits = _declared_rows(data)
        for name, member in members.items():
            if name == "header":
                continue
            target, key = _array_slot(data, name, path)
            target[key] = _member(archive, member, path, name, limits.get(name, MAX_SAMPLES))
    return data


def _array_slot(data: dict[str, Any], name: str, path: Path) -> tuple[dict[str, Any], str]:
    """Where archive member ``name`` goes in the header data (``servo.q`` → data["servo"]["q"])."""
    version = data.get("format_version")
    if version == 1:
        return data, name
    part, _, key = name.partition(".")
    if not key and part in SAMPLE_ARRAYS:
        return data, part
    compact, _, table = key.partition(".")
    if part == "servo" and compact == "compact" and table in _COMPACT_ARRAYS:
        servo = data.get("servo")
        if not (isinstance(servo, dict) and isinstance(servo.get("compact"), dict)):
            raise _fail(
                str(path), "servo.compact", f"an object in the header (the archive holds {name})"
            )
        return servo["compact"], table
    if key and part in _PART_ARRAYS and key in _PART_ARRAYS[part]:
        if not isinstance(data.get(part), dict):
            raise _fail(str(path), part, f"an object in the header (the archive holds {name})")
        return data[part], key
    known = [
        *SAMPLE_ARRAYS,
        *(f"{p}.{k}" for p, keys in _PART_ARRAYS.items() for k in keys),
        *(f"servo.compact.{k}" for k in _COMPACT_ARRAYS),
    ]
    raise SolutionError(
        f"{path}: {name}: not an array of a solution file (expected one of {', '.join(known)})"
    )


def _declared_rows(header: dict[str, Any]) -> dict[str, int]:
    """The most rows each archive member may declare, from the header's counts."""
    stats = header.get("stats")
    samples = stats.get("samples") if isinstance(stats, dict) else None
    count = samples if isinstance(samples, int) and 0 <= samples <= MAX_SAMPLES else MAX_SAMPLES
    rows = {name: count for name in SAMPLE_ARRAYS}
    servo = header.get("servo")
    servo_count = servo.get("samples") if isinstance(servo, dict) else None
    if isinstance(servo_count, int) and 0 <= servo_count <= MAX_SAMPLES:
        names = ("t", "q", "qd", "qdd", "phase", "seam")
        rows.update({f"servo.{name}": servo_count for name in names})
    rows.update({f"ik_corrections.{name}": count for name in _PART_ARRAYS["ik_corrections"]})
    compact = servo.get("compact") if isinstance(servo, dict) else None
    if isinstance(compact, dict):
        declared = {  # a count out of range: read_compact names it after the members
            key: value if isinstance(value, int) and 0 <= value <= MAX_SAMPLES else MAX_SAMPLES
            for key, value in compact.items()
        }
        most = _compact_rows(declared)
        if "knot_rows" in most:  # at most: an exact count out of range is named later
            most["coefficient rows"] = 4 * most["knot_rows"]
        for name, (count_name, _, _) in _COMPACT_ARRAYS.items():
            rows[f"servo.compact.{name}"] = most.get(count_name, 0)
    return rows


def _compact_rows(counts: dict[str, int]) -> dict[str, int]:
    """The row count of each kind of compact-form table, from the header's counts."""
    rows: dict[str, int] = {name: counts[name] for name in _COMPACT_COUNTS[1:] if name in counts}
    if "motions" in rows:
        rows["motion ends"] = rows["motions"] + 1
        if "knot_rows" in rows:
            rows["coefficient rows"] = 4 * max(rows["knot_rows"] - rows["motions"], 0)
    return rows


def _member(
    archive: zipfile.ZipFile, member: str, path: Path, name: str, most_rows: int | None
) -> np.ndarray:
    """One .npy member: its declared shape and type checked before its data is read."""
    with archive.open(member) as stream:
        version = np.lib.format.read_magic(stream)
        reader = {
            (1, 0): np.lib.format.read_array_header_1_0,
            (2, 0): np.lib.format.read_array_header_2_0,
        }.get(version)
        if reader is None:
            raise _fail(str(path), name, f"a .npy member of version 1.0 or 2.0, got {version}")
        shape, fortran, dtype = reader(stream)
        if dtype.hasobject:
            raise _fail(str(path), name, "numbers, not Python objects (pickles are never read)")
        if most_rows is not None:
            rows = shape[0] if shape else 0
            if len(shape) > 2 or rows > most_rows or math.prod(shape[1:]) > 6:
                raise _fail(
                    str(path),
                    name,
                    f"at most {most_rows} rows of at most 6 columns (the header's count), "
                    f"got shape {shape}",
                )
        count = math.prod(shape)
        data = stream.read(count * dtype.itemsize)
        if len(data) != count * dtype.itemsize:
            raise _fail(str(path), name, f"{count} values of {dtype} (the member is truncated)")
    array = np.frombuffer(data, dtype=dtype)
    return array.reshape(shape, order="F" if fortran else "C")


def solution_from_dict(data: Any, source: str = "<dict>") -> Solution:
    """Validate the data of a solution file (format 1, 2 or 3) and build a :class:`Solution`.

    Raises:
        SolutionError: the first field that is missing, unknown, or of the wrong type,
            shape or range; the message names it.
    """

    def fail(key: str, expected: str) -> SolutionError:
        return _fail(source, key, expected)

    if not isinstance(data, dict):
        raise fail("<top>", "a JSON object")
    version = data.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool) or version not in (1, 2, 3):
        raise fail("format_version", f"1, 2 or {FORMAT_VERSION}, got {_short(version)}")
    servo_data = data.get("servo")
    if version < 3 and isinstance(servo_data, dict) and "compact" in servo_data:
        raise fail("servo.compact", f"no compact form in a file of format {version}")
    if version == 1:
        data = _upgrade_v1(data, fail)
    unknown = [key for key in data if key not in _TOP_FIELDS]
    if unknown:
        raise fail(_short(unknown[0]), f"a field of a solution file ({', '.join(_TOP_FIELDS)})")
    samples = _read_arrays(data, {n: ("samples", *spec) for n, spec in SAMPLE_ARRAYS.items()}, fail)
    count = len(samples["t"])
    if count < 1:
        raise fail("t", "at least one sample")
    if np.any(np.diff(samples["t"]) <= 0):
        raise fail("t", "strictly increasing time stamps")
    names = _phase_names(data.get("phase_names", list(LEGACY_PHASES)), fail)
    samples["phase"] = _phase_codes(samples["phase"], names, "phase", fail)
    try:
        status = PlanStatus(data["status"])
    except (KeyError, TypeError, ValueError):
        raise fail("status", f"one of {[s.value for s in PlanStatus]}") from None
    texts = {}
    for key in ("strategy", "problem_name", "message"):
        if not isinstance(data.get(key), str):
            raise fail(key, f"a string, got {_short(data.get(key))}")
        texts[key] = data[key]
    stats = _read_stats(data.get("stats"), fail)
    if stats.samples != count:
        raise fail("stats.samples", f"{count} (the number of samples), got {stats.samples}")
    metadata = _read_metadata(data.get("metadata", {}), fail)
    corrections = _read_corrections(data.get("ik_corrections"), count, stats, fail)
    parts = {
        name: _read_part(name, data[name], fail)
        for name in PARTS
        if name in data and data[name] is not None
    }
    servo = parts.get("servo")
    if servo is not None and servo.phase is not None:
        parts["servo"] = servo.replaced(phase=_phase_codes(servo.phase, names, "servo.phase", fail))
    return Solution(
        problem_name=texts["problem_name"],
        strategy=texts["strategy"],
        status=status,
        message=texts["message"],
        **samples,
        ik_corrections=corrections,
        stats=stats,
        metadata=metadata,
        **parts,
    )


def _phase_names(value: Any, fail: Callable[[str, str], SolutionError]) -> list[str]:
    """The file's phase names: each one of :data:`PHASES` (or "seam", an older file's weld)."""
    known = (*PHASES, "seam")
    if not (
        isinstance(value, list)
        and 0 < len(value) <= 64
        and all(isinstance(name, str) and name in known for name in value)
    ):
        raise fail("phase_names", f"a list of phase names, each one of {', '.join(known)}")
    return value


def _phase_codes(
    codes: np.ndarray, names: list[str], key: str, fail: Callable[[str, str], SolutionError]
) -> np.ndarray:
    """A file's phase codes (indices into its ``names``) as codes of :data:`PHASES`."""
    if np.any((codes < 0) | (codes >= len(names))):
        raise fail(key, f"values 0..{len(names) - 1} (indices into phase_names)")
    table = np.array([PHASES.index("weld" if name == "seam" else name) for name in names])
    result = table[codes].astype(np.int8)
    result.setflags(write=False)
    return result


def _read_corrections(
    value: Any, count: int, stats: SolutionStats, fail: Callable[[str, str], SolutionError]
) -> Corrections:
    if not isinstance(value, dict):
        raise fail("ik_corrections", "an object with sample, error_before, jump, q_jump")
    _no_unknown(value, _PART_ARRAYS["ik_corrections"], "ik_corrections", fail)
    arrays = _read_arrays(value, _PART_ARRAYS["ik_corrections"], fail, "ik_corrections.")
    corrections = Corrections(**arrays)
    if np.any((corrections.sample < 0) | (corrections.sample >= count)):
        raise fail("ik_corrections.sample", f"sample indices in 0..{count - 1}")
    if len(corrections) and stats.ik_calls < len(corrections):
        raise fail("stats.ik_calls", f"at least {len(corrections)} (one per correction)")
    return corrections


_SCALARS: dict[str, dict[str, tuple[type, str]]] = {
    "job": {},
    # field → (type, rule): rule "text", "count" (int >= 0), "positive", "nonnegative", "flag"
    "start": {
        "theta1_branch": (str, "branch"),
        "elbow": (str, "elbow"),
        "chosen_automatically": (bool, "flag"),
        "eq4_fastest_speed_m_s": (float, "optional"),
        "other_branch_fastest_m_s": (float, "optional"),
        "other_branch_reason": (str, "text"),
    },
    "weld": {
        "objective": (str, "objective"),
        "requested_speed_m_s": (float, "positive"),
        "speed_m_s": (float, "positive"),
        "eq4_fastest_speed_m_s": (float, "nonnegative"),
        "theta1_redundancy": (bool, "flag"),
    },
    "nlp": {
        "objective": (str, "objective"),
        "status": (str, "text"),
        "iterations": (int, "count"),
        "speed_m_s": (float, "positive"),
        "fallback": (str, "fallback"),
    },
    "retimed": {"duration_s": (float, "nonnegative")},
    "servo": {
        "samples": (int, "count"),
        "duration_s": (float, "nonnegative"),
        "peak_speed_m_s": (float, "optional"),
        "max_position_error_m": (float, "optional"),
        "max_orientation_error_rad": (float, "optional"),
    },
}


def _read_part(name: str, value: Any, fail: Callable[[str, str], SolutionError]) -> Any:
    """One typed part (weld, nlp, retimed, servo): every field present, typed and in range."""
    kind = PARTS[name]
    names = [item.name for item in fields(kind)]
    if not isinstance(value, dict):
        raise fail(name, f"an object with {', '.join(names)}")
    _no_unknown(value, names, name, fail)
    store = None
    specs, fixed = _PART_ARRAYS[name], {"six": 6, "phases": len(PHASES)}
    if name == "servo" and value.get("compact") is not None:
        store = _read_compact(value["compact"], fail)
        present = [key for key in _SERVO if value.get(key) is not None]
        if present:
            raise fail(f"servo.{present[0]}", "no array beside servo.compact (one or the other)")
        # the samples stay in their compact form (checked block by block below)
        specs = {key: spec for key, spec in specs.items() if key not in _SERVO}
        fixed["servo samples"] = store.samples
    arrays = _read_arrays(value, specs, fail, f"{name}.", fixed=fixed) if specs else {}
    values: dict[str, Any] = {}
    for key, (wanted, rule) in _SCALARS[name].items():
        if key not in value:
            if key in ("fallback", "other_branch_reason") or rule == "optional":
                continue
            raise fail(f"{name}.{key}", "a value (missing)")
        if rule == "optional" and value[key] is None:
            continue  # not recorded (a file of format 1)
        values[key] = _scalar(value[key], wanted, rule, f"{name}.{key}", fail)
    if name == "servo":
        if store is not None and values.get("samples") != store.samples:
            raise fail("servo.compact.samples", f"{values.get('samples')} (servo.samples)")
        if store is not None:
            lazy: dict[str, Any] = dict.fromkeys(_SERVO)
            return _checked_servo(ServoSamples(**values, **arrays, **lazy, compact=store), fail)
        return _checked_servo(ServoSamples(**values, **arrays, compact=store), fail)
    if name == "nlp":
        nlp = NLPSummary(**values, **arrays)
        if nlp.segments < 1 or len(nlp.arc) != nlp.segments + 1:
            raise fail("nlp.arc", f"{nlp.segments + 1} segment ends for {nlp.segments} segments")
        if np.any(np.diff(nlp.arc) <= 0):
            raise fail("nlp.arc", "strictly increasing arc lengths")
        if np.any((nlp.binding < 0) | (nlp.binding > 5)):
            raise fail("nlp.binding", "joint indices 0..5")
        return nlp
    if name == "start":
        return StartSummary(**values)
    if name == "job":
        job = JobSummary(**arrays)
        if len(job.phase_time_s) != len(PHASES):
            raise fail("job.phase_time_s", f"{len(PHASES)} times, one per phase of phase_names")
        return job
    return WeldSummary(**values) if name == "weld" else RetimedSummary(**values)


def _read_compact(value: Any, fail: Callable[[str, str], SolutionError]) -> ServoStore:
    """The servo samples' compact form: counts, then tables shaped by them, then their values.

    Everything a motion or segment refers to must exist (offsets into the tables,
    sample ranges inside their motion or the raw rows), times and knots must be
    ordered, and the segments must hold servo.compact.samples samples, at most
    ``MAX_COMPACT_SAMPLES``; then the store regenerates the arrays.
    """
    where = "servo.compact"
    if not isinstance(value, dict):
        raise fail(where, "an object with period, counts and tables")
    names = ("period", *_COMPACT_COUNTS, *_COMPACT_ARRAYS)
    _no_unknown(value, names, where, fail)
    period = _scalar(value.get("period"), float, "positive", f"{where}.period", fail)
    limits = {
        "samples": MAX_COMPACT_SAMPLES,
        "motions": _MOST_MOTIONS,
        "segment_rows": _MOST_MOTIONS,
        "phase_rows": _MOST_PHASES,
        "knot_rows": MAX_SAMPLES,
        "raw_rows": MAX_COMPACT_SAMPLES,
    }
    counts: dict[str, int] = {}
    for key in _COMPACT_COUNTS:
        item = value.get(key)
        if not isinstance(item, int) or isinstance(item, bool) or not 0 <= item <= limits[key]:
            raise fail(
                f"{where}.{key}", f"a whole number from 0 to {limits[key]}, got {_short(item)}"
            )
        counts[key] = item
    if counts["motions"] < 1 or counts["knot_rows"] < 2 * counts["motions"]:
        raise fail(f"{where}.knot_rows", "at least one motion of at least two knots each")
    tables = _read_arrays(value, _COMPACT_ARRAYS, fail, f"{where}.", fixed=_compact_rows(counts))
    motions = _compact_motions(tables, period, counts, fail)
    segments = _compact_segments(tables, motions, counts, fail)
    raw = (tables[name] for name in ("raw_t", "raw_q", "raw_qd", "raw_qdd"))
    return ServoStore(motions, segments, *raw)


def _compact_motions(
    tables: dict[str, np.ndarray],
    period: float,
    counts: dict[str, int],
    fail: Callable[[str, str], SolutionError],
) -> tuple[PathMotion, ...]:
    where = "servo.compact"
    durations = tables["durations"]
    if np.any(durations <= 0) or np.any(durations / period > MAX_COMPACT_SAMPLES):
        raise fail(
            f"{where}.durations",
            f"durations > 0 of at most {MAX_COMPACT_SAMPLES} periods of {period:g} s",
        )
    for key, least, total in (("phase_offsets", 1, "phase_rows"), ("knot_offsets", 2, "knot_rows")):
        offsets = tables[key]
        if offsets[0] != 0 or offsets[-1] != counts[total] or np.any(np.diff(offsets) < least):
            raise fail(
                f"{where}.{key}",
                f"offsets from 0 to {counts[total]} ({total}), at least {least} rows per motion",
            )
    motions = []
    for k, duration in enumerate(durations):
        phases = tables["phases"][tables["phase_offsets"][k] : tables["phase_offsets"][k + 1]]
        knots = tables["knots"][tables["knot_offsets"][k] : tables["knot_offsets"][k + 1]]
        if np.any(np.diff(phases[:, 0]) < 0):
            raise fail(f"{where}.phases", f"phase start times in order (motion {k})")
        if np.any(np.diff(knots) <= 0):
            raise fail(f"{where}.knots", f"strictly increasing knots (motion {k})")
        rows = slice(
            4 * (tables["knot_offsets"][k] - k), 4 * (tables["knot_offsets"][k + 1] - k - 1)
        )
        coefficients = tables["coefficients"][rows].reshape(-1, 4, 6).transpose(1, 0, 2)
        motions.append(
            PathMotion(
                period,
                float(duration),
                np.array(phases),
                np.array(knots),
                np.ascontiguousarray(coefficients),
            )
        )
    return tuple(motions)


def _compact_segments(
    tables: dict[str, np.ndarray],
    motions: tuple[PathMotion, ...],
    counts: dict[str, int],
    fail: Callable[[str, str], SolutionError],
) -> tuple[Segment, ...]:
    where = "servo.compact.segments"
    rows = tables["segments"]
    sizes = np.array([motion.samples for motion in motions] + [counts["raw_rows"]])
    source, first, stop = rows[:, 0], rows[:, 1], rows[:, 2]
    if np.any((source < RAW) | (source >= len(motions))):
        raise fail(where, f"motion indices -1 (raw rows) to {len(motions) - 1}")
    if np.any((first < 0) | (stop <= first) | (stop > sizes[source])):
        raise fail(where, "sample ranges first < stop inside their motion (or the raw rows)")
    if int((stop - first).sum()) != counts["samples"]:
        raise fail(where, f"{counts['samples']} samples in all (servo.compact.samples)")
    return tuple(
        Segment(int(m), int(a), int(b), float(base), float(offset))
        for (m, a, b), (base, offset) in zip(rows, tables["segment_times"], strict=True)
    )


def _checked_servo(servo: ServoSamples, fail: Callable[[str, str], SolutionError]) -> ServoSamples:
    """The servo summary must describe its samples (when they are kept)."""
    if np.any(servo.qd_max_abs < 0):
        raise fail("servo.qd_max_abs", "magnitudes >= 0")
    if servo.seam is not None and np.any(servo.seam < 0):
        raise fail("servo.seam", "seam indices >= 0")
    if servo.omitted:
        return servo
    if servo.from_compact and not servo.materialised:
        expected = _regenerated_summary(servo, fail)
    else:
        if servo.samples != len(servo.t):
            raise fail("servo.samples", f"{len(servo.t)} (the number of servo samples)")
        if np.any(np.diff(servo.t) <= 0):
            raise fail("servo.t", "strictly increasing time stamps")
        of = ServoSamples.of(servo.t, servo.q, servo.qd, servo.qdd)
        expected = {key: getattr(of, key) for key in ("duration_s", "q_end", "qd_max_abs")}
    regenerated = servo.from_compact and not servo.materialised
    for key, wanted in expected.items():
        got = getattr(servo, key)
        if not (
            np.allclose(got, wanted, rtol=REGENERATED_RTOL, atol=REGENERATED_ATOL)
            if regenerated
            else np.array_equal(got, wanted)
        ):
            value = np.array2string(np.asarray(wanted), max_line_width=10**6, separator=", ")
            raise fail(f"servo.{key}", f"the value of the servo samples, {value}")
    return servo


def _regenerated_summary(
    servo: ServoSamples, fail: Callable[[str, str], SolutionError]
) -> dict[str, Any]:
    """The summary of samples held as their compact form, regenerated block by block (not
    kept), each block checked as a file's arrays are: finite numbers, strictly increasing
    time stamps (across block edges too)."""
    previous = -math.inf
    first = last_q = None
    fastest = np.zeros(6)
    with np.errstate(all="ignore"):  # an overflow gives inf, which the checks name
        for start, block in servo.blocks():
            for name, values in zip(_SERVO, block, strict=True):
                if not np.all(np.isfinite(values)):
                    raise fail(f"servo.{name}", "finite numbers only (found NaN or inf)")
            t, q, qd, _ = block
            if t[0] <= previous or np.any(np.diff(t) <= 0):
                raise fail("servo.t", "strictly increasing time stamps")
            first = t[0] if start == 0 else first
            previous, last_q = t[-1], q[-1]
            fastest = np.maximum(fastest, np.abs(qd).max(axis=0))
    if first is None or last_q is None:
        raise fail("servo.samples", "at least one servo sample beside servo.compact")
    return {
        "duration_s": float(previous - first),
        "q_end": np.array(last_q, dtype=float),
        "qd_max_abs": fastest,
    }


def _scalar(
    value: Any, wanted: type, rule: str, key: str, fail: Callable[[str, str], SolutionError]
) -> Any:
    if wanted is str:
        choices = {
            "objective": ("track", "min_time"),
            "fallback": ("", "min_time"),
            "branch": ("azimuth", "opposite"),
            "elbow": ("up", "down"),
        }.get(rule)
        if not isinstance(value, str) or (choices is not None and value not in choices):
            raise fail(
                key, f"{'one of ' + repr(choices) if choices else 'a string'}, got {_short(value)}"
            )
        return value
    if wanted is bool:
        if not isinstance(value, bool):
            raise fail(key, f"true or false, got {_short(value)}")
        return value
    if wanted is int:
        if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= MAX_SAMPLES:
            raise fail(key, f"a whole number from 0 to {MAX_SAMPLES}, got {_short(value)}")
        return value
    if not _finite_number(value):
        raise fail(key, f"a finite number, got {_short(value)}")
    number = float(value)
    if (rule == "positive" and not number > 0) or (
        rule in ("nonnegative", "optional") and number < 0
    ):
        raise fail(key, f"a number {'>' if rule == 'positive' else '>='} 0, got {_short(value)}")
    return number


def _no_unknown(
    value: dict[str, Any], names: Any, where: str, fail: Callable[[str, str], SolutionError]
) -> None:
    unknown = [key for key in value if key not in names]
    if unknown:
        raise fail(f"{where}.{_short(unknown[0])}", f"a field of {where} ({', '.join(names)})")


def _read_metadata(value: Any, fail: Callable[[str, str], SolutionError]) -> dict[str, Any]:
    """Provenance: a JSON object; its known keys typed (strings, a 64-hex hash, settings)."""
    if not isinstance(value, dict):
        raise fail("metadata", "a JSON object")
    for key in ("package_version", "source", "strategy"):
        if key in value and not isinstance(value[key], str):
            raise fail(f"metadata.{key}", f"a string, got {_short(value[key])}")
    digest = value.get("problem_hash")
    if digest is not None and not (isinstance(digest, str) and _HEX.fullmatch(digest)):
        raise fail("metadata.problem_hash", f"64 hex digits, got {_short(digest)}")
    settings = value.get("solver_settings")
    if settings is not None and not _plain_settings(settings):
        raise fail("metadata.solver_settings", "an object of strings, finite numbers and objects")
    try:  # the file must be one the format writes back: strict JSON, no NaN or inf
        json.dumps(value, allow_nan=False)
    except (ValueError, TypeError, RecursionError):
        raise fail(
            "metadata", "strict JSON (no NaN or Infinity, nothing nested too deeply)"
        ) from None
    return value


def _plain_settings(value: Any, depth: int = 0) -> bool:
    if isinstance(value, dict):
        return depth < 4 and all(
            isinstance(k, str) and _plain_settings(v, depth + 1) for k, v in value.items()
        )
    return isinstance(value, str | bool) or _finite_number(value)


def _short(value: object) -> str:
    if isinstance(value, np.ndarray):
        return f"an array {value.shape}"
    try:
        text = repr(value)
    except (ValueError, RecursionError):
        text = f"<{type(value).__name__}>"
    return text if len(text) <= 60 else text[:57] + "..."


def _finite_number(value: object) -> bool:
    if not isinstance(value, int | float) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an int beyond the float range
        return False


def _read_stats(value: object, fail: Callable[[str, str], SolutionError]) -> SolutionStats:
    """The ``stats`` object: every field present, numbers finite, margins of 6 numbers."""
    if not isinstance(value, dict):
        raise fail("stats", "a JSON object")
    names = [item.name for item in fields(SolutionStats)]
    missing = [n for n in names if n not in value]
    unknown = [n for n in value if n not in names]
    if missing or unknown:
        raise fail("stats", f"the fields {names} (missing {missing}, unknown {unknown[:3]})")
    values: dict[str, Any] = {}
    for key in names:
        item = value[key]
        where = f"stats.{key}"
        if key in ("ik_calls", "samples"):
            if not isinstance(item, int) or isinstance(item, bool) or not 0 <= item <= MAX_SAMPLES:
                raise fail(where, f"a whole number from 0 to {MAX_SAMPLES}, got {_short(item)}")
            values[key] = item
        elif key in ("position_margin", "velocity_margin"):
            if not isinstance(item, list | tuple) or len(item) != 6:
                raise fail(where, f"6 numbers, got {_short(item)}")
            if not all(_finite_number(v) for v in item):
                raise fail(where, f"6 finite numbers, got {_short(item)}")
            values[key] = tuple(float(v) for v in item)
        elif key == "phase_times_s":
            if not isinstance(item, dict) or not all(
                isinstance(k, str) and _finite_number(v) for k, v in item.items()
            ):
                raise fail(where, "an object of phase names to seconds")
            values[key] = {k: float(v) for k, v in item.items()}
        else:
            if not _finite_number(item):
                raise fail(where, f"a finite number, got {_short(item)}")
            values[key] = float(item)
    return SolutionStats(**values)


def _read_arrays(
    data: dict[str, Any],
    specs: dict[str, _ArraySpec],
    fail: Callable[[str, str], SolutionError],
    prefix: str = "",
    fixed: dict[str, int] | None = None,
) -> dict[str, Any]:
    """Arrays typed, shaped, finite and read-only; arrays of one count share their first axis.

    specs: name → (count name, tail shape, dtype); ``fixed`` gives
    counts known in advance (e.g. ``{"six": 6}``).
    """
    counts: dict[str, int] = dict(fixed or {})
    arrays: dict[str, np.ndarray] = {}
    for name, (count_name, tail, dtype) in specs.items():
        key = f"{prefix}{name}"
        if f"{prefix}{name}" in OPTIONAL_ARRAYS and data.get(name) is None:
            continue  # left out: the part's default (the servo samples of one seam's weld)
        if name not in data:
            raise fail(key, "an array (missing)")
        try:
            raw = np.asarray(data[name])
            if raw.dtype.kind not in "biuf":  # complex, text, objects: refuse, don't cast
                raise TypeError(f"numbers of kind bool/int/float, got dtype {raw.dtype}")
            array = _exact_cast(raw, dtype)
        except (TypeError, ValueError, OverflowError) as error:
            raise fail(key, f"an array of numbers ({' '.join(str(error).split())[:120]})") from None
        if array.size == 0 and array.ndim == 1:
            array = array.reshape(0, *tail)  # JSON writes an empty (0, 6) array as []
        if count_name == "six":
            expected: tuple[int, ...] = (6, *tail)
        else:
            rows = len(array) if array.ndim else -1
            counts.setdefault(count_name, rows)
            expected = (counts[count_name], *tail)
        if count_name == "segment ends" and "segments" in counts:
            expected = (counts["segments"] + 1, *tail)
        if array.shape != expected:
            raise fail(key, f"shape {expected}, got {array.shape}")
        if array.dtype == float and not np.all(np.isfinite(array)):
            raise fail(key, "finite numbers only (found NaN or inf)")
        array.setflags(write=False)
        arrays[name] = array
    return arrays


def _exact_cast(raw: np.ndarray, dtype: type) -> np.ndarray:
    """``raw`` as ``dtype``, refusing a cast that would change a value.

    Float to int or bool would truncate 1.5, wrap 300 into int8 and turn NaN
    into an arbitrary integer (numpy only warns); such values are a ValueError.
    """
    if dtype is float or raw.dtype == np.dtype(dtype):
        return np.array(raw, dtype=dtype)
    low, high = (0, 1) if dtype is bool else (np.iinfo(dtype).min, np.iinfo(dtype).max)
    with np.errstate(invalid="ignore", over="ignore"):  # float16 against the int64 range
        exact = np.isfinite(raw) & (raw == np.round(raw)) & (raw >= low) & (raw <= high)
    if not np.all(exact):
        bad = raw[~exact].flat[0].item()
        kind = "0 or 1" if dtype is bool else f"whole numbers from {low} to {high}"
        raise ValueError(f"{kind} only, found {bad!r}")
    return np.array(raw, dtype=dtype)


# --------------------------------------------------------------------------- version 1

_V1_CORRECTIONS = ("sample", "error_before", "jump", "q_jump")
_V1_SERVO = ("t", "q", "qd", "qdd")
_V1_SERVO_SUMMARY = ("servo_omitted", "servo_samples", "servo_duration_s", "servo_q_end")


def _upgrade_v1(data: dict[str, Any], fail: Callable[[str, str], SolutionError]) -> dict[str, Any]:
    """A version-1 file's data in the version-2 layout (see the module docstring)."""
    data = dict(data)
    data["format_version"] = FORMAT_VERSION
    corrections = {}
    for name in _V1_CORRECTIONS:
        key = f"correction_{name}"
        if key not in data:
            raise fail(key, "an array (missing)")
        corrections[name] = data.pop(key)
    data["ik_corrections"] = corrections
    metadata = data.get("metadata", {})
    if not isinstance(metadata, dict):
        raise fail("metadata", "a JSON object")
    metadata = dict(metadata)
    data["metadata"] = metadata
    servo = {name: data.pop(f"servo_{name}") for name in _V1_SERVO if f"servo_{name}" in data}
    steps = {
        name: data.pop(f"step_{name}")
        for name in ("arc", "margin", "binding", "binding_max")
        if f"step_{name}" in data
    }
    pipeline = metadata.pop("pipeline", None)
    summary = {
        key: metadata.pop(key)
        for key in (*_V1_SERVO_SUMMARY, "servo_qd_max_abs")
        if key in metadata
    }
    omitted = summary.get("servo_omitted", False)
    if not isinstance(omitted, bool):
        raise fail("metadata.servo_omitted", f"true or false, got {_short(omitted)}")
    if servo and len(servo) != len(_V1_SERVO):
        raise fail(
            "servo_t", "the four servo arrays servo_t, servo_q, servo_qd, servo_qdd together"
        )
    if servo and np.size(servo["t"]):
        data["servo"] = {**servo, **_v1_servo_summary(servo)}
    elif omitted:
        data["servo"] = {
            "t": [], "q": [], "qd": [], "qdd": [],
            "samples": summary.get("servo_samples"),
            "duration_s": summary.get("servo_duration_s"),
            "q_end": summary.get("servo_q_end"),
            "qd_max_abs": summary.get("servo_qd_max_abs"),
        }  # fmt: skip
    if pipeline is None:
        return data
    if not isinstance(pipeline, dict):
        raise fail("metadata.pipeline", "a JSON object")
    if not (steps and np.size(steps.get("margin", []))):
        metadata["v1_pipeline"] = pipeline  # a stopped plan's partial summary: kept as it was
        return data
    data["nlp"] = {
        "objective": pipeline.get("objective"),
        "status": pipeline.get("nlp_status"),
        "iterations": pipeline.get("nlp_iterations"),
        "speed_m_s": pipeline.get("nlp_speed_m_s"),
        **steps,
        "fallback": pipeline.get("nlp_fallback", ""),
    }
    data["weld"] = {
        "objective": pipeline.get("objective"),
        "requested_speed_m_s": pipeline.get("requested_speed_m_s"),
        "speed_m_s": pipeline.get("weld_speed_m_s"),
        "eq4_fastest_speed_m_s": pipeline.get("eq4_fastest_speed_m_s"),
        "theta1_redundancy": pipeline.get("theta1_redundancy", False),
    }
    if "retimed_duration_s" in pipeline:
        data["retimed"] = {"duration_s": pipeline["retimed_duration_s"]}
    return data


def _v1_servo_summary(servo: dict[str, Any]) -> dict[str, Any]:
    """The servo summary of format-1 servo arrays; {} when they are not arrays of numbers
    (the validation of the arrays then says what is wrong)."""
    try:
        with np.errstate(all="ignore"):
            t, q, qd = (np.asarray(servo[name], dtype=float) for name in ("t", "q", "qd"))
            return {
                "samples": len(t),
                "duration_s": float(t[-1] - t[0]),
                "q_end": q[-1].tolist(),
                "qd_max_abs": np.abs(qd).max(axis=0).tolist(),
            }
    except (ValueError, TypeError, IndexError):
        return {}
