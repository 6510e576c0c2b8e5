"""A small TOML writer for scenario data (the standard library reads TOML but cannot write it).

It writes what :meth:`Scenario.to_dict` holds: strings, booleans, integers, floats (``inf``,
``-inf`` and ``nan`` included), arrays, tables and arrays of tables, nested at any depth, so
that ``tomllib.loads(dumps(data)) == data``. A value TOML cannot hold (``None``, an object)
raises :class:`TypeError`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def _key(name: str) -> str:
    """A key, bare when TOML allows it, else quoted."""
    if not isinstance(name, str):
        raise TypeError(f"TOML keys are strings, got {name!r}")
    return name if _BARE_KEY.fullmatch(name) else _string(name)


def _string(text: str) -> str:
    """A basic string with the escapes TOML requires."""
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _float(value: float) -> str:
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    text = repr(value)  # the shortest text that reads back to the same float
    return text if any(c in text for c in ".e") else text + ".0"


def _value(value: Any) -> str:
    """An inline value (tables and arrays of tables inside arrays are written inline)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return _float(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"TOML cannot hold {value!r} ({type(value).__name__})")


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list | tuple) and bool(value) and all(
        isinstance(v, Mapping) for v in value)


def _table(lines: list[str], data: Mapping[str, Any], path: tuple[str, ...]) -> None:
    """Write the plain keys of ``data``, then its tables and arrays of tables."""
    subtables = []
    for name, value in data.items():
        if isinstance(value, Mapping) or _is_table_array(value):
            subtables.append((name, value))
        else:
            lines.append(f"{_key(name)} = {_value(value)}")
    for name, value in subtables:
        sub = (*path, _key(name))
        if isinstance(value, Mapping):
            lines.extend(["", f"[{'.'.join(sub)}]"])
            _table(lines, value, sub)
        else:
            for entry in value:
                lines.extend(["", f"[[{'.'.join(sub)}]]"])
                _table(lines, entry, sub)


def dumps(data: Mapping[str, Any]) -> str:
    """The TOML text of ``data``.

    Parameters
    ----------
    data : Mapping
        String keys; values str, bool, int, float, list/tuple, mapping.

    Returns
    -------
    str
        A TOML document (ending in a newline) that ``tomllib.loads`` reads back to ``data``
        (tuples as lists).

    Raises
    ------
    TypeError
        On a key that is not a string or a value TOML cannot hold (``None``).
    """
    lines: list[str] = []
    _table(lines, data, ())
    return "\n".join(lines).lstrip("\n") + "\n"


__all__ = ["dumps"]
