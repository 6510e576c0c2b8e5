"""Shared fixtures for the stability tests."""

from __future__ import annotations

import numpy as np
import pytest

# Classic example of the time-delay literature (e.g. Seuret & Gouaisbaut, Automatica 49
# (2013) 2860-2866, Example 1 / Table 1).
CLASSIC_A0 = np.array([[-2.0, 0.0], [0.0, -0.9]])
CLASSIC_A1 = np.array([[-1.0, 0.0], [-1.0, -1.0]])

# Gains that make every builder delay-free stable for n <= 5: a mode is stable iff
# lambda * ka * kv > kx (Routh); bidirectional(5) has lambda_min = 2(1 - cos(pi/11)) ~ 0.081.
STABLE_GAINS = (0.05, 1.0, 1.5)


@pytest.fixture
def classic() -> tuple[np.ndarray, np.ndarray]:
    return CLASSIC_A0, CLASSIC_A1
