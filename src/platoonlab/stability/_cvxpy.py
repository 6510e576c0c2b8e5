"""cvxpy, imported for platoonlab's LMIs without the ``scipy.stats`` it imports and never uses
here.

``import cvxpy`` (1.9) runs ``from scipy.stats import entropy`` in
``cvxpy.atoms.quantum_rel_entr``, for the numeric value of an atom of quantum information
theory. ``scipy.stats`` (its distributions) is the largest part of cvxpy's import: measured on
the project's machine, ``import cvxpy`` took 1.1–1.8 s wall with it and 0.6–0.8 s without, in
every process that solves an LMI (``certify``, ``compare``, ``design``, ``reproduce``, a
sweep's margin curves). So while
cvxpy is imported, ``scipy.stats`` is a stand-in whose ``entropy`` imports the real function
on its first call; the stand-in is removed as soon as cvxpy is loaded, and a later
``import scipy.stats`` loads SciPy's module as usual.

If SciPy's module is already loaded, or cvxpy is, nothing is stood in for. Should a cvxpy
module ask the stand-in for anything else, the partial import is discarded and cvxpy is
imported the usual way: the result is the same, only slower.

The LMI modules import cvxpy from here: ``from platoonlab.stability._cvxpy import cvxpy as
cp``.
"""

from __future__ import annotations

import importlib
import sys
import types
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

STATS = "scipy.stats"


def _entropy(*args: Any, **kwargs: Any) -> Any:
    """:func:`scipy.stats.entropy`, imported on the first call."""
    from scipy.stats import entropy

    return entropy(*args, **kwargs)


@contextmanager
def _stats_stand_in() -> Iterator[None]:
    """``scipy.stats`` is a module holding only ``entropy`` inside the block."""
    import scipy

    stand_in = types.ModuleType(STATS, "stand-in for scipy.stats while cvxpy is imported")
    stand_in.entropy = _entropy  # type: ignore[attr-defined]
    sys.modules[STATS] = stand_in
    try:
        yield
    finally:
        if sys.modules.get(STATS) is stand_in:
            del sys.modules[STATS]
        if scipy.__dict__.get("stats") is stand_in:
            del scipy.__dict__["stats"]


def import_without_stats(name: str) -> types.ModuleType:
    """Import module ``name`` with ``scipy.stats`` stood in for (see the module docstring);
    the usual import where that is not possible."""
    if name in sys.modules or STATS in sys.modules:
        return importlib.import_module(name)
    try:
        with _stats_stand_in():
            return importlib.import_module(name)
    except (ImportError, AttributeError):
        # something else was asked of the stand-in: discard what was loaded, import as usual
        for loaded in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
            del sys.modules[loaded]
        return importlib.import_module(name)


import_without_stats("cvxpy")
import cvxpy as cvxpy  # noqa: E402  (loaded by the line above; bound here with its types)
