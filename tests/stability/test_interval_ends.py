"""A stable delay interval that reaches the bound searched is followed to its upper end.

The bound of the search (``max(2 s, 2τ, 3 × margin)``) cut off the stability window of a loop
that is unstable without delay: bidirectional, β = 3, only the received states delayed by
τ = 1 s, is stable for τ in (0.1547, 2.8013) s, and ``certify`` gave [0.1547, 2]. Checked here
against the rightmost characteristic roots of the linearised loop (Chebyshev collocation of
the infinitesimal generator, an independent method) on either side of each end, and against
the same search run with a larger bound.
"""

from __future__ import annotations

import numpy as np

from platoonlab.scenarios import from_mapping
from platoonlab.stability import certify_scenario, mode_delay_margins, rightmost_roots
from platoonlab.stability._intervals import mode_intervals, system_intervals
from platoonlab.stability._linearised import linear_loop

RECEIVED = {
    "name": "received-window", "duration": 60.0, "leader": {"speed": 20.0},
    "followers": {"positions": [46.0, 21.0, -4.0, -28.0], "speeds": [20.0] * 4},
    "topology": {"kind": "bidirectional"},
    "controller": {"beta": 3.0, "position_gain": 1.0, "speed_gain": 1.0},
    "delay": {"value": 1.0, "states": "received"},
}


def test_a_window_of_received_delays_is_followed_past_the_bound() -> None:
    scenario = from_mapping(RECEIVED)
    cert = certify_scenario(scenario, stages=("exact",))
    intervals = cert.extras.intervals
    assert intervals is not None
    ((low, high),) = intervals.intervals
    assert high > 2.0  # the old bound
    assert intervals.bound > high  # searched past the end
    loop = linear_loop(scenario)
    for end in (low, high):
        inside = end + (0.01 if end == low else -0.01)
        outside = end - (0.01 if end == low else -0.01)
        assert rightmost_roots(loop.A0, loop.A1, inside, k=3).stable, inside
        assert not rightmost_roots(loop.A0, loop.A1, outside, k=3).stable, outside
    np.testing.assert_allclose([low, high], [0.1547, 2.8013], atol=5e-5)


def test_a_followed_interval_ends_where_a_wider_search_ends_it() -> None:
    """ẍ + 0.1ẋ + 2x = −x(t − τ) (stable windows between crossings): the window cut by a
    bound inside it ends where a search up to 50 s ends it."""
    A0 = np.array([[0.0, 1.0], [-2.0, -0.1]])
    A1 = np.array([[0.0, 0.0], [-1.0, 0.0]])
    wide = system_intervals(A0, A1, 50.0)
    second = wide.intervals[1]
    inside = 0.5 * (second[0] + second[1])
    cut = system_intervals(A0, A1, inside)
    assert cut.intervals[-1] == (second[0], inside)  # the old result: cut at the bound
    followed = system_intervals(A0, A1, inside, follow=50.0)
    np.testing.assert_allclose(np.array(followed.intervals), np.array(wide.intervals[:2]),
                               rtol=1e-12)
    assert followed.bound > second[1]
    assert followed.bound in wide.crossings  # the next crossing after the end
    # without following, nothing changes
    assert system_intervals(A0, A1, inside, follow=0.0) == cut


def test_mode_intervals_follow_a_margin_past_the_bound() -> None:
    """Every state delayed: [0, margin) cut by a bound below the margin is followed to the
    exact margin; a complex mode (a directed cycle of followers) agrees with the general
    search on its full loop."""
    from platoonlab.stability import platoon_matrices

    H = np.array([[2.0, -1.0, 0.0], [0.0, 2.0, -1.0], [-1.0, 0.0, 2.0]])  # λ = 1, 2.5 ± 0.87j
    ev = np.linalg.eigvals(H)
    kx, kv, ka = 1.0, 2.0, 2.0
    margin = float(mode_delay_margins(ev, kx, kv, ka).tau)
    followed = mode_intervals(ev, kx, kv, ka, 0.4 * margin, follow=50.0)
    assert followed is not None
    assert followed.intervals[0][0] == 0.0
    np.testing.assert_allclose(followed.intervals[0][1], margin, rtol=1e-9)
    assert followed.bound > margin
    full = system_intervals(*platoon_matrices(H, kx, kv, ka), followed.bound)
    np.testing.assert_allclose(np.array(followed.intervals), np.array(full.intervals),
                               rtol=1e-8)
