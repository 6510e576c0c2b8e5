"""What a design can optimise and require: measures of one scenario, and the objectives.

A :class:`Candidate` is one scenario of the search; its measures are computed on demand and
kept (one margin, one simulation per candidate, whatever needs them). Every stability
measure goes through the public stability API (:func:`~platoonlab.stability.scenario_margin`
and its siblings: the same code as ``platoonlab certify``), every simulated one through
:func:`~platoonlab.simulate` of the candidate scenario itself, so its manoeuvre, delay and
vehicles are those of the file. New controller kinds need only their certificate there.
The stability package (and its SDP solvers) is imported when a measure is first computed,
so that ``import platoonlab`` stays light.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

from platoonlab.errors import PlatoonlabInputError

if TYPE_CHECKING:
    from platoonlab.scenarios import Scenario
    from platoonlab.simulation import SimulationResult
    from platoonlab.stability import DelayMargin, StringStability

__all__ = ["MEASURES", "OBJECTIVES", "Candidate", "Measure", "Objective", "Settings"]


@dataclass(frozen=True)
class Settings:
    """How the measures that need settings are computed.

    Attributes
    ----------
    rate : float or None
        Rate bound h of the time-varying delay for ``tv_delay`` (dimensionless, ``0 <= h < 1``;
        ``None``: the scenario's own).
    criterion : str
        LMI criterion of ``tv_delay`` (:data:`platoonlab.stability.CRITERIA`).
    solver : str
        SDP solver of the LMIs.
    """

    rate: float | None = None
    criterion: str = "jensen"
    solver: str = "CLARABEL"


class Candidate:
    """One scenario of a design, with its measures computed once, when first asked for.

    Parameters
    ----------
    scenario : Scenario
    settings : Settings
    """

    def __init__(self, scenario: Scenario, settings: Settings) -> None:
        self.scenario = scenario
        self.settings = settings

    @property
    def classic(self) -> bool:
        """Whether the followers run a classic controller (certified by ``certify_classic``)."""
        return not self.scenario.controller.kind == "consensus"

    @cached_property
    def classic_loop(self) -> Any:
        """The classic law's linear closed loop (:func:`platoonlab.stability.classic_loop`)."""
        from platoonlab.stability import classic_loop

        return classic_loop(self.scenario)

    @cached_property
    def margin(self) -> DelayMargin:
        """Exact constant-delay margin (the certificate's; ``inf`` for a classic law whose
        delay enters feed-forward only)."""
        if self.classic:
            from platoonlab.stability import classic_margin

            return classic_margin(self.classic_loop)  # type: ignore[return-value]
        from platoonlab.stability import scenario_margin

        return scenario_margin(self.scenario)

    @cached_property
    def string(self) -> StringStability:
        """String stability at the scenario's delay (its maximum)."""
        if self.classic:
            return _classic_string(self)  # type: ignore[return-value]
        from platoonlab.stability import scenario_string_stability

        return scenario_string_stability(self.scenario, margin=self.margin)

    @cached_property
    def simulation(self) -> SimulationResult:
        """The scenario simulated as it is (its own manoeuvre, delay and duration)."""
        from platoonlab.simulation import simulate

        return simulate(self.scenario)


@dataclass(frozen=True)
class Measure:
    """A number (or yes/no) of a candidate.

    Attributes
    ----------
    name : str
    unit : str
        SI unit (``""``: dimensionless; yes/no measures are 1.0 or 0.0).
    compute : callable
        ``compute(candidate) -> float``.
    boolean : bool
        Yes/no measure.
    simulated : bool
        Needs a simulation of the candidate (costly).
    description : str
    """

    name: str
    unit: str
    compute: Callable[[Candidate], float]
    boolean: bool = False
    simulated: bool = False
    description: str = ""


def _string(c: Candidate) -> StringStability:
    if not c.string.applicable:
        raise PlatoonlabInputError(f"string stability: {c.string.note} (topology "
                                   f"{c.scenario.topology.kind!r})")
    return c.string


@dataclass(frozen=True)
class _ClassicString:
    """A classic law's string peak in the shape the design reads (as ``StringStability``)."""

    applicable: bool
    string_stable: bool | None
    peak_gain: float
    note: str
    peak_frequency: float = float("nan")


def _classic_string(c: Candidate) -> _ClassicString:
    """The law's string peak at the scenario's delay; ``None``/nan where the loop is not
    asymptotically stable at that delay (:func:`~platoonlab.stability._string.where_stable`)."""
    from platoonlab.stability import string_peak
    from platoonlab.stability._scenario_delay import delay_bounds
    from platoonlab.stability._string import where_stable

    tau = delay_bounds(c.scenario)[0]
    peak = string_peak(c.classic_loop, tau)
    verdict, gain, why = where_stable(c.margin, peak.stable, peak.peak, tau)
    return _ClassicString(True, verdict, float("nan") if gain is None else float(gain),
                          why or peak.note, float("nan") if why else peak.frequency)


def _decay_rate(c: Candidate) -> float:
    if c.classic:  # -max Re of the delay-free closed loop's roots: eig(A0 + A1(0))
        import numpy as np

        from platoonlab.stability._structure import components

        loop = c.classic_loop
        # per decoupled component: a cascade of identical vehicles is a Jordan block of the
        # whole matrix, whose eigenvalues lose digits (about eps^(1/k) for a block of k)
        comps = components(loop.A0, loop.delayed(0.0)[0], loop.m)
        return float(-max(np.max(np.linalg.eigvals(comp.A0 + comp.A1).real)
                          for comp in comps))
    from platoonlab.stability import scenario_decay_rate

    return scenario_decay_rate(c.scenario)


def _tv_delay(c: Candidate) -> float:
    if c.classic:
        raise PlatoonlabInputError("tv-delay: the LMI criteria cover the consensus law only "
                                   f"(controller.kind = {c.scenario.controller.kind!r})")
    from platoonlab.stability import scenario_tv_delay

    return scenario_tv_delay(c.scenario, c.settings.rate, c.settings.criterion, c.settings.solver)


def _metric(name: str) -> Callable[[Candidate], float]:
    def compute(c: Candidate) -> float:
        value = getattr(c.simulation.metrics, name)
        return math.inf if value is None else float(value)

    return compute


def _unit(name: str) -> str:
    """The unit of a measure in ASCII (``"m/s^2"``; ``""`` dimensionless), from
    :data:`platoonlab.quantities.QUANTITIES`."""
    from platoonlab.quantities import quantity

    return quantity(name).unit_ascii


def _measures() -> dict[str, Measure]:
    items = [
        Measure("delay_margin", _unit("delay_margin"), lambda c: float(c.margin.tau),
                description="exact constant-delay margin"),
        Measure("delay_free_stable", "", lambda c: float(c.margin.delay_free_stable), True,
                description="asymptotically stable without delay"),
        Measure("decay_rate", _unit("decay_rate"), _decay_rate,
                description="delay-free decay rate (-max Re of the closed-loop roots)"),
        Measure("tv_delay", _unit("tv_delay"), _tv_delay,
                description="largest time-varying delay certified by the LMI for the rate bound"),
        Measure("string_stable", "", lambda c: float(bool(_string(c).string_stable)), True,
                description="string stable at the scenario's delay (predecessor-type graphs)"),
        Measure("string_gain", _unit("string_gain"), lambda c: float(_string(c).peak_gain),
                description="peak string gain at the scenario's delay"),
        Measure("run_ok", "", lambda c: float(c.simulation.status == "ok"), True, True,
                description="the simulated run ends ok (no collision, no divergence)"),
    ]
    simulated = {"settling_time": "settling_time",
                 "peak_acceleration": "max_abs_acceleration",
                 "peak_jerk": "max_abs_jerk",
                 "min_gap": "min_gap",
                 "min_ttc": "min_ttc",
                 "max_spacing_error": "max_abs_spacing_error",
                 "final_spacing_error": "final_max_abs_spacing_error",
                 "string_amplification": "max_string_amplification",
                 "control_effort": "control_effort"}
    items += [Measure(name, _unit(field), _metric(field), simulated=True,
                      description=f"simulated: metrics.{field}")
              for name, field in simulated.items()]
    return {m.name: m for m in items}


MEASURES: dict[str, Measure] = _measures()
"""Every measure by name (what ``--constraint`` may name)."""


@dataclass(frozen=True)
class Objective:
    """What a design optimises.

    Attributes
    ----------
    name : str
        As given to ``--objective``.
    measure : str
        The measure (:data:`MEASURES`).
    maximise : bool
        Larger is better (else smaller).
    costly : bool
        One evaluation takes long (LMI bisection, simulation): a coarser search.
    description : str
    """

    name: str
    measure: str
    maximise: bool
    costly: bool = False
    description: str = ""

    def score(self, value: float) -> float:
        """Larger-is-better version of ``value`` (finite: ±1e12 at most)."""
        v = value if self.maximise else -value
        return -1e12 if math.isnan(v) else max(min(v, 1e12), -1e12)


OBJECTIVES: dict[str, Objective] = {o.name: o for o in (
    Objective("delay-margin", "delay_margin", True,
              description="maximise the exact constant-delay margin (s)"),
    Objective("tv-delay", "tv_delay", True, costly=True,
              description="maximise the time-varying delay certified by the LMI for --rate"),
    Objective("decay-rate", "decay_rate", True,
              description="maximise the delay-free decay rate (1/s), e.g. at --min-margin"),
    Objective("string-gain", "string_gain", False,
              description="minimise the peak string gain at the scenario's delay"),
    Objective("settling-time", "settling_time", False, costly=True,
              description="minimise the settling time of the scenario's own run (s)"),
)}
"""Every objective by name (``--objective``)."""


def measure_value(candidate: Candidate, name: str) -> float:
    """The measure ``name`` of ``candidate`` (a yes/no one as 1.0 or 0.0)."""
    return float(MEASURES[name].compute(candidate))


def describe(name: str) -> dict[str, Any]:
    """Unit and kind of a measure, for the JSON output."""
    m = MEASURES[name]
    return {"unit": m.unit, "boolean": m.boolean, "simulated": m.simulated}
