"""An interactive 3D view of a plan: the robot moving along the seam, in a browser or Jupyter.

:func:`view` returns a plotly :class:`~plotly.graph_objects.Figure` (shown inline
by Jupyter), :func:`write_view` writes it as one self-contained HTML file
(``mwr-opt view SOLUTION --html out.html``). It shows, in world coordinates [m]:

- the robot, traces ``"vehicle"``, ``"arm"``, ``"wrist"`` and ``"torch"``: the
  visual geometry of the robot's URDF (:func:`mwr_opt.urdf.urdf_text`: the vehicle
  box, the link cylinders, the wrist sphere, the torch cylinder, in the colours of
  its materials), each link posed by the Pinocchio FK of the frame's sample
  (:meth:`mwr_opt.robot.RobotModel.joint_placements`; the URDF's joints are that
  model's);
- ``"TCP"``: the torch tip at the frame's sample;
- ``"seam"``: the ideal seam, the solution's ideal positions in the weld phase,
  one line per seam;
- ``"TCP trace"``: the whole TCP path (contract FK) through at most
  :data:`MAX_TRACE_POINTS` samples, coloured by its speed [mm/s] (``colour="speed"``,
  |ΔTCP| / Δt to the next sample) or by its speed margin (``colour="margin"``:
  how much faster the motion of that instant could run before a joint meets its
  velocity limit, Eq. 4 with the joint rates q̇ as the rates per unit speed, so
  ``allowed / actual = min_i limit_i / q̇_i``; log colour scale from ×1, at a
  limit, to the 90th percentile; at rest nothing binds and the top colour is
  shown); its hover text gives the time, the phase, the speed and the margin
  with the binding limit;
- the phases: one legend entry per phase present (:data:`~mwr_opt.solution.PHASES`),
  a marker where each of its runs begins (at most :data:`MAX_PHASE_MARKERS`), and
  the phase of the frame's sample in the title;
- a time slider (one step per frame, labelled with its time [s]) and Play /
  Pause buttons that move the robot along the plan.

The frames are the samples nearest to ``frames`` times evenly spaced over the
executed trajectory (:func:`mwr_opt.animate.frame_samples`): the ``optimal``
strategy's servo samples, or the knots of the paper's strategies (their own
timing). A file saved without its servo samples holds only TOPP-RA's knot
timing, not the executed one, and is refused. The number of frames is capped
(:data:`MAX_FRAMES`) and the trace is decimated, so the file stays small: the
JavaScript (plotly.js, 4.8 MB), about 0.4 MB of trace, seam and layout, and about
10 kB a frame (measured: 6.2 MB at the default 100 frames, 10.1 MB at 500, for the
paper's seam and for a two-seam job alike). ``figure.layout.meta``
holds the frames' sample indices (``"samples"``), what they index
(``"kind"``: ``"servo"`` or ``"knots"``) and the colouring.

Why plotly: the file must open offline, in any browser, years later, and the
same object must show inline in a notebook. plotly writes one HTML file with
plotly.js embedded (``include_plotlyjs=True``: nothing is fetched from a
network), and its figures render inline in Jupyter; its frames, sliders and
buttons give the animation without a Python process behind it. Viewers built on
a running server (viser, meshcat) cannot give an offline file; a GIF
(``mwr-opt animate``) cannot be turned or zoomed.
"""

from __future__ import annotations

import html
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import plotly.graph_objects as go
import plotly.io as pio

from mwr_opt import text
from mwr_opt.animate import frame_samples
from mwr_opt.coordinates import JOINT_NAMES
from mwr_opt.errors import InputError, MwrError, _short_repr
from mwr_opt.feasibility import speed_profile
from mwr_opt.files import atomic_write
from mwr_opt.problem import Problem
from mwr_opt.robot import contract_points, robot_model
from mwr_opt.solution import PHASES, WELD, Solution
from mwr_opt.urdf import LINK_NAMES, urdf_text

__all__ = [
    "COLOURS",
    "DEFAULT_FRAMES",
    "DIV_ID",
    "MAX_FRAMES",
    "MAX_PHASE_MARKERS",
    "MAX_TRACE_POINTS",
    "PHASE_COLOURS",
    "ROBOT_PARTS",
    "ViewError",
    "check_view_options",
    "check_view_path",
    "view",
    "view_html",
    "write_view",
]

COLOURS = ("speed", "margin")
"""What colours the TCP trace: its speed [mm/s] or its speed margin (see the module doc)."""

DEFAULT_FRAMES = 100

MAX_FRAMES = 500
"""Most frames of one view: each adds the robot's vertices (about 10 kB) to the file."""

MAX_TRACE_POINTS = 2000
"""Samples the TCP trace (and each seam line) goes through at most."""

MAX_PHASE_MARKERS = 200
"""Phase-change markers drawn at most (a weld job has a few per seam)."""

FRAME_DURATION_MS = 50
"""How long Play shows each frame [ms]: 100 frames play in 5 s."""

DIV_ID = "mwr-view"
"""The id of the figure's ``<div>`` in the HTML file."""

HTML_SUFFIXES = (".html", ".htm")

ROBOT_PARTS = ("vehicle", "arm", "wrist", "torch")
"""The robot's traces, the first of the figure's data, in this order."""

_PART_OF_LINK = {
    "vehicle": "vehicle",
    "link1": "arm",
    "link2": "arm",
    "link3": "arm",
    "link4": "wrist",
    "link5": "torch",
}
"""Which robot trace draws the visual of each URDF link."""

PHASE_COLOURS = {
    "approach": "#1f77b4",
    "run-in": "#17becf",
    "dwell": "#9467bd",
    "weld": "#d62728",
    "run-out": "#2ca02c",
    "retract": "#e377c2",
    "transit": "#7f7f7f",
}
"""The marker colour of each phase (none of them near the robot's orange or copper)."""

_GEOMETRY_TOLERANCE = 1e-6
"""How far [m] the solution's TCP may lie from the problem robot's FK of its q."""

_MAX_SCENE_M = 1e5
"""Largest extent of a scene [m] (a vehicle travel of 10 km at most, and the arm)."""

_CYLINDER_SIDES = 16
_SPHERE_RINGS, _SPHERE_SEGMENTS = 8, 12
_MARGIN_PERCENTILE = 90.0
_MARGIN_TICKS = (1, 1.5, 2, 3, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000)
_LIGHTING = {"ambient": 0.65, "diffuse": 0.5, "specular": 0.05, "roughness": 0.9}
_TITLE_CHARS = 60


class ViewError(MwrError, ValueError):
    """A view cannot be built or written (file type, folder, options, solution data)."""


# --------------------------------------------------------------------------- checks


def check_view_path(path: str | Path) -> Path:
    """``path`` as a Path if an HTML file can be written there; check before other work.

    Raises:
        InputError: path is not a str or os.PathLike.
        ViewError: the suffix is not ``.html`` (or ``.htm``) or the folder does not exist.
    """
    if not isinstance(path, str | os.PathLike):
        raise InputError(
            "path", path, "an HTML file path (str or pathlib.Path)", type(path).__name__
        )
    path = Path(path)
    if path.suffix.lower() not in HTML_SUFFIXES:
        raise ViewError(f"{path}: unknown view file type {path.suffix!r}; use .html")
    if not path.parent.is_dir():
        raise ViewError(f"{path}: folder {str(path.parent)!r} does not exist")
    return path


def check_view_options(frames: int, colour: str) -> None:
    """Check the number of frames and what colours the trace.

    Raises:
        ViewError: frames is not a whole number in 1..:data:`MAX_FRAMES`, or colour
            not one of :data:`COLOURS`.
    """
    if isinstance(frames, bool) or not isinstance(frames, int | np.integer):
        raise ViewError(
            f"frames = {_short_repr(frames)}: expected a whole number from 1 to {MAX_FRAMES}"
        )
    if not 1 <= frames <= MAX_FRAMES:
        raise ViewError(
            f"frames = {_short_repr(frames)}: expected a whole number from 1 to {MAX_FRAMES} "
            "(each frame adds the robot's vertices to the file)"
        )
    if not isinstance(colour, str) or colour not in COLOURS:
        raise ViewError(
            f"colour = {_short_repr(colour)}: expected one of {', '.join(map(repr, COLOURS))}"
        )


# --------------------------------------------------------------------------- the robot


@dataclass(frozen=True)
class _Part:
    """One robot trace: the visuals of some links as one triangle mesh.

    joints: (V,) the joint whose frame carries each vertex (0 the vehicle .. 5 link5);
    local: (V, 4) homogeneous vertices in that frame [m]; faces: (F, 3) vertex indices.
    """

    name: str
    colour: str
    joints: np.ndarray
    local: np.ndarray
    faces: np.ndarray

    def vertices(self, placements: np.ndarray) -> np.ndarray:
        """(V, 3) world vertices [m] given the (6, 4, 4) joint frame poses."""
        return np.einsum("vij,vj->vi", placements[self.joints, :3, :], self.local)


def _robot_parts(problem: Problem) -> tuple[_Part, ...]:
    """The robot's visuals, read from its URDF, grouped into :data:`ROBOT_PARTS`.

    Each part takes the colour of the material of its first link's visual.
    """
    root = ET.fromstring(urdf_text(problem.geometry, problem.limits))
    colours = {
        material.get("name"): _css_colour(material.find("color"))
        for material in root.findall("material")
    }
    meshes: dict[str, list[tuple[int, np.ndarray, np.ndarray, str]]] = {
        part: [] for part in ROBOT_PARTS
    }
    for link in root.findall("link"):
        name = link.get("name", "")
        if name not in _PART_OF_LINK:
            continue
        joint = LINK_NAMES.index(name) - 1  # the joint whose child the link is
        for visual in link.findall("visual"):
            vertices, faces = _shape(visual.find("geometry"))
            material = visual.find("material")
            colour = colours.get(None if material is None else material.get("name"))
            meshes[_PART_OF_LINK[name]].append(
                (
                    joint,
                    vertices @ _origin(visual.find("origin")).T,
                    faces,
                    colour or _css_colour(None),
                )
            )
    parts = []
    for part in ROBOT_PARTS:
        pieces = meshes[part]
        if not pieces:
            raise ViewError(f"the robot's URDF has no visual for the {part}")
        starts = np.cumsum([0] + [len(vertices) for _, vertices, _, _ in pieces])
        parts.append(
            _Part(
                name=part,
                colour=pieces[0][3],
                joints=np.concatenate(
                    [np.full(len(vertices), joint) for joint, vertices, _, _ in pieces]
                ),
                local=np.concatenate([vertices for _, vertices, _, _ in pieces]),
                faces=np.concatenate(
                    [faces + start for (_, _, faces, _), start in zip(pieces, starts, strict=False)]
                ),
            )
        )
    return tuple(parts)


def _css_colour(element: ET.Element | None) -> str:
    """A URDF ``<color rgba>`` as CSS ``rgb(r,g,b)`` (grey without one)."""
    rgba = "0.5 0.5 0.5 1" if element is None else element.get("rgba", "0.5 0.5 0.5 1")
    red, green, blue = (round(255 * min(max(float(v), 0.0), 1.0)) for v in rgba.split()[:3])
    return f"rgb({red},{green},{blue})"


def _origin(element: ET.Element | None) -> np.ndarray:
    """(4, 4) the transform of a URDF ``<origin xyz rpy>`` (fixed-axis roll, pitch, yaw)."""
    xyz = np.zeros(3) if element is None else np.array(element.get("xyz", "0 0 0").split(), float)
    rpy = np.zeros(3) if element is None else np.array(element.get("rpy", "0 0 0").split(), float)
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    rotation = np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = xyz
    return transform


def _shape(element: ET.Element | None) -> tuple[np.ndarray, np.ndarray]:
    """(V, 4) homogeneous vertices and (F, 3) triangles of a URDF ``<geometry>``'s shape."""
    shape = None if element is None else next(iter(element), None)
    if shape is not None and shape.tag == "box":
        size = np.array(shape.get("size", "0 0 0").split(), float)
        return _box(size)
    if shape is not None and shape.tag == "cylinder":
        return _cylinder(float(shape.get("radius", 0)), float(shape.get("length", 0)))
    if shape is not None and shape.tag == "sphere":
        return _sphere(float(shape.get("radius", 0)))
    raise ViewError(f"the robot's URDF has a visual this view cannot draw: {shape!r}")


def _homogeneous(points: np.ndarray) -> np.ndarray:
    return np.hstack([points, np.ones((len(points), 1))])


def _box(size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A box centred on its origin (URDF): corner i has bit 0 → x, bit 1 → y, bit 2 → z."""
    bits = np.array([[(i >> k) & 1 for k in range(3)] for i in range(8)], dtype=float)
    faces = np.array(
        [
            [0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6],  # z low, z high
            [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],  # y low, y high
            [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5],  # x low, x high
        ]
    )  # fmt: skip
    return _homogeneous((bits - 0.5) * size), faces


def _cylinder(radius: float, length: float) -> tuple[np.ndarray, np.ndarray]:
    """A cylinder along z centred on its origin (URDF): two rings of sides, capped."""
    n = _CYLINDER_SIDES
    angle = 2 * np.pi * np.arange(n) / n
    ring = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    points = np.vstack(
        [
            np.column_stack([ring, np.full(n, -length / 2)]),
            np.column_stack([ring, np.full(n, length / 2)]),
        ]
    )
    k = np.arange(n)
    following = (k + 1) % n
    sides = np.vstack(
        [np.column_stack([k, following, k + n]), np.column_stack([following, following + n, k + n])]
    )
    fan = np.arange(1, n - 1)
    caps = np.vstack(
        [
            np.column_stack([np.zeros(n - 2, int), fan + 1, fan]),
            np.column_stack([np.full(n - 2, n), fan + n, fan + 1 + n]),
        ]
    )
    return _homogeneous(points), np.vstack([sides, caps])


def _sphere(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere around its origin: poles and rings of segments."""
    rings, segments = _SPHERE_RINGS, _SPHERE_SEGMENTS
    polar = np.pi * np.arange(1, rings) / rings
    azimuth = 2 * np.pi * np.arange(segments) / segments
    p, a = np.meshgrid(polar, azimuth, indexing="ij")
    ring_points = np.column_stack(
        [(np.sin(p) * np.cos(a)).ravel(), (np.sin(p) * np.sin(a)).ravel(), np.cos(p).ravel()]
    )
    points = radius * np.vstack([[0.0, 0.0, 1.0], ring_points, [0.0, 0.0, -1.0]])
    south = len(points) - 1
    faces = []
    for s in range(segments):
        t = (s + 1) % segments
        faces.append([0, 1 + s, 1 + t])
        for r in range(rings - 2):
            a0, a1 = 1 + r * segments + s, 1 + r * segments + t
            b0, b1 = a0 + segments, a1 + segments
            faces += [[a0, b0, a1], [a1, b0, b1]]
        last = 1 + (rings - 2) * segments
        faces.append([last + s, south, last + t])
    return _homogeneous(points), np.array(faces)


# --------------------------------------------------------------------------- the plan


@dataclass(frozen=True)
class _Motion:
    """The executed samples of a solution: servo samples, or the knots without them."""

    kind: str  # "servo" or "knots"
    t: np.ndarray  # (S,) [s]
    q: np.ndarray  # (S, 6) [m, rad]
    qd: np.ndarray  # (S, 6) [m/s, rad/s]
    phase: np.ndarray  # (S,) codes into PHASES


def _motion(solution: Solution) -> _Motion:
    servo = solution.servo
    if servo is not None and servo.omitted:
        raise ViewError(
            f"solution {_short_repr(solution.problem_name)}: the file keeps no servo samples "
            "(saved without them), only TOPP-RA's knot timing, not the executed motion; save "
            "the plan with its servo samples (mwr-opt plan --out, Solution.save(path))"
        )
    if servo is not None:
        kind, t, q, qd, phase = "servo", servo.t, servo.q, servo.qd, servo.phases()
        name = "servo."
    else:
        kind, t, q, qd, phase = "knots", solution.t, solution.q, solution.qd, solution.phase
        name = ""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise ViewError(
            f"solution {name}t: expected at least 2 samples to view, got shape {t.shape}"
        )
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ViewError(f"solution {name}t: expected finite, strictly increasing time stamps")
    arrays = []
    for label, values in (("q", q), ("qd", qd)):
        array = np.asarray(values, dtype=float)
        if array.shape != (len(t), 6) or not np.all(np.isfinite(array)):
            raise ViewError(
                f"solution {name}{label}: expected a finite ({len(t)}, 6) array "
                f"(one row of {', '.join(JOINT_NAMES)} per sample), got shape {array.shape}"
            )
        arrays.append(array)
    codes = np.asarray(phase)
    if (
        codes.shape != t.shape
        or not np.issubdtype(codes.dtype, np.integer)
        or np.any(codes < 0)
        or np.any(codes >= len(PHASES))
    ):
        raise ViewError(
            f"solution {name}phase: expected one code in 0..{len(PHASES) - 1} per sample "
            f"({', '.join(PHASES)})"
        )
    return _Motion(kind, t, arrays[0], arrays[1], codes.astype(np.int64))


def _check_geometry(solution: Solution, problem: Problem) -> None:
    """The solution's recorded TCP must be the FK of its q on ``problem``'s robot."""
    q = np.asarray(solution.q, dtype=float)
    recorded = np.asarray(solution.tcp_position, dtype=float)
    if q.ndim != 2 or q.shape[1:] != (6,) or recorded.shape != (len(q), 3):
        raise ViewError(
            f"solution q and tcp_position: expected (N, 6) and (N, 3) arrays, got {q.shape} "
            f"and {recorded.shape}"
        )
    with np.errstate(invalid="ignore", over="ignore"):
        offset = float(
            np.max(np.linalg.norm(recorded - contract_points(problem.geometry, q)["tcp"], axis=1))
        )
    if not offset <= _GEOMETRY_TOLERANCE:
        raise ViewError(
            f"the solution's TCP lies up to {offset * 1e3:.3g} mm from what the robot of "
            f"{_short_repr(problem.name)} ({_short_repr(problem.source)}) gives for its joint "
            f"path: the solution ({_short_repr(solution.problem_name)}) was planned for "
            "another robot, or the file is damaged; pass the problem it was planned for"
        )


def _evenly(count: int, most: int) -> np.ndarray:
    """Indices 0..count-1, at most ``most`` of them, evenly spread, first and last kept."""
    return np.unique(np.rint(np.linspace(0, count - 1, min(count, most))).astype(np.int64))


def _seam_lines(solution: Solution) -> np.ndarray:
    """(V, 3) the ideal seam of the weld knots, NaN rows between seams [m]."""
    ideal = np.asarray(solution.ideal_position, dtype=float)
    on_seam = np.asarray(solution.phase) == WELD
    if on_seam.shape != (len(ideal),) or not on_seam.any():
        on_seam = np.ones(len(ideal), dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on_seam.astype(int), [0]])))
    runs = [np.arange(start, stop) for start, stop in zip(edges[::2], edges[1::2], strict=True)]
    total = sum(len(run) for run in runs)
    pieces = []
    for run in runs:
        share = max(2, round(MAX_TRACE_POINTS * len(run) / total))
        pieces += [ideal[run[_evenly(len(run), share)]], np.full((1, 3), np.nan)]
    return np.concatenate(pieces[:-1])


def _speed(geometry: Any, motion: _Motion, samples: np.ndarray) -> np.ndarray:
    """(K,) the TCP speed [m/s] at ``samples``: |ΔTCP| / Δt to the next sample (the last to
    the one before it)."""
    following = np.where(samples + 1 < len(motion.t), samples + 1, samples - 1)
    tcp = contract_points(geometry, motion.q[np.concatenate([samples, following])])["tcp"]
    step = np.linalg.norm(tcp[len(samples) :] - tcp[: len(samples)], axis=1)
    return step / np.abs(motion.t[following] - motion.t[samples])


def _phase_starts(phase: np.ndarray) -> np.ndarray:
    """Indices where a run of one phase begins (the first sample included), capped."""
    starts = np.concatenate([[0], np.flatnonzero(np.diff(phase)) + 1])
    return starts[_evenly(len(starts), MAX_PHASE_MARKERS)]


def _short_text(value: str) -> str:
    """``value`` on one line, cut to ``_TITLE_CHARS``, its markup escaped (plotly's text
    takes tags such as ``<a href>``: a name in a file is shown as it is, never as markup)."""
    line = " ".join(str(value)[: 4 * _TITLE_CHARS].split())
    return html.escape(line if len(line) <= _TITLE_CHARS else line[: _TITLE_CHARS - 1] + "…")


# --------------------------------------------------------------------------- the figure


def view(
    solution: Solution,
    problem: Problem,
    *,
    colour: str = "speed",
    frames: int = DEFAULT_FRAMES,
) -> go.Figure:
    """The interactive 3D view of ``solution`` (see the module docstring) as a plotly Figure.

    problem: the problem it was planned for (its robot's geometry and velocity
    limits); colour: ``"speed"`` or ``"margin"`` (:data:`COLOURS`); frames: the
    number of animation frames, 1..:data:`MAX_FRAMES` (fewer when the plan has
    fewer samples). Shown inline by Jupyter; :func:`write_view` writes the HTML file.

    Raises:
        InputError: solution is not a Solution, or problem not a Problem.
        ViewError: an option is out of range; the solution keeps no servo samples
            (saved without them), has fewer than 2 samples or damaged ones, or was
            planned for another robot.
    """
    if not isinstance(solution, Solution):
        raise InputError(
            "solution", solution, "a mwr_opt.solution.Solution", type(solution).__name__
        )
    if not isinstance(problem, Problem):
        raise InputError("problem", problem, "a mwr_opt.problem.Problem", type(problem).__name__)
    check_view_options(frames, colour)
    motion = _motion(solution)
    _check_geometry(solution, problem)
    geometry = problem.geometry
    robot = robot_model(geometry)
    parts = _robot_parts(problem)

    chosen = np.unique(frame_samples(motion.t, int(frames)))
    poses = [robot.joint_placements(motion.q[k]) for k in chosen]
    robot_vertices = [[part.vertices(pose) for part in parts] for pose in poses]
    tcp = contract_points(geometry, motion.q[chosen])["tcp"]

    trace_samples = _evenly(len(motion.t), MAX_TRACE_POINTS)
    trace = contract_points(geometry, motion.q[trace_samples])["tcp"]
    speed = _speed(geometry, motion, trace_samples)
    limits = problem.limits
    profile = speed_profile(
        np.zeros(len(trace_samples)),
        motion.t[trace_samples],
        motion.qd[trace_samples],
        np.asarray(limits.velocity_min, dtype=float),
        np.asarray(limits.velocity_max, dtype=float),
    )
    allowed = profile.upper  # the largest factor the joint rates may be scaled by
    seam = _seam_lines(solution)

    everything = np.concatenate(
        [*(v for frame in robot_vertices for v in frame), trace, seam[np.isfinite(seam[:, 0])]]
    )
    lower, upper = everything.min(axis=0), everything.max(axis=0)
    extent = float(np.max(upper - lower))
    if not extent <= _MAX_SCENE_M:
        raise ViewError(
            f"solution: its robot and seam span {extent:.3g} m, more than the "
            f"{_MAX_SCENE_M:g} m a scene can show (a damaged position in the file?)"
        )
    pad = 0.04 * max(extent, 1e-3)
    lower, upper = lower - pad, upper + pad

    speeds_at_frames = _speed(geometry, motion, chosen)
    titles = [
        f"{_short_text(solution.problem_name)} · {_short_text(solution.strategy)}<br>"
        f"<sub>t = {motion.t[k]:.3f} s · {PHASES[motion.phase[k]]} · vehicle y = "
        f"{motion.q[k, 0]:+.4f} m · TCP {text.speed(float(v))}</sub>"
        for k, v in zip(chosen, speeds_at_frames, strict=True)
    ]

    data: list[Any] = [
        go.Mesh3d(
            x=vertices[:, 0],
            y=vertices[:, 1],
            z=vertices[:, 2],
            i=part.faces[:, 0],
            j=part.faces[:, 1],
            k=part.faces[:, 2],
            color=part.colour,
            flatshading=False,
            lighting=_LIGHTING,
            name=part.name,
            showlegend=True,
            legendgroup="robot",
            legendgrouptitle_text="robot",
            hoverinfo="name",
        )
        for part, vertices in zip(parts, robot_vertices[0], strict=True)
    ]
    data.append(
        go.Scatter3d(
            x=tcp[:1, 0],
            y=tcp[:1, 1],
            z=tcp[:1, 2],
            mode="markers",
            marker={"size": 5, "color": "black", "symbol": "circle"},
            name="TCP",
            legendgroup="robot",
            hoverinfo="name",
        )
    )
    data.append(
        go.Scatter3d(
            x=seam[:, 0],
            y=seam[:, 1],
            z=seam[:, 2],
            mode="lines",
            line={"color": "black", "width": 2},
            name="seam",
            connectgaps=False,
            hoverinfo="name",
        )
    )
    data.append(_trace(trace, speed, allowed, profile, motion, trace_samples, colour))
    data += _phase_markers(geometry, motion)

    figure = go.Figure(
        data=data,
        frames=[
            go.Frame(
                name=str(number),
                data=[
                    *(go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2]) for v in vertices),
                    go.Scatter3d(
                        x=tcp[number : number + 1, 0],
                        y=tcp[number : number + 1, 1],
                        z=tcp[number : number + 1, 2],
                    ),
                ],
                traces=list(range(len(parts) + 1)),
                layout={"title": {"text": title}},
            )
            for number, (vertices, title) in enumerate(zip(robot_vertices, titles, strict=True))
        ],
    )
    _layout(figure, lower, upper, titles[0], motion, chosen, colour)
    return figure


def _trace(
    trace: np.ndarray,
    speed: np.ndarray,
    allowed: np.ndarray,
    profile: Any,
    motion: _Motion,
    samples: np.ndarray,
    colour: str,
) -> go.Scatter3d:
    """The TCP trace coloured by speed [mm/s] or by the speed margin (log10 of allowed/actual)."""
    binding = [
        text.limit_name(int(joint), str(side)) if math.isfinite(k) else "nothing binds: at rest"
        for joint, side, k in zip(profile.joint_upper, profile.side_upper, allowed, strict=True)
    ]
    hover = [
        f"t = {motion.t[k]:.3f} s · {PHASES[motion.phase[k]]}<br>TCP {text.speed(float(v))}<br>"
        + (f"limits allow {text.times(float(a))} ({b})" if math.isfinite(a) else b)
        for k, v, a, b in zip(samples, speed, allowed, binding, strict=True)
    ]
    if colour == "speed":
        values = speed * 1e3
        top = float(values.max()) if values.max() > 0 else 1.0
        line: dict[str, Any] = {
            "color": values.tolist(),
            "cmin": 0.0,
            "cmax": top,
            "colorbar": {"title": {"text": "TCP speed<br>[mm/s]"}, "len": 0.6},
        }
    else:
        finite = allowed[np.isfinite(allowed) & (allowed > 0)]
        top_ratio = (
            max(2.0, float(np.percentile(finite, _MARGIN_PERCENTILE))) if len(finite) else 2.0
        )
        top = math.log10(top_ratio)
        with np.errstate(divide="ignore", invalid="ignore"):
            values = np.log10(np.where(np.isfinite(allowed), np.maximum(allowed, 1e-3), top_ratio))
        ticks = [k for k in _MARGIN_TICKS if k <= top_ratio]
        line = {
            "color": np.clip(values, min(0.0, float(values.min())), top).tolist(),
            "cmin": min(0.0, float(values.min())),
            "cmax": top,
            "colorbar": {
                "title": {"text": "speed margin<br>allowed / actual"},
                "tickvals": [math.log10(k) for k in ticks],
                "ticktext": [f"×{k:g}" for k in ticks],
                "len": 0.6,
            },
        }
    line.update({"colorscale": "Viridis", "width": 6, "showscale": True})
    return go.Scatter3d(
        x=trace[:, 0],
        y=trace[:, 1],
        z=trace[:, 2],
        mode="lines",
        line=line,
        name=f"TCP trace ({colour})",
        showlegend=False,  # the colour bar names it; plotly.js warns on a legend line of colours
        text=hover,
        hovertemplate="%{text}<extra></extra>",
    )


def _phase_markers(geometry: Any, motion: _Motion) -> list[go.Scatter3d]:
    """One trace per phase present: a marker where each of its runs begins."""
    starts = _phase_starts(motion.phase)
    tcp = contract_points(geometry, motion.q[starts])["tcp"]
    markers = []
    for code, name in enumerate(PHASES):
        mine = motion.phase[starts] == code
        if not mine.any():
            continue
        markers.append(
            go.Scatter3d(
                x=tcp[mine, 0],
                y=tcp[mine, 1],
                z=tcp[mine, 2],
                mode="markers",
                marker={"size": 5, "color": PHASE_COLOURS[name], "symbol": "diamond"},
                name=name,
                legendgroup="phases",
                legendgrouptitle_text="phase starts",
                text=[f"{name} from t = {motion.t[k]:.3f} s" for k in starts[mine]],
                hovertemplate="%{text}<extra></extra>",
            )
        )
    return markers


def _layout(
    figure: go.Figure,
    lower: np.ndarray,
    upper: np.ndarray,
    title: str,
    motion: _Motion,
    chosen: np.ndarray,
    colour: str,
) -> None:
    span = upper - lower
    ratio = span / float(span.max())
    axes = {
        f"{name}axis": {"range": [float(lower[i]), float(upper[i])], "title": f"{name} [m]"}
        for i, name in enumerate("xyz")
    }
    steps = [
        {
            "method": "animate",
            "label": f"{motion.t[k]:.2f}",
            "args": [
                [str(number)],
                {
                    "mode": "immediate",
                    "frame": {"duration": 0, "redraw": True},
                    "transition": {"duration": 0},
                },
            ],
        }
        for number, k in enumerate(chosen)
    ]
    figure.update_layout(
        title={"text": title, "x": 0.02},
        height=720,
        margin={"l": 0, "r": 0, "t": 70, "b": 0},
        scene={
            **axes,
            "aspectmode": "manual",
            "aspectratio": {name: float(ratio[i]) for i, name in enumerate("xyz")},
            "camera": {"eye": {"x": 1.4, "y": -1.6, "z": 0.9}},
        },
        legend={
            "x": 0.0,
            "y": 0.92,
            "bgcolor": "rgba(255,255,255,0.7)",
            "groupclick": "toggleitem",
        },
        sliders=[
            {
                "active": 0,
                "steps": steps,
                "currentvalue": {"prefix": "t = ", "suffix": " s"},
                "x": 0.12,
                "len": 0.86,
                "y": 0.02,
                "pad": {"t": 10, "b": 10},
            }
        ],
        updatemenus=[
            {
                "type": "buttons",
                "direction": "left",
                "x": 0.0,
                "y": 0.02,
                "xanchor": "left",
                "yanchor": "bottom",
                "pad": {"t": 10, "b": 10},
                "buttons": [
                    {
                        "label": "Play",
                        "method": "animate",
                        "args": [
                            None,
                            {
                                "frame": {"duration": FRAME_DURATION_MS, "redraw": True},
                                "fromcurrent": True,
                                "transition": {"duration": 0},
                            },
                        ],
                    },
                    {
                        "label": "Pause",
                        "method": "animate",
                        "args": [
                            [None],
                            {
                                "mode": "immediate",
                                "frame": {"duration": 0, "redraw": False},
                                "transition": {"duration": 0},
                            },
                        ],
                    },
                ],
            }
        ],
        meta={"samples": [int(k) for k in chosen], "kind": motion.kind, "colour": colour},
    )


# --------------------------------------------------------------------------- the file


def view_html(figure: go.Figure) -> str:
    """The HTML page of ``figure``: one file, plotly.js embedded, nothing fetched from a network.

    Raises:
        InputError: figure is not a plotly Figure.
    """
    if not isinstance(figure, go.Figure):
        raise InputError("figure", figure, "a plotly.graph_objects.Figure", type(figure).__name__)
    return pio.to_html(
        figure,
        include_plotlyjs=True,
        include_mathjax=False,
        full_html=True,
        div_id=DIV_ID,
        auto_play=False,
        config={"displaylogo": False, "responsive": True},
    )


def write_view(
    solution: Solution,
    problem: Problem,
    path: str | Path,
    *,
    colour: str = "speed",
    frames: int = DEFAULT_FRAMES,
) -> Path:
    """Write the view of ``solution`` (:func:`view`) to the HTML file ``path``; return it.

    The page is self-contained (:func:`view_html`). It goes to a temporary file in the
    same folder and replaces ``path`` only when complete.

    Raises:
        InputError: solution, problem or path is not of its type.
        ViewError: the suffix is not ``.html``, the folder does not exist, an option
            is out of range, the solution cannot be viewed (see :func:`view`), or the
            file cannot be written.
    """
    path = check_view_path(path)
    page = view_html(view(solution, problem, colour=colour, frames=frames)).encode("utf-8")

    def write(handle: BinaryIO) -> None:
        handle.write(page)

    try:
        atomic_write(path, write)
    except OSError as error:
        raise ViewError(f"{path}: cannot write the view ({error.strerror or error})") from error
    return path
