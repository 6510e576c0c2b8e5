"""``[topology]``: who receives whom, with ``[[topology.schedule]]`` switches and
``[topology.failures]`` random link failures."""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from platoonlab.errors import PlatoonlabInputError
from platoonlab.scenarios._budget import check_platoon_size
from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext, reset_kind
from platoonlab.topology import TOPOLOGY_KINDS, Topology, build, from_matrix

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario

Matrix = tuple[tuple[float, ...], ...]

BUILD_CHECK_MAX = 2000
"""Followers up to which a builder topology is built when read (to check it)."""


KEEP_BUILT_MAX = 256
"""Followers up to which a built topology is kept for the next run that asks for it (a
sweep's points share their base's ``[topology]``: each run would build it again, about
0.5 ms for 4 followers). A :class:`~platoonlab.topology.Topology` is immutable."""


def _build(kind: str, adjacency: Matrix | None, pinning: tuple[float, ...] | None,
           n: int) -> Topology:
    """The topology ``kind`` (a builder name, or ``"matrix"``) for ``n`` followers (the same
    object again for the same arguments, up to :data:`KEEP_BUILT_MAX` followers)."""
    if n <= KEEP_BUILT_MAX:
        return _kept(kind, adjacency, pinning, n)
    return _make(kind, adjacency, pinning, n)


def _make(kind: str, adjacency: Matrix | None, pinning: tuple[float, ...] | None,
          n: int) -> Topology:
    if kind == "matrix":
        assert adjacency is not None and pinning is not None
        return from_matrix(adjacency, pinning)
    return build(kind, n)


_kept = functools.lru_cache(maxsize=32)(_make)


@dataclass(frozen=True)
class ScheduledTopology:
    """One entry of ``[[topology.schedule]]``: from ``time`` (s) on, the topology ``kind``
    (a builder name, or ``"matrix"`` with ``adjacency`` and ``pinning``)."""

    time: float
    kind: str
    adjacency: Matrix | None = None
    pinning: tuple[float, ...] | None = None


@dataclass(frozen=True)
class LinkFailureSpec:
    """Random link failures (``[topology.failures]``): every link of the topology (pinning
    links included) fails as a Poisson process of ``rate`` (1/s) and stays down for an
    exponential time of mean ``mean_duration`` (s). Drawn from the scenario's seed (or
    ``seed``)."""

    rate: float = 0.0
    mean_duration: float = 1.0
    seed: int | None = None


@dataclass(frozen=True)
class TopologySpec:
    """Which communication topology (a builder name, or an explicit matrix)."""

    kind: str = "complete"
    adjacency: Matrix | None = None
    pinning: tuple[float, ...] | None = None
    schedule: tuple[ScheduledTopology, ...] = ()
    """Switches to other topologies at given times (``[[topology.schedule]]``)."""
    failures: LinkFailureSpec | None = None
    """Random link failures (``[topology.failures]``)."""

    def build(self, n: int) -> Topology:
        """The :class:`~platoonlab.topology.Topology` for ``n`` followers (the one at t = 0)."""
        return _build(self.kind, self.adjacency, self.pinning, n)

    def timeline(self, n: int) -> tuple[tuple[float, Topology], ...]:
        """The scheduled topologies as (start time s, topology), the first at t = 0.

        Random link failures (``failures``) are not included: they are drawn per run.
        """
        out = [(0.0, self.build(n))]
        for entry in self.schedule:
            out.append((entry.time, _build(entry.kind, entry.adjacency, entry.pinning, n)))
        return tuple(out)


def read_choice(r: Reader, n: int) -> tuple[str, Matrix | None, tuple[float, ...] | None]:
    """``kind`` (and ``adjacency``/``pinning`` for ``"matrix"``, else ``None``) from
    ``[topology]`` or one ``[[topology.schedule]]`` entry ``r``, for ``n`` followers."""
    kind = r.string("kind", "complete", choices=TOPOLOGY_KINDS)
    if kind != "matrix":
        return kind, None, None
    adjacency = r.matrix("adjacency")
    pinning = r.numbers("pinning", length=n, minimum=0.0)
    if len(adjacency) != n or any(len(row) != n for row in adjacency):
        raise r.error("adjacency", f"must be {n}×{n} for {n} followers")
    return kind, adjacency, pinning


def check(r: Reader, kind: str, adjacency: Matrix | None, pinning: tuple[float, ...] | None,
          n: int) -> None:
    """Raise a :class:`ScenarioError` on ``kind`` (or ``adjacency``) if the topology does not
    build for ``n`` followers (e.g. a follower the leader cannot reach). A builder reaches
    every follower by construction: beyond :data:`BUILD_CHECK_MAX` followers (a platoon read
    for its certificates only, ``large_platoons``) its dense matrix is not built to check."""
    if kind != "matrix" and n > BUILD_CHECK_MAX:
        return
    try:
        _build(kind, adjacency, pinning, n)
    except PlatoonlabInputError as exc:
        raise r.error("kind" if kind != "matrix" else "adjacency",
                      str(exc).split(": ", 1)[-1]) from None


def read_schedule(r: Reader, n: int, duration: float) -> tuple[ScheduledTopology, ...]:
    """``[[topology.schedule]]`` of the ``topology`` table ``r``: switch times in
    (0, ``duration``) s, increasing strictly."""
    out: list[ScheduledTopology] = []
    previous = 0.0
    for entry in r.tables("schedule"):
        time = entry.number("time", positive=True)
        if time >= duration:
            raise entry.error("time", f"must be < duration ({duration} s), got {time}")
        if out and time <= previous:
            raise entry.error("time", f"must be > the previous switch time ({previous} s): "
                                      f"times increase strictly, got {time}")
        kind, adjacency, pinning = read_choice(entry, n)
        entry.finish()
        check(entry, kind, adjacency, pinning, n)
        out.append(ScheduledTopology(time, kind, adjacency, pinning))
        previous = time
    return tuple(out)


def read_failures(r: Reader) -> LinkFailureSpec:
    """``[topology.failures]``: ``rate`` 1/s (>= 0, required), ``mean_duration`` s (> 0,
    default 1) and an optional ``seed`` (integer >= 0; absent: the scenario's seed)."""
    spec = LinkFailureSpec(rate=r.number("rate", minimum=0.0),
                           mean_duration=r.number("mean_duration", LinkFailureSpec.mean_duration,
                                                  positive=True),
                           seed=r.optional_integer("seed", minimum=0))
    r.finish()
    return spec


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[topology]`` for the scenario's followers and duration."""
    n = ctx.n_followers
    kind, adjacency, pinning = read_choice(r, n)
    schedule = read_schedule(r, n, ctx.duration)
    for chosen in {kind, *(entry.kind for entry in schedule)}:  # the complete graph's n² links
        check_platoon_size(n, r.source, ctx.followers_key, kind=chosen)
    failures = read_failures(r.table("failures")) if r.has("failures") else None
    r.finish()  # an unknown key first, then whether the topology builds
    check(r, kind, adjacency, pinning, n)
    return {"topology": TopologySpec(kind, adjacency, pinning, schedule, failures)}


def _choice_to_dict(kind: str, adjacency: Matrix | None,
                    pinning: tuple[float, ...] | None) -> dict[str, Any]:
    out: dict[str, Any] = {"kind": kind}
    if kind == "matrix":
        out["adjacency"] = [list(row) for row in adjacency or ()]
        out["pinning"] = list(pinning or ())
    return out


def write(s: Scenario) -> dict[str, Any]:
    """``[topology]`` (``schedule`` and ``failures`` only when given)."""
    t = s.topology
    out = _choice_to_dict(t.kind, t.adjacency, t.pinning)
    if t.schedule:
        out["schedule"] = [{"time": e.time, **_choice_to_dict(e.kind, e.adjacency, e.pinning)}
                           for e in t.schedule]
    if t.failures is not None:
        f = t.failures
        out["failures"] = {"rate": f.rate, "mean_duration": f.mean_duration}
        if f.seed is not None:
            out["failures"]["seed"] = f.seed
    return out


def prepare(data: dict[str, Any], dotted: Mapping[str, Any]) -> None:
    """Replace rules: a new kind keeps ``schedule`` and ``failures`` only."""
    reset_kind(data, dotted, "topology", ("schedule", "failures"))
