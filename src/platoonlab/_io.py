"""Small I/O helpers: atomic writes, so an interrupted run never leaves a half-written file.

Output directories (ownership markers, staging, locks) are :mod:`platoonlab._outdir`.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import Any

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
    try:
        tmp = _create_exclusive(where, f".{path.name}.", ".part")
    except OSError as exc:  # (a read-only directory) name the file asked for
        raise OSError(exc.errno or errno.EIO, exc.strerror or str(exc), str(path)) from None
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        if exc.filename not in (None, str(tmp), tmp):
            raise
        # name the file being written, not its temporary twin (a full disk, "File too
        # large" from a writer that gives no name)
        raise OSError(exc.errno or errno.EIO, exc.strerror or str(exc), str(path)) from None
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
