"""model §6 consistent action space: the closed form against the criterion itself."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from helpers import FixedClock
from pacs.core.consistency import along, consistent_distance, is_consistent, subgoal_bounds

coords = st.floats(-300.0, 300.0, allow_nan=False)
points = st.tuples(coords, coords)


def test_straight_ahead_subgoal_allows_reaching_it() -> None:
    assert consistent_distance((0, 0), (0, 100), [(0, 100)], 100.0) == 100.0


def test_subgoal_off_axis_uses_tangent_point() -> None:
    # q at lateral offset β = 100 = r_min, α = 200: bound 200 − sqrt(100·100) = 100.
    b = subgoal_bounds((0, 0), (0, 300), [(100, 200)], 100.0)
    assert math.isclose(float(b[0]), 100.0)
    # Far to the side (β ≥ 2 r_min): only "ahead" matters.
    b = subgoal_bounds((0, 0), (0, 300), [(250, 50)], 100.0)
    assert math.isclose(float(b[0]), 50.0)


def test_behind_or_at_target_gives_zero() -> None:
    assert consistent_distance((0, 0), (0, 100), [(0, 100), (0, -10)], 100.0) == 0.0
    assert consistent_distance((5, 5), (5, 5), [(0, 100)], 100.0) == 0.0


@settings(max_examples=300)
@given(points, points, st.lists(points, min_size=0, max_size=6), st.floats(0.0, 200.0))
def test_closed_form_matches_criterion(x, y, others, r_min) -> None:
    length = math.dist(x, y)
    assume(length >= 1.0)
    fss = np.array([y, *others])
    d_a = consistent_distance(x, y, fss, r_min)
    u = ((y[0] - x[0]) / length, (y[1] - x[1]) / length)
    assert 0.0 <= d_a <= length + 1e-9
    # Every point of the segment (x, z(D_a*)] satisfies the criterion (the
    # square root amplifies rounding near a subgoal: tolerance 1e-4 cm).
    # (Nothing to check when D_a* = 0: the robot may not move.)
    samples = np.linspace(0.0, d_a, 7)
    for s in samples[samples > 0]:
        assert is_consistent(along(x, y, s), u, fss, r_min, tol=1e-4)


# -- safety: a value that is not finite never moves the robot -------------------------

BAD = [math.nan, math.inf, -math.inf]


def test_overflowing_turning_radius_does_not_move() -> None:
    # 2·r_min overflows: the bound used to be NaN and the robot drove the full segment.
    assert consistent_distance((0, 0), (0, 226), [(0, 226), (40, 200)], 1e308) == 0.0
    assert consistent_distance((0, 0), (0, 226), [(0, 226)], math.inf) == 0.0
    assert consistent_distance((0, 0), (0, 226), [(0, 226)], math.nan) == 0.0


@settings(max_examples=200)
@given(
    points,
    points,
    st.lists(points, min_size=1, max_size=5),
    st.floats(0.0, 200.0),
    st.sampled_from(BAD),
    st.integers(0, 5),
)
def test_any_non_finite_value_means_zero(x, y, others, r_min, bad, where) -> None:
    fss = [list(q) for q in [y, *others]]
    x, y = list(x), list(y)
    if where == 0:
        x[0] = bad
    elif where == 1:
        y[1] = bad
    elif where == 2:
        fss[-1][0] = bad
    elif where == 3:
        r_min = bad
    elif where == 4:
        fss[0][1] = bad
    else:
        x[1] = bad
    assert consistent_distance(tuple(x), tuple(y), np.array(fss), r_min) == 0.0


class _FakePlanner:
    def __init__(self, fss, cost=100.0, new_cost=90.0):
        self._fss = np.asarray(fss, dtype=float)
        self.cost, self.new_cost = cost, new_cost

    def fss(self):
        return self._fss

    def best_target(self, x):
        return (float(self._fss[0, 0]), float(self._fss[0, 1]))

    def best_cost(self, x):
        return self.cost

    def min_new_cost(self, x):
        return self.new_cost

    def has_open(self):
        return True

    def min_next_nodes(self) -> int:
        return 0  # no bound: the scheduler always asks for the exact count

    def next_nodes(self):
        return 1


@pytest.mark.parametrize("bad", BAD)
def test_awp_decision_with_non_finite_values_does_not_move(bad) -> None:
    from pacs.core.scheduler import decide

    # A NaN subgoal in the FSS: no consistent motion.
    dec = decide(_FakePlanner([(0, 200), (bad, 50)]), (0, 0), awp=True, speed=5, r_min=100,
                 clock=FixedClock(0.5))  # fmt: skip
    assert dec.d_a == 0.0 and dec.speed == 0.0 and dec.case in ("stop", "2b")
    # A non-finite turning radius.
    dec = decide(
        _FakePlanner([(0, 200)]), (0, 0), awp=True, speed=5, r_min=bad, clock=FixedClock(0.5)
    )
    assert dec.d_a == 0.0 and dec.speed == 0.0
    # A non-finite predicted planning time: no refinement while moving.
    dec = decide(
        _FakePlanner([(0, 200)]), (0, 0), awp=True, speed=5, r_min=100, clock=FixedClock(bad)
    )
    assert dec.speed == 0.0 or dec.case == "2b"
    # The finite case still moves (the guard is not a blanket stop).
    dec = decide(
        _FakePlanner([(0, 200)]), (0, 0), awp=True, speed=5, r_min=100, clock=FixedClock(0.5)
    )
    assert dec.case == "1" and dec.d_a == 200.0 and dec.speed == 5.0


def test_scheduler_logs_its_decisions(caplog) -> None:
    import logging

    from pacs.core.sim import run_trial
    from pacs.domains import load_scenario
    from pacs.gate.domain import GateDomain

    with caplog.at_level(logging.DEBUG, logger="pacs.core.scheduler"):
        run_trial(GateDomain(load_scenario("miura-shirai")), "both", 2)
    msgs = [r.getMessage() for r in caplog.records if r.name == "pacs.core.scheduler"]
    assert any("AWP decision" in m and "case 1" in m and "D_a*" in m for m in msgs)
    assert any(m.startswith("PWA") for m in msgs)


@settings(max_examples=200)
@given(points, points, st.lists(points, min_size=1, max_size=6), st.floats(0.0, 200.0))
def test_just_beyond_the_consistent_segment_the_criterion_fails(x, y, others, r_min) -> None:
    """When D_a* is bounded by the FSS (not by the target), it is the largest such s."""
    length = math.dist(x, y)
    assume(length >= 1.0)
    fss = np.array([y, *others])
    d_a = consistent_distance(x, y, fss, r_min)
    assume(1e-6 < d_a < length - 1e-3)
    u = ((y[0] - x[0]) / length, (y[1] - x[1]) / length)
    assert not is_consistent(along(x, y, d_a + 1e-3), u, fss, r_min, tol=0.0)


def test_no_subgoal_to_keep_consistent_with_allows_reaching_the_target() -> None:
    assert consistent_distance((0, 0), (0, 100), np.zeros((0, 2)), 100.0) == 100.0


def test_along_moves_s_centimetres_towards_the_target() -> None:
    assert along((0.0, 0.0), (0.0, 1.0), 0.5) == (0.0, 0.5)  # a unit-length segment
    assert along((0.0, 0.0), (0.0, 10.0), 1.0) == (0.0, 1.0)  # one centimetre
    assert along((3.0, 4.0), (3.0, 4.0), 5.0) == (3.0, 4.0)  # at the target: stay
    assert along((3.0, 4.0), (6.0, 8.0), 0.0) == (3.0, 4.0)


def test_a_subgoal_exactly_level_with_the_robot_is_still_ahead() -> None:
    """α ≥ 0 (equality included) with no tolerance; half a centimetre behind is not."""
    assert is_consistent((0.0, 0.0), (0.0, 1.0), [(0.0, 0.0)], 100.0, tol=0.0)
    assert not is_consistent((0.0, 0.5), (0.0, 1.0), [(0.0, 0.0)], 100.0)  # default tol
