"""``[metrics]``: how results are scored."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[metrics]``: ``settling_tolerance`` m (> 0, default 0.1)."""
    return {"settling_tolerance": r.number("settling_tolerance", 0.1, positive=True)}


def write(s: Scenario) -> dict[str, Any]:
    """``[metrics]``."""
    return {"settling_tolerance": s.settling_tolerance}
