#!/usr/bin/env python
# ruff: noqa: E501  (the case catalogues are tables, one case a line)
"""Adversarial run: hundreds of generated hostile inputs across mwr-opt's CLI and API.

Each case runs in a subprocess of its own with a timeout and an address-space
cap (``RLIMIT_AS``, set in ``preexec_fn``); the run records its exit code,
stdout, stderr, wall time and peak RSS (``os.wait4``) and judges it:

- it ends within the timeout and the memory cap (no signal, no ``MemoryError``);
- stderr holds no ``Traceback`` (nor ``Exception ignored``);
- the exit code is a documented one (0, 1, 2, 130, 141) and one the case allows
  (a case that must be refused may not exit 0, nor may an option that does not apply);
- stderr has the documented shape for that exit code: an error is exactly one
  line ``mwr-opt COMMAND: error: MESSAGE`` or, for an argparse usage error,
  argparse's usage block followed by that one error line; an interrupt one line
  ``mwr-opt COMMAND: interrupted…``; a closed pipe (141) nothing; a success at
  most the ``saved …`` lines of ``plan --json``. API cases print a named
  ``mwr_opt.errors.MwrError`` as one line ``ClassName: message``; any other
  exception is a traceback, a failure.

Classes (``--only`` picks some): ``problem-files``, ``set-values``,
``special-files``, ``solution-files``, ``options``, ``signals``, ``api``.
The cases are generated from ``--seed`` (the same seed, count and machine give
the same inputs; the moment a SIGINT lands depends on the machine's speed).

    python tests/adversarial.py --cases 1000 --seed 1 --jobs 2 --out report.json

Exit status 1 if any case fails. The inputs live in a work folder (``--workdir``,
else a temporary one, kept when a case failed) so that a failing case's printed
command reproduces it. ``python tests/adversarial.py --api-call INPUTS CODE`` is the
driver of the API cases (it runs CODE with a small problem and solutions loaded).
docs/reliability.md ("Adversarial run") records the last run.

This is a script, not a pytest module (no ``test_`` prefix): it takes minutes.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import copy
import json
import math
import os
import pickle
import random
import re
import resource
import selectors
import shlex
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
import zipfile
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
PROBLEMS = sorted((REPO / "problems").glob("*.toml"))
V1_GOLDEN = REPO / "tests" / "golden" / "v1" / "paper_line.npz"

CLASSES = (
    "problem-files",
    "set-values",
    "special-files",
    "solution-files",
    "options",
    "signals",
    "api",
)
WEIGHTS = {
    "problem-files": 0.27,
    "set-values": 0.10,
    "special-files": 0.10,
    "solution-files": 0.20,
    "options": 0.13,
    "signals": 0.07,
    "api": 0.13,
}
"""Share of ``--cases`` each class gets."""

DOCUMENTED_EXITS = (0, 1, 2, 130, 141)
REFUSED = (2,)
ANY = (0, 1, 2)
VALID = (0, 1)
OK = (0,)

TIMEOUT_S = 60.0
MEMORY_CAP = 3 * 2**30
"""Address-space cap of each case [bytes] (RLIMIT_AS)."""
CAPTURE_BYTES = 1 << 20
"""Most bytes of stdout and of stderr kept per case (the rest is read and dropped)."""
LONGEST_ERROR_LINE = 5000
"""Longest error line accepted [characters] beyond the longest argument: a message may quote
the argument it refuses, but must not echo a file's content."""

FIRST_SIGINT_S = 0.08
"""Earliest SIGINT [s]: before it the interpreter starts (site, the console script's imports)
and Python's own start-up prints a traceback on Ctrl-C (docs/reliability.md)."""

IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0
ROOT_NOTE = "running as root: chmod 000 does not stop root reading the file"


# =========================================================================== cases


@dataclass
class Case:
    """One hostile input and what must happen with it."""

    id: str
    cls: str
    what: str
    argv: list[str | bytes]
    command: str  # the mwr-opt subcommand ("check", "plan", …), or "api"
    expect: tuple[int, ...]
    cwd: str = ""
    stdout_mode: str = "pipe"  # pipe | closed | head (read one line, then close)
    stderr_mode: str = "pipe"  # pipe | closed
    stdin_mode: str = "devnull"  # devnull | pipe (held open, never written)
    interrupts: tuple[float, ...] = ()  # SIGINT to the process group after these delays [s]
    timeout: float = TIMEOUT_S
    env: dict[str, str] = field(default_factory=dict)
    skip: str = ""
    absent: tuple[str, ...] = ()  # files that must not exist afterwards (a pickle's marker)
    kind: str = ""  # what kind of input, for the counts of docs/reliability.md


@dataclass
class Result:
    returncode: int | None
    stdout: str
    stderr: str
    wall_s: float
    peak_rss_mb: float
    timed_out: bool
    note: str = ""


@dataclass
class Outcome:
    case: Case
    result: Result | None
    reasons: list[str]
    error_style: str = ""

    @property
    def passed(self) -> bool:
        return not self.reasons and not self.case.skip


class Workspace:
    """The folder of the generated inputs (``inputs/``) and of each case's cwd (``cases/``)."""

    def __init__(self, root: Path, mwr: list[str]) -> None:
        self.root = root
        self.inputs = root / "inputs"
        self.cases = root / "cases"
        self.inputs.mkdir(parents=True, exist_ok=True)
        self.cases.mkdir(parents=True, exist_ok=True)
        self.mwr = mwr
        self._names: set[str] = set()

    def file(self, name: str, data: bytes | str) -> Path:
        path = self.inputs / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
        return path

    def case_dir(self, case_id: str) -> Path:
        path = self.cases / case_id
        path.mkdir(parents=True, exist_ok=True)
        return path


def mwr_command() -> list[str]:
    """The ``mwr-opt`` console script of this Python (as a user runs it)."""
    script = Path(sys.executable).parent / "mwr-opt"
    if script.exists():
        return [str(script)]
    found = shutil.which("mwr-opt")
    return [found] if found else [sys.executable, "-m", "mwr_opt.cli"]


# =========================================================================== TOML


class Raw(str):
    """A TOML literal written as is (nan, a datetime, a deep array)."""


def toml_value(value: Any) -> str:
    if isinstance(value, Raw):
        return str(value)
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
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    return json.dumps(str(value))


def toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key, ensure_ascii=False)


def toml_document(mapping: dict[str, Any]) -> str:
    """Top-level scalars first, then one ``[table]`` per table (nested tables inline)."""
    lines = [f"{toml_key(k)} = {toml_value(v)}" for k, v in mapping.items() if not _is_table(v)]
    for key, value in mapping.items():
        if _is_table(value):
            lines.append(f"\n[{toml_key(key)}]")
            lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in value.items()]
    return "\n".join(lines) + "\n"


def _is_table(value: Any) -> bool:
    return isinstance(value, dict) and not isinstance(value, Raw)


def leaves(data: Any, prefix: tuple = ()) -> list[tuple]:
    """Key paths of every leaf (scalars and array elements) and of every array and table."""
    found = []
    if isinstance(data, dict):
        for key, value in data.items():
            found.append((*prefix, key))
            found += leaves(value, (*prefix, key))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            found.append((*prefix, index))
            found += leaves(value, (*prefix, index))
    return found


def get_at(data: Any, path: tuple) -> Any:
    for part in path:
        data = data[part]
    return data


def set_at(data: Any, path: tuple, value: Any) -> None:
    get_at(data, path[:-1])[path[-1]] = value


def delete_at(data: Any, path: tuple) -> None:
    del get_at(data, path[:-1])[path[-1]]


def path_text(path: tuple) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def short_seam_text(text: str, problem: Path) -> str:
    """The problem's text with its seam shortened, so that a valid plan of it is quick."""
    if problem.stem == "runs_into_limit":
        return text  # keeps its stop at the position limit (exit 1); 1500 steps plan fast
    text = re.sub(r"(?m)^duration = .*$", "duration = 5.0", text)
    return re.sub(r"(?m)^length = .*$", "length = 0.008", text)


# =========================================================================== .npy / .npz by hand


def npy_bytes(descr: str, shape: tuple, data: bytes, fortran: bool = False) -> bytes:
    """A .npy file (format 1.0) with this header and data, written without numpy."""
    header = repr({"descr": descr, "fortran_order": fortran, "shape": tuple(shape)})
    header += " " * (-(len(header) + 11) % 64) + "\n"
    if len(header) > 65535:
        return b"\x93NUMPY\x02\x00" + struct.pack("<I", len(header)) + header.encode() + data
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode() + data


def npy_parse(raw: bytes) -> tuple[str, bool, tuple, bytes]:
    """(descr, fortran_order, shape, data) of a .npy file."""
    major = raw[6]
    if major == 1:
        (length,) = struct.unpack("<H", raw[8:10])
        start = 10
    else:
        (length,) = struct.unpack("<I", raw[8:12])
        start = 12
    header = ast.literal_eval(raw[start : start + length].decode("latin1"))
    return header["descr"], header["fortran_order"], header["shape"], raw[start + length :]


def npz_members(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def npz_write(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return path


def header_text(members: dict[str, bytes]) -> str:
    descr, _, _, data = npy_parse(members["header.npy"])
    assert descr.startswith("<U")
    return data.decode("utf-32-le").rstrip("\x00")


def header_member(text: str) -> bytes:
    return npy_bytes(f"<U{max(len(text), 1)}", (), text.encode("utf-32-le"))


class _Marker:
    """Unpickling this creates a file: proof that a pickle was read."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (open, (self.marker, "w"))


# =========================================================================== the workspace

BUILD = r"""
import json, shutil, sys
from pathlib import Path
import numpy as np
import mwr_opt
from mwr_opt.strategies import plan

inputs, v1 = Path(sys.argv[1]), Path(sys.argv[2])
problem = mwr_opt.load_problem(inputs / "base" / "paper_line.toml")
plan(problem, "hybrid").save(inputs / "h.json")
plan(problem, "hybrid").save(inputs / "h.npz")
optimal = plan(problem, "optimal")
optimal.save(inputs / "o.json")
optimal.save(inputs / "o.npz")
shutil.copy(v1, inputs / "v1.npz")
archive = np.load(v1)
data = json.loads(str(archive["header"]))
for name in archive.files:
    if name != "header":
        data[name] = archive[name].tolist()
(inputs / "v1.json").write_text(json.dumps(data))
print("built")
"""


def build_workspace(ws: Workspace) -> None:
    """Base problems (seams shortened), their solutions, and the special files."""
    for problem in PROBLEMS:
        ws.file(f"base/{problem.name}", short_seam_text(problem.read_text("utf-8"), problem))
    done = subprocess.run(
        [sys.executable, "-c", BUILD, str(ws.inputs), str(V1_GOLDEN)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ws.inputs,
    )
    if done.returncode != 0:
        raise SystemExit(f"adversarial: building the workspace failed:\n{done.stderr}")
    special = ws.inputs / "special"
    special.mkdir(exist_ok=True)
    for suffix in (".toml", ".json", ".npz", ".gif", ".urdf", ".csv"):
        with contextlib.suppress(FileExistsError):
            os.mkfifo(special / f"fifo{suffix}")
        (special / f"folder{suffix}").mkdir(exist_ok=True)
        for name, target in (
            ("zero", "/dev/zero"),
            ("null", "/dev/null"),
            ("urandom", "/dev/urandom"),
            ("stdin", "/proc/self/fd/0"),
            ("mem", "/proc/self/mem"),
            ("status", "/proc/self/status"),
            ("dangling", str(special / "no-such-target")),
            ("loop", str(special / f"loop2{suffix}")),
            ("loop2", str(special / f"loop{suffix}")),
        ):
            link = special / f"{name}{suffix}"
            if not link.is_symlink():
                link.symlink_to(target)
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        with contextlib.suppress(OSError):
            sock.bind(str(special / f"socket{suffix}"))
        sock.close()
    (special / "out").mkdir(exist_ok=True)  # FIFOs an --out replaces: not the shared ones
    for name in ("fifo.json", "fifo.csv"):
        with contextlib.suppress(FileExistsError):
            os.mkfifo(special / "out" / name)
    base = ws.inputs / "base" / "paper_line.toml"
    for suffix, source in ((".toml", base), (".json", ws.inputs / "h.json")):
        unreadable = special / f"unreadable{suffix}"
        shutil.copy(source, unreadable)
        unreadable.chmod(0)
    locked = special / "locked"
    locked.mkdir(exist_ok=True)
    shutil.copy(base, locked / "p.toml")
    shutil.copy(ws.inputs / "h.json", locked / "h.json")
    locked.chmod(0)
    for name, size in (("sparse_10GB.toml", 10 * 2**30), ("sparse_5GB.json", 5 * 2**30)):
        with open(special / name, "wb") as handle:
            handle.truncate(size)
    with open(special / "sparse_2GB.json", "wb") as handle:
        handle.truncate(2 * 2**30)
    invalid = (REPO / "tests" / "data" / "broken" / "name_empty.toml").read_bytes()
    for name in ("bad\nname.toml", "bad\rname.toml", "esc\x1b[2J\x1b[31mname.toml"):
        (special / name).write_bytes(invalid)
    (special / ("n" * 250 + ".toml")).write_bytes(base.read_bytes())
    for name, content in ((b"/\xff\xfe.toml", invalid), (b"/ok\xff.toml", base.read_bytes())):
        with open(os.fsencode(special) + name, "wb") as handle:
            handle.write(content)
    other = base.read_text("utf-8").replace("a2 = 0.40", "a2 = 0.55")
    ws.file("other_robot.toml", other)
    hybrid_problem = base.read_text("utf-8").replace('strategy = "optimal"', 'strategy = "hybrid"')
    ws.file("hybrid_default.toml", hybrid_problem)


# =========================================================================== generators


def _pick(rng: random.Random, items: Sequence[Any]) -> Any:
    return items[rng.randrange(len(items))]


KINDS: list[str] = []
"""The mutation kinds drawn for the case being generated (its Case.kind)."""


def _kind(kind: str) -> str:
    KINDS.append(kind)
    return kind


def _mwr(ws: Workspace, *args: str | bytes | Path) -> list[str | bytes]:
    return [*ws.mwr, *(a if isinstance(a, bytes) else str(a) for a in args)]


def _base_problem(rng: random.Random, ws: Workspace) -> Path:
    return ws.inputs / "base" / _pick(rng, [p.name for p in PROBLEMS])


WRONG_TYPES = [
    ("a string", "text"),
    ("an empty string", ""),
    ("a bool", True),
    ("an array", [1, 2, 3]),
    ("an empty array", []),
    ("a table", {"a": 1}),
    ("a datetime", Raw("1979-05-27T07:32:00Z")),
    ("a local time", Raw("07:32:00")),
    ("a local date", Raw("1979-05-27")),
]
NON_FINITE = [Raw("nan"), Raw("inf"), Raw("-inf"), Raw("+nan"), Raw("-nan"), Raw("+inf")]
NON_FINITE_TEXT = ["NaN", "inf", "1e999", "Infinity", "-inf", "0x10", "1,5", " 1"]
EXTREMES = [
    1e308,
    -1e308,
    1.7976931348623157e308,
    5e-324,
    -5e-324,
    1e-320,
    -0.0,
    0.0,
    2**63 - 1,
    -(2**63),
    Raw("0x7fffffffffffffff"),
    Raw("1_000"),
    Raw("0o777"),
    Raw("0b1"),
    Raw("+1e-12"),
    1,
    -1,
]
NEAR_MISSES = ["velocty", "acceleraton", "strategie", "a11", "Name", "seam ", "planer", "jerks"]


def _numeric_paths(mapping: dict[str, Any]) -> list[tuple]:
    return [
        path
        for path in leaves(mapping)
        if isinstance(get_at(mapping, path), int | float)
        and not isinstance(get_at(mapping, path), bool)
    ]


def _structural(rng: random.Random, mapping: dict[str, Any]) -> tuple[str, str]:
    """Mutate the mapping in place; return (description, verdict: invalid | maybe | valid)."""
    paths = leaves(mapping)
    numeric = _numeric_paths(mapping)
    kind = _kind(
        rng.choice(
            [
                "wrong_type",
                "non_finite",
                "non_finite_text",
                "extreme",
                "huge_int",
                "array_size",
                "deep",
                "unknown_key",
                "delete",
                "swap",
                "both_forms",
                "scale",
                "edge",
                "choice",
                "segments",
                "control_text",
            ]
        )
    )
    if kind == "wrong_type":
        path = _pick(rng, paths)
        label, value = _pick(rng, WRONG_TYPES)
        set_at(mapping, path, value)
        text_ok = path in (("name",), ("description",)) and isinstance(value, str)
        array_ok = isinstance(value, list)
        verdict = "maybe" if text_ok or array_ok or path[-1] == "weights" else "invalid"
        return f"{path_text(path)} = {label}", verdict
    if kind == "non_finite":
        path = _pick(rng, numeric)
        value = _pick(rng, NON_FINITE)
        set_at(mapping, path, value)
        return f"{path_text(path)} = {value}", "invalid"
    if kind == "non_finite_text":
        path = _pick(rng, numeric)
        value = _pick(rng, NON_FINITE_TEXT)
        set_at(mapping, path, value)
        return f"{path_text(path)} = {value!r} (a string)", "invalid"
    if kind == "extreme":
        path = _pick(rng, numeric)
        value = _pick(rng, EXTREMES)
        set_at(mapping, path, value)
        return f"{path_text(path)} = {value!r}", "maybe"
    if kind == "huge_int":
        path = _pick(rng, numeric)
        digits = _pick(rng, [20, 400, 4300, 4301, 5000])
        set_at(mapping, path, Raw("9" * digits))
        return f"{path_text(path)} = a {digits}-digit integer", "invalid"
    if kind == "array_size":
        arrays = [p for p in paths if isinstance(get_at(mapping, p), list)]
        path = _pick(rng, arrays)
        size = _pick(rng, [0, 1, 5, 7, 100, 100_000])
        set_at(mapping, path, [0.1] * size)
        return f"{path_text(path)} = an array of {size} numbers", "invalid"
    if kind == "deep":
        path = _pick(rng, paths)
        depth = _pick(rng, [50, 1000, 100_000, 400_000])
        if rng.random() < 0.5:
            value = Raw("[" * depth + "1" + "]" * depth)
            label = "arrays"
        else:
            depth = min(depth, 50_000)
            value = Raw("{a = " * depth + "1" + "}" * depth)
            label = "inline tables"
        set_at(mapping, path, value)
        return f"{path_text(path)} = {label} nested {depth} deep", "invalid"
    if kind == "unknown_key":
        tables = [()] + [p for p in paths if isinstance(get_at(mapping, p), dict)]
        table = _pick(rng, tables)
        key = _pick(rng, [*NEAR_MISSES, "", "ü", "x" * 10_000, "a.b", "__class__", "\u202e"])
        get_at(mapping, table)[key] = 1.0
        where = path_text(table) or "the root"
        return f"an unknown key {key[:20]!r} in {where}", "invalid"
    if kind == "delete":
        path = _pick(rng, [p for p in paths if not isinstance(p[-1], int)])
        delete_at(mapping, path)
        optional = path[0] == "planner" or path[-1] == "base_offset"
        return f"{path_text(path)} deleted", "maybe" if optional else "invalid"
    if kind == "swap":
        limits = mapping["limits"]
        low, high = limits["position_min"], limits["position_max"]  # crossed (not a toggle)
        limits["position_min"] = [max(a, b) for a, b in zip(low, high, strict=True)]
        limits["position_max"] = [min(a, b) for a, b in zip(low, high, strict=True)]
        return "position_min and position_max crossed", "invalid"
    if kind == "both_forms":
        which = rng.randrange(3)
        if which == 0:
            mapping["start"]["q_deg"] = [0.0, 0.0, -60.0, 60.0, 0.0, 0.0]
            return "start.q and start.q_deg both", "invalid"
        if which == 1:
            seam = mapping["seam"]
            seam["length" if "duration" in seam else "duration"] = 1.0
            return "seam.duration and seam.length both", "invalid"
        mapping["limits"]["velocity_min"] = [-0.1] * 6
        return "limits.velocity and velocity_min both", "invalid"
    if kind == "scale":
        path = _pick(rng, numeric)
        factor = _pick(rng, [-1, 0, 1e30, 1e-30, 1e3, 1e-3])
        set_at(mapping, path, get_at(mapping, path) * factor)
        return f"{path_text(path)} × {factor:g}", "maybe"
    if kind == "edge":
        name, value = _pick(rng, EDGE_VALUES)
        path = tuple(re.split(r"\.", name))
        parent = get_at(mapping, path[:-1]) if len(path) > 1 else mapping
        if isinstance(parent, dict):
            if path == ("seam", "length"):
                parent.pop("duration", None)
            if path == ("seam", "duration"):
                parent.pop("length", None)
            parent[path[-1]] = value
        return f"{name} = {value!r} (at a range edge)", "maybe"
    if kind == "choice":
        key = _pick(rng, ["strategy", "objective", "theta1_redundancy"])
        value = _pick(rng, ["all", "Optimal", "", "hybrid ", "min-time", 1, ["ik"], "fixed"])
        mapping.setdefault("planner", {})[key] = value
        return f"planner.{key} = {value!r}", "maybe"
    if kind == "segments":
        value = _pick(rng, [0, -1, 1, 2, 100_000, 100_001, 1.5, True, 2**63, Raw("1e2")])
        mapping.setdefault("planner", {})["nlp_segments"] = value
        return f"planner.nlp_segments = {value!r}", "maybe"
    # control_text
    value = _pick(
        rng, ["a\nb", "\x1b[31mred\x1b[0m", "\u202eevil", "tab\there", "\x00nul", "x" * 200_000]
    )
    key = _pick(rng, ["name", "description"])
    mapping[key] = value
    return f"{key} = {value[:16]!r}…", "maybe"


EDGE_VALUES = [
    ("planner.step", 1e-6),
    ("planner.step", 1e4),
    ("planner.step", 9.99e-7),
    ("planner.max_step_angle", 1e-6),
    ("planner.max_step_angle", 3.2),
    ("planner.servo_period", 1e-5),
    ("planner.servo_period", 0.1),
    ("planner.error_threshold", 1e-12),
    ("planner.error_threshold", 1e-2),
    ("seam.length", 1e3),
    ("seam.length", 1e-6),
    ("seam.length", 1000.0000001),
    ("seam.duration", 1e7),
    ("seam.duration", 1e-6),
    ("robot.a1", 1e-3),
    ("robot.a2", 10.0),
    ("robot.d5", 10.0),
    ("robot.a3", 9.99e-4),
    ("limits.velocity", [1e-6] * 6),
    ("limits.velocity", [100.0] * 6),
    ("limits.acceleration", [1e-4] * 6),
    ("limits.jerk", [1e6] * 6),
    ("limits.position_min", [-1e4] * 6),
    ("limits.position_max", [1e4] * 6),
    ("planner.nlp_segments", 100_000),
    ("planner.weights", {"effort": 1e6, "margin": 0.0, "smoothness": 1e-12}),
]


TEXTUAL = ("duplicate_key", "duplicate_table", "bad_utf8", "nul", "bom8", "bom16", "crlf",
           "lone_cr", "truncate", "bitflip", "long_string", "empty", "binary", "size_edge",
           "comments")  # fmt: skip
"""The byte-level damages of :func:`_textual`."""


def _textual(rng: random.Random, raw: bytes) -> tuple[bytes, str, str]:
    """Damage the bytes of a (valid) problem file; return (bytes, description, verdict)."""
    kind = _kind(
        rng.choice(
            [
                "duplicate_key",
                "duplicate_table",
                "bad_utf8",
                "nul",
                "bom8",
                "bom16",
                "crlf",
                "lone_cr",
                "truncate",
                "bitflip",
                "long_string",
                "empty",
                "binary",
                "size_edge",
                "comments",
            ]
        )
    )
    lines = raw.split(b"\n")
    if kind == "duplicate_key":
        candidates = [i for i, line in enumerate(lines) if re.match(rb"^[a-z_0-9]+ = ", line)]
        i = _pick(rng, candidates)
        lines.insert(i + 1, lines[i])
        return b"\n".join(lines), f"key on line {i + 1} given twice", "invalid"
    if kind == "duplicate_table":
        table = _pick(rng, [b"robot", b"limits", b"start", b"seam", b"planner"])
        return raw + b"\n[" + table + b"]\n", f"table [{table.decode()}] twice", "invalid"
    if kind == "bad_utf8":
        junk = _pick(rng, [b"\xff\xfe", b"\xc3\x28", b"\xed\xa0\x80", b"\x80", b"\xf4\x90\x80\x80"])
        at = rng.randrange(len(raw))
        return raw[:at] + junk + raw[at:], f"invalid UTF-8 {junk!r} at byte {at}", "invalid"
    if kind == "nul":
        at = rng.randrange(len(raw))
        return raw[:at] + b"\x00" + raw[at:], f"a NUL byte at byte {at}", "invalid"
    if kind == "bom8":
        return b"\xef\xbb\xbf" + raw, "a UTF-8 byte order mark", "valid"
    if kind == "bom16":
        return raw.decode("utf-8").encode("utf-16"), "UTF-16 with a BOM", "invalid"
    if kind == "crlf":
        return raw.replace(b"\n", b"\r\n"), "CRLF line ends", "valid"
    if kind == "lone_cr":
        return raw.replace(b"\n", b"\r"), "CR line ends (classic Mac)", "invalid"
    if kind == "truncate":
        at = rng.randrange(len(raw))
        return raw[:at], f"truncated at byte {at} of {len(raw)}", "maybe"
    if kind == "bitflip":
        data = bytearray(raw)
        count = rng.randint(1, 5)
        for _ in range(count):
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        return bytes(data), f"{count} bit(s) flipped", "maybe"
    if kind == "long_string":
        size = _pick(rng, [100_000, 990_000, 1_000_001, 2_000_000])
        text = raw.decode("utf-8")
        text = re.sub(r'(?m)^name = ".*"$', lambda m: f'name = "{"x" * size}"', text, count=1)
        verdict = "invalid" if len(text.encode()) > 1_000_000 else "valid"
        return text.encode(), f"name of {size} characters", verdict
    if kind == "empty":
        data = _pick(rng, [b"", b" ", b"\n" * 1000, b"# only a comment\n", b"\t\n\t"])
        return data, f"an empty file ({len(data)} bytes of blanks/comments)", "invalid"
    if kind == "binary":
        size = _pick(rng, [1, 16, 4096, 65536])
        data = bytes(rng.randrange(256) for _ in range(size))
        return data, f"{size} random bytes", "invalid"
    if kind == "size_edge":
        target = _pick(rng, [1_000_000, 1_000_001])
        pad = target - len(raw) - 3
        data = raw + b"\n#" + b"c" * pad + b"\n"
        assert len(data) == target
        return (
            data,
            f"padded with a comment to {target} bytes",
            ("valid" if target <= 1_000_000 else "invalid"),
        )
    # comments: a comment on every line, and blank lines
    data = b"\n".join(
        line + b"  # \xc3\xa9t\xc3\xa9 \xe2\x80\x94 comment"
        if line and not line.startswith(b"#") and b'"""' not in line and not line.endswith(b"\\")
        else line
        for line in lines
    )
    return data, "a comment after every entry", "maybe"


def _problem_command(
    rng: random.Random, ws: Workspace, case_id: str, path: Path | bytes, verdict: str
) -> tuple[list[str | bytes], str, tuple[int, ...]]:
    expect = {"invalid": REFUSED, "maybe": ANY, "valid": VALID}[verdict]
    roll = rng.random()
    if roll < 0.40:
        extra = ["--json"] if rng.random() < 0.25 else []
        return _mwr(ws, "check", path, *extra), "check", expect
    if roll < 0.75:
        extra = _pick(rng, [[], ["--json"], ["--out", "sol.json"], ["--out", "sol.npz"]])
        return _mwr(ws, "plan", path, "--quiet", "--strategy", "hybrid", *extra), "plan", expect
    if roll < 0.88:
        return _mwr(ws, "plan", path, "--quiet"), "plan", expect
    if roll < 0.95:
        urdf_expect = REFUSED if verdict == "invalid" else (0, 2)
        return _mwr(ws, "urdf", path, "--out", "robot.urdf", "--limits"), "urdf", urdf_expect
    sweep_expect = REFUSED if verdict == "invalid" else (0, 2)
    return (
        _mwr(
            ws,
            *("sweep", path, "--set", "limits.velocity[3]=0.3,0.4", "--feasibility-only"),
            *("--executor", "serial", "--quiet", "--out", "s.csv"),
        ),
        "sweep",
        sweep_expect,
    )


def gen_problem_files(rng: random.Random, ws: Workspace, count: int) -> list[Case]:
    cases = []
    for index in range(count):
        case_id = f"problem-files-{index:03d}"
        base = _base_problem(rng, ws)
        raw = base.read_bytes()
        KINDS.clear()
        if rng.random() < 0.55:
            mapping = tomllib.loads(raw.decode("utf-8"))
            descriptions, verdicts = [], []
            for _ in range(rng.choice([1, 1, 1, 2, 3])):
                for _attempt in range(10):  # an earlier mutation may have removed the target
                    trial = copy.deepcopy(mapping)
                    drawn = len(KINDS)
                    try:
                        description, verdict = _structural(rng, trial)
                    except (KeyError, TypeError, IndexError, AttributeError, ValueError):
                        del KINDS[drawn:]
                        continue
                    mapping = trial
                    descriptions.append(description)
                    verdicts.append(verdict)
                    break
            verdict = (
                "invalid"
                if "invalid" in verdicts
                else ("maybe" if "maybe" in verdicts else "valid")
            )
            data = toml_document(mapping).encode("utf-8", "surrogatepass")
            what = f"{base.name}: " + "; ".join(descriptions)
        else:
            data, description, verdict = _textual(rng, raw)
            what = f"{base.name}: {description}"
        path = ws.file(f"problem-files/{index:03d}.toml", data)
        argv, command, expect = _problem_command(rng, ws, case_id, path, verdict)
        case = Case(case_id, "problem-files", what, argv, command, expect)
        case.kind = " · ".join(("file " if len(KINDS) == 1 and KINDS[0] in TEXTUAL else "") + k
                              for k in KINDS)  # fmt: skip
        cases.append(case)
    return cases


SET_PATHS = [
    "limits.velocity[3]",
    "limits.velocity",
    "limits.velocity_min[0]",
    "limits.velocity_max[2]",
    "limits.acceleration[1]",
    "limits.position_min[4]",
    "planner.step",
    "planner.max_step_angle",
    "seam.length",
    "seam.duration",
    "seam.velocity[0]",
    "seam.velocity",
    "start.q[2]",
    "start.q_deg[3]",
    "robot.a1",
    "robot.base_offset[2]",
    "planner.error_threshold",
    "name",
    "description",
    "planner.strategy",
]
HOSTILE_PATHS = [
    "limits.velocity[6]",
    "limits.velocity[-1]",
    "limits.velocity[99999999999999999999]",
    "limits.velocity[" + "9" * 5000 + "]",
    "limits",
    "limits.velocity.x",
    ".limits",
    "limits..velocity",
    "limits.velocity [3]",
    "LIMITS.VELOCITY[3]",
    "robot.a1[0]",
    "límits.velocity",
    "",
    " ",
    "a" * 10_000,
    "planner.weights",
    "robot",
    "seam.velocity[3]",
    "limits.velocity[3][0]",
    "planner.nlp_steps",
    "__class__",
    "start.q_deg",
]
HOSTILE_VALUES = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e999",
    "-1e999",
    "1e308",
    "5e-324",
    "-0.0",
    "0",
    "-1",
    "1e-320",
    "0x10",
    "1_000",
    "true",
    "false",
    "text",
    '"quoted"',
    '"a:b"',
    '"unterminated',
    "[1,2,3]",
    "{}",
    "null",
    "None",
    "1" * 4300,
    "1" * 4301,
    "1" * 100_000,
    "0." + "1" * 100_000,
    "1e" + "9" * 5000,
    "0.1,0.2",
    "0.1:0.2:3",
    "0.1:0.2",
    "0.1:0.2:3:log",
    "1:" + "9" * 5000 + ":3",
    "0.1:0.2:" + "9" * 5000,
    "=",
    "a=b",
    "🙂",
    "\u202e0.2",
    " 0.2 ",
    ",",
    "0.2,",
    "1e-12",
    "+0.5",
    ".5",
    "5.",
]


_MULTI = {"0.1,0.2", "0.1:0.2:3", "0.1:0.2", "0.1:0.2:3:log", ",", "0.2,", '"unterminated',
          "[1,2,3]", "1:" + "9" * 5000 + ":3", "0.1:0.2:" + "9" * 5000}  # fmt: skip
_NEVER_VALID = {"true", "false", "1e999", "-1e999", "1" * 4300, "1" * 4301, "1" * 100_000,
                "1e" + "9" * 5000}  # fmt: skip
_TEXT = {"nan", "NaN", "inf", "-inf", "text", "🙂", "None", "null", "{}", "=", "a=b", "0x10",
         "1_000", "\u202e0.2", '"quoted"', '"a:b"'}  # fmt: skip


def _surely_refused(path: str, value: str, assigned: bool) -> bool:
    """Whether ``--set PATH=VALUE`` must be refused whatever the strategy."""
    if not assigned or value in _MULTI or value in _NEVER_VALID:
        return True
    if path in HOSTILE_PATHS:
        return path != "planner.nlp_steps"
    if path == "planner.strategy":
        return True  # none of the values is a strategy's name
    return path not in ("name", "description") and value in _TEXT


def _sweep_refuses(path: str, value: str, assigned: bool) -> bool:
    """Whether ``mwr-opt sweep --set PATH=VALUES --feasibility-only`` must be refused before
    any point runs (a value the problem refuses only fails its point)."""
    unparsable = {'"unterminated', ",", "0.2,", "1" * 4301, "1" * 100_000, "0.1:0.2",
                  "1:" + "9" * 5000 + ":3", "0.1:0.2:" + "9" * 5000, "[1,2,3]"}  # fmt: skip
    if not assigned or value in unparsable:
        return True
    if path in ("limits", "planner.weights", "robot", "start.q_deg"):
        return False  # entries of the problem: the value fails its point
    # names no entry, or one the feasibility-only evaluation does not read
    return path in HOSTILE_PATHS or path.startswith("limits.acceleration")


def gen_set_values(rng: random.Random, ws: Workspace, count: int) -> list[Case]:
    cases = []
    base = ws.inputs / "base" / "paper_line.toml"
    for index in range(count):
        case_id = f"set-values-{index:03d}"
        roll = rng.random()
        if roll < 0.45:
            path, value = _pick(rng, SET_PATHS), _pick(rng, HOSTILE_VALUES)
            kind = "hostile value"
        elif roll < 0.75:
            path, value = _pick(rng, HOSTILE_PATHS), _pick(rng, ["0.2", "1", "nan", "text", "0"])
            kind = "hostile path"
        else:
            path, value = _pick(rng, SET_PATHS), _pick(rng, ["0.2", "0.001", "1", "0", "-0.0"])
            kind = "plain value"
        assignment = f"{path}={value}" if rng.random() > 0.05 else path  # no "=" at all
        kind = kind if "=" in assignment else "no '='"
        sure_bad = _surely_refused(path, value, "=" in assignment)
        expect = REFUSED if sure_bad else ANY
        command = _pick(rng, ["check", "plan", "plan", "optimal", "sweep"])
        if command == "sweep":  # lists and ranges are the sweep's; a bad value fails its point
            expect = REFUSED if _sweep_refuses(path, value, "=" in assignment) else (0, 2)
            argv = _mwr(
                ws, "sweep", base, "--set", assignment, "--feasibility-only", "--executor",
                "serial", "--quiet", "--out", "s.csv",
            )  # fmt: skip
        elif command == "check":
            argv = _mwr(ws, "check", base, "--set", assignment)
        elif command == "plan":
            argv = _mwr(ws, "plan", base, "--quiet", "--strategy", "hybrid", "--set", assignment)
        else:
            argv = _mwr(ws, "plan", base, "--quiet", "--set", assignment)
            command = "plan"
        shown = (
            assignment
            if len(assignment) <= 60
            else assignment[:40] + f"… ({len(assignment)} chars)"
        )
        what = f"--set {shown!r}"
        case = Case(case_id, "set-values", what, argv, command, expect)
        case.kind = (
            f"{kind} · {'plan optimal' if command == 'plan' and 'hybrid' not in argv else command}"
        )
        cases.append(case)
    return cases


def _special_catalogue(
    ws: Workspace,
) -> list[tuple[str, list[str | bytes], str, tuple[int, ...], str, str]]:
    special = ws.inputs / "special"
    base = ws.inputs / "base" / "paper_line.toml"
    solution = ws.inputs / "h.json"
    kinds = ["fifo", "folder", "zero", "null", "urandom", "stdin", "mem", "status", "dangling",
             "loop", "socket", "unreadable", "locked"]  # fmt: skip
    catalogue: list[tuple[str, list[str | bytes], str, tuple[int, ...], str, str]] = []

    def target(kind: str, suffix: str) -> Path:
        if kind == "locked":
            return special / "locked" / ("p.toml" if suffix == ".toml" else "h.json")
        return special / f"{kind}{suffix}"

    for kind in kinds:
        skip = ROOT_NOTE if IS_ROOT and kind in ("unreadable", "locked") else ""
        problem = target(kind, ".toml")
        catalogue += [
            (f"check {kind}.toml", _mwr(ws, "check", problem), "check", REFUSED, skip, kind),
            (
                f"plan {kind}.toml",
                _mwr(ws, "plan", problem, "--quiet", "--strategy", "hybrid"),
                "plan",
                REFUSED,
                skip,
                kind,
            ),
            (
                f"urdf {kind}.toml",
                _mwr(ws, "urdf", problem, "--out", "r.urdf"),
                "urdf",
                REFUSED,
                skip,
                kind,
            ),
        ]
        if kind in ("unreadable", "locked"):
            continue
        sol_json, sol_npz = target(kind, ".json"), target(kind, ".npz")
        catalogue += [
            (f"compare {kind}.json GOOD", _mwr(ws, "compare", sol_json, solution), "compare",
             REFUSED, skip, kind),
            (f"compare GOOD {kind}.npz", _mwr(ws, "compare", solution, sol_npz), "compare",
             REFUSED, skip, kind),
            (f"animate {kind}.npz", _mwr(ws, "animate", sol_npz, "--out", "a.gif", "--quiet"),
             "animate", REFUSED, skip, kind),
            (f"animate --problem {kind}.toml",
             _mwr(ws, "animate", solution, "--out", "a.gif", "--problem", problem, "--quiet",
                  "--frames", "2", "--dpi", "10"), "animate", REFUSED, skip, kind),
            (f"sweep {kind}.toml",
             _mwr(ws, "sweep", problem, "--set", "limits.velocity[3]=0.3", "--feasibility-only",
                  "--executor", "serial", "--quiet", "--out", "s.csv"), "sweep", REFUSED, skip,
             kind),
        ]  # fmt: skip
    for kind in ("unreadable", "locked"):
        skip = ROOT_NOTE if IS_ROOT else ""
        catalogue.append(
            (f"compare {kind}.json GOOD", _mwr(ws, "compare", target(kind, ".json"), solution),
             "compare", REFUSED, skip, kind)
        )  # fmt: skip
    outputs = [
        ("plan --out fifo.json", ["plan", base, "--quiet", "--strategy", "hybrid", "--out",
                                   special / "out" / "fifo.json"], "plan", (0, 2)),
        ("plan --out folder.json", ["plan", base, "--quiet", "--strategy", "hybrid", "--out",
                                     special / "folder.json"], "plan", REFUSED),
        ("plan --out /proc/x.json", ["plan", base, "--quiet", "--strategy", "hybrid", "--out",
                                      "/proc/x.json"], "plan", REFUSED),
        ("plan --out /sys/x.npz", ["plan", base, "--quiet", "--strategy", "hybrid", "--out",
                                    "/sys/x.npz"], "plan", REFUSED),
        ("plan --plot folder", ["plan", base, "--quiet", "--strategy", "hybrid", "--plot",
                                 special / "folder.csv"], "plan", REFUSED),
        ("plan --plot /proc/x.png", ["plan", base, "--quiet", "--strategy", "hybrid", "--plot",
                                      "/proc/x.png"], "plan", REFUSED),
        ("animate --out folder.gif", ["animate", solution, "--out", special / "folder.gif",
                                       "--quiet", "--frames", "2", "--dpi", "10"], "animate",
         REFUSED),
        ("animate --out /proc/a.gif", ["animate", solution, "--out", "/proc/a.gif", "--quiet",
                                        "--frames", "2", "--dpi", "10"], "animate", REFUSED),
        ("urdf --out folder.urdf", ["urdf", base, "--out", special / "folder.urdf"], "urdf",
         REFUSED),
        ("urdf --out /proc/r.urdf --limits", ["urdf", base, "--out", "/proc/r.urdf", "--limits"],
         "urdf", REFUSED),
        ("sweep --out folder.csv", ["sweep", base, "--set", "limits.velocity[3]=0.3",
                                     "--feasibility-only", "--executor", "serial", "--quiet",
                                     "--out", special / "folder.csv"], "sweep", REFUSED),
        ("sweep --out /proc/s.csv", ["sweep", base, "--set", "limits.velocity[3]=0.3",
                                      "--feasibility-only", "--executor", "serial", "--quiet",
                                      "--out", "/proc/s.csv"], "sweep", REFUSED),
        ("sweep --out fifo.csv", ["sweep", base, "--set", "limits.velocity[3]=0.3",
                                   "--feasibility-only", "--executor", "serial", "--quiet",
                                   "--out", special / "out" / "fifo.csv"], "sweep", (0, 2)),
        ("check sparse 10 GB .toml", ["check", special / "sparse_10GB.toml"], "check", REFUSED),
        ("compare sparse 5 GB .json", ["compare", special / "sparse_5GB.json", solution],
         "compare", REFUSED),
        ("compare sparse 2 GB .json (read under the memory cap)",
         ["compare", special / "sparse_2GB.json", solution], "compare", REFUSED),
        ("check a name with a newline", ["check", special / "bad\nname.toml"], "check", REFUSED),
        ("check a name with a CR", ["check", special / "bad\rname.toml"], "check", REFUSED),
        ("check a name with escape codes", ["check", special / "esc\x1b[2J\x1b[31mname.toml"],
         "check", REFUSED),
        ("check a missing name with a newline", ["check", special / "no\nsuch.toml"], "check",
         REFUSED),
        ("compare a missing name with a newline", ["compare", special / "no\nsuch.json",
                                                    solution], "compare", REFUSED),
        ("animate --out a name with a newline in a missing folder",
         ["animate", solution, "--out", special / "no\nfolder" / "a.gif"], "animate", REFUSED),
        ("check a 250-character name", ["check", special / ("n" * 250 + ".toml")], "check",
         VALID),
        ("check a name over NAME_MAX", ["check", special / ("n" * 300 + ".toml")], "check",
         REFUSED),
        ("check a path over PATH_MAX", ["check", "/" + "d/" * 3000 + "p.toml"], "check", REFUSED),
        ("check ''", ["check", ""], "check", REFUSED),
        ("check -", ["check", "-"], "check", REFUSED),
        ("check folder.toml/", ["check", f"{special / 'folder.toml'}/"], "check", REFUSED),
        ("check a non-UTF-8 name (invalid file)",
         ["check", os.fsencode(special) + b"/\xff\xfe.toml"], "check", REFUSED),
        ("plan a non-UTF-8 name (valid file)",
         ["plan", os.fsencode(special) + b"/ok\xff.toml", "--quiet", "--strategy", "hybrid"],
         "plan", VALID),
        ("plan a non-UTF-8 name, a strict-UTF-8 stdout (valid file)",
         ["plan", os.fsencode(special) + b"/ok\xff.toml", "--quiet", "--strategy", "hybrid"],
         "plan", VALID),
        ("check a non-UTF-8 missing name", ["check", os.fsencode(special) + b"/\xfe\xff.toml"],
         "check", REFUSED),
    ]  # fmt: skip
    for label, args, command, expect in outputs:
        catalogue.append((label, _mwr(ws, *args), command, expect, "", "out"))
    return catalogue


def _special_kind(kind: str, label: str) -> str:
    if kind != "out":
        return kind
    if "--out" in label or "--plot" in label:
        return "output path"
    if "sparse" in label:
        return "sparse file"
    return "file name"


def gen_special_files(rng: random.Random, ws: Workspace, count: int) -> list[Case]:
    catalogue = _special_catalogue(ws)
    rng.shuffle(catalogue)
    cases = []
    for index in range(count):
        label, argv, command, expect, skip, kind = catalogue[index % len(catalogue)]
        if index >= len(catalogue):
            label += f" (again, #{index // len(catalogue) + 1})"
        case = Case(f"special-files-{index:03d}", "special-files", label, argv, command, expect)
        case.skip = skip
        case.kind = _special_kind(kind, label)
        if kind == "stdin":
            case.stdin_mode = "pipe"
        if "strict-UTF-8" in label:
            case.env = {"PYTHONIOENCODING": "utf-8:strict"}
        cases.append(case)
    return cases


JSON_VALUES = [
    None,
    float("nan"),
    float("inf"),
    -float("inf"),
    1e308,
    -0.0,
    5e-324,
    10**400,
    Raw("1" * 5000),
    "",
    "x" * 100_000,
    [],
    {},
    [[[]]],
    True,
    0,
    -1,
    2**63,
    "complete",
]


def _json_text(value: Any) -> str:
    """JSON with NaN/Infinity allowed and Raw values written as they are."""
    if isinstance(value, Raw):
        return str(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)}: {_json_text(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(_json_text(v) for v in value) + "]"
    return json.dumps(value)


def _json_paths(data: Any, rng: random.Random, prefix: tuple = ()) -> list[tuple]:
    """Key paths into a solution's JSON; long arrays contribute a few sampled indices."""
    found = []
    if isinstance(data, dict):
        for key, value in data.items():
            found.append((*prefix, key))
            found += _json_paths(value, rng, (*prefix, key))
    elif isinstance(data, list) and data:
        for index in sorted({0, len(data) - 1, rng.randrange(len(data))}):
            found.append((*prefix, index))
            found += _json_paths(data[index], rng, (*prefix, index))
    return found


V1_PIPELINE_EDITS = [
    ("nlp_status", 5),
    ("nlp_iterations", "8"),
    ("weld_speed_m_s", -1.0),
    ("weld_speed_m_s", float("nan")),
    ("requested_speed_m_s", None),
    ("objective", "fastest"),
    ("eq4_fastest_speed_m_s", "fast"),
    ("theta1_redundancy", "no"),
    ("nlp_fallback", 3),
    ("retimed_duration_s", -5.0),
    ("retimed_duration_s", float("inf")),
    ("nlp_speed_m_s", 10**400),
]
V1_METADATA_EDITS = [
    ("servo_omitted", "yes"),
    ("servo_samples", "many"),
    ("servo_samples", -1),
    ("servo_q_end", [0.0] * 5),
    ("servo_qd_max_abs", [float("nan")] * 6),
    ("servo_duration_s", None),
    ("pipeline", [1, 2]),
    ("pipeline", "text"),
    ("pipeline", None),
]


def _solution_json_mutation(
    rng: random.Random, data: dict[str, Any], name: str, ws: Workspace, index: int
) -> tuple[bytes, str, str]:
    """A hostile edit of a solution's JSON data; (bytes, description, verdict)."""
    kind = rng.choice(
        ["value", "value", "delete", "unknown", "version", "nan", "deep", "wrap", "v1", "source",
         "text"]
    )  # fmt: skip
    if name.startswith("v1") and rng.random() < 0.6:
        kind = "v1"
    _kind(f"json {kind}")
    if kind == "value":
        path = _pick(rng, _json_paths(data, rng))
        value = _pick(rng, JSON_VALUES)
        set_at(data, path, value)
        shown = repr(value) if not isinstance(value, str | Raw) or len(value) < 20 else "long text"
        return _json_text(data).encode(), f"{path_text(path)} = {shown}", "maybe"
    if kind == "delete":
        path = _pick(rng, [p for p in _json_paths(data, rng) if not isinstance(p[-1], int)])
        delete_at(data, path)
        optional = path[0] in ("metadata", "weld", "nlp", "retimed", "servo") and len(path) == 1
        free = ("metadata", "phase_times_s", "solver_settings")  # free-form objects
        optional = optional or any(name in path[:-1] for name in free)
        return (
            _json_text(data).encode(),
            f"{path_text(path)} deleted",
            ("maybe" if optional else "invalid"),
        )
    if kind == "unknown":
        tables = [()] + [p for p in _json_paths(data, rng) if isinstance(get_at(data, p), dict)]
        free = ("metadata", "solver_settings", "phase_times_s")  # free-form objects
        table = _pick(rng, [t for t in tables if not any(name in t for name in free)])
        get_at(data, table)["extra_field"] = 1
        return (
            _json_text(data).encode(),
            f"an unknown field in {path_text(table) or 'the top'}",
            ("invalid"),
        )
    if kind == "version":
        value = _pick(rng, [0, 4, -1, "2", 2.0, True, None, 10**100, [2], Raw("2e0")])
        data["format_version"] = value
        verdict = "invalid"
        return _json_text(data).encode(), f"format_version = {value!r}", verdict
    if kind == "nan":
        where = _pick(
            rng, ["t", "q", "stats.duration_s", "metadata.x", "metadata.solver_settings.step"]
        )
        parts = where.split(".")
        target = data
        for part in parts[:-1]:
            target = target.setdefault(part, {})
        if parts[-1] in ("t", "q"):
            target[parts[-1]][-1] = float("nan") if parts[-1] == "t" else [float("nan")] * 6
        else:
            target[parts[-1]] = float("nan")
        verdict = "maybe" if where == "metadata.x" else "invalid"
        return _json_text(data).encode(), f"NaN in {where}", verdict
    if kind == "deep":
        depth = _pick(rng, [1000, 100_000, 1_000_000])
        inner = json.dumps(data)
        if rng.random() < 0.5:
            text = "[" * depth + inner + "]" * depth
            return text.encode(), f"the solution wrapped in {depth} arrays", "invalid"
        text = inner[:-1] + ', "metadata_deep": ' + '{"a": ' * depth + "1" + "}" * depth + "}"
        return text.encode(), f"a field of objects nested {depth} deep", "invalid"
    if kind == "wrap":
        path = _pick(rng, [p for p in _json_paths(data, rng) if isinstance(get_at(data, p), list)])
        set_at(data, path, [get_at(data, path)])
        return _json_text(data).encode(), f"{path_text(path)} wrapped in a list", "invalid"
    if kind == "source":
        value = _pick(
            rng,
            [
                "/dev/zero",
                str(ws.inputs / "special" / "fifo.toml"),
                str(ws.inputs / "special" / "folder.toml"),
                "../../../../etc/passwd",
                "x" * 10_000,
                "a\nb.toml",
                str(ws.inputs / "base" / "paper_line.toml"),
                "",
                "<mapping>",
                str(ws.inputs / "special" / "sparse_10GB.toml"),
            ],
        )
        data.setdefault("metadata", {})["source"] = value
        shown = value if len(value) < 60 else f"{len(value)} characters"
        return _json_text(data).encode(), f"metadata.source = {shown!r}", "maybe"
    if kind == "text":
        key = _pick(rng, ["problem_name", "strategy", "message", "metadata.source"])
        value = _pick(
            rng, ["\ud800", "\udcff", "a\nb", "\r\x1b[2J", "x" * 1_000_000, "\u202e", "\x00"]
        )
        if key == "metadata.source":
            data["metadata"]["source"] = value
        else:
            data[key] = value
        shown = repr(value) if len(value) < 20 else f"{len(value)} characters"
        return json.dumps(data).encode(), f"{key} = {shown}", "maybe"
    # v1: bad summaries
    if not name.startswith("v1"):
        data = json.loads((ws.inputs / "v1.json").read_text())
    if rng.random() < 0.5:
        key, value = _pick(rng, V1_PIPELINE_EDITS)
        data["metadata"]["pipeline"][key] = value
        return _json_text(data).encode(), f"v1 metadata.pipeline.{key} = {value!r}", "maybe"
    if rng.random() < 0.7:
        key, value = _pick(rng, V1_METADATA_EDITS)
        data["metadata"][key] = value
        return _json_text(data).encode(), f"v1 metadata.{key} = {value!r}", "maybe"
    key = _pick(rng, ["step_margin", "step_arc", "servo_t", "correction_sample", "step_binding"])
    data.pop(key, None)
    return _json_text(data).encode(), f"v1 {key} missing", "maybe"


def _solution_npz_mutation(
    rng: random.Random, members: dict[str, bytes], marker: Path
) -> tuple[dict[str, bytes] | bytes, str, str]:
    kind = rng.choice(
        ["shape", "shape", "dtype", "pickle", "header", "extra", "drop", "npyversion", "rawpickle"]
    )
    _kind(f"npz {kind}")
    if kind == "shape":
        name = _pick(rng, [n for n in members if n != "header.npy"])
        descr, fortran, shape, data = npy_parse(members[name])
        new = _pick(
            rng,
            [(10**12, 6), (2**63,), (2**62, 6), (len(data), 10**9), (-1, 6), (10**6, 6),
             (50_000_000,), (3, 2, 2), ()],
        )  # fmt: skip
        members[name] = npy_bytes(descr, new, data, fortran)
        return members, f"{name} declares shape {new}", "invalid"
    if kind == "dtype":
        name = _pick(rng, [n for n in members if n != "header.npy"])
        descr, fortran, shape, data = npy_parse(members[name])
        new = _pick(rng, ["<c16", "<U3", "<M8[s]", "|b1", "<f2", "|V8", "<i8", ">f8", "|S8"])
        members[name] = npy_bytes(new, shape, data, fortran)
        return members, f"{name} read as dtype {new}", "maybe"
    if kind == "pickle":
        name = _pick(rng, [n for n in members if n != "header.npy"] + ["header.npy"])
        payload = pickle.dumps([_Marker(str(marker))])
        members[name] = npy_bytes("|O", (1,), payload)
        return members, f"{name} an object array (a pickle that would create a file)", "invalid"
    if kind == "rawpickle":
        return pickle.dumps({"t": _Marker(str(marker))}), "a pickle named .npz", "invalid"
    if kind == "header":
        text = header_text(members)
        edit = rng.randrange(5)
        if edit == 0:
            text = json.dumps(_pick(rng, [None, [1, 2], 3, "text"]))
            label = "the header not an object"
        elif edit == 1:
            data = json.loads(text)
            data["stats"]["samples"] = 50_000_000
            text = json.dumps(data)
            label = "the header says 50,000,000 samples"
        elif edit == 2:
            text = "[" * 100_000 + "]" * 100_000
            label = "the header nested 100,000 deep"
        elif edit == 3:
            text = text[: rng.randrange(len(text))]
            label = "the header truncated"
        else:
            data = json.loads(text)
            data["format_version"] = _pick(rng, [1, 4, "2"])  # 3 is the current format
            text = json.dumps(data)
            label = f"the header's format_version = {data['format_version']!r}"
        members["header.npy"] = header_member(text)
        return members, label, "maybe" if "format_version = 1" in label else "invalid"
    if kind == "extra":
        name = _pick(
            rng, ["extra.npy", "format_version.npy", "stats.npy", "servo.z.npy", "../x.npy"]
        )
        members[name] = npy_bytes("<f8", (2,), struct.pack("<2d", 1.0, 2.0))
        return members, f"an extra member {name}", "invalid"
    if kind == "drop":
        name = _pick(rng, list(members))
        del members[name]
        # format 1 writes step_* and servo_* only for plans that reached those stages
        optional = name.startswith(("step_", "servo_"))
        return members, f"member {name} missing", "maybe" if optional else "invalid"
    name = _pick(rng, list(members))
    raw = members[name]
    members[name] = raw[:6] + bytes([_pick(rng, [0, 3, 9, 255]), 0]) + raw[8:]
    return members, f"{name} with .npy version {members[name][6]}.0", "invalid"


def _zip_bomb(path: Path, source: Path) -> Path:
    """An .npz whose q member declares (50,000,000, 6) float64 (2.4 GB) of deflated zeros."""
    members = npz_members(source)
    header = json.loads(header_text(members))
    header["stats"]["samples"] = 50_000_000
    members["header.npy"] = header_member(json.dumps(header))
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as archive:
        for name, data in members.items():
            if name == "q.npy":
                info = zipfile.ZipInfo(name)
                info.compress_type = zipfile.ZIP_DEFLATED
                with archive.open(info, "w", force_zip64=True) as handle:
                    handle.write(npy_bytes("<f8", (50_000_000, 6), b""))
                    block = bytes(1 << 24)
                    for _ in range(50_000_000 * 6 * 8 // len(block)):
                        handle.write(block)
                    handle.write(bytes(50_000_000 * 6 * 8 % len(block)))
            else:
                archive.writestr(name, data)
    return path


def gen_solution_files(rng: random.Random, ws: Workspace, count: int) -> list[Case]:
    cases = []
    folder = ws.inputs / "solution-files"
    folder.mkdir(exist_ok=True)
    problem = ws.inputs / "base" / "paper_line.toml"
    bases = ["h.json", "o.json", "v1.json", "h.npz", "o.npz", "v1.npz"]
    bomb_made = False
    for index in range(count):
        case_id = f"solution-files-{index:03d}"
        name = _pick(rng, bases)
        base = ws.inputs / name
        marker = ws.cases / case_id / "UNPICKLED"
        suffix = base.suffix
        roll = rng.random()
        KINDS.clear()
        if index == min(7, count - 1) and not bomb_made:
            _kind("npz zip bomb")
            name, suffix = "h.npz", ".npz"
            _zip_bomb(folder / f"{index:03d}.npz", ws.inputs / "h.npz")
            bomb_made = True
            data, what, verdict = b"", "a zip bomb: q declares 2.4 GB of deflated zeros", "invalid"
        elif roll < 0.15:
            _kind(f"{suffix[1:]} truncated")
            raw = base.read_bytes()
            at = rng.randrange(len(raw))
            data: bytes = raw[:at]
            what, verdict = f"{name} truncated at byte {at} of {len(raw)}", "invalid"
            if suffix == ".json" and at == len(raw):
                verdict = "maybe"
        elif roll < 0.30:
            _kind(f"{suffix[1:]} bits flipped")
            raw = bytearray(base.read_bytes())
            flips = rng.choice([1, 1, 2, 5, 20])
            for _ in range(flips):
                raw[rng.randrange(len(raw))] ^= 1 << rng.randrange(8)
            data, what, verdict = bytes(raw), f"{name} with {flips} bit(s) flipped", "maybe"
        elif suffix == ".json":
            content = json.loads(base.read_text())
            data, what, verdict = _solution_json_mutation(rng, content, name, ws, index)
            what = f"{name}: {what}"
        else:
            result, what, verdict = _solution_npz_mutation(rng, npz_members(base), marker)
            data = result if isinstance(result, bytes) else b""
            path = folder / f"{index:03d}{suffix}"
            if isinstance(result, dict):
                npz_write(path, result)
            what = f"{name}: {what}"
        path = folder / f"{index:03d}{suffix}"
        if data or not path.exists():
            path.write_bytes(data)
        good = ws.inputs / ("o.json" if name.startswith(("o", "v1")) else "h.json")
        roll = rng.random()
        if roll < 0.65:
            argv, command = _mwr(ws, "compare", path, good), "compare"
            expect = REFUSED if verdict == "invalid" else ANY
        elif roll < 0.75:
            argv, command = _mwr(ws, "compare", good, path, "--json"), "compare"
            expect = REFUSED if verdict == "invalid" else ANY
        else:
            extra = ["--problem", problem] if rng.random() < 0.6 else []
            argv = _mwr(
                ws,
                "animate",
                path,
                "--out",
                "a.gif",
                "--frames",
                "3",
                "--dpi",
                "10",
                "--quiet",
                *extra,
            )
            command = "animate"
            expect = REFUSED if verdict == "invalid" else (0, 2)
        case = Case(case_id, "solution-files", what, argv, command, expect)
        case.absent = (str(marker),)
        case.kind = KINDS[0]
        cases.append(case)
    return cases


def _options_catalogue(ws: Workspace) -> list[tuple[str, list[Any], str, tuple[int, ...]]]:
    p = ws.inputs / "base" / "paper_line.toml"
    hp = ws.inputs / "hybrid_default.toml"
    other = ws.inputs / "other_robot.toml"
    sol = ws.inputs / "h.json"
    osol = ws.inputs / "o.json"
    hy = ("--quiet", "--strategy", "hybrid")
    fo = ("--feasibility-only", "--executor", "serial", "--quiet")
    v3 = "limits.velocity[3]"
    an = ("animate", sol, "--out", "a.gif", "--quiet")
    return [
        # repeated options
        ("plan --strategy twice", ["plan", p, "--quiet", "--strategy", "hybrid", "--strategy", "ik"], "plan", REFUSED),
        ("plan --out twice", ["plan", p, *hy, "--out", "a.json", "--out", "b.json"], "plan", REFUSED),
        ("plan --objective twice", ["plan", p, "--quiet", "--objective", "track", "--objective", "min_time"], "plan", REFUSED),
        ("plan --plot twice", ["plan", p, *hy, "--plot", "a.png", "--plot", "b.png"], "plan", REFUSED),
        ("plan --strategy=hybrid --strategy hybrid", ["plan", p, "--quiet", "--strategy=hybrid", "--strategy", "hybrid"], "plan", REFUSED),
        ("plan --quiet twice (a flag)", ["plan", p, *hy, "--quiet"], "plan", OK),
        ("check --json twice (a flag)", ["check", p, "--json", "--json"], "check", OK),
        ("animate --fps twice", [*an, "--fps", "10", "--fps", "20"], "animate", REFUSED),
        ("animate --out twice", ["animate", sol, "--out", "a.gif", "--out", "b.gif"], "animate", REFUSED),
        ("animate --problem twice", [*an, "--problem", p, "--problem", p], "animate", REFUSED),
        ("compare --atol-q twice", ["compare", sol, sol, "--atol-q", "1", "--atol-q", "2"], "compare", REFUSED),
        ("urdf --out twice", ["urdf", p, "--out", "a.urdf", "--out", "b.urdf"], "urdf", REFUSED),
        ("sweep --out twice", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--out", "a.csv", "--out", "b.csv"], "sweep", REFUSED),
        ("sweep --mode twice", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--mode", "grid", "--mode", "random", "--samples", "2", "--out", "s.csv"], "sweep", REFUSED),
        ("sweep the same --set path twice", ["sweep", p, "--set", f"{v3}=0.3", "--set", f"{v3}=0.4", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("plan the same --set path twice", ["plan", p, *hy, "--set", f"{v3}=0.3", "--set", f"{v3}=0.4"], "plan", REFUSED),
        ("check the same --set path twice", ["check", p, "--set", f"{v3}=0.3", "--set", f"{v3}=0.4"], "check", REFUSED),
        # --objective where it does not apply
        ("plan --objective with hybrid", ["plan", p, *hy, "--objective", "min_time"], "plan", REFUSED),
        ("plan --objective with ik", ["plan", p, "--quiet", "--strategy", "ik", "--objective", "track"], "plan", REFUSED),
        ("plan --objective with screw", ["plan", p, "--quiet", "--strategy", "screw", "--objective", "track"], "plan", REFUSED),
        ("plan --objective with all", ["plan", p, "--quiet", "--strategy", "all", "--objective", "min_time"], "plan", REFUSED),
        ("plan --objective, the problem's strategy hybrid", ["plan", hp, "--quiet", "--objective", "min_time"], "plan", REFUSED),
        ("plan --objective after --set planner.strategy=ik", ["plan", p, "--quiet", "--set", "planner.strategy=ik", "--objective", "track"], "plan", REFUSED),
        ("sweep --objective with --feasibility-only", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--objective", "min_time", "--out", "s.csv"], "sweep", REFUSED),
        ("sweep --strategy with --feasibility-only", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--strategy", "ik", "--out", "s.csv"], "sweep", REFUSED),
        ("sweep --objective with --strategy hybrid", ["sweep", p, "--set", f"{v3}=0.3", "--executor", "serial", "--quiet", "--strategy", "hybrid", "--objective", "track", "--out", "s.csv"], "sweep", REFUSED),
        # --set of an entry the strategy does not read
        ("plan hybrid --set planner.objective", ["plan", p, *hy, "--set", "planner.objective=min_time"], "plan", REFUSED),
        ("plan ik --set planner.weights.margin", ["plan", p, "--quiet", "--strategy", "ik", "--set", "planner.weights.margin=2"], "plan", REFUSED),
        ("plan screw --set limits.jerk[0]", ["plan", p, "--quiet", "--strategy", "screw", "--set", "limits.jerk[0]=3"], "plan", REFUSED),
        ("plan screw --set planner.error_threshold", ["plan", p, "--quiet", "--strategy", "screw", "--set", "planner.error_threshold=1e-6"], "plan", REFUSED),
        ("plan ik --set planner.max_step_angle", ["plan", p, "--quiet", "--strategy", "ik", "--set", "planner.max_step_angle=0.02"], "plan", REFUSED),
        ("plan hybrid --set planner.nlp_steps", ["plan", p, *hy, "--set", "planner.nlp_steps=50"], "plan", REFUSED),
        ("plan hybrid --set planner.nlp_segments", ["plan", p, *hy, "--set", "planner.nlp_segments=50"], "plan", REFUSED),
        ("plan all --set planner.servo_period", ["plan", p, "--quiet", "--strategy", "all", "--set", "planner.servo_period=0.002"], "plan", REFUSED),
        ("plan hybrid --set planner.theta1_redundancy", ["plan", p, *hy, "--set", "planner.theta1_redundancy=fixed"], "plan", REFUSED),
        ("plan hybrid --set limits.acceleration[2]", ["plan", p, *hy, "--set", "limits.acceleration[2]=1"], "plan", REFUSED),
        ("plan hybrid --set planner.weights", ["plan", p, *hy, "--set", "planner.weights.effort=3"], "plan", REFUSED),
        ("plan --set planner.strategy=hybrid then a weight", ["plan", p, "--quiet", "--set", "planner.strategy=hybrid", "--set", "planner.weights.margin=2"], "plan", REFUSED),
        ("plan, problem strategy hybrid, --set limits.jerk", ["plan", hp, "--quiet", "--set", "limits.jerk[1]=10"], "plan", REFUSED),
        ("plan hybrid --set planner.max_step_angle (read)", ["plan", p, *hy, "--set", "planner.max_step_angle=0.02"], "plan", OK),
        ("plan optimal --set planner.weights.margin (read)", ["plan", p, "--quiet", "--set", "planner.weights.margin=2"], "plan", OK),
        ("check --set planner.weights.margin (validated, not traced)", ["check", p, "--set", "planner.weights.margin=2"], "check", VALID),
        ("check --set planner.weights.margin=-1", ["check", p, "--set", "planner.weights.margin=-1"], "check", REFUSED),
        ("sweep feasibility-only over planner.weights.margin", ["sweep", p, "--set", "planner.weights.margin=1,2", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("sweep feasibility-only over planner.nlp_segments", ["sweep", p, "--set", "planner.nlp_segments=10,20", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("sweep hybrid over limits.jerk[0]", ["sweep", p, "--set", "limits.jerk[0]=1,2", "--executor", "serial", "--quiet", "--strategy", "hybrid", "--out", "s.csv"], "sweep", REFUSED),
        # sweeps: seeds, samples, log, points
        ("sweep --seed with a grid", ["sweep", p, "--set", f"{v3}=0.3,0.4", *fo, "--seed", "3", "--out", "s.csv"], "sweep", REFUSED),
        ("sweep --samples with a grid", ["sweep", p, "--set", f"{v3}=0.3,0.4", *fo, "--samples", "3", "--out", "s.csv"], "sweep", REFUSED),
        ("sweep random without --samples", ["sweep", p, "--set", f"{v3}=0.3:0.4", *fo, "--mode", "random", "--out", "s.csv"], "sweep", REFUSED),
        ("sweep random --samples 0", ["sweep", p, "--set", f"{v3}=0.3:0.4", *fo, "--mode", "random", "--samples", "0", "--out", "s.csv"], "sweep", REFUSED),
        ("sweep random --samples -1", ["sweep", p, "--set", f"{v3}=0.3:0.4", *fo, "--mode", "random", "--samples", "-1", "--out", "s.csv"], "sweep", REFUSED),
        ("sweep random --samples 10**30", ["sweep", p, "--set", f"{v3}=0.3:0.4", *fo, "--mode", "random", "--samples", "1" + "0" * 30, "--out", "s.csv"], "sweep", REFUSED),
        ("sweep random --seed -1", ["sweep", p, "--set", f"{v3}=0.3:0.4", *fo, "--mode", "random", "--samples", "2", "--seed", "-1", "--out", "s.csv"], "sweep", REFUSED),
        ("sweep random --seed 10**30", ["sweep", p, "--set", f"{v3}=0.3:0.4", *fo, "--mode", "random", "--samples", "2", "--seed", "1" + "0" * 30, "--out", "s.csv"], "sweep", (0, 2)),
        ("sweep random --seed 2**64", ["sweep", p, "--set", f"{v3}=0.3:0.4", *fo, "--mode", "random", "--samples", "2", "--seed", str(2**64), "--out", "s.csv"], "sweep", (0, 2)),
        ("sweep random --seed of 5000 digits", ["sweep", p, "--set", f"{v3}=0.3:0.4", *fo, "--mode", "random", "--samples", "2", "--seed", "9" * 5000, "--out", "s.csv"], "sweep", (0, 2)),
        ("sweep random --samples of 5000 digits", ["sweep", p, "--set", f"{v3}=0.3:0.4", *fo, "--mode", "random", "--samples", "9" * 5000, "--out", "s.csv"], "sweep", REFUSED),
        ("sweep random (valid)", ["sweep", p, "--set", f"{v3}=0.3:0.4", *fo, "--mode", "random", "--samples", "2", "--seed", "7", "--out", "s.csv"], "sweep", OK),
        (":log with nlp_segments (not whole)", ["sweep", p, "--set", "planner.nlp_segments=10:100:5:log", "--executor", "serial", "--quiet", "--out", "s.csv"], "sweep", REFUSED),
        (":log with nlp_segments, feasibility-only", ["sweep", p, "--set", "planner.nlp_segments=1:1000:4:log", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("linear nlp_segments range not whole", ["sweep", p, "--set", "planner.nlp_segments=10:20:4", "--executor", "serial", "--quiet", "--out", "s.csv"], "sweep", REFUSED),
        (":log with a negative start", ["sweep", p, "--set", f"{v3}=-1:1:5:log", *fo, "--out", "s.csv"], "sweep", REFUSED),
        (":log with a zero start", ["sweep", p, "--set", f"{v3}=0:1:5:log", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("a range with COUNT 1", ["sweep", p, "--set", f"{v3}=0.1:0.5:1", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("a range with COUNT 1,000,001", ["sweep", p, "--set", f"{v3}=0.1:0.5:1000001", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("a grid of 1,001,000 points", ["sweep", p, "--set", f"{v3}=0.1:0.5:1000", "--set", "limits.velocity[2]=0.1:0.5:1001", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("a grid of 10**12 points", ["sweep", p, "--set", f"{v3}=0.1:0.5:1000000", "--set", "limits.velocity[2]=0.1:0.5:1000000", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("a range with START = STOP", ["sweep", p, "--set", f"{v3}=0.3:0.3:5", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("a range of nan", ["sweep", p, "--set", f"{v3}=nan:1:5", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("a range of 1e999", ["sweep", p, "--set", f"{v3}=0:1e999:5", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("a grid range without COUNT", ["sweep", p, "--set", f"{v3}=0.1:0.5", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("mixed kinds in a list", ["sweep", p, "--set", f"{v3}=0.1,true", *fo, "--out", "s.csv"], "sweep", REFUSED),
        ("--workers 0", ["sweep", p, "--set", f"{v3}=0.3", "--feasibility-only", "--quiet", "--workers", "0", "--out", "s.csv"], "sweep", REFUSED),
        ("--workers -1", ["sweep", p, "--set", f"{v3}=0.3", "--feasibility-only", "--quiet", "--workers", "-1", "--out", "s.csv"], "sweep", REFUSED),
        ("--workers with --executor serial", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--workers", "4", "--out", "s.csv"], "sweep", REFUSED),
        ("--timeout 0", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--timeout", "0", "--out", "s.csv"], "sweep", REFUSED),
        ("--timeout nan", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--timeout", "nan", "--out", "s.csv"], "sweep", REFUSED),
        ("--timeout inf", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--timeout", "inf", "--out", "s.csv"], "sweep", REFUSED),
        ("--timeout -1", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--timeout", "-1", "--out", "s.csv"], "sweep", REFUSED),
        ("--timeout with --executor dask", ["sweep", p, "--set", f"{v3}=0.3", "--feasibility-only", "--quiet", "--executor", "dask", "--timeout", "5", "--out", "s.csv"], "sweep", REFUSED),
        ("--scheduler without dask", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--scheduler", "tcp://127.0.0.1:9", "--out", "s.csv"], "sweep", REFUSED),
        ("--workers with a dask --scheduler", ["sweep", p, "--set", f"{v3}=0.3", "--feasibility-only", "--quiet", "--executor", "dask", "--scheduler", "tcp://127.0.0.1:9", "--workers", "2", "--out", "s.csv"], "sweep", REFUSED),
        ("--resume with --force", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--resume", "--force", "--out", "s.csv"], "sweep", REFUSED),
        ("--plot with three swept parameters", ["sweep", p, "--set", f"{v3}=0.3,0.4", "--set", "limits.velocity[2]=0.3,0.4", "--set", "limits.velocity[4]=0.3,0.4", *fo, "--plot", "x.png", "--out", "s.csv"], "sweep", REFUSED),
        ("--plot with nothing swept", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--plot", "x.png", "--out", "s.csv"], "sweep", REFUSED),
        ("sweep --out s.txt", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--out", "s.txt"], "sweep", REFUSED),
        ("sweep --out in a missing folder", ["sweep", p, "--set", f"{v3}=0.3", *fo, "--out", "missing/s.csv"], "sweep", REFUSED),
        ("sweep --plot x.xyz", ["sweep", p, "--set", f"{v3}=0.3,0.4", *fo, "--plot", "x.xyz", "--out", "s.csv"], "sweep", REFUSED),
        ("sweep a result column", ["sweep", p, "--set", "feasible=1,2", *fo, "--out", "s.csv"], "sweep", REFUSED),
        # animate options
        *[(f"animate --dpi {v}", [*an, "--frames", "2", "--dpi", v], "animate", REFUSED)
          for v in ("0", "9.99", "300.01", "nan", "inf", "-80", "abc", "1e999", "")],
        *[(f"animate --fps {v}", [*an, "--frames", "2", "--dpi", "10", "--fps", v], "animate", REFUSED)
          for v in ("0", "101", "1.5", "-1", "abc", "9" * 5000)],
        *[(f"animate --frames {v}", [*an, "--dpi", "10", "--frames", v], "animate", REFUSED)
          for v in ("0", "-5", "2.5", "abc", "1000000000", "9" * 5000)],
        ("animate --dpi 10 --fps 100 --frames 2 (edges, valid)", [*an, "--frames", "2", "--dpi", "10", "--fps", "100"], "animate", OK),
        ("animate --out a.png", ["animate", sol, "--out", "a.png", "--quiet"], "animate", REFUSED),
        ("animate --out in a missing folder", ["animate", sol, "--out", "missing/a.gif", "--quiet"], "animate", REFUSED),
        ("animate --out .gif (no stem)", ["animate", sol, "--out", ".gif", "--quiet", "--frames", "2", "--dpi", "10"], "animate", (0, 2)),
        ("animate --problem missing", [*an, "--problem", "missing.toml"], "animate", REFUSED),
        ("animate --problem of another robot", [*an, "--frames", "2", "--dpi", "10", "--problem", other], "animate", REFUSED),
        ("animate an optimal solution, --problem of another robot", ["animate", osol, "--out", "a.gif", "--quiet", "--frames", "2", "--dpi", "10", "--problem", other], "animate", REFUSED),
        # compare options
        *[(f"compare --atol-q {v}", ["compare", sol, sol, "--atol-q", v], "compare", REFUSED)
          for v in ("-1", "nan", "inf", "abc", "-0.0e0x", "1e999")],
        ("compare --atol-q 1e308 (valid)", ["compare", sol, sol, "--atol-q", "1e308"], "compare", OK),
        ("compare --rtol-stats -0.0 (valid)", ["compare", sol, sol, "--rtol-stats", "-0.0"], "compare", OK),
        ("compare a solution with itself --ignore-metadata --json", ["compare", sol, sol, "--ignore-metadata", "--json"], "compare", OK),
        # output paths
        ("plan --out x.txt", ["plan", p, *hy, "--out", "x.txt"], "plan", REFUSED),
        ("plan --out in a missing folder", ["plan", p, *hy, "--out", "missing/x.json"], "plan", REFUSED),
        ("plan --out .json (no stem)", ["plan", p, *hy, "--out", ".json"], "plan", REFUSED),
        ("plan --out x.json.", ["plan", p, *hy, "--out", "x.json."], "plan", REFUSED),
        ("plan --out X.JSON (valid)", ["plan", p, *hy, "--out", "X.JSON"], "plan", OK),
        ("plan --plot x.xyz", ["plan", p, *hy, "--plot", "x.xyz"], "plan", REFUSED),
        ("plan --plot in a missing folder", ["plan", p, *hy, "--plot", "missing/x.png"], "plan", REFUSED),
        ("plan --plot x (no suffix)", ["plan", p, *hy, "--plot", "x"], "plan", REFUSED),
        ("plan --strategy all --out (three files)", ["plan", p, "--quiet", "--strategy", "all", "--out", "s.json"], "plan", OK),
        ("urdf --out x.xml", ["urdf", p, "--out", "x.xml"], "urdf", REFUSED),
        ("urdf --out in a missing folder", ["urdf", p, "--out", "missing/x.urdf"], "urdf", REFUSED),
        ("urdf --limits twice (a flag)", ["urdf", p, "--out", "x.urdf", "--limits", "--limits"], "urdf", OK),
        # the parser
        ("no command", [], "mwr-opt", REFUSED),
        ("an unknown command", ["frobnicate"], "mwr-opt", REFUSED),
        ("plan without a problem", ["plan"], "plan", REFUSED),
        ("plan with an unknown option", ["plan", p, "--fast"], "plan", REFUSED),
        ("plan with an extra argument", ["plan", p, p], "plan", REFUSED),
        ("plan --strategy fast", ["plan", p, "--strategy", "fast"], "plan", REFUSED),
        ("plan --strat hybrid (an abbreviation)", ["plan", p, "--quiet", "--strat", "hybrid"], "plan", OK),
        ("plan --o x.json (ambiguous)", ["plan", p, *hy, "--o", "x.json"], "plan", REFUSED),
        ("check --set without a value", ["check", p, "--set"], "check", REFUSED),
        ("check --set with a range", ["check", p, "--set", f"{v3}=0.1:0.2:3"], "check", REFUSED),
        ("--version", ["--version"], "mwr-opt", OK),
        ("plan --help", ["plan", "--help"], "plan", OK),
    ]  # fmt: skip


def gen_options(rng: random.Random, ws: Workspace, count: int) -> list[Case]:
    catalogue = _options_catalogue(ws)
    rng.shuffle(catalogue)
    p = ws.inputs / "base" / "paper_line.toml"
    sol = ws.inputs / "h.json"
    cases = []
    for index in range(count):
        case_id = f"options-{index:03d}"
        if index < len(catalogue):
            label, args, command, expect = catalogue[index]
        else:  # random: a repeated single-valued option, or a bad number for an option
            roll = rng.random()
            if roll < 0.5:
                option, a, b = _pick(
                    rng,
                    [("--strategy", "hybrid", "screw"), ("--out", "a.json", "a.npz"),
                     ("--plot", "a.png", "a.png"), ("--objective", "track", "track")],
                )  # fmt: skip
                args = ["plan", p, "--quiet", option, a, option, b]
                if option != "--strategy":
                    args[3:3] = ["--strategy", "optimal" if option == "--objective" else "hybrid"]
                label, command, expect = f"plan {option} twice ({a}, {b})", "plan", REFUSED
            else:
                option = _pick(rng, ["--fps", "--frames", "--dpi"])
                value = _pick(rng, ["-1", "0", "nan", "1e6", "0x10", "1_0", " 5", "5 ", "٣"])
                args = ["animate", sol, "--out", "a.gif", "--quiet", option, value]
                if option != "--frames":
                    args += ["--frames", "2"]
                label, command = f"animate {option} {value!r}", "animate"
                expect = (0, 2) if value in ("1_0", " 5", "5 ", "٣") else REFUSED
        case = Case(case_id, "options", label, _mwr(ws, *args), command, expect)
        case.kind = _options_kind(label)
        cases.append(case)
    return cases


def _options_kind(label: str) -> str:
    """The group of an options case, from its label."""
    rules = (
        ("twice", "repeated option"),
        ("objective", "objective without 'optimal'"),
        ("--set", "--set / swept entry not read"),
        ("sweep feasibility-only over", "--set / swept entry not read"),
        ("sweep hybrid over", "--set / swept entry not read"),
        ("--seed", "seed and samples"),
        ("--samples", "seed and samples"),
        ("random", "seed and samples"),
        (":log", "ranges and points"),
        ("range", "ranges and points"),
        ("grid of", "ranges and points"),
        ("COUNT", "ranges and points"),
        ("mixed kinds", "ranges and points"),
        ("a result column", "ranges and points"),
        ("--workers", "executor options"),
        ("--timeout", "executor options"),
        ("--scheduler", "executor options"),
        ("--resume", "executor options"),
        ("--dpi", "dpi, fps, frames"),
        ("--fps", "dpi, fps, frames"),
        ("--frames", "dpi, fps, frames"),
        ("--problem", "animate --problem"),
        ("an optimal solution", "animate --problem"),
        ("--atol", "compare tolerances"),
        ("--rtol", "compare tolerances"),
        ("--out", "output paths"),
        ("--plot", "output paths"),
        ("--limits", "output paths"),
    )
    return next((kind for word, kind in rules if word in label), "the parser")


def _pipe_catalogue(ws: Workspace) -> list[tuple[str, list[Any], str, tuple[int, ...], str, str]]:
    p = ws.inputs / "base" / "paper_line.toml"
    sol = ws.inputs / "h.json"
    osol = ws.inputs / "o.json"
    broken = REPO / "tests" / "data" / "broken" / "toml_syntax.toml"
    v3 = "limits.velocity[3]"
    return [
        ("check --json into a closed pipe", ["check", p, "--json"], "check", (141,), "closed", "pipe"),
        ("check into a closed pipe", ["check", p], "check", (141,), "closed", "pipe"),
        ("plan hybrid into a closed pipe", ["plan", p, "--quiet", "--strategy", "hybrid"], "plan", (141,), "closed", "pipe"),
        ("plan --json into a closed pipe", ["plan", p, "--quiet", "--json"], "plan", (141,), "closed", "pipe"),
        ("plan all into a closed pipe", ["plan", p, "--quiet", "--strategy", "all"], "plan", (141,), "closed", "pipe"),
        ("compare into a closed pipe", ["compare", sol, osol], "compare", (141,), "closed", "pipe"),
        ("compare --json into a closed pipe", ["compare", sol, sol, "--json"], "compare", (141,), "closed", "pipe"),
        ("sweep into a closed pipe", ["sweep", p, "--set", f"{v3}=0.3,0.4", "--feasibility-only", "--executor", "serial", "--quiet", "--out", "s.csv"], "sweep", (141,), "closed", "pipe"),
        ("urdf into a closed pipe", ["urdf", p, "--out", "r.urdf"], "urdf", (141,), "closed", "pipe"),
        ("animate into a closed pipe", ["animate", sol, "--out", "a.gif", "--quiet", "--frames", "2", "--dpi", "10"], "animate", (141,), "closed", "pipe"),
        ("--version into a closed pipe (argparse ignores the write error)", ["--version"], "mwr-opt", (0, 141), "closed", "pipe"),
        ("plan --help into a closed pipe (argparse ignores the write error)", ["plan", "--help"], "plan", (0, 141), "closed", "pipe"),
        ("an invalid file, stdout closed (the error on stderr)", ["check", broken], "check", REFUSED, "closed", "pipe"),
        ("an invalid file, stderr closed", ["check", broken], "check", (141,), "pipe", "closed"),
        ("a usage error, stderr closed (argparse ignores the write error)", ["plan", p, "--fast"], "plan", (2, 141), "pipe", "closed"),
        ("an infeasible check, both closed", ["check", REPO / "problems" / "runs_into_limit.toml"], "check", (141,), "closed", "closed"),
        ("check --json | head -1", ["check", p, "--json"], "check", (0, 141), "head", "pipe"),
        ("plan all | head -1", ["plan", p, "--quiet", "--strategy", "all"], "plan", (0, 141), "head", "pipe"),
        ("compare | head -1 (different)", ["compare", sol, osol], "compare", (1, 141), "head", "pipe"),
        ("sweep | head -1", ["sweep", p, "--set", f"{v3}=0.1:0.5:30", "--feasibility-only", "--executor", "serial", "--quiet", "--out", "s.csv"], "sweep", (0, 141), "head", "pipe"),
    ]  # fmt: skip


def gen_signals(rng: random.Random, ws: Workspace, count: int) -> list[Case]:
    full = REPO / "problems" / "paper_line.toml"
    long_seam = REPO / "problems" / "long_seam_y.toml"
    p = ws.inputs / "base" / "paper_line.toml"
    osol = ws.inputs / "o.json"
    v3 = "limits.velocity[3]"
    pipes = _pipe_catalogue(ws)
    interrupted = [
        ("plan (optimal, 50 mm)", ["plan", full, "--quiet"], "plan", (130, 0), 3.0),
        ("plan --strategy all (50 mm)", ["plan", full, "--quiet", "--strategy", "all"], "plan", (130, 0), 2.0),
        ("plan long_seam_y (optimal, 1.2 m)", ["plan", long_seam, "--quiet", "--out", "l.npz"], "plan", (130, 0), 4.0),
        ("plan --plot (optimal)", ["plan", full, "--quiet", "--plot", "m.png"], "plan", (130, 0), 4.0),
        ("check long_seam_y", ["check", long_seam], "check", (130, 0, 1), 1.5),
        ("sweep, 2 workers, full plans", ["sweep", p, "--set", f"{v3}=0.05:0.5:12", "--quiet", "--workers", "2", "--out", "s.csv"], "sweep", (130, 0), 8.0),
        ("sweep, serial, feasibility only", ["sweep", full, "--set", f"{v3}=0.05:0.5:300", "--feasibility-only", "--executor", "serial", "--quiet", "--out", "s.parquet"], "sweep", (130, 0), 4.0),
        ("animate 40 frames", ["animate", osol, "--out", "a.gif", "--quiet", "--frames", "40", "--dpi", "30"], "animate", (130, 0), 5.0),
        ("compare (optimal with itself)", ["compare", osol, osol], "compare", (130, 0), 1.5),
    ]  # fmt: skip
    cases: list[Case] = []
    index = 0
    for label, args, command, expect, out_mode, err_mode in pipes:
        if index >= count:
            break
        case = Case(f"signals-{index:03d}", "signals", label, _mwr(ws, *args), command, expect)
        case.stdout_mode, case.stderr_mode = out_mode, err_mode
        case.kind = "stdout | head -1" if out_mode == "head" else "closed pipe"
        cases.append(case)
        index += 1
    while index < count:
        label, args, command, expect, span = _pick(rng, interrupted)
        delay = round(rng.uniform(FIRST_SIGINT_S, span), 3)
        twice = command == "sweep" and rng.random() < 0.3
        interrupts = (delay, round(delay + rng.uniform(0.05, 0.5), 3)) if twice else (delay,)
        shown = " and ".join(f"{d:.3f} s" for d in interrupts)
        case = Case(
            f"signals-{index:03d}",
            "signals",
            f"SIGINT at {shown}: {label}",
            _mwr(ws, *args),
            command,
            expect,
        )
        case.interrupts = interrupts
        case.kind = f"SIGINT {'twice' if twice else 'once'} · {command}"
        cases.append(case)
        index += 1
    return cases


API_CALLS: list[tuple[str, str, tuple[int, ...]]] = [
    # load_problem
    ("load_problem(None)", "result = mwr_opt.load_problem(None)", REFUSED),
    ("load_problem(123)", "result = mwr_opt.load_problem(123)", REFUSED),
    ("load_problem(b'bytes')", "result = mwr_opt.load_problem(bytes(inputs / 'base' / 'paper_line.toml'))", (0, 2)),
    ("load_problem(['a'])", "result = mwr_opt.load_problem(['a'])", REFUSED),
    ("load_problem(mapping)", "result = mwr_opt.load_problem(mapping)", REFUSED),
    ("load_problem('')", "result = mwr_opt.load_problem('')", REFUSED),
    ("load_problem('\\0')", "result = mwr_opt.load_problem('a\\0b.toml')", REFUSED),
    ("load_problem('x' * 5000)", "result = mwr_opt.load_problem('x' * 5000)", REFUSED),
    ("load_problem(/dev/zero)", "result = mwr_opt.load_problem('/dev/zero')", REFUSED),
    ("load_problem(a FIFO)", "result = mwr_opt.load_problem(inputs / 'special' / 'fifo.toml')", REFUSED),
    ("load_problem(a folder)", "result = mwr_opt.load_problem(inputs)", REFUSED),
    ("load_problem(object())", "result = mwr_opt.load_problem(object())", REFUSED),
    # problem_from_mapping
    ("problem_from_mapping(None)", "result = mwr_opt.problem_from_mapping(None)", REFUSED),
    ("problem_from_mapping([])", "result = mwr_opt.problem_from_mapping([])", REFUSED),
    ("problem_from_mapping('text')", "result = mwr_opt.problem_from_mapping('text')", REFUSED),
    ("problem_from_mapping({})", "result = mwr_opt.problem_from_mapping({})", REFUSED),
    ("problem_from_mapping({1: 2})", "result = mwr_opt.problem_from_mapping({1: 2})", REFUSED),
    ("problem_from_mapping(source=5)", "result = mwr_opt.problem_from_mapping(mapping, 5)", (0, 2)),
    ("problem_from_mapping(deep dict)", "d = {}\nfor _ in range(100000): d = {'a': d}\nresult = mwr_opt.problem_from_mapping(d)", REFUSED),
    ("mapping with Decimal", "import decimal\nmapping['robot']['a1'] = decimal.Decimal('0.2')\nresult = mwr_opt.problem_from_mapping(mapping)", REFUSED),
    ("mapping with Fraction", "import fractions\nmapping['robot']['a1'] = fractions.Fraction(1, 5)\nresult = mwr_opt.problem_from_mapping(mapping)", REFUSED),
    ("mapping with complex", "mapping['robot']['a1'] = 0.2 + 0j\nresult = mwr_opt.problem_from_mapping(mapping)", REFUSED),
    ("mapping with np.float32(inf)", "mapping['robot']['a1'] = np.float32('inf')\nresult = mwr_opt.problem_from_mapping(mapping)", REFUSED),
    ("mapping with a 2-D array", "mapping['limits']['velocity'] = np.full((2, 3), 0.5)\nresult = mwr_opt.problem_from_mapping(mapping)", REFUSED),
    ("mapping with a 0-D array", "mapping['robot']['a1'] = np.array(0.2)\nresult = mwr_opt.problem_from_mapping(mapping)", (0, 2)),
    ("mapping with a 10**5000 int", "import sys\nsys.set_int_max_str_digits(0)\nmapping['robot']['a1'] = 10**5000\nresult = mwr_opt.problem_from_mapping(mapping)", REFUSED),
    ("mapping with np.bool_", "mapping['robot']['a1'] = np.bool_(True)\nresult = mwr_opt.problem_from_mapping(mapping)", REFUSED),
    ("mapping with a set", "mapping['limits']['velocity'] = {0.5}\nresult = mwr_opt.problem_from_mapping(mapping)", REFUSED),
    ("mapping with a generator", "mapping['limits']['velocity'] = (0.5 for _ in range(6))\nresult = mwr_opt.problem_from_mapping(mapping)", REFUSED),
    # with_values
    ("with_values(problem, None)", "result = mwr_opt.problem.with_values(problem, None)", REFUSED),
    ("with_values(problem, [])", "result = mwr_opt.problem.with_values(problem, [])", REFUSED),
    ("with_values(None, {})", "result = mwr_opt.problem.with_values(None, {})", REFUSED),
    ("with_values({'x': 1})", "result = problem.with_values({'x': 1})", REFUSED),
    ("with_values({123: 1})", "result = problem.with_values({123: 1})", REFUSED),
    ("with_values({None: 1})", "result = problem.with_values({None: 1})", REFUSED),
    ("with_values(a 20-digit index)", "result = problem.with_values({'limits.velocity[99999999999999999999]': 1})", REFUSED),
    ("with_values(a 5000-digit index)", "result = problem.with_values({'limits.velocity[' + '9' * 5000 + ']': 1})", REFUSED),
    ("with_values(a string number)", "result = problem.with_values({'limits.velocity[3]': '0.2'})", REFUSED),
    ("with_values(nan)", "result = problem.with_values({'limits.velocity[3]': float('nan')})", REFUSED),
    ("with_values(-0.0 weight)", "result = problem.with_values({'planner.weights.margin': -0.0})", (0, 2)),
    ("with_values(a 2-D array)", "result = problem.with_values({'limits.velocity': np.full((2, 3), 0.5)})", REFUSED),
    ("with_values(a 1-D array)", "result = problem.with_values({'limits.velocity': np.full(6, 0.4)})", OK),
    ("with_values(nlp_segments 10**100)", "result = problem.with_values({'planner.nlp_segments': 10**100})", REFUSED),
    ("with_values(nlp_segments 5.0)", "result = problem.with_values({'planner.nlp_segments': 5.0})", REFUSED),
    ("with_values(nlp_segments np.int64)", "result = problem.with_values({'planner.nlp_segments': np.int64(5)})", OK),
    ("with_values(seam.velocity zero)", "result = problem.with_values({'seam.velocity': [0, 0, 0]})", REFUSED),
    ("with_values(name with a newline)", "result = problem.with_values({'name': 'a\\nb'})", OK),
    ("with_values(a whole table)", "result = problem.with_values({'robot': 3})", REFUSED),
    ("with_values(object())", "result = problem.with_values(object())", REFUSED),
    ("dataclasses.replace(start_q=nan)", "import dataclasses\nresult = dataclasses.replace(problem, start_q=np.full(6, np.nan))", REFUSED),
    ("dataclasses.replace(geometry=None)", "import dataclasses\nresult = dataclasses.replace(problem, geometry=None)", REFUSED),
    ("dataclasses.replace(source=5)", "import dataclasses\nresult = dataclasses.replace(problem, source=5)", (0, 2)),
    # plan
    ("plan(None)", "result = mwr_opt.plan(None)", REFUSED),
    ("plan(a path)", "result = mwr_opt.plan(str(inputs / 'base' / 'paper_line.toml'))", REFUSED),
    ("plan(problem, 'fast')", "result = mwr_opt.plan(problem, 'fast')", REFUSED),
    ("plan(problem, 5)", "result = mwr_opt.plan(problem, 5)", REFUSED),
    ("plan(problem, 'Hybrid')", "result = mwr_opt.plan(problem, 'Hybrid')", REFUSED),
    ("plan(problem, progress=3)", "result = mwr_opt.plan(problem, 'hybrid', progress=3)", REFUSED),
    ("plan(problem, 'hybrid', objective='min_time')", "result = mwr_opt.plan(problem, 'hybrid', objective='min_time')", REFUSED),
    ("plan(problem, objective='fast')", "result = mwr_opt.plan(problem, objective='fast')", REFUSED),
    ("plan(problem, objective=['track'])", "result = mwr_opt.plan(problem, objective=['track'])", REFUSED),
    ("plan(problem, np.str_('hybrid'))", "result = mwr_opt.plan(problem, np.str_('hybrid'))", OK),
    ("plan(problem, strategy=None) (the problem's)", "result = mwr_opt.plan(problem, None)", OK),
    # check_problem
    ("check_problem(None)", "result = mwr_opt.check_problem(None)", REFUSED),
    ("check_problem(a path)", "result = mwr_opt.check_problem(str(inputs / 'base' / 'paper_line.toml'))", REFUSED),
    ("check_problem(mapping)", "result = mwr_opt.check_problem(mapping)", REFUSED),
    ("check_problem(problem) (valid)", "result = mwr_opt.check_problem(problem).feasible", OK),
    # sweep
    ("sweep(None, …)", "result = mwr_opt.sweep(None, {'limits.velocity[3]': [0.3]}, executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(problem, None)", "result = mwr_opt.sweep(problem, None, executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(problem, {})", "result = mwr_opt.sweep(problem, {}, executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(values [])", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': []}, executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(values [nan]) (a failed row)", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': [float('nan')]}, executor='serial', feasibility_only=True)", (0, 2)),
    ("sweep(values [None])", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': [None]}, executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(mode='bogus')", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': [0.3]}, mode='bogus', executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(random, samples=-1)", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': '0.3:0.4'}, mode='random', samples=-1, executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(random, seed=-1)", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': '0.3:0.4'}, mode='random', samples=2, seed=-1, executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(random, seed='x')", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': '0.3:0.4'}, mode='random', samples=2, seed='x', executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(random, seed=1.5)", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': '0.3:0.4'}, mode='random', samples=2, seed=1.5, executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(random, seed=[1, 2])", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': '0.3:0.4'}, mode='random', samples=2, seed=[1, 2], executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(random, samples=2.0)", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': '0.3:0.4'}, mode='random', samples=2.0, executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(workers=0)", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': [0.3]}, workers=0, feasibility_only=True)", REFUSED),
    ("sweep(workers='2')", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': [0.3]}, workers='2', feasibility_only=True)", REFUSED),
    ("sweep(executor='threads')", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': [0.3]}, executor='threads', feasibility_only=True)", REFUSED),
    ("sweep(timeout='5')", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': [0.3]}, timeout='5', executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(out=123)", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': [0.3]}, out=123, executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(out='x.txt')", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': [0.3]}, out='x.txt', executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(out in a missing folder)", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': [0.3]}, out='missing/x.csv', executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(strategy='x')", "result = mwr_opt.sweep(problem, {'limits.velocity[3]': [0.3]}, strategy='x', executor='serial')", REFUSED),
    ("sweep(parameters as a string)", "result = mwr_opt.sweep(problem, 'limits.velocity[3]=0.3', executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(a path of 5000 digits)", "result = mwr_opt.sweep(problem, ['limits.velocity[3]=' + '1' * 5000], executor='serial', feasibility_only=True)", REFUSED),
    ("sweep(valid, 2 points)", "result = len(mwr_opt.sweep(problem, ['limits.velocity[3]=0.3,0.4'], executor='serial', feasibility_only=True))", OK),
    # load_solution
    ("load_solution(None)", "result = mwr_opt.load_solution(None)", REFUSED),
    ("load_solution(123)", "result = mwr_opt.load_solution(123)", REFUSED),
    ("load_solution('x.txt')", "result = mwr_opt.load_solution('x.txt')", REFUSED),
    ("load_solution('/dev/zero')", "result = mwr_opt.load_solution('/dev/zero')", REFUSED),
    ("load_solution(a FIFO .json)", "result = mwr_opt.load_solution(inputs / 'special' / 'fifo.json')", REFUSED),
    ("load_solution(a folder .npz)", "result = mwr_opt.load_solution(inputs / 'special' / 'folder.npz')", REFUSED),
    ("load_solution(b'bytes')", "result = mwr_opt.load_solution(bytes(inputs / 'h.json'))", (0, 2)),
    # Solution.save
    ("solution.save(None)", "result = solution.save(None)", REFUSED),
    ("solution.save(123)", "result = solution.save(123)", REFUSED),
    ("solution.save('x.txt')", "result = solution.save('x.txt')", REFUSED),
    ("solution.save(a missing folder)", "result = solution.save('missing/x.json')", REFUSED),
    ("solution.save('/proc/x.json')", "result = solution.save('/proc/x.json')", REFUSED),
    ("solution.save(a folder named .json)", "result = solution.save(inputs / 'special' / 'folder.json')", REFUSED),
    ("save a loaded solution whose metadata holds NaN", "import json\nd = json.loads((inputs / 'h.json').read_text())\nd['metadata']['x'] = float('nan')\nPath('nan.json').write_text(json.dumps(d))\ns = mwr_opt.load_solution('nan.json')\nresult = s.save('again.json')", (0, 2)),
    ("save a loaded solution whose metadata holds a set-like list", "import json\nd = json.loads((inputs / 'h.json').read_text())\nd['metadata']['x'] = [1, [2, {'y': None}]]\nPath('m.json').write_text(json.dumps(d))\nresult = mwr_opt.load_solution('m.json').save('again.npz')", OK),
    ("solution.save(servo='no')", "result = osol.save('x.json', servo='no')", (0, 2)),
    # Solution.interpolate
    ("interpolate(None)", "result = solution.interpolate(None)", REFUSED),
    ("interpolate([])", "result = solution.interpolate([])", (0, 2)),
    ("interpolate([[1, 2]])", "result = solution.interpolate([[1.0, 2.0]])", REFUSED),
    ("interpolate('a')", "result = solution.interpolate('a')", REFUSED),
    ("interpolate([nan])", "result = solution.interpolate([float('nan')])", REFUSED),
    ("interpolate([-1])", "result = solution.interpolate([-1.0])", REFUSED),
    ("interpolate([1e308])", "result = solution.interpolate([1e308])", REFUSED),
    ("interpolate(object array)", "result = solution.interpolate(np.array([0.5], dtype=object))", (0, 2)),
    ("interpolate([True])", "result = solution.interpolate([True])", (0, 2)),
    ("interpolate({})", "result = solution.interpolate({})", REFUSED),
    ("interpolate(5.0)", "result = solution.interpolate(5.0)", (0, 2)),
    ("interpolate(complex)", "result = solution.interpolate([1j])", REFUSED),
    ("osol.interpolate(10**6 times)", "result = osol.interpolate(np.linspace(0, 1, 10**6))[0].shape", OK),
    # compare_solutions
    ("compare_solutions(None, solution)", "result = mwr_opt.compare_solutions(None, solution)", REFUSED),
    ("compare_solutions(solution, 123)", "result = mwr_opt.compare_solutions(solution, 123)", REFUSED),
    ("compare_solutions(solution, 'x.txt')", "result = mwr_opt.compare_solutions(solution, 'x.txt')", REFUSED),
    ("compare_solutions(atol_q=-1)", "result = mwr_opt.compare_solutions(solution, solution, atol_q=-1)", REFUSED),
    ("compare_solutions(atol_q=nan)", "result = mwr_opt.compare_solutions(solution, solution, atol_q=float('nan'))", REFUSED),
    ("compare_solutions(atol_q='1')", "result = mwr_opt.compare_solutions(solution, solution, atol_q='1')", REFUSED),
    ("compare_solutions(rtol_stats=None)", "result = mwr_opt.compare_solutions(solution, solution, rtol_stats=None)", REFUSED),
    ("compare_solutions(a mapping)", "result = mwr_opt.compare_solutions(solution, {'t': [0]})", REFUSED),
    ("assert_solution_close(atol_time=-1)", "result = mwr_opt.assert_solution_close(solution, osol, atol_time=-1)", REFUSED),
    ("compare_solutions(solution, osol) (valid)", "result = len(mwr_opt.compare_solutions(solution, osol))", OK),
    # urdf
    ("urdf_text(None, limits)", "result = mwr_opt.urdf.urdf_text(None, problem.limits)", REFUSED),
    ("urdf_text(geometry, None)", "result = mwr_opt.urdf.urdf_text(problem.geometry, None)", REFUSED),
    ("urdf_text(name='')", "result = mwr_opt.urdf.urdf_text(problem.geometry, problem.limits, name='')", REFUSED),
    ("urdf_text(name='a\\nb')", "result = mwr_opt.urdf.urdf_text(problem.geometry, problem.limits, name='a\\nb')", REFUSED),
    ("urdf_text(name=5)", "result = mwr_opt.urdf.urdf_text(problem.geometry, problem.limits, name=5)", REFUSED),
    ("urdf_text(name='<&\">')", "result = len(mwr_opt.urdf.urdf_text(problem.geometry, problem.limits, name='<&\">'))", OK),
    ("urdf_text(Geometry(a1=nan))", "from mwr_opt.problem import Geometry\nresult = mwr_opt.urdf.urdf_text(Geometry(float('nan'), 0.4, 0.35, 0.2), problem.limits)", REFUSED),
    ("urdf_text(Geometry(a1=-1))", "from mwr_opt.problem import Geometry\nresult = mwr_opt.urdf.urdf_text(Geometry(-1.0, 0.4, 0.35, 0.2), problem.limits)", REFUSED),
    ("urdf_text(Geometry(base_offset=[0,0,0]))", "from mwr_opt.problem import Geometry\nresult = mwr_opt.urdf.urdf_text(Geometry(0.2, 0.4, 0.35, 0.2, [0, 0, 0]), problem.limits)", REFUSED),
    ("urdf_text(Limits of shape (3,))", "from mwr_opt.problem import Limits\nz = np.zeros(3)\nresult = mwr_opt.urdf.urdf_text(problem.geometry, Limits(z - 1, z + 1, z + 1, z + 1, z - 1, z + 1))", REFUSED),
    ("urdf_text(Limits with NaN)", "from mwr_opt.problem import Limits\nz = np.full(6, np.nan)\nresult = mwr_opt.urdf.urdf_text(problem.geometry, Limits(z, z, z, z, z, z))", REFUSED),
    ("urdf_text(Limits of lists)", "from mwr_opt.problem import Limits\nresult = mwr_opt.urdf.urdf_text(problem.geometry, Limits([-1] * 6, [1] * 6, [1] * 6, [1] * 6, [-1] * 6, [1] * 6))", (0, 2)),
    ("urdf_text(Limits of text)", "from mwr_opt.problem import Limits\nz = ['a'] * 6\nresult = mwr_opt.urdf.urdf_text(problem.geometry, Limits(z, z, z, z, z, z))", REFUSED),
    ("joint_limits_yaml(Limits of shape (3,))", "from mwr_opt.problem import Limits\nz = np.zeros(3)\nresult = mwr_opt.urdf.joint_limits_yaml(Limits(z - 1, z + 1, z + 1, z + 1, z - 1, z + 1))", REFUSED),
    ("write_urdf(None, path)", "result = mwr_opt.urdf.write_urdf(None, 'r.urdf')", REFUSED),
    ("write_urdf(problem, None)", "result = mwr_opt.urdf.write_urdf(problem, None)", REFUSED),
    ("write_urdf(problem, 123)", "result = mwr_opt.urdf.write_urdf(problem, 123)", REFUSED),
    ("write_urdf(problem, 'x.xml')", "result = mwr_opt.urdf.write_urdf(problem, 'x.xml')", REFUSED),
    ("write_urdf(a missing folder)", "result = mwr_opt.urdf.write_urdf(problem, 'missing/x.urdf')", REFUSED),
    ("write_urdf('/proc/r.urdf')", "result = mwr_opt.urdf.write_urdf(problem, '/proc/r.urdf')", REFUSED),
    ("write_urdf(a folder named .urdf)", "result = mwr_opt.urdf.write_urdf(problem, inputs / 'special' / 'folder.urdf')", REFUSED),
    ("write_urdf(limits_yaml='yes')", "result = mwr_opt.urdf.write_urdf(problem, 'r.urdf', limits_yaml='yes')", (0, 2)),
    # animate
    ("animate_solution(path=None)", "import mwr_opt.animate\nresult = mwr_opt.animate.animate_solution(solution, problem, None, frames=2, dpi=10)", REFUSED),
    ("animate_solution(path=123)", "import mwr_opt.animate\nresult = mwr_opt.animate.animate_solution(solution, problem, 123, frames=2, dpi=10)", REFUSED),
    ("animate_solution(None, problem)", "import mwr_opt.animate\nresult = mwr_opt.animate.animate_solution(None, problem, 'a.gif', frames=2, dpi=10)", REFUSED),
    ("animate_solution(solution, None)", "import mwr_opt.animate\nresult = mwr_opt.animate.animate_solution(solution, None, 'a.gif', frames=2, dpi=10)", REFUSED),
    ("animate_solution(frames=10**9)", "import mwr_opt.animate\nresult = mwr_opt.animate.animate_solution(solution, problem, 'a.gif', frames=10**9, dpi=10)", REFUSED),
    ("robot_figure(sample=10**6)", "import mwr_opt.animate\nresult = mwr_opt.animate.robot_figure(solution, problem, 10**6)", REFUSED),
    ("robot_figure(sample='0')", "import mwr_opt.animate\nresult = mwr_opt.animate.robot_figure(solution, problem, '0')", REFUSED),
]  # fmt: skip


def gen_api(rng: random.Random, ws: Workspace, count: int) -> list[Case]:
    calls = list(API_CALLS)
    rng.shuffle(calls)
    cases = []
    values = ["None", "float('nan')", "float('inf')", "-1", "0", "''", "[]", "{}", "object()",
              "b'x'", "1e308", "True", "np.zeros((2, 2))", "'x' * 10**6", "10**400"]  # fmt: skip
    functions = [
        ("load_problem", "mwr_opt.load_problem({})"),
        ("load_solution", "mwr_opt.load_solution({})"),
        ("plan strategy", "mwr_opt.plan(problem, {})"),
        ("plan objective", "mwr_opt.plan(problem, 'optimal', objective={})"),
        ("with_values path", "problem.with_values({{{}: 0.2}})"),
        ("with_values value", "problem.with_values({{'limits.velocity[3]': {}}})"),
        ("interpolate", "solution.interpolate({})"),
        ("save", "solution.save({})"),
        ("compare atol_position", "mwr_opt.compare_solutions(solution, solution, atol_position={})"),
        ("urdf name", "mwr_opt.urdf.urdf_text(problem.geometry, problem.limits, name={})"),
        ("write_urdf path", "mwr_opt.urdf.write_urdf(problem, {})"),
        ("check_problem", "mwr_opt.check_problem({})"),
        ("sweep seed", "mwr_opt.sweep(problem, {{'limits.velocity[3]': '0.3:0.4'}}, mode='random', samples=1, seed={}, executor='serial', feasibility_only=True)"),
    ]  # fmt: skip
    for index in range(count):
        case_id = f"api-{index:03d}"
        if index < len(calls):
            label, code, expect = calls[index]
        else:
            name, template = _pick(rng, functions)
            value = _pick(rng, values)
            code = "result = " + template.format(value)
            label = f"{name} = {value}"
            expect = (0, 2) if (name, value) in ACCEPTABLE_API else REFUSED
        argv: list[str | bytes] = [sys.executable, str(Path(__file__).resolve()), "--api-call",
                                   str(ws.inputs), code]  # fmt: skip
        case = Case(case_id, "api", label, argv, "api", expect)
        case.kind = _api_kind(label if index < len(calls) else name)
        cases.append(case)
    return cases


def _api_kind(label: str) -> str:
    """The function an API case calls, from its label."""
    groups = (
        (("mapping with", "problem_from_mapping"), "problem_from_mapping"),
        (("with_values", "dataclasses.replace"), "with_values / Problem"),
        (("load_problem",), "load_problem"),
        (("check_problem",), "check_problem"),
        (("plan",), "plan"),
        (("sweep",), "sweep"),
        (("load_solution",), "load_solution"),
        (("save",), "Solution.save"),
        (("interpolate",), "Solution.interpolate"),
        (("compare", "assert_solution_close"), "compare_solutions"),
        (("urdf", "joint_limits_yaml"), "urdf_text / write_urdf"),
        (("animate", "robot_figure"), "animate_solution / robot_figure"),
    )
    return next((kind for words, kind in groups if any(w in label for w in words)), "other")


ACCEPTABLE_API = {
    ("plan objective", "None"),
    ("with_values value", "1e308"),  # out of range: refused; accepted would also be fine
    ("interpolate", "[]"),
    ("urdf name", "'x' * 10**6"),
    ("sweep seed", "None"),
    ("sweep seed", "0"),
    ("sweep seed", "10**400"),
    ("sweep seed", "True"),
    ("plan strategy", "None"),
    ("interpolate", "True"),
}
"""Random API calls a valid result may answer (the argument is a valid one)."""

GENERATORS: dict[str, Callable[[random.Random, Workspace, int], list[Case]]] = {
    "problem-files": gen_problem_files,
    "set-values": gen_set_values,
    "special-files": gen_special_files,
    "solution-files": gen_solution_files,
    "options": gen_options,
    "signals": gen_signals,
    "api": gen_api,
}


RANDOM_CLASSES = ("problem-files", "set-values", "solution-files", "signals")
"""Classes whose cases are random draws; the others run a catalogue first."""


def catalogue_sizes(ws: Workspace) -> dict[str, int]:
    return {
        "special-files": len(_special_catalogue(ws)),
        "options": len(_options_catalogue(ws)),
        "api": len(API_CALLS),
        "signals": len(_pipe_catalogue(ws)) + 10,  # and at least 10 interrupts
    }


def allocate(total: int, minimums: dict[str, int]) -> dict[str, int]:
    """Cases per class: shares by WEIGHTS; when the total allows, every catalogue in full."""
    counts = {cls: max(1, int(total * WEIGHTS[cls])) for cls in CLASSES}
    if total >= sum(minimums.values()) + 200:  # room for 200 random cases or more
        for cls, least in minimums.items():
            counts[cls] = max(counts[cls], least)
        while sum(counts.values()) > total:
            donor = max(
                (
                    cls
                    for cls in RANDOM_CLASSES
                    if cls not in minimums or counts[cls] > minimums[cls]
                ),
                key=lambda cls: counts[cls] / WEIGHTS[cls],
            )
            counts[donor] -= 1
    rest = total - sum(counts.values())
    for cls in sorted(CLASSES, key=lambda c: -WEIGHTS[c]):
        if rest <= 0:
            break
        counts[cls] += 1
        rest -= 1
    return counts


def generate(ws: Workspace, total: int, seed: int) -> list[Case]:
    cases = []
    for cls, count in allocate(total, catalogue_sizes(ws)).items():
        rng = random.Random(f"{seed}:{cls}")
        for case in GENERATORS[cls](rng, ws, count):
            case.cwd = str(ws.case_dir(case.id))
            cases.append(case)
    return cases


# =========================================================================== running


def _limit_memory() -> None:
    """In the child, before exec: the address-space cap."""
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


def run_case(case: Case) -> Result:
    env = {**os.environ, **case.env}
    closed: list[int] = []
    stdout: Any = subprocess.PIPE
    stderr: Any = subprocess.PIPE
    if case.stdout_mode == "closed":
        read_end, write_end = os.pipe()
        os.close(read_end)
        stdout = write_end
        closed.append(write_end)
    if case.stderr_mode == "closed":
        read_end, write_end = os.pipe()
        os.close(read_end)
        stderr = write_end
        closed.append(write_end)
    started = time.monotonic()
    process = subprocess.Popen(
        case.argv,
        cwd=case.cwd,
        env=env,
        stdin=subprocess.PIPE if case.stdin_mode == "pipe" else subprocess.DEVNULL,
        stdout=stdout,
        stderr=stderr,
        preexec_fn=_limit_memory,
        start_new_session=True,  # a process group of its own: SIGINT as a terminal sends it
    )
    for descriptor in closed:
        os.close(descriptor)
    buffers: dict[Any, bytearray] = {}
    selector = selectors.DefaultSelector()
    for stream in (process.stdout, process.stderr):
        if stream is not None:
            os.set_blocking(stream.fileno(), False)
            selector.register(stream, selectors.EVENT_READ)
            buffers[stream] = bytearray()
    pending = sorted(case.interrupts)
    timed_out = False
    exited_at: float | None = None
    note = ""
    while True:
        now = time.monotonic() - started
        if exited_at is None:
            while pending and now >= pending[0]:
                pending.pop(0)
                os.killpg(process.pid, signal.SIGINT)  # its group is reserved until reaped
            if now > case.timeout and not timed_out:
                timed_out = True
                os.killpg(process.pid, signal.SIGKILL)
        for key, _ in selector.select(timeout=0.02):
            stream = key.fileobj
            try:
                chunk = os.read(stream.fileno(), 65536)  # type: ignore[union-attr]
            except BlockingIOError:
                continue
            if not chunk:
                selector.unregister(stream)
                continue
            buffer = buffers[stream]
            if len(buffer) < CAPTURE_BYTES:
                buffer.extend(chunk[: CAPTURE_BYTES - len(buffer)])
            if case.stdout_mode == "head" and stream is process.stdout and b"\n" in buffer:
                selector.unregister(stream)
                stream.close()  # type: ignore[union-attr]
        if exited_at is None:
            # WNOWAIT: the exited child stays a zombie, so its process group id stays ours
            flags = os.WEXITED | os.WNOHANG | os.WNOWAIT
            if os.waitid(os.P_PID, process.pid, flags) is not None:
                exited_at = now
        if exited_at is not None and (not selector.get_map() or now - exited_at > 5.0):
            break
    if selector.get_map():
        note = "a process of its group kept its output open 5 s after it exited"
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(process.pid, signal.SIGKILL)  # leftovers of the group, if any
    _, status, rusage = os.wait4(process.pid, 0)
    process.returncode = os.waitstatus_to_exitcode(status)
    selector.close()
    for stream in (process.stdin, process.stdout, process.stderr):
        if stream is not None:
            with contextlib.suppress(OSError):
                stream.close()
    wall = time.monotonic() - started
    return Result(
        returncode=process.returncode,
        stdout=bytes(buffers.get(process.stdout, b"")).decode("utf-8", "replace"),
        stderr=bytes(buffers.get(process.stderr, b"")).decode("utf-8", "replace"),
        wall_s=wall,
        peak_rss_mb=rusage.ru_maxrss / 1024,
        timed_out=timed_out,
        note=note,
    )


# =========================================================================== judging

_USAGE_CONTINUATION = re.compile(r"^\s+\S")


def judge(case: Case, result: Result) -> tuple[list[str], str]:
    """The reasons the case fails (none: it passes) and the error style seen."""
    reasons: list[str] = []
    style = ""
    code = result.returncode
    if result.timed_out:
        return [f"no exit within the timeout of {case.timeout:g} s (killed)"], "hang"
    if result.note:
        reasons.append(result.note)
    stderr = result.stderr
    if code is not None and code < 0:
        signum = -code
        prefix = "mwr-opt" if case.command == "mwr-opt" else f"mwr-opt {case.command}"
        said = stderr.strip().split("\n")
        quiet = not stderr.strip() or (
            len(said) == 1 and said[0].startswith(f"{prefix}: interrupted")
        )
        if signum == signal.SIGINT and case.interrupts and quiet:
            # no Python handler to raise KeyboardInterrupt: the interpreter's start-up, or its
            # shutdown after main() returned (it restores the default handler; a second
            # Ctrl-C after the first one's message); a shell shows 130
            code = 130
            style = "killed by SIGINT outside Python's handler (start-up or shutdown)"
        else:
            name = (
                signal.Signals(signum).name
                if signum in signal.Signals._value2member_map_
                else signum
            )
            return [f"killed by signal {name} (the memory cap, a crash)"], "signal"
    if "Traceback" in stderr:
        reasons.append("a traceback on stderr")
    if "MemoryError" in stderr:
        reasons.append("MemoryError (the memory cap)")
    if "Exception ignored" in stderr:
        reasons.append("'Exception ignored' on stderr")
    if code not in DOCUMENTED_EXITS:
        reasons.append(f"exit code {code} is not a documented one {DOCUMENTED_EXITS}")
    elif code not in case.expect:
        if code == 0 and 0 not in case.expect:
            reasons.append(f"exit 0, but the case must be refused (expected {case.expect})")
        else:
            reasons.append(f"exit code {code}, expected one of {case.expect}")
    lines = stderr.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    if case.stderr_mode == "closed":
        return reasons, style or "stderr closed"
    if case.cls == "api":
        if code == 2:
            if len(lines) != 1:
                reasons.append(f"the error is {len(lines)} lines, not one")
            elif not re.match(r"^[A-Za-z_][\w.]*: ", lines[0]):
                reasons.append("the error line does not start with its class name")
            style = lines[0].split(":", 1)[0] if lines else ""
        elif code == 0 and lines:
            reasons.append(f"stderr not empty on success: {lines[-1][:120]!r}")
        return reasons, style or ("ok" if code == 0 else "")
    prefix = "mwr-opt" if case.command == "mwr-opt" else f"mwr-opt {case.command}"
    if code == 2:
        if len(lines) == 1 and lines[0].startswith(f"{prefix}: error: "):
            style = style or "one line"
        elif (
            len(lines) >= 2
            and lines[0].startswith("usage: ")
            and all(_USAGE_CONTINUATION.match(line) for line in lines[1:-1])
            and re.match(r"^mwr-opt( \w+)?: error: ", lines[-1])
        ):
            style = style or "argparse usage + one line"
        else:
            reasons.append(
                f"the error is not one line '{prefix}: error: …' (nor argparse's usage + one "
                f"line): {len(lines)} stderr line(s)"
            )
        error_lines = lines[-1:]
    elif code == 1:
        bad = [line for line in lines if not line.startswith(f"{prefix}: ")]
        if bad or len(lines) > 3:
            reasons.append(f"stderr of an exit 1 is not lines '{prefix}: …': {len(lines)} line(s)")
        error_lines = lines
        style = style or ("one line" if lines else "stdout only")
    elif code == 130:
        if not (len(lines) == 1 and lines[0].startswith(f"{prefix}: interrupted")):
            if not (style and not lines):  # killed by SIGINT outright: nothing printed
                reasons.append(f"an interrupt is not one line '{prefix}: interrupted…'")
        style = style or "one line"
        error_lines = lines
    elif code == 141:
        if lines:
            reasons.append(f"a closed pipe is not quiet: {len(lines)} stderr line(s)")
        style = "quiet"
        error_lines = []
    else:
        extra = [line for line in lines if not line.startswith("saved ")]
        if extra:
            reasons.append(f"unexpected stderr on success: {extra[0][:120]!r}")
        style = style or "ok"
        error_lines = []
    # an error may quote the argument it refuses (argparse does), not echo a file's content
    longest = LONGEST_ERROR_LINE + max((len(a) for a in case.argv[1:]), default=0)
    for line in error_lines:
        if "\r" in line:
            reasons.append("a carriage return inside an error line")
        if len(line) > longest:
            reasons.append(f"an error line of {len(line)} characters")
    for path in case.absent:
        if os.path.exists(path):
            reasons.append(f"{path} exists: a pickle was unpickled")
    return reasons, style


# =========================================================================== reporting


def shown_command(case: Case) -> str:
    words = [os.fsdecode(a) if isinstance(a, bytes) else a for a in case.argv]
    words = [w if len(w) <= 300 else w[:200] + f"…({len(w)} chars)" for w in words]
    env = " ".join(f"{k}={shlex.quote(v)}" for k, v in case.env.items())
    text = " ".join(shlex.quote(w) for w in words)
    redirect = {"closed": " | true", "head": " | head -1"}.get(case.stdout_mode, "")
    if case.stderr_mode == "closed":
        redirect = " 2>&1" + (redirect or " | true")
    signals = (
        f"  # SIGINT to its process group after {', '.join(f'{d:g} s' for d in case.interrupts)}"
        if case.interrupts
        else ""
    )
    return f"cd {shlex.quote(case.cwd)} && {env + ' ' if env else ''}{text}{redirect}{signals}"


def table(outcomes: Sequence[Outcome]) -> str:
    rows = []
    for cls in CLASSES:
        mine = [o for o in outcomes if o.case.cls == cls]
        if not mine:
            continue
        ran = [o for o in mine if not o.case.skip]
        passed = sum(o.passed for o in ran)
        wall = sum(o.result.wall_s for o in ran if o.result)
        rss = max((o.result.peak_rss_mb for o in ran if o.result), default=0.0)
        rows.append((cls, len(mine), len(ran) - passed, passed, len(mine) - len(ran), wall, rss))
    total = (
        "total",
        sum(r[1] for r in rows),
        sum(r[2] for r in rows),
        sum(r[3] for r in rows),
        sum(r[4] for r in rows),
        sum(r[5] for r in rows),
        max((r[6] for r in rows), default=0.0),
    )
    lines = [
        f"{'class':<16}{'cases':>7}{'failed':>8}{'passed':>8}{'skipped':>9}{'wall sum [s]':>14}"
        f"{'max RSS [MB]':>14}"
    ]
    for row in [*rows, total]:
        lines.append(
            f"{row[0]:<16}{row[1]:>7}{row[2]:>8}{row[3]:>8}{row[4]:>9}{row[5]:>14.1f}{row[6]:>14.0f}"
        )
    return "\n".join(lines)


def kind_counts(outcomes: Sequence[Outcome], cls: str) -> dict[str, int]:
    """How many cases of ``cls`` had each kind of input (a case may have several)."""
    counts: dict[str, int] = {}
    for outcome in outcomes:
        if outcome.case.cls == cls:
            for kind in outcome.case.kind.split(" · "):
                counts[kind] = counts.get(kind, 0) + 1
    return dict(sorted(counts.items(), key=lambda item: (-item[1], item[0])))


def markdown_table(outcomes: Sequence[Outcome]) -> str:
    text = table(outcomes).splitlines()
    head = "| class | cases | failed | passed | skipped | wall sum [s] | max RSS [MB] |"
    rule = "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"
    body = ["| " + " | ".join(line.split()) + " |" for line in text[1:]]
    return "\n".join([head, rule, *body])


def report_json(outcomes: Sequence[Outcome], meta: dict[str, Any]) -> dict[str, Any]:
    def tail(text: str, limit: int = 4000) -> str:
        return text if len(text) <= limit else "…" + text[-limit:]

    return {
        **meta,
        "classes": {
            cls: {
                "cases": sum(o.case.cls == cls for o in outcomes),
                "passed": sum(o.case.cls == cls and o.passed for o in outcomes),
                "failed": sum(o.case.cls == cls and bool(o.reasons) for o in outcomes),
                "skipped": sum(o.case.cls == cls and bool(o.case.skip) for o in outcomes),
                "kinds": kind_counts(outcomes, cls),
            }
            for cls in CLASSES
        },
        "cases": [
            {
                "id": o.case.id,
                "class": o.case.cls,
                "what": o.case.what,
                "kind": o.case.kind,
                "command": shown_command(o.case),
                "expect": list(o.case.expect),
                "skipped": o.case.skip,
                "passed": o.passed,
                "reasons": o.reasons,
                "error_style": o.error_style,
                "exit_code": o.result.returncode if o.result else None,
                "wall_s": round(o.result.wall_s, 3) if o.result else None,
                "peak_rss_mb": round(o.result.peak_rss_mb, 1) if o.result else None,
                "stdout": tail(o.result.stdout, 1000) if o.result else "",
                "stderr": tail(o.result.stderr) if o.result else "",
            }
            for o in outcomes
        ],
    }


# =========================================================================== the API driver


def api_call(inputs: str, code: str) -> int:
    """Run ``code`` (it sets ``result``) with a small problem and solutions loaded.

    A named mwr-opt error is one line ``ClassName: message`` on stderr, exit 2;
    any other exception escapes (a traceback, exit 1).
    """
    import numpy as np

    import mwr_opt
    import mwr_opt.check
    import mwr_opt.problem
    import mwr_opt.testing
    import mwr_opt.urdf
    from mwr_opt.errors import MwrError

    folder = Path(inputs)
    namespace: dict[str, Any] = {
        "mwr_opt": mwr_opt,
        "np": np,
        "Path": Path,
        "math": math,
        "inputs": folder,
        "problem": mwr_opt.load_problem(folder / "base" / "paper_line.toml"),
        "mapping": tomllib.loads((folder / "base" / "paper_line.toml").read_text("utf-8")),
        "solution": mwr_opt.load_solution(folder / "h.json"),
        "osol": mwr_opt.load_solution(folder / "o.json"),
    }
    try:
        exec(compile(code, "<case>", "exec"), namespace)
    except MwrError as error:
        print(f"{type(error).__name__}: {error}", file=sys.stderr)
        return 2
    print("ok:", repr(namespace.get("result"))[:300])
    return 0


# =========================================================================== main


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=1000, help="number of cases (default 1000)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the generated inputs")
    parser.add_argument("--jobs", type=int, default=2, help="cases run at once (default 2)")
    parser.add_argument("--out", metavar="REPORT.json", help="write the JSON report here")
    parser.add_argument("--only", metavar="CLASS", action="append", choices=CLASSES,
                        help="run only these classes (repeatable); the cases stay those of "
                        "the full run")  # fmt: skip
    parser.add_argument("--case", metavar="ID", action="append", help="run only these case ids")
    parser.add_argument("--workdir", metavar="DIR", help="keep the inputs here (default: a "
                        "temporary folder, kept when a case fails)")  # fmt: skip
    parser.add_argument("--timeout", type=float, default=TIMEOUT_S, help="seconds per case")
    parser.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    parser.add_argument("--kinds", action="store_true", help="print the kinds of input per class")
    parser.add_argument("--api-call", nargs=2, metavar=("INPUTS", "CODE"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.api_call:
        return api_call(*args.api_call)

    started = time.time()
    root = Path(args.workdir) if args.workdir else Path(tempfile.mkdtemp(prefix="mwr-adversarial-"))
    if root.exists() and any(root.iterdir()):
        _clear(root)
    ws = Workspace(root.resolve(), mwr_command())
    print(f"adversarial: building inputs in {ws.root}", flush=True)
    build_workspace(ws)
    cases = generate(ws, args.cases, args.seed)
    for case in cases:
        case.timeout = args.timeout if not case.interrupts else min(args.timeout, 60.0)
    selected = [
        c
        for c in cases
        if (not args.only or c.cls in args.only) and (not args.case or c.id in args.case)
    ]
    print(
        f"adversarial: {len(selected)} cases (seed {args.seed}), {args.jobs} at a time, "
        f"timeout {args.timeout:g} s, memory cap {MEMORY_CAP / 2**30:g} GiB"
        + (f"; {ROOT_NOTE}" if IS_ROOT else ""),
        flush=True,
    )
    outcomes: list[Outcome] = []
    lock = threading.Lock()

    def one(case: Case) -> Outcome:
        if case.skip:
            outcome = Outcome(case, None, [], "skipped")
        else:
            result = run_case(case)
            reasons, style = judge(case, result)
            outcome = Outcome(case, result, reasons, style)
        with lock:
            outcomes.append(outcome)
            mark = "s" if case.skip else ("." if outcome.passed else "F")
            print(mark, end="" if len(outcomes) % 80 else "\n", flush=True)
        return outcome

    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        list(pool.map(one, selected))
    print()
    order = {case.id: i for i, case in enumerate(cases)}
    outcomes.sort(key=lambda o: order[o.case.id])
    wall = time.time() - started
    print(markdown_table(outcomes) if args.markdown else table(outcomes))
    failed = [o for o in outcomes if o.reasons]
    skipped = [o for o in outcomes if o.case.skip]
    if args.kinds:
        print("\ninputs:")
        for cls in CLASSES:
            counts = kind_counts(outcomes, cls)
            if counts:
                print(f"  {cls}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    if skipped:
        print(f"\nskipped {len(skipped)}: {skipped[0].case.skip}")
    styles: dict[str, int] = {}
    for o in outcomes:
        if o.result and o.result.returncode == 2 and o.case.cls != "api":
            styles[o.error_style] = styles.get(o.error_style, 0) + 1
    if styles:
        print("exit-2 stderr: " + ", ".join(f"{k or '?'} × {v}" for k, v in sorted(styles.items())))
    for o in failed:
        assert o.result is not None
        print(f"\nFAILED {o.case.id} ({o.case.cls}): {o.case.what}")
        print(f"  command: {shown_command(o.case)}")
        print(f"  exit {o.result.returncode}, {o.result.wall_s:.2f} s, "
              f"{o.result.peak_rss_mb:.0f} MB: {'; '.join(o.reasons)}")  # fmt: skip
        for line in o.result.stderr.rstrip("\n").split("\n")[-4:]:
            print(f"  | {line[:300]}")
    print(f"\nadversarial: {len(outcomes) - len(failed) - len(skipped)} passed, {len(failed)} "
          f"failed, {len(skipped)} skipped in {wall:.0f} s")  # fmt: skip
    meta = {
        "command": "python tests/adversarial.py "
        + " ".join(map(shlex.quote, argv or sys.argv[1:])),
        "seed": args.seed,
        "cases": len(selected),
        "jobs": args.jobs,
        "timeout_s": args.timeout,
        "memory_cap_bytes": MEMORY_CAP,
        "root": IS_ROOT,
        "python": sys.version.split()[0],
        "mwr_opt": " ".join(ws.mwr),
        "wall_s": round(wall, 1),
        "workdir": str(ws.root),
    }
    if args.out:
        Path(args.out).write_text(json.dumps(report_json(outcomes, meta), indent=1) + "\n")
        print(f"adversarial: report written to {args.out}")
    if not args.workdir:
        if failed:
            print(f"adversarial: inputs kept in {ws.root} (the commands above use them)")
        else:
            _clear(ws.root)
            with contextlib.suppress(OSError):
                ws.root.rmdir()
    return 1 if failed else 0


def _clear(root: Path) -> None:
    """Remove the work folder's content (locked folders unlocked first)."""
    for path in root.rglob("*") if root.exists() else []:
        with contextlib.suppress(OSError):
            if path.is_dir() and not path.is_symlink():
                path.chmod(0o755)
    for child in root.iterdir():
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                child.unlink()


if __name__ == "__main__":
    sys.exit(main())
