"""Benchmarks of platoonlab.stability (wall times with time.perf_counter).

Run: ``.venv/bin/python benchmarks/bench_stability.py [--quick]``.
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Callable
from typing import Any

import platoonlab.topology as T
from platoonlab.stability import (
    DelaySystem,
    closed_form_eigenvalues,
    factorised_delay_margin,
    mode_delay_margins,
    platoon_matrices,
    theorem1_bound,
    theorem2_platoon,
)


def _timed(fn: Any) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


class _Rows(list):  # type: ignore[type-arg]
    def __init__(self, on_row: Callable[[dict[str, Any]], None] | None) -> None:
        super().__init__()
        self._on_row = on_row

    def append(self, row: dict[str, Any]) -> None:
        # the common benchmark row (see run_all.py): value = wall time; the computed
        # result goes into the note
        result = row["value"]
        text = f"{result:.6g}" if isinstance(result, float) else str(result)
        row = {**row, "benchmark": f"stability/{row['case']}", "value": row["seconds"],
               "unit": "s", "note": f"result {text} {row['unit']}".strip()}
        super().append(row)
        if self._on_row is not None:
            self._on_row(row)


def run(quick: bool = False,
        on_row: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Run the benchmarks; rows have ``benchmark``, ``value`` (wall time, s), ``unit``, ``note``.

    The full (non-modal) 192 x 192 LMI at n = 16 takes several minutes with CLARABEL through
    cvxpy; quick mode stops at n = 8 and uses 200 followers for the modal Theorem 2.
    """
    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
    rows: list[dict[str, Any]] = _Rows(on_row)
    ev = closed_form_eigenvalues("bidirectional-leader", 100_000)
    m, dt = _timed(lambda: mode_delay_margins(ev, 1.0, 1.0, 1.5))
    rows.append({"case": "exact margin, BDL n=100000, beta=1.5", "value": m.tau, "unit": "s",
                 "seconds": dt})
    n_big = 200 if quick else 1000
    ev = closed_form_eigenvalues("bidirectional-leader", n_big)
    r2, dt = _timed(lambda: theorem2_platoon(None, 1.0, 1.0, 1.5, h=0.0, eigenvalues=ev))
    rows.append({"case": f"Theorem 2 tau*, BDL n={n_big} (modal, h=0)", "value": r2.tau,
                 "unit": "s", "seconds": dt, "status": r2.status})
    for n in (4, 8):  # n = 16 (192 x 192) runs > 10 min with CLARABEL: not benchmarked
        top = T.bidirectional_leader(n)
        A0, A1 = platoon_matrices(top.H, 1.0, 1.0, 1.5)
        modal, dtm = _timed(lambda top=top: theorem2_platoon(top, 1.0, 1.0, 1.5,
                                                             method="modal"))
        tau = 0.95 * modal.tau
        full, dtf = _timed(lambda A0=A0, A1=A1, tau=tau: DelaySystem(A0, A1).lmi(
            "theorem2", tau))
        rows.append({"case": f"Theorem 2 BDL n={n}: modal bisection", "value": modal.tau,
                     "unit": "s", "seconds": dtm})
        rows.append({"case": f"Theorem 2 BDL n={n}: one full {12 * n}x{12 * n} LMI solve",
                     "value": full.status, "unit": "", "seconds": dtf})
    C0, C1 = platoon_matrices(T.complete(4).H, 1.0, 1.0, 4.0)
    t1, dt = _timed(lambda: theorem1_bound(C0, C1, r=2.0))
    rows.append({"case": "Theorem 1 seed §5.1 (SDP best; seed 3.345e-7)", "value": t1.tau,
                 "unit": "s", "seconds": dt})
    em, dt = _timed(lambda: factorised_delay_margin(T.complete(4), 1.0, 1.0, 4.0))
    rows.append({"case": "exact margin seed §5.1", "value": em.tau, "unit": "s", "seconds": dt})
    return rows


def _fmt(r: dict[str, Any]) -> str:
    return f"| {r['case']} | {r['note']} | {r['seconds']:.3f} |"


def main(argv: list[str]) -> None:
    """Print a markdown table (rows are streamed as they complete)."""
    print("| case | result | wall time (s) |")
    print("|---|---|---|", flush=True)
    run(quick="--quick" in argv, on_row=lambda r: print(_fmt(r), flush=True))


if __name__ == "__main__":
    main(sys.argv[1:])
