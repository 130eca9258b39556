"""Plane geometry (pacs.core.geometry): lattice, triangle membership, distances."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pacs.core.geometry import (
    cross,
    dist,
    in_triangle,
    lattice_in_triangle,
    lexsort_points,
    line_distance,
    triangle_area,
)

coord = st.floats(-1e3, 1e3, allow_nan=False)


def test_lattice_in_triangle_is_anchored_at_the_origin_and_sorted() -> None:
    pts = lattice_in_triangle((0.0, 0.0), (100.0, 0.0), (0.0, 100.0), 50.0)
    assert sorted(map(tuple, pts.tolist())) == [
        (0.0, 0.0), (0.0, 50.0), (0.0, 100.0), (50.0, 0.0), (50.0, 50.0), (100.0, 0.0),
    ]  # fmt: skip
    np.testing.assert_array_equal(lexsort_points(pts), np.arange(len(pts)))


@settings(max_examples=200, deadline=None)
@given(st.tuples(coord, coord), st.tuples(coord, coord), st.tuples(coord, coord))
def test_vertices_and_centroid_are_inside(a, b, c) -> None:
    pts = np.array([a, b, c])
    assert in_triangle(a, b, c, pts).all()
    if triangle_area(a, b, c) > 1e-3:
        centroid = pts.mean(axis=0)
        assert in_triangle(a, b, c, centroid[None, :]).all()
        far = centroid + 1e4 * (centroid - np.array(a)) / max(dist(tuple(centroid), a), 1e-9)
        assert not in_triangle(a, b, c, far[None, :]).any()


def test_distances() -> None:
    assert dist((0.0, 0.0), (3.0, 4.0)) == 5.0
    assert float(line_distance((0.0, 0.0), (10.0, 0.0), (5.0, 7.0))) == 7.0
    assert float(cross((0.0, 0.0), (1.0, 0.0), (0.0, 1.0))) == 1.0  # counter-clockwise
    assert triangle_area((0.0, 0.0), (4.0, 0.0), (0.0, 3.0)) == 6.0
    assert math.isclose(float(line_distance((0.0, 0.0), (1.0, 1.0), (1.0, 0.0))), math.sqrt(0.5))
