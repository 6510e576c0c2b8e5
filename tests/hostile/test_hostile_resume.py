"""Resuming a sweep never mixes in foreign rows (issue 26): the manifest and every part carry
the sweep's identity; parts and manifests stay small at a million points, and such a sweep
starts at once with progress."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from hostile_cli import assert_refused, run_cli

import platoonlab.sweep._run as sweep_run
import platoonlab.sweep._spec as sweep_spec
from platoonlab.sweep import load_sweep, run_with_summary
from platoonlab.sweep._store import check_out, done_indices
from platoonlab.sweep._units import PART_KEY, SWEEP_KEY

SCENARIO = """name = "t"
duration = 0.5
[followers]
positions = [50.0, 30.0]
[delay]
kind = "constant"
value = 0.05
"""

SWEEP = """base = "s.toml"
[grid]
"controller.beta" = {betas}
[options]
batch_size = {batch}
output_step = {step}
"""


def _sweep(tmp_path: Path, name: str = "sweep.toml", betas: str = "[2.0, 3.0]",
           batch: int = 1, step: float = 0.1) -> Path:
    (tmp_path / "s.toml").write_text(SCENARIO)
    path = tmp_path / name
    path.write_text(SWEEP.format(betas=betas, batch=batch, step=step))
    return path


def _sweep_cli(path: Path, out: Path, capsys: pytest.CaptureFixture[str],
               *extra: str) -> tuple[int, list[str]]:
    return run_cli(["sweep", str(path), "--out", str(out), "--no-progress", *extra], capsys)


def test_resume_refuses_a_part_of_another_sweep_naming_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mine, other = tmp_path / "mine", tmp_path / "other"
    assert _sweep_cli(_sweep(tmp_path), mine, capsys)[0] == 0
    before = pd.read_parquet(mine / "results.parquet")
    # another sweep: the same key, a value of its own (4.5), the same point indices
    assert _sweep_cli(_sweep(tmp_path, "b.toml", "[4.5, 3.0]"), other, capsys)[0] == 0
    foreign = sorted((other / "parts").glob("part-00000000-*"))[0]
    (mine / "parts" / sorted((mine / "parts").iterdir())[0].name).unlink()
    copied = mine / "parts" / foreign.name
    shutil.copy(foreign, copied)
    code, lines = _sweep_cli(_sweep(tmp_path), mine, capsys, "--resume")
    assert_refused(code, lines, [str(copied), "another sweep"], None)
    pd.testing.assert_frame_equal(pd.read_parquet(mine / "results.parquet"), before)

    # a part without any identity (written by hand, or by an older platoonlab)
    copied.unlink()
    plain = mine / "parts" / "part-00000000-00000000-0000beef.parquet"
    before.iloc[:1].to_parquet(plain, index=False)
    code, lines = _sweep_cli(_sweep(tmp_path), mine, capsys, "--resume")
    assert_refused(code, lines, [str(plain), "without this sweep's identity"], None)
    plain.unlink()
    assert _sweep_cli(_sweep(tmp_path), mine, capsys, "--resume")[0] == 0  # reruns point 0
    pd.testing.assert_frame_equal(pd.read_parquet(mine / "results.parquet"), before)


def test_resume_after_changing_output_step_is_refused_and_says_so(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert _sweep_cli(_sweep(tmp_path), out, capsys)[0] == 0
    changed = _sweep(tmp_path, step=0.05)
    code, lines = _sweep_cli(changed, out, capsys, "--resume")
    assert_refused(code, lines, [str(out / "manifest.json"), "different sweep",
                                 "options.output_step", "0.1", "0.05"], None)
    # batch_size does not change a row: resuming with another one is this sweep
    assert _sweep_cli(_sweep(tmp_path, batch=2), out, capsys, "--resume")[0] == 0


def test_a_sweep_writes_only_into_its_own_directory(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "results.parquet").write_text("my own results")
    code, lines = _sweep_cli(_sweep(tmp_path), out, capsys)
    assert_refused(code, lines, [str(out), "no manifest.json"], None)
    assert sorted(p.name for p in out.iterdir()) == ["results.parquet"]


@pytest.mark.parametrize("damage", ["[" * 100_000 + "]" * 100_000, '\ufeff{"digest": 1}'])
def test_a_damaged_manifest_is_one_line(damage: str, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert _sweep_cli(_sweep(tmp_path), out, capsys)[0] == 0
    (out / "manifest.json").write_text(damage)
    code, lines = _sweep_cli(_sweep(tmp_path), out, capsys, "--resume")
    assert_refused(code, lines, [str(out / "manifest.json"), "not a sweep manifest"], None)


MILLION = """base = "s.toml"
[grid]
"controller.beta" = {{ start = 1.0, stop = 8.0, num = {n} }}
"delay.value" = {{ start = 0.0, stop = 0.1, num = {n} }}
"spacing.gap" = {{ start = 15.0, stop = 25.0, num = {n} }}
[options]
batch_size = 4
output_step = 0.1
"""


def _first_task_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """Run the first task of a sweep, then interrupt it (a Ctrl-C)."""
    real = sweep_run.simulate_points
    calls: list[int] = []

    def once(*args: object) -> pd.DataFrame:
        calls.append(1)
        if len(calls) > 1:
            raise KeyboardInterrupt
        return real(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(sweep_run, "simulate_points", once)


def test_a_million_point_sweep_starts_at_once_and_stays_small(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """100³ points: only a cover of the values is checked before the start (not every
    point), the progress bar counts to 1,000,000, the manifest is a few kB, a part's size is
    that of a part of a 4-point sweep, and --resume reads both back."""
    (tmp_path / "s.toml").write_text(SCENARIO)
    big = tmp_path / "big.toml"
    big.write_text(MILLION.format(n=100))
    small = tmp_path / "small.toml"
    small.write_text(MILLION.format(n=1).replace(  # 4 points: one part of 4 rows
        '"spacing.gap" = { start = 15.0, stop = 25.0, num = 1 }',
        '"spacing.gap" = [15.0, 17.0, 19.0, 21.0]'))
    checked: list[int] = []
    real_check = sweep_spec.check_run

    def counting(*args: object, **kwargs: object) -> None:
        checked.append(1)
        real_check(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(sweep_spec, "check_run", counting)
    spec = load_sweep(big)
    assert spec.n_points == 1_000_000 and not spec.checked_upfront
    assert 3 * 100 - 2 <= len(checked) <= sweep_spec.CHECK_ALL_POINTS  # each value once
    _first_task_only(monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        run_with_summary(spec, tmp_path / "big", engine="process", progress=True)
    assert "/1000000" in capsys.readouterr().err  # the bar starts at once, to the total
    assert len(checked) <= sweep_spec.CHECK_ALL_POINTS + 2 * spec.batch_size
    manifest = tmp_path / "big" / "manifest.json"
    assert manifest.stat().st_size < 8_000
    assert json.loads(manifest.read_text())["n_points"] == 1_000_000
    assert check_out(spec, tmp_path / "big", resume=True)  # its own manifest is resumable
    assert done_indices(tmp_path / "big", spec) == {0, 1, 2, 3}

    monkeypatch.undo()  # the real tasks and checks again
    run_with_summary(small, tmp_path / "small", engine="process", progress=False)
    [big_part] = (tmp_path / "big" / "parts").iterdir()
    [small_part] = (tmp_path / "small" / "parts").iterdir()
    assert abs(big_part.stat().st_size - small_part.stat().st_size) < 100
    meta = pq.read_schema(big_part).metadata
    assert SWEEP_KEY not in meta  # the grid's layout is in results.parquet only
    assert json.loads(meta[PART_KEY]) == {"sweep": spec.digest, "indices": [0, 1, 2, 3]}


def test_a_point_refused_while_a_large_sweep_runs_stops_it_in_one_line(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """Above CHECK_ALL_POINTS a point outside the cover is checked just before its task:
    a run too large for the memory limit only at 3 followers and 2 s (index 4) stops the
    sweep there, naming it; the points before it are kept."""
    monkeypatch.setattr(sweep_spec, "CHECK_ALL_POINTS", 2)
    monkeypatch.setenv("PLATOONLAB_MAX_MEMORY", "800K")
    (tmp_path / "s.toml").write_text(SCENARIO)
    path = tmp_path / "sweep.toml"
    path.write_text('base = "s.toml"\n[grid]\n"followers.count" = [2, 3]\n'
                    '"duration" = [1.0, 2.0, 1.5]\n[options]\nbatch_size = 1\n'
                    "output_step = 0.001\n")
    out = tmp_path / "out"
    code, lines = _sweep_cli(path, out, capsys, "-q")  # -q: not the note that it started
    # the run started (its cover passed): the cover's warning was given first, once
    warned = [line for line in lines if line.startswith("platoonlab: warning: ")]
    assert len(warned) == 1 and "a new followers.count reset" in warned[0], lines
    assert_refused(code, [line for line in lines if line not in warned],
                   [str(path), "point 4", "followers.count = 3", "duration = 2.0"], None)
    spec = load_sweep(path)
    assert done_indices(out, spec) == {0, 1, 2, 3}


def test_a_large_sweep_says_nothing_before_refusing_its_out(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "s.toml").write_text(SCENARIO)
    big = tmp_path / "big.toml"
    big.write_text(MILLION.format(n=100))
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    code, lines = _sweep_cli(big, out, capsys)  # one line: no note about the cover first
    assert_refused(code, lines, [str(out), "no manifest.json"], None)


def _mapped_sweep(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[Path, Path]:
    """A finished β × τ sweep with its figures: (the sweep file, its --out)."""
    (tmp_path / "s.toml").write_text(SCENARIO)
    path = tmp_path / "sweep.toml"
    path.write_text('base = "s.toml"\n[grid]\n"controller.beta" = [2.0, 3.0]\n'
                    '"delay.value" = [0.0, 0.05]\n[options]\noutput_step = 0.1\n')
    out = tmp_path / "out"
    assert _sweep_cli(path, out, capsys)[0] == 0
    return path, out


def test_a_sweep_rerun_in_another_plot_format_leaves_no_stale_figure(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path, out = _mapped_sweep(tmp_path, capsys)
    assert (out / "stability_map.png").is_file()
    assert _sweep_cli(path, out, capsys, "--resume", "--plot-format", "svg")[0] == 0
    figures = sorted(p.name for p in out.iterdir() if p.suffix in (".png", ".svg", ".pdf"))
    assert figures == ["heatmap_final_spacing_error.svg", "stability_map.svg"]


def test_a_sweep_replaces_or_removes_only_the_figures_it_wrote(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    """Figures are recorded with their SHA-256 as they are written (``.platoonlab-files.json``):
    a rerun removes or replaces only those, unchanged; a user's file of the same name stays."""
    path, out = _mapped_sweep(tmp_path, capsys)
    (out / "stability_map.svg").write_text("my own svg")
    (out / "heatmap_final_spacing_error.pdf").write_text("my pdf")
    (out / "heatmap_final_spacing_error.png").write_text("my edit of the png")
    assert _sweep_cli(path, out, capsys, "--resume", "--plot-format", "pdf")[0] == 0
    assert (out / "stability_map.svg").read_text() == "my own svg"
    assert (out / "heatmap_final_spacing_error.pdf").read_text() == "my pdf"
    assert (out / "heatmap_final_spacing_error.png").read_text() == "my edit of the png"
    assert not (out / "stability_map.png").exists()  # the sweep's own, unchanged: removed
    assert (out / "stability_map.pdf").read_bytes().startswith(b"%PDF")
    assert "heatmap_final_spacing_error.pdf: not written by platoonlab here" in caplog.text
    assert _sweep_cli(path, out, capsys, "--resume", "--plot-format", "svg")[0] == 0
    assert not (out / "stability_map.pdf").exists()  # the sweep's pdf of the last run
    assert (out / "stability_map.svg").read_text() == "my own svg"


def test_resume_refuses_a_sweep_whose_grid_file_was_edited(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A grid over files (``leader.profile.file``): the sweep's identity holds what each file
    made of the base, so a file edited between two runs is another sweep, never a mix."""
    (tmp_path / "p1.csv").write_text("time,speed\n0,20\n0.2,20\n0.3,25\n")
    (tmp_path / "p2.csv").write_text("time,speed\n0,20\n0.2,20\n0.3,15\n")
    (tmp_path / "s.toml").write_text(SCENARIO + '[leader.profile]\nkind = "csv"\n'
                                     'file = "p1.csv"\n')
    path = tmp_path / "sweep.toml"
    path.write_text('base = "s.toml"\n[grid]\n"leader.profile.file" = ["p1.csv", "p2.csv"]\n'
                    '"controller.beta" = [1.0, 2.0]\n[options]\nbatch_size = 1\n'
                    'output_step = 0.1\n')
    out = tmp_path / "out"
    assert _sweep_cli(path, out, capsys)[0] == 0
    first = pd.read_parquet(out / "results.parquet")
    sorted((out / "parts").glob("part-*.parquet"))[-1].unlink()
    assert _sweep_cli(path, out, capsys, "--resume")[0] == 0  # unchanged files: resumed
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), first)
    sorted((out / "parts").glob("part-*.parquet"))[-1].unlink()
    (tmp_path / "p2.csv").write_text("time,speed\n0,20\n0.2,20\n0.3,5\n")
    code, lines = _sweep_cli(path, out, capsys, "--resume")
    assert_refused(code, lines, [str(out / "manifest.json"), "grid.contents", "edited"], None)


def test_a_part_with_a_flipped_bit_is_refused_not_merged(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Parts are written with a CRC on every data page and read back against it: a bit flipped
    on disk inside a column of numbers is one error line naming the part."""
    (tmp_path / "s.toml").write_text(SCENARIO)
    path = _sweep(tmp_path)
    out = tmp_path / "out"
    assert _sweep_cli(path, out, capsys)[0] == 0
    part = sorted((out / "parts").glob("part-*.parquet"))[0]
    meta = pq.ParquetFile(part).metadata
    names = [meta.schema.column(k).name for k in range(meta.num_columns)]
    column = meta.row_group(0).column(names.index("max_abs_spacing_error"))
    data = bytearray(part.read_bytes())
    data[column.data_page_offset + column.total_compressed_size - 3] ^= 0x40
    part.write_bytes(bytes(data))
    (out / "results.parquet").unlink()
    code, lines = _sweep_cli(path, out, capsys, "--resume")
    assert_refused(code, lines, [str(part), "not a readable Parquet part", "--resume"], None)
    assert not (out / "results.parquet").exists()


def test_a_users_margin_curve_file_is_never_taken_for_the_sweeps(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A user's ``margin_curve.json`` in the sweep's directory is not the curves' cache: it is
    not written, and not recorded as the sweep's (so a later rerun does not replace it)."""
    path, out = _mapped_sweep(tmp_path, capsys)
    (out / "margin_curve.json").write_text('{"mine": true}')
    for _rerun in range(2):
        assert _sweep_cli(path, out, capsys, "--resume")[0] == 0
        assert (out / "margin_curve.json").read_text() == '{"mine": true}'
