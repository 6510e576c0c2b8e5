"""Switching topologies: per-mode margins, the common Lyapunov–Krasovskii test, the dwell-time
bound and single-link failures, against outside truths (commuting modes, Liberzon's pair,
the single-topology margins)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import scipy.linalg as sla

import platoonlab
import platoonlab.topology as T
from platoonlab.scenarios import LinkFailureSpec, ScheduledTopology
from platoonlab.stability import (
    DelaySystem,
    certify_scenario,
    certify_switching,
    common_lyapunov,
    common_max_delay,
    dwell_time_bound,
    factorised_delay_margin,
    mode_delay_margins,
    single_link_failures,
)

# Liberzon, Switching in Systems and Control (Birkhäuser 2003): two stable foci whose
# switched combination spirals out.
LIB_A1 = np.array([[-0.1, 1.0], [-2.0, -0.1]])
LIB_A2 = np.array([[-0.1, 2.0], [-1.0, -0.1]])
Z2 = np.zeros((2, 2))

CERT_KEYS = {"delay_free_stable", "exact_margin", "critical_frequency", "critical_mode",
             "theorem1_tau", "theorem2_tau", "theorem2_status", "string_stable",
             "string_peak_gain", "solver", "tau", "h", "constant", "states", "covered", "notes"}
# issue 23 added these to every certificate (what is covered, the stages run, the loop, the
# stable delay intervals)
EXTRA_KEYS = {"model", "stages", "loop", "stability_intervals", "stability_intervals_bound"}


def _with_schedule(sc: platoonlab.Scenario, *entries: tuple[float, str],
                   failures: LinkFailureSpec | None = None) -> platoonlab.Scenario:
    spec = dataclasses.replace(sc.topology,
                               schedule=tuple(ScheduledTopology(t, k) for t, k in entries),
                               failures=failures)
    return dataclasses.replace(sc, topology=spec)


# --------------------------------------------------------------------------- common LKF


def test_commuting_modes_have_a_common_certificate() -> None:
    """Commuting Hurwitz matrices share a quadratic Lyapunov function (Narendra &
    Balakrishnan, IEEE TAC 39 (1994)); construct it, then find the common certificate."""
    A1 = np.array([[-1.0, 3.0], [0.0, -2.0]])  # non-normal
    A2 = -A1 @ A1  # commutes with A1, eigenvalues -1, -4
    assert np.allclose(A1 @ A2, A2 @ A1)
    P2 = sla.solve_continuous_lyapunov(A2.T, -np.eye(2))
    P = sla.solve_continuous_lyapunov(A1.T, -P2)  # A1ᵀP + PA1 = −P2, A2ᵀP + PA2 = −I
    for A in (A1, A2):
        assert np.linalg.eigvalsh(A.T @ P + P @ A).max() < 0
    assert common_lyapunov([(A1, Z2), (A2, Z2)], 0.1).feasible
    # the same closed loops with part of the feedback delayed: ẋ = (A_k − cI) x + c x(t − τ)
    c = 0.2 * np.eye(2)
    modes = [(A1 - c, c), (A2 - c, c)]
    assert common_lyapunov(modes, 0.5).feasible
    assert common_lyapunov(modes, 0.5, h=0.3).feasible


def _liberzon_switched(t_end: float, dt: float = 1e-3) -> tuple[float, list[float]]:
    """State-dependent switching: mode 1 in quadrants 2 and 4, mode 2 in 1 and 3."""
    E1, E2 = sla.expm(LIB_A1 * dt), sla.expm(LIB_A2 * dt)
    x = np.array([1.0, 0.0])
    switches, last = [], 0
    for k in range(int(round(t_end / dt))):
        mode = 1 if (x[0] * x[1] < 0 or (x[1] == 0 and x[0] > 0)) else 2
        if mode != last:
            switches.append(k * dt)
            last = mode
        x = (E1 if mode == 1 else E2) @ x
    return float(np.linalg.norm(x)), switches


def test_liberzon_pair_has_no_common_certificate_and_switching_destabilises() -> None:
    for A in (LIB_A1, LIB_A2):
        assert np.linalg.eigvals(A).real.max() == pytest.approx(-0.1)
        assert common_lyapunov([(A, Z2)], 0.01).feasible  # each mode alone: certified
        assert np.linalg.norm(sla.expm(A * 20.0) @ [1.0, 0.0]) < 0.2
    res = common_lyapunov([(LIB_A1, Z2), (LIB_A2, Z2)], 0.01)
    assert res.status == "infeasible"
    grown, switches = _liberzon_switched(20.0)
    assert grown > 50.0  # |x(0)| = 1: unstable under this switching
    assert max(np.diff(switches)) < 1.2


def test_dwell_time_bound_is_consistent_with_simulation() -> None:
    db = dwell_time_bound([LIB_A1, LIB_A2])
    assert 0 < db.tau_d < math.inf and db.mu > 1 and db.lambda0 > 0
    _, switches = _liberzon_switched(20.0)
    assert max(np.diff(switches)) < db.tau_d  # the destabilising signal switches too fast
    x = np.array([1.0, 0.0])
    for k in range(40):  # periodic switching slower than the bound: decays
        x = sla.expm((LIB_A1 if k % 2 == 0 else LIB_A2) * 1.05 * db.tau_d) @ x
    assert np.linalg.norm(x) < 1e-6
    # a common quadratic Lyapunov function: no dwell time needed
    A1 = np.array([[-1.0, 3.0], [0.0, -2.0]])
    assert dwell_time_bound([A1, -A1 @ A1]).tau_d < 1e-3


def test_one_mode_is_the_delay_system_lmi(classic: tuple[np.ndarray, np.ndarray]) -> None:
    A0, A1 = classic
    for tau in (4.0, 4.6):  # Jensen bound of the classic example: 4.472 s
        assert (common_lyapunov([(A0, A1)], tau).status
                == DelaySystem(A0, A1).lmi("jensen", tau).status)


def test_common_max_delay_is_at_most_each_mode(classic: tuple[np.ndarray, np.ndarray]) -> None:
    A0, A1 = classic
    other = (A0, np.array([[-1.0, 0.5], [-1.0, -1.0]]))
    both = common_max_delay([(A0, A1), other], rtol=1e-3)
    each = [DelaySystem(*m).max_delay("jensen", rtol=1e-3).tau for m in ((A0, A1), other)]
    assert both.status == "ok" and 0 < both.tau <= min(each) * (1 + 2e-3)


# --------------------------------------------------------------------------- scenarios


def test_schedule_modes_equal_single_topology_margins(paper_varying: platoonlab.Scenario) -> None:
    sc = _with_schedule(paper_varying.replace(**{"delay.kind": "constant", "delay.value": 0.05}),
                        (20.0, "bidirectional-leader"))
    sw = certify_switching(sc)
    assert [m.kind for m in sw.modes] == ["complete", "bidirectional-leader"]
    assert [m.start for m in sw.modes] == [0.0, 20.0]
    for m in sw.modes:
        ref = factorised_delay_margin(T.build(m.kind, 4).H, 1.0, 1.0, 1.5)
        assert m.exact_margin == ref.tau and m.tau_below_exact_margin
        assert m.theorem2_tau is not None and m.lmi_feasible is True
    assert sw.common.exists is True and sw.guarantee == "arbitrary-switching"
    assert sw.dwell_time is not None and sw.dwell_time.tau_d > 0
    assert "Hespanha" in sw.caveat and "Liberzon" in sw.caveat


def test_certify_scenario_adds_a_switching_object_only(paper_varying: platoonlab.Scenario) -> None:
    fixed = certify_scenario(paper_varying.replace(**{"delay.kind": "constant",
                                                      "delay.value": 0.05}))
    assert fixed.switching is None and set(fixed.to_dict()) == CERT_KEYS | EXTRA_KEYS
    sc = _with_schedule(paper_varying.replace(**{"delay.kind": "constant", "delay.value": 0.05}),
                        (20.0, "bidirectional-leader"))
    cert = certify_scenario(sc)
    d = json.loads(json.dumps(cert.to_dict(), allow_nan=False))
    assert set(d) == CERT_KEYS | EXTRA_KEYS | {"switching"}
    fixed_d = fixed.to_dict()
    assert {k: d[k] for k in CERT_KEYS} == {k: fixed_d[k] for k in CERT_KEYS}  # t = 0 the same
    s = d["switching"]
    assert s["n_modes"] == 2 and s["common"]["exists"] is True
    assert {"modes", "common", "dwell_time", "guarantee", "caveat"} <= set(s)
    assert any("switching" in line for line in cert.summary_lines())


def test_single_link_failures_scan() -> None:
    fails, n_bad = single_link_failures(T.complete(4), 1.0, 1.0, 1.5)
    assert len(fails) == 16 and n_bad == 0
    worst = fails[0]
    assert worst.sender == 0  # losing a pin is worst
    pins = np.ones(4)
    pins[worst.receiver - 1] = 0.0
    ref = factorised_delay_margin(T.from_matrix(np.ones((4, 4)) - np.eye(4), pins).H,
                                  1.0, 1.0, 1.5).tau
    assert worst.exact_margin == pytest.approx(ref, rel=1e-12)
    assert worst.exact_margin < factorised_delay_margin(T.complete(4).H, 1.0, 1.0, 1.5).tau
    margins = [f.exact_margin for f in fails]
    assert all(a <= b + 1e-12 for a, b in zip(margins, margins[1:], strict=False))
    assert single_link_failures(T.predecessor(4)) == ((), 4)  # every link is a bridge


@pytest.mark.slow
def test_builtin_switching_scenario_by_the_cli(capsys: pytest.CaptureFixture[str]) -> None:
    """``platoonlab certify switching --json``: the JSON contract, and the built-in's
    certificate in it (one computation for both)."""
    from platoonlab.cli import main

    sc = platoonlab.load_scenario("switching")
    assert [t for t, _ in sc.topology.timeline(4)] == [0.0, 20.0, 40.0]
    assert main(["certify", "switching", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert CERT_KEYS <= set(d) and d["switching"]["n_modes"] == 3
    sw = d["switching"]
    kinds = ["complete", "predecessor-leader", "bidirectional-leader"]
    assert [m["kind"] for m in sw["modes"]] == kinds
    for m, kind in zip(sw["modes"], kinds, strict=True):
        assert m["exact_margin"] == factorised_delay_margin(T.build(kind, 4).H, 1, 1, 1.5).tau
        assert m["tau_below_exact_margin"] is True and m["lmi_feasible"] is True
    assert sw["tau"] == 0.085 and sw["h"] == pytest.approx(0.085)
    assert sw["common"]["exists"] is True and sw["guarantee"] == "arbitrary-switching"


@pytest.mark.slow
def test_link_failure_modes_are_per_mode(paper_varying: platoonlab.Scenario) -> None:
    sc = _with_schedule(paper_varying, failures=LinkFailureSpec(rate=0.05, mean_duration=2.0))
    sw = certify_switching(sc, failure_modes=2)
    assert sw.kind == "link-failures" and sw.modes[0].source == "base"
    failed = sw.modes[1:]
    assert len(failed) == 2 and all(m.removed_link is not None for m in failed)
    scan, _ = single_link_failures(sc.build_topology(), 1.0, 1.0, 1.5)
    assert failed[0].exact_margin == pytest.approx(scan[0].exact_margin)
    assert failed[0].exact_margin < sw.tau  # losing a pin: the 0.085 s delay is not covered
    assert sw.guarantee in ("per-mode", "none") and sw.common.exists is not True
    assert sw.failure_scan is not None and sw.failure_scan["modes"][0]["n_links"] == 16


def test_final_mode_guarantee_without_a_common_functional(
        paper_varying: platoonlab.Scenario) -> None:
    """τ = 0.19 s (constant) is below both exact margins but above the complete graph's Jensen
    bound (0.180 s): no common functional, yet this finite schedule ends in a certified mode."""
    sc = _with_schedule(paper_varying.replace(**{"delay.kind": "constant", "delay.value": 0.19}),
                        (20.0, "bidirectional-leader"))
    sw = certify_switching(sc)
    assert all(m.tau_below_exact_margin for m in sw.modes)
    assert sw.modes[0].lmi_feasible is False and sw.common.exists is not True
    assert sw.guarantee == "final-mode"
    assert any("last mode" in n for n in sw.notes)


SCHEDULE_TO_COMPLETE = """
name = "to-complete"
duration = 40.0
[leader]
speed = 20.0
[followers]
positions = [46.0, 21.0, -4.0, -28.0]
speeds = [20.0, 20.0, 20.0, 20.0]
[topology]
kind = "predecessor-leader"
[[topology.schedule]]
time = 20.0
kind = "complete"
[controller]
kind = "consensus"
beta = 4.0
[delay]
kind = "constant"
value = {tau}
"""


def _to_complete(tmp_path: object, tau: float) -> platoonlab.Scenario:
    path = tmp_path / f"to-complete-{tau:g}.toml"  # type: ignore[operator]
    path.write_text(SCHEDULE_TO_COMPLETE.format(tau=tau))
    return platoonlab.load_scenario(path)


def test_a_schedule_margin_is_the_smallest_of_its_topologies(tmp_path: object) -> None:
    """Predecessor-leader, then the complete graph from 20 s: the headline margin, what it
    covers and the stable intervals were those of t = 0 (0.193 s), and τ = 0.15 s diverged in
    the complete graph (margin 0.078 s)."""
    sc = _to_complete(tmp_path, 0.15)
    lam = {kind: np.linalg.eigvals(T.build(kind, 4).H) for kind in ("predecessor-leader",
                                                                     "complete")}
    first, later = (float(mode_delay_margins(lam[k], 1.0, 1.0, 4.0).tau)
                    for k in ("predecessor-leader", "complete"))
    assert later < 0.15 < first  # the schedule's second topology is unstable at τ
    cert = platoonlab.stability.certify_scenario(sc, stages=("exact", "string"))
    assert cert.exact_margin == pytest.approx(later, rel=1e-9)
    assert cert.covered.exact_margin is False and cert.string_stable is None
    assert platoonlab.stability.scenario_margin(sc).tau == cert.exact_margin
    assert cert.extras.intervals is not None
    (lo, hi), = cert.extras.intervals.intervals
    assert lo == 0.0 and hi == pytest.approx(later, rel=1e-6)
    assert platoonlab.simulate(sc).status == "diverged"
    # below the smallest margin both topologies are stable, and so is the run
    below = _to_complete(tmp_path, round(0.9 * later, 4))
    assert platoonlab.stability.certify_scenario(below, stages=("exact",)).covered.exact_margin
    assert platoonlab.simulate(below).status == "ok"


def test_a_schedule_string_verdict_covers_every_topology(tmp_path: object) -> None:
    """Predecessor-leader (string stable, peak 0.58), then predecessor following from 20 s:
    the verdict was the first topology's. Predecessor following's ratio is the closed form
    Γ = q e^{−sτ} / (s³ + q e^{−sτ}), q = β s² + s + 1, all states delayed."""
    text = SCHEDULE_TO_COMPLETE.format(tau=0.02).replace('kind = "complete"',
                                                         'kind = "predecessor"')
    path = tmp_path / "to-predecessor.toml"  # type: ignore[operator]
    path.write_text(text)
    sc = platoonlab.load_scenario(path)
    cert = certify_scenario(sc, stages=("exact", "string"))
    w = np.geomspace(1e-3, 1e2, 400_001)
    s = 1j * w
    qz = (4.0 * s**2 + s + 1.0) * np.exp(-0.02 * s)
    peak = float(np.abs(qz / (s**3 + qz)).max())
    assert peak > 1.3
    assert cert.string_stable is False
    assert cert.string_peak_gain == pytest.approx(peak, rel=1e-6)
    alone = certify_scenario(sc.replace(**{"topology.schedule": []}), stages=("exact", "string"))
    assert alone.string_stable is True and alone.string_peak_gain < 0.6
