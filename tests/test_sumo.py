"""SUMO co-simulation: agreement with platoonlab.simulate, backends, errors, traffic, emissions.

Tolerance: the co-simulation integrates the model's own right-hand side (RK4 with Hermite
history, step Δt) and SUMO moves the cars with the trapezoidal rule on their speeds, so
trajectories agree to O(Δt²). Measured on paper-varying at Δt = 0.01 s: max |Δx| = 2.3e-4 m,
max |Δv| = 1.8e-4 m/s; the test allows 1e-3.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("libsumo")

import platoonlab
from platoonlab.errors import PlatoonlabInputError
from platoonlab.simulation import DDESolver, compile_problem
from platoonlab.sumo import PlatoonController, SumoError, run_sumo

STEP = 0.01

# libsumo is a process-wide singleton: keep every SUMO test in one xdist worker, in order
pytestmark = pytest.mark.xdist_group("sumo")


@pytest.fixture(scope="module")
def scenario() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-varying")


@pytest.fixture(scope="module")
def sumo_run(scenario: platoonlab.Scenario):  # type: ignore[no-untyped-def]
    return run_sumo(scenario, step=STEP)


@pytest.mark.slow
def test_agrees_with_builtin_simulator(scenario, sumo_run) -> None:  # type: ignore[no-untyped-def]
    ref = platoonlab.simulate(scenario)
    res = sumo_run.result
    assert res.status == "ok" and not res.collisions
    np.testing.assert_allclose(res.time, ref.time, atol=1e-9)
    assert np.abs(res.position - ref.position).max() < 1e-3
    assert np.abs(res.speed - ref.speed).max() < 1e-3
    assert sumo_run.info["max_speed_mismatch_m_s"] < 1e-9  # SUMO applied the speeds exactly


def test_controller_matches_reference_commands(scenario) -> None:  # type: ignore[no-untyped-def]
    """The co-simulation's commands (from its buffer of states) equal the reference
    integrator's (from its history) on the same constant history."""
    p = compile_problem(scenario)
    ctrl = PlatoonController(p, 0.01, 10)
    rng = np.random.default_rng(1)
    y = p.y0 + rng.normal(0, 1, p.y0.size)
    ctrl.buffer[:] = p.y0  # history = initial state, as DDESolver's before any step
    t = 0.0
    _a, u, alpha = ctrl.commands(0, y)
    _a2, u2, alpha2 = DDESolver(p).commands(t, y)
    np.testing.assert_allclose(u, u2, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(alpha, alpha2, rtol=1e-12, atol=1e-6)


def test_traci_backend(scenario) -> None:  # type: ignore[no-untyped-def]
    short = scenario.replace(duration=2.0)
    a = run_sumo(short, step=0.05, backend="traci")
    b = run_sumo(short, step=0.05)
    assert a.info["backend"] == "traci"
    np.testing.assert_allclose(a.result.position, b.result.position, atol=1e-9)


def test_unrepresentable_scenario(scenario) -> None:  # type: ignore[no-untyped-def]
    bad = scenario.replace(**{"leader.acceleration": -1.0})  # leader would reverse at 20 s
    with pytest.raises(PlatoonlabInputError, match="backwards"):
        run_sumo(bad)


def test_sumo_fails_to_start(scenario, tmp_path) -> None:  # type: ignore[no-untyped-def]
    short = scenario.replace(duration=0.5)
    with pytest.raises(SumoError, match="failed to start"):
        run_sumo(short, backend="traci", binary=tmp_path / "no-such-sumo")
    broken = tmp_path / "broken.net.xml"
    broken.write_text("<net><edge id=", encoding="utf-8")
    with pytest.raises(SumoError, match="failed to start"):
        run_sumo(short, net_file=broken)  # libsumo: refused before SUMO sees it
    with pytest.raises(SumoError, match="failed to start"):
        run_sumo(short, net_file=broken, backend="traci")  # the sumo process exits


LANE = '<lane id="A0B0_{i}" index="{i}" speed="30" length="{length}" shape="0,0 5000,0"/>'


@pytest.mark.parametrize("lanes, reason", [
    # no junctions: SUMO itself crashes (SIGSEGV) loading it; it is loaded in a process of its
    # own first, so the crash is one line and libsumo never sees the file
    ([(0, "5000")], "not a network SUMO can run: SUMO crashed loading it (signal 11)"),
    ([(1, "5000")], "its lanes have the indices [1], not 0, 1, …"),
    ([("x", "5000")], "lane index 'x' is not an integer"),
    ([(0, "abc")], "lane 0 has length 'abc', not a positive number of metres"),
    ([(0, "nan")], "lane 0 has length 'nan'"),
    ([(0, "-5")], "lane 0 has length '-5'")])
def test_a_network_sumo_cannot_run_is_refused_in_one_line(  # type: ignore[no-untyped-def]
        scenario, tmp_path, lanes, reason) -> None:
    net = tmp_path / "user.net.xml"
    body = "".join(LANE.format(i=i, length=length) for i, length in lanes)
    net.write_text(f'<net><edge id="A0B0">{body}</edge></net>', encoding="utf-8")
    with pytest.raises(SumoError) as err:
        run_sumo(scenario.replace(duration=5.0), net_file=net, route=("A0B0",))
    assert reason in str(err.value) and str(net) in str(err.value)
    assert "\n" not in str(err.value)


def test_background_traffic_leaves_platoon_alone(scenario, sumo_run) -> None:  # type: ignore[no-untyped-def]
    busy = run_sumo(scenario, step=STEP, traffic=1800.0, seed=7)
    assert busy.info["background_vehicles"] > 20
    np.testing.assert_array_equal(busy.result.position, sumo_run.result.position)


def test_emissions_per_vehicle(sumo_run, tmp_path) -> None:  # type: ignore[no-untyped-def]
    summary = sumo_run.summary()
    rows = summary["emissions"]["vehicles"]
    assert [r["vehicle"] for r in rows] == list(range(5))
    assert all(r["fuel_g"] > 0 and r["co2_g"] > 0 for r in rows)
    summary_path, csv_path = sumo_run.write(tmp_path)
    assert summary_path.exists() and csv_path.read_text().startswith(
        "time,vehicle,position,speed,acceleration,command,throttle,gap")


def test_cli_hook(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import argparse

    from platoonlab.sumo import add_sumo_parser

    parser = argparse.ArgumentParser()
    add_sumo_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["sumo", "paper-varying", "--out", str(tmp_path), "--step", "0.05"])
    assert args.func(args) == 0
    assert (tmp_path / "summary.json").exists()


@pytest.mark.parametrize(("options", "expected"), [
    (["--route", "a", "b"], "sumo: --route applies to a network file"),
    (["--step", "0"], "sumo: --step must be in 0.001 … 0.1 s"),
    (["--step", "1e-4"], "sumo: --step must be in 0.001 … 0.1 s"),
    (["--step", "5"], "sumo: --step must be in 0.001 … 0.1 s"),
    (["--step", "nan"], "sumo: --step must be a number of seconds, got nan"),
    (["--seed", str(2**31)], f"sumo: --seed must be in 0..{2**31 - 1}"),
    (["--seed", "-1"], "sumo: --seed must be in 0..2147483647 (SUMO's range), got -1"),
    (["--traffic", "-5"], "sumo: --traffic must be in 0..7200 vehicles/h/lane, got -5.0"),
    (["--traffic", "1e12"], "sumo: --traffic must be in 0..7200 vehicles/h/lane, got 1000000000000.0"),
    (["--lanes", "1000000"], "sumo: --lanes must be in 1..12, got 1000000"),
])
def test_an_option_sumo_cannot_take_is_refused_naming_it(tmp_path, capsys, options: list[str],  # type: ignore[no-untyped-def]
                                                         expected: str) -> None:
    from platoonlab.cli._main import main

    out = tmp_path / "out"
    assert main(["-q", "sumo", "paper-constant", "--out", str(out), *options]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("options, reason", [
    ({"traffic": 1e12}, "traffic must be in 0..7200"), ({"traffic": float("nan")}, "traffic"),
    ({"lanes": 1_000_000}, "lanes must be an integer in 1..12"), ({"lanes": 2.5}, "lanes"),
    ({"step": "x"}, "step must be a number of seconds"),
    ({"step": 5.0}, "step must be in 0.001 … 0.1 s"), ({"step": 1e-4}, "step must be in")])
def test_traffic_and_lanes_beyond_their_bounds_are_refused_before_sumo_runs(  # type: ignore[no-untyped-def]
        options, reason) -> None:
    with pytest.raises(SumoError, match=reason.replace(".", r"\.")):
        run_sumo("paper-varying", **options)  # a built-in name is accepted, as by simulate


def test_a_kept_workdir_and_write_replace_only_platoonlabs_files(  # type: ignore[no-untyped-def]
        sumo_run, tmp_path) -> None:
    """``run_sumo(workdir=)`` and ``SumoRun.write`` refuse a directory holding a user's file of
    a name they write, before anything is written; their own files they replace."""
    from platoonlab.errors import ArgumentError

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "summary.json").write_text("mine")
    with pytest.raises(ArgumentError, match="SumoRun.write: out: .*summary.json exists"):
        sumo_run.write(mine)
    assert (mine / "summary.json").read_text() == "mine"
    assert not (mine / "trajectories.csv").exists()
    short = platoonlab.load_scenario("paper-varying").replace(duration=1.0)
    with pytest.raises(ArgumentError, match="run_sumo: workdir: .*summary.json exists"):
        run_sumo(short, workdir=mine)
    kept = tmp_path / "kept"
    run_sumo(short, workdir=kept)
    assert (kept / "highway.net.xml").is_file() and (kept / "platoon.rou.xml").is_file()
    again = run_sumo(short, workdir=kept)  # the earlier run's files, unchanged: replaced
    assert again.result.status == "ok"
    (kept / "platoon.rou.xml").write_text("<routes/>")  # edited since: refused
    with pytest.raises(ArgumentError, match="platoon.rou.xml exists .*changed since"):
        run_sumo(short, workdir=kept)
