"""``[controller]``: the followers' control law.

``kind = "consensus"`` (the default) is the seed's law, eq. (13)/(14), with the gains of
:class:`ControllerSpec`; ``"acc"``, ``"path-cacc"``, ``"ploeg"``, ``"plexe-consensus"`` and
``"flatbed"`` are the classic controllers of :mod:`platoonlab.controllers`, each with its
parameters as keys of ``[controller]``; ``"custom"`` is the user's own law, a Python function
named by ``law`` with its ``[controller.parameters]`` (``docs/controllers.md``). Any kind may
name a ``fallback`` used while packets are missing.
"""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, Union, get_args, get_origin, get_type_hints

from platoonlab.controllers import (
    CLASSIC_CONTROLLERS,
    FALLBACK_KEYS,
    ClassicController,
    CustomLaw,
    FallbackSpec,
    SpacingPolicy,
)
from platoonlab.controllers._custom import OUTPUTS, SENDERS
from platoonlab.controllers._fallback import FALLBACK_KINDS
from platoonlab.controllers._law_source import LawSourceError, check_law, law_reference
from platoonlab.errors import PlatoonlabInputError, ScenarioError, show_value
from platoonlab.model import ConsensusGains
from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext, reset_kind, subtable

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario

CONTROLLER_KINDS = ("consensus", *CLASSIC_CONTROLLERS, "custom")
"""Values of ``controller.kind``."""
CONSENSUS_KEYS = ("beta", "position_gain", "speed_gain")
"""The consensus law's keys."""
MAX_GAIN = 1e6
"""Largest consensus gain accepted (``beta``, ``position_gain``, ``speed_gain``). The seed's
are 1–6; a gain of 1e6 puts a closed-loop root near −1e6 1/s already (a step budget of
seconds of integration per simulated microsecond), and gains near 1e154 overflowed the
margin's arithmetic (its squared gains)."""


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

    @property
    def gains(self) -> ConsensusGains:
        """The gains (k_x, k_v, k_a) of eq. (13) as one typed object."""
        return ConsensusGains(self.position_gain, self.speed_gain, self.acceleration_gain)

    def spacing_policy(self, gap: float, headway: float = 0.0) -> SpacingPolicy:
        """The scenario's ``[spacing]``: R + h v_i (``gap`` m, ``headway`` s)."""
        return SpacingPolicy(gap, own_headway=headway)


def _field_type(annotation: Any) -> tuple[type, bool]:
    """(bool | str | float, whether None is allowed) of a resolved parameter annotation."""
    args = get_args(annotation) if get_origin(annotation) in (Union, types.UnionType) else ()
    optional = type(None) in args
    base = next((a for a in args if a is not type(None)), annotation)
    return (base if base in (bool, str) else float), optional


def read_classic(r: Reader, cls: type[ClassicController]) -> ClassicController:
    """A classic controller's parameters from ``[controller]``, bounds from its fields."""
    values: dict[str, Any] = {}
    hints = get_type_hints(cls)
    for f in fields(cls):
        meta = f.metadata
        kind, optional = _field_type(hints[f.name])
        if kind is bool:
            values[f.name] = r.boolean(f.name, f.default)  # type: ignore[arg-type]
        elif kind is str:
            values[f.name] = r.string(f.name, f.default,  # type: ignore[arg-type]
                                      choices=meta.get("choices"))
        else:
            bounds = {k: meta[k] for k in ("positive", "minimum") if k in meta}
            if optional:
                values[f.name] = r.optional_number(f.name, **bounds)
            else:
                values[f.name] = r.number(f.name, f.default, **bounds)  # type: ignore[arg-type]
    try:
        return cls(**values)
    except PlatoonlabInputError as exc:
        raise r.error("kind", str(exc)) from None


def _all_parameters() -> dict[str, tuple[str, ...]]:
    out: dict[str, tuple[str, ...]] = {"consensus": CONSENSUS_KEYS}
    out.update({k: c.parameter_names() for k, c in CLASSIC_CONTROLLERS.items()})
    out["custom"] = CustomLaw.parameter_names()
    return out


def _receives(r: Reader) -> tuple[str, ...]:
    """``controller.receives``: a list of distinct senders of :data:`SENDERS`."""
    if not r.has("receives"):
        return SENDERS
    value = r.raw("receives")
    if not isinstance(value, list) or any(v not in SENDERS for v in value):
        raise r.error("receives", f"must be a list of {', '.join(map(repr, SENDERS))}; got "
                                  f"{show_value(value)}")
    if len(set(value)) != len(value):
        raise r.error("receives", f"names a sender twice: {show_value(value)}")
    return tuple(value)


def _parameters(r: Reader) -> tuple[tuple[str, float], ...]:
    """``[controller.parameters]``: finite numbers under names a law can read (``p.name``)."""
    out = []
    for name in list(r.data):
        if not isinstance(name, str) or not name.isidentifier() or name.startswith("_"):
            raise r.error(str(name), "is not a name a law can read as p.name (letters, digits "
                                     "and _, not starting with a digit or _)")
        out.append((name, r.number(name)))
    return tuple(out)


def _probe_inputs(ctx: ReadContext, receives: tuple[str, ...]) -> tuple[Any, ...]:
    """(t, x, v, a, gap, v_ahead, pred, leader) of follower 1 at the platoon's equilibrium:
    every vehicle at the leader's initial speed, the gap the ``[spacing]`` policy asks for
    (zeros for a sender the law does not receive, as the simulator passes them)."""
    speed = float(ctx.fields["leader"].speed)
    gap = float(ctx.fields["spacing_gap"]) + float(ctx.fields["spacing_headway"]) * speed
    x = -(ctx.vehicle.length + gap)
    ahead = (0.0, speed, 0.0)
    zeros = (0.0, 0.0, 0.0)
    return (0.0, x, speed, 0.0, gap, speed, ahead if "predecessor" in receives else zeros,
            ahead if "leader" in receives else zeros)


def read_custom(r: Reader, ctx: ReadContext) -> CustomLaw:
    """A custom law: ``law``, ``output``, ``lag``, ``receives``, ``headway_parameter`` and
    ``[controller.parameters]``; the function is loaded, its signature checked and it is run
    once in Python at the platoon's equilibrium (parameters missing or unused are named)."""
    output = r.string("output", "acceleration", choices=OUTPUTS)
    lag = r.optional_number("lag", positive=True)
    if lag is not None and output == "jerk":
        raise r.error("lag", 'applies to output = "acceleration" only (a jerk command '
                             'goes to the vehicle as it is)')
    receives = _receives(r)
    params = _parameters(r.table("parameters"))
    headway = r.string("headway_parameter", "") or None
    if headway is not None and headway not in dict(params):
        raise r.error("headway_parameter", f"names {headway!r}, which is not in "
                                           "[controller.parameters]")
    if not r.has("law"):
        raise r.error("law", 'is required for kind = "custom" ("file.py:function")')
    law = r.path("law") if isinstance(r.raw("law"), str) else r.raw("law")
    try:
        ref = law_reference(law, ctx.base_dir)
        check_law(ref, dict(params), _probe_inputs(ctx, receives))
    except LawSourceError as exc:
        raise r.error(exc.key, exc.reason) from None
    except PlatoonlabInputError as exc:  # an unreadable law file
        raise r.error("law", _law_file_problem(exc)) from None
    return CustomLaw(law=ref, output=output, receives=receives, parameters=params,
                     headway_parameter=headway, lag=lag)


def _law_file_problem(exc: PlatoonlabInputError) -> str:
    """What is wrong with the law's file: ``FILE: reason`` (the key, named once by the
    caller, is not repeated)."""
    if isinstance(exc, ScenarioError):
        return f"{exc.source}: {exc.reason}" if exc.source else exc.reason
    return str(exc)


def read_fallback(r: Reader) -> FallbackSpec | None:
    """``fallback = "acc"`` and its ``fallback_after`` (s), ``fallback_time_headway`` (s),
    ``fallback_spacing_gain`` (1/s); absent or ``"none"``: no fallback."""
    if r.string("fallback", "none", choices=("none", *FALLBACK_KINDS)) == "none":
        extra = [k for k in FALLBACK_KEYS[1:] if r.has(k)]
        if extra:
            raise r.error(extra[0], 'sets the fallback: give fallback = "acc" too')
        return None
    d = FallbackSpec()
    return FallbackSpec(r.string("fallback"),
                        r.number("fallback_after", d.after, positive=True),
                        r.number("fallback_time_headway", d.time_headway, positive=True),
                        r.number("fallback_spacing_gain", d.spacing_gain, positive=True))


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[controller]``: ``kind`` and that kind's parameters (``docs/controllers.md``).

    ``consensus`` (default): ``beta`` and the two other gains of eq. (13), > 0. ``custom``:
    :func:`read_custom`. Every kind: the fallback (:func:`read_fallback`).
    """
    kind = r.string("kind", "consensus", choices=CONTROLLER_KINDS)
    spec: ControllerSpec | ClassicController
    if kind == "consensus":
        spec = ControllerSpec(
            kind=kind,
            position_gain=r.number("position_gain", 1.0, positive=True, maximum=MAX_GAIN),
            speed_gain=r.number("speed_gain", 1.0, positive=True, maximum=MAX_GAIN),
            acceleration_gain=r.number("beta", 1.5, positive=True, maximum=MAX_GAIN))
    elif kind == "custom":
        spec = read_custom(r, ctx)
    else:
        spec = read_classic(r, CLASSIC_CONTROLLERS[kind])
    fallback = read_fallback(r)
    r.finish_kind(kind, _all_parameters())
    _check_schedule(r, spec, ctx)
    return {"controller": spec, "fallback": fallback}


def check(ctx: ReadContext) -> None:
    """Refuse a fallback without ``[communication]`` (read after ``[controller]``): the
    continuous model has no packets, so none is ever missing and the fallback never acts."""
    if ctx.fields.get("fallback") is not None and ctx.fields.get("communication") is None:
        raise ScenarioError(ctx.source, "controller.fallback",
                            "needs [communication]: the fallback acts while packets are "
                            "missing, and without [communication] there are no packets "
                            "(give [communication], or remove the fallback)")


def _check_schedule(r: Reader, spec: ControllerSpec | ClassicController,
                    ctx: ReadContext) -> None:
    """Refuse a ``[[topology.schedule]]`` the law would ignore: a classic law that uses its
    own links (or none) never reads the topology that the schedule switches."""
    topology = ctx.fields.get("topology")
    if (isinstance(spec, ClassicController) and not spec.follows_topology()
            and topology is not None and topology.schedule):
        links = ", ".join(spec.own_links) or "none: it reads its radar only"
        raise ScenarioError(r.source, "topology.schedule",
                            f"controller.kind = {spec.kind!r} uses its own links ({links}), "
                            "not [topology]: a schedule of topologies would be ignored; "
                            "remove it, or use a kind that follows [topology] (consensus, "
                            "plexe-consensus)")


def write(s: Scenario) -> dict[str, Any]:
    """``[controller]`` with every key (and the fallback's, if there is one)."""
    c = s.controller
    fallback = s.fallback.to_dict() if s.fallback is not None else {}
    if isinstance(c, ClassicController):
        return {**c.to_dict(), **fallback}
    return {"kind": c.kind, "beta": c.acceleration_gain, "position_gain": c.position_gain,
            "speed_gain": c.speed_gain, **fallback}


def prepare(data: dict[str, Any], dotted: Mapping[str, Any]) -> None:
    """Replace rules: a new ``controller.kind`` discards the old kind's parameters (the
    fallback's keys stay); a ``controller.law`` alone selects ``kind = "custom"``;
    ``controller.fallback = "none"`` drops the fallback's other keys."""
    old_table = subtable(data, "controller")
    if dotted.get("controller.fallback") == "none" and old_table is not None:
        for key in FALLBACK_KEYS[1:]:
            old_table.pop(key, None)
    if "controller.law" in dotted and "controller.kind" not in dotted:
        old = subtable(data, "controller")
        if old is not None and old.get("kind") != "custom":
            data["controller"] = {"kind": "custom", **{k: old[k] for k in FALLBACK_KEYS
                                                       if k in old}}
        return
    reset_kind(data, dotted, "controller", FALLBACK_KEYS)
