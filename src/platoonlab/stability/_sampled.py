r"""Sampled, lossy communication as a time-varying delay, and its certificates.

A held packet is the sender's state at its send time: on link (i, j) the receiver uses
x_j(t − τ_ij(t)) with the packet's age τ_ij(t) = t − s_k (zero-order hold). With beacon period
T, transmission delays in [τ_min, τ_max] and at most m packets lost in a row on the link, one
of the m + 1 newest beacons sent before t − τ_max has arrived, so

.. math::

    τ_{ij}(t) \in [τ_{min}, \bar τ], \qquad \bar τ = τ_{max} + (m + 1) T,

a sawtooth between arrivals (τ̇ = 1) dropping at each one; a vehicle's own packet (``[delay]
states = "all"``) is never lost, its age is at most τ_max + T. Every link has its own age.

Two certificates of the loop :func:`~platoonlab.stability._linearised.linear_loop`:

* **per-link small gain** (:func:`per_link_bound`) — what the simulator runs: every link
  its own age, any variation (no rate bound), any phase. Writing
  x_j(t − τ_ij) = x_j(t) − w_ij, w_ij = ∫_{t−τ_ij(t)}^t ẋ_j(s) ds, the operator ẋ_j ↦ w_ij has
  L2 gain at most τ̄ for *any* τ_ij(t) ∈ [0, τ̄]: by Cauchy–Schwarz
  |w(t)|² ≤ τ̄ ∫_{t−τ̄}^t |ẋ(s)|² ds, and integrating over t counts every s at most τ̄ times.
  The loop ẋ = (A_0 + A_1)x − Σ B_ij w_ij is then stable if a scaled small-gain (KYP) LMI
  holds: P ≻ 0, X_ij ≻ 0 with
  ``[[ĀᵀP + PĀ, −PB], [−BᵀP, −X]] + τ̄² [Ā, −B]ᵀ Eᵀ X E [Ā, −B] ≺ 0``, E selecting the
  senders' states each link reads (Kao & Rantzer, Automatica 43 (2007), for the operator
  approach to uncertain time-varying delays). Sufficient; more conservative than the
  common-delay LMIs below, because every link may vary independently.
* **common delay** (:func:`common_delay_bounds`): the time-varying Jensen LMI (and the
  Wirtinger one, which for a time-varying delay is equivalent to it: the free averages
  absorb the Wirtinger terms) with τ̇ ≤ μ = 1 for the sawtooth, for ẋ = A_0 x + A_1 x(t − τ(t))
  with **one** τ(t) ∈ [0, τ̄] on every link. The Lyapunov–Krasovskii functional decreases
  across the drops of τ (its ∫_{t−τ(t)} xᵀQx term shrinks), so the sawtooth is covered — but
  only when every link's packet is as old as every other's (no loss, one phase, one delay
  draw per broadcast); with independent losses the links' ages differ and only the per-link
  certificate applies.

The decoupled components of the loop (:mod:`~platoonlab.stability._structure`) are
certified one at a time: a cascade of exponentially stable parts driven by bounded,
delayed inputs from ahead is exponentially stable, whatever those inputs' delays.

For Bernoulli and Gilbert–Elliott losses :func:`burst_probability` is the probability that
some link loses more than m packets in a row within the run (an exact Markov-chain count over
its beacons), i.e. that the certified age bound is exceeded.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

__all__ = ["SampledCertificate", "burst_probability", "certify_sampled", "per_link_bound"]


def _link_blocks(A1: FloatArray, m: int) -> list[tuple[int, int, list[int]]]:
    """(receiver, sender, the sender's columns read) of every nonzero m×m block of A1."""
    n = A1.shape[0] // m
    out = []
    for i in range(n):
        for j in range(n):
            block = A1[i * m:(i + 1) * m, j * m:(j + 1) * m]
            cols = [c for c in range(m) if np.any(block[:, c])]
            if cols:
                out.append((i, j, cols))
    return out


def small_gain_program(A0: FloatArray, A1: FloatArray, m: int) -> Any:
    """The per-link scaled small-gain LMI of ``ẋ = A0 x + Σ_links A1_ij x_j(t − τ_ij)``
    (module docstring); parameter ``tau2`` = τ̄²."""
    from platoonlab.stability._lmi import LmiProgram

    N = A0.shape[0]
    links = _link_blocks(A1, m)
    Abar = A0 + A1
    B_cols = []
    E_rows = []
    for i, j, cols in links:
        for c in cols:
            b = np.zeros(N)
            b[i * m:(i + 1) * m] = A1[i * m:(i + 1) * m, j * m + c]
            B_cols.append(b)
            e = np.zeros(N)
            e[j * m + c] = 1.0
            E_rows.append(e)
    B = np.column_stack(B_cols)
    E = np.vstack(E_rows)
    sizes = [len(cols) for _i, _j, cols in links]
    G = np.hstack([E @ Abar, -(E @ B)])  # z = E ẋ = G [x; w]
    Z = B.shape[1]

    def builder(v: dict[str, Any], bmat: Callable[..., Any]) -> tuple[list[Any], list[Any]]:
        P = v["P"]
        Xs = [v[f"X{k}"] for k in range(len(sizes))]
        rows = []
        for a, Xa in enumerate(Xs):
            rows.append([Xa if a == b else np.zeros((sizes[a], sizes[b]))
                         for b in range(len(Xs))])
        X = bmat(rows)
        top = bmat([[Abar.T @ P + P @ Abar, -(P @ B)], [-(B.T @ P), -X]])
        Phi = top + v["tau2"] * (G.T @ X @ G)
        return [Phi], [P, *Xs]

    shapes: dict[str, tuple[tuple[int, int], bool]] = {"P": ((N, N), True)}
    for k, d in enumerate(sizes):
        shapes[f"X{k}"] = ((d, d), True)
    del Z
    return LmiProgram(builder, shapes, {"tau2": True}, "per-link small gain")


@dataclass(frozen=True)
class ComponentBound:
    """The largest age bound τ̄ (s) a criterion certifies for the whole loop (the smallest
    over its decoupled components), with how it was found."""

    criterion: str
    tau: float | None
    status: str
    note: str = ""
    own_links_only: bool = False

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        return {"criterion": self.criterion, "tau": _finite(self.tau), "status": self.status,
                "note": self.note, "own_links_only": self.own_links_only}


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _over_components(loop: Any, solve: Callable[[Any], Any], name: str) -> ComponentBound:
    from platoonlab.stability._structure import components

    comps = components(loop.A0, loop.A1, loop.m, loop.A1_age)
    if any(c.A1_age.any() for c in comps):
        return ComponentBound(name, None, "skipped",
                              "received data are extrapolated by their age (predict or "
                              "compensate): the delayed gains vary with the age, not covered")
    best: float = math.inf
    notes = []
    undecided = False
    own_only = True
    for comp in comps:
        if np.max(np.linalg.eigvals(comp.A0 + comp.A1).real) >= 0.0:
            return ComponentBound(name, 0.0, "infeasible", "unstable without delay")
        if not comp.delayed:
            continue
        own_only = own_only and all(i == j for i, j, _c in _link_blocks(comp.A1, loop.m))
        res = solve(comp)
        if res.note:
            notes.append(res.note)
        undecided = undecided or (res.status == "inconclusive" and float(res.tau) <= 0.0)
        best = min(best, float(res.tau))
    if math.isinf(best):
        return ComponentBound(name, math.inf, "unbounded",
                              "no delay in any component's own loop (a cascade): every age "
                              "is covered")
    status = "ok" if best > 0 else "inconclusive" if undecided else "infeasible"
    if status == "inconclusive":  # e.g. the time limit passed before any delay was solved
        notes.insert(0, "not decided: its LMIs were not solved (time limit) or the solver "
                        "could not decide them, which is not infeasibility")
    return ComponentBound(name, best, status, "; ".join(dict.fromkeys(notes)), own_only)


def per_link_bound(loop: Any, solver: str = "CLARABEL", rtol: float = 1e-3,
                   test: Callable[[Any], Any] | None = None) -> ComponentBound:
    """Largest τ̄ (s) the per-link small-gain LMI certifies: stable for every link age
    τ_ij(t) ∈ [0, τ̄], each varying on its own (module docstring)."""
    from platoonlab.stability._lmi import bisect_max_delay, delay_test, start_delay

    def solve(comp: Any) -> Any:
        prog = small_gain_program(comp.A0, comp.A1, loop.m)
        t = delay_test(prog, lambda tau: {"tau2": tau * tau}, solver, 1.0)
        if test is not None:
            t = test(t)
        return bisect_max_delay(t, "per-link small gain", 1.0, solver,
                                tau_start=start_delay([(comp.A0, comp.A1)]), rtol=rtol)

    return _over_components(loop, solve, "per-link small gain")


def common_delay_bound(loop: Any, criterion: str = "jensen", solver: str = "CLARABEL",
                       rtol: float = 1e-3, test: Callable[[Any], Any] | None = None
                       ) -> ComponentBound:
    """Largest τ̄ (s) the time-varying ``criterion`` certifies with τ̇ ≤ 1 (the sawtooth)
    for one common delay on every link (module docstring)."""
    from platoonlab.stability._lmi import bisect_max_delay, criterion_test, start_delay

    def solve(comp: Any) -> Any:
        t = criterion_test(comp.A0, comp.A1, criterion, 1.0, None, solver)
        if test is not None:
            t = test(t)
        return bisect_max_delay(t, criterion, 1.0, solver,
                                tau_start=start_delay([(comp.A0, comp.A1)]), rtol=rtol)

    return _over_components(loop, solve, f"{criterion} (common delay, τ̇ <= 1)")


def burst_probability(loss: Any, beacons: int, burst: int, links: int) -> float:
    """Probability that some of ``links`` independent links loses more than ``burst``
    packets in a row within ``beacons`` beacons (Bernoulli or Gilbert–Elliott, each link's
    chain starting good): an exact count over the beacons on the chain (state, run length).
    """
    if loss.kind == "none" or beacons <= burst:
        return 0.0
    L = int(burst) + 1  # a run of L losses exceeds the bound
    if loss.kind == "bernoulli":
        lose = np.array([loss.p])
        move = np.array([[1.0]])
    else:
        lose = np.array([loss.loss_good, loss.loss_bad])
        move = np.array([[1.0 - loss.p_good_bad, loss.p_good_bad],
                         [loss.p_bad_good, 1.0 - loss.p_bad_good]])
    k = lose.size
    prob = np.zeros((k, L))  # P(chain state, current run length, no run of L yet)
    prob[0, 0] = 1.0
    for _ in range(int(beacons)):
        lost = prob * lose[:, None]
        kept = prob * (1.0 - lose[:, None])
        step = np.zeros_like(prob)
        step[:, 0] = kept.sum(axis=1)
        step[:, 1:] = lost[:, :-1]  # lost[:, L-1] reaches a run of L: gone
        prob = move.T @ step
    survive = float(prob.sum())
    return float(1.0 - survive ** int(links))


@dataclass(frozen=True)
class SampledCertificate:
    """Certificate of sampled, lossy communication (delays s).

    Attributes
    ----------
    period : float
        Beacon period T.
    tau_max : float
        Largest transmission delay τ_max.
    per_link : ComponentBound
        Largest age bound τ̄ the per-link small gain certifies (every link its own age).
    common : tuple of ComponentBound
        Largest τ̄ of the common-delay LMIs (τ̇ ≤ 1).
    burst : int or None
        m: the longest burst of consecutive losses per link the per-link bound covers
        (τ_max + (m + 1) T <= τ̄); None if not even the loss-free age τ_max + T is covered.
    loss : str
        The loss model.
    links : int
        Lossy links.
    beacons : int
        Beacons per link within the run.
    burst_probability : float or None
        Probability that some link loses more than ``burst`` packets in a row within the run.
    model : str
        What exactly is certified.
    notes : tuple of str
    """

    period: float
    tau_max: float
    per_link: ComponentBound
    common: tuple[ComponentBound, ...]
    burst: int | None
    loss: str
    links: int
    beacons: int
    burst_probability: float | None
    model: str
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def certified_age(self) -> float | None:
        """τ_max + (burst + 1) T (s), the age bound certified for this scenario (None: none,
        or every age)."""
        if self.burst is None or self.burst >= MAX_BURST:
            return None
        return self.tau_max + (self.burst + 1) * self.period

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        tau = self.per_link.tau
        return {"period": self.period, "tau_max": self.tau_max,
                "age_bound": None if tau is None or math.isinf(tau) else tau,
                "per_link": self.per_link.to_dict(),
                "common_delay": [c.to_dict() for c in self.common],
                "max_burst": self.burst, "certified_age": self.certified_age,
                "loss": self.loss, "links": self.links, "beacons": self.beacons,
                "burst_probability": self.burst_probability, "model": self.model,
                "notes": list(self.notes)}

    def summary_lines(self) -> list[str]:
        """Human-readable lines for the CLI."""
        tau = self.per_link.tau
        lines = [f"sampled communication (T = {self.period:g} s, τ_max = {self.tau_max:g} s):"]
        if tau is not None and math.isinf(tau):
            lines.append("  per-link ages: every age is covered (the delay feeds a cascade)")
        else:
            lines.append("  per-link ages certified up to "
                         + ("n/a" if tau is None else f"{tau:.6g} s")
                         + f" [{self.per_link.status}]"
                         + (f" {self.per_link.note}" if self.per_link.note else ""))
        for c in self.common:
            lines.append(f"  {c.criterion}: " + ("n/a" if c.tau is None else f"{c.tau:.6g} s")
                         + f" [{c.status}]")
        if self.burst is None:
            lines.append("  not certified even without loss (τ_max + T above the bound)")
        else:
            lines.append("  covers any burst of losses" if self.burst >= MAX_BURST else
                         f"  covers bursts of up to {self.burst} lost packets in a row "
                         f"(age <= {self.certified_age:.6g} s)")
            if self.burst_probability is not None:
                lines.append(f"  probability of a longer burst on some of the {self.links} "
                             f"links within the run ({self.loss}): {self.burst_probability:.3g}")
        lines.append(f"  model: {self.model}")
        lines += [f"  note: {n}" for n in self.notes]
        return lines


MAX_BURST = 10_000
"""Bursts counted at most (an age bound that covers every burst is reported as unbounded)."""


def certify_sampled(scenario: Any, loop: Any, solver: str = "CLARABEL",
                    common: tuple[str, ...] = ("jensen",),
                    test: Callable[[Any], Any] | None = None,
                    rtol: float = 1e-3) -> SampledCertificate:
    """Certificates of the scenario's sampled, lossy links (module docstring).

    Parameters
    ----------
    scenario : Scenario
        With ``[communication]``.
    loop : ClassicLoop
        Its linear loop (:func:`~platoonlab.stability._linearised.linear_loop`).
    solver : str
    common : tuple of str
        Common-delay criteria to run (``"jensen"``; ``"wirtinger"`` is equivalent for a
        time-varying delay).
    test : callable, optional
        Wraps each LMI test (a time budget).
    rtol : float
        Relative tolerance of the bisections.
    """
    comm = scenario.communication
    T = float(comm.period)
    tau_max = float(scenario.build_delay().max_value)
    per = per_link_bound(loop, solver, rtol=rtol, test=test)
    commons = tuple(common_delay_bound(loop, c, solver, rtol=rtol, test=test) for c in common)
    notes = []
    burst: int | None = None
    if per.tau is not None and per.status in ("ok", "unbounded"):
        if math.isinf(per.tau):
            burst = MAX_BURST
            notes.append("the delay enters no component's own loop: any burst is covered")
        else:
            own = scenario.delay.states == "all" and per.own_links_only
            m = math.floor((per.tau - tau_max) / T + 1e-9) - 1
            if own and m >= 0:  # only own packets (never lost) close a loop: the lossy links
                burst = MAX_BURST  # feed a cascade, so any burst is covered
                notes.append("the delay closes loops through the vehicles' own packets only "
                             "(never lost, at most τ_max + T old); the lossy links feed a "
                             "cascade: any burst of losses is covered")
            else:
                burst = m if m >= 0 else None
    beacons = int(math.floor(scenario.duration / T + 1e-9)) + 1
    from platoonlab.simulation._links import link_schedule

    links = int(link_schedule(scenario).indices.size)
    loss = comm.loss
    p = None
    if burst is not None and loss.kind != "none":
        p = 0.0 if burst >= MAX_BURST else burst_probability(loss, beacons, burst, links)
    elif burst is not None:
        p = 0.0
    if comm.compensate:
        notes.append("compensation extrapolates each packet by its age: the gains vary with the "
                     "age, which neither certificate covers")
    model = ("every link (i, j) uses x_j(t − τ_ij(t)), each τ_ij(t) in [0, τ̄] on its own "
             "(held packets: ages up to τ_max + (m + 1) T with at most m losses in a row); "
             "sensor noise is an input and does not change stability")
    return SampledCertificate(T, tau_max, per, commons, burst, loss.kind, links, beacons, p,
                              model, tuple(notes))
