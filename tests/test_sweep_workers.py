"""The LocalCluster a sweep starts: forked workers (on Linux), the same rows as in this
process, dask's configuration restored afterwards; a bad point still refused up front."""

from __future__ import annotations

import sys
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


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers fork on Linux only")
def test_forked_workers_write_the_rows_of_this_process(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """Two forked workers (they see what this process held when they started) give the
    in-process rows bit for bit, and dask's settings are as before once the sweep ends."""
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
    on_cluster, summary = run_with_summary(path, tmp_path / "dask", workers=2, progress=False)
    assert summary.engine == "dask"
    assert len(seen[0]) == 2 and all(seen[0].values())  # both workers forked from here
    assert seen[1] == sweep_run.LOCAL_CLUSTER_CONFIG
    assert {k: dask.config.get(k) for k in before} == before
    pd.testing.assert_frame_equal(local, on_cluster, check_exact=True)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "local" / "results.parquet"),
                                  pd.read_parquet(tmp_path / "dask" / "results.parquet"),
                                  check_exact=True)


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
