"""One way to write each quantity for people: reports, messages, figure notes.

Files and the Python API keep SI units (m, rad, s); text goes through these
helpers, so a quantity reads the same in ``mwr-opt plan``, ``check``, the
sweep summary, error messages and figures:

- lengths (positions, errors, places along the seam): the unit that keeps the
  number readable, nm, µm, mm or m, four significant digits (:func:`length`);
- speeds along the seam: mm/s (:func:`speed`);
- durations: s (:func:`duration`);
- angles: degrees (:func:`angle`);
- speed margins: how many times the speed the limits allow, ``175.1×``
  (:func:`times`; the NLP's ``margin`` arrays hold that ratio − 1);
- a velocity limit: ``theta4 velocity_min`` (:func:`limit_name`).
"""

from __future__ import annotations

import math

from mwr_opt.coordinates import JOINT_NAMES

__all__ = [
    "angle",
    "count",
    "duration",
    "interval",
    "length",
    "limit_name",
    "number",
    "seam",
    "speed",
    "times",
]

_LENGTH_UNITS = ((1.0, "m"), (1e-3, "mm"), (1e-6, "µm"), (1e-9, "nm"))


def number(value: float, digits: int = 4) -> str:
    """``value`` with ``digits`` significant digits (no exponent from 1e-4 to 1e6)."""
    if value == 0 or not math.isfinite(value):
        return f"{value:g}"
    if 1e-4 <= abs(value) < 1e6:
        return f"{value:.{digits}g}"
    return f"{value:.{digits - 1}e}"


def length(metres: float) -> str:
    """A length [m] in nm, µm, mm or m, e.g. ``"0.25 mm"``, ``"5.01 µm"``, ``"0.2483 nm"``."""
    if metres == 0 or not math.isfinite(metres) or abs(metres) < 1e-12:
        return f"{number(metres)} m"  # below a picometre: round-off, written as such
    for scale, unit in _LENGTH_UNITS:
        if abs(metres) >= scale:
            return f"{number(metres / scale)} {unit}"
    return f"{number(metres / 1e-9)} nm"


def speed(metres_per_second: float) -> str:
    """A speed along the seam [m/s] in mm/s, e.g. ``"174.8 mm/s"``."""
    return f"{number(metres_per_second * 1e3)} mm/s"


def duration(seconds: float) -> str:
    """A duration [s], e.g. ``"50.03 s"``."""
    return f"{number(seconds, 6 if abs(seconds) >= 1 else 4)} s"


def angle(radians: float) -> str:
    """An angle [rad] in degrees, e.g. ``"0.05730°"``."""
    return f"{number(math.degrees(radians))}°"


def times(ratio: float) -> str:
    """How many times a speed the limits allow, e.g. ``"175.1×"``."""
    return f"{number(ratio)}×"


def limit_name(joint: int, side: str) -> str:
    """A velocity limit, e.g. ``"theta4 velocity_min"``; side ``"min"`` or ``"max"``."""
    return f"{JOINT_NAMES[joint]} velocity_{side}"


def interval(lower: float, upper: float) -> str:
    """An interval of signed speeds [m/s], e.g. ``"[-175, +175] mm/s"``."""
    return f"[{_signed(lower * 1e3)}, {_signed(upper * 1e3)}] mm/s"


def _signed(value: float) -> str:
    return "+" + number(value) if value >= 0 else number(value)


def seam(velocity: object, length_m: float, duration_s: float) -> str:
    """A seam of the paper form: ``"velocity (+1, +0, +0) mm/s, length 50 mm, duration 50 s"``."""
    components = ", ".join(_signed(float(v) * 1e3) for v in velocity)  # type: ignore[attr-defined]
    return (
        f"velocity ({components}) mm/s, length {length(length_m)}, duration {duration(duration_s)}"
    )


def count(number_of: int, noun: str) -> str:
    """``"1 IK correction"``, ``"3 IK corrections"``."""
    return f"{number_of} {noun}{'' if number_of == 1 else 's'}"
