"""Planning strategies: ``optimal`` (the pipeline) and the paper's ``ik``, ``screw``, ``hybrid``.

:func:`plan` is the one entry point. Every strategy has one signature,
``strategy(problem, path, options) -> StrategyResult`` (:data:`Strategy`), and
is found in :data:`STRATEGY_FUNCTIONS` by name; :func:`plan` turns its result into
the :class:`~mwr_opt.solution.Solution` (the only place one is built), whose
status says whether the whole seam was planned.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable

from mwr_opt.errors import InputError, ProblemError
from mwr_opt.path import SeamPath
from mwr_opt.problem import OBJECTIVES, STRATEGIES, Problem
from mwr_opt.solution import Solution, build_solution
from mwr_opt.start import started
from mwr_opt.strategies.results import PlanOptions, StrategyResult

__all__ = ["STRATEGY_FUNCTIONS", "UNUSED_ENTRIES", "Strategy", "plan", "unused_entry"]

Strategy = Callable[[Problem, SeamPath, PlanOptions], StrategyResult]
"""A planning strategy: the problem, its seam path and the caller's options → its result."""

STRATEGY_FUNCTIONS: dict[str, str] = {
    "optimal": "mwr_opt.strategies.optimal:plan_optimal",
    "ik": "mwr_opt.strategies.ik_points:plan_by_ik",
    "screw": "mwr_opt.strategies.stepping:plan_screw",
    "hybrid": "mwr_opt.strategies.stepping:plan_hybrid",
}
"""Each strategy's function (``module:name``), imported when first used."""


UNUSED_ENTRIES: dict[str, dict[str, str]] = {
    "ik": {
        "planner.error_threshold": "it places every point by IK: there is no drift to correct",
        "planner.angle_threshold": "it places every point by IK: there is no drift to correct",
        "torch.max_angle_rate": "only 'optimal''s NLP varies the torch angles",
        "planner.max_step_angle": "it has no screw steps to split",
        "planner.servo_period": "only 'optimal' samples at the servo rate",
        "planner.objective": "only 'optimal' optimises",
        "planner.theta1_redundancy": "only 'optimal''s NLP uses the redundancy",
        "planner.nlp_segments": "only 'optimal' solves an NLP",
        "planner.nlp_steps": "only 'optimal' solves an NLP",
        "planner.weights": "only 'optimal''s track NLP has weights",
        "limits.acceleration": "only 'optimal' retimes under acceleration limits",
        "limits.jerk": "only 'optimal' interpolates under jerk limits",
    },
}
UNUSED_ENTRIES["screw"] = {
    **{k: v for k, v in UNUSED_ENTRIES["ik"].items() if k != "planner.max_step_angle"},
    "planner.error_threshold": "it never corrects (that is 'hybrid')",
    "planner.angle_threshold": "it never corrects (that is 'hybrid')",
}
UNUSED_ENTRIES["hybrid"] = {
    k: v
    for k, v in UNUSED_ENTRIES["screw"].items()
    if k not in ("planner.error_threshold", "planner.angle_threshold")
}
UNUSED_ENTRIES["optimal"] = {}
for _entries in UNUSED_ENTRIES.values():
    _entries["limits.effort"] = "only the URDF (mwr-opt urdf) carries the effort limits"
"""Problem entries (key paths, or their tables) a strategy does not read, and why."""


def unused_entry(strategy: str, path: str) -> str | None:
    """Why ``strategy`` does not read the entry at key path ``path``, or None if it does."""
    name = path.split("[", 1)[0]
    for entry, reason in UNUSED_ENTRIES[strategy].items():
        if name == entry or name.startswith(entry + "."):
            return reason
    return None


def strategy_function(name: str) -> Strategy:
    """The :data:`Strategy` called ``name`` (one of ``mwr_opt.problem.STRATEGIES``)."""
    module, _, function = STRATEGY_FUNCTIONS[name].partition(":")
    strategy: Strategy = getattr(importlib.import_module(module), function)
    return strategy


def plan(
    problem: Problem,
    strategy: str | None = None,
    progress: Callable[[float], None] | None = None,
    objective: str | None = None,
) -> Solution:
    """Plan the problem's seam with ``strategy`` (default: the problem's ``planner.strategy``).

    strategy: "optimal" (NLP → hybrid tracking → TOPP-RA → Ruckig) or the
    paper's "ik", "screw", "hybrid". objective: "track" or "min_time" for
    "optimal" (default: the problem's ``planner.objective``).
    progress: optional callback receiving the planned fraction of the seam (0..1).

    A seam given by its geometry without ``start.q`` starts where the IK puts the
    torch on it (:mod:`mwr_opt.start`); the Solution's ``start`` part says how.

    Raises:
        InfeasibleError: ("optimal") the limits cannot hold the requested speed.
        StartError: no configuration puts the torch on the seam start.
        ProblemError: ``strategy`` or ``objective`` is not one of the choices.
        InputError: ``problem`` is not a :class:`~mwr_opt.problem.Problem`, or
            ``progress`` is neither None nor callable.
    """
    if not isinstance(problem, Problem):
        raise InputError(
            "problem",
            problem,
            "a mwr_opt.problem.Problem (from load_problem or problem_from_mapping)",
            type(problem).__name__,
        )
    if progress is not None and not callable(progress):
        raise InputError(
            "progress", progress, "None or a callable taking the planned fraction (0..1)"
        )
    strategy = problem.planner.strategy if strategy is None else strategy
    if not (isinstance(strategy, str) and strategy in STRATEGY_FUNCTIONS):
        raise ProblemError(
            "<argument>", "strategy", strategy, f"one of {', '.join(map(repr, STRATEGIES))}"
        )
    if objective is not None and not (isinstance(objective, str) and objective in OBJECTIVES):
        raise ProblemError(
            "<argument>", "objective", objective, f"one of {', '.join(map(repr, OBJECTIVES))}"
        )
    if objective is not None and strategy != "optimal":
        raise ProblemError(
            "<argument>",
            "objective",
            objective,
            f"no objective with strategy {strategy!r}: only 'optimal' optimises (track or "
            "min_time); leave the objective out, or plan with strategy 'optimal'",
        )
    if problem.is_job:
        return _plan_job(problem, strategy, PlanOptions(progress, objective))
    function = strategy_function(strategy)  # its module imported before the clock starts
    begun = time.perf_counter()
    ready = started(problem)
    path = ready.path
    result = function(ready.problem, path, PlanOptions(progress, objective))
    parts, phase_times = dict(result.parts), dict(result.phase_times_s)
    if ready.summary is not None:
        parts = {"start": ready.summary, **parts}
        phase_times = {"start": ready.time_s, **phase_times}
    return _solution_of(
        problem,
        path if result.path is None else result.path,
        strategy,
        result,
        begun,
        parts=parts,
        phase_times_s=phase_times,
    )


def _plan_job(problem: Problem, strategy: str, options: PlanOptions) -> Solution:
    """A weld job (several seams, a home, approach, dwells, run-in or run-out): ``optimal``
    only (:mod:`mwr_opt.strategies.job`)."""
    if strategy != "optimal":
        raise ProblemError(
            problem.source,
            "process" if not problem.later_seams else "seams",
            strategy,
            f"the 'optimal' strategy for a weld job (approach, dwells, run-in and run-out, "
            f"several seams, a home are planned at the servo rate); {strategy!r} plans one "
            "seam's weld: leave the process out, or plan with 'optimal'",
        )
    from mwr_opt.strategies.job import plan_job

    begun = time.perf_counter()
    result = plan_job(problem, options)
    path = result.path if result.path is not None else _first_path(problem)
    return _solution_of(problem, path, strategy, result, begun)


def _solution_of(
    problem: Problem,
    path: SeamPath,
    strategy: str,
    result: StrategyResult,
    begun: float,
    *,
    parts: dict[str, object] | None = None,
    phase_times_s: dict[str, float] | None = None,
) -> Solution:
    """The Solution of a strategy's ``result`` along ``path``, planned since ``begun``
    (perf_counter [s]); ``parts`` and ``phase_times_s`` replace the result's own."""
    samples = result.samples
    return build_solution(
        problem,
        path,
        strategy,
        status=samples.status,
        message=samples.message,
        t=samples.t,
        arc=result.arc,
        q=samples.q,
        qd=samples.qd,
        qdd=samples.qdd,
        ik_used=samples.ik_used,
        corrections=samples.corrections,
        started=begun,
        phase_times_s=dict(result.phase_times_s) if phase_times_s is None else phase_times_s,
        ik_calls=result.ik_calls,
        parts=dict(result.parts) if parts is None else parts,
        pieces=result.pieces,
    )


def _first_path(problem: Problem) -> SeamPath:
    """The weld path of the job's first seam (the reference of a job that stopped there)."""
    from mwr_opt.process_path import weld_path

    return weld_path(problem.seam_problem(0))
