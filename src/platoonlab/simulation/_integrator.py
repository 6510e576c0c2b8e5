"""The integrator: compiled (numba) Dormand–Prince 5(4) for the closed-loop platoon DDE.

One loop serves every model of :mod:`platoonlab.model` (the nonlinear vehicle model and the
exactly linearised one), every control law and every entry point (:func:`platoonlab.simulate`,
:func:`platoonlab.simulate_batch`, sweeps). It is compiled once, for every model: it reaches
the model only through the model's compiled parts (:mod:`platoonlab.simulation._parts`), by
their addresses (:mod:`platoonlab._abi`): the right-hand side, and the vehicle function that
gives a vehicle's acceleration and what it transmits. This module only integrates. The
readable reference it is diffed against is :mod:`platoonlab.simulation._reference`.

Method
------
Explicit Runge–Kutta pair of Dormand & Prince (1980), order 5 with an embedded order-4 error
estimate, local extrapolation and FSAL (the tableau is data: :data:`TABLEAU_A` and the rows
below it); the continuous extension of order 4 (Hairer, Nørsett & Wanner, *Solving ODEs I*,
§II.6, ``CONTD5``) is kept for every accepted step and is the *history* the delayed terms are
read from. For a retarded DDE with a continuous extension of order q = 4 and a pair of order
p = 5 the global order is min(p, q + 1) = 5 (Bellen & Zennaro, *Numerical Methods for Delay
Differential Equations*, 2003, Thm. 4.1.2), provided the steps hit the discontinuity points
of the solution up to order p; those are supplied in ``breakpoints``.

Delays shorter than the step (including vanishing delays, τ(t) → 0): when a stage needs the
solution at ``θ = t_s − τ(t_s)`` inside the current step, the step is solved by fixed-point
iteration (with Anderson(1) mixing) on its own continuous extension (first guess: the previous
step's extension extrapolated), as in RADAR5/dde23-style overlapping steps.

Sampled communication: the held packets are constant between arrivals, so the closed loop is
an ODE there; steps land on every arrival, where :func:`deliver_packets` updates the packets.

Standstill is an event located on the continuous extension: a step in which a vehicle's
event function (:func:`platoonlab.model._standstill.standstill_event`: −v while it moves, its
drivetrain's acceleration while it stands) turns positive is retaken to end where it crosses
zero (bisection, :func:`standstill_roots`), and the vehicle's mode switches there
(:func:`switch_modes`; a stopping car's speed is set to exactly 0, so it stays 0).

Structure: :func:`advance` is the loop; a step is tried by :func:`try_step` (its stages, the
overlap iteration and the error estimate), kept by :func:`accept_step` (continuous extension,
ring of stored steps, output samples, packets) and sampled by :func:`record_samples`.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from platoonlab._abi import by_reference, call_rhs, call_vehicle, dereference
from platoonlab._interrupts import deferred_interrupts
from platoonlab._jit_cache import compile_notice
from platoonlab.delays._compiled import delay_value
from platoonlab.model._history import history_state
from platoonlab.model._standstill import (
    EVENT_AT_START,
    EVENT_SNAP,
    MOVING,
    NO_STANDSTILL,
    STOPPED,
    standstill_event,
    switch_mode,
)
from platoonlab.simulation._progress import run_progress

FloatArray = npt.NDArray[np.float64]

NO_REFCOUNT: dict[str, Any] = {"cache": True, "_nrt": False, "error_model": "numpy"}
"""numba options of the loop's functions: cached, without numba's reference counting (they
allocate nothing and keep no array beyond the call; every array comes from :func:`new_run`),
and with NumPy's error model (a float division by zero gives inf or nan, which the loop sees as
a blow-up: numba's default Python model checks every division for a ``ZeroDivisionError``, and a
function that can raise is not inlined by LLVM into its callers)."""

# --- Dormand–Prince 5(4) tableau -----------------------------------------------------------
TABLEAU_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
    [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
    [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
])
"""Row s: the coefficients a_sj of stage s's argument (s = 1..6), row 6 the order-5 weights
b_j (FSAL: the argument of stage 7)."""
TABLEAU_C = np.array([0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0])
"""c_s: stage s is evaluated at t + c_s h."""
TABLEAU_E = np.array([71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0,
                      -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0])
"""Weights of the embedded error estimate (order 5 minus order 4) on k_1..k_7."""
TABLEAU_D = np.array([-12715105075.0 / 11282082432.0, 0.0, 87487479700.0 / 32700410799.0,
                      -10690763975.0 / 1880347072.0, 701980252875.0 / 199316789632.0,
                      -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0])
"""Hairer's ``CONTD5`` weights of the fifth dense-output coefficient on k_1..k_7."""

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
MAX_PASSES = 12
"""Passes of the overlap iteration after the explicit one before a step counts as failed."""

STATUS_OK, STATUS_DIVERGED, STATUS_UNDERFLOW, STATUS_MAXSTEPS = 0, 1, 2, 3

OPS_RHS, OPS_VEHICLE, OPS_CONTEXT = range(3)
"""Indices of the model's compiled parts in ``ops`` (:class:`~platoonlab.simulation._parts.RunParts`)."""


# --- small helpers --------------------------------------------------------------------------
# The helpers of a sample and of a delayed value (copy_into, eval_dense, ring_find,
# stored_state, delayed_state, store_sample) are inlined at numba's IR level: measured on the
# seed's platoon at its default 6,001 samples, the loop 2.78 -> 2.50 ms (best of 150, CPU),
# for a cold compile of the loop 26.6 -> 29.3 s (benchmarks/bench_core.py).
@njit(**NO_REFCOUNT, inline="always")
def copy_into(src, out):  # type: ignore[no-untyped-def]
    """``out[:] = src`` (vectors) element by element: allocates nothing (numba's slice
    assignment may copy ``src`` first)."""
    for c in range(out.size):
        out[c] = src[c]


@njit(**NO_REFCOUNT, inline="always")
def eval_dense(coef, k, theta_frac, comp):  # type: ignore[no-untyped-def]
    """Continuous extension of stored step ``k`` at fraction ``theta_frac`` for component
    ``comp``."""
    s = theta_frac
    s1 = 1.0 - s
    return coef[k, 0, comp] + s * (coef[k, 1, comp] + s1 * (coef[k, 2, comp]
                                   + s * (coef[k, 3, comp] + s1 * coef[k, 4, comp])))


@njit(**NO_REFCOUNT)
def combine(weights, k, last, out):  # type: ignore[no-untyped-def]
    """``out = Σ_{j<last} weights[j] k[j]`` (vectors), the terms added in the order of j and
    zero weights skipped: the same operations as the sum written out."""
    first = True
    for j in range(last):
        w = weights[j]
        if w == 0.0:
            continue
        if first:
            for c in range(out.size):
                out[c] = w * k[j, c]
            first = False
        else:
            for c in range(out.size):
                out[c] += w * k[j, c]


@njit(**NO_REFCOUNT)
def stage_state(s, h, y, k, ytmp):  # type: ignore[no-untyped-def]
    """Stage argument Y_s = y + h Σ a_sj k_j of stage ``s`` (1..6; 6 is the order-5 end point)
    into ``ytmp``; returns c_s. Stage 1's single term is multiplied as (h a_21) k_1, the
    others as h (Σ a_sj k_j): the order of the operations that gave the stored regression
    values (``tests/regression/``), bit for bit."""
    if s == 1:
        a21 = TABLEAU_A[1, 0]
        for c in range(ytmp.size):
            ytmp[c] = y[c] + h * a21 * k[0, c]
        return TABLEAU_C[1]
    combine(TABLEAU_A[s], k, s, ytmp)
    for c in range(ytmp.size):
        ytmp[c] = y[c] + h * ytmp[c]
    return TABLEAU_C[s]


@njit(**NO_REFCOUNT, inline="always")
def ring_find(r_t, first, count, cap, theta):  # type: ignore[no-untyped-def]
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


@njit(**NO_REFCOUNT, inline="always")
def stored_state(ring_ref, theta, t_step, h_step, cur, have_cur, out):  # type: ignore[no-untyped-def]
    """y(θ) for θ after the initial history: a stored step, the current step's continuous
    extension (``have_cur``) or the newest stored step extrapolated (the first guess of an
    overlapping step). Returns False when θ lies in the initial history (``out`` untouched).
    ``ring_ref`` points to the ring of stored steps (:func:`ring_store`)."""
    r_t, r_h, r_coef, first, count, cap = dereference(ring_ref)
    dim = out.size
    if theta <= 0.0 and (count == 0 or theta < r_t[first]):
        return False
    if theta <= t_step and count > 0:
        k = ring_find(r_t, first, count, cap, theta)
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


@njit(**NO_REFCOUNT, inline="always")
def delayed_state(plan, ring_ref, theta, t_step, h_step, cur, have_cur, out):  # type: ignore[no-untyped-def]
    """y(θ) from the history, the stored steps (``ring_ref``, see :func:`ring_store`) or the
    current step's continuous extension."""
    if stored_state(ring_ref, theta, t_step, h_step, cur, have_cur, out):
        return
    if theta <= 0.0:
        history_state(plan.history, plan.n, theta, out)
    else:
        y0 = plan.history.y0
        for c in range(out.size):  # allocates nothing (no slice assignment)
            out[c] = y0[c]


# --- one step -------------------------------------------------------------------------------
@njit(**NO_REFCOUNT)
def evaluate_stage(ops, plan, run, ring_ref, s, t, h, left_end, have_cur):  # type: ignore[no-untyped-def]
    """Evaluate stage ``s`` (1..6 → k[s]) of the Dormand–Prince step from the run's state at
    ``t``; ``plan``, ``run`` and ``ring_ref`` point to the :class:`LoopPlan`, the
    :class:`Run` and the ring of stored steps. Returns True if the delayed argument lies
    inside the current step (overlap)."""
    k = run.k
    y = run.y
    ytmp = run.scratch.stage
    z = run.scratch.delayed
    cs = stage_state(s, h, y, k, ytmp)
    ts = t + cs * h
    left = left_end and cs == 1.0
    kk = k[s]
    rhs = ops[OPS_RHS]
    context = ops[OPS_CONTEXT]
    if plan.packets.sampled:  # no delayed argument: the held packets are constant over the step
        call_rhs(rhs, context, ts, left, ytmp, ytmp, kk)
        return False
    tau = delay_value(ts, left, plan.delay)
    theta = ts - tau
    if theta > t and tau <= SMALL_DELAY * h:
        # Delay far below the step: y(t_s − τ) = Y_s − τ·ẏ(t_s) + O(τ²), with ẏ(t_s) from
        # the stage itself evaluated without delay (the RK method of the τ → 0 limit).
        call_rhs(rhs, context, ts, left, ytmp, ytmp, kk)
        for c in range(ytmp.size):
            z[c] = ytmp[c] - tau * kk[c]
        call_rhs(rhs, context, ts, left, ytmp, z, kk)
        return False
    delayed_state(plan, ring_ref, theta, t, h, run.scratch.current, have_cur, z)
    call_rhs(rhs, context, ts, left, ytmp, z, kk)
    return theta > t


@njit(**NO_REFCOUNT)
def dense_coefficients(y, ynew, k, h, cur):  # type: ignore[no-untyped-def]
    """Hairer's CONTD5 coefficients of the step, stored in ``cur[0]``."""
    for c in range(y.size):
        ydiff = ynew[c] - y[c]
        bspl = h * k[0, c] - ydiff
        cur[0, 0, c] = y[c]
        cur[0, 1, c] = ydiff
        cur[0, 2, c] = bspl
        cur[0, 3, c] = ydiff - h * k[6, c] - bspl
    combine(TABLEAU_D, k, 7, cur[0, 4])
    for c in range(y.size):
        cur[0, 4, c] = h * cur[0, 4, c]


@njit(**NO_REFCOUNT)
def anderson_mix(k, x_cur, g_prev, r_prev, sc, have_prev):  # type: ignore[no-untyped-def]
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


@njit(**NO_REFCOUNT)
def error_scale(n, y, ynew, rtol, atol, sc):  # type: ignore[no-untyped-def]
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


@njit(**NO_REFCOUNT)
def error_norm(n, h, y, ynew, k, rtol, atol, sc, e):  # type: ignore[no-untyped-def]
    """RMS of the embedded error estimate in units of the tolerance (1e10 if not finite);
    ``e`` is scratch of the state's size."""
    error_scale(n, y, ynew, rtol, atol, sc)
    combine(TABLEAU_E, k, 7, e)
    dim = y.size
    err = 0.0
    for c in range(dim):
        err += (h * e[c] / sc[c]) ** 2
    err = np.sqrt(err / dim)
    return err if np.isfinite(err) else 1e10


@njit(**NO_REFCOUNT)
def iteration_change(n, y, ynew, ynew_prev, rtol, atol, sc):  # type: ignore[no-untyped-def]
    """Largest change of the step's end point between two iterates, in units of the tolerance."""
    error_scale(n, y, ynew, rtol, atol, sc)
    change = 0.0
    for c in range(y.size):
        change = max(change, abs(ynew[c] - ynew_prev[c]) / sc[c])
    return change


@njit(**NO_REFCOUNT)
def begin_pass(h, y, ynew, k, cur, x_cur, ynew_prev):  # type: ignore[no-untyped-def]
    """Before a pass of the overlap iteration: keep the stages (for the mixing) and the end
    point, and build the continuous extension the pass reads the delayed values from."""
    for r in range(6):
        for c in range(y.size):
            x_cur[r, c] = k[r + 1, c]
    dense_coefficients(y, ynew, k, h, cur)
    copy_into(ynew, ynew_prev)


@njit(**NO_REFCOUNT)
def end_pass(it, n, h, y, ynew, ynew_prev, k, mix, sc, tol, rho, prev_change):  # type: ignore[no-untyped-def]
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
    anderson_mix(k, x_cur, g_prev, r_prev, sc, it > 0)
    stage_state(6, h, y, k, ynew)
    return False, rho, change


@njit(**NO_REFCOUNT)
def try_step(ops, plan, run, ring_ref, t, h, lands):  # type: ignore[no-untyped-def]
    """Take the step [t, t + h] from ``y`` (the FSAL stage in ``k[0]``): its six stages, and if
    a delayed argument falls inside it, the overlap iteration (passes 1..12 iterate the step
    on its own continuous extension; one loop, so that the stages are compiled once).
    ``lands``: the step ends on a breakpoint (left limits at its end).

    Returns ``(err, converged, rho, overlap, passes)``: the error norm, whether the overlap
    iteration converged, its contraction factor and whether and how many passes it took. The
    end point is in the scratch's ``ynew``."""
    scratch = run.scratch
    y = run.y
    ynew = scratch.ynew
    ytmp = scratch.stage
    sc = scratch.weights
    cur = scratch.current
    mix = scratch.mixing
    k = run.k
    n = plan.n
    overlap = False
    converged = True
    passes = 0
    rho = 0.0
    prev_change = 0.0
    for sweep in range(MAX_PASSES + 1):
        if sweep > 0:
            if not overlap:
                break
            passes += 1
            begin_pass(h, y, ynew, k, cur, mix[0], scratch.ynew_prev)
        for s in range(1, 7):
            if evaluate_stage(ops, plan, run, ring_ref, s, t, h, lands, sweep > 0):
                overlap = True
        copy_into(ytmp, ynew)
        if sweep > 0:
            converged, rho, prev_change = end_pass(sweep - 1, n, h, y, ynew, scratch.ynew_prev,
                                                   k, mix, sc, (plan.rtol, plan.atol), rho,
                                                   prev_change)
            if converged:
                break
    err = error_norm(n, h, y, ynew, k, plan.rtol, plan.atol, sc, scratch.state)
    return err, converged, rho, overlap, passes


# --- step size ------------------------------------------------------------------------------
@njit(**NO_REFCOUNT)
def plan_step(t, h, t_end, breakpoints, bp_idx):  # type: ignore[no-untyped-def]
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


@njit(**NO_REFCOUNT)
def rejected_step(h, err, converged, rho):  # type: ignore[no-untyped-def]
    """Step after a rejection: shortened by the error controller, or, if the overlap iteration
    did not converge, by the observed contraction factor towards RHO_TARGET."""
    if not converged:
        return h * min(0.5, RHO_TARGET / max(rho, 1e-3))
    return h * max(0.2, 0.9 * err ** -0.2)


@njit(**NO_REFCOUNT)
def accepted_step(h, err, facmax, h_max, rho):  # type: ignore[no-untyped-def]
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


@njit(**NO_REFCOUNT)
def overlap_cost(iter_cost, overlap, step_iters):  # type: ignore[no-untyped-def]
    """Running mean of the iterations an overlapping step costs (forgotten slowly over steps
    without overlap, so that longer steps are tried again)."""
    if overlap:
        return 0.5 * (iter_cost + step_iters)
    return 0.8 * iter_cost


@njit(**NO_REFCOUNT)
def tau_step(h, iter_cost, tau_next):  # type: ignore[no-untyped-def]
    """A step longer than the delay costs 1 + iter_cost evaluations of the stages, steps of
    length τ one each: take τ when fewer are needed for the same span."""
    if tau_next < h < (1.0 + iter_cost) * tau_next:
        return tau_next
    return h


# --- after a step ---------------------------------------------------------------------------
@njit(**NO_REFCOUNT)
def ring_store(ring, t, h, coef, horizon):  # type: ignore[no-untyped-def]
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


@njit(**NO_REFCOUNT)
def diverged(plan, y):  # type: ignore[no-untyped-def]
    """Spacing or speed error beyond the blow-up thresholds, or a non-finite state."""
    n = plan.n
    offset = plan.offset
    headway = plan.headway
    for i in range(n):
        if not (np.isfinite(y[i]) and np.isfinite(y[n + i]) and np.isfinite(y[2 * n + i])):
            return True
        if i > 0 and (abs(y[i] + offset[i] + headway * i * y[n + i] - y[0]) > plan.div_pos
                      or abs(y[n + i] - y[n]) > plan.div_speed):
            return True
    return False


@njit(**NO_REFCOUNT)
def vehicle_event(ops, moving, j, n, y, sent):  # type: ignore[no-untyped-def]
    """Vehicle ``j``'s standstill event function in state ``y``
    (:func:`~platoonlab.model._standstill.standstill_event`); ``sent`` is scratch (3,)."""
    if moving:
        return standstill_event(True, y[n + j], 0.0)
    return standstill_event(False, y[n + j],
                            call_vehicle(ops[OPS_VEHICLE], ops[OPS_CONTEXT], j, y, sent))


@njit(**NO_REFCOUNT)
def standstill_roots(ops, n, mode, ynew, cur, ev, roots, sent):  # type: ignore[no-untyped-def]
    """Where in the step just taken (ending in ``ynew``, continuous extension ``cur``) each
    vehicle's standstill event function crosses zero upwards: the fraction of the step into
    ``roots`` (2.0 where it is not positive at the end: no switch); returns the earliest.
    Bisection to the last bit of the fraction on the continuous extension (order 4), with
    ``ev`` as the buffer of the vehicle's interpolated speed and third state."""
    earliest = 2.0
    for j in range(n):
        roots[j] = 2.0
        if mode[j] == NO_STANDSTILL:
            continue
        moving = mode[j] == MOVING
        if vehicle_event(ops, moving, j, n, ynew, sent) <= 0.0:
            continue
        lo = 0.0
        hi = 1.0
        for _ in range(53):
            mid = 0.5 * (lo + hi)
            ev[n + j] = eval_dense(cur, 0, mid, n + j)
            ev[2 * n + j] = eval_dense(cur, 0, mid, 2 * n + j)
            if vehicle_event(ops, moving, j, n, ev, sent) > 0.0:
                hi = mid
            else:
                lo = mid
        roots[j] = hi
        earliest = min(earliest, hi)
    return earliest


@njit(**NO_REFCOUNT)
def landing_roots(mode, located, roots):  # type: ignore[no-untyped-def]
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
def switch_modes(n, mode, roots, upto, y, t, log, count):  # type: ignore[no-untyped-def]
    """Switch every vehicle whose event lies at or before the fraction ``upto`` of the step
    (``roots``, from :func:`standstill_roots`) at time ``t``, in state ``y``
    (:func:`platoonlab.model._standstill.switch_mode`). Each switch is appended to ``log``
    (rows: time s, vehicle, new mode; ``count`` rows used; :func:`advance` returns to Python
    to have it grown while fewer than n rows are free); returns the new count."""
    for j in range(n):
        if roots[j] <= upto:
            log[count, 0] = t
            log[count, 1] = j
            log[count, 2] = switch_mode(n, mode, j, y)
            count += 1
    return count


@njit(**NO_REFCOUNT)
def record_beacons(ops, plan, run, t, h, t_new, slot):  # type: ignore[no-untyped-def]
    """Store every vehicle's measured (x, v, a as transmitted) + noise at its send times in
    (t, t_new], the step just stored in ring slot ``slot``."""
    r_coef = run.ring_coef
    samples = run.samples
    next_send = run.next_send
    state = run.scratch.state
    sent = run.sent
    n = plan.n
    pk = plan.packets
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
            if plan.controller_states >= 0:
                c = plan.controller_states + j
                state[c] = eval_dense(r_coef, slot, frac, c)
            call_vehicle(ops[OPS_VEHICLE], ops[OPS_CONTEXT], j, state, sent)
            samples[j, k, 0] = state[j] + pk.noise[j, k, 0]
            samples[j, k, 1] = state[n + j] + pk.noise[j, k, 1]
            samples[j, k, 2] = sent[2] + pk.noise[j, k, 2]
            next_send[j] += 1


@njit(**NO_REFCOUNT)
def deliver_packets(packets, t_new, ev_idx, samples, held):  # type: ignore[no-untyped-def]
    """Apply the packets arriving up to ``t_new``: a link keeps its newest packet."""
    pk = packets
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


@njit(**NO_REFCOUNT)
def initial_packets(ops, plan, held, sent):  # type: ignore[no-untyped-def]
    """The held packets before the first arrival (into ``held``): every link's sender at
    t = 0."""
    n = plan.n
    y0 = plan.history.y0
    link_sender = plan.packets.link_sender
    for q in range(link_sender.size):
        j = link_sender[q]
        call_vehicle(ops[OPS_VEHICLE], ops[OPS_CONTEXT], j, y0, sent)
        held[0, q] = y0[j]
        held[1, q] = y0[n + j]
        held[2, q] = sent[2]
        held[3, q] = 0.0


@njit(**NO_REFCOUNT, inline="always")
def store_sample(outputs, row, y, sig, mode):  # type: ignore[no-untyped-def]
    """The outputs (Y, U, ALPHA, SAT, STOPPED) at sample ``row``: the state, the signals (u,
    α, saturation) and whether each vehicle stands (those of width 0 are not recorded:
    :func:`new_run`)."""
    Y, U, ALPHA, SAT, STOP = outputs
    copy_into(y, Y[row])
    copy_into(sig[0], U[row])
    copy_into(sig[1], ALPHA[row])
    copy_into(sig[2], SAT[row])
    for j in range(STOP.shape[1]):
        STOP[row, j] = 1 if mode[j] == STOPPED else 0


@njit(**NO_REFCOUNT)
def record_samples(ops, plan, run, ring_ref, out_idx, t, h, t_new, lands, slot):  # type: ignore[no-untyped-def]
    """The output samples in the step [t, t_new] just accepted (ring slot ``slot``): the
    state from the continuous extension, the signals (u, α, saturation) from the right-hand
    side there, left limits at the end of a step that ``lands``. Returns the next output
    index."""
    k = run.k
    ytmp = run.scratch.stage
    z = run.scratch.delayed
    cur = run.scratch.current
    r_coef = run.ring_coef
    outputs = run.outputs
    sig = run.scratch.signals
    mode = run.mode
    t_out = plan.t_out
    while out_idx < t_out.size and t_out[out_idx] <= t_new * (1.0 + 1e-14) + 1e-14:
        to = t_out[out_idx]
        at_end = to == t_new and lands
        s_frac = (to - t) / h
        for c in range(ytmp.size):
            ytmp[c] = eval_dense(r_coef, slot, s_frac, c)
        theta = to - delay_value(to, at_end, plan.delay)
        delayed_state(plan, ring_ref, theta, t_new, h, cur, False, z)
        call_rhs(ops[OPS_RHS], ops[OPS_CONTEXT], to, at_end, ytmp, z, k[1])
        store_sample(outputs, out_idx, ytmp, sig, mode)
        out_idx += 1
    return out_idx


# --- the loop -------------------------------------------------------------------------------
@njit(**NO_REFCOUNT)
def start_run(ops, plan, run):  # type: ignore[no-untyped-def]
    """Before the first step: the held packets, the FSAL stage at t = 0 and the outputs at
    t = 0 (and any sample time ≤ 0). Returns the first step's length."""
    z = run.scratch.delayed
    y = run.y
    counts = run.counts
    initial_packets(ops, plan, run.held, run.sent)
    not_left = plan.t_end < 0.0  # False, typed as a plain bool
    history_state(plan.history, plan.n, -delay_value(0.0, not_left, plan.delay), z)
    call_rhs(ops[OPS_RHS], ops[OPS_CONTEXT], 0.0, not_left, y, z, run.k[0])
    out_idx = counts[C_OUT]
    t_out = plan.t_out
    while out_idx < t_out.size and t_out[out_idx] <= 0.0:
        store_sample(run.outputs, out_idx, y, run.scratch.signals, run.mode)
        out_idx += 1
    counts[C_OUT] = out_idx
    counts[C_STARTED] = 1
    return min(plan.h_init, plan.h_max, plan.t_end)


@njit(**NO_REFCOUNT)
def advance(ops, plan, run, budget):  # type: ignore[no-untyped-def]
    """Continue the :class:`Run` (with the model's compiled parts ``ops`` and the
    :class:`LoopPlan` ``plan``) in place for at most ``budget`` accepted plus rejected steps,
    or until its ring of stored steps is full; ``counts[C_DONE]`` is set when the run ended.

    Every array comes from the caller (:func:`new_run`, :func:`grown_ring`) and outlives the
    call: the loop allocates nothing and is compiled without reference counting."""
    n = plan.n
    t_end = plan.t_end
    counts = run.counts
    ring = (run.ring_t, run.ring_h, run.ring_coef, counts[C_RING_FIRST], counts[C_RING_COUNT],
            run.ring_t.size)
    horizon = plan.delay.horizon
    y = run.y
    held = run.held
    scratch = run.scratch
    ynew = scratch.ynew
    cur = scratch.current
    z = scratch.delayed
    mode = run.mode
    located = run.located
    switches = run.switches
    sent = run.sent
    n_switches = counts[C_SWITCHES]
    standstill = False
    for j in range(n):
        if mode[j] != NO_STANDSTILL:
            standstill = True
    k = run.k
    sampled = plan.packets.sampled
    not_left = t_end < 0.0  # False, typed as a plain bool
    plan_ref = by_reference(plan)
    run_ref = by_reference(run)

    t, h, facmax, iter_cost, t_event = run.clock
    if not counts[C_STARTED]:
        h = start_run(ops, plan_ref, run_ref)
        facmax = 5.0
    out_idx = counts[C_OUT]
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
        if n_steps + n_rej >= plan.max_steps:
            status = STATUS_MAXSTEPS
            break
        if (n_steps + n_rej >= stop or ring[4] == ring[5]
                or n_switches + n > switches.shape[0]):
            done = False
            break
        h, target, lands, bp_idx = plan_step(t, h, t_end, plan.breakpoints, bp_idx)
        at_switch = t_event < target and t + h >= t_event - 1e-12 * max(1.0, abs(t_event))
        if at_switch:
            h = t_event - t  # end the step at the located standstill switch
            target = t_event
            lands = True
        if h <= 1e-13 * max(1.0, abs(t)):
            status = STATUS_UNDERFLOW
            break
        ring_ref = by_reference(ring)
        if need_k1:
            theta = t - delay_value(t, not_left, plan_ref.delay)
            delayed_state(plan_ref, ring_ref, theta, t, h, cur, False, z)
            call_rhs(ops[OPS_RHS], ops[OPS_CONTEXT], t, not_left, y, z, k[0])
            need_k1 = False

        err, converged, rho, overlap, passes = try_step(ops, plan_ref, run_ref, ring_ref, t, h,
                                                        lands)
        n_iter_total += passes
        if err > 1.0 or not converged:
            n_rej += 1
            h = rejected_step(h, err, converged, rho)
            facmax = 1.0
            continue

        dense_coefficients(y, ynew, k, h, cur)
        s_event = 2.0
        if standstill and instant_switches <= 2 * n:
            roots = scratch.roots
            s_event = standstill_roots(ops, n, mode, ynew, cur, scratch.event, roots, sent)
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
                counts[C_RETAKES] += 1
                continue

        # --- accept ---------------------------------------------------------------------
        n_steps += 1
        instant_switches = 0
        ring, slot = ring_store(ring, t, h, cur[0], t - horizon - 1e-9)
        t_new = target if lands else t + h
        out_idx = record_samples(ops, plan_ref, run_ref, by_reference(ring), out_idx, t, h,
                                 t_new, lands, slot)
        if sampled:
            record_beacons(ops, plan_ref, run_ref, t, h, t_new, slot)
            ev_idx = deliver_packets(plan_ref.packets, t_new, ev_idx, run.samples, held)

        copy_into(ynew, y)
        for c in range(y.size):
            k[0, c] = k[6, c]
        t = t_new
        if lands:
            need_k1 = True
            t_event = np.inf
        if s_event <= 1.0:  # switches at the step's end
            n_switches = switch_modes(n, mode, scratch.roots, 1.0, y, t, switches, n_switches)
            need_k1 = True
        if diverged(plan_ref, y):
            status = STATUS_DIVERGED
            break
        h = accepted_step(h, err, facmax, plan.h_max, rho)
        facmax = 5.0
        iter_cost = overlap_cost(iter_cost, overlap, passes)
        if iter_cost > 0.0 and not sampled:
            h = tau_step(h, iter_cost, delay_value(t, not_left, plan_ref.delay))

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


# --- Python side ----------------------------------------------------------------------------
LoopPlan = namedtuple("LoopPlan", [
    "n", "t_end", "rtol", "atol", "h_init", "h_max", "breakpoints", "t_out", "div_pos",
    "div_speed", "max_steps", "delay", "history", "packets", "offset", "headway",
    "controller_states"])
LoopPlan.__doc__ = """What the loop needs besides the model's compiled parts: vehicles ``n``,
end time (s), tolerances, initial and largest step (s), breakpoints and sample times (s),
blow-up thresholds (m, m/s), step limit, τ(t), the history before t = 0, the drawn packets, the
slot offsets (m) and time headway (s) of the spacing errors, and the index of the controller
states in the state vector (−1: none)."""

Scratch = namedtuple("Scratch", ["ynew", "weights", "current", "ynew_prev", "mixing", "stage",
                                 "delayed", "workspace", "signals", "state", "roots", "event"])
Scratch.__doc__ = """The loop's scratch arrays: the step's end point, the error weights, the
current step's CONTD5 coefficients (1, 5, dim), the previous iterate's end point, the overlap
iteration's mixing (stages of the iterate, previous stages, previous residual), a stage's
argument, the delayed state, the workspace and signals of the right-hand side
(:func:`platoonlab.model.closed_loop_rhs`), a state of the model's size, the standstill roots
and the event buffer."""

Run = namedtuple("Run", ["clock", "counts", "y", "k", "ring_t", "ring_h", "ring_coef", "held",
                         "mode", "located", "switches", "samples", "next_send", "outputs",
                         "scratch", "sent"])
Run.__doc__ = """Everything a run carries from one call of :func:`advance` to the next:
``clock`` = (t s, next step h s, facmax, iter_cost, time of a located standstill switch the
next step lands on s (inf: none)), ``counts`` (indexed by the ``C_*`` constants), the state
``y``, the stages ``k`` (``k[0]`` is the FSAL stage of the next step), the ring of stored
steps (start times, lengths, CONTD5 coefficients), the held packets, every vehicle's
standstill mode, the vehicles the located switch is for (:func:`landing_roots`) and the log of
the switches (:func:`switch_modes`), the recorded samples and next send index of sampled
communication, the outputs (Y, U, ALPHA, SAT, STOPPED), the loop's scratch arrays and the
buffer of what a vehicle transmits (:func:`new_run`; :func:`advance` allocates nothing)."""

(C_OUT, C_BP, C_STATUS, C_STEPS, C_REJECTED, C_ITERATIONS, C_NEED_K1, C_EVENT, C_RING_FIRST,
 C_RING_COUNT, C_STARTED, C_DONE, C_SWITCHES, C_RETAKES, C_INPUT_WIDTH, C_STOP_WIDTH) = range(16)
"""Indices of ``Run.counts``."""

RING_START_BYTES = 1 << 23
"""Size the ring of stored steps starts at (at most 64 and at least 8 steps of 5 × dim
coefficients): it doubles when full (:func:`grown_ring`), and a large platoon's run with a
short delay keeps only a few steps, so it should not first touch 77 MB it never needs
(10,000 followers)."""

CHUNK_WORK = 4_000_000
"""Steps × state components one call of :func:`advance` takes at most before it returns to
Python (which then handles signals such as Ctrl-C): 0.1–1 s of work."""


@dataclass(frozen=True, eq=False)
class Integration:
    """What :func:`integrate` returns.

    Attributes
    ----------
    states : ndarray, shape (samples, dim)
        The sampled states.
    commands, inputs : ndarray, shape (samples, n)
        Commands u (m/s³) and applied inputs α (N).
    saturated, stopped : ndarray, shape (samples, n)
        Actuator-at-limit flags (0/1) and standstill flags (1: the vehicle stands).
    switches : ndarray, shape (k, 3)
        The standstill switches: time (s), vehicle, new mode.
    filled : int
        Samples taken (fewer than asked when the run stopped early).
    status : int
        ``STATUS_*``.
    t_stop : float
        Where the run stopped, s.
    n_steps, n_rejected, n_iterations : int
        Accepted and rejected steps, overlap passes.
    n_event_retakes : int
        Of the rejected steps, those retaken to end at a standstill switch.
    """

    states: FloatArray
    commands: FloatArray
    inputs: FloatArray
    saturated: FloatArray
    stopped: npt.NDArray[np.int8]
    switches: FloatArray
    filled: int
    status: int
    t_stop: float
    n_steps: int
    n_rejected: int
    n_iterations: int
    n_event_retakes: int


def new_run(P, t_out, modes, workspace_rows, inputs):  # type: ignore[no-untyped-def]
    """The :class:`Run` of model ``P`` before its first step, sampled at ``t_out``, with the
    vehicles' initial standstill ``modes`` and the model's workspace of ``workspace_rows``
    rows (:data:`platoonlab.model.WORKSPACE_ROWS`). The applied inputs α and the saturation
    flags are recorded at the samples if ``inputs`` (the nonlinear model; the linearised one
    has none), the standstill flags if a vehicle's mode is modelled: the others are empty
    (samples, 0) arrays in the :class:`Integration`. The outputs are in Fortran order, each
    component's samples together (as the result holds them:
    :mod:`platoonlab.simulation._samples`), at least 2 × 2 (the rows and columns beyond those
    recorded are never read), so that every run has the same numba types."""
    n = P.n
    dim = P.history.y0.size
    n_out = t_out.size
    n_inputs = n if inputs else 0
    n_stops = n if any(m != NO_STANDSTILL for m in modes) else 0
    # at least 2 × 2: an array with a single row or column (or none) is C- as well as
    # F-contiguous, which numba types as C: the loop would be compiled again for it
    rows = max(n_out, 2)
    widths = max(n_inputs, 2), max(n_stops, 2)
    cap = int(np.clip(RING_START_BYTES // (40 * dim), 8, 64))
    counts = np.zeros(16, dtype=np.int64)
    counts[C_INPUT_WIDTH] = n_inputs
    counts[C_STOP_WIDTH] = n_stops
    n_links = P.packets.link_sender.size
    scratch = Scratch(np.empty(dim), np.empty(dim), np.zeros((1, 5, dim)), np.empty(dim),
                      (np.empty((6, dim)), np.empty((6, dim)), np.empty((6, dim))),
                      np.empty(dim), np.empty(dim),
                      np.zeros((workspace_rows, n + P.links.indices.size + n_links)),
                      np.zeros((3, n)), np.empty(dim), np.full(n, 2.0), np.zeros(dim))
    clock = np.array([0.0, 0.0, 0.0, 0.0, np.inf])
    return Run(clock, counts, P.history.y0.copy(), np.zeros((7, dim)), np.zeros(cap),
               np.ones(cap), np.zeros((cap, 5, dim)), np.zeros((4, n_links)),
               np.array(modes, dtype=np.int64), np.zeros(n, dtype=np.int64),
               np.zeros((4 * n, 3)), np.zeros(P.packets.noise.shape),
               np.zeros(n, dtype=np.int64),
               (np.empty((rows, dim), order="F"), np.empty((rows, n), order="F"),
                np.empty((rows, widths[0]), order="F"), np.empty((rows, widths[0]), order="F"),
                np.zeros((rows, widths[1]), dtype=np.int8, order="F")),
               scratch, np.zeros(3))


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


LOOP_COMPILE_SECONDS = 28.0
"""CPU seconds a cold compile of the loop takes on the project's machine (measured,
``docs/architecture.md``)."""


def compile_loop(args: tuple[Any, ...]) -> None:
    """Compile (or load from numba's cache) the loop for the types of ``args``, in plain
    Python, where a Ctrl-C acts at once (inside :func:`deferred_interrupts` a SIGINT would be
    held for the whole compile). The loop's argument types are the same for every model, so
    this happens once per process."""
    if advance.overloads:  # (not .signatures: that list is rebuilt, its types hashed, per call)
        return
    with compile_notice("the integrator loop", LOOP_COMPILE_SECONDS):
        advance.compile(tuple(advance.typeof_pyval(a) for a in args))


def integrate(parts, plan):  # type: ignore[no-untyped-def]
    """Integrate a closed loop, given its compiled ``parts`` and their run
    (:class:`~platoonlab.simulation._parts.RunParts`), as ``plan`` (:class:`LoopPlan`) says.

    The compiled loop (:func:`advance`) returns to Python every :data:`CHUNK_WORK` / dim steps
    with its whole state (and when its ring of stored steps is full, to have it grown) and is
    resumed, so that a long run can be interrupted (Ctrl-C raises
    :class:`KeyboardInterrupt` between two calls, see :func:`deferred_interrupts`) without
    changing a single bit of the result.

    Returns
    -------
    Integration
    """
    run = parts.run
    chunk = max(1, CHUNK_WORK // run.y.size)
    compile_loop((parts.ops, plan, run, chunk))
    report = run_progress()
    with deferred_interrupts() as check_interrupt:
        while not run.counts[C_DONE]:
            if run.counts[C_RING_COUNT] == run.ring_t.size:
                run = grown_ring(run)
            if run.counts[C_SWITCHES] + run.mode.size > run.switches.shape[0]:
                run = grown_switches(run)
            advance(parts.ops, plan, run, chunk)
            check_interrupt()
            if report is not None:
                report(min(1.0, float(run.clock[0]) / plan.t_end) if plan.t_end > 0 else 1.0)
    c = run.counts
    Y, U, ALPHA, SAT, STOP = run.outputs
    ALPHA, SAT = ALPHA[:, :c[C_INPUT_WIDTH]], SAT[:, :c[C_INPUT_WIDTH]]
    STOP = STOP[:, :c[C_STOP_WIDTH]]
    return Integration(Y, U, ALPHA, SAT, STOP, run.switches[:c[C_SWITCHES]], int(c[C_OUT]),
                       int(c[C_STATUS]), float(run.clock[0]), int(c[C_STEPS]),
                       int(c[C_REJECTED]), int(c[C_ITERATIONS]), int(c[C_RETAKES]))
