"""Long compiled runs can be interrupted (issue 15 §3): the compiled loop returns to Python in
chunks and is resumed, so that Ctrl-C ends a run in bounded time, cleanly, and a resumed run is
bit for bit the uninterrupted one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import platoonlab
from platoonlab.simulation import _integrator

FOLLOWERS = 20
LONG_RUN = """\
name = "long-sine-20"
duration = {duration}

[leader]
position = 600.0
speed = 20.0

[followers]
positions = [{positions}]
speeds = [{speeds}]

[spacing]
gap = 20.0

[topology]
kind = "complete"

[controller]
kind = "consensus"
beta = 1.5

[delay]
kind = "sine"
amplitude = 0.085
omega = 1.0

[solver]
method = "dopri5-nonlinear"
output_step = 1.0
"""


def _long_scenario(duration: float) -> str:
    positions = ", ".join(f"{575.0 - 25.0 * k:.1f}" for k in range(FOLLOWERS))
    speeds = ", ".join("20.0" for _ in range(FOLLOWERS))
    return LONG_RUN.format(duration=duration, positions=positions, speeds=speeds)


@pytest.mark.parametrize("name, method", [
    ("paper-constant", "dopri5"), ("paper-varying", "dopri5"),
    ("paper-varying", "dopri5-nonlinear"), ("lossy-10hz", None), ("saturation", None)])
def test_resumed_run_is_the_uninterrupted_one(monkeypatch: pytest.MonkeyPatch, name: str,
                                              method: str | None) -> None:
    """Returning to Python every few steps and resuming changes no bit of the result."""
    sc = platoonlab.load_scenario(name)
    whole = platoonlab.simulate(sc, method=method)
    monkeypatch.setattr(_integrator, "CHUNK_WORK", 7)  # a handful of steps per call
    chunked = platoonlab.simulate(sc, method=method)
    assert chunked.stats == whole.stats
    assert chunked.status == whole.status
    for field in ("time", "position", "speed", "engine_force", "command", "throttle"):
        assert np.array_equal(getattr(chunked, field), getattr(whole, field)), field


@pytest.mark.slow
@pytest.mark.usefixtures("sigint_default_in_children")
def test_ctrl_c_ends_a_long_nonlinear_run_cleanly(tmp_path: Path) -> None:
    """SIGINT during a long nonlinear run (issue 15: 20 followers, sine delay, 20000 s): the
    CLI exits with 130 and one clear line, no traceback, no crash, no output files."""
    # compile (or load) the nonlinear kernel for this model type before the clock starts
    short = tmp_path / "short.toml"
    short.write_text(_long_scenario(5.0))
    platoonlab.simulate(platoonlab.load_scenario(short))
    scenario = tmp_path / "long.toml"
    scenario.write_text(_long_scenario(200000.0))  # far longer than the test waits
    out = tmp_path / "out"
    # PYTHONFAULTHANDLER: should the run not stop, SIGABRT makes it print where it is
    env = dict(os.environ, PYTHONPATH=str(Path(platoonlab.__file__).parents[1]),
               PYTHONFAULTHANDLER="1")
    proc = subprocess.Popen([sys.executable, "-m", "platoonlab", "simulate", str(scenario),
                             "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(8.0)  # import, load the cached kernel, integrate for a few seconds
    assert proc.poll() is None, proc.communicate()
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        _stdout, stderr = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)
        _stdout, stderr = proc.communicate()
        pytest.fail(f"the run did not stop within 60 s of SIGINT; it was at:\n{stderr}")
    waited = time.monotonic() - sent
    assert proc.returncode == 130, (proc.returncode, stderr)
    assert "Traceback" not in stderr
    assert "interrupted" in stderr
    assert not out.exists() or not any(out.iterdir()), sorted(out.iterdir())
    print(f"stopped {waited:.2f} s after SIGINT")


@pytest.mark.slow
@pytest.mark.usefixtures("sigint_default_in_children")
def test_sigterm_ends_a_run_as_an_interrupt_does(tmp_path: Path) -> None:
    """SIGTERM (a batch system's time limit, ``timeout``) is handled as Ctrl-C: the clean-up
    runs, one line says so, the exit status is 143 (128 + SIGTERM), no output files."""
    short = tmp_path / "short.toml"
    short.write_text(_long_scenario(5.0))
    platoonlab.simulate(platoonlab.load_scenario(short))
    scenario = tmp_path / "long.toml"
    scenario.write_text(_long_scenario(200000.0))
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(Path(platoonlab.__file__).parents[1]))
    proc = subprocess.Popen([sys.executable, "-m", "platoonlab", "simulate", str(scenario),
                             "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(8.0)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, (proc.returncode, stderr)
    assert stderr.strip().splitlines()[-1].startswith("platoonlab: terminated (SIGTERM); ")
    assert "Traceback" not in stderr
    assert not out.exists() or not any(out.iterdir()), sorted(out.iterdir())
    assert not list(tmp_path.glob(".out.*")), sorted(tmp_path.iterdir())  # no staging left
