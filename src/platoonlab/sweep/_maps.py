"""Certificate curves to draw over a β–τ stability map."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from platoonlab.scenarios import Scenario
from platoonlab.stability import factorised_delay_margin, modal_max_delay


def margin_curve(base: Scenario, betas: Sequence[float],
                 criteria: Sequence[str] = ("theorem2", "wirtinger"),
                 n_lmi: int = 12) -> pd.DataFrame:
    """Exact constant-delay margin and LMI bounds (s) of ``base``'s platoon over β.

    Parameters
    ----------
    base : Scenario
        Topology and position/speed gains come from it; β (the acceleration gain) varies.
    betas : sequence of float
    criteria : sequence of str
        LMI criteria (modal decomposition; H must be symmetric, otherwise they are skipped).
    n_lmi : int
        LMI bounds are computed on this many β values spread over the range (they cost
        seconds each); the exact margin on every β.

    Returns
    -------
    pandas.DataFrame
        Columns ``beta``, ``exact_margin`` and one per criterion (NaN where not computed).
    """
    H = base.build_topology().H
    c = base.consensus_controller
    beta = np.asarray(sorted({float(b) for b in betas}))
    df = pd.DataFrame({"beta": beta})
    df["exact_margin"] = [factorised_delay_margin(H, c.position_gain, c.speed_gain, b).tau
                          for b in beta]
    symmetric = bool(np.allclose(H, H.T))
    pick = set(np.unique(np.linspace(0, beta.size - 1, min(n_lmi, beta.size)).round()
                         .astype(int)).tolist())
    for crit in criteria:
        df[crit] = [modal_max_delay(H, c.position_gain, c.speed_gain, b, crit)
                    if (symmetric and k in pick) else np.nan for k, b in enumerate(beta)]
    return df
