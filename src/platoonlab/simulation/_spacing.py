"""The followers' spacing signals from sampled positions and speeds: gap, spacing error and
position error (shape (time, follower), m).

The desired gap is the scenario's :attr:`~platoonlab.scenarios.Scenario.spacing_policy`,
R + h v_i for the consensus law (h = ``scenario.spacing_headway``, 0 for the seed's constant
spacing; a classic controller: its own policy, r + h v_i + h_L v_L), so

- gap_i = x_{i−1} − x_i − L_{i−1},
- spacing error_i = gap_i − desired gap_i,
- position error_i = x_i + s_i + i (h v_i + h_L v_L) − x_L (s_i the slot offset of follower
  i, :func:`platoonlab.simulation._problem.slot_offsets`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from platoonlab.controllers import SpacingPolicy

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Spacing:
    """How a platoon's spacing signals are computed.

    Parameters
    ----------
    lengths : ndarray, shape (vehicle,)
        Vehicle lengths L, m (vehicle 0 the leader).
    offsets : ndarray, shape (vehicle,)
        Slot offsets s relative to the leader, m.
    policy : SpacingPolicy
        The desired gap.
    """

    lengths: FloatArray
    offsets: FloatArray
    policy: SpacingPolicy

    @property
    def constant(self) -> bool:
        """Whether the desired gap is a constant (no time headway: the seed's spacing)."""
        return not (self.policy.own_headway or self.policy.leader_headway)

    def gap(self, pos: FloatArray, first: int = 0, stop: int | None = None) -> FloatArray:
        """x_{i−1} − x_i − L_{i−1} of samples ``pos`` (time, vehicle) of the positions, m:
        the followers ``first`` to ``stop`` (0-based column of the gap; default all)."""
        stop = pos.shape[1] - 1 if stop is None else stop
        gap = pos[:, first:stop] - pos[:, first + 1:stop + 1]
        gap -= self.lengths[None, first:stop]
        return gap

    def spacing_error(self, gap: FloatArray, spd: FloatArray) -> FloatArray:
        """gap − desired gap, m, for the ``gap`` (time, follower) and speeds ``spd`` (time,
        vehicle, m/s)."""
        if self.constant:
            return gap - self.policy.standstill  # type: ignore[no-any-return]
        return gap - self.policy.desired_gap(spd[:, 1:], spd[:, :1])  # type: ignore[no-any-return]

    def position_error(self, pos: FloatArray, spd: FloatArray, first: int = 0,
                       stop: int | None = None) -> FloatArray:
        """x_i + s_i + i (h v_i + h_L v_L) − x_L, m, of samples of the positions (m) and speeds
        (m/s), shape (time, vehicle): the followers ``first`` to ``stop`` (0-based column of
        the result; default all)."""
        stop = pos.shape[1] - 1 if stop is None else stop
        cols = slice(first + 1, stop + 1)
        error = pos[:, cols] + self.offsets[None, cols]
        error -= pos[:, :1]
        if self.constant:
            return error
        policy = self.policy
        headway = policy.own_headway * spd[:, cols] + policy.leader_headway * spd[:, :1]
        index = np.arange(first + 1, stop + 1, dtype=float)
        return error + index[None, :] * headway  # type: ignore[no-any-return]
