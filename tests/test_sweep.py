"""Sweeps on dask: file format, batched runs vs single runs, resume after kill -9, lost
workers, bad files, and the β–τ map against the exact delay margin."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

import platoonlab
from platoonlab.cli import main
from platoonlab.errors import ArgumentError
from platoonlab.stability import factorised_delay_margin
from platoonlab.sweep import _spec as sweep_spec
from platoonlab.sweep import load_sweep, result_row, run, simulate_points
from sweep_files import SMALL
from sweep_files import write_sweep as _write


def test_grid_and_seeded_random_points(tmp_path: Path) -> None:
    text = """
base = "paper-varying"
[grid]
"controller.beta" = { start = 1.2, stop = 6.0, num = 5 }
"topology.kind" = ["complete", "predecessor-leader"]
[random]
samples = 3
seed = 1
"delay.amplitude" = { uniform = [0.0, 0.2] }
"""
    spec = load_sweep(_write(tmp_path, text))
    points = spec.points()
    assert len(points) == 5 * 2 * 3
    assert [p.index for p in points] == list(range(30))
    assert points[0].as_dict()["controller.beta"] == 1.2
    again = load_sweep(_write(tmp_path, text, "b.toml")).points()
    assert [p.params for p in points] == [p.params for p in again]  # seeded
    amps = {p.as_dict()["delay.amplitude"] for p in points}
    assert len(amps) == 3 and all(0 <= a <= 0.2 for a in amps)
    assert spec.scenario(points[7]).topology.kind in ("complete", "predecessor-leader")


BAD = {
    "unknown key": ('base = "paper-constant"\n[grid]\n"delay.value" = [0.1]\n[extra]\n',
                    "extra: unknown key"),
    "bad distribution": ('base = "paper-constant"\n[random]\nsamples = 2\n'
                         '"delay.value" = { gamma = [1, 2] }\n', "unknown distribution"),
    "invalid point": ('base = "paper-constant"\n[grid]\n"controller.beta" = [1.0, -2.0]\n',
                      'grid."controller.beta": point 1'),
    "missing base": ('[grid]\n"delay.value" = [0.1]\n', "base: is required"),
    "unknown scenario key": ('base = "paper-constant"\n[grid]\n"controller.gamma" = [1.0]\n',
                             "controller.gamma: unknown key"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sweep_file_one_line_exit_2(case: str, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    body, expected = BAD[case]
    path = _write(tmp_path, body)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and expected in err[0], err
    assert not out.exists()


def test_batched_rows_are_the_batch_simulator_and_match_single_runs(tmp_path: Path) -> None:
    """A task's rows are those of ``simulate_batch`` bit for bit (whatever the batch), and
    agree with the nonlinear model's kernel per point (a different integration of the same
    equations; 1e-9 agreement at tight tolerance is tested in test_batch.py)."""
    spec = load_sweep(_write(tmp_path, SMALL.format(num=4, batch=8)))
    points = spec.points()
    batch = simulate_points(spec.base, [(p.index, p.as_dict()) for p in points],
                            spec.output_step)
    for p in points:
        [alone] = platoonlab.simulate_batch([spec.scenario(p)], output_step=spec.output_step)
        single = result_row(platoonlab.simulate(spec.scenario(p), output_step=spec.output_step,
                                                method="dopri5-nonlinear"))
        row = batch[batch["index"] == p.index].iloc[0]
        for key, value in result_row(alone).items():
            assert row[key] == value or (value != value and row[key] != row[key]), key
        assert row["status"] == single["status"]
        if single["status"] != "ok":  # a growing solution amplifies any difference
            continue
        for key in ("final_max_abs_spacing_error", "max_abs_spacing_error", "min_gap"):
            assert abs(row[key] - single[key]) <= 1e-6 * max(1.0, abs(single[key])), key


def test_tasks_run_the_scenarios_the_checks_built(tmp_path: Path) -> None:
    """load_sweep keeps the scenarios its checks built; each task is handed them once (then
    they are let go) and its rows equal those of scenarios built again from the points."""
    spec = load_sweep(_write(tmp_path, SMALL.format(num=3, batch=8)))
    points = spec.points()
    task = [(p.index, p.as_dict()) for p in points]
    kept = spec.task_scenarios(points)
    assert kept == [spec.scenario(p) for p in points]
    assert not spec._checked  # handed out once: the next run builds (and checks) them anew
    again = spec.task_scenarios(points)
    assert again == kept and all(a is not b for a, b in zip(again, kept, strict=True))
    given = simulate_points(spec.base, task, spec.output_step, kept)
    built = simulate_points(spec.base, task, spec.output_step)
    pd.testing.assert_frame_equal(given, built)
    with pytest.raises(ArgumentError, match="must be 6 Scenario objects.*got 2 items"):
        simulate_points(spec.base, task, spec.output_step, kept[:2])
    with pytest.raises(ArgumentError, match="simulate_points: scenarios"):
        simulate_points(spec.base, task, spec.output_step, [None] * 6)  # type: ignore[list-item]


def test_kept_scenarios_are_bounded_and_mixed_with_rebuilt_ones(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Beyond KEEP_VEHICLES vehicles the checked scenarios are let go; a task of kept and
    let-go points gets them all, in its points' order."""
    monkeypatch.setattr(sweep_spec, "KEEP_VEHICLES", 11)  # two points of 5 vehicles
    spec = load_sweep(_write(tmp_path, SMALL.format(num=3, batch=8)))
    assert sorted(spec._checked) == [0, 1]
    points = spec.points()
    assert spec.task_scenarios(points[1:4]) == [spec.scenario(p) for p in points[1:4]]
    assert sorted(spec._checked) == [0]


def _indices(df: pd.DataFrame) -> list[int]:
    return sorted(df["index"].tolist())


@pytest.mark.slow
def test_resume_after_kill_9(tmp_path: Path) -> None:
    path = _write(tmp_path, SMALL.format(num=60, batch=4))  # 120 points, 30 tasks
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "platoonlab.cli", "sweep", str(path), "--out", str(out),
           "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    parts = out / "parts"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(parts.glob("part-*.parquet"))) < 3:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {f.name: f.stat().st_mtime_ns for f in parts.glob("part-*.parquet")}
    assert before, "no finished task before the kill"
    assert not list(parts.glob("*.part"))  # atomic writes: no half-written part survives
    done_before = set(_indices(pd.concat(pd.read_parquet(parts / f) for f in before)))
    assert len(done_before) < 120

    df = run(path, out, workers=2, resume=True, progress=False)
    assert _indices(df) == list(range(120))  # none lost, none doubled
    after = {f.name: f.stat().st_mtime_ns for f in parts.glob("part-*.parquet")}
    assert all(after[name] == mtime for name, mtime in before.items())  # not rewritten
    new = [pd.read_parquet(parts / f) for f in after if f not in before]
    recomputed = set(_indices(pd.concat(new))) if new else set()
    assert not (recomputed & done_before)  # finished points were not run again
    # a second --resume has nothing to do and changes nothing
    again = run(path, out, workers=2, resume=True, progress=False)
    pd.testing.assert_frame_equal(again, df)


@pytest.mark.slow
def test_lost_worker_mid_sweep(tmp_path: Path) -> None:
    from dask.distributed import Client, LocalCluster

    path = _write(tmp_path, SMALL.format(num=40, batch=4))  # 80 points
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
        out = tmp_path / "out"

        def kill_one() -> None:
            while not list((out / "parts").glob("part-*.parquet")):
                time.sleep(0.02)
            os.kill(pids[0], signal.SIGKILL)

        killer = threading.Thread(target=kill_one, daemon=True)
        killer.start()
        df = run(path, out, scheduler=cluster.scheduler_address, progress=False)
        killer.join(timeout=5)
    assert _indices(df) == list(range(80))
    clean = run(path, tmp_path / "clean", workers=1, progress=False)
    pd.testing.assert_frame_equal(df.drop(columns=[]), clean)


def test_existing_output_needs_resume(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, SMALL.format(num=2, batch=4))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 2
    assert "--resume" in capsys.readouterr().err


@pytest.mark.slow
def test_beta_tau_map_boundary_is_the_exact_margin(tmp_path: Path) -> None:
    """50 × 50 points of the seed's platoon (§5.1 scenario, constant delay)."""
    text = """
base = "paper-constant"
[grid]
"controller.beta" = { start = 1.2, stop = 6.0, num = 50 }
"delay.value" = { start = 0.0, stop = 0.3, num = 50 }
[options]
batch_size = 100
output_step = 0.1
"""
    df = run(_write(tmp_path, text), tmp_path / "out", workers=2, progress=False)
    assert len(df) == 2500
    base = platoonlab.load_scenario("paper-constant")
    H = base.build_topology().H
    margins = {b: factorised_delay_margin(H, 1.0, 1.0, b).tau for b in df["controller.beta"].unique()}
    margin = df["controller.beta"].map(margins)
    ratio = df["delay.value"] / margin
    diverged = df["status"] == "diverged"
    assert not diverged[ratio <= 0.97].any()
    assert diverged[ratio >= 1.03].all()
    # and the boundary is resolved: each β column has points on both sides
    assert (ratio < 0.97).sum() > 500 and (ratio > 1.03).sum() > 500


def test_quiet_sweep_shows_no_progress_bar(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """``-q``: only warnings and errors on stderr, so no progress bar either."""
    from platoonlab.cli._main import main
    from sweep_files import SMALL, write_sweep

    path = write_sweep(tmp_path, SMALL.format(num=2, batch=4))
    assert main(["-q", "sweep", str(path), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "pt/s" not in err and "sweep:" not in err, err
