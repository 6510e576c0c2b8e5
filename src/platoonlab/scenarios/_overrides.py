"""Changing a scenario by the keys of its file: one validation for files, sweeps and Python.

:func:`apply_overrides` is the one way a scenario is changed by keys: every key, dotted
(``"controller.beta"``) or not (``"duration"``, ``"seed"``), is written into the scenario's
TOML-shaped mapping and the whole mapping is read again by
:func:`~platoonlab.scenarios.from_mapping`, exactly as a file is. An unknown key
(``"nosuch"``), a table given a plain value (``"controller" = 3``) or a value out of range
(``"duration" = -1.0``) raises the same one-line :class:`~platoonlab.errors.ScenarioError` a
file would.

:func:`with_numbers` (the design's ``--vary``) is the same for real-valued keys only: it
also checks that every key reads back as the number given, so a key that does not hold a
real number (a string, a non-integer value for an integer key) is refused naming it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from platoonlab.errors import ScenarioError
from platoonlab.scenarios._scenario import Scenario, with_keys

__all__ = ["apply_overrides", "dotted_value", "with_numbers"]


def apply_overrides(scenario: Scenario, overrides: Mapping[str, Any],
                    source: str | None = None) -> Scenario:
    """The scenario with the keys of its file ``overrides`` changed, validated like a file.

    Parameters
    ----------
    scenario : Scenario
        The scenario to change (not modified).
    overrides : Mapping
        Keys of the scenario file, dotted for tables (``"delay.value"``), plain for the top
        level (``"duration"``), and their new values (TOML-shaped: numbers, strings, lists,
        tables). The table rules of :meth:`Scenario.replace` apply (a new ``delay.kind``
        discards the old kind's parameters, a new ``followers.count`` the per-follower lists).
    source : str, optional
        Name for error messages (e.g. the sweep file); default the scenario's source. The
        result keeps the scenario's source (relative file names refer to its directory).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Naming ``source``, the key and the reason, on the first invalid key or value.
    """
    try:
        return with_keys(scenario, overrides)
    except ScenarioError as exc:
        if source is None or source == exc.source:
            raise
        raise ScenarioError(source, exc.key, exc.reason) from None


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
    changed = apply_overrides(scenario, {k: float(v) for k, v in values.items()}, where)
    data = changed.to_dict()
    for key, value in values.items():
        got = dotted_value(data, key)  # None: a default the mapping leaves out (headway 0)
        if got is not None and (isinstance(got, bool) or not isinstance(got, int | float)
                                or float(got) != float(value)):
            raise ScenarioError(where, key, "is not a real-valued key of the scenario "
                                            f"(reads back as {got!r})")
    return changed
