"""Topology builders, Laplacian, H = L + P, reachability."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from platoonlab import topology as tp
from platoonlab.errors import TopologyError


def test_complete_is_seed_eq42() -> None:
    t = tp.complete(4)
    expected_l = np.array([[3, -1, -1, -1], [-1, 3, -1, -1], [-1, -1, 3, -1], [-1, -1, -1, 3]])
    np.testing.assert_array_equal(t.laplacian, expected_l)
    np.testing.assert_array_equal(t.H, expected_l + np.eye(4))
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(t.H)), [1, 5, 5, 5])


@pytest.mark.parametrize("kind, neighbours", [
    ("predecessor", {1: [0], 2: [1], 3: [2]}),
    ("predecessor-leader", {1: [0], 2: [0, 1], 3: [0, 2]}),
    ("bidirectional", {1: [0, 2], 2: [1, 3], 3: [2]}),
    ("bidirectional-leader", {1: [0, 2], 2: [0, 1, 3], 3: [0, 2]}),
    ("two-predecessor", {1: [0], 2: [0, 1], 3: [1, 2]}),
    ("complete", {1: [0, 2, 3], 2: [0, 1, 3], 3: [0, 1, 2]}),
])
def test_builders_neighbours(kind: str, neighbours: dict[int, list[int]]) -> None:
    t = tp.build(kind, 3)
    for i, expected in neighbours.items():
        assert t.neighbours(i) == expected
    # row sums of H are the pins (L has zero row sums)
    np.testing.assert_allclose(t.H.sum(axis=1), t.pinning)
    assert t.kind == kind


def test_symmetric_flags() -> None:
    assert tp.bidirectional_leader(5).is_symmetric
    assert not tp.predecessor(5).is_symmetric


def test_unreachable_follower_named() -> None:
    adjacency = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0]])
    with pytest.raises(TopologyError, match=r"follower\(s\) 3 "):
        tp.from_matrix(adjacency, [1, 0, 0])


def test_matrix_validation() -> None:
    with pytest.raises(TopologyError, match="non-negative"):
        tp.from_matrix([[0, -1], [1, 0]], [1, 1])
    with pytest.raises(TopologyError, match="shape"):
        tp.from_matrix([[0, 1]], [1, 1])
    with pytest.raises(TopologyError, match="diagonal"):
        tp.from_matrix([[1, 0], [0, 0]], [1, 1])


def test_networkx_roundtrip() -> None:
    t = tp.two_predecessor(5)
    back = tp.from_networkx(t.to_networkx())
    np.testing.assert_array_equal(back.adjacency, t.adjacency)
    np.testing.assert_array_equal(back.pinning, t.pinning)
    undirected = nx.path_graph(4)  # 0-1-2-3, leader 0: bidirectional
    np.testing.assert_array_equal(tp.from_networkx(undirected).H, tp.bidirectional(3).H)


def test_immutable() -> None:
    t = tp.complete(3)
    with pytest.raises(ValueError):
        t.adjacency[0, 1] = 5.0
