"""The sweep (:func:`sweep`): check the arguments, run the points not journaled yet, keep the rows.

Every finished row goes to the journal before the next one is taken; on
Ctrl-C, a full disk or any other error the rows so far are written to the
results file where that is possible. A second Ctrl-C while the first one's
results file is written waits until it is written.
"""

from __future__ import annotations

import contextlib
import logging
import math
import signal
import sys
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mwr_opt.errors import InputError, OptionError, ProblemError
from mwr_opt.problem import _PATH_KEY, OBJECTIVES, STRATEGIES, Problem, with_values
from mwr_opt.sweeps.errors import (
    SweepError,
    SweepInterrupted,
    SweepIOError,
    _check_choice,
    _short_repr,
)
from mwr_opt.sweeps.evaluate import PointSettings
from mwr_opt.sweeps.executors import (
    EXECUTORS,
    _default_workers,
    _run_dask,
    _run_processes,
    _run_serial,
)
from mwr_opt.sweeps.journal import (
    _header,
    _Journal,
    _prepare_output,
    _write_results,
    results_frame,
)
from mwr_opt.sweeps.parameters import Parameter, Point, _parameters, make_points

if TYPE_CHECKING:
    import pandas as pd

logger = logging.getLogger("mwr_opt.sweeps")  # one logger for the whole sweep


def sweep(
    problem: Problem,
    parameters: Mapping[str, object] | Sequence[str | Parameter],
    mode: str = "grid",
    samples: int | None = None,
    seed: int | None = None,
    strategy: str | None = None,
    objective: str | None = None,
    feasibility_only: bool = False,
    executor: str = "process",
    workers: int | None = None,
    scheduler: object = None,
    out: str | Path | None = None,
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
    timeout: float | None = None,
) -> pd.DataFrame:
    """Evaluate ``problem`` at every point of a sweep: one row per point, as a DataFrame.

    parameters: key path → values, each a sequence (a list, a numpy array), one
    value, or an expression string ``"0.05:0.5:20"`` (see :func:`parse_assignment`);
    or a list of ``"PATH=VALUES"`` expressions. mode: "grid" (every combination,
    the last parameter fastest) or "random" (``samples`` independent draws, from
    ``seed``, default 0; a seed with a grid is an error). feasibility_only: Eq. 4
    along the reference path instead of a full plan with ``strategy`` and
    ``objective`` (defaults: the problem's); a swept entry the evaluation does not
    read, or an objective for a strategy other than "optimal", is an OptionError.
    executor: "process" (``workers`` local processes, default all CPUs),
    "serial", or "dask" (``scheduler``: an address such as "tcp://host:8786", a
    ``distributed.Client``, or None for a local cluster of ``workers`` processes);
    ``workers`` with "serial" or a scheduler is a SweepError (it would change nothing).
    out: results file (.parquet or .csv), written at the end; each finished row
    goes at once to the journal ``OUT.jsonl``. resume: run only the points the
    journal lacks (an existing journal or results file is otherwise an error,
    unless ``force`` starts over). progress: a tqdm bar on stderr (terminals only).
    timeout: the longest a point may run [s] (None: no limit); a point that runs
    longer gives a row with ``ok = False`` and status :data:`TIMEOUT_STATUS`, and
    the sweep goes on (process executor: its worker is killed and replaced;
    serial: a timer stops it when control returns to Python; not for Dask).
    A worker process that dies under a point (killed, crashed) gives that point
    a row with status :data:`WORKER_DIED_STATUS`; a new worker runs the rest.

    Returns the rows of every point, ordered by index; ``frame.attrs`` holds the
    problem name, the swept paths, the mode, the executor and its number of
    workers (None: a Dask cluster's), the number of points run now and taken
    from the journal, and the wall time [s].

    Raises:
        InputError: problem is not a :class:`~mwr_opt.problem.Problem`.
        SweepError: a bad argument or expression, a results file in the way, or a journal
            of another sweep.
        SweepIOError: the journal or the results file cannot be written (a full disk, no
            permission); the sweep stops, the journaled rows are kept.
        ProblemError: a key path names no entry of the problem.
        SweepInterrupted: (a KeyboardInterrupt) Ctrl-C; the finished rows are in the
            results file and the journal.
    """
    started = time.perf_counter()
    if not isinstance(problem, Problem):
        raise InputError(
            "problem",
            problem,
            "a mwr_opt.problem.Problem (from load_problem)",
            type(problem).__name__,
        )
    settings = _settings(feasibility_only, strategy, objective)
    _check_choice(executor, EXECUTORS, "executor")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise SweepError(f"workers = {_short_repr(workers)}: expected a whole number of at least 1")
    if workers is not None and (executor == "serial" or scheduler is not None):
        where = (
            "runs every point in this process"
            if executor == "serial"
            else ("runs on the scheduler's cluster, which has its own workers")
        )
        raise SweepError(
            f"workers = {workers}: executor {executor!r} {where}; leave workers out "
            "(--workers is for the 'process' executor and a local Dask cluster)"
        )
    if scheduler is not None and executor != "dask":
        raise SweepError(f"a scheduler is for executor 'dask', not {executor!r}")
    _check_timeout(timeout, executor)
    swept = _parameters(parameters, mode)
    points = make_points(problem, swept, mode, samples, seed)
    _check_paths(problem, points[0])
    paths = [parameter.path for parameter in swept]
    _check_paths_apply(problem, paths, settings)
    header = _header(problem, swept, mode, samples, seed or 0, points, settings)
    path, journal_file, done, keep = _prepare_output(out, header, resume, force)
    known = {point.point_id for point in points}
    rows = [row for row in done if row.get("point_id") in known]
    finished = {str(row["point_id"]) for row in rows}
    todo = [point for point in points if point.point_id not in finished]
    resumed = len(rows)
    count = min(workers or _default_workers(), max(len(todo), 1))

    def frame_now() -> pd.DataFrame:
        frame = results_frame(rows, paths)
        frame.attrs.update(
            problem=problem.name,
            source=problem.source,
            parameters=paths,
            mode=mode,
            feasibility_only=feasibility_only,
            executor=executor,
            workers=_worker_count(executor, count, workers, scheduler),
            points=len(points),
            new_points=len(rows) - resumed,
            resumed_points=resumed,
            wall_time_s=time.perf_counter() - started,
        )
        return frame

    journal = _Journal(journal_file, header, keep, len(done)) if journal_file is not None else None
    bar = _progress_bar(len(points), resumed, progress)
    failed = sum(not row.get("ok", False) for row in rows)
    infeasible = sum(row.get("feasible") is False for row in rows)
    try:
        if executor == "serial":
            results = _run_serial(problem, todo, settings, timeout)
        elif executor == "process":
            results = _run_processes(
                problem, todo, settings, count, timeout, meanwhile=_import_pandas
            )
        else:
            results = _run_dask(problem, todo, settings, scheduler, workers)
        with contextlib.closing(results):
            for row in results:
                rows.append(row)  # first, so a Ctrl-C during the journal write cannot drop it
                if journal is not None:
                    try:
                        journal.append(row)
                    except SweepIOError:
                        rows.pop()  # the results file holds exactly the journaled rows
                        raise
                failed += not row["ok"]
                infeasible += row["feasible"] is False
                bar(failed, infeasible)
    except KeyboardInterrupt as interrupt:
        with _interrupts_held() as held:  # another Ctrl-C must not lose the finished rows
            frame = frame_now()
            if path is not None:
                _write_results(frame, path)
        logger.warning(
            "sweep interrupted: %d of %d points finished%s",
            len(frame),
            len(points),
            f" (Ctrl-C pressed {held[0]} more times while they were saved)" if held[0] else "",
        )
        raise SweepInterrupted(frame, path, journal_file) from interrupt
    except SweepIOError as error:
        logger.error("sweep stopped: %s", error)
        if path is not None and rows and error.path != path:
            with contextlib.suppress(SweepIOError):  # the disk may be full for it, too
                _write_results(frame_now(), path)
        raise
    except BaseException:
        if path is not None and rows:
            _write_results(frame_now(), path)
        raise
    finally:
        bar.close()
        if journal is not None:
            journal.close()
    frame = frame_now()
    if path is not None:
        _write_results(frame, path)
    return frame


def _import_pandas() -> None:
    """Import pandas (the results frame's; ≈ 0.3 s) while the worker processes run.

    A failed import is left for :func:`~mwr_opt.sweeps.journal.results_frame` to
    raise, where the sweep handles its errors.
    """
    with contextlib.suppress(ImportError):
        import pandas  # noqa: F401


@contextlib.contextmanager
def _interrupts_held() -> Iterator[list[int]]:
    """Hold off Ctrl-C (SIGINT) inside the block; yields a one-item list counting the held ones.

    The sweep is stopping already; what a Ctrl-C pressed now would stop is the
    saving of the finished rows. Outside the main thread (which alone receives
    signals) nothing needs holding.
    """
    held = [0]
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is None  # set outside Python: leave it alone
    ):
        yield held
        return

    def hold(signum: int, frame: object) -> None:
        held[0] += 1

    previous = signal.signal(signal.SIGINT, hold)
    try:
        yield held
    finally:
        signal.signal(signal.SIGINT, previous)


def _worker_count(executor: str, count: int, workers: int | None, scheduler: object) -> int | None:
    """Processes that ran the points; None for a Dask cluster started elsewhere."""
    if executor == "serial":
        return 1
    if executor == "process":
        return count
    return (workers or _default_workers()) if scheduler is None else None


def _check_timeout(timeout: object, executor: str) -> None:
    if timeout is None:
        return
    if (
        isinstance(timeout, bool)
        or not isinstance(timeout, int | float)
        or not math.isfinite(timeout)
        or timeout <= 0
    ):
        raise SweepError(f"timeout = {timeout!r}: expected a number of seconds above 0")
    if executor == "dask":
        raise SweepError(
            "a timeout is for executors 'process' and 'serial'; a Dask task cannot be "
            "stopped once it runs (use distributed's worker lifetime options instead)"
        )
    if executor == "serial" and threading.current_thread() is not threading.main_thread():
        raise SweepError(
            "a timeout with executor 'serial' needs the main thread (it uses SIGALRM); "
            "use executor 'process'"
        )


def _check_paths_apply(problem: Problem, paths: Sequence[str], settings: PointSettings) -> None:
    """Refuse a swept entry the points' evaluation would not read (it would change nothing)."""
    from mwr_opt.strategies import unused_entry

    # the reference path of feasibility_only is the hybrid loop
    name = "hybrid" if settings.feasibility_only else settings.strategy or problem.planner.strategy
    if settings.objective is not None and name != "optimal":
        raise OptionError(
            f"objective {settings.objective!r}: only the 'optimal' strategy has an objective, and "
            f"these points plan with {name!r} (the strategy given, or the problem's "
            "planner.strategy); leave the objective out, or sweep with strategy 'optimal'"
        )
    what = "feasibility-only points (the reference path)" if settings.feasibility_only else name
    for path in paths:
        reason = unused_entry(name, path)
        if reason is not None:
            raise OptionError(
                f"{path}: the {what!r} evaluation does not read it ({reason}); sweep an entry "
                "it reads, or the full plan of a strategy that reads this one"
            )


def _settings(feasibility_only: bool, strategy: str | None, objective: str | None) -> PointSettings:
    if feasibility_only and (strategy is not None or objective is not None):
        raise SweepError(
            "a strategy or an objective is for full plans; feasibility_only "
            "(--feasibility-only) plans nothing"
        )
    if strategy is not None:
        _check_choice(strategy, STRATEGIES, "strategy")
    if objective is not None:
        _check_choice(objective, OBJECTIVES, "objective")
    return PointSettings(bool(feasibility_only), strategy, objective)


def _check_paths(problem: Problem, point: Point) -> None:
    """Raise the ProblemError of a key path that names no entry; bad values fail their point."""
    try:
        with_values(problem, point.values)
    except ProblemError as error:
        if error.key == _PATH_KEY:
            raise


class _Bar:
    """A tqdm bar (points done, failed, infeasible, time left), or nothing."""

    def __init__(self, bar: Any) -> None:
        self._bar = bar

    def __call__(self, failed: int, infeasible: int) -> None:
        if self._bar is not None:
            self._bar.set_postfix_str(f"failed {failed}, infeasible {infeasible}", refresh=False)
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _progress_bar(total: int, done: int, enabled: bool) -> _Bar:
    if not enabled:
        return _Bar(None)
    from tqdm.auto import tqdm  # a widget in Jupyter, text on a terminal

    class Quiet(tqdm):
        """No monitor thread: worker processes may be forked after the bar starts."""

        monitor_interval = 0

    return _Bar(
        Quiet(
            total=total,
            initial=done,
            desc="sweep",
            unit="pt",
            file=sys.stderr,
            disable=None,  # on a terminal only
            dynamic_ncols=True,
            smoothing=0.1,
        )
    )
