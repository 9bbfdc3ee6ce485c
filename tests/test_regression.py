"""Regression tests on solutions: golden files, the comparison, ``mwr-opt compare``, the plugin.

Every bundled problem is re-planned with its default strategy (``optimal``)
and compared with ``tests/golden/<name>.npz`` through the ``golden_solution``
fixture of :mod:`mwr_opt.pytest_plugin`; regenerate them with
``pytest tests/test_regression.py --update-golden`` after an intended change.
docs/regression.md explains the tolerances.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from mwr_opt.cli import EXIT_INVALID, main
from mwr_opt.fingerprint import planner_settings, problem_content, problem_hash
from mwr_opt.problem import (
    Problem,
    load_problem,
    problem_from_mapping,
    problem_to_mapping,
    with_values,
)
from mwr_opt.solution import Corrections, PlanStatus, ServoSamples, Solution, load_solution
from mwr_opt.strategies import plan
from mwr_opt.testing import (
    ATOL_Q,
    Difference,
    SolutionMismatch,
    assert_solution_close,
    compare_solutions,
)

pytest_plugins = ["pytester"]

PROBLEM_FILES = sorted((REPO / "problems").glob("*.toml"))
PROBLEM_IDS = [path.stem for path in PROBLEM_FILES]
GOLDEN = Path(__file__).resolve().parent / "golden"
GOLDEN_BUDGET_BYTES = 5_000_000
SAMPLE_ARRAYS = (
    "t", "q", "qd", "qdd", "phase", "ik_used", "tcp_position", "tcp_angles", "ideal_position",
    "position_error", "orientation_error",
)  # fmt: skip


@functools.cache
def _problem(name: str) -> Problem:
    """The bundled problem, its source as the repository-relative path (kept in the goldens)."""
    source = f"problems/{name}.toml"
    return problem_from_mapping(problem_to_mapping(load_problem(REPO / source)), source)


@functools.cache
def _solution(name: str) -> Solution:
    return plan(_problem(name))


@functools.cache
def _golden(name: str) -> Solution:
    return load_solution(GOLDEN / f"{name}.npz")


def _frozen(values: np.ndarray) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


def _with_velocity_limit(problem: Problem, joint: int, factor: float) -> Problem:
    """``problem`` with limits.velocity[joint] (both bounds) scaled by ``factor``."""
    limits = problem.limits
    return with_values(
        problem,
        {
            f"limits.velocity_min[{joint}]": float(limits.velocity_min[joint] * factor),
            f"limits.velocity_max[{joint}]": float(limits.velocity_max[joint] * factor),
        },
    )


def _with_seam_speed(problem: Problem, factor: float) -> Problem:
    """``problem`` with the seam welded ``factor`` times faster (same length)."""
    velocity = (problem.seam.velocity * factor).tolist()
    return with_values(problem, {"seam.velocity": velocity, "seam.length": problem.seam.length})


def _with_arrays(solution: Solution, **arrays: object) -> Solution:
    for array in arrays.values():
        if isinstance(array, np.ndarray):
            array.setflags(write=False)
    return dataclasses.replace(solution, **arrays)


def _truncated(solution: Solution, count: int) -> Solution:
    """The first ``count`` samples of ``solution`` (corrections after them dropped)."""
    corrections = solution.ik_corrections
    keep = corrections.sample < count
    arrays: dict[str, object] = {
        name: getattr(solution, name)[:count].copy() for name in SAMPLE_ARRAYS
    }
    arrays["ik_corrections"] = Corrections(
        *(getattr(corrections, f.name)[keep].copy() for f in dataclasses.fields(corrections))
    )
    stats = dataclasses.replace(
        solution.stats, samples=count, duration_s=float(solution.t[count - 1] - solution.t[0])
    )
    return dataclasses.replace(_with_arrays(solution, **arrays), stats=stats)


# --------------------------------------------------------------------------- the bundled suite


@pytest.mark.parametrize("name", PROBLEM_IDS)
def test_bundled_problem_matches_its_golden(name, golden_solution):
    golden_solution(name, _solution(name))


def test_every_bundled_problem_has_a_small_golden():
    goldens = sorted(GOLDEN.glob("*.npz"))
    assert [path.stem for path in goldens] == PROBLEM_IDS
    assert sum(path.stat().st_size for path in goldens) < GOLDEN_BUDGET_BYTES
    for path in goldens:
        golden = load_solution(path)
        assert golden.metadata["problem_hash"] == problem_hash(_problem(path.stem))
        assert golden.strategy == "optimal"
        assert golden.servo is None or golden.servo.omitted


def test_the_golden_of_runs_into_limit_is_the_partial_plan():
    golden = _golden("runs_into_limit")
    assert golden.status is PlanStatus.POSITION_LIMIT
    assert "theta4" in golden.message and golden.t[-1] < _problem("runs_into_limit").seam.duration


@pytest.mark.parametrize(
    ("name", "change", "quantity"),
    [
        ("long_seam_y", lambda p: _with_velocity_limit(p, 3, 0.99), "q"),
        ("paper_line", lambda p: _with_seam_speed(p, 1.01), "t"),
        ("runs_into_limit", lambda p: _with_seam_speed(p, 1.01), "samples"),
    ],
    ids=["velocity3_minus_1pc", "seam_speed_plus_1pc", "partial_seam_speed_plus_1pc"],
)
def test_a_changed_problem_fails_its_golden_naming_the_quantity_and_sample(
    name, change, quantity, golden_solution, request
):
    if request.config.getoption("--update-golden"):
        pytest.skip("compares a changed plan with the golden: must not overwrite it")
    changed = plan(change(_problem(name)))
    with pytest.raises(SolutionMismatch) as raised:
        golden_solution(name, changed)
    message = str(raised.value)
    assert "the problem changed" in message
    assert "--update-golden" in message
    assert re.search(r"\bq: \d+ of \d+ differ .*; worst at sample \d+ \(t = [0-9.]+ s", message)
    assert any(d.quantity == quantity for d in raised.value.differences)
    # the numbers alone, without the problem hash, show the change too
    numbers = compare_solutions(changed, _golden(name), check_metadata=False)
    q = next(d for d in numbers if d.quantity == "q")
    assert q.sample is not None and q.component in ("y", *(f"theta{i}" for i in range(1, 6)))
    assert abs(q.difference or 0.0) > 1e3 * ATOL_Q


def test_changed_velocity_limit_names_the_joint_whose_margin_moved():
    changed = plan(_with_velocity_limit(_problem("paper_line"), 3, 0.99))
    text = str(compare_solutions(changed, _golden("paper_line"), check_metadata=False))
    assert "stats.velocity_margin: worst at theta3" in text
    assert re.search(r"nlp\.margin: \d+ of 100 differ .* NLP segment \d+ \(s = ", text)


def test_round_off_level_input_noise_stays_within_the_default_tolerances():
    """Inputs moved by a few ulps (like another libm's sin/cos) do not fail a comparison."""
    rng = np.random.default_rng(7)
    problem = _problem("long_seam_y")
    eps = np.finfo(float).eps

    def jitter(values: np.ndarray) -> np.ndarray:
        return _frozen(values * (1 + 4 * eps * rng.uniform(-1, 1, np.shape(values))))

    limits = problem.limits
    noisy = with_values(
        problem,
        {
            "start.q": jitter(problem.start_q).tolist(),
            "seam.velocity": jitter(problem.seam.velocity).tolist(),
            **{
                f"limits.{f.name}": jitter(getattr(limits, f.name)).tolist()
                for f in dataclasses.fields(limits)
                if getattr(limits, f.name) is not None  # effort: none given
            },
        },
    )
    assert problem_hash(noisy) != problem_hash(problem)
    assert_solution_close(plan(noisy), _solution("long_seam_y"), check_metadata=False)


# --------------------------------------------------------------------------- metadata, servo=False


def test_metadata_names_the_problem_the_strategy_and_the_settings():
    solution = _solution("paper_line")
    problem = _problem("paper_line")
    assert solution.metadata["problem_hash"] == problem_hash(problem)
    assert solution.metadata["strategy"] == "optimal"
    assert solution.metadata["solver_settings"] == planner_settings(problem.planner)
    assert set(solution.metadata["solver_settings"]) == {
        "strategy", "step", "error_threshold", "angle_threshold", "max_step_angle",
        "servo_period", "objective", "theta1_redundancy", "nlp_steps", "weights",
    }  # fmt: skip


def test_problem_hash_ignores_the_source_and_sees_every_limit():
    problem = _problem("paper_line")
    assert "source" not in problem_content(problem)
    elsewhere = problem_from_mapping(problem_to_mapping(problem), "elsewhere.toml")
    assert elsewhere.source == "elsewhere.toml" and elsewhere != problem
    assert problem_hash(elsewhere) == problem_hash(problem)
    assert re.fullmatch(r"[0-9a-f]{64}", problem_hash(problem))
    hashes = {problem_hash(_with_velocity_limit(problem, joint, 0.99)) for joint in range(6)}
    assert len(hashes | {problem_hash(problem)}) == 7


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_saving_without_servo_keeps_a_summary_that_is_compared(tmp_path: Path, suffix):
    full = _solution("paper_line")
    path = full.save(tmp_path / f"s{suffix}", servo=False)
    light = load_solution(path)
    assert len(light.servo.t) == 0 and light.servo.q.shape == (0, 6)
    assert light.servo.omitted is True
    assert light.servo.samples == len(full.servo.t)
    assert light.servo.duration_s == full.servo.t[-1] - full.servo.t[0]
    assert light.metadata == full.metadata
    assert compare_solutions(full, light) == []
    # an NPZ keeps the servo samples in their compact form: smaller, not 10 times smaller
    shrink = 10 if suffix == ".json" else 1
    assert path.stat().st_size < full.save(tmp_path / f"full{suffix}").stat().st_size / shrink
    shifted = full.servo.q.copy()
    shifted[-1, 2] += 1e-4
    moved = ServoSamples.of(full.servo.t, shifted, full.servo.qd, full.servo.qdd)
    differences = compare_solutions(_with_arrays(full, servo=moved), light)
    assert [d.quantity for d in differences] == ["servo.q_end"]
    assert differences[0].component == "theta2"


def test_a_solution_without_servo_is_saved_unchanged(tmp_path: Path):
    hybrid = plan(_problem("paper_line"), "hybrid")
    loaded = load_solution(hybrid.save(tmp_path / "h.npz", servo=False))
    assert loaded.servo is None
    assert_solution_close(loaded, hybrid)


# --------------------------------------------------------------------------- assert_solution_close


def test_equal_solutions_and_changes_below_tolerance_pass():
    golden = _golden("paper_line")
    assert compare_solutions(golden, golden) == []
    q = golden.q.copy()
    q[10, 1] += 0.1 * ATOL_Q
    angles = golden.tcp_angles.copy()
    angles[:, 0] += 2 * np.pi  # the same orientation
    assert_solution_close(_with_arrays(golden, q=q, tcp_angles=angles), golden)


def test_one_changed_sample_of_q_is_named_with_its_time_and_joint():
    golden = _golden("paper_line")
    q = golden.q.copy()
    q[123, 3] += 1e-4
    with pytest.raises(SolutionMismatch) as raised:
        assert_solution_close(_with_arrays(golden, q=q), golden)
    message = str(raised.value)
    assert isinstance(raised.value, AssertionError)
    assert f"sample 123 (t = {golden.t[123]:.9g} s), theta3" in message
    assert "q: 1 of 501 differ by more than atol_q = 1e-07" in message
    assert "difference +0.0001 rad" in message
    (difference,) = raised.value.differences
    assert (difference.quantity, difference.sample, difference.component) == ("q", 123, "theta3")
    assert difference.time == golden.t[123]
    assert difference.golden == golden.q[123, 3]
    assert difference.difference == pytest.approx(1e-4)
    json.dumps(difference.to_dict())


def test_a_changed_y_sample_is_named_with_metres():
    golden = _golden("long_seam_y")
    q = golden.q.copy()
    q[700, 0] -= 2e-6
    text = str(compare_solutions(_with_arrays(golden, q=q), golden)[0])
    assert f"sample 700 (t = {golden.t[700]:.9g} s), y:" in text
    assert text.endswith("difference -2e-06 m")


def test_a_changed_status_and_message_are_reported():
    golden = _golden("paper_line")
    stopped = dataclasses.replace(
        golden, status=PlanStatus.VELOCITY_LIMIT, message="theta3 too fast"
    )
    with pytest.raises(
        SolutionMismatch, match="status: actual 'velocity_limit' vs golden 'complete'"
    ):
        assert_solution_close(stopped, golden)
    quantities = [d.quantity for d in compare_solutions(stopped, golden)]
    assert quantities == ["status", "message"]


def test_different_lengths_are_reported_and_the_common_samples_compared():
    golden = _golden("paper_line")
    short = _truncated(golden, 300)
    differences = compare_solutions(short, golden)
    by_quantity = {d.quantity: d for d in differences}
    assert "samples: actual 300" in by_quantity["samples"].text
    assert "vs golden 501" in by_quantity["samples"].text
    assert "q" not in by_quantity and "t" not in by_quantity  # the first 300 agree
    assert {"samples", "corrections", "stats.duration_s"} <= set(by_quantity)


def test_changed_ik_calls_and_problem_are_reported():
    golden = _golden("paper_line")
    changed = dataclasses.replace(
        golden,
        stats=dataclasses.replace(golden.stats, ik_calls=golden.stats.ik_calls + 1),
        metadata={**golden.metadata, "problem_hash": "0" * 64},
    )
    text = "\n".join(map(str, compare_solutions(changed, golden)))
    assert text.startswith("the problem changed: problem_hash actual 000000000000…")
    assert f"stats.ik_calls: actual {golden.stats.ik_calls + 1} vs golden" in text
    assert compare_solutions(changed, golden, check_metadata=False)[0].quantity == (
        "stats.ik_calls"
    )


def test_changed_solver_settings_are_named():
    golden = _golden("paper_line")
    settings = {**golden.metadata["solver_settings"], "step": 0.05}
    changed = dataclasses.replace(golden, metadata={**golden.metadata, "solver_settings": settings})
    (difference,) = compare_solutions(changed, golden)
    assert difference.text == "solver_settings.step: actual 0.05 vs golden 0.1"


def test_compute_times_and_nlp_iterations_are_not_compared():
    golden = _golden("paper_line")
    changed = dataclasses.replace(
        golden,
        stats=dataclasses.replace(golden.stats, compute_time_s=123.0, phase_times_s={}),
        nlp=dataclasses.replace(golden.nlp, iterations=99),
    )
    assert compare_solutions(changed, golden) == []


def test_tolerances_must_be_non_negative():
    golden = _golden("paper_line")
    with pytest.raises(ValueError, match="argument atol_q: expected a finite number >= 0"):
        compare_solutions(golden, golden, atol_q=-1.0)


def test_difference_is_readable_alone():
    difference = Difference("status", "status: actual 'a' vs golden 'b'", actual="a", golden="b")
    assert str(difference) == "status: actual 'a' vs golden 'b'"
    assert difference.to_dict()["quantity"] == "status"


# --------------------------------------------------------------------------- mwr-opt compare


def test_compare_cli_equal_different_and_invalid(tmp_path: Path, capsys):
    golden = GOLDEN / "paper_line.npz"
    copy = tmp_path / "copy.npz"
    shutil.copyfile(golden, copy)
    assert main(["compare", str(copy), str(golden)]) == 0
    assert capsys.readouterr().out.strip() == "equal"

    solution = load_solution(golden)
    q = solution.q.copy()
    q[250, 2] += 3e-6
    changed = _with_arrays(solution, q=q).save(tmp_path / "changed.json")
    assert main(["compare", str(changed), str(golden)]) == 1
    out = capsys.readouterr().out
    assert f"differs from the golden solution {golden} in 1 quantity" in out
    assert f"sample 250 (t = {solution.t[250]:.9g} s), theta2" in out
    assert main(["compare", str(changed), str(golden), "--atol-q", "1e-5"]) == 0
    capsys.readouterr()

    assert main(["compare", str(changed), str(golden), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["equal"] is False
    assert report["differences"][0]["quantity"] == "q"
    assert report["differences"][0]["sample"] == 250
    assert report["differences"][0]["component"] == "theta2"

    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(golden.read_bytes()[:1000])
    for bad in (corrupt, tmp_path / "absent.npz", tmp_path / "wrong.csv"):
        assert main(["compare", str(bad), str(golden)]) == EXIT_INVALID
        captured = capsys.readouterr()
        assert captured.out == ""
        assert captured.err.startswith("mwr-opt compare: error: ")
        assert captured.err.count("\n") == 1


def test_compare_cli_rejects_a_negative_tolerance(capsys):
    with pytest.raises(SystemExit) as raised:
        main(["compare", "a.npz", "b.npz", "--atol-position", "-1"])
    assert raised.value.code == 2
    assert "expected a finite number >= 0" in capsys.readouterr().err


# --------------------------------------------------------------------------- the pytest plugin

PINNED_TEST = """
from mwr_opt.solution import load_solution


def test_pin(golden_solution):
    golden_solution("pinned", load_solution({source!r}))
"""


def test_update_golden_writes_the_file_and_then_the_test_passes(pytester: pytest.Pytester):
    pytester.makepyfile(test_pin=PINNED_TEST.format(source=str(GOLDEN / "paper_line.npz")))
    missing = pytester.runpytest()
    missing.assert_outcomes(failed=1)
    missing.stdout.fnmatch_lines(["*golden solution*pinned.npz does not exist*--update-golden*"])

    written = pytester.runpytest("--update-golden")
    written.assert_outcomes(passed=1)
    written.stdout.fnmatch_lines(["*mwr-opt: wrote 1 golden solution*", "*pinned.npz"])
    assert_solution_close(pytester.path / "golden" / "pinned.npz", GOLDEN / "paper_line.npz")

    pytester.runpytest().assert_outcomes(passed=1)


def test_the_plugin_fails_on_a_change_and_honours_the_ini_folder(pytester: pytest.Pytester):
    pytester.makeini("[pytest]\nmwr_golden_dir = pins\n")
    pytester.makepyfile(test_pin=PINNED_TEST.format(source=str(GOLDEN / "paper_line.npz")))
    pytester.runpytest("--update-golden").assert_outcomes(passed=1)
    assert (pytester.path / "pins" / "pinned.npz").is_file()

    pytester.makepyfile(test_pin=PINNED_TEST.format(source=str(GOLDEN / "vertical_seam.npz")))
    changed = pytester.runpytest()
    changed.assert_outcomes(failed=1)
    changed.stdout.fnmatch_lines(
        [
            "*SolutionMismatch*differs from the golden solution*pinned.npz in * quantities:",
            "*the problem changed*",
            "*run pytest with --update-golden to accept it*",
        ]
    )


def test_the_plugin_rejects_names_that_leave_the_golden_folder(pytester: pytest.Pytester):
    pytester.makepyfile(
        """
        import pytest

        def test_name(golden_solution):
            with pytest.raises(ValueError, match="relative name"):
                golden_solution.path("../outside")
            assert golden_solution.path("suite/a").name == "a.npz"
            assert golden_solution.path("b.json").suffix == ".json"
        """
    )
    pytester.runpytest().assert_outcomes(passed=1)


def test_a_version_1_golden_reads_as_the_version_2_one():
    """tests/golden/v1/paper_line.npz is the golden as format 1 wrote it (flat servo_* and
    step_* arrays, the NLP in metadata["pipeline"]); it reads into the same typed parts."""
    v1_path = GOLDEN / "v1" / "paper_line.npz"
    with np.load(v1_path, allow_pickle=False) as archive:
        assert json.loads(str(archive["header"]))["format_version"] == 1
        assert {"step_margin", "servo_t", "correction_sample"} <= set(archive.files)
    v1, v2 = load_solution(v1_path), _golden("paper_line")
    assert (
        "pipeline" not in v1.metadata and v1.metadata["problem_hash"] == v2.metadata["problem_hash"]
    )
    assert v1.weld == v2.weld and v1.retimed == v2.retimed
    assert v1.nlp.status == v2.nlp.status and v1.servo.samples == v2.servo.samples
    for name in SAMPLE_ARRAYS:
        np.testing.assert_allclose(getattr(v1, name), getattr(v2, name), rtol=0, atol=1e-9)
    for part in ("ik_corrections", "nlp"):
        for item in dataclasses.fields(getattr(v1, part)):
            a, b = getattr(getattr(v1, part), item.name), getattr(getattr(v2, part), item.name)
            if isinstance(a, np.ndarray):
                np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12, err_msg=item.name)
    assert_solution_close(v1, v2)


def test_a_field_added_later_changes_the_hash_only_when_it_is_used():
    """The goldens' problem_hash was computed before planner.theta1_redundancy and
    planner.weights.theta1 existed (test above: they still match); using them changes it."""
    problem = _problem("paper_line")
    assert problem_hash(problem) == _golden("paper_line").metadata["problem_hash"]
    for change in ({"planner.weights.theta1": 1.0}, {"planner.theta1_redundancy": "fixed"}):
        assert problem_hash(problem.with_values(change)) != problem_hash(problem)
    settings = {**_golden("paper_line").metadata["solver_settings"]}
    settings.pop("theta1_redundancy", None)  # as a file from before the field has it
    old = dataclasses.replace(_golden("paper_line"), metadata={"solver_settings": settings})
    assert compare_solutions(_golden("paper_line"), old) == []
    fixed = plan(problem.with_values({"planner.theta1_redundancy": "fixed"}), "hybrid")
    text = str(compare_solutions(fixed, old, check_metadata=True))
    assert "solver_settings.theta1_redundancy: actual 'fixed' vs golden 'use'" in text
