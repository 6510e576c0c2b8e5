"""The literature's baselines on a scenario: a thin wrapper over :func:`simulate`.

A classic controller is a ``[controller] kind`` like any other
(:mod:`platoonlab.controllers`); ``simulate_baseline(scenario, controller)`` is
``simulate(scenario.replace(controller=controller))``, kept for the code written against it.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from platoonlab.controllers import ClassicController
from platoonlab.scenarios import Scenario
from platoonlab.simulation._result import SimulationResult
from platoonlab.simulation._simulate import simulate

FloatArray = npt.NDArray[np.float64]

__all__ = ["baseline_spacing_error", "simulate_baseline"]


def simulate_baseline(scenario: Scenario, controller: ClassicController, *,
                      output_step: float | None = None) -> SimulationResult:
    """Simulate ``scenario`` with its followers under ``controller``.

    Parameters
    ----------
    scenario : Scenario
        Vehicles, initial states, leader, delay, communication: everything but the controller.
    controller : ClassicController
        E.g. :class:`~platoonlab.controllers.PloegCACC` with its default gains.
    output_step : float, optional
        Sample spacing, s (default ``scenario.solver.output_step``).

    Returns
    -------
    SimulationResult
        As :func:`~platoonlab.simulation.simulate`; ``spacing_error`` is measured against the
        controller's own desired gap.
    """
    sc = scenario.replace(controller=controller)
    if output_step is not None:
        sc = sc.replace(**{"solver.output_step": output_step})
    return simulate(sc)


def baseline_spacing_error(result: SimulationResult, controller: ClassicController | None = None
                           ) -> FloatArray:
    """Gap minus the controller's own desired gap (m), shape (time, follower): the result's
    ``spacing_error`` (``controller`` is ignored: the result's scenario holds it)."""
    return np.asarray(result.spacing_error)
