"""Architecture: no import cycle among the platoonlab modules.

The import graph is read from the source with :mod:`ast`: an edge ``a → b`` for every
``import b`` / ``from b import x`` in module ``a``, where ``from b import x`` points at the
module ``b.x`` when ``x`` is a submodule and at ``b`` otherwise (relative imports resolved).
Imports under ``if TYPE_CHECKING:`` are annotations only and are not edges. An import of a
submodule does not add an edge to its parent packages (Python runs the parent's ``__init__``
first, but that is the package's own business, not a dependency of the importer).

Two graphs are checked: module-level imports only (what runs at import time), and module-level
plus deferred imports (inside functions and methods) — a deferred import that closes a circle
hides the circle from the import system but not from the design.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

import platoonlab

ROOT = Path(platoonlab.__file__).parent


def _modules() -> dict[str, tuple[Path, bool]]:
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return ((isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
            or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"))


def _imports(body: list[ast.stmt], deferred: bool) -> Iterator[ast.Import | ast.ImportFrom]:
    for stmt in body:
        if isinstance(stmt, ast.Import | ast.ImportFrom):
            yield stmt
        elif isinstance(stmt, ast.If):
            if not _is_type_checking(stmt.test):
                yield from _imports(stmt.body, deferred)
            yield from _imports(stmt.orelse, deferred)
        elif isinstance(stmt, ast.Try):
            for block in (stmt.body, *(h.body for h in stmt.handlers), stmt.orelse,
                          stmt.finalbody):
                yield from _imports(block, deferred)
        elif isinstance(stmt, ast.With | ast.For | ast.While):
            yield from _imports(stmt.body, deferred)
        elif deferred and isinstance(stmt, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            yield from _imports(stmt.body, deferred)


def import_graph(deferred: bool = False) -> dict[str, set[str]]:
    """``module -> modules it imports`` for every module of platoonlab."""
    modules = _modules()
    graph: dict[str, set[str]] = {}
    for name, (path, is_package) in modules.items():
        package = name if is_package else name.rpartition(".")[0]
        deps: set[str] = set()
        for stmt in _imports(ast.parse(path.read_text(encoding="utf-8")).body, deferred):
            if isinstance(stmt, ast.Import):
                deps |= {a.name for a in stmt.names if a.name in modules}
                continue
            base = stmt.module or ""
            if stmt.level:
                anchor = package.split(".")[:len(package.split(".")) - (stmt.level - 1)]
                base = ".".join([*anchor, *([stmt.module] if stmt.module else [])])
            for alias in stmt.names:
                if f"{base}.{alias.name}" in modules:
                    deps.add(f"{base}.{alias.name}")
                elif base in modules:
                    deps.add(base)
        graph[name] = deps - {name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def test_the_graph_is_read() -> None:
    graph = import_graph()
    assert "platoonlab.reproduce._run" in graph
    assert "platoonlab.reproduce._records" in graph["platoonlab.reproduce._run"]
    # `from platoonlab.stability import X` is an edge to the package, X a name in it
    assert "platoonlab.stability" in graph["platoonlab.reproduce._certificates"]
    # annotations only: not an edge
    assert "platoonlab.simulation" not in graph["platoonlab.plotting._trajectories"]
    assert "platoonlab.plotting" in import_graph(deferred=True)["platoonlab.simulation._result"]
    assert cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]


@pytest.mark.parametrize("deferred", [False, True], ids=["module-level", "with-deferred"])
def test_no_import_cycle(deferred: bool) -> None:
    found = cycles(import_graph(deferred))
    graph = import_graph(deferred)
    detail = [{m: sorted(graph[m] & set(c)) for m in c} for c in found]
    assert not found, detail
