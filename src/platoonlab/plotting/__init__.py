"""Figures (matplotlib). Computation never imports this package; it uses only the public API.

Every figure is drawn in one style (:data:`PAPER_RC`: a journal column's fonts and lines) and
saved by :func:`save_figure` as PNG (300 dpi), PDF or SVG.
"""

from platoonlab.plotting._beyond import PANEL_SIGNALS, plot_bar_panels, plot_signal_panels
from platoonlab.plotting._maps import METRIC_UNITS, plot_heatmap, plot_stability_map
from platoonlab.plotting._style import (
    COLUMN_WIDTH,
    PAGE_WIDTH,
    PAPER_RC,
    PLOT_FORMATS,
    figure_path,
    follower_style,
    legend_overlaps_data,
    paper_style,
    place_legend,
    place_legends,
)
from platoonlab.plotting._trajectories import (
    SIGNALS,
    plot_result,
    plot_signal,
    plot_space_time,
    save_figure,
    save_signal_figures,
)

__all__ = ["COLUMN_WIDTH", "METRIC_UNITS", "PAGE_WIDTH", "PANEL_SIGNALS", "PAPER_RC",
           "PLOT_FORMATS", "SIGNALS", "figure_path", "follower_style", "legend_overlaps_data",
           "paper_style", "place_legend", "place_legends",
           "plot_bar_panels",
           "plot_heatmap", "plot_result", "plot_signal", "plot_signal_panels",
           "plot_space_time", "plot_stability_map", "save_figure", "save_signal_figures"]
