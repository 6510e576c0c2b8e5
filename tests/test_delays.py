"""Delay forms: values, rate bounds, breakpoints, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platoonlab.delays import ConstantDelay, RandomDelay, SawtoothDelay, SineDelay, TableDelay
from platoonlab.errors import PlatoonlabInputError


def test_constant() -> None:
    d = ConstantDelay(0.1)
    assert d.value(3.0) == 0.1 and d.is_constant and d.rate_bound == 0 and d.breakpoints(10) == []


def test_sine_is_seed_form() -> None:
    d = SineDelay(0.085, 1.0)
    t = np.linspace(0, 10, 101)
    np.testing.assert_allclose(d.value(t), 0.085 * np.abs(np.sin(t)))
    assert d.rate_bound == pytest.approx(0.085) and d.max_value == 0.085
    assert [b for b, _ in d.breakpoints(10)] == pytest.approx([math.pi, 2 * math.pi, 3 * math.pi])
    # the numerical derivative never exceeds the rate bound
    tt = np.linspace(0, 20, 20001)
    assert np.max(np.diff(d.value(tt)) / np.diff(tt)) <= d.rate_bound + 1e-9


def test_sawtooth() -> None:
    d = SawtoothDelay(0.2, 1.0)
    assert d.value(0.5) == pytest.approx(0.1)
    assert d.value(1.0) == pytest.approx(0.0)  # right-continuous after the drop
    assert d.rate_bound == pytest.approx(0.2) and not d.is_continuous
    assert d.breakpoints(3.0) == [(1.0, 1), (2.0, 1), (3.0, 1)]


def test_random_is_seeded_and_bounded() -> None:
    a = RandomDelay(0.01, 0.1, 0.5, 10.0, seed=3)
    b = RandomDelay(0.01, 0.1, 0.5, 10.0, seed=3)
    c = RandomDelay(0.01, 0.1, 0.5, 10.0, seed=4)
    t = np.linspace(0, 10, 1001)
    np.testing.assert_array_equal(a.value(t), b.value(t))
    assert not np.array_equal(a.value(t), c.value(t))
    assert np.all((a.value(t) >= 0.01) & (a.value(t) <= 0.1))
    # piecewise constant over each interval
    assert a.value(0.1) == a.value(0.49)


def test_table_linear() -> None:
    d = TableDelay(np.array([0.0, 1.0, 2.0]), np.array([0.0, 0.1, 0.05]))
    assert d.value(0.5) == pytest.approx(0.05)
    assert d.rate_bound == pytest.approx(0.1)
    assert d.breakpoints(5.0) == [(1.0, 2), (2.0, 2)]


@pytest.mark.parametrize("make", [
    lambda: ConstantDelay(-0.1),
    lambda: SineDelay(float("nan")),
    lambda: SineDelay(0.1, 0.0),
    lambda: SawtoothDelay(1.0, 0.5),
    lambda: TableDelay(np.array([0.0, 0.0]), np.array([0.1, 0.1])),
    lambda: TableDelay(np.array([0.0, 1.0]), np.array([0.0, 2.0])),
])
def test_invalid(make) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(PlatoonlabInputError):
        make()


def test_left_limits_at_jumps() -> None:
    saw = SawtoothDelay(0.2, 0.7)
    t_drop = 3 * 0.7
    assert saw.left_limit(t_drop) == pytest.approx(0.2)
    assert saw.value(t_drop) == pytest.approx(0.0, abs=1e-12)
    table = TableDelay(np.array([0.0, 1.2]), np.array([0.05, 0.02]), interpolation="step")
    assert table.left_limit(1.2) == 0.05 and table.value(1.2) == 0.02
    assert SineDelay(0.1).left_limit(2.0) == SineDelay(0.1).value(2.0)
