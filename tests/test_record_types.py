"""One compiled integrator per model class: every scenario's model record has the same numba
type as every other of its class (arrays float64/int64, writable, C-contiguous), and so do the
integrator's other arguments. numba compiles :func:`~platoonlab.simulation._integrator.advance`
once per distinct argument type, which takes minutes on a cold cache: a read-only table (a
:class:`~platoonlab.delays.TableDelay`'s) gave a second type and a second compile of each model.
Only types are compared here (``numba.typeof``); nothing is compiled."""

from __future__ import annotations

from collections.abc import Callable

import numba
import numpy as np

import platoonlab
from platoonlab.controllers import CLASSIC_CONTROLLERS
from platoonlab.simulation import compile_problem
from platoonlab.simulation._linear import linear_model
from platoonlab.simulation._problem import Problem
from platoonlab.simulation._simulate import output_times

DELAYS = {
    "constant": {"delay.kind": "constant", "delay.value": 0.05},
    "sine": {"delay.kind": "sine", "delay.amplitude": 0.085},
    "sawtooth": {"delay.kind": "sawtooth", "delay.amplitude": 0.06, "delay.period": 0.7},
    "random": {"delay.kind": "random", "delay.low": 0.01, "delay.high": 0.08,
               "delay.interval": 0.4, "delay.seed": 7},
    "table": {"delay.kind": "table", "delay.times": [0.0, 1.0, 2.5],
              "delay.values": [0.02, 0.09, 0.04]},
}
PROFILES = {
    "step": {"leader.profile.time": 5.0, "leader.profile.speed": 15.0},
    "ramp": {"leader.profile.start": 5.0, "leader.profile.end": 8.0,
             "leader.profile.speed": 15.0},
    "table": {"leader.profile.times": [0.0, 5.0, 5.0, 9.0],
              "leader.profile.speeds": [20.0, 20.0, 15.0, 18.0]},
}


def _variants() -> dict[str, platoonlab.Scenario]:
    """Every built-in, every delay form in both delayed-state modes, leader manoeuvres,
    actuators, sampled communication, spacing, topology schedules and every classic law."""
    seed = platoonlab.load_scenario("paper-varying")
    braking = platoonlab.load_scenario("emergency-braking")
    out = {name: platoonlab.load_scenario(name) for name in platoonlab.builtin_names()}
    for kind, keys in DELAYS.items():
        for states in ("all", "received"):
            out[f"{kind}/{states}"] = seed.replace(**keys, **{"delay.states": states})
    for kind, keys in PROFILES.items():
        out[f"profile {kind}"] = braking.replace(**{"leader.profile.kind": kind, **keys})
    out["lag"] = seed.replace(**{"actuator.lag": 0.3})
    out["sampled, own delayed"] = seed.replace(**{"communication.period": 0.05,
                                                 "delay.states": "all"})
    out["headway"] = seed.replace(**{"spacing.headway": 0.6})
    out["schedule"] = seed.replace(**{"topology.schedule": [{"time": 5.0,
                                                             "kind": "predecessor"}]})
    out["mismatch"] = seed.replace(**{"vehicle.grade": 0.02, "nominal.mass": 1600.0})
    out["7 followers"] = seed.replace(**{"followers.count": 7})
    for kind in sorted(CLASSIC_CONTROLLERS):
        sc = seed.replace(**{"controller.kind": kind})
        if kind == "plexe-consensus":
            sc = sc.replace(**{"topology.kind": "bidirectional-leader"})
        out[kind] = sc
        out[f"{kind} sampled"] = sc.replace(**{"communication.period": 0.1})
    return out


def _history(theta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A user history of the seed platoon (positions, speeds, engine forces at θ <= 0)."""
    return (np.array([70.0, 50.0, 30.0, 10.0, 0.0]) + 20.0 * theta, np.full(5, 20.0),
            np.zeros(5))


def _add_runs(add: Callable[[str, object, str], None], problem: Problem, name: str,
              t_out: np.ndarray) -> None:
    """The integrator's run state (``Run``) of both models, with and without standstill, also
    for a single sample: the loop is compiled once for all of them (its outputs are in Fortran
    order, and an array of one row or column would be typed C-contiguous)."""
    from platoonlab.model import WORKSPACE_ROWS, initial_modes
    from platoonlab.simulation._integrator import new_run

    for model, inputs in ((problem.model, True), (linear_model(problem), False)):
        for standstill in (False, True):
            modes = initial_modes(model, standstill)
            for times in (t_out, t_out[:1]):
                add("Run", new_run(model, times, modes, WORKSPACE_ROWS, inputs),
                    f"{name} ({type(model).__name__}, standstill {standstill}, "
                    f"{times.size} samples)")


def test_every_scenario_gives_one_record_type_per_model() -> None:
    types: dict[str, dict[str, list[str]]] = {}

    def add(what: str, value: object, name: str) -> None:
        types.setdefault(what, {}).setdefault(str(numba.typeof(value)), []).append(name)

    for name, sc in _variants().items():
        problem = compile_problem(sc)
        add("NonlinearPlatoon", problem.model, name)
        add("LinearPlatoon", linear_model(problem), name)
        _add_runs(add, problem, name, output_times(sc.duration, sc.solver.output_step))
        add("breakpoints", problem.breakpoints, name)
        add("output times", output_times(sc.duration, sc.solver.output_step), name)
        s = sc.solver
        add("tolerances", (s.rtol, s.atol, s.initial_step, s.max_step), name)
    given = compile_problem(platoonlab.load_scenario("paper-varying").replace(
        **{"delay.kind": "table", "delay.times": [0.0, 1.0], "delay.values": [0.2, 0.1]}),
        history=_history)
    add("NonlinearPlatoon", given.model, "user history")
    for what, by_type in types.items():
        assert len(by_type) == 1, (what, list(by_type.values()))
