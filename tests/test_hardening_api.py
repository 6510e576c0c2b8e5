"""Bad arguments to simulate's ``history`` and ``output_step``, to the result writers and to
``SimulationResult.plot``: one-line :class:`~platoonlab.errors.ArgumentError` naming the
function and the argument, before any work."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import platoonlab
from platoonlab.errors import ArgumentError
from platoonlab.simulation import SimulationResult


@pytest.fixture(scope="module")
def scenario() -> Any:
    return platoonlab.load_scenario("paper-constant").replace(duration=2.0)


@pytest.fixture(scope="module")
def result(scenario: Any) -> SimulationResult:
    return platoonlab.simulate(scenario)


def _n(scenario: Any) -> int:
    return int(scenario.n_followers) + 1


def _refused(scenario: Any, history: Any) -> str:
    with pytest.raises(ArgumentError) as info:
        platoonlab.simulate(scenario, history=history)
    text = str(info.value)
    assert text.startswith("simulate: history: ")
    assert "\n" not in text
    return text


@pytest.mark.parametrize("history", ["x", 5])
def test_history_not_callable(scenario: Any, history: Any) -> None:
    assert "must be a function" in _refused(scenario, history)


def test_history_that_raises(scenario: Any) -> None:
    def history(theta: float) -> Any:
        raise RuntimeError("boom")

    assert "raised RuntimeError: boom" in _refused(scenario, history)


def test_history_keyboard_interrupt_propagates(scenario: Any) -> None:
    def history(theta: float) -> Any:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        platoonlab.simulate(scenario, history=history)


@pytest.mark.parametrize("value", [
    None, 1.0, "abc",
    (np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6)),
    (np.zeros(6), np.zeros(6)),
    ("a", "b", "c"),
    (object(), object(), object()),
])
def test_history_wrong_return(scenario: Any, value: Any) -> None:
    n = _n(scenario)
    text = _refused(scenario, lambda theta: value)
    assert f"expected 3 arrays of {n} values" in text


def test_history_wrong_length(scenario: Any) -> None:
    n = _n(scenario)
    text = _refused(scenario, lambda theta: (np.zeros(n - 2), np.zeros(n - 2), np.zeros(n - 2)))
    assert f"returned arrays of length {n - 2}, {n - 2}, {n - 2}" in text
    assert f"expected 3 arrays of {n} values (leader and followers)" in text


def test_history_two_dimensional(scenario: Any) -> None:
    n = _n(scenario)
    text = _refused(scenario, lambda theta: (np.zeros((n, 2)),) * 3)
    assert f"shape ({n}, 2)" in text


def test_history_scalars(scenario: Any) -> None:
    text = _refused(scenario, lambda theta: (1.0, 2.0, 3.0))
    assert "returned arrays of length shape ()" in text


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_history_non_finite(scenario: Any, bad: float) -> None:
    n = _n(scenario)
    text = _refused(scenario, lambda theta: (np.full(n, bad), np.zeros(n), np.zeros(n)))
    assert "non-finite value at θ = " in text


def test_output_step_longer_than_duration(scenario: Any) -> None:
    with pytest.raises(ArgumentError, match=r"^simulate: output_step: must be <= duration"):
        platoonlab.simulate(scenario, output_step=5.0)


def test_batch_output_step_longer_than_a_duration_names_the_scenario(scenario: Any) -> None:
    with pytest.raises(ArgumentError, match=r"^simulate_batch: output_step: must be <= "
                                            r"duration .* of scenarios\[1\], got 3"):
        platoonlab.simulate_batch([scenario.replace(duration=4.0), scenario], output_step=3.0)


def test_output_step_equal_to_duration_allowed(scenario: Any) -> None:
    res = platoonlab.simulate(scenario, output_step=2.0)
    assert res.time[-1] == pytest.approx(2.0)


WRITERS = ("to_csv", "to_netcdf", "to_mat")


def _write_refused(result: SimulationResult, method: str, path: Any) -> str:
    with pytest.raises(ArgumentError) as info:
        getattr(result, method)(path)
    text = str(info.value)
    assert text.startswith(f"SimulationResult.{method}: path: ")
    return text


@pytest.mark.parametrize("method", WRITERS)
@pytest.mark.parametrize("path", [None, 5, "", "a\0b"])
def test_writer_bad_path(result: SimulationResult, method: str, path: Any) -> None:
    _write_refused(result, method, path)


@pytest.mark.parametrize("method", WRITERS)
def test_writer_directory(result: SimulationResult, method: str, tmp_path: Path) -> None:
    assert "is a directory" in _write_refused(result, method, tmp_path)


@pytest.mark.parametrize("method", WRITERS)
def test_writer_fifo(result: SimulationResult, method: str, tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    assert "not a regular file" in _write_refused(result, method, fifo)
    assert fifo.is_fifo()


@pytest.mark.parametrize("method", WRITERS)
def test_writer_missing_directory(result: SimulationResult, method: str,
                                  tmp_path: Path) -> None:
    target = tmp_path / "missing" / "run.out"
    assert "does not exist" in _write_refused(result, method, target)
    assert not target.parent.exists()


@pytest.mark.parametrize("method", WRITERS)
def test_writer_replaces_regular_file(result: SimulationResult, method: str,
                                      tmp_path: Path) -> None:
    target = tmp_path / "run.out"
    target.write_text("old")
    assert getattr(result, method)(str(target)) == target
    assert target.stat().st_size > 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.out"]


@pytest.mark.parametrize("kind", [5, "adir", None])
def test_plot_unknown_kind(result: SimulationResult, kind: Any) -> None:
    with pytest.raises(ArgumentError, match=r"^SimulationResult\.plot: kind: must be one of "
                                            r"overview, space-time, position"):
        result.plot(kind)
