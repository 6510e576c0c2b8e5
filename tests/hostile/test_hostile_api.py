"""The Python API raises the project's own errors (issue 26): a wrong argument is an
:class:`~platoonlab.errors.ArgumentError` (a ``PlatoonlabInputError`` and a ``TypeError``)
naming the function and the argument, raised before any work; NumPy scalars are numbers."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hostile_cli import TWO_FOLLOWERS as SCENARIO

import platoonlab
from platoonlab import sweep
from platoonlab.errors import ArgumentError, PlatoonlabInputError, ScenarioError
from platoonlab.stability import certify, certify_scenario

VARY = {"controller.beta": (0.5, 8.0)}


@pytest.fixture(scope="module")
def tiny() -> platoonlab.Scenario:
    import tomllib

    from platoonlab.scenarios import from_mapping

    return from_mapping(tomllib.loads(SCENARIO))


CALLS: dict[str, tuple[Any, str]] = {
    "load_scenario(None)": (lambda s: platoonlab.load_scenario(None), "load_scenario: name_or_path"),
    "load_scenario(3)": (lambda s: platoonlab.load_scenario(3), "load_scenario: name_or_path"),
    "load_scenario({...})": (lambda s: platoonlab.load_scenario({"name": "x"}),
                             "from_mapping"),
    "simulate(None)": (lambda s: platoonlab.simulate(None), "simulate: scenario"),
    "simulate(2.0)": (lambda s: platoonlab.simulate(2.0), "simulate: scenario"),
    "simulate(output_step='x')": (lambda s: platoonlab.simulate(s, output_step="x"),
                                  "simulate: output_step"),
    "simulate(method=3)": (lambda s: platoonlab.simulate(s, method=3), "simulate: method"),
    "simulate_batch(None)": (lambda s: platoonlab.simulate_batch(None),
                             "simulate_batch: scenarios"),
    "simulate_batch([None])": (lambda s: platoonlab.simulate_batch([s, None]),
                               "simulate_batch: scenarios[1]"),
    "certify_scenario(None)": (lambda s: certify_scenario(None), "certify_scenario: scenario"),
    "certify(None)": (lambda s: certify(None), "certify: scenario"),
    "design(vary=None)": (lambda s: platoonlab.design(s, vary=None), "design: vary"),
    "design(vary=1.0)": (lambda s: platoonlab.design(s, vary=1.0), "design: vary"),
    "design(vary=['a'])": (lambda s: platoonlab.design(s, vary=["a"]), "design: vary"),
    "design(vary={3: ...})": (lambda s: platoonlab.design(s, vary={3: (0.5, 8.0)}),
                              "design: vary"),
    "design(vary={k: 3})": (lambda s: platoonlab.design(s, vary={"controller.beta": 3}),
                            "design: vary['controller.beta']"),
    "design(grid='x')": (lambda s: platoonlab.design(s, vary=VARY, grid="x"), "design: grid"),
    "design(min_margin='x')": (lambda s: platoonlab.design(s, vary=VARY, min_margin="x"),
                               "design: min_margin"),
    "design(constraints=None)": (lambda s: platoonlab.design(s, vary=VARY, constraints=None),
                                 "design: constraints"),
    "design(seed=-1)": (lambda s: platoonlab.design(s, vary=VARY, seed=-1), "--seed"),
    "design(seed=2**40)": (lambda s: platoonlab.design(s, vary=VARY, seed=2**40), "--seed"),
    "design(seed=1.5)": (lambda s: platoonlab.design(s, vary=VARY, seed=1.5), "design: seed"),
    "design(scenario=None)": (lambda s: platoonlab.design(None, vary=VARY), "design: scenario"),
    "load_sweep(None)": (lambda s: sweep.load_sweep(None), "load_sweep: path"),
}


@pytest.mark.parametrize("call", sorted(CALLS))
def test_a_wrong_argument_is_the_projects_own_error_naming_it(
        call: str, tiny: platoonlab.Scenario) -> None:
    function, named = CALLS[call]
    with pytest.raises(PlatoonlabInputError) as exc:
        function(tiny)
    assert named in str(exc.value), str(exc.value)
    assert "\n" not in str(exc.value) and len(str(exc.value)) < 400


def test_argument_errors_are_also_type_errors() -> None:
    with pytest.raises(TypeError):
        platoonlab.simulate(None)
    assert issubclass(ArgumentError, PlatoonlabInputError)


def test_certify_scenario_takes_what_simulate_takes(tmp_path: Path) -> None:
    path = tmp_path / "t.toml"
    path.write_text(SCENARIO)
    cert = certify_scenario(path)  # a path, loaded as simulate loads it
    assert cert.exact_margin == certify_scenario(platoonlab.load_scenario(path)).exact_margin
    with pytest.raises(ScenarioError, match="nosuch"):
        certify_scenario("nosuch")


def test_replace_takes_numpy_numbers(tiny: platoonlab.Scenario) -> None:
    assert tiny.replace(duration=np.int64(5)).duration == 5.0
    assert tiny.replace(seed=np.int32(3)).seed == 3
    assert tiny.replace(**{"controller.beta": np.float64(2.5)}).controller.beta == 2.5
    positions = tiny.replace(**{"followers.positions": np.array([60.0, 40.0])})
    assert positions.followers.positions == (60.0, 40.0)
    assert tiny.replace(spacing_gap=np.float32(25.0)).spacing_gap == 25.0
    with pytest.raises(ScenarioError, match="duration"):
        tiny.replace(duration=np.float64(-1.0))


def test_replace_takes_a_table_as_a_mapping_and_refuses_other_types(
        tiny: platoonlab.Scenario) -> None:
    acc = tiny.replace(controller={"kind": "acc", "time_headway": 1.2})
    assert acc.controller.kind == "acc" and acc.controller.time_headway == 1.2  # type: ignore[union-attr]
    with pytest.raises(ScenarioError, match="controller.kind") as exc:
        tiny.replace(controller={"kind": "nosuch"})
    assert "attribute" not in str(exc.value)
    with pytest.raises(ScenarioError) as typed:
        tiny.replace(controller=3)
    assert typed.value.key == "controller" and "ControllerSpec" in typed.value.reason
    assert "attribute" not in str(typed.value)


def test_certify_refuses_criteria_a_classic_law_would_ignore(
        tiny: platoonlab.Scenario) -> None:
    acc = tiny.replace(controller={"kind": "acc"})
    with pytest.raises(ArgumentError, match="certify: criteria"):
        certify(acc, criteria=["wirtinger"])


def test_design_write_replaces_only_its_own_files_and_checks_first(tmp_path: Path) -> None:
    """``DesignResult.write``: a user's ``scenario.toml`` in the directory is refused before
    anything is written; a bad ``plot_format`` too; a rewrite of its own files is fine."""
    result = platoonlab.design("paper-constant", VARY, grid=5)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "scenario.toml").write_text("# my own scenario\n")
    with pytest.raises(ArgumentError, match=r"DesignResult.write: out_dir: .*scenario.toml "
                                            "exists and was not written by platoonlab"):
        result.write(mine)
    assert sorted(p.name for p in mine.iterdir()) == ["scenario.toml"]
    for bad, argument in (({"plot_format": "jpg"}, "plot_format"),
                          ({"titles": "yes"}, "titles")):
        with pytest.raises(ArgumentError, match=f"DesignResult.write: {argument}"):
            result.write(tmp_path / "new", **bad)
        assert not (tmp_path / "new").exists()
    for bad in (None, 1):
        with pytest.raises(ArgumentError, match="DesignResult.write: out_dir"):
            result.write(bad)  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match="is not a directory"):
        result.write(mine / "scenario.toml")
    first = result.write(tmp_path / "ours")
    again = result.write(tmp_path / "ours")  # its own files, unchanged: replaced
    assert first == again and all(p.is_file() for p in again)


def test_exporters_refuse_a_directory_name_and_write_through_a_link(tmp_path: Path) -> None:
    result = platoonlab.simulate(platoonlab.load_scenario("paper-constant").replace(duration=1.0))
    with pytest.raises(ArgumentError, match="ends with a separator"):
        result.to_csv(f"{tmp_path / 'newdir'}/")
    assert not (tmp_path / "newdir").exists()
    target = tmp_path / "real.csv"
    target.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    assert result.to_csv(link) == target
    assert link.is_symlink() and target.read_text().startswith("time,vehicle")


def test_a_history_of_complex_numbers_is_refused() -> None:
    sc = platoonlab.load_scenario("paper-constant").replace(duration=1.0)
    n = sc.n_followers + 1
    with pytest.raises(ArgumentError, match="simulate: history: .*complex"):
        platoonlab.simulate(sc, history=lambda th: (np.zeros(n) + 1j, np.zeros(n), np.zeros(n)))


def test_design_checks_its_time_limit_before_the_search(monkeypatch: pytest.MonkeyPatch) -> None:
    from platoonlab.design import _design

    def no_search(*_args: Any) -> None:
        raise AssertionError("the search ran before time_limit was checked")

    monkeypatch.setattr(_design, "search", no_search)
    for bad in (0, -1.0, "x", float("nan")):
        with pytest.raises(ArgumentError, match="design: time_limit"):
            platoonlab.design("paper-constant", VARY, time_limit=bad)


H3 = np.array([[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [0.0, -1.0, 1.0]])


@pytest.mark.parametrize("call, function, argument", [
    (lambda s: s.platoon_margin(np.full((3, 3), np.nan), 1, 1, 1.5), "platoon_margin", "H"),
    (lambda s: s.platoon_margin(H3, np.nan, 1, 1.5), "platoon_margin", "kx"),
    (lambda s: s.platoon_margin(H3 + 1j, 1, 1, 1.5), "platoon_margin", "H"),
    (lambda s: s.platoon_margin("abc", 1, 1, 1.5), "platoon_margin", "H"),
    (lambda s: s.mode_delay_margins([]), "mode_delay_margins", "eigenvalues"),
    (lambda s: s.mode_delay_margins([np.nan]), "mode_delay_margins", "eigenvalues"),
    (lambda s: s.h_eigenvalues(H3, decimals="x"), "h_eigenvalues", "decimals"),
    (lambda s: s.string_gain("predecessor", [1.0], -1), "string_gain", "tau"),
    (lambda s: s.string_gain("predecessor", [1.0], np.nan), "string_gain", "tau"),
    (lambda s: s.string_gain("predecessor", [np.nan], 0.1), "string_gain", "omega"),
    (lambda s: s.spectral_abscissa(H3, 1, 1, 1.5, np.nan), "spectral_abscissa", "tau"),
    (lambda s: s.rightmost_roots(np.eye(2), np.eye(3), 0.1), "rightmost_roots", "A1"),
    (lambda s: s.rightmost_roots(np.eye(2), np.eye(2), 0.1, n_nodes=10**9),
     "rightmost_roots", "n_nodes"),
    (lambda s: s.closed_form_eigenvalues("predecessor", 10**12), "closed_form_eigenvalues",
     "n"),
    (lambda s: s.closed_form_eigenvalues("predecessor", 2.5), "closed_form_eigenvalues", "n"),
    (lambda s: s.certify_platoon(None), "certify_platoon", "topology"),
    (lambda s: s.certify_platoon(H3, tau=np.nan), "certify_platoon", "tau"),
    (lambda s: s.string_stability(None, 0.1), "string_stability", "topology"),
])
def test_the_stability_functions_refuse_bad_arguments_naming_them(
        call: Any, function: str, argument: str) -> None:
    """Each was a LinAlgError, a MemoryError, a hang, or a number computed from garbage."""
    from platoonlab import stability

    with pytest.raises(ArgumentError, match=f"{function}: {argument}"):
        call(stability)


def test_plot_methods_check_their_options(tiny: platoonlab.Scenario) -> None:
    result = platoonlab.simulate(tiny)
    for options, argument in (({"title": 5}, "title"), ({"foo": 1}, "foo")):
        with pytest.raises(ArgumentError, match=f"SimulationResult.plot: {argument}"):
            result.plot(**options)
    with pytest.raises(ArgumentError, match="SimulationResult.plot: ax"):
        result.plot("gap", ax="x")
    design = platoonlab.design("paper-constant", VARY, grid=5)
    for options, argument in (({"marks": "x"}, "marks"), ({"marks": {"a": "b"}}, "marks"),
                              ({"title": 5}, "title")):
        with pytest.raises(ArgumentError, match=f"DesignResult.plot: {argument}"):
            design.plot(**options)


@pytest.mark.parametrize("call", [
    lambda states: platoonlab.stability.spectral_abscissa(
        platoonlab.topology.build("complete", 3).H, 1.0, 1.0, 1.5, 0.1, states=states),
    lambda states: platoonlab.stability.string_stability(
        platoonlab.topology.build("predecessor", 3), 0.1, 1.0, 1.0, 1.5, states=states),
    lambda states: platoonlab.stability.string_gain("predecessor", [1.0], 0.1, states=states),
])
@pytest.mark.parametrize("states", ["ALL", "foo", 1])
def test_an_unknown_states_mode_is_refused_not_read_as_received(call, states) -> None:  # type: ignore[no-untyped-def]
    # before, any string but "all" silently computed the received-states mode
    with pytest.raises(ArgumentError, match=r": states: must be one of all, received"):
        call(states)
