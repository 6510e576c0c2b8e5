"""Progress of a run as it integrates: reported to whoever asked for it (the CLI's bar).

The compiled loop returns to Python every :data:`~platoonlab.simulation._integrator.CHUNK_WORK`
steps × states (0.1–1 s of work); :func:`~platoonlab.simulation._integrator.integrate` then
reports the fraction of the run done to the callable :func:`reporting_progress` installed, if
any (none by default: a run in a sweep or a script reports nothing and pays nothing).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar

__all__ = ["reporting_progress", "run_progress"]

_REPORT: ContextVar[Callable[[float], None] | None] = ContextVar("platoonlab_run_progress",
                                                                default=None)


def run_progress() -> Callable[[float], None] | None:
    """The callable a run reports the fraction of its duration done to (0 … 1), or None."""
    return _REPORT.get()


@contextmanager
def reporting_progress(report: Callable[[float], None]) -> Iterator[None]:
    """Within the block, runs report their progress to ``report(fraction)``: the simulated
    time over the duration, 0 … 1 (a run integrated again from the start, as the status check
    may, reports from 0 again)."""
    token = _REPORT.set(report)
    try:
        yield
    finally:
        _REPORT.reset(token)
