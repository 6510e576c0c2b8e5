"""``platoonlab design``: the optimum against an independent brute-force search, the designed
scenario against simulation and its own certificate, and the CLI contract.

Truth from outside the design code: the brute force evaluates the margin from the closed-form
spectra of H (:func:`closed_form_eigenvalues`, not the scenario's built H) on a fine grid and
refines its best cell by golden-section search; the optimum's margin is re-computed by the
general delay-system method (Kronecker/scan on the full A0, A1, not the factorisation); the
designed scenario is simulated (nonlinear platoon) just below and just above its margin.
"""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize, minimize_scalar

import platoonlab
from platoonlab.cli._main import main
from platoonlab.design import MEASURES, Requirement, parse_constraint, parse_vary
from platoonlab.errors import PlatoonlabInputError, ScenarioError
from platoonlab.scenarios import with_numbers
from platoonlab.stability import (
    DelaySystem,
    closed_form_eigenvalues,
    mode_delay_margins,
    platoon_matrices,
    scenario_tv_delay,
    string_stability,
)

BETA = (0.5, 8.0)
TOPOLOGIES = ("complete", "bidirectional-leader",
              pytest.param("predecessor-leader", marks=pytest.mark.slow),
              pytest.param("two-predecessor", marks=pytest.mark.slow))
"""The non-symmetric H are slow only because their certificate runs the full Theorem 2 LMI."""


def _seed_platoon(kind: str) -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-constant").replace(**{"topology.kind": kind})


def _brute(margin: object, lo: float, hi: float, n: int) -> tuple[float, float]:
    """Best (x, margin) of a fine grid, refined by golden-section search in its cells."""
    xs = np.linspace(lo, hi, n)
    vals = np.array([margin(x) for x in xs])  # type: ignore[operator]
    k = int(np.argmax(vals))
    res = minimize_scalar(lambda x: -margin(x), bounds=(xs[max(k - 1, 0)], xs[min(k + 1, n - 1)]),  # type: ignore[operator]
                          method="bounded", options={"xatol": 1e-12})
    return (float(res.x), float(-res.fun)) if -res.fun > vals[k] else (float(xs[k]), float(vals[k]))


@pytest.mark.slow
@pytest.mark.parametrize("kind", TOPOLOGIES)
def test_one_gain_optimum_matches_a_brute_force_grid(kind: str) -> None:
    sc = _seed_platoon(kind)
    lam = closed_form_eigenvalues(kind, sc.n_followers)

    def margin(b: float) -> float:
        return float(mode_delay_margins(lam, 1.0, 1.0, b).tau)

    beta_star, best = _brute(margin, *BETA, 1501)
    r = platoonlab.design(sc, vary={"controller.beta": BETA})
    assert r.feasible and r.objective == "delay-margin"
    assert abs(r.value - best) <= 0.005 * best, (r.value, best, beta_star)
    assert r.certificate.exact_margin == r.value
    # the seed's choices (β = 1.5 in §5.2, β = 4 in §5.1, the scenario's own) are beaten
    assert r.value > max(margin(1.5), margin(4.0)) and r.baseline.value == margin(4.0)
    # the grid points unstable without delay lie below the design (β > 1/λ_min needed)
    assert all(p[0] < 1.0 / lam.min() for p in r.delay_free_unstable())
    assert r.delay_free_unstable()


def test_optimum_margin_by_the_general_delay_system_method() -> None:
    r = platoonlab.design(_seed_platoon("complete"), vary={"controller.beta": BETA}, grid=101)
    a0, a1 = platoon_matrices(r.scenario.build_topology().H, 1.0, 1.0,
                              r.parameters["controller.beta"])
    assert DelaySystem(a0, a1).exact_margin(verify=False).tau == pytest.approx(r.value, rel=1e-6)
    # the result is immutable, its designed values too, and it pickles (a sweep's workers)
    with pytest.raises(TypeError):
        r.parameters["controller.beta"] = 1.0  # type: ignore[index]
    back = pickle.loads(pickle.dumps(r))
    assert dict(back.parameters) == dict(r.parameters) and back.value == r.value
    with pytest.raises(TypeError):
        back.parameters["controller.beta"] = 1.0  # type: ignore[index]
    assert json.loads(json.dumps(r.to_dict(history=False)))["parameters"] == dict(r.parameters)


def test_two_gains_by_differential_evolution_match_a_brute_force_grid() -> None:
    sc = _seed_platoon("complete")
    lam = closed_form_eigenvalues("complete", sc.n_followers)
    bounds = {"controller.beta": (0.5, 4.0), "controller.position_gain": (0.2, 2.0)}

    def margin(p: np.ndarray) -> float:
        return float(mode_delay_margins(lam, p[1], 1.0, p[0]).tau)

    axes = [np.linspace(lo, hi, 41) for lo, hi in bounds.values()]
    grid = np.array([[margin(np.array([b, k])) for k in axes[1]] for b in axes[0]])
    i, j = np.unravel_index(int(np.argmax(grid)), grid.shape)
    res = minimize(lambda p: -margin(p), [axes[0][i], axes[1][j]], method="Nelder-Mead",
                   bounds=list(bounds.values()), options={"xatol": 1e-10, "fatol": 1e-14})
    best = max(float(grid[i, j]), float(-res.fun))
    r = platoonlab.design(sc, vary=bounds)
    assert abs(r.value - best) <= 0.005 * best, (r.value, best, r.parameters)
    assert r.certificate.exact_margin == r.value


def _run_at(sc: platoonlab.Scenario, tau: float) -> platoonlab.SimulationResult:
    return platoonlab.simulate(sc.replace(**{"delay.kind": "constant", "delay.value": tau},
                                          duration=300.0), output_step=0.05)


def _check_by_simulation(kind: str) -> None:
    r = platoonlab.design(_seed_platoon(kind), vary={"controller.beta": BETA}, grid=101)
    below, above = _run_at(r.scenario, 0.95 * r.value), _run_at(r.scenario, 1.05 * r.value)
    assert below.status in ("ok", "collision") and below.metrics.growth_rate < 0, below.metrics
    assert above.status == "diverged", above.metrics


def test_designed_scenario_is_stable_below_and_unstable_above_its_margin() -> None:
    _check_by_simulation("complete")


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["bidirectional-leader", "predecessor-leader"])
def test_designed_scenario_simulation_check_other_topologies(kind: str) -> None:
    _check_by_simulation(kind)


def test_decay_rate_at_a_required_margin() -> None:
    sc = _seed_platoon("complete")
    r = platoonlab.design(sc, vary={"controller.beta": BETA}, objective="decay-rate",
                          min_margin=0.2)
    assert r.feasible and r.certificate.exact_margin >= 0.2
    a0, a1 = platoon_matrices(sc.build_topology().H, 1.0, 1.0, r.parameters["controller.beta"])
    assert r.value == pytest.approx(-np.linalg.eigvals(a0 + a1).real.max(), rel=1e-9)
    lam = closed_form_eigenvalues("complete", sc.n_followers)

    def rate(b: float) -> float:  # brute force: the decay rate where the margin is >= 0.2 s
        if mode_delay_margins(lam, 1.0, 1.0, b).tau < 0.2:
            return -math.inf
        roots = np.concatenate([np.roots([1.0, x * b, x, x]) for x in lam])
        return float(-roots.real.max())

    xs = np.linspace(*BETA, 1501)
    best = max(rate(b) for b in xs)
    assert best <= r.value * (1 + 1e-9) and r.value >= best - 0.005 * abs(best)


def test_infeasible_design_names_the_binding_requirement() -> None:
    r = platoonlab.design("paper-constant", vary={"controller.beta": BETA}, min_margin=0.3,
                          grid=101)
    assert not r.feasible and r.binding is not None
    assert r.binding.requirement == "--min-margin 0.3"
    assert r.binding.best == pytest.approx(r.value) and r.binding.best < 0.3


def test_simulated_objective_and_constraint_are_the_scenarios_own_run() -> None:
    r = platoonlab.design("paper-constant", vary={"controller.beta": (1.2, 4.0)},
                          objective="settling-time", constraints=["min_gap>=1"], grid=7)
    run = platoonlab.simulate(r.scenario)
    assert r.feasible and run.metrics.min_gap >= 1
    assert r.value == run.metrics.settling_time
    settled = [e.value for e in r.history if e.feasible]
    assert r.value == min(settled)


def test_an_objective_no_design_reaches_is_no_feasible_design() -> None:
    """A 1 s run of the seed's platoon never settles: every candidate's settling time is inf,
    so there is no design to report (it used to name an arbitrary one, exit 0)."""
    from platoonlab.scenarios._overrides import apply_overrides

    sc = apply_overrides(platoonlab.load_scenario("paper-constant"), {"duration": 1.0})
    r = platoonlab.design(sc, vary={"controller.beta": (1.0, 5.0)}, objective="settling-time",
                          grid=3)
    assert all(math.isinf(e.value) for e in r.history if not math.isnan(e.value))
    assert not r.feasible and r.binding is not None
    assert r.binding.message() == "a finite settling-time holds nowhere in the range"


@pytest.mark.slow
def test_tv_delay_objective_is_the_lmi_bound_of_the_design() -> None:
    r = platoonlab.design("paper-varying", vary={"controller.beta": (1.1, 4.0)},
                          objective="tv-delay", grid=5)
    assert r.value == scenario_tv_delay(r.scenario)
    assert 0 < r.value <= r.certificate.exact_margin  # a certificate for every delay <= exact
    assert r.value >= r.baseline.value


@pytest.mark.slow
def test_string_stable_requirement() -> None:
    """Predecessor-leader following at 0.05 s: the largest margin among string-stable β
    (slow only because the certificate of a non-symmetric H runs the full LMI)."""
    sc = _seed_platoon("predecessor-leader").replace(**{"delay.value": 0.05})
    r = platoonlab.design(sc, vary={"controller.beta": BETA}, constraints=["string_stable"],
                          grid=41)
    assert r.feasible and r.certificate.string_stable is True
    assert r.certificate.exact_margin == r.value
    top = sc.build_topology()
    lam = closed_form_eigenvalues("predecessor-leader", sc.n_followers)
    for b in np.linspace(*BETA, 151):
        if string_stability(top, 0.05, 1.0, 1.0, b, warn=False).string_stable:
            assert mode_delay_margins(lam, 1.0, 1.0, b).tau <= r.value * (1 + 1e-9), b


def test_vary_goes_through_the_scenario_validation() -> None:
    sc = platoonlab.load_scenario("paper-constant")
    assert with_numbers(sc, {"controller.beta": 2.5}).controller.acceleration_gain == 2.5
    assert with_numbers(sc, {"spacing.headway": 0.5}).spacing_headway == 0.5
    for key, value, reason in [("controller.beta", -1.0, "must be > 0"),
                               ("controller.bet", 1.0, "unknown key"),
                               ("delay.kind", 1.0, "must be a string"),
                               ("followers.count", 2.5, "must be an integer")]:
        with pytest.raises(ScenarioError, match=reason) as exc:
            with_numbers(sc, {key: value}, source="--vary")
        assert exc.value.key == key and str(exc.value).startswith("--vary: ")


def test_parsers() -> None:
    b = parse_vary("controller.beta=0.5:8")
    assert (b.key, b.low, b.high) == ("controller.beta", 0.5, 8.0)
    def boolean(n: str) -> bool | None:
        return MEASURES[n].boolean if n in MEASURES else None

    assert parse_constraint("decay_rate >= 0.2", boolean) == Requirement(
        "decay_rate", ">=", 0.2, "decay_rate>=0.2")
    assert parse_constraint("string_stable", boolean).op is None
    for text in ("controller.beta=8:1", "beta", "controller.beta=1:x"):
        with pytest.raises(PlatoonlabInputError, match="--vary"):
            parse_vary(text)
    for text in ("decay_rate", "string_stable>=1", "nothing<1", "decay_rate=>1"):
        with pytest.raises(PlatoonlabInputError, match="--constraint"):
            parse_constraint(text, boolean)


def test_cli_vary_is_required(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["design", "paper-constant"])
    assert exc.value.code == 2 and "--vary" in capsys.readouterr().err


def test_cli_json_contract_and_out_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                         ) -> None:
    out = tmp_path / "d"
    code = main(["design", "paper-constant", "--vary", "controller.beta=0.5:8", "--json",
                 "--grid", "101", "--out", str(out), "-q"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("objective", "value", "parameters", "feasible", "certificate", "history",
                "runtime", "baseline", "method"):
        assert key in data
    assert data["objective"] == "delay-margin" and data["feasible"] is True
    assert data["certificate"]["exact_margin"] == data["value"]
    assert set(data["parameters"]) == {"controller.beta"}
    designed = platoonlab.load_scenario(out / "scenario.toml")
    assert designed.controller.acceleration_gain == data["parameters"]["controller.beta"]
    cert = json.loads((out / "certificate.json").read_text())
    assert cert == data["certificate"]
    assert (out / "objective.png").stat().st_size > 10_000
    assert main(["certify", str(out / "scenario.toml"), "--json", "-q"]) == 0
    assert json.loads(capsys.readouterr().out)["exact_margin"] == data["value"]
    assert main(["simulate", str(out / "scenario.toml"), "--out", str(tmp_path / "s"), "-q"]) == 0


def test_cli_exit_1_when_infeasible(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["design", "paper-constant", "--vary", "controller.beta=0.5:8",
                 "--min-margin", "0.3", "--grid", "41", "--json", "-q"])
    captured = capsys.readouterr()
    assert code == 1
    assert json.loads(captured.out)["feasible"] is False
    assert captured.err.strip().splitlines() == [captured.err.strip()]
    assert "--min-margin 0.3 binds: best reached" in captured.err


@pytest.mark.parametrize(("args", "names"), [
    (["--vary", "controller.beta=-1:8"], "--vary: controller.beta"),
    (["--vary", "controller.beta=1:x"], "--vary"),
    (["--vary", "delay.kind=0:1"], "--vary: delay.kind"),
    (["--vary", "controller.beta=1:8", "--constraint", "speed>3"], "--constraint"),
    (["--vary", "controller.beta=1:8", "--constraint", "string_stable"], "--constraint"),
    (["--vary", "controller.beta=1:8", "--objective", "fuel"], "--objective"),
    (["--vary", "controller.beta=1:8", "--rate", "1.5"], "--rate"),
    (["--vary", "controller.beta=1:8", "--min-margin", "-1"], "--min-margin"),
])
def test_cli_bad_input_is_one_line_exit_2_and_writes_nothing(
        args: list[str], names: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d"
    code = main(["design", "paper-constant", *args, "--out", str(out), "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and names in err and "Traceback" not in err
    assert not out.exists()
