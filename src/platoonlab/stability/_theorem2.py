"""Seed Theorem 2 (eq. 36) for the platoon: full LMI and modal decomposition.

Modal decomposition. With every state delayed, ``C0 = C0m (x) I_n`` and
``C1 = B (x) H`` (``B = [[0,0,0],[0,0,0],[-kx,-kv,-ka]]``, variables stacked by kind). For
symmetric ``H = Q diag(lambda) Q^T`` the congruence ``T = I_3 (x) Q`` (and the corresponding
permutation) maps ``Lambda(G, R, E; C0, C1)`` to ``Lambda(T^T G T, ...; C0, B (x) diag(lambda))``
because every term of eq. (36) is of the form ``X``, ``X C``, ``C^T X C`` with ``C`` in the
system matrices. The system matrices are then block diagonal over modes, so the principal
12 x 12 submatrix of mode ``k`` (indices of mode k in the four block rows) equals the
per-mode LMI evaluated at the mode-``k`` diagonal blocks of ``G, R, E``: feasibility of the
full LMI implies feasibility of every per-mode LMI (principal submatrices of a negative
definite matrix are negative definite). Conversely, block-diagonal ``G, R, E`` assembled from
per-mode solutions make the full LMI block diagonal, hence feasible. So the full LMI is
feasible iff all per-mode LMIs are, and the largest delay is the minimum over modes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.errors import PlatoonlabInputError
from platoonlab.stability._lmi import (
    DEFAULT_THRESHOLD,
    LmiProgram,
    LmiResult,
    MaxDelayResult,
    bisect_max_delay,
    check_solver,
    lmi_feasibility,
    theorem2_lambda,
)
from platoonlab.stability._margin import _delay_free_stable, h_eigenvalues
from platoonlab.stability._matrices import platoon_matrices
from platoonlab.stability._system import DelaySystem

FloatArray = npt.NDArray[np.float64]

__all__ = ["Theorem2Result", "theorem2_mode_program", "theorem2_platoon"]


@dataclass(frozen=True)
class Theorem2Result:
    """Largest delay certified by the seed's Theorem 2 for a platoon.

    Attributes
    ----------
    tau : float
        Largest certified ``tau*`` (s) at rate bound ``h``; 0.0 if none.
    h : float
        Bound on the delay derivative.
    status : str
        ``"ok"``, ``"infeasible"``, ``"inconclusive"`` or ``"unbounded"``.
    method : str
        ``"modal"`` or ``"full"``.
    n_modes : int
        Number of distinct eigenvalues of ``H`` (modal) or 1 (full).
    critical_eigenvalue : float or None
        Eigenvalue of ``H`` whose per-mode LMI limits ``tau`` (modal).
    n_verified : int
        Number of distinct modes on which ``tau`` was verified feasible.
    n_solves : int
        Total number of LMI solves.
    worst_margin : float
        Smallest LMI margin ``t`` over the verified modes at ``tau``.
    solver : str
    tau_upper : float
        A delay (s) at which the criterion was found not feasible (inf if none).
    note : str
    """

    tau: float
    h: float
    status: str
    method: str
    n_modes: int
    critical_eigenvalue: float | None
    n_verified: int
    n_solves: int
    worst_margin: float
    solver: str
    tau_upper: float = math.inf
    note: str = ""


def theorem2_mode_program(kx: float, kv: float, ka: float) -> LmiProgram:
    """12 x 12 per-mode LMI of eq. (36) (symmetrised) with DPP parameters.

    Parameters ``lam`` (eigenvalue of H), ``tau``, ``tl = tau lam``, ``tl2 = tau lam^2`` and
    ``omh = 1 - h``, so that every product of parameters appears as a single parameter and
    re-solves skip cvxpy's canonicalisation.
    """
    C0 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    B = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-kx, -kv, -ka]])
    params = {"lam": False, "tau": True, "tl": False, "tl2": True, "omh": False}  # non-negative

    def builder(v: dict[str, Any], bmat: Callable[..., Any]) -> tuple[list[Any], list[Any]]:
        G, R, E = v["G"], v["R"], v["E"]
        lam, ta, tl, tl2, om = v["lam"], v["tau"], v["tl"], v["tl2"], v["omh"]
        BRB = B.T @ R @ B
        C0RB = C0.T @ R @ B
        L11 = (C0.T @ G + G @ C0 + lam * (B.T @ G + G @ B) + E - om * E
               + ta * (C0.T @ R @ C0) + tl * (C0RB + C0RB.T) + tl2 * BRB)
        L12 = om * E - tl * C0RB - tl2 * BRB
        L22 = tl2 * BRB - om * E
        L14 = tl * (G @ B)
        return [theorem2_lambda(L11, L12, L22, L14, G, R, ta, bmat)], [G, R, E]

    shapes = {k: ((3, 3), True) for k in ("G", "R", "E")}
    return LmiProgram(builder, shapes, params, "theorem2")


def _mode_values(lam: float, tau: float, h: float) -> dict[str, float]:
    return {"lam": lam, "tau": tau, "tl": tau * lam, "tl2": tau * lam * lam, "omh": 1.0 - h}


def theorem2_platoon(
    H: Any,
    kx: float = 1.0,
    kv: float = 1.0,
    ka: float = 1.5,
    h: float = 0.0,
    method: str = "auto",
    solver: str = "CLARABEL",
    rtol: float = 1e-4,
    threshold: float = DEFAULT_THRESHOLD,
    n_coarse: int = 12,
    eigenvalues: npt.ArrayLike | None = None,
) -> Theorem2Result:
    """Largest ``tau*`` of the seed's Theorem 2 for the platoon with all states delayed.

    Parameters
    ----------
    H : array_like (n, n), Topology, or None
        ``H = L + P``; may be ``None`` when ``eigenvalues`` (of a symmetric H) are given.
    kx, kv, ka : float
        Gains (seed: 1, 1, beta).
    h : float
        Bound on the delay derivative, ``0 <= h < 1``.
    method : {"auto", "modal", "full"}
        ``"modal"`` requires symmetric ``H`` (real eigenvalues with an orthogonal
        eigenbasis); ``"auto"`` picks modal when possible, else full.
    solver : str
        cvxpy solver name.
    rtol : float
        Relative bisection tolerance.
    n_coarse : int
        Modes bisected individually before the verification sweep (modal).
    eigenvalues : array_like, optional
        Eigenvalues of symmetric H (e.g. :func:`closed_form_eigenvalues`), bypassing H.

    Returns
    -------
    Theorem2Result

    Notes
    -----
    Modal algorithm: the per-mode largest delay ``tau*(lambda)`` is computed by bisection on
    ``n_coarse`` eigenvalues spread over the spectrum (including both ends); the candidate
    ``tau_c = (1 - rtol) min`` is then verified (strict feasibility + NumPy check) on **every**
    distinct mode. The (at most three) worst failing modes are bisected below ``tau_c``, the
    smallest result (backed off by ``rtol``) becomes the new candidate, and all modes are
    verified again, until every mode passes. The final ``tau`` is thus
    verified feasible on every distinct mode, which by the decomposition above certifies the
    full 12n x 12n LMI.
    """
    name = check_solver(solver)
    h = float(h)
    if not (0.0 <= h < 1.0):
        raise PlatoonlabInputError(f"stability: delay-rate bound h must be in [0, 1), got {h}")
    Hm = getattr(H, "H", H)
    if eigenvalues is not None:
        lam = np.unique(np.round(np.asarray(eigenvalues, dtype=float), 12))
        symmetric = True
    else:
        Hm = np.asarray(Hm, dtype=float)
        symmetric = bool(np.array_equal(Hm, Hm.T))
        lam = h_eigenvalues(Hm).real if symmetric else np.zeros(0)
    if method == "auto":
        method = "modal" if symmetric else "full"
    if method == "modal" and not symmetric:
        raise PlatoonlabInputError("stability: the modal Theorem 2 needs a symmetric H")
    if method == "full":
        if Hm is None:
            raise PlatoonlabInputError("stability: the full Theorem 2 needs H")
        A0, A1 = platoon_matrices(Hm, kx, kv, ka)
        r: MaxDelayResult = DelaySystem(A0, A1).max_delay("theorem2", h=h, solver=name,
                                                          rtol=rtol, threshold=threshold)
        lf = r.last_feasible
        return Theorem2Result(r.tau, h, r.status, "full", 1, None, 1 if lf else 0,
                              r.n_bisection, lf.margin if lf else math.nan, name, r.tau_upper,
                              r.note)
    if method != "modal":
        raise PlatoonlabInputError(f"stability: unknown Theorem 2 method {method!r}")
    return _modal(lam, kx, kv, ka, h, name, rtol, threshold, n_coarse)


def _modal(lam: FloatArray, kx: float, kv: float, ka: float, h: float, solver: str,
           rtol: float, threshold: float, n_coarse: int) -> Theorem2Result:
    m = lam.size
    stable = _delay_free_stable(lam.astype(complex), kx, kv, ka)
    if not np.all(stable):
        k = int(np.flatnonzero(~stable)[0])
        return Theorem2Result(0.0, h, "infeasible", "modal", m, float(lam[k]), 0, 0, math.nan,
                              solver, 0.0, "unstable without delay")
    prog = theorem2_mode_program(kx, kv, ka)
    n_solves = 0

    def test_mode(lmb: float) -> Callable[[float], LmiResult]:
        def test(tau: float) -> LmiResult:
            nonlocal n_solves
            n_solves += 1
            return lmi_feasibility(prog, _mode_values(lmb, tau, h), solver, tau, h, threshold)
        return test

    def bisect(lmb: float, start: float) -> MaxDelayResult:
        return bisect_max_delay(test_mode(lmb), "theorem2", h, solver, tau_start=start,
                                rtol=rtol)

    idx = np.unique(np.round(np.linspace(0, m - 1, min(m, max(2, n_coarse)))).astype(int))
    start = 0.1
    best_tau, best_lam, tau_upper = math.inf, float(lam[idx[0]]), math.inf
    statuses = []
    for i in idx:
        r = bisect(float(lam[i]), start)
        statuses.append(r.status)
        if r.tau > 0:
            start = r.tau
        if r.tau < best_tau:
            best_tau, best_lam, tau_upper = r.tau, float(lam[i]), r.tau_upper
    if best_tau <= 0.0:
        status = "inconclusive" if "inconclusive" in statuses else "infeasible"
        return Theorem2Result(0.0, h, status, "modal", m, best_lam, 0, n_solves, math.nan, solver,
                              tau_upper, "no feasible delay on the coarse modes")
    # back off by the bisection tolerance: neighbouring modes have nearly the same tau*
    best_tau *= 1.0 - rtol
    for _ in range(20):
        worst = math.inf
        failing: list[tuple[float, int]] = []
        for i in range(m):
            r0 = test_mode(float(lam[i]))(best_tau)
            if r0.feasible:
                worst = min(worst, r0.margin)
            else:
                failing.append((r0.margin if math.isfinite(r0.margin) else -math.inf, i))
        if not failing:
            return Theorem2Result(best_tau, h, "ok", "modal", m, best_lam, m, n_solves, worst,
                                  solver, tau_upper, f"verified on all {m} distinct modes")
        # bisect the (at most three) modes that fail worst, then verify everything again
        for _t, i in sorted(failing)[:3]:
            r = bisect(float(lam[i]), 0.999 * best_tau)
            cand = r.tau * (1.0 - rtol)
            if cand < best_tau:
                best_tau, best_lam, tau_upper = cand, float(lam[i]), min(r.tau_upper, best_tau)
        if best_tau <= 0:
            break
    return Theorem2Result(0.0, h, "inconclusive", "modal", m, best_lam, 0, n_solves, math.nan,
                          solver, tau_upper, "verification did not settle")
