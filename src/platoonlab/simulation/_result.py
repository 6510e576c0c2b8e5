"""Typed results of a simulation, their metrics and export (CSV, NetCDF).

A :class:`SimulationResult` holds the sampled signals and the run's outcome (status, collisions,
divergence); its ``metrics`` and ``energy`` are derived from those samples on first access and
kept (:class:`_Lazy`), so that :func:`platoonlab.simulate` costs about its integration.
"""

from __future__ import annotations

import html
import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, Literal, TypeVar, overload

import numpy as np
import numpy.typing as npt

from platoonlab._args import check_plot_options, got, require_path, require_text
from platoonlab._files import input_problem
from platoonlab._io import atomic_path
from platoonlab.errors import ArgumentError
from platoonlab.simulation._energy import EnergyReport, energy_report
from platoonlab.simulation._plausibility import Plausibility, check_plausibility
from platoonlab.simulation._run_metrics import Metrics, compute_metrics
from platoonlab.simulation._samples import read_only

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr

    from platoonlab.scenarios import Scenario
    from platoonlab.simulation._fallback import FallbackEvent
    from platoonlab.simulation._samples import SampledSignals
    from platoonlab.simulation._spacing import Spacing
    from platoonlab.vehicles import VehicleParameters

__all__ = ["CSV_COLUMNS", "CollisionEvent", "Metrics", "SimulationResult", "SolverStats",
           "StandstillEvent"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Status = Literal["ok", "collision", "diverged", "overflow", "max_steps", "step_underflow"]
T = TypeVar("T")

CSV_COLUMNS = ("time", "vehicle", "position", "speed", "acceleration", "command", "throttle",
               "gap")


@dataclass(frozen=True)
class CollisionEvent:
    """Two consecutive vehicles overlap: ``gap`` < 0 from ``time`` on.

    Attributes
    ----------
    front, rear : int
        Vehicle indices (0 = leader); ``rear = front + 1``.
    time : float
        First time (s) the bumper-to-bumper gap is negative (linear interpolation between
        samples).
    min_gap : float
        The most negative gap during this overlap, m.
    """

    front: int
    rear: int
    time: float
    min_gap: float


@dataclass(frozen=True)
class StandstillEvent:
    """A vehicle stops (its speed reaches 0, the brakes hold it) or moves off again (its
    drivetrain's acceleration turns positive), located by the integrator (``[actuator]
    standstill``).

    Attributes
    ----------
    time : float
        When, s.
    vehicle : int
        Vehicle index (0 = leader).
    kind : {"stop", "start"}
    """

    time: float
    vehicle: int
    kind: Literal["stop", "start"]


@dataclass(frozen=True)
class SolverStats:
    """What the integrator did: accepted and rejected steps, overlap passes, breakpoints,
    tolerances, and (``n_event_retakes``) the rejected steps that were retaken to end at a
    standstill switch."""

    method: str
    n_steps: int
    n_rejected: int
    n_iterations: int
    n_breakpoints: int
    rtol: float
    atol: float
    n_event_retakes: int = 0


class _Lazy(Generic[T]):
    """A value derived from an instance on first access and kept in its ``__dict__``.

    Like :class:`functools.cached_property` (a non-data descriptor: once computed, the stored
    value shadows it), without 3.11's lock shared by all instances. It writes ``__dict__``
    directly, so it works on frozen dataclasses; the stored value is pickled and copied with the
    instance, and :func:`dataclasses.replace` (which builds a new instance from the fields)
    derives it afresh. Computing is deterministic: two threads racing compute the same value.
    """

    def __init__(self, func: Callable[[Any], T]) -> None:
        self.func = func
        self.name = func.__name__
        self.__doc__ = func.__doc__

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    @overload
    def __get__(self, instance: None, owner: type | None = None) -> _Lazy[T]: ...

    @overload
    def __get__(self, instance: object, owner: type | None = None) -> T: ...

    def __get__(self, instance: object | None, owner: type | None = None) -> T | _Lazy[T]:
        if instance is None:
            return self
        value = self.func(instance)
        read_only(value)
        instance.__dict__[self.name] = value
        return value

    def evaluated(self, instance: object) -> bool:
        """Whether ``instance`` already holds the value."""
        return self.name in vars(instance)


class _LazyField(_Lazy[T]):
    """A :class:`_Lazy` value that is also an init field of its dataclass (a data
    descriptor): given to the constructor (or to :func:`dataclasses.replace`), it is kept;
    left out, it is derived on first access."""

    @overload
    def __get__(self, instance: None, owner: type | None = None) -> _LazyField[T]: ...

    @overload
    def __get__(self, instance: object, owner: type | None = None) -> T: ...

    def __get__(self, instance: object | None, owner: type | None = None
                ) -> T | _LazyField[T]:
        if instance is None:
            return self
        if self.name in instance.__dict__:
            return instance.__dict__[self.name]  # type: ignore[no-any-return]
        return super().__get__(instance, owner)

    def __set__(self, instance: object, value: T | _LazyField[T]) -> None:
        if value is not self:  # the field's default (left out): derived on first access
            instance.__dict__[self.name] = value


def output_file(value: Any, function: str) -> Path:
    """``value`` as the path of a file a writer may create or replace: a ``str`` or path,
    not empty, without NUL, not ending with a separator, not an existing directory or
    non-regular file (a device, a FIFO, a socket), in a directory that exists (none is
    created); a symbolic link stands for the file it points to (which is written: the link
    stays).

    Raises
    ------
    ArgumentError
        Naming ``function`` and ``path``.
    """
    text = os.fspath(require_path(value, function, "path"))
    if not text or "\0" in text:
        raise ArgumentError(function, "path", f"must be a file name, {got(value)}")
    if text.endswith(os.sep) or (os.altsep is not None and text.endswith(os.altsep)):
        raise ArgumentError(function, "path", f"{text} ends with a separator (a directory); "
                                              "give the file's name")
    path = Path(text)
    if path.is_symlink():  # the file it points to is written; the link stays a link
        path = Path(os.path.realpath(path))
    problem = input_problem(path)  # what an existing path is, as input files are told apart
    if problem not in (None, "no such file"):
        raise ArgumentError(function, "path", f"{text} {problem}; refusing to replace it")
    if not path.parent.is_dir():
        raise ArgumentError(function, "path", f"directory {path.parent} does not exist")
    return path


def _gap(result: SimulationResult) -> FloatArray:
    """x_{i−1} − x_i − L_{i−1}, m (shape (time, follower)), derived on first access unless
    given."""
    return result.spacing.gap(result.position)


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """The outcome of :func:`platoonlab.simulate`.

    Arrays have shape (time, vehicle) with vehicle 0 the leader, except ``gap``,
    ``spacing_error`` and ``position_error`` which have shape (time, follower): column ``i − 1``
    belongs to follower ``i``.

    ``metrics`` and ``energy``, and the signals derived from the recorded samples
    (``acceleration``, ``throttle``, ``engine_force``, ``spacing_error``,
    ``position_error``), are computed on first access and then kept (a run pays only for what
    is read: at 10,000 followers each is 80 MB); everything else is set when the run ends.

    Attributes
    ----------
    scenario : Scenario
    time : ndarray
        Sample times, s.
    position, speed, acceleration : ndarray
        m, m/s, m/s².
    command : ndarray
        u = ȧ commanded (m/s³): eq. (13) for followers, the leader's jerk profile for vehicle 0.
    throttle : ndarray
        α of the feedback linearisation (eq. 10), N.
    engine_force : ndarray
        ξ, specific engine force, m/s².
    gap : ndarray
        Bumper-to-bumper gap to the vehicle ahead, x_{i−1} − x_i − L_{i−1}, m.
    spacing_error : ndarray
        gap − R − h v_i, m (h = ``scenario.spacing_headway``, 0 for the seed's constant spacing).
    position_error : ndarray
        x_i + s_i + h i v_i − x_L: offset from the slot assigned relative to the leader (the
        seed's x̃ for h = 0), m.
    status : {"ok", "collision", "diverged", "overflow", "max_steps", "step_underflow"}
        ``ok``: completed; ``collision``: completed with a negative gap; ``diverged``: growth
        that persists (the linear loop's rightmost root in the right half-plane, or an error
        envelope growing to the end); ``overflow``: errors beyond 1e150, past what double
        precision carries, without evidence of divergence (e.g. a stable loop's huge
        transient); ``max_steps`` / ``step_underflow``: the solver ran out of steps or its step
        vanished. Any status but ``ok`` and ``collision`` takes precedence over
        ``collision``. How each is decided: ``docs/reliability.md``, "## Statuses".
    collisions : tuple of CollisionEvent
    diverged_time : float or None
        When the run was declared diverged or the integrator stopped (``overflow``,
        ``max_steps``, ``step_underflow``), s.
    divergence_reason : str
    stats : SolverStats
    samples : SampledSignals
        The samples as the integrator recorded them (:mod:`platoonlab.simulation._samples`),
        which ``acceleration``, ``throttle`` and ``engine_force`` are derived from.
    spacing : Spacing
        The lengths, slot offsets and spacing policy ``spacing_error`` and
        ``position_error`` are derived with (:mod:`platoonlab.simulation._spacing`).
    growth_rate : float
        Growth rate of the error envelope over the second half of the run, 1/s, as the
        divergence classification measured it (``metrics.growth_rate``; NaN for < 24 samples).
    vehicles : tuple of VehicleParameters
        The true parameters of each vehicle (vehicle 0 the leader), which ``energy`` uses.
    saturated : ndarray of bool or None
        Shape (time, vehicle): whether the vehicle's actuator was at a limit at the sample, as
        reported by the integrator (``None`` if it did not report it).
    stopped : ndarray of bool or None
        Shape (time, vehicle): whether the vehicle stood at the sample (standstill, ``[actuator]
        standstill``; its speed and acceleration are 0, its drivetrain's state ``engine_force``
        keeps following the command). ``None`` if no vehicle stood.
    standstill_events : tuple of StandstillEvent
        Every stop and start, in time order.
    fallback_events : tuple of FallbackEvent
        Every switch of a follower to its fallback and back (``[controller] fallback``), in
        time order.
    metrics : Metrics
        Summary numbers (``docs/metrics.md``); computed on first access.
    plausibility : Plausibility
        The followers' peaks against a passenger car's limits; computed on first access.
    energy : EnergyReport or None
        Tractive, braking and aerodynamic energy and the fuel estimate per vehicle and for the
        platoon (post-processing, ``simulation/_energy.py``), computed on first access;
        ``None`` only for a result built without ``vehicles``.
    """

    scenario: Scenario
    time: FloatArray
    position: FloatArray
    speed: FloatArray
    command: FloatArray
    status: Status
    collisions: tuple[CollisionEvent, ...]
    diverged_time: float | None
    divergence_reason: str
    stats: SolverStats
    samples: SampledSignals
    """The samples the vehicle signals are derived from on first access (``acceleration``,
    ``throttle``, ``engine_force``)."""
    spacing: Spacing
    """How ``spacing_error`` and ``position_error`` are derived (on first access)."""
    growth_rate: float = math.nan
    vehicles: tuple[VehicleParameters, ...] = ()
    saturated: BoolArray | None = None
    stopped: BoolArray | None = None
    standstill_events: tuple[StandstillEvent, ...] = ()
    fallback_events: tuple[FallbackEvent, ...] = ()
    gap: _LazyField[FloatArray] = _LazyField(_gap)

    def __post_init__(self) -> None:
        read_only(self.time, self.position, self.speed, self.command, self.saturated,
                  self.stopped, self.__dict__.get("gap"))

    @_Lazy
    def acceleration(self) -> FloatArray:
        """a, m/s² (0 where the vehicle stood)."""
        return self.samples.acceleration()

    @_Lazy
    def throttle(self) -> FloatArray:
        """α of the feedback linearisation (eq. 10), N."""
        return self.samples.throttle()

    @_Lazy
    def engine_force(self) -> FloatArray:
        """ξ, specific engine force, m/s²."""
        return self.samples.engine_force()

    @_Lazy
    def spacing_error(self) -> FloatArray:
        """gap − R − h v_i, m (shape (time, follower))."""
        return self.spacing.spacing_error(self.gap, self.speed)

    @_Lazy
    def position_error(self) -> FloatArray:
        """x_i + s_i + h i v_i − x_L, m (shape (time, follower))."""
        return self.spacing.position_error(self.position, self.speed)

    @_Lazy
    def metrics(self) -> Metrics:
        """Summary numbers of the run (``docs/metrics.md``), computed on first access."""
        return compute_metrics(self.time, self.gap, self.spacing_error, self.acceleration,
                               self.command, tol=self.scenario.settling_tolerance,
                               growth=self.growth_rate, speed=self.speed,
                               saturated=self._saturation_flags())

    @_Lazy
    def plausibility(self) -> Plausibility:
        """The followers' peak acceleration, deceleration and |jerk| against the scenario's
        passenger-car limits (``[metrics] plausible_*``), computed on first access; a run
        beyond them stays ``ok`` and is flagged (``summary()["warnings"]``)."""
        return check_plausibility(self.time, self.acceleration, self.scenario.plausibility)

    @_Lazy
    def energy(self) -> EnergyReport | None:
        """Energy and fuel estimate (``docs/metrics.md``), computed on first access; ``None``
        without ``vehicles``."""
        if not self.vehicles:
            return None
        return energy_report(self.time, self.position, self.speed, self.acceleration,
                             self.engine_force, self.vehicles)

    def _saturation_flags(self) -> BoolArray | None:
        """The flags the saturation times integrate: as reported, all False for an unlimited
        actuator that did not report them, ``None`` (unknown) for a limited one."""
        if self.saturated is not None:
            return self.saturated
        if self.scenario.actuator.limited:
            return None
        return np.zeros(self.position.shape, dtype=bool)

    @property
    def n_vehicles(self) -> int:
        """Leader plus followers."""
        return int(self.position.shape[1])

    def _headline(self) -> list[tuple[str, str]]:
        """(label, value) pairs of the outcome, without computing any metric."""
        t = self.time
        span = f"{t[0]:g}–{t[-1]:g} s" if t.size else "empty"
        rows = [("scenario", self.scenario.name), ("status", self.status),
                ("vehicles", str(self.n_vehicles)), ("time", span),
                ("samples", str(t.size)), ("method", self.stats.method)]
        if self.collisions:
            rows.append(("collisions", str(len(self.collisions))))
        if self.diverged_time is not None:
            rows.append(("diverged at", f"{self.diverged_time:g} s"))
        return rows

    def __repr__(self) -> str:
        """``<SimulationResult 'name': status, n vehicles, t0–t1 s (samples), method>``."""
        head = dict(self._headline())
        extra = "".join(f", {k} {head[k]}" for k in ("collisions", "diverged at") if k in head)
        return (f"<SimulationResult {head['scenario']!r}: {head['status']}, "
                f"{head['vehicles']} vehicles, {head['time']} ({head['samples']} samples), "
                f"{head['method']}{extra}>")

    def _repr_html_(self) -> str:
        """A small table for Jupyter: the outcome and a few headline metrics."""
        m = self.metrics
        rows = [*self._headline(), ("min gap", f"{m.min_gap:.4g} m"),
                ("max |spacing error|", f"{m.max_abs_spacing_error:.4g} m"),
                ("settling time", "never" if m.settling_time is None
                 else f"{m.settling_time:.4g} s")]
        if self.energy is not None:
            rows.append(("platoon fuel", f"{self.energy.platoon_fuel:.4g} L"))
        body = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
                       f"<td style='text-align:left'>{html.escape(v)}</td></tr>"
                       for k, v in rows)
        return f"<table><caption>SimulationResult</caption>{body}</table>"

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: status, warnings (a physically implausible run:
        :attr:`plausibility`), events, metrics, solver statistics and the scenario."""
        return {
            "status": self.status,
            "warnings": self.plausibility.warnings(),
            "diverged_time": self.diverged_time,
            "divergence_reason": self.divergence_reason,
            "collisions": [asdict(c) for c in self.collisions],
            "standstill_events": [asdict(e) for e in self.standstill_events],
            "fallback_events": [asdict(e) for e in self.fallback_events],
            "metrics": self.metrics.to_dict(),
            "energy": self.energy.to_dict() if self.energy is not None else None,
            "solver": asdict(self.stats),
            "end_time": float(self.time[-1]) if self.time.size else 0.0,
            "scenario": self.scenario.to_dict(),
        }

    def to_dataframe(self) -> pd.DataFrame:
        """Long-format table with the columns of :data:`CSV_COLUMNS` (vehicle 0 the leader)."""
        import pandas as pd

        nt, nv = self.position.shape
        gap = np.hstack([np.full((nt, 1), np.nan), self.gap])
        return pd.DataFrame({
            "time": np.repeat(self.time, nv),
            "vehicle": np.tile(np.arange(nv), nt),
            "position": self.position.ravel(),
            "speed": self.speed.ravel(),
            "acceleration": self.acceleration.ravel(),
            "command": self.command.ravel(),
            "throttle": self.throttle.ravel(),
            "gap": gap.ravel(),
        }, columns=list(CSV_COLUMNS))

    def to_csv(self, path: str | Path) -> Path:
        """Write the long-format CSV atomically; returns the path (an existing regular file
        is replaced; its directory must exist)."""
        path = output_file(path, "SimulationResult.to_csv")
        with atomic_path(path) as tmp:
            self.to_dataframe().to_csv(tmp, index=False, float_format="%.10g")
        return path

    def to_xarray(self, command: str | None = None) -> xr.Dataset:
        """An :class:`xarray.Dataset` with dimensions ``time``, ``vehicle`` and ``follower``,
        following the CF conventions (CF-1.10) and carrying its provenance.

        Every variable and coordinate has ``units`` (UDUNITS: ``"s"``, ``"m"``, ``"m s-1"``,
        ``"m s-2"``, ``"m s-3"``, ``"N"``, ``"J"``, ``"L"``; ``"1"`` for indices and flags) and
        a ``long_name``; ``time`` has the CF ``standard_name`` ``"time"`` (the other signals
        have no CF standard name and get none). ``time`` is the simulated time from the
        scenario's start in seconds (``units = "s"``: a duration, not a date, so readers
        leave it as numbers).

        Global attributes: ``Conventions = "CF-1.10"``, ``title``, ``source`` and
        ``platoonlab_version`` (this platoonlab), ``history`` (UTC time and the command),
        ``platoonlab_command`` (the command), ``scenario_toml`` (the scenario as a TOML file,
        :meth:`~platoonlab.scenarios.Scenario.to_toml`: ``load_scenario`` of it gives the
        same scenario), and the outcome (``scenario``, ``status``, ``platoonlab_method``, fuel
        and finite safety metrics).

        Parameters
        ----------
        command : str, optional
            The command recorded as provenance; default ``" ".join(sys.argv)`` at the call
            (in a script, the script's command line; in a notebook, the kernel's).

        Returns
        -------
        xarray.Dataset
        """
        require_text(command, "SimulationResult.to_xarray", "command")
        import datetime as _dt
        import sys

        import xarray as xr

        from platoonlab._version import __version__

        nv = self.n_vehicles
        vehicle = np.arange(nv)
        follower = np.arange(1, nv)

        def tv(arr: FloatArray, units: str, desc: str) -> Any:
            return (("time", "vehicle"), arr, {"units": units, "long_name": desc})

        def tf(arr: FloatArray, units: str, desc: str) -> Any:
            return (("time", "follower"), arr, {"units": units, "long_name": desc})

        data: dict[str, Any] = {}
        if self.saturated is not None:
            data["saturated"] = (("time", "vehicle"), np.asarray(self.saturated, dtype=np.int8),
                                 {"units": "1", "long_name": "actuator at a limit (1) or not (0)",
                                  "flag_values": np.array([0, 1], dtype=np.int8),
                                  "flag_meanings": "free at_limit"})
        if self.stopped is not None:
            data["stopped"] = (("time", "vehicle"), np.asarray(self.stopped, dtype=np.int8),
                               {"units": "1", "long_name": "standing, brakes holding (1) or "
                                "moving (0)", "flag_values": np.array([0, 1], dtype=np.int8),
                                "flag_meanings": "moving standing"})
        if self.metrics.saturation_time is not None:
            data["saturation_time"] = (("vehicle",), np.asarray(self.metrics.saturation_time),
                                       {"units": "s", "long_name": "time the actuator was at a limit"})
        e = self.energy
        if e is not None:
            for name, units, desc in (
                    ("tractive_energy", "J", "integral of max(m xi v, 0) dt"),
                    ("braking_energy", "J", "integral of max(-m xi v, 0) dt"),
                    ("aero_energy", "J", "integral of k_a |v + w|^2 |v| dt"),
                    ("distance", "m", "distance travelled"),
                    ("fuel_volume", "L", f"fuel estimate ({e.fuel_model})"),
                    ("fuel_per_100km", "L/(100 km)", "fuel estimate per 100 km travelled")):
                data[name] = (("vehicle",), np.asarray(getattr(e, name), dtype=float),
                              {"units": units, "long_name": desc})
        cmd = " ".join(sys.argv) if command is None else command
        now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        attrs: dict[str, Any] = {
            "Conventions": "CF-1.10",
            "title": f"platoonlab simulation of scenario {self.scenario.name!r}",
            "source": f"platoonlab {__version__} ({self.stats.method})",
            "history": f"{now}: {cmd}",
            "platoonlab_version": __version__,
            "platoonlab_command": cmd,
            "scenario_toml": self.scenario.to_toml(),
            "scenario": self.scenario.name, "status": self.status,
            "platoonlab_method": self.stats.method}
        if e is not None:
            attrs["fuel_model"] = e.fuel_model
            attrs["platoon_fuel_L"] = e.platoon_fuel
        for key in ("min_ttc", "max_abs_jerk", "max_string_amplification"):
            value = getattr(self.metrics, key)
            if isinstance(value, float) and math.isfinite(value):
                attrs[key] = value
        ds = xr.Dataset(
            {
                "position": tv(self.position, "m", "front-bumper position"),
                "speed": tv(self.speed, "m s-1", "speed"),
                "acceleration": tv(self.acceleration, "m s-2", "acceleration"),
                "command": tv(self.command, "m s-3", "commanded jerk u"),
                "throttle": tv(self.throttle, "N", "throttle alpha"),
                "engine_force": tv(self.engine_force, "m s-2", "specific engine force xi"),
                "gap": tf(self.gap, "m", "bumper-to-bumper gap to the vehicle ahead"),
                "spacing_error": tf(self.spacing_error, "m", "gap minus desired gap (R + h v_i)"),
                "position_error": tf(self.position_error, "m", "offset from the slot"),
                **data,
            },
            coords={"time": ("time", self.time, {"units": "s", "standard_name": "time",
                                                 "long_name": "simulated time"}),
                    "vehicle": ("vehicle", vehicle,
                                {"units": "1", "long_name": "vehicle index (0: the leader)"}),
                    "follower": ("follower", follower,
                                 {"units": "1", "long_name": "follower index"})},
            attrs=attrs,
        )
        return ds

    def to_netcdf(self, path: str | Path, command: str | None = None) -> Path:
        """Write :meth:`to_xarray` as NetCDF-4 (h5netcdf engine) atomically; returns the path.

        Parameters
        ----------
        path : path
            The file; an existing regular file is replaced, its directory must exist.
        command : str, optional
            The command recorded as provenance (default ``" ".join(sys.argv)``).

        Returns
        -------
        pathlib.Path
        """
        require_text(command, "SimulationResult.to_netcdf", "command")
        path = output_file(path, "SimulationResult.to_netcdf")
        with atomic_path(path) as tmp:
            self.to_xarray(command).to_netcdf(tmp, engine="h5netcdf")
        return path

    def to_mat(self, path: str | Path) -> Path:
        """Write the run as a MATLAB file (``.mat``, version 5, :func:`scipy.io.savemat`)
        atomically; returns the path.

        Variables (SI units; rows are samples, columns vehicles with column 1 the leader, or
        followers for ``gap``, ``spacing_error`` and ``position_error``): ``time`` (s,
        column), ``position``, ``speed``, ``acceleration``, ``command``, ``throttle``,
        ``engine_force``, ``gap``, ``spacing_error``, ``position_error``; ``status``,
        ``scenario`` (its name), ``scenario_toml`` (the scenario file: ``load_scenario`` of
        it gives the same scenario), ``units`` (a struct: variable → unit) and ``metrics`` (a
        struct of the finite headline numbers). In MATLAB: ``r = load('run.mat');
        plot(r.time, r.spacing_error)``.

        Parameters
        ----------
        path : path
            The file (``.mat`` is not added); an existing regular file is replaced, its
            directory must exist.

        Returns
        -------
        pathlib.Path
        """
        from scipy.io import savemat

        path = output_file(path, "SimulationResult.to_mat")
        signals = ("position", "speed", "acceleration", "command", "throttle",
                   "engine_force", "gap", "spacing_error", "position_error")
        units = {"time": "s", "position": "m", "speed": "m/s", "acceleration": "m/s^2",
                 "command": "m/s^3", "throttle": "N", "engine_force": "m/s^2", "gap": "m",
                 "spacing_error": "m", "position_error": "m"}
        metrics = {k: float(v) for k, v in self.metrics.to_dict().items()
                   if isinstance(v, int | float) and not isinstance(v, bool)
                   and math.isfinite(float(v))}
        data: dict[str, Any] = {"time": np.asarray(self.time, dtype=float)[:, None],
                                **{k: np.asarray(getattr(self, k), dtype=float)
                                   for k in signals},
                                "status": self.status, "scenario": self.scenario.name,
                                "scenario_toml": self.scenario.to_toml(), "units": units,
                                "metrics": metrics}
        with atomic_path(path) as tmp, open(tmp, "wb") as handle:
            savemat(handle, data, do_compression=True, oned_as="column")
        return path

    def plot(self, kind: str = "overview", **kwargs: Any) -> Any:
        """Plot with :mod:`platoonlab.plotting` (``kind``: ``"overview"`` or one of
        ``"position"``, ``"gap"``, ``"speed"``, ``"acceleration"``). Returns the figure."""
        from platoonlab import plotting

        function = "SimulationResult.plot"
        kinds = ("overview", "space-time", *plotting.SIGNALS)
        if not isinstance(kind, str) or kind not in kinds:
            raise ArgumentError(function, "kind", f"must be one of {', '.join(kinds)}, {got(kind)}")
        check_plot_options(function, kwargs)
        if kind == "overview" and set(kwargs) - {"title"}:
            raise ArgumentError(function, sorted(set(kwargs) - {"title"})[0],
                                "not an option of the overview (it takes title only)")
        return plotting.plot_result(self, kind=kind, **kwargs)
