"""Beyond the seed, 1: actuator saturation (``saturation`` against ``paper-varying``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from platoonlab.reproduce._beyond._runs import Runs, collisions_text, follower_labels
from platoonlab.reproduce._format import num, nums
from platoonlab.reproduce._records import BeyondFeature, Block, Bullets, FigureSpec, Paragraph

if TYPE_CHECKING:
    pass


BRAKE_WINDOW = 3.0
"""Window before the first collision in which the braking is reported (s)."""


def saturation(runs: Runs, number: int) -> BeyondFeature:
    """Actuator limits: ``saturation`` against the ideal actuator of ``paper-varying``."""
    sat_sc, sat = runs.get("saturation")
    _ideal_sc, ideal = runs.get("paper-varying")
    act = sat_sc.actuator
    hi, lo = float(act.max_acceleration), -float(act.max_deceleration)
    n = sat_sc.n_followers
    numbers: dict[str, Any] = {"limits": (lo, hi)}
    blocks: list[Block] = [Paragraph(
        f"`saturation` is `paper-varying` with actuator limits −{num(-lo)} ≤ a ≤ {num(hi)} "
        f"m/s² and a {num(act.lag, 's')} first-order lag. Fig. {number} shows the "
        "followers' accelerations of both runs with the limits.")]
    items = []
    for label, r in (("paper-varying", ideal), ("saturation", sat)):
        acc = r.acceleration[:, 1:]
        peak = float(np.abs(acc).max())
        who = int(np.unravel_index(np.abs(acc).argmax(), acc.shape)[1]) + 1
        numbers[f"{label}.max_abs_acceleration"] = peak
        numbers[f"{label}.status"] = r.status
        numbers[f"{label}.n_collisions"] = len(r.collisions)
        text = (f"`{label}`: max |a| of the followers {num(peak, 'm/s²')} (follower {who}); "
                f"largest acceleration {num(float(acc.max()), 'm/s²')} "
                f"({num(float(acc.max()) / hi, digits=3)}× the {num(hi, 'm/s²')} limit), largest "
                f"deceleration {num(float(-acc.min()), 'm/s²')} "
                f"({num(float(-acc.min()) / -lo, digits=3)}× the {num(-lo, 'm/s²')} limit)")
        sat_time = getattr(r.metrics, "saturation_time", None)
        if sat_time is not None and act.limited and label == "saturation":
            followers = [float(v) for v in sat_time[1:]]
            numbers["saturation.saturation_time"] = followers
            text += (f"; time at a limit per follower {nums(followers, 's')} of "
                     f"{num(float(r.time[-1]), 's')}")
        text += (f"; status `{r.status}`, {collisions_text(r)}; min gap "
                 f"{num(r.metrics.min_gap, 'm')}; final max |spacing error| "
                 f"{num(r.metrics.final_max_abs_spacing_error, 'm')}.")
        items.append(text)
    blocks.append(Bullets(items))
    if sat.collisions:
        c = sat.collisions[0]
        k = min(int(np.searchsorted(sat.time, c.time)), sat.time.size - 1)
        behind = float(-sat.position_error[:k + 1].min())  # before the first collision
        v_top = float(sat.speed[:k + 1, 1:].max())
        front = "the leader" if c.front == 0 else f"follower {c.front}"
        k0 = int(np.searchsorted(sat.time, c.time - BRAKE_WINDOW))
        decel = float(-sat.acceleration[k0:k + 1, c.rear].min())
        at_limit = None
        if sat.saturated is not None:
            flag = np.asarray(sat.saturated[k0:k + 1, c.rear], dtype=float)
            at_limit = float(np.trapezoid(flag, sat.time[k0:k + 1]))
        numbers["saturation.before_contact"] = (decel, at_limit)
        numbers["saturation.max_behind"] = behind
        numbers["saturation.max_follower_speed"] = v_top
        blocks.append(Paragraph(f"What happened: with the ideal actuator the controller (eq. 14, β = "
                  f"{num(sat_sc.consensus_controller.beta)}) asks the followers, who start at rest, for "
                  f"up to {num(float(np.abs(ideal.acceleration[:, 1:]).max()), 'm/s²')}. Capped "
                  f"at {num(hi, 'm/s²')} they fall up to {num(behind, 'm')} behind their slots, "
                  f"catch up at up to {num(v_top, 'm/s')} (leader {num(sat_sc.leader.speed, 'm/s')}) "
                  + f"and do not stop in time: in the {num(BRAKE_WINDOW, 's')} before contact "
                  f"follower {c.rear} decelerates at up to {num(decel, 'm/s²')} (limit "
                  f"{num(-lo, 'm/s²')})"
                  + (f" with its actuator at a limit for {num(at_limit, 's')}"
                     if at_limit is not None else "") + "; follower "
                  f"{c.rear} reaches {front} at {num(c.time, 's')} at "
                  f"{num(float(sat.speed[k, c.rear]), 'm/s')} against "
                  f"{num(float(sat.speed[k, c.front]), 'm/s')}. The vehicle model has no contact: "
                  "after a collision the run goes on with negative gaps."))
    hlines = [(hi, f"limit +{num(hi, 'm/s²')}"), (lo, f"limit −{num(-lo, 'm/s²')}")]
    panels = [
        {"result": ideal, "title": f"paper-varying (ideal actuator): status {ideal.status}",
         "columns": list(range(1, n + 1)), "labels": follower_labels(n), "hlines": hlines},
        {"result": sat, "title": f"saturation (limits and {num(act.lag, 's')} lag): status "
                                 f"{sat.status}",
         "columns": list(range(1, n + 1)), "labels": follower_labels(n), "hlines": hlines,
         "vlines": [(c.time, "collision") for c in sat.collisions]},
    ]
    caption = (f"Fig. {number}. Follower accelerations without and with actuator limits "
               f"(dashed: +{num(hi)} / −{num(-lo)} m/s²)")
    fig = FigureSpec(f"fig{number:02d}.png", caption, "signal_panels",
                       {"panels": panels, "signal": "acceleration", "title": caption,
                        "ncols": 1, "sharey": True})
    return BeyondFeature("saturation", "Actuator saturation", blocks, fig, numbers)
