"""Planning-action consistency: the consistent action space along ``x → y*`` (model §6).

A point ``z(s) = x + s·u``, ``u = (y* − x)/|y* − x|``, is consistent with the
feasible subgoal space (FSS) when every subgoal ``q`` is ahead of it and
reachable from it by one arc of radius ``≥ r_min`` tangent to ``u``. With
``α = u·(q − x)`` and ``β = |u × (q − x)|`` the bound on ``s`` is ``α`` when
``β ≥ 2 r_min`` and ``α − sqrt(β (2 r_min − β))`` otherwise. The largest
consistent advance is

    D_a* = max(0, min(|y* − x|, min_q bound(q))).

All functions are pure. Lengths in cm. Safety first: a NaN or an infinity
anywhere in the computation (inputs or intermediate values) means "do not
move", ``D_a* = 0``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pacs.core.geometry import Point


def subgoal_bounds(x: Point, y_star: Point, fss: ArrayLike, r_min: float) -> NDArray[np.float64]:
    """Per-subgoal bound on the advance ``s`` along ``x → y*`` (cm)."""
    q = np.asarray(fss, dtype=float).reshape(-1, 2)
    dx, dy = y_star[0] - x[0], y_star[1] - x[1]
    norm = math.hypot(dx, dy)
    ux, uy = dx / norm, dy / norm
    rx, ry = q[:, 0] - x[0], q[:, 1] - x[1]
    alpha = ux * rx + uy * ry
    beta = np.abs(ux * ry - uy * rx)
    two_r = 2.0 * r_min
    inner = np.sqrt(np.maximum(beta * (two_r - beta), 0.0))
    return np.where(beta >= two_r, alpha, alpha - inner)


def consistent_distance(x: Point, y_star: Point, fss: ArrayLike, r_min: float) -> float:
    """``D_a*``: how far the robot may move from ``x`` towards ``y*`` (cm).

    Zero when the robot is already at ``y*`` or when no motion is consistent.
    """
    length = math.dist(x, y_star)
    if length == 0.0 or not (math.isfinite(length) and math.isfinite(r_min)):
        return 0.0
    with np.errstate(all="ignore"):
        bounds = subgoal_bounds(x, y_star, fss, r_min)
    if not np.all(np.isfinite(bounds)):
        return 0.0  # no consistent motion can be vouched for
    limit = float(np.min(bounds)) if bounds.size else length
    d_a = max(0.0, min(length, limit))
    return d_a if math.isfinite(d_a) else 0.0


def along(x: Point, y_star: Point, s: float) -> Point:
    """``z(s) = x + s·u`` (cm); ``x`` itself when ``x = y*``."""
    length = math.dist(x, y_star)
    if length == 0.0 or s == 0.0 or not (math.isfinite(s) and math.isfinite(length)):
        return x  # never a step on a value that is not finite
    f = s / length
    return (x[0] + f * (y_star[0] - x[0]), x[1] + f * (y_star[1] - x[1]))


def is_consistent(
    z: Point, heading: Point, fss: ArrayLike, r_min: float, tol: float = 1e-6
) -> bool:
    """Whether ``z`` (moving along unit ``heading``) is consistent with every subgoal.

    The criterion behind :func:`consistent_distance`, evaluated at one point:
    every ``q`` is ahead (``α ≥ 0``) and reachable by an arc of radius ``≥ r_min``
    tangent to the heading (``α ≥ sqrt(β (2 r_min − β))`` when ``β < 2 r_min``).
    """
    q = np.asarray(fss, dtype=float).reshape(-1, 2)
    rx, ry = q[:, 0] - z[0], q[:, 1] - z[1]
    alpha = heading[0] * rx + heading[1] * ry
    beta = np.abs(heading[0] * ry - heading[1] * rx)
    two_r = 2.0 * r_min
    need = np.where(beta >= two_r, 0.0, np.sqrt(np.maximum(beta * (two_r - beta), 0.0)))
    return bool(np.all(alpha - need >= -tol))
