"""Graceful degradation in the closed loop: a follower whose packets are missing uses ACC.

The schedule is drawn before the run (:mod:`platoonlab.simulation._fallback`): per follower,
the times at which its mode toggles between its own law and the fallback, in the law's record
(``ControlLaw.fallback_times``, starting in its own law). :func:`fallback_commands` runs after
the followers' law (:func:`platoonlab.model._laws.follower_commands`, built-in or custom,
Python or compiled) and overwrites the command of every follower in fallback with ACC's
(Rajamani eq. 6.18 with the fallback's h, λ and r, through the follower's lag T):
Ploeg et al. (IEEE T-ITS 2015)'s degraded CACC. The toggles are breakpoints of the run.
"""

from __future__ import annotations

from typing import Any

from numba.extending import register_jitable

from platoonlab.model._classic import acc_acceleration, classic_command


@register_jitable
def fallback_active(law: Any, i: int, t: float, left: bool) -> bool:
    """Whether follower ``i`` uses the fallback at ``t`` (s): an odd number of its toggles at
    or before ``t`` (before ``t`` for the left limit ``left``)."""
    times = law.fallback_times
    lo = law.fallback_indptr[i - 1]
    hi = law.fallback_indptr[i]
    first = lo
    while lo < hi:  # the first toggle after t (at or after t for the left limit)
        mid = (lo + hi) // 2
        if times[mid] < t or (not left and times[mid] == t):
            lo = mid + 1
        else:
            hi = mid
    return (lo - first) % 2 == 1


@register_jitable(inline="always")
def fallback_commands(n: int, law: Any, t: float, left: bool, y: Any, ws: Any,
                      sig: Any) -> None:
    """Replace the command ``sig[0, i]`` (m/s³) of every follower in fallback at ``t`` by the
    ACC fallback's; ``law.fallback_gains`` = (h s, λ 1/s, r m), empty: no fallback."""
    gains = law.fallback_gains
    if gains.size == 0:
        return
    for i in range(1, n):
        if fallback_active(law, i, t, left):
            gap = y[i - 1] - y[i] - law.lengths[i - 1]
            a_des = acc_acceleration(gains, gains[2], gap, y[n + i], y[n + i - 1])
            sig[0, i] = classic_command(a_des, ws[0, i], law.lag[i])
