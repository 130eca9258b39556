"""Observation points of the doors world: the lattice in a convex hull (doors spec §4).

Lengths in cm. Pure functions of points and the lattice spacing.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from pacs.core.geometry import Point, convex_hull, cross

__all__ = ["HULL_TOL", "convex_hull", "in_hull", "lattice_box", "observation_points"]

#: Tolerance (cm²) on cross products with the hull edges, and (cm) on the distance to
#: a degenerate hull's segment and to a door point.
HULL_TOL = 1e-9


def lattice_box(points: list[Point], spacing: float) -> tuple[int, int, int, int]:
    """Index bounds ``i0, i1, j0, j1`` of the lattice cells around ``points``."""
    xs = [p[0] for p in points]
    ys = [p[1] for p in points]
    return (
        math.floor(min(xs) / spacing) - 1,
        math.ceil(max(xs) / spacing) + 1,
        math.floor(min(ys) / spacing) - 1,
        math.ceil(max(ys) / spacing) + 1,
    )


def in_hull(hull: list[Point], pts: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether each of ``pts`` is inside or on the hull (spec §4 tolerances)."""
    if len(hull) == 1:
        d = np.hypot(pts[:, 0] - hull[0][0], pts[:, 1] - hull[0][1])
        return np.asarray(d <= HULL_TOL)
    if len(hull) == 2:
        a, b = np.asarray(hull[0]), np.asarray(hull[1])
        ab = b - a
        t = np.clip(((pts - a) @ ab) / float(ab @ ab), 0.0, 1.0)
        near = a + t[:, None] * ab
        return np.asarray(np.hypot(*(pts - near).T) <= HULL_TOL)
    ok = np.ones(len(pts), dtype=bool)
    for i, p in enumerate(hull):
        q = hull[(i + 1) % len(hull)]
        ok &= cross(p, q, pts) >= -HULL_TOL
    return ok


def observation_points(
    start: Point, doors: list[Point], spacing: float
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """All observation points in (x, y) lexicographic order, and their door indices.

    The lattice ``{(i·h, j·h)}`` inside or on the hull of ``start`` and the door
    points, with every lattice point within 1e-9 cm of a door point replaced by that
    door point, plus every door point. The second array holds, per point, the
    0-based door index, or −1 for a lattice point.
    """
    hull = convex_hull([start, *doors])
    i0, i1, j0, j1 = lattice_box([start, *doors], spacing)
    ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1), indexing="ij")
    pts = np.stack([ii.ravel() * spacing, jj.ravel() * spacing], axis=1).astype(np.float64)
    pts = pts[in_hull(hull, pts)]
    keep = np.ones(len(pts), dtype=bool)
    for g in doors:
        keep &= np.hypot(pts[:, 0] - g[0], pts[:, 1] - g[1]) > HULL_TOL
    pts = np.concatenate([pts[keep], np.asarray(doors, dtype=np.float64)])
    door = np.concatenate([np.full(int(keep.sum()), -1, dtype=np.intp), np.arange(len(doors))])
    order = np.lexsort((pts[:, 1], pts[:, 0]))
    return np.asarray(pts[order]), np.asarray(door[order], dtype=np.intp)
