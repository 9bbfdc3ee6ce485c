"""The ``mwr-opt`` command line: ``main(argv)`` plus a separate argument parser.

Subcommands: ``check`` validates a problem and judges its start and whole seam;
``plan`` plans the seam with the problem's strategy (``optimal``: NLP → hybrid
tracking → TOPP-RA → Ruckig), one of the paper's, or all three of those, prints
a report, and can save the solutions and draw a figure (the speed margins of
``optimal``, or the paper's Figs. 5–7).

Exit codes (stable, see README): 0 success; 1 the problem is valid but its
requested motion is not feasible (``check``: the seam leaves the workspace or the speed lies
outside the Eq. 4 interval along it; ``plan``: a plan stopped early at a limit, a singularity
or out of reach, or the limits cannot hold the requested weld speed anywhere
along the seam, :class:`~mwr_opt.feasibility.InfeasibleError`); 2 invalid input
or another named mwr-opt error (e.g. IPOPT failed for another reason); 130
interrupted by Ctrl-C (one line on stderr, ``mwr-opt COMMAND: interrupted``;
``sweep`` says what it saved); 141 (128 + SIGPIPE, what a shell reports for a
Unix tool the closed pipe stopped) when stdout or stderr is a pipe whose reader
has gone (``mwr-opt check PROBLEM --json | head -1``): the command stops quietly,
nothing more is printed. Errors are one line on stderr, ``mwr-opt COMMAND:
error: MESSAGE``, never a traceback.
"""

from __future__ import annotations

import argparse
import codecs
import contextlib
import importlib
import io
import json
import os
import select
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mwr_opt.commands import MODULES
from mwr_opt.errors import MwrError, OptionError, interrupts_kept

# Only light modules at the top: the console script imports this module before main() and
# its Ctrl-C handler run, so numpy and the planning modules are imported inside main().
if TYPE_CHECKING:
    from mwr_opt.problem import Problem
    from mwr_opt.solution import (
        Solution,
    )

EXIT_OK = 0
EXIT_INFEASIBLE = 1
EXIT_INVALID = 2
EXIT_INTERRUPTED = 130
"""Ctrl-C (128 + SIGINT, the shell's convention)."""
EXIT_BROKEN_PIPE = 141
"""stdout or stderr was a pipe closed by its reader (128 + SIGPIPE, the shell's convention)."""

PLAN_STRATEGIES = ("ik", "screw", "hybrid")
"""Strategies ``plan --strategy all`` runs, in this order (the paper's Figs. 5, 6, 7)."""

COMMANDS = ("check", "plan", *(name.rsplit(".", 1)[-1] for name in MODULES))
"""The subcommands, for naming one in a message before the arguments are parsed."""

SOLUTION_SUFFIXES = (".json", ".npz")


class _StoreOnce(argparse._StoreAction):
    """``store``, but an option given twice is an error (the first value would be ignored)."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: str | Sequence[Any] | None,
        option_string: str | None = None,
    ) -> None:
        seen = namespace.__dict__.setdefault("_given_once", set())
        if option_string is not None and self.dest in seen:
            parser.error(
                f"argument {'/'.join(self.option_strings)}: given twice; give it once "
                "(repeat --set for several entries)"
            )
        seen.add(self.dest)
        super().__call__(parser, namespace, values, option_string)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser (and its subcommands') whose single-valued options refuse repeats."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.register("action", None, _StoreOnce)
        self.register("action", "store", _StoreOnce)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mwr-opt`` and its subcommands."""
    from mwr_opt import __version__
    from mwr_opt.problem import OBJECTIVES, STRATEGIES

    parser = _Parser(prog="mwr-opt", description="Plan welding motions for a mobile welding robot.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    check = commands.add_parser(
        "check",
        help="validate a problem file, show the model at its start and judge the whole seam",
        description="Validate PROBLEM and print the D-H table, the start TCP pose, the "
        "linear-motion rates and the Eq. 4 speed interval at the start; then trace the "
        "seam (the reference path: hybrid steps with the velocity limits off) and print "
        "where it leaves the workspace (out of reach, a singularity, a position limit) or "
        "the Eq. 4 speed interval along it, the fastest constant weld speed, and where the "
        "requested speed first leaves that interval and which velocity limit it meets. "
        "Exit code 1 when the requested speed is not feasible along the whole seam.",
    )
    check.add_argument("problem", help="problem file (TOML)")
    check.add_argument("--json", action="store_true", help="print JSON instead of text")
    check.add_argument(
        "--plot",
        metavar="FILE",
        help="draw the seam in 3D with its torch directions and the Eq. 4 speed margin along "
        "it to FILE (.png, .pdf, .svg, ...)",
    )
    _add_set_option(check)
    plan = commands.add_parser(
        "plan",
        help="plan the seam and report errors, IK calls and compute time",
        description="Plan the seam of PROBLEM with one strategy (default: the problem's "
        "planner.strategy, 'optimal' in the bundled problems: weld NLP, hybrid tracking, "
        "TOPP-RA retiming, Ruckig servo interpolation) or the paper's three side by side, "
        "print a report, and optionally save the solutions and a figure (optimal: speed "
        "margin along the seam and TCP speed; the paper's strategies: Figs. 5-7). Exit code "
        "1 when a plan stopped before the end of the seam or the limits cannot hold the "
        "requested weld speed.",
    )
    plan.add_argument("problem", help="problem file (TOML)")
    plan.add_argument(
        "--strategy",
        choices=(*STRATEGIES, "all"),
        default=None,
        help="planning strategy, or 'all' for the paper's three (ik, screw, hybrid) side "
        "by side (default: the problem's planner.strategy)",
    )
    plan.add_argument(
        "--objective",
        choices=OBJECTIVES,
        default=None,
        help="what the optimal strategy's NLP optimises: 'track' the requested speed with "
        "the largest speed margin, or 'min_time' the fastest constant weld speed "
        "(default: the problem's planner.objective; an error with ik, screw, hybrid)",
    )
    plan.add_argument(
        "--out",
        metavar="FILE",
        help="save the solution (.json or .npz); with --strategy all one file per "
        "strategy, its name before the suffix (sol.json -> sol.ik.json, ...)",
    )
    plan.add_argument(
        "--plot", metavar="FILE", help="draw the TCP motion to FILE (.png, .pdf, .svg, ...)"
    )
    plan.add_argument("--quiet", action="store_true", help="no progress bar")
    plan.add_argument(
        "--json",
        action="store_true",
        help="print the report as JSON (mwr_opt.report.PlanSummary; a list with "
        "--strategy all); the lines about saved files go to stderr",
    )
    _add_set_option(plan)
    for name in MODULES:
        importlib.import_module(name).add_parser(commands)
    return parser


def _add_set_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        help="change one entry of the problem before use, e.g. 'limits.velocity[3]=0.2', "
        "'seam.length=0.2' or 'planner.objective=min_time' (repeatable; key paths as in "
        "mwr-opt sweep, one value each)",
    )


def _load_problem(args: argparse.Namespace) -> Problem:
    """The problem file of ``args``, with its ``--set PATH=VALUE`` changes applied in order."""
    from mwr_opt.problem import load_problem, with_values

    problem = load_problem(args.problem)
    if not args.set:
        return problem
    from mwr_opt.problem import PATH_ALIASES
    from mwr_opt.sweeps import SweepError, parse_assignment

    changes: dict[str, Any] = {}
    for assignment in args.set:
        if "=" not in assignment:
            raise SweepError("expected PATH=VALUE, e.g. limits.velocity[3]=0.2", assignment)
        parameter = parse_assignment(assignment)
        if parameter.is_range or len(parameter.values) != 1:
            raise SweepError(
                f"{args.command} takes one value per --set (PATH=VALUE); "
                "mwr-opt sweep runs several",
                assignment,
            )
        path = PATH_ALIASES.get(parameter.path, parameter.path)
        if path in {PATH_ALIASES.get(known, known) for known in changes}:
            raise SweepError(
                f"{parameter.path} is set twice (only the last value would count)", assignment
            )
        changes[parameter.path] = parameter.values[0]
    return with_values(problem, changes)


def _run_check(args: argparse.Namespace) -> int:
    from mwr_opt.check import check_problem

    if args.plot:
        from mwr_opt.plots import check_figure_path

        check_figure_path(args.plot)
    problem = _load_problem(args)
    report = check_problem(problem)
    notes = sys.stderr if args.json else sys.stdout
    if args.json:
        print(json.dumps(report.to_dict(), indent=2, allow_nan=False))
    else:
        print(report.to_text())
    if args.plot:
        from mwr_opt.plots import save_figure, seam_figure

        figure = seam_figure(
            report.path, report.profile, problem.seam.speed, title=f"The seam of {problem.name}"
        )
        print(f"saved     figure: {save_figure(figure, args.plot)}", file=notes)
    return EXIT_OK if report.feasible else EXIT_INFEASIBLE


def _run_plan(args: argparse.Namespace) -> int:
    from mwr_opt.strategies import plan

    strategies = PLAN_STRATEGIES if args.strategy == "all" else (args.strategy,)
    outputs = _output_paths(args.out, strategies) if args.out else None
    if args.plot:
        from mwr_opt.plots import check_figure_path

        check_figure_path(args.plot)
    problem = _load_problem(args)
    names = [strategy or problem.planner.strategy for strategy in strategies]
    _check_options_apply(args, names)
    show_progress = not args.quiet and sys.stderr.isatty()
    solutions = []
    for strategy, name in zip(strategies, names, strict=True):
        # interrupts_kept: CasADi catches a Ctrl-C that lands in an IPOPT callback and the
        # pipeline would plan on (docs/reliability.md, "Adversarial run"); it stays Ctrl-C here
        with _progress_bar(name, enabled=show_progress) as progress, interrupts_kept():
            solutions.append(plan(problem, strategy, progress=progress, objective=args.objective))

    # with --json stdout holds the JSON alone; the lines about files go to stderr
    notes = sys.stderr if args.json else sys.stdout
    if args.json:
        from mwr_opt.report import plan_summary

        summaries = [plan_summary(s, problem.seam.speed).to_dict() for s in solutions]
        print(json.dumps(summaries[0] if len(summaries) == 1 else summaries, indent=2))
    else:
        print(_plan_header(problem))
        if args.set:
            print(f"changed   {', '.join(args.set)}  (--set)")
        if len(solutions) == 1:
            print(_plan_report(solutions[0], problem))
        else:
            print(_plan_table(solutions))
    if outputs is not None:
        for solution, path in zip(solutions, outputs, strict=True):
            _save_solution(solution, path)
            print(f"saved     {solution.strategy}: {path}", file=notes)
    if args.plot:
        from mwr_opt.plots import margin_figure, save_figure, strategy_figure

        if len(solutions) == 1 and _has_pipeline(solutions[0]):
            figure = margin_figure(solutions[0], problem.geometry)
        else:
            figure = strategy_figure(solutions, problem.planner.error_threshold)
        print(f"saved     figure: {save_figure(figure, args.plot)}", file=notes)
    for solution in solutions:
        if not solution.complete:
            message = _one_line(solution.message)
            print(f"mwr-opt plan: {solution.strategy}: {message}", file=sys.stderr)
    return EXIT_OK if all(s.complete for s in solutions) else EXIT_INFEASIBLE


def _check_options_apply(args: argparse.Namespace, strategies: Sequence[str]) -> None:
    """Refuse an option or a ``--set`` entry that none of the strategies would read.

    Raises:
        OptionError: ``--objective`` with a strategy other than optimal, or a ``--set``
            entry one of the strategies does not read (it says why and what to do).
    """
    from mwr_opt.strategies import unused_entry

    if args.objective is not None:
        others = sorted({name for name in strategies if name != "optimal"})
        if others:
            raise OptionError(
                f"--objective {args.objective}: only the 'optimal' strategy has an objective, "
                f"and this plan uses {', '.join(map(repr, others))} (from --strategy or the "
                "problem's planner.strategy); leave --objective out or add --strategy optimal"
            )
    for assignment in args.set:
        path = assignment.split("=", 1)[0].strip()
        for name in dict.fromkeys(strategies):
            reason = unused_entry(name, path)
            if reason is not None:
                raise OptionError(
                    f"--set {assignment}: the {name!r} strategy does not read {path} "
                    f"({reason}); leave it out, or plan with a strategy that reads it"
                )


def _output_paths(out: str, strategies: Sequence[str | None]) -> list[Path]:
    """Where each solution goes: ``out`` itself, or ``out`` with the strategy before the suffix."""
    from mwr_opt.solution import SolutionError

    path = Path(out)
    if path.suffix.lower() not in SOLUTION_SUFFIXES:
        raise SolutionError(
            f"{path}: unknown solution file type {path.suffix!r}; use .json or .npz"
        )
    if not path.parent.is_dir():
        raise SolutionError(f"{path}: folder {str(path.parent)!r} does not exist")
    if len(strategies) == 1:
        return [path]
    return [path.with_name(f"{path.stem}.{strategy}{path.suffix}") for strategy in strategies]


def _save_solution(solution: Solution, path: Path) -> None:
    from mwr_opt.solution import SolutionError

    try:
        solution.save(path)
    except OSError as error:
        raise SolutionError(f"{path}: cannot write the solution ({error})") from error


@contextmanager
def _progress_bar(name: str, enabled: bool) -> Iterator[Callable[[float], None] | None]:
    """A tqdm bar on stderr fed with the planned fraction (0..1); None when disabled."""
    if not enabled:
        yield None
        return
    from tqdm import tqdm

    with tqdm(
        total=100,
        desc=f"planning {name}",
        unit="%",
        file=sys.stderr,
        leave=False,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}]",
    ) as bar:

        def update(fraction: float) -> None:
            bar.update(min(max(fraction, 0.0), 1.0) * 100 - bar.n)

        yield update


def _plan_header(problem: Problem) -> str:
    from mwr_opt.path import describe_seam

    lines = [f"problem   {problem.name}  ({problem.source})"]
    if not problem.later_seams:
        lines.append(f"seam      {describe_seam(problem)}")
    else:
        for k in range(len(problem.seams)):
            lines.append(f"seam {k + 1:<4} {describe_seam(problem.seam_problem(k))}")
    return "\n".join(lines)


def _has_pipeline(solution: Solution) -> bool:
    """Whether ``solution`` is a complete ``optimal`` plan (NLP margins and servo samples)."""
    return all(part is not None for part in (solution.weld, solution.nlp, solution.servo))


def _plan_report(solution: Solution, problem: Problem) -> str:
    """The report of one plan (:func:`mwr_opt.report.report_lines`)."""
    from mwr_opt.process_path import weld_path
    from mwr_opt.report import plan_summary, report_lines

    where = weld_path(problem.seam_problem(0)).where
    return "\n".join(report_lines(plan_summary(solution, problem.seam.speed, where)))


def _plan_table(solutions: Sequence[Solution]) -> str:
    header = (
        "strategy",
        "status",
        "samples",
        "max err µm",
        "RMS err µm",
        "max orient rad",
        "IK calls",
        "max jump µm",
        "time ms",
        "phases ms",
    )
    rows = [
        (
            solution.strategy,
            solution.status.value,
            str(solution.stats.samples),
            f"{solution.stats.max_position_error_m * 1e6:.4g}",
            f"{solution.stats.rms_position_error_m * 1e6:.4g}",
            f"{solution.stats.max_orientation_error_rad:.3g}",
            str(solution.stats.ik_calls),
            f"{solution.stats.max_correction_jump_m * 1e6:.4g}",
            f"{solution.stats.compute_time_s * 1e3:.3f}",
            _phase_text(solution),
        )
        for solution in solutions
    ]
    widths = [max(len(row[i]) for row in (header, *rows)) for i in range(len(header))]
    left = {0, 1, len(header) - 1}

    def line(cells: Sequence[str]) -> str:
        return "  ".join(
            cell.ljust(width) if i in left else cell.rjust(width)
            for i, (cell, width) in enumerate(zip(cells, widths, strict=True))
        ).rstrip()

    lines = [line(header), *(line(row) for row in rows)]
    lines += [
        f"{solution.strategy}: {solution.message}"
        for solution in solutions
        if not solution.complete
    ]
    return "\n".join(lines)


def _phase_text(solution: Solution, unit: str = "") -> str:
    """The compute time by phase [ms], e.g. ``"stepping 0.572, evaluation 0.262"``."""
    return ", ".join(
        f"{name} {seconds * 1e3:.3f}{unit}"
        for name, seconds in solution.stats.phase_times_s.items()
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``mwr-opt`` with ``argv`` (default: the process arguments); return the exit code.

    Every command ends the same way on Ctrl-C (KeyboardInterrupt, wherever it
    lands): one line on stderr and :data:`EXIT_INTERRUPTED`; and on output to a
    pipe closed early (``| head``): no more output and :data:`EXIT_BROKEN_PIPE`.
    """
    command = _command_named(sys.argv[1:] if argv is None else argv)
    try:
        try:
            _replace_unencodable_output()
            args = build_parser().parse_args(argv)
            command = f"mwr-opt {args.command}"
            return _run_command(args)
        except KeyboardInterrupt:
            print(f"{command}: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        finally:
            sys.stdout.flush()  # a closed pipe shows here, not in Python's flush at exit
    except BrokenPipeError:
        if not _silence_closed_output():
            raise  # not our output: someone else's pipe or socket
        return EXIT_BROKEN_PIPE


def _command_named(argv: Sequence[str]) -> str:
    """``mwr-opt COMMAND`` for the first argument that names a command, else ``mwr-opt``."""
    first = next((arg for arg in argv if not str(arg).startswith("-")), None)
    return f"mwr-opt {first}" if first in COMMANDS else "mwr-opt"


def _replace_unencodable_output() -> None:
    """Let stdout write what it cannot encode, not fail with UnicodeEncodeError.

    The bytes of a file name that is not UTF-8 (decoded with surrogate escapes) are written
    as they were; anything else it cannot encode, e.g. a lone surrogate from a JSON file, as
    a backslash escape, as stderr does.
    """
    stream = sys.stdout
    if isinstance(stream, io.TextIOWrapper) and stream.errors in ("strict", "surrogateescape"):
        with contextlib.suppress(ValueError, OSError):
            stream.reconfigure(errors=_UNENCODABLE)


def _escape_unencodable(error: UnicodeError) -> tuple[str | bytes, int]:
    """The ``surrogateescape`` error handler where it applies, else ``backslashreplace``."""
    try:
        return codecs.lookup_error("surrogateescape")(error)
    except UnicodeError:
        return codecs.lookup_error("backslashreplace")(error)


_UNENCODABLE = "mwr_opt.escape"
codecs.register_error(_UNENCODABLE, _escape_unencodable)


def _one_line(message: str) -> str:
    """``message`` on one line: line breaks in it (a file name may hold one) as escapes."""
    return message.replace("\r", "\\r").replace("\n", "\\n")


def _run_command(args: argparse.Namespace) -> int:
    """Run the parsed command; a named error is one line on stderr and its exit code."""
    from mwr_opt.feasibility import InfeasibleError

    runners = {"check": _run_check, "plan": _run_plan}
    try:
        return runners[args.command](args) if args.command in runners else args.run(args)
    except InfeasibleError as error:  # before MwrError, its base: a valid but infeasible problem
        print(f"mwr-opt {args.command}: error: {_one_line(str(error))}", file=sys.stderr)
        return EXIT_INFEASIBLE
    except MwrError as error:
        print(f"mwr-opt {args.command}: error: {_one_line(str(error))}", file=sys.stderr)
        return EXIT_INVALID


def _silence_closed_output() -> bool:
    """Point stdout and stderr at os.devnull where they are pipes whose reader has gone.

    The recipe of the Python docs (signal module, "Note on SIGPIPE"), so that
    Python's flush at exit does not fail again and print "Exception ignored".
    Returns whether one of them was closed (where that cannot be told, as on
    Windows, stdout is taken to be).
    """
    closed = []
    for stream in (sys.stdout, sys.stderr):
        try:
            descriptor = stream.fileno()
        except (AttributeError, OSError, ValueError):  # replaced by a non-file (a capture)
            continue
        if _reader_gone(descriptor):
            closed.append(descriptor)
    if not closed and not hasattr(select, "poll"):
        with contextlib.suppress(AttributeError, OSError, ValueError):
            closed.append(sys.stdout.fileno())
    for descriptor in closed:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, descriptor)
        os.close(devnull)
    return bool(closed)


def _reader_gone(descriptor: int) -> bool:
    """Whether writing to ``descriptor`` fails because its reader has gone (POLLERR, POLLHUP)."""
    if not hasattr(select, "poll"):
        return False
    poller = select.poll()
    poller.register(descriptor, select.POLLOUT)
    try:
        events = poller.poll(0)
    except OSError:
        return False
    return any(mask & (select.POLLERR | select.POLLHUP) for _, mask in events)


if __name__ == "__main__":
    sys.exit(main())
