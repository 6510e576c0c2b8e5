"""A sweep's output directory: the manifest, the Parquet parts, ``results.parquet``.

The directory is the sweep's own once ``manifest.json`` is in it (the sweep's run marker): it
names the sweep's identity (:attr:`~platoonlab.sweep.SweepSpec.digest`, a hash of the resolved
specification), and so does every part, with the point indices it holds. ``--resume``
refuses a manifest or a part of another identity, naming the file, so rows of two sweeps are
never mixed. A part's size depends on its rows only; the manifest does not list the points
(they follow from the sweep's text), so it stays small at any number of points.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import uuid
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pandas as pd

from platoonlab._files import read_input_json
from platoonlab._io import atomic_path, json_safe
from platoonlab._version import __version__
from platoonlab.errors import PlatoonlabInputError, shorten, show_value
from platoonlab.sweep._spec import DIGEST_CHARS, SweepSpec
from platoonlab.sweep._units import PART_KEY, SWEEP_KEY, UNITS_KEY, VERSION_KEY, column_units

MANIFEST = "manifest.json"
PARTS = "parts"
SCRATCH = ".scratch"
"""Where parts are written before they are renamed into ``parts/`` (emptied on resume)."""
RESULTS = "results.parquet"
VERIFY_PAGES = {"page_checksum_verification": True}
"""How parts are read: each data page against the CRC written with it, so that a part with a
flipped bit is one error line naming it ("not a readable Parquet part … delete it and
--resume"), not wrong numbers in ``results.parquet``; a part written without CRCs (by an
older platoonlab) is read as before."""

__all__ = ["MANIFEST", "PARTS", "RESULTS", "SCRATCH", "check_out", "done_indices",
           "prepare", "read_parts", "sweep_layout", "write_parquet", "write_part",
           "write_results"]


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {}
    for pkg in ("platoonlab", "numpy", "scipy", "numba", "dask", "distributed", "pandas", "pyarrow"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


# --- the manifest ---------------------------------------------------------------------------

def _read_manifest(path: Path) -> dict[str, Any]:
    """The manifest of an earlier run, or a one-line error naming it."""
    data = read_input_json(path, "a sweep manifest")
    problem = _manifest_problem(data)
    if problem is not None:
        raise PlatoonlabInputError(f"{path}: not a sweep manifest ({problem}); it is damaged "
                                   "or not platoonlab's: use another --out")
    return data


def _manifest_problem(data: Any) -> str | None:
    """Why ``data`` (a parsed manifest) is not a sweep's manifest, or ``None``."""
    if not isinstance(data, dict):
        return f"no digest: a JSON {type(data).__name__}, not an object"
    if "digest" not in data:
        return "no digest"
    digest = data["digest"]
    if not isinstance(digest, str):
        return f"its digest is {show_value(digest)}, not a string"
    if len(digest) != DIGEST_CHARS or any(c not in "0123456789abcdef" for c in digest):
        return (f"its digest {show_value(digest)} is not a sweep digest ({DIGEST_CHARS} "
                "hexadecimal digits)")
    return None


def _differences(spec: SweepSpec, old: dict[str, Any]) -> str:
    """What differs between this sweep and the manifest's, in the manifest's words."""
    identity = old.get("identity")
    if not isinstance(identity, dict):
        return ("its manifest has no sweep identity (written by an older platoonlab), so "
                "its parts cannot be checked")
    changed = [k for k, v in spec.identity.items() if identity.get(k) != v]
    if "options.output_step" in changed:
        changed[changed.index("options.output_step")] = (
            f"options.output_step ({shorten(str(identity.get('options.output_step')))} s in "
            f"the manifest, {spec.output_step!r} s here: the rows would mix two sample "
            "spacings)")
    if "grid.contents" in changed:
        changed[changed.index("grid.contents")] = (
            "grid.contents (what a text value of the grid names, such as a file, was edited: "
            "the rows would mix its two versions)")
    return "it differs in " + ", ".join(changed or ["its identity"])


def _own_temporary(path: Path) -> bool:
    """Whether ``path`` is a temporary file a sweep's write leaves when it is cut off
    (:func:`~platoonlab._io.atomic_path`'s ``.NAME.XXXX.part``, a regular file)."""
    return (path.name.startswith(".") and path.name.endswith(".part")
            and path.is_file() and not path.is_symlink())


def _scratch_is_own(out_dir: Path) -> bool:
    """Whether ``out_dir``'s scratch directory (if any) holds nothing but a sweep's cut-off
    writes: a user's own ``.scratch/`` (anything else in it, or a link) is never removed."""
    scratch = out_dir / SCRATCH
    if not scratch.exists() and not scratch.is_symlink():
        return True
    return (scratch.is_dir() and not scratch.is_symlink()
            and all(_own_temporary(p) for p in scratch.iterdir()))


def _ignorable(out_dir: Path) -> bool:
    """Whether ``out_dir`` holds nothing but what an interrupted start of a sweep left (its
    scratch directory, holding only the manifest's cut-off write)."""
    return all(p.name == SCRATCH for p in out_dir.iterdir()) and _scratch_is_own(out_dir)


def check_out(spec: SweepSpec, out_dir: Path, resume: bool) -> bool:
    """Refuse an output directory the sweep cannot use, before anything is written.

    Parameters
    ----------
    spec : SweepSpec
    out_dir : Path
        ``--out``.
    resume : bool
        ``--resume`` given.

    Returns
    -------
    bool
        Whether it holds this sweep already (a resume).

    Raises
    ------
    PlatoonlabInputError
        ``out_dir`` is a file; holds files and no manifest (not a sweep's: nothing of it is
        overwritten); holds a sweep and no ``--resume``; or, on ``--resume``, holds another
        sweep (naming what differs) or a damaged manifest.
    """
    if out_dir.exists() and not out_dir.is_dir():
        raise PlatoonlabInputError(f"{out_dir}: --out exists and is not a directory")
    manifest = out_dir / MANIFEST
    if not manifest.exists():
        if out_dir.is_dir() and not _ignorable(out_dir):
            raise PlatoonlabInputError(
                f"{out_dir}: --out holds files and no {MANIFEST}: not a platoonlab sweep's "
                "directory, and a sweep writes only into its own; give a new or empty one")
        return False
    old = _read_manifest(manifest)
    if not resume:
        raise PlatoonlabInputError(
            f"{out_dir}: already holds a sweep; use --resume to finish it or another --out")
    if old.get("digest") != spec.digest:
        raise PlatoonlabInputError(
            f"{manifest}: --resume with a different sweep: {_differences(spec, old)}; run it "
            "in another --out (or run this sweep without the changes)")
    _check_results_ours(out_dir / RESULTS, spec)
    for name in (PARTS, SCRATCH):  # found now, not after the points ran ("free space?")
        path = out_dir / name
        if path.is_symlink() or (path.exists() and not path.is_dir()):
            raise PlatoonlabInputError(
                f"{path}: not a directory (a sweep keeps its {name} there): it is kept; "
                "move it away and --resume again")
    return True


def _check_results_ours(path: Path, spec: SweepSpec) -> None:
    """Refuse a ``results.parquet`` that a resume would replace although this sweep did not
    write it (a user's file of that name, another sweep's, a directory): it is kept."""
    if not path.exists() and not path.is_symlink():
        return
    digest = None
    if path.is_file() and not path.is_symlink():
        import pyarrow.parquet as pq

        try:
            meta = pq.read_schema(path).metadata or {}
            digest = json.loads(meta[SWEEP_KEY]).get("digest")
        except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
            digest = None
    if digest != spec.digest:
        raise PlatoonlabInputError(
            f"{path}: not this sweep's {RESULTS} (a file platoonlab did not write here, or "
            "another sweep's), which --resume would replace: it is kept; move it away and "
            "--resume again")


def _remove_scratch(out_dir: Path) -> None:
    """Remove the cut-off writes in the scratch directory, then the directory if that left it
    empty (anything else in it is not the sweep's and stays, with the directory)."""
    scratch = out_dir / SCRATCH
    if not scratch.is_dir() or scratch.is_symlink():
        return
    for stale in scratch.iterdir():
        if _own_temporary(stale):
            stale.unlink(missing_ok=True)
    with contextlib.suppress(OSError):  # not empty: a file that is not the sweep's
        scratch.rmdir()


def _clean_stale(out_dir: Path) -> None:
    """Remove what writes cut off by a kill left: the temporary files in the scratch directory
    and temporary ``.results.parquet.*.part`` files (never a finished file)."""
    _remove_scratch(out_dir)
    for stale in out_dir.glob(f".{RESULTS}.*.part"):
        if _own_temporary(stale):
            stale.unlink(missing_ok=True)


def prepare(spec: SweepSpec, out_dir: Path, resumed: bool) -> None:
    """Clean what a kill left and, for a new sweep, write the manifest (its temporary file in
    the scratch directory), then create ``parts/``."""
    _clean_stale(out_dir)
    if resumed:
        return
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = {"sweep_file": spec.source, "sweep_text": spec.text, "digest": spec.digest,
                "identity": spec.identity, "parameters": spec.parameter_names,
                "n_points": spec.n_points, "versions": _versions(),
                "created": _dt.datetime.now(_dt.UTC).isoformat()}
    with atomic_path(out_dir / MANIFEST, scratch=out_dir / SCRATCH) as tmp:
        tmp.write_text(json.dumps(json_safe(manifest), indent=2, allow_nan=False) + "\n",
                       encoding="utf-8")
    (out_dir / PARTS).mkdir(exist_ok=True)


# --- Parquet files --------------------------------------------------------------------------

def sweep_layout(spec: SweepSpec) -> dict[str, Any]:
    """The layout :func:`~platoonlab.sweep.load_grid` needs, as stored in ``results.parquet``.

    Parameters
    ----------
    spec : SweepSpec

    Returns
    -------
    dict
        ``grid`` (list of ``[key, values]``), ``random`` (drawn keys), ``samples``, ``design``.
    """
    return {"grid": [[k, list(v)] for k, v in spec.grid],
            "random": [k for k, _, _ in spec.random],
            "samples": spec.samples, "design": spec.design}


def write_parquet(df: pd.DataFrame, path: Path, spec: SweepSpec, *,
                  part: bool = False) -> None:
    """Write sweep rows as ``df.to_parquet(path, index=False)`` does, plus metadata.

    Parameters
    ----------
    df : pandas.DataFrame
        Sweep rows.
    path : pathlib.Path
    spec : SweepSpec
        The sweep the rows belong to.
    part : bool
        A part (its identity and indices; no layout) rather than ``results.parquet``.

    Notes
    -----
    The schema metadata holds, beside pandas' own, the units of the columns and the platoonlab
    version (keys in :mod:`platoonlab.sweep._units`); a part also holds its identity
    (``{"sweep": digest, "indices": [...]}``: its size depends on its rows only),
    ``results.parquet`` the sweep's layout and digest.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[UNITS_KEY] = json.dumps(column_units(df.columns)).encode()
    meta[VERSION_KEY] = __version__.encode()
    if part:
        meta[PART_KEY] = json.dumps({"sweep": spec.digest,
                                     "indices": [int(i) for i in df["index"]]}).encode()
    else:
        meta[SWEEP_KEY] = json.dumps(sweep_layout(spec) | {"digest": spec.digest},
                                     default=str).encode()
    # every data page with its CRC: a part damaged on disk is refused when read back, not
    # merged into results.parquet (:data:`VERIFY_PAGES`)
    pq.write_table(table.replace_schema_metadata(meta), path, write_page_checksum=True)


def write_part(out_dir: Path, df: pd.DataFrame, spec: SweepSpec) -> None:
    """Write one finished task's rows as a new part (atomically, via the scratch directory)."""
    first, last = int(df["index"].min()), int(df["index"].max())
    path = out_dir / PARTS / f"part-{first:08d}-{last:08d}-{uuid.uuid4().hex[:8]}.parquet"
    with atomic_path(path, scratch=out_dir / SCRATCH) as tmp:
        write_parquet(df, tmp, spec, part=True)


def write_results(out_dir: Path, results: pd.DataFrame, spec: SweepSpec) -> Path:
    """Write ``results.parquet`` (atomically) and remove the emptied scratch directory."""
    with atomic_path(out_dir / RESULTS, scratch=out_dir / SCRATCH) as tmp:
        write_parquet(results, tmp, spec)
    _remove_scratch(out_dir)  # empty now: every write finished
    return out_dir / RESULTS


def _damaged(path: Path, exc: BaseException) -> PlatoonlabInputError:
    return PlatoonlabInputError(f"{path}: not a readable Parquet part ({shorten(str(exc))}); "
                                "delete it and --resume to run its points again")


def _read_part(path: Path, columns: list[str] | None = None) -> Any:
    """One part as an Arrow table (``columns`` only, if given), every page read against its
    CRC (:data:`VERIFY_PAGES`)."""
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path, columns=columns, **VERIFY_PAGES)
    except (OSError, ValueError, KeyError) as exc:
        raise _damaged(path, exc) from None


def _part_identity(path: Path, table: Any, spec: SweepSpec) -> list[int]:
    """The point indices of the part ``table`` read from ``path``, checked to be this
    sweep's: its identity is the sweep's digest, its rows are the indices it names, and
    those are points of the sweep."""
    meta = table.schema.metadata or {}
    try:
        rows = table.column("index").to_pylist()
    except KeyError as exc:
        raise _damaged(path, exc) from None
    try:
        identity = json.loads(meta[PART_KEY])
        sweep, indices = identity["sweep"], [int(i) for i in identity["indices"]]
    except (KeyError, ValueError, TypeError, RecursionError):
        raise PlatoonlabInputError(
            f"{path}: a part without this sweep's identity (written by another sweep or an "
            "older platoonlab): move it out of parts/ and --resume, or use another --out"
            ) from None
    if sweep != spec.digest:
        raise PlatoonlabInputError(
            f"{path}: a part of another sweep (identity {shorten(str(sweep), 20)}, this sweep "
            f"{spec.digest}): move it out of parts/ and --resume, or use another --out")
    if rows != indices or any(not 0 <= i < spec.n_points for i in indices):
        raise PlatoonlabInputError(
            f"{path}: its rows are not the points it names (of the {spec.n_points} of this "
            "sweep): delete it and --resume to run its points again")
    return indices


def _part_indices(path: Path, spec: SweepSpec) -> list[int]:
    """The point indices of one part, checked to be this sweep's (its ``index`` column and
    metadata only are read)."""
    return _part_identity(path, _read_part(path, ["index"]), spec)


def _part_files(out_dir: Path) -> list[Path]:
    return sorted((out_dir / PARTS).glob("part-*.parquet"))


def _check_unique(files: Iterable[tuple[Path, list[int]]]) -> set[int]:
    """The union of the parts' indices; two parts holding the same point are refused."""
    seen: dict[int, Path] = {}
    for path, indices in files:
        for i in indices:
            if i in seen:
                raise PlatoonlabInputError(
                    f"{path}: holds point {i}, which {seen[i].name} holds too (two sweeps "
                    "in one directory?): delete one of them and --resume")
            seen[i] = path
    return set(seen)


def done_indices(out_dir: Path, spec: SweepSpec) -> set[int]:
    """The points finished in ``out_dir``'s parts, every part checked to be this sweep's
    (only its ``index`` column and metadata are read)."""
    return _check_unique((f, _part_indices(f, spec)) for f in _part_files(out_dir))


def read_parts(out_dir: str | Path, spec: SweepSpec | None = None) -> pd.DataFrame:
    """Every finished row on disk (parts are written atomically, one per task).

    Parameters
    ----------
    out_dir : path
        A sweep's output directory.
    spec : SweepSpec, optional
        The sweep: every part is checked to be its own (identity and indices).

    Returns
    -------
    pandas.DataFrame
        Sorted by ``index`` (empty if there are no parts).

    Raises
    ------
    PlatoonlabInputError
        Naming the part: damaged, of another sweep (with ``spec``), or holding a point that
        another part holds.
    """
    out = Path(out_dir)
    files = _part_files(out)
    if not files:
        return pd.DataFrame()
    tables, identities = [], []
    for f in files:  # each part read once: its pages checked, then its identity
        tables.append(_read_part(f))
        if spec is not None:
            identities.append((f, _part_identity(f, tables[-1], spec)))
    _check_unique(identities)
    df = pd.concat([t.to_pandas() for t in tables], ignore_index=True)
    if "index" not in df.columns or df["index"].duplicated().any():
        raise PlatoonlabInputError(f"{out / PARTS}: parts with duplicated or missing point "
                                   "indices (written by another sweep?)")
    return df.sort_values("index", ignore_index=True)
