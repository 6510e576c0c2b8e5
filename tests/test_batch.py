"""The batched simulator (``simulate_batch``): the exactly linearised closed loop integrated in
(x, v, a), against single nonlinear runs of ``simulate`` (a second, independent integration
of the same equations), lane independence, the class it accepts, and the fallback."""

from __future__ import annotations

import numpy as np
import pytest

import platoonlab
from platoonlab.scenarios import SensorSpec, load_scenario
from platoonlab.simulation import (
    LINEAR_METHOD,
    NONLINEAR_METHOD,
    compile_problem,
    linear_reason,
    simulate_batch,
)

TIGHT = {"solver.rtol": 1e-13, "solver.atol": 1e-13}
NONLINEAR = "dopri5-nonlinear"
"""The nonlinear model's kernel: the independent integration the batch is checked against."""
SIGNALS = ("position", "speed", "acceleration", "command", "throttle")


def _units(sc: platoonlab.Scenario) -> dict[str, float]:
    """What 1 m, 1 m/s or 1 m/s² of state error becomes in each signal: the states as they are;
    the command u (eq. 13) through the loop gain max_i Σ_j |w_ij| (k_x + k_v + k_a); the
    throttle α = m μ u + … (eq. 10) through a further max m μ (N per m/s³)."""
    m = compile_problem(sc).model
    links, law = m.links, m.law
    rows = [np.abs(links.weights[:, links.indptr[i]:links.indptr[i + 1]]).sum(axis=1).max()
            for i in range(m.n - 1)]
    gain = float(np.max(rows) * np.max(law.position_gain + law.speed_gain
                                       + law.acceleration_gain))
    return {"position": 1.0, "speed": 1.0, "acceleration": 1.0, "command": gain,
            "throttle": gain * float(np.max(m.vehicles.mass[:, None] * m.vehicles.mu_values))}


def _max_diff(a: platoonlab.SimulationResult, b: platoonlab.SimulationResult, name: str) -> float:
    x, y = getattr(a, name), getattr(b, name)
    assert x.shape == y.shape, name
    return float(np.max(np.abs(x - y)))


@pytest.mark.parametrize(("name", "changes"), [
    ("paper-constant", {"delay.value": 0.05, "duration": 30.0}),   # states = all, complete
    ("paper-constant", {"delay.value": 0.004, "duration": 30.0}),  # τ ≪ step: overlap
    ("paper-varying", {"duration": 30.0}),     # τ(t) = 0.085|sin t|, vanishing
    ("switching", {}),                         # topology schedule
    ("link-failures", {"duration": 30.0}),     # random link outages
    ("time-headway", {"duration": 30.0}),      # received mode, headway, leader speed profile
    ("leader-sine", {"duration": 30.0}),       # leader tracking a sine speed profile
])
def test_batch_equals_single_nonlinear_runs_to_1e9(name: str, changes: dict[str, float]) -> None:
    """Both kernels at rtol = atol = 1e-13: the linear batch kernel in (x, v, a) and the
    nonlinear model's kernel in (x, v, ξ) agree to 1e-9 on every signal over the whole run."""
    sc = load_scenario(name).replace(**changes, **TIGHT)
    assert linear_reason(compile_problem(sc)) is None
    [batched] = simulate_batch([sc], output_step=0.05)
    single = platoonlab.simulate(sc, output_step=0.05, method=NONLINEAR)
    assert batched.stats.method == LINEAR_METHOD and single.stats.method == NONLINEAR_METHOD
    assert batched.status == single.status
    units = _units(sc)
    for signal in SIGNALS:
        assert _max_diff(batched, single, signal) <= 1e-9 * units[signal], signal


def test_default_tolerance_agreement_is_of_the_tolerance_order() -> None:
    """At the scenario's own tolerance (1e-9) the two integrators differ by their errors."""
    sc = load_scenario("paper-constant").replace(**{"delay.value": 0.03})
    [batched] = simulate_batch([sc], output_step=0.1)
    single = platoonlab.simulate(sc, output_step=0.1, method=NONLINEAR)
    diff = _max_diff(batched, single, "position")
    assert 0.0 < diff < 1e-5
    assert batched.metrics.min_gap == pytest.approx(single.metrics.min_gap, abs=1e-6)


@pytest.mark.parametrize("name", ["paper-constant", "paper-varying", "saturation"])
def test_simulate_is_the_batch_of_one(name: str) -> None:
    """``simulate`` (method dopri5) runs the linear kernel when the linearisation is exact and
    the nonlinear one otherwise; either way ``simulate_batch`` gives the same result bitwise."""
    sc = load_scenario(name).replace(duration=10.0)
    single = platoonlab.simulate(sc, output_step=0.1)
    [batched] = simulate_batch([sc], output_step=0.1)
    linear = linear_reason(compile_problem(sc)) is None
    assert single.stats.method == (LINEAR_METHOD if linear else NONLINEAR_METHOD)
    assert batched.stats == single.stats
    for signal in SIGNALS:
        assert np.array_equal(getattr(batched, signal), getattr(single, signal), equal_nan=True)


def test_a_lane_does_not_depend_on_its_batch() -> None:
    """Bitwise: a point alone, in a batch with others, and in another order (a resumed sweep
    reproduces its rows whatever the batching)."""
    base = load_scenario("paper-constant")
    scs = [base.replace(**{"controller.beta": b, "delay.value": t})
           for b, t in [(1.5, 0.0), (4.0, 0.01), (6.0, 0.06), (2.0, 0.12)]]
    together = simulate_batch(scs, output_step=0.1)
    reverse = simulate_batch(scs[::-1], output_step=0.1)[::-1]
    for k, sc in enumerate(scs):
        [alone] = simulate_batch([sc], output_step=0.1)
        for signal in SIGNALS:
            assert np.array_equal(alone.__getattribute__(signal),
                                  together[k].__getattribute__(signal), equal_nan=True)
            assert np.array_equal(alone.__getattribute__(signal),
                                  reverse[k].__getattribute__(signal), equal_nan=True)
        assert alone.status == together[k].status


def test_statuses_match_single_runs_across_the_margin() -> None:
    """Stable, collision and diverged lanes in one batch, each as ``simulate`` classifies it."""
    base = load_scenario("paper-constant")
    scs = [base.replace(**{"controller.beta": b, "delay.value": t})
           for b, t in [(4.0, 0.05), (6.0, 0.01), (6.0, 0.06), (1.5, 0.25)]]
    batched = simulate_batch(scs, output_step=0.1)
    singles = [platoonlab.simulate(sc, output_step=0.1, method=NONLINEAR) for sc in scs]
    assert [r.status for r in batched] == [r.status for r in singles]
    assert {r.status for r in batched} == {"ok", "collision", "diverged"}
    for b, s in zip(batched, singles, strict=True):
        if s.status == "diverged":
            assert b.diverged_time == pytest.approx(s.diverged_time, abs=0.5)


def test_mixed_platoon_sizes_in_one_batch() -> None:
    """Lanes of 3, 5 and 9 vehicles are padded into one call and each equals its own run."""
    base = load_scenario("paper-constant").replace(**TIGHT, duration=20.0)
    scs = [base.replace(**{"followers.count": m, "topology.kind": "bidirectional-leader",
                           "delay.value": 0.02}) for m in (2, 4, 8)]
    for b, sc in zip(simulate_batch(scs, output_step=0.1), scs, strict=True):
        single = platoonlab.simulate(sc, output_step=0.1, method=NONLINEAR)
        assert b.position.shape == single.position.shape
        assert _max_diff(b, single, "position") <= 1e-9


@pytest.mark.parametrize(("name", "reason"), [
    ("saturation", "actuator"),
    ("lossy-10hz", "sampled"),
    ("heterogeneous", "linearisation"),
    ("emergency-braking", "actuator"),
])
def test_outside_the_class_falls_back_to_simulate(name: str, reason: str) -> None:
    """Scenarios that are not exactly linear go through ``simulate``'s kernel, bit for bit."""
    sc = load_scenario(name).replace(duration=10.0)
    if name == "heterogeneous":  # the mismatched linearisation alone, without its packets
        sc = sc.replace(communication=None, sensors=SensorSpec())
    assert reason in (linear_reason(compile_problem(sc)) or "")
    lin = load_scenario("paper-constant").replace(duration=10.0)
    fallback, linear = simulate_batch([sc, lin], output_step=0.1)
    single = platoonlab.simulate(sc, output_step=0.1)
    assert fallback.stats.method == NONLINEAR_METHOD and linear.stats.method == LINEAR_METHOD
    for signal in SIGNALS:
        assert np.array_equal(getattr(fallback, signal), getattr(single, signal),
                              equal_nan=True)


def test_batch_result_metrics_and_energy_are_complete() -> None:
    """The batch result carries the same metrics and energy report as a single run."""
    sc = load_scenario("paper-varying").replace(**TIGHT)
    [b] = simulate_batch([sc])
    s = platoonlab.simulate(sc, method=NONLINEAR)
    assert b.energy is not None and s.energy is not None
    assert b.energy.platoon_fuel == pytest.approx(s.energy.platoon_fuel, rel=1e-9)
    for key in ("max_abs_spacing_error", "min_gap", "control_effort", "max_abs_jerk"):
        assert getattr(b.metrics, key) == pytest.approx(getattr(s.metrics, key), rel=1e-7), key

