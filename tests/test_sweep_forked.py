"""A sweep's point checks in a forked child while this process imports dask.distributed
(``sweep/_forked.py``): the same scenarios, warnings and errors as checked here.

The forked paths run in a fresh process (``sweep_forked_child.py``): a test process may run
other threads (a closed cluster's, a progress bar's), and with threads the checks are not
forked."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from platoonlab.errors import ScenarioError
from platoonlab.sweep import _forked, load_sweep
from sweep_files import write_sweep

LARGE = """
base = "paper-constant"
[grid]
"followers.count" = [3, 4]
"controller.beta" = {{ start = 1.5, stop = 6.0, num = 300 }}
"delay.value" = [{tau}]
"""
"""600 points of 60 s: more than the in-process engine's 30,000 point-seconds, so the checks
run in a child while this process imports dask.distributed. A new ``followers.count``
resets the followers' positions: a warning, given once."""


@pytest.mark.skipif(sys.platform != "linux" or (os.cpu_count() or 1) < 2,
                    reason="the checks are forked on Linux with more than one core only")
def test_forked_checks_equal_checks_here(tmp_path: Path) -> None:
    """In a fresh process: the work runs in a child while ``meanwhile`` runs here; a work
    that fails or does not pickle is done here (its error raised here); an interrupt stops
    the child; a sweep checked in a child keeps the scenarios and gives the warnings and
    the error of the checks done here."""
    good = write_sweep(tmp_path, LARGE.format(tau=0.02))
    bad = write_sweep(tmp_path, LARGE.format(tau="0.02, -1.0"), "bad.toml")
    script = Path(__file__).with_name("sweep_forked_child.py")
    done = subprocess.run([sys.executable, str(script), str(good), str(bad)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-3000:]


def test_without_a_fork_the_checks_run_here(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """No fork (another OS, one core, threads running): ``meanwhile`` first, then the work,
    here; a refused point names its key and point."""
    monkeypatch.setattr(_forked, "fork_usable", lambda: False)
    order: list[str] = []
    assert _forked.result_meanwhile(lambda: order.append("work") or os.getpid(),
                                    lambda: order.append("meanwhile")) == os.getpid()
    assert order == ["meanwhile", "work"]
    with pytest.raises(ScenarioError, match=r"delay\.value.*point 1"):
        load_sweep(write_sweep(tmp_path, LARGE.format(tau="0.02, -1.0")))
