r"""The linear closed loop of any scenario, linearised from the model's own functions.

Every law, the vehicle model (eq. 8), its feedback linearisation (eq. 10), the actuator lag,
per-vehicle parameters, the model mismatch of ``[nominal]`` and the time-headway policy are
written once, in :mod:`platoonlab.model`; the certificates must describe the same loop. So
the loop is not re-derived here: :func:`linear_loop` reads it off the model's functions about
the platoon's equilibrium at the leader's speed v*:

.. math::

    \dot X = A_0 X + A_1(τ) X(t-τ) + B_0 w + B_1(τ) w(t-τ),\qquad e = C X + D w,

X the followers' states in the model's own coordinates — per vehicle (x, v, ξ [, η/m] [, u]):
position, speed, engine force per mass (eq. 8), the lagged throttle η of ``[actuator] lag``
per mass, Ploeg's controller state — and w the leader's; A_1(τ) = A_1 + τA_1' for laws that
extrapolate received data by their age. With a continuous delay τ the received states are
the senders' states at t − τ; the leader's command (its jerk) is the loop's input.

Two parts, each from its one home:

* **The law** (every built-in kind): the model's right-hand side on the exactly linearised platoon
  (:class:`~platoonlab.model.LinearPlatoon`, states (x, v, a [, u])), in which every law is
  affine: unit perturbations of the current and of the received states from a zero state
  (slot offsets set to zero) give its gains exactly — the commands u_i (jerks), the rates of
  the controller states, for the current data, the received data and per second of their
  age. Vehicles whose rows do not overlap are probed together. A custom law's gains are
  probed from its Python function about the equilibrium
  (:func:`~platoonlab.stability._custom_loop.custom_law_gains`: exact for an affine law,
  local otherwise).
* **The vehicles**: :func:`~platoonlab.model.vehicle_rates` (eq. 8, eq. 10 with the nominal
  parameters, the actuator lag) about each vehicle's own equilibrium at v*: a = 0, ξ = r(v*),
  η = m ξ, and the command u* that holds it there (0 unless the nominal model is wrong;
  affine in u, so found exactly). Its Jacobian in (x, v, ξ [, η]) and u by central
  differences at 1e-3 and 5e-4 of each state's scale combined by Richardson's extrapolation
  (the vehicle is a polynomial of low degree in its states: exact but for rounding, ~1e-13;
  a breakpoint of a μ(v) table within the step is not smooth). Identical vehicles get
  identical blocks.

The two are joined by a = ξ − r(v) (the measured acceleration, from the true resistance).

What is *not* in the loop: actuator limits (a local certificate: valid while no limit is
active), standstill (the loop is linearised at v*), the leader's own tracking law (its
command is the input), sampled communication (the continuous delay τ stands for the packet
age; :mod:`~platoonlab.stability._sampled` bounds the ages).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.errors import PlatoonlabInputError
from platoonlab.stability._law_gains import LawGains

FloatArray = npt.NDArray[np.float64]

__all__ = ["LINEARISED_MAX_FOLLOWERS", "LoopModel", "classic_loop", "linear_loop", "loop_model"]

LINEARISED_MAX_FOLLOWERS = 400
"""Largest platoon (followers) linearised from the model's functions (the cost grows with
the number of states times the evaluations per probe; beyond, the structured certificates of
the seed's linear model apply, or nothing)."""
_STEP = 1e-3
_NO_STANDSTILL = -1


@dataclass(frozen=True, eq=False)
class LoopModel:
    """A scenario's model prepared for linearisation.

    Attributes
    ----------
    model : NonlinearPlatoon
        The scenario's model with a continuous delay and no actuator limits.
    n : int
        Vehicles (leader included).
    components : int
        States per vehicle of the model (3, 4 or 5: x, v, ξ [, η] [, u]).
    time : float
        Time (s) whose topology (schedule segment, link weights) is linearised.
    speed : float
        Equilibrium speed v* (m/s).
    policy : SpacingPolicy
        The law's spacing policy (for the spacing errors e).
    kind : str
        ``[controller] kind``.
    notes : tuple of str
    scenario : Scenario or None
        The scenario linearised (a custom law's gains are probed from its function).
    """

    model: Any
    n: int
    components: int
    time: float
    speed: float
    policy: Any
    kind: str
    notes: tuple[str, ...] = ()
    scenario: Any = None

    @property
    def lag(self) -> bool:
        """Whether the state has the actuator-lag block η."""
        return bool(self.model.actuators.has_lag)

    @property
    def controller_states(self) -> bool:
        """Whether the law has controller states (Ploeg's u_i)."""
        return bool(self.model.law.state_offset >= 0)


def loop_model(scenario: Any, time: float = 0.0) -> LoopModel:
    """The scenario's model prepared for :func:`linear_loop` (see :class:`LoopModel`)."""
    from platoonlab.model import Actuators, Packets
    from platoonlab.simulation._problem import compile_problem

    n_followers = int(scenario.n_followers)
    if n_followers > LINEARISED_MAX_FOLLOWERS:
        raise PlatoonlabInputError(
            f"stability: {n_followers} followers: the loop is linearised from the model's "
            f"functions for at most {LINEARISED_MAX_FOLLOWERS} followers")
    quick = scenario.replace(**{"solver.method": "dopri5",
                                "solver.output_step": float(scenario.duration)})
    P = compile_problem(quick).model
    n = int(P.n)
    act = P.actuators
    inf = np.full(n, np.inf)
    empty_i = np.zeros(0, dtype=np.int64)
    P = P._replace(
        actuators=Actuators(inf, inf.copy(), inf.copy(), inf.copy(), act.has_lag, act.lag),
        packets=Packets(False, False, empty_i, np.zeros((n, 0)), np.zeros((n, 0, 3)),
                        np.zeros(0), empty_i, empty_i, empty_i))
    notes = []
    if scenario.actuator.limited:
        notes.append("actuator limits are not in the linear loop: a local (small-signal) "
                     "result, valid while no limit is active")
    return LoopModel(P, n, int(P.history.y0.size) // n, float(time),
                     float(scenario.leader.speed), scenario.spacing_policy,
                     scenario.controller.kind, tuple(notes), scenario)


# --- the law: exact, from the exactly linearised platoon -------------------------------------
def _linear_platoon(lm: LoopModel, age: float) -> Any:
    """The exactly linearised platoon (states x, v, a [, u]) of the law, with zero slot
    offsets and lengths (constants do not enter the gains), the leader's jerk table 1 m/s³
    (its column) and a constant delay ``age`` (s)."""
    from platoonlab.delays import ConstantDelay
    from platoonlab.model import History, LeaderPlan, LinearPlatoon
    from platoonlab.simulation._problem import delay_code

    P = lm.model
    n = lm.n
    law = P.law._replace(offset=np.zeros(n), lengths=np.zeros(n), standstill=0.0,
                         state_offset=3 * n if lm.controller_states else -1)
    m = 4 if lm.controller_states else 3
    plan = LeaderPlan(np.array([-1e300]), np.array([0.0]), False, np.zeros(1), np.zeros(1),
                      0.0, 0.0, 0.0, 0.0, 0.0)
    return LinearPlatoon(n, P.links, law, delay_code(ConstantDelay(float(age)),
                                                     bool(P.delay.own_delayed), False),
                         plan, History(0, np.zeros(1), np.zeros((1, m * n)), np.zeros(m * n)),
                         P.packets)


def _linear_rhs(L: Any, time: float, y: FloatArray, z: FloatArray, jerk: float) -> FloatArray:
    from platoonlab.model import WORKSPACE_ROWS, closed_loop_rhs

    if jerk != 0.0:
        L = L._replace(leader=L.leader._replace(jerk_values=np.array([float(jerk)])))
    n = L.n
    ws = np.zeros((WORKSPACE_ROWS, n + L.links.indices.size))
    dy = np.zeros(y.size)
    sig = np.zeros((3, n))
    closed_loop_rhs(L, float(time), False, y, z, np.zeros((4, 0)),
                    np.full(n, _NO_STANDSTILL, dtype=np.int64), ws, dy, sig)
    return dy


def _probe_affine(f: Any, size: int, n: int, m: int) -> FloatArray:
    """The exact Jacobian of an affine ``f`` (f(0) = 0 up to constants) of states stacked by
    variable (m per vehicle): unit perturbations, vehicles whose rows do not overlap together."""
    f0 = f(np.zeros(size))
    rows = []
    for j in range(n):
        e = np.zeros(size)
        e[[c * n + j for c in range(m)]] = 2.0 ** np.arange(m)
        rows.append(f(e) != f0)
    J = np.zeros((size, size))
    for group in _groups(rows):
        for c in range(m):
            e = np.zeros(size)
            cols = [c * n + j for j in group]
            e[cols] = 1.0
            d = f(e) - f0
            for j, col in zip(group, cols, strict=True):
                J[rows[j], col] = d[rows[j]]
    return J


def _groups(rows: list[npt.NDArray[np.bool_]]) -> list[list[int]]:
    """Greedy colouring: vehicles whose reached rows do not overlap are probed together."""
    groups: list[list[int]] = []
    covered: list[npt.NDArray[np.bool_]] = []
    for j, r in enumerate(rows):
        for g, cov in zip(groups, covered, strict=True):
            if not np.any(cov & r):
                g.append(j)
                cov |= r
                break
        else:
            groups.append([j])
            covered.append(r.copy())
    return groups


def _law_gains(lm: LoopModel) -> LawGains:
    if lm.kind == "custom":  # the user's function, probed about the equilibrium
        from platoonlab.stability._custom_loop import custom_law_gains

        return custom_law_gains(lm)[0]
    n = lm.n
    m = 4 if lm.controller_states else 3
    size = m * n
    zero = np.zeros(size)
    L0, L1 = _linear_platoon(lm, 0.0), _linear_platoon(lm, 1.0)
    t = lm.time
    K0 = _probe_affine(lambda y: _linear_rhs(L0, t, y, zero, 0.0), size, n, m)
    K1 = _probe_affine(lambda z: _linear_rhs(L0, t, zero, z, 0.0), size, n, m)
    K1_aged = _probe_affine(lambda z: _linear_rhs(L1, t, zero, z, 0.0), size, n, m)
    jerk = _linear_rhs(L0, t, zero, zero, 1.0) - _linear_rhs(L0, t, zero, zero, 0.0)
    return LawGains(K0, K1, K1_aged - K1, jerk)


# --- the vehicles: differentiated about their own equilibrium --------------------------------
def _vehicle_rates(lm: LoopModel, y: FloatArray, command: FloatArray) -> FloatArray:
    """ẏ of the vehicles' own states (x, v, ξ [, η]) for the commands (jerks, m/s³)."""
    from platoonlab.model import WORKSPACE_ROWS, state_acceleration, vehicle_rates

    P = lm.model
    n = lm.n
    ws = np.zeros((WORKSPACE_ROWS, n + P.links.indices.size))
    for j in range(n):
        ws[0, j] = state_acceleration(P, j, y)
    sig = np.zeros((3, n))
    sig[0] = command
    dy = np.zeros(y.size)
    vehicle_rates(P, y, ws, sig, dy)
    return dy


def _equilibrium(lm: LoopModel) -> tuple[FloatArray, FloatArray]:
    """Every vehicle's own equilibrium at v* (state in model coordinates, x = 0, controller
    states 0) and the command that holds it (exact: the rates are affine in the command)."""
    from platoonlab.model import resistance

    P = lm.model
    n, v = lm.n, lm.speed
    y = np.zeros(n * lm.components)
    y[n:2 * n] = v
    xi = np.array([float(resistance(P.vehicles, j, v)) for j in range(n)])
    y[2 * n:3 * n] = xi
    if lm.lag:
        y[3 * n:4 * n] = np.asarray(P.vehicles.mass, dtype=float) * xi
    # the first state the command reaches: the lagged throttle η, or ξ without a lag (a
    # vehicle the lag does not apply to, e.g. the leader with [actuator] leader = false)
    lagged = np.asarray(P.actuators.lag, dtype=float) > 0.0
    rows = np.where(lagged, 3 * n, 2 * n) + np.arange(n)
    r0 = _vehicle_rates(lm, y, np.zeros(n))[rows]
    r1 = _vehicle_rates(lm, y, np.ones(n))[rows]
    return y, -r0 / (r1 - r0)


def _richardson(f: Any, base: FloatArray, step: FloatArray) -> FloatArray:
    """(f(base + step) − f(base − step)) / (2·step) extrapolated with half the step."""
    wide = f(base + step) - f(base - step)
    narrow = f(base + 0.5 * step) - f(base - 0.5 * step)
    return np.asarray((4.0 * narrow - 0.5 * wide) / 3.0)


@dataclass(frozen=True, eq=False)
class VehicleJacobian:
    """Per vehicle j: ``G[j]`` ∂(ẋ, v̇, ξ̇ [, η̇])/∂(x, v, ξ [, η]) and ``Gu[j]`` ∂/∂u at the
    equilibrium; ``r_slope[j]`` dr_j/dv (the measured acceleration a = ξ − r(v))."""

    G: FloatArray
    Gu: FloatArray
    r_slope: FloatArray


def _vehicle_jacobian(lm: LoopModel) -> VehicleJacobian:
    from platoonlab.model import resistance

    P = lm.model
    n = lm.n
    k = 4 if lm.lag else 3
    y, u = _equilibrium(lm)
    G = np.zeros((n, k, k))
    for c in range(k):  # every vehicle's component c at once: the vehicles do not interact
        scale = max(1.0, float(np.abs(y[c * n:(c + 1) * n]).max()))
        step = np.zeros(y.size)
        step[c * n:(c + 1) * n] = _STEP * scale
        d = _richardson(lambda s: _vehicle_rates(lm, s, u), y, step)
        for r in range(k):
            G[:, r, c] = d[r * n:(r + 1) * n] / step[c * n:(c + 1) * n]
    du = _STEP * max(1.0, float(np.abs(u).max()))
    d = _richardson(lambda w: _vehicle_rates(lm, y, w), u, np.full(n, du))
    Gu = np.stack([d[r * n:(r + 1) * n] for r in range(k)], axis=1) / du
    v = lm.speed
    dv = _STEP * max(1.0, abs(v))
    slope = np.array([float(resistance(P.vehicles, j, v + dv) - resistance(P.vehicles, j, v - dv))
                      / (2.0 * dv) for j in range(n)])
    return VehicleJacobian(G, Gu, slope)


# --- the loop ---------------------------------------------------------------------------------
def _to_linear(lm: LoopModel, slope: FloatArray) -> FloatArray:
    """∂(x, v, a [, u])/∂(model state), both stacked by variable: a = ξ − r(v)."""
    n = lm.n
    m_lin = 4 if lm.controller_states else 3
    T = np.zeros((m_lin * n, lm.components * n))
    for j in range(n):
        T[j, j] = 1.0
        T[n + j, n + j] = 1.0
        T[2 * n + j, 2 * n + j] = 1.0
        T[2 * n + j, n + j] = -slope[j]
        if lm.controller_states:
            T[3 * n + j, (lm.components - 1) * n + j] = 1.0
    return T


@dataclass(frozen=True, eq=False)
class FullLoop:
    """Every vehicle's linear dynamics in model coordinates (stacked by variable): ẏ = J0 y +
    J1(age) z + g·jerk + commands·d, J1(age) = J1 + age·J1_age, d a disturbance added to the
    vehicles' commands (jerks, m/s³)."""

    J0: FloatArray
    J1: FloatArray
    J1_age: FloatArray
    g: FloatArray
    r_slope: FloatArray
    commands: FloatArray


def full_loop(lm: LoopModel) -> FullLoop:
    """The linearisation of every vehicle (leader included) in model coordinates."""
    n = lm.n
    law = _law_gains(lm)
    veh = _vehicle_jacobian(lm)
    T = _to_linear(lm, veh.r_slope)
    N = lm.components * n
    k = veh.G.shape[1]
    # the vehicles' own rows, and how the command u_j = (law row a_j) enters them
    own = np.zeros((N, N))
    enter = np.zeros((N, n))
    for j in range(n):
        idx = [c * n + j for c in range(k)]
        own[np.ix_(idx, idx)] = veh.G[j]
        enter[idx, j] = veh.Gu[j]
    cmd = slice(2 * n, 3 * n)

    def compose(K: FloatArray) -> FloatArray:
        out = enter @ (K[cmd] @ T)
        if lm.controller_states:
            out[(lm.components - 1) * n:] += K[3 * n:] @ T
        return out

    J0 = own + compose(law.K0)
    J1 = compose(law.K1)
    J1_age = compose(law.K1_age)
    g = enter @ law.jerk[cmd]
    if lm.controller_states:
        g[(lm.components - 1) * n:] += law.jerk[3 * n:]
    return FullLoop(J0, J1, J1_age, g, veh.r_slope, enter)


def _scaled(lm: LoopModel, full: FullLoop) -> FullLoop:
    """The lag states η (N) per unit mass (m/s², like ξ): a diagonal similarity, so that the
    matrices' entries are of comparable size (the root counts sample the imaginary axis up to
    a multiple of their norm)."""
    if not lm.lag:
        return full
    n = lm.n
    d = np.ones(lm.components * n)
    d[3 * n:4 * n] = 1.0 / np.asarray(lm.model.vehicles.mass, dtype=float)
    inv = 1.0 / d
    return FullLoop(d[:, None] * full.J0 * inv[None, :], d[:, None] * full.J1 * inv[None, :],
                    d[:, None] * full.J1_age * inv[None, :], d * full.g, full.r_slope,
                    d[:, None] * full.commands)


def linear_loop(scenario: Any, time: float = 0.0) -> Any:
    """The linear closed loop of ``scenario`` (any controller kind), read off the model's
    functions (module docstring).

    Parameters
    ----------
    scenario : Scenario
    time : float
        Time (s) whose topology and link weights are linearised (a switching schedule's
        segment; 0: the topology at the start).

    Returns
    -------
    ClassicLoop
        Followers' states per vehicle (x, v, ξ [, η] [, u]), the leader's as the input
        (:class:`~platoonlab.stability._classic_loop.LeaderModel` from its own rows).
    """
    from platoonlab.stability._classic_loop import ClassicLoop, LeaderModel

    lm = loop_model(scenario, time)
    full = _scaled(lm, full_loop(lm))
    n, m = lm.n, lm.components

    def vehicle(j: int) -> list[int]:
        return [c * n + j for c in range(m)]

    F = np.array([k for j in range(1, n) for k in vehicle(j)])
    L = np.array(vehicle(0))
    # a leader state nothing moves and nothing reads (the lag state of a leader without lag,
    # [actuator] leader = false) is left out: it would make the leader's model singular
    frozen = [c for c in range(2, m)
              if not (np.any(full.J0[L[c]]) or full.g[L[c]]
                      or np.any(full.J0[:, L[c]]) or np.any(full.J1[:, L[c]]))]
    L = np.array([k for c, k in enumerate(L) if c not in frozen])
    q = L[2:]
    cq = np.zeros(q.size)
    cq[0] = 1.0  # a_0 = ξ_0 − r_0(v_0)
    leader = LeaderModel(full.J0[np.ix_(q, q)], full.J0[q, L[1]], full.g[q], cq,
                         -float(full.r_slope[0]))
    C = np.zeros((n - 1, F.size))
    D = np.zeros((n - 1, L.size))
    policy = lm.policy
    for i in range(1, n):
        if i >= 2:
            C[i - 1, (i - 2) * m] = 1.0
        else:
            D[0, 0] = 1.0
        C[i - 1, (i - 1) * m] = -1.0
        C[i - 1, (i - 1) * m + 1] = -float(policy.own_headway)
        D[i - 1, 1] = -float(policy.leader_headway)
    return ClassicLoop(lm.kind, n - 1, m,
                       full.J0[np.ix_(F, F)], full.J1[np.ix_(F, F)], full.J1_age[np.ix_(F, F)],
                       full.J0[np.ix_(F, L)], full.J1[np.ix_(F, L)], full.J1_age[np.ix_(F, L)],
                       C, D, leader, full.commands[F][:, 1:])


def classic_loop(scenario: Any, time: float = 0.0) -> Any:
    """The linear closed loop of the scenario's controller (the topology at ``time``, s).

    Linearised from the model's right-hand side
    (:func:`~platoonlab.stability._linearised.linear_loop`): every law, the vehicles (with
    their own parameters), the actuator lag, the model mismatch and the spacing policy are
    those the simulator runs.

    Parameters
    ----------
    scenario : Scenario
        Any ``[controller] kind`` (the name is historical: the consensus law too).
    time : float
        Time whose topology is linearised (a switching schedule's segment).

    Returns
    -------
    ClassicLoop
    """
    return linear_loop(scenario, time)  # type: ignore[no-any-return]
