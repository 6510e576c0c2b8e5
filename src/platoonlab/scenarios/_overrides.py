"""Changing a scenario by the keys of its file: one validation for files, sweeps and Python.

:func:`apply_overrides` is the one way a scenario is changed by keys: every key, dotted
(``"controller.beta"``) or not (``"duration"``, ``"seed"``), is written into the scenario's
TOML-shaped mapping and the whole mapping is read again by
:func:`~platoonlab.scenarios.from_mapping`, exactly as a file is. An unknown key
(``"nosuch"``), a table given a plain value (``"controller" = 3``) or a value out of range
(``"duration" = -1.0``) raises the same one-line :class:`~platoonlab.errors.ScenarioError` a
file would.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from platoonlab.errors import ScenarioError
from platoonlab.scenarios._scenario import Scenario, with_keys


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


__all__ = ["apply_overrides"]
