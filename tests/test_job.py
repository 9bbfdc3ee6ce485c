"""The weld as a process (issue 12), checked on every servo sample against the contract.

The checks recompute what they judge from the contract written here and in
conftest (the FK; a line seam, its frame and the weave w(s) from the formulas of
docs/design.md), not from the planner's metrics: the weld phase on the woven seam,
the speed along the seam over the bead, dwells at rest, approach and retract
straight along the torch axis, the limits, the measured weave.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, contract_fk
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from mwr_opt.cli import main
from mwr_opt.errors import ProblemError
from mwr_opt.problem import Problem, load_problem, problem_from_mapping, with_values
from mwr_opt.solution import PHASES, Solution, load_solution
from mwr_opt.start import StartError
from mwr_opt.strategies import plan
from mwr_opt.strategies.job import ProcessError

JOB = REPO / "problems" / "jobs" / "two_seams.toml"
SLACK = 1 + 1e-6
SPEED = 1e-3  # the contract: the weld speed to within 0.1 %


def _code(name: str) -> int:
    return PHASES.index(name)


@functools.cache
def _job() -> Solution:
    return plan(load_problem(JOB))


def _line_frame(problem: Problem, seam: int) -> tuple[np.ndarray, ...]:
    """(start, x_s, y_s, z_s) of a line seam with the normal +z, from the contract."""
    shape = problem.seams[seam].seam
    start, end = np.asarray(shape.start), np.asarray(shape.end)
    x = (end - start) / np.linalg.norm(end - start)
    z = np.array([0.0, 0.0, 1.0]) - x[2] * x
    z /= np.linalg.norm(z)
    return start, x, np.cross(z, x), z


def _sharp_weave(pattern: str, amplitude: float, wavelength: float, s: np.ndarray, hold=0.2):
    """w(s) of the contract's patterns, written here (sine; the triangle through 0, +1, 0, −1
    at u = 0, ¼, ½, ¾; the trapezoid clip(triangle / (1 − 2·hold), −1, 1))."""
    u = np.mod(s / wavelength, 1.0)
    if pattern == "sine":
        return amplitude * np.sin(2 * math.pi * u)
    triangle = np.where(u < 0.25, 4 * u, np.where(u < 0.75, 2 - 4 * u, 4 * u - 4))
    if pattern == "triangle":
        return amplitude * triangle
    return amplitude * np.clip(triangle / (1 - 2 * hold), -1.0, 1.0)


def _near_corner(weave, tolerance: float, s: np.ndarray) -> np.ndarray:
    """Whether each s [m] lies within a corner's rounding window of a triangle or trapezoid
    weave: the contract's δ = tolerance / (3/16·|k2 − k1|) around each corner, the slope
    jumping by |k2 − k1| there (all False for a sine, no weave or no tolerance)."""
    if weave is None or tolerance <= 0 or weave.pattern == "sine":
        return np.zeros(len(s), dtype=bool)
    a, wavelength, hold = weave.amplitude, weave.wavelength, weave.edge_hold
    if weave.pattern == "triangle":
        corners, jump = np.array([0.25, 0.75]), 8 * a / wavelength
    else:
        first = (1 - 2 * hold) / 4
        corners, jump = (
            np.array([first, 0.5 - first, 0.5 + first, 1 - first]),
            4 * a / (wavelength * (1 - 2 * hold)),
        )
    window = tolerance / (3 / 16 * jump)
    u = np.mod(s / wavelength, 1.0)
    distance = np.abs(u[:, None] - corners[None, :])
    distance = np.minimum(distance, 1 - distance).min(axis=1) * wavelength
    return distance <= window * (1 + 1e-6)


def _weld_samples(solution: Solution, seam: int, phases=("weld",)) -> np.ndarray:
    servo = solution.servo
    assert servo is not None and servo.phase is not None and servo.seam is not None
    codes = [_code(name) for name in phases]
    return np.flatnonzero(np.isin(servo.phase, codes) & (servo.seam == seam))


def _weld_check(problem: Problem, solution: Solution, seam: int, pattern_tolerance: float = 0.0):
    """The weld of a line ``seam`` on the woven seam within the threshold (or, near a corner of
    a triangle or trapezoid, within its corner tolerance), the torch along d, the speed along
    the seam; returns (s, the offset along y_s, the speed along the seam)."""
    servo = solution.servo
    index = _weld_samples(solution, seam)
    start, x, y, _ = _line_frame(problem, seam)
    tcp, axis = contract_fk(problem.geometry, servo.q[index])
    s = (tcp - start) @ x
    offset = (tcp - start) @ y
    weave = problem.seams[seam].weave
    wanted = np.zeros_like(s)
    if weave is not None:
        wanted = _sharp_weave(weave.pattern, weave.amplitude, weave.wavelength, s, weave.edge_hold)
    off_path = np.linalg.norm(tcp - (start + s[:, None] * x + wanted[:, None] * y), axis=1)
    limit = problem.planner.error_threshold + np.where(
        _near_corner(weave, pattern_tolerance, s), pattern_tolerance, 0.0
    )
    worst = int(np.argmax(off_path - limit * SLACK))
    assert off_path[worst] <= limit[worst] * SLACK, (
        f"seam {seam}: {off_path[worst]:.3g} m off the path at s = {s[worst]:.6g} m"
    )
    torch = problem.seams[seam].torch
    d = (
        math.sin(torch.travel_angle) * x
        + math.cos(torch.travel_angle) * math.sin(torch.work_angle) * y
        - math.cos(torch.travel_angle) * math.cos(torch.work_angle) * _line_frame(problem, seam)[3]
    )
    angle = np.arctan2(np.linalg.norm(np.cross(axis, d), axis=1), axis @ d)
    assert angle.max() <= 1e-6, f"torch {angle.max():.3g} rad from d"
    speed = np.gradient(s, servo.t[index])
    return s, offset, speed


def _measured(s: np.ndarray, offset: np.ndarray) -> tuple[float, float]:
    """(amplitude, wavelength) of an offset over whole periods: half the peak to peak, the
    spacing of the upward zero crossings (interpolated between samples)."""
    up = np.flatnonzero((offset[:-1] < 0) & (offset[1:] >= 0))
    crossings = s[up] - offset[up] * (s[up + 1] - s[up]) / (offset[up + 1] - offset[up])
    whole = (s >= crossings[0]) & (s <= crossings[-1])
    amplitude = (offset[whole].max() - offset[whole].min()) / 2
    return float(amplitude), float(np.diff(crossings).mean())


# --------------------------------------------------------------------------- the bundled job


def test_the_two_seam_job_plans_end_to_end_with_its_phases_in_order():
    solution = _job()
    assert solution.complete, solution.message
    servo = solution.servo
    assert servo is not None and servo.phase is not None and servo.seam is not None
    runs = [PHASES[servo.phase[0]]]
    for code in servo.phase[1:]:
        if PHASES[code] != runs[-1]:
            runs.append(PHASES[code])
    assert runs == [
        "transit", "approach", "dwell", "weld", "dwell", "retract",
        "transit", "approach", "run-in", "weld", "run-out", "retract", "transit",
    ]  # fmt: skip
    problem = load_problem(JOB)
    np.testing.assert_allclose(np.diff(servo.t), problem.planner.servo_period, rtol=1e-6)
    np.testing.assert_allclose(servo.q[0], problem.home, atol=1e-12)
    np.testing.assert_allclose(servo.q[-1], problem.home, atol=1e-12)
    # the vehicle drives the 2 m between the seams in the transit
    middle = np.flatnonzero((servo.phase == _code("transit")) & (servo.seam == 1))
    assert np.ptp(servo.q[middle, 0]) > 1.9


def test_the_job_keeps_every_limit_at_every_servo_sample():
    problem, servo = load_problem(JOB), _job().servo
    limits, period = problem.limits, problem.planner.servo_period
    assert np.all(servo.q >= limits.position_min) and np.all(servo.q <= limits.position_max)
    assert np.all(servo.qd <= limits.velocity_max * SLACK)
    assert np.all(servo.qd >= limits.velocity_min * SLACK)
    assert np.all(np.abs(servo.qdd) <= limits.acceleration * SLACK)
    assert np.all(np.abs(np.diff(servo.qdd, axis=0)) / period <= limits.jerk * SLACK)
    # q, q̇, q̈ consistent across the phases' junctions (no jumps)
    step = np.maximum(limits.velocity_max, -limits.velocity_min) * period * SLACK
    assert np.all(np.abs(np.diff(servo.q, axis=0)) <= step)


def test_the_positions_move_as_the_rates_say_across_every_phase_edge():
    """Δq over each servo period is the trapezoid of q̇ at its ends, to the jerk's
    T³/12: no sample lost where run-in, weld and run-out meet (one was, before issue 14,
    doubling the vehicle's step there), and the time stamps run at the servo period."""
    problem, servo = load_problem(JOB), _job().servo
    limits, period = problem.limits, problem.planner.servo_period
    np.testing.assert_allclose(np.diff(servo.t), period, rtol=1e-6)
    trapezoid = (servo.qd[1:] + servo.qd[:-1]) / 2 * period
    miss = np.abs(np.diff(servo.q, axis=0) - trapezoid)
    assert np.all(miss <= limits.jerk * period**3 / 12 * SLACK + 1e-12)
    edges = np.flatnonzero(np.diff(servo.phase)) + 1
    names = {(PHASES[servo.phase[k - 1]], PHASES[servo.phase[k]]) for k in edges}
    assert {("run-in", "weld"), ("weld", "run-out")} <= names


def test_a_seam_without_an_approach_is_reached_by_the_free_move_itself():
    """approach = 0 on the first seam of a job from home (an IndexError before issue 14):
    the transit from home ends at the weld's first sample, at rest."""
    problem = with_values(load_problem(JOB), {"seams[0].process.approach": 0.0})
    solution = plan(problem)
    assert solution.complete, solution.message
    servo = solution.servo
    assert _code("approach") in servo.phase  # the second seam's
    first_seam = servo.seam == 0
    assert _code("approach") not in servo.phase[first_seam]
    transit = np.flatnonzero((servo.phase == _code("transit")) & first_seam)
    k = transit[-1] + 1  # the first sample after the move from home
    assert servo.phase[k] == _code("dwell")  # the ignition dwell at the seam start
    np.testing.assert_allclose(servo.q[transit[-1]], servo.q[k], atol=1e-12)
    np.testing.assert_allclose(servo.qd[transit[-1]], 0.0, atol=1e-12)


def test_the_dwells_are_at_rest_with_the_arc_on():
    problem, solution = load_problem(JOB), _job()
    servo = solution.servo
    dwell = servo.phase == _code("dwell")
    assert dwell.any()
    assert np.all(servo.qd[dwell] == 0) and np.all(servo.qdd[dwell] == 0)
    edges = np.flatnonzero(np.diff(dwell.astype(int))) + 1
    for run in np.split(np.arange(len(dwell)), edges):
        if dwell[run[0]]:  # one dwell: the torch still throughout
            assert np.ptp(servo.q[run], axis=0).max() == 0.0
    # the first seam ignites for 0.3 s and fills for 0.5 s (whole servo periods)
    first = np.count_nonzero(dwell & (servo.seam == 0)) * problem.planner.servo_period
    assert first == pytest.approx(0.8, abs=3e-3)


def test_approach_and_retract_run_straight_along_the_torch_axis_above_the_seam():
    problem, servo = load_problem(JOB), _job().servo
    for seam in (0, 1):
        start, x, _, z = _line_frame(problem, seam)
        shape, process = problem.seams[seam].seam, problem.seams[seam].process
        ends = (start - process.run_in * x, np.asarray(shape.end) + process.run_out * x)
        for phase, anchor in zip(("approach", "retract"), ends, strict=True):
            index = np.flatnonzero((servo.phase == _code(phase)) & (servo.seam == seam))
            tcp, axis = contract_fk(problem.geometry, servo.q[index])
            along = axis[0]
            np.testing.assert_allclose(axis, np.tile(along, (len(axis), 1)), atol=1e-9)
            away = tcp - anchor
            across = away - (away @ along)[:, None] * along
            assert np.linalg.norm(across, axis=1).max() <= 1e-8  # on the torch axis
            assert np.all(away @ z >= -1e-9)  # the half-space above the seam
            lifted = float(np.abs(away @ along).max())
            assert lifted == pytest.approx(problem.process.approach, rel=1e-6)


def test_the_welds_lie_on_the_woven_seam_at_the_weld_speed():
    problem, solution = load_problem(JOB), _job()
    job = solution.job
    assert job is not None
    # seam 0: no run-in; the speed holds after the reported ramps
    s, _, speed = _weld_check(problem, solution, 0)
    ramp_in, ramp_out = job.ramp_in_m[0], job.ramp_out_m[0]
    assert 0 < ramp_in < 1e-3 and 0 < ramp_out < 1e-3
    cruise = (s >= ramp_in + 1e-9) & (s <= 0.3 - ramp_out - 1e-9)
    assert np.all(np.abs(speed[cruise] - 0.005) <= SPEED * 0.005)
    # seam 1: run-in and run-out keep the ramps out of the bead, the whole bead at speed
    s, offset, speed = _weld_check(problem, solution, 1)
    assert s.min() <= 1e-5 and s.max() >= 0.3 - 1e-5
    inner = slice(1, -1)  # np.gradient's one-sided ends
    assert np.all(np.abs(speed[inner] - 0.005) <= SPEED * 0.005)
    assert job.ramp_in_m[1] == 0 and job.ramp_out_m[1] == 0
    assert job.bead_at_speed_m[1] == pytest.approx(0.3, rel=1e-9)
    amplitude, wavelength = _measured(s, offset)
    assert amplitude == pytest.approx(0.0015, rel=0.01)
    assert wavelength == pytest.approx(0.004, rel=0.01)
    assert job.weave_amplitude_m[1] == pytest.approx(amplitude, rel=0.01)
    assert job.weave_wavelength_m[1] == pytest.approx(wavelength, rel=0.01)


def test_the_job_time_by_phase_adds_up_to_the_servo_trajectory():
    solution = _job()
    job, servo = solution.job, solution.servo
    assert job is not None and servo is not None
    counts = np.bincount(servo.phase, minlength=len(PHASES)) * 1e-3
    np.testing.assert_allclose(job.phase_time_s, counts, atol=1e-9)
    assert job.duration_s == pytest.approx(servo.duration_s, abs=2e-3)
    arc_on = (servo.phase == _code("dwell")) | (servo.phase == _code("weld"))
    assert job.arc_on_s.sum() == pytest.approx(np.count_nonzero(arc_on) * 1e-3, abs=5e-3)


def test_the_phases_are_in_the_solution_file_and_the_report(tmp_path: Path, capsys):
    out = tmp_path / "job.npz"
    assert main(["plan", str(JOB), "--quiet", "--out", str(out)]) == 0
    report = capsys.readouterr().out
    assert "job       2 seams in" in report and "seam 2    bead 300 mm" in report
    assert "transit" in report and "weave 1.5 mm amplitude" in report
    loaded = load_solution(out)
    assert loaded.servo is not None and loaded.servo.phase is not None
    np.testing.assert_array_equal(loaded.servo.phase, _job().servo.phase)
    np.testing.assert_array_equal(loaded.servo.seam, _job().servo.seam)
    assert loaded.job is not None and loaded.job.seams == 2


# --------------------------------------------------------------------------- process entries


def _one_seam(**process) -> Problem:
    """The job's second seam alone (woven), with ``process`` entries changed."""
    problem = load_problem(JOB).seam_problem(1)
    return with_values(problem, {f"process.{key}": value for key, value in process.items()})


def test_min_time_with_a_run_in_welds_the_whole_seam_at_the_speed_it_reports():
    problem = _one_seam(run_in=0.05, run_out=0.05)
    solution = plan(problem, objective="min_time")
    assert solution.complete, solution.message
    job = solution.job
    assert job is not None
    speed_reported = float(job.weld_speed_m_s[0])
    assert speed_reported > 0.005  # min_time: faster than the file's 5 mm/s
    s, _, speed = _weld_check(problem, solution, 0)
    assert s.min() <= 1e-4 and s.max() >= 0.3 - 1e-4
    assert np.all(np.abs(speed[1:-1] - speed_reported) <= SPEED * speed_reported)


def test_a_run_in_too_short_for_the_weld_speed_says_how_long_it_must_be():
    problem = _one_seam(run_in=1e-6)
    with pytest.raises(ProcessError, match=r"run_in = 1e-06 m is too short .* at least"):
        plan(problem, objective="min_time")


def test_a_flying_start_with_a_dwell_is_refused():
    problem = load_problem(JOB).seam_problem(1)
    with pytest.raises(ProblemError, match=r"start_dwell.*flying start"):
        with_values(problem, {"process.start_dwell": 0.5})


@pytest.mark.parametrize(
    ("pattern", "extra"),
    [("triangle", {}), ("trapezoid", {"edge_hold": 0.2})],
)
def test_triangle_and_trapezoid_weaves_are_held_within_the_corner_tolerance(pattern, extra):
    tolerance = 2e-4
    entries = {
        "weave.pattern": pattern,
        "weave.amplitude": 0.002,
        "weave.wavelength": 0.01,
        "weave.corner_tolerance": tolerance,
        "seam.speed": 0.002,
        **{f"weave.{key}": value for key, value in extra.items()},
    }
    base = load_problem(JOB).seam_problem(1)
    data = _woven_mapping(base, entries)
    problem = problem_from_mapping(data, "<woven>")
    solution = plan(problem)
    assert solution.complete, solution.message
    s, offset, speed = _weld_check(problem, solution, 0, pattern_tolerance=tolerance)
    amplitude, wavelength = _measured(s, offset)
    assert abs(amplitude - 0.002) <= tolerance * (1 + 1e-3)  # the corners cut by the tolerance
    assert wavelength == pytest.approx(0.01, rel=0.01)
    assert np.all(np.abs(speed[1:-1] - 0.002) <= SPEED * 0.002)


def _woven_mapping(problem: Problem, entries: dict) -> dict:
    from mwr_opt.problem import problem_to_mapping

    data = problem_to_mapping(problem)
    weave = {
        key.split(".", 1)[1]: value for key, value in entries.items() if key.startswith("weave.")
    }
    data["weave"] = weave
    data["seam"]["speed"] = entries["seam.speed"]
    return data


def test_weaving_raises_the_joint_rates_and_the_report_gives_both_speeds():
    woven = _one_seam()
    job = plan(woven).job
    assert job is not None
    assert job.fastest_speed_m_s[0] <= job.fastest_unwoven_m_s[0]
    plain = plan(with_values(woven.seam_problem(0), {})).job
    assert plain is not None


def test_a_job_needs_the_optimal_strategy():
    with pytest.raises(ProblemError, match="the 'optimal' strategy for a weld job"):
        plan(load_problem(JOB), "hybrid")


def test_a_weave_applies_to_the_paper_strategies_too():
    problem = _one_seam(run_in=0.0, run_out=0.0, approach=0.0, end_dwell=0.0)
    assert not problem.is_job
    for strategy in ("ik", "hybrid"):
        solution = plan(problem, strategy)
        assert solution.complete, solution.message
        start, x, y, _ = _line_frame(problem, 0)
        tcp, _ = contract_fk(problem.geometry, solution.q)
        s = (tcp - start) @ x
        wanted = _sharp_weave("sine", 0.0015, 0.004, s)
        assert np.abs((tcp - start) @ y - wanted).max() <= problem.planner.error_threshold


def test_a_sweep_over_weave_entries_says_which_weaves_the_robot_holds():
    """amplitude × speed: which weaves can this robot hold? An infeasible point names the
    fastest speed its weave allows, and a plan just below that speed welds the bead at it."""
    from mwr_opt.sweeps import sweep

    problem = _one_seam()
    rows = sweep(
        problem,
        {"weave.amplitude": [0.0015, 0.006], "seam.speed": [0.005]},
        executor="serial",
        progress=False,
    ).set_index("weave.amplitude")
    held, wide = rows.loc[0.0015], rows.loc[0.006]
    assert held["ok"] and held["feasible"], held["message"]
    assert abs(held["weld_speed_m_s"] - 0.005) <= SPEED * 0.005
    assert wide["ok"] and not wide["feasible"]
    assert wide["status"] == "infeasible"
    assert "weave" in wide["message"] and "cannot be held along the bead" in wide["message"]
    fastest = float(wide["fastest_speed_m_s"])
    assert 0 < fastest < 0.005
    slower = with_values(problem, {"weave.amplitude": 0.006, "seam.speed": 0.99 * fastest})
    solution = plan(slower)
    assert solution.complete, solution.message
    _, _, speed = _weld_check(slower, solution, 0)
    assert np.all(np.abs(speed[1:-1] - 0.99 * fastest) <= SPEED * 0.99 * fastest)


def test_a_sweep_of_a_job_sets_the_entries_of_its_later_seams():
    from mwr_opt.sweeps import sweep

    rows = sweep(
        load_problem(JOB),
        {"seams[1].weave.amplitude": [0.003, 0.006], "seams[1].speed": [0.004]},
        feasibility_only=True,
        executor="serial",
        progress=False,
    ).set_index("seams[1].weave.amplitude")
    assert rows["requested_speed_m_s"].tolist() == [0.004, 0.004]  # the seam that binds: 2
    assert all(place.startswith("seam 2: ") for place in rows["binding_place"])
    # Eq. 4's fastest speed falls as the weave widens (its rates grow with 2πA/λ)
    assert rows.loc[0.006, "fastest_speed_m_s"] < rows.loc[0.003, "fastest_speed_m_s"]


def test_the_job_figure_shows_each_phase_where_the_servo_samples_have_it():
    from matplotlib.colors import to_rgba

    from mwr_opt.plots import PHASE_COLOURS, PlotError, job_figure

    solution, problem = _job(), load_problem(JOB)
    servo = solution.servo
    fig = job_figure(solution, problem)
    timeline = fig.axes[0]
    labels = {text.get_text() for text in timeline.get_legend().get_texts()}
    assert labels == {PHASES[code] for code in np.unique(servo.phase)}
    welds = [
        band.get_paths()[0].vertices[:, 0]
        for band in timeline.collections
        if np.allclose(band.get_facecolor()[0], to_rgba(PHASE_COLOURS["weld"]))
    ]
    is_weld = (servo.phase == _code("weld")).astype(int)
    starts = np.flatnonzero(np.diff(np.r_[0, is_weld]) == 1)
    stops = np.flatnonzero(np.diff(np.r_[is_weld, 0]) == -1)
    assert len(welds) == len(starts) == 2
    for x, first, last in zip(welds, starts, stops, strict=True):
        assert x.min() == pytest.approx(servo.t[first]) and x.max() == pytest.approx(servo.t[last])
    seams = sorted(t.get_text() for t in timeline.texts)
    assert seams == ["seam 1", "seam 2"]
    used = fig.axes[2].lines[0].get_ydata()
    assert 0.0 < np.max(used) <= 100.0 * SLACK  # the velocity limits hold
    with pytest.raises(PlotError, match="servo samples by phase"):
        job_figure(plan(load_problem(REPO / "problems" / "paper_line.toml"), "hybrid"), problem)


# --------------------------------------------------------------------------- unseen jobs


@settings(
    max_examples=6,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    pattern=st.sampled_from(["sine", "triangle", "trapezoid"]),
    amplitude=st.floats(0.0005, 0.0015),
    wavelength=st.floats(0.006, 0.012),
    heading=st.floats(-0.8, 0.8),
    backwards=st.booleans(),
    x0=st.floats(0.47, 0.52),
    length=st.floats(0.02, 0.04),
    speed=st.floats(0.002, 0.004),
    flying=st.booleans(),
)
def test_jobs_not_seen_before_hold_the_contract_on_every_servo_sample(
    pattern, amplitude, wavelength, heading, backwards, x0, length, speed, flying
):
    """A woven line in the horizontal plane within 0.8 rad of ±y (a 10° work angle across a
    seam along x leans the torch along the vehicle axis, which the arm cannot hold off its
    base axis), in reach, with dwells or a flying start and end."""
    tolerance = 0.1 * amplitude if pattern != "sine" else 0.0
    direction = math.pi / 2 + heading + (math.pi if backwards else 0.0)
    start = np.array([x0, 0.1, 0.05])
    end = start + length * np.array([math.cos(direction), math.sin(direction), 0.0])
    weave = {"weave.corner_tolerance": tolerance} if tolerance else {}
    data = _woven_mapping(
        load_problem(JOB).seam_problem(1),
        {
            "weave.pattern": pattern,
            "weave.amplitude": amplitude,
            "weave.wavelength": wavelength,
            "seam.speed": speed,
            **weave,
        },
    )
    data["seam"].update(start=start.tolist(), end=end.tolist())
    run = 0.01 if flying else 0.0
    data["process"].update(
        run_in=run, run_out=run, start_dwell=0.0 if flying else 0.2,
        end_dwell=0.0 if flying else 0.3, approach=0.02,
    )  # fmt: skip
    problem = problem_from_mapping(data, "<unseen>")
    try:
        solution = plan(problem)
    except StartError:  # out of reach at this heading: said so, and no plan
        assume(False)
    except ProcessError as error:  # an approach or retract out of reach: said so
        assume("leaves the reach" not in str(error))
        raise
    assume(solution.status.value != "position_limit")  # runs into a limit: said so
    assert solution.complete, solution.message
    servo, limits = solution.servo, problem.limits
    period = problem.planner.servo_period
    # the limits at every sample
    assert np.all(servo.qd <= limits.velocity_max * SLACK)
    assert np.all(servo.qd >= limits.velocity_min * SLACK)
    assert np.all(np.abs(servo.qdd) <= limits.acceleration * SLACK)
    assert np.all(np.abs(np.diff(servo.qdd, axis=0)) / period <= limits.jerk * SLACK)
    # the woven weld within the threshold (the corner tolerance near corners), the torch on d
    s, offset, along = _weld_check(problem, solution, 0, pattern_tolerance=tolerance)
    at_speed = np.abs(along[1:-1] - speed) <= SPEED * speed
    job = solution.job
    if flying:
        assert np.all(at_speed)
        assert s.min() <= 1e-5 and s.max() >= length - 1e-5
    else:  # after the reported ramps
        edge = 2 * speed * period  # np.gradient's centred difference reaches one sample out
        inner = s[1:-1]
        cruise = (inner >= job.ramp_in_m[0] + edge) & (inner <= length - job.ramp_out_m[0] - edge)
        assert np.all(at_speed[cruise])
        dwell = servo.phase == _code("dwell")
        assert np.all(servo.qd[dwell] == 0) and np.all(servo.qdd[dwell] == 0)
    periods = length / wavelength
    if periods >= 2:  # the measured weave over whole periods
        measured_amplitude, measured_wavelength = _measured(s, offset)
        slack = tolerance if pattern != "sine" else 0.01 * amplitude
        threshold = problem.planner.error_threshold  # the tracking, beside the corner cut
        assert abs(measured_amplitude - amplitude) <= slack * (1 + 1e-3) + threshold
        assert measured_wavelength == pytest.approx(wavelength, rel=0.01)
    # approach and retract straight along the torch axis, above the seam
    z = _line_frame(problem, 0)[3]
    for phase, at_seam in (("approach", -1), ("retract", 0)):
        index = np.flatnonzero(servo.phase == _code(phase))
        tcp, axis = contract_fk(problem.geometry, servo.q[index])
        anchor = tcp[at_seam]  # where it meets the (woven) weld path, checked above
        away = tcp - anchor
        across = away - (away @ axis[0])[:, None] * axis[0]
        assert np.linalg.norm(across, axis=1).max() <= problem.planner.error_threshold
        assert np.all(away @ z >= -1e-9)


def test_a_job_that_runs_into_a_limit_at_a_later_seam_says_which_and_keeps_that_part():
    problem = with_values(load_problem(JOB), {"limits.position_max[0]": 2.45})
    solution = plan(problem)
    assert solution.status.value == "position_limit"
    assert solution.message.startswith("seam 2 of 2: y = ")
    assert solution.servo is None  # a job is executed whole or not at all
    # the part kept is seam 2's valid part, on its woven seam (the contract, not the planner)
    assert np.all(solution.q[:, 0] <= 2.45 * SLACK)
    start, x, y, _ = _line_frame(problem, 1)
    tcp, _ = contract_fk(problem.geometry, solution.q)
    s = (tcp - start) @ x
    weave = problem.seams[1].weave
    wanted = _sharp_weave("sine", weave.amplitude, weave.wavelength, s)
    off = np.linalg.norm(tcp - (start + s[:, None] * x + wanted[:, None] * y), axis=1)
    assert off.max() <= problem.planner.error_threshold * SLACK
    assert s.max() > 0.1  # it got well into seam 2 before the limit


def test_a_later_seam_out_of_reach_is_named_in_the_start_error():
    problem = with_values(load_problem(JOB), {"seams[1].end": [1.2, 2.3, 0.05]})
    with pytest.raises(StartError, match=r"no start for seam 2 of 2 found by IK"):
        plan(problem)
