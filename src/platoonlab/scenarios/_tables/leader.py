"""``[leader]``: the leader's initial state and its jerk profile or speed manoeuvre."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables import leader_profile
from platoonlab.scenarios._tables._base import Fields, ReadContext
from platoonlab.scenarios._tables.leader_profile import SpeedProfileSpec

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario


@dataclass(frozen=True)
class LeaderSpec:
    """The leader: initial position (m), speed (m/s), acceleration (m/s²) and jerk profile.

    ``jerk_times`` (s) / ``jerk_values`` (m/s³): piecewise-constant jerk of the leader, zero
    before the first time (the seed's leader drives at constant speed: no entries).
    """

    position: float = 70.0
    speed: float = 20.0
    acceleration: float = 0.0
    jerk_times: tuple[float, ...] = ()
    jerk_values: tuple[float, ...] = ()
    profile: SpeedProfileSpec | None = None
    """A speed manoeuvre the leader tracks instead of the jerk profile (``[leader.profile]``)."""


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[leader]`` (and ``[leader.profile]``, whose files are found in ``ctx.base_dir``)."""
    leader = LeaderSpec(
        position=r.number("position", 70.0),
        speed=r.number("speed", 20.0),
        acceleration=r.number("acceleration", 0.0),
        jerk_times=r.numbers("jerk_times", []),
        jerk_values=r.numbers("jerk_values", []),
    )
    if len(leader.jerk_times) != len(leader.jerk_values):
        raise r.error("jerk_values", "must have as many entries as jerk_times")
    if any(b <= a for a, b in zip(leader.jerk_times, leader.jerk_times[1:], strict=False)):
        raise r.error("jerk_times", "must increase strictly")
    if r.has("profile"):
        profile = leader_profile.read_profile(r.table("profile"), leader.speed, ctx.base_dir)
        if leader.jerk_times:
            raise r.error("profile", "cannot be combined with a non-empty leader.jerk_times "
                                     "(the leader follows one or the other)")
        leader = LeaderSpec(leader.position, leader.speed, leader.acceleration, profile=profile)
    return {"leader": leader}


def write(s: Scenario) -> dict[str, Any]:
    """``[leader]`` (``profile`` only if there is one)."""
    leader = s.leader
    out: dict[str, Any] = {
        "position": leader.position, "speed": leader.speed, "acceleration": leader.acceleration,
        "jerk_times": list(leader.jerk_times), "jerk_values": list(leader.jerk_values),
    }
    if leader.profile is not None:
        out["profile"] = leader_profile.profile_to_dict(leader.profile)
    return out


def prepare(data: dict[str, Any], dotted: Mapping[str, Any]) -> None:
    """Replace rules of ``[leader.profile]``."""
    leader_profile.prepare(data, dotted)
