"""Which parts of a scenario the seed's model does not have (its §6 future work).

Used by the tools that implement the seed's model only (baseline controllers, SUMO
co-simulation, the delay certificates) to say what they leave out.
"""

from __future__ import annotations

from typing import Any

from platoonlab.errors import PlatoonlabInputError


def beyond_seed_features(scenario: Any) -> tuple[str, ...]:
    """Names of the scenario's parts beyond the seed's model (empty: the seed's model).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    tuple of str
        Table names as in the file (``"[actuator]"``, ``"spacing.policy = time-headway"``).
    """
    out = []
    if scenario.actuator.active:
        out.append("[actuator]")
    if scenario.communication is not None:
        out.append("[communication]")
    if scenario.sensors.active:
        out.append("[sensors]")
    if scenario.topology.schedule:
        out.append("[[topology.schedule]]")
    if scenario.topology.failures is not None and scenario.topology.failures.rate > 0:
        out.append("[topology.failures]")
    if scenario.leader.profile is not None:
        out.append("[leader.profile]")
    if scenario.spacing_headway > 0:
        out.append("spacing.policy = time-headway")
    return tuple(out)


def require_seed_model(scenario: Any, tool: str,
                       error: type[Exception] = PlatoonlabInputError) -> None:
    """Raise ``error`` (one line naming the tables) if the scenario uses parts beyond the
    seed's model, for a ``tool`` that implements the seed's model only."""
    unsupported = beyond_seed_features(scenario)
    if unsupported:
        raise error(f"{tool} runs the seed's model only; remove {', '.join(unsupported)} "
                    f"from {scenario.source}")


__all__ = ["beyond_seed_features", "require_seed_model"]
