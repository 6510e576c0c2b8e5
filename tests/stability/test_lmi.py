"""LMI criteria: published values, bounds below the exact margin, statuses, modal Theorem 2."""

from __future__ import annotations

import math
import warnings

import cvxpy as cp
import numpy as np
import pytest

import platoonlab.topology as T
from conftest import STABLE_GAINS
from platoonlab.errors import PlatoonlabInputError
from platoonlab.stability import (
    DelaySystem,
    factorised_delay_margin,
    platoon_matrices,
    theorem2_platoon,
)

warnings.filterwarnings("ignore", message="Solution may be inaccurate")

EXACT = math.acos(-0.9) / math.sqrt(0.19)


@pytest.mark.parametrize(
    ("criterion", "order", "published"),
    [
        ("jensen", None, 4.472),  # Seuret & Gouaisbaut, Automatica 49 (2013), Table 1
        ("wirtinger", None, 6.059),  # idem, Theorem 5
        ("bessel-legendre", 2, 6.165),  # Seuret & Gouaisbaut, SCL 81 (2015), N = 2
    ],
)
def test_classic_published_values(classic, criterion, order, published):
    r = DelaySystem(*classic).max_delay(criterion, order=order)
    assert r.status == "ok"
    assert r.tau == pytest.approx(published, abs=1e-3)
    assert r.tau < EXACT
    lf = r.last_feasible
    assert lf is not None and lf.feasible and lf.max_eig < 0 and lf.min_var_eig > 0


def test_hierarchy_is_monotone(classic):
    sysd = DelaySystem(*classic)
    taus = [sysd.max_delay("bessel-legendre", order=k).tau for k in (0, 1, 2, 3)]
    assert all(a <= b + 1e-4 for a, b in zip(taus, taus[1:], strict=False))
    assert taus[-1] < EXACT


def test_time_varying_monotone_in_rate(classic):
    sysd = DelaySystem(*classic)
    for crit in ("jensen", "wirtinger", "theorem2"):
        t1 = sysd.max_delay(crit, h=0.1).tau
        t5 = sysd.max_delay(crit, h=0.5).tau
        assert 0 < t5 <= t1 + 1e-6 < EXACT


def test_bessel_legendre_time_varying_rejected(classic):
    with pytest.raises(PlatoonlabInputError):
        DelaySystem(*classic).max_delay("bessel-legendre", h=0.2)
    with pytest.raises(PlatoonlabInputError):
        DelaySystem(*classic).max_delay("nonsense")


@pytest.mark.parametrize("kind", ["complete", "predecessor", "predecessor-leader",
                                  "bidirectional", "bidirectional-leader", "two-predecessor"])
def test_lmi_bounds_below_exact_margin(kind):
    top = T.build(kind, 3)
    A0, A1 = platoon_matrices(top.H, *STABLE_GAINS)
    exact = factorised_delay_margin(top, *STABLE_GAINS).tau
    sysd = DelaySystem(A0, A1)
    for crit in ("jensen", "theorem2"):
        r = sysd.max_delay(crit, rtol=1e-3)
        assert r.status == "ok"
        assert 0 < r.tau < exact


def test_unknown_and_missing_solver(classic):
    sysd = DelaySystem(*classic)
    with pytest.raises(PlatoonlabInputError, match="not installed"):
        sysd.lmi("jensen", 1.0, solver="NOSUCHSOLVER")
    if "MOSEK" not in cp.installed_solvers():
        with pytest.raises(PlatoonlabInputError, match="MOSEK"):
            sysd.max_delay("jensen", solver="MOSEK")


@pytest.mark.parametrize("solver", ["CLARABEL", "SCS"])
def test_solver_exception_is_inconclusive(classic, monkeypatch, solver):
    """A solver that raises, through cvxpy (SCS) or on the conic data (Clarabel)."""
    from platoonlab.stability._conic import ConicLmi

    def boom(self, *args, **kwargs):
        raise cp.error.SolverError("simulated failure")

    monkeypatch.setattr(cp.Problem, "solve", boom)
    monkeypatch.setattr(ConicLmi, "solve", boom)
    r = DelaySystem(*classic).lmi("wirtinger", 1.0, solver=solver)
    assert r.status == "inconclusive"
    assert "simulated failure" in r.solver_status
    m = DelaySystem(*classic).max_delay("jensen", solver=solver)
    assert m.tau == 0.0 and m.status == "inconclusive"


def test_scs_agrees(classic):
    r = DelaySystem(*classic).lmi("wirtinger", 5.0, solver="SCS")
    assert r.status == "feasible"
    r2 = DelaySystem(*classic).lmi("wirtinger", 6.5, solver="SCS")
    assert r2.status in ("infeasible", "inconclusive")


def test_seed_theorem2_claim_not_feasible():
    # Seed §5.2: beta = 1.5, complete graph n = 4, tau* = 0.085, h = 0.085 claimed feasible.
    A0, A1 = platoon_matrices(T.complete(4).H, 1.0, 1.0, 1.5)
    r = DelaySystem(A0, A1).lmi("theorem2", 0.085, h=0.085)
    assert r.status == "infeasible"
    assert r.margin < 0


@pytest.mark.parametrize(
    ("top", "gains"),
    [(T.complete(4), (1.0, 1.0, 1.5)), (T.bidirectional_leader(5), (1.0, 1.0, 1.5)),
     (T.bidirectional(3), STABLE_GAINS), (T.complete(6), (1.0, 1.0, 4.0))],
)
def test_modal_matches_full_theorem2(top, gains):
    kx, kv, ka = gains
    modal = theorem2_platoon(top, kx, kv, ka, h=0.085, method="modal", rtol=1e-3)
    assert modal.status == "ok" and modal.n_verified == modal.n_modes
    A0, A1 = platoon_matrices(top.H, kx, kv, ka)
    sysd = DelaySystem(A0, A1)
    assert sysd.lmi("theorem2", 0.97 * modal.tau, h=0.085).status == "feasible"
    assert sysd.lmi("theorem2", 1.03 * modal.tau_upper, h=0.085).status != "feasible"


@pytest.mark.slow
def test_modal_matches_full_bisection():
    top = T.complete(4)
    modal = theorem2_platoon(top, 1.0, 1.0, 1.5, method="modal")
    full = theorem2_platoon(top, 1.0, 1.0, 1.5, method="full")
    assert full.tau == pytest.approx(modal.tau, rel=2e-3)


@pytest.mark.parametrize(("top", "criterion", "beta"),
                         [(T.complete(4), "theorem2", 1.5), (T.complete(4), "wirtinger", 1.5),
                          (T.complete(4), "jensen", 4.0),
                          pytest.param(T.bidirectional_leader(6), "theorem2", 1.5,
                                       marks=pytest.mark.slow),
                          pytest.param(T.bidirectional_leader(6), "wirtinger", 3.0,
                                       marks=pytest.mark.slow)])
def test_modal_bound_is_the_smallest_mode_bound(top, criterion, beta):
    """``modes_max_delay`` bisects one mode and checks the others at its bound: it must agree
    with the minimum of the separate bisections (to their tolerance), whether the mode it
    bisects first binds (Wirtinger, Jensen: the largest λ) or not (Theorem 2 at β = 1.5:
    the smallest λ, of 2 and of 6 distinct modes), and the full LMI must hold at it and fail
    just above."""
    from platoonlab.stability._matrices import mode_matrices
    from platoonlab.stability._modal import modes_max_delay

    modes = np.unique(np.round(np.linalg.eigvalsh(top.H), 9)).tolist()
    separate = min(DelaySystem(*mode_matrices(lam, 1.0, 1.0, beta)).max_delay(criterion).tau
                   for lam in modes)
    tau = modes_max_delay(modes, 1.0, 1.0, beta, criterion)
    assert tau == pytest.approx(separate, rel=2e-4)
    full = DelaySystem(*platoon_matrices(top.H, 1.0, 1.0, beta))
    assert full.lmi(criterion, tau).status == "feasible"
    assert full.lmi(criterion, 1.01 * tau).status != "feasible"


def test_modal_bound_of_a_mode_unstable_without_delay_is_zero():
    from platoonlab.stability._modal import modes_max_delay

    # the third-order mode s^3 + λ(ka s^2 + kv s + kx) is Hurwitz iff λ ka kv > kx: not λ = 1
    assert modes_max_delay([1.0, 5.0], 1.0, 0.5, 1.0, "wirtinger") == 0.0
