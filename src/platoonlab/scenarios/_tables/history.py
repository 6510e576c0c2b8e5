"""``[history]``: the leader's state before t = 0 (what a delayed follower receives)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario

LEADER_HISTORIES = ("hold", "extrapolate")
"""Values of ``history.leader``: x_L(0) held, or x_L(0) + v_L θ."""


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[history]`` into ``leader_history``."""
    return {"leader_history": r.string("leader", "hold", choices=LEADER_HISTORIES)}


def write(s: Scenario) -> dict[str, Any]:
    """``[history]``."""
    return {"leader": s.leader_history}
