"""The figure style: a journal column, one look for every figure the package draws.

Every public drawing function of :mod:`platoonlab.plotting` runs inside :data:`PAPER_RC`
(:func:`styled`): 8 pt text (legends too), thin lines, figures sized for a 3.5 in column
(single panels) or a 7.16 in page (grids of panels), saved at 300 dpi as PNG, or as PDF / SVG
with the text kept as text. Sans-serif by default; ``paper_style(font="serif")`` (the CLI's
``--font serif``) sets a Times-like serif (STIX, shipped with matplotlib) for text and
mathematics. Figures carry no title unless one is asked for: a paper's caption is its own
text (the CLI's ``--titles`` adds one). Followers are told apart by colour, dash pattern and marker
(:func:`follower_style`), so that lines lying on top of each other stay distinguishable;
platoons of more than :data:`MAX_LEGEND_FOLLOWERS` followers are coloured along a sequential
colormap by follower index, with a colour bar instead of a legend.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any, ParamSpec, TypeVar, cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from cycler import cycler
from matplotlib import colormaps

PLOT_FORMATS = ("png", "pdf", "svg")
"""File formats of :func:`~platoonlab.plotting.save_figure` (the CLI's ``--plot-format``)."""

COLUMN_WIDTH = 3.5
"""Width of a single-panel figure, in (one journal column)."""
PAGE_WIDTH = 7.16
"""Width of a multi-panel figure, in (two journal columns)."""
PNG_DPI = 300
"""Resolution of PNG figures."""
MAX_LEGEND_FOLLOWERS = 10
"""Up to this many followers get a legend entry each; more are coloured by index."""
FOLLOWER_COLORMAP = "viridis"
"""Sequential colormap of large platoons (follower 1 dark, the last follower light)."""

_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
            "#7f7f7f", "#bcbd22", "#17becf")
_DASHES: tuple[Any, ...] = ("-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1)),
                            (0, (1, 1)), (0, (8, 2, 2, 2)), (0, (4, 2, 1, 2)), (0, (2, 2)))
_MARKERS = ("o", "s", "^", "v", "D", "x", "+", "*", "P", "<")
_MARKS_PER_LINE = 8

PAPER_RC: dict[str, Any] = {
    "font.size": 8.0,
    "axes.titlesize": 8.5,
    "axes.labelsize": 8.0,
    "xtick.labelsize": 7.5,
    "ytick.labelsize": 7.5,
    "legend.fontsize": 8.0,
    "figure.titlesize": 9.0,
    "lines.linewidth": 0.9,
    "lines.markersize": 3.0,
    "axes.linewidth": 0.6,
    "grid.linewidth": 0.4,
    "grid.alpha": 0.35,
    "xtick.major.width": 0.6,
    "ytick.major.width": 0.6,
    "xtick.major.size": 2.5,
    "ytick.major.size": 2.5,
    "patch.linewidth": 0.5,
    "hatch.linewidth": 0.6,
    "legend.handlelength": 2.8,
    "legend.borderpad": 0.3,
    "legend.labelspacing": 0.25,
    "legend.framealpha": 0.85,
    "axes.prop_cycle": cycler(color=list(_COLOURS)) + cycler(linestyle=list(_DASHES)),
    "savefig.dpi": PNG_DPI,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.02,
    "pdf.fonttype": 42,
    "svg.fonttype": "none",
}
"""matplotlib rc parameters of every figure (see the module docstring)."""

MIN_LEGEND_FONTSIZE = 8.0
"""Smallest legend text, pt (journals ask for >= 8 pt at print size)."""

FONTS = ("sans-serif", "serif")
"""Values of ``paper_style(font=...)`` and of the CLI's ``--font``."""
_FONT_RC: dict[str, dict[str, Any]] = {
    "sans-serif": {"font.family": "sans-serif", "mathtext.fontset": "dejavusans"},
    "serif": {"font.family": "serif", "font.serif": ["STIXGeneral", "DejaVu Serif"],
              "mathtext.fontset": "stix"},
}


def current_font() -> str:
    """The font settings in force (the keys :func:`paper_style`'s ``font`` sets), as text: a
    cache of figures drawn in one font is not reused for another."""
    keys = sorted({k for rc in _FONT_RC.values() for k in rc})
    rc: Any = plt.rcParams
    return "; ".join(f"{k}={rc[k]}" for k in keys)


_P = ParamSpec("_P")
_R = TypeVar("_R")


def paper_style(font: str | None = None) -> contextlib.AbstractContextManager[Any]:
    """A context in which matplotlib draws and saves in :data:`PAPER_RC`'s style.

    Parameters
    ----------
    font : {"sans-serif", "serif"}, optional
        The font family of text and mathematics (:data:`FONTS`). Default: leave the
        family as it is, so that every figure drawn inside ``paper_style(font="serif")``
        (the plotting functions enter ``paper_style()`` themselves) keeps the serif.

    Raises
    ------
    ValueError
        If ``font`` is not one of :data:`FONTS`.
    """
    rc = dict(PAPER_RC)
    if font is not None:
        if font not in FONTS:
            raise ValueError(f"font {font!r}: must be one of {', '.join(FONTS)}")
        rc.update(_FONT_RC[font])
    return plt.rc_context(cast(Any, rc))


def styled(fn: Callable[_P, _R]) -> Callable[_P, _R]:
    """Run ``fn`` inside :func:`paper_style`."""

    @functools.wraps(fn)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with paper_style():
            return fn(*args, **kwargs)

    return wrapper


def follower_style(index: int, n_followers: int, n_samples: int) -> dict[str, Any]:
    """Line properties of follower ``index`` (1-based) among ``n_followers``.

    Parameters
    ----------
    index : int
        Follower number, 1 … ``n_followers``.
    n_followers : int
        Followers in the platoon.
    n_samples : int
        Samples of the line (markers are placed every ``n_samples // 8`` samples, shifted
        from one follower to the next so that coinciding lines show every marker).

    Returns
    -------
    dict
        Keyword arguments of ``Axes.plot``: up to :data:`MAX_LEGEND_FOLLOWERS` followers a
        colour, a dash pattern and an open marker each; beyond, a colour of
        :data:`FOLLOWER_COLORMAP` by index and a solid line.
    """
    if n_followers > MAX_LEGEND_FOLLOWERS:
        return {"color": follower_colour(index, n_followers), "linestyle": "-",
                "linewidth": 0.7}
    k = (index - 1) % len(_COLOURS)
    step = max(n_samples // _MARKS_PER_LINE, 1)
    return {"color": _COLOURS[k], "linestyle": _DASHES[k], "marker": _MARKERS[k],
            "markevery": (step * k // max(n_followers, 1) + step // 2, step),
            "markerfacecolor": "none", "markeredgewidth": 0.7}


def follower_colour(index: int, n_followers: int) -> tuple[float, float, float, float]:
    """RGBA of follower ``index`` (1-based) on the sequential colormap of a large platoon."""
    fraction = (index - 1) / max(n_followers - 1, 1)
    rgba = colormaps[FOLLOWER_COLORMAP](0.9 * fraction)
    return (float(rgba[0]), float(rgba[1]), float(rgba[2]), float(rgba[3]))


def follower_colorbar(ax: Any, n_followers: int, label: str = "follower i") -> Any:
    """A colour bar of follower indices 1 … ``n_followers`` beside ``ax`` (large platoons)."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import ListedColormap, Normalize
    from matplotlib.ticker import MaxNLocator

    cmap = ListedColormap([follower_colour(i, n_followers) for i in range(1, n_followers + 1)])
    mappable = ScalarMappable(norm=Normalize(0.5, n_followers + 0.5), cmap=cmap)
    bar = ax.figure.colorbar(mappable, ax=ax, pad=0.02, fraction=0.05)
    bar.locator = MaxNLocator(nbins=6, integer=True)
    bar.update_ticks()
    bar.set_label(label)
    bar.outline.set_linewidth(0.4)
    return bar


def figure_path(path: Path, plot_format: str | None) -> Path:
    """``path`` with the extension of ``plot_format`` (unchanged if ``None``).

    Raises
    ------
    ValueError
        If ``plot_format`` is not one of :data:`PLOT_FORMATS`.
    """
    if plot_format is None:
        return Path(path)
    if plot_format not in PLOT_FORMATS:
        raise ValueError(f"plot format {plot_format!r}: must be one of {', '.join(PLOT_FORMATS)}")
    return Path(path).with_suffix(f".{plot_format}")


_LEGEND_CLEARANCE = 3.0
"""Points of clearance a legend keeps from every line."""
_INSIDE_LOCATIONS = ("upper right", "upper left", "lower left", "lower right", "center right",
                     "center left", "lower center", "upper center", "center")


def _renderer(fig: Any) -> Any:
    """The Agg renderer of ``fig`` (a closed figure gets an Agg canvas again)."""
    if not hasattr(fig.canvas, "get_renderer"):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig)
    return fig.canvas.get_renderer()


def _line_paths(ax: Any) -> list[Any]:
    """The visible lines of ``ax`` (curves and reference lines) as paths in display units."""
    from matplotlib.path import Path as MplPath

    paths = []
    for line in ax.get_lines():
        if not line.get_visible():
            continue
        xy = np.asarray(line.get_xydata(), dtype=float)
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if len(xy):
            paths.append(MplPath(line.get_transform().transform(xy)))
    return paths


def _boxes(ax: Any, renderer: Any) -> list[Any]:
    """Display extents of the bars (opaque patches; not shaded spans) and value labels
    (texts) inside ``ax``."""
    out = []
    opaque = [p for p in ax.patches if (p.get_alpha() is None or p.get_alpha() >= 0.5)]
    for artist in [*opaque, *ax.texts]:
        box = artist.get_window_extent(renderer) if artist.get_visible() else None
        if box is not None and np.all(np.isfinite(box.get_points())) and \
                (box.width > 0 or box.height > 0):
            out.append(box)
    return out


def legend_overlaps_data(ax: Any, legend: Any | None = None) -> bool:
    """Whether the legend of ``ax`` covers anything drawn in ``ax``: a line (its points or
    segments, with :data:`_LEGEND_CLEARANCE`), a bar or a value label.

    Parameters
    ----------
    ax : matplotlib Axes
    legend : matplotlib Legend, optional
        Default ``ax.get_legend()``.

    Returns
    -------
    bool
        ``False`` without a legend.
    """
    legend = legend or ax.get_legend()
    if legend is None:
        return False
    renderer = _renderer(ax.figure)
    pad = _LEGEND_CLEARANCE * ax.figure.dpi / 72.0
    box = legend.get_window_extent(renderer).padded(pad)
    return (any(p.intersects_bbox(box, filled=False) for p in _line_paths(ax))
            or any(box.overlaps(b) for b in _boxes(ax, renderer)))


def place_legend(ax: Any, *, ncol: int = 1, outside_ncol: int = 3, **kwargs: Any) -> Any:
    """A legend that covers no line: inside the axes where a corner or edge is free, else
    under the axes (below the x label).

    Call it once the figure's layout is final (titles, colour bars drawn): the placement is
    checked on the figure as laid out.

    Parameters
    ----------
    ax : matplotlib Axes
    ncol : int
        Columns of the legend inside the axes.
    outside_ncol : int
        Columns of the legend under the axes.
    **kwargs
        Passed to ``Axes.legend`` (e.g. ``handles``, ``labels``).

    Returns
    -------
    matplotlib Legend
    """
    return place_legends([ax], ncol=ncol, outside_ncol=outside_ncol, **kwargs)[0]


def place_legends(axes: Any, *, ncol: int = 1, outside_ncol: int = 3, **kwargs: Any
                  ) -> list[Any]:
    """:func:`place_legend` on every axes of ``axes`` that has labelled artists, with one
    layout pass for all (a legend moved under its axes changes the layout: the others are
    checked again on the new one).

    Returns
    -------
    list of matplotlib Legend
        One per axes that got a legend, in order.
    """
    todo = [ax for ax in axes if kwargs.get("handles") or ax.get_legend_handles_labels()[0]]
    if not todo:
        return []
    fig = todo[0].figure
    laid_out = fig.get_layout_engine() is not None
    if laid_out:  # lay the figure out first, so that the axes have their final size
        fig.canvas.draw()
    legends: dict[Any, Any] = {}
    outside: set[Any] = set()
    for _ in range(3):
        moved = False
        for ax in todo:
            if ax in outside or (ax in legends and not legend_overlaps_data(ax, legends[ax])):
                continue
            legends[ax] = _inside_legend(ax, ncol, **kwargs)
            if legends[ax] is None:
                legends[ax] = _outside_legend(ax, outside_ncol, **kwargs)
                outside.add(ax)
                moved = True
        if not (moved and laid_out):
            break
        fig.canvas.draw()
    return [legends[ax] for ax in todo]


def _inside_legend(ax: Any, ncol: int, **kwargs: Any) -> Any | None:
    """A legend at the first of :data:`_INSIDE_LOCATIONS` where it covers nothing, or
    ``None`` (no legend left on ``ax``)."""
    for loc in _INSIDE_LOCATIONS:
        legend = ax.legend(loc=loc, ncol=ncol, **kwargs)
        if not legend_overlaps_data(ax, legend):
            return legend
    legend.remove()
    return None


def _outside_legend(ax: Any, ncol: int, **kwargs: Any) -> Any:
    """A legend under ``ax``, in at most ``ncol`` columns and no wider than the figure."""
    under = _under_labels(ax)
    width = ax.figure.bbox.width
    for n in range(max(ncol, 1), 0, -1):
        legend = ax.legend(loc="upper center", ncol=n, borderaxespad=0.0,
                           bbox_to_anchor=(0.5, 0.0), bbox_transform=under, **kwargs)
        if n == 1 or legend.get_window_extent(_renderer(ax.figure)).width <= 0.95 * width:
            break
    return legend


def _under_labels(ax: Any) -> Any:
    """Axes coordinates shifted down by the height of the x tick labels and x label (in
    points, so that the shift holds when the layout engine resizes the axes)."""
    from matplotlib.transforms import offset_copy

    renderer = _renderer(ax.figure)
    under = ax.get_tightbbox(renderer, bbox_extra_artists=[]).y0
    drop = (ax.bbox.y0 - under) * 72.0 / ax.figure.dpi + 3.0
    return offset_copy(ax.transAxes, fig=ax.figure, y=-drop, units="points")


def share_legends(fig: Any, axes: Any, *, ncol: int = 1, outside_ncol: int = 4,
                  union: bool = False) -> list[Any]:
    """Legends of a figure of panels: panels with the same entries share one legend, under
    the figure; a panel whose entries no other panel has gets its own, where it covers no
    line (:func:`place_legends`).

    Call it once the figure is drawn (colour bars, titles): the placement is checked on the
    figure as laid out.

    Parameters
    ----------
    fig : matplotlib Figure
    axes : sequence of matplotlib Axes
        The panels.
    ncol : int
        Columns of a panel's own legend.
    outside_ncol : int
        Columns, at most, of the shared legend (and of a panel's legend moved under it).
    union : bool
        One legend under the figure with every distinct entry of every panel (for panels
        whose entries, where they share a label, share a style: e.g. bar charts' hatching).

    Returns
    -------
    list of matplotlib Legend
        The shared legends first, then the panels' own.
    """
    if union:
        entries: dict[str, Any] = {}
        for ax in axes:
            for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
                entries.setdefault(label, handle)
        if not entries:
            return []
        return [fig.legend(list(entries.values()), list(entries), loc="outside lower center",
                           ncol=min(len(entries), outside_ncol))]
    groups: dict[tuple[str, ...], list[Any]] = {}
    for ax in axes:
        labels = tuple(ax.get_legend_handles_labels()[1])
        if labels:
            groups.setdefault(labels, []).append(ax)
    shared = [group for group in groups.values() if len(group) > 1]
    out = []
    for group in shared:
        handles, labels = group[0].get_legend_handles_labels()
        out.append(fig.legend(handles, labels, loc="outside lower center",
                              ncol=min(len(labels), outside_ncol)))
    alone = [group[0] for group in groups.values() if len(group) == 1]
    return out + place_legends(alone, ncol=ncol, outside_ncol=min(outside_ncol, 3))
