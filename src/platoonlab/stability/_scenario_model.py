"""What a scenario's consensus loop is made of, read once for every stability function: its
gains, and why it leaves the seed's linear model (a leaf module: the certificate and the
measures both read it, neither through the other)."""

from __future__ import annotations

from typing import Any

from platoonlab.errors import PlatoonlabInputError

__all__ = ["beyond_seed_loop", "scenario_gains", "seed_model_reason"]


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


def beyond_seed_loop(scenario: Any, function: str = "stability") -> Any:
    """The consensus loop of a scenario outside the seed's linear model
    (:func:`seed_model_reason`: actuator lag, a wrong nominal model, time-headway spacing),
    linearised (:func:`~platoonlab.stability.linear_loop`); None inside the seed's model.
    The certificate and the measures (:func:`~platoonlab.stability.scenario_margin`, …) read
    it here, so that they describe the same loop.

    Raises
    ------
    PlatoonlabInputError
        Naming ``function``, for a platoon above
        :data:`~platoonlab.stability._linearised.LINEARISED_MAX_FOLLOWERS` followers.
    """
    reason = seed_model_reason(scenario)
    if reason is None:
        return None
    from platoonlab.stability._linearised import LINEARISED_MAX_FOLLOWERS, linear_loop

    n = scenario.n_followers
    if n > LINEARISED_MAX_FOLLOWERS:
        raise PlatoonlabInputError(
            f"{function}: {n} followers with {reason}: the loop is linearised for at most "
            f"{LINEARISED_MAX_FOLLOWERS} followers")
    return linear_loop(scenario)
