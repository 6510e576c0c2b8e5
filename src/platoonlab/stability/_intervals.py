r"""Every stable interval of constant delays, from the crossings and their directions.

A delay system can be unstable without delay and stabilised by one, or lose stability and
regain it as the delay grows (e.g. ẍ + 0.1ẋ + 2x = −k x(t − τ)). Roots reach the imaginary axis
only at the crossing points (ω, τ): with a crossing at (ω, θ), θ ∈ [0, 2π/ω), the same ω is a
root at every τ = θ + 2πk/ω (k = 0, 1, …), the characteristic function depending on τ only
through e^{−jωτ}. Between two consecutive crossing delays the number of roots in Re s > 0 is
constant, so the stable set up to a bound is a union of intervals whose ends are crossing
delays:

* crossings of a general system from :mod:`~platoonlab.stability._crossing` (the
  Chen–Gu–Nett pencil or the frequency scan, each Newton-refined), their images θ + 2πk/ω;
* the count on each segment by the argument principle at its midpoint
  (:func:`~platoonlab.stability._classic_margin.rhp_count`), starting from the delay-free
  loop at τ = 0⁺ (the roots a small delay adds come from Re s = −∞ for a retarded system);
* for the seed's platoon, per mode of H the scalar s³ + λq(s)e^{−sτ}: its crossing frequencies
  are the positive roots of u³ − |λ|²|q(j√u)|², and each crossing's direction is the sign of
  that cubic's slope there (Cooke & van den Driessche, J. Math. Anal. Appl. 86 (1982); the
  direction is the same for every image of a crossing), so the count is exact integer
  arithmetic; the platoon is stable where every mode is.

Each interval is reported as ``[τ₁, τ₂]`` (s): stable for every constant delay strictly inside;
the last one ends at the bound searched when it reaches it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

__all__ = ["StabilityIntervals", "intersect", "mode_intervals", "system_intervals"]

MAX_SEGMENTS = 400
"""Crossing delays considered at most (beyond, the search stops at the last one)."""
ZERO_ROOT = ("s = 0 is a characteristic root at every delay (A0 + A1 is singular: e.g. a law "
             "without position feedback leaves every gap an equilibrium): no constant delay is "
             "asymptotically stable")
MAX_GENERAL_MODES = 2000
"""Modes of H counted one by one at most (the others lose stability once, for good)."""


@dataclass(frozen=True)
class StabilityIntervals:
    """The stable constant delays up to ``bound`` (s).

    Attributes
    ----------
    intervals : tuple of (float, float)
        Disjoint, increasing; stable for every delay strictly inside each.
    bound : float
        Largest delay searched (s).
    crossings : tuple of float
        The crossing delays found up to ``bound`` (s).
    note : str
    """

    intervals: tuple[tuple[float, float], ...]
    bound: float
    crossings: tuple[float, ...] = ()
    note: str = ""

    def contains(self, tau: float) -> bool:
        """Whether the constant delay ``tau`` (s) lies strictly inside a stable interval."""
        return any(a < tau < b for a, b in self.intervals)

    def to_list(self) -> list[list[float]]:
        """``[[τ₁, τ₂], …]`` (JSON)."""
        return [[float(a), float(b)] for a, b in self.intervals]


def _union_from_segments(edges: Sequence[float], stable: Sequence[bool]
                         ) -> tuple[tuple[float, float], ...]:
    out: list[tuple[float, float]] = []
    for (a, b), ok in zip(zip(edges[:-1], edges[1:], strict=True), stable, strict=True):
        if not ok:
            continue
        if out and abs(out[-1][1] - a) <= 1e-12 * max(1.0, a):
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return tuple(out)


def intersect(parts: Sequence[StabilityIntervals]) -> StabilityIntervals:
    """Delays stable for every part (the product of their characteristic functions)."""
    bound = min(p.bound for p in parts)
    current: list[tuple[float, float]] = [(0.0, bound)]
    for p in parts:
        nxt = []
        for a, b in current:
            for c, d in p.intervals:
                lo, hi = max(a, c), min(b, d)
                if hi > lo:
                    nxt.append((lo, hi))
        current = nxt
    crossings = tuple(sorted({c for p in parts for c in p.crossings if c <= bound}))
    notes = "; ".join(dict.fromkeys(p.note for p in parts if p.note))
    return StabilityIntervals(tuple(current), bound, crossings, notes)


def system_intervals(A0: FloatArray, A1: FloatArray, bound: float, follow: float = 0.0
                     ) -> StabilityIntervals:
    """Stable constant delays of ``ẋ = A0 x + A1 x(t − τ)`` up to ``bound`` (s).

    With ``follow`` > ``bound`` (s), a stable interval that reaches ``bound`` is followed past
    it to its upper end (the crossing where stability is lost, searched up to ``follow``); the
    bound searched is then the next crossing after that end (or ``follow``)."""
    from platoonlab.stability._argument import rhp_count
    from platoonlab.stability._crossing import (
        crossings_kronecker,
        crossings_scan,
        refine_crossing,
    )

    n = A0.shape[0]
    if np.linalg.matrix_rank(A0 + A1) < n:
        return StabilityIntervals((), float(bound), (), ZERO_ROOT)
    cands = crossings_kronecker(A0, A1) if n <= 20 else crossings_scan(A0, A1)
    bases: list[tuple[float, float]] = []
    for omega, tau in cands:
        w2, t2, ok = refine_crossing(A0, A1, omega, tau)
        if ok and w2 > 1e-12:
            period = 2.0 * math.pi / w2
            t2 = float(np.mod(t2, period))
            if not any(abs(w2 - w) <= 1e-9 * w and abs(t2 - t) <= 1e-9 * max(1.0, t)
                       for w, t in bases):
                bases.append((w2, t2))
    cap = max(bound, follow)
    delays = sorted({t + k * 2.0 * math.pi / w for w, t in bases
                     for k in range(int((cap - t) * w / (2.0 * math.pi)) + 1)
                     if 0.0 < t + k * 2.0 * math.pi / w < cap})
    note = ""
    if len(delays) > MAX_SEGMENTS:
        delays = delays[:MAX_SEGMENTS]
        cap = delays[-1]
        if cap < bound:
            bound = cap
            note = f"{MAX_SEGMENTS} crossings: searched up to {bound:.6g} s only"

    def stable_between(a: float, b: float) -> bool:
        mid = 0.5 * (a + b) if b > a else a
        if mid <= 0.0:
            return bool(np.max(np.linalg.eigvals(A0 + A1).real) < 0.0)
        return bool(rhp_count(A0, A1, mid) == 0)

    edges = [0.0, *(d for d in delays if d < bound), float(bound)]
    stable = [stable_between(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    if stable[-1] and cap > bound:  # follow the last interval to the crossing that ends it
        later = [*(d for d in delays if d >= bound), float(cap)]
        edges[-1] = later[0]
        for a, b in zip(later[:-1], later[1:], strict=True):
            edges.append(b)
            stable.append(stable_between(a, b))
            if not stable[-1]:
                break
    return StabilityIntervals(_union_from_segments(edges, stable), float(edges[-1]),
                              tuple(edges[1:-1]), note)


def _cubic_rhp(lam: complex, kx: float, kv: float, ka: float) -> int:
    """Roots of s³ + λ(ka s² + kv s + kx) in Re s > 0 (the delay-free mode)."""
    roots = np.roots([1.0, lam * ka, lam * kv, lam * kx])
    return int(np.sum(roots.real > 0.0))


def mode_intervals(eigenvalues: npt.ArrayLike, kx: float, kv: float, ka: float, bound: float,
                   follow: float = 0.0) -> StabilityIntervals | None:
    """Stable constant delays up to ``bound`` (s) of the seed's platoon with every state
    delayed: per distinct eigenvalue λ of H the scalar s³ + λq(s)e^{−sτ} (module docstring).
    None (not computed) if more than :data:`MAX_GENERAL_MODES` modes are unstable without delay
    or have several crossing frequencies.

    With ``follow`` > ``bound`` (s), a stable interval that reaches ``bound`` is followed to its
    upper end, as :func:`system_intervals` follows it."""
    result = _mode_intervals(eigenvalues, kx, kv, ka, bound)
    reach = bound
    while (result is not None and follow > result.bound and not result.note
           and result.intervals and result.intervals[-1][1] >= result.bound):
        start = result.intervals[-1][0]
        reach = min(follow, 2.0 * reach)
        wider = _mode_intervals(eigenvalues, kx, kv, ka, reach)
        if wider is None:
            break
        result = _up_to_end_of(wider, start)
    return result


def _up_to_end_of(result: StabilityIntervals, start: float) -> StabilityIntervals:
    """``result`` up to the first crossing after the end of its interval that begins at
    ``start`` (s): the bound searched past that interval, as :func:`system_intervals` stops."""
    end = next((b for a, b in result.intervals if abs(a - start) <= 1e-12 * max(1.0, a)),
               result.bound)
    after = [c for c in result.crossings if c > end]
    if end >= result.bound or not after:
        return result
    bound = after[0]
    return StabilityIntervals(tuple(iv for iv in result.intervals if iv[0] < bound), bound,
                              tuple(c for c in result.crossings if c < bound), result.note)


def _mode_intervals(eigenvalues: npt.ArrayLike, kx: float, kv: float, ka: float, bound: float
                    ) -> StabilityIntervals | None:
    from platoonlab.stability._margin import _delay_free_stable, _distinct, mode_delay_margins

    lams = _distinct(np.atleast_1d(np.asarray(eigenvalues, dtype=complex)).ravel())
    # a delay-free stable mode with one crossing frequency loses stability at its first
    # crossing for good (every image crosses the same way): its stable set is [0, τ_mode)
    a2 = np.abs(lams) ** 2
    comp = np.zeros((lams.size, 3, 3))
    comp[:, 0] = np.stack([a2 * ka**2, a2 * (kv**2 - 2.0 * kx * ka), a2 * kx**2], axis=1)
    comp[:, 1, 0] = comp[:, 2, 1] = 1.0
    u_all = np.linalg.eigvals(comp)
    single = np.sum((np.abs(u_all.imag) <= 1e-9 * (1.0 + np.abs(u_all))) & (u_all.real > 0),
                    axis=1) == 1
    simple = single & _delay_free_stable(lams, kx, kv, ka) & (lams.imag == 0.0)
    parts = []
    if np.any(simple):
        first = float(mode_delay_margins(lams[simple], kx, kv, ka).tau)
        parts.append(StabilityIntervals(((0.0, min(first, bound)),), float(bound),
                                        (first,) if first < bound else ()))
    rest = lams[~simple]
    if rest.size > MAX_GENERAL_MODES:  # None: not computed
        return None
    parts.extend(_general_mode(complex(lam), kx, kv, ka, bound) for lam in rest)
    return intersect(parts)


def _general_mode(lam: complex, kx: float, kv: float, ka: float, bound: float
                  ) -> StabilityIntervals:
    """Stable constant delays up to ``bound`` (s) of one mode s³ + λq(s)e^{−sτ}: its crossings
    counted in order from the delay-free count (module docstring). With more than
    :data:`MAX_SEGMENTS` crossings the search stops at the last one (said in the note)."""
    events, complete = _mode_crossings(lam, kx, kv, ka, bound)
    count = _cubic_rhp(lam, kx, kv, ka)
    edges = [0.0]
    stable = []
    for t, d in events:
        stable.append(count == 0)
        edges.append(t)
        count = max(count + d, 0)
    stable.append(count == 0)
    edges.append(complete)
    note = (f"{MAX_SEGMENTS} crossings: searched up to {complete:.6g} s only"
            if complete < bound else "")
    return StabilityIntervals(_union_from_segments(edges, stable), complete,
                              tuple(t for t, _d in events), note)


def _mode_crossings(lam: complex, kx: float, kv: float, ka: float, bound: float
                    ) -> tuple[list[tuple[float, int]], float]:
    """The crossing delays (s) of mode λ below ``bound`` in order, each with the change of the
    number of roots in Re s > 0 it makes, and the delay (s) up to which they are all there:
    ``bound``, or less when the crossings are more than :data:`MAX_SEGMENTS` (then the list
    stops before it)."""
    a2 = abs(lam) ** 2
    c2, c1, c0 = -a2 * ka**2, -a2 * (kv**2 - 2.0 * kx * ka), -a2 * kx**2
    u = np.roots([1.0, c2, c1, c0])
    u = np.real(u[(np.abs(u.imag) <= 1e-9 * (1.0 + np.abs(u))) & (u.real > 0)])
    real = lam.imag == 0.0  # real coefficients: roots cross in conjugate pairs
    complete = float(bound)
    events: list[tuple[float, int]] = []
    for uk in u:
        for omega in ((math.sqrt(float(uk)),) if real else
                      (math.sqrt(float(uk)), -math.sqrt(float(uk)))):
            jw = 1j * omega
            q = ka * jw**2 + kv * jw + kx
            z = jw**3 / (-lam * q)  # e^{−jωτ} at the crossing
            period = 2.0 * math.pi / abs(omega)
            theta = float(np.mod(-np.angle(z) / omega, period))
            for k in range(MAX_SEGMENTS + 1):
                t = theta + k * period
                if t >= complete:
                    break
                if k == MAX_SEGMENTS:  # this crossing's images are complete only up to t
                    complete = t
                    break
                if t > 0.0:
                    e = np.exp(-jw * t)
                    F_s = 3.0 * jw**2 + lam * (2.0 * ka * jw + kv) * e - t * lam * q * e
                    F_t = -jw * lam * q * e
                    direction = 1 if (-F_t / F_s).real > 0 else -1
                    events.append((t, (2 if real else 1) * direction))
    events = sorted(e for e in events if e[0] < complete)
    if len(events) > MAX_SEGMENTS:
        complete = events[MAX_SEGMENTS][0]
        events = events[:MAX_SEGMENTS]
    return events, complete
