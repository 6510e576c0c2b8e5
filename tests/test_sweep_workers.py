"""The LocalCluster a sweep starts: forked workers (on Linux), the same rows as in this
process, dask's configuration restored afterwards; a bad point still refused up front."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import dask
import distributed  # noqa: F401  (the distributed.* defaults of dask.config)
import pandas as pd
import pytest

from platoonlab.errors import ScenarioError
from platoonlab.sweep import _run as sweep_run
from platoonlab.sweep import run_with_summary
from sweep_files import SMALL
from sweep_files import write_sweep as _write

_MARK = "set in the sweep's process before its cluster started"


def _worker_sees_mark() -> bool:
    return getattr(sweep_run, "_test_mark", None) == _MARK


def test_workers_of_a_process_with_threads_are_spawned(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """A process that runs another thread (here one holding a lock all along: a fork would
    copy it locked) spawns its workers: they do not see what this process set before the
    cluster started. They give the in-process rows bit for bit, and dask's settings are as
    before once the sweep ends."""
    path = _write(tmp_path, SMALL.format(num=5, batch=2))  # 10 points, 5 tasks
    local, _ = run_with_summary(path, tmp_path / "local", progress=False)
    monkeypatch.setattr(sweep_run, "_test_mark", _MARK, raising=False)
    seen: list[dict[str, Any]] = []
    on_dask = sweep_run._run_on_dask

    def spy(spec: Any, out: Path, chunks: Any, bar: Any, client: Any) -> int:
        seen.append(client.run(_worker_sees_mark))
        seen.append({k: dask.config.get(k) for k in sweep_run.LOCAL_CLUSTER_CONFIG})
        return on_dask(spec, out, chunks, bar, client)

    monkeypatch.setattr(sweep_run, "_run_on_dask", spy)
    before = {k: dask.config.get(k) for k in
              [*sweep_run.LOCAL_CLUSTER_CONFIG, "distributed.worker.multiprocessing-method"]}
    held, done = threading.Lock(), threading.Event()
    holder = threading.Thread(target=lambda: held.acquire() and done.wait(), daemon=True)
    holder.start()
    try:
        on_cluster, summary = run_with_summary(path, tmp_path / "dask", workers=2,
                                               progress=False)
    finally:
        done.set()
        holder.join()
    assert summary.engine == "dask"
    assert len(seen[0]) == 2 and not any(seen[0].values())  # spawned: a fresh interpreter
    assert seen[1] == sweep_run.LOCAL_CLUSTER_CONFIG
    assert {k: dask.config.get(k) for k in before} == before
    pd.testing.assert_frame_equal(local, on_cluster, check_exact=True)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "local" / "results.parquet"),
                                  pd.read_parquet(tmp_path / "dask" / "results.parquet"),
                                  check_exact=True)


def test_a_sweep_run_from_another_thread_starts_its_cluster(tmp_path: Path) -> None:
    """``sweep.run`` called outside the main thread (a GUI's or a pool's worker thread) runs on
    its spawned workers and gives the in-process rows; before, setting SIGINT there raised
    ``ValueError: signal only works in main thread``."""
    path = _write(tmp_path, SMALL.format(num=2, batch=2))
    local, _ = run_with_summary(path, tmp_path / "local", progress=False)
    got: dict[str, Any] = {}

    def job() -> None:
        try:
            got["rows"] = run_with_summary(path, tmp_path / "dask", workers=1,
                                           progress=False)[0]
        except BaseException as exc:  # reported below, in the test's thread
            got["error"] = exc

    worker = threading.Thread(target=job)
    worker.start()
    worker.join(timeout=300)
    assert "error" not in got, repr(got.get("error"))
    pd.testing.assert_frame_equal(local, got["rows"], check_exact=True)


_HANG_FORKS = """
import os, time

from platoonlab.sweep import _run as sweep_run

HANG = {"workers": False}


def _hang_in_a_forked_child():
    # as a lock held by another thread at the fork would make a forked worker wait
    if HANG["workers"]:
        time.sleep(3600)


def hang_forks_from_the_cluster_start(hang, started_file=None):
    # from the cluster's start on (not before: load_sweep's checks fork too), every child
    # forked sleeps for an hour if `hang`; `started_file` is touched when the start begins
    os.register_at_fork(after_in_child=_hang_in_a_forked_child)
    start_cluster = sweep_run._local_cluster

    def hanging_start(n, method):
        HANG["workers"] = hang
        if started_file is not None:
            with open(started_file, "a"):
                pass
        return start_cluster(n, method)

    sweep_run._local_cluster = hanging_start
"""
"""Script text: forked workers that hang, as :data:`_FRESH_PROCESS` and
:data:`_CLI_HANGING_WORKERS` use them (spawned ones are not forked copies of the process, and
do not run its fork handlers)."""

_FRESH_PROCESS = _HANG_FORKS + """
import json, logging, multiprocessing, sys

import pandas as pd

from platoonlab.sweep import run_with_summary


def _worker_sees_mark():
    return getattr(sweep_run, "_test_mark", None) == "set before the cluster"


def main():
    sweep_run._test_mark = "set before the cluster"
    sweep_run.WORKER_START_TIMEOUT = 8.0
    hang_forks_from_the_cluster_start(os.environ.get("HANG_FORKED_WORKERS") == "1")
    seen = []
    on_dask = sweep_run._run_on_dask

    def spy(spec, out, chunks, bar, client):
        seen.append(client.run(_worker_sees_mark))
        return on_dask(spec, out, chunks, bar, client)

    sweep_run._run_on_dask = spy
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    rows, summary = run_with_summary(sys.argv[1], sys.argv[2], workers=2, progress=False)
    local = run_with_summary(sys.argv[1], sys.argv[3], engine="process", progress=False)[0]
    pd.testing.assert_frame_equal(local, rows, check_exact=True)
    left = [child.name for child in multiprocessing.active_children()]
    print(json.dumps({"engine": summary.engine, "workers_saw_mark": list(seen[0].values()),
                      "children_left": left}))


if __name__ == "__main__":
    main()
"""
"""A sweep on 2 workers in a fresh, single-threaded process; with ``HANG_FORKED_WORKERS=1``
every child forked once the cluster is asked for sleeps for an hour before it does anything."""


def _fresh_process_sweep(tmp_path: Path, hang: bool) -> tuple[dict[str, Any], str]:
    script = tmp_path / "fresh.py"
    script.write_text(_FRESH_PROCESS)
    path = _write(tmp_path, SMALL.format(num=3, batch=2))
    env = {**os.environ, "HANG_FORKED_WORKERS": "1" if hang else "0"}
    proc = subprocess.run([sys.executable, str(script), str(path), str(tmp_path / "dask"),
                           str(tmp_path / "local")], capture_output=True, text=True,
                          env=env, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.splitlines()[-1]), proc.stderr


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers fork on Linux only")
def test_a_single_threaded_process_forks_its_workers(tmp_path: Path) -> None:
    """A process that runs one thread when it asks for the cluster (the CLI's) forks its
    workers: they see what it set before (and start with platoonlab loaded); same rows."""
    report, stderr = _fresh_process_sweep(tmp_path, hang=False)
    assert report == {"engine": "dask", "workers_saw_mark": [True, True], "children_left": []}
    assert "did not start" not in stderr


_TWO_SWEEPS_NO_GUARD = """
import json, sys

from platoonlab.sweep import _run as sweep_run
from platoonlab.sweep import run_with_summary

sweep_run._test_mark = "set before the cluster"
seen = []
on_dask = sweep_run._run_on_dask


async def offload_in_worker():
    import asyncio

    from distributed.utils import offload

    try:
        return await asyncio.wait_for(offload(lambda: "ok"), 20)
    except asyncio.TimeoutError:
        return "offload hung"


def spy(spec, out, chunks, bar, client):
    import dask

    marks = client.run(lambda: getattr(sweep_run, "_test_mark", None) == "set before the cluster")
    seen.append({"forked": sorted(marks.values()),
                 "offload": sorted(client.run(offload_in_worker).values()),
                 "restarts": dask.config.get("distributed.worker.multiprocessing-method")})
    return on_dask(spec, out, chunks, bar, client)


sweep_run._run_on_dask = spy
for k in range(2):
    run_with_summary(sys.argv[1], sys.argv[2] + str(k), workers=2, progress=False)
print(json.dumps(seen))
"""
"""Two sweeps on 2 workers from a script without ``if __name__ == "__main__":`` (a spawned
worker runs such a script's top level again)."""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers fork on Linux only")
def test_a_scripts_second_sweep_forks_its_workers_too(tmp_path: Path) -> None:
    """The threads a first sweep leaves behind (dask's offload pool, tqdm's monitor) are idle:
    the second sweep of a plain script still forks its workers, so a script without a main
    guard runs both (spawned workers would run its top level again, and fail). A worker forked
    by the second sweep offloads (dask's pool, whose thread the fork did not copy, is new in
    the child: the offload hung before), and a worker restarted later would be spawned."""
    script = tmp_path / "two.py"
    script.write_text(_TWO_SWEEPS_NO_GUARD)
    path = _write(tmp_path, SMALL.format(num=2, batch=2))
    proc = subprocess.run([sys.executable, str(script), str(path), str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    sweep = {"forked": [True, True], "offload": ["ok", "ok"], "restarts": "spawn"}
    assert json.loads(proc.stdout.splitlines()[-1]) == [sweep, sweep]


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers fork on Linux only")
def test_forked_workers_that_never_start_are_replaced_by_spawned_ones(tmp_path: Path) -> None:
    """Forked workers that hang (CI of stop 39 waited 900 s for one) are stopped after the
    start timeout (8 s here), and the sweep runs on spawned workers, with one warning line;
    the rows are those of the in-process run."""
    report, stderr = _fresh_process_sweep(tmp_path, hang=True)
    # the hung forked workers were stopped, not left asleep until this process ends
    assert report == {"engine": "dask", "workers_saw_mark": [False, False], "children_left": []}
    warned = [line for line in stderr.splitlines() if "did not start" in line]
    assert len(warned) == 1 and warned[0].startswith("sweep: the forked worker processes did "
                                                     "not start (")
    assert warned[0].endswith("starting spawned ones")


_CLI_HANGING_WORKERS = _HANG_FORKS + """
import sys

if __name__ == "__main__":
    sweep_run.WORKER_START_TIMEOUT = float(os.environ["WORKER_START_TIMEOUT"])
    # the file tells the test it may send its Ctrl-C now
    hang_forks_from_the_cluster_start(True, os.environ["STARTED_FILE"])
    from platoonlab.cli import main

    sys.exit(main(sys.argv[1:]))
"""
"""The CLI, its forked workers hanging (and its spawned ones given ``WORKER_START_TIMEOUT``)."""


def _cli_with_hanging_workers(tmp_path: Path, timeout: float) -> subprocess.Popen[str]:
    script = tmp_path / "cli.py"
    script.write_text(_CLI_HANGING_WORKERS)
    path = _write(tmp_path, SMALL.format(num=3, batch=2))
    return subprocess.Popen([sys.executable, str(script), "sweep", str(path), "--out",
                             str(tmp_path / "out"), "--workers", "2", "--no-progress"],
                            env={**os.environ, "WORKER_START_TIMEOUT": str(timeout),
                                 "STARTED_FILE": str(tmp_path / "started")},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


@pytest.mark.slow
@pytest.mark.usefixtures("sigint_default_in_children")
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers fork on Linux only")
def test_a_ctrl_c_while_forked_workers_hang_ends_the_sweep(tmp_path: Path) -> None:
    """A Ctrl-C (SIGINT to the process group) 1 s into a start whose forked workers hang is
    held until the start gives up (8 s), then ends the command: exit 130, one line, no
    spawned fallback, nothing written. Before, SIGINT was ignored during the start and lost:
    the sweep ran to its end with exit 0."""
    import signal
    import time

    proc = _cli_with_hanging_workers(tmp_path, 8.0)
    started = tmp_path / "started"
    deadline = time.monotonic() + 240  # the imports: seconds on a loaded machine
    while not started.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert started.exists(), "the cluster's start was never reached"
    time.sleep(1.0)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr[-2000:]
    lines = stderr.strip().splitlines()
    assert lines[-1].startswith("platoonlab: interrupted"), stderr[-2000:]
    assert "spawned" not in stderr and "Traceback" not in stderr
    assert not (tmp_path / "out" / "results.parquet").exists()


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers fork on Linux only")
def test_workers_that_never_start_are_one_line_and_exit_2(tmp_path: Path) -> None:
    """Forked workers that hang and spawned ones given 0.2 s to start: the fallback's warning,
    then one error line naming the cause, exit 2, no traceback."""
    proc = _cli_with_hanging_workers(tmp_path, 0.2)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 2, stderr[-2000:]
    errors = [line for line in stderr.splitlines() if line.startswith("platoonlab: error:")]
    assert errors == [stderr.strip().splitlines()[-1]]
    assert errors[0].startswith("platoonlab: error: sweep: the LocalCluster's 2 worker "
                                "processes did not start (no worker had reported after 0.2 s)")
    assert "Traceback" not in stderr


def test_a_bad_point_among_many_is_named_before_anything_runs(tmp_path: Path) -> None:
    """Every point is checked when the sweep is read (each point reads again only the tables
    its keys change, and those that depend on them): the one bad combination of 2,000 is
    named, with its index and values. Here a short duration makes [solver]'s output step too
    long, a table the sweep does not vary."""
    text = """
base = "paper-constant"
[grid]
"controller.beta" = { start = 1.5, stop = 6.0, num = 40 }
duration = [60.0, 30.0, 0.001, 45.0]
"delay.value" = { start = 0.0, stop = 0.06, num = 13 }
"""
    out = tmp_path / "out"
    with pytest.raises(ScenarioError) as err:
        run_with_summary(_write(tmp_path, text), out, progress=False)
    assert err.value.key == 'grid."controller.beta"'
    assert err.value.reason.startswith("point 26 (controller.beta = 1.5, duration = 0.001, "
                                       "delay.value = 0.0) is not a valid scenario: "
                                       "solver.output_step: must be <= duration")
    assert not out.exists()


def test_a_busy_dashboard_port_prints_nothing(tmp_path: Path) -> None:
    """Another cluster's dashboard on dask's default port 8787 (a notebook's): the sweep's
    LocalCluster serves its HTTP on a free local port instead, without dask's four-line
    "Port 8787 is already in use" warning."""
    import socket
    import warnings

    path = _write(tmp_path, SMALL.format(num=2, batch=2))
    with socket.socket() as busy:
        busy.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            busy.bind(("0.0.0.0", 8787))
        except OSError:  # held already (another test's cluster): busy all the same
            pass
        else:
            busy.listen()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            run_with_summary(path, tmp_path / "out", workers=1, progress=False)
    assert not [w for w in caught if "already in use" in str(w.message)]
