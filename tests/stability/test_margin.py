"""Exact delay margins: factorised vs general delay system, spectral roots, closed forms."""

from __future__ import annotations

import math
import time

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


@pytest.mark.parametrize("kind", BUILDERS)
def test_factorised_matches_full_system(kind):
    top = T.build(kind, 4)
    gains = STABLE_GAINS
    fac = factorised_delay_margin(top, *gains)
    full = DelaySystem(*platoon_matrices(top.H, *gains)).exact_margin()
    assert fac.delay_free_stable and full.delay_free_stable
    assert fac.tau == pytest.approx(full.tau, rel=1e-7)
    assert fac.critical_frequency == pytest.approx(full.critical_frequency, rel=1e-6)
    assert full.verified is True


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


def test_large_platoon_fast():
    ev = closed_form_eigenvalues("bidirectional-leader", 100_000)
    t0 = time.perf_counter()
    m = mode_delay_margins(ev, 1.0, 1.0, 1.5)
    elapsed = time.perf_counter() - t0
    assert elapsed < 1.0
    # all modes lie in [1, 5); the per-mode margin for lambda -> 5 is the complete-graph
    # critical mode (computed independently on the full 3n system in
    # test_factorised_matches_full_system style):
    ref = DelaySystem(*platoon_matrices(T.complete(4).H, 1.0, 1.0, 1.5)).exact_margin().tau
    assert m.tau == pytest.approx(ref, rel=1e-6)
