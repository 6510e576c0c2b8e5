"""What the certificates read from a scenario: its delay bounds and whether its topology switches.

Used by :mod:`platoonlab.stability._scenario_certificate` and
:mod:`platoonlab.stability._switching` alike (one home, so neither imports the other for it).
"""

from __future__ import annotations

from typing import Any

__all__ = ["MAX_RATE_BOUND", "delay_bounds", "has_switching", "lmi_rate_bound"]

MAX_RATE_BOUND = 0.999
"""Largest delay-rate bound h passed to the LMIs (they need h < 1)."""


def delay_bounds(scenario: Any) -> tuple[float, float, bool, str]:
    """(τ_max s, rate bound h, constant?, note) of a scenario's delay.

    For ``amplitude·|sin(ω t)|`` the rate bound is h = amplitude·ω (the seed's §5.2 reads
    h = 0.085 from 0.085|sin t|). A delay that jumps (sawtooth drops, random or step tables)
    is not continuously differentiable, as Theorem 2 assumes: the note says so.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    tau_max : float
        Largest delay (s).
    h : float
        Bound on the delay derivative.
    constant : bool
        Whether the delay is constant.
    note : str
        Why Theorem 2 does not cover the delay (empty if it does).
    """
    delay = scenario.build_delay()
    note = ""
    if not delay.is_continuous:
        note = (f"the {scenario.delay.kind} delay jumps; Theorem 2 assumes a continuously "
                "differentiable τ(t), so it does not cover this delay")
    return float(delay.max_value), float(delay.rate_bound), bool(delay.is_constant), note


def lmi_rate_bound(h: float, constant: bool) -> float:
    """The rate bound the time-varying LMIs are run with: 0 for a constant delay, else ``h``
    capped at :data:`MAX_RATE_BOUND`."""
    return 0.0 if constant else min(float(h), MAX_RATE_BOUND)


def has_switching(scenario: Any) -> tuple[bool, bool]:
    """(has a topology schedule, has random link failures)."""
    spec = scenario.topology
    sched = bool(getattr(spec, "schedule", ()))
    fail = getattr(spec, "failures", None)
    return sched, bool(fail is not None and getattr(fail, "rate", 0.0) > 0.0)
