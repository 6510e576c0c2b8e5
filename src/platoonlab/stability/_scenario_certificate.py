"""Certificates for a :class:`~platoonlab.scenarios.Scenario` (what ``platoonlab certify`` runs).

One entry point for every controller kind, :func:`certify_scenario`:

* the seed's consensus law in the seed's linear model (exact feedback linearisation, no
  actuator lag, constant spacing): the factorised exact margin over the eigenvalues of H (at
  any size: closed-form spectra for the builders, :mod:`~platoonlab.stability._graph`),
  Theorems 1–2, the LMI criteria, the string transfer functions
  (:func:`~platoonlab.stability.certify_platoon`);
* the consensus law beyond it (actuator lag, a wrong nominal model, time headway): the loop
  read off the model's functions (:func:`~platoonlab.stability._linearised.linear_loop`), its
  exact margin from its decoupled components, its string peak, the time-varying LMIs per
  component (Theorems 1–2 are the seed's, for its model: not computed);
* a classic kind: :func:`~platoonlab.stability.certify_classic`;
* a custom law: :func:`~platoonlab.stability.certify_custom` (the same, on its probed gains).

Each adds (:class:`~platoonlab.stability._extras.ScenarioExtras`) the table of what is
certified for each feature of the scenario, the stable delay intervals, the sampled, lossy
links' certificate, the actuator limits as a local result and every switching mode.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from platoonlab._args import (
    got,
    require_bool,
    require_choice,
    require_int,
    require_names,
    require_real,
)
from platoonlab.errors import ArgumentError
from platoonlab.scenarios._load import require_scenario
from platoonlab.stability._certificate import (
    STAGES,
    TIME_VARYING_CRITERIA,
    Coverage,
    CriterionBound,
    PlatoonCertificate,
    certify_platoon,
    margin_text,
)
from platoonlab.stability._extras import ScenarioExtras, feature_table, saturation_check
from platoonlab.stability._interchange import remember_scenario
from platoonlab.stability._lmi import CRITERIA, check_solver
from platoonlab.stability._loop_certificate import (
    MAX_MODES,
    component_criterion,
    loop_intervals,
    mode_margins,
    rate_bound,
)
from platoonlab.stability._progress import Budget, Progress
from platoonlab.stability._scenario_delay import MAX_RATE_BOUND, delay_bounds, has_switching
from platoonlab.stability._scenario_model import (
    beyond_seed_loop,
    scenario_gains,
    seed_model_reason,
)
from platoonlab.stability._schedule import (
    ScheduledMode,
    mode_string,
    schedule_modes,
    smallest_mode,
)
from platoonlab.stability._string import STABLE_BUT_STRING_UNSTABLE, where_stable
from platoonlab.stability._switching import SwitchingCertificate, certify_switching

__all__ = ["ScenarioCertificate", "certify", "certify_scenario", "seed_model_reason"]

DEFAULT_TIME_LIMIT = 45.0
"""Seconds the LMI stage of ``certify`` may take by default (``--time-limit``)."""


@dataclass(frozen=True)
class ScenarioCertificate(PlatoonCertificate):
    """:class:`PlatoonCertificate` of the topology at t = 0 (over a ``[[topology.schedule]]``
    with the smallest margin of the schedule's topologies in its headline), plus the
    switching certificate.

    Attributes
    ----------
    switching : SwitchingCertificate or None
        Per-mode certificates, the common Lyapunov–Krasovskii test and the dwell-time bound
        when the scenario's topology switches (``topology.schedule``) or links fail at random
        (``topology.failures``); ``None`` for a fixed topology. It adds the key
        ``"switching"`` to :meth:`to_dict` (only when present; every other key is unchanged).
    extras : ScenarioExtras or None
        What is certified for each feature, the stable delay intervals, the sampled links,
        the actuator limits (keys ``"model"``, ``"stages"``, ``"loop"``,
        ``"stability_intervals"``, ``"sampled"``, ``"saturation"``).
    """

    switching: SwitchingCertificate | None = None
    extras: ScenarioExtras | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping: the :class:`PlatoonCertificate` keys, plus ``"switching"`` and
        the extras."""
        out = super().to_dict()
        if self.switching is not None:
            out["switching"] = self.switching.to_dict()
        if self.extras is not None:
            out.update(self.extras.to_dict())
        return out

    def summary_lines(self) -> list[str]:
        """Human-readable lines for the CLI."""
        lines = super().summary_lines()
        if self.switching is not None:
            lines += self.switching.summary_lines()
        if self.extras is not None:
            lines += self.extras.summary_lines()
        return lines

    def to_control(self, scenario: Any = None, pade_order: int = 3) -> Any:
        """The platoon as python-control objects at this certificate's delay: the closed
        loop (``StateSpace``) and Γ(s) (``TransferFunction``), the delay as a Padé
        approximant of ``pade_order`` (:func:`platoonlab.stability._interchange.control_models`;
        ``scenario`` defaults to the one certified)."""
        from platoonlab.stability._interchange import certificate_models

        return certificate_models(self, scenario, pade_order)


OPTIONS = ("r", "switching", "criterion", "failure_modes", "criteria", "stages", "time_limit",
           "run")
"""The keyword options of :func:`certify_scenario` (and of :func:`certify`)."""


def _time_limit(value: Any, function: str) -> float | None:
    """``time_limit`` as seconds > 0, or None for none (``inf`` too, as ``--time-limit inf``)."""
    if value is None or (isinstance(value, float | int) and not isinstance(value, bool)
                         and value == math.inf):
        return None
    return require_real(value, function, "time_limit", positive=True)


def _razumikhin(value: Any, function: str) -> float:
    """``r``, the Razumikhin factor of Theorem 1: finite and > 1."""
    r = require_real(value, function, "r")
    if not r > 1:
        raise ArgumentError(function, "r", f"must be > 1 (the Razumikhin factor of Theorem 1), "
                            f"got {r:g}")
    return r


def _run(value: Any, function: str) -> Any:
    """``run``: None or a :class:`~platoonlab.SimulationResult`."""
    from platoonlab.simulation._result import SimulationResult

    if value is not None and not isinstance(value, SimulationResult):
        raise ArgumentError(function, "run", f"must be a SimulationResult of the scenario or "
                            f"None, {got(value)}")
    return value


def check_options(function: str, options: dict[str, Any]) -> dict[str, Any]:
    """The options of :func:`certify_scenario` checked (each one given), before any work.

    Parameters
    ----------
    function : str
        The function named in an error (``"certify"``).
    options : dict
        Keyword options, any of :data:`OPTIONS`.

    Returns
    -------
    dict
        The same options, normalised (``criteria`` and ``stages`` as tuples, ``time_limit``
        ``inf`` as None).

    Raises
    ------
    ArgumentError
        For an unknown option or a value of the wrong type or out of range.
    """
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise ArgumentError(function, unknown[0], f"unknown option; expected some of "
                            f"{', '.join(OPTIONS)}")
    checks: dict[str, Any] = {
        "r": _razumikhin,
        "switching": lambda v, f: require_bool(v, f, "switching"),
        "criterion": lambda v, f: require_choice(v, f, "criterion", CRITERIA),
        "failure_modes": lambda v, f: require_int(v, f, "failure_modes", minimum=0,
                                                  maximum=MAX_MODES),
        "criteria": lambda v, f: None if v is None else require_names(v, f, "criteria",
                                                                      CRITERIA),
        "stages": lambda v, f: None if v is None else _stages(v, f),
        "time_limit": _time_limit,
        "run": _run,
    }
    return {name: checks[name](value, function) for name, value in options.items()}


def _stages(value: Any, function: str) -> tuple[str, ...]:
    """``stages``: distinct names of :data:`STAGES`, at least one."""
    stages = require_names(value, function, "stages", STAGES)
    if not stages:
        raise ArgumentError(function, "stages", f"must name at least one of {', '.join(STAGES)}"
                            " (None: all)")
    return stages


def _linearised_certificate(scenario: Any, loop: Any, tau: float, h: float, constant: bool,
                            rate: float, stages: tuple[str, ...], budget: Budget, solver: str,
                            criteria: Sequence[str] | None, stage: Any, reason: str
                            ) -> PlatoonCertificate:
    """The consensus law beyond the seed's model, from its linearised loop."""
    from platoonlab.stability._classic import string_peak
    from platoonlab.stability._classic_margin import classic_margin

    notes = [f"{reason}: the loop is read off the model's functions (linearised at "
             f"{scenario.leader.speed:g} m/s); the seed's Theorems 1-2 are for its own model "
             "and are not computed"]
    stage("exact delay margin (linearised loop)")
    margin = classic_margin(loop)
    string_ok = gain = None
    if "string" in stages:
        stage("string stability (linearised loop)")
        sp = string_peak(loop, tau)
        string_ok, gain, why = where_stable(margin, sp.stable,
                                            None if math.isnan(sp.peak) else sp.peak, tau)
        for text in (sp.note, why):
            if text:
                notes.append(f"string: {text}")
    names = list(dict.fromkeys(c for c in (criteria if criteria is not None else
                                           (() if constant else TIME_VARYING_CRITERIA[:1]))
                               if c != "theorem2"))
    bounds = []
    for name in names:
        if "lmi" not in stages or budget.expired():
            bounds.append(CriterionBound(name, None, rate, "skipped",
                                         note=budget.note or "LMI stage not run"))
            continue
        stage(f"{name} LMI (h = {rate:g}, per component)")
        bounds.append(component_criterion(loop, name, rate, solver, budget))
    cov = Coverage(bool(tau < margin.tau) if constant else None, None, None,
                   tuple((b.criterion, b.covers(tau)) for b in bounds))
    return PlatoonCertificate(
        delay_free_stable=margin.delay_free_stable, exact_margin=margin.tau,
        critical_frequency=margin.critical_frequency, critical_mode=None, theorem1_tau=None,
        theorem2_tau=None, theorem2_status=None, string_stable=string_ok,
        string_peak_gain=gain, solver=solver, tau=float(tau), h=float(h),
        constant=bool(constant), states=scenario.delay.states, covered=cov,
        notes=tuple(notes), criteria=tuple(bounds))


def certify_scenario(scenario: Any, solver: str = "CLARABEL", r: float = 2.0, *,
                     switching: bool = True, criterion: str = "jensen",
                     failure_modes: int = 2, criteria: Sequence[str] | None = None,
                     stages: Sequence[str] | None = None, time_limit: float | None = None,
                     run: Any = None) -> Any:
    """All certificates for the scenario's topology, gains and delay (module docstring).

    Parameters
    ----------
    scenario : Scenario, str or path
        Any ``[controller] kind``; a built-in name or TOML path is loaded as
        :func:`platoonlab.simulate` does; anything else raises
        :class:`~platoonlab.errors.ArgumentError`.
    solver : {"CLARABEL", "SCS", "MOSEK"}
        SDP solver for the LMIs, any case; another name (OSQP, HIGHS: cvxpy's solvers of no
        semidefinite program) or one not installed raises
        :class:`~platoonlab.errors.ArgumentError`.
    r : float
        Razumikhin factor of Theorem 1, finite and > 1 (the seed uses 2).
    switching : bool
        For a scenario whose topology switches or whose links fail, also run
        :func:`~platoonlab.stability.certify_switching` (result in ``switching``).
    criterion : str
        LMI of the common Lyapunov–Krasovskii test, one of
        :data:`~platoonlab.stability.CRITERIA` (see ``certify_switching``).
    failure_modes : int
        Worst single-link failures certified for random link failures: 0 to
        :data:`~platoonlab.stability._loop_certificate.MAX_MODES` (32).
    criteria : sequence of str, optional
        Further LMI criteria bounding the delay at the scenario's rate bound (see
        :func:`~platoonlab.stability.certify_platoon`; default: time-varying Jensen and
        Wirtinger for a time-varying delay, none for a constant one). A list of distinct names
        of :data:`~platoonlab.stability.CRITERIA` (not a bare string); an empty one: none.
    stages : sequence of str, optional
        Which of ``"exact"``, ``"string"``, ``"lmi"`` to run (default all; ``certify
        --criteria exact,string`` leaves the LMIs out): a list of at least one, each once.
    time_limit : float, optional
        Seconds the LMI stage may take, > 0 (default none; ``inf``: none); past it no new LMI
        is solved and every bound is the largest delay verified before (``certify
        --time-limit``).
    run : SimulationResult, optional
        A simulated run of the scenario: the certificate then says whether it saturated.

    The stages are logged on the ``platoonlab.stability`` logger, at INFO once the work has
    taken more than a few seconds (:class:`~platoonlab.stability._progress.Progress`).

    Returns
    -------
    ScenarioCertificate or ClassicCertificate
        The certificate of the topology at t = 0 with the switching certificate and the
        extras attached; a classic kind's :class:`~platoonlab.stability.ClassicCertificate`
        (a custom law's :class:`~platoonlab.stability.CustomCertificate`).

    Raises
    ------
    ArgumentError
        Before any work, for an argument of the wrong type or out of range
        (:func:`check_options`).
    """
    scenario = require_scenario(scenario, "certify_scenario")
    solver = check_solver(solver, "certify_scenario")
    checked = check_options("certify_scenario", {
        "r": r, "switching": switching, "criterion": criterion, "failure_modes": failure_modes,
        "criteria": criteria, "stages": stages, "time_limit": time_limit, "run": run})
    r, criteria = checked["r"], checked["criteria"]
    chosen = STAGES if checked["stages"] is None else checked["stages"]
    budget = Budget(checked["time_limit"])
    if scenario.controller.kind == "custom":
        from platoonlab.stability._custom import certify_custom

        return certify_custom(scenario, solver=solver, stages=chosen, budget=budget, run=run)
    if scenario.controller.kind != "consensus":
        from platoonlab.stability._classic import certify_classic

        return certify_classic(scenario, solver=solver, stages=chosen, budget=budget, run=run)
    from platoonlab.stability._graph import platoon_graph
    from platoonlab.stability._linearised import LINEARISED_MAX_FOLLOWERS, linear_loop

    progress = Progress(f"certify {scenario.name}")
    tau, h, constant, note = delay_bounds(scenario)
    jumps = bool(note)
    rate = rate_bound(h, constant, jumps)
    kx, kv, ka = scenario_gains(scenario)
    reason = seed_model_reason(scenario)
    n = scenario.n_followers
    small = n <= LINEARISED_MAX_FOLLOWERS
    loop = beyond_seed_loop(scenario, "certify")
    extra_notes: list[str] = []
    if reason is not None:
        cert = _linearised_certificate(scenario, loop, tau, h, constant, rate, chosen, budget,
                                       solver, criteria, progress, reason)
        graph = None
        method = "linearised"
    else:
        graph = platoon_graph(scenario)
        progress("platoon graph ready")
        cert = certify_platoon(graph, kx=kx, kv=kv, ka=ka, tau=tau, h=rate if jumps else
                               min(h, MAX_RATE_BOUND), constant=constant,
                               states=scenario.delay.states, r=r, solver=solver,
                               criteria=criteria, progress=progress, stages=chosen,
                               budget=budget)
        method = "seed"
        if note:
            cert = replace(cert, covered=replace(cert.covered, theorem2=False),
                           notes=(*cert.notes, note, "the LMI criteria are run with τ̇ <= 1: "
                                  "their functional does not involve τ(t), so a delay that "
                                  "jumps within [0, τ_max] is covered"))
    cert = _beyond_the_model(scenario, cert)
    scheduled = (schedule_modes(scenario, loop) if has_switching(scenario)[0]
                 and "exact" in chosen else ())
    if scheduled:
        cert = _over_the_schedule(scenario, cert, scheduled, tau, constant, "string" in chosen)
    sw = None
    modes: tuple[Any, ...] = ()
    if switching and any(has_switching(scenario)) and reason is not None:
        progress("every topology mode (linearised loop)")
        modes = mode_margins(scenario, tau)
    elif switching and any(has_switching(scenario)):
        if "lmi" in chosen and not budget.expired():
            sw = certify_switching(scenario, solver=solver, criterion=criterion,
                                   failure_modes=failure_modes, r=r,
                                   base=cert if reason is None else None, progress=progress)
        else:
            extra_notes.append("switching certificate not computed (LMI stage not run or "
                               "time limit reached)")
    sampled = None
    if scenario.communication is not None and "lmi" in chosen:
        if small:
            from platoonlab.stability._sampled import certify_sampled

            progress("sampled, lossy links (per-link small gain, common delay)")
            loop = loop if loop is not None else linear_loop(scenario)
            sampled = certify_sampled(scenario, loop, solver, test=budget.wrap)
        else:
            extra_notes.append(f"sampled links: certified for at most "
                               f"{LINEARISED_MAX_FOLLOWERS} followers")
    intervals = None
    states = scenario.delay.states
    if "exact" in chosen and (states == "all" or loop is not None
                              or n <= RECEIVED_INTERVALS_MAX_N):
        progress("stable delay intervals")
        intervals = (_schedule_intervals(scheduled, cert.exact_margin, tau, kx, kv, ka, states)
                     if scheduled else loop_intervals(graph, loop, cert.exact_margin, tau, kx,
                                                      kv, ka, states))
    saturation = saturation_check(scenario, run) if scenario.actuator.limited else None
    tv = next((b.covers(tau) for b in cert.criteria if b.covers(tau) is not None), None)
    extras = ScenarioExtras(
        feature_table(scenario, method, sampled, saturation, tv,
                      sw.guarantee if sw is not None else ("per-mode" if modes else None)),
        chosen, sampled, saturation, intervals, modes, method, tuple(extra_notes))
    progress("done")
    fields = {k: getattr(cert, k) for k in PlatoonCertificate.__dataclass_fields__}
    return remember_scenario(ScenarioCertificate(**fields, switching=sw, extras=extras),
                             scenario)


RECEIVED_INTERVALS_MAX_N = 16
"""Largest platoon whose stable delay intervals are computed with only the received states
delayed (the general delay system of 3n states, not factorised over the modes: its crossing
search grows quickly with n)."""


def _over_the_schedule(scenario: Any, cert: PlatoonCertificate,
                       modes: tuple[ScheduledMode, ...], tau: float, constant: bool,
                       string: bool) -> PlatoonCertificate:
    """The certificate of the topology at t = 0 with the schedule in its headline: the
    smallest margin of its topologies (:mod:`~platoonlab.stability._schedule`) and what it
    covers; with ``string``, the largest string peak of its topologies at ``tau`` (s) and
    their verdict (withdrawn where a topology is not stable at ``tau``)."""
    worst = smallest_mode(modes)
    notes = list(cert.notes)
    m = worst.margin
    if worst.start > 0.0:
        alone = margin_text(cert.exact_margin, cert.critical_frequency, cert.delay_free_stable)
        notes.append(f"exact margin: the smallest over the {len(modes)} topologies of the "
                     f"schedule, that of {worst.kind} from t = {worst.start:g} s (the topology "
                     f"at t = 0 alone: {alone})")
        cert = replace(cert, exact_margin=m.tau, critical_frequency=m.critical_frequency,
                       critical_mode=None,
                       delay_free_stable=all(mode.margin.delay_free_stable for mode in modes),
                       covered=replace(cert.covered, exact_margin=bool(tau < m.tau)
                                       if constant and not math.isnan(m.tau) else None))
    string_ok, gain = cert.string_stable, cert.string_peak_gain
    if string and string_ok is not None and gain is not None:
        verdicts = [(cert.string_stable, gain, modes[0].kind)]
        verdicts += [(*mode_string(scenario, mode, tau), mode.kind) for mode in modes[1:]]
        if all(v is not None for v, _peak, _kind in verdicts):
            peak, kind = max((p, k) for _v, p, k in verdicts)
            string_ok, gain = all(bool(v) for v, _p, _k in verdicts), peak
            notes.append(f"string stability: over the {len(modes)} topologies of the schedule "
                         f"(largest peak {peak:.6g}, {kind})")
        else:
            string_ok = gain = None
            notes.append("string stability: n/a (a topology of the schedule is not of "
                         "predecessor type)")
    string_ok, gain, why = where_stable(m, string_ok, gain, tau)
    if why:
        notes.append(f"string stability: {why} in {worst.kind}")
    if string_ok is None:  # (that the topology at t = 0 is string unstable is moot)
        notes = [n for n in notes if n != STABLE_BUT_STRING_UNSTABLE]
    return replace(cert, string_stable=string_ok, string_peak_gain=gain, notes=tuple(notes))


def _schedule_intervals(modes: tuple[ScheduledMode, ...], margin: float, tau: float,
                        kx: float, kv: float, ka: float, states: str) -> Any:
    """The constant delays stable in every topology of the schedule (None if one topology's
    intervals are not computed)."""
    from platoonlab.stability._intervals import intersect

    parts = [loop_intervals(m.graph, m.loop, margin, tau, kx, kv, ka, states) for m in modes]
    return None if any(p is None for p in parts) else intersect(parts)


def _beyond_the_model(scenario: Any, cert: PlatoonCertificate) -> PlatoonCertificate:
    """Notes on the parts of the scenario outside the linear, continuous loop."""
    notes = list(cert.notes)
    cov = cert.covered
    if scenario.actuator.limited:
        notes.append("actuator limits: the certificates hold while no limit is active "
                     "(local result); a saturated run can still diverge or collide")
    comm = scenario.communication
    if comm is not None:
        notes.append(f"sampled communication (period {comm.period:g} s, mean loss "
                     f"{comm.loss.mean_loss:g}): the margins are for a continuous delay τ; "
                     "\"sampled\" certifies the held packets' ages")
        if comm.compensate:
            notes.append("compensation (extrapolating packets) changes the loop: the "
                         "certificates do not apply")
            cov = cov.void()
    if scenario.leader.profile is not None:
        notes.append("the leader's manoeuvre is an input: it does not change stability")
    if cov == cert.covered and notes == list(cert.notes):
        return cert
    return replace(cert, covered=cov, notes=tuple(notes))


def certify(scenario: Any, solver: str = "CLARABEL", **options: Any) -> Any:
    """The certificate of a scenario, whatever its controller: :func:`certify_scenario`
    (a custom law: :func:`~platoonlab.stability.certify_custom`).

    Parameters
    ----------
    scenario : Scenario
    solver : str
        SDP solver of the LMI criteria.
    **options
        Passed to :func:`certify_scenario` (``criteria``, ``criterion``, ``stages``,
        ``time_limit``, ...); a classic law's certificate takes ``stages``, ``time_limit``
        and ``run``.

    Returns
    -------
    ScenarioCertificate or ClassicCertificate
        Both give ``to_dict()`` (the ``certify --json`` object) and ``summary_lines()``.

    Raises
    ------
    ArgumentError
        ``scenario`` is not a scenario, ``solver`` is not an installed SDP solver (CLARABEL,
        SCS, MOSEK: :func:`~platoonlab.stability._lmi.check_solver`), an option is unknown or
        its value wrong (:func:`check_options`), or ``options`` (the
        consensus law's LMI criteria) are given for a classic controller, whose certificate
        has none: they would be ignored.
    """
    scenario = require_scenario(scenario, "certify")
    solver = check_solver(solver, "certify")
    options = check_options("certify", options)
    if scenario.controller.kind != "consensus":
        criteria = sorted(k for k in ("criteria", "criterion") if options.get(k) is not None)
        if criteria:  # the consensus law's LMI criteria: they would be ignored
            raise ArgumentError("certify", criteria[0], "the LMI criteria certify the consensus "
                                f"law; controller.kind = {scenario.controller.kind!r} is "
                                "certified by its exact margin and string stability only")
        options = {k: v for k, v in options.items() if k in ("stages", "time_limit", "run")}
    return certify_scenario(scenario, solver=solver, **options)

