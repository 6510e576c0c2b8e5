"""Certificates of a linear loop shared by every controller kind: the LMI bound over its
decoupled components, its stable delay intervals, the rate bound the LMIs take, and the exact
margin of every topology mode a run visits."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from platoonlab.stability._certificate import CriterionBound
from platoonlab.stability._progress import Budget
from platoonlab.stability._scenario_delay import MAX_RATE_BOUND

__all__ = ["INTERVAL_BOUND_MAX", "MAX_MODES", "component_criterion", "loop_intervals",
           "mode_margins", "rate_bound"]

INTERVAL_BOUND_MAX = 50.0
"""Largest delay (s) searched for stable intervals."""


def rate_bound(h: float, constant: bool, jumps: bool) -> float:
    """The rate bound the LMIs use: 0 (constant), 1 for a delay that jumps (the functional
    with μ = 1 does not involve τ(t): every τ(t) in [0, τ_max] is covered), else h (< 1)."""
    if constant:
        return 0.0
    if jumps:
        return 1.0
    return min(h, MAX_RATE_BOUND)


def _interval_bound(tau: float, margin: float) -> float:
    candidates = [2.0, 2.0 * tau]
    if math.isfinite(margin) and margin > 0:
        candidates.append(3.0 * margin)
    return float(min(max(candidates), INTERVAL_BOUND_MAX))


def component_criterion(loop: Any, criterion: str, rate: float, solver: str,
                         budget: Budget) -> CriterionBound:
    """The largest delay ``criterion`` certifies, the smallest over the loop's decoupled
    components (a cascade of exponentially stable parts is stable whatever the delays)."""
    from platoonlab.stability._structure import components
    from platoonlab.stability._system import DelaySystem

    if criterion == "bessel-legendre" and rate > 0:
        return CriterionBound(criterion, None, rate, "skipped", note="constant delays only")
    comps = components(loop.A0, loop.A1, loop.m, loop.A1_age)
    if any(c.A1_age.any() for c in comps):
        return CriterionBound(criterion, None, rate, "skipped", "components",
                              "received data are extrapolated by their age: not covered")
    taus, notes = [], []
    for comp in comps:
        if not comp.delayed:
            continue
        res = DelaySystem(comp.A0, comp.A1).max_delay(criterion, h=rate, solver=solver,
                                                      limit=budget.wrap)
        taus.append(res.tau)
        if res.note:
            notes.append(res.note)
    if budget.hit:
        notes.append(budget.note)
    if not taus:
        return CriterionBound(criterion, math.inf, rate, "unbounded", "components",
                              "the delay enters no component's own loop (a cascade)")
    tau = float(max(0.0, min(taus)))
    return CriterionBound(criterion, tau, rate, "ok" if tau > 0 else "infeasible",
                          "components", "; ".join(dict.fromkeys(notes)))


def loop_intervals(graph: Any, loop: Any, margin: float, tau: float, kx: float,
               kv: float, ka: float, states: str = "all") -> Any:
    """The stable constant delays of the seed's loop over ``graph`` (every state delayed: per
    eigenvalue of H; only the received ones: the general delay system of its dense H) or of
    the linearised ``loop`` (per decoupled component), up to a bound from ``tau`` and the
    exact ``margin`` (s); an interval that reaches the bound is followed to its upper end (up
    to :data:`INTERVAL_BOUND_MAX`)."""
    from platoonlab.stability._intervals import intersect, mode_intervals, system_intervals
    from platoonlab.stability._matrices import platoon_matrices
    from platoonlab.stability._structure import components

    bound = _interval_bound(tau, margin)
    if loop is None and states != "all":
        return system_intervals(*platoon_matrices(graph.H, kx, kv, ka, states="received"),
                                bound, follow=INTERVAL_BOUND_MAX)
    if loop is None:
        return mode_intervals(graph.eigenvalues, kx, kv, ka, bound, follow=INTERVAL_BOUND_MAX)
    comps = [c for c in components(loop.A0, loop.A1, loop.m, loop.A1_age)]
    if any(c.A1_age.any() for c in comps):
        return None
    parts = [system_intervals(c.A0, c.A1, bound, follow=INTERVAL_BOUND_MAX)
             for c in comps if c.delayed]
    return intersect(parts) if parts else None


MAX_MODES = 32
"""Distinct topology modes (link-weight segments of the run) certified at most."""


def mode_margins(scenario: Any, tau: float) -> tuple[Any, ...]:
    """The exact margin of every distinct topology mode the run visits (its link schedule's
    segments: the schedule and the drawn link failures), each from its linearised loop."""
    from platoonlab.simulation._links import link_schedule
    from platoonlab.stability._classic_margin import classic_margin
    from platoonlab.stability._extras import ModeMargin
    from platoonlab.stability._linearised import linear_loop

    links = link_schedule(scenario)
    seen: set[bytes] = set()
    out: list[Any] = []
    for start, row in zip(links.starts, links.weights, strict=True):
        key = np.ascontiguousarray(row).tobytes()
        if key in seen or len(out) >= MAX_MODES:
            continue
        seen.add(key)
        margin = classic_margin(linear_loop(scenario, time=float(start)))
        out.append(ModeMargin(float(start), margin.tau, margin.critical_frequency,
                              margin.delay_free_stable, None,
                              bool(tau < margin.tau) if margin.delay_free_stable else False))
    return tuple(out)


