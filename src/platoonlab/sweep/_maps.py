"""Certificate curves to draw over a β–τ stability map."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from platoonlab.scenarios import Scenario

if TYPE_CHECKING:
    from platoonlab.stability._beta_curves import BetaCurvesJob
    from platoonlab.sweep._spec import SweepSpec

CACHE_FORMAT = "platoonlab margin curve 1"
"""``format`` of the cache file :func:`margin_curve` writes (and reads back only if equal)."""


@dataclass(frozen=True, eq=False)
class _CurveInputs:
    """What the curves depend on: the pinned Laplacian ``H``, the position (1/s²) and speed
    (1/s) gains, the sorted distinct β values (1), the LMI criteria and ``n_lmi``."""

    H: np.ndarray
    gains: tuple[float, float]
    beta: np.ndarray
    criteria: tuple[str, ...]
    n_lmi: int

    @classmethod
    def of(cls, base: Scenario, betas: Sequence[float], criteria: Sequence[str],
           n_lmi: int) -> _CurveInputs:
        c = base.consensus_controller
        return cls(np.asarray(base.build_topology().H, dtype=float),
                   (float(c.position_gain), float(c.speed_gain)),
                   np.asarray(sorted({float(b) for b in betas})), tuple(criteria), int(n_lmi))

    @property
    def key(self) -> str:
        """Digest of everything the curves depend on (a different sweep never reads them)."""
        from platoonlab import __version__

        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.H, dtype=float).tobytes())
        h.update(np.asarray(self.gains, dtype=float).tobytes())
        h.update(np.ascontiguousarray(self.beta, dtype=float).tobytes())
        h.update(json.dumps([list(self.criteria), self.n_lmi, __version__]).encode())
        return h.hexdigest()

    def arguments(self) -> dict[str, object]:
        """The arguments of :func:`~platoonlab.stability.beta_curves` as plain data (what a
        :class:`~platoonlab.stability.BetaCurvesJob` is sent)."""
        return {"H": self.H.tolist(), "gains": list(self.gains), "beta": self.beta.tolist(),
                "criteria": list(self.criteria), "n_lmi": self.n_lmi}

    def compute(self) -> pd.DataFrame:
        """The curves, in this process."""
        from platoonlab.stability._beta_curves import beta_curves

        return pd.DataFrame(beta_curves(self.H, *self.gains, self.beta.tolist(), self.criteria,
                                        self.n_lmi))


def _frame(columns: object) -> pd.DataFrame | None:
    """The curves of a JSON mapping ``column -> values`` (``null``: NaN), else None."""
    if not isinstance(columns, dict) or "beta" not in columns:
        return None
    return pd.DataFrame({k: [np.nan if v is None else float(v) for v in col]
                         for k, col in columns.items()})


def _read_cache(path: Path, key: str) -> pd.DataFrame | None:
    """The curves cached at ``path`` if they were computed for ``key`` (else None)."""
    from platoonlab._files import read_input_text

    try:
        data = json.loads(read_input_text(path))
        if not isinstance(data, dict) or data.get("format") != CACHE_FORMAT \
                or data.get("key") != key:
            return None
        return _frame(data.get("columns"))
    except Exception:  # a missing, unreadable or foreign file: recompute
        return None


def _write_cache(path: Path, key: str, df: pd.DataFrame) -> None:
    from platoonlab._io import write_json

    write_json(path, {"format": CACHE_FORMAT, "key": key,  # NaN written as null
                      "columns": {k: df[k].astype(float).tolist() for k in df.columns}})


def curve_scenario(spec: SweepSpec) -> Scenario | None:
    """The platoon the margin curves of ``spec``'s β–τ map describe, or None.

    The curves depend on the pinned Laplacian H, the position and speed gains and which
    states are delayed. These are read from the sweep's points, not from its base scenario
    (a ``[grid]`` key such as ``topology.kind`` changes them for every point): the scenario
    of the first point, if every point of the sweep's cover
    (:func:`~platoonlab.sweep._spec.cover`: every value of every key, the extreme draws) has
    the same; None if they differ (the map mixes platoons: no curve describes it).
    """
    from platoonlab.sweep._spec import cover

    def platoon(sc: Scenario) -> tuple[object, ...]:
        inputs = _CurveInputs.of(sc, (), (), 0)
        return inputs.H.shape, inputs.H.tobytes(), inputs.gains, sc.delay.states

    scenarios = [spec.scenario(spec.point(i)) for i in cover(spec)]
    first = platoon(scenarios[0])
    return scenarios[0] if all(platoon(sc) == first for sc in scenarios[1:]) else None


def start_margin_curve(base: Scenario, betas: Sequence[float],
                       criteria: Sequence[str] = ("theorem2", "wirtinger"),
                       n_lmi: int = 12, cache: str | Path | None = None,
                       job: BetaCurvesJob | None = None) -> BetaCurvesJob | None:
    """Start :func:`margin_curve`'s computation in a child process, to run beside a sweep's
    points; pass the job to :func:`margin_curve` to use its curves.

    Parameters
    ----------
    base, betas, criteria, n_lmi, cache
        As for :func:`margin_curve`.
    job : BetaCurvesJob, optional
        A child started earlier (it loads the LMI modules meanwhile), given these inputs;
        otherwise one is started.

    Returns
    -------
    BetaCurvesJob or None
        None (and ``job`` closed) if ``cache`` already holds these curves: nothing to compute.
    """
    from platoonlab.stability._beta_curves import BetaCurvesJob

    inputs = _CurveInputs.of(base, betas, criteria, n_lmi)
    if cache is not None and _read_cache(Path(cache), inputs.key) is not None:
        if job is not None:
            job.close()
        return None
    job = job if job is not None else BetaCurvesJob()
    job.send(inputs.arguments(), inputs.key)
    return job


def margin_curve(base: Scenario, betas: Sequence[float],
                 criteria: Sequence[str] = ("theorem2", "wirtinger"),
                 n_lmi: int = 12, cache: str | Path | None = None,
                 job: BetaCurvesJob | None = None) -> pd.DataFrame:
    """Exact constant-delay margin and LMI bounds (s) of ``base``'s platoon over β.

    Parameters
    ----------
    base : Scenario
        Topology and position/speed gains come from it; β (the acceleration gain) varies.
    betas : sequence of float
    criteria : sequence of str
        LMI criteria (modal decomposition; H must be symmetric, otherwise they are skipped).
    n_lmi : int
        LMI bounds are computed on this many β values spread over the range (they cost
        seconds each); the exact margin on every β.
    cache : str or Path, optional
        A JSON file (the sweep's ``margin_curve.json``): if it holds the curves of exactly
        these inputs (a digest of H, the gains, the β values, the criteria, ``n_lmi`` and the
        package version) they are read from it instead of solving the LMIs again (``sweep
        --resume`` with nothing left to run); otherwise they are computed and written there.
    job : BetaCurvesJob, optional
        The same curves started earlier in a child process (:func:`start_margin_curve`):
        waited for and used if it was given these inputs; otherwise (other inputs, or the
        child failed) they are computed here.

    Returns
    -------
    pandas.DataFrame
        Columns ``beta``, ``exact_margin`` and one per criterion (NaN where not computed).
    """
    inputs = _CurveInputs.of(base, betas, criteria, n_lmi)
    key = inputs.key
    df = _read_cache(Path(cache), key) if cache is not None else None
    if df is not None:
        return df
    df = _frame(job.columns(key)) if job is not None else None
    if df is None:
        df = inputs.compute()
    if cache is not None:
        _write_cache(Path(cache), key, df)
    return df
