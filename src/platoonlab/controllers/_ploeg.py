"""``kind = "ploeg"``: Ploeg's CACC, constant time headway, one-vehicle look-ahead."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from platoonlab.controllers._spec import ClassicController, SpacingPolicy, parameter


@dataclass(frozen=True)
class PloegCACC(ClassicController):
    r"""Ploeg's CACC (Ploeg et al. 2011), as in Plexe's ``MSCFModel_CC::_ploeg``.

    .. math::

        \dot u_i = \frac{1}{h}\big(-u_i + k_p e_i + k_d \dot e_i + u_{i-1}(t - \tau)\big),
        \quad a_{des,i} = u_i,\quad e_i = g_i - (r + h v_i),\ \dot e_i = v_{i-1} - v_i - h a_i.

    Gap and predecessor speed from the own radar, own speed and acceleration measured; only
    the predecessor's controller state :math:`u_{i-1}` (its desired acceleration) is
    received. For follower 1, :math:`u_0` is the leader's *commanded* acceleration (the
    integral of its jerk command), as in Ploeg et al.'s feed-forward structure and in SUMO,
    which makes every follower's Γ(s) = 1/(hs + 1); ``leader_input = "actual"`` sends the
    leader's actual acceleration instead.

    Parameters
    ----------
    time_headway : float
        h, s (Plexe 0.5).
    kp : float
        k_p, 1/s² (Plexe 0.2).
    kd : float
        k_d, 1/s (Plexe 0.7).
    standstill : float or None
        r, m. None: the scenario's ``[spacing] gap`` (Plexe hard-codes 2 m).
    leader_input : str
        ``"desired"`` (default) or ``"actual"``: what the leader sends as u_0.

    References
    ----------
    J. Ploeg, B. T. M. Scheepers, E. van Nunen, N. van de Wouw, H. Nijmeijer, "Design and
    experimental evaluation of cooperative adaptive cruise control", IEEE ITSC 2011,
    pp. 260–265.
    """

    time_headway: float = parameter(0.5, "s", positive=True)
    kp: float = parameter(0.2, "1/s^2", positive=True)
    kd: float = parameter(0.7, "1/s", positive=True)
    standstill: float | None = parameter(None, "m", minimum=0.0)
    leader_input: str = parameter("desired", "", choices=("desired", "actual"))

    kind: ClassVar[str] = "ploeg"
    name: ClassVar[str] = "Ploeg CACC"
    reference: ClassVar[str] = ("Ploeg, Scheepers, van Nunen, van de Wouw, Nijmeijer, IEEE "
                                "ITSC 2011; Plexe PLOEG defaults")
    received: ClassVar[str] = "u_{i-1}"
    measured: ClassVar[str] = "gap g_i and v_{i-1} (radar), v_i, a_i"
    has_state: ClassVar[bool] = True
    own_links: ClassVar[tuple[str, ...]] = ("predecessor",)

    def law_gains(self) -> tuple[float, ...]:
        return (self.time_headway, self.kp, self.kd,
                1.0 if self.leader_input == "desired" else 0.0)


    def spacing_policy(self, gap: float) -> SpacingPolicy:
        return SpacingPolicy(self.distance(gap), own_headway=self.time_headway)
