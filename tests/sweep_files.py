"""Sweep files shared by the sweep tests."""

from __future__ import annotations

from pathlib import Path

SMALL = """
base = "paper-constant"
[grid]
"controller.beta" = [2.0, 4.0]
"delay.value" = {{ start = 0.0, stop = 0.12, num = {num} }}
[options]
batch_size = {batch}
output_step = 0.1
"""
"""A 2 × ``num`` β–τ grid of the seed's platoon, ``batch`` points per task."""


def write_sweep(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    """Write ``text`` to ``tmp_path / name``; returns the path."""
    path = tmp_path / name
    path.write_text(text)
    return path
