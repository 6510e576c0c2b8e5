"""Stability measures of a scenario, one call each: what ``platoonlab design`` optimises.

Each function reads the scenario's topology, controller gains and delay the way
:func:`~platoonlab.stability.certify_scenario` does (through :func:`scenario_gains` and
:func:`~platoonlab.stability._certificate.platoon_margin`), so that a measure and the
certificate of the same scenario agree exactly: ``scenario_margin(s).tau ==
certify_scenario(s).exact_margin``. A new controller kind adds its branch to
:func:`scenario_gains` (or its own certificate) and every measure follows.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from platoonlab.errors import PlatoonlabInputError
from platoonlab.stability._certificate import platoon_margin
from platoonlab.stability._margin import DelayMargin, h_eigenvalues
from platoonlab.stability._matrices import platoon_matrices
from platoonlab.stability._modal import modal_max_delay
from platoonlab.stability._scenario_delay import delay_bounds, has_switching, lmi_rate_bound
from platoonlab.stability._scenario_model import beyond_seed_loop, scenario_gains
from platoonlab.stability._schedule import (
    as_delay_margin,
    schedule_modes,
    smallest_mode,
    topology_string,
)
from platoonlab.stability._string import StringStability, where_stable
from platoonlab.stability._system import DelaySystem

__all__ = ["beyond_seed_loop", "delay_free_decay_rate", "scenario_decay_rate", "scenario_gains",
           "scenario_margin", "scenario_string_stability", "scenario_tv_delay"]


def scenario_margin(scenario: Any) -> DelayMargin:
    """Exact constant-delay margin (s) of the scenario's platoon: the certificate's
    ``exact_margin`` (0 if unstable without delay); outside the seed's model (actuator lag,
    model mismatch, time headway) that of the linearised loop, as the certificate's; over a
    ``[[topology.schedule]]`` the smallest of its topologies' margins
    (:mod:`~platoonlab.stability._schedule`)."""
    scenario_gains(scenario)  # a classic kind: refused, naming controller.kind
    return _margin(scenario, beyond_seed_loop(scenario))


def _margin(scenario: Any, loop: Any) -> DelayMargin:
    """:func:`scenario_margin`, given the scenario's ``loop`` beyond the seed's model (None
    within it)."""
    if has_switching(scenario)[0]:
        return smallest_mode(schedule_modes(scenario, loop)).margin
    kx, kv, ka = scenario_gains(scenario)
    if loop is None:
        return platoon_margin(scenario.build_topology().H, kx, kv, ka, scenario.delay.states)
    from platoonlab.stability._classic_margin import classic_margin

    return as_delay_margin(classic_margin(loop))


def delay_free_decay_rate(H: Any, kx: float, kv: float, ka: float) -> float:
    """Decay rate (1/s) of the platoon without delay: ``-max Re s`` over the roots of
    ``s³ + λ (k_a s² + k_v s + k_x)`` for every eigenvalue λ of H (the spectrum of A0 + A1 of
    eq. 16 at τ = 0, which is block triangular over the modes). Negative if unstable.
    """
    lam = h_eigenvalues(np.asarray(getattr(H, "H", H), dtype=float))
    comp = np.zeros((lam.size, 3, 3), dtype=complex)
    comp[:, 0, 0] = -lam * ka
    comp[:, 0, 1] = -lam * kv
    comp[:, 0, 2] = -lam * kx
    comp[:, 1, 0] = 1.0
    comp[:, 2, 1] = 1.0
    return float(-np.max(np.linalg.eigvals(comp).real))


def scenario_decay_rate(scenario: Any) -> float:
    """Delay-free decay rate (1/s) of the scenario's platoon (see :func:`delay_free_decay_rate`)."""
    return delay_free_decay_rate(scenario.build_topology().H, *scenario_gains(scenario))


def scenario_tv_delay(scenario: Any, rate: float | None = None, criterion: str = "jensen",
                      solver: str = "CLARABEL") -> float:
    """Largest delay bound (s) an LMI criterion certifies for a time-varying delay.

    Parameters
    ----------
    scenario : Scenario
    rate : float, optional
        Bound h on the delay's derivative (``0 <= h < 1``; default the scenario's own,
        0 for a constant delay).
    criterion : str
        One of :data:`~platoonlab.stability.CRITERIA` (``"jensen"``: Park et al. 2011
        reciprocally convex Jensen bound for h > 0).
    solver : str
        SDP solver.

    Returns
    -------
    float
        Certified τ_max (s): stable for every delay with ``0 <= τ(t) <= τ_max``,
        ``τ'(t) <= h``. Symmetric H: by modes (exact reduction); otherwise the full LMI.
    """
    if rate is None:
        _tau, h, constant, _note = delay_bounds(scenario)
        rate = lmi_rate_bound(h, constant)
    if not 0.0 <= rate < 1.0:
        raise PlatoonlabInputError(f"stability: rate bound must be in [0, 1), got {rate}")
    kx, kv, ka = scenario_gains(scenario)
    H = scenario.build_topology().H
    if scenario.delay.states == "all" and np.array_equal(H, H.T):
        return modal_max_delay(H, kx, kv, ka, criterion, h=rate, solver=solver)
    A0, A1 = platoon_matrices(H, kx, kv, ka, states=scenario.delay.states)
    return float(DelaySystem(A0, A1).max_delay(criterion, h=rate, solver=solver).tau)


def scenario_string_stability(scenario: Any, *, margin: DelayMargin | None = None
                              ) -> StringStability:
    """String stability at the scenario's delay (its maximum), as the certificate reports it
    (``applicable`` is false for a topology that is not of predecessor type; the verdict and
    the peak are ``None``/nan for a loop not asymptotically stable at that delay, see
    :func:`~platoonlab.stability._string.where_stable`). ``margin``: the scenario's
    :func:`scenario_margin`, when the caller has it already."""
    scenario_gains(scenario)  # a classic kind: refused, naming controller.kind
    tau = delay_bounds(scenario)[0]
    loop = beyond_seed_loop(scenario)
    ss = topology_string(scenario, tau, scenario.build_topology(), loop)
    if not ss.applicable:
        return ss
    verdict, _gain, why = where_stable(margin or _margin(scenario, loop), ss.string_stable,
                                       ss.peak_gain, tau)
    if not why:
        return ss
    return StringStability(True, float("nan"), float("nan"), verdict, False, why)
