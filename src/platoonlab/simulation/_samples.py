"""The vehicle model's signals at the samples of a run, in one compiled pass over (time,
vehicle): the acceleration a = ξ − r(v) (eq. 8) and, for a run of the exactly linearised loop
in (x, v, a), its engine force ξ = a + r(v) and throttle α (eq. 10).

The formulas are the vehicle model's own (:func:`platoonlab.model.resistance`,
:func:`platoonlab.model.throttle_for_jerk`, written once in :mod:`platoonlab.model._vehicle`):
here they are only looped over the samples. In NumPy the same conversion costs a dozen
temporaries of the samples' size (1.6 ms of a 6,001-sample run of the seed's platoon, against
0.1 ms compiled).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from platoonlab import _jit_cache  # noqa: F401  (numba's cache stamped with dependencies)
from platoonlab.model._vehicle import resistance, throttle_for_jerk

FloatArray = npt.NDArray[np.float64]

PASS_OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy"}
"""numba options of the passes: cached, with NumPy's error model (a float division by zero
gives inf, as in NumPy: numba's default Python model checks every division for a
``ZeroDivisionError``, and a function that can raise is not inlined into its callers; measured
here: 2.5 ms against 0.09 ms for 6,001 × 5 samples)."""


@njit(**PASS_OPTIONS)
def _linearised_to_nonlinear(true, nominal, Y, U, alpha, accel):  # type: ignore[no-untyped-def]
    n = alpha.shape[1]
    for k in range(Y.shape[0]):
        for j in range(n):
            speed = Y[k, n + j]
            a = Y[k, 2 * n + j]
            accel[k, j] = a
            alpha[k, j] = throttle_for_jerk(nominal, j, speed, a, U[k, j])
            Y[k, 2 * n + j] = a + resistance(true, j, speed)


@njit(**PASS_OPTIONS)
def _engine_to_acceleration(true, Y, accel):  # type: ignore[no-untyped-def]
    n = accel.shape[1]
    for k in range(Y.shape[0]):
        for j in range(n):
            accel[k, j] = Y[k, 2 * n + j] - resistance(true, j, Y[k, n + j])


def linearised_signals(true: Any, nominal: Any, Y: FloatArray, U: FloatArray
                       ) -> tuple[FloatArray, FloatArray]:
    """Throttles α (N, eq. 10, under the ``nominal`` parameters) and accelerations a (m/s²) of
    samples ``Y`` of the linearised loop's states (x, v, a) with commands ``U`` (m/s³).

    ``Y`` is converted in place: its third block a becomes the engine force ξ = a + r(v)
    (eq. 8, the ``true`` parameters). ``true`` and ``nominal`` are
    :class:`~platoonlab.model.VehicleArrays`."""
    alpha = np.empty(U.shape, order="F")
    accel = np.empty(U.shape, order="F")
    if U.size:
        _linearised_to_nonlinear(true, nominal, Y, U, alpha, accel)
    return alpha, accel


def accelerations(true: Any, Y: FloatArray, n: int) -> FloatArray:
    """a = ξ − r(v) (m/s², eq. 8) of every vehicle at samples ``Y`` of the states (x, v, ξ),
    shape (time, ``n``)."""
    accel = np.empty((Y.shape[0], n), order="F")
    if accel.size:
        _engine_to_acceleration(true, Y, accel)
    return accel
