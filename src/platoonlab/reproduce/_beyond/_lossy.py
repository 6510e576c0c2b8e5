"""Beyond the seed, 2: sampled 10 Hz communication with loss, and the steady offset."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from platoonlab.reproduce._beyond._runs import TAIL, Runs, collisions_text, tail_index
from platoonlab.reproduce._format import num, per_follower
from platoonlab.reproduce._records import BeyondFeature, Block, FigureSpec, Paragraph, Table
from platoonlab.stability import steady_offset

if TYPE_CHECKING:
    from platoonlab.scenarios import Scenario


def _analytic_offset(sc: Scenario, tau_bar: float, loss: float | None) -> tuple[Any, str]:
    """First-order steady offset e (m, per follower) and how it was computed."""
    comm = sc.communication
    period = float(comm.period) if comm is not None else 0.0
    topology = sc.build_topology()
    if loss is None:
        return steady_offset(topology, sc.leader.speed, tau_bar, period), "steady_offset"
    return (steady_offset(topology, sc.leader.speed, tau_bar, period, loss=loss),
            "steady_offset(loss=p)")


def lossy(runs: Runs, number: int) -> BeyondFeature:
    """Sampled 10 Hz communication with Bernoulli and bursty loss, and the steady offset."""
    cases = [("lossy-10hz, p = 0", "lossy-10hz", {"communication.loss.p": 0.0}),
             ("lossy-10hz", "lossy-10hz", {}),
             ("bursty-10hz", "bursty-10hz", {})]
    numbers: dict[str, Any] = {}
    base_sc, _ = runs.get("lossy-10hz")
    comm = base_sc.communication
    assert comm is not None
    period = float(comm.period)
    n = base_sc.n_followers
    table = Table(["run", "status", "collisions", "mean loss", "τ̄ (s)",
                   *(f"e_{i} sim (m)" for i in range(1, n + 1)),
                   "e analytic, ā = τ̄ + T/2 (m)", "e analytic with loss (m)"])
    blocks: list[Block] = [
        Paragraph(f"`lossy-10hz` sends beacons every T = {num(period, 's')} under the seed's "
                  f"delay τ(t) = {num(base_sc.delay.param('amplitude'))}|sin t| s with "
                  f"{num(100 * comm.loss.p)} % independent loss; own states are measured on "
                  "board and only received states are late (`delay.states = "
                  f"\"{base_sc.delay.states}\"`). `bursty-10hz` loses packets in Gilbert–Elliott "
                  "bursts and extrapolates each held packet by its age. "
                  f"Fig. {number} shows the spacing errors; the dashed line is the analytic "
                  "steady gap error of follower 1."),
        Paragraph("Analytic steady offset in received mode: e = −v_L ā H⁻¹(D+P)𝟙 (negative: "
                  "behind the slot), with the mean packet age ā = τ̄ + T/2 without loss, and "
                  "ā = τ̄ + T(1+p)/(2(1−p)) with Bernoulli loss p "
                  "(`platoonlab.stability.mean_age`). "
                  f"τ̄ is the mean of τ(t) over the last {num(TAIL, 's')}; the simulated value is "
                  "the time average of the position error x_i + s_i − x_L over the same window."),
        table]
    panels = []
    for label, name, changes in cases:
        sc, r = runs.get(name, **changes)
        c = sc.communication
        assert c is not None
        k = tail_index(r)
        sim = r.position_error[k:].mean(axis=0)
        tau_bar = float(np.mean(sc.build_delay().value(r.time[k:])))
        loss = float(c.loss.mean_loss)
        e_half, how = _analytic_offset(sc, tau_bar, None)
        e_loss = None
        if c.compensate:
            note_loss = "n/a (age compensation)"
            note_half = "n/a (age compensation)"
        else:
            note_half = per_follower(e_half)
            if c.loss.kind == "bernoulli" and loss > 0:
                e_loss, _ = _analytic_offset(sc, tau_bar, loss)
                note_loss = per_follower(e_loss) if e_loss is not None else "n/a"
            elif loss == 0:
                note_loss = "same (no loss)"
            else:
                note_loss = "n/a (bursty loss)"
        numbers[label] = {"status": r.status, "n_collisions": len(r.collisions),
                          "tau_bar": tau_bar, "mean_loss": loss, "sim": [float(v) for v in sim],
                          "analytic_half": None if c.compensate else [float(v) for v in e_half],
                          "analytic_loss": None if e_loss is None else [float(v) for v in e_loss],
                          "how": how}
        table.rows.append([label, r.status, str(len(r.collisions)), num(100 * loss, "%", 3),
                           num(tau_bar), *(num(float(v)) for v in sim), note_half, note_loss])
        hl = []
        ref = e_loss if e_loss is not None else (None if c.compensate else e_half)
        if ref is not None:
            hl = [(-float(ref[0]), f"analytic gap error of follower 1 = {num(-float(ref[0]), 'm')}")]
        if r.collisions:
            hl.append((-float(sc.spacing_gap), f"contact (gap 0, error −{num(sc.spacing_gap, 'm')})"))
        panels.append({"result": r, "title": f"{label}: status {r.status}"
                       + (f", {len(r.collisions)} collisions" if r.collisions else ""),
                       "hlines": hl})
    ref_p0 = numbers["lossy-10hz, p = 0"]
    lossy_n = numbers["lossy-10hz"]
    rel0 = max(abs(s - a) / abs(a) for s, a in zip(ref_p0["sim"], ref_p0["analytic_half"],
                                                     strict=True))
    mean_sim = float(np.mean(lossy_n["sim"]))
    blocks.append(Paragraph(
        f"Without loss the simulated offset agrees with ā = τ̄ + T/2 to "
        f"{num(100 * rel0, '%', 2)}. With {num(100 * lossy_n['mean_loss'], '%', 3)} loss "
        f"the simulated offset ({num(mean_sim, 'm')} on average) is "
        f"{num(mean_sim / float(np.mean(lossy_n['analytic_half'])), digits=3)}"
        "× the lossless formula: lost packets make the held states older on average, as "
        "the mean age with loss predicts"
        + (f" ({num(float(np.mean(lossy_n['analytic_loss'])), 'm')})."
           if lossy_n["analytic_loss"] is not None else ".")))
    bursty = numbers["bursty-10hz"]
    if bursty["status"] != "ok":
        _bsc, bursty_r = runs.get("bursty-10hz")
        _dsc, diag = runs.get("lossy-10hz", **{"communication.compensate": True})
        _dsc0, diag0 = runs.get("lossy-10hz", **{"communication.compensate": True,
                                                 "communication.loss.p": 0.0})
        numbers["lossy-10hz, compensate"] = {"status": diag.status,
                                             "n_collisions": len(diag.collisions),
                                             "growth_rate": diag.metrics.growth_rate}
        numbers["lossy-10hz, compensate, p = 0"] = {"status": diag0.status,
                                                    "growth_rate": diag0.metrics.growth_rate}
        text = (f"`bursty-10hz` ends `{bursty['status']}` (error-envelope growth rate "
                f"{num(bursty_r.metrics.growth_rate, '1/s', 3)}; {collisions_text(bursty_r)}). "
                "To separate its two changes from `lossy-10hz`, the run also simulates "
                "`lossy-10hz` with `communication.compensate = true`: "
                f"`{diag.status}` (growth {num(diag.metrics.growth_rate, '1/s', 3)}, "
                f"{len(diag.collisions)} collisions), and the same without loss: `{diag0.status}` "
                f"(growth {num(diag0.metrics.growth_rate, '1/s', 3)}).")
        if diag.status != "ok" and numbers["lossy-10hz"]["status"] == "ok":
            text += (" With independent loss as well, extrapolating the held packets by their age "
                     "(not the burstiness of the loss) is what destabilises the platoon.")
        blocks.append(Paragraph(text))
    caption = f"Fig. {number}. Spacing errors with 10 Hz beacons: no loss, Bernoulli loss, bursty loss"
    fig = FigureSpec(f"fig{number:02d}.png", caption, "signal_panels",
                       {"panels": panels, "signal": "spacing_error", "title": caption,
                        "ncols": 1})
    return BeyondFeature("lossy", "Lossy 10 Hz communication", blocks, fig, numbers)
