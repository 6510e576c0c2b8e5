"""Custom control laws (``[controller] kind = "custom"``, issue 22) and the fallback.

Truth from outside the code under test: the built-in laws the twins copy (their own runs and
their own certificates, computed by other code), Rajamani's closed-form string transfer of a
PD law with a lag, the nonlinear simulation on either side of a certified margin, and ACC's
eq. (6.18) evaluated by hand on the simulated states.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import platoonlab
from platoonlab.cli._main import main
from platoonlab.errors import ScenarioError
from platoonlab.stability import certify, scenario_margin

LAWS = Path(__file__).with_name("custom_laws.py")
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def law(name: str) -> str:
    return f"{LAWS}:{name}"


@pytest.fixture(scope="module")
def consensus_pair() -> tuple[platoonlab.Scenario, platoonlab.Scenario]:
    """The seed's consensus law on a predecessor graph (every state delayed by 0.1 s), and its
    custom twin: the same law written as a user would."""
    base = platoonlab.load_scenario("paper-constant").replace(
        **{"topology.kind": "predecessor", "delay.value": 0.1}, duration=20.0)
    twin = base.replace(**{"controller.law": law("consensus_twin"), "controller.output": "jerk",
                           "controller.receives": ["predecessor"],
                           "controller.parameters": {"kx": 1.0, "kv": 1.0, "ka": 4.0,
                                                     "slot": 24.5}})
    return base, twin


def test_consensus_twin_reproduces_the_builtin_run(consensus_pair) -> None:  # type: ignore[no-untyped-def]
    base, twin = consensus_pair
    assert twin.controller.kind == "custom"  # controller.law alone selects the kind
    a, b = platoonlab.simulate(base), platoonlab.simulate(twin)
    assert a.status == b.status == "ok"
    assert np.abs(a.position - b.position).max() <= 1e-6  # measured: 4.5e-13 m


def test_consensus_twin_margin_equals_the_builtin_certificate(consensus_pair) -> None:  # type: ignore[no-untyped-def]
    base, twin = consensus_pair
    builtin = scenario_margin(base).tau  # the seed's law's own exact margin (H, gains)
    cert = certify(twin).to_dict()
    assert cert["linearisation"] == "exact"
    assert cert["exact_margin"] == pytest.approx(builtin, rel=1e-6)  # measured: 2e-11


def test_acc_twin_reproduces_builtin_acc() -> None:
    base = platoonlab.load_scenario("paper-constant").replace(
        **{"controller.kind": "acc", "delay.value": 0.1}, duration=30.0)
    twin = base.replace(**{
        "controller.law": law("acc_twin"), "controller.output": "acceleration",
        "controller.receives": [], "spacing.headway": 1.5,
        # a classic law measures its own states now: so does the twin's x, v, a here
        "delay.states": "received",
        "controller.parameters": {"h": 1.5, "lam": 0.1, "r": 20.0}})
    a, b = platoonlab.simulate(base), platoonlab.simulate(twin)
    assert a.status == b.status == "ok"
    assert np.abs(a.position - b.position).max() <= 1e-6  # measured: 0 (same lag T = μ(v0))


def test_the_same_function_runs_in_python_and_compiled(consensus_pair) -> None:  # type: ignore[no-untyped-def]
    _base, twin = consensus_pair
    short = twin.replace(duration=0.5)
    compiled = platoonlab.simulate(short)
    python = platoonlab.simulate(short, method="reference")  # the law called as Python
    assert np.abs(compiled.position - python.position).max() < 1e-6


def test_a_function_object_is_a_law(consensus_pair) -> None:  # type: ignore[no-untyped-def]
    import custom_laws

    _base, twin = consensus_pair
    direct = twin.replace(**{"controller.law": custom_laws.consensus_twin})
    assert str(direct.controller.law) == "custom_laws:consensus_twin"
    np.testing.assert_allclose(platoonlab.simulate(direct).position,
                               platoonlab.simulate(twin).position, rtol=0, atol=1e-12)
    again = platoonlab.scenarios.from_mapping(direct.to_dict())
    assert again == direct


@pytest.mark.slow
def test_an_edited_law_is_compiled_again(tmp_path: Path) -> None:
    """numba's cache of a law is keyed on its source: the edited law is the one that runs."""
    source = ("def holds(p, t, x, v, a, gap, v_ahead, pred, leader):\n"
              "    return p.kp * (gap - {r} - p.h * v) + p.kd * (v_ahead - v)\n")
    law_file = tmp_path / "edited.py"
    scenario_file = tmp_path / "edited.toml"
    scenario_file.write_text(platoonlab.load_scenario("paper-constant").replace(**{
        "controller.law": f"{LAWS}:pd_law", "controller.receives": [],
        "delay.states": "received", "controller.parameters": PD}, duration=60.0).to_toml()
        .replace(f"{LAWS}:pd_law", "edited.py:holds")
        .replace("kp = 0.4\nkd = 1.2\nh = 0.8\nr = 2.0", "kp = 0.5\nkd = 1.5\nh = 0.0"))
    law_file.write_text(source.format(r=20.0))
    first = platoonlab.load_scenario(scenario_file)
    law_file.write_text(source.format(r=22.0))
    edited = platoonlab.load_scenario(scenario_file)
    assert edited.controller.law.digest != first.controller.law.digest
    # the platoon settles at the law's own gap: 20 m, then 22 m after the edit
    assert platoonlab.simulate(first).gap[-1] == pytest.approx(20.0, abs=1e-3)
    assert platoonlab.simulate(edited).gap[-1] == pytest.approx(22.0, abs=1e-3)


# --- errors: one line naming the file, the function and the cause ----------------------------
def _custom(tmp_path: Path, function: str, parameters: str = "kp = 0.2\nr = 2.0\nh = 0.5",
            law_text: str | None = None) -> Path:
    law_value = law_text if law_text is not None else f"{LAWS}:{function}"
    path = tmp_path / "law.toml"
    path.write_text(f"""
name = "custom-errors"
duration = 5.0
[followers]
positions = [50.0, 30.0]
speeds = [20.0, 20.0]
[controller]
kind = "custom"
law = "{law_value}"
receives = []
[controller.parameters]
{parameters}
[delay]
states = "received"
""")
    return path


@pytest.mark.parametrize(("function", "law_text", "parameters", "expected"), [
    ("", "no_such_file.py:f", "kp = 1.0", "no_such_file.py: no such file"),
    ("no_such_function", None, "kp = 1.0", "custom_laws.py has no function 'no_such_function'"),
    ("eight_arguments", None, "kp = 1.0", "custom_laws.py:eight_arguments takes (p, t"),
    ("reads_missing", None, "kp = 1.0", "controller.parameters: custom_laws.py:reads_missing "
                                        "reads p.r, which is not given"),
    ("acc_twin", None, "h = 1.5\nlam = 0.1\nr = 2.0\nunused = 3.0",
     "controller.parameters.unused: custom_laws.py:acc_twin never reads p.unused"),
    ("returns_text", None, "kp = 1.0", "returns_text returned a str, not a number"),
    ("", "not a reference", "kp = 1.0", 'must be "file.py:function"'),
])
def test_a_bad_law_is_named_in_one_line(tmp_path: Path, function: str, law_text: str | None,
                                        parameters: str, expected: str) -> None:
    path = _custom(tmp_path, function, parameters, law_text)
    with pytest.raises(ScenarioError) as info:
        platoonlab.load_scenario(path)
    message = str(info.value)
    assert message.startswith(f"{path}: controller.") and expected in message
    assert "\n" not in message


def test_a_law_numba_cannot_compile_exits_2_with_one_line(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = _custom(tmp_path, "uses_a_dict", "kp = 0.2")
    out = tmp_path / "out"
    assert main(["-q", "simulate", str(path), "--out", str(out)]) == 2
    err = [line for line in capsys.readouterr().err.splitlines()
           if not line.startswith("platoonlab: compiling")]
    assert len(err) == 1, err
    assert ("law.toml: controller.law: custom_laws.py:uses_a_dict cannot be compiled by numba"
            in err[0]) and "dict" in err[0] and "Traceback" not in err[0]
    assert not out.exists()


def test_a_law_returning_nan_exits_2_and_writes_nothing(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = _custom(tmp_path, "nan_after_one_second")
    with pytest.raises(ScenarioError, match=r"nan_after_one_second returned NaN for follower 1 "
                                            r"at t = 1"):
        platoonlab.simulate(path)
    out = tmp_path / "out"
    assert main(["-q", "simulate", str(path), "--out", str(out)]) == 2
    assert "returned NaN" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("method", ["dopri5", "reference"])
def test_a_law_raising_during_the_run_is_an_input_error(tmp_path: Path, method: str) -> None:
    """Compiled code cannot hand an exception on (numba printed it and went on with an
    undefined output, the run ending "ok"): it is recorded and reported as NaN is."""
    path = _custom(tmp_path, "raises_after_one_second")
    with pytest.raises(ScenarioError, match=r"raises_after_one_second raised an exception for "
                                            r"follower 1 at t = 1"):
        platoonlab.simulate(path, method=method)


def test_a_sweep_whose_law_raises_leaves_no_output(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = _custom(tmp_path, "raises_after_one_second")
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'base = "{path.name}"\n[grid]\n"controller.parameters.kp" = [0.2, 0.3]\n')
    out, mine = tmp_path / "out", tmp_path / "mine"
    mine.mkdir()
    for target in (out, mine):
        assert main(["-q", "sweep", str(sweep), "--out", str(target), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert "raised an exception" in err
        assert "(sweep point 0: controller.parameters.kp = 0.2)" in err
    assert not out.exists()
    assert mine.is_dir() and not any(mine.iterdir())  # the user's directory is kept, empty


def test_a_law_ending_the_process_is_refused_at_loading(tmp_path: Path) -> None:
    path = _custom(tmp_path, "exits_when_called", "kp = 0.2")
    with pytest.raises(ScenarioError, match=r"exits_when_called raised SystemExit: 0"):
        platoonlab.load_scenario(path)


def test_a_law_without_position_feedback_is_certified_not_stable(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """u = kd (v_{i-1} − v_i) leaves every set of gaps an equilibrium: s = 0 is a root at every
    delay, so no delay is asymptotically stable and no spacing-error ratio is defined (the
    linear algebra of both used to fail with a singular matrix)."""
    path = _custom(tmp_path, "speed_only", "kd = 1.0")
    path.write_text(path.read_text().replace('states = "received"', 'states = "all"'))
    result = certify(path)
    assert result.delay_free_stable is False
    assert np.isnan(result.string.peak) and "no constant-speed equilibrium" in result.string.note
    capsys.readouterr()
    assert main(["-q", "certify", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["stability_intervals"] == [] and data["string_stable"] is None
    assert platoonlab.simulate(path).status == "ok"


def test_a_root_at_zero_for_every_delay_gives_no_stable_interval() -> None:
    """ẋ = −x + x(t − τ): s + 1 − e^{−sτ} vanishes at s = 0 for every τ (marginal, never
    asymptotically stable); the argument principle alone, counting Re s > 0 only, called it
    stable."""
    from platoonlab.stability._intervals import system_intervals

    got = system_intervals(np.array([[-1.0]]), np.array([[1.0]]), 2.0)
    assert got.intervals == () and "s = 0" in got.note


# --- certificates ---------------------------------------------------------------------------
PD = {"kp": 0.4, "kd": 1.2, "h": 0.8, "r": 2.0}
LAG = 0.2


def _pd(name: str, **extra: float) -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-constant").replace(**{
        "controller.law": law(name), "controller.receives": [], "controller.lag": LAG,
        "controller.parameters": {**PD, **extra}, "spacing.gap": PD["r"],
        "spacing.headway": PD["h"], "delay.states": "received"})


def test_string_peak_of_a_pd_law_is_its_closed_form() -> None:
    """a_des = kp e + kd ė, e = g − r − h v, through the lag T: E_i/E_{i−1} = Γ(s) =
    (kd s + kp) / (T s³ + (1 + kd h) s² + (kd + kp h) s + kp) for every follower."""
    cert = certify(_pd("pd_law")).to_dict()
    w = np.geomspace(1e-3, 1e2, 200001)
    s = 1j * w
    kp, kd, h = PD["kp"], PD["kd"], PD["h"]
    gamma = np.abs((kd * s + kp) / (LAG * s**3 + (1 + kd * h) * s**2 + (kd + kp * h) * s + kp))
    assert cert["string_peak_gain"] == pytest.approx(gamma.max(), rel=1e-6)
    assert cert["exact_margin"] is None and "nothing is received" in cert["margin_note"]


def test_a_nonlinear_law_gets_a_local_certificate_of_its_linearisation() -> None:
    local = certify(_pd("tanh_pd_law", amax=2.0)).to_dict()
    exact = certify(_pd("pd_law")).to_dict()  # tanh'(0) = 1: the same slopes
    assert local["linearisation"] == "local" and exact["linearisation"] == "exact"
    assert "local" in local["linearisation_note"] and any("local" in n for n in local["notes"])
    assert local["string_peak_gain"] == pytest.approx(exact["string_peak_gain"], rel=1e-8)


def test_feed_forward_only_gives_a_null_margin_with_the_note() -> None:
    cert = certify(platoonlab.load_scenario(EXAMPLES / "custom-laws" / "cth-pd.toml")).to_dict()
    assert cert["exact_margin"] is None and "feed-forward only" in cert["margin_note"]
    assert cert["string_stable"] is True
    assert 0.2 < cert["min_string_stable_headway"] < 0.6  # the law's h is 0.6 s


def test_delayed_consensus_margin_against_the_nonlinear_simulation() -> None:
    """Stable just below the certified margin, unstable just above (every state delayed)."""
    sc = platoonlab.load_scenario(EXAMPLES / "custom-laws" / "delayed-consensus.toml")
    margin = certify(sc).to_dict()["exact_margin"]
    assert margin == pytest.approx(0.4525, abs=1e-4)
    below = platoonlab.simulate(sc.replace(**{"delay.value": 0.95 * margin}, duration=80.0))
    above = platoonlab.simulate(sc.replace(**{"delay.value": 1.05 * margin}, duration=80.0))
    assert below.metrics.growth_rate < 0.0 < above.metrics.growth_rate


# --- fallback -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def outage() -> platoonlab.Scenario:
    return platoonlab.load_scenario(EXAMPLES / "fallback" / "ploeg-outage.toml")


def test_fallback_switches_every_follower_to_acc_within_fallback_after(outage) -> None:  # type: ignore[no-untyped-def]
    result = platoonlab.simulate(outage)
    assert result.status == "ok" and not result.collisions
    switches = {e.vehicle: e.time for e in result.fallback_events if e.kind == "fallback"}
    assert sorted(switches) == [1, 2, 3, 4]
    # the last packet was sent at 19.9 s: too old 0.3 s later, 0.2 s into the outage
    assert all(20.0 < t <= 20.0 + outage.fallback.after for t in switches.values())
    assert not [e for e in result.fallback_events if e.kind == "resume"]  # never comes back
    # after the switch the command is ACC's eq. (6.18) through the lag, by hand
    fb = outage.fallback
    k = np.searchsorted(result.time, 30.0)
    n = result.n_vehicles
    lag = float(platoonlab.simulation.compile_problem(outage).model.law.lag[1])
    for i in range(1, n):
        v, v_front, gap = result.speed[k, i], result.speed[k, i - 1], result.gap[k, i - 1]
        a_des = -(v - v_front + fb.spacing_gain * (2.0 + fb.time_headway * v - gap)) \
            / fb.time_headway
        assert result.command[k, i] == pytest.approx((a_des - result.acceleration[k, i]) / lag,
                                                     rel=1e-9, abs=1e-9)
    events = result.summary()["fallback_events"]
    assert events[0] == {"time": switches[1], "vehicle": 1, "kind": "fallback"}


def test_without_the_fallback_the_stale_packets_crash_the_platoon(outage) -> None:  # type: ignore[no-untyped-def]
    result = platoonlab.simulate(outage.replace(**{"controller.fallback": "none"}))
    assert outage.replace(**{"controller.fallback": "none"}).fallback is None
    assert result.status == "collision" and not result.fallback_events


def test_packets_that_return_switch_the_law_back(outage) -> None:  # type: ignore[no-untyped-def]
    short = outage.replace(**{"communication.loss.end": 22.0}, duration=30.0)
    kinds = [(e.vehicle, e.kind) for e in platoonlab.simulate(short).fallback_events]
    assert sorted(kinds) == sorted([(i, k) for i in range(1, 5) for k in ("fallback", "resume")])


def test_outage_and_fallback_keys_are_checked(outage, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ScenarioError, match="communication.loss.end: must be > start"):
        outage.replace(**{"communication.loss.end": 10.0})
    with pytest.raises(ScenarioError, match='fallback_after: sets the fallback: give fallback'):
        platoonlab.load_scenario("paper-constant").replace(**{"controller.fallback_after": 0.5})
    with pytest.raises(ScenarioError, match="controller.fallback_after: must be > 0"):
        outage.replace(**{"controller.fallback_after": 0.0})


# --- the commands ---------------------------------------------------------------------------
def test_compare_runs_the_law_beside_builtins(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    scenario = EXAMPLES / "custom-laws" / "cth-pd.toml"
    out = tmp_path / "cmp"
    assert main(["-q", "compare", str(scenario), "--with", "acc", "--with", "ploeg",
                 "--out", str(out)]) == 0
    rows = json.loads((out / "comparison.json").read_text())["controllers"]
    assert [r["kind"] for r in rows] == ["custom", "acc", "ploeg"]
    cert = certify(platoonlab.load_scenario(scenario)).to_dict()
    assert rows[0]["string_peak_gain"] == pytest.approx(cert["string_peak_gain"], rel=1e-12)
    assert (out / "comparison.csv").is_file() and (out / "spacing_errors.png").is_file()
    assert "custom (laws.py:cth_pd)" in capsys.readouterr().out


def test_design_varies_a_law_parameter(tmp_path: Path) -> None:
    scenario = platoonlab.load_scenario(EXAMPLES / "custom-laws" / "cth-pd.toml")
    result = platoonlab.design(scenario, vary={"controller.parameters.kd": (0.3, 2.0)},
                               objective="string-gain", grid=5)
    designed = result.scenario.controller.values["kd"]
    assert 0.3 <= designed <= 2.0
    again = certify(result.scenario).to_dict()["string_peak_gain"]
    assert result.value == pytest.approx(again, rel=1e-9)


@pytest.mark.slow
def test_sweep_of_a_law_parameter_on_two_dask_workers_equals_direct_runs(tmp_path: Path) -> None:
    from platoonlab import sweep

    base = EXAMPLES / "custom-laws" / "cth-pd.toml"
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "{base}"\n[grid]\n"controller.parameters.kp" = [0.2, 0.4, 0.8]\n'
                    '[options]\nbatch_size = 1\noutput_step = 0.1\n')
    spec = sweep.load_sweep(path)
    rows = sweep.run(spec, tmp_path / "out", workers=2, engine="dask",
                     progress=False).sort_values("index")
    direct = [platoonlab.simulate(spec.scenario(p), output_step=0.1).metrics
              for p in spec.points()]
    assert rows["status"].tolist() == ["ok"] * 3
    np.testing.assert_array_equal(rows["final_max_abs_spacing_error"].to_numpy(),
                                  [m.final_max_abs_spacing_error for m in direct])
    np.testing.assert_array_equal(rows["min_gap"].to_numpy(), [m.min_gap for m in direct])


def test_a_sweep_names_a_parameter_the_law_does_not_read(tmp_path: Path) -> None:
    from platoonlab import sweep

    base = EXAMPLES / "custom-laws" / "cth-pd.toml"
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "{base}"\n[grid]\n"controller.parameters.kq" = [0.2, 0.4]\n')
    with pytest.raises(ScenarioError, match="cth_pd never reads p.kq"):
        sweep.load_sweep(path)


def test_an_edited_law_is_another_sweep(tmp_path: Path) -> None:
    """A sweep resumed after its law file was edited would mix two laws: its digest differs."""
    from platoonlab import sweep

    folder = tmp_path / "laws"
    folder.mkdir()
    for name in ("cth-pd.toml", "laws.py"):
        (folder / name).write_text((EXAMPLES / "custom-laws" / name).read_text())
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "{folder / "cth-pd.toml"}"\n[grid]\n'
                    '"controller.parameters.kp" = [0.2, 0.4]\n')
    before = sweep.load_sweep(path).digest
    law_file = folder / "laws.py"
    law_file.write_text(law_file.read_text().replace("p.ka * ap", "p.ka * ap + 0.0"))
    assert sweep.load_sweep(path).digest != before


def test_a_custom_law_falls_back_as_a_builtin_does() -> None:
    sc = platoonlab.load_scenario(EXAMPLES / "custom-laws" / "cth-pd.toml").replace(**{
        "communication.period": 0.1, "communication.loss": {"kind": "outage", "start": 20.0},
        "controller.fallback": "acc"}, duration=25.0)
    result = platoonlab.simulate(sc)
    switches = sorted((e.vehicle, e.kind) for e in result.fallback_events)
    assert switches == [(i, "fallback") for i in range(1, 5)]
    # last packet sent at 19.9 s, so every follower runs ACC from 20.2 s on
    assert all(e.time == pytest.approx(20.2) for e in result.fallback_events)
    k = np.searchsorted(result.time, 22.0)
    v, v_front, gap = result.speed[k, 2], result.speed[k, 1], result.gap[k, 1]
    a_des = -(v - v_front + 0.1 * (2.0 + 1.5 * v - gap)) / 1.5
    assert result.command[k, 2] == pytest.approx((a_des - result.acceleration[k, 2]) / 0.2,
                                                 rel=1e-9)
