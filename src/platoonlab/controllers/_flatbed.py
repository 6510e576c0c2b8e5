"""``kind = "flatbed"``: Plexe's flatbed controller."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from platoonlab.controllers._spec import ClassicController, SpacingPolicy, parameter


@dataclass(frozen=True)
class Flatbed(ClassicController):
    r"""The flatbed controller of Plexe (``MSCFModel_CC::_flatbed``).

    .. math::

        a_{des,i} = -k_a a_i + k_v (v_{i-1} - v_i) + k_p\big(g_i - d - h (v_i - v_0)\big),

    gap from the own radar, own speed and acceleration measured; the predecessor's and the
    leader's speeds received (Plexe overwrites the radar's), optionally predicted by their age
    with the received accelerations (``predict``, Plexe's ``usePrediction``). Desired gap
    :math:`d + h (v_i - v_0)`, i.e. d in steady state.

    Parameters
    ----------
    ka : float
        k_a, 1/s (Plexe 2.4).
    kv : float
        k_v, 1/s (Plexe 0.6).
    kp : float
        k_p, 1/s² (Plexe 12).
    time_headway : float
        h, s (Plexe 4).
    standstill : float or None
        d, m. None: the scenario's ``[spacing] gap`` (Plexe 5 m).
    predict : bool
        Extrapolate the received speeds by their age (Plexe's default: off).

    References
    ----------
    M. Segata et al., "Plexe: A platooning extension for Veins", IEEE VNC 2014; Plexe,
    ``CC_VehicleVariables`` defaults.
    """

    ka: float = parameter(2.4, "1/s", minimum=0.0)
    kv: float = parameter(0.6, "1/s", minimum=0.0)
    kp: float = parameter(12.0, "1/s^2", positive=True)
    time_headway: float = parameter(4.0, "s", minimum=0.0)
    standstill: float | None = parameter(None, "m", minimum=0.0)
    predict: bool = parameter(False, "")

    kind: ClassVar[str] = "flatbed"
    name: ClassVar[str] = "flatbed"
    reference: ClassVar[str] = "Segata et al., IEEE VNC 2014; Plexe FLATBED defaults"
    received: ClassVar[str] = "v_{i-1}, v_0 (and a_{i-1}, a_0 with predict)"
    measured: ClassVar[str] = "gap g_i (radar), v_i, a_i"
    own_links: ClassVar[tuple[str, ...]] = ("leader", "predecessor")

    def law_gains(self) -> tuple[float, ...]:
        return (self.ka, self.kv, self.kp, self.time_headway, 1.0 if self.predict else 0.0)


    def spacing_policy(self, gap: float) -> SpacingPolicy:
        return SpacingPolicy(self.distance(gap), own_headway=self.time_headway,
                             leader_headway=-self.time_headway)
