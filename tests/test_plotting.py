"""The figure style: journal-column fonts, distinguishable followers, formats, maps."""

from __future__ import annotations

from pathlib import Path
from xml.etree import ElementTree

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_rgba

import platoonlab
from platoonlab import plotting
from platoonlab.plotting._beyond import _wants_log


@pytest.fixture(scope="module")
def small() -> platoonlab.SimulationResult:
    return platoonlab.simulate(platoonlab.load_scenario("paper-varying").replace(duration=5.0))


@pytest.fixture(scope="module")
def large() -> platoonlab.SimulationResult:
    n = 20
    sc = platoonlab.load_scenario("paper-constant").replace(**{
        "duration": 3.0, "followers.positions": [70.0 - 24.5 * (i + 1) for i in range(n)],
        "followers.speeds": [20.0] * n, "topology.kind": "predecessor-leader"})
    return platoonlab.simulate(sc)


def test_small_platoon_lines_differ_in_colour_dash_and_marker(
        small: platoonlab.SimulationResult) -> None:
    ax = plotting.plot_signal(small, "gap")
    followers = [ln for ln in ax.get_lines() if ln.get_label().startswith("gap ")]
    assert len(followers) == 4
    for prop in (lambda ln: to_rgba(ln.get_color()), lambda ln: str(ln.get_linestyle()),
                 lambda ln: ln.get_marker()):
        assert len({prop(ln) for ln in followers}) == 4
    # markers of lines that coincide are shifted, not drawn on top of each other
    assert len({ln.get_markevery()[0] for ln in followers}) == 4
    assert ax.get_legend() is not None
    assert ax.get_title() == "paper-varying: inter-vehicle gap"  # names the scenario
    plt.close(ax.figure)


def test_large_platoon_has_distinct_colours_and_a_colour_bar(
        large: platoonlab.SimulationResult) -> None:
    ax = plotting.plot_signal(large, "speed")
    lines = ax.get_lines()
    followers = [ln for ln in lines if ln.get_label() != "leader"]
    assert len(followers) == 20
    assert len({to_rgba(ln.get_color()) for ln in followers}) == 20
    # sequential by index: the colormap's luminance grows from follower 1 to 20
    grey = [np.dot(to_rgba(ln.get_color())[:3], [0.299, 0.587, 0.114]) for ln in followers]
    assert np.all(np.diff(grey) > 0)
    assert len(ax.figure.axes) == 2  # the axes and the colour bar
    assert ax.figure.axes[1].get_ylabel() == "follower i"
    legend = ax.get_legend()
    assert [t.get_text() for t in legend.get_texts()] == ["leader"]
    plt.close(ax.figure)


def test_space_time_heatmap(large: platoonlab.SimulationResult) -> None:
    ax = plotting.plot_space_time(large)
    (mesh,) = ax.collections
    assert mesh.get_array().shape == (20, large.time.size)  # follower × time
    assert ax.figure.axes[1].get_ylabel() == "spacing error (m)"
    assert large.scenario.name in ax.get_title()
    plt.close(ax.figure)


def test_style_fonts_and_size_suit_a_column(small: platoonlab.SimulationResult) -> None:
    ax = plotting.plot_signal(small, "speed")
    assert ax.figure.get_size_inches()[0] == pytest.approx(plotting.COLUMN_WIDTH)
    assert 7.0 <= ax.xaxis.label.get_fontsize() <= 9.0
    assert 6.0 <= ax.get_legend().get_texts()[0].get_fontsize() <= 9.0
    assert all(ln.get_linewidth() <= 1.5 for ln in ax.get_lines())
    plt.close(ax.figure)
    # the style does not leak into the caller's rc parameters
    assert plt.rcParams["font.size"] != plotting.PAPER_RC["font.size"] or \
        plt.rcParamsDefault["font.size"] == plotting.PAPER_RC["font.size"]


@pytest.mark.parametrize("fmt", plotting.PLOT_FORMATS)
def test_save_figure_formats(fmt: str, small: platoonlab.SimulationResult,
                             tmp_path: Path) -> None:
    written = plotting.save_signal_figures(small, tmp_path, plot_format=fmt)
    assert [p.name for p in written] == [f"{s}.{fmt}" for s in
                                         ("position", "gap", "speed", "acceleration")]
    data = written[0].read_bytes()
    if fmt == "svg":
        assert ElementTree.fromstring(data).tag.endswith("svg")
    elif fmt == "pdf":
        assert data.startswith(b"%PDF")
    else:
        assert data.startswith(b"\x89PNG\r\n\x1a\n")
        from matplotlib.image import imread

        width = imread(written[0]).shape[1]
        # 300 dpi: about 3.5 in wide (bbox "tight" trims a little)
        assert 0.8 * 3.5 * 300 < width <= 3.6 * 300
    with pytest.raises(ValueError, match="must be one of"):
        plotting.save_figure(plt.figure(), tmp_path / "x.png", plot_format="jpg")


def _sweep_frame() -> pd.DataFrame:
    rows = []
    for beta in (1.0, 2.0, 3.0):
        for tau in (0.0, 0.1, 0.2):
            diverged = tau > 0.15 and beta > 1.5
            rows.append({"controller.beta": beta, "delay.value": tau,
                         "status": "diverged" if diverged else "ok",
                         "final_max_abs_spacing_error": 1e6 if diverged else 0.01 * beta})
    return pd.DataFrame(rows)


def test_heatmap_units_diverged_cells_and_no_negative_delay() -> None:
    df = _sweep_frame()
    ax = plotting.plot_heatmap(df, "controller.beta", "delay.value",
                               "final_max_abs_spacing_error", log=True, title="pc: error")
    bar = ax.figure.axes[1]
    assert bar.get_ylabel().endswith("(m)")
    (mesh,) = ax.collections
    values = mesh.get_array()
    assert int(np.ma.count_masked(values)) == 2  # the two diverged cells are not coloured
    assert float(values.max()) == pytest.approx(0.03)  # the scale is the converged cells'
    marks = [ln for ln in ax.get_lines() if ln.get_label().startswith("diverged")]
    assert len(marks) == 1 and len(marks[0].get_xdata()) == 2
    assert ax.get_ylim()[0] == 0.0
    assert ax.get_title() == "pc: error"
    plt.close(ax.figure)
    ax = plotting.plot_stability_map(df)
    assert ax.get_ylim()[0] == 0.0
    plt.close(ax.figure)


def test_bar_chart_switches_to_log_when_one_bar_dwarfs_the_rest() -> None:
    ttc = [0.0, 8.99, 2.48, 14.3, 1.35, 3.54, 1.3, 1.34, 0.0, 1.34, 119.0]
    assert _wants_log(ttc)
    assert not _wants_log([61.0, 11.0, 80.4, 1.95, 60.2, 52.5])
    assert not _wants_log([-22.9, 14.7, 5.0, 18.0, 300.0])  # negative bars: linear
    cats = [f"s{k}" for k in range(len(ttc))]
    fig = plotting.plot_bar_panels(
        [{"title": "ttc", "ylabel": "s", "categories": cats, "series": {"ttc": ttc}},
         {"title": "jerk", "ylabel": "m/s³", "categories": cats[:3],
          "series": {"j": [1.0, 2.0, 3.0]}}], title="t")
    log_ax, lin_ax = fig.axes[:2]
    assert log_ax.get_yscale() == "log" and lin_ax.get_yscale() == "linear"
    labels = [t.get_text() for t in log_ax.texts]
    assert labels.count("0") == 2 and "119" in labels  # zero bars are still labelled
    plt.close(fig)
