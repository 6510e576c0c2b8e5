"""The simulator: accuracy against finer solves, convergence order, fast vs reference,
statuses, results and export."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import platoonlab
from platoonlab.simulation import CSV_COLUMNS, compile_problem

FINE = {"solver.rtol": 1e-13, "solver.atol": 1e-13}
KERNELS = ["dopri5", "dopri5-nonlinear"]
"""``dopri5`` runs the linear closed loop's kernel on these exactly linearised scenarios;
``dopri5-nonlinear`` the nonlinear model's. Both are held to the same standards."""


def _fixed_step(h: float) -> dict[str, float]:
    """Settings that make the adaptive integrator take fixed steps of h (every step accepted)."""
    return {"solver.rtol": 0.5, "solver.atol": 1e6, "solver.max_step": h,
            "solver.initial_step": h}


@pytest.mark.parametrize("method", KERNELS)
@pytest.mark.parametrize("name", ["paper-varying", "paper-constant"])
def test_builtin_agrees_with_much_finer_solve(name: str, method: str) -> None:
    sc = platoonlab.load_scenario(name)
    default = platoonlab.simulate(sc, method=method)
    fine = platoonlab.simulate(sc.replace(**FINE), method=method)
    assert default.status == fine.status == "ok"
    assert fine.stats.n_steps > 3 * default.stats.n_steps
    err = np.abs(default.position - fine.position).max()
    assert err < 1e-6, f"max position error {err:.3g} m"


def test_result_contract(paper_varying: platoonlab.Scenario) -> None:
    r = platoonlab.simulate(paper_varying)
    nt = r.time.size
    assert r.time[0] == 0.0 and r.time[-1] == pytest.approx(60.0)
    for arr in (r.position, r.speed, r.acceleration, r.command, r.throttle, r.engine_force):
        assert arr.shape == (nt, 5)
    assert r.gap.shape == r.spacing_error.shape == (nt, 4)
    assert r.position[0].tolist() == [70.0, 50.0, 30.0, 10.0, 0.0]
    # the seed's claims: v -> 20 m/s, a -> 0, no collision. The slowest mode (eigenvalue 1 of
    # H: s³ + 1.5 s² + s + 1, roots −0.091 ± 0.867j) decays like exp(−0.091 t): ×15 in 30 s.
    k30 = int(np.searchsorted(r.time, 30.0))
    pairs = ((r.speed - 20.0, r.speed[k30] - 20.0), (r.acceleration, r.acceleration[k30]))
    for signal, ref in pairs:
        assert np.abs(signal[-1]).max() < 0.1
        assert np.abs(signal[-1]).max() < np.abs(ref).max() / 10
    assert r.status == "ok" and not r.collisions
    # the leader cruises at 20 m/s
    np.testing.assert_allclose(r.position[:, 0], 70.0 + 20.0 * r.time, atol=1e-8)


def _smooth_case(tau: float = 0.2) -> platoonlab.Scenario:
    """Speeds stay positive (the sgn term of eq. 8 is smooth away from v = −w)."""
    return platoonlab.load_scenario("paper-varying").replace(
        **{"delay.kind": "constant", "delay.value": tau,
           "followers.speeds": [20.0, 21.0, 19.0, 20.5],
           "followers.positions": [44.0, 22.0, -2.0, -30.0]}, duration=10.0)


@pytest.mark.parametrize("method", KERNELS)
def test_convergence_order_dopri5_is_5(method: str) -> None:
    sc = _smooth_case()
    fine = platoonlab.simulate(sc.replace(**FINE), method=method)
    errors = []
    for h in (0.1, 0.05, 0.025):
        r = platoonlab.simulate(sc.replace(**_fixed_step(h)), method=method)
        assert r.stats.n_rejected == 0
        errors.append(np.abs(r.position - fine.position).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 4.5), f"observed orders {orders}"


def test_convergence_order_reference_is_4() -> None:
    sc = _smooth_case().replace(duration=4.0)
    fine = platoonlab.simulate(sc.replace(**FINE))
    errors = []
    for h in (0.1, 0.05, 0.025):
        r = platoonlab.simulate(sc.replace(**{"solver.reference_step": h}), method="reference")
        errors.append(np.abs(r.position - fine.position).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.7) & (orders < 4.5)), f"observed orders {orders}"


DELAYS = {
    "constant": {"delay.kind": "constant", "delay.value": 0.05},
    "tiny-constant": {"delay.kind": "constant", "delay.value": 3e-7},
    "sine": {"delay.kind": "sine", "delay.amplitude": 0.085},
    "sawtooth": {"delay.kind": "sawtooth", "delay.amplitude": 0.06, "delay.period": 0.7},
    "random": {"delay.kind": "random", "delay.low": 0.01, "delay.high": 0.08,
               "delay.interval": 0.4, "delay.seed": 7},
    "table": {"delay.kind": "table", "delay.times": [0.0, 1.0, 2.5, 4.0],
              "delay.values": [0.02, 0.09, 0.04, 0.07]},
}


@pytest.mark.parametrize("states", ["all", "received"])
@pytest.mark.parametrize("delay", sorted(DELAYS))
def test_fast_matches_reference(delay: str, states: str) -> None:
    """Both compiled DP5 kernels and the readable RK4 (independent code paths, eq. 13 as
    printed); the reference run, the same for both kernels, is integrated once."""
    sc = platoonlab.load_scenario("paper-varying").replace(
        **DELAYS[delay], **{"delay.states": states}, duration=4.0)
    ref = platoonlab.simulate(sc.replace(**{"solver.reference_step": 2e-3}), method="reference")
    for method in KERNELS:
        fast = platoonlab.simulate(sc.replace(**{"solver.rtol": 1e-11, "solver.atol": 1e-11}),
                                   method=method)
        assert np.abs(ref.position - fast.position).max() < 2e-7, method
        assert np.abs(ref.speed - fast.speed).max() < 2e-6, method
        assert (np.abs(ref.command - fast.command).max()
                < 1e-3 * max(1, np.abs(ref.command).max())), method


def test_model_mismatch_and_grade_fast_vs_reference() -> None:
    sc = platoonlab.load_scenario("paper-varying").replace(
        **{"vehicle.grade": 0.02, "vehicle.wind_speed": 3.0, "nominal.mass": 1600.0,
           "nominal.drag_coefficient": 0.3}, duration=3.0)
    ref = platoonlab.simulate(sc.replace(**{"solver.reference_step": 2e-3}), method="reference")
    fast = platoonlab.simulate(sc.replace(**{"solver.rtol": 1e-11, "solver.atol": 1e-11}))
    assert np.abs(ref.position - fast.position).max() < 2e-7
    exact = platoonlab.simulate(sc.replace(nominal=None))
    # a mismatch changes the trajectory (ȧ ≠ u)
    assert np.abs(exact.position - fast.position).max() > 1e-3


def test_linearisation_makes_adot_equal_u(paper_varying: platoonlab.Scenario) -> None:
    """In the nonlinear model's kernel, where a = ξ − r(v) is not a state."""
    r = platoonlab.simulate(paper_varying.replace(duration=10.0), output_step=1e-3,
                            method="dopri5-nonlinear")
    adot = np.gradient(r.acceleration, r.time, axis=0)
    inner = slice(50, -50)
    np.testing.assert_allclose(adot[inner], r.command[inner], atol=2e-3)


def test_leader_history_choice_matters_for_long_delay() -> None:
    sc = platoonlab.load_scenario("paper-varying").replace(
        **{"delay.kind": "constant", "delay.value": 0.3}, duration=2.0)
    held = platoonlab.simulate(sc)
    moving = platoonlab.simulate(sc.replace(leader_history="extrapolate"))
    # before t = τ the followers see the leader 20 m/s · 0.3 s = 6 m apart
    # at t = 0.05 s the delayed leader is at θ = −0.25 s: 20 m/s · 0.25 s = 5 m apart
    assert abs(held.command[5, 1] - moving.command[5, 1]) == pytest.approx(5.0, rel=1e-6)


def test_given_history_function() -> None:
    sc = platoonlab.load_scenario("paper-varying").replace(
        **{"delay.kind": "constant", "delay.value": 0.2}, duration=2.0)
    p = compile_problem(sc)
    n = p.n_vehicles
    y0 = p.y0

    def history(theta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = y0[:n].copy()
        x[0] += 20.0 * theta
        return x, y0[n:2 * n], y0[2 * n:]

    given = platoonlab.simulate(sc, history=history)  # a user history: the nonlinear kernel
    assert given.stats.method == "dopri5-nonlinear"
    extrap = platoonlab.simulate(sc.replace(leader_history="extrapolate"),
                                 method="dopri5-nonlinear")
    assert np.abs(given.position - extrap.position).max() < 1e-8


def test_collision_recorded_and_run_continues() -> None:
    sc = platoonlab.load_scenario("paper-varying").replace(
        **{"followers.positions": [50.0, 48.0, 10.0, 0.0]}, duration=20.0)
    r = platoonlab.simulate(sc)
    assert r.status == "collision"
    first = r.collisions[0]
    assert (first.front, first.rear) == (1, 2) and first.time == 0.0
    assert r.time[-1] == pytest.approx(20.0)
    stopped = platoonlab.simulate(sc.replace(stop_on_collision=True))
    assert stopped.time[-1] <= 0.02 and stopped.status == "collision"


def test_unstable_delay_diverges() -> None:
    """τ = 0.5 s is far above the seed platoon's exact margin (β = 1.5)."""
    sc = platoonlab.load_scenario("paper-varying").replace(
        **{"delay.kind": "constant", "delay.value": 0.5})
    r = platoonlab.simulate(sc)
    assert r.status == "diverged" and r.diverged_time is not None
    assert np.all(np.isfinite(r.position))


def test_csv_and_netcdf(tmp_path, paper_varying: platoonlab.Scenario) -> None:  # type: ignore[no-untyped-def]
    import pandas as pd

    r = platoonlab.simulate(paper_varying.replace(duration=2.0))
    csv = r.to_csv(tmp_path / "t.csv")
    df = pd.read_csv(csv)
    assert tuple(df.columns) == CSV_COLUMNS
    assert len(df) == r.time.size * 5
    assert df[df.vehicle == 0].gap.isna().all()
    row = df[(df.vehicle == 2)].iloc[-1]
    assert row.position == pytest.approx(r.position[-1, 2], rel=1e-9)
    nc = r.to_netcdf(tmp_path / "t.nc")
    ds = xr.open_dataset(nc, engine="h5netcdf")
    np.testing.assert_allclose(ds.position.values, r.position)
    assert ds.speed.attrs["units"] == "m s-1"
    ds.close()
    assert not list(tmp_path.glob("*.part"))
