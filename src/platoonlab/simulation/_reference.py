"""The slow, readable reference integrator, kept beside the compiled one and diffed against it.

It only integrates: the right-hand side is the model's own :func:`platoonlab.model.closed_loop_rhs`
(eq. 8 driven by eq. 10 and the consensus law eq. 13, actuators, switching, time headway, the
leader's manoeuvre), run as plain Python — the same lines the compiled kernel inlines. The
method is the classical fourth-order Runge–Kutta scheme with a fixed step, landing on the
discontinuity points, and a cubic Hermite interpolant per step as the history (global order
4), all in plain Python and NumPy. Delays shorter than the step are handled by a predictor
(the previous step's interpolant extrapolated) and two corrector passes on the step's own
interpolant.

Standstill (``[actuator] standstill``) is an event: a step in which a vehicle's event function
(:func:`platoonlab.model._standstill.standstill_event`) turns positive is retaken to end where it
crosses zero (:func:`scipy.optimize.brentq` on the step's interpolant; the compiled integrator
bisects its own), and the vehicle's mode switches there.

Sampled (packet) communication is not covered: :func:`~platoonlab.simulate` with
``method="dopri5"`` integrates it.

:class:`DDESolver` does the bookkeeping (history, breakpoints, outputs, divergence checks) for a
right-hand side ``fun(t, y, z, left) -> (dy, signals)`` with z = y(t − τ(t)); a subclass
implements only :meth:`DDESolver._step_impl`, as in :mod:`scipy.integrate`'s ``OdeSolver``.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.model import (
    WORKSPACE_ROWS,
    closed_loop_rhs,
    history_state,
    initial_modes,
    state_acceleration,
)
from platoonlab.model._standstill import (
    EVENT_AT_START,
    EVENT_SNAP,
    MOVING,
    NO_STANDSTILL,
    STOPPED,
    standstill_event,
    switch_mode,
)
from platoonlab.simulation._problem import Problem
from platoonlab.simulation._result import SimulationResult, SolverStats
from platoonlab.simulation._status import KernelRun, classify

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

SAMPLED_COMMUNICATION = (
    "the reference integrator covers the continuous-delay model; sampled communication "
    "([communication]) is not implemented in it: use method='dopri5'")


@dataclass(frozen=True)
class HermiteStep:
    """Cubic Hermite interpolant of one accepted step [t0, t0 + h]."""

    t0: float
    h: float
    y0: FloatArray
    f0: FloatArray
    y1: FloatArray
    f1: FloatArray

    def __call__(self, t: float) -> FloatArray:
        s = (t - self.t0) / self.h
        h00 = (1 + 2 * s) * (1 - s) ** 2
        h10 = s * (1 - s) ** 2
        h01 = s * s * (3 - 2 * s)
        h11 = s * s * (s - 1)
        return h00 * self.y0 + h10 * self.h * self.f0 + h01 * self.y1 + h11 * self.h * self.f1


class ClosedLoop:
    """The platoon's right-hand side ``fun(t, y, z, left) -> (dy, signals)`` for the reference
    integrator: :func:`platoonlab.model.closed_loop_rhs` on the problem's model, ``signals``
    rows the commands u (m/s³), the inputs α (N) and the saturation flags. ``mode`` holds each
    vehicle's standstill mode, which the solver switches at located events.

    Raises
    ------
    ValueError
        For a scenario with sampled communication (``[communication]``).
    """

    def __init__(self, problem: Problem) -> None:
        if problem.scenario.communication is not None:
            raise ValueError(SAMPLED_COMMUNICATION)
        self.model = problem.model
        self.law = problem.law
        n = problem.n_vehicles
        self.workspace = np.zeros((WORKSPACE_ROWS, n + self.model.links.indices.size))
        self.held = np.zeros((4, 0))
        self.mode = initial_modes(self.model, problem.scenario.actuator.standstill)

    def __call__(self, t: float, y: FloatArray, z: FloatArray, left: bool = False
                 ) -> tuple[FloatArray, FloatArray]:
        dy = np.empty_like(y)
        signals = np.zeros((3, self.model.n))
        closed_loop_rhs(self.model, t, left, y, z, self.held, self.mode, self.workspace, dy,
                        signals, self.law)
        return dy, signals


class DDESolver:
    """Base class of fixed-step DDE solvers for a compiled :class:`Problem`.

    Parameters
    ----------
    problem : Problem
    step : float, optional
        Step size, s (default ``scenario.solver.reference_step``).
    fun : callable, optional
        ``fun(t, y, z, left) -> (dy, signals)``, z = y(t − τ(t)) (default: the platoon's
        closed loop, :class:`ClosedLoop`).
    """

    order: int = 0
    name: str = "base"

    def __init__(self, problem: Problem, step: float | None = None,
                 fun: Callable[..., tuple[FloatArray, FloatArray]] | None = None) -> None:
        self.problem = problem
        self.h = float(step or problem.scenario.solver.reference_step)
        self.t = 0.0
        self.y = problem.y0.copy()
        self.steps: list[HermiteStep] = []
        self._starts: list[float] = []
        self.current: HermiteStep | None = None
        self.n_steps = 0
        n = problem.n_vehicles
        self.n = n
        self.delay = problem.delay
        self.fun = ClosedLoop(problem) if fun is None else fun
        self.mode = getattr(self.fun, "mode", np.full(n, NO_STANDSTILL))
        self.step_mode = self.mode.copy()
        self.switches: list[tuple[float, int, int]] = []
        self.reads_history = float(problem.model.delay.horizon) > 0.0
        """Whether the right-hand side reads the history: not without a delay, nor with
        sampled communication (the model's delay horizon is 0), where z = y."""

    # --- history ---------------------------------------------------------------------------
    def initial_state(self) -> FloatArray:
        """The integrated state at t = 0 (subclasses may append controller states)."""
        return self.problem.y0.copy()

    def initial_history(self, theta: float) -> FloatArray:
        """y(θ) for θ ≤ 0: the initial state, the leader held or extrapolated at its speed, or
        the user's history (:func:`platoonlab.model.history_state`)."""
        y = np.empty_like(self.problem.y0)
        history_state(self.problem.model.history, self.n, theta, y)
        return y

    def state_at(self, theta: float) -> FloatArray:
        """The solution at θ: initial history, a stored step, or the step being taken."""
        if theta <= 0.0 and (not self.steps or theta < self.steps[0].t0):
            return self.initial_history(theta)
        if self.steps and theta <= self.steps[-1].t0 + self.steps[-1].h:
            k = max(0, bisect.bisect_right(self._starts, theta) - 1)
            return self.steps[k](theta)
        if self.current is not None:
            return self.current(theta)
        if self.steps:  # extrapolate the last step (predictor)
            return self.steps[-1](theta)
        return self.initial_state()

    def forget(self, before: float) -> None:
        """Drop the stored steps that end before ``before`` (s): no delayed argument reaches
        them any more (a caller that steps a long run, the co-simulation, bounds its memory
        so). The newest step is always kept."""
        keep = 0
        while keep < len(self.steps) - 1 and self.steps[keep].t0 + self.steps[keep].h < before:
            keep += 1
        if keep:
            del self.steps[:keep]
            del self._starts[:keep]

    # --- the right-hand side -----------------------------------------------------------------
    def evaluate(self, t: float, y: FloatArray, left: bool = False
                 ) -> tuple[FloatArray, FloatArray]:
        """``fun`` at ``t`` with the delayed state read from the history: (dy, signals)."""
        if not self.reads_history:  # z = y(t − τ) = y(t): nothing to read back
            return self.fun(t, y, y, left)
        tau = self.delay.left_limit(t) if left else float(self.delay.value(t))
        return self.fun(t, y, self.state_at(t - tau), left)

    def commands(self, t: float, y: FloatArray, left: bool = False) -> tuple[FloatArray, ...]:
        """Accelerations a (m/s²), commands u (eq. 13, m/s³) and inputs α (eq. 10 within the
        actuator limits, N)."""
        dy, sig = self.evaluate(t, y, left)
        return dy[self.n:2 * self.n], sig[0], sig[1]

    def rhs(self, t: float, y: FloatArray, left: bool = False) -> FloatArray:
        """dy/dt of the closed loop."""
        return self.evaluate(t, y, left)[0]

    def saturation_flags(self, t: float, y: FloatArray, left: bool = False) -> BoolArray:
        """Whether each vehicle's input α is at a limit of its actuator at ``t``."""
        return self.evaluate(t, y, left)[1][2] > 0.5

    # --- bookkeeping -----------------------------------------------------------------------
    def _step_impl(self, t: float, y: FloatArray, h: float, lands: bool) -> HermiteStep:
        raise NotImplementedError

    def step(self, target: float) -> None:
        """Advance by one step, not beyond ``target`` (a breakpoint or the end) and not beyond
        a standstill switch (:meth:`switch_roots`), where the vehicles' modes switch."""
        h = min(self.h, target - self.t)
        lands = self.t + h >= target - 1e-12 * max(1.0, target)
        if lands:
            h = target - self.t
        ends_at_switch: set[int] = set()
        for _ in range(2 * self.n + 2):
            piece = self._step_impl(self.t, self.y, h, lands)
            roots = self.switch_roots(piece)
            for j in ends_at_switch:  # located already: switches at the end, no retake
                roots.pop(j, None)
            first = min(roots.values(), default=2.0)
            if roots and first * h <= EVENT_AT_START * max(1.0, self.t):  # at the start
                self.y = self.y.copy()
                self.switch([j for j, s in roots.items() if s <= first + EVENT_SNAP], self.y)
                continue
            if first >= 1.0 - EVENT_SNAP:
                break
            h, lands = first * h, True  # retake the step to end at the switch
            target = self.t + h
            ends_at_switch = {j for j, s in roots.items() if s <= first + EVENT_SNAP}
        self.current = None
        self.steps.append(piece)
        self._starts.append(piece.t0)
        self.t = target if lands else self.t + h
        self.y = piece.y1.copy()
        self.n_steps += 1
        self.step_mode = self.mode.copy()
        self.switch(sorted(ends_at_switch | set(roots)), self.y)

    def switch_roots(self, piece: HermiteStep) -> dict[int, float]:
        """The vehicles whose standstill event function is positive at the end of ``piece``,
        each with where in the step it crosses zero (a fraction of the step)."""
        model = self.problem.model
        roots: dict[int, float] = {}
        n = self.n
        if not np.any(self.mode != NO_STANDSTILL):
            return roots

        def event(s: float, j: int, moving: bool) -> float:
            y = piece(piece.t0 + s * piece.h)
            return float(standstill_event(moving, y[n + j], state_acceleration(model, j, y)))

        end = piece(piece.t0 + piece.h)  # the interpolant at s = 1, as event(1.0) reads it
        moving = np.flatnonzero(self.mode == MOVING)
        # a moving car's event, −v, for all of them at once; a stopped one's, its acceleration
        speeds: Any = end[n + moving]
        crossed = [(int(j), True) for j in moving[standstill_event(True, speeds, 0.0) > 0.0]]
        crossed += [(int(j), False) for j in np.flatnonzero(self.mode == STOPPED)
                    if standstill_event(False, end[n + j],
                                        state_acceleration(model, int(j), end)) > 0.0]
        from scipy.optimize import brentq  # imported when used (about 0.6 s)

        for j, is_moving in sorted(crossed):
            roots[j] = 0.0 if event(0.0, j, is_moving) >= 0.0 else float(
                brentq(event, 0.0, 1.0, args=(j, is_moving), xtol=1e-15))
        return roots

    def switch(self, vehicles: list[int], y: FloatArray) -> None:
        """Switch the standstill mode of ``vehicles`` at the current time, in state ``y``
        (:func:`platoonlab.model._standstill.switch_mode`); logged in ``switches``."""
        for j in vehicles:
            self.switches.append((self.t, j, int(switch_mode(self.n, self.mode, j, y))))

    def diverged(self, y: FloatArray, div_pos: float, div_speed: float) -> bool:
        """Non-finite state, or a position error (x_i + s_i + h i v_i − x_0, m) or speed error
        beyond the blow-up thresholds."""
        p = self.problem
        n = self.n
        index = np.arange(1, n)
        errs = np.abs(y[1:n] + p.offsets[1:] + p.model.law.headway * index * y[n + 1:2 * n]
                      - y[0])
        return bool(not np.all(np.isfinite(y)) or errs.max() > div_pos
                    or np.abs(y[n + 1:2 * n] - y[n]).max() > div_speed)

    def run(self, t_out: FloatArray) -> SimulationResult:
        """Integrate to the scenario's duration and sample at ``t_out``; the status is decided
        as for every integrator (:func:`platoonlab.simulation._status.classify`)."""
        return classify(self.problem, lambda thresholds: self.integrate(t_out, thresholds))

    def restart(self) -> None:
        """Back to t = 0 with no stored steps (before a run is integrated again)."""
        self.t = 0.0
        self.y = self.initial_state()
        self.steps = []
        self._starts = []
        self.current = None
        self.n_steps = 0
        if isinstance(self.fun, ClosedLoop):
            self.fun.mode[:] = initial_modes(self.problem.model,
                                             self.problem.scenario.actuator.standstill)
        self.step_mode = self.mode.copy()
        self.switches = []

    def integrate(self, t_out: FloatArray, thresholds: tuple[float, float]) -> KernelRun:
        """Integrate from t = 0 to the scenario's duration, sampling at ``t_out`` (s), until
        the position error (m) or speed error (m/s) crosses ``thresholds`` (status 1)."""
        self.restart()
        p = self.problem
        t_end = p.scenario.duration
        bps = [b for b in p.breakpoints if b < t_end] + [t_end]
        div_pos, div_speed = thresholds
        Y, U, A, S, STOP = [], [], [], [], []
        status = 0
        out_idx = 0

        def sample(t: float, left: bool) -> None:
            y = self.state_at(t) if t > 0 else self.initial_state()
            _acc, u, alpha = self.commands(t, y, left)
            Y.append(y[:p.y0.size])  # vehicle (and actuator) states; controller states internal
            U.append(u)
            A.append(alpha)
            S.append(self.saturation_flags(t, y, left))
            STOP.append(self.step_mode == STOPPED)  # the mode over the step the sample is in

        while out_idx < t_out.size and t_out[out_idx] <= 0.0:
            sample(0.0, False)
            out_idx += 1
        for target in bps:
            while self.t < target - 1e-12 * max(1.0, target):
                self.step(target)
                while out_idx < t_out.size and t_out[out_idx] <= self.t * (1 + 1e-14) + 1e-14:
                    sample(float(t_out[out_idx]), t_out[out_idx] == target)
                    out_idx += 1
                if self.diverged(self.y, div_pos, div_speed):
                    status = 1
                    break
            if status:
                break
        stats = SolverStats(self.name, self.n_steps, 0, 0, len(p.breakpoints), 0.0, 0.0)
        return KernelRun(t_out[:out_idx], np.array(Y), np.array(U), np.array(A), status, self.t,
                         stats, np.array(S, dtype=bool).reshape(-1, self.n),
                         np.array(STOP, dtype=bool).reshape(-1, self.n),
                         np.array(self.switches, dtype=float).reshape(-1, 3))


class ReferenceRK4(DDESolver):
    """Classical RK4 with cubic Hermite history: the readable reference (order 4)."""

    order = 4
    name = "reference-rk4"

    def _step_impl(self, t: float, y: FloatArray, h: float, lands: bool) -> HermiteStep:
        f0 = self.rhs(t, y)
        piece = None
        for _ in range(3):  # predictor, then two correctors for delays shorter than h
            self.current = piece
            k1 = f0
            k2 = self.rhs(t + h / 2, y + h / 2 * k1)
            k3 = self.rhs(t + h / 2, y + h / 2 * k2)
            k4 = self.rhs(t + h, y + h * k3, left=lands)
            y1 = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            f1 = self.rhs(t + h, y1, left=lands)
            piece = HermiteStep(t, h, y, f0, y1, f1)
            if not self.reads_history or min(float(self.delay.value(t + h / 2)),
                                             float(self.delay.value(t + h))) >= h:
                break
        assert piece is not None
        return piece
