"""``run_sumo``: a scenario in SUMO, driven by platoonlab's model or by SUMO's own CC
controller (``native``), on a built-in road or the user's, with traffic around the platoon."""

from __future__ import annotations

import dataclasses
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from platoonlab._outdir import InPlaceFiles
from platoonlab.errors import shorten
from platoonlab.scenarios import Scenario, TrafficSpec
from platoonlab.scenarios._load import require_scenario
from platoonlab.scenarios._tables.traffic import MAX_TRAFFIC_FLOW
from platoonlab.simulation import Problem, compile_problem
from platoonlab.sumo._cosim import (
    DEFAULT_STEP,
    ModelDrive,
    SumoRun,
    _one_line,
    drive_platoon,
    follower_modes,
    start_sumo,
    step_problem,
    sumo_command,
)
from platoonlab.sumo._errors import SumoError
from platoonlab.sumo._network import (
    NETWORKS,
    RING_LANES,
    STRAIGHT_LANES,
    Layout,
    RingRoad,
    generate_network,
    plan_layout,
    plan_ring,
    plan_route,
    sumo_binary,
    sumo_home,
    write_routes,
)
from platoonlab.sumo._plexe import PlexeDrive, PlexeSetup, plexe_setup
from platoonlab.sumo._traffic import CutIns


def run_sumo(scenario: Scenario | str | Path, *, step: float = DEFAULT_STEP, traffic: float | None = None,
             lanes: int | None = None, seed: int = 42, backend: str = "libsumo",
             gui: bool = False, binary: str | Path | None = None,
             net_file: str | Path | None = None, workdir: str | Path | None = None,
             progress: Callable[[float], None] | None = None, native: bool = False,
             network: str | Path | RingRoad = "straight", route: Sequence[str] = (),
             fcd: str | Path | None = None) -> SumoRun:
    """Run ``scenario`` in SUMO with platoonlab's model (or SUMO's controller) driving the
    platoon.

    Every part of the scenario runs: the followers' law (any ``[controller] kind``),
    ``[actuator]`` limits and lag, standstill, ``[communication]`` (sampled, lossy, through the
    packet code of :func:`platoonlab.simulate`), ``[sensors]``, ``[leader.profile]``,
    heterogeneous vehicles, switching topologies and link failures, and ``[traffic]``
    (``docs/sumo.md``).

    Parameters
    ----------
    scenario : Scenario, str or path
        A :class:`Scenario`, a built-in scenario's name or a TOML path (as
        :func:`platoonlab.simulate` accepts).
    step : float
        SUMO step length Δt, s.
    traffic : float, optional
        Vehicles per hour per lane on the lanes other than the platoon's (at most
        :data:`~platoonlab.scenarios._tables.traffic.MAX_TRAFFIC_FLOW`), instead of the
        scenario's ``[traffic] flow`` (``None``: the scenario's).
    lanes : int, optional
        Lanes of the built-in road (default 3 on the straight road, 2 on the ring; the platoon
        on lane 0).
    seed : int
        SUMO's random seed (traffic arrivals, speeds and drivers).
    backend : {"libsumo", "traci"}
        In-process libsumo, or a TraCI connection on loopback to a ``sumo`` process.
    gui : bool
        Run ``sumo-gui`` (implies TraCI).
    binary : path, optional
        SUMO executable for the TraCI backend (default: the installed ``sumo``/``sumo-gui``).
    net_file : path, optional
        The same as ``network=net_file``.
    workdir : path, optional
        Keep the generated network and routes here (default: a temporary directory): a new
        or empty directory, or one earlier runs kept theirs in (their files, unchanged, are
        replaced; a file platoonlab did not write there is refused before the run).
    progress : callable, optional
        Called with the platoon time (s) every 1000 steps.
    native : bool
        SUMO's own CC car-following model (Plexe's controllers) computes the followers' law
        for ``[controller] kind`` = acc, path-cacc, ploeg, plexe-consensus or flatbed, fed
        with platoonlab's received data (:mod:`platoonlab.sumo._plexe`); the leader stays
        platoonlab's.
    network : str, Path or RingRoad
        ``"straight"`` (a straight road as long as the run needs), ``"ring"`` (a one-way ring
        road of 2,000 m; ``RingRoad(length)`` for another length, m), or the path of a SUMO
        ``.net.xml`` (with ``route``).
    route : sequence of str
        With a network file: the edges the platoon drives along, or one ``.rou.xml`` whose
        first route it follows (default: the edge ``A0B0``).
    fcd : path, optional
        Write SUMO's floating-car data (every vehicle's position and speed each step) here.

    Raises
    ------
    SumoError
        The scenario cannot be represented in SUMO (or, ``native``, has no SUMO
        counterpart), or SUMO failed to start or hung.
    """
    scenario = require_scenario(scenario, "run_sumo")
    bad_step = step_problem(step)
    if bad_step is not None:
        raise SumoError(f"sumo: step {bad_step}, got {shorten(repr(step), 40)}")
    if traffic is not None and not (isinstance(traffic, int | float)
                                    and 0 <= traffic <= MAX_TRAFFIC_FLOW):
        raise SumoError(f"sumo: traffic must be in 0..{MAX_TRAFFIC_FLOW:g} vehicles/h/lane "
                        f"(got {shorten(repr(traffic), 40)})")
    spec = scenario.traffic if traffic is None else dataclasses.replace(scenario.traffic,
                                                                        flow=float(traffic))
    problem = compile_problem(scenario)
    setup = plexe_setup(problem, lanes or STRAIGHT_LANES) if native else None
    layout = _layout(problem, net_file if net_file is not None else network, tuple(route),
                     lanes)
    if setup is not None and layout.lanes != (lanes or STRAIGHT_LANES):
        setup = plexe_setup(problem, layout.lanes)
    if gui:
        backend = "traci"
    kept = None if workdir is None else _kept_workdir(workdir)
    with tempfile.TemporaryDirectory(prefix="platoonlab-sumo-") as tmp:
        wd = Path(tmp) if kept is None else kept.directory
        try:
            return _run(problem, layout, wd, step, (spec, seed), backend, gui, binary,
                        progress, setup, fcd)
        finally:
            if kept is not None:  # what this run wrote there may be replaced by the next
                for path in sorted(wd.iterdir()):
                    kept.wrote(path)


def _kept_workdir(workdir: Any) -> InPlaceFiles:
    """``workdir`` of :func:`run_sumo`, checked before anything is written: new, empty, or
    holding only the files earlier runs wrote there, unchanged (their record:
    :class:`~platoonlab._outdir.InPlaceFiles`); a user's own file in it is refused."""
    from platoonlab._outdir import prepare_writes

    return prepare_writes(workdir, None, "run_sumo", "workdir")


def _layout(problem: Problem, road: str | Path | RingRoad, route: tuple[str, ...],
            lanes: int | None) -> Layout:
    """The road of the run: a built-in network or the user's file."""
    if road == "straight":
        return plan_layout(problem, STRAIGHT_LANES if lanes is None else lanes)
    if road == "ring" or isinstance(road, RingRoad):
        ring = road if isinstance(road, RingRoad) else RingRoad()
        return plan_ring(problem, RING_LANES if lanes is None else lanes, ring.length)
    network = str(road)
    if not network.endswith(".xml") and os.sep not in network and not Path(network).exists():
        raise SumoError(f"sumo: network must be {', '.join(NETWORKS)} or a .net.xml file, "
                        f"got {network!r}")
    return plan_route(problem, Path(network), route)


def _run(problem: Problem, layout: Layout, wd: Path, step: float,
         traffic_seed: tuple[TrafficSpec, int], backend: str, gui: bool,
         binary: str | Path | None, progress: Callable[[float], None] | None,
         setup: PlexeSetup | None, fcd: str | Path | None) -> SumoRun:
    traffic, seed = traffic_seed
    net = Path(layout.network) if layout.network not in NETWORKS else \
        generate_network(wd, layout)
    if setup is None:
        routes = write_routes(wd, problem, layout, traffic)
    else:
        routes = write_routes(wd, problem, layout, traffic, follower_vtype=setup.vtype,
                              follower_min_gap=setup.min_gap)
    if binary is None:
        binary = sumo_binary("sumo-gui" if gui else "sumo")
    extra = ["--start", "true", "--quit-on-end", "true"] if gui else []
    if fcd is not None:
        extra += ["--fcd-output", str(fcd)]
    cmd = sumo_command(binary, net, routes, step, seed, extra)
    os.environ.setdefault("SUMO_HOME", str(sumo_home()))
    lengths = np.array([p.length for p in problem.vehicles])
    cut_ins = CutIns(traffic, layout, lengths, step, problem.scenario.duration)
    api = start_sumo(cmd, backend)
    cut_ins.api = api

    def make_drive(*args: Any) -> ModelDrive:
        return ModelDrive(*args) if setup is None else PlexeDrive(*args, setup=setup)

    try:
        result, emissions, info = drive_platoon(
            api, problem, layout, step, make_drive, backend, progress, cut_ins,
            None if setup is None else follower_modes(problem))
    except SumoError:
        raise
    except (OSError, TimeoutError) as exc:
        raise SumoError(f"sumo: lost the connection to SUMO: {_one_line(exc)}") from None
    except Exception as exc:
        if type(exc).__name__ in ("TraCIException", "FatalTraCIError"):
            raise SumoError(f"sumo: SUMO error during the run: {_one_line(exc)}") from None
        raise
    finally:
        try:
            api.close()
        except Exception:  # already closed or the process died
            pass
    info = {**info, "traffic": {"model": traffic.model, "flow_veh_per_h_per_lane": traffic.flow,
                                "speed_m_s": traffic.speed, "cut_ins": len(traffic.cut_ins)},
            "traffic_veh_per_h_per_lane": traffic.flow, "seed": seed}
    from platoonlab.simulation._fallback import with_fallback_events

    result = with_fallback_events(problem, result)
    reports = tuple(_fallback_after_entry(r, result.fallback_events) for r in cut_ins.reports())
    return SumoRun(result, emissions, info, reports)


def _fallback_after_entry(report: Any, events: Sequence[Any]) -> Any:
    """``report`` with its follower's first switch to the fallback law after the cut-in car
    entered (``"fallback at t = … s"``; unchanged if there is none)."""
    if report.entry_time is None:
        return report
    for e in events:
        if e.vehicle == report.follower and e.kind == "fallback" and e.time >= report.entry_time:
            return dataclasses.replace(report, fallback=f"fallback at t = {e.time:.3f} s")
    return report
