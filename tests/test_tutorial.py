"""docs/tutorial.md is executed, block by block, in order, in one namespace, in a temporary
directory: ```python blocks are exec'd, ```sh blocks run in bash with ``platoonlab`` meaning
this interpreter's ``python -m platoonlab`` (this checkout), and ```toml NAME blocks are
written to the file NAME. The tutorial's own ``assert`` lines are the checks."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import matplotlib
import pytest

import platoonlab

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial.md"
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)


def tutorial_blocks(text: str) -> list[tuple[str, str, str]]:
    """(language, file name or "", code) of every fenced block, in order."""
    out = []
    for m in FENCE.finditer(text):
        info = m.group(1).split()
        out.append((info[0] if info else "", info[1] if len(info) > 1 else "", m.group(2)))
    return out


def _shell_env() -> dict[str, str]:
    src = str(Path(platoonlab.__file__).resolve().parents[1])
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([src, *filter(None, [env.get("PYTHONPATH")])])
    return env


def _run_shell(code: str, env: dict[str, str]) -> None:
    script = f'platoonlab() {{ "{sys.executable}" -m platoonlab "$@"; }}\nset -e\n{code}'
    done = subprocess.run(["bash", "-c", script], env=env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, f"{code}\nexit {done.returncode}\n{done.stderr[-2000:]}"


def test_blocks_are_found() -> None:
    blocks = tutorial_blocks(TUTORIAL.read_text("utf-8"))
    kinds = [lang for lang, _name, _code in blocks]
    assert kinds.count("python") >= 15 and kinds.count("sh") >= 4
    assert {name for lang, name, _c in blocks if lang == "toml"} == {"my-platoon.toml",
                                                                      "my-sweep.toml"}
    assert set(kinds) <= {"python", "sh", "toml"}  # no block the test would skip


def test_readme_links_the_tutorial() -> None:
    assert "docs/tutorial.md" in (ROOT / "README.md").read_text("utf-8")


@pytest.mark.slow
def test_tutorial_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)
    env = _shell_env()
    namespace: dict[str, object] = {"__name__": "tutorial"}
    for k, (lang, name, code) in enumerate(tutorial_blocks(TUTORIAL.read_text("utf-8"))):
        if lang == "toml":
            (tmp_path / name).write_text(code, encoding="utf-8")
        elif lang == "sh":
            _run_shell(code, env)
        else:
            exec(compile(code, f"{TUTORIAL.name}, block {k + 1}", "exec"), namespace)
        plt.close("all")
    # what the tutorial says it writes is there
    for path in ("seed.toml", "runs/mine/summary.json", "runs/mine/gaps.png", "runs/mine.nc",
                 "runs/mine-overview.pdf", "runs/sweep/results.parquet",
                 "runs/sweep/stability_map.png", "runs/sweep/my-map.png", "runs/controllers.png"):
        assert (tmp_path / path).is_file(), path
