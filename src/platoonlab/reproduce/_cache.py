"""The cache of an interrupted ``reproduce``: each finished part, so a restart goes on from it.

After part ``k`` of the reproduction finishes, the state the later parts read (the report's
rows, figures and blocks so far, the seed runs, the certificates) is pickled to
``<cache>/part-<k>.pickle`` together with the names of the files then in the output
directory. A restart with the same key restores the longest run of finished parts whose
files are all still there and computes the rest. The key (:func:`run_key`) is a hash of the
platoonlab version, the options and the content of the seed scenarios: a run with another
key first removes the earlier run's figures and reports from the output directory (only
those, :func:`is_output_name`), so two runs are never mixed.

A part that cannot be used is computed again (an INFO note on this module's logger
says why): a file that is missing, truncated or not a pickle, an exception of any kind while
loading it, or a loaded object that is not the part's mapping of the expected types (a
tampered ``pickle.dump(42, f)`` included). The state is changed only by a part that passed
every check.

Security: the parts are pickles because they hold whole simulation results and
certificates, and unpickling a file runs whatever code the file names. A part is therefore
unpickled only if it is a regular file owned by the user running ``reproduce`` and writable
by no one else, as :meth:`StepCache.store` writes it (mode 0600): a file planted by another
user (in a shared directory) is refused unread. This is no protection against a file planted
by the same user (or root); such a user can run code anyway. A digest stored beside a part
would not help (whoever plants the file can write the digest), so there is none: never point
``reproduce`` at a cache directory whose files you did not write.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import pickle
import re
import stat
from pathlib import Path
from typing import Any

from platoonlab._io import atomic_path
from platoonlab._version import __version__
from platoonlab.errors import shorten
from platoonlab.reproduce._certificates import SeedCertificates
from platoonlab.reproduce._records import (
    BeyondFeature,
    Bullets,
    ClaimRow,
    Discrepancy,
    FigureEntry,
    Paragraph,
    Table,
)
from platoonlab.scenarios import Scenario
from platoonlab.simulation import SimulationResult

_KEY_FILE = "key"
PART_MODE = 0o600
"""Permissions of a cached part: read and written by its owner only."""
_BLOCK = (Paragraph, Bullets, Table)
REPORT_FIELDS: dict[str, type | tuple[type, ...]] = {
    "rows": ClaimRow, "discrepancies": Discrepancy, "figures": FigureEntry,
    "baselines": _BLOCK, "margins": _BLOCK, "beyond": BeyondFeature}
"""The report's lists a part keeps, with the type of their items."""

log = logging.getLogger(__name__)


_OUTPUT_NAME = re.compile(r"(fig\d+\.(png|pdf|svg)|report\.md|report\.html)")
"""The names of the files a reproduction writes into its output directory."""


def is_output_name(name: str) -> bool:
    """Whether ``name`` is one a reproduction writes (``figNN.<format>``, ``report.md``,
    ``report.html``): the only files it replaces or removes in its output directory."""
    return _OUTPUT_NAME.fullmatch(name) is not None


def foreign_entries(out_dir: Path, cache_dir: Path | None) -> list[str]:
    """The entries of ``out_dir`` a reproduction did not write (its files, its cache
    directory): ``reproduce`` refuses such a directory rather than replace or remove them."""
    if not out_dir.is_dir():
        return []
    cache = None if cache_dir is None else cache_dir.resolve()
    return sorted(p.name for p in out_dir.iterdir()
                  if not (is_output_name(p.name) and p.is_file())
                  and not (cache is not None and p.resolve() == cache and p.is_dir()))


def run_key(quick: bool, plot_format: str, *scenarios: Scenario, titles: bool = False,
            font: str = "") -> str:
    """Hash of what a reproduction's results depend on: version, options (the figures' font
    settings ``font`` included: a resumed run drew figures 2–9 in one font and the rest in
    another), scenarios."""
    options: dict[str, object] = {"version": __version__, "quick": quick,
                                  "plot_format": plot_format, "font": font,
                                  "scenarios": [s.to_dict() for s in scenarios]}
    if titles:  # (absent when False: the key of a run without titles is unchanged)
        options["titles"] = True
    payload = json.dumps(options, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


class StepCache:
    """Finished parts of one reproduction (see the module's notes).

    Parameters
    ----------
    cache_dir : Path
        Where the parts are kept.
    out_dir : Path
        The output directory the parts' figures are in.
    key : str
        :func:`run_key` of this run; another key in ``cache_dir`` removes the earlier run's
        figures and reports from ``out_dir``.
    """

    def __init__(self, cache_dir: Path, out_dir: Path, key: str) -> None:
        self.dir = cache_dir
        self.out_dir = out_dir
        key_file = cache_dir / _KEY_FILE
        old = key_file.read_text("utf-8").strip() if key_file.is_file() else None
        if old != key:
            for item in out_dir.iterdir():  # only what a reproduction writes (never a user's)
                if is_output_name(item.name) and (item.is_symlink() or item.is_file()):
                    item.unlink()
            cache_dir.mkdir(parents=True, exist_ok=True)
            with atomic_path(key_file) as tmp:
                tmp.write_text(key + "\n", encoding="utf-8")
        self.valid = True
        """Whether every part before the next one was restored (later parts need them)."""

    def _path(self, k: int) -> Path:
        return self.dir / f"part-{k:02d}.pickle"

    def _files(self) -> list[str]:
        return sorted(p.name for p in self.out_dir.iterdir() if p.is_file())

    def restore(self, k: int, state: dict[str, Any]) -> bool:
        """Load part ``k`` into ``state`` (in place) if it finished earlier; ``False`` if not
        (or if a part before it was not restored, one of its files is gone, or its file is
        not a part this program wrote: see the module's notes)."""
        if not self.valid:
            return False
        saved = self._load(k)
        if saved is None or not set(saved["files"]) <= set(self._files()):
            self.valid = False
            return False
        rep = state["rep"]
        for name, value in saved["rep"].items():
            setattr(rep, name, value)
        state["runs"].clear()
        state["runs"].update(saved["runs"])
        state["certs"][:] = saved["certs"]
        return True

    def _load(self, k: int) -> dict[str, Any] | None:
        """Part ``k`` as it was stored, or None (with a note) if it cannot be used."""
        path = self._path(k)
        if not path.exists():
            return None
        try:
            problem = _unsafe_file(path)
            if problem is None:
                with open(path, "rb") as fh:
                    saved = pickle.load(fh)
                problem = _malformed(saved)
        except Exception as exc:  # whatever a bad file raises, it is a cache miss
            problem = f"cannot be loaded ({type(exc).__name__}: {shorten(str(exc))})"
        if problem is not None:
            log.info("reproduce: cached part %d (%s) %s; computing it again", k, path, problem)
            return None
        return dict(saved)

    def store(self, k: int, state: dict[str, Any]) -> None:
        """Keep part ``k`` (written atomically: a kill leaves no half part; mode
        :data:`PART_MODE`)."""
        rep = state["rep"]
        saved = {"rep": {name: getattr(rep, name) for name in REPORT_FIELDS},
                 "runs": dict(state["runs"]), "certs": list(state["certs"]),
                 "files": self._files()}
        self.valid = False  # parts after this one are computed anew
        try:
            data = pickle.dumps(saved, protocol=pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, TypeError, AttributeError) as exc:
            log.warning("reproduce: part %d cannot be cached (%s); a restart computes it "
                        "again", k, exc)
            return
        with atomic_path(self._path(k)) as tmp:
            tmp.write_bytes(data)
            tmp.chmod(PART_MODE)


def _unsafe_file(path: Path) -> str | None:
    """Why ``path`` must not be unpickled (not a regular file owned by this user and
    writable by no one else), or None."""
    info = path.lstat()
    if not stat.S_ISREG(info.st_mode):
        return "is not a regular file"
    getuid = getattr(os, "getuid", None)
    if getuid is not None and info.st_uid != getuid():
        return f"is owned by another user (uid {info.st_uid}): not read"
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return "is writable by other users: not read"
    return None


def _all(items: Any, kind: type | tuple[type, ...]) -> bool:
    return isinstance(items, list) and all(isinstance(item, kind) for item in items)


def _malformed(saved: Any) -> str | None:
    """What is wrong with a loaded part (not the mapping :meth:`StepCache.store` writes, of
    the expected types), or None."""
    if not isinstance(saved, dict) or set(saved) != {"rep", "runs", "certs", "files"}:
        return f"is not a part (it holds an object of type {type(saved).__name__})"
    rep, runs = saved["rep"], saved["runs"]
    if not isinstance(rep, dict) or set(rep) != set(REPORT_FIELDS) or not all(
            _all(rep[name], kind) for name, kind in REPORT_FIELDS.items()):
        return "holds a malformed report"
    if not isinstance(runs, dict) or not all(
            isinstance(key, str) and isinstance(run, SimulationResult)
            for key, run in runs.items()):
        return "holds malformed runs"
    if not _all(saved["certs"], SeedCertificates) or not _all(saved["files"], str):
        return "holds malformed certificates or file names"
    return None
