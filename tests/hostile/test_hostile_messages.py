"""One clear line for every error of issue 26: arguments are checked before any note that
work starts, no traceback for huge grids, seeds, bounds or files with a byte-order mark, and
input that would be silently ignored is refused."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hostile_cli import TWO_FOLLOWERS as SCENARIO
from hostile_cli import assert_refused, run_cli

import platoonlab
from platoonlab.design import _design

BETA = "controller.beta=0.5:8"

DESIGN_CASES: dict[str, tuple[list[str], list[str]]] = {
    "grid 1e9": (["--vary", BETA, "--grid", "1000000000"],
                 ["--grid", "1,000,000,000 grid points", "limit of 20,000"]),
    "grid 2": (["--vary", BETA, "--grid", "2"], ["--grid", "at least 3"]),
    "seed -1": (["--vary", BETA, "--seed", "-1"], ["--seed", "-1"]),
    "seed 2**40": (["--vary", BETA, "--seed", str(2**40)], ["--seed"]),
    "same key twice": (["--vary", BETA, "--vary", "controller.beta=1:2"],
                       ["--vary controller.beta", "given twice"]),
    "eight keys, grid 4": ([f"--vary=controller.{k}=0.5:2" for k in
                            ("beta", "position_gain", "speed_gain")]
                           + [f"--vary=vehicle.{k}=1:2" for k in
                              ("mass", "frontal_area", "drag_coefficient", "air_density",
                               "mechanical_drag")] + ["--grid", "4"],
                           ["--grid", "8 keys", "65,536"]),
    "unknown key": (["--vary", "controller.nosuch=1:2"], ["--vary", "controller.nosuch"]),
    "objective": (["--vary", BETA, "--objective", "nosuch"], ["--objective"]),
    "min margin": (["--vary", BETA, "--min-margin", "-1"], ["--min-margin"]),
    "rate": (["--vary", BETA, "--rate", "2"], ["--rate"]),
    "criterion": (["--vary", BETA, "--criterion", "nosuch"], ["--criterion"]),
    "constraint": (["--vary", BETA, "--constraint", "nosuch>=1"], ["--constraint"]),
    "vary text": (["--vary", "controller.beta=8:1"], ["--vary"]),
}


@pytest.fixture
def scenario(tmp_path: Path) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    return path


@pytest.mark.parametrize("case", sorted(DESIGN_CASES))
def test_design_arguments_are_one_line_before_any_note_or_output(
        case: str, scenario: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv, names = DESIGN_CASES[case]
    out = tmp_path / "out"
    try:
        code = platoonlab.cli.main(["design", str(scenario), *argv, "--out", str(out)])
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    assert captured.out == ""
    assert_refused(code, captured.err.splitlines(), names, out)  # one line: no note first
    assert not out.exists()


def test_eight_keys_get_a_bounded_search() -> None:
    """Without --grid, eight keys get 3 points each (3^8 = 6561 ≤ 20,000): a bound on the
    evaluations is known, and announced, before the search starts."""
    budget = _design._budget(False, None, 8)
    assert budget.grid_points(8) == 3**8 <= _design.MAX_GRID_POINTS
    assert budget.evaluations(8) < 11_000
    with pytest.raises(platoonlab.PlatoonlabInputError, match="too many"):
        _design._budget(False, None, 15)  # 2^15 points already


def test_a_long_design_reports_its_progress_within_its_bound(
        scenario: Path, monkeypatch: pytest.MonkeyPatch,
        caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setattr(_design, "PROGRESS_AFTER", 0.0)
    monkeypatch.setattr(_design, "PROGRESS_EVERY", 0.0)
    with caplog.at_level(logging.INFO, logger="platoonlab.design"):
        result = platoonlab.design(scenario, vary={"controller.beta": (0.5, 8.0)}, grid=3)
    lines = [r.getMessage() for r in caplog.records if r.name == "platoonlab.design"]
    bound = _design._budget(False, 3, 1).evaluations(1)
    assert lines[0].startswith("design of t (2 followers): controller.beta in [0.5, 8]; "
                               f"at most {bound} evaluations")
    assert len(lines) > 10 and f"of at most {bound} evaluations" in lines[-1]
    assert len(result.history) <= bound


RANDOM_CASES = {
    "huge integers": ('"followers.count" = { integers = [2, 100000000000000000000000000000] }',
                      "random.followers.count", "2**53"),
    "float integers": ('"followers.count" = { integers = [2.5, 3] }',
                       "random.followers.count", "whole-number"),
    "uniform(-inf, inf)": ('"delay.value" = { uniform = [-inf, inf] }', "random.delay.value",
                           "finite"),
    "uniform overflowing": ('"delay.value" = { uniform = [-1e308, 1e308] }',
                            "random.delay.value", "finite"),
    "normal(0, inf)": ('"delay.value" = { normal = [0.0, inf] }', "random.delay.value",
                       "finite"),
    "normal(nan, 1)": ('"delay.value" = { normal = [nan, 1.0] }', "random.delay.value",
                       "finite"),
}


@pytest.mark.parametrize("case", sorted(RANDOM_CASES))
def test_random_bounds_that_cannot_be_drawn_are_one_line(
        case: str, scenario: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    line, key, reason = RANDOM_CASES[case]
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "s.toml"\n[random]\nsamples = 4\n{line}\n')
    out = tmp_path / "out"
    code, lines = run_cli(["sweep", str(path), "--out", str(out)], capsys)
    assert_refused(code, lines, [str(path), key, reason], out)


GRID_RANGES = {
    "a step over an overflowing span": ('"delay.value" = { start = -1e12, stop = 1e12, '
                                        'step = 1e-3 }', ['"delay.value".step', "limit"]),
    # it gave the single value start
    "a step running downwards": ('"controller.beta" = { start = 4.0, stop = 1.0, step = 0.5 }',
                                 ['"controller.beta".stop', "must be >= start", "give num"]),
}


@pytest.mark.parametrize("case", sorted(GRID_RANGES))
def test_a_grid_range_that_cannot_be_made_is_one_line(
        case: str, scenario: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text, names = GRID_RANGES[case]
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "s.toml"\n[grid]\n{text}\n')
    out = tmp_path / "out"
    code, lines = run_cli(["sweep", str(path), "--out", str(out)], capsys)
    assert_refused(code, lines, [str(path), *names], out)


def test_a_byte_order_mark_is_accepted(scenario: Path, tmp_path: Path) -> None:
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + SCENARIO.encode())
    assert platoonlab.load_scenario(bom) == platoonlab.load_scenario(scenario)
    sweep = tmp_path / "sweep.toml"
    sweep.write_bytes(b"\xef\xbb\xbf" + b'base = "bom.toml"\n[grid]\n"controller.beta" = [2.0]\n')
    assert platoonlab.sweep.load_sweep(sweep).n_points == 1


CLASSIC_SCHEDULE = """name = "cacc"
duration = 30.0
[followers]
positions = [50.0, 30.0]
[controller]
kind = "{kind}"
[delay]
kind = "constant"
value = 0.05
[[topology.schedule]]
time = 10.0
kind = "predecessor-leader"
"""


@pytest.mark.parametrize("kind", ["acc", "path-cacc", "ploeg", "flatbed"])
def test_a_schedule_a_classic_law_ignores_is_refused(
        kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "s.toml"
    path.write_text(CLASSIC_SCHEDULE.format(kind=kind))
    out = tmp_path / "out"
    code, lines = run_cli(["simulate", str(path), "--out", str(out)], capsys)
    assert_refused(code, lines, [str(path), "topology.schedule", kind, "ignored"], out)


def test_a_schedule_a_classic_law_follows_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(CLASSIC_SCHEDULE.format(kind="plexe-consensus"))
    assert len(platoonlab.load_scenario(path).topology.schedule) == 1


def test_certify_criterion_for_a_classic_law_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "s.toml"
    path.write_text(CLASSIC_SCHEDULE.format(kind="path-cacc").split("[[topology")[0])
    code, lines = run_cli(["certify", str(path), "--criterion", "wirtinger"], capsys)
    assert_refused(code, lines, ["--criterion wirtinger", "path-cacc", str(path)], None)
    assert run_cli(["certify", str(path), "-q"], capsys)[0] == 0  # without it: certified


def test_an_ascii_locale_gets_ascii_text(tmp_path: Path) -> None:
    """A real C locale without Python's UTF-8 mode (stdout in ASCII, surrogateescape)."""
    env = {**os.environ, "LC_ALL": "C", "LANG": "C", "PYTHONUTF8": "0",
           "PYTHONCOERCECLOCALE": "0", "PYTHONIOENCODING": ""}
    proc = subprocess.run([sys.executable, "-m", "platoonlab.cli", "scenarios"],
                          capture_output=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr.decode("ascii", "replace")
    text = proc.stdout.decode("ascii")  # raises if any byte is not ASCII
    assert "constant delay tau = 3e-7 s, beta = 4" in text and "Sec. 5.1" in text


def test_control_characters_quoted_from_a_file_are_escaped_in_the_error_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A key holding ESC, BEL or NUL is named in the error line as escapes: quoted text from a
    file cannot drive the terminal (the line stays one line: CR is not passed through)."""
    path = tmp_path / "esc.toml"
    path.write_text('base = "paper-constant"\n[grid]\n'
                    '"controller.beta\\u001b[31mRED\\r\\u0007\\u0000" = [1.0]\n')
    code, lines = run_cli(["sweep", str(path), "--out", str(tmp_path / "out")], capsys)
    assert_refused(code, lines, [str(path), "\\x1b[31mRED", "\\x07", "\\x00"], tmp_path / "out")
    assert not any(c in lines[0] for c in "\x1b\x07\x00\r")
