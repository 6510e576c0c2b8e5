"""SUMO co-simulation benchmarks.

Run: ``python benchmarks/bench_sumo.py [--quick]``.

* ``sumo/rtf-paper-varying``: real-time factor (simulated s / wall s) of the co-simulation of
  the seed's platoon (libsumo, Δt = 0.01 s, 60 s).
* ``sumo/rtf-n100``: the same for 100 followers, bidirectional-leader topology.
* ``sumo/vehicle-steps-n100``: vehicle-steps per second of the co-simulation, against SUMO
  driving the same 101 vehicles with its own Krauss model (no TraCI commands but the leader's
  speed), measured in the same run; ratio = co-simulation / Krauss (< 1: slower).
"""

from __future__ import annotations

import json
import sys
from typing import Any

import platoonlab
from platoonlab.sumo import run_sumo, run_sumo_native


def run(quick: bool = False) -> list[dict[str, Any]]:
    base = platoonlab.load_scenario("paper-varying")
    duration = 10.0 if quick else 60.0
    seed = base.replace(duration=duration)
    big = base.replace(**{"followers.count": 100, "topology.kind": "bidirectional-leader"},
                       duration=duration)
    out: list[dict[str, Any]] = []
    r = run_sumo(seed, step=0.01)
    out.append({"benchmark": "sumo/rtf-paper-varying", "value": r.info["real_time_factor"],
                "unit": "x real time",
                "note": f"libsumo, step 0.01 s, {duration:g} s, 5 vehicles"})
    rb = run_sumo(big, step=0.01)
    out.append({"benchmark": "sumo/rtf-n100", "value": rb.info["real_time_factor"],
                "unit": "x real time",
                "note": f"libsumo, step 0.01 s, {duration:g} s, 101 vehicles, "
                        f"status {rb.result.status}"})
    kr = run_sumo_native(big, "krauss", step=0.01)
    co = rb.info["vehicle_steps_per_s"]
    out.append({"benchmark": "sumo/vehicle-steps-n100", "value": co, "unit": "vehicle-steps/s",
                "baseline": kr["vehicle_steps_per_s"],
                "ratio": co / kr["vehicle_steps_per_s"],
                "note": "co-simulation vs SUMO's Krauss on the same 101 vehicles, same run"})
    return out


if __name__ == "__main__":
    print(json.dumps(run(quick="--quick" in sys.argv), indent=2))
