"""The weld as a process: start and end conditions, approach and retract, weaving, several seams.

A problem file may describe a weld job, not only a seam (docs/design.md, "The weld
as a process"):

- ``[process]``: ``home`` (file level only: the configuration the job starts from
  and returns to), ``start_dwell`` and ``end_dwell`` [s] (at rest with the arc on:
  ignition, crater fill), ``run_in`` and ``run_out`` [m] (a flying start and end:
  the TCP crosses the seam's ends at weld speed along the tangent's extension;
  the matching dwell must then be 0), ``approach`` [m] (to the seam start and from
  its end along the torch axis);
- ``[weave]``: the torch oscillating across the seam, :class:`mwr_opt.weave.Weave`;
- ``[[seams]]``: several seams, welded in the order given, each a ``[seam]`` table
  that may carry its own ``torch``, ``weave`` and ``process`` tables (the file's
  apply otherwise).

Every entry defaults to "no such step": a file without these tables plans exactly
as before.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from mwr_opt.problem_values import ValueEquality, choice, fail, number, table_of
from mwr_opt.seam_spec import SeamShape, Torch
from mwr_opt.weave import PATTERNS, Weave, WeaveError

__all__ = [
    "PROCESS_KEYS",
    "SEAM_PROCESS_KEYS",
    "WEAVE_KEYS",
    "JobSeam",
    "Process",
    "load_process",
    "load_weave",
    "process_mapping",
    "weave_mapping",
]

PROCESS_KEYS = ("home", "start_dwell", "end_dwell", "run_in", "run_out", "approach")
SEAM_PROCESS_KEYS = PROCESS_KEYS[1:]
"""The process entries a seam of ``[[seams]]`` may set for itself (all but ``home``)."""
WEAVE_KEYS = ("pattern", "amplitude", "wavelength", "edge_hold", "corner_tolerance")

_UNITS = {
    "start_dwell": "[s]",
    "end_dwell": "[s]",
    "run_in": "[m]",
    "run_out": "[m]",
    "approach": "[m]",
}


@dataclass(frozen=True)
class Process:
    """How one seam is welded beyond its path (times [s], lengths [m]).

    start_dwell, end_dwell: at rest with the arc on at the seam start (ignition) and
    end (crater fill); run_in, run_out: a flying start and end, the TCP accelerating
    (decelerating) along the seam's tangent extended before its start (after its
    end), crossing the end at weld speed; approach: the straight move along the
    torch axis to the seam start and from its end.
    """

    start_dwell: float = 0.0
    end_dwell: float = 0.0
    run_in: float = 0.0
    run_out: float = 0.0
    approach: float = 0.0

    @property
    def plain(self) -> bool:
        """Whether the weld is today's: no dwell, no run-in or run-out, no approach."""
        return self == Process()


@dataclass(frozen=True, eq=False)
class JobSeam(ValueEquality):
    """One seam of a weld job: its geometry, its torch, its weave (or None) and its process."""

    seam: SeamShape
    torch: Torch
    weave: Weave | None
    process: Process


def load_process(
    table: Mapping[str, Any] | None, key: str, source: str, base: Process | None = None
) -> Process:
    """A ``[process]`` table (``key``: its key path) over ``base`` (the file's process for a
    seam of ``[[seams]]``); ``home`` is read by the caller, at file level only."""
    base = Process() if base is None else base
    if table is None:
        return base
    allowed = PROCESS_KEYS if key == "process" else SEAM_PROCESS_KEYS
    table = table_of(table, key, source, allowed)
    values = {item.name: getattr(base, item.name) for item in fields(Process)}
    for name in SEAM_PROCESS_KEYS:
        if name in table:
            values[name] = number(table[name], f"{key}.{name}", source, unit=_UNITS[name])
            if values[name] < 0:
                raise fail(source, f"{key}.{name}", table[name], f"a number >= 0 {_UNITS[name]}")
    process = Process(**values)
    for ramp, dwell, where in (
        ("run_in", "start_dwell", "start"),
        ("run_out", "end_dwell", "end"),
    ):
        if getattr(process, ramp) > 0 and getattr(process, dwell) > 0:
            raise fail(
                source,
                f"{key}.{dwell}",
                getattr(process, dwell),
                f"0 with {ramp} = {getattr(process, ramp):g} m: a flying {where} crosses the "
                f"seam's {where} at weld speed, so the torch does not rest there; set "
                f"{dwell} = 0 or {ramp} = 0",
            )
    return process


def load_weave(
    table: Mapping[str, Any] | None, key: str, source: str, base: Weave | None = None
) -> Weave | None:
    """A ``[weave]`` table (``key``: its key path), or ``base`` (the file's weave for a seam
    of ``[[seams]]``) when there is none. An entry its pattern does not use is an error."""
    if table is None:
        return base
    table = table_of(table, key, source, WEAVE_KEYS)
    values: dict[str, Any] = {}
    if base is not None:
        values = {item.name: getattr(base, item.name) for item in fields(Weave)}
    if "pattern" in table:
        values["pattern"] = choice(table["pattern"], f"{key}.pattern", source, PATTERNS)
    if "pattern" not in values:
        raise fail(
            source, f"{key}.pattern", None, f"one of {', '.join(map(repr, PATTERNS))} (required)"
        )
    for name, unit in (("amplitude", "[m]"), ("wavelength", "[m]")):
        if name in table:
            values[name] = number(table[name], f"{key}.{name}", source, positive=True, unit=unit)
        elif name not in values:
            raise fail(source, f"{key}.{name}", None, f"a positive number {unit} (required)")
    pattern = values["pattern"]
    for name, unit, used in (
        ("edge_hold", "(a fraction of the period)", pattern == "trapezoid"),
        ("corner_tolerance", "[m]", pattern != "sine"),
    ):
        if name in table and not used:
            raise fail(
                source,
                f"{key}.{name}",
                table[name],
                f"no {name} for a {pattern} weave (only "
                f"{'trapezoid' if name == 'edge_hold' else 'triangle and trapezoid'} use it)",
            )
        if name in table:
            values[name] = number(table[name], f"{key}.{name}", source, unit=unit)
    try:
        return Weave(**values)
    except WeaveError as error:
        reason = error.reason.removeprefix("expected ")
        raise fail(source, f"{key}.{error.key.split('.')[-1]}", error.value, reason) from None


def process_mapping(process: Process) -> dict[str, Any]:
    """Every entry of ``process`` as plain values (``home`` is the file's, not a seam's)."""
    return {item.name: getattr(process, item.name) for item in fields(Process)}


def weave_mapping(weave: Weave) -> dict[str, Any]:
    """The entries of ``weave`` its pattern uses, as plain values."""
    data: dict[str, Any] = {
        "pattern": weave.pattern,
        "amplitude": weave.amplitude,
        "wavelength": weave.wavelength,
    }
    if weave.pattern == "trapezoid":
        data["edge_hold"] = weave.edge_hold
    if weave.pattern != "sine":
        data["corner_tolerance"] = weave.corner_tolerance
    return data
