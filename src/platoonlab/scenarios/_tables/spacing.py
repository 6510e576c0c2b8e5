"""``[spacing]``: the desired gap R + h v_i (constant spacing, or a constant time headway).

The scenario holds it as ``spacing_gap`` (R, m) and ``spacing_headway`` (h, s; 0 for the
seed's constant spacing).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext, subtable

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario

SPACING_POLICIES = ("constant", "time-headway")
"""Values of ``spacing.policy``."""


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[spacing]``: ``gap`` R m (>= 0, default 20); ``headway`` h s, > 0 and required for
    ``policy = "time-headway"``, absent or 0 for ``"constant"`` (the default)."""
    policy = r.string("policy", "constant", choices=SPACING_POLICIES)
    gap = r.number("gap", 20.0, minimum=0.0)
    if policy == "time-headway":
        headway = r.number("headway", positive=True)
    else:
        headway = r.number("headway", 0.0, minimum=0.0)
        if headway != 0.0:
            raise r.error("headway", 'must be absent or 0 for policy = "constant" '
                                     '(use policy = "time-headway")')
    return {"spacing_gap": gap, "spacing_headway": headway}


def write(s: Scenario) -> dict[str, Any]:
    """``[spacing]`` (policy and headway only for the time-headway policy)."""
    if s.spacing_headway > 0.0:
        return {"policy": "time-headway", "gap": s.spacing_gap, "headway": s.spacing_headway}
    return {"gap": s.spacing_gap}


def prepare(data: dict[str, Any], dotted: Mapping[str, Any]) -> None:
    """Replace rules: ``spacing.headway`` alone selects the policy (time-headway for h > 0);
    ``spacing.policy = "constant"`` alone drops the headway."""
    spacing = subtable(data, "spacing")
    if spacing is None:
        return
    if "spacing.policy" not in dotted:
        headway = dotted.get("spacing.headway")
        if isinstance(headway, int | float) and not isinstance(headway, bool):
            spacing["policy"] = "time-headway" if headway > 0 else "constant"
    elif dotted["spacing.policy"] == "constant" and "spacing.headway" not in dotted:
        spacing.pop("headway", None)
