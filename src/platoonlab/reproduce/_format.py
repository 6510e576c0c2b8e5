"""How the report prints numbers (one home: every chapter uses these)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np


def num(x: float | None, unit: str = "", digits: int = 4) -> str:
    """A number as the report prints it (``digits`` significant digits, unit, ``—`` if none).

    Parameters
    ----------
    x : float or None
    unit : str
        Appended after a space.
    digits : int
        Significant digits.

    Returns
    -------
    str
        ``—`` for ``None``, ``n/a`` for NaN, ``∞`` / ``−∞`` for infinities.
    """
    if x is None:
        return "—"
    x = float(x)
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    return f"{x:.{digits}g}{(' ' + unit) if unit else ''}"


def nums(xs: Sequence[float], unit: str = "", digits: int = 4) -> str:
    """Comma-separated numbers with the unit once at the end."""
    return ", ".join(num(x, digits=digits) for x in xs) + (f" {unit}" if unit else "")


def per_follower(values: Any, unit: str = "") -> str:
    """One number if every follower has the same value (to 1e-9), else one per follower."""
    v = np.asarray(values, dtype=float)
    if v.size and np.allclose(v, v[0], rtol=1e-9, atol=1e-12):
        return num(float(v[0]), unit) + " (each)"
    return nums([float(x) for x in v], unit)
