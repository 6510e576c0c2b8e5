"""§5.3 of the seed: the comparison with [27], here with documented baselines (Figs. 10–13)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from platoonlab.controllers import BASELINES
from platoonlab.reproduce._figures import seed_figures
from platoonlab.reproduce._format import num
from platoonlab.reproduce._records import Block, Bullets, ClaimRow, FigureEntry, Paragraph
from platoonlab.simulation import baseline_spacing_error, simulate_baseline

if TYPE_CHECKING:
    from platoonlab.scenarios import Scenario

_STATEMENTS = {
    "position": "[27] cannot form the platoon; positions overlap (Fig. 10)",
    "gap": "[27]: the gaps fluctuate drastically (Fig. 11)",
    "speed": "[27]: the followers' speed does not converge (Fig. 12)",
    "acceleration": "[27]: frequent acceleration and deceleration (Fig. 13)",
}


def baseline_section(sc: Scenario, out_dir: Path, plot_format: str = "png"
                     ) -> tuple[list[Block], list[FigureEntry], list[ClaimRow]]:
    """§5.3: documented baselines under the seed's delay 0.085|sin t|.

    Parameters
    ----------
    sc : Scenario
        ``paper-varying`` (with the run's duration).
    out_dir : Path
        Where the figures of the first baseline go (Figs. 10–13).
    plot_format : {"png", "pdf", "svg"}
        Their file format.

    Returns
    -------
    text : list of Block
    figures : list of FigureEntry
    rows : list of ClaimRow
    """
    intro = Paragraph(
        "The seed's reference [27] (a robust exponential H∞ controller) cannot be "
        "reconstructed from public sources: its gains and design LMIs are not given in "
        "the seed. We compare instead, under the same delay τ(t) = 0.085|sin t| and the "
        "same nonlinear vehicles, with documented baselines implemented as their authors "
        "specify, with their published gains. Figs. 10–13 show the first of them; these "
        "are **not** [27].")
    items, figures, rows = [], [], []
    for k, controller in enumerate(BASELINES):
        r = simulate_baseline(sc, controller)
        if k == 0:
            figures = seed_figures(r, out_dir, first=10,
                                   case=f"{controller.name} baseline (not [27]), τ = 0.085|sin t|",
                                   statements=_STATEMENTS, plot_format=plot_format)
        own = np.abs(baseline_spacing_error(r, controller))
        items.append(f"**{controller.name}** ({controller.reference}): status `{r.status}`, "
                     f"min gap {num(r.metrics.min_gap, 'm')}, final max |gap − desired gap| "
                     f"{num(float(own[-1].max()), 'm')} (its own spacing policy), peak |a| "
                     f"{num(r.metrics.max_abs_acceleration, 'm/s²')}.")
        rows.append(ClaimRow("§5.3", f"baseline {controller.name} under τ = 0.085|sin t|",
                             "[27] fails to form the platoon",
                             f"{r.status}; final max |gap − desired gap| "
                             f"{num(float(own[-1].max()), 'm')}",
                             None, "a different controller from [27]: no agreement is claimed"))
    return [intro, Bullets(items)], figures, rows
