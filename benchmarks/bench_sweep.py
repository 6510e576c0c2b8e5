"""Sweep throughput: points per minute for the seed's platoon (60 s runs) on this machine.

Baseline: one ``platoonlab.simulate`` per point in a plain loop (one process), measured in the
same run. The sweep: ``platoonlab.sweep.run`` on a LocalCluster with one worker per core and
the file's batch size (cluster start-up included). Also: ``platoonlab.simulate_batch`` on the
same sample in this process (one core, no Dask), to separate the integrator from the engine,
and one ``simulate(method="dopri5-nonlinear")`` per point (the nonlinear model's kernel).
Both kernels are compiled (numba cache) before anything is timed.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import platoonlab
from platoonlab.sweep import load_sweep
from platoonlab.sweep import run as run_sweep

SWEEP = """
base = "paper-constant"
[grid]
"controller.beta" = {{ start = 1.5, stop = 6.0, num = {nb} }}
"delay.value" = {{ start = 0.0, stop = 0.06, num = {nt} }}
[options]
batch_size = 100
output_step = 0.05
"""


def run(quick: bool = False) -> list[dict[str, Any]]:
    """Points per minute, sweep vs one simulate per point (either kernel)."""
    nb, nt = (10, 20) if quick else (40, 50)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "sweep.toml"
        path.write_text(SWEEP.format(nb=nb, nt=nt))
        spec = load_sweep(path)
        points = spec.points()
        # baseline: simulate per point, in-process, one core (warm kernels)
        platoonlab.simulate(spec.scenario(points[0]), output_step=spec.output_step)
        platoonlab.simulate_batch([spec.scenario(points[0])], output_step=spec.output_step)
        sample = points[:: max(1, len(points) // 200)]
        scenarios = [spec.scenario(p) for p in sample]
        t0 = time.perf_counter()
        for sc in scenarios:
            platoonlab.simulate(sc, output_step=spec.output_step)
        single = len(sample) / (time.perf_counter() - t0) * 60
        t0 = time.perf_counter()
        for sc in scenarios:
            platoonlab.simulate(sc, output_step=spec.output_step, method="dopri5-nonlinear")
        nonlinear = len(sample) / (time.perf_counter() - t0) * 60
        t0 = time.perf_counter()
        platoonlab.simulate_batch(scenarios, output_step=spec.output_step)
        one_core = len(sample) / (time.perf_counter() - t0) * 60
        t0 = time.perf_counter()
        df = run_sweep(spec, Path(tmp) / "out", progress=False)
        wall = time.perf_counter() - t0
    rate = len(df) / wall * 60
    counts = df["status"].value_counts().to_dict()
    return [
        {"benchmark": "sweep/points-per-minute", "value": rate, "unit": "points/min",
         "baseline": single, "ratio": rate / single,
         "nonlinear_baseline": nonlinear,
         "note": f"{len(df)} points of the seed platoon, 60 s each, 2 workers, batch 100, "
                 f"wall {wall:.1f} s incl. LocalCluster start; statuses {counts}; baseline = "
                 "one simulate() per point in one process (the linear kernel); with the "
                 f"nonlinear model's kernel {nonlinear:.0f} points/min (target >= 5000 "
                 "points/min)"},
        {"benchmark": "sweep/simulate-batch-one-core", "value": one_core, "unit": "points/min",
         "baseline": single, "ratio": one_core / single,
         "note": f"simulate_batch on {len(sample)} points of the same grid in this process "
                 "(one core, no Dask); baseline = one simulate() per point"},
    ]


if __name__ == "__main__":
    for row in run():
        print(row)
