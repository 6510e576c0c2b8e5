"""Store every built-in scenario's trajectories, status and metrics as computed on main
before the architecture refactor (issue 12). Run once, on the pre-refactor commit:

    .venv/bin/python tests/regression/make_reference.py

The stored file is the regression truth of ``test_regression.py``; regenerate it only when a
change of results is intended and explained in the commit message.
"""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np

import platoonlab

HERE = Path(__file__).parent
STRIDE = 10
"""Every STRIDE-th output sample is stored (the test compares at the same samples)."""
ARRAYS = ("time", "position", "speed", "acceleration", "command", "throttle", "engine_force",
          "gap", "spacing_error")
METHODS = ("dopri5", "dopri5-nonlinear")


def numeric_leaves(value: object, prefix: str, out: dict[str, float]) -> None:
    """Flatten nested dicts/lists of numbers into ``out`` (dotted keys; None -> nan)."""
    if isinstance(value, dict):
        for k, v in value.items():
            numeric_leaves(v, f"{prefix}.{k}" if prefix else str(k), out)
    elif isinstance(value, list | tuple):
        for k, v in enumerate(value):
            numeric_leaves(v, f"{prefix}.{k}", out)
    elif isinstance(value, bool):
        out[prefix] = float(value)
    elif isinstance(value, int | float):
        out[prefix] = float(value)
    elif value is None:
        out[prefix] = math.nan


def record(result: platoonlab.SimulationResult) -> tuple[dict[str, np.ndarray], dict]:
    arrays = {name: np.asarray(getattr(result, name))[::STRIDE] for name in ARRAYS}
    scalars: dict[str, float] = {}
    numeric_leaves(result.metrics.to_dict(), "metrics", scalars)
    if result.energy is not None:
        numeric_leaves(result.energy.to_dict(), "energy", scalars)
    meta = {"status": result.status, "n_samples": int(result.time.size),
            "collisions": len(result.collisions), "scalars": scalars}
    return arrays, meta


def main() -> None:
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                            cwd=HERE, check=True).stdout.strip()
    arrays: dict[str, np.ndarray] = {}
    meta: dict[str, object] = {"commit": commit, "stride": STRIDE, "runs": {}}
    for name in platoonlab.builtin_names():
        scenario = platoonlab.load_scenario(name)
        for method in METHODS:
            key = f"{name}/{method}"
            result = platoonlab.simulate(scenario, method=method)
            run_arrays, run_meta = record(result)
            for field, value in run_arrays.items():
                arrays[f"{key}/{field}"] = value
            meta["runs"][key] = run_meta  # type: ignore[index]
            print(key, result.status, result.time.size)
    np.savez_compressed(HERE / "reference_values.npz", **arrays)
    (HERE / "reference_values.json").write_text(json.dumps(meta, indent=1, sort_keys=True)
                                                + "\n")


if __name__ == "__main__":
    main()
