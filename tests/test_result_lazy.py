"""A result's metrics and energy are computed on first access, once, and equal the eager values.

Issue 12: ``simulate`` used to spend most of its time on the metrics and the energy report of
every run; now ``finalize`` stores the samples and the outcome, and the result derives the rest
when asked.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle

import numpy as np
import pytest

import platoonlab
from platoonlab.simulation import Metrics, SimulationResult, energy_report
from platoonlab.simulation import _result as result_module

LAZY = ("metrics", "energy")


def _evaluated(result: SimulationResult) -> dict[str, bool]:
    return {name: getattr(SimulationResult, name).evaluated(result) for name in LAZY}


@pytest.fixture(scope="module")
def short(paper_constant: platoonlab.Scenario) -> platoonlab.Scenario:
    return paper_constant.replace(duration=6.0)


def test_simulate_computes_no_metric(monkeypatch: pytest.MonkeyPatch,
                                     short: platoonlab.Scenario) -> None:
    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("computed during simulate")

    monkeypatch.setattr(result_module, "compute_metrics", refuse)
    monkeypatch.setattr(result_module, "energy_report", refuse)
    r = platoonlab.simulate(short)             # would raise if finalize computed them
    assert r.status == "ok" and _evaluated(r) == {"metrics": False, "energy": False}
    with pytest.raises(AssertionError, match="during simulate"):
        _ = r.metrics


def test_first_access_computes_once_and_matches_the_samples(short: platoonlab.Scenario) -> None:
    r = platoonlab.simulate(short)
    assert _evaluated(r) == {"metrics": False, "energy": False}
    m = r.metrics
    assert isinstance(m, Metrics) and r.metrics is m
    assert _evaluated(r) == {"metrics": True, "energy": False}
    # the values, recomputed here from the stored arrays with plain NumPy
    assert m.min_gap == r.gap.min()
    assert m.max_abs_spacing_error == np.abs(r.spacing_error).max()
    assert m.final_max_abs_spacing_error == np.abs(r.spacing_error[-1]).max()
    assert m.max_abs_command == np.abs(r.command[:, 1:]).max()
    assert m.control_effort == pytest.approx(
        float(np.sum(np.diff(r.time) * 0.5 * ((r.command[1:, 1:] ** 2).sum(axis=1)
                                                + (r.command[:-1, 1:] ** 2).sum(axis=1)))),
        rel=1e-12)
    assert m.growth_rate == r.growth_rate
    assert m.saturation_time == (0.0,) * r.n_vehicles     # unlimited actuator
    e = r.energy
    assert e is not None and r.energy is e
    eager = energy_report(r.time, r.position, r.speed, r.acceleration, r.engine_force,
                          r.vehicles)
    assert e == eager
    assert r.summary()["metrics"] == m.to_dict()


def test_pickle_copy_and_replace(short: platoonlab.Scenario) -> None:
    r = platoonlab.simulate(short)
    fresh = pickle.loads(pickle.dumps(r))             # not yet evaluated: evaluated on demand
    assert _evaluated(fresh) == {"metrics": False, "energy": False}
    assert fresh.metrics == r.metrics and fresh.energy == r.energy
    done = pickle.loads(pickle.dumps(r))               # evaluated: the values travel along
    assert _evaluated(done) == {"metrics": True, "energy": True}
    assert done.metrics == r.metrics
    np.testing.assert_array_equal(done.position, r.position)
    assert copy.copy(r).metrics is r.metrics
    # replace builds a new result from the fields: its metrics are its own, not stale
    shifted = dataclasses.replace(r, gap=r.gap - 1.0)
    assert _evaluated(shifted) == {"metrics": False, "energy": False}
    assert shifted.metrics.min_gap == pytest.approx(r.metrics.min_gap - 1.0, rel=1e-15)
    assert dataclasses.replace(r, vehicles=()).energy is None


def test_short_repr(paper_constant: platoonlab.Scenario) -> None:
    r = platoonlab.simulate(paper_constant)
    text = repr(r)
    assert len(text) < 300, text
    assert text == ("<SimulationResult 'paper-constant': ok, 5 vehicles, 0–60 s "
                    f"(6001 samples), {r.stats.method}>")
    assert _evaluated(r) == {"metrics": False, "energy": False}     # repr computes nothing
    m = repr(r.metrics)
    assert len(m) < 400 and m.startswith("Metrics(min_gap=") and " m, " in m
    page = r._repr_html_()
    assert page.startswith("<table>") and "paper-constant" in page and "min gap" in page
    assert len(page) < 2000


def test_repr_names_collisions_and_divergence(paper_varying: platoonlab.Scenario) -> None:
    # the leader at 70 m, 4.5 m long; the first follower's front bumper 1 m inside its rear
    sc = paper_varying.replace(duration=1.0, stop_on_collision=True)
    r = platoonlab.simulate(sc.replace(**{"followers.positions": [66.5, 30.0, 10.0, 0.0]}))
    assert r.status == "collision"
    assert ", collisions 1>" in repr(r)
    assert math.isfinite(r.metrics.min_gap) and r.metrics.min_gap < 0.0
