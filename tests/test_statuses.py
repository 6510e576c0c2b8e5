"""Statuses that say what happened (issue 15 §4): a large transient of a stable, non-normal
platoon is not ``diverged``; a genuinely unstable one is; the solver running out of steps is
``max_steps``; a run past the overflow limit of a stable loop is ``overflow``.

The stable case: two-predecessor graph, 8 followers, β = 7, constant delay 0.95× its exact
margin, followers 3 m behind their slots at the leader's speed, R = 60 m. Before this change
the run stopped at 11.1 s as ``diverged`` (blow-up threshold 1 km / 500 m/s crossed by the
speed error of the non-normal transient); the spacing error peaks near 53 m.
"""

from __future__ import annotations

import numpy as np
import pytest

import platoonlab
from platoonlab.simulation import _simulate, _status, compile_problem
from platoonlab.stability import factorised_delay_margin, platoon_matrices
from platoonlab.stability._spectral import chebyshev_generator
from platoonlab.topology import build

N_FOLLOWERS = 8
BETA = 7.0
GAP = 60.0  # m
BEHIND = 3.0  # m


def _margin() -> float:
    return factorised_delay_margin(build("two-predecessor", N_FOLLOWERS), 1.0, 1.0, BETA).tau


def _scenario(fraction: float, duration: float = 120.0) -> platoonlab.Scenario:
    lead = 1000.0
    positions = [lead - (GAP + 4.5) * (i + 1) - BEHIND for i in range(N_FOLLOWERS)]
    return platoonlab.load_scenario("paper-constant").replace(**{
        "topology.kind": "two-predecessor", "controller.beta": BETA,
        "delay.value": fraction * _margin(), "spacing.gap": GAP, "leader.position": lead,
        "followers.positions": positions, "followers.speeds": [20.0] * N_FOLLOWERS,
        "duration": duration})


def _full_system_abscissa(tau: float) -> float:
    """max Re of the eigenvalues of the Chebyshev-discretised generator of the full 3n-state
    system (not factorised over the modes of H, no Newton step): an independent estimate."""
    H = build("two-predecessor", N_FOLLOWERS).H
    A0, A1 = platoon_matrices(H, 1.0, 1.0, BETA)
    return float(np.max(np.linalg.eigvals(chebyshev_generator(A0, A1, tau, 12)).real))


def test_stable_non_normal_transient_is_not_diverged() -> None:
    sc = _scenario(0.95)
    # independently: the loop is asymptotically stable (rightmost root in the open LHP)
    assert _full_system_abscissa(sc.build_delay().max_value) < -0.01
    r = platoonlab.simulate(sc)
    assert r.status == "ok", r.divergence_reason
    assert r.time[-1] == pytest.approx(120.0)
    peak = float(np.abs(r.spacing_error).max())
    assert 40.0 < peak < 70.0  # the large transient is there ...
    assert float(np.abs(r.spacing_error[-1]).max()) < 1e-3  # ... and decays (m)
    # and it did cross the blow-up threshold that used to stop it
    thresholds = _status.divergence_thresholds(compile_problem(sc))
    speed_error = np.abs(r.speed[:, 1:] - r.speed[:, :1]).max()
    pos_error = np.abs(r.position_error).max()
    assert speed_error > thresholds[1] or pos_error > thresholds[0]


def test_unstable_at_105_percent_of_margin_is_diverged() -> None:
    sc = _scenario(1.05)
    assert _full_system_abscissa(sc.build_delay().max_value) > 0.01
    r = platoonlab.simulate(sc)
    assert r.status == "diverged"
    assert r.diverged_time is not None and r.diverged_time < 20.0
    assert "rightmost characteristic root" in r.divergence_reason


def test_stable_loop_still_rising_at_the_end_of_a_short_run_is_ok() -> None:
    """Issue 23: two-predecessor, 12 followers, β = 8, k_x = 0.8, delay 0.97× the exact margin
    (rightmost root Re s ≈ −0.057 1/s), followers 1e-6 m behind their slots at the leader's
    speed: with duration = 30 s the run was ``diverged`` (the end-of-run growth test overrode
    the root while the non-normal transient still rose; 1e-4 m behind, it stopped at 15.6 s as
    diverged), with 120 s ``ok``. The root decides, whatever the duration."""
    from platoonlab.stability import spectral_abscissa

    n, beta, kx = 12, 8.0, 0.8
    H = build("two-predecessor", n).H
    margin = factorised_delay_margin(H, kx, 1.0, beta).tau
    root = spectral_abscissa(H, kx, 1.0, beta, 0.97 * margin)
    assert root.stable is True and -0.07 < root.abscissa < -0.04
    lead = 1000.0
    positions = [lead - (GAP + 4.5) * (i + 1) - 1e-6 for i in range(n)]
    base = platoonlab.load_scenario("paper-constant").replace(**{
        "topology.kind": "two-predecessor", "controller.beta": beta,
        "controller.position_gain": kx, "delay.value": 0.97 * margin, "spacing.gap": GAP,
        "leader.position": lead, "followers.positions": positions,
        "followers.speeds": [20.0] * n})
    for duration in (30.0, 120.0):
        r = platoonlab.simulate(base.replace(duration=duration))
        assert r.status == "ok", (duration, r.divergence_reason)
        assert r.time[-1] == pytest.approx(duration)
    assert 5.0 < float(np.abs(r.spacing_error).max()) < 20.0  # the transient is there


@pytest.mark.slow
def test_spectral_abscissa_matches_the_full_system() -> None:
    from platoonlab.stability import spectral_abscissa

    H = build("two-predecessor", N_FOLLOWERS).H
    for fraction in (0.5, 0.95, 1.05):
        tau = fraction * _margin()
        got = spectral_abscissa(H, 1.0, 1.0, BETA, tau)
        full = _full_system_abscissa(tau)
        assert got.decided
        assert (got.abscissa < 0) == (full < 0)
        # the 8-fold (defective) modes of H split in the unrefined full-system estimate by
        # about eps^(1/8): agreement to a few hundredths only
        assert got.abscissa == pytest.approx(full, abs=0.05)


def test_max_steps_has_its_own_status(monkeypatch: pytest.MonkeyPatch) -> None:
    # a run needing more steps than the cap (10 s at max_step = 1e-5: 1e6 steps; a run
    # needing more than the real cap is refused up front), with the cap lowered to 2000 so
    # that the test is fast
    monkeypatch.setattr(_simulate, "MAX_STEPS", 2000)
    sc = platoonlab.load_scenario("paper-constant").replace(
        **{"solver.max_step": 1e-5, "duration": 10.0})
    r = platoonlab.simulate(sc)
    assert r.status == "max_steps"
    assert "maximum number of steps" in r.divergence_reason
    assert r.stats.n_steps + r.stats.n_rejected == 2000
    # no step is longer than max_step; after the first few (from the initial step), each is
    assert 0.99 * 2000 * 1e-5 < r.diverged_time <= 2000 * 1e-5


def test_overflow_of_a_stable_loop_is_not_called_diverged(monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    # with the overflow limit lowered below the transient of the stable case (its speed error
    # peaks near 717 m/s, past the 500 m/s blow-up threshold), the run stops
    # there: the loop is stable, so the status is "overflow", not "diverged"
    monkeypatch.setattr(_status, "OVERFLOW_LIMIT", 600.0)
    r = platoonlab.simulate(_scenario(0.95))
    assert r.status == "overflow"
    assert "asymptotically stable" in r.divergence_reason


@pytest.mark.parametrize(("fraction", "status"), [(0.95, "ok"), (1.05, "diverged")])
def test_without_a_spectral_verdict_persistence_decides(monkeypatch: pytest.MonkeyPatch,
                                                        fraction: float, status: str) -> None:
    # as for a loop that is not linear: no rightmost root; the re-run to the overflow limit
    # decides (the stable transient decays, the unstable run keeps growing to the limit)
    monkeypatch.setattr(_status, "loop_spectrum", lambda problem: None)
    r = platoonlab.simulate(_scenario(fraction, duration=60.0))
    assert r.status == status, r.divergence_reason
    if status == "diverged":
        assert "still growing" in r.divergence_reason
        assert r.diverged_time is not None and r.diverged_time < 20.0


def test_a_run_stalled_by_standstill_switches_names_them() -> None:
    """A run out of steps mostly from steps retaken to end at standstill switches (issue 23,
    item 4) says so — the stops and starts, when and which vehicles — instead of blaming the
    step size."""
    from platoonlab.simulation._metrics import KERNEL_MAXSTEPS, finalize
    from platoonlab.simulation._result import SolverStats

    problem = compile_problem(platoonlab.load_scenario("emergency-braking"))
    n = problem.n_vehicles
    time = np.linspace(0.0, 1.0, 11)
    Y = np.tile(problem.y0[:3 * n], (time.size, 1))
    switches = np.array([[0.5 + 1e-6 * k, 2 + k % 2, k % 2] for k in range(300)])
    stats = SolverStats("dopri5-nonlinear", 10, 5_000_000, 0, 0, 1e-9, 1e-9,
                        n_event_retakes=4_999_000)
    result = finalize(problem, time, Y, np.zeros((time.size, n)), np.zeros((time.size, n)),
                      KERNEL_MAXSTEPS, 1.0, stats, standstill=(None, switches))
    assert result.status == "max_steps"
    reason = result.divergence_reason
    assert "standstill switches" in reason and "4,999,000" in reason
    assert "vehicles 2, 3" in reason and "max_step does not help" in reason
    # a run out of steps for another reason keeps the step-size message
    plain = finalize(problem, time, Y, np.zeros((time.size, n)), np.zeros((time.size, n)),
                     KERNEL_MAXSTEPS, 1.0, SolverStats("dopri5", 10, 100, 0, 0, 1e-9, 1e-9))
    assert "standstill" not in plain.divergence_reason


def test_vehicles_stopping_together_are_located_once() -> None:
    """Issue 23, item 4, the run itself: plexe-consensus on the seed's complete graph at 1.05×
    its exact margin (3.0719 s), standstill on. Three followers in the same state stop and move
    off together; their roots differ by rounding. Before the switches were located together
    (``EVENT_SNAP`` 1e-12 → 1e-9) the run spent 4,988,895 retakes without passing t = 141.8 s
    and ended ``max_steps``; now it runs to its end with a few hundred retakes."""
    sc = platoonlab.load_scenario("paper-constant").replace(**{
        "controller.kind": "plexe-consensus", "delay.value": 1.05 * 3.071944523951082,
        "actuator.standstill": True, "duration": 160.0, "solver.output_step": 0.1})
    r = platoonlab.simulate(sc)
    assert r.status != "max_steps" and r.time[-1] > 141.8
    assert r.stats.n_event_retakes < 2_000
    stops = [e for e in r.standstill_events if 141.0 < e.time < 141.5 and e.kind == "stop"]
    assert {e.vehicle for e in stops} == {1, 2, 3, 4}  # the switches the old run stalled after
