"""The work of one task: simulate a batch of points and return one row per point."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import pandas as pd

from platoonlab._args import require_iterable
from platoonlab.errors import ArgumentError, ScenarioError, show_value
from platoonlab.scenarios import Scenario
from platoonlab.scenarios._overrides import apply_overrides
from platoonlab.simulation import SimulationResult, simulate_batch

METRIC_COLUMNS = ("final_max_abs_spacing_error", "max_abs_spacing_error", "min_gap",
                  "min_gap_time", "settling_time", "max_abs_acceleration", "control_effort",
                  "growth_rate", "min_ttc", "max_abs_jerk", "max_string_amplification",
                  "max_saturation_time")
"""Columns read from :class:`~platoonlab.simulation.Metrics` (units and definitions in
``docs/metrics.md``): m, m, m, s, s, m/s², m²/s⁵, 1/s, s (``inf`` if no pair ever closes in),
m/s³, dimensionless, s."""

ENERGY_COLUMNS = ("platoon_fuel", "platoon_fuel_per_100km")
"""Columns read from the result's :class:`~platoonlab.simulation.EnergyReport`: platoon fuel
estimate (L) and litres per 100 vehicle-km (L/100 km)."""


def result_row(result: SimulationResult) -> dict[str, Any]:
    """Status, metrics and the platoon fuel of one run as a flat row (NaN where undefined)."""
    m = result.metrics
    row: dict[str, Any] = {"status": result.status,
                           "diverged_time": result.diverged_time
                           if result.diverged_time is not None else math.nan,
                           "n_collisions": len(result.collisions),
                           "end_time": float(result.time[-1]) if result.time.size else 0.0}
    for name in METRIC_COLUMNS:
        value = getattr(m, name)
        row[name] = math.nan if value is None else float(value)
    energy = result.energy
    for name in ENERGY_COLUMNS:
        row[name] = math.nan if energy is None else float(getattr(energy, name))
    return row


def simulate_points(base: Scenario, points: list[tuple[int, dict[str, Any]]],
                    output_step: float, scenarios: Sequence[Scenario] | None = None
                    ) -> pd.DataFrame:
    """Simulate a batch of points of one sweep (one task: in a Dask worker or in this process).

    Each point goes through :func:`platoonlab.simulation.simulate_batch`: every point is
    integrated as :func:`platoonlab.simulate` would (the points of the exactly linearised class,
    the seed's setting, on the linear model). A point's row does not depend on the rest of its
    batch.

    Parameters
    ----------
    base : Scenario
        The scenario the points change.
    points : list of (index, parameters)
        Each point's index and its keys' values.
    output_step : float
        Sample spacing of every run, s.
    scenarios : sequence of Scenario, optional
        The points' scenarios, when they are built already (a sweep's checks build them):
        they are run as given. Default: ``base`` with each point's keys changed
        (:func:`~platoonlab.scenarios._overrides.apply_overrides`).
    """
    if scenarios is None:
        scenarios = [apply_overrides(base, params) for _index, params in points]
    else:
        scenarios = require_iterable(scenarios, "simulate_points", "scenarios", "Scenario objects")
        if len(scenarios) != len(points) or not all(isinstance(sc, Scenario) for sc in scenarios):
            raise ArgumentError("simulate_points", "scenarios", f"must be {len(points)} Scenario "
                                f"objects (one per point), got {len(scenarios)} items")
    return pd.DataFrame([{"index": index, **params, **result_row(_run(scenario, index, params,
                                                                      output_step))}
                         for (index, params), scenario in zip(points, scenarios, strict=True)])


def _run(scenario: Scenario, index: int, params: dict[str, Any],
         output_step: float) -> SimulationResult:
    """:func:`simulate_batch` of one point; an input error found while it runs (a custom law
    raising or returning NaN) names the point."""
    try:
        return simulate_batch([scenario], output_step=output_step)[0]
    except ScenarioError as exc:
        where = ", ".join(f"{k} = {show_value(v)}" for k, v in params.items())
        raise ScenarioError(exc.source, exc.key,
                            f"{exc.reason} (sweep point {index}: {where})") from None
