"""The strategy figure (the paper's Figs. 5–7) and the optimal plan's margin figure."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from conftest import PAPER_GEOMETRY, REPO

from mwr_opt.coordinates import JOINT_NAMES
from mwr_opt.plots import (
    ROWS,
    PlotError,
    angle_deviation,
    margin_figure,
    save_figure,
    strategy_figure,
)
from mwr_opt.problem import load_problem
from mwr_opt.robot import contract_points
from mwr_opt.solution import Solution
from mwr_opt.strategies import plan

STRATEGIES = ("ik", "screw", "hybrid")
THRESHOLD = 5e-6  # [m], the paper's 0.005 mm


@pytest.fixture(scope="module")
def solutions() -> list[Solution]:
    problem = load_problem(REPO / "problems" / "paper_line.toml")
    return [plan(problem, strategy) for strategy in STRATEGIES]


@pytest.fixture(scope="module")
def figure(solutions):
    return strategy_figure(solutions, threshold=THRESHOLD)


def axes_at(fig, row: str, column: int, columns: int = len(STRATEGIES)):
    return fig.axes[ROWS.index(row) * columns + column]


def line(ax, label: str):
    (found,) = [item for item in ax.get_lines() if item.get_label() == label]
    return found


def test_one_column_per_solution_titled_by_strategy(figure):
    assert len(figure.axes) == len(ROWS) * len(STRATEGIES)
    titles = [axes_at(figure, "position", c).get_title() for c in range(len(STRATEGIES))]
    assert titles == list(STRATEGIES)
    for ax in figure.axes[-len(STRATEGIES) :]:
        assert ax.get_xlabel() == "time [s]"


def test_single_solution_gives_one_column(solutions):
    fig = strategy_figure(solutions[2:])
    assert len(fig.axes) == len(ROWS)
    assert fig.axes[0].get_title() == "hybrid"
    assert not [
        ln for ln in fig.axes[ROWS.index("error")].get_lines() if ln.get_label() == "threshold"
    ]


@pytest.mark.parametrize("column", range(len(STRATEGIES)), ids=STRATEGIES)
def test_z_position_line_is_tcp_z_minus_seam_start_in_mm(figure, solutions, column):
    solution = solutions[column]
    z = line(axes_at(figure, "position", column), "Z")
    # the paper problem is all seam: its start is the first ideal point
    expected = (solution.tcp_position[:, 2] - solution.ideal_position[0, 2]) * 1e3
    np.testing.assert_allclose(z.get_xdata(), solution.t, rtol=0, atol=0)
    np.testing.assert_allclose(z.get_ydata(), expected, rtol=0, atol=1e-12)
    x = line(axes_at(figure, "position", column), "X")
    assert x.get_ydata()[-1] == pytest.approx(50.0, abs=1e-2)  # 50 mm seam


@pytest.mark.parametrize("column", range(len(STRATEGIES)), ids=STRATEGIES)
def test_error_line_is_distance_to_ideal_point_in_um(figure, solutions, column):
    solution = solutions[column]
    error = line(axes_at(figure, "error", column), "error")
    distance = np.linalg.norm(solution.tcp_position - solution.ideal_position, axis=1)
    np.testing.assert_allclose(error.get_ydata(), distance * 1e6, rtol=1e-12, atol=1e-12)
    components = axes_at(figure, "components", column)
    for index, name in enumerate("xyz"):
        expected = (solution.tcp_position[:, index] - solution.ideal_position[:, index]) * 1e6
        np.testing.assert_allclose(
            line(components, name).get_ydata(), expected, rtol=1e-12, atol=1e-12
        )


def test_threshold_line_is_dashed_at_the_threshold(figure):
    for column in range(len(STRATEGIES)):
        threshold = line(axes_at(figure, "error", column), "threshold")
        np.testing.assert_allclose(threshold.get_ydata(), [5.0, 5.0])
        assert threshold.get_linestyle() == "--"


def test_error_row_shares_one_scale_showing_the_screw_drift(figure, solutions):
    limits = {axes_at(figure, "error", c).get_ylim() for c in range(len(STRATEGIES))}
    assert len(limits) == 1
    (bottom, top), screw = limits.pop(), solutions[1]
    assert bottom == 0.0
    assert top > screw.stats.max_position_error_m * 1e6 > THRESHOLD * 1e6


def test_corrections_are_marked_at_their_times(figure, solutions):
    hybrid = solutions[2]
    assert len(hybrid.ik_corrections.sample) >= 1
    marker = line(axes_at(figure, "error", 2), "IK correction")
    np.testing.assert_array_equal(marker.get_xdata(), hybrid.t[hybrid.ik_corrections.sample])
    np.testing.assert_allclose(marker.get_ydata(), hybrid.ik_corrections.error_before * 1e6)
    screw_labels = {ln.get_label() for ln in axes_at(figure, "error", 1).get_lines()}
    assert "IK correction" not in screw_labels


def test_angle_row_shows_deviation_in_mrad(figure, solutions):
    for column, solution in enumerate(solutions):
        ax = axes_at(figure, "angles", column)
        for index, name in enumerate("αβγ"):
            expected = (solution.tcp_angles[:, index] - solution.tcp_angles[0, index]) * 1e3
            np.testing.assert_allclose(line(ax, name).get_ydata(), expected, atol=1e-9)


def test_angles_at_plus_minus_pi_are_unwrapped(solutions):
    base = solutions[1]
    rng = np.random.default_rng(7)
    angles = np.array(base.tcp_angles)
    noise = rng.uniform(-1e-9, 1e-9, size=len(angles))
    angles[:, 0] = np.where(np.arange(len(angles)) % 2 == 0, np.pi - 1e-10, -np.pi + 1e-10) + noise
    flipped = dataclasses.replace(base, tcp_angles=angles)
    deviation = angle_deviation(flipped)
    assert np.max(np.abs(deviation[:, 0])) < 1e-8
    fig = strategy_figure([flipped])
    alpha = line(fig.axes[ROWS.index("angles")], "α")
    assert np.max(np.abs(alpha.get_ydata())) < 1e-5  # mrad


def test_no_solutions_or_bad_threshold_is_a_plot_error(solutions):
    with pytest.raises(PlotError, match="at least one solution"):
        strategy_figure([])
    with pytest.raises(PlotError, match="threshold"):
        strategy_figure(solutions, threshold=-1.0)


def test_save_figure_writes_a_readable_png(figure, tmp_path: Path):
    path = save_figure(figure, tmp_path / "strategies.png")
    assert path == tmp_path / "strategies.png"
    assert path.stat().st_size > 0
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    assert [p.name for p in tmp_path.iterdir()] == ["strategies.png"]  # no temporary left


def test_save_figure_rejects_unknown_suffix_and_missing_folder(figure, tmp_path: Path):
    with pytest.raises(PlotError, match=r"unknown figure file type '\.xyz'.*\.png"):
        save_figure(figure, tmp_path / "figure.xyz")
    with pytest.raises(PlotError, match="does not exist"):
        save_figure(figure, tmp_path / "missing" / "figure.png")
    assert list(tmp_path.iterdir()) == []


def test_library_and_cli_do_not_import_matplotlib():
    code = (
        "import sys, mwr_opt, mwr_opt.cli, mwr_opt.strategies, mwr_opt.solution; "
        "print('matplotlib' in sys.modules, 'tqdm' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO
    )
    assert out.stdout.split() == ["False", "False"]


def test_legend_lists_corrections_even_when_the_last_column_has_none(solutions):
    fig = strategy_figure([solutions[2], solutions[1]], threshold=THRESHOLD)
    legend = axes_at(fig, "error", 1, columns=2).get_legend()
    assert [text.get_text() for text in legend.get_texts()] == [
        "error",
        "threshold",
        "IK correction",
    ]


# --------------------------------------------------------------------------- margin figure


@pytest.fixture(scope="module")
def optimal() -> Solution:
    return plan(load_problem(REPO / "problems" / "paper_line.toml"), "optimal")


@pytest.fixture(scope="module")
def margins(optimal):
    return margin_figure(optimal, PAPER_GEOMETRY)


def test_margin_figure_has_an_allowed_speed_and_an_executed_speed_panel(margins):
    assert len(margins.axes) == 2
    top, bottom = margins.axes
    assert top.get_xlabel() == "arc length along the seam [mm]"
    assert top.get_ylabel() == "speed along the seam [mm/s]"
    assert bottom.get_xlabel() == "time [s]" and bottom.get_ylabel() == "TCP speed [mm/s]"
    assert "executed" in bottom.get_title()


def test_allowed_speed_steps_are_the_nlp_speed_times_one_plus_margin(margins, optimal):
    (steps,) = [p for p in margins.axes[0].patches if p.get_label() == "allowed"]
    data = steps.get_data()
    allowed = optimal.nlp.speed_m_s * (1 + optimal.nlp.margin) * 1e3
    np.testing.assert_allclose(data.values, allowed, rtol=1e-12, atol=0)
    np.testing.assert_allclose(data.edges, optimal.nlp.arc * 1e3, rtol=1e-12, atol=0)
    assert margins.axes[0].get_ylim()[0] == 0.0  # a flat line looks flat (notebook 03 zoomed)


def test_allowed_speed_markers_are_coloured_by_the_binding_limit(margins, optimal):
    names = [
        f"{JOINT_NAMES[j]} velocity_{'max' if m else 'min'}"
        for j, m in zip(optimal.nlp.binding, optimal.nlp.binding_max, strict=True)
    ]
    legend = [text.get_text() for text in margins.axes[0].get_legend().get_texts()]
    assert sorted(legend) == sorted({*names, "weld speed"})  # one entry per binding limit
    middle = 0.5 * (optimal.nlp.arc[:-1] + optimal.nlp.arc[1:]) * 1e3
    allowed = optimal.nlp.speed_m_s * (1 + optimal.nlp.margin) * 1e3
    for name in set(names):
        chosen = np.array([n == name for n in names])
        markers = line(margins.axes[0], name)
        np.testing.assert_allclose(markers.get_xdata(), middle[chosen], rtol=1e-12)
        np.testing.assert_allclose(markers.get_ydata(), allowed[chosen], rtol=1e-12)
    assert any(name.startswith(("theta3", "theta4")) for name in legend)


def test_speed_panel_shows_the_executed_servo_tcp_speed(margins, optimal):
    top, bottom = margins.axes
    weld = line(top, "weld speed")
    assert weld.get_linestyle() == "--"
    expected = optimal.servo.peak_speed_m_s * 1e3
    np.testing.assert_allclose(weld.get_ydata(), [expected, expected], rtol=1e-12)
    assert expected == pytest.approx(1.0, rel=1e-6)  # the paper's 1 mm/s
    speed = line(bottom, "TCP speed")
    # independent: contract FK of every servo sample, differenced (the panel draws a subset)
    tcp = contract_points(PAPER_GEOMETRY, optimal.servo.q)["tcp"]
    every = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / np.diff(optimal.servo.t) * 1e3
    drawn = np.searchsorted(optimal.servo.t, speed.get_xdata())
    np.testing.assert_allclose(speed.get_ydata(), every[drawn], rtol=1e-9, atol=1e-12)
    assert speed.get_ydata()[0] < speed.get_ydata()[len(drawn) // 2]  # a ramp from rest


def test_margin_figure_of_a_paper_strategy_is_a_plot_error(solutions):
    with pytest.raises(PlotError, match=r"'optimal' plan.*'hybrid'"):
        margin_figure(solutions[2])
