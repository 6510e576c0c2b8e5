r"""The nonlinear longitudinal vehicle model of the seed (eq. 8) and its exact linearisation.

State of vehicle ``i``: position :math:`x_i` (m, front bumper), speed :math:`v_i` (m/s) and
the engine's specific force :math:`\xi_i` (m/s², engine force divided by mass). Eq. (8):

.. math::

    \dot x = v,\qquad
    m\dot v = m\xi - m g\sin\theta - d_m - k_a (v + w)\,|v + w|,\qquad
    \dot\xi = -\frac{\xi}{\mu(v)} + \frac{\alpha}{m\,\mu(v)},

with :math:`k_a = \rho A C_d/2` and :math:`(v+w)^2\,\mathrm{sgn}(v+w) = (v+w)|v+w|`.
Eq. (9) is the special case :math:`\theta = 0,\ w = 0`.

Exact feedback linearisation (eq. 10). With :math:`a = \dot v` and :math:`\theta, w` constant,

.. math::

    \dot a = \dot\xi - \frac{2 k_a}{m}|v+w|\,a
           = -\frac{\xi}{\mu} + \frac{\alpha}{m\mu} - \frac{2k_a}{m}|v+w|\,a ,

so the throttle :math:`\alpha = m\mu u + m\xi + 2k_a\mu|v+w|\,a` gives :math:`\dot a = u`
(the derivation is in ``docs/model.md``). A controller knows only *nominal* parameters
(:math:`\hat m, \hat k_a, \hat\mu, \hat d_m, \hat\theta, \hat w`); it measures its own speed and
acceleration and estimates :math:`\hat\xi = a + g\sin\hat\theta + \hat d_m/\hat m +
(\hat k_a/\hat m)(v+\hat w)|v+\hat w|`, so with nominal = true the cancellation is exact and with
a mismatch it is not (:func:`throttle_for_jerk`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab import model
from platoonlab.errors import PlatoonlabInputError
from platoonlab.model import VehicleArrays

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class EngineTimeConstant:
    """Engine time constant μ(v) in seconds: a constant or a table over speed.

    Parameters
    ----------
    speeds : tuple of float
        Breakpoints in m/s, strictly increasing (one entry for a constant).
    values : tuple of float
        μ at each breakpoint, s, > 0. Linear interpolation between breakpoints, held constant
        beyond the ends.
    """

    speeds: tuple[float, ...] = (0.0,)
    values: tuple[float, ...] = (0.1,)

    def __post_init__(self) -> None:
        speeds = tuple(float(s) for s in self.speeds)
        values = tuple(float(v) for v in self.values)
        if len(speeds) != len(values) or not speeds:
            raise PlatoonlabInputError("engine time constant: speeds and values differ in length")
        if any(not math.isfinite(v) or v <= 0 for v in values):
            raise PlatoonlabInputError("engine time constant: values must be finite and > 0 s")
        if any(b <= a for a, b in zip(speeds, speeds[1:], strict=False)):
            raise PlatoonlabInputError("engine time constant: speeds must increase strictly")
        object.__setattr__(self, "speeds", speeds)
        object.__setattr__(self, "values", values)

    @classmethod
    def constant(cls, value: float) -> EngineTimeConstant:
        """A speed-independent time constant ``value`` (s)."""
        return cls((0.0,), (float(value),))

    def __call__(self, speed: float | FloatArray) -> Any:
        """μ at ``speed`` (m/s), in s."""
        if len(self.values) == 1:
            return self.values[0] + 0.0 * np.asarray(speed)
        return np.interp(speed, self.speeds, self.values)


@dataclass(frozen=True)
class VehicleParameters:
    """Physical parameters of one vehicle (seed eq. 8), SI units.

    Parameters
    ----------
    mass : float
        m, kg (> 0).
    frontal_area : float
        A, m² (>= 0).
    drag_coefficient : float
        C_d, dimensionless (>= 0). The seed's eq. (41) prints 1.45; its parameter list says 0.45.
    air_density : float
        ρ, kg/m³ (>= 0).
    mechanical_drag : float
        d_m, N (>= 0).
    engine_time_constant : EngineTimeConstant
        μ(v), s.
    length : float
        Body length L, m (> 0).
    grade : float
        Road grade angle θ, rad.
    wind_speed : float
        V_wind, m/s (positive against the direction of travel adds to the relative air speed).
    """

    mass: float = 1775.0
    frontal_area: float = 2.5
    drag_coefficient: float = 0.45
    air_density: float = 1.293
    mechanical_drag: float = 5.0
    engine_time_constant: EngineTimeConstant = field(
        default_factory=lambda: EngineTimeConstant.constant(0.1)
    )
    length: float = 4.5
    grade: float = 0.0
    wind_speed: float = 0.0

    def __post_init__(self) -> None:
        for name in ("mass", "frontal_area", "drag_coefficient", "air_density",
                     "mechanical_drag", "length", "grade", "wind_speed"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise PlatoonlabInputError(f"vehicle: {name} must be a finite number")
            object.__setattr__(self, name, value)
        if self.mass <= 0:
            raise PlatoonlabInputError("vehicle: mass must be > 0 kg")
        if self.length <= 0:
            raise PlatoonlabInputError("vehicle: length must be > 0 m")
        for name in ("frontal_area", "drag_coefficient", "air_density", "mechanical_drag"):
            if getattr(self, name) < 0:
                raise PlatoonlabInputError(f"vehicle: {name} must be >= 0")

    @property
    def aero_coefficient(self) -> float:
        """k_a = ρ A C_d / 2, kg/m (aerodynamic force = k_a (v+w)|v+w|)."""
        return 0.5 * self.air_density * self.frontal_area * self.drag_coefficient

    def replace(self, **changes: Any) -> VehicleParameters:
        """A copy with some parameters changed."""
        return replace(self, **changes)


@functools.lru_cache(maxsize=1024)
def _arrays(p: VehicleParameters) -> VehicleArrays:
    """The parameters of one vehicle as the model's functions take them (vehicle index 0)."""
    return stack((p,))


def _resistance(p: VehicleParameters, speed: Any) -> Any:
    """Resisting specific force g sinθ + d_m/m + (k_a/m)(v+w)|v+w|, m/s² (eq. 8)."""
    return model.resistance(_arrays(p), 0, np.asarray(speed))


def acceleration(p: VehicleParameters, speed: Any, engine_force: Any) -> Any:
    """Acceleration a = ξ − g sinθ − d_m/m − (k_a/m)(v+w)|v+w| of eq. (8), m/s²."""
    return model.acceleration(_arrays(p), 0, np.asarray(speed), np.asarray(engine_force))


def engine_rate(p: VehicleParameters, speed: Any, engine_force: Any, throttle: Any) -> Any:
    """dξ/dt = −ξ/μ(v) + α/(m μ(v)) of eq. (8), m/s³. ``throttle`` α in N."""
    return model.engine_rate(_arrays(p), 0, np.asarray(speed), np.asarray(engine_force),
                             np.asarray(throttle))


def throttle_for_jerk(nominal: VehicleParameters, speed: Any, accel: Any, jerk: Any) -> Any:
    """Throttle α (N) that makes ȧ = ``jerk`` under the ``nominal`` model (eq. 10).

    Parameters
    ----------
    nominal : VehicleParameters
        The parameters the controller believes (may differ from the true vehicle's).
    speed, accel : float or array
        Measured own speed (m/s) and acceleration (m/s²).
    jerk : float or array
        Commanded u = ȧ, m/s³.

    Returns
    -------
    float or array
        α = m̂ μ̂ u + m̂ ξ̂ + 2 k̂_a μ̂ |v + ŵ| a, with ξ̂ = a + resistance(v) under the nominal model.
    """
    return model.throttle_for_jerk(_arrays(nominal), 0, np.asarray(speed), np.asarray(accel),
                                   np.asarray(jerk))


def stack(vehicles: Sequence[VehicleParameters]) -> VehicleArrays:
    """The parameters of ``vehicles`` as the per-vehicle arrays the model's functions and the
    compiled kernel take.

    Each distinct parameter object is read once and its row repeated (a platoon of 10,000
    followers usually shares one or a few)."""
    first: dict[int, int] = {}
    distinct: list[VehicleParameters] = []
    for p in vehicles:
        if first.setdefault(id(p), len(distinct)) == len(distinct):
            distinct.append(p)
    rows = np.array([first[id(p)] for p in vehicles], dtype=np.int64)
    k = max(len(p.engine_time_constant.values) for p in distinct)
    mu_speeds = np.zeros((len(distinct), k))
    mu_values = np.zeros((len(distinct), k))
    mu_len = np.zeros(len(distinct), dtype=np.int64)
    for row, p in enumerate(distinct):
        m = len(p.engine_time_constant.values)
        mu_speeds[row, :m] = p.engine_time_constant.speeds
        mu_values[row, :m] = p.engine_time_constant.values
        mu_len[row] = m

    def column(values: Sequence[float]) -> FloatArray:
        return np.array(values, dtype=float)[rows]

    return VehicleArrays(
        mass=column([p.mass for p in distinct]),
        aero=column([p.aero_coefficient for p in distinct]),
        mech=column([p.mechanical_drag for p in distinct]),
        sin_grade=column([math.sin(p.grade) for p in distinct]),
        wind=column([p.wind_speed for p in distinct]),
        mu_speeds=mu_speeds[rows], mu_values=mu_values[rows], mu_len=mu_len[rows])
