"""Seed Theorem 1 (eq. 18)."""

from __future__ import annotations

import numpy as np
import pytest

import platoonlab.topology as T
from platoonlab.errors import PlatoonlabInputError
from platoonlab.stability import factorised_delay_margin, platoon_matrices, theorem1_bound


@pytest.mark.parametrize("beta", [4.0, 1.5])
def test_seed_theorem1(beta):
    top = T.complete(4)
    C0, C1 = platoon_matrices(top.H, 1.0, 1.0, beta)
    r = theorem1_bound(C0, C1, r=2.0)
    exact = factorised_delay_margin(top, 1.0, 1.0, beta).tau
    assert 0 < r.taus["lyapunov"] <= r.taus["sdp"] * (1 + 1e-9)
    assert r.tau == max(r.taus.values()) < exact
    assert r.P is not None and np.all(np.linalg.eigvalsh(r.P) > 0)


def test_theorem1_decreases_in_r():
    C0, C1 = platoon_matrices(T.complete(4).H, 1.0, 1.0, 1.5)
    a = theorem1_bound(C0, C1, r=1.1, methods=("lyapunov",)).tau
    b = theorem1_bound(C0, C1, r=3.0, methods=("lyapunov",)).tau
    assert a > b
    with pytest.raises(PlatoonlabInputError):
        theorem1_bound(C0, C1, r=1.0)


def test_theorem1_unstable():
    C0, C1 = platoon_matrices(T.bidirectional(4).H, 1.0, 1.0, 1.5)
    r = theorem1_bound(C0, C1)
    assert r.tau == 0.0 and "Hurwitz" in r.note
