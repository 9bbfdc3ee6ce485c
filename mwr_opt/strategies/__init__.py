"""Planning strategies: ``optimal`` (the pipeline) and the paper's ``ik``, ``screw``, ``hybrid``.

:func:`plan` is the one entry point; each strategy returns a
:class:`~mwr_opt.solution.Solution` whose status says whether the whole seam
was planned.
"""

from __future__ import annotations

from collections.abc import Callable

from mwr_opt.errors import InputError, ProblemError
from mwr_opt.problem import OBJECTIVES, STRATEGIES, Problem
from mwr_opt.solution import Solution

__all__ = ["plan"]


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

    Raises:
        InfeasibleError: ("optimal") the limits cannot hold the requested speed.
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
    name = strategy if isinstance(strategy, str) else None
    if objective is not None and not (isinstance(objective, str) and objective in OBJECTIVES):
        raise ProblemError(
            "<argument>", "objective", objective, f"one of {', '.join(map(repr, OBJECTIVES))}"
        )
    if name == "optimal":
        from mwr_opt.strategies.optimal import plan_optimal

        return plan_optimal(problem, progress, objective)
    if name == "ik":
        from mwr_opt.strategies.ik_points import plan_by_ik

        return plan_by_ik(problem, progress)
    if name in ("screw", "hybrid"):
        from mwr_opt.strategies.stepping import plan_by_steps

        return plan_by_steps(problem, correct=name == "hybrid", progress=progress)
    raise ProblemError(
        "<argument>", "strategy", strategy, f"one of {', '.join(map(repr, STRATEGIES))}"
    )
