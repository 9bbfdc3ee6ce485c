"""Planned motions: the Solution dataclass, its typed parts and its metrics.

A Solution holds the samples of a plan (time stamps, q, q̇, q̈ as (N, 6) arrays
in the order (y, θ1..θ5), SI units), what the TCP does at each sample
(computed from q with the contract FK), the ideal seam, tracking errors, the
IK corrections, a status saying whether the whole seam was planned, and stats.
Strategies that do more fill typed parts: ``weld`` (the speeds of the weld),
``nlp`` (the weld NLP's segments and margins), ``retimed`` (TOPP-RA) and
``servo`` (the Ruckig servo-rate samples). ``metadata`` is provenance only:
``package_version``, ``source`` (the problem file), ``problem_hash``
(:func:`mwr_opt.fingerprint.problem_hash`), ``strategy`` and
``solver_settings`` (the planner settings as a dict).

The ``optimal`` plan's servo samples are held as their exact compact form
(:class:`ServoSamples`: ``servo.q`` and the other arrays are materialised on first
access). Files (JSON or NPZ, format version 3; versions 1 and 2 still read) are
written and read by :mod:`mwr_opt.solution_files`: :meth:`Solution.save` and
:func:`load_solution`.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mwr_opt import text
from mwr_opt.arguments import check_array
from mwr_opt.errors import MwrError
from mwr_opt.feasibility import first_minimum
from mwr_opt.fingerprint import planner_settings, problem_hash
from mwr_opt.robot import (
    contract_points,
    contract_tcp_and_rotation,
    contract_tool_rotation,
    fixed_xyz_angles,
    orientation_errors,
)

if TYPE_CHECKING:
    from mwr_opt.path import SeamPath
    from mwr_opt.problem import Geometry, Problem
    from mwr_opt.servo_store import PathMotion, PathState, ServoStore

__all__ = [
    "ARC_ON",
    "FORMAT_VERSION",
    "LEGACY_PHASES",
    "PHASES",
    "WELD",
    "AlongSeam",
    "Correction",
    "Corrections",
    "JobSummary",
    "NLPSummary",
    "PlanStatus",
    "RetimedSummary",
    "SamplePiece",
    "ServoSamples",
    "Solution",
    "SolutionError",
    "SolutionStats",
    "StartSummary",
    "WeldSummary",
    "build_solution",
    "load_solution",
    "orientation_errors",
    "servo_samples",
]

FORMAT_VERSION = 3
"""Version of the solution file layout; bumped when a field changes meaning (1: flat
``servo_*``/``step_*`` arrays and ``metadata["pipeline"]``; 2: typed parts; 3: the servo
samples' exact compact form ``servo.compact`` in an NPZ instead of their arrays)."""

PHASES = ("approach", "run-in", "dwell", "weld", "run-out", "retract", "transit")
"""Names of the values of :attr:`Solution.phase` and of the servo samples' ``phase``: the
arc burns in "dwell" and "weld" (docs/design.md, "The weld as a process")."""

WELD = PHASES.index("weld")
"""The code of the weld phase (arc on, travelling along the seam)."""

LEGACY_PHASES = ("approach", "seam", "retract")
"""The phase names of files without ``phase_names`` (before weld jobs): "seam" is "weld"."""

ARC_ON = frozenset({PHASES.index("dwell"), WELD})
"""The phases with the arc on."""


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


def compared(kind: str, joint_vector: bool = False) -> dict[str, object]:
    """Field metadata saying how :mod:`mwr_opt.testing` compares the field's values.

    kind: ``"exact"`` (text, counts, flags, indices), ``"time"`` [s] (atol_time),
    ``"position"`` [m] (atol_position), ``"q"``, ``"qd"``, ``"qdd"`` (joint values
    and rates, atol_q / atol_qd / atol_qdd), ``"speed"`` [m/s] (relative
    rtol_stats), ``"ratio"`` (dimensionless, rtol_stats), or ``"ignore"``.
    joint_vector: the field is one (6,) value per joint, not one row per sample.
    """
    return {"compare": kind, "joint_vector": joint_vector}


def _frozen(*arrays: np.ndarray | None) -> None:
    for array in arrays:
        if isinstance(array, np.ndarray):
            array.setflags(write=False)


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


@dataclass(frozen=True, eq=False)
class Corrections:
    """The IK corrections of a plan, one row each (K rows; K = 0 when none was made).

    sample: (K,) index of the corrected sample; error_before: (K,) the TCP's distance
    to the ideal point after the screw step [m]; jump: (K,) how far the correction
    moved the TCP [m]; q_jump: (K, 6) the change of q [m, rad].
    """

    sample: np.ndarray = field(metadata=compared("exact"))
    error_before: np.ndarray = field(metadata=compared("position"))
    jump: np.ndarray = field(metadata=compared("position"))
    q_jump: np.ndarray = field(metadata=compared("q"))

    def __post_init__(self) -> None:
        _frozen(self.sample, self.error_before, self.jump, self.q_jump)

    @classmethod
    def none(cls) -> Corrections:
        """No corrections."""
        return cls(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros((0, 6)))

    def __len__(self) -> int:
        return len(self.sample)

    def at(self, samples: np.ndarray) -> Corrections:
        """The same corrections with their sample indices replaced by ``samples`` (K,)."""
        return dataclasses.replace(self, sample=np.asarray(samples, dtype=np.int64))


@dataclass(frozen=True, eq=False)
class NLPSummary:
    """What the weld NLP found, per segment (M segments, M + 1 ends).

    objective: "track" or "min_time"; status: IPOPT's return status; iterations:
    IPOPT's iteration count; speed_m_s: the NLP's weld speed [m/s]; arc: (M+1,)
    the segment ends along the seam [m]; margin: (M,) each segment's speed margin
    (0.25 = the limits allow 25 % more speed than ``speed_m_s``); binding: (M,)
    the joint whose velocity limit sets it; binding_max: (M,) whether that limit
    is its velocity_max; fallback: "min_time" when the ``track`` NLP failed
    inside its velocity headroom and the min_time NLP's path was welded, else "".
    """

    objective: str = field(metadata=compared("exact"))
    status: str = field(metadata=compared("exact"))
    iterations: int = field(metadata=compared("ignore"))
    speed_m_s: float = field(metadata=compared("speed"))
    arc: np.ndarray = field(metadata=compared("position"))
    margin: np.ndarray = field(metadata=compared("ratio"))
    binding: np.ndarray = field(metadata=compared("exact"))
    binding_max: np.ndarray = field(metadata=compared("exact"))
    fallback: str = field(default="", metadata=compared("exact"))

    def __post_init__(self) -> None:
        _frozen(self.arc, self.margin, self.binding, self.binding_max)

    @property
    def segments(self) -> int:
        """The number of segments M."""
        return len(self.margin)

    @property
    def min_margin(self) -> float:
        """The smallest speed margin over the seam."""
        return float(self.margin.min())

    @property
    def duration_s(self) -> float:
        """The weld's duration at the NLP's speed [s] (no ramps)."""
        return float((self.arc[-1] - self.arc[0]) / self.speed_m_s)

    @property
    def binding_segment(self) -> int:
        """The segment whose margin is the smallest (the first of a tie)."""
        return first_minimum(self.margin)

    @property
    def binding_text(self) -> str:
        """Which limit stops a faster weld and where, e.g. ``theta3 velocity_max at s = 20 mm``."""
        k = self.binding_segment
        side = "max" if self.binding_max[k] else "min"
        where = text.length(0.5 * (self.arc[k] + self.arc[k + 1]))
        return f"{text.limit_name(int(self.binding[k]), side)} at s = {where}"


@dataclass(frozen=True)
class WeldSummary:
    """The speeds of an ``optimal`` weld [m/s].

    objective: "track" or "min_time"; requested_speed_m_s: the problem's weld
    speed; speed_m_s: the speed the seam is welded at (the NLP's, lowered to what
    the tracker holds for min_time); eq4_fastest_speed_m_s: the fastest constant
    speed by Eq. 4 along the reference path (θ1 fixed); theta1_redundancy: whether
    the tracking follows the NLP's use of the vertical torch's J1/J5 redundancy.
    """

    objective: str = field(metadata=compared("exact"))
    requested_speed_m_s: float = field(metadata=compared("speed"))
    speed_m_s: float = field(metadata=compared("speed"))
    eq4_fastest_speed_m_s: float = field(metadata=compared("speed"))
    theta1_redundancy: bool = field(metadata=compared("exact"))


@dataclass(frozen=True)
class StartSummary:
    """How the planner found the start by IK (``start.q`` left out; docs/model.md).

    theta1_branch: "azimuth" (θ1 at the azimuth of the torch's lean) or "opposite"
    (that + π); elbow: "up" (θ3 > 0) or "down"; chosen_automatically: whether
    ``theta1_branch = "auto"`` chose it; eq4_fastest_speed_m_s: the fastest constant
    weld speed Eq. 4 allows along the whole seam on this branch [m/s] (None when
    the branch was given, not chosen); other_branch_fastest_m_s: the same for the
    other branch (None when it does not hold the whole seam or was not tried);
    other_branch_reason: why it does not ("" when it does or was not tried).
    """

    theta1_branch: str = field(metadata=compared("exact"))
    elbow: str = field(metadata=compared("exact"))
    chosen_automatically: bool = field(metadata=compared("exact"))
    eq4_fastest_speed_m_s: float | None = field(default=None, metadata=compared("speed"))
    other_branch_fastest_m_s: float | None = field(default=None, metadata=compared("speed"))
    other_branch_reason: str = field(default="", metadata=compared("exact"))


@dataclass(frozen=True, eq=False)
class JobSummary:
    """What a weld job does, seam by seam (K seams) and phase by phase (docs/design.md).

    Per seam (K,): bead_length_m, the seam's length [m]; bead_at_speed_m, how much of
    it the servo trajectory welds at the weld speed (within 0.1 %) [m]; ramp_in_m,
    ramp_out_m, the bead inside the jerk-limited ramps (0 with a run-in, run-out) [m];
    arc_on_s, the time with the arc on (dwells and weld) [s]; weld_speed_m_s, the
    weld speed [m/s]; fastest_speed_m_s, the fastest constant speed Eq. 4 allows
    along the seam's (woven) reference path [m/s]; fastest_unwoven_m_s, the same
    without its weave; weave_amplitude_m, weave_wavelength_m, the weave as the servo
    trajectory welds it (0 without one; a weld path shorter than two periods:
    the largest offset and wavelength 0) [m]. phase_time_s: (len(PHASES),) the job's
    time in each phase [s], in the order of :data:`PHASES`.
    """

    bead_length_m: np.ndarray = field(metadata=compared("position"))
    bead_at_speed_m: np.ndarray = field(metadata=compared("position"))
    ramp_in_m: np.ndarray = field(metadata=compared("position"))
    ramp_out_m: np.ndarray = field(metadata=compared("position"))
    arc_on_s: np.ndarray = field(metadata=compared("time"))
    weld_speed_m_s: np.ndarray = field(metadata=compared("speed"))
    fastest_speed_m_s: np.ndarray = field(metadata=compared("speed"))
    fastest_unwoven_m_s: np.ndarray = field(metadata=compared("speed"))
    weave_amplitude_m: np.ndarray = field(metadata=compared("position"))
    weave_wavelength_m: np.ndarray = field(metadata=compared("position"))
    phase_time_s: np.ndarray = field(metadata=compared("time"))

    def __post_init__(self) -> None:
        _frozen(*(getattr(self, item.name) for item in dataclasses.fields(self)))

    @classmethod
    def of(cls, seams: Sequence[Any], phase_time_s: dict[str, float]) -> JobSummary:
        """From one record per seam (with these fields' names) and the time by phase name."""
        names = [item.name for item in dataclasses.fields(cls) if item.name != "phase_time_s"]
        columns = {name: np.array([getattr(seam, name) for seam in seams]) for name in names}
        times = np.array([phase_time_s.get(name, 0.0) for name in PHASES])
        return cls(**columns, phase_time_s=times)

    @property
    def seams(self) -> int:
        """The number of seams K."""
        return len(self.bead_length_m)

    @property
    def duration_s(self) -> float:
        """The job's duration [s], every phase."""
        return float(self.phase_time_s.sum())


@dataclass(frozen=True)
class RetimedSummary:
    """TOPP-RA's time-optimal motion through the knots: its duration [s], ramps included."""

    duration_s: float = field(metadata=compared("time"))


_SERVO_ARRAYS = ("t", "q", "qd", "qdd")
"""The servo samples' arrays, which a :class:`ServoSamples` may hold as their compact form."""


@dataclass(frozen=True, eq=False)
class ServoSamples:
    """The servo-rate trajectory (S samples every servo period) and its summary.

    t: (S,) [s]; q, qd, qdd: (S, 6) [m, rad, /s, /s²]. The summary stays when the
    samples are left out of a file (:meth:`without_samples`): samples (the count
    S), duration_s [s], q_end (6,) [m, rad] the last sample, qd_max_abs (6,)
    [m/s, rad/s] the largest |q̇| of each joint; and what the executed trajectory
    does along the seam (None in a file of format 1, which did not record it):
    peak_speed_m_s, its fastest speed along the seam [m/s]; max_position_error_m,
    the largest distance of its TCP from the seam point of its path coordinate
    [m]; max_orientation_error_rad, the largest angle of its tool orientation
    from the seam's there [rad]. phase: (S,) each sample's phase (an index into
    :data:`PHASES`) and seam: (S,) the index of its seam in a weld job, or None for
    one seam's weld (every sample "weld" of seam 0). compact: the samples t, q, qd,
    qdd in their exact compact form (:class:`~mwr_opt.servo_store.ServoStore`, which
    regenerates them bit for bit), or None (the arrays are all there is).

    Built from the compact form alone (:meth:`of_store`: the ``optimal`` plan, a weld
    job and a loaded NPZ file), the samples are held only as that form: t, q, qd and
    qdd are materialised on first access (all four at once, ~150 bytes a sample: 380
    MB for a 20 m seam) and kept; :meth:`blocks` gives them a block at a time
    instead. Given as arrays beside a compact form (built by hand, or arrays
    replaced since), both are kept, and an NPZ file stores the compact form where it
    regenerates the arrays (checked on saving; else the arrays are written).
    """

    t: np.ndarray = field(metadata=compared("time"), repr=False)
    q: np.ndarray = field(metadata=compared("q"), repr=False)
    qd: np.ndarray = field(metadata=compared("qd"), repr=False)
    qdd: np.ndarray = field(metadata=compared("qdd"), repr=False)
    samples: int = field(metadata=compared("exact"))
    duration_s: float = field(metadata=compared("time"))
    q_end: np.ndarray = field(metadata=compared("q", joint_vector=True))
    qd_max_abs: np.ndarray = field(metadata=compared("qd", joint_vector=True))
    peak_speed_m_s: float | None = field(default=None, metadata=compared("speed"))
    max_position_error_m: float | None = field(default=None, metadata=compared("position"))
    max_orientation_error_rad: float | None = field(default=None, metadata=compared("q"))
    phase: np.ndarray | None = field(default=None, metadata=compared("exact"))
    seam: np.ndarray | None = field(default=None, metadata=compared("exact"))
    compact: ServoStore | None = field(default=None, metadata=compared("ignore"), repr=False)

    def __post_init__(self) -> None:
        arrays = [getattr(self, name) for name in _SERVO_ARRAYS]
        lazy = [array is None for array in arrays]
        if any(lazy):
            if not all(lazy) or self.compact is None:
                raise SolutionError(
                    "servo samples: t, q, qd and qdd are all given, or all None beside their "
                    "compact form"
                )
            for name in _SERVO_ARRAYS:  # materialised from the compact form on first access
                object.__delattr__(self, name)
        object.__setattr__(self, "_from_compact", all(lazy))
        _frozen(*(array for array in arrays if array is not None), self.q_end, self.qd_max_abs)
        _frozen(self.phase, self.seam)

    def __getattr__(self, name: str) -> Any:
        """t, q, qd, qdd of samples held as their compact form: materialised and kept."""
        store = self.__dict__.get("compact")
        if name not in _SERVO_ARRAYS or store is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        with np.errstate(all="ignore"):  # a hostile file's overflow gives inf, as it did
            arrays = store.materialise()
        for key, array in zip(_SERVO_ARRAYS, arrays, strict=True):
            array.setflags(write=False)
            object.__setattr__(self, key, array)
        return self.__dict__[name]

    @classmethod
    def of(
        cls, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, **along: Any
    ) -> ServoSamples:
        """The samples with their summary computed (``along``: the along-the-seam numbers,
        and a job's ``phase`` and ``seam`` arrays)."""
        return cls(
            t=t,
            q=q,
            qd=qd,
            qdd=qdd,
            samples=len(t),
            duration_s=float(t[-1] - t[0]),
            q_end=np.array(q[-1], dtype=float),
            qd_max_abs=np.abs(qd).max(axis=0),
            **along,
        )

    @classmethod
    def of_store(cls, store: ServoStore, qd_max_abs: np.ndarray, **along: Any) -> ServoSamples:
        """The samples held as their compact form ``store`` (S ≥ 1 samples), not materialised.

        qd_max_abs: (6,) the largest |q̇| of each joint over the samples (the plan's
        limit check finds it); ``along``: as for :meth:`of`. The duration and the
        last sample are evaluated from the store.
        """
        count = store.samples
        first, last = store.materialise(0, 1), store.materialise(count - 1, count)
        return cls(
            t=None,  # type: ignore[arg-type]
            q=None,  # type: ignore[arg-type]
            qd=None,  # type: ignore[arg-type]
            qdd=None,  # type: ignore[arg-type]
            samples=count,
            duration_s=float(last[0][0] - first[0][0]),
            q_end=np.array(last[1][0], dtype=float),
            qd_max_abs=np.asarray(qd_max_abs, dtype=float),
            compact=store,
            **along,
        )

    @property
    def from_compact(self) -> bool:
        """Whether t, q, qd, qdd are the compact form's: held as it (built by :meth:`of_store`),
        or materialised from it since."""
        return bool(self.__dict__.get("_from_compact", False))

    def replaced(self, **changes: Any) -> ServoSamples:
        """``dataclasses.replace(self, **changes)``, samples held as their compact form kept
        so (not materialised) unless ``changes`` gives arrays."""
        if self.from_compact and not any(name in changes for name in _SERVO_ARRAYS):
            changes = {**dict.fromkeys(_SERVO_ARRAYS), **changes}
        return dataclasses.replace(self, **changes)

    @property
    def materialised(self) -> bool:
        """Whether the arrays t, q, qd, qdd are in memory (given, or materialised since)."""
        return "t" in self.__dict__

    @property
    def period(self) -> float | None:
        """The servo period [s]: the compact form's, else t[1] − t[0] (None: fewer than two
        samples, or none kept)."""
        store = self.compact
        if store is not None and not self.materialised:
            periods = {motion.period for motion in store.motions}
            if len(periods) == 1 and not len(store.raw_t):
                return periods.pop()
        t = self.t
        return float(t[1] - t[0]) if len(t) > 1 else None

    @property
    def omitted(self) -> bool:
        """Whether only the summary is kept (the samples were left out of the file)."""
        return self.materialised and len(self.t) == 0

    def blocks(self, size: int = 0) -> Iterator[tuple[int, tuple[np.ndarray, ...]]]:
        """(start, (t, q, qd, qdd)) of consecutive blocks of at most ``size`` samples (0: the
        store's default block), from the arrays where they are in memory, else from the
        compact form, without materialising the whole."""
        from mwr_opt.servo_store import BLOCK

        size = size or BLOCK
        for start in range(0, self.samples if not self.omitted else 0, size):
            stop = min(start + size, self.samples)
            if self.materialised or self.compact is None:
                yield start, tuple(getattr(self, name)[start:stop] for name in _SERVO_ARRAYS)
            else:
                yield start, self.compact.materialise(start, stop)

    def without_samples(self) -> ServoSamples:
        """The summary only: empty sample arrays."""
        return dataclasses.replace(
            self,
            t=np.zeros(0),
            q=np.zeros((0, 6)),
            qd=np.zeros((0, 6)),
            qdd=np.zeros((0, 6)),
            phase=None,
            seam=None,
            compact=None,
        )

    def phases(self) -> np.ndarray:
        """(S,) each sample's phase code (:data:`PHASES`): "weld" for one seam's weld."""
        if self.phase is None:
            count = len(self.t) if self.materialised else self.samples
            return np.full(count, WELD, dtype=np.int8)
        return self.phase


class AlongSeam:
    """What servo samples do along the seam, taken in block by block (a
    :class:`~mwr_opt.servo_store.SampleObserver`): the largest distance of the TCP
    (contract FK, :func:`~mwr_opt.robot.contract_tcp_and_rotation`) from
    ``path.position(σ)`` [m] and of the tool orientation from ``path.rotation(σ)`` [rad].
    """

    def __init__(self, geometry: Geometry, path: SeamPath) -> None:
        self._geometry, self._path = geometry, path
        self._squared, self._orientation = 0.0, 0.0

    def add(self, state: PathState, q: np.ndarray) -> None:
        """Take in the samples of ``state`` (σ: ``state.arc``) at configurations q (B, 6)."""
        if not len(q):
            return
        tcp, rotation = contract_tcp_and_rotation(self._geometry, q)
        gap = tcp - self._path.position(state.arc)
        # the largest squared distance, then its root (exact: the root is monotone)
        squared = float((gap[:, 0] ** 2 + gap[:, 1] ** 2 + gap[:, 2] ** 2).max())
        angle = float(self._path.orientation_error(rotation, state.arc).max())
        self._squared = max(self._squared, squared)
        self._orientation = max(self._orientation, angle)

    @property
    def position_m(self) -> float:
        """The largest distance of a sample's TCP from its seam point so far [m]."""
        return math.sqrt(self._squared)

    @property
    def orientation_rad(self) -> float:
        """The largest angle of a sample's tool orientation from the seam's so far [rad]."""
        return self._orientation


def servo_samples(
    geometry: Geometry,
    path: SeamPath,
    motion: PathMotion,
    qd_max_abs: np.ndarray,
    peak_speed_m_s: float,
    along: AlongSeam | None = None,
) -> ServoSamples:
    """The servo part of a Solution, with what the executed trajectory does along the seam.

    motion: the servo stage's samples as their compact form; qd_max_abs (6,) and
    peak_speed_m_s: the largest |q̇| of each joint and σ̇ [m/s], which its limit
    check found (:class:`~mwr_opt.interpolate.ServoTrajectory`); along: what the check
    saw along the seam (``interpolate_path(..., observer=...)``), or None to evaluate
    the samples here, block by block from the compact form (by the same
    :meth:`~mwr_opt.servo_store.PathMotion.materialise` that materialises the arrays):
    the samples are not kept.
    """
    from mwr_opt.servo_store import ServoStore

    if along is None:
        along = AlongSeam(geometry, path)
        for start, stop in motion.blocks():
            block = motion.materialise(start, stop)
            along.add(block.state, block.q)
    return ServoSamples.of_store(
        ServoStore.of_motion(motion),
        qd_max_abs,
        peak_speed_m_s=float(peak_speed_m_s),
        max_position_error_m=along.position_m,
        max_orientation_error_rad=along.orientation_rad,
    )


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


SAMPLE_ARRAYS: dict[str, tuple[tuple[int, ...], type]] = {
    "t": ((), float),
    "q": ((6,), float),
    "qd": ((6,), float),
    "qdd": ((6,), float),
    "phase": ((), np.int8),
    "ik_used": ((), bool),
    "tcp_position": ((3,), float),
    "tcp_angles": ((3,), float),
    "ideal_position": ((3,), float),
    "position_error": ((), float),
    "orientation_error": ((), float),
}
"""The per-sample arrays of a Solution: name → (shape after the sample axis, dtype)."""

PARTS: dict[str, type] = {
    "start": StartSummary,
    "job": JobSummary,
    "weld": WeldSummary,
    "nlp": NLPSummary,
    "retimed": RetimedSummary,
    "servo": ServoSamples,
}
"""The optional typed parts of a Solution, by field name."""


@dataclass(frozen=True, eq=False)
class Solution:
    """A planned motion. Arrays are read-only; shapes use N = number of samples.

    t: (N,) [s]; q, qd, qdd: (N, 6) [m, rad, /s, /s²]; phase: (N,) index into
    ``PHASES``; ik_used: (N,) bool; tcp_position, ideal_position: (N, 3) [m];
    tcp_angles: (N, 3) fixed X-Y-Z (α, β, γ) [rad]; position_error: (N,) [m]
    distance to the ideal seam point; orientation_error: (N,) [rad] angle to
    the seam's tool orientation; ik_corrections: the IK corrections (one row
    each; :attr:`corrections` gives them as objects).

    ``start`` (:class:`StartSummary`) says how the start was found where the
    planner found it by IK (None when the problem gives ``start.q``). The
    ``optimal`` strategy also fills ``weld`` (:class:`WeldSummary`), ``nlp``
    (:class:`NLPSummary`), ``retimed`` (:class:`RetimedSummary`) and ``servo``
    (:class:`ServoSamples`, the Ruckig servo-rate trajectory); they are None for
    the paper's strategies and for a plan that stopped before that stage.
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
    ik_corrections: Corrections
    stats: SolutionStats
    metadata: dict[str, Any] = field(default_factory=dict)
    start: StartSummary | None = None
    job: JobSummary | None = None
    weld: WeldSummary | None = None
    nlp: NLPSummary | None = None
    retimed: RetimedSummary | None = None
    servo: ServoSamples | None = None

    def __post_init__(self) -> None:
        _frozen(*(getattr(self, name) for name in SAMPLE_ARRAYS))

    @property
    def corrections(self) -> tuple[Correction, ...]:
        """The IK corrections as :class:`Correction` objects."""
        c = self.ik_corrections
        return tuple(
            Correction(int(k), float(self.t[k]), float(e), float(j), tuple(float(v) for v in dq))
            for k, e, j, dq in zip(c.sample, c.error_before, c.jump, c.q_jump, strict=True)
        )

    def interpolate(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q̇, q̈ at ``times`` [s] of the executed trajectory; three (M, 6) arrays.

        The executed trajectory is the servo one when the solution keeps servo
        samples (``optimal``: its timing is Ruckig's, not the knots' TOPP-RA
        timing), else the samples themselves. Between two samples the quintic
        that honours the positions, velocities and accelerations at both ends
        (the paper's step (4)).

        Raises:
            InputError: ``times`` is not a 1-D array of finite numbers.
            SolutionError: a time lies outside the trajectory.
        """
        times = check_array(times, "times", ((-1,),))
        if self.servo is not None and not self.servo.omitted:
            t, q, qd, qdd = self.servo.t, self.servo.q, self.servo.qd, self.servo.qdd
        else:
            t, q, qd, qdd = self.t, self.q, self.qd, self.qdd
        if np.any(times < t[0]) or np.any(times > t[-1]):
            raise SolutionError(f"interpolation times must lie within [{t[0]:.6g}, {t[-1]:.6g}] s")
        if len(t) == 1:
            shape = (len(times), 6)
            return np.broadcast_to(q[0], shape).copy(), np.zeros(shape), np.zeros(shape)
        return _quintic(t, q, qd, qdd, times)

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
        """Plain JSON-ready data of the file format (version :data:`FORMAT_VERSION`)."""
        from mwr_opt.solution_files import solution_to_dict

        return solution_to_dict(self)

    def without_servo(self) -> Solution:
        """This solution with the servo samples left out and their summary kept.

        A solution without servo samples is returned unchanged.
        """
        if self.servo is None or self.servo.omitted:
            return self
        return dataclasses.replace(self, servo=self.servo.without_samples())

    def save(self, path: str | Path, servo: bool = True) -> Path:
        """Write the solution to ``path`` (``.json`` or ``.npz``) atomically; return the path.

        servo: False writes the (large) servo samples empty and keeps their
        summary (see :meth:`without_servo`). An ``.npz`` keeps servo samples that
        have their exact compact form (``servo.compact``) as that form, deflated,
        and reads them back bit for bit; JSON is for small plans (at most
        :data:`mwr_opt.solution_files.MAX_JSON_BYTES`, 20 MB).

        Raises:
            JSONTooLargeError: (a SolutionError) a ``.json`` file would pass 20 MB;
                nothing is written.
            SolutionError: the suffix is neither ``.json`` nor ``.npz``, or writing failed.
        """
        from mwr_opt.solution_files import save_solution

        return save_solution(self if servo else self.without_servo(), path)


def _quintic(
    t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quintic Hermite interpolant of (q, q̇, q̈) at the knots t, at ``times``.

    Only the intervals the times fall in are evaluated (no spline object over
    millions of servo samples).
    """
    k = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    h = (t[k + 1] - t[k])[:, None]
    u = ((times - t[k])[:, None]) / h
    p0, p1 = q[k], q[k + 1]
    v0, v1 = qd[k] * h, qd[k + 1] * h  # derivatives per unit u
    a0, a1 = qdd[k] * h**2, qdd[k + 1] * h**2
    # the quintic's coefficients in u from the six end conditions
    c3 = 10 * (p1 - p0) - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1
    c4 = -15 * (p1 - p0) + 8 * v0 + 7 * v1 + 1.5 * a0 - a1
    c5 = 6 * (p1 - p0) - 3 * (v0 + v1) - 0.5 * (a0 - a1)
    position = p0 + u * (v0 + u * (0.5 * a0 + u * (c3 + u * (c4 + u * c5))))
    velocity = v0 + u * (a0 + u * (3 * c3 + u * (4 * c4 + u * 5 * c5)))
    acceleration = a0 + u * (6 * c3 + u * (12 * c4 + u * 20 * c5))
    return position, velocity / h, acceleration / h**2


def load_solution(path: str | Path) -> Solution:
    """Read and validate a solution file written by :meth:`Solution.save` (format 1, 2 or 3).

    Raises:
        SolutionError: the file is missing, not a regular file, too large, unreadable,
            truncated, or any field has the wrong type, shape, or a non-finite value.
    """
    from mwr_opt.solution_files import read_solution

    return read_solution(path)


# --------------------------------------------------------------------------- metrics


@dataclass(frozen=True)
class SamplePiece:
    """A run of a plan's samples that shares a reference: samples up to ``stop`` (exclusive)
    of ``phase`` (a name of :data:`PHASES`), ideally on ``path`` at their arc length (None:
    a free-space move, which has no ideal place)."""

    stop: int
    phase: str
    path: SeamPath | None


def build_solution(
    problem: Problem,
    path: SeamPath,
    strategy: str,
    *,
    status: PlanStatus,
    message: str,
    t: np.ndarray,
    arc: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    ik_used: np.ndarray,
    corrections: Corrections,
    started: float,
    phase_times_s: dict[str, float],
    ik_calls: int,
    parts: dict[str, Any] | None = None,
    pieces: Sequence[SamplePiece] | None = None,
) -> Solution:
    """Evaluate the TCP at every sample (contract FK) and assemble the :class:`Solution`.

    Called once per plan, by :func:`mwr_opt.strategies.plan`. t, arc: (N,) time [s]
    and arc length along the seam [m] of each sample (the ideal point is
    ``path.position(arc)``, the ideal orientation ``path.rotation(arc)``);
    started: ``time.perf_counter()`` when the plan started (the compute time runs
    from there, this evaluation included, as phase ``evaluation``); parts: the
    optional typed parts (``weld``, ``nlp``, ``retimed``, ``servo``, ``job``); pieces:
    for a weld job, the runs of samples and their phase and reference (default: every
    sample a "weld" sample on ``path``). The position and orientation errors in the
    stats are those of the weld samples.
    """
    evaluation_started = time.perf_counter()
    geometry = problem.geometry
    tcp = contract_points(geometry, q)["tcp"]
    rotations = contract_tool_rotation(q)
    pieces = [SamplePiece(len(t), "weld", path)] if pieces is None else list(pieces)
    ideal_position = np.array(tcp, dtype=float)
    orientation_error = np.zeros(len(t))
    phase = np.empty(len(t), dtype=np.int8)
    begin = 0
    for piece in pieces:
        block = slice(begin, piece.stop)
        phase[block] = PHASES.index(piece.phase)
        if piece.path is not None:
            ideal_position[block] = piece.path.position(arc[block])
            orientation_error[block] = piece.path.orientation_error(rotations[block], arc[block])
        begin = piece.stop
    position_error = np.linalg.norm(tcp - ideal_position, axis=1)
    seam = phase == WELD
    seam_errors = position_error[seam] if seam.any() else np.zeros(1)
    limits = problem.limits
    position_margin = np.minimum(q - limits.position_min, limits.position_max - q).min(axis=0)
    velocity_margin = np.minimum(qd - limits.velocity_min, limits.velocity_max - qd).min(axis=0)
    angles = fixed_xyz_angles(rotations)
    digest, settings = problem_hash(problem), planner_settings(problem.planner)
    finished = time.perf_counter()
    stats = SolutionStats(
        compute_time_s=finished - started,
        phase_times_s={
            **{k: float(v) for k, v in phase_times_s.items()},
            "evaluation": finished - evaluation_started,
        },
        ik_calls=int(ik_calls),
        max_position_error_m=float(seam_errors.max()),
        rms_position_error_m=float(math.sqrt(np.mean(seam_errors**2))),
        max_orientation_error_rad=float(orientation_error[seam].max() if seam.any() else 0.0),
        max_correction_jump_m=float(corrections.jump.max(initial=0.0)),
        position_margin=tuple(float(v) for v in position_margin),
        velocity_margin=tuple(float(v) for v in velocity_margin),
        samples=len(t),
        duration_s=float(t[-1] - t[0]),
    )
    return Solution(
        problem_name=problem.name,
        strategy=strategy,
        status=status,
        message=message,
        t=t,
        q=q,
        qd=qd,
        qdd=qdd,
        phase=phase,
        ik_used=np.asarray(ik_used, dtype=bool),
        tcp_position=tcp,
        tcp_angles=angles,
        ideal_position=np.ascontiguousarray(ideal_position),
        position_error=position_error,
        orientation_error=orientation_error,
        ik_corrections=corrections,
        stats=stats,
        metadata={
            "package_version": _package_version(),
            "source": problem.source,
            "problem_hash": digest,
            "strategy": strategy,
            "solver_settings": settings,
        },
        **(parts or {}),
    )


def _package_version() -> str:
    from mwr_opt import __version__

    return __version__
