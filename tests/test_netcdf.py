"""NetCDF export: CF-1.10 attributes (units, long names, the time standard name) and the
provenance that makes a file explain itself (scenario TOML, version, command)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import platoonlab

UDUNITS = {"s", "m", "m s-1", "m s-2", "m s-3", "N", "1", "J", "L", "L/(100 km)"}


@pytest.fixture(scope="module")
def result() -> platoonlab.SimulationResult:
    base = platoonlab.load_scenario("paper-varying")
    sc = base.replace(duration=2.0, **{"actuator.max_acceleration": 2.0})
    return platoonlab.simulate(sc)


def test_netcdf_follows_cf_and_carries_provenance(result: platoonlab.SimulationResult,
                                                  tmp_path: Path) -> None:
    path = result.to_netcdf(tmp_path / "t.nc")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds.attrs["Conventions"] == "CF-1.10"
        names = [*ds.data_vars, *ds.coords]
        assert {"position", "speed", "gap", "tractive_energy", "time", "vehicle",
                "follower"} <= set(names)
        for name in names:
            attrs = ds[name].attrs
            assert attrs.get("units") in UDUNITS, (name, attrs)
            assert isinstance(attrs.get("long_name"), str) and attrs["long_name"], name
        standard = {n: ds[n].attrs["standard_name"] for n in names
                    if "standard_name" in ds[n].attrs}
        assert standard == {"time": "time"}  # none invented for the other signals
        assert ds["time"].dtype == np.float64  # "s" is a duration: not decoded to dates
        assert ds.speed.attrs["units"] == "m s-1" and ds.command.attrs["units"] == "m s-3"
        assert ds.acceleration.attrs["units"] == "m s-2" and ds.throttle.attrs["units"] == "N"
        np.testing.assert_array_equal(ds.position.values, result.position)
        np.testing.assert_array_equal(ds.time.values, result.time)
        # provenance
        assert ds.attrs["platoonlab_version"] == platoonlab.__version__
        assert platoonlab.__version__ in ds.attrs["source"]
        assert ds.attrs["platoonlab_command"] == " ".join(sys.argv)
        assert ds.attrs["history"].endswith(": " + " ".join(sys.argv))
        assert ds.attrs["status"] == result.status
        toml = ds.attrs["scenario_toml"]
    again = tmp_path / "again.toml"
    again.write_text(toml, "utf-8")
    assert platoonlab.load_scenario(again) == result.scenario


def test_the_command_can_be_given(result: platoonlab.SimulationResult, tmp_path: Path) -> None:
    path = result.to_netcdf(tmp_path / "t.nc", command="platoonlab simulate x.toml --out r")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds.attrs["platoonlab_command"] == "platoonlab simulate x.toml --out r"
        assert ds.attrs["history"].endswith("Z: platoonlab simulate x.toml --out r")
        assert ds.saturated.attrs["flag_meanings"] == "free at_limit"
    assert result.to_xarray(command="c").attrs["platoonlab_command"] == "c"


@pytest.mark.parametrize("command", [object(), 3, b"platoonlab simulate"])
def test_a_command_that_is_not_text_is_refused_before_a_file_is_written(
        result: platoonlab.SimulationResult, tmp_path: Path, command: object) -> None:
    from platoonlab.errors import ArgumentError

    with pytest.raises(ArgumentError, match=r"SimulationResult.to_netcdf: command: must be "
                                            r"text or None, got"):
        result.to_netcdf(tmp_path / "t.nc", command=command)  # type: ignore[arg-type]
    assert not list(tmp_path.iterdir())
    with pytest.raises(ArgumentError, match=r"SimulationResult.to_xarray: command"):
        result.to_xarray(command=command)  # type: ignore[arg-type]
