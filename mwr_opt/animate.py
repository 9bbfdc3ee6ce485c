"""The robot moving along the seam: a still 3D frame and an animated GIF.

:func:`robot_figure` draws one sample of a planned motion, :func:`animate_solution`
writes a GIF of evenly spaced samples. The samples are the ``optimal``
strategy's servo samples when the solution has them, else its knots (``t``, ``q``).
Each frame shows, in world coordinates [m]:

- the vehicle: a wireframe cuboid under the arm base at the vehicle's y
  (label ``"vehicle"``), and its travel along y as a dotted line on the floor
  (``"travel"``);
- the arm: the polyline base → p2 → p3 → p4 → TCP of the contract (docs/design.md)
  with a marker at each joint (``"arm"``), the torch p4 → TCP drawn over it in
  another colour (``"torch"``) and the TCP as a star (``"TCP"``);
- the ideal seam, dashed (``"ideal seam"``), and the TCP's trace so far (``"TCP trace"``);
- when the seam spans less than a quarter of the scene (the paper's 50 mm
  seam beside a 1 m robot), a close-up of it in a second 3D axes: the seam,
  the trace, the torch's tip and the TCP in a cube around the seam;
- a title with the time, the vehicle's y and the TCP's position error [µm]:
  for knots the distance to the ideal seam point of that knot (as
  :attr:`~mwr_opt.solution.Solution.position_error`), for servo samples the
  distance to the ideal seam polyline (servo samples have no ideal point of
  their own).

The axis limits cover the whole motion (vehicle travel and arm) at equal scale
on x, y and z, so nothing jumps from frame to frame. The module uses the
object API (:class:`~matplotlib.figure.Figure` with a
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`), never pyplot, and
works headless.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d import Axes3D, art3d

from mwr_opt.errors import InputError, MwrError, _short_repr, interrupts_kept
from mwr_opt.files import replacing
from mwr_opt.problem import Geometry, Problem
from mwr_opt.robot import contract_points
from mwr_opt.solution import WELD, Solution

__all__ = [
    "ARM_POINTS",
    "DPI_RANGE",
    "AnimationError",
    "animate_solution",
    "check_animation_options",
    "check_animation_path",
    "frame_samples",
    "robot_figure",
]

ARM_POINTS = ("base", "p2", "p3", "p4", "tcp")
"""The contract points the ``"arm"`` line joins, in order."""

FIGURE_SIZE = (8.0, 6.0)
"""Figure size [inch]; a GIF frame is FIGURE_SIZE × dpi pixels (640 × 480 at 80 dpi)."""

VIEW = {"elev": 22.0, "azim": -58.0}
"""Camera angles [deg] of the 3D axes."""

UM_PER_M = 1e6

_MAX_TRACE_POINTS = 2000
"""Samples the TCP trace is drawn through at most (dense servo samples are thinned)."""

_MAX_FPS = 100
"""GIF frame delays are whole hundredths of a second: 100 frames per second at most."""

MAX_SCENE_M = 1e5
"""Largest extent of a scene [m]: the vehicle's travel (10 km at most) and the arm, with room."""

MAX_FRAMES = 100_000
"""Most frames of one animation (83 minutes at 20 fps; a frame takes ≈ 0.05 s to draw)."""

DPI_RANGE = (10.0, 300.0)
"""Accepted resolutions [dots per inch]: 80 × 60 to 2400 × 1800 pixels a frame.

Measured below 10: from 1 to 6 dpi the text cannot be drawn (FreeType: "invalid
ppem value"), at 0.01 a frame has no pixel (0 × 0) and the GIF writer fails. Above
300 the frames, which the GIF writer holds in memory until the end, take more than
13 MB each (1.5 GB for the default 120 at 300 dpi; 1e5 dpi fails to allocate one).
"""

_TITLE_CHARS = 60
"""Longest problem name or strategy in a frame's title; longer ones are cut (a
title is laid out and drawn anew in every frame, in time linear in its length)."""

_GEOMETRY_TOLERANCE = 1e-6
"""How far [m] the solution's TCP may lie from the problem robot's FK of its q."""

_CLOSEUP_FRACTION = 0.25
"""A close-up of the seam is added when the seam spans less than this part of the scene."""

_CLOSEUP_MIN_HALF = 2e-3
"""Smallest half-size [m] of the close-up box."""

_CUBOID_EDGES = (
    (0, 1), (1, 3), (3, 2), (2, 0),
    (4, 5), (5, 7), (7, 6), (6, 4),
    (0, 4), (1, 5), (2, 6), (3, 7),
)  # fmt: skip
"""Corner pairs of a cuboid's 12 edges; corner i has bit 0 → x, bit 1 → y, bit 2 → z."""


class AnimationError(MwrError, ValueError):
    """An animation cannot be drawn or written (file type, folder, options, solution data)."""


# --------------------------------------------------------------------------- checks


def check_animation_path(path: str | Path) -> Path:
    """``path`` as a Path if a GIF can be written there; check before a long computation.

    Raises:
        InputError: path is not a str or os.PathLike.
        AnimationError: the suffix is not ``.gif`` or the folder does not exist.
    """
    if not isinstance(path, str | os.PathLike):
        raise InputError("path", path, "a GIF file path (str or pathlib.Path)", type(path).__name__)
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise AnimationError(f"{path}: unknown animation file type {path.suffix!r}; use .gif")
    if not path.parent.is_dir():
        raise AnimationError(f"{path}: folder {str(path.parent)!r} does not exist")
    return path


def check_animation_options(frames: int, fps: int, dpi: float) -> None:
    """Check the frame count, frame rate [1/s] and resolution [dots per inch].

    Raises:
        AnimationError: frames is not a whole number in 1..:data:`MAX_FRAMES`, fps not a
            whole number in 1..100, or dpi not a number in :data:`DPI_RANGE` (10..300).
    """
    if not _is_whole(frames) or not 1 <= frames <= MAX_FRAMES:
        raise AnimationError(
            f"frames = {_short_repr(frames)}: expected a whole number from 1 to {MAX_FRAMES}"
        )
    if not _is_whole(fps) or not 1 <= fps <= _MAX_FPS:
        raise AnimationError(
            f"fps = {_short_repr(fps)}: expected a whole number of frames per second in "
            f"1..{_MAX_FPS} (GIF frame delays are whole hundredths of a second)"
        )
    low, high = DPI_RANGE
    if not _is_number(dpi) or not low <= dpi <= high:
        raise AnimationError(
            f"dpi = {_short_repr(dpi)}: expected a resolution of {low:g} to {high:g} dots "
            f"per inch (a frame is {FIGURE_SIZE[0]:g} × {FIGURE_SIZE[1]:g} inches: "
            f"{FIGURE_SIZE[0] * low:g} × {FIGURE_SIZE[1] * low:g} to "
            f"{FIGURE_SIZE[0] * high:g} × {FIGURE_SIZE[1] * high:g} pixels)"
        )


def _short_text(text: str, limit: int = _TITLE_CHARS) -> str:
    """``text`` on one line (runs of whitespace as one space), cut to ``limit`` characters."""
    line = " ".join(str(text)[: 4 * limit].split())
    return line if len(line) <= limit else line[: limit - 1] + "…"


def _is_whole(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | np.integer)


def _is_number(value: Any) -> bool:
    return (
        not isinstance(value, bool)
        and isinstance(value, int | float | np.integer | np.floating)
        and math.isfinite(value)
    )


# --------------------------------------------------------------------------- scene


@dataclass(frozen=True)
class _Scene:
    """What every frame of one solution shares: samples, FK, seam, trace, axis limits."""

    title: str
    servo: bool
    geometry: Geometry
    t: np.ndarray  # (S,) [s]
    q: np.ndarray  # (S, 6)
    knot_error: np.ndarray | None  # (S,) [m] for knots; None for servo samples
    seam: np.ndarray  # (V, 3) ideal seam vertices [m]
    trace_samples: np.ndarray  # (K,) sample indices the trace goes through
    trace: np.ndarray  # (K, 3) TCP at those samples [m]
    vehicle_size: np.ndarray  # (3,) cuboid size along x, y, z [m]
    lower: np.ndarray  # (3,) axis limits [m]
    upper: np.ndarray  # (3,)
    closeup: tuple[np.ndarray, np.ndarray] | None  # limits of the seam close-up, if any

    @classmethod
    def of(cls, solution: Solution, problem: Problem) -> _Scene:
        if not isinstance(solution, Solution):
            raise InputError(
                "solution", solution, "a mwr_opt.solution.Solution", type(solution).__name__
            )
        if not isinstance(problem, Problem):
            raise InputError(
                "problem", problem, "a mwr_opt.problem.Problem", type(problem).__name__
            )
        geometry = problem.geometry
        t_knots = _checked_times(solution.t, "t")
        q_knots = _checked_q(solution.q, "q", len(t_knots))
        ideal = _checked_array(solution.ideal_position, "ideal_position", (len(t_knots), 3))
        knots_tcp = contract_points(geometry, q_knots)["tcp"]
        _check_geometry(solution, problem, knots_tcp)

        servo = solution.servo is not None and not solution.servo.omitted
        if solution.servo is not None and servo:
            t = _checked_times(solution.servo.t, "servo.t")
            q = _checked_q(solution.servo.q, "servo.q", len(t))
            knot_error = None
        else:
            t, q = t_knots, q_knots
            with np.errstate(over="ignore"):  # a damaged position: refused below, not warned
                knot_error = np.linalg.norm(knots_tcp - ideal, axis=1)

        on_seam = np.asarray(solution.phase) == WELD
        seam = ideal[on_seam] if on_seam.shape == (len(ideal),) and on_seam.any() else ideal

        count = len(t)
        trace_samples = np.unique(
            np.rint(np.linspace(0, count - 1, min(count, _MAX_TRACE_POINTS))).astype(np.int64)
        )
        if servo:
            trace = contract_points(geometry, q[trace_samples])["tcp"]
        else:
            trace = knots_tcp[trace_samples]

        reach = geometry.a1 + geometry.a2 + geometry.a3
        vehicle_size = np.array([0.42, 0.55, 0.2]) * reach
        points = contract_points(geometry, q)
        corners = np.concatenate(
            [_cuboid_corners(points["base"][i], vehicle_size) for i in (0, count - 1)]
        )
        everything = np.concatenate(
            [*(points[name] for name in ARM_POINTS), corners, seam, trace], axis=0
        )
        with np.errstate(over="ignore"):
            extent = float(np.max(everything.max(axis=0) - everything.min(axis=0)))
        if not extent <= MAX_SCENE_M:  # NaN too
            raise AnimationError(
                f"solution: its robot and seam span {extent:.3g} m, more than the "
                f"{MAX_SCENE_M:g} m a scene can show (a damaged position in the file?)"
            )
        lower, upper = _equal_limits(everything.min(axis=0), everything.max(axis=0))
        weld = np.concatenate([seam, trace])
        closeup = _closeup_limits(weld.min(axis=0), weld.max(axis=0), float(np.max(upper - lower)))
        return cls(
            title=f"{_short_text(solution.problem_name)} · {_short_text(solution.strategy)}",
            servo=servo,
            geometry=geometry,
            t=t,
            q=q,
            knot_error=knot_error,
            seam=seam,
            trace_samples=trace_samples,
            trace=trace,
            vehicle_size=vehicle_size,
            lower=lower,
            upper=upper,
            closeup=closeup,
        )

    def sample_index(self, sample: int) -> int:
        count = len(self.t)
        if not _is_whole(sample):
            raise AnimationError(f"sample = {sample!r}: expected a whole number")
        if not -count <= sample < count:
            kind = "servo samples" if self.servo else "knots"
            raise AnimationError(
                f"sample = {sample}: the solution has {count} {kind}; "
                f"expected {-count} <= sample < {count}"
            )
        return int(sample) % count

    def error(self, sample: int, tcp: np.ndarray) -> float:
        """Position error [m] at ``sample`` whose TCP is ``tcp``."""
        if self.knot_error is not None:
            return float(self.knot_error[sample])
        return float(_distance_to_polyline(tcp[None, :], self.seam)[0])


def _checked_times(values: np.ndarray, name: str) -> np.ndarray:
    t = np.asarray(values, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise AnimationError(
            f"solution {name}: expected at least 2 time stamps to animate, got shape {t.shape}"
        )
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise AnimationError(f"solution {name}: expected finite, strictly increasing time stamps")
    return t


def _checked_q(values: np.ndarray, name: str, count: int) -> np.ndarray:
    q = np.asarray(values, dtype=float)
    if q.ndim != 2 or q.shape[1] != 6 or len(q) < 2:
        raise AnimationError(
            f"solution {name}: expected an (N, 6) array of (y, θ1..θ5) with N >= 2, "
            f"got shape {q.shape}"
        )
    if len(q) != count:
        raise AnimationError(f"solution {name}: expected {count} samples (one per time stamp)")
    if not np.all(np.isfinite(q)):
        raise AnimationError(f"solution {name}: expected finite values")
    return q


def _checked_array(values: np.ndarray, name: str, shape: tuple[int, ...]) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise AnimationError(
            f"solution {name}: expected a finite array of shape {shape}, got {array.shape}"
        )
    return array


def _check_geometry(solution: Solution, problem: Problem, tcp: np.ndarray) -> None:
    """The solution's recorded TCP must be the FK of its q on ``problem``'s robot."""
    recorded = np.asarray(solution.tcp_position, dtype=float)
    if recorded.shape != tcp.shape:
        return
    offset = float(np.max(np.linalg.norm(recorded - tcp, axis=1)))
    if not offset <= _GEOMETRY_TOLERANCE:
        raise AnimationError(
            f"the solution's TCP lies up to {offset * 1e3:.3g} mm from what the robot of "
            f"{_short_repr(problem.name)} ({_short_repr(problem.source)}) gives for its joint "
            f"path: the solution ({_short_repr(solution.problem_name)}) was planned for "
            "another robot; pass the problem it was planned for"
        )


def _cuboid_corners(base: np.ndarray, size: np.ndarray) -> np.ndarray:
    """(8, 3) corners of the vehicle box: centred under ``base``, its top at base height."""
    low = np.asarray(base, dtype=float) - np.array([size[0] / 2, size[1] / 2, size[2]])
    bits = np.array([[(i >> k) & 1 for k in range(3)] for i in range(8)], dtype=float)
    return low + bits * size


def _equal_limits(lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Limits padded by 6 % of the largest span on each side (at least 1 mm wide)."""
    span = float(np.max(upper - lower))
    pad = 0.06 * max(span, 1e-3)
    centre = (lower + upper) / 2
    half = np.maximum((upper - lower) / 2 + pad, 5e-4)
    return centre - half, centre + half


def _closeup_limits(
    lower: np.ndarray, upper: np.ndarray, scene_span: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """A cube around the seam and trace if they are small in the scene, else None."""
    span = float(np.max(upper - lower))
    if span >= _CLOSEUP_FRACTION * scene_span:
        return None
    half = max(0.6 * span, _CLOSEUP_MIN_HALF)
    centre = (lower + upper) / 2
    return centre - half, centre + half


def _distance_to_polyline(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """(M,) distance [m] of each of (M, 3) points to the polyline through (V, 3) vertices."""
    if len(vertices) == 1:
        return np.linalg.norm(points - vertices[0], axis=1)
    start, segment = vertices[:-1], np.diff(vertices, axis=0)  # (V-1, 3)
    length2 = np.einsum("ij,ij->i", segment, segment)
    relative = points[:, None, :] - start[None, :, :]  # (M, V-1, 3)
    along = np.einsum("mvj,vj->mv", relative, segment) / np.where(length2 > 0, length2, 1.0)
    closest = start[None] + np.clip(along, 0.0, 1.0)[..., None] * segment[None]
    return np.linalg.norm(points[:, None, :] - closest, axis=2).min(axis=1)


def frame_samples(times: np.ndarray, frames: int) -> np.ndarray:
    """(frames,) indices of the samples nearest to ``frames`` times evenly spaced over ``times``."""
    times = np.asarray(times, dtype=float)
    targets = np.linspace(times[0], times[-1], frames)
    right = np.clip(np.searchsorted(times, targets), 1, len(times) - 1)
    left = right - 1
    nearer_left = targets - times[left] <= times[right] - targets
    return np.where(nearer_left, left, right).astype(np.int64)


# --------------------------------------------------------------------------- drawing


class _Drawing:
    """The artists of one figure; :meth:`show` moves them to a sample."""

    def __init__(self, scene: _Scene) -> None:
        self.scene = scene
        self.figure = Figure(figsize=FIGURE_SIZE)
        FigureCanvasAgg(self.figure)
        closeup = scene.closeup is not None
        rect = (0.0, 0.02, 0.7, 0.86) if closeup else (0.0, 0.02, 1.0, 0.86)
        ax = self._axes(rect, scene.lower, scene.upper)
        ax.set_box_aspect(tuple(scene.upper - scene.lower), zoom=0.95)  # equal scale
        for name in "xyz":
            getattr(ax, f"set_{name}label")(f"{name} [m]", fontsize="small", labelpad=-2)
        ax.tick_params(labelsize="x-small", pad=0)

        base = contract_points(scene.geometry, scene.q[[0, -1]])["base"]
        floor = base[:, 2] - scene.vehicle_size[2]
        _line(ax, base[:, 0], base[:, 1], floor, "travel", **_TRAVEL_STYLE)
        self.vehicle = art3d.Line3DCollection([], label="vehicle", **_VEHICLE_STYLE)
        ax.add_collection3d(self.vehicle, autolim=False)
        self.views = [_TorchView(ax, scene, arm=True)]
        ax.legend(
            handles=[self.vehicle, *self.views[0].legend_handles()],
            loc="upper left",
            fontsize="x-small",
            framealpha=0.8,
        )
        if scene.closeup is not None:
            lower, upper = scene.closeup
            inset = self._axes((0.64, 0.36, 0.36, 0.5), lower, upper)
            inset.set_box_aspect((1.0, 1.0, 1.0))
            inset.tick_params(labelsize="xx-small", pad=-2)
            for axis in (inset.xaxis, inset.yaxis, inset.zaxis):
                axis.set_major_locator(MaxNLocator(3))
            inset.set_title(
                f"seam close-up ({(upper[0] - lower[0]) * 1e3:.3g} mm box)", fontsize="x-small"
            )
            self.views.append(_TorchView(inset, scene, arm=False))
        self.title = self.figure.text(0.5, 0.975, "", ha="center", va="top", fontsize="medium")
        self.counter = self.figure.text(
            0.99, 0.01, "", ha="right", va="bottom", fontsize="x-small", color="0.4"
        )

    def _axes(
        self, rect: tuple[float, float, float, float], lower: np.ndarray, upper: np.ndarray
    ) -> Axes3D:
        ax = self.figure.add_axes(rect, projection="3d")
        assert isinstance(ax, Axes3D)
        ax.computed_zorder = False  # layers by the zorder of the styles, not by depth
        ax.view_init(**VIEW)
        ax.set_xlim(lower[0], upper[0])
        ax.set_ylim(lower[1], upper[1])
        ax.set_zlim(lower[2], upper[2])
        return ax

    def show(self, sample: int, counter: str) -> None:
        """Move the robot to ``sample`` (an index of the scene's samples)."""
        scene = self.scene
        points = contract_points(scene.geometry, scene.q[sample])
        corners = _cuboid_corners(points["base"], scene.vehicle_size)
        self.vehicle.set_segments([corners[[i, j]] for i, j in _CUBOID_EDGES])
        before = scene.trace_samples < sample
        trace = np.concatenate([scene.trace[before], points["tcp"][None, :]])
        for view in self.views:
            view.show(points, trace)
        error = scene.error(sample, points["tcp"])
        self.title.set_text(
            f"{scene.title}\n"
            f"t = {scene.t[sample]:.2f} s    vehicle y = {scene.q[sample, 0]:+.4f} m    "
            f"TCP error {error * UM_PER_M:.3f} µm"
        )
        self.counter.set_text(counter)


class _TorchView:
    """Seam, TCP trace, torch and TCP on one 3D axes, and the arm if ``arm``."""

    def __init__(self, ax: Axes3D, scene: _Scene, arm: bool) -> None:
        self.axes = ax
        self.scene = scene
        self.trace = _line(ax, [], [], [], "TCP trace", **_TRACE_STYLE)
        seam = scene.seam
        self.seam = _line(ax, seam[:, 0], seam[:, 1], seam[:, 2], "ideal seam", **_SEAM_STYLE)
        self.arm = _line(ax, [], [], [], "arm", **_ARM_STYLE) if arm else None
        self.torch = _line(ax, [], [], [], "torch", **_TORCH_STYLE)
        self.tcp = _line(ax, [], [], [], "TCP", **_TCP_STYLE)

    def legend_handles(self) -> list[Any]:
        return [item for item in (self.arm, self.torch, self.tcp, self.seam, self.trace) if item]

    def show(self, points: dict[str, np.ndarray], trace: np.ndarray) -> None:
        tcp = points["tcp"]
        if self.arm is not None:
            arm = np.stack([points[name] for name in ARM_POINTS])
            self.arm.set_data_3d(arm[:, 0], arm[:, 1], arm[:, 2])
            torch = arm[-2:]
        else:  # the torch's tip only, as far as it stays inside the close-up box
            torch = np.stack([tcp - self._tip_length(points) * points["t"], tcp])
        self.torch.set_data_3d(torch[:, 0], torch[:, 1], torch[:, 2])
        self.tcp.set_data_3d([tcp[0]], [tcp[1]], [tcp[2]])
        self.trace.set_data_3d(trace[:, 0], trace[:, 1], trace[:, 2])

    def _tip_length(self, points: dict[str, np.ndarray]) -> float:
        """Length [m] of torch, back from the TCP, that stays in the close-up box."""
        assert self.scene.closeup is not None
        lower, upper = self.scene.closeup
        tcp, back = points["tcp"], -points["t"]
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(back > 0, (upper - tcp) / back, (lower - tcp) / back)
        room = np.where(np.abs(back) > 1e-12, room, np.inf)
        size = float(upper[0] - lower[0])
        return float(max(0.0, min(self.scene.geometry.d5, 0.45 * size, *room)))


def _line(ax: Axes3D, xs: Any, ys: Any, zs: Any, label: str, **style: Any) -> art3d.Line3D:
    line = art3d.Line3D(xs, ys, zs, label=label, **style)
    ax.add_line(line)
    return line


_TRAVEL_STYLE = {"color": "0.55", "linestyle": ":", "linewidth": 1.2, "zorder": 1}
_VEHICLE_STYLE = {"colors": "dimgray", "linewidths": 1.6, "zorder": 2}
_TRACE_STYLE = {"color": "tab:red", "linewidth": 2.6, "alpha": 0.8, "zorder": 3}
_SEAM_STYLE = {"color": "black", "linestyle": (0, (4, 3)), "linewidth": 1.1, "zorder": 4}
_ARM_STYLE = {
    "color": "tab:blue",
    "linewidth": 4.0,
    "marker": "o",
    "markersize": 6,
    "markerfacecolor": "white",
    "markeredgecolor": "tab:blue",
    "markeredgewidth": 1.6,
    "zorder": 5,
}
_TORCH_STYLE = {"color": "tab:orange", "linewidth": 5.5, "solid_capstyle": "butt", "zorder": 6}
_TCP_STYLE = {
    "color": "tab:red",
    "linestyle": "none",
    "marker": "*",
    "markersize": 9,
    "markeredgecolor": "darkred",
    "zorder": 7,
}


def robot_figure(solution: Solution, problem: Problem, sample: int = 0) -> Figure:
    """A still frame of ``solution``: the robot at one sample, as in :func:`animate_solution`.

    sample: index of the drawn samples, the servo samples (``servo_q``) if the
    solution has them, else the knots (``q``); negative counts from the end.
    ``fig.axes[0]`` is the 3D scene, whose lines carry the labels listed in
    the module docstring; the ``"arm"`` line's vertices are the contract points
    of :data:`ARM_POINTS` at that sample. ``fig.axes[1]``, present when the
    seam is small in the scene, is the seam close-up.

    Raises:
        InputError: solution is not a Solution, or problem not a Problem.
        AnimationError: q has the wrong shape or fewer than 2 samples, the
            solution does not fit the problem's robot, or sample is out of range.
    """
    scene = _Scene.of(solution, problem)
    index = scene.sample_index(sample)
    drawing = _Drawing(scene)
    kind = "servo sample" if scene.servo else "knot"
    drawing.show(index, f"{kind} {index + 1}/{len(scene.t)}")
    return drawing.figure


def animate_solution(
    solution: Solution,
    problem: Problem,
    path: str | Path,
    frames: int = 120,
    fps: int = 20,
    dpi: float = 80,
    progress: Callable[[float], None] | None = None,
) -> Path:
    """Write a GIF of the robot moving along the seam to ``path``; return the path.

    frames: samples drawn, nearest to times evenly spaced from the first to
    the last sample (servo samples if the solution has them, else the knots);
    fps: frames per second; dpi: resolution in :data:`DPI_RANGE`, a frame is
    ``FIGURE_SIZE`` × dpi pixels. progress: optional callback receiving the
    written fraction (0..1) after each frame, 1 once the file is complete. The
    GIF goes to a temporary file in the same folder first and replaces ``path``
    only when complete. Each frame carries its number in a corner, so Pillow
    keeps repeated samples as frames of their own.

    Raises:
        InputError: solution, problem or path is not of its type.
        AnimationError: the suffix is not ``.gif``, the folder does not exist,
            an option is out of range, progress is not callable, the
            solution's q has the wrong shape or fewer than 2 samples or does
            not fit the problem's robot, or the file cannot be written.
    """
    path = check_animation_path(path)
    check_animation_options(frames, fps, dpi)
    if progress is not None and not callable(progress):
        raise AnimationError(
            f"progress = {_short_repr(progress)}: expected None or a callable taking the "
            "written fraction (0..1)"
        )
    scene = _Scene.of(solution, problem)
    drawing = _Drawing(scene)
    samples = frame_samples(scene.t, int(frames))
    try:
        with replacing(path) as temporary, warnings.catch_warnings(), interrupts_kept():
            # a name the font cannot draw (an emoji, a control character) is drawn as boxes
            warnings.filterwarnings("ignore", r"Glyph \d+ .* missing from font", UserWarning)
            writer = PillowWriter(fps=int(fps))
            writer.setup(drawing.figure, str(temporary), dpi=float(dpi))
            steps = len(samples) + 1  # the frames, then encoding and writing the file
            for number, sample in enumerate(samples, start=1):
                drawing.show(int(sample), f"frame {number}/{len(samples)}")
                writer.grab_frame()
                if progress is not None:
                    progress(number / steps)
            writer.finish()
    except OSError as error:
        raise AnimationError(f"{path}: cannot write the animation ({error})") from error
    if progress is not None:
        progress(1.0)
    return path
