"""Output directories: what an outside data-safety review lost (thirteenth session).

* a symbolic link (or a user's file) in the place of ``--out``'s lock file was followed and
  its target overwritten with the lock's JSON;
* a file of an earlier output that the user edited was deleted by the next run (the CLI
  replaced by name; the run marker held no digests);
* a Ctrl-C between the two renames of the final swap left ``--out`` absent.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from platoonlab._outdir import RUN_MARKER, claim_output
from platoonlab.cli._main import main

SIMULATE = ["-q", "simulate", "paper-constant"]
TWO_POINTS = ('base = "paper-constant"\n[grid]\n"controller.beta" = [2.0, 3.0]\n'
              '"duration" = [5.0]\n')
"""A sweep of two 5 s points."""


def _interrupt(*_args: object, **_kwargs: object) -> None:
    """A stand-in for a command's work that is interrupted at once."""
    raise KeyboardInterrupt


def _last_line(capsys: pytest.CaptureFixture[str]) -> str:
    return capsys.readouterr().err.strip().splitlines()[-1]


def test_a_symbolic_link_as_the_lock_file_is_not_followed(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("precious user data")
    (tmp_path / ".out.lock").symlink_to(victim)
    assert main([*SIMULATE, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "lock file" in err and "kept" in err and len(err.strip().splitlines()) == 1
    assert victim.read_text() == "precious user data"
    assert (tmp_path / ".out.lock").is_symlink() and not (tmp_path / "out").exists()


def test_a_users_file_as_the_lock_file_is_kept(tmp_path: Path) -> None:
    mine = tmp_path / ".out.lock"
    mine.write_text("my notes")
    assert main([*SIMULATE, "--out", str(tmp_path / "out")]) == 2
    assert mine.read_text() == "my notes"
    fifo = tmp_path / ".other.lock"
    os.mkfifo(fifo)
    assert main([*SIMULATE, "--out", str(tmp_path / "other")]) == 2
    assert fifo.exists()


def test_an_edited_file_of_an_earlier_output_is_not_replaced(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main([*SIMULATE, "--out", str(out)]) in (0, 1)
    edited = (out / "summary.json").read_text() + "\n# my notes\n"
    (out / "summary.json").write_text(edited)
    capsys.readouterr()
    assert main([*SIMULATE, "--out", str(out)]) == 2
    assert "changed since" in capsys.readouterr().err
    assert (out / "summary.json").read_text() == edited
    # unchanged, the earlier output is replaced as before
    other = tmp_path / "other"
    assert main([*SIMULATE, "--out", str(other)]) in (0, 1)
    assert main([*SIMULATE, "--out", str(other)]) in (0, 1)
    assert (other / RUN_MARKER).is_file()


@pytest.mark.usefixtures("sigint_default_in_children")  # and here: `make test &` ignores it
def test_an_interrupt_during_the_final_swap_leaves_a_complete_output(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A SIGINT sent between the two renames is held until both are done: ``--out`` is then
    the new complete output (before, it was absent and the old one hidden beside it)."""
    import platoonlab._outdir as outdir

    out = tmp_path / "out"
    with claim_output(out, "simulate") as output, output.staged() as stage:
        (stage / "a.txt").write_text("old")
    renames = []
    real_rename = os.rename

    def rename(src: str | Path, dst: str | Path) -> None:
        real_rename(src, dst)
        renames.append(dst)
        if len(renames) == 1:
            signal.raise_signal(signal.SIGINT)  # between the two renames

    monkeypatch.setattr(outdir.os, "rename", rename)
    with pytest.raises(KeyboardInterrupt):
        with claim_output(out, "simulate") as output, output.staged() as stage:
            (stage / "a.txt").write_text("new")
    assert len(renames) == 2
    assert (out / "a.txt").read_text() == "new" and (out / RUN_MARKER).is_file()


def test_a_resumed_reproduce_does_not_reuse_figures_of_another_font() -> None:
    """``reproduce --font serif`` resumed from a sans-serif run's cache kept figures 2–9 in
    sans-serif: the cache key now holds the font settings in force."""
    from platoonlab.plotting import paper_style
    from platoonlab.plotting._style import current_font
    from platoonlab.reproduce._cache import run_key
    from platoonlab.scenarios import load_scenario

    sc = load_scenario("paper-constant")
    keys = {}
    for font in ("sans-serif", "serif"):
        with paper_style(font=font):
            keys[font] = run_key(True, "png", sc, sc, font=current_font())
    assert keys["sans-serif"] != keys["serif"]


def test_a_resume_keeps_a_results_file_it_did_not_write(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(TWO_POINTS)
    out = tmp_path / "out"
    run = ["-q", "sweep", str(sweep), "--out", str(out), "--no-progress"]
    assert main(run) == 0
    assert main([*run, "--resume"]) == 0  # its own results.parquet: replaced
    (out / "results.parquet").write_text("my own data")
    capsys.readouterr()
    assert main([*run, "--resume"]) == 2
    assert "not this sweep's results.parquet" in capsys.readouterr().err
    assert (out / "results.parquet").read_text() == "my own data"


def test_load_grid_refuses_what_is_not_a_sweeps_results_in_one_line(tmp_path: Path) -> None:
    """``load_grid(None)`` was a pathlib TypeError, a non-Parquet file an ArrowInvalid ten
    frames deep, and a part "written by an older platoonlab"."""
    import pandas as pd

    from platoonlab.errors import ArgumentError, PlatoonlabInputError
    from platoonlab.sweep import load_grid

    for bad in (None, 123):
        with pytest.raises(ArgumentError, match="load_grid: path"):
            load_grid(bad)  # type: ignore[arg-type]
    text = tmp_path / "results.parquet"
    text.write_text("not parquet")
    with pytest.raises(PlatoonlabInputError, match="not a readable Parquet file"):
        load_grid(text)
    foreign = tmp_path / "foreign.parquet"
    pd.DataFrame({"a": [1.0]}).to_parquet(foreign)
    with pytest.raises(PlatoonlabInputError, match="not a platoonlab sweep's results"):
        load_grid(foreign)


def test_an_interrupted_first_run_says_out_was_not_written(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """The message said "the earlier output is intact" when there was none."""
    import platoonlab

    monkeypatch.setattr(platoonlab, "simulate", _interrupt)
    out = tmp_path / "new"
    assert main([*SIMULATE, "--out", str(out)]) == 130
    last = _last_line(capsys)
    assert last.startswith("platoonlab: interrupted; --out was not written"), last
    assert not out.exists()


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["sweep", "--help"]])
def test_help_that_cannot_be_written_is_an_error(argv: list[str],
                                                 monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """``platoonlab --help > /dev/full`` exited 0 with nothing written (argparse drops a
    failed write)."""
    import errno
    import io
    import sys

    class Full(io.StringIO):
        def write(self, text: str) -> int:
            raise OSError(errno.ENOSPC, "No space left on device")

    capsys.readouterr()
    monkeypatch.setattr(sys, "stdout", Full())
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert "cannot write to stdout: No space left on device" in capsys.readouterr().err


def test_a_wildcard_in_out_does_not_reach_another_outputs_leftovers(tmp_path: Path) -> None:
    """``--out 'a*'`` globbed ``.a*.*-*-*`` and so matched a dead run's staging directory of
    ``abc``."""
    from platoonlab._outdir import clean_siblings

    dead = tmp_path / ".abc.staging-999999999-0000"  # no process has that pid
    dead.mkdir()
    (dead / "half.csv").write_text("a dead run's")
    clean_siblings(tmp_path / "a*")
    assert dead.exists()
    clean_siblings(tmp_path / "abc")
    assert not dead.exists()


def test_a_sweep_interrupted_before_its_first_point_says_so(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """It said "the finished points are kept" when none had finished."""
    import platoonlab.sweep._run as sweep_run

    monkeypatch.setattr(sweep_run, "simulate_points", _interrupt)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(TWO_POINTS)
    out = tmp_path / "out"
    assert main(["-q", "sweep", str(sweep), "--out", str(out), "--no-progress"]) == 130
    assert _last_line(capsys) == ("platoonlab: interrupted; no point had finished; --resume "
                                  "runs them all")
