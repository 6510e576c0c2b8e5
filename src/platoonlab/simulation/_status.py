"""How a run that crossed the blow-up threshold is classified: growth that persists, not size.

The integrators stop a run whose spacing or speed error crosses a blow-up threshold
(:func:`~platoonlab.simulation._metrics.divergence_thresholds`: 1 km / 500 m/s, or 100× the
initial errors), so an unstable run costs little. Size alone does not make a run diverge: a
stable but strongly non-normal platoon (a long predecessor chain, the two-predecessor graph)
can grow a transient of tens of metres and more before it decays. So a crossing is decided
here, after the kernel returned (the compiled loop only reports that the threshold was
crossed):

1. When the closed loop is linear with a constant delay and a fixed topology (the exactly
   linearised consensus loop, constant spacing), its rightmost characteristic root decides
   (:func:`platoonlab.stability.spectral_abscissa`, cross-checked with the exact delay
   margin), whatever the duration: ``Re s > 0`` — ``diverged`` at the crossing, as before;
   ``Re s < 0`` — the run is integrated to its end (the threshold raised as in 2) and is
   ``ok`` or ``collision`` even if a non-normal transient still rises at the end (the
   end-of-run growth test does not override the root; before, a stable two-predecessor
   platoon was ``diverged`` at 30 s and ``ok`` at 120 s). A run that did not cross the
   threshold but whose envelope still grows at its end is decided by the root the same way.
2. Otherwise the run is integrated again with the threshold raised to
   :data:`OVERFLOW_LIMIT` (beyond which products of the errors overflow double precision).
   If it now completes, its own samples decide: ``ok`` or ``collision``, or ``diverged`` (from
   the first crossing) when the end-of-run growth test of :mod:`~platoonlab.simulation._metrics`
   finds the error envelope still growing. If it reaches the limit,
   the run is ``diverged`` (from the first crossing) when the loop is not known to be stable
   and the error envelope grew over every window after the crossing; it is ``overflow`` when
   the loop is known to be asymptotically stable or the growth was not sustained: the numbers
   left the range floating point can represent, and the run says so instead of guessing.

A run the solver could not finish has its own status: ``max_steps`` (accepted plus rejected
steps reached :data:`~platoonlab.simulation._problem.MAX_STEPS`) or ``step_underflow`` (the
step shrank below 1e-13 of the time). ``docs/reliability.md`` ("## Statuses") lists them all.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from platoonlab.simulation._linear import linear_reason
from platoonlab.simulation._metrics import (
    KERNEL_BLOWUP,
    KERNEL_OK,
    KERNEL_OVERFLOW,
    _envelope,
    _window_peaks,
    _worst_errors,
    divergence_thresholds,
    finalize,
    spacing_of,
)
from platoonlab.simulation._problem import Problem
from platoonlab.simulation._result import SimulationResult, SolverStats

if TYPE_CHECKING:
    from platoonlab.stability._abscissa import SpectralAbscissa

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

OVERFLOW_LIMIT = 1e150
"""Position error (m) and speed error (m/s) at which a run is stopped for good: squares of
such numbers overflow double precision (about 1.8e308)."""
MIN_GROWTH_SAMPLES = 12
"""Samples after the first crossing needed to judge whether the growth persisted."""


@dataclass(frozen=True, eq=False)
class KernelRun:
    """What an integrator returns before the status is decided.

    Attributes
    ----------
    time : ndarray, shape (N,)
        Sample times, s.
    Y : ndarray, shape (N, >= 3n)
        States [x, v, ξ, ...] at the samples (m, m/s, m/s²).
    U, ALPHA : ndarray, shape (N, n)
        Commands u (m/s³) and throttles α (N).
    status : int
        Kernel code (``_metrics.KERNEL_FAILURES``; 0 ok).
    t_stop : float
        Time the integrator stopped, s.
    stats : SolverStats
    saturated : ndarray of bool or None
        Actuator-at-limit flags, shape (N, n).
    stopped : ndarray of bool or None
        Standstill flags, shape (N, n): the vehicle stands, its brakes holding.
    switches : ndarray or None
        The standstill switches, shape (k, 3): time (s), vehicle, new mode
        (:data:`platoonlab.model._platoon.STOPPED` or ``MOVING``).
    linearised : bool
        ``Y`` holds samples of the exactly linearised loop (x, v, a; ``ALPHA`` unused).
    """

    time: FloatArray
    Y: FloatArray
    U: FloatArray
    ALPHA: FloatArray
    status: int
    t_stop: float
    stats: SolverStats
    saturated: BoolArray | None = None
    stopped: BoolArray | None = None
    switches: FloatArray | None = None
    linearised: bool = False


def _finish(problem: Problem, run: KernelRun, status: int | None = None, reason: str = "",
            known_stable: bool = False) -> SimulationResult:
    return finalize(problem, run.time, run.Y, run.U, run.ALPHA,
                    run.status if status is None else status, run.t_stop, run.stats,
                    saturated=run.saturated, reason=reason,
                    standstill=(run.stopped, run.switches), known_stable=known_stable,
                    linearised=run.linearised)


SPECTRUM_MAX_FOLLOWERS = 400
"""Largest platoon whose run status consults the loop's rightmost root (one root search per
eigenvalue of H, and H dense: beyond, the status is decided by the error's growth alone)."""


def loop_spectrum(problem: Problem) -> SpectralAbscissa | None:
    """Rightmost characteristic root of the run's closed loop, when that loop is linear and
    time-invariant (exact feedback linearisation, constant delay, fixed topology; a custom law
    affine and independent of time) and has at most :data:`SPECTRUM_MAX_FOLLOWERS` followers;
    ``None`` otherwise. The seed's law with constant spacing per mode of H
    (:func:`~platoonlab.stability._abscissa.spectral_abscissa`), any other law from its
    linearised loop (:func:`~platoonlab.stability._abscissa.loop_abscissa`)."""
    # deferred: the stability package loads the SDP solvers, which a run rarely needs
    from platoonlab.stability._abscissa import loop_abscissa, spectral_abscissa
    from platoonlab.stability._scenario_delay import has_switching

    sc = problem.scenario
    if sc.n_followers > SPECTRUM_MAX_FOLLOWERS:  # a root search per eigenvalue of H: by growth
        return None
    if linear_reason(problem) is not None:
        return None
    if not problem.delay.is_constant or any(has_switching(sc)):
        return None
    tau = float(problem.delay.max_value)
    if sc.controller.kind == "consensus" and sc.spacing_headway == 0:
        c = sc.consensus_controller
        return spectral_abscissa(problem.topology.H, c.position_gain, c.speed_gain,
                                 c.acceleration_gain, tau, states=sc.delay.states)
    from platoonlab.stability._linearised import linear_loop

    if sc.controller.kind == "custom" and not _custom_law_lti(sc):
        return None
    return loop_abscissa(linear_loop(sc), tau)


def _custom_law_lti(scenario: Any) -> bool:
    """Whether a custom law is affine in its inputs and independent of time (its linearised
    loop is then the run's loop); a law that fails when probed is not (the run reports its
    own failure)."""
    from platoonlab.errors import ScenarioError
    from platoonlab.stability._custom_loop import custom_law_gains
    from platoonlab.stability._linearised import loop_model

    try:
        return bool(custom_law_gains(loop_model(scenario))[1].exact)
    except ScenarioError:
        return False


def _root(spectrum: SpectralAbscissa) -> str:
    return (f"the linear loop's rightmost characteristic root has Re s = "
            f"{spectrum.abscissa:.4g} 1/s")


def _grew_throughout(problem: Problem, run: KernelRun, t_cross: float) -> bool:
    """Whether the error envelope grew over each of 6 windows after ``t_cross`` (s) (or too few
    samples to tell, in which case the climb to the limit itself counts as growth)."""
    after = run.time >= t_cross
    if int(after.sum()) < MIN_GROWTH_SAMPLES:
        return True
    n = problem.n_vehicles
    pos, spd = run.Y[after, :n], run.Y[after, n:2 * n]
    envelope = _envelope(spacing_of(problem), pos, spd)
    _centres, peaks = _window_peaks(run.time[after], envelope)
    return bool(np.all(np.diff(peaks) > 0))


def _beyond_at_end(problem: Problem, run: KernelRun) -> bool:
    """Whether the run ends with its position or speed error still beyond the blow-up
    thresholds it crossed (not a transient that came back: a run too short for the
    end-of-run growth test, 8 s of a 400-car platoon ending at errors of 1e122 m, was
    "collision")."""
    if run.time.size == 0:
        return False
    n = problem.n_vehicles
    last = run.Y[-1:]
    position, speed = _worst_errors(spacing_of(problem), last[:, :n], last[:, n:2 * n])
    limit_position, limit_speed = divergence_thresholds(problem)
    return bool(position[0] > limit_position or speed[0] > limit_speed
                or not np.isfinite(position[0] + speed[0]))


def classify(problem: Problem, integrate: Callable[[tuple[float, float]], KernelRun]
             ) -> SimulationResult:
    """Run ``integrate`` (thresholds (m, m/s) → :class:`KernelRun`) and decide the status.

    Parameters
    ----------
    problem : Problem
    integrate : callable
        Integrates the whole run with the given blow-up thresholds on |position error| (m)
        and |speed error| (m/s).

    Returns
    -------
    SimulationResult
    """
    first = integrate(divergence_thresholds(problem))
    if first.status != KERNEL_BLOWUP:
        result = _finish(problem, first)
        if first.status == KERNEL_OK and result.status == "diverged":  # growing at the end
            spectrum = loop_spectrum(problem)
            if spectrum is not None and spectrum.stable is True:  # the root decides
                return _finish(problem, first, known_stable=True)
        return result
    spectrum = loop_spectrum(problem)
    if spectrum is not None and spectrum.stable is False:
        return _finish(problem, first, reason=f"spacing or speed error beyond the blow-up "
                       f"threshold; {_root(spectrum)} > 0")
    second = integrate((OVERFLOW_LIMIT, OVERFLOW_LIMIT))
    crossed = (f"the blow-up threshold was crossed at {first.t_stop:.6g} s and the run "
               "continued")
    if second.status == KERNEL_OK and spectrum is not None and spectrum.stable is True:
        # a linear time-invariant loop with its rightmost root in Re s < 0: the root decides,
        # whatever the duration (a non-normal transient may still rise at the end)
        return _finish(problem, second, known_stable=True)
    if second.status == KERNEL_OK:
        completed = _finish(problem, second)
        if completed.status == "diverged":
            why = f"still growing at the end of the run ({completed.divergence_reason})"
        elif _beyond_at_end(problem, second):
            why = "still beyond it at the end of the run"
        else:
            return completed
        # stopped at the crossing, as diverged runs are
        return _finish(problem, first, reason=f"spacing or speed error beyond the blow-up "
                                              f"threshold and {why}")
    if second.status != KERNEL_BLOWUP:
        return _finish(problem, second, reason=f"{crossed}; then the solver stopped")
    if spectrum is None or spectrum.stable is None:  # no verdict: persistence decides
        if not _grew_throughout(problem, second, first.t_stop):
            return _finish(problem, second, status=KERNEL_OVERFLOW, reason=(
                f"errors beyond {OVERFLOW_LIMIT:g} (m, m/s) at {second.t_stop:.6g} s "
                f"({crossed}); the growth was not sustained"))
        return _finish(problem, first, reason=(
            f"spacing or speed error beyond the blow-up threshold and still growing to "
            f"{OVERFLOW_LIMIT:g} at {second.t_stop:.6g} s"))
    return _finish(problem, second, status=KERNEL_OVERFLOW, reason=(
        f"errors beyond {OVERFLOW_LIMIT:g} (m, m/s) at {second.t_stop:.6g} s ({crossed}); "
        f"{_root(spectrum)} < 0: asymptotically stable, but the transient left the range of "
        "double precision"))
