"""Sweeps: --set parsing, with_values, problem_to_mapping, rows, executors, journal, CLI, plots."""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import matplotlib.image
import numpy as np
import pandas as pd
import pytest
from conftest import PROBLEM_FILES, REPO

import mwr_opt.sweeps.evaluate as sweep_evaluate
import mwr_opt.sweeps.executors as sweep_executors
import mwr_opt.sweeps.journal as sweep_journal
from mwr_opt.cli import EXIT_INVALID, EXIT_OK, main
from mwr_opt.errors import ProblemError
from mwr_opt.plots import PlotError, sweep_figure
from mwr_opt.problem import (
    Problem,
    load_problem,
    problem_from_mapping,
    problem_to_mapping,
    with_values,
)
from mwr_opt.screw import speed_interval
from mwr_opt.sweeps import (
    RESULT_COLUMNS,
    SweepError,
    SweepInterrupted,
    journal_path,
    make_points,
    parse_assignment,
    read_journal,
    sweep,
)

PAPER = REPO / "problems" / "paper_line.toml"
V3 = "limits.velocity[3]"
# θ3's velocity limit [rad/s]: below 1 mm/s / a3 = 0.002857 rad/s the paper's seam is too fast
V3_VALUES = [0.001, 0.002, 0.003, 0.01, 0.1, 0.3]
TIMING = ["solve_time_s"]  # differs between runs


@pytest.fixture(scope="module")
def paper() -> Problem:
    return load_problem(PAPER)


@pytest.fixture(scope="module")
def serial_rows(paper: Problem) -> pd.DataFrame:
    """The 6-point feasibility sweep of θ3's limit, plus one invalid (negative) limit."""
    return sweep(
        paper,
        {V3: [*V3_VALUES, -0.1]},
        feasibility_only=True,
        executor="serial",
        progress=False,
    )


def _same_rows(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.drop(columns=TIMING), b.drop(columns=TIMING))


# --------------------------------------------------------------------------- --set


@pytest.mark.parametrize(
    ("text", "grid"),
    [
        ("limits.velocity[3]=0.001:0.02:20", tuple(np.linspace(0.001, 0.02, 20))),
        ("limits.velocity[3]=0.001:0.1:3:log", (0.001, 0.01, 0.1)),
        ("planner.step=0.1,0.05, 0.02", (0.1, 0.05, 0.02)),
        ("planner.weights.vehicle=2", (2,)),
        ("planner.objective=track,min_time", ("track", "min_time")),
        ('name="a:b"', ("a:b",)),
    ],
)
def test_set_forms(text: str, grid: tuple) -> None:
    parameter = parse_assignment(text)
    assert parameter.path == text.split("=")[0] and parameter.expression == text
    if isinstance(grid[0], str):
        assert parameter.grid() == grid
    else:
        assert parameter.grid() == pytest.approx(grid, rel=1e-12)


def test_random_range_needs_no_count() -> None:
    parameter = parse_assignment("limits.velocity[3]=0.001:0.1:log", mode="random")
    rng = np.random.default_rng(7)
    draws = [parameter.draw(rng) for _ in range(200)]
    assert all(0.001 <= value <= 0.1 for value in draws)
    assert sum(value < 0.01 for value in draws) > 60  # log-uniform: half the draws below 0.01


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("limits.velocity[3]", "expected PATH=VALUES"),
        ("limits.velocity[3]=", "no values after"),
        ("limits velocity=1", "is not a key path"),
        ("limits.velocity[3]=0.001:0.02", "a grid range needs a COUNT"),
        ("limits.velocity[3]=0.001:0.02:1", "COUNT = '1' is not a whole number from 2"),
        ("limits.velocity[3]=0.001:0.02:2.5", "COUNT = '2.5'"),
        ("limits.velocity[3]=a:0.02:5", "START = 'a' is not a finite number"),
        ("limits.velocity[3]=0.1:inf:5", "STOP = 'inf' is not a finite number"),
        ("limits.velocity[3]=0.1:0.1:5", "START = STOP"),
        ("limits.velocity[3]=0:0.1:5:log", "needs START > 0"),
        ("limits.velocity[3]=1:2:3:4:5", "is not a range"),
        ("limits.velocity[3]=0.1,,0.2", "an empty item"),
        ("limits.velocity[3]=0.1,fast", "mixed values"),
    ],
)
def test_bad_set_says_what_where_and_the_forms(text: str, says: str) -> None:
    with pytest.raises(SweepError) as caught:
        parse_assignment(text)
    message = str(caught.value)
    assert says in message
    assert message.startswith(f"--set {text!r}: ")
    assert caught.value.expression == text


def test_grid_runs_the_last_parameter_fastest_with_stable_ids(paper: Problem) -> None:
    parameters = [
        parse_assignment("limits.velocity[3]=0.1,0.2"),
        parse_assignment("planner.step=1,2,3"),
    ]
    points = make_points(paper, parameters)
    assert [tuple(p.values.values()) for p in points] == [
        (0.1, 1),
        (0.1, 2),
        (0.1, 3),
        (0.2, 1),
        (0.2, 2),
        (0.2, 3),
    ]
    assert [p.index for p in points] == list(range(6))
    assert len({p.point_id for p in points}) == 6
    assert [p.point_id for p in make_points(paper, parameters)] == [p.point_id for p in points]


def test_random_points_repeat_with_the_seed(paper: Problem) -> None:
    parameters = [parse_assignment("limits.velocity[3]=0.01:0.5", mode="random")]
    first = make_points(paper, parameters, "random", samples=5, seed=3)
    assert [p.values for p in make_points(paper, parameters, "random", 5, 3)] == [
        p.values for p in first
    ]
    assert [p.values for p in make_points(paper, parameters, "random", 5, 4)] != [
        p.values for p in first
    ]
    with pytest.raises(SweepError, match="needs a sample count"):
        make_points(paper, parameters, "random")
    with pytest.raises(SweepError, match="needs mode 'random'"):
        make_points(paper, [parse_assignment("planner.step=0.1")], "grid", samples=3)


def test_whole_number_entries_get_whole_numbers(paper: Problem) -> None:
    steps = make_points(paper, [parse_assignment("planner.nlp_segments=50:200:4")])
    assert [p.values["planner.nlp_segments"] for p in steps] == [50, 100, 150, 200]
    assert all(isinstance(p.values["planner.nlp_segments"], int) for p in steps)
    with pytest.raises(SweepError, match=r"takes whole numbers, but this range gives 5\.5"):
        make_points(paper, [parse_assignment("planner.nlp_segments=1:10:3")])


# --------------------------------------------------------------------------- with_values


def _assert_same_problem(a: Problem, b: Problem) -> None:
    assert (a.name, a.description, a.geometry, a.planner) == (
        b.name,
        b.description,
        b.geometry,
        b.planner,
    )
    for name in (
        "velocity_min",
        "velocity_max",
        "acceleration",
        "jerk",
        "position_min",
        "position_max",
    ):
        np.testing.assert_array_equal(getattr(a.limits, name), getattr(b.limits, name))
    np.testing.assert_array_equal(a.start_q, b.start_q)
    np.testing.assert_array_equal(a.seam.velocity, b.seam.velocity)
    assert a.seam.duration == b.seam.duration


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=[p.stem for p in PROBLEM_FILES])
def test_problem_to_mapping_round_trips(path: Path) -> None:
    problem = load_problem(path)
    mapping = problem_to_mapping(problem)
    json.dumps(mapping)  # plain values only
    _assert_same_problem(problem_from_mapping(mapping, problem.source), problem)


def test_asymmetric_limits_round_trip_as_min_and_max(paper: Problem) -> None:
    problem = with_values(paper, {"limits.velocity_min[3]": -0.2})
    mapping = problem_to_mapping(problem)
    assert "velocity" not in mapping["limits"]
    assert mapping["limits"]["velocity_min"][3] == -0.2
    assert mapping["limits"]["velocity_max"][3] == 0.5
    _assert_same_problem(problem_from_mapping(mapping), problem)


def test_with_values_sets_each_path(paper: Problem) -> None:
    changed = with_values(
        paper,
        {
            V3: 0.2,
            "planner.step": 0.05,
            "seam.velocity[0]": 0.002,
            "planner.weights.vehicle": 2.0,
            "planner.objective": "min_time",
        },
    )
    assert changed.limits.velocity_max[3] == 0.2 and changed.limits.velocity_min[3] == -0.2
    assert changed.planner.step == 0.05 and changed.planner.objective == "min_time"
    # the speed is not the geometry: the seam keeps its length
    assert changed.seam.velocity[0] == 0.002 and changed.seam.length == paper.seam.length
    assert changed.planner.weights.vehicle == 2.0 and changed.source == paper.source
    assert paper.limits.velocity_max[3] == 0.5  # the original is untouched


def test_seam_length_and_degrees_are_other_forms(paper: Problem) -> None:
    faster = with_values(paper, {"seam.length": 0.05, "seam.velocity[0]": 0.002})
    assert faster.seam.length == pytest.approx(0.05, rel=1e-15) and faster.seam.duration == 25.0
    turned = with_values(paper, {"start.q_deg[2]": -50.0})
    assert turned.start_q[2] == pytest.approx(math.radians(-50.0), rel=1e-15)
    assert turned.start_q[3] == pytest.approx(paper.start_q[3], rel=1e-14)


@pytest.mark.parametrize(
    ("assignments", "key"),
    [
        ({V3: -0.1}, V3),
        ({V3: "fast"}, V3),
        ({"planner.step": 0.0}, "planner.step"),
        ({"planner.nlp_segments": 2.5}, "planner.nlp_segments"),
        ({"planner.weights.margin": -1.0}, "planner.weights.margin"),
        ({"limits.velocity_min[3]": 0.6}, "limits.velocity_min[3]"),
        ({"limits.position_max[3]": 0.5}, "start.q[3]"),  # the start is now out of range
    ],
)
def test_bad_value_is_a_problem_error_naming_the_key(
    paper: Problem, assignments: dict, key: str
) -> None:
    with pytest.raises(ProblemError) as caught:
        with_values(paper, assignments)
    assert caught.value.key == key and caught.value.source == paper.source


@pytest.mark.parametrize(
    ("path", "says"),
    [
        ("limits.velocty[3]", "did you mean 'limits.velocity[3]'?"),
        ("planner.weights.vehicel", "did you mean 'planner.weights.vehicle'?"),
        ("limits.velocity[6]", "an index from 0 to 5 into limits.velocity"),
        ("planner.step[0]", "planner.step is not an array"),
        ("limits..velocity", "a key path"),
    ],
)
def test_unknown_path_is_a_problem_error_with_a_suggestion(
    paper: Problem, path: str, says: str
) -> None:
    with pytest.raises(ProblemError, match="<key path>") as caught:
        with_values(paper, {path: 1.0})
    assert caught.value.value == path and says in str(caught.value)


def test_sweep_refuses_an_unknown_path_before_running(paper: Problem) -> None:
    with pytest.raises(ProblemError, match=re.escape("did you mean 'limits.velocity[3]'")):
        sweep(paper, {"limits.velocty[3]": [0.1]}, executor="serial", progress=False)


# --------------------------------------------------------------------------- rows


def test_feasibility_rows_match_eq4_at_the_start(paper: Problem, serial_rows: pd.DataFrame) -> None:
    rows = serial_rows[serial_rows["ok"]]
    assert rows[V3].tolist() == V3_VALUES
    for _, row in rows.iterrows():
        upper = _eq4_at_start(with_values(paper, {V3: row[V3]}))
        # θ3 binds at the first sample: the seam's fastest speed is the start's Eq. 4 bound
        assert row["fastest_speed_m_s"] == pytest.approx(upper, rel=1e-12)
        assert (row["binding_joint"], row["binding_side"]) == ("theta3", "max")
        assert row["binding_s_m"] == 0.0
        assert bool(row["feasible"]) == (upper >= paper.seam.speed)
        assert row["status"] == ("feasible" if row["feasible"] else "infeasible")
        assert row["requested_speed_m_s"] == paper.seam.speed and row["ik_calls"] >= 0
    assert rows["feasible"].tolist() == [False, False, True, True, True, True]
    assert "infeasible weld speed" in rows["message"].iloc[0]


def test_a_failing_point_is_a_row_and_the_others_are_fine(
    paper: Problem, serial_rows: pd.DataFrame
) -> None:
    assert list(serial_rows.columns) == ["point_id", "index", V3, *RESULT_COLUMNS]
    failed = serial_rows[~serial_rows["ok"]]
    assert failed[V3].tolist() == [-0.1]
    with pytest.raises(ProblemError) as caught:
        with_values(paper, {V3: -0.1})
    row = failed.iloc[0]
    assert row["message"] == str(caught.value) and row["error_type"] == "ProblemError"
    assert (
        row["status"] == "error"
        and pd.isna(row["feasible"])
        and math.isnan(row["fastest_speed_m_s"])
    )
    assert serial_rows["ok"].sum() == len(V3_VALUES)


def test_an_unexpected_exception_is_a_row(paper: Problem, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(problem: Problem) -> dict:
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(sweep_evaluate, "_feasibility", broken)
    frame = sweep(paper, {V3: [0.1]}, feasibility_only=True, executor="serial", progress=False)
    assert frame["error_type"].tolist() == ["ZeroDivisionError"] and frame["message"][0] == "boom"


def _eq4_at_start(problem: Problem) -> float:
    limits = problem.limits
    return speed_interval(
        problem.geometry,
        problem.start_q,
        problem.seam.direction,
        limits.velocity_min,
        limits.velocity_max,
    ).upper


def test_full_plans_report_the_plan_and_the_eq4_speed(paper: Problem) -> None:
    values = [0.0005, 0.1]  # [rad/s]: 0.175 mm/s at most, then 35 mm/s
    full = sweep(paper, {V3: values}, executor="serial", progress=False)
    infeasible, feasible = full.iloc[0], full.iloc[1]
    slow, fast = (_eq4_at_start(with_values(paper, {V3: value})) for value in values)
    assert infeasible["status"] == "infeasible" and not infeasible["feasible"]
    assert infeasible["binding_joint"] == "theta3" and "velocity_max" in infeasible["message"]
    assert infeasible["fastest_speed_m_s"] == pytest.approx(slow, rel=1e-2)  # the min_time NLP's
    assert feasible["status"] == "feasible" and feasible["feasible"]
    # track: the fastest speed reported is Eq. 4 along the seam, as with feasibility_only
    assert feasible["fastest_speed_m_s"] == pytest.approx(fast, rel=1e-12)
    # the executed (servo) trajectory: its top speed along the seam and its duration
    assert feasible["weld_speed_m_s"] == pytest.approx(paper.seam.speed, rel=1e-9)
    assert feasible["duration_s"] > paper.seam.duration  # with its jerk-limited ramps
    assert feasible["nlp_speed_m_s"] == paper.seam.speed  # the intermediate NLP's
    assert feasible["retimed_duration_s"] > paper.seam.duration  # TOPP-RA's, intermediate
    assert feasible["duration_s"] != feasible["retimed_duration_s"]
    assert feasible["max_error_m"] < paper.planner.error_threshold


def test_process_executor_gives_the_serial_rows(paper: Problem, serial_rows: pd.DataFrame) -> None:
    frame = sweep(
        paper,
        {V3: [*V3_VALUES, -0.1]},
        feasibility_only=True,
        executor="process",
        workers=2,
        progress=False,
    )
    _same_rows(frame, serial_rows)
    assert frame.attrs["executor"] == "process" and frame.attrs["workers"] == 2


def test_dask_on_a_local_cluster_gives_the_serial_rows(
    paper: Problem, serial_rows: pd.DataFrame
) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, processes=False, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        frame = sweep(
            paper,
            {V3: [*V3_VALUES, -0.1]},
            feasibility_only=True,
            executor="dask",
            scheduler=cluster.scheduler_address,
            progress=False,
        )
    _same_rows(frame, serial_rows)


# --------------------------------------------------------------------------- files


_EVALUATE = sweep_evaluate.evaluate_point


def _count_points(monkeypatch: pytest.MonkeyPatch, interrupt_at: int | None = None) -> list[int]:
    """Record the indices the worker runs; raise KeyboardInterrupt at call ``interrupt_at + 1``."""
    run: list[int] = []

    def evaluate(problem, point, settings):
        if len(run) == interrupt_at:
            raise KeyboardInterrupt
        run.append(point.index)
        return _EVALUATE(problem, point, settings)

    monkeypatch.setattr(sweep_executors, "evaluate_point", evaluate)  # where the executors call it
    return run


def test_interrupted_sweep_keeps_the_finished_points_and_resumes(
    paper: Problem, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "results.parquet"
    arguments = {"feasibility_only": True, "executor": "serial", "out": out, "progress": False}
    _count_points(monkeypatch, interrupt_at=3)
    with pytest.raises(SweepInterrupted) as caught:
        sweep(paper, {V3: V3_VALUES}, **arguments)
    assert isinstance(caught.value, KeyboardInterrupt) and len(caught.value.frame) == 3
    assert len(pd.read_parquet(out)) == 3 and caught.value.journal == journal_path(out)
    header, rows, _ = read_journal(journal_path(out))
    assert header is not None and [row["index"] for row in rows] == [0, 1, 2]

    run = _count_points(monkeypatch)
    frame = sweep(paper, {V3: V3_VALUES}, resume=True, **arguments)
    assert run == [3, 4, 5]
    assert frame["index"].tolist() == list(range(6)) and frame["point_id"].is_unique
    assert frame.attrs["resumed_points"] == 3 and frame.attrs["new_points"] == 3
    _same_rows(pd.read_parquet(out), frame)


def test_ctrl_c_right_after_a_journal_line_keeps_that_row_in_the_results(
    paper: Problem, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "results.parquet"
    write = sweep_journal._Journal._write

    def write_then_interrupt(self, record):
        write(self, record)
        if record.get("index") == 2:  # the row is on disk; Ctrl-C lands before anything else
            raise KeyboardInterrupt

    monkeypatch.setattr(sweep_journal._Journal, "_write", write_then_interrupt)
    with pytest.raises(SweepInterrupted) as caught:
        sweep(
            paper,
            {V3: V3_VALUES},
            feasibility_only=True,
            executor="serial",
            out=out,
            progress=False,
        )
    _, journaled, _ = read_journal(journal_path(out))
    assert [row["index"] for row in journaled] == [0, 1, 2]
    assert caught.value.frame["index"].tolist() == [0, 1, 2]
    assert pd.read_parquet(out)["index"].tolist() == [0, 1, 2]


def test_a_torn_last_journal_line_is_ignored(paper: Problem, tmp_path: Path) -> None:
    out = tmp_path / "results.csv"
    arguments = {"feasibility_only": True, "executor": "serial", "out": out, "progress": False}
    complete = sweep(paper, {V3: V3_VALUES}, **arguments)
    journal = journal_path(out)
    lines = journal.read_bytes().splitlines(keepends=True)
    journal.write_bytes(b"".join(lines[:-2]) + lines[-2][: len(lines[-2]) // 2])  # crash mid-row
    _, rows, valid = read_journal(journal)
    assert len(rows) == 4 and valid == len(b"".join(lines[:-2]))

    frame = sweep(paper, {V3: V3_VALUES}, resume=True, **arguments)
    assert frame.attrs["new_points"] == 2 and frame["point_id"].is_unique
    _same_rows(frame, complete)
    _, rows, _ = read_journal(journal)  # the torn line is gone, every row parses
    assert sorted(row["index"] for row in rows) == list(range(6))
    assert len(pd.read_csv(out)) == 6


def test_existing_results_need_resume_or_force(paper: Problem, tmp_path: Path) -> None:
    out = tmp_path / "results.parquet"
    arguments = {"feasibility_only": True, "executor": "serial", "out": out, "progress": False}
    sweep(paper, {V3: [0.1, 0.2]}, **arguments)
    with pytest.raises(SweepError, match=r"already exist; resume .* or force"):
        sweep(paper, {V3: [0.1, 0.2]}, **arguments)
    with pytest.raises(SweepError, match=r"belongs to another sweep .*points 3 here, 2"):
        sweep(paper, {V3: [0.1, 0.2, 0.3]}, resume=True, **arguments)
    again = sweep(paper, {V3: [0.1, 0.2, 0.3]}, force=True, **arguments)
    assert len(again) == 3 and len(pd.read_parquet(out)) == 3
    with pytest.raises(SweepError, match=re.escape("unknown results file type '.txt'")):
        sweep(paper, {V3: [0.1]}, feasibility_only=True, out=tmp_path / "r.txt", progress=False)


# --------------------------------------------------------------------------- CLI


def test_cli_sweeps_200_points_with_a_plot(tmp_path: Path, capsys) -> None:
    out, png = tmp_path / "x.parquet", tmp_path / "x.png"
    argv = ["sweep", str(PAPER), "--set", f"{V3}=0.05:0.5:200", "--feasibility-only"]
    assert main([*argv, "--out", str(out), "--plot", str(png), "--quiet"]) == EXIT_OK
    report = capsys.readouterr().out
    assert "200 run now, 0 from the journal: 200 feasible, 0 infeasible, 0 failed" in report
    assert "fastest   175 mm/s at limits.velocity[3] = 0.5" in report
    assert "binding   theta3 velocity_max (200 points)" in report and "points/s" in report
    frame = pd.read_parquet(out)
    assert len(frame) == 200 and frame["point_id"].is_unique
    assert frame["fastest_speed_m_s"].to_numpy() == pytest.approx(
        0.35 * np.linspace(0.05, 0.5, 200)
    )
    assert matplotlib.image.imread(png).shape[2] in (3, 4)


@pytest.mark.parametrize(
    ("extra", "says"),
    [
        ([f"--set={V3}=0.1:0.2"], "a grid range needs a COUNT"),
        (["--set=limits.velocty[3]=0.1"], "did you mean 'limits.velocity[3]'?"),
        ([f"--set={V3}=0.1", "--strategy", "ik", "--feasibility-only"], "plans nothing"),
        ([f"--set={V3}=0.1", "--scheduler", "tcp://x:1"], "a scheduler is for executor 'dask'"),
        ([f"--set={V3}=0.1", "--plot", "x.png"], "--plot draws one or two swept parameters"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(
    tmp_path: Path, capsys, extra: list, says: str
) -> None:
    argv = ["sweep", str(PAPER), *extra, "--out", str(tmp_path / "x.csv"), "--quiet"]
    assert main(argv) == EXIT_INVALID
    err = capsys.readouterr().err.strip()
    assert err.startswith("mwr-opt sweep: error: ") and "\n" not in err and says in err


# The child restores Python's Ctrl-C handler: a shell may start it with SIGINT ignored.
_CHILD = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from mwr_opt.cli import main; sys.exit(main(sys.argv[1:]))"
)


def _start(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", _CHILD, *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _rows_in(journal: Path) -> int:
    return max(0, journal.read_bytes().count(b"\n") - 1) if journal.exists() else 0


def _stop_when(child: subprocess.Popen, journal: Path, rows: int, signum: int) -> tuple[str, str]:
    """Send ``signum`` once the journal holds ``rows`` rows; the child's output."""
    deadline = time.monotonic() + 60
    while _rows_in(journal) < rows and child.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert child.poll() is None, "the sweep finished before it could be stopped"
    child.send_signal(signum)
    return child.communicate(timeout=30)


def test_cli_interrupted_then_killed_then_resumed_runs_every_point_once(tmp_path: Path) -> None:
    out = tmp_path / "full.parquet"
    journal = journal_path(out)
    argv = ["sweep", str(PAPER), "--set", f"{V3}=0.05:0.5:40", "--out", str(out), "--quiet"]

    child = _start(argv)  # Ctrl-C: exit 130, the finished points saved
    _, err = _stop_when(child, journal, 5, signal.SIGINT)
    assert child.returncode == 130 and "--resume to finish" in err and "Traceback" not in err
    saved = pd.read_parquet(out)
    assert len(saved) >= 5 and saved["point_id"].is_unique

    child = _start([*argv, "--resume"])  # killed outright halfway: only the journal is left
    _stop_when(child, journal, 20, signal.SIGKILL)
    assert child.returncode == -signal.SIGKILL
    killed_at = _rows_in(journal)
    assert 20 <= killed_at < 40

    finished = subprocess.run(
        [sys.executable, "-c", _CHILD, *argv, "--resume"], capture_output=True, text=True
    )
    assert finished.returncode == EXIT_OK, finished.stderr
    assert f"{40 - killed_at} run now, {killed_at} from the journal: 40 feasible" in finished.stdout
    frame = pd.read_parquet(out)
    assert frame["index"].tolist() == list(range(40)) and frame["point_id"].is_unique
    _, rows, _ = read_journal(journal)
    assert sorted(row["index"] for row in rows) == list(range(40))  # no point ran twice
    assert journal.read_bytes().count(b"\n") == 41  # the header and one line per point


# --------------------------------------------------------------------------- figure


def test_line_figure_marks_binding_failed_and_requested(serial_rows: pd.DataFrame) -> None:
    fig = sweep_figure(serial_rows, V3)
    (ax,) = fig.axes
    labels = [line.get_label() for line in ax.get_lines()]
    assert "theta3 velocity_max" in labels and "failed" in labels
    assert "requested speed" in labels and "infeasible (open)" in labels
    assert ax.get_xlabel() == "limits.velocity[3] [rad/s]"
    assert ax.get_ylabel() == "fastest weld speed [mm/s]"


def test_heatmap_over_two_parameters(paper: Problem) -> None:
    frame = sweep(
        paper,
        {V3: [0.001, 0.01, 0.1], "limits.velocity[4]": [-0.1, 0.002, 0.02, 0.2]},
        feasibility_only=True,
        executor="serial",
        progress=False,
    )
    fig = sweep_figure(frame, V3, "limits.velocity[4]")
    heatmap, binding = fig.axes[0], fig.axes[1]
    assert heatmap.get_title() == "fastest weld speed" and "binding" in binding.get_title()
    assert heatmap.get_xscale() == "log" and heatmap.get_yscale() == "linear"
    legend = [text.get_text() for text in binding.get_legend().get_texts()]
    assert {"theta3 velocity_max", "theta4 velocity_min", "infeasible"} <= set(legend)
    with pytest.raises(PlotError, match=re.escape("share a value of (limits.velocity[3])")):
        sweep_figure(frame, V3)
    with pytest.raises(PlotError, match=re.escape("no column 'planner.step'")):
        sweep_figure(frame, "planner.step")
