"""Hostile sweep files and options: refused before anything is written to ``--out``."""

from __future__ import annotations

import http.server
import socket
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from hostile_cli import assert_refused, run_cli

BASE = 'base = "paper-constant"\n'
GRID = BASE + "[grid]\n"

CASES: dict[str, tuple[str, str]] = {
    "deep nesting": (BASE + "a = " + "[" * 5000 + "]" * 5000 + "\n", ""),
    "not toml": ("base = \n", ""),
    "key without a dot: unknown": (GRID + '"nosuch" = [1.0]\n', "nosuch"),
    "key without a dot: a table": (GRID + '"controller" = [1.0]\n', "controller"),
    "key without a dot: bad duration": (GRID + '"duration" = [-1.0]\n', '"duration"'),
    "key without a dot: bad seed": (GRID + '"seed" = [-1]\n', '"seed"'),
    "key without a dot: source": (GRID + '"source" = ["x"]\n', "source"),
    "empty key": (GRID + '"" = [1.0]\n', 'grid.""'),
    "key with empty part": (GRID + '"controller..beta" = [1.0]\n', "controller..beta"),
    "random key without a dot": (BASE + '[random]\nsamples = 2\n"duration" = '
                                 "{ uniform = [-2.0, -1.0] }\n", '"duration"'),
    "unknown kind": (GRID + '"delay.kind" = ["nosuch"]\n', '"delay.kind"'),
    "memory: duration": (GRID + '"duration" = [1e12]\n', '"duration"'),
    "memory: followers": (GRID + '"followers.count" = [100000]\n', '"followers.count"'),
    "memory: output_step": (GRID + '"controller.beta" = [1.0]\n[options]\n'
                            "output_step = 1e-7\n", "options.output_step"),
    "points: grid num": (GRID + '"delay.value" = { start = 0.0, stop = 0.1, num = 1000000000 }\n',
                         '"delay.value".num'),
    "points: grid step": (GRID + '"delay.value" = { start = 0.0, stop = 1.0, step = 1e-12 }\n',
                          '"delay.value".step'),
    "points: product": (GRID + '"delay.value" = { start = 0.0, stop = 0.1, num = 2000 }\n'
                        '"controller.beta" = { start = 1.0, stop = 4.0, num = 2000 }\n',
                        "grid"),
    "points: samples": (BASE + '[random]\nsamples = 1000000000000\n'
                        '"delay.value" = { uniform = [0.0, 0.1] }\n', "random.samples"),
    "huge grid key": (GRID + '"' + "k" * 50_000 + '" = [1.0]\n', "kkkk"),
    "huge value": (GRID + '"name" = [' + '"' + "v" * 1_000_000 + '", 3]\n', '"name"'),
    "base is a directory": ('base = "."\n[grid]\n"controller.beta" = [1.0]\n', "base"),
    "base is binary": ('base = "bin.toml"\n[grid]\n"controller.beta" = [1.0]\n', "base"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_hostile_sweep_file_is_refused(case: str, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    text, key = CASES[case]
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe" * 100)
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    out = tmp_path / "out"
    code, lines = run_cli(["sweep", str(path), "--out", str(out), "--no-progress"], capsys)
    assert_refused(code, lines, [str(path), key], out)


SMALL = GRID + '"controller.beta" = [2.0, 4.0]\n[options]\nbatch_size = 1\noutput_step = 0.1\n'


def test_a_binary_or_directory_sweep_file_is_named(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    binary = tmp_path / "b.toml"
    binary.write_bytes(bytes(range(256)) * 10)
    for path, reason in ((binary, "not UTF-8"), (tmp_path, "is a directory"),
                         (Path("/dev/urandom"), "not a regular file")):
        out = tmp_path / "out"
        code, lines = run_cli(["sweep", str(path), "--out", str(out)], capsys)
        assert_refused(code, lines, [str(path), reason], out)


@pytest.mark.parametrize("workers", ["0", "-1", "two", "1.5"])
def test_workers_must_be_positive(workers: str, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "sweep.toml"
    path.write_text(SMALL)
    out = tmp_path / "out"
    code, lines = run_cli(["sweep", str(path), "--out", str(out), "--workers", workers], capsys)
    assert_refused(code, lines, ["--workers", "positive"], out)


@pytest.fixture
def http_port() -> Iterator[int]:
    """A port where an HTTP server (not a Dask scheduler) answers."""
    server = http.server.HTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.server_address[1]
    server.shutdown()
    server.server_close()


@pytest.fixture
def closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@pytest.fixture
def chatty_port() -> Iterator[int]:
    """A port where a server sends a banner at once (as SSH does): bytes that read as a huge
    Dask message length."""
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen()

    def serve() -> None:
        while True:
            try:
                conn, _ = listener.accept()
            except OSError:
                return
            conn.sendall(b"SSH-2.0-OpenSSH_9.6\r\n")
            conn.close()

    threading.Thread(target=serve, daemon=True).start()
    yield listener.getsockname()[1]
    listener.close()


@pytest.mark.parametrize("address", ["nonsense", "foo://bar:1", "tcp://127.0.0.1:99999",
                                     "tcp://:8786", "inproc://abc", "closed", "chatty"])
def test_scheduler_address_is_refused_before_anything_is_written(
        address: str, tmp_path: Path, closed_port: int, chatty_port: int,
        capsys: pytest.CaptureFixture[str]) -> None:
    address = {"closed": f"tcp://127.0.0.1:{closed_port}",
               "chatty": f"127.0.0.1:{chatty_port}"}.get(address, address)
    path = tmp_path / "sweep.toml"
    path.write_text(SMALL)
    out = tmp_path / "out"
    code, lines = run_cli(["sweep", str(path), "--out", str(out), "--scheduler", address],
                          capsys)
    assert_refused(code, lines, ["--scheduler", address[:40]], out)


def test_an_http_server_is_not_taken_for_a_scheduler(
        tmp_path: Path, http_port: int, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """The HTTP server waits for a request; the probe sends none and gives up after its
    timeout (shortened here) with one line, instead of a client reading HTTP as Dask."""
    monkeypatch.setattr("platoonlab.sweep._scheduler.PROBE_TIMEOUT", 0.5)
    path = tmp_path / "sweep.toml"
    path.write_text(SMALL)
    out = tmp_path / "out"
    address = f"tcp://127.0.0.1:{http_port}"
    code, lines = run_cli(["sweep", str(path), "--out", str(out), "--scheduler", address],
                          capsys)
    assert_refused(code, lines, [address, "no Dask scheduler answered"], out)
