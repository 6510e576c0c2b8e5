"""Controllers.

The seed's consensus law (eqs. 13–15, 33) is evaluated inside the simulation kernels
(:mod:`platoonlab.simulation`); this package holds the documented baselines of the literature
used in the §5.3 comparison (PATH CACC, Ploeg CACC, Plexe's consensus).
"""

from platoonlab.controllers._baselines import (
    BaselineController,
    PathCACC,
    PlexeConsensus,
    PloegCACC,
    Signals,
)

BASELINES: tuple[BaselineController, ...] = (PathCACC(), PloegCACC(), PlexeConsensus())
"""The baselines with their authors' default gains, in the order of the report."""

__all__ = ["BASELINES", "BaselineController", "PathCACC", "PlexeConsensus", "PloegCACC",
           "Signals"]
