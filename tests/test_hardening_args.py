"""Bad arguments of certify, sweep.run and the certify/compare command lines: one
ArgumentError (or one stderr line, exit 2) naming the function or option, before any work."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

import platoonlab
from platoonlab import sweep
from platoonlab.cli import main
from platoonlab.compare import compare_controllers
from platoonlab.errors import ArgumentError, PlatoonlabInputError
from platoonlab.stability import certify, certify_scenario


@pytest.fixture(scope="module")
def scenario() -> platoonlab.Scenario:
    return platoonlab.load_scenario("paper-constant")


BAD_CERTIFY_OPTIONS = [
    ("r", "x", "must be a number"),
    ("r", math.inf, "must be finite"),
    ("r", 1.0, "must be > 1"),
    ("r", 0.5, "must be > 1"),
    ("time_limit", "x", "must be a number"),
    ("time_limit", 0, "must be > 0"),
    ("time_limit", -1, "must be > 0"),
    ("time_limit", math.nan, "must be finite"),
    ("criteria", 5, "must be a list"),
    ("criteria", "jensen", "give a list, e.g. ['jensen']"),
    ("criteria", ["nosuch"], "unknown name 'nosuch'"),
    ("criteria", ["jensen", "jensen"], "given twice"),
    ("stages", 5, "must be a list"),
    ("stages", "margin", "give a list, e.g. ['exact']"),
    ("stages", [], "at least one"),
    ("stages", ["exact", "exact"], "given twice"),
    ("failure_modes", -1, "must be >= 0"),
    ("failure_modes", 1.5, "must be an integer"),
    ("failure_modes", "x", "must be an integer"),
    ("failure_modes", 10**20, "must be <= 32"),
    ("criterion", "nosuch", "must be one of"),
    ("criterion", "", "must be one of"),
    ("criterion", None, "must be one of"),
    ("criterion", 5, "must be one of"),
    ("run", 5, "must be a SimulationResult"),
    ("switching", "x", "must be True or False"),
    ("switching", 1, "must be True or False"),
]


@pytest.mark.parametrize(("argument", "value", "reason"), BAD_CERTIFY_OPTIONS)
def test_certify_refuses_a_bad_option(scenario: platoonlab.Scenario, argument: str,
                                      value: Any, reason: str) -> None:
    with pytest.raises(ArgumentError, match=f"^certify: {argument}: ") as info:
        certify(scenario, **{argument: value})
    assert reason in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(("argument", "value", "reason"), BAD_CERTIFY_OPTIONS)
def test_certify_scenario_refuses_a_bad_option(scenario: platoonlab.Scenario, argument: str,
                                               value: Any, reason: str) -> None:
    with pytest.raises(ArgumentError, match=f"^certify_scenario: {argument}: ") as info:
        certify_scenario(scenario, **{argument: value})
    assert reason in str(info.value)


def test_certify_refuses_an_unknown_option(scenario: platoonlab.Scenario) -> None:
    with pytest.raises(ArgumentError, match="^certify: nosuch: unknown option"):
        certify(scenario, nosuch=1)


def test_certify_checks_a_classic_law_options_too() -> None:
    acc = platoonlab.load_scenario("paper-constant").replace(**{"controller.kind": "acc"})
    with pytest.raises(ArgumentError, match="^certify: time_limit: must be > 0"):
        certify(acc, time_limit=-1)


def test_certify_takes_an_empty_criteria_list_and_an_infinite_time_limit(
        scenario: platoonlab.Scenario) -> None:
    cert = certify(scenario, criteria=[], stages=["exact"], time_limit=math.inf)
    assert cert.criteria == () and cert.exact_margin > 0


def test_sweep_run_refuses_bad_arguments(tmp_path: Path) -> None:
    spec = tmp_path / "nosuch.toml"  # never read: the arguments are refused first
    cases: list[tuple[dict[str, Any], str]] = [
        ({"out_dir": None}, "out_dir: must be a file name or path"),
        ({"out_dir": 5}, "out_dir: must be a file name or path"),
        ({"out_dir": ""}, "out_dir: must be a directory name"),
        ({"scheduler": 5}, "scheduler: must be the address"),
        ({"scheduler": ""}, "scheduler: must be the address"),
        ({"resume": "yes"}, "resume: must be True or False"),
        ({"progress": "x"}, "progress: must be True or False"),
    ]
    for kwargs, reason in cases:
        options = {"out_dir": tmp_path / "out", **kwargs}
        with pytest.raises(ArgumentError, match=f"^sweep.run: {reason}"):
            sweep.run(spec, **options)
        with pytest.raises(ArgumentError, match=f"^sweep.run_with_summary: {reason}"):
            sweep.run_with_summary(spec, **options)
    assert not (tmp_path / "out").exists()


def _refused(capsys: pytest.CaptureFixture[str], argv: list[str], *words: str) -> None:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse refuses an option's value by exiting
        code = exc.code  # type: ignore[assignment]
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert all(word in err for word in words), err


@pytest.mark.parametrize("value", ["exact,exact", "exact,,string", ",", "", "exact, lmi,exact"])
def test_cli_certify_refuses_repeated_or_empty_criteria(
        capsys: pytest.CaptureFixture[str], value: str) -> None:
    _refused(capsys, ["certify", "paper-constant", "--criteria", value], "--criteria",
             repr(value))


def test_cli_certify_strips_spaces_around_a_criteria_item(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["-q", "certify", "paper-constant", "--criteria", " exact", "--json"]) == 0
    assert '"stages"' in capsys.readouterr().out


def test_cli_compare_refuses_a_repeated_with(capsys: pytest.CaptureFixture[str]) -> None:
    _refused(capsys, ["compare", "paper-constant", "--with", "acc", "--with", "acc"],
             "--with", "'acc'", "twice")


def test_compare_controllers_refuses_repeated_or_string_kinds(
        scenario: platoonlab.Scenario) -> None:
    with pytest.raises(PlatoonlabInputError, match="'acc' is given twice"):
        compare_controllers(scenario, ["acc", "ploeg", "acc"])
    with pytest.raises(ArgumentError, match="^compare_controllers: kinds: must be a list"):
        compare_controllers(scenario, "acc")
