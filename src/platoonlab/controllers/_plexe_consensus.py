"""``kind = "plexe-consensus"``: Santini et al.'s consensus as implemented in Plexe, over the
scenario's own ``[topology]``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from platoonlab.controllers._spec import ClassicController, FloatArray, SpacingPolicy, parameter


@dataclass(frozen=True)
class PlexeConsensus(ClassicController):
    r"""The consensus controller of Santini et al. (INFOCOM 2015) as in Plexe.

    .. math::

        a_{des,i} = \frac{1}{s}\Big[-b\,(v_i - v_0) - \frac{1}{d_i}\sum_{j}
            k_{ij}\,\big(x_i - \hat x_j + d_{ij}^{*}\big)\Big],\qquad
        \hat x_j = x_j(t-\tau) + \tau\,v_j(t-\tau),

    over the links of ``[topology]`` (d_i of them in force), :math:`d^{*}_{ij}` the desired
    :math:`x_j - x_i`, :math:`\sum_{k=j}^{i-1}(h v_0 + L_k + s_0)` for j ahead of i, and
    s = 1000 the implementation's normalisation. Own position and speed are measured (GPS,
    odometry); the neighbours' positions and speeds and the leader's speed are received.
    Plexe fixes the graph (leader + predecessor, at most 8 cars); here it is ``[topology]``,
    with the gain k_ij of a link from Plexe's pattern: follower 1 to the leader
    ``k_first``, others to the leader ``k_leader``, to their predecessor ``k_predecessor``,
    any other link ``k_other`` (times the topology's weight).

    Parameters
    ----------
    b : float
        Speed-damping gain towards the leader's speed (Plexe 1800; divided by s: 1.8 1/s).
    k_first, k_leader, k_predecessor, k_other : float
        Position gains (Plexe 460, 80, 860; k_other 860), divided by s: 1/s².
    time_headway : float
        h, s, on the leader's speed (Plexe 0.8).
    standstill : float or None
        s_0, m. None: the scenario's ``[spacing] gap`` (Plexe hard-codes 15 m).
    scale : float
        s, the divisor of the implementation (1000).
    predict : bool
        Extrapolate received positions by their age τ (Plexe: always). With sampled
        communication the age is handled by ``[communication] compensate``.

    References
    ----------
    S. Santini, A. Salvi, A. S. Valente, A. Pescapè, M. Segata, R. Lo Cigno, "A
    consensus-based approach for platooning with inter-vehicular communications", IEEE
    INFOCOM 2015, pp. 1158–1166; Plexe ``MSCFModel_CC::_consensus``.
    """

    b: float = parameter(1800.0, "1/s (times scale)", positive=True)
    k_first: float = parameter(460.0, "1/s^2 (times scale)", minimum=0.0)
    k_leader: float = parameter(80.0, "1/s^2 (times scale)", minimum=0.0)
    k_predecessor: float = parameter(860.0, "1/s^2 (times scale)", minimum=0.0)
    k_other: float = parameter(860.0, "1/s^2 (times scale)", minimum=0.0)
    time_headway: float = parameter(0.8, "s", minimum=0.0)
    standstill: float | None = parameter(None, "m", minimum=0.0)
    scale: float = parameter(1000.0, "1", positive=True)
    predict: bool = parameter(True, "")

    kind: ClassVar[str] = "plexe-consensus"
    name: ClassVar[str] = "Plexe consensus"
    reference: ClassVar[str] = ("Santini, Salvi, Valente, Pescapè, Segata, Lo Cigno, IEEE "
                                "INFOCOM 2015; Plexe MSCFModel_CC::_consensus defaults")
    received: ClassVar[str] = "x_j, v_j of the [topology] neighbours, v_0"
    measured: ClassVar[str] = "x_i, v_i"
    hears_leader: ClassVar[bool] = True

    def law_gains(self) -> tuple[float, ...]:
        return (self.b, self.time_headway, self.scale, 1.0 if self.predict else 0.0)


    def spacing_policy(self, gap: float) -> SpacingPolicy:
        return SpacingPolicy(self.distance(gap), leader_headway=self.time_headway)

    def link_gains(self, receivers: Any, senders: Any) -> FloatArray:
        """k_ij of every link from Plexe's pattern."""
        i = np.asarray(receivers)
        j = np.asarray(senders)
        leader = np.where(i == 1, self.k_first, self.k_leader)
        return np.where(j == 0, leader, np.where(j == i - 1, self.k_predecessor,
                                                 self.k_other)).astype(float)
