"""Standstill: a car whose speed falls to zero stops, its brakes holding it, and moves off when
its drivetrain pushes it forward again (``[actuator] standstill``).

Written once for both integrators: the modes, the event function whose upward zero crossing
switches a vehicle's mode, the one transition made there, and what a stopped vehicle's
right-hand side is. The event tolerances are shared too, so that both integrators take the
same decisions. Nothing here depends on the vehicle model: callers supply the speed and the
acceleration.
"""

from __future__ import annotations

from typing import Any

from numba.extending import register_jitable

MOVING, STOPPED, NO_STANDSTILL = 0, 1, -1
"""A vehicle's standstill mode (the integer the integrators keep per vehicle): moving, stopped
with the brakes holding, or moving with standstill not modelled (``[actuator] standstill =
false``: the speed may turn negative, as in the seed's linear analysis)."""

EVENT_SNAP = 1e-9
"""Standstill switches within this fraction of the step of the earliest one are located
together (one retake of the step ends at all of them), and a switch within it of the step's
end is taken at the end, not by retaking the step; both integrators. Vehicles in the same
state stop or move off together, but their roots, found separately, differ by rounding (more
than 1e-12 of the step): with 1e-12 each retake located one of them, the next landing step
found the others a hair inside it, and plexe-consensus on a complete graph at 1.05× its
margin took 4,988,895 retakes without passing t = 141.8 s (issue 23); with 1e-9, 1,037 retakes
to the end of the run."""
EVENT_AT_START = 1e-12
"""A switch found within this time (relative to max(1, t)) of the step's start is made there,
without a step (a car that moves off with a ≈ 0 and stops again at once); both integrators."""


@register_jitable
def standstill_event(moving: bool, speed: float, acceleration: float) -> float:
    """The event function of a vehicle's standstill: its mode switches where this crosses zero
    upwards. While the vehicle moves (``moving`` true) it is −v (it stops when its ``speed``
    falls to 0, m/s); while it stands, its drivetrain's ``acceleration`` a (m/s²; it moves off
    when a turns positive)."""
    if moving:
        return -speed
    return acceleration


@register_jitable
def switch_mode(n: int, mode: Any, j: int, y: Any) -> int:
    """Switch vehicle ``j``'s standstill mode in place (``n`` vehicles, state ``y``): a moving
    one stops, its speed set to exactly 0 (so that it stays 0 while it stands, see
    :func:`hold_stopped`); a stopped one moves off. Returns the new mode. The one transition
    both integrators make at a located :func:`standstill_event`."""
    if mode[j] == MOVING:
        mode[j] = STOPPED
        y[n + j] = 0.0
    else:
        mode[j] = MOVING
    return mode[j]  # type: ignore[no-any-return]


@register_jitable(inline="always")
def hold_stopped(n: int, mode: Any, dy: Any) -> None:
    """A stopped vehicle stays where it is: ẋ = v̇ = 0 while its ``mode`` is :data:`STOPPED`.

    Its drivetrain keeps following the command (ȧ = u, or eq. 8's ξ̇ for the nonlinear
    model): the brakes hold the car while the acceleration the drivetrain would produce, a, is
    ≤ 0, and it moves off when a turns positive (:func:`standstill_event`), as a car with its
    brakes held by the controller does (SUMO clamps the speed at 0 the same way)."""
    for j in range(n):
        if mode[j] == STOPPED:
            dy[j] = 0.0
            dy[n + j] = 0.0
