"""Co-simulation: SUMO moves the vehicles and supplies the world around the platoon; the
platoon's own model (the same compiled right-hand side as :func:`platoonlab.simulate`)
says how the platoon vehicles move.

Each SUMO step Δt (platoon time t_k = kΔt; the SUMO step that inserted the vehicles is
t = 0):

1. platoonlab advances the whole platoon's state y (positions, speeds, engine forces, the
   actuators' lagged inputs, controller states) from t_k to t_{k+1} with the project's
   fixed-step RK4 for delay equations (:class:`~platoonlab.simulation._reference.ReferenceRK4`:
   cubic Hermite history, steps landing on the scenario's breakpoints, standstill switches
   located inside the step). Its right-hand side is the model's compiled one
   (:meth:`~platoonlab.simulation._parts.RunParts.rhs` from
   :func:`~platoonlab.simulation._parts.prepare_run`: the followers' control law, eq. 10
   within the actuator limits, the actuator lag, eq. 8, standstill, the held packets), so
   ``sumo`` and ``simulate`` run the same equations; only what the radar sees comes from SUMO
   (:class:`RadarLoop`);
2. the new speeds are imposed on SUMO (``setSpeed``, speed mode 0, lane changes off); SUMO's
   ballistic update advances each position by Δt (v_k + v_{k+1})/2. SUMO cannot drive
   backwards: the part of a step's displacement with negative speed is applied with ``moveTo``
   on the vehicle's lane;
3. SUMO's positions (departure position + SUMO's odometer, along the route) replace the
   model's, and the packets sent in the step are recorded and those that arrived by
   t_{k+1} delivered (:func:`~platoonlab.simulation._integrator.record_beacons`,
   :func:`~platoonlab.simulation._integrator.deliver_packets`: the integrator's own code, the
   step's Hermite interpolant as its continuous extension). The packets' arrivals are
   breakpoints of the steps (:attr:`PlatoonController.cuts`), so a receiver sees a packet
   from its arrival time, as in ``simulate``.

:func:`drive_platoon` is the step loop; :class:`ModelDrive` is how the vehicles move in it
(``platoonlab sumo``); :mod:`platoonlab.sumo._plexe` has SUMO's own CC controller move the
followers instead (``--native``).
"""

from __future__ import annotations

import itertools
import math
import os
import socket
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab._io import write_json
from platoonlab.model import initial_modes
from platoonlab.model._standstill import NO_STANDSTILL, STOPPED
from platoonlab.simulation import Problem, SimulationResult, SolverStats
from platoonlab.simulation._metrics import divergence_thresholds, finalize
from platoonlab.simulation._reference import HermiteStep, ReferenceRK4
from platoonlab.sumo._errors import SumoError
from platoonlab.sumo._network import PLATOON_LANE, Layout, vehicle_id
from platoonlab.sumo._traffic import CutInReport, CutIns, RadarTarget

FloatArray = npt.NDArray[np.float64]

DEFAULT_STEP = 0.01
"""SUMO step length Δt (s)."""
MIN_STEP = 0.001
"""SUMO's smallest step length (s): below it SUMO refuses to start."""
MAX_STEP = 0.1
"""Largest step length (s) accepted: the co-simulation advances the platoon once per SUMO
step, and the seed's platoon (``paper-constant``) already backs a car up at 0.1 s (0.05 s:
ok; 0.01 s: within 9e-5 m of ``simulate``); a 5 s step ran to NaN metrics."""


def step_problem(step: object) -> str | None:
    """Why ``step`` (s) is no SUMO step length for a co-simulation, or ``None``."""
    if isinstance(step, bool) or not isinstance(step, int | float) or not math.isfinite(step):
        return "must be a number of seconds"
    if not MIN_STEP <= step <= MAX_STEP:
        return (f"must be in {MIN_STEP:g} … {MAX_STEP:g} s (SUMO's smallest step; the largest "
                "the platoon is integrated accurately with)")
    return None


DEFAULT_LANES = 3
CONNECT_RETRIES = 20
"""TraCI connection attempts (1 s apart) before SUMO counts as failed to start."""
SOCKET_TIMEOUT = 60.0
"""Seconds a TraCI call may block before SUMO counts as hung."""
_labels = itertools.count()


# --- the platoon's model in the co-simulation ----------------------------------------------
class RadarLoop:
    """The right-hand side ``fun(t, y, z, left) -> (dy, signals)`` the co-simulation
    integrates: the model's compiled one (``parts.rhs``), except that a follower whose radar
    sees another vehicle than its platoon predecessor (a cut-in vehicle, ``targets``) gets its
    rates from a second evaluation in which the predecessor's position and speed are what the
    radar measures: the gap to the target's rear and the target's speed.

    This relies only on what a law measures on board (docs/controllers.md): the gap
    x_{i−1} − x_i − L_{i−1} and the speed v_{i−1} of the vehicle ahead are read from the
    state, everything of the predecessor it *receives* from the delayed state or the held
    packets, which are left alone; a vehicle's rates depend on its own states, its command
    and what it received only. So the follower's components (every n-th entry of the state
    from its index: x, v, ξ, the lagged input, its controller states) are exact, and the other
    vehicles' rates come from the first evaluation.
    """

    # The arrays returned are not to be modified (the last evaluation is kept and handed out
    # again for the same arguments).
    def __init__(self, parts: Any, lengths: FloatArray, width: int) -> None:
        self.parts = parts
        self.mode = parts.run.mode
        """The vehicles' standstill modes, shared with the compiled right-hand side."""
        self.lengths = lengths
        self.n = n = lengths.size
        self.width = width
        self._targets: dict[int, RadarTarget] = {}
        self._columns = {i: np.arange(i, width, n) for i in range(1, n)} if width % n == 0 \
            else None
        self._last: tuple[Any, ...] | None = None
        """The last evaluation (t, left, y, z, dy, signals, standstill modes): the
        co-simulation records the signals at t_k, and the next step starts with the same
        evaluation."""

    @property
    def targets(self) -> dict[int, RadarTarget]:
        """Follower → what its radar sees instead of its platoon predecessor."""
        return self._targets

    @targets.setter
    def targets(self, value: dict[int, RadarTarget]) -> None:
        if value != self._targets:
            self._last = None  # another right-hand side
        self._targets = value

    def check_targets(self) -> None:
        """Raise :class:`SumoError` if the state's layout does not let the followers' own
        components be told apart (a law whose controller states are not one per vehicle)."""
        if self._columns is None:
            raise SumoError(f"sumo: cut-ins need one controller state per vehicle (the state "
                            f"has {self.width} entries for {self.n} vehicles)")

    def __call__(self, t: float, y: FloatArray, z: FloatArray, left: bool = False
                 ) -> tuple[FloatArray, FloatArray]:
        last = self._last
        if (last is not None and last[0] == t and last[1] == left and np.array_equal(last[2], y)
                and (z is y or np.array_equal(last[3], z))
                and np.array_equal(last[6], self.mode)):  # the sample, then the step's k1
            return last[4], last[5]
        dy, sig = self._evaluate(t, y, z, left)
        self._last = (t, left, y.copy(), z if z is y else z.copy(), dy, sig, self.mode.copy())
        return dy, sig

    def _evaluate(self, t: float, y: FloatArray, z: FloatArray, left: bool
                  ) -> tuple[FloatArray, FloatArray]:
        parts = self.parts
        dy = parts.rhs(t, left, y, z)
        sig = parts.signals.copy()
        n = self.n
        for i, target in self.targets.items():
            seen = y.copy()
            seen[i - 1] = target.rear_at(t) + self.lengths[i - 1]
            seen[n + i - 1] = target.speed
            dy_seen = parts.rhs(t, left, seen, z)
            assert self._columns is not None
            cols = self._columns[i]
            dy[cols] = dy_seen[cols]
            sig[:, i] = parts.signals[:, i]
        return dy, sig


def hermite_coefficients(piece: HermiteStep, out: FloatArray) -> None:
    """The step's cubic Hermite interpolant in the integrator's continuous-extension layout
    (``out`` of shape (5, dim): y0 + s(Δ + (1−s)(b + s(c + (1−s)d))), d = 0), so that the
    integrator's functions read it (:func:`~platoonlab.simulation._integrator.eval_dense`)."""
    diff = piece.y1 - piece.y0
    b = piece.h * piece.f0 - diff
    out[0] = piece.y0
    out[1] = diff
    out[2] = b
    out[3] = diff - piece.h * piece.f1 - b
    out[4] = 0.0


class PlatoonController:
    """The platoon's model over a co-simulation: the compiled parts of a run
    (:func:`~platoonlab.simulation._parts.prepare_run`), the RK4 integrator stepping them
    from SUMO step to SUMO step, and the packets of sampled communication.

    Parameters
    ----------
    problem : Problem
    step : float
        SUMO's step Δt, s.
    n_steps : int
        Steps of the run (the size of :attr:`buffer`).
    modes : array of int, optional
        The vehicles' initial standstill modes (default: the scenario's).
    """

    def __init__(self, problem: Problem, step: float, n_steps: int,
                 modes: Any = None) -> None:
        from platoonlab.simulation._simulate import compiled_parts

        self.problem = problem
        self.model = model = problem.model
        self.n = problem.n_vehicles
        self.h = step
        self.width = int(problem.y0.size)
        self.delay = problem.delay
        self.buffer = np.empty((n_steps + 1, self.width))
        """The states at the SUMO steps (row k: t_k), as SUMO and the model left them."""
        if modes is None:
            modes = initial_modes(model, problem.scenario.actuator.standstill)
        self.parts = compiled_parts(problem, model, np.zeros(0), modes)  # with its law
        lengths = np.array([p.length for p in problem.vehicles])
        self.loop = RadarLoop(self.parts, lengths, self.width)
        self.solver = ReferenceRK4(problem, step, fun=self.loop)
        self.sampled = bool(model.packets.sampled)
        self.cuts = np.asarray(problem.breakpoints, float)
        """Where the steps land: the breakpoints (with sampled communication, the packets'
        arrivals among them)."""
        self._plan: Any = None
        self._events = 0
        self._next_beacon = math.inf
        self.horizon = float(self.delay.max_value)

    def start(self) -> None:
        """The held packets before the first arrival (every link's sender at t = 0)."""
        if not self.sampled:
            return
        from platoonlab.simulation._integrator import initial_packets
        from platoonlab.simulation._simulate import loop_plan

        self._plan = loop_plan(self.problem, self.model, np.zeros(0), (math.inf, math.inf))
        run = self.parts.run
        initial_packets(self.parts.ops, self._plan, run.held, run.sent)
        self._next_beacon = self._beacon_due()

    @property
    def y(self) -> FloatArray:
        """The current state."""
        return self.solver.y

    @property
    def mode(self) -> Any:
        """The vehicles' standstill modes (shared with the compiled right-hand side)."""
        return self.loop.mode

    def commands(self, k: int, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(a m/s², u m/s³, α N) of every vehicle at t_k in the state ``y``, the delayed state
        read from the integrator's history."""
        dy, sig = self.solver.evaluate(k * self.h, y)
        return dy[self.n:2 * self.n], sig[0].copy(), sig[1].copy()

    def signals(self, k: int, y: FloatArray) -> FloatArray:
        """The signals at t_k in state ``y``: rows u (m/s³), α (N), saturation flags."""
        return self.solver.evaluate(k * self.h, y)[1]

    def advance(self, t_next: float) -> None:
        """Integrate the model from its time to ``t_next`` (s), landing on the breakpoints in
        between (and on standstill switches, which the integrator locates); after each step
        the packets sent in it are recorded and those arrived by its end delivered, as the
        integrator does."""
        s = self.solver
        while s.t < t_next - 1e-12 * max(1.0, t_next):
            j = int(np.searchsorted(self.cuts, s.t * (1.0 + 1e-13) + 1e-14, side="right"))
            target = min(float(self.cuts[j]), t_next) if j < self.cuts.size else t_next
            s.step(target)
            if self.sampled:
                self._packets(s.steps[-1], s.t)

    def observe(self, k: int, positions: FloatArray) -> FloatArray:
        """After SUMO's step to t_k: SUMO's ``positions`` (platoon coordinates, m) replace
        the model's (as does whatever the caller wrote into :attr:`y` before: ``--native``'s
        followers' states). Returns the buffer row of t_k."""
        s = self.solver
        y = s.y
        y[:self.n] = positions
        if s.steps:
            s.steps[-1].y1[:] = y
        s.forget(k * self.h - self.horizon - 2.0 * self.h)
        self.buffer[k] = y
        return y

    def _packets(self, piece: HermiteStep, t_new: float) -> None:
        """Record the beacons sent in the step ``piece`` and deliver the packets arrived by
        ``t_new`` (s), with the integrator's own functions."""
        from platoonlab.simulation._integrator import deliver_packets, record_beacons

        run = self.parts.run
        pk = self.model.packets
        limit = t_new * (1.0 + 1e-13) + 1e-13
        if self._next_beacon <= limit:  # the compiled calls only when something is due
            hermite_coefficients(piece, run.ring_coef[0])
            record_beacons(self.parts.ops, self._plan, run, piece.t0, piece.h, t_new, 0)
            self._next_beacon = self._beacon_due()
        if self._events < pk.arrival.size and pk.arrival[self._events] <= limit:
            self._events = deliver_packets(pk, t_new, self._events, run.samples, run.held)

    def _beacon_due(self) -> float:
        """The time of the next beacon any vehicle sends (s; inf: none)."""
        send = self.model.packets.send_times
        k = self.parts.run.next_send
        left = k < send.shape[1]
        return float(send[left, k[left]].min()) if left.any() else math.inf

    def delayed(self, theta: float, k: int) -> FloatArray:
        """State at θ (s) from the buffer (rows 0..k, linear between steps; the model's
        history before t = 0): what ``--native``'s followers receive."""
        from platoonlab.model import history_state

        if theta <= 0.0:
            out = np.empty(self.width)
            history_state(self.model.history, self.n, theta, out)
            return out
        j = theta / self.h
        k0 = min(int(math.floor(j)), k)
        if k0 >= k:
            return self.buffer[k]  # type: ignore[no-any-return]
        w = j - k0
        return (1.0 - w) * self.buffer[k0] + w * self.buffer[k0 + 1]  # type: ignore[no-any-return]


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


def sumo_command(binary: str | Path, net: Path, routes: Path | Sequence[Path], step: float,
                 seed: int, extra: Sequence[str] = ()) -> list[str]:
    """The SUMO command line of a co-simulation (``routes``: one route file or several)."""
    files = [routes] if isinstance(routes, str | Path) else list(routes)
    return [str(binary), "-n", str(net), "-r", ",".join(str(f) for f in files),
            "--step-length", f"{step:.17g}", "--step-method.ballistic", "true",
            "--collision.action", "none", "--collision.check-junctions", "false",
            "--time-to-teleport", "-1", "--no-step-log", "true", "--no-warnings", "true",
            "--duration-log.disable", "true", "--seed", str(int(seed)),
            "--device.emissions.probability", "0", *extra]


# --- results --------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SumoRun:
    """A SUMO co-simulation: the platoonlab result, SUMO's emissions, the cut-ins and run
    information.

    Attributes
    ----------
    result : SimulationResult
        Same conventions as :func:`platoonlab.simulate` (positions in platoon coordinates:
        along the route).
    emissions : dict
        Per vehicle (0 = leader): SUMO's fuel (g) and CO2 (g) over the run, distance (m),
        g/km, and the emission class; plus platoon totals.
    info : dict
        Backend, step, network, traffic, wall time and real-time factor, ...
    cut_ins : tuple of CutInReport
        Every ``[[traffic.cut_in]]`` and the platoon's reaction to it.
    """

    result: SimulationResult
    emissions: dict[str, Any]
    info: dict[str, Any] = field(default_factory=dict)
    cut_ins: tuple[CutInReport, ...] = ()

    @property
    def collided_with_traffic(self) -> bool:
        """Whether a platoon vehicle collided with a cut-in vehicle."""
        return any(c.collided for c in self.cut_ins)

    def summary(self) -> dict[str, Any]:
        """``result.summary()`` plus the keys ``emissions``, ``sumo`` and ``traffic`` (the
        cut-ins)."""
        out = self.result.summary()
        out["emissions"] = self.emissions
        out["sumo"] = self.info
        out["traffic"] = {"cut_ins": [c.to_dict() for c in self.cut_ins]}
        return out

    def write(self, out: str | Path) -> tuple[Path, Path]:
        """Write ``summary.json`` and ``trajectories.csv`` into ``out`` (a directory, or absent
        and then created); a file of those names that platoonlab did not write there is not
        replaced: an :class:`~platoonlab.errors.ArgumentError` before anything is written
        (:func:`~platoonlab._outdir.prepare_writes`)."""
        from platoonlab._outdir import prepare_writes

        owned = prepare_writes(out, ("summary.json", "trajectories.csv"), "SumoRun.write",
                               "out")
        a = write_json(owned.directory / "summary.json", self.summary())
        b = self.result.to_csv(owned.directory / "trajectories.csv")
        owned.wrote(a)
        owned.wrote(b)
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


# --- the co-simulation's step --------------------------------------------------------------
@dataclass
class Observation:
    """What SUMO reports after a step: positions along the route (platoon coordinates, m),
    speeds (m/s), accelerations (m/s²), lanes and positions on them (m)."""

    position: FloatArray
    speed: FloatArray
    acceleration: FloatArray
    lane: list[str]
    lane_position: FloatArray


class ModelDrive:
    """platoonlab's model drives every platoon vehicle (``platoonlab sumo``).

    Each step: the model advanced to the step's end and the speeds imposed on SUMO
    (:meth:`move`); after SUMO's step, SUMO's positions handed back to the model
    (:meth:`observe`).
    """

    dynamics = ("platoonlab's model (the compiled closed-loop right-hand side of simulate: "
                "law, actuator limits and lag, eq. 8/10, standstill, held packets) integrated "
                "by RK4 with Hermite history over each SUMO step; speeds imposed with "
                "setSpeed (speed mode 0), positions from SUMO")

    def __init__(self, api: Any, problem: Problem, ctrl: PlatoonController, ids: list[str]
                 ) -> None:
        self.api = api
        self.problem = problem
        self.ctrl = ctrl
        self.ids = ids
        self.n = problem.n_vehicles
        self.moves = 0
        self.speed_mismatch = 0.0

    def start(self) -> None:
        """Configure the inserted vehicles (speed mode 0: no SUMO safety checks)."""
        for vid in self.ids:
            self.api.vehicle.setSpeedMode(vid, 0)
        self.ctrl.start()

    def signals(self, k: int, y: FloatArray) -> FloatArray:
        """The recorded signals at t_k in state ``y``: rows u (m/s³), α (N), saturation."""
        return self.ctrl.signals(k, y)

    def move(self, k: int, obs: Observation) -> None:
        """Advance the model to t_{k+1} and impose the new speeds on SUMO (the part of the
        step's displacement with negative speed with ``moveTo``)."""
        n = self.n
        v = self.ctrl.y[n:2 * n].copy()
        self.ctrl.advance((k + 1) * self.ctrl.h)
        v1 = self.ctrl.y[n:2 * n]
        residual = 0.5 * self.ctrl.h * (np.minimum(v, 0.0) + np.minimum(v1, 0.0))
        veh = self.api.vehicle
        for i, vid in enumerate(self.ids):
            veh.setSpeed(vid, max(float(v1[i]), 0.0))
            if residual[i] != 0.0:
                self._reverse(i, obs, float(residual[i]))

    def _reverse(self, i: int, obs: Observation, back: float) -> None:
        pos = float(obs.lane_position[i]) + back
        if pos < 0.0:
            raise SumoError(f"sumo: vehicle {i} backs up across the start of lane "
                            f"{obs.lane[i]}; SUMO cannot move it back there (set [actuator] "
                            "standstill = true: cars stop instead of reversing)")
        self.api.vehicle.moveTo(self.ids[i], obs.lane[i], pos)
        self.moves += 1

    def observe(self, k: int, obs: Observation) -> FloatArray:
        """The state at t_k: SUMO's positions, the model's other states."""
        n = self.n
        model_speed = np.maximum(self.ctrl.y[n:2 * n], 0.0)
        self.speed_mismatch = max(self.speed_mismatch,
                                  float(np.abs(obs.speed - model_speed).max()))
        return self.ctrl.observe(k, obs.position)

    def info(self) -> dict[str, Any]:
        """Run information for ``summary.json``'s ``sumo`` block."""
        return {"dynamics": self.dynamics, "reverse_moves": self.moves,
                "max_speed_mismatch_m_s": self.speed_mismatch}


def _subscribed() -> tuple[int, ...]:
    from traci import constants as tc  # type: ignore[import-untyped]

    return (tc.VAR_DISTANCE, tc.VAR_SPEED, tc.VAR_ACCELERATION, tc.VAR_LANE_ID,
            tc.VAR_LANEPOSITION, tc.VAR_FUELCONSUMPTION, tc.VAR_CO2EMISSION)


@dataclass
class _Recorder:
    """The samples of a run (every ``every`` steps)."""

    n: int
    T: list[float] = field(default_factory=list)
    Y: list[FloatArray] = field(default_factory=list)
    U: list[FloatArray] = field(default_factory=list)
    A: list[FloatArray] = field(default_factory=list)
    S: list[FloatArray] = field(default_factory=list)
    STOP: list[FloatArray] = field(default_factory=list)

    def add(self, t: float, y: FloatArray, sig: FloatArray, mode: Any) -> None:
        self.T.append(t)
        self.Y.append(y.copy())
        self.U.append(sig[0].copy())
        self.A.append(sig[1].copy())
        self.S.append(sig[2] > 0.5)
        self.STOP.append(np.asarray(mode) == STOPPED)


def drive_platoon(api: Any, problem: Problem, layout: Layout, step: float,
                  make_drive: Callable[..., ModelDrive], backend: str = "libsumo",
                  progress: Callable[[float], None] | None = None,
                  cut_ins: CutIns | None = None, modes: Any = None
                  ) -> tuple[SimulationResult, dict[str, Any], dict[str, Any]]:
    """Run the started SUMO (``api``) over the scenario, ``make_drive(api, problem, ctrl, ids)``
    moving the platoon, ``cut_ins`` the vehicles cutting into it; returns (result, emissions,
    run information)."""
    sc = problem.scenario
    n = problem.n_vehicles
    n_steps = int(round(sc.duration / step))
    if abs(n_steps * step - sc.duration) > 1e-6 * max(1.0, sc.duration):
        raise SumoError(f"sumo: duration {sc.duration:g} s is not a whole number of steps "
                        f"of {step:g} s")
    every = max(1, int(round(sc.solver.output_step / step)))
    ids = [vehicle_id(i) for i in range(n)]
    veh = api.vehicle

    api.simulationStep()  # inserts the platoon: this SUMO time is platoon t = 0
    present = set(veh.getIDList())
    missing = [v for v in ids if v not in present]
    if missing:
        raise SumoError(f"sumo: SUMO did not insert vehicle(s) {', '.join(missing[:5])} at "
                        "t = 0")
    from traci import constants as tc

    for vid in ids:
        veh.setLaneChangeMode(vid, 0)
        veh.subscribe(vid, _subscribed())
    eclass = [veh.getEmissionClass(vid) for vid in ids]
    x0 = problem.y0[:n].copy()

    def read() -> tuple[Observation, FloatArray, FloatArray]:
        res = veh.getAllSubscriptionResults()
        rows = [res[v] for v in ids]

        def column(key: int) -> FloatArray:
            return np.array([r[key] for r in rows], dtype=float)

        obs = Observation(x0 + column(tc.VAR_DISTANCE), column(tc.VAR_SPEED),
                          column(tc.VAR_ACCELERATION), [r[tc.VAR_LANE_ID] for r in rows],
                          column(tc.VAR_LANEPOSITION))
        return obs, column(tc.VAR_FUELCONSUMPTION), column(tc.VAR_CO2EMISSION)

    ctrl = PlatoonController(problem, step, n_steps, modes)
    if cut_ins is not None and cut_ins.cuts:
        ctrl.loop.check_targets()
    obs, _f, _c = read()
    drive = make_drive(api, problem, ctrl, ids)
    drive.start()
    y = ctrl.observe(0, obs.position)
    div_pos, div_speed = divergence_thresholds(problem)
    fuel = np.zeros(n)
    co2 = np.zeros(n)
    rec = _Recorder(n)
    status = 0
    stop_reason = ""
    k = 0
    departed = 0
    wall0 = _time.perf_counter()
    while True:
        if k % every == 0 or k == n_steps or status:
            rec.add(k * step, y, drive.signals(k, y), ctrl.mode)
        if k == n_steps or status:
            break
        drive.move(k, obs)
        if cut_ins is not None:
            cut_ins.before_step(k * step, obs.position, obs.speed)
        api.simulationStep()
        departed += api.simulation.getDepartedNumber()
        obs, f_rate, c_rate = read()
        fuel += f_rate * step / 1000.0  # mg/s × s → g
        co2 += c_rate * step / 1000.0
        k += 1
        y = drive.observe(k, obs)
        if cut_ins is not None:
            cut_ins.after_step(k * step, obs.position, obs.speed, obs.acceleration)
            ctrl.loop.targets = cut_ins.radar_targets(k * step, obs.position)
        status, stop_reason = _check(problem, layout, y, obs, (div_pos, div_speed))
        if progress is not None and k % 1000 == 0:
            progress(k * step)
    wall = _time.perf_counter() - wall0
    stats = SolverStats(f"sumo-{backend}", k, 0, 0, int(problem.breakpoints.size), 0.0, 0.0)
    switches = np.array(ctrl.solver.switches, dtype=float).reshape(-1, 3)
    result = finalize(problem, np.array(rec.T), np.array(rec.Y), np.array(rec.U),
                      np.array(rec.A), status, k * step, stats,
                      saturated=np.array(rec.S, dtype=bool).reshape(-1, n),
                      reason=stop_reason,
                      standstill=(np.array(rec.STOP, dtype=bool).reshape(-1, n), switches))
    emissions = _emission_table(ids, fuel, co2, obs.position - x0, eclass)
    try:
        version = str(api.getVersion()[1]) if hasattr(api, "getVersion") else ""
    except Exception:
        version = ""
    info = {
        "backend": backend, "sumo_version": version, "step_length": step,
        "position_update": "ballistic (x += dt (v_k + v_k+1)/2)", **drive.info(),
        "network": layout.network, "route_edges": len(layout.edges), "lanes": layout.lanes,
        "platoon_lane": PLATOON_LANE, "road_length_m": layout.road_length,
        "position_shift_m": layout.shift, "background_vehicles": int(departed),
        "n_steps": k, "stop_reason": stop_reason,
        "wall_time_s": wall, "real_time_factor": (k * step) / wall if wall > 0 else None,
        "vehicle_steps_per_s": (k * n) / wall if wall > 0 else None,
    }
    return result, emissions, info


def _check(problem: Problem, layout: Layout, y: FloatArray, obs: Observation,
           thresholds: tuple[float, float]) -> tuple[int, str]:
    """(1, why) if the run must stop: errors beyond the blow-up thresholds, or a vehicle at an
    end of the route; else (0, "")."""
    n = problem.n_vehicles
    x = y[:n]
    errs = x[1:] + problem.offsets[1:] - x[0]
    speed = y[n:2 * n]
    spread = speed[1:] - speed[0]
    finite = bool(np.isfinite(y[2 * n:3 * n]).all())  # NaN positions or speeds fail below
    if not (finite and max(errs.max(), -errs.min()) <= thresholds[0]
            and max(spread.max(), -spread.min()) <= thresholds[1]):
        return 1, "spacing or speed error beyond the blow-up threshold"
    if obs.position.max() + layout.shift > layout.road_length - 1.0 \
            or obs.position.min() + layout.shift < 0.0:
        return 1, "a vehicle reached an end of the SUMO route"
    return 0, ""


def follower_modes(problem: Problem) -> Any:
    """Standstill modes with the followers' switched off (``--native``: SUMO moves them; the
    model only advances the leader)."""
    modes = initial_modes(problem.model, problem.scenario.actuator.standstill)
    modes[1:] = NO_STANDSTILL
    return modes
