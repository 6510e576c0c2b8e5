"""The exactly linearised closed loop: which problems qualify, and its model for the
integrator (:class:`~platoonlab.model.LinearPlatoon`, state (x, v, a))."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from platoonlab.model import History, LinearPlatoon, resistance
from platoonlab.simulation._problem import Problem

FloatArray = npt.NDArray[np.float64]

LINEAR_METHOD = "dopri5-linear"
"""``SolverStats.method`` of a run on the linear closed loop's model."""
NONLINEAR_METHOD = "dopri5-nonlinear"
"""``SolverStats.method`` of a run on the nonlinear vehicle model."""


def linear_reason(problem: Problem) -> str | None:
    """Why ``problem`` is outside the exactly linearised class (None if it is inside).

    Inside: every controller kind (each law is linear in the states) with a continuous
    delay (any form, either delayed-state mode), any topology schedule and link failures,
    either spacing policy, the leader on its jerk table or its speed-tracking law, the
    feedback linearisation built from the true parameters (so ȧ = u exactly, eq. 10), ideal
    actuators and the built-in initial history.
    Outside (the nonlinear model is needed): actuator limits or lag, sampled communication,
    a linearisation from other parameters, a user-supplied history.
    """
    sc = problem.scenario
    model = problem.model
    if model.packets.sampled:
        return "sampled communication"
    if sc.actuator.active:
        return "actuator limits or lag"
    if model.history.kind == 2:
        return "user-supplied history"
    if not all(np.array_equal(a, b) for a, b in zip(model.vehicles, model.nominal, strict=True)):
        return "feedback linearisation from parameters other than the true ones"
    return None


def linear_model(problem: Problem) -> LinearPlatoon:
    """The exactly linearised platoon of ``problem`` (initial state (x, v, a): a = ξ − r(v))."""
    m = problem.model
    n = m.n
    y0 = problem.y0[:3 * n].copy()
    y0[2 * n:] -= resistance(m.vehicles, np.arange(n), y0[n:2 * n])
    law = m.law
    if law.state_offset >= 0:  # the controller states follow (x, v, a) directly
        y0 = np.concatenate([y0, problem.y0[law.state_offset:]])
        law = law._replace(state_offset=3 * n)
    history = History(m.history.kind, m.history.times, m.history.values, y0)
    return LinearPlatoon(n, m.links, law, m.delay, m.leader, history, m.packets)
