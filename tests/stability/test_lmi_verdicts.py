"""Verified LMI verdicts (issue 15 §4): "infeasible" needs a margin well beyond the solver's
accuracy, "feasible" a NumPy definiteness check with a margin, "inconclusive" in between; the
time-varying Wirtinger bound is never below the Jensen bound."""

from __future__ import annotations

import numpy as np
import pytest

from platoonlab.stability import DelaySystem, platoon_matrices
from platoonlab.stability._lmi import (
    LmiProgram,
    infeasible_margin,
    lift_jensen_to_wirtinger,
    make_program,
)
from platoonlab.topology import build


def _scalar_program() -> LmiProgram:
    """t* = min(-c, 1) exactly: one variable X normalised to 1, LMIs c·X + t <= 0, X - t >= 0."""
    def builder(v: dict, bmat: object) -> tuple[list, list]:
        return [v["c"] * v["X"]], [v["X"]]

    return LmiProgram(builder, {"X": ((1, 1), True)}, {"c": False}, "scalar")


@pytest.mark.parametrize(("c", "status"), [
    (-1e-3, "feasible"),      # t* = 1e-3
    (1e-8, "inconclusive"),   # t* = -1e-8: within the solver's accuracy (was "infeasible")
    (1e-12, "inconclusive"),  # t* = -1e-12: on the boundary
    (1e-3, "infeasible"),     # t* = -1e-3 < -100 × 1e-8
])
@pytest.mark.parametrize("way", ["conic data", "cvxpy"])
def test_verdict_bands_on_an_lmi_with_known_optimum(c: float, status: str, way: str,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    if way == "cvxpy":
        monkeypatch.setattr(LmiProgram, "_conic_twin", lambda self: None)
    prog = _scalar_program()
    r = prog.solve("CLARABEL", 0.0, 0.0, {"c": c})
    assert r.margin == pytest.approx(min(-c, 1.0), abs=1e-7)  # the solver: ~1e-8 accurate
    assert r.status == status, r.message


def test_infeasible_margin_follows_the_solver() -> None:
    assert infeasible_margin("CLARABEL") == pytest.approx(1e-6)
    assert infeasible_margin("SCS") == pytest.approx(1e-2)


def _random_system(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A seeded non-symmetric platoon (2 followers, random weights, pinning, β)."""
    rng = np.random.default_rng(seed)
    n = 2
    K = np.tril(rng.uniform(0.5, 1.5, (n, n)), -1)
    H = np.diag(K.sum(1)) - K + np.diag(rng.uniform(0.5, 1.5, n))
    return platoon_matrices(H, 1.0, 1.0, float(rng.uniform(1.5, 4.0)))


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow),
                                  pytest.param(2, marks=pytest.mark.slow)])
def test_jensen_certificate_lifts_to_wirtinger(seed: int) -> None:
    # the mathematics: a Jensen solution, lifted, satisfies the Wirtinger LMI (checked in NumPy
    # with the Wirtinger program's own matrices, not by the solver)
    A0, A1 = _random_system(seed)
    h = 0.1
    jensen = DelaySystem(A0, A1).max_delay("jensen", h=h, rtol=1e-2)
    assert jensen.status == "ok" and jensen.tau > 0
    jprog, jvalues = make_program(A0, A1, "jensen", h, None)
    assert jprog.solve("CLARABEL", jensen.tau, h, jvalues(jensen.tau)).feasible
    wprog, wvalues = make_program(A0, A1, "wirtinger", h, None)
    negs, poss = wprog.builder({**lift_jensen_to_wirtinger(jprog.solution()),
                                **wvalues(jensen.tau)}, np.block)
    assert max(np.linalg.eigvalsh((M + M.T) / 2).max() for M in negs) < 0
    assert min(np.linalg.eigvalsh((M + M.T) / 2).min() for M in poss) > 0
    # and the Wirtinger test certifies the Jensen bound
    assert DelaySystem(A0, A1).lmi("wirtinger", jensen.tau, h=h).feasible


@pytest.mark.slow
@pytest.mark.parametrize("seed", [3, 4])
def test_wirtinger_bound_not_below_jensen(seed: int) -> None:
    A0, A1 = _random_system(seed)
    ds = DelaySystem(A0, A1)
    rtol = 1e-3
    j = ds.max_delay("jensen", h=0.1, rtol=rtol)
    w = ds.max_delay("wirtinger", h=0.1, rtol=rtol)
    assert w.last_feasible is not None and w.last_feasible.feasible
    # every delay Jensen certifies Wirtinger certifies (the lift); the Wirtinger bisection
    # starts from the Jensen bound, so W >= J exactly
    assert w.tau >= j.tau


@pytest.mark.slow
def test_issue_case_plf_wirtinger_not_below_jensen() -> None:
    # PLF, 4 followers, β = 2.97, h = 0.1: before, Wirtinger 0.2206 s < Jensen 0.2231 s. Both
    # bisections to rtol = 1e-3 resolve that 1.1 % gap ten times over (each Wirtinger solve
    # of this 12-state system takes Clarabel ~5-15 s; the default 1e-4 costs 4 more of them)
    A0, A1 = platoon_matrices(build("predecessor-leader", 4).H, 1.0, 1.0, 2.97)
    ds = DelaySystem(A0, A1)
    j = ds.max_delay("jensen", h=0.1, rtol=1e-3)
    w = ds.max_delay("wirtinger", h=0.1, rtol=1e-3)
    assert w.tau >= j.tau
    assert w.last_feasible is not None and w.last_feasible.feasible
