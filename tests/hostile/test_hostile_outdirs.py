"""Output directories (issue 26): no command deletes, overwrites or mixes what it did not
write; ``design`` stages and swaps like ``simulate``; each command has its own default;
symbolic links, locks, a full disk and damaged markers give one line."""

from __future__ import annotations

import contextlib
import json
import os
import resource
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from hostile_cli import TWO_FOLLOWERS as SCENARIO
from hostile_cli import assert_refused, run_cli

import platoonlab
from platoonlab._outdir import IN_PLACE_RECORD, RUN_MARKER, claim_output
from platoonlab.cli import main
from platoonlab.cli._main import build_parser
from platoonlab.design import DesignResult

DESIGN = ["--vary", "controller.beta=0.5:8", "--grid", "3"]


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def _siblings(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.glob(f".{out.name}.*"))


@pytest.fixture
def scenario(tmp_path: Path) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    return path


@pytest.fixture(scope="module")
def designed(tmp_path_factory: pytest.TempPathFactory) -> DesignResult:
    """One real design of the tiny scenario (the CLI tests below reuse it)."""
    path = tmp_path_factory.mktemp("design") / "s.toml"
    path.write_text(SCENARIO)
    return platoonlab.design(platoonlab.load_scenario(path),
                             vary={"controller.beta": (0.5, 8.0)}, grid=3)


@pytest.fixture
def fast_design(monkeypatch: pytest.MonkeyPatch, designed: DesignResult) -> list[int]:
    """``platoonlab.design`` returns the design above at once; counts its calls."""
    calls: list[int] = []

    def fake(*args: object, **kwargs: object) -> DesignResult:
        calls.append(1)
        return designed

    monkeypatch.setattr(platoonlab, "design", fake)
    return calls


def _design(scenario: Path, out: Path, capsys: pytest.CaptureFixture[str],
            *extra: str) -> tuple[int, list[str]]:
    return run_cli(["design", str(scenario), *DESIGN, "--out", str(out), *extra], capsys)


# --- design stages and swaps -------------------------------------------------------------

def test_design_refuses_a_foreign_directory_before_any_work(
        scenario: Path, tmp_path: Path, fast_design: list[int],
        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "certificate.json").write_text("my own certificate")
    try:
        code = main(["design", str(scenario), *DESIGN, "--out", str(out)])
    except SystemExit as exc:  # pragma: no cover - argparse
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    assert_refused(code, captured.err.splitlines(), [str(out), "did not write"], None)
    assert captured.out == ""  # nothing printed before the refusal
    assert fast_design == [] and _tree(out) == {"certificate.json": b"my own certificate"}
    assert _siblings(out) == []
    # a directory holding the design's own input scenario is a foreign one too
    (out / "certificate.json").unlink()
    (out / "scenario.toml").write_text(SCENARIO)
    code, lines = run_cli(["design", str(out / "scenario.toml"), *DESIGN, "--out", str(out)],
                          capsys)
    assert_refused(code, lines, [str(out), "scenario.toml"], None)
    assert _tree(out) == {"scenario.toml": SCENARIO.encode()} and fast_design == []


def test_design_out_that_cannot_be_written_is_refused_before_printing(
        scenario: Path, tmp_path: Path, fast_design: list[int],
        capsys: pytest.CaptureFixture[str]) -> None:
    for out in (scenario, scenario / "sub"):  # a file; a directory under a file
        code = main(["design", str(scenario), *DESIGN, "--out", str(out)])
        captured = capsys.readouterr()
        assert_refused(code, captured.err.splitlines(), [str(out), "--out"], None)
        assert captured.out == "" and fast_design == []
    assert scenario.read_text() == SCENARIO


def test_design_rerun_in_another_plot_format_leaves_no_stale_figure(
        scenario: Path, tmp_path: Path, fast_design: list[int],
        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d"
    assert _design(scenario, out, capsys)[0] == 0
    first = set(_tree(out))
    assert first == {"scenario.toml", "certificate.json", "design.json", "objective.png",
                     IN_PLACE_RECORD, RUN_MARKER}  # (the record: DesignResult.write's)
    marker = json.loads((out / RUN_MARKER).read_text())
    assert marker["command"] == "design" and set(marker["files"]) == first - {RUN_MARKER}
    assert _design(scenario, out, capsys, "--plot-format", "svg")[0] == 0
    assert set(_tree(out)) == first - {"objective.png"} | {"objective.svg"}
    assert _siblings(out) == []


def test_an_interrupted_design_leaves_out_as_it_was(
        scenario: Path, tmp_path: Path, fast_design: list[int],
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d"
    assert _design(scenario, out, capsys)[0] == 0
    before = _tree(out)
    real = DesignResult.write

    def interrupted(self: DesignResult, where: Path, plot_format: str = "png",
                    titles: bool = False) -> list[Path]:
        (Path(where) / "scenario.toml").write_text("half")
        raise KeyboardInterrupt

    monkeypatch.setattr(DesignResult, "write", interrupted)
    code, lines = _design(scenario, out, capsys)
    assert code == 130 and lines[-1].startswith("platoonlab: interrupted; --out is unchanged")
    assert _tree(out) == before and _siblings(out) == []
    monkeypatch.setattr(DesignResult, "write", real)


KILLED_DESIGN = """
import os, signal, sys
from pathlib import Path
import platoonlab
from platoonlab.cli import main

class Killed:  # the design's result, whose writing is cut by SIGKILL half-way
    def write(self, where, plot_format="png", titles=False):
        (Path(where) / "certificate.json").write_text("half")
        (Path(where) / ".design.json.0123.part").write_text("half")
        os.kill(os.getpid(), signal.SIGKILL)

platoonlab.design = lambda *args, **kwargs: Killed()
sys.exit(main(sys.argv[1:]))
"""


def test_a_killed_design_leaves_no_partial_directory(
        scenario: Path, tmp_path: Path, fast_design: list[int],
        capsys: pytest.CaptureFixture[str]) -> None:
    """SIGKILL while the design is written: --out does not appear; the hidden staging
    directory and lock file the killed process left are removed by the next run."""
    out = tmp_path / "d"
    proc = subprocess.run([sys.executable, "-c", KILLED_DESIGN, "design", str(scenario),
                           *DESIGN, "--out", str(out), "-q"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert not out.exists()
    left = _siblings(out)  # the staging directory and the (released) lock file
    assert len(left) == 2 and left[0] == ".d.lock" and left[1].startswith(".d.staging-"), left
    assert run_cli(["design", str(scenario), *DESIGN, "--out", str(out), "-q"], capsys)[0] == 0
    assert _siblings(out) == [] and json.loads((out / "certificate.json").read_text())


# --- ownership: only what the marker lists ------------------------------------------------

def test_simulate_deletes_only_the_files_its_marker_lists(
        scenario: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("{}")  # a name of simulate's, but no marker
    (out / "thesis.tex").write_text("precious")
    code, lines = run_cli(["simulate", str(scenario), "--out", str(out)], capsys)
    assert_refused(code, lines, [str(out), RUN_MARKER], None)
    assert _tree(out) == {"summary.json": b"{}", "thesis.tex": b"precious"}

    fresh = tmp_path / "fresh"
    assert run_cli(["simulate", str(scenario), "--out", str(fresh)], capsys)[0] == 0
    (fresh / "thesis.tex").write_text("precious")  # added after the run
    (fresh / "notes").mkdir()
    code, lines = run_cli(["simulate", str(scenario), "--out", str(fresh)], capsys)
    assert_refused(code, lines, [str(fresh), "thesis.tex", "did not write"], None)
    assert (fresh / "thesis.tex").read_text() == "precious" and (fresh / "notes").is_dir()
    marker = json.loads((fresh / RUN_MARKER).read_text())
    assert set(marker["files"]) == {"summary.json", "trajectories.csv"}


def test_a_file_put_into_out_during_the_run_is_kept(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    out = tmp_path / "out"
    for note in ("first", "second"):
        with claim_output(out, "simulate") as claimed, claimed.staged() as stage:
            (stage / "summary.json").write_text(note)
            if note == "second":
                (out / "thesis.tex").write_text("precious")  # after the check, mid-run
    assert (out / "summary.json").read_text() == "second" and not (out / "thesis.tex").exists()
    [old] = [p for p in _siblings(out) if p.startswith(".out.old-")]
    assert _tree(tmp_path / old) == {"thesis.tex": b"precious"}
    assert "thesis.tex" in caplog.text and old in caplog.text


@pytest.mark.parametrize("listed", [["../thesis.tex"], ["/etc/passwd"], "summary.json", None])
def test_a_marker_listing_files_outside_its_directory_owns_nothing(
        listed: object, scenario: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "thesis.tex").write_text("precious")
    (out / "summary.json").write_text("{}")
    (out / RUN_MARKER).write_text(json.dumps({"command": "simulate", "files": listed}))
    code, lines = run_cli(["simulate", str(scenario), "--out", str(out)], capsys)
    assert_refused(code, lines, [str(out)], None)
    assert (tmp_path / "thesis.tex").read_text() == "precious"
    assert (out / "summary.json").read_text() == "{}"


def test_a_deeply_nested_run_marker_is_one_line(scenario: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / RUN_MARKER).write_text("[" * 100_000 + "]" * 100_000)
    code, lines = run_cli(["simulate", str(scenario), "--out", str(out)], capsys)
    assert_refused(code, lines, [str(out), "damaged run marker"], None)


def test_each_command_has_its_own_default_out() -> None:
    parser = build_parser()
    defaults = {}
    for command in ("simulate", "sweep", "sumo", "reproduce"):
        argv = [command] + ([] if command == "reproduce" else ["x"])
        defaults[command] = Path(parser.parse_args(argv).out)
    assert len(set(defaults.values())) == 4, defaults
    for a in defaults.values():  # none inside another: replacing one never touches another
        for b in defaults.values():
            assert a == b or a not in b.parents, (a, b)


def test_simulate_with_its_default_never_touches_a_sweep(
        scenario: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    sweep = tmp_path / "results" / "sweep"
    sweep.mkdir(parents=True)
    (sweep / "manifest.json").write_text('{"digest": "abc"}')
    for _ in range(2):
        assert run_cli(["simulate", str(scenario)], capsys)[0] == 0
    assert (sweep / "manifest.json").read_text() == '{"digest": "abc"}'
    # a simulate --out holding the sweep is refused, not replaced
    code, lines = run_cli(["simulate", str(scenario), "--out", "results"], capsys)
    assert_refused(code, lines, ["results", "--out"], None)
    assert (sweep / "manifest.json").is_file()


def test_sumo_never_replaces_a_simulate_output(scenario: Path, tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    import platoonlab.sumo._run as sumo_run

    out = tmp_path / "out"
    assert run_cli(["simulate", str(scenario), "--out", str(out)], capsys)[0] == 0
    before = _tree(out)

    def no_run(*args: object, **kwargs: object) -> None:
        raise AssertionError("sumo ran before --out was checked")

    monkeypatch.setattr(sumo_run, "run_sumo", no_run)
    code, lines = run_cli(["sumo", str(scenario), "--out", str(out)], capsys)
    assert_refused(code, lines, [str(out), "'platoonlab simulate' output"], None)
    assert _tree(out) == before


# --- symbolic links -----------------------------------------------------------------------

def test_out_a_symlink_to_an_empty_directory_writes_into_its_target(
        scenario: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "store" / "target"
    target.mkdir(parents=True)
    link = tmp_path / "link"
    link.symlink_to(target, target_is_directory=True)
    for _ in range(2):  # the second run replaces the first through the link
        assert run_cli(["simulate", str(scenario), "--out", str(link)], capsys)[0] == 0
        assert link.is_symlink() and os.readlink(link) == str(target)
        assert {"summary.json", "trajectories.csv", RUN_MARKER} == set(_tree(target))
        assert _siblings(link) == [] and _siblings(target) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "s.toml", "store"]


def test_out_a_dangling_link_or_the_current_directory_is_refused(
        scenario: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    link = tmp_path / "dangling"
    link.symlink_to(tmp_path / "nowhere" / "x")
    code, lines = run_cli(["simulate", str(scenario), "--out", str(link)], capsys)
    assert_refused(code, lines, [str(link), "does not exist"], None)
    assert not (tmp_path / "nowhere").exists() and link.is_symlink()
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    for out in (".", ".."):
        code, lines = run_cli(["simulate", str(scenario), "--out", out], capsys)
        assert_refused(code, lines, [f"{out}: --out is the current directory"], None)
    assert list(work.iterdir()) == []


# --- locks --------------------------------------------------------------------------------

HOLD_LOCK = """
import sys, time
from pathlib import Path
from platoonlab._outdir import output_lock, resolve_out
with output_lock(resolve_out(sys.argv[1]), "sweep"):
    print("locked", flush=True)
    sys.stdin.readline()
"""


@pytest.fixture
def locked(tmp_path: Path) -> Iterator[tuple[Path, int]]:
    """``tmp_path / "out"`` locked by another process (a running sweep)."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(out)], text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "locked"
    try:
        yield out, proc.pid
    finally:
        assert proc.stdin is not None
        proc.stdin.close()
        proc.wait(timeout=30)


def test_a_second_command_on_a_locked_out_is_refused_at_once(
        locked: tuple[Path, int], scenario: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    out, pid = locked
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'base = "{scenario}"\n[grid]\n"controller.beta" = [2.0]\n')
    for argv in (["sweep", str(sweep), "--out", str(out)],
                 ["simulate", str(scenario), "--out", str(out)]):
        code, lines = run_cli(argv, capsys)
        assert_refused(code, lines, [str(out), "in use by platoonlab sweep", f"pid {pid}"],
                       None)
    assert not out.exists()


def test_the_lock_goes_with_its_holder(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b" / "out"
    with claim_output(out, "simulate") as claimed:
        assert (out.parent / ".out.lock").is_file() and claimed.path == out
    assert not out.parent.exists()  # the parents it created for the lock, removed again


# --- a full disk --------------------------------------------------------------------------

@contextlib.contextmanager
def file_size_limit(limit: int = 3000) -> Iterator[None]:
    """Files of this process may grow to ``limit`` bytes ("File too large" beyond: Python
    ignores SIGXFSZ), as on a full disk."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))


def test_a_full_disk_names_the_file_and_keeps_the_earlier_output(
        scenario: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert run_cli(["simulate", str(scenario), "--out", str(out)], capsys)[0] == 0
    before = _tree(out)
    scenario.write_text(SCENARIO.replace("duration = 1.0", "duration = 2.0"))
    platoonlab.simulate(scenario)  # compiled before the limit
    with file_size_limit():  # -q: the run's note is not the subject
        code, lines = run_cli(["simulate", str(scenario), "--out", str(out), "-q"], capsys)
    line = assert_refused(code, lines, ["cannot write", f"{out}{os.sep}", "File too large",
                                        "earlier output is intact"], None)
    assert ".staging" not in line and ".part" not in line, line
    assert _tree(out) == before and _siblings(out) == []


def test_the_console_spells_what_ascii_cannot_hold(
        scenario: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """stdout in ASCII (``LANG=C`` without UTF-8 mode): "m/s³" is written "m/s^3"."""
    import io

    raw = io.BytesIO()
    stream = io.TextIOWrapper(raw, encoding="ascii", errors="strict")
    monkeypatch.setattr(sys, "stdout", stream)
    code = main(["simulate", str(scenario), "--out", str(tmp_path / "o"), "-q"])
    stream.flush()
    text = raw.getvalue().decode("ascii")
    assert code == 0 and "m/s^3" in text and "||e_i||inf" in text, text
