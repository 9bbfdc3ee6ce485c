"""The start of a seam found by IK: the configuration that puts the torch on the seam start.

When a seam is given by its geometry and ``start.q`` is left out, the planner
finds the start from the TCP target p(0) and the torch direction d(0) in closed
form (docs/model.md, "Finding the start"):

- a tilted torch fixes θ1 to the azimuth of its lean (the horizontal direction
  from its tip toward the wrist, ``theta1_branch = "azimuth"``, sin φ > 0) or
  that + π (``"opposite"``, sin φ < 0), and φ = θ2+θ3+θ4 from its slope;
- the wrist p4 = p(0) − d5·d(0) must lie in the arm plane, which fixes the
  vehicle: y = (p4_y − b_y) − (p4_x − b_x)·tan θ1 (the same with the TCP, since
  the torch lies in the plane);
- a vertical torch (J1 ∥ J5) leaves θ1 and the vehicle one freedom: the vehicle
  stands at ``start.vehicle_y`` or, by default, beside the wrist (the arm plane
  across the vehicle axis), and θ1 points the arm plane at the wrist
  ("azimuth") or away from it ("opposite");
- the planar two-link solve with the elbow's sign (``start.elbow``: "up" is
  θ3 > 0) gives θ2, θ3, and θ4 = φ − θ2 − θ3; θ5 is ``start.theta5``.

With ``theta1_branch = "auto"`` both branches are tried and the one whose
configurations along the whole seam (the same closed form at every place)
allow the fastest constant weld speed by Eq. 4 is taken; the Solution's
``start`` part says which and why. Where no branch works, :class:`StartError`
says for each which reach, limit or singular set fails.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from mwr_opt import text
from mwr_opt.coordinates import JOINT_NAMES
from mwr_opt.errors import MwrError, ProblemError
from mwr_opt.feasibility import first_minimum, speed_profile
from mwr_opt.kinematics import arm_position_ik, torch_angles, wrist_in_arm_plane
from mwr_opt.ops import ARRAY_OPS, FLOAT_OPS
from mwr_opt.path import VERTICAL_TOLERANCE, SeamPath
from mwr_opt.problem import Problem
from mwr_opt.process_path import weld_path
from mwr_opt.screw import path_rates_function
from mwr_opt.singularity import SINGULAR_TOLERANCE
from mwr_opt.solution import StartSummary

__all__ = [
    "BRANCHES",
    "Candidate",
    "StartError",
    "Started",
    "along_seam",
    "find_start",
    "start_of",
    "started",
]

BRANCHES = ("azimuth", "opposite")
"""The two θ1 branches of a start, in the order ``auto`` prefers on a tie."""

EQ4_SAMPLES = 201
"""Places along the seam where ``auto`` evaluates Eq. 4 for each branch."""


class StartError(MwrError):
    """No configuration puts the torch on the seam start (or holds it along the seam).

    Attributes: candidates, one :class:`Candidate` per branch tried. seam: which seam the
    message names ("the seam"; a weld job's "seam 2 of 3").
    """

    def __init__(
        self, problem: Problem, candidates: list[Candidate], seam: str = "the seam"
    ) -> None:
        self.candidates, self.seam = candidates, seam
        if len({c.reason for c in candidates}) == 1:
            branches = " and ".join(c.branch for c in candidates)
            reasons = f"θ1 branch{'es' if len(candidates) > 1 else ''} {branches}: "
            reasons += candidates[0].reason
        else:
            reasons = "; ".join(f"θ1 branch {c.branch}: {c.reason}" for c in candidates)
        super().__init__(
            f"{problem.source}: no start for {seam} found by IK ({problem.start.elbow} "
            f"elbow): {reasons} (move the seam into reach, change start.elbow or "
            "start.theta1_branch, or give start.q)"
        )


@dataclass(frozen=True)
class Candidate:
    """One branch's start: ``q`` (6,) [m, rad] or None, ``reason`` why not (or why it stops
    along the seam), ``fastest_m_s`` the fastest constant weld speed Eq. 4 allows along
    the whole seam on this branch [m/s] (NaN where it does not hold the whole seam),
    ``reached_m`` how far along the seam its configurations stay valid [m]."""

    branch: str
    q: np.ndarray | None
    reason: str
    fastest_m_s: float = math.nan
    reached_m: float = 0.0

    @property
    def holds_seam(self) -> bool:
        """Whether the branch starts and stays regular, in reach and in limits to the end."""
        return self.q is not None and not self.reason


@dataclass(frozen=True)
class Started:
    """A problem ready to plan: ``problem`` with its start (found by IK where ``start.q``
    was left out), its seam ``path``, ``summary`` how the start was found (None when
    given) and ``time_s`` the time that took [s]."""

    problem: Problem
    path: SeamPath
    summary: StartSummary | None
    time_s: float


def started(problem: Problem) -> Started:
    """``problem`` with its seam path and its start (see :class:`Started`).

    Raises:
        ProblemError: a given ``start.q`` is not on the seam start
            (:func:`~mwr_opt.path.seam_path`).
        StartError: no configuration puts the torch on the seam start.
    """
    path = weld_path(problem)
    begun = time.perf_counter()
    q, summary = start_of(problem, path)
    working = problem if summary is None else problem.starting_at(q)
    return Started(working, path, summary, time.perf_counter() - begun)


def start_of(problem: Problem, path: SeamPath) -> tuple[np.ndarray, StartSummary | None]:
    """The start configuration (6,) [m, rad] and how it was found: ``start.q`` as given
    (summary None), or by IK (:func:`find_start`)."""
    if problem.start_q is not None:
        return np.array(problem.start_q), None
    return find_start(problem, path)


def find_start(problem: Problem, path: SeamPath) -> tuple[np.ndarray, StartSummary]:
    """The start by IK with the ``[start]`` options (see the module docstring).

    Raises:
        StartError: no branch puts the torch on the seam start.
        ProblemError: ``start.vehicle_y`` with a tilted torch (which fixes the vehicle).
    """
    options = problem.start
    automatic = options.theta1_branch == "auto"
    branches = BRANCHES if automatic else (options.theta1_branch,)
    candidates = [_candidate(problem, path, branch, evaluate=automatic) for branch in branches]
    usable = [c for c in candidates if c.q is not None]
    if not usable:
        raise StartError(problem, candidates)
    holding = [c for c in usable if c.holds_seam]
    if holding:  # the fastest by Eq. 4 (a tie: the first of BRANCHES)
        chosen = holding[first_minimum(np.array([-c.fastest_m_s for c in holding]))]
    else:  # the one that gets furthest along the seam
        chosen = max(usable, key=lambda c: c.reached_m)
    others = [c for c in candidates if c is not chosen]
    other = others[0] if others else None
    assert chosen.q is not None
    summary = StartSummary(
        theta1_branch=chosen.branch,
        elbow=options.elbow,
        chosen_automatically=automatic,
        eq4_fastest_speed_m_s=_known(chosen.fastest_m_s),
        other_branch_fastest_m_s=None if other is None else _known(other.fastest_m_s),
        other_branch_reason="" if other is None else other.reason,
    )
    return chosen.q, summary


def _known(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


def _candidate(problem: Problem, path: SeamPath, branch: str, evaluate: bool) -> Candidate:
    """The start on ``branch``; with ``evaluate``, also Eq. 4 along the whole seam."""
    q, reason = _start_configuration(problem, path, branch)
    if q is None:
        return Candidate(branch, None, reason)
    if not evaluate:
        return Candidate(branch, q, "")
    fastest, stop, reached = _along_seam(problem, path, q)
    return Candidate(branch, q, stop, fastest if not stop else math.nan, reached)


def _start_configuration(
    problem: Problem, path: SeamPath, branch: str
) -> tuple[np.ndarray | None, str]:
    """(q, "") at the seam start on ``branch``, or (None, why not)."""
    geometry, options, limits = problem.geometry, problem.start, problem.limits
    d, p = path.direction(0.0), path.position(0.0)
    bx, by, _ = geometry.base_offset
    opposite = branch == "opposite"
    lean = math.hypot(d[0], d[1])
    if lean < VERTICAL_TOLERANCE:
        wrist = p - geometry.d5 * d
        y = wrist[1] - by if options.vehicle_y is None else options.vehicle_y
        theta1 = math.atan2(wrist[1] - y - by, wrist[0] - bx) + (math.pi if opposite else 0.0)
        phi = 0.0 if d[2] < 0 else math.pi
    else:
        if options.vehicle_y is not None:
            azimuth = math.atan2(-d[1], -d[0])
            fixed = p[1] - by - (p[0] - bx) * math.tan(azimuth)
            raise ProblemError(
                problem.source,
                "start.vehicle_y",
                options.vehicle_y,
                f"no start.vehicle_y: the torch leans (by {text.angle(math.asin(min(1.0, lean)))} "
                f"at the seam start), which fixes θ1 and puts the vehicle at y = "
                f"{text.length(fixed)}; the vehicle is free only with a vertical torch",
            )
        reference = math.atan2(-d[1], -d[0]) + (math.pi if opposite else 0.0)
        slope = math.acos(max(-1.0, min(1.0, -d[2])))
        theta1, phi = torch_angles(FLOAT_OPS, d, reference, -slope if opposite else slope)
    vehicle, radial, height, cos_t3 = wrist_in_arm_plane(FLOAT_OPS, geometry, theta1, phi, p)
    low, high = limits.position_min[0], limits.position_max[0]
    if abs(math.cos(theta1)) < SINGULAR_TOLERANCE or not low <= vehicle <= high:
        return None, _along_y(math.asin(min(1.0, lean)), vehicle, p[0] - bx, low, high)
    if not -1.0 <= cos_t3 <= 1.0:
        reach = (
            f"out of reach: the wrist is {text.length(math.hypot(radial, height))} from J2, "
            f"the arm reaches {text.length(abs(geometry.a2 - geometry.a3))} to "
            f"{text.length(geometry.a2 + geometry.a3)}"
        )
        if lean >= VERTICAL_TOLERANCE:  # the lean fixes θ1 and with it the vehicle
            leaning = math.asin(min(1.0, lean))
            reach += (
                f"; the torch's lean of {text.angle(leaning)} fixes θ1 = {text.angle(theta1)} and "
                f"stands the vehicle at y = {text.length(vehicle)}"
            )
            if leaning < math.radians(2.0):
                reach += (
                    " (a vertical torch leaves the vehicle free: angle tolerances of at least "
                    f"{text.angle(leaning)} let the planner hold it vertical)"
                )
        return None, reach
    elbow = 1.0 if options.elbow == "up" else -1.0
    q = np.array(arm_position_ik(FLOAT_OPS, geometry, theta1, phi, options.theta5, p, elbow))
    q = _into_limits(q, limits.position_min, limits.position_max)
    q[np.abs(q) < 1e-12] = 0.0  # round-off (a start written back into a file reads as 0)
    if abs(math.sin(q[3])) < SINGULAR_TOLERANCE:
        return None, "the elbow is stretched or folded there (sin θ3 = 0)"
    outside = _outside_limits(q, limits.position_min, limits.position_max)
    if outside:
        return None, outside
    return q, ""


def _along_y(lean: float, vehicle: float, offset: float, low: float, high: float) -> str:
    """Why a torch leaning (almost) along the vehicle axis cannot be held off the base axis.

    lean: its angle from vertical [rad]; vehicle: where the vehicle would stand [m];
    offset: the TCP's distance from the base axis along x [m].
    """
    where = (
        "the vehicle would have to stand at y = " + text.length(vehicle)
        if math.isfinite(vehicle) and abs(vehicle) < 1e12
        else "no vehicle position brings it there"
    )
    return (
        f"the torch leans {text.angle(lean)} along the vehicle axis, so the arm plane would "
        f"run along y (θ1 = ±90°), {text.length(abs(offset))} from the TCP: {where} (its "
        f"limits: {low:g} to {high:g} m); off the base axis such a torch is held only with "
        "a work angle (β ≠ 0 turns the arm plane to θ1 = atan2(sin α, −cos α·sin β)), or with "
        "angle tolerances that let the planner lean it where it can"
    )


def _into_limits(q: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Each revolute joint shifted by whole turns into its position limits where it fits."""
    q = q.copy()
    for joint in range(1, 6):
        centre = 0.5 * (low[joint] + high[joint])
        q[joint] += 2 * math.pi * round((centre - q[joint]) / (2 * math.pi))
    return q


def _outside_limits(q: np.ndarray, low: np.ndarray, high: np.ndarray) -> str:
    """Which joint lies outside its position limits, in words, or ""."""
    for joint in range(6):
        if not low[joint] <= q[joint] <= high[joint]:
            return (
                f"{JOINT_NAMES[joint]} = {q[joint]:.6g} would be outside its position limits "
                f"[{low[joint]:.6g}, {high[joint]:.6g}]"
            )
    return ""


def along_seam(problem: Problem, path: SeamPath, q0: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(N, 6) the closed-form configurations at arc lengths s (N,) continuing the start q0.

    θ1 and φ from the torch direction nearest the previous place's (θ1 kept where the
    torch is vertical), θ5 and the elbow of q0; NaN rows where the wrist is out of reach.
    """
    geometry = problem.geometry
    d, p = path.direction(s), path.position(s)
    lean = np.hypot(d[:, 0], d[:, 1])
    if np.all(lean < VERTICAL_TOLERANCE):
        theta1 = np.full(len(s), q0[1])
    else:
        branch = 0.0 if math.sin(q0[2] + q0[3] + q0[4]) >= 0 else math.pi
        azimuth = np.unwrap(np.arctan2(-d[:, 1], -d[:, 0]) + branch)
        theta1 = azimuth + 2 * math.pi * round((q0[1] - azimuth[0]) / (2 * math.pi))
    phi0 = q0[2] + q0[3] + q0[4]
    theta1, phi = torch_angles(ARRAY_OPS, d.T, theta1, np.full(len(s), phi0))
    _, _, _, cos_t3 = wrist_in_arm_plane(ARRAY_OPS, geometry, theta1, phi, p.T)
    elbow = np.sign(q0[3])
    q = np.column_stack(
        arm_position_ik(ARRAY_OPS, geometry, theta1, phi, np.full(len(s), q0[5]), p.T, elbow)
    )
    for joint in (2, 3, 4):
        q[:, joint] = np.unwrap(q[:, joint])
        q[:, joint] += 2 * math.pi * round((q0[joint] - q[0, joint]) / (2 * math.pi))
    q[np.abs(cos_t3) > 1.0] = np.nan
    return q


def _along_seam(problem: Problem, path: SeamPath, q0: np.ndarray) -> tuple[float, str, float]:
    """(the fastest constant speed Eq. 4 allows along the whole seam [m/s], "", the seam's
    length) from q0, or (NaN, where and why the branch stops, how far it gets [m])."""
    s = _places(path)
    q = along_seam(problem, path, q0, s)
    limits = problem.limits
    with np.errstate(invalid="ignore"):
        reasons = (
            (np.isnan(q).any(axis=1), "the wrist leaves the arm's reach"),
            (
                np.abs(np.cos(q[:, 1])) < SINGULAR_TOLERANCE,
                "the arm plane turns along the vehicle axis (cos θ1 = 0)",
            ),
            (np.abs(np.sin(q[:, 3])) < SINGULAR_TOLERANCE, "the elbow stretches (sin θ3 = 0)"),
            (np.any((q < limits.position_min) | (q > limits.position_max), axis=1), ""),
        )
    bad = np.logical_or.reduce([mask for mask, _ in reasons])
    if bad.any():
        k = int(np.argmax(bad))
        why = next(words for mask, words in reasons if mask[k])
        if not why:
            joint = int(np.argmax((q[k] < limits.position_min) | (q[k] > limits.position_max)))
            why = (
                _outside_limits(q[k], limits.position_min, limits.position_max).replace(
                    "would be outside", "leaves"
                )
                or f"{JOINT_NAMES[joint]} leaves its position limits"
            )
        return math.nan, f"{why} at {path.where(float(s[k]))}", float(s[k])
    rates = path_rates_function(problem.geometry, path.orientation).map(len(s))
    per_speed = np.asarray(rates(q.T, path.tangent(s).T, path.direction_rate(s).T, 0.0)).T
    profile = speed_profile(s, s, per_speed, limits.velocity_min, limits.velocity_max)
    return profile.fastest, "", float(path.length)


def _places(path: SeamPath) -> np.ndarray:
    """EQ4_SAMPLES places along the seam, and the ends of a curve's pieces."""
    s = np.linspace(0.0, path.length, EQ4_SAMPLES)
    ends = [v for piece in path.pieces() for v in (piece.start, piece.end)]
    return np.union1d(s, np.clip(ends, 0.0, path.length))
