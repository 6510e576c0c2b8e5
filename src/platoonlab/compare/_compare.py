"""One scenario under several controllers: simulated and certified side by side.

Each controller runs the scenario through :func:`platoonlab.simulate` (its own law in place of
the file's, every other table unchanged, each built-in kind with its default parameters) and
is certified by the measures ``platoonlab design`` uses (:class:`platoonlab.design.Candidate`:
the exact delay margin and the string-stability peak of ``platoonlab certify``). Each run's
spacing error is measured against its own law's desired gap.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from platoonlab._args import first_repeated, require_iterable
from platoonlab.errors import PlatoonlabInputError, show_value

if TYPE_CHECKING:
    from platoonlab.scenarios import Scenario
    from platoonlab.simulation import SimulationResult

BUILTIN_KINDS = ("consensus", "acc", "path-cacc", "ploeg", "plexe-consensus", "flatbed")
"""The built-in ``[controller] kind`` values a scenario is compared with by default."""

__all__ = ["BUILTIN_KINDS", "ControllerComparison", "ControllerRun", "compare_controllers"]


@dataclass(frozen=True, eq=False)
class ControllerRun:
    """One controller on the scenario.

    Attributes
    ----------
    label : str
        ``"custom (my_law.py:ploeg_like)"``, ``"scenario (ploeg)"`` or the kind.
    kind : str
    result : SimulationResult
    exact_margin : float
        Exact constant-delay margin (s; ``inf``: the delay enters feed-forward only, or none).
    string_peak : float
        Peak string gain at the scenario's delay (nan where it does not apply).
    string_stable : bool or None
    """

    label: str
    kind: str
    result: SimulationResult
    exact_margin: float
    string_peak: float
    string_stable: bool | None

    def row(self) -> dict[str, Any]:
        """The comparison's numbers (SI units; an infinite margin as ``None``)."""
        m = self.result.metrics
        return {"controller": self.label, "kind": self.kind, "status": self.result.status,
                "max_abs_spacing_error": m.max_abs_spacing_error,
                "final_max_abs_spacing_error": m.final_max_abs_spacing_error,
                "min_gap": m.min_gap, "settling_time": m.settling_time,
                "max_abs_acceleration": m.max_abs_acceleration,
                "exact_margin": None if math.isinf(self.exact_margin) else self.exact_margin,
                "string_peak_gain": None if math.isnan(self.string_peak) else self.string_peak,
                "string_stable": self.string_stable}


@dataclass(frozen=True, eq=False)
class ControllerComparison:
    """What :func:`compare_controllers` returns: the scenario's own controller first."""

    scenario: Scenario
    runs: tuple[ControllerRun, ...]

    def rows(self) -> list[dict[str, Any]]:
        """One row per controller (:meth:`ControllerRun.row`)."""
        return [run.row() for run in self.runs]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the scenario's name and the rows."""
        return {"scenario": self.scenario.name, "controllers": self.rows()}

    def summary_lines(self) -> list[str]:
        """A table for the command line."""
        def number(value: Any, fmt: str) -> str:
            return "n/a" if value is None else format(value, fmt)

        lines = [f"{'controller':34s} {'status':10s} {'max|e| m':>9s} {'final|e| m':>10s} "
                 f"{'min gap m':>9s} {'margin s':>9s} {'string':>8s}"]
        for row in self.rows():
            margin = "inf" if row["exact_margin"] is None else f"{row['exact_margin']:.4g}"
            lines.append(f"{row['controller'][:34]:34s} {row['status']:10s} "
                         f"{row['max_abs_spacing_error']:9.3g} "
                         f"{row['final_max_abs_spacing_error']:10.3g} {row['min_gap']:9.3g} "
                         f"{margin:>9s} {number(row['string_peak_gain'], '.4g'):>8s}")
        return lines

    def plot(self, title: str | None = None) -> Any:
        """The overlay of max_i |spacing error|(t) of every controller
        (:func:`platoonlab.plotting.plot_error_overlay`)."""
        import numpy as np

        from platoonlab.plotting import plot_error_overlay

        series = [(run.label, run.result.time,
                   np.max(np.abs(run.result.spacing_error), axis=1)) for run in self.runs]
        return plot_error_overlay(series, title=title)


def _label(scenario: Scenario) -> str:
    c = scenario.controller
    if c.kind == "custom":
        return f"custom ({c.law.display})"  # type: ignore[union-attr]
    return f"scenario ({c.kind})"


def _run(scenario: Scenario, label: str) -> ControllerRun:
    from platoonlab.design import Candidate, Settings
    from platoonlab.simulation import simulate

    candidate = Candidate(scenario, Settings())
    margin = float(candidate.margin.tau)
    string = candidate.string
    applicable = bool(string.applicable)
    return ControllerRun(label, scenario.controller.kind, simulate(scenario), margin,
                         float(string.peak_gain) if applicable else math.nan,
                         None if not applicable or string.string_stable is None
                         else bool(string.string_stable))


def _kinds(scenario: Scenario, kinds: Sequence[str] | None) -> list[str]:
    """The kinds to compare with: each a built-in kind, given once (a repeated one would be a
    second, identical row)."""
    if kinds is None:
        return [k for k in BUILTIN_KINDS if k != scenario.controller.kind]
    chosen = require_iterable(kinds, "compare_controllers", "kinds", "controller kinds")
    unknown = [k for k in chosen if not isinstance(k, str) or k not in BUILTIN_KINDS]
    if unknown:
        raise PlatoonlabInputError(f"compare --with: {show_value(unknown[0])} is not a built-in "
                                   f"controller kind ({', '.join(BUILTIN_KINDS)})")
    repeated = first_repeated(chosen)
    if repeated is not None:
        raise PlatoonlabInputError(f"compare --with: {repeated!r} is given twice (each kind "
                                   "is one row)")
    return chosen


def compare_controllers(scenario: Scenario, kinds: Sequence[str] | None = None
                        ) -> ControllerComparison:
    """Simulate and certify ``scenario`` under its own controller and each of ``kinds``.

    Parameters
    ----------
    scenario : Scenario
    kinds : sequence of str, optional
        Built-in ``[controller] kind`` values (default :data:`BUILTIN_KINDS`, without the
        scenario's own kind), each with its default parameters.

    Returns
    -------
    ControllerComparison

    Raises
    ------
    PlatoonlabInputError
        For a kind that is not a built-in one, or one given twice (before any run);
        :class:`~platoonlab.errors.ArgumentError` if ``kinds`` is a bare string or not a
        list.
    """
    others = [_with_kind(scenario, kind) for kind in _kinds(scenario, kinds)]  # before any run
    runs = [_run(scenario, _label(scenario))]
    runs += [_run(other, label) for other, label in others]
    return ControllerComparison(scenario, tuple(runs))


def _with_kind(scenario: Scenario, kind: str) -> tuple[Scenario, str]:
    """``scenario`` with the built-in ``kind`` in its place, and its row's label. A kind with
    links of its own (or none: ACC reads its radar) never reads ``[topology]``, so it runs
    without the scenario's ``[[topology.schedule]]``, which a scenario of that kind refuses
    (its label says so)."""
    from platoonlab.controllers import CLASSIC_CONTROLLERS

    law = CLASSIC_CONTROLLERS.get(kind)
    if scenario.topology.schedule and law is not None and not law.follows_topology():
        return (scenario.replace(**{"controller.kind": kind, "topology.schedule": []}),
                f"{kind} (own links)")
    return scenario.replace(**{"controller.kind": kind}), kind
