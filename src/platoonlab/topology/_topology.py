"""Communication topology of a platoon (seed §2.1 and eq. 14).

Vehicles are numbered 0 (the leader) and 1..n (followers, from the leader backwards).
Follower ``i`` listens to follower ``j`` with weight ``adjacency[i-1, j-1] = k_ij >= 0`` and to
the leader with pinning gain ``pinning[i-1] = p_i >= 0``. The Laplacian is
``L = D - K`` (``D`` the in-degrees among followers) and the matrix that governs the closed loop
is ``H = L + P`` with ``P = diag(p)`` (the seed's ``I_n`` is ``P`` with every pin equal to 1).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.errors import TopologyError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class Topology:
    """A weighted, directed communication graph with pins to the leader.

    The links are held sparsely (CSR over receivers: :attr:`indptr`, :attr:`senders`,
    :attr:`weights`), so that a platoon of 10,000 followers on a chain graph costs O(links),
    not O(n²); the dense matrices (:attr:`adjacency`, :attr:`H`) are formed on first use.

    Parameters
    ----------
    adjacency : array_like or scipy.sparse matrix, shape (n, n)
        ``adjacency[i, j] = k_{i+1, j+1}``: the weight with which follower ``i+1`` uses the
        state of follower ``j+1`` (dimensionless, >= 0, zero diagonal).
    pinning : array_like, shape (n,)
        Pinning gain of each follower to the leader (dimensionless, >= 0).
    kind : str
        Name of the builder that made it (for reports).

    Raises
    ------
    TopologyError
        If a weight is negative or not finite, the diagonal is not zero, or a follower has no
        directed path from the leader (the error names the followers).
    """

    indptr: IntArray
    """CSR row pointers over receivers: follower i+1's links are ``indptr[i]:indptr[i+1]``."""
    senders: IntArray
    """The sending follower (0-based) of every link, ascending within a receiver."""
    weights: FloatArray
    """Every link's weight k_ij (> 0)."""
    pinning: FloatArray
    kind: str

    def __init__(self, adjacency: Any, pinning: Any, kind: str = "matrix") -> None:
        pins = np.array(pinning, dtype=float, copy=True).reshape(-1)
        n = pins.size
        if n == 0:
            raise TopologyError("topology: a platoon needs at least one follower")
        rows, cols, data = _entries(adjacency, n)
        if not (np.all(np.isfinite(data)) and np.all(np.isfinite(pins))):
            raise TopologyError("topology: weights must be finite numbers")
        if np.any(data < 0) or np.any(pins < 0):
            raise TopologyError("topology: weights must be non-negative")
        if np.any((rows == cols) & (data != 0)):
            raise TopologyError("topology: adjacency must have a zero diagonal (no self-loops)")
        keep = data != 0
        rows, cols, data = rows[keep], cols[keep], data[keep]
        indptr = np.searchsorted(rows, np.arange(n + 1)).astype(np.int64)
        for name, value in (("indptr", indptr), ("senders", cols.astype(np.int64)),
                            ("weights", data.astype(float)), ("pinning", pins)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "kind", str(kind))
        unreachable = self.unreachable_followers()
        if unreachable:
            names = ", ".join(str(i) for i in unreachable[:20])
            more = f" and {len(unreachable) - 20} more" if len(unreachable) > 20 else ""
            raise TopologyError(
                f"topology: follower(s) {names}{more} have no directed path from the leader "
                "(no pinning gain on any vehicle that can reach them)"
            )

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Topology is immutable: cannot set {name!r}")

    def __repr__(self) -> str:
        return (f"Topology(kind={self.kind!r}, n_followers={self.n_followers}, "
                f"links={self.n_links})")

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, (self.indptr, self.senders, self.weights, self.pinning, self.kind))

    @property
    def n_followers(self) -> int:
        """Number of followers ``n``."""
        return int(self.pinning.size)

    @property
    def n_links(self) -> int:
        """Links among followers plus pins to the leader."""
        return int(self.weights.size + np.count_nonzero(self.pinning))

    @property
    def receivers(self) -> IntArray:
        """The receiving follower (0-based) of every link (the rows of the CSR)."""
        return np.repeat(np.arange(self.n_followers), np.diff(self.indptr))

    @functools.cached_property
    def adjacency(self) -> FloatArray:
        """``adjacency[i, j] = k_{i+1, j+1}``, dense (n, n), read-only."""
        n = self.n_followers
        dense = np.zeros((n, n))
        dense[self.receivers, self.senders] = self.weights
        dense.setflags(write=False)
        return dense

    @property
    def links(self) -> Any:
        """The adjacency among followers as a :class:`scipy.sparse.csr_array`."""
        from scipy import sparse

        n = self.n_followers
        return sparse.csr_array((self.weights, self.senders, self.indptr), shape=(n, n))

    @property
    def in_degree(self) -> FloatArray:
        """In-degrees among followers, ``d_i = sum_j k_ij`` (matrix ``D`` of §2.1)."""
        degree = np.bincount(self.receivers, weights=self.weights, minlength=self.n_followers)
        return degree.astype(np.float64, copy=False)

    @property
    def laplacian(self) -> FloatArray:
        """Laplacian ``L = D - K`` of the follower graph (dense)."""
        return np.diag(self.in_degree) - self.adjacency

    @functools.cached_property
    def H(self) -> FloatArray:
        """``H = L + P`` (seed eq. 16, with ``P = I_n`` there), dense, read-only."""
        h: FloatArray = self.laplacian + np.diag(self.pinning)
        h.setflags(write=False)
        return h

    def H_sparse(self) -> Any:
        """``H = L + P`` as a :class:`scipy.sparse.csr_array` (O(links))."""
        from scipy import sparse

        return sparse.csr_array(sparse.diags_array(self.in_degree + self.pinning)
                                - self.links)

    @property
    def is_symmetric(self) -> bool:
        """Whether ``H`` is symmetric (undirected follower graph)."""
        n = self.n_followers
        forward = self.receivers * n + self.senders
        order = np.argsort(self.senders * n + self.receivers, kind="stable")
        backward = (self.senders * n + self.receivers)[order]
        return bool(np.array_equal(forward, backward)
                    and np.array_equal(self.weights, self.weights[order]))

    def weight_entries(self) -> tuple[IntArray, IntArray, FloatArray]:
        """Every link over all vehicles as (receiver row 0-based, sender column, weight),
        column 0 the leader (the pins) and column j follower j: the entries of
        :meth:`full_weights`, sorted by row then column."""
        pinned = np.flatnonzero(self.pinning)
        rows = np.concatenate([pinned, self.receivers])
        cols = np.concatenate([np.zeros(pinned.size, dtype=np.int64), self.senders + 1])
        data = np.concatenate([self.pinning[pinned], self.weights])
        order = np.lexsort((cols, rows))
        return rows[order], cols[order], data[order]

    def full_weights(self) -> FloatArray:
        """Weights over all vehicles, dense (n, n+1): column 0 the pins, then the adjacency."""
        return np.hstack([self.pinning[:, None], self.adjacency])

    def neighbours(self, follower: int) -> list[int]:
        """Vehicles (0 = leader) whose state follower ``follower`` (1-based) receives."""
        row = follower - 1
        senders = [int(j) + 1 for j in self.senders[self.indptr[row]:self.indptr[row + 1]]]
        return ([0] if self.pinning[row] != 0 else []) + senders

    def unreachable_followers(self) -> list[int]:
        """Followers (1-based) with no directed path from the leader.

        A depth-first search from the leader over the links, O(links): each follower is
        visited once and each link read once. Written without scipy's graph routines, whose
        import (about 0.3 s of CPU, ``scipy.sparse`` and ``scipy.sparse.csgraph``) cost more
        than the search itself up to millions of links: 10,000 followers with two links
        each take about 5 ms.
        """
        n = self.n_followers
        order = np.argsort(self.senders, kind="stable")
        receivers = self.receivers[order].tolist()  # grouped by sender
        starts = np.searchsorted(self.senders[order], np.arange(n + 1)).tolist()
        pinned = np.flatnonzero(self.pinning > 0).tolist()  # the leader's links
        reached = [False] * n
        for i in pinned:
            reached[i] = True
        stack = pinned
        while stack:
            j = stack.pop()
            for i in receivers[starts[j]:starts[j + 1]]:
                if not reached[i]:
                    reached[i] = True
                    stack.append(i)
        return [i + 1 for i in range(n) if not reached[i]]

    def to_networkx(self) -> Any:
        """The graph as a :class:`networkx.DiGraph` with node 0 the leader.

        An edge ``j -> i`` with attribute ``weight`` means follower ``i`` receives from ``j``.
        """
        import networkx as nx

        graph = nx.DiGraph()
        graph.add_nodes_from(range(self.n_followers + 1))
        for i, j, w in zip(*self.weight_entries(), strict=True):
            graph.add_edge(int(j), int(i) + 1, weight=float(w))
        return graph


def _entries(adjacency: Any, n: int) -> tuple[IntArray, IntArray, FloatArray]:
    """(rows, cols, weights) of the adjacency (dense array, scipy sparse matrix or a
    :class:`Bands` of a builder), sorted by row then column, duplicates summed."""
    if isinstance(adjacency, Bands):
        return adjacency.entries(n)
    if hasattr(adjacency, "tocoo"):  # a scipy.sparse matrix or array
        if adjacency.shape != (n, n):
            raise TopologyError(f"topology: adjacency has shape {adjacency.shape}, expected "
                                f"({n}, {n}) for {n} pinning gains")
        coo = adjacency.tocoo()
        coo.sum_duplicates()  # also sorts by row, then column
        return (coo.row.astype(np.int64), coo.col.astype(np.int64),
                np.asarray(coo.data, dtype=float))
    dense = np.asarray(adjacency, dtype=float)
    if dense.shape != (n, n):
        raise TopologyError(f"topology: adjacency has shape {dense.shape}, expected "
                            f"({n}, {n}) for {n} pinning gains")
    rows, cols = np.nonzero(dense)
    diagonal = np.flatnonzero(np.diag(dense) != 0)  # kept, so that the check names them
    rows = np.concatenate([rows, diagonal]) if diagonal.size else rows
    cols = np.concatenate([cols, diagonal]) if diagonal.size else cols
    return rows.astype(np.int64), cols.astype(np.int64), dense[rows, cols]


@dataclass(frozen=True)
class Bands:
    """An adjacency with one ``weight`` on the given diagonals (−1: the predecessor, +1: the
    vehicle behind), for the builders: O(n) entries, no dense matrix."""

    weight: float
    offsets: tuple[int, ...]

    def entries(self, n: int) -> tuple[IntArray, IntArray, FloatArray]:
        rows = [np.arange(max(0, -k), min(n, n - k)) for k in self.offsets if abs(k) < n]
        cols = [r + k for r, k in zip(rows, (k for k in self.offsets if abs(k) < n),
                                      strict=True)]
        if not rows:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, np.zeros(0)
        row, col = np.concatenate(rows), np.concatenate(cols)
        order = np.lexsort((col, row))
        return row[order], col[order], np.full(row.size, float(self.weight))


def _rebuild(indptr: IntArray, senders: IntArray, weights: FloatArray, pinning: FloatArray,
             kind: str) -> Topology:
    """Unpickle a :class:`Topology`."""
    from scipy import sparse

    n = pinning.size
    return Topology(sparse.csr_array((weights, senders, indptr), shape=(n, n)), pinning, kind)


def _check_n(n: int) -> int:
    if int(n) != n or n < 1:
        raise TopologyError(f"topology: number of followers must be a positive integer, got {n}")
    return int(n)


def complete(n: int, weight: float = 1.0, pin: float = 1.0) -> Topology:
    """Every follower hears every other follower and the leader (the seed's eq. 42)."""
    n = _check_n(n)
    adjacency = weight * (np.ones((n, n)) - np.eye(n))
    return Topology(adjacency, np.full(n, pin), kind="complete")


def predecessor(n: int, weight: float = 1.0) -> Topology:
    """Predecessor following (PF): follower ``i`` hears only vehicle ``i-1``."""
    n = _check_n(n)
    pinning = np.zeros(n)
    pinning[0] = weight
    return Topology(Bands(weight, (-1,)), pinning, kind="predecessor")


def predecessor_leader(n: int, weight: float = 1.0, pin: float = 1.0) -> Topology:
    """Predecessor-leader following (PLF): vehicle ``i-1`` and the leader."""
    n = _check_n(n)
    return Topology(Bands(weight, (-1,)), np.full(n, pin), kind="predecessor-leader")


def bidirectional(n: int, weight: float = 1.0) -> Topology:
    """Bidirectional (BD): vehicles ``i-1`` and ``i+1``; only follower 1 hears the leader."""
    n = _check_n(n)
    pinning = np.zeros(n)
    pinning[0] = weight
    return Topology(Bands(weight, (-1, 1)), pinning, kind="bidirectional")


def bidirectional_leader(n: int, weight: float = 1.0, pin: float = 1.0) -> Topology:
    """Bidirectional-leader (BDL): vehicles ``i-1``, ``i+1`` and the leader."""
    n = _check_n(n)
    return Topology(Bands(weight, (-1, 1)), np.full(n, pin), kind="bidirectional-leader")


def two_predecessor(n: int, weight: float = 1.0) -> Topology:
    """Two-predecessor following (TPF): vehicles ``i-1`` and ``i-2`` (the leader counts)."""
    n = _check_n(n)
    pinning = np.zeros(n)
    pinning[0] = weight
    if n >= 2:
        pinning[1] = weight
    return Topology(Bands(weight, (-1, -2)), pinning, kind="two-predecessor")


def from_matrix(adjacency: Sequence[Sequence[float]] | FloatArray,
                pinning: Sequence[float] | FloatArray) -> Topology:
    """An explicit weighted adjacency among followers and pinning gains."""
    return Topology(np.asarray(adjacency, dtype=float), np.asarray(pinning, dtype=float),
                    kind="matrix")


def from_networkx(graph: Any, leader: Any = 0, weight: str = "weight") -> Topology:
    """Build from a :class:`networkx.DiGraph` (or Graph): an edge ``j -> i`` means ``i`` hears ``j``.

    Parameters
    ----------
    graph : networkx.Graph or networkx.DiGraph
        Nodes are the leader and the followers; undirected edges count in both directions.
    leader : hashable
        The leader's node. The other nodes are followers ordered by ``sorted(nodes)``.
    weight : str
        Edge attribute holding the weight (1 when absent).
    """
    if leader not in graph:
        raise TopologyError(f"topology: leader node {leader!r} is not in the graph")
    followers = sorted(node for node in graph.nodes if node != leader)
    index = {node: k for k, node in enumerate(followers)}
    n = len(followers)
    adjacency = np.zeros((n, n))
    pinning = np.zeros(n)
    directed = graph.is_directed()
    for u, v, data in graph.edges(data=True):
        w = float(data.get(weight, 1.0))
        pairs = [(u, v)] if directed else [(u, v), (v, u)]
        for src, dst in pairs:
            if dst == leader:
                continue
            if src == leader:
                pinning[index[dst]] = w
            else:
                adjacency[index[dst], index[src]] = w
    return Topology(adjacency, pinning, kind="networkx")


_BUILDERS: dict[str, Callable[[int], Topology]] = {
    "complete": complete,
    "predecessor": predecessor,
    "predecessor-leader": predecessor_leader,
    "bidirectional": bidirectional,
    "bidirectional-leader": bidirectional_leader,
    "two-predecessor": two_predecessor,
}

TOPOLOGY_KINDS: tuple[str, ...] = (*_BUILDERS, "matrix")


def build(kind: str, n: int) -> Topology:
    """Build a named topology (one of :data:`TOPOLOGY_KINDS` except ``"matrix"``) for ``n`` followers."""
    try:
        builder = _BUILDERS[kind]
    except KeyError:
        raise TopologyError(
            f"topology: unknown kind {kind!r}; expected one of {', '.join(TOPOLOGY_KINDS)}"
        ) from None
    return builder(n)
