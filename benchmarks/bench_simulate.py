"""Wall-time benchmarks of :func:`platoonlab.simulate`, against jitcdde at matched accuracy.

Run: ``python benchmarks/bench_simulate.py [--quick]`` (or through ``benchmarks/run_all.py``).

Figures (each a dict with ``benchmark, value, unit`` and optional ``baseline, ratio, note``):

* ``simulate/paper-varying``: the seed's §5.2 scenario, 60 s, default accuracy.
* ``simulate/paper-constant-default``: ``simulate(load_scenario("paper-constant"))`` exactly
  as a user calls it (default tolerance and output step, 6,001 samples) vs jitcdde on the same
  platoon at matched accuracy, sampled at the same times.
* ``simulate/constant-n{N}``: the seed's platoon, constant τ = 0.085 s, 60 s, N = 4, 32, 256
  followers; platoonlab at its default tolerance vs jitcdde at the loosest tolerance of a
  scan whose max position error against a fine platoonlab reference (rtol = atol = 1e-13)
  is not larger than platoonlab's. Complete graph for N = 4; bidirectional-leader for 32 and
  256 (the complete graph is *unstable* at τ = 0.085 s for N ≥ 16: H has eigenvalue N + 1).
* ``simulate/bidir-1000``: bidirectional-leader, 1000 followers, 100 s, the seed's
  vanishing delay τ(t) = 0.085|sin t|, output_step = 0.1 s.

Timing: best of ``repeats`` warm calls (``time.perf_counter``); numba's first call (cache load
or JIT compile) and jitcdde's C compilation are measured and reported separately. Ratios are
platoonlab time / jitcdde time measured in the same run (< 1: platoonlab faster).
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import platoonlab

SEED_PATTERN = (4.5, 9.0, 13.5, 28.0)
"""Seed's initial offsets (m) of followers 1..4 ahead of their slots (x = 50, 30, 10, 0 m
against slots 45.5, 21, −3.5, −28 m); repeated cyclically for larger platoons."""
OUTPUT_STEP = 0.1
JITCDDE_TOLS = (1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10)


def seed_platoon(n: int, topology: str = "complete", delay: float | None = 0.085,
                 duration: float = 60.0) -> platoonlab.Scenario:
    """The seed's platoon scaled to ``n`` followers (at rest, ahead of their slots by the seed's
    pattern); constant ``delay`` (s) or, with ``delay=None``, the seed's τ(t) = 0.085|sin t|."""
    base = platoonlab.load_scenario("paper-varying")
    changes: dict[str, Any] = {
        "followers.count": n,
        "followers.positions": [70.0 - 24.5 * i + SEED_PATTERN[(i - 1) % 4]
                                for i in range(1, n + 1)],
        "followers.speeds": [0.0] * n,
        "followers.accelerations": [0.0] * n,
        "topology.kind": topology,
    }
    if delay is not None:
        changes.update({"delay.kind": "constant", "delay.value": delay})
    return base.replace(**changes, duration=duration)


def best_of(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    """Best wall time (s) of ``repeats`` calls, and the last result."""
    best = float("inf")
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def alternating_cpu(calls: tuple[Callable[[], Any], ...], repeats: int) -> list[float]:
    """Best CPU time (s, ``time.process_time``) of each of ``calls``, called in turn
    ``repeats`` times (alternating, so that a change of machine load affects all alike)."""
    best = [float("inf")] * len(calls)
    for _ in range(repeats):
        for i, fn in enumerate(calls):
            t0 = time.process_time()
            fn()
            best[i] = min(best[i], time.process_time() - t0)
    return best


def _first_call(fn: Callable[[], Any]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _max_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.nanmax(np.abs(a - b))) if a.shape == b.shape else float("inf")


def _nonlinear_time(sc: platoonlab.Scenario, repeats: int) -> float:
    """Best time of the nonlinear model's kernel on ``sc`` (warm)."""
    def call() -> Any:
        return platoonlab.simulate(sc, output_step=OUTPUT_STEP, method="dopri5-nonlinear")
    call()
    return best_of(call, repeats)[0]


def bench_paper_varying(repeats: int) -> list[dict[str, Any]]:
    sc = platoonlab.load_scenario("paper-varying")
    first = _first_call(lambda: platoonlab.simulate(sc, output_step=OUTPUT_STEP))
    t, r = best_of(lambda: platoonlab.simulate(sc, output_step=OUTPUT_STEP), repeats)
    t_nl = _nonlinear_time(sc, repeats)
    return [
        {"benchmark": "simulate/paper-varying", "value": t, "unit": "s",
         "nonlinear_kernel_s": t_nl,
         "note": f"60 s, rtol=atol=1e-9, kernel {r.stats.method}, {r.stats.n_steps} steps, "
                 f"{r.stats.n_rejected} rejected, {r.stats.n_iterations} overlap iterations; "
                 f"dopri5-nonlinear {t_nl:.4f} s; target < 0.05 s; "
                 f"first call in process {first:.2f} s (numba cache load/JIT)"},
    ]


def bench_controllers(repeats: int) -> list[dict[str, Any]]:
    """Each classic controller against the consensus law on the same platoon (paper-varying:
    4 followers, 60 s, τ = 0.085|sin t|), same run: the ratio is the issue-13 criterion (< 3)."""
    base = platoonlab.load_scenario("paper-varying")

    def timed(sc: platoonlab.Scenario) -> tuple[float, Any]:
        def call() -> Any:
            return platoonlab.simulate(sc, output_step=OUTPUT_STEP)
        call()
        return best_of(call, repeats)

    t_consensus, _ = timed(base)
    rows = []
    for kind in ("acc", "path-cacc", "ploeg", "plexe-consensus", "flatbed"):
        t, r = timed(base.replace(**{"controller.kind": kind}))
        rows.append({"benchmark": f"simulate/controller-{kind}", "value": t, "unit": "s",
                     "baseline": "consensus (same platoon, same run)",
                     "baseline_value": t_consensus, "ratio": t / t_consensus,
                     "note": f"{r.stats.method}, {r.stats.n_steps} steps; consensus "
                             f"{t_consensus:.4f} s; criterion ratio < 3"})
    return rows


def bench_matched(sc: platoonlab.Scenario, label: str, repeats: int, cache_dir: str,
                  tols: tuple[float, ...] = JITCDDE_TOLS, baseline_repeats: int | None = None,
                  output_step: float | None = OUTPUT_STEP) -> list[dict[str, Any]]:
    """platoonlab (its default tolerance) vs jitcdde (matched error) on ``sc``, both sampled
    every ``output_step`` s (None: the scenario's own ``solver.output_step``)."""
    from baselines import jitcdde_platoon as jp

    def call() -> platoonlab.SimulationResult:
        return platoonlab.simulate(sc, output_step=output_step)

    fine = platoonlab.simulate(sc.replace(**{"solver.rtol": 1e-13, "solver.atol": 1e-13}),
                               output_step=output_step)
    if fine.status != "ok":
        raise RuntimeError(f"{label}: reference {fine.status}")
    t_out = fine.time
    call()  # warm
    t_pl, r_pl = best_of(call, repeats)
    err_pl = _max_err(r_pl.position, fine.position)
    t_nl = _nonlinear_time(sc, repeats)
    topology = sc.topology.kind

    built = jp.build(sc, cache_dir=cache_dir, force=True)
    chosen = None
    scan = []
    for tol in tols:  # loosest tolerance whose error is not larger than platoonlab's
        jr = jp.integrate(built, t_out, rtol=tol, atol=tol, shift_ratio=1e-6)
        err = _max_err(jr.position, fine.position) if jr.status == "ok" else float("inf")
        scan.append((tol, err))
        if err <= err_pl:
            chosen = (tol, err, jr.n_steps)
            break
    if chosen is None:
        tol, err = min(scan, key=lambda p: p[1])
        chosen = (tol, err, -1)
    tol_j, err_j, steps_j = chosen

    def baseline() -> Any:
        return jp.integrate(built, t_out, rtol=tol_j, atol=tol_j, shift_ratio=1e-6)

    def with_reads() -> Any:
        result = call()
        _ = result.metrics, result.energy
        return result

    t_j, _ = best_of(baseline, baseline_repeats or repeats)
    cpu_pl, cpu_full, cpu_j = alternating_cpu((call, with_reads, baseline),
                                              baseline_repeats or repeats)
    return [{
        "benchmark": label, "value": t_pl, "unit": "s", "baseline": t_j, "ratio": t_pl / t_j,
        "cpu_s": cpu_pl, "cpu_with_metrics_energy_s": cpu_full, "jitcdde_cpu_s": cpu_j,
        "speedup_cpu": cpu_j / cpu_pl, "speedup_cpu_with_metrics_energy": cpu_j / cpu_full,
        "platoonlab_error_m": err_pl, "jitcdde_error_m": err_j, "jitcdde_tol": tol_j,
        "jitcdde_compile_s": built.compile_seconds, "jitcdde_steps": steps_j,
        "platoonlab_steps": r_pl.stats.n_steps, "topology": topology,
        "nonlinear_kernel_s": t_nl,
        "note": f"{topology}, τ={sc.delay.param('value')} s, {sc.duration:g} s, "
                f"{t_out.size} samples; platoonlab ({r_pl.stats.method}; "
                f"dopri5-nonlinear {t_nl:.4f} s) rtol=atol=1e-9 (err {err_pl:.1e} m) vs "
                f"jitcdde rtol=atol={tol_j:.0e} (err {err_j:.1e} m, {steps_j} steps); "
                f"jitcdde compile {built.compile_seconds:.1f} s (excluded); CPU, alternating, "
                f"best of {baseline_repeats or repeats}: platoonlab {cpu_pl * 1e3:.2f} ms "
                f"({cpu_j / cpu_pl:.1f}x faster than jitcdde's {cpu_j * 1e3:.1f} ms), with "
                f"metrics and energy read {cpu_full * 1e3:.2f} ms ({cpu_j / cpu_full:.1f}x)",
    }]


def bench_bidir_1000(repeats: int, n: int = 1000) -> list[dict[str, Any]]:
    sc = seed_platoon(n, "bidirectional-leader", delay=None, duration=100.0)
    first = _first_call(lambda: platoonlab.simulate(sc, output_step=OUTPUT_STEP))
    t, r = best_of(lambda: platoonlab.simulate(sc, output_step=OUTPUT_STEP), repeats)
    t_nl = _nonlinear_time(sc, repeats)
    return [{
        "benchmark": f"simulate/bidir-{n}", "value": t, "unit": "s", "nonlinear_kernel_s": t_nl,
        "note": f"bidirectional-leader, {n} followers, 100 s, τ(t)=0.085|sin t|, status "
                f"{r.status}, kernel {r.stats.method} (dopri5-nonlinear {t_nl:.3f} s), "
                f"{r.stats.n_steps} steps, {r.stats.n_iterations} overlap "
                f"iterations; target < 2 s; first call {first:.2f} s",
    }]


def run(quick: bool = False) -> list[dict[str, Any]]:
    """All simulate benchmarks; ``quick``: fewer repeats, no 256-follower case."""
    repeats = 3 if quick else 7
    out = bench_paper_varying(repeats)
    out += bench_controllers(repeats)
    try:
        import jitcdde  # noqa: F401
    except ImportError:
        out.append({"benchmark": "simulate/constant-*", "value": float("nan"), "unit": "s",
                    "note": "jitcdde not installed: matched-accuracy comparison skipped"})
    else:
        with tempfile.TemporaryDirectory(prefix="platoonlab-jitcdde-bench-") as cache:
            out += bench_matched(platoonlab.load_scenario("paper-constant"),
                                 "simulate/paper-constant-default", repeats, cache,
                                 output_step=None)
            out += bench_matched(seed_platoon(4, "complete"), "simulate/constant-n4", repeats,
                                 cache)
            out += bench_matched(seed_platoon(32, "bidirectional-leader"),
                                 "simulate/constant-n32", repeats, cache,
                                 baseline_repeats=2 if quick else 5)
            if not quick:
                # jitcdde costs ~6 ms per step at n = 256 (see RESULTS.md): start the scan at
                # the tolerance matched for n = 32 (same error behaviour), one timed repeat.
                tol32 = out[-1]["jitcdde_tol"]
                tols = tuple(t for t in JITCDDE_TOLS if t <= tol32)
                out += bench_matched(seed_platoon(256, "bidirectional-leader"),
                                     "simulate/constant-n256", 5, cache, tols=tols,
                                     baseline_repeats=1)
    out += bench_bidir_1000(5 if not quick else 2)
    return out


def _print(rows: list[dict[str, Any]]) -> None:
    for r in rows:
        extra = f"  jitcdde {r['baseline']:.4f} s  ratio {r['ratio']:.2f}" if "baseline" in r else ""
        print(f"{r['benchmark']:28s} {r['value']:.4f} {r['unit']}{extra}\n    {r.get('note', '')}")


if __name__ == "__main__":
    _print(run(quick="--quick" in sys.argv[1:]))
