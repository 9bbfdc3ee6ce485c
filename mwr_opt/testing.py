"""Regression tests on solutions: what differs from a golden solution, where, and by how much.

:func:`compare_solutions` lists the differences between a solution and a
golden one as :class:`Difference` objects; :func:`assert_solution_close`
raises :class:`SolutionMismatch` (an ``AssertionError``) with one readable
line per differing quantity: its name, the worst sample, its time, the joint
(y, theta1..theta5) or axis, the actual and golden values and the difference.
``mwr-opt compare A B`` and the pytest fixture ``golden_solution`` use them.

What is compared, and how:

- exactly: problem name, strategy, status, message, the number of samples,
  phases, which samples used the IK, the IK corrections' samples, the NLP's
  binding joints, ``stats.ik_calls``, the servo sample count;
- within absolute tolerances: time stamps (``atol_time`` [s]), q and the TCP
  angles (``atol_q`` [m, rad], TCP angles modulo 2π), q̇ (``atol_qd``), q̈
  (``atol_qdd``), TCP and ideal positions, errors and correction jumps
  (``atol_position`` [m]);
- within ``rtol_stats`` (relative, plus the quantity's absolute tolerance):
  the summary stats, the NLP's speed margins and the numbers in
  ``metadata["pipeline"]``; compute times are never compared, nor the NLP's
  iteration count (it changes with solver round-off while the answer does not);
- with ``check_metadata``: ``problem_hash`` ("the problem changed") and
  ``solver_settings`` (the planner settings), when both files have them.

The default tolerances are a margin over floating-point noise and far below
real changes; docs/regression.md gives the measurements behind them.
Importing this module is cheap (numpy only); solutions are loaded on use.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mwr_opt.coordinates import JOINT_NAMES, JOINT_UNITS
from mwr_opt.errors import InputError

if TYPE_CHECKING:  # importing mwr_opt.solution loads Pinocchio: only when comparing
    from mwr_opt.solution import Solution

__all__ = [
    "ATOL_POSITION",
    "ATOL_Q",
    "ATOL_QD",
    "ATOL_QDD",
    "ATOL_TIME",
    "RTOL_STATS",
    "Difference",
    "SolutionMismatch",
    "assert_solution_close",
    "compare_solutions",
    "format_differences",
]

ATOL_POSITION = 1e-9
"""Default tolerance of TCP positions, tracking errors and correction jumps [m]."""

ATOL_Q = 1e-7
"""Default tolerance of q and of the TCP angles [m for y, rad for θ1..θ5]."""

ATOL_QD = 1e-8
"""Default tolerance of q̇ [m/s, rad/s]."""

ATOL_QDD = 1e-6
"""Default tolerance of q̈ [m/s², rad/s²]."""

ATOL_TIME = 1e-8
"""Default tolerance of time stamps and durations [s]."""

RTOL_STATS = 1e-6
"""Default relative tolerance of summary numbers (stats, NLP margins, pipeline metadata)."""


AXES = ("x", "y", "z")
ANGLES = ("alpha", "beta", "gamma")


@dataclass(frozen=True)
class Difference:
    """One quantity that differs between a solution and its golden.

    quantity: e.g. ``"q"``, ``"status"``, ``"samples"``, ``"stats.ik_calls"``,
    ``"problem_hash"``, ``"solver_settings.step"``; text: the readable line.
    For arrays: sample (the worst index; a servo sample, a correction or an
    NLP segment for those arrays), time [s] of that sample (golden's), the
    component (joint or axis), the values, the difference (actual − golden),
    the tolerance it exceeds, and count: how many samples exceed it.
    """

    quantity: str
    text: str
    sample: int | None = None
    time: float | None = None
    component: str | None = None
    actual: Any = None
    golden: Any = None
    difference: float | None = None
    tolerance: float | None = None
    count: int | None = None

    def __str__(self) -> str:
        return self.text

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready data (NaN-free; numpy values as Python numbers)."""
        return {name: _plain(value) for name, value in vars(self).items()}


class SolutionMismatch(AssertionError):
    """A solution differs from its golden; ``differences`` lists what, where and by how much."""

    def __init__(
        self,
        differences: Sequence[Difference],
        title: str = "solution",
        golden: str | Path | None = None,
        hint: str = "",
    ) -> None:
        self.differences = list(differences)
        text = format_differences(self.differences, title, golden)
        super().__init__(f"{text}\n{hint}" if hint else text)


@dataclass(frozen=True)
class _Tolerances:
    position: float
    q: float
    qd: float
    qdd: float
    time: float
    stats: float


def compare_solutions(
    actual: Solution | str | Path,
    golden: Solution | str | Path,
    *,
    atol_position: float = ATOL_POSITION,
    atol_q: float = ATOL_Q,
    atol_qd: float = ATOL_QD,
    atol_qdd: float = ATOL_QDD,
    atol_time: float = ATOL_TIME,
    rtol_stats: float = RTOL_STATS,
    check_metadata: bool = True,
) -> list[Difference]:
    """The differences of ``actual`` from ``golden`` (solutions or solution files); [] if none.

    atol_position [m], atol_q [m, rad], atol_qd [m/s, rad/s], atol_qdd
    [m/s², rad/s²], atol_time [s]: absolute tolerances; rtol_stats: relative
    tolerance of the summary numbers; check_metadata: also compare
    ``problem_hash`` and ``solver_settings``. See the module docstring.

    Raises:
        SolutionError: a file is unreadable or invalid.
        InputError: (a ValueError) a tolerance is not a finite number >= 0.
    """
    given = {
        "atol_position": atol_position,
        "atol_q": atol_q,
        "atol_qd": atol_qd,
        "atol_qdd": atol_qdd,
        "atol_time": atol_time,
        "rtol_stats": rtol_stats,
    }
    for name, value in given.items():
        if isinstance(value, bool) or not (
            isinstance(value, int | float) and math.isfinite(value) and value >= 0
        ):
            raise InputError(name, value, "a finite number >= 0")
    tolerances = _Tolerances(*(float(value) for value in given.values()))
    a, g = _solution(actual), _solution(golden)
    found: list[Difference] = []
    if check_metadata:
        found += _metadata_differences(a, g)
    found += _header_differences(a, g)
    found += _sample_differences(a, g, tolerances)
    found += _part_differences(a, g, tolerances)
    found += _stats_differences(a, g, tolerances)
    return found


def assert_solution_close(
    actual: Solution | str | Path,
    golden: Solution | str | Path,
    *,
    atol_position: float = ATOL_POSITION,
    atol_q: float = ATOL_Q,
    atol_qd: float = ATOL_QD,
    atol_qdd: float = ATOL_QDD,
    atol_time: float = ATOL_TIME,
    rtol_stats: float = RTOL_STATS,
    check_metadata: bool = True,
) -> None:
    """Raise :class:`SolutionMismatch` listing every difference of ``actual`` from ``golden``.

    Same arguments as :func:`compare_solutions`.
    """
    a, g = _solution(actual), _solution(golden)
    differences = compare_solutions(
        a,
        g,
        atol_position=atol_position,
        atol_q=atol_q,
        atol_qd=atol_qd,
        atol_qdd=atol_qdd,
        atol_time=atol_time,
        rtol_stats=rtol_stats,
        check_metadata=check_metadata,
    )
    if differences:
        title = f"solution {a.problem_name!r} ({a.strategy})"
        if isinstance(actual, str | Path):
            title += f" in {actual}"
        raise SolutionMismatch(
            differences, title, golden if isinstance(golden, str | Path) else None
        )


def format_differences(
    differences: Sequence[Difference], title: str = "solution", golden: str | Path | None = None
) -> str:
    """``"<title> differs from the golden [<golden>] in N quantities:"`` and one line per
    difference, or ``"<title>: equal"``."""
    if not differences:
        return f"{title}: equal"
    count = len(differences)
    against = f"the golden solution {golden}" if golden is not None else "the golden"
    lines = [f"{title} differs from {against} in {count} quantit{'y' if count == 1 else 'ies'}:"]
    lines += [f"  - {difference.text}" for difference in differences]
    return "\n".join(lines)


# --------------------------------------------------------------------------- header, metadata


def _solution(value: Solution | str | Path) -> Solution:
    from mwr_opt.solution import Solution, load_solution

    return value if isinstance(value, Solution) else load_solution(value)


def _metadata_differences(a: Solution, g: Solution) -> list[Difference]:
    found = []
    actual_hash, golden_hash = a.metadata.get("problem_hash"), g.metadata.get("problem_hash")
    if actual_hash is not None and golden_hash is not None and actual_hash != golden_hash:
        found.append(
            Difference(
                "problem_hash",
                f"the problem changed: problem_hash actual {str(actual_hash)[:12]}… vs golden "
                f"{str(golden_hash)[:12]}… (geometry, limits, start, seam or planner settings "
                "differ from those the golden was planned with)",
                actual=actual_hash,
                golden=golden_hash,
            )
        )
    actual_settings = a.metadata.get("solver_settings")
    golden_settings = g.metadata.get("solver_settings")
    if isinstance(actual_settings, dict) and isinstance(golden_settings, dict):
        from mwr_opt.fingerprint import LATER_FIELDS, default_settings

        flat_a, flat_g = _flatten(actual_settings), _flatten(golden_settings)
        defaults = _flatten(default_settings())
        later = [p.removeprefix("planner.") for p in LATER_FIELDS if p.startswith("planner.")]
        for key in later:
            for flat in (flat_a, flat_g):  # a file from before the field: its default
                flat.setdefault(key, defaults[key])
        for key in sorted(flat_a.keys() | flat_g.keys()):
            if flat_a.get(key) != flat_g.get(key):
                found.append(_value_difference(f"solver_settings.{key}", flat_a, flat_g, key))
    return found


def _header_differences(a: Solution, g: Solution) -> list[Difference]:
    found = []
    for name in ("problem_name", "strategy", "status", "message"):
        actual, golden = getattr(a, name), getattr(g, name)
        if actual != golden:
            shown_a = getattr(actual, "value", actual)
            shown_g = getattr(golden, "value", golden)
            text = f"{name}: actual {shown_a!r} vs golden {shown_g!r}"
            found.append(Difference(name, text, actual=shown_a, golden=shown_g))
    if len(a.t) != len(g.t):
        common = min(len(a.t), len(g.t))
        found.append(
            Difference(
                "samples",
                f"samples: actual {len(a.t)} (t = {a.t[0]:.9g} .. {a.t[-1]:.9g} s) vs golden "
                f"{len(g.t)} (t = {g.t[0]:.9g} .. {g.t[-1]:.9g} s); the samples are compared "
                f"over the first {common}",
                actual=len(a.t),
                golden=len(g.t),
            )
        )
    return found


# --------------------------------------------------------------------------- arrays


def _metres(component: str) -> str:
    return "m"


def _seconds(component: str) -> str:
    return "s"


def _radians(component: str) -> str:
    return "rad"


def _no_unit(component: str) -> str:
    return ""


def _units(base: str) -> Callable[[str], str]:
    """The unit of each joint for a rate ``base`` ("" for q, "/s", "/s²")."""
    units = dict(zip(JOINT_NAMES, JOINT_UNITS, strict=True))
    return lambda component: units[component] + base


_SAMPLE_ARRAYS: tuple[tuple[str, str, tuple[str, ...] | None, Callable[[str], str], bool], ...] = (
    # name, tolerance, components, unit of a component, compared modulo 2π
    ("t", "time", None, _seconds, False),
    ("q", "q", JOINT_NAMES, _units(""), False),
    ("qd", "qd", JOINT_NAMES, _units("/s"), False),
    ("qdd", "qdd", JOINT_NAMES, _units("/s²"), False),
    ("tcp_position", "position", AXES, _metres, False),
    ("ideal_position", "position", AXES, _metres, False),
    ("tcp_angles", "q", ANGLES, _radians, True),
    ("position_error", "position", None, _metres, False),
    ("orientation_error", "q", None, _radians, False),
)


def _sample_differences(a: Solution, g: Solution, tol: _Tolerances) -> list[Difference]:
    common = min(len(a.t), len(g.t))

    def where(k: int) -> tuple[str, float]:
        return _at_time(f"sample {k}", a.t, g.t, k, tol.time), float(g.t[k])

    found = []
    for name, kind, components, unit, wrap in _SAMPLE_ARRAYS:
        found += _array_difference(
            name,
            getattr(a, name)[:common],
            getattr(g, name)[:common],
            getattr(tol, kind),
            f"atol_{kind}",
            components,
            unit,
            where,
            wrap=wrap,
        )
    for name in ("phase", "ik_used"):
        found += _exact_difference(
            name, getattr(a, name)[:common], getattr(g, name)[:common], where
        )
    return found


def _array_difference(
    name: str,
    actual: np.ndarray,
    golden: np.ndarray,
    tolerance: float,
    tolerance_name: str,
    components: tuple[str, ...] | None,
    unit: Callable[[str], str],
    where: Callable[[int], tuple[str, float | None]],
    *,
    wrap: bool = False,
    relative: bool = False,
) -> list[Difference]:
    """One Difference naming the worst entry, if any entry of the two arrays exceeds ``tolerance``.

    relative: the tolerance is ``tolerance · max(1, |golden|)`` (dimensionless numbers).
    """
    if len(actual) == 0 or len(golden) == 0:
        return []
    delta = actual.astype(float) - golden.astype(float)
    if wrap:
        delta = (delta + math.pi) % (2 * math.pi) - math.pi
    allowed = tolerance * np.maximum(1.0, np.abs(golden)) if relative else tolerance
    excess = np.abs(delta) - allowed
    if not np.any(excess > 0):
        return []
    flat = int(np.argmax(np.abs(delta) * (excess > 0)))
    index = np.unravel_index(flat, delta.shape)
    k = int(index[0])
    component = components[int(index[1])] if components is not None else None
    off = excess > 0
    samples = int(np.count_nonzero(off.any(axis=1) if off.ndim > 1 else off))
    location, time = where(k)
    text = (
        f"{name}: {samples} of {len(delta)} differ by more than {tolerance_name} = "
        f"{tolerance:.3g}{' (relative)' if relative else ''}; worst at {location}"
    )
    others: list[str] = []
    if components is not None and component is not None:
        text += f", {component}"
        columns = np.flatnonzero(off.any(axis=0))
        others = [components[j] for j in columns if components[j] != component]
    value_unit = unit(component or "")
    a_value, g_value, d_value = float(actual[index]), float(golden[index]), float(delta[index])
    text += (
        f": actual {a_value:.12g} vs golden {g_value:.12g}, difference {d_value:+.3g} "
        f"{value_unit}".rstrip()
    )
    if others:
        text += f" (also off: {', '.join(others)})"
    return [
        Difference(
            name,
            text,
            sample=k,
            time=time,
            component=component,
            actual=a_value,
            golden=g_value,
            difference=d_value,
            tolerance=tolerance,
            count=samples,
        )
    ]


def _exact_difference(
    name: str,
    actual: np.ndarray,
    golden: np.ndarray,
    where: Callable[[int], tuple[str, float | None]],
    describe: Callable[[Any], str] = repr,
) -> list[Difference]:
    """One Difference at the first entry where two integer/bool arrays differ."""
    if len(actual) == 0 or len(golden) == 0:
        return []
    differs = actual != golden
    if not np.any(differs):
        return []
    k = int(np.flatnonzero(differs)[0])
    count = int(np.count_nonzero(differs))
    location, time = where(k)
    a_value, g_value = actual[k].item(), golden[k].item()
    text = (
        f"{name}: {count} of {len(actual)} differ; first at {location}: actual "
        f"{describe(a_value)} vs golden {describe(g_value)}"
    )
    return [
        Difference(name, text, sample=k, time=time, actual=a_value, golden=g_value, count=count)
    ]


def _at_time(label: str, t_actual: np.ndarray, t_golden: np.ndarray, k: int, atol: float) -> str:
    """``"sample 12 (t = 1.2 s)"``, with both times when they differ."""
    if k < len(t_actual) and abs(float(t_actual[k]) - float(t_golden[k])) > atol:
        return f"{label} (t = {t_actual[k]:.9g} s actual, {t_golden[k]:.9g} s golden)"
    return f"{label} (t = {t_golden[k]:.9g} s)"


# --------------------------------------------------------------------------- typed parts

_KIND_RULES: dict[str, tuple[str, Callable[[str], str]]] = {
    # compare kind → (tolerance attribute, unit of a component)
    "time": ("time", _seconds),
    "position": ("position", _metres),
    "q": ("q", _units("")),
    "qd": ("qd", _units("/s")),
    "qdd": ("qdd", _units("/s²")),
    "ratio": ("stats", _no_unit),
    "speed": ("stats", _no_unit),
}


def _part_differences(a: Solution, g: Solution, tol: _Tolerances) -> list[Difference]:
    """The typed parts (IK corrections, weld, NLP, retimed, servo), field by field.

    How each field is compared is the field's ``compare`` metadata
    (:func:`mwr_opt.solution.compared`): exactly, within an absolute tolerance,
    or relative; ``ignore`` fields (the NLP's iteration count) never.
    """
    found = _corrections_differences(a, g, tol)
    for name in ("weld", "nlp", "retimed", "servo"):
        pa, pg = getattr(a, name), getattr(g, name)
        if pa is None and pg is None:
            continue
        if pa is None or pg is None:
            found.append(
                Difference(
                    name,
                    f"{name}: actual {'has' if pa is not None else 'has no'} {name} part, "
                    f"golden {'has' if pg is not None else 'has no'}",
                )
            )
            continue
        if name == "nlp" and pa.segments != pg.segments:
            found.append(
                Difference(
                    "nlp.segments",
                    f"nlp.segments: actual {pa.segments} NLP segments vs golden {pg.segments}",
                    actual=pa.segments,
                    golden=pg.segments,
                )
            )
            continue
        skip_samples = name == "servo" and (pa.omitted or pg.omitted or len(pa.t) != len(pg.t))
        found += _fields_differences(name, pa, pg, tol, _part_where(name, g), skip_samples)
    return found


def _corrections_differences(a: Solution, g: Solution, tol: _Tolerances) -> list[Difference]:
    ca, cg = a.ik_corrections, g.ik_corrections
    found = []
    if len(ca) != len(cg):
        found.append(
            Difference(
                "corrections",
                f"corrections: actual {len(ca)} IK corrections vs golden {len(cg)}",
                actual=len(ca),
                golden=len(cg),
            )
        )
    common = min(len(ca), len(cg))

    def where(j: int) -> tuple[str, float | None]:
        k = int(cg.sample[j])
        return f"correction {j} (golden sample {k}, t = {g.t[k]:.9g} s)", float(g.t[k])

    head_a = dataclasses.replace(ca, **{f.name: getattr(ca, f.name)[:common] for f in fields(ca)})
    head_g = dataclasses.replace(cg, **{f.name: getattr(cg, f.name)[:common] for f in fields(cg)})
    return found + _fields_differences("ik_corrections", head_a, head_g, tol, where)


def _part_where(name: str, g: Solution) -> Callable[[int], tuple[str, float | None]]:
    """How to name row j of a part's arrays."""
    if name == "nlp" and g.nlp is not None:
        arc = g.nlp.arc
        return lambda j: (f"NLP segment {j} (s = {arc[j]:.9g} m along the seam)", None)
    if name == "servo" and g.servo is not None:
        times = g.servo.t
        return lambda k: (f"servo sample {k} (t = {times[k]:.9g} s)", float(times[k]))
    return lambda j: (f"row {j}", None)


def _fields_differences(
    name: str,
    actual: Any,
    golden: Any,
    tol: _Tolerances,
    where: Callable[[int], tuple[str, float | None]],
    skip_samples: bool = False,
) -> list[Difference]:
    """One part's fields compared by their ``compare`` metadata (see :func:`_part_differences`).

    skip_samples: leave out the per-row arrays (a servo part kept as its summary only).
    """
    found: list[Difference] = []
    for item in fields(actual):
        kind = item.metadata.get("compare", "exact")
        va, vg = getattr(actual, item.name), getattr(golden, item.name)
        quantity = f"{name}.{item.name}"
        joint_vector = bool(item.metadata.get("joint_vector"))
        if kind == "ignore" or va is None or vg is None:
            continue  # None: a quantity one of the files does not record (format 1)
        if isinstance(va, np.ndarray) and joint_vector:
            attribute, _ = _KIND_RULES[kind]
            atol = getattr(tol, attribute)
            rule = _Rule(atol, 0.0, f"atol_{attribute} = {atol:.3g}")
            found += _vector_difference(quantity, va, vg, rule, _RATE_SUFFIX[kind])
        elif isinstance(va, np.ndarray):
            if skip_samples:
                continue
            if kind == "exact":
                found += _exact_difference(quantity, va, vg, where, _describer(item.name))
                continue
            attribute, unit = _KIND_RULES[kind]
            found += _array_difference(
                quantity,
                va,
                vg,
                getattr(tol, attribute),
                "rtol_stats" if attribute == "stats" else f"atol_{attribute}",
                JOINT_NAMES if va.ndim == 2 and va.shape[1] == 6 else None,
                unit,
                where,
                relative=attribute == "stats",
            )
        elif kind == "exact" or isinstance(va, str | bool):
            if va != vg:
                text = f"{quantity}: actual {va!r} vs golden {vg!r}"
                found.append(Difference(quantity, text, actual=va, golden=vg))
        else:
            rule, unit_text = _scalar_rule(kind, tol)
            found += _number_difference(quantity, va, vg, rule, unit_text)
    return found


_RATE_SUFFIX = {"q": "", "qd": "/s", "qdd": "/s²"}


def _describer(name: str) -> Callable[[Any], str]:
    """How the values of an exactly compared array read in a message."""
    if name == "binding":
        return lambda index: (
            JOINT_NAMES[index] if isinstance(index, int) and 0 <= index < 6 else repr(index)
        )
    if name == "binding_max":
        return lambda value: "velocity_max" if value else "velocity_min"
    return repr


def _scalar_rule(kind: str, tol: _Tolerances) -> tuple[_Rule, str]:
    """The tolerance of a number: durations [s] absolute, speeds relative, ratios both."""
    if kind == "time":
        return _Rule(tol.time, 0.0, f"atol_time = {tol.time:.3g}"), "s"
    if kind == "speed":
        return _Rule(0.0, tol.stats, f"rtol_stats = {tol.stats:.3g} × |golden|"), "m/s"
    if kind in ("position", "q", "qd", "qdd"):
        atol = getattr(tol, kind)
        return _Rule(atol, 0.0, f"atol_{kind} = {atol:.3g}"), ""
    return _Rule(tol.stats, tol.stats, f"rtol_stats = {tol.stats:.3g} × (1 + |golden|)"), ""


@dataclass(frozen=True)
class _Rule:
    """Allowed |actual − golden|: atol + rtol·|golden|; text names the tolerances."""

    atol: float
    rtol: float
    text: str

    def allowed(self, golden: float) -> float:
        return self.atol + self.rtol * abs(golden)


def _stats_rule(atol: float, name: str, rtol: float) -> _Rule:
    return _Rule(atol, rtol, f"{name} = {atol:.3g} + rtol_stats = {rtol:.3g} × |golden|")


def _stats_differences(a: Solution, g: Solution, tol: _Tolerances) -> list[Difference]:
    """The summary stats: IK calls exactly, the rest within tolerance; compute times excluded."""
    found = []
    sa, sg = a.stats, g.stats
    if sa.ik_calls != sg.ik_calls:
        found.append(
            Difference(
                "stats.ik_calls",
                f"stats.ik_calls: actual {sa.ik_calls} vs golden {sg.ik_calls}",
                actual=sa.ik_calls,
                golden=sg.ik_calls,
            )
        )
    for key, rule, unit in (
        ("max_position_error_m", _stats_rule(tol.position, "atol_position", tol.stats), "m"),
        ("rms_position_error_m", _stats_rule(tol.position, "atol_position", tol.stats), "m"),
        ("max_orientation_error_rad", _stats_rule(tol.q, "atol_q", tol.stats), "rad"),
        ("max_correction_jump_m", _stats_rule(tol.position, "atol_position", tol.stats), "m"),
        ("duration_s", _Rule(tol.time, 0.0, f"atol_time = {tol.time:.3g}"), "s"),
    ):
        found += _number_difference(f"stats.{key}", getattr(sa, key), getattr(sg, key), rule, unit)
    for key, rule, base in (
        ("position_margin", _stats_rule(tol.q, "atol_q", tol.stats), ""),
        ("velocity_margin", _stats_rule(tol.qd, "atol_qd", tol.stats), "/s"),
    ):
        found += _vector_difference(f"stats.{key}", getattr(sa, key), getattr(sg, key), rule, base)
    return found


def _number_difference(
    quantity: str, actual: Any, golden: Any, rule: _Rule, unit: str
) -> list[Difference]:
    """A Difference if |actual − golden| exceeds the rule (or only one value exists)."""
    if actual is None or golden is None:
        if actual is golden:
            return []
        text = f"{quantity}: actual {actual!r} vs golden {golden!r}"
        return [Difference(quantity, text, actual=actual, golden=golden)]
    delta = float(actual) - float(golden)
    allowed = rule.allowed(float(golden))
    if abs(delta) <= allowed:
        return []
    text = (
        f"{quantity}: actual {float(actual):.12g} vs golden {float(golden):.12g}, difference "
        f"{delta:+.3g} {unit}".rstrip()
        + f" (allowed {allowed:.3g}: {rule.text})"
    )
    return [
        Difference(
            quantity, text, actual=actual, golden=golden, difference=delta, tolerance=allowed
        )
    ]


def _vector_difference(
    quantity: str, actual: Any, golden: Any, rule: _Rule, base: str
) -> list[Difference]:
    """One Difference naming the worst joint of two (6,) per-joint vectors, if any is off."""
    if actual is None or golden is None:
        return (
            _number_difference(quantity, actual, golden, rule, "") if actual is not golden else []
        )
    va, vg = np.asarray(actual, dtype=float), np.asarray(golden, dtype=float)
    delta = va - vg
    allowed = rule.atol + rule.rtol * np.abs(vg)
    off = np.abs(delta) > allowed
    if not off.any():
        return []
    j = int(np.argmax(np.abs(delta) * off))
    joint = JOINT_NAMES[j]
    others = [JOINT_NAMES[i] for i in np.flatnonzero(off) if i != j]
    text = (
        f"{quantity}: worst at {joint}: actual {va[j]:.12g} vs golden {vg[j]:.12g}, "
        f"difference {delta[j]:+.3g} {JOINT_UNITS[j]}{base} (allowed {allowed[j]:.3g}: "
        f"{rule.text})"
    )
    if others:
        text += f" (also off: {', '.join(others)})"
    return [
        Difference(
            quantity,
            text,
            component=joint,
            actual=float(va[j]),
            golden=float(vg[j]),
            difference=float(delta[j]),
            tolerance=float(allowed[j]),
            count=int(off.sum()),
        )
    ]


def _value_difference(
    quantity: str, actual: dict[str, Any], golden: dict[str, Any], key: str
) -> Difference:
    va = actual.get(key, "<missing>")
    vg = golden.get(key, "<missing>")
    return Difference(quantity, f"{quantity}: actual {va!r} vs golden {vg!r}", actual=va, golden=vg)


def _flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
