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


FALLBACK_OUTAGE = """
name = "fallback-outage"
duration = {duration}
[leader]
speed = 20.0
[leader.profile]
kind = "step"
time = 25.0
speed = 22.0
[followers]
positions = [46.0, 21.0, -4.0, -28.0]
speeds = [20.0, 20.0, 20.0, 20.0]
[topology]
kind = "predecessor-leader"
[controller]
kind = "consensus"
beta = 3.0
fallback = "acc"
fallback_after = 0.3
[delay]
kind = "constant"
value = 0.05
[communication]
period = 0.1
loss = {{ kind = "outage", start = 20.0 }}
"""


def test_a_platoon_settling_onto_other_gaps_is_not_diverged(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """An outage from 20 s hands the followers to ACC, whose gaps (r + h v) are not the
    policy's: the gap errors rise towards a limit while the speed errors die out. The 40 s run
    was 'diverged (error envelope growing at 0.114 1/s)'; run to 150 s it settles, every gap
    at ACC's r + h v = 20 + 1.5 · 22 = 53 m. The 40 s run is now 'ok' too."""
    runs = {}
    for duration in (40.0, 150.0):
        path = tmp_path / f"outage-{duration:g}.toml"
        path.write_text(FALLBACK_OUTAGE.format(duration=duration))
        runs[duration] = platoonlab.simulate(path)
    long = runs[150.0]
    assert long.status == "ok"
    gaps = long.gap[-1]
    np.testing.assert_allclose(gaps, 20.0 + 1.5 * 22.0, atol=1e-3)  # settled on ACC's gaps
    np.testing.assert_allclose(long.speed[-1], 22.0, atol=1e-3)
    short = runs[40.0]
    assert short.status == "ok" and short.metrics.growth_rate > 1e-3  # the errors still rise
    np.testing.assert_allclose(short.speed, long.speed[: short.time.size], atol=1e-6)


def test_received_states_stable_in_a_window_of_delays_settle_onto_their_offset() -> None:
    """Bidirectional, β = 3, only the received states delayed by 1.0 s: unstable without delay
    and stable for τ in (0.155, 2.80) s (axis crossings; independently: rightmost root
    −0.0788 1/s at 1.0 s). The run's gaps approach the offset of the delayed positions, and it
    was 'diverged' (the spectrum was refused: root and margin 'disagreed')."""
    sc = platoonlab.load_scenario("paper-constant").replace(
        **{"topology.kind": "bidirectional", "controller.beta": 3.0, "delay.value": 1.0,
           "delay.states": "received"})
    spectrum = platoonlab.stability.spectral_abscissa(
        sc.build_topology().H, 1.0, 1.0, 3.0, 1.0, states="received")
    assert spectrum.stable is True and spectrum.abscissa == pytest.approx(-0.0788, abs=1e-3)
    assert platoonlab.simulate(sc).status == "ok"
    cert = platoonlab.stability.certify_scenario(sc, stages=("exact",))
    assert not cert.delay_free_stable and cert.extras.intervals is not None
    (lo, hi), = cert.extras.intervals.intervals
    assert lo == pytest.approx(0.1547, abs=1e-3) and hi >= 2.0
    assert cert.extras.intervals.contains(1.0) and not cert.extras.intervals.contains(0.1)
