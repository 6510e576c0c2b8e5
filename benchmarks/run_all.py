"""Run every ``benchmarks/bench_*.py`` module's ``run(quick)`` and collect the results.

Usage: ``python benchmarks/run_all.py [--quick] [--only NAME ...]``

Prints a markdown table and writes ``benchmarks/out/results.json`` and
``benchmarks/out/results.md`` (each written to a temporary file and renamed, so a reader never
sees a partial file). A module that fails is reported in the table (``error``) and the others
still run; the exit status is 1 if any module failed.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib.util
import json
import math
import os
import platform
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
OUT = HERE / "out"


def discover() -> list[Path]:
    return sorted(HERE.glob("bench_*.py"))


def load(path: Path) -> Any:
    if str(HERE) not in sys.path:
        sys.path.insert(0, str(HERE))
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        if math.isnan(x):
            return "–"
        return f"{x:.4g}"
    return "" if x is None else str(x)


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| module | benchmark | value | unit | baseline | ratio | note |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        note = str(r.get("note", "")).replace("|", "\\|").replace("\n", " ")
        lines.append(f"| {r.get('module', '')} | {r.get('benchmark', '')} | "
                     f"{_fmt(r.get('value'))} | {r.get('unit', '')} | "
                     f"{_fmt(r.get('baseline'))} | {_fmt(r.get('ratio'))} | {note} |")
    return "\n".join(lines) + "\n"


def _atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if hasattr(x, "item") and callable(x.item):  # numpy scalars
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, int | float | str | bool) or x is None:
        return x
    return str(x)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, smaller cases")
    ap.add_argument("--only", nargs="*", default=None,
                    help="module names to run (e.g. bench_simulate)")
    args = ap.parse_args(argv)

    rows: list[dict[str, Any]] = []
    failed = []
    t_start = time.perf_counter()
    for path in discover():
        if args.only and path.stem not in args.only:
            continue
        print(f"# running {path.stem} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        try:
            module = load(path)
            result = module.run(quick=args.quick)
            for r in result:
                missing = {"benchmark", "value", "unit"} - set(r)
                if missing:
                    raise ValueError(f"result {r!r} lacks keys {sorted(missing)}")
                rows.append({"module": path.stem, **r})
        except Exception as exc:  # keep going; report the failure in the table
            traceback.print_exc()
            failed.append(path.stem)
            rows.append({"module": path.stem, "benchmark": "error", "value": float("nan"),
                         "unit": "", "note": f"{type(exc).__name__}: {exc}"})
        print(f"# {path.stem}: {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)

    meta = {
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "quick": args.quick,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "elapsed_s": time.perf_counter() - t_start,
        "failed": failed,
    }
    table = markdown(rows)
    print(table)
    _atomic_write(OUT / "results.json",
                  json.dumps(_jsonable({"meta": meta, "results": rows}), indent=2) + "\n")
    _atomic_write(OUT / "results.md",
                  f"# Benchmark results\n\n{meta['date']} · {meta['platform']} · "
                  f"{meta['cpu_count']} CPUs · Python {meta['python']}"
                  f"{' · quick' if args.quick else ''}\n\n" + table)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
