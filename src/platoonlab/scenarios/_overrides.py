"""Numeric dotted keys of a scenario, changed through the same validation as a file.

``with_numbers(s, {"controller.beta": 2.0})`` writes the values into ``s.to_dict()``
(with the tables' replace rules, :meth:`Scenario.replace`), re-reads the mapping with
:func:`~platoonlab.scenarios.from_mapping` and checks that every key reads back as the value
given (when the mapping writes it), so a key that does not hold a real number (a string, a
key the format does not have, a non-integer value for an integer key) is refused with a
one-line :class:`~platoonlab.errors.ScenarioError` naming it. Sweeps and designs share it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from platoonlab.errors import ScenarioError
from platoonlab.scenarios._scenario import Scenario

__all__ = ["dotted_value", "with_numbers"]


def dotted_value(data: Mapping[str, Any], key: str) -> Any:
    """The value at dotted ``key`` of a TOML-shaped mapping (``None`` if absent)."""
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def with_numbers(scenario: Scenario, values: Mapping[str, float], source: str = "") -> Scenario:
    """A validated copy of ``scenario`` with real-valued dotted keys set.

    Parameters
    ----------
    scenario : Scenario
    values : Mapping
        Dotted key (as in the TOML file, e.g. ``"controller.beta"``, ``"spacing.headway"``)
        to its new value (a finite real number in the key's own unit, SI).
    source : str
        What to name in messages instead of the scenario's file (e.g. ``"--vary"``).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If a key is not a dotted key of the format, does not hold a real number, or the value
        is invalid for it (naming the key and the reason).
    """
    where = source or scenario.source
    for key, value in values.items():
        if "." not in key:
            raise ScenarioError(where, key, "must be a dotted key of a table (e.g. controller.beta)")
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ScenarioError(where, key, f"must be set to a finite number, got {value!r}")
    try:
        changed = scenario.replace(**{k: float(v) for k, v in values.items()})
    except ScenarioError as exc:
        raise ScenarioError(where, exc.key, exc.reason) from None
    data = changed.to_dict()
    for key, value in values.items():
        got = dotted_value(data, key)  # None: a default the mapping leaves out (headway 0)
        if got is not None and (isinstance(got, bool) or not isinstance(got, int | float)
                                or float(got) != float(value)):
            raise ScenarioError(where, key, "is not a real-valued key of the scenario "
                                            f"(reads back as {got!r})")
    return changed
