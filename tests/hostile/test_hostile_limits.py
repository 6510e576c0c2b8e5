"""The limits behind the refusals: the memory estimate against a measured run, the graph
search against networkx, and a Ctrl-C to a sweep on Dask."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import networkx as nx
import numpy as np
import pandas as pd
import pytest

from platoonlab.errors import TopologyError
from platoonlab.topology import from_matrix

SRC = str(Path(__file__).resolve().parents[2] / "src")


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}


@pytest.mark.parametrize("seed", range(12))
def test_unreachable_followers_agree_with_networkx(seed: int) -> None:
    """The leader's reach (a depth-first search over the links) is networkx's descendants of
    the leader, on random sparse weighted digraphs."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 40))
    adjacency = (rng.random((n, n)) < 1.5 / n) * rng.uniform(0.5, 2.0, (n, n))
    np.fill_diagonal(adjacency, 0.0)
    pinning = (rng.random(n) < 0.15) * 1.0
    graph = nx.DiGraph()
    graph.add_nodes_from(range(n + 1))
    graph.add_edges_from((j + 1, i + 1) for i, j in zip(*np.nonzero(adjacency), strict=True))
    graph.add_edges_from((0, i + 1) for i in np.flatnonzero(pinning))
    expected = sorted(set(range(1, n + 1)) - nx.descendants(graph, 0))
    if expected:
        with pytest.raises(TopologyError) as info:
            from_matrix(adjacency, pinning)
        assert f"follower(s) {', '.join(map(str, expected))} have" in str(info.value)
    else:
        assert from_matrix(adjacency, pinning).unreachable_followers() == []



def test_unreachable_followers_of_a_long_chain() -> None:
    """A predecessor chain of 20,000 followers cut after follower 12,345 (a search 12,345
    links deep): exactly the followers behind the cut are unreachable, as networkx says."""
    n, cut = 20_000, 12_345
    rows = np.arange(1, n)
    keep = rows != cut  # follower cut + 1 (0-based row cut) loses its predecessor
    from scipy import sparse

    adjacency = sparse.csr_array((np.ones(int(keep.sum())), (rows[keep], rows[keep] - 1)),
                                 shape=(n, n))
    pinning = np.zeros(n)
    pinning[0] = 1.0
    graph = nx.DiGraph([(0, 1), *((j + 1, i + 1) for i, j in
                                  zip(rows[keep], rows[keep] - 1, strict=True))])
    graph.add_nodes_from(range(n + 1))
    expected = sorted(set(range(1, n + 1)) - nx.descendants(graph, 0))
    assert expected == list(range(cut + 1, n + 1))
    from platoonlab.topology import Topology

    with pytest.raises(TopologyError) as info:
        Topology(adjacency, pinning, "chain")
    shown = ", ".join(str(i) for i in expected[:20])
    assert f"follower(s) {shown} and {len(expected) - 20} more have" in str(info.value)


MEASURE = """
import platoonlab
from platoonlab.scenarios._budget import run_needs

def status(key):  # a line of /proc/self/status, bytes
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) * 1024

sc = platoonlab.load_scenario("paper-constant").replace(
    duration=1000.0, **{"solver.output_step": 1e-3})
platoonlab.simulate(sc.replace(duration=1.0))  # compile or load the kernel first
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # the peak resident set (VmHWM) starts again from the current one
before = status("VmRSS:")
result = platoonlab.simulate(sc)
result.metrics
print(status("VmHWM:") - before, sum(n.bytes for n in run_needs(sc)))
"""


@pytest.mark.slow
@pytest.mark.skipif(not os.access("/proc/self/clear_refs", os.W_OK),
                    reason="needs Linux's /proc/self/clear_refs to reset the peak memory")
def test_the_memory_estimate_bounds_a_measured_run() -> None:
    """A 1e6-sample run: the peak resident memory it adds (Linux's VmHWM, reset after the
    kernel is loaded, in a fresh process) is below the estimate, and the estimate is not more
    than twice the measurement. Resetting the peak leaves out the compile, which peaks above
    the run when numba's cache is cold."""
    proc = subprocess.run([sys.executable, "-c", MEASURE], capture_output=True, text=True,
                          env=_env(), timeout=1800, check=True)
    measured, estimate = map(float, proc.stdout.split()[-2:])
    assert measured > 100 * 2**20  # the samples dominate: the measurement means something
    assert measured <= estimate <= 2.0 * measured, (measured, estimate)


# each point integrates for about a second (20000 s of the paper's platoon): when two parts are
# written, the rest of the sweep takes ten seconds or more, longer than the Ctrl-C needs to
# arrive (with 200 s points the whole sweep took 0.2 s of work and could end first)
SWEEP = """base = "paper-constant"
[grid]
"controller.beta" = { start = 1.0, stop = 4.0, num = 24 }
"duration" = [20000.0]
[options]
batch_size = 1
output_step = 1.0
"""


@pytest.mark.slow
@pytest.mark.usefixtures("sigint_default_in_children")
def test_ctrl_c_to_a_dask_sweep_is_one_line_exit_130_and_resumable(tmp_path: Path) -> None:
    """SIGINT to the whole process group (what Ctrl-C in a terminal sends: the workers get it
    too) ends the sweep with one line on stderr, no worker traceback, and --resume finishes
    it with every point."""
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "platoonlab.cli", "sweep", str(path), "--out", str(out),
           "--no-progress"]
    proc = subprocess.Popen([*cmd, "--workers", "2"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=_env(),
                            start_new_session=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list((out / "parts").glob("part-*.parquet"))) >= 2:
            break
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    lines = [line for line in err.splitlines() if line.strip()]
    assert proc.returncode == 130, err
    assert lines == ["platoonlab: interrupted; the finished points are kept; --resume runs "
                     "the rest"], err
    assert not (out / "results.parquet").exists()
    done = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, env=_env(),
                          timeout=600)
    assert done.returncode == 0, done.stderr
    assert sorted(pd.read_parquet(out / "results.parquet")["index"]) == list(range(24))
