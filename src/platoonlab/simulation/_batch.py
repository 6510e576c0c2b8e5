"""The entry point :func:`simulate_batch`: many scenarios through the one integrator."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from platoonlab._args import require_iterable
from platoonlab.scenarios import Scenario
from platoonlab.scenarios._budget import check_run
from platoonlab.scenarios._load import require_scenario
from platoonlab.simulation._problem import compile_problem
from platoonlab.simulation._result import SimulationResult
from platoonlab.simulation._simulate import (
    check_options,
    check_step_fits,
    output_times,
    run_compiled,
)


def simulate_batch(scenarios: Sequence[Scenario | str | Path], *,
                   output_step: float | None = None) -> list[SimulationResult]:
    """Simulate many scenarios.

    Each scenario goes through the compiled integrator with its own step control, on the
    model its ``solver.method`` selects (as :func:`simulate`): a result does not depend on
    the rest of the batch, and equals :func:`simulate` of its scenario bit for bit. Sweeps
    hand their tasks to this function.

    Parameters
    ----------
    scenarios : sequence of Scenario, str or path
        Scenarios, or built-in names / TOML paths (loaded with
        :func:`platoonlab.load_scenario`), as :func:`simulate` accepts.
    output_step : float, optional
        Sample spacing of every result, s (default: each scenario's ``solver.output_step``).

    Returns
    -------
    list of SimulationResult
        In the order of ``scenarios``; ``stats.method`` names the model that ran
        (``"dopri5-linear"``, ``"dopri5-nonlinear"``) or ``"reference-rk4"``.
    """
    given = require_iterable(scenarios, "simulate_batch", "scenarios",
                             "scenarios (Scenario objects, built-in names or TOML paths)")
    loaded = [require_scenario(sc, "simulate_batch", f"scenarios[{k}]")
              for k, sc in enumerate(given)]
    output_step = check_options("simulate_batch", None, output_step)
    for k, sc in enumerate(loaded):
        check_step_fits("simulate_batch", sc, output_step, f"scenarios[{k}]")
        check_run(sc, output_step)
    return [run_compiled(compile_problem(sc, output_step=output_step),
                         output_times(sc.duration, output_step or sc.solver.output_step))
            for sc in loaded]
