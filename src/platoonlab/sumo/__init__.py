"""SUMO co-simulation of platoonlab scenarios (``platoonlab sumo``).

SUMO moves the vehicles on a generated straight highway; platoonlab's delayed controller
and nonlinear vehicle model (eq. 8, 10) command them every SUMO step, or (``native``) SUMO's
own CC controller (Plexe's) computes the followers' law from platoonlab's delayed data.
See ``docs/sumo.md``.
"""

from platoonlab.sumo._cli import add_sumo_parser, cli_sumo
from platoonlab.sumo._cosim import (
    DEFAULT_STEP,
    PlatoonController,
    SumoRun,
    start_sumo,
)
from platoonlab.sumo._errors import SumoError
from platoonlab.sumo._native import cc_available, run_sumo_native
from platoonlab.sumo._network import sumo_binary, sumo_home
from platoonlab.sumo._plexe import (
    PLEXE_CONTROLLERS,
    PlexeSetup,
    plexe_check_scenario,
    plexe_setup,
)
from platoonlab.sumo._run import run_sumo

__all__ = [
    "DEFAULT_STEP",
    "PLEXE_CONTROLLERS",
    "PlatoonController",
    "PlexeSetup",
    "SumoError",
    "SumoRun",
    "add_sumo_parser",
    "cc_available",
    "cli_sumo",
    "plexe_check_scenario",
    "plexe_setup",
    "run_sumo",
    "run_sumo_native",
    "start_sumo",
    "sumo_binary",
    "sumo_home",
]
