"""Nonlinear longitudinal vehicle model (seed eqs. 7–9) and its exact feedback linearisation (eq. 10)."""

from platoonlab.model import GRAVITY
from platoonlab.vehicles._model import (
    EngineTimeConstant,
    VehicleParameters,
    acceleration,
    engine_rate,
    throttle_for_jerk,
)

__all__ = [
    "GRAVITY",
    "EngineTimeConstant",
    "VehicleParameters",
    "acceleration",
    "engine_rate",
    "throttle_for_jerk",
]
