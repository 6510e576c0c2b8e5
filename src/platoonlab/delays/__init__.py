"""Communication delays: constant (seed eq. 15) and time-varying τ(t) (eq. 33).

The one home of the delay: its forms, their validation, their ``[delay]`` parameters and the
codes of the compiled kernels (``CODE_*``).
"""

from platoonlab.delays._delay import (
    CODE_CONSTANT,
    CODE_SAWTOOTH,
    CODE_SINE,
    CODE_TABLE_LINEAR,
    CODE_TABLE_STEP,
    DELAY_FORMS,
    DELAY_KINDS,
    ConstantDelay,
    Delay,
    DelayError,
    DelayForm,
    RandomDelay,
    RandomDelayForm,
    SawtoothDelay,
    SineDelay,
    TableDelay,
)

__all__ = [
    "CODE_CONSTANT",
    "CODE_SAWTOOTH",
    "CODE_SINE",
    "CODE_TABLE_LINEAR",
    "CODE_TABLE_STEP",
    "DELAY_FORMS",
    "DELAY_KINDS",
    "ConstantDelay",
    "Delay",
    "DelayError",
    "DelayForm",
    "RandomDelay",
    "RandomDelayForm",
    "SawtoothDelay",
    "SineDelay",
    "TableDelay",
]
