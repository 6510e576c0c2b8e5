r"""The gains of a custom law (``kind = "custom"``), from probing its function.

The user's function ``law(p, t, x, v, a, gap, v_ahead, pred, leader)`` is evaluated in Python
(the very function the simulator compiles) around the platoon's equilibrium: every vehicle at
the leader's initial speed v*, zero acceleration, the gaps the ``[spacing]`` policy asks for
(R + h v*), the received data as old as the scenario's delay τ (a position received is
x − v*τ). Its derivatives by its eleven inputs (own x, v, a; gap; v_ahead; the predecessor's
and the leader's x, v, a) are central differences; then the law is checked for being affine:
its value at deviations of ±1, 0.5 and −2 units (1 m, 1 m/s, 1 m/s²; one input at a time and
all at once) must equal the linear prediction to 1e-9 (the symmetric unit steps alone pass an
odd nonlinearity such as k e³: its values at ±1 lie on the secant), and the law must not
depend on time (its value at the equilibrium and at the unit deviations the same at t = 0,
half the run and its end). If it does, the linearisation is **exact** (as for the
built-in laws, which are affine); if not, it is **local**: the certificate holds for small
deviations from that equilibrium only (for a law that depends on time: for the law frozen at
t = 0).

The derivatives are the law's gains (:class:`~platoonlab.stability._law_gains.LawGains`):
the jerk command u_i = law (``output = "jerk"``) or u_i = (a_des,i − a_i)/T_i
(``"acceleration"``), the radar's gap and speed and the own states undelayed (delayed with
``[delay] states = "all"``, as the simulator feeds them), what is received (``receives``)
delayed. A custom law cannot read the age of its data, so its delayed gains do not depend on
τ. Everything else of the loop — the vehicles (eq. 8, eq. 10 with the nominal parameters),
``[actuator] lag``, per-vehicle parameters — is the model's own, composed with these gains
by :func:`~platoonlab.stability._linearised.linear_loop` exactly as for a built-in law
(:func:`~platoonlab.stability._custom.linearise_custom`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from platoonlab.errors import ScenarioError
from platoonlab.stability._law_gains import FloatArray, LawGains

__all__ = ["Linearisation", "custom_law_gains"]

INPUTS = ("x", "v", "a", "gap", "v_ahead", "pred_x", "pred_v", "pred_a", "leader_x",
          "leader_v", "leader_a")
"""The law's scalar inputs, in the order of its Jacobian."""
AFFINE_TOLERANCE = 1e-9
"""Largest misfit of the linear prediction (relative to the law's scale) of an affine law."""
_STEP = 1e-5
"""Central-difference step, relative to max(1, |input|)."""


@dataclass(frozen=True)
class Linearisation:
    """How a custom law was linearised.

    Attributes
    ----------
    exact : bool
        The law is affine in its inputs (to :data:`AFFINE_TOLERANCE`): the linear loop is
        exact. Otherwise it is local (valid near the equilibrium).
    speed : float
        The equilibrium speed v* (m/s).
    misfit : float
        Largest relative misfit of the linear prediction at unit deviations.
    equilibrium_output : float
        Largest |output| of the law at the equilibrium (m/s² or m/s³; 0 at a true one).
    note : str
    """

    exact: bool
    speed: float
    misfit: float
    equilibrium_output: float
    note: str

    @property
    def kind(self) -> str:
        """``"exact"`` or ``"local"``."""
        return "exact" if self.exact else "local"


Law = Callable[..., float]
"""The law as a function of its eleven inputs (:data:`INPUTS`) and of the time ``t`` (s;
keyword, default 0)."""

PROBE_SCALES = (1.0, -1.0, 0.5, -2.0)
"""Deviations (units of each input) at which an affine law must equal its linear prediction:
asymmetric, so that an odd nonlinearity is not taken for its secant."""


def probed_law(scenario: Any) -> Law:
    """The custom law of ``scenario`` as a :data:`Law`; an exception it raises, or a value
    that is not a finite number, at an input the linearisation probes is a
    :class:`~platoonlab.errors.ScenarioError` on ``controller.law`` naming the input
    (:func:`~platoonlab.controllers._law_source.law_value`)."""
    from platoonlab.controllers._law_source import LawSourceError, law_value

    c = scenario.controller
    fn = c.law.function()
    p = SimpleNamespace(**c.values)

    def law(z: FloatArray, t: float = 0.0) -> float:
        inputs = (t, z[0], z[1], z[2], z[3], z[4], (z[5], z[6], z[7]), (z[8], z[9], z[10]))
        try:
            return law_value(c.law, fn, p, inputs,
                             "when linearised around the platoon's equilibrium")
        except LawSourceError as exc:  # the inputs are named only then (not at every probe)
            shown = ", ".join(f"{name} = {value:.6g}"
                              for name, value in zip(INPUTS, z, strict=True))
            raise ScenarioError(scenario.source, "controller.law",
                                f"{exc.reason} (at {shown})") from None

    return law


def _central(law: Law, z0: FloatArray, used: FloatArray, relative: float,
             absolute: float) -> FloatArray:
    """∂law/∂z at ``z0`` by central differences of step ``absolute`` (used if > 0) or
    ``relative`` × max(1, |z_k|)."""
    J = np.zeros(z0.size)
    for k in np.flatnonzero(used):
        h = absolute if absolute > 0.0 else relative * max(1.0, abs(z0[k]))
        up, down = z0.copy(), z0.copy()
        up[k] += h
        down[k] -= h
        J[k] = (law(up) - law(down)) / (2.0 * h)
    return J


def _jacobian(law: Law, z0: FloatArray, used: FloatArray, times: tuple[float, ...] = ()
              ) -> tuple[FloatArray, float, float]:
    """(∂law/∂z at ``z0``, the largest relative misfit of the linear prediction at the
    deviations :data:`PROBE_SCALES` of the ``used`` inputs, one at a time and all together,
    and the largest relative change of the law's value there at the ``times`` (s) against
    t = 0).

    The derivative is first taken with unit steps, exact for an affine law (and the most
    accurate in rounding); if the law is not affine, with small steps (the local slope)."""
    f0 = law(z0)
    J = _central(law, z0, used, 0.0, 1.0)
    units = [np.eye(z0.size)[k] for k in np.flatnonzero(used)] + [used.astype(float)]
    directions = [u * s for u in units for s in PROBE_SCALES]
    scale = 1.0 + abs(f0) + float(np.sum(np.abs(J)))
    at_start = [law(z0 + d) for d in directions]  # t = 0
    misfit = max((abs(f - f0 - float(J @ d)) / scale
                  for f, d in zip(at_start, directions, strict=True)), default=0.0)
    drift = max((abs(law(z0 + d, t=t) - f) / scale for t in times
                 for f, d in zip([f0, *at_start], [0.0 * z0, *directions], strict=True)),
                default=0.0)
    if misfit > AFFINE_TOLERANCE or drift > AFFINE_TOLERANCE:
        J = _central(law, z0, used, _STEP, 0.0)
    return J, misfit, drift


def _operating_points(scenario: Any, model: Any, speed: float, tau: float) -> FloatArray:
    """Rows i = 1..n: follower i's eleven inputs at the equilibrium (zeros for senders the
    law does not receive)."""
    n = int(model.n)
    policy = scenario.spacing_policy
    gap = float(policy.standstill + policy.own_headway * speed + policy.leader_headway * speed)
    x = np.zeros(n)
    for i in range(1, n):
        x[i] = x[i - 1] - float(model.law.lengths[i - 1]) - gap
    late = -speed * tau  # a position received is as old as the delay
    own_late = late if scenario.delay.states == "all" else 0.0
    c = scenario.controller
    rows = np.zeros((n, len(INPUTS)))
    for i in range(1, n):
        rows[i, :5] = (x[i] + own_late, speed, 0.0, gap, speed)
        if "predecessor" in c.receives:
            rows[i, 5:8] = (x[i - 1] + late, speed, 0.0)
        if "leader" in c.receives:
            rows[i, 8:] = (x[0] + late, speed, 0.0)
    return rows


def _note(exact: bool, misfit: float, output: float, speed: float, drift: float = 0.0) -> str:
    if exact:
        note = "the law is affine in its inputs: the linear loop is exact"
    elif misfit > AFFINE_TOLERANCE:
        note = (f"the law is not affine (misfit {misfit:.3g} at deviations of 0.5 to 2 units): "
                "the certificate is local, for small deviations from the equilibrium at "
                f"v* = {speed:g} m/s")
    else:
        note = ""
    if drift > AFFINE_TOLERANCE:
        note += ("; " if note else "") + (
            f"the law depends on the time t (its value changes by {drift:.3g} of its scale "
            "over the run): the certificate is for the law frozen at t = 0 only, not for the "
            "run")
    if output > 1e-9 * (1.0 + speed):
        note += (f"; the law's output at the [spacing] equilibrium is {output:.3g}, not 0: "
                 "the platoon at these gaps is not at rest under this law (check [spacing] "
                 "against the law's own desired gap)")
    return note


def custom_law_gains(lm: Any) -> tuple[LawGains, Linearisation]:
    """The gains of the custom law of ``lm.scenario`` in the linear coordinates (x, v, a)
    stacked by variable (rows a: the jerk commands u_i), and how exact they are.

    Parameters
    ----------
    lm : LoopModel
        From :func:`~platoonlab.stability._linearised.loop_model` of a scenario with
        ``[controller] kind = "custom"``.

    Returns
    -------
    LawGains
        No age dependence (``K1_age`` zero): a custom law cannot read its data's age.
    Linearisation
    """
    from platoonlab.stability._scenario_delay import delay_bounds

    scenario = lm.scenario
    c = scenario.controller
    model = lm.model
    n = lm.n
    speed = lm.speed
    tau = float(delay_bounds(scenario)[0])
    law = probed_law(scenario)
    used = np.ones(len(INPUTS), dtype=bool)
    used[5:8] = "predecessor" in c.receives
    used[8:] = "leader" in c.receives
    own_late = scenario.delay.states == "all"
    jerk_output = c.output == "jerk"
    size = 3 * n
    K0 = np.zeros((size, size))
    K1 = np.zeros((size, size))
    misfit = drift = 0.0
    output = 0.0
    times = (0.5 * float(scenario.duration), float(scenario.duration))
    for i, z0 in enumerate(_operating_points(scenario, model, speed, tau)):
        if i == 0:
            continue
        J, err, moved = _jacobian(law, z0, used, times)
        misfit = max(misfit, err)
        drift = max(drift, moved)
        output = max(output, abs(law(z0)))
        xi, vi, ai = i, n + i, 2 * n + i
        lag = 1.0 if jerk_output else float(model.law.lag[i])
        row = np.zeros((2, size))  # undelayed, delayed
        row[1 if own_late else 0, [xi, vi, ai]] += J[:3]
        row[0, i - 1] += J[3]  # the radar's gap x_{i-1} - x_i - L_{i-1}, now
        row[0, xi] -= J[3]
        row[0, n + i - 1] += J[4]
        row[1, [i - 1, n + i - 1, 2 * n + i - 1]] += J[5:8]
        row[1, [0, n, 2 * n]] += J[8:]
        K0[ai] = row[0] / lag
        K1[ai] = row[1] / lag
        if not jerk_output:  # u_i = (a_des - a_i)/T_i, a_i the vehicle's own, now
            K0[ai, ai] -= 1.0 / lag
    jerk = np.zeros(size)
    jerk[2 * n] = 1.0  # the leader's command is the loop's input
    exact = misfit <= AFFINE_TOLERANCE and drift <= AFFINE_TOLERANCE
    lin = Linearisation(exact, speed, misfit if math.isfinite(misfit) else math.inf, output,
                        _note(exact, misfit, output, speed, drift))
    return LawGains(K0, K1, np.zeros((size, size)), jerk), lin
