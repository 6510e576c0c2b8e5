"""Checks of the Python API's arguments: a wrong type or value raises
:class:`~platoonlab.errors.ArgumentError` naming the function and the argument, before it can
fail deep inside (in pathlib, NumPy or a solver) with an error that names neither. (A
scenario argument: :func:`platoonlab.scenarios._load.require_scenario`.)

NumPy scalars are accepted wherever a number is (``np.int64(5)``, ``np.float64(0.1)``).
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Iterable, Sequence
from typing import Any

from platoonlab.errors import ArgumentError, show_value

__all__ = ["first_repeated", "got", "require_bool", "require_choice", "require_int",
           "require_iterable", "require_names", "require_path", "require_real", "require_text"]


def got(value: Any) -> str:
    """``"got TYPE VALUE"`` for a message (the value cut short)."""
    return f"got {type(value).__name__} {show_value(value)}"


def require_path(value: Any, function: str, argument: str) -> str | os.PathLike[str]:
    """``value`` if it is a ``str`` or a path (``os.PathLike``)."""
    if isinstance(value, str) or (isinstance(value, os.PathLike)
                                  and isinstance(os.fspath(value), str)):
        return value
    hint = (" (a mapping is read by platoonlab.scenarios.from_mapping)"
            if isinstance(value, dict) else "")
    raise ArgumentError(function, argument, f"must be a file name or path, {got(value)}{hint}")


def require_real(value: Any, function: str, argument: str, *, positive: bool = False,
                 minimum: float | None = None) -> float:
    """``value`` as a finite float (an int or a NumPy scalar accepted, a bool not)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ArgumentError(function, argument, f"must be a number, {got(value)}")
    number = float(value)
    if not math.isfinite(number):
        raise ArgumentError(function, argument, f"must be finite, got {number}")
    if positive and number <= 0:
        raise ArgumentError(function, argument, f"must be > 0, got {number:g}")
    if minimum is not None and number < minimum:
        raise ArgumentError(function, argument, f"must be >= {minimum:g}, got {number:g}")
    return number


def require_int(value: Any, function: str, argument: str, *, minimum: int | None = None,
                maximum: int | None = None) -> int:
    """``value`` as an int (a NumPy integer accepted, a bool or a float not)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ArgumentError(function, argument, f"must be an integer, {got(value)}")
    number = int(value)
    if minimum is not None and number < minimum:
        raise ArgumentError(function, argument, f"must be >= {minimum}, got {number}")
    if maximum is not None and number > maximum:
        raise ArgumentError(function, argument, f"must be <= {maximum}, got {number}")
    return number


def require_iterable(value: Any, function: str, argument: str, what: str) -> list[Any]:
    """``value`` as a list, if it is an iterable that is not a string or a mapping."""
    if isinstance(value, str | bytes | dict) or not isinstance(value, Iterable):
        raise ArgumentError(function, argument, f"must be a list of {what}, {got(value)}")
    return list(value)


def require_text(value: Any, function: str, argument: str) -> str | None:
    """``value`` if it is a ``str`` or ``None``."""
    if value is not None and not isinstance(value, str):
        raise ArgumentError(function, argument, f"must be text or None, {got(value)}")
    return value


def require_bool(value: Any, function: str, argument: str) -> bool:
    """``value`` if it is a ``bool`` (a NumPy bool accepted; 0, 1 or ``"yes"`` not)."""
    numpy_bool = type(value).__module__ == "numpy" and type(value).__name__ in ("bool", "bool_")
    if not (isinstance(value, bool) or numpy_bool):
        raise ArgumentError(function, argument, f"must be True or False, {got(value)}")
    return bool(value)


def require_choice(value: Any, function: str, argument: str, known: Iterable[str]) -> str:
    """``value`` if it is one of the strings ``known``."""
    choices = tuple(known)
    if not isinstance(value, str) or value not in choices:
        raise ArgumentError(function, argument,
                            f"must be one of {', '.join(choices)}, {got(value)}")
    return value


def require_names(value: Any, function: str, argument: str, known: Iterable[str]
                  ) -> tuple[str, ...]:
    """``value`` as a tuple of distinct names from ``known``: a list, not a bare string (which
    would be read letter by letter); it may be empty."""
    choices = tuple(known)
    if isinstance(value, str):
        example = value if value in choices else choices[0]
        raise ArgumentError(function, argument, f"must be a list of names, {got(value)} (give "
                            f"a list, e.g. [{example!r}])")
    names = tuple(require_iterable(value, function, argument, "names"))
    for name in names:
        if not isinstance(name, str) or name not in choices:
            raise ArgumentError(function, argument, f"unknown name {show_value(name)}; "
                                f"expected some of {', '.join(choices)}")
    repeated = first_repeated(names)
    if repeated is not None:
        raise ArgumentError(function, argument, f"{repeated!r} is given twice")
    return names


def check_plot_options(function: str, options: dict[str, Any]) -> None:
    """Refuse a ``title`` that is not text and an ``ax`` that is not an axes (something to
    ``.plot`` on), naming ``function``: they failed deep in matplotlib."""
    require_text(options.get("title"), function, "title")
    ax = options.get("ax")
    if ax is not None and not callable(getattr(ax, "plot", None)):
        raise ArgumentError(function, "ax", f"must be a matplotlib Axes or None, {got(ax)}")


def first_repeated(items: Sequence[Any]) -> Any:
    """The first item of ``items`` that an earlier one equals (None if they are distinct)."""
    return next((item for i, item in enumerate(items) if item in items[:i]), None)
