"""The seed's discrepancies, each with evidence computed here."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from platoonlab.reproduce._format import num
from platoonlab.reproduce._records import Discrepancy
from platoonlab.stability import platoon_matrices
from platoonlab.vehicles import VehicleParameters, acceleration

if TYPE_CHECKING:
    from platoonlab.scenarios import Scenario
    from platoonlab.simulation import SimulationResult
    from platoonlab.stability import ScenarioCertificate


def find_discrepancies(sc: Scenario, r51: SimulationResult | None = None,
                       c51: ScenarioCertificate | None = None,
                       c52: ScenarioCertificate | None = None) -> list[Discrepancy]:
    """Compute the evidence for each discrepancy found in the seed.

    Parameters
    ----------
    sc : Scenario
        ``paper-varying`` (topology of the Λ check).
    r51 : SimulationResult, optional
        The §5.1 run (its minimum gap is quoted).
    c51, c52 : ScenarioCertificate, optional
        Certificates of §5.1 and §5.2 (their bounds and margins are quoted).

    Returns
    -------
    list of Discrepancy
        ``—`` stands for a number whose run or certificate was not given.
    """
    out = []
    v = VehicleParameters()
    coef_045 = v.air_density * v.frontal_area * 0.45 / (2 * v.mass)
    coef_145 = v.air_density * v.frontal_area * 1.45 / (2 * v.mass)
    drag_045 = -float(acceleration(v, 20.0, 0.0)) - v.mechanical_drag / v.mass
    out.append(Discrepancy(
        "Drag coefficient in eq. (41)",
        "§5 lists C_d = 0.45; eq. (41) prints 1.293 × 2.5 × 1.45 / (2 × 1775).",
        f"ρAC_d/(2m) = {coef_045:.4e} 1/m with 0.45 vs {coef_145:.4e} 1/m with 1.45; at "
        f"20 m/s the drag deceleration is {drag_045:.3f} vs {coef_145 * 400:.3f} m/s². Under "
        "exact linearisation the closed loop is the same either way (the throttle cancels "
        "the drag), only the throttle differs.",
        "use C_d = 0.45 (the parameter list)."))
    out.append(Discrepancy(
        "Initial positions and follower numbering",
        "x_i(0) = [0; 10; 30; 50] m with the leader at 70 m and followers numbered from the "
        "leader backwards.",
        "Read in order, follower 1 would start at 0 m behind followers 2–4, and the platoon "
        "would have to pass through itself. With follower 1 at 50 m (the order reversed) no "
        "collision occurs: min gap "
        + (num(r51.metrics.min_gap, "m") if r51 is not None else "—") + " in §5.1.",
        "followers.positions = [50, 30, 10, 0] (follower 1 first)."))
    h = sc.build_topology().H
    c0, c1 = platoon_matrices(h, 1.0, 1.0, 1.5)
    rmat = np.eye(c0.shape[0])
    tau = 0.085
    lam12 = (1 - 0.085) * np.eye(c0.shape[0]) - 2 * tau * (c0 + c1).T @ rmat @ c1
    lam21 = (1 - 0.085) * np.eye(c0.shape[0])
    asym = float(np.linalg.norm(lam12 - lam21.T, 2))
    out.append(Discrepancy(
        "Λ of Theorem 2 (eq. 36) is not symmetric",
        "Λ12 = (1 − h)E − 2τ*(C0 + C1)ᵀRC1 but Λ21 = (1 − h)E, so Λ12 ≠ Λ21ᵀ; 'Λ < 0' is "
        "only defined for a symmetric matrix.",
        f"with E = R = I at the seed's point, ‖Λ12 − Λ21ᵀ‖₂ = {asym:.4g}. The quadratic form "
        "of eq. (39) depends only on the symmetric part, so (Λ12 + Λ21ᵀ)/2 is the matrix the "
        "proof actually needs.",
        "platoonlab uses the symmetric part in both places."))
    out.append(Discrepancy(
        "Theorem 2 is not feasible at τ* = h = 0.085 for β = 1.5",
        "§5.2: 'τ* = 0.085 s together with h = 0.085 … the feasible solutions of G, E, R can "
        "also be given by solving the LMIs'.",
        "largest feasible τ* at h = 0.085: "
        + (num(c52.theorem2_tau, "s") if c52 is not None else "—")
        + " (Clarabel, margin maximised, numpy eigenvalue check). The simulation still "
        "converges: the certificate is conservative, not the platoon unstable (exact "
        "constant-delay margin " + (num(c52.exact_margin, "s") if c52 is not None else "—")
        + ").",
        "report the certificate's own τ*; do not claim 0.085 is certified."))
    out.append(Discrepancy(
        "Theorem 1's τ* = 3.345e-7 s",
        "§5.1: r = 2, τ* = 3.345 × 10⁻⁷ s (P from the LMI toolbox, not given).",
        "with P from the Lyapunov equation and from an SDP that maximises eq. (18): "
        + (num(c51.theorem1_tau, "s") if c51 is not None else "—")
        + "; the exact margin is " + (num(c51.exact_margin, "s") if c51 is not None else "—")
        + ", so eq. (18) is conservative by orders of magnitude.",
        "report our bound with the P that gives it."))
    out.append(Discrepancy(
        "β on the leader's acceleration term: eq. (13) vs eq. (14)",
        "eq. (13) writes −[a_i − a_L] for the leader term (gain 1), eq. (14) and the analysis "
        "(C1 = [−H, −H, −βH]) use β.",
        "the two differ unless β = 1 (§5 uses β = 4 and 1.5).",
        "platoonlab implements eq. (14), the law the theorems analyse."))
    out.append(Discrepancy(
        "Sign of the spacing term",
        "x̃_i = x_i − x_L − R_iL with R_iL = i(R + L) > 0 would put follower i ahead of the "
        "leader.",
        "followers drive behind the leader: the desired position is x_L − i(R + L).",
        "position error x_i + s_i − x_L with slot offset s_i = Σ_{k<i}(R + L_k)."))
    out.append(Discrepancy(
        "Units in §5", "ρ = 1.293 m/s³ and μ(v) = 0.1 without unit.",
        "air density is in kg/m³; μ is a time constant in s.", "kg/m³ and s."))
    return out
