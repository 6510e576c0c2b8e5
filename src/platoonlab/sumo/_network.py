"""The roads the platoon drives on in SUMO, the route file, and the checks of what SUMO can
represent.

Three kinds of network (:data:`NETWORKS`, or a file):

* ``"straight"``: a straight multi-lane highway generated at run time with SUMO's
  ``netgenerate`` (a 2 × 1 grid: one straight edge ``A0B0``, plus the unused opposite edge),
  as long as the run needs;
* ``"ring"``: a one-way ring road (default 2 km, 2 lanes) of :data:`RING_EDGES` equal edges,
  built with ``netconvert`` without internal junction lanes; the platoon drives as many laps
  as the run needs;
* a user's ``.net.xml`` with the platoon's route (edges, or the first route of a
  ``.rou.xml``).

Platoon coordinates map to positions along the route (m from the start of the route's first
edge, on the platoon's lane) by a constant ``shift``: route position = platoon position +
shift, so that every vehicle, including one that backs up at the start, stays on the route.
Each platoon vehicle departs on the route edge its position falls on (its own route is the rest
of the platoon's); during the run its route position is its departure position plus SUMO's
odometer (``getDistance``), which follows the route across edges and junctions.
"""

from __future__ import annotations

import bisect
import math
import os
import subprocess
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from platoonlab.errors import shorten
from platoonlab.sumo._errors import SumoError

if TYPE_CHECKING:
    from platoonlab.scenarios import TrafficSpec
    from platoonlab.simulation import Problem

EDGE = "A0B0"
"""The edge of the straight road."""
PLATOON_LANE = 0
"""Lane index of the platoon (rightmost); traffic uses the others."""
REAR_MARGIN = 100.0
"""Road behind the last vehicle's rear bumper at t = 0 (m), room for followers that back up."""
FRONT_MARGIN = 300.0
"""Road ahead of the leader's predicted end position (m), plus 10 % of the distance driven."""
MAX_ROAD_LENGTH = 1_000_000.0
"""Longest road generated (m); a scenario needing more is refused."""
LANE_SPEED = 100.0
"""Lane speed limit of the built-in networks (m/s): far above any platoon speed (speed mode 0
ignores it anyway); the traffic's speed is its own ``desiredMaxSpeed``."""
TOOL_TIMEOUT = 60.0
"""Seconds a SUMO tool (netgenerate, netconvert) may take before it counts as hung."""
NETWORKS = ("straight", "ring")
"""The built-in networks."""
RING_LENGTH = 2000.0
"""Length of the built-in ring road (m, along its lanes)."""
RING_LANES = 2
"""Lanes of the built-in ring road."""


@dataclass(frozen=True)
class RingRoad:
    """The built-in one-way ring road, as ``run_sumo(..., network=RingRoad(length))``
    (``network="ring"``: :data:`RING_LENGTH`).

    Parameters
    ----------
    length : float
        Length of the ring along its lanes, m.
    """

    length: float = RING_LENGTH
RING_EDGES = 4
"""Edges of the ring road (each a quarter of it)."""
STRAIGHT_LANES = 3
"""Lanes of the straight road by default."""

MAX_LANES = 12
"""Most lanes of the built-in roads (a motorway has up to about 6 per direction; SUMO's
network tools take time and memory in proportion to the lanes)."""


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
    """Path of a SUMO executable (``sumo``, ``sumo-gui``, ``netgenerate``, ``netconvert``)."""
    path = sumo_home() / "bin" / name
    if not path.exists():
        raise SumoError(f"SUMO executable {name!r} not found in {path.parent}")
    return path


@dataclass(frozen=True)
class Layout:
    """Where the platoon drives in SUMO.

    Attributes
    ----------
    shift : float
        Route position = platoon position + shift (m).
    road_length : float
        Length of the route (m, along the platoon's lane).
    lanes : int
        Lanes of the route's first edge (the platoon on :data:`PLATOON_LANE`).
    network : str
        ``"straight"``, ``"ring"``, or the path of the user's network file.
    edges : tuple of str
        The platoon's route (the ring's edges repeated for every lap).
    edge_lengths : tuple of float
        Length of each route edge on the platoon's lane (m).
    lap : int
        Edges per lap of the ring (0: not a ring), so that traffic drives one lap.
    """

    shift: float
    road_length: float
    lanes: int
    network: str = "straight"
    edges: tuple[str, ...] = (EDGE,)
    edge_lengths: tuple[float, ...] = ()
    lap: int = 0

    @property
    def starts(self) -> tuple[float, ...]:
        """Route position (m) of the start of every route edge."""
        lengths = self.edge_lengths or (self.road_length,)
        return tuple(float(s) for s in np.concatenate([[0.0], np.cumsum(lengths)[:-1]]))

    def locate(self, position: float) -> tuple[int, float]:
        """(index of the route edge, position on its lane, m) of the route ``position`` (m)."""
        starts = self.starts
        k = max(0, min(len(starts) - 1, bisect.bisect_right(starts, position) - 1))
        return k, position - starts[k]


def leader_profile(problem: Problem, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """The leader's ideal speed and position (m/s, m) on the grid t_k = k·dt: ȧ = jerk profile
    (eq. 10), integrated exactly.

    The jerk is piecewise constant, a sum of steps Δj_k H(t − t_k); each step adds
    Δj_k (t − t_k)₊ to the acceleration, Δj_k (t − t_k)₊²/2 to the speed and Δj_k (t − t_k)₊³/6
    to the position, wherever its breakpoint t_k falls (on the grid or not). A rectangle rule
    on the grid would be off by a first-order term (≈ Δa·dt/2 in speed over a ramp). A leader
    tracking a ``[leader.profile]`` follows its reference speed (used to size the road only).
    """
    sc = problem.scenario
    t = np.arange(0.0, sc.duration + dt, dt)
    if sc.leader.profile is not None:
        ref = sc.leader.profile.reference(sc.leader.speed)
        v = np.array([ref(float(s))[0] for s in t])
        x = sc.leader.position + np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2 * dt)])
        return v, x
    jt = np.asarray(sc.leader.jerk_times, float)
    steps = np.diff(np.asarray(sc.leader.jerk_values, float), prepend=0.0)
    ramp = np.clip(t[:, None] - jt[None, :], 0.0, None)  # (t − t_k)₊, shape (grid, breakpoints)
    a0 = sc.leader.acceleration
    v = sc.leader.speed + a0 * t + (ramp ** 2 / 2.0) @ steps
    x = sc.leader.position + sc.leader.speed * t + a0 * t ** 2 / 2.0 + (ramp ** 3 / 6.0) @ steps
    return v, x


def _check_platoon(problem: Problem) -> None:
    """Refuse what SUMO cannot represent: negative initial speeds, overlapping vehicles, a
    leader whose speed profile turns negative."""
    n = problem.n_vehicles
    x0 = problem.y0[:n]
    v0 = problem.y0[n:2 * n]
    lengths = np.array([p.length for p in problem.vehicles])
    if np.any(v0 < 0):
        i = int(np.flatnonzero(v0 < 0)[0])
        raise SumoError(f"sumo: vehicle {i} starts with negative speed {v0[i]:g} m/s; SUMO "
                        "vehicles cannot be inserted driving backwards")
    gaps = x0[:-1] - x0[1:] - lengths[:-1]
    if np.any(gaps < 0):
        i = int(np.flatnonzero(gaps < 0)[0])
        raise SumoError(f"sumo: vehicles {i} and {i + 1} overlap at t = 0 (gap {gaps[i]:g} m); "
                        "SUMO needs the platoon ordered front to back on one lane")
    v_leader, _x = leader_profile(problem)
    if v_leader.min() < -1e-9:
        k = int(np.argmin(v_leader))
        raise SumoError(f"sumo: the leader's speed profile turns negative "
                        f"({v_leader[k]:.3g} m/s at t = {k * 0.01:.2f} s); SUMO vehicles "
                        "cannot drive backwards")


def _extent(problem: Problem) -> tuple[float, float, float]:
    """(shift, route length the run needs, distance the leader drives), m."""
    n = problem.n_vehicles
    x0 = problem.y0[:n]
    lengths = np.array([p.length for p in problem.vehicles])
    _v, x_leader = leader_profile(problem)
    shift = math.ceil(REAR_MARGIN + lengths[-1] - float(x0.min()))
    travelled = float(x_leader[-1] - x0[0])
    ahead = max(float(x0.max()), float(x_leader.max())) + shift
    return float(shift), math.ceil(ahead + FRONT_MARGIN + 0.1 * max(travelled, 0.0)), travelled


def _check_lanes(lanes: int, fewest: int, why: str = "") -> None:
    """Refuse a number of lanes that is not an integer in ``fewest`` .. :data:`MAX_LANES`."""
    if isinstance(lanes, bool) or not isinstance(lanes, int) or not fewest <= lanes <= MAX_LANES:
        raise SumoError(f"sumo: lanes must be an integer in {fewest}..{MAX_LANES}{why}, "
                        f"got {shorten(repr(lanes), 40)}")


def plan_layout(problem: Problem, lanes: int = STRAIGHT_LANES) -> Layout:
    """The straight road: check the scenario fits SUMO and size the road; raises
    :class:`SumoError` if not."""
    _check_lanes(lanes, 1)
    _check_platoon(problem)
    shift, road, _travelled = _extent(problem)
    if road > MAX_ROAD_LENGTH:
        raise SumoError(f"sumo: duration {problem.scenario.duration:g} s needs a "
                        f"{road / 1000:.0f} km road (more than {MAX_ROAD_LENGTH / 1000:.0f} km); "
                        "shorten the duration")
    return Layout(shift, float(road), int(lanes), "straight", (EDGE,), (float(road),))


def plan_ring(problem: Problem, lanes: int = RING_LANES, length: float = RING_LENGTH) -> Layout:
    """The ring road of ``length`` m and ``lanes`` lanes, with as many laps as the run needs."""
    _check_lanes(lanes, 2, " (the platoon's and one for traffic)")
    if not (math.isfinite(length) and 200.0 <= length <= MAX_ROAD_LENGTH):
        raise SumoError(f"sumo: the ring road must be 200 m … {MAX_ROAD_LENGTH / 1000:.0f} km "
                        f"long (got {length!r})")
    _check_platoon(problem)
    shift, needed, _travelled = _extent(problem)
    n = problem.n_vehicles
    rear = float(problem.y0[n - 1]) + shift - problem.vehicles[-1].length
    if float(problem.y0[0]) + shift - rear > length - REAR_MARGIN:
        raise SumoError(f"sumo: the platoon ({float(problem.y0[0]) + shift - rear:.0f} m "
                        f"with its rear margin) does not fit on the {length:g} m ring road")
    laps = math.ceil(needed / length)
    if laps * length > MAX_ROAD_LENGTH:
        raise SumoError(f"sumo: duration {problem.scenario.duration:g} s needs "
                        f"{laps} laps of the ring (more than {MAX_ROAD_LENGTH / 1000:.0f} km)")
    edge = length / RING_EDGES
    names = tuple(ring_edge(k) for k in range(RING_EDGES))
    return Layout(shift, laps * length, int(lanes), "ring", names * laps,
                  (edge,) * (RING_EDGES * laps), RING_EDGES)


def ring_edge(k: int) -> str:
    """Name of edge ``k`` of the ring road."""
    return f"ring{k}"


@dataclass(frozen=True)
class NetworkEdges:
    """The normal edges of a network file: lane lengths (m) by edge, indexed by lane."""

    lanes: dict[str, tuple[float, ...]]


def read_network(net: Path) -> NetworkEdges:
    """The edges and lane lengths of the network file ``net``; raises :class:`SumoError` (one
    line) for a file that is not a SUMO network (a malformed one can crash libsumo)."""
    try:
        root = ET.parse(net).getroot()
    except (OSError, ET.ParseError) as exc:
        text = str(exc).strip().splitlines()
        raise SumoError(f"sumo: SUMO failed to start: cannot read network {net}: "
                        f"{text[-1] if text else type(exc).__name__}") from None
    if root.tag != "net":
        raise SumoError(f"sumo: SUMO failed to start: {net} is not a SUMO network (root "
                        f"<{root.tag}>, expected <net>)")
    lanes: dict[str, tuple[float, ...]] = {}
    for e in root.iter("edge"):
        if e.get("function") == "internal" or e.get("id") is None:
            continue
        lanes[str(e.get("id"))] = _lane_lengths(net, e)
    return NetworkEdges(lanes)


def _lane_lengths(net: Path, edge: ET.Element) -> tuple[float, ...]:
    """The lengths (m) of an edge's lanes, by index; lanes whose ``index`` is not an integer
    0, 1, … or whose ``length`` is not a positive number are refused in one line."""
    where = f"sumo: --net {net}: edge {shorten(str(edge.get('id')), 60)!r}"
    rows: dict[int, float] = {}
    for lane in edge.iter("lane"):
        index_text, length_text = lane.get("index", "0"), lane.get("length", "")
        try:
            index = int(index_text)
        except ValueError:
            raise SumoError(f"{where}: lane index {shorten(index_text, 40)!r} is not an "
                            "integer") from None
        try:
            length = float(length_text)
        except ValueError:
            length = math.nan
        if not (math.isfinite(length) and length > 0.0):
            raise SumoError(f"{where}: lane {index} has length {shorten(length_text, 40)!r}, "
                            "not a positive number of metres")
        rows[index] = length
    if sorted(rows) != list(range(len(rows))):
        raise SumoError(f"{where}: its lanes have the indices {sorted(rows)}, not 0, 1, …")
    return tuple(rows[k] for k in range(len(rows)))


def check_loads(net: Path) -> None:
    """Load the network file ``net`` in a SUMO process of its own (not in this process, as
    libsumo would: a network SUMO cannot use, such as one without junctions, can crash it);
    a failure is one :class:`SumoError` line."""
    cmd = [str(sumo_binary("sumo")), "-n", str(net), "--end", "0", "--no-step-log", "true",
           "--duration-log.disable", "true", "--no-warnings", "true"]
    env = {**os.environ, "SUMO_HOME": str(sumo_home())}
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TOOL_TIMEOUT,
                              env=env, check=False)
    except subprocess.TimeoutExpired:
        raise SumoError(f"sumo: --net {net}: SUMO did not load it in {TOOL_TIMEOUT:g} s"
                        ) from None
    except OSError as exc:
        raise SumoError(f"sumo: cannot run sumo: {exc}") from None
    if proc.returncode == 0:
        return
    last = [line for line in (proc.stderr or proc.stdout).strip().splitlines() if line.strip()]
    why = (shorten(last[-1].strip(), 160) if last else
           f"SUMO crashed loading it (signal {-proc.returncode})" if proc.returncode < 0 else
           f"SUMO exited with status {proc.returncode}")
    raise SumoError(f"sumo: --net {net} is not a network SUMO can run: {why}")


def route_edges(route: tuple[str, ...]) -> tuple[str, ...]:
    """The platoon's route: the edges given, or the first ``<route>`` (top-level or in a
    vehicle) of the one ``.rou.xml`` file given."""
    if len(route) == 1 and route[0].endswith(".xml"):
        path = Path(route[0])
        try:
            root = ET.parse(path).getroot()
        except (OSError, ET.ParseError) as exc:
            text = str(exc).strip().splitlines()
            raise SumoError(f"sumo: cannot read route file {path}: "
                            f"{text[-1] if text else type(exc).__name__}") from None
        for r in root.iter("route"):
            edges = tuple((r.get("edges") or "").split())
            if edges:
                return edges
        raise SumoError(f"sumo: route file {path} has no <route> with edges")
    return tuple(route)


def plan_route(problem: Problem, net: Path, route: tuple[str, ...]) -> Layout:
    """The user's network ``net`` with the platoon's ``route`` (edges, or a ``.rou.xml``):
    check that the route's edges exist and have the platoon's lane and that the route is long
    enough for the run."""
    network = read_network(net)
    if not route and EDGE not in network.lanes:
        raise SumoError(f"sumo: --net {net} needs --route EDGE ... (or --route FILE.rou.xml): "
                        "the edges the platoon drives along")
    edges = route_edges(route) if route else (EDGE,)
    lengths = []
    for e in edges:
        if e not in network.lanes:
            raise SumoError(f"sumo: route edge {e!r} is not an edge of {net}")
        lane_lengths = network.lanes[e]
        if len(lane_lengths) <= PLATOON_LANE or not math.isfinite(lane_lengths[PLATOON_LANE]):
            raise SumoError(f"sumo: route edge {e!r} of {net} has no lane {PLATOON_LANE}")
        lengths.append(lane_lengths[PLATOON_LANE])
    _check_platoon(problem)
    shift, needed, travelled = _extent(problem)
    total = float(sum(lengths))
    if total >= needed:
        check_loads(net)
    if total < needed:
        raise SumoError(f"sumo: the route ({' '.join(edges[:4])}{' …' if len(edges) > 4 else ''})"
                        f" is {total:.0f} m long; the run needs {needed:.0f} m (the leader "
                        f"drives {travelled:.0f} m in {problem.scenario.duration:g} s): give a "
                        "longer route or a shorter duration")
    return Layout(shift, total, len(network.lanes[edges[0]]), str(net), edges, tuple(lengths))


def _run_tool(cmd: list[str], name: str, output: Path) -> Path:
    env = {**os.environ, "SUMO_HOME": str(sumo_home())}
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TOOL_TIMEOUT,
                              env=env, check=False)
    except subprocess.TimeoutExpired:
        raise SumoError(f"sumo: {name} did not finish in {TOOL_TIMEOUT:g} s") from None
    except OSError as exc:
        raise SumoError(f"sumo: cannot run {name}: {exc}") from None
    if proc.returncode != 0 or not output.exists():
        last = (proc.stderr or proc.stdout).strip().splitlines()
        raise SumoError(f"sumo: {name} failed: " + (last[-1] if last else "no output"))
    return output


def generate_network(directory: Path, layout: Layout) -> Path:
    """The network file of a built-in ``layout`` (``netgenerate`` for the straight road,
    ``netconvert`` for the ring); returns the ``.net.xml`` path."""
    if layout.network == "ring":
        return ring_network(directory, layout)
    net = directory / "highway.net.xml"
    cmd = [str(sumo_binary("netgenerate")), "--grid", "--grid.x-number", "2",
           "--grid.y-number", "1", "--grid.x-length", f"{layout.road_length:.1f}",
           "--default.lanenumber", str(layout.lanes), "--default.speed", f"{LANE_SPEED:g}",
           "--no-turnarounds", "true", "--output-file", str(net)]
    return _run_tool(cmd, "netgenerate", net)


def ring_network(directory: Path, layout: Layout) -> Path:
    """The one-way ring road of ``layout`` (its lap of :data:`RING_EDGES` edges of equal
    length, drawn on a circle) built with ``netconvert`` without internal junction lanes, so
    that the lap's length is exactly the sum of its edges'."""
    edge_length = layout.edge_lengths[0]
    length = edge_length * RING_EDGES
    radius = length / (2.0 * math.pi)

    def point(turn: float) -> tuple[float, float]:
        a = 2.0 * math.pi * turn
        return radius * math.cos(a), radius * math.sin(a)

    def shape(k: int) -> str:
        return " ".join("{:.3f},{:.3f}".format(*point((k + m / 16) / RING_EDGES))
                        for m in range(17))

    nodes = ["<nodes>"] + ['  <node id="ring{}" x="{:.3f}" y="{:.3f}" type="priority"/>'.format(
        k, *point(k / RING_EDGES)) for k in range(RING_EDGES)] + ["</nodes>"]
    edges = ["<edges>"]
    for k in range(RING_EDGES):
        edges.append(f'  <edge id="{ring_edge(k)}" from="ring{k}" '
                     f'to="ring{(k + 1) % RING_EDGES}" numLanes="{layout.lanes}" '
                     f'speed="{LANE_SPEED:g}" length="{edge_length:.6f}" shape="{shape(k)}"/>')
    edges.append("</edges>")
    (directory / "ring.nod.xml").write_text("\n".join(nodes) + "\n", encoding="utf-8")
    (directory / "ring.edg.xml").write_text("\n".join(edges) + "\n", encoding="utf-8")
    net = directory / "ring.net.xml"
    cmd = [str(sumo_binary("netconvert")), "--node-files", str(directory / "ring.nod.xml"),
           "--edge-files", str(directory / "ring.edg.xml"), "--no-internal-links", "true",
           "--no-turnarounds", "true", "--output-file", str(net)]
    return _run_tool(cmd, "netconvert", net)


def vehicle_id(i: int) -> str:
    """SUMO id of platoon vehicle ``i`` (0 = leader)."""
    return f"p{i}"


def _vtype_attrs(length: float, min_gap: float = 0.0, braking: float = 9.0) -> str:
    # Huge accel/decel bounds: with speed mode 0 SUMO applies the commanded speed as given,
    # and these keep it from printing emergency-braking warnings about the model's
    # decelerations. apparentDecel is what SUMO's drivers behind a platoon car assume it can
    # brake at (Krauss keeps a gap from which it could stop behind a car braking so): the
    # car's real braking, not the bound.
    return (f'length="{length:.6g}" minGap="{min_gap:.17g}" accel="1000" decel="1000" '
            f'emergencyDecel="1000" apparentDecel="{braking:.6g}" maxSpeed="200" sigma="0" '
            'lcStrategic="-1" lcCooperative="0" lcSpeedGain="0" lcKeepRight="0"')


def platoon_braking(problem: Problem) -> float:
    """The deceleration a platoon car can brake at, m/s² (SUMO's ``apparentDecel``): the
    actuator's limit, at most a passenger car's plausible one (``[metrics]``)."""
    sc = problem.scenario
    return float(min(sc.actuator.max_deceleration, sc.plausibility.deceleration))


def cut_in_id(k: int) -> str:
    """SUMO id (and vType) of cut-in vehicle ``k`` (``[[traffic.cut_in]]`` entry k)."""
    return f"cutin{k}"


SUMO_MODELS = {"krauss": "Krauss", "idm": "IDM"}
"""``traffic.model`` → SUMO's ``carFollowModel``."""
TRAFFIC_VTYPE = "traffic"


def traffic_vtype(tid: str, model: str, length: float, speed: float) -> str:
    """A vType of SUMO-driven traffic: ``model`` (krauss, idm), ``length`` m, desired speed
    ``speed`` m/s (``desiredMaxSpeed``, each vehicle's drawn within ±10 %), no lane changes
    (they keep off the platoon's lane)."""
    return (f'  <vType id="{tid}" carFollowModel="{SUMO_MODELS[model]}" '
            f'length="{length:.6g}" desiredMaxSpeed="{speed:.6g}" '
            f'maxSpeed="{2.0 * speed:.6g}" speedFactor="normc(1,0.05,0.9,1.1)" '
            'lcStrategic="-1" lcCooperative="0" lcSpeedGain="0" lcKeepRight="0"/>')


def write_routes(directory: Path, problem: Problem, layout: Layout,
                 traffic: TrafficSpec | None = None, extra_vtype: str = "",
                 follower_vtype: str = "", follower_min_gap: float = 0.0) -> Path:
    """Route file: the platoon on lane :data:`PLATOON_LANE` (one vType per length; each vehicle
    departs on its own route edge) and the traffic's flows.

    ``traffic``: ``flow`` vehicles per hour per lane on every other lane of the route's first
    edge (Poisson arrivals, SUMO's seed), one lap of the ring or the platoon's route.
    ``extra_vtype``: attributes added to every platoon vType. ``follower_vtype``: if given, the
    followers get vTypes of their own with these attributes (e.g. SUMO's ``CC`` car-following
    model) and a ``minGap`` of ``follower_min_gap`` (m: SUMO's radar gap is the gap minus it).
    """
    n = problem.n_vehicles
    x0 = problem.y0[:n]
    v0 = problem.y0[n:2 * n]
    lines = ["<routes>"]
    types: dict[tuple[bool, float], str] = {}
    braking = platoon_braking(problem)
    for i, p in enumerate(problem.vehicles):
        own = bool(follower_vtype) and i > 0
        if (own, p.length) not in types:
            tid = f"{'follower' if own else 'platoon'}{len(types)}"
            types[own, p.length] = tid
            attrs = (f"{_vtype_attrs(p.length, follower_min_gap, braking)} {follower_vtype}"
                     if own else f"{_vtype_attrs(p.length, braking=braking)} {extra_vtype}")
            lines.append(f'  <vType id="{tid}" {attrs}/>')
    for i, p in enumerate(problem.vehicles):
        tid = types[bool(follower_vtype) and i > 0, p.length]
        k, pos = layout.locate(float(x0[i]) + layout.shift)
        lines.append(f'  <vehicle id="{vehicle_id(i)}" type="{tid}" depart="0" '
                     f'departLane="{PLATOON_LANE}" departPos="{pos:.17g}" '
                     f'departSpeed="{v0[i]:.17g}" insertionChecks="none">')
        lines.append(f'    <route edges="{" ".join(layout.edges[k:])}"/>')
        lines.append("  </vehicle>")
    if traffic is not None:
        lines += [traffic_vtype(cut_in_id(k), c.model or traffic.model, c.length,
                                c.speed or traffic.speed) for k, c in enumerate(traffic.cut_ins)]
    if traffic is not None and traffic.flow > 0:
        lines.append(traffic_vtype(TRAFFIC_VTYPE, traffic.model, traffic.length, traffic.speed))
        lap = layout.edges[:layout.lap] if layout.lap else layout.edges
        lines.append(f'  <route id="traffic" edges="{" ".join(lap)}"/>')
        rate = traffic.flow / 3600.0
        for lane in range(layout.lanes):
            if lane == PLATOON_LANE:
                continue
            lines.append(f'  <flow id="traffic{lane}" type="{TRAFFIC_VTYPE}" route="traffic" '
                         f'begin="0" end="{problem.scenario.duration + 1:g}" '
                         f'period="exp({rate:.9g})" departLane="{lane}" '
                         'departSpeed="desired" departPos="base"/>')
    lines.append("</routes>")
    path = directory / "platoon.rou.xml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
