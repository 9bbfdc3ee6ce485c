"""The interactive 3D view: the robot against an independent FK, the trace's colours against
independent speeds and margins, the phases, bounded frames, errors, the CLI, offline HTML.

The browser's side (rendering, the slider moving the robot) is tests/test_view_browser.py.
"""

from __future__ import annotations

import dataclasses
import math
import re
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
import pytest
from conftest import OFFSET_GEOMETRY, REPO, contract_fk
from hypothesis import given
from hypothesis import strategies as st

import mwr_opt
from mwr_opt import view3d
from mwr_opt.cli import EXIT_INVALID, EXIT_OK, build_parser, main
from mwr_opt.errors import InputError
from mwr_opt.problem import Problem, load_problem, with_values
from mwr_opt.solution import PHASES, WELD, Solution
from mwr_opt.strategies import plan
from mwr_opt.urdf import urdf_text
from mwr_opt.view3d import (
    COLOURS,
    DEFAULT_FRAMES,
    MAX_FRAMES,
    MAX_PHASE_MARKERS,
    MAX_TRACE_POINTS,
    ROBOT_PARTS,
    ViewError,
    check_view_options,
    view,
    write_view,
)

PAPER = REPO / "problems" / "paper_line.toml"
TOL = 1e-9  # [m]: vertices are products of a few rotations and lengths of about 1 m


@pytest.fixture(scope="module")
def problem() -> Problem:
    return load_problem(PAPER)


@pytest.fixture(scope="module")
def fast(problem: Problem) -> Solution:
    """An optimal plan with servo samples: the paper's seam at its fastest (674 samples)."""
    return plan(problem, "optimal", objective="min_time")


@pytest.fixture(scope="module")
def offset_problem(problem: Problem) -> Problem:
    g = OFFSET_GEOMETRY
    return with_values(
        problem, {"robot.base_offset": list(g.base_offset), "robot.a2": g.a2, "robot.d5": g.d5}
    )


@pytest.fixture(scope="module")
def offset_plan(offset_problem: Problem) -> Solution:
    return plan(offset_problem, "optimal", objective="min_time")


@pytest.fixture(scope="module")
def dense(problem: Problem) -> Solution:
    """The paper's seam at 1 mm/s: 50,027 servo samples, more than the trace keeps."""
    return plan(problem, "optimal")


# --------------------------------------------------------------------------- helpers


def points(geometry, q: np.ndarray) -> dict[str, np.ndarray]:
    """The contract's joint points of one q, written here (conftest's contract_fk for the TCP)."""
    y, t1, t2 = q[0], q[1], q[2]

    def u(phi: float) -> np.ndarray:
        return np.array([math.sin(phi) * math.cos(t1), math.sin(phi) * math.sin(t1), math.cos(phi)])

    base = np.array([0.0, y, 0.0]) + np.asarray(geometry.base_offset)
    p2 = base + np.array([0.0, 0.0, geometry.a1])
    p3 = p2 + geometry.a2 * u(t2)
    tcp, axis = contract_fk(geometry, q[None, :])
    p4 = tcp[0] - geometry.d5 * axis[0]
    return {"base": base, "p2": p2, "p3": p3, "p4": p4, "tcp": tcp[0]}


def urdf_sizes(problem: Problem) -> dict[str, dict[str, float | list[float]]]:
    """Each link's visual shape and sizes as the URDF gives them."""
    root = ET.fromstring(urdf_text(problem.geometry, problem.limits))
    sizes = {}
    for link in root.findall("link"):
        shape = link.find("visual/geometry/*")
        if shape is None:
            continue
        entry: dict[str, float | list[float]] = {
            key: [float(v) for v in value.split()] if key == "size" else float(value)
            for key, value in shape.attrib.items()
        }
        sizes[link.get("name")] = {"shape": shape.tag, **entry}  # type: ignore[dict-item]
    return sizes


def xyz(trace) -> np.ndarray:
    return np.column_stack([np.asarray(trace.x), np.asarray(trace.y), np.asarray(trace.z)])


def on_cylinder(vertices: np.ndarray, start, end, radius: float) -> np.ndarray:
    """Which vertices lie on the rim of either end of the cylinder from start to end."""
    axis = np.asarray(end) - np.asarray(start)
    length = float(np.linalg.norm(axis))
    relative = vertices - start
    along = relative @ (axis / length)
    radial = np.linalg.norm(relative - along[:, None] * (axis / length), axis=1)
    at_end = (np.abs(along) < TOL) | (np.abs(along - length) < TOL)
    return at_end & (np.abs(radial - radius) < TOL)


def named(figure: go.Figure, name: str):
    (found,) = [trace for trace in figure.data if trace.name == name]
    return found


def trace_of(figure: go.Figure):
    (found,) = [trace for trace in figure.data if str(trace.name).startswith("TCP trace")]
    return found


def hover_times(trace) -> np.ndarray:
    return np.array([float(re.match(r"t = ([-\d.]+) s", text).group(1)) for text in trace.text])


# --------------------------------------------------------------------------- the robot


@pytest.mark.parametrize("which", ["paper", "offset"])
def test_robot_at_each_frame_is_the_urdf_geometry_posed_by_an_independent_fk(
    which, problem, fast, offset_problem, offset_plan
):
    problem, solution = (problem, fast) if which == "paper" else (offset_problem, offset_plan)
    g = problem.geometry
    figure = view(solution, problem, frames=9)
    samples = figure.layout.meta["samples"]
    assert figure.layout.meta["kind"] == "servo" and len(figure.frames) == len(samples) == 9
    sizes = urdf_sizes(problem)
    link_radius = sizes["link1"]["radius"]
    assert [sizes[f"link{i}"]["length"] for i in (1, 2, 3, 5)] == [g.a1, g.a2, g.a3, g.d5]
    for frame, sample in zip(figure.frames, samples, strict=True):
        expected = points(g, solution.servo.q[sample])
        parts = {name: xyz(frame.data[i]) for i, name in enumerate(ROBOT_PARTS)}
        np.testing.assert_allclose(xyz(frame.data[len(ROBOT_PARTS)])[0], expected["tcp"], atol=TOL)

        torch = parts["torch"]
        assert on_cylinder(torch, expected["p4"], expected["tcp"], sizes["link5"]["radius"]).all()
        assert np.isclose(torch, expected["tcp"], atol=0.05).all(axis=1).any()  # the tip's rim
        arm = parts["arm"]
        links = [("base", "p2"), ("p2", "p3"), ("p3", "p4")]
        rims = np.array([on_cylinder(arm, expected[a], expected[b], link_radius) for a, b in links])
        assert rims.any(axis=0).all() and rims.sum(axis=1).min() > 0  # every link drawn
        wrist = np.linalg.norm(parts["wrist"] - expected["p4"], axis=1)
        np.testing.assert_allclose(wrist, sizes["link4"]["radius"], atol=TOL)

        width, depth, height = sizes["vehicle"]["size"]
        centre = expected["base"] - np.array([0.0, 0.0, height / 2])
        corners = np.abs(parts["vehicle"] - centre)
        np.testing.assert_allclose(corners, np.tile([width / 2, depth / 2, height / 2], (8, 1)))
    first = [xyz(trace) for trace in figure.data[: len(ROBOT_PARTS) + 1]]
    for drawn, framed in zip(first, figure.frames[0].data, strict=True):
        np.testing.assert_array_equal(drawn, xyz(framed))  # the figure starts at frame 0


def test_robot_colours_are_the_urdf_materials(problem, fast):
    figure = view(fast, problem, frames=2)
    root = ET.fromstring(urdf_text(problem.geometry, problem.limits))
    rgba = {m.get("name"): m.find("color").get("rgba") for m in root.findall("material")}
    material = {
        link.get("name"): link.find("visual/material").get("name")
        for link in root.findall("link")
        if link.find("visual") is not None
    }
    for part, link in zip(ROBOT_PARTS, ("vehicle", "link1", "link4", "link5"), strict=True):
        red, green, blue, _ = (float(v) for v in rgba[material[link]].split())
        css = f"rgb({round(255 * red)},{round(255 * green)},{round(255 * blue)})"
        assert named(figure, part).color == css


def test_scene_holds_every_frame_at_equal_scale(problem, fast):
    figure = view(fast, problem, frames=20)
    scene = figure.layout.scene
    lower = np.array([scene[f"{a}axis"].range[0] for a in "xyz"])
    upper = np.array([scene[f"{a}axis"].range[1] for a in "xyz"])
    for frame in figure.frames:
        for trace in frame.data:
            vertices = xyz(trace)
            assert (vertices >= lower).all() and (vertices <= upper).all()
    ratio = np.array([scene.aspectratio[a] for a in "xyz"])
    np.testing.assert_allclose(ratio / ratio.max(), (upper - lower) / (upper - lower).max())


# --------------------------------------------------------------------------- frames


@pytest.mark.parametrize("frames", [1, 2, 7, MAX_FRAMES])
def test_frames_are_the_samples_nearest_to_evenly_spaced_times(problem, fast, frames):
    figure = view(fast, problem, frames=frames)
    t = fast.servo.t
    samples = np.array(figure.layout.meta["samples"])
    assert len(figure.frames) == len(samples) == len(figure.layout.sliders[0].steps) == frames
    targets = np.linspace(t[0], t[-1], frames)
    spacing = np.max(np.diff(t))
    assert np.all(np.abs(t[samples] - targets) <= spacing / 2 + 1e-12)
    steps = figure.layout.sliders[0].steps
    assert [list(step.args[0]) for step in steps] == [[frame.name] for frame in figure.frames]
    assert [float(step.label) for step in steps] == pytest.approx(t[samples], abs=0.006)


def test_more_frames_than_samples_gives_one_frame_a_sample(problem, fast):
    short = dataclasses.replace(
        fast,
        servo=dataclasses.replace(
            fast.servo, t=fast.servo.t[:5], q=fast.servo.q[:5], qd=fast.servo.qd[:5], phase=None
        ),
    )
    figure = view(short, problem, frames=40)
    assert figure.layout.meta["samples"] == [0, 1, 2, 3, 4]


def test_knots_of_a_paper_strategy_are_viewed_with_their_own_timing(problem):
    hybrid = plan(problem, "hybrid")
    figure = view(hybrid, problem, frames=5)
    assert figure.layout.meta["kind"] == "knots"
    samples = figure.layout.meta["samples"]
    tcp = np.array([xyz(frame.data[len(ROBOT_PARTS)])[0] for frame in figure.frames])
    np.testing.assert_allclose(tcp, contract_fk(problem.geometry, hybrid.q[samples])[0], atol=TOL)


def test_the_file_size_is_bounded_by_the_frames(problem, dense, tmp_path: Path):
    """plotly.js, then about 10 kB a frame and at most MAX_TRACE_POINTS of trace."""
    import plotly.offline

    javascript = len(plotly.offline.get_plotlyjs().encode("utf-8"))
    sizes = {}
    for frames in (10, MAX_FRAMES):
        out = write_view(dense, problem, tmp_path / f"view{frames}.html", frames=frames)
        sizes[frames] = out.stat().st_size - javascript
    per_frame = (sizes[MAX_FRAMES] - sizes[10]) / (MAX_FRAMES - 10)
    assert 1_000 < per_frame < 12_000
    assert sizes[10] < 500_000  # trace, seam, markers and layout
    assert len(trace_of(view(dense, problem, frames=2)).x) <= MAX_TRACE_POINTS


# --------------------------------------------------------------------------- trace colours


def test_trace_is_the_tcp_at_servo_samples_coloured_by_their_speed(problem, dense):
    figure = view(dense, problem, colour="speed", frames=2)
    trace = trace_of(figure)
    t, q = dense.servo.t, dense.servo.q
    samples = np.searchsorted(t, hover_times(trace) - 1e-4)  # t printed to the ms
    assert len(samples) <= MAX_TRACE_POINTS and samples[0] == 0 and samples[-1] == len(t) - 1
    np.testing.assert_allclose(xyz(trace), contract_fk(problem.geometry, q[samples])[0], atol=TOL)
    following = np.where(samples + 1 < len(t), samples + 1, samples - 1)
    tcp, _ = contract_fk(problem.geometry, q)
    speed = np.linalg.norm(tcp[following] - tcp[samples], axis=1) / np.abs(
        t[following] - t[samples]
    )
    np.testing.assert_allclose(trace.line.color, speed * 1e3, rtol=1e-9, atol=1e-9)
    assert trace.line.cmin == 0 and trace.line.cmax == pytest.approx(speed.max() * 1e3)


def test_trace_coloured_by_margin_is_how_much_faster_the_limits_allow(problem, dense):
    figure = view(dense, problem, colour="margin", frames=2)
    trace = trace_of(figure)
    samples = np.searchsorted(dense.servo.t, hover_times(trace) - 1e-4)
    qd = dense.servo.qd[samples]
    low, high = np.asarray(problem.limits.velocity_min), np.asarray(problem.limits.velocity_max)
    with np.errstate(divide="ignore"):
        each = np.where(qd > 0, high / qd, np.where(qd < 0, low / qd, np.inf))
    ratio = each.min(axis=1)  # scale the joint rates by this and a velocity limit binds
    colour = np.asarray(trace.line.color)
    lower, upper = trace.line.cmin, trace.line.cmax
    inside = np.isfinite(ratio) & (np.log10(ratio) >= lower) & (np.log10(ratio) <= upper)
    assert inside.sum() > len(ratio) / 2
    np.testing.assert_allclose(colour[inside], np.log10(ratio[inside]), rtol=1e-12)
    np.testing.assert_allclose(colour[np.log10(ratio) > upper], upper)
    assert lower <= 0.0  # a ratio of 1 (at a limit) is on the scale
    # the hover text names the binding limit, and says how much faster
    for k in np.flatnonzero(np.isfinite(ratio))[::97]:
        joint = int(np.argmin(each[k]))
        side = "max" if qd[k, joint] > 0 else "min"
        assert f"{mwr_opt.JOINT_NAMES[joint]} velocity_{side}" in trace.text[k]


# --------------------------------------------------------------------------- phases and seam


def test_each_phase_has_a_marker_where_its_runs_begin_and_the_title_names_it(problem, fast):
    count = len(fast.servo.t)
    codes = np.full(count, WELD, dtype=np.int8)
    codes[:50] = PHASES.index("approach")
    codes[50:80] = PHASES.index("dwell")
    codes[300:320] = PHASES.index("dwell")
    codes[-60:] = PHASES.index("retract")
    job = dataclasses.replace(fast, servo=dataclasses.replace(fast.servo, phase=codes))
    figure = view(job, problem, frames=30)
    starts = np.flatnonzero(np.diff(np.concatenate([[-1], codes])))
    for name in ("approach", "dwell", "weld", "retract"):
        mine = starts[codes[starts] == PHASES.index(name)]
        expected, _ = contract_fk(problem.geometry, fast.servo.q[mine])
        np.testing.assert_allclose(xyz(named(figure, name)), expected, atol=TOL)
    assert {"run-in", "run-out", "transit"}.isdisjoint(trace.name for trace in figure.data)
    for frame, sample in zip(figure.frames, figure.layout.meta["samples"], strict=True):
        assert f"· {PHASES[codes[sample]]} ·" in frame.layout.title.text


def test_phase_markers_are_capped(problem, fast):
    codes = (np.arange(len(fast.servo.t)) % 2).astype(np.int8)  # a new run every sample
    job = dataclasses.replace(fast, servo=dataclasses.replace(fast.servo, phase=codes))
    figure = view(job, problem, frames=2)
    markers = sum(len(named(figure, name).x) for name in PHASES[:2])
    assert markers <= MAX_PHASE_MARKERS


def test_seam_is_the_ideal_weld_positions(problem, fast):
    figure = view(fast, problem, frames=2)
    seam = xyz(named(figure, "seam"))
    weld = np.asarray(fast.ideal_position)[np.asarray(fast.phase) == WELD]
    assert np.isfinite(seam).all()
    np.testing.assert_array_equal(seam, weld)  # fewer knots than MAX_TRACE_POINTS: all of them


# --------------------------------------------------------------------------- errors


@given(st.one_of(st.integers(-(10**6), 10**6), st.floats(), st.booleans(), st.text(), st.none()))
def test_frames_are_a_whole_number_in_range(value):
    valid = isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_FRAMES
    if valid:
        check_view_options(value, "speed")
    else:
        with pytest.raises(ViewError, match="frames"):
            check_view_options(value, "speed")


@pytest.mark.parametrize("colour", ["red", "Speed", "", None, 1])
def test_colour_is_one_of_the_choices(problem, fast, colour):
    with pytest.raises(ViewError, match="colour"):
        view(fast, problem, colour=colour)


def test_a_file_without_servo_samples_is_refused(problem, fast):
    with pytest.raises(ViewError, match="no servo samples"):
        view(fast.without_servo(), problem)


def test_a_solution_of_another_robot_is_refused(problem, fast):
    with pytest.raises(ViewError, match="another robot"):
        view(fast, with_values(problem, {"robot.a2": 0.45}))


@pytest.mark.parametrize(
    ("damage", "match"),
    [
        (lambda s: {"t": s.t[:1], "q": s.q[:1], "qd": s.qd[:1], "phase": None}, "at least 2"),
        (lambda s: {"t": s.t[::-1].copy()}, "increasing"),
        (lambda s: {"q": np.where(np.arange(len(s.t))[:, None] == 3, np.nan, s.q)}, "finite"),
        (lambda s: {"qd": s.qd[:, :5]}, "qd"),
        (lambda s: {"phase": np.full(len(s.t), len(PHASES), dtype=np.int8)}, "phase"),
    ],
    ids=["one sample", "time backwards", "NaN q", "qd shape", "phase code"],
)
def test_damaged_servo_samples_are_named_errors(problem, fast, damage, match):
    broken = dataclasses.replace(fast, servo=dataclasses.replace(fast.servo, **damage(fast.servo)))
    with pytest.raises(ViewError, match=match):
        view(broken, problem)


def test_arguments_of_the_wrong_type_are_input_errors(problem, fast, tmp_path: Path):
    with pytest.raises(InputError, match="solution"):
        view("fast.npz", problem)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="problem"):
        view(fast, PAPER)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="path"):
        write_view(fast, problem, 3)  # type: ignore[arg-type]
    with pytest.raises(ViewError, match=r"use \.html"):
        write_view(fast, problem, tmp_path / "view.png")
    with pytest.raises(ViewError, match="does not exist"):
        write_view(fast, problem, tmp_path / "missing" / "view.html")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- the file and the CLI


class _Tags(HTMLParser):
    """The start tags of a page with their attributes (script bodies are not markup)."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))


def test_the_html_file_fetches_nothing(problem, fast, tmp_path: Path):
    out = write_view(fast, problem, tmp_path / "view.html", frames=3)
    page = out.read_text("utf-8")
    parser = _Tags()
    parser.feed(page)
    scripts = [attrs for tag, attrs in parser.tags if tag == "script"]
    assert scripts and all("src" not in attrs for attrs in scripts)  # every script inline
    linked = [(tag, attrs) for tag, attrs in parser.tags if {"src", "href"} & set(attrs)]
    assert linked == []  # no stylesheet, image, font or frame from anywhere
    assert "Plotly.newPlot" in page and f'id="{view3d.DIV_ID}"' in page
    assert len(page) > 3_000_000  # plotly.js is in it
    assert [p.name for p in tmp_path.iterdir()] == ["view.html"]


def test_the_public_name_is_the_function(problem, fast):
    import mwr_opt.view3d  # the module first: the package's name must stay the function

    assert mwr_opt.view is view3d.view
    assert isinstance(mwr_opt.view(fast, problem, frames=2), go.Figure)


def test_the_figure_displays_inline_in_jupyter(fast, tmp_path: Path):
    """A real kernel runs ``mwr_opt.view(...)`` as a cell's last line: its output is the figure."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    saved = fast.save(tmp_path / "fast.npz")
    cell = (
        "import mwr_opt\n"
        f"solution = mwr_opt.load_solution({str(saved)!r})\n"
        f"mwr_opt.view(solution, mwr_opt.load_problem({str(PAPER)!r}), frames=3)"
    )
    notebook = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(cell)])
    nbclient.NotebookClient(notebook, timeout=300, kernel_name="python3").execute()
    (output,) = notebook.cells[0].outputs
    assert output.output_type in ("display_data", "execute_result")
    shown = output.data["application/vnd.plotly.v1+json"]  # what JupyterLab renders
    assert len(shown["frames"]) == 3 and shown["layout"]["meta"]["kind"] == "servo"
    assert "Plotly.newPlot" in output.data.get("text/html", "Plotly.newPlot")  # classic


def _view_parser():
    commands = next(a for a in build_parser()._actions if a.dest == "command")
    return commands.choices["view"]


def test_cli_options_are_the_modules(capsys):
    options = {action.dest: action for action in _view_parser()._actions}
    assert tuple(options["colour"].choices) == COLOURS
    assert options["frames"].default == DEFAULT_FRAMES
    assert f"1..{MAX_FRAMES}" in options["frames"].help


def test_cli_writes_the_view(fast, tmp_path: Path, capsys, monkeypatch):
    saved = fast.save(tmp_path / "fast.npz")
    out = tmp_path / "view.html"
    argv = ["view", str(saved), "--html", str(out), "--colour", "margin", "--frames", "4"]
    assert main(argv) == EXIT_OK  # the problem: the file the solution names
    printed = capsys.readouterr()
    assert printed.err == "" and printed.out.startswith(f"saved     view: {out}")
    assert "margin" in out.read_text("utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fast.npz", "view.html"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--frames", "0"], "frames = 0: expected a whole number from 1 to 500"),
        (["--frames", "501"], "frames = 501"),
        (["--problem", str(REPO / "problems" / "missing.toml")], "missing.toml"),
    ],
)
def test_cli_bad_input_exits_2_in_one_line_and_keeps_the_old_file(
    fast, tmp_path: Path, capsys, extra, message
):
    saved = fast.save(tmp_path / "fast.npz")
    out = tmp_path / "view.html"
    out.write_text("the old view")
    assert main(["view", str(saved), "--html", str(out), *extra]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("mwr-opt view: error:")
    assert out.read_text() == "the old view"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fast.npz", "view.html"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--frames", "ten"], "argument --frames: invalid int value"),
        (["--colour", "red"], "argument --colour: invalid choice"),
    ],
)
def test_cli_bad_option_syntax_is_argparse_exit_2(fast, tmp_path: Path, capsys, extra, message):
    out = tmp_path / "view.html"
    with pytest.raises(SystemExit) as raised:
        main(["view", str(tmp_path / "fast.npz"), "--html", str(out), *extra])
    assert raised.value.code == EXIT_INVALID
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_cli_refuses_a_file_without_servo_samples(fast, tmp_path: Path, capsys):
    saved = fast.save(tmp_path / "summary.npz", servo=False)
    out = tmp_path / "view.html"
    assert main(["view", str(saved), "--html", str(out), "--problem", str(PAPER)]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no servo samples" in err
    assert not out.exists()


def test_cli_write_failure_leaves_nothing_behind(fast, tmp_path: Path, capsys):
    saved = fast.save(tmp_path / "fast.npz")
    (tmp_path / "view.html").mkdir()  # os.replace cannot put a file over a folder
    argv = ["view", str(saved), "--html", str(tmp_path / "view.html"), "--frames", "2"]
    assert main(argv) == EXIT_INVALID
    assert "cannot write the view" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fast.npz", "view.html"]
    assert list((tmp_path / "view.html").iterdir()) == []


def test_cli_needs_the_problem_when_the_recorded_file_is_gone(fast, tmp_path: Path, capsys):
    moved = dataclasses.replace(fast, metadata={**fast.metadata, "source": "gone/paper.toml"})
    saved = moved.save(tmp_path / "fast.npz")
    out = tmp_path / "view.html"
    assert main(["view", str(saved), "--html", str(out)]) == EXIT_INVALID
    assert "pass --problem PROBLEM" in capsys.readouterr().err
    assert main(["view", str(saved), "--html", str(out), "--problem", str(PAPER)]) == EXIT_OK
    assert out.is_file()


def test_a_name_in_the_file_is_shown_as_text_not_markup(problem, fast, tmp_path: Path):
    name = '</script><a href="https://example.com">x</a><b>bold</b>'
    odd = dataclasses.replace(fast, problem_name=name)
    out = write_view(odd, problem, tmp_path / "view.html", frames=2)
    page = out.read_text("utf-8")
    assert name not in page and "</script><a" not in page
    title = view(odd, problem, frames=2).frames[0].layout.title.text
    assert "&lt;/script&gt;&lt;a href=" in title and "<a" not in title
