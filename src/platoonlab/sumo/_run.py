"""``run_sumo``: a scenario in SUMO, driven by platoonlab's model or by SUMO's own CC
controller (``native``)."""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from platoonlab.scenarios import Scenario, require_seed_model
from platoonlab.simulation import Problem, compile_problem
from platoonlab.sumo._cosim import (
    DEFAULT_LANES,
    DEFAULT_STEP,
    ModelDrive,
    SumoRun,
    _check_net,
    _one_line,
    drive_platoon,
    start_sumo,
    sumo_command,
)
from platoonlab.sumo._errors import SumoError
from platoonlab.sumo._network import (
    Layout,
    generate_network,
    plan_layout,
    sumo_binary,
    sumo_home,
    write_routes,
)
from platoonlab.sumo._plexe import PlexeDrive, PlexeSetup, plexe_setup


def run_sumo(scenario: Scenario, *, step: float = DEFAULT_STEP, traffic: float = 0.0,
             lanes: int = DEFAULT_LANES, seed: int = 42, backend: str = "libsumo",
             gui: bool = False, binary: str | Path | None = None,
             net_file: str | Path | None = None, workdir: str | Path | None = None,
             progress: Callable[[float], None] | None = None, native: bool = False) -> SumoRun:
    """Run ``scenario`` in SUMO with platoonlab's controller (or SUMO's) driving the platoon.

    Parameters
    ----------
    scenario : Scenario
    step : float
        SUMO step length Δt, s (the controller's sample time too).
    traffic : float
        Background vehicles per hour per lane on the lanes other than the platoon's (0: none).
    lanes : int
        Lanes of the highway (platoon on lane 0).
    seed : int
        SUMO's random seed (background arrivals and speeds).
    backend : {"libsumo", "traci"}
        In-process libsumo, or a TraCI connection on loopback to a ``sumo`` process.
    gui : bool
        Run ``sumo-gui`` (implies TraCI).
    binary : path, optional
        SUMO executable for the TraCI backend (default: the installed ``sumo``/``sumo-gui``).
    net_file : path, optional
        Use this network instead of generating one (it must have edge ``A0B0``).
    workdir : path, optional
        Keep the generated network and routes here (default: a temporary directory).
    progress : callable, optional
        Called with the platoon time (s) every 1000 steps.
    native : bool
        SUMO's own CC car-following model (Plexe's controllers) computes the followers' law
        for ``[controller] kind`` = acc, path-cacc, ploeg, plexe-consensus or flatbed, fed
        with platoonlab's delayed data (:mod:`platoonlab.sumo._plexe`); the leader stays
        platoonlab's.

    Raises
    ------
    SumoError
        The scenario cannot be represented in SUMO (or has no SUMO controller, ``native``),
        or SUMO failed to start or hung.
    """
    if not (step > 0 and math.isfinite(step)):
        raise SumoError(f"sumo: step must be > 0 s (got {step!r})")
    if traffic < 0 or not math.isfinite(traffic):
        raise SumoError(f"sumo: traffic must be >= 0 vehicles/h/lane (got {traffic!r})")
    require_seed_model(scenario, "sumo: the co-simulation", SumoError)
    problem = compile_problem(scenario)
    setup = plexe_setup(problem, lanes) if native else None
    layout = plan_layout(problem, lanes)
    if gui:
        backend = "traci"
    with tempfile.TemporaryDirectory(prefix="platoonlab-sumo-") as tmp:
        wd = Path(tmp if workdir is None else workdir)
        wd.mkdir(parents=True, exist_ok=True)
        return _run(problem, layout, wd, step, (traffic, seed), backend, gui, binary, net_file,
                    progress, setup)


def _run(problem: Problem, layout: Layout, wd: Path, step: float, traffic_seed: tuple[float, int],
         backend: str, gui: bool, binary: str | Path | None, net_file: str | Path | None,
         progress: Callable[[float], None] | None, setup: PlexeSetup | None) -> SumoRun:
    traffic, seed = traffic_seed
    net = Path(net_file) if net_file is not None else generate_network(wd, layout)
    if net_file is not None and backend == "libsumo":
        _check_net(net)  # a malformed net can crash in-process libsumo: refuse it first
    if setup is None:
        routes = write_routes(wd, problem, layout, traffic)
    else:
        routes = write_routes(wd, problem, layout, traffic, follower_vtype=setup.vtype,
                              follower_min_gap=setup.min_gap)
    if binary is None:
        binary = sumo_binary("sumo-gui" if gui else "sumo")
    extra = ["--start", "true", "--quit-on-end", "true"] if gui else []
    cmd = sumo_command(binary, net, routes, step, seed, extra)
    os.environ.setdefault("SUMO_HOME", str(sumo_home()))
    api = start_sumo(cmd, backend)

    def make_drive(*args: Any) -> ModelDrive:
        return ModelDrive(*args) if setup is None else PlexeDrive(*args, setup=setup)

    try:
        result, emissions, info = drive_platoon(api, problem, layout, step, make_drive,
                                                backend, progress)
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
    info = {**info, "traffic_veh_per_h_per_lane": traffic, "seed": seed}
    return SumoRun(result, emissions, info)
