"""`mwr-opt check`: what the model says about a problem before any planning.

:func:`check_problem` gathers the D-H table, the start pose, the linear-motion
rates at the start and the Eq. 4 speed interval along the seam; the report
prints as text or as JSON-ready data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mwr_opt.coordinates import JOINT_NAMES, JOINT_UNITS
from mwr_opt.path import seam_path
from mwr_opt.problem import Problem
from mwr_opt.robot import DHRow, dh_table, fixed_xyz_angles, robot_model
from mwr_opt.screw import SpeedInterval, linear_rates, speed_interval

__all__ = ["CheckReport", "check_problem"]


@dataclass(frozen=True)
class CheckReport:
    """The model's view of a problem at its start configuration.

    tcp_position: (3,) [m]; tcp_angles: fixed X-Y-Z (α, β, γ) [rad];
    start_rates: (6,) [m/s, rad/s] for the seam velocity; interval: feasible
    signed speeds along the seam direction [m/s].
    """

    problem: Problem
    dh: tuple[DHRow, ...]
    tcp_position: np.ndarray
    tcp_angles: np.ndarray
    start_rates: np.ndarray
    interval: SpeedInterval

    @property
    def speed_feasible(self) -> bool:
        """Whether the requested weld speed is inside the Eq. 4 interval at the start."""
        return self.interval.contains(self.problem.seam.speed)

    def to_dict(self) -> dict:
        """Plain JSON-ready data (SI units)."""
        interval = self.interval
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
                "lower": interval.lower,
                "upper": interval.upper,
                "binding_lower": str(interval.binding_lower) if interval.binding_lower else None,
                "binding_upper": str(interval.binding_upper) if interval.binding_upper else None,
            },
            "requested_speed_m_s": self.problem.seam.speed,
            "speed_feasible_at_start": bool(self.speed_feasible),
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
        vx, vy, vz = p.seam.velocity
        lines.append(
            f"seam       v=({vx:+.6g}, {vy:+.6g}, {vz:+.6g}) m/s, "
            f"{p.seam.length * 1e3:.6g} mm in {p.seam.duration:.6g} s"
        )
        lines.append("rates at start (linear motion, θ1 fixed):")
        for name, unit, rate in zip(JOINT_NAMES, JOINT_UNITS, self.start_rates, strict=True):
            lines.append(f"  {name:<7} {rate:+.6e} {unit}/s")
        i = self.interval
        if i.feasible:
            lines.append(
                f"Eq. 4 speed interval along the seam: [{i.lower:+.6g}, {i.upper:+.6g}] m/s  "
                f"(lower end: {i.binding_lower}; upper end: {i.binding_upper})"
            )
        else:
            lines.append(
                f"Eq. 4 speed interval along the seam: empty ({i.binding_lower} excludes zero)"
            )
        verdict = "inside" if self.speed_feasible else "OUTSIDE"
        lines.append(
            f"requested speed {p.seam.speed:.6g} m/s is {verdict} the interval at the start"
        )
        return "\n".join(lines)


def check_problem(problem: Problem) -> CheckReport:
    """Evaluate the model at the problem's start (raises SingularityError if singular)."""
    geometry = problem.geometry
    q = problem.start_q
    pose = robot_model(geometry).tcp_transform(q)
    path = seam_path(problem)
    rates = linear_rates(geometry, q, path.tangent(0.0) * problem.seam.speed)
    interval = speed_interval(
        geometry,
        q,
        path.tangent(0.0),
        problem.limits.velocity_min,
        problem.limits.velocity_max,
    )
    return CheckReport(
        problem=problem,
        dh=dh_table(geometry),
        tcp_position=pose[:3, 3].copy(),
        tcp_angles=fixed_xyz_angles(pose[:3, :3]),
        start_rates=rates,
        interval=interval,
    )
