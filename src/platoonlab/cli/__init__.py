"""The ``platoonlab`` command line."""

from platoonlab.cli._main import main
from platoonlab.cli._signals import ignore_late_signals

__all__ = ["main", "run"]


def run() -> None:
    """Console-script entry point.

    When the command has returned, every object still alive is moved out of the garbage
    collector's reach (:func:`gc.freeze`) before the interpreter exits: Python's shutdown would
    otherwise traverse them all, twice or more (numba's, SciPy's and cvxpy's modules), which
    cost 0.4–0.5 s of every command on the project's machine (0.1 s with the freeze). What
    the command wrote is closed by then; ``atexit`` handlers and the flushing of stdout and
    stderr run as before.
    """
    import gc
    import sys

    try:
        code = main()
    finally:
        ignore_late_signals()
        gc.freeze()
    sys.exit(code)
