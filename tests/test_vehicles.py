"""The vehicle model (eq. 8) and the exact feedback linearisation (eq. 10)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from platoonlab.vehicles import (
    GRAVITY,
    EngineTimeConstant,
    VehicleParameters,
    acceleration,
    engine_rate,
    throttle_for_jerk,
)

CAR = VehicleParameters(grade=0.03, wind_speed=-4.0,
                        engine_time_constant=EngineTimeConstant((0.0, 20.0, 40.0),
                                                                (0.12, 0.1, 0.08)))


def test_acceleration_is_eq8() -> None:
    v, xi = 17.0, 1.2
    k_a = 1.293 * 2.5 * 0.45 / 2
    expected = xi - GRAVITY * math.sin(0.03) - 5.0 / 1775.0 - k_a / 1775.0 * (v - 4.0) ** 2
    assert acceleration(CAR, v, xi) == pytest.approx(expected, rel=1e-14)


def test_wind_sign_term_against_direction() -> None:
    # a tail wind stronger than the speed pushes the car: (v+w)|v+w| < 0
    p = VehicleParameters(wind_speed=-30.0)
    assert acceleration(p, 10.0, 0.0) > -5.0 / 1775.0


def test_throttle_gives_commanded_jerk_along_trajectory() -> None:
    """Integrate eq. 8 (grade, wind, speed-dependent μ) with α from eq. 10 and a prescribed
    jerk u(t); a(t) from the trajectory must satisfy ȧ = u (checked by differentiating a)."""

    def jerk(t: float) -> float:
        return 0.8 * math.sin(1.3 * t) - 0.2

    def rhs(t: float, s: np.ndarray) -> list[float]:
        _x, v, xi = s
        a = acceleration(CAR, v, xi)
        alpha = throttle_for_jerk(CAR, v, a, jerk(t))
        return [v, a, engine_rate(CAR, v, xi, alpha)]

    xi0 = 0.5 + (acceleration(CAR, 15.0, 0.0) * -1.0)  # a(0) = 0.5 m/s²
    sol = solve_ivp(rhs, (0, 10), [0.0, 15.0, xi0], method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True)
    t = np.linspace(0.5, 9.5, 50)
    dt = 1e-4
    a = lambda tt: acceleration(CAR, sol.sol(tt)[1], sol.sol(tt)[2])  # noqa: E731
    adot = (a(t + dt) - a(t - dt)) / (2 * dt)
    np.testing.assert_allclose(adot, [jerk(tt) for tt in t], atol=1e-6)
    # and the exact solution a(t) = a(0) + ∫ u
    exact = 0.5 + (0.8 / 1.3) * (1 - np.cos(1.3 * t)) - 0.2 * t
    np.testing.assert_allclose(a(t), exact, atol=1e-8)


def test_mismatch_breaks_exact_cancellation() -> None:
    nominal = CAR.replace(mass=1600.0)
    v, a, u = 20.0, 0.3, 1.0
    xi = a + (CAR.mechanical_drag / CAR.mass + GRAVITY * math.sin(CAR.grade)
              + CAR.aero_coefficient / CAR.mass * (v - 4.0) ** 2)
    alpha = throttle_for_jerk(nominal, v, a, u)
    adot = engine_rate(CAR, v, xi, alpha) - 2 * CAR.aero_coefficient / CAR.mass * abs(v - 4) * a
    assert abs(adot - u) > 0.05


@pytest.mark.parametrize("bad", [{"mass": 0.0}, {"mass": -1.0}, {"length": 0.0},
                                 {"mass": float("nan")}, {"frontal_area": -1.0}])
def test_bad_parameters_rejected(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        VehicleParameters(**bad)


def test_engine_time_constant_table() -> None:
    mu = EngineTimeConstant((0.0, 20.0), (0.2, 0.1))
    assert mu(10.0) == pytest.approx(0.15)
    assert mu(50.0) == pytest.approx(0.1)
    with pytest.raises(ValueError):
        EngineTimeConstant((0.0, 0.0), (0.1, 0.1))
