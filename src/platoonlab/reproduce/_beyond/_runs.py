"""What every "Beyond the seed" feature uses: the built-in runs (each simulated once) and how
a run's collisions and per-follower numbers are worded."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

import platoonlab
from platoonlab.reproduce._format import num

if TYPE_CHECKING:
    from platoonlab.scenarios import Scenario
    from platoonlab.simulation import SimulationResult

TAIL = 10.0
"""Window at the end of a run for time averages (s)."""


class RunFailure(RuntimeError):
    """A built-in scenario failed to load or to run (reported in the section)."""


class Runs:
    """Built-in scenarios loaded and simulated once each (keyed by name and changes)."""

    def __init__(self) -> None:
        self._cache: dict[tuple[str, tuple[tuple[str, Any], ...]], tuple[Scenario, Any]] = {}

    def get(self, name: str, **changes: Any) -> tuple[Scenario, SimulationResult]:
        """(scenario, result) of the built-in ``name`` with ``changes`` (dotted keys)."""
        key = (name, tuple(sorted(changes.items())))
        if key not in self._cache:
            try:
                sc = platoonlab.load_scenario(name)
                if changes:
                    sc = sc.replace(**changes)
            except Exception as exc:
                raise RunFailure(f"built-in scenario `{name}` failed to load: "
                                 f"{type(exc).__name__}: {exc}") from exc
            try:
                r = platoonlab.simulate(sc)
            except Exception as exc:
                raise RunFailure(f"built-in scenario `{name}` failed to run: "
                                 f"{type(exc).__name__}: {exc}") from exc
            self._cache[key] = (sc, r)
        sc, r = self._cache[key]
        return sc, r


def tail_index(r: SimulationResult, window: float = TAIL) -> int:
    """First sample index of the last ``window`` seconds."""
    return int(np.searchsorted(r.time, r.time[-1] - window))


def follower_labels(n: int) -> list[str]:
    """``follower 1`` … ``follower n``."""
    return [f"follower {i}" for i in range(1, n + 1)]


def collisions_text(r: SimulationResult, show: int = 2) -> str:
    """The run's collisions in words (the first ``show`` in detail)."""
    if not r.collisions:
        return "no collision"
    parts = []
    for c in r.collisions[:show]:
        who = "the leader" if c.front == 0 else f"follower {c.front}"
        k = int(np.searchsorted(r.time, c.time))
        k = min(k, r.time.size - 1)
        closing = float(r.speed[k, c.rear] - r.speed[k, c.front])
        parts.append(f"follower {c.rear} reaches {who} at {num(c.time, 's')} (closing speed "
                     f"{num(closing, 'm/s')}; gap down to {num(c.min_gap, 'm')})")
    more = len(r.collisions) - show
    return (f"{len(r.collisions)} collision(s): " + "; ".join(parts)
            + (f"; {more} more, the last at {num(r.collisions[-1].time, 's')}" if more > 0 else ""))


def metric(r: SimulationResult, name: str) -> float | None:
    """A metric of ``r.metrics`` as a float (``None`` if absent or undefined)."""
    value = getattr(r.metrics, name, None)
    return None if value is None else float(value)
