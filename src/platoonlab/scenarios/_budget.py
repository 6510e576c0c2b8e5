"""What a run of a scenario will need, estimated before anything is allocated, and the limits.

A scenario can ask for more than any machine holds: a ``duration`` of 1e12 s sampled every
``solver.output_step``, 100,000 followers (dense n × n weights), a random delay redrawn every
microsecond over a long run. :func:`check_platoon_size` (when a scenario is read) and
:func:`check_run` (before a run is compiled) estimate the memory from the scenario's numbers
alone and refuse, naming the key that drives the estimate, the estimate and the limit, with a
:class:`~platoonlab.errors.ScenarioError` (exit code 2 on the command line).

The memory limit is :data:`DEFAULT_MEMORY_LIMIT` (4 GiB), or the environment variable
``PLATOONLAB_MAX_MEMORY`` (bytes, or a number with ``K``, ``M``, ``G`` or ``T``: ``16G``).
The step limit is the compiled kernels' own :data:`MAX_RUN_STEPS`; it is checked in advance
for the reference integrator, whose fixed step makes the count known, and for the compiled
kernels against the fewest steps ``solver.max_step`` allows (they choose their steps and stop
by themselves at that many).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

from platoonlab.errors import PlatoonlabInputError, ScenarioError

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario

DEFAULT_MEMORY_LIMIT = 4 * 2**30
"""Memory a run may be estimated to need, bytes (4 GiB), unless ``PLATOONLAB_MAX_MEMORY``."""

MEMORY_ENV = "PLATOONLAB_MAX_MEMORY"
"""Environment variable that sets the memory limit."""

MAX_RUN_STEPS = 5_000_000
"""Most integration steps of one run (the compiled kernels stop there: ``MAX_STEPS`` of
:mod:`platoonlab.simulation._problem`)."""

VEHICLE_BYTES = 512.0
"""Memory a scenario holds per follower while it is read and kept (its per-vehicle tuples of
Python floats and parameters), bytes."""

LINK_BYTES = 64.0
"""Memory a run holds per communication link (the topology's CSR, the link schedule's
sender, receiver and weight per segment, the workspace's column, the law's gain), bytes."""

RESULT_COPIES = 2
"""Copies of the sampled signals a run holds (the integrator's arrays and the result's)."""

_SUFFIXES = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def memory_limit() -> int:
    """The memory limit in bytes (``PLATOONLAB_MAX_MEMORY`` or :data:`DEFAULT_MEMORY_LIMIT`).

    Raises
    ------
    PlatoonlabInputError
        If the environment variable is set but is not a positive size.
    """
    text = os.environ.get(MEMORY_ENV, "").strip().upper().removesuffix("B")
    if not text:
        return DEFAULT_MEMORY_LIMIT
    suffix = text[-1] if text[-1] in _SUFFIXES else ""
    try:
        value = float(text[: len(text) - len(suffix)]) * _SUFFIXES[suffix]
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise PlatoonlabInputError(f"{MEMORY_ENV}: must be a size in bytes such as 8G, got "
                                   f"{os.environ[MEMORY_ENV][:80]!r}")
    return int(value)


def format_bytes(n: float) -> str:
    """``n`` bytes in binary units (``7.3 TiB``)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{n:.0f} B"
        n /= 1024
    raise AssertionError  # pragma: no cover


@dataclass(frozen=True)
class Need:
    """One part of what a run needs.

    Attributes
    ----------
    key : str
        The dotted key whose value drives it (named in a refusal).
    what : str
        How it is counted (``"1e+14 samples × 24 values"``).
    bytes : float
        Estimated memory, bytes.
    """

    key: str
    what: str
    bytes: float


def _samples_key(s: Scenario, step: float, step_key: str, default_step: float) -> str:
    """``duration`` or the sample-step key: whichever departs more from its default."""
    return "duration" if s.duration / 60.0 >= default_step / step else step_key


def _delay_need(s: Scenario) -> Need | None:
    """The table or breakpoints a time-varying delay is expanded into over the run."""
    kind, d, p = s.delay.kind, s.duration, dict(s.delay.params)
    if kind == "random":
        pieces = d / float(p["interval"]) + 1
        return Need("delay.interval", f"{pieces:.3g} drawn delay values", 3 * 8 * pieces)
    if kind == "sine":
        pieces = d * float(p["omega"]) / math.pi + 1
        return Need("delay.omega", f"{pieces:.3g} delay breakpoints", 6 * 16 * pieces)
    if kind == "sawtooth":
        pieces = d / float(p["period"]) + 1
        return Need("delay.period", f"{pieces:.3g} delay breakpoints", 6 * 16 * pieces)
    return None


def run_needs(s: Scenario, output_step: float | None = None,
              step_key: str = "solver.output_step") -> tuple[Need, ...]:
    """The parts of the memory a run of ``s`` needs, each estimated from the scenario alone.

    Parameters
    ----------
    s : Scenario
    output_step : float, optional
        Sample spacing of the run, s (default ``s.solver.output_step``).
    step_key : str
        The key that set ``output_step`` (a sweep's ``options.output_step``).

    Returns
    -------
    tuple of Need
        Sampled signals, the delay's expansion, communication beacons, link failures and the
        reference integrator's stored steps (those that apply).
    """
    n = s.n_followers
    step = s.solver.output_step if output_step is None else output_step
    samples = s.duration / step + 2
    values = RESULT_COPIES * (5 * (n + 1) + 3 * n + 1)  # per vehicle: x, v, ξ, u, α and flags
    needs = [Need(_samples_key(s, step, step_key, 0.01),
                  f"{samples:.3g} samples (duration {s.duration:.3g} s / {step_key} "
                  f"{step:.3g} s) × {values} values", 8.0 * samples * values)]
    delay = _delay_need(s)
    if delay is not None:
        needs.append(delay)
    links = topology_links(s.topology.kind, n)
    needs.append(Need("topology.kind", f"{links:.3g} links ({s.topology.kind}, {n} followers)",
                      LINK_BYTES * links * (1 + len(s.topology.schedule))))
    if s.communication is not None:
        beacons = s.duration / s.communication.period + 1
        needs.append(Need("communication.period", f"{beacons:.3g} beacons × {links} links",
                          8.0 * beacons * (5 * links + 4 * n)))
    failures = s.topology.failures
    if failures is not None and failures.rate > 0:
        events = failures.rate * s.duration * links
        needs.append(Need("topology.failures.rate", f"{events:.3g} expected link failures",
                          64.0 * events))
    if s.solver.method == "reference":
        steps = s.duration / s.solver.reference_step
        needs.append(Need("solver.reference_step", f"{steps:.3g} stored steps",
                          (8.0 * 5 * 4 * (n + 1) + 200.0) * steps))
    return tuple(needs)


@dataclass(frozen=True)
class StepsProblem:
    """A run that needs more steps than :data:`MAX_RUN_STEPS`.

    Attributes
    ----------
    key : str
        The key named: ``duration`` or the step key, whichever departs more from its
        default (a 60 s run at this step would fit: ``duration``).
    step_key : str
        ``solver.reference_step`` (the reference integrator's fixed step) or
        ``solver.max_step`` (the compiled kernels' largest step).
    step : float
        Its value, s.
    least : float
        The fewest steps the run takes (duration / step).
    """

    key: str
    step_key: str
    step: float
    least: float

    def reason(self, duration: float) -> str:
        """The refusal's reason (without file and key)."""
        fixed = self.step_key == "solver.reference_step"
        run = "a reference run takes" if fixed else "a run takes at least"
        return (f"{run} {self.least:.3g} steps (duration {duration:.3g} s / {self.step_key} "
                f"{self.step:.3g} s), more than the limit of {MAX_RUN_STEPS:,} steps a run "
                "may take")


def _steps_problem(s: Scenario) -> StepsProblem | None:
    """The problem, if a run needs more than :data:`MAX_RUN_STEPS` steps: a reference run
    takes duration / ``reference_step`` of them (its fixed step), a compiled one at least
    duration / ``max_step`` (it chooses its steps, none longer than that; at the limit it
    would stop with status ``max_steps``)."""
    reference = s.solver.method == "reference"
    step_key = "solver.reference_step" if reference else "solver.max_step"
    step = s.solver.reference_step if reference else s.solver.max_step
    least = s.duration / step
    if least <= MAX_RUN_STEPS:
        return None
    key = "duration" if s.duration > 60.0 * least / MAX_RUN_STEPS else step_key
    return StepsProblem(key, step_key, step, least)


def check_run(s: Scenario, output_step: float | None = None,
              step_key: str = "solver.output_step", source: str | None = None) -> None:
    """Refuse a run that would need more memory than the limit, or more steps than a run may
    take, before anything is allocated.

    Parameters
    ----------
    s : Scenario
    output_step : float, optional
        Sample spacing of the run, s (default ``s.solver.output_step``).
    step_key : str
        The key that set ``output_step``.
    source : str, optional
        File named in the message (default ``s.source``).

    Raises
    ------
    ScenarioError
        Naming the key of the largest part, the estimate of the whole and the limit.
    """
    where = s.source if source is None else source
    steps = _steps_problem(s)
    if steps is not None:
        raise ScenarioError(where, steps.key, steps.reason(s.duration))
    needs = run_needs(s, output_step, step_key)
    total = sum(n.bytes for n in needs)
    limit = memory_limit()
    if total > limit:
        worst = max(needs, key=lambda n: n.bytes)
        raise ScenarioError(where, worst.key,
                            f"a run needs an estimated {format_bytes(total)} ({worst.what}), "
                            f"more than the limit of {format_bytes(limit)} ({MEMORY_ENV})")


_LARGE_PLATOONS = contextvars.ContextVar("large_platoons", default=False)


@contextlib.contextmanager
def large_platoons() -> Iterator[None]:
    """Within this context a scenario is read whatever its topology's number of links (the
    followers' own memory, :data:`VEHICLE_BYTES` each, is still bounded): for the
    certificates of a builder topology, which need no dense n × n matrix (its closed-form
    spectrum, ``platoonlab certify``). A run still refuses it (:func:`check_platoon_size` is
    called again where the dense topology is built)."""
    token = _LARGE_PLATOONS.set(True)
    try:
        yield
    finally:
        _LARGE_PLATOONS.reset(token)


def reading_state() -> tuple[str | None, bool]:
    """What reading a scenario depends on besides its file.

    A table read under another state is read again
    (:func:`~platoonlab.scenarios._scenario.with_keys`).

    Returns
    -------
    tuple of (str or None, bool)
        The memory limit as set (``PLATOONLAB_MAX_MEMORY``, ``None`` if unset) and whether
        :func:`large_platoons` is in force.
    """
    return os.environ.get(MEMORY_ENV), _LARGE_PLATOONS.get()


def topology_links(kind: str, n: int) -> float:
    """Links (pins included) of the topology ``kind`` for ``n`` followers: n² for the complete
    graph and an explicit matrix (held dense in the file), about 2n–3n for the chain graphs."""
    per_follower = {"predecessor": 1, "predecessor-leader": 2, "bidirectional": 2,
                    "bidirectional-leader": 3, "two-predecessor": 2}
    if kind in per_follower:
        return float(per_follower[kind] * n)
    return float(n) * float(n)


def check_platoon_size(n: int, source: str, key: str, force: bool = False,
                       kind: str | None = None) -> None:
    """Refuse a platoon whose followers (and, with ``kind``, its topology's links) would
    exceed the memory limit.

    Parameters
    ----------
    n : int
        Number of followers.
    source, key : str
        File and key (``followers.count``) named in the message.
    force : bool
        Count the topology's links even within :func:`large_platoons` (which checks the
        followers alone: reading them holds :data:`VEHICLE_BYTES` each in any case).
    kind : str, optional
        The topology (``[topology] kind``): its links are counted too (the complete graph
        has n² of them; the chain graphs O(n): :func:`topology_links`).

    Raises
    ------
    ScenarioError
    """
    if _LARGE_PLATOONS.get() and not force:
        kind = None  # no dense topology is built: only the followers' own tuples count
    links = 0.0 if kind is None else topology_links(kind, n)
    need = VEHICLE_BYTES * float(n) + LINK_BYTES * links
    limit = memory_limit()
    if need > limit:
        what = f"{n} followers" + (f" and {links:.3g} links of the {kind} topology"
                                   if links else "")
        raise ScenarioError(source, key, f"{what} need an estimated {format_bytes(need)}, "
                                         f"more than the limit of {format_bytes(limit)} "
                                         f"({MEMORY_ENV})")


__all__ = ["DEFAULT_MEMORY_LIMIT", "MAX_RUN_STEPS", "Need", "check_platoon_size", "check_run",
           "format_bytes", "large_platoons", "memory_limit", "reading_state", "run_needs",
           "topology_links"]
