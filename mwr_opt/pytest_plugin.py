"""pytest plugin of mwr-opt: pin planned solutions to golden files.

Installed with mwr-opt (entry point ``pytest11``), it adds

- the fixture ``golden_solution``: ``golden_solution(name, solution, **tolerances)``
  compares ``solution`` with the golden file ``<dir>/<name>.npz`` by
  :func:`mwr_opt.testing.assert_solution_close` and fails with the list of
  differences; ``<dir>`` is ``golden/`` next to the requesting test file, or
  the ini option ``mwr_golden_dir`` (relative to the ini file);
- the option ``--update-golden``: (re)write the golden files instead of
  comparing (the tests pass), listed at the end of the run.

A missing golden file fails and says to run with ``--update-golden``. Golden
files are saved without the servo samples by default (``servo=False``; their
count, duration, last q and largest |q̇| are kept and compared). Importing the
plugin is cheap: mwr-opt's numerics load only when a fixture compares.

Example::

    def test_my_seam(golden_solution):
        golden_solution("my_seam", plan(load_problem("my_seam.toml")))
"""

from __future__ import annotations

from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from mwr_opt.solution import Solution

__all__ = ["GoldenSolution", "golden_solution"]

UPDATE_OPTION = "--update-golden"
DIRECTORY_INI = "mwr_golden_dir"
SUFFIXES = (".npz", ".json")

_written_key = pytest.StashKey[list[Path]]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("mwr-opt", "mwr-opt golden solutions")
    group.addoption(
        UPDATE_OPTION,
        action="store_true",
        default=False,
        help="mwr-opt: (re)write the golden solution files that golden_solution compares "
        "with, instead of comparing",
    )
    parser.addini(
        DIRECTORY_INI,
        type="paths",
        default=[],
        help="mwr-opt: folder of the golden solution files (relative to the ini file; "
        "default: golden/ next to each test file)",
    )


def pytest_configure(config: pytest.Config) -> None:
    config.stash[_written_key] = []


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    written = config.stash.get(_written_key, [])
    if written:
        terminalreporter.write_sep("-", f"mwr-opt: wrote {len(written)} golden solution(s)")
        for path in written:
            terminalreporter.write_line(str(path))


class GoldenSolution:
    """Compare solutions with golden files in ``directory``, or write them when ``update``.

    Call it as ``golden_solution(name, solution, *, servo=False, **tolerances)``;
    tolerances are those of :func:`mwr_opt.testing.assert_solution_close`.
    """

    def __init__(self, directory: Path, update: bool, written: list[Path] | None = None) -> None:
        self.directory = directory
        self.update = update
        self._written = written if written is not None else []

    def __repr__(self) -> str:
        return f"GoldenSolution({str(self.directory)!r}, update={self.update})"

    def path(self, name: str) -> Path:
        """The golden file of ``name``: ``<directory>/<name>.npz`` (or the ``.json`` named)."""
        __tracebackhide__ = True  # a failure shows the test's line, not this helper's
        relative = PurePosixPath(name)
        if not name or relative.is_absolute() or ".." in relative.parts or "\\" in name:
            raise ValueError(
                f"golden solution name {name!r}: expected a relative name such as "
                "'paper_line' or 'suite/paper_line' (no '..', not absolute)"
            )
        if relative.suffix.lower() not in SUFFIXES:
            relative = relative.with_name(relative.name + ".npz")
        return self.directory.joinpath(*relative.parts)

    def __call__(
        self, name: str, solution: Solution, *, servo: bool = False, **tolerances: Any
    ) -> Path:
        """Compare ``solution`` with the golden ``name`` (or write it with --update-golden).

        servo: keep the servo samples in a written golden file (large).
        Returns the golden file's path.

        Raises:
            SolutionMismatch: the solution differs from the golden (an AssertionError).
        """
        __tracebackhide__ = True  # a failure shows the test's line, not this helper's
        path = self.path(name)
        if self.update:
            path.parent.mkdir(parents=True, exist_ok=True)
            solution.save(path, servo=servo)
            path.chmod(0o644)  # a file to share and commit, not a private temporary
            self._written.append(path)
            return path
        if not path.exists():
            pytest.fail(
                f"golden solution {path} does not exist; run pytest with {UPDATE_OPTION} "
                "to create it",
                pytrace=False,
            )
        from mwr_opt.solution import load_solution
        from mwr_opt.testing import SolutionMismatch, compare_solutions

        differences = compare_solutions(solution, load_solution(path), **tolerances)
        if differences:
            raise SolutionMismatch(
                differences,
                f"solution {solution.problem_name!r} ({solution.strategy})",
                golden=path,
                hint=f"If the change is intended, run pytest with {UPDATE_OPTION} to accept it.",
            )
        return path


@pytest.fixture
def golden_solution(request: pytest.FixtureRequest) -> GoldenSolution:
    """Compare a solution with ``golden/<name>.npz`` (``--update-golden`` rewrites it)."""
    configured = request.config.getini(DIRECTORY_INI)
    directory = Path(configured[0]) if configured else request.path.parent / "golden"
    return GoldenSolution(
        directory,
        update=bool(request.config.getoption(UPDATE_OPTION)),
        written=request.config.stash.get(_written_key, []),
    )
