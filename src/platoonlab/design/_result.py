"""The result of a design: the optimum, its certificate, the search history; written to disk."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from platoonlab._io import atomic_path, json_safe, write_json
from platoonlab.design._spec import Bound, Requirement
from platoonlab.errors import ArgumentError, shorten

if TYPE_CHECKING:
    from platoonlab.scenarios import Scenario
    from platoonlab.stability import ScenarioCertificate

__all__ = ["Binding", "DesignResult", "Evaluation"]


def _finite(x: float) -> float | None:
    """A number for JSON: ``None`` for nan and ±inf."""
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class Evaluation:
    """One scenario the search evaluated.

    Attributes
    ----------
    parameters : tuple of float
        Values of the varied keys, in the order of the bounds (their own units).
    value : float
        The objective (its unit; nan if not computed).
    feasible : bool
        Every requirement met.
    shortfall : float
        Sum of the requirements' relative shortfalls (0 when feasible).
    measures : tuple of float
        Value of each requirement's measure, in the order of the requirements (nan: not
        computed because an earlier requirement failed and it needs a simulation).
    stage : str
        ``"baseline"`` (the scenario as given), ``"grid"``, ``"refine"``, ``"edge"``,
        ``"global"`` or ``"local"``.
    note : str
        Why the point could not be evaluated (a key combination the scenario refuses).
    """

    parameters: tuple[float, ...]
    value: float
    feasible: bool
    shortfall: float
    measures: tuple[float, ...]
    stage: str
    note: str = ""


@dataclass(frozen=True)
class Binding:
    """The requirement no design met, and the best the search reached for it.

    Attributes
    ----------
    requirement : str
        Its label (``"--min-margin 0.3"``).
    best : float
        Best value of its measure over the evaluated designs (1.0/0.0 for yes/no).
    unit : str
    met_somewhere : bool
        Some design met it (but not together with the other requirements).
    """

    requirement: str
    best: float
    unit: str
    met_somewhere: bool

    def message(self) -> str:
        """One line for the user."""
        if self.met_somewhere:
            return (f"{self.requirement} is met only where another requirement fails "
                    f"(best design: {self.requirement} not met)")
        if math.isnan(self.best) or self.unit == "yes/no":
            return f"{self.requirement} holds nowhere in the range"
        return f"{self.requirement} binds: best reached {self.best:.6g} {self.unit}".rstrip()


@dataclass(frozen=True)
class DesignResult:
    """The outcome of :func:`platoonlab.design`.

    Attributes
    ----------
    objective : str
        Its name (``"delay-margin"``).
    value : float
        The objective at the design (its unit, :attr:`unit`).
    parameters : Mapping
        Dotted key to its designed value (the key's unit); read-only.
    feasible : bool
        The design meets every requirement.
    certificate : ScenarioCertificate
        ``certify_scenario`` of the designed scenario (``certificate.exact_margin == value``
        for the delay-margin objective).
    scenario : Scenario
        The designed scenario.
    maximise : bool
        Whether the objective is maximised.
    unit : str
        SI unit of :attr:`value`.
    bounds : tuple of Bound
    requirements : tuple of Requirement
        The delay-free stability every design needs, then ``--min-margin`` and the
        constraints.
    baseline : Evaluation
        The scenario as given.
    history : tuple of Evaluation
        Every evaluation of the search, in order.
    binding : Binding or None
        For an infeasible design: the requirement that binds.
    method : str
        The search used.
    runtime : float
        Wall time, s.
    """

    objective: str
    value: float
    parameters: Mapping[str, float]
    feasible: bool
    certificate: ScenarioCertificate
    scenario: Scenario
    maximise: bool
    unit: str
    bounds: tuple[Bound, ...]
    requirements: tuple[Requirement, ...]
    baseline: Evaluation
    history: tuple[Evaluation, ...]
    binding: Binding | None
    method: str
    runtime: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameters", MappingProxyType(dict(self.parameters)))

    def __getstate__(self) -> dict[str, Any]:
        # a read-only mapping does not pickle: the designed values travel as a dict
        return {**self.__dict__, "parameters": dict(self.parameters)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state, parameters=MappingProxyType(dict(state["parameters"])))

    @property
    def keys(self) -> list[str]:
        """The varied keys, in order."""
        return [b.key for b in self.bounds]

    @property
    def objective_measure(self) -> str:
        """The measure the objective optimises (``"delay_margin"``; its quantity in
        :mod:`platoonlab.quantities` labels the figure)."""
        from platoonlab.design._measures import OBJECTIVES

        return OBJECTIVES[self.objective].measure

    def grid(self) -> list[Evaluation]:
        """The grid's evaluations (sorted by the first parameter)."""
        return sorted((e for e in self.history if e.stage == "grid"), key=lambda e: e.parameters)

    def delay_free_unstable(self) -> list[tuple[float, ...]]:
        """Grid points unstable without delay (margin 0: no delay is tolerated there)."""
        return [e.parameters for e in self.grid() if e.measures and e.measures[0] != 1.0]

    def _point(self, e: Evaluation) -> dict[str, Any]:
        return {"parameters": {k: _finite(v) for k, v in zip(self.keys, e.parameters,
                                                              strict=True)},
                "value": _finite(e.value), "feasible": e.feasible, "stage": e.stage}

    def to_dict(self, history: bool = True) -> dict[str, Any]:
        """JSON-ready mapping: the contract keys ``objective``, ``value``, ``parameters``,
        ``feasible``, ``certificate``, then the unit, the requirements, the baseline, the
        binding requirement, the search (method, evaluations, history) and the runtime."""
        base = self.baseline.value
        unstable = self.delay_free_unstable()
        out: dict[str, Any] = {
            "objective": self.objective, "value": _finite(self.value),
            "parameters": dict(self.parameters), "feasible": self.feasible,
            "certificate": json_safe(self.certificate.to_dict()),
            "unit": self.unit, "maximise": self.maximise,
            "bounds": {b.key: [b.low, b.high] for b in self.bounds},
            "requirements": [r.label for r in self.requirements],
            "binding": None if self.binding is None else {
                "requirement": self.binding.requirement, "best": _finite(self.binding.best),
                "message": self.binding.message()},
            "baseline": self._point(self.baseline),
            "improvement": _finite(self.value - base) if math.isfinite(base) else None,
            "delay_free_unstable_grid_points": len(unstable),
            "grid_points": len(self.grid()),
            "method": self.method, "n_evaluations": len(self.history),
            "runtime": self.runtime,
        }
        if history:
            out["history"] = [self._point(e) for e in self.history]
        return out

    def summary_lines(self) -> list[str]:
        """Human-readable lines for the CLI."""
        params = ", ".join(f"{k} = {v:.6g}" for k, v in self.parameters.items())
        head = "design" if self.feasible else "no feasible design; best reached"
        unit = f" {self.unit}" if self.unit else ""
        lines = [f"{head}: {params}",
                 f"{self.objective}: {self.value:.6g}{unit} (as given: "
                 f"{self.baseline.value:.6g}{unit})",
                 f"requirements: {', '.join(r.label for r in self.requirements)}",
                 f"search: {self.method}, {len(self.history)} evaluations, "
                 f"{self.runtime:.2f} s"]
        if self.binding is not None:
            lines.append(f"binding: {self.binding.message()}")
        lines += [f"certificate: {line}" for line in self.certificate.summary_lines()]
        return lines

    def plot(self, marks: dict[str, float] | None = None, title: str | None = None) -> Any:
        """The objective over the varied range (one parameter: a curve; two: a map; more:
        the search history), drawn by :mod:`platoonlab.plotting`; returns the figure
        (without a title unless ``title`` is given)."""
        from platoonlab import plotting
        from platoonlab._args import check_plot_options

        check_plot_options("DesignResult.plot", {"title": title})
        if marks is not None and not (
                isinstance(marks, dict) and all(isinstance(k, str) for k in marks)
                and all(isinstance(v, int | float) and not isinstance(v, bool)
                        for v in marks.values())):
            raise ArgumentError("DesignResult.plot", "marks", "must be a mapping of labels to "
                                f"numbers, or None, got {shorten(repr(marks), 60)}")
        return plotting.plot_design(self, marks=marks, title=title)

    def write(self, out_dir: str | Path, plot_format: str = "png", titles: bool = False
              ) -> list[Path]:
        """Write ``scenario.toml`` (the designed scenario, loadable by every command),
        ``certificate.json``, ``design.json`` and the figure ``objective.<plot_format>``
        (titled with ``titles``), each atomically. Returns the paths.

        Everything is checked before a file is written: ``out_dir`` (a directory, or absent
        and then created) must not hold a file of those names that platoonlab did not write
        there (:func:`~platoonlab._outdir.prepare_writes`: a file it wrote, unchanged, is
        replaced).

        Raises
        ------
        ArgumentError
            A ``plot_format`` not in png, pdf, svg; ``titles`` not a bool; ``out_dir`` not a
            directory, or holding a file of those names that platoonlab did not write.
        """
        from platoonlab import plotting
        from platoonlab._args import require_bool
        from platoonlab._outdir import prepare_writes
        from platoonlab.plotting._style import PLOT_FORMATS

        if plot_format not in PLOT_FORMATS:
            raise ArgumentError("DesignResult.write", "plot_format",
                                f"must be one of {', '.join(PLOT_FORMATS)}, got "
                                f"{shorten(repr(plot_format), 40)}")
        require_bool(titles, "DesignResult.write", "titles")
        names = ("scenario.toml", "certificate.json", "design.json", f"objective.{plot_format}")
        owned = prepare_writes(out_dir, names, "DesignResult.write")
        out = owned.directory
        toml = out / "scenario.toml"
        with atomic_path(toml) as tmp:
            tmp.write_text(self.scenario.to_toml(), encoding="utf-8")
        paths = [toml, write_json(out / "certificate.json",
                                  json_safe(self.certificate.to_dict())),
                 write_json(out / "design.json", self.to_dict())]
        title = plotting.design_title(self) if titles else None
        paths.append(plotting.save_figure(self.plot(title=title), out / "objective.png",
                                          plot_format=plot_format))
        for path in paths:
            owned.wrote(path)
        return paths
