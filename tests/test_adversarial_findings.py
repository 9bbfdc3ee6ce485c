"""Regression tests of what the adversarial run (``tests/adversarial.py``) found.

Each test reproduces one finding of docs/reliability.md ("Adversarial run") in a
few lines: before its fix, a traceback, a bare exception from numpy or Python,
an option that exit 0 silently ignored, or an error message over two lines.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from mwr_opt.animate import AnimationError, animate_solution, check_animation_options
from mwr_opt.check import check_problem
from mwr_opt.cli import EXIT_INVALID, main
from mwr_opt.errors import InputError, MwrError, OptionError, ProblemError
from mwr_opt.problem import Limits, load_problem
from mwr_opt.solution import Solution, SolutionError, load_solution
from mwr_opt.solution_files import read_solution
from mwr_opt.strategies import plan
from mwr_opt.sweeps import SweepError, parse_assignment, sweep
from mwr_opt.testing import assert_solution_close, compare_solutions
from mwr_opt.urdf import joint_limits_yaml, urdf_text, write_urdf

PAPER = REPO / "problems" / "paper_line.toml"
V3 = "limits.velocity[3]"


@pytest.fixture(scope="module")
def problem():
    return load_problem(PAPER).with_values({"seam.length": 0.005})


@pytest.fixture(scope="module")
def solution(problem) -> Solution:
    return plan(problem, "hybrid")


@pytest.fixture(scope="module")
def saved(solution, tmp_path_factory) -> Path:
    return solution.save(tmp_path_factory.mktemp("findings") / "h.json")


def _one_error_line(capsys, command: str) -> str:
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"mwr-opt {command}: error: "), lines[0]
    return lines[0]


# --------------------------------------------------------------------------- CLI


@pytest.mark.parametrize("name", ["bad\nname.toml", "bad\rname.toml"])
def test_a_file_name_with_a_line_break_stays_on_one_error_line(name, tmp_path, capsys):
    assert main(["check", str(tmp_path / name)]) == EXIT_INVALID
    line = _one_error_line(capsys, "check")
    assert "\r" not in line
    assert "bad\\nname" in line or "bad\\rname" in line


def test_an_animation_path_with_a_newline_stays_on_one_error_line(saved, tmp_path, capsys):
    out = tmp_path / "no\nfolder" / "a.gif"
    assert main(["animate", str(saved), "--out", str(out)]) == EXIT_INVALID
    assert "no\\nfolder" in _one_error_line(capsys, "animate")


def test_stdout_that_cannot_encode_a_name_does_not_crash(tmp_path):
    """A non-UTF-8 file name (surrogate escapes) printed on a strict UTF-8 stdout."""
    path = os.fsencode(tmp_path) + b"/ok\xff.toml"
    with open(path, "wb") as handle:
        handle.write(PAPER.read_bytes())
    done = subprocess.run(
        [sys.executable, "-m", "mwr_opt.cli", "plan", path, "--strategy", "hybrid", "--quiet"],
        capture_output=True,
        env={**os.environ, "PYTHONIOENCODING": "utf-8:strict"},
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert b"Traceback" not in done.stderr


def test_a_lone_surrogate_in_a_solution_is_printed_escaped(saved, tmp_path):
    data = json.loads(saved.read_text())
    data["strategy"] = "\ud800"
    changed = tmp_path / "s.json"
    changed.write_text(json.dumps(data))
    done = subprocess.run(
        [sys.executable, "-m", "mwr_opt.cli", "compare", str(changed), str(saved)],
        capture_output=True,
        timeout=300,
    )
    assert done.returncode == 1, done.stderr
    assert b"Traceback" not in done.stderr
    assert b"\\ud800" in done.stdout


@pytest.mark.parametrize("command", ["check", "plan"])
def test_the_same_set_path_twice_is_refused(command, capsys):
    argv = [command, str(PAPER), "--set", f"{V3}=0.3", "--set", f"{V3}=0.4"]
    assert main(argv) == EXIT_INVALID
    assert "set twice" in _one_error_line(capsys, command)


def test_an_alias_and_its_name_are_the_same_set_path(capsys):
    argv = ["check", str(PAPER), "--set", "planner.nlp_steps=3", "--set", "planner.nlp_segments=4"]
    assert main(argv) == EXIT_INVALID
    assert "set twice" in _one_error_line(capsys, "check")


@pytest.mark.parametrize(
    "assignment",
    [
        "limits.velocity[" + "9" * 5000 + "]=0.2",
        "limits.velocity[99999999999999999999]=0.2",
        "planner.step=" + "1" * 4301,
        f"{V3}=0.1:0.2:" + "9" * 5000,
    ],
)
def test_a_set_with_a_number_too_long_for_int_is_a_named_error(assignment, capsys):
    assert main(["check", str(PAPER), "--set", assignment]) == EXIT_INVALID
    _one_error_line(capsys, "check")


def test_the_cli_imports_no_numpy_before_main():
    """A Ctrl-C while the console script imports mwr_opt.cli has no handler yet: keep it short."""
    done = subprocess.run(
        [sys.executable, "-c", "import sys, mwr_opt.cli; print('numpy' in sys.modules)"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.stdout.strip() == "False", done.stderr


def test_ctrl_c_while_main_imports_is_one_line(tmp_path):
    """SIGINT early in ``mwr-opt plan`` (while numpy and the planner are imported)."""
    process = subprocess.Popen(
        [sys.executable, "-m", "mwr_opt.cli", "plan", str(PAPER), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=300)
    # killed by the signal itself (before Python installed its handler, on a loaded machine
    # still in its own start-up) is as good as 130, if it said nothing
    assert process.returncode in (130, 0, -signal.SIGINT), err
    if process.returncode != 0:
        assert err.splitlines() in (["mwr-opt plan: interrupted"], []), err


def test_a_sweep_objective_for_a_strategy_without_one_is_refused(problem, tmp_path):
    with pytest.raises(OptionError, match="only the 'optimal' strategy has an objective"):
        sweep(problem, {V3: [0.3]}, strategy="hybrid", objective="track", executor="serial")


def test_a_sweep_objective_with_a_hybrid_problem_is_refused(problem):
    hybrid = problem.with_values({"planner.strategy": "hybrid"})
    with pytest.raises(OptionError, match="'hybrid'"):
        sweep(hybrid, {V3: [0.3]}, objective="min_time", executor="serial")


@pytest.mark.parametrize(
    ("executor", "scheduler"), [("serial", None), ("dask", "tcp://127.0.0.1:9")]
)
def test_sweep_workers_that_would_change_nothing_are_refused(problem, executor, scheduler):
    with pytest.raises(SweepError, match="workers = 4"):
        sweep(
            problem,
            {V3: [0.3]},
            feasibility_only=True,
            executor=executor,
            scheduler=scheduler,
            workers=4,
        )


@pytest.mark.parametrize("seed", [-1, 1.5, "x", [1, 2], True])
def test_a_random_sweep_seed_is_a_whole_number_at_least_zero(problem, seed):
    with pytest.raises(SweepError, match="seed = "):
        sweep(
            problem,
            {V3: "0.3:0.4"},
            mode="random",
            samples=2,
            seed=seed,
            executor="serial",
            feasibility_only=True,
        )


def test_sweep_of_something_that_is_not_a_problem_is_an_input_error():
    with pytest.raises(InputError, match="argument problem"):
        sweep(None, {V3: [0.3]}, executor="serial", feasibility_only=True)  # type: ignore[arg-type]


def test_a_sweep_over_an_index_of_5000_digits_is_a_named_error(tmp_path, capsys):
    argv = ["sweep", str(PAPER), "--set", "limits.velocity[" + "9" * 5000 + "]=0.2"]
    argv += [
        "--feasibility-only",
        "--executor",
        "serial",
        "--quiet",
        "--out",
        str(tmp_path / "s.csv"),
    ]
    assert main(argv) == EXIT_INVALID
    assert "an index from 0 to 5" in _one_error_line(capsys, "sweep")


def test_parse_assignment_of_a_5000_digit_integer_is_a_sweep_error():
    with pytest.raises(SweepError, match="5000 digits"):
        parse_assignment(f"{V3}=" + "1" * 5000)


@pytest.mark.parametrize(
    "expression",
    [f"{V3}=0.1:0.2:" + "9" * 5000, f"{V3}=" + "a" * 5000 + ":1:3", f"{V3}=" + "1:" * 3000],
)
def test_a_refused_set_expression_is_quoted_once(expression):
    with pytest.raises(SweepError) as caught:
        parse_assignment(expression)
    assert len(str(caught.value)) < len(expression) + 1000


# --------------------------------------------------------------------------- problems


def test_a_long_unknown_key_is_shortened_in_the_message(tmp_path):
    text = PAPER.read_text(encoding="utf-8").replace(
        "[planner]", "[planner]\n" + "x" * 10_000 + " = 1"
    )
    path = tmp_path / "p.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ProblemError) as caught:
        load_problem(path)
    assert len(str(caught.value)) < 1000


def test_with_values_with_an_index_of_5000_digits_is_a_problem_error(problem):
    with pytest.raises(ProblemError, match="an index from 0 to 5"):
        problem.with_values({"limits.velocity[" + "9" * 5000 + "]": 1.0})


def test_an_index_with_leading_zeros_still_names_its_element(problem):
    assert problem.with_values({"limits.velocity[0003]": 0.2}).limits.velocity_max[3] == 0.2


@pytest.mark.parametrize("value", [None, "problems/paper_line.toml", {"name": "x"}])
def test_check_problem_of_something_that_is_not_a_problem_is_an_input_error(value):
    with pytest.raises(InputError, match="argument problem"):
        check_problem(value)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- solutions


@pytest.mark.parametrize(
    "tolerance", [{"atol_q": -1}, {"atol_q": float("nan")}, {"atol_q": "1"}, {"rtol_stats": None}]
)
def test_a_bad_compare_tolerance_is_an_input_error(solution, tolerance):
    with pytest.raises(InputError, match="expected a finite number >= 0"):
        compare_solutions(solution, solution, **tolerance)
    with pytest.raises(InputError):
        assert_solution_close(solution, solution, **tolerance)


def test_a_solution_whose_metadata_holds_nan_is_refused_on_loading(saved, tmp_path):
    data = json.loads(saved.read_text())
    data["metadata"]["x"] = float("nan")
    path = tmp_path / "nan.json"
    path.write_text(json.dumps(data))
    with pytest.raises(SolutionError, match="metadata: expected strict JSON"):
        load_solution(path)


def test_saving_metadata_that_is_not_strict_json_is_a_solution_error(solution, tmp_path):
    changed = dataclasses.replace(solution, metadata={**solution.metadata, "x": float("inf")})
    for suffix in (".json", ".npz"):
        with pytest.raises(SolutionError, match="cannot be written as a solution file"):
            changed.save(tmp_path / f"s{suffix}")
        assert not (tmp_path / f"s{suffix}").exists()


def test_a_file_too_large_for_memory_says_so(saved, monkeypatch):
    """A 2 GB file under the 3 GB cap of the adversarial run: MemoryError has no text."""
    import mwr_opt.solution_files as files

    def no_memory(path):
        raise MemoryError

    monkeypatch.setattr(files, "_read_json", no_memory)
    with pytest.raises(SolutionError, match=r"\(not enough memory to read it\)"):
        read_solution(saved)


def test_a_float16_index_array_is_read_without_a_numpy_warning(solution, tmp_path):
    """An .npz whose ik_corrections.sample is float16: no RuntimeWarning from the range check."""
    path = solution.save(tmp_path / "s.npz")
    with np.load(path) as archive:
        arrays = {name: archive[name] for name in archive.files}
    arrays["ik_corrections.sample"] = arrays["ik_corrections.sample"].astype(np.float16)
    np.savez(path, **arrays)
    with np.errstate(all="raise"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert read_solution(path).ik_corrections.sample.dtype == np.int64


# --------------------------------------------------------------------------- animation, URDF


GLYPHS = "\U0001f642 \u4e2d\u6587 \x00 \x01"
"""Characters DejaVu Sans cannot draw: matplotlib warns "Glyph … missing from font"."""


def test_a_name_the_font_cannot_draw_gives_no_warning_in_a_figure(problem, tmp_path):
    import warnings

    from mwr_opt.plots import margin_figure, save_figure

    named = plan(problem.with_values({"name": GLYPHS}))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        save_figure(margin_figure(named, problem.geometry), tmp_path / "m.png")


def test_a_name_the_font_cannot_draw_gives_no_warning_in_an_animation(solution, problem, tmp_path):
    import warnings

    named = dataclasses.replace(solution, strategy=GLYPHS, problem_name=GLYPHS)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        animate_solution(named, problem, tmp_path / "a.gif", frames=2, dpi=10)


@pytest.mark.parametrize("frames", [10**9, 100_001])
def test_too_many_frames_are_refused_before_drawing(frames):
    with pytest.raises(AnimationError, match="from 1 to 100000"):
        check_animation_options(frames, 20, 80)


def test_animate_frames_10_to_the_9_is_one_line(saved, tmp_path, capsys):
    argv = ["animate", str(saved), "--out", str(tmp_path / "a.gif"), "--frames", "1000000000"]
    assert main(argv) == EXIT_INVALID
    _one_error_line(capsys, "animate")


@pytest.mark.parametrize(
    ("args", "argument"),
    [
        (lambda s, p: (None, p, "a.gif"), "solution"),
        (lambda s, p: (s, None, "a.gif"), "problem"),
        (lambda s, p: (s, p, None), "path"),
        (lambda s, p: (s, p, 123), "path"),
    ],
)
def test_animate_solution_arguments_of_the_wrong_type_are_input_errors(
    args, argument, solution, problem, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=f"argument {argument}"):
        animate_solution(*args(solution, problem), frames=2, dpi=10)


def test_a_solution_position_of_1e308_is_refused_before_drawing(solution, problem, tmp_path):
    far = np.array(solution.ideal_position)
    far[-1, 2] = 1e308
    damaged = dataclasses.replace(solution, ideal_position=far)
    with pytest.raises(AnimationError, match="more than the 100000 m a scene can show"):
        animate_solution(damaged, problem, tmp_path / "a.gif", frames=2, dpi=10)


@pytest.fixture
def python_ctrl_c():
    """Python's own Ctrl-C handler for the test (a background shell's child ignores SIGINT)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _ctrl_c_turned_into_a_value_error() -> None:
    """What matplotlib's C++ drawing does with a Ctrl-C that lands in a callback."""
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)  # the handler raises KeyboardInterrupt here
    except KeyboardInterrupt:
        raise ValueError("Invalid affine transformation matrix") from None


def test_a_ctrl_c_a_library_turns_into_a_value_error_stays_an_interrupt(python_ctrl_c):
    from mwr_opt.errors import interrupts_kept

    with pytest.raises(KeyboardInterrupt), interrupts_kept():
        _ctrl_c_turned_into_a_value_error()
    with pytest.raises(ValueError, match="no Ctrl-C"), interrupts_kept():
        raise ValueError("no Ctrl-C: a ValueError stays one")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_ctrl_c_inside_matplotlib_while_animating_is_exit_130(
    saved, tmp_path, python_ctrl_c, monkeypatch, capsys
):
    from matplotlib.animation import PillowWriter

    monkeypatch.setattr(
        PillowWriter, "grab_frame", lambda self: _ctrl_c_turned_into_a_value_error()
    )
    argv = ["animate", str(saved), "--out", str(tmp_path / "a.gif"), "--frames", "3", "--dpi", "10"]
    assert main(argv) == 130
    assert capsys.readouterr().err == "mwr-opt animate: interrupted\n"
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_that_casadi_swallows_during_a_plan_is_exit_130(
    solution, python_ctrl_c, monkeypatch, capsys
):
    """CasADi catches a KeyboardInterrupt in an IPOPT callback (IPOPT returns
    NonIpopt_Exception_Thrown) and the pipeline falls back to the min_time NLP; the CLI
    still ends with the interrupt, not with exit 0."""
    import mwr_opt.strategies

    def swallowed(*args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        except KeyboardInterrupt:
            pass  # what CasADi's ipopt_nlp.cpp does (it warns "KeyboardInterruptException")
        return solution

    monkeypatch.setattr(mwr_opt.strategies, "plan", swallowed)
    assert main(["plan", str(PAPER), "--quiet"]) == 130
    assert capsys.readouterr().err == "mwr-opt plan: interrupted\n"


def _limits(value: np.ndarray) -> Limits:
    return Limits(value - 1, value + 1, value + 1, value + 1, value - 1, value + 1)


@pytest.mark.parametrize(
    "limits",
    [
        _limits(np.zeros(3)),
        _limits(np.full(6, np.nan)),
        Limits(*(["a"] * 6 for _ in range(6))),
    ],
    ids=["shape-3", "nan", "text"],
)
def test_urdf_of_hand_built_limits_that_are_not_six_finite_numbers(problem, limits):
    with pytest.raises(InputError, match="argument limits"):
        urdf_text(problem.geometry, limits)
    with pytest.raises(InputError, match="argument limits"):
        joint_limits_yaml(limits)


@pytest.mark.parametrize("path", [None, 123])
def test_write_urdf_to_something_that_is_not_a_path(problem, path):
    with pytest.raises(InputError, match="argument path"):
        write_urdf(problem, path)  # type: ignore[arg-type]


def test_every_finding_is_a_named_error():
    """The errors the fixes raise are all MwrError (the CLI prints them in one line)."""
    for kind in (InputError, OptionError, ProblemError, SolutionError, SweepError):
        assert issubclass(kind, MwrError)
