"""Scenarios: the validated, immutable description of one platoon experiment.

A scenario is read from a TOML file (format in ``docs/scenarios.md``) or built in Python. Every
value is checked when it is read; a bad one raises :class:`~platoonlab.errors.ScenarioError`
naming the file, the dotted key and the reason. Units are SI throughout. Each table has its
spec, reader and writer in one module of :mod:`platoonlab.scenarios._tables`.
"""

from __future__ import annotations

import copy
import weakref
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from platoonlab.controllers import ClassicController, FallbackSpec, SpacingPolicy
from platoonlab.delays import Delay
from platoonlab.errors import PlatoonlabInputError, ScenarioError
from platoonlab.scenarios import _toml
from platoonlab.scenarios._budget import reading_state
from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables import TABLES, ReadContext
from platoonlab.scenarios._tables.actuator import ActuatorSpec
from platoonlab.scenarios._tables.communication import CommunicationSpec
from platoonlab.scenarios._tables.controller import ControllerSpec
from platoonlab.scenarios._tables.delay import DelaySpec
from platoonlab.scenarios._tables.followers import FollowersSpec
from platoonlab.scenarios._tables.leader import LeaderSpec
from platoonlab.scenarios._tables.metrics import PlausibilityLimits
from platoonlab.scenarios._tables.sensors import SensorSpec
from platoonlab.scenarios._tables.solver import SolverSpec
from platoonlab.scenarios._tables.topology import TopologySpec
from platoonlab.scenarios._tables.traffic import TrafficSpec
from platoonlab.topology import Topology
from platoonlab.vehicles import VehicleParameters


@dataclass(frozen=True)
class Scenario:
    """A complete, validated platoon experiment. Immutable; use :meth:`replace` to change it.

    Attributes
    ----------
    name : str
    duration : float
        Simulated time, s.
    vehicle : VehicleParameters
        Defaults for every vehicle (the leader's parameters); ``[vehicle]``.
    leader, followers, topology, controller, delay, solver
        ``[leader]``, ``[followers]``, ... : see the spec classes.
    spacing_gap : float
        R, the desired bumper-to-bumper gap, m (``spacing.gap``).
    leader_history : str
        ``"hold"`` (position held at x_L(0) before t = 0) or ``"extrapolate"`` (x_L(0) + v_L θ).
    nominal : VehicleParameters or None
        Parameters the feedback linearisation believes (``None``: the true ones).
    stop_on_collision : bool
        Stop at the first collision instead of recording it and going on.
    settling_tolerance : float
        |spacing error| below which the platoon counts as settled, m (``[metrics]``).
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
    plausibility : PlausibilityLimits
        A passenger car's limits of acceleration, deceleration and jerk; a run beyond them
        is flagged (``[metrics] plausible_*``).
    traffic : TrafficSpec
        SUMO-driven traffic around the platoon and cut-ins (``[traffic]``; only
        ``platoonlab sumo`` runs it).
    fallback : FallbackSpec or None
        The law a follower falls back to while its packets are missing (``[controller]
        fallback``); ``None``: none.
    """

    name: str
    duration: float
    vehicle: VehicleParameters
    leader: LeaderSpec
    followers: FollowersSpec
    spacing_gap: float
    topology: TopologySpec
    controller: ControllerSpec | ClassicController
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
    plausibility: PlausibilityLimits = field(default_factory=PlausibilityLimits)
    traffic: TrafficSpec = field(default_factory=TrafficSpec)
    fallback: FallbackSpec | None = None

    @property
    def n_followers(self) -> int:
        """Number of followers."""
        return self.followers.count

    @property
    def spacing_policy(self) -> SpacingPolicy:
        """The desired gap the followers' law regulates to: ``[spacing]`` (R + h v_i) for the
        consensus law and a custom one, the controller's own policy for a classic one (its
        distance parameter defaulting to R)."""
        c = self.controller
        if isinstance(c, ClassicController) and not c.spacing_from_table:
            return c.spacing_policy(self.spacing_gap)
        return c.spacing_policy(self.spacing_gap, self.spacing_headway)  # type: ignore[call-arg]

    @property
    def consensus_controller(self) -> ControllerSpec:
        """The consensus law's gains, for the analyses written for the seed's law.

        Raises
        ------
        ScenarioError
            Naming ``controller.kind`` if the followers run a classic controller.
        """
        c = self.controller
        if isinstance(c, ClassicController):
            raise ScenarioError(self.source, "controller.kind",
                                f"this analysis needs kind = 'consensus', got {c.kind!r}")
        return c

    def build_topology(self) -> Topology:
        """The communication topology (refused, naming ``followers.count``, when its links
        would exceed the memory limit: the complete graph has n² of them; a scenario read
        within :func:`~platoonlab.scenarios._budget.large_platoons` is checked here)."""
        from platoonlab.scenarios._budget import check_platoon_size

        check_platoon_size(self.n_followers, self.source, "followers.count", force=True,
                           kind=self.topology.kind)
        return self.topology.build(self.n_followers)

    def build_delay(self) -> Delay:
        """The delay τ(t) of a run (a random delay drawn for the duration and seed)."""
        return self.delay.build(self.duration, self.seed)

    def replace(self, **changes: Any) -> Scenario:
        """A validated copy with fields or dotted keys changed.

        Keys of the TOML file, plain (``scenario.replace(duration=10.0)``) or dotted
        (``scenario.replace(**{"controller.beta": 2.0})``), and whole tables given as mappings
        (``controller={"kind": "acc", "time_headway": 1.2}``: the table is replaced, as in a
        file), go through the same validation as a file (:func:`with_keys`, as in
        :func:`~platoonlab.scenarios._overrides.apply_overrides`); NumPy scalars and arrays
        are read as the numbers and lists they hold. A field given a typed object
        (``actuator=ActuatorSpec(...)``) is checked by reading the result back as a file.

        A new ``controller.kind``, ``delay.kind``, ``topology.kind``, ``leader.profile.kind`` or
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
            The changed copy, validated like a file.

        Raises
        ------
        ScenarioError
            If a changed value is invalid (naming the dotted key).
        """
        keys = {k: v for k, v in changes.items()
                if "." in k or k in _TOP_LEVEL_KEYS or (k in _TABLE_KEYS and isinstance(v, Mapping))}
        typed = {k: v for k, v in changes.items() if k not in keys}
        scenario = self
        if typed:
            unknown = sorted(set(typed) - {f.name for f in fields(Scenario)} - {"source"})
            if unknown:
                raise ScenarioError(self.source, unknown[0], "is not a key of a scenario file")
            typed = {k: _typed_value(self.source, k, v) for k, v in typed.items()}
            scenario = replace(self, **typed)
            _validate(scenario, sorted(typed)[0])
        if keys:
            scenario = with_keys(scenario, keys)
        return scenario

    def to_dict(self) -> dict[str, Any]:
        """The scenario as resolved, TOML-shaped: ``from_mapping(s.to_dict()) == s``.

        Every table of the seed's format is written with its defaults filled in; the tables
        of the seed's future work (``[actuator]``, ``[communication]``, ``[sensors]``,
        ``[leader.profile]``, ``topology.schedule``/``failures``, the time-headway policy)
        only when they differ from their defaults, so a seed scenario's mapping is unchanged.

        Returns
        -------
        dict
            Plain data (floats, strings, lists, tables), with no infinities.
        """
        out: dict[str, Any] = {"name": self.name, "duration": self.duration,
                               "stop_on_collision": self.stop_on_collision, "seed": self.seed}
        for table in TABLES:
            value = table.write(self)
            if value is not None:
                out[table.key] = value
        return out

    def to_toml(self) -> str:
        """The scenario as the text of a TOML file: ``load_scenario`` of it is equal.

        The file is self-contained: a ``csv`` leader profile carries the table read from its
        file (``times`` and ``speeds`` next to ``file``), so the written file does not need the
        CSV file (the name is kept; a later ``replace(**{"leader.profile.file": ...})`` reads a
        file relative to the new scenario file).

        Returns
        -------
        str
            TOML text of :meth:`to_dict`, with the scenario's name in a first comment line.
        """
        return f"# {' '.join(self.name.split())}\n" + _toml.dumps(self.to_dict())


_TOP_LEVEL_KEYS = ("name", "duration", "seed", "stop_on_collision")
"""Keys of a scenario file outside any table (the other top-level keys are tables)."""
_TABLE_KEYS = frozenset(table.key for table in TABLES)
"""The tables of a scenario file (``[controller]``, ...)."""


def plain(value: Any) -> Any:
    """``value`` as TOML-shaped data: NumPy scalars as Python numbers, arrays and tuples as
    lists, through mappings and lists (``np.int64(5)`` is the integer 5, as in a file)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    return value


def _typed_value(source: str, name: str, value: Any) -> Any:
    """``value`` for the field ``name`` given a typed object in :meth:`Scenario.replace`:
    refused unless it is of the field's type (a number for a float field, NumPy's included)."""
    import typing

    expected = typing.get_type_hints(Scenario)[name]
    value = plain(value) if isinstance(value, np.generic) else value
    if expected is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
    elif isinstance(value, expected):
        return value
    table = f" (or a mapping of the [{name}] table's keys)" if name in _TABLE_KEYS else ""
    wanted = " | ".join(getattr(t, "__name__", str(t)) for t in typing.get_args(expected)
                        ) or getattr(expected, "__name__", str(expected))
    raise ScenarioError(source, name, f"must be {wanted}{table}, got {type(value).__name__}")


def _validate(scenario: Scenario, key: str) -> None:
    """Raise a :class:`ScenarioError` on ``key`` unless ``scenario`` reads back as a file does
    (a field replaced by a typed object in Python is checked like the file it stands for)."""
    try:
        from_mapping(scenario.to_dict(), source=scenario.source)
    except PlatoonlabInputError:
        raise
    except (TypeError, AttributeError, ValueError) as exc:
        raise ScenarioError(scenario.source, key, f"is not a valid value ({exc})") from None


def with_keys(scenario: Scenario, keys: Mapping[str, Any]) -> Scenario:
    """``scenario`` with the file keys ``keys`` (dotted or top-level) changed, the whole
    mapping read again as a file is (the table rules of :meth:`Scenario.replace` first).

    Raises
    ------
    ScenarioError
        Naming the scenario's source and the key: not a key of a scenario file, or any
        invalid value.
    """
    for key in keys:
        if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
            raise ScenarioError(scenario.source, str(key), "is not a key of a scenario file")
    previous = _reading_of(scenario)
    data = scenario.to_dict()
    dotted = {k: v for k, v in keys.items() if "." in k}
    for table in TABLES:
        if table.prepare is not None:
            table.prepare(data, dotted)
    for key, value in keys.items():
        set_dotted(data, key, plain(value))
    try:
        changed, reading = _read(data, scenario.source, None, previous)
    except RecursionError:
        raise ScenarioError(scenario.source, next(iter(keys), ""),
                            "values nested too deeply") from None
    _remember(changed, reading)
    return changed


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
        The scenario the mapping describes.

    Raises
    ------
    ScenarioError
        Naming ``source``, the dotted key and the reason, on the first bad value.
    """
    return _read(data, source, base_dir)[0]


@dataclass(frozen=True)
class _TableReading:
    """How one table of a scenario was read: its data, the fields of earlier tables it looked
    up, the fields it gave, and whether it read a file."""

    data: Any
    uses: frozenset[str]
    fields: dict[str, Any]
    followers_key: str
    used_files: bool


@dataclass(frozen=True)
class _Reading:
    """How a whole scenario was read (:func:`_read`): what :func:`with_keys` needs to read a
    changed copy of it again table by table, reusing the tables that did not change."""

    state: tuple[Any, ...]
    top: tuple[Any, Any]
    tables: dict[str, _TableReading]


_ABSENT = object()
"""A table the scenario's mapping does not have."""

_READINGS: dict[int, tuple[weakref.ref[Scenario], _Reading | None]] = {}
"""The reading of each living scenario that has one, by ``id`` (a scenario is not hashable)."""


def _remember(scenario: Scenario, reading: _Reading | None) -> None:
    key = id(scenario)
    _READINGS[key] = (weakref.ref(scenario, lambda _ref: _READINGS.pop(key, None)), reading)


def _reading_of(scenario: Scenario) -> _Reading | None:
    """How ``scenario`` reads as a file (read once per scenario, then remembered), if it does
    so under the present :func:`~platoonlab.scenarios._budget.reading_state`."""
    entry = _READINGS.get(id(scenario))
    if entry is None or entry[0]() is not scenario:
        try:
            reading = _read(scenario.to_dict(), scenario.source, None)[1]
        except (PlatoonlabInputError, RecursionError, TypeError, AttributeError, ValueError):
            reading = None  # it does not read back: with_keys reads every table (and says why)
        _remember(scenario, reading)
    else:
        reading = entry[1]
    if reading is None or reading.state != reading_state():
        return None
    return reading


def _read(data: Any, source: str, base_dir: str | Path | None,
          previous: _Reading | None = None) -> tuple[Scenario, _Reading]:
    """Read a scenario's mapping (owned by the caller: each table is copied before it is
    read, and the mapping is kept in the returned reading) as :func:`from_mapping` does.

    With ``previous`` (the reading of the scenario ``data`` was made from), a table whose data,
    and the fields of earlier tables it looked up, are those of ``previous`` gives the fields it
    gave then, without being read again: reading a table is a function of those, of the
    scenario's source and of :func:`~platoonlab.scenarios._budget.reading_state` (``previous``
    is used only under the same state), except for a table that read a file (a leader profile,
    a custom law: it depends on the file and on the directory it is found in), which is always
    read again. So the result equals a full reading, and a sweep
    point that changes ``controller.beta`` reads ``[controller]`` alone.
    """
    top = Reader(source, data)
    top.data = dict(data)  # each table is copied just before it is read
    ctx = ReadContext(source, Path(base_dir) if base_dir is not None else None)
    ctx.fields["name"] = top.string("name", "scenario")
    ctx.fields["duration"] = top.number("duration", 60.0, positive=True)
    changed = {"name", "duration"}
    if previous is not None:
        changed = {k for k, v in zip(("name", "duration"), previous.top, strict=True)
                   if ctx.fields[k] != v}
    tables: dict[str, _TableReading] = {}
    for table in TABLES:
        old = previous.tables.get(table.key) if previous is not None else None
        if table.optional and not top.has(table.key):
            if old is not None:
                changed.update(old.fields)
            continue
        raw = data.get(table.key, _ABSENT)
        if old is not None and not old.used_files and not old.uses & changed \
                and raw == old.data:
            top.table(table.key, required=table.required)  # read: not an unknown key
            ctx.fields.update(old.fields)
            ctx.followers_key = old.followers_key
            tables[table.key] = old
            continue
        if raw is not _ABSENT:
            top.data[table.key] = copy.deepcopy(raw)
        ctx.fields.seen.clear()
        ctx.used_files = False
        r = top.table(table.key, required=table.required)
        fields = table.read(r, ctx)
        r.finish()
        ctx.fields.update(fields)
        changed.update(fields)
        tables[table.key] = _TableReading(raw, frozenset(ctx.fields.seen), fields,
                                          ctx.followers_key, ctx.used_files)
    for table in TABLES:
        if table.check is not None:
            table.check(ctx)
    ctx.fields["stop_on_collision"] = top.boolean("stop_on_collision", False)
    ctx.fields["seed"] = top.integer("seed", 0, minimum=0)
    top.finish()
    reading = _Reading(reading_state(), (ctx.fields["name"], ctx.fields["duration"]), tables)
    return Scenario(source=source, **ctx.fields), reading


__all__ = ["Scenario", "from_mapping", "set_dotted", "with_keys"]
