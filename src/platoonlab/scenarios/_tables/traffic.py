"""``[traffic]``: SUMO-driven vehicles around the platoon, and ``[[traffic.cut_in]]`` vehicles
that change lanes into it (``platoonlab sumo`` only: :func:`platoonlab.simulate` runs the
platoon alone and ignores the table, saying so)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario

CAR_FOLLOWING_MODELS = ("krauss", "idm")
"""Values of ``traffic.model`` (and a cut-in's ``model``): SUMO's Krauss or IDM."""


MAX_TRAFFIC_FLOW = 7200.0
"""Largest traffic flow, vehicles per hour per lane: one vehicle every 0.5 s, three times a
motorway lane's capacity (about 2,200 veh/h). A larger flow cannot enter the road; SUMO would
spend the run trying to insert the backlog."""

@dataclass(frozen=True)
class CutInSpec:
    """One ``[[traffic.cut_in]]`` entry: a SUMO vehicle that changes lanes into the platoon.

    Attributes
    ----------
    time : float
        When it changes lanes into the platoon's lane, s (it drives alongside the gap on the
        next lane for up to a second before).
    behind : int
        The platoon vehicle it enters behind (0 the leader): ``behind = 3`` puts it between
        followers 3 and 4. Some follower must be behind it (``behind`` < followers).
    gap_fraction : float
        Where in the gap it lands: the free space (gap minus its length) ahead of it as a
        fraction of the whole free space, in [0, 1] (0.5: the middle).
    model : str or None
        Its SUMO car-following model, ``"krauss"`` or ``"idm"`` (``None``: ``traffic.model``).
    length : float
        Its length, m.
    speed : float or None
        Its desired (maximum) speed after entering, m/s (``None``: ``traffic.speed``).
    """

    time: float
    behind: int
    gap_fraction: float = 0.5
    model: str | None = None
    length: float = 4.5
    speed: float | None = None


@dataclass(frozen=True)
class TrafficSpec:
    """SUMO-driven traffic around the platoon (``[traffic]``).

    Attributes
    ----------
    model : str
        SUMO car-following model of the traffic: ``"krauss"`` or ``"idm"``.
    flow : float
        Vehicles per hour per lane on every lane but the platoon's (Poisson arrivals from
        SUMO's seed), veh/h; 0: none.
    speed : float
        Desired speed of the traffic, m/s (each vehicle's is drawn around it, ±10 %).
    length : float
        Length of a traffic vehicle, m.
    cut_ins : tuple of CutInSpec
        Vehicles that change lanes into the platoon (``[[traffic.cut_in]]``), by time.
    """

    model: str = "krauss"
    flow: float = 0.0
    speed: float = 30.0
    length: float = 4.5
    cut_ins: tuple[CutInSpec, ...] = ()

    @property
    def active(self) -> bool:
        """Whether there is any traffic (a flow or a cut-in)."""
        return self.flow > 0.0 or bool(self.cut_ins)


_DEFAULT = TrafficSpec()


def _read_cut_in(r: Reader, traffic_model: str, n_followers: int, duration: float
                 ) -> CutInSpec:
    time = r.number("time", minimum=0.0, below=duration)
    behind = r.integer("behind", minimum=0)
    if behind >= n_followers:
        raise r.error("behind", f"must be < {n_followers} (the number of followers: some "
                                f"follower must be behind the vehicle), got {behind}")
    model = r.string("model", traffic_model, choices=CAR_FOLLOWING_MODELS)
    spec = CutInSpec(time, behind, r.number("gap_fraction", 0.5, minimum=0.0, maximum=1.0),
                     model if r.has("model") else None,
                     r.number("length", 4.5, positive=True),
                     r.optional_number("speed", positive=True))
    r.finish()
    return spec


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[traffic]``: ``model``, ``flow`` veh/h/lane in [0, :data:`MAX_TRAFFIC_FLOW`],
    ``speed`` m/s > 0, ``length`` m > 0, and the ``[[traffic.cut_in]]`` entries (time in
    [0, duration) s, increasing)."""
    model = r.string("model", _DEFAULT.model, choices=CAR_FOLLOWING_MODELS)
    flow = r.number("flow", _DEFAULT.flow, minimum=0.0, maximum=MAX_TRAFFIC_FLOW)
    speed = r.number("speed", _DEFAULT.speed, positive=True)
    length = r.number("length", _DEFAULT.length, positive=True)
    cut_ins: list[CutInSpec] = []
    for entry in r.tables("cut_in"):
        spec = _read_cut_in(entry, model, ctx.n_followers, ctx.duration)
        if cut_ins and spec.time < cut_ins[-1].time:
            raise entry.error("time", f"must be >= the previous cut-in's ({cut_ins[-1].time} "
                                      f"s): list the cut-ins by time, got {spec.time}")
        cut_ins.append(spec)
    return {"traffic": TrafficSpec(model, flow, speed, length, tuple(cut_ins))}


def write(s: Scenario) -> dict[str, Any] | None:
    """``[traffic]`` with the keys that differ from their defaults, or ``None`` for none."""
    t = s.traffic
    if t == _DEFAULT:
        return None
    out: dict[str, Any] = {k: getattr(t, k) for k in ("model", "flow", "speed", "length")
                           if getattr(t, k) != getattr(_DEFAULT, k)}
    if t.cut_ins:
        rows = []
        for c in t.cut_ins:
            row: dict[str, Any] = {"time": c.time, "behind": c.behind}
            if c.gap_fraction != 0.5:
                row["gap_fraction"] = c.gap_fraction
            if c.model is not None:
                row["model"] = c.model
            if c.length != 4.5:
                row["length"] = c.length
            if c.speed is not None:
                row["speed"] = c.speed
            rows.append(row)
        out["cut_in"] = rows
    return out
