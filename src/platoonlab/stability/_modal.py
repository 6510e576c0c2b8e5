"""LMI criteria through the modal decomposition, for any criterion of :class:`DelaySystem`."""

from __future__ import annotations

from typing import Any

import numpy as np

from platoonlab.stability._matrices import mode_matrices


def modal_max_delay(H: Any, kx: float, kv: float, ka: float, criterion: str,
                    h: float = 0.0, solver: str = "CLARABEL") -> float:
    """Largest delay (s) certified by ``criterion`` for a platoon with symmetric ``H``.

    For symmetric H = QΛQᵀ the closed loop is block diagonal in the eigenbasis, and every
    criterion of :meth:`DelaySystem.max_delay` is linear in its variables with block-diagonal
    data: the full LMI is feasible iff each per-eigenvalue (3-state) LMI is. So the bound is the
    minimum over the distinct eigenvalues. Returns 0.0 if a mode is not certified at all.
    """
    from platoonlab.stability._system import DelaySystem  # its LMI module loads cvxpy

    Hm = np.asarray(getattr(H, "H", H), dtype=float)
    if not np.allclose(Hm, Hm.T):
        raise ValueError("modal_max_delay: H must be symmetric")
    modes = np.unique(np.round(np.linalg.eigvalsh(Hm), 9))
    taus = [DelaySystem(*mode_matrices(float(lam), kx, kv, ka))  # type: ignore[arg-type]
            .max_delay(criterion, h=h, solver=solver).tau for lam in modes]
    return float(max(0.0, min(taus)))
