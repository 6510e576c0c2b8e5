"""LMI criteria through the modal decomposition, for any criterion of :class:`DelaySystem`."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from platoonlab.stability._matrices import mode_matrices


def modes_max_delay(modes: Sequence[float], kx: float, kv: float, ka: float, criterion: str,
                    h: float = 0.0, solver: str = "CLARABEL",
                    limit: Callable[[Any], Any] | None = None) -> float:
    """Largest delay (s) ``criterion`` certifies for every mode ``λ`` of ``modes`` at once.

    The bound is the smallest of the modes' bounds (``0.0`` if a mode is not certified at
    all, or not stable without delay). Rather than bisecting every mode, one mode is bisected:
    the largest ``λ`` (the one the Jensen, Wirtinger and Bessel-Legendre bounds of consensus
    were limited by in every case measured), or for Theorem 2 the smallest (its bound grows
    with ``λ``: 0.00756 s at ``λ = 1`` to 0.0679 s at ``λ = 4.73``, β = 1.5). Then each other
    mode, the other extreme first, is tested at the bound found so far: one SDP where it is
    certified there, a bisection of its own only where it is not. The bound returned is thus
    a delay at which every mode was verified certified, or (where a later mode's bisection
    lowered it) the smallest of the bisected bounds, as the minimum over modes has it; either
    way it agrees with the minimum of the separate bisections to their relative tolerance.

    Parameters
    ----------
    modes : sequence of float
        Distinct eigenvalues of a symmetric pinned Laplacian ``H`` (1).
    kx, kv, ka : float
        Position (1/s²), speed (1/s) and acceleration (1) gains of the consensus law.
    criterion : str
        A criterion of :meth:`DelaySystem.max_delay`.
    h : float
        Bound on the delay derivative (1); ``0`` for a constant delay.
    solver : str
        SDP solver.
    limit : callable, optional
        Wraps every LMI test (a time budget, :meth:`Budget.wrap`).
    """
    from platoonlab.stability._lmi import (
        check_solver,
        criterion_test,
        max_delay_of_test,
        start_delay,
    )
    from platoonlab.stability._system import DelaySystem

    # the mode the bound is usually limited by first (the order changes the cost only)
    ordered = sorted((float(m) for m in modes), reverse=criterion != "theorem2")
    ordered = ordered[:1] + ordered[-1:] + ordered[1:-1] if len(ordered) > 2 else ordered
    systems = [DelaySystem(*mode_matrices(lam, kx, kv, ka))  # type: ignore[arg-type]
               for lam in ordered]
    if not systems or not all(s.delay_free_stable for s in systems):
        return 0.0
    wrap = limit or (lambda test: test)
    name = check_solver(solver)
    tau = math.inf
    for system in systems:
        test = criterion_test(system.A0, system.A1, criterion, h, None, name)
        if math.isfinite(tau):
            if tau <= 0.0:
                return 0.0
            if wrap(test)(tau).feasible:
                continue
        start = start_delay([(system.A0, system.A1)]) if math.isinf(tau) else tau
        tau = min(tau, max_delay_of_test(test, criterion, h, name, None, limit=limit,
                                         tau_start=start).tau)
    return float(max(0.0, tau))


def modal_max_delay(H: Any, kx: float, kv: float, ka: float, criterion: str,
                    h: float = 0.0, solver: str = "CLARABEL") -> float:
    """Largest delay (s) certified by ``criterion`` for a platoon with symmetric ``H``.

    For symmetric H = QΛQᵀ the closed loop is block diagonal in the eigenbasis, and every
    criterion of :meth:`DelaySystem.max_delay` is linear in its variables with block-diagonal
    data: the full LMI is feasible iff each per-eigenvalue (3-state) LMI is. So the bound is the
    minimum over the distinct eigenvalues (:func:`modes_max_delay`). Returns 0.0 if a mode is
    not certified at all.
    """
    Hm = np.asarray(getattr(H, "H", H), dtype=float)
    if not np.allclose(Hm, Hm.T):
        raise ValueError("modal_max_delay: H must be symmetric")
    modes = np.unique(np.round(np.linalg.eigvalsh(Hm), 9))
    return modes_max_delay(modes.tolist(), kx, kv, ka, criterion, h=h, solver=solver)
