"""``[vehicle]``: the default vehicle (the leader's parameters and every follower's default).

The spec is :class:`~platoonlab.vehicles.VehicleParameters` (seed eq. 8; kg, m², N, m, s).
The same reader serves ``followers.vehicle[i]`` and ``[nominal]``, on top of another vehicle.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from platoonlab.errors import PlatoonlabInputError
from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext
from platoonlab.vehicles import EngineTimeConstant, VehicleParameters

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario

MAX_WIND_SPEED = 120.0
"""Largest ``wind_speed`` magnitude accepted, m/s: above the strongest surface gust ever
measured (113 m/s). A wind of 1e300 m/s would overflow the drag term (w²) to infinity."""

_BOUNDS: dict[str, dict[str, Any]] = {
    "mass": {"positive": True}, "frontal_area": {"minimum": 0.0},
    "drag_coefficient": {"minimum": 0.0}, "air_density": {"minimum": 0.0},
    "mechanical_drag": {"minimum": 0.0}, "length": {"positive": True},
    "grade": {"minimum": -0.5, "maximum": 0.5},
    "wind_speed": {"minimum": -MAX_WIND_SPEED, "maximum": MAX_WIND_SPEED},
}
"""The numeric keys of a vehicle table and their bounds."""


def read_vehicle(r: Reader, base: VehicleParameters) -> VehicleParameters:
    """Vehicle parameters from table ``r`` on top of ``base`` (each key optional).

    ``engine_time_constant`` is a number (s, > 0) or a table ``{speeds, values}`` over speed.
    """
    values = {key: r.number(key, getattr(base, key), **bounds) for key, bounds in _BOUNDS.items()}
    mu = base.engine_time_constant
    if isinstance(r.data.get("engine_time_constant"), dict):
        sub = r.table("engine_time_constant")
        speeds = sub.numbers("speeds", minimum=0.0)
        vals = sub.numbers("values", length=len(speeds))
        sub.finish()
        try:
            mu = EngineTimeConstant(speeds, vals)
        except PlatoonlabInputError as exc:
            raise sub.error("values", str(exc).split(": ", 1)[-1]) from None
    elif r.has("engine_time_constant"):
        mu = EngineTimeConstant.constant(r.number("engine_time_constant", positive=True))
    return VehicleParameters(engine_time_constant=mu, **values)


def vehicle_to_dict(p: VehicleParameters) -> dict[str, Any]:
    """A vehicle table (a constant engine time constant as a number)."""
    out: dict[str, Any] = {key: getattr(p, key) for key in _BOUNDS}
    mu = p.engine_time_constant
    out["engine_time_constant"] = (mu.values[0] if len(mu.values) == 1 else
                                   {"speeds": list(mu.speeds), "values": list(mu.values)})
    return out


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[vehicle]``."""
    return {"vehicle": read_vehicle(r, VehicleParameters())}


def write(s: Scenario) -> dict[str, Any]:
    """``[vehicle]`` with every key."""
    return vehicle_to_dict(s.vehicle)
