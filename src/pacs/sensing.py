"""Gate-width belief, the stereo sensing model and observation outcomes (model §3).

Widths and errors are in cm. A belief is a uniform interval ``[a, b]``.
Everything here is a pure function; the vectorised :func:`predictive_cdf` is the
kernel the planner evaluates millions of times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Bins of predicted measurements with at most this probability are dropped.
BIN_DROP = 1e-12
#: Slack in the number of bins ``n = max(1, ceil(2e/δ − 1e-9))``.
BIN_SLACK = 1e-9


class Status(Enum):
    """What a belief says about the gate."""

    PASSABLE = "pass"
    IMPASSABLE = "impassable"
    UNDECIDED = "undecided"


@dataclass(frozen=True, slots=True)
class Belief:
    """Uniform belief ``W ~ U[a, b]`` on the gate width (cm)."""

    a: float
    b: float

    def status(self, robot_width: float) -> Status:
        """Passable if ``a ≥ w_r``, impassable if ``b ≤ w_r``, otherwise undecided."""
        if self.a >= robot_width:
            return Status.PASSABLE
        if self.b <= robot_width:
            return Status.IMPASSABLE
        return Status.UNDECIDED

    def p_pass(self, robot_width: float) -> float:
        """``P_pass([a, b]) = (b − w_r)/(b − a)`` clipped to ``[0, 1]``."""
        if self.b <= self.a:
            return 1.0 if self.a > robot_width else 0.0
        return min(1.0, max(0.0, (self.b - robot_width) / (self.b - self.a)))


@dataclass(frozen=True, slots=True)
class Outcomes:
    """Outcomes of one observation with error half-width ``e`` (model §3).

    Attributes:
        p_impassable: probability that the gate is then known impassable.
        p_pass: probability that the gate is then known passable.
        p_bins: probabilities ``P_j`` of the kept undecided bins.
        beliefs: posteriors ``I_j`` of the kept bins, shape ``(n, 2)``.
        bins: indices ``j`` of the kept bins among all ``n`` bins.
    """

    p_impassable: float
    p_pass: float
    p_bins: NDArray[np.float64]
    beliefs: NDArray[np.float64]
    bins: NDArray[np.intp]

    @property
    def count(self) -> int:
        """Outcomes counted by the planner: pass, impassable and kept bins."""
        return 2 + len(self.p_bins)


def n_bins(e: float, granularity: float) -> int:
    """Number of undecided bins ``n = max(1, ceil(2e/δ − 1e-9))`` for ``e > 0``."""
    return max(1, math.ceil(2.0 * e / granularity - BIN_SLACK))


def bin_edges(e: float, robot_width: float, granularity: float) -> NDArray[np.float64]:
    """Edges ``lo_0 < … < lo_{n−1} < hi_{n−1}`` of the bins of ``U = (w_r − e, w_r + e)``.

    ``lo_j = (w_r − e) + j·(2e/n)``; the last edge is exactly ``w_r + e``.
    """
    n = n_bins(e, granularity)
    width = 2.0 * e / n
    edges = (robot_width - e) + np.arange(n + 1, dtype=np.float64) * width
    edges[-1] = robot_width + e
    return np.asarray(edges, dtype=np.float64)


def _phi(s: NDArray[np.float64], e: ArrayLike) -> NDArray[Any]:
    """Antiderivative of ``clip((s + e)/(2e), 0, 1)`` that vanishes for ``s ≤ −e``."""
    e_ = np.asarray(e, dtype=np.float64)
    return np.where(s >= e_, s, np.square(np.maximum(s + e_, 0.0)) / (4.0 * e_))


def predictive_cdf(t: ArrayLike, a: ArrayLike, b: ArrayLike, e: ArrayLike) -> NDArray[np.float64]:
    """``F(t) = P(M ≤ t)`` for ``W ~ U[a, b]``, ``M = W + ε``, ``ε ~ U[−e, e]``, ``e > 0``.

    Closed form of ``(1/(b−a)) ∫_a^b clip((t − w + e)/(2e), 0, 1) dw``:
    ``F(t) = (Φ(t − a) − Φ(t − b))/(b − a)`` with ``Φ(s) = 0`` for ``s ≤ −e``,
    ``(s + e)²/(4e)`` for ``|s| < e`` and ``s`` for ``s ≥ e``. Vectorised
    (broadcasting over all arguments).
    """
    t_ = np.asarray(t, dtype=float)
    a_ = np.asarray(a, dtype=float)
    b_ = np.asarray(b, dtype=float)
    return np.asarray((_phi(t_ - a_, e) - _phi(t_ - b_, e)) / (b_ - a_), dtype=np.float64)


def outcomes(belief: Belief, e: float, robot_width: float, granularity: float) -> Outcomes:
    """Outcomes of observing with error half-width ``e`` from an undecided belief.

    With ``e = 0`` the width becomes known: *pass* with ``P_pass``, *impassable*
    otherwise. Else *impassable* when ``M ≤ w_r − e``, *pass* when
    ``M ≥ w_r + e``, and one undecided bin per cell of ``U`` with probability
    ``P_j = F(hi_j) − F(lo_j)`` and posterior
    ``I_j = [max(a, m_j − e), min(b, m_j + e)]`` (model §3).
    """
    a, b = belief.a, belief.b
    if e <= 0.0:
        pp = belief.p_pass(robot_width)
        empty = np.zeros(0)
        return Outcomes(1.0 - pp, pp, empty, np.zeros((0, 2)), np.zeros(0, dtype=np.intp))
    edges = bin_edges(e, robot_width, granularity)
    cdf = predictive_cdf(edges, a, b, e)
    p = np.diff(cdf)
    mid = (edges[:-1] + edges[1:]) / 2.0
    keep = np.flatnonzero(p > BIN_DROP)
    beliefs = np.stack([np.maximum(a, mid[keep] - e), np.minimum(b, mid[keep] + e)], axis=1)
    return Outcomes(float(cdf[0]), float(1.0 - cdf[-1]), p[keep], beliefs, keep)


def posterior(belief: Belief, measurement: float, e: float) -> Belief:
    """Exact posterior ``[max(a, M − e), min(b, M + e)]`` after measuring ``M``."""
    return Belief(max(belief.a, measurement - e), min(belief.b, measurement + e))


def classify(measurement: float, e: float, robot_width: float) -> Status:
    """Decision from a real measurement: depends only on ``M`` and ``e`` (model §3).

    With ``e = 0`` the measurement is the width itself.
    """
    if e <= 0.0:
        return Status.PASSABLE if measurement > robot_width else Status.IMPASSABLE
    if measurement <= robot_width - e:
        return Status.IMPASSABLE
    if measurement >= robot_width + e:
        return Status.PASSABLE
    return Status.UNDECIDED


def measurement_bin(measurement: float, e: float, robot_width: float, granularity: float) -> int:
    """Index of the bin of ``U`` that contains an undecided measurement ``M``."""
    edges = bin_edges(e, robot_width, granularity)
    j = int(np.searchsorted(edges, measurement, side="right")) - 1
    return min(max(j, 0), len(edges) - 2)
