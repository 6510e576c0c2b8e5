"""SUMO co-simulation of platoonlab scenarios (``platoonlab sumo``).

SUMO moves the vehicles on a generated straight highway; platoonlab's delayed consensus
controller (eq. 13) and nonlinear vehicle model (eq. 8, 10) command them every SUMO step.
See ``docs/sumo.md``.
"""

from platoonlab.sumo._cli import add_sumo_parser, cli_sumo
from platoonlab.sumo._cosim import (
    DEFAULT_STEP,
    PlatoonController,
    SumoRun,
    run_sumo,
    start_sumo,
)
from platoonlab.sumo._errors import SumoError
from platoonlab.sumo._native import cc_available, run_sumo_native
from platoonlab.sumo._network import sumo_binary, sumo_home

__all__ = [
    "DEFAULT_STEP",
    "PlatoonController",
    "SumoError",
    "SumoRun",
    "add_sumo_parser",
    "cc_available",
    "cli_sumo",
    "run_sumo",
    "run_sumo_native",
    "start_sumo",
    "sumo_binary",
    "sumo_home",
]
