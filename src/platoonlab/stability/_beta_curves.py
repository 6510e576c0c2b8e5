"""Delay margins over the acceleration gain β: the curves a β–τ stability map is drawn with.

Run as ``python -m platoonlab.stability._beta_curves`` it is the child process of
:class:`platoonlab.sweep.MarginCurveJob`: the inputs as JSON on stdin, the columns as JSON on
stdout, no file written.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from platoonlab.stability._margin import factorised_delay_margin
from platoonlab.stability._modal import modal_max_delay


def lmi_picks(n_beta: int, n_lmi: int) -> set[int]:
    """Indices of the ``n_lmi`` β values (of ``n_beta``, evenly spread) that get LMI bounds."""
    return set(np.unique(np.linspace(0, n_beta - 1, min(n_lmi, n_beta)).round()
                         .astype(int)).tolist())


def beta_curves(H: npt.ArrayLike, kx: float, kv: float, beta: Sequence[float],
                criteria: Sequence[str], n_lmi: int) -> dict[str, list[float]]:
    """Exact constant-delay margin and modal LMI bounds (s) over the gains ``beta`` (1).

    Parameters
    ----------
    H : array_like, shape (n, n)
        Pinned Laplacian of the communication graph (1).
    kx, kv : float
        Position (1/s²) and speed (1/s) gains of the consensus law (eq. 13).
    beta : sequence of float
        Acceleration gains (1), sorted.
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


def _child() -> int:
    """Read ``{"H", "gains", "beta", "criteria", "n_lmi"}`` on stdin, write the columns on
    stdout (non-finite values as ``null``)."""
    try:
        d = json.loads(sys.stdin.read())
        cols = beta_curves(d["H"], float(d["gains"][0]), float(d["gains"][1]), d["beta"],
                           d["criteria"], int(d["n_lmi"]))
        sys.stdout.write(json.dumps({k: [v if np.isfinite(v) else None for v in col]
                                     for k, col in cols.items()}))
    except KeyboardInterrupt:  # the terminal's Ctrl-C reaches the child too: leave quietly
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(_child())
