"""The exceptions mwr-opt raises for problems a caller can cause or fix.

Every error derives from :class:`MwrError`. Messages say what went wrong,
where (file, key, step, joint) and what would fix it; the attributes keep the
data a caller needs to react programmatically.
"""

from __future__ import annotations

import reprlib
import signal
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from types import FrameType

    import numpy as np

__all__ = [
    "InputError",
    "MwrError",
    "OptionError",
    "ProblemError",
    "SingularityError",
    "interrupts_kept",
]


class MwrError(Exception):
    """Base class of every error mwr-opt raises on purpose."""


class InputError(MwrError, ValueError):
    """An argument of a public function has the wrong type, shape or value.

    Attributes:
        argument: the argument's name, e.g. ``"q"`` or ``"rotation"``.
        value: the value passed.
        expected: what would be accepted, e.g. ``"an array of shape (6,) of finite numbers"``.
        given: what was passed, as the message shows it (a shape, a type or a short repr).
    """

    def __init__(
        self, argument: str, value: object, expected: str, given: str | None = None
    ) -> None:
        self.argument = argument
        self.value = value
        self.expected = expected
        self.given = _short_repr(value) if given is None else given
        super().__init__(f"argument {argument}: expected {expected}, got {self.given}")


class OptionError(MwrError, ValueError):
    """A command-line option or setting does not apply to what was asked (it is never
    silently ignored); the message says why and what to do instead."""


class ProblemError(MwrError, ValueError):
    """A problem definition (file or mapping) is invalid.

    Attributes:
        source: the file the problem came from, or ``"<mapping>"``.
        key: dotted key path of the bad entry, e.g. ``"limits.velocity[3]"``.
        value: the offending value (``None`` when a key is missing).
        expected: what would be accepted instead.
    """

    def __init__(self, source: str, key: str, value: object, expected: str) -> None:
        self.source = source
        self.key = key
        self.value = value
        self.expected = expected
        shown = _short_repr(value)
        super().__init__(f"{source}: {key} = {shown}: expected {expected}")


class SingularityError(MwrError, ArithmeticError):
    """The linear-motion model is singular at this configuration.

    Attributes:
        kind: which singularity, ``"cos_theta1"`` or ``"sin_theta3"``.
        q: (6,) configuration [m, rad] in the order (y, θ1..θ5).
        measure: the value of |cos θ1| or |sin θ3| found.
        tolerance: the threshold below which the model counts as singular.
    """

    def __init__(
        self, kind: str, q: Sequence[float] | np.ndarray, measure: float, tolerance: float
    ) -> None:
        import numpy as np  # here: mwr_opt.cli imports this module before its Ctrl-C handler

        self.kind = kind
        self.q = np.array(q, dtype=float)
        self.measure = float(measure)
        self.tolerance = float(tolerance)
        what = {
            "cos_theta1": "cos θ1 ≈ 0: the arm plane is parallel to the vehicle axis, "
            "so no joint can move the torch along world x",
            "sin_theta3": "sin θ3 ≈ 0: the elbow is stretched or folded, "
            "so the arm cannot move the wrist radially and vertically at once",
        }[kind]
        q_text = ", ".join(f"{v:.6g}" for v in self.q)
        super().__init__(
            f"singular configuration q = ({q_text}): {what} "
            f"(|{kind.replace('_', ' ')}| = {self.measure:.3g} < {self.tolerance:.3g}); "
            "move the start or the seam away from it"
        )


class _BoundedRepr(reprlib.Repr):
    """reprlib's depth- and size-limited repr, also for ints too long to print."""

    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() > 10_000:
            return f"<int of {x.bit_length()} bits>"
        return super().repr_int(x, level)


def _short_repr(value: object, limit: int = 80) -> str:
    try:
        text = repr(value)
    except (RecursionError, ValueError):  # nested too deeply; an int too long to print
        text = _BoundedRepr().repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


@contextmanager
def interrupts_kept() -> Iterator[None]:
    """Inside the block, Ctrl-C stays a KeyboardInterrupt even where a library replaces it.

    matplotlib's C++ drawing code turns a KeyboardInterrupt raised while it calls back
    into Python into a ValueError ("Invalid affine transformation matrix", "Invalid
    bounding box"); a SIGINT that arrives in the block is remembered, and an exception
    that follows it is raised as the KeyboardInterrupt it was (as is the end of the block,
    if the library swallowed it and went on). Only in the main thread,
    and only while Python's own SIGINT handler is installed (another handler is left alone).
    """
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return
    seen: list[int] = []

    def remember(signum: int, frame: FrameType | None) -> None:
        seen.append(signum)
        signal.default_int_handler(signum, frame)

    signal.signal(signal.SIGINT, remember)
    try:
        yield
    except Exception as error:
        if seen:
            raise KeyboardInterrupt from error
        raise
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if seen:  # the library swallowed it and went on
        raise KeyboardInterrupt
