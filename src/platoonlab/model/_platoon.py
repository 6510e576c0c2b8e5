"""The closed-loop platoon: the right-hand side both integrators and the co-simulation use.

It is assembled from the parts of :mod:`platoonlab.model._records` and the laws written once
in this package: what each follower's controller sees (:func:`gather_current`,
:func:`gather_delayed`, :func:`gather_packets`), the leader's command, the followers' control
law (:mod:`platoonlab.model._laws`), the vehicles' response (:func:`vehicle_rates`: eqs. 8
and 10 for the nonlinear model, ȧ = u for the exactly linearised one) and standstill
(:mod:`platoonlab.model._standstill`). Dispatch between the two models is static: compiled,
each model type has its own right-hand side (:func:`numba.extending.overload` picks the
vehicle functions by the record's type); the readable path picks the same functions by type.

The workspace ``ws`` (rows × (n + links + packet links)) carries the gathered signals:
row 0 the accelerations now, 2–4 the own (x, v, a) each follower's controller uses, 5–7 what
the followers received: the delayed (x, v, a) of every vehicle (continuous delay) or the held
packet of every link (sampled communication).

Compiled, the small functions the right-hand side calls for every evaluation (the gathers,
the vehicle models' accelerations and rates, the leader's command, the standstill hold, the
dispatch to the law and the fallback) are inlined at numba's IR level
(``inline="always"``): as separate functions they are passed the model record by value,
which LLVM does not inline. Measured on the seed's platoon (5 vehicles): one right-hand side
238 → 117 ns (the linearised model) and 329 → 200 ns (the vehicle model), for a cold compile
of the model's parts of 7.1 s instead of 2.8 s (linearised) and 7.7 s instead of 4.0 s
(``benchmarks/bench_core.py``). :func:`closed_loop_rhs` itself is not inlined (once per
evaluation; inlining it too doubled the compile for nothing measurable).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba.extending import overload, register_jitable

from platoonlab.model._classic import transmitted_acceleration
from platoonlab.model._laws import follower_commands
from platoonlab.model._leader import leader_command
from platoonlab.model._records import LinearPlatoon
from platoonlab.model._standstill import MOVING, NO_STANDSTILL, STOPPED, hold_stopped
from platoonlab.model._vehicle import (
    acceleration,
    engine_rate,
    throttle_for_jerk,
    throttle_limits,
)

WORKSPACE_ROWS = 8
"""Rows of the workspace of :func:`closed_loop_rhs`."""

# --- the two vehicle models ------------------------------------------------------------------
@register_jitable
def _nonlinear_acceleration(P, j, y):
    return acceleration(P.vehicles, j, y[P.n + j], y[2 * P.n + j])


@register_jitable
def _linear_acceleration(P, j, y):
    return y[2 * P.n + j]


@register_jitable(inline="always")
def _nonlinear_accelerations(P, y, out):
    n = P.n
    vehicles = P.vehicles
    for j in range(n):
        out[j] = acceleration(vehicles, j, y[n + j], y[2 * n + j])


@register_jitable(inline="always")
def _linear_accelerations(P, y, out):
    n = P.n
    for j in range(n):
        out[j] = y[2 * n + j]


@register_jitable
def _nonlinear_rates(P, y, ws, sig, dy):
    """Feedback linearisation (eq. 10, nominal parameters), actuator limits and lag, and the
    true engine dynamics (eq. 8)."""
    n = P.n
    act = P.actuators
    vehicles = P.vehicles
    nominal = P.nominal
    has_lag = act.has_lag
    for j in range(n):
        v = y[n + j]
        acc = ws[0, j]
        command = throttle_for_jerk(nominal, j, v, acc, sig[0, j])
        lo, hi = throttle_limits(act, nominal, j, v)
        sig[2, j] = 0.0
        if command > hi:
            command = hi
            sig[2, j] = 1.0
        elif command < lo:
            command = lo
            sig[2, j] = 1.0
        sig[1, j] = command
        drive = command
        if has_lag:
            if act.lag[j] > 0.0:
                drive = y[3 * n + j]
                dy[3 * n + j] = (command - drive) / act.lag[j]
            else:
                dy[3 * n + j] = 0.0
        dy[j] = v
        dy[n + j] = acc
        dy[2 * n + j] = engine_rate(vehicles, j, v, y[2 * n + j], drive)


@register_jitable(inline="always")
def _linear_rates(P, y, ws, sig, dy):
    """ẋ = v, v̇ = a, ȧ = u (eq. 10 exact); the throttle is recovered afterwards."""
    n = P.n
    for j in range(n):
        dy[j] = y[n + j]
        dy[n + j] = y[2 * n + j]
        dy[2 * n + j] = sig[0, j]
        sig[1, j] = 0.0
        sig[2, j] = 0.0


def _linear(P: Any) -> bool:
    """Whether ``P`` (a model, or its numba type, or the type of a pointer to it) is the
    exactly linearised platoon."""
    record = getattr(P, "dtype", P)  # a pointer to the record (platoonlab._abi)
    return getattr(record, "instance_class", type(record)) is LinearPlatoon


def accelerations(P, y, out):  # type: ignore[no-untyped-def]
    """Every vehicle's acceleration (m/s²) in the state ``y`` of model ``P`` into ``out``."""
    (_linear_accelerations if _linear(P) else _nonlinear_accelerations)(P, y, out)


def state_acceleration(P, j, y):  # type: ignore[no-untyped-def]
    """Vehicle ``j``'s acceleration (m/s²) in the state ``y`` of model ``P``."""
    return (_linear_acceleration if _linear(P) else _nonlinear_acceleration)(P, j, y)


def vehicle_rates(P, y, ws, sig, dy):  # type: ignore[no-untyped-def]
    """The vehicles' state derivative ``dy`` for the commands ``sig[0]`` (m/s³), with their
    accelerations in ``ws[0]``; fills the applied input ``sig[1]`` (N) and ``sig[2]`` (1 at an
    actuator limit)."""
    (_linear_rates if _linear(P) else _nonlinear_rates)(P, y, ws, sig, dy)


@overload(accelerations, inline="always")
def _accelerations_compiled(P, y, out):  # type: ignore[no-untyped-def]
    return _linear_accelerations if _linear(P) else _nonlinear_accelerations


@overload(state_acceleration)
def _state_acceleration_compiled(P, j, y):  # type: ignore[no-untyped-def]
    return _linear_acceleration if _linear(P) else _nonlinear_acceleration


@overload(vehicle_rates, inline="always")
def _vehicle_rates_compiled(P, y, ws, sig, dy):  # type: ignore[no-untyped-def]
    return _linear_rates if _linear(P) else _nonlinear_rates


# --- standstill ------------------------------------------------------------------------
def initial_modes(P: Any, standstill: bool) -> Any:
    """Every vehicle's standstill mode at t = 0 (int64 array): :data:`NO_STANDSTILL` unless
    ``standstill``; otherwise :data:`STOPPED` for a vehicle at rest (v = 0) whose drivetrain
    does not push it forward (a ≤ 0), :data:`MOVING` for the others."""
    n = P.n
    y0 = P.history.y0
    if not standstill:
        return np.full(n, NO_STANDSTILL, dtype=np.int64)
    return np.array([STOPPED if y0[n + j] <= 0.0 and state_acceleration(P, j, y0) <= 0.0
                     else MOVING for j in range(n)], dtype=np.int64)


# --- what the controllers see ----------------------------------------------------------------
@register_jitable(inline="always")
def gather_current(P: Any, y: Any, ws: Any) -> None:
    """Rows 0 (accelerations) and 2–4 (own x, v, a) from the current state ``y``."""
    n = P.n
    accelerations(P, y, ws[0])
    for j in range(n):
        ws[2, j] = y[j]
        ws[3, j] = y[n + j]
        ws[4, j] = ws[0, j]


@register_jitable(inline="always")
def gather_delayed(P: Any, z: Any, ws: Any) -> None:
    """Rows 5–7: every vehicle's (x, v, a) in the delayed state ``z`` (indexed by vehicle:
    with a continuous delay every receiver sees the same delayed sender), and 2–4 too if the
    own states are delayed (``[delay] states = "all"``)."""
    n = P.n
    accelerations(P, z, ws[7])
    for j in range(n):
        ws[5, j] = z[j]
        ws[6, j] = z[n + j]
        ws[7, j] = transmitted_acceleration(P.law, n, j, z, ws[7, j])
    if P.delay.own_delayed:
        for j in range(n):
            ws[2, j] = ws[5, j]
            ws[3, j] = ws[6, j]
            ws[4, j] = ws[7, j]


@register_jitable(inline="always")
def gather_packets(P: Any, t: float, held: Any, ws: Any) -> None:
    """Rows 5–7 (indexed by link) and, for own packets (states = all), 2–4 from the held
    packets.

    ``held`` rows: x, v, a of the newest packet per link and its send time. With
    compensation, a packet of age ``t − s`` is extrapolated: x + v·age + a·age²/2, v + a·age.
    """
    n_csr = P.links.indices.size
    for q in range(held.shape[1]):
        age = t - held[3, q] if P.packets.compensate else 0.0
        x = held[0, q] + age * (held[1, q] + 0.5 * age * held[2, q])
        v = held[1, q] + age * held[2, q]
        if q < n_csr:
            ws[5, q] = x
            ws[6, q] = v
            ws[7, q] = held[2, q]
        else:  # a follower's own packet (delay.states = "all")
            i = q - n_csr + 1
            ws[2, i] = x
            ws[3, i] = v
            ws[4, i] = held[2, q]


@register_jitable
def closed_loop_rhs(P: Any, t: float, left: bool, y: Any, z: Any, held: Any, mode: Any,
                    ws: Any, dy: Any, sig: Any, law: Any = None) -> None:
    """Right-hand side of the closed loop at time ``t`` (s).

    ``y`` is the current state, ``z`` the state at t − τ(t) (continuous delay), ``held``
    the newest packets (sampled communication) and ``mode`` every vehicle's standstill mode
    (:data:`~platoonlab.model._standstill.MOVING`, ``STOPPED``, ``NO_STANDSTILL``; the
    integrator locates its switches); ``left`` selects left limits at a switch. Fills ``dy``
    and the rows of ``sig``: 0 the commanded jerk u (m/s³, eq. 13, or a classic law's through
    its lag), 1 the applied input α (N, eq. 10 within the actuator limits), 2 the saturation
    flags. ``ws`` is the workspace of the gathered signals (module docstring). ``law`` is the
    followers' control law (:func:`~platoonlab.model._laws.follower_commands`; as Python,
    None: the built-in law of ``P.law.kind``).
    """
    gather_current(P, y, ws)
    if P.packets.sampled:
        gather_packets(P, t, held, ws)
    else:
        gather_delayed(P, z, ws)
    n = P.n
    sig[0, 0] = leader_command(P.leader, t, left, y[n], ws[0, 0])
    follower_commands(P, law, t, left, y, ws, sig, dy)
    vehicle_rates(P, y, ws, sig, dy)
    hold_stopped(n, mode, dy)
