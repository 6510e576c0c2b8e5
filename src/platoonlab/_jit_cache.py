"""Keep numba's on-disk cache of a compiled module in step with the model it inlines.

numba keys the cache of a ``cache=True`` function on its own source file only. The
integrator inlines the model (:mod:`platoonlab.model`, the delay twin, the table lookups), so
an edit there would leave a stale compiled integrator in ``__pycache__``. Each module that
compiles the model calls :func:`refresh` at import: when the digest of the sources it inlines
changed since its cache was written, its cache files are removed and numba recompiles.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_PACKAGE = Path(__file__).parent
MODEL_SOURCES = ("model", "delays/_compiled.py", "delays/_delay.py", "_tables.py")
"""What the compiled modules inline, relative to the package (folders: every ``*.py``)."""


def _digest() -> str:
    h = hashlib.sha256()
    for entry in MODEL_SOURCES:
        path = _PACKAGE / entry
        for f in sorted(path.glob("*.py")) if path.is_dir() else [path]:
            h.update(f.name.encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def refresh(module_file: str) -> None:
    """Remove the numba cache of the module at ``module_file`` if the model sources changed
    since it was written (a missing or unwritable cache folder is left alone)."""
    module = Path(module_file)
    cache = module.parent / "__pycache__"
    stamp = cache / f"{module.stem}.model-digest"
    digest = _digest()
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        for f in cache.glob(f"{module.stem}.*.nb[ci]"):
            f.unlink()
        cache.mkdir(exist_ok=True)
        tmp = stamp.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(digest)
        tmp.replace(stamp)
    except OSError:
        return
