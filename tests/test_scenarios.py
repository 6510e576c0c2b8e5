"""Scenarios: built-ins carry the seed's parameters; validation; immutability; replace."""

from __future__ import annotations

import dataclasses

import pytest

import platoonlab
from platoonlab.errors import ScenarioError
from platoonlab.scenarios import from_mapping


def test_builtins_have_seed_parameters(paper_constant, paper_varying) -> None:  # type: ignore[no-untyped-def]
    for sc in (paper_constant, paper_varying):
        v = sc.vehicle
        assert (v.mass, v.frontal_area, v.drag_coefficient, v.air_density, v.mechanical_drag,
                v.length) == (1775.0, 2.5, 0.45, 1.293, 5.0, 4.5)
        assert v.engine_time_constant(20.0) == 0.1
        assert sc.leader.position == 70.0 and sc.leader.speed == 20.0
        assert sc.followers.positions == (50.0, 30.0, 10.0, 0.0)
        assert sc.spacing_gap == 20.0 and sc.topology.kind == "complete"
    assert paper_constant.controller.beta == 4.0
    assert paper_constant.build_delay().value(5.0) == 3e-7
    assert paper_varying.controller.beta == 1.5
    assert paper_varying.build_delay().value(1.0) == pytest.approx(0.085 * 0.8414709848)


def test_immutable_and_replace(paper_varying) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper_varying.duration = 5.0  # type: ignore[misc]
    short = paper_varying.replace(duration=5.0)
    assert short.duration == 5.0 and paper_varying.duration == 60.0
    other = paper_varying.replace(**{"controller.beta": 2.0, "topology.kind": "predecessor"})
    assert other.controller.beta == 2.0 and other.build_topology().kind == "predecessor"
    with pytest.raises(ScenarioError, match="controller.beta"):
        paper_varying.replace(**{"controller.beta": -1.0})


def test_roundtrip_to_dict(paper_varying) -> None:  # type: ignore[no-untyped-def]
    again = from_mapping(paper_varying.to_dict())
    assert again.to_dict() == paper_varying.to_dict()


def test_heterogeneous_overrides() -> None:
    data = platoonlab.load_scenario("paper-varying").to_dict()
    data["followers"]["vehicle"] = [{"mass": 1500.0}, {}, {"length": 12.0}, {}]
    sc = from_mapping(data)
    masses = [p.mass for p in sc.followers.vehicles]
    assert masses == [1500.0, 1775.0, 1775.0, 1775.0]
    assert sc.followers.vehicles[2].length == 12.0


def test_count_without_positions() -> None:
    sc = from_mapping({"followers": {"count": 6}})
    assert sc.n_followers == 6
    assert sc.followers.positions[0] == pytest.approx(70.0 - 24.5)


def test_errors_name_the_key() -> None:
    with pytest.raises(ScenarioError) as info:
        from_mapping({"followers": {"positions": [1.0]}, "delay": {"kind": "sine",
                                                                   "amplitude": 2.0}}, "f.toml")
    assert info.value.key == "delay.amplitude" and info.value.source == "f.toml"
