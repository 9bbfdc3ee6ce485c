"""Seams as welders give them, the torch relative to the seam, and how to find the start.

The ``[seam]`` table of a problem file describes a seam either in the paper's
form (``velocity`` with ``duration`` or ``length``, from the TCP of ``start.q``:
a :class:`~mwr_opt.problem.Seam`) or by its geometry (a :class:`SeamShape`):

- ``kind = "line"``: ``start``, ``end`` [m];
- ``kind = "arc"``: ``start``, ``via``, ``end`` [m] (the circle through them);
- ``kind = "polyline"``: ``vertices`` [m] (at least 2), ``blend_radius`` [m]
  (each corner becomes the circular arc of that radius tangent to both segments);
- ``kind = "points"``: measured points, ``file`` (a CSV of ``x,y,z`` rows [m],
  relative to the problem file) or ``points`` inline, smoothly fitted within
  ``fit_tolerance`` [m];

each with the weld ``speed`` [m/s] and the ``normal``: the reference direction
from the joint toward the torch side (a vector, default +z; for an arc also
``"outward"`` or ``"inward"``, radial in its plane). The ``[torch]`` table
(:class:`Torch`) gives the torch's travel and work angles relative to the seam
frame, or ``orientation = "hold"``; the ``[start]`` table's options
(:class:`StartOptions`) say which IK branch finds the start when ``start.q`` is
left out. docs/design.md ("The seam path") has the frame and the formulas.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mwr_opt.curves import (
    ArcCurve,
    Curve,
    CurveError,
    LineCurve,
    PointsCurve,
    PolylineCurve,
)
from mwr_opt.files import FileProblem, regular_file_size
from mwr_opt.problem_values import (
    PROVENANCE,
    ValueEquality,
    choice,
    fail,
    frozen_array,
    number,
    required,
    table_of,
    vector,
)

__all__ = [
    "BRANCHES",
    "ELBOWS",
    "ORIENTATIONS",
    "SEAM_KINDS",
    "SeamShape",
    "StartOptions",
    "Torch",
    "build_curve",
    "seam_curve",
]

SEAM_KINDS = ("line", "arc", "polyline", "points")
ORIENTATIONS = ("seam", "hold")
ELBOWS = ("up", "down")
BRANCHES = ("auto", "azimuth", "opposite")
NORMAL_WORDS = ("outward", "inward")

NORMAL_CLEARANCE = math.radians(5.0)
"""Least angle between the normal and the seam's tangent with ``orientation = "seam"``."""

MAX_POINTS_BYTES = 20_000_000
"""Largest CSV of measured points read [bytes]."""

SHAPE_KEYS = (
    "kind",
    "speed",
    "start",
    "end",
    "via",
    "vertices",
    "blend_radius",
    "file",
    "points",
    "fit_tolerance",
    "normal",
)
TORCH_KEYS = (
    "orientation",
    "travel_angle",
    "work_angle",
    "travel_angle_tolerance",
    "work_angle_tolerance",
    "max_angle_rate",
)
START_OPTION_KEYS = ("elbow", "theta1_branch", "theta5", "vehicle_y")


def _up() -> np.ndarray:
    return frozen_array((0.0, 0.0, 1.0), (3,))


@dataclass(frozen=True, eq=False)
class SeamShape(ValueEquality):
    """A seam given by its geometry (see the module docstring); lengths in [m].

    kind: one of :data:`SEAM_KINDS`; speed: the weld (travel) speed along the seam
    [m/s]; length: the seam's arc length [m] (from the geometry); start, end, via:
    (3,) points; vertices: (M, 3); blend_radius; points: (M, 3) measured points
    (from ``file``, kept as given for provenance: two shapes with the same points are
    equal whatever file they came from); fit_tolerance; normal: (3,) unit
    vector, or "outward"/"inward" for an arc.
    """

    kind: str
    speed: float
    length: float
    start: np.ndarray | None = None
    end: np.ndarray | None = None
    via: np.ndarray | None = None
    vertices: np.ndarray | None = None
    blend_radius: float = 0.0
    points: np.ndarray | None = None
    file: str | None = field(default=None, metadata=PROVENANCE)
    fit_tolerance: float = 2e-4
    normal: np.ndarray | str = field(default_factory=_up)

    @property
    def duration(self) -> float:
        """The weld's duration at ``speed`` [s], ramps aside."""
        return self.length / self.speed


@dataclass(frozen=True)
class Torch:
    """The torch relative to the seam (angles [rad], ``max_angle_rate`` [rad/m]).

    orientation: "seam" (the torch direction d(s) from the angles, its roll free,
    θ5 kept) or "hold" (the start's tool orientation kept, the paper's);
    travel_angle α: + push (the tip ahead along the travel direction), − drag;
    work_angle β: + tips the torch toward +y_s; *_tolerance: how far the optimal
    strategy may vary each angle; max_angle_rate: how fast it may vary them.
    """

    orientation: str = "hold"
    travel_angle: float = 0.0
    work_angle: float = 0.0
    travel_angle_tolerance: float = 0.0
    work_angle_tolerance: float = 0.0
    max_angle_rate: float = 2.0


@dataclass(frozen=True)
class StartOptions:
    """How the start is found when ``start.q`` is left out.

    elbow: "up" (θ3 > 0, as the paper's start) or "down" (θ3 < 0); theta1_branch:
    "azimuth" (θ1 at the azimuth of the torch's lean, the horizontal direction
    from its tip toward the wrist, sin φ > 0), "opposite" (that + π, sin φ < 0)
    or "auto" (the one with the larger Eq. 4 margin along the seam); theta5: the
    roll [rad] kept with ``orientation = "seam"``; vehicle_y: the vehicle's
    position [m] where the torch leaves it free (a vertical torch), else None
    (the vehicle beside the seam start).
    """

    elbow: str = "up"
    theta1_branch: str = "auto"
    theta5: float = 0.0
    vehicle_y: float | None = None


def build_curve(
    kind: str,
    *,
    start: np.ndarray | None = None,
    end: np.ndarray | None = None,
    via: np.ndarray | None = None,
    vertices: np.ndarray | None = None,
    blend_radius: float = 0.0,
    points: np.ndarray | None = None,
    fit_tolerance: float = 2e-4,
) -> Curve:
    """The curve of a seam of ``kind`` from its geometry (:mod:`mwr_opt.curves`).

    Raises:
        CurveError: the geometry makes no seam (what and where).
    """
    if kind == "line":
        return LineCurve(start, end)
    if kind == "arc":
        return ArcCurve(start, via, end)
    if kind == "polyline":
        return PolylineCurve(vertices, blend_radius)
    return PointsCurve(points, fit_tolerance)


def seam_curve(shape: SeamShape) -> Curve:
    """The curve of ``shape`` (:mod:`mwr_opt.curves`)."""
    return build_curve(
        shape.kind,
        start=shape.start,
        end=shape.end,
        via=shape.via,
        vertices=shape.vertices,
        blend_radius=shape.blend_radius,
        points=shape.points,
        fit_tolerance=shape.fit_tolerance,
    )


# --------------------------------------------------------------------------- loading


def load_shape(
    table: Mapping[str, Any], source: str, orientation: str, prefix: str = "seam"
) -> SeamShape:
    """[seam] of a seam given by its geometry; ProblemError names the entry.

    orientation: the torch's (the normal must then not run along the seam).
    """
    kind = choice(
        required(table, "kind", prefix, source, "a seam kind"), f"{prefix}.kind", source, SEAM_KINDS
    )
    allowed = {
        "line": ("start", "end"),
        "arc": ("start", "via", "end"),
        "polyline": ("vertices", "blend_radius"),
        "points": ("file", "points", "fit_tolerance"),
    }[kind]
    for key in (
        "start",
        "end",
        "via",
        "vertices",
        "blend_radius",
        "file",
        "points",
        "fit_tolerance",
    ):
        if key in table and key not in allowed:
            raise fail(
                source,
                f"{prefix}.{key}",
                table[key],
                f"no {key} for a {kind} seam (it takes {', '.join(allowed)})",
            )
    speed = number(
        required(table, "speed", prefix, source, "the weld speed [m/s]"),
        f"{prefix}.speed",
        source,
        positive=True,
        unit="[m/s]",
    )
    values: dict[str, Any] = {"kind": kind, "speed": speed}
    for key in ("start", "end", "via"):
        if key in allowed:
            point = vector(
                required(table, key, prefix, source, "3 numbers [m]"),
                f"{prefix}.{key}",
                source,
                3,
                unit="[m]",
            )
            values[key] = frozen_array(point, (3,))
    if kind == "polyline":
        values["vertices"] = _points(
            required(table, "vertices", prefix, source, "at least 2 vertices [m]"),
            f"{prefix}.vertices",
            source,
        )
        if "blend_radius" in table:
            values["blend_radius"] = number(
                table["blend_radius"], f"{prefix}.blend_radius", source, unit="[m]"
            )
    if kind == "points":
        values.update(_measured(table, source, prefix))
    values["normal"] = _normal(table, kind, source, prefix)
    try:
        curve = build_curve(
            kind,
            **{key: values.get(key) for key in ("start", "end", "via", "vertices", "points")},
            blend_radius=values.get("blend_radius", 0.0),
            fit_tolerance=values.get("fit_tolerance", 2e-4),
        )
    except CurveError as error:
        name = {"line": "end", "arc": "via", "polyline": "vertices"}.get(
            kind, "file" if "file" in table else "points"
        )
        key = f"{prefix}.{name}"
        if error.index is not None and kind in ("polyline", "points"):
            key = f"{key}[{error.index}]" if name != "file" else key
        raise fail(source, key, table.get(name), str(error)) from None
    if orientation == "seam":
        _check_normal(curve, values["normal"], source, prefix)
    return SeamShape(length=float(curve.length), **values)


def _points(value: object, key: str, source: str) -> np.ndarray:
    """(M, 3) points [m], M >= 2."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, list | tuple) or len(value) < 2:
        raise fail(source, key, value, "a list of at least 2 points [x, y, z] [m]")
    rows = [
        vector(row, f"{key}[{index}]", source, 3, unit="[m]") for index, row in enumerate(value)
    ]
    return frozen_array(rows, (len(rows), 3))


def _measured(table: Mapping[str, Any], source: str, prefix: str) -> dict[str, Any]:
    """``file`` (a CSV of x,y,z rows [m], relative to the problem file) or ``points`` inline."""
    if "file" in table and "points" in table:
        raise fail(source, f"{prefix}.points", table["points"], "either a file or points, not both")
    values: dict[str, Any] = {}
    if "fit_tolerance" in table:
        values["fit_tolerance"] = number(
            table["fit_tolerance"], f"{prefix}.fit_tolerance", source, positive=True, unit="[m]"
        )
    if "points" in table:
        values["points"] = _points(table["points"], f"{prefix}.points", source)
        return values
    name = required(table, "file", prefix, source, "a CSV file of measured x,y,z rows [m]")
    if not isinstance(name, str) or not name.strip():
        raise fail(source, f"{prefix}.file", name, "a CSV file name (relative to the problem file)")
    values["file"] = name
    values["points"] = _read_csv(name, source, prefix)
    return values


def _read_csv(name: str, source: str, prefix: str) -> np.ndarray:
    """The measured points of the CSV ``name`` (relative to the problem file ``source``)."""
    folder = Path(source).parent if not source.startswith("<") else Path.cwd()
    path = Path(name) if os.path.isabs(name) else folder / name
    try:
        regular_file_size(path, MAX_POINTS_BYTES)
        with open(path, encoding="utf-8") as stream:
            text = stream.read()
    except FileNotFoundError:
        raise fail(
            source, f"{prefix}.file", name, f"an existing CSV file (looked for {path})"
        ) from None
    except (FileProblem, OSError, UnicodeDecodeError) as error:
        raise fail(
            source, f"{prefix}.file", name, f"a readable CSV file of x,y,z rows ({error})"
        ) from None
    rows: list[list[float]] = []
    header_seen = False
    for number_, line in enumerate(text.splitlines(), start=1):
        cells = [cell.strip() for cell in line.split(",")]
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            row = [float(cell) for cell in cells]
        except ValueError:
            if not rows and not header_seen:
                header_seen = True
                continue  # a header line (x,y,z) before the first row
            raise fail(
                source, f"{prefix}.file", name, f"x,y,z numbers on line {number_}: {line[:80]!r}"
            ) from None
        if len(row) != 3 or not all(math.isfinite(value) for value in row):
            raise fail(
                source,
                f"{prefix}.file",
                name,
                f"3 finite numbers x,y,z [m] on line {number_}: {line[:80]!r}",
            )
        rows.append(row)
    if len(rows) < 2:
        raise fail(source, f"{prefix}.file", name, f"at least 2 points (it has {len(rows)})")
    return frozen_array(rows, (len(rows), 3))


def _normal(table: Mapping[str, Any], kind: str, source: str, prefix: str) -> np.ndarray | str:
    """``normal``: a non-zero vector (normalised), or "outward"/"inward" for an arc."""
    if "normal" not in table:
        return _up()
    value = table["normal"]
    if isinstance(value, str):
        if kind != "arc" or value not in NORMAL_WORDS:
            words = " or 'outward'/'inward' (an arc's radial direction)" if kind == "arc" else ""
            raise fail(source, f"{prefix}.normal", value, f"3 numbers, a direction{words}")
        return value
    direction = np.array(vector(value, f"{prefix}.normal", source, 3, unit="(a direction)"))
    size = float(np.linalg.norm(direction))
    if not size > 1e-9:
        raise fail(source, f"{prefix}.normal", list(direction), "a non-zero direction")
    return frozen_array(direction / size, (3,))


def _check_normal(curve: Curve, normal: np.ndarray | str, source: str, prefix: str) -> None:
    """A normal within NORMAL_CLEARANCE of the tangent leaves no seam frame: name the place."""
    if isinstance(normal, str):
        return  # radial: perpendicular to an arc's tangent everywhere
    s = np.linspace(0.0, curve.length, 2001)
    along = np.abs(curve.tangent(s) @ normal)
    k = int(np.argmax(along))
    if along[k] > math.cos(NORMAL_CLEARANCE):
        angle = math.degrees(math.acos(min(1.0, float(along[k]))))
        raise fail(
            source,
            f"{prefix}.normal",
            normal.tolist(),
            f"a normal at least 5° from the seam's tangent; it is {angle:.3g}° from it at "
            f"{curve.where(float(s[k]))} (give the plate's normal, or for a fillet the bisector)",
        )


def load_torch(
    table: Mapping[str, Any] | None,
    source: str,
    default: str,
    prefix: str = "torch",
    base: Torch | None = None,
) -> Torch:
    """[torch] (optional); ``default``: the orientation when the table leaves it out;
    ``base``: the file's torch for a seam of ``[[seams]]`` (its table overrides entries)."""
    if table is None:
        return Torch(orientation=default) if base is None else base
    table = table_of(table, prefix, source, TORCH_KEYS)
    values: dict[str, Any] = {"orientation": default}
    if base is not None:
        values = {key: getattr(base, key) for key in TORCH_KEYS}
    if "orientation" in table:
        values["orientation"] = choice(
            table["orientation"], f"{prefix}.orientation", source, ORIENTATIONS
        )
    for key in TORCH_KEYS[1:]:
        if key in table:
            values[key] = number(table[key], f"{prefix}.{key}", source, unit=_TORCH_UNITS[key])
    torch = Torch(**values)
    if torch.orientation == "hold" and any(
        getattr(torch, key) != getattr(Torch(), key) for key in TORCH_KEYS[1:]
    ):
        key = next(k for k in TORCH_KEYS[1:] if getattr(torch, k) != getattr(Torch(), k))
        raise fail(
            source,
            f"{prefix}.{key}",
            getattr(torch, key),
            "no torch angles with orientation = 'hold' (the start's orientation is kept); "
            "set torch.orientation = 'seam' to weld at these angles",
        )
    return torch


_TORCH_UNITS = {
    "travel_angle": "[rad]",
    "work_angle": "[rad]",
    "travel_angle_tolerance": "[rad]",
    "work_angle_tolerance": "[rad]",
    "max_angle_rate": "[rad/m]",
}


def load_start_options(table: Mapping[str, Any], source: str) -> StartOptions:
    """The options of [start] (elbow, theta1_branch, theta5, vehicle_y)."""
    values: dict[str, Any] = {}
    if "elbow" in table:
        values["elbow"] = choice(table["elbow"], "start.elbow", source, ELBOWS)
    if "theta1_branch" in table:
        values["theta1_branch"] = choice(
            table["theta1_branch"], "start.theta1_branch", source, BRANCHES
        )
    if "theta5" in table:
        values["theta5"] = number(table["theta5"], "start.theta5", source, unit="[rad]")
    if "vehicle_y" in table:
        values["vehicle_y"] = number(table["vehicle_y"], "start.vehicle_y", source, unit="[m]")
    return StartOptions(**values)


# --------------------------------------------------------------------------- back to a mapping


def shape_mapping(shape: SeamShape) -> dict[str, Any]:
    """[seam] of ``shape`` as plain values (the measured points inline)."""
    data: dict[str, Any] = {"kind": shape.kind, "speed": shape.speed}
    for key in ("start", "end", "via", "vertices", "points"):
        value = getattr(shape, key)
        if value is not None:
            data[key] = np.asarray(value).tolist()
    if shape.kind == "polyline":
        data["blend_radius"] = shape.blend_radius
    if shape.kind == "points":
        data["fit_tolerance"] = shape.fit_tolerance
    normal = shape.normal
    data["normal"] = normal if isinstance(normal, str) else np.asarray(normal).tolist()
    return data


def torch_mapping(torch: Torch) -> dict[str, Any]:
    """[torch] as plain values."""
    return {key: getattr(torch, key) for key in TORCH_KEYS}


def start_options_mapping(options: StartOptions) -> dict[str, Any]:
    """The options of [start] that differ from their defaults, as plain values."""
    default = StartOptions()
    return {
        key: getattr(options, key)
        for key in START_OPTION_KEYS
        if getattr(options, key) != getattr(default, key)
    }
