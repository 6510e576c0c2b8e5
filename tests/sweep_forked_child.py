"""Run by ``tests/test_sweep_forked.py`` in a fresh process (no thread but its main one, so
that :func:`platoonlab.sweep._forked.fork_usable` holds): the forked paths, checked against
the same work done in this process. Prints ``ok`` when every check passed.

Usage: ``python sweep_forked_child.py SWEEP_FILE BAD_SWEEP_FILE``.
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from pathlib import Path

from platoonlab.errors import ScenarioError
from platoonlab.sweep import _forked, load_sweep
from platoonlab.sweep import _spec as sweep_spec


def _load(path: Path) -> tuple[sweep_spec.SweepSpec, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spec = load_sweep(path)
    return spec, [str(w.message) for w in caught]


def _error(path: Path) -> str:
    try:
        load_sweep(path)
    except ScenarioError as exc:
        return str(exc)
    raise AssertionError(f"{path}: no error")


def _meanwhile_checks() -> None:
    here = os.getpid()
    ran: list[int] = []
    child = _forked.result_meanwhile(os.getpid, lambda: ran.append(os.getpid()))
    assert ran == [here] and child != here, (ran, child, here)

    pids: list[int] = []

    def refused() -> None:
        pids.append(os.getpid())
        raise ValueError("point 7 refused")

    try:
        _forked.result_meanwhile(refused, lambda: None)
    except ValueError as exc:
        assert str(exc) == "point 7 refused" and pids == [here], (exc, pids)
    else:
        raise AssertionError("no error")
    # a local function does not pickle: the work is done here
    assert _forked.result_meanwhile(lambda: (lambda: os.getpid()), lambda: None)() == here

    def interrupted() -> None:
        raise KeyboardInterrupt

    started = time.perf_counter()
    try:
        _forked.result_meanwhile(lambda: time.sleep(60), interrupted)
    except KeyboardInterrupt:
        pass
    assert time.perf_counter() - started < 30, "the child was not stopped"
    try:
        os.waitpid(-1, os.WNOHANG)
    except ChildProcessError:
        pass  # killed and reaped: no child left
    else:
        raise AssertionError("a child is left")


def _sweep_checks(path: Path, bad: Path) -> None:
    keep = sweep_spec._keep_checked

    def keep_saying_where(spec: sweep_spec.SweepSpec) -> dict[int, object]:
        warnings.warn(f"checked in {os.getpid()}", UserWarning, stacklevel=1)
        return keep(spec)

    sweep_spec._keep_checked = keep_saying_where  # type: ignore[assignment]
    forked, forked_warnings = _load(path)
    sweep_spec._keep_checked = keep
    where = forked_warnings.pop(0)
    assert where.startswith("checked in ") and where != f"checked in {os.getpid()}", where
    forked_error = _error(bad)
    _forked.fork_usable = lambda: False  # type: ignore[assignment]
    here, here_warnings = _load(path)
    assert len(here._checked) == 600 and forked._checked == here._checked
    assert forked_warnings == here_warnings and len(here_warnings) == 1, here_warnings
    assert "dask.distributed" in sys.modules  # imported meanwhile: the sweep runs on Dask
    assert forked_error == _error(bad), forked_error


if __name__ == "__main__":
    assert _forked.fork_usable(), "no fork in this process"
    _meanwhile_checks()
    _sweep_checks(Path(sys.argv[1]), Path(sys.argv[2]))
    print("ok")
