"""The error raised when SUMO cannot run a scenario."""

from __future__ import annotations

from platoonlab.errors import PlatoonlabInputError


class SumoError(PlatoonlabInputError):
    """SUMO is missing, failed to start, or cannot represent the scenario (one-line message)."""
