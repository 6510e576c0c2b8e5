"""The integrator: compiled (numba) Dormand–Prince 5(4) for the closed-loop platoon DDE.

One loop serves every model of :mod:`platoonlab.model` (the nonlinear vehicle model and the
exactly linearised one; numba compiles one specialisation per model type) and every entry
point (:func:`platoonlab.simulate`, :func:`platoonlab.simulate_batch`, sweeps). The model's
right-hand side is :func:`platoonlab.model.closed_loop_rhs`: this module only integrates.
The readable reference it is diffed against is :mod:`platoonlab.simulation._reference`.

Method
------
Explicit Runge–Kutta pair of Dormand & Prince (1980), order 5 with an embedded order-4 error
estimate, local extrapolation and FSAL; the continuous extension of order 4 (Hairer, Nørsett &
Wanner, *Solving ODEs I*, §II.6, ``CONTD5``) is kept for every accepted step and is the
*history* the delayed terms are read from. For a retarded DDE with a continuous extension of
order q = 4 and a pair of order p = 5 the global order is min(p, q + 1) = 5 (Bellen & Zennaro,
*Numerical Methods for Delay Differential Equations*, 2003, Thm. 4.1.2), provided the steps hit
the discontinuity points of the solution up to order p; those are supplied in ``breakpoints``.

Delays shorter than the step (including vanishing delays, τ(t) → 0): when a stage needs the
solution at ``θ = t_s − τ(t_s)`` inside the current step, the step is solved by fixed-point
iteration (with Anderson(1) mixing) on its own continuous extension (first guess: the previous
step's extension extrapolated), as in RADAR5/dde23-style overlapping steps.

Sampled communication: the held packets are constant between arrivals, so the closed loop is
an ODE there; steps land on every arrival, where :func:`_deliver` updates the packets.

Standstill is an event located on the continuous extension: a step in which a vehicle's
event function (:func:`platoonlab.model._platoon.standstill_event`: −v while it moves, its
drivetrain's acceleration while it stands) turns positive is retaken to end where it crosses
zero (bisection, :func:`standstill_roots`), and the vehicle's mode switches there
(:func:`switch_modes`; a stopping car's speed is set to exactly 0, so it stays 0).

numba caches this module keyed on this file alone; :mod:`platoonlab._jit_cache` removes the
cache when the model sources it inlines change.
"""

from __future__ import annotations

import signal
import threading
import warnings
from collections import namedtuple
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.core.errors import NumbaIRAssumptionWarning
from numba.extending import intrinsic

from platoonlab import _jit_cache
from platoonlab.delays._compiled import delay_value
from platoonlab.model import closed_loop_rhs as model_rhs
from platoonlab.model import history_state, state_acceleration
from platoonlab.model._classic import transmitted_acceleration
from platoonlab.model._platoon import (
    EVENT_AT_START,
    EVENT_SNAP,
    MOVING,
    NO_STANDSTILL,
    STOPPED,
    WORKSPACE_ROWS,
    initial_modes,
    standstill_event,
    switch_mode,
)

_jit_cache.refresh(__file__)

NO_REFCOUNT: dict[str, Any] = {"cache": True, "_nrt": False}
"""numba options of the functions compiled without reference counting (they allocate nothing
and keep no array beyond the call; see :func:`closed_loop_rhs` and :func:`advance`)."""


def _by_reference(typingctx, value):  # type: ignore[no-untyped-def]
    """A pointer to a copy of ``value`` (a tuple of records and arrays) in the calling
    function's frame, valid until it returns; :func:`dereference` reads it back.

    numba passes a tuple by value, flattened into its scalars and the fields of every array
    (a call of the linear model's right-hand side: 282 machine words): each call copied them
    all, half the integrator's time (measured). Through a pointer a call passes one word."""
    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        data = context.data_model_manager[value].as_data(builder, args[0])
        ref = cgutils.alloca_once(builder, data.type)
        builder.store(data, ref)
        return ref

    return types.CPointer(value)(value), codegen


def _dereference(typingctx, ref):  # type: ignore[no-untyped-def]
    """The record :func:`by_reference` points to."""
    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return context.data_model_manager[ref.dtype].from_data(builder, builder.load(args[0]))

    return ref.dtype(ref), codegen


by_reference: Any = intrinsic(_by_reference)
dereference: Any = intrinsic(_dereference)


@njit(**NO_REFCOUNT)
def closed_loop_rhs(shared, t, left, y, z, dy):
    """The model's right-hand side (:func:`platoonlab.model.closed_loop_rhs`), compiled once
    per model type and called from every place the integrator evaluates it (inlining it at
    each call site multiplies numba's compile time).

    ``shared`` points (:func:`by_reference`) to what every evaluation of a run shares: (the
    model, the held packets, the standstill modes, the workspace, the signals); the arguments
    are those that change from call to call.

    Compiled without numba's reference counting (``_nrt=False``): the right-hand side
    allocates nothing and keeps no array beyond the call, and every array it reads belongs to
    the caller for the whole call. With reference counting, each read of a part's array (and
    each part passed to an inlined law) cost an atomic increment and decrement: 30–60 % of the
    linear model's evaluation and ~85 % of the nonlinear one's (measured). The results are
    bitwise the same."""
    P, held, mode, ws, sig = dereference(shared)
    model_rhs(P, t, left, y, z, held, mode, ws, dy, sig)


@njit(**NO_REFCOUNT)
def rhs_by_value(P, t, left, y, z, held, mode, ws, dy, sig):
    """:func:`closed_loop_rhs` with its arguments as :func:`platoonlab.model.closed_loop_rhs`
    takes them, for callers outside the loop (the co-simulation, tests): the same compiled
    right-hand side (and cache) every run uses."""
    closed_loop_rhs(by_reference((P, held, mode, ws, sig)), t, left, y, z, dy)


# --- Dormand–Prince 5(4) tableau -----------------------------------------------------------
C2, C3, C4, C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63, A64, A65 = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0,
                           -5103.0 / 18656.0)
A71, A73, A74, A75, A76 = (35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0,
                           11.0 / 84.0)
E1, E3, E4, E5, E6, E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0,
                          22.0 / 525.0, -1.0 / 40.0)
D1, D3, D4, D5, D6, D7 = (-12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0,
                          -10690763975.0 / 1880347072.0, 701980252875.0 / 199316789632.0,
                          -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0)

SMALL_DELAY = 1e-3
"""Delays below this fraction of the step are handled by a first-order Taylor expansion."""
ITERATION_TOLERANCE = 0.05
"""Overlapping steps iterate until the change is below this fraction of the error tolerance."""

RHO_TARGET = 0.2
"""Contraction factor of the overlap iteration a step is shortened to after it failed."""
RHO_GROWTH = 0.15
"""Contraction factor the next step is limited to after an overlapping step: the factor grows
with the step, and a step whose iteration fails costs 12 passes for nothing (on a grid of the
seed's β ∈ [1.5, 6] × τ ∈ [0, 0.06] s this limit cuts the passes by 39 % and the rejected
steps by 63 %; 0.1–0.25 do about as well, 0.35 and above markedly worse)."""

STATUS_OK, STATUS_DIVERGED, STATUS_UNDERFLOW, STATUS_MAXSTEPS = 0, 1, 2, 3


@njit(cache=True, inline="always")
def copy_into(src, out):
    """``out[:] = src`` (vectors) element by element: allocates nothing (numba's slice
    assignment may copy ``src`` first), so it also compiles without reference counting."""
    for c in range(out.size):
        out[c] = src[c]


@njit(cache=True, inline="always")
def eval_dense(coef, k, theta_frac, comp):
    """Continuous extension of stored step ``k`` at fraction ``theta_frac`` for component ``comp``."""
    s = theta_frac
    s1 = 1.0 - s
    return coef[k, 0, comp] + s * (coef[k, 1, comp] + s1 * (coef[k, 2, comp]
                                   + s * (coef[k, 3, comp] + s1 * coef[k, 4, comp])))



@njit(cache=True, inline="always")
def ring_find(r_t, r_h, first, count, cap, theta):
    """Physical index of the stored step containing θ (binary search over logical order)."""
    lo = 0
    hi = count - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if r_t[(first + mid) % cap] <= theta:
            lo = mid
        else:
            hi = mid - 1
    return (first + lo) % cap




@njit(cache=True, inline="always")
def delayed_state(P, theta, t_step, h_step, cur, have_cur, ring, out):
    """y(θ) from the history, the stored steps (``ring``, see :func:`ring_store`) or the
    current step's continuous extension."""
    if stored_state(theta, t_step, h_step, cur, have_cur, ring, out):
        return
    if theta <= 0.0:
        history_state(P, theta, out)
    else:
        y0 = P.history.y0
        for c in range(out.size):  # allocates nothing (no slice assignment)
            out[c] = y0[c]

@njit(cache=True, inline="always")
def _stage(P, shared, s, t, h, y, left_end, cur, have_cur, ring, work):
    """Evaluate stage ``s`` (1..6 → k[s]) of the Dormand–Prince step of model ``P`` from ``y``
    at ``t``. ``work`` = (k, stage argument, delayed state), ``shared`` as
    :func:`closed_loop_rhs`. Returns True if the delayed argument lies inside the current step
    (overlap)."""
    k, ytmp, z = work
    cs = stage_state(s, h, y, k, ytmp)
    ts = t + cs * h
    left = left_end and cs == 1.0
    kk = k[s]
    if P.packets.sampled:  # no delayed argument: the held packets are constant over the step
        closed_loop_rhs(shared, ts, left, ytmp, ytmp, kk)
        return False
    tau = delay_value(ts, left, P.delay)
    theta = ts - tau
    if theta > t and tau <= SMALL_DELAY * h:
        # Delay far below the step: y(t_s − τ) = Y_s − τ·ẏ(t_s) + O(τ²), with ẏ(t_s) from
        # the stage itself evaluated without delay (the RK method of the τ → 0 limit).
        closed_loop_rhs(shared, ts, left, ytmp, ytmp, kk)
        for c in range(ytmp.size):
            z[c] = ytmp[c] - tau * kk[c]
        closed_loop_rhs(shared, ts, left, ytmp, z, kk)
        return False
    delayed_state(P, theta, t, h, cur, have_cur, ring, z)
    closed_loop_rhs(shared, ts, left, ytmp, z, kk)
    return theta > t


@njit(cache=True, inline="always")
def _sample(P, shared, to, at_end, t, h, t_new, slot, cur, ring, work):
    """The state (into ``work``'s stage argument) and the signals (into the shared ``sig``,
    see :func:`closed_loop_rhs`) of model ``P`` at the output time ``to`` in the step
    [t, t_new] just accepted (ring slot ``slot``); ``at_end`` selects left limits at its end."""
    k, ytmp, z = work
    r_coef = ring[2]
    s_frac = (to - t) / h
    for c in range(ytmp.size):
        ytmp[c] = eval_dense(r_coef, slot, s_frac, c)
    theta = to - delay_value(to, at_end, P.delay)
    delayed_state(P, theta, t_new, h, cur, False, ring, z)
    closed_loop_rhs(shared, to, at_end, ytmp, z, k[1])


@njit(cache=True)
def _dense_coefficients(y, ynew, k, h, cur):
    """Hairer's CONTD5 coefficients of the step, stored in ``cur[0]``."""
    for c in range(y.size):
        ydiff = ynew[c] - y[c]
        bspl = h * k[0, c] - ydiff
        cur[0, 0, c] = y[c]
        cur[0, 1, c] = ydiff
        cur[0, 2, c] = bspl
        cur[0, 3, c] = ydiff - h * k[6, c] - bspl
        cur[0, 4, c] = h * (D1 * k[0, c] + D3 * k[2, c] + D4 * k[3, c] + D5 * k[4, c]
                            + D6 * k[5, c] + D7 * k[6, c])


@njit(cache=True)
def _anderson_mix(k, x_cur, g_prev, r_prev, sc, have_prev):
    """One Anderson(1) update of the overlap iteration (Walker & Ni, SIAM J. Numer. Anal. 49,
    2011): ``k[1:7]`` holds G = g(X) for the iterate ``x_cur`` = X; it is replaced by
    G − γ (G − G_prev) with γ minimising the weighted norm of the mixed residual. The
    plain fixed-point step (γ = 0) converges only while h times the gain of the delayed terms
    is below one; the mixed step also converges somewhat beyond."""
    rows, dim = x_cur.shape
    num = 0.0
    den = 0.0
    if have_prev:
        for r in range(rows):
            for c in range(dim):
                w = 1.0 / (sc[c] * sc[c])
                res = k[r + 1, c] - x_cur[r, c]
                d = res - r_prev[r, c]
                num += w * res * d
                den += w * d * d
    gamma = num / den if den > 0.0 else 0.0
    for r in range(rows):
        for c in range(dim):
            g = k[r + 1, c]
            r_prev[r, c] = g - x_cur[r, c]
            k[r + 1, c] = g - gamma * (g - g_prev[r, c]) if have_prev else g
            g_prev[r, c] = g


# --- step bookkeeping shared by the general and the batched (linear) integrator -------------
@njit(cache=True, inline="always")
def stage_state(s, h, y, k, ytmp):
    """Stage argument Y_s = y + h Σ a_sj k_j of stage ``s`` (1..6) into ``ytmp``; returns c_s."""
    dim = y.size
    if s == 1:
        for c in range(dim):
            ytmp[c] = y[c] + h * A21 * k[0, c]
        return C2
    if s == 2:
        for c in range(dim):
            ytmp[c] = y[c] + h * (A31 * k[0, c] + A32 * k[1, c])
        return C3
    if s == 3:
        for c in range(dim):
            ytmp[c] = y[c] + h * (A41 * k[0, c] + A42 * k[1, c] + A43 * k[2, c])
        return C4
    if s == 4:
        for c in range(dim):
            ytmp[c] = y[c] + h * (A51 * k[0, c] + A52 * k[1, c] + A53 * k[2, c]
                                  + A54 * k[3, c])
        return C5
    if s == 5:
        for c in range(dim):
            ytmp[c] = y[c] + h * (A61 * k[0, c] + A62 * k[1, c] + A63 * k[2, c]
                                  + A64 * k[3, c] + A65 * k[4, c])
        return 1.0
    end_point(h, y, k, ytmp)
    return 1.0


@njit(cache=True, inline="always")
def end_point(h, y, k, out):
    """The step's order-5 solution y + h Σ b_j k_j (FSAL: the argument of stage 7)."""
    for c in range(y.size):
        out[c] = y[c] + h * (A71 * k[0, c] + A73 * k[2, c] + A74 * k[3, c] + A75 * k[4, c]
                             + A76 * k[5, c])


@njit(cache=True, inline="always")
def stored_state(theta, t_step, h_step, cur, have_cur, ring, out):
    """y(θ) for θ after the initial history: a stored step, the current step's continuous
    extension (``have_cur``) or the newest stored step extrapolated (the first guess of an
    overlapping step). Returns False when θ lies in the initial history (``out`` untouched)."""
    r_t, r_h, r_coef, first, count, cap = ring
    dim = out.size
    if theta <= 0.0 and (count == 0 or theta < r_t[first]):
        return False
    if theta <= t_step and count > 0:
        k = ring_find(r_t, r_h, first, count, cap, theta)
        s = (theta - r_t[k]) / r_h[k]
        for c in range(dim):
            out[c] = eval_dense(r_coef, k, s, c)
        return True
    if have_cur:
        s = (theta - t_step) / h_step
        for c in range(dim):
            out[c] = eval_dense(cur, 0, s, c)
        return True
    if count > 0:
        k = (first + count - 1) % cap
        s = (theta - r_t[k]) / r_h[k]
        for c in range(dim):
            out[c] = eval_dense(r_coef, k, s, c)
        return True
    return False


@njit(cache=True, inline="always")
def error_scale(n, y, ynew, rtol, atol, sc):
    """Weights of the error norm. Positions are weighed relative to the leader's, so the
    tolerance applies to spacings (m), not to absolute positions that grow with time."""
    for c in range(y.size):
        if c < n:
            a = abs(y[c] - y[0]) if c > 0 else 0.0
            b = abs(ynew[c] - ynew[0]) if c > 0 else 0.0
        else:
            a = abs(y[c])
            b = abs(ynew[c])
        sc[c] = atol + rtol * max(a, b)


@njit(cache=True, inline="always")
def error_norm(n, h, y, ynew, k, rtol, atol, sc):
    """RMS of the embedded error estimate in units of the tolerance (1e10 if not finite)."""
    error_scale(n, y, ynew, rtol, atol, sc)
    dim = y.size
    err = 0.0
    for c in range(dim):
        e = h * (E1 * k[0, c] + E3 * k[2, c] + E4 * k[3, c] + E5 * k[4, c] + E6 * k[5, c]
                 + E7 * k[6, c])
        err += (e / sc[c]) ** 2
    err = np.sqrt(err / dim)
    return err if np.isfinite(err) else 1e10


@njit(cache=True, inline="always")
def plan_step(t, h, t_end, breakpoints, bp_idx):
    """The next step from ``t``: (h, target, lands, bp_idx). The step lands on the next
    breakpoint (or ``t_end``) when it would reach it, and is halved to avoid a sliver step."""
    n_bp = breakpoints.size
    while bp_idx < n_bp and breakpoints[bp_idx] <= t * (1.0 + 1e-13) + 1e-14:
        bp_idx += 1
    target = t_end
    if bp_idx < n_bp and breakpoints[bp_idx] < t_end:
        target = breakpoints[bp_idx]
    lands = False
    if t + h >= target - 1e-12 * max(1.0, abs(target)):
        h = target - t
        lands = True
    elif t + 2.0 * h > target:
        h = 0.5 * (target - t)
    return h, target, lands, bp_idx


@njit(cache=True, inline="always")
def ring_store(ring, t, h, coef, horizon):
    """Drop stored steps that end before ``horizon`` (no delayed argument reaches them), store
    step [t, t+h] with coefficients ``coef``. The ring has room: :func:`advance` returns to
    Python to have it grown (:func:`grown_ring`) before a step that could fill it.

    The callers pass ``t − τ_max``: the output samples inside the step just taken read the
    solution at their own time minus the delay, which may lie up to h before t + h − τ_max.
    (Dropping up to t + h − τ_max made those samples extrapolate an older step: the recorded
    command and throttle were off by ≈ 1e-7 relative, the trajectories were not affected.)

    ``ring`` = (step start times, step lengths, CONTD5 coefficients, index of the oldest
    step, number of steps, capacity): a ring buffer of the accepted steps. Returns the new
    ring and the slot the step was stored in."""
    r_t, r_h, r_coef, first, count, cap = ring
    while count > 1 and r_t[first] + r_h[first] < horizon:
        first = (first + 1) % cap
        count -= 1
    slot = (first + count) % cap
    r_t[slot] = t
    r_h[slot] = h
    for q in range(coef.shape[0]):
        for c in range(coef.shape[1]):
            r_coef[slot, q, c] = coef[q, c]
    return (r_t, r_h, r_coef, first, count + 1, cap), slot


@njit(cache=True, inline="always")
def rejected_step(h, err, converged, rho):
    """Step after a rejection: shortened by the error controller, or, if the overlap iteration
    did not converge, by the observed contraction factor towards RHO_TARGET."""
    if not converged:
        return h * min(0.5, RHO_TARGET / max(rho, 1e-3))
    return h * max(0.2, 0.9 * err ** -0.2)


@njit(cache=True, inline="always")
def accepted_step(h, err, facmax, h_max, rho):
    """Step after an acceptance: factor 0.9·err^(−1/5) within [0.2, facmax], and at most
    h·RHO_GROWTH/ρ after an overlapping step whose iteration contracted by ρ per pass."""
    if err < 1e-10:
        fac = facmax
    else:
        fac = min(facmax, max(0.2, 0.9 * err ** -0.2))
    h_new = min(h * fac, h_max)
    if rho > 0.0:
        h_new = min(h_new, h * RHO_GROWTH / rho)
    return h_new


@njit(cache=True, inline="always")
def overlap_cost(iter_cost, overlap, step_iters):
    """Running mean of the iterations an overlapping step costs (forgotten slowly over steps
    without overlap, so that longer steps are tried again)."""
    if overlap:
        return 0.5 * (iter_cost + step_iters)
    return 0.8 * iter_cost


@njit(cache=True, inline="always")
def tau_step(h, iter_cost, tau_next):
    """A step longer than the delay costs 1 + iter_cost evaluations of the stages, steps of
    length τ one each: take τ when fewer are needed for the same span."""
    if tau_next < h < (1.0 + iter_cost) * tau_next:
        return tau_next
    return h


@njit(cache=True, inline="always")
def begin_pass(h, y, ynew, k, cur, x_cur, ynew_prev):
    """Before a pass of the overlap iteration: keep the stages (for the mixing) and the end
    point, and build the continuous extension the pass reads the delayed values from."""
    for r in range(6):
        for c in range(y.size):
            x_cur[r, c] = k[r + 1, c]
    _dense_coefficients(y, ynew, k, h, cur)
    copy_into(ynew, ynew_prev)


@njit(cache=True, inline="always")
def end_pass(it, n, h, y, ynew, ynew_prev, k, mix, sc, tol, rho, prev_change):
    """After pass ``it`` (0-based) of the overlap iteration: the change of the end point in
    units of the tolerance, the contraction factor ρ seen so far, and, if not converged, the
    Anderson(1) mixing of the stages and the end point they give.

    ``mix`` = (stages of the iterate, previous stages, previous residual), ``tol`` = (rtol,
    atol). Returns ``(converged, rho, change)``."""
    x_cur, g_prev, r_prev = mix
    change = iteration_change(n, y, ynew, ynew_prev, tol[0], tol[1], sc)
    if it > 0 and prev_change > 0.0:
        rho = max(rho, change / prev_change)
    if change < ITERATION_TOLERANCE:
        return True, rho, change
    _anderson_mix(k, x_cur, g_prev, r_prev, sc, it > 0)
    end_point(h, y, k, ynew)
    return False, rho, change


@njit(cache=True, inline="always")
def iteration_change(n, y, ynew, ynew_prev, rtol, atol, sc):
    """Largest change of the step's end point between two iterates, in units of the tolerance."""
    error_scale(n, y, ynew, rtol, atol, sc)
    change = 0.0
    for c in range(y.size):
        change = max(change, abs(ynew[c] - ynew_prev[c]) / sc[c])
    return change


@njit(cache=True, inline="always")
def diverged(n, y, offset, headway, div_pos, div_speed):
    """Spacing or speed error beyond the blow-up thresholds, or a non-finite state."""
    for i in range(n):
        if not (np.isfinite(y[i]) and np.isfinite(y[n + i]) and np.isfinite(y[2 * n + i])):
            return True
        if i > 0 and (abs(y[i] + offset[i] + headway * i * y[n + i] - y[0]) > div_pos
                      or abs(y[n + i] - y[n]) > div_speed):
            return True
    return False



@njit(**NO_REFCOUNT)
def standstill_roots(P, mode, ynew, cur, ev, roots):
    """Where in the step just taken (ending in ``ynew``, continuous extension ``cur``) each
    vehicle's standstill event function crosses zero upwards: the fraction of the step into
    ``roots`` (2.0 where it is not positive at the end: no switch); returns the earliest.
    Bisection to the last bit of the fraction on the continuous extension (order 4), with
    ``ev`` as the buffer of the vehicle's interpolated speed and third state."""
    n = P.n
    earliest = 2.0
    for j in range(n):
        roots[j] = 2.0
        if mode[j] == NO_STANDSTILL:
            continue
        moving = mode[j] == MOVING
        if standstill_event(P, moving, j, ynew) <= 0.0:
            continue
        lo = 0.0
        hi = 1.0
        for _ in range(53):
            mid = 0.5 * (lo + hi)
            ev[n + j] = eval_dense(cur, 0, mid, n + j)
            ev[2 * n + j] = eval_dense(cur, 0, mid, 2 * n + j)
            if standstill_event(P, moving, j, ev) > 0.0:
                hi = mid
            else:
                lo = mid
        roots[j] = hi
        earliest = min(earliest, hi)
    return earliest


@njit(**NO_REFCOUNT)
def landing_roots(mode, located, roots):
    """At the step that lands on a located switch: the vehicles it was located for
    (``located``) switch at the step's end — a stopping one always, one moving off if its
    acceleration did turn positive — and never make the step be retaken again (their root
    in the landing step is where the step's own error puts it, a local error before its end;
    retaking for it would march towards the start by that much each time). Returns the
    earliest root left; clears ``located``."""
    earliest = 2.0
    for j in range(mode.size):
        if located[j]:
            if mode[j] == MOVING or roots[j] <= 1.0:
                roots[j] = 1.0
            located[j] = 0
        earliest = min(earliest, roots[j])
    return earliest


@njit(**NO_REFCOUNT)
def switch_modes(n, mode, roots, upto, y, t, log, count):
    """Switch every vehicle whose event lies at or before the fraction ``upto`` of the step
    (``roots``, from :func:`standstill_roots`) at time ``t``, in state ``y``
    (:func:`platoonlab.model._platoon.switch_mode`). Each switch is appended to ``log``
    (rows: time s, vehicle, new mode; ``count`` rows used; :func:`advance` returns to Python
    to have it grown while fewer than n rows are free); returns the new count."""
    for j in range(n):
        if roots[j] <= upto:
            log[count, 0] = t
            log[count, 1] = j
            log[count, 2] = switch_mode(n, mode, j, y)
            count += 1
    return count


@njit(cache=True)
def _record_samples(P, t, h, t_new, slot, r_coef, samples, next_send, state):
    """Store every vehicle's measured (x, v, a) + noise at its send times in (t, t_new]
    (``state``: scratch of the state's size)."""
    n = P.n
    pk = P.packets
    beacons = pk.send_times.shape[1]
    for j in range(n):
        while next_send[j] < beacons:
            k = next_send[j]
            ts = pk.send_times[j, k]
            if ts > t_new * (1.0 + 1e-14) + 1e-14:
                break
            frac = (ts - t) / h
            for c in (j, n + j, 2 * n + j):
                state[c] = eval_dense(r_coef, slot, frac, c)
            if P.law.state_offset >= 0:
                c = P.law.state_offset + j
                state[c] = eval_dense(r_coef, slot, frac, c)
            sent = transmitted_acceleration(P.law, n, j, state, state_acceleration(P, j, state))
            samples[j, k, 0] = state[j] + pk.noise[j, k, 0]
            samples[j, k, 1] = state[n + j] + pk.noise[j, k, 1]
            samples[j, k, 2] = sent + pk.noise[j, k, 2]
            next_send[j] += 1


@njit(cache=True)
def _deliver(P, t_new, ev_idx, samples, held):
    """Apply the packets arriving up to ``t_new``: a link keeps its newest packet."""
    pk = P.packets
    while ev_idx < pk.arrival.size and pk.arrival[ev_idx] <= t_new * (1.0 + 1e-13) + 1e-14:
        q = pk.link[ev_idx]
        j = pk.sender[ev_idx]
        k = pk.beacon[ev_idx]
        sent = pk.send_times[j, k]
        if sent >= held[3, q]:
            held[0, q] = samples[j, k, 0]
            held[1, q] = samples[j, k, 1]
            held[2, q] = samples[j, k, 2]
            held[3, q] = sent
        ev_idx += 1
    return ev_idx


@njit(cache=True)
def _initial_packets(P, held):
    """The held packets before the first arrival (into ``held``): every link's sender at
    t = 0."""
    n = P.n
    y0 = P.history.y0
    link_sender = P.packets.link_sender
    for q in range(link_sender.size):
        j = link_sender[q]
        held[0, q] = y0[j]
        held[1, q] = y0[n + j]
        held[2, q] = transmitted_acceleration(P.law, n, j, y0, state_acceleration(P, j, y0))
        held[3, q] = 0.0


@njit(cache=True, inline="always")
def _store(outputs, row, y, sig, mode):
    """The outputs (Y, U, ALPHA, SAT, STOPPED) at sample ``row``: the state, the signals (u,
    α, saturation) and whether each vehicle stands."""
    Y, U, ALPHA, SAT, STOP = outputs
    copy_into(y, Y[row])
    copy_into(sig[0], U[row])
    copy_into(sig[1], ALPHA[row])
    copy_into(sig[2], SAT[row])
    for j in range(mode.size):
        STOP[row, j] = 1 if mode[j] == STOPPED else 0


Run = namedtuple("Run", ["clock", "counts", "y", "k", "ring_t", "ring_h", "ring_coef", "held",
                         "mode", "located", "switches", "samples", "next_send", "outputs",
                         "scratch"])
Run.__doc__ = """Everything a run carries from one call of :func:`advance` to the next:
``clock`` = (t s, next step h s, facmax, iter_cost, time of a located standstill switch the
next step lands on s (inf: none)), ``counts`` (indexed by the ``C_*`` constants), the state
``y``, the stages ``k`` (``k[0]`` is the FSAL stage of the next step), the ring of stored
steps (start times, lengths, CONTD5 coefficients), the held packets, every vehicle's
standstill mode, the vehicles the located switch is for (:func:`landing_roots`) and the log of
the switches (:func:`switch_modes`), the recorded samples and next send index of sampled
communication, the outputs (Y, U, ALPHA, SAT, STOPPED), and the loop's scratch arrays
(:func:`new_run`; :func:`advance` allocates nothing)."""

(C_OUT, C_BP, C_STATUS, C_STEPS, C_REJECTED, C_ITERATIONS, C_NEED_K1, C_EVENT, C_RING_FIRST,
 C_RING_COUNT, C_STARTED, C_DONE, C_SWITCHES) = range(13)
"""Indices of ``Run.counts``."""

CHUNK_WORK = 4_000_000
"""Steps × state components one call of :func:`advance` takes at most before it returns to
Python (which then handles signals such as Ctrl-C): 0.1–1 s of work."""


def new_run(P, t_out, standstill):  # type: ignore[no-untyped-def]
    """The :class:`Run` of model ``P`` before its first step, sampled at ``t_out``, with
    standstill modelled if ``standstill``."""
    n = P.n
    dim = P.history.y0.size
    n_out = t_out.size
    cap = 64
    counts = np.zeros(13, dtype=np.int64)
    n_links = P.packets.link_sender.size
    # ynew, error weights sc, the current step's CONTD5 coefficients, ynew_prev, the mixing's
    # (stages of the iterate, previous stages, previous residual), stage argument ytmp,
    # delayed state z, workspace ws, signals sig, scratch state of _record_samples, the
    # standstill roots and event buffer
    scratch = (np.empty(dim), np.empty(dim), np.zeros((1, 5, dim)), np.empty(dim),
               (np.empty((6, dim)), np.empty((6, dim)), np.empty((6, dim))), np.empty(dim),
               np.empty(dim), np.zeros((WORKSPACE_ROWS, n + P.links.indices.size + n_links)),
               np.zeros((3, n)), np.empty(dim), np.full(n, 2.0), np.zeros(dim))
    clock = np.array([0.0, 0.0, 0.0, 0.0, np.inf])
    return Run(clock, counts, P.history.y0.copy(), np.zeros((7, dim)), np.zeros(cap),
               np.ones(cap), np.zeros((cap, 5, dim)), np.zeros((4, n_links)),
               initial_modes(P, standstill), np.zeros(n, dtype=np.int64),
               np.zeros((4 * n, 3)), np.zeros(P.packets.noise.shape),
               np.zeros(n, dtype=np.int64),
               (np.full((n_out, dim), np.nan), np.full((n_out, n), np.nan),
                np.full((n_out, n), np.nan), np.zeros((n_out, n)),
                np.zeros((n_out, n), dtype=np.int8)), scratch)


def grown_switches(run):  # type: ignore[no-untyped-def]
    """``run`` with its log of standstill switches twice as large."""
    log = np.zeros((2 * run.switches.shape[0], 3))
    log[:run.switches.shape[0]] = run.switches
    return run._replace(switches=log)


def grown_ring(run):  # type: ignore[no-untyped-def]
    """``run`` with its ring of stored steps twice as large (oldest step first)."""
    c = run.counts
    cap = run.ring_t.size
    order = (c[C_RING_FIRST] + np.arange(c[C_RING_COUNT])) % cap
    ring_t = np.zeros(2 * cap)
    ring_h = np.ones(2 * cap)
    ring_coef = np.zeros((2 * cap, *run.ring_coef.shape[1:]))
    ring_t[:order.size] = run.ring_t[order]
    ring_h[:order.size] = run.ring_h[order]
    ring_coef[:order.size] = run.ring_coef[order]
    c[C_RING_FIRST] = 0
    return run._replace(ring_t=ring_t, ring_h=ring_h, ring_coef=ring_coef)


@contextmanager
def deferred_interrupts() -> Iterator[Callable[[], None]]:
    """Hold SIGINT while compiled code runs; the yielded ``check()`` delivers a held one.

    A :class:`KeyboardInterrupt` raised while numba's dispatcher converts the arguments or the
    results of a compiled call can crash the process (SIGSEGV, issue 15). Inside the block a
    SIGINT is only recorded; ``check()``, called between compiled calls, hands it to the
    handler that was in force before (by default: :class:`KeyboardInterrupt` raised there, in
    plain Python). Outside the main thread nothing is changed."""
    pending: list[int] = []

    def hold(signum: int, _frame: object) -> None:
        pending.append(signum)

    previous = (signal.getsignal(signal.SIGINT)
                if threading.current_thread() is threading.main_thread() else None)
    if previous is None:  # not the main thread, or a handler not installed from Python
        yield lambda: None
        return

    def check() -> None:
        if pending:
            pending.clear()
            signal.signal(signal.SIGINT, previous)
            signal.raise_signal(signal.SIGINT)  # raises here if the previous handler does
            signal.signal(signal.SIGINT, hold)

    signal.signal(signal.SIGINT, hold)
    try:
        yield check
    finally:
        signal.signal(signal.SIGINT, previous)


def compile_now(dispatcher: Any, args: tuple[Any, ...]) -> None:
    """Compile ``dispatcher`` for the types of ``args`` (or load it from numba's cache) now,
    in plain Python, where a Ctrl-C acts at once. Inside :func:`deferred_interrupts` the first
    call would compile, and a SIGINT would be held for the whole compile (minutes when the
    cache is cold). numba's internal "pedantic check" warnings of the compile (about its own
    SSA pass, not the user's scenario) are not shown."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaIRAssumptionWarning)
        dispatcher.compile(tuple(dispatcher.typeof_pyval(a) for a in args))


def integrate(P, t_end, tols, breakpoints, t_out, div, max_steps,  # type: ignore[no-untyped-def]
              standstill=False):
    """Integrate the closed loop of model ``P`` from 0 to ``t_end`` (s); sample at ``t_out``.

    The compiled loop (:func:`advance`) returns to Python every :data:`CHUNK_WORK` / dim steps
    with its whole state (and when its ring of stored steps is full, to have it grown) and is
    resumed, so that a long run can be interrupted (Ctrl-C raises
    :class:`KeyboardInterrupt` between two calls, see :func:`deferred_interrupts`) without
    changing a single bit of the result.

    Parameters
    ----------
    P : NonlinearPlatoon or LinearPlatoon
        The model (:mod:`platoonlab.model`); its ``history.y0`` is the initial state.
    t_end : float
        End time, s.
    tols : tuple
        (rtol, atol, initial step s, maximum step s).
    breakpoints : ndarray
        Discontinuity points of the solution in (0, t_end], s, sorted.
    t_out : ndarray
        Sample times, s, sorted.
    div : tuple
        Blow-up thresholds on |position error| (m) and |speed error| (m/s).
    max_steps : int
        Accepted plus rejected steps after which the run stops (steps retaken to end at a
        standstill switch count as rejected).
    standstill : bool
        Whether cars stop (:func:`platoonlab.model._platoon.hold_stopped`): their speed
        clamps at 0, a switch located as an event (module docstring).

    Returns
    -------
    tuple
        ``(Y, U, ALPHA, SAT, STOPPED, switches, n_filled, status, t_stop, n_steps,
        n_rejected, n_iterations)``: the sampled states, commands u (m/s³), inputs α (N),
        saturation flags, standstill flags (1: the vehicle stands) and the standstill
        switches (rows: time s, vehicle, new mode).
    """
    run = new_run(P, t_out, standstill)
    chunk = max(1, CHUNK_WORK // run.y.size)
    compile_now(advance, (P, t_end, tols, breakpoints, t_out, div, max_steps, run, chunk))
    with deferred_interrupts() as check_interrupt:
        while not run.counts[C_DONE]:
            if run.counts[C_RING_COUNT] == run.ring_t.size:
                run = grown_ring(run)
            if run.counts[C_SWITCHES] + run.mode.size > run.switches.shape[0]:
                run = grown_switches(run)
            advance(P, t_end, tols, breakpoints, t_out, div, max_steps, run, chunk)
            check_interrupt()
    c = run.counts
    Y, U, ALPHA, SAT, STOP = run.outputs
    return (Y, U, ALPHA, SAT, STOP, run.switches[:c[C_SWITCHES]], int(c[C_OUT]),
            int(c[C_STATUS]), float(run.clock[0]), int(c[C_STEPS]), int(c[C_REJECTED]),
            int(c[C_ITERATIONS]))


@njit(**NO_REFCOUNT)
def advance(P, t_end, tols, breakpoints, t_out, div, max_steps, run, budget):
    """Continue the :class:`Run` of model ``P`` (arguments as :func:`integrate`) in place for
    at most ``budget`` accepted plus rejected steps, or until its ring of stored steps is full;
    ``counts[C_DONE]`` is set when the run ended.

    Compiled without numba's reference counting, as :func:`closed_loop_rhs`: every array
    comes from the caller (:func:`new_run`, :func:`grown_ring`) and outlives the call.
    With reference counting, the model record and the tuples passed to every inlined helper
    cost an atomic increment and decrement per array at every stage and output sample."""
    rtol, atol, h_init, h_max = tols
    n = P.n
    dim = run.y.size
    n_out = t_out.size
    outputs = run.outputs
    counts = run.counts
    ring = (run.ring_t, run.ring_h, run.ring_coef, counts[C_RING_FIRST], counts[C_RING_COUNT],
            run.ring_t.size)
    horizon = P.delay.horizon

    y = run.y
    held = run.held
    ynew, sc, cur, ynew_prev, mix, ytmp, z, ws, sig, state, roots, ev = run.scratch
    mode = run.mode
    located = run.located
    switches = run.switches
    n_switches = counts[C_SWITCHES]
    standstill = False
    for j in range(n):
        if mode[j] != NO_STANDSTILL:
            standstill = True
    work = (run.k, ytmp, z)
    shared = by_reference((P, held, mode, ws, sig))
    k = run.k
    samples = run.samples
    next_send = run.next_send

    t, h, facmax, iter_cost, t_event = run.clock
    out_idx = counts[C_OUT]
    not_left = t > t_end  # False, typed as a plain bool: a literal would compile the
    # right-hand side a second time
    if not counts[C_STARTED]:  # outputs at t = 0 (and any t_out <= 0)
        _initial_packets(P, held)
        history_state(P, -delay_value(0.0, not_left, P.delay), z)
        closed_loop_rhs(shared, 0.0, not_left, y, z, k[0])
        while out_idx < n_out and t_out[out_idx] <= 0.0:
            _store(outputs, out_idx, y, sig, mode)
            out_idx += 1
        h = min(h_init, h_max, t_end)
        facmax = 5.0
        counts[C_STARTED] = 1

    bp_idx = counts[C_BP]
    status = counts[C_STATUS]
    n_steps = counts[C_STEPS]
    n_rej = counts[C_REJECTED]
    n_iter_total = counts[C_ITERATIONS]
    need_k1 = counts[C_NEED_K1] != 0
    ev_idx = counts[C_EVENT]
    stop = n_steps + n_rej + budget
    done = True
    instant_switches = 0  # standstill switches made at the current t without a step
    while t < t_end:
        if n_steps + n_rej >= max_steps:
            status = STATUS_MAXSTEPS
            break
        if (n_steps + n_rej >= stop or ring[4] == ring[5]
                or n_switches + n > switches.shape[0]):
            done = False
            break
        h, target, lands, bp_idx = plan_step(t, h, t_end, breakpoints, bp_idx)
        at_switch = t_event < target and t + h >= t_event - 1e-12 * max(1.0, abs(t_event))
        if at_switch:
            h = t_event - t  # end the step at the located standstill switch
            target = t_event
            lands = True
        if h <= 1e-13 * max(1.0, abs(t)):
            status = STATUS_UNDERFLOW
            break
        if need_k1:
            theta = t - delay_value(t, not_left, P.delay)
            delayed_state(P, theta, t, h, cur, False, ring, z)
            closed_loop_rhs(shared, t, not_left, y, z, k[0])
            need_k1 = False

        overlap = False
        converged = True
        step_iters = 0
        rho = 0.0
        prev_change = 0.0
        # pass 0 is the explicit step; passes 1..12 iterate an overlapping step on its own
        # continuous extension (one loop, so that the stages are compiled once)
        for sweep in range(13):
            if sweep > 0:
                if not overlap:
                    break
                n_iter_total += 1
                step_iters += 1
                begin_pass(h, y, ynew, k, cur, mix[0], ynew_prev)
            for s in range(1, 7):
                if _stage(P, shared, s, t, h, y, lands, cur, sweep > 0, ring, work):
                    overlap = True
            copy_into(ytmp, ynew)
            if sweep > 0:
                converged, rho, prev_change = end_pass(sweep - 1, n, h, y, ynew, ynew_prev, k,
                                                       mix, sc, (rtol, atol), rho,
                                                       prev_change)
                if converged:
                    break
        err = error_norm(n, h, y, ynew, k, rtol, atol, sc)
        if err > 1.0 or not converged:
            n_rej += 1
            h = rejected_step(h, err, converged, rho)
            facmax = 1.0
            continue

        _dense_coefficients(y, ynew, k, h, cur)
        s_event = 2.0
        if standstill and instant_switches <= 2 * n:
            s_event = standstill_roots(P, mode, ynew, cur, ev, roots)
            if at_switch:
                s_event = landing_roots(mode, located, roots)
            if s_event <= 1.0 and s_event * h <= EVENT_AT_START * max(1.0, abs(t)):  # at t
                n_switches = switch_modes(n, mode, roots, s_event + EVENT_SNAP, y, t, switches,
                                          n_switches)
                instant_switches += 1
                need_k1 = True
                continue
            if s_event < 1.0 - EVENT_SNAP:  # inside: retake the step to end at the switch
                t_event = t + s_event * h
                for j in range(n):
                    located[j] = 1 if roots[j] <= s_event + EVENT_SNAP else 0
                h = t_event - t
                n_rej += 1
                continue

        # --- accept ---------------------------------------------------------------------
        n_steps += 1
        instant_switches = 0
        ring, slot = ring_store(ring, t, h, cur[0], t - horizon - 1e-9)
        r_coef = ring[2]
        t_new = target if lands else t + h
        while out_idx < n_out and t_out[out_idx] <= t_new * (1.0 + 1e-14) + 1e-14:
            to = t_out[out_idx]
            _sample(P, shared, to, to == t_new and lands, t, h, t_new, slot, cur, ring, work)
            _store(outputs, out_idx, ytmp, sig, mode)
            out_idx += 1
        if P.packets.sampled:
            _record_samples(P, t, h, t_new, slot, r_coef, samples, next_send, state)
            ev_idx = _deliver(P, t_new, ev_idx, samples, held)

        copy_into(ynew, y)
        for c in range(dim):
            k[0, c] = k[6, c]
        t = t_new
        if lands:
            need_k1 = True
            t_event = np.inf
        if s_event <= 1.0:  # switches at the step's end
            n_switches = switch_modes(n, mode, roots, 1.0, y, t, switches, n_switches)
            need_k1 = True
        if diverged(n, y, P.law.offset, P.law.headway, div[0], div[1]):
            status = STATUS_DIVERGED
            break
        h = accepted_step(h, err, facmax, h_max, rho)
        facmax = 5.0
        iter_cost = overlap_cost(iter_cost, overlap, step_iters)
        if iter_cost > 0.0 and not P.packets.sampled:
            h = tau_step(h, iter_cost, delay_value(t, not_left, P.delay))

    run.clock[0] = t
    run.clock[1] = h
    run.clock[2] = facmax
    run.clock[3] = iter_cost
    run.clock[4] = t_event
    counts[C_OUT] = out_idx
    counts[C_BP] = bp_idx
    counts[C_STATUS] = status
    counts[C_STEPS] = n_steps
    counts[C_REJECTED] = n_rej
    counts[C_ITERATIONS] = n_iter_total
    counts[C_NEED_K1] = 1 if need_k1 else 0
    counts[C_EVENT] = ev_idx
    counts[C_RING_FIRST] = ring[3]
    counts[C_RING_COUNT] = ring[4]
    counts[C_DONE] = 1 if done else 0
    counts[C_SWITCHES] = n_switches
