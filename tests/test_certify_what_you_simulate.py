"""One verdict per scenario: ``compare``, ``design``, ``simulate``'s string-gain line and the
sweep's margin curves give the certificate's exact margin and string peak, also where the loop
leaves the seed's model (actuator lag, model mismatch), where only the linearised loop is
right. Before, they used the seed's model there: with a 0.3 s actuator lag ``compare`` said
margin 0.254 s and string stable (peak 0.611) for a platoon that ``certify`` found unstable
without delay (peak 1.72), and whose simulation grows."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import platoonlab
from platoonlab.cli._main import string_stability_line
from platoonlab.compare import compare_controllers
from platoonlab.stability import (
    certify_scenario,
    scenario_margin,
    scenario_string_stability,
    seed_model_reason,
)

LAG = """duration = 40.0
[leader]
position = 70.0
speed = 20.0
[followers]
count = 4
speeds = [18.0, 20.0, 20.0, 21.0]
[topology]
kind = "predecessor-leader"
[controller]
kind = "consensus"
beta = 3.0
[delay]
kind = "constant"
value = 0.05
[actuator]
lag = 0.3
"""


@pytest.fixture(scope="module")
def lagged(tmp_path_factory: pytest.TempPathFactory) -> platoonlab.Scenario:
    path = tmp_path_factory.mktemp("lag") / "t-lag.toml"
    path.write_text(LAG)
    return platoonlab.load_scenario(path)


def test_the_measures_are_the_certificates_outside_the_seed_model(
        lagged: platoonlab.Scenario) -> None:
    assert seed_model_reason(lagged) == "actuator lag"
    cert = certify_scenario(lagged, stages=("exact", "string"))
    margin = scenario_margin(lagged)
    string = scenario_string_stability(lagged)
    assert margin.tau == cert.exact_margin and margin.delay_free_stable == cert.delay_free_stable
    # unstable at its delay: no string verdict (its errors grow whatever their ratio), in both
    assert math.isnan(string.peak_gain) and cert.string_peak_gain is None
    assert string.string_stable is cert.string_stable is None
    assert "not asymptotically stable" in string.note
    assert any("not asymptotically stable" in n for n in cert.notes)
    # the lag makes this β unstable even without delay: the seed's model says otherwise
    seed = platoonlab.stability.platoon_margin(lagged.build_topology().H,
                                               *platoonlab.stability.scenario_gains(lagged))
    assert seed.tau > 0.2 and margin.tau == 0.0 and not margin.delay_free_stable
    # and the simulation agrees with the certificate: the error envelope grows
    run = platoonlab.simulate(lagged)
    assert run.status == "diverged" or (run.metrics.growth_rate or 0.0) > 0.0


def test_compare_and_simulate_report_the_certificates_numbers(
        lagged: platoonlab.Scenario) -> None:
    cert = certify_scenario(lagged, stages=("exact", "string"))
    row = compare_controllers(lagged, kinds=["acc"]).runs[0]
    assert row.kind == "consensus"
    assert row.exact_margin == cert.exact_margin
    assert math.isnan(row.string_peak) and cert.string_peak_gain is None
    assert row.string_stable is None is cert.string_stable
    line = string_stability_line(lagged)
    assert "n/a" in line and "not asymptotically stable" in line


@pytest.mark.slow  # 23 s: a bisection per grid point and two 60 s runs
def test_a_design_meets_its_requirements_under_actuator_lag(lagged: platoonlab.Scenario
                                                            ) -> None:
    result = platoonlab.design(lagged, {"controller.beta": (1.0, 6.0)}, grid=8)
    assert result.feasible
    assert result.certificate.delay_free_stable
    assert math.isclose(result.value, result.certificate.exact_margin, rel_tol=1e-12)
    # the designed gain is stable at 0.9 × its margin and not at 1.1 × (simulated)
    for factor, stable in ((0.9, True), (1.1, False)):
        sc = result.scenario.replace(**{"delay.value": factor * result.value,
                                        "duration": 60.0})
        growth = platoonlab.simulate(sc).metrics.growth_rate
        assert growth is not None and (growth < 0.0) is stable, (factor, growth)


def test_the_sweep_draws_no_seed_margin_curve_over_a_lagged_platoon(
        lagged: platoonlab.Scenario, tmp_path: Path) -> None:
    from platoonlab.cli._main import _curve_platoon
    from platoonlab.sweep import load_sweep

    base = tmp_path / "t-lag.toml"
    base.write_text(LAG)
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'base = "{base}"\n[grid]\n"controller.beta" = [2.0, 3.0]\n'
                     '"delay.value" = [0.0, 0.1]\n')
    assert _curve_platoon(load_sweep(sweep)) is None
    assert np.isfinite(scenario_margin(lagged).tau)


@pytest.mark.parametrize("delay", [
    '[delay]\nkind = "random"\nlow = 0.0\nhigh = 0.2\ninterval = 1.0\n',
    '[delay]\nkind = "sawtooth"\namplitude = 0.2\nperiod = 1.0\n',
])
def test_a_jumping_delay_is_certified_without_theorem2(delay: str, tmp_path: Path) -> None:
    # Theorem 2 needs τ̇ <= h < 1; a jump has no rate: it used to stop certify with "delay-rate
    # bound h must be in [0, 1), got 1.0" (exit 2) instead of running the other criteria
    path = tmp_path / "jumps.toml"
    path.write_text(LAG.split("[delay]")[0].replace("count = 4", "count = 2")
                    .replace("speeds = [18.0, 20.0, 20.0, 21.0]", "speeds = [18.0, 21.0]")
                    + delay)
    cert = certify_scenario(platoonlab.load_scenario(path), criteria=["jensen"])
    assert cert.theorem2_tau is None and cert.covered.theorem2 is False
    assert any(note.startswith("Theorem 2 skipped: it needs a delay rate h < 1")
               for note in cert.notes)
    (jensen,) = cert.criteria
    assert jensen.h == 1.0 and jensen.tau is not None
    assert 0.0 < jensen.tau <= cert.exact_margin  # a bound for every delay in [0, τ_max]


@pytest.mark.parametrize(("changes", "delay"), [
    ({"topology.kind": "predecessor-leader"}, 0.6),  # the seed's law, margin 0.254 s
    ({"controller.kind": "plexe-consensus", "topology.kind": "bidirectional"}, 2.5),  # 2.02 s
])
def test_no_string_verdict_for_a_loop_unstable_at_its_delay(changes: dict[str, object],
                                                            delay: float) -> None:
    """Above the exact margin the errors grow whatever their ratio: certify, compare and
    simulate's line give no string verdict (they said "string stable" beside margin 0)."""
    sc = platoonlab.load_scenario("paper-constant").replace(
        **{**changes, "delay.value": delay})
    cert = certify_scenario(sc, stages=("exact", "string"))
    assert cert.exact_margin < delay
    assert cert.string_stable is None and cert.to_dict()["string_peak_gain"] is None
    row = compare_controllers(sc, kinds=["acc"]).runs[0]
    assert row.exact_margin == cert.exact_margin
    assert row.string_stable is None and math.isnan(row.string_peak)
    assert "not asymptotically stable" in string_stability_line(sc)
    # below the margin the verdict is back
    below = sc.replace(**{"delay.value": 0.5 * cert.exact_margin})
    assert certify_scenario(below, stages=("exact", "string")).string_stable is not None


def test_compare_over_a_topology_schedule_runs_the_kinds_with_own_links_without_it() -> None:
    """ACC never reads [topology]; a scenario of that kind refuses a schedule, and compare
    stopped with exit 2 on the built-in 'switching' (after its own run)."""
    sc = platoonlab.load_scenario("switching")
    assert sc.topology.schedule
    runs = compare_controllers(sc, kinds=["acc", "plexe-consensus"]).runs
    assert [r.label for r in runs] == ["scenario (consensus)", "acc (own links)",
                                       "plexe-consensus"]
    alone = sc.replace(**{"controller.kind": "acc", "topology.schedule": []})
    assert np.array_equal(runs[1].result.position, platoonlab.simulate(alone).position)
    with pytest.raises(platoonlab.ScenarioError, match="topology.schedule"):
        sc.replace(**{"controller.kind": "acc"})


def test_the_sweep_draws_no_margin_curve_of_one_topology_over_a_schedule(tmp_path: Path
                                                                          ) -> None:
    from platoonlab.cli._main import _curve_platoon
    from platoonlab.sweep import load_sweep

    def curve(name: str) -> object:
        base = tmp_path / f"{name}-constant.toml"
        base.write_text(platoonlab.load_scenario(name).replace(
            **{"delay.kind": "constant", "delay.value": 0.05}).to_toml())
        sweep = tmp_path / f"{name}.toml"
        sweep.write_text(f'base = "{base}"\n[grid]\n"controller.beta" = [2.0, 3.0]\n'
                         '"delay.value" = [0.0, 0.1]\n')
        return _curve_platoon(load_sweep(sweep))

    assert curve("switching") is None  # its margins are the schedule's, not one topology's
    assert curve("paper-constant") is not None
