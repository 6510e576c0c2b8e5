"""platoonlab: control of vehicle platoons under communication delay.

Simulate nonlinear platoons (Yang, Tang, Yan & Zhu, IJCAS 2019), certify the delay a
controller tolerates, and reproduce published results.

>>> import platoonlab
>>> scenario = platoonlab.load_scenario("paper-varying")
>>> result = platoonlab.simulate(scenario)
>>> result.status
'ok'
"""

from platoonlab._version import __version__
from platoonlab.design import DesignResult, design
from platoonlab.errors import PlatoonlabInputError, ScenarioError, TopologyError
from platoonlab.scenarios import Scenario, builtin_names, load_scenario
from platoonlab.simulation import SimulationResult, simulate, simulate_batch

__all__ = [
    "DesignResult",
    "PlatoonlabInputError",
    "Scenario",
    "ScenarioError",
    "SimulationResult",
    "TopologyError",
    "__version__",
    "builtin_names",
    "design",
    "load_scenario",
    "simulate",
    "simulate_batch",
]
