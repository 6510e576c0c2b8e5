"""A sweep's results as an xarray grid: the grid keys as dimensions, draws along ``sample``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from platoonlab.errors import PlatoonlabInputError, shorten
from platoonlab.sweep._run import RESULTS
from platoonlab.sweep._units import PART_KEY, SWEEP_KEY, UNITS_KEY, VERSION_KEY

if TYPE_CHECKING:
    import xarray as xr


def load_grid(path: str | Path) -> xr.Dataset:
    """Read a sweep's ``results.parquet`` as an :class:`xarray.Dataset` on the sweep's grid.

    Parameters
    ----------
    path : path
        The sweep's output directory, or its ``results.parquet``.

    Returns
    -------
    xarray.Dataset
        One dimension per ``[grid]`` key (named by the dotted key, in the sweep file's order,
        with its values as the coordinate: for list values such as ``followers.positions``,
        each one's JSON text), then ``sample`` (0 … samples − 1) if the sweep
        has ``[random]`` draws; the drawn values are coordinates along ``sample`` (every grid
        point uses the same draws). Every other column (``status``, the metrics, ``index``)
        is a variable, with its unit in ``attrs["units"]`` where it has one. Points missing
        from the file are NaN (``None`` for ``status``).

    Raises
    ------
    PlatoonlabInputError
        If the file does not exist or holds no sweep layout (written before platoonlab
        recorded it: ``platoonlab sweep FILE --out DIR --resume`` rewrites it).
    """
    import pyarrow.parquet as pq
    import xarray as xr

    from platoonlab._args import require_path

    p = Path(require_path(path, "load_grid", "path"))
    file = p / RESULTS if p.is_dir() else p
    if not file.is_file():
        raise PlatoonlabInputError(f"{file}: no such sweep results file")
    try:
        table = pq.read_table(file)
    except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
        raise PlatoonlabInputError(f"{file}: not a readable Parquet file "
                                   f"({shorten(str(exc))})") from None
    meta = table.schema.metadata or {}
    if SWEEP_KEY not in meta:
        what = ("a part of a sweep, not its results.parquet" if PART_KEY in meta else
                "no sweep layout in its metadata: not a platoonlab sweep's results, or written "
                "by an older platoonlab (`platoonlab sweep FILE --out DIR --resume` rewrites "
                "it)")
        raise PlatoonlabInputError(f"{file}: {what}")
    try:
        layout = json.loads(meta[SWEEP_KEY])
    except (ValueError, RecursionError):
        layout = None
    if not isinstance(layout, dict) or not {"grid", "random"} <= set(layout):
        raise PlatoonlabInputError(f"{file}: a damaged sweep layout in its metadata")
    units: dict[str, str] = json.loads(meta.get(UNITS_KEY, b"{}"))
    grid: list[tuple[str, list[Any]]] = [(k, list(v)) for k, v in layout["grid"]]
    drawn: list[str] = list(layout["random"])
    samples = int(layout["samples"]) if drawn else 1
    dims = [k for k, _ in grid] + (["sample"] if drawn else [])
    shape = tuple(len(v) for _, v in grid) + ((samples,) if drawn else ())
    total = math.prod(shape)

    df = table.to_pandas()
    if len(df) and (df["index"].min() < 0 or df["index"].max() >= total):
        raise PlatoonlabInputError(f"{file}: point indices do not fit the sweep's grid")
    full = df.set_index("index").reindex(pd.RangeIndex(total, name="index"))
    coords: dict[str, Any] = {k: (k, *_coordinate(k, v, units)) for k, v in grid}
    if drawn:
        first = full.groupby(np.arange(total) % samples)[drawn].first()
        coords["sample"] = ("sample", np.arange(samples), {"long_name": "draw", "units": "1"})
        for k in drawn:
            coords[k] = ("sample", first[k].to_numpy(), _attrs(k, units))
    skip = {k for k, _ in grid} | set(drawn)
    data = {"index": (dims, np.arange(total).reshape(shape), _attrs("index", units))}
    for col in full.columns:
        if col not in skip:
            data[col] = (dims, full[col].to_numpy().reshape(shape), _attrs(col, units))
    attrs = {"platoonlab_version": meta.get(VERSION_KEY, b"").decode(),
             "design": str(layout.get("design", "random")), "source": str(file)}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _coordinate(key: str, values: list[Any], units: dict[str, str]
                ) -> tuple[np.ndarray, dict[str, str]]:
    """A grid key's coordinate and its attributes: its values, or, for a key whose values
    are lists or tables (``followers.positions``), each value's JSON text (so that
    ``ds.sel({"followers.positions": "[0.0, -25.0]"})`` finds it), said so in
    ``attrs["values"]``."""
    if not any(isinstance(v, list | dict) for v in values):
        return np.asarray(values), _attrs(key, units)
    labels = np.array([json.dumps(v) for v in values])
    return labels, {**_attrs(key, units), "values": "JSON text of each value"}


def _attrs(name: str, units: dict[str, str]) -> dict[str, str]:
    return {"units": units[name]} if name in units else {}
