"""Scenario files: validated, immutable experiment descriptions and the built-in library."""

from platoonlab.scenarios._load import builtin_description, builtin_names, load_scenario
from platoonlab.scenarios._scenario import (
    ControllerSpec,
    DelaySpec,
    FollowersSpec,
    LeaderSpec,
    Scenario,
    SolverSpec,
    TopologySpec,
    from_mapping,
    set_dotted,
)

__all__ = [
    "ControllerSpec",
    "DelaySpec",
    "FollowersSpec",
    "LeaderSpec",
    "Scenario",
    "SolverSpec",
    "TopologySpec",
    "builtin_description",
    "builtin_names",
    "from_mapping",
    "load_scenario",
    "set_dotted",
]
