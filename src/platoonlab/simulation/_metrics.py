"""From raw integrator output to a :class:`SimulationResult`: derived signals, events, status.

Shared by every integrator, so they all report in the same way. :func:`finalize` computes what
the result holds when the run ends (the sampled signals, collisions, the status and its
reasons); the metrics (:mod:`platoonlab.simulation._run_metrics`, with the safety/comfort parts
in :mod:`platoonlab.simulation._safety`) and the energy and fuel estimate
(:mod:`platoonlab.simulation._energy`) are computed by the result on first access. Definitions
and sources are in ``docs/metrics.md``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from platoonlab.model._standstill import STOPPED
from platoonlab.simulation._problem import Problem
from platoonlab.simulation._result import (
    CollisionEvent,
    SimulationResult,
    SolverStats,
    StandstillEvent,
)
from platoonlab.simulation._run_metrics import row_max_abs
from platoonlab.simulation._samples import SampledSignals
from platoonlab.simulation._spacing import Spacing

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

GROWTH_RATE_THRESHOLD = 1e-3
"""Envelope growth (1/s) above which a run that did not blow up still counts as diverged
(when the envelope also grows in each of the 6 windows of the second half)."""
GROWTH_FLOOR = 1e-7
"""Position errors (m) below this are round-off, not a growing oscillation."""
GROWTH_MIN_DURATION = 20.0
"""Runs shorter than this (s) are classified by blow-up only: a transient can grow for seconds."""


def divergence_thresholds(problem: Problem) -> tuple[float, float]:
    """Blow-up thresholds on |position error| (m) and |speed error| (m/s)."""
    y0 = problem.y0
    n = problem.n_vehicles
    # the position error as the kernel measures it (with the time-headway term)
    position_error = spacing_of(problem).position_error(y0[None, :n], y0[None, n:2 * n])
    pos_err = np.abs(position_error[0])
    spd_err = np.abs(y0[n + 1:2 * n] - y0[n])
    return (max(1e3, 100.0 * float(pos_err.max(initial=0.0))),
            max(500.0, 100.0 * float(spd_err.max(initial=0.0))))


FOLLOWER_BLOCK = 512
"""Followers whose gaps or errors the status checks hold at a time: a run of 10,000
followers and 1,001 samples is checked without its 80 MB of gaps (the result derives them on
first access of ``gap``) and the 40 MB of position errors of its second half."""


def _blocks(n_followers: int) -> list[tuple[int, int]]:
    """(first, stop) of consecutive blocks of :data:`FOLLOWER_BLOCK` followers."""
    return [(a, min(a + FOLLOWER_BLOCK, n_followers))
            for a in range(0, n_followers, FOLLOWER_BLOCK)]


def _collisions(time: FloatArray, spacing: Spacing, pos: FloatArray
                ) -> tuple[CollisionEvent, ...]:
    """Every overlap (a run of samples with gap < 0) of every pair, in order of time; the
    gaps of the positions ``pos`` (time, vehicle) are formed a block of followers at a time."""
    events = []
    for first, stop in _blocks(pos.shape[1] - 1):
        gap = spacing.gap(pos, first, stop)
        negative = gap < 0
        for col in np.flatnonzero(negative.any(axis=0)):
            g = gap[:, col]
            edges = np.diff(negative[:, col].astype(np.int8), prepend=0, append=0)
            starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
            pair = first + int(col)
            for s, end in zip(starts, stops, strict=True):
                if s == 0:
                    t_hit = float(time[0])
                else:
                    g0, g1 = g[s - 1], g[s]
                    t_hit = float(time[s - 1] + (time[s] - time[s - 1]) * g0 / (g0 - g1))
                events.append(CollisionEvent(pair, pair + 1, t_hit, float(g[s:end].min())))
    return tuple(sorted(events, key=lambda e: e.time))


def _envelope(spacing: Spacing, position: FloatArray, speed: FloatArray) -> FloatArray:
    """max_i |position error| (m) + max_i |speed error| (m/s × 1 s): the size of the error,
    from samples of the positions and speeds (time, vehicle)."""
    worst_position, worst_speed = _worst_errors(spacing, position, speed)
    return worst_position + worst_speed


def _worst_errors(spacing: Spacing, position: FloatArray, speed: FloatArray
                  ) -> tuple[FloatArray, FloatArray]:
    """max_i |position error| (m) and max_i |speed error| against the leader (m/s) at each
    sample, a block of followers at a time (maxima are exact: the same as over all followers
    at once)."""
    worst_position = np.zeros(position.shape[0])
    worst_speed = np.zeros(position.shape[0])
    for first, stop in _blocks(position.shape[1] - 1):
        np.maximum(worst_position, row_max_abs(spacing.position_error(position, speed, first,
                                                                      stop)),
                   out=worst_position)
        np.maximum(worst_speed, row_max_abs(speed[:, first + 1:stop + 1] - speed[:, :1]),
                   out=worst_speed)
    return worst_position, worst_speed


def _window_peaks(time: FloatArray, envelope: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Window centres and peaks of the envelope over 6 consecutive windows of ``time`` (the
    second half of the run), split as ``np.array_split`` splits: the first ``size % 6`` windows
    one sample longer."""
    q, r = divmod(time.size, 6)
    sizes = np.array([q + 1] * r + [q] * (6 - r))
    starts = np.cumsum(sizes) - sizes
    centres = np.add.reduceat(time, starts) / sizes
    peaks = np.maximum.reduceat(envelope, starts)
    return centres, peaks


def _growth_rate(centres: FloatArray, peaks: FloatArray) -> float:
    """Least-squares slope of log(window peaks) (1/s): Σ (t − t̄)(y − ȳ) / Σ (t − t̄)²."""
    y = np.log(np.maximum(peaks, 1e-300))
    dt = centres - centres.mean()
    return float(np.dot(dt, y - y.mean()) / np.dot(dt, dt))


def _divergence(time: FloatArray, spacing: Spacing, position: FloatArray, speed: FloatArray
                ) -> tuple[float, str | None]:
    """Growth rate of the error envelope over the second half of the run (1/s; NaN with < 24
    samples) and, if it grows steadily, why the run counts as diverged (else ``None``)."""
    if time.size < 24:
        return float("nan"), None
    half = time.size // 2
    t = time[half:]
    worst_position, worst_speed = _worst_errors(spacing, position[half:], speed[half:])
    centres, peaks = _window_peaks(t, worst_position + worst_speed)
    growth = _growth_rate(centres, peaks)
    long_enough = time[-1] - time[0] >= GROWTH_MIN_DURATION
    # growing in every window of the second half: not a transient passing through
    sustained = bool(np.all(np.diff(peaks) >= 0)) and peaks[-1] > GROWTH_FLOOR
    if long_enough and sustained and growth > GROWTH_RATE_THRESHOLD and not _settling(
            centres, _window_peaks(t, worst_speed)[1]):
        return growth, f"error envelope growing at {growth:.3g} 1/s at the end of the run"
    return growth, None


def _settling(centres: FloatArray, speed_peaks: FloatArray) -> bool:
    """Whether the speed errors die out over the second half of the run (their window peaks
    fall at least at :data:`GROWTH_RATE_THRESHOLD`, and the last is the smallest): the
    position errors then approach a limit (each grows by at most the integral of a decaying
    speed error), a platoon settling onto gaps other than the policy's (a fallback law's, or
    the steady offset of delayed received states), not diverging."""
    if not np.all(speed_peaks > 0.0):
        return bool(speed_peaks[-1] == 0.0)
    decaying = _growth_rate(centres, speed_peaks) < -GROWTH_RATE_THRESHOLD
    return bool(decaying and speed_peaks[-1] <= speed_peaks.min())


def spacing_of(problem: Problem) -> Spacing:
    """The :class:`~platoonlab.simulation._spacing.Spacing` of ``problem``'s platoon: its
    vehicles' lengths, slot offsets and the scenario's spacing policy."""
    return Spacing(np.array([p.length for p in problem.vehicles]), problem.offsets,
                   problem.scenario.spacing_policy)


def _check_flags(problem: Problem, saturated: BoolArray | None, n_samples: int
                 ) -> BoolArray | None:
    """The (time, vehicle) flag array as bool, checked for its shape (``None`` stays ``None``)."""
    if saturated is None:
        return None
    n = problem.n_vehicles
    flags = np.asarray(saturated, dtype=bool)
    if flags.shape != (n_samples, n):
        raise ValueError(f"finalize: saturated has shape {flags.shape}, expected "
                         f"({n_samples}, {n}) (time, vehicle)")
    return flags


KERNEL_OK, KERNEL_BLOWUP, KERNEL_UNDERFLOW, KERNEL_MAXSTEPS, KERNEL_OVERFLOW = 0, 1, 2, 3, 4
"""Status codes of a run the integrator returned (the compiled kernel's ``STATUS_*`` 0–3;
4 is set by :mod:`~platoonlab.simulation._status` for a run stopped at its overflow limit)."""
KERNEL_FAILURES = {
    KERNEL_BLOWUP: ("diverged", "spacing or speed error beyond the blow-up threshold"),
    KERNEL_UNDERFLOW: ("step_underflow", "step size underflow: the solver's step fell below "
                       "1e-13 of the time"),
    KERNEL_MAXSTEPS: ("max_steps", "maximum number of steps reached: the solver ran out of "
                      "steps (a very small solver.max_step, or a very stiff loop)"),
    KERNEL_OVERFLOW: ("overflow", "errors beyond what double precision can carry"),
}
"""``(status, divergence_reason)`` of a run the integrator stopped, by its status code."""


def finalize(problem: Problem, time: FloatArray, Y: FloatArray, U: FloatArray,
             ALPHA: FloatArray, kernel_status: int, t_stop: float,
             stats: SolverStats, saturated: BoolArray | None = None, reason: str = "",
             standstill: tuple[BoolArray | None, FloatArray | None] = (None, None),
             known_stable: bool = False, linearised: bool = False) -> SimulationResult:
    """Build the result: signals, collisions and status (metrics and energy on demand).

    Parameters
    ----------
    problem : Problem
        The compiled scenario.
    time : ndarray, shape (N,)
        Sample times, s.
    Y : ndarray, shape (N, ≥ 3n)
        States ``[x (n), v (n), ξ (n), ...]`` at the samples (m, m/s, m/s²); further columns
        (an actuator-lag block, controller states) are ignored. ξ is read from
        ``Y[:, 2n:3n]``.
    U : ndarray, shape (N, n)
        Commands u (m/s³ for the consensus law; m/s² desired accelerations for baselines).
    ALPHA : ndarray, shape (N, n)
        Throttle α, N.
    kernel_status : int
        0 ok, 1 blow-up (``diverged``), 2 step-size underflow (``step_underflow``), 3 too many
        steps (``max_steps``), 4 past the overflow limit (``overflow``): see
        :data:`KERNEL_FAILURES` and :mod:`platoonlab.simulation._status`.
    t_stop : float
        Time the integrator stopped, s.
    stats : SolverStats
    saturated : ndarray of bool, shape (N, n), optional
        Whether vehicle j's actuator was at a limit at sample k. Its integral over time is
        reported per vehicle in ``metrics.saturation_time`` (trapezoidal rule on the 0/1 flag:
        each interval contributes half the sum of its end flags times its length). ``None``:
        zeros if the scenario's actuator has no limits, otherwise unknown (``None``).
    standstill : tuple, optional
        ``(stopped, switches)``: whether vehicle j stood (standstill, its brakes holding) at
        sample k, shape (N, n) — its acceleration is 0 there, whatever its drivetrain's state
        — and the located switches, rows (time s, vehicle, new mode). ``None``: not reported.
    known_stable : bool, optional
        The closed loop is linear and time-invariant with its rightmost characteristic root
        in Re s < 0 (:func:`platoonlab.simulation._status.loop_spectrum`): the root decides,
        so an error envelope still growing at the end of the run (a non-normal transient)
        does not make it ``diverged``; ``growth_rate`` still reports the fitted growth.
    linearised : bool, optional
        ``Y`` holds samples of the exactly linearised loop: its third block is the
        acceleration a (m/s²), not ξ, and the throttles follow from eq. (10) (``ALPHA`` is
        ignored).

    Returns
    -------
    SimulationResult
    """
    sc = problem.scenario
    n = problem.n_vehicles
    Y = np.asarray(Y, dtype=float)
    if Y.ndim != 2 or Y.shape[1] < 3 * n:
        raise ValueError(f"finalize: Y has shape {Y.shape}, expected (time, >= {3 * n})")
    flags = _check_flags(problem, saturated, Y.shape[0])
    stopped, switches = standstill
    if stopped is None or not stopped.any():
        stopped = None
    m = problem.model
    # (time, vehicle) arrays in Fortran order: each vehicle's samples together, so that NumPy
    # runs along time (the integrator records them so: no copy)
    samples = SampledSignals(np.asfortranarray(Y[:, :3 * n]),
                             np.asfortranarray(U, dtype=float),
                             None if linearised else np.asfortranarray(ALPHA, dtype=float),
                             m.vehicles, m.nominal, stopped)
    pos, spd = samples.states[:, :n], samples.states[:, n:2 * n]
    spacing = spacing_of(problem)
    collisions = _collisions(time, spacing, pos)
    growth, growing = _divergence(time, spacing, pos, spd)
    status = "ok"
    diverged_time: float | None = None
    if kernel_status != KERNEL_OK:
        status, default = KERNEL_FAILURES.get(kernel_status, ("diverged", "integrator failure"))
        if kernel_status == KERNEL_MAXSTEPS and 2 * stats.n_event_retakes > stats.n_rejected:
            default = standstill_stall(stats, switches)
        diverged_time = float(t_stop)
        reason = reason or default
    elif growing is not None and not known_stable:
        status = "diverged"
        diverged_time = float(time[-1])
        reason = growing
    elif collisions:
        reason = ""
        status = "collision"
    if sc.stop_on_collision and collisions:
        cut = int(np.searchsorted(time, collisions[0].time, side="right")) + 1
        time, pos, spd, samples = time[:cut], pos[:cut], spd[:cut], samples.rows(cut)
        if flags is not None:
            flags = flags[:cut]
        stopped = samples.stopped
        collisions = collisions[:1]
    return SimulationResult(
        scenario=sc, time=time, position=pos, speed=spd, command=samples.commands,
        status=status,  # type: ignore[arg-type]
        collisions=collisions, diverged_time=diverged_time, divergence_reason=reason,
        stats=stats, samples=samples, spacing=spacing, growth_rate=growth,
        vehicles=problem.vehicles, saturated=flags, stopped=stopped,
        standstill_events=_standstill_events(switches, time),
    )


def standstill_stall(stats: SolverStats, switches: FloatArray | None) -> str:
    """Why a run that ran out of steps did: most of its rejected steps were retaken to end at
    standstill switches (vehicles stopping and moving off again and again), not a step-size
    problem. Names the time span and the vehicles of the last switches."""
    text = (f"maximum number of steps reached locating standstill switches: "
            f"{stats.n_event_retakes:,} of the {stats.n_rejected:,} rejected steps were retaken "
            "to end at a vehicle's stop or start")
    if switches is not None and len(switches):
        last = switches[-200:]
        vehicles = sorted({int(j) for j in last[:, 1]})
        text += (f"; the last {len(last)} of {len(switches):,} switches between t = "
                 f"{last[0, 0]:.6g} and {last[-1, 0]:.6g} s, vehicles "
                 f"{', '.join(map(str, vehicles[:10]))}{' …' if len(vehicles) > 10 else ''}"
                 " (they stop and move off again at almost no speed)")
    return text + "; solver.max_step does not help here"


def _standstill_events(switches: FloatArray | None, time: FloatArray
                       ) -> tuple[StandstillEvent, ...]:
    """The integrator's standstill switches up to the last sample, as events."""
    if switches is None or not time.size:
        return ()
    return tuple(StandstillEvent(float(t), int(j), "stop" if int(m) == STOPPED else "start")
                 for t, j, m in switches if t <= time[-1])
