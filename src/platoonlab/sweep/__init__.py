"""Parameter sweeps and Monte Carlo on dask.distributed: batched, resumable, with progress."""

from platoonlab.sweep._maps import margin_curve
from platoonlab.sweep._run import SweepSummary, read_parts, run, run_with_summary
from platoonlab.sweep._spec import Point, SweepSpec, load_sweep
from platoonlab.sweep._worker import result_row, simulate_points

__all__ = ["Point", "SweepSpec", "SweepSummary", "load_sweep", "margin_curve", "read_parts",
           "result_row", "run", "run_with_summary", "simulate_points"]
