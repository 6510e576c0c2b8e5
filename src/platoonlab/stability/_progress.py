"""Progress of a long certification, on the ``platoonlab.stability`` logger.

A stage is logged at INFO once the work has taken more than :data:`PROGRESS_AFTER` seconds
(at DEBUG before), so a quick ``certify`` stays silent and a long one (``certify switching``
takes tens of seconds) says what it is doing. The CLI shows INFO on stderr by default.
"""

from __future__ import annotations

import logging
import time

__all__ = ["PROGRESS_AFTER", "Progress"]

PROGRESS_AFTER = 3.0
"""Seconds after which the stages of a certification are logged at INFO."""

log = logging.getLogger("platoonlab.stability")


class Progress:
    """Log the stages of one piece of work (``what``), loudly once it has become long.

    Parameters
    ----------
    what : str
        What is being done (the prefix of every line).
    after : float, optional
        Seconds after which stages are logged at INFO (default :data:`PROGRESS_AFTER`).
    """

    def __init__(self, what: str, after: float | None = None) -> None:
        self.what = what
        self.after = float(PROGRESS_AFTER if after is None else after)
        self.start = time.monotonic()

    def __call__(self, stage: str) -> None:
        """Log that ``stage`` starts now."""
        elapsed = time.monotonic() - self.start
        level = logging.INFO if elapsed >= self.after else logging.DEBUG
        log.log(level, "%s: %s (%.0f s so far)", self.what, stage, elapsed)
