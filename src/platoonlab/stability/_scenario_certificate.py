"""Certificates for a :class:`~platoonlab.scenarios.Scenario` (what ``platoonlab certify`` runs)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from platoonlab.stability._certificate import Coverage, PlatoonCertificate, certify_platoon


def delay_bounds(scenario: Any) -> tuple[float, float, bool, str]:
    """(τ_max s, rate bound h, constant?, note) of a scenario's delay.

    For ``amplitude·|sin(ω t)|`` the rate bound is h = amplitude·ω (the seed's §5.2 reads
    h = 0.085 from 0.085|sin t|). A delay that jumps (sawtooth drops, random or step tables)
    is not continuously differentiable, as Theorem 2 assumes: the note says so.
    """
    delay = scenario.build_delay()
    note = ""
    if not delay.is_continuous:
        note = (f"the {scenario.delay.kind} delay jumps; Theorem 2 assumes a continuously "
                "differentiable τ(t), so it does not cover this delay")
    return float(delay.max_value), float(delay.rate_bound), bool(delay.is_constant), note


def certify_scenario(scenario: Any, solver: str = "CLARABEL", r: float = 2.0) -> PlatoonCertificate:
    """All certificates for the scenario's topology, gains and delay.

    Parameters
    ----------
    scenario : Scenario
    solver : {"CLARABEL", "SCS", "MOSEK"}
        SDP solver for the LMIs.
    r : float
        Razumikhin factor of Theorem 1 (the seed uses 2).

    Returns
    -------
    PlatoonCertificate
    """
    tau, h, constant, note = delay_bounds(scenario)
    c = scenario.controller
    cert = certify_platoon(scenario.build_topology(), kx=c.position_gain, kv=c.speed_gain,
                           ka=c.acceleration_gain, tau=tau, h=min(h, 0.999), constant=constant,
                           states=scenario.delay.states, r=r, solver=solver)
    if note:
        cov = cert.covered
        cert = replace(cert, covered=Coverage(cov.exact_margin, cov.theorem1, False),
                       notes=(*cert.notes, note))
    return cert
