"""An :class:`~platoonlab.stability._lmi.LmiProgram` as Clarabel's conic data, without cvxpy.

A program's LMIs are written once, by its ``builder``; cvxpy turns them into a conic problem
(the readable reference, and the way to SCS and MOSEK). For Clarabel, a program of at most
:data:`MAX_VARIABLES` scalar variables (the 3-state programs of a modal decomposition) is
assembled here from numbers:

- The program's matrices are affine in its variables, and (the programs being DPP, which
  cvxpy checks when it canonicalises them) affine in its parameters for fixed variables. So
  the builder, evaluated in NumPy with every variable and parameter at 0 or 1 (a unit
  vector), gives every coefficient: :meth:`ConicLmi.of` does this once per program, in
  ``(1 + parameters) × (1 + scalar variables)`` evaluations, and checks the affine map it
  found at one random point against the builder (otherwise there is no conic twin and cvxpy
  solves the program).
- Each solve forms ``A`` and ``b`` for the given parameters (sums of small dense arrays) and
  calls Clarabel, instead of cvxpy's parameter application, Clarabel's interface and the
  unpacking of the solution (about 3 ms per solve on the project's machine) plus the
  canonicalisation of every new program (40–75 ms).

The problem is cvxpy's: maximise ``t`` subject to ``-(M + Mᵀ)/2 - tI ⪰ 0`` for each matrix the
builder wants negative definite, ``(M + Mᵀ)/2 - tI ⪰ 0`` for each positive one, and the
normalisation ``Σ trace(X)/dim X = number of symmetric variables``; a symmetric variable is its
upper triangle, each PSD block its upper triangle by columns with the off-diagonal entries
scaled by √2 (Clarabel's ``PSDTriangleConeT``), Clarabel's default settings, and its statuses
named as cvxpy names them. The verdict on the solution (``LmiProgram.solve``: the NumPy
eigenvalue check) is the same for both ways. ``tests/stability/test_conic.py`` compares
the two.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
Builder = Callable[[dict[str, Any], Callable[..., Any]], tuple[list[Any], list[Any]]]

STATUS = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate",
          "PrimalInfeasible": "infeasible", "AlmostPrimalInfeasible": "infeasible_inaccurate",
          "DualInfeasible": "unbounded", "AlmostDualInfeasible": "unbounded_inaccurate",
          "MaxIterations": "user_limit", "MaxTime": "user_limit"}
"""Clarabel's statuses as cvxpy names them (any other: ``"solver_error"``)."""

MAX_VARIABLES = 100
"""Largest number of scalar variables of a program given conic data here. Finding them costs
one NumPy evaluation of the builder per variable (and parameter): for the 3-state programs of
a modal decomposition (18–60 variables) a few milliseconds, against 40–75 ms for cvxpy's
canonicalisation; a program of a whole platoon (hundreds of variables) is left to cvxpy,
whose sparse canonicalisation is then the cheaper."""

AFFINE_RTOL = 1e-9
"""How closely the affine map must reproduce the builder at a random point (relative to the
largest entry), for the program to be solved this way."""


@dataclass(frozen=True)
class _Layout:
    """Where each matrix variable lies in the vector of scalar variables (``t`` last)."""

    names: tuple[str, ...]
    shapes: tuple[tuple[int, int], ...]
    symmetric: tuple[bool, ...]
    starts: tuple[int, ...]
    size: int

    @classmethod
    def of(cls, shapes: dict[str, tuple[tuple[int, int], bool]]) -> _Layout:
        starts, at = [], 0
        for (rows, cols), sym in shapes.values():
            starts.append(at)
            at += rows * (rows + 1) // 2 if sym else rows * cols
        return cls(tuple(shapes), tuple(s for s, _ in shapes.values()),
                   tuple(sym for _, sym in shapes.values()), tuple(starts), at)

    def matrices(self, x: FloatArray) -> dict[str, FloatArray]:
        """The variables' matrices from their scalars ``x`` (``t`` not included)."""
        out = {}
        for name, (rows, cols), sym, start in zip(self.names, self.shapes, self.symmetric,
                                                  self.starts, strict=True):
            if sym:
                upper, lower = _triangle(rows)
                M = np.zeros((rows, rows))
                M[upper] = x[start:start + upper[0].size]
                M[lower] = M[upper]
            else:
                M = np.array(x[start:start + rows * cols], dtype=float).reshape(rows, cols)
            out[name] = M
        return out

    def trace_row(self) -> FloatArray:
        """Coefficients of ``Σ trace(X)/dim X`` over the symmetric variables."""
        row = np.zeros(self.size + 1)
        for (rows, _cols), sym, start in zip(self.shapes, self.symmetric, self.starts,
                                             strict=True):
            if sym:
                upper, _ = _triangle(rows)
                row[start:start + upper[0].size] = (upper[0] == upper[1]) / rows
        return row


@functools.cache
def _triangle(k: int) -> tuple[tuple[Any, Any], tuple[Any, Any]]:
    """The upper triangle of a k × k matrix by columns (row, column indices) and its mirror."""
    cols, rows = np.tril_indices(k)  # (j, i) with i <= j, ordered by j: the upper by columns
    for index in (rows, cols):
        index.flags.writeable = False
    return (rows, cols), (cols, rows)


@functools.cache
def _svec_scale(k: int) -> FloatArray:
    """1 on the diagonal, √2 off it, along :func:`_triangle`'s entries."""
    upper, _ = _triangle(k)
    scale = np.where(upper[0] == upper[1], 1.0, math.sqrt(2.0))
    scale.flags.writeable = False
    return scale


def svec(Z: FloatArray) -> FloatArray:
    """Clarabel's vector of a symmetric matrix: its upper triangle by columns, the entries off
    the diagonal times √2."""
    upper, _ = _triangle(Z.shape[0])
    return _svec_scale(Z.shape[0]) * Z[upper]


def _blocks(builder: Builder, values: dict[str, Any]) -> list[FloatArray]:
    """The PSD blocks of the builder's matrices at ``values``, without ``t``: ``-(M + Mᵀ)/2``
    of the negatives, ``(M + Mᵀ)/2`` of the positives, as :func:`svec` vectors."""
    negs, poss = builder(values, np.block)
    return [svec(sign * (np.asarray(M, float) + np.asarray(M, float).T) / 2)
            for sign, group in ((-1.0, negs), (1.0, poss)) for M in group]


@dataclass(frozen=True)
class ConicLmi:
    """A program's conic data as an affine function of its parameters.

    ``constant[j]`` and ``linear[j]`` are the PSD rows' constant term and their coefficients
    of the scalar variables with the parameters at 0 (``j = 0``) or at the ``j``-th unit
    vector.
    """

    layout: _Layout
    params: tuple[str, ...]
    constant: FloatArray
    linear: FloatArray
    blocks: tuple[int, ...]
    t_column: FloatArray
    trace_row: FloatArray
    n_sym: int

    @classmethod
    def of(cls, builder: Builder, shapes: dict[str, tuple[tuple[int, int], bool]],
           params: Sequence[str]) -> ConicLmi | None:
        """The conic data of the program (``builder``, ``shapes``, parameter names), or None
        if it has more than :data:`MAX_VARIABLES` scalar variables or its matrices are not
        affine in its parameters (then cvxpy solves it)."""
        layout = _Layout.of(shapes)
        if layout.size > MAX_VARIABLES:
            return None
        names = tuple(params)
        zero_x = layout.matrices(np.zeros(layout.size))
        constant, linear = [], []
        for j in range(len(names) + 1):
            p = {name: float(k + 1 == j) for k, name in enumerate(names)}
            base = np.concatenate(_blocks(builder, {**zero_x, **p}))
            cols = np.empty((base.size, layout.size))
            for k in range(layout.size):
                x = np.zeros(layout.size)
                x[k] = 1.0
                cols[:, k] = np.concatenate(_blocks(builder, {**layout.matrices(x), **p})) - base
            constant.append(base)
            linear.append(cols)
        negs, poss = builder({**zero_x, **{n: 0.0 for n in names}}, np.block)
        blocks = tuple(int(np.asarray(M).shape[0]) for M in (*negs, *poss))
        t_column = -np.concatenate([svec(np.eye(k)) for k in blocks])
        conic = cls(layout, names, np.array(constant), np.array(linear), blocks, t_column,
                    layout.trace_row(), sum(layout.symmetric))
        return conic if conic._reproduces(builder) else None

    def rows(self, values: dict[str, float]) -> tuple[FloatArray, FloatArray]:
        """The PSD rows' constant term and coefficients at the parameters ``values``."""
        p = np.array([float(values[name]) for name in self.params])
        constant = self.constant[0] + p @ (self.constant[1:] - self.constant[0])
        linear = self.linear[0] + np.tensordot(p, self.linear[1:] - self.linear[0], axes=1)
        return constant, linear

    def _reproduces(self, builder: Builder) -> bool:
        """Whether the affine map equals the builder at a random point."""
        rng = np.random.default_rng(20261221)
        x = rng.standard_normal(self.layout.size)
        p = {name: float(v) for name, v in zip(self.params, rng.uniform(0.5, 2.0,
                                                                       len(self.params)),
                                               strict=True)}
        want = np.concatenate(_blocks(builder, {**self.layout.matrices(x), **p}))
        constant, linear = self.rows(p)
        got = constant + linear @ x
        scale = max(float(np.max(np.abs(want), initial=0.0)), 1.0)
        return bool(np.max(np.abs(got - want), initial=0.0) <= AFFINE_RTOL * scale)

    def solve(self, values: dict[str, float]) -> tuple[str, float | None, dict[str, FloatArray]]:
        """Clarabel on the problem at the parameters ``values``: (status as cvxpy names it,
        ``t`` or None, the variables' matrices)."""
        import clarabel
        from scipy import sparse

        constant, linear = self.rows(values)
        size = self.layout.size + 1
        # Ax + s = b: the normalisation (zero cone), then the PSD rows s = constant + linear x
        A = np.vstack([self.trace_row, -np.column_stack([linear, self.t_column])])
        b = np.concatenate([[float(self.n_sym)], constant])
        q = np.zeros(size)
        q[-1] = -1.0
        cones = [clarabel.ZeroConeT(1), *(clarabel.PSDTriangleConeT(k) for k in self.blocks)]
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        solution = clarabel.DefaultSolver(sparse.csc_matrix((size, size)), q,
                                          sparse.csc_matrix(A), b, cones, settings).solve()
        status = STATUS.get(str(solution.status), "solver_error")
        if status not in ("optimal", "optimal_inaccurate"):
            return status, None, {}
        x = np.asarray(solution.x, dtype=float)
        return status, float(x[-1]), self.layout.matrices(x[:-1])
