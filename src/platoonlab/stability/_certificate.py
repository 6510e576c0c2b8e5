"""One-call stability certificate for a platoon scenario."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab._args import require_real
from platoonlab.errors import ArgumentError
from platoonlab.stability._checks import delay, gains, real_matrix
from platoonlab.stability._graph import from_topology
from platoonlab.stability._margin import DelayMargin, factorised_delay_margin, mode_delay_margins
from platoonlab.stability._matrices import platoon_matrices
from platoonlab.stability._modal import modes_max_delay
from platoonlab.stability._progress import Budget
from platoonlab.stability._string import (
    STABLE_BUT_STRING_UNSTABLE,
    StringInstabilityWarning,
    string_stability,
    where_stable,
)
from platoonlab.stability._system import DelaySystem
from platoonlab.stability._theorem1 import theorem1_bound
from platoonlab.stability._theorem2 import theorem2_platoon

__all__ = ["STAGES", "TIME_VARYING_CRITERIA", "Coverage", "CriterionBound", "PlatoonCertificate",
           "certify_platoon", "criterion_bound", "margin_text", "platoon_margin"]

FloatArray = npt.NDArray[np.float64]

FULL_LMI_MAX_N = 8
THEOREM1_MAX_N = 40
MODAL_MAX_MODES = 1000
"""Distinct modes of a symmetric H beyond which the modal LMIs (Theorem 2, the criteria) are
not run (each mode is an SDP bisection)."""
RECEIVED_MAX_N = 400
"""Largest platoon whose received-state margin (a dense delay system) is computed."""


@dataclass(frozen=True)
class Coverage:
    """Whether the scenario's own delay is covered by each certificate.

    ``None`` means the certificate does not apply (e.g. a time-varying delay for the
    constant-delay margins, or a certificate that was not computed). ``criteria`` holds
    ``(name, covered)`` of the further LMI criteria that were run (``"jensen"``,
    ``"wirtinger"``, ...; see :class:`CriterionBound`); :meth:`to_dict` adds them as keys.
    """

    exact_margin: bool | None
    theorem1: bool | None
    theorem2: bool | None
    criteria: tuple[tuple[str, bool | None], ...] = ()

    def to_dict(self) -> dict[str, bool | None]:
        """Plain mapping: the three certificates, then one key per further criterion."""
        return {"exact_margin": self.exact_margin, "theorem1": self.theorem1,
                "theorem2": self.theorem2, **dict(self.criteria)}

    def void(self) -> Coverage:
        """The same keys, every one ``None`` (the certificates do not apply)."""
        return Coverage(None, None, None, tuple((k, None) for k, _v in self.criteria))

    def refuse_lmis(self) -> Coverage:
        """Theorem 2 and every LMI criterion ``False`` (computed, but the delay is outside
        what they assume, e.g. a delay that jumps)."""
        return Coverage(self.exact_margin, self.theorem1, False,
                        tuple((k, False if v is not None else None) for k, v in self.criteria))


TIME_VARYING_CRITERIA = ("jensen", "wirtinger")
"""The LMI criteria ``certify`` runs by default for a time-varying delay."""


@dataclass(frozen=True)
class CriterionBound:
    """Largest delay (s) one LMI criterion certifies at the scenario's delay-rate bound.

    Attributes
    ----------
    criterion : str
        ``"jensen"``, ``"wirtinger"`` or ``"bessel-legendre"`` (see
        :meth:`DelaySystem.max_delay`).
    tau : float or None
        The bound, s: the largest verified-feasible delay (``None`` if not computed; ``inf``,
        JSON ``null`` with status ``"unbounded"``, when no delay closes a loop).
    h : float
        Delay-rate bound it holds for (0: constant delay).
    status : str
        ``"ok"``, ``"infeasible"``, ``"inconclusive"``, ``"unbounded"``, or ``"skipped"``
        (not computed, ``note`` says why).
    method : str
        ``"modal"`` (per eigenvalue of a symmetric H) or ``"full"``.
    note : str
    """

    criterion: str
    tau: float | None
    h: float
    status: str
    method: str = "full"
    note: str = ""

    def covers(self, tau: float) -> bool | None:
        """Whether delays up to ``tau`` (s) are certified (``None`` if not computed)."""
        if self.tau is None or self.status == "skipped":
            return None
        return bool(self.tau > 0 and tau <= self.tau)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        tau = _f(self.tau)
        return {"criterion": self.criterion,
                "tau": None if tau is None or math.isinf(tau) else tau, "h": float(self.h),
                "status": self.status, "method": self.method, "note": self.note}


def _f(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return None if math.isnan(x) else x


@dataclass(frozen=True)
class PlatoonCertificate:
    """Delay-stability certificate of a platoon (all delays in s, frequencies in rad/s).

    Attributes
    ----------
    delay_free_stable : bool
    exact_margin : float
        Exact constant-delay margin (s), ``inf`` if none.
    critical_frequency : float
    critical_mode : int or None
    theorem1_tau, theorem2_tau : float or None
        Seed Theorem 1 (constant delay) and Theorem 2 (rate bound ``h``) bounds.
    theorem2_status : str or None
    string_stable : bool or None
    string_peak_gain : float or None
    solver : str
    tau, h : float
        The scenario's delay (s; its maximum for a time-varying delay) and rate bound.
    constant : bool
    states : str
    covered : Coverage
    notes : tuple of str
    criteria : tuple of CriterionBound
        Further LMI criteria run (time-varying Jensen and Wirtinger for a time-varying delay,
        or those asked for); ``to_dict`` adds the key ``"criteria"`` when there are any.
    """

    delay_free_stable: bool
    exact_margin: float
    critical_frequency: float
    critical_mode: int | None
    theorem1_tau: float | None
    theorem2_tau: float | None
    theorem2_status: str | None
    string_stable: bool | None
    string_peak_gain: float | None
    solver: str
    tau: float
    h: float
    constant: bool
    states: str
    covered: Coverage
    notes: tuple[str, ...] = ()
    criteria: tuple[CriterionBound, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (``inf`` stays a float; ``nan`` becomes ``None``)."""
        out = self._base_dict()
        if self.criteria:
            out["criteria"] = [c.to_dict() for c in self.criteria]
        return out

    def _base_dict(self) -> dict[str, Any]:
        return {
            "delay_free_stable": bool(self.delay_free_stable),
            "exact_margin": _f(self.exact_margin),
            "critical_frequency": _f(self.critical_frequency),
            "critical_mode": self.critical_mode,
            "theorem1_tau": _f(self.theorem1_tau),
            "theorem2_tau": _f(self.theorem2_tau),
            "theorem2_status": self.theorem2_status,
            "string_stable": self.string_stable,
            "string_peak_gain": _f(self.string_peak_gain),
            "solver": self.solver,
            "tau": float(self.tau),
            "h": float(self.h),
            "constant": bool(self.constant),
            "states": self.states,
            "covered": self.covered.to_dict(),
            "notes": list(self.notes),
        }

    def summary_lines(self) -> list[str]:
        """Human-readable lines for the CLI."""

        def s(x: float | None, unit: str = " s") -> str:
            return "n/a" if x is None else f"{x:.6g}{unit}"

        kind = "constant" if self.constant else f"time-varying (rate <= {self.h:g})"
        lines = [
            f"scenario delay: {self.tau:.6g} s, {kind}, states delayed: {self.states}",
            f"delay-free stable: {'yes' if self.delay_free_stable else 'NO'}",
            "exact delay margin: " + margin_text(self.exact_margin, self.critical_frequency,
                                                 self.delay_free_stable),
            f"Theorem 1 (seed eq. 18): {s(self.theorem1_tau)}",
            f"Theorem 2 (seed eq. 36, h = {self.h:g}): {s(self.theorem2_tau)}"
            f" [{self.theorem2_status}]",
            *(f"{c.criterion} LMI (h = {c.h:g}, {c.method}): {s(c.tau)} [{c.status}]"
              + (f" {c.note}" if c.note else "") for c in self.criteria),
            "string stable: " + ("n/a" if self.string_stable is None else
                                 ("yes" if self.string_stable else "NO")
                                 + f" (peak gain {s(self.string_peak_gain, '')})"),
            "covered: " + ", ".join(f"{k}={'n/a' if v is None else ('yes' if v else 'no')}"
                                    for k, v in self.covered.to_dict().items()),
            f"LMI solver: {self.solver}",
        ]
        lines += [f"note: {n}" for n in self.notes]
        return lines


NO_FINITE_MARGIN = ("no characteristic root reaches the imaginary axis at any constant delay "
                    "(delay-independent stability)")


def margin_text(tau: float, frequency: float, delay_free_stable: bool, reason: str = "") -> str:
    """The exact margin as the CLI says it: ``0.198969 s at 7.4401 rad/s``, or, where there is
    no finite margin, ``no finite delay margin (reason)`` (never ``inf s at nan rad/s``)."""
    if not delay_free_stable:
        return "0 s (unstable without delay)"
    if math.isinf(tau):
        return f"no finite delay margin ({reason or NO_FINITE_MARGIN})"
    return f"{tau:.6g} s at {frequency:.6g} rad/s"


def platoon_margin(H: Any, kx: float, kv: float, ka: float, states: str = "all") -> DelayMargin:
    """The exact constant-delay margin the certificate reports (one home for both).

    Parameters
    ----------
    H : array_like, shape (n, n), Topology or PlatoonGraph
        ``H = L + P`` of the topology (a :class:`~platoonlab.stability._graph.PlatoonGraph`
        gives its eigenvalues without the dense matrix, at any size).
    kx, kv, ka : float
        Gains (1/s³, 1/s², 1/s).
    states : {"all", "received"}
        Which states are delayed: all (seed eq. 17; factorised over the eigenvalues of H)
        or only the received ones (the general delay system, split into its decoupled
        components).

    Returns
    -------
    DelayMargin
    """
    kx, kv, ka = gains("platoon_margin", kx, kv, ka)
    if not hasattr(H, "eigenvalues") and not hasattr(H, "H"):
        H = real_matrix("platoon_margin", H)
    ev = getattr(H, "eigenvalues", None)
    if states == "all":
        if ev is not None:
            return mode_delay_margins(ev, kx, kv, ka)
        return factorised_delay_margin(H, kx, kv, ka)
    Hm = getattr(H, "H", H)
    A0, A1 = platoon_matrices(Hm, kx, kv, ka, states=states)  # type: ignore[arg-type]
    return _component_margin(A0, A1, Hm.shape[0])


def _component_margin(A0: FloatArray, A1: FloatArray, n: int) -> DelayMargin:
    """The exact margin of ``(A0, A1)`` stacked by variable (3 per vehicle), from its
    decoupled components (:mod:`~platoonlab.stability._structure`)."""
    from platoonlab.stability._structure import components

    order = np.array([c * n + j for j in range(n) for c in range(3)])
    P0, P1 = A0[np.ix_(order, order)], A1[np.ix_(order, order)]
    best: DelayMargin | None = None
    comps = components(P0, P1, 3)
    for comp in comps:
        if not comp.delayed:
            if np.max(np.linalg.eigvals(comp.A0).real) >= 0.0:
                return DelayMargin(0.0, math.nan, None, None, False, method="delay-system",
                                   note="A0 + A1 is not Hurwitz")
            continue
        dm = DelaySystem(comp.A0, comp.A1).exact_margin()
        if not dm.delay_free_stable:
            return dm
        if best is None or dm.tau < best.tau:
            best = dm
    if best is None:
        return DelayMargin(math.inf, math.nan, None, None, True, method="delay-system/cascade",
                           note="the delay enters no component's own loop (a cascade)")
    if len(comps) > 1:
        best = DelayMargin(best.tau, best.critical_frequency, None, None, True,
                           method=best.method, verified=best.verified,
                           note=f"smallest over {len(comps)} decoupled components")
    return best


def criterion_bound(H: Any, kx: float, kv: float, ka: float, criterion: str, h: float,
                    states: str = "all", solver: str = "CLARABEL",
                    budget: Budget | None = None) -> CriterionBound:
    """Largest delay (s) ``criterion`` certifies for the platoon at delay-rate bound ``h``.

    Modal (per distinct eigenvalue, :func:`~platoonlab.stability.modal_max_delay`) for a
    symmetric ``H`` with every state delayed (up to :data:`MODAL_MAX_MODES` distinct modes);
    the full LMI otherwise, up to ``FULL_LMI_MAX_N`` followers."""
    if criterion == "bessel-legendre" and h > 0:
        return CriterionBound(criterion, None, h, "skipped", note="constant delays only")
    graph = from_topology(H)
    symmetric = graph.symmetric
    n = graph.n_followers
    if budget is not None and budget.expired():
        return CriterionBound(criterion, None, h, "skipped", note=budget.note)
    if states == "all" and symmetric:
        modes = np.unique(np.round(graph.eigenvalues.real, 9))
        if modes.size > MODAL_MAX_MODES:
            return CriterionBound(criterion, None, h, "skipped", "modal",
                                  f"{modes.size} distinct modes: the modal LMI is run for at "
                                  f"most {MODAL_MAX_MODES}")
        tau = modes_max_delay(modes.tolist(), kx, kv, ka, criterion, h=h, solver=solver,
                              limit=budget.wrap if budget is not None else None)
        note = budget.note if budget is not None else ""
        return CriterionBound(criterion, tau, h, "ok" if tau > 0 else "infeasible", "modal",
                              note)
    if n > FULL_LMI_MAX_N:
        return CriterionBound(criterion, None, h, "skipped",
                              note=f"full LMI only for n <= {FULL_LMI_MAX_N} followers")
    A0, A1 = platoon_matrices(graph.H, kx, kv, ka, states=states)  # type: ignore[arg-type]
    res = DelaySystem(A0, A1).max_delay(criterion, h=h, solver=solver,
                                        limit=budget.wrap if budget is not None else None)
    note = "; ".join(x for x in (res.note, budget.note if budget is not None else "") if x)
    return CriterionBound(criterion, res.tau, h, res.status, "full", note)


STAGES = ("exact", "string", "lmi")
"""Stages of a certification (``certify --criteria``): the exact margins (and the stability
intervals), the string peak, and the LMI certificates (Theorems 1–2, the LMI criteria, the
sampled-communication and switching LMIs)."""


def certify_platoon(topology: Any, kx: float = 1.0, kv: float = 1.0, ka: float = 1.5,
                    tau: float = 0.0, h: float = 0.0, constant: bool = True,
                    states: str = "all", r: float = 2.0,
                    solver: str = "CLARABEL", criteria: Sequence[str] | None = None,
                    progress: Callable[[str], None] | None = None, *,
                    stages: Sequence[str] = STAGES,
                    budget: Budget | None = None) -> PlatoonCertificate:
    """Compute every certificate for a platoon scenario.

    Parameters
    ----------
    topology : Topology or PlatoonGraph
        A :class:`~platoonlab.stability._graph.PlatoonGraph` (closed-form spectrum) certifies
        a builder topology of any size without its dense matrices; they are built only for
        Theorem 1 (n <= 40) and the full LMIs (n <= 8).
    kx, kv, ka : float
        Gains (seed: 1, 1, beta).
    tau : float
        The scenario's delay (s); for a time-varying delay its upper bound.
    h : float
        Bound on the delay derivative (time-varying delay), ``0 <= h < 1``.
    constant : bool
        Whether the scenario's delay is constant.
    states : {"all", "received"}
    r : float
        Razumikhin factor of Theorem 1.
    solver : str
    criteria : sequence of str, optional
        Further LMI criteria to bound the delay with at rate bound ``h`` (0 for a constant
        delay): names of :data:`~platoonlab.stability.CRITERIA` other than ``"theorem2"``
        (which is always computed). Default: :data:`TIME_VARYING_CRITERIA` for a time-varying
        delay, none for a constant one.
    progress : callable, optional
        Called with the name of each stage as it starts (``certify`` logs them).
    stages : sequence of str
        Which of :data:`STAGES` to run (the others are ``None`` / not applicable, with a note).
    budget : Budget, optional
        Time limit of the LMI stage.

    Returns
    -------
    PlatoonCertificate
    """
    if topology is None:
        raise ArgumentError("certify_platoon", "topology", "must be a Topology, a PlatoonGraph "
                                                           "or the matrix H, got None")
    kx, kv, ka = gains("certify_platoon", kx, kv, ka)
    tau = delay("certify_platoon", tau)
    h = require_real(h, "certify_platoon", "h", minimum=0.0)
    stage = progress or (lambda _stage: None)
    if criteria is None:
        criteria = () if constant else TIME_VARYING_CRITERIA
    notes: list[str] = []
    graph = from_topology(topology)
    n = graph.n_followers
    symmetric = graph.symmetric
    stage("exact delay margin")
    if states != "all" and n > RECEIVED_MAX_N:
        dm = DelayMargin(math.nan, math.nan, None, None, True, method="skipped",
                         note=f"received-state margin for n <= {RECEIVED_MAX_N} only")
        notes.append(f"received mode: the exact margin is computed for n <= {RECEIVED_MAX_N} "
                     "followers (dense delay system)")
    else:
        dm = platoon_margin(graph if states == "all" else graph.H, kx, kv, ka, states)
    if states != "all":
        notes.append("received mode: margin from the general delay system")
    t1: float | None = None
    t2: float | None = None
    t2_status: str | None = None
    lmi = "lmi" in stages
    if not lmi:
        notes.append("LMI stage not run (certify --criteria): Theorems 1-2 and the LMI "
                     "criteria are not computed")
    elif states != "all":
        notes.append("Theorems 1 and 2 are stated for all states delayed: not computed")
    else:
        if n <= THEOREM1_MAX_N and not (budget is not None and budget.expired()):
            stage("Theorem 1")
            A0, A1 = platoon_matrices(graph.H, kx, kv, ka, states=states)  # type: ignore[arg-type]
            t1 = theorem1_bound(A0, A1, r=r, solver=solver,
                                methods=("lyapunov", "sdp") if n <= 10 else ("lyapunov",)).tau
        elif n > THEOREM1_MAX_N:
            notes.append(f"Theorem 1 skipped for n > {THEOREM1_MAX_N}")
        n_modes = int(np.unique(np.round(graph.eigenvalues.real, 9)).size) if symmetric else 0
        if budget is not None and budget.expired():
            notes.append("Theorem 2 skipped: " + budget.note)
        elif not constant and h >= 1.0:  # (the theorem raises for h >= 1)
            notes.append(f"Theorem 2 skipped: it needs a delay rate h < 1, got h = {h:g} (a "
                         "delay that jumps); the other LMI criteria cover it")
        elif symmetric and n_modes > MODAL_MAX_MODES:
            notes.append(f"Theorem 2 skipped: {n_modes} distinct modes (the modal LMI is run "
                         f"for at most {MODAL_MAX_MODES})")
        elif symmetric or n <= FULL_LMI_MAX_N:
            stage("Theorem 2 LMI")
            res2 = (theorem2_platoon(None, kx, kv, ka, h=h if not constant else 0.0,
                                     solver=solver, eigenvalues=graph.eigenvalues.real)
                    if symmetric else
                    theorem2_platoon(graph.H, kx, kv, ka, h=h if not constant else 0.0,
                                     solver=solver))
            t2, t2_status = res2.tau, res2.status
            notes.append(f"Theorem 2 by the {res2.method} LMI ({res2.note or res2.status})")
        else:
            notes.append(f"Theorem 2 skipped: H not symmetric and n > {FULL_LMI_MAX_N}")
    bounds = []
    for name in dict.fromkeys(c for c in criteria if c != "theorem2"):
        if not lmi:
            bounds.append(CriterionBound(name, None, 0.0 if constant else h, "skipped",
                                         note="LMI stage not run"))
            continue
        stage(f"{name} LMI (h = {0.0 if constant else h:g})")
        bounds.append(criterion_bound(graph, kx, kv, ka, name, 0.0 if constant else h, states,
                                      solver, budget=budget))
    string_ok: bool | None = None
    string_gain: float | None = None
    if "string" in stages:
        stage("string stability")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", StringInstabilityWarning)
            ss = string_stability(graph, tau, kx, kv, ka, states=states, warn=False)
        string_ok, string_gain, why = where_stable(
            dm, ss.string_stable, ss.peak_gain if ss.applicable else None, tau)
        if why and ss.applicable:
            notes.append(f"string stability: {why}")
        if ss.applicable and ss.string_stable is False and tau < dm.tau:
            notes.append(STABLE_BUT_STRING_UNSTABLE)
    else:
        notes.append("string stage not run (certify --criteria)")
    if not constant:
        notes.append("time-varying delay: exact margin and Theorem 1 do not cover it")
    if budget is not None and budget.hit:
        notes.append(budget.note)
    margin_known = not math.isnan(dm.tau)
    cov = Coverage(
        exact_margin=bool(tau < dm.tau) if constant and margin_known else None,
        theorem1=(bool(tau < t1) if t1 is not None else None) if constant else None,
        theorem2=bool(tau <= t2) if (t2 is not None and t2 > 0) else
        (False if t2 is not None else None),
        criteria=tuple((b.criterion, b.covers(tau)) for b in bounds),
    )
    return PlatoonCertificate(
        delay_free_stable=dm.delay_free_stable, exact_margin=dm.tau,
        critical_frequency=dm.critical_frequency, critical_mode=dm.critical_mode,
        theorem1_tau=t1, theorem2_tau=t2, theorem2_status=t2_status,
        string_stable=string_ok, string_peak_gain=string_gain,
        solver=solver, tau=float(tau), h=float(h), constant=bool(constant), states=states,
        covered=cov, notes=tuple(notes), criteria=tuple(bounds))
