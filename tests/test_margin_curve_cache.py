"""``sweep --resume`` with nothing left to run must not redo the map's LMI solves (issue 23):
``sweep.margin_curve`` caches its curves with the sweep (``margin_curve.json``), keyed by a
digest of everything they depend on."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import platoonlab
from platoonlab import sweep
from platoonlab.stability import BetaCurvesJob, _modal


@pytest.fixture(scope="module")
def base() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-constant")


def test_curves_are_read_back_without_solving(base: platoonlab.Scenario, tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    cache = tmp_path / "margin_curve.json"
    first = sweep.margin_curve(base, [1.5, 2.0], criteria=("wirtinger",), n_lmi=1, cache=cache)
    assert cache.exists() and np.isfinite(first["wirtinger"]).sum() == 1

    def no_solve(*_args: object, **_kw: object) -> float:
        raise AssertionError("an LMI was solved again")

    monkeypatch.setattr(_modal, "modal_max_delay", no_solve)
    again = sweep.margin_curve(base, [2.0, 1.5], criteria=("wirtinger",), n_lmi=1, cache=cache)
    np.testing.assert_array_equal(again.to_numpy(), first.to_numpy())
    # other inputs (a β more, another topology) are not read from it
    with pytest.raises(AssertionError, match="solved again"):
        sweep.margin_curve(base, [1.5, 2.0, 3.0], criteria=("wirtinger",), n_lmi=1,
                           cache=cache)
    with pytest.raises(AssertionError, match="solved again"):
        sweep.margin_curve(base.replace(**{"topology.kind": "bidirectional-leader"}),
                           [1.5, 2.0], criteria=("wirtinger",), n_lmi=1, cache=cache)


def test_a_foreign_cache_file_is_recomputed(base: platoonlab.Scenario, tmp_path: Path) -> None:
    cache = tmp_path / "margin_curve.json"
    cache.write_text('{"format": "something else"}')
    df = sweep.margin_curve(base, [1.5], criteria=(), cache=cache)
    assert df["exact_margin"].iloc[0] == pytest.approx(0.198969, abs=1e-6)
    assert "platoonlab margin curve" in cache.read_text()


def test_curves_computed_in_a_child_are_those_computed_here(
        base: platoonlab.Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``start_margin_curve`` runs the same computation in a child process (beside the
    sweep's points); its curves must be exactly those of the process itself, and written to
    the cache as such."""
    job = sweep.start_margin_curve(base, [1.5, 2.0, 3.0], criteria=("wirtinger",), n_lmi=2)
    assert job is not None

    def no_solve(*_args: object, **_kw: object) -> float:
        raise AssertionError("the curves were computed in this process")

    with job, monkeypatch.context() as patch:
        patch.setattr(_modal, "modal_max_delay", no_solve)
        cache = tmp_path / "margin_curve.json"
        got = sweep.margin_curve(base, [3.0, 1.5, 2.0], criteria=("wirtinger",), n_lmi=2,
                                 cache=cache, job=job)
    here = sweep.margin_curve(base, [1.5, 2.0, 3.0], criteria=("wirtinger",), n_lmi=2)
    pd.testing.assert_frame_equal(got, here)
    assert np.isnan(got["wirtinger"]).sum() == 1
    # with the curves cached, nothing is started, and a job given is stopped
    idle = BetaCurvesJob()
    assert sweep.start_margin_curve(base, [1.5, 2.0, 3.0], criteria=("wirtinger",), n_lmi=2,
                                    cache=cache, job=idle) is None
    assert idle._proc is not None and idle._proc.returncode is not None


def test_a_job_for_other_inputs_or_a_failed_child_is_not_used(
        base: platoonlab.Scenario, monkeypatch: pytest.MonkeyPatch) -> None:
    other = sweep.start_margin_curve(base, [1.5, 2.0], criteria=(), n_lmi=0)
    assert other is not None
    with other:
        df = sweep.margin_curve(base, [1.5], criteria=(), job=other)
    assert df["beta"].tolist() == [1.5]
    monkeypatch.setattr(sys, "executable", "/bin/false")  # a child that exits 1 at once
    failed = sweep.start_margin_curve(base, [1.5], criteria=(), n_lmi=0)
    assert failed is not None
    with failed:
        df = sweep.margin_curve(base, [1.5], criteria=(), job=failed)
    assert df["exact_margin"].iloc[0] == pytest.approx(0.198969, abs=1e-6)
    monkeypatch.setattr(sys, "executable", "")  # no interpreter to start: computed here
    with BetaCurvesJob() as none:
        none.send({}, "key")
        assert none.columns("key") is None


def test_an_idle_job_leaves_when_closed_and_a_busy_one_is_killed(
        base: platoonlab.Scenario) -> None:
    idle = BetaCurvesJob()  # loading its modules, then waiting for inputs: it exits
    idle.close()
    assert idle._proc is not None and idle._proc.returncode in (0, -signal.SIGKILL)
    job = sweep.start_margin_curve(base, np.linspace(1.5, 6.0, 40), n_lmi=40)
    assert job is not None
    job.close()  # long before its 80 bisections end: it is killed, not waited for
    assert job._proc is not None and job._proc.returncode == -signal.SIGKILL


def _map_sweep(tmp_path: Path, extra: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text('base = "paper-constant"\n[grid]\n"controller.beta" = [1.5, 3.0]\n'
                    f'"delay.value" = [0.0, 0.05]\n{extra}[options]\noutput_step = 0.1\n')
    return path


def test_the_curves_describe_the_points_not_the_base(tmp_path: Path) -> None:
    """A ``[grid]`` key of one value changes every point's platoon: the map's curves must be
    those of the points' predecessor-leader graph (exact margin 0.464785 s at β = 1.5, the
    value of docs/stability.md §10), not the base's complete graph (0.198969 s); its H is not
    symmetric, so no LMI bound."""
    from platoonlab.cli import main

    path = _map_sweep(tmp_path, '"topology.kind" = ["predecessor-leader"]\n')
    out = tmp_path / "out"
    assert main(["-q", "sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    curves = pd.read_csv(out / "margin_curve.csv")
    platoon = platoonlab.load_scenario("paper-constant").replace(
        **{"topology.kind": "predecessor-leader"})
    from platoonlab.stability import factorised_delay_margin

    expected = [factorised_delay_margin(platoon.build_topology().H, 1.0, 1.0, b).tau
                for b in (1.5, 3.0)]
    np.testing.assert_allclose(curves["exact_margin"], expected, rtol=1e-12)
    assert curves["exact_margin"].iloc[0] == pytest.approx(0.464785, abs=1e-6)
    assert curves["theorem2"].isna().all() and curves["wirtinger"].isna().all()


def test_a_map_of_different_platoons_has_no_curves(tmp_path: Path) -> None:
    path = _map_sweep(tmp_path, '"topology.kind" = ["complete", "predecessor-leader"]\n')
    spec = sweep.load_sweep(path)
    assert sweep.curve_scenario(spec) is None
    from platoonlab.cli import main

    out = tmp_path / "out"
    assert main(["-q", "sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    assert (out / "stability_map.png").is_file() and not (out / "margin_curve.csv").exists()
