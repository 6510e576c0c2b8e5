"""Independent cross-check of platoonlab's simulator against jitcdde.

The jitcdde model (benchmarks/baselines/jitcdde_platoon.py) is written from the seed's
equations and the scenario's physical parameters, not from platoonlab's kernel arrays. It
integrates with a different method (Bogacki–Shampine 3(2), Hermite history) and a different
treatment of the initial discontinuity, so agreement to 1e-6 m over 60 s checks the equations,
the delay handling and the history convention of platoonlab.

Measured on the development machine (2026-12-13): max |Δx| ≈ 9e-10 m (constant delay) and
≈ 8e-9 m (vanishing delay) at rtol = atol = 1e-10..1e-11. The asserted tolerance (1e-6 m,
1e-6 m/s) leaves a wide margin for compiler/platform differences. Runtime ≈ 3 s (two jitcdde
compilations of ~0.6 s each, cached in a temporary directory).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("jitcdde")
pytest.importorskip("symengine")

import platoonlab

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from baselines import jitcdde_platoon as jp

POSITION_TOL = 1e-6  # m
SPEED_TOL = 1e-6  # m/s
TIGHT = {"solver.rtol": 1e-11, "solver.atol": 1e-11}


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> str:
    return str(tmp_path_factory.mktemp("jitcdde"))


def _constant() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-varying").replace(
        **{"delay.kind": "constant", "delay.value": 0.085})


def test_constant_delay_agrees(cache_dir: str) -> None:
    sc = _constant()
    ref = platoonlab.simulate(sc.replace(**TIGHT), output_step=0.1)
    assert ref.status == "ok"
    built = jp.build(sc, cache_dir=cache_dir)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the baseline must not trigger jitcdde's warnings
        jr = jp.integrate(built, ref.time, rtol=1e-11, atol=1e-11, shift_ratio=1e-6)
    assert jr.status == "ok", jr.message
    np.testing.assert_allclose(jr.time, ref.time)
    dx = np.abs(jr.position - ref.position).max()
    dv = np.abs(jr.speed - ref.speed).max()
    da = np.abs(jr.acceleration - ref.acceleration).max()
    assert dx < POSITION_TOL, dx
    assert dv < SPEED_TOL, dv
    assert da < 1e-5, da
    # a check that the comparison is not vacuous: the platoon actually moves and regroups
    assert np.abs(ref.position[-1] - ref.position[0]).min() > 1000.0


def test_constant_delay_converges(cache_dir: str) -> None:
    """jitcdde's error against platoonlab shrinks with its tolerance (order-3 method)."""
    sc = _constant()
    ref = platoonlab.simulate(sc.replace(**TIGHT), output_step=0.1)
    built = jp.build(sc, cache_dir=cache_dir)
    errs = [np.abs(jp.integrate(built, ref.time, rtol=tol, atol=tol,
                                shift_ratio=1e-6).position - ref.position).max()
            for tol in (1e-6, 1e-8, 1e-10)]
    assert errs[0] > errs[1] > errs[2], errs
    assert errs[0] < 1e-3


def test_vanishing_delay_jitcdde_behaviour(cache_dir: str) -> None:
    """τ(t) = 0.085|sin t| (seed §5.2) touches 0 at t = kπ.

    jitcdde 1.8.3 raises nothing and warns nothing (given ``max_delay`` and the delays
    explicitly): near t = kπ the delayed argument falls inside the step and jitcdde iterates
    the step ("past within step"), so the result is *correct*: it matches platoonlab to
    ~1e-8 m at rtol = atol = 1e-10. What jitcdde cannot do is find breakpoints or the
    maximum delay of a time-dependent delay itself: ``max_delay`` and ``delays`` must be
    given (otherwise it tries SymPy and fails), and ``step_on_discontinuities`` refuses such
    delays, so the initial discontinuity is handled with ``adjust_diff`` only.
    """
    sc = platoonlab.load_scenario("paper-varying")
    ref = platoonlab.simulate(sc.replace(**TIGHT), output_step=0.1)
    assert ref.status == "ok"
    built = jp.build(sc, cache_dir=cache_dir)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        jr = jp.integrate(built, ref.time, rtol=1e-10, atol=1e-10, shift_ratio=1e-6)
    assert jr.status == "ok", jr.message
    dx = np.abs(jr.position - ref.position).max()
    assert dx < POSITION_TOL, dx


def test_sparse_graph_agrees(cache_dir: str) -> None:
    """Edge-by-edge equations (bidirectional-leader, 6 followers) against platoonlab."""
    n = 6
    pattern = [4.5, 9.0, 13.5, 28.0]
    sc = _constant().replace(**{
        "followers.count": n,
        "followers.positions": [70.0 - 24.5 * i + pattern[(i - 1) % 4] for i in range(1, n + 1)],
        "followers.speeds": [0.0] * n,
        "followers.accelerations": [0.0] * n,
        "topology.kind": "bidirectional-leader",
    })
    ref = platoonlab.simulate(sc.replace(**TIGHT), output_step=0.1)
    assert ref.status == "ok"
    built = jp.build(sc, cache_dir=cache_dir, aggregate="edges")
    jr = jp.integrate(built, ref.time, rtol=1e-11, atol=1e-11, shift_ratio=1e-6)
    assert jr.status == "ok", jr.message
    assert np.abs(jr.position - ref.position).max() < POSITION_TOL
