"""The samples of a run and the vehicle model's signals derived from them on request: the
acceleration a = ξ − r(v) and the engine force ξ = a + r(v) (eq. 8), the throttle α of the
exactly linearised loop (eq. 10).

The formulas are the vehicle model's own (:func:`platoonlab.model.resistance`,
:func:`platoonlab.model.throttle_for_jerk`, written once in :mod:`platoonlab.model._vehicle`):
here they are only looped over the samples, in one compiled pass per signal. Every (time,
vehicle) signal is held in Fortran order, each vehicle's samples together, as the integrator
records them: NumPy then works along time (an operation over a short inner axis of a few
vehicles is about ten times slower), and the pass reads and writes contiguous columns. A
signal is computed only when it is asked for: a large platoon's run does not pay for what it
does not read (10,000 followers × 1,001 samples: 80 MB per signal).

In NumPy the same conversion costs a dozen temporaries of the samples' size (1.6 ms of a
6,001-sample run of the seed's platoon, against 0.1 ms compiled).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from platoonlab import _jit_cache  # noqa: F401  (numba's cache stamped with dependencies)
from platoonlab.model._vehicle import resistance, throttle_for_jerk

FloatArray = npt.NDArray[np.float64]

PASS_OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy"}
"""numba options of the pass: cached, with NumPy's error model (a float division by zero
gives inf, as in NumPy: numba's default Python model checks every division for a
``ZeroDivisionError``, and a function that can raise is not inlined into its callers; measured
here: 2.5 ms against 0.09 ms for 6,001 × 5 samples)."""

ENGINE_FORCE, ACCELERATION, THROTTLE = range(3)
"""Which signal :func:`_vehicle_signal` computes."""


@njit(**PASS_OPTIONS)
def _vehicle_signal(true, nominal, Y, U, which, out):  # type: ignore[no-untyped-def]
    n = out.shape[1]
    for j in range(n):  # vehicle by vehicle: each one's samples are together (Fortran order)
        for k in range(out.shape[0]):
            speed = Y[k, n + j]
            third = Y[k, 2 * n + j]
            if which == ENGINE_FORCE:  # from a: ξ = a + r(v) (eq. 8)
                out[k, j] = third + resistance(true, j, speed)
            elif which == ACCELERATION:  # from ξ: a = ξ − r(v) (eq. 8)
                out[k, j] = third - resistance(true, j, speed)
            else:  # from a: the throttle α of eq. (10)
                out[k, j] = throttle_for_jerk(nominal, j, speed, third, U[k, j])


def read_only(*arrays: Any) -> None:
    """Make the NumPy arrays among ``arrays`` read-only (views only: their bases are left
    writable): a result's samples cannot be changed under the signals and metrics derived
    from them."""
    for array in arrays:
        if isinstance(array, np.ndarray):
            array.setflags(write=False)


@dataclass(frozen=True, eq=False)
class SampledSignals:
    """Every vehicle's samples as an integrator recorded them, and the vehicle model's signals
    derived from them on request (:class:`~platoonlab.simulation.SimulationResult` asks for
    each on first access).

    Parameters
    ----------
    states : ndarray, shape (time, 3n)
        Positions x (m), speeds v (m/s), and the accelerations a (m/s², the exactly linearised
        loop: ``inputs`` None) or the engine forces ξ (m/s², the vehicle model), in three
        blocks of n; Fortran order (each vehicle's samples together) for speed.
    commands : ndarray, shape (time, n)
        Commands u (m/s³).
    inputs : ndarray, shape (time, n), or None
        The throttles α (N) the vehicle model applied; None for the linearised loop, whose
        throttles follow from eq. (10).
    true, nominal : VehicleArrays
        The vehicles' true parameters (eq. 8) and those of the feedback linearisation
        (eq. 10).
    stopped : ndarray of bool, shape (time, n), or None
        Whether each vehicle stood (its acceleration is 0 there); None: none did.
    """

    states: FloatArray
    commands: FloatArray
    inputs: FloatArray | None
    true: Any
    nominal: Any
    stopped: npt.NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        read_only(self.states, self.commands, self.inputs, self.stopped)

    @property
    def n(self) -> int:
        """Vehicles."""
        return int(self.commands.shape[1])

    @property
    def linearised(self) -> bool:
        """Whether these are samples of the exactly linearised loop (third block a)."""
        return self.inputs is None

    def rows(self, stop: int) -> SampledSignals:
        """The first ``stop`` samples."""
        return SampledSignals(self.states[:stop], self.commands[:stop],
                              None if self.inputs is None else self.inputs[:stop], self.true,
                              self.nominal, None if self.stopped is None else self.stopped[:stop])

    def _block(self) -> FloatArray:
        n = self.n
        return self.states[:, 2 * n:3 * n]

    def _computed(self, which: int) -> FloatArray:
        out = np.empty(self.commands.shape, order="F")
        if out.size:
            _vehicle_signal(self.true, self.nominal, np.asfortranarray(self.states),
                            np.asfortranarray(self.commands), which, out)
        return out

    def engine_force(self) -> FloatArray:
        """ξ (m/s²): recorded, or a + r(v) (eq. 8) for the linearised loop."""
        return self._computed(ENGINE_FORCE) if self.linearised else self._block()

    def acceleration(self) -> FloatArray:
        """a (m/s²): recorded by the linearised loop, or ξ − r(v) (eq. 8); 0 where the vehicle
        stood."""
        a = self._block() if self.linearised else self._computed(ACCELERATION)
        if self.stopped is None:
            return a
        a = a.copy(order="F")
        a[self.stopped] = 0.0
        return a

    def throttle(self) -> FloatArray:
        """α (N): as applied, or eq. (10) for the linearised loop."""
        return self._computed(THROTTLE) if self.inputs is None else self.inputs
