"""A custom law's linearisation and run status against closed forms.

Each follower of a predecessor PD law a_des = kp e + kd (v_ahead − v) through an actuator lag
T = 0.3 s has the characteristic function 0.3 s³ + s² + (kd s + kp) e^{−sτ} (one per vehicle,
a cascade). Found by an outside review:

* an odd nonlinearity k3 e³ passed the affine test (its values at ±1 lie on the secant
  kp + k3): "exact", and the margin of the secant slope 0.8 (0.685 s) instead of the local
  slope 0.5 (0.840 s);
* a law that depends on time was "exact" at t = 0 with no word of it;
* runs of an asymptotically stable loop were ``diverged`` (the root test applied to the
  seed's law only).
"""

from __future__ import annotations

import cmath
import math
from pathlib import Path

import numpy as np
import pytest

import platoonlab

LAWS = '''
def cubic(p, t, x, v, a, gap, v_ahead, pred, leader):
    e = gap - p.r
    return p.kp * e + p.k3 * e ** 3 + p.kd * (v_ahead - v)


def growing(p, t, x, v, a, gap, v_ahead, pred, leader):
    return p.kp * (1.0 + t / 5.0) * (gap - p.r) + p.kd * (v_ahead - v)


def pd(p, t, x, v, a, gap, v_ahead, pred, leader):
    xp, vp, ap = pred
    return p.kp * (xp - x - p.d) + p.kd * (vp - v)
'''

LAG = 0.3


def _scenario(tmp_path: Path, law: str, parameters: str, delay: float,
              first: float = 46.5, duration: float = 40.0) -> Path:
    (tmp_path / "laws.py").write_text(LAWS)
    path = tmp_path / f"{law}.toml"
    path.write_text(f"""
name = "{law}"
duration = {duration}
[leader]
position = 70.0
speed = 20.0
[followers]
positions = [{first}, 21.0, -3.5, -28.0]
speeds = [20.0, 20.0, 20.0, 20.0]
[spacing]
gap = 20.0
[controller]
kind = "custom"
law = "laws.py:{law}"
output = "acceleration"
lag = {LAG}
receives = ["predecessor"]
[controller.parameters]
{parameters}
[delay]
value = {delay}
[actuator]
standstill = false
""")
    return path


def _margin(kp: float, kd: float) -> float:
    """Delay margin of 0.3 s³ + s² + (kd s + kp) e^{−sτ}: |P(jω)| = |Q(jω)| gives
    T² ω⁶ + ω⁴ − kd² ω² − kp² = 0, then e^{−jωτ} = −P(jω)/Q(jω)."""
    roots = np.roots([LAG**2, 1.0, -kd**2, -kp**2])
    u = max(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0)
    w = math.sqrt(u)
    p, q = LAG * (1j * w) ** 3 + (1j * w) ** 2, kd * 1j * w + kp
    return float((-cmath.phase(-p / q)) % (2 * math.pi) / w)


def _radar_margin(kp: float, kd: float) -> float:
    """Delay margin of the radar law (gap and v_ahead now, the own speed delayed):
    0.3 s³ + s² + kp + kd s e^{−sτ}; |P(jω)| = |kd ω| gives
    T² ω⁶ + ω⁴ − (2 kp + kd²) ω² + kp² = 0."""
    taus = []
    for w in np.roots([LAG**2, 0.0, 1.0, 0.0, -2.0 * kp - kd**2, 0.0, kp**2]):
        if abs(w.imag) < 1e-12 and w.real > 0:
            w = float(w.real)
            p, q = LAG * (1j * w) ** 3 + (1j * w) ** 2 + kp, kd * 1j * w
            taus.append((-cmath.phase(-p / q)) % (2 * math.pi) / w)
    return float(min(taus))


def _root(kp: float, kd: float, tau: float, guess: complex) -> complex:
    """A characteristic root by Newton's method from ``guess``."""
    s = guess
    for _ in range(100):
        e = cmath.exp(-s * tau)
        f = LAG * s**3 + s**2 + (kd * s + kp) * e
        df = 3 * LAG * s**2 + 2 * s + kd * e - tau * (kd * s + kp) * e
        s -= f / df
    return s


def test_an_odd_nonlinearity_is_not_taken_for_its_secant(tmp_path: Path) -> None:
    from platoonlab.stability import certify_scenario

    cubic = certify_scenario(platoonlab.load_scenario(_scenario(
        tmp_path, "cubic", "kp = 0.5\nkd = 1.0\nr = 20.0\nk3 = 0.3", 0.1)), stages=("exact",))
    assert cubic.linearisation.kind == "local"
    assert cubic.exact_margin == pytest.approx(_radar_margin(0.5, 1.0), rel=1e-6)  # 0.840 s
    assert _radar_margin(0.8, 1.0) < cubic.exact_margin - 0.1  # not the secant's 0.685 s
    affine = certify_scenario(platoonlab.load_scenario(_scenario(
        tmp_path, "cubic", "kp = 0.5\nkd = 1.0\nr = 20.0\nk3 = 0.0", 0.1)), stages=("exact",))
    assert affine.linearisation.kind == "exact"
    assert affine.exact_margin == pytest.approx(_radar_margin(0.5, 1.0), rel=1e-6)


def test_a_law_that_depends_on_time_is_not_called_exact(tmp_path: Path) -> None:
    from platoonlab.stability import certify_scenario

    cert = certify_scenario(platoonlab.load_scenario(_scenario(
        tmp_path, "growing", "kp = 0.5\nkd = 1.0\nr = 20.0", 0.1)), stages=("exact",))
    assert cert.linearisation.kind == "local"
    assert "depends on the time" in cert.linearisation.note
    assert "frozen at t = 0" in cert.linearisation.note


def test_a_stable_custom_loop_is_not_diverged(tmp_path: Path) -> None:
    """τ = 0.5 s, below the margin 0.779 s: the cascade amplifies follower 1's 1 m error
    down the platoon (string unstable) and decays slowly (rightmost root from Newton's method
    on the closed form); the run is complete and not ``diverged``."""
    from platoonlab.simulation._problem import compile_problem
    from platoonlab.simulation._status import loop_spectrum

    tau = 0.5
    path = _scenario(tmp_path, "pd", "kp = 0.5\nkd = 1.0\nd = 24.5", tau, duration=120.0)
    scenario = platoonlab.load_scenario(path)
    assert tau < _margin(0.5, 1.0)
    spectrum = loop_spectrum(compile_problem(scenario))
    assert spectrum is not None and spectrum.stable is True
    root = _root(0.5, 1.0, tau, complex(spectrum.abscissa, spectrum.frequency))
    assert spectrum.abscissa == pytest.approx(root.real, abs=1e-9)
    assert root.real < 0
    result = platoonlab.simulate(scenario)
    assert result.status != "diverged"
    assert result.time[-1] == pytest.approx(120.0)
    beyond = platoonlab.load_scenario(path).replace(**{"delay.value": 0.85})
    spectrum = loop_spectrum(compile_problem(beyond))
    assert spectrum is not None and spectrum.stable is False  # above the margin


def test_an_lmi_skipped_by_the_time_limit_is_not_infeasible() -> None:
    """``certify lossy-10hz`` with the default time limit reported the per-link and
    common-delay bounds as "infeasible" (tau 0) when their LMIs were never solved (a longer
    limit gives 0.108 s and 0.164 s, both ok)."""
    from platoonlab.stability._linearised import linear_loop
    from platoonlab.stability._progress import Budget
    from platoonlab.stability._sampled import common_delay_bound, per_link_bound

    loop = linear_loop(platoonlab.load_scenario("lossy-10hz"))
    for bound in (per_link_bound(loop, test=Budget(0.0).wrap),
                  common_delay_bound(loop, test=Budget(0.0).wrap)):
        assert bound.status == "inconclusive", bound
        assert "not decided" in bound.note


def test_the_decay_rate_of_a_cascade_is_exact(tmp_path: Path) -> None:
    """Identical vehicles in a predecessor cascade make a Jordan block of the whole loop:
    its eigenvalues lost 6e-4 (1.11010 1/s instead of 1.110669 at kd = 1.190677); per
    decoupled component the rate equals the roots of 0.3 s³ + s² + kd s + kp."""
    from platoonlab.design._measures import Candidate, Settings, measure_value

    kd = 1.190677
    scenario = platoonlab.load_scenario(_scenario(tmp_path, "pd", f"kp = 0.5\nkd = {kd}\n"
                                                  "d = 24.5", 0.1))
    exact = -max(np.roots([LAG, 1.0, kd, 0.5]).real)
    assert measure_value(Candidate(scenario, Settings()), "decay_rate") == pytest.approx(
        exact, rel=1e-12)


def test_a_short_run_still_beyond_the_blow_up_threshold_at_its_end_is_diverged(
        tmp_path: Path) -> None:
    """A run too short for the end-of-run growth test (15 s < 20 s), over the blow-up
    threshold at 10 s and still beyond it at its end (errors of 1.2e5 m), was "collision"
    (an outside review's 8 s run of 400 cars ended at 1e122 m)."""
    path = tmp_path / "unstable.toml"
    path.write_text('name = "unstable-short"\nduration = 15.0\n[followers]\ncount = 4\n'
                    '[topology]\nkind = "complete"\n[controller]\nbeta = 8.0\n[delay]\n'
                    'kind = "sine"\namplitude = 0.6\nomega = 1.0\n')
    result = platoonlab.simulate(path)
    assert result.status == "diverged"
    assert "still beyond it at the end of the run" in result.divergence_reason
    # reported from the crossing, as diverged runs are
    assert result.diverged_time is not None and result.diverged_time < 15.0
