"""The motion model (pacs.core.motion): closed forms, their limits and their inverses."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pacs.core.motion import (
    IDEAL,
    Dynamics,
    Moving,
    Pose,
    braking_distance,
    limit_value,
    limits_table,
    profile_distance,
    rest_to_rest,
    ride,
    route_time,
    stop_after,
    turn_angle,
)
from pacs.core.resources import ScenarioError

lengths = st.one_of(st.just(0.0), st.floats(1e-6, 1e5))
speeds = st.floats(1e-3, 1e3)
accels = st.floats(1e-3, 1e4)


@given(lengths, speeds)
def test_the_ideal_robot_takes_exactly_the_papers_time(d: float, v: float) -> None:
    assert rest_to_rest(d, v, math.inf) == (d / v if d > 0 else 0.0)
    assert IDEAL.straight(d, v) == rest_to_rest(d, v, math.inf)
    assert IDEAL.turn(3.0) == 0.0


def test_trapezoid_and_triangle_by_hand() -> None:
    # v = 10 cm/s, a = 20 cm/s²: v²/a = 5 cm of ramps (2.5 up, 2.5 down), 0.5 s each.
    assert rest_to_rest(105.0, 10.0, 20.0) == pytest.approx(10.0 + 1.0)  # 100 cm cruising
    assert rest_to_rest(5.0, 10.0, 20.0) == pytest.approx(1.0)  # just reaches v
    assert rest_to_rest(1.25, 10.0, 20.0) == pytest.approx(0.5)  # a triangle, peak 5 cm/s
    assert rest_to_rest(1.0, math.inf, 2.0) == pytest.approx(2.0 * math.sqrt(0.5))


@given(lengths, lengths, speeds, accels)
def test_time_grows_and_is_subadditive(d1: float, d2: float, v: float, a: float) -> None:
    """Monotone and subadditive: a bound charging less distance, or legs as one, stays a bound."""
    t1, t2, t12 = (rest_to_rest(d, v, a) for d in (d1, d2, d1 + d2))
    assert t12 >= max(t1, t2) * (1 - 1e-12)
    assert t12 <= (t1 + t2) * (1 + 1e-12) + 1e-12


@given(lengths, speeds, accels)
def test_the_limited_robot_is_never_faster_and_close_for_large_accel(
    d: float, v: float, a: float
) -> None:
    ideal = rest_to_rest(d, v, math.inf)
    assert rest_to_rest(d, v, a) >= ideal * (1 - 1e-12)
    assert rest_to_rest(d, v, a) <= ideal + v / a + 2.0 * math.sqrt(d / a)


@given(st.floats(1e-3, 1e4), speeds, accels, st.floats(0.0, 1.0))
def test_profile_distance_inverts_the_time(d: float, v: float, a: float, f: float) -> None:
    total = rest_to_rest(d, v, a)
    assert profile_distance(total, d, v, a) == d
    assert profile_distance(0.0, d, v, a) == 0.0
    s = profile_distance(f * total, d, v, a)
    assert 0.0 <= s <= d * (1 + 1e-12)
    # passing s on the way takes no longer than stopping at s from rest
    assert f * total <= rest_to_rest(s, v, a) * (1 + 1e-9) + 1e-9
    # the profile is symmetric: braking mirrors accelerating
    assert profile_distance(total - f * total, d, v, a) == pytest.approx(d - s, abs=1e-9 * d)


@given(st.floats(1e-3, 1e4), speeds, accels, st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_profile_distance_never_goes_back(d: float, v: float, a: float, f: float, g: float) -> None:
    total = rest_to_rest(d, v, a)
    lo, hi = sorted((f, g))
    assert profile_distance(lo * total, d, v, a) <= profile_distance(hi * total, d, v, a) + 1e-9


def test_braking_distance() -> None:
    assert braking_distance(10.0, 20.0) == 2.5
    assert braking_distance(10.0, math.inf) == 0.0
    assert braking_distance(0.0, 1.0) == 0.0


def test_a_route_stops_and_turns_at_every_corner() -> None:
    dyn = Dynamics(accel=20.0, turn_rate=1.0, turn_accel=2.0)
    start = Pose(0.0, 0.0, 0.0)
    t, end = route_time(start, [(100.0, 0.0), (100.0, 100.0)], 10.0, dyn)
    # straight 100 cm (10 + 0.5 s), a quarter turn (π/2 ≥ ω²/α = 0.5: π/2 + 0.5 s), 100 cm
    assert t == pytest.approx(2 * 10.5 + (math.pi / 2 + 0.5))
    assert (end.x, end.y, end.heading) == pytest.approx((100.0, 100.0, math.pi / 2))
    ideal, _ = route_time(start, [(100.0, 0.0), (100.0, 100.0)], 10.0)
    assert ideal == 20.0


def test_turns_take_the_short_way() -> None:
    assert turn_angle(0.1, -0.1) == pytest.approx(0.2)
    assert turn_angle(3.0, -3.0) == pytest.approx(2 * math.pi - 6.0)


def test_a_move_cut_in_its_turn_brakes_the_turn() -> None:
    dyn = Dynamics(accel=20.0, turn_rate=1.0, turn_accel=2.0)
    start = Pose(0.0, 0.0, math.pi / 2)
    turning = dyn.turn(math.pi / 2)  # π/2 + 0.5 s
    cut = stop_after(start, (100.0, 0.0), 100.0, 10.0, dyn, 0.25)
    # at 0.25 s: turned 2·0.25²/2 = 0.0625 rad at 0.5 rad/s, braking 0.5²/4 = 0.0625 more
    assert (cut.pose.x, cut.pose.y) == (0.0, 0.0)
    assert cut.pose.heading == pytest.approx(math.pi / 2 - 0.125)
    assert (cut.moving, cut.braking, cut.travelled) == pytest.approx((0.25, 0.25, 0.0))
    assert turning > 0.25


def test_a_move_cut_in_its_straight_stops_within_its_length() -> None:
    dyn = Dynamics(accel=20.0, turn_rate=1.0, turn_accel=2.0)
    start = Pose(0.0, 0.0, 0.0)
    cut = stop_after(start, (200.0, 0.0), 100.0, 10.0, dyn, 5.0)
    # 5 s in (no turn): 2.5 cm of ramp + 9.5·... : 0.5 s up (2.5 cm), 4.5 s at 10 → 47.5 cm,
    # then braking 0.5 s, 2.5 cm more
    assert cut.travelled == pytest.approx(50.0)
    assert (cut.pose.x, cut.pose.y, cut.pose.heading) == pytest.approx((50.0, 0.0, 0.0))
    assert (cut.moving, cut.braking) == pytest.approx((5.0, 0.5))
    done = stop_after(start, (200.0, 0.0), 100.0, 10.0, dyn, 1e6)
    assert done.travelled == 100.0 and done.braking == 0.0
    assert done.moving == pytest.approx(dyn.straight(100.0, 10.0))


@given(st.floats(0.0, 60.0), st.floats(-3.0, 3.0), st.floats(1.0, 300.0))
def test_a_cut_move_never_leaves_its_segment(t: float, heading: float, length: float) -> None:
    dyn = Dynamics(accel=8.0, turn_rate=1.0, turn_accel=2.0)
    cut = stop_after(Pose(0.0, 0.0, heading), (300.0, 40.0), length, 5.0, dyn, t)
    along = math.hypot(cut.pose.x, cut.pose.y)
    assert along <= length * (1 + 1e-12)
    assert abs(cut.pose.x * 40.0 - cut.pose.y * 300.0) <= 1e-9 * 300.0 * max(along, 1.0)
    assert 0.0 <= cut.moving <= t + 1e-12 and cut.braking >= 0.0


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, "fast", True])
def test_limits_must_be_positive_numbers(bad: object) -> None:
    with pytest.raises(ValueError, match=r"robot\.accel"):
        Dynamics(accel=bad)  # type: ignore[arg-type]


def test_file_limits_and_their_table() -> None:
    assert limit_value("[robot] accel", math.inf) == math.inf
    assert limit_value("[robot] accel", 3) == 3.0
    for bad in (math.nan, 0.0, 1e13, "x"):
        with pytest.raises(ScenarioError, match=r"\[robot\] accel"):
            limit_value("[robot] accel", bad)
    assert limits_table(IDEAL) == {}
    assert limits_table(Dynamics(accel=2.0)) == {"accel": 2.0}


@given(st.floats(0.0, 8.0), st.floats(-3.0, 3.0))
def test_a_command_renewed_in_its_direction_costs_nothing(t1: float, heading: float) -> None:
    """Keep moving (model §6.3): cutting a ride and renewing it towards the same target,
    turning or driving, ends when the uncut ride would have ended."""
    dyn = Dynamics(accel=8.0, turn_rate=1.0, turn_accel=2.0)
    start, target = Moving(Pose(0.0, 0.0, heading)), (300.0, 40.0)
    whole = ride(start, target, 200.0, 5.0, dyn, math.inf)
    cut = ride(start, target, 200.0, 5.0, dyn, t1)
    if cut.state.facing is None and cut.state.speed == 0.0 and t1 < whole.total:
        return  # not started: nothing carries over
    left = 200.0 - math.dist((0.0, 0.0), cut.state.stopping_point(dyn.accel))
    renewed = ride(cut.state, target, left, 5.0, dyn, math.inf)
    assert t1 + renewed.total == pytest.approx(max(whole.total, t1), rel=1e-9, abs=1e-9)
    assert renewed.state.pose.point == pytest.approx(whole.state.pose.point, abs=1e-6)
