r"""Safety and comfort metrics of a run, computed from the sampled signals.

Every function here takes the stored samples (not the integrator's internal steps), so what it
reports is what a reader of the CSV/NetCDF output would find. Units are SI throughout.

- **Time-to-collision** (TTC) of the pair (front :math:`i-1`, rear :math:`i`):
  :math:`\mathrm{TTC} = g_i / (v_i - v_{i-1})` when the rear vehicle is faster
  (:math:`v_i > v_{i-1}`) and :math:`g_i \ge 0`; :math:`+\infty` when it is not faster;
  **0 when the vehicles overlap** (:math:`g_i < 0`, a collision, whatever the speeds). This is
  the constant-speed TTC of Hayward (1972), the usual surrogate safety measure of
  car-following studies (e.g. Vogel 2003).
- **Jerk** of a follower: second-order central differences of the sampled acceleration,
  :math:`j_k = (a_{k+1} - a_{k-1}) / (t_{k+1} - t_{k-1})` at the interior samples
  :math:`k = 1 \dots N-2` (the two end samples have no central difference and are left out).
- **String amplification** of spacing errors :math:`e_i` (gap − desired gap of follower
  :math:`i`): :math:`\|e_i\|_\infty / \|e_{i-1}\|_\infty` and
  :math:`\|e_i\|_2 / \|e_{i-1}\|_2` for :math:`i = 2 \dots n`, with
  :math:`\|e\|_2 = (\int e^2\,dt)^{1/2}` by the trapezoidal rule. A ratio ≤ 1 for every
  :math:`i` means the errors do not grow along the string: the simulation-side counterpart of
  (:math:`\mathcal{L}_\infty`- or :math:`\mathcal{L}_2`-) string stability (Swaroop & Hedrick
  1996; Ploeg, van de Wouw & Nijmeijer 2014). It is measured on one run, with that run's
  initial conditions, so it is evidence, not a proof, of string stability.
- **Saturation time** of a vehicle: the integral over time of the 0/1 flag "the actuator is at
  a limit" by the trapezoidal rule, i.e. each interval :math:`[t_k, t_{k+1}]` contributes
  :math:`\tfrac12 (s_k + s_{k+1})(t_{k+1} - t_k)`: a flag that changes between two samples is
  taken to change half-way between them.

References
----------
.. [1] J. C. Hayward, "Near-miss determination through use of a scale of danger", Highway
   Research Record 384 (1972) 24–34.
.. [2] K. Vogel, "A comparison of headway and time to collision as safety indicators",
   Accident Analysis & Prevention 35 (2003) 427–433.
.. [3] D. Swaroop, J. K. Hedrick, "String stability of interconnected systems", IEEE Trans.
   Automatic Control 41 (1996) 349–357.
.. [4] J. Ploeg, N. van de Wouw, H. Nijmeijer, "Lp string stability of cascaded systems:
   application to vehicle platooning", IEEE Trans. Control Syst. Technol. 22 (2014) 786–793.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

INF = math.inf
NAN = math.nan


def time_to_collision(gap: FloatArray, speed: FloatArray) -> FloatArray:
    """TTC of every consecutive pair at every sample, s.

    Parameters
    ----------
    gap : ndarray, shape (time, follower)
        Bumper-to-bumper gap of follower ``i`` (column ``i − 1``) to vehicle ``i − 1``, m.
    speed : ndarray, shape (time, vehicle)
        Speeds, m/s, vehicle 0 the leader.

    Returns
    -------
    ndarray, shape (time, follower)
        gap / (v_rear − v_front) where the rear vehicle is faster and the gap is ≥ 0;
        ``inf`` where it is not faster; ``0`` where the gap is negative (the vehicles overlap).
    """
    gap = np.asarray(gap, dtype=float)
    v = np.asarray(speed, dtype=float)
    closing = v[:, 1:] - v[:, :-1]
    # in the layout of the gaps (a result's are in Fortran order), without gathered copies
    ttc = np.full_like(gap, INF)
    np.divide(gap, closing, out=ttc, where=(closing > 0.0) & (gap >= 0.0))
    np.copyto(ttc, 0.0, where=gap < 0.0)
    return ttc


def central_jerk(time: FloatArray, acceleration: FloatArray) -> FloatArray:
    """Jerk at the interior samples by central differences, m/s³.

    Parameters
    ----------
    time : ndarray, shape (time,)
        Sample times, s (strictly increasing).
    acceleration : ndarray, shape (time, vehicle)
        Sampled accelerations, m/s².

    Returns
    -------
    ndarray, shape (time − 2, vehicle)
        (a[k+1] − a[k−1]) / (t[k+1] − t[k−1]) for k = 1 … N−2 (empty with fewer than 3
        samples).
    """
    t = np.asarray(time, dtype=float)
    a = np.asarray(acceleration, dtype=float)
    if t.size < 3:
        return np.zeros((0, a.shape[1]))
    return (a[2:] - a[:-2]) / (t[2:] - t[:-2])[:, None]


ERROR_FLOOR = 1e-6
"""Spacing errors (m) below this count as zero in the string ratios (round-off of a run at
the default tolerance 1e-9 is orders of magnitude smaller; a real disturbance far larger)."""


def _ratio(num: float, den: float) -> float:
    """num / den with 0/0 → NaN (undefined) and x/0 → inf for x > 0."""
    if den > 0.0:
        return num / den
    return INF if num > 0.0 else NAN


def _nanmax(values: tuple[float, ...]) -> float:
    finite_or_inf = [v for v in values if not math.isnan(v)]
    return max(finite_or_inf) if finite_or_inf else NAN


@dataclass(frozen=True)
class StringAmplification:
    """Growth of spacing errors along the string, follower by follower.

    Attributes
    ----------
    peak_error : tuple of float
        ‖e_i‖∞ = max_t |e_i(t)| for followers i = 1 … n, m.
    l2_error : tuple of float
        ‖e_i‖₂ = (∫ e_i² dt)^½ for followers i = 1 … n (trapezoidal rule), m·s^½.
    ratio_inf : tuple of float
        ‖e_i‖∞ / ‖e_{i−1}‖∞ for i = 2 … n (entry ``i − 2``), dimensionless; NaN for 0/0,
        ``inf`` for x/0; errors below ``ERROR_FLOOR`` (1e-6 m; for the L2 norm 1e-6 m·√T)
        count as 0.
    ratio_l2 : tuple of float
        ‖e_i‖₂ / ‖e_{i−1}‖₂ for i = 2 … n, dimensionless.
    max_ratio_inf, max_ratio_l2 : float
        The largest ratio over i (NaN with fewer than two followers or if all are 0/0).
    worst_follower : int or None
        The follower i whose ∞-norm ratio is largest (``None`` if undefined).
    """

    peak_error: tuple[float, ...]
    l2_error: tuple[float, ...]
    ratio_inf: tuple[float, ...]
    ratio_l2: tuple[float, ...]
    max_ratio_inf: float
    max_ratio_l2: float
    worst_follower: int | None

    @property
    def string_stable(self) -> bool | None:
        """Whether every ∞-norm ratio is ≤ 1 (``None`` if no ratio is defined)."""
        defined = [r for r in self.ratio_inf if not math.isnan(r)]
        if not defined:
            return None
        return all(r <= 1.0 for r in defined)


def string_amplification(time: FloatArray, spacing_error: FloatArray) -> StringAmplification:
    """Peak and L2 spacing errors per follower and their ratios along the string.

    Parameters
    ----------
    time : ndarray, shape (time,)
        Sample times, s.
    spacing_error : ndarray, shape (time, follower)
        e_i = gap_i − desired gap of follower i (column i − 1), m.

    Returns
    -------
    StringAmplification
    """
    e = np.asarray(spacing_error, dtype=float)
    t = np.asarray(time, dtype=float)
    nf = e.shape[1]
    if e.shape[0] == 0:
        peak = tuple(NAN for _ in range(nf))
        l2 = peak
    else:
        peak = tuple(float(x) for x in np.abs(e).max(axis=0))
        if t.size > 1:  # every follower's column at once
            l2 = tuple(float(x) for x in np.sqrt(np.maximum(np.trapezoid(e ** 2, t, axis=0),
                                                            0.0)))
        else:
            l2 = tuple(0.0 for _ in range(nf))
    # errors at the integrator's round-off level are no signal: their ratios would be noise
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    peak_s = [x if x > ERROR_FLOOR else 0.0 for x in peak]
    l2_s = [x if x > ERROR_FLOOR * math.sqrt(span) else 0.0 for x in l2]
    r_inf = tuple(_ratio(peak_s[j], peak_s[j - 1]) for j in range(1, nf))
    r_l2 = tuple(_ratio(l2_s[j], l2_s[j - 1]) for j in range(1, nf))
    max_inf = _nanmax(r_inf)
    worst: int | None = None
    if not math.isnan(max_inf):
        worst = 2 + max(range(len(r_inf)), key=lambda j: -INF if math.isnan(r_inf[j]) else r_inf[j])
    return StringAmplification(peak, l2, r_inf, r_l2, max_inf, _nanmax(r_l2), worst)


def saturation_time(time: FloatArray, saturated: BoolArray) -> FloatArray:
    """Time each vehicle's actuator spent at a limit, s (trapezoidal rule on the 0/1 flag).

    Parameters
    ----------
    time : ndarray, shape (time,)
        Sample times, s.
    saturated : ndarray of bool, shape (time, vehicle)
        Whether vehicle j's actuator was at a limit at sample k.

    Returns
    -------
    ndarray, shape (vehicle,)
        Σ_k ½ (s_k + s_{k+1}) (t_{k+1} − t_k) per vehicle.
    """
    flags = np.asarray(saturated)
    t = np.asarray(time, dtype=float)
    if t.size < 2 or not flags.any():  # no actuator ever at a limit: the integral is 0
        return np.zeros(flags.shape[1])
    return np.asarray(np.trapezoid(flags.astype(float), t, axis=0), dtype=float)


@dataclass(frozen=True)
class TTCResult:
    """The smallest TTC of a run: value (s), pair (front, rear) and time (s)."""

    value: float
    pair: tuple[int, int] | None
    time: float | None


def min_time_to_collision(time: FloatArray, gap: FloatArray, speed: FloatArray) -> TTCResult:
    """The minimum TTC over samples and pairs (``inf``, no pair, if no pair ever closes)."""
    if gap.size == 0:
        return TTCResult(INF, None, None)
    ttc = time_to_collision(gap, speed)
    k, col = np.unravel_index(int(np.argmin(ttc)), ttc.shape)
    value = float(ttc[k, col])
    if not math.isfinite(value):
        return TTCResult(INF, None, None)
    return TTCResult(value, (int(col), int(col) + 1), float(time[k]))
