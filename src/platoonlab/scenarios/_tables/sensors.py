"""``[sensors]``: Gaussian measurement noise on the transmitted states."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario

_KEYS = ("position_noise", "speed_noise", "acceleration_noise")


@dataclass(frozen=True)
class SensorSpec:
    """Gaussian measurement noise on the transmitted states (``[sensors]``), standard
    deviations in m, m/s and m/s². Drawn per packet from the scenario's seed; it needs
    ``[communication]`` (the continuous model of the seed has no samples to perturb)."""

    position_noise: float = 0.0
    speed_noise: float = 0.0
    acceleration_noise: float = 0.0

    @property
    def active(self) -> bool:
        """Whether any noise is non-zero."""
        return self.position_noise > 0 or self.speed_noise > 0 or self.acceleration_noise > 0


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[sensors]``: standard deviations >= 0; non-zero ones need ``[communication]``."""
    values = {key: r.number(key, 0.0, minimum=0.0) for key in _KEYS}
    r.finish()  # an unknown key first, then whether noise has packets to perturb
    if ctx.fields.get("communication") is None:
        for key in _KEYS:
            if values[key] > 0.0:
                raise r.error(key, "needs [communication] (noise is drawn per packet; the "
                                   "continuous model has no packets)")
    return {"sensors": SensorSpec(**values)}


def write(s: Scenario) -> dict[str, Any] | None:
    """``[sensors]``, or ``None`` for exact sensors."""
    if s.sensors == SensorSpec():
        return None
    return {key: getattr(s.sensors, key) for key in _KEYS}
