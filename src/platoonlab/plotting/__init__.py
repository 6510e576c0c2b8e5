"""Figures (matplotlib). Computation never imports this package; it uses only the public API."""

from platoonlab.plotting._trajectories import (
    SIGNALS,
    plot_result,
    plot_signal,
    save_signal_figures,
)

__all__ = ["SIGNALS", "plot_result", "plot_signal", "save_signal_figures"]
