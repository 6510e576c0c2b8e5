"""Text on a terminal that cannot show every character (``LANG=C``: ASCII only).

The CLI's lines use a few non-ASCII symbols (``m/s³``, ``‖e‖∞``, ``τ``, ``ω``). Where stdout
or stderr cannot encode one, it is written as an ASCII spelling (``m/s^3``, ``||e||inf``,
``tau``, ``w``) or ``?``, rather than ending the command with a ``UnicodeEncodeError``.

The streams of a command are also guarded here: a failure to write stdout (a closed pipe)
is told apart from a failure to write a file (:func:`guarded_stdout`), and Python's warnings
are shown as one line each (:func:`warnings_as_lines`).
"""

from __future__ import annotations

import codecs
import contextlib
import io
import logging
import os
import sys
import warnings
from collections.abc import Iterable, Iterator
from typing import Any, TextIO, cast

ASCII_SPELLINGS = {
    "²": "^2", "³": "^3", "⁵": "^5", "⁻": "^-", "¹": "^1", "‖": "||", "∞": "inf",
    "τ": "tau", "ω": "w", "β": "beta", "μ": "mu", "θ": "theta", "λ": "lambda", "Δ": "D",
    "−": "-", "–": "-", "—": "-", "×": "x", "·": "*", "…": "...", "≤": "<=", "≥": ">=",
    "→": "->", "←": "<-", "≈": "~", "±": "+/-", "°": " deg", "∑": "sum", "√": "sqrt",
    "§": "Sec. ", "“": '"', "”": '"', "‘": "'", "’": "'",
}
"""ASCII spellings of the symbols the CLI writes; anything else becomes ``?``."""

ERRORS = "platoonlab-ascii"
"""The codec error handler registered by this module."""


def _spell(exc: UnicodeError) -> tuple[str, int]:
    if not isinstance(exc, UnicodeEncodeError):
        raise exc
    text = exc.object[exc.start:exc.end]
    return "".join(ASCII_SPELLINGS.get(ch, "?") for ch in text), exc.end


codecs.register_error(ERRORS, _spell)


_FAILING = ("strict", "surrogateescape")
"""Error handlers that raise on a character the encoding lacks (``surrogateescape``: the
C locale's default for stdout)."""


def ascii_safe_streams() -> None:
    """Make ``sys.stdout`` and ``sys.stderr`` spell what their encoding cannot hold (nothing
    changes for a UTF-8 stream)."""
    for stream in (sys.stdout, sys.stderr):
        if not isinstance(stream, io.TextIOWrapper) or not stream.encoding:
            continue
        if codecs.lookup(stream.encoding).name == "utf-8" or stream.errors not in _FAILING:
            continue
        stream.reconfigure(errors=ERRORS)


class StdoutError(OSError):
    """Writing the command's results to stdout failed (a closed pipe, a full disk): not one of
    the command's files."""


@contextlib.contextmanager
def _as_stdout_error() -> Iterator[None]:
    try:
        yield
    except StdoutError:
        raise
    except OSError as exc:
        raise StdoutError(exc.errno, exc.strerror or str(exc)) from exc


class _GuardedStdout:
    """A text stream whose failed writes and flushes raise :class:`StdoutError`."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def write(self, text: str) -> int:
        with _as_stdout_error():
            return self.stream.write(text)

    def writelines(self, lines: Iterable[str]) -> None:
        with _as_stdout_error():
            self.stream.writelines(lines)

    def flush(self) -> None:
        with _as_stdout_error():
            self.stream.flush()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stream, name)


@contextlib.contextmanager
def guarded_stdout() -> Iterator[None]:
    """``sys.stdout`` for the block: a write that fails (and the flush at the block's end)
    raises :class:`StdoutError`, which the CLI tells from a failure to write a file.

    Once stdout has failed, the process's own stdout is pointed at ``/dev/null``: the
    interpreter's flush at exit would fail again and print a traceback of its own.
    """
    real = sys.stdout
    sys.stdout = cast(TextIO, _GuardedStdout(real))
    try:
        yield
        sys.stdout.flush()
    except StdoutError:
        if real is sys.__stdout__:  # not a stream a caller (a test) put in its place
            _discard_stdout()
        raise
    finally:
        sys.stdout = real


def _discard_stdout() -> None:
    """Send what the process's stdout still holds, and anything later, to ``/dev/null``."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.__stdout__.fileno())  # type: ignore[union-attr]
        os.close(devnull)
    except (AttributeError, OSError, ValueError):
        pass


@contextlib.contextmanager
def warnings_as_lines(log: logging.Logger) -> Iterator[None]:
    """Show every warning issued in the block as one line ``warning: <message>`` on ``log``
    (no file, line number or source line), each distinct message once: a warning of every
    point of a sweep, or of each point a design tries, is shown once per command."""
    shown: set[tuple[type[Warning], str]] = set()

    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: TextIO | None = None, line: str | None = None) -> None:
        text = " ".join(str(message).split())
        if (category, text) not in shown:
            shown.add((category, text))
            log.warning("warning: %s", text)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield
