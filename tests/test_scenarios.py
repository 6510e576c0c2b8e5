"""Scenarios: built-ins carry the seed's parameters; validation; immutability; replace."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import platoonlab
from platoonlab.delays import (
    ConstantDelay,
    RandomDelay,
    RandomDelayForm,
    SawtoothDelay,
    SineDelay,
    TableDelay,
)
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


# ----------------------------------------------------------------------------- the delay

DELAYS = {
    "constant": ({"value": 0.05}, ConstantDelay(0.05)),
    "sine": ({"amplitude": 0.085}, SineDelay(0.085, 1.0)),
    "sawtooth": ({"amplitude": 0.06, "period": 0.7}, SawtoothDelay(0.06, 0.7)),
    "table": ({"times": [0.0, 1.0], "values": [0.0, 0.1]},
              TableDelay(np.array([0.0, 1.0]), np.array([0.0, 0.1]))),
}


@pytest.mark.parametrize("kind", sorted(DELAYS))
def test_delay_spec_holds_the_validated_form(kind: str) -> None:
    params, expected = DELAYS[kind]
    sc = from_mapping({"followers": {"count": 2}, "delay": {"kind": kind, **params}})
    assert sc.delay.kind == kind and sc.delay.states == "all"
    assert sc.delay.form == expected
    assert sc.build_delay() == expected
    for name, value in params.items():
        assert sc.delay.param(name) == (tuple(value) if isinstance(value, list) else value)
    assert dict(sc.delay.params) == expected.parameters()
    # equal contents, equal scenarios (a table delay compares by value)
    assert from_mapping(sc.to_dict()) == sc


def test_random_delay_is_drawn_for_the_run() -> None:
    data = {"duration": 10.0, "seed": 5, "followers": {"count": 2},
            "delay": {"kind": "random", "low": 0.01, "high": 0.08, "interval": 0.4}}
    sc = from_mapping(data)
    assert sc.delay.form == RandomDelayForm(0.01, 0.08, 0.4, None)
    assert sc.delay.param("seed") is None and "seed" not in sc.to_dict()["delay"]
    assert sc.build_delay() == RandomDelay(0.01, 0.08, 0.4, 10.0, 5)
    # a plain replace of the seed or duration draws anew; an own seed wins
    assert sc.replace(seed=6).build_delay() == RandomDelay(0.01, 0.08, 0.4, 10.0, 6)
    assert sc.replace(duration=20.0).build_delay() == RandomDelay(0.01, 0.08, 0.4, 20.0, 5)
    own = sc.replace(**{"delay.seed": 2})
    assert own.build_delay() == RandomDelay(0.01, 0.08, 0.4, 10.0, 2)


@pytest.mark.parametrize("delay, key, reason", [
    ({"kind": "constant", "value": -0.1}, "delay.value", "must be >= 0"),
    ({"kind": "sine", "amplitude": 0.1, "omega": 0.0}, "delay.omega", "must be > 0"),
    ({"kind": "sawtooth", "amplitude": 2.0, "period": 1.0}, "delay.amplitude", "< period"),
    ({"kind": "random", "low": 0.2, "high": 0.1, "interval": 1.0}, "delay.high", ">= low"),
    ({"kind": "random", "high": 0.1, "interval": 1.0, "seed": -1}, "delay.seed", ">= 0"),
    ({"kind": "table", "times": [0, 1], "values": [0.1]}, "delay.values", "as many entries"),
    ({"kind": "table", "times": [1, 0], "values": [0, 0]}, "delay.times", "increase strictly"),
    ({"kind": "table", "times": [0, 1], "values": [0, 2]}, "delay.values", "below 1"),
    ({"kind": "table", "times": [0], "values": [0], "interpolation": "cubic"},
     "delay.interpolation", "one of linear, step"),
    ({"kind": "constant", "states": "some"}, "delay.states", "one of all, received"),
    ({"kind": "constant", "amplitude": 0.1}, "delay.amplitude", "not a parameter of kind"),
])
def test_delay_errors_name_the_parameter(delay: dict[str, object], key: str, reason: str) -> None:
    with pytest.raises(ScenarioError) as info:
        from_mapping({"followers": {"count": 2}, "delay": delay}, "f.toml")
    assert info.value.key == key and reason in info.value.reason, str(info.value)
