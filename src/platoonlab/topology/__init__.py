"""Communication topologies of a platoon: weighted adjacency among followers and pins to the leader."""

from platoonlab.topology._topology import (
    TOPOLOGY_KINDS,
    Topology,
    bidirectional,
    bidirectional_leader,
    build,
    complete,
    from_matrix,
    from_networkx,
    predecessor,
    predecessor_leader,
    two_predecessor,
)

__all__ = [
    "TOPOLOGY_KINDS",
    "Topology",
    "bidirectional",
    "bidirectional_leader",
    "build",
    "complete",
    "from_matrix",
    "from_networkx",
    "predecessor",
    "predecessor_leader",
    "two_predecessor",
]
