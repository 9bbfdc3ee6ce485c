"""A weaving offset across a seam: w(s) = A · f(s / λ), by arc length s along the seam [m].

A woven seam follows p(s) + w(s)·y_s(s); this module knows only the offset w, a
periodic function of s with period λ (``wavelength``) and half width A
(``amplitude``). s may be negative (a run-in before the seam start): the pattern
continues. s = 0 is an upward zero crossing of every pattern. Patterns, u = s/λ:

- ``"sine"``: f(u) = sin 2πu.
- ``"triangle"``: the zigzag through 0, +1, 0, −1 at u = 0, ¼, ½, ¾.
- ``"trapezoid"``: f = clip(triangle / (1 − 2h), −1, 1), h = ``edge_hold``: each
  period holds at +1 and at −1 for a fraction h of it.

The sharp triangle and trapezoid have corners, where the slope w' jumps (no path
of finite jerk follows them). Each corner (slopes k1 → k2 at s_c) is rounded by
turning the slope smoothly over the window [s_c − δ, s_c + δ]:

    w'(s) = k1 + (k2 − k1)·S(t),  t = (s − s_c + δ) / (2δ),  S(t) = 3t² − 2t³,

integrated in closed form (∫S dt = t³ − t⁴/2). The offset is C2: w'' = (k2 − k1)·S'(t)/(2δ)
is continuous and 0 at the window's edges (w''' jumps there, finite). The
rounded path cuts the corner by (k2 − k1)·δ·3/16 at s_c, its largest departure
from the sharp pattern, and rejoins the sharp pattern exactly at s_c ± δ;
δ = ``corner_tolerance`` / (3/16 · |k2 − k1|) makes that departure the tolerance.
Outside the windows the offset is the sharp pattern (to round-off). Windows of
neighbouring corners must not overlap.

Inputs that cannot make a weave raise :class:`WeaveError` (which entry, what, and
what would fix it); arc lengths that are not finite numbers raise
:class:`~mwr_opt.errors.InputError`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mwr_opt import text
from mwr_opt.errors import InputError

__all__ = ["PATTERNS", "Weave", "WeaveError", "measured"]

PATTERNS = ("sine", "triangle", "trapezoid")
"""The weave patterns, by their ``pattern`` names."""

_CUT = 3.0 / 16.0
"""How far a rounded corner cuts inside the sharp one, per unit slope change and window δ."""


class WeaveError(ValueError):
    """A weave cannot be built from these entries: what, and what would fix it.

    Not an :class:`~mwr_opt.errors.MwrError`: a problem loader turns it into a
    :class:`~mwr_opt.errors.ProblemError` naming the key.

    Attributes:
        key: the entry it concerns, e.g. ``"weave.corner_tolerance"``.
        value: the value given.
        reason: what is wrong and what would fix it (the message after ``key = value: ``).
    """

    def __init__(self, key: str, value: object, message: str) -> None:
        super().__init__(f"{key} = {value!r}: {message}")
        self.key = key
        self.value = value
        self.reason = message


class _Corners(NamedTuple):
    """The sharp pattern's corners in one period, in the phase u = s/λ and in units of A.

    Attributes:
        phase: (K,) where the corners are, in [0, 1).
        value: (K,) f at each corner.
        slope_before: (K,) df/du just before each corner.
        turn: (K,) the jump of df/du at each corner (after − before).
        nodes: (K + 2,) 0, the corners, 1: where f is linear in between.
        node_values: (K + 2,) f at the nodes.
        slopes: (K + 1,) df/du between consecutive nodes.
    """

    phase: np.ndarray
    value: np.ndarray
    slope_before: np.ndarray
    turn: np.ndarray
    nodes: np.ndarray
    node_values: np.ndarray
    slopes: np.ndarray


def _corners(pattern: str, edge_hold: float) -> _Corners:
    """The corners of the sharp triangle, or of the trapezoid with this edge hold
    (at edge_hold = 0 the trapezoid is the triangle: its corner pairs merge)."""
    if pattern == "triangle" or edge_hold == 0:
        phase, value, slopes = [0.25, 0.75], [1.0, -1.0], [4.0, -4.0, 4.0]
    else:
        half, ramp = 0.5 * edge_hold, 4.0 / (1.0 - 2.0 * edge_hold)
        phase = [0.25 - half, 0.25 + half, 0.75 - half, 0.75 + half]
        value, slopes = [1.0, 1.0, -1.0, -1.0], [ramp, 0.0, -ramp, 0.0, ramp]
    slope = np.array(slopes)
    return _Corners(
        phase=np.array(phase),
        value=np.array(value),
        slope_before=slope[:-1],
        turn=np.diff(slope),
        nodes=np.array([0.0, *phase, 1.0]),
        node_values=np.array([0.0, *value, 0.0]),
        slopes=slope,
    )


@dataclass(frozen=True)
class Weave:
    """A weaving offset w(s) [m] across a seam, by arc length s [m] (see the module docstring).

    Attributes:
        pattern: one of :data:`PATTERNS`.
        amplitude: A, the half width [m] > 0.
        wavelength: λ, the travel per period [m] > 0.
        edge_hold: trapezoid only: the fraction of each period held at each edge, in [0, 0.5).
        corner_tolerance: triangle and trapezoid: how far the rounded corners may
            depart from the sharp pattern [m] > 0; they depart by exactly this much.

    Every method takes s as a number or an array of any shape and returns an
    array of that shape.

    Raises:
        WeaveError: an entry out of range, an unknown pattern, or a corner
            tolerance so large that neighbouring corners' windows overlap.
    """

    pattern: str
    amplitude: float
    wavelength: float
    edge_hold: float = 0.2
    corner_tolerance: float = 1e-4

    def __post_init__(self) -> None:
        if not isinstance(self.pattern, str) or self.pattern not in PATTERNS:
            raise WeaveError(
                "weave.pattern", self.pattern, f"expected one of {', '.join(PATTERNS)}"
            )
        for name in ("amplitude", "wavelength", "corner_tolerance"):
            value = _number(name, getattr(self, name))
            if not value > 0:
                raise WeaveError(f"weave.{name}", getattr(self, name), "expected a length > 0 [m]")
            object.__setattr__(self, name, value)
        edge_hold = _number("edge_hold", self.edge_hold)
        if not 0 <= edge_hold < 0.5:
            raise WeaveError(
                "weave.edge_hold",
                self.edge_hold,
                "expected the fraction of each period held at each edge, in [0, 0.5) "
                "(0 makes the triangle)",
            )
        object.__setattr__(self, "edge_hold", edge_hold)
        if self.pattern != "sine":
            self._check_windows()

    @property
    def frequency_per_metre(self) -> float:
        """Periods per metre of travel, 1/λ [1/m]."""
        return 1.0 / self.wavelength

    def corner_window(self) -> float:
        """δ [m]: each corner is rounded over [s_c − δ, s_c + δ] (0 for the sine)."""
        if self.pattern == "sine":
            return 0.0
        return self._window() * self.wavelength

    def corners(self, low: float, high: float) -> np.ndarray:
        """(M,) the arc lengths [m] of the sharp pattern's corners in [low, high], ascending
        (none for the sine)."""
        for name, value in (("low", low), ("high", high)):
            if not (isinstance(value, numbers.Real) and math.isfinite(value)):
                raise InputError(name, value, "a finite arc length [m]")
        if self.pattern == "sine" or low > high:
            return np.zeros(0)
        phase = _corners(self.pattern, self.edge_hold).phase
        first = math.floor(low / self.wavelength) - 1
        periods = np.arange(first, math.ceil(high / self.wavelength) + 1, dtype=float)
        found = ((periods[:, None] + phase) * self.wavelength).ravel()
        return found[(found >= low) & (found <= high)]

    def offset(self, s: np.ndarray | float) -> np.ndarray:
        """w(s) [m] at arc lengths s [m]."""
        phase = self._phase(s)
        if self.pattern == "sine":
            return self.amplitude * np.sin(2.0 * np.pi * phase)
        corners = _corners(self.pattern, self.edge_hold)
        f = np.interp(phase, corners.nodes, corners.node_values)
        window = self._window()
        for k in range(len(corners.phase)):
            d, t, inside = _local(phase, corners.phase[k], window)
            rounded = (
                corners.value[k]
                + corners.slope_before[k] * d
                + corners.turn[k] * 2.0 * window * t * t * t * (1.0 - 0.5 * t)
            )
            f = np.where(inside, rounded, f)
        return self.amplitude * f

    def offset_rate(self, s: np.ndarray | float) -> np.ndarray:
        """w'(s) = dw/ds [m/m] at arc lengths s [m]."""
        phase = self._phase(s)
        scale = self.amplitude / self.wavelength
        if self.pattern == "sine":
            return scale * 2.0 * np.pi * np.cos(2.0 * np.pi * phase)
        corners = _corners(self.pattern, self.edge_hold)
        piece = np.searchsorted(corners.nodes, phase, side="right") - 1
        slope = corners.slopes[np.clip(piece, 0, len(corners.slopes) - 1)]
        window = self._window()
        for k in range(len(corners.phase)):
            _, t, inside = _local(phase, corners.phase[k], window)
            rounded = corners.slope_before[k] + corners.turn[k] * t * t * (3.0 - 2.0 * t)
            slope = np.where(inside, rounded, slope)
        return scale * slope

    def offset_curvature(self, s: np.ndarray | float) -> np.ndarray:
        """w''(s) [1/m] at arc lengths s [m] (0 on the sharp pattern's straight pieces)."""
        phase = self._phase(s)
        scale = self.amplitude / self.wavelength**2
        if self.pattern == "sine":
            return -scale * (2.0 * np.pi) ** 2 * np.sin(2.0 * np.pi * phase)
        corners = _corners(self.pattern, self.edge_hold)
        window = self._window()
        bend = np.zeros_like(phase)
        for k in range(len(corners.phase)):
            _, t, inside = _local(phase, corners.phase[k], window)
            bend = np.where(inside, corners.turn[k] * 3.0 * t * (1.0 - t) / window, bend)
        return scale * bend

    def _phase(self, s: np.ndarray | float) -> np.ndarray:
        """u − floor(u), u = s/λ: where in its period each s lies, in [0, 1]."""
        try:
            values = np.asarray(s, dtype=float)
        except (TypeError, ValueError):
            raise InputError("s", s, "arc lengths [m]: a number or an array of numbers") from None
        if not np.isfinite(values).all():
            bad = values[~np.isfinite(values)]
            raise InputError("s", s, "finite arc lengths [m]", given=f"s = {float(bad.flat[0])!r}")
        u = values / self.wavelength
        return u - np.floor(u)

    def _window(self) -> float:
        """δ/λ: the half width of each corner's window in the phase u."""
        turn = float(np.abs(_corners(self.pattern, self.edge_hold).turn[0]))
        return self.corner_tolerance / (_CUT * turn * self.amplitude)

    def _check_windows(self) -> None:
        """WeaveError unless each corner's window ends before the next corner's begins."""
        corners = _corners(self.pattern, self.edge_hold)
        gap = float(np.diff(np.r_[corners.phase, corners.phase[0] + 1.0]).min())
        turn = float(np.abs(corners.turn[0]))
        largest = _CUT * turn * self.amplitude * 0.5 * gap  # windows 2δ wide fill the gap
        if self.corner_tolerance <= largest * (1.0 + 1e-9):
            return
        trapezoid = len(corners.phase) == 4
        shape = f"the trapezoid (edge_hold {self.edge_hold:g})" if trapezoid else "the triangle"
        longer = ", or an edge_hold closer to 0.25" if trapezoid and self.edge_hold < 0.25 else ""
        raise WeaveError(
            "weave.corner_tolerance",
            self.corner_tolerance,
            f"expected a corner_tolerance of at most {text.length(_down(largest))} (it grows "
            f"with the amplitude){longer}: neighbouring corners of {shape} are "
            f"{text.length(gap * self.wavelength)} apart and rounding each by "
            f"{text.length(self.corner_tolerance)} takes a window "
            f"{text.length(2.0 * self._window() * self.wavelength)} wide, so the windows overlap",
        )


def measured(s: np.ndarray, w: np.ndarray) -> tuple[float, float]:
    """(amplitude [m], wavelength [m]) measured from samples of an offset w at arc lengths s:
    the amplitude as half the peak-to-peak over whole periods, the wavelength from the
    spacing of the upward zero crossings (linear interpolation between samples), averaged.

    Args:
        s: (N,) increasing arc lengths [m].
        w: (N,) the offset at s [m], with at least two upward zero crossings (one
            whole period). An upward crossing is a step from w < 0 to w ≥ 0.

    Raises:
        InputError: shapes differ, values are not finite, s does not increase, or
            w has fewer than two upward zero crossings.
    """
    s = _samples("s", s)
    w = _samples("w", w)
    if s.shape != w.shape:
        raise InputError("w", w, f"an array of shape {s.shape}, like s", given=f"shape {w.shape}")
    if not (np.diff(s) > 0).all():
        raise InputError("s", s, "increasing arc lengths [m]", given="s not increasing")
    up = np.flatnonzero((w[:-1] < 0) & (w[1:] >= 0))
    if len(up) < 2:
        raise InputError(
            "w",
            w,
            "an offset over at least one whole period (two upward zero crossings)",
            given=f"{text.count(len(up), 'upward zero crossing')}",
        )
    before, after = w[up], w[up + 1]
    crossings = s[up] + (s[up + 1] - s[up]) * (-before / (after - before))
    whole = w[up[0] + 1 : up[-1] + 1]
    amplitude = 0.5 * float(whole.max() - whole.min())
    wavelength = float(crossings[-1] - crossings[0]) / (len(crossings) - 1)
    return amplitude, wavelength


def _local(phase: np.ndarray, corner: float, window: float) -> tuple[np.ndarray, ...]:
    """(d, t, inside) for a corner at phase ``corner`` with window half width ``window``
    (both in u): d = u − corner in [−½, ½] (the nearest such corner), t = (d + window) /
    (2 window), inside = 0 ≤ t ≤ 1."""
    d = phase - corner
    d = d - np.rint(d)
    return d, (d + window) / (2.0 * window), np.abs(d) <= window


def _number(name: str, value: object) -> float:
    """``value`` as a float, or a WeaveError for weave.<name> unless it is a finite real number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise WeaveError(f"weave.{name}", value, "expected a number")
    if not math.isfinite(value):
        raise WeaveError(f"weave.{name}", value, "expected a finite number")
    return float(value)


def _samples(name: str, values: object) -> np.ndarray:
    """``values`` as a 1-D float array of finite numbers, or an InputError."""
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, values, "an array of numbers") from None
    if array.ndim != 1 or len(array) < 2:
        raise InputError(
            name, values, "an array of shape (N,), N ≥ 2", given=f"shape {array.shape}"
        )
    if not np.isfinite(array).all():
        raise InputError(name, values, "finite numbers")
    return array


def _down(value: float, digits: int = 4) -> float:
    """``value`` > 0 rounded down to ``digits`` significant digits (a bound that still holds,
    within the 1e-9 the window check allows)."""
    scale = 10.0 ** (math.floor(math.log10(value)) - digits + 1)
    return math.floor(value / scale * (1 + 1e-12)) * scale
