"""String stability of predecessor-type platoons under delay.

Spacing error ``E_i = x_i - x_{i-1} - d`` (m), ``q(s) = ka s^2 + kv s + kx``, edge weight ``w``,
pin ``p``, ``D(s) = e^{-s tau}`` when the vehicle's own state is delayed (``states="all"``)
and 1 otherwise (``"received"``):

* predecessor following (PF): ``E_i = Gamma E_{i-1}``,
  ``Gamma(s) = w q e^{-s tau} / (s^3 + w q D(s))``;
* predecessor-leader following (PLF): with ``xi_i = x_i - x_0 - i d``,
  ``s^3 xi_i = -q [(w+p) xi_i D - w xi_{i-1} e^{-s tau}] - s^3 X_0``; the leader term cancels
  in ``E_i = xi_i - xi_{i-1}`` (i >= 2), so ``Gamma(s) = w q e^{-s tau} / (s^3 + (w+p) q D)``;
* two-predecessor following (TPF): ``(s^3 + 2 w q D) E_i = w q e^{-s tau} (E_{i-1} + E_{i-2})``,
  a two-step recursion; its per-vehicle growth factor at frequency ``omega`` is the largest
  root modulus ``|mu|`` of ``mu^2 - g mu - g = 0``, ``g = w q e^{-s tau}/(s^3 + 2 w q D)``.

String stable iff ``sup_omega |Gamma(j omega)|`` (TPF: ``sup |mu|``) ``<= 1 + 1e-9``
(Ploeg, van de Wouw, Nijmeijer, IEEE TCST 22 (2014) 786-793, for the L2 sense).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize_scalar

from platoonlab._args import got
from platoonlab.errors import ArgumentError
from platoonlab.stability._checks import delay, gains
from platoonlab.stability._checks import states as check_states
from platoonlab.stability._margin import h_eigenvalues, mode_delay_margins

FloatArray = npt.NDArray[np.float64]

__all__ = ["STABLE_BUT_STRING_UNSTABLE", "StringInstabilityWarning", "StringStability",
           "string_gain", "string_stability", "where_stable"]

STRING_KINDS = ("predecessor", "predecessor-leader", "two-predecessor")

STABLE_BUT_STRING_UNSTABLE = "asymptotically stable but string unstable"
"""The note of a loop stable at its delay whose string peak exceeds 1."""


class StringInstabilityWarning(UserWarning):
    """An asymptotically stable platoon amplifies disturbances along the string."""


@dataclass(frozen=True)
class StringStability:
    """String-stability verdict.

    Attributes
    ----------
    applicable : bool
        Whether the topology is a uniform predecessor-type one.
    peak_gain : float
        ``sup_omega`` of the per-vehicle gain (dimensionless; nan if not applicable).
    peak_frequency : float
        Frequency (rad/s) of the peak.
    string_stable : bool or None
        ``peak_gain <= 1 + 1e-9``; None if not applicable.
    asymptotically_stable : bool or None
        ``tau`` below the exact margin (states="all"; None otherwise).
    note : str
    """

    applicable: bool
    peak_gain: float
    peak_frequency: float
    string_stable: bool | None
    asymptotically_stable: bool | None = None
    note: str = ""


def string_gain(kind: str, omega: npt.ArrayLike, tau: float, kx: float = 1.0, kv: float = 1.0,
                ka: float = 1.5, weight: float = 1.0, pin: float = 1.0,
                states: str = "all") -> FloatArray:
    """Per-vehicle spacing-error gain at frequencies ``omega`` (rad/s); see module docstring."""
    kx, kv, ka = gains("string_gain", kx, kv, ka)
    tau = delay("string_gain", tau)
    states = check_states("string_gain", states)
    try:
        w = np.asarray(omega, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError("string_gain", "omega", "must be frequencies (rad/s), "
                                                    f"{got(omega)}") from None
    if not np.all(np.isfinite(w)):
        raise ArgumentError("string_gain", "omega", "entries must be finite")
    s = 1j * w
    q = ka * s**2 + kv * s + kx
    e = np.exp(-s * tau)
    dly = e if states == "all" else 1.0
    if kind == "predecessor":
        return np.asarray(np.abs(weight * q * e / (s**3 + weight * q * dly)))
    if kind == "predecessor-leader":
        return np.asarray(np.abs(weight * q * e / (s**3 + (weight + pin) * q * dly)))
    if kind == "two-predecessor":
        g = weight * q * e / (s**3 + 2 * weight * q * dly)
        disc = np.sqrt(g * g + 4 * g)
        return np.asarray(np.maximum(np.abs((g + disc) / 2), np.abs((g - disc) / 2)))
    raise ValueError(f"no string transfer function for kind {kind!r}")


def _uniform(top: Any) -> tuple[float, float] | None:
    if getattr(top, "topology", 0) is None:  # a builder's PlatoonGraph: uniform by construction
        return float(top.weight), (float(top.pin) if top.kind == "predecessor-leader" else 0.0)
    K = np.asarray(top.adjacency)
    p = np.asarray(top.pinning)
    nz = K[K > 0]
    w = float(nz[0]) if nz.size else float(p[0])
    if nz.size and not np.allclose(nz, w):
        return None
    if top.kind == "predecessor-leader":
        return (w, float(p[0])) if np.allclose(p, p[0]) else None
    return w, 0.0


def string_stability(topology: Any, tau: float, kx: float = 1.0, kv: float = 1.0,
                     ka: float = 1.5, states: str = "all", warn: bool = True,
                     omega_max: float = 1e3) -> StringStability:
    """String stability of a predecessor-type topology at constant delay ``tau`` (s).

    The peak of the gain is located on a log grid ``[1e-4, omega_max]`` rad/s (4000 points)
    and refined by bounded scalar optimisation around the best grid point. Issues a
    :class:`StringInstabilityWarning` if the platoon is asymptotically stable (``tau`` below
    the exact margin, states="all") but string unstable.
    """
    if topology is None:
        raise ArgumentError("string_stability", "topology", "must be a Topology, got None")
    tau = delay("string_stability", tau)
    kx, kv, ka = gains("string_stability", kx, kv, ka)
    states = check_states("string_stability", states)
    kind = getattr(topology, "kind", "")
    if kind not in STRING_KINDS:
        return StringStability(False, math.nan, math.nan, None, None,
                               f"string stability is computed for {', '.join(STRING_KINDS)} only")
    wp = _uniform(topology)
    if wp is None:
        return StringStability(False, math.nan, math.nan, None, None,
                               "non-uniform weights: no single string transfer function")
    w, p = wp
    grid = np.geomspace(1e-4, omega_max, 4000)
    vals = string_gain(kind, grid, tau, kx, kv, ka, w, p, states)
    k = int(np.argmax(vals))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    res = minimize_scalar(lambda x: -float(string_gain(kind, [x], tau, kx, kv, ka, w, p,
                                                       states)[0]),
                          bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    peak, freq = float(vals[k]), float(grid[k])
    if -res.fun > peak:
        peak, freq = float(-res.fun), float(res.x)
    # DC gain: PF and TPF have unit gain at omega -> 0
    dc = float(string_gain(kind, [0.0], tau, kx, kv, ka, w, p, states)[0]) \
        if kind != "two-predecessor" else 1.0
    if dc > peak:
        peak, freq = dc, 0.0
    stable_str = peak <= 1.0 + 1e-9
    asym: bool | None = None
    if states == "all":
        ev = getattr(topology, "eigenvalues", None)
        asym = bool(tau < mode_delay_margins(ev if ev is not None else h_eigenvalues(topology.H),
                                             kx, kv, ka).tau)
    note = ""
    if asym and not stable_str:
        note = STABLE_BUT_STRING_UNSTABLE
        if warn:
            warnings.warn(
                f"{kind}: asymptotically stable at tau = {tau:g} s but string unstable "
                f"(peak gain {peak:.6g} at {freq:.4g} rad/s)", StringInstabilityWarning,
                stacklevel=2)
    return StringStability(True, peak, freq, stable_str, asym, note)


def where_stable(margin: Any, verdict: bool | None, gain: float | None, tau: float
                 ) -> tuple[bool | None, float | None, str]:
    """A string verdict and its peak gain, kept only for a loop asymptotically stable at the
    delay ``tau`` (s).

    The ratio of two spacing errors' frequency responses says how a bounded disturbance
    propagates in steady state; an unstable loop has no steady state (its errors grow
    whatever their ratio), so the verdict does not apply there.

    Parameters
    ----------
    margin : DelayMargin or ClassicMargin
        The loop's exact margin: it is stable at ``tau`` if stable without delay and ``tau``
        is below ``margin.tau`` (s); a NaN margin is not known, and the verdict is kept.
    verdict, gain
        The string verdict and the peak gain (dimensionless) computed for the loop.
    tau : float
        The delay they are computed at, s.

    Returns
    -------
    tuple
        ``(verdict, gain, "")``, or ``(None, None, note)`` for a loop not stable at ``tau``
        that has a verdict.
    """
    unstable = not math.isnan(margin.tau) and not (margin.delay_free_stable and tau < margin.tau)
    if not unstable or verdict is None:  # (no verdict: nothing to withdraw)
        return verdict, gain, ""
    return None, None, (f"n/a: the loop is not asymptotically stable at τ = {tau:g} s (its "
                        "errors grow whatever their ratio)")
