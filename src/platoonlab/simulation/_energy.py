r"""Energy and fuel of a run, from the sampled signals (post-processing only).

Nothing here feeds back into the dynamics: the estimate is computed after the run from the
stored samples, so it cannot change the trajectories.

Mechanical energies (vehicle model, seed eq. 8)
------------------------------------------------
With :math:`\xi` the specific engine force (m/s²), :math:`m\xi` is the net engine/brake force
at the wheel (N) and :math:`m\xi v` its power (W). Per vehicle, by the trapezoidal rule over the
samples:

- tractive energy :math:`E_+ = \int \max(m\xi v, 0)\,dt` (J),
- braking energy :math:`E_- = \int \max(-m\xi v, 0)\,dt` (J),
- aerodynamic energy :math:`E_a = \int k_a |v + w|^2 |v|\,dt` (J), :math:`k_a = \rho A C_d/2`.

At constant speed on a grade θ, :math:`\xi = g\sin\theta + d_m/m + (k_a/m)(v+w)|v+w|`, so
:math:`E_+ = (m g \sin\theta + d_m + k_a (v+w)|v+w|)\,v\,T`.

Fuel: CIRCLES "midBase" simplified model
----------------------------------------
The fuel rate (g/s) is the fitted polynomial model of a **midsize sedan (1743 kg)** of the
CIRCLES energy-model family (Khoudari et al. 2023), file ``fuel_model_midBase_simplified.m``
v1.0 of github.com/CIRCLES-consortium/CIRCLES-ENERGY-MODELS (commit 8dd3c42), evaluated at the
run's speed v (m/s), acceleration a (m/s²) and grade θ (rad):

.. math::

    a_{\max}(v,\theta) &= \min(b_1, b_2/v - b_3 v^2) - \min(b_4, b_5 + b_6 v)\,\theta, \\
    a &\leftarrow \min(a, a_{\max}) \quad\text{(projection onto the feasible set)}, \\
    a^+ &= \max\!\big(a, -(p_0 + p_1 v + p_2 v^2) / (2 (q_0 + q_1 v))\big), \\
    f &= c_0 + c_1 v + c_2 v^2 + c_3 v^3 + p_0 a + p_1 a v + p_2 a v^2
         + q_0 a^{+2} + q_1 a^{+2} v + z_0\theta + z_1\theta v + z_2\theta v^2, \\
    f &\leftarrow \max(f, \beta_0) \text{ for } v \le v_c, \qquad
    f \leftarrow 0 \text{ for } v > v_c,\ a \le a_0 + a_1 v + a_2\theta + a_3 v^2 + a_4 v\theta
    \text{ (fuel cut)}, \\
    f &\leftarrow f_{idle} \text{ for } v < 0.1\ \text{m/s},\ |a| < 0.01\ \text{m/s}^2,

with the parameter values of :data:`CIRCLES_MIDSIZE_SEDAN` (copied from that file). Fuel mass
is :math:`\int f\,dt` (trapezoidal rule); fuel energy uses the file's conversion 42.36 kJ/g
(gasoline). Volume uses a gasoline density of **747.5 kg/m³ — an assumed value**, the middle
of the EN 228 range 720–775 kg/m³ at 15 °C (the CIRCLES model gives mass, not volume).

Limits of this estimate: the polynomial represents the CIRCLES sedan's own road load and
powertrain, **not** the scenario's mass, drag coefficient or frontal area; it responds to the
scenario only through v, a and θ. It is fitted on realisable drive cycles; samples whose
acceleration exceeds the vehicle's feasible acceleration a_max are projected onto it (as the
file does by default) and their duration is reported as ``fuel_infeasible_time``.

Air-drag reduction in short gaps
--------------------------------
Not included: no documented drag-ratio-versus-gap model with parameter values could be read
(see ``docs/metrics.md``), so only the plain (isolated-vehicle) estimate is given.

References
----------
.. [1] N. Khoudari, S. Almatrudi, R. Ramadan, J. Carpio, M. Yao, K. Butts, A. M. Bayen,
   J. W. Lee, B. Seibold, "Reducing detailed vehicle energy dynamics to physics-like models",
   arXiv:2310.06297 (2023); models at github.com/CIRCLES-consortium/CIRCLES-ENERGY-MODELS.
.. [2] EN 228, Automotive fuels — Unleaded petrol — Requirements and test methods (density at
   15 °C 720–775 kg/m³).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt
from numba import njit

from platoonlab import _jit_cache  # noqa: F401  (numba's cache stamped with dependencies)
from platoonlab.vehicles import VehicleParameters

FloatArray = npt.NDArray[np.float64]

PerVehicle: TypeAlias = tuple[float, ...]
"""One value per vehicle, vehicle 0 the leader."""

GASOLINE_DENSITY = 747.5
"""Assumed gasoline density, kg/m³: the middle of the EN 228 range 720–775 kg/m³ at 15 °C."""


@dataclass(frozen=True)
class CirclesFuelModel:
    """Parameters of a CIRCLES simplified fuel model, grouped by the letter they carry in the
    MATLAB file: ``b = (b1, …, b6)``, ``c = (c0, …, c3)``, ``p = (p0, p1, p2)``,
    ``q = (q0, q1)``, ``z = (z0, z1, z2)``, ``a = (a0, …, a4)``.

    Units: fuel rates in g/s, speeds in m/s, accelerations in m/s², grade in rad; each
    coefficient has the unit that makes its term a rate in g/s (or, for ``b``/``a``, an
    acceleration in m/s²). ``gs2kw`` is the energy content used by the file, kJ/g.

    Attributes
    ----------
    name, vehicle : str
        The model and the vehicle it was fitted on.
    f_idle : float
        Idle fuel rate, g/s.
    b : tuple of 6 floats
        Feasible-acceleration boundary a_max(v, θ).
    c : tuple of 4 floats
        Cruise polynomial in v.
    p, q : tuple of 3 and 2 floats
        Acceleration terms (p: linear in a, q: quadratic in a⁺).
    z : tuple of 3 floats
        Grade terms.
    vc, beta0 : float
        Speed (m/s) below which the rate is floored at ``beta0`` (g/s).
    a : tuple of 5 floats
        Fuel-cut boundary.
    gs2kw : float
        kJ/g.
    """

    name: str
    vehicle: str
    f_idle: float
    b: tuple[float, float, float, float, float, float]
    c: tuple[float, float, float, float]
    p: tuple[float, float, float]
    q: tuple[float, float]
    z: tuple[float, float, float]
    vc: float
    beta0: float
    a: tuple[float, float, float, float, float]
    gs2kw: float

    def max_acceleration(self, speed: Any, grade: Any) -> Any:
        """Boundary a_max(v, θ) of the fitted feasible region, m/s²."""
        b1, b2, b3, b4, b5, b6 = self.b
        v = np.asarray(speed, dtype=float)
        vp = np.maximum(v, 0.0)
        return (np.minimum(b1, b2 / np.maximum(v, 1e-12) - b3 * vp ** 2)
                - np.minimum(b4, b5 + b6 * vp) * np.asarray(grade, dtype=float))

    def rate(self, speed: Any, accel: Any, grade: Any, project: bool = True) -> tuple[Any, Any]:
        """Fuel rate (g/s) and the infeasibility flag, elementwise.

        Parameters
        ----------
        speed, accel, grade : array_like (broadcast together)
            v (m/s), a (m/s²), θ (rad).
        project : bool
            Project a onto a ≤ a_max(v, θ) before evaluating (the file's default).

        Returns
        -------
        rate : ndarray
            Fuel consumption rate, g/s (≥ 0).
        infeasible : ndarray of bool
            Where v ≥ 0 and a > a_max(v, θ) (the file's ``input_issue == 1``).
        """
        c0, c1, c2, c3 = self.c
        p0, p1, p2 = self.p
        q0, q1 = self.q
        z0, z1, z2 = self.z
        a0, a1, a2, a3, a4 = self.a
        v, a, g = np.broadcast_arrays(np.asarray(speed, dtype=float),
                                      np.asarray(accel, dtype=float),
                                      np.asarray(grade, dtype=float))
        ma = self.max_acceleration(v, g)
        infeasible = (v >= 0.0) & (a > ma)
        if project:
            a = np.minimum(a, ma)
        v = np.maximum(v, 0.0)
        v2 = v ** 2
        aplus = np.maximum(a, -(p0 + p1 * v + p2 * v2) / (2.0 * (q0 + q1 * np.maximum(v, 1e-12))))
        f = (c0 + c1 * v + c2 * v2 + c3 * v2 * v
             + p0 * a + p1 * a * v + p2 * a * v2
             + q0 * aplus ** 2 + q1 * aplus ** 2 * v
             + z0 * g + z1 * g * v + z2 * g * v2)
        f = np.maximum(f, np.where(v <= self.vc, self.beta0, 0.0))
        a_brake = a0 + a1 * v + a2 * g + a3 * v2 + a4 * v * g
        f = np.where((v > self.vc) & (a <= a_brake), 0.0, f)
        f = np.where((v < 0.1) & (np.abs(a) < 0.01), self.f_idle, f)
        return f, infeasible


CIRCLES_MIDSIZE_SEDAN = CirclesFuelModel(
    name="CIRCLES midBase simplified v1.0 (Khoudari et al. 2023)",
    vehicle="midsize sedan, 1743 kg",
    f_idle=0.1271,
    b=(3.9218, 48.9891, 0.00013964, 8.9036, 6.1892, 0.10048),
    c=(0.19829, 0.021122, 0.0, 2.7801e-05),
    p=(0.23956, 0.0080592, 0.0027737),
    q=(0.0, 0.050556),
    z=(2.5227, 0.76464, 0.0060213),
    vc=5.07, beta0=0.1271,
    a=(-0.15742, -0.00037876, -9.1124, -0.00022957, -0.011559),
    gs2kw=42.36,
)
"""The midsize-sedan model of ``fuel_model_midBase_simplified.m`` v1.0 (2023-09-30)."""


def _clean(value: Any) -> Any:
    """Recursively replace non-finite floats by ``None`` and tuples by lists (JSON-ready)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


@dataclass(frozen=True)
class EnergyReport:
    """Energy and fuel per vehicle (vehicle 0 the leader) and for the platoon.

    Attributes
    ----------
    tractive_energy : tuple of float
        ∫ max(m ξ v, 0) dt, J.
    braking_energy : tuple of float
        ∫ max(−m ξ v, 0) dt, J.
    aero_energy : tuple of float
        ∫ k_a |v + w|² |v| dt, J.
    distance : tuple of float
        x(end) − x(start), m.
    fuel_mass : tuple of float
        ∫ f dt with the fuel model's rate f, kg.
    fuel_energy : tuple of float
        fuel_mass × the model's energy content (42.36 kJ/g), J.
    fuel_volume : tuple of float
        fuel_mass / density, litres (L).
    fuel_per_100km : tuple of float
        fuel_volume per 100 km of the vehicle's distance, L/100 km (NaN if it did not move
        forward).
    fuel_infeasible_time : tuple of float
        Time the requested acceleration exceeded the fuel model's feasible region (projected
        onto it), s (trapezoidal rule on the 0/1 flag).
    platoon_fuel : float
        Σ fuel_volume over all vehicles, L.
    platoon_fuel_per_100km : float
        platoon_fuel / Σ distance × 10⁵ m: litres per 100 vehicle-km, L/100 km.
    fuel_model : str
    fuel_density : float
        kg/m³ (assumed, see module docstring).
    """

    tractive_energy: PerVehicle
    braking_energy: PerVehicle
    aero_energy: PerVehicle
    distance: PerVehicle
    fuel_mass: PerVehicle
    fuel_energy: PerVehicle
    fuel_volume: PerVehicle
    fuel_per_100km: PerVehicle
    fuel_infeasible_time: PerVehicle
    platoon_fuel: float
    platoon_fuel_per_100km: float
    fuel_model: str
    fuel_density: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (lists; non-finite values become ``None``)."""
        return dict(_clean(asdict(self)))


@njit(cache=True, error_model="numpy")
def _fuel_rate(v, a, g, coef):  # type: ignore[no-untyped-def]
    """One sample of :meth:`CirclesFuelModel.rate` (with projection), compiled: the same
    operations in the same order, so the same bits (``tests/test_safety_energy.py`` checks).
    ``coef`` is :func:`_coefficients`. Returns (rate g/s, infeasible)."""
    b1, b2, b3, b4, b5, b6 = coef[0], coef[1], coef[2], coef[3], coef[4], coef[5]
    c0, c1, c2, c3 = coef[6], coef[7], coef[8], coef[9]
    p0, p1, p2 = coef[10], coef[11], coef[12]
    q0, q1 = coef[13], coef[14]
    z0, z1, z2 = coef[15], coef[16], coef[17]
    a0, a1, a2, a3, a4 = coef[18], coef[19], coef[20], coef[21], coef[22]
    vc, beta0, f_idle = coef[23], coef[24], coef[25]
    vp = np.maximum(v, 0.0)
    ma = (np.minimum(b1, b2 / np.maximum(v, 1e-12) - b3 * vp ** 2)
          - np.minimum(b4, b5 + b6 * vp) * g)
    infeasible = (v >= 0.0) & (a > ma)
    a = np.minimum(a, ma)
    v = np.maximum(v, 0.0)
    v2 = v ** 2
    aplus = np.maximum(a, -(p0 + p1 * v + p2 * v2) / (2.0 * (q0 + q1 * np.maximum(v, 1e-12))))
    f = (c0 + c1 * v + c2 * v2 + c3 * v2 * v
         + p0 * a + p1 * a * v + p2 * a * v2
         + q0 * aplus ** 2 + q1 * aplus ** 2 * v
         + z0 * g + z1 * g * v + z2 * g * v2)
    f = np.maximum(f, beta0 if v <= vc else 0.0)
    a_brake = a0 + a1 * v + a2 * g + a3 * v2 + a4 * v * g
    if (v > vc) & (a <= a_brake):
        f = 0.0
    if (v < 0.1) & (np.abs(a) < 0.01):
        f = f_idle
    return f, infeasible


def _coefficients(model: CirclesFuelModel) -> FloatArray:
    """The parameters of ``model`` as one array for :func:`_fuel_rate`."""
    return np.array([*model.b, *model.c, *model.p, *model.q, *model.z, *model.a, model.vc,
                     model.beta0, model.f_idle], dtype=float)


@njit(cache=True, error_model="numpy")
def _integrals(t, v, a, xi, mass, ka, wind, grade, coef):  # type: ignore[no-untyped-def]
    """Per vehicle, the trapezoidal integrals over the samples of the tractive and braking
    power, the aerodynamic power, the fuel rate and the infeasibility flag (rows of the
    result, in that order), accumulated sample by sample as ``np.trapezoid(..., axis=0)``
    does: d (y[k+1] + y[k]) / 2 summed over k in order."""
    n_t, n = v.shape
    out = np.zeros((5, n))
    prev = np.empty(5)
    cur = np.empty(5)
    for j in range(n):  # vehicle by vehicle: the signals are stored one vehicle's samples together
        for k in range(n_t):
            power = mass[j] * xi[k, j] * v[k, j]
            cur[0] = np.maximum(power, 0.0)
            cur[1] = np.maximum(-power, 0.0)
            cur[2] = ka[j] * (v[k, j] + wind[j]) ** 2 * np.abs(v[k, j])
            f, bad = _fuel_rate(v[k, j], a[k, j], grade[j], coef)
            cur[3] = f
            cur[4] = 1.0 if bad else 0.0
            for r in range(5):
                if k > 0:
                    out[r, j] += (t[k] - t[k - 1]) * (cur[r] + prev[r]) / 2.0
                prev[r] = cur[r]
    return out


def _per_100km(litres: float, metres: float) -> float:
    return litres / metres * 1e5 if metres > 0.0 else math.nan


def energy_report(time: FloatArray, position: FloatArray, speed: FloatArray,
                  acceleration: FloatArray, engine_force: FloatArray,
                  vehicles: Sequence[VehicleParameters],
                  fuel_model: CirclesFuelModel = CIRCLES_MIDSIZE_SEDAN,
                  density: float = GASOLINE_DENSITY) -> EnergyReport:
    """Energies and fuel of every vehicle from sampled signals.

    Parameters
    ----------
    time : ndarray, shape (time,)
        s.
    position, speed, acceleration, engine_force : ndarray, shape (time, vehicle)
        x (m), v (m/s), a (m/s²), ξ (m/s²).
    vehicles : sequence of VehicleParameters
        True parameters, vehicle 0 the leader (mass, k_a, wind speed, grade are used).
    fuel_model : CirclesFuelModel
        Default: :data:`CIRCLES_MIDSIZE_SEDAN`.
    density : float
        Fuel density, kg/m³ (default: the assumed :data:`GASOLINE_DENSITY`).

    Returns
    -------
    EnergyReport
    """
    t = np.asarray(time, dtype=float)
    x = np.asarray(position, dtype=float)
    v = np.asarray(speed, dtype=float)
    a = np.asarray(acceleration, dtype=float)
    xi = np.asarray(engine_force, dtype=float)
    mass = np.array([p.mass for p in vehicles])
    ka = np.array([p.aero_coefficient for p in vehicles])
    wind = np.array([p.wind_speed for p in vehicles])
    grade = np.array([p.grade for p in vehicles])

    if t.size < 2:
        sums = np.zeros((5, len(vehicles)))
    else:
        sums = _integrals(t, v, a, xi, mass, ka, wind, grade, _coefficients(fuel_model))
    tractive, braking, aero, fuel_g, infeasible_time = sums
    distance = x[-1] - x[0] if t.size else np.zeros(len(vehicles))
    fuel_kg = fuel_g * 1e-3
    litres = fuel_kg / density * 1e3
    per100 = tuple(_per_100km(float(litres[j]), float(distance[j])) for j in range(len(vehicles)))
    total_l = float(litres.sum())
    return EnergyReport(
        tractive_energy=tuple(float(e) for e in tractive),
        braking_energy=tuple(float(e) for e in braking),
        aero_energy=tuple(float(e) for e in aero),
        distance=tuple(float(d) for d in distance),
        fuel_mass=tuple(float(f) for f in fuel_kg),
        fuel_energy=tuple(float(f) * fuel_model.gs2kw * 1e3 for f in fuel_g),
        fuel_volume=tuple(float(f) for f in litres),
        fuel_per_100km=per100,
        fuel_infeasible_time=tuple(float(s) for s in infeasible_time),
        platoon_fuel=total_l,
        platoon_fuel_per_100km=_per_100km(total_l, float(np.sum(distance))),
        fuel_model=fuel_model.name,
        fuel_density=float(density),
    )
