"""The conic twin of an LMI program (Clarabel on numbers, ``stability/_conic.py``) against
cvxpy's canonicalisation of the same program (the reference), solve by solve."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platoonlab.stability import DelaySystem
from platoonlab.stability._conic import MAX_VARIABLES, ConicLmi, _Layout, svec
from platoonlab.stability._lmi import LmiProgram, criterion_test, make_program
from platoonlab.stability._matrices import mode_matrices
from platoonlab.stability._sampled import small_gain_program
from platoonlab.stability._switching import common_program
from platoonlab.stability._theorem2 import theorem2_mode_program

MODE = mode_matrices(1.0, 1.0, 1.0, 3.3)
"""A mode of the seed's platoon (λ = 1 of its pinned Laplacian, k = (1, 1, 3.3))."""


def _programs():
    """(name, program, parameter values at τ) of every kind of LMI program."""
    A0, A1 = MODE
    for criterion, h, order in [("theorem2", 0.0, None), ("theorem2", 0.3, None),
                                ("jensen", 0.0, None), ("wirtinger", 0.0, None),
                                ("bessel-legendre", 0.0, 2), ("jensen", 0.2, None),
                                ("wirtinger", 0.2, None)]:
        prog, values = make_program(A0, A1, criterion, h, order)
        yield f"{criterion}-h{h}", prog, values
    mode = theorem2_mode_program(1.0, 1.0, 3.3)
    yield ("theorem2-mode", mode,
           lambda tau: {"lam": 5.0, "tau": tau, "tl": 5.0 * tau, "tl2": 25.0 * tau, "omh": 1.0})
    prog, values = common_program([MODE, mode_matrices(5.0, 1.0, 1.0, 3.3)], "jensen", 0.0)
    yield "common-jensen", prog, values
    A0s = np.array([[0.0, 1.0], [-1.0, -1.0]])
    A1s = np.array([[0.0, 0.0], [-0.5, -0.2]])
    yield ("small-gain", small_gain_program(A0s, A1s, 1), lambda tau: {"tau2": tau * tau})


PROGRAMS = list(_programs())


def _reference(prog: LmiProgram, values: dict[str, float]):
    """cvxpy's solve of ``prog`` with Clarabel at ``values``."""
    return prog._solve_cvxpy("CLARABEL", values)


@pytest.mark.parametrize(("name", "prog", "values"), PROGRAMS, ids=[p[0] for p in PROGRAMS])
def test_twin_solves_as_cvxpy(name, prog, values):
    """The optimal margin t and the verdict of every test agree with cvxpy's, at delays on
    both sides of the program's bound."""
    conic = ConicLmi.of(prog.builder, prog.shapes, tuple(prog.params))
    assert conic is not None, name
    for tau in (1e-3, 0.02, 0.1, 0.5):
        status, t, solution = conic.solve(values(tau))
        ref_status, ref_t, ref_solution = _reference(prog, values(tau))
        assert status == "optimal", (name, tau)
        # cvxpy's canonical form of a program can stall a hair short of Clarabel's full
        # accuracy where the twin's does not (the switching program at τ = 0.5 s on an AMD
        # EPYC host: "optimal_inaccurate", its t within 2e-8 of the twin's): its t is still
        # the reference, held to the same 1e-7
        assert ref_status in ("optimal", "optimal_inaccurate"), (name, tau)
        assert t == pytest.approx(ref_t, abs=1e-7), (name, tau)
        assert solution.keys() == ref_solution.keys()
        assert all(solution[k].shape == ref_solution[k].shape for k in solution)


@pytest.mark.parametrize(("name", "prog", "values"), PROGRAMS, ids=[p[0] for p in PROGRAMS])
def test_twin_data_rebuild_the_builders_matrices(name, prog, values):
    """At a cvxpy solution, the twin's PSD rows are the builder's matrices in NumPy (the
    negatives negated, minus tI), block by block."""
    conic = ConicLmi.of(prog.builder, prog.shapes, tuple(prog.params))
    _status, t, solution = _reference(prog, values(0.02))
    layout = conic.layout
    x = np.concatenate([_scalars(solution[n], sym) for n, sym in
                        zip(layout.names, layout.symmetric, strict=True)])
    constant, linear = conic.rows(values(0.02))
    rows = constant + linear @ x + conic.t_column * t
    negs, poss = prog.builder({**solution, **values(0.02)}, np.block)
    want = np.concatenate([svec(sign * (M + M.T) / 2 - t * np.eye(M.shape[0]))
                           for sign, group in ((-1.0, negs), (1.0, poss)) for M in group])
    np.testing.assert_allclose(rows, want, atol=1e-9 * max(1.0, np.abs(want).max()))
    assert conic.trace_row @ np.append(x, t) == pytest.approx(conic.n_sym)


def _scalars(M: np.ndarray, symmetric: bool) -> np.ndarray:
    """A variable's scalars as the twin lays them out (the upper triangle by columns)."""
    if not symmetric:
        return M.reshape(-1)
    return np.concatenate([M[:j + 1, j] for j in range(M.shape[0])])


def test_layout_round_trip_and_svec():
    """Scalars → matrices → scalars; svec keeps the Frobenius inner product."""
    layout = _Layout.of({"P": ((3, 3), True), "X": ((2, 2), False)})
    x = np.arange(1.0, layout.size + 1)
    mats = layout.matrices(x)
    assert layout.size == 6 + 4
    np.testing.assert_array_equal(mats["P"], mats["P"].T)
    np.testing.assert_array_equal(np.concatenate([_scalars(mats["P"], True),
                                                  _scalars(mats["X"], False)]), x)
    rng = np.random.default_rng(5)
    A, B = (S + S.T for S in rng.standard_normal((2, 4, 4)))
    assert svec(A) @ svec(B) == pytest.approx(np.sum(A * B))


def test_program_not_affine_in_its_parameters_has_no_twin():
    """A builder with a product of parameters (not DPP) is left to cvxpy."""
    A0, A1 = MODE

    def builder(v, bmat):
        P, tau = v["P"], v["tau"]
        return [A0.T @ P + P @ A0 + (tau * tau) * (A1.T @ P @ A1)], [P]

    assert ConicLmi.of(builder, {"P": ((3, 3), True)}, ("tau",)) is None


def test_large_program_is_left_to_cvxpy():
    """A whole platoon's program (more than MAX_VARIABLES scalars) has no twin; its bound is
    cvxpy's and below the exact margin."""
    from platoonlab.stability import platoon_matrices
    from platoonlab.topology import predecessor

    H = predecessor(3).H
    A0, A1 = platoon_matrices(H, 1.0, 1.0, 3.3)
    prog, _values = make_program(A0, A1, "theorem2", 0.0, None)
    assert sum(s[0] * (s[0] + 1) // 2 for s, _ in prog.shapes.values()) > MAX_VARIABLES
    assert ConicLmi.of(prog.builder, prog.shapes, tuple(prog.params)) is None


@pytest.mark.parametrize("criterion", ["theorem2", "wirtinger"])
def test_bisection_gives_the_same_bound_as_through_cvxpy(criterion, monkeypatch):
    """The bound of a bisection on the twin is the one through cvxpy: the same verdicts at
    the same delays."""
    A0, A1 = MODE
    fast = DelaySystem(A0, A1).max_delay(criterion)
    monkeypatch.setattr(LmiProgram, "_conic_twin", lambda self: None)
    slow = DelaySystem(A0, A1).max_delay(criterion)
    assert fast.status == slow.status == "ok"
    assert fast.tau == slow.tau
    assert fast.n_bisection == slow.n_bisection
    assert math.isclose(fast.last_feasible.margin, slow.last_feasible.margin, abs_tol=1e-7)


def test_lifted_wirtinger_certificates_come_from_the_twin():
    """The time-varying Wirtinger test lifts Jensen solutions the twin found."""
    A0, A1 = MODE
    test = criterion_test(A0, A1, "wirtinger", 0.2, None, "CLARABEL")
    r = test.jensen(0.01)
    assert r.feasible and test.jprog._conic
    assert set(test.certificates[0.01]) == {"P", "Q", "S", "R", "X"}
    assert test.lifted(0.01).feasible


def test_delay_independent_system_is_certified_unbounded():
    """ẍ + ẋ + x + 0.5 x(t − τ) = 0 is stable for every delay: on s = iω,
    |1 − ω² + iω|² = ω⁴ − ω² + 1 ≥ 3/4 > 0.5², so no root crosses the axis. Through the twin
    the Jensen LMI is verified feasible up to the bracketing's end (1e4 s): "unbounded"."""
    system = DelaySystem(np.array([[0.0, 1.0], [-1.0, -1.0]]),
                         np.array([[0.0, 0.0], [-0.5, 0.0]]))
    r = system.max_delay("jensen")
    assert r.status == "unbounded"
    assert r.tau > 1e3 and r.last_feasible.feasible
