"""SPEC §6 consistent action space: the closed form against the criterion itself."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from pacs.consistency import along, consistent_distance, is_consistent, subgoal_bounds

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
