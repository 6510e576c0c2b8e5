"""Compiled (numba) Dormand–Prince 5(4) integrator for the closed-loop platoon DDE.

This is the fast path behind :func:`platoonlab.simulate`. The readable reference that it is
diffed against lives in :mod:`platoonlab.simulation._reference`.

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
iteration on its own continuous extension (first guess: the previous step's extension
extrapolated), as in RADAR5/dde23-style overlapping steps.

State layout (``N`` vehicles, vehicle 0 the leader): ``y = [x_0..x_{N-1}, v_0.., ξ_0..]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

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

GRAVITY = 9.81

SMALL_DELAY = 1e-3
"""Delays below this fraction of the step are handled by a first-order Taylor expansion."""
ITERATION_TOLERANCE = 0.05
"""Overlapping steps iterate until the change is below this fraction of the error tolerance."""

STATUS_OK, STATUS_DIVERGED, STATUS_UNDERFLOW, STATUS_MAXSTEPS = 0, 1, 2, 3

CODE_CONSTANT, CODE_SINE, CODE_SAWTOOTH, CODE_TABLE_LINEAR, CODE_TABLE_STEP = range(5)


@njit(cache=True)
def delay_value(t, left, kind, par, times, values):
    """τ(t) (s); ``left`` selects the left limit at a jump."""
    if kind == CODE_CONSTANT:
        return par[0]
    if kind == CODE_SINE:
        return par[0] * abs(np.sin(par[1] * t))
    if kind == CODE_SAWTOOTH:
        q = t / par[1]
        r = np.floor(q + 0.5)
        if abs(q - r) <= 1e-12 * max(1.0, abs(q)):  # at a drop (up to round-off)
            return par[0] if (left and r > 0) else 0.0
        return par[0] * (q - np.floor(q))
    m = times.size
    if t <= times[0]:
        return values[0]
    if t >= times[m - 1]:
        if (kind == CODE_TABLE_STEP and left and m > 1
                and t - times[m - 1] <= 1e-12 * max(1.0, abs(t))):
            return values[m - 2]
        return values[m - 1]
    k = np.searchsorted(times, t, side="right") - 1
    if kind == CODE_TABLE_STEP:
        if left and k > 0 and t - times[k] <= 1e-12 * max(1.0, abs(t)):
            return values[k - 1]
        return values[k]
    w = (t - times[k]) / (times[k + 1] - times[k])
    return values[k] + w * (values[k + 1] - values[k])


@njit(cache=True)
def step_table(t, times, values):
    """Right-continuous piecewise-constant table lookup (leader jerk)."""
    if times.size == 0 or t < times[0]:
        return 0.0
    k = np.searchsorted(times, t, side="right") - 1
    return values[k]


@njit(cache=True, inline="always")
def engine_constant(v, row, mu_sp, mu_val, mu_len):
    """μ(v) of vehicle ``row`` by linear interpolation in its table (held beyond the ends)."""
    m = mu_len[row]
    if m == 1 or v <= mu_sp[row, 0]:
        return mu_val[row, 0]
    if v >= mu_sp[row, m - 1]:
        return mu_val[row, m - 1]
    k = 0
    while mu_sp[row, k + 1] < v:
        k += 1
    w = (v - mu_sp[row, k]) / (mu_sp[row, k + 1] - mu_sp[row, k])
    return mu_val[row, k] + w * (mu_val[row, k + 1] - mu_val[row, k])


@njit(cache=True, inline="always")
def resistance(v, row, mass, aero, mech, sing, wind):
    """g sinθ + d_m/m + (k_a/m)(v+w)|v+w|, m/s² (eq. 8)."""
    rel = v + wind[row]
    return GRAVITY * sing[row] + mech[row] / mass[row] + aero[row] / mass[row] * rel * abs(rel)


@njit(cache=True)
def eval_dense(coef, k, theta_frac, comp):
    """Continuous extension of stored step ``k`` at fraction ``theta_frac`` for component ``comp``."""
    s = theta_frac
    s1 = 1.0 - s
    return coef[k, 0, comp] + s * (coef[k, 1, comp] + s1 * (coef[k, 2, comp]
                                   + s * (coef[k, 3, comp] + s1 * coef[k, 4, comp])))


@njit(cache=True)
def history_state(P, theta, out):
    """Initial history y(θ), θ ≤ 0: constant, with the leader held or extrapolated at its speed."""
    n = P.n
    if P.hist_kind == 2:  # sampled table, linear interpolation
        ht = P.hist_times
        if theta <= ht[0]:
            out[:] = P.hist_vals[0]
            return
        k = np.searchsorted(ht, theta, side="right") - 1
        if k >= ht.size - 1:
            out[:] = P.hist_vals[ht.size - 1]
            return
        w = (theta - ht[k]) / (ht[k + 1] - ht[k])
        out[:] = P.hist_vals[k] + w * (P.hist_vals[k + 1] - P.hist_vals[k])
        return
    out[:] = P.y0
    if P.hist_kind == 1:
        out[0] = P.y0[0] + P.y0[n] * theta


@njit(cache=True)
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


@njit(cache=True)
def delayed_state(P, theta, t_step, h_step, cur, have_cur, r_t, r_h, r_coef, first, count,
                  cap, out):
    """y(θ) from the history, the stored steps or the current step's continuous extension."""
    dim = out.size
    if theta <= 0.0 and (count == 0 or theta < r_t[first]):
        history_state(P, theta, out)
        return
    if theta <= t_step and count > 0:
        k = ring_find(r_t, r_h, first, count, cap, theta)
        s = (theta - r_t[k]) / r_h[k]
        for c in range(dim):
            out[c] = eval_dense(r_coef, k, s, c)
        return
    if have_cur:
        s = (theta - t_step) / h_step
        for c in range(dim):
            out[c] = eval_dense(cur, 0, s, c)
        return
    if count > 0:  # extrapolate the newest stored step (first guess of an overlapping step)
        k = (first + count - 1) % cap
        s = (theta - r_t[k]) / r_h[k]
        for c in range(dim):
            out[c] = eval_dense(r_coef, k, s, c)
        return
    out[:] = P.y0


@njit(cache=True)
def closed_loop_rhs(P, t, y, z, dy, u, alpha):
    """Right-hand side of the closed loop at time ``t``.

    ``y`` is the current state, ``z`` the state at ``t − τ(t)``. Fills ``dy`` (state
    derivative), ``u`` (commanded jerk, m/s³, eq. 13) and ``alpha`` (throttle, N, eq. 10).
    """
    n = P.n
    acc = np.empty(n)
    acc_d = np.empty(n)
    for j in range(n):
        acc[j] = y[2 * n + j] - resistance(y[n + j], j, P.mass, P.aero, P.mech, P.sing, P.wind)
        acc_d[j] = z[2 * n + j] - resistance(z[n + j], j, P.mass, P.aero, P.mech, P.sing,
                                             P.wind)
    u[0] = step_table(t, P.ljt, P.ljv)
    for i in range(1, n):
        if P.self_delayed:
            xi_ = z[i] + P.offset[i]
            vi_ = z[n + i]
            ai_ = acc_d[i]
        else:
            xi_ = y[i] + P.offset[i]
            vi_ = y[n + i]
            ai_ = acc[i]
        sx = 0.0
        sv = 0.0
        sa = 0.0
        for q in range(P.indptr[i - 1], P.indptr[i]):
            j = P.indices[q]
            w = P.weights[q]
            sx += w * (xi_ - z[j] - P.offset[j])
            sv += w * (vi_ - z[n + j])
            sa += w * (ai_ - acc_d[j])
        u[i] = -(P.kx[i] * sx + P.kv[i] * sv + P.ka[i] * sa)
    for j in range(n):
        v = y[n + j]
        # exact feedback linearisation with the nominal parameters (eq. 10)
        mu_hat = engine_constant(v, j, P.nmu_sp, P.nmu_val, P.nmu_len)
        xi_hat = acc[j] + resistance(v, j, P.nmass, P.naero, P.nmech, P.nsing, P.nwind)
        rel_hat = v + P.nwind[j]
        alpha[j] = (P.nmass[j] * mu_hat * u[j] + P.nmass[j] * xi_hat
                    + 2.0 * P.naero[j] * mu_hat * abs(rel_hat) * acc[j])
        # true engine dynamics (eq. 8)
        mu = engine_constant(v, j, P.mu_sp, P.mu_val, P.mu_len)
        dy[j] = v
        dy[n + j] = acc[j]
        dy[2 * n + j] = -y[2 * n + j] / mu + alpha[j] / (P.mass[j] * mu)


@njit(cache=True)
def _error_scale(P, y, ynew, rtol, atol, sc):
    """Weights of the error norm. Positions are weighed relative to the leader's, so the
    tolerance applies to spacings (m), not to absolute positions that grow with time."""
    n = P.n
    for c in range(y.size):
        if c < n:
            a = abs(y[c] - y[0]) if c > 0 else 0.0
            b = abs(ynew[c] - ynew[0]) if c > 0 else 0.0
        else:
            a = abs(y[c])
            b = abs(ynew[c])
        sc[c] = atol + rtol * max(a, b)


@njit(cache=True)
def _stage(P, s, t, h, y, k, ytmp, z, left_end, cur, have_cur, r_t, r_h, r_coef, first,
           count, cap, u, alpha):
    """Evaluate stage ``s`` (1..6 → k[s]) of the Dormand–Prince step. Returns True if the
    delayed argument lies inside the current step (overlap)."""
    dim = y.size
    if s == 1:
        cs = C2
        for c in range(dim):
            ytmp[c] = y[c] + h * A21 * k[0, c]
    elif s == 2:
        cs = C3
        for c in range(dim):
            ytmp[c] = y[c] + h * (A31 * k[0, c] + A32 * k[1, c])
    elif s == 3:
        cs = C4
        for c in range(dim):
            ytmp[c] = y[c] + h * (A41 * k[0, c] + A42 * k[1, c] + A43 * k[2, c])
    elif s == 4:
        cs = C5
        for c in range(dim):
            ytmp[c] = y[c] + h * (A51 * k[0, c] + A52 * k[1, c] + A53 * k[2, c]
                                  + A54 * k[3, c])
    elif s == 5:
        cs = 1.0
        for c in range(dim):
            ytmp[c] = y[c] + h * (A61 * k[0, c] + A62 * k[1, c] + A63 * k[2, c]
                                  + A64 * k[3, c] + A65 * k[4, c])
    else:
        cs = 1.0
        for c in range(dim):
            ytmp[c] = y[c] + h * (A71 * k[0, c] + A73 * k[2, c] + A74 * k[3, c]
                                  + A75 * k[4, c] + A76 * k[5, c])
    ts = t + cs * h
    left = left_end and cs == 1.0
    tau = delay_value(ts, left, P.dkind, P.dpar, P.dtimes, P.dvals)
    theta = ts - tau
    kk = k[s]
    if theta > t and tau <= SMALL_DELAY * h:
        # Delay far below the step: y(t_s − τ) = Y_s − τ·ẏ(t_s) + O(τ²), with ẏ(t_s) from
        # the stage itself evaluated without delay (the RK method of the τ → 0 limit).
        closed_loop_rhs(P, ts, ytmp, ytmp, kk, u, alpha)
        for c in range(ytmp.size):
            z[c] = ytmp[c] - tau * kk[c]
        closed_loop_rhs(P, ts, ytmp, z, kk, u, alpha)
        return False
    delayed_state(P, theta, t, h, cur, have_cur, r_t, r_h, r_coef, first, count, cap, z)
    closed_loop_rhs(P, ts, ytmp, z, kk, u, alpha)
    return theta > t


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
def integrate(P, t_end, rtol, atol, h_init, h_max, breakpoints, t_out, div_pos, div_speed,
              max_steps):
    """Integrate the closed loop from 0 to ``t_end``; sample at ``t_out``.

    Returns ``(Y, U, ALPHA, n_filled, status, t_stop, n_steps, n_rejected, n_iter)``.
    """
    n = P.n
    dim = 3 * n
    n_out = t_out.size
    Y = np.full((n_out, dim), np.nan)
    U = np.full((n_out, n), np.nan)
    ALPHA = np.full((n_out, n), np.nan)

    cap = 64
    r_t = np.zeros(cap)
    r_h = np.ones(cap)
    r_coef = np.zeros((cap, 5, dim))
    first = 0
    count = 0
    tau_max = P.tau_max

    y = P.y0.copy()
    ynew = np.empty(dim)
    ytmp = np.empty(dim)
    z = np.empty(dim)
    sc = np.empty(dim)
    k = np.zeros((7, dim))
    cur = np.zeros((1, 5, dim))
    u = np.empty(n)
    alpha = np.empty(n)
    ynew_prev = np.empty(dim)

    t = 0.0
    # outputs at t = 0 (and any t_out <= 0)
    out_idx = 0
    history_state(P, -delay_value(0.0, False, P.dkind, P.dpar, P.dtimes, P.dvals), z)
    closed_loop_rhs(P, 0.0, y, z, k[0], u, alpha)
    while out_idx < n_out and t_out[out_idx] <= 0.0:
        Y[out_idx] = y
        U[out_idx] = u
        ALPHA[out_idx] = alpha
        out_idx += 1

    h = min(h_init, h_max, t_end)
    bp_idx = 0
    n_bp = breakpoints.size
    status = STATUS_OK
    n_steps = 0
    n_rej = 0
    n_iter_total = 0
    facmax = 5.0
    need_k1 = False

    while t < t_end:
        if n_steps + n_rej >= max_steps:
            status = STATUS_MAXSTEPS
            break
        # next breakpoint strictly after t
        while bp_idx < n_bp and breakpoints[bp_idx] <= t * (1.0 + 1e-13) + 1e-14:
            bp_idx += 1
        target = t_end
        if bp_idx < n_bp and breakpoints[bp_idx] < t_end:
            target = breakpoints[bp_idx]
        lands = False
        if t + h >= target - 1e-12 * max(1.0, abs(target)):
            h = target - t
            lands = True
        elif t + 2.0 * h > target:  # avoid a sliver step before the target
            h = 0.5 * (target - t)
        if h <= 1e-13 * max(1.0, abs(t)):
            status = STATUS_UNDERFLOW
            break
        if need_k1:
            theta = t - delay_value(t, False, P.dkind, P.dpar, P.dtimes, P.dvals)
            delayed_state(P, theta, t, h, cur, False, r_t, r_h, r_coef, first, count, cap, z)
            closed_loop_rhs(P, t, y, z, k[0], u, alpha)
            need_k1 = False

        overlap = False
        for s in range(1, 7):
            if _stage(P, s, t, h, y, k, ytmp, z, lands, cur, False, r_t, r_h, r_coef, first,
                      count, cap, u, alpha):
                overlap = True
            if s == 6:
                ynew[:] = ytmp
        converged = True
        if overlap:
            converged = False
            for it in range(12):
                n_iter_total += 1
                _dense_coefficients(y, ynew, k, h, cur)
                ynew_prev[:] = ynew
                for s in range(1, 7):
                    _stage(P, s, t, h, y, k, ytmp, z, lands, cur, True, r_t, r_h, r_coef,
                           first, count, cap, u, alpha)
                    if s == 6:
                        ynew[:] = ytmp
                _error_scale(P, y, ynew, rtol, atol, sc)
                change = 0.0
                for c in range(dim):
                    change = max(change, abs(ynew[c] - ynew_prev[c]) / sc[c])
                if change < ITERATION_TOLERANCE:
                    converged = True
                    break
        # error estimate
        _error_scale(P, y, ynew, rtol, atol, sc)
        err = 0.0
        for c in range(dim):
            e = h * (E1 * k[0, c] + E3 * k[2, c] + E4 * k[3, c] + E5 * k[4, c]
                     + E6 * k[5, c] + E7 * k[6, c])
            err += (e / sc[c]) ** 2
        err = np.sqrt(err / dim)
        if not np.isfinite(err):
            err = 1e10
        if err > 1.0 or not converged:
            n_rej += 1
            if not converged:
                h *= 0.5
            else:
                h *= max(0.2, 0.9 * err ** -0.2)
            facmax = 1.0
            continue

        # --- accept ---------------------------------------------------------------------
        n_steps += 1
        _dense_coefficients(y, ynew, k, h, cur)
        # drop stored steps that no delayed argument can reach any more
        horizon = t + h - tau_max - 1e-9
        while count > 1 and r_t[first] + r_h[first] < horizon:
            first = (first + 1) % cap
            count -= 1
        if count == cap:  # grow the ring
            new_cap = 2 * cap
            nt = np.zeros(new_cap)
            nh = np.ones(new_cap)
            nc = np.zeros((new_cap, 5, dim))
            for q in range(count):
                src = (first + q) % cap
                nt[q] = r_t[src]
                nh[q] = r_h[src]
                nc[q] = r_coef[src]
            r_t, r_h, r_coef, cap, first = nt, nh, nc, new_cap, 0
        slot = (first + count) % cap
        r_t[slot] = t
        r_h[slot] = h
        r_coef[slot] = cur[0]
        count += 1

        t_new = target if lands else t + h
        # outputs inside (t, t_new]
        while out_idx < n_out and t_out[out_idx] <= t_new * (1.0 + 1e-14) + 1e-14:
            to = t_out[out_idx]
            s_frac = (to - t) / h
            for c in range(dim):
                ytmp[c] = eval_dense(r_coef, slot, s_frac, c)
            theta = to - delay_value(to, to == t_new and lands, P.dkind, P.dpar, P.dtimes,
                                     P.dvals)
            delayed_state(P, theta, t_new, h, cur, False, r_t, r_h, r_coef, first, count, cap,
                          z)
            closed_loop_rhs(P, to, ytmp, z, k[1], u, alpha)
            Y[out_idx] = ytmp
            U[out_idx] = u
            ALPHA[out_idx] = alpha
            out_idx += 1

        y[:] = ynew
        for c in range(dim):
            k[0, c] = k[6, c]
        t = t_new
        if lands:
            need_k1 = True

        # divergence: spacing or speed error beyond the thresholds, or non-finite state
        bad = False
        for i in range(n):
            if not (np.isfinite(y[i]) and np.isfinite(y[n + i]) and np.isfinite(y[2 * n + i])):
                bad = True
            elif i > 0 and (abs(y[i] + P.offset[i] - y[0]) > div_pos
                            or abs(y[n + i] - y[n]) > div_speed):
                bad = True
        if bad:
            status = STATUS_DIVERGED
            break

        if err < 1e-10:
            fac = facmax
        else:
            fac = min(facmax, max(0.2, 0.9 * err ** -0.2))
        facmax = 5.0
        h = min(h * fac, h_max)

    return Y, U, ALPHA, out_idx, status, t, n_steps, n_rej, n_iter_total
