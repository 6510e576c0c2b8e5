"""Exact delay margins: factorised vs general delay system, spectral roots, closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

import platoonlab.topology as T
from conftest import STABLE_GAINS
from platoonlab.errors import PlatoonlabInputError
from platoonlab.stability import (
    DelaySystem,
    closed_form_eigenvalues,
    factorised_delay_margin,
    h_eigenvalues,
    mode_delay_margins,
    platoon_matrices,
)

BUILDERS = ["complete", "predecessor", "predecessor-leader", "bidirectional",
            "bidirectional-leader", "two-predecessor"]


def test_classic_exact_margin(classic):
    # Closed form: the crossing is at omega = sqrt(0.19) with cos(omega tau) = -0.9
    # (Seuret & Gouaisbaut 2013, Table 1: analytical delay margin 6.1725).
    expected = math.acos(-0.9) / math.sqrt(0.19)
    sysd = DelaySystem(*classic)
    for method in ("kronecker", "scan"):
        m = sysd.exact_margin(method=method)
        assert m.tau == pytest.approx(expected, abs=1e-6)
        assert m.critical_frequency == pytest.approx(math.sqrt(0.19), abs=1e-8)
        assert m.verified is True


def test_rightmost_roots_around_margin(classic):
    sysd = DelaySystem(*classic)
    tau = sysd.exact_margin().tau
    below = sysd.rightmost_roots(0.95 * tau)
    above = sysd.rightmost_roots(1.05 * tau)
    assert below.stable and np.all(below.roots.real < 0)
    assert np.any(above.roots.real > 0)
    assert np.all(below.residuals < 1e-10)


def test_rightmost_roots_tau_zero(classic):
    r = DelaySystem(*classic).rightmost_roots(0.0)
    ev = np.linalg.eigvals(classic[0] + classic[1])
    assert sorted(r.roots.real) == pytest.approx(sorted(ev.real))


def test_delay_system_validation():
    with pytest.raises(PlatoonlabInputError):
        DelaySystem(np.eye(2), np.eye(3))
    with pytest.raises(PlatoonlabInputError):
        DelaySystem(np.ones((2, 3)), np.ones((2, 3)))
    with pytest.raises(PlatoonlabInputError):
        DelaySystem(np.array([[np.nan]]), np.array([[1.0]]))


def _scalar_mode_margin(lam, kx, kv, ka):
    """Margin of one mode s³ + λ(k_a s² + k_v s + k_x) e^{−sτ} = 0 from its crossing
    frequency (ω⁶ = λ²((k_x − k_a ω²)² + k_v² ω²)) and phase, by hand."""
    from scipy.optimize import brentq

    w = brentq(lambda w: w**6 - lam**2 * ((kx - ka * w * w) ** 2 + (kv * w) ** 2),
               1e-6, 100.0, xtol=1e-15, rtol=1e-15)
    z = 1j * w**3 / (lam * (kx - ka * w * w + 1j * kv * w))
    return (-np.angle(z) % (2 * np.pi)) / w, w


@pytest.mark.parametrize("kind", BUILDERS)
def test_factorised_matches_full_system(kind):
    """The factorised margin equals the full 3n system's. Where H is defective (predecessor
    chains: a repeated real eigenvalue with a Jordan block, so the 3n system has Jordan blocks
    too) the full system's crossing is ill-conditioned: a perturbation of size ε moves such
    roots by O(ε^(1/m)), and LAPACK builds differ there by ~2e-7 relative. For those the
    factorised margin is checked against the smallest mode margin computed by hand instead,
    and the full system to 1e-5."""
    top = T.build(kind, 4)
    gains = STABLE_GAINS
    fac = factorised_delay_margin(top, *gains)
    full = DelaySystem(*platoon_matrices(top.H, *gains)).exact_margin()
    assert fac.delay_free_stable and full.delay_free_stable
    assert full.verified is True
    eig, vec = np.linalg.eig(top.H)
    if np.linalg.cond(vec) < 1e8:
        assert fac.tau == pytest.approx(full.tau, rel=1e-7)
        assert fac.critical_frequency == pytest.approx(full.critical_frequency, rel=1e-6)
    else:
        assert np.allclose(eig.imag, 0.0)
        tau, w = min(_scalar_mode_margin(lam, *gains) for lam in np.unique(eig.real.round(9)))
        assert fac.tau == pytest.approx(tau, rel=1e-12)
        assert fac.critical_frequency == pytest.approx(w, rel=1e-12)
        assert fac.tau == pytest.approx(full.tau, rel=1e-5)


@pytest.mark.parametrize("kind", ["complete", "bidirectional-leader", "predecessor"])
def test_rightmost_roots_platoon(kind):
    top = T.build(kind, 4)
    A0, A1 = platoon_matrices(top.H, 1.0, 1.0, 1.5)
    tau = factorised_delay_margin(top, 1.0, 1.0, 1.5).tau
    sysd = DelaySystem(A0, A1)
    assert sysd.rightmost_roots(0.95 * tau).stable
    assert sysd.rightmost_roots(1.05 * tau).max_real > 0


def test_directed_complex_eigenvalues():
    # a directed cycle 1 -> 2 -> 3 -> 1 plus a pin on follower 1: complex eigenvalues of H
    K = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]])
    top = T.from_matrix(K, [1.0, 0.0, 0.0])
    lam = h_eigenvalues(top.H)
    assert np.any(np.abs(lam.imag) > 1e-3)
    gains = (0.2, 1.0, 3.0)
    fac = factorised_delay_margin(top, *gains)
    full = DelaySystem(*platoon_matrices(top.H, *gains)).exact_margin()
    assert fac.delay_free_stable
    assert fac.tau == pytest.approx(full.tau, rel=1e-7)
    assert full.verified is True


def test_unstable_without_delay():
    # bidirectional(4) with the seed's beta = 1.5 has lambda_min ~ 0.12 < kx/(ka kv) = 2/3
    top = T.bidirectional(4)
    m = factorised_delay_margin(top, 1.0, 1.0, 1.5)
    assert not m.delay_free_stable and m.tau == 0.0
    assert DelaySystem(*platoon_matrices(top.H, 1.0, 1.0, 1.5)).exact_margin().tau == 0.0


@pytest.mark.parametrize("kind", BUILDERS)
def test_closed_form_eigenvalues(kind):
    for n in (1, 2, 7):
        dense = np.sort(np.linalg.eigvals(T.build(kind, n).H).real)
        assert closed_form_eigenvalues(kind, n) == pytest.approx(dense, abs=1e-9)


def test_received_mode_matrices():
    top = T.predecessor_leader(3)
    A0, A1 = platoon_matrices(top.H, 1.0, 2.0, 3.0, states="received")
    # own-state feedback uses D + P, received terms use K; A0 + A1 equals the "all" C0 + C1
    C0, C1 = platoon_matrices(top.H, 1.0, 2.0, 3.0)
    assert np.allclose(A0 + A1, C0 + C1)
    assert np.allclose(A1[6:, :3], 1.0 * top.adjacency)


def test_large_platoon():
    """100,000 followers through the vectorised per-mode margins (its speed is a benchmark
    row, ``benchmarks/bench_stability.py``, not asserted here)."""
    ev = closed_form_eigenvalues("bidirectional-leader", 100_000)
    m = mode_delay_margins(ev, 1.0, 1.0, 1.5)
    # all modes lie in [1, 5); the per-mode margin for lambda -> 5 is the complete-graph
    # critical mode (computed independently on the full 3n system in
    # test_factorised_matches_full_system style):
    ref = DelaySystem(*platoon_matrices(T.complete(4).H, 1.0, 1.0, 1.5)).exact_margin().tau
    assert m.tau == pytest.approx(ref, rel=1e-6)
