r"""Baseline platoon controllers from the literature, each as its authors specify it.

The seed (Yang et al. 2019, §5.3) compares its consensus controller with a robust H∞ design
whose gains cannot be recovered. These are documented, widely used alternatives, with their
published / Plexe default gains (never retuned). All three output a *desired acceleration*
:math:`a_{des,i}` for followers ``i = 1..n``; :mod:`platoonlab.simulation._baseline_sim` drives the
seed's nonlinear vehicles with it (see ``docs/baselines.md``).

Conventions (as in the rest of platoonlab): vehicle 0 is the leader, ``x`` is the front-bumper
position (m), ``lengths[k]`` is vehicle k's body length (m), so the bumper-to-bumper gap ahead of
follower i is :math:`g_i = x_{i-1} - x_i - L_{i-1}`.

Each controller method receives two :class:`Signals` snapshots over all vehicles:

* ``own`` — the values *now* (own radar gap, own speed and acceleration, radar relative speed,
  own controller state);
* ``rx`` — what was *received* over the wireless link, i.e. the other vehicles' states at
  :math:`t - \tau(t)`.

Each controller documents which entries of ``rx`` it uses: those are the delayed ones.

The implementations were written from the papers' equations, and checked against the
open-source implementation in Plexe (``MSCFModel_CC.cpp``, ``CC_VehicleVariables.cpp`` of
``michele-segata/plexe-sumo``, also in ``eclipse-sumo/sumo``); no code is taken from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar, NamedTuple

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

__all__ = ["BaselineController", "PathCACC", "PlexeConsensus", "PloegCACC", "Signals"]


class Signals(NamedTuple):
    """A snapshot of the platoon, arrays over vehicles 0..n (0 the leader).

    Attributes
    ----------
    position : ndarray
        Front-bumper positions x, m.
    speed : ndarray
        v, m/s.
    acceleration : ndarray
        Actual accelerations a = ξ − resistance(v), m/s².
    control : ndarray
        Controller states: Ploeg's u_i (m/s²) for followers; entry 0 is the leader's actual
        acceleration (the leader runs no desired-acceleration controller). Zeros for
        controllers without state.
    """

    position: FloatArray
    speed: FloatArray
    acceleration: FloatArray
    control: FloatArray


class BaselineController:
    """Interface shared by the baselines (a mixin of the frozen dataclasses below)."""

    name: ClassVar[str] = "baseline"
    reference: ClassVar[str] = ""
    has_state: ClassVar[bool] = False
    delayed_inputs: ClassVar[str] = ""

    def desired_gap(self, speed: FloatArray, leader_speed: float, spacing_gap: float,
                    lengths: FloatArray) -> FloatArray:
        """Desired bumper gaps ahead of followers 1..n at the given follower speeds (m)."""
        raise NotImplementedError

    def desired_acceleration(self, own: Signals, rx: Signals, lengths: FloatArray,
                             spacing_gap: float, age: float) -> FloatArray:
        """a_des (m/s²) of followers 1..n; ``age`` = τ(t), the age of the received data (s)."""
        raise NotImplementedError

    def state_rate(self, own: Signals, rx: Signals, lengths: FloatArray,
                   spacing_gap: float) -> FloatArray:
        """d/dt of the controller states of followers 1..n (only if ``has_state``)."""
        raise NotImplementedError


def _gaps(position: FloatArray, lengths: FloatArray) -> FloatArray:
    """Bumper-to-bumper gaps g_i = x_{i−1} − x_i − L_{i−1}, i = 1..n (m)."""
    return position[:-1] - position[1:] - lengths[:-1]


@dataclass(frozen=True)
class PathCACC(BaselineController):
    r"""PATH cooperative adaptive cruise control, constant spacing (Rajamani).

    .. math::

        a_{des,i} = \alpha_1 a_{i-1} + \alpha_2 a_0 + \alpha_3 (v_i - v_{i-1})
                    + \alpha_4 (v_i - v_0) + \alpha_5 \varepsilon_i,\qquad
        \varepsilon_i = x_i - x_{i-1} + L_{i-1} + g_{des} = g_{des} - g_i,

    with :math:`\alpha_1 = 1 - C_1`, :math:`\alpha_2 = C_1`,
    :math:`\alpha_3 = -(2\xi - C_1(\xi + \sqrt{\xi^2 - 1}))\omega_n`,
    :math:`\alpha_4 = -C_1(\xi + \sqrt{\xi^2 - 1})\omega_n`, :math:`\alpha_5 = -\omega_n^2`.

    Information: the gap :math:`g_i` is the own radar measurement (current); own speed is
    current; the predecessor's speed and acceleration and the leader's speed and acceleration
    are received over the link (delayed, read at :math:`t - \tau(t)`), as in Plexe where the
    CACC overwrites the radar's predecessor speed by the communicated one.

    The accelerations are the *actual* accelerations of the transmitting vehicles, as in
    Rajamani's eq. (7.39). (Plexe can instead transmit the controller's desired acceleration,
    its ``useControllerAcceleration`` default; with a first-order actuator lag these differ by
    the lag. Not implemented here: it would nest delays of delays.)

    Parameters
    ----------
    c1 : float
        C1, weight of the leader's acceleration, dimensionless (Plexe default 0.5).
    xi : float
        ξ, damping ratio, >= 1 (Plexe default 1).
    omega_n : float
        ω_n, bandwidth, rad/s (Plexe default 0.2).
    gap : float or None
        Desired bumper gap g_des, m. None: the scenario's ``spacing_gap`` R (Plexe's default
        ``ccsp`` is 5 m; the seed's R is 20 m).

    References
    ----------
    R. Rajamani, *Vehicle Dynamics and Control*, 2nd ed., Springer 2012, §7.8 (eq. 7.39);
    R. Rajamani, H.-S. Tan, B. K. Law, W.-B. Zhang, "Demonstration of integrated longitudinal
    and lateral control for the operation of automated vehicles in platoons", IEEE TCST 8(4),
    2000. Defaults as in Plexe, ``MSCFModel_CC`` (C1 = 0.5, ξ = 1, ω_n = 0.2).
    """

    c1: float = 0.5
    xi: float = 1.0
    omega_n: float = 0.2
    gap: float | None = None

    name: ClassVar[str] = "path-cacc"
    reference: ClassVar[str] = ("Rajamani, Vehicle Dynamics and Control (2012) eq. 7.39; "
                                "Rajamani et al., IEEE TCST 8(4) 2000; Plexe CACC defaults")
    delayed_inputs: ClassVar[str] = "v_{i-1}, a_{i-1}, v_0, a_0 (received); gap, v_i current"

    def __post_init__(self) -> None:
        if not self.xi >= 1.0:
            raise ValueError("PathCACC: xi must be >= 1 (sqrt(xi^2 - 1) real)")

    @property
    def alphas(self) -> tuple[float, float, float, float, float]:
        """(α1, α2, α3, α4, α5) from C1, ξ, ω_n."""
        root = self.xi + math.sqrt(self.xi * self.xi - 1.0)
        return (1.0 - self.c1, self.c1,
                -(2.0 * self.xi - self.c1 * root) * self.omega_n,
                -self.c1 * root * self.omega_n,
                -self.omega_n ** 2)

    def _gap(self, spacing_gap: float) -> float:
        return spacing_gap if self.gap is None else float(self.gap)

    def desired_gap(self, speed: FloatArray, leader_speed: float, spacing_gap: float,
                    lengths: FloatArray) -> FloatArray:
        return np.full(np.asarray(speed).shape, self._gap(spacing_gap))

    def desired_acceleration(self, own: Signals, rx: Signals, lengths: FloatArray,
                             spacing_gap: float, age: float) -> FloatArray:
        a1, a2, a3, a4, a5 = self.alphas
        eps = self._gap(spacing_gap) - _gaps(own.position, lengths)
        v = own.speed[1:]
        return (a1 * rx.acceleration[:-1] + a2 * rx.acceleration[0]
                + a3 * (v - rx.speed[:-1]) + a4 * (v - rx.speed[0]) + a5 * eps)


@dataclass(frozen=True)
class PloegCACC(BaselineController):
    r"""Ploeg's CACC, constant time-headway spacing, one-vehicle look-ahead.

    Spacing policy :math:`d_{r,i} = r + h v_i`; spacing error
    :math:`e_i = (x_{i-1} - x_i - L_{i-1}) - (r + h v_i)`, so
    :math:`\dot e_i = v_{i-1} - v_i - h a_i`. The controller state :math:`u_i` (the desired
    acceleration) obeys

    .. math::

        \dot u_i = \frac{1}{h}\left(-u_i + k_p e_i + k_d \dot e_i + u_{i-1}(t - \tau(t))\right),

    and the command is :math:`a_{des,i} = u_i`.

    Information: gap and predecessor speed come from the own radar (current), own speed and
    acceleration are current; only the predecessor's controller state :math:`u_{i-1}` is
    received (delayed). For follower 1 the leader runs no such controller: its actual
    acceleration :math:`a_0(t - \tau)` is received as :math:`u_0`.

    Parameters
    ----------
    time_headway : float
        h, s (Plexe default 0.5).
    kp : float
        k_p, 1/s² (Plexe default 0.2).
    kd : float
        k_d, 1/s (Plexe default 0.7).
    standstill : float or None
        r, m. None: the scenario's ``spacing_gap`` R, so the standstill gap is R (Plexe uses
        2 m). At 20 m/s the desired gap is then R + 10 m.

    References
    ----------
    J. Ploeg, B. T. M. Scheepers, E. van Nunen, N. van de Wouw, H. Nijmeijer, "Design and
    experimental evaluation of cooperative adaptive cruise control", IEEE ITSC 2011,
    pp. 260–265. Defaults as in Plexe, ``MSCFModel_CC`` (h = 0.5 s, k_p = 0.2, k_d = 0.7).
    """

    time_headway: float = 0.5
    kp: float = 0.2
    kd: float = 0.7
    standstill: float | None = None

    name: ClassVar[str] = "ploeg-cacc"
    reference: ClassVar[str] = ("Ploeg, Scheepers, van Nunen, van de Wouw, Nijmeijer, "
                                "IEEE ITSC 2011; Plexe PLOEG defaults")
    has_state: ClassVar[bool] = True
    delayed_inputs: ClassVar[str] = "u_{i-1} (received); gap, v_{i-1} (radar), v_i, a_i current"

    def __post_init__(self) -> None:
        if not self.time_headway > 0.0:
            raise ValueError("PloegCACC: time_headway must be > 0 s")

    def _r(self, spacing_gap: float) -> float:
        return spacing_gap if self.standstill is None else float(self.standstill)

    def desired_gap(self, speed: FloatArray, leader_speed: float, spacing_gap: float,
                    lengths: FloatArray) -> FloatArray:
        return self._r(spacing_gap) + self.time_headway * np.asarray(speed, dtype=float)

    def spacing_error(self, own: Signals, lengths: FloatArray, spacing_gap: float
                      ) -> tuple[FloatArray, FloatArray]:
        """(e_i, ė_i) of followers 1..n from current radar and own measurements."""
        h = self.time_headway
        e = _gaps(own.position, lengths) - (self._r(spacing_gap) + h * own.speed[1:])
        de = own.speed[:-1] - own.speed[1:] - h * own.acceleration[1:]
        return e, de

    def desired_acceleration(self, own: Signals, rx: Signals, lengths: FloatArray,
                             spacing_gap: float, age: float) -> FloatArray:
        return np.array(own.control[1:], dtype=float)

    def state_rate(self, own: Signals, rx: Signals, lengths: FloatArray,
                   spacing_gap: float) -> FloatArray:
        e, de = self.spacing_error(own, lengths, spacing_gap)
        return (-own.control[1:] + self.kp * e + self.kd * de + rx.control[:-1]) \
            / self.time_headway


# Plexe's default consensus topology (CC_VehicleVariables::defaultK/defaultL): follower 1 hears
# the leader with gain 460; every other follower hears the leader (80) and its predecessor (860).
_PLEXE_FIRST = 460.0
_PLEXE_LEADER = 80.0
_PLEXE_PREDECESSOR = 860.0


@dataclass(frozen=True)
class PlexeConsensus(BaselineController):
    r"""The consensus controller of Santini et al. (INFOCOM 2015) as implemented in Plexe.

    .. math::

        a_{des,i} = \frac{1}{s}\Big[-b\,(v_i - v_0) - \frac{1}{d_i}\sum_{j\ne i}
            k_{ij}\,\big(x_i - \hat x_j - d_{ij}^{*}\big)\Big],\qquad
        \hat x_j = x_j(t-\tau) + \tau\,v_j(t-\tau),

    where the sum runs over the neighbours j of i (d_i their number), :math:`d^{*}_{ij}` is the
    desired signed front-to-front distance, for j ahead of i
    :math:`x_j - x_i = \sum_{k=j}^{i-1} (h\,v_0 + L_k + s_0)` (and the negative for j behind),
    and :math:`s = 1000` is the normalisation of the implementation ("original paper formula":
    gains in N-like units divided by 1000). Defaults of Plexe's ``CC_VehicleVariables``: every
    follower i >= 2 listens to the leader (k = 80) and its predecessor (k = 860), follower 1
    to the leader (k = 460); b = 1800; h = 0.8 s; :math:`s_0` = 15 m in Plexe.

    The received positions are extrapolated by their age τ with the received speeds
    (:math:`\hat x_j`): the paper's "compensation of outdated information", done in Plexe's
    ``_consensus`` with the beacon's time stamp (``predict=False`` disables it). Plexe also
    advances the own position by one simulation step to compensate its discrete actuation;
    in continuous time that step is zero and it is omitted.

    Information: own position and speed are current (GPS, odometry); the leader's speed and
    all neighbours' positions and speeds are received (delayed). No radar is used.

    Parameters
    ----------
    b : float
        Speed-damping gain towards the leader's speed (Plexe 1800; /s gives 1.8 1/s).
    k_first : float
        k_{1,0}, follower 1 to the leader (Plexe 460).
    k_leader : float
        k_{i,0}, i >= 2 (Plexe 80).
    k_predecessor : float
        k_{i,i−1}, i >= 2 (Plexe 860).
    time_headway : float
        h, s, applied to the leader's speed (Plexe 0.8).
    standstill : float or None
        s_0, m. None: the scenario's spacing gap R (Plexe hard-codes 15 m). At 20 m/s the
        desired gap is R + 16 m.
    scale : float
        s, the divisor of the implementation (1000).
    predict : bool
        Extrapolate received positions by their age (Plexe: always).

    References
    ----------
    S. Santini, A. Salvi, A. S. Valente, A. Pescapè, M. Segata, R. Lo Cigno, "A
    consensus-based approach for platooning with inter-vehicular communications", IEEE
    INFOCOM 2015, pp. 1158–1166. Law and defaults from Plexe, ``MSCFModel_CC::_consensus``
    and ``CC_VehicleVariables`` (michele-segata/plexe-sumo, commit 1fddd2c).
    """

    b: float = 1800.0
    k_first: float = _PLEXE_FIRST
    k_leader: float = _PLEXE_LEADER
    k_predecessor: float = _PLEXE_PREDECESSOR
    time_headway: float = 0.8
    standstill: float | None = None
    scale: float = 1000.0
    predict: bool = True

    name: ClassVar[str] = "plexe-consensus"
    reference: ClassVar[str] = ("Santini, Salvi, Valente, Pescapè, Segata, Lo Cigno, "
                                "IEEE INFOCOM 2015; Plexe MSCFModel_CC::_consensus defaults")
    delayed_inputs: ClassVar[str] = ("x_0, v_0, x_{i-1}, v_{i-1} (received); x_i, v_i "
                                     "current")

    def gain_matrix(self, n: int) -> FloatArray:
        """k_{ij} over vehicles 0..n−1 (row 0, the leader, zero); Plexe's default pattern."""
        return _plexe_gains(n, self.k_first, self.k_leader, self.k_predecessor).copy()

    def _s0(self, spacing_gap: float) -> float:
        return spacing_gap if self.standstill is None else float(self.standstill)

    def desired_gap(self, speed: FloatArray, leader_speed: float, spacing_gap: float,
                    lengths: FloatArray) -> FloatArray:
        return np.full(np.asarray(speed).shape,
                       self._s0(spacing_gap) + self.time_headway * float(leader_speed))

    def desired_acceleration(self, own: Signals, rx: Signals, lengths: FloatArray,
                             spacing_gap: float, age: float) -> FloatArray:
        n = own.position.size
        k = _plexe_gains(n, self.k_first, self.k_leader, self.k_predecessor)
        # slot of vehicle k behind the leader: Σ_{m<k} (h v_0 + L_m + s_0), v_0 received
        step = self.time_headway * rx.speed[0] + lengths[:-1] + self._s0(spacing_gap)
        slot = np.concatenate([[0.0], np.cumsum(step)])
        x_hat = rx.position + age * rx.speed if self.predict else rx.position
        # Σ_j k_ij (x_i − x̂_j − (slot_j − slot_i)) = (Σ_j k_ij)(x_i + slot_i) − Σ_j k_ij (x̂_j + slot_j)
        rows = k[1:]
        coupling = rows.sum(axis=1) * (own.position[1:] + slot[1:]) - rows @ (x_hat + slot)
        degree = np.maximum((rows != 0.0).sum(axis=1), 1)
        return (-self.b * (own.speed[1:] - rx.speed[0]) - coupling / degree) / self.scale


@lru_cache(maxsize=64)
def _plexe_gains(n: int, first: float, leader: float, predecessor: float) -> FloatArray:
    k = np.zeros((n, n))
    if n > 1:
        k[1, 0] = first
    for i in range(2, n):
        k[i, 0] = leader
        k[i, i - 1] = predecessor
    k.setflags(write=False)
    return k
