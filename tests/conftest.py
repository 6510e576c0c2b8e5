"""Shared fixtures."""

from __future__ import annotations

import pytest

import platoonlab


@pytest.fixture(scope="session")
def paper_varying() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-varying")


@pytest.fixture(scope="session")
def paper_constant() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-constant")
