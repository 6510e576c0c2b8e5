"""Safety, comfort and energy metrics against hand-computed values.

The expected numbers are worked out by hand in the comments (or from the published formulas),
not by calling the code under test.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import platoonlab
from platoonlab.controllers import SpacingPolicy
from platoonlab.scenarios import ActuatorSpec
from platoonlab.simulation import (
    CIRCLES_MIDSIZE_SEDAN,
    SolverStats,
    central_jerk,
    energy_report,
    saturation_time,
    string_amplification,
    time_to_collision,
)
from platoonlab.simulation._metrics import _collisions, finalize
from platoonlab.simulation._problem import compile_problem
from platoonlab.simulation._safety import min_time_to_collision
from platoonlab.simulation._spacing import Spacing
from platoonlab.sweep import result_row
from platoonlab.vehicles import VehicleParameters

STATS = SolverStats("synthetic", 0, 0, 0, 0, 0.0, 0.0)
G = 9.81


# --------------------------------------------------------------------------- TTC


def test_ttc_hand_computed() -> None:
    # 3 vehicles, 3 samples. gap[:, 0] is pair (0, 1), gap[:, 1] pair (1, 2).
    gap = np.array([[10.0, 5.0], [4.0, -1.0], [2.0, 3.0]])
    speed = np.array([[20.0, 22.0, 21.0],    # closing 2, -1   -> TTC 10/2 = 5, inf
                      [20.0, 20.0, 25.0],    # closing 0, 5, gap -1 -> inf, 0 (overlap)
                      [20.0, 24.0, 24.0]])   # closing 4, 0    -> 2/4 = 0.5, inf
    ttc = time_to_collision(gap, speed)
    expected = np.array([[5.0, math.inf], [math.inf, 0.0], [0.5, math.inf]])
    np.testing.assert_array_equal(ttc, expected)
    res = min_time_to_collision(np.array([0.0, 0.1, 0.2]), gap, speed)
    assert (res.value, res.pair, res.time) == (0.0, (1, 2), 0.1)
    # without the overlap the minimum is 0.5 s, pair (0, 1), at t = 0.2 s
    gap[1, 1] = 8.0          # closing 5 -> 8/5 = 1.6
    res = min_time_to_collision(np.array([0.0, 0.1, 0.2]), gap, speed)
    assert (res.value, res.pair, res.time) == (0.5, (0, 1), 0.2)


def test_ttc_overlap_is_zero_even_when_separating() -> None:
    ttc = time_to_collision(np.array([[-0.5]]), np.array([[20.0, 10.0]]))
    assert ttc[0, 0] == 0.0


def test_ttc_never_closing_is_infinite() -> None:
    gap = np.full((4, 2), 10.0)
    speed = np.array([[20.0, 20.0, 19.0]] * 4)
    res = min_time_to_collision(np.arange(4.0), gap, speed)
    assert res.value == math.inf and res.pair is None and res.time is None


# --------------------------------------------------------------------------- jerk


def test_central_jerk_hand_computed() -> None:
    t = np.array([0.0, 0.1, 0.3, 0.4])
    a = np.array([[0.0, 5.0], [1.0, 5.0], [1.0, 4.0], [3.0, 4.0]])
    # k = 1: (a2 - a0)/(t2 - t0) = (1 - 0)/0.3, (4 - 5)/0.3
    # k = 2: (a3 - a1)/(t3 - t1) = (3 - 1)/0.3, (4 - 5)/0.3
    expected = np.array([[1 / 0.3, -1 / 0.3], [2 / 0.3, -1 / 0.3]])
    np.testing.assert_allclose(central_jerk(t, a), expected, rtol=1e-14)
    assert central_jerk(t[:2], a[:2]).shape == (0, 2)


# --------------------------------------------------------------------------- string ratios


def test_string_amplification_hand_computed() -> None:
    t = np.array([0.0, 1.0, 2.0])
    e = np.array([[0.0, 0.0, 0.0],
                  [2.0, -1.0, 0.0],
                  [-1.0, 3.0, 0.0]])
    s = string_amplification(t, e)
    assert s.peak_error == (2.0, 3.0, 0.0)
    # ∫ e1² dt = (0 + 4)/2 + (4 + 1)/2 = 4.5 ; ∫ e2² dt = (0 + 1)/2 + (1 + 9)/2 = 5.5
    assert s.l2_error == pytest.approx((math.sqrt(4.5), math.sqrt(5.5), 0.0), rel=1e-14)
    assert s.ratio_inf == (1.5, 0.0)
    assert s.ratio_l2 == pytest.approx((math.sqrt(5.5 / 4.5), 0.0), rel=1e-14)
    assert s.max_ratio_inf == 1.5 and s.worst_follower == 2
    assert s.string_stable is False


def test_string_amplification_degenerate_cases() -> None:
    t = np.array([0.0, 1.0])
    s = string_amplification(t, np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]))
    assert math.isnan(s.ratio_inf[0]) and s.ratio_inf[1] == math.inf   # 0/0, 1/0
    assert s.max_ratio_inf == math.inf and s.worst_follower == 3
    one = string_amplification(t, np.array([[1.0], [2.0]]))
    assert one.ratio_inf == () and math.isnan(one.max_ratio_inf) and one.string_stable is None


# --------------------------------------------------------------------------- saturation


def test_saturation_time_hand_computed() -> None:
    t = np.array([0.0, 1.0, 2.0, 4.0])
    flags = np.array([[False, True, False],
                      [True, True, False],
                      [True, True, False],
                      [False, True, False]])
    # vehicle 0: [0,1] ½(0+1)·1 + [1,2] 1·1 + [2,4] ½(1+0)·2 = 0.5 + 1 + 1 = 2.5
    np.testing.assert_allclose(saturation_time(t, flags), [2.5, 4.0, 0.0], rtol=1e-15)


# --------------------------------------------------------------------------- energy, fuel


def _cruise(v: float, grade: float, wind: float, duration: float = 10.0):  # type: ignore[no-untyped-def]
    p = VehicleParameters(grade=grade, wind_speed=wind)
    t = np.linspace(0.0, duration, 101)
    rel = v + wind
    xi = G * math.sin(grade) + p.mechanical_drag / p.mass + p.aero_coefficient / p.mass * rel * abs(rel)
    col = np.ones((t.size, 1))
    return p, t, v * t[:, None], v * col, 0.0 * col, xi * col


def test_cruise_energy_and_fuel_by_hand() -> None:
    v, theta, T = 20.0, 0.02, 10.0
    p, t, x, spd, acc, xi = _cruise(v, theta, 0.0, T)
    e = energy_report(t, x, spd, acc, xi, [p])
    k_a = 0.5 * 1.293 * 2.5 * 0.45          # ρ A C_d / 2 of the default vehicle, kg/m
    m, d_m = 1775.0, 5.0
    tractive = (m * G * math.sin(theta) + d_m + k_a * v ** 2) * v * T
    assert e.tractive_energy[0] == pytest.approx(tractive, rel=1e-12)
    assert e.braking_energy[0] == 0.0
    assert e.aero_energy[0] == pytest.approx(k_a * v ** 2 * v * T, rel=1e-12)
    assert e.distance[0] == pytest.approx(v * T, rel=1e-12)
    # CIRCLES midBase v1.0 at a = 0 (feasible, no fuel cut since a_brake < 0, a+ = 0):
    # f = c0 + c1 v + c3 v³ + z0 θ + z1 θ v + z2 θ v²  (c2 = 0), in g/s
    f = (0.19829 + 0.021122 * v + 2.7801e-05 * v ** 3
         + 2.5227 * theta + 0.76464 * theta * v + 0.0060213 * theta * v ** 2)
    assert f == pytest.approx(1.2476184, abs=1e-7)          # worked out by hand
    assert e.fuel_mass[0] == pytest.approx(f * T * 1e-3, rel=1e-12)       # kg
    litres = f * T / 747.5                                   # g / (g/L) at 747.5 kg/m³
    assert e.fuel_volume[0] == pytest.approx(litres, rel=1e-12)
    assert e.fuel_per_100km[0] == pytest.approx(litres / (v * T) * 1e5, rel=1e-12)
    assert e.fuel_energy[0] == pytest.approx(f * T * 42.36e3, rel=1e-12)   # J
    assert e.platoon_fuel == pytest.approx(litres, rel=1e-12)
    assert e.fuel_infeasible_time == (0.0,)
    json.dumps(e.to_dict(), allow_nan=False)


def test_cruise_with_headwind_and_braking_downhill() -> None:
    v, w, T = 25.0, 5.0, 8.0
    p, t, x, spd, acc, xi = _cruise(v, 0.0, w, T)
    e = energy_report(t, x, spd, acc, xi, [p])
    k_a = p.aero_coefficient
    assert e.tractive_energy[0] == pytest.approx((5.0 + k_a * (v + w) ** 2) * v * T, rel=1e-12)
    assert e.aero_energy[0] == pytest.approx(k_a * (v + w) ** 2 * v * T, rel=1e-12)
    # steep downhill at 10 m/s: m ξ = m g sinθ + d_m + k_a v² < 0 -> all braking
    p, t, x, spd, acc, xi = _cruise(10.0, -0.1, 0.0, T)
    e = energy_report(t, x, spd, acc, xi, [p])
    force = 1775.0 * G * math.sin(-0.1) + 5.0 + p.aero_coefficient * 100.0
    assert e.tractive_energy[0] == 0.0
    assert e.braking_energy[0] == pytest.approx(-force * 10.0 * T, rel=1e-12)


def test_fuel_model_branches() -> None:
    m = CIRCLES_MIDSIZE_SEDAN
    rate, bad = m.rate(np.array([0.0, 3.0, 20.0, 20.0]), np.array([0.0, -2.0, -1.0, 10.0]),
                       np.zeros(4))
    assert rate[0] == 0.1271                  # idle: v < 0.1 m/s, |a| < 0.01 m/s²
    assert rate[1] == 0.1271                  # v ≤ v_c = 5.07 m/s: floored at β0
    assert rate[2] == 0.0                     # fuel cut: a ≤ a0 + a1 v + a3 v² = -0.2568
    assert bool(bad[3]) and not bad[:3].any()  # a = 10 > a_max(20) = 48.9891/20 − 0.0559
    a_max = min(3.9218, 48.9891 / 20 - 0.00013964 * 400)
    v = 20.0                                  # projected onto a_max: the formula at a_max
    aplus = a_max
    f = (0.19829 + 0.021122 * v + 2.7801e-05 * v ** 3 + 0.23956 * a_max
         + 0.0080592 * a_max * v + 0.0027737 * a_max * v ** 2 + 0.050556 * aplus ** 2 * v)
    assert rate[3] == pytest.approx(f, rel=1e-12)


# --------------------------------------------------------------------------- finalize


@pytest.fixture(scope="module")
def problem(paper_varying: platoonlab.Scenario):  # type: ignore[no-untyped-def]
    return compile_problem(paper_varying)


def _state(n: int, k: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Three samples of a platoon 25 m apart at 20 m/s, follower speeds perturbed."""
    t = np.array([0.0, 0.5, 1.0])[:k]
    x = np.array([[100.0 - 25.0 * j + 20.0 * tt for j in range(n)] for tt in t])
    v = np.array([[20.0 + 0.5 * j * (i + 1) for j in range(n)] for i in range(k)])
    xi = np.zeros((k, n))
    return t, np.hstack([x, v, xi])


def test_finalize_constant_headway_spacing(problem, paper_varying) -> None:  # type: ignore[no-untyped-def]
    n = problem.n_vehicles
    t, Y = _state(n)
    U = np.zeros((t.size, n))
    base = finalize(problem, t, Y, U, U, 0, 1.0, STATS)
    x, v = Y[:, :n], Y[:, n:2 * n]
    # h = 0: gap − R and x_i + s_i − x_L, as before (bit for bit)
    gap = x[:, :-1] - x[:, 1:] - 4.5
    np.testing.assert_array_equal(base.gap, gap)
    np.testing.assert_array_equal(base.spacing_error, gap - 20.0)
    np.testing.assert_array_equal(base.position_error,
                                  x[:, 1:] + problem.offsets[None, 1:] - x[:, :1])
    # h = 1.2 s: follower 2 at the last sample: gap 25 − 4.5 = 20.5 m, v_2 = 20 + 0.5·2·3 = 23
    # spacing error = 20.5 − 20 − 1.2·23 = −27.1 m;
    # position error = x_2 + s_2 + 1.2·2·23 − x_L = (50 + 20) + 49 + 55.2 − 120 = 54.2 m
    cth = compile_problem(paper_varying.replace(spacing_headway=1.2))
    r = finalize(cth, t, Y, U, U, 0, 1.0, STATS)
    assert r.spacing_error[-1, 1] == pytest.approx(-27.1, abs=1e-12)
    assert r.position_error[-1, 1] == pytest.approx(54.2, abs=1e-12)
    np.testing.assert_allclose(r.spacing_error, gap - 20.0 - 1.2 * v[:, 1:], rtol=1e-15)


def test_finalize_metrics_and_extra_state_columns(problem) -> None:  # type: ignore[no-untyped-def]
    n = problem.n_vehicles
    t, Y = _state(n)
    lag = np.full((t.size, n), 123.0)               # an actuator-lag block after ξ
    U = np.zeros((t.size, n))
    U[1, 2] = -7.0
    r = finalize(problem, t, np.hstack([Y, lag]), U, U, 0, 1.0, STATS)
    np.testing.assert_array_equal(r.engine_force, Y[:, 2 * n:3 * n])
    m = r.metrics
    # every follower j is faster than vehicle j − 1 by 0.5·(k+1) m/s at sample k; gap 20.5 m:
    # smallest TTC at the last sample, 20.5 / 1.5 s, first pair (0, 1)
    assert m.min_ttc == pytest.approx(20.5 / 1.5, rel=1e-14)
    assert m.min_ttc_pair == (0, 1) and m.min_ttc_time == 1.0
    assert m.max_abs_command == 7.0
    # ξ = 0: a = −resistance(v) for every follower, largest |a| at the highest speed
    assert m.max_deceleration == pytest.approx(m.max_abs_acceleration, rel=1e-15)
    assert m.saturation_time == (0.0,) * n and m.max_saturation_time == 0.0
    assert r.saturated is None and r.energy is not None
    d = m.to_dict()
    json.dumps(d, allow_nan=False)
    json.dumps(r.summary(), allow_nan=False)
    row = result_row(r)
    for key in ("min_ttc", "max_abs_jerk", "max_string_amplification", "max_saturation_time",
                "platoon_fuel", "platoon_fuel_per_100km"):
        assert key in row


def test_finalize_saturation_flags(problem, paper_varying) -> None:  # type: ignore[no-untyped-def]
    n = problem.n_vehicles
    t, Y = _state(n)
    U = np.zeros((t.size, n))
    sat = np.zeros((t.size, n), dtype=bool)
    sat[1:, 3] = True                  # vehicle 3 from t = 0.5 s: ½·0.5 + 0.5 = 0.75 s
    r = finalize(problem, t, Y, U, U, 0, 1.0, STATS, saturated=sat)
    assert r.metrics.saturation_time == (0.0, 0.0, 0.0, 0.75, 0.0)
    assert r.metrics.max_saturation_time == 0.75
    np.testing.assert_array_equal(r.saturated, sat)
    with pytest.raises(ValueError, match="saturated"):
        finalize(problem, t, Y, U, U, 0, 1.0, STATS, saturated=sat[:, :2])
    # limits but no flags reported: unknown, not zero
    limited = compile_problem(paper_varying.replace(actuator=ActuatorSpec(max_acceleration=2.0)))
    r = finalize(limited, t, Y, U, U, 0, 1.0, STATS)
    assert r.metrics.saturation_time is None and r.metrics.max_saturation_time is None
    assert math.isnan(result_row(r)["max_saturation_time"])
    json.dumps(r.summary(), allow_nan=False)


def test_collision_events_hand_computed() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    gap = np.array([[-1.0, 2.0],      # pair (0, 1) overlaps from the first sample
                    [-3.0, 1.0],
                    [1.0, -1.0],      # pair (1, 2): 1 → −1 between t = 1 and 2: t = 1.5
                    [2.0, -4.0],
                    [-2.0, 3.0],      # pair (0, 1) again: 2 → −2 between t = 3 and 4: t = 3.5
                    [-1.0, -0.5]])    # pair (1, 2) again: 3 → −0.5, t = 4 + 3/3.5, to the end
    spacing = Spacing(np.zeros(3), np.zeros(3), SpacingPolicy(standstill=5.0))

    def positions(gaps: np.ndarray) -> np.ndarray:  # zero lengths: x_i = x_{i-1} - gap
        return -np.hstack([np.zeros((gaps.shape[0], 1)), np.cumsum(gaps, axis=1)])

    assert np.array_equal(spacing.gap(positions(gap)), gap)  # the gaps exactly
    events = [(e.front, e.rear, e.time, e.min_gap)
              for e in _collisions(t, spacing, positions(gap))]
    assert events == [(0, 1, 0.0, -3.0), (1, 2, 1.5, -4.0), (0, 1, 3.5, -2.0),
                      (1, 2, pytest.approx(4.0 + 3.0 / 3.5, rel=1e-15), -0.5)]
    assert _collisions(t, spacing, positions(np.abs(gap))) == ()


def test_collisions_and_envelope_by_blocks_equal_all_at_once(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The status checks form gaps and errors a block of followers at a time: with blocks of
    3 followers of 10, the same collisions (pairs in every block) and the same envelope, bit
    for bit, as with one block (random positions and speeds, seeded)."""
    from platoonlab.simulation import _metrics

    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 10.0, 101)
    pos = np.asfortranarray(np.cumsum(rng.normal(0.0, 1.0, (101, 11)), axis=0)
                            - np.arange(11) * 2.0)
    spd = np.asfortranarray(rng.normal(20.0, 1.0, (101, 11)))
    spacing = Spacing(np.full(11, 1.5), -np.arange(11) * 8.0,
                      SpacingPolicy(standstill=2.0, own_headway=0.5, leader_headway=0.2))
    whole = (_collisions(t, spacing, pos), _metrics._envelope(spacing, pos, spd))
    monkeypatch.setattr(_metrics, "FOLLOWER_BLOCK", 3)
    blocked = (_collisions(t, spacing, pos), _metrics._envelope(spacing, pos, spd))
    assert whole[0] == blocked[0] and len({e.front for e in whole[0]}) > 3
    assert np.array_equal(whole[1], blocked[1])
    error = spacing.position_error(pos, spd)
    expected = np.abs(error).max(axis=1) + np.abs(spd[:, 1:] - spd[:, :1]).max(axis=1)
    assert np.array_equal(whole[1], expected)


def test_to_dict_turns_infinite_ttc_into_none(problem) -> None:  # type: ignore[no-untyped-def]
    n = problem.n_vehicles
    t, Y = _state(n)
    Y[:, n:2 * n] = 20.0                # nobody closes in
    U = np.zeros((t.size, n))
    m = finalize(problem, t, Y, U, U, 0, 1.0, STATS).metrics
    assert m.min_ttc == math.inf
    d = m.to_dict()
    assert d["min_ttc"] is None and d["min_ttc_pair"] is None
    # every gap is 20.5 m: all spacing errors 0.5 m, every ratio exactly 1
    assert d["string_amplification"]["ratio_inf"] == [1.0, 1.0, 1.0]
    assert d["string_amplification"]["string_stable"] is True
    json.dumps(d, allow_nan=False)


# --------------------------------------------------------------------------- real runs


def test_energy_balance_on_a_real_run(paper_varying: platoonlab.Scenario) -> None:
    # the readable RK4 integrator (independent of the compiled kernel), 2 s of §5.2
    r = platoonlab.simulate(paper_varying.replace(duration=2.0), method="reference")
    e = r.energy
    assert e is not None
    # work–energy: ∫ m ξ v dt = ΔKE + ∫ (d_m + k_a v²) v dt (flat road, no wind)
    m = 1775.0
    k_a = 0.5 * 1.293 * 2.5 * 0.45
    v = r.speed
    dke = 0.5 * m * (v[-1] ** 2 - v[0] ** 2)
    losses = np.trapezoid((5.0 + k_a * v ** 2) * v, r.time, axis=0)
    net = np.array(e.tractive_energy) - np.array(e.braking_energy)
    np.testing.assert_allclose(net, dke + losses, rtol=2e-3, atol=1.0)
    assert np.all(np.array(e.fuel_volume) > 0)
    ds = r.to_xarray()
    np.testing.assert_allclose(ds.tractive_energy.values, e.tractive_energy)
    assert ds.fuel_volume.attrs["units"] == "L"


def test_paper_varying_keeps_working(paper_varying: platoonlab.Scenario) -> None:
    r = platoonlab.simulate(paper_varying)
    assert r.status == "ok"
    m, e = r.metrics, r.energy
    assert e is not None and math.isfinite(e.platoon_fuel) and e.platoon_fuel > 0
    assert m.min_ttc > 0 and math.isfinite(m.max_string_amplification)
    json.dumps(r.summary(), allow_nan=False)


def test_compiled_energy_integrals_equal_the_numpy_definitions() -> None:
    """``energy_report`` integrates in one compiled pass; its integrals are those of the
    NumPy definitions (``CirclesFuelModel.rate``, ``np.trapezoid``), bit for bit, on random
    samples that visit every branch of the fuel model (idle, floor, fuel cut, projection)."""
    from platoonlab.simulation._energy import _coefficients, _integrals

    rng = np.random.default_rng(12)
    n_t, n = 400, 4
    t = np.cumsum(rng.uniform(0.01, 0.1, n_t))
    v = rng.uniform(-1.0, 35.0, (n_t, n))
    v[:20] = 0.05                                            # idle
    a = rng.uniform(-4.0, 6.0, (n_t, n))
    a[:20] = 0.0
    xi = rng.normal(0.0, 2.0, (n_t, n))
    mass = rng.uniform(1000.0, 3000.0, n)
    ka = rng.uniform(0.3, 1.0, n)
    wind = rng.uniform(-3.0, 3.0, n)
    grade = rng.uniform(-0.05, 0.05, n)
    m = CIRCLES_MIDSIZE_SEDAN
    power = mass[None, :] * xi * v
    rate, bad = m.rate(v, a, np.broadcast_to(grade[None, :], v.shape))
    want = [np.trapezoid(np.maximum(power, 0.0), t, axis=0),
            np.trapezoid(np.maximum(-power, 0.0), t, axis=0),
            np.trapezoid(ka[None, :] * (v + wind[None, :]) ** 2 * np.abs(v), t, axis=0),
            np.trapezoid(rate, t, axis=0), np.trapezoid(bad.astype(float), t, axis=0)]
    assert bad.any() and (rate == 0.0).any() and (rate == m.f_idle).any()
    got = _integrals(t, v, a, xi, mass, ka, wind, grade, _coefficients(m))
    for row, expected in enumerate(want):
        assert np.array_equal(got[row], expected), (row, got[row] - expected)
