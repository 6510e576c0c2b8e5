"""§5.1 of the seed: constant delay (``paper-constant``), Figs. 2–5.

The run's claims are those of every seed case (:func:`~._seed_runs.run_claims`); the section's
certificate (Theorem 1) is in :mod:`platoonlab.reproduce._certificates`.
"""

from __future__ import annotations

from platoonlab.reproduce._seed_runs import SeedCase

CASE = SeedCase("§5.1", "paper-constant", first_figure=2, caption="constant delay")
"""The seed's §5.1: r = 2, τ = 3 × 10⁻⁷ s, β = 4."""
