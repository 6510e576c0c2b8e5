"""What a design varies and requires: parameter bounds and requirements, parsed from text.

``--vary controller.beta=0.5:8`` becomes a :class:`Bound`; ``--constraint decay_rate>=0.2``
and ``--min-margin 0.3`` become :class:`Requirement` objects over the measures of
:mod:`platoonlab.design._measures`. Bad text raises
:class:`~platoonlab.errors.PlatoonlabInputError` with one line naming the flag.
"""

from __future__ import annotations

import math
import operator
import re
from collections.abc import Callable
from dataclasses import dataclass

from platoonlab.errors import PlatoonlabInputError

__all__ = ["OPERATORS", "Bound", "Requirement", "parse_constraint", "parse_vary"]

OPERATORS: dict[str, Callable[[float, float], bool]] = {
    ">=": operator.ge, "<=": operator.le, ">": operator.gt, "<": operator.lt}
"""Comparisons a requirement may use."""

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_VARY = re.compile(rf"\s*([A-Za-z0-9_.\-]+)\s*=\s*({_NUMBER})\s*:\s*({_NUMBER})\s*")
_CONSTRAINT = re.compile(rf"\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:(>=|<=|>|<)\s*({_NUMBER}))?\s*")


@dataclass(frozen=True)
class Bound:
    """One varied scenario key and its range.

    Attributes
    ----------
    key : str
        Dotted scenario key (``"controller.beta"``), a real number in its own SI unit.
    low, high : float
        Inclusive bounds, ``low < high``, in the key's unit.
    """

    key: str
    low: float
    high: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high)) or self.low >= self.high:
            raise PlatoonlabInputError(
                f"--vary {self.key}: needs finite bounds LO < HI, got {self.low:g}:{self.high:g}")


@dataclass(frozen=True)
class Requirement:
    """A requirement on a measure of the designed scenario.

    Attributes
    ----------
    measure : str
        Name of a measure (:data:`platoonlab.design.MEASURES`).
    op : str or None
        One of :data:`OPERATORS`; ``None`` for a yes/no measure (``string_stable``).
    bound : float
        The number compared with (in the measure's unit; unused for yes/no measures).
    label : str
        How it is named in messages (``"--min-margin 0.3"``, ``"decay_rate>=0.2"``).
    """

    measure: str
    op: str | None = None
    bound: float = math.nan
    label: str = ""

    def holds(self, value: float) -> bool:
        """Whether ``value`` (``1.0``/``0.0`` for a yes/no measure) meets it."""
        if self.op is None:
            return bool(value == 1.0)
        return not math.isnan(value) and OPERATORS[self.op](value, self.bound)

    def shortfall(self, value: float) -> float:
        """How far ``value`` is from meeting it: 0 when met, else a positive relative distance
        (1 for a failed yes/no measure or a value that is not a number)."""
        if self.holds(value):
            return 0.0
        if self.op is None or math.isnan(value):
            return 1.0
        return min(abs(value - self.bound) / max(abs(self.bound), 1e-9), 1e6) or 1e-12


def parse_vary(text: str) -> Bound:
    """``"KEY=LO:HI"`` as a :class:`Bound` (one line naming ``--vary`` if malformed)."""
    m = _VARY.fullmatch(text)
    if m is None:
        raise PlatoonlabInputError(f"--vary {text!r}: expected KEY=LO:HI, e.g. controller.beta=0.5:8")
    return Bound(m.group(1), float(m.group(2)), float(m.group(3)))


def parse_constraint(text: str, boolean: Callable[[str], bool | None]) -> Requirement:
    """``"NAME"``, ``"NAME>=X"``, ``"NAME<=X"`` (or ``>``, ``<``) as a :class:`Requirement`.

    Parameters
    ----------
    text : str
    boolean : callable
        ``boolean(name)``: whether a measure is yes/no, ``None`` if there is no such measure.
    """
    m = _CONSTRAINT.fullmatch(text)
    if m is None:
        raise PlatoonlabInputError(f"--constraint {text!r}: expected NAME, NAME>=X or NAME<=X "
                                   "(e.g. string_stable, decay_rate>=0.2)")
    name, op, number = m.group(1), m.group(2), m.group(3)
    kind = boolean(name)
    if kind is None:
        raise PlatoonlabInputError(f"--constraint {text!r}: no measure named {name!r}")
    if kind and op is not None:
        raise PlatoonlabInputError(f"--constraint {text!r}: {name} is yes/no; write it alone")
    if not kind and op is None:
        raise PlatoonlabInputError(f"--constraint {text!r}: {name} is a number; compare it "
                                   f"(e.g. {name}>=1)")
    return Requirement(name, op, float(number) if number is not None else math.nan,
                       text.replace(" ", ""))
