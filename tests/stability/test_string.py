"""String stability of predecessor-type platoons."""

from __future__ import annotations

import numpy as np
import pytest

import platoonlab.topology as T
from platoonlab.stability import (
    DelaySystem,
    StringInstabilityWarning,
    mode_matrices,
    string_gain,
    string_stability,
)


def chain_ratio(top, omega, tau, kx, kv, ka):
    """|E_n / E_1| from the full chain: (s^3 I + q e^{-s tau} H) X = q e^{-s tau} b X0."""
    n = top.n_followers
    out = []
    for w in omega:
        s = 1j * w
        q = ka * s**2 + kv * s + kx
        e = np.exp(-s * tau)
        X = np.linalg.solve(s**3 * np.eye(n) + q * e * top.H, q * e * top.pinning)
        pos = np.concatenate([[1.0], X])  # leader X0 = 1
        E = np.diff(pos)
        out.append(abs(E[-1] / E[0]))
    return np.array(out)


def test_pf_asymptotically_stable_but_string_unstable():
    top = T.predecessor(32)
    kx, kv, ka, tau = 1.0, 1.0, 2.0, 0.05
    # asymptotic stability from characteristic roots: H is triangular with eigenvalue 1, so
    # the roots are those of the single mode (3x3 delay system)
    C0m, C1m = mode_matrices(1.0, kx, kv, ka)
    roots = DelaySystem(np.real(C0m), np.real(C1m)).rightmost_roots(tau)
    assert roots.stable
    with pytest.warns(StringInstabilityWarning):
        ss = string_stability(top, tau, kx, kv, ka)
    assert ss.applicable and ss.string_stable is False and ss.asymptotically_stable
    assert ss.peak_gain > 1.5
    # independent check: frequency response of the whole chain
    ratio = chain_ratio(top, np.array([ss.peak_frequency]), tau, kx, kv, ka)
    assert ratio[0] > 1e6
    assert ratio[0] == pytest.approx(ss.peak_gain**31, rel=1e-6)


def test_plf_string_stable_matches_chain():
    top = T.predecessor_leader(6)
    kx, kv, ka, tau = 1.0, 1.0, 2.0, 0.05
    ss = string_stability(top, tau, kx, kv, ka)
    assert ss.string_stable is True
    grid = np.geomspace(1e-2, 1e2, 200)
    # chain driven by a disturbance on follower 1's input (the leader alone moves every PLF
    # follower identically): E_i / E_{i-1} = Gamma for i >= 3
    n = top.n_followers
    ratios: list[float] = []
    for w in grid:
        s = 1j * w
        q = ka * s**2 + kv * s + kx
        X = np.linalg.solve(s**3 * np.eye(n) + q * np.exp(-s * tau) * top.H, np.eye(n)[0])
        E = np.diff(np.concatenate([[0.0], X]))
        ratios.append(abs(E[-1] / E[1]) ** (1 / (n - 2)))
    r = np.array(ratios)
    assert r == pytest.approx(string_gain("predecessor-leader", grid, tau, kx, kv, ka),
                              rel=1e-8)
    assert r.max() <= ss.peak_gain + 1e-9


def test_tpf_growth_matches_chain():
    top = T.two_predecessor(40)
    kx, kv, ka, tau = 1.0, 1.0, 2.0, 0.05
    ss = string_stability(top, tau, kx, kv, ka, warn=False)
    assert ss.applicable
    w = np.array([ss.peak_frequency])
    # growth per vehicle of the full chain tends to the largest root modulus |mu|
    n = top.n_followers
    s = 1j * w[0]
    q = ka * s**2 + kv * s + kx
    e = np.exp(-s * tau)
    X = np.linalg.solve(s**3 * np.eye(n) + q * e * top.H, q * e * top.pinning)
    E = np.abs(np.diff(np.concatenate([[1.0], X])))
    assert (E[-1] / E[-11]) ** 0.1 == pytest.approx(ss.peak_gain, rel=1e-3)


def test_not_applicable():
    ss = string_stability(T.complete(4), 0.01)
    assert not ss.applicable and ss.string_stable is None
