"""The robot animation: GIF frames and size, the still frame's geometry, errors, the CLI."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from conftest import OFFSET_GEOMETRY, REPO
from PIL import Image

from mwr_opt.animate import (
    ARM_POINTS,
    FIGURE_SIZE,
    AnimationError,
    animate_solution,
    frame_samples,
    robot_figure,
)
from mwr_opt.cli import EXIT_INVALID, EXIT_OK, main
from mwr_opt.errors import MwrError
from mwr_opt.problem import Problem, load_problem, with_values
from mwr_opt.robot import contract_points
from mwr_opt.solution import Solution
from mwr_opt.strategies import plan

PAPER = REPO / "problems" / "paper_line.toml"
FRAMES = 8
DPI = 40  # small frames keep the test fast: 320 × 240 pixels


@pytest.fixture(scope="module")
def problem() -> Problem:
    return load_problem(PAPER)


@pytest.fixture(scope="module")
def solution(problem: Problem) -> Solution:
    return plan(problem, "hybrid")


def frame_size(dpi: float) -> tuple[int, int]:
    return round(FIGURE_SIZE[0] * dpi), round(FIGURE_SIZE[1] * dpi)


def line(ax, label: str):
    (found,) = [item for item in ax.get_lines() if item.get_label() == label]
    return found


def test_gif_has_the_requested_frames_and_size(solution, problem, tmp_path: Path):
    out = tmp_path / "seam.gif"
    assert animate_solution(solution, problem, out, frames=FRAMES, fps=10, dpi=DPI) == out
    with Image.open(out) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == FRAMES
        assert gif.size == frame_size(DPI)
        assert gif.info["duration"] == 100  # ms, 10 frames per second
    assert [p.name for p in tmp_path.iterdir()] == ["seam.gif"]  # no temporary file left


def test_more_frames_than_samples_keeps_every_frame(solution, problem, tmp_path: Path):
    keep = slice(0, 3)
    short = dataclasses.replace(
        solution,
        t=solution.t[keep],
        q=solution.q[keep],
        phase=solution.phase[keep],
        tcp_position=solution.tcp_position[keep],
        ideal_position=solution.ideal_position[keep],
    )
    out = animate_solution(short, problem, tmp_path / "short.gif", frames=5, dpi=20)
    with Image.open(out) as gif:
        assert gif.n_frames == 5


def test_frames_are_evenly_spaced_in_time():
    times = np.array([0.0, 0.1, 0.2, 0.35, 0.9, 1.0])
    assert frame_samples(times, 3).tolist() == [0, 3, 5]
    assert frame_samples(times, 1).tolist() == [0]


@pytest.mark.parametrize("sample", [0, 250, -1])
def test_robot_figure_arm_is_the_contract_points(solution, problem, sample):
    fig = robot_figure(solution, problem, sample)
    ax = fig.axes[0]
    points = contract_points(problem.geometry, solution.q[sample])
    expected = np.stack([points[name] for name in ARM_POINTS])
    arm = np.column_stack(line(ax, "arm").get_data_3d())
    np.testing.assert_allclose(arm, expected, rtol=0, atol=1e-12)
    torch = np.column_stack(line(ax, "torch").get_data_3d())
    np.testing.assert_allclose(torch, expected[-2:], rtol=0, atol=1e-12)
    seam = np.column_stack(line(ax, "ideal seam").get_data_3d())
    np.testing.assert_allclose(seam, solution.ideal_position, rtol=0, atol=1e-12)
    assert line(ax, "ideal seam").get_linestyle() != "-"
    trace = np.column_stack(line(ax, "TCP trace").get_data_3d())
    np.testing.assert_allclose(trace[-1], points["tcp"], rtol=0, atol=1e-12)


def test_robot_figure_fixed_equal_axes_cover_the_motion(solution, problem):
    first, last = robot_figure(solution, problem, 0), robot_figure(solution, problem, -1)
    limits = [
        np.array([ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()])
        for ax in (first.axes[0], last.axes[0])
    ]
    np.testing.assert_array_equal(limits[0], limits[1])
    lower, upper = limits[0][:, 0], limits[0][:, 1]
    points = contract_points(problem.geometry, solution.q)
    for name in ARM_POINTS:
        assert np.all(points[name] >= lower) and np.all(points[name] <= upper)
    box = np.array(first.axes[0].get_box_aspect())
    np.testing.assert_allclose(box / box[0], (upper - lower) / (upper - lower)[0], rtol=1e-9)


def test_robot_figure_title_has_time_and_error(solution, problem):
    fig = robot_figure(solution, problem, 250)
    title = fig.texts[0].get_text()
    assert f"t = {solution.t[250]:.2f} s" in title
    assert f"{solution.position_error[250] * 1e6:.3f} µm" in title


def test_servo_samples_are_drawn_when_present(problem):
    optimal = plan(problem, "optimal")
    assert len(optimal.servo.t) > len(optimal.t)
    sample = len(optimal.servo.t) // 2
    fig = robot_figure(optimal, problem, sample)
    points = contract_points(problem.geometry, optimal.servo.q[sample])
    arm = np.column_stack(line(fig.axes[0], "arm").get_data_3d())
    np.testing.assert_allclose(arm[-1], points["tcp"], rtol=0, atol=1e-12)
    assert f"t = {optimal.servo.t[sample]:.2f} s" in fig.texts[0].get_text()


@pytest.mark.parametrize(
    "name, match",
    [("seam.png", "use .gif"), ("missing/seam.gif", "does not exist")],
)
def test_bad_output_path_is_an_animation_error(solution, problem, tmp_path, name, match):
    with pytest.raises(AnimationError, match=match):
        animate_solution(solution, problem, tmp_path / name, frames=2)
    assert issubclass(AnimationError, MwrError)


@pytest.mark.parametrize(
    "change, match",
    [
        (lambda s: {"q": s.q[:, :5]}, r"\(N, 6\)"),
        (lambda s: {"t": s.t[:1], "q": s.q[:1]}, "at least 2"),
    ],
    ids=["five-columns", "one-sample"],
)
def test_bad_solution_is_an_animation_error(solution, problem, tmp_path, change, match):
    broken = dataclasses.replace(solution, **change(solution))
    with pytest.raises(AnimationError, match=match):
        animate_solution(broken, problem, tmp_path / "seam.gif", frames=2)
    with pytest.raises(AnimationError, match=match):
        robot_figure(broken, problem, 0)
    assert list(tmp_path.iterdir()) == []


def test_other_robot_and_bad_options_are_animation_errors(solution, problem, tmp_path):
    g = OFFSET_GEOMETRY
    other = with_values(
        problem,
        {
            "robot.a1": g.a1,
            "robot.a2": g.a2,
            "robot.a3": g.a3,
            "robot.d5": g.d5,
            "robot.base_offset": list(g.base_offset),
        },
    )
    with pytest.raises(AnimationError, match="another robot"):
        robot_figure(solution, other, 0)
    with pytest.raises(AnimationError, match="frames"):
        animate_solution(solution, problem, tmp_path / "a.gif", frames=0)
    with pytest.raises(AnimationError, match="fps"):
        animate_solution(solution, problem, tmp_path / "a.gif", fps=0)
    with pytest.raises(AnimationError, match="sample"):
        robot_figure(solution, problem, len(solution.t))


def test_cli_animates_a_saved_solution(solution, tmp_path: Path, capsys):
    saved = solution.save(tmp_path / "hybrid.json")
    out = tmp_path / "seam.gif"
    argv = ["animate", str(saved), "--out", str(out), "--frames", "3", "--dpi", "20"]
    assert main(argv) == EXIT_OK
    printed = capsys.readouterr().out
    assert str(out) in printed and "3 frames" in printed
    with Image.open(out) as gif:
        assert gif.n_frames == 3
        assert gif.size == frame_size(20)


def test_cli_with_missing_problem_file_exits_2_in_one_line(solution, tmp_path: Path, capsys):
    gone = str(tmp_path / "gone.toml")
    orphan = dataclasses.replace(solution, metadata={**solution.metadata, "source": gone})
    saved = orphan.save(tmp_path / "orphan.npz")
    out = tmp_path / "seam.gif"
    assert main(["animate", str(saved), "--out", str(out), "--frames", "2"]) == EXIT_INVALID
    err = capsys.readouterr().err.strip()
    assert err.startswith("mwr-opt animate: error: ")
    assert "\n" not in err and "gone.toml" in err and "--problem" in err
    assert not out.exists()
    # the same solution animates when the problem is passed
    argv = ["animate", str(saved), "--out", str(out), "--frames", "2", "--dpi", "20"]
    assert main([*argv, "--problem", str(PAPER)]) == EXIT_OK


def test_cli_bad_suffix_exits_2(solution, tmp_path: Path, capsys):
    saved = solution.save(tmp_path / "hybrid.json")
    assert main(["animate", str(saved), "--out", str(tmp_path / "seam.png")]) == EXIT_INVALID
    assert "use .gif" in capsys.readouterr().err
