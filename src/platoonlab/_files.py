"""Reading input files defensively: what a scenario, sweep or profile file may be, and how much
of it is read.

Every input file is read through :func:`read_input_text`: it must be a regular file (not a
directory, a device such as ``/dev/urandom``, or a FIFO), at most :data:`MAX_INPUT_BYTES`
long, and UTF-8 text (a leading byte-order mark, which Windows editors write, is dropped).
Anything else raises :class:`~platoonlab.errors.ScenarioError` with one line naming the file
and what is wrong, before more than the limit is read. :func:`read_input_json` reads a JSON
file the same way (a run marker, a sweep manifest), any nesting depth included.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

from platoonlab.errors import ScenarioError

MAX_INPUT_BYTES = 64 * 1024 * 1024
"""Largest input file read (scenario, sweep, leader-profile CSV, manifest), bytes (64 MiB)."""


EMPTY_PATH = "is an empty path (no file name given)"
"""Why an empty file name is refused: ``Path("")`` would be the current directory."""


def require_file_name(name: str, what: str) -> None:
    """Refuse an empty file name before it becomes ``Path("")`` (the current directory).

    Parameters
    ----------
    name : str
        The file name as given.
    what : str
        What it names, for the message (``"scenario"``, ``"sweep file"``).

    Raises
    ------
    ScenarioError
        ``'<what> "": is an empty path (no file name given)'``.
    """
    if not name:
        raise ScenarioError(f'{what} ""', "", EMPTY_PATH)


def input_problem(path: Path) -> str | None:
    """Why ``path`` cannot be read as an input file (``None``: it is a regular file).

    Parameters
    ----------
    path : Path

    Returns
    -------
    str or None
        ``"no such file"``, ``"is a directory, not a file"``, ``"is not a regular file (a
        device, FIFO or socket)"``, ``"is not a file name (it holds a NUL character)"``, or
        ``None``.
    """
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "no such file"
    except ValueError:  # os.stat refuses a name holding NUL
        return "is not a file name (it holds a NUL character)"
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    if stat.S_ISDIR(mode):
        return "is a directory, not a file"
    if not stat.S_ISREG(mode):
        return "is not a regular file (a device, FIFO or socket)"
    return None


def read_input_text(path: Path, source: str | None = None, key: str = "",
                    limit: int | None = None) -> str:
    """The UTF-8 text of an input file, refusing what is not a bounded regular text file.

    Parameters
    ----------
    path : Path
        The file.
    source : str, optional
        Name for the message (default: ``path``).
    key : str
        The key that named the file (``"leader.profile.file"``), if any.
    limit : int, optional
        Largest size read, bytes (default :data:`MAX_INPUT_BYTES`).

    Returns
    -------
    str

    Raises
    ------
    ScenarioError
        Naming ``source`` and ``key``: missing, a directory, not a regular file, larger than
        ``limit``, or not UTF-8 text.
    """
    where = str(path) if source is None else source
    limit = MAX_INPUT_BYTES if limit is None else limit
    problem = input_problem(path)
    if problem is not None:
        raise ScenarioError(where, key, problem if not key else f"{path}: {problem}")
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise ScenarioError(where, key, f"cannot be read ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise ScenarioError(where, key, f"is larger than the limit of {limit // 2**20} MiB "
                                        "for an input file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(where, key, f"is not UTF-8 text (byte {exc.start}: "
                                        f"{data[exc.start:exc.start + 1]!r})") from None
    return text.removeprefix(BYTE_ORDER_MARK)


BYTE_ORDER_MARK = "\ufeff"
"""U+FEFF at the start of a file: a UTF-8 byte-order mark (dropped; not part of the text)."""


def read_input_json(path: Path, what: str) -> Any:
    """The parsed JSON of an input file read by :func:`read_input_text`.

    Parameters
    ----------
    path : Path
    what : str
        What the file should be, for the message (``"a sweep manifest"``).

    Returns
    -------
    Any
        The parsed value (any JSON type: the caller checks its shape).

    Raises
    ------
    ScenarioError
        Naming ``path``: every refusal of :func:`read_input_text`, text that is not JSON, or
        arrays and objects nested deeper than Python's recursion allows.
    """
    text = read_input_text(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError(str(path), "", f"not {what} (not valid JSON: {exc})") from None
    except RecursionError:
        raise ScenarioError(str(path), "", f"not {what} (JSON nested too deeply to read)"
                            ) from None


__all__ = ["BYTE_ORDER_MARK", "EMPTY_PATH", "MAX_INPUT_BYTES", "input_problem", "read_input_json",
           "read_input_text", "require_file_name"]
