"""`mwr-opt check`: what the model says about a problem before any planning.

:func:`check_problem` gathers the model at the start (the D-H table, the start
pose, the linear-motion rates and the Eq. 4 speed interval there) and judges
the whole seam: the reference path (the hybrid step loop with the velocity
limits off, :func:`mwr_opt.strategies.reference.reference_path`) says whether
and where the seam leaves the workspace (out of reach, a singularity, a
position limit), and Eq. 4 along it the interval of constant weld speeds every
sample allows, the limits that set its ends and, when the requested speed
falls outside it, where it does first. The report prints as text or as strict
JSON-ready data (no NaN or infinity: an unbounded or absent number is None).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mwr_opt import text
from mwr_opt.coordinates import JOINT_NAMES, JOINT_UNITS
from mwr_opt.errors import InputError
from mwr_opt.feasibility import SPEED_TOLERANCE, SpeedProfile, first_minimum
from mwr_opt.path import SeamPath, seam_path
from mwr_opt.problem import Problem
from mwr_opt.robot import DHRow, dh_table, fixed_xyz_angles, robot_model
from mwr_opt.screw import Binding, SpeedInterval, linear_rates, speed_interval
from mwr_opt.solution import PlanStatus
from mwr_opt.strategies.reference import reference_path

__all__ = ["CheckReport", "SeamBinding", "SeamInterval", "check_problem"]


@dataclass(frozen=True)
class SeamBinding(Binding):
    """A velocity limit that bounds the weld speed at one place along the seam.

    joint, side, limit: the limit (see :class:`~mwr_opt.screw.Binding`); s: arc
    length along the seam [m] and t: time at the requested speed [s] of the
    reference sample; speed: the bound the limit sets there [m/s] (the fastest
    speed there for an upper end, the slowest for a lower end; ∓inf where no
    speed at all is feasible there).
    """

    s: float
    t: float
    speed: float


@dataclass(frozen=True)
class SeamInterval:
    """Eq. 4 along the whole seam: the constant signed speeds every reference sample allows.

    lower, upper: the interval's ends [m/s], the largest lower and the smallest
    upper bound over the samples (``lower > upper``: no constant speed works);
    binding_lower, binding_upper: the limit and the place that set each end
    (None for an end no limit sets, which is then infinite).
    """

    lower: float
    upper: float
    binding_lower: SeamBinding | None
    binding_upper: SeamBinding | None

    @property
    def empty(self) -> bool:
        """Whether no constant speed (not even 0) satisfies every limit along the seam."""
        return bool(self.lower > self.upper)


@dataclass(frozen=True)
class CheckReport:
    """The model's view of a problem: at its start, and along the whole seam.

    At the start: tcp_position (3,) [m]; tcp_angles: fixed X-Y-Z (α, β, γ)
    [rad]; start_rates: (6,) [m/s, rad/s] for the seam velocity; interval: the
    Eq. 4 signed speeds along the seam direction at the start [m/s].

    Along the seam: path: the seam; status and message: the reference path's
    (``COMPLETE`` and ``""``, or where and why the seam leaves the workspace:
    ``UNREACHABLE``, ``SINGULARITY`` or ``POSITION_LIMIT``); reached_m: the arc
    length of the last reference sample inside the workspace [m]; samples: the
    reference's sample count; profile: Eq. 4 at every sample (None when the
    seam leaves the workspace); seam_interval: its intersection (None likewise);
    speed_violation: the first sample whose Eq. 4 interval does not hold the
    requested speed, and the limit that bounds it there (None when every sample
    holds it, or the seam leaves the workspace).
    """

    problem: Problem
    dh: tuple[DHRow, ...]
    tcp_position: np.ndarray
    tcp_angles: np.ndarray
    start_rates: np.ndarray
    interval: SpeedInterval
    path: SeamPath = field(repr=False)
    status: PlanStatus
    message: str
    reached_m: float
    samples: int
    profile: SpeedProfile | None = field(repr=False)
    seam_interval: SeamInterval | None
    speed_violation: SeamBinding | None

    @property
    def reachable(self) -> bool:
        """Whether the whole seam lies in the workspace (reach, no singularity, position limits)."""
        return self.status is PlanStatus.COMPLETE

    @property
    def fastest_speed_m_s(self) -> float | None:
        """The fastest constant forward weld speed feasible along the whole seam [m/s].

        None when the seam leaves the workspace or no constant forward speed is
        feasible along it; ``inf`` if no limit bounds it.
        """
        interval = self.seam_interval
        if interval is None or interval.empty or not interval.upper > 0:
            return None
        return interval.upper

    @property
    def feasible(self) -> bool:
        """Whether the requested weld speed is feasible along the whole seam: every sample
        is in the workspace and its Eq. 4 interval holds the speed."""
        return self.reachable and self.speed_violation is None

    @property
    def speed_feasible(self) -> bool:
        """The same as :attr:`feasible`: the requested speed along the whole seam."""
        return self.feasible

    @property
    def speed_feasible_at_start(self) -> bool:
        """Whether the requested weld speed is inside the Eq. 4 interval at the start."""
        return self.interval.contains(self.problem.seam.speed)

    def to_dict(self) -> dict:
        """Plain, strict JSON-ready data (SI units; ``json.dumps(..., allow_nan=False)`` works).

        Every number is finite or None. None (JSON null) means the number does not
        exist: an interval end no limit bounds (its binding is None too), both ends
        of an empty interval (``empty`` is true; the bindings say which limit excludes
        every speed), the Eq. 4 results of a seam that leaves the workspace
        (``seam.reachable`` is false), or ``seam.fastest_speed_m_s`` when no constant
        forward speed is feasible. Keys: ``speed_interval_m_s`` and
        ``speed_feasible_at_start`` are about the start; ``seam`` is the whole seam
        (``status``, ``reachable``, ``message``, ``reached_m``, ``samples``,
        ``speed_interval_m_s`` with the bindings' joint, side, limit, ``s_m``, ``t_s``
        and ``speed_m_s``, ``fastest_speed_m_s``, ``speed_violation``); ``feasible``:
        the requested speed along the whole seam (the exit code of ``mwr-opt check``).
        """
        interval = self.interval
        seam = self.seam_interval
        return {
            "problem": self.problem.name,
            "source": self.problem.source,
            "dh_convention": "classic (distal): Rz(theta) Tz(d) Tx(a) Rx(alpha)",
            "dh_table": [
                {
                    "joint": r.joint,
                    "kind": r.kind,
                    "theta_offset": r.theta_offset,
                    "d": r.d,
                    "a": r.a,
                    "alpha": r.alpha,
                }
                for r in self.dh
            ],
            "start_q": self.problem.start_q.tolist(),
            "tcp_position_m": self.tcp_position.tolist(),
            "tcp_fixed_xyz_rad": self.tcp_angles.tolist(),
            "seam_velocity_m_s": self.problem.seam.velocity.tolist(),
            "start_rates": dict(zip(JOINT_NAMES, self.start_rates.tolist(), strict=True)),
            "speed_interval_m_s": {
                "lower": _finite(interval.lower),
                "upper": _finite(interval.upper),
                "empty": not interval.feasible,
                "binding_lower": str(interval.binding_lower) if interval.binding_lower else None,
                "binding_upper": str(interval.binding_upper) if interval.binding_upper else None,
            },
            "requested_speed_m_s": self.problem.seam.speed,
            "speed_feasible_at_start": bool(self.speed_feasible_at_start),
            "seam": {
                "length_m": self.path.length,
                "status": self.status.value,
                "reachable": self.reachable,
                "message": self.message or None,
                "reached_m": self.reached_m,
                "samples": self.samples,
                "speed_interval_m_s": None
                if seam is None
                else {
                    "lower": _finite(seam.lower),
                    "upper": _finite(seam.upper),
                    "empty": seam.empty,
                    "binding_lower": _binding_dict(seam.binding_lower),
                    "binding_upper": _binding_dict(seam.binding_upper),
                },
                "fastest_speed_m_s": _finite(self.fastest_speed_m_s),
                "speed_violation": _binding_dict(self.speed_violation),
            },
            "feasible": self.feasible,
        }

    def to_text(self) -> str:
        """A short human-readable summary."""
        p = self.problem
        lines = [f"problem   {p.name}  ({p.source})"]
        lines.append("D-H table (classic: Rz(θ)·Tz(d)·Tx(a)·Rx(α); base Rx(−90°) at base_offset)")
        lines.append("  joint   kind  θ offset [rad]    d [m]     a [m]   α [rad]")
        for r in self.dh:
            lines.append(
                f"  {r.joint:<7} {r.kind:^4}  {r.theta_offset:>+12.6f}  {r.d:>8.4f}  "
                f"{r.a:>8.4f}  {r.alpha:>+8.4f}"
            )
        x, y, z = self.tcp_position
        a, b, c = np.degrees(self.tcp_angles) + 0.0  # no negative zeros
        lines.append(
            f"start TCP  x={x:+.6f} y={y:+.6f} z={z:+.6f} m   α={a:+.3f}° β={b:+.3f}° γ={c:+.3f}°"
        )
        lines.append(f"seam       {text.seam(p.seam.velocity, p.seam.length, p.seam.duration)}")
        lines.append("rates at the start (linear motion, θ1 fixed):")
        for name, unit, rate in zip(JOINT_NAMES, JOINT_UNITS, self.start_rates, strict=True):
            lines.append(f"  {name:<7} {rate:+.6e} {unit}/s")
        i = self.interval
        if i.feasible:
            lines.append(
                f"Eq. 4 speed interval at the start: {text.interval(i.lower, i.upper)}  "
                f"(lower end: {i.binding_lower}; upper end: {i.binding_upper})"
            )
        else:
            lines.append(
                f"Eq. 4 speed interval at the start: empty ({i.binding_lower} excludes zero)"
            )
        verdict = "inside" if self.speed_feasible_at_start else "OUTSIDE"
        lines.append(
            f"requested speed {text.speed(p.seam.speed)} is {verdict} the interval at the start"
        )
        lines.extend(self._seam_lines())
        return "\n".join(lines)

    def _seam_lines(self) -> list[str]:
        """The text about the whole seam: reach, Eq. 4 along it, the verdict."""
        p, where = self.problem, self.path.where
        lines = [
            f"along the seam (reference path: hybrid steps every {p.planner.step:.6g} s, "
            f"velocity limits off; {self.samples} samples)"
        ]
        if not self.reachable:
            what = self.status.value.replace("_", " ")
            lines.append(f"  leaves the workspace ({what}): {self.message}")
            lines.append(
                f"  inside it up to {where(self.reached_m)} of {text.length(self.path.length)}; "
                "Eq. 4 along the seam not evaluated"
            )
            lines.append(f"verdict   NOT feasible: the seam leaves the workspace ({what})")
            return lines
        lines.append(f"  reachable along the whole seam ({text.length(self.path.length)})")
        seam = self.seam_interval
        if seam is not None and seam.empty:
            lines.append(
                "  Eq. 4 speed interval along the seam: empty, no constant speed works (lower "
                f"end: {_placed(seam.binding_lower, where)}; upper end: "
                f"{_placed(seam.binding_upper, where)})"
            )
        elif seam is not None:
            lines.append(
                f"  Eq. 4 speed interval along the seam: {text.interval(seam.lower, seam.upper)}  "
                f"(lower end: {seam.binding_lower or 'no limit'}; "
                f"upper end: {seam.binding_upper or 'no limit'})"
            )
        fastest = self.fastest_speed_m_s
        if fastest is None:
            lines.append("  fastest constant speed along the seam: none (no forward speed works)")
        elif seam is None or seam.binding_upper is None:
            lines.append("  fastest constant speed along the seam: unbounded (no limit binds)")
        else:
            binding = seam.binding_upper
            lines.append(
                f"  fastest constant speed along the seam: {text.speed(fastest)} "
                f"({binding} binds at {where(binding.s)})"
            )
        violation = self.speed_violation
        speed = p.seam.speed
        if violation is None:
            lines.append(f"verdict   feasible: {text.speed(speed)} holds along the whole seam")
            return lines
        if not math.isfinite(violation.speed):
            there = f"no speed is feasible there ({violation} excludes zero)"
        elif violation.speed < speed:
            there = f"{violation} allows at most {text.speed(violation.speed)} there"
        else:
            there = f"{violation} needs at least {text.speed(violation.speed)} there"
        lines.append(
            f"  the requested {text.speed(speed)} leaves the Eq. 4 interval first at "
            f"{where(violation.s)} (t = {text.duration(violation.t)}): {there}"
        )
        lines.append(
            f"verdict   NOT feasible: {text.speed(speed)} does not hold along the whole seam"
        )
        return lines


def check_problem(problem: Problem) -> CheckReport:
    """The model at the problem's start, and the reference path with Eq. 4 along its seam.

    Raises:
        InputError: problem is not a :class:`~mwr_opt.problem.Problem`.
        SingularityError: the start is singular.
        ProblemError: the reference path would take more than
            :data:`~mwr_opt.strategies.common.MAX_STEPS` steps (``planner.step`` or
            ``planner.max_step_angle`` too small for the seam).
    """
    if not isinstance(problem, Problem):
        raise InputError(
            "problem",
            problem,
            "a mwr_opt.problem.Problem (from load_problem)",
            type(problem).__name__,
        )
    geometry = problem.geometry
    q = problem.start_q
    pose = robot_model(geometry).tcp_transform(q)
    path = seam_path(problem)
    speed = problem.seam.speed
    rates = linear_rates(geometry, q, path.tangent(0.0) * speed)
    interval = speed_interval(
        geometry,
        q,
        path.tangent(0.0),
        problem.limits.velocity_min,
        problem.limits.velocity_max,
    )
    reference = reference_path(problem, path, speed)
    tracked, profile = reference.tracked, reference.profile
    seam = None if profile is None else _seam_interval(profile)
    violation = None if profile is None else _speed_violation(profile, speed)
    return CheckReport(
        problem=problem,
        dh=dh_table(geometry),
        tcp_position=pose[:3, 3].copy(),
        tcp_angles=fixed_xyz_angles(pose[:3, :3]),
        start_rates=rates,
        interval=interval,
        path=path,
        status=tracked.status,
        message=tracked.message,
        reached_m=float(reference.arc[-1]),
        samples=len(reference.arc),
        profile=profile,
        seam_interval=seam,
        speed_violation=violation,
    )


def _seam_interval(profile: SpeedProfile) -> SeamInterval:
    """The intersection of the profile's intervals and the limits and places that set its ends."""
    k_upper = first_minimum(profile.upper)
    k_lower = first_minimum(-profile.lower)
    upper, lower = float(profile.upper[k_upper]), float(profile.lower[k_lower])
    empty = lower > upper
    return SeamInterval(
        lower=lower,
        upper=upper,
        binding_lower=None
        if math.isinf(lower) and not empty
        else _binding(profile, k_lower, "lower"),
        binding_upper=None
        if math.isinf(upper) and not empty
        else _binding(profile, k_upper, "upper"),
    )


def _speed_violation(profile: SpeedProfile, speed: float) -> SeamBinding | None:
    """The first sample whose interval does not hold ``speed`` [m/s], bound by which limit."""
    above = profile.upper < speed * (1 - SPEED_TOLERANCE)
    below = profile.lower > speed * (1 + SPEED_TOLERANCE)
    outside = above | below
    if not outside.any():
        return None
    k = int(np.argmax(outside))
    return _binding(profile, k, "upper" if above[k] else "lower")


def _binding(profile: SpeedProfile, k: int, end: str) -> SeamBinding:
    """The limit that sets the ``end`` ("upper" or "lower") of sample k's interval."""
    if end == "upper":
        joint, side, limit = profile.joint_upper, profile.side_upper, profile.limit_upper
        speed = profile.upper
    else:
        joint, side, limit = profile.joint_lower, profile.side_lower, profile.limit_lower
        speed = profile.lower
    return SeamBinding(
        joint=int(joint[k]),
        side=str(side[k]),
        limit=float(limit[k]),
        s=float(profile.arc[k]),
        t=float(profile.t[k]),
        speed=float(speed[k]),
    )


def _placed(binding: SeamBinding | None, where: Callable[[float], str]) -> str:
    """``"theta1 velocity_min = 0.1 at s = 0 m along the seam"``, or ``"no limit"``."""
    return "no limit" if binding is None else f"{binding} at {where(binding.s)}"


def _finite(value: float | None) -> float | None:
    """``value`` when it is a finite number, else None (strict JSON has no NaN or infinity)."""
    return value if value is not None and math.isfinite(value) else None


def _binding_dict(binding: SeamBinding | None) -> dict | None:
    if binding is None:
        return None
    return {
        "joint": binding.name,
        "side": binding.side,
        "limit": binding.limit,
        "s_m": binding.s,
        "t_s": binding.t,
        "speed_m_s": _finite(binding.speed),
    }
