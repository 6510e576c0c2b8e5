"""Seed Theorem 1 (eq. 18): Razumikhin delay bound for a constant delay.

``tau* = lambda_min(F) / (||Q1|| + ||Q2|| + 2 r ||P||)`` with ``F = -(P Ac + Ac^T P) > 0``,
``Ac = C0 + C1``, ``Q1 = P M1 P^{-1} M1^T P`` (``M1 = C1 C0``), ``Q2 = P M2 P^{-1} M2^T P``
(``M2 = C1^2``), ``r > 1`` (Yang et al., IJCAS 2019, Theorem 1; spectral norms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla

from platoonlab.errors import PlatoonlabInputError
from platoonlab.stability._cvxpy import cvxpy as cp
from platoonlab.stability._lmi import check_solver

FloatArray = npt.NDArray[np.float64]

__all__ = ["Theorem1Result", "theorem1_bound", "theorem1_tau"]


@dataclass(frozen=True, eq=False)
class Theorem1Result:
    """Theorem 1 bound.

    Attributes
    ----------
    tau : float
        Best bound (s) over the methods tried (0.0 if the system is unstable without delay).
    method : str
        Method that gave ``tau`` (``"lyapunov"`` or ``"sdp"``; ``"none"`` if unstable).
    r : float
        Razumikhin factor used (``r > 1``; the bound decreases in ``r``, so ``r -> 1+`` is
        the supremum).
    taus : dict
        Bound (s) per method (``nan`` if a method failed).
    P : ndarray or None
        Matrix ``P`` of the best method.
    note : str
    """

    tau: float
    method: str
    r: float
    taus: dict[str, float] = field(default_factory=dict)
    P: FloatArray | None = None
    note: str = ""


def theorem1_tau(P: FloatArray, C0: FloatArray, C1: FloatArray, r: float) -> float:
    """Evaluate eq. (18) for a given ``P > 0`` (0.0 if ``F`` is not positive definite)."""
    Ac = C0 + C1
    F = -(P @ Ac + Ac.T @ P)
    lmin = float(np.min(np.linalg.eigvalsh((F + F.T) / 2)))
    if lmin <= 0 or float(np.min(np.linalg.eigvalsh(P))) <= 0:
        return 0.0
    Pinv = np.linalg.inv(P)
    M1 = C1 @ C0
    M2 = C1 @ C1
    Q1 = P @ M1 @ Pinv @ M1.T @ P
    Q2 = P @ M2 @ Pinv @ M2.T @ P
    den = np.linalg.norm(Q1, 2) + np.linalg.norm(Q2, 2) + 2 * r * np.linalg.norm(P, 2)
    return float(lmin / den)


def theorem1_bound(C0: FloatArray, C1: FloatArray, r: float = 2.0,
                   methods: tuple[str, ...] = ("lyapunov", "sdp"),
                   solver: str = "CLARABEL") -> Theorem1Result:
    """Theorem 1 with ``P`` from (a) a Lyapunov equation and (b) an SDP maximising the bound.

    Parameters
    ----------
    C0, C1 : ndarray (m, m)
        Undelayed / delayed matrices (seed eq. 17).
    r : float
        Razumikhin factor, ``r > 1`` (seed: 2).
    methods : tuple of str
        ``"lyapunov"``: ``Ac^T P + P Ac = -I`` (so ``F = I``). ``"sdp"``: the bound is
        homogeneous of degree 0 in ``P``, so fix ``F >= I`` and minimise
        ``g1 + g2 + 2 r p`` s.t. ``[[g1 I, P M1], [M1^T P, P]] >= 0`` (Schur complement of
        ``Q1 <= g1 I``), the same with ``M2`` and ``g2``, and ``P <= p I``; eq. (18) is then
        evaluated exactly with the optimal ``P``.
    solver : str

    Returns
    -------
    Theorem1Result
    """
    r = float(r)
    if not r > 1.0:
        raise PlatoonlabInputError(f"stability: Theorem 1 needs r > 1, got {r}")
    C0 = np.asarray(C0, dtype=float)
    C1 = np.asarray(C1, dtype=float)
    Ac = C0 + C1
    if np.max(np.linalg.eigvals(Ac).real) >= 0:
        return Theorem1Result(0.0, "none", r, {m: 0.0 for m in methods}, None,
                              "C0 + C1 is not Hurwitz: Theorem 1 gives no bound")
    m = C0.shape[0]
    taus: dict[str, float] = {}
    Ps: dict[str, FloatArray] = {}
    notes = []
    if "lyapunov" in methods:
        P = sla.solve_continuous_lyapunov(Ac.T, -np.eye(m))
        P = (P + P.T) / 2
        taus["lyapunov"] = theorem1_tau(P, C0, C1, r)
        Ps["lyapunov"] = P
    if "sdp" in methods:
        name = check_solver(solver)
        Pv = cp.Variable((m, m), symmetric=True)
        g1, g2, p = cp.Variable(), cp.Variable(), cp.Variable()
        M1, M2 = C1 @ C0, C1 @ C1
        eye = np.eye(m)

        def sym(X: cp.Expression) -> cp.Expression:
            return (X + X.T) / 2

        cons = [sym(-(Pv @ Ac + Ac.T @ Pv)) >> eye,
                sym(cp.bmat([[g1 * eye, Pv @ M1], [M1.T @ Pv, Pv]])) >> 0,
                sym(cp.bmat([[g2 * eye, Pv @ M2], [M2.T @ Pv, Pv]])) >> 0,
                Pv << p * eye]
        try:
            prob = cp.Problem(cp.Minimize(g1 + g2 + 2 * r * p), cons)
            prob.solve(solver=name)
            if Pv.value is None:
                raise RuntimeError(f"solver status {prob.status}")
            P = (np.asarray(Pv.value) + np.asarray(Pv.value).T) / 2
            taus["sdp"] = theorem1_tau(P, C0, C1, r)
            Ps["sdp"] = P
        except Exception as exc:  # solver trouble: keep the Lyapunov value
            taus["sdp"] = math.nan
            notes.append(f"SDP failed: {type(exc).__name__}: {exc}"[:200])
    valid = {k: v for k, v in taus.items() if math.isfinite(v)}
    if not valid:
        return Theorem1Result(0.0, "none", r, taus, None, "; ".join(notes))
    best = max(valid, key=lambda k: valid[k])
    notes.append("tau* decreases in r; r -> 1+ gives the supremum")
    return Theorem1Result(valid[best], best, r, taus, Ps[best], "; ".join(notes))
