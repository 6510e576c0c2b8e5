r"""Certificates for the classic controllers (``[controller] kind`` other than consensus).

From the linear closed loop of the law (:func:`classic_loop`, read off the law the simulator
runs):

* delay-free stability and the exact delay margin w.r.t. the communication delay
  (:func:`classic_margin`; infinite — JSON ``null`` with a note — when the delay enters
  feed-forward terms only);
* string stability: the peak over ω and over followers i = 2..n of the spacing-error ratio
  :math:`|E_i(jω)/E_{i-1}(jω)|` of the whole linear platoon driven by the leader's
  acceleration, the received channels carrying :math:`e^{-jωτ}` (:func:`string_peak`); a pair
  whose :math:`E_{i-1}` vanishes identically (perfect feed-forward, e.g. Ploeg's law without
  delay) is left out;
* the smallest string-stable time headway at the scenario's delay, for a law with a
  ``time_headway`` (:func:`min_string_stable_headway`): a scan over h in [0.01, 10] s, then
  bisection, on "asymptotically stable at τ and peak <= 1 + 1e-9".

A time-varying delay is analysed at its maximum as a constant delay.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import brentq, minimize_scalar

from platoonlab.stability._certificate import STAGES, Coverage, CriterionBound, margin_text
from platoonlab.stability._classic_loop import ClassicLoop, FloatArray, error_response
from platoonlab.stability._classic_margin import (
    ClassicMargin,
    classic_margin,
    feed_forward_only,
    stable_at,
)
from platoonlab.stability._extras import ScenarioExtras
from platoonlab.stability._linearised import classic_loop
from platoonlab.stability._progress import Budget
from platoonlab.stability._scenario_delay import delay_bounds, has_switching
from platoonlab.stability._string import where_stable

__all__ = ["ClassicCertificate", "HeadwayBound", "StringPeak", "certify_classic", "classic_stable",
           "min_string_stable_headway", "string_peak"]

STRING_TOLERANCE = 1e-6
"""String stable iff the peak is <= 1 + this (the error-coordinate response is accurate to
~1e-11 over the grid, where many laws' ratio tends to 1 as ω → 0)."""
HEADWAY_RANGE = (0.01, 10.0)
"""Time headways (s) searched for the smallest string-stable one."""
GRID = np.geomspace(1e-4, 1e3, 1400)
"""Frequencies (rad/s) of the peak search."""
LOW_FREQUENCIES = (1e-5, 1e-4)
"""Frequencies (rad/s) at which a ratio growing without bound as ω → 0 is detected: a ratio
above 1 that grows by more than √10 from the second to the first (at least like ω^{-1/2};
the growth of a rational ratio is an integer power)."""
_NEGLIGIBLE = 1e-9
DISTURBANCE_FLOOR = 1e-6
"""Fraction of the largest spacing error at a frequency below which a pair's ratio under a
disturbance is not formed. That response is solved directly (no error coordinates), so an
error that nearly vanishes (at low frequencies, the followers behind the disturbed one return
to their gaps) keeps only the digits above the rounding of the largest one: at 1e-9 of it,
the ratio carried noise of ±1e-6, the size of :data:`STRING_TOLERANCE`, and decided the
verdict (ACC with a 0.3 s lag at h = 1.5 s)."""
_PROBE = np.geomspace(1e-2, 1.0, 9)


@dataclass(frozen=True)
class StringPeak:
    """Peak of the spacing-error ratio |E_i(jω)/E_{i−1}(jω)|.

    Attributes
    ----------
    peak : float
        sup over ω and i = 2..n (dimensionless; ``inf`` if a ratio grows without bound as
        ω → 0; nan if no pair applies).
    frequency : float
        ω of the peak (rad/s; 0 for an unbounded growth as ω → 0).
    follower : int or None
        The i of the peak.
    note : str
    """

    peak: float
    frequency: float
    follower: int | None
    note: str = ""

    @property
    def stable(self) -> bool | None:
        """peak <= 1 + :data:`STRING_TOLERANCE` (None if not applicable)."""
        return None if math.isnan(self.peak) else bool(self.peak <= 1.0 + STRING_TOLERANCE)


def _negligible(E: FloatArray, floor: float = _NEGLIGIBLE) -> npt.NDArray[np.bool_]:
    """Where |E_i| (rows) is below ``floor`` of the largest |E_k| at that ω."""
    return np.asarray(E < floor * E.max(axis=0, keepdims=True))


def _quotients(E: FloatArray, floor: float = _NEGLIGIBLE) -> FloatArray:
    """|E_i/E_{i−1}| (rows i = 2..n); nan where E_{i−1} is below ``floor`` of the largest."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = E[1:] / E[:-1]
    return np.where(_negligible(E, floor)[:-1], np.nan, r)


def _ratios(loop: ClassicLoop, omega: FloatArray, tau: float,
            limit: npt.NDArray[np.bool_] | None = None) -> FloatArray:
    """|E_i/E_{i−1}| (rows i = 2..n) at ``omega``; nan where E_{i−1} is negligible. Rows in
    ``limit`` are the limit as the delay grows from τ: the ratio of dE/dτ. The larger of the
    ratios under the leader's acceleration and, for the pairs behind follower 1, under a
    disturbance on follower 1's command (where the leader's motion reaches every follower
    directly, as with predecessor-leader communication, errors then still propagate)."""
    use_limit = limit is not None and bool(np.any(limit))
    response = error_response(loop, omega, tau, derivative=use_limit)
    R = _quotients(np.abs(response.spacing))
    if use_limit:
        assert limit is not None and response.delay_derivative is not None
        R[limit] = _quotients(np.abs(response.delay_derivative))[limit]
    if loop.commands is not None and loop.n >= 3:  # a disturbance at follower 1: the pairs
        behind = _quotients(np.abs(loop.disturbance_response(omega, tau, 1)),  # behind it
                            DISTURBANCE_FLOOR)
        behind[0] = np.nan
        R = np.fmax(R, behind)
    return R


def _vanishing(loop: ClassicLoop, tau: float) -> npt.NDArray[np.bool_]:
    """Rows i = 2..n whose E_{i−1} and E_i vanish identically at ``tau`` (negligible at most
    of :data:`_PROBE`, mid frequencies where no response is the remainder of a cancellation),
    and whose delay derivatives do not."""
    response = error_response(loop, _PROBE, tau, derivative=True)
    assert response.delay_derivative is not None
    small = np.mean(_negligible(np.abs(response.spacing)), axis=1) > 0.5
    moves = np.mean(_negligible(np.abs(response.delay_derivative)), axis=1) < 0.5
    gone = small & moves
    return np.asarray(gone[:-1] & gone[1:])


def _unbounded_rows(loop: ClassicLoop, tau: float, limit: npt.NDArray[np.bool_]) -> list[int]:
    """Rows whose ratio exceeds 1 and grows as ω → 0 (see :data:`LOW_FREQUENCIES`)."""
    low = _ratios(loop, np.array(LOW_FREQUENCIES), tau, limit)
    grows = (low[:, 0] > 1.0 + STRING_TOLERANCE) & (low[:, 0] > math.sqrt(10.0) * low[:, 1])
    return [int(k) for k in np.flatnonzero(grows)]


NO_EQUILIBRIUM = ("no constant-speed equilibrium of the gaps in the linear loop (A_0 + A_1 "
                  "is singular: the law does not regulate the spacing, e.g. it has no "
                  "position feedback): no spacing-error ratio")


def has_equilibrium(loop: ClassicLoop, tau: float) -> bool:
    """Whether the linear loop at the delay ``tau`` (s) has a unique constant-speed
    equilibrium, A_0 + A_1(τ) of full rank (the spacing errors are then defined relative to
    it; a law without position feedback leaves every gap an equilibrium)."""
    A1, _B1 = loop.delayed(tau)
    M = loop.A0 + A1
    return bool(np.linalg.matrix_rank(M) == M.shape[0])


def string_peak(loop: ClassicLoop, tau: float) -> StringPeak:
    """String-stability peak at the constant delay ``tau`` (s), see the module docstring.

    The peak is located on the log grid :data:`GRID` and refined by bounded scalar
    optimisation between the neighbours of the best grid point. A pair whose errors vanish
    identically at τ (perfect feed-forward, e.g. Ploeg's law at τ = 0) is evaluated in the
    limit as the delay grows from τ (the ratio of dE/dτ); a ratio that grows without bound as
    ω → 0 gives an infinite peak (:data:`LOW_FREQUENCIES`).
    """
    if loop.n < 2:
        return StringPeak(math.nan, math.nan, None, "one follower: no spacing-error ratio")
    if not has_equilibrium(loop, tau):
        return StringPeak(math.nan, math.nan, None, NO_EQUILIBRIUM)
    limit = _vanishing(loop, tau)
    notes = []
    if np.any(limit):
        notes.append("the spacing errors of followers "
                     + ", ".join(str(i + 1) for i in np.flatnonzero(limit)) + " and their "
                     "successors vanish identically at τ (perfect feed-forward): their ratio "
                     "is its limit as the delay grows from τ (the ratio of dE/dτ)")
    R = _ratios(loop, GRID, tau, limit)
    usable = np.any(np.isfinite(R), axis=1)
    if not np.any(usable):
        return StringPeak(0.0, math.nan, None,
                          "the spacing errors of followers 2..n vanish identically in the "
                          "linear model (perfect feed-forward): nothing propagates")
    if not np.all(usable):
        notes.append("pairs with a vanishing E_{i-1} left out (followers "
                     + ", ".join(str(i + 2) for i in np.flatnonzero(~usable)) + ")")
    unbounded = [k for k in _unbounded_rows(loop, tau, limit) if usable[k]]
    if unbounded:
        notes.append("|E_i/E_{i-1}| grows without bound as ω → 0 (followers "
                     + ", ".join(str(k + 2) for k in unbounded) + ")")
        return StringPeak(math.inf, 0.0, unbounded[0] + 2, "; ".join(notes))
    flat = np.where(np.isfinite(R), R, -np.inf)
    row, col = (int(k) for k in np.unravel_index(int(np.argmax(flat)), flat.shape))
    lo, hi = GRID[max(col - 1, 0)], GRID[min(col + 1, GRID.size - 1)]
    res = minimize_scalar(lambda w: -float(np.nan_to_num(
        _ratios(loop, np.array([w]), tau, limit)[row, 0], nan=0.0)),
        bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
    peak, freq = float(flat[row, col]), float(GRID[col])
    if np.isfinite(res.fun) and -res.fun > peak:
        peak, freq = float(-res.fun), float(res.x)
    return StringPeak(peak, freq, row + 2, "; ".join(notes))


@dataclass(frozen=True)
class HeadwayBound:
    """The smallest string-stable time headway at a delay.

    Attributes
    ----------
    headway : float or None
        h_min (s); None if the law has no headway or none in :data:`HEADWAY_RANGE` is found.
    note : str
        Why it is None, or how it was found.
    """

    headway: float | None
    note: str


def classic_stable(loop: ClassicLoop, tau: float) -> bool:
    """Asymptotic stability of ``loop`` at the constant delay ``tau`` (s): delay-free
    stable, and, unless the delay enters feed-forward only, no root in Re s >= 0 at ``tau``."""
    A1_0, _B1 = loop.delayed(0.0)
    if np.max(np.linalg.eigvals(loop.A0 + A1_0).real) >= 0.0:
        return False
    return feed_forward_only(loop) or stable_at(loop, tau)


def _string_margin(with_headway: Callable[[float], Any], h: float, tau: float) -> float:
    """1 + tolerance − peak at headway ``h`` (s): > 0 string stable; −1 if the loop is not
    asymptotically stable at ``tau`` (s)."""
    loop = classic_loop(with_headway(h))
    if not classic_stable(loop, tau):
        return -1.0
    peak = string_peak(loop, tau).peak
    return -1.0 if not math.isfinite(peak) else 1.0 + STRING_TOLERANCE - peak


def min_string_stable_headway(scenario: Any, tau: float, rtol: float = 1e-7,
                              with_headway: Callable[[float], Any] | None = None
                              ) -> HeadwayBound:
    """Smallest time headway h (s) for which the loop is asymptotically and string stable at
    the constant delay ``tau`` (s), all other parameters as in ``scenario``.

    A scan down :data:`HEADWAY_RANGE` (25 points, geometric, from the top) finds the largest
    unstable h; the boundary above it is then found to ``rtol`` by Brent's method on
    1 + tolerance − peak (−1 where the loop is not asymptotically stable), bracketed.
    ``with_headway(h)`` gives the scenario with headway h (default: ``controller.time_headway``
    replaced).
    """
    c = scenario.controller
    if with_headway is None:
        if "time_headway" not in c.parameter_names():
            return HeadwayBound(None, f"{c.kind} has no time headway (constant spacing)")

        def with_headway(h: float) -> Any:
            return scenario.replace(**{"controller.time_headway": h})

    grid = np.geomspace(*HEADWAY_RANGE, 25)
    values: dict[float, float] = {}

    def margin(h: float) -> float:
        if h not in values:
            values[h] = _string_margin(with_headway, h, tau)
        return values[h]

    if margin(float(grid[-1])) <= 0.0:
        return HeadwayBound(None, f"not string stable at any h <= {HEADWAY_RANGE[1]:g} s")
    k = grid.size - 1
    while k > 0 and margin(float(grid[k - 1])) > 0.0:
        k -= 1
    if k == 0:
        return HeadwayBound(None, f"string stable down to h = {HEADWAY_RANGE[0]:g} s, the "
                                  "lower end of the search")
    lo, hi = float(grid[k - 1]), float(grid[k])
    root = brentq(margin, lo, hi, xtol=0.25 * rtol * lo, rtol=max(0.25 * rtol, 1e-15))
    for h in (root * (1.0 - 0.5 * rtol), root, root * (1.0 + 0.5 * rtol)):
        if lo < h < hi:  # tighten the bracket around Brent's root
            if margin(h) > 0.0:
                hi = h
            else:
                lo = h
    while hi - lo > rtol * hi:  # what remains (usually nothing): bisection
        mid = 0.5 * (lo + hi)
        if margin(mid) > 0.0:
            hi = mid
        else:
            lo = mid
    return HeadwayBound(hi, "Brent's method on the string peak (and stability at τ)")


def _f(x: float) -> float | None:
    return None if (math.isnan(x) or math.isinf(x)) else float(x)


@dataclass(frozen=True)
class ClassicCertificate:
    """Certificate of a classic controller's platoon (delays s, frequencies rad/s).

    Attributes
    ----------
    kind : str
    margin : ClassicMargin
        Exact delay margin w.r.t. the communication delay (``tau`` inf: infinite).
    string : StringPeak
        At the scenario's (maximal) delay.
    time_headway : float or None
        The law's headway (s), if it has one.
    headway : HeadwayBound
        Smallest string-stable headway at the scenario's delay.
    tau, h : float
        The scenario's delay (its maximum) and rate bound.
    constant : bool
    covered : Coverage
        ``exact_margin``: whether the scenario's constant delay is below the margin.
    notes : tuple of str
    """

    kind: str
    margin: ClassicMargin
    string: StringPeak
    time_headway: float | None
    headway: HeadwayBound
    tau: float
    h: float
    constant: bool
    covered: Coverage
    notes: tuple[str, ...] = ()
    criteria: tuple[CriterionBound, ...] = ()
    extras: ScenarioExtras | None = None

    @property
    def exact_margin(self) -> float:
        """The margin (s); ``inf`` when infinite."""
        return self.margin.tau

    @property
    def string_stable(self) -> bool | None:
        """Whether the string peak is at most 1 (None: not applicable or not computed), as
        :attr:`PlatoonCertificate.string_stable`."""
        return self.string.stable

    @property
    def delay_free_stable(self) -> bool:
        """Whether the loop is stable without delay."""
        return bool(self.margin.delay_free_stable)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping; an infinite margin is ``None`` with ``margin_note`` saying why."""
        return {
            "kind": self.kind,
            "delay_free_stable": bool(self.margin.delay_free_stable),
            "exact_margin": _f(self.margin.tau),
            "margin_note": self.margin.note,
            "margin_method": self.margin.method,
            "margin_verified": self.margin.verified,
            "critical_frequency": _f(self.margin.critical_frequency),
            "string_stable": self.string.stable,
            "string_peak_gain": _f(self.string.peak),
            "string_peak_frequency": _f(self.string.frequency),
            "string_peak_follower": self.string.follower,
            "string_note": self.string.note,
            "time_headway": self.time_headway,
            "min_string_stable_headway": self.headway.headway,
            "headway_note": self.headway.note,
            "tau": float(self.tau),
            "h": float(self.h),
            "constant": bool(self.constant),
            "states": "received",
            "covered": self.covered.to_dict(),
            "notes": list(self.notes),
            **({"criteria": [c.to_dict() for c in self.criteria]} if self.criteria else {}),
            **(self.extras.to_dict() if self.extras is not None else {}),
        }

    def summary_lines(self) -> list[str]:
        """Human-readable lines for the CLI."""
        m = self.margin
        kind = "constant" if self.constant else f"time-varying (rate <= {self.h:g})"
        margin = margin_text(m.tau, m.critical_frequency, m.delay_free_stable, m.note) + (
            "" if math.isinf(m.tau) or not m.delay_free_stable else f" [{m.method}]")
        sp = self.string
        string = ("n/a (" + sp.note + ")" if sp.stable is None else
                  ("yes" if sp.stable else "NO") + f" (peak {sp.peak:.6g}"
                  + (f" at {sp.frequency:.4g} rad/s, follower {sp.follower})"
                     if sp.follower is not None else ")"))
        hmin = self.headway.headway
        lines = [f"controller: {self.kind}",
                 f"scenario delay: {self.tau:.6g} s, {kind}; only received signals are delayed",
                 f"delay-free stable: {'yes' if m.delay_free_stable else 'NO'}",
                 f"exact delay margin: {margin}",
                 f"string stable at τ = {self.tau:.6g} s: {string}",
                 "smallest string-stable time headway: "
                 + (f"{hmin:.6g} s" if hmin is not None else "n/a")
                 + f" ({self.headway.note})"
                 + (f"; the law's is {self.time_headway:g} s"
                    if self.time_headway is not None else "")]
        lines += [f"{c.criterion} LMI (h = {c.h:g}, {c.method}): "
                  + ("n/a" if c.tau is None else f"{c.tau:.6g} s") + f" [{c.status}]"
                  for c in self.criteria]
        lines += [f"note: {n}" for n in self.notes]
        if self.extras is not None:
            lines += self.extras.summary_lines()
        return lines

    def to_control(self, scenario: Any = None, pade_order: int = 3) -> Any:
        """The platoon as python-control objects at this certificate's delay (the closed
        loop as a ``StateSpace``, the delay as a Padé approximant of ``pade_order``;
        :func:`platoonlab.stability._interchange.control_models`; ``scenario`` defaults to
        the one certified)."""
        from platoonlab.stability._interchange import certificate_models

        return certificate_models(self, scenario, pade_order)


def _custom_headway(scenario: Any) -> Callable[[float], Any] | None:
    """``h -> scenario`` with a custom law's ``headway_parameter`` h (and ``[spacing]
    headway`` with it when the two are equal), or None when the law names none."""
    c = scenario.controller
    name = c.headway_parameter
    if name is None:
        return None
    together = math.isclose(scenario.spacing_headway, c.values[name], rel_tol=1e-12)

    def with_headway(h: float) -> Any:
        keys: dict[str, Any] = {f"controller.parameters.{name}": h}
        if together:
            keys["spacing.headway"] = h
        return scenario.replace(**keys)

    return with_headway


def _headway_bound(scenario: Any, tau: float) -> HeadwayBound:
    """:func:`min_string_stable_headway`; a custom law's over its ``headway_parameter``."""
    if scenario.controller.kind != "custom":
        return min_string_stable_headway(scenario, tau)
    vary = _custom_headway(scenario)
    if vary is None:
        return HeadwayBound(None, "the law names no headway_parameter")
    return min_string_stable_headway(scenario, tau, with_headway=vary)


def _notes(scenario: Any, constant: bool) -> list[str]:
    notes = []
    if not constant:
        notes.append("time-varying delay: analysed as a constant delay at its maximum; the "
                     "margin and the string peak do not certify the time-varying delay")
    if scenario.actuator.limited:
        notes.append("actuator limits: a local (small-signal) result, valid while no limit is "
                     "active")
    if scenario.actuator.lag > 0:
        notes.append("the actuator lag of [actuator] is in the linear loop (its state η)")
    if scenario.nominal is not None:
        notes.append("model mismatch ([nominal]): the loop is linearised about the equilibrium "
                     "the wrong nominal model settles to")
    if scenario.communication is not None:
        notes.append("sampled communication: the margin and string peak are for a continuous "
                     "delay τ; \"sampled\" certifies the held packets' ages")
    if any(has_switching(scenario)):
        notes.append("switching topology or link failures: the margin above is the topology "
                     "at t = 0; \"modes\" has every mode the run visits")
    return notes


def certify_classic(scenario: Any, solver: str = "CLARABEL", *,
                    stages: Sequence[str] | None = None, budget: Budget | None = None,
                    run: Any = None) -> ClassicCertificate:
    """Certificates of a scenario whose followers run a classic controller.

    Parameters
    ----------
    scenario : Scenario
        ``[controller] kind`` one of ``acc``, ``path-cacc``, ``ploeg``, ``plexe-consensus``,
        ``flatbed``.
    solver : str
        SDP solver of the LMIs (time-varying delay, sampled links).
    stages : sequence of str, optional
        Which of ``"exact"``, ``"string"``, ``"lmi"`` to run (default all).
    budget : Budget, optional
        Time limit of the LMI stage.
    run : SimulationResult, optional
        A simulated run: the certificate says whether it saturated.

    Returns
    -------
    ClassicCertificate
    """
    from platoonlab.stability._extras import ScenarioExtras, feature_table, saturation_check
    from platoonlab.stability._loop_certificate import (
        component_criterion,
        loop_intervals,
        mode_margins,
        rate_bound,
    )

    chosen = tuple(STAGES if stages is None else stages)
    budget = budget or Budget(None)
    tau, h, constant, note = delay_bounds(scenario)
    loop = classic_loop(scenario)
    margin = classic_margin(loop)
    c = scenario.controller
    headway = getattr(c, "time_headway", None)
    if "string" in chosen:
        peak = string_peak(loop, tau)
        _verdict, _gain, why = where_stable(margin, peak.stable, peak.peak, tau)
        if why:
            peak = StringPeak(math.nan, math.nan, None, why)
        hb = (_headway_bound(scenario, tau) if margin.delay_free_stable
              else HeadwayBound(None, "unstable without delay"))
    else:
        peak = StringPeak(math.nan, math.nan, None, "string stage not run")
        hb = HeadwayBound(None, "string stage not run")
    rate = rate_bound(h, constant, bool(note))
    bounds: tuple[CriterionBound, ...] = ()
    if not constant:
        bounds = (component_criterion(loop, "jensen", rate, solver, budget)
                  if "lmi" in chosen and not budget.expired() else
                  CriterionBound("jensen", None, rate, "skipped",
                                 note=budget.note or "LMI stage not run"),)
    cov = Coverage(bool(tau < margin.tau) if constant else None, None, None,
                   tuple((b.criterion, b.covers(tau)) for b in bounds))
    sampled = None
    if scenario.communication is not None and "lmi" in chosen:
        from platoonlab.stability._sampled import certify_sampled

        sampled = certify_sampled(scenario, loop, solver, test=budget.wrap)
    modes = mode_margins(scenario, tau) if any(has_switching(scenario)) else ()
    intervals = (loop_intervals(None, loop, margin.tau, tau, 0.0, 0.0, 0.0)
                 if "exact" in chosen else None)
    saturation = saturation_check(scenario, run) if scenario.actuator.limited else None
    tv = next((b.covers(tau) for b in bounds if b.covers(tau) is not None), None)
    extras = ScenarioExtras(feature_table(scenario, "linearised", sampled, saturation, tv,
                                          "per-mode" if modes else None),
                            chosen, sampled, saturation, intervals, modes, "linearised",
                            (budget.note,) if budget.hit else ())
    from platoonlab.stability._interchange import remember_scenario

    return remember_scenario(ClassicCertificate(c.kind, margin, peak,
                                                None if headway is None else float(headway),
                                                hb, tau, h, constant, cov,
                                                tuple(_notes(scenario, constant)), bounds,
                                                extras), scenario)
