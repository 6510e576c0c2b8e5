"""How a run's points are cut into tasks (sweep._run.task_sizes): full batches, then the
last points in quarter batches so that the workers finish together."""

from __future__ import annotations

import pytest

from platoonlab.sweep._run import TAIL_BATCHES, TAIL_MIN_BATCH, task_sizes


@pytest.mark.parametrize("n_points", [1, 3, 24, 64, 127, 128, 129, 200, 201, 250, 2000, 2050])
@pytest.mark.parametrize("batch_size", [1, 2, 7, 15, 16, 64, 100])
def test_task_sizes_cover_the_points_once(n_points: int, batch_size: int) -> None:
    sizes = list(task_sizes(n_points, batch_size))
    assert sum(sizes) == n_points
    assert all(1 <= s <= batch_size for s in sizes)
    if batch_size < TAIL_MIN_BATCH:  # batches as given, the last one the rest
        assert sizes[:-1] == [batch_size] * (len(sizes) - 1)
        return
    small = -(-batch_size // 4)
    full = [s for s in sizes if s == batch_size]
    assert sizes[:len(full)] == full
    tail = sizes[len(full):]
    assert tail[:-1] == [small] * (len(tail) - 1) and 1 <= tail[-1] <= small
    assert min(n_points, TAIL_BATCHES * batch_size) <= sum(tail) \
        < (TAIL_BATCHES + 1) * batch_size


def test_task_sizes_of_the_benchmark_sweep() -> None:
    """2,000 points in batches of 100: 18 full tasks, then 8 of 25; the default batch of 64
    on 24 points: 16 and 8."""
    assert list(task_sizes(2000, 100)) == [100] * 18 + [25] * 8
    assert list(task_sizes(24, 64)) == [16, 8]
