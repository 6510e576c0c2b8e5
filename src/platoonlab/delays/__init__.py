"""Communication delays: constant (seed eq. 15) and time-varying τ(t) (eq. 33)."""

from platoonlab.delays._delay import (
    DELAY_KINDS,
    ConstantDelay,
    Delay,
    RandomDelay,
    SawtoothDelay,
    SineDelay,
    TableDelay,
)

__all__ = [
    "DELAY_KINDS",
    "ConstantDelay",
    "Delay",
    "RandomDelay",
    "SawtoothDelay",
    "SineDelay",
    "TableDelay",
]
