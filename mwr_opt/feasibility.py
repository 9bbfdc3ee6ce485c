"""Eq. 4 along a whole seam: the feasible weld speed at every step, its binding limits.

At each sample of a path the joint rates are linear in the weld speed,
``q̇_k = s · r_k`` with ``r_k`` the rates per unit speed [rad/m, m/m]. The
velocity box then bounds s at every sample (:func:`mwr_opt.screw.speed_interval`
at one configuration); the seam can be welded at speed s only if s lies inside
every sample's interval. :func:`speed_profile` evaluates this vectorized;
:func:`require_speed` raises :class:`InfeasibleError` naming the limit, the
place along the seam and the fastest speed that would work there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mwr_opt import text
from mwr_opt.coordinates import JOINT_UNITS
from mwr_opt.errors import MwrError

__all__ = [
    "SPEED_TOLERANCE",
    "TIE",
    "InfeasibleError",
    "SpeedProfile",
    "first_minimum",
    "require_speed",
    "speed_profile",
    "velocity_use",
]

TIE = 1e-9
"""Relative difference within which two bounds tie; a tie names the first (lowest index)."""

SPEED_TOLERANCE = 1e-12
"""Relative tolerance of a requested speed at an Eq. 4 bound: on the bound is inside."""


def _with_tie(least: np.ndarray) -> np.ndarray:
    """The largest values (same shape) that tie with ``least``: within TIE of it, relative."""
    finite = np.isfinite(least)
    return np.where(finite, np.where(finite, least, 0.0) * (1 + TIE * np.sign(least)), least)


def first_minimum(values: np.ndarray) -> int:
    """The index of the first of ``values`` (1-D) within :data:`TIE` (relative) of their minimum.

    Where several limits or segments bind alike (θ3 and θ4 at the paper's start,
    ω3 = −ω4), every report names the same one.
    """
    values = np.asarray(values, dtype=float)
    return int(np.argmax(values <= _with_tie(np.asarray(values.min()))))


class InfeasibleError(MwrError):
    """The limits cannot hold the requested weld speed somewhere along the seam.

    Attributes:
        joint: index of the binding joint (order y, θ1..θ5); side: "min" or "max";
        limit: that velocity limit [m/s or rad/s]; s: arc length along the seam [m]
        and t: time [s] where it binds first; fastest: the fastest speed that
        works there [m/s]; requested: the speed asked for [m/s]; fastest_overall:
        the fastest constant speed for the whole seam [m/s]; place: where it binds in
        words (the seam path's :meth:`~mwr_opt.path.SeamPath.where`, e.g. "blend 2 of
        the polyline, s = 0.512 m").
    """

    def __init__(
        self,
        joint: int,
        side: str,
        limit: float,
        s: float,
        t: float,
        fastest: float,
        requested: float,
        fastest_overall: float,
        place: str | None = None,
    ) -> None:
        self.joint, self.side, self.limit = joint, side, float(limit)
        self.s, self.t = float(s), float(t)
        self.fastest, self.requested = float(fastest), float(requested)
        self.fastest_overall = float(fastest_overall)
        unit = JOINT_UNITS[joint]
        self.place = f"s = {text.length(s)} along the seam" if place is None else place
        super().__init__(
            f"infeasible weld speed {text.speed(requested)}: {text.limit_name(joint, side)} = "
            f"{limit:.6g} {unit}/s binds at {self.place} (t = "
            f"{text.duration(t)}), where at most {text.speed(fastest)} is possible; the fastest "
            f"constant speed for the whole seam is {text.speed(fastest_overall)} (lower the "
            "speed or raise that limit)"
        )


@dataclass(frozen=True)
class SpeedProfile:
    """Feasible weld speeds along a seam, one entry per sample.

    arc: (N,) arc length [m]; t: (N,) time at the requested speed [s];
    upper/lower: (N,) the interval of feasible signed speeds [m/s];
    joint_upper, side_upper: (N,) which limit sets the upper end (index, "min"/"max");
    limit_upper: (N,) its value; joint_lower, side_lower, limit_lower: the same for
    the lower end. Where an end is infinite no limit sets it (its joint index is
    then 0 and means nothing). Where a joint must stay at rest but its box
    excludes 0, no speed is feasible: that joint sets both ends (lower = +inf,
    upper = −inf). Ties (bounds within :data:`TIE` of each other, relative) go to the
    lowest joint index, everywhere a binding limit is named.
    """

    arc: np.ndarray
    t: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    joint_upper: np.ndarray
    side_upper: np.ndarray
    limit_upper: np.ndarray
    joint_lower: np.ndarray
    side_lower: np.ndarray
    limit_lower: np.ndarray

    @property
    def fastest(self) -> float:
        """The fastest constant forward speed feasible at every sample [m/s]."""
        return float(self.upper.min())

    def margin(self, speed: float) -> np.ndarray:
        """(N,) relative speed margin ``upper / speed − 1`` at each sample."""
        return self.upper / speed - 1.0


def speed_profile(
    arc: np.ndarray,
    t: np.ndarray,
    rates_per_speed: np.ndarray,
    velocity_min: np.ndarray,
    velocity_max: np.ndarray,
) -> SpeedProfile:
    """Eq. 4 at every sample: rates_per_speed (N, 6) → interval of speeds and binding limits.

    The rates are linear in the speed, q̇ = s·r, so each limit
    ``velocity_min[i] <= s·r_i <= velocity_max[i]`` bounds s from one side (a
    negative rate swaps the sides; a tiny rate gives an infinite bound) or, for
    r_i = 0, holds for every s or none. The interval is the intersection.
    """
    r = np.asarray(rates_per_speed, dtype=float)
    lo = np.broadcast_to(velocity_min, r.shape)
    hi = np.broadcast_to(velocity_max, r.shape)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # tiny rates: ±inf
        upper_each = np.where(r > 0, hi / r, np.where(r < 0, lo / r, np.inf))
        lower_each = np.where(r > 0, lo / r, np.where(r < 0, hi / r, -np.inf))
    # a joint that must not move (r = 0) but whose box excludes zero allows no speed
    blocked = (r == 0) & ((lo > 0) | (hi < 0))
    upper_each = np.where(blocked, -np.inf, upper_each)
    lower_each = np.where(blocked, np.inf, lower_each)
    # the side whose limit a speed-up meets: max for a positive rate, min for a negative one;
    # a blocked joint's limit is the one that excludes zero
    up_side_max = np.where(blocked, lo <= 0, r > 0)
    down_side_max = np.where(blocked, lo <= 0, r < 0)
    rows = np.arange(len(r))
    upper = upper_each.min(axis=1)
    lower = lower_each.max(axis=1)
    upper_joint = np.argmax(upper_each <= _with_tie(upper)[:, None], axis=1)
    lower_joint = np.argmax(lower_each >= -_with_tie(-lower)[:, None], axis=1)
    up_max = up_side_max[rows, upper_joint]
    down_max = down_side_max[rows, lower_joint]
    return SpeedProfile(
        arc=np.asarray(arc, dtype=float),
        t=np.asarray(t, dtype=float),
        lower=lower,
        upper=upper,
        joint_upper=upper_joint,
        side_upper=np.where(up_max, "max", "min"),
        limit_upper=np.where(up_max, hi[rows, upper_joint], lo[rows, upper_joint]),
        joint_lower=lower_joint,
        side_lower=np.where(down_max, "max", "min"),
        limit_lower=np.where(down_max, hi[rows, lower_joint], lo[rows, lower_joint]),
    )


def velocity_use(
    rates: np.ndarray, velocity_min: np.ndarray, velocity_max: np.ndarray
) -> np.ndarray:
    """Each rate over the velocity limit it moves towards, same shape as ``rates``.

    1 at the limit, more past it, 0 at rest; ``inf`` where the limit forbids
    moving that way at all (``velocity_max <= 0`` for a positive rate, or
    ``velocity_min >= 0`` for a negative one). A one-sided box such as
    ``velocity_min = 0`` is therefore no division by zero. A rate short of a
    box that demands motion (``0 < velocity_min``) is not measured: a slower
    weld cannot mend it, and the use is about slowing down.
    """
    r = np.asarray(rates, dtype=float)
    if np.all(np.asarray(velocity_min) < 0) and np.all(np.asarray(velocity_max) > 0):
        with np.errstate(over="ignore"):  # boxes around 0: the larger ratio is the use
            return np.maximum(r / velocity_max, r / velocity_min)
    lo = np.broadcast_to(velocity_min, r.shape)
    hi = np.broadcast_to(velocity_max, r.shape)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # tiny limits: inf
        up = np.where(hi > 0, r / hi, np.inf)
        down = np.where(lo < 0, r / lo, np.inf)
    return np.where(r > 0, up, np.where(r < 0, down, 0.0))


def require_speed(
    profile: SpeedProfile, speed: float, where: Callable[[float], str] | None = None
) -> None:
    """Raise :class:`InfeasibleError` where ``speed`` [m/s] exceeds the profile's upper bound.

    where: the place along the seam in words from s [m] (the path's ``where``).
    """
    short = profile.upper < speed * (1 - SPEED_TOLERANCE)
    if not short.any():
        return
    k = int(np.argmax(short))
    raise InfeasibleError(
        joint=int(profile.joint_upper[k]),
        side=str(profile.side_upper[k]),
        limit=float(profile.limit_upper[k]),
        s=float(profile.arc[k]),
        t=float(profile.t[k]),
        fastest=max(0.0, float(profile.upper[k])),
        requested=speed,
        fastest_overall=max(0.0, profile.fastest),
        place=None if where is None else where(float(profile.arc[k])),
    )
