"""The slow, readable reference integrator, kept beside the compiled one and diffed against it.

Everything here is plain Python and NumPy, written to be read against the seed's equations:
the right-hand side loops over vehicles and their neighbours exactly as eq. (13) is printed,
and uses the vehicle functions of :mod:`platoonlab.vehicles` (eq. 8 and eq. 10). The method is
the classical fourth-order Runge–Kutta scheme with a fixed step, landing on the discontinuity
points, and a cubic Hermite interpolant per step as the history (global order 4). Delays
shorter than the step are handled by a predictor (the previous step's interpolant
extrapolated) and two corrector passes on the step's own interpolant.

:class:`DDESolver` does the bookkeeping (history, breakpoints, outputs, divergence checks); a
subclass implements only :meth:`DDESolver._step_impl`, as in :mod:`scipy.integrate`'s
``OdeSolver``.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from platoonlab.simulation._metrics import divergence_thresholds, finalize
from platoonlab.simulation._problem import Problem
from platoonlab.simulation._result import SimulationResult, SolverStats
from platoonlab.vehicles import acceleration, engine_rate, throttle_for_jerk

FloatArray = npt.NDArray[np.float64]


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


class DDESolver:
    """Base class of fixed-step DDE solvers for a compiled :class:`Problem`.

    Parameters
    ----------
    problem : Problem
    step : float, optional
        Step size, s (default ``scenario.solver.reference_step``).
    """

    order: int = 0
    name: str = "base"

    def __init__(self, problem: Problem, step: float | None = None) -> None:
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

    # --- history ---------------------------------------------------------------------------
    def initial_state(self) -> FloatArray:
        """The integrated state at t = 0 (subclasses may append controller states)."""
        return self.problem.y0.copy()

    def initial_history(self, theta: float) -> FloatArray:
        """y(θ) for θ ≤ 0: the initial state, the leader held or extrapolated at its speed."""
        y = self.problem.y0.copy()
        k = self.problem.kernel
        if k.hist_kind == 2:
            times = k.hist_times
            return np.array([np.interp(theta, times, k.hist_vals[:, c])
                             for c in range(y.size)])
        if k.hist_kind == 1:
            y[0] += y[self.n] * theta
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

    # --- the model, as printed in the seed ---------------------------------------------------
    def leader_jerk(self, t: float) -> float:
        """The leader's commanded jerk at ``t`` (m/s³): its piecewise-constant profile."""
        k = self.problem.kernel
        if k.ljt.size == 0 or t < k.ljt[0]:
            return 0.0
        return float(k.ljv[np.searchsorted(k.ljt, t, side="right") - 1])

    def commands(self, t: float, y: FloatArray, left: bool = False) -> tuple[FloatArray, ...]:
        """Accelerations a (m/s²), commands u (eq. 13, m/s³) and throttles α (eq. 10, N)."""
        p = self.problem
        sc = p.scenario
        n = self.n
        tau = self.delay.left_limit(t) if left else float(self.delay.value(t))
        z = self.state_at(t - tau)
        acc_now = np.array([acceleration(p.vehicles[j], y[n + j], y[2 * n + j])
                            for j in range(n)])
        acc_del = np.array([acceleration(p.vehicles[j], z[n + j], z[2 * n + j])
                            for j in range(n)])
        c = sc.controller
        u = np.zeros(n)
        u[0] = self.leader_jerk(t)
        own_delayed = sc.delay.states == "all"
        weights = p.topology.full_weights()
        for i in range(1, n):
            own = z if own_delayed else y
            own_acc = acc_del[i] if own_delayed else acc_now[i]
            total = 0.0
            for j in range(n):
                kij = weights[i - 1, j]
                if kij == 0.0:
                    continue
                r_ij = p.offsets[j] - p.offsets[i]  # desired x_i − x_j (signed R_ij)
                total += kij * (c.position_gain * (own[i] - z[j] - r_ij)
                                + c.speed_gain * (own[n + i] - z[n + j])
                                + c.acceleration_gain * (own_acc - acc_del[j]))
            u[i] = -total
        alpha = np.array([float(throttle_for_jerk(p.nominal[j], y[n + j], acc_now[j], u[j]))
                          for j in range(n)])
        return acc_now, u, alpha

    def rhs(self, t: float, y: FloatArray, left: bool = False) -> FloatArray:
        """dy/dt of the closed loop (eq. 8 driven by eq. 10 and eq. 13)."""
        p = self.problem
        n = self.n
        acc, _u, alpha = self.commands(t, y, left)
        dxi = np.array([float(engine_rate(p.vehicles[j], y[n + j], y[2 * n + j], alpha[j]))
                        for j in range(n)])
        return np.concatenate([y[n:2 * n], acc, dxi])

    # --- bookkeeping -----------------------------------------------------------------------
    def _step_impl(self, t: float, y: FloatArray, h: float, lands: bool) -> HermiteStep:
        raise NotImplementedError

    def step(self, target: float) -> None:
        """Advance by one step, not beyond ``target`` (a breakpoint or the end)."""
        h = min(self.h, target - self.t)
        lands = self.t + h >= target - 1e-12 * max(1.0, target)
        if lands:
            h = target - self.t
        piece = self._step_impl(self.t, self.y, h, lands)
        self.current = None
        self.steps.append(piece)
        self._starts.append(piece.t0)
        self.t = target if lands else self.t + h
        self.y = piece.y1
        self.n_steps += 1

    def run(self, t_out: FloatArray) -> SimulationResult:
        """Integrate to the scenario's duration and sample at ``t_out``."""
        p = self.problem
        t_end = p.scenario.duration
        bps = [b for b in p.breakpoints if b < t_end] + [t_end]
        div_pos, div_speed = divergence_thresholds(p)
        n = self.n
        Y, U, A = [], [], []
        status = 0
        out_idx = 0

        def sample(t: float, left: bool) -> None:
            y = self.state_at(t) if t > 0 else self.initial_state()
            _acc, u, alpha = self.commands(t, y, left)
            Y.append(y[:3 * n])  # the vehicle states; controller states are internal
            U.append(u)
            A.append(alpha)

        while out_idx < t_out.size and t_out[out_idx] <= 0.0:
            sample(0.0, False)
            out_idx += 1
        for target in bps:
            while self.t < target - 1e-12 * max(1.0, target):
                self.step(target)
                while out_idx < t_out.size and t_out[out_idx] <= self.t * (1 + 1e-14) + 1e-14:
                    sample(float(t_out[out_idx]), t_out[out_idx] == target)
                    out_idx += 1
                y = self.y
                errs = np.abs(y[1:n] + p.offsets[1:] - y[0])
                if (not np.all(np.isfinite(y)) or errs.max() > div_pos
                        or np.abs(y[n + 1:2 * n] - y[n]).max() > div_speed):
                    status = 1
                    break
            if status:
                break
        stats = SolverStats(self.name, self.n_steps, 0, 0, len(p.breakpoints), 0.0, 0.0)
        return finalize(p, t_out[:out_idx], np.array(Y), np.array(U), np.array(A), status,
                        self.t, stats)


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
            tau_min = min(float(self.delay.value(t + h / 2)), float(self.delay.value(t + h)))
            if tau_min >= h:
                break
        assert piece is not None
        return piece
