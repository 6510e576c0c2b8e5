"""``[leader.profile]``: a speed manoeuvre the leader tracks (instead of its jerk profile).

The spec :class:`SpeedProfileSpec` and the reference speed :class:`ReferenceSpeed` it gives;
the reader (kinds step, ramp, braking, sine, table and csv, a ``time,speed`` file read relative
to the scenario file) and the writer (a csv profile carries its table: self-contained).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from platoonlab._files import read_input_text
from platoonlab.errors import ScenarioError, show_value
from platoonlab.scenarios._reader import Reader, physical_problem
from platoonlab.scenarios._tables._base import as_data, reset_kind, subtable


@dataclass(frozen=True)
class ReferenceSpeed:
    """The leader's reference speed v_ref(t) = table(t) + A sin(ω (t − t0)) for t ≥ t0.

    ``times``/``speeds``: piecewise-linear table (s, m/s), held beyond its ends; a repeated
    time is a step (the value after it holds from that time on).
    """

    times: tuple[float, ...]
    speeds: tuple[float, ...]
    amplitude: float = 0.0
    omega: float = 0.0
    start: float = 0.0

    def __call__(self, t: float, left: bool = False) -> tuple[float, float]:
        """(v_ref, dv_ref/dt) at ``t``: right-continuous at steps and corners, or the left
        limit (the piece active just before ``t``, evaluated at ``t``) if ``left``."""
        times = self.times
        k = int(np.searchsorted(times, t, side="left" if left else "right")) - 1
        if k < 0:
            v, slope = self.speeds[0], 0.0
        elif k >= len(times) - 1:
            v, slope = self.speeds[-1], 0.0
        else:
            dt = times[k + 1] - times[k]
            slope = (self.speeds[k + 1] - self.speeds[k]) / dt
            v = self.speeds[k] + slope * (t - times[k])
        if self.amplitude and (t > self.start or (t == self.start and not left)):
            arg = self.omega * (t - self.start)
            v += self.amplitude * math.sin(arg)
            slope += self.amplitude * self.omega * math.cos(arg)
        return v, slope

    @property
    def corners(self) -> tuple[float, ...]:
        """Times where v_ref or its slope jumps (discontinuities of the leader's command)."""
        out = set(self.times)
        if self.amplitude:
            out.add(self.start)
        return tuple(sorted(out))


PROFILE_PARAMS: dict[str, tuple[str, ...]] = {
    "step": ("time", "speed"),
    "ramp": ("start", "end", "speed"),
    "braking": ("time", "deceleration", "speed"),
    "sine": ("amplitude", "omega", "start"),
    "table": ("times", "speeds"),
    "csv": ("file", "times", "speeds"),
}
"""Parameters of each ``leader.profile.kind``."""

PROFILE_KINDS: tuple[str, ...] = tuple(PROFILE_PARAMS)
"""Values of ``leader.profile.kind``."""


@dataclass(frozen=True)
class SpeedProfileSpec:
    """A leader manoeuvre (``[leader.profile]``): the leader tracks a reference speed.

    The leader's command is u_0 = k_a (dv_ref/dt + k_v (v_ref − v_0) − a_0) (m/s³), so its
    speed error obeys ë + k_a ė + k_a k_v e = 0 (critically damped-like for the defaults,
    ζ = 0.71, ω = 1.41 rad/s). Actuator limits, if any, apply on top.

    Kinds and parameters (v0 the leader's initial speed):

    - ``step``: ``time`` s, ``speed`` m/s — v_ref jumps from v0 to ``speed`` at ``time``;
    - ``ramp``: ``start``, ``end`` s, ``speed`` m/s — linear from v0 to ``speed``;
    - ``braking``: ``time`` s, ``deceleration`` m/s² (positive), ``speed`` m/s (final,
      default 0) — emergency braking at constant deceleration;
    - ``sine``: ``amplitude`` m/s, ``omega`` rad/s, ``start`` s — v0 + A sin(ω (t − start));
    - ``table``: ``times`` s, ``speeds`` m/s — piecewise linear;
    - ``csv``: ``file`` (columns ``time,speed``, read when the scenario is loaded) — as table.

    Attributes
    ----------
    kind : str
    params : tuple of (name, value)
    speed_gain : float
        k_v, 1/s.
    acceleration_gain : float
        k_a, 1/s.
    """

    kind: str
    params: tuple[tuple[str, Any], ...]
    speed_gain: float = 1.0
    acceleration_gain: float = 2.0

    def param(self, name: str) -> Any:
        """A parameter of the profile."""
        return dict(self.params)[name]

    def reference(self, initial_speed: float) -> ReferenceSpeed:
        """The reference speed for a leader starting at ``initial_speed`` (m/s)."""
        p = dict(self.params)
        v0 = float(initial_speed)
        if self.kind == "step":
            return ReferenceSpeed((p["time"], p["time"]), (v0, p["speed"]))
        if self.kind == "ramp":
            return ReferenceSpeed((p["start"], p["end"]), (v0, p["speed"]))
        if self.kind == "braking":
            t0, target = p["time"], p["speed"]
            stop = t0 + max(v0 - target, 0.0) / p["deceleration"]
            return ReferenceSpeed((t0, stop), (v0, target))
        if self.kind == "sine":
            return ReferenceSpeed((0.0,), (v0,), p["amplitude"], p["omega"], p["start"])
        return ReferenceSpeed(tuple(p["times"]), tuple(p["speeds"]))


def _table_problem(times: tuple[float, ...], speeds: tuple[float, ...]) -> str | None:
    """Why (times, speeds) is not a valid speed table, or ``None``."""
    if not times:
        return "needs at least one entry"
    for k in range(1, len(times)):
        if times[k] < times[k - 1]:
            return f"must not decrease (entry {k}: {times[k]} after {times[k - 1]})"
        if k >= 2 and times[k] == times[k - 1] == times[k - 2]:
            return (f"has three equal times in a row at {times[k]} s (entry {k}); "
                    "two equal times make a step, three are ambiguous")
    if len(speeds) != len(times):
        return f"must have as many entries as times ({len(times)}), got {len(speeds)}"
    return None


def read_speed_csv(path: Path) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Read a speed table from a CSV file with the header ``time,speed``.

    Parameters
    ----------
    path : Path
        The file (times in s, non-decreasing; speeds in m/s, >= 0).

    Returns
    -------
    times, speeds : tuple of float

    Raises
    ------
    ValueError
        With a short reason (missing file, bad header, non-numeric or bad value).
    """
    try:
        text = read_input_text(path)
    except ScenarioError as exc:
        if exc.reason == "no such file":
            raise ValueError(f"no such file {show_value(str(path))}") from None
        raise ValueError(f"cannot read {show_value(str(path))}: {exc.reason}") from None
    reader = csv.reader(io.StringIO(text))
    header: list[str] | None = None
    times: list[float] = []
    speeds: list[float] = []
    for row in reader:
        if not any(cell.strip() for cell in row):
            continue
        line = reader.line_num
        if header is None:
            header = [cell.strip().lower() for cell in row]
            if header != ["time", "speed"]:
                raise ValueError(f"{path.name}: the header must be 'time,speed', "
                                 f"got {show_value(','.join(row))}")
            continue
        if len(row) != 2:
            raise ValueError(f"{path.name} line {line}: expected 2 columns, got {len(row)}")
        values = []
        for cell in row:
            try:
                if "_" in cell:  # float() reads "2_0" as 20
                    raise ValueError(cell)
                value = float(cell)
            except ValueError:
                raise ValueError(f"{path.name} line {line}: {show_value(cell.strip())} is not a number"
                                 ) from None
            if not math.isfinite(value):
                raise ValueError(f"{path.name} line {line}: {show_value(cell.strip())} is not finite")
            problem = physical_problem(value)
            if problem is not None:
                raise ValueError(f"{path.name} line {line}: {problem}")
            values.append(value)
        t, v = values
        if times and t < times[-1]:
            raise ValueError(f"{path.name} line {line}: time {t} is before the previous "
                             f"{times[-1]} (times must not decrease)")
        if v < 0:
            raise ValueError(f"{path.name} line {line}: speed {v} must be >= 0")
        times.append(t)
        speeds.append(v)
    if header is None:
        raise ValueError(f"{path.name}: is empty (expected the header 'time,speed')")
    problem = _table_problem(tuple(times), tuple(speeds))
    if problem is not None:
        raise ValueError(f"{path.name}: times {problem}")
    return tuple(times), tuple(speeds)


def read_profile(r: Reader, leader_speed: float, base_dir: Path) -> SpeedProfileSpec:
    """Read ``[leader.profile]``, the leader's speed manoeuvre.

    Parameters
    ----------
    r : Reader
        The ``leader.profile`` table.
    leader_speed : float
        The leader's initial speed v0, m/s (bounds ``braking``'s and ``sine``'s values).
    base_dir : Path
        Directory of the scenario file (a relative ``csv`` file is found there).

    Returns
    -------
    SpeedProfileSpec
        Its ``params`` follow the order of the kind's parameter names; for ``csv`` they hold
        the file name and the table read from it.
    """
    kind = r.string("kind", choices=PROFILE_KINDS)
    p: dict[str, Any] = {}
    if kind == "step":
        p["time"] = r.number("time", minimum=0.0)
        p["speed"] = r.number("speed", minimum=0.0)
    elif kind == "ramp":
        p["start"] = r.number("start", minimum=0.0)
        p["end"] = r.number("end")
        if p["end"] <= p["start"]:
            raise r.error("end", f"must be > start ({p['start']} s), got {p['end']}")
        p["speed"] = r.number("speed", minimum=0.0)
    elif kind == "braking":
        p["time"] = r.number("time", minimum=0.0)
        p["deceleration"] = r.number("deceleration", positive=True)
        p["speed"] = r.number("speed", 0.0, minimum=0.0)
        if p["speed"] >= leader_speed:
            raise r.error("speed", f"must be < the leader's speed ({leader_speed} m/s) "
                                   f"to brake, got {p['speed']}")
    elif kind == "sine":
        p["amplitude"] = r.number("amplitude", minimum=0.0)
        p["omega"] = r.number("omega", positive=True)
        p["start"] = r.number("start", 0.0, minimum=0.0)
        if leader_speed - p["amplitude"] < 0:
            raise r.error("amplitude", f"must be <= the leader's speed ({leader_speed} m/s): "
                                       "the reference speed may not become negative")
    elif kind == "table" or (kind == "csv" and (r.has("times") or r.has("speeds"))):
        if kind == "csv":
            p["file"] = r.path("file")
        p["times"] = r.numbers("times")
        p["speeds"] = r.numbers("speeds", minimum=0.0)
        problem = _table_problem(p["times"], p["speeds"])
        if problem is not None:
            raise r.error("speeds" if problem.startswith("must have as many") else "times",
                          problem)
    else:
        p["file"] = r.path("file")
        path = Path(p["file"])
        try:
            p["times"], p["speeds"] = read_speed_csv(path if path.is_absolute()
                                                     else base_dir / path)
        except ValueError as exc:
            raise r.error("file", str(exc)) from None
    spec = SpeedProfileSpec(
        kind, tuple((name, p[name]) for name in PROFILE_PARAMS[kind]),
        speed_gain=r.number("speed_gain", 1.0, positive=True),
        acceleration_gain=r.number("acceleration_gain", 2.0, positive=True),
    )
    r.finish_kind(kind, PROFILE_PARAMS)
    return spec


def profile_to_dict(spec: SpeedProfileSpec) -> dict[str, Any]:
    """``[leader.profile]`` as a mapping (a ``csv`` profile carries its table: self-contained)."""
    out: dict[str, Any] = {"kind": spec.kind}
    for name, value in spec.params:
        out[name] = as_data(value)
    out["speed_gain"] = spec.speed_gain
    out["acceleration_gain"] = spec.acceleration_gain
    return out



def prepare(data: dict[str, Any], dotted: Mapping[str, Any]) -> None:
    """Replace rules: a new kind keeps only the gains; a new ``file`` drops the old table."""
    reset_kind(data, dotted, "leader.profile", ("speed_gain", "acceleration_gain"))
    profile = subtable(data, "leader.profile")
    if "leader.profile.file" in dotted and profile is not None:
        for name in ("times", "speeds"):
            if f"leader.profile.{name}" not in dotted:
                profile.pop(name, None)
