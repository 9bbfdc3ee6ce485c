"""A sweep's files: the journal ``OUT.jsonl`` and the results file ``OUT`` (.parquet or .csv).

With an output file every finished row is appended at once to the journal
(one JSON line, flushed and fsynced), so an interrupt or a crash loses no
finished point and ``resume`` runs only the missing ones; the journal's first
line says which sweep it is, and only the same sweep resumes it. ``OUT`` itself
is written atomically (:func:`mwr_opt.files.atomic_write`) at the end and on an
interrupt. A file that cannot be written is a SweepIOError naming it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mwr_opt.errors import InputError
from mwr_opt.files import atomic_write
from mwr_opt.problem import Problem, problem_to_mapping
from mwr_opt.sweeps.columns import _FLOAT_COLUMNS, _TEXT_COLUMNS, RESULT_COLUMNS
from mwr_opt.sweeps.errors import SweepError, SweepIOError
from mwr_opt.sweeps.evaluate import PointSettings
from mwr_opt.sweeps.parameters import Parameter, Point

if TYPE_CHECKING:
    import pandas as pd

RESULT_SUFFIXES = (".parquet", ".csv")
JOURNAL_SUFFIX = ".jsonl"
JOURNAL_FORMAT = 1
"""Version of the journal layout; a journal of another version is not resumed."""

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
    """Write ``frame`` to ``path`` (.parquet or .csv) atomically (``files.atomic_write``)."""

    def write(handle: Any) -> None:
        if path.suffix.lower() == ".csv":
            frame.to_csv(handle, index=False)
        else:
            frame.to_parquet(handle, index=False, engine="pyarrow")

    try:
        atomic_write(path, write)
    except OSError as error:
        raise SweepIOError(path, error, "write the results") from error


def _json_scalar(value: object) -> Any:
    """numpy scalars as Python numbers in the journal."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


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
    if not isinstance(out, str | os.PathLike):
        raise InputError("out", out, "None or a results file path (.parquet or .csv)")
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
