"""§5.1 of the seed: constant delay (``paper-constant``), Figs. 2–5."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import platoonlab
from platoonlab.reproduce._figures import seed_figures
from platoonlab.reproduce._records import ClaimRow, FigureEntry
from platoonlab.reproduce._seed_runs import run_claims

if TYPE_CHECKING:
    from platoonlab.scenarios import Scenario
    from platoonlab.simulation import SimulationResult


def constant_delay(sc: Scenario, out_dir: Path
                   ) -> tuple[SimulationResult, list[FigureEntry], list[ClaimRow]]:
    """Simulate §5.1, draw Figs. 2–5 and check the section's claims.

    Parameters
    ----------
    sc : Scenario
        ``paper-constant`` (with the run's duration).
    out_dir : Path
        Where the figures go.

    Returns
    -------
    result : SimulationResult
    figures : list of FigureEntry
    rows : list of ClaimRow
    """
    r = platoonlab.simulate(sc)
    figures = seed_figures(r, out_dir, first=2, case="constant delay")
    return r, figures, run_claims("§5.1", r)
