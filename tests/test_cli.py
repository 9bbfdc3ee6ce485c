"""The mwr-opt command line: output, JSON, exit codes, one-line errors."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from mwr_opt.cli import EXIT_INFEASIBLE, EXIT_INVALID, EXIT_OK, main
from mwr_opt.problem import load_problem

PAPER = str(REPO / "problems" / "paper_line.toml")
BROKEN = sorted((REPO / "tests" / "data" / "broken").glob("*.toml"))


def test_check_prints_rates_and_speed_interval(capsys):
    assert main(["check", PAPER]) == EXIT_OK
    out = capsys.readouterr().out
    assert "theta3  +2.857143e-03 rad/s" in out
    assert "theta4  -2.857143e-03 rad/s" in out
    assert "Eq. 4 speed interval at the start: [-175, +175] mm/s" in out
    assert "Eq. 4 speed interval along the seam: [-175, +175] mm/s" in out
    assert "classic" in out and "theta5" in out


def test_check_json_is_machine_readable(capsys):
    assert main(["check", PAPER, "--json"]) == EXIT_OK
    data = json.loads(capsys.readouterr().out)
    assert data["start_rates"]["theta3"] == pytest.approx(0.001 / 0.35, rel=1e-12)
    assert data["start_rates"]["y"] == 0.0
    assert data["speed_interval_m_s"]["upper"] == pytest.approx(0.175, rel=1e-12)
    assert data["speed_feasible_at_start"] is True and data["feasible"] is True
    assert data["seam"]["fastest_speed_m_s"] == pytest.approx(0.175, rel=1e-12)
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


# --------------------------------------------------------------------------- plan


def _too_fast_problem(tmp_path: Path) -> Path:
    """The paper problem at 0.3 m/s: θ3 would need > 0.5 rad/s at the first sample."""
    text = (
        Path(PAPER)
        .read_text(encoding="utf-8")
        .replace("velocity = [0.001, 0.0, 0.0]", "velocity = [0.3, 0.0, 0.0]")
    )
    path = tmp_path / "too_fast.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_plan_hybrid_prints_report_and_writes_json(tmp_path: Path, capsys):
    out_path = tmp_path / "tmp.json"
    assert main(["plan", PAPER, "--strategy", "hybrid", "--out", str(out_path)]) == EXIT_OK
    out = capsys.readouterr().out
    data = json.loads(out_path.read_text(encoding="utf-8"))
    stats = data["stats"]
    assert "paper_line" in out and "length 50 mm" in out and "duration 50 s" in out
    assert "strategy  hybrid" in out and "status    complete" in out
    error = stats["max_position_error_m"]
    assert f"TCP within {error * 1e6:.4g} µm of the seam" in out
    assert f"IK        {stats['ik_calls']} call" in out and "compute " in out and "stepping" in out

    assert data["strategy"] == "hybrid"
    count = len(data["t"])
    assert count > 1 and all(isinstance(v, float) for v in data["t"])
    assert len(data["q"]) == count and all(len(row) == 6 for row in data["q"])
    assert isinstance(stats["compute_time_s"], float) and stats["compute_time_s"] > 0
    assert isinstance(stats["max_position_error_m"], float)
    assert isinstance(stats["max_orientation_error_rad"], float)
    assert isinstance(stats["ik_calls"], int) and not isinstance(stats["ik_calls"], bool)

    from mwr_opt.solution import load_solution

    solution = load_solution(out_path)
    assert solution.strategy == "hybrid" and solution.complete
    assert solution.t.tolist() == data["t"]


def test_plan_all_writes_figure_and_one_file_per_strategy(tmp_path: Path, capsys):
    import matplotlib.image

    from mwr_opt.solution import load_solution

    png, out = tmp_path / "x.png", tmp_path / "y.npz"
    assert main(["plan", PAPER, "--strategy", "all", "--plot", str(png), "--out", str(out)]) == 0
    report = capsys.readouterr().out.splitlines()
    table = [
        line.split()[:2] for line in report if line.split()[:1] in (["ik"], ["screw"], ["hybrid"])
    ]
    assert table == [["ik", "complete"], ["screw", "complete"], ["hybrid", "complete"]]
    assert matplotlib.image.imread(png).ndim == 3
    assert not out.exists()
    for strategy in ("ik", "screw", "hybrid"):
        assert load_solution(tmp_path / f"y.{strategy}.npz").strategy == strategy


def test_plan_that_stops_early_exits_1_with_the_message(tmp_path: Path, capsys):
    path = _too_fast_problem(tmp_path)
    assert main(["plan", str(path), "--strategy", "hybrid"]) == EXIT_INFEASIBLE
    captured = capsys.readouterr()
    assert "status    velocity_limit: " in captured.out
    err = captured.err.strip()
    assert err.startswith("mwr-opt plan: hybrid: ") and "velocity_max" in err
    assert "\n" not in err and "Traceback" not in err


def test_plan_rejects_unknown_strategy(capsys):
    with pytest.raises(SystemExit) as raised:
        main(["plan", PAPER, "--strategy", "newton"])
    assert raised.value.code == 2
    assert "invalid choice: 'newton'" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("option", "name"), [("--plot", "figure.xyz"), ("--out", "solution.csv")], ids=["plot", "out"]
)
def test_plan_rejects_bad_output_suffix_before_planning(tmp_path: Path, capsys, option, name):
    assert main(["plan", PAPER, option, str(tmp_path / name)]) == EXIT_INVALID
    captured = capsys.readouterr()
    assert captured.err.startswith("mwr-opt plan: error: ") and "unknown" in captured.err
    assert captured.out == "" and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("quiet", [False, True], ids=["bar", "quiet"])
def test_plan_progress_bar_on_a_terminal_unless_quiet(monkeypatch, capsys, quiet):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    argv = ["plan", PAPER, "--strategy", "screw", *(["--quiet"] if quiet else [])]
    assert main(argv) == EXIT_OK
    err = capsys.readouterr().err
    assert ("planning screw" in err) is not quiet


# --------------------------------------------------------------------------- plan: optimal


def _infeasible_problem(tmp_path: Path) -> Path:
    """The paper's 50 mm seam at 0.3 m/s: θ3/θ4 allow at most 0.175 m/s (0.5 rad/s)."""
    text = (
        Path(PAPER)
        .read_text(encoding="utf-8")
        .replace("velocity = [0.001, 0.0, 0.0]", "velocity = [0.3, 0.0, 0.0]")
        .replace("duration = 50.0", "length = 0.05")
    )
    path = tmp_path / "infeasible.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _report_line(out: str, label: str) -> str:
    (found,) = [line for line in out.splitlines() if line.startswith(label)]
    return found


def _weld_speed_mm_s(out: str) -> float:
    match = re.match(r"weld\s+([0-9.eE+-]+) mm/s", _report_line(out, "weld"))
    assert match is not None
    return float(match.group(1))


def _servo_tcp_speed(solution) -> np.ndarray:
    """The executed TCP speed [m/s]: the contract FK of the servo samples, differenced."""
    from mwr_opt.robot import contract_points

    tcp = contract_points(load_problem(PAPER).geometry, solution.servo.q)["tcp"]
    return np.linalg.norm(np.diff(tcp, axis=0), axis=1) / np.diff(solution.servo.t)


def test_plan_defaults_to_the_problems_optimal_strategy(capsys):
    assert main(["plan", PAPER]) == EXIT_OK
    out = capsys.readouterr().out
    assert "strategy  optimal  (objective track)" in out and "status    complete" in out
    assert _weld_speed_mm_s(out) == pytest.approx(1.0, rel=1e-3)
    assert "(50027 servo samples every 0.001 s)" in _report_line(out, "weld")
    limits = _report_line(out, "limits")
    assert "requested 1 mm/s" in limits and "bound first by theta" in limits
    assert "175.1× the weld speed" in limits
    intermediate = _report_line(out, "intermediate")
    assert "NLP 1 mm/s for 50 s without ramps (Solve_Succeeded" in intermediate
    assert "TOPP-RA 50.2" in intermediate
    compute = _report_line(out, "compute")
    assert all(phase in compute for phase in ("reference", "nlp", "retime", "interpolation"))


def test_plan_min_time_reports_the_speed_and_duration_the_robot_executes(tmp_path, capsys):
    """The paper seam at min_time once reported 174.825 mm/s; the servo trajectory peaks
    at 148.8 mm/s (the whole 50 mm is ramp), and three durations without saying which."""
    out_path = tmp_path / "fast.npz"
    argv = ["plan", PAPER, "--objective", "min_time", "--out", str(out_path)]
    assert main(argv) == EXIT_OK
    out = capsys.readouterr().out
    from mwr_opt.solution import load_solution

    solution = load_solution(out_path)
    executed = _servo_tcp_speed(solution).max()
    assert "(objective min_time)" in out
    assert _weld_speed_mm_s(out) == pytest.approx(executed * 1e3, rel=2e-3)
    assert executed < 0.9 * solution.nlp.speed_m_s  # the NLP's speed is not reached
    assert "is not reached: the jerk-limited ramps take the whole seam" in out
    weld = _report_line(out, "weld")
    assert f"{solution.servo.t[-1]:.4g} s" in weld  # the servo trajectory's duration
    assert "intermediate  NLP 174.8 mm/s" in out
    assert re.search(r"bound first by theta[34] velocity_(min|max) at s = ", out)


def test_plan_json_is_the_report_as_data(capsys):
    assert main(["plan", PAPER, "--objective", "min_time", "--json", "--quiet"]) == EXIT_OK
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert data["strategy"] == "optimal" and data["executed"] == "servo"
    assert data["weld_speed_m_s"] == pytest.approx(0.1488, rel=2e-3)
    assert data["intermediate"]["nlp_speed_m_s"] == pytest.approx(0.1748, rel=2e-3)
    assert data["intermediate"]["retimed_duration_s"] > data["duration_s"]
    assert captured.err == ""


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--strategy", "hybrid", "--objective", "min_time"], "only the 'optimal' strategy"),
        (["--strategy", "all", "--objective", "track"], "'hybrid', 'ik', 'screw'"),
        (["--strategy", "hybrid", "--set", "planner.servo_period=0.002"], "servo rate"),
        (["--strategy", "ik", "--set", "planner.error_threshold=1e-6"], "no drift to correct"),
        (["--strategy", "screw", "--set", "planner.error_threshold=1e-6"], "never corrects"),
        (["--strategy", "hybrid", "--set", "limits.jerk[2]=9"], "jerk limits"),
        (["--strategy", "hybrid", "--set", "planner.weights.vehicle=2"], "weights"),
        (["--strategy", "hybrid", "--strategy", "ik"], "--strategy: given twice"),
        (["--out", "a.json", "--out", "b.json"], "--out: given twice"),
    ],
)
def test_an_option_that_does_not_apply_is_an_error(argv, words, capsys):
    """Such options were silently ignored (hybrid planned, the entry echoed as changed)."""
    try:
        code = main(["plan", PAPER, *argv])
    except SystemExit as exit_:  # argparse's own errors: exit 2 with the usage
        code = exit_.code
    err = capsys.readouterr().err.strip()
    assert code == EXIT_INVALID and words in err
    assert "Traceback" not in err


def test_an_entry_a_strategy_reads_still_applies(capsys):
    assert main(["plan", PAPER, "--strategy", "hybrid", "--set", "planner.step=0.2"]) == EXIT_OK
    out = capsys.readouterr().out
    assert "changed   planner.step=0.2  (--set)" in out and "(251 samples" in out


def test_plan_infeasible_speed_exits_1_naming_the_limit(tmp_path: Path, capsys):
    path = _infeasible_problem(tmp_path)
    assert main(["plan", str(path)]) == EXIT_INFEASIBLE
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.startswith("mwr-opt plan: error: infeasible weld speed 300 mm/s")
    assert "theta3" in err or "theta4" in err
    assert "\n" not in err and "Traceback" not in err
    assert captured.out == ""


def test_plan_infeasible_speed_from_the_console_has_no_traceback(tmp_path: Path):
    result = subprocess.run(
        [sys.executable, "-m", "mwr_opt.cli", "plan", str(_infeasible_problem(tmp_path))],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert result.returncode == EXIT_INFEASIBLE
    assert "Traceback" not in result.stderr and "infeasible weld speed" in result.stderr


def test_plan_optimal_writes_a_json_with_the_servo_samples(tmp_path: Path, capsys):
    from mwr_opt.solution import load_solution

    out_path = tmp_path / "sol.json"
    assert main(["plan", PAPER, "--strategy", "optimal", "--out", str(out_path)]) == EXIT_OK
    assert f"saved     optimal: {out_path}" in capsys.readouterr().out
    solution = load_solution(out_path)
    assert solution.strategy == "optimal" and solution.complete
    assert len(solution.servo.t) == solution.servo.samples > len(solution.t)
    for name in ("q", "qd", "qdd"):
        assert getattr(solution.servo, name).shape == (len(solution.servo.t), 6)
    assert len(solution.nlp.margin) == solution.nlp.segments == len(solution.nlp.arc) - 1
    assert solution.nlp.status == "Solve_Succeeded"


def test_plan_optimal_plot_draws_the_margin_figure(tmp_path: Path, capsys):
    import matplotlib.image

    png = tmp_path / "margin.png"
    assert main(["plan", PAPER, "--plot", str(png)]) == EXIT_OK
    assert f"saved     figure: {png}" in capsys.readouterr().out
    assert matplotlib.image.imread(png).ndim == 3


def test_plan_rejects_unknown_objective(capsys):
    with pytest.raises(SystemExit) as raised:
        main(["plan", PAPER, "--objective", "fastest"])
    assert raised.value.code == 2
    assert "invalid choice: 'fastest'" in capsys.readouterr().err


def test_set_changes_the_problem_for_check_and_plan(tmp_path: Path, capsys):
    """--set PATH=VALUE: the paper's θ3 limit 10× lower makes the seam 10× slower at most."""
    slower = "limits.velocity[3]=0.05"
    assert main(["check", PAPER, "--json", "--set", slower]) == EXIT_OK
    data = json.loads(capsys.readouterr().out)
    assert data["speed_interval_m_s"]["upper"] == pytest.approx(0.0175, rel=1e-12)
    assert data["seam"]["fastest_speed_m_s"] == pytest.approx(0.0175, rel=1e-12)

    out_path = tmp_path / "sol.json"
    argv = ["plan", PAPER, "--strategy", "hybrid", "--set", slower, "--set", "seam.length=0.02"]
    assert main([*argv, "--out", str(out_path), "--quiet"]) == EXIT_OK
    out = capsys.readouterr().out
    assert "length 20 mm" in out and f"changed   {slower}, seam.length=0.02  (--set)" in out
    assert json.loads(out_path.read_text(encoding="utf-8"))["t"][-1] == pytest.approx(20.0)


@pytest.mark.parametrize(
    ("expression", "message"),
    [
        ("limits.velocity[3]=0.1:0.2:3", "plan takes one value per --set"),
        ("limits.velocity[3]=0.1,0.2", "plan takes one value per --set"),
        ("limits.velocty[3]=0.1", "did you mean 'limits.velocity[3]'?"),
        ("limits.velocity[3]=-1", "limits.velocity[3] = -1: expected a positive finite number"),
        ("limits.velocity[3]", "--set 'limits.velocity[3]': expected PATH=VALUE, e.g."),
    ],
)
def test_a_bad_set_is_one_line_and_exit_2_before_planning(expression, message, capsys):
    assert main(["plan", PAPER, "--set", expression]) == EXIT_INVALID
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("mwr-opt plan: error: ")
    assert message in captured.err and captured.err.count("\n") == 1
