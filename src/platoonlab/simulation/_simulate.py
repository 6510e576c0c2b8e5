"""The entry point :func:`simulate`."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from platoonlab._args import require_real
from platoonlab.errors import ArgumentError
from platoonlab.scenarios import Scenario
from platoonlab.scenarios._load import require_scenario
from platoonlab.scenarios._tables.solver import _output_step_reason
from platoonlab.simulation._custom import check_no_nan, law_compile_error
from platoonlab.simulation._fallback import with_fallback_events
from platoonlab.simulation._linear import (
    LINEAR_METHOD,
    NONLINEAR_METHOD,
    linear_model,
    linear_reason,
)
from platoonlab.simulation._problem import MAX_STEPS, Problem, compile_problem
from platoonlab.simulation._result import SimulationResult, SolverStats
from platoonlab.simulation._status import KernelRun, classify

log = logging.getLogger("platoonlab")

METHODS = ("dopri5", "dopri5-nonlinear", "reference")
"""Values of ``solver.method`` and of :func:`simulate`'s ``method``."""


def output_times(duration: float, step: float) -> np.ndarray:
    """Sample times 0, step, 2·step, …, duration (s); the last one is ``duration``."""
    count = int(np.floor(duration / step + 1e-9))
    t = np.arange(count + 1) * step
    if duration - t[-1] > 1e-9 * max(1.0, duration):
        t = np.append(t, duration)
    else:
        t[-1] = duration
    return t


def loop_plan(problem: Problem, model: Any, t_out: np.ndarray,
              thresholds: tuple[float, float]) -> Any:
    """The integrator's :class:`~platoonlab.simulation._integrator.LoopPlan` of ``problem``
    on ``model`` (its nonlinear or its linear model), sampled at ``t_out`` (s), with the
    blow-up ``thresholds`` (m, m/s)."""
    from platoonlab.simulation._integrator import LoopPlan

    sc = problem.scenario
    s = sc.solver
    law = model.law
    return LoopPlan(model.n, float(sc.duration), s.rtol, s.atol, s.initial_step, s.max_step,
                    problem.breakpoints, t_out, float(thresholds[0]), float(thresholds[1]),
                    MAX_STEPS, model.delay, model.history, model.packets, law.offset,
                    float(law.headway), int(law.state_offset))


def _run_dopri5(problem: Problem, t_out: np.ndarray, linear: bool) -> SimulationResult:
    """Integrate ``problem`` with the compiled integrator, on the linear closed loop's model
    if ``linear``, else on the nonlinear vehicle model; the status is decided by
    :func:`~platoonlab.simulation._status.classify`."""
    from platoonlab.model import initial_modes
    from platoonlab.simulation._integrator import integrate

    sc = problem.scenario
    s = sc.solver
    model = linear_model(problem) if linear else problem.model
    modes = initial_modes(model, sc.actuator.standstill)

    def run(thresholds: tuple[float, float]) -> KernelRun:
        parts = compiled_parts(problem, model, t_out, modes)
        out = integrate(parts, loop_plan(problem, model, t_out, thresholds))
        if problem.law is not None:
            check_no_nan(sc, parts.run.scratch.workspace, out.t_stop)
        filled = out.filled
        saturated = None if linear else out.saturated[:filled] > 0.5
        stats = SolverStats(LINEAR_METHOD if linear else NONLINEAR_METHOD, out.n_steps,
                            out.n_rejected, out.n_iterations, int(problem.breakpoints.size),
                            s.rtol, s.atol, out.n_event_retakes)
        stopped = out.stopped[:filled] > 0.5 if out.stopped.shape[1] else None
        return KernelRun(t_out[:filled], out.states[:filled], out.commands[:filled],
                         out.inputs[:filled], out.status, out.t_stop, stats, saturated, stopped,
                         out.switches, linear)

    return classify(problem, run)


def compiled_parts(problem: Problem, model: Any, t_out: np.ndarray, modes: Any) -> Any:
    """The compiled parts of a run of ``model`` (:func:`~platoonlab.simulation._parts.prepare_run`
    with the problem's law); a custom law numba cannot compile is a one-line input error."""
    from platoonlab.simulation._parts import prepare_run

    if problem.law is None:
        return prepare_run(model, t_out, modes)
    try:
        return prepare_run(model, t_out, modes, law=problem.law)
    except Exception as exc:  # numba's errors: the user's law does not compile
        from numba import typeof

        from platoonlab.model._laws import law_parts

        record = typeof(law_parts(model, problem.law).parameters[0])
        raise law_compile_error(problem.scenario, exc, record) from None


def compile_law(scenario: Scenario) -> None:
    """Compile (or load from numba's cache) the scenario's custom law now, so that a law numba
    cannot compile is reported once, before a sweep starts its workers (which then load the
    compiled law from the cache). Nothing to do for a built-in law."""
    if scenario.controller.kind != "custom":
        return
    from platoonlab.model import initial_modes

    problem = compile_problem(scenario)
    model = linear_model(problem) if uses_linear_kernel(problem) else problem.model
    compiled_parts(problem, model, np.zeros(1), initial_modes(model, False))


def _run_reference(problem: Problem, t_out: np.ndarray) -> SimulationResult:
    from platoonlab.simulation._reference import ReferenceRK4

    solver = ReferenceRK4(problem)
    result = solver.run(t_out)
    if problem.law is not None:
        check_no_nan(problem.scenario, getattr(solver.fun, "workspace"),  # noqa: B009
                     float(result.time[-1]))
    return result


def simulate(scenario: Scenario | str | Path, *, method: str | None = None,
             history: Any = None, output_step: float | None = None) -> SimulationResult:
    """Simulate a platoon scenario.

    Parameters
    ----------
    scenario : Scenario, str or path
        A :class:`Scenario` (from :func:`platoonlab.load_scenario`, or built in Python), or
        what the CLI accepts: a built-in scenario's name or the path of a TOML file, loaded
        with :func:`platoonlab.load_scenario`.
    method : {"dopri5", "dopri5-nonlinear", "reference"}, optional
        Overrides ``scenario.solver.method``. ``"dopri5"``: compiled adaptive Dormand–Prince
        5(4) DDE integrator (order 5); when the feedback linearisation is exact (see
        :func:`~platoonlab.simulation.linear_reason`) it runs the kernel of the linear closed
        loop in (x, v, a), otherwise the kernel of the nonlinear model.
        ``"dopri5-nonlinear"``: the nonlinear model's kernel always (the same method, for
        cross-checks). ``"reference"``: slow, readable fixed-step RK4 with cubic Hermite
        history (order 4), for cross-checking. ``result.stats.method`` names the kernel that
        ran.
    history : callable, optional
        ``history(theta) -> (positions, speeds, engine_forces)`` for θ < 0, arrays over the
        leader and followers. Default: constant initial history (the leader held at its
        initial position, or extrapolated at its speed if ``[history] leader =
        "extrapolate"``).
    output_step : float, optional
        Sample spacing of the result, s (default ``scenario.solver.output_step``).

    Returns
    -------
    SimulationResult
        Arrays of shape (time, vehicle), vehicle 0 the leader; status, events and metrics.

    References
    ----------
    .. [1] P. Yang, Y. Tang, M. Yan, X. Zhu, "Consensus based control algorithm for nonlinear
       vehicle platoons in the presence of time delay", Int. J. Control Autom. Syst. 17 (2019).
    """
    scenario = require_scenario(scenario, "simulate")
    output_step = check_options("simulate", method, output_step)
    check_step_fits("simulate", scenario, output_step)
    if scenario.traffic.active:
        log.warning("%s: [traffic] is run by 'platoonlab sumo' only; simulate runs the platoon "
                    "alone (no traffic, no cut-ins)", scenario.source)
    problem = compile_problem(scenario, history=history, output_step=output_step,
                              function="simulate")
    t_out = output_times(scenario.duration, output_step or scenario.solver.output_step)
    return run_compiled(problem, t_out, method)


def check_options(function: str, method: Any, output_step: Any) -> float | None:
    """Refuse a ``method`` or an ``output_step`` (s, > 0) of the wrong type or value, naming
    the argument; returns ``output_step`` as a float (``None`` if not given)."""
    if method is not None and method not in METHODS:
        raise ArgumentError(function, "method", f"must be one of {', '.join(METHODS)}, got "
                                                f"{method!r}"[:200])
    if output_step is None:
        return None
    return require_real(output_step, function, "output_step", positive=True)


def check_step_fits(function: str, scenario: Scenario, output_step: float | None,
                    which: str = "") -> None:
    """Refuse an ``output_step`` (s) longer than the scenario's duration, as ``[solver]``
    refuses its own ``output_step``; ``which`` names the scenario in a batch
    (``"scenarios[2]"``).

    Raises
    ------
    ArgumentError
        Naming ``function`` and ``output_step``.
    """
    if output_step is None or output_step <= scenario.duration:
        return
    reason = _output_step_reason(scenario.duration) + (f" of {which}" if which else "")
    raise ArgumentError(function, "output_step", f"{reason}, got {output_step:g}")


def uses_linear_kernel(problem: Problem, method: str | None = None) -> bool:
    """Whether ``method`` (default: the scenario's) runs ``problem`` on the linear closed loop's
    kernel: ``"dopri5"`` and an exact feedback linearisation."""
    return (method or problem.scenario.solver.method) == "dopri5" and linear_reason(problem) is None


def run_compiled(problem: Problem, t_out: np.ndarray, method: str | None = None
                 ) -> SimulationResult:
    """Integrate a compiled problem with ``method`` (default: the scenario's solver method)."""
    chosen = method or problem.scenario.solver.method
    if chosen in ("dopri5", "dopri5-nonlinear"):
        result = _run_dopri5(problem, t_out, uses_linear_kernel(problem, chosen))
    elif chosen == "reference":
        result = _run_reference(problem, t_out)
    else:
        raise ValueError(f"simulate: unknown method {chosen!r} ({', '.join(METHODS)})")
    return with_fallback_events(problem, result)
