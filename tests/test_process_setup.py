"""What a process pays before its first step: numba's BLAS probe is deferred
(``platoonlab._jit_cache.defer_blas_probe``) and BLAS still works for code that calls it;
numba's ``cffi.FFI`` is made on its first use (``defer_cffi_setup``) and cffi functions still
compile; cvxpy is imported without ``scipy.stats`` (``platoonlab.stability._cvxpy``), which is SciPy's
own module afterwards."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import platoonlab

SRC = Path(platoonlab.__file__).resolve().parents[1]

SIMULATE = """
import json, sys
import platoonlab
sc = platoonlab.load_scenario("paper-constant").replace(duration=2.0)
r = platoonlab.simulate(sc)
from numba.np import arraymath
print(json.dumps({"status": r.status, "scipy_linalg": "scipy.linalg" in sys.modules,
                  "have_blas": arraymath._HAVE_BLAS, "pycparser": "pycparser" in sys.modules}))
"""

CFFI_AFTER = """
import ctypes.util, json, math, sys
import cffi
from platoonlab._jit_cache import defer_cffi_setup
defer_cffi_setup()
from numba import njit
from numba.core.typing import cffi_utils
lazy = "_real" not in vars(cffi_utils.ffi)
ffi = cffi.FFI()
ffi.cdef("double sin(double);")
libm = ffi.dlopen(ctypes.util.find_library("m"))
c_sin = libm.sin

@njit
def twice_sin(x):
    return 2.0 * c_sin(x)

print(json.dumps({"lazy_before": lazy, "class_restored": cffi.FFI.__module__ == "cffi.api",
                  "supported": cffi_utils.SUPPORTED,
                  "error": abs(twice_sin(0.7) - 2.0 * math.sin(0.7))}))
"""

BLAS_AFTER = """
import json, sys
import numpy as np
from platoonlab._jit_cache import defer_blas_probe
defer_blas_probe()
from numba import njit
from numba.np import arraymath, linalg
before = "scipy.linalg" in sys.modules

@njit
def product(a, b):
    return np.dot(a, b), np.linalg.solve(a, b)

rng = np.random.default_rng(7)
a = rng.standard_normal((4, 4)) + 4.0 * np.eye(4)
b = rng.standard_normal((4, 3))
dot, solved = product(a, b)
print(json.dumps({"before": before, "after": "scipy.linalg" in sys.modules,
                  "have_blas": arraymath._HAVE_BLAS,
                  "probe_restored": arraymath.ensure_blas is linalg.ensure_blas
                  and linalg.ensure_blas.__module__ == "numba.np.linalg",
                  "dot": float(np.max(np.abs(dot - a @ b))),
                  "solve": float(np.max(np.abs(a @ solved - b)))}))
"""


def _child(code: str, *argv: str) -> dict[str, object]:
    """The JSON mapping a fresh interpreter running ``code`` (with ``argv``) prints last."""
    env = dict(os.environ, PYTHONPATH=str(SRC))
    proc = subprocess.run([sys.executable, "-c", code, *argv], env=env, capture_output=True,
                          text=True, timeout=600, check=True)
    result: dict[str, object] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


def test_a_simulation_does_not_import_scipy_linalg() -> None:
    """numba's import-time BLAS probe imports ``scipy.linalg`` (about 0.22 s of CPU); no
    compiled part calls BLAS, so a simulating process does without it, and numba records the
    answer the probe would have given (SciPy is installed here)."""
    platoonlab.simulate(platoonlab.load_scenario("paper-constant").replace(duration=2.0))
    got = _child(SIMULATE)  # the parts load from the cache the line above wrote
    assert got == {"status": "ok", "scipy_linalg": False, "have_blas": True,
                   "pycparser": False}


def test_cffi_functions_compile_after_the_deferral() -> None:
    """numba's ``cffi.FFI`` is made when numba first uses it: a function compiled afterwards
    that calls libm's ``sin`` through cffi gives ``math.sin``'s value."""
    got = _child(CFFI_AFTER)
    assert got["lazy_before"] is True and got["class_restored"] is True
    assert got["supported"] is True
    assert float(got["error"]) < 1e-15  # type: ignore[arg-type]


def test_blas_works_for_code_compiled_after_the_deferral() -> None:
    """numba's probe is put back: a function compiled later that calls ``np.dot`` and
    ``np.linalg.solve`` imports SciPy's BLAS and LAPACK and gives NumPy's results."""
    got = _child(BLAS_AFTER)
    assert got["before"] is False and got["after"] is True
    assert got["have_blas"] is True and got["probe_restored"] is True
    assert float(got["dot"]) < 1e-12  # type: ignore[arg-type]
    assert float(got["solve"]) < 1e-12  # type: ignore[arg-type]


LMI_PROCESS = """
import json, sys
from platoonlab.stability import DelaySystem
import numpy as np
system = DelaySystem(np.array([[-2.0, 0.0], [0.0, -0.9]]), np.array([[-1.0, 0.0], [-1.0, -1.0]]))
stats_during = "scipy.stats" in sys.modules
bound = system.max_delay("jensen", solver="SCS")  # through cvxpy (Clarabel: on conic data)
import scipy.stats
entropy = sys.modules["cvxpy.atoms.quantum_rel_entr"].entropy
print(json.dumps({"stats_during": stats_during, "tau": bound.tau, "status": bound.status,
                  "norm": float(scipy.stats.norm.cdf(0.0)), "entropy": float(entropy([0.5, 0.5])),
                  "real": hasattr(scipy.stats, "qmc")}))
"""

MODAL = """
import json, sys
from platoonlab.stability import modal_max_delay
from platoonlab.topology import complete
H = complete(4).H
bounds = [modal_max_delay(H, 1.0, 1.0, 1.5, criterion) for criterion in ("theorem2", "wirtinger")]
print(json.dumps({"bounds": bounds, "cvxpy": "cvxpy" in sys.modules}))
"""

FALLBACK = """
import json, sys
sys.path.insert(0, sys.argv[1])
from platoonlab.stability._cvxpy import import_without_stats
mod = import_without_stats("asks_for_norm")
import scipy.stats
print(json.dumps({"cdf": float(mod.norm.cdf(0.0)), "same": mod.norm is scipy.stats.norm,
                  "real": hasattr(scipy.stats, "qmc")}))
"""


def test_lmi_modules_load_cvxpy_without_scipy_stats() -> None:
    """cvxpy is imported with ``scipy.stats`` stood in for (about 0.5 s of its 1.1–1.8 s);
    an LMI is solved through cvxpy, and afterwards ``scipy.stats`` is SciPy's own module and cvxpy's
    ``entropy`` gives ln 2 for two equal probabilities."""
    got = _child(LMI_PROCESS)
    assert got["stats_during"] is False and got["real"] is True
    # the Jensen bound of Seuret & Gouaisbaut's example, 4.472 s (Automatica 49 (2013),
    # Table 1), to SCS's accuracy
    assert got["status"] == "ok"
    assert abs(float(got["tau"]) - 4.472) < 2e-2  # type: ignore[arg-type]
    assert got["norm"] == 0.5
    assert abs(float(got["entropy"]) - 0.6931471805599453) < 1e-15  # type: ignore[arg-type]


def test_modal_bounds_are_solved_without_cvxpy() -> None:
    """The 3-state programs of the modal decomposition go to Clarabel as numbers
    (``stability/_conic.py``): a process that computes the seed platoon's Theorem 2 and
    Wirtinger bounds never imports cvxpy. The bounds are those of the margin curves at
    β = 1.5 (``docs/sweeps.md``: 0.007556 s and 0.19863 s, below the exact 0.198969 s)."""
    got = _child(MODAL)
    assert got["cvxpy"] is False
    theorem2, wirtinger = got["bounds"]  # type: ignore[misc]
    assert abs(theorem2 - 0.0075557) < 1e-6 and abs(wirtinger - 0.1986329) < 1e-6
    assert wirtinger < 0.198969


def test_a_module_asking_more_of_scipy_stats_is_imported_as_usual(tmp_path: Path) -> None:
    """A module that asks the stand-in for anything but ``entropy`` is discarded and imported
    again the usual way, with SciPy's real ``scipy.stats``."""
    (tmp_path / "asks_for_norm.py").write_text("from scipy.stats import norm\n")
    got = _child(FALLBACK, str(tmp_path))
    assert got == {"cdf": 0.5, "same": True, "real": True}
