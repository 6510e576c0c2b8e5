"""Delay margins over the acceleration gain β: the curves a β–τ stability map is drawn with.

:class:`BetaCurvesJob` computes them in a child Python process (``python -m
platoonlab.stability._beta_curves``): started at once, it loads the LMI modules and Clarabel
while its caller prepares (not cvxpy: the 3-state programs of the modal decomposition are
given to Clarabel as numbers, :mod:`platoonlab.stability._conic`), then reads its inputs as
JSON on stdin and writes the columns as JSON on stdout. It writes no file.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt


def lmi_picks(n_beta: int, n_lmi: int) -> set[int]:
    """Indices of the ``n_lmi`` β values (of ``n_beta``, evenly spread) that get LMI bounds."""
    return set(np.unique(np.linspace(0, n_beta - 1, min(n_lmi, n_beta)).round()
                         .astype(int)).tolist())


def beta_curves(H: npt.ArrayLike, kx: float, kv: float, beta: Sequence[float],
                criteria: Sequence[str], n_lmi: int) -> dict[str, list[float]]:
    """Exact constant-delay margin and modal LMI bounds (s) over the gains ``beta`` (1/s).

    Parameters
    ----------
    H : array_like, shape (n, n)
        Pinned Laplacian of the communication graph (1).
    kx, kv : float
        Position (1/s³) and speed (1/s²) gains of the consensus law (eq. 13).
    beta : sequence of float
        Acceleration gains (1/s), sorted.
    criteria : sequence of str
        LMI criteria of :meth:`DelaySystem.max_delay` (only for a symmetric ``H``).
    n_lmi : int
        The LMI bounds are computed on this many β values spread over ``beta`` (NaN on the
        others); the exact margin on every one.

    Returns
    -------
    dict
        ``beta``, ``exact_margin`` and one column per criterion, as lists.
    """
    from platoonlab.stability._margin import factorised_delay_margin
    from platoonlab.stability._modal import modal_max_delay

    Hm = np.asarray(H, dtype=float)
    b = [float(x) for x in beta]
    cols: dict[str, list[float]] = {
        "beta": b, "exact_margin": [factorised_delay_margin(Hm, kx, kv, x).tau for x in b]}
    symmetric = bool(np.allclose(Hm, Hm.T))
    pick = lmi_picks(len(b), n_lmi)
    for crit in criteria:
        cols[crit] = [modal_max_delay(Hm, kx, kv, x, crit) if (symmetric and k in pick)
                      else float("nan") for k, x in enumerate(b)]
    return cols


class BetaCurvesJob:
    """:func:`beta_curves` in a child process, started at once; given its inputs by
    :meth:`send`, its columns read back by :meth:`columns`.

    :meth:`close` (also on leaving a ``with`` block) stops the child if it still runs, as
    when it was never sent anything.
    """

    def __init__(self) -> None:
        self.key: str | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        if sys.executable:  # else (an embedding interpreter) no child: columns() gives None
            try:
                self._proc = subprocess.Popen(
                    [sys.executable, "-m", "platoonlab.stability._beta_curves"],
                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
            except OSError:
                self._proc = None

    def send(self, inputs: Mapping[str, Any], key: str) -> None:
        """Give the child the arguments of :func:`beta_curves` (``H``, ``gains`` as
        ``[kx, kv]``, ``beta``, ``criteria``, ``n_lmi``); ``key`` names what they are."""
        assert self.key is None, "a job computes one set of curves"
        self.key = key
        if self._proc is None or self._proc.stdin is None:
            return
        try:
            self._proc.stdin.write(json.dumps(dict(inputs)).encode())
            self._proc.stdin.close()
        except OSError:  # the child died: columns() finds no output
            pass

    def columns(self, key: str) -> dict[str, list[Any]] | None:
        """The child's columns (``None`` for NaN) if it was sent the inputs ``key`` and
        computed them, waiting for it; else None."""
        if key != self.key or self._proc is None or self._proc.stdout is None:
            return None
        out = self._proc.stdout.read()  # to the end: the child has exited
        if self._proc.wait() != 0:
            return None
        try:
            data = json.loads(out)
        except ValueError:  # no or malformed output
            return None
        return data if isinstance(data, dict) else None

    def close(self) -> None:
        """Stop the child if it still runs."""
        if self._proc is None:
            return
        if self._proc.stdin is not None and not self._proc.stdin.closed:
            try:
                self._proc.stdin.close()  # an idle child reads the end of its input and exits
            except OSError:
                pass
        if self._proc.poll() is None:
            self._proc.kill()
        self._proc.wait()
        if self._proc.stdout is not None:
            self._proc.stdout.close()

    def __enter__(self) -> BetaCurvesJob:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def _child() -> int:
    """The child of :class:`BetaCurvesJob`: the LMI modules loaded first, then the inputs
    read on stdin (none: exit), the columns written on stdout (non-finite values ``null``)."""
    from platoonlab._io import json_safe

    try:
        import clarabel  # noqa: F401  (the LMI modules and the solver, while the parent
        import scipy.sparse  # noqa: F401  prepares: the modal programs need no cvxpy)

        import platoonlab.stability._lmi
        import platoonlab.stability._margin  # noqa: F401

        text = sys.stdin.read()
        if not text.strip():
            return 0
        d = json.loads(text)
        cols = beta_curves(d["H"], float(d["gains"][0]), float(d["gains"][1]), d["beta"],
                           d["criteria"], int(d["n_lmi"]))
        sys.stdout.write(json.dumps(json_safe(cols), allow_nan=False))
    except KeyboardInterrupt:  # the terminal's Ctrl-C reaches the child too: leave quietly
        return 130
    return 0


if __name__ == "__main__":
    code = _child()
    # the caller waits for this process to end: its shutdown's collections skipped, as the
    # command line's (platoonlab.cli.run): about 0.3 s
    import gc

    gc.freeze()
    sys.exit(code)
