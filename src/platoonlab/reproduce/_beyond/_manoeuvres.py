"""Beyond the seed, 5: leader manoeuvres (emergency braking, speed step, sine)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from platoonlab.reproduce._beyond._runs import Runs, collisions_text, tail_index
from platoonlab.reproduce._format import num, nums
from platoonlab.reproduce._records import BeyondFeature, Block, Bullets, FigureSpec, Paragraph

if TYPE_CHECKING:
    pass


def manoeuvres(runs: Runs, number: int) -> BeyondFeature:
    """Leader manoeuvres: emergency braking, time-headway speed step, sinusoidal speed."""
    numbers: dict[str, Any] = {}
    items = []
    panels = []
    for name in ("emergency-braking", "time-headway", "leader-sine"):
        sc, r = runs.get(name)
        m = r.metrics
        entry: dict[str, Any] = {"status": r.status, "n_collisions": len(r.collisions),
                                 "min_gap": m.min_gap, "min_gap_time": m.min_gap_time,
                                 "min_gap_pair": m.min_gap_pair}
        text = (f"`{name}`: status `{r.status}`, {collisions_text(r)}; min gap "
                f"{num(m.min_gap, 'm')} (vehicles {m.min_gap_pair[0]}–{m.min_gap_pair[1]} at "
                f"{num(m.min_gap_time, 's')})")
        if name == "emergency-braking":
            decel = float(-r.acceleration[:, 1:].min())
            entry["max_deceleration"] = decel
            v_min = float(r.speed[:, 1:].min())
            entry["min_follower_speed"] = v_min
            prof = sc.leader.profile
            lead = float(prof.param("deceleration")) if prof is not None else None
            text += (f"; the leader brakes at {num(lead, 'm/s²')}, "
                     f"the followers' peak deceleration is {num(decel, 'm/s²')} (limit "
                     f"{num(sc.actuator.max_deceleration, 'm/s²')}); "
                     f"the followers' lowest speed is {num(v_min, 'm/s')}"
                     + (" (the vehicle model has no standstill: they reverse)" if v_min < 0
                        else ""))
            sat_time = getattr(m, "saturation_time", None)
            if sat_time is not None:
                entry["saturation_time"] = [float(v) for v in sat_time[1:]]
                text += f"; followers at a limit for {nums(entry['saturation_time'], 's')}"
        elif name == "time-headway":
            final_v = r.speed[-1]
            entry["final_speed"] = [float(v) for v in final_v]
            entry["final"] = m.final_max_abs_spacing_error
            text += (f"; desired gap {num(sc.spacing_gap, 'm')} + {num(sc.spacing_headway, 's')}·v; "
                     f"final speeds {nums([float(v) for v in final_v], 'm/s')}; final max "
                     f"|spacing error| {num(m.final_max_abs_spacing_error, 'm')}")
        else:
            k = tail_index(r, 20.0)
            p2p = np.ptp(r.speed[k:], axis=0)
            entry["p2p"] = [float(v) for v in p2p]
            text += (f"; peak-to-peak speed over the last 20 s, leader first: "
                     f"{nums([float(v) for v in p2p], 'm/s')}")
        numbers[name] = entry
        items.append(text + ".")
        vl = [(m.min_gap_time, f"min gap {num(m.min_gap, 'm')}")]
        panels.append({"result": r, "title": f"{name}: status {r.status}", "vlines": vl})
    caption = f"Fig. {number}. Speeds under leader manoeuvres"
    fig = FigureSpec(f"fig{number:02d}.png", caption, "signal_panels",
                       {"panels": panels, "signal": "speed", "title": caption, "ncols": 1})
    blocks: list[Block] = [Paragraph(f"Fig. {number}: speeds of every vehicle."), Bullets(items)]
    return BeyondFeature("manoeuvres", "Leader manoeuvres", blocks, fig, numbers)
