"""What a sweep's points cost to run, and from what cost :func:`~platoonlab.sweep.run` starts
a cluster for them (``engine="auto"``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from platoonlab.sweep._spec import Point, SweepSpec

IN_PROCESS_MAX_COST = 30_000.0
"""Largest cost (points × simulated seconds still to run) that ``engine="auto"`` runs in this
process. Above it, starting a LocalCluster pays. Measured on a 2-core machine with spawned
workers, the cluster cost 4–15 s to start (worker processes importing platoonlab and loading
the compiled integrator), and two workers overtook one process between about 300 and 1,000
points of the seed's 60 s runs, depending on the machine's load. The threshold is 500 such
points (``docs/sweeps.md``, "Engine"). Forked workers
(:data:`~platoonlab.sweep._run.FORK_WORKERS`, from a process that runs one thread) start in
about 0.6 s, so there the crossover is lower; the threshold was not tuned again."""


def _duration(spec: SweepSpec, point: Point) -> float:
    """The simulated duration of ``point``, s (its ``duration`` if the sweep varies it)."""
    return float(point.as_dict().get("duration", spec.base.duration))


def sweep_cost(spec: SweepSpec, points: list[Point]) -> float:
    """Estimated cost of running ``points``: their number times their simulated duration.

    Parameters
    ----------
    spec : SweepSpec
    points : list of Point
        The points still to run.

    Returns
    -------
    float
        Point-seconds: the sum of the points' ``duration`` (s), which is the base scenario's
        unless the sweep varies ``duration``.
    """
    if "duration" not in spec.parameter_names:
        return float(len(points)) * float(spec.base.duration)
    return float(sum(_duration(spec, p) for p in points))


def todo_cost(spec: SweepSpec, todo: range | list[int], limit: float) -> float:
    """:func:`sweep_cost` of the points ``todo``, counted only until it passes ``limit``
    (enough to choose the engine; a million points are not made for it)."""
    if "duration" not in spec.parameter_names:
        return float(len(todo)) * float(spec.base.duration)
    total = 0.0
    for point in spec.iter_points(todo):
        total += _duration(spec, point)
        if total > limit:
            break
    return total
