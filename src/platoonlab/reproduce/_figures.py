"""Every figure of the reproduction, drawn with :mod:`platoonlab.plotting`.

The chapter modules compute; this module only draws (and saves) what they describe.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from platoonlab.plotting import (
    paper_style,
    place_legend,
    plot_bar_panels,
    plot_signal,
    plot_signal_panels,
    save_figure,
)
from platoonlab.reproduce._records import BeyondFeature, FigureEntry

if TYPE_CHECKING:
    from platoonlab.simulation import SimulationResult

SEED_STATEMENTS = {
    "position": "the followers track the leader (Figs. 2/6)",
    "gap": "the distance between consecutive vehicles converges to the desired value, with no "
           "collision (Figs. 3/7)",
    "speed": "the followers' speed converges to the leader's 20 m/s (Figs. 4/8)",
    "acceleration": "all accelerations converge asymptotically to zero (Figs. 5/9)",
}
"""What the seed says each of its figures shows."""
_NAMES = {"position": "Positions", "gap": "Inter-vehicle gaps", "speed": "Velocities",
          "acceleration": "Accelerations"}


def seed_figures(result: SimulationResult, out_dir: Path, first: int, case: str,
                 statements: dict[str, str] | None = None, plot_format: str = "png"
                 ) -> list[FigureEntry]:
    """Four figures (positions, gaps, speeds, accelerations) numbered from ``first``.

    Parameters
    ----------
    result : SimulationResult
    out_dir : Path
    first : int
        Number of the first figure (files ``figNN.<plot_format>``).
    case : str
        End of each caption.
    statements : dict, optional
        What the seed says, per signal (default: :data:`SEED_STATEMENTS`).
    plot_format : {"png", "pdf", "svg"}
        File format.

    Returns
    -------
    list of FigureEntry
    """
    entries = []
    for k, signal in enumerate(("position", "gap", "speed", "acceleration")):
        number = first + k
        title = f"Fig. {number}. {_NAMES[signal]} of the four followers and the leader, {case}"
        ax = plot_signal(result, signal, title=f"{title} ({result.scenario.name})")
        fname = f"fig{number:02d}.{plot_format}"
        save_figure(ax.figure, out_dir / fname)
        entries.append(FigureEntry(fname, title, (statements or SEED_STATEMENTS)[signal]))
    return entries


def margin_figure(out_dir: Path, name: str, results: Sequence[tuple[str, SimulationResult]],
                  title: str) -> str:
    """Envelope of the position errors of a few runs (log scale); returns the file name
    (its extension names the format)."""
    import textwrap

    import matplotlib.pyplot as plt

    from platoonlab.plotting import COLUMN_WIDTH

    with paper_style():
        fig, ax = plt.subplots(figsize=(COLUMN_WIDTH, 2.6), layout="constrained")
        for label, r in results:
            env = np.abs(r.position_error).max(axis=1)
            ax.semilogy(r.time, np.maximum(env, 1e-12), label=f"{label}: {r.status}")
        ax.set_xlim(0.0, max(float(r.time[-1]) for _l, r in results))
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("max$_i$ |position error| (m)")
        ax.set_title(textwrap.fill(title, 60))
        ax.grid(True, which="both")
        place_legend(ax)
    save_figure(fig, out_dir / name)
    return name


def beyond_figures(features: Sequence[BeyondFeature], out_dir: Path,
                   plot_format: str = "png") -> None:
    """Draw and save the figures of the "Beyond the seed" features.

    Each is saved under its file name with the extension of ``plot_format``; the feature's
    ``figure.file`` is updated to the name written.
    """
    draw: dict[str, Callable[..., Any]] = {"signal_panels": plot_signal_panels,
                                           "bar_panels": plot_bar_panels}
    for f in features:
        if f.figure is not None:
            path = save_figure(draw[f.figure.kind](**f.figure.args), out_dir / f.figure.file,
                               plot_format=plot_format)
            f.figure = dataclasses.replace(f.figure, file=path.name)
