"""The exact margin of a scenario whose topology follows a schedule (``[[topology.schedule]]``),
and the string stability of one of its topologies (:func:`topology_string`).

A run visits every topology of its schedule, each for a stretch of time, and its errors grow
while it is in a topology that is unstable at its delay; after the last switch, the last
topology decides where the run ends. So the margin of the scenario is the smallest margin of
its topologies: below it every topology is stable at the delay, above it at least one is not.
(Stability under the switches themselves is the switching certificate's part,
:func:`~platoonlab.stability.certify_switching`: a common functional, or a dwell time.)

Each topology's margin is computed as the certificate computes that of t = 0: in the seed's
model from its H (:func:`~platoonlab.stability._certificate.platoon_margin`), beyond it from
the loop linearised in that topology (:func:`~platoonlab.stability.linear_loop` at the
topology's start time).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from platoonlab.stability._certificate import platoon_margin
from platoonlab.stability._margin import DelayMargin
from platoonlab.stability._scenario_model import scenario_gains

__all__ = ["ScheduledMode", "as_delay_margin", "mode_string", "schedule_modes", "smallest_mode",
           "topology_string"]


@dataclass(frozen=True)
class ScheduledMode:
    """One topology of a schedule.

    Attributes
    ----------
    start : float
        When the run enters it, s (0 for the scenario's own ``[topology]``).
    kind : str
        Its ``kind``.
    margin : DelayMargin
        Its exact constant-delay margin (s).
    graph, loop
        What its stable delay intervals are computed from: its graph (the seed's model) or
        its linearised loop (beyond it); the other is None.
    """

    start: float
    kind: str
    margin: DelayMargin
    graph: Any = None
    loop: Any = None


def as_delay_margin(margin: Any) -> DelayMargin:
    """A linearised loop's :class:`~platoonlab.stability.ClassicMargin` as the
    :class:`DelayMargin` the consensus certificate reports."""
    return DelayMargin(margin.tau, margin.critical_frequency, None, None,
                       margin.delay_free_stable, method=f"linearised/{margin.method}",
                       verified=margin.verified, note=margin.note)


def schedule_modes(scenario: Any, loop: Any) -> tuple[ScheduledMode, ...]:
    """Every distinct topology of ``scenario``'s schedule, the one at t = 0 first, with its
    exact margin (module docstring); a topology the schedule returns to is listed once.
    ``loop`` is the scenario's loop at t = 0 beyond the seed's model
    (:func:`~platoonlab.stability._scenario_model.beyond_seed_loop`), None within it."""
    from platoonlab.stability._classic_margin import classic_margin
    from platoonlab.stability._graph import from_topology
    from platoonlab.stability._linearised import linear_loop

    kx, kv, ka = scenario_gains(scenario)
    seen: set[bytes] = set()
    modes = []
    for start, topology in scenario.topology.timeline(scenario.n_followers):
        key = np.ascontiguousarray(topology.H, dtype=float).tobytes()
        if key in seen:
            continue
        seen.add(key)
        kind = str(getattr(topology, "kind", ""))
        if loop is not None:
            mode_loop = loop if start == 0.0 else linear_loop(scenario, time=float(start))
            modes.append(ScheduledMode(float(start), kind,
                                       as_delay_margin(classic_margin(mode_loop)),
                                       loop=mode_loop))
        else:
            graph = from_topology(topology)
            modes.append(ScheduledMode(float(start), kind,
                                       platoon_margin(topology.H, kx, kv, ka,
                                                      scenario.delay.states), graph=graph))
    return tuple(modes)


def smallest_mode(modes: tuple[ScheduledMode, ...]) -> ScheduledMode:
    """The topology with the smallest margin (the earliest of equal ones; an unknown, NaN
    margin counts as the smallest)."""
    return min(modes, key=lambda m: (-np.inf if np.isnan(m.margin.tau) else m.margin.tau,
                                     m.start))


def mode_string(scenario: Any, mode: ScheduledMode, tau: float) -> tuple[bool | None, float]:
    """The string verdict and peak gain (dimensionless) of one topology of the schedule at
    the delay ``tau`` (s), as the certificate computes that of t = 0 (None and nan where they
    do not apply: a topology not of predecessor type, or no equilibrium of the gaps)."""
    ss = topology_string(scenario, tau, mode.graph, mode.loop)
    return (ss.string_stable, ss.peak_gain) if ss.applicable else (None, float("nan"))


def topology_string(scenario: Any, tau: float, topology: Any, loop: Any) -> Any:
    """The :class:`~platoonlab.stability.StringStability` of the scenario's consensus law over
    ``topology`` at the delay ``tau`` (s), as the certificate computes it: beyond the seed's
    model the string peak of the linearised ``loop`` (None within it), else the seed's string
    transfer functions over ``topology`` (a Topology or a PlatoonGraph)."""
    import warnings

    from platoonlab.stability._string import (
        StringInstabilityWarning,
        StringStability,
        string_stability,
    )

    if loop is not None:
        from platoonlab.stability._classic import string_peak

        sp = string_peak(loop, tau)
        return StringStability(sp.stable is not None, sp.peak, sp.frequency, sp.stable,
                               note=sp.note)
    kx, kv, ka = scenario_gains(scenario)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StringInstabilityWarning)
        return string_stability(topology, tau, kx, kv, ka, states=scenario.delay.states,
                                warn=False)
