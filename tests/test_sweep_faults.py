"""Sweeps under faults (a killed worker, a hanging point, a full disk, an unwritable path) and
determinism (the same rows bit for bit from every executor and worker count)."""

from __future__ import annotations

import dataclasses
import errno
import multiprocessing
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import REPO

import mwr_opt.sweeps.executors as sweep_executors
import mwr_opt.sweeps.journal as sweep_journal
from mwr_opt.cli import EXIT_INVALID, main
from mwr_opt.problem import Problem, load_problem
from mwr_opt.strategies import plan
from mwr_opt.sweeps import (
    TIMEOUT_STATUS,
    WORKER_DIED_STATUS,
    Point,
    SweepError,
    SweepIOError,
    journal_path,
    read_journal,
    sweep,
)

PAPER = REPO / "problems" / "paper_line.toml"
V3 = "limits.velocity[3]"
V3_VALUES = [0.001, 0.002, 0.003, 0.01, 0.1, 0.3, 0.4, 0.5]  # [rad/s]
FAST = {"feasibility_only": True, "progress": False}

pytestmark = pytest.mark.skipif(
    multiprocessing.get_start_method() != "fork",
    reason="the fault hook reaches the workers by fork",
)


@pytest.fixture(scope="module")
def paper() -> Problem:
    return load_problem(PAPER)


def _journal_indices(out: Path) -> list[int]:
    header, rows, _ = read_journal(journal_path(out))
    assert header is not None
    return sorted(row["index"] for row in rows)


def _exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


# --------------------------------------------------------------------------- a killed worker


def test_a_worker_killed_mid_point_is_a_row_and_the_sweep_goes_on(
    paper: Problem, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pid_file = tmp_path / "pid"

    def hang_at_2(point: Point) -> None:  # in the worker: say who runs point 2, then wait
        if point.index == 2:
            pid_file.write_text(str(os.getpid()))
            time.sleep(60)

    def kill_from_outside() -> None:
        deadline = time.monotonic() + 30
        while not pid_file.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.05)
        os.kill(int(pid_file.read_text()), signal.SIGKILL)

    monkeypatch.setattr(sweep_executors, "_FAULT_HOOK", hang_at_2)
    killer = threading.Thread(target=kill_from_outside)
    killer.start()
    out = tmp_path / "r.parquet"
    started = time.monotonic()
    frame = sweep(paper, {V3: V3_VALUES}, executor="process", workers=2, out=out, **FAST)
    killer.join()
    assert time.monotonic() - started < 20  # it did not wait for the hanging point
    assert frame["index"].tolist() == list(range(len(V3_VALUES)))
    died = frame[frame["status"] == WORKER_DIED_STATUS]
    assert died["index"].tolist() == [2] and not died["ok"].any()
    assert died["error_type"].tolist() == ["WorkerDied"]
    assert "worker process running this point died (killed by SIGKILL)" in died["message"][2]
    assert frame.drop(index=2)["ok"].all()  # the others ran, on the new worker too
    assert _journal_indices(out) == list(range(len(V3_VALUES)))  # each row once, none lost
    assert len(pd.read_parquet(out)) == len(V3_VALUES)
    assert not multiprocessing.active_children()


# --------------------------------------------------------------------------- a hanging point


def _hang_at_1(point: Point) -> None:
    if point.index == 1:
        Path(os.environ["MWR_TEST_PID_FILE"]).write_text(str(os.getpid()))
        time.sleep(60)


@pytest.mark.parametrize("executor", ["process", "serial"])
def test_a_hanging_point_times_out_and_the_sweep_goes_on(
    paper: Problem, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, executor: str
) -> None:
    pid_file = tmp_path / "pid"
    monkeypatch.setenv("MWR_TEST_PID_FILE", str(pid_file))
    monkeypatch.setattr(sweep_executors, "_FAULT_HOOK", _hang_at_1)
    out = tmp_path / "r.csv"
    started = time.monotonic()
    workers = 2 if executor == "process" else None  # serial: workers would change nothing
    frame = sweep(
        paper, {V3: V3_VALUES}, executor=executor, workers=workers, out=out, timeout=0.5, **FAST
    )
    assert time.monotonic() - started < 15
    timed_out = frame[frame["status"] == TIMEOUT_STATUS]
    assert timed_out["index"].tolist() == [1] and not timed_out["ok"].any()
    row = timed_out.iloc[0]
    assert (
        row["error_type"] == "PointTimeout" and "longer than the timeout of 0.5 s" in row["message"]
    )
    assert 0.5 <= row["solve_time_s"] < 5
    assert frame.drop(index=1)["ok"].all()
    assert _journal_indices(out) == list(range(len(V3_VALUES)))
    if executor == "process":
        assert "its worker process was killed and replaced" in row["message"]
        assert not _exists(int(pid_file.read_text()))  # the hanging worker is gone
        assert not multiprocessing.active_children()


def test_cli_reports_the_timed_out_point_and_exits_0(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    monkeypatch.setenv("MWR_TEST_PID_FILE", str(tmp_path / "pid"))
    monkeypatch.setattr(sweep_executors, "_FAULT_HOOK", _hang_at_1)
    argv = ["sweep", str(PAPER), "--set", f"{V3}=0.1:0.5:5", "--feasibility-only", "--quiet"]
    out = tmp_path / "r.csv"
    assert main([*argv, "--timeout", "0.5", "--workers", "2", "--out", str(out)]) == 0
    report = capsys.readouterr().out
    assert "4 feasible, 0 infeasible, 1 failed" in report
    assert "failed    1 point: PointTimeout × 1" in report
    assert "point 1 (limits.velocity[3] = 0.2): the point ran longer than the timeout" in report
    assert main([*argv, "--timeout", "0", "--out", str(tmp_path / "s.csv")]) == EXIT_INVALID
    assert "timeout = 0.0: expected a number of seconds above 0" in capsys.readouterr().err


def test_a_fast_sweep_with_a_timeout_gives_the_rows_without_one(paper: Problem) -> None:
    plain = sweep(paper, {V3: V3_VALUES}, executor="process", workers=2, **FAST)
    limited = sweep(paper, {V3: V3_VALUES}, executor="process", workers=2, timeout=30, **FAST)
    columns = ["solve_time_s"]
    pd.testing.assert_frame_equal(plain.drop(columns=columns), limited.drop(columns=columns))


@pytest.mark.parametrize(
    ("timeout", "executor", "says"),
    [
        (0, "process", "timeout = 0: expected a number of seconds above 0"),
        (float("nan"), "serial", "expected a number of seconds above 0"),
        (5, "dask", "a timeout is for executors 'process' and 'serial'"),
    ],
)
def test_bad_timeout_is_a_sweep_error(
    paper: Problem, timeout: float, executor: str, says: str
) -> None:
    with pytest.raises(SweepError, match=says):
        sweep(paper, {V3: [0.1]}, executor=executor, timeout=timeout, **FAST)


# --------------------------------------------------------------------------- a full disk


class _FullDisk:
    """A journal file object whose writes fail with ENOSPC after ``room`` of them."""

    def __init__(self, handle, room: int) -> None:
        self.handle, self.room = handle, room

    def write(self, data: bytes) -> int:
        if self.room == 0:
            self.handle.write(data[: len(data) // 2])  # what a full disk may leave: a torn line
            self.handle.flush()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.room -= 1
        return self.handle.write(data)

    def __getattr__(self, name: str):
        return getattr(self.handle, name)


def _fill_disk_after(monkeypatch: pytest.MonkeyPatch, rows: int) -> None:
    """The journal takes its header and ``rows`` rows, then the disk is full."""

    def full_open(*args, **kwargs) -> _FullDisk:
        return _FullDisk(open(*args, **kwargs), rows + 1)

    monkeypatch.setattr(sweep_journal, "open", full_open, raising=False)  # the journal's open


@pytest.mark.parametrize("executor", ["serial", "process"])
def test_a_full_disk_stops_the_sweep_and_keeps_the_journaled_rows(
    paper: Problem, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, executor: str
) -> None:
    out = tmp_path / "r.parquet"
    workers = 2 if executor == "process" else None  # serial: workers would change nothing
    arguments = {"executor": executor, "workers": workers, "out": out, **FAST}
    _fill_disk_after(monkeypatch, 3)
    with pytest.raises(SweepIOError) as caught:
        sweep(paper, {V3: V3_VALUES}, **arguments)
    error = caught.value
    assert error.path == journal_path(out) and error.errno == errno.ENOSPC and error.kept == 3
    assert str(error).startswith(f"{journal_path(out)}: cannot append to the journal")
    assert "No space left on device [ENOSPC]" in str(error) and "3 rows journaled" in str(error)
    kept = _journal_indices(out)  # the torn line is left out
    assert len(kept) == 3 and sorted(pd.read_parquet(out)["index"]) == kept
    assert not multiprocessing.active_children()  # the workers were stopped

    monkeypatch.undo()  # room again: resume runs the rest
    frame = sweep(paper, {V3: V3_VALUES}, resume=True, **arguments)
    assert frame.attrs["resumed_points"] == 3 and frame.attrs["new_points"] == 5
    assert _journal_indices(out) == list(range(len(V3_VALUES)))


def test_cli_full_disk_exits_2_with_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    out = tmp_path / "r.csv"
    _fill_disk_after(monkeypatch, 2)
    argv = ["sweep", str(PAPER), "--set", f"{V3}=0.1:0.5:6", "--feasibility-only"]
    assert main([*argv, "--executor", "serial", "--out", str(out), "--quiet"]) == EXIT_INVALID
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"mwr-opt sweep: error: {journal_path(out)}: cannot append")
    assert "\n" not in err and "No space left on device" in err and "--resume" in err
    assert _journal_indices(out) == [0, 1]


# --------------------------------------------------------------------------- unwritable paths


def test_an_unwritable_journal_is_a_sweep_io_error_before_any_point(
    paper: Problem, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def read_only(*args, **kwargs):  # a read-only folder (as root, chmod would not stop us)
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(args[0]))

    ran: list[int] = []
    monkeypatch.setattr(sweep_executors, "_FAULT_HOOK", lambda point: ran.append(point.index))
    monkeypatch.setattr(sweep_journal, "open", read_only, raising=False)
    out = tmp_path / "r.parquet"
    with pytest.raises(SweepIOError, match=r"r\.parquet\.jsonl: cannot write the journal \(Perm"):
        sweep(paper, {V3: V3_VALUES}, executor="serial", out=out, **FAST)
    assert ran == [] and not out.exists()


def test_a_folder_in_the_way_of_the_journal_is_a_sweep_io_error(
    paper: Problem, tmp_path: Path
) -> None:
    out = tmp_path / "r.parquet"
    journal_path(out).mkdir()
    with pytest.raises(SweepIOError, match=r"r\.parquet\.jsonl: cannot remove the old file \(Is a"):
        sweep(paper, {V3: V3_VALUES}, executor="serial", out=out, force=True, **FAST)


@pytest.mark.parametrize(
    ("where", "says"), [("file/x.csv", "does not exist"), ("gone/x.csv", "does not exist")]
)
def test_cli_unwritable_path_exits_2_with_one_line(
    tmp_path: Path, capsys, where: str, says: str
) -> None:
    (tmp_path / "file").write_text("a file, not a folder")
    argv = ["sweep", str(PAPER), "--set", f"{V3}=0.1", "--feasibility-only", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / where)]) == EXIT_INVALID
    err = capsys.readouterr().err.strip()
    assert err.startswith("mwr-opt sweep: error: ") and "\n" not in err and says in err


def test_results_file_that_cannot_be_written_keeps_the_journal(
    paper: Problem, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "r.parquet"

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(pd.DataFrame, "to_parquet", full)
    with pytest.raises(SweepIOError, match=r"r\.parquet: cannot write the results \(No space"):
        sweep(paper, {V3: V3_VALUES}, executor="serial", out=out, **FAST)
    assert _journal_indices(out) == list(range(len(V3_VALUES)))
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["r.parquet.jsonl"]


# --------------------------------------------------------------------------- lanes


def _points(count: int) -> list[Point]:
    return [Point(index=i, point_id=f"p{i}", values={V3: 0.1}) for i in range(count)]


def test_lanes_give_each_worker_a_run_of_neighbours_then_the_far_end_of_the_longest():
    lanes = sweep_executors._Lanes(_points(10), 3)  # runs 0–2, 3–5, 6–9

    def take(lane: int) -> int:
        point = lanes.take(lane)
        assert point is not None
        return point.index

    assert [take(0), take(0), take(0)] == [0, 1, 2]
    assert take(1) == 3 and take(2) == 6
    assert take(0) == 9  # its own run is done: the last of the longest (7–9)
    assert take(0) == 5  # 4–5 and 7–8 are as long: the first of them
    first, second = lanes.take(1), lanes.take(1)  # 4, then 8 (its own run is done)
    assert first is not None and second is not None and (first.index, second.index) == (4, 8)
    lanes.put_back(1, [first, second])  # a dead worker's points: first again, in order
    assert [take(1), take(1), take(1)] == [4, 8, 7]
    assert not lanes and lanes.take(0) is None and lanes.take(2) is None


def test_each_worker_runs_its_own_run_of_points_and_every_point_once(
    paper: Problem, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    log = tmp_path / "ran"

    def record(point: Point) -> None:  # in the worker: who runs which point, in order
        with log.open("a") as handle:
            handle.write(f"{os.getpid()} {point.index}\n")

    monkeypatch.setattr(sweep_executors, "_FAULT_HOOK", record)
    values = list(np.linspace(0.05, 0.5, 40))
    frame = sweep(paper, {V3: values}, executor="process", workers=2, **FAST)
    assert frame["ok"].all() and frame["index"].tolist() == list(range(40))
    runs: dict[str, list[int]] = {}
    for line in log.read_text().splitlines():
        pid, index = line.split()
        runs.setdefault(pid, []).append(int(index))
    assert sorted(i for indices in runs.values() for i in indices) == list(range(40))
    assert sorted(indices[0] for indices in runs.values()) == [0, 20]  # one lane each
    for indices in runs.values():  # its own lane in order, then the other's from its end
        start = indices[0]
        own = 1
        while own < len(indices) and indices[own] == indices[own - 1] + 1:
            own += 1
        assert indices[own - 1] < start + 20
        stolen = indices[own:]
        assert stolen == sorted(stolen, reverse=True)
        assert not any(start <= i < start + 20 for i in stolen)


def test_the_sweeps_own_work_runs_once_beside_the_workers(paper: Problem) -> None:
    from mwr_opt.sweeps.evaluate import PointSettings

    threads: list[threading.Thread] = []
    ran = threading.Event()

    def own_work() -> None:
        threads.append(threading.current_thread())
        ran.set()

    settings = PointSettings(feasibility_only=True)
    rows = list(sweep_executors._run_processes(paper, _points(3), settings, 2, meanwhile=own_work))
    assert sorted(row["index"] for row in rows) == [0, 1, 2] and all(row["ok"] for row in rows)
    assert ran.wait(10) and len(threads) == 1
    assert threads[0] is not threading.main_thread()  # beside the rows, not in their way
    assert not list(sweep_executors._run_processes(paper, [], settings, 2, meanwhile=own_work))
    assert len(threads) == 1  # no points: no workers, nothing to overlap


# --------------------------------------------------------------------------- determinism


def test_full_plans_are_bit_identical_across_executors_and_worker_counts(
    paper: Problem,
) -> None:
    values = {V3: [0.002, 0.01, 0.1], "seam.length": [0.03, 0.05]}  # 6 full plans
    frames = [
        sweep(paper, values, executor="serial", progress=False),
        sweep(paper, values, executor="process", workers=1, progress=False),
        sweep(paper, values, executor="process", workers=2, progress=False),
    ]
    assert frames[0]["ok"].all() and frames[0]["duration_s"].notna().sum() >= 4
    first = frames[0].drop(columns=["solve_time_s"])
    for frame in frames[1:]:
        pd.testing.assert_frame_equal(first, frame.drop(columns=["solve_time_s"]), check_exact=True)


def test_plan_twice_gives_bit_identical_arrays(paper: Problem) -> None:
    a, b = plan(paper), plan(paper)

    def arrays(solution):
        """Every array of the solution and of its typed parts, by dotted name."""
        found = {}
        for owner, prefix in [(solution, "")] + [
            (getattr(solution, p), f"{p}.") for p in ("ik_corrections", "nlp", "servo")
        ]:
            for item in dataclasses.fields(owner):
                value = getattr(owner, item.name)
                if isinstance(value, np.ndarray):
                    found[prefix + item.name] = value
        return found

    arrays_a, arrays_b = arrays(a), arrays(b)
    assert len(arrays_a) >= 20
    for name, value in arrays_a.items():
        assert np.array_equal(value, arrays_b[name]), name
    assert a.stats.velocity_margin == b.stats.velocity_margin
    assert a.stats.max_position_error_m == b.stats.max_position_error_m


# --------------------------------------------------------------------------- preloaded workers

_FIRST_POINT_IMPORTS = """
import json, os, sys
import mwr_opt.sweeps.executors as executors
from mwr_opt.problem import load_problem
from mwr_opt.sweeps import sweep

evaluate = executors.evaluate_point

def recording(problem, point, settings):  # in the worker: what its point imports
    before = set(sys.modules)
    row = evaluate(problem, point, settings)
    new = sorted(name for name in set(sys.modules) - before
                 if name.split(".")[0] in ("mwr_opt", "casadi", "toppra", "ruckig"))
    with open(os.environ["MWR_TEST_IMPORTS"], "a") as handle:
        record = {"pid": os.getpid(), "index": point.index, "ok": row["ok"], "new": new}
        handle.write(json.dumps(record) + "\\n")
    return row

executors.evaluate_point = recording
sweep(load_problem(sys.argv[1]), {"limits.velocity[3]": [0.1, 0.2]}, feasibility_only=
      sys.argv[2] == "feasibility", executor="process", workers=2, progress=False)
"""


@pytest.mark.parametrize("kind", ["full", "feasibility"])
def test_forked_workers_import_nothing_at_their_first_point(tmp_path: Path, kind: str) -> None:
    """A fresh process: without the preload each worker imported the pipeline (the strategy,
    CasADi's NLP, toppra, Ruckig) at its first point."""
    import json
    import subprocess
    import sys

    log = tmp_path / "imports.jsonl"
    subprocess.run(
        [sys.executable, "-c", _FIRST_POINT_IMPORTS, str(PAPER), kind],
        check=True,
        env={**os.environ, "MWR_TEST_IMPORTS": str(log)},
        timeout=120,
    )
    records = [json.loads(line) for line in log.read_text().splitlines()]
    assert sorted(record["index"] for record in records) == [0, 1]
    assert len({record["pid"] for record in records}) == 2  # one point each: both first
    assert all(record["ok"] for record in records)
    assert [record["new"] for record in records] == [[], []]
