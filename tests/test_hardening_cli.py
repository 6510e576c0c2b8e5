"""Hostile input at the command line: non-SDP solvers, a failing stdout, Python warnings, an
absurd wind speed and a tampered ``reproduce`` cache each give one true line, never a
traceback or a wrong result."""

from __future__ import annotations

import argparse
import errno
import importlib.util
import io
import logging
import os
import pickle
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import pytest

from platoonlab.cli import main
from platoonlab.cli._console import StdoutError, warnings_as_lines
from platoonlab.cli._main import _completion_stamp, _stdout_failed
from platoonlab.errors import ArgumentError, PlatoonlabInputError
from platoonlab.reproduce._cache import PART_MODE, StepCache
from platoonlab.reproduce._records import ClaimRow, ReproductionReport
from platoonlab.scenarios import load_scenario
from platoonlab.stability._lmi import SDP_SOLVERS, check_solver

NOT_SDP = ("OSQP", "SCIPY", "HIGHS", "osqp", "GLPK")
"""cvxpy's solvers of no semidefinite program (installed or not), one in lower case."""


def _exit_code(argv: list[str]) -> int:
    """The exit code of the command line (a refused argument exits from argparse)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def _stderr_lines(capsys: pytest.CaptureFixture[str]) -> tuple[str, list[str]]:
    captured = capsys.readouterr()
    return captured.out, captured.err.strip().splitlines()


def _installed_list(line: str) -> set[str]:
    return {name.strip() for name in line.split("SDP solvers installed: ", 1)[1].split(",")}


# --- 1. --solver accepts SDP solvers only ----------------------------------------------


@pytest.mark.parametrize("solver", NOT_SDP)
def test_certify_refuses_a_solver_of_no_sdp(solver: str,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    code = _exit_code(["certify", "paper-varying", "--criteria", "lmi", "--solver", solver])
    out, err = _stderr_lines(capsys)
    assert code == 2 and out == ""
    assert len(err) == 1, err
    assert err[0].startswith(f"platoonlab: error: argument --solver: {solver!r} is not an "
                             "SDP solver of the LMIs (CLARABEL, SCS, MOSEK); SDP solvers "
                             "installed: ")
    assert _installed_list(err[0]) <= set(SDP_SOLVERS)
    assert "CLARABEL" in _installed_list(err[0]) and "Traceback" not in err[0]


def test_design_refuses_a_solver_of_no_sdp(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    code = _exit_code(["design", "paper-constant", "--vary", "controller.beta=1:4", "--solver",
                       "HIGHS", "--out", str(tmp_path / "d")])
    out, err = _stderr_lines(capsys)
    assert code == 2 and out == "" and len(err) == 1
    assert "argument --solver: 'HIGHS' is not an SDP solver" in err[0]
    assert not (tmp_path / "d").exists()


def test_an_unknown_solver_is_named_not_installed(capsys: pytest.CaptureFixture[str]) -> None:
    assert _exit_code(["certify", "paper-constant", "--solver", "NOSUCH"]) == 2
    _out, err = _stderr_lines(capsys)
    assert len(err) == 1 and err[0].startswith(
        "platoonlab: error: argument --solver: 'NOSUCH' is not installed (no solver has that "
        "name); SDP solvers installed: ")
    assert _installed_list(err[0]) <= set(SDP_SOLVERS)


@pytest.mark.skipif(importlib.util.find_spec("mosek") is not None, reason="MOSEK installed")
def test_a_missing_sdp_solver_is_named_not_installed(capsys: pytest.CaptureFixture[str]) -> None:
    assert _exit_code(["certify", "paper-constant", "--solver", "MOSEK"]) == 2
    _out, err = _stderr_lines(capsys)
    assert len(err) == 1 and "argument --solver: 'MOSEK' is not installed; SDP solvers " \
                              "installed: " in err[0]


def test_the_api_refuses_a_solver_of_no_sdp() -> None:
    from platoonlab import design
    from platoonlab.design import parse_vary
    from platoonlab.stability import certify, certify_scenario

    scenario = load_scenario("paper-varying")
    with pytest.raises(ArgumentError, match=r"^certify: solver: 'OSQP' is not an SDP solver"):
        certify(scenario, solver="OSQP")
    with pytest.raises(ArgumentError, match=r"^certify_scenario: solver: 'SCIPY' is not an"):
        certify_scenario(scenario, solver="SCIPY")
    with pytest.raises(PlatoonlabInputError, match=r"^--solver: 'OSQP' is not an SDP solver"):
        design(scenario, vary=[parse_vary("controller.beta=1:4")], solver="OSQP")


def test_sdp_solvers_are_accepted_in_any_case() -> None:
    assert check_solver("clarabel") == "CLARABEL"
    assert check_solver("scs") == "SCS"


def test_clarabel_is_checked_without_importing_cvxpy() -> None:
    code = ("import sys; from platoonlab.stability._lmi import check_solver; "
            "assert check_solver('CLARABEL') == 'CLARABEL'; assert 'cvxpy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


# --- 2. a failing stdout is told apart and the message is true ------------------------


class _BrokenPipe(io.StringIO):
    def write(self, text: str) -> int:
        raise BrokenPipeError(errno.EPIPE, "Broken pipe")


def test_stdout_failing_after_the_output_is_written_says_it_is_complete(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "new"
    monkeypatch.setattr(sys, "stdout", _BrokenPipe())
    code = main(["-q", "simulate", "paper-constant", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err == [f"platoonlab: error: cannot write to stdout: Broken pipe; the output in "
                   f"{out} is complete"]
    assert (out / "summary.json").is_file() and (out / "trajectories.csv").is_file()


def test_stdout_failing_without_out_says_only_that(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "stdout", _BrokenPipe())
    code = main(["-q", "certify", "paper-constant", "--criteria", "exact"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err == ["platoonlab: error: cannot write to stdout: Broken pipe"]


def test_stdout_failing_before_the_output_is_replaced_says_it_is_unchanged(
        tmp_path: Path) -> None:
    out = tmp_path / "old"
    out.mkdir()
    (out / ".platoonlab-run.json").write_text("{}")
    args = argparse.Namespace(command="simulate", out=str(out))
    before = _completion_stamp(args)
    assert before is not None
    message = _stdout_failed(args, StdoutError(errno.EPIPE, "Broken pipe"), before)
    assert message == ("cannot write to stdout: Broken pipe; --out is unchanged: the earlier "
                       "output is intact")


def test_a_full_stdout_in_a_real_process_is_one_line(tmp_path: Path) -> None:
    out = tmp_path / "full"
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "platoonlab.cli", "-q", "simulate",
                               "paper-constant", "--out", str(out)], stdout=full,
                              stderr=subprocess.PIPE, text=True, timeout=300)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"platoonlab: error: cannot write to stdout: No space left on device; the output in "
        f"{out} is complete"]
    assert (out / "summary.json").is_file()


# --- 3. warnings are one line each, each message once --------------------------------


def test_a_sweep_shows_its_warning_once_on_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sweep = tmp_path / "count.toml"
    sweep.write_text('base = "paper-constant"\n[grid]\n"followers.count" = [2, 3]\n')
    code = main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--no-progress"])
    _out, err = _stderr_lines(capsys)
    assert code == 0
    warned = [line for line in err if line.startswith("platoonlab: warning: ")]
    assert warned == ["platoonlab: warning: a new followers.count reset what had no common "
                      "value: positions (now the slots behind the leader); give them anew to "
                      "keep them"]
    assert not any(".py:" in line or "check_run(" in line for line in err)


def test_design_shows_a_warning_on_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["design", "paper-constant", "--vary", "followers.count=1:4"])
    _out, err = _stderr_lines(capsys)
    assert code == 2
    assert sum(line.startswith("platoonlab: warning: a new followers.count") for line in err) == 1
    assert err[-1].startswith("platoonlab: error: --vary: followers.count:")
    assert not any("Warning:" in line or ".py:" in line for line in err)


def test_every_warning_is_one_line_and_each_message_once(
        caplog: pytest.LogCaptureFixture) -> None:
    log = logging.getLogger("platoonlab.test_hardening_cli")
    with caplog.at_level(logging.WARNING, logger=log.name), warnings_as_lines(log):
        for _point in range(3):
            warnings.warn("the same for every point", UserWarning, stacklevel=1)
            with warnings.catch_warnings():  # a filter change resets Python's own "once"
                warnings.simplefilter("default")
                warnings.warn("the same for every point", UserWarning, stacklevel=1)
        warnings.warn(RuntimeWarning("overflow encountered\nin multiply"), stacklevel=1)
    assert [r.getMessage() for r in caplog.records] == [
        "warning: the same for every point", "warning: overflow encountered in multiply"]


@pytest.mark.parametrize("wind", ["1e300", "-1e300", "121.0"])
def test_an_absurd_wind_speed_is_refused_naming_the_key(
        wind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = tmp_path / "wind.toml"
    scenario.write_text(f'base = "paper-constant"\n[vehicle]\nwind_speed = {wind}\n')
    code = main(["simulate", str(scenario), "--out", str(tmp_path / "out")])
    out, err = _stderr_lines(capsys)
    assert code == 2 and out == "" and len(err) == 1
    assert err[0].startswith(f"platoonlab: error: {scenario}: vehicle.wind_speed: must be ")
    assert not (tmp_path / "out").exists()


def test_a_strong_real_wind_is_accepted() -> None:
    from platoonlab.scenarios import from_mapping

    data = load_scenario("paper-constant").to_dict()
    data["vehicle"]["wind_speed"] = -113.0  # the strongest gust measured
    assert from_mapping(data).vehicle.wind_speed == -113.0


# --- 4. a tampered reproduce cache is a cache miss -----------------------------------


class _RunsCode:
    """A pickle that makes a directory when loaded (a planted file running code)."""

    def __init__(self, made: Path) -> None:
        self.made = made

    def __reduce__(self) -> tuple[Any, ...]:
        return os.mkdir, (str(self.made),)


ROW = ClaimRow("§5.1", "converges", "yes", "yes", True)


def _state(out_dir: Path) -> dict[str, Any]:
    return {"rep": ReproductionReport(out_dir=out_dir, quick=True), "runs": {}, "certs": []}


def _stored_cache(tmp_path: Path) -> tuple[StepCache, Path]:
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    cache = StepCache(tmp_path / "cache", out_dir, "key")
    state = _state(out_dir)
    state["rep"].rows.append(ROW)
    cache.store(0, state)
    return StepCache(tmp_path / "cache", out_dir, "key"), tmp_path / "cache" / "part-00.pickle"


def _plant(path: Path, obj: Any, mode: int = PART_MODE) -> None:
    path.write_bytes(pickle.dumps(obj))
    path.chmod(mode)


def test_a_stored_part_is_restored(tmp_path: Path) -> None:
    cache, part = _stored_cache(tmp_path)
    assert part.stat().st_mode & 0o777 == PART_MODE
    state = _state(tmp_path / "out")
    assert cache.restore(0, state) and state["rep"].rows == [ROW]


@pytest.mark.parametrize(("planted", "why"), [
    (42, "is not a part (it holds an object of type int)"),
    ({"rep": 42, "runs": {}, "certs": [], "files": []}, "holds a malformed report"),
    ({"rep": {name: [42] for name in ("rows", "discrepancies", "figures", "baselines",
                                      "margins", "beyond")},
      "runs": {}, "certs": [], "files": []}, "holds a malformed report"),
    ({"rep": {name: [] for name in ("rows", "discrepancies", "figures", "baselines",
                                    "margins", "beyond")},
      "runs": {"5.1": 42}, "certs": [], "files": []}, "holds malformed runs"),
])
def test_a_planted_part_of_the_wrong_type_is_computed_again(
        planted: Any, why: str, tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    cache, part = _stored_cache(tmp_path)
    _plant(part, planted)
    state = _state(tmp_path / "out")
    with caplog.at_level(logging.INFO, logger="platoonlab.reproduce"):
        assert not cache.restore(0, state)
    assert state["rep"].rows == [] and not cache.valid
    assert [r.getMessage() for r in caplog.records] == [
        f"reproduce: cached part 0 ({part}) {why}; computing it again"]


def test_a_truncated_part_is_computed_again(tmp_path: Path,
                                            caplog: pytest.LogCaptureFixture) -> None:
    cache, part = _stored_cache(tmp_path)
    part.write_bytes(part.read_bytes()[:20])
    with caplog.at_level(logging.INFO, logger="platoonlab.reproduce"):
        assert not cache.restore(0, _state(tmp_path / "out"))
    assert "cannot be loaded (" in caplog.text


@pytest.mark.parametrize("owner", ["writable by others", "another user's"])
def test_a_part_another_user_could_plant_is_not_unpickled(
        owner: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        caplog: pytest.LogCaptureFixture) -> None:
    cache, part = _stored_cache(tmp_path)
    made = tmp_path / "code-ran"
    if owner == "another user's":
        _plant(part, _RunsCode(made))
        monkeypatch.setattr(os, "getuid", lambda: part.stat().st_uid + 1)
    else:
        _plant(part, _RunsCode(made), mode=0o666)
    with caplog.at_level(logging.INFO, logger="platoonlab.reproduce"):
        assert not cache.restore(0, _state(tmp_path / "out"))
    assert not made.exists()
    assert ("is owned by another user" if owner == "another user's"
            else "is writable by other users") in caplog.text
