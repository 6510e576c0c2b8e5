"""One-call stability certificate for a platoon scenario."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from platoonlab.stability._margin import DelayMargin, factorised_delay_margin
from platoonlab.stability._matrices import platoon_matrices
from platoonlab.stability._string import StringInstabilityWarning, string_stability
from platoonlab.stability._system import DelaySystem
from platoonlab.stability._theorem1 import theorem1_bound
from platoonlab.stability._theorem2 import theorem2_platoon

__all__ = ["Coverage", "PlatoonCertificate", "certify_platoon", "platoon_margin"]

FULL_LMI_MAX_N = 8
THEOREM1_MAX_N = 40


@dataclass(frozen=True)
class Coverage:
    """Whether the scenario's own delay is covered by each certificate.

    ``None`` means the certificate does not apply (e.g. a time-varying delay for the
    constant-delay margins, or a certificate that was not computed).
    """

    exact_margin: bool | None
    theorem1: bool | None
    theorem2: bool | None

    def to_dict(self) -> dict[str, bool | None]:
        """Plain mapping."""
        return {"exact_margin": self.exact_margin, "theorem1": self.theorem1,
                "theorem2": self.theorem2}


def _f(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return None if math.isnan(x) else x


@dataclass(frozen=True)
class PlatoonCertificate:
    """Delay-stability certificate of a platoon (all delays in s, frequencies in rad/s).

    Attributes
    ----------
    delay_free_stable : bool
    exact_margin : float
        Exact constant-delay margin (s), ``inf`` if none.
    critical_frequency : float
    critical_mode : int or None
    theorem1_tau, theorem2_tau : float or None
        Seed Theorem 1 (constant delay) and Theorem 2 (rate bound ``h``) bounds.
    theorem2_status : str or None
    string_stable : bool or None
    string_peak_gain : float or None
    solver : str
    tau, h : float
        The scenario's delay (s; its maximum for a time-varying delay) and rate bound.
    constant : bool
    states : str
    covered : Coverage
    notes : tuple of str
    """

    delay_free_stable: bool
    exact_margin: float
    critical_frequency: float
    critical_mode: int | None
    theorem1_tau: float | None
    theorem2_tau: float | None
    theorem2_status: str | None
    string_stable: bool | None
    string_peak_gain: float | None
    solver: str
    tau: float
    h: float
    constant: bool
    states: str
    covered: Coverage
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (``inf`` stays a float; ``nan`` becomes ``None``)."""
        return {
            "delay_free_stable": bool(self.delay_free_stable),
            "exact_margin": _f(self.exact_margin),
            "critical_frequency": _f(self.critical_frequency),
            "critical_mode": self.critical_mode,
            "theorem1_tau": _f(self.theorem1_tau),
            "theorem2_tau": _f(self.theorem2_tau),
            "theorem2_status": self.theorem2_status,
            "string_stable": self.string_stable,
            "string_peak_gain": _f(self.string_peak_gain),
            "solver": self.solver,
            "tau": float(self.tau),
            "h": float(self.h),
            "constant": bool(self.constant),
            "states": self.states,
            "covered": self.covered.to_dict(),
            "notes": list(self.notes),
        }

    def summary_lines(self) -> list[str]:
        """Human-readable lines for the CLI."""

        def s(x: float | None, unit: str = " s") -> str:
            return "n/a" if x is None else f"{x:.6g}{unit}"

        kind = "constant" if self.constant else f"time-varying (rate <= {self.h:g})"
        lines = [
            f"scenario delay: {self.tau:.6g} s, {kind}, states delayed: {self.states}",
            f"delay-free stable: {'yes' if self.delay_free_stable else 'NO'}",
            f"exact delay margin: {s(self.exact_margin)} at {s(self.critical_frequency, ' rad/s')}",
            f"Theorem 1 (seed eq. 18): {s(self.theorem1_tau)}",
            f"Theorem 2 (seed eq. 36, h = {self.h:g}): {s(self.theorem2_tau)}"
            f" [{self.theorem2_status}]",
            "string stable: " + ("n/a" if self.string_stable is None else
                                 ("yes" if self.string_stable else "NO")
                                 + f" (peak gain {s(self.string_peak_gain, '')})"),
            "covered: " + ", ".join(f"{k}={'n/a' if v is None else ('yes' if v else 'no')}"
                                    for k, v in self.covered.to_dict().items()),
            f"LMI solver: {self.solver}",
        ]
        lines += [f"note: {n}" for n in self.notes]
        return lines


def platoon_margin(H: Any, kx: float, kv: float, ka: float, states: str = "all") -> DelayMargin:
    """The exact constant-delay margin the certificate reports (one home for both).

    Parameters
    ----------
    H : array_like, shape (n, n)
        ``H = L + P`` of the topology.
    kx, kv, ka : float
        Gains (1/s³, 1/s², 1/s).
    states : {"all", "received"}
        Which states are delayed: all (seed eq. 17; factorised over the eigenvalues of H)
        or only the received ones (general delay system).

    Returns
    -------
    DelayMargin
    """
    if states == "all":
        return factorised_delay_margin(H, kx, kv, ka)
    A0, A1 = platoon_matrices(H, kx, kv, ka, states=states)  # type: ignore[arg-type]
    return DelaySystem(A0, A1).exact_margin()


def certify_platoon(topology: Any, kx: float = 1.0, kv: float = 1.0, ka: float = 1.5,
                    tau: float = 0.0, h: float = 0.0, constant: bool = True,
                    states: str = "all", r: float = 2.0,
                    solver: str = "CLARABEL") -> PlatoonCertificate:
    """Compute every certificate for a platoon scenario.

    Parameters
    ----------
    topology : Topology
    kx, kv, ka : float
        Gains (seed: 1, 1, beta).
    tau : float
        The scenario's delay (s); for a time-varying delay its upper bound.
    h : float
        Bound on the delay derivative (time-varying delay), ``0 <= h < 1``.
    constant : bool
        Whether the scenario's delay is constant.
    states : {"all", "received"}
    r : float
        Razumikhin factor of Theorem 1.
    solver : str

    Returns
    -------
    PlatoonCertificate
    """
    notes: list[str] = []
    Hm = topology.H
    n = Hm.shape[0]
    symmetric = bool(np.array_equal(Hm, Hm.T))
    A0, A1 = platoon_matrices(Hm, kx, kv, ka, states=states)  # type: ignore[arg-type]
    dm = platoon_margin(Hm, kx, kv, ka, states)
    if states != "all":
        notes.append("received mode: margin from the general delay system")
    t1: float | None = None
    t2: float | None = None
    t2_status: str | None = None
    if states != "all":
        notes.append("Theorems 1 and 2 are stated for all states delayed: not computed")
    else:
        if n <= THEOREM1_MAX_N:
            t1 = theorem1_bound(A0, A1, r=r, solver=solver,
                                methods=("lyapunov", "sdp") if n <= 10 else ("lyapunov",)).tau
        else:
            notes.append(f"Theorem 1 skipped for n > {THEOREM1_MAX_N}")
        if symmetric or n <= FULL_LMI_MAX_N:
            res2 = theorem2_platoon(Hm, kx, kv, ka, h=h if not constant else 0.0, solver=solver)
            t2, t2_status = res2.tau, res2.status
            notes.append(f"Theorem 2 by the {res2.method} LMI ({res2.note or res2.status})")
        else:
            notes.append(f"Theorem 2 skipped: H not symmetric and n > {FULL_LMI_MAX_N}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StringInstabilityWarning)
        ss = string_stability(topology, tau, kx, kv, ka, states=states, warn=False)
    if ss.applicable and ss.string_stable is False and tau < dm.tau:
        notes.append("asymptotically stable but string unstable")
    if not constant:
        notes.append("time-varying delay: exact margin and Theorem 1 do not cover it")
    cov = Coverage(
        exact_margin=bool(tau < dm.tau) if constant else None,
        theorem1=(bool(tau < t1) if t1 is not None else None) if constant else None,
        theorem2=bool(tau <= t2) if (t2 is not None and t2 > 0) else
        (False if t2 is not None else None),
    )
    return PlatoonCertificate(
        delay_free_stable=dm.delay_free_stable, exact_margin=dm.tau,
        critical_frequency=dm.critical_frequency, critical_mode=dm.critical_mode,
        theorem1_tau=t1, theorem2_tau=t2, theorem2_status=t2_status,
        string_stable=ss.string_stable, string_peak_gain=ss.peak_gain if ss.applicable else None,
        solver=solver, tau=float(tau), h=float(h), constant=bool(constant), states=states,
        covered=cov, notes=tuple(notes))
