"""Parameter sweeps and Monte Carlo, in this process or on dask.distributed: batched,
resumable, with progress."""

from platoonlab.sweep._grid import load_grid
from platoonlab.sweep._maps import curve_scenario, margin_curve, start_margin_curve
from platoonlab.sweep._run import (
    IN_PROCESS_MAX_COST,
    SweepSummary,
    choose_engine,
    read_parts,
    run,
    run_with_summary,
    sweep_cost,
)
from platoonlab.sweep._spec import Point, SweepSpec, load_sweep
from platoonlab.sweep._worker import result_row, simulate_points

__all__ = ["IN_PROCESS_MAX_COST", "Point", "SweepSpec", "SweepSummary",
           "choose_engine", "curve_scenario", "load_grid", "load_sweep", "margin_curve", "read_parts",
           "result_row", "run", "run_with_summary", "simulate_points", "start_margin_curve",
           "sweep_cost"]
