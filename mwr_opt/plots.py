"""Figures of planned motions: the paper's Figs. 5–7, the optimal plan's margins, saving.

This is the only module that imports matplotlib. It uses the object API
(:class:`matplotlib.figure.Figure`) and never pyplot, so it holds no global
state and works headless.

:func:`strategy_figure` draws one column per solution and four rows, all
against time [s]:

0. ``position``: TCP position X, Y, Z minus the seam start [mm];
1. ``angles``: deviation of the fixed X-Y-Z angles α, β, γ from their start
   values [°] (unwrapped, so angles at ±180° do not jump);
2. ``error``: distance of the TCP to the ideal seam point [µm], the error
   threshold dashed, the IK corrections marked;
3. ``components``: the error vector TCP − ideal, x, y, z [µm].

Each row shares its y axis across the columns, so strategies compare at a glance.

:func:`margin_figure` draws an ``optimal`` plan in two panels: the fastest
speed the limits allow per NLP segment along the seam [mm/s], coloured by the
limit that sets it, with the executed weld speed dashed; and the executed TCP
speed of the servo trajectory against time [mm/s] (the jerk-limited ramps and
the constant-speed weld). Quantities read as :mod:`mwr_opt.text` writes them.

:func:`seam_figure` draws a seam as the planner sees it: in 3D with the torch
direction d(s) every few centimetres (the executed torch axis too, given a
plan), each piece of the seam in its own colour; and the fastest speed Eq. 4
allows at every place along the seam against the weld speed, its margin.

:func:`sweep_figure` draws a sweep (:func:`mwr_opt.sweeps.sweep`): the fastest
weld speed against one swept parameter, or as a heatmap over two with the
binding limit of every cell beside it; infeasible and failed points marked.
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.figure import Figure

from mwr_opt import text
from mwr_opt.coordinates import JOINT_NAMES
from mwr_opt.errors import MwrError, interrupts_kept
from mwr_opt.feasibility import SpeedProfile, first_minimum
from mwr_opt.files import atomic_write
from mwr_opt.path import SeamPath
from mwr_opt.problem import Geometry, Problem
from mwr_opt.robot import contract_points
from mwr_opt.solution import ARC_ON, PHASES, WELD, NLPSummary, Solution, WeldSummary

__all__ = [
    "ROWS",
    "PlotError",
    "angle_deviation",
    "check_figure_path",
    "job_figure",
    "margin_figure",
    "save_figure",
    "seam_figure",
    "seam_start",
    "strategy_figure",
    "sweep_figure",
]

ROWS = ("position", "angles", "error", "components")
"""Row names of :func:`strategy_figure`, top to bottom."""

MM_PER_M = 1e3
UM_PER_M = 1e6

_MIN_ANGLE_SPAN_DEG = math.degrees(1e-5)
"""Smallest half-range of the angle row [°] (10 µrad): round-off noise stays flat, not zoomed."""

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
    seam = np.flatnonzero(solution.phase == WELD)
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
            "angle − start angle [°]",
            "position error |TCP − ideal| [µm]",
            "error TCP − ideal [µm]",
        ),
        strict=True,
    ):
        ax.set_ylabel(ylabel)
    for row in grid:
        _row_legend(row)
    return fig


def margin_figure(solution: Solution, geometry: Geometry | None = None) -> Figure:
    """What the limits allow along the seam, and the executed TCP speed of an ``optimal`` plan.

    ``fig.axes[0]``: the fastest speed the limits allow in each NLP segment
    [mm/s], ``nlp.speed_m_s × (1 + nlp.margin)``, against arc length along the
    seam [mm], a step line labelled ``"allowed"`` (a
    :class:`~matplotlib.patches.StepPatch` over ``nlp.arc``) with a marker at
    each segment's middle in the colour of its binding limit (lines labelled
    like ``"theta3 velocity_max"``), the executed weld speed dashed (``"weld
    speed"``: the servo trajectory's peak speed along the seam) and a note
    saying where the limits allow the least. ``fig.axes[1]``: the TCP speed
    [mm/s] of the servo samples against time [s] (with ``geometry``: contract
    FK of the servo q; without, or for a file without servo samples: between
    the retimed knots, titled so), label ``"TCP speed"``.

    Raises:
        PlotError: not a complete ``optimal`` plan (no NLP or servo part).
    """
    nlp, weld = solution.nlp, solution.weld
    if nlp is None or weld is None or solution.servo is None:
        raise PlotError(
            f"margin_figure needs a complete 'optimal' plan with NLP margins; "
            f"{solution.problem_name!r} was planned with {solution.strategy!r} "
            f"(status {solution.status.value})"
        )
    fig = Figure(figsize=(10.0, 7.5), layout="constrained")
    top, bottom = fig.subplots(2, 1)
    title = f"Optimal plan of {solution.problem_name}"
    fig.suptitle(f"{title} (objective {weld.objective})", fontsize="large")
    executed = solution.servo.peak_speed_m_s
    _margin_panel(top, nlp, weld, weld.speed_m_s if executed is None else executed)
    _speed_panel(bottom, solution, geometry, nlp)
    for ax in (top, bottom):
        ax.grid(True, linewidth=0.4, alpha=0.5)
    return fig


def seam_figure(
    path: SeamPath,
    profile: SpeedProfile | None = None,
    speed: float | None = None,
    *,
    solution: Solution | None = None,
    geometry: Geometry | None = None,
    title: str = "",
) -> Figure:
    """A seam in 3D with its torch directions, and the speed margin along it.

    ``fig.axes[0]`` (3D, [mm]): the seam, one line per piece (labelled with the
    piece's name, e.g. ``"blend 1 of the polyline"``), the start marked, and the
    torch direction d(s) every few centimetres as segments from the tip back toward
    the wrist (label ``"torch d(s)"``); with ``solution`` and ``geometry``, the
    executed torch axes of its samples (contract FK) at the same places (``"torch
    planned"``). ``fig.axes[1]``, given the Eq. 4 ``profile`` along the seam and the
    weld ``speed`` [m/s]: the fastest speed the limits allow at every place [mm/s]
    (``"Eq. 4 allows"``, the θ1-fixed reference path at the torch's nominal angles),
    the weld speed dashed (``"weld speed"``), the pieces shaded and the place of the
    least margin noted; with an ``optimal`` solution also what its NLP's path allows
    per segment (``"the NLP's path allows (per segment)"``: where it uses the θ1
    redundancy or the angle tolerances, more).
    """
    fig = Figure(figsize=(12.0, 5.5), layout="constrained")
    space = fig.add_subplot(1, 2, 1, projection="3d")
    along = fig.add_subplot(1, 2, 2)
    fig.suptitle(title or "The seam and its torch", fontsize="large")
    _seam_space(space, path, solution, geometry)
    _seam_margin(along, path, profile, speed)
    if solution is not None and solution.nlp is not None:
        nlp = solution.nlp
        allowed = nlp.speed_m_s * (1.0 + nlp.margin) * MM_PER_M
        along.stairs(
            allowed,
            nlp.arc * MM_PER_M,
            color="tab:orange",
            baseline=None,
            label="the NLP's path allows (per segment)",
        )
        top = max(float(np.max(allowed)), along.get_ylim()[1])
        along.set_ylim(0.0, 1.05 * top)
        along.legend(loc="lower right", fontsize="small")
    return fig


def _pieces(path: SeamPath) -> list[tuple[str, float, float]]:
    """(name, start, end) [m] of the seam's pieces (one for a line of the paper's form)."""
    return [(piece.name, piece.start, piece.end) for piece in path.pieces()]


def _seam_space(
    ax: Any, path: SeamPath, solution: Solution | None, geometry: Geometry | None
) -> None:
    """The 3D panel: the pieces, the start, the torch directions (and the planned ones)."""
    for k, (name, start, end) in enumerate(_pieces(path)):
        s = np.linspace(start, end, max(2, int(200 * (end - start) / path.length) + 2))
        points = path.position(s) * MM_PER_M
        ax.plot(*points.T, color=f"C{k % 10}", linewidth=2.0, label=name)
    first = path.position(0.0) * MM_PER_M
    ax.scatter(*first, color="black", s=30, label="start")
    spacing = max(path.length / 24, 1e-3)
    s = np.linspace(0.0, path.length, round(path.length / spacing) + 1)
    tips = path.position(s) * MM_PER_M
    reach = 0.12 * max(np.ptp(tips, axis=0).max(), 1.0)  # [mm], the drawn length
    _torch_segments(ax, tips, path.direction(s), reach, "tab:gray", "torch d(s)")
    extra: list[np.ndarray] = []
    if solution is not None and geometry is not None and len(solution.t) > 1:
        base = contract_points(geometry, solution.q[0])
        foot, shoulder = base["base"] * MM_PER_M, base["p2"] * MM_PER_M
        extra.append(np.vstack([foot, shoulder]))
        ax.plot(
            *np.vstack([foot, shoulder]).T,
            color="black",
            linestyle=":",
            label="J1 axis at the start",
        )
        ideal = np.asarray(solution.ideal_position) * MM_PER_M
        nearest = [int(np.argmin(np.linalg.norm(ideal - tip, axis=1))) for tip in tips]
        planned = contract_points(geometry, solution.q[nearest])
        _torch_segments(
            ax, planned["tcp"] * MM_PER_M, planned["t"], reach * 0.8, "tab:red", "torch planned"
        )
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    _equal_3d(ax, np.vstack([tips, *extra]), reach)
    ax.legend(loc="upper left", fontsize="small")


def _torch_segments(
    ax: Any, tips: np.ndarray, directions: np.ndarray, reach: float, colour: str, label: str
) -> None:
    """Segments from each tip back along −d toward the wrist, ``reach`` [mm] long."""
    tails = tips - reach * directions
    for k, (tip, tail) in enumerate(zip(tips, tails, strict=True)):
        ax.plot(
            *np.vstack([tail, tip]).T, color=colour, linewidth=1.0, label=label if k == 0 else None
        )


def _equal_3d(ax: Any, points: np.ndarray, reach: float) -> None:
    """Equal scales on the three axes around ``points`` (and the torch segments' reach)."""
    low, high = points.min(axis=0) - reach, points.max(axis=0) + reach
    centre, half = (low + high) / 2, (high - low).max() / 2
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)


def _seam_margin(
    ax: Axes, path: SeamPath, profile: SpeedProfile | None, speed: float | None
) -> None:
    """The margin panel: Eq. 4's fastest speed along s against the weld speed."""
    ax.set_xlabel("arc length s along the seam [mm]")
    ax.set_ylabel("speed along the seam [mm/s]")
    for k, (_, start, end) in enumerate(_pieces(path)):
        ax.axvspan(start * MM_PER_M, end * MM_PER_M, color=f"C{k % 10}", alpha=0.08, linewidth=0)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    if profile is None or speed is None:
        _note(ax, "Eq. 4 along the seam not evaluated (the seam leaves the workspace)", top=True)
        return
    allowed = np.clip(profile.upper, 0.0, None)
    finite = np.isfinite(allowed)
    ax.plot(
        profile.arc[finite] * MM_PER_M,
        allowed[finite] * MM_PER_M,
        color="tab:blue",
        label="Eq. 4 allows",
    )
    ax.axhline(speed * MM_PER_M, color="black", linestyle="--", linewidth=1.0, label="weld speed")
    ax.set_ylim(bottom=0.0)
    if finite.any():
        k = first_minimum(np.where(finite, allowed, np.inf))
        limit = text.limit_name(int(profile.joint_upper[k]), str(profile.side_upper[k]))
        _note(
            ax,
            f"least margin {text.times(allowed[k] / speed)} at {path.where(float(profile.arc[k]))} "
            f"({limit})",
            top=True,
        )
    ax.legend(loc="lower right", fontsize="small")


MISSING_GLYPH = r"Glyph \d+ .* missing from font"
"""matplotlib's warning for a character its font cannot draw (drawn as a box)."""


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
    ``path`` only when complete (:func:`mwr_opt.files.atomic_write`: a reader
    never sees half a file, and the file gets the mode the umask gives).

    Raises:
        PlotError: the suffix is not a format matplotlib writes, the folder does
            not exist, or the file cannot be written.
    """
    path = check_figure_path(path)
    kind = path.suffix.lower().lstrip(".")
    try:
        with warnings.catch_warnings(), interrupts_kept():
            # a name the font cannot draw (an emoji, a control character) is drawn as boxes
            warnings.filterwarnings("ignore", MISSING_GLYPH, UserWarning)
            atomic_write(path, lambda handle: fig.savefig(handle, format=kind, dpi=150))
    except OSError as error:
        raise PlotError(f"{path}: cannot write the figure ({error})") from error
    return path


# --------------------------------------------------------------------------- rows


def _position_row(ax: Axes, solution: Solution) -> None:
    relative = (np.asarray(solution.tcp_position) - seam_start(solution)) * MM_PER_M
    _three_lines(ax, solution.t, relative, "XYZ")


def _angle_row(ax: Axes, solution: Solution) -> None:
    deviation = np.degrees(angle_deviation(solution))
    _three_lines(ax, solution.t, deviation, "αβγ")
    largest = float(np.abs(angle_deviation(solution)).max(initial=0.0))
    _note(ax, f"max |Δ| = {text.angle(largest)}")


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
    samples = np.asarray(solution.ik_corrections.sample, dtype=int)
    if samples.size:
        ax.plot(
            solution.t[samples],
            np.asarray(solution.ik_corrections.error_before) * UM_PER_M,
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


def _margin_panel(ax: Axes, nlp: NLPSummary, weld: WeldSummary, executed: float) -> None:
    """The fastest speed the limits allow per NLP segment [mm/s] along the seam [mm].

    A step line over the segments, a marker in the colour of each segment's
    binding limit, the weld speed the robot executes dashed; the axis starts at 0,
    so a flat line looks flat (round-off is never zoomed into).
    """
    allowed = nlp.speed_m_s * (1.0 + np.asarray(nlp.margin, dtype=float)) * MM_PER_M
    edges = np.asarray(nlp.arc, dtype=float) * MM_PER_M
    middle = 0.5 * (edges[:-1] + edges[1:])
    joints = np.asarray(nlp.binding, dtype=int)
    upper = np.asarray(nlp.binding_max, dtype=bool)
    ax.stairs(allowed, edges, color="0.55", linewidth=1.2, label="allowed", zorder=2)
    markersize = 5 if len(allowed) <= 200 else 3
    for joint, is_max in sorted(set(zip(joints.tolist(), upper.tolist(), strict=True))):
        chosen = (joints == joint) & (upper == is_max)
        ax.plot(
            middle[chosen],
            allowed[chosen],
            linestyle="none",
            marker="^" if is_max else "v",
            markersize=markersize,
            color=_JOINT_COLOURS[joint],
            label=text.limit_name(joint, "max" if is_max else "min"),
            zorder=3,
        )
    k = nlp.binding_segment
    ax.plot(
        [middle[k]],
        [allowed[k]],
        linestyle="none",
        marker="o",
        markersize=12,
        markerfacecolor="none",
        markeredgecolor="black",
        markeredgewidth=1.3,
        label="_minimum",
        zorder=4,
    )
    weld_speed = executed * MM_PER_M
    ax.axhline(weld_speed, color="tab:orange", linestyle="--", linewidth=1.4, label="weld speed")
    side = "max" if upper[k] else "min"
    note = (
        f"the limits allow {text.speed(allowed[k] / MM_PER_M)} at s = "
        f"{text.length(middle[k] / MM_PER_M)} ({text.limit_name(int(joints[k]), side)}): "
        f"{text.times(allowed[k] / max(weld_speed, 1e-300))} the weld speed "
        f"{text.speed(executed)}"
    )
    _note(ax, note, top=True)
    top = float(max(allowed.max(), weld_speed))
    ax.set_ylim(0.0, top * 1.45 if top > 0 else 1.0)  # room for the note above the line
    ax.set_xlim(edges[0], edges[-1])
    ax.set_xlabel("arc length along the seam [mm]")
    ax.set_ylabel("speed along the seam [mm/s]")
    ax.set_title(
        "Fastest speed the limits allow, per NLP segment, and the weld speed executed",
        fontsize="medium",
    )
    handles, labels = ax.get_legend_handles_labels()
    markers = [(h, label) for h, label in zip(handles, labels, strict=True) if label != "allowed"]
    ax.legend(
        [h for h, _ in markers],
        [label for _, label in markers],
        title="binding limit",
        loc="upper right",
        fontsize="small",
        title_fontsize="small",
    )


_MOST_SPEED_POINTS = 5000
"""Servo samples the speed panel draws at most (evenly spread)."""


def _speed_panel(ax: Axes, solution: Solution, geometry: Geometry | None, nlp: NLPSummary) -> None:
    """The executed TCP speed [mm/s] against time [s]: the servo trajectory's.

    With ``geometry`` the speed is |Δ TCP| / Δt between consecutive servo samples
    (contract FK; at most ``_MOST_SPEED_POINTS`` pairs); without it, or when the
    file kept only the servo summary, between the retimed knots (labelled so).
    """
    servo = solution.servo
    if geometry is not None and servo is not None and not servo.omitted and len(servo.t) > 1:
        pairs = np.unique(np.linspace(0, len(servo.t) - 2, _MOST_SPEED_POINTS).astype(np.int64))
        tcp = contract_points(geometry, servo.q[np.concatenate([pairs, pairs + 1])])["tcp"]
        step = tcp[len(pairs) :] - tcp[: len(pairs)]
        t = servo.t[pairs]
        speed = np.linalg.norm(step, axis=1) / (servo.t[pairs + 1] - t) * MM_PER_M
        what = "servo samples, as executed"
    else:
        t_knots = np.asarray(solution.t, dtype=float)
        tcp = np.asarray(solution.tcp_position, dtype=float)
        speed = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / np.diff(t_knots) * MM_PER_M
        t = 0.5 * (t_knots[:-1] + t_knots[1:])
        what = "retimed knots, TOPP-RA's timing (intermediate)"
    ax.plot(t, speed, color="black", linewidth=1.4, label="TCP speed")
    top = float(speed.max(initial=0.0))
    note = f"peak {text.speed(top / MM_PER_M)}"
    durations = [
        ("executed", servo.duration_s if servo is not None else None),
        ("NLP", nlp.duration_s),
        ("TOPP-RA", solution.retimed.duration_s if solution.retimed else None),
    ]
    note += "\nduration: " + ", ".join(
        f"{name} {text.duration(value)}" for name, value in durations if value is not None
    )
    _note(ax, note, top=True)
    ax.set_xlim(t[0] if len(t) else 0.0, t[-1] if len(t) else 1.0)
    ax.set_ylim(0.0, top * 1.45 if top > 0 else 1.0)  # room for the legend above the line
    ax.set_xlabel("time [s]")
    ax.set_ylabel("TCP speed [mm/s]")
    ax.set_title(f"TCP speed of the {what}", fontsize="medium")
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
    for sample in np.asarray(solution.ik_corrections.sample, dtype=int):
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
    """Keep round-off (≈1e-15 rad) flat: the angle row spans at least ±0.0006° (10 µrad)."""
    largest = max(float(np.abs(angle_deviation(s)).max(initial=0.0)) for s in solutions)
    span = max(math.degrees(largest) * 1.15, _MIN_ANGLE_SPAN_DEG)
    ax.set_ylim(-span, span)


def _limit_error_row(ax: Axes, solutions: Sequence[Solution], threshold: float | None) -> None:
    """From 0 to above the largest error and the threshold, with room for the note."""
    largest = max(
        max(
            float(np.max(s.position_error)), float(np.max(s.ik_corrections.error_before, initial=0))
        )
        for s in solutions
    )
    top = max(largest, threshold or 0.0) * UM_PER_M
    ax.set_ylim(0.0, top * 1.35 if top > 0 else 1.0)


def _shade_phases(ax: Axes, solution: Solution) -> None:
    """Grey background over the approach and retract samples, if any."""
    seam = WELD
    outside = np.asarray(solution.phase) != seam
    if not outside.any() or len(solution.t) < 2:
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[False], outside, [False]]).astype(int)))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(solution.t[start], solution.t[stop - 1], color="0.92", zorder=0)


# --------------------------------------------------------------------------- weld jobs

PHASE_COLOURS = {
    "approach": "tab:blue",
    "run-in": "tab:cyan",
    "dwell": "tab:red",
    "weld": "tab:orange",
    "run-out": "tab:olive",
    "retract": "tab:purple",
    "transit": "0.6",
}
"""Colour of each phase (:data:`mwr_opt.solution.PHASES`) in :func:`job_figure`."""

_MOST_PLOTTED = 20_000
"""Most servo samples a line of :func:`job_figure` draws (evenly picked, ends kept)."""


def job_figure(solution: Solution, problem: Problem, title: str = "") -> Figure:
    """A weld job over time, phase by phase, from its servo samples.

    ``fig.axes[0]``: the phases as coloured bands (one label per phase, as in
    :data:`PHASE_COLOURS`), each weld marked with its seam's number, and the arc-on time
    as a bar beneath; ``fig.axes[1]``: the vehicle position y [m] and, with
    ``geometry``, the TCP speed [mm/s] (contract FK of the samples, differenced);
    ``fig.axes[2]``: the largest share of a velocity limit (``problem``'s) any coordinate
    uses [%] (100 %: at a limit), so the phase that binds stands out.

    Raises:
        PlotError: the solution has no servo samples with phases (plan a job with the
            ``optimal`` strategy).
    """
    servo = solution.servo
    if servo is None or servo.phase is None or len(servo.t) < 2:
        raise PlotError(
            "job_figure needs a solution with servo samples by phase: plan the job with the "
            "'optimal' strategy (and keep its servo samples)"
        )
    fig = Figure(figsize=(12.0, 7.5), layout="constrained")
    timeline, motion, use = fig.subplots(3, 1, sharex=True, height_ratios=(1.2, 2.0, 2.0))
    fig.suptitle(title or "The weld job, phase by phase", fontsize="large")
    t, phase = servo.t, np.asarray(servo.phase)
    _phase_bands(timeline, t, phase, servo.seam)
    picked = _picked(len(t))
    motion.plot(t[picked], servo.q[picked, 0], color="tab:brown", label="vehicle y [m]")
    motion.set_ylabel("vehicle y [m]")
    tcp = contract_points(problem.geometry, servo.q)["tcp"]
    speed = np.linalg.norm(np.gradient(tcp, t, axis=0), axis=1) * MM_PER_M
    right = motion.twinx()
    right.plot(t[picked], speed[picked], color="tab:green", linewidth=0.8, label="TCP speed")
    right.set_ylabel("TCP speed [mm/s]")
    right.set_ylim(bottom=0.0)
    handles = motion.get_legend_handles_labels()[0] + right.get_legend_handles_labels()[0]
    motion.legend(handles=handles, loc="upper left", fontsize="small")
    limits = problem.limits
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(
            servo.qd >= 0, servo.qd / limits.velocity_max, servo.qd / limits.velocity_min
        )
    share = np.nan_to_num(share, nan=0.0, posinf=0.0, neginf=0.0)
    binding = np.argmax(share, axis=1)
    most = share[np.arange(len(t)), binding] * 100.0
    use.plot(t[picked], most[picked], color="0.3", linewidth=0.8)
    for joint, name in enumerate(JOINT_NAMES):
        at = picked[binding[picked] == joint]
        if at.size:
            use.scatter(t[at], most[at], s=2, color=_JOINT_COLOURS[joint], label=name)
    use.axhline(100.0, color="tab:red", linestyle="--", linewidth=1.0)
    use.set_ylabel("velocity limit used [%]")
    use.set_ylim(0.0, 110.0)
    use.set_xlabel("time [s]")
    use.legend(loc="upper right", fontsize="small", markerscale=4, ncols=6)
    for ax in (motion, use):
        _phase_background(ax, t, phase)
    return fig


def _picked(count: int) -> np.ndarray:
    """Indices of at most :data:`_MOST_PLOTTED` of ``count`` samples, evenly, both ends kept."""
    if count <= _MOST_PLOTTED:
        return np.arange(count)
    return np.unique(np.linspace(0, count - 1, _MOST_PLOTTED).round().astype(int))


def _runs(codes: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) sample index of each run of equal values in ``codes``."""
    edges = np.flatnonzero(np.diff(codes)) + 1
    starts, stops = np.r_[0, edges], np.r_[edges, len(codes)] - 1
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def _phase_bands(ax: Axes, t: np.ndarray, phase: np.ndarray, seam: np.ndarray | None) -> None:
    """The phases as bands on a line, the arc-on time beneath, the welds numbered."""
    labelled: set[str] = set()
    for first, last in _runs(phase):
        name = PHASES[int(phase[first])]
        label = None if name in labelled else name
        labelled.add(name)
        ax.broken_barh(
            [(t[first], max(t[last] - t[first], t[1] - t[0]))],
            (1.0, 0.8),
            color=PHASE_COLOURS[name],
            label=label,
        )
        if name == "weld" and seam is not None:
            ax.text(
                0.5 * (t[first] + t[last]),
                1.4,
                f"seam {int(seam[first]) + 1}",
                ha="center",
                va="center",
                fontsize="small",
            )
    arc_on = np.isin(phase, list(ARC_ON)).astype(int)
    for first, last in _runs(arc_on):
        if arc_on[first]:
            ax.broken_barh([(t[first], t[last] - t[first])], (0.2, 0.5), color="tab:red")
    ax.set_yticks([0.45, 1.4], ["arc on", "phase"])
    ax.set_ylim(0.0, 2.0)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncols=len(PHASES), fontsize="small")


def _phase_background(ax: Axes, t: np.ndarray, phase: np.ndarray) -> None:
    """The weld phases shaded lightly behind a panel's lines."""
    for first, last in _runs(phase):
        if int(phase[first]) == WELD:
            ax.axvspan(t[first], t[last], color=PHASE_COLOURS["weld"], alpha=0.12, zorder=0)


# --------------------------------------------------------------------------- sweeps

_SWEEP_VALUES = {
    "fastest_speed_m_s": ("fastest weld speed", "mm/s", MM_PER_M),
    "weld_speed_m_s": ("weld speed", "mm/s", MM_PER_M),
    "requested_speed_m_s": ("requested weld speed", "mm/s", MM_PER_M),
    "duration_s": ("duration", "s", 1.0),
    "max_error_m": ("max tracking error", "µm", UM_PER_M),
    "solve_time_s": ("solve time", "ms", 1e3),
    "ik_calls": ("IK calls", "", 1.0),
    "binding_s_m": ("binding limit's place along the seam", "mm", MM_PER_M),
}
"""Result columns :func:`sweep_figure` can draw: label, unit, scale from the SI value."""

_SWEEP_COLUMNS = ("ok", "feasible", "binding_joint", "binding_side")

_PARAMETER_UNITS = (
    (r"limits\.(velocity|velocity_min|velocity_max)\[0\]", "m/s"),
    (r"limits\.(velocity|velocity_min|velocity_max)\[[1-5]\]", "rad/s"),
    (r"limits\.acceleration\[0\]", "m/s²"),
    (r"limits\.acceleration\[[1-5]\]", "rad/s²"),
    (r"limits\.jerk\[0\]", "m/s³"),
    (r"limits\.jerk\[[1-5]\]", "rad/s³"),
    (r"limits\.position_(min|max)\[0\]|start\.q(_deg)?\[0\]", "m"),
    (r"limits\.position_(min|max)\[[1-5]\]|start\.q\[[1-5]\]", "rad"),
    (r"start\.q_deg\[[1-5]\]", "deg"),
    (r"seam\.velocity\[[0-2]\]", "m/s"),
    (r"seam\.duration|planner\.step|planner\.servo_period", "s"),
    (r"seam\.length|planner\.error_threshold|robot\.(a1|a2|a3|d5|base_offset\[[0-2]\])", "m"),
    (r"planner\.max_step_angle", "rad"),
)
"""The unit of a key path, for axis labels."""

_INFEASIBLE_HATCH = "////"
_REQUESTED_STYLE: dict[str, Any] = {"color": "tab:orange", "linestyle": "--", "linewidth": 1.4}
_FAILED_COLOUR = "tab:red"


def sweep_figure(
    frame: Any, x: str, y: str | None = None, value: str = "fastest_speed_m_s"
) -> Figure:
    """The result of a sweep (:func:`mwr_opt.sweeps.sweep`) over one or two swept parameters.

    frame: the sweep's DataFrame; x, y: parameter columns (key paths, numeric);
    value: the result column drawn, by default the fastest weld speed [mm/s].

    One parameter (``y`` None): ``fig.axes[0]`` plots ``value`` against x, a
    marker per point in the colour of its binding limit (▲ velocity_max,
    ▼ velocity_min, as in :func:`margin_figure`), open for infeasible points,
    a red ``x`` on the x axis for failed points (label ``"failed"``) and the
    requested weld speed dashed (label ``"requested speed"``).

    Two parameters: ``fig.axes[0]`` is a heatmap of ``value`` over the grid
    (a colour bar beside it), infeasible cells hatched, failed cells grey with
    an ``x``; ``fig.axes[1]`` (after the colour bar's axes) maps the binding
    limit of every cell. Points that do not form a full grid (random mode) are
    drawn as scattered markers instead. Geometric values get log axes.

    Raises:
        PlotError: a column is missing or not numeric, the frame is empty, or
            points share one (x, y) cell (a third parameter varies: select one
            value of it first).
    """
    missing = [
        name for name in (x, *([y] if y else []), value, *_SWEEP_COLUMNS) if name not in frame
    ]
    if missing:
        parameters = frame.attrs.get("parameters") or [
            column for column in frame.columns if "." in str(column)
        ]
        raise PlotError(
            f"sweep_figure: no column {', '.join(map(repr, missing))} in the sweep frame; "
            f"its parameters are {', '.join(map(str, parameters)) or 'none'}"
        )
    if len(frame) == 0:
        raise PlotError("sweep_figure: the sweep frame has no rows")
    for name in (x, *([y] if y else [])):
        if not np.issubdtype(np.asarray(frame[name]).dtype, np.number):
            raise PlotError(f"sweep_figure: parameter {name!r} is not numeric")
    cells = [x] if y is None else [x, y]
    shared = int(frame.duplicated(cells).sum())
    if shared:
        raise PlotError(
            f"sweep_figure: {shared} points share a value of ({', '.join(cells)}) with "
            "another point: the sweep varies another parameter; select one value of it "
            "first, e.g. frame[frame[PATH] == VALUE]"
        )
    data = _SweepData.of(frame, x, y, value)
    name = frame.attrs.get("problem")
    if y is None:
        fig = Figure(figsize=(9.5, 5.5), layout="constrained")
        ax = fig.subplots()
        _sweep_line(ax, data)
    else:
        fig = Figure(figsize=(14.0, 5.8), layout="constrained")
        left, right = fig.subplots(1, 2)
        _sweep_map(fig, left, right, data)
    title = f"Sweep of {name}" if name else "Sweep"
    fig.suptitle(f"{title}: {data.counts_text()}", fontsize="large")
    return fig


@dataclass(frozen=True)
class _SweepData:
    """The columns of a sweep frame that :func:`sweep_figure` draws, as arrays (one per point).

    value: the drawn column in display units, NaN where a point failed; binding:
    ``"theta3 velocity_max"`` or ""; requested: the requested speed [mm/s];
    speed: whether the value is a speed (the requested speed is then drawn).
    """

    x: np.ndarray
    y: np.ndarray | None
    x_name: str
    y_name: str | None
    value: np.ndarray
    label: str
    ok: np.ndarray
    feasible: np.ndarray
    binding: np.ndarray
    requested: np.ndarray
    speed: bool

    @classmethod
    def of(cls, frame: Any, x: str, y: str | None, value: str) -> _SweepData:
        label, unit, scale = _SWEEP_VALUES.get(value, (value, "", 1.0))
        ok = np.asarray(frame["ok"], dtype=bool)
        feasible = np.asarray(frame["feasible"].fillna(False), dtype=bool) & ok
        joint = np.asarray(frame["binding_joint"].fillna(""), dtype=str)
        side = np.asarray(frame["binding_side"].fillna(""), dtype=str)
        binding = np.array(
            [f"{j} velocity_{s}" if j else "" for j, s in zip(joint, side, strict=True)],
            dtype=object,
        )
        values = np.asarray(frame[value].astype(float), dtype=float) * scale
        requested = np.full(len(frame), np.nan)
        if "requested_speed_m_s" in frame:
            requested = np.asarray(frame["requested_speed_m_s"], dtype=float) * MM_PER_M
        return cls(
            x=np.asarray(frame[x], dtype=float),
            y=None if y is None else np.asarray(frame[y], dtype=float),
            x_name=x,
            y_name=y,
            value=np.where(ok, values, np.nan),
            label=f"{label} [{unit}]" if unit else label,
            ok=ok,
            feasible=feasible,
            binding=binding,
            requested=requested,
            speed=value.endswith("speed_m_s"),
        )

    def counts_text(self) -> str:
        total, feasible = len(self.ok), int(self.feasible.sum())
        failed = int((~self.ok).sum())
        return (
            f"{total} points, {feasible} feasible, {total - feasible - failed} infeasible, "
            f"{failed} failed"
        )


def _binding_colour(binding: str) -> Any:
    """The colour of ``"theta3 velocity_max"``: the joint's colour, lighter for velocity_min."""
    from matplotlib.colors import to_rgba

    joint, _, side = binding.partition(" velocity_")
    colour = np.array(to_rgba(_JOINT_COLOURS[JOINT_NAMES.index(joint)]))
    if side == "min":
        colour[:3] = 0.55 * colour[:3] + 0.45
    return tuple(colour)


def _parameter_label(path: str) -> str:
    for pattern, unit in _PARAMETER_UNITS:
        if re.fullmatch(pattern, path):
            return f"{path} [{unit}]"
    return path


def _geometric(values: np.ndarray) -> bool:
    """Whether sorted distinct values are evenly spaced in log but not in linear terms."""
    unique = np.unique(values[np.isfinite(values)])
    if len(unique) < 3 or unique[0] <= 0:
        return False
    steps, ratios = np.diff(unique), np.diff(np.log(unique))
    even = bool(np.allclose(steps, steps[0], rtol=1e-6))
    return not even and bool(np.allclose(ratios, ratios[0], rtol=1e-6))


def _cell_edges(centres: np.ndarray, log: bool) -> np.ndarray:
    """Edges of cells around sorted centres: midpoints, half a step beyond the ends."""
    values = np.log(centres) if log else np.asarray(centres, dtype=float)
    if len(values) == 1:
        half = 0.05 * abs(values[0]) if values[0] != 0 else 0.5
        edges = np.array([values[0] - half, values[0] + half])
    else:
        middle = 0.5 * (values[:-1] + values[1:])
        edges = np.concatenate(
            [
                [values[0] - (middle[0] - values[0])],
                middle,
                [values[-1] + (values[-1] - middle[-1])],
            ]
        )
    return np.exp(edges) if log else edges


def _requested_line(ax: Axes, data: _SweepData, x: np.ndarray, order: np.ndarray) -> None:
    """The requested weld speed: dashed, a horizontal line when it is the same everywhere."""
    requested = data.requested
    if not data.speed or not np.isfinite(requested).any():
        return
    style = {**_REQUESTED_STYLE, "zorder": 2}
    finite = requested[np.isfinite(requested)]
    if np.allclose(finite, finite[0], rtol=1e-12):
        ax.axhline(finite[0], label="requested speed", **style)
    else:
        ax.plot(x[order], requested[order], label="requested speed", **style)


def _sweep_line(ax: Axes, data: _SweepData) -> None:
    """The value against the one swept parameter, markers by binding limit."""
    order = np.argsort(data.x, kind="stable")
    shown = order[data.ok[order] & np.isfinite(data.value[order])]
    ax.plot(data.x[shown], data.value[shown], color="0.6", linewidth=1.2, zorder=2)
    size = 6 if len(data.x) <= 60 else 3.5
    for binding in sorted(set(data.binding[data.ok])):
        for feasible in (True, False):
            chosen = data.ok & (data.feasible == feasible) & (data.binding == binding)
            if not chosen.any():
                continue
            colour = _binding_colour(binding) if binding else "black"
            ax.plot(
                data.x[chosen],
                data.value[chosen],
                linestyle="none",
                marker="v" if binding.endswith("_min") else "^" if binding else "o",
                markersize=size,
                color=colour,
                markerfacecolor=colour if feasible else "none",
                label=(binding or "no binding limit") if feasible else "_infeasible",
                zorder=3,
            )
    if (data.ok & ~data.feasible).any():
        ax.plot(
            [],
            [],
            linestyle="none",
            marker="o",
            markerfacecolor="none",
            color="black",
            label="infeasible (open)",
        )
    failed = ~data.ok
    if failed.any():
        ax.plot(
            data.x[failed],
            np.full(int(failed.sum()), 0.03),
            transform=ax.get_xaxis_transform(),
            linestyle="none",
            marker="x",
            markersize=7,
            color=_FAILED_COLOUR,
            label="failed",
            zorder=4,
        )
    _requested_line(ax, data, data.x, order)
    if _geometric(data.x):
        ax.set_xscale("log")
    top = float(np.nanmax(data.value, initial=0.0)) if np.isfinite(data.value).any() else 1.0
    ax.set_ylim(0.0, top * 1.12 if top > 0 else 1.0)
    if shown.size:
        best = shown[int(np.nanargmax(data.value[shown]))]
        name, _, unit = data.label.partition(" [")
        unit = f" {unit.rstrip(']')}" if unit else ""
        _note(
            ax,
            f"max {name}: {data.value[best]:.4g}{unit} at {data.x_name} = {data.x[best]:.4g}",
            top=True,
        )
    ax.set_xlabel(_parameter_label(data.x_name))
    ax.set_ylabel(data.label)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.legend(loc="lower right", fontsize="small", title="binding limit", title_fontsize="small")


def _sweep_map(fig: Figure, left: Axes, right: Axes, data: _SweepData) -> None:
    """Heatmap of the value and map of the binding limits over two swept parameters."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    assert data.y is not None and data.y_name is not None
    xs, ys = np.unique(data.x), np.unique(data.y)
    grid = len(xs) * len(ys) == len(data.x)
    categories = sorted(set(data.binding[data.ok]) - {""})
    colours = [_binding_colour(name) for name in categories]
    code = np.array([categories.index(b) if b in categories else -1 for b in data.binding])
    log_x, log_y = _geometric(data.x), _geometric(data.y)
    cmap = _viridis_grey()
    mesh: Any
    if grid:
        column, row = np.searchsorted(xs, data.x), np.searchsorted(ys, data.y)
        xe, ye = _cell_edges(xs, log_x), _cell_edges(ys, log_y)
        value = np.full((len(ys), len(xs)), np.nan)
        value[row, column] = data.value
        binding = np.full((len(ys), len(xs)), np.nan)
        binding[row, column] = np.where(code >= 0, code, np.nan)
        mesh = left.pcolormesh(xe, ye, np.ma.masked_invalid(value), cmap=cmap, shading="flat")
        if categories:
            right.pcolormesh(
                xe,
                ye,
                np.ma.masked_invalid(binding),
                cmap=ListedColormap(colours).with_extremes(bad="0.85"),
                norm=BoundaryNorm(np.arange(len(categories) + 1) - 0.5, len(categories)),
                shading="flat",
            )
        infeasible = data.ok & ~data.feasible
        for ax in (left, right):
            _hatch_cells(ax, xe, ye, column[infeasible], row[infeasible])
        contour = _requested_contour(left, data, xs, ys, value)
    else:
        contour = False
        mesh = left.scatter(data.x, data.y, c=data.value, cmap=cmap, s=28, zorder=3)
        for index, colour in enumerate(colours):
            chosen = code == index
            right.scatter(data.x[chosen], data.y[chosen], color=colour, s=28, zorder=3)
        infeasible = data.ok & ~data.feasible
        for ax in (left, right):
            ax.scatter(
                data.x[infeasible],
                data.y[infeasible],
                s=90,
                facecolors="none",
                edgecolors="black",
                linewidths=1.0,
                zorder=4,
            )
    fig.colorbar(mesh, ax=left, label=data.label)
    failed = ~data.ok
    for ax in (left, right):
        if failed.any():
            ax.plot(
                data.x[failed],
                data.y[failed],
                linestyle="none",
                marker="x",
                color=_FAILED_COLOUR,
                markersize=7,
                label="failed",
                zorder=5,
            )
        if log_x:
            ax.set_xscale("log")
        if log_y:
            ax.set_yscale("log")
        ax.set_xlabel(_parameter_label(data.x_name))
        ax.set_ylabel(_parameter_label(data.y_name))
    left.set_title(data.label.split(" [")[0], fontsize="medium")
    right.set_title("binding velocity limit (stops a faster weld)", fontsize="medium")
    marks: list[Artist] = [
        Patch(
            facecolor="white" if grid else "none",
            edgecolor="black",
            hatch=_INFEASIBLE_HATCH if grid else None,
            label="infeasible" + ("" if grid else " (ringed)"),
        )
    ]
    if failed.any():
        marks.append(Patch(facecolor="0.85", edgecolor=_FAILED_COLOUR, label="failed (x)"))
    if contour:
        marks.append(Line2D([], [], **_REQUESTED_STYLE, label="requested speed (left)"))
    handles = [
        Patch(facecolor=colour, label=name)
        for name, colour in zip(categories, colours, strict=True)
    ]
    right.legend(
        handles=handles + marks,
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        fontsize="small",
        borderaxespad=0,
    )


def _viridis_grey() -> Any:
    from matplotlib import colormaps

    return colormaps["viridis"].with_extremes(bad="0.85")


def _hatch_cells(
    ax: Axes, xe: np.ndarray, ye: np.ndarray, columns: np.ndarray, rows: np.ndarray
) -> None:
    """Hatch the cells (columns[i], rows[i]) of a mesh with edges xe, ye."""
    from matplotlib.collections import PolyCollection

    if len(columns) == 0:
        return
    cells = [
        [(xe[c], ye[r]), (xe[c + 1], ye[r]), (xe[c + 1], ye[r + 1]), (xe[c], ye[r + 1])]
        for c, r in zip(columns, rows, strict=True)
    ]
    ax.add_collection(
        PolyCollection(
            cells,
            facecolors="none",
            edgecolors=(0.1, 0.1, 0.1, 0.55),
            linewidths=0.0,
            hatch=_INFEASIBLE_HATCH,
            zorder=3,
        )
    )


def _requested_contour(
    ax: Axes, data: _SweepData, xs: np.ndarray, ys: np.ndarray, value: np.ndarray
) -> bool:
    """The requested speed's contour on a speed heatmap, where feasibility ends; drawn or not."""
    finite = data.requested[np.isfinite(data.requested)]
    if not data.speed or finite.size == 0 or not np.allclose(finite, finite[0], rtol=1e-12):
        return False
    level = float(finite[0])
    shown = value[np.isfinite(value)]
    if len(xs) < 2 or len(ys) < 2 or not (shown.min() < level < shown.max()):
        return False
    ax.contour(
        xs,
        ys,
        np.ma.masked_invalid(value),
        levels=[level],
        colors=_REQUESTED_STYLE["color"],
        linestyles=_REQUESTED_STYLE["linestyle"],
        linewidths=_REQUESTED_STYLE["linewidth"],
    )
    return True
