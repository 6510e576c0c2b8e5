r"""Drive the seed's nonlinear vehicles with a desired-acceleration baseline controller.

A baseline (:mod:`platoonlab.controllers._baselines`) outputs a desired acceleration
:math:`a_{des,i}`. The throttle is the static inversion of the nominal model,

.. math::

    \alpha_i = \hat m\,\big(a_{des,i} + \widehat{\mathrm{res}}(v_i)\big),

so with nominal = true parameters eq. (8) becomes
:math:`\mu\dot\xi = -\xi + a_{des} + \mathrm{res}(v)`: the engine force follows
:math:`a_{des} + \mathrm{res}(v)` through a first-order lag of time constant μ(v), and the
acceleration :math:`a = \xi - \mathrm{res}(v)` is a first-order lag of :math:`a_{des}` up to the
small term :math:`-\mathrm{res}'(v)\,a`. The engine lag thus plays the role of the actuator
lag these controllers were designed for (Plexe's default lag is 0.5 s; the seed's μ is 0.1 s).

The leader is driven exactly as in :class:`~platoonlab.simulation.ReferenceRK4` (its jerk
profile through eq. 10). Communication delay: everything a follower *receives* is read from
the history at :math:`t - \tau(t)`; its own measurements (radar gap and relative speed, own
speed and acceleration, own controller state) are current — whatever ``[delay] states`` says.

The integrator is :class:`~platoonlab.simulation.ReferenceRK4` (fixed-step RK4, cubic Hermite
history, landing on breakpoints) with the right-hand side replaced; for Ploeg's controller the
state vector is extended by the followers' controller states :math:`u_i`.

Output: the returned :class:`~platoonlab.simulation.SimulationResult` is built by the shared
``finalize``. Its ``command`` holds, for followers, the **desired acceleration** a_des (m/s²),
not a jerk; column 0 is the leader's jerk as usual.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from platoonlab import model
from platoonlab.controllers._baselines import BaselineController, Signals
from platoonlab.scenarios import Scenario, require_seed_model
from platoonlab.simulation._problem import Problem, compile_problem
from platoonlab.simulation._reference import ReferenceRK4
from platoonlab.simulation._result import SimulationResult
from platoonlab.simulation._simulate import output_times
from platoonlab.vehicles import throttle_for_jerk
from platoonlab.vehicles._model import stack

FloatArray = npt.NDArray[np.float64]

__all__ = ["BaselineSolver", "simulate_baseline"]


class _Params:
    """The vehicles' parameters (true or nominal) with the model's functions over all of them."""

    def __init__(self, vehicles: tuple) -> None:  # type: ignore[type-arg]
        self.arrays = stack(vehicles)
        self.mass = self.arrays.mass
        self.index = np.arange(len(vehicles))

    def resistance(self, v: FloatArray) -> FloatArray:
        return np.asarray(model.resistance(self.arrays, self.index, v))

    def engine_rate(self, v: FloatArray, xi: FloatArray, alpha: FloatArray) -> FloatArray:
        return np.array([model.engine_rate(self.arrays, j, v[j], xi[j], alpha[j])
                         for j in range(self.index.size)])


class BaselineSolver(ReferenceRK4):
    """:class:`ReferenceRK4` with the right-hand side of a desired-acceleration baseline.

    Parameters
    ----------
    problem : Problem
        The compiled scenario (vehicles, offsets, delay, leader profile, breakpoints).
    controller : BaselineController
    step : float
        Fixed step, s.
    """

    name = "baseline-rk4"

    def __init__(self, problem: Problem, controller: BaselineController,
                 step: float | None = None) -> None:
        super().__init__(problem, step)
        self.controller = controller
        n = self.n
        self.n_ctrl = n - 1 if controller.has_state else 0
        self.true = _Params(problem.vehicles)
        self.nom = _Params(problem.nominal)
        self.lengths = np.array([p.length for p in problem.vehicles])
        self.spacing_gap = float(problem.scenario.spacing_gap)
        y0 = problem.y0
        # Ploeg's u_i starts at the follower's initial acceleration (0 from rest or cruise)
        self.ctrl0 = np.array(y0[2 * n + 1:3 * n] - self.true.resistance(y0[n:2 * n])[1:]) \
            if self.n_ctrl else np.zeros(0)
        self.y = self.initial_state()

    # the stored history must carry the controller states too
    def initial_history(self, theta: float) -> FloatArray:
        base = super().initial_history(theta)
        return np.concatenate([base[:3 * self.n], self.ctrl0])

    def initial_state(self) -> FloatArray:
        return np.concatenate([self.problem.y0, self.ctrl0])

    def signals(self, y: FloatArray) -> Signals:
        """Positions, speeds, accelerations and controller states of a state vector."""
        n = self.n
        v = y[n:2 * n]
        acc = y[2 * n:3 * n] - self.true.resistance(v)
        ctrl = np.empty(n)
        ctrl[0] = acc[0]
        ctrl[1:] = y[3 * n:] if self.n_ctrl else 0.0
        return Signals(y[:n], v, acc, ctrl)

    def commands(self, t: float, y: FloatArray, left: bool = False) -> tuple[FloatArray, ...]:
        """Accelerations (m/s²), commands (leader jerk, followers' a_des) and throttles (N)."""
        full, _ = self._evaluate(t, y, left)
        return full

    def _evaluate(self, t: float, y: FloatArray, left: bool
                  ) -> tuple[tuple[FloatArray, FloatArray, FloatArray], FloatArray]:
        p = self.problem
        n = self.n
        tau = self.delay.left_limit(t) if left else float(self.delay.value(t))
        own = self.signals(y)
        rx = self.signals(self.state_at(t - tau)) if tau > 0.0 else own
        c = self.controller
        a_des = c.desired_acceleration(own, rx, self.lengths, self.spacing_gap, tau)
        jerk0 = self.leader_jerk(t)
        v = own.speed
        alpha = np.empty(n)
        res_nom = self.nom.resistance(v)
        # leader: eq. (10) under its nominal model, as in ReferenceRK4
        alpha[0] = float(throttle_for_jerk(p.nominal[0], v[0], own.acceleration[0], jerk0))
        alpha[1:] = self.nom.mass[1:] * (a_des + res_nom[1:])
        cmd = np.concatenate([[jerk0], a_des])
        dctrl = (c.state_rate(own, rx, self.lengths, self.spacing_gap)
                 if self.n_ctrl else np.zeros(0))
        return (own.acceleration, cmd, alpha), dctrl

    def rhs(self, t: float, y: FloatArray, left: bool = False) -> FloatArray:
        """dy/dt: eq. (8) driven by the inverted desired acceleration, plus controller states."""
        n = self.n
        (acc, _cmd, alpha), dctrl = self._evaluate(t, y, left)
        v = y[n:2 * n]
        dxi = self.true.engine_rate(v, y[2 * n:3 * n], alpha)
        return np.concatenate([v, acc, dxi, dctrl])

    def saturation_flags(self, t: float, y: FloatArray, left: bool = False) -> npt.NDArray[np.bool_]:
        """No actuator limits apply to the baselines (:func:`require_seed_model`)."""
        return np.zeros(self.n, dtype=bool)


def simulate_baseline(scenario: Scenario, controller: BaselineController, step: float = 1e-3,
                      *, output_step: float | None = None) -> SimulationResult:
    """Simulate ``scenario``'s vehicles, delay and leader under a baseline controller.

    Parameters
    ----------
    scenario : Scenario
        Vehicles, initial states, leader profile, spacing gap R and delay τ(t) are used; the
        scenario's own controller, topology and ``[delay] states`` are ignored (each baseline
        defines its information flow; received data are delayed, own measurements are not).
    controller : BaselineController
        :class:`~platoonlab.controllers._baselines.PathCACC`, ``PloegCACC`` or
        ``PlexeConsensus``.
    step : float
        Fixed RK4 step, s (default 1 ms).
    output_step : float, optional
        Sample spacing, s (default ``scenario.solver.output_step``).

    Returns
    -------
    SimulationResult
        As :func:`~platoonlab.simulation.simulate`, except that ``command[:, 1:]`` is the
        desired acceleration a_des (m/s²) and ``spacing_error`` is measured against the
        scenario's constant gap R (for time-headway laws see :func:`baseline_spacing_error`).
    """
    require_seed_model(scenario, "simulate_baseline")
    problem = compile_problem(scenario)
    t_out = output_times(scenario.duration, output_step or scenario.solver.output_step)
    return BaselineSolver(problem, controller, step).run(t_out)


def baseline_spacing_error(result: SimulationResult, controller: BaselineController
                           ) -> FloatArray:
    """Gap minus the controller's *own* desired gap (m), shape (time, follower).

    For PATH CACC this equals ``result.spacing_error``; for Ploeg the desired gap is r + h v_i
    and for Plexe's consensus R + h v_0 (at the current speeds).
    """
    lengths = np.array([p.length for p in (result.scenario.vehicle,
                                           *result.scenario.followers.vehicles)])
    R = float(result.scenario.spacing_gap)
    want = np.array([controller.desired_gap(result.speed[k, 1:], float(result.speed[k, 0]),
                                            R, lengths)
                     for k in range(result.time.size)])
    return result.gap - want
