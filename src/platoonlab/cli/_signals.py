"""Signals of the command line: SIGTERM ends a command as Ctrl-C does, and a signal that
arrives once the command has returned is ignored.

A batch system ending a job at its time limit (SLURM, ``timeout``) sends SIGTERM. Python's
default for it ends the process at once, so no clean-up runs: a staging directory, a
temporary SUMO directory, a Dask cluster's workers were left behind. Here SIGTERM is turned
into SIGINT, so the command ends as an interrupt does (every ``finally`` runs, a compiled
loop hands it over between steps, :func:`platoonlab._interrupts.deferred_interrupts`),
and the exit status is :data:`EXIT_TERMINATED`.
"""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import Iterator

EXIT_TERMINATED = 128 + signal.SIGTERM
"""Exit status of a command ended by SIGTERM (143: the shell's convention)."""


class Termination:
    """Whether SIGTERM ended the command (set by the handler of :func:`terminate_as_interrupt`)."""

    def __init__(self) -> None:
        self.received = False


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[Termination]:
    """Within the block, SIGTERM raises SIGINT in this process (a process forked from it
    keeps the default: it ends at once, as a Dask worker asked to stop must)."""
    state = Termination()
    pid = os.getpid()

    def handler(signum: int, _frame: object) -> None:
        if os.getpid() != pid:  # a forked child: the default, now
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        state.received = True
        signal.raise_signal(signal.SIGINT)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield state
    finally:
        signal.signal(signal.SIGTERM, previous)


def ignore_late_signals() -> None:
    """Ignore SIGINT and SIGTERM from now on: the command has returned and its output is
    written; a Ctrl-C during the interpreter's shutdown would only print a traceback from a
    finaliser and change nothing."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)
