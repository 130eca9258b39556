"""Where a wall may not be: the pieces of a segment that keep a distance from convex shapes.

A scene (:func:`pacs.core.scene.wall_scene`) keeps its walls clear of where
the robot is sent: the area it moves in before it decides (a convex polygon)
and the routes it drives after (segments). The set of points of a segment
``ab`` closer than ``c`` to a convex shape is one interval of ``ab`` (the
shape grown by ``c`` is convex), computed exactly here: the grown shape is
the shape itself together with a capsule (a rectangle and two discs) round
each edge. Pure functions; lengths in cm.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from pacs.core.geometry import Point

__all__ = ["clear_pieces", "near_interval"]

#: Pieces of a wall shorter than this (cm) are dropped.
MIN_PIECE = 1e-9

Interval = tuple[float, float]


def _linear(t: Interval, alpha: float, beta: float, lo: float, hi: float) -> Interval | None:
    """``t`` restricted to where ``lo < alpha + beta·t < hi``; ``None`` when empty."""
    t0, t1 = t
    if beta == 0.0:
        return t if lo < alpha < hi else None
    a, b = (lo - alpha) / beta, (hi - alpha) / beta
    t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
    return (t0, t1) if t0 < t1 else None


def _disc(a: Point, d: Point, centre: Point, c: float) -> Interval | None:
    """Where ``a + t·d`` is closer than ``c`` to ``centre`` (any real ``t``)."""
    fx, fy = a[0] - centre[0], a[1] - centre[1]
    qa = d[0] * d[0] + d[1] * d[1]
    qb = 2.0 * (fx * d[0] + fy * d[1])
    qc = fx * fx + fy * fy - c * c
    disc = qb * qb - 4.0 * qa * qc
    if qa == 0.0 or disc <= 0.0:
        return None
    root = math.sqrt(disc)
    return ((-qb - root) / (2.0 * qa), (-qb + root) / (2.0 * qa))


def _strip(a: Point, d: Point, u: Point, v: Point, c: float) -> Interval | None:
    """Where ``a + t·d`` is within ``c`` of segment ``uv`` and projects inside it."""
    ex, ey = v[0] - u[0], v[1] - u[1]
    length = math.hypot(ex, ey)
    ex, ey = ex / length, ey / length
    fx, fy = a[0] - u[0], a[1] - u[1]
    t = _linear((-math.inf, math.inf), fx * ex + fy * ey, d[0] * ex + d[1] * ey, 0.0, length)
    if t is None:
        return None
    return _linear(t, fx * -ey + fy * ex, d[0] * -ey + d[1] * ex, -c, c)


def _inside(a: Point, d: Point, polygon: Sequence[Point]) -> Interval | None:
    """Where ``a + t·d`` is strictly inside the counter-clockwise ``polygon`` (≥ 3 points)."""
    t: Interval | None = (-math.inf, math.inf)
    for i, u in enumerate(polygon):
        v = polygon[(i + 1) % len(polygon)]
        ex, ey = v[0] - u[0], v[1] - u[1]
        # cross(u, v, p) = ex·(p_y − u_y) − ey·(p_x − u_x) > 0
        alpha = ex * (a[1] - u[1]) - ey * (a[0] - u[0])
        beta = ex * d[1] - ey * d[0]
        if t is None or (t := _linear(t, alpha, beta, 0.0, math.inf)) is None:
            return None
    return t


def near_interval(a: Point, b: Point, shape: Sequence[Point], c: float) -> Interval | None:
    """The part ``[t0, t1] ⊆ [0, 1]`` of segment ``ab`` closer than ``c`` to ``shape``.

    Args:
        a: the segment's first end (cm).
        b: its other end (cm).
        shape: a point, a segment (two points) or a counter-clockwise convex polygon.
        c: the distance (cm).

    Returns:
        The interval of ``t`` (the point ``a + t·(b − a)``), or ``None`` when no
        point of ``ab`` is that close.
    """
    d = (b[0] - a[0], b[1] - a[1])
    parts: list[Interval | None] = [_disc(a, d, p, c) for p in shape]
    if len(shape) >= 2:
        edges = zip(shape, [*shape[1:], shape[0]], strict=True) if len(shape) > 2 else [shape]
        parts += [_strip(a, d, u, v, c) for u, v in edges if u != v]
    if len(shape) > 2:
        parts.append(_inside(a, d, shape))
    found = [p for p in parts if p is not None]
    if not found:
        return None
    t0, t1 = max(0.0, min(p[0] for p in found)), min(1.0, max(p[1] for p in found))
    return (t0, t1) if t0 < t1 else None


def clear_pieces(
    a: Point, b: Point, shapes: Sequence[Sequence[Point]], c: float
) -> list[tuple[Point, Point]]:
    """The pieces of segment ``ab`` at least ``c`` (cm) from every one of ``shapes``.

    Each shape is a point, a segment or a counter-clockwise convex polygon; pieces
    shorter than :data:`MIN_PIECE` are dropped.
    """
    cuts = sorted(i for s in shapes if (i := near_interval(a, b, s, c)) is not None)
    length = math.dist(a, b)

    def at(t: float) -> Point:
        return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))

    pieces: list[tuple[Point, Point]] = []
    lo = 0.0
    for t0, t1 in [*cuts, (1.0, 1.0)]:
        if (t0 - lo) * length > MIN_PIECE:
            pieces.append((a if lo == 0.0 else at(lo), b if t0 == 1.0 else at(t0)))
        lo = max(lo, t1)
    return pieces
