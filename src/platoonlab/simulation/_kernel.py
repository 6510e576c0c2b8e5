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

RHO_TARGET = 0.2
"""Contraction factor of the overlap iteration a step is shortened to after it failed."""
RHO_GROWTH = 0.15
"""Contraction factor the next step is limited to after an overlapping step: the factor grows
with the step, and a step whose iteration fails costs 12 passes for nothing (on a grid of the
seed's β ∈ [1.5, 6] × τ ∈ [0, 0.06] s this limit cuts the passes by 39 % and the rejected
steps by 63 %; 0.1–0.25 do about as well, 0.35 and above markedly worse)."""

STATUS_OK, STATUS_DIVERGED, STATUS_UNDERFLOW, STATUS_MAXSTEPS = 0, 1, 2, 3

CODE_CONSTANT, CODE_SINE, CODE_SAWTOOTH, CODE_TABLE_LINEAR, CODE_TABLE_STEP = range(5)


@njit(cache=True, inline="always")
def bisect(a, x, right):
    """Insertion index of ``x`` in the sorted ``a`` (after equal entries if ``right``), as
    ``np.searchsorted(a, x, side)``, written out so that the table lookups of the right-hand
    side inline into it (a micro-benchmark put numba's searchsorted there at ≈ 90 ns a call,
    but timings of that size varied by ±30 % between builds: indicative only)."""
    lo = 0
    hi = a.size
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < x or (right and a[mid] == x):
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, inline="always")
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
    k = bisect(times, t, True) - 1
    if kind == CODE_TABLE_STEP:
        if left and k > 0 and t - times[k] <= 1e-12 * max(1.0, abs(t)):
            return values[k - 1]
        return values[k]
    w = (t - times[k]) / (times[k + 1] - times[k])
    return values[k] + w * (values[k + 1] - values[k])


@njit(cache=True, inline="always")
def step_table(t, times, values):
    """Right-continuous piecewise-constant table lookup (leader jerk)."""
    if times.size == 0 or t < times[0]:
        return 0.0
    k = bisect(times, t, True) - 1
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


@njit(cache=True, inline="always")
def eval_dense(coef, k, theta_frac, comp):
    """Continuous extension of stored step ``k`` at fraction ``theta_frac`` for component ``comp``."""
    s = theta_frac
    s1 = 1.0 - s
    return coef[k, 0, comp] + s * (coef[k, 1, comp] + s1 * (coef[k, 2, comp]
                                   + s * (coef[k, 3, comp] + s1 * coef[k, 4, comp])))


@njit(cache=True, inline="always")
def history_state(P, theta, out):
    """Initial history y(θ), θ ≤ 0: constant, with the leader held or extrapolated at its speed."""
    n = P.n
    if P.hist_kind == 2:  # sampled table, linear interpolation
        ht = P.hist_times
        if theta <= ht[0]:
            out[:] = P.hist_vals[0]
            return
        k = bisect(ht, theta, True) - 1
        if k >= ht.size - 1:
            out[:] = P.hist_vals[ht.size - 1]
            return
        w = (theta - ht[k]) / (ht[k + 1] - ht[k])
        out[:] = P.hist_vals[k] + w * (P.hist_vals[k + 1] - P.hist_vals[k])
        return
    out[:] = P.y0
    if P.hist_kind == 1:
        out[0] = P.y0[0] + P.y0[n] * theta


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
def delayed_state(P, theta, t_step, h_step, cur, have_cur, r_t, r_h, r_coef, first, count,
                  cap, out):
    """y(θ) from the history, the stored steps or the current step's continuous extension."""
    if stored_state(theta, t_step, h_step, cur, have_cur, r_t, r_h, r_coef, first, count, cap,
                    out):
        return
    if theta <= 0.0:
        history_state(P, theta, out)
    else:
        out[:] = P.y0


@njit(cache=True, inline="always")
def segment_index(starts, t, left):
    """Index of the time segment active at ``t`` (its left limit if ``left``)."""
    if starts.size <= 1:
        return 0
    if left:
        k = bisect(starts, t, False) - 1
    else:
        k = bisect(starts, t, True) - 1
    return max(k, 0)


@njit(cache=True, inline="always")
def reference_speed(times, speeds, amp, omega, start, t, left):
    """The leader's reference speed (m/s) and its slope (m/s²) at ``t``: the piecewise-linear
    table (``times`` s, ``speeds`` m/s) plus ``amp`` sin(``omega`` (t − ``start``)) after
    ``start``."""
    m = times.size
    if left:
        k = bisect(times, t, False) - 1
    else:
        k = bisect(times, t, True) - 1
    if k < 0:
        v = speeds[0]
        slope = 0.0
    elif k >= m - 1:
        v = speeds[m - 1]
        slope = 0.0
    else:
        slope = (speeds[k + 1] - speeds[k]) / (times[k + 1] - times[k])
        v = speeds[k] + slope * (t - times[k])
    if amp != 0.0 and (t > start or (t == start and not left)):
        arg = omega * (t - start)
        v += amp * np.sin(arg)
        slope += amp * omega * np.cos(arg)
    return v, slope


@njit(cache=True, inline="always")
def tracking_command(times, speeds, amp, omega, start, kv, ka, t, left, speed, accel):
    """The leader's speed-tracking law u_0 = k_a (v̇_ref + k_v (v_ref − v_0) − a_0), m/s³."""
    v_ref, slope = reference_speed(times, speeds, amp, omega, start, t, left)
    return ka * (slope + kv * (v_ref - speed) - accel)


@njit(cache=True, inline="always")
def leader_command(P, t, left, speed, accel):
    """The leader's jerk (m/s³): its jerk profile, or the tracking law of its speed profile."""
    if not P.tracking:
        return step_table(t, P.ljt, P.ljv)
    return tracking_command(P.ref_t, P.ref_v, P.ref_amp, P.ref_omega, P.ref_start, P.ref_kv,
                            P.ref_ka, t, left, speed, accel)


@njit(cache=True, inline="always")
def gather_current(P, y, ws):
    """Workspace rows from the current state ``y``: 0 the accelerations a = ξ − r(v) (eq. 8),
    2–4 the own (x, v, a) of every vehicle (what a controller measures on board).

    Rows of ``ws``: 0 accelerations now, 1 delayed accelerations, 2–4 the own (x, v, a) each
    follower's controller uses, 5–7 the neighbour (x, v, a) on every link.
    """
    n = P.n
    for j in range(n):
        ws[0, j] = y[2 * n + j] - resistance(y[n + j], j, P.mass, P.aero, P.mech, P.sing, P.wind)
        ws[2, j] = y[j]
        ws[3, j] = y[n + j]
        ws[4, j] = ws[0, j]


@njit(cache=True, inline="always")
def gather_delayed(P, z, ws):
    """Workspace rows from the delayed state ``z``: 1 its accelerations, 5–7 the neighbours'
    (x, v, a) on every link, and 2–4 the own states if they are delayed too (states = all)."""
    n = P.n
    for j in range(n):
        ws[1, j] = z[2 * n + j] - resistance(z[n + j], j, P.mass, P.aero, P.mech, P.sing, P.wind)
        if P.self_delayed:
            ws[2, j] = z[j]
            ws[3, j] = z[n + j]
            ws[4, j] = ws[1, j]
    for q in range(P.indices.size):
        j = P.indices[q]
        ws[5, q] = z[j]
        ws[6, q] = z[n + j]
        ws[7, q] = ws[1, j]


@njit(cache=True, inline="always")
def gather_packets(P, t, held, ws):
    """Workspace rows 5–7 (and 2–4 for own packets, states = all) from the held packets.

    ``held`` rows: x, v, a of the newest packet per link and its send time. With
    compensation, a packet of age ``t − s`` is extrapolated: x + v·age + a·age²/2, v + a·age.
    """
    n_csr = P.indices.size
    for q in range(held.shape[1]):
        age = t - held[3, q] if P.compensate else 0.0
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


@njit(cache=True, inline="always")
def consensus_commands(P, seg, ws, u):
    """Eq. (13)/(14) for every follower from the gathered own and neighbour states; with the
    constant-time-headway policy the desired x_j − x_i is s_i − s_j + h (i − j) v_i."""
    n = P.n
    hw = P.headway
    for i in range(1, n):
        xi_ = ws[2, i] + P.offset[i]
        vi_ = ws[3, i]
        ai_ = ws[4, i]
        sx = 0.0
        sv = 0.0
        sa = 0.0
        for q in range(P.indptr[i - 1], P.indptr[i]):
            w = P.weights[seg, q]
            if w == 0.0:
                continue
            j = P.indices[q]
            d = hw * (i - j)
            sx += w * (xi_ - ws[5, q] - P.offset[j] + d * vi_)
            sv += w * (vi_ - ws[6, q] + d * ai_)
            sa += w * (ai_ - ws[7, q])
        u[i] = -(P.kx[i] * sx + P.kv[i] * sv + P.ka[i] * sa)


@njit(cache=True, inline="always")
def vehicle_dynamics(P, y, acc, u, dy, alpha, sat):
    """Feedback linearisation (eq. 10, nominal parameters), actuator limits and lag, and the
    true engine dynamics (eq. 8). Fills ``dy``, the applied input ``alpha`` (N) and ``sat``
    (1 where a limit is active)."""
    n = P.n
    for j in range(n):
        v = y[n + j]
        mu_hat = engine_constant(v, j, P.nmu_sp, P.nmu_val, P.nmu_len)
        res_hat = resistance(v, j, P.nmass, P.naero, P.nmech, P.nsing, P.nwind)
        rel_hat = v + P.nwind[j]
        command = (P.nmass[j] * mu_hat * u[j] + P.nmass[j] * (acc[j] + res_hat)
                   + 2.0 * P.naero[j] * mu_hat * abs(rel_hat) * acc[j])
        hi = min(P.max_force[j], P.nmass[j] * (P.max_acc[j] + res_hat))
        lo = max(-P.max_brake[j], P.nmass[j] * (res_hat - P.max_dec[j]))
        lo = min(lo, hi)
        sat[j] = 0.0
        if command > hi:
            command = hi
            sat[j] = 1.0
        elif command < lo:
            command = lo
            sat[j] = 1.0
        alpha[j] = command
        drive = command
        if P.has_lag:
            if P.lag[j] > 0.0:
                drive = y[3 * n + j]
                dy[3 * n + j] = (command - drive) / P.lag[j]
            else:
                dy[3 * n + j] = 0.0
        mu = engine_constant(v, j, P.mu_sp, P.mu_val, P.mu_len)
        dy[j] = v
        dy[n + j] = acc[j]
        dy[2 * n + j] = -y[2 * n + j] / mu + drive / (P.mass[j] * mu)


@njit(cache=True)
def closed_loop_rhs(P, t, left, y, z, held, ws, dy, sig):
    """Right-hand side of the closed loop at time ``t``.

    ``y`` is the current state, ``z`` the state at ``t − τ(t)`` (continuous delayed model) and
    ``held`` the newest packets (sampled model); ``left`` selects left limits at a switch.
    Fills ``dy`` (state derivative) and the rows of ``sig``: 0 the commanded jerk u (m/s³,
    eq. 13), 1 the applied input α (N, eq. 10 after the limits), 2 the saturation flags.
    """
    u = sig[0]
    gather_current(P, y, ws)
    if P.sampled:
        gather_packets(P, t, held, ws)
    else:
        gather_delayed(P, z, ws)
    n = P.n
    u[0] = leader_command(P, t, left, y[n], ws[0, 0])
    consensus_commands(P, segment_index(P.seg_starts, t, left), ws, u)
    vehicle_dynamics(P, y, ws[0], u, dy, sig[1], sig[2])


@njit(cache=True)
def _stage(P, s, t, h, y, k, ytmp, z, left_end, cur, have_cur, r_t, r_h, r_coef, first,
           count, cap, held, ws, sig):
    """Evaluate stage ``s`` (1..6 → k[s]) of the Dormand–Prince step. Returns True if the
    delayed argument lies inside the current step (overlap)."""
    cs = stage_state(s, h, y, k, ytmp)
    ts = t + cs * h
    left = left_end and cs == 1.0
    kk = k[s]
    if P.sampled:  # no delayed argument: the held packets are constant over the step
        closed_loop_rhs(P, ts, left, ytmp, ytmp, held, ws, kk, sig)
        return False
    tau = delay_value(ts, left, P.dkind, P.dpar, P.dtimes, P.dvals)
    theta = ts - tau
    if theta > t and tau <= SMALL_DELAY * h:
        # Delay far below the step: y(t_s − τ) = Y_s − τ·ẏ(t_s) + O(τ²), with ẏ(t_s) from
        # the stage itself evaluated without delay (the RK method of the τ → 0 limit).
        closed_loop_rhs(P, ts, left, ytmp, ytmp, held, ws, kk, sig)
        for c in range(ytmp.size):
            z[c] = ytmp[c] - tau * kk[c]
        closed_loop_rhs(P, ts, left, ytmp, z, held, ws, kk, sig)
        return False
    delayed_state(P, theta, t, h, cur, have_cur, r_t, r_h, r_coef, first, count, cap, z)
    closed_loop_rhs(P, ts, left, ytmp, z, held, ws, kk, sig)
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
def stored_state(theta, t_step, h_step, cur, have_cur, r_t, r_h, r_coef, first, count, cap,
                 out):
    """y(θ) for θ after the initial history: a stored step, the current step's continuous
    extension (``have_cur``) or the newest stored step extrapolated (the first guess of an
    overlapping step). Returns False when θ lies in the initial history (``out`` untouched)."""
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
def ring_store(r_t, r_h, r_coef, first, count, cap, t, h, coef, horizon):
    """Drop stored steps that end before ``horizon`` (no delayed argument reaches them), grow
    the ring if full, store step [t, t+h] with coefficients ``coef``.

    The callers pass ``t − τ_max``: the output samples inside the step just taken read the
    solution at their own time minus the delay, which may lie up to h before t + h − τ_max.
    (Dropping up to t + h − τ_max made those samples extrapolate an older step: the recorded
    command and throttle were off by ≈ 1e-7 relative, the trajectories were not affected.)

    Returns ``(r_t, r_h, r_coef, first, count, cap, slot)``."""
    while count > 1 and r_t[first] + r_h[first] < horizon:
        first = (first + 1) % cap
        count -= 1
    if count == cap:
        new_cap = 2 * cap
        nt = np.zeros(new_cap)
        nh = np.ones(new_cap)
        nc = np.zeros((new_cap, 5, coef.shape[1]))
        for q in range(count):
            src = (first + q) % cap
            nt[q] = r_t[src]
            nh[q] = r_h[src]
            nc[q] = r_coef[src]
        r_t, r_h, r_coef, cap, first = nt, nh, nc, new_cap, 0
    slot = (first + count) % cap
    r_t[slot] = t
    r_h[slot] = h
    r_coef[slot] = coef
    return r_t, r_h, r_coef, first, count + 1, cap, slot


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
    x_cur[:, :] = k[1:7]
    _dense_coefficients(y, ynew, k, h, cur)
    ynew_prev[:] = ynew


@njit(cache=True, inline="always")
def end_pass(it, n, h, y, ynew, ynew_prev, k, x_cur, g_prev, r_prev, sc, rtol, atol, rho,
             prev_change):
    """After pass ``it`` (0-based) of the overlap iteration: the change of the end point in
    units of the tolerance, the contraction factor ρ seen so far, and, if not converged, the
    Anderson(1) mixing of the stages and the end point they give.

    Returns ``(converged, rho, change)``."""
    change = iteration_change(n, y, ynew, ynew_prev, rtol, atol, sc)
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


@njit(cache=True)
def _record_samples(P, t, h, t_new, slot, r_coef, samples, next_send):
    """Store every vehicle's measured (x, v, a) + noise at its send times in (t, t_new]."""
    n = P.n
    beacons = P.send_times.shape[1]
    for j in range(n):
        while next_send[j] < beacons:
            k = next_send[j]
            ts = P.send_times[j, k]
            if ts > t_new * (1.0 + 1e-14) + 1e-14:
                break
            frac = (ts - t) / h
            x = eval_dense(r_coef, slot, frac, j)
            v = eval_dense(r_coef, slot, frac, n + j)
            xi = eval_dense(r_coef, slot, frac, 2 * n + j)
            a = xi - resistance(v, j, P.mass, P.aero, P.mech, P.sing, P.wind)
            samples[j, k, 0] = x + P.noise[j, k, 0]
            samples[j, k, 1] = v + P.noise[j, k, 1]
            samples[j, k, 2] = a + P.noise[j, k, 2]
            next_send[j] += 1


@njit(cache=True)
def _deliver(P, t_new, ev_idx, n_ev, samples, held):
    """Apply the packets arriving up to ``t_new``: a link keeps its newest packet."""
    while ev_idx < n_ev and P.ev_time[ev_idx] <= t_new * (1.0 + 1e-13) + 1e-14:
        q = P.ev_link[ev_idx]
        j = P.ev_sender[ev_idx]
        k = P.ev_beacon[ev_idx]
        sent = P.send_times[j, k]
        if sent >= held[3, q]:
            held[0, q] = samples[j, k, 0]
            held[1, q] = samples[j, k, 1]
            held[2, q] = samples[j, k, 2]
            held[3, q] = sent
        ev_idx += 1
    return ev_idx


@njit(cache=True)
def integrate(P, t_end, rtol, atol, h_init, h_max, breakpoints, t_out, div_pos, div_speed,
              max_steps):
    """Integrate the closed loop from 0 to ``t_end``; sample at ``t_out``.

    Returns ``(Y, U, ALPHA, SAT, n_filled, status, t_stop, n_steps, n_rejected, n_iter)``.
    """
    n = P.n
    dim = P.y0.size
    n_out = t_out.size
    Y = np.full((n_out, dim), np.nan)
    U = np.full((n_out, n), np.nan)
    ALPHA = np.full((n_out, n), np.nan)
    SAT = np.zeros((n_out, n))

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
    sig = np.zeros((3, n))
    ynew_prev = np.empty(dim)
    x_cur = np.empty((6, dim))
    g_prev = np.empty((6, dim))
    r_prev = np.empty((6, dim))
    n_links = P.link_sender.size
    ws = np.zeros((8, n + P.indices.size + n_links))
    # sampled communication: the newest packet per link (x, v, a, send time), the samples
    held = np.zeros((4, n_links))
    for q in range(n_links):
        j = P.link_sender[q]
        held[0, q] = P.y0[j]
        held[1, q] = P.y0[n + j]
        held[2, q] = P.y0[2 * n + j] - resistance(P.y0[n + j], j, P.mass, P.aero, P.mech,
                                                  P.sing, P.wind)
    samples = np.zeros(P.noise.shape)
    next_send = np.zeros(n, dtype=np.int64)
    ev_idx = 0
    n_ev = P.ev_time.size

    t = 0.0
    # outputs at t = 0 (and any t_out <= 0)
    out_idx = 0
    history_state(P, -delay_value(0.0, False, P.dkind, P.dpar, P.dtimes, P.dvals), z)
    closed_loop_rhs(P, 0.0, False, y, z, held, ws, k[0], sig)
    while out_idx < n_out and t_out[out_idx] <= 0.0:
        Y[out_idx] = y
        U[out_idx] = sig[0]
        ALPHA[out_idx] = sig[1]
        SAT[out_idx] = sig[2]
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
            theta = t - delay_value(t, False, P.dkind, P.dpar, P.dtimes, P.dvals)
            delayed_state(P, theta, t, h, cur, False, r_t, r_h, r_coef, first, count, cap, z)
            closed_loop_rhs(P, t, False, y, z, held, ws, k[0], sig)
            need_k1 = False

        overlap = False
        for s in range(1, 7):
            if _stage(P, s, t, h, y, k, ytmp, z, lands, cur, False, r_t, r_h, r_coef, first,
                      count, cap, held, ws, sig):
                overlap = True
            if s == 6:
                ynew[:] = ytmp
        converged = True
        step_iters = 0
        rho = 0.0
        if overlap:
            converged = False
            prev_change = 0.0
            for it in range(12):
                n_iter_total += 1
                step_iters += 1
                begin_pass(h, y, ynew, k, cur, x_cur, ynew_prev)
                for s in range(1, 7):
                    _stage(P, s, t, h, y, k, ytmp, z, lands, cur, True, r_t, r_h, r_coef,
                           first, count, cap, held, ws, sig)
                    if s == 6:
                        ynew[:] = ytmp
                converged, rho, prev_change = end_pass(it, n, h, y, ynew, ynew_prev, k, x_cur,
                                                       g_prev, r_prev, sc, rtol, atol, rho,
                                                       prev_change)
                if converged:
                    break
        err = error_norm(n, h, y, ynew, k, rtol, atol, sc)
        if err > 1.0 or not converged:
            n_rej += 1
            h = rejected_step(h, err, converged, rho)
            facmax = 1.0
            continue

        # --- accept ---------------------------------------------------------------------
        n_steps += 1
        _dense_coefficients(y, ynew, k, h, cur)
        r_t, r_h, r_coef, first, count, cap, slot = ring_store(
            r_t, r_h, r_coef, first, count, cap, t, h, cur[0], t - tau_max - 1e-9)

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
            closed_loop_rhs(P, to, to == t_new and lands, ytmp, z, held, ws, k[1], sig)
            Y[out_idx] = ytmp
            U[out_idx] = sig[0]
            ALPHA[out_idx] = sig[1]
            SAT[out_idx] = sig[2]
            out_idx += 1
        if P.sampled:
            _record_samples(P, t, h, t_new, slot, r_coef, samples, next_send)
            ev_idx = _deliver(P, t_new, ev_idx, n_ev, samples, held)

        y[:] = ynew
        for c in range(dim):
            k[0, c] = k[6, c]
        t = t_new
        if lands:
            need_k1 = True

        # divergence: spacing or speed error beyond the thresholds, or non-finite state
        if diverged(n, y, P.offset, P.headway, div_pos, div_speed):
            status = STATUS_DIVERGED
            break

        h = accepted_step(h, err, facmax, h_max, rho)
        facmax = 5.0
        iter_cost = overlap_cost(iter_cost, overlap, step_iters)
        if iter_cost > 0.0 and not P.sampled:
            h = tau_step(h, iter_cost, delay_value(t, False, P.dkind, P.dpar, P.dtimes,
                                                   P.dvals))

    return Y, U, ALPHA, SAT, out_idx, status, t, n_steps, n_rej, n_iter_total
