"""Spectral abscissa of the platoon's linear closed loop at one constant delay.

The abscissa ``max Re s`` over the characteristic roots decides asymptotic stability of the
linear loop: negative, every solution decays like ``e^{(max Re s + ε) t}``, however large its
transient; positive, almost every solution grows. :mod:`platoonlab.simulation` asks it when a
run crosses its blow-up threshold, so that a large transient of a stable, strongly non-normal
platoon is not called diverged.

With every state delayed (seed eq. 16–17) the characteristic function factorises over the
eigenvalues ``λ`` of ``H`` (Schur triangularisation, see :mod:`platoonlab.stability._margin`):
the roots are those of the 3-state modes ``s³ + λ (ka s² + kv s + kx) e^{-sτ}``, found per mode
with :func:`~platoonlab.stability.rightmost_roots` (a complex pair λ, λ̄ as one real 6-state
system). With only the received states delayed the full ``3n`` system is used (up to
:data:`FULL_SYSTEM_MAX_STATES` states). The verdict is cross-checked against the delays where roots
cross the imaginary axis (an independent computation: τ inside a stable interval, which also
holds in a window of delays of a loop unstable without delay); when the two disagree, or a root
did not converge, no verdict is given.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from platoonlab.stability._checks import delay, gains, real_matrix
from platoonlab.stability._checks import states as check_states
from platoonlab.stability._margin import factorised_delay_margin, h_eigenvalues
from platoonlab.stability._matrices import mode_matrices, platoon_matrices
from platoonlab.stability._spectral import CharacteristicRoots, rightmost_roots

FloatArray = npt.NDArray[np.float64]

__all__ = ["FULL_SYSTEM_MAX_STATES", "SpectralAbscissa", "loop_abscissa", "spectral_abscissa"]

FULL_SYSTEM_MAX_STATES = 48
"""Largest state dimension (3n) for which the unfactorised (received-states) system is solved."""
ROOT_TOLERANCE = 1e-7
"""|max Re s| (1/s) below which the sign of the abscissa is not trusted (a root on the axis)."""


@dataclass(frozen=True)
class SpectralAbscissa:
    """Rightmost characteristic root of the linear loop at one constant delay.

    Attributes
    ----------
    abscissa : float
        ``max Re s`` over the characteristic roots, 1/s (NaN when undecided).
    frequency : float
        ``|Im s|`` of that root, rad/s.
    tau : float
        The delay, s.
    decided : bool
        Whether the sign of ``abscissa`` is trusted: the root converged, it is farther than
        ``ROOT_TOLERANCE`` from the imaginary axis, and the exact delay margin agrees
        (stable iff ``tau`` is below the margin).
    note : str
        Why no verdict was given (empty when decided).
    """

    abscissa: float
    frequency: float
    tau: float
    decided: bool
    note: str = ""

    @property
    def stable(self) -> bool | None:
        """True/False for a decided verdict (asymptotically stable / unstable), else None."""
        return None if not self.decided else bool(self.abscissa < 0.0)


def _mode_roots(lam: complex, kx: float, kv: float, ka: float, tau: float
                ) -> CharacteristicRoots:
    """Rightmost roots of the mode(s) of eigenvalue ``lam`` (with λ̄ for a complex one)."""
    C0m, B1 = mode_matrices(1.0, kx, kv, ka)
    C0 = np.asarray(C0m, dtype=float)
    B = np.asarray(B1, dtype=float)
    if abs(lam.imag) == 0.0:
        return rightmost_roots(C0, lam.real * B, tau, k=2)
    a, b = lam.real, lam.imag
    A0 = np.kron(np.eye(2), C0)
    A1 = np.block([[a * B, -b * B], [b * B, a * B]])
    return rightmost_roots(A0, A1, tau, k=2)


def _roots(H: FloatArray, kx: float, kv: float, ka: float, tau: float, states: str
           ) -> list[CharacteristicRoots]:
    if states == "all":
        lams = h_eigenvalues(H)
        lams = lams[lams.imag >= 0.0]  # λ̄ is solved together with λ
        return [_mode_roots(complex(lam), kx, kv, ka, tau) for lam in lams]
    A0, A1 = platoon_matrices(H, kx, kv, ka, states="received")
    return [rightmost_roots(A0, A1, tau, k=4)]


def _crossings_stable(H: FloatArray, kx: float, kv: float, ka: float, tau: float,
                      states: str) -> bool:
    """Stability at ``tau`` (s) from the delays where roots cross the axis: ``tau`` inside a
    stable interval (a loop unstable without delay can be stable in a window of delays, so
    the margin alone would not do)."""
    from platoonlab.stability._intervals import mode_intervals, system_intervals

    bound = 2.0 * tau + 1.0
    if states == "all":
        intervals = mode_intervals(h_eigenvalues(H), kx, kv, ka, bound)
        if intervals is None:  # (not computed: many modes unstable without delay) the margin
            dm = factorised_delay_margin(H, kx, kv, ka)
            return bool(dm.delay_free_stable and tau < dm.tau)
        return intervals.contains(tau)
    return system_intervals(*platoon_matrices(H, kx, kv, ka, states="received"),
                            bound).contains(tau)


def spectral_abscissa(H: npt.ArrayLike, kx: float, kv: float, ka: float, tau: float,
                      states: str = "all") -> SpectralAbscissa:
    """Rightmost characteristic root of the platoon's linear loop at constant delay ``tau``.

    Parameters
    ----------
    H : array_like, shape (n, n)
        ``H = L + P`` of the follower graph.
    kx, kv, ka : float
        Position (1/s³), speed (1/s²) and acceleration (1/s) gains.
    tau : float
        Constant delay, s.
    states : {"all", "received"}
        Which states the delay acts on (seed eq. 16: all).

    Returns
    -------
    SpectralAbscissa
    """
    Hm = real_matrix("spectral_abscissa", getattr(H, "H", H))
    kx, kv, ka = gains("spectral_abscissa", kx, kv, ka)
    tau = delay("spectral_abscissa", tau)
    states = check_states("spectral_abscissa", states)
    if states != "all" and 3 * Hm.shape[0] > FULL_SYSTEM_MAX_STATES:
        return SpectralAbscissa(math.nan, math.nan, float(tau), False,
                                f"received-states system of {3 * Hm.shape[0]} states: not "
                                "solved")
    found = _roots(Hm, kx, kv, ka, float(tau), states)
    best = max(found, key=lambda r: r.max_real)
    s, note = _rightmost(best, lambda: _crossings_stable(Hm, kx, kv, ka, float(tau), states))
    return SpectralAbscissa(s.real, abs(s.imag), float(tau), not note, note)


def _rightmost(found: CharacteristicRoots, crossings_stable: Callable[[], bool]
               ) -> tuple[complex, str]:
    """The rightmost of ``found`` and why its sign is not trusted (empty when it is): it did
    not converge, lies on the imaginary axis, or disagrees with ``crossings_stable()`` (the
    verdict of the delays where roots cross the axis)."""
    top = int(np.argmax(found.roots.real))
    s = complex(found.roots[top])
    if not bool(found.converged[top]):
        return s, "the rightmost root did not converge"
    if abs(s.real) < ROOT_TOLERANCE:
        return s, _on_axis(s)
    if (s.real < 0.0) != crossings_stable():
        return s, "rightmost root and the axis crossings disagree"
    return s, ""


def _on_axis(s: complex) -> str:
    return f"rightmost root on the imaginary axis (Re s = {s.real:.2g} 1/s)"


def _component_root(comp: object, tau: float) -> tuple[complex, str]:
    """Rightmost root (1/s) of one decoupled component of a loop at the delay ``tau`` (s), and
    why its sign is not trusted (empty when it is): as :func:`spectral_abscissa` decides."""
    from platoonlab.stability._intervals import system_intervals

    A0, A1 = comp.A0, comp.A1  # type: ignore[attr-defined]
    if not comp.delayed:  # type: ignore[attr-defined]
        eig = np.linalg.eigvals(A0 + A1)
        s = complex(eig[int(np.argmax(eig.real))])
        return s, ("" if abs(s.real) >= ROOT_TOLERANCE else _on_axis(s))
    return _rightmost(rightmost_roots(A0, A1, tau, k=2),
                      lambda: system_intervals(A0, A1, 2.0 * tau + 1.0).contains(tau))


def loop_abscissa(loop: object, tau: float) -> SpectralAbscissa:
    """Rightmost characteristic root of a linearised closed loop (any controller kind:
    :func:`~platoonlab.stability._linearised.linear_loop`) at the constant delay ``tau`` (s).

    Solved per decoupled component (:func:`~platoonlab.stability._structure.components`), each
    of at most :data:`FULL_SYSTEM_MAX_STATES` states, and cross-checked as
    :func:`spectral_abscissa` is (no verdict if a component's root did not converge, lies on
    the axis or disagrees with its axis crossings). No verdict either for received data
    extrapolated by their age.
    """
    from platoonlab.stability._structure import components

    comps = components(loop.A0, loop.A1, loop.m, loop.A1_age)  # type: ignore[attr-defined]
    refused = ""
    if any(c.A1_age.any() for c in comps):
        refused = "received data extrapolated by their age: not solved"
    elif any(c.A0.shape[0] > FULL_SYSTEM_MAX_STATES for c in comps):
        refused = f"a coupled part of more than {FULL_SYSTEM_MAX_STATES} states: not solved"
    if refused:
        return SpectralAbscissa(math.nan, math.nan, float(tau), False, refused)
    roots = [_component_root(c, float(tau)) for c in comps]
    s, _ = max(roots, key=lambda r: r[0].real)
    note = next((why for _, why in roots if why), "")
    return SpectralAbscissa(s.real, abs(s.imag), float(tau), not note, note)
