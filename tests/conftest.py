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
workers warm."""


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
    its first test, under one lock the workers share. On a cold numba cache (a fresh clone)
    each specialisation is a compile of minutes: the first worker compiles both, one after
    the other, the others wait and load them from the cache, and every later process (the
    CLI, Dask workers, subprocess tests, the tutorial's shell blocks) loads them too.

    One lock, not one per model type: numba rewrites a function's cache index whole when it
    adds a specialisation, so two workers compiling the two types at the same time lost one
    of them from the index (measured on a fresh clone: the next processes compiled it again,
    for minutes, and three subprocess tests with 60 s limits failed). Without xdist the tests
    compile what they need on demand."""
    if os.environ.get("PYTEST_XDIST_WORKER") is None:
        return
    shared = tmp_path_factory.getbasetemp().parent
    short = platoonlab.load_scenario("paper-constant").replace(duration=0.5)
    with _held(shared / "compile-integrator.lock"):
        for method in WARM_METHODS:
            platoonlab.simulate(short, method=method)


@pytest.fixture(scope="session")
def paper_varying() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-varying")


@pytest.fixture(scope="session")
def paper_constant() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-constant")
