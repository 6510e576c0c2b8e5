"""``platoonlab.design``: choose scenario parameters that optimise a certified objective."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab._args import require_int, require_iterable, require_real
from platoonlab.design._measures import (
    MEASURES,
    OBJECTIVES,
    Candidate,
    Objective,
    Settings,
    measure_value,
)
from platoonlab.design._result import Binding, DesignResult, Evaluation
from platoonlab.design._search import Budget, search
from platoonlab.design._spec import Bound, Requirement, parse_constraint
from platoonlab.errors import ArgumentError, PlatoonlabInputError, show_value
from platoonlab.scenarios import Scenario, dotted_value, with_numbers
from platoonlab.scenarios._load import require_scenario

FloatArray = npt.NDArray[np.float64]

__all__ = ["design"]

_STABLE = Requirement("delay_free_stable", label="delay-free stability")
"""Every design must be stable without delay (its margin is 0 otherwise)."""


log = logging.getLogger("platoonlab.design")

MAX_GRID_POINTS = 20_000
"""Most points of the design's first grid (over all varied keys). A default grid larger than
this for many keys gets fewer points per key (at least 2); ``grid`` asking for more is
refused. At a few milliseconds per exact margin, 20,000 points take about a minute."""

MAX_SEED = 2**32 - 1
"""Largest ``seed`` (the differential evolution seeds NumPy's legacy generator with it)."""

PROGRESS_AFTER = 3.0
"""Seconds after which the search reports its progress at INFO (DEBUG before)."""
PROGRESS_EVERY = 10.0
"""Seconds between two progress lines."""

_INNER = 0.3819660112501051
"""Fraction of a range where a key is also tried before the search (not a whole number for
any integer range, so an integer key is refused up front)."""


class _Evaluator:
    """The search's problem: maps [0, 1]^d to the parameters, evaluates, keeps the history."""

    def __init__(self, base: Scenario, bounds: tuple[Bound, ...], objective: Objective,
                 requirements: tuple[Requirement, ...], settings: Settings) -> None:
        self.base, self.bounds, self.objective = base, bounds, objective
        self.requirements, self.settings = requirements, settings
        self.low = np.array([b.low for b in bounds])
        self.span = np.array([b.high - b.low for b in bounds])
        self.history: list[Evaluation] = []
        self._cache: dict[tuple[float, ...], Evaluation] = {}
        self.progress = _Progress(0)

    def keys(self) -> list[str]:
        return [b.key for b in self.bounds]

    def scenario(self, x: tuple[float, ...]) -> Scenario:
        return with_numbers(self.base, dict(zip((b.key for b in self.bounds), x, strict=True)),
                            source="--vary")

    def measure(self, candidate: Candidate) -> Evaluation:
        """The objective and requirements of one candidate (simulations only when the
        requirements that need none are met)."""
        values: list[float] = []
        short: list[float] = []
        for r in self.requirements:
            if any(short) and MEASURES[r.measure].simulated:
                v = math.nan
            else:
                v = measure_value(candidate, r.measure)
            values.append(v)
            short.append(r.shortfall(v))
        skip = any(short) and (MEASURES[self.objective.measure].simulated or self.objective.costly)
        value = math.nan if skip else measure_value(candidate, self.objective.measure)
        return Evaluation((), value, not any(short), float(sum(short)), tuple(values), "")

    def at(self, x: tuple[float, ...], stage: str) -> Evaluation:
        if x in self._cache:
            return self._cache[x]
        try:
            e = self.measure(Candidate(self.scenario(x), self.settings))
        except PlatoonlabInputError as exc:  # a combination of values the scenario refuses
            e = Evaluation((), math.nan, False, 1e6, (), "", str(exc))
        e = Evaluation(x, e.value, e.feasible, e.shortfall, e.measures, stage, e.note)
        self._cache[x] = e
        self.history.append(e)
        self.progress(len(self.history), stage)
        return e

    def point(self, u: FloatArray) -> tuple[float, ...]:
        x = self.low + np.clip(np.asarray(u, dtype=float), 0.0, 1.0) * self.span
        return tuple(float(v) for v in x)

    def rank(self, e: Evaluation) -> float:
        """Larger is better; every infeasible point ranks below every feasible one."""
        if e.feasible:
            return self.objective.score(e.value)
        return -2e12 - 1e6 * min(e.shortfall, 1e6)

    def cost(self, u: FloatArray, stage: str) -> float:
        return -self.rank(self.at(self.point(u), stage))

    def feasible(self, u: FloatArray, stage: str) -> bool:
        return self.at(self.point(u), stage).feasible


class _Progress:
    """Report the search's evaluations on the ``platoonlab.design`` logger: at DEBUG during
    the first :data:`PROGRESS_AFTER` seconds, then at INFO every :data:`PROGRESS_EVERY`."""

    def __init__(self, bound: int) -> None:
        self.bound = bound
        self.start = self.last = time.monotonic()

    def __call__(self, done: int, stage: str) -> None:
        now = time.monotonic()
        if now - self.start < PROGRESS_AFTER:
            if done % 100 == 0:
                log.debug("design: %d of at most %d evaluations (%s)", done, self.bound, stage)
            return
        if self.last > self.start and now - self.last < PROGRESS_EVERY:
            return
        self.last = now
        log.info("design: %d of at most %d evaluations (%s), %.0f s", done, self.bound,
                 stage, now - self.start)


def _range(key: str, value: Any) -> tuple[float, float]:
    """A ``vary`` entry's ``(low, high)``."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != 2:
        raise ArgumentError("design", f"vary[{key!r}]", "must be a (low, high) pair of "
                                                        f"numbers, got {show_value(value)}")
    return (require_real(value[0], "design", f"vary[{key!r}] low"),
            require_real(value[1], "design", f"vary[{key!r}] high"))


def _bounds(vary: Any) -> tuple[Bound, ...]:
    """The varied keys: a mapping of dotted key to ``(low, high)``, or :class:`Bound` objects
    (the CLI's ``--vary``, in the order given); a key given twice is refused."""
    if isinstance(vary, Mapping):
        items = []
        for key, value in vary.items():
            if not isinstance(key, str):
                raise ArgumentError("design", "vary", "keys must be dotted scenario keys "
                                                      f"(str), got {show_value(key)}")
            items.append(Bound(key, *_range(key, value)))
    else:
        items = require_iterable(vary, "design", "vary",
                                 "Bound objects, or a mapping {key: (low, high)}")
        if not all(isinstance(b, Bound) for b in items):
            raise ArgumentError("design", "vary", "must be a mapping {key: (low, high)} or "
                                                  f"Bound objects, got {show_value(vary)}")
    if not items:
        raise PlatoonlabInputError("--vary: give at least one KEY=LO:HI")
    seen: set[str] = set()
    for b in items:
        if b.key in seen:
            raise PlatoonlabInputError(f"--vary {b.key}: given twice (give each key once, "
                                       "with its whole range)")
        seen.add(b.key)
    return tuple(items)


def _requirements(constraints: Any, min_margin: Any) -> tuple[Requirement, ...]:
    def boolean(name: str) -> bool | None:
        return MEASURES[name].boolean if name in MEASURES else None

    reqs = [_STABLE]
    if min_margin is not None:
        margin = require_real(min_margin, "design", "min_margin")
        if margin < 0:
            raise PlatoonlabInputError(f"--min-margin: must be a number >= 0 s, got {margin}")
        reqs.append(Requirement("delay_margin", ">=", margin, f"--min-margin {margin:g}"))
    for c in require_iterable(constraints, "design", "constraints",
                              "requirements (str, e.g. 'string_stable', or Requirement)"):
        if not isinstance(c, str | Requirement):
            raise ArgumentError("design", "constraints", "entries must be requirements (str "
                                f"or Requirement), got {show_value(c)}")
        reqs.append(c if isinstance(c, Requirement) else parse_constraint(c, boolean))
    return tuple(reqs)


def _check_settings(rate: Any, criterion: Any, solver: Any, grid: Any, seed: Any) -> None:
    from platoonlab.stability import CRITERIA
    from platoonlab.stability._lmi import solver_refusal

    if rate is not None:
        value = require_real(rate, "design", "rate")
        if not 0.0 <= value < 1.0:
            raise PlatoonlabInputError(f"--rate: must be in [0, 1), got {value}")
    if criterion not in CRITERIA:
        raise PlatoonlabInputError(f"--criterion: must be one of {', '.join(CRITERIA)}; "
                                   f"got {show_value(criterion)}")
    refusal = solver_refusal(solver)
    if refusal is not None:
        raise PlatoonlabInputError(f"--solver: {refusal}")
    if grid is not None and require_int(grid, "design", "grid") < 3:
        raise PlatoonlabInputError(f"--grid: needs at least 3 points per parameter, got {grid}")
    if require_int(seed, "design", "seed") < 0 or seed > MAX_SEED:
        raise PlatoonlabInputError(f"--seed: must be an integer in 0 … {MAX_SEED} (a seed of "
                                   f"NumPy's generator), got {seed}")


def _budget(costly: bool, grid: int | None, d: int) -> Budget:
    """The search's budget for ``d`` keys: the default (smaller for a costly objective), with
    ``grid`` points per key if given; the first grid at most :data:`MAX_GRID_POINTS`."""
    budget = Budget.costly() if costly else Budget()
    if grid is None:
        if 2 ** d > MAX_GRID_POINTS:
            raise PlatoonlabInputError(
                f"--vary: {d} keys are too many to search (even 2 grid points per key give "
                f"{2 ** d:,} points, more than the limit of {MAX_GRID_POINTS:,})")
        return budget.within(d, MAX_GRID_POINTS)
    total = float(grid) ** d
    if total > MAX_GRID_POINTS:
        raise PlatoonlabInputError(
            f"--grid: {grid} points per key over {d} key{'s' if d > 1 else ''} is {total:,.0f} "
            f"grid points, more than the limit of {MAX_GRID_POINTS:,}")
    return Budget(grid, grid, budget.refine, budget.keep, budget.generations,
                  budget.population, budget.local)


def _check_base(ev: _Evaluator) -> Evaluation:
    """Validate the keys at both ends of their range and evaluate the scenario as given, so
    that bad input is reported (naming the flag) before any search."""
    for b in ev.bounds:  # the ends, and an inner value no integer key accepts
        for x in (b.low, b.high, b.low + _INNER * (b.high - b.low)):
            with_numbers(ev.base, {b.key: x}, source="--vary")
    cand = Candidate(ev.base, ev.settings)
    for r in ev.requirements:
        try:
            measure_value(cand, r.measure)
        except PlatoonlabInputError as exc:
            raise PlatoonlabInputError(f"--constraint {r.label}: {exc}") from None
    try:
        e = ev.measure(cand)
    except PlatoonlabInputError as exc:
        raise PlatoonlabInputError(f"--objective {ev.objective.name}: {exc}") from None
    data = ev.base.to_dict()
    current = tuple(float(v) if isinstance(v, int | float) else math.nan
                    for v in (dotted_value(data, b.key) for b in ev.bounds))
    return Evaluation(current, e.value, e.feasible, e.shortfall, e.measures, "baseline")


def _binding(ev: _Evaluator, best: Evaluation) -> Binding:
    """The requirement that fails most at the best point, and the best reached for it."""
    searched = [e for e in ev.history if len(e.measures) == len(ev.requirements)]
    k = int(np.argmax([ev.requirements[i].shortfall(v) for i, v in enumerate(best.measures)])
            ) if best.measures else 0
    r = ev.requirements[k]
    values = np.array([e.measures[k] for e in searched]) if searched else np.array([math.nan])
    finite = values[~np.isnan(values)]
    if r.op is None or finite.size == 0:
        top = float(finite.max()) if finite.size else math.nan
    else:
        top = float(finite.max() if r.op in (">=", ">") else finite.min())
    met = bool(finite.size and any(r.holds(float(v)) for v in finite))
    unit = "yes/no" if r.op is None else MEASURES[r.measure].unit
    return Binding(r.label, top, unit, met)


def design(scenario: Scenario | str | Path,
           vary: Mapping[str, tuple[float, float]] | Iterable[Bound],
           objective: str = "delay-margin", constraints: Iterable[str | Requirement] = (),
           min_margin: float | None = None, *, rate: float | None = None,
           criterion: str = "jensen", solver: str = "CLARABEL", grid: int | None = None,
           seed: int = 0, time_limit: float | None = None) -> DesignResult:
    """Choose the values of scenario keys that optimise a certified objective.

    Parameters
    ----------
    scenario : Scenario, str or Path
        The scenario to design (a built-in name or a TOML file is loaded).
    vary : Mapping or iterable of Bound
        Dotted key (any real-valued scenario key: ``"controller.beta"``,
        ``"controller.position_gain"``, ``"spacing.headway"``, ...) to its ``(low, high)``
        range, in the key's own SI unit; or :class:`~platoonlab.design.Bound` objects (the
        CLI's ``--vary``; a key given twice is refused). Every value is applied through the
        scenario's validation, as if written in the file.
    objective : str
        ``"delay-margin"`` (maximise the exact constant-delay margin, s), ``"tv-delay"``
        (maximise the time-varying delay the LMI certifies for the rate bound ``rate``, s),
        ``"decay-rate"`` (maximise the delay-free decay rate, 1/s), ``"string-gain"``
        (minimise the peak string gain at the scenario's delay) or ``"settling-time"``
        (minimise the settling time of the scenario's own run, s). See
        :data:`platoonlab.design.OBJECTIVES`.
    constraints : iterable of str or Requirement
        Requirements: ``"string_stable"``, ``"decay_rate>=0.2"``,
        ``"peak_acceleration<=2.5"`` (simulated), ... over
        :data:`platoonlab.design.MEASURES`.
    min_margin : float, optional
        The exact delay margin the design must reach, s.
    rate : float, optional
        Rate bound h of the time-varying delay (``0 <= h < 1``) for ``tv-delay``; default the
        scenario's own (0 for a constant delay).
    criterion : str
        LMI criterion for ``tv-delay`` (:data:`platoonlab.stability.CRITERIA`).
    solver : {"CLARABEL", "SCS", "MOSEK"}
        SDP solver for the LMIs and the certificate (installed; any other name is refused).
    grid : int, optional
        Grid points per parameter (default 401 for one parameter, 21 for several; 13 and 4
        for costly objectives or simulated requirements).
    seed : int
        Seed of the differential evolution (several parameters), 0 … 2**32 − 1.
    time_limit : float, optional
        Seconds the final re-certification's LMI stage may take (``design --time-limit``;
        default none): past it no new LMI is solved and every bound is the largest delay
        verified before.

    Returns
    -------
    DesignResult
        The best design found (the feasible one with the best objective, or, if none is
        feasible, the one closest to feasible, with the requirement that binds), its
        certificate and the search history.

    Raises
    ------
    PlatoonlabInputError
        On a bad key, range, objective, requirement or setting (one line naming the flag),
        or a first grid of more than :data:`MAX_GRID_POINTS` points.
    ArgumentError
        An argument of the wrong type (``vary=None``, ``grid="x"``), naming it.
    """
    start = time.perf_counter()
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise PlatoonlabInputError(f"--objective: must be one of {', '.join(OBJECTIVES)}; "
                                   f"got {show_value(objective)}")
    _check_settings(rate, criterion, solver, grid, seed)
    from platoonlab.stability._scenario_certificate import _time_limit

    time_limit = _time_limit(time_limit, "design")  # checked before the search, not after it
    bounds = _bounds(vary)
    obj = OBJECTIVES[objective]
    reqs = _requirements(constraints, min_margin)
    base = require_scenario(scenario, "design")
    # received-only delays have no factorised margin: the general method is slow per point
    costly = (obj.costly or any(MEASURES[r.measure].simulated for r in reqs)
              or base.delay.states != "all")
    budget = _budget(costly, grid, len(bounds))
    settings = Settings(None if rate is None else float(rate), criterion, solver)
    ev = _Evaluator(base, bounds, obj, reqs, settings)
    baseline = _check_base(ev)
    d = len(ev.bounds)
    ev.progress = _Progress(budget.evaluations(d))
    log.info("design of %s (%d followers): %s; at most %d evaluations", base.name,
             base.n_followers, ", ".join(f"{b.key} in [{b.low:g}, {b.high:g}]"
                                         for b in ev.bounds), budget.evaluations(d))
    method = search(ev, d, budget, int(seed))
    best = max(ev.history, key=ev.rank)
    designed = ev.scenario(best.parameters)
    from platoonlab.stability import certify

    cert = certify(designed, solver=solver, time_limit=time_limit)
    binding = None if best.feasible else _binding(ev, best)
    if binding is None and not _reached(obj, best.value):  # the best is no design at all
        binding = Binding(f"a finite {obj.name}", math.nan, "yes/no", False)
    return DesignResult(
        objective=obj.name, value=best.value,
        parameters=dict(zip(ev.keys(), best.parameters, strict=True)),
        feasible=binding is None, certificate=cert, scenario=designed,
        maximise=obj.maximise, unit=MEASURES[obj.measure].unit, bounds=ev.bounds,
        requirements=reqs, baseline=baseline, history=tuple(ev.history), binding=binding,
        method=method, runtime=time.perf_counter() - start)


def _reached(objective: Objective, value: float) -> bool:
    """Whether ``value`` is an objective some design reaches: not NaN, and not the infinity
    that is worst (a settling time of ``inf``: the run never settles; a margin of ``inf`` is
    the best there is)."""
    if math.isnan(value):
        return False
    return not math.isinf(value) or (value > 0) == objective.maximise

