"""Strict reading of nested mappings (parsed TOML) with errors that name file, key and reason."""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Iterable, Mapping
from typing import Any

from platoonlab._files import EMPTY_PATH
from platoonlab.errors import ScenarioError, show_value

INT64_MAX = 2**63 - 1
"""Largest integer a scenario or sweep key may hold (a seed, a count): integers are stored
(Parquet, NetCDF) and drawn (NumPy) as 64-bit integers."""
INT64_MIN = -(2**63)
"""Smallest integer a key may hold."""
LARGEST_NUMBER = 1e12
"""Largest magnitude of a number a scenario takes (SI units: no position, mass, force, gain or
time of a platoon comes near it; a larger one overflows float64 in the model's squares and
the certificates' products). A key that means "no limit" takes ``inf``."""


def physical_problem(value: float) -> str | None:
    """Why a finite number is no physical quantity in SI units (a magnitude above
    :data:`LARGEST_NUMBER`, or subnormal), or ``None``."""
    if abs(value) > LARGEST_NUMBER:
        return (f"must be at most {LARGEST_NUMBER:g} in magnitude (a physical value in SI "
                f"units; inf where a key takes it), got {value:g}")
    if 0.0 < abs(value) < sys.float_info.min:
        return f"is a subnormal number ({value:g}): not a physical value; give 0 or a normal number"
    return None


CONTROL_CHARACTERS = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029]")
"""Characters no string value may hold: NUL (refused by file names, HDF5 strings and C
libraries), the other C0/C1 controls, newline and tab included, and the Unicode line and
paragraph separators (a value ends up on one line of a message, in a file name or in a NetCDF
attribute)."""


def _range_note(maximum: int) -> str:
    return " (2**63 − 1, the largest 64-bit integer)" if maximum == INT64_MAX else ""


def control_problem(text: str) -> str | None:
    """Why ``text`` is not one line of printable text: its first character of
    :data:`CONTROL_CHARACTERS`, named and shown as an escape (``None``: there is none)."""
    found = CONTROL_CHARACTERS.search(text)
    if found is None:
        return None
    bad = found.group()
    what = "a NUL character" if bad == "\0" else "a control character"
    return (f"holds {what} ({repr(bad)[1:-1]} at position {found.start()}): a value must "
            "be one line of printable text")


class Reader:
    """Reads typed values from one table of a scenario, remembering which keys were used.

    Parameters
    ----------
    source : str
        File name (or ``"<scenario>"``) for messages.
    data : Mapping
        The table.
    prefix : str
        Dotted path of the table (``""`` at the top).
    """

    def __init__(self, source: str, data: Any, prefix: str = "") -> None:
        if not isinstance(data, Mapping):
            raise ScenarioError(source, prefix or "<top>", "must be a table")
        self.source = source
        self.data = data
        self.prefix = prefix
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        """Dotted path of ``name``."""
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, reason: str) -> ScenarioError:
        """A :class:`ScenarioError` for key ``name``."""
        return ScenarioError(self.source, self.key(name), reason)

    def has(self, name: str) -> bool:
        """Whether ``name`` is present."""
        return name in self.data

    def raw(self, name: str, default: Any = None) -> Any:
        """The value as parsed, marked used."""
        self.used.add(name)
        return self.data.get(name, default)

    def number(self, name: str, default: float | None = None, *, minimum: float | None = None,
               positive: bool = False, maximum: float | None = None,
               below: float | None = None, infinite: bool = False) -> float:
        """A float (ints accepted) with optional bounds.

        Parameters
        ----------
        name : str
            Key in this table.
        default : float, optional
            Value if the key is absent (``None``: the key is required).
        minimum, maximum : float, optional
            Inclusive bounds.
        positive : bool
            Require a value > 0.
        below : float, optional
            Exclusive upper bound.
        infinite : bool
            Accept ``+inf`` (e.g. "no limit"); otherwise the value must be finite.

        Returns
        -------
        float
        """
        if name not in self.data:
            if default is None:
                raise self.error(name, "is required")
            return float(default)
        value = self.raw(name)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"must be a number, got {show_value(value)}")
        value = float(value)
        if not math.isfinite(value) and not (infinite and value == math.inf):
            raise self.error(name, f"must be finite, got {value}")
        if math.isfinite(value):
            self._physical(name, value)
        if positive and value <= 0:
            raise self.error(name, f"must be > 0, got {value}")
        if minimum is not None and value < minimum:
            raise self.error(name, f"must be >= {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise self.error(name, f"must be <= {maximum}, got {value}")
        if below is not None and value >= below:
            raise self.error(name, f"must be < {below}, got {value}")
        return value

    def _physical(self, name: str, value: float, which: str = "") -> None:
        """Refuse a finite number no physical quantity in SI units takes: a magnitude above
        :data:`LARGEST_NUMBER`, or a subnormal one (0 < |x| < 2.2e-308), whose reciprocal or
        square overflows the model's and the certificates' arithmetic."""
        problem = physical_problem(value)
        if problem is not None:
            raise self.error(name, f"{which}{problem}")

    def optional_number(self, name: str, **bounds: Any) -> float | None:
        """A number, or ``None`` if absent."""
        if name not in self.data:
            return None
        return self.number(name, **bounds)

    def integer(self, name: str, default: int | None = None, *, minimum: int | None = None,
                maximum: int = INT64_MAX) -> int:
        """An integer (a float with an integer value accepted).

        Parameters
        ----------
        name : str
            Key in this table.
        default : int, optional
            Value if the key is absent (``None``: the key is required).
        minimum : int, optional
            Inclusive lower bound.
        maximum : int
            Inclusive upper bound (default :data:`INT64_MAX`: every integer read, a seed
            included, fits the 64-bit integers it is stored and drawn as).

        Returns
        -------
        int
        """
        if name not in self.data:
            if default is None:
                raise self.error(name, "is required")
            return default
        value = self.raw(name)
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise self.error(name, f"must be an integer, got {show_value(value)}")
        if minimum is not None and value < minimum:
            raise self.error(name, f"must be >= {minimum}, got {value}")
        if not INT64_MIN <= value <= maximum:
            low = INT64_MIN if minimum is None else minimum
            raise self.error(name, f"must be in {low} … {maximum}{_range_note(maximum)}, "
                                   f"got {show_value(value)}")
        return int(value)

    def optional_integer(self, name: str, *, minimum: int | None = None,
                         maximum: int = INT64_MAX) -> int | None:
        """An integer, or ``None`` if absent."""
        if name not in self.data:
            return None
        return self.integer(name, minimum=minimum, maximum=maximum)

    def boolean(self, name: str, default: bool) -> bool:
        """A boolean."""
        if name not in self.data:
            return default
        value = self.raw(name)
        if not isinstance(value, bool):
            raise self.error(name, f"must be true or false, got {show_value(value)}")
        return value

    def string(self, name: str, default: str | None = None,
               choices: Iterable[str] | None = None) -> str:
        """A string on one line, optionally one of ``choices``.

        Raises
        ------
        ScenarioError
            Not a string, not one of ``choices``, or holding a NUL or another control
            character (:data:`CONTROL_CHARACTERS`).
        """
        if name not in self.data:
            if default is None:
                raise self.error(name, "is required")
            return default
        value = self.raw(name)
        if not isinstance(value, str):
            raise self.error(name, f"must be a string, got {show_value(value)}")
        problem = control_problem(value)
        if problem is not None:
            raise self.error(name, problem)
        if choices is not None:
            options = tuple(choices)
            if value not in options:
                raise self.error(name, f"must be one of {', '.join(options)}; got {show_value(value)}")
        return value

    def path(self, name: str) -> str:
        """A file name (required): a :meth:`string`, not empty."""
        value = self.string(name)
        if not value:
            raise self.error(name, EMPTY_PATH)
        return value

    def numbers(self, name: str, default: list[float] | None = None, *,
                length: int | None = None, minimum: float | None = None) -> tuple[float, ...]:
        """A list of finite numbers."""
        if name not in self.data:
            if default is None:
                raise self.error(name, "is required")
            return tuple(default)
        value = self.raw(name)
        if not isinstance(value, list):
            raise self.error(name, f"must be a list of numbers, got {show_value(value)}")
        out = []
        for idx, item in enumerate(value):
            if isinstance(item, bool) or not isinstance(item, int | float):
                raise self.error(name, f"entry {idx} must be a number, got {show_value(item)}")
            item = float(item)
            if not math.isfinite(item):
                raise self.error(name, f"entry {idx} must be finite, got {item}")
            self._physical(name, item, f"entry {idx} ")
            if minimum is not None and item < minimum:
                raise self.error(name, f"entry {idx} must be >= {minimum}, got {item}")
            out.append(item)
        if length is not None and len(out) != length:
            raise self.error(name, f"must have {length} entries, got {len(out)}")
        return tuple(out)

    def matrix(self, name: str) -> tuple[tuple[float, ...], ...]:
        """A list of equal-length lists of finite numbers."""
        value = self.raw(name)
        if value is None:
            raise self.error(name, "is required")
        if not isinstance(value, list) or not all(isinstance(r, list) for r in value):
            raise self.error(name, "must be a list of rows (lists of numbers)")
        rows = []
        for r, row in enumerate(value):
            sub = Reader(self.source, {"row": row}, self.key(f"{name}[{r}]"))
            rows.append(sub.numbers("row"))
        if len({len(r) for r in rows}) > 1:
            raise self.error(name, "rows must have equal length")
        return tuple(rows)

    def tables(self, name: str) -> list[Reader]:
        """Readers for a list of tables (``[[name]]``; an empty list if absent).

        Entry ``k`` is named ``name[k]`` in messages.
        """
        value = self.raw(name, [])
        if not isinstance(value, list):
            raise self.error(name, "must be a list of tables ([[...]] entries)")
        return [Reader(self.source, item, self.key(f"{name}[{k}]")) for k, item in enumerate(value)]

    def table(self, name: str, required: bool = False) -> Reader:
        """A sub-table reader (an empty one if absent and not required)."""
        if name not in self.data:
            if required:
                raise self.error(name, "table is required")
            self.used.add(name)
            return Reader(self.source, {}, self.key(name))
        return Reader(self.source, self.raw(name), self.key(name))

    def finish(self) -> None:
        """Raise on the first key that was never read (unknown key)."""
        for name in self.data:
            if name not in self.used:
                raise self.error(name, "unknown key")

    def finish_kind(self, kind: str, params: Mapping[str, Iterable[str]]) -> None:
        """Like :meth:`finish`, saying so when a leftover key is a parameter of another kind.

        Parameters
        ----------
        kind : str
            The table's ``kind``.
        params : Mapping
            The parameter names of every kind.
        """
        for name in self.data:
            if name in self.used:
                continue
            owners = [k for k, names in params.items() if name in names]
            if owners:
                raise self.error(name, f"is not a parameter of kind {kind!r} (it is one of "
                                       f"{', '.join(repr(k) for k in owners)})")
            raise self.error(name, "unknown key")
