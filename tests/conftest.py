"""Shared fixtures."""

from __future__ import annotations

import signal
from collections.abc import Iterator

import pytest

import platoonlab


@pytest.fixture(scope="session")
def paper_varying() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-varying")


@pytest.fixture(scope="session")
def paper_constant() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-constant")


@pytest.fixture
def sigint_default_in_children() -> Iterator[None]:
    """The subprocesses the test starts take SIGINT as a terminal's Ctrl-C, even when pytest
    was started with SIGINT ignored (a shell starts its background jobs so, ``make test &``):
    an ignored signal is inherited across exec, and Python then raises no
    KeyboardInterrupt. A handler set here is reset to the default in the child. In this
    process it is Python's own: a SIGINT the test raises here is a KeyboardInterrupt."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    if previous is not None:
        signal.signal(signal.SIGINT, previous)
