"""One point of a sweep: its result row (:func:`evaluate_point`).

- ``feasibility_only``: the seam's path by the hybrid step loop with the velocity
  limits off (:func:`~mwr_opt.strategies.stepping.plan_by_steps`), then Eq. 4
  along it (:func:`~mwr_opt.feasibility.speed_profile`): the fastest constant
  weld speed, the limit that binds and where; no NLP, about a millisecond a point.
- otherwise the full plan (:func:`mwr_opt.strategies.plan`): its duration,
  tracking error and IK calls as well; the fastest speed is the weld speed for
  ``min_time`` and the Eq. 4 bound along the seam for ``track``.

A point that fails (an invalid value, a solver error, anything) gives a row
with ``ok = False`` and the message; it never stops the sweep.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from mwr_opt import text
from mwr_opt.problem import Problem, with_values
from mwr_opt.sweeps.columns import _FLOAT_COLUMNS
from mwr_opt.sweeps.parameters import Point

if TYPE_CHECKING:
    from mwr_opt.feasibility import SpeedProfile
    from mwr_opt.solution import Solution


@dataclass(frozen=True)
class PointSettings:
    """How every point is evaluated: Eq. 4 only, or a full plan with this strategy/objective."""

    feasibility_only: bool = False
    strategy: str | None = None
    objective: str | None = None


def evaluate_point(problem: Problem, point: Point, settings: PointSettings) -> dict[str, Any]:
    """The result row of one point: ``point_id``, ``index``, the values, :data:`RESULT_COLUMNS`.

    Never raises (but for KeyboardInterrupt and SystemExit): an exception
    becomes a row with ``ok = False``, ``status = "error"``, its class name and message.
    """
    started = time.perf_counter()
    row = _blank_row(point)
    try:
        changed = with_values(problem, point.values)
        row["requested_speed_m_s"] = changed.seam.speed
        if settings.feasibility_only:
            row.update(_feasibility(changed))
        else:
            row.update(_full_plan(changed, settings))
        if math.isfinite(row["binding_s_m"]) and not row["binding_place"]:
            row["binding_place"] = _place(changed, row["binding_s_m"])
    except Exception as error:
        row = _failed_row(point, error)
    row["solve_time_s"] = time.perf_counter() - started
    return row


def preload(problem: Problem, settings: PointSettings) -> None:
    """Import what evaluating ``problem``'s points imports (the strategy, the solvers' modules).

    The process executor calls it before forking its workers, which then have
    these modules instead of each importing them at its first point.
    """
    if settings.feasibility_only:
        from mwr_opt import feasibility, robot, start  # noqa: F401
        from mwr_opt.strategies import reference  # noqa: F401

        return
    from mwr_opt import coordinates, feasibility, interpolate, path, report  # noqa: F401
    from mwr_opt.strategies import job, strategy_function  # noqa: F401

    strategy_function(settings.strategy or problem.planner.strategy)


def _blank_row(point: Point) -> dict[str, Any]:
    """The row of a point before it is evaluated: ok, nothing known yet."""
    return {
        "point_id": point.point_id,
        "index": point.index,
        **point.values,
        "ok": True,
        "feasible": None,
        "status": "",
        **dict.fromkeys(_FLOAT_COLUMNS, math.nan),
        "ik_calls": None,
        "binding_joint": "",
        "binding_side": "",
        "binding_place": "",
        "error_type": "",
        "message": "",
    }


def _place(problem: Problem, s: float) -> str:
    """The place ``s`` [m] along the seam in words (the kind's piece: "blend 1 of the
    polyline, s = 390 mm")."""
    from mwr_opt.path import seam_path

    return seam_path(problem).where(s)


def _failed_row(point: Point, error: BaseException) -> dict[str, Any]:
    """The row of a point that failed: ok False, the error's class name and one-line message."""
    return {
        **_blank_row(point),
        "ok": False,
        "status": "error",
        "error_type": type(error).__name__,
        "message": " ".join(str(error).split()) or repr(error),
    }


def _feasibility(problem: Problem) -> dict[str, Any]:
    """Eq. 4 along the reference path (the hybrid loop, velocity limits off); no NLP.

    A weld job: every seam's weld path (weave, run-in and run-out included); the row of
    the first seam that cannot be welded, else of the seam with the least speed margin.
    """
    if not problem.later_seams:
        return _seam_feasibility(problem)
    rows = []
    for index in range(len(problem.seams)):
        seam = problem.seam_problem(index)
        row = _of_seam(_seam_feasibility(seam), seam, index)
        if not row["feasible"]:
            return row
        rows.append(row)
    return min(rows, key=lambda r: r["fastest_speed_m_s"] / r["requested_speed_m_s"])


def _of_seam(row: dict[str, Any], seam: Problem, index: int) -> dict[str, Any]:
    """A job's row from the row of its seam ``index`` (``seam``, its one-seam problem): the
    seam's speed requested, the seam named in binding_place and the message."""
    from mwr_opt.process_path import weld_path

    row["requested_speed_m_s"] = seam.seam.speed
    if "binding_s_m" in row:
        where = weld_path(seam).where(row["binding_s_m"])
        row["binding_place"] = f"seam {index + 1}: {where}"
    if row.get("message"):
        row["message"] = f"seam {index + 1}: {row['message']}"
    return row


def _seam_feasibility(problem: Problem) -> dict[str, Any]:
    """Eq. 4 along one seam's reference path."""
    from mwr_opt.feasibility import InfeasibleError, require_speed
    from mwr_opt.robot import contract_points
    from mwr_opt.start import started
    from mwr_opt.strategies.reference import reference_path

    ready = started(problem)
    problem, path = ready.problem, ready.path
    speed = problem.seam.speed
    reference = reference_path(problem, path, speed)
    tracked = reference.tracked
    error = contract_points(problem.geometry, tracked.q)["tcp"] - path.position(reference.arc)
    row: dict[str, Any] = {
        "max_error_m": float(np.linalg.norm(error, axis=1).max()),
        "ik_calls": tracked.ik_calls,
    }
    profile = reference.profile
    if profile is None:
        return {
            **row,
            "feasible": False,
            "status": tracked.status.value,
            "message": tracked.message,
        }
    row.update(_profile_binding(profile))
    try:
        require_speed(profile, speed, path.where)
    except InfeasibleError as error:
        return {**row, "feasible": False, "status": "infeasible", "message": str(error)}
    return {**row, "feasible": True, "status": "feasible"}


def _full_plan(problem: Problem, settings: PointSettings) -> dict[str, Any]:
    """The full plan; InfeasibleError is an infeasible row with the fastest speed it names,
    and so are a weld job's ProcessError (its fastest speed along the bead, where known;
    its seam) and an InterpolationError (the jerk-limited weld cannot follow the path)."""
    from mwr_opt.coordinates import JOINT_NAMES
    from mwr_opt.feasibility import InfeasibleError
    from mwr_opt.interpolate import InterpolationError
    from mwr_opt.strategies import plan
    from mwr_opt.strategies.job import ProcessError

    try:
        solution = plan(problem, settings.strategy, objective=settings.objective)
    except (ProcessError, InterpolationError) as error:  # the limits cannot follow as asked
        row: dict[str, Any] = {
            "feasible": False,
            "status": "infeasible",
            "message": " ".join(str(error).split()),
        }
        if isinstance(error, ProcessError) and error.fastest is not None:
            row["fastest_speed_m_s"] = error.fastest
        if isinstance(error, ProcessError) and error.seam is not None and problem.later_seams:
            row["requested_speed_m_s"] = problem.seam_problem(error.seam).seam.speed
            row["binding_place"] = f"seam {error.seam + 1}"
        return row
    except InfeasibleError as error:
        return {
            "feasible": False,
            "status": "infeasible",
            "fastest_speed_m_s": error.fastest_overall,
            "binding_joint": JOINT_NAMES[error.joint],
            "binding_side": error.side,
            "binding_s_m": error.s,
            "message": str(error),
        }
    from mwr_opt.report import plan_summary

    summary = plan_summary(solution, problem.seam.speed)
    row = {
        "feasible": solution.complete,
        "status": "feasible" if solution.complete else solution.status.value,
        "message": solution.message,
        "ik_calls": solution.stats.ik_calls,
        "max_error_m": summary.max_position_error_m,
    }
    if solution.complete:
        row["duration_s"] = summary.duration_s
        row["weld_speed_m_s"] = summary.weld_speed_m_s
    if summary.intermediate is not None:
        row["nlp_speed_m_s"] = summary.intermediate.nlp_speed_m_s
        if summary.intermediate.retimed_duration_s is not None:
            row["retimed_duration_s"] = summary.intermediate.retimed_duration_s
    row.update(_plan_speeds(problem, solution))
    speed = row.get("requested_speed_m_s", problem.seam.speed)
    fastest = row.get("fastest_speed_m_s", math.nan)
    if solution.complete and fastest < speed * (1 - 1e-9):  # min_time, too slow
        row.update(
            feasible=False,
            status="infeasible",
            message=f"the fastest weld speed {text.speed(fastest)} the limits allow is below "
            f"the requested {text.speed(speed)}",
        )
    return row


def _plan_speeds(problem: Problem, solution: Solution) -> dict[str, Any]:
    """Weld speed, fastest speed and binding limit of a plan."""
    from mwr_opt.coordinates import JOINT_NAMES
    from mwr_opt.feasibility import speed_profile

    weld, nlp, job = solution.weld, solution.nlp, solution.job
    if job is not None and problem.later_seams:  # the seam with the least speed margin
        requested = np.array(
            [problem.seam_problem(k).seam.speed for k in range(len(job.bead_length_m))]
        )
        k = int(np.argmin(job.fastest_speed_m_s / requested))
        return {
            "requested_speed_m_s": float(requested[k]),
            "fastest_speed_m_s": float(job.fastest_speed_m_s[k]),
            "weld_speed_m_s": float(job.weld_speed_m_s[k]),
            "binding_place": f"seam {k + 1}",
        }
    if weld is not None:  # the optimal strategy
        fastest = weld.speed_m_s if weld.objective == "min_time" else weld.eq4_fastest_speed_m_s
        row: dict[str, Any] = {"fastest_speed_m_s": fastest}
        if nlp is not None:
            k = nlp.binding_segment
            row["binding_joint"] = JOINT_NAMES[int(nlp.binding[k])]
            row["binding_side"] = "max" if nlp.binding_max[k] else "min"
            row["binding_s_m"] = float(0.5 * (nlp.arc[k] + nlp.arc[k + 1]))
        return row
    speed = problem.seam.speed
    row = {}
    if solution.complete and len(solution.t) > 1:  # a paper strategy: Eq. 4 along its path
        profile = speed_profile(
            speed * solution.t,
            solution.t,
            solution.qd / speed,
            problem.limits.velocity_min,
            problem.limits.velocity_max,
        )
        row.update(_profile_binding(profile))
    return row


def _profile_binding(profile: SpeedProfile) -> dict[str, Any]:
    from mwr_opt.coordinates import JOINT_NAMES
    from mwr_opt.feasibility import first_minimum

    k = first_minimum(profile.upper)
    return {
        "fastest_speed_m_s": max(0.0, profile.fastest),
        "binding_joint": JOINT_NAMES[int(profile.joint_upper[k])],
        "binding_side": str(profile.side_upper[k]),
        "binding_s_m": float(profile.arc[k]),
    }
