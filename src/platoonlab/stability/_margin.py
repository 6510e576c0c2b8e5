"""Exact delay margin of the platoon, factorised over the eigenvalues of ``H``.

With every state delayed (seed eq. 17) ``A0 = C0m (x) I`` and ``A1 = C1m (x) H``, so under a
Schur (or Jordan) triangularisation ``H = U T U^*`` the characteristic matrix is block
triangular and

    det(sI - A0 - A1 e^{-s tau}) = prod_k [ s^3 + lambda_k (ka s^2 + kv s + kx) e^{-s tau} ],

whether or not ``H`` is diagonalisable. Each factor is a scalar quasi-polynomial whose
imaginary-axis roots ``s = j omega`` satisfy ``omega^6 = |lambda|^2 |q(j omega)|^2`` (a cubic in
``u = omega^2``), and the phase condition ``e^{-j omega tau} = j omega^3 / (lambda q(j omega))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab._args import got
from platoonlab.errors import ArgumentError, PlatoonlabInputError
from platoonlab.stability._checks import count, gains, real_matrix
from platoonlab.stability._checks import eigenvalues as _eigenvalues

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]
BoolArray = npt.NDArray[np.bool_]

__all__ = [
    "DelayMargin",
    "closed_form_eigenvalues",
    "factorised_delay_margin",
    "h_eigenvalues",
    "mode_delay_margins",
]


def _readonly(a: npt.ArrayLike, dtype: type) -> npt.NDArray[Any]:
    arr: npt.NDArray[Any] = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class DelayMargin:
    """Exact delay margin of a linear system with one constant delay.

    Attributes
    ----------
    tau : float
        Delay margin in s: the system is asymptotically stable for every constant delay in
        ``[0, tau)``. ``0.0`` if it is unstable without delay, ``math.inf`` if no characteristic
        root ever reaches the imaginary axis.
    critical_frequency : float
        Crossing frequency ``omega`` (rad/s) of the root ``j omega`` at ``tau`` (``nan`` when
        ``tau`` is 0 or infinite).
    critical_eigenvalue : complex or None
        Eigenvalue of ``H`` of the critical mode (factorised computations only).
    critical_mode : int or None
        Index of the critical mode in the per-mode arrays (factorised computations only).
    delay_free_stable : bool
        Whether the system is Hurwitz at ``tau = 0``.
    mode_eigenvalues, mode_taus, mode_frequencies, mode_delay_free_stable : ndarray
        Per distinct mode: eigenvalue of ``H``, its margin (s), crossing frequency (rad/s) and
        delay-free stability. Empty for a general (non-factorised) system.
    method : str
        How the margin was computed.
    verified : bool or None
        For :meth:`DelaySystem.exact_margin`: whether the spectral method confirmed stability
        just below and instability just above ``tau`` (``None`` if not checked).
    note : str
        Free-text remark.
    """

    tau: float
    critical_frequency: float
    critical_eigenvalue: complex | None
    critical_mode: int | None
    delay_free_stable: bool
    mode_eigenvalues: ComplexArray = field(default_factory=lambda: np.zeros(0, complex))
    mode_taus: FloatArray = field(default_factory=lambda: np.zeros(0))
    mode_frequencies: FloatArray = field(default_factory=lambda: np.zeros(0))
    mode_delay_free_stable: BoolArray = field(default_factory=lambda: np.zeros(0, bool))
    method: str = "factorised"
    verified: bool | None = None
    note: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode_eigenvalues", _readonly(self.mode_eigenvalues, complex))
        object.__setattr__(self, "mode_taus", _readonly(self.mode_taus, float))
        object.__setattr__(self, "mode_frequencies", _readonly(self.mode_frequencies, float))
        object.__setattr__(self, "mode_delay_free_stable",
                           _readonly(self.mode_delay_free_stable, bool))


def _is_triangular(M: FloatArray) -> bool:
    return bool(np.array_equal(np.tril(M), M) or np.array_equal(np.triu(M), M))


def _bandwidth(M: FloatArray) -> int:
    """max |i − j| over the nonzero entries of ``M``."""
    rows, cols = np.nonzero(M)
    return int(np.max(np.abs(rows - cols))) if rows.size else 0


BANDED_MAX_WIDTH = 8
"""A symmetric H whose bandwidth is at most this is solved by a banded eigensolver."""


def h_structure(H: npt.ArrayLike) -> str:
    """How :func:`h_eigenvalues` solves ``H``: ``"triangular"``, ``"tridiagonal"``,
    ``"banded"``, ``"symmetric"`` or ``"dense"``."""
    M = np.asarray(H, dtype=float)
    if _is_triangular(M):
        return "triangular"
    if np.array_equal(M, M.T):
        width = _bandwidth(M)
        if width == 1:
            return "tridiagonal"
        if width <= BANDED_MAX_WIDTH and M.shape[0] > 4 * width:
            return "banded"
        return "symmetric"
    return "dense"


def h_eigenvalues(H: npt.ArrayLike, decimals: int = 10) -> ComplexArray:
    """Distinct eigenvalues of ``H`` (complex array, sorted by real then imaginary part).

    From the structure of ``H`` (:func:`h_structure`): a triangular ``H`` (predecessor-type
    graphs, often not diagonalisable) uses the exact diagonal; a symmetric tridiagonal or
    banded one (bidirectional graphs) :func:`scipy.linalg.eigvalsh_tridiagonal` /
    :func:`scipy.linalg.eig_banded`; another symmetric one :func:`numpy.linalg.eigvalsh`;
    otherwise :func:`numpy.linalg.eigvals`. Values equal after rounding to ``decimals`` are
    merged.
    """
    M = real_matrix("h_eigenvalues", H)
    if isinstance(decimals, bool) or not isinstance(decimals, int | np.integer):
        raise ArgumentError("h_eigenvalues", "decimals", f"must be an integer, {got(decimals)}")
    kind = h_structure(M)
    if kind == "triangular":
        ev = np.diag(M).astype(complex)
    elif kind == "tridiagonal":
        from scipy.linalg import eigvalsh_tridiagonal

        ev = eigvalsh_tridiagonal(np.diag(M).copy(), np.diag(M, 1).copy()).astype(complex)
    elif kind == "banded":
        from scipy.linalg import eig_banded

        width = _bandwidth(M)
        bands = np.zeros((width + 1, M.shape[0]))
        for k in range(width + 1):  # lower form: bands[k, j] = M[j + k, j]
            bands[k, :M.shape[0] - k] = np.diag(M, -k)
        ev = eig_banded(bands, lower=True, eigvals_only=True).astype(complex)
    elif kind == "symmetric":
        ev = np.linalg.eigvalsh(M).astype(complex)
    else:
        ev = np.linalg.eigvals(M).astype(complex)
    return _distinct(ev, decimals)


def _distinct(ev: ComplexArray, decimals: int = 10) -> ComplexArray:
    scale = max(1.0, float(np.max(np.abs(ev)))) if ev.size else 1.0
    key = np.round(ev / scale, decimals)
    key = key.real + 0.0 + 1j * (key.imag + 0.0)  # drop signed zeros
    _, idx = np.unique(key, return_index=True)
    out = ev[np.sort(idx)]
    order = np.lexsort((out.imag, out.real))
    return np.asarray(out[order], dtype=complex)


def closed_form_eigenvalues(kind: str, n: int, weight: float = 1.0, pin: float = 1.0) -> FloatArray:
    """Eigenvalues of ``H`` for the uniform-weight builders, without forming ``H``.

    Parameters
    ----------
    kind : str
        ``"bidirectional-leader"`` (``H = w L_path + p I``: ``p + 2w(1 - cos(k pi / n))``,
        k = 0..n-1), ``"bidirectional"`` (path Laplacian grounded at one end:
        ``2w(1 - cos((2k - 1) pi / (2n + 1)))``, k = 1..n), ``"complete"`` (``p`` once and
        ``p + n w`` n-1 times), ``"predecessor"`` (``w``), ``"predecessor-leader"`` (``p``
        for follower 1 — which has no predecessor among followers — and ``w + p``),
        ``"two-predecessor"`` (``w`` for follower 1, ``2w`` for the others).
    n : int
        Number of followers.
    weight, pin : float
        Edge weight ``w`` and pinning gain ``p`` as in :mod:`platoonlab.topology`.

    Returns
    -------
    ndarray
        All ``n`` eigenvalues (with multiplicity), ascending.

    Notes
    -----
    The path-Laplacian spectra are classical (e.g. Brouwer & Haemers, *Spectra of Graphs*,
    Springer 2012, §1.4.4); the tests compare each formula with a dense eigensolver.
    """
    n = count("closed_form_eigenvalues", n)
    w, p = float(weight), float(pin)
    if kind == "bidirectional-leader":
        k = np.arange(n)
        ev = p + 2.0 * w * (1.0 - np.cos(k * np.pi / n))
    elif kind == "bidirectional":
        k = np.arange(1, n + 1)
        ev = 2.0 * w * (1.0 - np.cos((2 * k - 1) * np.pi / (2 * n + 1)))
    elif kind == "complete":
        ev = np.concatenate([[p], np.full(n - 1, p + n * w)])
    elif kind == "predecessor":
        ev = np.full(n, w)
    elif kind == "predecessor-leader":
        ev = np.concatenate([[p], np.full(n - 1, w + p)])
    elif kind == "two-predecessor":
        ev = np.concatenate([[w], np.full(n - 1, 2.0 * w)])
    else:
        raise PlatoonlabInputError(f"stability: no closed form for topology kind {kind!r}")
    return np.sort(ev)


def _delay_free_stable(lam: ComplexArray, kx: float, kv: float, ka: float) -> BoolArray:
    """Hurwitz test of s^3 + lam (ka s^2 + kv s + kx), vectorised over ``lam``."""
    stable = np.zeros(lam.shape, dtype=bool)
    real = lam.imag == 0.0
    if np.any(real):
        lr = lam.real[real]
        a2, a1, a0 = lr * ka, lr * kv, lr * kx
        # Routh-Hurwitz for a monic cubic: a2 > 0, a0 > 0 and a2 a1 > a0.
        stable[real] = (a2 > 0) & (a0 > 0) & (a2 * a1 > a0)
    if np.any(~real):
        lc = lam[~real]
        comp = np.zeros((lc.size, 3, 3), dtype=complex)
        comp[:, 0, 0] = -lc * ka
        comp[:, 0, 1] = -lc * kv
        comp[:, 0, 2] = -lc * kx
        comp[:, 1, 0] = 1.0
        comp[:, 2, 1] = 1.0
        roots = np.linalg.eigvals(comp)
        stable[~real] = np.max(roots.real, axis=1) < 0.0
    return stable


def mode_delay_margins(
    eigenvalues: npt.ArrayLike, kx: float = 1.0, kv: float = 1.0, ka: float = 1.5
) -> DelayMargin:
    """Exact delay margin of ``s^3 + lam q(s) e^{-s tau}`` for each ``lam``, vectorised.

    Parameters
    ----------
    eigenvalues : array_like
        Eigenvalues of ``H`` (real or complex); duplicates are merged.
    kx, kv, ka : float
        Gains (1/s^3, 1/s^2, 1/s); ``q(s) = ka s^2 + kv s + kx``.

    Returns
    -------
    DelayMargin
        Overall margin (minimum over modes) and per-mode arrays.

    Notes
    -----
    For each mode the crossing frequencies are the positive roots ``u = omega^2`` of
    ``u^3 - |lam|^2 (ka^2 u^2 + (kv^2 - 2 kx ka) u + kx^2) = 0`` (batched companion eigenvalues,
    then Newton polishing); the smallest delay with the phase match is
    ``tau = mod(-arg z, 2 pi) / omega`` with ``z = j omega^3 / (lam q(j omega))``.
    The characteristic roots depend continuously on ``tau`` and none can come from
    ``Re s = +inf`` (retarded type), so the first crossing ends the stability interval.
    """
    kx, kv, ka = gains("mode_delay_margins", kx, kv, ka)
    lam = _distinct(_eigenvalues("mode_delay_margins", eigenvalues))
    m = lam.size
    stable = _delay_free_stable(lam, kx, kv, ka)
    a2 = np.abs(lam) ** 2
    c2 = -a2 * ka**2
    c1 = -a2 * (kv**2 - 2.0 * kx * ka)
    c0 = -a2 * kx**2
    comp = np.zeros((m, 3, 3))
    comp[:, 0, 0] = -c2
    comp[:, 0, 1] = -c1
    comp[:, 0, 2] = -c0
    comp[:, 1, 0] = 1.0
    comp[:, 2, 1] = 1.0
    u = np.linalg.eigvals(comp)  # (m, 3)
    scale = 1.0 + np.abs(u)
    ok = (np.abs(u.imag) <= 1e-7 * scale) & (u.real > 0)
    ur = np.where(ok, u.real, 1.0)
    for _ in range(3):  # Newton polish of the (simple) positive roots
        f = ((ur + c2[:, None]) * ur + c1[:, None]) * ur + c0[:, None]
        df = (3.0 * ur + 2.0 * c2[:, None]) * ur + c1[:, None]
        step = np.where(np.abs(df) > 0, f / np.where(df == 0, 1.0, df), 0.0)
        ur = np.where(ok, ur - step, ur)
    omega = np.sqrt(np.abs(ur))
    jw = 1j * omega
    q = ka * jw**2 + kv * jw + kx
    with np.errstate(divide="ignore", invalid="ignore"):
        z = 1j * omega**3 / (lam[:, None] * q)
        tau_all = np.mod(-np.angle(z), 2.0 * np.pi) / omega
    tau_all = np.where(ok, tau_all, np.inf)
    best = np.argmin(tau_all, axis=1)
    rows = np.arange(m)
    mode_tau = tau_all[rows, best]
    mode_omega = np.where(np.isfinite(mode_tau), omega[rows, best], np.nan)
    mode_tau = np.where(stable, mode_tau, 0.0)
    mode_omega = np.where(stable, mode_omega, np.nan)
    delay_free_stable = bool(np.all(stable))
    if not delay_free_stable:
        k = int(np.flatnonzero(~stable)[0])
        return DelayMargin(0.0, math.nan, complex(lam[k]), k, False, lam, mode_tau, mode_omega,
                           stable, method="factorised",
                           note=f"unstable without delay (mode {k})")
    k = int(np.argmin(mode_tau))
    tau = float(mode_tau[k])
    freq = float(mode_omega[k]) if math.isfinite(tau) else math.nan
    return DelayMargin(tau, freq, complex(lam[k]), k, True, lam, mode_tau, mode_omega, stable,
                       method="factorised")


def factorised_delay_margin(
    H: Any, kx: float = 1.0, kv: float = 1.0, ka: float = 1.5
) -> DelayMargin:
    """Exact constant-delay margin of the platoon with all states delayed (seed eq. 17).

    Parameters
    ----------
    H : array_like, shape (n, n), or Topology
        ``H = L + P``; a :class:`~platoonlab.topology.Topology` is accepted too.
    kx, kv, ka : float
        Gains (seed: ``kx = kv = 1``, ``ka = beta``).

    Returns
    -------
    DelayMargin
        See :func:`mode_delay_margins`; per-mode arrays over the distinct eigenvalues of ``H``.
    """
    Hm = getattr(H, "H", H)
    return mode_delay_margins(h_eigenvalues(Hm), kx, kv, ka)
