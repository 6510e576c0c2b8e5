"""SIGINT held through a step that must not be cut: a compiled call, an output's final swap."""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["deferred_interrupts"]


@contextmanager
def deferred_interrupts() -> Iterator[Callable[[], None]]:
    """Hold SIGINT in the block; the yielded ``check()`` delivers a held one.

    A :class:`KeyboardInterrupt` raised while numba's dispatcher converts the arguments or the
    results of a compiled call can crash the process (SIGSEGV, issue 15), and one raised
    between the two renames that put an output in place left ``--out`` absent
    (:meth:`platoonlab._outdir.OutputDir.swap_in`). Inside the block a SIGINT is only
    recorded; ``check()``, called where it is safe, hands it to the handler that was in force
    before (by default: :class:`KeyboardInterrupt` raised there, in plain Python). Outside the
    main thread nothing is changed."""
    pending: list[int] = []

    def hold(signum: int, _frame: object) -> None:
        pending.append(signum)

    previous = (signal.getsignal(signal.SIGINT)
                if threading.current_thread() is threading.main_thread() else None)
    if previous is None:  # not the main thread, or a handler not installed from Python
        yield lambda: None
        return

    def check() -> None:
        if pending:
            pending.clear()
            signal.signal(signal.SIGINT, previous)
            signal.raise_signal(signal.SIGINT)  # raises here if the previous handler does
            signal.signal(signal.SIGINT, hold)

    signal.signal(signal.SIGINT, hold)
    try:
        yield check
    finally:
        signal.signal(signal.SIGINT, previous)
