"""Beyond the seed, 3: scheduled topology switches and random link failures."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from platoonlab.errors import TopologyError
from platoonlab.reproduce._beyond._runs import Runs
from platoonlab.reproduce._format import num
from platoonlab.reproduce._records import BeyondFeature, Bullets, FigureSpec, Paragraph
from platoonlab.simulation import compile_problem
from platoonlab.stability import (
    DelaySystem,
    common_lyapunov,
    delay_bounds,
    factorised_delay_margin,
    platoon_matrices,
    single_link_failures,
)
from platoonlab.stability._scenario_delay import lmi_rate_bound
from platoonlab.topology import Topology

if TYPE_CHECKING:
    from platoonlab.scenarios import Scenario


def _exact_margin(topology: Any, sc: Scenario) -> tuple[float, bool, complex | None]:
    """Exact constant-delay margin of a topology with the scenario's gains and delayed states:
    (margin s, stable without delay, critical eigenvalue of H or ``None``)."""
    c = sc.consensus_controller
    if sc.delay.states == "all":
        m = factorised_delay_margin(topology.H, *c.gains.as_tuple())
    else:
        A0, A1 = platoon_matrices(topology.H, *c.gains.as_tuple(),
                                  states="received")
        m = DelaySystem(A0, A1).exact_margin(verify=False)
    eig = None if m.critical_eigenvalue is None else complex(m.critical_eigenvalue)
    return float(m.tau), bool(m.delay_free_stable), eig


def visited_topologies(sc: Scenario) -> dict[str, Any]:
    """The topologies a run visits (schedule and drawn link failures) with their margins.

    Returns a mapping with, per segment of constant links: ``starts`` and ``ends`` (s),
    ``down`` (bool array segments × links: scheduled link failed), ``margins`` (exact
    constant-delay margin of the segment's topology, s; NaN if a follower is cut off from the
    leader), ``stable0`` (stable without delay), ``eigs`` (critical eigenvalue of H or None),
    ``labels`` (links down, "i<-j" with 0 the leader); and ``distinct``, the number of
    distinct topologies.
    """
    n = sc.n_followers
    links = compile_problem(sc).links
    timeline = sc.topology.timeline(n)
    t_starts = [t for t, _ in timeline]
    rows = np.asarray(links.receivers) - 1
    cols = np.asarray(links.indices)
    starts = np.asarray(links.starts, dtype=float)
    ends = np.append(starts[1:], sc.duration)
    cache: dict[bytes, tuple[float, bool, complex | None]] = {}
    info, down, labels = [], [], []
    for k, t0 in enumerate(starts):
        W = np.zeros((n, n + 1))
        W[rows, cols] = links.weights[k]
        mode = int(np.searchsorted(t_starts, t0, side="right")) - 1
        base = timeline[mode][1].full_weights()[rows, cols]
        is_down = (base != 0) & (links.weights[k] == 0)
        down.append(is_down)
        labels.append(", ".join(f"{rows[j] + 1}<-{cols[j]}" for j in np.flatnonzero(is_down)))
        key = W.tobytes()
        if key not in cache:
            try:
                top = Topology(W[:, 1:], W[:, 0])
            except TopologyError:
                cache[key] = (math.nan, False, None)
            else:
                cache[key] = _exact_margin(top, sc)
        info.append(cache[key])
    return {"starts": starts, "ends": ends, "down": np.asarray(down, dtype=bool).reshape(
                starts.size, cols.size),
            "margins": np.asarray([i[0] for i in info]), "stable0": np.asarray([i[1] for i in info]),
            "eigs": [i[2] for i in info], "labels": labels, "distinct": len(cache)}


def switching(runs: Runs, number: int) -> BeyondFeature:
    """Scheduled topology switches and random link failures."""
    numbers: dict[str, Any] = {}
    _pv_sc, pv = runs.get("paper-varying")
    sw_sc, sw = runs.get("switching")
    lf_sc, lf = runs.get("link-failures")
    tau_max, h_raw, constant, _note = delay_bounds(sw_sc)
    h = lmi_rate_bound(h_raw, constant)
    n = sw_sc.n_followers
    intro = Paragraph(
        f"Delay τ(t) = {num(sw_sc.delay.param('amplitude'))}|sin t| s: τ_max = "
        f"{num(tau_max, 's')}, rate bound h = {num(h)}. Exact margins are for a constant "
        "delay (each topology alone); they do not certify the time-varying delay or the "
        f"switching. Fig. {number}: spacing errors, switch times dotted, link outages "
        "shaded.")
    # scheduled switching
    timeline = sw_sc.topology.timeline(n)
    mode_margins = [_exact_margin(top, sw_sc)[0] for _t, top in timeline]
    numbers["switching.modes"] = [(float(t), top.kind, m) for (t, top), m in
                                  zip(timeline, mode_margins, strict=True)]
    c = sw_sc.consensus_controller
    states: Literal["all", "received"] = (
        "received" if sw_sc.delay.states == "received" else "all")
    mats = [platoon_matrices(top.H, *c.gains.as_tuple(),
                             states=states) for _t, top in timeline]
    common = common_lyapunov(mats, tau_max, h=h, criterion="jensen")
    numbers["switching.common"] = common.status
    common_txt = (f" A common Jensen Lyapunov–Krasovskii functional for all "
                  f"{len(timeline)} modes at τ_max = {num(tau_max, 's')}, h = {num(h)} "
                  f"(`platoonlab.stability.common_lyapunov`): **{common.status}**"
                  + (" — the switched platoon is stable under arbitrary switching among "
                     "them, for any delay 0 ≤ τ(t) ≤ τ_max with τ̇ ≤ h."
                     if common.status == "feasible" else
                     " — no guarantee under switching from this test."))
    numbers["switching.status"] = sw.status
    numbers["switching.final"] = sw.metrics.final_max_abs_spacing_error
    all_above = all(m > tau_max for m in mode_margins)
    items = [
        "`switching`: " + "; ".join(f"from {num(t, 's')} `{top.kind}`, exact margin {num(m, 's')}"
                                      for (t, top), m in zip(timeline, mode_margins, strict=True))
        + f"; all above τ_max: {'yes' if all_above else 'no'}." + common_txt
        + f" Run: status `{sw.status}`, min gap {num(sw.metrics.min_gap, 'm')}, final max |spacing "
        f"error| {num(sw.metrics.final_max_abs_spacing_error, 'm')} (fixed complete graph, "
        f"`paper-varying`: {num(pv.metrics.final_max_abs_spacing_error, 'm')})."]
    # random link failures
    vis = visited_topologies(lf_sc)
    dur = vis["ends"] - vis["starts"]
    n_down = vis["down"].sum(axis=1)
    prev = np.vstack([np.zeros((1, vis["down"].shape[1]), dtype=bool), vis["down"][:-1]])
    outages = int(np.sum(vis["down"] & ~prev))
    cut = ~np.isfinite(vis["margins"])
    unstable0 = ~cut & ~vis["stable0"]
    stable0 = ~cut & vis["stable0"]
    below = stable0 & (vis["margins"] <= tau_max)
    entry: dict[str, Any] = {
        "status": lf.status, "segments": int(vis["starts"].size), "distinct": vis["distinct"],
        "outages": outages, "time_down": float(dur[n_down > 0].sum()),
        "max_down": int(n_down.max()), "time_unstable0": float(dur[unstable0].sum()),
        "time_below": float(dur[below].sum()), "time_cut": float(dur[cut].sum()),
        "final": lf.metrics.final_max_abs_spacing_error, "min_gap": lf.metrics.min_gap}
    c = lf_sc.consensus_controller
    text = (f"`link-failures` (seed {lf_sc.seed}): {outages} link outages, at least one link "
            f"down for {num(entry['time_down'], 's')} of {num(lf_sc.duration, 's')}, at most "
            f"{entry['max_down']} at once; the run visits {vis['distinct']} distinct topologies. ")
    if unstable0.any():
        k = int(np.flatnonzero(unstable0)[np.argmax(dur[unstable0])])
        eig = vis["eigs"][k]
        bound = c.position_gain / (c.acceleration_gain * c.speed_gain)
        entry["unstable0_example"] = (vis["labels"][k], eig)
        text += (f"For {num(entry['time_unstable0'], 's')} it is in topologies that are unstable "
                 f"even without delay (exact margin 0), e.g. with links {vis['labels'][k]} down")
        if eig is not None and abs(eig.imag) < 1e-12:
            text += (f": H has the eigenvalue {num(eig.real)} < k_x/(k_a k_v) = {num(bound)}, "
                     "below which the mode s³ + k_a λ s² + k_v λ s + k_x λ is not Hurwitz "
                     "(Routh–Hurwitz)")
        text += ". "
    if stable0.any():
        kmin = int(np.flatnonzero(stable0)[np.argmin(vis["margins"][stable0])])
        entry["min_margin"] = float(vis["margins"][kmin])
        text += (f"Among the others the smallest exact margin is "
                 f"{num(entry['min_margin'], 's')} (links {vis['labels'][kmin] or 'none'} down); "
                 f"time in topologies with 0 < margin ≤ τ_max: {num(entry['time_below'], 's')}; "
                 f"with a follower cut off from the leader: {num(entry['time_cut'], 's')}.")
    fails, n_bad = single_link_failures(lf_sc.build_topology(), *c.gains.as_tuple(),
                                        lf_sc.delay.states)
    if fails:
        entry["worst_single"] = (fails[0].label, fails[0].exact_margin)
        text += (f" Worst single-link failure of the complete graph "
                 f"(`platoonlab.stability.single_link_failures`): {fails[0].label}, exact "
                 f"margin {num(fails[0].exact_margin, 's')}"
                 + (" ≤ τ_max." if fails[0].exact_margin <= tau_max else " > τ_max.")
                 + (f" {n_bad} single links would cut a follower off." if n_bad else ""))
    if unstable0.any() or below.any():
        text += (" No Lyapunov–Krasovskii functional, per mode or common, can certify these "
                 "modes at τ_max (the constant delays up to τ_max are among those it would "
                 "cover), so no certificate here covers this run; it converges nevertheless.")
    text += (f" Run: status `{lf.status}`, min gap {num(lf.metrics.min_gap, 'm')}, final max "
             f"|spacing error| {num(lf.metrics.final_max_abs_spacing_error, 'm')}.")
    numbers["link-failures"] = entry
    items.append(text)
    spans = [(float(a), float(b), "topology unstable without delay" if u else "≥ 1 link down")
             for a, b, d, u in zip(vis["starts"], vis["ends"], n_down, unstable0, strict=True)
             if d > 0]
    kinds = " → ".join(f"{top.kind} ({num(t, 's')})" for t, top in timeline)
    panels = [
        {"result": sw, "title": f"switching: {kinds}; status {sw.status}",
         "vlines": [(float(t), "topology switch") for t, _top in timeline[1:]]},
        {"result": lf, "title": f"link-failures: {outages} link outages, status {lf.status}",
         "spans": spans},
    ]
    caption = f"Fig. {number}. Spacing errors under a switching topology and random link failures"
    fig = FigureSpec(f"fig{number:02d}.png", caption, "signal_panels",
                       {"panels": panels, "signal": "spacing_error", "title": caption,
                        "ncols": 1, "sharey": True})
    return BeyondFeature("switching", "Switching topology", [intro, Bullets(items)], fig,
                         numbers)
