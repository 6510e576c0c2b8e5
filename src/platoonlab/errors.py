"""Exceptions raised by platoonlab.

Every error a user can cause by their input derives from :class:`PlatoonlabInputError`; the
CLI turns one into a single line on stderr and exit code 2.
"""

from __future__ import annotations

__all__ = ["PlatoonlabInputError", "ScenarioError", "TopologyError"]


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
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {reason}")


class TopologyError(PlatoonlabInputError):
    """A communication topology is invalid (e.g. a follower the leader cannot reach)."""
