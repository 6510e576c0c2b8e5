"""``[followers]`` (required): the initial states of followers 1..n and their vehicles."""

from __future__ import annotations

import copy
import itertools
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeGuard

from platoonlab.errors import ScenarioChangeWarning, ScenarioError
from platoonlab.scenarios._budget import check_platoon_size
from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext, subtable
from platoonlab.scenarios._tables.vehicle import read_vehicle, vehicle_to_dict
from platoonlab.vehicles import VehicleParameters

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario


@dataclass(frozen=True)
class FollowersSpec:
    """Initial states of followers 1..n (follower 1 nearest the leader) and their vehicles.

    Positions in m, speeds in m/s, accelerations in m/s²; one vehicle per follower.
    """

    positions: tuple[float, ...]
    speeds: tuple[float, ...]
    accelerations: tuple[float, ...]
    vehicles: tuple[VehicleParameters, ...]

    @property
    def count(self) -> int:
        """Number of followers n."""
        return len(self.positions)


def _count(r: Reader) -> int:
    """n from ``positions`` or ``count`` (which must agree when both are given)."""
    count = r.integer("count", minimum=1) if r.has("count") else None
    if r.has("positions"):
        n = len(r.numbers("positions"))
        if count is not None and count != n:
            raise r.error("count", f"is {count} but positions has {n} entries")
    elif count is not None:
        n = count
    else:
        raise r.error("positions", "is required (or give count)")
    if n == 0:
        raise r.error("positions", "needs at least one follower")
    check_platoon_size(n, r.source, r.key("count" if r.has("count") else "positions"))
    return n


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[followers]``; without ``positions`` the followers start in their slots behind
    the leader (bumper-to-bumper gaps R + h v_i, vehicles of the default length)."""
    n = _count(r)
    ctx.followers_key = r.key("count" if r.has("count") else "positions")
    speeds = r.numbers("speeds", [0.0] * n, length=n)
    vehicle = ctx.vehicle
    if r.has("positions"):
        positions = r.numbers("positions")
    else:
        gap, headway = ctx.fields["spacing_gap"], ctx.fields["spacing_headway"]
        lead = ctx.fields["leader"].position
        ahead = itertools.accumulate(speeds)  # Σ_{k<=i} v_k, one pass (not O(n²))
        positions = tuple(lead - i * (gap + vehicle.length) - headway * total
                          for i, total in enumerate(ahead, start=1))
    accelerations = r.numbers("accelerations", [0.0] * n, length=n)
    overrides = r.raw("vehicle", [])
    if not isinstance(overrides, list) or len(overrides) not in (0, n):
        raise r.error("vehicle", f"must be a list of {n} tables (one per follower) or absent")
    vehicles = []
    for idx in range(n):
        if overrides:
            sub = Reader(r.source, overrides[idx], r.key(f"vehicle[{idx}]"))
            vehicles.append(read_vehicle(sub, vehicle))
            sub.finish()
        else:
            vehicles.append(vehicle)
    return {"followers": FollowersSpec(positions, speeds, accelerations, tuple(vehicles))}


def write(s: Scenario) -> dict[str, Any]:
    """``[followers]`` (``vehicle`` only when some follower differs from ``[vehicle]``)."""
    f = s.followers
    out: dict[str, Any] = {"positions": list(f.positions), "speeds": list(f.speeds),
                           "accelerations": list(f.accelerations)}
    base = vehicle_to_dict(s.vehicle)
    overrides = [{k: v for k, v in vehicle_to_dict(p).items() if v != base[k]}
                 for p in f.vehicles]
    if any(overrides):
        out["vehicle"] = overrides
    return out


def _slots(data: Mapping[str, Any], speeds: list[float]) -> list[float]:
    """The slot positions behind the leader (as :func:`read` lays them out) for ``speeds``."""
    spacing = subtable(data, "spacing") or {}
    lead = float((subtable(data, "leader") or {}).get("position", 0.0))
    length = float((subtable(data, "vehicle") or {}).get("length", 0.0))
    gap, headway = float(spacing.get("gap", 0.0)), float(spacing.get("headway", 0.0))
    ahead = itertools.accumulate(float(v) for v in speeds)
    return [lead - i * (gap + length) - headway * total
            for i, total in enumerate(ahead, start=1)]


def _uniform(values: Any) -> bool:
    return isinstance(values, list) and bool(values) and all(v == values[0] for v in values)


def _buildable(count: Any) -> TypeGuard[int]:
    """Whether ``count`` followers' lists may be made: a positive integer within the memory
    limit (a larger count is refused, naming the key, when the table is read; its lists are
    not built first)."""
    if isinstance(count, bool) or not isinstance(count, int) or count <= 0:
        return False
    try:
        check_platoon_size(count, "", "followers.count")
    except ScenarioError:
        return False
    return True


def prepare(data: dict[str, Any], dotted: Mapping[str, Any]) -> None:
    """Replace rules: a new ``count`` (or ``positions``) keeps the pattern of the per-follower
    lists not given anew where they have one — speeds, accelerations and vehicles all equal
    are given to every follower of the new count; positions in their slots stay in their
    slots — and drops the others (positions to the slots behind the leader, speeds and
    accelerations to 0, vehicles to ``[vehicle]``), with a :class:`ScenarioChangeWarning`
    naming what was reset."""
    followers = subtable(data, "followers")
    if followers is None or not ("followers.count" in dotted or "followers.positions" in dotted):
        return
    given = dotted.get("followers.positions")
    count = len(given) if isinstance(given, list) else dotted.get("followers.count")
    old_speeds = list(followers.get("speeds", []))
    reset = []
    for name in ("speeds", "accelerations", "vehicle", "positions"):
        if f"followers.{name}" in dotted or name not in followers:
            continue
        old = followers.pop(name)
        if name == "positions":
            if old != _slots(data, old_speeds):
                reset.append("positions (now the slots behind the leader)")
        elif _uniform(old) and _buildable(count):
            followers[name] = [copy.deepcopy(old[0]) for _ in range(count)]
        elif any(v != (0.0 if name != "vehicle" else {}) for v in old):
            reset.append(f"{name} (now {'[vehicle]' if name == 'vehicle' else '0'})")
    if reset:
        warnings.warn(ScenarioChangeWarning(
            f"a new followers.count reset what had no common value: {', '.join(reset)}; "
            "give them anew to keep them"), stacklevel=5)
