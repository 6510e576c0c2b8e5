"""Hostile scenario files given to ``simulate``: each is refused with one line (file, key)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hostile_cli import assert_refused, run_cli

import platoonlab

FOLLOWERS = "[followers]\ncount = 3\n"

CASES: dict[str, tuple[str, str]] = {
    # name: (file text, the key the line must name; "" for the file alone)
    "deep array": ("a = " + "[" * 5000 + "]" * 5000 + "\n", ""),
    "deep inline table": ("a = " + "{b = " * 3000 + "1" + "}" * 3000 + "\n", ""),
    "deep nest in a value": ("name = " + "[" * 150 + "]" * 150 + "\n" + FOLLOWERS, "name"),
    "not toml": ("duration = = 3\n", ""),
    "huge string for a number": ('duration = "' + "y" * 5_000_000 + '"\n' + FOLLOWERS,
                                 "duration"),
    "huge key": ('"' + "k" * 50_000 + '" = 1\n' + FOLLOWERS, "kkkk"),
    "huge list for a string": ("name = [" + "1, " * 100_000 + "1]\n" + FOLLOWERS, "name"),
    "unknown top-level key": ("nosuch = 1\n" + FOLLOWERS, "nosuch"),
    "table given a number": ("controller = 3\n" + FOLLOWERS, "controller"),
    "negative duration": ("duration = -1.0\n" + FOLLOWERS, "duration"),
    "nan duration": ("duration = nan\n" + FOLLOWERS, "duration"),
    "negative seed": ("seed = -1\n" + FOLLOWERS, "seed"),
    "fractional count": ("[followers]\ncount = 1.5\n", "followers.count"),
    "negative count": ("[followers]\ncount = -3\n", "followers.count"),
    "memory: duration": ("duration = 1e12\n" + FOLLOWERS, "duration"),
    "memory: output_step": ("duration = 100.0\n" + FOLLOWERS + "[solver]\noutput_step = 1e-6\n",
                            "solver.output_step"),
    "memory: followers": ("[followers]\ncount = 100000\n", "followers.count"),
    "memory: followers positions": (
        "[followers]\npositions = [" + ", ".join(str(-8.0 * k) for k in range(1, 40_001))
        + "]\n", "followers.positions"),
    "memory: random delay interval": (
        "duration = 1000.0\n" + FOLLOWERS
        + '[delay]\nkind = "random"\nhigh = 0.1\ninterval = 1e-7\n', "delay.interval"),
    "memory: sine delay omega": (
        "duration = 1000.0\n" + FOLLOWERS + '[delay]\nkind = "sine"\namplitude = 1e-10\n'
        "omega = 1e9\n", "delay.omega"),
    "memory: sawtooth period": (
        "duration = 1000.0\n" + FOLLOWERS + '[delay]\nkind = "sawtooth"\namplitude = 1e-9\n'
        "period = 1e-8\n", "delay.period"),
    "memory: beacons": ("duration = 100.0\n" + FOLLOWERS + "[communication]\nperiod = 1e-8\n",
                        "communication.period"),
    "memory: link failures": ("duration = 100.0\n" + FOLLOWERS
                              + "[topology.failures]\nrate = 1e9\n", "topology.failures.rate"),
    "time: reference step": ("duration = 100.0\n" + FOLLOWERS
                             + '[solver]\nmethod = "reference"\nreference_step = 1e-6\n',
                             "solver.reference_step"),
    "csv profile /dev/urandom": (FOLLOWERS + '[leader.profile]\nkind = "csv"\n'
                                 'file = "/dev/urandom"\n', "leader.profile.file"),
    "csv profile a directory": (FOLLOWERS + '[leader.profile]\nkind = "csv"\nfile = "."\n',
                                "leader.profile.file"),
    "csv profile binary": (FOLLOWERS + '[leader.profile]\nkind = "csv"\nfile = "bin.csv"\n',
                           "leader.profile.file"),
    "csv profile too large": (FOLLOWERS + '[leader.profile]\nkind = "csv"\n'
                              'file = "large.csv"\n', "leader.profile.file"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_hostile_scenario_file_is_refused(case: str, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    text, key = CASES[case]
    (tmp_path / "bin.csv").write_bytes(b"time,speed\n\xff\xfe\x00\x01" * 4)
    (tmp_path / "large.csv").write_text("time,speed\n" + "0,1\n" * 2000)
    if "large" in case:
        monkeypatch.setattr("platoonlab._files.MAX_INPUT_BYTES", 4096)
    path = tmp_path / "s.toml"
    path.write_text(text)
    out = tmp_path / "out"
    code, lines = run_cli(["simulate", str(path), "--out", str(out)], capsys)
    assert_refused(code, lines, [str(path), key], out)


def _fifo(tmp_path: Path) -> Path:
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    return fifo


SPECIAL = {
    "a directory": (lambda p: p, "is a directory"),
    "a device": (lambda p: Path("/dev/zero"), "not a regular file"),
    "a fifo (nobody writes)": (_fifo, "not a regular file"),
    "a binary file": (lambda p: _bytes(p, bytes(range(256)) * 50), "not UTF-8"),
}


def _bytes(tmp_path: Path, data: bytes) -> Path:
    path = tmp_path / "b.toml"
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("case", sorted(SPECIAL))
def test_a_path_that_is_not_a_text_file_is_named_precisely(
        case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    make, reason = SPECIAL[case]
    path = make(tmp_path)
    out = tmp_path / "out"
    for command in (["simulate", str(path), "--out", str(out)], ["certify", str(path)]):
        code, lines = run_cli(command, capsys)
        assert_refused(code, lines, [str(path), reason], out)


def test_the_memory_limit_is_read_from_the_environment(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """A 600 s run sampled every 1 ms (6e5 samples × 6 vehicles: tens of MiB) passes the
    default limit and is refused under PLATOONLAB_MAX_MEMORY = 1M, the line naming the limit."""
    scenario = platoonlab.load_scenario("paper-constant").replace(
        duration=600.0, **{"solver.output_step": 1e-3})
    from platoonlab.scenarios._budget import check_run

    check_run(scenario)
    monkeypatch.setenv("PLATOONLAB_MAX_MEMORY", "1M")
    path = tmp_path / "s.toml"
    path.write_text(scenario.to_toml())
    code, lines = run_cli(["simulate", str(path), "--out", str(tmp_path / "out")], capsys)
    line = assert_refused(code, lines, [str(path), "duration", "1 MiB"], tmp_path / "out")
    assert "PLATOONLAB_MAX_MEMORY" in line
    monkeypatch.setenv("PLATOONLAB_MAX_MEMORY", "lots")
    code, lines = run_cli(["simulate", str(path), "--out", str(tmp_path / "out")], capsys)
    assert_refused(code, lines, ["PLATOONLAB_MAX_MEMORY"], tmp_path / "out")


ABSURD: dict[str, tuple[str, str, str]] = {
    # name: (file text, the key the line must name, what it must say); each was a traceback
    # (MemoryError, LinAlgError, OverflowError) in certify or compare
    "subnormal lag": (FOLLOWERS + "[actuator]\nlag = 1e-320\n", "actuator.lag", "subnormal"),
    "subnormal mass": (FOLLOWERS + "[vehicle]\nmass = 1e-320\n", "vehicle.mass", "subnormal"),
    "huge speed": (FOLLOWERS + "[leader]\nspeed = 1e308\n", "leader.speed", "at most 1e+12"),
    "huge weight": ('[followers]\ncount = 4\n[topology]\nkind = "matrix"\nadjacency = '
                    "[[0,0,0,0],[1e308,0,0,0],[0,1,0,0],[0,0,1,0]]\npinning = [1,0,0,0]\n",
                    "topology.adjacency[1]", "at most 1e+12"),
    "delay over an hour": (FOLLOWERS + '[delay]\nkind = "constant"\nvalue = 7200.0\n',
                           "delay.value", "<= 3600 s"),
    "delay table over an hour": (FOLLOWERS + '[delay]\nkind = "table"\ntimes = [0.0]\n'
                                 "values = [4000.0]\n", "delay.values", "<= 3600 s"),
    "random delay draws": (FOLLOWERS + '[delay]\nkind = "random"\nhigh = 0.1\n'
                           "interval = 1e-9\n", "delay.interval", "at most 10,000,000"),
    "followers beyond memory": ("[followers]\ncount = 9223372036854775807\n",
                                "followers.count", "4 GiB"),
}


@pytest.mark.parametrize("command", ["certify", "compare"])
@pytest.mark.parametrize("case", sorted(ABSURD))
def test_values_no_platoon_takes_are_refused_by_every_command(
        case: str, command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text, key, reason = ABSURD[case]
    path = tmp_path / "s.toml"
    path.write_text(text)
    code, lines = run_cli([command, str(path)], capsys)
    assert_refused(code, lines, [str(path), key, reason], None)


LAW_OFF_EQUILIBRIUM = {
    "raises": "import math\n\ndef law(p, t, x, v, a, gap, v_ahead, pred, leader):\n"
              "    return p.kp * math.sqrt(gap - 20.0) + p.kd * (v_ahead - v)\n",
    "returns nan": "def law(p, t, x, v, a, gap, v_ahead, pred, leader):\n"
                   "    if 20.5 < gap < 21.5:\n        return float('nan')\n"
                   "    return p.kp * (gap - 20.0) + p.kd * (v_ahead - v)\n",
}


@pytest.mark.parametrize("case", sorted(LAW_OFF_EQUILIBRIUM))
def test_a_law_failing_where_its_linearisation_probes_it_is_one_line(
        case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Fine at the equilibrium, so the loader accepts it; raising or NaN at the central
    differences of the linearisation is an error on controller.law naming the inputs."""
    (tmp_path / "law.py").write_text(LAW_OFF_EQUILIBRIUM[case])
    text = platoonlab.load_scenario("paper-varying").to_toml()
    start = text.index("[controller]")
    end = text.index("\n[", start + 1)
    text = (text[:start] + '[controller]\nkind = "custom"\nlaw = "law.py:law"\n\n'
            "[controller.parameters]\nkp = 0.2\nkd = 0.7\n" + text[end:])
    path = tmp_path / "s.toml"
    path.write_text(text)
    code, lines = run_cli(["-q", "certify", str(path)], capsys)  # -q: no note of the work
    what = "raised ValueError" if case == "raises" else "returned nan"
    assert_refused(code, lines, [str(path), "controller.law", what,
                                 "when linearised around the platoon's equilibrium"], None)


def test_an_async_law_is_one_line_and_no_never_awaited_warning(tmp_path: Path) -> None:
    import gc
    import warnings

    from platoonlab.errors import ScenarioError

    (tmp_path / "law.py").write_text("async def law(p, t, x, v, a, gap, v_ahead, pred, leader):\n"
                                     "    return 0.0\n")
    text = platoonlab.load_scenario("paper-varying").to_toml()
    start = text.index("[controller]")
    end = text.index("\n[", start + 1)
    path = tmp_path / "s.toml"
    path.write_text(text[:start] + '[controller]\nkind = "custom"\nlaw = "law.py:law"\n'
                    + text[end:])
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        with pytest.raises(ScenarioError, match="returned a coroutine, not a number"):
            platoonlab.load_scenario(path)
        gc.collect()
    assert not [w for w in seen if "never awaited" in str(w.message)]


def test_a_csv_speed_table_is_held_to_the_same_magnitudes_as_a_toml_one(tmp_path: Path) -> None:
    """``[leader.profile] kind = "csv"`` with a speed of 1e300 ran (step_underflow, NaN
    metrics, output written) where the same table inline is refused."""
    from platoonlab.errors import ScenarioError
    from platoonlab.scenarios import load_scenario

    (tmp_path / "huge.csv").write_text("time,speed\n0,20\n5,1e300\n")
    (tmp_path / "tiny.csv").write_text("time,speed\n0,20\n5,1e-320\n")
    for name in ("huge", "tiny"):
        path = tmp_path / f"{name}.toml"
        path.write_text(f'name = "{name}"\n[leader.profile]\nkind = "csv"\n'
                        f'file = "{name}.csv"\n')
        with pytest.raises(ScenarioError, match=f"leader.profile.file: {name}.csv line 3"):
            load_scenario(path)


def test_a_csv_speed_with_digit_grouping_is_not_a_number(tmp_path: Path) -> None:
    """Python's float() reads "2_0" as 20; a speed table takes plain numbers."""
    from platoonlab.errors import ScenarioError
    from platoonlab.scenarios import load_scenario

    (tmp_path / "grouped.csv").write_text("time,speed\n0,20\n5,2_0\n")
    path = tmp_path / "grouped.toml"
    path.write_text('name = "grouped"\n[leader.profile]\nkind = "csv"\nfile = "grouped.csv"\n')
    with pytest.raises(ScenarioError, match="grouped.csv line 3: '?2_0'? is not a number"):
        load_scenario(path)
