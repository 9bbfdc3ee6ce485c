"""The mwr-opt command line: output, JSON, exit codes, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

from mwr_opt.cli import EXIT_INFEASIBLE, EXIT_INVALID, EXIT_OK, main

PAPER = str(REPO / "problems" / "paper_line.toml")
BROKEN = sorted((REPO / "tests" / "data" / "broken").glob("*.toml"))


def test_check_prints_rates_and_speed_interval(capsys):
    assert main(["check", PAPER]) == EXIT_OK
    out = capsys.readouterr().out
    assert "theta3  +2.857143e-03 rad/s" in out
    assert "theta4  -2.857143e-03 rad/s" in out
    assert "[-0.175, +0.175] m/s" in out
    assert "classic" in out and "theta5" in out


def test_check_json_is_machine_readable(capsys):
    assert main(["check", PAPER, "--json"]) == EXIT_OK
    data = json.loads(capsys.readouterr().out)
    assert data["start_rates"]["theta3"] == pytest.approx(0.001 / 0.35, rel=1e-12)
    assert data["start_rates"]["y"] == 0.0
    assert data["speed_interval_m_s"]["upper"] == pytest.approx(0.175, rel=1e-12)
    assert data["speed_feasible_at_start"] is True
    assert len(data["dh_table"]) == 6


@pytest.mark.parametrize("path", BROKEN, ids=[p.stem for p in BROKEN])
def test_broken_problem_gives_one_line_error_and_exit_2(path, capsys):
    assert main(["check", str(path)]) == EXIT_INVALID
    err = capsys.readouterr().err.strip()
    assert err.startswith("mwr-opt check: error: ")
    assert "\n" not in err and "Traceback" not in err


def test_infeasible_speed_exits_1(tmp_path: Path, capsys):
    text = (
        Path(PAPER)
        .read_text(encoding="utf-8")
        .replace("velocity = [0.001, 0.0, 0.0]", "velocity = [0.3, 0.0, 0.0]")
    )
    path = tmp_path / "too_fast.toml"
    path.write_text(text, encoding="utf-8")
    assert main(["check", str(path)]) == EXIT_INFEASIBLE
    assert "OUTSIDE" in capsys.readouterr().out


def test_console_script_runs_without_traceback_on_missing_file(tmp_path: Path):
    result = subprocess.run(
        [sys.executable, "-m", "mwr_opt.cli", "check", str(tmp_path / "none.toml")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == EXIT_INVALID
    assert "Traceback" not in result.stderr and "none.toml" in result.stderr
