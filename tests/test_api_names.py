"""``simulate`` and ``simulate_batch`` take what the CLI takes: a built-in name or a path."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import platoonlab


def _same(a: platoonlab.SimulationResult, b: platoonlab.SimulationResult) -> None:
    assert a.scenario == b.scenario and a.status == b.status
    np.testing.assert_array_equal(a.time, b.time)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.speed, b.speed)


def test_simulate_accepts_a_builtin_name() -> None:
    _same(platoonlab.simulate("paper-varying"),
          platoonlab.simulate(platoonlab.load_scenario("paper-varying")))


def test_simulate_accepts_a_path_str_or_path(tmp_path: Path) -> None:
    scenario = platoonlab.load_scenario("paper-constant").replace(duration=3.0)
    path = tmp_path / "pc.toml"
    path.write_text(scenario.to_toml())
    expected = platoonlab.simulate(scenario)
    _same(platoonlab.simulate(path), expected)
    _same(platoonlab.simulate(str(path)), expected)


def test_simulate_batch_accepts_names_and_paths(tmp_path: Path) -> None:
    scenario = platoonlab.load_scenario("paper-constant").replace(duration=3.0)
    path = tmp_path / "pc.toml"
    path.write_text(scenario.to_toml())
    by_name, by_path, by_object = platoonlab.simulate_batch(["paper-varying", path, scenario])
    _same(by_name, platoonlab.simulate("paper-varying"))
    _same(by_path, platoonlab.simulate(scenario))
    _same(by_object, by_path)
