"""Output into a pipe whose reader has gone (``mwr-opt ... | head``): a quiet exit with 141."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

from mwr_opt.cli import EXIT_INVALID, main
from mwr_opt.problem import load_problem
from mwr_opt.strategies import plan

PAPER = str(REPO / "problems" / "paper_line.toml")
WAIT_S = 300
EXIT_BROKEN_PIPE = 141  # stable (README): 128 + SIGPIPE


@pytest.fixture(scope="module")
def saved_solution(tmp_path_factory: pytest.TempPathFactory) -> str:
    folder = tmp_path_factory.mktemp("pipes")
    return str(plan(load_problem(PAPER), "hybrid").save(folder / "h.json"))


def _run_into_closed_pipe(argv: list[str], stderr_too: bool = False) -> subprocess.CompletedProcess:
    """Run ``mwr-opt argv`` with stdout (and stderr) a pipe whose read end is closed already.

    The reader is gone before the child writes anything, as with ``| true`` or a
    ``| head`` that has read enough: every write fails, deterministically.
    """
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        return subprocess.run(
            [sys.executable, "-m", "mwr_opt.cli", *argv],
            stdout=write_end,
            stderr=write_end if stderr_too else subprocess.PIPE,
            timeout=WAIT_S,
        )
    finally:
        os.close(write_end)


@pytest.mark.parametrize(
    "argv",
    [
        ["check", PAPER],
        ["check", PAPER, "--json"],
        ["plan", PAPER, "--strategy", "hybrid"],
        ["compare", "{solution}", "{solution}"],
        ["compare", "{solution}", "{solution}", "--json"],
        [
            *("sweep", PAPER, "--set", "limits.velocity[3]=0.1,0.2", "--feasibility-only"),
            *("--executor", "serial", "--out", "{folder}/s.csv"),
        ],
    ],
    ids=["check", "check-json", "plan", "compare", "compare-json", "sweep"],
)
def test_closed_stdout_is_a_quiet_exit_141(argv: list[str], saved_solution: str, tmp_path: Path):
    argv = [item.format(solution=saved_solution, folder=tmp_path) for item in argv]
    result = _run_into_closed_pipe(argv)
    assert result.stderr == b""  # no traceback, no "Exception ignored ... BrokenPipeError"
    assert result.returncode == EXIT_BROKEN_PIPE


@pytest.mark.parametrize("option", ["--help", "--version"])
def test_closed_stdout_after_help_or_version_is_quiet(option: str):
    result = _run_into_closed_pipe([option])
    assert result.stderr == b""
    assert result.returncode == 0  # argparse drops what it cannot write and exits 0


def test_closed_stdout_and_stderr_with_an_error_is_a_quiet_exit_141(tmp_path: Path):
    result = _run_into_closed_pipe(["check", str(tmp_path / "none.toml")], stderr_too=True)
    assert result.returncode == EXIT_BROKEN_PIPE


def test_an_error_still_reaches_stderr_when_only_stdout_is_closed(tmp_path: Path):
    result = _run_into_closed_pipe(["check", str(tmp_path / "none.toml")])
    assert result.returncode == EXIT_INVALID
    assert result.stderr.decode().startswith("mwr-opt check: error: ")
    assert result.stderr.count(b"\n") == 1


def test_a_broken_pipe_that_is_not_the_output_is_not_hidden(monkeypatch, capsys):
    def broken(*args, **kwargs):
        raise BrokenPipeError(32, "Broken pipe (a worker's connection, say)")

    monkeypatch.setattr("mwr_opt.check.check_problem", broken)
    with pytest.raises(BrokenPipeError, match="a worker's connection"):
        main(["check", PAPER])
