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
import secrets
import stat
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

__all__ = ["FileProblem", "atomic_write", "regular_file_size", "replacing"]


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


def _temporary_name(path: Path) -> Path:
    """A new name beside ``path`` (64 random bits), known before the file exists.

    Knowing the name first means an interrupt at any moment leaves nothing
    behind: the file is created under it with O_EXCL, and removed by that name.
    """
    return path.with_name(f".{path.stem}.{secrets.token_hex(8)}.tmp{path.suffix}")


@contextmanager
def replacing(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary file beside ``path`` that replaces it when the block ends without error.

    Yields the temporary path (created empty, O_EXCL) for a writer that needs a
    file name; on any error or interrupt it is removed and ``path`` left as it
    was. The new file gets an existing ``path``'s mode, or the umask's.

    Raises:
        OSError: the folder is missing or not writable, the disk is full, …
    """
    path = Path(path)
    mode = _new_file_mode(path)
    temporary = _temporary_name(path)
    try:
        os.close(os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        yield temporary
        os.chmod(temporary, mode)
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)  # gone already after a successful replace


def atomic_write(path: str | os.PathLike[str], write: Callable[[BinaryIO], None]) -> Path:
    """Write ``path`` through ``write(handle)`` atomically (see :func:`replacing`); return it.

    Raises:
        OSError: the folder is missing or not writable, the disk is full, …
    """
    with replacing(path) as temporary, open(temporary, "wb") as handle:
        write(handle)
    return Path(path)
