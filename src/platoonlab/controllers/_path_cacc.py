"""``kind = "path-cacc"``: PATH's cooperative adaptive cruise control, constant spacing."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from platoonlab.controllers._spec import ClassicController, parameter
from platoonlab.errors import PlatoonlabInputError


@dataclass(frozen=True)
class PathCACC(ClassicController):
    r"""PATH CACC (Rajamani), as in Plexe's ``MSCFModel_CC::_cacc``.

    .. math::

        a_{des,i} = \alpha_1 a_{i-1} + \alpha_2 a_0 + \alpha_3 (v_i - v_{i-1})
                    + \alpha_4 (v_i - v_0) + \alpha_5 (g_{des} - g_i),

    :math:`\alpha_1 = 1 - C_1`, :math:`\alpha_2 = C_1`,
    :math:`\alpha_3 = -(2\xi - C_1(\xi + \sqrt{\xi^2 - 1}))\omega_n`,
    :math:`\alpha_4 = -C_1(\xi + \sqrt{\xi^2 - 1})\omega_n`, :math:`\alpha_5 = -\omega_n^2`.
    Gap from the own radar, own speed measured; the predecessor's and the leader's speeds and
    accelerations received (Plexe overwrites the radar's predecessor speed). The accelerations
    are the transmitters' *actual* ones, as in Rajamani's eq. (7.39); Plexe's default
    ``useControllerAcceleration`` sends desired accelerations instead (``sumo --native``
    sets ``ccca = 0`` to match).

    Parameters
    ----------
    c1 : float
        C1, dimensionless, in [0, 1] (Plexe 0.5).
    xi : float
        ξ, damping ratio, >= 1 (Plexe 1).
    omega_n : float
        ω_n, rad/s (Plexe 0.2).
    gap : float or None
        g_des, m. None: the scenario's ``[spacing] gap`` (Plexe's ``ccsp`` default 5 m).

    References
    ----------
    R. Rajamani, *Vehicle Dynamics and Control*, 2nd ed., Springer 2012, §7.8 (eq. 7.39);
    Rajamani, Tan, Law, Zhang, IEEE TCST 8(4), 2000.
    """

    c1: float = parameter(0.5, "1", minimum=0.0)
    xi: float = parameter(1.0, "1", minimum=1.0)
    omega_n: float = parameter(0.2, "rad/s", positive=True)
    gap: float | None = parameter(None, "m", minimum=0.0)

    kind: ClassVar[str] = "path-cacc"
    name: ClassVar[str] = "PATH CACC"
    reference: ClassVar[str] = ("Rajamani (2012) eq. 7.39; Rajamani et al., IEEE TCST 8(4) "
                                "2000; Plexe CACC defaults")
    received: ClassVar[str] = "v_{i-1}, a_{i-1}, v_0, a_0"
    measured: ClassVar[str] = "gap g_i (radar), v_i"
    own_links: ClassVar[tuple[str, ...]] = ("leader", "predecessor")
    distance_key: ClassVar[str] = "gap"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.c1 > 1.0:
            raise PlatoonlabInputError(f"path-cacc: c1 must be <= 1, got {self.c1}")

    @property
    def alphas(self) -> tuple[float, float, float, float, float]:
        """(α1, α2, α3 1/s, α4 1/s, α5 1/s²) from C1, ξ, ω_n."""
        root = self.xi + math.sqrt(self.xi * self.xi - 1.0)
        return (1.0 - self.c1, self.c1, -(2.0 * self.xi - self.c1 * root) * self.omega_n,
                -self.c1 * root * self.omega_n, -self.omega_n ** 2)

    def law_gains(self) -> tuple[float, ...]:
        return self.alphas

