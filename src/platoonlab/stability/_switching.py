"""Certificates for switching topologies: per-mode margins, a common Lyapunov–Krasovskii test,
an average-dwell-time bound, and the worst single-link failures.

A scenario with a topology schedule is the switched delay system

    ε̇(t) = A0_σ(t) ε(t) + A1_σ(t) ε(t − τ(t)),   σ(t) ∈ {1, …, m},

one pair ``(A0_k, A1_k)`` per topology (:func:`platoon_matrices`). Stability of every mode
alone says nothing about the switched system: individually stable modes can be destabilised
by switching (Liberzon, *Switching in Systems and Control*, Birkhäuser 2003, ch. 1–2).
Two sufficient conditions are computed here:

* **common Lyapunov–Krasovskii functional**: one LKF ``V(ε_t)`` (the Jensen / Wirtinger /
  Bessel–Legendre or seed-Theorem-2 functional of :mod:`platoonlab.stability._lmi`) whose
  matrices ``P, Q, S, R`` are shared by all modes. ``V`` does not depend on ``σ``, is
  continuous across switches, and decreases along every mode, so the switched system is
  uniformly asymptotically stable under **arbitrary** switching (no dwell time needed);
* **average dwell time** (Hespanha & Morse, "Stability of switched systems with average
  dwell-time", CDC 1999; Liberzon 2003, ch. 3) for the *delay-free* closed loops
  ``A_k = A0_k + A1_k``: with ``V_k = xᵀP_k x``, ``V̇_k ≤ −λ0 V_k`` and ``V_j ≤ μ V_k``, every
  switching signal with average dwell time ``τ_a > ln μ / λ0`` is exponentially stable. For
  a delay system the functional must be common, or mode-dependent functionals need their own
  dwell-time bound (e.g. Sun, Zhao & Hill, Automatica 42 (2006) 1769–1774); that delay bound
  is not computed here.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla

from platoonlab.errors import PlatoonlabInputError, TopologyError
from platoonlab.stability import _lmi as lmi
from platoonlab.stability._certificate import (
    FULL_LMI_MAX_N,
    PlatoonCertificate,
    certify_platoon,
)
from platoonlab.stability._cvxpy import cvxpy as cp
from platoonlab.stability._margin import factorised_delay_margin
from platoonlab.stability._matrices import platoon_matrices
from platoonlab.stability._modal import modal_max_delay
from platoonlab.stability._scenario_delay import delay_bounds, has_switching, lmi_rate_bound
from platoonlab.stability._system import DelaySystem

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "CAVEAT",
    "CommonCertificate",
    "DwellTimeBound",
    "LinkFailure",
    "SwitchingCertificate",
    "SwitchingMode",
    "certify_switching",
    "common_lyapunov",
    "common_max_delay",
    "dwell_time_bound",
    "single_link_failures",
]

CAVEAT = (
    "Each mode's margin and LMI bound certify that mode alone. Stability of every mode does not "
    "imply stability under switching (Liberzon, Switching in Systems and Control, 2003): "
    "arbitrary switching is covered only by a common Lyapunov-Krasovskii functional (the "
    "'common' test), otherwise only by switching slowly enough on average — average dwell time "
    "τ_a > ln μ / λ0 (Hespanha & Morse, CDC 1999); for delay systems the Krasovskii functional "
    "must be common to all modes, or the average dwell time must exceed a bound derived from "
    "mode-dependent functionals (Sun, Zhao & Hill, Automatica 42, 2006). The dwell-time bound "
    "reported here is for the delay-free closed loops only.")

# Free (slack) matrices of each criterion that are not part of the functional: they may differ
# between modes (the bounding inequality is applied at each instant, in the active mode).
_SLACKS: dict[str, tuple[str, ...]] = {"jensen": ("X",), "wirtinger": ("X",)}


def _f(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return None if math.isnan(x) else x


# --------------------------------------------------------------------------- common LKF


def _systems(systems: Sequence[tuple[npt.ArrayLike, npt.ArrayLike]]
             ) -> list[tuple[FloatArray, FloatArray]]:
    out = []
    for A0, A1 in systems:
        ds = DelaySystem(np.asarray(A0, dtype=float), np.asarray(A1, dtype=float))  # validates
        out.append((ds.A0, ds.A1))
    if not out:
        raise PlatoonlabInputError("stability: the common Lyapunov test needs at least one mode")
    if len({a.shape for a, _ in out}) != 1:
        raise PlatoonlabInputError("stability: all modes must have the same state dimension")
    return out


def common_program(systems: Sequence[tuple[npt.ArrayLike, npt.ArrayLike]], criterion: str,
                   h: float = 0.0, order: int | None = None
                   ) -> tuple[lmi.LmiProgram, Callable[[float], dict[str, float]]]:
    """One LMI program whose functional is shared by every mode.

    The per-mode programs of :func:`platoonlab.stability._lmi.make_program` are reused: their
    builders are evaluated on one set of variables (the functional's matrices, e.g. ``P, Q,
    S, R`` of the Jensen LKF, or ``G, R, E`` of the seed's Theorem 2) and the negative-definite
    blocks of all modes are stacked. Slack matrices that are not part of the functional (the
    reciprocally-convex ``X`` of the time-varying Jensen / Wirtinger criteria) get one copy per
    mode.

    Returns
    -------
    program : lmi.LmiProgram
    values : callable
        ``tau -> parameter values`` (as for :func:`lmi.make_program`).
    """
    mats = _systems(systems)
    progs = [lmi.make_program(A0, A1, criterion, h, order) for A0, A1 in mats]
    first, values = progs[0]
    slacks = _SLACKS.get(criterion, ()) if h > 0.0 else ()
    slacks = tuple(s for s in slacks if s in first.shapes)
    shapes = {k: v for k, v in first.shapes.items() if k not in slacks}
    for k in range(len(progs)):
        for s in slacks:
            shapes[f"{s}__{k}"] = first.shapes[s]
    builders = [p.builder for p, _ in progs]

    def builder(v: dict[str, Any], bmat: Callable[..., Any]) -> tuple[list[Any], list[Any]]:
        negs: list[Any] = []
        poss: list[Any] = []
        seen: set[int] = set()
        for k, b in enumerate(builders):
            vk = dict(v)
            for s in slacks:
                vk[s] = v[f"{s}__{k}"]
            ng, ps = b(vk, bmat)
            negs.extend(ng)
            for M in ps:  # shared variables once, mode-dependent expressions for every mode
                if id(M) not in seen:
                    seen.add(id(M))
                    poss.append(M)
        return negs, poss

    return lmi.LmiProgram(builder, shapes, first.params, first.criterion), values


def common_lyapunov(systems: Sequence[tuple[npt.ArrayLike, npt.ArrayLike]], tau: float,
                    h: float = 0.0, criterion: str = "jensen", order: int | None = None,
                    solver: str = "CLARABEL", threshold: float = lmi.DEFAULT_THRESHOLD) -> lmi.LmiResult:
    """Is there one Lyapunov–Krasovskii functional that certifies every mode at delay ``tau``?

    Parameters
    ----------
    systems : sequence of (A0, A1)
        The modes ``ε̇ = A0_k ε(t) + A1_k ε(t − τ(t))`` (real square matrices, same size, 1/s).
    tau : float
        Delay bound τ (s): constant delay τ if ``h == 0``, else ``0 ≤ τ(t) ≤ τ``.
    h : float
        Bound on the delay derivative, ``0 ≤ h < 1``.
    criterion : {"jensen", "wirtinger", "bessel-legendre", "theorem2"}
        The LKF and bounding inequality (see :meth:`DelaySystem.max_delay`).
    order : int, optional
        Bessel–Legendre order.
    solver : str
    threshold : float
        Strict-feasibility threshold (see :mod:`platoonlab.stability._lmi`).

    Returns
    -------
    lmi.LmiResult
        ``feasible``: a common functional exists, so the switched system is uniformly
        asymptotically stable under arbitrary switching among the modes. ``infeasible`` /
        ``inconclusive``: no conclusion about switching (the criterion is only sufficient).

    Notes
    -----
    For ``A1 = 0`` (delay-free modes) the Jensen test reduces to a common quadratic Lyapunov
    function: evaluating its LMI at ``ξ = [x; x]`` gives ``A_kᵀP + P A_k < 0``.
    """
    prog, values = common_program(systems, criterion, h, order)
    return lmi.delay_test(prog, values, lmi.check_solver(solver), h, threshold)(tau)


def common_max_delay(systems: Sequence[tuple[npt.ArrayLike, npt.ArrayLike]], h: float = 0.0,
                     criterion: str = "jensen", order: int | None = None,
                     solver: str = "CLARABEL", rtol: float = 1e-3, tau_start: float | None = None,
                     threshold: float = lmi.DEFAULT_THRESHOLD) -> lmi.MaxDelayResult:
    """Largest delay (s) for which :func:`common_lyapunov` finds a common functional.

    Bracketing and bisection as in :meth:`DelaySystem.max_delay` (inconclusive points count
    as not feasible). ``tau_start`` defaults to ``0.5 / max_k(‖A0_k‖ + ‖A1_k‖)``.
    """
    name = lmi.check_solver(solver)
    mats = _systems(systems)
    if not all(DelaySystem(A0, A1).delay_free_stable for A0, A1 in mats):
        return lmi.not_hurwitz(criterion, h, name, order, "a mode is not Hurwitz without delay")
    prog, values = common_program(mats, criterion, h, order)
    start = lmi.start_delay(mats) if tau_start is None else float(tau_start)
    return lmi.bisect_max_delay(lmi.delay_test(prog, values, name, h, threshold), criterion, float(h),
                            name, tau_start=start, rtol=rtol, order=order)


# --------------------------------------------------------------------------- dwell time


@dataclass(frozen=True)
class DwellTimeBound:
    """Average-dwell-time bound of Hespanha & Morse for delay-free switched linear systems.

    Every switching signal among the modes ``ẋ = A_k x`` whose average dwell time exceeds
    ``tau_d`` (i.e. ``N_σ(t, s) ≤ N0 + (t − s)/τ_a`` with ``τ_a > tau_d``) is globally
    exponentially stable.

    Attributes
    ----------
    tau_d : float
        ``ln μ / λ0`` (s); 0.0 if the Lyapunov matrices found are (numerically) common,
        ``inf`` if a mode is not Hurwitz.
    mu : float
        ``max_{j,k} λ_max(P_k⁻¹ P_j)``: ``V_j(x) ≤ μ V_k(x)`` for all x and modes (≥ 1).
    lambda0 : float
        Common decay rate (1/s): ``V̇_k ≤ −λ0 V_k`` in mode k.
    method : str
        How the ``P_k`` that give the best bound were chosen: ``"common-P"`` (one quadratic
        Lyapunov function for all modes, so ``tau_d ≈ 0``), ``"sdp"`` (condition number
        minimised on a decay-rate grid), ``"gevp"`` (generalised-eigenvalue refinement) or
        ``"lyapunov"`` (``A_kᵀP_k + P_k A_k = −I``).
    covers : str
        What the bound covers.
    """

    tau_d: float
    mu: float
    lambda0: float
    method: str
    covers: str = ("delay-free closed loops A0_k + A1_k only (τ = 0); sufficient; "
                   "does not cover the communication delay")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        return {"tau_d": _f(self.tau_d), "mu": _f(self.mu), "lambda0": _f(self.lambda0),
                "method": self.method, "covers": self.covers}


def _bound_from(As: Sequence[FloatArray], Ps: Sequence[FloatArray]) -> tuple[float, float, float]:
    """(tau_d, mu, lambda0) recomputed exactly (in NumPy) from candidate Lyapunov matrices."""
    lam0 = math.inf
    for A, P in zip(As, Ps, strict=True):
        P = (P + P.T) / 2
        w, U = np.linalg.eigh(P)
        if w.min() <= 0:
            return math.inf, math.inf, 0.0
        Pih = U @ np.diag(w ** -0.5) @ U.T
        M = -(Pih @ (A.T @ P + P @ A) @ Pih)
        lam0 = min(lam0, float(np.linalg.eigvalsh((M + M.T) / 2).min()))
    if lam0 <= 0:
        return math.inf, math.inf, lam0
    mu = 1.0
    for k, Pk in enumerate(Ps):
        for j, Pj in enumerate(Ps):
            if j != k:
                mu = max(mu, float(sla.eigh((Pj + Pj.T) / 2, (Pk + Pk.T) / 2,
                                             eigvals_only=True).max()))
    return max(0.0, math.log(mu)) / lam0, mu, lam0


def _solve_for(prob: cp.Problem, Ps: Sequence[cp.Variable], solver: str
               ) -> list[FloatArray] | None:
    """Solve; the matrices ``Ps`` if the solver found a point, else ``None``."""
    try:
        prob.solve(solver=solver)
    except Exception:  # a failed solve just leaves this point out
        return None
    if prob.status not in ("optimal", "optimal_inaccurate") or any(P.value is None for P in Ps):
        return None
    return [np.asarray(P.value, dtype=float) for P in Ps]


def dwell_time_bound(matrices: Sequence[npt.ArrayLike], solver: str = "CLARABEL",
                     n_grid: int = 10) -> DwellTimeBound:
    """Average dwell time that guarantees stability of ``ẋ = A_σ(t) x`` (no delay).

    Parameters
    ----------
    matrices : sequence of array_like (n, n)
        The modes ``A_k`` (1/s), e.g. ``A0_k + A1_k`` of each topology.
    solver : str
        SDP solver for the ``"sdp"`` choice of Lyapunov matrices.
    n_grid : int
        Number of decay rates tried.

    Returns
    -------
    DwellTimeBound

    Notes
    -----
    Hespanha & Morse (CDC 1999); Liberzon (2003), ch. 3: if
    ``V_k = xᵀP_k x`` satisfy ``V̇_k ≤ −λ0 V_k`` along mode k and ``V_j ≤ μ V_k`` for all j, k,
    then ``V_σ(t)(x(t)) ≤ μ^{N0} e^{−(λ0 − ln μ / τ_a)(t − s)} V_σ(s)(x(s))``: exponential
    decay for ``τ_a > ln μ / λ0``. Candidates: ``A_kᵀP_k + P_k A_k = −I``; for decay rates
    ``λ`` on a grid in ``(0, 2 min_k α_k)`` (``α_k`` the stability degree of ``A_k``), the
    SDP ``min μ`` s.t. ``A_kᵀP_k + P_k A_k + λP_k ⪯ 0``, ``I ⪯ P_k ⪯ μI``; and, at the three
    best grid rates, the generalised-eigenvalue problem ``min μ`` s.t. the same and
    ``P_j ⪯ μ P_k`` (bisection on μ). A common ``P`` (μ = 1, at λ = 0.1 min α_k) is tried
    first: if it exists, no dwell time is needed. Whatever the
    solver returns, ``λ0`` and ``μ`` are recomputed exactly from the ``P_k`` (λ0 as the
    smallest eigenvalue of ``−P_k^{−1/2}(A_kᵀP_k + P_k A_k)P_k^{−1/2}``, μ by generalised
    eigenvalues), so the bound is valid for the matrices actually used.
    """
    As = [np.asarray(A, dtype=float) for A in matrices]
    if not As:
        raise PlatoonlabInputError("stability: dwell_time_bound needs at least one mode")
    alpha = min(-float(np.max(np.linalg.eigvals(A).real)) for A in As)
    if alpha <= 0:
        return DwellTimeBound(math.inf, math.inf, 0.0, "none",
                              "a mode is not Hurwitz: no dwell time makes every signal stable")
    n = As[0].shape[0]
    best = _bound_from(As, [sla.solve_continuous_lyapunov(A.T, -np.eye(n)) for A in As])
    method = "lyapunov"
    name = lmi.check_solver(solver)
    lam = cp.Parameter(nonneg=True)
    Ps = [cp.Variable((n, n), symmetric=True) for _ in As]
    mu = cp.Variable()
    cons = []
    for A, P in zip(As, Ps, strict=True):
        cons += [A.T @ P + P @ A + lam * P << 0, P >> np.eye(n), P << mu * np.eye(n)]
    prob = cp.Problem(cp.Minimize(mu), cons)
    # first a common P (μ = 1, no dwell time needed) at a small decay rate
    Pc = cp.Variable((n, n), symmetric=True)
    lam.value = 0.1 * alpha
    ccons = [Pc >> np.eye(n)] + [A.T @ Pc + Pc @ A + lam * Pc << 0 for A in As]
    Pv = _solve_for(cp.Problem(cp.Minimize(0), ccons), [Pc], name)
    if Pv is not None:
        cand = _bound_from(As, [Pv[0]] * len(As))
        if cand[0] < best[0]:
            best, method = cand, "common-P"
        if best[0] <= 1e-9:
            return DwellTimeBound(best[0], best[1], best[2], method)
    grid: list[tuple[float, float, float]] = []  # (tau_d, lambda, mu) per grid point
    for frac in np.linspace(0.05, 0.95, max(1, int(n_grid))):
        lam.value = float(frac * 2.0 * alpha)
        Pv = _solve_for(prob, Ps, name)
        if Pv is None:
            continue
        cand = _bound_from(As, Pv)
        grid.append((cand[0], float(lam.value), cand[1]))
        if cand[0] < best[0]:
            best, method = cand, "sdp"
    # refine the best decay rates: min μ s.t. P_j ⪯ μ P_k (a generalised-eigenvalue problem,
    # quasi-convex: bisection on μ with one LMI feasibility test per step)
    mu_p = cp.Parameter(nonneg=True)
    gcons = []
    for k, (A, P) in enumerate(zip(As, Ps, strict=True)):
        gcons += [A.T @ P + P @ A + lam * P << 0, P >> np.eye(n)]
        gcons += [Pj << mu_p * P for j, Pj in enumerate(Ps) if j != k]
    gevp = cp.Problem(cp.Minimize(0), gcons)
    for _td, lam_v, mu_hi in sorted(grid)[:3]:
        lam.value = lam_v
        lo, hi = 0.0, math.log(max(mu_hi, 1.0 + 1e-9)) + 0.05  # margin for solver tolerance
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            mu_p.value = math.exp(mid)
            Pv = _solve_for(gevp, Ps, name)
            if Pv is not None:
                cand = _bound_from(As, Pv)
                if cand[0] < best[0]:
                    best, method = cand, "gevp"
                hi = mid
            else:
                lo = mid
    return DwellTimeBound(best[0], best[1], best[2], method)


# --------------------------------------------------------------------------- link failures


@dataclass(frozen=True, eq=False)
class LinkFailure:
    """One directed link removed from a topology.

    Attributes
    ----------
    receiver : int
        Follower (1-based) that stops hearing ``sender``.
    sender : int
        Vehicle it no longer hears (0 = the leader, i.e. a pinning link).
    topology : Topology
        The topology without the link.
    exact_margin : float
        Exact constant-delay margin (s) of the topology without the link.
    """

    receiver: int
    sender: int
    topology: Any
    exact_margin: float

    @property
    def label(self) -> str:
        """E.g. ``"follower 2 loses vehicle 1"`` (vehicle 0 is the leader)."""
        who = "the leader" if self.sender == 0 else f"follower {self.sender}"
        return f"follower {self.receiver} loses {who}"


def _exact_margin(topology: Any, kx: float, kv: float, ka: float, states: str) -> float:
    """The margin exactly as :func:`certify_platoon` computes it."""
    if states == "all":
        return float(factorised_delay_margin(topology.H, kx, kv, ka).tau)
    A0, A1 = platoon_matrices(topology.H, kx, kv, ka, states="received")
    return float(DelaySystem(A0, A1).exact_margin(verify=False).tau)


def single_link_failures(topology: Any, kx: float = 1.0, kv: float = 1.0, ka: float = 1.5,
                         states: str = "all") -> tuple[tuple[LinkFailure, ...], int]:
    """Every single directed-link failure that leaves each follower reachable from the leader.

    Parameters
    ----------
    topology : Topology
    kx, kv, ka : float
        Gains.
    states : {"all", "received"}

    Returns
    -------
    failures : tuple of LinkFailure
        Sorted by exact margin, smallest (worst) first.
    n_disconnecting : int
        Number of links whose loss leaves some follower unreachable (not certifiable: that
        follower no longer tracks the leader).
    """
    from platoonlab.topology import Topology

    W = topology.full_weights()
    out: list[LinkFailure] = []
    n_bad = 0
    for i, j in zip(*np.nonzero(W), strict=True):
        W2 = W.copy()
        W2[i, j] = 0.0
        try:
            top = Topology(W2[:, 1:], W2[:, 0], kind=f"{topology.kind} without link {i + 1}<-{j}")
        except TopologyError:
            n_bad += 1
            continue
        out.append(LinkFailure(int(i) + 1, int(j), top, _exact_margin(top, kx, kv, ka, states)))
    out.sort(key=lambda f: (round(f.exact_margin, 10), f.receiver, f.sender))
    return tuple(out), n_bad


# --------------------------------------------------------------------------- scenario level


@dataclass(frozen=True, eq=False)
class SwitchingMode:
    """One topology a switching scenario can be in, certified alone.

    Attributes
    ----------
    index : int
    start : float
        Time (s) the mode starts (for a link-failure mode: the start of the scheduled mode it
        degrades; it may occur at any time while that mode is active).
    kind : str
        Topology kind.
    source : str
        ``"schedule"``, ``"base"`` (the fixed topology of a scenario with link failures) or
        ``"link failure: follower i loses ..."``.
    removed_link : tuple of int or None
        ``(receiver, sender)`` of a link-failure mode (sender 0 = leader).
    delay_free_stable : bool
    exact_margin : float
        Exact constant-delay margin of this topology (s), as :func:`certify_platoon`.
    critical_frequency : float
        rad/s.
    theorem2_tau : float or None
        Seed Theorem 2 bound (s) where it applies (all states delayed), else ``None``.
    theorem2_status : str or None
    lmi_criterion : str
        Criterion of the common test, also checked on this mode alone.
    lmi_feasible : bool or None
        Whether that criterion certifies this mode alone at the scenario's τ_max (``None``:
        not computed).
    lmi_tau : float or None
        Largest delay (s) the criterion certifies for this mode alone (only if requested).
    tau_below_exact_margin : bool
        ``τ_max < exact_margin`` (a certificate only for a constant delay).
    tau_below_theorem2 : bool or None
        ``τ_max ≤ theorem2_tau``.
    certificate : PlatoonCertificate
        The full single-topology certificate.
    """

    index: int
    start: float
    kind: str
    source: str
    removed_link: tuple[int, int] | None
    delay_free_stable: bool
    exact_margin: float
    critical_frequency: float
    theorem2_tau: float | None
    theorem2_status: str | None
    lmi_criterion: str
    lmi_feasible: bool | None
    lmi_tau: float | None
    tau_below_exact_margin: bool
    tau_below_theorem2: bool | None
    certificate: PlatoonCertificate = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        return {
            "index": self.index, "start": float(self.start), "kind": self.kind,
            "source": self.source,
            "removed_link": list(self.removed_link) if self.removed_link else None,
            "delay_free_stable": bool(self.delay_free_stable),
            "exact_margin": _f(self.exact_margin),
            "critical_frequency": _f(self.critical_frequency),
            "theorem2_tau": _f(self.theorem2_tau), "theorem2_status": self.theorem2_status,
            "lmi_criterion": self.lmi_criterion, "lmi_feasible": self.lmi_feasible,
            "lmi_tau": _f(self.lmi_tau),
            "tau_below_exact_margin": bool(self.tau_below_exact_margin),
            "tau_below_theorem2": self.tau_below_theorem2,
            "covered": self.certificate.covered.to_dict(),
        }


@dataclass(frozen=True, eq=False)
class CommonCertificate:
    """The common Lyapunov–Krasovskii test over a set of modes.

    Attributes
    ----------
    criterion : str
    tau : float
        Delay tested (s): the scenario's τ_max.
    h : float
        Rate bound used (0 for a constant delay).
    status : str
        ``"feasible"``, ``"infeasible"``, ``"inconclusive"`` or ``"skipped"``.
    modes : tuple of int
        Indices of the modes in the test.
    margin : float
        LMI margin t (nan if none).
    max_delay : float or None
        Largest delay (s) with a common functional (only if requested).
    max_delay_status : str or None
    result : lmi.LmiResult or None
    note : str
    """

    criterion: str
    tau: float
    h: float
    status: str
    modes: tuple[int, ...]
    margin: float = math.nan
    max_delay: float | None = None
    max_delay_status: str | None = None
    result: lmi.LmiResult | None = field(default=None, repr=False)
    note: str = ""

    @property
    def exists(self) -> bool | None:
        """True: found; False: certified infeasible; None: inconclusive or not run."""
        if self.status == "feasible":
            return True
        return False if self.status == "infeasible" else None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        return {"criterion": self.criterion, "tau": float(self.tau), "h": float(self.h),
                "status": self.status, "exists": self.exists, "modes": list(self.modes),
                "margin": _f(self.margin), "max_delay": _f(self.max_delay),
                "max_delay_status": self.max_delay_status, "note": self.note}


@dataclass(frozen=True, eq=False)
class SwitchingCertificate:
    """Certificates of a scenario whose topology switches (schedule and/or link failures).

    Attributes
    ----------
    kind : str
        ``"schedule"``, ``"link-failures"`` or ``"schedule+link-failures"``.
    tau, h : float
        The scenario's τ_max (s) and rate bound used in the LMIs.
    constant : bool
    states : str
    modes : tuple of SwitchingMode
        Scheduled modes first (in time order), then the worst single-link failures.
    common : CommonCertificate
    dwell_time : DwellTimeBound or None
        Delay-free average-dwell-time bound over the same modes.
    guarantee : str
        ``"arbitrary-switching"`` (common functional found), ``"final-mode"`` (a finite
        schedule whose last mode is certified: asymptotic stability of this run, nothing for
        other switching sequences), ``"per-mode"`` (each mode certified alone, no switching
        guarantee) or ``"none"``.
    all_modes_below_exact_margin : bool
    failure_scan : dict or None
        Single-link failure scan: links, how many disconnect a follower, smallest margin.
    caveat : str
    notes : tuple of str
    """

    kind: str
    tau: float
    h: float
    constant: bool
    states: str
    modes: tuple[SwitchingMode, ...]
    common: CommonCertificate
    dwell_time: DwellTimeBound | None
    guarantee: str
    all_modes_below_exact_margin: bool
    failure_scan: dict[str, Any] | None = None
    caveat: str = CAVEAT
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (``nan`` becomes ``None``)."""
        return {
            "kind": self.kind, "tau": float(self.tau), "h": float(self.h),
            "constant": bool(self.constant), "states": self.states,
            "n_modes": len(self.modes), "modes": [m.to_dict() for m in self.modes],
            "all_modes_below_exact_margin": bool(self.all_modes_below_exact_margin),
            "common": self.common.to_dict(),
            "dwell_time": self.dwell_time.to_dict() if self.dwell_time else None,
            "guarantee": self.guarantee, "failure_scan": self.failure_scan,
            "caveat": self.caveat, "notes": list(self.notes),
        }

    def summary_lines(self) -> list[str]:
        """Human-readable lines for the CLI."""

        def s(x: float | None) -> str:
            return "n/a" if x is None else f"{x:.6g} s"

        lines = [f"switching ({self.kind}), {len(self.modes)} modes:"]
        for m in self.modes:
            when = (f"t >= {m.start:g} s" if m.removed_link is None else
                    f"while the mode of t = {m.start:g} s is active")
            lines.append(
                f"  [{m.index}] {when}: {m.kind} ({m.source}): exact margin "
                f"{s(m.exact_margin)}, Theorem 2 {s(m.theorem2_tau)}, {m.lmi_criterion} at "
                f"τ_max: {'n/a' if m.lmi_feasible is None else ('yes' if m.lmi_feasible else 'no')}")
        c = self.common
        lines.append(f"  common {c.criterion} functional at τ_max = {c.tau:g} s: {c.status}"
                     + (f" (largest common delay {s(c.max_delay)})" if c.max_delay else ""))
        if self.dwell_time is not None:
            td = self.dwell_time.tau_d
            lines.append("  delay-free closed loops: " + (
                "one quadratic Lyapunov function, any switching" if td <= 1e-9 else
                f"stable for average dwell time > {td:.4g} s"))
        lines.append(f"  guarantee: {self.guarantee}")
        lines += [f"  note: {n}" for n in self.notes]
        return lines


def certify_switching(scenario: Any, solver: str = "CLARABEL", criterion: str = "jensen",
                      *, failure_modes: int = 2, mode_bounds: bool = False,
                      max_delay: bool = False, dwell_time: bool = True, r: float = 2.0,
                      base: PlatoonCertificate | None = None,
                      progress: Callable[[str], None] | None = None) -> SwitchingCertificate:
    """Certify every topology a scenario switches among, and test for a common functional.

    Parameters
    ----------
    scenario : Scenario
        With ``topology.schedule`` and/or ``topology.failures`` (a fixed topology gives one
        mode).
    solver : str
        SDP solver.
    criterion : {"jensen", "wirtinger", "bessel-legendre", "theorem2"}
        LMI of the common test (and of the per-mode check at τ_max). ``"jensen"``: the
        Jensen-based LKF of Seuret & Gouaisbaut (constant delay) or with the reciprocally
        convex combination (time-varying delay, rate bound h).
    failure_modes : int
        For random link failures: how many of the worst single-link failures (smallest exact
        margin, every follower still reachable) are certified as modes; one link per distinct
        margin (ties, such as the four pins of a complete graph, are symmetric copies).
    mode_bounds : bool
        Also bisect the largest delay of ``criterion`` for each mode alone (slower).
    max_delay : bool
        Also bisect the largest delay with a common functional (slower: one multi-mode SDP
        per step).
    dwell_time : bool
        Compute the delay-free average-dwell-time bound.
    r : float
        Razumikhin factor of Theorem 1 (per-mode certificates).
    base : PlatoonCertificate, optional
        Certificate already computed for the topology at t = 0 (reused, not recomputed).
    progress : callable, optional
        Called with the name of each stage as it starts (``certify`` logs them).

    Returns
    -------
    SwitchingCertificate

    Notes
    -----
    Full (non-modal) LMIs are used for the common test and the dwell-time SDPs, so they are run
    only for ``n ≤ 8`` followers (as the full Theorem 2 LMI); above that they are skipped.
    """
    stage = progress or (lambda _stage: None)
    tau, h_raw, constant, delay_note = delay_bounds(scenario)
    h = lmi_rate_bound(h_raw, constant)
    c = scenario.consensus_controller
    kx, kv, ka = c.gains.as_tuple()
    states = scenario.delay.states
    n = scenario.n_followers
    sched, fail = has_switching(scenario)
    kind = "+".join(k for k, on in (("schedule", sched), ("link-failures", fail)) if on) or "fixed"
    notes: list[str] = []
    if delay_note:
        notes.append(delay_note + "; the LMIs (per mode and common) do not cover it either")

    timeline = sorted(scenario.topology.timeline(n), key=lambda e: e[0])
    entries: list[tuple[float, Any, str, tuple[int, int] | None]] = [
        (float(t), top, "schedule" if sched else "base", None) for t, top in timeline]
    failure_scan: dict[str, Any] | None = None
    if fail:
        worst: list[tuple[float, LinkFailure]] = []
        scan = []
        for t0, top in timeline:
            fails, n_bad = single_link_failures(top, kx, kv, ka, states)
            scan.append({"start": float(t0), "kind": top.kind,
                         "n_links": len(fails) + n_bad, "n_disconnecting": n_bad,
                         "min_exact_margin": _f(fails[0].exact_margin) if fails else None,
                         "tau_below_all": bool(all(tau < f.exact_margin for f in fails))})
            worst += [(float(t0), f) for f in fails]
        worst.sort(key=lambda p: round(p[1].exact_margin, 10))
        # one link per distinct margin: ties are mostly symmetric copies (e.g. any pin of a
        # complete graph), which would add no new information per mode
        picked: list[tuple[float, LinkFailure]] = []
        for t0, f in worst:
            if len(picked) >= max(0, int(failure_modes)):
                break
            if all(abs(f.exact_margin - g.exact_margin) > 1e-9 * max(1.0, g.exact_margin)
                   for _t, g in picked):
                picked.append((t0, f))
        for t0, f in picked:
            entries.append((t0, f.topology, f"link failure: {f.label}", (f.receiver, f.sender)))
        failure_scan = {"modes": scan, "certified": len(picked)}
        notes.append("random link failures: only single-link failures are scanned and only the "
                     "worst are certified; the guarantee is per mode (multiple simultaneous "
                     "failures and a follower cut off from the leader are not covered)")

    name = lmi.check_solver(solver)
    cache: dict[bytes, PlatoonCertificate] = {}
    if base is not None:
        cache[np.ascontiguousarray(timeline[0][1].H).tobytes()] = base
    lmi_cache: dict[bytes, tuple[bool | None, float | None]] = {}
    modes: list[SwitchingMode] = []
    systems: dict[bytes, tuple[FloatArray, FloatArray]] = {}
    for idx, (t0, top, source, link) in enumerate(entries):
        key = np.ascontiguousarray(top.H).tobytes()
        cert = cache.get(key)
        if cert is None:
            stage(f"mode {idx + 1} of {len(entries)} ({source}, {top.kind})")
            # the modes' LMI test is the one at τ_max below (_mode_lmi); bisecting every
            # criterion for every mode as well would multiply the time (full LMIs)
            cert = certify_platoon(top, kx=kx, kv=kv, ka=ka, tau=tau, h=h, constant=constant,
                                   states=states, r=r, solver=name, criteria=())
            if delay_note:  # as certify_scenario does for the topology at t = 0
                cert = replace(cert, covered=cert.covered.refuse_lmis(),
                               notes=(*cert.notes, delay_note))
            cache[key] = cert
        A0, A1 = platoon_matrices(top.H, kx, kv, ka, states=states)  # type: ignore[arg-type]
        systems.setdefault(key, (A0, A1))
        if key not in lmi_cache:
            stage(f"mode {idx + 1} of {len(entries)}: {criterion} LMI at τ_max")
            lmi_cache[key] = _mode_lmi(top, A0, A1, kx, kv, ka, states, criterion, tau, h, name,
                                       mode_bounds)
        feas, ltau = lmi_cache[key]
        t2 = cert.theorem2_tau
        modes.append(SwitchingMode(
            index=idx, start=t0, kind=top.kind, source=source, removed_link=link,
            delay_free_stable=cert.delay_free_stable, exact_margin=cert.exact_margin,
            critical_frequency=cert.critical_frequency, theorem2_tau=t2,
            theorem2_status=cert.theorem2_status, lmi_criterion=criterion, lmi_feasible=feas,
            lmi_tau=ltau, tau_below_exact_margin=bool(tau < cert.exact_margin),
            tau_below_theorem2=None if t2 is None else bool(t2 > 0 and tau <= t2),
            certificate=cert))

    mode_ids = tuple(m.index for m in modes)
    mats = list(systems.values())
    if n > FULL_LMI_MAX_N:
        common = CommonCertificate(criterion, tau, h, "skipped", mode_ids,
                                   note=f"full LMIs only for n <= {FULL_LMI_MAX_N} followers")
    elif not all(m.delay_free_stable for m in modes):
        common = CommonCertificate(criterion, tau, h, "infeasible", mode_ids,
                                   note="a mode is unstable without delay")
    else:
        stage(f"common Lyapunov–Krasovskii test over {len(mats)} closed loops")
        res = common_lyapunov(mats, tau, h=h, criterion=criterion, solver=name)
        md: lmi.MaxDelayResult | None = None
        if max_delay:
            md = common_max_delay(mats, h=h, criterion=criterion, solver=name,
                                  tau_start=tau if tau > 0 else None)
        common = CommonCertificate(
            criterion, tau, h, res.status, mode_ids, res.margin,
            md.tau if md else None, md.status if md else None, res,
            f"{len(mats)} distinct closed loops, one functional; {res.message}")
    dwell = None
    if dwell_time and len(mats) > 1:
        if n <= FULL_LMI_MAX_N:
            stage("dwell-time bound")
            dwell = dwell_time_bound([A0 + A1 for A0, A1 in mats], solver=name)
        else:
            notes.append(f"dwell-time bound skipped for n > {FULL_LMI_MAX_N} followers")

    # what the certificates guarantee for the switched system
    last = modes[len(timeline) - 1]
    if delay_note:
        final_ok: bool | None = None
    elif constant:
        final_ok = last.tau_below_exact_margin
    else:
        final_ok = bool(last.lmi_feasible or last.tau_below_theorem2)
    if common.exists and not delay_note:
        guarantee = "arbitrary-switching"
    elif not fail and final_ok and len(timeline) > 1:
        guarantee = "final-mode"
        notes.append("finitely many scheduled switches: this run is asymptotically stable "
                     "because its last mode is certified; that bounds neither the transient "
                     "nor any other switching sequence")
    elif all(_mode_ok(m, constant) for m in modes) and not delay_note:
        guarantee = "per-mode"
    else:
        guarantee = "none"
    if fail and guarantee == "arbitrary-switching":
        guarantee = "per-mode"
        notes.append("the common functional covers arbitrary switching among the listed modes "
                     "only, not every combination of failed links")
    return SwitchingCertificate(
        kind=kind, tau=float(tau), h=float(h), constant=bool(constant), states=states,
        modes=tuple(modes), common=common, dwell_time=dwell, guarantee=guarantee,
        all_modes_below_exact_margin=all(m.tau_below_exact_margin for m in modes),
        failure_scan=failure_scan, notes=tuple(notes))


def _mode_ok(m: SwitchingMode, constant: bool) -> bool:
    if constant:
        return m.tau_below_exact_margin
    return bool(m.lmi_feasible or m.tau_below_theorem2)


def _mode_lmi(top: Any, A0: FloatArray, A1: FloatArray, kx: float, kv: float, ka: float,
              states: str, criterion: str, tau: float, h: float, solver: str,
              bounds: bool) -> tuple[bool | None, float | None]:
    """(criterion feasible at tau for this mode alone, largest delay if ``bounds``)."""
    n = top.n_followers
    symmetric = bool(np.array_equal(top.H, top.H.T))
    feas: bool | None = None
    ltau: float | None = None
    if n <= FULL_LMI_MAX_N:
        feas = DelaySystem(A0, A1).lmi(criterion, tau, h=h, solver=solver).feasible
    if bounds:
        if states == "all" and symmetric:
            ltau = modal_max_delay(top.H, kx, kv, ka, criterion, h=h, solver=solver)
        elif n <= FULL_LMI_MAX_N:
            ltau = DelaySystem(A0, A1).max_delay(criterion, h=h, solver=solver).tau
        if feas is None and ltau is not None:
            feas = bool(tau <= ltau)
    return feas, ltau
