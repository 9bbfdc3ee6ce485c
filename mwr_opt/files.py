"""Reading and writing files safely: regular files only, bounded reads, atomic writes.

:func:`regular_file_size` refuses FIFOs, devices and directories before anything
is opened (opening a FIFO blocks, ``/dev/zero`` never ends) and files larger
than a cap. :func:`atomic_write` writes to a temporary file in the target's
folder and renames it over the target, so a reader never sees half a file and
an interrupted write leaves nothing behind; the new file gets the mode an
existing target had, or the mode the umask gives a new file (as ``open``
would), not the 0600 of a temporary file.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

__all__ = ["FileProblem", "atomic_write", "regular_file_size"]


class FileProblem(Exception):
    """Why a file cannot be read or written (a short reason, e.g. ``"not a regular file"``).

    Callers turn it into their own named error (ProblemError, SolutionError, …).
    """


def regular_file_size(path: str | os.PathLike[str], cap: int) -> int:
    """The size [bytes] of ``path`` if it is a regular file of at most ``cap`` bytes.

    Raises:
        FileNotFoundError: there is no such file.
        FileProblem: it is a directory, FIFO, socket or device, larger than ``cap``,
            or cannot be examined (permission, a bad path).
    """
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise
    except (OSError, ValueError) as error:
        raise FileProblem(getattr(error, "strerror", None) or str(error)) from None
    if stat.S_ISDIR(info.st_mode):
        raise FileProblem("a folder, not a file")
    if not stat.S_ISREG(info.st_mode):
        raise FileProblem("not a regular file (a FIFO, socket or device)")
    if info.st_size > cap:
        raise FileProblem(f"{info.st_size} bytes, more than the {cap} accepted")
    return info.st_size


def _umask() -> int:
    """The process umask, read without changing it where Linux reports it."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    umask = os.umask(0o022)  # elsewhere: set and restore (briefly process-wide)
    os.umask(umask)
    return umask


def _new_file_mode(path: Path) -> int:
    """The mode an existing ``path`` has, else 0666 less the process umask."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        return 0o666 & ~_umask()


@contextmanager
def _temporary_beside(path: Path) -> Iterator[tuple[BinaryIO, Path]]:
    descriptor, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    temporary = Path(name)
    try:
        with os.fdopen(descriptor, "wb") as handle:
            yield handle, temporary
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def atomic_write(path: str | os.PathLike[str], write: Callable[[BinaryIO], None]) -> Path:
    """Write ``path`` through ``write(handle)`` atomically; return the path.

    The bytes go to a temporary file in the same folder, which then replaces
    ``path`` (``os.replace``); on any error or interrupt the temporary file is
    removed and an existing ``path`` is left as it was.

    Raises:
        OSError: the folder is missing or not writable, the disk is full, …
    """
    path = Path(path)
    mode = _new_file_mode(path)
    with _temporary_beside(path) as (handle, temporary):
        write(handle)
        handle.flush()
        os.fchmod(handle.fileno(), mode)
        handle.close()
        os.replace(temporary, path)
    return path
