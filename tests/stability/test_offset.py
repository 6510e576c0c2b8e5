"""Steady offset of the received-mode platoon (``docs/communication.md``) against the nonlinear
simulator and an independent integration of the sampled-data loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import platoonlab
import platoonlab.topology as T
from platoonlab.errors import PlatoonlabInputError
from platoonlab.scenarios import CommunicationSpec
from platoonlab.stability import (
    mean_age,
    platoon_matrices,
    sampled_offset,
    steady_offset,
)

V_L = 20.0  # paper-varying's leader speed, m/s


def _received(tau: float, duration: float, comm: CommunicationSpec | None = None,
              at_slots: bool = False) -> platoonlab.Scenario:
    sc = platoonlab.load_scenario("paper-varying")
    changes: dict[str, object] = {"delay.states": "received", "delay.kind": "constant",
                                  "delay.value": tau}
    if at_slots:  # start in the slots at the leader's speed: only the offset builds up
        step = sc.spacing_gap + sc.vehicle.length
        changes["followers.positions"] = [sc.leader.position - i * step
                                          for i in range(1, sc.n_followers + 1)]
        changes["followers.speeds"] = [sc.leader.speed] * sc.n_followers
    sc = sc.replace(**changes, duration=duration)
    return dataclasses.replace(sc, communication=comm)


def _final_mean(r: platoonlab.SimulationResult, window: float = 1.0) -> np.ndarray:
    return np.asarray(r.position_error[r.time > r.time[-1] - window].mean(axis=0))


def test_formula_is_the_one_checked_in_test_margin_vs_simulation() -> None:
    top = platoonlab.load_scenario("paper-varying").build_topology()
    ref = -V_L * 1.0 * np.linalg.solve(top.H, top.in_degree + top.pinning)
    np.testing.assert_allclose(steady_offset(top, V_L, 1.0), ref, rtol=1e-14)
    # complete graph, n = 4: H 𝟙 = P 𝟙 = 𝟙 and (D + P) 𝟙 = 4·𝟙, so e = −4 v_L τ 𝟙
    np.testing.assert_allclose(steady_offset(T.complete(4), V_L, 0.2), -16.0)
    # predecessor-leader: follower 1 only hears the leader, e_1 = −v_L τ exactly
    assert steady_offset(T.predecessor_leader(4), V_L, 0.2)[0] == pytest.approx(-4.0)


@pytest.mark.parametrize("topology", ["complete", "predecessor-leader"])
def test_continuous_delay_matches_the_simulator(topology: str) -> None:
    sc = _received(0.2, 150.0, at_slots=True).replace(**{"topology.kind": topology})
    r = platoonlab.simulate(sc, output_step=0.05)
    assert r.status == "ok"
    np.testing.assert_allclose(_final_mean(r), steady_offset(sc.build_topology(), V_L, 0.2),
                               atol=1e-5)


def test_every_state_delayed_gives_no_offset() -> None:
    sc = _received(0.1, 150.0, at_slots=True).replace(**{"delay.states": "all"})
    r = platoonlab.simulate(sc, output_step=0.05)
    assert np.abs(r.position_error[-1]).max() < 1e-4


def test_sampled_offset_matches_the_simulator_with_beacons() -> None:
    sc = _received(0.2, 150.0, CommunicationSpec(period=0.1), at_slots=True)
    r = platoonlab.simulate(sc, output_step=0.01)
    top = sc.build_topology()
    so = sampled_offset(top, V_L, 0.2, 0.1, 1.0, 1.0, sc.controller.acceleration_gain)
    assert so.stable
    np.testing.assert_allclose(_final_mean(r), so.mean, atol=1e-5)
    # mean age τ + T/2 to first order: −v_L · 0.25 s · 4 = −20 m, the exact mean −20.2986 m
    np.testing.assert_allclose(so.first_order, -20.0)
    assert np.abs(so.mean - so.first_order).max() < 0.02 * 20.0
    second = steady_offset(top, V_L, 0.2, 0.1, acceleration_gain=1.5)
    assert np.abs(so.mean - second).max() < 0.005


def _linear_sampled_loop(top: platoonlab.topology.Topology, tau: float, period: float,
                         ka: float, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """Independent integration (scipy) of the linearised sampled loop, no extrapolation."""
    n = top.n_followers
    A, B = platoon_matrices(top.H, 1.0, 1.0, ka, states="received")
    b = np.zeros(3 * n)
    b[2 * n:] = -V_L * (top.in_degree + top.pinning)
    z = np.zeros(3 * n)
    z[:n] = np.linspace(-3.0, 2.0, n)
    k_max = int(t_end / period) + 1
    sends = [k * period for k in range(k_max)]
    events = sorted({*sends, *(s + tau for s in sends)} | {t_end})
    events = [e for e in events if e <= t_end]
    samples: dict[int, np.ndarray] = {}
    held, held_s = z.copy(), 0.0
    t, out_t, out_e = 0.0, [], []
    for te in events:
        k = round(t / period)
        if abs(t - k * period) < 1e-9:
            samples[k] = z.copy()
        k_arr = round((t - tau) / period)
        if t - tau > -1e-9 and abs(t - tau - k_arr * period) < 1e-9:
            held, held_s = samples[k_arr], k_arr * period
        if te <= t + 1e-12:
            continue
        c, s0 = held, held_s
        sol = solve_ivp(lambda tt, zz, c=c, s0=s0: A @ zz + B @ c + b * (tt - s0), (t, te), z,
                        rtol=1e-11, atol=1e-12, dense_output=True)
        if te > t_end - 4 * period:
            grid = np.linspace(t, te, 40, endpoint=False)
            out_t += list(grid)
            out_e += list(sol.sol(grid)[:n].T)
        z, t = sol.y[:, -1], te
    return np.array(out_t), np.array(out_e)


@pytest.mark.parametrize(("tau", "period"), [(0.2, 0.1), (0.13, 0.1), (0.03, 0.05)])
def test_sampled_offset_matches_an_independent_integration(tau: float, period: float) -> None:
    top = T.predecessor_leader(4)
    so = sampled_offset(top, V_L, tau, period, ka=1.5)
    t, e = _linear_sampled_loop(top, tau, period, 1.5, 150.0)
    last = t > t[-1] - 2 * period + 1e-9  # two whole periods, equally spaced points
    np.testing.assert_allclose(e[last].mean(axis=0), so.mean, atol=2e-6)
    assert np.all(so.minimum <= so.mean) and np.all(so.mean <= so.maximum)
    # follower 1 hears only the leader: its mean offset is exactly −v_L (τ + T/2)
    assert so.mean[0] == pytest.approx(-V_L * (tau + period / 2), abs=1e-9)


def test_sampling_correction_is_second_order_in_the_period() -> None:
    top = T.bidirectional_leader(4)
    errs1, errs2 = [], []
    for period in (0.05, 0.025, 0.0125):
        tau = 0.2 + 0.3 * period  # same phase δ/T = 0.3 each time
        so = sampled_offset(top, V_L, tau, period, ka=2.0)
        errs1.append(np.abs(so.mean - steady_offset(top, V_L, tau, period)).max())
        errs2.append(np.abs(so.mean - steady_offset(top, V_L, tau, period,
                                                    acceleration_gain=2.0)).max())
    assert errs1[0] / errs1[1] == pytest.approx(4.0, rel=0.05)  # O(T²)
    assert errs1[1] / errs1[2] == pytest.approx(4.0, rel=0.05)
    assert errs2[1] / errs2[2] == pytest.approx(8.0, rel=0.05)  # with the T² term: O(T³)
    assert errs2[2] < 0.05 * errs1[2]


def test_compensation_removes_the_offset() -> None:
    """Extrapolated packets: the error dynamics have no forcing at constant leader speed."""
    tau, period = 0.02, 0.05
    r = platoonlab.simulate(_received(tau, 300.0, CommunicationSpec(period=period,
                                                                    compensate=True)),
                            output_step=0.05)
    assert r.status == "ok"
    assert np.abs(_final_mean(r)).max() < 1e-3
    assert steady_offset(T.complete(4), V_L, tau, period) == pytest.approx(-3.6)
    so = sampled_offset(T.complete(4), V_L, tau, period, compensate=True)
    assert so.stable and np.abs(so.mean).max() < 1e-9


def test_compensation_can_destabilise_the_loop() -> None:
    """With the seed's gains the extrapolation makes the sampled loop unstable at τ = 0.2 s,
    T = 0.1 s (lifted spectral radius > 1), and the simulator indeed diverges."""
    so = sampled_offset(T.complete(4), V_L, 0.2, 0.1, compensate=True)
    assert not so.stable
    assert sampled_offset(T.complete(4), V_L, 0.2, 0.1).stable
    r = platoonlab.simulate(_received(0.2, 200.0, CommunicationSpec(period=0.1,
                                                                    compensate=True)),
                            output_step=0.05)
    assert r.status == "diverged"


def test_mean_age_with_bernoulli_loss_matches_monte_carlo() -> None:
    rng = np.random.default_rng(0)
    tau, period, p = 0.05, 0.1, 0.3
    received = rng.random(200_000) >= p
    # age just after each beacon slot k: time since the newest received packet
    k = np.arange(received.size)
    last = np.maximum.accumulate(np.where(received, k, -1))
    ok = last >= 0
    gaps = (k - last)[ok] * period  # age at the start of each slot (beyond τ)
    mc = tau + float(np.mean(gaps + period / 2))
    assert mean_age(tau, period, p) == pytest.approx(mc, rel=5e-3)
    assert mean_age(tau, period) == pytest.approx(tau + period / 2)
    with pytest.raises(PlatoonlabInputError):
        mean_age(tau, period, 1.0)
    with pytest.raises(PlatoonlabInputError):
        steady_offset(T.complete(3), V_L, tau, period, loss=0.1, acceleration_gain=1.5)
