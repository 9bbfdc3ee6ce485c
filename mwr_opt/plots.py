"""Figures of planned motions: the paper's Figs. 5–7, the optimal plan's margins, saving.

This is the only module that imports matplotlib. It uses the object API
(:class:`matplotlib.figure.Figure`) and never pyplot, so it holds no global
state and works headless.

:func:`strategy_figure` draws one column per solution and four rows, all
against time [s]:

0. ``position``: TCP position X, Y, Z minus the seam start [mm];
1. ``angles``: deviation of the fixed X-Y-Z angles α, β, γ from their start
   values [mrad] (unwrapped, so angles at ±180° do not jump);
2. ``error``: distance of the TCP to the ideal seam point [µm], the error
   threshold dashed, the IK corrections marked;
3. ``components``: the error vector TCP − ideal, x, y, z [µm].

Each row shares its y axis across the columns, so strategies compare at a glance.

:func:`margin_figure` draws an ``optimal`` plan in two panels: the NLP's speed
margin per segment along the seam [%] coloured by the limit that sets it, and
the TCP speed of the retimed knots against time [mm/s] with the weld speed
dashed (the TOPP-RA ramps and the constant-speed weld).
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.figure import Figure

from mwr_opt.coordinates import JOINT_NAMES
from mwr_opt.errors import MwrError
from mwr_opt.solution import PHASES, Solution

__all__ = [
    "ROWS",
    "PlotError",
    "angle_deviation",
    "check_figure_path",
    "margin_figure",
    "save_figure",
    "seam_start",
    "strategy_figure",
]

ROWS = ("position", "angles", "error", "components")
"""Row names of :func:`strategy_figure`, top to bottom."""

MM_PER_M = 1e3
UM_PER_M = 1e6
MRAD_PER_RAD = 1e3

_MIN_ANGLE_SPAN_MRAD = 0.01
"""Smallest half-range of the angle row [mrad]: round-off noise stays flat, not zoomed."""

_LISTED_CORRECTIONS = 4
"""Corrections whose times the error row lists."""

_AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")
_CORRECTION_COLOUR = "tab:purple"
_JOINT_COLOURS = ("tab:brown", "tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
"""Colour of each coordinate (y, θ1..θ5) in :func:`margin_figure`."""


class PlotError(MwrError, ValueError):
    """A figure cannot be drawn or written (no solutions, unknown file type, missing folder)."""


def seam_start(solution: Solution) -> np.ndarray:
    """(3,) ideal TCP position [m] at the first seam sample (the first sample if none)."""
    seam = np.flatnonzero(solution.phase == PHASES.index("seam"))
    return np.array(solution.ideal_position[seam[0] if seam.size else 0], dtype=float)


def angle_deviation(solution: Solution) -> np.ndarray:
    """(N, 3) change of the fixed X-Y-Z angles (α, β, γ) since the first sample [rad].

    The angles are unwrapped along time first, so an angle that sits at ±π
    and flips sign by round-off gives a deviation near 0, not ±2π.
    """
    angles = np.unwrap(np.asarray(solution.tcp_angles, dtype=float), axis=0)
    return angles - angles[0]


def strategy_figure(solutions: Sequence[Solution], threshold: float | None = None) -> Figure:
    """The paper's Figs. 5–7 side by side: one column per solution, the rows of :data:`ROWS`.

    threshold: the error threshold [m] drawn dashed in the error row, or None.
    The axes are ``fig.axes`` in row-major order: row r, column c is
    ``fig.axes[r * len(solutions) + c]``. Lines carry labels (``"X"``, ``"Y"``,
    ``"Z"``, ``"α"``, ``"β"``, ``"γ"``, ``"error"``, ``"threshold"``,
    ``"IK correction"``, ``"x"``, ``"y"``, ``"z"``) so they can be found.

    Raises:
        PlotError: no solutions, or a threshold that is not a positive number.
    """
    if len(solutions) == 0:
        raise PlotError("strategy_figure needs at least one solution, got none")
    if threshold is not None and not (math.isfinite(threshold) and threshold > 0):
        raise PlotError(f"threshold = {threshold!r}: expected a positive error [m] or None")
    columns = len(solutions)
    fig = Figure(figsize=(1.2 + 4.3 * columns, 11.0), layout="constrained")
    grid = fig.subplots(len(ROWS), columns, sharex="col", sharey="row", squeeze=False)
    names = ", ".join(dict.fromkeys(s.problem_name for s in solutions))
    fig.suptitle(f"TCP motion of {names} by strategy", fontsize="large")

    for column, solution in enumerate(solutions):
        axes = grid[:, column]
        axes[0].set_title(solution.strategy, fontsize="large", fontweight="bold")
        _position_row(axes[0], solution)
        _angle_row(axes[1], solution)
        _error_row(axes[2], solution, threshold)
        _component_row(axes[3], solution)
        axes[-1].set_xlabel("time [s]")
        for ax in axes:
            ax.grid(True, linewidth=0.4, alpha=0.5)
            _shade_phases(ax, solution)
            _mark_corrections(ax, solution)

    _limit_angle_row(grid[1, 0], solutions)
    _limit_error_row(grid[2, 0], solutions, threshold)
    for ax, ylabel in zip(
        grid[:, 0],
        (
            "TCP position − seam start [mm]",
            "angle − start angle [mrad]",
            "position error |TCP − ideal| [µm]",
            "error TCP − ideal [µm]",
        ),
        strict=True,
    ):
        ax.set_ylabel(ylabel)
    for row in grid:
        _row_legend(row)
    return fig


def margin_figure(solution: Solution) -> Figure:
    """Speed margins along the seam and the TCP speed of an ``optimal`` plan; two axes.

    ``fig.axes[0]``: the NLP's speed margin per segment [%] (``step_margin`` ×
    100) against arc length along the seam [mm], a step line labelled
    ``"margin"`` (a :class:`~matplotlib.patches.StepPatch` over ``step_arc``)
    with a marker at each segment's middle in the colour of its binding limit
    (lines labelled like ``"theta3 max"``: velocity_max of θ3), and a note
    with the minimum margin and where it is. ``fig.axes[1]``: the TCP speed
    |Δ tcp_position| / Δt between the knots [mm/s] against the middle of each
    interval [s] (label ``"TCP speed"``), the weld speed dashed (label
    ``"weld speed"``).

    Raises:
        PlotError: the solution has no step margins (not a complete ``optimal`` plan).
    """
    margin = np.asarray(solution.step_margin, dtype=float)
    if margin.size == 0:
        raise PlotError(
            f"margin_figure needs a complete 'optimal' plan with step margins; "
            f"{solution.problem_name!r} was planned with {solution.strategy!r} "
            f"(status {solution.status.value})"
        )
    pipeline = solution.metadata.get("pipeline", {})
    fig = Figure(figsize=(10.0, 7.5), layout="constrained")
    top, bottom = fig.subplots(2, 1)
    objective = pipeline.get("objective")
    title = f"Optimal plan of {solution.problem_name}"
    fig.suptitle(title + (f" (objective {objective})" if objective else ""), fontsize="large")
    _margin_panel(top, solution, pipeline)
    _speed_panel(bottom, solution, pipeline)
    for ax in (top, bottom):
        ax.grid(True, linewidth=0.4, alpha=0.5)
    return fig


def check_figure_path(path: str | Path) -> Path:
    """``path`` as a Path if a figure can be written there; check before a long computation.

    Raises:
        PlotError: the suffix is not a format matplotlib writes, or the folder
            does not exist.
    """
    path = Path(path)
    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in formats:
        choices = ", ".join(f".{name}" for name in sorted(formats))
        raise PlotError(f"{path}: unknown figure file type {path.suffix!r}; use one of {choices}")
    if not path.parent.is_dir():
        raise PlotError(f"{path}: folder {str(path.parent)!r} does not exist")
    return path


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` atomically, in the format of its suffix; return the path.

    The figure goes to a temporary file in the same folder first and replaces
    ``path`` only when complete, so a reader never sees half a file.

    Raises:
        PlotError: the suffix is not a format matplotlib writes, the folder does
            not exist, or the file cannot be written.
    """
    path = check_figure_path(path)
    folder = path.parent
    try:
        descriptor, temporary = tempfile.mkstemp(
            dir=folder, prefix=f".{path.name}.", suffix=path.suffix
        )
    except OSError as error:
        raise PlotError(f"{path}: cannot write the figure ({error})") from error
    try:
        with os.fdopen(descriptor, "wb") as handle:
            fig.savefig(handle, format=path.suffix.lower().lstrip("."), dpi=150)
        os.replace(temporary, path)
    except OSError as error:
        Path(temporary).unlink(missing_ok=True)
        raise PlotError(f"{path}: cannot write the figure ({error})") from error
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


# --------------------------------------------------------------------------- rows


def _position_row(ax: Axes, solution: Solution) -> None:
    relative = (np.asarray(solution.tcp_position) - seam_start(solution)) * MM_PER_M
    _three_lines(ax, solution.t, relative, "XYZ")


def _angle_row(ax: Axes, solution: Solution) -> None:
    deviation = angle_deviation(solution) * MRAD_PER_RAD
    _three_lines(ax, solution.t, deviation, "αβγ")
    largest = float(np.abs(deviation).max(initial=0.0)) / MRAD_PER_RAD
    _note(ax, f"max |Δ| = {largest:.2g} rad")


def _error_row(ax: Axes, solution: Solution, threshold: float | None) -> None:
    error = np.asarray(solution.position_error) * UM_PER_M
    ax.plot(
        solution.t,
        error,
        color="black",
        label="error",
        linewidth=1.5,
        marker="o" if len(solution.t) < 20 else None,
        markersize=4,
    )
    if threshold is not None:
        ax.axhline(
            threshold * UM_PER_M,
            color="tab:orange",
            linestyle="--",
            linewidth=1.3,
            label="threshold",
        )
    samples = np.asarray(solution.correction_sample, dtype=int)
    if samples.size:
        ax.plot(
            solution.t[samples],
            np.asarray(solution.correction_error_before) * UM_PER_M,
            linestyle="none",
            marker="v",
            markersize=8,
            color=_CORRECTION_COLOUR,
            label="IK correction",
            zorder=5,
        )
    stats = solution.stats
    text = (
        f"max {stats.max_position_error_m * UM_PER_M:.3g} µm, "
        f"RMS {stats.rms_position_error_m * UM_PER_M:.3g} µm\n"
        f"IK calls {stats.ik_calls}, corrections {samples.size}"
    )
    if samples.size:
        times = ", ".join(f"{time:.3g}" for time in solution.t[samples[:_LISTED_CORRECTIONS]])
        more = ", …" if samples.size > _LISTED_CORRECTIONS else ""
        text += f" (t = {times}{more} s)\nmax jump {stats.max_correction_jump_m * UM_PER_M:.3g} µm"
    if not solution.complete:
        text += f"\nstopped: {solution.status.value} at t = {solution.t[-1]:.4g} s"
    _note(ax, text, top=True)


def _component_row(ax: Axes, solution: Solution) -> None:
    components = (
        np.asarray(solution.tcp_position) - np.asarray(solution.ideal_position)
    ) * UM_PER_M
    ax.axhline(0.0, color="gray", linewidth=0.6)
    _three_lines(ax, solution.t, components, "xyz")


def _margin_panel(ax: Axes, solution: Solution, pipeline: dict[str, Any]) -> None:
    """Speed margin per NLP segment [%] along the seam [mm], coloured by the binding limit."""
    margin = np.asarray(solution.step_margin, dtype=float) * 100.0
    edges = np.asarray(solution.step_arc, dtype=float) * MM_PER_M
    middle = 0.5 * (edges[:-1] + edges[1:])
    joints = np.asarray(solution.step_binding, dtype=int)
    upper = np.asarray(solution.step_binding_max, dtype=bool)
    ax.stairs(margin, edges, color="0.55", linewidth=1.2, label="margin", zorder=2)
    markersize = 5 if len(margin) <= 200 else 3
    for joint, is_max in sorted(set(zip(joints.tolist(), upper.tolist(), strict=True))):
        chosen = (joints == joint) & (upper == is_max)
        ax.plot(
            middle[chosen],
            margin[chosen],
            linestyle="none",
            marker="^" if is_max else "v",
            markersize=markersize,
            color=_JOINT_COLOURS[joint],
            label=f"{JOINT_NAMES[joint]} {'max' if is_max else 'min'}",
            zorder=3,
        )
    k = int(np.argmin(margin))
    ax.plot(
        [middle[k]],
        [margin[k]],
        linestyle="none",
        marker="o",
        markersize=12,
        markerfacecolor="none",
        markeredgecolor="black",
        markeredgewidth=1.3,
        label="_minimum",
        zorder=4,
    )
    side = "max" if upper[k] else "min"
    text = (
        f"min margin {_percent(margin[k])} % at s = {middle[k]:.4g} mm "
        f"({JOINT_NAMES[joints[k]]} velocity_{side})"
    )
    weld = pipeline.get("weld_speed_m_s")
    nlp = pipeline.get("nlp_speed_m_s", weld)  # the speed the margins are relative to
    if isinstance(weld, float) and isinstance(nlp, float):
        allowed = nlp * (1.0 + margin[k] / 100.0) * MM_PER_M
        text += (
            f"\nweld speed {weld * MM_PER_M:.4g} mm/s; the limits allow {allowed:.4g} mm/s there"
        )
    _note(ax, text, top=True)
    low, high = float(margin.min()), float(margin.max())
    span = max(high - low, 1e-3 * max(abs(high), 1.0))
    bottom, top = low - 0.08 * span, high + 0.5 * span  # room for the note above the line
    if bottom <= 0.0 <= top:
        ax.axhline(0.0, color="tab:red", linestyle=":", linewidth=1.2, label="_at the limit")
    ax.set_ylim(bottom, top)
    ax.set_xlim(edges[0], edges[-1])
    ax.set_xlabel("arc length along the seam [mm]")
    ax.set_ylabel("speed margin [%]")
    ax.set_title(
        "NLP speed margin per segment: how much faster the limits allow", fontsize="medium"
    )
    handles, labels = ax.get_legend_handles_labels()
    markers = [(h, label) for h, label in zip(handles, labels, strict=True) if label != "margin"]
    ax.legend(
        [h for h, _ in markers],
        [label for _, label in markers],
        title="binding limit",
        loc="upper right",
        fontsize="small",
        title_fontsize="small",
    )


def _percent(value: float) -> str:
    """A margin [%] for a note: thousands separated when large, 4 digits otherwise."""
    return f"{value:,.0f}" if abs(value) >= 1000 else f"{value:.4g}"


def _speed_panel(ax: Axes, solution: Solution, pipeline: dict[str, Any]) -> None:
    """The knots' TCP speed [mm/s] against time [s], the weld speed dashed."""
    t = np.asarray(solution.t, dtype=float)
    tcp = np.asarray(solution.tcp_position, dtype=float)
    speed = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / np.diff(t) * MM_PER_M
    ax.plot(0.5 * (t[:-1] + t[1:]), speed, color="black", linewidth=1.4, label="TCP speed")
    top = float(speed.max(initial=0.0))
    text = f"peak {top:.4g} mm/s"
    weld = pipeline.get("weld_speed_m_s")
    if isinstance(weld, float):
        ax.axhline(
            weld * MM_PER_M, color="tab:orange", linestyle="--", linewidth=1.4, label="weld speed"
        )
        top = max(top, weld * MM_PER_M)
        text = f"weld speed {weld * MM_PER_M:.4g} mm/s, TCP {text}"
    durations = ", ".join(
        f"{name} {pipeline[key]:.4g} s"
        for name, key in (
            ("NLP", "nlp_duration_s"),
            ("retimed", "retimed_duration_s"),
            ("servo", "servo_duration_s"),
        )
        if isinstance(pipeline.get(key), float)
    )
    if durations:
        text += f"\nduration: {durations}"
    _note(ax, text, top=True)
    ax.set_xlim(t[0], t[-1])
    ax.set_ylim(0.0, top * 1.45 if top > 0 else 1.0)  # room for the legend above the line
    ax.set_xlabel("time [s]")
    ax.set_ylabel("TCP speed [mm/s]")
    ax.set_title(
        "TCP speed between the retimed knots: TOPP-RA ramps and the constant-speed weld",
        fontsize="medium",
    )
    ax.legend(loc="upper right", fontsize="small")


def _three_lines(ax: Axes, t: np.ndarray, values: np.ndarray, names: str) -> None:
    """Three components: thin solid over dashed over wide solid, so overlapping lines all show.

    The third (Z, z, γ) is the wide one: the screw strategy's drift is mostly in Z.
    """
    styles = ((1.2, "-", 2.3), (1.8, "--", 2.2), (2.8, "-", 2.1))  # width, style, zorder
    few = len(t) < 20
    for index, (name, colour, (width, linestyle, zorder)) in enumerate(
        zip(names, _AXIS_COLOURS, styles, strict=True)
    ):
        ax.plot(
            t,
            values[:, index],
            color=colour,
            label=name,
            linewidth=width,
            linestyle=linestyle,
            zorder=zorder,
            marker="o" if few else None,
            markersize=4,
        )


def _row_legend(row: Sequence[Axes]) -> None:
    """One legend right of the row, with every label of its columns (e.g. an IK correction)."""
    entries: dict[str, Artist] = {}
    for ax in row:
        handles, labels = ax.get_legend_handles_labels()
        for handle, label in zip(handles, labels, strict=True):
            entries.setdefault(label, handle)
    row[-1].legend(
        list(entries.values()),
        list(entries),
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        fontsize="small",
        borderaxespad=0,
    )


def _mark_corrections(ax: Axes, solution: Solution) -> None:
    """A dotted vertical line at each IK correction."""
    for sample in np.asarray(solution.correction_sample, dtype=int):
        ax.axvline(
            solution.t[sample], color=_CORRECTION_COLOUR, linestyle=":", linewidth=1.2, zorder=1
        )


def _note(ax: Axes, text: str, top: bool = False) -> None:
    ax.text(
        0.02,
        0.96 if top else 0.04,
        text,
        transform=ax.transAxes,
        ha="left",
        va="top" if top else "bottom",
        fontsize="small",
        color="0.25",
        bbox={"boxstyle": "round,pad=0.3", "facecolor": "white", "edgecolor": "0.8", "alpha": 0.9},
    )


def _limit_angle_row(ax: Axes, solutions: Sequence[Solution]) -> None:
    """Keep round-off (≈1e-15 rad) flat: the angle row spans at least ±0.01 mrad."""
    largest = max(float(np.abs(angle_deviation(s)).max(initial=0.0)) for s in solutions)
    span = max(largest * MRAD_PER_RAD * 1.15, _MIN_ANGLE_SPAN_MRAD)
    ax.set_ylim(-span, span)


def _limit_error_row(ax: Axes, solutions: Sequence[Solution], threshold: float | None) -> None:
    """From 0 to above the largest error and the threshold, with room for the note."""
    largest = max(
        max(float(np.max(s.position_error)), float(np.max(s.correction_error_before, initial=0)))
        for s in solutions
    )
    top = max(largest, threshold or 0.0) * UM_PER_M
    ax.set_ylim(0.0, top * 1.35 if top > 0 else 1.0)


def _shade_phases(ax: Axes, solution: Solution) -> None:
    """Grey background over the approach and retract samples, if any."""
    seam = PHASES.index("seam")
    outside = np.asarray(solution.phase) != seam
    if not outside.any() or len(solution.t) < 2:
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[False], outside, [False]]).astype(int)))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(solution.t[start], solution.t[stop - 1], color="0.92", zorder=0)
