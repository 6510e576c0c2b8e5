"""Issue 12's before/after figures: the same script runs against any tree.

Run it alternately against the pre-refactor tree and the current one, in the same session
(the machine is shared: compare ratios, not absolute times)::

    git -C . worktree add /tmp/before 12d065d
    for tree in /tmp/before .; do PYTHONPATH=$tree/src python benchmarks/bench_issue12.py; done

It prints one JSON line: best-of-N wall times (s) of the public API (``simulate`` at defaults,
with metrics and energy read, on the nonlinear model), the throughput of a 30-point β × τ
``simulate_batch`` with metrics and energy read (points/min), and the integrator alone (the
compiled entry points timed around each call, whichever the tree has).
"""

from __future__ import annotations

import importlib
import json
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import platoonlab
from platoonlab import load_scenario, simulate, simulate_batch

KERNELS = (("platoonlab.simulation._integrator", "integrate"),   # after issue 12
           ("platoonlab.simulation._kernel", "integrate"),       # before: nonlinear kernel
           ("platoonlab.simulation._batch_kernel", "integrate_batch"))  # before: linear
_last: dict[str, float] = {}


def best(fn: Callable[[], Any], repeats: int) -> float:
    """Smallest wall time of ``repeats`` calls, s."""
    out = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t0)
    return out


def _timed_kernels() -> None:
    """Wrap every compiled entry point the tree has, so that ``_last["t"]`` is its time."""
    for module, name in KERNELS:
        try:
            mod = importlib.import_module(module)
        except ImportError:
            continue
        original = getattr(mod, name)

        def timed(*args: Any, _original: Any = original, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            result = _original(*args, **kwargs)
            _last["t"] = time.perf_counter() - t0
            return result

        setattr(mod, name, timed)


def _read(result: platoonlab.SimulationResult) -> None:
    result.metrics  # noqa: B018  (computed on first access in the new tree)
    result.energy  # noqa: B018


def run(repeats: int = 15) -> dict[str, float]:
    """The figures of RESULTS.md's issue-12 table."""
    _timed_kernels()
    pc, pv = load_scenario("paper-constant"), load_scenario("paper-varying")
    sat = load_scenario("saturation")
    few = max(3, repeats // 2)
    out: dict[str, float] = {}
    for name, sc in (("paper-constant", pc), ("paper-varying", pv)):
        for method in ("dopri5", "dopri5-nonlinear"):
            simulate(sc, method=method)
            kernel = float("inf")
            for _ in range(repeats if method == "dopri5" else few):
                result = simulate(sc, method=method)
                kernel = min(kernel, _last["t"])
            out[f"integrate/{name}/{method}"] = kernel
            out[f"steps/{name}/{method}"] = result.stats.n_steps
    _read(simulate(pc))
    out["simulate/paper-constant"] = best(lambda: simulate(pc), repeats)
    out["simulate+metrics/paper-constant"] = best(lambda: _read(simulate(pc)), repeats)
    out["simulate-nonlinear/paper-constant"] = best(
        lambda: simulate(pc, method="dopri5-nonlinear"), few)
    out["simulate/paper-varying"] = best(lambda: simulate(pv), repeats)
    out["simulate+metrics/paper-varying"] = best(lambda: _read(simulate(pv)), repeats)
    out["simulate-nonlinear/paper-varying"] = best(
        lambda: simulate(pv, method="dopri5-nonlinear"), few)
    out["simulate/saturation"] = best(lambda: simulate(sat), few)
    points = [pc.replace(**{"controller.beta": b, "delay.value": d})
              for b in np.linspace(1.5, 6.0, 6) for d in np.linspace(0.0, 0.06, 5)]

    def batch() -> None:
        for r in simulate_batch(points, output_step=0.05):
            _read(r)

    batch()
    out["batch30+metrics/points-per-min"] = len(points) * 60.0 / best(batch, max(3, repeats // 4))
    return out


if __name__ == "__main__":
    print(json.dumps(run(int(sys.argv[1]) if len(sys.argv) > 1 else 15)))
