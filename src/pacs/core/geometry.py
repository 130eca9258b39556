"""Plane geometry shared by the worlds (model §2, §4; the doors world's hull, doors spec §4).

All lengths are in centimetres. Points are ``(x, y)`` tuples of floats or
arrays whose last axis has length 2. Every function here is pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Metres per centimetre: pacs works in cm; simulators and viewers (IR-SIM,
#: Foxglove) in m. The one conversion.
M_PER_CM = 0.01

Point = tuple[float, float]

#: Tolerance on cross products for "inside or on a triangle" (cm², model §4).
TRIANGLE_TOL = 1e-9


@dataclass(frozen=True, slots=True)
class Segment:
    """A straight stretch the robot may be anywhere on, from ``start`` to ``end`` (cm).

    ``start == end`` is a point: the robot stands there.
    """

    start: Point
    end: Point


def point(p: ArrayLike) -> Point:
    """Return ``p`` as a ``(float, float)`` tuple."""
    x, y = np.asarray(p, dtype=float).reshape(2)
    return (float(x), float(y))


def dist(p: Point, q: Point) -> float:
    """Euclidean distance ``|pq|`` (cm)."""
    return math.hypot(q[0] - p[0], q[1] - p[1])


def dists(p: ArrayLike, q: ArrayLike) -> NDArray[np.float64]:
    """Vectorised Euclidean distance between point arrays (broadcasting)."""
    d = np.asarray(q, dtype=float) - np.asarray(p, dtype=float)
    return np.hypot(d[..., 0], d[..., 1])


def cross(o: ArrayLike, a: ArrayLike, p: ArrayLike) -> NDArray[np.float64]:
    """Cross product ``(a − o) × (p − o)`` (cm²), vectorised over ``p``."""
    o_ = np.asarray(o, dtype=float)
    a_ = np.asarray(a, dtype=float)
    p_ = np.asarray(p, dtype=float)
    return (a_[..., 0] - o_[..., 0]) * (p_[..., 1] - o_[..., 1]) - (a_[..., 1] - o_[..., 1]) * (
        p_[..., 0] - o_[..., 0]
    )


def in_triangle(
    a: ArrayLike, b: ArrayLike, c: ArrayLike, p: ArrayLike, tol: float = TRIANGLE_TOL
) -> NDArray[np.bool_]:
    """Whether ``p`` is inside or on the closed triangle ``a, b, c``.

    A point counts when its three cross products with the edges ``ab``, ``bc``,
    ``ca`` are all ``≥ −tol`` or all ``≤ tol``, whichever the orientation
    (model §4).
    """
    c1 = cross(a, b, p)
    c2 = cross(b, c, p)
    c3 = cross(c, a, p)
    pos = (c1 >= -tol) & (c2 >= -tol) & (c3 >= -tol)
    neg = (c1 <= tol) & (c2 <= tol) & (c3 <= tol)
    return np.asarray(pos | neg)


def convex_hull(points: list[Point]) -> list[Point]:
    """Counter-clockwise convex hull (Andrew's monotone chain), collinear points dropped.

    Returns one point when all coincide and two for a degenerate (collinear) set.
    """
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts

    def half(seq: list[Point]) -> list[Point]:
        out: list[Point] = []
        for p in seq:
            while len(out) >= 2 and float(cross(out[-2], out[-1], p)) <= 0.0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    hull = lower[:-1] + upper[:-1]
    if len(hull) < 3:  # collinear: the two extreme points
        return [pts[0], pts[-1]]
    return hull


def line_distance(a: ArrayLike, b: ArrayLike, p: ArrayLike) -> NDArray[np.float64]:
    """Distance (cm) from ``p`` to the infinite line through ``a`` and ``b``."""
    a_ = np.asarray(a, dtype=float)
    b_ = np.asarray(b, dtype=float)
    length = float(np.hypot(*(b_ - a_)))
    return np.asarray(np.abs(cross(a_, b_, p)) / length)


def segment_distance(a: Point, b: Point, p: ArrayLike) -> NDArray[np.float64]:
    """Distance (cm) from each ``p`` to the closed segment ``a → b`` (to ``a`` when ``a == b``).

    The foot is ``a + t·(b − a)``, ``t = clip(((p − a)·(b − a))/|ab|², 0, 1)``.
    """
    p_ = np.asarray(p, dtype=float).reshape(-1, 2)
    ux, uy = b[0] - a[0], b[1] - a[1]
    n2 = ux * ux + uy * uy
    dx, dy = p_[:, 0] - a[0], p_[:, 1] - a[1]
    if n2 == 0.0:
        return np.asarray(np.hypot(dx, dy))
    t = np.clip((dx * ux + dy * uy) / n2, 0.0, 1.0)
    return np.asarray(np.hypot(dx - t * ux, dy - t * uy))


def triangle_area(a: Point, b: Point, c: Point) -> float:
    """Unsigned area (cm²) of the triangle ``a, b, c``."""
    return abs(float(cross(a, b, c))) / 2.0


def lattice_in_triangle(a: Point, b: Point, c: Point, spacing: float) -> NDArray[np.float64]:
    """Lattice points ``(i·h, j·h)`` inside or on the triangle ``a, b, c``.

    The lattice is anchored at the world origin (model §4). Returned as an
    ``(n, 2)`` array in (x, y) lexicographic order.
    """
    xs = (a[0], b[0], c[0])
    ys = (a[1], b[1], c[1])
    i0, i1 = math.floor(min(xs) / spacing) - 1, math.ceil(max(xs) / spacing) + 1
    j0, j1 = math.floor(min(ys) / spacing) - 1, math.ceil(max(ys) / spacing) + 1
    ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1), indexing="ij")
    pts = np.stack([ii.ravel() * spacing, jj.ravel() * spacing], axis=1)
    inside = in_triangle(a, b, c, pts)
    return np.asarray(pts[inside])


def lexsort_points(pts: NDArray[np.float64]) -> NDArray[np.intp]:
    """Indices that sort points by ascending x, then ascending y."""
    return np.lexsort((pts[:, 1], pts[:, 0]))
