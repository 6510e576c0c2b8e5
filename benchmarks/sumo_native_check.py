"""Cross-check: ``platoonlab.simulate`` against SUMO's own CC controller (``sumo --native``).

For each kind SUMO has, the scenario of :func:`platoonlab.sumo.plexe_check_scenario` (5
vehicles, lag 0.5 s, delay 0.1 s, the leader +3 m/s and back) is run by ``simulate`` and by
SUMO's controller at Δt = 0.01 s and 0.005 s; prints the largest gap difference at each Δt
and their ratio (≈ 0.5 for a first-order agreement) and draws ``docs/figures/sumo_native.png``
(gaps of both, and their difference at both steps). Run:
``PYTHONPATH=src python benchmarks/sumo_native_check.py [OUT.png]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import platoonlab
from platoonlab.sumo import PLEXE_CONTROLLERS, plexe_check_scenario, run_sumo

STEPS = (0.01, 0.005)


def gaps(result: platoonlab.SimulationResult, length: float) -> np.ndarray:
    x = result.position
    return x[:, :-1] - x[:, 1:] - length  # type: ignore[no-any-return]


def main(out: Path) -> None:
    kinds = list(PLEXE_CONTROLLERS)
    fig, axes = plt.subplots(2, len(kinds), figsize=(4 * len(kinds), 6), sharex=True)
    print("| kind | SUMO | max abs Δgap, Δt 0.01 s | Δt 0.005 s | ratio |")
    print("|---|---|---|---|---|")
    for col, kind in enumerate(kinds):
        sc = plexe_check_scenario(kind)
        length = sc.vehicle.length
        ref = platoonlab.simulate(sc)
        g_ref = gaps(ref, length)
        diffs = []
        for step in STEPS:
            run = run_sumo(sc, step=step, native=True)
            g = gaps(run.result, length)
            diffs.append(np.abs(g - g_ref).max())
            axes[1, col].plot(ref.time, (g - g_ref).max(axis=1) * 100,
                              label=f"Δt = {step:g} s")
            if step == STEPS[0]:
                for i in range(g.shape[1]):
                    axes[0, col].plot(ref.time, g_ref[:, i], color=f"C{i}", lw=1.5)
                    axes[0, col].plot(run.result.time, g[:, i], color="k", lw=0.8, ls="--")
        name = PLEXE_CONTROLLERS[kind][1]
        print(f"| {kind} | {name} | {diffs[0] * 100:.2f} cm | {diffs[1] * 100:.2f} cm | "
              f"{diffs[1] / diffs[0]:.3f} |")
        axes[0, col].set_title(f"{kind} (SUMO {name})")
        axes[1, col].set_xlabel("t (s)")
        axes[1, col].legend(fontsize=8)
    axes[0, 0].set_ylabel("gaps g_1..g_4 (m)\nsimulate: colour, SUMO: dashed")
    axes[1, 0].set_ylabel("max_i (g_SUMO − g_simulate) (cm)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else
         Path(__file__).resolve().parents[1] / "docs" / "figures" / "sumo_native.png")
