"""Benchmarks of the compile-once core (issue 21): cold compile, start-up, the Python around
the loop, a large platoon. Every figure is CPU time (user + system) of child processes or of
this process, so it does not depend much on what else the machine runs.

Run: ``python benchmarks/bench_core.py [--quick]``.

* ``core/cold-<scenario>``: CPU of ``platoonlab.simulate(<scenario>)`` in a fresh process,
  the five model variants one after the other on one empty numba cache (linear,
  nonlinear with limits, lossy packets, standstill, heterogeneous): what a new user pays once.
  ``core/cold-total`` sums them.
* ``core/warm-saturation-process``: a whole ``platoonlab simulate saturation`` process, the
  cache warm.
* ``core/import``, ``core/help``: ``python -c "import platoonlab"`` and ``platoonlab --help``.
* ``core/python-around-loop``: ``simulate("paper-constant")`` (default output step), best of
  many warm calls, against the compiled loop alone (``_integrator.integrate``) within them.
* ``core/compile <unit>``: CPU of each compile unit's cold compile (the integrator loop, each
  model type's parts, each law's part), measured around the calls that compile them.
* ``core/n10000``: ``load_scenario`` + ``simulate`` of 10,000 followers (predecessor-leader,
  100 s, output 0.1 s) in a fresh process: CPU and peak resident memory.

Unless ``--quick``, the cold, warm, import and help rows are measured also on main before
issue 21 (commit ``fbd6c6b``, its source taken with ``git archive``, same machine, same run):
``baseline`` and ``ratio`` (baseline / now) are filled. The baseline's cold compile takes
several minutes.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
BASELINE_COMMIT = "fbd6c6b"
"""main before issue 21 (the commit the issue measured)."""
VARIANTS = ("paper-constant", "saturation", "lossy-10hz", "emergency-braking", "heterogeneous")
"""One built-in scenario per model variant: linear; nonlinear with actuator limits; sampled
lossy packets; standstill; per-vehicle parameters."""


def _child_cpu(argv: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(CPU s, peak RSS MB) of one child process running ``argv``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=3600,
                          check=False)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"{argv}: exit {proc.returncode}: {proc.stderr[-800:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, after.ru_maxrss / 1024.0


def _env(src: Path, cache: str) -> dict[str, str]:
    """A child's environment: ``src`` first on the path, numba's cache in ``cache``, no memory
    limit, and Python's bytecode cache on as for a user (a shell with
    ``PYTHONDONTWRITEBYTECODE`` set, as this project's sandbox has, would compile every
    platoonlab module in every child: about 0.2 s each)."""
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=cache)
    env.pop("PLATOONLAB_MAX_MEMORY", None)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _python(code: str) -> list[str]:
    return [sys.executable, "-c", code]


def _simulate(name: str) -> list[str]:
    return _python(f"import platoonlab; platoonlab.simulate({name!r})")


def _cli(*args: str) -> list[str]:
    return _python("import sys; from platoonlab.cli import run; sys.argv = ['platoonlab', "
                   + ", ".join(repr(a) for a in args) + "]; run()")


def _best(fn: Callable[[], float], repeats: int) -> float:
    return min(fn() for _ in range(repeats))


def process_rows(src: Path, repeats: int) -> dict[str, float]:
    """Cold (per variant, one empty cache), warm, import and help CPU for the source ``src``."""
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="platoonlab-bench-cache-") as cache:
        env = _env(src, cache)
        for name in VARIANTS:
            out[f"core/cold-{name}"] = _child_cpu(_simulate(name), env)[0]
        out["core/cold-total"] = sum(out[f"core/cold-{name}"] for name in VARIANTS)
        with tempfile.TemporaryDirectory(prefix="platoonlab-bench-out-") as where:
            target = str(Path(where) / "run")
            out["core/warm-saturation-process"] = _best(
                lambda: _child_cpu(_cli("simulate", "saturation", "--out", target),
                                   env)[0], repeats)
        out["core/import"] = _best(lambda: _child_cpu(_python("import platoonlab"), env)[0],
                                   repeats)
        out["core/help"] = _best(lambda: _child_cpu(_cli("--help"), env)[0], repeats)
    return out


def _baseline_source(where: Path, commit: str = BASELINE_COMMIT) -> Path | None:
    """The source of ``commit`` (default: main before issue 21), extracted from this
    repository's history into ``where`` (None: unavailable)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit, "src"],
                             capture_output=True, check=False)
    if archive.returncode != 0:
        return None
    subprocess.run(["tar", "-x", "-C", str(where)], input=archive.stdout, check=True)
    return where / "src"


def python_around_loop(repeats: int) -> list[dict[str, Any]]:
    """``simulate`` of paper-constant against its compiled loop (CPU, this process, warm)."""
    import platoonlab
    from platoonlab.simulation import _integrator

    sc = platoonlab.load_scenario("paper-constant")
    platoonlab.simulate(sc)  # compile or load
    loop_cpu = [0.0]
    real = _integrator.integrate

    def timed(*args: Any, **kwargs: Any) -> Any:
        t0 = time.process_time()
        try:
            return real(*args, **kwargs)
        finally:
            loop_cpu[0] += time.process_time() - t0

    _integrator.integrate = timed  # type: ignore[assignment]
    try:
        best_total, best_loop = float("inf"), float("inf")
        for _ in range(repeats):
            loop_cpu[0] = 0.0
            t0 = time.process_time()
            platoonlab.simulate(sc)
            total = time.process_time() - t0
            if total < best_total:
                best_total, best_loop = total, loop_cpu[0]
        t0 = time.process_time()
        run = platoonlab.simulate(sc)
        _ = run.metrics, run.energy
        with_reads = time.process_time() - t0
    finally:
        _integrator.integrate = real  # type: ignore[assignment]
    around = best_total - best_loop
    return [{"benchmark": "core/python-around-loop", "value": around, "unit": "s CPU",
             "baseline": best_loop, "ratio": around / best_loop,
             "note": f"simulate('paper-constant') {best_total * 1e3:.2f} ms, of which the "
                     f"compiled loop {best_loop * 1e3:.2f} ms (baseline column; ratio = "
                     f"around / loop, issue 21: <= 1); best of {repeats}; with metrics and "
                     f"energy read {with_reads * 1e3:.2f} ms"}]


UNITS = """
import json, time
import platoonlab
from platoonlab.simulation import _integrator, _parts

spent = {}

def timed(module, name, label):
    real = getattr(module, name)

    def wrapper(*args, **kwargs):
        t0 = time.process_time()
        try:
            return real(*args, **kwargs)
        finally:
            key = label(*args)
            spent[key] = spent.get(key, 0.0) + time.process_time() - t0

    setattr(module, name, wrapper)

timed(_integrator, "compile_loop", lambda *a: "the integrator loop")
timed(_parts, "_model_parts", lambda t: "model parts: " + t.types[0].instance_class.__name__)
timed(_parts, "_law_part", lambda law, t: "law part: " + law.__name__)
for name in ("paper-constant", "saturation", "time-headway"):
    platoonlab.simulate(platoonlab.load_scenario(name).replace(
        **({"controller.kind": "ploeg"} if name == "time-headway" else {})))
print(json.dumps(spent))
"""


def compile_units(src: Path) -> list[dict[str, Any]]:
    """CPU of each compile unit's cold compile, one empty cache (the loop, the two model
    types' parts, the laws the runs use: consensus, Ploeg)."""
    with tempfile.TemporaryDirectory(prefix="platoonlab-bench-cache-") as cache:
        proc = subprocess.run(_python(UNITS), env=_env(src, cache), capture_output=True,
                              text=True, timeout=3600, check=True)
    spent = json.loads(proc.stdout.strip().splitlines()[-1])
    return [{"benchmark": f"core/compile {key}", "value": value, "unit": "s CPU",
             "note": "cold compile of this unit alone (numba front end and LLVM), empty cache"}
            for key, value in sorted(spent.items())]


LARGE = """
import resource, time
t0 = time.process_time()
import platoonlab
sc = platoonlab.load_scenario("paper-constant").replace(**{
    "followers.count": 10000, "topology.kind": "predecessor-leader", "duration": 100.0,
    "solver.output_step": 0.1})
r = platoonlab.simulate(sc)
print(time.process_time() - t0, r.status)
"""


def large_platoon(src: Path) -> list[dict[str, Any]]:
    """10,000 followers in a fresh process (the cache warm from the cold rows)."""
    with tempfile.TemporaryDirectory(prefix="platoonlab-bench-cache-") as cache:
        env = _env(src, cache)
        _child_cpu(_simulate("paper-constant"), env)  # the linear model's parts, compiled
        cpu, rss = _child_cpu(_python(LARGE), env)
    return [{"benchmark": "core/n10000", "value": cpu, "unit": "s CPU",
             "note": f"load_scenario + simulate, 10,000 followers predecessor-leader, 100 s, "
                     f"output 0.1 s, whole process incl. import (issue 21: <= 4 s); peak RSS "
                     f"{rss:.0f} MB (<= 1500)"},
            {"benchmark": "core/n10000-peak-rss", "value": rss, "unit": "MB",
             "note": "the same process's peak resident memory"}]


def run(quick: bool = False, baseline: bool | None = None) -> list[dict[str, Any]]:
    """Every row; the baseline (main before issue 21) unless ``quick`` or ``baseline`` is
    False."""
    baseline = not quick if baseline is None else baseline
    repeats = 3 if quick else 5
    now = process_rows(ROOT / "src", repeats)
    before: dict[str, float] = {}
    if baseline:
        with tempfile.TemporaryDirectory(prefix="platoonlab-baseline-") as where:
            src = _baseline_source(Path(where))
            if src is not None:
                before = process_rows(src, repeats)
    rows = []
    for key, value in now.items():
        row: dict[str, Any] = {"benchmark": key, "value": value, "unit": "s CPU",
                               "note": "fresh process" + (
                                   ", empty numba cache (the variants in order, one cache)"
                                   if key.startswith("core/cold") else ", cache warm")}
        if key in before:
            row.update(baseline=before[key], ratio=before[key] / value,
                       note=row["note"] + f"; baseline: main {BASELINE_COMMIT}")
        rows.append(row)
    rows += compile_units(ROOT / "src")
    rows += python_around_loop(20 if quick else 100)
    if not quick:
        rows += large_platoon(ROOT / "src")
    return rows


if __name__ == "__main__":
    print(json.dumps(run(quick="--quick" in sys.argv), indent=2))
