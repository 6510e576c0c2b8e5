"""The report's "Beyond the seed" section (the seed's §6, future work), one module per feature.

Computation only: each feature runs built-in scenarios, computes every number its text quotes
and describes its figure as plain data (:class:`~platoonlab.reproduce._records.FigureSpec`);
the figures are drawn by :func:`platoonlab.reproduce._figures.beyond_figures` and the text is
rendered by :mod:`platoonlab.reproduce._report`. Nothing here imports matplotlib.
"""

from __future__ import annotations

from collections.abc import Callable

from platoonlab.reproduce._beyond._design import gain_design
from platoonlab.reproduce._beyond._energy import energy
from platoonlab.reproduce._beyond._heterogeneous import heterogeneous
from platoonlab.reproduce._beyond._lossy import lossy
from platoonlab.reproduce._beyond._manoeuvres import manoeuvres
from platoonlab.reproduce._beyond._runs import TAIL, RunFailure, Runs
from platoonlab.reproduce._beyond._safety import NOISE_FLOOR, safety
from platoonlab.reproduce._beyond._saturation import BRAKE_WINDOW, saturation
from platoonlab.reproduce._beyond._switching import switching, visited_topologies
from platoonlab.reproduce._records import BeyondFeature, Paragraph

__all__ = ["BRAKE_WINDOW", "FEATURES", "FIRST_FIGURE", "NOISE_FLOOR", "TAIL", "RunFailure", "Runs",
           "compute_beyond", "energy", "gain_design", "heterogeneous", "lossy", "manoeuvres", "safety",
           "saturation", "switching", "visited_topologies"]

FIRST_FIGURE = 16
"""Number of the first figure of the section (fig02–fig15 are the seed's and the margins')."""

FEATURES: tuple[Callable[[Runs, int], BeyondFeature], ...] = (
    saturation, lossy, switching, heterogeneous, manoeuvres, safety, energy, gain_design)
"""The features in the order of the section."""


def compute_beyond(first: int = FIRST_FIGURE) -> list[BeyondFeature]:
    """Run every feature of :data:`FEATURES`; figures are numbered from ``first``.

    Parameters
    ----------
    first : int
        Number of the first figure (drawn by the caller).

    Returns
    -------
    list of BeyondFeature
        A feature whose built-in scenario fails to load or run says so in its text, without a
        figure.
    """
    runs = Runs()
    out = []
    number = first
    for feature in FEATURES:
        try:
            f = feature(runs, number)
        except RunFailure as exc:
            f = BeyondFeature(feature.__name__, feature.__name__.replace("_", " ").capitalize(),
                              [Paragraph(f"Not computed: {exc}")], None, {"error": str(exc)})
        out.append(f)
        if f.figure is not None:
            number += 1
    return out
