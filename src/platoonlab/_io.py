"""Small I/O helpers: atomic writes, so an interrupted run never leaves a half-written file,
and staged output directories, so an interrupted run never leaves one that looks complete."""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from platoonlab.errors import PlatoonlabInputError

_ATTEMPTS = 100
"""Random names tried before giving up (as :func:`tempfile.mkstemp` does)."""


def _create_exclusive(where: Path, prefix: str, suffix: str) -> Path:
    """Create a new empty file with a random name in ``where`` and return its path.

    Unlike :func:`tempfile.mkstemp` (always mode 0600), the file is created with mode 0666 and
    the process umask applies, as for :func:`open`: 0644 under a umask of 022, 0600 under 077.
    ``O_EXCL`` makes the creation race-free, as in ``mkstemp``.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(_ATTEMPTS):
        name = where / f"{prefix}{secrets.token_hex(6)}{suffix}"
        try:
            fd = os.open(name, flags, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return name
    raise FileExistsError(f"{where}: no free temporary name for {prefix}*{suffix}")


@contextlib.contextmanager
def atomic_path(path: Path, scratch: Path | None = None) -> Iterator[Path]:
    """Yield a temporary path; rename it onto ``path`` only on success.

    The temporary file lives beside ``path``, or in ``scratch`` (a directory on the same file
    system) so that a process killed mid-write (SIGKILL: no clean-up runs) leaves its
    half-written file there and never in ``path``'s directory.

    The file gets the permissions :func:`open` would give it: 0666 less the umask (0644 under
    the usual 022). The rename keeps them.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    where = path.parent if scratch is None else scratch
    where.mkdir(parents=True, exist_ok=True)
    tmp = _create_exclusive(where, f".{path.name}.", ".part")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def json_safe(data: Any) -> Any:
    """``data`` with every non-finite float as ``None`` (strict JSON: an infinite margin is
    ``null``), through dicts, lists and tuples."""
    if isinstance(data, dict):
        return {k: json_safe(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [json_safe(v) for v in data]
    if isinstance(data, float) and not math.isfinite(data):
        return None
    return data


def write_json(path: Path, data: Any) -> Path:
    """Write ``data`` as indented, strict JSON atomically (non-finite floats as ``null``)."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n",
                       encoding="utf-8")
    return path


RUN_MARKER = ".platoonlab-run.json"
"""File in an output directory naming the command that wrote it (and its version)."""


class OutputDirError(PlatoonlabInputError):
    """An output directory that a command may not replace."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_siblings(target: Path) -> None:
    """Remove staging and old copies of ``target`` left by processes that no longer run
    (a ``kill -9`` between writing and swapping)."""
    for stale in target.parent.glob(f".{target.name}.*-*-*"):
        kind, _, rest = stale.name[len(target.name) + 2:].partition("-")
        pid = rest.partition("-")[0]
        if kind in ("staging", "old") and pid.isdigit() and not _pid_alive(int(pid)):
            shutil.rmtree(stale, ignore_errors=True)


def check_replaceable(target: Path, command: str, signature: str) -> None:
    """Refuse to replace ``target`` unless it is absent, empty, or an earlier output of
    ``command`` (its marker, or, written before markers, its ``signature`` file)."""
    if not target.exists():
        return
    if not target.is_dir():
        raise OutputDirError(f"{target}: --out exists and is not a directory")
    if not any(target.iterdir()):
        return
    marker = target / RUN_MARKER
    if marker.is_file():
        try:
            owner = json.loads(marker.read_text("utf-8")).get("command")
        except (OSError, ValueError, AttributeError):
            owner = None
        if owner == command:
            return
    elif (target / signature).is_file():
        return
    raise OutputDirError(f"{target}: --out holds files that are not an earlier "
                         f"'platoonlab {command}' output; {command} replaces the whole "
                         "directory, so give a new or empty one")


def swap_in(stage: Path, target: Path, command: str) -> None:
    """Mark ``stage`` as a complete output of ``command`` and put it in ``target``'s place.

    The previous ``target`` is renamed aside, the stage renamed onto ``target`` and the old
    copy removed: at every instant ``target`` is either the old complete output, absent, or
    the new complete output, never a mix.
    """
    from platoonlab._version import __version__

    write_json(stage / RUN_MARKER, {"command": command, "version": __version__})
    if target.exists():
        old = target.parent / f".{target.name}.old-{os.getpid()}-{secrets.token_hex(4)}"
        os.rename(target, old)
        os.rename(stage, target)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(stage, target)


@contextlib.contextmanager
def staged_output(target: Path, command: str, signature: str) -> Iterator[Path]:
    """Yield a fresh staging directory beside ``target``; swap it in when the block ends.

    Parameters
    ----------
    target : Path
        The output directory (``--out``).
    command : str
        The command writing it (recorded in :data:`RUN_MARKER`).
    signature : str
        A file every complete output of ``command`` holds (``summary.json``): a directory
        written before markers existed is recognised by it.

    Notes
    -----
    An exception (``KeyboardInterrupt`` included) removes the staging directory and leaves
    ``target`` untouched; a ``kill -9`` leaves the staging directory
    (``.<name>.staging-<pid>-<token>``), which the next run beside it removes.

    Raises
    ------
    OutputDirError
        Before anything is written, if ``target`` is not a directory this command may
        replace.
    """
    target = Path(target)
    check_replaceable(target, command, signature)
    target.parent.mkdir(parents=True, exist_ok=True)
    clean_siblings(target)
    stage = target.parent / f".{target.name}.staging-{os.getpid()}-{secrets.token_hex(4)}"
    stage.mkdir()
    try:
        yield stage
        swap_in(stage, target, command)
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)
