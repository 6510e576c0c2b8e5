"""Certificates of the classic controllers against outside truth.

* Ploeg et al.'s string-stability transfer function (IEEE TCST 22(2), 2014, "Lp string
  stability of cascaded systems: application to vehicle platooning", and ITSC 2011):
  Γ(s) = (K G + D)/(H (1 + K G)), K = k_p + k_d s, G = 1/(s²(τ s + 1)), H = h s + 1,
  D = e^{−θ s}, with their gains k_p = 0.2, k_d = 0.7 and vehicle time constant τ = 0.1 s.
  The platoon's generic linearisation must give |E_i/E_{i−1}| = |Γ| for i ≥ 3, and the
  smallest string-stable headway by bisection on the closed-form Γ.
* ACC (Rajamani eq. 6.18) with an actuator lag T: Xiao, Darbha, Gao (IEEE ITSC 2008,
  "Stability of string of adaptive cruise control vehicles with parasitic delays and lags")
  show h > 2(Δ + T) suffices; here Δ = 0, and for this law the bound is exact: with
  Γ = (s + λ)/(hT s³ + h s² + (1 + λh) s + λ), |Γ(jω)|² ≤ 1 for all ω iff h ≥ 2T, for every
  λ > 0 (docs/controllers.md, "Certificates").
* The exact margin of Plexe's consensus over a bidirectional graph (finite: received positions
  are extrapolated by their age) against the Chebyshev spectral method (a second, independent
  root computation) and against the nonlinear simulation at 0.95× and 1.05× the margin.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import platoonlab
from platoonlab.stability import (
    certify_classic,
    classic_loop,
    classic_margin,
    factorised_delay_margin,
    min_string_stable_headway,
    platoon_matrices,
    rhp_count,
    rightmost_roots,
    string_peak,
)

BASE = platoonlab.load_scenario("paper-varying")
PLOEG_TAU, PLOEG_KP, PLOEG_KD = 0.1, 0.2, 0.7


def _classic(kind: str, **changes: object) -> platoonlab.Scenario:
    return BASE.replace(**{"controller.kind": kind, **{f"controller.{k}": v
                                                      for k, v in changes.items()}})


def _ploeg_gamma(omega: np.ndarray, h: float, theta: float) -> np.ndarray:
    s = 1j * omega
    kg = (PLOEG_KP + PLOEG_KD * s) / (s**2 * (PLOEG_TAU * s + 1.0))
    return np.asarray(np.abs((kg + np.exp(-theta * s)) / ((h * s + 1.0) * (1.0 + kg))))


def _ratios(loop: platoonlab.stability.ClassicLoop, omega: np.ndarray, tau: float
            ) -> np.ndarray:
    E = np.abs(loop.spacing_response(omega, tau))
    return np.asarray(E[1:] / E[:-1])


@pytest.mark.parametrize("theta", [0.085, 0.15, 0.3])
def test_ploeg_error_ratio_is_the_published_gamma(theta: float) -> None:
    loop = classic_loop(_classic("ploeg", lag=PLOEG_TAU))
    omega = np.geomspace(1e-2, 30.0, 200)
    ratios = _ratios(loop, omega, theta)
    for row in ratios[1:]:  # followers 3 and 4: a follower ahead with the same dynamics
        np.testing.assert_allclose(row, _ploeg_gamma(omega, 0.5, theta), rtol=1e-7)


def _gamma_headway(theta: float, low: float = 1e-3) -> float:
    """Smallest h with sup |Γ| <= 1 + 1e-6 (dense grid, bisection): the published formula."""
    omega = np.geomspace(low, 1e2, 200_000)
    lo, hi = low, 5.0
    while hi - lo > 1e-7:
        mid = 0.5 * (lo + hi)
        if _ploeg_gamma(omega, mid, theta).max() <= 1.0 + 1e-6:
            hi = mid
        else:
            lo = mid
    return hi


@pytest.mark.parametrize(("theta", "rounded"), [(0.085, 0.50), (0.15, 0.67)])
def test_ploeg_min_headway_matches_the_published_transfer_function(theta: float,
                                                                   rounded: float) -> None:
    sc = _classic("ploeg", lag=PLOEG_TAU)
    bound = min_string_stable_headway(sc, theta)
    assert bound.headway is not None
    assert bound.headway == pytest.approx(_gamma_headway(theta), abs=2e-4)
    # docs/baselines.md's earlier computation (h_min ≈ 0.50 s and ≈ 0.67 s)
    assert round(bound.headway, 2) == rounded


def test_ploeg_default_headway_is_marginally_string_unstable_at_the_seed_delay() -> None:
    """h = 0.5 s < h_min(0.085 s): sup |Γ| slightly above 1 (docs/baselines.md: 1.0004)."""
    peak = string_peak(classic_loop(_classic("ploeg", lag=PLOEG_TAU)), 0.085)
    omega = np.geomspace(1e-3, 1e2, 200_000)
    assert peak.stable is False
    assert peak.peak == pytest.approx(_ploeg_gamma(omega, 0.5, 0.085).max(), rel=1e-6)


def test_ploeg_is_string_stable_at_zero_delay_with_peak_one() -> None:
    """Issue 23: at τ = 0, Γ = 1/(hs + 1), peak 1 (approached as ω → 0), string stable for
    every h > 0; the spacing errors behind follower 1 vanish identically, so the ratio is the
    limit as the delay grows from 0 (the ratio of dE/dτ). Before, the response in absolute
    coordinates gave a peak of 227.56 at 0.0013 rad/s."""
    from platoonlab.stability._classic import _ratios, _vanishing

    for h in (0.5, 10.0):
        loop = classic_loop(_classic("ploeg", lag=PLOEG_TAU, time_headway=h))
        peak = string_peak(loop, 0.0)
        assert peak.stable is True and peak.peak == pytest.approx(1.0, abs=1e-6)
        omega = np.geomspace(1e-4, 1e2, 40)
        limit = _vanishing(loop, 0.0)
        ratios = _ratios(loop, omega, 0.0, limit)
        for row in ratios[1:]:
            np.testing.assert_allclose(row, np.abs(1.0 / (1.0 + 1j * omega * h)), rtol=1e-10)


def test_ploeg_ratios_are_exact_down_to_low_frequency() -> None:
    """The error-coordinate response keeps its digits where the spacing errors vanish like ω
    (1e-5 rad/s) and at high frequency, for delays from 1e-6 s to 0.3 s."""
    loop = classic_loop(_classic("ploeg", lag=PLOEG_TAU))
    omega = np.geomspace(1e-5, 1e2, 60)
    for theta in (1e-6, 1e-4, 0.085, 0.3):
        for row in _ratios(loop, omega, theta)[1:]:
            np.testing.assert_allclose(row, _ploeg_gamma(omega, 0.5, theta),
                                       rtol=1e-8 if theta >= 1e-4 else 1e-6)


@pytest.mark.parametrize("theta", [0.0, 1e-4, 0.02])
def test_ploeg_min_headway_at_small_delays(theta: float) -> None:
    """Issue 23: h_min(1e-4 s) was 7.27 s; the closed form gives 0.016901 s (and h_min → 0
    as τ → 0: at τ = 0 every h in the search range is string stable)."""
    bound = min_string_stable_headway(_classic("ploeg", lag=PLOEG_TAU), theta)
    if theta == 0.0:
        assert bound.headway is None and "lower end" in bound.note
        return
    assert bound.headway is not None and bound.headway <= 0.25
    assert bound.headway == pytest.approx(_gamma_headway(theta, low=1e-4), rel=1e-5)


@pytest.mark.parametrize(("lag", "lam"), [(0.1, 0.1), (0.1, 0.5), (0.3, 0.1)])
def test_acc_min_headway_is_twice_the_lag(lag: float, lam: float) -> None:
    sc = _classic("acc", lag=lag, spacing_gain=lam)
    bound = min_string_stable_headway(sc, 0.085)
    assert bound.headway is not None
    assert bound.headway == pytest.approx(2.0 * lag, abs=1e-4)
    # and the generic loop's ratio is Rajamani's closed form
    h = 1.5
    loop = classic_loop(sc)
    omega = np.geomspace(1e-2, 30.0, 100)
    s = 1j * omega
    gamma = np.abs((s + lam) / (h * lag * s**3 + h * s**2 + (1 + lam * h) * s + lam))
    for row in _ratios(loop, omega, 0.085):
        np.testing.assert_allclose(row, gamma, rtol=1e-7)


@pytest.mark.parametrize(("kind", "topology"), [
    ("acc", "complete"), ("path-cacc", "complete"), ("ploeg", "complete"),
    ("flatbed", "complete"), ("plexe-consensus", "predecessor-leader")])
def test_feed_forward_delay_has_an_infinite_margin_reported_as_null(kind: str,
                                                                    topology: str) -> None:
    sc = _classic(kind).replace(**{"topology.kind": topology})
    cert = certify_classic(sc)
    out = cert.to_dict()
    json.dumps(out, allow_nan=False)
    assert out["exact_margin"] is None and out["delay_free_stable"] is True
    assert "feed-forward" in out["margin_note"] or "nothing is received" in out["margin_note"]
    assert out["critical_frequency"] is None


@pytest.mark.parametrize("kind", ["path-cacc", "ploeg", "flatbed"])
def test_feed_forward_characteristic_function_does_not_depend_on_the_delay(kind: str) -> None:
    """Second method, without the structural argument: det(sI − A0 − A1 e^{−sτ}) evaluated
    at random complex s is the same for τ = 0, 1 and 5 s (to rounding)."""
    loop = classic_loop(_classic(kind, predict=True) if kind == "flatbed" else _classic(kind))
    rng = np.random.default_rng(7)
    eye = np.eye(loop.A0.shape[0])
    for s in rng.normal(size=5) + 1j * rng.normal(size=5):
        values = []
        for tau in (0.0, 1.0, 5.0):
            A1, _B1 = loop.delayed(tau)
            values.append(np.linalg.det(s * eye - loop.A0 - A1 * np.exp(-s * tau)))
        np.testing.assert_allclose(values[1:], values[0], rtol=1e-10)


def test_argument_principle_count_against_the_closed_form_margin() -> None:
    """rhp_count (the classic margin's root counter) on the seed's consensus loop, whose
    exact margin is known from the factorised formula: 0 roots just below, 6 just above (the
    critical eigenvalue 5 of the complete graph's H has multiplicity 3: three pairs cross)."""
    H = BASE.build_topology().H
    tau = factorised_delay_margin(H, 1.0, 1.0, 1.5).tau
    A0, A1 = platoon_matrices(H, 1.0, 1.0, 1.5)
    assert rhp_count(A0, A1, 0.99 * tau) == 0
    assert rhp_count(A0, A1, 1.01 * tau) == 6


@pytest.fixture(scope="module")
def bidirectional() -> platoonlab.Scenario:
    return _classic("plexe-consensus").replace(**{"topology.kind": "bidirectional"})


def test_plexe_consensus_bidirectional_margin_by_a_second_method(
        bidirectional: platoonlab.Scenario) -> None:
    loop = classic_loop(bidirectional)
    margin = classic_margin(loop)
    assert math.isfinite(margin.tau) and margin.verified
    for factor, stable in ((0.97, True), (1.03, False)):
        A1, _B1 = loop.delayed(factor * margin.tau)
        roots = rightmost_roots(loop.A0, A1, factor * margin.tau, k=3)
        assert roots.stable is stable
    # without the age extrapolation the delayed gains are constant: no crossing at all
    plain = classic_loop(bidirectional.replace(**{"controller.predict": False}))
    assert math.isinf(classic_margin(plain).tau)


@pytest.mark.slow
def test_plexe_consensus_margin_against_simulation(bidirectional: platoonlab.Scenario) -> None:
    margin = classic_margin(classic_loop(bidirectional)).tau
    runs = {}
    for factor in (0.95, 1.05):
        sc = bidirectional.replace(**{"delay.kind": "constant", "delay.value": factor * margin},
                                   duration=400.0)
        runs[factor] = platoonlab.simulate(sc, output_step=0.1)
    assert runs[0.95].status != "diverged" and runs[0.95].metrics.growth_rate < 0
    assert runs[1.05].status == "diverged" or runs[1.05].metrics.growth_rate > 0


def test_certify_cli_json_for_a_classic_kind(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    from platoonlab.cli._main import main

    path = tmp_path / "ploeg.toml"
    path.write_text(_classic("ploeg").to_toml())
    assert main(["certify", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["kind"] == "ploeg" and out["exact_margin"] is None
    assert out["min_string_stable_headway"] == pytest.approx(0.5038, abs=1e-3)


def _two_lag_acc_gamma(omega: np.ndarray, h: float, lam: float, lags: tuple[float, float]
                       ) -> np.ndarray:
    """Rajamani's ACC through two first-order lags in series (the actuator's, the engine's)."""
    s = 1j * omega
    lagged = (lags[0] * s + 1.0) * (lags[1] * s + 1.0)
    return np.asarray(np.abs((s + lam) / (h * s**2 * lagged + (1.0 + lam * h) * s + lam)))


def test_acc_with_an_actuator_lag_is_not_decided_by_rounding() -> None:
    """ACC, [actuator] lag 0.3 s and the engine's own time constant: the ratio tends to 1 as
    ω → 0 from below for every headway above the bound. Its sampled value near 3e-4 rad/s
    used to carry noise of ±2e-6 (the disturbance path, solved directly), which made
    h = 1.5 and 1.7 s "string unstable" between stable 1.2 and 1.78 s."""
    from platoonlab.model._vehicle import engine_time_constant
    from platoonlab.vehicles._model import stack

    lam = 0.4
    sc = _classic("acc", spacing_gain=lam).replace(**{"actuator.lag": 0.3})
    vehicles = stack((sc.vehicle, *sc.followers.vehicles))
    engine = float(np.asarray(engine_time_constant(vehicles, np.arange(1, 2),
                                                   np.full(1, sc.leader.speed)))[0])
    lags = (0.3, engine)
    omega = np.geomspace(1e-4, 1e3, 200_001)
    for h in (1.0, 1.2, 1.5, 1.7, 1.78, 2.0, 3.0):
        peak = string_peak(classic_loop(sc.replace(**{"controller.time_headway": h})), 0.0)
        assert peak.stable and peak.peak <= 1.0
    for h in (0.5, 0.8):  # below the bound: the closed form's peak (drag linearised: 1 %)
        peak = string_peak(classic_loop(sc.replace(**{"controller.time_headway": h})), 0.0)
        assert peak.peak == pytest.approx(_two_lag_acc_gamma(omega, h, lam, lags).max(),
                                          rel=1e-2)
    lo, hi = 0.5, 2.0  # the closed form's smallest string-stable headway, by bisection
    while hi - lo > 1e-6:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _two_lag_acc_gamma(omega, mid, lam, lags).max() <= 1.0 else (mid, hi)
    bound = min_string_stable_headway(sc, 0.0)
    assert bound.headway is not None
    assert bound.headway == pytest.approx(hi, rel=2e-2)
    assert bound.headway <= 1.2  # the law's own headway is string stable, as certified
