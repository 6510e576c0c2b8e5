"""LMI delay criteria, strict-feasibility checking and bisection for the largest delay.

Strict LMIs ``M(X) < 0, X > 0`` are homogeneous in the variables, so we normalise the
symmetric variables by ``sum_X trace(X)/dim(X) = (number of symmetric variables)`` (mean
eigenvalue 1) and maximise a margin ``t``: ``M(X) + t I <= 0``, ``X - t I >= 0``. The
normalisation excludes ``X = 0``, so the optimal ``t`` is negative when no strict solution
exists, and ``t`` is dimensionless. Both verdicts are verified, neither rests on the solver's
word alone:

- **feasible**: ``t > threshold`` (default ``1e-9``) *and* the matrices rebuilt in NumPy from
  the solver's variables are definite with a margin: ``max eig M < -VERIFY_MARGIN ||M||`` and
  ``min eig X > VERIFY_MARGIN ||X||`` (``VERIFY_MARGIN = 1e-10``, some 1e6 times the rounding
  error of assembling the matrices and of their eigenvalues). Such a point is a certificate
  whatever the solver's accuracy.
- **infeasible**: the solver reports ``optimal`` (not ``optimal_inaccurate``) and ``t`` is below
  ``-infeasible_margin(solver)``: 100 times the solver's accuracy (:data:`SOLVER_ACCURACY`:
  1e-8 for Clarabel and MOSEK, 1e-4 for SCS), so that no point within the solver's
  tolerance of the optimum could be strictly feasible.
- **inconclusive** otherwise: near the boundary (``-infeasible_margin < t <= threshold``), a
  failed NumPy check, an inaccurate solve, a solver failure or exception.

:func:`bisect_max_delay` returns the largest *verified-feasible* delay; inconclusive points
count as not certified and are reported (``n_inconclusive``, ``note``). The numbers are kept in
:class:`LmiResult`.
"""

from __future__ import annotations

import functools
import importlib.util
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from platoonlab.errors import ArgumentError, PlatoonlabInputError, show_value

FloatArray = npt.NDArray[np.float64]
Status = Literal["feasible", "infeasible", "inconclusive"]

__all__ = [
    "CRITERIA",
    "SDP_SOLVERS",
    "LiftedWirtingerTest",
    "LmiResult",
    "MaxDelayResult",
    "bisect_max_delay",
    "check_solver",
    "criterion_test",
    "infeasible_margin",
    "installed_sdp_solvers",
    "lift_jensen_to_wirtinger",
    "lmi_feasibility",
    "max_delay_of_test",
    "solver_refusal",
]

CRITERIA: tuple[str, ...] = ("theorem2", "jensen", "wirtinger", "bessel-legendre")
DEFAULT_THRESHOLD = 1e-9
VERIFY_MARGIN = 1e-10
"""Relative margin of the NumPy definiteness check of a feasible point (of ``||M||₂``)."""
SDP_SOLVERS: tuple[str, ...] = ("CLARABEL", "SCS", "MOSEK")
"""The solvers of semidefinite programs the LMI criteria may be given (``--solver``)."""
SOLVER_ACCURACY = {"CLARABEL": 1e-8, "MOSEK": 1e-8, "SCS": 1e-4}
"""Default feasibility/gap tolerances of the SDP solvers (dimensionless, as ``t`` is)."""


def infeasible_margin(solver: str, threshold: float = DEFAULT_THRESHOLD) -> float:
    """How far below zero the optimal margin ``t`` must be for "infeasible": 100× the
    solver's accuracy (1e-4 for an unknown solver), at least ``threshold``."""
    return max(float(threshold), 100.0 * SOLVER_ACCURACY.get(str(solver).upper(), 1e-6))


def _definite_margins(negs: list[Any], poss: list[Any]) -> tuple[float, float, bool]:
    """(max eig of the negatives, min eig of the positives, both definite with the relative
    :data:`VERIFY_MARGIN`)."""
    max_eig, min_eig, ok = -math.inf, math.inf, True
    for M, sign in [*((M, -1.0) for M in negs), *((M, 1.0) for M in poss)]:
        S = (M + M.T) / 2
        ev = np.linalg.eigvalsh(S)
        scale = max(float(np.max(np.abs(ev))), 1e-300)
        if sign < 0:
            max_eig = max(max_eig, float(ev[-1]))
            ok = ok and float(ev[-1]) < -VERIFY_MARGIN * scale
        else:
            min_eig = min(min_eig, float(ev[0]))
            ok = ok and float(ev[0]) > VERIFY_MARGIN * scale
    return max_eig, min_eig, ok


@dataclass(frozen=True)
class LmiResult:
    """Outcome of one strict-LMI feasibility test.

    Attributes
    ----------
    status : {"feasible", "infeasible", "inconclusive"}
    margin : float
        Optimal margin ``t`` (nan if the solver gave none).
    max_eig : float
        Largest eigenvalue of the rebuilt negative-definite LMI matrices (must be < 0).
    min_var_eig : float
        Smallest eigenvalue of the rebuilt positive-definite matrices (must be > 0).
    solver : str
    solver_status : str
        cvxpy status string, or ``"error: ..."`` if the solver raised.
    tau : float
        Delay (s) tested.
    h : float
        Bound on the delay derivative (dimensionless) tested.
    criterion : str
    threshold : float
        Margin threshold used.
    solve_time : float
        Wall time (s).
    message : str
    """

    status: Status
    margin: float
    max_eig: float
    min_var_eig: float
    solver: str
    solver_status: str
    tau: float
    h: float
    criterion: str
    threshold: float = DEFAULT_THRESHOLD
    solve_time: float = 0.0
    message: str = ""

    @property
    def feasible(self) -> bool:
        """``status == "feasible"``."""
        return self.status == "feasible"


@dataclass(frozen=True)
class MaxDelayResult:
    """Largest delay for which an LMI criterion is (verified) feasible.

    Attributes
    ----------
    tau : float
        Largest feasible delay found (s); 0.0 if none.
    criterion : str
    h : float
        Bound on the delay derivative.
    status : str
        ``"ok"``, ``"infeasible"`` (no feasible delay down to ``tau_min``), ``"unbounded"``
        (feasible up to ``tau_max``) or ``"inconclusive"`` (no feasible point and some
        inconclusive ones).
    n_bisection : int
        Number of LMI solves.
    last_feasible : LmiResult or None
        The feasibility result at ``tau``.
    solver : str
    order : int or None
        Bessel-Legendre order.
    tau_upper : float
        Smallest delay found not feasible (s), ``inf`` if none.
    n_inconclusive : int
    note : str
    """

    tau: float
    criterion: str
    h: float
    status: str
    n_bisection: int
    last_feasible: LmiResult | None
    solver: str
    order: int | None = None
    tau_upper: float = math.inf
    n_inconclusive: int = 0
    note: str = ""


def _cvxpy() -> Any:
    """cvxpy (:mod:`platoonlab.stability._cvxpy`), imported by the first program it solves."""
    from platoonlab.stability._cvxpy import cvxpy

    return cvxpy


@functools.cache
def _installed_solvers() -> tuple[str, ...]:
    """cvxpy's installed solvers (it tries to import every solver it knows on each call)."""
    return tuple(_cvxpy().installed_solvers())


def _sdp_solver_installed(name: str) -> bool:
    """Whether the SDP solver ``name`` (upper case) can be used. CLARABEL, whose programs of
    the modal decomposition are solved without cvxpy (:mod:`platoonlab.stability._conic`), is
    looked for without importing cvxpy; the others are cvxpy's."""
    if name == "CLARABEL" and importlib.util.find_spec("clarabel") is not None:
        return True
    return importlib.util.find_spec("cvxpy") is not None and name in _installed_solvers()


def installed_sdp_solvers() -> tuple[str, ...]:
    """The names of :data:`SDP_SOLVERS` installed here (imports cvxpy)."""
    return tuple(name for name in SDP_SOLVERS if _sdp_solver_installed(name))


def _cvxpy_solver_names() -> tuple[str, ...]:
    """Every solver cvxpy knows, installed or not (none without cvxpy)."""
    if importlib.util.find_spec("cvxpy") is None:
        return ()
    return tuple(_cvxpy().settings.SOLVERS)


def solver_refusal(solver: Any) -> str | None:
    """Why ``solver`` cannot solve the LMIs (its value and the SDP solvers installed), or
    ``None`` if it is an installed SDP solver of :data:`SDP_SOLVERS` (any case: ``"scs"``).

    A solver of cvxpy's that solves no semidefinite program (OSQP, HIGHS, SCIPY, ...) is
    refused even when installed: cvxpy would fail on every LMI, and each would be reported as
    not certified rather than as the wrong solver.
    """
    name = str(solver).upper()
    if name in SDP_SOLVERS and _sdp_solver_installed(name):
        return None
    if name in SDP_SOLVERS:
        what = "is not installed"
    elif name in _cvxpy_solver_names():
        what = f"is not an SDP solver of the LMIs ({', '.join(SDP_SOLVERS)})"
    else:
        what = "is not installed (no solver has that name)"
    installed = ", ".join(installed_sdp_solvers()) or "none"
    return f"{show_value(solver)} {what}; SDP solvers installed: {installed}"


def check_solver(solver: Any, function: str = "stability", argument: str = "solver") -> str:
    """The upper-case name of the SDP solver ``solver``.

    Parameters
    ----------
    solver : str
        One of :data:`SDP_SOLVERS`, in any case.
    function, argument : str
        The function called and its argument, named by the error.

    Returns
    -------
    str

    Raises
    ------
    ArgumentError
        ``solver`` is not an installed SDP solver (:func:`solver_refusal`).
    """
    reason = solver_refusal(solver)
    if reason is not None:
        raise ArgumentError(function, argument, reason)
    return str(solver).upper()


@dataclass
class LmiProgram:
    """A margin-maximisation program for one criterion, solved again for every value of its
    parameters.

    ``builder(values, bmat)`` returns ``(negatives, positives)``: lists of matrices that must be
    negative / positive definite; it works with cvxpy expressions (``values`` holding cvxpy
    Variables and Parameters) and with NumPy arrays (the independent re-check, and the conic
    data of :mod:`platoonlab.stability._conic`). ``params`` names the parameters, each with
    whether it is non-negative (the sign cvxpy's Parameter is given, for its DPP analysis).
    """

    builder: Callable[[dict[str, Any], Callable[..., Any]], tuple[list[Any], list[Any]]]
    shapes: dict[str, tuple[tuple[int, int], bool]]  # name -> (shape, symmetric)
    params: dict[str, bool] = field(default_factory=dict)  # name -> non-negative
    criterion: str = ""
    _problem: Any = None
    """cvxpy's Problem, built by the first solve through cvxpy."""
    _vars: dict[str, Any] = field(default_factory=dict)
    _parameters: dict[str, Any] = field(default_factory=dict)
    _t: Any = None
    _conic: Any = None
    """The :class:`~platoonlab.stability._conic.ConicLmi` Clarabel solves (False: none)."""
    _solution: dict[str, FloatArray] = field(default_factory=dict)

    def _n_sym(self) -> int:
        return sum(1 for _shape, sym in self.shapes.values() if sym)

    def _build(self) -> None:
        cp = _cvxpy()
        self._vars = {
            name: cp.Variable(shape, symmetric=sym) if sym else cp.Variable(shape)
            for name, (shape, sym) in self.shapes.items()
        }
        self._parameters = {name: cp.Parameter(nonneg=nonneg, name=name)
                            for name, nonneg in self.params.items()}
        t = cp.Variable()
        values: dict[str, Any] = {**self._vars, **self._parameters}
        negs, poss = self.builder(values, cp.bmat)
        cons = []
        for M in negs:
            k = M.shape[0]
            cons.append((M + M.T) / 2 + t * np.eye(k) << 0)
        for M in poss:
            k = M.shape[0]
            cons.append((M + M.T) / 2 - t * np.eye(k) >> 0)
        # Homogeneous normalisation: the mean eigenvalue of the symmetric variables is 1 (so
        # the trivial point X = 0, t = 0 is excluded and t < 0 certifies infeasibility).
        cons.append(sum(cp.trace(self._vars[name]) / shape[0]
                        for name, (shape, sym) in self.shapes.items() if sym) == self._n_sym())
        self._t = t
        self._problem = cp.Problem(cp.Maximize(t), cons)

    def _conic_twin(self) -> Any:
        """The program's conic data for Clarabel (:mod:`platoonlab.stability._conic`), or None
        (a program too large for them, or whose matrices are not affine in its parameters)."""
        if self._conic is None:
            from platoonlab.stability._conic import ConicLmi

            self._conic = ConicLmi.of(self.builder, self.shapes, tuple(self.params)) or False
        return self._conic or None

    def _solve_cvxpy(self, solver: str, numeric: dict[str, float]
                     ) -> tuple[str, float | None, dict[str, FloatArray]]:
        """cvxpy's solve at the parameter values ``numeric``: (status, ``t``, variables)."""
        if self._problem is None:
            self._build()
        assert self._problem is not None and self._t is not None
        for name, parameter in self._parameters.items():
            parameter.value = numeric[name]
        with warnings.catch_warnings():
            # cvxpy warns on "optimal_inaccurate"; that status is kept in the result and a
            # feasible verdict needs the NumPy eigenvalue check anyway
            warnings.filterwarnings("ignore", message="Solution may be inaccurate",
                                    category=UserWarning)
            self._problem.solve(solver=solver)
        tval = self._t.value
        return (str(self._problem.status), None if tval is None else float(tval),
                {name: np.asarray(v.value, dtype=float) for name, v in self._vars.items()
                 if v.value is not None})

    def solve(self, solver: str, tau: float, h: float, numeric: dict[str, float],
              threshold: float = DEFAULT_THRESHOLD) -> LmiResult:
        """Solve at the parameter values ``numeric``: Clarabel on the program's conic data
        where it has them, otherwise through cvxpy."""
        conic = self._conic_twin() if solver == "CLARABEL" else None
        t0 = time.perf_counter()
        try:
            sstatus, tval, solution = (conic.solve(numeric) if conic is not None
                                       else self._solve_cvxpy(solver, numeric))
        except Exception as exc:  # any solver failure becomes "inconclusive"
            return LmiResult("inconclusive", math.nan, math.nan, math.nan, solver,
                             f"error: {type(exc).__name__}: {exc}"[:300], tau, h,
                             self.criterion, threshold, time.perf_counter() - t0,
                             "solver raised an exception")
        elapsed = time.perf_counter() - t0
        self._solution = solution
        if sstatus not in ("optimal", "optimal_inaccurate") or tval is None:
            return LmiResult("inconclusive", math.nan, math.nan, math.nan, solver, sstatus,
                             tau, h, self.criterion, threshold, elapsed,
                             "solver returned no solution")
        tnum = float(tval)
        vals: dict[str, Any] = {**solution, **numeric}
        negs, poss = self.builder(vals, np.block)
        max_eig, min_eig, definite = _definite_margins(negs, poss)
        below = infeasible_margin(solver, threshold)
        if sstatus == "optimal" and tnum <= -below:
            status: Status = "infeasible"
            msg = f"optimal margin t <= -{below:g} (100x the solver's accuracy): no strict solution"
        elif tnum > threshold and definite:
            status = "feasible"
            msg = "margin above threshold and NumPy eigenvalue check passed (with margin)"
        else:
            status = "inconclusive"
            if tnum > threshold:
                msg = "NumPy eigenvalue check failed (not definite with margin)"
            elif tnum > -below:
                msg = (f"margin t = {tnum:.3g} within the solver's accuracy of the boundary "
                       f"({-below:g} < t <= {threshold:g})")
            else:
                msg = f"solver status {sstatus}"
        return LmiResult(status, tnum, max_eig, min_eig, solver, sstatus, tau, h,
                         self.criterion, threshold, elapsed, msg)

    def solution(self) -> dict[str, FloatArray]:
        """The variables of the last solve (NumPy arrays; empty before any solve)."""
        return dict(self._solution)


# --------------------------------------------------------------------------- criteria


def _sel(k: int, n: int, m: int) -> FloatArray:
    """Selector of block ``k`` (0-based) out of ``m`` blocks of size ``n``."""
    E = np.zeros((n, n * m))
    E[:, k * n:(k + 1) * n] = np.eye(n)
    return E


def theorem2_lambda(L11: Any, L12: Any, L22: Any, L14: Any, G: Any, R: Any, tau: Any,
                    bmat: Callable[..., Any]) -> Any:
    """The symmetrised ``Lambda`` of eq. (36) from its distinct blocks.

    ``[[L11, L12, G, L14], [L12ᵀ, L22, 0, 0], [G, 0, −R, 0], [L14ᵀ, 0, 0, −τR]]`` (``G`` is
    symmetric); shared by the full program (:func:`theorem2_program`) and the per-mode one of
    :mod:`platoonlab.stability._theorem2`.
    """
    Z = np.zeros(G.shape)
    return bmat([[L11, L12, G, L14],
                 [L12.T, L22, Z, Z],
                 [G, Z, -R, Z],
                 [L14.T, Z, Z, -tau * R]])


def theorem2_program(A0: FloatArray, A1: FloatArray) -> LmiProgram:
    """Seed Theorem 2 (eq. 36) with the symmetric part of ``Lambda_12``.

    Parameters ``tau`` and ``omh = 1 - h``. ``Lambda_12`` is replaced by
    ``(Lambda_12 + Lambda_21^T)/2 = (1-h) E - tau (C0+C1)^T R C1`` in both off-diagonal
    positions (the quadratic form of eq. 39), and block (4,1) by ``tau C1^T G`` (the transpose of
    block (1,4)), which makes ``Lambda`` symmetric.
    """
    n = A0.shape[0]
    C1 = np.asarray(A1, dtype=float)
    Ac = np.asarray(A0 + A1, dtype=float)

    def builder(v: dict[str, Any], bmat: Callable[..., Any]) -> tuple[list[Any], list[Any]]:
        G, R, E, ta, om = v["G"], v["R"], v["E"], v["tau"], v["omh"]
        L11 = Ac.T @ G + G @ Ac + E + ta * (Ac.T @ R @ Ac) - om * E
        L12 = om * E - ta * (Ac.T @ R @ C1)
        L22 = ta * (C1.T @ R @ C1) - om * E
        L14 = ta * (G @ C1)
        return [theorem2_lambda(L11, L12, L22, L14, G, R, ta, bmat)], [G, R, E]

    shapes = {k: ((n, n), True) for k in ("G", "R", "E")}
    return LmiProgram(builder, shapes, {"tau": True, "omh": False}, "theorem2")


def bessel_legendre_program(A0: FloatArray, A1: FloatArray, order: int) -> LmiProgram:
    """Bessel-Legendre LMI of order ``N`` for a constant delay (Seuret & Gouaisbaut 2015).

    ``N = 0`` is the Jensen-based condition and ``N = 1`` the Wirtinger-based condition of
    Seuret & Gouaisbaut, Automatica 49 (2013), Theorem 5. With
    ``xi = [x(t); x(t-tau); Omega_0/tau; ...; Omega_{N-1}/tau]``, ``Omega_k = int_{t-tau}^t
    l_k((s-t+tau)/tau) x(s) ds`` (shifted Legendre polynomials), the LKF
    ``V = xi0^T P xi0 + int S + tau int int xdot^T R xdot``, ``xi0 = [x; Omega_0..Omega_{N-1}]``
    gives ``He(G^T P F) + e1^T S e1 - e2^T S e2 + tau^2 es^T R es
    - sum_{k=0}^{N} (2k+1) Oh_k^T R Oh_k < 0`` with ``P, S, R > 0``,
    ``Oh_k = e1 - (-1)^k e2 - sum_{i<k} (2i+1)(1 - (-1)^{k+i}) e_{3+i}``.
    """
    n = A0.shape[0]
    N = int(order)
    if N < 0:
        raise PlatoonlabInputError("stability: Bessel-Legendre order must be >= 0")
    m = N + 2
    e = [_sel(k, n, m) for k in range(m)]
    es = A0 @ e[0] + A1 @ e[1]
    Oh = []
    for k in range(N + 1):
        row = e[0] - (-1) ** k * e[1]
        for i in range(k):
            row = row - (2 * i + 1) * (1 - (-1) ** (k + i)) * e[2 + i]
        Oh.append(row)
    Fm = np.vstack([es, *Oh[:N]])

    def builder(v: dict[str, Any], bmat: Callable[..., Any]) -> tuple[list[Any], list[Any]]:
        P, S, R, ta, ta2 = v["P"], v["S"], v["R"], v["tau"], v["tau2"]
        # G = [e1; tau e3; ...]; split so that tau multiplies only the variable part.
        G0 = np.vstack([e[0], *(np.zeros((n, n * m)) for _ in range(N))])
        G1 = np.vstack([np.zeros((n, n * m)), *e[2:]])
        He = G0.T @ P @ Fm + ta * (G1.T @ P @ Fm)
        Phi = He + He.T + e[0].T @ S @ e[0] - e[1].T @ S @ e[1] + ta2 * (es.T @ R @ es)
        for k in range(N + 1):
            Phi = Phi - (2 * k + 1) * (Oh[k].T @ R @ Oh[k])
        return [Phi], [P, S, R]

    shapes = {"P": (((N + 1) * n, (N + 1) * n), True), "S": ((n, n), True),
              "R": ((n, n), True)}
    return LmiProgram(builder, shapes, {"tau": True, "tau2": True},
                      "bessel-legendre" if N >= 2 else ("jensen", "wirtinger")[N])


def _reciprocally_convex_program(A0: FloatArray, A1: FloatArray, wirtinger: bool) -> LmiProgram:
    """The LMI of :func:`jensen_tv_program` (``wirtinger=False``) or
    :func:`wirtinger_tv_program` (``wirtinger=True``): one LKF, two bounding inequalities."""
    n = A0.shape[0]
    m = 5 if wirtinger else 3
    e = [_sel(k, n, m) for k in range(m)]
    es = A0 @ e[0] + A1 @ e[1]
    if wirtinger:
        V = np.vstack([e[0] - e[1], e[0] + e[1] - 2 * e[3], e[1] - e[2], e[1] + e[2] - 2 * e[4]])
    else:
        V = np.vstack([e[0] - e[1], e[1] - e[2]])
    Z = np.zeros((n, n))

    def builder(v: dict[str, Any], bmat: Callable[..., Any]) -> tuple[list[Any], list[Any]]:
        P, Q, S, R, X, ta2, om = v["P"], v["Q"], v["S"], v["R"], v["X"], v["tau2"], v["omh"]
        Rt = bmat([[R, Z], [Z, 3 * R]]) if wirtinger else R
        RX = bmat([[Rt, X], [X.T, Rt]])
        He = e[0].T @ P @ es
        Phi = (He + He.T + e[0].T @ (Q + S) @ e[0] - om * (e[1].T @ Q @ e[1])
               - e[2].T @ S @ e[2] + ta2 * (es.T @ R @ es) - V.T @ RX @ V)
        return [Phi], [P, Q, S, R, RX]

    nx = 2 * n if wirtinger else n
    shapes = {"P": ((n, n), True), "Q": ((n, n), True), "S": ((n, n), True),
              "R": ((n, n), True), "X": ((nx, nx), False)}
    return LmiProgram(builder, shapes, {"tau2": True, "omh": False},
                      "wirtinger" if wirtinger else "jensen")


def jensen_tv_program(A0: FloatArray, A1: FloatArray) -> LmiProgram:
    """Time-varying delay ``0 <= tau(t) <= tau_M``, ``tau' <= h < 1``: Jensen + RCC.

    LKF ``x^T P x + int_{t-tau(t)}^t x^T Q x + int_{t-tau_M}^t x^T S x
    + tau_M int_{-tau_M}^0 int_{t+theta}^t xdot^T R xdot``; Jensen's inequality on
    ``[t-tau(t), t]`` and ``[t-tau_M, t-tau(t)]`` combined by the reciprocally convex lemma of
    Park, Ko, Jeong, Automatica 47 (2011) 235-238 (matrix ``X`` with ``[[R, X],[X^T, R]] > 0``).
    """
    return _reciprocally_convex_program(A0, A1, wirtinger=False)


def wirtinger_tv_program(A0: FloatArray, A1: FloatArray) -> LmiProgram:
    """Time-varying delay: Wirtinger inequality on both sub-intervals + reciprocal convexity.

    Same LKF as :func:`jensen_tv_program`; ``xi = [x, x(t-tau(t)), x(t-tau_M), nu1, nu2]``
    with ``nu1, nu2`` the averages of ``x`` over the two sub-intervals. The Wirtinger bound
    (Seuret & Gouaisbaut 2013, Lemma 3) gives ``R~ = diag(R, 3R)`` on
    ``[x - x_d; x + x_d - 2 nu1]`` and ``[x_d - x_M; x_d + x_M - 2 nu2]``, combined by the
    lemma of Park, Ko, Jeong (2011) with ``[[R~, X],[X^T, R~]] > 0``.
    """
    return _reciprocally_convex_program(A0, A1, wirtinger=True)


def make_program(A0: FloatArray, A1: FloatArray, criterion: str, h: float,
                 order: int | None) -> tuple[LmiProgram, Callable[[float], dict[str, float]]]:
    """The program for ``criterion`` and a map ``tau -> parameter values``."""
    h = float(h)
    if not (0.0 <= h <= 1.0) or (h == 1.0 and criterion not in ("jensen", "wirtinger")):
        raise PlatoonlabInputError(f"stability: delay-rate bound h must be in [0, 1), got {h} "
                                   "(h = 1, a sawtooth, for the time-varying jensen and "
                                   "wirtinger criteria only)")
    if criterion == "theorem2":
        prog = theorem2_program(A0, A1)
        return prog, lambda tau: {"tau": tau, "omh": 1.0 - h}
    if criterion in ("jensen", "wirtinger", "bessel-legendre"):
        if h == 0.0:
            N = {"jensen": 0, "wirtinger": 1}.get(criterion, order if order is not None else 2)
            prog = bessel_legendre_program(A0, A1, int(N))
            return prog, lambda tau: {"tau": tau, "tau2": tau * tau}
        if criterion == "bessel-legendre":
            raise PlatoonlabInputError(
                "stability: the Bessel-Legendre criterion is implemented for constant delays "
                "(h = 0) only")
        prog = (jensen_tv_program if criterion == "jensen" else wirtinger_tv_program)(A0, A1)
        return prog, lambda tau: {"tau2": tau * tau, "omh": 1.0 - h}
    raise PlatoonlabInputError(
        f"stability: unknown criterion {criterion!r}; expected one of {', '.join(CRITERIA)}")


def lmi_feasibility(prog: LmiProgram, values: dict[str, float], solver: str, tau: float,
                    h: float, threshold: float = DEFAULT_THRESHOLD) -> LmiResult:
    """The strict-feasibility test of ``prog`` at the parameter values ``values``."""
    return prog.solve(solver, tau, h, values, threshold)


def delay_test(prog: LmiProgram, values: Callable[[float], dict[str, float]], solver: str,
               h: float, threshold: float = DEFAULT_THRESHOLD) -> Callable[[float], LmiResult]:
    """``tau -> lmi_feasibility(prog, values(tau), ...)``: the test :func:`bisect_max_delay`
    bisects, and the single test of ``DelaySystem.lmi`` / ``common_lyapunov``."""
    def test(tau: float) -> LmiResult:
        return lmi_feasibility(prog, values(float(tau)), solver, float(tau), float(h), threshold)

    return test


def lift_jensen_to_wirtinger(jensen: dict[str, FloatArray]) -> dict[str, FloatArray]:
    """A solution of the time-varying Wirtinger LMI built from one of the Jensen LMI.

    With the same ``P, Q, S, R`` and ``X~ = diag(X, 0)``: ``[[R~, X~], [X~ᵀ, R~]]`` is
    ``[[R, X], [Xᵀ, R]]`` and ``diag(3R, 3R)`` after a permutation, and the Wirtinger ``Phi`` is
    the Jensen ``Phi`` (on ``x, x(t-τ(t)), x(t-τ_M)``) minus ``3 (x + x_d − 2ν1)ᵀ R (…) + 3 (x_d
    + x_M − 2ν2)ᵀ R (…)``, negative definite whenever the Jensen ``Phi`` is. So the Wirtinger
    bound is never below the Jensen bound (Seuret & Gouaisbaut 2013: Wirtinger's inequality is
    Jensen's plus a non-negative term); this lift makes it so numerically too.
    """
    X = jensen["X"]
    n = X.shape[0]
    Xt = np.zeros((2 * n, 2 * n))
    Xt[:n, :n] = X
    return {"P": jensen["P"], "Q": jensen["Q"], "S": jensen["S"], "R": jensen["R"], "X": Xt}


class LiftedWirtingerTest:
    """``tau -> LmiResult`` of the time-varying Wirtinger criterion, backed by Jensen.

    A point the Wirtinger solve does not certify is also tried with the Jensen LMI, whose
    solution is lifted (:func:`lift_jensen_to_wirtinger`) and verified in NumPy against the
    Wirtinger LMI: near the boundary the larger Wirtinger SDP is solved less accurately, which
    made its bound come out below Jensen's (PLF, 4 followers, β = 2.97, h = 0.1: 0.2206 s vs
    0.2231 s). :meth:`jensen` is the Jensen test itself; the solutions of its feasible points
    are kept, so a bisection run through it leaves its bound Wirtinger-certified.
    """

    def __init__(self, A0: FloatArray, A1: FloatArray, h: float, solver: str,
                 threshold: float = DEFAULT_THRESHOLD) -> None:
        self.prog, self.values = make_program(A0, A1, "wirtinger", h, None)
        self.wirtinger = delay_test(self.prog, self.values, solver, h, threshold)
        self.jprog, jvalues = make_program(A0, A1, "jensen", h, None)
        self._jensen = delay_test(self.jprog, jvalues, solver, h, threshold)
        self.certificates: dict[float, dict[str, FloatArray]] = {}

    def jensen(self, tau: float) -> LmiResult:
        """The Jensen test at ``tau`` (s); a feasible point's solution is kept."""
        r = self._jensen(tau)
        if r.feasible:
            self.certificates[float(tau)] = self.jprog.solution()
        return r

    def __call__(self, tau: float) -> LmiResult:
        r = self.wirtinger(tau)
        if r.feasible:
            return r
        return self.lifted(tau, r)

    def lifted(self, tau: float, wirtinger: LmiResult | None = None) -> LmiResult:
        """The Jensen certificate at ``tau`` (s), lifted and verified in NumPy against the
        Wirtinger LMI (no Wirtinger solve); ``wirtinger``: the Wirtinger solve's own result,
        returned if the lift does not verify."""
        r = wirtinger or self._jensen(tau)
        solution = self.certificates.get(float(tau))
        if solution is None:
            rj = self.jensen(tau)
            if not rj.feasible:
                return r if wirtinger is not None else rj
            solution = self.certificates[float(tau)]
        negs, poss = self.prog.builder({**lift_jensen_to_wirtinger(solution),
                                        **self.values(float(tau))}, np.block)
        # the Jensen solution passed the check with margin, and the lift keeps definiteness
        # (see lift_jensen_to_wirtinger): the assembled Wirtinger matrices need only be
        # definite (their norm is larger, so the relative margin of the Jensen check can be
        # lost in it, although the smallest eigenvalue is not)
        max_eig, min_eig, _with_margin = _definite_margins(negs, poss)
        if not (max_eig < 0.0 < min_eig):
            return r
        how = ("the Wirtinger solve: " + r.message if wirtinger is not None else
               "no Wirtinger solve")
        return replace(r, status="feasible", max_eig=max_eig, min_var_eig=min_eig,
                       criterion="wirtinger",
                       message=f"Jensen certificate lifted to the Wirtinger LMI and verified "
                               f"in NumPy ({how})")


def criterion_test(A0: FloatArray, A1: FloatArray, criterion: str, h: float,
                   order: int | None, solver: str, threshold: float = DEFAULT_THRESHOLD
                   ) -> Callable[[float], LmiResult]:
    """``tau -> LmiResult`` of ``criterion`` for the system (A0, A1): the criterion's own test,
    or for the time-varying Wirtinger criterion (``h > 0``) a :class:`LiftedWirtingerTest`."""
    if criterion == "wirtinger" and h > 0.0:
        make_program(A0, A1, criterion, h, order)  # validates h
        return LiftedWirtingerTest(A0, A1, h, solver, threshold)
    prog, values = make_program(A0, A1, criterion, h, order)
    return delay_test(prog, values, solver, h, threshold)


def not_hurwitz(criterion: str, h: float, solver: str, order: int | None,
                note: str) -> MaxDelayResult:
    """The :class:`MaxDelayResult` of a system unstable without delay (no delay certified)."""
    return MaxDelayResult(0.0, criterion, float(h), "infeasible", 0, None, solver, order, 0.0, 0,
                          note)


def start_delay(systems: Sequence[tuple[FloatArray, FloatArray]]) -> float:
    """First delay of the bracketing: ``0.5 / max_k(‖A0_k‖₂ + ‖A1_k‖₂)`` (s)."""
    rho = max(float(np.linalg.norm(A0, 2) + np.linalg.norm(A1, 2)) for A0, A1 in systems)
    return 0.5 / max(rho, 1e-9)


def max_delay_of_test(test: Callable[[float], LmiResult], criterion: str, h: float,
                      solver: str, order: int | None = None, rtol: float = 1e-4,
                      limit: Callable[[Any], Any] | None = None, *,
                      tau_start: float) -> MaxDelayResult:
    """The bound of :meth:`DelaySystem.max_delay` from its criterion's ``test``
    (:func:`criterion_test`; the caller checked that the system is stable without delay).

    ``limit`` wraps every LMI test; the bracketing starts at ``tau_start`` (s). For the
    time-varying Wirtinger criterion the bisection runs on the Jensen LMI, whose bound is
    lifted and verified against the Wirtinger matrices (see :class:`LiftedWirtingerTest`).
    """
    wrap = limit or (lambda t: t)
    if isinstance(test, LiftedWirtingerTest):
        # the time-varying Wirtinger LMI is equivalent to Jensen's (docs/stability.md §3:
        # the averages absorb the Wirtinger terms; the lift gives the converse), so its
        # bound is the Jensen bound, whose certificate is lifted and verified in NumPy
        # against the Wirtinger matrices (no Wirtinger SDP above it can succeed)
        jensen = bisect_max_delay(wrap(test.jensen), "jensen", float(h), solver,
                                  tau_start=tau_start, rtol=rtol)
        if jensen.tau <= 0:
            return replace(jensen, criterion=criterion)
        check = test.lifted(jensen.tau)
        if check.feasible:
            return replace(jensen, criterion=criterion, last_feasible=check,
                           note="; ".join(x for x in (
                               "equivalent to the time-varying Jensen LMI: its bound, "
                               "the certificate lifted and verified", jensen.note) if x))
        tau_start = jensen.tau
    return bisect_max_delay(wrap(test), criterion, float(h), solver, tau_start=tau_start,
                            rtol=rtol, order=order)


def bisect_max_delay(
    test: Callable[[float], LmiResult],
    criterion: str,
    h: float,
    solver: str,
    tau_start: float = 0.1,
    rtol: float = 1e-4,
    tau_min: float = 1e-9,
    tau_max: float = 1e4,
    order: int | None = None,
) -> MaxDelayResult:
    """Largest ``tau`` with ``test(tau).feasible`` by bracketing then bisection.

    Inconclusive points are treated as not feasible (conservative). The bracket grows or
    shrinks by factors of 4 from ``tau_start``; bisection (geometric while the bracket spans
    more than a factor of two) stops when ``hi - lo <= rtol * lo``.
    """
    n_solves = 0
    n_inc = 0
    best: LmiResult | None = None

    def run(tau: float) -> LmiResult:
        nonlocal n_solves, n_inc
        n_solves += 1
        r = test(tau)
        if r.status == "inconclusive":
            n_inc += 1
        return r

    lo, hi = 0.0, math.inf
    tau = float(tau_start)
    r = run(tau)
    if r.feasible:
        lo, best = tau, r
        while hi == math.inf:
            tau *= 4.0
            if tau > tau_max:
                return MaxDelayResult(lo, criterion, h, "unbounded", n_solves, best, solver, order,
                                      math.inf, n_inc, f"feasible up to {lo:g} s")
            r = run(tau)
            if r.feasible:
                lo, best = tau, r
            else:
                hi = tau
    else:
        hi = tau
        while lo == 0.0:
            tau /= 4.0
            if tau < tau_min:
                status = "inconclusive" if n_inc else "infeasible"
                return MaxDelayResult(0.0, criterion, h, status, n_solves, None, solver, order,
                                      hi, n_inc, f"no feasible delay >= {tau_min:g} s")
            r = run(tau)
            if r.feasible:
                lo, best = tau, r
            else:
                hi = tau
    upper = r
    while hi - lo > rtol * lo:
        mid = math.sqrt(lo * hi) if hi > 2 * lo else 0.5 * (lo + hi)
        r = run(mid)
        if r.feasible:
            lo, best = mid, r
        else:
            hi, upper = mid, r
    note = ""
    if upper.status == "inconclusive":
        note = (f"inconclusive at {hi:.6g} s ({upper.message}): the bound is the largest "
                "verified-feasible delay, the boundary lies within the solver's accuracy")
    return MaxDelayResult(lo, criterion, h, "ok", n_solves, best, solver, order, hi, n_inc,
                          note)
