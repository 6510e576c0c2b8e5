"""The straight multi-lane highway, the route file, and the checks of what SUMO can represent.

The network is generated at run time with SUMO's ``netgenerate`` (a 2 × 1 grid: one straight
edge ``A0B0`` with ``lanes`` lanes, plus the unused opposite edge) in a temporary directory.
Platoon coordinates map to SUMO lane positions (front bumper) by a constant ``shift`` so that
every vehicle, including one that backs up at the start, stays on the road.
"""

from __future__ import annotations

import math
import os
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from platoonlab.simulation import Problem
from platoonlab.sumo._errors import SumoError

EDGE = "A0B0"
"""The edge the platoon drives on."""
PLATOON_LANE = 0
"""Lane index of the platoon (rightmost); background traffic uses the others."""
REAR_MARGIN = 100.0
"""Road behind the last vehicle's rear bumper at t = 0 (m), room for followers that back up."""
FRONT_MARGIN = 300.0
"""Road ahead of the leader's predicted end position (m), plus 10 % of the distance driven."""
MAX_ROAD_LENGTH = 1_000_000.0
"""Longest road generated (m); a scenario needing more is refused."""
LANE_SPEED = 100.0
"""Lane speed limit (m/s): far above any platoon speed; speed mode 0 ignores it anyway."""
TOOL_TIMEOUT = 60.0
"""Seconds a SUMO tool (netgenerate) may take before it counts as hung."""


def sumo_home() -> Path:
    """SUMO's home directory (the ``eclipse-sumo`` wheel's, else ``$SUMO_HOME``)."""
    try:
        import sumo  # type: ignore[import-untyped]

        return Path(sumo.SUMO_HOME)
    except ImportError:
        home = os.environ.get("SUMO_HOME")
        if not home:
            raise SumoError("SUMO is not installed: no 'sumo' Python package and no "
                            "SUMO_HOME") from None
        return Path(home)


def sumo_binary(name: str = "sumo") -> Path:
    """Path of a SUMO executable (``sumo``, ``sumo-gui``, ``netgenerate``)."""
    path = sumo_home() / "bin" / name
    if not path.exists():
        raise SumoError(f"SUMO executable {name!r} not found in {path.parent}")
    return path


@dataclass(frozen=True)
class Layout:
    """Where the platoon sits on the SUMO road.

    Attributes
    ----------
    shift : float
        SUMO lane position = platoon position + shift (m).
    road_length : float
        Length of the generated edge (m).
    lanes : int
        Number of lanes (platoon on lane 0).
    """

    shift: float
    road_length: float
    lanes: int


def leader_profile(problem: Problem, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """The leader's ideal speed and position (m/s, m) on the grid t_k = k·dt: ȧ = jerk profile
    (eq. 10), integrated exactly.

    The jerk is piecewise constant, a sum of steps Δj_k H(t − t_k); each step adds
    Δj_k (t − t_k)₊ to the acceleration, Δj_k (t − t_k)₊²/2 to the speed and Δj_k (t − t_k)₊³/6
    to the position, wherever its breakpoint t_k falls (on the grid or not). A rectangle rule
    on the grid would be off by a first-order term (≈ Δa·dt/2 in speed over a ramp).
    """
    sc = problem.scenario
    t = np.arange(0.0, sc.duration + dt, dt)
    jt = np.asarray(sc.leader.jerk_times, float)
    steps = np.diff(np.asarray(sc.leader.jerk_values, float), prepend=0.0)
    ramp = np.clip(t[:, None] - jt[None, :], 0.0, None)  # (t − t_k)₊, shape (grid, breakpoints)
    a0 = sc.leader.acceleration
    v = sc.leader.speed + a0 * t + (ramp ** 2 / 2.0) @ steps
    x = sc.leader.position + sc.leader.speed * t + a0 * t ** 2 / 2.0 + (ramp ** 3 / 6.0) @ steps
    return v, x


def plan_layout(problem: Problem, lanes: int) -> Layout:
    """Check the scenario fits SUMO and size the road; raises :class:`SumoError` if not."""
    sc = problem.scenario
    n = problem.n_vehicles
    x0 = problem.y0[:n]
    v0 = problem.y0[n:2 * n]
    lengths = np.array([p.length for p in problem.vehicles])
    if lanes < 1:
        raise SumoError(f"sumo: lanes must be >= 1 (got {lanes})")
    if np.any(v0 < 0):
        i = int(np.flatnonzero(v0 < 0)[0])
        raise SumoError(f"sumo: vehicle {i} starts with negative speed {v0[i]:g} m/s; SUMO "
                        "vehicles cannot be inserted driving backwards")
    gaps = x0[:-1] - x0[1:] - lengths[:-1]
    if np.any(gaps < 0):
        i = int(np.flatnonzero(gaps < 0)[0])
        raise SumoError(f"sumo: vehicles {i} and {i + 1} overlap at t = 0 (gap {gaps[i]:g} m); "
                        "SUMO needs the platoon ordered front to back on one lane")
    v_leader, x_leader = leader_profile(problem)
    if v_leader.min() < -1e-9:
        k = int(np.argmin(v_leader))
        raise SumoError(f"sumo: the leader's speed profile turns negative "
                        f"({v_leader[k]:.3g} m/s at t = {k * 0.01:.2f} s); SUMO vehicles "
                        "cannot drive backwards")
    shift = math.ceil(REAR_MARGIN + lengths[-1] - float(x0.min()))
    travelled = float(x_leader[-1] - x0[0])
    ahead = max(float(x0.max()), float(x_leader.max())) + shift
    road = math.ceil(ahead + FRONT_MARGIN + 0.1 * max(travelled, 0.0))
    if road > MAX_ROAD_LENGTH:
        raise SumoError(f"sumo: duration {sc.duration:g} s needs a {road / 1000:.0f} km road "
                        f"(more than {MAX_ROAD_LENGTH / 1000:.0f} km); shorten the duration")
    return Layout(float(shift), float(road), int(lanes))


def generate_network(directory: Path, layout: Layout) -> Path:
    """Run ``netgenerate`` for the straight road; returns the ``.net.xml`` path."""
    net = directory / "highway.net.xml"
    cmd = [str(sumo_binary("netgenerate")), "--grid", "--grid.x-number", "2",
           "--grid.y-number", "1", "--grid.x-length", f"{layout.road_length:.1f}",
           "--default.lanenumber", str(layout.lanes), "--default.speed", f"{LANE_SPEED:g}",
           "--no-turnarounds", "true", "--output-file", str(net)]
    env = {**os.environ, "SUMO_HOME": str(sumo_home())}
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TOOL_TIMEOUT,
                              env=env, check=False)
    except subprocess.TimeoutExpired:
        raise SumoError(f"sumo: netgenerate did not finish in {TOOL_TIMEOUT:g} s") from None
    except OSError as exc:
        raise SumoError(f"sumo: cannot run netgenerate: {exc}") from None
    if proc.returncode != 0 or not net.exists():
        last = (proc.stderr or proc.stdout).strip().splitlines()
        raise SumoError("sumo: netgenerate failed: " + (last[-1] if last else "no output"))
    return net


def vehicle_id(i: int) -> str:
    """SUMO id of platoon vehicle ``i`` (0 = leader)."""
    return f"p{i}"


def _vtype_attrs(length: float, min_gap: float = 0.0) -> str:
    # Huge accel/decel bounds: with speed mode 0 SUMO applies the commanded speed as given,
    # and these keep it from printing emergency-braking warnings about the model's decelerations.
    return (f'length="{length:.6g}" minGap="{min_gap:.17g}" accel="1000" decel="1000" '
            'emergencyDecel="1000" apparentDecel="1000" maxSpeed="200" sigma="0" '
            'lcStrategic="-1" lcCooperative="0" lcSpeedGain="0" lcKeepRight="0"')


def write_routes(directory: Path, problem: Problem, layout: Layout, traffic: float,
                 extra_vtype: str = "", follower_vtype: str = "",
                 follower_min_gap: float = 0.0) -> Path:
    """Route file: the platoon on lane 0 (one vType per length) and optional background flows.

    ``traffic``: vehicles per hour per lane on lanes 1.. (Poisson arrivals, SUMO's seed).
    ``extra_vtype``: attributes added to every platoon vType. ``follower_vtype``: if given, the
    followers get vTypes of their own with these attributes (e.g. SUMO's ``CC`` car-following
    model) and a ``minGap`` of ``follower_min_gap`` (m: SUMO's radar gap is the gap minus it).
    """
    n = problem.n_vehicles
    x0 = problem.y0[:n]
    v0 = problem.y0[n:2 * n]
    lines = ["<routes>"]
    types: dict[tuple[bool, float], str] = {}
    for i, p in enumerate(problem.vehicles):
        own = bool(follower_vtype) and i > 0
        if (own, p.length) not in types:
            tid = f"{'follower' if own else 'platoon'}{len(types)}"
            types[own, p.length] = tid
            attrs = (f"{_vtype_attrs(p.length, follower_min_gap)} {follower_vtype}" if own
                     else f"{_vtype_attrs(p.length)} {extra_vtype}")
            lines.append(f'  <vType id="{tid}" {attrs}/>')
    lines.append('  <vType id="background" length="4.5" minGap="2.5" maxSpeed="36" '
                 'speedFactor="normc(1,0.1,0.8,1.2)" lcStrategic="-1" lcCooperative="0" '
                 'lcSpeedGain="0" lcKeepRight="0"/>')
    lines.append(f'  <route id="highway" edges="{EDGE}"/>')
    for i, p in enumerate(problem.vehicles):
        tid = types[bool(follower_vtype) and i > 0, p.length]
        lines.append(f'  <vehicle id="{vehicle_id(i)}" type="{tid}" route="highway" '
                     f'depart="0" departLane="{PLATOON_LANE}" '
                     f'departPos="{x0[i] + layout.shift:.17g}" departSpeed="{v0[i]:.17g}" '
                     'insertionChecks="none"/>')
    if traffic > 0:
        rate = traffic / 3600.0
        for lane in range(1, layout.lanes):
            lines.append(f'  <flow id="bg{lane}" type="background" route="highway" begin="0" '
                         f'end="{problem.scenario.duration + 1:g}" period="exp({rate:.9g})" '
                         f'departLane="{lane}" departSpeed="desired" departPos="base"/>')
    lines.append("</routes>")
    path = directory / "platoon.rou.xml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
