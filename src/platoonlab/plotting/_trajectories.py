"""Trajectory figures in the layout of the seed's Figs. 2–5 (and 6–13)."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from platoonlab._io import atomic_path

if TYPE_CHECKING:
    from platoonlab.simulation import SimulationResult

# signal name -> (attribute, y label, per-follower?)
SIGNALS: dict[str, tuple[str, str, bool]] = {
    "position": ("position", "position $x_i$ (m)", False),
    "gap": ("gap", "inter-vehicle gap (m)", True),
    "speed": ("speed", "speed $v_i$ (m/s)", False),
    "acceleration": ("acceleration", "acceleration $a_i$ (m/s$^2$)", False),
    "command": ("command", "command $u_i$ (m/s$^3$)", False),
    "spacing_error": ("spacing_error", "spacing error (m)", True),
    "position_error": ("position_error", "position error $x_i + s_i - x_L$ (m)", True),
}


def _labels(n_vehicles: int, per_follower: bool) -> list[str]:
    if per_follower:
        return [f"gap {i - 1}–{i}" if i > 1 else "gap leader–1" for i in range(1, n_vehicles)]
    return ["leader"] + [f"follower {i}" for i in range(1, n_vehicles)]


def plot_signal(result: SimulationResult, signal: str, ax: Any = None,
                title: str | None = None, max_lines: int = 12) -> Any:
    """Plot one signal of every vehicle against time on ``ax`` (created if ``None``).

    Parameters
    ----------
    result : SimulationResult
    signal : str
        A key of :data:`SIGNALS`.
    ax : matplotlib Axes, optional
    title : str, optional
    max_lines : int
        Large platoons: plot this many evenly spaced vehicles (the legend says which).
    """
    attr, ylabel, per_follower = SIGNALS[signal]
    data = np.asarray(getattr(result, attr))
    if ax is None:
        _fig, ax = plt.subplots(figsize=(6.4, 4.0))
    labels = _labels(result.n_vehicles, per_follower)
    cols = np.arange(data.shape[1])
    if cols.size > max_lines:
        cols = np.unique(np.linspace(0, cols.size - 1, max_lines).round().astype(int))
    for c in cols:
        style = {"color": "black", "linewidth": 2.0} if (not per_follower and c == 0) else {}
        ax.plot(result.time, data[:, c], label=labels[c], **style)
    if signal == "gap":
        ax.axhline(result.scenario.spacing_gap, color="grey", linestyle="--", linewidth=1,
                   label=f"desired R = {result.scenario.spacing_gap:g} m")
        ax.axhline(0.0, color="red", linestyle=":", linewidth=1, label="contact")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(ylabel)
    ax.set_xlim(result.time[0], result.time[-1] if result.time.size else 1.0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="best", ncol=2 if len(cols) > 6 else 1)
    if title:
        ax.set_title(textwrap.fill(title, 70), fontsize="medium")
    return ax


def plot_result(result: SimulationResult, kind: str = "overview", **kwargs: Any) -> Any:
    """A figure of the result: ``"overview"`` (2×2 of positions, gaps, speeds,
    accelerations, as the seed's Figs. 2–5) or a single signal. Returns the figure."""
    if kind != "overview":
        ax = plot_signal(result, kind, **kwargs)
        return ax.figure
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    for ax, signal in zip(axes.ravel(), ("position", "gap", "speed", "acceleration"),
                          strict=True):
        plot_signal(result, signal, ax=ax)
    fig.suptitle(f"{result.scenario.name}: status {result.status}")
    fig.tight_layout()
    return fig


def save_figure(fig: Any, path: Path, dpi: int = 120) -> Path:
    """Save ``fig`` as PNG atomically and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
    return path


def save_signal_figures(result: SimulationResult, out_dir: Path,
                        names: dict[str, str] | None = None,
                        titles: dict[str, str] | None = None) -> list[Path]:
    """Save one PNG per signal (positions, gaps, speeds, accelerations) in ``out_dir``.

    ``names`` maps a signal to its file name (default ``"<signal>.png"``).
    """
    out = []
    for signal in ("position", "gap", "speed", "acceleration"):
        fname = (names or {}).get(signal, f"{signal}.png")
        ax = plot_signal(result, signal, title=(titles or {}).get(signal))
        ax.figure.tight_layout()
        out.append(save_figure(ax.figure, Path(out_dir) / fname))
    return out
