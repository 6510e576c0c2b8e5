"""Hostile input refused by validation (seeds beyond int64, NUL and control characters,
misnamed messages, accepted-then-ignored keys): exit code 2 from the CLI, one
stderr line naming the file and the key, no traceback, nothing written; the same rules in
the Python API."""

from __future__ import annotations

import contextlib
import io
import json
import os
from pathlib import Path

import pytest

import platoonlab
from platoonlab import sweep
from platoonlab.cli import main
from platoonlab.errors import PlatoonlabInputError, ScenarioError
from platoonlab.scenarios import from_mapping

BASE = """name = "b"
duration = 5
[followers]
count = 2
"""
"""A valid scenario of two followers and five seconds."""


def run_cli(*argv: str, cwd: Path) -> tuple[int, list[str], str]:
    """Run the CLI in this process from ``cwd`` (an exception escaping it fails the test:
    no traceback); exit code, non-empty stderr lines, stdout."""
    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(list(argv))
            except SystemExit as exc:  # argparse refusals exit
                code = int(exc.code or 0)
    finally:
        os.chdir(here)
    return code, [x for x in err.getvalue().splitlines() if x.strip()], out.getvalue()


def assert_refused(code: int, lines: list[str], *fragments: str) -> str:
    """Exit code 2, one line, no traceback, every fragment in it; returns the line."""
    assert code == 2, (code, lines)
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith("platoonlab: error: ") and "Traceback" not in line, line
    for fragment in fragments:
        assert fragment in line, (fragment, line)
    return line


def simulate_refused(tmp_path: Path, text: str, *fragments: str,
                     extra: tuple[str, ...] = ()) -> str:
    """``platoonlab simulate`` of ``text`` is refused with ``fragments``, writing nothing."""
    (tmp_path / "s.toml").write_text(text)
    code, lines, _ = run_cli("simulate", "s.toml", "--out", "out", *extra, cwd=tmp_path)
    line = assert_refused(code, lines, "s.toml: ", *fragments)
    assert not (tmp_path / "out").exists()
    return line


def sweep_refused(tmp_path: Path, text: str, *fragments: str) -> str:
    """``platoonlab sweep`` of ``text`` (base ``base.toml``: :data:`BASE`) is refused with
    ``fragments``, writing nothing."""
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "sw.toml").write_text(text)
    code, lines, _ = run_cli("sweep", "sw.toml", "--out", "out", "--no-progress",
                             cwd=tmp_path)
    line = assert_refused(code, lines, "sw.toml: ", *fragments)
    assert not (tmp_path / "out").exists()
    return line


def mapping(**extra: object) -> dict[str, object]:
    """:data:`BASE` as a mapping, with ``extra`` top-level keys or tables."""
    return {"name": "b", "duration": 5.0, "followers": {"count": 2}, **extra}


# --- 1. integers beyond int64 -------------------------------------------------------------

def test_a_seed_beyond_int64_is_refused_naming_the_range(tmp_path: Path) -> None:
    simulate_refused(tmp_path, "seed = 100000000000000000000\n" + BASE,
                     "seed: must be in 0 … 9223372036854775807 (2**63 − 1",
                     "got 100000000000000000000")


@pytest.mark.parametrize(("table", "key"), [
    ({"delay": {"kind": "random", "high": 0.1, "interval": 0.5, "seed": 2**63}},
     "delay.seed"),
    ({"topology": {"failures": {"rate": 0.1, "seed": 2**64}}}, "topology.failures.seed"),
    ({"seed": 2**63}, "seed"),
    ({"seed": 1e20}, "seed"),
])
def test_every_integer_key_is_bounded_by_int64(table: dict[str, object], key: str) -> None:
    with pytest.raises(ScenarioError, match=r"must be in .* 9223372036854775807") as info:
        from_mapping(mapping(**table))
    assert info.value.key == key


def test_the_largest_int64_seed_is_accepted() -> None:
    assert from_mapping(mapping(seed=2**63 - 1)).seed == 2**63 - 1


def test_a_sweep_of_seeds_beyond_int64_is_refused_before_anything_is_written(
        tmp_path: Path) -> None:
    sweep_refused(tmp_path, 'base = "base.toml"\n[grid]\n"seed" = [0, 100000000000000000000]\n',
                  "grid.seed: value 100000000000000000000 is outside the 64-bit integers",
                  "2**63 − 1")


@pytest.mark.parametrize(("section", "key"), [("random", "draw_seed"),
                                              ("options", "batch_size")])
def test_sweep_options_are_bounded_by_int64(tmp_path: Path, section: str, key: str) -> None:
    random = '"controller.beta" = { uniform = [1.0, 2.0] }\nsamples = 2\n'
    extra = random if section == "random" else ""
    path = tmp_path / "sw.toml"
    path.write_text(f'base = "paper-constant"\n[grid]\n"delay.value" = [0.0]\n'
                    f"[{section}]\n{extra}{key} = 100000000000000000000\n")
    with pytest.raises(ScenarioError, match="9223372036854775807") as info:
        sweep.load_sweep(path)
    assert info.value.key == f"{section}.{key}"


def test_a_float_grid_value_written_as_a_huge_integer_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "sw.toml"
    path.write_text('base = "paper-constant"\n[random]\nsamples = 2\n'
                    '"controller.beta" = { choice = [1, 100000000000000000000] }\n')
    with pytest.raises(ScenarioError, match="outside the 64-bit integers") as info:
        sweep.load_sweep(path)
    assert info.value.key == "random.controller.beta"


# --- 2. NUL and control characters -------------------------------------------------------

def test_a_name_with_nul_is_refused_before_netcdf(tmp_path: Path) -> None:
    simulate_refused(tmp_path, 'name = "a\\u0000b"\nduration = 5\n[followers]\ncount = 2\n',
                     "name: holds a NUL character (\\x00 at position 1)",
                     extra=("--netcdf",))


@pytest.mark.parametrize("char", ["\\n", "\\t", "\\r", "\\u007f", "\\u0085", "\\u2028"])
def test_a_name_with_a_control_character_is_refused(tmp_path: Path, char: str) -> None:
    simulate_refused(tmp_path, f'name = "a{char}b"\nduration = 5\n[followers]\ncount = 2\n',
                     "name: holds a control character")


def test_a_law_path_with_nul_is_refused_naming_controller_law(tmp_path: Path) -> None:
    simulate_refused(tmp_path, BASE + '[controller]\nkind = "custom"\nlaw = "a\\u0000b.py:f"\n',
                     "controller.law: holds a NUL character")


def test_a_profile_file_with_nul_is_refused_by_the_same_rule() -> None:
    profile = {"profile": {"kind": "csv", "file": "a\0b.csv"}}
    with pytest.raises(ScenarioError, match="holds a NUL character") as info:
        from_mapping(mapping(leader=profile))
    assert info.value.key == "leader.profile.file"


def test_replace_refuses_a_newline_in_the_name(paper_constant: platoonlab.Scenario) -> None:
    with pytest.raises(ScenarioError, match="holds a control character") as info:
        paper_constant.replace(name="two\nlines")
    assert info.value.key == "name"


def test_a_sweep_value_with_nul_is_refused(tmp_path: Path) -> None:
    sweep_refused(tmp_path, 'base = "base.toml"\n[grid]\n"name" = ["a", "b\\u0000"]\n',
                  'grid."name": point 1', "name: holds a NUL character")


# --- 3. messages that misname ------------------------------------------------------------

def test_zero_followers_names_followers_count(tmp_path: Path) -> None:
    line = simulate_refused(tmp_path, "duration = 5\n[followers]\ncount = 0\n",
                            "followers.count: must be >= 1, got 0")
    assert "positions" not in line


@pytest.mark.parametrize("argv", [("simulate", ""), ("scenarios", "--show", ""),
                                  ("sweep", "")])
def test_an_empty_path_is_refused_as_such(tmp_path: Path, argv: tuple[str, ...]) -> None:
    code, lines, out = run_cli(*argv, cwd=tmp_path)
    line = assert_refused(code, lines, '"": is an empty path')
    assert "directory" not in line and not out
    assert list(tmp_path.iterdir()) == []


def test_an_empty_base_or_profile_file_is_an_empty_path(tmp_path: Path) -> None:
    sweep_refused(tmp_path, 'base = ""\n[grid]\n"controller.beta" = [1.0]\n',
                  "base: is an empty path")
    with pytest.raises(ScenarioError, match="is an empty path") as info:
        from_mapping(mapping(leader={"profile": {"kind": "csv", "file": ""}}))
    assert info.value.key == "leader.profile.file"


def test_too_many_points_gives_the_exact_count(tmp_path: Path) -> None:
    sweep_refused(tmp_path, 'base = "base.toml"\n[grid]\n'
                            '"controller.beta" = { start = 1.0, stop = 1000.0, num = 1000 }\n'
                            '"delay.value" = { start = 0.0, stop = 0.1, num = 1001 }\n',
                  "gives 1,001,000 points, more than the limit of 1,000,000")


@pytest.mark.parametrize(("digest", "fragment"), [
    (5, "its digest is 5, not a string"),
    ("zz", "its digest 'zz' is not a sweep digest (16 hexadecimal digits)"),
])
def test_a_manifest_with_a_bad_digest_is_named_on_resume(tmp_path: Path, digest: object,
                                                         fragment: str) -> None:
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "sw.toml").write_text('base = "base.toml"\n[grid]\n"controller.beta" = [1.0]\n')
    out = tmp_path / "out"
    out.mkdir()
    manifest = json.dumps({"digest": digest})
    (out / "manifest.json").write_text(manifest)
    code, lines, _ = run_cli("sweep", "sw.toml", "--out", "out", "--resume", cwd=tmp_path)
    assert_refused(code, lines, "manifest.json: not a sweep manifest", fragment)
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json"]
    assert (out / "manifest.json").read_text() == manifest


def test_a_binary_law_file_names_the_key_once(tmp_path: Path) -> None:
    (tmp_path / "binary.py").write_bytes(b"\x00\xff\xfe")
    line = simulate_refused(tmp_path, BASE + '[controller]\nkind = "custom"\n'
                                             'law = "binary.py:f"\n',
                            "s.toml: controller.law: ", "binary.py: is not UTF-8 text")
    assert line.count("controller.law") == 1


# --- 4. input accepted and then ignored --------------------------------------------------

def test_a_tiny_max_step_is_refused_up_front(tmp_path: Path) -> None:
    simulate_refused(tmp_path, BASE + "[solver]\nmax_step = 1e-12\n",
                     "solver.max_step: a run takes at least 5e+12 steps",
                     "more than the limit of 5,000,000 steps")


def test_max_step_budget_in_the_python_api() -> None:
    sc = from_mapping(mapping(solver={"max_step": 1e-6}))  # 5e6 steps: within the limit
    with pytest.raises(ScenarioError, match="solver.max_step 1e-07 s") as info:
        platoonlab.simulate(sc.replace(**{"solver.max_step": 1e-7}))
    assert info.value.key == "solver.max_step"


def test_a_fallback_without_communication_is_refused(tmp_path: Path) -> None:
    simulate_refused(tmp_path, BASE + '[controller]\nfallback = "acc"\n',
                     "controller.fallback: needs [communication]")


def test_a_fallback_with_communication_is_accepted() -> None:
    sc = from_mapping(mapping(controller={"fallback": "acc"}, communication={"period": 0.1}))
    assert sc.fallback is not None
    with pytest.raises(ScenarioError, match="needs \\[communication\\]"):
        from_mapping({k: v for k, v in sc.to_dict().items() if k != "communication"})


def test_a_sweep_output_step_longer_than_the_run_is_refused(tmp_path: Path) -> None:
    sweep_refused(tmp_path, 'base = "base.toml"\n[grid]\n"controller.beta" = [1.0, 2.0]\n'
                            "[options]\noutput_step = 100\n",
                  "options.output_step: point 0", "must be <= duration (5.0 s)")


def test_a_sweep_output_step_is_checked_at_every_duration(tmp_path: Path) -> None:
    sweep_refused(tmp_path, 'base = "base.toml"\n[grid]\n"duration" = [200, 50]\n'
                            "[options]\noutput_step = 100\n",
                  "options.output_step: point 1 (duration = 50)",
                  "must be <= duration (50.0 s)")


def test_a_repeated_grid_value_is_refused(tmp_path: Path) -> None:
    sweep_refused(tmp_path, 'base = "base.toml"\n[grid]\n"controller.beta" = [1.0, 1.0, 2.0]\n',
                  "grid.controller.beta: gives the value 1.0 twice")


def test_equal_numbers_are_the_same_grid_value(tmp_path: Path) -> None:
    path = tmp_path / "sw.toml"
    path.write_text('base = "paper-constant"\n[grid]\n"delay.value" = [0, 0.0]\n')
    with pytest.raises(ScenarioError, match="gives the value 0.0 twice"):
        sweep.load_sweep(path)


def test_load_grid_reads_a_list_valued_grid_key(tmp_path: Path) -> None:
    (tmp_path / "base.toml").write_text('duration = 1\n[followers]\n'
                                        'positions = [-25.0, -50.0]\n')
    path = tmp_path / "sw.toml"
    path.write_text('base = "base.toml"\n[grid]\n'
                    '"followers.positions" = [[0.0, -25.0], [0.0, -30.0]]\n'
                    '"controller.beta" = [1.5, 2.0]\n[options]\noutput_step = 0.1\n')
    sweep.run(sweep.load_sweep(path), tmp_path / "out", progress=False, engine="process")
    ds = sweep.load_grid(tmp_path / "out")
    assert list(ds["followers.positions"].values) == ["[0.0, -25.0]", "[0.0, -30.0]"]
    assert ds["followers.positions"].attrs["values"] == "JSON text of each value"
    point = ds.sel({"followers.positions": "[0.0, -30.0]", "controller.beta": 2.0})
    assert int(point["index"]) == 3
    assert ds["status"].shape == (2, 2)


def test_refusals_are_input_errors() -> None:
    with pytest.raises(PlatoonlabInputError):
        platoonlab.load_scenario("")
    with pytest.raises(ScenarioError, match="is not a file name"):
        platoonlab.load_scenario("a\0b.toml")


def test_a_huge_follower_count_by_replace_is_refused_before_its_lists_are_built() -> None:
    """``replace`` (and a sweep's point) with 10**9 followers used to build the per-follower
    lists of the new count before the memory check: minutes and gigabytes, then the refusal
    (the per-test timeout guards against that)."""
    sc = platoonlab.load_scenario("paper-constant")
    with pytest.raises(ScenarioError, match=r"followers.count: 1000000000 followers need an "
                                            r"estimated .* more than the limit"):
        sc.replace(**{"followers.count": 10**9})


def test_a_sweep_of_a_huge_follower_count_is_refused_at_once(tmp_path: Path) -> None:
    (tmp_path / "sw.toml").write_text('base = "paper-constant"\n[grid]\n'
                                      '"followers.count" = [4, 1000000000]\n')
    code, lines, _ = run_cli("sweep", "sw.toml", "--out", "out", "--no-progress", cwd=tmp_path)
    assert_refused(code, [x for x in lines if "warning" not in x], "followers.count",
                   "1000000000 followers")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("key", ["controller.beta", "controller.position_gain",
                                 "controller.speed_gain"])
def test_a_consensus_gain_beyond_1e6_is_refused(key: str) -> None:
    """A gain of 1e200 overflowed the margin's arithmetic in certify and design (a
    traceback): the gains are bounded when read."""
    sc = platoonlab.load_scenario("paper-constant")
    with pytest.raises(ScenarioError, match=rf"{key}: must be <= 1000000.0, got 1000000000.0"):
        sc.replace(**{key: 1e9})
    with pytest.raises(ScenarioError, match=rf"{key}: must be at most 1e\+12 in magnitude"):
        sc.replace(**{key: 1e200})  # beyond any number a scenario takes
    assert sc.replace(**{key: 1e6}).controller is not None
