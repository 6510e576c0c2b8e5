"""Stability maps and heatmaps of sweep results."""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.colors import BoundaryNorm, ListedColormap

STATUS_CODES = {"ok": 0, "collision": 1, "diverged": 2}
STATUS_COLOURS = ("#4caf50", "#ff9800", "#e53935")


def _grid(df: pd.DataFrame, x: str, y: str, values: pd.Series) -> tuple[Any, Any, Any]:
    table = pd.DataFrame({x: df[x], y: df[y], "v": values}).groupby([y, x])["v"].mean()
    table = table.unstack(x)
    return table.columns.to_numpy(float), table.index.to_numpy(float), table.to_numpy(float)


def _edges(centres: np.ndarray) -> np.ndarray:
    if centres.size == 1:
        return np.array([centres[0] - 0.5, centres[0] + 0.5])
    mid = (centres[1:] + centres[:-1]) / 2
    return np.concatenate([[2 * centres[0] - mid[0]], mid, [2 * centres[-1] - mid[-1]]])


def plot_stability_map(df: pd.DataFrame, x: str = "controller.beta", y: str = "delay.value",
                       curves: pd.DataFrame | None = None, ax: Any = None,
                       title: str | None = None) -> Any:
    """Status (stable / collision / diverged) over two swept parameters, with curves.

    ``curves``: a frame with a column ``beta`` and columns of delays (s), e.g. from
    :func:`platoonlab.sweep.margin_curve`; each is drawn as a line over the map.
    """
    if ax is None:
        _fig, ax = plt.subplots(figsize=(9.5, 5.2), layout="constrained")
    codes = df["status"].map(STATUS_CODES)
    xs, ys, grid = _grid(df, x, y, codes)
    cmap = ListedColormap(STATUS_COLOURS)
    ax.pcolormesh(_edges(xs), _edges(ys), grid, cmap=cmap,
                  norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3), shading="flat")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in STATUS_COLOURS]
    labels = ["converges (ok)", "collision", "diverged"]
    if curves is not None:
        styles = {"exact_margin": ("black", "-", "exact margin"),
                  "theorem2": ("navy", "--", "Theorem 2 LMI (h = 0)"),
                  "wirtinger": ("purple", ":", "Wirtinger LMI"),
                  "jensen": ("brown", "-.", "Jensen LMI")}
        for col in curves.columns:
            if col == "beta":
                continue
            colour, style, label = styles.get(col, ("grey", "-", col))
            ok = curves[col].notna()
            line, = ax.plot(curves["beta"][ok], curves[col][ok], color=colour, linestyle=style,
                            linewidth=2, marker="o" if col != "exact_margin" else None,
                            markersize=3)
            handles.append(line)
            labels.append(label)
    ax.set_xlabel(f"{x} (acceleration gain β)" if x == "controller.beta" else x)
    ax.set_ylabel(f"{y} (constant delay τ, s)" if y == "delay.value" else y)
    ax.set_ylim(_edges(ys)[0], _edges(ys)[-1])
    # outside the axes: inside, it covered the margin curve where the map's corner diverges
    ax.legend(handles, labels, fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0),
              borderaxespad=0.0)
    ax.set_title(title or "Simulated stability map", fontsize="medium")
    return ax


def plot_heatmap(df: pd.DataFrame, x: str, y: str, metric: str, ax: Any = None,
                 log: bool = False) -> Any:
    """Heatmap of a metric over two swept parameters (mean over repeated points)."""
    if ax is None:
        _fig, ax = plt.subplots(figsize=(7.0, 5.0))
    values = df[metric].astype(float)
    if log:
        values = np.log10(values.abs().clip(lower=1e-12))
    xs, ys, grid = _grid(df, x, y, values)
    mesh = ax.pcolormesh(_edges(xs), _edges(ys), grid, shading="flat", cmap="viridis")
    ax.figure.colorbar(mesh, ax=ax, label=f"log10 |{metric}|" if log else metric)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(f"{metric} over {x} and {y}", fontsize="medium")
    return ax
