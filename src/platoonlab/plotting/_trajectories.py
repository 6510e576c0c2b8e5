"""Trajectory figures in the layout of the seed's Figs. 2–5 (and 6–13)."""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from platoonlab._io import atomic_path
from platoonlab.plotting._style import (
    COLUMN_WIDTH,
    MAX_LEGEND_FOLLOWERS,
    PAGE_WIDTH,
    PLOT_FORMATS,
    PNG_DPI,
    figure_path,
    follower_colorbar,
    follower_style,
    paper_style,
    place_legend,
    share_legends,
    styled,
)
from platoonlab.quantities import axis_label, label_of

if TYPE_CHECKING:
    from platoonlab.simulation import SimulationResult

SIGNALS: dict[str, tuple[str, str, bool]] = {
    name: (name, axis_label(name), per_follower)
    for name, per_follower in (("position", False), ("gap", True), ("speed", False),
                               ("acceleration", False), ("command", False),
                               ("spacing_error", True), ("position_error", True))}
"""Signal name -> (attribute of the result, y label from
:data:`platoonlab.quantities.QUANTITIES`, one column per follower rather than per vehicle)."""


def _labels(n_vehicles: int, per_follower: bool) -> list[str]:
    if per_follower:
        return [f"gap {i - 1}–{i}" if i > 1 else "gap leader–1" for i in range(1, n_vehicles)]
    return ["leader"] + [f"follower {i}" for i in range(1, n_vehicles)]


def _follower_of(column: int, per_follower: bool) -> int:
    """Follower number (1 …) of a signal column; 0 for the leader's column."""
    return column + 1 if per_follower else column


def default_title(result: SimulationResult, signal: str) -> str:
    """The title ``--titles`` gives a signal's figure: the scenario's name and the signal."""
    return f"{result.scenario.name}: {label_of(signal).split(' $')[0]}"


@styled
def plot_signal(result: SimulationResult, signal: str, ax: Any = None,
                title: str | None = None, max_lines: int = 100, legend: bool = True) -> Any:
    """Plot one signal of every vehicle against time on ``ax`` (created if ``None``).

    Up to :data:`~platoonlab.plotting._style.MAX_LEGEND_FOLLOWERS` followers each get a
    colour, a dash pattern and a marker, and a legend entry; larger platoons are coloured
    along a sequential colormap by follower index, with a colour bar.

    Parameters
    ----------
    result : SimulationResult
    signal : str
        A key of :data:`SIGNALS`.
    ax : matplotlib Axes, optional
        Default: a new figure one journal column wide.
    title : str, optional
        The axes' title (default none: a figure for a paper gets its caption from the text;
        :func:`default_title` is the one ``--titles`` uses).
    max_lines : int
        Platoons of more followers: plot this many evenly spaced ones (the colour bar still
        gives each line's index).
    legend : bool
        Draw the legend: inside the axes where it covers no line, else under the axes. The
        placement depends on the figure's layout; pass ``False`` to draw more first and
        place it with :func:`~platoonlab.plotting.place_legend` afterwards.

    Returns
    -------
    matplotlib Axes
    """
    attr, ylabel, per_follower = SIGNALS[signal]
    data = np.asarray(getattr(result, attr))
    standalone = ax is None
    if ax is None:
        _fig, ax = plt.subplots(figsize=(COLUMN_WIDTH, 2.6), layout="constrained")
    n_followers = result.n_vehicles - 1
    labels = _labels(result.n_vehicles, per_follower)
    cols = np.arange(data.shape[1])
    if not per_follower:
        followers = cols[1:]
        if followers.size > max_lines:
            followers = followers[np.unique(np.linspace(0, followers.size - 1, max_lines)
                                            .round().astype(int))]
        cols = np.concatenate([[0], followers])
    elif cols.size > max_lines:
        cols = np.unique(np.linspace(0, cols.size - 1, max_lines).round().astype(int))
    large = n_followers > MAX_LEGEND_FOLLOWERS
    n_samples = int(result.time.size)
    for c in cols:
        k = _follower_of(int(c), per_follower)
        if k == 0:
            ax.plot(result.time, data[:, c], label=labels[c], color="black", linewidth=1.4,
                    zorder=3)
        else:
            ax.plot(result.time, data[:, c], label=None if large else labels[c],
                    **follower_style(k, n_followers, n_samples))
    if signal == "gap":
        ax.axhline(result.scenario.spacing_gap, color="grey", linestyle="--", linewidth=0.8,
                   label=f"desired R = {result.scenario.spacing_gap:g} m")
        ax.axhline(0.0, color="black", linestyle=":", linewidth=0.8, label="contact")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(ylabel)
    ax.set_xlim(result.time[0], result.time[-1] if result.time.size else 1.0)
    ax.grid(True)
    if large:
        follower_colorbar(ax, n_followers, "follower i" if not per_follower
                          else "gap i (between vehicles i − 1 and i)")
    if title:
        ax.set_title(textwrap.fill(title, 60 if standalone else 80))
    if legend:
        _legend(ax)
    return ax


def _legend(ax: Any) -> None:
    """The legend of a signal axes, where it covers no line (:func:`place_legend`)."""
    handles = ax.get_legend_handles_labels()[0]
    if handles:
        place_legend(ax, ncol=2 if len(handles) > 4 else 1)


@styled
def plot_space_time(result: SimulationResult, signal: str = "spacing_error",
                    ax: Any = None, title: str | None = None) -> Any:
    """A space–time heatmap of a per-vehicle signal: time across, follower index up.

    For platoons too large for one line per follower. A diverging colormap centred on 0 for
    errors (``spacing_error``, ``position_error``), a sequential one otherwise.

    Parameters
    ----------
    result : SimulationResult
    signal : str
        A key of :data:`SIGNALS`.
    ax : matplotlib Axes, optional
        Default: a new figure one journal column wide.
    title : str, optional
        The axes' title (default none).

    Returns
    -------
    matplotlib Axes
    """
    attr, label, per_follower = SIGNALS[signal]
    data = np.asarray(getattr(result, attr), dtype=float)
    if not per_follower:
        data = data[:, 1:]
    if ax is None:
        _fig, ax = plt.subplots(figsize=(COLUMN_WIDTH, 2.6), layout="constrained")
    t = np.asarray(result.time, dtype=float)
    t_edges = np.concatenate([[t[0]], (t[1:] + t[:-1]) / 2, [t[-1]]]) if t.size > 1 else \
        np.array([0.0, 1.0])
    i_edges = np.arange(data.shape[1] + 1) + 0.5
    finite = data[np.isfinite(data)]
    if signal in ("spacing_error", "position_error"):
        bound = float(np.max(np.abs(finite))) if finite.size else 1.0
        mesh = ax.pcolormesh(t_edges, i_edges, data.T, cmap="RdBu_r", vmin=-bound,
                             vmax=bound, shading="flat", rasterized=True)
    else:
        mesh = ax.pcolormesh(t_edges, i_edges, data.T, cmap="viridis", shading="flat",
                             rasterized=True)
    bar = ax.figure.colorbar(mesh, ax=ax, pad=0.02)
    bar.set_label(label)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("gap i" if per_follower else "follower i")
    if title:
        ax.set_title(textwrap.fill(title, 60))
    return ax


@styled
def plot_result(result: SimulationResult, kind: str = "overview", title: str | None = None,
                **kwargs: Any) -> Any:
    """A figure of the result. Returns the figure.

    Parameters
    ----------
    result : SimulationResult
    kind : str
        ``"overview"``: 2×2 of positions, gaps, speeds and accelerations, as the seed's
        Figs. 2–5, one page wide (the three panels of the vehicles share one legend, under
        the figure; the gaps have their own); ``"space-time"``: :func:`plot_space_time` of
        the spacing errors; or a key of :data:`SIGNALS` (:func:`plot_signal`).
    title : str, optional
        The figure's title (default none).
    **kwargs
        Passed to :func:`plot_signal` / :func:`plot_space_time`.

    Returns
    -------
    matplotlib Figure
    """
    if kind == "space-time":
        return plot_space_time(result, title=title, **kwargs).figure
    if kind != "overview":
        ax = plot_signal(result, kind, title=title, **kwargs)
        return ax.figure
    fig, axes = plt.subplots(2, 2, figsize=(PAGE_WIDTH, 5.0), layout="constrained")
    for ax, signal in zip(axes.ravel(), ("position", "gap", "speed", "acceleration"),
                          strict=True):
        plot_signal(result, signal, ax=ax, legend=False)
    if title:
        fig.suptitle(title)
    share_legends(fig, list(axes.ravel()), ncol=2)
    return fig


PNG_COMPRESS_LEVEL = 1
"""zlib level of PNG figures (Pillow's default is 6): the same pixels, written in about 0.22 s
instead of 0.34 s for a 300-dpi sweep heatmap, in a file about 14 % larger (issue 21)."""


def save_figure(fig: Any, path: Path, dpi: int = PNG_DPI, plot_format: str | None = None
                ) -> Path:
    """Save ``fig`` atomically in the style's output settings and close it.

    Parameters
    ----------
    fig : matplotlib Figure
    path : Path
        File to write; its extension names the format unless ``plot_format`` is given.
    dpi : int
        Resolution of PNG (and of the rasterised parts of PDF / SVG).
    plot_format : {"png", "pdf", "svg"}, optional
        Replace the extension of ``path`` by this format's.

    Returns
    -------
    Path
        The file written.
    """
    path = figure_path(Path(path), plot_format)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in PLOT_FORMATS:
        raise ValueError(f"{path}: figure format {fmt!r}: must be one of "
                         f"{', '.join(PLOT_FORMATS)}")
    extra = {"pil_kwargs": {"compress_level": PNG_COMPRESS_LEVEL}} if fmt == "png" else {}
    with paper_style(), atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=fmt, **extra)
    plt.close(fig)
    return path


SIGNAL_FIGURES = ("position", "gap", "speed", "acceleration", "spacing_error")
"""The signals ``platoonlab simulate --plot`` draws, in order (the spacing error: the signal
CACC papers plot most)."""
_SEED_SIGNALS = ("position", "gap", "speed", "acceleration")


def save_signal_figures(result: SimulationResult, out_dir: Path,
                        names: dict[str, str] | None = None,
                        titles: Mapping[str, str] | bool = False,
                        plot_format: str | None = None,
                        signals: Sequence[str] = _SEED_SIGNALS,
                        dpi: int = PNG_DPI) -> list[Path]:
    """Save one figure per signal in ``out_dir`` (default: positions, gaps, speeds and
    accelerations, the seed's Figs. 2–5; :data:`SIGNAL_FIGURES` adds the spacing errors).

    Parameters
    ----------
    result : SimulationResult
    out_dir : Path
    names : dict, optional
        Signal -> file name (default ``"<signal>.png"``).
    titles : mapping or bool
        Signal -> title; ``True``: :func:`default_title` of each; ``False`` (default): none.
    plot_format : {"png", "pdf", "svg"}, optional
        Format of every file (the names keep their stem; default: their extension).
    signals : sequence of str
        Keys of :data:`SIGNALS` to draw.
    dpi : int
        Resolution of PNG files.

    Returns
    -------
    list of Path
        The files written.
    """
    out = []
    for signal in signals:
        fname = (names or {}).get(signal, f"{signal}.png")
        title = (default_title(result, signal) if titles is True
                 else (titles or {}).get(signal) if isinstance(titles, Mapping) else None)
        ax = plot_signal(result, signal, title=title)
        out.append(save_figure(ax.figure, Path(out_dir) / fname, dpi=dpi,
                               plot_format=plot_format))
    return out
