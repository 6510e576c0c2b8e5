"""Simulation of the closed-loop nonlinear platoon: integrators, results, metrics."""

from platoonlab.simulation._baseline_sim import (
    BaselineSolver,
    baseline_spacing_error,
    simulate_baseline,
)
from platoonlab.simulation._problem import Problem, compile_problem, slot_offsets
from platoonlab.simulation._reference import DDESolver, ReferenceRK4
from platoonlab.simulation._result import (
    CSV_COLUMNS,
    CollisionEvent,
    Metrics,
    SimulationResult,
    SolverStats,
)
from platoonlab.simulation._simulate import output_times, simulate

__all__ = [
    "CSV_COLUMNS",
    "BaselineSolver",
    "CollisionEvent",
    "DDESolver",
    "Metrics",
    "Problem",
    "ReferenceRK4",
    "SimulationResult",
    "SolverStats",
    "baseline_spacing_error",
    "compile_problem",
    "output_times",
    "simulate",
    "simulate_baseline",
    "slot_offsets",
]
