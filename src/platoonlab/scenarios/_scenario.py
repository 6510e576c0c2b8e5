"""Scenarios: the validated, immutable description of one platoon experiment.

A scenario is read from a TOML file (format in ``docs/scenarios.md``) or built in Python. Every
value is checked when it is read; a bad one raises :class:`~platoonlab.errors.ScenarioError`
naming the file, the dotted key and the reason. Units are SI throughout.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from platoonlab.delays import (
    ConstantDelay,
    Delay,
    RandomDelay,
    SawtoothDelay,
    SineDelay,
    TableDelay,
)
from platoonlab.errors import PlatoonlabInputError
from platoonlab.scenarios._reader import Reader
from platoonlab.topology import TOPOLOGY_KINDS, Topology, build, from_matrix
from platoonlab.vehicles import EngineTimeConstant, VehicleParameters

_VEHICLE_KEYS = ("mass", "frontal_area", "drag_coefficient", "air_density", "mechanical_drag",
                 "length", "grade", "wind_speed")


def _read_vehicle(r: Reader, base: VehicleParameters) -> VehicleParameters:
    """Vehicle parameters from table ``r`` on top of ``base`` (each key optional)."""
    values: dict[str, Any] = {}
    bounds: dict[str, dict[str, Any]] = {"mass": {"positive": True}, "length": {"positive": True},
              "frontal_area": {"minimum": 0.0}, "drag_coefficient": {"minimum": 0.0},
              "air_density": {"minimum": 0.0}, "mechanical_drag": {"minimum": 0.0},
              "grade": {"minimum": -0.5, "maximum": 0.5}, "wind_speed": {}}
    for key in _VEHICLE_KEYS:
        values[key] = r.number(key, getattr(base, key), **bounds[key])
    mu = base.engine_time_constant
    if r.has("engine_time_constant"):
        raw = r.data["engine_time_constant"]
        if isinstance(raw, dict):
            sub = r.table("engine_time_constant")
            speeds = sub.numbers("speeds", minimum=0.0)
            vals = sub.numbers("values", length=len(speeds))
            sub.finish()
            try:
                mu = EngineTimeConstant(speeds, vals)
            except PlatoonlabInputError as exc:
                raise sub.error("values", str(exc).split(": ", 1)[-1]) from None
        else:
            mu = EngineTimeConstant.constant(r.number("engine_time_constant", positive=True))
    return VehicleParameters(engine_time_constant=mu, **values)


def _vehicle_to_dict(p: VehicleParameters) -> dict[str, Any]:
    out: dict[str, Any] = {key: getattr(p, key) for key in _VEHICLE_KEYS}
    mu = p.engine_time_constant
    out["engine_time_constant"] = (mu.values[0] if len(mu.values) == 1 else
                                   {"speeds": list(mu.speeds), "values": list(mu.values)})
    return out


@dataclass(frozen=True)
class LeaderSpec:
    """The leader: initial position (m), speed (m/s), acceleration (m/s²) and jerk profile.

    ``jerk_times`` (s) / ``jerk_values`` (m/s³): piecewise-constant jerk of the leader, zero
    before the first time (the seed's leader drives at constant speed: no entries).
    """

    position: float = 70.0
    speed: float = 20.0
    acceleration: float = 0.0
    jerk_times: tuple[float, ...] = ()
    jerk_values: tuple[float, ...] = ()


@dataclass(frozen=True)
class FollowersSpec:
    """Initial states of followers 1..n (follower 1 nearest the leader) and their vehicles."""

    positions: tuple[float, ...]
    speeds: tuple[float, ...]
    accelerations: tuple[float, ...]
    vehicles: tuple[VehicleParameters, ...]

    @property
    def count(self) -> int:
        """Number of followers n."""
        return len(self.positions)


@dataclass(frozen=True)
class TopologySpec:
    """Which communication topology (a builder name, or an explicit matrix)."""

    kind: str = "complete"
    adjacency: tuple[tuple[float, ...], ...] | None = None
    pinning: tuple[float, ...] | None = None

    def build(self, n: int) -> Topology:
        """The :class:`~platoonlab.topology.Topology` for ``n`` followers."""
        if self.kind == "matrix":
            assert self.adjacency is not None and self.pinning is not None
            return from_matrix(self.adjacency, self.pinning)
        return build(self.kind, n)


@dataclass(frozen=True)
class ControllerSpec:
    """The consensus controller of eq. (13)/(14).

    Gains on position (1/s³ per m), speed and acceleration errors; the seed uses 1, 1, β.
    """

    kind: str = "consensus"
    position_gain: float = 1.0
    speed_gain: float = 1.0
    acceleration_gain: float = 1.5

    @property
    def beta(self) -> float:
        """The seed's β (the acceleration gain)."""
        return self.acceleration_gain


@dataclass(frozen=True)
class DelaySpec:
    """The communication delay and which states it affects.

    ``states = "all"``: every state in eq. (13) is delayed, the vehicle's own included (the
    seed). ``states = "received"``: own states are measured instantly; only received ones are late.
    """

    kind: str = "constant"
    params: tuple[tuple[str, Any], ...] = (("value", 0.0),)
    states: str = "all"

    def param(self, name: str) -> Any:
        """A parameter of the delay form."""
        return dict(self.params)[name]

    def build(self, duration: float, seed: int = 0) -> Delay:
        """The :class:`~platoonlab.delays.Delay` object (``seed``: default of random forms)."""
        p = dict(self.params)
        if self.kind == "constant":
            return ConstantDelay(p["value"])
        if self.kind == "sine":
            return SineDelay(p["amplitude"], p["omega"])
        if self.kind == "sawtooth":
            return SawtoothDelay(p["amplitude"], p["period"])
        if self.kind == "random":
            own = p["seed"]
            return RandomDelay(p["low"], p["high"], p["interval"], duration,
                               int(seed if own is None else own))
        return TableDelay(np.asarray(p["times"]), np.asarray(p["values"]), p["interpolation"])


@dataclass(frozen=True)
class SolverSpec:
    """Integration settings.

    ``rtol``/``atol``: tolerances of the error control (positions weighed relative to the
    leader, in m); ``max_step`` s; ``output_step`` s between stored samples; ``method``
    ``"dopri5"`` (compiled, default) or ``"reference"`` (slow readable RK4, fixed step
    ``reference_step`` s).
    """

    method: str = "dopri5"
    rtol: float = 1e-9
    atol: float = 1e-9
    max_step: float = 0.5
    initial_step: float = 1e-3
    output_step: float = 0.01
    reference_step: float = 1e-3


@dataclass(frozen=True)
class Scenario:
    """A complete, validated platoon experiment. Immutable; use :meth:`replace` to change it.

    Attributes
    ----------
    name : str
    duration : float
        Simulated time, s.
    vehicle : VehicleParameters
        Defaults for every vehicle (the leader's parameters).
    leader, followers, spacing_gap, topology, controller, delay, solver
        See the spec classes.
    spacing_gap : float
        R, the desired bumper-to-bumper gap, m.
    leader_history : str
        ``"hold"`` (position held at x_L(0) before t = 0) or ``"extrapolate"`` (x_L(0) + v_L θ).
    nominal : VehicleParameters or None
        Parameters the feedback linearisation believes (``None``: the true ones).
    stop_on_collision : bool
        Stop at the first collision instead of recording it and going on.
    settling_tolerance : float
        |spacing error| below which the platoon counts as settled, m.
    seed : int
        Default seed of every random element (a random delay without its own ``seed``).
    source : str
        File it came from (``"<builtin:name>"`` for built-ins).
    """

    name: str
    duration: float
    vehicle: VehicleParameters
    leader: LeaderSpec
    followers: FollowersSpec
    spacing_gap: float
    topology: TopologySpec
    controller: ControllerSpec
    delay: DelaySpec
    solver: SolverSpec = field(default_factory=SolverSpec)
    leader_history: str = "hold"
    nominal: VehicleParameters | None = None
    stop_on_collision: bool = False
    settling_tolerance: float = 0.1
    seed: int = 0
    source: str = "<scenario>"

    @property
    def n_followers(self) -> int:
        """Number of followers."""
        return self.followers.count

    def build_topology(self) -> Topology:
        """The communication topology."""
        return self.topology.build(self.n_followers)

    def build_delay(self) -> Delay:
        """The delay τ(t)."""
        return self.delay.build(self.duration, self.seed)

    def replace(self, **changes: Any) -> Scenario:
        """A validated copy with fields or dotted keys changed.

        ``scenario.replace(duration=10.0)`` changes a field; dotted keys as in the TOML file go
        through the same validation as a file: ``scenario.replace(**{"controller.beta": 2.0})``.
        """
        dotted = {k: v for k, v in changes.items() if "." in k}
        plain = {k: v for k, v in changes.items() if "." not in k}
        scenario = replace(self, **plain) if plain else self
        if dotted:
            data = scenario.to_dict()
            # a new kind of delay or topology discards the old kind's parameters
            for table in ("delay", "topology"):
                new_kind = dotted.get(f"{table}.kind")
                if new_kind is not None and new_kind != data[table]["kind"]:
                    kept = {"states": data[table]["states"]} if table == "delay" else {}
                    data[table] = {"kind": new_kind, **kept}
            for key, value in dotted.items():
                set_dotted(data, key, value)
            # a new platoon size discards per-follower lists that were not given anew
            if "followers.count" in dotted or "followers.positions" in dotted:
                for name in ("speeds", "accelerations", "vehicle"):
                    if f"followers.{name}" not in dotted:
                        data["followers"].pop(name, None)
                if "followers.positions" not in dotted:
                    data["followers"].pop("positions", None)
            scenario = from_mapping(data, source=self.source)
        return scenario

    def to_dict(self) -> dict[str, Any]:
        """The scenario as resolved (every default filled in), TOML-shaped."""
        delay: dict[str, Any] = {"kind": self.delay.kind, "states": self.delay.states}
        for name, value in self.delay.params:
            if value is not None:
                delay[name] = list(value) if isinstance(value, tuple) else value
        topology: dict[str, Any] = {"kind": self.topology.kind}
        if self.topology.kind == "matrix":
            topology["adjacency"] = [list(r) for r in self.topology.adjacency or ()]
            topology["pinning"] = list(self.topology.pinning or ())
        base = self.vehicle
        overrides = []
        for p in self.followers.vehicles:
            diff = {k: v for k, v in _vehicle_to_dict(p).items()
                    if v != _vehicle_to_dict(base)[k]}
            overrides.append(diff)
        followers: dict[str, Any] = {
            "positions": list(self.followers.positions),
            "speeds": list(self.followers.speeds),
            "accelerations": list(self.followers.accelerations),
        }
        if any(overrides):
            followers["vehicle"] = overrides
        out: dict[str, Any] = {
            "name": self.name,
            "duration": self.duration,
            "vehicle": _vehicle_to_dict(base),
            "leader": {
                "position": self.leader.position, "speed": self.leader.speed,
                "acceleration": self.leader.acceleration,
                "jerk_times": list(self.leader.jerk_times),
                "jerk_values": list(self.leader.jerk_values),
            },
            "followers": followers,
            "spacing": {"gap": self.spacing_gap},
            "topology": topology,
            "controller": {
                "kind": self.controller.kind, "beta": self.controller.acceleration_gain,
                "position_gain": self.controller.position_gain,
                "speed_gain": self.controller.speed_gain,
            },
            "delay": delay,
            "history": {"leader": self.leader_history},
            "solver": {
                "method": self.solver.method, "rtol": self.solver.rtol, "atol": self.solver.atol,
                "max_step": self.solver.max_step, "initial_step": self.solver.initial_step,
                "output_step": self.solver.output_step,
                "reference_step": self.solver.reference_step,
            },
            "metrics": {"settling_tolerance": self.settling_tolerance},
            "stop_on_collision": self.stop_on_collision,
            "seed": self.seed,
        }
        if self.nominal is not None:
            out["nominal"] = _vehicle_to_dict(self.nominal)
        return out


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``data["a"]["b"] = value`` for ``key = "a.b"`` (creating tables)."""
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        nxt = node.get(part)
        if not isinstance(nxt, dict):
            nxt = {}
            node[part] = nxt
        node = nxt
    node[parts[-1]] = value


_DELAY_PARAMS: dict[str, tuple[str, ...]] = {
    "constant": ("value",),
    "sine": ("amplitude", "omega"),
    "sawtooth": ("amplitude", "period"),
    "random": ("low", "high", "interval", "seed"),
    "table": ("times", "values", "interpolation"),
}


def _read_delay(r: Reader, duration: float) -> DelaySpec:
    kind = r.string("kind", "constant", choices=_DELAY_PARAMS)
    states = r.string("states", "all", choices=("all", "received"))
    params: dict[str, Any] = {}
    if kind == "constant":
        params["value"] = r.number("value", 0.0, minimum=0.0)
    elif kind == "sine":
        params["amplitude"] = r.number("amplitude", minimum=0.0)
        params["omega"] = r.number("omega", 1.0, positive=True)
        if params["amplitude"] * params["omega"] >= 1:
            raise r.error("amplitude", "amplitude·omega (the rate bound of τ) must be < 1")
    elif kind == "sawtooth":
        params["amplitude"] = r.number("amplitude", minimum=0.0)
        params["period"] = r.number("period", positive=True)
        if params["amplitude"] >= params["period"]:
            raise r.error("amplitude", "must be < period (τ̇ = amplitude/period < 1)")
    elif kind == "random":
        params["low"] = r.number("low", 0.0, minimum=0.0)
        params["high"] = r.number("high", minimum=params["low"])
        params["interval"] = r.number("interval", positive=True)
        # absent: the scenario's top-level seed is used
        params["seed"] = r.integer("seed", minimum=0) if r.has("seed") else None
    else:
        times = r.numbers("times")
        params["times"] = times
        params["values"] = r.numbers("values", length=len(times), minimum=0.0)
        params["interpolation"] = r.string("interpolation", "linear", choices=("linear", "step"))
    spec = DelaySpec(kind, tuple(params.items()), states)
    try:
        spec.build(duration)
    except PlatoonlabInputError as exc:
        raise r.error("kind", str(exc).split(": ", 1)[-1]) from None
    r.finish()
    return spec


def from_mapping(data: Any, source: str = "<scenario>") -> Scenario:
    """Validate a parsed scenario (TOML-shaped mapping) and build the :class:`Scenario`.

    Raises
    ------
    ScenarioError
        Naming ``source``, the dotted key and the reason, on the first bad value.
    """
    data = copy.deepcopy(data)
    top = Reader(source, data)
    name = top.string("name", "scenario")
    duration = top.number("duration", 60.0, positive=True)
    vr = top.table("vehicle")
    vehicle = _read_vehicle(vr, VehicleParameters())
    vr.finish()

    lr = top.table("leader")
    leader = LeaderSpec(
        position=lr.number("position", 70.0),
        speed=lr.number("speed", 20.0),
        acceleration=lr.number("acceleration", 0.0),
        jerk_times=lr.numbers("jerk_times", []),
        jerk_values=lr.numbers("jerk_values", []),
    )
    if len(leader.jerk_times) != len(leader.jerk_values):
        raise lr.error("jerk_values", "must have as many entries as jerk_times")
    if any(b <= a for a, b in zip(leader.jerk_times, leader.jerk_times[1:], strict=False)):
        raise lr.error("jerk_times", "must increase strictly")
    lr.finish()

    sr = top.table("spacing")
    gap = sr.number("gap", 20.0, minimum=0.0)
    sr.finish()

    fr = top.table("followers", required=True)
    count = fr.integer("count", 0, minimum=0) if fr.has("count") else None
    if fr.has("positions"):
        positions = fr.numbers("positions")
        if count is not None and count != len(positions):
            raise fr.error("count", f"is {count} but positions has {len(positions)} entries")
    elif count:
        # followers in their slots behind the leader (equal lengths)
        positions = tuple(leader.position - i * (gap + vehicle.length)
                          for i in range(1, count + 1))
    else:
        raise fr.error("positions", "is required (or give count)")
    n = len(positions)
    if n == 0:
        raise fr.error("positions", "needs at least one follower")
    speeds = fr.numbers("speeds", [0.0] * n, length=n)
    accelerations = fr.numbers("accelerations", [0.0] * n, length=n)
    overrides = fr.raw("vehicle", [])
    if not isinstance(overrides, list) or len(overrides) not in (0, n):
        raise fr.error("vehicle", f"must be a list of {n} tables (one per follower) or absent")
    vehicles = []
    for idx in range(n):
        if overrides:
            vr_i = Reader(source, overrides[idx], fr.key(f"vehicle[{idx}]"))
            vehicles.append(_read_vehicle(vr_i, vehicle))
            vr_i.finish()
        else:
            vehicles.append(vehicle)
    fr.finish()
    followers = FollowersSpec(positions, speeds, accelerations, tuple(vehicles))

    tr = top.table("topology")
    kind = tr.string("kind", "complete", choices=TOPOLOGY_KINDS)
    topology = TopologySpec(kind)
    if kind == "matrix":
        adjacency = tr.matrix("adjacency")
        pinning = tr.numbers("pinning", length=n, minimum=0.0)
        if len(adjacency) != n or any(len(row) != n for row in adjacency):
            raise tr.error("adjacency", f"must be {n}×{n} for {n} followers")
        topology = TopologySpec(kind, adjacency, pinning)
    tr.finish()
    try:
        topology.build(n)
    except PlatoonlabInputError as exc:
        raise tr.error("kind" if kind != "matrix" else "adjacency",
                       str(exc).split(": ", 1)[-1]) from None

    cr = top.table("controller")
    ckind = cr.string("kind", "consensus", choices=("consensus",))
    beta = cr.number("beta", 1.5, positive=True)
    controller = ControllerSpec(
        kind=ckind,
        position_gain=cr.number("position_gain", 1.0, positive=True),
        speed_gain=cr.number("speed_gain", 1.0, positive=True),
        acceleration_gain=beta,
    )
    cr.finish()

    delay = _read_delay(top.table("delay"), duration)

    hr = top.table("history")
    leader_history = hr.string("leader", "hold", choices=("hold", "extrapolate"))
    hr.finish()

    so = top.table("solver")
    defaults = SolverSpec()
    solver = SolverSpec(
        method=so.string("method", defaults.method, choices=("dopri5", "reference")),
        rtol=so.number("rtol", defaults.rtol, positive=True, below=1.0),
        atol=so.number("atol", defaults.atol, positive=True),
        max_step=so.number("max_step", defaults.max_step, positive=True),
        initial_step=so.number("initial_step", defaults.initial_step, positive=True),
        output_step=so.number("output_step", defaults.output_step, positive=True),
        reference_step=so.number("reference_step", defaults.reference_step, positive=True),
    )
    if solver.output_step > duration:
        raise so.error("output_step", f"must be <= duration ({duration} s)")
    so.finish()

    mr = top.table("metrics")
    settling = mr.number("settling_tolerance", 0.1, positive=True)
    mr.finish()

    nominal = None
    if top.has("nominal"):
        nr = top.table("nominal")
        nominal = _read_vehicle(nr, vehicle)
        nr.finish()
    stop = top.boolean("stop_on_collision", False)
    seed = top.integer("seed", 0, minimum=0)
    top.finish()

    return Scenario(
        name=name, duration=duration, vehicle=vehicle, leader=leader, followers=followers,
        spacing_gap=gap, topology=topology, controller=controller, delay=delay, solver=solver,
        leader_history=leader_history, nominal=nominal, stop_on_collision=stop,
        settling_tolerance=settling, seed=seed, source=source,
    )

