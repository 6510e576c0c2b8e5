"""Co-simulation: SUMO moves the vehicles, platoonlab's consensus controller and vehicle model
command them.

Each SUMO step Δt (platoon time t_k = kΔt; SUMO time t_k + Δt, the step that inserted the
vehicles being t = 0):

1. read every platoon vehicle's lane position and speed from SUMO into a history buffer;
2. compute the commands u_k of eq. (13) from the buffer at t_k − τ(t_k) (linear interpolation
   between steps; before t = 0 the model's initial history), with the model's own right-hand
   side (:func:`platoonlab.model.closed_loop_rhs`: the same law, topology schedule and
   spacing policy as :func:`platoonlab.simulate`);
3. hold u_k over the step (a sampled controller) and integrate each vehicle's nonlinear model
   (eq. 8: speed v, engine force ξ; throttle α of eq. 10 re-evaluated continuously, as the
   on-board feedback linearisation does) with RK4 over Δt, using the functions of
   :mod:`platoonlab.model`;
4. impose the new speed with ``traci.vehicle.setSpeed`` (speed mode 0, lane changes off);
   SUMO's ballistic update then advances the position by Δt (v_k + v_{k+1})/2. SUMO cannot
   drive backwards: the part of a step's displacement with negative speed is applied with
   ``moveTo`` (the seed's last follower backs up for a few seconds).

Positions therefore come from SUMO; ξ (which SUMO has no notion of) is platoonlab's.
"""

from __future__ import annotations

import itertools
import math
import os
import socket
import tempfile
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from platoonlab import _jit_cache
from platoonlab._io import write_json
from platoonlab.model import (
    WORKSPACE_ROWS,
    acceleration,
    closed_loop_rhs,
    engine_rate,
    history_state,
    throttle_for_jerk,
)
from platoonlab.scenarios import Scenario, require_seed_model
from platoonlab.simulation import (
    Problem,
    SimulationResult,
    SolverStats,
    compile_problem,
)
from platoonlab.simulation._metrics import divergence_thresholds, finalize
from platoonlab.sumo._errors import SumoError
from platoonlab.sumo._network import (
    EDGE,
    PLATOON_LANE,
    Layout,
    generate_network,
    plan_layout,
    sumo_binary,
    sumo_home,
    vehicle_id,
    write_routes,
)

_jit_cache.refresh(__file__)

FloatArray = npt.NDArray[np.float64]

DEFAULT_STEP = 0.01
"""SUMO step length Δt (s)."""
DEFAULT_LANES = 3
CONNECT_RETRIES = 20
"""TraCI connection attempts (1 s apart) before SUMO counts as failed to start."""
SOCKET_TIMEOUT = 60.0
"""Seconds a TraCI call may block before SUMO counts as hung."""
_labels = itertools.count()


# --- the platoon model, compiled once for the co-simulation's steps ------------------------
@njit(cache=True)
def _closed_loop(P, t, y, z, ws, dy, sig):  # type: ignore[no-untyped-def]
    """The model's right-hand side at ``t`` (:func:`platoonlab.model.closed_loop_rhs`)."""
    closed_loop_rhs(P, t, False, y, z, np.zeros((4, 0)), ws, dy, sig)


@njit(cache=True)
def _vehicle_rates(P, v, xi, u, dv, dxi):  # type: ignore[no-untyped-def]
    """Each vehicle's (v̇, ξ̇) under the command ``u`` held: eq. (10) under its nominal model
    driving eq. (8)."""
    for j in range(v.size):
        dv[j] = acceleration(P.vehicles, j, v[j], xi[j])
        alpha = throttle_for_jerk(P.nominal, j, v[j], dv[j], u[j])
        dxi[j] = engine_rate(P.vehicles, j, v[j], xi[j], alpha)


@njit(cache=True)
def vehicle_step(P, v, xi, u, h):  # type: ignore[no-untyped-def]
    """(v, ξ) after ``h`` seconds with the command ``u`` held (classical RK4)."""
    n = v.size
    kv = np.empty((4, n))
    kx = np.empty((4, n))
    _vehicle_rates(P, v, xi, u, kv[0], kx[0])
    _vehicle_rates(P, v + h / 2 * kv[0], xi + h / 2 * kx[0], u, kv[1], kx[1])
    _vehicle_rates(P, v + h / 2 * kv[1], xi + h / 2 * kx[1], u, kv[2], kx[2])
    _vehicle_rates(P, v + h * kv[2], xi + h * kx[2], u, kv[3], kx[3])
    return (v + h / 6 * (kv[0] + 2 * kv[1] + 2 * kv[2] + kv[3]),
            xi + h / 6 * (kx[0] + 2 * kx[1] + 2 * kx[2] + kx[3]))


class PlatoonController:
    """The platoon's model (:func:`platoonlab.model.closed_loop_rhs`: eq. 13 and eq. 10) on a
    buffer of sampled states: the history is read from the co-simulation's states instead of
    the integrator's."""

    def __init__(self, problem: Problem, step: float, n_steps: int) -> None:
        self.problem = problem
        self.model = problem.model
        self.n = n = problem.n_vehicles
        self.h = step
        self.buffer = np.empty((n_steps + 1, 3 * n))
        self.delay = problem.delay
        self.workspace = np.zeros((WORKSPACE_ROWS, n + self.model.links.indices.size))

    def delayed(self, theta: float, k: int) -> FloatArray:
        """State at θ from the buffer (rows 0..k), linear between samples."""
        if theta <= 0.0:
            out = np.empty(3 * self.n)
            history_state(self.model, theta, out)
            return out
        j = theta / self.h
        k0 = min(int(math.floor(j)), k)
        if k0 >= k:
            return self.buffer[k]
        w = j - k0
        return (1.0 - w) * self.buffer[k0] + w * self.buffer[k0 + 1]

    def commands(self, k: int, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(a, u, α) at t_k for the current state y = [x, v, ξ]; buffer rows 0..k filled."""
        n = self.n
        t = k * self.h
        z = self.delayed(t - float(self.delay.value(t)), k)
        dy = np.empty(3 * n)
        sig = np.zeros((3, n))
        _closed_loop(self.model, t, y, z, self.workspace, dy, sig)
        return dy[n:2 * n], sig[0], sig[1]

    def vehicle_step(self, v: FloatArray, xi: FloatArray, u: FloatArray,
                     h: float) -> tuple[FloatArray, FloatArray]:
        """(v, ξ) after ``h`` seconds with the command ``u`` held."""
        return vehicle_step(self.model, v, xi, u, h)  # type: ignore[no-any-return]


# --- connection -----------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[-1] if text else type(exc).__name__


def start_sumo(cmd: list[str], backend: str) -> Any:
    """Start SUMO; returns an object with ``.vehicle``, ``.simulation``, ``.simulationStep``
    and ``.close`` (the libsumo module or a TraCI connection). Raises :class:`SumoError`."""
    if backend == "libsumo":
        try:
            import libsumo  # type: ignore[import-untyped]
        except ImportError:
            raise SumoError("sumo: libsumo is not installed (use --traci)") from None
        try:
            if libsumo.simulation.isLoaded():
                libsumo.close()
            libsumo.start(cmd)
        except Exception as exc:  # libsumo.TraCIException, FatalTraCIError
            raise SumoError(f"sumo: SUMO failed to start: {_one_line(exc)}") from None
        return libsumo
    if backend == "traci":
        try:
            import traci  # type: ignore[import-untyped]
        except ImportError:
            raise SumoError("sumo: traci is not installed") from None
        label = f"platoonlab-{os.getpid()}-{next(_labels)}"
        import subprocess

        try:
            traci.start(cmd, port=_free_port(), numRetries=CONNECT_RETRIES, label=label,
                        stdout=subprocess.DEVNULL)
        except Exception as exc:
            raise SumoError(f"sumo: SUMO failed to start ({cmd[0]}): "
                            f"{_one_line(exc)}") from None
        conn = traci.getConnection(label)
        sock = getattr(conn, "_socket", None)
        if sock is not None:
            sock.settimeout(SOCKET_TIMEOUT)
        return conn
    raise SumoError(f"sumo: unknown backend {backend!r} (libsumo or traci)")


def sumo_command(binary: str | Path, net: Path, routes: Path, step: float, seed: int,
                 extra: Sequence[str] = ()) -> list[str]:
    """The SUMO command line of a co-simulation."""
    return [str(binary), "-n", str(net), "-r", str(routes),
            "--step-length", f"{step:.17g}", "--step-method.ballistic", "true",
            "--collision.action", "none", "--collision.check-junctions", "false",
            "--time-to-teleport", "-1", "--no-step-log", "true", "--no-warnings", "true",
            "--duration-log.disable", "true", "--seed", str(int(seed)),
            "--device.emissions.probability", "0", *extra]


# --- results --------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SumoRun:
    """A SUMO co-simulation: the platoonlab result, SUMO's emissions and run information.

    Attributes
    ----------
    result : SimulationResult
        Same conventions as :func:`platoonlab.simulate` (positions in platoon coordinates).
    emissions : dict
        Per vehicle (0 = leader): SUMO's fuel (g) and CO2 (g) over the run, distance (m),
        g/km, and the emission class; plus platoon totals.
    info : dict
        Backend, step, layout, background traffic, wall time and real-time factor, ...
    """

    result: SimulationResult
    emissions: dict[str, Any]
    info: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """``result.summary()`` plus the keys ``emissions`` and ``sumo``."""
        out = self.result.summary()
        out["emissions"] = self.emissions
        out["sumo"] = self.info
        return out

    def write(self, out: str | Path) -> tuple[Path, Path]:
        """Write ``summary.json`` and ``trajectories.csv`` into ``out``."""
        out = Path(out)
        a = write_json(out / "summary.json", self.summary())
        b = self.result.to_csv(out / "trajectories.csv")
        return a, b


def _emission_table(ids: list[str], fuel: FloatArray, co2: FloatArray, dist: FloatArray,
                    eclass: list[str]) -> dict[str, Any]:
    rows = []
    for i, vid in enumerate(ids):
        km = dist[i] / 1000.0
        rows.append({"vehicle": i, "sumo_id": vid, "emission_class": eclass[i],
                     "fuel_g": float(fuel[i]), "co2_g": float(co2[i]),
                     "distance_m": float(dist[i]),
                     "fuel_g_per_km": float(fuel[i] / km) if km > 0 else None,
                     "co2_g_per_km": float(co2[i] / km) if km > 0 else None})
    return {"source": "SUMO emission model (traci.vehicle.getFuelConsumption / "
                      "getCO2Emission, integrated over each step)",
            "vehicles": rows,
            "platoon_fuel_g": float(fuel.sum()), "platoon_co2_g": float(co2.sum()),
            "followers_fuel_g": float(fuel[1:].sum()), "followers_co2_g": float(co2[1:].sum())}


def _check_net(net: Path) -> None:
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(net).getroot()
    except (OSError, ET.ParseError) as exc:
        raise SumoError(f"sumo: SUMO failed to start: cannot read network {net}: "
                        f"{_one_line(exc)}") from None
    if root.tag != "net" or not any(e.get("id") == EDGE for e in root.iter("edge")):
        raise SumoError(f"sumo: SUMO failed to start: network {net} has no edge {EDGE!r}")


# --- the co-simulation ----------------------------------------------------------------------
def run_sumo(scenario: Scenario, *, step: float = DEFAULT_STEP, traffic: float = 0.0,
             lanes: int = DEFAULT_LANES, seed: int = 42, backend: str = "libsumo",
             gui: bool = False, binary: str | Path | None = None,
             net_file: str | Path | None = None, workdir: str | Path | None = None,
             progress: Callable[[float], None] | None = None) -> SumoRun:
    """Run ``scenario`` in SUMO with platoonlab's controller driving the platoon.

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

    Raises
    ------
    SumoError
        The scenario cannot be represented in SUMO, or SUMO failed to start or hung.
    """
    if not (step > 0 and math.isfinite(step)):
        raise SumoError(f"sumo: step must be > 0 s (got {step!r})")
    if traffic < 0 or not math.isfinite(traffic):
        raise SumoError(f"sumo: traffic must be >= 0 vehicles/h/lane (got {traffic!r})")
    require_seed_model(scenario, "sumo: the co-simulation", SumoError)
    problem = compile_problem(scenario)
    layout = plan_layout(problem, lanes)
    if gui:
        backend = "traci"
    if workdir is None:
        with tempfile.TemporaryDirectory(prefix="platoonlab-sumo-") as tmp:
            return _run(problem, layout, Path(tmp), step, traffic, seed, backend, gui, binary,
                        net_file, progress)
    wd = Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    return _run(problem, layout, wd, step, traffic, seed, backend, gui, binary, net_file,
                progress)


def _run(problem: Problem, layout: Layout, wd: Path, step: float, traffic: float, seed: int,
         backend: str, gui: bool, binary: str | Path | None, net_file: str | Path | None,
         progress: Callable[[float], None] | None) -> SumoRun:
    net = Path(net_file) if net_file is not None else generate_network(wd, layout)
    if net_file is not None and backend == "libsumo":
        _check_net(net)  # a malformed net can crash in-process libsumo: refuse it first
    routes = write_routes(wd, problem, layout, traffic)
    if binary is None:
        binary = sumo_binary("sumo-gui" if gui else "sumo")
    extra = ["--start", "true", "--quit-on-end", "true"] if gui else []
    cmd = sumo_command(binary, net, routes, step, seed, extra)
    os.environ.setdefault("SUMO_HOME", str(sumo_home()))
    api = start_sumo(cmd, backend)
    try:
        return _loop(api, problem, layout, step, traffic, seed, backend, progress)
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


def _loop(api: Any, problem: Problem, layout: Layout, step: float, traffic: float, seed: int,
          backend: str, progress: Callable[[float], None] | None) -> SumoRun:
    from traci import constants as tc  # type: ignore[import-untyped]

    sc = problem.scenario
    n = problem.n_vehicles
    n_steps = int(round(sc.duration / step))
    if abs(n_steps * step - sc.duration) > 1e-6 * max(1.0, sc.duration):
        raise SumoError(f"sumo: duration {sc.duration:g} s is not a whole number of steps "
                        f"of {step:g} s")
    every = max(1, int(round(sc.solver.output_step / step)))
    ids = [vehicle_id(i) for i in range(n)]
    lane_id = f"{EDGE}_{PLATOON_LANE}"
    veh = api.vehicle

    api.simulationStep()  # inserts the platoon: this SUMO time is platoon t = 0
    present = set(veh.getIDList())
    missing = [v for v in ids if v not in present]
    if missing:
        raise SumoError(f"sumo: SUMO did not insert vehicle(s) {', '.join(missing[:5])} at "
                        "t = 0")
    var = (tc.VAR_LANEPOSITION, tc.VAR_SPEED, tc.VAR_FUELCONSUMPTION, tc.VAR_CO2EMISSION)
    for vid in ids:
        veh.setSpeedMode(vid, 0)
        veh.setLaneChangeMode(vid, 0)
        veh.subscribe(vid, var)
    eclass = [veh.getEmissionClass(vid) for vid in ids]

    def read() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        res = veh.getAllSubscriptionResults()
        rows = [res[v] for v in ids]
        return (np.array([r[tc.VAR_LANEPOSITION] for r in rows]),
                np.array([r[tc.VAR_SPEED] for r in rows]),
                np.array([r[tc.VAR_FUELCONSUMPTION] for r in rows]),
                np.array([r[tc.VAR_CO2EMISSION] for r in rows]))

    ctrl = PlatoonController(problem, step, n_steps)
    pos, _spd, _f, _c = read()
    x = pos - layout.shift
    v = problem.y0[n:2 * n].copy()
    xi = problem.y0[2 * n:].copy()
    ctrl.buffer[0] = np.concatenate([x, v, xi])
    div_pos, div_speed = divergence_thresholds(problem)
    fuel = np.zeros(n)
    co2 = np.zeros(n)
    x_start = x.copy()
    Y: list[FloatArray] = []
    U: list[FloatArray] = []
    A: list[FloatArray] = []
    T: list[float] = []
    status = 0
    stop_reason = ""
    moves = 0
    speed_mismatch = 0.0
    k = 0
    departed = 0
    wall0 = _time.perf_counter()
    while True:
        y = ctrl.buffer[k]
        _acc, u, alpha = ctrl.commands(k, y)
        if k % every == 0 or k == n_steps:
            T.append(k * step)
            Y.append(y.copy())
            U.append(u)
            A.append(alpha)
        if k == n_steps:
            break
        v1, xi1 = ctrl.vehicle_step(v, xi, u, step)
        residual = 0.5 * step * (np.minimum(v, 0.0) + np.minimum(v1, 0.0))
        for i, vid in enumerate(ids):
            veh.setSpeed(vid, max(float(v1[i]), 0.0))
            if residual[i] != 0.0:
                veh.moveTo(vid, lane_id, float(pos[i] + residual[i]))
                moves += 1
        api.simulationStep()
        departed += api.simulation.getDepartedNumber()
        pos, spd, f_rate, c_rate = read()
        fuel += f_rate * step / 1000.0  # mg/s × s → g
        co2 += c_rate * step / 1000.0
        speed_mismatch = max(speed_mismatch, float(np.abs(spd - np.maximum(v1, 0.0)).max()))
        v, xi = v1, xi1
        k += 1
        x = pos - layout.shift
        ctrl.buffer[k, :n] = x
        ctrl.buffer[k, n:2 * n] = np.where(v >= 0.0, spd, v)  # SUMO's speed where it has one
        ctrl.buffer[k, 2 * n:] = xi
        errs = np.abs(x[1:] + problem.offsets[1:] - x[0])
        if (not np.all(np.isfinite(ctrl.buffer[k])) or errs.max() > div_pos
                or np.abs(v[1:] - v[0]).max() > div_speed):
            status, stop_reason = 1, "spacing or speed error beyond the blow-up threshold"
        elif pos.max() > layout.road_length - 1.0 or pos.min() < 0.0:
            status, stop_reason = 1, "a vehicle reached an end of the SUMO road"
        if status:
            y = ctrl.buffer[k]
            _acc, u, alpha = ctrl.commands(k, y)
            T.append(k * step)
            Y.append(y.copy())
            U.append(u)
            A.append(alpha)
            break
        if progress is not None and k % 1000 == 0:
            progress(k * step)
    wall = _time.perf_counter() - wall0
    stats = SolverStats(f"sumo-{backend}", k, 0, 0, int(problem.breakpoints.size), 0.0, 0.0)
    result = finalize(problem, np.array(T), np.array(Y), np.array(U), np.array(A), status,
                      k * step, stats)
    emissions = _emission_table(ids, fuel, co2, x - x_start, eclass)
    try:
        version = str(api.getVersion()[1]) if hasattr(api, "getVersion") else ""
    except Exception:
        version = ""
    info = {
        "backend": backend, "sumo_version": version, "step_length": step,
        "position_update": "ballistic (x += dt (v_k + v_k+1)/2)",
        "dynamics": "platoonlab nonlinear model (v, xi) integrated with RK4 per step, "
                    "command held over the step; speed imposed with setSpeed (speed mode 0)",
        "lanes": layout.lanes, "platoon_lane": PLATOON_LANE, "road_length_m": layout.road_length,
        "position_shift_m": layout.shift, "traffic_veh_per_h_per_lane": traffic,
        "seed": seed, "background_vehicles": int(departed), "n_steps": k,
        "reverse_moves": moves, "max_speed_mismatch_m_s": speed_mismatch,
        "stop_reason": stop_reason, "wall_time_s": wall,
        "real_time_factor": (k * step) / wall if wall > 0 else None,
        "vehicle_steps_per_s": (k * n) / wall if wall > 0 else None,
    }
    return SumoRun(result, emissions, info)
