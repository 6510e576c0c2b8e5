"""The exact delay margin (characteristic roots) against the nonlinear simulator.

Two independent methods: the factorised margin of :mod:`platoonlab.stability` (and the
spectral method for the 'received' case) versus integrating the nonlinear platoon (eq. 8 with
the feedback linearisation of eq. 10). Below the margin the run must converge, above it
diverge.
"""

from __future__ import annotations

import numpy as np
import pytest

import platoonlab
from platoonlab.stability import DelaySystem, factorised_delay_margin, platoon_matrices

# (topology, beta): every one stable without delay with kx = kv = 1. Predecessor following is
# left out: H is one Jordan block, and at 0.95x its margin (0.70 s) the transient grows past
# the simulator's blow-up threshold (100x the initial error) before it decays.
CASES = [("complete", 4.0), ("complete", 1.5), ("predecessor-leader", 1.5),
         ("bidirectional-leader", 1.5), ("two-predecessor", 2.0)]


def _run(topology: str, beta: float, tau: float, duration: float) -> platoonlab.SimulationResult:
    sc = platoonlab.load_scenario("paper-varying").replace(
        **{"topology.kind": topology, "controller.beta": beta, "delay.kind": "constant",
           "delay.value": tau}, duration=duration)
    return platoonlab.simulate(sc, output_step=0.05)


@pytest.mark.parametrize(("topology", "beta"), CASES)
def test_converges_below_and_diverges_above_the_exact_margin(topology: str, beta: float) -> None:
    sc = platoonlab.load_scenario("paper-varying").replace(**{"topology.kind": topology})
    margin = factorised_delay_margin(sc.build_topology().H, 1.0, 1.0, beta)
    assert margin.delay_free_stable and 0 < margin.tau < np.inf
    below = _run(topology, beta, 0.95 * margin.tau, 300.0)
    above = _run(topology, beta, 1.05 * margin.tau, 300.0)
    assert below.status in ("ok", "collision") and below.metrics.growth_rate < 0, below.metrics
    assert above.status == "diverged", (above.metrics, above.divergence_reason)


def test_received_mode_is_delay_independent_for_the_seed_platoon() -> None:
    """Own states undelayed: the Kronecker/spectral method finds no imaginary-axis crossing
    (margin ∞), and the nonlinear platoon indeed converges at τ = 1 s (five times the margin
    of the all-delayed case) — to the steady offset e = −v_L τ H⁻¹(D + P)𝟙 that a late view
    of moving neighbours implies (steady state of eq. 13 with x_j(t − τ) = x_j(t) − v_L τ)."""
    sc = platoonlab.load_scenario("paper-varying").replace(**{"delay.states": "received"})
    topology = sc.build_topology()
    a0, a1 = platoon_matrices(topology.H, 1.0, 1.0, 1.5, states="received")
    system = DelaySystem(a0, a1)
    assert system.exact_margin().tau == np.inf
    assert system.rightmost_roots(1.0, k=3).max_real < 0
    tau = 1.0
    r = platoonlab.simulate(sc.replace(**{"delay.kind": "constant", "delay.value": tau},
                                       duration=300.0), output_step=0.05)
    assert r.status != "diverged"
    d_plus_p = topology.in_degree + topology.pinning
    offset = -sc.leader.speed * tau * np.linalg.solve(topology.H, d_plus_p)
    np.testing.assert_allclose(r.position_error[-1], offset, atol=1e-6)
    assert np.abs(r.speed[-1, 1:] - r.speed[-1, 0]).max() < 1e-6
