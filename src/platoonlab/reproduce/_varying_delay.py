"""§5.2 of the seed: time-varying delay 0.085|sin t| (``paper-varying``), Figs. 6–9.

Besides the claims of every seed case (:func:`~._seed_runs.run_claims`) the section states
that the platoon is in the stable state after 40 s (:func:`settled_claim`); its certificate
(Theorem 2) is in :mod:`platoonlab.reproduce._certificates`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from platoonlab.reproduce._format import num
from platoonlab.reproduce._records import ClaimRow
from platoonlab.reproduce._seed_runs import GAP_CRITERION, SeedCase

if TYPE_CHECKING:
    from platoonlab.simulation import SimulationResult

CASE = SeedCase("§5.2", "paper-varying", first_figure=6, caption="time-varying delay")
"""The seed's §5.2: τ(t) = 0.085|sin t|, β = 1.5."""
SEED_SETTLE_TIME = 40.0
"""s, seed §5.2 ("stable state after 40 s")."""
SETTLE_CRITERION = GAP_CRITERION
"""m: |gap − R| below this counts as "maintains the distance" (as for every seed run)."""


def max_error_after(result: SimulationResult, t0: float) -> float:
    """max |gap − R| (m) over ``t ≥ t0``; NaN if the run ends before ``t0``."""
    k = int(np.searchsorted(result.time, t0))
    return float(np.abs(result.spacing_error[k:]).max()) if k < result.time.size else math.nan


def settled_claim(r: SimulationResult) -> ClaimRow:
    """"Stable state after 40 s", measured over t ≥ 40 s (the window the seed states).

    A run that ends before 40 s (quick mode) cannot check the claim: the row then reports
    the error over the second half of the run, with no agreement flag.
    """
    t_end = float(r.time[-1])
    settling = f"settling time (0.1 m) {num(r.metrics.settling_time, 's')}"
    criterion = f"criterion: |gap − R| < {SETTLE_CRITERION:g} m (2.5 % of Fig. 7's axis)"
    if t_end > SEED_SETTLE_TIME:
        after = max_error_after(r, SEED_SETTLE_TIME)
        return ClaimRow("§5.2", "platoon in the stable state after 40 s", "stable after 40 s",
                        f"max |gap − R| after {SEED_SETTLE_TIME:g} s = {num(after, 'm')}; "
                        + settling, after < SETTLE_CRITERION, criterion)
    t0 = t_end / 2
    after = max_error_after(r, t0)
    return ClaimRow("§5.2", "platoon in the stable state after 40 s", "stable after 40 s",
                    f"the run ends at {t_end:g} s; max |gap − R| after {t0:g} s = "
                    f"{num(after, 'm')}; " + settling, None,
                    criterion + "; not checked: the run is shorter than 40 s")
