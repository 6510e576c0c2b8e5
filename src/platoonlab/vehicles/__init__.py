"""Nonlinear longitudinal vehicle model (seed eqs. 7–9) and its exact feedback linearisation (eq. 10)."""

from platoonlab.vehicles._model import (
    GRAVITY,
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
