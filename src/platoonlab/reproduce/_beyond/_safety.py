"""Beyond the seed, 6: safety and comfort metrics of every built-in scenario."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

import platoonlab
from platoonlab.reproduce._beyond._runs import RunFailure, Runs, metric
from platoonlab.reproduce._format import num
from platoonlab.reproduce._records import (
    BeyondFeature,
    Block,
    Bullets,
    FigureSpec,
    Paragraph,
    Table,
)
from platoonlab.simulation import ERROR_FLOOR

if TYPE_CHECKING:
    from platoonlab.simulation import SimulationResult


NOISE_FLOOR = ERROR_FLOOR
"""Peak errors below this (m) are numerical noise (the floor the string-amplification metric
itself applies): their ratios are not string amplification."""

SAFETY_METRICS: tuple[tuple[str, str, str], ...] = (
    ("min_gap", "minimum gap", "m"),
    ("min_ttc", "minimum time-to-collision", "s"),
    ("max_abs_jerk", "peak jerk of the followers", "m/s³"),
    ("max_string_amplification", "max string amplification ‖e_i‖∞ / ‖e_i−1‖∞", "1"),
)
"""(attribute of ``SimulationResult.metrics``, label, unit) of the safety table and figure."""


def _noise_ratio(r: SimulationResult) -> bool:
    """Whether the reported max string amplification is a ratio of noise-level errors."""
    sa = getattr(r.metrics, "string_amplification", None)
    if sa is None or not sa.ratio_inf:
        return False
    ratios = np.asarray(sa.ratio_inf, dtype=float)
    if not np.any(np.isfinite(ratios)):
        return False
    k = int(np.nanargmax(ratios))
    return bool(min(sa.peak_error[k], sa.peak_error[k + 1]) < NOISE_FLOOR)


def safety(runs: Runs, number: int) -> BeyondFeature:
    """Safety and comfort metrics of every built-in scenario."""
    names = platoonlab.builtin_names()
    rows: list[tuple[str, SimulationResult]] = []
    failed: list[str] = []
    for name in names:
        try:
            rows.append((name, runs.get(name)[1]))
        except RunFailure as exc:
            failed.append(str(exc))
    metrics = [(a, label, unit) for a, label, unit in SAFETY_METRICS
               if hasattr(rows[0][1].metrics, a)] if rows else []
    noise = [_noise_ratio(r) for _n, r in rows]
    numbers: dict[str, Any] = {name: {a: metric(r, a) for a, _l, _u in metrics} | {"status": r.status}
                               for name, r in rows}
    table = Table(["scenario", "status",
                   *(label + (f" ({unit})" if unit != "1" else "") for _a, label, unit in metrics)])
    blocks: list[Block] = [
        Paragraph(f"Fig. {number}: {', '.join(label for _a, label, _u in metrics)} of every "
                  "built-in scenario (hatched: the run collides or diverges"
                  + ("; grey: see †" if any(noise) else "")
                  + "). Definitions in `docs/metrics.md`."),
        table]
    for (name, r), nz in zip(rows, noise, strict=True):
        cells = []
        for a, _l, _u in metrics:
            cell = num(metric(r, a))
            if a == "max_string_amplification" and nz:
                cell += " †"
            cells.append(cell)
        table.rows.append([name, r.status, *cells])
    if any(noise):
        noisy = [n for (n, _r), nz in zip(rows, noise, strict=True) if nz]
        blocks.append(Paragraph(
            f"† A ratio of peak errors below {num(NOISE_FLOOR, 'm')} (numerical noise: with "
            "identical vehicles on a complete graph, followers starting in their slots move "
            "alike and only the first gap has an error), so not a string amplification: "
            + ", ".join(f"`{n}`" for n in noisy) + "."))
    if failed:
        blocks.append(Bullets([f"Not run: {f}" for f in failed]))
    flags = [r.status != "ok" for _n, r in rows]
    panels = []
    for a, label, unit in metrics:
        short = label.split(" ‖")[0]
        panels.append({"title": label, "ylabel": f"{short} ({unit})" if unit != "1" else short,
                       "categories": [n for n, _r in rows],
                       "series": {label: [metric(r, a) if metric(r, a) is not None else math.nan
                                          for _n, r in rows]},
                       "flags": flags, "flag_label": "collision or diverged",
                       "muted": noise if a == "max_string_amplification" else None,
                       "muted_label": f"ratio of errors < {num(NOISE_FLOOR, 'm')} (noise)",
                       "reference": (1.0, "1 (no amplification)")
                       if a == "max_string_amplification" else None})
    caption = f"Fig. {number}. Safety and comfort metrics of the built-in scenarios"
    fig = FigureSpec(f"fig{number:02d}.png", caption, "bar_panels",
                       {"panels": panels, "title": caption, "ncols": 2}) if panels else None
    return BeyondFeature("safety", "Safety and comfort", blocks, fig, numbers)
