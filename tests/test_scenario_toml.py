"""Scenario.to_toml and the TOML writer: every built-in scenario survives a round trip through
a file (equal scenario, identical results), and the writer reads back to the same data."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import pytest

import platoonlab
from platoonlab.scenarios import builtin_names, from_mapping, load_scenario
from platoonlab.scenarios._toml import dumps


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_round_trips_through_a_file(name: str, tmp_path: Path) -> None:
    sc = load_scenario(name)
    text = sc.to_toml()
    assert tomllib.loads(text) == sc.to_dict()
    path = tmp_path / f"{name}.toml"
    path.write_text(text, "utf-8")
    again = load_scenario(path)
    assert again == sc
    assert again.source == str(path)
    assert again.to_toml() == text  # a fixed point


def test_non_default_tables_round_trip(tmp_path: Path) -> None:
    sc = load_scenario("heterogeneous").replace(**{
        "delay.kind": "random", "delay.high": 0.08, "delay.interval": 0.4, "delay.seed": 7,
        "topology.kind": "matrix", "topology.adjacency": [[0, 1, 0, 0], [1, 0, 1, 0],
                                                          [0, 1, 0, 1], [0, 0, 1, 0]],
        "topology.pinning": [1, 0, 0, 0.5],
        "topology.schedule": [{"time": 5.0, "kind": "predecessor"}],
        "topology.failures": {"rate": 0.1, "seed": 3},
        "vehicle.engine_time_constant": {"speeds": [0.0, 30.0], "values": [0.1, 0.2]},
        "actuator.max_acceleration": 2.5, "name": 'tricky "name" with a \\ backslash',
    })
    path = tmp_path / "s.toml"
    path.write_text(sc.to_toml(), "utf-8")
    assert load_scenario(path) == sc
    table = sc.replace(**{"delay.kind": "table", "delay.times": [0.0, 1.0, 3.0],
                          "delay.values": [0.0, 0.05, 0.02], "delay.interpolation": "step"})
    assert from_mapping(tomllib.loads(table.to_toml())) == table


def test_csv_profile_is_embedded(tmp_path: Path) -> None:
    """A csv profile's table travels with the written scenario: the CSV file is not needed."""
    first, second = tmp_path / "a", tmp_path / "b"
    first.mkdir()
    second.mkdir()
    (first / "profile.csv").write_text("time,speed\n0,20\n10,20\n10,25\n20,15\n")
    (first / "s.toml").write_text('[leader.profile]\nkind = "csv"\nfile = "profile.csv"\n'
                                  '[followers]\ncount = 2\n')
    sc = load_scenario(first / "s.toml")
    (second / "s.toml").write_text(sc.to_toml(), "utf-8")
    again = load_scenario(second / "s.toml")
    assert again == sc
    assert again.leader.profile is not None
    assert again.leader.profile.param("times") == (0.0, 10.0, 10.0, 20.0)


@pytest.mark.parametrize("name", ["paper-varying", "lossy-10hz"])
def test_round_trip_simulates_identically(name: str, tmp_path: Path) -> None:
    sc = load_scenario(name).replace(duration=8.0)
    path = tmp_path / "s.toml"
    path.write_text(sc.to_toml(), "utf-8")
    a = platoonlab.simulate(sc)
    b = platoonlab.simulate(load_scenario(path))
    assert a.status == b.status
    assert a.to_dataframe().equals(b.to_dataframe())


# ----------------------------------------------------------------------------- the writer

def test_writer_values_read_back() -> None:
    data: dict[str, Any] = {
        "s": 'quote " backslash \\ tab \t newline \n bell \x07 é',
        "yes": True, "no": False, "int": -3, "big": 2**40, "f": 0.1, "tiny": 3e-7,
        "huge": 1e300, "whole": 20.0, "neg": -0.0, "inf": math.inf, "ninf": -math.inf,
        "list": [1.0, 2, "x", [True]], "empty": [], "matrix": [[0.0, 1.0], [1.0, 0.0]],
        "dotted.key": 1, "": "empty key", "mixed": [{"a": 1}, 2],
        "table": {"x": 1, "sub": {"y": [1, 2]}, "empty": {}},
        "array": [{"time": 1.0, "inner": {"k": "v"}, "deep": [{"z": 1}]}, {}],
    }
    text = dumps(data)
    assert tomllib.loads(text) == data
    assert math.isnan(tomllib.loads(dumps({"nan": math.nan}))["nan"])
    assert str(tomllib.loads(dumps({"neg": -0.0}))["neg"]) == "-0.0"


@pytest.mark.parametrize("bad", [{"none": None}, {"obj": object()}, {"t": {1: 2}}])
def test_writer_refuses_what_toml_cannot_hold(bad: dict[str, Any]) -> None:
    with pytest.raises(TypeError):
        dumps(bad)


def test_writer_puts_keys_before_tables() -> None:
    text = dumps({"t": {"a": 1}, "b": 2, "arr": [{"c": 3}]})
    assert text == 'b = 2\n\n[t]\na = 1\n\n[[arr]]\nc = 3\n'
