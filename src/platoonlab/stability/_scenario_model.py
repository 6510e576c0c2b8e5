"""What a scenario's consensus loop is made of, read once for every stability function: its
gains, and why it leaves the seed's linear model (a leaf module: the certificate and the
measures both read it, neither through the other)."""

from __future__ import annotations

from typing import Any

__all__ = ["scenario_gains", "seed_model_reason"]


def scenario_gains(scenario: Any) -> tuple[float, float, float]:
    """(k_x 1/s³, k_v 1/s², k_a 1/s) of the scenario's consensus law (eq. 13).

    Raises
    ------
    ScenarioError
        Naming ``controller.kind`` for a classic controller (its certificates are its own).
    """
    c = scenario.consensus_controller
    return float(c.position_gain), float(c.speed_gain), float(c.acceleration_gain)


def seed_model_reason(scenario: Any) -> str | None:
    """Why the seed's linear model (ε̇ = C0 ε + C1 ε(t − τ), seed eq. 16) does not describe the
    scenario's loop; None if it does. (Per-vehicle masses and engine time constants do not
    matter while the feedback linearisation is exact.)"""
    reasons = []
    if scenario.actuator.lag > 0:
        reasons.append("actuator lag")
    vehicles = (scenario.vehicle, *scenario.followers.vehicles)
    if scenario.nominal is not None and any(v != scenario.nominal for v in vehicles):
        reasons.append("model mismatch ([nominal])")
    if scenario.spacing_headway > 0:
        reasons.append("time-headway spacing")
    return ", ".join(reasons) or None
