"""Where a sweep's points run: in this process, on local worker processes, or on a Dask cluster.

Each executor yields the points' rows as they finish. Faults: a point that
runs past ``timeout`` gives a "timeout" row and one whose worker process dies
(SIGKILL, a crash) a "worker_died" row; the worker is replaced and the sweep
goes on. Worker processes run with one OpenMP/BLAS thread each; a point's row
does not depend on the executor or the number of workers (docs/reliability.md).
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import itertools
import logging
import os
import signal
import threading
import time
import uuid
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from mwr_opt.problem import Problem
from mwr_opt.sweeps.errors import SweepError
from mwr_opt.sweeps.evaluate import PointSettings, _failed_row, evaluate_point, preload
from mwr_opt.sweeps.parameters import Point

if TYPE_CHECKING:
    from multiprocessing.connection import Connection

logger = logging.getLogger("mwr_opt.sweeps")  # one logger for the whole sweep

EXECUTORS = ("process", "serial", "dask")
"""Where points run: local worker processes, this process, or a Dask cluster."""

_WINDOW_PER_WORKER = 4
"""Points in flight per Dask thread: enough to keep it busy, few enough to stop quickly."""

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Thread counts pinned to 1 in every worker process (see :func:`_pin_threads`)."""

_PARENT_POLL_S = 0.5
"""How often a worker process checks that the sweep's process still lives [s]."""

_POINTS_PER_WORKER = 2
"""Points sent ahead to one worker: the next one waits in its pipe while it runs one."""

_STOP_WAIT_S = 5.0
"""How long an idle worker may take to exit after the sweep ends [s], before it is killed."""

TIMEOUT_STATUS = "timeout"
"""The status of a point that ran longer than the sweep's ``timeout``."""

WORKER_DIED_STATUS = "worker_died"
"""The status of a point whose worker process died under it (killed, crashed, out of memory)."""

_FAULT_HOOK: Callable[[Point], None] | None = None
"""Test hook: called with each point just before it is evaluated (in the worker process).

Tests set it (with the fork start method the workers inherit it) to make one
point hang, raise or kill its worker; None in normal use.
"""


class _PointTimeout(BaseException):
    """Raised in the serial executor by the timer when a point runs too long.

    A BaseException, so that :func:`evaluate_point` does not turn it into an error row.
    """


def _pin_threads() -> None:
    """One thread per worker for OpenMP, OpenBLAS and MKL: N workers use N cores, not N².

    The variables reach the libraries a worker loads after this call (CasADi's
    plugins with a fork start method, everything with spawn); BLAS loaded
    already (numpy, in a forked worker) is limited through threadpoolctl (a
    dependency; without it, as in a broken install, only the variables act).
    The results do not depend on the thread count (measured: see
    docs/reliability.md), so this is about speed and about ruling it out.
    """
    for name in _THREAD_VARIABLES:
        os.environ[name] = "1"
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(1)


def _start_worker() -> None:
    """Set up a worker process: threads pinned, Ctrl-C is the parent's, exit when the parent dies.

    A worker blocked on its pipe may never see EOF when the parent is killed
    (its siblings, forked later, hold the parent's end open), so a daemon thread
    watches the parent.
    """
    _pin_threads()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(_PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="mwr-sweep-parent-watch", daemon=True).start()


def _evaluate(problem: Problem, point: Point, settings: PointSettings) -> dict[str, Any]:
    """:func:`evaluate_point`, after the test hook."""
    if _FAULT_HOOK is not None:
        _FAULT_HOOK(point)
    return evaluate_point(problem, point, settings)


def _worker_main(connection: Connection, problem: Problem, settings: PointSettings) -> None:
    """A worker process: evaluate the points that come through ``connection``, in order.

    Each point's row goes back through ``connection``; None or EOF ends the worker.
    """
    _start_worker()
    while True:
        try:
            point = connection.recv()
        except (EOFError, OSError):
            return
        if point is None:
            return
        row = _evaluate(problem, point, settings)
        try:
            connection.send(row)
        except (EOFError, OSError):
            return
        except Exception as error:  # the row does not pickle
            connection.send(_failed_row(point, error))


def _fault_row(point: Point, status: str, error_type: str, message: str, seconds: float) -> dict:
    """The row of a point the executor gave up on: ok False, ``status``, why."""
    return {
        **_failed_row(point, RuntimeError(message)),
        "status": status,
        "error_type": error_type,
        "solve_time_s": seconds,
    }


def _timeout_row(point: Point, timeout: float, seconds: float, killed: bool) -> dict[str, Any]:
    what = "its worker process was killed and replaced" if killed else "it was stopped"
    logger.warning("sweep point %d timed out after %.3g s", point.index, seconds)
    return _fault_row(
        point,
        TIMEOUT_STATUS,
        "PointTimeout",
        f"the point ran longer than the timeout of {timeout:g} s; {what}, the sweep went on",
        seconds,
    )


def _run_serial(
    problem: Problem, points: Sequence[Point], settings: PointSettings, timeout: float | None
) -> Generator[dict[str, Any], None, None]:
    """Rows of the points evaluated one after another in this process.

    With a timeout, a real-time timer (SIGALRM) stops a point that runs too long;
    it acts when control returns to Python, so a long call into IPOPT ends first.
    """
    if timeout is None:
        for point in points:
            yield _evaluate(problem, point, settings)
        return

    def expire(signum: int, frame: object) -> None:
        raise _PointTimeout

    previous = signal.signal(signal.SIGALRM, expire)
    try:
        for point in points:
            started = time.perf_counter()
            try:
                signal.setitimer(signal.ITIMER_REAL, timeout)
                try:
                    row = _evaluate(problem, point, settings)
                finally:
                    signal.setitimer(signal.ITIMER_REAL, 0)
            except _PointTimeout:
                row = _timeout_row(point, timeout, time.perf_counter() - started, killed=False)
            yield row
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@dataclass(eq=False)
class _Worker:
    """A worker process, its pipe, its lane (:class:`_Lanes`), the points sent to it (the first
    one running) and since when."""

    process: Any
    connection: Connection
    lane: int
    points: collections.deque[Point] = dataclasses.field(default_factory=collections.deque)
    started: float = 0.0


class _Lanes:
    """The points not sent yet, split into ``count`` runs of neighbouring points, one per worker.

    A worker takes the next point of its own lane; once that is empty, the last
    point of the longest other lane (the one farthest from where that lane's
    worker is). Neighbouring points of a grid are alike: with points dealt out in
    turn, every worker meets every solver shape the sweep has (each new one costs
    a worker an IPOPT build, ≈ 0.15 s on paper_line); in lanes, each meets about
    its share of them.
    """

    def __init__(self, points: Sequence[Point], count: int) -> None:
        bounds = [len(points) * lane // count for lane in range(count + 1)]
        self._lanes = [
            collections.deque(points[bounds[lane] : bounds[lane + 1]]) for lane in range(count)
        ]

    def __bool__(self) -> bool:
        return any(self._lanes)

    def take(self, lane: int) -> Point | None:
        """The next point for the worker of ``lane``; None when no point is left."""
        own = self._lanes[lane]
        if own:
            return own.popleft()
        longest = max(self._lanes, key=len)
        return longest.pop() if longest else None

    def put_back(self, lane: int, points: Sequence[Point]) -> None:
        """Points taken but not run (their worker is gone): first in ``lane`` again, in order."""
        self._lanes[lane].extendleft(reversed(points))


def _run_processes(
    problem: Problem,
    points: Sequence[Point],
    settings: PointSettings,
    workers: int,
    timeout: float | None = None,
    meanwhile: Callable[[], object] | None = None,
) -> Generator[dict[str, Any], None, None]:
    """Rows as ``workers`` local processes finish them; a dead or timed-out worker is replaced.

    meanwhile: run once in a thread of this process when the workers have
    started, beside the rows coming in: this process's own work (the sweep
    imports pandas for its results there, while the workers start; at the end it
    would keep the other cores idle). A replacement worker is forked only once
    that thread has ended (a fork while another thread imports could copy a held
    lock into the child).

    With the fork start method the workers inherit the modules a point needs
    (:func:`~mwr_opt.sweeps.evaluate.preload`, imported once here). Each worker
    has its own pipe, its own run of neighbouring points
    (:class:`_Lanes`) and at most :data:`_POINTS_PER_WORKER` points
    sent ahead, so the sweep knows which point each one runs and since when: a
    point past ``timeout`` [s] (counted from when its worker takes it) has its
    worker killed (SIGKILL) and gives a "timeout" row; a worker that dies under
    a point (killed from outside, a crash) gives a "worker_died" row. Either way
    a new worker takes over and the points sent ahead run again, so no other
    point is lost or run twice into the journal.
    """
    import multiprocessing
    from multiprocessing.connection import wait

    # the platform's start method: fork on Linux up to Python 3.13 (no re-import, no
    # __main__ guard needed in scripts), spawn or forkserver elsewhere
    context = multiprocessing.get_context()
    count = max(1, min(workers, len(points)))
    queue = _Lanes(points, count)
    pool: list[_Worker] = []
    background: list[threading.Thread] = []

    def start(lane: int) -> _Worker:
        for thread in background:
            thread.join()
        parent_end, child_end = context.Pipe()
        process = context.Process(
            target=_worker_main,
            args=(child_end, problem, settings),
            name="mwr-sweep-worker",
            daemon=True,
        )
        process.start()
        child_end.close()
        return _Worker(process, parent_end, lane)

    def feed() -> None:
        """Top every worker up to _POINTS_PER_WORKER points, one point per worker a round,
        so that each takes its own lane's next point before another may take it."""
        for _ in range(_POINTS_PER_WORKER):
            for worker in pool:
                if len(worker.points) >= _POINTS_PER_WORKER:
                    continue
                point = queue.take(worker.lane)
                if point is None:
                    return
                try:
                    worker.connection.send(point)
                except OSError:  # the worker is gone: its sentinel says so next
                    queue.put_back(worker.lane, [point])
                    continue
                if not worker.points:
                    worker.started = time.monotonic()
                worker.points.append(point)

    def retire(worker: _Worker) -> tuple[Point, float]:
        """Kill ``worker``, put its waiting points back, start another if work is left."""
        point = worker.points.popleft()
        seconds = time.monotonic() - worker.started
        queue.put_back(worker.lane, list(worker.points))
        _stop_worker(worker, kill=True)
        pool.remove(worker)
        if queue:
            pool.append(start(worker.lane))
        feed()
        return point, seconds

    try:
        if points:
            if context.get_start_method() == "fork":  # the workers inherit the modules
                with contextlib.suppress(Exception):  # else each point's row says what failed
                    preload(problem, settings)
            pool.extend(start(lane) for lane in range(count))
        feed()
        if meanwhile is not None and pool:
            background.append(threading.Thread(target=meanwhile, name="mwr-sweep-meanwhile"))
            background[0].start()
        while any(worker.points for worker in pool):
            busy = [worker for worker in pool if worker.points]
            limit = None
            if timeout is not None:
                now = time.monotonic()
                limit = max(0.0, min(w.started + timeout - now for w in busy))
            wait([w.connection for w in busy] + [w.process.sentinel for w in busy], timeout=limit)
            for worker in busy:
                row = _receive(worker)
                if row is not None:
                    worker.points.popleft()
                    worker.started = time.monotonic()
                    feed()
                    yield row
                elif not worker.process.is_alive():
                    code = worker.process.exitcode
                    point, seconds = retire(worker)
                    logger.warning(
                        "sweep point %d: its worker process died (%s)", point.index, _exit(code)
                    )
                    yield _fault_row(
                        point,
                        WORKER_DIED_STATUS,
                        "WorkerDied",
                        f"the worker process running this point died ({_exit(code)}); a new "
                        "worker took its place, the sweep went on",
                        seconds,
                    )
                elif timeout is not None and time.monotonic() - worker.started >= timeout:
                    point, seconds = retire(worker)
                    yield _timeout_row(point, timeout, seconds, killed=True)
    finally:
        for worker in pool:
            _stop_worker(worker, kill=bool(worker.points))


def _receive(worker: _Worker) -> dict[str, Any] | None:
    """The row ``worker`` sent, or None (none yet, or the pipe broke)."""
    try:
        if worker.connection.poll():
            row: dict[str, Any] = worker.connection.recv()
            return row
    except (EOFError, OSError):
        pass
    return None


def _stop_worker(worker: _Worker, kill: bool) -> None:
    """End a worker: ask an idle one to exit, kill a busy one (its points are not journaled)."""
    process = worker.process
    if kill:
        process.kill()
    else:
        with contextlib.suppress(OSError):
            worker.connection.send(None)
    process.join(_STOP_WAIT_S)
    if process.is_alive():
        process.kill()
        process.join()
    worker.connection.close()
    process.close()


def _exit(code: int | None) -> str:
    """How a process ended: ``"killed by SIGKILL"``, ``"exit code 1"``."""
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def _run_dask(
    problem: Problem,
    points: Sequence[Point],
    settings: PointSettings,
    scheduler: object,
    workers: int | None,
) -> Generator[dict[str, Any], None, None]:
    """Rows as the Dask workers finish them (``scheduler``: an address, a Client, or None)."""
    try:
        import distributed
    except ImportError as error:
        raise SweepError(
            "executor 'dask' needs dask.distributed: pip install 'mwr-opt[dask]'"
        ) from error

    own_client = not isinstance(scheduler, distributed.Client)
    cluster = None
    try:
        if isinstance(scheduler, distributed.Client):
            client = scheduler
        elif scheduler is None:
            cluster = distributed.LocalCluster(
                n_workers=workers or _default_workers(), threads_per_worker=1, processes=True
            )
            client = distributed.Client(cluster)
        else:
            client = distributed.Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as error:
        raise SweepError(f"cannot connect to the Dask scheduler {scheduler!r}: {error}") from error
    run = uuid.uuid4().hex[:8]
    submitted: dict[str, tuple[Any, Point]] = {}  # key → (future, point), while in flight
    try:
        shared = client.scatter(problem, broadcast=True, hash=False)
        threads = max(1, sum(client.nthreads().values()))
        queue = iter(points)

        def submit(point: Point) -> Any:
            key = f"mwr-sweep-{run}-{point.point_id}"
            future = client.submit(evaluate_point, shared, point, settings, key=key, pure=False)
            submitted[key] = (future, point)
            return future

        finished = distributed.as_completed(
            [submit(point) for point in itertools.islice(queue, threads * _WINDOW_PER_WORKER)]
        )
        for future in finished:
            _, point = submitted.pop(future.key)
            try:
                row = future.result()
            except Exception as error:  # the worker died or the task was lost
                row = _failed_row(point, error)
            future.release()
            yield row
            following = next(queue, None)
            if following is not None:
                finished.add(submit(following))
    finally:
        client.cancel([future for future, _ in submitted.values()])
        if own_client:
            client.close()
        if cluster is not None:
            cluster.close()


def _default_workers() -> int:
    """The CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1
