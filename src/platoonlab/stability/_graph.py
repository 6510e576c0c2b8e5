"""What the seed's platoon certificates need of a topology, at any size.

The seed's exact margin, string transfer functions and modal LMIs need the eigenvalues of
``H = L + P`` and whether it is symmetric, not the dense matrix. :class:`PlatoonGraph` holds
those, from the structure (:func:`~platoonlab.stability.h_eigenvalues`: the diagonal of a
triangular H — predecessor-type graphs —, a banded eigensolver for a symmetric banded H, the
dense solver only otherwise), or, for the builders at any size, from their closed forms
(:func:`~platoonlab.stability.closed_form_eigenvalues`) without forming an n × n matrix at
all. The dense ``H`` is built only for what needs it (Theorem 1, full LMIs), and only up to
:data:`DENSE_MAX_FOLLOWERS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.errors import PlatoonlabInputError

ComplexArray = npt.NDArray[np.complex128]
FloatArray = npt.NDArray[np.float64]

__all__ = ["DENSE_MAX_FOLLOWERS", "PlatoonGraph", "platoon_graph"]

DENSE_MAX_FOLLOWERS = 2000
"""Largest platoon whose dense n × n topology is built for the certificates (32 MB a copy);
larger builder topologies are certified from their closed-form spectra."""
CLOSED_FORMS = ("bidirectional-leader", "bidirectional", "complete", "predecessor",
                "predecessor-leader", "two-predecessor")
SYMMETRIC_KINDS = ("bidirectional-leader", "bidirectional", "complete")
TRIANGULAR_KINDS = ("predecessor", "predecessor-leader", "two-predecessor")


@dataclass(frozen=True, eq=False)
class PlatoonGraph:
    """A topology as the seed's certificates see it.

    Attributes
    ----------
    kind : str
    n_followers : int
    symmetric : bool
        Whether ``H`` is symmetric.
    eigenvalues : ndarray of complex
        The distinct eigenvalues of ``H``.
    weight, pin : float
        The uniform edge weight and pin of a builder (1, 1), for the string transfer functions.
    topology : Topology or None
        The dense topology, when it was built.
    method : str
        How the eigenvalues were found.
    """

    kind: str
    n_followers: int
    symmetric: bool
    eigenvalues: ComplexArray
    weight: float = 1.0
    pin: float = 1.0
    topology: Any = None
    method: str = ""

    @property
    def dense(self) -> bool:
        """Whether the dense topology is available."""
        return self.topology is not None

    @property
    def H(self) -> FloatArray:
        """The dense ``H`` (only when the topology was built)."""
        if self.topology is None:
            raise PlatoonlabInputError(
                f"stability: {self.n_followers} followers: the dense {self.n_followers}×"
                f"{self.n_followers} H is not built beyond {DENSE_MAX_FOLLOWERS} followers")
        return self.topology.H  # type: ignore[no-any-return]

    @property
    def adjacency(self) -> FloatArray:
        """The dense adjacency (when built)."""
        return self.topology.adjacency if self.topology is not None else np.zeros((0, 0))

    @property
    def pinning(self) -> FloatArray:
        """The pins (when built)."""
        return self.topology.pinning if self.topology is not None else np.zeros(0)


@dataclass(frozen=True, eq=False)
class _Matrix:
    """A bare H given as an array (what :class:`PlatoonGraph` keeps as its ``topology``)."""

    H: FloatArray
    kind: str = "matrix"

    @property
    def adjacency(self) -> FloatArray:
        """Off-diagonal weights (−H off the diagonal)."""
        return np.asarray(-(self.H - np.diag(np.diag(self.H))))

    @property
    def pinning(self) -> FloatArray:
        """The pins: diag(H) minus the in-degrees."""
        return np.asarray(np.diag(self.H) - self.adjacency.sum(axis=1))


def from_topology(topology: Any) -> PlatoonGraph:
    """The graph of a dense :class:`~platoonlab.topology.Topology` or of ``H`` itself (its
    eigenvalues from the structure of H)."""
    if isinstance(topology, PlatoonGraph):
        return topology
    from platoonlab.stability._margin import h_eigenvalues, h_structure

    if not hasattr(topology, "H"):
        from platoonlab.stability._checks import real_matrix

        topology = _Matrix(real_matrix("stability", topology, "topology (H)"))
    H = topology.H
    return PlatoonGraph(str(getattr(topology, "kind", "matrix")), int(H.shape[0]),
                        bool(np.array_equal(H, H.T)), h_eigenvalues(H), 1.0, 1.0, topology,
                        h_structure(H))


def platoon_graph(scenario: Any) -> PlatoonGraph:
    """The graph of a scenario's topology at t = 0: closed forms for a builder beyond
    :data:`DENSE_MAX_FOLLOWERS` followers, else the dense topology."""
    from platoonlab.stability._margin import _distinct, closed_form_eigenvalues

    n = int(scenario.n_followers)
    kind = scenario.topology.kind
    if n > DENSE_MAX_FOLLOWERS:
        if kind not in CLOSED_FORMS:
            raise PlatoonlabInputError(
                f"stability: {n} followers on a {kind!r} topology: only the builders "
                f"({', '.join(CLOSED_FORMS)}) are certified beyond {DENSE_MAX_FOLLOWERS} "
                "followers (from their closed-form spectra)")
        ev = _distinct(closed_form_eigenvalues(kind, n).astype(complex))
        return PlatoonGraph(kind, n, kind in SYMMETRIC_KINDS, ev, 1.0, 1.0, None,
                            "closed form")
    return from_topology(scenario.build_topology())
