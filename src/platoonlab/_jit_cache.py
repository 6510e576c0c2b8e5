"""numba's on-disk cache of platoonlab's compiled parts, kept in step with what they compile
in, and the notice a compile gives on stderr.

numba keys a ``cache=True`` function's cache on its own source file: an edit of a function
it calls from another module (a law, the vehicle model, the delay twin) would leave a stale
compiled part. Here the *source stamp* numba compares is, for a function of platoonlab, a
digest of its module and of every platoonlab module it imports, transitively (read from the
modules' import statements). An edit of the vehicle model therefore recompiles the model's
parts and nothing else; the integrator loop, which imports no model code, is kept. numba
itself replaces a stale index: nothing is deleted by hand.

:func:`install` puts the locators first in numba's list; it must run before the first
``cache=True`` function of platoonlab is decorated (every compiled module imports this one
first). Functions outside the package (a user's control law) keep numba's own locators.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import logging
import pickle
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from numba.core import caching, event
from numba.core.errors import NumbaIRAssumptionWarning

PACKAGE = Path(__file__).resolve().parent
"""The platoonlab package's folder."""


def _module_file(name: str) -> Path | None:
    """The source file of platoonlab module ``name`` (dotted), or None outside the package."""
    parts = name.split(".")
    if parts[0] != "platoonlab":
        return None
    base = PACKAGE.joinpath(*parts[1:])
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join(["platoonlab", *parts])


def _module_level_imports(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    """The import statements a module runs when imported: at module level (also inside a
    top-level ``if``/``try``), not under ``if TYPE_CHECKING:``, not inside functions (compiled
    code reads only module globals)."""
    found: list[ast.Import | ast.ImportFrom] = []
    statements = list(tree.body)
    while statements:
        node = statements.pop(0)
        if isinstance(node, ast.Import | ast.ImportFrom):
            found.append(node)
        elif isinstance(node, ast.If):
            if "TYPE_CHECKING" not in ast.unparse(node.test):
                statements.extend([*node.body, *node.orelse])
        elif isinstance(node, ast.Try):
            statements.extend([*node.body, *node.orelse, *node.finalbody,
                               *(s for h in node.handlers for s in h.body)])
    return found


@functools.cache
def _imports(path: Path) -> tuple[Path, ...]:
    """The platoonlab modules whose globals module ``path`` reads: ``import a.b`` → a.b;
    ``from a import b`` → a.b if that is a module, else a (where b is defined or re-exported)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = _module_name(path) if path.name == "__init__.py" else \
        _module_name(path).rpartition(".")[0]
    found: list[Path] = []
    for node in _module_level_imports(tree):
        if isinstance(node, ast.Import):
            targets = [_module_file(alias.name) for alias in node.names]
        else:
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            targets = []
            for alias in node.names:
                submodule = _module_file(f"{base}.{alias.name}")
                targets.append(submodule if submodule is not None else _module_file(base))
        found.extend(t for t in targets if t is not None and t != path)
    return tuple(sorted(set(found)))


@functools.cache
def dependency_digest(path: Path) -> str:
    """Digest of module ``path`` and of every platoonlab module it imports, transitively."""
    seen: set[Path] = set()
    frontier = [path]
    while frontier:
        current = frontier.pop()
        if current in seen:
            continue
        seen.add(current)
        frontier.extend(_imports(current))
    h = hashlib.sha256()
    for f in sorted(seen):
        h.update(str(f.relative_to(PACKAGE)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _in_package(py_file: str) -> bool:
    try:
        Path(py_file).resolve().relative_to(PACKAGE)
    except ValueError:
        return False
    return True


class _DependencyStamp:
    """Mixin: the source stamp of a platoonlab function is :func:`dependency_digest`."""

    _py_file: str

    def get_source_stamp(self) -> str:
        return dependency_digest(Path(self._py_file).resolve())

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if not _in_package(py_file):
            return None
        return super().from_function(py_func, py_file)  # type: ignore[misc]


class UserDirectoryLocator(_DependencyStamp, caching.UserProvidedCacheLocator):
    """``NUMBA_CACHE_DIR`` set: the cache there, stamped with the dependency digest."""


class InTreeLocator(_DependencyStamp, caching.InTreeCacheLocator):
    """The cache in the package's ``__pycache__``, stamped with the dependency digest."""


class UserWideLocator(_DependencyStamp, caching.UserWideCacheLocator):
    """A read-only installation: the user-wide cache folder, stamped likewise."""


class _CompileNotice(event.Listener):
    """Prints its notice when numba starts its first compile inside the block (a load from
    numba's cache compiles nothing and prints nothing)."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.printed = False

    def on_start(self, ev: event.Event) -> None:
        if not self.printed:
            self.printed = True
            print(self.text, file=sys.stderr, flush=True)

    def on_end(self, ev: event.Event) -> None:
        pass


@contextmanager
def compile_notice(what: str, seconds: float) -> Iterator[None]:
    """Announce on stderr, once, a compile of ``what`` when one starts inside the block: what
    is compiled, that it happens once per machine, and about how long (``seconds`` of CPU,
    measured on the project's machine)."""
    listener = _CompileNotice(f"platoonlab: compiling {what} (once per machine, about "
                              f"{seconds:.0f} s; later runs load it from the cache)")
    with warnings.catch_warnings():
        # numba's internal "pedantic check" warnings about its own SSA pass
        warnings.simplefilter("ignore", NumbaIRAssumptionWarning)
        with event.install_listener("numba:compile", listener):
            yield


def _scipy_present() -> None:
    """numba's BLAS probe without the import: raise ImportError if SciPy is not installed."""
    if importlib.util.find_spec("scipy") is None:
        raise ImportError("scipy 0.16+ is required for linear algebra")


@functools.cache
def defer_blas_probe() -> None:
    """Let numba set up its compiler without importing ``scipy.linalg``; call before the
    first compiled part is loaded.

    The first load of compiled code in a process imports ``numba.np.arraymath``, which
    probes at import time whether a BLAS is available by importing
    ``scipy.linalg.cython_blas``: about 0.22 s of CPU (``scipy.linalg`` and its submodules),
    plus the spin of the OpenBLAS threads SciPy's own BLAS starts, in every process that
    simulates, although no compiled part of platoonlab calls BLAS. Here that probe, during
    that one import only, asks whether SciPy is installed (the answer it records,
    ``_HAVE_BLAS``, is what the probe would give). numba's real probe is put back at once:
    a function compiled later that calls ``np.dot`` or ``np.linalg`` imports
    ``scipy.linalg.cython_blas`` and checks it as before. Nothing is done if
    ``numba.np.arraymath`` is already imported, or if numba's probe is not where numba 0.68
    keeps it.
    """
    if "numba.np.arraymath" in sys.modules:
        return
    from numba.np import linalg
    probe = getattr(linalg, "ensure_blas", None)
    if probe is None:
        return
    linalg.ensure_blas = _scipy_present
    try:
        from numba.np import arraymath
    finally:
        linalg.ensure_blas = probe
    if getattr(arraymath, "ensure_blas", None) is _scipy_present:
        arraymath.ensure_blas = probe


class _LazyFFI:
    """A ``cffi.FFI()`` made on its first use (attribute access), standing in for it."""

    def __init__(self, make: Any) -> None:
        self.__dict__["_make"] = make

    def __getattr__(self, name: str) -> Any:
        real = self.__dict__.get("_real")
        if real is None:
            real = self.__dict__["_real"] = self.__dict__["_make"]()
        return getattr(real, name)


@functools.cache
def defer_cffi_setup() -> None:
    """Let numba set up its typing without making a ``cffi.FFI``; call before the first
    compiled part is loaded.

    numba's typing context imports ``numba.core.typing.cffi_utils`` when it first loads
    compiled code, and that module makes a ``cffi.FFI()`` at import time (the instance numba
    asks whether a Python object is a cffi function), which imports cffi's C parser and
    ``pycparser``: 0.06–0.12 s of CPU in every process that simulates, although no part of
    platoonlab hands numba a cffi object. Here, during that one import, ``cffi.FFI`` makes a
    :class:`_LazyFFI`, which makes the real instance the first time numba uses it; then
    ``cffi.FFI`` is cffi's class again. Nothing is done if the module is already imported
    or cffi is not installed (numba then supports no cffi either).
    """
    if "numba.core.typing.cffi_utils" in sys.modules:
        return
    try:
        import cffi
    except ImportError:
        return
    real = cffi.FFI
    cffi.FFI = lambda: _LazyFFI(real)  # type: ignore[assignment,misc]
    try:
        import numba.core.typing.cffi_utils  # noqa: F401
    finally:
        cffi.FFI = real  # type: ignore[misc]


DAMAGED = (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError,
           ImportError, IndexError, KeyError)
"""What unpickling a truncated or overwritten cache file raises."""
_WARNED: list[str] = []


def _tolerant(load: Any, miss: Any, what: str) -> Any:
    """numba's ``load`` of a cache file, a damaged file (truncated, overwritten: numba let
    the unpickling error through, a traceback and exit 1) read as a miss: the part is
    compiled again and its file rewritten, with one warning."""

    @functools.wraps(load)
    def wrapper(self: Any, *args: Any) -> Any:
        try:
            return load(self, *args)
        except DAMAGED as exc:
            path = getattr(self, "_index_path", "") if what == "index" else ""
            # once per process: a damaged cache has many damaged files
            level = logging.DEBUG if _WARNED else logging.WARNING
            _WARNED.append(path)
            logging.getLogger("platoonlab").log(
                level, "numba's cache %s %s is damaged (%s): compiling again (about a minute "
                "for the whole cache), its files are rewritten", what,
                path or f"of {getattr(self, '_index_name', 'a function')}",
                type(exc).__name__)
            return miss

    wrapper._platoonlab_tolerant = True  # type: ignore[attr-defined]
    return wrapper


def install() -> None:
    """Put the dependency-stamped locators first in numba's list of cache locators, and read
    a damaged cache file as a miss (:func:`_tolerant`)."""
    impl = caching.CacheImpl
    ours = [UserDirectoryLocator, InTreeLocator, UserWideLocator]
    if impl._locator_classes[:len(ours)] != ours:
        impl._locator_classes = [*ours, *(c for c in impl._locator_classes if c not in ours)]
    files = caching.IndexDataCacheFile
    if not getattr(files._load_index, "_platoonlab_tolerant", False):
        files._load_index = _tolerant(files._load_index, {}, "index")  # type: ignore[method-assign]
    if not getattr(files.load, "_platoonlab_tolerant", False):
        files.load = _tolerant(files.load, None, "file")  # type: ignore[method-assign]


install()
