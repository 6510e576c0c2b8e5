"""Scenario tables beyond the seed: reading, validation, round trip, replace, reference speeds."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import pytest

import platoonlab
from platoonlab.cli import main
from platoonlab.errors import ScenarioError
from platoonlab.scenarios import (
    ActuatorSpec,
    CommunicationSpec,
    LinkFailureSpec,
    LossSpec,
    ReferenceSpeed,
    ScheduledTopology,
    SensorSpec,
    SpeedProfileSpec,
    builtin_names,
    from_mapping,
    load_scenario,
)

BASE: dict[str, Any] = {"duration": 60.0, "followers": {"positions": [50.0, 30.0]}}

NEW_BUILTINS = ("saturation", "lossy-10hz", "bursty-10hz", "switching", "link-failures",
                "heterogeneous", "emergency-braking", "time-headway", "leader-sine")


def _merge(base: dict[str, Any], patch: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in patch.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _scenario(patch: dict[str, Any]) -> platoonlab.Scenario:
    return from_mapping(_merge(BASE, patch), "t.toml")


# ----------------------------------------------------------------------------- parsing

def test_every_new_key_is_parsed() -> None:
    sc = _scenario({
        "spacing": {"policy": "time-headway", "gap": 5.0, "headway": 0.6},
        "actuator": {"max_acceleration": 2.5, "max_deceleration": 8.0,
                     "max_throttle_force": 6000.0, "max_braking_force": 15000, "lag": 0.2,
                     "leader": False},
        "communication": {"period": 0.1, "phase": "random", "delay_draws": "per-link",
                          "compensate": True, "loss": {"kind": "bernoulli", "p": 0.3}},
        "sensors": {"position_noise": 0.1, "speed_noise": 0.05, "acceleration_noise": 0.1},
        "leader": {"speed": 25.0, "profile": {"kind": "braking", "time": 20.0,
                                              "deceleration": 8, "speed_gain": 1.5,
                                              "acceleration_gain": 3.0}},
        "topology": {"schedule": [{"time": 20.0, "kind": "predecessor-leader"},
                                  {"time": 30.0, "kind": "matrix",
                                   "adjacency": [[0, 0], [1, 0]], "pinning": [1, 0]}],
                     "failures": {"rate": 0.05, "mean_duration": 2.0, "seed": 3}},
    })
    assert sc.spacing_gap == 5.0 and sc.spacing_headway == 0.6
    assert sc.actuator == ActuatorSpec(2.5, 8.0, 6000.0, 15000.0, 0.2, False)
    assert isinstance(sc.actuator.max_braking_force, float)
    assert sc.communication == CommunicationSpec(0.1, LossSpec("bernoulli", p=0.3), True,
                                                 "random", "per-link")
    assert sc.sensors == SensorSpec(0.1, 0.05, 0.1) and sc.sensors.active
    assert sc.leader.profile == SpeedProfileSpec(
        "braking", (("time", 20.0), ("deceleration", 8.0), ("speed", 0.0)), 1.5, 3.0)
    assert sc.topology.schedule == (
        ScheduledTopology(20.0, "predecessor-leader"),
        ScheduledTopology(30.0, "matrix", ((0.0, 0.0), (1.0, 0.0)), (1.0, 0.0)))
    assert sc.topology.failures == LinkFailureSpec(0.05, 2.0, 3)
    timeline = sc.topology.timeline(2)
    assert [t for t, _ in timeline] == [0.0, 20.0, 30.0]
    assert timeline[0][1].kind == "complete" and timeline[1][1].kind == "predecessor-leader"
    assert timeline[2][1].pinning.tolist() == [1.0, 0.0]


def test_defaults_reproduce_the_seed() -> None:
    sc = _scenario({})
    assert sc.spacing_headway == 0.0
    assert sc.actuator == ActuatorSpec() and not sc.actuator.active
    assert sc.communication is None and sc.sensors == SensorSpec()
    assert sc.leader.profile is None
    assert sc.topology.schedule == () and sc.topology.failures is None
    assert _scenario({"actuator": {}}).actuator == ActuatorSpec()
    assert _scenario({"communication": {}}).communication == CommunicationSpec()
    assert _scenario({"communication": {"loss": {"kind": "none"}}}).communication == \
        CommunicationSpec()
    assert _scenario({"topology": {"failures": {"rate": 0.1}}}).topology.failures == \
        LinkFailureSpec(0.1, 1.0, None)
    # constant policy written out, with a zero headway, is the seed's spacing
    assert _scenario({"spacing": {"policy": "constant", "headway": 0.0}}).spacing_headway == 0.0
    # infinity is accepted for "no limit"
    assert _scenario({"actuator": {"max_acceleration": math.inf}}).actuator == ActuatorSpec()


def test_gilbert_elliott_loss() -> None:
    sc = _scenario({"communication": {"loss": {
        "kind": "gilbert-elliott", "p_good_bad": 0.05, "p_bad_good": 0.4}}})
    assert sc.communication is not None
    loss = sc.communication.loss
    assert loss == LossSpec("gilbert-elliott", 0.0, 0.05, 0.4, 0.0, 1.0)
    assert loss.mean_loss == pytest.approx(0.05 / 0.45)


@pytest.mark.parametrize("kind, params, expected", [
    ("step", {"time": 10.0, "speed": 25.0}, (("time", 10.0), ("speed", 25.0))),
    ("ramp", {"start": 5, "end": 15, "speed": 30}, (("start", 5.0), ("end", 15.0),
                                                    ("speed", 30.0))),
    ("sine", {"amplitude": 3.0, "omega": 0.5}, (("amplitude", 3.0), ("omega", 0.5),
                                                ("start", 0.0))),
    ("table", {"times": [0, 10, 10], "speeds": [20, 20, 25]},
     (("times", (0.0, 10.0, 10.0)), ("speeds", (20.0, 20.0, 25.0)))),
])
def test_profile_kinds_parsed(kind: str, params: dict[str, Any],
                              expected: tuple[tuple[str, Any], ...]) -> None:
    profile = _scenario({"leader": {"profile": {"kind": kind, **params}}}).leader.profile
    assert profile == SpeedProfileSpec(kind, expected)


def test_count_puts_followers_in_time_headway_slots() -> None:
    sc = from_mapping({"leader": {"position": 100.0},
                       "followers": {"count": 4, "speeds": [20.0] * 4},
                       "spacing": {"policy": "time-headway", "gap": 5.0, "headway": 0.6}})
    assert sc.followers.positions == pytest.approx((78.5, 57.0, 35.5, 14.0))
    assert sc.followers.positions == pytest.approx(load_scenario("time-headway").followers.positions)


# ----------------------------------------------------------------------------- built-ins

def test_new_builtins_exist() -> None:
    assert set(NEW_BUILTINS) <= set(builtin_names())


@pytest.mark.parametrize("name", builtin_names())
def test_builtin_roundtrip(name: str) -> None:
    sc = load_scenario(name)
    data = sc.to_dict()
    assert from_mapping(data) == sc
    assert from_mapping(data).to_dict() == data
    json.dumps(data, allow_nan=False)  # JSON-ready: no infinities
    # replace with no real change keeps everything
    assert sc.replace(**{"name": sc.name}) == sc
    assert sc.replace(**{"controller.beta": sc.controller.beta}) == sc


@pytest.mark.parametrize("name", ["paper-constant", "paper-varying"])
def test_seed_builtins_gain_no_tables(name: str) -> None:
    data = load_scenario(name).to_dict()
    assert not {"communication", "sensors"} & set(data)
    assert data["actuator"] == {"standstill": False}  # the seed's model: speeds may turn < 0
    assert data["spacing"] == {"gap": 20.0}
    assert data["topology"] == {"kind": "complete"}
    assert "profile" not in data["leader"]


def test_builtin_values() -> None:
    sat = load_scenario("saturation")
    assert sat.actuator == ActuatorSpec(max_acceleration=2.5, max_deceleration=8.0, lag=0.2,
                                        standstill=False)
    lossy = load_scenario("lossy-10hz")
    assert lossy.delay.states == "received"
    assert lossy.communication == CommunicationSpec(0.1, LossSpec("bernoulli", p=0.3))
    bursty = load_scenario("bursty-10hz")
    assert bursty.communication is not None and bursty.communication.compensate
    assert bursty.communication.loss == LossSpec("gilbert-elliott", 0.0, 0.05, 0.3, 0.01, 0.9)
    assert bursty.communication.loss.mean_loss == pytest.approx(0.048 / 0.35)
    switching = load_scenario("switching")
    assert [(e.time, e.kind) for e in switching.topology.schedule] == [
        (20.0, "predecessor-leader"), (40.0, "bidirectional-leader")]
    failures = load_scenario("link-failures").topology.failures
    assert failures == LinkFailureSpec(0.05, 2.0)
    het = load_scenario("heterogeneous")
    assert [v.mass for v in het.followers.vehicles] == [1200.0, 1500.0, 2200.0, 2600.0]
    assert [v.length for v in het.followers.vehicles] == [4.0, 4.5, 5.0, 5.5]
    assert [v.engine_time_constant(20.0) for v in het.followers.vehicles] == [0.1, 0.15, 0.2,
                                                                              0.25]
    assert het.nominal is not None and het.nominal.mass == 1775.0
    assert het.communication == CommunicationSpec(period=0.02)
    assert het.sensors == SensorSpec(0.05, 0.02, 0.05)
    eb = load_scenario("emergency-braking")
    assert eb.duration == 40.0 and eb.leader.speed == 25.0 and eb.controller.beta == 4.0
    assert eb.followers.speeds == (25.0,) * 4
    gaps = [a - b for a, b in zip((eb.leader.position, *eb.followers.positions),
                                  eb.followers.positions, strict=False)]
    assert gaps == pytest.approx([24.5] * 4)
    assert eb.leader.profile is not None and eb.leader.profile.kind == "braking"
    assert eb.actuator == ActuatorSpec(max_acceleration=2.5, max_deceleration=8.0)
    assert eb.build_delay().value(3.0) == 0.05
    th = load_scenario("time-headway")
    assert (th.spacing_gap, th.spacing_headway, th.delay.states) == (5.0, 0.6, "received")
    assert th.leader.profile == SpeedProfileSpec("step", (("time", 10.0), ("speed", 25.0)))
    sine = load_scenario("leader-sine")
    assert sine.leader.profile == SpeedProfileSpec(
        "sine", (("amplitude", 3.0), ("omega", 0.5), ("start", 5.0)))
    assert sine.followers.speeds == (20.0,) * 4
    assert sine.build_delay().value(1.0) == pytest.approx(0.085 * math.sin(1.0))


def test_cli_lists_new_builtins(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == 0
    text = capsys.readouterr().out
    for name in NEW_BUILTINS:
        line = next(row for row in text.splitlines() if row.startswith(name + " "))
        assert len(line.split(maxsplit=1)) == 2  # a description follows the name


# ----------------------------------------------------------------------------- replace

def test_replace_dotted_new_keys() -> None:
    lossy = load_scenario("lossy-10hz")
    sweep = [lossy.replace(**{"communication.loss.p": p}) for p in (0.0, 0.3)]
    assert [s.communication.loss.p for s in sweep if s.communication] == [0.0, 0.3]
    assert lossy.replace(**{"actuator.max_acceleration": 3.0}).actuator.max_acceleration == 3.0
    th = load_scenario("time-headway")
    assert th.replace(**{"spacing.headway": 1.0}).spacing_headway == 1.0
    eb = load_scenario("emergency-braking")
    harder = eb.replace(**{"leader.profile.deceleration": 6.0})
    assert harder.leader.profile is not None and harder.leader.profile.param("deceleration") == 6.0
    seed = load_scenario("paper-varying")
    sampled = seed.replace(**{"communication.period": 0.05})
    assert sampled.communication == CommunicationSpec(period=0.05)
    assert seed.replace(**{"actuator.lag": 0.3}).actuator == ActuatorSpec(lag=0.3,
                                                                          standstill=False)
    switch = seed.replace(**{"topology.schedule": [{"time": 5.0, "kind": "predecessor"}]})
    assert switch.topology.schedule == (ScheduledTopology(5.0, "predecessor"),)


def test_replace_headway_sets_the_policy() -> None:
    seed = load_scenario("paper-varying")
    cth = seed.replace(**{"spacing.headway": 0.6})
    assert cth.spacing_headway == 0.6 and cth.to_dict()["spacing"]["policy"] == "time-headway"
    back = cth.replace(**{"spacing.headway": 0.0})
    assert back.spacing_headway == 0.0 and back.to_dict()["spacing"] == seed.to_dict()["spacing"]
    assert cth.replace(**{"spacing.policy": "constant"}).spacing_headway == 0.0
    with pytest.raises(ScenarioError, match="spacing.headway"):
        seed.replace(**{"spacing.policy": "time-headway"})


def test_replace_kind_changes_drop_old_parameters() -> None:
    bursty = load_scenario("bursty-10hz")
    lossy = bursty.replace(**{"communication.loss.kind": "bernoulli", "communication.loss.p": 0.1})
    assert lossy.communication is not None
    assert lossy.communication.loss == LossSpec("bernoulli", p=0.1)
    assert lossy.communication.compensate  # the rest of [communication] stays
    none = bursty.replace(**{"communication.loss.kind": "none"})
    assert none.communication is not None and none.communication.loss == LossSpec()
    with pytest.raises(ScenarioError, match="communication.loss.p: is required"):
        bursty.replace(**{"communication.loss.kind": "bernoulli"})

    eb = load_scenario("emergency-braking").replace(**{"leader.profile.speed_gain": 2.0})
    step = eb.replace(**{"leader.profile.kind": "step", "leader.profile.time": 5.0,
                         "leader.profile.speed": 20.0})
    assert step.leader.profile == SpeedProfileSpec("step", (("time", 5.0), ("speed", 20.0)),
                                                   speed_gain=2.0)
    with pytest.raises(ScenarioError, match="leader.profile.amplitude: is required"):
        eb.replace(**{"leader.profile.kind": "sine"})

    switching = load_scenario("switching")
    pred = switching.replace(**{"topology.kind": "predecessor"})
    assert pred.topology.kind == "predecessor"
    assert pred.topology.schedule == switching.topology.schedule


def test_replace_errors_name_the_key() -> None:
    lossy = load_scenario("lossy-10hz")
    with pytest.raises(ScenarioError) as info:
        lossy.replace(**{"communication.loss.p": 1.2})
    assert info.value.key == "communication.loss.p"
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper-varying").replace(**{"communication.loss.p": 0.2})
    assert info.value.key == "communication.loss.p" and "'bernoulli'" in info.value.reason


# ----------------------------------------------------------------------------- bad input

BAD: dict[str, tuple[dict[str, Any], str, str]] = {
    # [communication]
    "negative period": ({"communication": {"period": -0.1}}, "communication.period", "> 0"),
    "zero period": ({"communication": {"period": 0}}, "communication.period", "> 0"),
    "period above duration": ({"duration": 1.0, "communication": {"period": 2.0}},
                              "communication.period", "<= duration"),
    "bad phase": ({"communication": {"phase": "late"}}, "communication.phase", "one of"),
    "bad draws": ({"communication": {"delay_draws": "each"}}, "communication.delay_draws",
                  "one of"),
    "compensate not bool": ({"communication": {"compensate": "yes"}},
                            "communication.compensate", "true or false"),
    "unknown communication key": ({"communication": {"rate": 10}}, "communication.rate",
                                  "unknown key"),
    "p above 1": ({"communication": {"loss": {"kind": "bernoulli", "p": 1.2}}},
                  "communication.loss.p", "must be < 1"),
    "p equal 1": ({"communication": {"loss": {"kind": "bernoulli", "p": 1.0}}},
                  "communication.loss.p", "must be < 1"),
    "p negative": ({"communication": {"loss": {"kind": "bernoulli", "p": -0.1}}},
                   "communication.loss.p", ">= 0"),
    "p missing": ({"communication": {"loss": {"kind": "bernoulli"}}}, "communication.loss.p",
                  "is required"),
    "unknown loss kind": ({"communication": {"loss": {"kind": "burst"}}},
                          "communication.loss.kind", "must be one of"),
    "loss not a table": ({"communication": {"loss": 0.3}}, "communication.loss",
                         "must be a table"),
    "parameter of another loss kind": (
        {"communication": {"loss": {"kind": "bernoulli", "p": 0.1, "p_good_bad": 0.1}}},
        "communication.loss.p_good_bad", "not a parameter of kind 'bernoulli'"),
    "ge never recovers": ({"communication": {"loss": {"kind": "gilbert-elliott",
                                                      "p_good_bad": 0.1, "p_bad_good": 0.0}}},
                          "communication.loss.p_bad_good", "> 0"),
    "ge probability above 1": ({"communication": {"loss": {
        "kind": "gilbert-elliott", "p_good_bad": 0.1, "p_bad_good": 0.5, "loss_bad": 1.5}}},
        "communication.loss.loss_bad", "<= 1"),
    "ge loses everything": ({"communication": {"loss": {
        "kind": "gilbert-elliott", "p_good_bad": 0.1, "p_bad_good": 0.5, "loss_good": 1.0}}},
        "communication.loss.loss_good", "long-run loss"),
    # [actuator]
    "zero acceleration limit": ({"actuator": {"max_acceleration": 0.0}},
                                "actuator.max_acceleration", "> 0"),
    "negative deceleration": ({"actuator": {"max_deceleration": -8.0}},
                              "actuator.max_deceleration", "> 0"),
    "negative force": ({"actuator": {"max_braking_force": -1.0}},
                       "actuator.max_braking_force", "> 0"),
    "nan force": ({"actuator": {"max_throttle_force": math.nan}},
                  "actuator.max_throttle_force", "finite"),
    "negative lag": ({"actuator": {"lag": -0.1}}, "actuator.lag", ">= 0"),
    "leader not bool": ({"actuator": {"leader": 1}}, "actuator.leader", "true or false"),
    "unknown actuator key": ({"actuator": {"max_jerk": 1.0}}, "actuator.max_jerk",
                             "unknown key"),
    # [sensors]
    "negative noise": ({"communication": {}, "sensors": {"position_noise": -0.1}},
                       "sensors.position_noise", ">= 0"),
    "sensors without communication": ({"sensors": {"speed_noise": 0.05}},
                                      "sensors.speed_noise", "needs [communication]"),
    "unknown sensor": ({"communication": {}, "sensors": {"gps_noise": 1.0}},
                       "sensors.gps_noise", "unknown key"),
    # [spacing]
    "unknown policy": ({"spacing": {"policy": "ctg"}}, "spacing.policy", "must be one of"),
    "headway missing": ({"spacing": {"policy": "time-headway"}}, "spacing.headway",
                        "is required"),
    "headway zero": ({"spacing": {"policy": "time-headway", "headway": 0.0}},
                     "spacing.headway", "> 0"),
    "headway with constant": ({"spacing": {"headway": 0.6}}, "spacing.headway",
                              "absent or 0"),
    # [leader.profile]
    "profile without kind": ({"leader": {"profile": {"time": 1.0}}}, "leader.profile.kind",
                             "is required"),
    "unknown profile kind": ({"leader": {"profile": {"kind": "jump"}}}, "leader.profile.kind",
                             "must be one of"),
    "profile with jerk_times": ({"leader": {"jerk_times": [1.0], "jerk_values": [0.5],
                                            "profile": {"kind": "step", "time": 5.0,
                                                        "speed": 25.0}}},
                                "leader.profile", "jerk_times"),
    "profile not a table": ({"leader": {"profile": "braking"}}, "leader.profile",
                            "must be a table"),
    "step negative time": ({"leader": {"profile": {"kind": "step", "time": -1.0,
                                                   "speed": 25.0}}},
                           "leader.profile.time", ">= 0"),
    "step negative speed": ({"leader": {"profile": {"kind": "step", "time": 1.0,
                                                    "speed": -5.0}}},
                            "leader.profile.speed", ">= 0"),
    "ramp ends before start": ({"leader": {"profile": {"kind": "ramp", "start": 5.0,
                                                       "end": 5.0, "speed": 25.0}}},
                               "leader.profile.end", "> start"),
    "braking zero deceleration": ({"leader": {"profile": {"kind": "braking", "time": 1.0,
                                                          "deceleration": 0.0}}},
                                  "leader.profile.deceleration", "> 0"),
    "braking to a higher speed": ({"leader": {"speed": 20.0, "profile": {
        "kind": "braking", "time": 1.0, "deceleration": 8.0, "speed": 20.0}}},
        "leader.profile.speed", "< the leader's speed"),
    "sine below zero": ({"leader": {"speed": 2.0, "profile": {"kind": "sine", "amplitude": 3.0,
                                                              "omega": 0.5}}},
                        "leader.profile.amplitude", "negative"),
    "sine zero omega": ({"leader": {"profile": {"kind": "sine", "amplitude": 3.0,
                                                "omega": 0.0}}},
                        "leader.profile.omega", "> 0"),
    "table decreasing": ({"leader": {"profile": {"kind": "table", "times": [0, 10, 5],
                                                 "speeds": [20, 25, 25]}}},
                         "leader.profile.times", "must not decrease"),
    "table three equal times": ({"leader": {"profile": {"kind": "table", "times": [0, 5, 5, 5],
                                                        "speeds": [20, 25, 25, 20]}}},
                                "leader.profile.times", "three equal"),
    "table length mismatch": ({"leader": {"profile": {"kind": "table", "times": [0, 10],
                                                      "speeds": [20]}}},
                              "leader.profile.speeds", "as many entries"),
    "table empty": ({"leader": {"profile": {"kind": "table", "times": [], "speeds": []}}},
                    "leader.profile.times", "at least one"),
    "table negative speed": ({"leader": {"profile": {"kind": "table", "times": [0],
                                                     "speeds": [-1]}}},
                             "leader.profile.speeds", ">= 0"),
    "parameter of another profile kind": ({"leader": {"profile": {
        "kind": "step", "time": 1.0, "speed": 25.0, "deceleration": 8.0}}},
        "leader.profile.deceleration", "not a parameter of kind 'step'"),
    "zero speed gain": ({"leader": {"profile": {"kind": "step", "time": 1.0, "speed": 25.0,
                                                "speed_gain": 0.0}}},
                        "leader.profile.speed_gain", "> 0"),
    "csv without file": ({"leader": {"profile": {"kind": "csv"}}}, "leader.profile.file",
                         "is required"),
    "csv missing file": ({"leader": {"profile": {"kind": "csv", "file": "nowhere/p.csv"}}},
                         "leader.profile.file", "no such file"),
    # [[topology.schedule]]
    "schedule not increasing": ({"topology": {"schedule": [
        {"time": 20.0, "kind": "predecessor"}, {"time": 20.0, "kind": "complete"}]}},
        "topology.schedule[1].time", "increase strictly"),
    "schedule decreasing": ({"topology": {"schedule": [
        {"time": 20.0, "kind": "predecessor"}, {"time": 10.0, "kind": "complete"}]}},
        "topology.schedule[1].time", "> the previous"),
    "schedule at zero": ({"topology": {"schedule": [{"time": 0.0, "kind": "predecessor"}]}},
                         "topology.schedule[0].time", "> 0"),
    "schedule after the end": ({"topology": {"schedule": [{"time": 60.0, "kind": "predecessor"}]}},
                               "topology.schedule[0].time", "< duration"),
    "schedule without time": ({"topology": {"schedule": [{"kind": "predecessor"}]}},
                              "topology.schedule[0].time", "is required"),
    "schedule unknown kind": ({"topology": {"schedule": [{"time": 5.0, "kind": "ring"}]}},
                              "topology.schedule[0].kind", "must be one of"),
    "schedule unreachable": ({"topology": {"schedule": [{
        "time": 5.0, "kind": "matrix", "adjacency": [[0, 0], [0, 0]], "pinning": [1, 0]}]}},
        "topology.schedule[0].adjacency", "no directed path"),
    "schedule matrix size": ({"topology": {"schedule": [{
        "time": 5.0, "kind": "matrix", "adjacency": [[0]], "pinning": [1, 1]}]}},
        "topology.schedule[0].adjacency", "2×2"),
    "schedule not a list": ({"topology": {"schedule": {"time": 5.0}}}, "topology.schedule",
                            "list of tables"),
    "schedule entry not a table": ({"topology": {"schedule": [5.0]}}, "topology.schedule[0]",
                                   "must be a table"),
    "schedule unknown key": ({"topology": {"schedule": [{"time": 5.0, "kind": "complete",
                                                         "weight": 2}]}},
                             "topology.schedule[0].weight", "unknown key"),
    # [topology.failures]
    "negative failure rate": ({"topology": {"failures": {"rate": -0.1}}},
                              "topology.failures.rate", ">= 0"),
    "failure rate missing": ({"topology": {"failures": {"mean_duration": 2.0}}},
                             "topology.failures.rate", "is required"),
    "zero outage": ({"topology": {"failures": {"rate": 0.1, "mean_duration": 0.0}}},
                    "topology.failures.mean_duration", "> 0"),
    "negative failure seed": ({"topology": {"failures": {"rate": 0.1, "seed": -1}}},
                              "topology.failures.seed", ">= 0"),
    "fractional failure seed": ({"topology": {"failures": {"rate": 0.1, "seed": 1.5}}},
                                "topology.failures.seed", "integer"),
    "unknown failure key": ({"topology": {"failures": {"rate": 0.1, "links": [1]}}},
                            "topology.failures.links", "unknown key"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_value_names_the_key(case: str) -> None:
    patch, key, reason = BAD[case]
    with pytest.raises(ScenarioError) as info:
        _scenario(patch)
    assert info.value.key == key, str(info.value)
    assert info.value.source == "t.toml"
    assert reason in info.value.reason, str(info.value)
    assert "\n" not in str(info.value)


CLI_BAD = {
    "negative period": ("[communication]\nperiod = -0.1", "communication.period: must be > 0"),
    "p above 1": ("[communication]\nloss = { kind = \"bernoulli\", p = 1.2 }",
                  "communication.loss.p: must be < 1"),
    "unknown loss kind": ("[communication]\nloss = { kind = \"burst\" }",
                          "communication.loss.kind: must be one of"),
    "sensors alone": ("[sensors]\nposition_noise = 0.1",
                      "sensors.position_noise: needs [communication]"),
    "schedule order": ("[[topology.schedule]]\ntime = 0.8\nkind = \"predecessor\"\n"
                       "[[topology.schedule]]\ntime = 0.5\nkind = \"complete\"",
                       "topology.schedule[1].time: must be > the previous"),
    "profile with jerk": ("[leader]\njerk_times = [0.5]\njerk_values = [1.0]\n"
                          "[leader.profile]\nkind = \"step\"\ntime = 0.5\nspeed = 22.0",
                          "leader.profile: cannot be combined"),
    "actuator lag": ("[actuator]\nlag = -1.0", "actuator.lag: must be >= 0"),
}


@pytest.mark.parametrize("case", sorted(CLI_BAD))
def test_cli_bad_new_key_one_line_exit_2(case: str, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    body, expected = CLI_BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\nduration = 1.0\n[followers]\npositions = [50.0, 30.0]\n'
                    + body + "\n")
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and expected in err
    assert not out.exists()


# ----------------------------------------------------------------------------- csv profiles

CSV_SCENARIO = """
name = "csv"
duration = 30.0
[leader]
speed = 20.0
[leader.profile]
kind = "csv"
file = "profile.csv"
[followers]
count = 2
"""


def test_csv_profile_read_relative_to_the_scenario(tmp_path: Path) -> None:
    (tmp_path / "profile.csv").write_text("time,speed\n0,20\n10,20\n10,25\n\n20, 15\n")
    path = tmp_path / "s.toml"
    path.write_text(CSV_SCENARIO)
    sc = load_scenario(path)
    profile = sc.leader.profile
    assert profile is not None and profile.kind == "csv"
    assert profile.params == (("file", "profile.csv"), ("times", (0.0, 10.0, 10.0, 20.0)),
                              ("speeds", (20.0, 20.0, 25.0, 15.0)))
    # self-contained: the mapping carries the table, the file is not needed any more
    data = sc.to_dict()
    (tmp_path / "profile.csv").unlink()
    assert from_mapping(data) == sc
    assert sc.replace(**{"leader.profile.speed_gain": 2.0}).leader.profile.params == profile.params  # type: ignore[union-attr]
    # a new file is read anew, relative to the scenario file
    (tmp_path / "other.csv").write_text("time,speed\n0,20\n5,10\n")
    other = sc.replace(**{"leader.profile.file": "other.csv"})
    assert other.leader.profile is not None
    assert other.leader.profile.param("times") == (0.0, 5.0)
    assert other.leader.profile.param("speeds") == (20.0, 10.0)
    ref = other.leader.profile.reference(20.0)
    assert ref(2.5) == pytest.approx((15.0, -2.0))
    # from_mapping with an explicit base directory
    raw = {"leader": {"profile": {"kind": "csv", "file": "other.csv"}}, "followers": {"count": 1}}
    assert from_mapping(raw, base_dir=tmp_path).leader.profile == other.leader.profile


@pytest.mark.parametrize("text, reason", [
    ("t,v\n0,20\n", "header must be 'time,speed'"),
    ("time,speed,accel\n0,20,0\n", "header must be 'time,speed'"),
    ("time,speed\n0,20\n5,fast\n", "line 3: 'fast' is not a number"),
    ("time,speed\n0,20\n5,nan\n", "not finite"),
    ("time,speed\n0,20\n10,25\n5,25\n", "line 4: time 5.0 is before the previous 10.0"),
    ("time,speed\n0,20\n5,-1\n", "speed -1.0 must be >= 0"),
    ("time,speed\n0,20\n5\n", "expected 2 columns"),
    ("time,speed\n0,20\n5,20\n5,25\n5,30\n", "three equal"),
    ("time,speed\n", "at least one entry"),
    ("", "is empty"),
])
def test_csv_profile_errors(text: str, reason: str, tmp_path: Path) -> None:
    (tmp_path / "profile.csv").write_text(text)
    path = tmp_path / "s.toml"
    path.write_text(CSV_SCENARIO)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.key == "leader.profile.file" and info.value.source == str(path)
    assert reason in info.value.reason, info.value.reason


def test_csv_profile_missing_file_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "s.toml"
    path.write_text(CSV_SCENARIO)
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "leader.profile.file: no such file" in err and "profile.csv" in err


# ----------------------------------------------------------------------------- reference speeds

def _ref(kind: str, v0: float = 20.0, **params: Any) -> ReferenceSpeed:
    profile = _scenario({"leader": {"speed": v0, "profile": {"kind": kind, **params}}}).leader.profile
    assert profile is not None
    return profile.reference(v0)


def test_reference_step() -> None:
    ref = _ref("step", time=10.0, speed=25.0)
    assert ref(0.0) == (20.0, 0.0) and ref(9.999) == (20.0, 0.0)
    assert ref(10.0) == (25.0, 0.0) and ref(50.0) == (25.0, 0.0)  # right-continuous
    assert ref.corners == (10.0,)


def test_reference_ramp() -> None:
    ref = _ref("ramp", start=5.0, end=15.0, speed=30.0)
    assert ref(4.0) == (20.0, 0.0)
    assert ref(10.0) == pytest.approx((25.0, 1.0))
    assert ref(14.0) == pytest.approx((29.0, 1.0))
    assert ref(15.0) == (30.0, 0.0) and ref(40.0) == (30.0, 0.0)
    assert ref.corners == (5.0, 15.0)


def test_reference_braking() -> None:
    ref = _ref("braking", v0=25.0, time=10.0, deceleration=8.0)
    assert ref.times == (10.0, 13.125)  # 25 m/s / 8 m/s² = 3.125 s
    assert ref(9.0) == (25.0, 0.0)
    assert ref(10.0) == pytest.approx((25.0, -8.0))
    assert ref(11.0) == pytest.approx((17.0, -8.0))
    assert ref(13.0) == pytest.approx((1.0, -8.0))
    assert ref(13.125) == (0.0, 0.0) and ref(30.0) == (0.0, 0.0)
    partial = _ref("braking", v0=25.0, time=2.0, deceleration=4.0, speed=5.0)
    assert partial.times == (2.0, 7.0)  # (25 - 5) / 4 = 5 s
    assert partial(4.5) == pytest.approx((15.0, -4.0))
    assert partial(8.0) == (5.0, 0.0)


def test_reference_sine() -> None:
    ref = _ref("sine", amplitude=3.0, omega=0.5, start=5.0)
    assert ref(4.0) == (20.0, 0.0)
    assert ref(5.0) == pytest.approx((20.0, 1.5))  # A ω = 1.5 m/s²
    assert ref(5.0 + math.pi) == pytest.approx((23.0, 0.0), abs=1e-12)
    assert ref(5.0 + 2 * math.pi) == pytest.approx((20.0, -1.5))
    assert ref(5.0 + 3 * math.pi) == pytest.approx((17.0, 0.0), abs=1e-12)
    assert ref.corners == (0.0, 5.0)
    assert _ref("sine", amplitude=1.0, omega=2.0)(0.25) == pytest.approx(
        (20.0 + math.sin(0.5), 2.0 * math.cos(0.5)))


def test_reference_table() -> None:
    ref = _ref("table", times=[0.0, 10.0, 10.0, 20.0], speeds=[20.0, 20.0, 25.0, 15.0])
    assert ref(-1.0) == (20.0, 0.0)
    assert ref(5.0) == (20.0, 0.0)
    assert ref(10.0) == pytest.approx((25.0, -1.0))  # the step, then down at 1 m/s²
    assert ref(15.0) == pytest.approx((20.0, -1.0))
    assert ref(20.0) == (15.0, 0.0) and ref(99.0) == (15.0, 0.0)
    assert ref.corners == (0.0, 10.0, 20.0)
    single = ReferenceSpeed((3.0,), (12.0,))
    assert single(0.0) == (12.0, 0.0) and single(5.0) == (12.0, 0.0)
