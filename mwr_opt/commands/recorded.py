"""The problem a solution file was planned from, for the commands that draw its robot.

A solution records the problem file it was planned from (``metadata["source"]``, as
given to ``plan``) and the problem's hash; ``mwr-opt animate`` and ``mwr-opt view``
take the robot's geometry from that file unless ``--problem`` is given.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mwr_opt.errors import MwrError
    from mwr_opt.problem import Problem
    from mwr_opt.solution import Solution

_SHOWN_PATH_CHARS = 300
"""Longest file name an error shows (a solution's recorded name may be anything)."""


def recorded_problem(solution: Solution, solution_file: str, error: type[MwrError]) -> Problem:
    """The problem of the file the solution names (``metadata["source"]``).

    A relative name is looked for next to the solution file, then in the current
    folder (a solution keeps the name as it was given to ``plan``). Only a file that
    loads as a problem is used, the one whose content matches the solution's
    ``problem_hash`` first; nothing of a file that does not load is shown (the
    name may point anywhere).

    Raises:
        error: (the caller's error class, e.g. AnimationError) the solution names no
            file, or none of the places holds a problem file; the message lists where it
            looked and what it found.
    """
    from mwr_opt.errors import ProblemError, _short_repr
    from mwr_opt.fingerprint import problem_hash
    from mwr_opt.problem import load_problem

    source = solution.metadata.get("source")
    if not isinstance(source, str) or not source.strip() or source.startswith("<"):
        raise error(
            f"{solution_file}: the solution names no problem file (source "
            f"{_short_repr(source)}); pass --problem PROBLEM"
        )
    looked: list[str] = []
    loaded: list[Problem] = []
    for candidate in _candidates(source, solution_file):
        shown = _short_repr(os.path.abspath(candidate), _SHOWN_PATH_CHARS)
        try:
            found, exists = candidate.is_file(), candidate.exists()
        except (OSError, ValueError):  # a name too long, a NUL byte
            found = exists = False
        if not found:
            looked.append(f"{shown} ({'not a regular file' if exists else 'no such file'})")
            continue
        try:
            problem = load_problem(candidate)
        except ProblemError:
            looked.append(f"{shown} (not a valid problem file; mwr-opt check says why)")
            continue
        if problem_hash(problem) == solution.metadata.get("problem_hash"):
            return problem
        loaded.append(problem)
    if loaded:
        return loaded[0]  # planned with --set, or the file changed: the robot check decides
    raise error(
        f"{solution_file}: the problem file it was planned from, recorded as "
        f"{_short_repr(source, _SHOWN_PATH_CHARS)}, was looked for at {' and '.join(looked)}; "
        "pass --problem PROBLEM"
    )


def _candidates(source: str, solution_file: str) -> list[Path]:
    """Where a recorded problem file may be: as given if absolute, else beside the solution
    file and in the current folder (each place once)."""
    recorded = Path(source)
    if recorded.is_absolute():
        return [recorded]
    places = [Path(solution_file).parent / recorded, recorded]
    unique: list[Path] = []
    for place in places:
        if all(os.path.abspath(place) != os.path.abspath(seen) for seen in unique):
            unique.append(place)
    return unique
