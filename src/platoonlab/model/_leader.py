"""The leader's command: its jerk profile, or the tracking law of a reference speed."""

from __future__ import annotations

from typing import Any

import numpy as np
from numba.extending import register_jitable

from platoonlab._tables import bisect, step_table


@register_jitable
def reference_speed(plan: Any, t: float, left: bool) -> tuple[float, float]:
    """The reference speed (m/s) and its slope (m/s²) at ``t`` (left limits at a corner if
    ``left``): the piecewise-linear table plus ``ref_amplitude`` sin(``ref_omega``
    (t − ``ref_start``)) after ``ref_start``."""
    times = plan.ref_times
    speeds = plan.ref_speeds
    m = times.size
    k = bisect(times, t, not left) - 1
    if k < 0:
        v = speeds[0]
        slope = 0.0
    elif k >= m - 1:
        v = speeds[m - 1]
        slope = 0.0
    else:
        slope = (speeds[k + 1] - speeds[k]) / (times[k + 1] - times[k])
        v = speeds[k] + slope * (t - times[k])
    amp = plan.ref_amplitude
    if amp != 0.0 and (t > plan.ref_start or (t == plan.ref_start and not left)):
        arg = plan.ref_omega * (t - plan.ref_start)
        v += amp * np.sin(arg)
        slope += amp * plan.ref_omega * np.cos(arg)
    return v, slope


@register_jitable(inline="always")
def leader_command(plan: Any, t: float, left: bool, speed: float, accel: float) -> float:
    """The leader's jerk u_0 (m/s³) at ``t``: its jerk profile, or, when tracking a reference
    speed, u_0 = k_a (v̇_ref + k_v (v_ref − v_0) − a_0) with its speed v_0 (m/s) and
    acceleration a_0 (m/s²)."""
    if not plan.tracking:
        return step_table(t, plan.jerk_times, plan.jerk_values, left)
    v_ref, slope = reference_speed(plan, t, left)
    return plan.acceleration_gain * (slope + plan.speed_gain * (v_ref - speed) - accel)
