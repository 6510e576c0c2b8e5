"""Literature baselines (PATH CACC, Ploeg CACC, Plexe consensus) on the seed's vehicles."""

from __future__ import annotations

import math

import numpy as np
import pytest

import platoonlab
from platoonlab.controllers._baselines import PathCACC, PlexeConsensus, PloegCACC, Signals
from platoonlab.simulation._baseline_sim import (
    BaselineSolver,
    baseline_spacing_error,
    simulate_baseline,
)
from platoonlab.simulation._problem import compile_problem
from platoonlab.simulation._simulate import output_times

CONTROLLERS = [PathCACC(), PloegCACC(), PlexeConsensus()]
IDS = [c.name for c in CONTROLLERS]
L = 4.5
R = 20.0
FAST = 5e-3  # RK4 step for the long runs in the tests (the reported numbers use 1 ms)


@pytest.fixture(scope="module")
def seed() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-varying")


def _no_delay(sc: platoonlab.Scenario) -> platoonlab.Scenario:
    return sc.replace(**{"delay.kind": "constant", "delay.value": 0.0})


def _equilibrium(sc: platoonlab.Scenario, c: object, speed: float = 20.0
                 ) -> platoonlab.Scenario:
    lengths = np.full(5, L)
    gap = c.desired_gap(np.full(4, speed), speed, R, lengths)  # type: ignore[attr-defined]
    x = [70.0]
    for g in gap:
        x.append(x[-1] - L - float(g))
    return sc.replace(**{"followers.positions": x[1:], "followers.speeds": [speed] * 4})


# --- the laws against hand computations -------------------------------------------------------

def _signals(x: list[float], v: list[float], a: list[float],
             u: list[float] | None = None) -> Signals:
    ctrl = np.zeros(len(x)) if u is None else np.asarray(u, float)
    return Signals(np.asarray(x, float), np.asarray(v, float), np.asarray(a, float), ctrl)


def test_path_cacc_gains_and_law_by_hand() -> None:
    c = PathCACC()
    # C1 = 0.5, ξ = 1, ω_n = 0.2: α = (0.5, 0.5, −(2 − 0.5)·0.2, −0.5·0.2, −0.04)
    assert c.alphas == pytest.approx((0.5, 0.5, -0.3, -0.1, -0.04), abs=1e-15)
    own = _signals([100.0, 76.0, 50.0], [20.0, 18.0, 21.0], [0.0, 0.3, -0.2])
    rx = _signals([99.0, 75.5, 49.0], [19.5, 18.5, 20.0], [0.4, 0.2, -0.1])
    a = c.desired_acceleration(own, rx, np.full(3, L), R, 0.05)
    # follower 1: gap 100−76−4.5 = 19.5, ε = 0.5; pred = leader received (v 19.5, a 0.4)
    f1 = 0.5 * 0.4 + 0.5 * 0.4 - 0.3 * (18.0 - 19.5) - 0.1 * (18.0 - 19.5) - 0.04 * 0.5
    # follower 2: gap 76−50−4.5 = 21.5, ε = −1.5; pred received (v 18.5, a 0.2)
    f2 = 0.5 * 0.2 + 0.5 * 0.4 - 0.3 * (21.0 - 18.5) - 0.1 * (21.0 - 19.5) - 0.04 * -1.5
    assert a == pytest.approx([f1, f2], abs=1e-14)
    # ξ > 1 uses sqrt(ξ² − 1)
    c2 = PathCACC(c1=0.3, xi=2.0, omega_n=0.5)
    root = 2.0 + math.sqrt(3.0)
    assert c2.alphas[2] == pytest.approx(-(4.0 - 0.3 * root) * 0.5)
    assert c2.alphas[3] == pytest.approx(-0.3 * root * 0.5)
    with pytest.raises(ValueError):
        PathCACC(xi=0.9)


def test_ploeg_law_by_hand() -> None:
    c = PloegCACC()
    own = _signals([100.0, 70.0], [20.0, 19.0], [0.5, 0.2], [0.5, 0.1])
    rx = _signals([99.0, 69.0], [19.0, 18.0], [0.3, 0.0], [0.3, 7.0])
    # e = (100 − 70 − 4.5) − (20 + 0.5·19) = −4; ė = 20 − 19 − 0.5·0.2 = 0.9
    rate = c.state_rate(own, rx, np.full(2, L), R)
    assert rate == pytest.approx([(-0.1 + 0.2 * -4.0 + 0.7 * 0.9 + 0.3) / 0.5], abs=1e-14)
    assert c.desired_acceleration(own, rx, np.full(2, L), R, 0.0) == pytest.approx([0.1])


def test_consensus_law_by_hand() -> None:
    c = PlexeConsensus()
    k = c.gain_matrix(3)
    assert k[1, 0] == 460 and k[2, 0] == 80 and k[2, 1] == 860 and k.sum() == 460 + 80 + 860
    own = _signals([200.0, 160.0, 120.0], [20.0, 21.0, 19.0], [0.0, 0.0, 0.0])
    rx = _signals([198.0, 158.5, 118.0], [20.0, 20.5, 19.5], [0.0, 0.0, 0.0])
    tau = 0.1
    a = c.desired_acceleration(own, rx, np.full(3, L), R, tau)
    d = 0.8 * 20.0 + L + R  # desired front-to-front distance per slot, v_0 received = 20
    x0, x1 = 198.0 + tau * 20.0, 158.5 + tau * 20.5  # received, extrapolated by their age
    f1 = (-1800 * (21.0 - 20.0) - 460 * (160.0 - x0 + d)) / 1000
    f2 = (-1800 * (19.0 - 20.0) - (80 * (120.0 - x0 + 2 * d) + 860 * (120.0 - x1 + d)) / 2) / 1000
    assert a == pytest.approx([f1, f2], abs=1e-12)
    b = PlexeConsensus(predict=False).desired_acceleration(own, rx, np.full(3, L), R, tau)
    assert b[0] == pytest.approx((-1800 * 1.0 - 460 * (160.0 - 198.0 + d)) / 1000, abs=1e-12)


def _ploeg_gamma(w: np.ndarray, h: float, kp: float, kd: float, lag: float,
                 delay: float = 0.0) -> np.ndarray:
    """|Γ(jω)| of Ploeg's CACC: Γ = (K G + D) / (H (1 + K G)) (derived from the law)."""
    s = 1j * w
    g = 1.0 / (s * s * (lag * s + 1.0))
    k = kp + kd * s
    hh = h * s + 1.0
    d = np.exp(-delay * s)
    return np.abs((k * g + d) / (hh * (1.0 + k * g)))


def test_ploeg_string_stable_without_delay() -> None:
    c = PloegCACC()
    w = np.logspace(-3, 2, 20000)
    for lag in (0.1, 0.5):  # the seed's engine constant μ, and Plexe's default actuator lag
        gam = _ploeg_gamma(w, c.time_headway, c.kp, c.kd, lag)
        assert gam[0] == pytest.approx(1.0, abs=1e-5)
        assert gam.max() <= 1.0 + 1e-12
    # without delay Γ reduces to 1/(h s + 1); the delay on u_{i−1} is what costs string
    # stability: at a constant 0.15 s the defaults lose it and a 0.7 s headway regains it
    s = 1j * w
    assert _ploeg_gamma(w, 0.5, c.kp, c.kd, 0.1) == pytest.approx(np.abs(1 / (0.5 * s + 1)))
    assert _ploeg_gamma(w, 0.5, c.kp, c.kd, 0.1, delay=0.15).max() > 1.01
    assert _ploeg_gamma(w, 0.7, c.kp, c.kd, 0.1, delay=0.15).max() <= 1.0 + 1e-12


# --- closed loop on the nonlinear vehicles ------------------------------------------------------

@pytest.mark.parametrize("c", CONTROLLERS, ids=IDS)
def test_equilibrium_is_kept_without_delay(seed: platoonlab.Scenario, c: object) -> None:
    sc = _equilibrium(_no_delay(seed), c).replace(duration=5.0)
    r = simulate_baseline(sc, c, step=FAST)  # type: ignore[arg-type]
    assert r.status == "ok"
    assert np.abs(baseline_spacing_error(r, c)).max() < 1e-9  # type: ignore[arg-type]
    assert np.abs(r.speed - 20.0).max() < 1e-9
    assert np.abs(r.command[:, 1:]).max() < 1e-9


@pytest.mark.parametrize("c", CONTROLLERS, ids=IDS)
def test_seed_start_without_delay(seed: platoonlab.Scenario, c: object) -> None:
    r = simulate_baseline(_no_delay(seed), c, step=FAST)  # type: ignore[arg-type]
    e = baseline_spacing_error(r, c)  # type: ignore[arg-type]
    assert r.status in ("ok", "collision")
    if isinstance(c, PathCACC):
        # ω_n = 0.2 rad/s: slow, but converging by the end of the 60 s run
        assert np.abs(e[-1]).max() < 1.0
    else:
        assert np.abs(e[-1]).max() < 1e-2
    assert np.abs(r.speed[-1, 1:] - 20.0).max() < 0.1


def test_path_cacc_under_delay_matches_hand_law(seed: platoonlab.Scenario) -> None:
    """The recorded a_des equals the law applied by hand to the solver's history at t − τ(t)."""
    c = PathCACC()
    sc = seed.replace(duration=4.0)
    solver = BaselineSolver(compile_problem(sc), c, FAST)
    r = solver.run(output_times(sc.duration, sc.solver.output_step))
    n = 5
    for k in (37, 150, 333):
        t = float(r.time[k])
        tau = 0.085 * abs(math.sin(t))
        z = solver.state_at(t - tau)
        acc_z = np.array([z[2 * n + j] - _res(sc, z[n + j]) for j in range(n)])
        x, v = r.position[k], r.speed[k]
        for i in range(1, n):
            gap = x[i - 1] - x[i] - L
            want = (0.5 * acc_z[i - 1] + 0.5 * acc_z[0] - 0.3 * (v[i] - z[n + i - 1])
                    - 0.1 * (v[i] - z[n]) - 0.04 * (R - gap))
            assert r.command[k, i] == pytest.approx(want, abs=1e-9)


def _res(sc: platoonlab.Scenario, v: float) -> float:
    p = sc.vehicle
    ka = 0.5 * p.air_density * p.frontal_area * p.drag_coefficient
    return p.mechanical_drag / p.mass + ka / p.mass * v * abs(v)


@pytest.mark.parametrize("c", CONTROLLERS, ids=IDS)
def test_seed_under_varying_delay(seed: platoonlab.Scenario, c: object) -> None:
    r = simulate_baseline(seed, c, step=FAST)  # type: ignore[arg-type]
    assert r.status in ("ok", "collision", "diverged")
    assert r.time[-1] == pytest.approx(60.0) or r.status == "diverged"
    again = simulate_baseline(seed.replace(duration=3.0), c, step=FAST)  # type: ignore[arg-type]
    first = simulate_baseline(seed.replace(duration=3.0), c, step=FAST)  # type: ignore[arg-type]
    assert np.array_equal(again.position, first.position)  # deterministic
