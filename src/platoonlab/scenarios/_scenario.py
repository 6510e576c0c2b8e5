"""Scenarios: the validated, immutable description of one platoon experiment.

A scenario is read from a TOML file (format in ``docs/scenarios.md``) or built in Python. Every
value is checked when it is read; a bad one raises :class:`~platoonlab.errors.ScenarioError`
naming the file, the dotted key and the reason. Units are SI throughout.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from pathlib import Path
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
from platoonlab.scenarios._extensions import (
    ActuatorSpec,
    CommunicationSpec,
    LinkFailureSpec,
    ScheduledTopology,
    SensorSpec,
    SpeedProfileSpec,
)
from platoonlab.scenarios._read_extensions import (
    actuator_to_dict,
    base_dir_of,
    check_topology,
    communication_to_dict,
    failures_to_dict,
    prepare_replace,
    profile_to_dict,
    read_actuator,
    read_communication,
    read_failures,
    read_profile,
    read_schedule,
    read_sensors,
    read_spacing,
    read_topology_choice,
    schedule_to_dict,
    sensors_to_dict,
    spacing_to_dict,
)
from platoonlab.scenarios._reader import Reader
from platoonlab.topology import Topology, build, from_matrix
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
    profile: SpeedProfileSpec | None = None
    """A speed manoeuvre the leader tracks instead of the jerk profile (``[leader.profile]``)."""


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
    schedule: tuple[ScheduledTopology, ...] = ()
    """Switches to other topologies at given times (``[[topology.schedule]]``)."""
    failures: LinkFailureSpec | None = None
    """Random link failures (``[topology.failures]``)."""

    def build(self, n: int) -> Topology:
        """The :class:`~platoonlab.topology.Topology` for ``n`` followers (the one at t = 0)."""
        return _build_topology(self.kind, self.adjacency, self.pinning, n)

    def timeline(self, n: int) -> tuple[tuple[float, Topology], ...]:
        """The scheduled topologies as (start time s, topology), the first at t = 0.

        Random link failures (``failures``) are not included: they are drawn per run.
        """
        out = [(0.0, self.build(n))]
        for entry in self.schedule:
            out.append((entry.time, _build_topology(entry.kind, entry.adjacency,
                                                    entry.pinning, n)))
        return tuple(out)


def _build_topology(kind: str, adjacency: tuple[tuple[float, ...], ...] | None,
                    pinning: tuple[float, ...] | None, n: int) -> Topology:
    if kind == "matrix":
        assert adjacency is not None and pinning is not None
        return from_matrix(adjacency, pinning)
    return build(kind, n)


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
    ``"dopri5"`` (compiled, default: the linear closed loop's kernel when the feedback
    linearisation is exact, otherwise the nonlinear model's), ``"dopri5-nonlinear"`` (the
    nonlinear model's kernel always) or ``"reference"`` (slow readable RK4, fixed step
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
        File it came from (``"<builtin:name>"`` for built-ins). Not part of the comparison:
        two scenarios with equal contents are equal wherever they were read from.
    spacing_headway : float
        h of the constant-time-headway policy, s: desired gap R + h v_i (``0``: the seed's
        constant spacing).
    actuator : ActuatorSpec
        Limits and lag of the actuators (default: ideal, as in the seed).
    communication : CommunicationSpec or None
        Sampled, lossy communication; ``None``: the seed's continuous delayed states.
    sensors : SensorSpec
        Measurement noise on transmitted states.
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
    source: str = field(default="<scenario>", compare=False)
    spacing_headway: float = 0.0
    actuator: ActuatorSpec = field(default_factory=ActuatorSpec)
    communication: CommunicationSpec | None = None
    sensors: SensorSpec = field(default_factory=SensorSpec)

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

        A new ``delay.kind``, ``topology.kind``, ``leader.profile.kind`` or
        ``communication.loss.kind`` discards the old kind's parameters; a new
        ``followers.count`` discards the per-follower lists not given anew; a key of a table
        the scenario lacks (``communication.period``) creates the table with its defaults;
        ``spacing.headway`` alone also sets ``spacing.policy`` (time-headway for h > 0).

        Parameters
        ----------
        **changes
            Field names or dotted keys and their new values.

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            If a changed value is invalid (naming the dotted key).
        """
        dotted = {k: v for k, v in changes.items() if "." in k}
        plain = {k: v for k, v in changes.items() if "." not in k}
        scenario = replace(self, **plain) if plain else self
        if dotted:
            data = scenario.to_dict()
            # a new kind (delay, topology, profile, loss) discards the old kind's parameters
            prepare_replace(data, dotted)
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
        """The scenario as resolved, TOML-shaped: ``from_mapping(s.to_dict()) == s``.

        Every table of the seed's format is written with its defaults filled in; the tables
        beyond the seed (``[actuator]``, ``[communication]``, ``[sensors]``,
        ``[leader.profile]``, ``topology.schedule``/``failures``, the time-headway policy)
        only when they differ from their defaults, so a seed scenario's mapping is unchanged.

        Returns
        -------
        dict
            Plain data (floats, strings, lists, tables), with no infinities.
        """
        delay: dict[str, Any] = {"kind": self.delay.kind, "states": self.delay.states}
        for name, value in self.delay.params:
            if value is not None:
                delay[name] = list(value) if isinstance(value, tuple) else value
        topology: dict[str, Any] = {"kind": self.topology.kind}
        if self.topology.kind == "matrix":
            topology["adjacency"] = [list(r) for r in self.topology.adjacency or ()]
            topology["pinning"] = list(self.topology.pinning or ())
        if self.topology.schedule:
            topology["schedule"] = schedule_to_dict(self.topology.schedule)
        if self.topology.failures is not None:
            topology["failures"] = failures_to_dict(self.topology.failures)
        leader: dict[str, Any] = {
            "position": self.leader.position, "speed": self.leader.speed,
            "acceleration": self.leader.acceleration,
            "jerk_times": list(self.leader.jerk_times),
            "jerk_values": list(self.leader.jerk_values),
        }
        if self.leader.profile is not None:
            leader["profile"] = profile_to_dict(self.leader.profile)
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
            "leader": leader,
            "followers": followers,
            "spacing": spacing_to_dict(self.spacing_gap, self.spacing_headway),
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
        actuator = actuator_to_dict(self.actuator)
        if actuator is not None:
            out["actuator"] = actuator
        if self.communication is not None:
            out["communication"] = communication_to_dict(self.communication)
        sensors = sensors_to_dict(self.sensors)
        if sensors is not None:
            out["sensors"] = sensors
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


def from_mapping(data: Any, source: str = "<scenario>",
                 base_dir: str | Path | None = None) -> Scenario:
    """Validate a parsed scenario (TOML-shaped mapping) and build the :class:`Scenario`.

    Parameters
    ----------
    data : Mapping
        The parsed TOML (format in ``docs/scenarios.md``); not modified.
    source : str
        Name of the file it came from, for messages (and :attr:`Scenario.source`).
    base_dir : str or Path, optional
        Directory that relative file names (``leader.profile.file``) refer to; default the
        directory of ``source`` if it is a file, else the current directory.

    Returns
    -------
    Scenario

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
    if lr.has("profile"):
        folder = Path(base_dir) if base_dir is not None else base_dir_of(source)
        profile = read_profile(lr.table("profile"), leader.speed, folder)
        if leader.jerk_times:
            raise lr.error("profile", "cannot be combined with a non-empty leader.jerk_times "
                                      "(the leader follows one or the other)")
        leader = replace(leader, profile=profile)
    lr.finish()

    gap, headway = read_spacing(top.table("spacing"))

    fr = top.table("followers", required=True)
    count = fr.integer("count", 0, minimum=0) if fr.has("count") else None
    positions: tuple[float, ...] | None = None
    if fr.has("positions"):
        positions = fr.numbers("positions")
        if count is not None and count != len(positions):
            raise fr.error("count", f"is {count} but positions has {len(positions)} entries")
        n = len(positions)
    elif count:
        n = count
    else:
        raise fr.error("positions", "is required (or give count)")
    if n == 0:
        raise fr.error("positions", "needs at least one follower")
    speeds = fr.numbers("speeds", [0.0] * n, length=n)
    if positions is None:
        # followers in their slots behind the leader (equal lengths): bumper-to-bumper gaps
        # R + h v_i (h = 0: the seed's constant spacing)
        positions = tuple(leader.position - i * (gap + vehicle.length)
                          - headway * sum(speeds[:i]) for i in range(1, n + 1))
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
    kind, adjacency, pinning = read_topology_choice(tr, n)
    schedule = read_schedule(tr, n, duration)
    failures = read_failures(tr.table("failures")) if tr.has("failures") else None
    tr.finish()
    check_topology(tr, kind, adjacency, pinning, n)
    topology = TopologySpec(kind, adjacency, pinning, schedule, failures)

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
        method=so.string("method", defaults.method, choices=("dopri5", "dopri5-nonlinear", "reference")),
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
    actuator = read_actuator(top.table("actuator"))
    communication = (read_communication(top.table("communication"), duration)
                     if top.has("communication") else None)
    sensors = read_sensors(top.table("sensors"), communication)
    stop = top.boolean("stop_on_collision", False)
    seed = top.integer("seed", 0, minimum=0)
    top.finish()

    return Scenario(
        name=name, duration=duration, vehicle=vehicle, leader=leader, followers=followers,
        spacing_gap=gap, topology=topology, controller=controller, delay=delay, solver=solver,
        leader_history=leader_history, nominal=nominal, stop_on_collision=stop,
        settling_tolerance=settling, seed=seed, source=source, spacing_headway=headway,
        actuator=actuator, communication=communication, sensors=sensors,
    )

