r"""The nonlinear longitudinal vehicle model of the seed (eq. 8) and its exact feedback
linearisation (eq. 10), written once.

Every function takes the :class:`~platoonlab.model.VehicleArrays` of the platoon and a vehicle
index ``j``. They are plain Python and NumPy — ``speed`` and the other signals may be floats or
arrays — and are compiled inline into the kernel wherever it calls them
(:func:`numba.extending.register_jitable`), so the readable path and the compiled one run the
same lines. Eq. (8):

.. math::

    \dot x = v,\qquad
    \dot v = \xi - g\sin\theta - \frac{d_m}{m} - \frac{k_a}{m}(v + w)\,|v + w|,\qquad
    \dot\xi = -\frac{\xi}{\mu(v)} + \frac{\alpha}{m\,\mu(v)},

and eq. (10), the throttle that makes :math:`\dot a = u` under the parameters it is given:
:math:`\alpha = m\mu u + m\xi + 2k_a\mu|v+w|\,a` with :math:`\xi = a + r(v)`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba.extending import overload, register_jitable

GRAVITY = 9.81
"""Acceleration of gravity, m/s²."""


@register_jitable
def resistance(p: Any, j: Any, speed: Any) -> Any:
    """Resisting specific force r(v) = g sinθ + d_m/m + (k_a/m)(v+w)|v+w| of vehicle ``j``
    (an index, or in Python an array of indices), m/s² (eq. 8); ``speed`` in m/s."""
    rel = speed + p.wind[j]
    return (GRAVITY * p.sin_grade[j] + p.mech[j] / p.mass[j]
            + p.aero[j] / p.mass[j] * rel * np.abs(rel))


def _time_constant(p: Any, j: int, speed: Any) -> Any:
    """μ(v) of vehicle ``j`` in Python (``speed`` a float or an array): its table of
    ``mu_len[j]`` points interpolated by :func:`numpy.interp` (held beyond the ends)."""
    m = p.mu_len[j]
    if m == 1:
        return p.mu_values[j, 0]
    return np.interp(speed, p.mu_speeds[j, :m], p.mu_values[j, :m])


def engine_time_constant(p: Any, j: Any, speed: Any) -> Any:
    """μ(v) of vehicle ``j``, s: its table interpolated linearly, held beyond the ends.

    In Python ``j`` may also be an array of vehicle indices, one per column of ``speed``
    (samples of shape (time, vehicle)); compiled, ``j`` is one index."""
    if np.ndim(j) == 0:
        return _time_constant(p, j, speed)
    j = np.asarray(j)
    speed = np.asarray(speed)
    mu = np.broadcast_to(p.mu_values[j, 0], speed.shape).copy()  # constant μ: the table's one
    for c in np.flatnonzero(p.mu_len[j] > 1):  # the vehicles with a speed table
        mu[..., c] = _time_constant(p, int(j[c]), speed[..., c])
    return mu


@overload(engine_time_constant)
def _engine_time_constant_compiled(p, j, speed):  # type: ignore[no-untyped-def]
    """The same for one vehicle ``j`` and a float ``speed``, compiled: the interpolation
    written out in the body, as a call in it would keep LLVM from inlining the function into
    its callers (measured, a loop over 6,001 × 5 samples: 2.4 ms with the table lookup a call,
    0.045 ms so)."""
    def impl(p, j, speed):  # type: ignore[no-untyped-def]
        m = p.mu_len[j]
        xs = p.mu_speeds
        ys = p.mu_values
        if m == 1 or speed <= xs[j, 0]:
            return ys[j, 0]
        if speed >= xs[j, m - 1]:
            return ys[j, m - 1]
        k = 0
        while xs[j, k + 1] < speed:
            k += 1
        w = (speed - xs[j, k]) / (xs[j, k + 1] - xs[j, k])
        return ys[j, k] + w * (ys[j, k + 1] - ys[j, k])
    return impl


@register_jitable
def acceleration(p: Any, j: int, speed: Any, engine_force: Any) -> Any:
    """a = ξ − r(v) (eq. 8), m/s²; ``engine_force`` ξ in m/s²."""
    return engine_force - resistance(p, j, speed)


@register_jitable
def engine_rate(p: Any, j: int, speed: Any, engine_force: Any, drive: Any) -> Any:
    """dξ/dt = −ξ/μ(v) + α/(m μ(v)) (eq. 8), m/s³; ``drive`` α in N."""
    mu = engine_time_constant(p, j, speed)
    return -engine_force / mu + drive / (p.mass[j] * mu)


@register_jitable
def throttle_for_jerk(p: Any, j: Any, speed: Any, accel: Any, jerk: Any) -> Any:
    """Throttle α (N) that makes ȧ = ``jerk`` (m/s³) under the parameters ``p`` (eq. 10), for
    the measured speed (m/s) and acceleration (m/s²): α = m μ u + m ξ̂ + 2 k_a μ |v + w| a with
    ξ̂ = a + r(v)."""
    mu = engine_time_constant(p, j, speed)
    rel = speed + p.wind[j]
    return (p.mass[j] * mu * jerk + p.mass[j] * (accel + resistance(p, j, speed))
            + 2.0 * p.aero[j] * mu * np.abs(rel) * accel)


@register_jitable
def throttle_limits(act: Any, nominal: Any, j: int, speed: Any) -> tuple[Any, Any]:
    """Range (lo, hi) of vehicle ``j``'s input α at ``speed`` (N; infinite: no limit), from its
    :class:`~platoonlab.model.Actuators`: hi = min(F_max, m̂ (a_max + r̂(v))), lo = max(−B_max,
    m̂ (r̂(v) − d_max)), lo ≤ hi, with the nominal mass and resistance (so that at a steady
    engine force the acceleration stays in [−d_max, a_max])."""
    res = resistance(nominal, j, speed)
    hi = min(act.max_force[j], nominal.mass[j] * (act.max_acc[j] + res))
    lo = max(-act.max_brake[j], nominal.mass[j] * (res - act.max_dec[j]))
    return min(lo, hi), hi
