"""Exceptions raised by platoonlab.

Every error a user can cause by their input derives from :class:`PlatoonlabInputError`; the
CLI turns one into a single line on stderr and exit code 2.
"""

from __future__ import annotations

import reprlib
from typing import Any

__all__ = ["ArgumentError", "ClusterStartError", "PlatoonlabInputError", "ScenarioError",
           "TopologyError", "shorten", "show_value"]

SHOWN_CHARS = 80
"""Characters of a value (or key) an error line shows; longer ones are cut, ending in "…"."""

_REASON_CHARS = 400
"""Longest reason an error line holds (a safety net: values are cut to :data:`SHOWN_CHARS`)."""

_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = SHOWN_CHARS
_REPR.maxlist = _REPR.maxdict = _REPR.maxtuple = 8


def shorten(text: str, limit: int = SHOWN_CHARS) -> str:
    """``text`` on one line, cut to its first ``limit`` characters plus "…" if longer."""
    flat = " ".join(str(text).splitlines())
    return flat if len(flat) <= limit else flat[:limit] + "…"


def show_value(value: Any) -> str:
    """A short repr of a (possibly huge or deeply nested) value for an error line."""
    return shorten(_REPR.repr(value))


class PlatoonlabInputError(ValueError):
    """Bad input given to platoonlab (a file, a key, a value)."""


class ScenarioError(PlatoonlabInputError):
    """A scenario (or sweep) file or mapping is invalid.

    Parameters
    ----------
    source : str
        The file the value came from (or ``"<scenario>"`` for in-memory mappings).
    key : str
        Dotted path of the offending key, e.g. ``"delay.amplitude"``.
    reason : str
        What is wrong, in a few words.
    """

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source = source
        self.key = key
        self.reason = reason
        where = shorten(source, 2 * SHOWN_CHARS)
        if key:
            where = f"{where}: {shorten(key)}"
        super().__init__(f"{where}: {shorten(reason, _REASON_CHARS)}")


class TopologyError(PlatoonlabInputError):
    """A communication topology is invalid (e.g. a follower the leader cannot reach)."""


class ClusterStartError(RuntimeError):
    """A sweep's LocalCluster whose worker processes did not start (the CLI: one line on
    stderr, exit code 2, as a file that cannot be written)."""


class ScenarioChangeWarning(UserWarning):
    """A change to a scenario (``Scenario.replace``) reset values not given anew (e.g. a new
    ``followers.count`` drops per-follower lists that had no common value)."""


class ArgumentError(PlatoonlabInputError, TypeError):
    """An argument of a Python function that is of the wrong type or out of range.

    It is both a :class:`PlatoonlabInputError` (one line, naming the function and the
    argument) and a :class:`TypeError` (what Python code catches for a wrong argument).

    Parameters
    ----------
    function : str
        The function called (``"simulate"``).
    argument : str
        The argument at fault (``"scenario"``).
    reason : str
        What is wrong.
    """

    def __init__(self, function: str, argument: str, reason: str) -> None:
        self.function = function
        self.argument = argument
        self.reason = reason
        super().__init__(f"{function}: {argument}: {shorten(reason, _REASON_CHARS)}")
