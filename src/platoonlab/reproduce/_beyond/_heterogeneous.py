"""Beyond the seed, 4: a heterogeneous platoon (model mismatch, beacons, noise)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from platoonlab.reproduce._beyond._runs import TAIL, Runs, collisions_text, tail_index
from platoonlab.reproduce._format import num, nums
from platoonlab.reproduce._records import BeyondFeature, Bullets, FigureSpec, Paragraph

if TYPE_CHECKING:
    pass


def heterogeneous(runs: Runs, number: int) -> BeyondFeature:
    """Four different vehicles, model mismatch, 50 Hz beacons and sensor noise."""
    sc, r = runs.get("heterogeneous")
    _pv_sc, pv = runs.get("paper-varying")
    masses = [float(v.mass) for v in sc.followers.vehicles]
    nominal = float(sc.nominal.mass) if sc.nominal is not None else None
    k = tail_index(r)
    rms = np.sqrt(np.mean(r.spacing_error[k:] ** 2, axis=0))
    peak_a = np.abs(r.acceleration[:, 1:]).max(axis=0)
    numbers = {"masses": masses, "nominal": nominal, "status": r.status,
               "min_gap": r.metrics.min_gap, "final": r.metrics.final_max_abs_spacing_error,
               "rms_tail": [float(v) for v in rms], "peak_a": [float(v) for v in peak_a],
               "settling_time": r.metrics.settling_time}
    comm = sc.communication
    intro = Paragraph(
        f"Follower masses {nums(masses, 'kg')}; every controller linearises with the "
        f"nominal {num(nominal, 'kg')} vehicle"
        + (f", beacons every {num(comm.period, 's')}" if comm is not None else "")
        + f", sensor noise σ = {num(sc.sensors.position_noise, 'm')}, "
        f"{num(sc.sensors.speed_noise, 'm/s')}, {num(sc.sensors.acceleration_noise, 'm/s²')}. "
        f"Fig. {number} shows the spacing errors.")
    items = [f"Status `{r.status}`, {collisions_text(r)}, min gap {num(r.metrics.min_gap, 'm')} "
             f"(vehicles {r.metrics.min_gap_pair[0]}–{r.metrics.min_gap_pair[1]} at "
             f"{num(r.metrics.min_gap_time, 's')}).",
             f"Settling time (|spacing error| < {num(sc.settling_tolerance, 'm')}): "
             + (num(r.metrics.settling_time, "s") if r.metrics.settling_time is not None
                else "never (noise and mismatch keep the errors above the tolerance)")
             + f"; final max |spacing error| {num(r.metrics.final_max_abs_spacing_error, 'm')} "
             f"(identical vehicles, `paper-varying`: "
             f"{num(pv.metrics.final_max_abs_spacing_error, 'm')}).",
             f"RMS spacing error over the last {num(TAIL, 's')} per follower: "
             f"{nums([float(v) for v in rms], 'm')}; peak |a| per follower "
             f"{nums([float(v) for v in peak_a], 'm/s²')}."]
    labels = [f"gap {'leader' if i == 1 else i - 1}–{i} (follower {i}: {num(m)} kg)"
              for i, m in enumerate(masses, 1)]
    panels = [{"result": r, "labels": labels,
               "title": f"heterogeneous (nominal mass {num(nominal, 'kg')}): status {r.status}"}]
    caption = f"Fig. {number}. Spacing errors of a heterogeneous platoon (true masses in the legend)"
    fig = FigureSpec(f"fig{number:02d}.png", caption, "signal_panels",
                       {"panels": panels, "signal": "spacing_error", "title": caption,
                        "panel_height": 4.0})
    return BeyondFeature("heterogeneous", "Heterogeneous platoon", [intro, Bullets(items)], fig,
                         numbers)
