"""Compiled batched integrator of the exactly linearised closed loop (many points per call).

With the seed's exact feedback linearisation (eq. 10, nominal parameters equal to the true
ones) every vehicle obeys ẋ = v, v̇ = a, ȧ = u exactly, and the consensus law (eqs. 13–15,
33) makes the closed loop a linear DDE in (x, v, a). This kernel integrates that DDE for a
whole batch of points in one compiled call: the state is (x, v, a) instead of (x, v, ξ), and
the right-hand side is the consensus sum alone, free of the nonlinear vehicle model, the
actuators and the packet machinery of :mod:`platoonlab.simulation._kernel`.

Method and step control are those of the general kernel (Dormand–Prince 5(4), CONTD5 history,
breakpoints, overlap iteration with Anderson(1) mixing) and are shared with it through the
helpers of that module. Every lane (point) keeps its own step size, so a point's result does
not depend on the other points of its batch, on the batch size, or on the order of the points:
a resumed sweep reproduces the rows it already has bit for bit.

Lane data are packed into arrays with a leading batch axis, padded to the largest lane; the
lengths (``n``, ``nnz``, …) say how much of each row is used.

numba's cache of this module is keyed on this file alone: after editing the helpers it imports
from :mod:`platoonlab.simulation._kernel`, delete the ``__pycache__/*.nbi``/``*.nbc`` files
(a fresh install or checkout has none).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from platoonlab.simulation._kernel import (
    SMALL_DELAY,
    STATUS_DIVERGED,
    STATUS_MAXSTEPS,
    STATUS_OK,
    STATUS_UNDERFLOW,
    _dense_coefficients,
    accepted_step,
    begin_pass,
    delay_value,
    diverged,
    end_pass,
    error_norm,
    eval_dense,
    overlap_cost,
    plan_step,
    rejected_step,
    ring_store,
    segment_index,
    stage_state,
    step_table,
    stored_state,
    tau_step,
    tracking_command,
)


@njit(cache=True, inline="always")
def linear_rhs(model, t, left, y, z, dy, u):
    """ẋ = v, v̇ = a, ȧ = u with u from eq. (13)/(14) (and the constant-time-headway term).

    ``model`` is the lane's tuple (see :func:`integrate_batch`), ``y`` the current state
    (x, v, a), ``z`` the state at t − τ(t); own states are read from ``z`` when
    ``self_delayed`` (delay.states = "all"). The leader follows its jerk
    table (``ljt``, ``ljv``), or, if ``ref_par[5]`` is set, the tracking law of its speed
    profile (``ref_t``, ``ref_v``; ``ref_par`` = amplitude, ω, start, k_v, k_a, flag). Fills
    ``dy`` and ``u`` (m/s³).
    """
    (n, self_delayed, offset, headway, gains, indptr, indices, weights, seg_starts, ljt, ljv,
     ref_t, ref_v, ref_par) = model
    if ref_par[5] != 0.0:
        u[0] = tracking_command(ref_t, ref_v, ref_par[0], ref_par[1], ref_par[2], ref_par[3],
                                ref_par[4], t, left, y[n], y[2 * n])
    else:
        u[0] = step_table(t, ljt, ljv)
    seg = segment_index(seg_starts, t, left)
    own = z if self_delayed else y
    for i in range(1, n):
        xi_ = own[i] + offset[i]
        vi_ = own[n + i]
        ai_ = own[2 * n + i]
        sx = 0.0
        sv = 0.0
        sa = 0.0
        for q in range(indptr[i - 1], indptr[i]):
            w = weights[seg, q]
            if w == 0.0:
                continue
            j = indices[q]
            d = headway * (i - j)
            sx += w * (xi_ - z[j] - offset[j] + d * vi_)
            sv += w * (vi_ - z[n + j] + d * ai_)
            sa += w * (ai_ - z[2 * n + j])
        u[i] = -(gains[0, i] * sx + gains[1, i] * sv + gains[2, i] * sa)
    for j in range(n):
        dy[j] = y[n + j]
        dy[n + j] = y[2 * n + j]
        dy[2 * n + j] = u[j]


@njit(cache=True, inline="always")
def lane_delayed(theta, t, h, cur, have_cur, r_t, r_h, r_coef, first, count, cap, y0, n,
                 extrapolate, out):
    """y(θ): stored steps or the current step, else the constant initial history (the leader
    extrapolated at its initial speed if ``extrapolate``)."""
    if stored_state(theta, t, h, cur, have_cur, r_t, r_h, r_coef, first, count, cap, out):
        return
    out[:] = y0
    if extrapolate and theta <= 0.0:
        out[0] = y0[0] + y0[n] * theta


@njit(cache=True)
def integrate_lane(model, delay, y0, extrapolate, t_end, tols, breakpoints, t_out, div,
                   max_steps, Y, U):
    """Integrate one lane from 0 to ``t_end``, writing the samples at ``t_out`` into ``Y``
    (x, v, a) and ``U`` (u).

    ``model`` is the tuple of :func:`linear_rhs`, ``delay`` = (kind code, parameters, table
    times, table values, τ_max), ``tols`` = (rtol, atol, initial step, maximum step) and
    ``div`` the blow-up thresholds on position and speed error. Returns ``(n_filled, status,
    t_stop, n_steps, n_rejected, n_iterations)``.
    """
    n = model[0]
    offset = model[2]
    headway = model[3]
    dkind, dpar, dtimes, dvals, tau_max = delay
    rtol, atol, h_init, h_max = tols[0], tols[1], tols[2], tols[3]
    div_pos, div_speed = div[0], div[1]
    dim = 3 * n
    n_out = t_out.size
    cap = 64
    r_t = np.zeros(cap)
    r_h = np.ones(cap)
    r_coef = np.zeros((cap, 5, dim))
    first = 0
    count = 0
    y = y0.copy()
    ynew = np.empty(dim)
    ytmp = np.empty(dim)
    z = np.empty(dim)
    sc = np.empty(dim)
    k = np.zeros((7, dim))
    cur = np.zeros((1, 5, dim))
    u = np.zeros(n)
    ynew_prev = np.empty(dim)
    x_cur = np.empty((6, dim))
    g_prev = np.empty((6, dim))
    r_prev = np.empty((6, dim))

    t = 0.0
    out_idx = 0
    lane_delayed(-delay_value(0.0, False, dkind, dpar, dtimes, dvals), 0.0, 1.0, cur, False,
                 r_t, r_h, r_coef, first, count, cap, y0, n, extrapolate, z)
    linear_rhs(model, 0.0, False, y, z, k[0], u)
    while out_idx < n_out and t_out[out_idx] <= 0.0:
        Y[out_idx, :dim] = y
        U[out_idx, :n] = u
        out_idx += 1

    h = min(h_init, h_max, t_end)
    bp_idx = 0
    status = STATUS_OK
    n_steps = 0
    n_rej = 0
    n_iter_total = 0
    facmax = 5.0
    need_k1 = False
    iter_cost = 0.0
    while t < t_end:
        if n_steps + n_rej >= max_steps:
            status = STATUS_MAXSTEPS
            break
        h, target, lands, bp_idx = plan_step(t, h, t_end, breakpoints, bp_idx)
        if h <= 1e-13 * max(1.0, abs(t)):
            status = STATUS_UNDERFLOW
            break
        if need_k1:
            theta = t - delay_value(t, False, dkind, dpar, dtimes, dvals)
            lane_delayed(theta, t, h, cur, False, r_t, r_h, r_coef, first, count, cap, y0, n,
                         extrapolate, z)
            linear_rhs(model, t, False, y, z, k[0], u)
            need_k1 = False

        overlap = False
        converged = True
        step_iters = 0
        rho = 0.0
        prev_change = 0.0
        # pass 0 is the explicit step; passes 1..12 iterate an overlapping step on its own
        # continuous extension, as in the general kernel (one loop, so the stages are
        # compiled once)
        for sweep in range(13):
            if sweep > 0:
                if not overlap:
                    break
                n_iter_total += 1
                step_iters += 1
                begin_pass(h, y, ynew, k, cur, x_cur, ynew_prev)
            for s in range(1, 7):
                cs = stage_state(s, h, y, k, ytmp)
                ts = t + cs * h
                left = lands and cs == 1.0
                tau = delay_value(ts, left, dkind, dpar, dtimes, dvals)
                theta = ts - tau
                if theta > t and tau <= SMALL_DELAY * h:
                    # y(t_s − τ) = Y_s − τ ẏ(t_s) + O(τ²), ẏ(t_s) from the undelayed stage
                    linear_rhs(model, ts, left, ytmp, ytmp, k[s], u)
                    for c in range(dim):
                        z[c] = ytmp[c] - tau * k[s, c]
                else:
                    lane_delayed(theta, t, h, cur, sweep > 0, r_t, r_h, r_coef, first, count,
                                 cap, y0, n, extrapolate, z)
                    if theta > t:
                        overlap = True
                linear_rhs(model, ts, left, ytmp, z, k[s], u)
            ynew[:] = ytmp
            if sweep > 0:
                converged, rho, prev_change = end_pass(sweep - 1, n, h, y, ynew, ynew_prev, k,
                                                       x_cur, g_prev, r_prev, sc, rtol, atol,
                                                       rho, prev_change)
                if converged:
                    break
        err = error_norm(n, h, y, ynew, k, rtol, atol, sc)
        if err > 1.0 or not converged:
            n_rej += 1
            h = rejected_step(h, err, converged, rho)
            facmax = 1.0
            continue

        n_steps += 1
        _dense_coefficients(y, ynew, k, h, cur)
        r_t, r_h, r_coef, first, count, cap, slot = ring_store(
            r_t, r_h, r_coef, first, count, cap, t, h, cur[0], t - tau_max - 1e-9)
        t_new = target if lands else t + h
        while out_idx < n_out and t_out[out_idx] <= t_new * (1.0 + 1e-14) + 1e-14:
            to = t_out[out_idx]
            s_frac = (to - t) / h
            for c in range(dim):
                ytmp[c] = eval_dense(r_coef, slot, s_frac, c)
            at_end = to == t_new and lands
            theta = to - delay_value(to, at_end, dkind, dpar, dtimes, dvals)
            lane_delayed(theta, t_new, h, cur, False, r_t, r_h, r_coef, first, count, cap, y0,
                         n, extrapolate, z)
            linear_rhs(model, to, at_end, ytmp, z, k[1], u)
            Y[out_idx, :dim] = ytmp
            U[out_idx, :n] = u
            out_idx += 1

        y[:] = ynew
        for c in range(dim):
            k[0, c] = k[6, c]
        t = t_new
        if lands:
            need_k1 = True
        if diverged(n, y, offset, headway, div_pos, div_speed):
            status = STATUS_DIVERGED
            break
        h = accepted_step(h, err, facmax, h_max, rho)
        facmax = 5.0
        iter_cost = overlap_cost(iter_cost, overlap, step_iters)
        if iter_cost > 0.0:
            h = tau_step(h, iter_cost, delay_value(t, False, dkind, dpar, dtimes, dvals))
    return out_idx, status, t, n_steps, n_rej, n_iter_total


@njit(cache=True)
def integrate_batch(n, y0, flags, offset, headway, gains, nnz, indptr, indices, weights,
                    n_seg, seg_starts, n_jerk, ljt, ljv, n_ref, ref_t, ref_v, ref_par, dkind,
                    dpar, n_table, dtimes, dvals, tau_max, t_end, tols, n_bp, breakpoints,
                    n_out, t_out, div, max_steps, Y, U, info):
    """Integrate every lane ``b`` of the batch.

    Arguments have a leading batch axis and are zero-padded; ``n``, ``nnz``, ``n_seg``,
    ``n_jerk``, ``n_ref``, ``n_table``, ``n_bp`` and ``n_out`` give each lane's used length
    (vehicles, links, topology segments, leader jerk steps, reference-speed corners, delay
    table entries, breakpoints, samples). ``flags[b]`` = (leader history extrapolated, own
    states delayed). Results go to ``Y[b]`` (x, v, a), ``U[b]`` (u) and ``info[b]`` =
    (n_filled, status, t_stop, n_steps, n_rejected, n_iterations).
    """
    for b in range(n.size):
        m = n[b]
        links = nnz[b]
        model = (m, flags[b, 1] != 0, offset[b, :m], headway[b], gains[b, :, :m],
                 indptr[b, :m], indices[b, :links], weights[b, :n_seg[b], :links],
                 seg_starts[b, :n_seg[b]], ljt[b, :n_jerk[b]], ljv[b, :n_jerk[b]],
                 ref_t[b, :n_ref[b]], ref_v[b, :n_ref[b]], ref_par[b])
        delay = (dkind[b], dpar[b], dtimes[b, :n_table[b]], dvals[b, :n_table[b]], tau_max[b])
        filled, status, t_stop, n_steps, n_rej, n_iter = integrate_lane(
            model, delay, y0[b, :3 * m], flags[b, 0] != 0, t_end[b], tols[b],
            breakpoints[b, :n_bp[b]], t_out[b, :n_out[b]], div[b], max_steps, Y[b], U[b])
        info[b, 0] = filled
        info[b, 1] = status
        info[b, 2] = t_stop
        info[b, 3] = n_steps
        info[b, 4] = n_rej
        info[b, 5] = n_iter
