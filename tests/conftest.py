"""Shared fixtures, and the compiled integrator warmed once per model type under pytest-xdist."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

import platoonlab

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: warm without the lock
    fcntl = None  # type: ignore[assignment]

WARM_METHODS = ("dopri5-nonlinear", "dopri5")
"""The methods whose compiled integrators (the nonlinear and the linear model's) the xdist
workers warm: even workers in this order, odd ones in the reverse."""


@contextmanager
def _held(lock: Path) -> Iterator[None]:
    """An exclusive lock on the file ``lock`` shared by the xdist workers."""
    with lock.open("w") as f:
        if fcntl is not None:
            fcntl.flock(f, fcntl.LOCK_EX)
        yield


@pytest.fixture(scope="session", autouse=True)
def compiled_integrator(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Under pytest-xdist, each worker loads the compiled integrator of both model types before
    its first test, the two in opposite orders on even and odd workers and each under a lock
    the workers share. On a cold numba cache (a fresh clone) each specialisation is a compile
    of minutes: this way the two are compiled once each, in parallel on two workers, the other
    worker waits for the cache file instead of compiling it a second time, and every later
    process (the CLI, Dask workers, the tutorial's shell blocks) loads them from the cache.
    Without xdist the tests compile what they need on demand."""
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker is None:
        return
    shared = tmp_path_factory.getbasetemp().parent
    methods = WARM_METHODS if int(worker.removeprefix("gw")) % 2 == 0 else WARM_METHODS[::-1]
    short = platoonlab.load_scenario("paper-constant").replace(duration=0.5)
    for method in methods:
        with _held(shared / f"compile-{method}.lock"):
            platoonlab.simulate(short, method=method)


@pytest.fixture(scope="session")
def paper_varying() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-varying")


@pytest.fixture(scope="session")
def paper_constant() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-constant")
