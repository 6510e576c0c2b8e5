"""Imaginary-axis crossings of ``x' = A0 x(t) + A1 x(t - tau)`` and the exact delay margin.

``s = j omega`` is a characteristic root for some delay iff ``det(j omega I - A0 - z A1) = 0``
with ``|z| = 1`` (then ``z = e^{-j omega tau}``). Two ways of finding all such ``(omega, z)``:

* ``"kronecker"`` (Chen, Gu, Nett, "A new method for computing delay margins for stability of
  linear delay systems", Systems & Control Letters 26 (1995) 107-117): if ``A0 + z A1`` has the
  eigenvalue ``j omega`` then ``A0 + z^{-1} A1`` has ``-j omega``, so the Kronecker sum is
  singular, i.e. ``z`` is an eigenvalue of the quadratic pencil
  ``z^2 (A1 (x) I) + z (A0 (x) I + I (x) A0) + I (x) A1``, solved after linearisation
  (dimension ``2 n^2``); unit-modulus eigenvalues give the candidate crossings.
* ``"scan"``: the number of finite generalised eigenvalues ``z`` of ``(j omega I - A0, A1)``
  inside the unit disc changes exactly where some ``|z(omega)| = 1``; a grid on
  ``(0, ||A0|| + ||A1||]`` (crossings cannot be faster, since ``j omega`` is an eigenvalue of
  ``A0 + z A1``) is followed by bisection. Cheaper for large ``n``; it can miss tangential
  touchings.

Every candidate is refined by Newton's method in ``(s, tau)`` with ``Re s(tau) = 0``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla

from platoonlab.stability._spectral import _traces, newton_root

FloatArray = npt.NDArray[np.float64]

__all__ = ["crossings_kronecker", "crossings_scan", "refine_crossing"]


def _tau_from(omega: float, z: complex) -> float:
    tau = float(np.mod(-np.angle(z), 2.0 * np.pi) / omega)
    return tau


def crossings_kronecker(
    A0: FloatArray, A1: FloatArray, tol: float = 1e-6
) -> list[tuple[float, float]]:
    """Candidate crossings ``(omega, tau)`` (rad/s, s) from the Chen-Gu-Nett pencil."""
    n = A0.shape[0]
    eye = np.eye(n)
    M2 = np.kron(A1, eye)
    M1 = np.kron(A0, eye) + np.kron(eye, A0)
    M0 = np.kron(eye, A1)
    m = n * n
    Z = np.zeros((m, m))
    Im = np.eye(m)
    L = np.block([[Z, Im], [-M0, -M1]])
    R = np.block([[Im, Z], [Z, M2]])
    alpha, beta = sla.eig(L, R, right=False, homogeneous_eigvals=True)
    finite = np.abs(beta) > 1e-12 * np.abs(alpha).clip(min=1e-300)
    z = alpha[finite] / beta[finite]
    z = z[np.abs(np.abs(z) - 1.0) < 1e3 * tol]
    scale = 1.0 + float(np.linalg.norm(A0, 2) + np.linalg.norm(A1, 2))
    out: list[tuple[float, float]] = []
    for zc in z:
        zu = zc / abs(zc)
        ev = np.linalg.eigvals(A0 + zu * A1)
        for s in ev:
            if abs(s.real) < 1e2 * math.sqrt(tol) * scale and s.imag > 1e-9 * scale:
                out.append((float(s.imag), _tau_from(float(s.imag), zu)))
    return out


SCAN_UNIT_TOL = 1e-6
"""Distance from the unit circle within which every generalised eigenvalue ``z`` at a crossing
frequency of the scan gives a candidate delay."""


def _count_inside(A0: FloatArray, A1: FloatArray, omega: float) -> int:
    n = A0.shape[0]
    alpha, beta = sla.eig(1j * omega * np.eye(n) - A0, A1, right=False, homogeneous_eigvals=True)
    return int(np.sum(np.abs(alpha) < np.abs(beta)))


def crossings_scan(
    A0: FloatArray, A1: FloatArray, n_grid: int = 4000
) -> list[tuple[float, float]]:
    """Candidate crossings ``(omega, tau)`` from a frequency scan with bisection."""
    n = A0.shape[0]
    wmax = 1.01 * float(np.linalg.norm(A0, 2) + np.linalg.norm(A1, 2))
    grid = np.concatenate([np.geomspace(1e-6 * wmax, 1e-2 * wmax, n_grid // 4, endpoint=False),
                           np.linspace(1e-2 * wmax, wmax, n_grid - n_grid // 4)])
    counts = [_count_inside(A0, A1, w) for w in grid]
    out: list[tuple[float, float]] = []
    for i in range(len(grid) - 1):
        if counts[i] == counts[i + 1]:
            continue
        lo, hi = float(grid[i]), float(grid[i + 1])
        clo = counts[i]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if _count_inside(A0, A1, mid) == clo:
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-14 * hi:
                break
        omega = 0.5 * (lo + hi)
        alpha, beta = sla.eig(1j * omega * np.eye(n) - A0, A1, right=False,
                              homogeneous_eigvals=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            zs = alpha / beta
        zs = zs[np.isfinite(zs)]
        if zs.size == 0:
            continue
        # every z on the unit circle there: a repeated mode puts several at one frequency,
        # each its own delay (taking the closest one only missed a platoon's first crossing)
        distance = np.abs(np.abs(zs) - 1.0)
        for zc in zs[distance <= max(SCAN_UNIT_TOL, 10.0 * float(distance.min()))]:
            out.append((omega, _tau_from(omega, zc / abs(zc))))
    return out


def refine_crossing(
    A0: FloatArray, A1: FloatArray, omega: float, tau: float, maxiter: int = 20
) -> tuple[float, float, bool]:
    """Newton refinement of a crossing: returns ``(omega, tau, converged)``."""
    s = complex(0.0, omega)
    t = float(tau)
    ok = False
    for _ in range(maxiter):
        s, _res, conv = newton_root(A0, A1, t, s)
        if not conv:
            return omega, tau, False
        try:
            with np.errstate(all="ignore"):
                T1, _T2, Tt = _traces(A0, A1, t, s)
        except np.linalg.LinAlgError:  # M(s) exactly singular: s is a (repeated) root, which
            break  # need not be on the axis (the check below decides; it was taken as a crossing)
        # ds/dtau = -F_tau / F_s = -Tt / T1 (valid for multiple roots: F = f^m)
        dsdt = -Tt / T1
        if not np.isfinite(dsdt) or dsdt.real == 0:
            break
        step = s.real / dsdt.real
        t -= step
        if not np.isfinite(t) or t < 0:
            return omega, tau, False
        if abs(step) < 1e-14 * max(1.0, abs(t)) and abs(s.real) < 1e-12 * (1 + abs(s)):
            ok = True
            break
    s, _res, conv = newton_root(A0, A1, t, s)
    ok = ok or (conv and abs(s.real) < 1e-10 * (1 + abs(s)))
    return abs(s.imag), t, ok and t >= 0
