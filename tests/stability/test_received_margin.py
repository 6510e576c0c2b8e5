"""The exact margin with only the received states delayed (``states = "received"``), against
truths computed outside the crossing search.

Two defects an outside check found (reported margins, before the fix):

* complete graph, 6 followers: 0.435 s. A repeated mode makes the characteristic matrix
  exactly singular at a root off the axis (s = -0.765 + 0.969j at τ = 0.435 s); the
  refinement took that singularity for a crossing. True margin 2.358 s.
* bidirectional-leader, 7 followers: 3.305 s (the loop is unstable from 1.475 s to about
  2.9 s). At the crossing frequency 1.7166 rad/s two generalised eigenvalues z lie on the unit
  circle, one per delay; the scan kept only the closest one. True margin 1.475 s.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from platoonlab.stability import platoon_margin, rightmost_roots
from platoonlab.stability._matrices import platoon_matrices
from platoonlab.topology import build

KX, KV, KA = 1.2, 1.4, 1.0


def scalar_mode_margin(own: float, mu: float) -> float:
    """Smallest τ > 0 with a root s = jω of s³ + own·q(s) − μ·q(s)·e^{−sτ},
    q = k_a s² + k_v s + k_x: |s³ + own·q| = |μ q| by bracketing on a fine grid, then the
    phase (written from the quasi-polynomial, not from platoonlab)."""
    def q(w: float) -> complex:
        s = 1j * w
        return complex(KA * s * s + KV * s + KX)

    def excess(w: float) -> float:
        s = 1j * w
        return abs(s**3 + own * q(w)) - abs(mu * q(w))

    grid = np.linspace(1e-4, 20.0, 40_001)  # |s³| outgrows |q| far below 20 rad/s
    values = np.array([excess(w) for w in grid])
    taus = []
    for k in np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:])):
        w = brentq(excess, grid[k], grid[k + 1], xtol=1e-15)
        s = 1j * w
        ratio = (s**3 + own * q(w)) / (mu * q(w))  # = e^{-jωτ}
        taus.append(float(np.mod(-np.angle(ratio), 2 * np.pi) / w))
    return min(taus) if taus else np.inf


def test_complete_graph_margin_matches_its_modes() -> None:
    n = 6
    H = build("complete", n).H
    # received mode on the complete graph: own weight d = (n - 1) + 1 pin for every follower,
    # the delayed coupling the adjacency (eigenvalues n - 1 once and -1)
    truth = min(scalar_mode_margin(float(n), mu) for mu in (n - 1.0, -1.0))
    got = platoon_margin(H, KX, KV, KA, states="received")
    assert got.delay_free_stable and got.verified is True
    assert got.tau == pytest.approx(truth, rel=1e-9)
    assert truth == pytest.approx(2.358013, abs=2e-6)


@pytest.mark.parametrize("n", [6, pytest.param(7, marks=pytest.mark.slow)])  # 7: 31 s
def test_bidirectional_leader_margin_is_the_first_loss_of_stability(n: int) -> None:
    H = build("bidirectional-leader", n).H
    got = platoon_margin(H, KX, KV, KA, states="received")
    A0, A1 = platoon_matrices(H, KX, KV, KA, states="received")
    # stable at every delay of a grid over (0, margin), unstable just above (rightmost roots:
    # a method independent of the crossing search)
    for tau in np.linspace(0.05, 0.98, 12) * got.tau:
        assert rightmost_roots(A0, A1, float(tau), k=3).stable, tau
    assert not rightmost_roots(A0, A1, 1.02 * got.tau, k=3).stable
    assert got.tau < 1.5  # (1.4847 s for 6 followers, 1.4746 s for 7)
