"""``[actuator]``: limits and lag of the actuators (default: ideal, as in the seed)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario

INF = math.inf

_LIMITS = ("max_acceleration", "max_deceleration", "max_throttle_force", "max_braking_force")


@dataclass(frozen=True)
class ActuatorSpec:
    """Actuator limits and lag (``[actuator]``).

    Attributes
    ----------
    max_acceleration : float
        Largest acceleration the drive train is asked for, m/s² (``inf``: no limit).
    max_deceleration : float
        Largest deceleration, m/s², as a positive number: a ≥ −max_deceleration.
    max_throttle_force : float
        Upper limit of the engine/brake input α, N (``inf``: none).
    max_braking_force : float
        Lower limit of α is −max_braking_force, N (``inf``: none).
    lag : float
        Time constant of a first-order actuator lag between the commanded α and the force
        that drives the engine model (eq. 8), s; ``0`` for none.
    leader : bool
        Whether the limits and lag apply to the leader as well.
    """

    max_acceleration: float = INF
    max_deceleration: float = INF
    max_throttle_force: float = INF
    max_braking_force: float = INF
    lag: float = 0.0
    leader: bool = True

    @property
    def limited(self) -> bool:
        """Whether any limit is finite."""
        return any(math.isfinite(v) for v in (self.max_acceleration, self.max_deceleration,
                                               self.max_throttle_force, self.max_braking_force))

    @property
    def active(self) -> bool:
        """Whether the actuator differs from the seed's ideal one."""
        return self.limited or self.lag > 0.0


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[actuator]``: limits > 0 (``inf``: none), ``lag`` s >= 0, ``leader`` (bool).

    Every key is optional; an empty table is the ideal actuator.
    """
    d = ActuatorSpec()
    limits = {key: r.number(key, getattr(d, key), positive=True, infinite=True)
              for key in _LIMITS}
    return {"actuator": ActuatorSpec(lag=r.number("lag", d.lag, minimum=0.0),
                                     leader=r.boolean("leader", d.leader), **limits)}


def write(s: Scenario) -> dict[str, Any] | None:
    """``[actuator]`` (finite limits only), or ``None`` for the ideal actuator."""
    spec = s.actuator
    if spec == ActuatorSpec():
        return None
    out: dict[str, Any] = {k: getattr(spec, k) for k in _LIMITS if math.isfinite(getattr(spec, k))}
    out["lag"] = spec.lag
    out["leader"] = spec.leader
    return out
