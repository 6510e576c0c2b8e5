"""The entry point :func:`simulate_batch`: many scenarios in one compiled call."""

from __future__ import annotations

from collections.abc import Sequence

from platoonlab.scenarios import Scenario
from platoonlab.simulation._linear import run_linear
from platoonlab.simulation._problem import compile_problem
from platoonlab.simulation._result import SimulationResult
from platoonlab.simulation._simulate import output_times, run_compiled, uses_linear_kernel


def simulate_batch(scenarios: Sequence[Scenario], *, output_step: float | None = None
                   ) -> list[SimulationResult]:
    """Simulate many scenarios; the exactly linearised ones together in one compiled call.

    A scenario whose vehicles are feedback-linearised with their true parameters (eq. 10),
    with ideal actuators and a continuous delay (the seed's setting and its variations of
    gains, delays, topologies, platoon sizes, spacing policy and leader manoeuvres) obeys
    ȧ = u exactly. With ``solver.method = "dopri5"`` (the default) such points are integrated
    together by the batched kernel for that linear DDE in (x, v, a); the others go through
    :func:`simulate` one by one. Every result equals :func:`simulate` of its scenario bit for
    bit: each point keeps its own step size, so it does not depend on the rest of the batch.

    Parameters
    ----------
    scenarios : sequence of Scenario
    output_step : float, optional
        Sample spacing of every result, s (default: each scenario's ``solver.output_step``).

    Returns
    -------
    list of SimulationResult
        In the order of ``scenarios``; ``stats.method`` names the kernel that ran
        (``"dopri5-linear"``, ``"dopri5-nonlinear"`` or ``"reference"``).
    """
    problems = [compile_problem(sc) for sc in scenarios]
    t_outs = [output_times(sc.duration, output_step or sc.solver.output_step)
              for sc in scenarios]
    results: dict[int, SimulationResult] = {}
    lanes = []
    for b, problem in enumerate(problems):
        if uses_linear_kernel(problem):
            lanes.append(b)
        else:
            results[b] = run_compiled(problem, t_outs[b])
    batched = run_linear([problems[b] for b in lanes], [t_outs[b] for b in lanes])
    results.update(zip(lanes, batched, strict=True))
    return [results[b] for b in range(len(problems))]
