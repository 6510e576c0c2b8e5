"""Changing a scenario by keys, in Python: every key is validated as in a file."""

from __future__ import annotations

from typing import Any

import pytest

import platoonlab
from platoonlab.errors import ScenarioError
from platoonlab.scenarios._overrides import apply_overrides

BAD: dict[str, tuple[dict[str, Any], str]] = {
    "negative duration": ({"duration": -1.0}, "duration"),
    "negative seed": ({"seed": -1}, "seed"),
    "name not a string": ({"name": 3}, "name"),
    "unknown plain key": ({"nosuch": 1}, "nosuch"),
    "table given a number": ({"controller": 3}, "controller"),
    "unknown dotted key": ({"controller.gamma": 1.0}, "controller.gamma"),
    "empty key": ({"": 1.0}, ""),
    "empty part": ({"delay..value": 1.0}, "delay..value"),
    "sub-key of a number": ({"controller.beta.x": 1.0}, "controller.beta"),
    "memory: followers": ({"followers.count": 100_000}, "followers.count"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_apply_overrides_refuses_like_a_file(case: str) -> None:
    changes, key = BAD[case]
    base = platoonlab.load_scenario("paper-constant")
    with pytest.raises(ScenarioError) as info:
        apply_overrides(base, changes, source="sweep.toml")
    assert info.value.source == "sweep.toml" and info.value.key.startswith(key)
    with pytest.raises(ScenarioError):
        base.replace(**changes)


def test_replace_of_a_typed_field_is_checked_as_a_file_would_be() -> None:
    base = platoonlab.load_scenario("paper-constant")
    with pytest.raises(ScenarioError) as info:
        base.replace(controller="not a controller spec")
    assert info.value.key == "controller"


def test_valid_overrides_equal_the_file_they_stand_for(tmp_path: Any) -> None:
    """Keys applied in Python give the scenario of the file with those keys written in."""
    base = platoonlab.load_scenario("paper-constant")
    changed = apply_overrides(base, {"duration": 12.5, "seed": 7, "controller.beta": 2.5})
    text = base.to_toml().replace("duration = 60.0", "duration = 12.5").replace(
        "seed = 0", "seed = 7").replace("beta = 4.0", "beta = 2.5")
    path = tmp_path / "s.toml"
    path.write_text(text)
    assert changed == platoonlab.load_scenario(path)
    assert changed != base
