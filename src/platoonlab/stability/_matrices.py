"""State matrices of the platoon error dynamics (seed eqs. 16-17 and the "received" variant).

The error state is stacked *by variable*: ``eps = [x~_1..x~_n, v~_1..v~_n, a~_1..a~_n]``
(positions in m, speeds in m/s, accelerations in m/s^2).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

from platoonlab.errors import PlatoonlabInputError

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

States = Literal["all", "received"]

__all__ = ["mode_matrices", "platoon_matrices"]


def _gains(kx: float, kv: float, ka: float) -> tuple[float, float, float]:
    gains = (float(kx), float(kv), float(ka))
    if not all(np.isfinite(g) for g in gains):
        raise PlatoonlabInputError(f"stability: gains must be finite, got {gains}")
    return gains


def _square(H: npt.ArrayLike, name: str = "H") -> FloatArray:
    M = np.asarray(H, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
        raise PlatoonlabInputError(f"stability: {name} must be a non-empty square matrix, "
                                   f"got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise PlatoonlabInputError(f"stability: {name} must be finite")
    return M


def platoon_matrices(
    H: npt.ArrayLike,
    kx: float = 1.0,
    kv: float = 1.0,
    ka: float = 1.5,
    states: States = "all",
    *,
    in_degree_plus_pinning: npt.ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Matrices ``(A0, A1)`` of ``eps' = A0 eps(t) + A1 eps(t - tau)``.

    Parameters
    ----------
    H : array_like, shape (n, n)
        ``H = L + P`` of the follower graph (:attr:`platoonlab.topology.Topology.H`).
    kx, kv, ka : float
        Position (1/s^3), speed (1/s^2) and acceleration (1/s) gains; the seed has
        ``kx = kv = 1`` and ``ka = beta``.
    states : {"all", "received"}
        ``"all"``: every state in the control law is delayed (seed eq. 16):
        ``A0 = C0``, ``A1 = C1 = [[0,0,0],[0,0,0],[-kx H, -kv H, -ka H]]``.
        ``"received"``: a vehicle's own state is used without delay, only received states are
        delayed: ``A0 = C0 - [0; 0; G (D+P)]``, ``A1 = [0; 0; G K]`` with ``K = D + P - H``.
    in_degree_plus_pinning : array_like, shape (n,), optional
        The diagonal of ``D + P`` for ``states="received"``. By default it is ``diag(H)``,
        which is exact for graphs without self-loops (``K`` has a zero diagonal).

    Returns
    -------
    A0, A1 : ndarray, shape (3n, 3n)
        Block ordering ``[x~; v~; a~]`` (each block n x n).

    References
    ----------
    Yang, Tang, Yan, Zhu, IJCAS 17 (2019), eqs. (16)-(17).
    """
    Hm = _square(H)
    kx, kv, ka = _gains(kx, kv, ka)
    n = Hm.shape[0]
    eye = np.eye(n)
    zero = np.zeros((n, n))
    A0 = np.block([[zero, eye, zero], [zero, zero, eye], [zero, zero, zero]])
    if states == "all":
        bottom = np.hstack([-kx * Hm, -kv * Hm, -ka * Hm])
        A1 = np.vstack([np.zeros((2 * n, 3 * n)), bottom])
        return A0, A1
    if states == "received":
        dp = np.diag(Hm).copy() if in_degree_plus_pinning is None else np.asarray(
            in_degree_plus_pinning, dtype=float).reshape(-1)
        if dp.shape != (n,):
            raise PlatoonlabInputError("stability: in_degree_plus_pinning must have n entries")
        DP = np.diag(dp)
        K = DP - Hm
        A0 = A0.copy()
        A0[2 * n:, :] = np.hstack([-kx * DP, -kv * DP, -ka * DP])
        A1 = np.zeros((3 * n, 3 * n))
        A1[2 * n:, :] = np.hstack([kx * K, kv * K, ka * K])
        return A0, A1
    raise PlatoonlabInputError(f"stability: states must be 'all' or 'received', got {states!r}")


def mode_matrices(
    lam: complex, kx: float = 1.0, kv: float = 1.0, ka: float = 1.5
) -> tuple[FloatArray | ComplexArray, FloatArray | ComplexArray]:
    """Per-mode 3 x 3 matrices ``(C0m, C1m)`` for an eigenvalue ``lam`` of ``H``.

    ``C0m = [[0,1,0],[0,0,1],[0,0,0]]`` and ``C1m = [[0,0,0],[0,0,0],[-kx lam, -kv lam,
    -ka lam]]``; the matrices are real when ``lam`` is real.
    """
    kx, kv, ka = _gains(kx, kv, ka)
    lam_c = complex(lam)
    C0 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    B = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-kx, -kv, -ka]])
    if lam_c.imag == 0.0:
        return C0, lam_c.real * B
    return C0.astype(complex), lam_c * B.astype(complex)
