"""Controller exports read back by independent readers and compared with the solution.

Readers: pandas (CSV), pyarrow (Parquet), ``yaml.safe_load`` (the JointTrajectory), the
rosbags reader and the ``mcap`` package's reader with its own ROS 2 decoder (the bag).
References written here from the contract: the knots of a rate (the servo samples nearest
to k / rate, the first, the last, both sides of every phase change), the controller's
quintic replay (scipy's ``BPoly.from_derivatives`` through positions, velocities and
accelerations), the TCP and torch direction (``conftest.contract_fk``), the arc-on phases
(dwell and weld).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml
from conftest import REPO, contract_fk
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.interpolate import BPoly
from scipy.spatial.transform import Rotation

from mwr_opt import export_solution
from mwr_opt.cli import EXIT_INVALID, EXIT_OK, main
from mwr_opt.coordinates import JOINT_NAMES, JOINT_UNITS
from mwr_opt.exports import ExportError, RateError, decimate
from mwr_opt.problem import Problem, load_problem, with_values
from mwr_opt.solution import PHASES, Solution
from mwr_opt.strategies import plan

PAPER = REPO / "problems" / "paper_line.toml"
JOB = REPO / "problems" / "jobs" / "two_seams.toml"
ARC_ON_NAMES = ("dwell", "weld")
"""The phases with the arc on (the contract of docs/design.md, "The weld as a process")."""


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def paper() -> tuple[Problem, Solution]:
    """The paper problem planned with the optimal strategy (50 s, 50 027 servo samples)."""
    problem = load_problem(PAPER)
    return problem, plan(problem, "optimal")


@pytest.fixture(scope="module")
def short() -> tuple[Problem, Solution]:
    """The paper problem on a 10 mm seam (10 s): a few thousand servo samples."""
    problem = with_values(load_problem(PAPER), {"seam.length": 0.01})
    return problem, plan(problem, "optimal")


@pytest.fixture(scope="module")
def job() -> tuple[Problem, Solution]:
    """The two-seam job: approach, dwells, welds, retracts and a transit between."""
    problem = load_problem(JOB)
    return problem, plan(problem)


@pytest.fixture(scope="module")
def small_job() -> tuple[Problem, Solution]:
    """The two-seam job with 20 mm seams 0.38 m apart: every phase in 33 s of motion."""
    changes = {
        "seams[0].end": [0.5, 0.02, 0.05],
        "seams[1].start": [0.5, 0.4, 0.05],
        "seams[1].end": [0.5, 0.42, 0.05],
    }
    problem = with_values(load_problem(JOB), changes)
    return problem, plan(problem)


@pytest.fixture(scope="module")
def saved(paper: tuple[Problem, Solution], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The paper plan as a solution file (it names the problem file it was planned from)."""
    path = tmp_path_factory.mktemp("solutions") / "paper.npz"
    paper[1].save(path)
    return path


# --------------------------------------------------------------------------- references


def servo_period(solution: Solution) -> float:
    return float(np.median(np.diff(solution.servo.t)))


def expected_knots(solution: Solution, rate: float) -> np.ndarray:
    """The knots of ``rate`` from the contract: nearest to k / rate, first, last, phase changes."""
    servo = solution.servo
    period = servo_period(solution)
    duration = servo.t[-1] - servo.t[0]
    grid = np.arange(int(np.floor(duration * rate + 1e-9)) + 1) / rate
    nearest = np.clip(np.round(grid / period).astype(int), 0, len(servo.t) - 1)
    phase = servo.phases()
    seam = np.zeros(len(phase)) if servo.seam is None else servo.seam
    change = np.flatnonzero((np.diff(phase) != 0) | (np.diff(seam) != 0))
    return np.unique(np.concatenate([nearest, [0, len(servo.t) - 1], change, change + 1]))


def assert_knots_of_rate(actual: np.ndarray, solution: Solution, rate: float) -> None:
    """``actual`` are the knots of ``rate``, a sample half a period from k / rate either one."""
    expected = expected_knots(solution, rate)
    assert len(actual) == len(expected)
    differ = actual != expected
    if not differ.any():
        return
    assert np.all(np.abs(actual[differ] - expected[differ]) == 1)
    t = solution.servo.t - solution.servo.t[0]
    middle = (t[actual[differ]] + t[expected[differ]]) / 2
    np.testing.assert_allclose(middle, np.round(middle * rate) / rate, atol=1e-9)  # ties


def replay(times: np.ndarray, q, qd, qdd, at: np.ndarray) -> tuple[np.ndarray, ...]:
    """The controller's quintic replay (scipy BPoly) of the points at ``at``: q, q̇, q̈ (M, 6)."""
    out = [np.empty((len(at), 6)) for _ in range(3)]
    for j in range(6):
        spline = BPoly.from_derivatives(times, np.stack([q[:, j], qd[:, j], qdd[:, j]], 1))
        for order in range(3):
            out[order][:, j] = spline.derivative(order)(at) if order else spline(at)
    return tuple(out)


def arc_on(solution: Solution) -> np.ndarray:
    names = np.array(PHASES)[solution.servo.phases()]
    return np.isin(names, ARC_ON_NAMES)


def replay_breaks(problem: Problem, solution: Solution, knots: np.ndarray) -> list[str]:
    """Which bounds the quintic replay of ``knots`` breaks at the servo samples (independent)."""
    servo, limits = solution.servo, problem.limits
    q, qd, qdd = replay(servo.t[knots], servo.q[knots], servo.qd[knots], servo.qdd[knots], servo.t)
    slack = 1 + 1e-9
    broken = []
    if np.any(qd > limits.velocity_max * slack) or np.any(qd < limits.velocity_min * slack):
        broken.append("velocity")
    if np.any(np.abs(qdd) > limits.acceleration * slack):
        broken.append("acceleration")
    if np.any(q > limits.position_max + 1e-9) or np.any(q < limits.position_min - 1e-9):
        broken.append("position")
    tcp = contract_fk(problem.geometry, q)[0]
    servo_tcp = contract_fk(problem.geometry, servo.q)[0]
    deviation = np.linalg.norm(tcp - servo_tcp, axis=1)[arc_on(solution)]
    if deviation.size and deviation.max() > problem.planner.error_threshold:
        broken.append("tcp")
    return broken


def sample_of(solution: Solution, seconds: np.ndarray) -> np.ndarray:
    """The servo sample at each of ``seconds`` from the start (which must be one)."""
    period = servo_period(solution)
    index = np.round(seconds / period).astype(int)
    np.testing.assert_allclose(solution.servo.t[index] - solution.servo.t[0], seconds, atol=1e-9)
    return index


COLUMNS = [
    "t[s]",
    *(f"{n}[{u}]" for n, u in zip(JOINT_NAMES, JOINT_UNITS, strict=True)),
    *(f"{n}_vel[{u}/s]" for n, u in zip(JOINT_NAMES, JOINT_UNITS, strict=True)),
    *(f"{n}_acc[{u}/s^2]" for n, u in zip(JOINT_NAMES, JOINT_UNITS, strict=True)),
    "phase",
    "arc_on",
    "seam",
    "tcp_x[m]",
    "tcp_y[m]",
    "tcp_z[m]",
    "torch_x[1]",
    "torch_y[1]",
    "torch_z[1]",
]


def check_table(frame: pd.DataFrame, problem: Problem, solution: Solution, rows: np.ndarray):
    """The table's columns against the servo samples ``rows``: exact values, FK, phases."""
    servo = solution.servo
    assert list(frame.columns) == COLUMNS
    np.testing.assert_array_equal(frame["t[s]"].to_numpy(), servo.t[rows] - servo.t[0])
    for j, (name, unit) in enumerate(zip(JOINT_NAMES, JOINT_UNITS, strict=True)):
        np.testing.assert_array_equal(frame[f"{name}[{unit}]"].to_numpy(), servo.q[rows, j])
        np.testing.assert_array_equal(frame[f"{name}_vel[{unit}/s]"].to_numpy(), servo.qd[rows, j])
        np.testing.assert_array_equal(
            frame[f"{name}_acc[{unit}/s^2]"].to_numpy(), servo.qdd[rows, j]
        )
    names = np.array(PHASES)[servo.phases()[rows]]
    assert list(frame["phase"].astype(str)) == list(names)
    assert list(frame["arc_on"].astype(bool)) == list(np.isin(names, ARC_ON_NAMES))
    seam = np.zeros(len(rows), dtype=int) if servo.seam is None else servo.seam[rows]
    np.testing.assert_array_equal(frame["seam"].to_numpy(), seam)
    tcp, torch = contract_fk(problem.geometry, servo.q[rows])
    np.testing.assert_allclose(
        frame[["tcp_x[m]", "tcp_y[m]", "tcp_z[m]"]].to_numpy(), tcp, atol=1e-12
    )
    torch_read = frame[["torch_x[1]", "torch_y[1]", "torch_z[1]"]].to_numpy()
    np.testing.assert_allclose(torch_read, torch, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(torch_read, axis=1), 1.0, atol=1e-12)


# --------------------------------------------------------------------------- csv / parquet


def test_csv_holds_every_servo_sample_exactly(paper, tmp_path):
    problem, solution = paper
    report = export_solution(solution, tmp_path / "paper.csv", "csv", problem=problem)
    frame = pd.read_csv(tmp_path / "paper.csv")
    rows = np.arange(len(solution.servo.t))
    check_table(frame, problem, solution, rows)
    assert report.decimation.full_rate and len(report.decimation.knots) == len(rows)
    assert not np.any(report.decimation.max_joint_error)
    assert report.size_bytes == (tmp_path / "paper.csv").stat().st_size


def test_parquet_of_the_job_has_its_phases_seams_and_units(job, tmp_path):
    problem, solution = job
    export_solution(solution, tmp_path / "job.parquet", "parquet", problem=problem)
    table = pq.read_table(tmp_path / "job.parquet")
    check_table(table.to_pandas(), problem, solution, np.arange(len(solution.servo.t)))
    frame = table.to_pandas()
    assert set(frame["phase"].astype(str)) == set(PHASES)  # every phase occurs in the job
    assert sorted(set(frame["seam"])) == [0, 1]
    for name in COLUMNS:
        unit = name[name.index("[") + 1 : -1] if "[" in name else None
        metadata = table.schema.field(name).metadata
        assert (metadata or {}).get(b"unit") == (unit.encode() if unit else None)
    info = json.loads(table.schema.metadata[b"mwr_opt"])
    assert info["joint_names"] == list(JOINT_NAMES)
    assert info["arc_on_phases"] == list(ARC_ON_NAMES)
    assert info["problem_hash"] == solution.metadata["problem_hash"]
    assert info["decimation"]["servo_rate_hz"] == 1 / problem.planner.servo_period  # 1000 Hz
    assert info["units"]["theta3_acc[rad/s^2]"] == "rad/s^2"


def test_a_table_at_a_rate_holds_the_knots_and_reports_the_replay_error(short, tmp_path):
    problem, solution = short
    report = export_solution(solution, tmp_path / "s.csv", "csv", problem=problem, rate_hz=50)
    rows = expected_knots(solution, 50)
    check_table(pd.read_csv(tmp_path / "s.csv"), problem, solution, rows)
    servo = solution.servo
    q, _, _ = replay(servo.t[rows], servo.q[rows], servo.qd[rows], servo.qdd[rows], servo.t)
    np.testing.assert_allclose(
        report.decimation.max_joint_error, np.abs(q - servo.q).max(axis=0), rtol=1e-6, atol=1e-13
    )


# --------------------------------------------------------------------------- JointTrajectory


def test_joint_trajectory_yaml_is_the_servo_trajectory_at_100_hz(paper, tmp_path):
    problem, solution = paper
    path = tmp_path / "paper.yaml"
    report = export_solution(solution, path, "jtraj-yaml", problem=problem)
    message = yaml.safe_load(path.read_text("utf-8"))
    assert set(message) == {"header", "joint_names", "points"}
    assert message["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert message["joint_names"] == list(JOINT_NAMES)
    points = message["points"]
    assert all(
        set(p) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
        for p in points
    )
    seconds = np.array(
        [p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in points]
    )
    assert all(0 <= p["time_from_start"]["nanosec"] < 10**9 for p in points)
    assert np.all(np.diff(seconds) > 0)
    rows = sample_of(solution, seconds)
    np.testing.assert_array_equal(rows, expected_knots(solution, 100.0))
    servo = solution.servo
    for key, values in (
        ("positions", servo.q),
        ("velocities", servo.qd),
        ("accelerations", servo.qdd),
    ):
        np.testing.assert_array_equal(np.array([p[key] for p in points]), values[rows])
    assert all(p["effort"] == [] for p in points)
    # the controller's quintic replay of the points, at every servo sample
    q, qd, qdd = replay(
        servo.t[rows],
        *(
            np.array([p[key] for p in points])
            for key in ("positions", "velocities", "accelerations")
        ),
        servo.t,
    )
    error = np.abs(q - servo.q).max(axis=0)
    np.testing.assert_allclose(report.decimation.max_joint_error, error, rtol=1e-6, atol=1e-13)
    deviation = np.linalg.norm(
        contract_fk(problem.geometry, q)[0] - contract_fk(problem.geometry, servo.q)[0], axis=1
    )
    assert report.decimation.max_tcp_deviation_m == pytest.approx(
        deviation.max(), rel=1e-6, abs=1e-14
    )
    assert deviation.max() <= problem.planner.error_threshold
    limits = problem.limits
    assert np.all(qd <= limits.velocity_max) and np.all(qd >= limits.velocity_min)
    assert np.all(np.abs(qdd) <= limits.acceleration)


def test_the_yaml_text_is_what_pyyaml_writes(short, tmp_path):
    problem, solution = short
    path = tmp_path / "s.yaml"
    export_solution(solution, path, "jtraj-yaml", problem=problem, rate_hz=20)
    from mwr_opt.exports.ros import joint_trajectory

    body = "".join(line for line in path.read_text("utf-8").splitlines(True) if line[0] != "#")
    rows = expected_knots(solution, 20)
    assert body == yaml.safe_dump(
        joint_trajectory(solution.servo, rows),
        default_flow_style=None,
        sort_keys=False,
        width=10**6,
    )
    small = [
        v for p in yaml.safe_load(body)["points"] for v in p["velocities"] if 0 < abs(v) < 1e-4
    ]
    assert small and all(isinstance(v, float) for v in small)  # 1e-05 is written 1.0e-05


# --------------------------------------------------------------------------- ROS 2 bag


def read_bag_rosbags(path: Path) -> dict[str, list[tuple[int, object]]]:
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    topics: dict[str, list[tuple[int, object]]] = {}
    with Reader(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {
            "/mwr/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
            "/joint_states": "sensor_msgs/msg/JointState",
            "/mwr/tcp_path": "nav_msgs/msg/Path",
            "/mwr/arc_on": "std_msgs/msg/Bool",
        }
        for connection, stamp, raw in reader.messages():
            message = store.deserialize_cdr(raw, connection.msgtype)
            topics.setdefault(connection.topic, []).append((stamp, message))
    return topics


def read_bag_mcap(path: Path) -> dict[str, list[tuple[int, object]]]:
    """The same bag through the mcap package's reader and its own ROS 2 decoder."""
    mcap_reader = pytest.importorskip("mcap.reader")
    decoder = pytest.importorskip("mcap_ros2.decoder")
    (storage,) = path.glob("*.mcap")
    topics: dict[str, list[tuple[int, object]]] = {}
    with open(storage, "rb") as handle:
        reader = mcap_reader.make_reader(handle, decoder_factories=[decoder.DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            topics.setdefault(channel.topic, []).append((message.log_time, decoded))
    return topics


def nanoseconds(stamp) -> int:
    return int(stamp.sec) * 10**9 + int(stamp.nanosec)


def check_bag(topics, problem: Problem, solution: Solution, rows: np.ndarray) -> None:
    servo = solution.servo
    start = servo.t[0]
    stamps = np.round((servo.t[rows] - start) * 1e9).astype(np.int64)
    ((when, trajectory),) = topics["/mwr/joint_trajectory"]
    assert when == 0 and list(trajectory.joint_names) == list(JOINT_NAMES)
    assert len(trajectory.points) == len(rows)
    np.testing.assert_array_equal(
        [nanoseconds(p.time_from_start) for p in trajectory.points], stamps
    )
    for key, values in (
        ("positions", servo.q),
        ("velocities", servo.qd),
        ("accelerations", servo.qdd),
    ):
        np.testing.assert_array_equal(
            np.array([list(getattr(p, key)) for p in trajectory.points]), values[rows]
        )
    states = topics["/joint_states"]
    assert [when for when, _ in states] == list(stamps)
    assert all(nanoseconds(m.header.stamp) == when for when, m in states)
    assert all(list(m.name) == list(JOINT_NAMES) for _, m in states)
    np.testing.assert_array_equal(np.array([list(m.position) for _, m in states]), servo.q[rows])
    np.testing.assert_array_equal(np.array([list(m.velocity) for _, m in states]), servo.qd[rows])
    ((when, path),) = topics["/mwr/tcp_path"]
    assert when == 0 and path.header.frame_id == "world" and len(path.poses) == len(rows)
    tcp, torch = contract_fk(problem.geometry, servo.q[rows])
    position = np.array(
        [[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses]
    )
    np.testing.assert_allclose(position, tcp, atol=1e-12)
    quaternion = np.array(
        [
            [p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w]
            for p in path.poses
        ]
    )
    np.testing.assert_allclose(np.linalg.norm(quaternion, axis=1), 1.0, atol=1e-12)
    z_axis = Rotation.from_quat(quaternion).apply([0.0, 0.0, 1.0])  # the tool z axis is t
    np.testing.assert_allclose(z_axis, torch, atol=1e-9)
    assert [nanoseconds(p.header.stamp) for p in path.poses] == list(stamps)
    # the arc-on state: at 0 and at each change, the first sample of the new state
    on = arc_on(solution)
    changes = [0, *(np.flatnonzero(on[1:] != on[:-1]) + 1)]
    expected = [(round((servo.t[k] - start) * 1e9), bool(on[k])) for k in changes]
    assert [(when, bool(m.data)) for when, m in topics["/mwr/arc_on"]] == expected


def test_bag_of_the_paper_plan_reads_back_with_two_readers(paper, tmp_path):
    problem, solution = paper
    out = tmp_path / "paper_bag"
    report = export_solution(solution, out, "ros2-bag", problem=problem, rate_hz=50)
    assert sorted(p.name for p in out.iterdir()) == ["metadata.yaml", "paper_bag.mcap"]
    rows = expected_knots(solution, 50)
    np.testing.assert_array_equal(report.decimation.knots, rows)
    for reader in (read_bag_rosbags, read_bag_mcap):
        check_bag(reader(out), problem, solution, rows)
    custom = yaml.safe_load((out / "metadata.yaml").read_text())
    data = custom["rosbag2_bagfile_information"]["custom_data"]["mwr_opt"]
    assert json.loads(data)["decimation"]["points"] == len(rows)
    assert [entry.name for entry in tmp_path.iterdir()] == ["paper_bag"]  # no temporary left


def test_bag_of_a_job_switches_the_arc_with_its_phases(small_job, tmp_path):
    problem, solution = small_job
    out = tmp_path / "job_bag"
    export_solution(solution, out, "ros2-bag", problem=problem, rate_hz=1000)
    topics = read_bag_mcap(out)
    check_bag(topics, problem, solution, np.arange(len(solution.servo.t)))
    assert [m.data for _, m in topics["/mwr/arc_on"]] == [False, True, False, True, False]


# --------------------------------------------------------------------------- rates


def test_the_knots_keep_both_sides_of_every_phase_change(job):
    _, solution = job
    phase = solution.servo.phases()
    change = np.flatnonzero(np.diff(phase))
    assert len(change) >= 10
    from mwr_opt.exports import knot_indices

    knots = knot_indices(solution.servo.t, phase, solution.servo.seam, 10.0)
    np.testing.assert_array_equal(knots, expected_knots(solution, 10.0))
    assert set(change) <= set(knots) and set(change + 1) <= set(knots)


def test_a_rate_breaking_a_limit_is_refused_and_nothing_written(small_job, tmp_path):
    problem, solution = small_job
    out = tmp_path / "job.yaml"
    with pytest.raises(RateError) as caught:
        export_solution(solution, out, "jtraj-yaml", problem=problem, rate_hz=10)
    error = caught.value
    assert error.rate_hz == 10.0 and error.time_s is not None
    assert error.what.split()[0] in JOINT_NAMES
    assert error.what.split()[1] in ("velocity_max", "velocity_min", "acceleration")
    assert "transit" in str(error) and "Hz holds" in str(error)
    assert error.suggested_rate_hz is not None and 10.0 < error.suggested_rate_hz <= 1000.0
    # independent: the replay of the 10 Hz knots breaks a limit, that of the rate suggested
    # none (the free moves keep 1 % below the limits: 100 Hz holds too)
    assert {"velocity", "acceleration"} & set(
        replay_breaks(problem, solution, expected_knots(solution, 10))
    )
    for rate in (error.suggested_rate_hz, 100.0):
        assert not {"velocity", "acceleration"} & set(
            replay_breaks(problem, solution, expected_knots(solution, rate))
        )
    assert list(tmp_path.iterdir()) == []


def test_a_rate_leaving_the_seam_is_refused_with_a_rate_that_holds(short, tmp_path):
    problem, solution = short
    with pytest.raises(RateError) as caught:
        export_solution(solution, tmp_path / "s.csv", "csv", problem=problem, rate_hz=5)
    error = caught.value
    assert error.what == "arc-on TCP deviation" and "error_threshold" in str(error)
    assert "tcp" in replay_breaks(problem, solution, expected_knots(solution, 5))
    suggested = error.suggested_rate_hz
    assert suggested is not None and 5 < suggested < 1000
    assert replay_breaks(problem, solution, expected_knots(solution, suggested)) == []
    assert list(tmp_path.iterdir()) == []


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(rate=st.floats(min_value=2.0, max_value=200.0, allow_nan=False))
def test_a_rate_is_accepted_exactly_when_its_replay_holds(short, rate):
    problem, solution = short
    knots = expected_knots(solution, rate)
    broken = replay_breaks(problem, solution, knots)
    try:
        decimation = decimate(solution.servo, problem, rate)
    except RateError as error:
        assert broken, f"refused although the replay holds: {error}"
        return
    assert broken == []
    assert_knots_of_rate(decimation.knots, solution, rate)
    knots, servo = decimation.knots, solution.servo
    q, _, _ = replay(servo.t[knots], servo.q[knots], servo.qd[knots], servo.qdd[knots], servo.t)
    np.testing.assert_allclose(
        decimation.max_joint_error, np.abs(q - servo.q).max(axis=0), rtol=1e-6, atol=1e-13
    )
    assert decimation.max_arc_on_tcp_deviation_m <= problem.planner.error_threshold


@pytest.mark.parametrize("rate", [0.0, -10.0, float("nan"), float("inf"), 1000.5, 5000.0])
def test_a_rate_out_of_range_is_refused(short, rate, tmp_path):
    problem, solution = short
    with pytest.raises(RateError, match="rate"):
        export_solution(solution, tmp_path / "s.csv", "csv", problem=problem, rate_hz=rate)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- errors


def test_a_solution_without_servo_samples_names_the_strategy_to_plan_with(short, tmp_path):
    problem, solution = short
    hybrid = plan(problem, "hybrid")
    with pytest.raises(ExportError, match="optimal"):
        export_solution(hybrid, tmp_path / "h.csv", "csv", problem=problem)
    with pytest.raises(ExportError, match="servo samples"):
        export_solution(solution.without_servo(), tmp_path / "h.csv", "csv", problem=problem)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("format", "name", "match"),
    [
        ("csv", "x.parquet", "writes a .csv file"),
        ("parquet", "x.csv", "writes a .parquet file"),
        ("jtraj-yaml", "x.json", "writes a .yaml or .yml file"),
        ("jtraj-yaml", "x", "without a suffix"),
        ("ros2-bag", "x.mcap", "is a folder"),
        ("ros2-bag", "x.csv", "is a folder"),
        ("xlsx", "x.xlsx", "unknown export format"),
        ("csv", "missing/x.csv", "does not exist"),
    ],
)
def test_a_format_and_path_that_do_not_fit_are_refused(short, tmp_path, format, name, match):
    problem, solution = short
    with pytest.raises(ExportError, match=match):
        export_solution(solution, tmp_path / name, format, problem=problem)
    assert list(tmp_path.iterdir()) == []


def test_an_existing_bag_folder_is_not_overwritten(short, tmp_path):
    problem, solution = short
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "keep").write_text("x")
    with pytest.raises(ExportError, match="exists already"):
        export_solution(solution, tmp_path / "bag", "ros2-bag", problem=problem)
    assert [p.name for p in (tmp_path / "bag").iterdir()] == ["keep"]


def test_the_problem_of_another_robot_is_refused(short, tmp_path):
    problem, solution = short
    other = with_values(problem, {"robot.a2": 0.45})
    with pytest.raises(ExportError, match="another robot"):
        export_solution(solution, tmp_path / "s.csv", "csv", problem=other)


def test_a_failed_write_leaves_nothing_behind(short, tmp_path, monkeypatch):
    problem, solution = short

    def half_written(self, path, **_):
        Path(path).write_text("t[s]\n0.0\n")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pd.DataFrame, "to_csv", half_written)
    with pytest.raises(ExportError, match="No space left"):
        export_solution(solution, tmp_path / "s.csv", "csv", problem=problem)
    assert list(tmp_path.iterdir()) == []

    from rosbags.typesys.store import Typestore

    calls = {"n": 0}
    serialize = Typestore.serialize_cdr

    def fails_later(self, message, msgtype, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 10:
            raise OSError(28, "No space left on device")
        return serialize(self, message, msgtype, *args, **kwargs)

    monkeypatch.setattr(Typestore, "serialize_cdr", fails_later)
    with pytest.raises(ExportError, match="No space left"):
        export_solution(solution, tmp_path / "bag", "ros2-bag", problem=problem)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- command line


def test_the_command_prints_the_replay_error(saved, tmp_path, capsys):
    out = tmp_path / "paper.yaml"
    code = main(["export", str(saved), "--format", "jtraj-yaml", "--rate", "50", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == EXIT_OK, captured.err
    assert captured.err == ""
    assert "max joint error" in captured.out and "TCP within" in captured.out
    assert "50 Hz of 50027 servo samples" in captured.out
    assert len(yaml.safe_load(out.read_text())["points"]) == len(
        expected_knots(load_solution_file(saved), 50)
    )


def load_solution_file(path: Path) -> Solution:
    from mwr_opt import load_solution

    return load_solution(path)


@pytest.mark.parametrize(
    ("arguments", "match"),
    [
        (["--format", "csv", "--rate", "2000"], "above the servo rate"),
        (["--format", "jtraj-yaml", "--rate", "5"], "arc-on TCP deviation"),
        (["--format", "parquet"], "writes a .parquet file"),
    ],
)
def test_the_command_refuses_in_one_line_with_exit_2(saved, tmp_path, capsys, arguments, match):
    out = tmp_path / ("x.yaml" if "jtraj-yaml" in arguments else "x.csv")
    code = main(["export", str(saved), *arguments, "--out", str(out)])
    captured = capsys.readouterr()
    assert code == EXIT_INVALID
    assert captured.err.startswith("mwr-opt export: error: ") and match in captured.err
    assert captured.err.count("\n") == 1 and "Traceback" not in captured.err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_the_command_refuses_the_problem_of_another_robot(saved, tmp_path, capsys):
    import re

    other = tmp_path / "other.toml"
    other.write_text(re.sub(r"(?m)^a2 = .*$", "a2 = 0.45", PAPER.read_text("utf-8")), "utf-8")
    out = tmp_path / "x.csv"
    code = main(
        ["export", str(saved), "--format", "csv", "--problem", str(other), "--out", str(out)]
    )
    assert code == EXIT_INVALID
    assert "planned for another robot" in capsys.readouterr().err
    assert not out.exists()


def test_a_name_with_a_line_break_stays_in_the_yaml_comment(short, tmp_path):
    import dataclasses

    problem, solution = short
    renamed = dataclasses.replace(solution, problem_name="seam\nheader: 1\u2028x")
    path = tmp_path / "s.yaml"
    export_solution(renamed, path, "jtraj-yaml", problem=problem, rate_hz=20)
    message = yaml.safe_load(path.read_text("utf-8"))
    assert message["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert set(message) == {"header", "joint_names", "points"}


def test_the_command_refuses_a_plan_without_servo_samples(tmp_path, capsys):
    solution_file = tmp_path / "hybrid.json"
    assert main(["plan", str(PAPER), "--strategy", "hybrid", "--out", str(solution_file)]) == 0
    capsys.readouterr()
    code = main(["export", str(solution_file), "--format", "csv", "--out", str(tmp_path / "h.csv")])
    assert code == EXIT_INVALID
    err = capsys.readouterr().err
    assert "'hybrid' has no servo trajectory" in err and "--strategy optimal" in err
    assert not (tmp_path / "h.csv").exists()
    assert os.listdir(tmp_path) == ["hybrid.json"]
