"""``[actuator]``: limits and lag of the actuators (default: ideal, as in the seed), and whether
the brakes hold a stopped car (standstill)."""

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
    standstill : bool
        Whether cars stop: a vehicle whose speed falls to 0 stands, its brakes holding, until
        its drivetrain's acceleration turns positive (an event the integrators locate;
        ``docs/model.md``, "Standstill"). ``false``: the seed's model, in which the speed
        may turn negative (the paper's followers reverse after starting at rest). Applies to
        every vehicle, the leader included.
    """

    max_acceleration: float = INF
    max_deceleration: float = INF
    max_throttle_force: float = INF
    max_braking_force: float = INF
    lag: float = 0.0
    leader: bool = True
    standstill: bool = True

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
    """Read ``[actuator]``: limits > 0 (``inf``: none), ``lag`` s >= 0, ``leader`` and
    ``standstill`` (bool). With standstill, no vehicle may start at a negative speed.

    Every key is optional; an empty table is the ideal actuator with standstill.
    """
    d = ActuatorSpec()
    limits = {key: r.number(key, getattr(d, key), positive=True, infinite=True)
              for key in _LIMITS}
    standstill = r.boolean("standstill", d.standstill)
    if standstill:
        _check_no_reversing(r, ctx)
    return {"actuator": ActuatorSpec(lag=r.number("lag", d.lag, minimum=0.0),
                                     leader=r.boolean("leader", d.leader),
                                     standstill=standstill, **limits)}


def _check_no_reversing(r: Reader, ctx: ReadContext) -> None:
    """With standstill, cars do not reverse: every initial speed must be >= 0."""
    speeds = [ctx.fields["leader"].speed, *ctx.fields["followers"].speeds]
    negative = [i for i, v in enumerate(speeds) if v < 0.0]
    if negative:
        who = "the leader" if negative[0] == 0 else f"follower {negative[0]}"
        raise r.error("standstill", f"is true (cars stop, they do not reverse) but {who} "
                      f"starts at {speeds[negative[0]]:g} m/s < 0; set standstill = false "
                      "for the seed's model, in which speeds may be negative")


def write(s: Scenario) -> dict[str, Any] | None:
    """``[actuator]`` with the keys that differ from their defaults, or ``None`` for the ideal
    actuator with standstill."""
    spec = s.actuator
    default = ActuatorSpec()
    out = {k: getattr(spec, k) for k in (*_LIMITS, "lag", "leader", "standstill")
           if getattr(spec, k) != getattr(default, k)}
    return out or None
