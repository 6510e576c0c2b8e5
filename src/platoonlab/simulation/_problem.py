"""Compile a :class:`~platoonlab.scenarios.Scenario` into the flat arrays the integrators use."""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.delays import Delay
from platoonlab.scenarios import Scenario
from platoonlab.topology import Topology
from platoonlab.vehicles import VehicleParameters
from platoonlab.vehicles._model import stack

FloatArray = npt.NDArray[np.float64]

KernelProblem = namedtuple(
    "KernelProblem",
    [
        "n", "mass", "aero", "mech", "sing", "wind", "mu_sp", "mu_val", "mu_len",
        "nmass", "naero", "nmech", "nsing", "nwind", "nmu_sp", "nmu_val", "nmu_len",
        "indptr", "indices", "weights", "kx", "kv", "ka", "offset",
        "dkind", "dpar", "dtimes", "dvals", "self_delayed", "tau_max",
        "ljt", "ljv", "hist_kind", "hist_times", "hist_vals", "y0",
    ],
)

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
    offsets : ndarray, shape (n+1,)
        Slot offsets s_i (m): follower i's desired position is x_L − s_i, with
        s_i = Σ_{k<i} (R + L_k), which is |i − j|(R + L) for equal lengths (eq. 11).
    y0 : ndarray, shape (3(n+1),)
        Initial state [x, v, ξ].
    breakpoints : ndarray
        Discontinuity points of the solution in (0, duration] up to order 5.
    kernel : KernelProblem
    """

    scenario: Scenario
    topology: Topology
    delay: Delay
    vehicles: tuple[VehicleParameters, ...]
    nominal: tuple[VehicleParameters, ...]
    offsets: FloatArray
    y0: FloatArray
    breakpoints: FloatArray
    kernel: Any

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


def compile_problem(scenario: Scenario, history: Any = None) -> Problem:
    """Build the :class:`Problem` of a scenario.

    Parameters
    ----------
    scenario : Scenario
    history : callable, optional
        ``history(theta) -> (positions, speeds, engine_forces)`` for θ ≤ 0 (arrays over the
        n+1 vehicles). Sampled on 4001 points over [−τ_max, 0] and interpolated linearly.
        Default: constant history (leader held or extrapolated, ``scenario.leader_history``).
    """
    topology = scenario.build_topology()
    delay = scenario.build_delay()
    leader_vehicle = scenario.vehicle
    vehicles = (leader_vehicle, *scenario.followers.vehicles)
    if scenario.nominal is None:
        nominal = vehicles
    else:
        nominal = tuple(scenario.nominal for _ in vehicles)
    n = len(vehicles)
    lengths = np.array([p.length for p in vehicles])
    offsets = slot_offsets(scenario.spacing_gap, lengths)

    x0 = np.array([scenario.leader.position, *scenario.followers.positions])
    v0 = np.array([scenario.leader.speed, *scenario.followers.speeds])
    a0 = np.array([scenario.leader.acceleration, *scenario.followers.accelerations])
    from platoonlab.vehicles._model import _resistance

    xi0 = np.array([a0[j] + float(_resistance(vehicles[j], v0[j])) for j in range(n)])
    y0 = np.concatenate([x0, v0, xi0])

    true = stack(vehicles)
    nom = stack(nominal)
    weights = topology.full_weights()  # (n-1, n): column 0 the leader
    indptr = [0]
    indices: list[int] = []
    data: list[float] = []
    for row in weights:
        nz = np.flatnonzero(row)
        indices.extend(int(j) for j in nz)
        data.extend(float(row[j]) for j in nz)
        indptr.append(len(indices))
    c = scenario.controller
    gains = np.zeros(n)

    dkind, dpar, dtimes, dvals = delay.kernel_code()
    jerk_times = np.asarray(scenario.leader.jerk_times, dtype=float)
    jerk_values = np.asarray(scenario.leader.jerk_values, dtype=float)

    hist_kind = 1 if scenario.leader_history == "extrapolate" else 0
    hist_times = np.zeros(1)
    hist_vals = y0[None, :].copy()
    if history is not None:
        hist_kind = 2
        tau_max = max(delay.max_value, 1e-9)
        hist_times = np.linspace(-tau_max, 0.0, 4001)
        rows = []
        for th in hist_times[:-1]:
            xs, vs, xis = history(float(th))
            rows.append(np.concatenate([np.asarray(xs, float), np.asarray(vs, float),
                                        np.asarray(xis, float)]))
        rows.append(y0)
        hist_vals = np.array(rows)

    kernel = KernelProblem(
        n=n,
        mass=true["mass"], aero=true["aero"], mech=true["mech"], sing=true["sin_grade"],
        wind=true["wind"], mu_sp=true["mu_speeds"], mu_val=true["mu_values"],
        mu_len=true["mu_len"],
        nmass=nom["mass"], naero=nom["aero"], nmech=nom["mech"], nsing=nom["sin_grade"],
        nwind=nom["wind"], nmu_sp=nom["mu_speeds"], nmu_val=nom["mu_values"],
        nmu_len=nom["mu_len"],
        indptr=np.asarray(indptr, dtype=np.int64), indices=np.asarray(indices, dtype=np.int64),
        weights=np.asarray(data, dtype=float),
        kx=gains + c.position_gain, kv=gains + c.speed_gain, ka=gains + c.acceleration_gain,
        offset=offsets,
        dkind=int(dkind), dpar=np.asarray(dpar, float), dtimes=np.asarray(dtimes, float),
        dvals=np.asarray(dvals, float),
        self_delayed=scenario.delay.states == "all", tau_max=float(delay.max_value),
        ljt=jerk_times, ljv=jerk_values,
        hist_kind=hist_kind, hist_times=hist_times, hist_vals=hist_vals, y0=y0,
    )
    extra = [(float(t), 1) for t in jerk_times if t > 0]
    bps = discontinuities(delay, scenario.duration, extra)
    return Problem(scenario, topology, delay, vehicles, nominal, offsets, y0, bps, kernel)
