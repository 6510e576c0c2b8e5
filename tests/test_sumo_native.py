"""``sumo --native``: SUMO's own CC controller (Plexe's) against platoonlab's law.

The truth from outside the project is SUMO's ``MSCFModel_CC`` (compiled C++, written by
Plexe's authors): the same scenario run by ``platoonlab.simulate`` (continuous time, Dormand–
Prince) and by SUMO's controller (discrete time Δt: forward-Euler controller state, the
engine lag a_{k+1} = α u + (1 − α) a_k, ballistic positions) must agree to O(Δt): the
difference of the gaps roughly halves when Δt halves. Numbers in docs/sumo.md.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("libsumo")

import platoonlab
from platoonlab.simulation import compile_problem
from platoonlab.sumo import (
    PLEXE_CONTROLLERS,
    SumoError,
    cc_available,
    plexe_check_scenario,
    plexe_setup,
    run_sumo,
)
from platoonlab.sumo._network import leader_profile

pytestmark = pytest.mark.xdist_group("sumo")

KINDS = tuple(PLEXE_CONTROLLERS)


@pytest.fixture(scope="module")
def cc_runs() -> None:
    if not cc_available():
        pytest.skip("SUMO's CC car-following model does not run in this SUMO")


def _gaps(result: platoonlab.SimulationResult, lengths: np.ndarray) -> np.ndarray:
    x = result.position
    return x[:, :-1] - x[:, 1:] - lengths[:-1]  # type: ignore[no-any-return]


def _gap_difference(sc: platoonlab.Scenario, step: float) -> float:
    ref = platoonlab.simulate(sc)
    run = run_sumo(sc, step=step, native=True)
    assert run.result.status == "ok"
    lengths = np.array([p.length for p in compile_problem(sc).vehicles])
    np.testing.assert_allclose(run.result.time, ref.time, atol=1e-9)
    return float(np.abs(_gaps(run.result, lengths) - _gaps(ref, lengths)).max())


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_native_agrees_with_simulate_to_first_order(cc_runs: None, kind: str) -> None:
    """Gaps of SUMO's controller and of platoonlab's law differ by O(Δt): under 5 cm at
    Δt = 0.01 s (the manoeuvre moves the gaps by 0.1–4 m), and about half that at 0.005 s."""
    sc = plexe_check_scenario(kind, duration=16.0)
    coarse = _gap_difference(sc, 0.01)
    fine = _gap_difference(sc, 0.005)
    assert coarse < 0.05
    assert 0.3 < fine / coarse < 0.7


def test_native_run_writes_the_same_files(cc_runs: None, tmp_path) -> None:  # type: ignore[no-untyped-def]
    sc = plexe_check_scenario("ploeg", duration=2.0)
    run = run_sumo(sc, step=0.01, native=True)
    _summary, csv = run.write(tmp_path)
    plain = run_sumo(sc, step=0.01)
    assert csv.read_text().splitlines()[0] == plain.result.to_csv(tmp_path / "p.csv").read_text() \
        .splitlines()[0]
    assert run.info["native"]["controller"] == "PLOEG"
    assert run.info["native"]["standstill_offset_m"] == 0.0
    assert set(plain.summary()) == set(run.summary())


def test_consensus_has_no_sumo_counterpart() -> None:
    sc = platoonlab.load_scenario("paper-constant")
    with pytest.raises(SumoError, match="no counterpart"):
        plexe_setup(compile_problem(sc), 3)


def test_plexe_consensus_fixed_gains_and_graph_are_enforced() -> None:
    sc = plexe_check_scenario("plexe-consensus")
    plexe_setup(compile_problem(sc), 3)  # Plexe's own gains and graph: accepted
    with pytest.raises(SumoError, match="controller.b"):
        plexe_setup(compile_problem(sc.replace(**{"controller.b": 900.0})), 3)
    with pytest.raises(SumoError, match="predecessor-leader"):
        plexe_setup(compile_problem(sc.replace(**{"topology.kind": "complete"})), 3)


def test_setup_sets_the_scenario_parameters() -> None:
    sc = plexe_check_scenario("ploeg").replace(**{"controller.kp": 0.3,
                                                   "controller.standstill": 7.0})
    s = plexe_setup(compile_problem(sc), 3)
    par = dict(s.parameters)
    assert (par["ccpkp"], par["ccph"], par["ccca"], par["ccac"]) == ("0.29999999999999999",
                                                                     "0.5", "1", "4")
    assert s.min_gap == 5.0 and s.standstill_offset == 0.0  # 7 m = Plexe's 2 m + minGap 5 m
    assert s.lags == (0.5,) * 4
    low = plexe_setup(compile_problem(sc.replace(**{"controller.standstill": 1.0})), 3)
    assert low.min_gap == 0.0 and low.standstill_offset == 1.0
    path = dict(plexe_setup(compile_problem(plexe_check_scenario("path-cacc")), 3).parameters)
    assert (path["ccca"], path["ccsp"]) == ("0", "5")  # actual accelerations (Rajamani 7.39)


@pytest.mark.parametrize("kind", ["ploeg", "path-cacc"])
def test_cosim_runs_classic_kinds(kind: str) -> None:
    """Without --native platoonlab's law drives SUMO; Ploeg's controller states live in the
    co-simulation's buffer after the vehicle block."""
    sc = plexe_check_scenario(kind, duration=6.0)
    ref = platoonlab.simulate(sc)
    run = run_sumo(sc, step=0.01)
    assert run.result.status == "ok"
    assert np.abs(run.result.position - ref.position).max() < 0.02


def test_leader_profile_is_exact_off_the_grid() -> None:
    """Piecewise-constant jerk with breakpoints off the grid: speed and position equal the
    closed-form integrals (a ramp of jerk j from t1: v = v0 + j (t − t1)²/2, x with /6)."""
    sc = platoonlab.load_scenario("paper-constant").replace(
        **{"leader.jerk_times": [1.003, 2.5071], "leader.jerk_values": [0.8, 0.0],
           "duration": 4.0})
    v, x = leader_profile(compile_problem(sc), 0.01)
    t = np.arange(v.size) * 0.01
    r1 = np.clip(t - 1.003, 0, None)
    r2 = np.clip(t - 2.5071, 0, None)
    v_true = 20.0 + 0.8 * (r1 ** 2 - r2 ** 2) / 2
    x_true = 70.0 + 20.0 * t + 0.8 * (r1 ** 3 - r2 ** 3) / 6
    np.testing.assert_allclose(v, v_true, rtol=0, atol=1e-12)
    np.testing.assert_allclose(x, x_true, rtol=0, atol=1e-9)
