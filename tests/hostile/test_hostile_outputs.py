"""What a failed, interrupted or killed run leaves in ``--out``: nothing that looks complete,
never a mix of two runs; stale temporary files are cleaned by the next run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import types
from pathlib import Path

import pandas as pd
import pytest
from hostile_cli import assert_refused, run_cli

import platoonlab
from platoonlab._outdir import RUN_MARKER
from platoonlab.reproduce._cache import StepCache, run_key
from platoonlab.reproduce._records import ClaimRow
from platoonlab.simulation import SimulationResult

SWEEP = """base = "paper-constant"
[grid]
"controller.beta" = [2.0, 4.0]
"duration" = [3.0]
[options]
batch_size = 1
output_step = 0.1
"""

SCENARIO = """name = "t"
duration = 2.0
[followers]
positions = [50.0, 30.0]
[delay]
kind = "constant"
value = 0.05
"""


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def _siblings(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.glob(f".{out.name}.*"))


def _dead_pid() -> int:
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    return int(proc.stdout)


@pytest.fixture
def sweep_file(tmp_path: Path) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP)
    return path


def test_a_failed_start_leaves_nothing_and_a_plain_retry_works(
        sweep_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    code, lines = run_cli(["sweep", str(sweep_file), "--out", str(out), "--scheduler",
                           "tcp://127.0.0.1:1"], capsys)
    assert_refused(code, lines, ["--scheduler"], out)
    assert not out.exists()
    code, _ = run_cli(["sweep", str(sweep_file), "--out", str(out), "--no-progress"], capsys)
    assert code == 0
    assert len(pd.read_parquet(out / "results.parquet")) == 2


def test_resume_cleans_what_a_kill_left_and_refuses_damaged_files(
        sweep_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert run_cli(["sweep", str(sweep_file), "--out", str(out), "--no-progress"], capsys)[0] == 0
    first = pd.read_parquet(out / "results.parquet")
    # what a kill -9 during the final write and during a part's write leaves
    (out / ".results.parquet.0123456789ab.part").write_bytes(b"PAR1 half")
    (out / ".scratch").mkdir(exist_ok=True)
    (out / ".scratch" / ".part-x.parquet.abc.part").write_bytes(b"PAR1")
    code, lines = run_cli(["sweep", str(sweep_file), "--out", str(out)], capsys)
    assert_refused(code, lines, [str(out), "already holds a sweep", "--resume"], None)
    code, _ = run_cli(["sweep", str(sweep_file), "--out", str(out), "--resume",
                       "--no-progress"], capsys)
    assert code == 0
    assert not list(out.glob(".results.parquet.*.part")) and not (out / ".scratch").exists()
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), first)

    part = sorted((out / "parts").glob("part-*.parquet"))[0]
    data = part.read_bytes()
    part.write_bytes(data[: len(data) // 2])  # a truncated part
    code, lines = run_cli(["sweep", str(sweep_file), "--out", str(out), "--resume"], capsys)
    assert_refused(code, lines, [str(part), "Parquet"], None)
    part.write_bytes(data)

    manifest = out / "manifest.json"
    good = manifest.read_bytes()
    for damage, reason in ((b"{not json", "not valid JSON"), (b"[1, 2]", "no digest"),
                           (b"\xff\xfe\x00", "not UTF-8")):
        manifest.write_bytes(damage)
        code, lines = run_cli(["sweep", str(sweep_file), "--out", str(out), "--resume"],
                              capsys)
        assert_refused(code, lines, [str(manifest), reason], None)
    manifest.write_bytes(good)


def _simulate(path: Path, out: Path, capsys: pytest.CaptureFixture[str],
              *extra: str) -> int:
    return run_cli(["simulate", str(path), "--out", str(out), *extra], capsys)[0]


def test_an_interrupted_simulate_leaves_the_previous_output_whole(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    out = tmp_path / "out"
    assert _simulate(path, out, capsys) == 0
    before = _tree(out)
    assert json.loads(before[RUN_MARKER])["command"] == "simulate"
    path.write_text(SCENARIO.replace("duration = 2.0", "duration = 3.0"))

    def interrupted(self: SimulationResult, where: Path) -> None:
        Path(where).write_text("half")
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(SimulationResult, "to_csv", interrupted)
        code, lines = run_cli(["simulate", str(path), "--out", str(out)], capsys)
    assert code == 130 and lines[-1].startswith("platoonlab: interrupted")
    assert _tree(out) == before and _siblings(out) == []
    assert _simulate(path, out, capsys) == 0  # the rerun replaces the whole directory
    assert json.loads((out / "summary.json").read_text())["scenario"]["duration"] == 3.0


def test_stale_staging_of_a_killed_run_is_removed_and_two_runs_never_mix(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    out = tmp_path / "out"
    dead = tmp_path / f".out.staging-{_dead_pid()}-0badc0de"
    dead.mkdir()
    (dead / ".trajectories.csv.0123.part").write_text("half")  # a kill -9 mid-write
    alive = tmp_path / f".out.staging-{os.getpid()}-feedbeef"  # a run still going
    alive.mkdir()
    assert _simulate(path, out, capsys, "--netcdf") == 0
    assert not dead.exists() and alive.exists()
    assert (out / "trajectories.nc").is_file()
    assert _simulate(path, out, capsys) == 0
    assert not (out / "trajectories.nc").exists()  # nothing of the first run is left
    alive.rmdir()


def test_a_directory_of_other_files_is_not_replaced(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    code, lines = run_cli(["simulate", str(path), "--out", str(out)], capsys)
    assert code == 2 and len(lines) == 1 and str(out) in lines[0]
    assert _tree(out) == {"thesis.tex": b"precious"} and _siblings(out) == []
    code, lines = run_cli(["simulate", str(path), "--out", str(path)], capsys)
    assert code == 2 and "not a directory" in lines[0]


def test_an_interrupted_reproduce_keeps_out_and_its_finished_parts(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """The CLI stages reproduce in a fixed directory beside --out, with its cache; an
    interrupt leaves --out as it was, and the next run goes on from the stage."""
    import platoonlab.reproduce as reproduce_pkg

    out = tmp_path / "results"
    calls: list[Path] = []

    def fake(stage: Path, quick: bool, progress: bool, plot_format: str,
             cache_dir: Path, titles: bool = False) -> object:
        stage.mkdir(parents=True, exist_ok=True)
        calls.append(stage)
        done = stage / "part1.txt"
        if not done.exists():
            done.write_text(f"run {len(calls)}")
            raise KeyboardInterrupt
        cache_dir.mkdir(parents=True, exist_ok=True)
        for name in ("report.md", "report.html"):
            (stage / name).write_text(f"report of run {len(calls)}")
        return types.SimpleNamespace(n_agree=1, n_rows=1, discrepancies=[],
                                     headline=lambda: ["the seed's claims: 1 yes"])

    monkeypatch.setattr(reproduce_pkg, "reproduce", fake)
    out.mkdir()
    (out / "report.md").write_text("old report")  # an earlier reproduce's (its marker)
    marker = json.dumps({"command": "reproduce", "version": "0", "files": ["report.md"]})
    (out / RUN_MARKER).write_text(marker)
    code, lines = run_cli(["reproduce", "--out", str(out), "--no-progress"], capsys)
    assert code == 130 and "goes on" in lines[-1]
    assert _tree(out) == {"report.md": b"old report", RUN_MARKER: marker.encode()}
    code, _ = run_cli(["reproduce", "--out", str(out), "--no-progress"], capsys)
    assert code == 0 and calls[0] == calls[1]
    files = _tree(out)
    assert files["part1.txt"] == b"run 1" and files["report.md"] == b"report of run 2"
    assert not (out / ".cache").exists() and _siblings(out) == []


def test_the_reproduce_cache_restores_finished_parts_and_never_mixes_keys(
        tmp_path: Path) -> None:
    sc = platoonlab.load_scenario("paper-constant")
    key = run_key(True, "png", sc, sc)
    assert key != run_key(False, "png", sc, sc) != run_key(True, "png", sc.replace(seed=3), sc)
    out = tmp_path / "stage"
    out.mkdir()
    cache = StepCache(out / ".cache", out, key)
    rep = type("Rep", (), {})()
    for name in ("rows", "discrepancies", "figures", "baselines", "margins", "beyond"):
        setattr(rep, name, [])
    state = {"rep": rep, "runs": {}, "certs": []}
    for k in range(2):
        assert not cache.restore(k, state)
        rep.rows.append(ClaimRow("§5", f"row {k}", "-", "-", None, kind="info"))
        (out / f"fig{k}.png").write_text(str(k))
        cache.store(k, state)
    (out / "fig1.png").unlink()  # part 1's figure is gone: part 1 is computed again

    fresh = {"rep": type("Rep", (), {})(), "runs": {}, "certs": []}
    again = StepCache(out / ".cache", out, key)
    assert again.restore(0, fresh) and [r.claim for r in fresh["rep"].rows] == ["row 0"]
    assert not again.restore(1, fresh)
    other = StepCache(out / ".cache", out, run_key(False, "png", sc, sc))
    assert not other.restore(0, fresh) and sorted(p.name for p in out.iterdir()) == [".cache"]


def test_reproduce_refuses_a_directory_of_a_users_files_and_removes_none(
        tmp_path: Path) -> None:
    """``reproduce(out_dir)`` in Python, and its cache under a new key, touch only the files a
    reproduction writes: a user's thesis and data are refused, never removed."""
    from platoonlab.errors import PlatoonlabInputError
    from platoonlab.reproduce import reproduce

    out = tmp_path / "mine"
    (out / "data").mkdir(parents=True)
    (out / "thesis.tex").write_text("precious")
    (out / "data" / "x.csv").write_text("1")
    before = _tree(out)
    with pytest.raises(PlatoonlabInputError, match="thesis.tex") as err:
        reproduce(out, quick=True, progress=False, cache_dir=tmp_path / "cache")
    assert str(out) in str(err.value) and "data" in str(err.value)
    assert _tree(out) == before and not (tmp_path / "cache").exists()

    stage = tmp_path / "stage"
    stage.mkdir()
    for name in ("fig02.png", "report.md", "notes.txt"):
        (stage / name).write_text(name)
    StepCache(stage / ".cache", stage, "a new key")  # another key: the old run's files go
    assert sorted(p.name for p in stage.iterdir()) == [".cache", "notes.txt"]


def test_a_users_own_scratch_directory_is_neither_taken_nor_removed(
        sweep_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A directory holding only ``.scratch/`` is a sweep's interrupted start only when the
    scratch directory holds nothing but a sweep's cut-off writes."""
    out = tmp_path / "out"
    (out / ".scratch").mkdir(parents=True)
    (out / ".scratch" / "mywork.txt").write_text("mine")
    code, lines = run_cli(["sweep", str(sweep_file), "--out", str(out), "--no-progress"], capsys)
    assert_refused(code, lines, [str(out), "no manifest.json"], None)
    assert _tree(out) == {".scratch/mywork.txt": b"mine"}

    (out / ".scratch" / "mywork.txt").unlink()
    (out / ".scratch" / ".manifest.json.0a1b2c.part").write_text("{")  # a killed start's
    code, _ = run_cli(["sweep", str(sweep_file), "--out", str(out), "--no-progress"], capsys)
    assert code == 0 and not (out / ".scratch").exists()
    assert len(pd.read_parquet(out / "results.parquet")) == 2


def test_reproduce_names_a_file_that_takes_its_staging_name(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    staging = tmp_path / ".rq.reproduce-partial"
    staging.write_text("mine")
    out = tmp_path / "rq"
    code, lines = run_cli(["reproduce", "--out", str(out), "--quick", "--no-progress"], capsys)
    assert_refused(code, lines, [str(staging), "taken by a file", "move it away"], None)
    assert staging.read_text() == "mine" and not out.exists()
