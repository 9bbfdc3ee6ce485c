"""The errors of a sweep: a bad argument, an output file that cannot be written, Ctrl-C.

:class:`SweepError`: the sweep cannot run (a bad ``--set`` expression or
argument, an output file in the way). :class:`SweepIOError`: an output file
cannot be written (a full disk, no permission); the sweep stops, the rows
journaled before are kept. :class:`SweepInterrupted`: Ctrl-C, with the
finished rows.
"""

from __future__ import annotations

import errno
from collections.abc import Sequence
from typing import TYPE_CHECKING

from mwr_opt.errors import MwrError, _short_repr

if TYPE_CHECKING:
    from pathlib import Path

    import pandas as pd

FORMS = (
    "PATH=START:STOP:COUNT (COUNT evenly spaced values; START:STOP:COUNT:log spaces them "
    "geometrically; --mode random draws from START:STOP or START:STOP:log), PATH=A,B,C "
    "(a list) or PATH=VALUE"
)
"""The accepted forms of a ``--set`` expression, for error messages."""


class SweepError(MwrError, ValueError):
    """A sweep cannot run: a bad ``--set`` expression or argument, or an output file in the way.

    Attributes:
        expression: the expression or argument at fault (e.g. ``"limits.velocity[3]=1:2"``),
            or None when the problem is a file.
        reason: what is wrong, without the expression.
    """

    def __init__(self, reason: str, expression: str | None = None, forms: bool = False) -> None:
        self.expression = expression
        self.reason = reason
        where = f"--set {expression!r}: " if expression is not None else ""
        super().__init__(f"{where}{reason}" + (f"; accepted forms: {FORMS}" if forms else ""))


class SweepIOError(MwrError):
    """A sweep's output file cannot be written (disk full, no permission, folder gone).

    The sweep stops at once; every row journaled before stays in the journal,
    and ``resume`` runs the rest once the file can be written.

    Attributes:
        path: the file that could not be written (the journal or the results file).
        errno: the OSError's error number (e.g. ``errno.ENOSPC``), or None.
        reason: the OSError's text, e.g. ``"No space left on device"``.
        kept: rows in the journal when the sweep stopped (None: not known).
    """

    def __init__(
        self, path: Path, error: OSError, doing: str, kept: int | None = None, hint: str = ""
    ) -> None:
        self.path = path
        self.errno = error.errno
        self.reason = error.strerror or str(error)
        self.kept = kept
        code = f" [{errno.errorcode.get(error.errno, error.errno)}]" if error.errno else ""
        super().__init__(f"{path}: cannot {doing} ({self.reason}{code}){hint}")


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by Ctrl-C (KeyboardInterrupt); the finished points are kept.

    Attributes:
        frame: the finished rows (a DataFrame, as :func:`sweep` returns);
        out: the results file written with them, or None; journal: the journal
        to resume from, or None.
    """

    def __init__(self, frame: pd.DataFrame, out: Path | None, journal: Path | None) -> None:
        self.frame, self.out, self.journal = frame, out, journal
        saved = f"; they are saved in {out}, resume to finish" if out is not None else ""
        super().__init__(f"sweep interrupted after {len(frame)} finished points{saved}")


def _check_choice(value: object, choices: Sequence[str], name: str) -> None:
    if value not in choices:
        raise SweepError(
            f"{name} = {_short_repr(value)}: expected one of {', '.join(map(repr, choices))}"
        )
