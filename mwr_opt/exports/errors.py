"""The errors of the controller exports: a bad format, path or servo trajectory, a refused rate."""

from __future__ import annotations

from mwr_opt.errors import MwrError

__all__ = ["ExportError", "RateError"]


class ExportError(MwrError, ValueError):
    """An export cannot be written: unknown format, a path that does not fit the format,
    a solution without servo samples, a problem of another robot, or writing failed."""


class RateError(ExportError):
    """The ``rate`` cannot be exported: out of range, above the servo rate, or its quintic
    replay breaks a limit or moves the arc-on TCP off the servo TCP by more than the threshold.

    Attributes:
        rate_hz: the refused rate [Hz].
        what: the broken bound, e.g. ``"theta3 acceleration"``, ``"arc-on TCP deviation"``,
            ``"servo rate"`` or ``"range"``.
        time_s: where the replay breaks it first [s] (None for a rate out of range).
        suggested_rate_hz: the lowest rate (the servo rate divided by a whole number)
            found to hold, or None when none does (the servo trajectory itself breaks it).
    """

    def __init__(
        self,
        message: str,
        rate_hz: float,
        what: str,
        time_s: float | None = None,
        suggested_rate_hz: float | None = None,
    ) -> None:
        self.rate_hz = rate_hz
        self.what = what
        self.time_s = time_s
        self.suggested_rate_hz = suggested_rate_hz
        super().__init__(message)
