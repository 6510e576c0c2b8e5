"""Atomic writes: files get the umask's permissions (like open()), and stay atomic."""

from __future__ import annotations

import os
import stat
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from platoonlab._io import atomic_path, write_json


@pytest.fixture
def umask() -> Iterator[Callable[[int], int]]:
    """``umask(mask)`` sets the process umask for the test; the old one is restored after."""
    old = os.umask(0o022)
    os.umask(old)
    try:
        yield os.umask
    finally:
        os.umask(old)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize(("mask", "expected"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_atomic_files_honour_the_umask(mask: int, expected: int, tmp_path: Path,
                                       umask: Callable[[int], int]) -> None:
    umask(mask)
    target = tmp_path / "a" / "data.bin"
    with atomic_path(target) as tmp:
        assert _mode(tmp) == expected  # already while being written
        tmp.write_bytes(b"x")
    assert _mode(target) == expected
    scratch = tmp_path / ".scratch"
    part = tmp_path / "parts" / "p.bin"
    with atomic_path(part, scratch=scratch) as tmp:
        assert tmp.parent == scratch
        tmp.write_bytes(b"y")
    assert _mode(part) == expected and part.read_bytes() == b"y"
    assert _mode(write_json(tmp_path / "m.json", {"a": 1})) == expected


def test_atomic_write_that_fails_leaves_the_old_file(tmp_path: Path, umask: Callable[[int], int]) -> None:
    umask(0o022)
    target = tmp_path / "data.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("cut off")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.txt"]  # temporary removed


def test_temporary_names_are_distinct_and_hidden(tmp_path: Path) -> None:
    target = tmp_path / "r.parquet"
    with atomic_path(target) as a, atomic_path(target) as b:
        assert a != b and a.exists() and b.exists()
        assert a.name.startswith(".r.parquet.") and a.name.endswith(".part")
        a.write_text("a")
        b.write_text("b")
    assert target.read_text() == "a"  # the last rename wins; no temporary is left
    assert [p.name for p in tmp_path.iterdir()] == ["r.parquet"]
