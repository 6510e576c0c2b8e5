"""Changing a scenario by keys re-reads only the tables that changed (``with_keys``): the result
and every error equal a full reading of the changed mapping, table by table."""

from __future__ import annotations

from typing import Any

import pytest

from platoonlab.errors import ScenarioError
from platoonlab.scenarios import _scenario, builtin_names, load_scenario
from platoonlab.scenarios._budget import MEMORY_ENV, large_platoons
from platoonlab.scenarios._overrides import apply_overrides

CHANGES: list[dict[str, Any]] = [
    {"controller.beta": 3.0},
    {"delay.value": 0.02},
    {"controller.beta": 2.5, "delay.value": 0.01},
    {"followers.count": 6},
    {"followers.count": 2, "controller.beta": 5.0},
    {"duration": 12.0},
    {"duration": 0.05},                         # below solver.output_step: [solver] refuses
    {"topology.kind": "predecessor-leader"},
    {"spacing.gap": 12.0},
    {"leader.speed": 25.0},
    {"vehicle.length": 6.0},
    {"seed": 7},
    {"name": "renamed"},
    {"communication.period": 0.1},
    {"controller.beta": -1.0},                  # invalid value
    {"nosuch": 1},                              # unknown key
    {"delay.nosuch": 1.0},                      # unknown key in a table
    {"solver.output_step": 1e6},                # above the duration
]


def _full(base: _scenario.Scenario, changes: dict[str, Any],
          monkeypatch: pytest.MonkeyPatch) -> Any:
    """The result of a full reading (no earlier reading used), or the error it raises."""
    with monkeypatch.context() as m:
        m.setattr(_scenario, "_reading_of", lambda _s: None)
        return _outcome(base, changes)


def _outcome(base: _scenario.Scenario, changes: dict[str, Any]) -> Any:
    try:
        return apply_overrides(base, changes)
    except ScenarioError as exc:
        return ("error", exc.source, exc.key, exc.reason)


@pytest.mark.filterwarnings("ignore::platoonlab.errors.ScenarioChangeWarning")
@pytest.mark.parametrize("name", builtin_names())
def test_changed_tables_only_equal_a_full_reading(name: str,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    base = load_scenario(name)
    for changes in CHANGES:
        expected = _full(base, changes, monkeypatch)
        for _ in range(2):  # the first change reads the base, the second reuses its reading
            got = _outcome(base, changes)
            assert got == expected, (name, changes)
            if not isinstance(got, tuple):
                assert got.to_dict() == expected.to_dict()


def test_a_chain_of_changes_reads_the_dependent_tables(monkeypatch: pytest.MonkeyPatch) -> None:
    """A shorter duration read from a changed scenario still reaches [solver]'s check."""
    short = apply_overrides(load_scenario("paper-constant"), {"duration": 5.0})
    changes = {"solver.output_step": 10.0, "controller.beta": 3.0}
    got = _outcome(short, changes)
    assert got == _full(short, changes, monkeypatch)
    assert got[0] == "error" and got[2] == "solver.output_step"


def test_the_memory_limit_is_read_again(monkeypatch: pytest.MonkeyPatch) -> None:
    """A reading made under another memory limit is not reused."""
    base = load_scenario("paper-constant")
    apply_overrides(base, {"controller.beta": 2.0})  # the base's reading, under the default
    monkeypatch.setenv(MEMORY_ENV, "1K")
    got = _outcome(base, {"controller.beta": 3.0})
    assert got[0] == "error" and got[2].startswith("followers.")
    assert got == _full(base, {"controller.beta": 3.0}, monkeypatch)


def test_a_reading_within_large_platoons_is_not_reused_outside() -> None:
    base = load_scenario("paper-constant")
    with large_platoons():
        apply_overrides(base, {"controller.beta": 2.0})
        assert _scenario._reading_of(base) is not None
    assert _scenario._reading_of(base) is None  # read again under the present state


def test_a_leader_profile_file_is_read_again(tmp_path: Any,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """A table that reads a file is read for every change (the file may have changed)."""
    (tmp_path / "speeds.csv").write_text("time,speed\n0,20\n10,22\n")
    path = tmp_path / "s.toml"
    path.write_text(load_scenario("paper-constant").to_toml().replace(
        "[leader]", '[leader.profile]\nkind = "csv"\nfile = "speeds.csv"\n\n[leader]', 1))
    base = load_scenario(path)
    for _ in range(2):
        assert _outcome(base, {"controller.beta": 2.0}) == _full(base, {"controller.beta": 2.0},
                                                                 monkeypatch)
    reading = _scenario._reading_of(base)
    assert reading is not None and reading.tables["leader"].used_files
    assert not reading.tables["controller"].used_files
