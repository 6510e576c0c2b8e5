"""Where a custom control law comes from: its reference, its loading and its checks (issue 22).

``[controller] law`` names a function ``law(p, t, x, v, a, gap, v_ahead, pred, leader)``:

- ``"my_law.py:ploeg_like"``: a file, relative to the scenario file (or absolute);
- ``"package.module:function"``: an importable module;
- in Python, the function object itself (``scenario.replace(**{"controller.law": fn})``).

A :class:`LawReference` is what the scenario keeps: the text as written (a file's absolute
path), and what it resolved to. A file's *text* travels with the reference (a Dask worker,
or a run after the file was edited, runs the version the scenario was read with: nothing
mixes versions), and its SHA-256 digest keys numba's cache of the compiled law, so that an
edited law is compiled afresh and an unchanged one is loaded.

Loading a file executes it as a module named after its digest (``platoonlab_law_<digest>``,
registered in :data:`sys.modules`, so that the function pickles by reference and numba's
cache key is the same in every process). Nothing here imports numba.
"""

from __future__ import annotations

import dis
import hashlib
import importlib
import importlib.util
import inspect
import linecache
import math
import numbers
import sys
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from platoonlab._files import input_problem, read_input_text
from platoonlab.errors import shorten

LAW_ARGUMENTS = ("p", "t", "x", "v", "a", "gap", "v_ahead", "pred", "leader")
"""The arguments of a custom law, in order."""
LAW_SIGNATURE = f"law({', '.join(LAW_ARGUMENTS)})"

__all__ = ["LAW_ARGUMENTS", "LAW_SIGNATURE", "LawCheck", "LawReference", "LawSourceError",
           "check_law", "law_reference"]


class LawSourceError(Exception):
    """A custom law that cannot be used: ``reason`` says why, naming the file and function
    (the scenario reader turns it into a one-line error on ``controller.law``)."""

    def __init__(self, reason: str, key: str = "law") -> None:
        super().__init__(reason)
        self.reason = reason
        self.key = key


class LawReference(str):
    """A custom law's ``[controller] law`` as written, with what it resolved to.

    It *is* the text (a ``str``: it is written to TOML and JSON as such); two references are
    equal when their texts and their source digests are.

    Attributes
    ----------
    origin : {"file", "module", "function"}
    location : str
        The file's absolute path, the module's name, or the function's module.
    function_name : str
    source : str
        The file's text (``"file"`` only; else empty).
    digest : str
        SHA-256 of the source the function is defined in.
    """

    origin: str
    location: str
    function_name: str
    source: str
    digest: str
    _function: Callable[..., Any] | None

    def __new__(cls, text: str, origin: str, location: str, function_name: str, source: str,
                digest: str, function: Callable[..., Any] | None = None) -> LawReference:
        self = super().__new__(cls, text)
        self.origin = origin
        self.location = location
        self.function_name = function_name
        self.source = source
        self.digest = digest
        self._function = function
        return self

    def __eq__(self, other: object) -> bool:
        if isinstance(other, LawReference):
            return str(self) == str(other) and self.digest == other.digest
        return str.__eq__(self, other)

    def __ne__(self, other: object) -> bool:
        return not self == other

    def __hash__(self) -> int:
        return hash((str(self), self.digest))

    def __reduce__(self) -> tuple[Any, ...]:
        keep = self._function if self.origin == "function" else None
        return (LawReference, (str(self), self.origin, self.location, self.function_name,
                               self.source, self.digest, keep))

    @property
    def display(self) -> str:
        """``file.py:function`` (the file's name only) or ``module:function``, for messages."""
        where = Path(self.location).name if self.origin == "file" else self.location
        return f"{where}:{self.function_name}"

    @property
    def stamp(self) -> int:
        """The digest as a 60-bit integer (part of the compiled law's cache key)."""
        return int(self.digest[:15], 16)

    def function(self) -> Callable[..., Any]:
        """The law's Python function (a file is executed once per process and digest)."""
        if self._function is None:
            self._function = _resolve(self)
        return self._function


def _digest(text: str | bytes) -> str:
    data = text.encode("utf-8") if isinstance(text, str) else text
    return hashlib.sha256(data).hexdigest()


def _plain_function(value: Any, where: str) -> Callable[..., Any]:
    """``value`` as a plain Python function (a numba dispatcher's ``py_func``)."""
    value = getattr(value, "py_func", value)
    if not inspect.isfunction(value):
        raise LawSourceError(f"{where} is a {type(value).__name__}, not a function "
                             f"{LAW_SIGNATURE}")
    return value  # type: ignore[no-any-return]


def _error_line(exc: BaseException, filename: str) -> str:
    """``Type: message (line N)`` of an exception raised in ``filename``."""
    line = getattr(exc, "lineno", None) if isinstance(exc, SyntaxError) else None
    if line is None:
        frames = [f for f in traceback.extract_tb(exc.__traceback__) if f.filename == filename]
        line = frames[-1].lineno if frames else None
    text = shorten(f"{type(exc).__name__}: {exc}", 160)
    return text + (f" (line {line})" if line else "")


def _load_file(path: str, source: str, digest: str) -> Any:
    """The module of the law file ``path`` with text ``source``, executed once per digest."""
    name = f"platoonlab_law_{digest[:16]}"
    module = sys.modules.get(name)
    if module is not None:
        return module
    spec = importlib.util.spec_from_loader(name, loader=None, origin=path)
    assert spec is not None
    module = importlib.util.module_from_spec(spec)
    module.__file__ = path
    linecache.cache[path] = (len(source), None, source.splitlines(True), path)
    sys.modules[name] = module
    try:
        exec(compile(source, path, "exec"), module.__dict__)
    except BaseException as exc:
        del sys.modules[name]
        if isinstance(exc, KeyboardInterrupt):
            raise
        raise LawSourceError(f"{Path(path).name}: running it raised "
                             f"{_error_line(exc, path)}") from None
    return module


def _resolve(ref: LawReference) -> Callable[..., Any]:
    """The function a reference names (its file executed, or its module imported)."""
    if ref.origin == "file":
        module = _load_file(ref.location, ref.source, ref.digest)
        where = Path(ref.location).name
    else:
        try:
            module = importlib.import_module(ref.location)
        except Exception as exc:  # the user's module may raise anything while importing
            raise LawSourceError(f"cannot import {ref.location} "
                                 f"({shorten(f'{type(exc).__name__}: {exc}', 160)})") from None
        where = ref.location
    names = [k for k, v in vars(module).items()
             if inspect.isfunction(getattr(v, "py_func", v)) and not k.startswith("_")]
    if not hasattr(module, ref.function_name):
        listed = ", ".join(names[:8]) or "no functions"
        raise LawSourceError(f"{where} has no function {ref.function_name!r} "
                             f"(it defines: {listed})")
    return _plain_function(getattr(module, ref.function_name), f"{where}:{ref.function_name}")


def _split(text: str) -> tuple[str, str]:
    location, sep, function = text.rpartition(":")
    if not sep or not location or not function.isidentifier():
        raise LawSourceError(f"must be \"file.py:function\" or \"package.module:function\", "
                             f"got {shorten(repr(text))}")
    return location, function


def _is_file(location: str) -> bool:
    return location.endswith(".py") or "/" in location or "\\" in location


def law_reference(value: Any, base_dir: Path) -> LawReference:
    """The :class:`LawReference` of a ``[controller] law`` value, resolved and signature-checked.

    Parameters
    ----------
    value : str, LawReference or function
        ``"file.py:function"`` (relative to ``base_dir``), ``"package.module:function"``, a
        reference already resolved (returned as it is), or a Python function.
    base_dir : Path
        Directory a relative file name refers to (the scenario file's).

    Raises
    ------
    LawSourceError
        A missing file, module or function, code that fails to run, or a wrong signature.
    """
    if isinstance(value, LawReference):
        return value
    if callable(value) and not isinstance(value, str):
        fn = _plain_function(value, shorten(repr(value)))
        try:
            code_text = inspect.getsource(fn)
        except (OSError, TypeError):
            code_text = repr((fn.__code__.co_code, fn.__code__.co_consts))
        ref = LawReference(f"{fn.__module__}:{fn.__qualname__}", "function", fn.__module__,
                           fn.__name__, "", _digest(code_text), fn)
    elif isinstance(value, str):
        location, function = _split(value)
        if _is_file(location):
            path = Path(location)
            path = (path if path.is_absolute() else base_dir / path).resolve()
            problem = input_problem(path)
            if problem is not None:
                raise LawSourceError(f"{location}: {problem} ({path})")
            text = read_input_text(path, str(path), "controller.law")
            ref = LawReference(f"{path}:{function}", "file", str(path), function, text,
                               _digest(text))
        else:
            ref = LawReference(value, "module", location, function, "", "")
            fn = ref.function()
            module_file = getattr(sys.modules[location], "__file__", None)
            body = (Path(module_file).read_bytes() if module_file and Path(module_file).is_file()
                    else repr((fn.__code__.co_code, fn.__code__.co_consts)).encode())
            ref = LawReference(value, "module", location, function, "", _digest(body), fn)
    else:
        raise LawSourceError(f"must be \"file.py:function\", \"package.module:function\" or a "
                             f"Python function, got {shorten(repr(value))}")
    check_signature(ref)
    return ref


def check_signature(ref: LawReference) -> None:
    """Raise a :class:`LawSourceError` unless the law takes the nine arguments of
    :data:`LAW_SIGNATURE`, positionally, with no defaults and no ``*args``."""
    fn = ref.function()
    params = list(inspect.signature(fn).parameters.values())
    plain = all(p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
                and p.default is p.empty for p in params)
    if len(params) != len(LAW_ARGUMENTS) or not plain:
        got = ", ".join(str(p) for p in params)
        raise LawSourceError(f"{ref.display} takes ({got}); a law takes {LAW_SIGNATURE} "
                             "(nine positional arguments)")


# --- the parameters a law reads -------------------------------------------------------------
def _attributes_of_first_argument(fn: Callable[..., Any]) -> tuple[set[str], bool]:
    """(names read as ``p.name`` in the law's code, whether ``p`` is also used otherwise,
    e.g. passed to a helper: then the names it reads cannot all be seen)."""
    code = fn.__code__
    first = code.co_varnames[0] if code.co_argcount else None
    names: set[str] = set()
    escapes = False
    instructions = list(dis.get_instructions(code))
    for k, ins in enumerate(instructions):
        if ins.opname.startswith("LOAD_FAST") and ins.argval == first:
            nxt = instructions[k + 1] if k + 1 < len(instructions) else None
            if nxt is not None and nxt.opname in ("LOAD_ATTR", "LOAD_METHOD"):
                names.add(str(nxt.argval))
            else:
                escapes = True
    return names, escapes


class _MissingParameter(Exception):
    pass


class _RecordingParameters:
    """The parameters as the law reads them in Python (``p.kp``), remembering what it read."""

    _values: dict[str, float]
    read: set[str]

    def __init__(self, values: Mapping[str, float]) -> None:
        object.__setattr__(self, "_values", dict(values))
        object.__setattr__(self, "read", set())

    def __getattr__(self, name: str) -> float:
        if name.startswith("__"):
            raise AttributeError(name)
        if name not in self._values:
            raise _MissingParameter(name)
        self.read.add(name)
        return self._values[name]


@dataclass(frozen=True)
class LawCheck:
    """What probing a law at an operating point found.

    Attributes
    ----------
    value : float
        The law's output there (m/s² or m/s³).
    read : tuple of str
        The parameters it reads (its code, and the probe).
    unsure : bool
        ``p`` is passed on (to a helper): the parameters it reads may not all be seen.
    """

    value: float
    read: tuple[str, ...]
    unsure: bool


def law_value(ref: LawReference, fn: Any, parameters: Any, inputs: tuple[Any, ...],
              where: str) -> float:
    """``fn(parameters, *inputs)``, the law ``ref`` run once in Python, as a finite float.

    Raises
    ------
    LawSourceError
        On ``controller.law``: the law raised (the exception and its line, then ``where``),
        returned what is not a number (an async law's coroutine is closed, so Python warns
        nothing more), or returned NaN or ±inf (then ``where``). ``KeyboardInterrupt``
        propagates, and so does a missing parameter of :func:`check_law`'s probe.
    """
    try:
        value = fn(parameters, *inputs)
    except (KeyboardInterrupt, _MissingParameter):
        raise
    except BaseException as exc:  # the user's code may raise anything, sys.exit() too
        raise LawSourceError(f"{ref.display} raised "
                             f"{_error_line(exc, fn.__code__.co_filename)} {where}") from None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        if inspect.iscoroutine(value):
            value.close()
        raise LawSourceError(f"{ref.display} returned a {type(value).__name__}, not a number")
    if not math.isfinite(float(value)):
        raise LawSourceError(f"{ref.display} returned {float(value)} {where}")
    return float(value)


def check_law(ref: LawReference, parameters: Mapping[str, float],
              inputs: tuple[Any, ...]) -> LawCheck:
    """Run the law once in Python with ``parameters`` at ``inputs`` (``t, x, v, a, gap,
    v_ahead, pred, leader``) and check what it reads and returns.

    Raises
    ------
    LawSourceError
        On ``controller.parameters`` for a parameter the law reads that is not given, or one
        given that it never reads; on ``controller.law`` for an exception in the law or a
        result that is not a finite number.
    """
    fn = ref.function()
    read, unsure = _attributes_of_first_argument(fn)
    probe = _RecordingParameters(parameters)
    try:
        value = law_value(ref, fn, probe, inputs, "when run at the platoon's equilibrium")
    except _MissingParameter as exc:
        given = ", ".join(parameters) or "none"
        raise LawSourceError(f"{ref.display} reads p.{exc.args[0]}, which is not given "
                             f"(given: {given})", "parameters") from None
    missing = sorted(read - set(parameters))
    if missing:
        raise LawSourceError(f"{ref.display} reads p.{missing[0]}, which is not given "
                             f"(given: {', '.join(parameters) or 'none'})", "parameters")
    seen = read | probe.read
    unused = [name for name in parameters if name not in seen]
    if unused and not unsure:
        raise LawSourceError(f"{ref.display} never reads p.{unused[0]}",
                             f"parameters.{unused[0]}")
    return LawCheck(value, tuple(sorted(seen)), unsure)
