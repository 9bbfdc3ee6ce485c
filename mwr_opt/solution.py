"""Planned motions: the Solution dataclass, its metrics, and JSON / NPZ files.

A Solution holds the samples of a plan (time stamps, q, q̇, q̈ as (N, 6) arrays
in the order (y, θ1..θ5), SI units), what the TCP does at each sample
(computed from q with the contract FK), the ideal seam, tracking errors, the
IK corrections, a status saying whether the whole seam was planned, and stats.

Files are plain JSON (``.json``) or NumPy archives read with
``allow_pickle=False`` (``.npz``); :func:`load_solution` validates shapes,
finiteness and consistency and raises :class:`SolutionError`.

The metadata written by the planners holds ``package_version``, ``source``
(the problem file), ``problem_hash`` (:func:`mwr_opt.fingerprint.problem_hash`:
SHA-256 of the problem's content without its source), ``strategy`` (the one
that built the samples) and ``solver_settings`` (the problem's planner
settings as a dict). ``Solution.save(path, servo=False)`` writes the servo
arrays empty and records ``servo_omitted``, ``servo_samples``,
``servo_duration_s``, ``servo_q_end`` and ``servo_qd_max_abs`` instead.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import os
import tempfile
import tokenize
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from mwr_opt.errors import MwrError
from mwr_opt.fingerprint import planner_settings, problem_hash
from mwr_opt.problem import Geometry, Problem
from mwr_opt.robot import contract_points, contract_tool_rotation, fixed_xyz_angles

__all__ = [
    "FORMAT_VERSION",
    "Correction",
    "PlanStatus",
    "Solution",
    "SolutionError",
    "SolutionStats",
    "load_solution",
    "orientation_errors",
]

FORMAT_VERSION = 1
"""Version of the solution file layout; bumped when a field changes meaning."""

PHASES = ("approach", "seam", "retract")
"""Names of the values of :attr:`Solution.phase`."""


class SolutionError(MwrError, ValueError):
    """A solution file is unreadable, truncated or inconsistent."""


class PlanStatus(enum.Enum):
    """How far a plan got: the whole seam, or where and why it stopped."""

    COMPLETE = "complete"
    SINGULARITY = "singularity"
    POSITION_LIMIT = "position_limit"
    VELOCITY_LIMIT = "velocity_limit"
    UNREACHABLE = "unreachable"
    IK_FAILED = "ik_failed"


@dataclass(frozen=True)
class Correction:
    """One IK correction of the hybrid strategy.

    sample: index of the corrected sample; time [s]; error_before [m]: the TCP's
    distance to the ideal seam point after the screw step; jump [m]: how far
    the correction moved the TCP; q_jump: (6,) change of q [m, rad].
    """

    sample: int
    time: float
    error_before: float
    jump: float
    q_jump: tuple[float, ...]


@dataclass(frozen=True)
class SolutionStats:
    """Summary numbers of a plan (SI units); errors are over the seam samples."""

    compute_time_s: float
    phase_times_s: dict[str, float]
    ik_calls: int
    max_position_error_m: float
    rms_position_error_m: float
    max_orientation_error_rad: float
    max_correction_jump_m: float
    position_margin: tuple[float, ...]
    velocity_margin: tuple[float, ...]
    samples: int
    duration_s: float


@dataclass(frozen=True)
class Solution:
    """A planned motion. Arrays are read-only; shapes use N = number of samples.

    t: (N,) [s]; q, qd, qdd: (N, 6) [m, rad, /s, /s²]; phase: (N,) index into
    ``PHASES``; ik_used: (N,) bool; tcp_position, ideal_position: (N, 3) [m];
    tcp_angles: (N, 3) fixed X-Y-Z (α, β, γ) [rad]; position_error: (N,) [m]
    distance to the ideal seam point; orientation_error: (N,) [rad] angle to
    the start orientation. correction_*: one row per IK correction (K rows):
    the sample index, the TCP error before it [m], the TCP jump it made [m]
    and the change of q (K, 6); :attr:`corrections` gives them as objects.

    The ``optimal`` strategy also fills: servo_t (S,), servo_q/qd/qdd (S, 6):
    the Ruckig servo-rate trajectory; step_arc (M+1,) [m]: the NLP's segment
    ends along the seam; step_margin (M,): speed margin of each segment (0.25 =
    the limits allow 25 % more speed); step_binding (M,): the joint whose
    limit sets it, step_binding_max (M,): whether that is its velocity_max.
    Empty for the paper's strategies. metadata["pipeline"] holds the NLP
    status, weld speed and the durations of the NLP and the retimed path.
    """

    problem_name: str
    strategy: str
    status: PlanStatus
    message: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    phase: np.ndarray
    ik_used: np.ndarray
    tcp_position: np.ndarray
    tcp_angles: np.ndarray
    ideal_position: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    correction_sample: np.ndarray
    correction_error_before: np.ndarray
    correction_jump: np.ndarray
    correction_q_jump: np.ndarray
    stats: SolutionStats
    metadata: dict[str, Any] = field(default_factory=dict)
    servo_t: np.ndarray = field(default_factory=lambda: _empty(()))
    servo_q: np.ndarray = field(default_factory=lambda: _empty((6,)))
    servo_qd: np.ndarray = field(default_factory=lambda: _empty((6,)))
    servo_qdd: np.ndarray = field(default_factory=lambda: _empty((6,)))
    step_arc: np.ndarray = field(default_factory=lambda: _empty(()))
    step_margin: np.ndarray = field(default_factory=lambda: _empty(()))
    step_binding: np.ndarray = field(default_factory=lambda: _empty((), np.int64))
    step_binding_max: np.ndarray = field(default_factory=lambda: _empty((), bool))

    @property
    def corrections(self) -> tuple[Correction, ...]:
        """The IK corrections as :class:`Correction` objects."""
        return tuple(
            Correction(int(k), float(self.t[k]), float(e), float(j), tuple(float(v) for v in dq))
            for k, e, j, dq in zip(
                self.correction_sample,
                self.correction_error_before,
                self.correction_jump,
                self.correction_q_jump,
                strict=True,
            )
        )

    def interpolate(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q̇, q̈ at ``times`` [s] from quintic polynomials through (q, q̇, q̈) at the samples.

        The paper's step (4): each step's polynomial honours the positions,
        velocities and accelerations at both ends. Returns three (M, 6) arrays.
        """
        from scipy.interpolate import BPoly

        times = np.asarray(times, dtype=float)
        if np.any(times < self.t[0]) or np.any(times > self.t[-1]):
            raise SolutionError(
                f"interpolation times must lie within [{self.t[0]:.6g}, {self.t[-1]:.6g}] s"
            )
        if len(self.t) == 1:
            shape = (len(times), 6)
            return np.broadcast_to(self.q[0], shape).copy(), np.zeros(shape), np.zeros(shape)
        derivatives = np.stack([self.q, self.qd, self.qdd], axis=1)  # (N, 3, 6)
        polynomial = BPoly.from_derivatives(self.t, derivatives)
        return polynomial(times), polynomial(times, 1), polynomial(times, 2)

    @property
    def complete(self) -> bool:
        """Whether the whole seam was planned."""
        return self.status is PlanStatus.COMPLETE

    def __repr__(self) -> str:
        s = self.stats
        return (
            f"Solution({self.problem_name!r}, strategy={self.strategy!r}, "
            f"status={self.status.value}, "
            f"samples={s.samples}, duration={s.duration_s:.6g} s, "
            f"max_position_error={s.max_position_error_m:.3g} m, ik_calls={s.ik_calls})"
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data: lists of floats, the status as its value."""
        data: dict[str, Any] = {"format_version": FORMAT_VERSION}
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, np.ndarray):
                value = value.tolist()
            elif isinstance(value, PlanStatus):
                value = value.value
            elif item.name == "stats":
                value = {
                    **vars(value),
                    "position_margin": list(value.position_margin),
                    "velocity_margin": list(value.velocity_margin),
                }
            data[item.name] = value
        return data

    def without_servo(self) -> Solution:
        """This solution with empty servo arrays and a summary of them in the metadata.

        The metadata gets ``servo_omitted`` (True), ``servo_samples``,
        ``servo_duration_s`` [s], ``servo_q_end`` (6,) [m, rad] and
        ``servo_qd_max_abs`` (6,) [m/s, rad/s], so that a comparison can still
        check the servo trajectory. A solution without servo samples is
        returned unchanged.
        """
        if len(self.servo_t) == 0:
            return self
        summary = {
            "servo_omitted": True,
            "servo_samples": len(self.servo_t),
            "servo_duration_s": float(self.servo_t[-1] - self.servo_t[0]),
            "servo_q_end": [float(v) for v in self.servo_q[-1]],
            "servo_qd_max_abs": [float(v) for v in np.abs(self.servo_qd).max(axis=0)],
        }
        return dataclasses.replace(
            self,
            metadata={**self.metadata, **summary},
            servo_t=_empty(()),
            servo_q=_empty((6,)),
            servo_qd=_empty((6,)),
            servo_qdd=_empty((6,)),
        )

    def save(self, path: str | Path, servo: bool = True) -> Path:
        """Write the solution to ``path`` (``.json`` or ``.npz``) atomically; return the path.

        servo: False writes the (large) servo arrays empty and a summary of them
        in the metadata instead (see :meth:`without_servo`).
        """
        if not servo:
            return self.without_servo().save(path)
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".json", ".npz"):
            raise SolutionError(f"{path}: unknown solution file type {suffix!r}; use .json or .npz")
        try:
            descriptor, temporary = tempfile.mkstemp(
                dir=path.parent, prefix=f".{path.name}.", suffix=suffix
            )
        except OSError as error:
            raise SolutionError(f"{path}: cannot write here ({error.strerror})") from error
        try:
            with os.fdopen(descriptor, "wb") as handle:
                if suffix == ".json":
                    handle.write(json.dumps(self.to_dict(), allow_nan=False).encode("utf-8"))
                else:
                    _write_npz(handle, self)
            os.replace(temporary, path)
        except BaseException as error:
            Path(temporary).unlink(missing_ok=True)
            if isinstance(error, OSError):
                raise SolutionError(f"{path}: writing failed ({error.strerror})") from error
            raise
        return path


# --------------------------------------------------------------------------- metrics


def _empty(tail: tuple[int, ...], dtype: Any = float) -> np.ndarray:
    array = np.zeros((0, *tail), dtype=dtype)
    array.setflags(write=False)
    return array


def orientation_errors(rotations: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(N,) rotation angle [rad] between each of (N, 3, 3) ``rotations`` and ``reference``."""
    relative = np.matmul(reference.T, rotations)
    skew = np.stack(
        [
            relative[:, 2, 1] - relative[:, 1, 2],
            relative[:, 0, 2] - relative[:, 2, 0],
            relative[:, 1, 0] - relative[:, 0, 1],
        ],
        axis=-1,
    )
    cosine = (np.trace(relative, axis1=1, axis2=2) - 1.0) / 2.0
    return np.arctan2(np.linalg.norm(skew, axis=1) / 2.0, cosine)


def build_solution(
    problem: Problem,
    strategy: str,
    status: PlanStatus,
    message: str,
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    phase: np.ndarray,
    ik_used: np.ndarray,
    ideal_position: np.ndarray,
    corrections: dict[str, np.ndarray] | None,
    compute_time_s: float,
    phase_times_s: dict[str, float],
    ik_calls: int,
    extra: dict[str, np.ndarray] | None = None,
    metadata: dict[str, Any] | None = None,
) -> Solution:
    """Evaluate the TCP at every sample (contract FK) and assemble a :class:`Solution`.

    corrections: arrays ``sample``, ``error_before``, ``jump``, ``q_jump`` (see
    :class:`Solution`), or None when no correction was made. extra: the
    optional ``servo_*`` and ``step_*`` arrays; metadata: added to the
    package version, source, problem_hash, strategy and solver_settings.
    """
    if corrections is None:
        corrections = {
            "sample": np.zeros(0, dtype=np.int64),
            "error_before": np.zeros(0),
            "jump": np.zeros(0),
            "q_jump": np.zeros((0, 6)),
        }
    geometry: Geometry = problem.robot
    tcp = contract_points(geometry, q)["tcp"]
    rotations = contract_tool_rotation(q)
    reference = contract_tool_rotation(problem.start_q)
    position_error = np.linalg.norm(tcp - ideal_position, axis=1)
    orientation_error = orientation_errors(rotations, reference)
    seam = phase == PHASES.index("seam")
    seam_errors = position_error[seam] if seam.any() else np.zeros(1)
    limits = problem.limits
    position_margin = np.minimum(q - limits.position_min, limits.position_max - q).min(axis=0)
    velocity_margin = np.minimum(qd - limits.velocity_min, limits.velocity_max - qd).min(axis=0)
    stats = SolutionStats(
        compute_time_s=float(compute_time_s),
        phase_times_s={k: float(v) for k, v in phase_times_s.items()},
        ik_calls=int(ik_calls),
        max_position_error_m=float(seam_errors.max()),
        rms_position_error_m=float(math.sqrt(np.mean(seam_errors**2))),
        max_orientation_error_rad=float(orientation_error[seam].max() if seam.any() else 0.0),
        max_correction_jump_m=float(corrections["jump"].max(initial=0.0)),
        position_margin=tuple(float(v) for v in position_margin),
        velocity_margin=tuple(float(v) for v in velocity_margin),
        samples=len(t),
        duration_s=float(t[-1] - t[0]),
    )
    arrays = {
        "t": t,
        "q": q,
        "qd": qd,
        "qdd": qdd,
        "phase": phase.astype(np.int8),
        "ik_used": ik_used.astype(bool),
        "tcp_position": tcp,
        "tcp_angles": fixed_xyz_angles(rotations),
        "ideal_position": ideal_position,
        "position_error": position_error,
        "orientation_error": orientation_error,
        **{f"correction_{name}": value for name, value in corrections.items()},
        **(extra or {}),
    }
    for array in arrays.values():
        array.setflags(write=False)
    return Solution(
        problem_name=problem.name,
        strategy=strategy,
        status=status,
        message=message,
        stats=stats,
        metadata={
            "package_version": _package_version(),
            "source": problem.source,
            "problem_hash": problem_hash(problem),
            "strategy": strategy,
            "solver_settings": planner_settings(problem.planner),
            **(metadata or {}),
        },
        **arrays,
    )


def _package_version() -> str:
    from mwr_opt import __version__

    return __version__


# --------------------------------------------------------------------------- files

_ARRAY_SHAPES: dict[str, tuple[int, ...]] = {
    "t": (),
    "q": (6,),
    "qd": (6,),
    "qdd": (6,),
    "phase": (),
    "ik_used": (),
    "tcp_position": (3,),
    "tcp_angles": (3,),
    "ideal_position": (3,),
    "position_error": (),
    "orientation_error": (),
}

_SERVO_SHAPES: dict[str, tuple[int, ...]] = {
    "servo_t": (),
    "servo_q": (6,),
    "servo_qd": (6,),
    "servo_qdd": (6,),
}

_STEP_SHAPES: dict[str, tuple[int, ...]] = {
    "step_margin": (),
    "step_binding": (),
    "step_binding_max": (),
}

_STEP_ARC_SHAPES: dict[str, tuple[int, ...]] = {"step_arc": ()}
_OPTIONAL_GROUPS = (_SERVO_SHAPES, _STEP_SHAPES, _STEP_ARC_SHAPES)

_CORRECTION_SHAPES: dict[str, tuple[int, ...]] = {
    "correction_sample": (),
    "correction_error_before": (),
    "correction_jump": (),
    "correction_q_jump": (6,),
}

_ALL_ARRAYS = frozenset(
    name for group in (_ARRAY_SHAPES, _CORRECTION_SHAPES, *_OPTIONAL_GROUPS) for name in group
)


def _write_npz(handle: Any, solution: Solution) -> None:
    header = solution.to_dict()
    names = [*_ARRAY_SHAPES, *_CORRECTION_SHAPES, *(n for g in _OPTIONAL_GROUPS for n in g)]
    arrays = {name: getattr(solution, name) for name in names}
    for name in arrays:
        header.pop(name)
    np.savez(handle, header=np.array(json.dumps(header, allow_nan=False)), **arrays)


def load_solution(path: str | Path) -> Solution:
    """Read and validate a solution file written by :meth:`Solution.save`.

    Raises:
        SolutionError: the file is missing, unreadable, truncated, or any field
            has the wrong type, shape, or a non-finite value.
    """
    path = Path(path)
    try:
        if path.suffix.lower() == ".npz":
            with np.load(path, allow_pickle=False) as archive:
                data = json.loads(str(archive["header"]))
                if not isinstance(data, dict):
                    raise SolutionError(f"{path}: header: expected a JSON object")
                for name in archive.files:
                    if name == "header":
                        continue
                    if name not in _ALL_ARRAYS:
                        raise SolutionError(
                            f"{path}: {name}: not an array of a solution file "
                            f"(expected one of {', '.join(sorted(_ALL_ARRAYS))})"
                        )
                    data[name] = archive[name]
        elif path.suffix.lower() == ".json":
            data = json.loads(path.read_bytes().decode("utf-8"))
        else:
            raise SolutionError(
                f"{path}: unknown solution file type {path.suffix!r}; use .json or .npz"
            )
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
        tokenize.TokenError,
        zipfile.BadZipFile,
    ) as error:
        raise SolutionError(f"{path}: not a readable solution file ({error})") from error
    return solution_from_dict(data, source=str(path))


def solution_from_dict(data: Any, source: str = "<dict>") -> Solution:
    """Validate the data of a solution file and build a :class:`Solution`."""

    def fail(key: str, expected: str) -> SolutionError:
        return SolutionError(f"{source}: {key}: expected {expected}")

    if not isinstance(data, dict):
        raise fail("<top>", "a JSON object")
    version = data.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool) or version != FORMAT_VERSION:
        raise fail("format_version", f"{FORMAT_VERSION}, got {_short(version)}")
    arrays = {
        **_read_arrays(data, _ARRAY_SHAPES, fail),
        **_read_arrays(data, _CORRECTION_SHAPES, fail),
    }
    for group in _OPTIONAL_GROUPS:
        if any(name in data for name in group):
            arrays.update(_read_arrays(data, group, fail))
    count = len(arrays["t"])
    corrections = len(arrays["correction_sample"])
    if np.any((arrays["correction_sample"] < 0) | (arrays["correction_sample"] >= max(count, 1))):
        raise fail("correction_sample", f"sample indices in 0..{count - 1}")
    if count is None or count < 1:
        raise fail("t", "at least one sample")
    if np.any(np.diff(arrays["t"]) <= 0):
        raise fail("t", "strictly increasing time stamps")
    if np.any((arrays["phase"] < 0) | (arrays["phase"] >= len(PHASES))):
        raise fail("phase", f"values 0..{len(PHASES) - 1}")
    try:
        status = PlanStatus(data["status"])
    except (KeyError, TypeError, ValueError) as error:
        raise fail("status", f"one of {[s.value for s in PlanStatus]}") from error
    stats = _read_stats(data.get("stats"), fail)
    texts = {}
    for key in ("strategy", "problem_name", "message"):
        if not isinstance(data.get(key), str):
            raise fail(key, f"a string, got {_short(data.get(key))}")
        texts[key] = data[key]
    strategy, name, message = texts["strategy"], texts["problem_name"], texts["message"]
    metadata = data.get("metadata", {})
    if not isinstance(metadata, dict):
        raise fail("metadata", "a JSON object")
    if corrections and stats.ik_calls < corrections:
        raise fail("stats.ik_calls", f"at least {corrections} (one per correction)")
    if stats.samples != count:
        raise fail("stats.samples", f"{count} (the number of samples), got {stats.samples}")
    return Solution(
        problem_name=name,
        strategy=strategy,
        status=status,
        message=message,
        stats=stats,
        metadata=metadata,
        **arrays,
    )


def _short(value: object) -> str:
    text = repr(value) if not isinstance(value, np.ndarray) else f"an array {value.shape}"
    return text if len(text) <= 60 else text[:57] + "..."


def _finite_number(value: object) -> bool:
    if not isinstance(value, int | float) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an int beyond the float range
        return False


def _read_stats(value: object, fail: Any) -> SolutionStats:
    """The ``stats`` object: every field present, numbers finite, margins of 6 numbers."""
    if not isinstance(value, dict):
        raise fail("stats", "a JSON object")
    names = [item.name for item in fields(SolutionStats)]
    missing = [n for n in names if n not in value]
    unknown = [n for n in value if n not in names]
    if missing or unknown:
        raise fail("stats", f"the fields {names} (missing {missing}, unknown {unknown})")
    values: dict[str, Any] = {}
    for key in names:
        item = value[key]
        where = f"stats.{key}"
        if key in ("ik_calls", "samples"):
            if not isinstance(item, int) or isinstance(item, bool) or item < 0:
                raise fail(where, f"a whole number >= 0, got {_short(item)}")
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
    data: dict[str, Any], shapes: dict[str, tuple[int, ...]], fail: Any
) -> dict[str, np.ndarray]:
    """Arrays of one group (equal first dimension), typed, shaped, finite and read-only."""
    arrays: dict[str, np.ndarray] = {}
    count = None
    for name, tail in shapes.items():
        if name not in data:
            raise fail(name, "an array (missing)")
        dtype = {
            "ik_used": bool,
            "phase": np.int8,
            "correction_sample": np.int64,
            "step_binding": np.int64,
            "step_binding_max": bool,
        }.get(name, float)
        try:
            raw = np.asarray(data[name])
            if raw.dtype.kind not in "biuf":  # complex, text, objects: refuse, don't cast
                raise TypeError(f"numbers of kind bool/int/float, got dtype {raw.dtype}")
            array = _exact_cast(raw, dtype)
        except (TypeError, ValueError, OverflowError) as error:
            raise fail(name, f"an array of numbers ({error})") from error
        if array.size == 0 and array.ndim == 1:
            array = array.reshape(0, *tail)  # JSON writes an empty (0, 6) array as []
        if count is None:
            count = len(array) if array.ndim else -1
        if array.shape != (count, *tail):
            raise fail(name, f"shape {(count, *tail)}, got {array.shape}")
        if array.dtype == float and not np.all(np.isfinite(array)):
            raise fail(name, "finite numbers only (found NaN or inf)")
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
    with np.errstate(invalid="ignore"):
        exact = np.isfinite(raw) & (raw == np.round(raw)) & (raw >= low) & (raw <= high)
    if not np.all(exact):
        bad = raw[~exact].flat[0].item()
        kind = "0 or 1" if dtype is bool else f"whole numbers from {low} to {high}"
        raise ValueError(f"{kind} only, found {bad!r}")
    return np.array(raw, dtype=dtype)
