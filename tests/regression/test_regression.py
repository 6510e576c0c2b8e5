"""Every built-in scenario gives today's results (issue 12): trajectories, statuses and metrics
agree with the values stored before the architecture refactor (``make_reference.py``, commit
in ``reference_values.json``) to 1e-9 relative.

The stored values come from the model before standstill existed (speeds could turn negative),
so every scenario runs here with ``[actuator] standstill = false``: the same model, and a check
that the standstill machinery changes nothing when it is off. Standstill itself is tested in
``tests/test_standstill.py``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from make_reference import ARRAYS, record

import platoonlab

HERE = Path(__file__).parent
META = json.loads((HERE / "reference_values.json").read_text())
STORED = np.load(HERE / "reference_values.npz")
RTOL = 1e-9
"""Relative agreement required: of each array against its largest magnitude over the run, of
each scalar against its own magnitude."""


def _close(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= RTOL * max(abs(a), abs(b), 1e-12)


@pytest.mark.parametrize("key", sorted(META["runs"]))
def test_builtin_matches_stored_values(key: str) -> None:
    name, method = key.split("/")
    scenario = platoonlab.load_scenario(name).replace(**{"actuator.standstill": False})
    result = platoonlab.simulate(scenario, method=method)
    arrays, meta = record(result)
    want = META["runs"][key]
    assert meta["status"] == want["status"]
    assert meta["n_samples"] == want["n_samples"]
    assert meta["collisions"] == want["collisions"]
    for field in ARRAYS:
        stored = STORED[f"{key}/{field}"]
        got = arrays[field]
        assert got.shape == stored.shape, field
        scale = float(np.nanmax(np.abs(stored))) if np.isfinite(stored).any() else 1.0
        deviation = np.nanmax(np.abs(got - stored)) if got.size else 0.0
        assert np.array_equal(np.isnan(got), np.isnan(stored)), field
        assert deviation <= RTOL * max(scale, 1e-12), f"{field}: {deviation:.3e} (scale {scale:.3e})"
    assert set(meta["scalars"]) == set(want["scalars"])
    bad = {k: (meta["scalars"][k], v) for k, v in want["scalars"].items()
           if not _close(meta["scalars"][k], v)}
    assert not bad, bad
