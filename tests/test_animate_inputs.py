"""Hostile input to ``animate``: the recorded problem file, long names, dpi; its progress bar."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import pytest
from conftest import REPO

from mwr_opt.animate import (
    AnimationError,
    animate_solution,
    check_animation_options,
    robot_figure,
)
from mwr_opt.cli import EXIT_INVALID, EXIT_OK, main
from mwr_opt.problem import Problem, load_problem
from mwr_opt.solution import Solution
from mwr_opt.strategies import plan

PAPER = REPO / "problems" / "paper_line.toml"
FAST = ["--frames", "2", "--dpi", "20"]


@pytest.fixture(scope="module")
def problem() -> Problem:
    return load_problem(PAPER)


@pytest.fixture(scope="module")
def solution(problem: Problem) -> Solution:
    return plan(problem, "hybrid")


def _recorded(solution: Solution, source: str) -> Solution:
    """``solution`` as if planned from the problem file named ``source``."""
    return dataclasses.replace(solution, metadata={**solution.metadata, "source": source})


def _animate(saved: Path, out: Path, capsys, *extra: str) -> tuple[int, str]:
    code = main(["animate", str(saved), "--out", str(out), *extra])
    return code, capsys.readouterr().err


# --------------------------------------------------------------------------- the recorded problem


def test_a_recorded_file_that_is_no_problem_is_not_echoed(solution, tmp_path: Path, capsys):
    secret = tmp_path / "secret.txt"
    secret.write_text("root:x:0:0:the first line of someone's file\nmore\n", encoding="utf-8")
    saved = _recorded(solution, str(secret)).save(tmp_path / "s.json")
    code, err = _animate(saved, tmp_path / "a.gif", capsys, *FAST)
    assert code == EXIT_INVALID
    assert err.startswith("mwr-opt animate: error: ") and err.count("\n") == 1
    assert "root:x" not in err and "first line" not in err  # nothing of the file's content
    assert str(secret) in err and "not a valid problem file" in err and "--problem" in err
    assert not (tmp_path / "a.gif").exists()


def test_a_relative_recorded_file_is_found_next_to_the_solution(
    solution, tmp_path: Path, monkeypatch, capsys
):
    planned = tmp_path / "project"
    planned.mkdir()
    (planned / "paper.toml").write_bytes(PAPER.read_bytes())
    saved = _recorded(solution, "paper.toml").save(planned / "s.json")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    code, err = _animate(saved, elsewhere / "a.gif", capsys, *FAST)
    assert (code, err) == (EXIT_OK, "")
    assert (elsewhere / "a.gif").is_file()


def test_a_relative_recorded_file_is_found_in_the_current_folder(
    solution, tmp_path: Path, monkeypatch, capsys
):
    (tmp_path / "paper.toml").write_bytes(PAPER.read_bytes())
    (tmp_path / "solutions").mkdir()
    saved = _recorded(solution, "paper.toml").save(tmp_path / "solutions" / "s.json")
    monkeypatch.chdir(tmp_path)
    code, err = _animate(saved, tmp_path / "a.gif", capsys, *FAST)
    assert (code, err) == (EXIT_OK, "")


def test_the_problem_the_solution_was_planned_from_is_chosen_over_another(
    solution, tmp_path: Path, monkeypatch, capsys
):
    """Next to the solution lies another robot's file of that name; the current folder's is
    the one planned from (its content matches the solution's problem_hash)."""
    (tmp_path / "solutions").mkdir()
    other_robot = PAPER.read_text(encoding="utf-8").replace("a2 = 0.40", "a2 = 0.45")
    assert other_robot != PAPER.read_text(encoding="utf-8")
    (tmp_path / "solutions" / "paper.toml").write_text(other_robot, encoding="utf-8")
    (tmp_path / "paper.toml").write_bytes(PAPER.read_bytes())
    saved = _recorded(solution, "paper.toml").save(tmp_path / "solutions" / "s.json")
    monkeypatch.chdir(tmp_path)
    code, err = _animate(saved, tmp_path / "a.gif", capsys, *FAST)
    assert (code, err) == (EXIT_OK, "")


def test_a_missing_recorded_file_says_where_it_was_looked_for(
    solution, tmp_path: Path, monkeypatch, capsys
):
    (tmp_path / "solutions").mkdir()
    saved = _recorded(solution, "problems/gone.toml").save(tmp_path / "solutions" / "s.json")
    monkeypatch.chdir(tmp_path)
    code, err = _animate(saved, tmp_path / "a.gif", capsys, *FAST)
    assert code == EXIT_INVALID and err.count("\n") == 1
    assert "recorded as 'problems/gone.toml'" in err
    assert str(tmp_path / "solutions" / "problems" / "gone.toml") in err  # next to the solution
    assert str(tmp_path / "problems" / "gone.toml") + "'" in err  # in the current folder
    assert "--problem" in err


@pytest.mark.parametrize(
    "source",
    ["x" * 1_000_000, "a\nroot:x:0:0", "nul\0byte.toml", "/dev/null", "."],
    ids=["1MB", "newline", "nul", "not-a-file", "a-folder"],
)
def test_a_strange_recorded_name_is_one_short_line(solution, tmp_path: Path, capsys, source):
    saved = _recorded(solution, source).save(tmp_path / "s.json")
    code, err = _animate(saved, tmp_path / "a.gif", capsys, *FAST)
    assert code == EXIT_INVALID
    assert err.startswith("mwr-opt animate: error: ") and err.count("\n") == 1
    assert len(err) < 1500 and "--problem" in err


# --------------------------------------------------------------------------- long names


def test_a_huge_problem_name_gives_a_short_one_line_title(solution, problem):
    named = dataclasses.replace(solution, problem_name="seam " + "x" * 1_000_000 + "\nsecond")
    title = robot_figure(named, problem, 0).texts[0].get_text()
    first, *rest = title.split("\n")
    assert first.startswith("seam xxx") and first.endswith(f"… · {solution.strategy}")
    assert len(first) <= 130 and len(rest) == 1 and rest[0].startswith("t = ")


def test_a_huge_name_in_the_robot_mismatch_error_is_cut(solution, problem):
    other = problem.with_values({"name": "y" * 1_000_000, "robot.a2": 0.45})
    with pytest.raises(AnimationError, match="another robot") as raised:
        robot_figure(solution, other, 0)
    assert len(str(raised.value)) < 1000


# --------------------------------------------------------------------------- dpi


@pytest.mark.parametrize("dpi", [0.01, 9.99, 300.5, 1e5, math.nan, math.inf, -80.0])
def test_dpi_outside_its_range_is_an_animation_error(dpi):
    with pytest.raises(AnimationError, match="expected a resolution of 10 to 300 dots per inch"):
        check_animation_options(120, 20, dpi)


@pytest.mark.parametrize("dpi", [10, 10.0, 80.0, 300, 300.0])
def test_dpi_inside_its_range_is_accepted(dpi):
    check_animation_options(1, 20, dpi)


@pytest.mark.parametrize("dpi", ["0.01", "1e5"])
def test_cli_dpi_out_of_range_exits_2_in_one_line(solution, tmp_path: Path, capsys, dpi):
    saved = solution.save(tmp_path / "s.json")
    code, err = _animate(saved, tmp_path / "a.gif", capsys, "--frames", "2", "--dpi", dpi)
    assert code == EXIT_INVALID
    assert err.startswith("mwr-opt animate: error: dpi = ") and err.count("\n") == 1
    assert "10 to 300" in err and not (tmp_path / "a.gif").exists()


# --------------------------------------------------------------------------- progress


def test_animate_solution_reports_its_progress(solution, problem, tmp_path: Path):
    seen: list[float] = []
    animate_solution(solution, problem, tmp_path / "a.gif", frames=4, dpi=20, progress=seen.append)
    assert seen == pytest.approx([0.2, 0.4, 0.6, 0.8, 1.0])  # 4 frames, then the file
    with pytest.raises(AnimationError, match="progress"):
        animate_solution(solution, problem, tmp_path / "b.gif", frames=2, progress=3)


@pytest.mark.parametrize("quiet", [False, True], ids=["bar", "quiet"])
def test_cli_progress_bar_on_a_terminal_unless_quiet(
    solution, tmp_path: Path, monkeypatch, capsys, quiet
):
    saved = solution.save(tmp_path / "s.json")
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    code, err = _animate(saved, tmp_path / "a.gif", capsys, *FAST, *(["--quiet"] * quiet))
    assert code == EXIT_OK
    assert ("animating: " in err) is not quiet
    assert "frames|" in err or quiet


def test_cli_no_progress_bar_off_a_terminal(solution, tmp_path: Path, capsys):
    saved = solution.save(tmp_path / "s.json")
    code, err = _animate(saved, tmp_path / "a.gif", capsys, *FAST)
    assert (code, err) == (EXIT_OK, "")
