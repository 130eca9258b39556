"""What a planner charges for a leg (model §6.4): ``T(d)``, its inverse and its kernels."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pacs.core.legs import LegTime, leg_seconds, share_seconds
from pacs.core.motion import rest_to_rest

SPEEDS = st.sampled_from([5.0, 50.0, 123.4])
ACCELS = st.sampled_from([0.5, 10.0, 100.0, 1e6, math.inf])
LENGTHS = st.floats(0.0, 5000.0, allow_nan=False)


def test_the_paper_s_robot_pays_distance_over_speed() -> None:
    leg = LegTime(50.0)
    assert leg.ideal and leg(123.0) == 123.0 / 50.0
    assert leg.route(100.0, 23.0) == (100.0 + 23.0) / 50.0  # summed, then divided
    d = np.array([0.0, 3.0, 700.0])
    assert np.array_equal(leg.many(d), d / 50.0)
    assert np.array_equal(leg.route_many(d, 1.5), (d + 1.5) / 50.0)
    assert leg.within(2.0) == 100.0


def test_a_driving_leg_is_the_trapezoid() -> None:
    leg = LegTime(50.0, 100.0)  # full speed after 0.5 s over 12.5 cm
    assert leg(25.0) == pytest.approx(25.0 / 50.0 + 0.5)  # d = v²/a: cruise begins
    assert leg(4.0) == pytest.approx(2.0 * math.sqrt(4.0 / 100.0))
    assert leg(1000.0) == pytest.approx(20.5)
    assert leg(0.0) == 0.0 and leg(-1.0) == 0.0
    assert leg.route(1000.0, 4.0) == leg(1000.0) + leg(4.0)


@given(LENGTHS, LENGTHS, SPEEDS, ACCELS)
def test_legs_are_increasing_and_subadditive(d, e, v, a) -> None:
    leg = LegTime(v, a)
    lo, hi = sorted((d, e))
    assert leg(lo) <= leg(hi)
    assert leg(d + e) <= leg(d) + leg(e) + 1e-9 * (1.0 + leg(d + e))
    assert leg(d) >= d / v  # never faster than the paper's robot


@settings(deadline=None)  # the first example compiles the kernels
@given(st.lists(LENGTHS, min_size=1, max_size=8), SPEEDS, ACCELS)
def test_every_form_computes_the_same_floats(ds, v, a) -> None:
    leg = LegTime(v, a)
    many = leg.many(np.array(ds))
    for d, m in zip(ds, many.tolist(), strict=True):
        assert (
            m
            == leg(d)
            == leg_seconds(d, v, a)
            == getattr(leg_seconds, "py_func", leg_seconds)(d, v, a)
        )
        assert leg(d) == rest_to_rest(d, v, a)
        assert share_seconds(0.3, d, v, a) == (0.3 * d / v if a == math.inf else 0.3 * leg(d))


@given(st.floats(0.0, 500.0, allow_nan=False), SPEEDS, ACCELS)
def test_within_is_the_inverse(t, v, a) -> None:
    leg = LegTime(v, a)
    d = leg.within(t)
    assert leg(d) <= t * (1 + 1e-12) + 1e-12
    if t > 0:
        assert leg(d * (1 + 1e-9) + 1e-9) > t * (1 - 1e-12)
    assert leg.within(-1.0) == 0.0 and leg.within(math.nan) == 0.0
