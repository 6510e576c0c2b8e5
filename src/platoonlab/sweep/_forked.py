"""Work done in a forked child process while this process does something else.

A sweep's point checks (about 0.2 ms of Python per point: 0.45 s for 2,000 points on the
2-core machine) and importing ``dask.distributed`` for its cluster (0.45 s of CPU) both hold
the GIL: in one process they take turns, even on two cores. :func:`result_meanwhile` runs the
first in a forked child while this process does the second, on the other core.

The child only ever reports a success: its result, pickled. On anything else (the work
raising, for instance a point refused; a result that does not pickle; the child killed) this
process does the work itself, after its own, so an error is raised here with its usual
message and nothing of the child's is used. The child writes nothing but its result: it
ignores SIGINT (a Ctrl-C reaches this process, which then stops the child) and leaves with
:func:`os._exit`, running none of this process's exit handlers and flushing none of its
buffers.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def other_threads() -> list[threading.Thread]:
    """The threads of this process other than the calling one: those a fork from here would
    not copy (a lock one of them holds stays locked in the child)."""
    here = threading.current_thread()
    return [t for t in threading.enumerate() if t is not here]


def fork_usable() -> bool:
    """Whether :func:`result_meanwhile` forks: on Linux, with more than one core, in a
    process running no other thread (:func:`other_threads`)."""
    return sys.platform == "linux" and (os.cpu_count() or 1) > 1 and not other_threads()


def result_meanwhile(work: Callable[[], T], meanwhile: Callable[[], object]) -> T:
    """``work()``'s result, computed in a forked child while ``meanwhile()`` runs here.

    Without a usable fork (:func:`fork_usable`), or when the child does not deliver,
    ``work()`` runs here after ``meanwhile()``: the result (or the exception) is that of
    ``work()`` in either case. ``work`` must have no effects but its result.

    Parameters
    ----------
    work : callable
        Returns a picklable result.
    meanwhile : callable
        Runs in this process; an exception from it stops the child and propagates.

    Returns
    -------
    object
        What ``work()`` returns.
    """
    if not fork_usable():
        meanwhile()
        return work()
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover (the child: coverage is not collected there)
        _child(work, read_end, write_end)
    os.close(write_end)
    try:
        with os.fdopen(read_end, "rb") as pipe:
            meanwhile()
            data = pipe.read()
        _, status = os.waitpid(pid, 0)
    except BaseException:  # (the child is not reaped yet: its pid is still its own)
        _stop(pid)
        raise
    if status == 0:
        try:
            result: T = pickle.loads(data)
            return result
        except Exception:  # a result that does not read back: done here
            pass
    return work()


def _child(work: Callable[[], object], read_end: int, write_end: int) -> None:
    """The forked child: ``work()``'s result, pickled, into ``write_end``; exit status 0 only
    if all of it was written."""
    code = 1
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        os.close(read_end)
        data = pickle.dumps(work(), protocol=pickle.HIGHEST_PROTOCOL)
        with os.fdopen(write_end, "wb") as pipe:
            pipe.write(data)
        code = 0
    except BaseException:  # any failure: the parent does the work itself
        pass
    finally:
        os._exit(code)


def _stop(pid: int) -> None:
    """Kill the child ``pid`` (if it still runs) and reap it."""
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    os.waitpid(pid, 0)
