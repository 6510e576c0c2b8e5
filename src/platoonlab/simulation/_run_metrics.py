"""The summary numbers of a run (:class:`Metrics`) and their computation from its samples.

:class:`~platoonlab.simulation.SimulationResult` computes them on first access of
``result.metrics`` (not during :func:`~platoonlab.simulate`), from the arrays it holds; the
safety and comfort parts come from :mod:`platoonlab.simulation._safety`. Definitions and sources
are in ``docs/metrics.md``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.quantities import quantity, unit_of
from platoonlab.simulation._energy import _clean
from platoonlab.simulation._safety import (
    StringAmplification,
    central_jerk,
    min_time_to_collision,
    saturation_time,
    string_amplification,
)

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_REPR_FIELDS = ("min_gap", "max_abs_spacing_error", "final_max_abs_spacing_error",
                "settling_time", "growth_rate", "min_ttc", "max_string_amplification")
"""The numbers :meth:`Metrics.__repr__` shows (their units from
:data:`platoonlab.quantities.QUANTITIES`)."""


@dataclass(frozen=True, repr=False)
class Metrics:
    """Summary numbers of a run (SI units). Definitions and sources: ``docs/metrics.md``.

    The desired gap of follower i is R (constant spacing) or R + h v_i with the scenario's
    ``spacing_headway`` h > 0 (constant time headway); "spacing error" is gap minus that.

    Attributes
    ----------
    final_max_abs_spacing_error : float
        max_i |spacing error_i| at the last sample, m.
    max_abs_spacing_error : float
        Over the whole run, m.
    min_gap : float
        Smallest bumper-to-bumper gap, m; ``min_gap_pair`` (front, rear) and ``min_gap_time`` s.
    settling_time : float or None
        First time after which every |spacing error_i| stays below the settling tolerance, s
        (``None`` if it never settles).
    max_abs_acceleration : float
        Over all followers, m/s².
    control_effort : float
        ∫ Σ_i u_i² dt over followers, m²/s⁵.
    growth_rate : float
        Exponential rate of the error envelope (max |position error| in m plus max |speed
        error| in m/s) over the second half of the run, 1/s (negative: converging).
    min_ttc : float
        Smallest time-to-collision over samples and consecutive pairs, s: gap / closing speed
        where the rear vehicle is faster, ``inf`` where it is not, **0 while the vehicles
        overlap** (gap < 0). ``min_ttc_pair`` (front, rear) and ``min_ttc_time`` (s) say where
        (``None`` if no pair ever closes in).
    max_abs_jerk : float
        Peak |jerk| of the followers, m/s³, from the sampled acceleration by central differences
        (a[k+1] − a[k−1]) / (t[k+1] − t[k−1]) at interior samples (NaN with < 3 samples).
    max_abs_command : float
        Peak |u| commanded to the followers: m/s³ for the consensus controller (u = ȧ), m/s² for
        the desired-acceleration baselines.
    max_acceleration, max_deceleration : float
        Peak acceleration and peak deceleration (−a, ≥ 0) of the followers, m/s².
    max_string_amplification : float
        max over followers i = 2 … n of ‖e_i‖∞ / ‖e_{i−1}‖∞ (spacing errors e), dimensionless;
        ≤ 1 means the peak error does not grow along the string (NaN with one follower).
    max_string_amplification_l2 : float
        The same with ‖e‖₂ = (∫ e² dt)^½.
    string_amplification : StringAmplification or None
        Peak and L2 errors per follower and every ratio.
    saturation_time : tuple of float or None
        Time each vehicle's actuator spent at a limit, s (trapezoidal rule on the sampled flag;
        zeros without limits; ``None`` if the integrator did not report the flag although the
        actuator has limits).
    max_saturation_time : float or None
        max over vehicles of ``saturation_time``, s.
    """

    final_max_abs_spacing_error: float
    max_abs_spacing_error: float
    min_gap: float
    min_gap_pair: tuple[int, int]
    min_gap_time: float
    settling_time: float | None
    max_abs_acceleration: float
    control_effort: float
    growth_rate: float
    min_ttc: float = math.inf
    min_ttc_pair: tuple[int, int] | None = None
    min_ttc_time: float | None = None
    max_abs_jerk: float = math.nan
    max_abs_command: float = math.nan
    max_acceleration: float = math.nan
    max_deceleration: float = math.nan
    max_string_amplification: float = math.nan
    max_string_amplification_l2: float = math.nan
    string_amplification: StringAmplification | None = None
    saturation_time: tuple[float, ...] | None = None
    max_saturation_time: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (tuples become lists, non-finite values become ``None``)."""
        out: dict[str, Any] = _clean(asdict(self))
        if self.string_amplification is not None:
            out["string_amplification"]["string_stable"] = self.string_amplification.string_stable
        return out


    @classmethod
    def units(cls) -> dict[str, str]:
        """The UDUNITS unit of every numeric field (``"1"``: dimensionless), from
        :data:`platoonlab.quantities.QUANTITIES` (the one home of the units)."""
        return {f.name: unit_of(f.name) for f in fields(cls)
                if f.type in ("float", "float | None")}

    def __repr__(self) -> str:
        """The headline numbers with units (``to_dict()`` has all of them)."""
        parts = []
        for name in _REPR_FIELDS:
            value = getattr(self, name)
            unit = quantity(name).unit_text
            shown = "None" if value is None else f"{value:.4g}" + (f" {unit}" if unit else "")
            parts.append(f"{name}={shown}")
        return f"Metrics({', '.join(parts)}, ...)"


def row_max_abs(values: FloatArray) -> FloatArray:
    """max_j |values[k, j]| for each row k (exact, so equal to ``np.abs(values).max(axis=1)``).

    Reduced along the rows of the transpose (a copy only if ``values`` is not in Fortran order,
    as a result's signals are): a reduction over a short inner axis (a few vehicles) is about
    ten times slower in NumPy than elementwise maxima of long rows. max |x| = max(max x,
    −min x), without a temporary |x| of the size of ``values``.
    """
    rows = np.ascontiguousarray(values.T)
    # + 0.0: a maximum of zeros may be −0.0 (−min of 0.0), shown as "-0"
    return np.maximum(rows.max(axis=0), -rows.min(axis=0)) + 0.0  # type: ignore[no-any-return]


def _peak(values: FloatArray) -> float:
    return float(values.max()) if values.size else float("nan")


def _settling_time(time: FloatArray, worst: FloatArray, tol: float) -> float | None:
    """First time after which ``worst`` stays at or below ``tol`` (``None``: never)."""
    above = np.flatnonzero(worst > tol)
    if above.size == 0:
        return float(time[0])
    if above[-1] == time.size - 1:
        return None
    return float(time[above[-1] + 1])


def compute_metrics(time: FloatArray, gap: FloatArray, spacing_error: FloatArray,
                    acc: FloatArray, command: FloatArray, *, tol: float, growth: float,
                    speed: FloatArray | None = None, saturated: BoolArray | None = None
                    ) -> Metrics:
    """The :class:`Metrics` of sampled signals (definitions: ``docs/metrics.md``).

    Parameters
    ----------
    time : ndarray, shape (N,)
        Sample times, s.
    gap, spacing_error : ndarray, shape (N, follower)
        Bumper-to-bumper gaps and spacing errors of the followers, m.
    acc, command : ndarray, shape (N, vehicle)
        Accelerations (m/s²) and commands u; column 0 (the leader) is left out.
    tol : float
        Settling tolerance on |spacing error|, m.
    growth : float
        The error envelope's growth rate (1/s), as the divergence classification measured it.
    speed : ndarray, shape (N, vehicle), optional
        Speeds (m/s), for the time-to-collision (without them ``min_ttc`` is NaN).
    saturated : ndarray of bool, shape (N, vehicle), optional
        Actuator-at-a-limit flags (without them the saturation times are ``None``).

    Returns
    -------
    Metrics
    """
    worst = row_max_abs(spacing_error)
    k_min = np.unravel_index(int(np.argmin(gap)), gap.shape)
    u = command[:, 1:]
    effort = float(np.trapezoid((u ** 2).sum(axis=1), time)) if time.size > 1 else 0.0
    a_f = acc[:, 1:]
    ttc = min_time_to_collision(time, gap, speed) if speed is not None else None
    string = string_amplification(time, spacing_error)
    sat = saturation_time(time, saturated) if saturated is not None else None
    return Metrics(
        final_max_abs_spacing_error=float(worst[-1]),
        max_abs_spacing_error=float(worst.max()),
        min_gap=float(gap[k_min]),
        min_gap_pair=(int(k_min[1]), int(k_min[1]) + 1),
        min_gap_time=float(time[k_min[0]]),
        settling_time=_settling_time(time, worst, tol),
        max_abs_acceleration=float(np.abs(a_f).max()),
        control_effort=effort,
        growth_rate=growth,
        min_ttc=ttc.value if ttc is not None else float("nan"),
        min_ttc_pair=ttc.pair if ttc is not None else None,
        min_ttc_time=ttc.time if ttc is not None else None,
        max_abs_jerk=_peak(np.abs(central_jerk(time, a_f))),
        max_abs_command=_peak(np.abs(u)),
        max_acceleration=_peak(a_f),
        max_deceleration=max(0.0, _peak(-a_f)),
        max_string_amplification=string.max_ratio_inf,
        max_string_amplification_l2=string.max_ratio_l2,
        string_amplification=string,
        saturation_time=tuple(float(s) for s in sat) if sat is not None else None,
        max_saturation_time=float(sat.max()) if sat is not None and sat.size else None,
    )
