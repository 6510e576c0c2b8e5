"""``[controller]``: the consensus controller of the seed's eq. (13)/(14)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from platoonlab.model import ConsensusGains
from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario


@dataclass(frozen=True)
class ControllerSpec:
    """The consensus controller of eq. (13)/(14).

    Gains on position (1/s³ per m), speed and acceleration errors; the seed uses 1, 1, β.
    """

    kind: str = "consensus"
    position_gain: float = 1.0
    speed_gain: float = 1.0
    acceleration_gain: float = 1.5

    @property
    def beta(self) -> float:
        """The seed's β (the acceleration gain)."""
        return self.acceleration_gain

    @property
    def gains(self) -> ConsensusGains:
        """The gains (k_x, k_v, k_a) of eq. (13) as one typed object."""
        return ConsensusGains(self.position_gain, self.speed_gain, self.acceleration_gain)


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[controller]``: ``kind`` (``"consensus"``), ``beta`` and the two other gains (> 0)."""
    kind = r.string("kind", "consensus", choices=("consensus",))
    beta = r.number("beta", 1.5, positive=True)
    return {"controller": ControllerSpec(
        kind=kind,
        position_gain=r.number("position_gain", 1.0, positive=True),
        speed_gain=r.number("speed_gain", 1.0, positive=True),
        acceleration_gain=beta,
    )}


def write(s: Scenario) -> dict[str, Any]:
    """``[controller]`` with every key."""
    c = s.controller
    return {"kind": c.kind, "beta": c.acceleration_gain, "position_gain": c.position_gain,
            "speed_gain": c.speed_gain}
