"""``certify`` runs the time-varying LMI criteria for a time-varying delay (issue 16), shows
progress when it is long, and the ``simulate`` headline says where its string amplification
comes from beside the controller's frequency-domain string gain."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest

import platoonlab
from platoonlab.cli._main import main
from platoonlab.stability import certify_scenario


def _small_varying(tmp_path: Path) -> Path:
    """paper-varying (0.085|sin t|, h = 0.085) with 2 followers: the same checks, faster."""
    sc = platoonlab.load_scenario("paper-varying").replace(**{
        "followers.positions": [50.0, 30.0], "followers.speeds": [0.0, 0.0]})
    path = tmp_path / "small-varying.toml"
    path.write_text(sc.to_toml(), encoding="utf-8")
    return path


def _check_bounds(d: dict, tau: float) -> None:
    crit = {c["criterion"]: c for c in d["criteria"]}
    assert set(crit) == {"jensen", "wirtinger"}
    for name, c in crit.items():
        assert c["status"] == "ok" and c["h"] == pytest.approx(0.085)
        # a bound for every delay with τ' <= h covers the constant delays up to it as well:
        # it cannot exceed the exact constant-delay margin (an independent computation)
        assert 0.0 < c["tau"] < d["exact_margin"]
        assert d["covered"][name] is (tau <= c["tau"])
    assert crit["wirtinger"]["tau"] >= crit["jensen"]["tau"]
    # the existing keys are kept
    assert {"exact_margin", "theorem1", "theorem2"} <= set(d["covered"])


def test_certify_json_has_time_varying_criteria(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["certify", str(_small_varying(tmp_path)), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["constant"] is False
    _check_bounds(d, d["tau"])


def test_certify_criterion_chooses(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["certify", str(_small_varying(tmp_path)), "--json",
                 "--criterion", "jensen"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [c["criterion"] for c in d["criteria"]] == ["jensen"]
    assert "wirtinger" not in d["covered"]


def test_certify_help_lists_criteria(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["certify", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in ("jensen", "wirtinger", "bessel-legendre", "theorem2"):
        assert name in text


@pytest.mark.slow
def test_paper_varying_is_covered_by_the_time_varying_criteria() -> None:
    cert = certify_scenario(platoonlab.load_scenario("paper-varying"))
    d = cert.to_dict()
    _check_bounds(d, 0.085)
    assert d["covered"]["jensen"] is True and d["covered"]["wirtinger"] is True


def test_progress_is_logged_once_long(caplog: pytest.LogCaptureFixture,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    from platoonlab.stability import _progress

    monkeypatch.setattr(_progress, "PROGRESS_AFTER", 0.0)  # every stage counts as "long"
    sc = platoonlab.load_scenario("paper-constant")
    with caplog.at_level(logging.INFO, logger="platoonlab.stability"):
        certify_scenario(sc)
    stages = [r.getMessage() for r in caplog.records if r.name == "platoonlab.stability"]
    assert any("exact delay margin" in m for m in stages)
    assert any("Theorem 2" in m for m in stages)
    assert stages[-1].startswith("certify paper-constant: done")


def _string_gain_on_a_grid(tau: float, beta: float) -> float:
    """sup_ω |q e^{-jωτ} / ((jω)³ + q e^{-jωτ})| of the predecessor graph on a dense grid
    (q = β s² + s + 1): the transfer function written out here, not the library's."""
    w = np.geomspace(1e-3, 1e2, 200_000)
    s = 1j * w
    q = beta * s**2 + s + 1.0
    e = np.exp(-s * tau)
    return float(np.max(np.abs(q * e / (s**3 + q * e))))


def test_simulate_headline_labels_both_string_figures(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    sc = platoonlab.load_scenario("paper-constant").replace(
        **{"topology.kind": "predecessor", "duration": 5.0, "delay.value": 0.05})
    path = tmp_path / "pf.toml"
    path.write_text(sc.to_toml(), encoding="utf-8")
    main(["simulate", str(path), "--out", str(tmp_path / "out")])
    text = capsys.readouterr().out
    run_line = next(line for line in text.splitlines() if "string amplification" in line)
    assert "of this run" in run_line and "initial offsets" in run_line
    assert "not a property of the controller" in run_line
    freq = next(line for line in text.splitlines() if "frequency-domain string gain" in line)
    printed = float(freq.split(": ")[1].split()[0])
    assert printed == pytest.approx(_string_gain_on_a_grid(0.05, 4.0), rel=1e-3)
