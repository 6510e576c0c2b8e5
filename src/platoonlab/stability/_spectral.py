"""Rightmost characteristic roots of ``x' = A0 x(t) + A1 x(t - tau)`` (spectral method).

The infinitesimal generator of the solution semigroup is discretised by Chebyshev
collocation on ``[-tau, 0]`` (Breda, Maset, Vermiglio, "Pseudospectral differencing methods
for characteristic roots of delay differential equations", SIAM J. Sci. Comput. 27 (2005)
482-495); the eigenvalues of the resulting ``(N+1) n`` matrix approximate the rightmost roots,
which are then refined by Newton's method on the eigenvalue ``mu(s)`` of ``M(s) = sI - A0 -
A1 e^{-s tau}`` closest to zero (``mu' = u^H M'(s) v / u^H v``, left/right eigenvectors).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from platoonlab.errors import ArgumentError
from platoonlab.stability._checks import count as check_count
from platoonlab.stability._checks import delay, real_matrix

MAX_NODES = 400
"""Largest Chebyshev degree ``n_nodes`` of :func:`rightmost_roots` (its eigenproblem has
``n (n_nodes + 1)`` unknowns; the default is at most 60)."""

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

__all__ = ["CharacteristicRoots", "chebyshev_generator", "newton_root", "rightmost_roots"]


@dataclass(frozen=True, eq=False)
class CharacteristicRoots:
    """Rightmost characteristic roots at one delay.

    Attributes
    ----------
    roots : ndarray of complex
        Roots (1/s), sorted by decreasing real part.
    residuals : ndarray of float
        Relative residual ``sigma_min(M(s)) / (|s| + ||A0|| + ||A1|| |e^{-s tau}|)`` per root.
    tau : float
        Delay (s).
    n_nodes : int
        Chebyshev collocation degree ``N`` used.
    converged : ndarray of bool
        Whether Newton refinement converged for each root.
    """

    roots: ComplexArray
    residuals: FloatArray
    tau: float
    n_nodes: int
    converged: npt.NDArray[np.bool_]

    @property
    def max_real(self) -> float:
        """Spectral abscissa estimate ``max Re s`` (1/s)."""
        return float(np.max(self.roots.real)) if self.roots.size else -np.inf

    @property
    def stable(self) -> bool:
        """Whether every computed root has a negative real part."""
        return self.max_real < 0.0


def _cheb(N: int) -> tuple[FloatArray, FloatArray]:
    """Chebyshev differentiation matrix and extremal nodes (Trefethen, Spectral Methods in
    MATLAB, SIAM 2000, program cheb.m)."""
    if N == 0:
        return np.zeros((1, 1)), np.ones(1)
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(N + 1)
    X = np.tile(x, (N + 1, 1)).T
    dX = X - X.T
    D = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return D, x


def chebyshev_generator(A0: FloatArray, A1: FloatArray, tau: float, N: int) -> FloatArray:
    """Discretised infinitesimal generator, shape ``((N+1) n, (N+1) n)``.

    Nodes ``theta_j = tau (cos(j pi / N) - 1) / 2``: ``theta_0 = 0``, ``theta_N = -tau``.
    """
    n = A0.shape[0]
    D, _ = _cheb(N)
    D = D * (2.0 / tau)
    big = np.kron(D, np.eye(n))
    big[:n, :] = 0.0
    big[:n, :n] = A0
    big[:n, N * n:] += A1
    return np.asarray(big, dtype=float)


def _char(
    A0: FloatArray, A1: FloatArray, tau: float, s: complex
) -> tuple[ComplexArray, ComplexArray]:
    e = np.exp(-s * tau)
    n = A0.shape[0]
    M = s * np.eye(n) - A0 - A1 * e
    dM = np.eye(n) + tau * A1 * e
    return M, dM


def _traces(A0: FloatArray, A1: FloatArray, tau: float, s: complex
            ) -> tuple[complex, complex, complex]:
    """``T1 = F'/F``, ``T2 = (F'/F)'`` and ``Tt = F_tau/F`` for ``F = det M(s, tau)``."""
    n = A0.shape[0]
    e = np.exp(-s * tau)
    M = s * np.eye(n) - A0 - A1 * e
    Ms = np.eye(n) + tau * A1 * e
    Mss = -tau * tau * A1 * e
    Mt = s * A1 * e
    X = np.linalg.solve(M, np.hstack([Ms, Mss, Mt]))
    Xs, Xss, Xt = X[:, :n], X[:, n:2 * n], X[:, 2 * n:]
    T1 = complex(np.trace(Xs))
    T2 = complex(np.trace(Xss) - np.trace(Xs @ Xs))
    return T1, T2, complex(np.trace(Xt))


def newton_root(
    A0: FloatArray,
    A1: FloatArray,
    tau: float,
    s0: complex,
    maxiter: int = 40,
    tol: float = 1e-13,
) -> tuple[complex, float, bool]:
    """Refine a characteristic root near ``s0``; returns ``(s, relative residual, converged)``.

    Newton's method on ``F/F'`` with ``F = det M(s)`` (``s <- s + T1/T2``, ``T1 = tr(M^-1 M')``,
    ``T2 = tr(M^-1 M'') - tr((M^-1 M')^2)``), which converges quadratically also to multiple
    roots (e.g. a non-diagonalisable ``H``: a Jordan block of size m gives a root of
    multiplicity m).
    """
    s = complex(s0)
    scale = 1.0 + float(np.linalg.norm(A0, 2) + np.linalg.norm(A1, 2))
    converged = False
    for _ in range(maxiter):
        if tau > 0 and abs(s.real) * tau > 600:
            return complex(s0), math.inf, False
        try:
            with np.errstate(all="ignore"):
                T1, T2, _tt = _traces(A0, A1, tau, s)
        except np.linalg.LinAlgError:
            converged = True  # exactly singular: s is a root
            break
        if not (np.isfinite(T1) and np.isfinite(T2)) or T2 == 0:
            break
        step = -T1 / T2
        s = s - step
        if not np.isfinite(s) or abs(s) > 1e6 * scale or (tau > 0 and -s.real * tau > 600):
            return complex(s0), math.inf, False
        if abs(step) <= tol * (scale + abs(s)):
            converged = True
            break
    if not np.isfinite(s) or (tau > 0 and -s.real * tau > 600):
        return complex(s0), math.inf, False
    with np.errstate(all="ignore"):
        M, _ = _char(A0, A1, tau, s)
        if not np.all(np.isfinite(M)):
            return s, math.inf, False
        try:
            sig = float(np.linalg.svd(M, compute_uv=False)[-1])
        except np.linalg.LinAlgError:
            return s, math.inf, False
    res = sig / (abs(s) + scale * max(1.0, abs(np.exp(-s * tau))))
    return s, res, converged and res < 1e-8


def rightmost_roots(
    A0: FloatArray,
    A1: FloatArray,
    tau: float,
    k: int = 6,
    n_nodes: int | None = None,
) -> CharacteristicRoots:
    """Rightmost ``k`` characteristic roots of ``det(sI - A0 - A1 e^{-s tau}) = 0``.

    Parameters
    ----------
    A0, A1 : ndarray, shape (n, n)
        System matrices (1/s).
    tau : float
        Constant delay (s), ``>= 0``; ``tau = 0`` returns eigenvalues of ``A0 + A1``.
    k : int
        Number of roots wanted.
    n_nodes : int, optional
        Chebyshev degree ``N``; default ``max(20, min(60, 8 + ceil(4 tau (||A0|| + ||A1||))))``.

    Returns
    -------
    CharacteristicRoots
    """
    A0 = real_matrix("rightmost_roots", A0, "A0")
    A1 = real_matrix("rightmost_roots", A1, "A1")
    if A0.shape != A1.shape:
        raise ArgumentError("rightmost_roots", "A1", f"must have the shape of A0 {A0.shape}, "
                                                     f"got {A1.shape}")
    tau = delay("rightmost_roots", tau)
    k = check_count("rightmost_roots", k, "k", A0.shape[0] * 1000)
    if n_nodes is not None:
        n_nodes = check_count("rightmost_roots", n_nodes, "n_nodes", MAX_NODES)
    if tau == 0.0:
        ev = np.linalg.eigvals(A0 + A1).astype(complex)
        order = np.argsort(-ev.real, kind="stable")
        ev = ev[order][:k]
        return CharacteristicRoots(ev, np.zeros(ev.size), 0.0, 0, np.ones(ev.size, bool))
    if n_nodes is None:
        rho = float(np.linalg.norm(A0, 2) + np.linalg.norm(A1, 2))
        n_nodes = int(max(20, min(60, 8 + np.ceil(4.0 * tau * rho))))
    big = chebyshev_generator(A0, A1, tau, n_nodes)
    ev = np.linalg.eigvals(big)
    order = np.argsort(-ev.real, kind="stable")
    cand = ev[order][: max(2 * k, k + 4)]
    roots: list[complex] = []
    res: list[float] = []
    conv: list[bool] = []
    for s0 in cand:
        s, r, c = newton_root(A0, A1, tau, complex(s0))
        if not c or abs(s - s0) > 0.5 * (1.0 + abs(s0)):
            s, r, c = complex(s0), newton_root(A0, A1, tau, complex(s0), maxiter=0)[1], False
        if any(abs(s - t) <= 1e-8 * (1.0 + abs(s)) for t in roots):
            continue
        roots.append(s)
        res.append(r)
        conv.append(c)
    arr = np.array(roots, dtype=complex)
    order2 = np.argsort(-arr.real, kind="stable")[:k]
    return CharacteristicRoots(arr[order2], np.array(res)[order2], tau, int(n_nodes),
                               np.array(conv, dtype=bool)[order2])
