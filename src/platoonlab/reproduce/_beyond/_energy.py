"""Beyond the seed, 7: tractive energy and fuel per vehicle."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from platoonlab.reproduce._beyond._runs import Runs, follower_labels
from platoonlab.reproduce._format import num, nums
from platoonlab.reproduce._records import BeyondFeature, Bullets, FigureSpec, Paragraph, Table

if TYPE_CHECKING:
    pass


def energy(runs: Runs, number: int) -> BeyondFeature:
    """Tractive energy and fuel per vehicle for ``paper-varying`` and ``heterogeneous``."""
    cases = [(name, runs.get(name)[1]) for name in ("paper-varying", "heterogeneous")]
    if any(getattr(r, "energy", None) is None for _n, r in cases):
        return BeyondFeature("energy", "Energy", [Paragraph(
            "`SimulationResult.energy` is not available for these runs: no energy figure.")])
    reports = {n: r.energy for n, r in cases if r.energy is not None}
    numbers: dict[str, Any] = {}
    n_veh = cases[0][1].n_vehicles
    vehicles = ["leader"] + follower_labels(n_veh - 1)
    intro = Paragraph(
        f"Fig. {number}: tractive energy ∫ max(m ξ v, 0) dt and fuel per vehicle "
        "(`SimulationResult.energy`). The fuel model is "
        f"{reports[cases[0][0]].fuel_model}, a fitted midsize sedan: it sees the run only "
        "through v, a and the grade, not the scenario's masses.")
    table = Table(["scenario", "quantity", *vehicles])
    for name, _r in cases:
        e = reports[name]
        tract = [float(v) / 1e6 for v in e.tractive_energy]
        fuel = [float(v) for v in e.fuel_per_100km]
        numbers[name] = {"tractive_MJ": tract, "fuel_per_100km": fuel,
                         "platoon_fuel": float(e.platoon_fuel),
                         "platoon_fuel_per_100km": float(e.platoon_fuel_per_100km),
                         "fuel_infeasible_time": [float(v) for v in e.fuel_infeasible_time]}
        table.rows.append([name, "tractive energy (MJ)", *(num(v) for v in tract)])
        table.rows.append([name, "fuel (L/100 km)", *(num(v) for v in fuel)])
    items = []
    for name, r in cases:
        e = reports[name]
        extra = max(e.fuel_infeasible_time)
        catch_up = min(e.tractive_energy[1:]) > e.tractive_energy[0]
        items.append(f"`{name}`: platoon fuel {num(e.platoon_fuel, 'L')} over "
                     f"{num(float(r.time[-1]), 's')} ({num(e.platoon_fuel_per_100km, 'L/100 km')} "
                     "per vehicle-km); tractive energy of the leader "
                     f"{num(e.tractive_energy[0] / 1e6, 'MJ')}, of the followers "
                     f"{nums([v / 1e6 for v in e.tractive_energy[1:]], 'MJ')}"
                     + (" (each follower more than the leader: they start at rest and catch up)"
                        if catch_up else "")
                     + (f"; up to {num(extra, 's')} of requested acceleration beyond the fuel "
                        "model's feasible region (projected onto it)" if extra > 0 else "") + ".")
    panels = [
        {"title": "tractive energy per vehicle", "ylabel": "tractive energy (MJ)",
         "categories": vehicles, "series": {n: numbers[n]["tractive_MJ"] for n, _r in cases}},
        {"title": "fuel per vehicle", "ylabel": "fuel (L/100 km)", "categories": vehicles,
         "series": {n: numbers[n]["fuel_per_100km"] for n, _r in cases}},
    ]
    caption = f"Fig. {number}. Tractive energy and fuel per vehicle (paper-varying, heterogeneous)"
    fig = FigureSpec(f"fig{number:02d}.png", caption, "bar_panels",
                       {"panels": panels, "title": caption, "ncols": 2})
    return BeyondFeature("energy", "Energy", [intro, table, Bullets(items)], fig, numbers)
