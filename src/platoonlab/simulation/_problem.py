"""Compile a :class:`~platoonlab.scenarios.Scenario` into the flat arrays the integrators use."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab._args import got
from platoonlab.controllers import ClassicController, CustomLaw
from platoonlab.delays import Delay
from platoonlab.errors import ArgumentError, show_value
from platoonlab.model import (
    KIND_CODES,
    Actuators,
    ControlLaw,
    DelayCode,
    History,
    LeaderPlan,
    Links,
    NonlinearPlatoon,
    Packets,
    engine_time_constant,
    resistance,
)
from platoonlab.model._custom import law_of as custom_law_of
from platoonlab.scenarios import Scenario
from platoonlab.scenarios._budget import MAX_RUN_STEPS, check_run
from platoonlab.simulation._fallback import fallback_schedule
from platoonlab.simulation._links import LinkSchedule, link_schedule
from platoonlab.simulation._packets import PacketPlan, packet_plan
from platoonlab.topology import Topology
from platoonlab.vehicles import VehicleParameters
from platoonlab.vehicles._model import stack

FloatArray = npt.NDArray[np.float64]

MAX_STEPS = MAX_RUN_STEPS
"""Accepted plus rejected steps after which the compiled kernels stop (status: too many steps)."""

MAX_DISCONTINUITY_ORDER = 5
"""Breakpoints are tracked while the jumping derivative has order <= the method's order (5)."""


@dataclass(frozen=True, eq=False)
class Problem:
    """A scenario compiled for integration.

    Attributes
    ----------
    scenario : Scenario
    topology : Topology
    delay : Delay
    vehicles : tuple of VehicleParameters
        Vehicle 0 the leader, then followers 1..n (true parameters).
    nominal : tuple of VehicleParameters
        What each vehicle's feedback linearisation believes.
    breakpoints : ndarray
        Discontinuity points of the solution in (0, duration] up to order 5.
    model : NonlinearPlatoon
        The closed loop's parts as the integrators receive them (:mod:`platoonlab.model`).
    links : LinkSchedule
        Links and their weights over time (topology schedule, link failures).
    packets : PacketPlan or None
        The drawn communication of a run with ``[communication]``.
    law : callable or None
        The followers' control law function of a custom law
        (:func:`platoonlab.model._custom.custom_law`), passed to the integrators; None: the
        built-in law of the kind.
    """

    scenario: Scenario
    topology: Topology
    delay: Delay
    vehicles: tuple[VehicleParameters, ...]
    nominal: tuple[VehicleParameters, ...]
    breakpoints: FloatArray
    model: Any
    links: LinkSchedule
    packets: PacketPlan | None = None
    law: Any = None

    @property
    def offsets(self) -> FloatArray:
        """Slot offsets s_i (m), shape (n+1,): follower i's desired position is x_L − s_i, with
        s_i = Σ_{k<i} (R + L_k), which is |i − j|(R + L) for equal lengths (eq. 11)."""
        return self.model.law.offset  # type: ignore[no-any-return]

    @property
    def y0(self) -> FloatArray:
        """Initial state [x, v, ξ (, η)], shape (3(n+1),) (or 4(n+1) with actuator lag)."""
        return self.model.history.y0  # type: ignore[no-any-return]

    @property
    def n_vehicles(self) -> int:
        """Leader plus followers."""
        return len(self.vehicles)


def slot_offsets(gap: float, lengths: FloatArray) -> FloatArray:
    """Slot offsets s_i = Σ_{k<i} (R + L_k) (m) for vehicles 0..n, ``lengths`` in m."""
    return np.concatenate([[0.0], np.cumsum(gap + np.asarray(lengths)[:-1])])


def _first_crossings(delay: Delay, b: float, t_end: float) -> list[float]:
    """All t in (b, t_end] where t − τ(t) crosses b upwards (a discontinuity at b propagates)."""
    tau_max = delay.max_value
    if tau_max == 0.0:
        return []
    if delay.is_constant:  # t − τ = b at t = b + τ only
        return [b + tau_max] if b + tau_max <= t_end else []
    hi = min(t_end, b + tau_max * (1.0 + 1e-9) + 1e-12)
    if hi <= b:
        return []
    grid = np.linspace(b, hi, 257)
    g = grid - delay.value(grid) - b
    out = []
    for k in range(1, grid.size):
        if g[k - 1] < 0.0 <= g[k]:
            lo, up = grid[k - 1], grid[k]
            for _ in range(60):
                mid = 0.5 * (lo + up)
                if mid - delay.value(mid) - b < 0.0:
                    lo = mid
                else:
                    up = mid
            if up > b * (1 + 1e-12) + 1e-15:
                out.append(float(up))
    return out


def discontinuities(delay: Delay, t_end: float, extra: list[tuple[float, int]],
                    limit: int = 20000) -> FloatArray:
    """Breakpoints of the solution: t = 0, τ's own, ``extra`` ones, and their propagations.

    A discontinuity of order k at b (the k-th derivative of the state jumps) reappears with
    order k + 1 at every t where t − τ(t) = b. Points of order > 5 are dropped.
    """
    found: dict[float, tuple[float, int]] = {}  # rounded time -> (exact time, order)
    frontier: list[tuple[float, int]] = [(0.0, 1), *delay.breakpoints(t_end), *extra]
    while frontier and len(found) < limit:
        b, order = frontier.pop()
        if order > MAX_DISCONTINUITY_ORDER or b > t_end:
            continue
        key = round(b, 12)
        if key in found and found[key][1] <= order:
            continue
        # keep the exact value: a jump of τ at 1.2000000000000002 must not be moved to 1.2
        found[key] = (b, order)
        for t in _first_crossings(delay, b, t_end):
            frontier.append((t, order + 1))
    return np.array(sorted(t for t, _order in found.values() if 0.0 < t <= t_end))


def _actuators(scenario: Scenario, n: int) -> Actuators:
    """Per-vehicle limits (inf: none) and lags of the actuators."""
    act = scenario.actuator
    applies = np.ones(n, dtype=bool)
    applies[0] = act.leader

    def per_vehicle(value: float, none: float) -> FloatArray:
        return np.where(applies, value, none).astype(float)

    lag = per_vehicle(act.lag, 0.0)
    return Actuators(max_force=per_vehicle(act.max_throttle_force, np.inf),
                     max_brake=per_vehicle(act.max_braking_force, np.inf),
                     max_acc=per_vehicle(act.max_acceleration, np.inf),
                     max_dec=per_vehicle(act.max_deceleration, np.inf),
                     has_lag=bool(np.any(lag > 0.0)), lag=lag)


def _leader_plan(scenario: Scenario) -> tuple[LeaderPlan, list[float]]:
    """The leader's command for the kernel, and its corner times (s)."""
    leader = scenario.leader
    jerk = (np.asarray(leader.jerk_times, dtype=float),
            np.asarray(leader.jerk_values, dtype=float))
    profile = leader.profile
    if profile is None:
        return LeaderPlan(*jerk, False, np.zeros(1), np.zeros(1), 0.0, 0.0, 0.0, 0.0, 0.0), []
    ref = profile.reference(leader.speed)
    return (LeaderPlan(*jerk, True, np.asarray(ref.times, float), np.asarray(ref.speeds, float),
                       float(ref.amplitude), float(ref.omega), float(ref.start),
                       float(profile.speed_gain), float(profile.acceleration_gain)),
            [float(t) for t in ref.corners])


def _packets(plan: PacketPlan | None, n: int, compensate: bool) -> Packets:
    """The drawn communication for the kernel (empty arrays without ``[communication]``)."""
    if plan is None:
        empty_i = np.zeros(0, dtype=np.int64)
        return Packets(False, False, empty_i, np.zeros((n, 0)), np.zeros((n, 0, 3)),
                       np.zeros(0), empty_i, empty_i, empty_i)
    return Packets(True, compensate, plan.link_sender, plan.send_times, plan.noise,
                   plan.arrival, plan.link, plan.sender, plan.beacon)


def kernel_array(values: Any) -> FloatArray:
    """``values`` as a new writable, C-contiguous float64 array, as every array of the model
    records is: numba gives a read-only (or strided) array another type, and each distinct
    record type compiles the integrator once more (minutes on a cold cache)."""
    return np.array(values, dtype=np.float64, order="C")


def delay_code(delay: Delay, own_delayed: bool, sampled: bool) -> DelayCode:
    """τ(t) for the kernel; nothing is read back from the history with sampled communication.
    The table's arrays are copied: a :class:`~platoonlab.delays.TableDelay` holds read-only
    ones (:func:`kernel_array`)."""
    kind, par, times, values = delay.kernel_code()
    return DelayCode(int(kind), kernel_array(par), kernel_array(times), kernel_array(values),
                     0.0 if sampled else float(delay.max_value), own_delayed)


def control_law(scenario: Scenario, offsets: FloatArray, nominal: Any, links: LinkSchedule,
                y0: FloatArray, fallback: tuple[Any, FloatArray]) -> ControlLaw:
    """The followers' law for the kernel: its kind and parameters, the slot offsets (m), the
    index of its controller states in ``y0`` (appended by :func:`controller_states`) and the
    ``fallback`` schedule (indptr, toggle times s: :func:`fallback_schedule`)."""
    n = offsets.size
    c = scenario.controller
    lengths = np.array([p.length for p in (scenario.vehicle, *scenario.followers.vehicles)])
    v0 = np.array([scenario.leader.speed, *scenario.followers.speeds])
    given = getattr(c, "lag", None)
    lag = (np.full(n, float(given)) if given is not None else
           np.asarray(engine_time_constant(nominal, np.arange(n), v0), dtype=float))
    policy = scenario.spacing_policy
    fb = scenario.fallback
    fallback_gains = (np.zeros(0) if fb is None else
                      np.array([fb.time_headway, fb.spacing_gain, policy.standstill]))
    indptr, times = fallback
    if not isinstance(c, ClassicController):
        position, speed, accel = (np.full(n, g) for g in c.gains.as_tuple())
        return ControlLaw(KIND_CODES["consensus"], position, speed, accel, offsets,
                          float(scenario.spacing_headway), np.zeros(1), 0.0, lengths,
                          lag, np.ones(links.indices.size), -1, fallback_gains, indptr, times)
    ones = np.ones(n)
    return ControlLaw(KIND_CODES[c.kind], ones, ones, ones, offsets, policy.own_headway,
                      np.asarray(c.law_gains(), float).reshape(-1), float(policy.standstill),
                      lengths, lag, c.link_gains(links.receivers, links.indices),
                      y0.size if c.has_state else -1, fallback_gains, indptr, times)


def controller_states(scenario: Scenario, accelerations: FloatArray) -> FloatArray:
    """Initial controller states (appended to the state vector): for a law with states
    (Ploeg's u_i, the leader's commanded acceleration) the vehicles' accelerations (m/s²)."""
    c = scenario.controller
    if isinstance(c, ClassicController) and c.has_state:
        return np.asarray(accelerations, float).copy()
    return np.zeros(0)


_HISTORY_SHAPE = "expected 3 arrays of {n} values (leader and followers)"


def _history_error(function: str, where: str, value: Any, n: int) -> ArgumentError:
    """``where`` (``history(θ)``) returned ``value``, not three arrays of ``n`` numbers."""
    return ArgumentError(function, "history", f"{where} returned {type(value).__name__} "
                                              f"{show_value(value)}; {_HISTORY_SHAPE.format(n=n)}")


def _history_row(history: Any, theta: float, n: int, function: str) -> FloatArray:
    """``history(theta)`` as one row (positions, speeds, engine forces of the ``n`` vehicles);
    a call that raises or returns anything but three arrays of ``n`` numbers is an
    :class:`~platoonlab.errors.ArgumentError` naming ``function`` and ``history``."""
    where = f"history({theta:.6g})"
    try:
        values = history(theta)
    except Exception as exc:  # the user's function: any failure is a bad argument
        raise ArgumentError(function, "history",
                            f"{where} raised {type(exc).__name__}: {exc}") from None
    listed = isinstance(values, tuple | list) or (isinstance(values, np.ndarray)
                                                   and values.ndim >= 1)
    if not listed or len(values) != 3:
        raise _history_error(function, where, values, n)
    arrays = [_history_array(v, where, n, function) for v in values]
    if any(a.shape != (n,) for a in arrays):
        lengths = ", ".join(str(a.size) if a.ndim == 1 else f"shape {a.shape}" for a in arrays)
        raise ArgumentError(function, "history", f"{where} returned arrays of length "
                                                 f"{lengths}; {_HISTORY_SHAPE.format(n=n)}")
    return np.concatenate(arrays)


def _history_array(value: Any, where: str, n: int, function: str) -> FloatArray:
    """One array a history returned, as floats (a string or an object is refused)."""
    if isinstance(value, str | bytes):
        raise _history_error(function, where, value, n)
    if np.iscomplexobj(value):  # float() would drop the imaginary part with a warning only
        raise ArgumentError(function, "history", f"{where} returned complex numbers; "
                                                 f"{_HISTORY_SHAPE.format(n=n)} of reals")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _history_error(function, where, value, n) from None


def _history_table(history: Any, delay: Delay, y0: FloatArray, n: int,
                   function: str = "simulate") -> tuple[FloatArray, FloatArray]:
    """A user history sampled on 4001 points over [−τ_max, 0] (times, states), each sample
    checked (:func:`_history_row`) and finite."""
    if not callable(history):
        raise ArgumentError(function, "history", "must be a function history(theta) -> "
                                                 "(positions, speeds, engine_forces), "
                                                 f"{got(history)}")
    tau_max = max(delay.max_value, 1e-9)
    times = np.linspace(-tau_max, 0.0, 4001)
    table = np.array([_history_row(history, float(th), n, function) for th in times[:-1]])
    bad = np.flatnonzero(~np.isfinite(table).all(axis=1))
    if bad.size:
        raise ArgumentError(function, "history", "history(θ) returned a non-finite value at "
                                                 f"θ = {times[bad[0]]:.6g}")
    return times, np.vstack([table, y0[None, :3 * n]])


def compile_problem(scenario: Scenario, history: Any = None,
                    output_step: float | None = None, function: str = "simulate") -> Problem:
    """Build the :class:`Problem` of a scenario.

    Parameters
    ----------
    scenario : Scenario
    history : callable, optional
        ``history(theta) -> (positions, speeds, engine_forces)`` for θ ≤ 0 (arrays over the
        n+1 vehicles). Sampled on 4001 points over [−τ_max, 0] and interpolated linearly.
        Default: constant history (leader held or extrapolated, ``scenario.leader_history``).
    output_step : float, optional
        Sample spacing (s) of the run the problem is for, checked against the memory limit
        (default ``scenario.solver.output_step``).
    function : str
        The function named by an :class:`~platoonlab.errors.ArgumentError` for a bad
        ``history`` (default ``"simulate"``).

    Raises
    ------
    ArgumentError
        A ``history`` that is not callable, raises, returns anything but three arrays of n+1
        finite numbers.
    """
    check_run(scenario, output_step)
    timeline = scenario.topology.timeline(scenario.n_followers)
    topology = timeline[0][1]
    delay = scenario.build_delay()
    vehicles = (scenario.vehicle, *scenario.followers.vehicles)
    nominal = vehicles if scenario.nominal is None else tuple(scenario.nominal for _ in vehicles)
    n = len(vehicles)
    offsets = slot_offsets(scenario.spacing_policy.standstill,
                           np.array([p.length for p in vehicles]))
    true = stack(vehicles)

    x0 = np.array([scenario.leader.position, *scenario.followers.positions])
    v0 = np.array([scenario.leader.speed, *scenario.followers.speeds])
    a0 = np.array([scenario.leader.acceleration, *scenario.followers.accelerations])
    xi0 = a0 + resistance(true, np.arange(n), v0)
    actuators = _actuators(scenario, n)
    lag_state = [true.mass * xi0] if actuators.has_lag else []  # the actuator at steady state
    y_vehicles = np.concatenate([x0, v0, xi0, *lag_state])
    states0 = controller_states(scenario, a0)
    y0 = np.concatenate([y_vehicles, states0])

    links = link_schedule(scenario, timeline)
    plan = packet_plan(scenario, delay, links) if scenario.communication is not None else None
    leader, corners = _leader_plan(scenario)

    hist_kind = 1 if scenario.leader_history == "extrapolate" else 0
    hist_times, hist_vals = np.zeros(1), y0[None, :].copy()
    if history is not None:
        hist_kind = 2
        hist_times, hist_vals = _history_table(history, delay, y0, n, function)
        if actuators.has_lag:
            hist_vals = np.hstack([hist_vals, hist_vals[:, 2 * n:3 * n] * true.mass])
        hist_vals = np.hstack([hist_vals, np.tile(states0, (hist_vals.shape[0], 1))])

    compensate = bool(scenario.communication is not None and scenario.communication.compensate)
    fb = scenario.fallback
    fallback = (fallback_schedule(plan, links, n, fb.after, scenario.duration) if fb is not None
                else (np.zeros(n, dtype=np.int64), np.zeros(0)))
    model = NonlinearPlatoon(
        n=n, vehicles=true, nominal=stack(nominal),
        links=Links(links.indptr, links.indices, links.weights, links.starts),
        law=control_law(scenario, offsets, stack(nominal), links, y_vehicles, fallback),
        delay=delay_code(delay, scenario.delay.states == "all", plan is not None),
        leader=leader, history=History(hist_kind, hist_times, hist_vals, y0),
        actuators=actuators, packets=_packets(plan, n, compensate))
    extra = [(float(t), 1) for t in [*leader.jerk_times, *links.switch_times, *corners]
             if t > 0]
    if plan is None:
        bps = discontinuities(delay, scenario.duration, extra)
    else:  # held packets: the right-hand side jumps at arrivals (and fallback switches) only
        times = np.concatenate([plan.arrival, [t for t, _order in extra], fallback[1]])
        bps = np.unique(times[(times > 0.0) & (times <= scenario.duration)])
    c = scenario.controller
    law = custom_law_of(c) if isinstance(c, CustomLaw) else None
    return Problem(scenario, topology, delay, vehicles, nominal, bps, model, links, plan, law)
