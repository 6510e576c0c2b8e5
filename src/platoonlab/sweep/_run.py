"""Running a sweep in this process or on dask.distributed: tasks, resume, progress (the
files: :mod:`platoonlab.sweep._store`)."""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import pandas as pd

from platoonlab._args import got, require_bool, require_path
from platoonlab._interrupts import deferred_interrupts
from platoonlab._outdir import output_lock, resolve_out
from platoonlab.errors import ArgumentError, ClusterStartError, PlatoonlabInputError, shorten
from platoonlab.scenarios import Scenario
from platoonlab.sweep._cost import IN_PROCESS_MAX_COST, sweep_cost, todo_cost
from platoonlab.sweep._forked import other_threads
from platoonlab.sweep._scheduler import probe_scheduler
from platoonlab.sweep._spec import Point, SweepSpec, load_sweep
from platoonlab.sweep._store import (
    MANIFEST,
    PARTS,
    RESULTS,
    SCRATCH,
    check_out,
    done_indices,
    prepare,
    read_parts,
    sweep_layout,
    write_parquet,
    write_part,
    write_results,
)
from platoonlab.sweep._worker import simulate_points

__all__ = ["ENGINES", "IN_PROCESS_MAX_COST", "MANIFEST", "PARTS", "RESULTS", "SCRATCH",
           "SweepSummary", "check_workers", "choose_engine", "read_parts", "run",
           "run_with_summary", "sweep_cost", "sweep_layout", "write_parquet"]

log = logging.getLogger("platoonlab.sweep")

Engine = Literal["auto", "process", "dask"]
ENGINES: tuple[str, ...] = ("auto", "process", "dask")

@dataclass(frozen=True)
class SweepSummary:
    """What a sweep run did."""

    total: int
    already_done: int
    computed: int
    counts: dict[str, int]
    seconds: float
    results_path: Path
    engine: str = "dask"
    """Where the points ran: ``"process"`` (this process) or ``"dask"``."""

    def lines(self) -> list[str]:
        """Human-readable summary."""
        counts = ", ".join(f"{k}: {v}" for k, v in sorted(self.counts.items()))
        rate = self.computed / self.seconds * 60 if self.seconds > 0 else 0.0
        return [f"{self.total} points ({self.already_done} from earlier runs, "
                f"{self.computed} computed now in {self.seconds:.1f} s, {rate:.0f} points/min, "
                f"{'in this process' if self.engine == 'process' else 'on dask'})",
                f"status: {counts}", f"results: {self.results_path}"]


WORKERS_PER_CORE = 4
"""LocalCluster worker processes per core at most: each is a process of its own, and past one
per core they only share the cores (``--workers 100000`` would start as many)."""


def check_workers(workers: int | None) -> None:
    """Refuse a number of LocalCluster workers that is not a positive integer, or more than
    :data:`WORKERS_PER_CORE` per core of this machine."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise PlatoonlabInputError(f"--workers: must be a positive number of worker "
                                   f"processes, got {shorten(repr(workers))}")
    most = WORKERS_PER_CORE * (os.cpu_count() or 1)
    if workers is not None and workers > most:
        raise PlatoonlabInputError(f"--workers: at most {most} worker processes on this "
                                   f"machine ({WORKERS_PER_CORE} per core), got {workers}; a "
                                   "larger cluster is started apart and given as --scheduler")


FORK_WORKERS = sys.platform == "linux"
"""Whether a LocalCluster's worker processes may be forked from this process (Linux) rather than
spawned (dask's default, and elsewhere). A forked worker starts with platoonlab imported and
the compiled integrator loaded as in this process: on the 2-core machine two workers ran
their first points about 0.5 s after the cluster was asked for, against 5 s for spawned
workers (which import platoonlab and load the kernel from numba's cache each), and closed in
0.05 s instead of 1.5 s (``benchmarks/RESULTS.md``, issue 21). They are forked only from a
process that runs no other thread (:func:`_start_method`)."""

WORKER_START_TIMEOUT = 120.0
"""s: how long a LocalCluster's worker process may take to start and reach the scheduler
(dask's ``death_timeout``; spawned workers took 5–15 s on the loaded 2-core machine). A cluster
whose forked workers did not start in that time is closed and started again with spawned
workers; one whose spawned workers did not start is an error."""


IDLE_HELPER_THREADS = ("Dask-Offload", "tqdm_monitor")
"""Name prefixes of the threads an earlier sweep of this process leaves behind: dask's offload
pool (waiting on its queue) and tqdm's monitor (waiting on an event, waking every 10 s). A
waiting thread holds no lock, so the workers of the next sweep are still forked beside them
(measured: a script's second sweep found these two, and spawned workers cost it 4–5 s more)."""


def _start_method() -> str:
    """How the LocalCluster's nannies start their workers: ``"fork"`` on Linux in a process
    that runs no other thread but :data:`IDLE_HELPER_THREADS`, ``"spawn"`` otherwise.

    A fork copies only the forking thread: a lock another thread held at that moment stays
    locked in the child, and a worker that needs it never starts. A process with threads of
    its own (a notebook's kernel, a test runner, a program's) spawns its workers instead: a
    test worker with several such threads once waited 900 s for a forked worker (CI of stop
    39). In the CLI the sweep's process runs one thread when it asks for its cluster, and only
    dask's own threads when the nannies fork."""
    alone = all(t.name.startswith(IDLE_HELPER_THREADS) for t in other_threads())
    return "fork" if FORK_WORKERS and alone else "spawn"


START_METHOD_KEY = "distributed.worker.multiprocessing-method"
"""dask's setting of how a nanny starts its worker process (``"fork"``, ``"spawn"``)."""

LOCAL_CLUSTER_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
}
"""dask settings of a LocalCluster the sweep starts: no statistical profiler in the workers
(it samples their stacks every 10 ms, for a dashboard the sweep does not start), and the
event-loop, system and memory monitors every 1–2 s instead of every 20–500 ms. Measured on
the 2-core machine, an idle cluster of two workers then costs 0.34 s of CPU per 10 s instead
of 1.2 s (which the workers' points would otherwise share the cores with)."""


def _worker_start(stack: contextlib.ExitStack, method: str) -> None:
    """Set :data:`LOCAL_CLUSTER_CONFIG` and the nannies' start method (:func:`_start_method`)
    for as long as ``stack`` is open (a worker lost and restarted is started the same way);
    dask's configuration is restored when it closes."""
    import dask

    config = {**LOCAL_CLUSTER_CONFIG, START_METHOD_KEY: method}
    stack.enter_context(dask.config.set(config))
    # Python >= 3.12 warns about fork() in a process with threads (the cluster's event loop):
    # the forking thread is the loop's own, which the worker process then runs
    stack.enter_context(warnings.catch_warnings())
    warnings.filterwarnings("ignore", message=".*fork.*", category=DeprecationWarning)


SCHEDULER_HTTP = "127.0.0.1:0"
"""Where the LocalCluster's scheduler serves HTTP (dask starts that server in any case): a free
port of this machine only. dask's default when no dashboard is asked for is port 8787 on every
interface, and when another cluster (a notebook's) holds 8787, dask printed a four-line
warning into the sweep's output, before the one line of a Ctrl-C."""


def _client(scheduler: str | None, workers: int | None,
            stack: contextlib.ExitStack) -> tuple[Any, Any]:
    from dask.distributed import Client

    if scheduler:
        address = probe_scheduler(scheduler)
        try:
            return Client(address, timeout=10), None
        except (OSError, ValueError, TypeError) as exc:
            raise PlatoonlabInputError(f"--scheduler {shorten(scheduler)}: cannot connect "
                                       f"({shorten(str(exc))})") from None
    n = workers or os.cpu_count() or 1
    for method in dict.fromkeys((_start_method(), "spawn")):
        attempt = contextlib.ExitStack()
        _worker_start(attempt, method)
        children = set(multiprocessing.active_children())
        try:
            cluster = _local_cluster(n, method)
        except BaseException as exc:  # RuntimeError, TimeoutError; hung: AssertionError
            attempt.close()
            _stop_children_since(children)
            if not isinstance(exc, Exception):  # a Ctrl-C: no fallback
                raise
            if method == "spawn":
                raise ClusterStartError(_start_failed(n, exc)) from exc
            log.warning("sweep: the forked worker processes did not start (%s); starting "
                        "spawned ones", _why_not_started(exc))
            continue
        stack.enter_context(attempt)
        if method == "fork":  # a worker restarted later: from a process with threads now
            _restarts_spawned(stack)
        return Client(cluster), cluster
    raise AssertionError("unreachable: the spawn attempt returns or raises")


def _start_failed(n: int, exc: BaseException) -> str:
    """The one line of a cluster whose spawned workers did not start. For a script whose text
    does not mention ``__main__`` (so it has no ``if __name__ == "__main__":`` guard), it adds
    that spawned workers run the script's top level again."""
    line = f"sweep: the LocalCluster's {n} worker processes did not start ({_why_not_started(exc)})"
    main = getattr(sys.modules.get("__main__"), "__file__", None)
    try:
        guarded = main is None or "__main__" in Path(main).read_text(errors="replace")
    except OSError:
        guarded = True
    if not guarded:
        line += (f"; spawned workers run the top level of {main} again: keep it under "
                 "'if __name__ == \"__main__\":'")
    return line


def _restarts_spawned(stack: contextlib.ExitStack) -> None:
    """A worker the nanny restarts while the sweep runs is spawned: this process now runs the
    cluster's event loop, its watchers and the parts' writing, and a fork beside them is what
    :func:`_start_method` rules out."""
    import dask

    stack.enter_context(dask.config.set({START_METHOD_KEY: "spawn"}))


def _fresh_offload_pool() -> None:
    """In a forked child: a new dask offload pool (``distributed.utils._offload_executor``).
    The inherited one counts the thread it had started here, which the fork did not copy, so
    it never starts another, and a message dask offloads (those over 10 MiB: a task whose
    scenarios carry a long leader profile) would wait forever in a worker forked by a second
    sweep."""
    utils = sys.modules.get("distributed.utils")
    if getattr(utils, "_offload_executor", None) is None:
        return
    from concurrent.futures import ThreadPoolExecutor

    utils._offload_executor = ThreadPoolExecutor(  # type: ignore[union-attr]
        max_workers=1, thread_name_prefix="Dask-Offload")


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_fresh_offload_pool)


def _why_not_started(exc: BaseException) -> str:
    """Why a LocalCluster did not start, in a few words: dask reports a worker that never
    reported as a ``TimeoutError`` under a ``RuntimeError``, or, when it hung before it could
    report, as an ``AssertionError`` of its nanny's state."""
    cause: BaseException = exc
    while cause.__cause__ is not None:
        cause = cause.__cause__
    if isinstance(exc, AssertionError) or isinstance(cause, TimeoutError):
        return f"no worker had reported after {WORKER_START_TIMEOUT:g} s"
    return shorten(str(exc) or type(exc).__name__)


DASK_WORKER_PROCESS = "Dask Worker process (from Nanny)"
"""The name dask's nannies give their worker processes (``distributed/nanny.py``)."""


def _stop_children_since(children: set[Any]) -> None:
    """Stop the worker processes of a cluster that did not start: this process's children
    named :data:`DASK_WORKER_PROCESS` that are not in ``children``. dask's nanny does not stop
    a worker that hangs before it reports (it waits for the report first)."""
    for child in set(multiprocessing.active_children()) - children:
        if child.name == DASK_WORKER_PROCESS:
            child.kill()
            child.join(timeout=5)


def _local_cluster(n: int, method: str) -> Any:
    """A LocalCluster of ``n`` single-threaded worker processes started by ``method``.

    Worker processes take no SIGINT: a Ctrl-C reaches this process only, which closes the
    cluster; the workers print no traceback. Spawned ones inherit SIGINT ignored, set here
    while they start (it survives their ``exec``). While forked ones start, this process holds
    a SIGINT (:func:`~platoonlab._interrupts.deferred_interrupts`; the children inherit that
    handler, which only records) and acts on it once the start has ended: a Ctrl-C during a
    start that hangs for :data:`WORKER_START_TIMEOUT` is not lost. Outside the main thread
    signals are left as they are. Worker logs are silenced up to CRITICAL: a worker still
    integrating when the cluster closes logs a failed heartbeat as an ERROR with a traceback;
    a failing task reaches this process as its exception anyway. A worker that has not
    reached the scheduler after :data:`WORKER_START_TIMEOUT` is stopped, and the cluster's
    start fails (``RuntimeError``)."""
    from dask.distributed import LocalCluster

    log.debug("sweep: starting a LocalCluster of %d %s worker process%s", n,
              "forked" if method == "fork" else "spawned", "es" if n > 1 else "")

    def start() -> Any:
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                            dashboard_address=SCHEDULER_HTTP, silence_logs=logging.CRITICAL,
                            death_timeout=WORKER_START_TIMEOUT)

    if threading.current_thread() is not threading.main_thread():
        return start()
    if method == "spawn":
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            return start()
        finally:
            signal.signal(signal.SIGINT, previous)
    with deferred_interrupts() as deliver:
        try:
            cluster = start()
        except Exception:
            deliver()  # a Ctrl-C during a start that failed: interrupted, not a fallback
            raise
        try:
            deliver()
        except KeyboardInterrupt:
            cluster.close()
            raise
        return cluster


DASK_LOGGERS = ("distributed", "tornado.application", "asyncio")
"""Loggers that report the closing connections of an interrupted Dask sweep."""


def _close(client: Any, cluster: Any, interrupted: bool) -> None:
    """Close the client and the cluster; after an interrupt, without Dask's log noise (the
    loggers stay silent: the process is ending, and Tornado reports a closed stream from a
    callback that may run after the close)."""
    if interrupted:
        for name in DASK_LOGGERS:
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    client.close()
    if cluster is not None:
        cluster.close()


def run(sweep: SweepSpec | str | Path, out_dir: str | Path = "sweep", *,
        scheduler: str | None = None, workers: int | None = None, resume: bool = False,
        progress: bool = True, engine: Engine = "auto") -> pd.DataFrame:
    """Run a sweep and return one row per point (index, parameters, status, metrics).

    Parameters
    ----------
    sweep : SweepSpec or path
        The sweep (see :func:`load_sweep`).
    out_dir : path
        Where the manifest, the Parquet parts (one per finished task) and ``results.parquet``
        go. Finished tasks are on disk as soon as they complete.
    scheduler : str, optional
        Address of a running dask scheduler (the sweep runs on Dask).
    workers : int, optional
        Worker processes of a LocalCluster on this machine (the sweep runs on Dask; default
        for a Dask run: the number of cores).
    resume : bool
        Finish a sweep in ``out_dir``: only the missing points are run.
    progress : bool
        Progress bar (points done / total, rate, ETA) on stderr.
    engine : {"auto", "process", "dask"}
        ``"process"``: run the tasks one after the other in this process, no cluster.
        ``"dask"``: run them on Dask. ``"auto"`` (default): Dask if ``scheduler`` or
        ``workers`` is given or if the points still to run cost more than
        :data:`IN_PROCESS_MAX_COST` (points × simulated seconds), this process otherwise.
        Both write the same parts and the same rows, bit for bit.

    Returns
    -------
    pandas.DataFrame
    """
    _check_arguments("sweep.run", out_dir, scheduler, resume, progress)
    return run_with_summary(sweep, out_dir, scheduler=scheduler, workers=workers,
                            resume=resume, progress=progress, engine=engine)[0]


def _check_arguments(function: str, out_dir: Any, scheduler: Any, resume: Any,
                     progress: Any) -> None:
    """Refuse, before any work, an ``out_dir`` that is not a non-empty path, a ``scheduler``
    that is not None or a non-empty address, and a ``resume`` or ``progress`` not a bool."""
    if not os.fspath(require_path(out_dir, function, "out_dir")):
        raise ArgumentError(function, "out_dir", "must be a directory name, got ''")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise ArgumentError(function, "scheduler", f"must be the address of a running dask "
                            f"scheduler or None, {got(scheduler)}")
    require_bool(resume, function, "resume")
    require_bool(progress, function, "progress")


def _check_engine(engine: str, scheduler: str | None, workers: int | None) -> None:
    if engine not in ENGINES:
        raise PlatoonlabInputError(f"engine: must be one of {', '.join(ENGINES)}; got {engine!r}")
    if engine == "process" and (scheduler is not None or workers is not None):
        raise PlatoonlabInputError("engine 'process' runs no cluster: "
                                   "do not give --scheduler or --workers")


def choose_engine(spec: SweepSpec, points: list[Point], *, scheduler: str | None = None,
                  workers: int | None = None, engine: str = "auto") -> str:
    """Where :func:`run` runs ``points``.

    Parameters
    ----------
    spec : SweepSpec
    points : list of Point
        The points still to run.
    scheduler : str, optional
    workers : int, optional
    engine : {"auto", "process", "dask"}
        As for :func:`run`.

    Returns
    -------
    str
        ``"process"`` or ``"dask"``.

    Raises
    ------
    PlatoonlabInputError
        For an unknown engine, or ``engine="process"`` with a scheduler or workers.
    """
    return _choose(engine, scheduler, workers, lambda: sweep_cost(spec, points))


def _choose(engine: str, scheduler: str | None, workers: int | None,
            cost: Callable[[], float]) -> str:
    _check_engine(engine, scheduler, workers)
    if engine == "process":
        return "process"
    if engine == "dask" or scheduler is not None or workers is not None:
        return "dask"
    return "dask" if cost() > IN_PROCESS_MAX_COST else "process"


Chunks = Iterator[tuple[list[Point], list[Scenario]]]
"""The tasks still to run, made one at a time: at most ``batch_size`` points each, with the
points' checked scenarios."""


TAIL_BATCHES = 2
"""The last ``TAIL_BATCHES × batch_size`` points of a run go in tasks of a quarter of
``batch_size`` (for a ``batch_size`` of at least :data:`TAIL_MIN_BATCH`): the last tasks then
end close together, instead of one worker computing a whole batch while the others wait (on
the 2-core machine a 100-point task of the seed's platoon at the large-delay end of a grid
takes 0.9 s)."""

TAIL_MIN_BATCH = 16
"""Smallest ``batch_size`` whose last tasks are split (smaller batches are short already)."""


def task_sizes(n_points: int, batch_size: int) -> Iterator[int]:
    """The number of points of each task of a run of ``n_points``: ``batch_size`` each; for a
    ``batch_size`` of at least :data:`TAIL_MIN_BATCH`, the last points (at least
    :data:`TAIL_BATCHES` × ``batch_size``, less than one batch more) in tasks of
    ``ceil(batch_size / 4)``. The same on every engine, so both write the same parts."""
    tail_batches = TAIL_BATCHES if batch_size >= TAIL_MIN_BATCH else 0
    small = -(-batch_size // 4) if tail_batches else batch_size
    head = max(0, (n_points - tail_batches * batch_size) // batch_size) * batch_size
    yield from (batch_size for _ in range(head // batch_size))
    tail = n_points - head
    yield from (small for _ in range(tail // small))
    if tail % small:
        yield tail % small


def _chunks(spec: SweepSpec, todo: range | list[int]) -> Chunks:
    """The points ``todo`` in tasks of :func:`task_sizes`, each with its points' checked
    scenarios (:meth:`~platoonlab.sweep._spec.SweepSpec.task_scenarios`: above
    :data:`~platoonlab.sweep._spec.CHECK_ALL_POINTS` points each task's points are checked
    just before it is handed out)."""
    points = spec.iter_points(todo)
    for size in task_sizes(len(todo), spec.batch_size):
        batch = [next(points) for _ in range(size)]
        yield batch, spec.task_scenarios(batch)


def _task(point_list: list[Point]) -> list[tuple[int, dict[str, Any]]]:
    return [(p.index, p.as_dict()) for p in point_list]


def _run_in_process(spec: SweepSpec, out: Path, chunks: Chunks, bar: Any) -> int:
    """Run the tasks one after the other here; each part is written as its task ends."""
    computed = 0
    for chunk, scenarios in chunks:
        df = simulate_points(spec.base, _task(chunk), spec.output_step, scenarios)
        write_part(out, df, spec)
        computed += len(df)
        bar.update(len(df))
    return computed


IN_FLIGHT_PER_WORKER = 2
"""Tasks handed to Dask ahead per worker thread: enough to keep every worker busy, few
enough that a million-point sweep is not submitted (and pickled) at once."""


def _run_on_dask(spec: SweepSpec, out: Path, chunks: Chunks, bar: Any, client: Any) -> int:
    """Hand the tasks to Dask a few at a time; the client writes each part as its task
    completes and hands out the next."""
    from dask.distributed import as_completed

    # results are gathered on this client's own loop (another client in the same process,
    # e.g. the caller's, must not be involved)
    pending = as_completed(loop=client.loop, with_results=True)

    def submit_next() -> None:
        task = next(chunks, None)
        if task is not None:
            chunk, scenarios = task
            pending.add(client.submit(simulate_points, spec.base, _task(chunk),
                                      spec.output_step, scenarios, pure=False))

    threads = sum(client.nthreads().values()) or 1
    for _ in range(IN_FLIGHT_PER_WORKER * threads):
        submit_next()
    computed = 0
    for _future, df in pending:
        write_part(out, df, spec)
        computed += len(df)
        bar.update(len(df))
        submit_next()
    return computed


def run_with_summary(sweep: SweepSpec | str | Path, out_dir: str | Path = "sweep", *,
                     scheduler: str | None = None, workers: int | None = None,
                     resume: bool = False, progress: bool = True, engine: Engine = "auto"
                     ) -> tuple[pd.DataFrame, SweepSummary]:
    """As :func:`run`, also returning a :class:`SweepSummary`.

    Everything is checked before anything is written: the options, the sweep file and its
    points, a custom law (compiled here once: the workers load it from numba's
    cache), the output directory (its lock: another sweep writing it is refused at once;
    on resume, its manifest and every part are checked to be this sweep's), and the Dask
    scheduler or cluster is connected; only then are ``manifest.json`` and ``parts/``
    written. A failed start leaves ``out_dir`` as it was.
    """
    _check_arguments("sweep.run_with_summary", out_dir, scheduler, resume, progress)
    _check_engine(engine, scheduler, workers)
    check_workers(workers)
    spec = sweep if isinstance(sweep, SweepSpec) else load_sweep(sweep)
    from platoonlab.simulation._simulate import compile_law

    compile_law(spec.base)  # a custom law that does not compile: one error, nothing written
    out = Path(out_dir)
    with output_lock(resolve_out(out), "sweep", str(out_dir)):
        return _run_locked(spec, out, scheduler, workers, resume, progress, engine)


def _run_tasks(spec: SweepSpec, out: Path, todo: range | list[int], done: int, resumed: bool,
               progress: bool, client: Any, cluster: Any) -> int:
    """Write the manifest and run the points ``todo`` (on ``client`` if given, else here);
    the client and the cluster are closed at the end, also on an interrupt. Returns the
    number of points computed."""
    from tqdm import tqdm

    interrupted = False
    existed = out.exists()
    try:
        prepare(spec, out, resumed)
        if not spec.checked_upfront:  # said once the run starts: no note before a refusal
            log.info("sweep: %d points; a cover of them was checked (every grid value, the "
                     "extreme draws), each other point is checked just before it runs",
                     spec.n_points)
        with tqdm(total=spec.n_points, initial=done, unit="pt", desc="sweep",
                  disable=not progress, smoothing=0.1) as bar:
            chunks = _chunks(spec, todo)
            if client is not None:
                return _run_on_dask(spec, out, chunks, bar, client)
            return _run_in_process(spec, out, chunks, bar)
    except BaseException as exc:
        interrupted = True
        if isinstance(exc, PlatoonlabInputError) and not resumed:
            _undo_start(out, existed)
        raise
    finally:
        if client is not None:
            _close(client, cluster, interrupted)


def _undo_start(out: Path, existed: bool) -> None:
    """Remove what a new sweep's start wrote (its manifest, its empty ``parts/`` and scratch
    directory, and ``out`` itself if the start created it) when its first point is refused
    (a custom law that raises or returns NaN at run time) before any part was written; with a
    part written, nothing is removed (the parts are the user's results)."""
    parts = out / PARTS
    if parts.is_dir() and any(parts.iterdir()):
        return
    with contextlib.suppress(OSError):
        if parts.is_dir():
            parts.rmdir()
        (out / MANIFEST).unlink(missing_ok=True)
        scratch = out / SCRATCH
        if scratch.is_dir() and not any(scratch.iterdir()):
            scratch.rmdir()
        if not existed:
            out.rmdir()


def _run_locked(spec: SweepSpec, out: Path, scheduler: str | None, workers: int | None,
                resume: bool, progress: bool, engine: str) -> tuple[pd.DataFrame, SweepSummary]:
    resumed = check_out(spec, out, resume)
    done = done_indices(out, spec) if resumed else set()
    todo = [i for i in range(spec.n_points) if i not in done] if done else range(spec.n_points)
    used = _choose(engine, scheduler, workers,
                   lambda: todo_cost(spec, todo, IN_PROCESS_MAX_COST))
    with contextlib.ExitStack() as stack:  # the workers' start method, while they live
        client, cluster = (_client(scheduler, workers, stack) if todo and used == "dask"
                           else (None, None))
        start = time.perf_counter()
        computed = _run_tasks(spec, out, todo, len(done), resumed, progress, client, cluster)
    results = read_parts(out, spec)
    path = write_results(out, results, spec)
    summary = SweepSummary(spec.n_points, len(done), computed,
                           results["status"].value_counts().to_dict() if len(results) else {},
                           time.perf_counter() - start, path, used)
    return results, summary
