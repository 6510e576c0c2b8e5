"""General linear systems with one delay, ``x'(t) = A0 x(t) + A1 x(t - tau(t))``."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from platoonlab.errors import PlatoonlabInputError
from platoonlab.stability._crossing import crossings_kronecker, crossings_scan, refine_crossing
from platoonlab.stability._intervals import StabilityIntervals
from platoonlab.stability._lmi import (
    DEFAULT_THRESHOLD,
    LmiResult,
    MaxDelayResult,
    check_solver,
    criterion_test,
    max_delay_of_test,
    not_hurwitz,
    start_delay,
)
from platoonlab.stability._margin import DelayMargin
from platoonlab.stability._spectral import CharacteristicRoots, rightmost_roots

FloatArray = npt.NDArray[np.float64]

__all__ = ["DelaySystem"]


@dataclass(frozen=True, eq=False)
class DelaySystem:
    """``x'(t) = A0 x(t) + A1 x(t - tau(t))`` with real ``n x n`` matrices (1/s).

    Parameters
    ----------
    A0, A1 : array_like, shape (n, n)
        Undelayed and delayed state matrices; square, same shape, finite.

    Raises
    ------
    PlatoonlabInputError
        If the matrices are not square, differ in shape, or are not finite.
    """

    A0: FloatArray
    A1: FloatArray

    def __post_init__(self) -> None:
        mats = []
        for name in ("A0", "A1"):
            M = np.array(getattr(self, name), dtype=float, copy=True)
            if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
                raise PlatoonlabInputError(
                    f"stability: {name} must be a non-empty square matrix, got shape {M.shape}")
            if not np.all(np.isfinite(M)):
                raise PlatoonlabInputError(f"stability: {name} must be finite")
            M.setflags(write=False)
            mats.append(M)
        if mats[0].shape != mats[1].shape:
            raise PlatoonlabInputError(
                f"stability: A0 {mats[0].shape} and A1 {mats[1].shape} must have the same shape")
        object.__setattr__(self, "A0", mats[0])
        object.__setattr__(self, "A1", mats[1])

    @property
    def n(self) -> int:
        """State dimension."""
        return int(self.A0.shape[0])

    @property
    def delay_free_stable(self) -> bool:
        """Whether ``A0 + A1`` is Hurwitz."""
        return bool(np.max(np.linalg.eigvals(self.A0 + self.A1).real) < 0.0)

    def rightmost_roots(self, tau: float, k: int = 6, n_nodes: int | None = None
                        ) -> CharacteristicRoots:
        """Rightmost ``k`` characteristic roots at constant delay ``tau`` (s).

        Chebyshev collocation of the infinitesimal generator (Breda, Maset, Vermiglio, SIAM J.
        Sci. Comput. 27 (2005) 482-495) with ``n_nodes`` nodes, then Newton refinement on
        ``det(sI - A0 - A1 e^{-s tau}) = 0``. See :func:`rightmost_roots`.
        """
        return rightmost_roots(self.A0, self.A1, tau, k=k, n_nodes=n_nodes)

    def exact_margin(self, method: Literal["auto", "kronecker", "scan"] = "auto",
                     verify: bool = True) -> DelayMargin:
        """Exact constant-delay margin: smallest ``tau > 0`` with a root on the imaginary axis.

        Parameters
        ----------
        method : {"auto", "kronecker", "scan"}
            Crossing search (see :mod:`platoonlab.stability._crossing`); ``"auto"`` uses the
            Chen-Gu-Nett Kronecker pencil for ``n <= 20`` and the frequency scan otherwise.
        verify : bool
            Check with :meth:`rightmost_roots` that the system is stable at ``0.99 tau`` and
            unstable at ``1.01 tau`` (result in ``verified``).

        Returns
        -------
        DelayMargin
            ``tau = 0`` if ``A0 + A1`` is not Hurwitz, ``inf`` if no crossing exists.
        """
        if not self.delay_free_stable:
            return DelayMargin(0.0, math.nan, None, None, False, method="delay-system",
                               note="A0 + A1 is not Hurwitz")
        if method == "auto":
            method = "kronecker" if self.n <= 20 else "scan"
        if method == "kronecker":
            cands = crossings_kronecker(self.A0, self.A1)
        elif method == "scan":
            cands = crossings_scan(self.A0, self.A1)
        else:
            raise PlatoonlabInputError(f"stability: unknown margin method {method!r}")
        refined: list[tuple[float, float]] = []
        for omega, tau in cands:
            w2, t2, ok = refine_crossing(self.A0, self.A1, omega, tau)
            if ok and w2 > 0:
                t2 = float(np.mod(t2, 2 * np.pi / w2)) if t2 > 2 * np.pi / w2 else t2
                refined.append((w2, t2))
        if not refined:
            return DelayMargin(math.inf, math.nan, None, None, True,
                               method=f"delay-system/{method}", note="no imaginary-axis crossing")
        omega, tau = min(refined, key=lambda p: p[1])
        verified: bool | None = None
        if verify and tau > 0:
            below = self.rightmost_roots(0.99 * tau, k=4)
            above = self.rightmost_roots(1.01 * tau, k=4)
            verified = bool(below.stable and not above.stable)
        return DelayMargin(float(tau), float(omega), None, None, True,
                           method=f"delay-system/{method}", verified=verified)

    def stability_intervals(self, bound: float) -> StabilityIntervals:
        """Every interval of constant delays (s) up to ``bound`` for which the system is
        asymptotically stable: from the imaginary-axis crossings, their images θ + 2πk/ω and
        the number of unstable roots between them
        (:func:`~platoonlab.stability._intervals.system_intervals`). Stability may be lost and
        regained as the delay grows, or start only at a positive delay (A0 + A1 unstable)."""
        from platoonlab.stability._intervals import system_intervals

        return system_intervals(self.A0, self.A1, float(bound))

    def lmi(self, criterion: str, tau: float, h: float = 0.0, order: int | None = None,
            solver: str = "CLARABEL", threshold: float = DEFAULT_THRESHOLD) -> LmiResult:
        """Strict-feasibility test of one LMI criterion at delay ``tau`` (s), rate bound ``h``.

        See :meth:`max_delay` for the criteria and :mod:`platoonlab.stability._lmi` for the
        definition of feasible / infeasible / inconclusive.
        """
        return criterion_test(self.A0, self.A1, criterion, h, order, check_solver(solver),
                              threshold)(tau)

    def max_delay(self, criterion: str, h: float = 0.0, order: int | None = None,
                  solver: str = "CLARABEL", rtol: float = 1e-4,
                  threshold: float = DEFAULT_THRESHOLD,
                  limit: Callable[[Any], Any] | None = None) -> MaxDelayResult:
        """Largest delay (s) certified by an LMI criterion, by bracketing and bisection.

        Parameters
        ----------
        criterion : {"theorem2", "jensen", "wirtinger", "bessel-legendre"}
            ``"theorem2"``: the seed's eq. (36), symmetrised (Yang et al., IJCAS 2019).
            ``"jensen"`` / ``"wirtinger"`` with ``h = 0``: Seuret & Gouaisbaut, Automatica 49
            (2013) 2860-2866 (Jensen-based and Theorem 5), i.e. orders 0 and 1 of
            ``"bessel-legendre"`` (Seuret & Gouaisbaut, Systems & Control Letters 81 (2015)
            1-7, LKF with ``P_N > 0``), default order 2. With ``h > 0``: time-varying delay
            ``0 <= tau(t) <= tau``, ``tau'(t) <= h``, Jensen resp. Wirtinger inequality on the
            two sub-intervals with the reciprocally convex combination of Park, Ko, Jeong,
            Automatica 47 (2011) 235-238 (Bessel-Legendre: constant delay only).
        h : float
            Bound on the delay derivative, ``0 <= h < 1``; ``0`` means constant delay (for
            theorem2, eq. 36 with ``h = 0``).
        order : int, optional
            Bessel-Legendre order ``N``.
        solver : str
            ``"CLARABEL"`` (default), ``"SCS"``, or ``"MOSEK"`` if installed.
        rtol : float
            Relative bisection tolerance.
        limit : callable, optional
            Wraps every LMI test (``tau -> LmiResult``), e.g. a time budget
            (:class:`~platoonlab.stability._progress.Budget.wrap`).

        Returns
        -------
        MaxDelayResult
        """
        name = check_solver(solver)
        test = criterion_test(self.A0, self.A1, criterion, h, order, name, threshold)
        if not self.delay_free_stable:
            return not_hurwitz(criterion, h, name, order, "A0 + A1 is not Hurwitz")
        return max_delay_of_test(test, criterion, h, name, order, rtol, limit,
                                 tau_start=start_delay([(self.A0, self.A1)]))
