"""Typed results of a simulation, their metrics and export (CSV, NetCDF)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from platoonlab._io import atomic_path

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr

    from platoonlab.scenarios import Scenario

FloatArray = npt.NDArray[np.float64]
Status = Literal["ok", "collision", "diverged"]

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
class Metrics:
    """Summary numbers of a run (SI units).

    Attributes
    ----------
    final_max_abs_spacing_error : float
        max_i |gap_i − R| at the last sample, m.
    max_abs_spacing_error : float
        Over the whole run, m.
    min_gap : float
        Smallest bumper-to-bumper gap, m; ``min_gap_pair`` (front, rear) and ``min_gap_time`` s.
    settling_time : float or None
        First time after which every |gap_i − R| stays below the settling tolerance, s
        (``None`` if it never settles).
    max_abs_acceleration : float
        Over all followers, m/s².
    control_effort : float
        ∫ Σ_i u_i² dt over followers, m²/s⁵.
    growth_rate : float
        Exponential rate of the error envelope (max |position error| in m plus max |speed
        error| in m/s) over the second half of the run, 1/s (negative: converging).
    """

    final_max_abs_spacing_error: float
    max_abs_spacing_error: float
    min_gap: float
    min_gap_pair: tuple[int, int]
    min_gap_time: float
    settling_time: float | None
    max_abs_acceleration: float
    control_effort: float
    growth_rate: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (non-finite values become ``None``)."""
        out = asdict(self)
        out["min_gap_pair"] = list(self.min_gap_pair)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in out.items()}


@dataclass(frozen=True)
class SolverStats:
    """What the integrator did."""

    method: str
    n_steps: int
    n_rejected: int
    n_iterations: int
    n_breakpoints: int
    rtol: float
    atol: float


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """The outcome of :func:`platoonlab.simulate`.

    Arrays have shape (time, vehicle) with vehicle 0 the leader, except ``gap``,
    ``spacing_error`` and ``position_error`` which have shape (time, follower): column ``i − 1``
    belongs to follower ``i``.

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
        gap − R, m.
    position_error : ndarray
        x_i − (x_L − s_i): offset from the slot assigned relative to the leader (the seed's x̃), m.
    status : {"ok", "collision", "diverged"}
        ``diverged`` takes precedence over ``collision``.
    collisions : tuple of CollisionEvent
    diverged_time : float or None
        When the run was declared diverged, s.
    divergence_reason : str
    metrics : Metrics
    stats : SolverStats
    """

    scenario: Scenario
    time: FloatArray
    position: FloatArray
    speed: FloatArray
    acceleration: FloatArray
    command: FloatArray
    throttle: FloatArray
    engine_force: FloatArray
    gap: FloatArray
    spacing_error: FloatArray
    position_error: FloatArray
    status: Status
    collisions: tuple[CollisionEvent, ...]
    diverged_time: float | None
    divergence_reason: str
    metrics: Metrics
    stats: SolverStats

    @property
    def n_vehicles(self) -> int:
        """Leader plus followers."""
        return int(self.position.shape[1])

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: status, events, metrics, solver statistics and the scenario."""
        return {
            "status": self.status,
            "diverged_time": self.diverged_time,
            "divergence_reason": self.divergence_reason,
            "collisions": [asdict(c) for c in self.collisions],
            "metrics": self.metrics.to_dict(),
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
        """Write the long-format CSV atomically; returns the path."""
        path = Path(path)
        with atomic_path(path) as tmp:
            self.to_dataframe().to_csv(tmp, index=False, float_format="%.10g")
        return path

    def to_xarray(self) -> xr.Dataset:
        """An :class:`xarray.Dataset` with dimensions ``time`` and ``vehicle`` (units in attrs)."""
        import xarray as xr

        nv = self.n_vehicles
        vehicle = np.arange(nv)
        follower = np.arange(1, nv)

        def tv(arr: FloatArray, units: str, desc: str) -> Any:
            return (("time", "vehicle"), arr, {"units": units, "long_name": desc})

        def tf(arr: FloatArray, units: str, desc: str) -> Any:
            return (("time", "follower"), arr, {"units": units, "long_name": desc})

        ds = xr.Dataset(
            {
                "position": tv(self.position, "m", "front-bumper position"),
                "speed": tv(self.speed, "m/s", "speed"),
                "acceleration": tv(self.acceleration, "m/s^2", "acceleration"),
                "command": tv(self.command, "m/s^3", "commanded jerk u"),
                "throttle": tv(self.throttle, "N", "throttle alpha"),
                "engine_force": tv(self.engine_force, "m/s^2", "specific engine force xi"),
                "gap": tf(self.gap, "m", "bumper-to-bumper gap to the vehicle ahead"),
                "spacing_error": tf(self.spacing_error, "m", "gap minus desired gap R"),
                "position_error": tf(self.position_error, "m", "offset from the slot"),
            },
            coords={"time": ("time", self.time, {"units": "s"}), "vehicle": vehicle,
                    "follower": follower},
            attrs={"scenario": self.scenario.name, "status": self.status,
                   "platoonlab_method": self.stats.method},
        )
        return ds

    def to_netcdf(self, path: str | Path) -> Path:
        """Write NetCDF-4 (h5netcdf engine) atomically; returns the path."""
        path = Path(path)
        with atomic_path(path) as tmp:
            self.to_xarray().to_netcdf(tmp, engine="h5netcdf")
        return path

    def plot(self, kind: str = "overview", **kwargs: Any) -> Any:
        """Plot with :mod:`platoonlab.plotting` (``kind``: ``"overview"`` or one of
        ``"position"``, ``"gap"``, ``"speed"``, ``"acceleration"``). Returns the figure."""
        from platoonlab import plotting

        return plotting.plot_result(self, kind=kind, **kwargs)
