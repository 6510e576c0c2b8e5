"""Argument checks of the public stability functions: gains, delays, matrices and
eigenvalues, each refused in one :class:`~platoonlab.errors.ArgumentError` naming the function
and the argument (not a ``LinAlgError`` from deep inside, nor a margin of garbage)."""

from __future__ import annotations

from typing import Any

import numpy as np

from platoonlab._args import got, require_choice, require_real
from platoonlab.errors import ArgumentError

MAX_MODES = 10_000_000
"""Most eigenvalues (followers) a closed-form spectrum is made for (80 MB)."""


def gains(function: str, kx: Any, kv: Any, ka: Any) -> tuple[float, float, float]:
    """The consensus gains (1/s³, 1/s², 1/s) as finite floats."""
    return (require_real(kx, function, "kx"), require_real(kv, function, "kv"),
            require_real(ka, function, "ka"))


STATES = ("all", "received")
"""Which states the delay applies to: every state (seed eq. 17) or the received ones only."""


def states(function: str, value: Any) -> str:
    """``states``: ``"all"`` or ``"received"`` (any other string computed the received mode)."""
    return require_choice(value, function, "states", STATES)


def delay(function: str, value: Any, argument: str = "tau") -> float:
    """A delay (s): a finite float >= 0."""
    return require_real(value, function, argument, minimum=0.0)


def real_matrix(function: str, value: Any, argument: str = "H") -> np.ndarray:
    """A non-empty square matrix of finite real numbers, as floats (complex entries refused:
    ``H`` of a graph is real)."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        raise ArgumentError(function, argument, f"must be a square matrix, {got(value)}"
                            ) from None
    if array.ndim != 2 or array.shape[0] != array.shape[1] or array.size == 0:
        raise ArgumentError(function, argument, f"must be a non-empty square matrix, got shape "
                                                f"{array.shape}")
    if not (np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating)
            or array.dtype == np.bool_):
        raise ArgumentError(function, argument, f"must hold real numbers, got {array.dtype} "
                                                "entries")
    array = array.astype(float)
    if not np.all(np.isfinite(array)):
        raise ArgumentError(function, argument, "entries must be finite")
    return array


def eigenvalues(function: str, value: Any, argument: str = "eigenvalues") -> np.ndarray:
    """A non-empty list of finite (real or complex) eigenvalues, as a complex array."""
    try:
        array = np.atleast_1d(np.asarray(value, dtype=complex)).ravel()
    except (TypeError, ValueError):
        raise ArgumentError(function, argument, f"must be numbers, {got(value)}") from None
    if array.size == 0:
        raise ArgumentError(function, argument, "needs at least one eigenvalue")
    if not np.all(np.isfinite(array)):
        raise ArgumentError(function, argument, "entries must be finite")
    return array


def count(function: str, value: Any, argument: str = "n", most: int = MAX_MODES) -> int:
    """A count: an integer in 1 … ``most``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ArgumentError(function, argument, f"must be an integer, {got(value)}")
    if not 1 <= int(value) <= most:
        raise ArgumentError(function, argument, f"must be in 1 … {most:,}, got {int(value):,}")
    return int(value)
