"""``[nominal]``: the vehicle parameters the feedback linearisation believes (model mismatch).

Absent: the true ones. Present: each key on top of ``[vehicle]``; the spec is
:class:`~platoonlab.vehicles.VehicleParameters`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext
from platoonlab.scenarios._tables.vehicle import read_vehicle, vehicle_to_dict

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[nominal]`` (only when present)."""
    return {"nominal": read_vehicle(r, ctx.vehicle)}


def write(s: Scenario) -> dict[str, Any] | None:
    """``[nominal]``, or ``None`` when the linearisation knows the true parameters."""
    return None if s.nominal is None else vehicle_to_dict(s.nominal)
