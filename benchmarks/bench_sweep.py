"""Sweep throughput and the wall time of a small sweep, now and before issue 21's sweep work.

Run: ``python benchmarks/bench_sweep.py [--quick]``.

* ``sweep/points-per-minute``: a 2,000-point sweep of the seed's platoon (β × τ grid, 60 s
  runs, batch 100, output 0.05 s) through ``platoonlab.sweep.run(FILE, ...)`` on a LocalCluster
  of one worker per core (the engine ``"auto"`` picks), timed from reading the sweep file
  (``load_sweep``'s checks, the cluster's start and close included) to ``results.parquet``.
  Baseline: a plain loop of ``platoonlab.simulate`` over the same 2,000 points in one process
  (their scenarios built before the clock starts, both kernels compiled), measured in the same
  child process. ``ratio`` = sweep points/min ÷ loop points/min.
* ``sweep/loops-side-by-side``: the same loop split over one forked copy of that process per
  core (every ``cores``-th point each), all started together: the speed-up the cores give a
  sweep with no overhead at all (no start, no Dask, no metrics, no files), the ceiling of
  ``sweep/points-per-minute``'s ratio on this machine. Baseline: the loop.
* ``sweep/vs-loop-building-scenarios``: the same sweep against a loop that builds each point's
  scenario (``spec.scenario(point)``) before simulating it, as a user's own loop must and as the
  sweep's checks do (supplementary: ``sweep/points-per-minute`` keeps the issue's baseline).
* ``sweep/simulate-batch-one-core``: ``simulate_batch`` on every 10th point in that process
  (one core, no Dask), against the same loop; ``nonlinear_baseline``: one
  ``simulate(method="dopri5-nonlinear")`` per point of that sample.
* ``sweep/cli-24-points``: wall time of a whole ``platoonlab -q sweep FILE --out DIR`` process,
  β × τ = 6 × 4 points on paper-constant, figures and the margin curve included, numba's cache
  warm (a first, untimed run warms it), best of the repeats.
* ``sweep/margin-curve-24``: the part of it spent in ``margin_curve`` (exact margins and the
  LMI bounds over the 6 β values), in a fresh process, imports included.

Each figure is measured in child processes, alternately on this tree and, unless ``--quick``,
on the tree before the sweep work (commit :data:`BEFORE_COMMIT`, its ``src`` taken with
``git archive``, on its own numba cache): ``before`` and ``before_ratio`` hold its figures
from the same run. The machine is shared, so the rounds are repeated and the best kept.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench_core import ROOT, _baseline_source

BEFORE_COMMIT = "efa3b12"
"""The tree before issue 21's sweep targets were worked on (the 0.77× of RESULTS.md)."""

SWEEP = """
base = "paper-constant"
[grid]
"controller.beta" = {{ start = 1.5, stop = 6.0, num = {nb} }}
"delay.value" = {{ start = 0.0, stop = 0.06, num = {nt} }}
[options]
batch_size = 100
output_step = 0.05
"""

SMALL = """
base = "paper-constant"
[grid]
"controller.beta" = { start = 1.5, stop = 6.0, num = 6 }
"delay.value" = { start = 0.0, stop = 0.06, num = 4 }
"""
"""The 24-point sweep of issue 21 (output step and batch size: the defaults)."""

CHILD = r'''
import json, multiprocessing, os, sys, time
from pathlib import Path


def _share(scenarios, step, barrier, queue):
    import platoonlab
    barrier.wait()
    t0 = time.perf_counter()
    for sc in scenarios:
        platoonlab.simulate(sc, output_step=step)
    queue.put((t0, time.perf_counter()))


def side_by_side(scenarios, step, cores):
    """Wall time of `cores` forked copies of this process, each looping over every
    `cores`-th point at the same time: what the cores give a sweep with no overhead."""
    ctx = multiprocessing.get_context("fork")
    barrier, queue = ctx.Barrier(cores), ctx.Queue()
    procs = [ctx.Process(target=_share, args=(scenarios[j::cores], step, barrier, queue))
             for j in range(cores)]
    for p in procs:
        p.start()
    spans = [queue.get() for _ in procs]
    for p in procs:
        p.join()
    return max(e for _, e in spans) - min(s for s, _ in spans)


if __name__ == "__main__":
    import platoonlab
    from platoonlab.simulation import simulate_batch
    from platoonlab.sweep import load_sweep, run

    path, out = Path(sys.argv[1]), Path(sys.argv[2])
    spec = load_sweep(path)
    step = spec.output_step
    scenarios = [spec.scenario(p) for p in spec.points()]
    platoonlab.simulate(scenarios[0], output_step=step)
    platoonlab.simulate(scenarios[0], output_step=step, method="dopri5-nonlinear")
    simulate_batch(scenarios[:1], output_step=step)
    t0 = time.perf_counter()
    for sc in scenarios:
        platoonlab.simulate(sc, output_step=step)
    loop = time.perf_counter() - t0
    side = side_by_side(scenarios, step, os.cpu_count() or 1)
    points = spec.points()
    t0 = time.perf_counter()
    for p in points:
        platoonlab.simulate(spec.scenario(p), output_step=step)
    built = time.perf_counter() - t0
    sample = scenarios[::10]
    t0 = time.perf_counter()
    simulate_batch(sample, output_step=step)
    batch = time.perf_counter() - t0
    t0 = time.perf_counter()
    for sc in sample:
        platoonlab.simulate(sc, output_step=step, method="dopri5-nonlinear")
    nonlinear = time.perf_counter() - t0
    import threading
    threads = threading.active_count()  # 1: the sweep's workers are forked
    t0 = time.perf_counter()
    df = run(path, out, progress=False)
    sweep = time.perf_counter() - t0
    print(json.dumps({"n": len(scenarios), "sample": len(sample), "loop": loop, "side": side,
                      "built": built, "threads_at_sweep": threads,
                      "batch": batch, "nonlinear": nonlinear, "sweep": sweep, "rows": len(df),
                      "statuses": df["status"].value_counts().to_dict()}))
'''

MARGIN = r'''
import sys, time
t0 = time.perf_counter()
from platoonlab.scenarios import load_scenario
from platoonlab.sweep import margin_curve
from platoonlab.sweep._spec import decimal_range
margin_curve(load_scenario("paper-constant"), decimal_range(1.5, 6.0, num=6))
print(time.perf_counter() - t0)
'''


def _env(src: Path, cache: str | None) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(src))
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    env.pop("PLATOONLAB_MAX_MEMORY", None)
    return env


def _throughput(env: dict[str, str], sweep: Path, where: Path) -> dict[str, Any]:
    out = Path(tempfile.mkdtemp(prefix="out-", dir=where))
    proc = subprocess.run([sys.executable, "-c", CHILD, str(sweep), str(out / "sweep")],
                          env=env, capture_output=True, text=True, timeout=3600, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"sweep benchmark child: exit {proc.returncode}: {proc.stderr[-800:]}")
    data: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    data["ratio"] = data["loop"] / data["sweep"]
    return data


def _cli_wall(env: dict[str, str], sweep: Path, where: Path) -> float:
    out = Path(tempfile.mkdtemp(prefix="cli-", dir=where)) / "out"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "platoonlab", "-q", "sweep", str(sweep),
                           "--out", str(out)], env=env, capture_output=True, text=True,
                          timeout=3600, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"platoonlab sweep: exit {proc.returncode}: {proc.stderr[-800:]}")
    return wall


def _margin(env: dict[str, str]) -> float:
    proc = subprocess.run([sys.executable, "-c", MARGIN], env=env, capture_output=True,
                          text=True, timeout=3600, check=True)
    return float(proc.stdout.strip().splitlines()[-1])


def _measure(trees: dict[str, dict[str, str]], where: Path, quick: bool
             ) -> dict[str, dict[str, Any]]:
    nb, nt = (20, 30) if quick else (40, 50)  # 600 points: still on Dask
    big, small = where / "sweep.toml", where / "small.toml"
    big.write_text(SWEEP.format(nb=nb, nt=nt))
    small.write_text(SMALL)
    rounds = 1 if quick else 2
    best: dict[str, dict[str, Any]] = {name: {} for name in trees}
    for name, env in trees.items():  # warm each tree's numba cache (the before tree: cold)
        _cli_wall(env, small, where)
    for _ in range(rounds):
        for name, env in trees.items():
            got = _throughput(env, big, where)
            if got["ratio"] > best[name].get("ratio", 0.0):
                best[name].update(got)
    for _ in range(1 if quick else 3):
        for name, env in trees.items():
            wall = _cli_wall(env, small, where)
            best[name]["cli"] = min(wall, best[name].get("cli", float("inf")))
            margin = _margin(env)
            best[name]["margin"] = min(margin, best[name].get("margin", float("inf")))
    return best


def run(quick: bool = False, baseline: bool | None = None) -> list[dict[str, Any]]:
    """The rows of this tree, with the tree before the sweep work in the same run unless
    ``quick`` (or ``baseline`` is False)."""
    baseline = not quick if baseline is None else baseline
    with tempfile.TemporaryDirectory(prefix="platoonlab-bench-sweep-") as tmp:
        where = Path(tmp)
        trees = {"now": _env(ROOT / "src", None)}
        if baseline:
            (where / "before").mkdir()
            src = _baseline_source(where / "before", BEFORE_COMMIT)
            if src is not None:
                trees["before"] = _env(src, str(where / "before-cache"))
        got = _measure(trees, where, quick)
    now, before = got["now"], got.get("before", {})

    def rate(d: dict[str, Any], key: str, n: str = "n") -> float:
        return float(d[n] / d[key] * 60) if d else float("nan")

    sweep_row: dict[str, Any] = {
        "benchmark": "sweep/points-per-minute", "value": rate(now, "sweep"),
        "unit": "points/min", "baseline": rate(now, "loop"), "ratio": now["ratio"],
        "note": f"{now['n']} points of the seed platoon, 60 s each, batch 100, output 0.05 s, "
                f"LocalCluster of {os.cpu_count()} workers, wall {now['sweep']:.1f} s from the "
                "sweep file to results.parquet (load_sweep and the cluster's start included); "
                f"baseline: a loop of simulate() over the same points in one process "
                f"({now['loop']:.1f} s); statuses {now['statuses']}"}
    if before:
        sweep_row.update(before=rate(before, "sweep"), before_baseline=rate(before, "loop"),
                         before_ratio=before["ratio"],
                         note=sweep_row["note"] + f"; before ({BEFORE_COMMIT}, same run): sweep "
                         f"{before['sweep']:.1f} s, loop {before['loop']:.1f} s")
    side_row: dict[str, Any] = {
        "benchmark": "sweep/loops-side-by-side", "value": rate(now, "side"),
        "unit": "points/min", "baseline": rate(now, "loop"), "ratio": now["loop"] / now["side"],
        "note": f"the loop's points split over {os.cpu_count()} forked copies of the process "
                f"running at once ({now['side']:.1f} s wall): the ceiling of the sweep's ratio "
                "(no start, no Dask, no metrics, no files)"}
    built_row: dict[str, Any] = {
        "benchmark": "sweep/vs-loop-building-scenarios", "value": rate(now, "sweep"),
        "unit": "points/min", "baseline": rate(now, "built"), "ratio": now["built"] / now["sweep"],
        "note": f"the sweep against a loop that builds each point's scenario as it goes "
                f"({now['built']:.1f} s), as a user's loop must and as the sweep's checks do: "
                "supplementary; sweep/points-per-minute keeps the issue's baseline (scenarios "
                "built before the clock starts)"}
    rows = [sweep_row, side_row, built_row, {
        "benchmark": "sweep/simulate-batch-one-core", "value": rate(now, "batch", "sample"),
        "unit": "points/min", "baseline": rate(now, "loop"),
        "ratio": rate(now, "batch", "sample") / rate(now, "loop"),
        "nonlinear_baseline": rate(now, "nonlinear", "sample"),
        "note": f"simulate_batch on {now['sample']} points of the same grid in one process "
                "(one core, no Dask); baseline: one simulate() per point; nonlinear_baseline: "
                "one simulate(method='dopri5-nonlinear') per point of the sample"}]
    for key, name, what in (("cli", "sweep/cli-24-points", "a whole `platoonlab -q sweep` "
                             "process, 6 x 4 points, figures and margin curve, cache warm"),
                            ("margin", "sweep/margin-curve-24", "margin_curve over the 6 beta "
                             "values in a fresh process, imports included")):
        row: dict[str, Any] = {"benchmark": name, "value": now[key], "unit": "s wall",
                               "note": what + ", best of the repeats"}
        if before:
            row.update(baseline=before[key], ratio=before[key] / now[key],
                       note=row["note"] + f"; baseline: {BEFORE_COMMIT}, same run")
        rows.append(row)
    return rows


if __name__ == "__main__":
    for result in run(quick="--quick" in sys.argv):
        print(json.dumps(result))
