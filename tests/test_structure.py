"""The architecture's own rules (issue 12), checked on the source: small records and short
argument lists, and one implementation of each of the seed's laws."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "platoonlab"
MAX_PARAMETERS = 15
MAX_FIELDS = 25


def _modules() -> list[tuple[Path, ast.Module]]:
    return [(path, ast.parse(path.read_text(), str(path))) for path in sorted(SRC.rglob("*.py"))]


def test_no_function_takes_more_than_15_parameters() -> None:
    long = []
    for path, tree in _modules():
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                a = node.args
                count = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)
                count -= 1 if a.args and a.args[0].arg in ("self", "cls") else 0
                if count > MAX_PARAMETERS:
                    long.append(f"{path.relative_to(SRC)}:{node.lineno} {node.name} ({count})")
    assert not long, long


def _record_fields(node: ast.AST) -> tuple[str, int] | None:
    """(name, field count) of a dataclass or a namedtuple(...) assignment."""
    if isinstance(node, ast.ClassDef):
        decorated = any("dataclass" in ast.unparse(d) for d in node.decorator_list)
        if decorated:
            fields = [s for s in node.body if isinstance(s, ast.AnnAssign)
                      and "ClassVar" not in ast.unparse(s.annotation)]
            return node.name, len(fields)
    if (isinstance(node, ast.Assign) and isinstance(node.value, ast.Call)
            and ast.unparse(node.value.func).endswith("namedtuple")
            and len(node.value.args) > 1 and isinstance(node.value.args[1], ast.List)):
        return ast.unparse(node.targets[0]), len(node.value.args[1].elts)
    return None


def test_no_record_type_has_more_than_25_fields() -> None:
    large = []
    for path, tree in _modules():
        for node in ast.walk(tree):
            found = _record_fields(node)
            if found and found[1] > MAX_FIELDS:
                large.append(f"{path.relative_to(SRC)} {found[0]} ({found[1]})")
    assert not large, large


@pytest.mark.parametrize(("law", "pattern", "home"), [
    # eq. (13): the acceleration-gain term of the consensus sum
    ("eq. 13", r"acceleration_gain\[i\]\s*\*\s*sa|\bka\b\s*\*\s*\(?\s*d\s*\*\s*own_acc",
     "model/_consensus.py"),
    # eq. (8): the aerodynamic resistance (k_a/m)(v+w)|v+w|
    ("eq. 8", r"\brel\s*\*\s*(np\.)?abs\(rel\)", "model/_vehicle.py"),
])
def test_each_law_of_the_seed_is_written_once(law: str, pattern: str, home: str) -> None:
    """A grep over the package finds the law in its home module and nowhere else."""
    where = sorted(str(path.relative_to(SRC)) for path in SRC.rglob("*.py")
                   if re.search(pattern, path.read_text()))
    assert where == [home], (law, where)
