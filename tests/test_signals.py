"""Ctrl-C: every command exits 130 with one line on stderr; a sweep keeps its rows on a second."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from conftest import REPO

import mwr_opt.sweeps.executors as sweep_executors
import mwr_opt.sweeps.run as sweep_run
from mwr_opt.cli import main
from mwr_opt.problem import load_problem
from mwr_opt.strategies import plan
from mwr_opt.sweeps import SweepInterrupted, journal_path, read_journal, sweep

PAPER = REPO / "problems" / "paper_line.toml"
V3 = "limits.velocity[3]"
V3_VALUES = [0.001, 0.002, 0.003, 0.01, 0.1, 0.3]
WAIT_S = 120  # generous: the machine is shared
EXIT_INTERRUPTED = 130  # stable (README): 128 + SIGINT


@pytest.fixture(scope="module")
def saved_solution(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return plan(load_problem(PAPER), "hybrid").save(tmp_path_factory.mktemp("sol") / "h.json")


@pytest.fixture
def python_ctrl_c():
    """Python's own Ctrl-C handler for the test, whatever this process inherited.

    A process started in the background by a shell ignores SIGINT; a test that
    sends itself one must not depend on that.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


def _main_without_escape(argv: list[str]) -> int:
    """``main(argv)``; a KeyboardInterrupt that escapes it fails the test (not the whole run)."""
    try:
        return main(argv)
    except KeyboardInterrupt:
        pytest.fail("KeyboardInterrupt escaped mwr_opt.cli.main")


@pytest.mark.parametrize(
    ("command", "target"),
    [
        ("check", "mwr_opt.check.check_problem"),
        ("plan", "mwr_opt.strategies.plan"),
        ("sweep", "mwr_opt.sweeps.sweep"),
        ("compare", "mwr_opt.testing.compare_solutions"),
        ("animate", "mwr_opt.animate.animate_solution"),
    ],
)
def test_ctrl_c_in_any_command_is_exit_130_and_one_line(
    command: str, target: str, saved_solution: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    argv = {
        "check": ["check", str(PAPER)],
        "plan": ["plan", str(PAPER), "--quiet"],
        "sweep": ["sweep", str(PAPER), "--set", f"{V3}=0.1", "--out", str(tmp_path / "s.csv")],
        "compare": ["compare", str(saved_solution), str(saved_solution)],
        "animate": ["animate", str(saved_solution), "--out", str(tmp_path / "a.gif")],
    }[command]
    monkeypatch.setattr(target, _interrupt)  # Ctrl-C lands deep inside the command
    assert _main_without_escape(argv) == EXIT_INTERRUPTED
    captured = capsys.readouterr()
    assert captured.err == f"mwr-opt {command}: interrupted\n"


def test_ctrl_c_during_animate_exits_130_in_one_line_and_leaves_no_file(
    saved_solution: Path, tmp_path: Path
) -> None:
    out = tmp_path / "seam.gif"
    argv = ["animate", str(saved_solution), "--out", str(out), "--frames", "100000", "--dpi", "10"]
    child = subprocess.Popen(
        [sys.executable, "-m", "mwr_opt.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # Python's Ctrl-C handler in the child, also when this process ignores SIGINT
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        # the temporary GIF appears when the frames start: the child is inside the loop
        deadline = time.monotonic() + WAIT_S  # a guard against a hang, not a measurement
        while child.poll() is None and not any(tmp_path.glob(".seam.*.tmp.gif")):
            assert time.monotonic() < deadline, "animate never started its frames"
            try:
                child.wait(timeout=0.02)
            except subprocess.TimeoutExpired:
                pass
        assert child.poll() is None, child.communicate()
        child.send_signal(signal.SIGINT)
        stdout, stderr = child.communicate(timeout=WAIT_S)
    finally:
        child.kill()
        child.wait()
    assert child.returncode == EXIT_INTERRUPTED, stderr
    assert stderr == "mwr-opt animate: interrupted\n" and stdout == ""
    assert list(tmp_path.iterdir()) == []  # neither the GIF nor its temporary file


def _second_ctrl_c_while_saving(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Ctrl-C at the 4th point, then a real SIGINT as the sweep starts to save its rows."""
    evaluate = sweep_executors.evaluate_point
    run: list[int] = []

    def evaluate_then_interrupt(problem, point, settings):
        if len(run) == 3:
            raise KeyboardInterrupt  # the first Ctrl-C
        run.append(point.index)
        return evaluate(problem, point, settings)

    frame = sweep_run.results_frame
    sent: list[int] = []

    def frame_after_second_ctrl_c(rows, paths):
        if not sent:
            sent.append(1)
            os.kill(os.getpid(), signal.SIGINT)  # the second Ctrl-C, delivered here and now
        return frame(rows, paths)

    monkeypatch.setattr(sweep_executors, "evaluate_point", evaluate_then_interrupt)
    monkeypatch.setattr(sweep_run, "results_frame", frame_after_second_ctrl_c)
    return sent


@pytest.mark.usefixtures("python_ctrl_c")
def test_second_ctrl_c_while_a_sweep_saves_still_writes_the_results(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "results.parquet"
    sent = _second_ctrl_c_while_saving(monkeypatch)
    caught: BaseException | None = None
    try:
        sweep(
            load_problem(PAPER),
            {V3: V3_VALUES},
            feasibility_only=True,
            executor="serial",
            out=out,
            progress=False,
        )
    except KeyboardInterrupt as interrupt:  # SweepInterrupted is one
        caught = interrupt
    assert sent == [1]
    assert isinstance(caught, SweepInterrupted), repr(caught)
    assert caught.frame["index"].tolist() == [0, 1, 2]
    assert pd.read_parquet(out)["index"].tolist() == [0, 1, 2]
    _, journaled, _ = read_journal(journal_path(out))
    assert [row["index"] for row in journaled] == [0, 1, 2]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handler restored


@pytest.mark.usefixtures("python_ctrl_c")
def test_cli_sweep_second_ctrl_c_exits_130_with_the_rows_saved(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    out = tmp_path / "results.csv"
    sent = _second_ctrl_c_while_saving(monkeypatch)
    argv = ["sweep", str(PAPER), "--set", f"{V3}={','.join(map(str, V3_VALUES))}"]
    argv += ["--feasibility-only", "--executor", "serial", "--out", str(out), "--quiet"]
    assert _main_without_escape(argv) == EXIT_INTERRUPTED
    assert sent == [1]
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("mwr-opt sweep: interrupted: 3 of 6 points finished, saved in")
    assert pd.read_csv(out)["index"].tolist() == [0, 1, 2]
