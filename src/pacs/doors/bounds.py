"""Exact bound pruning of the doors world's searches (doors spec §12, "Bound pruning").

Every *observe at z'* option of an OR node ``(x, B)`` has an admissible lower
bound computed from the per-door outcome tables alone, without joining them:

    β(z') = t_obs + (Π_k M_k) · V(z')
    lower(x, z') = (|x z'|/v + β(z')) · (1 − BOUND_MARGIN)

where, for each door ``k`` of ``U(B)``, ``M_k`` is the probability mass of its
outcome table at ``z'`` and ``α_k`` its *availability*, ``Σ P(o)·q(o)/M_k`` with
``q = 1`` for *pass*, ``0`` for *impassable* and ``π(I_j)`` for bin ``j``; and
``V(z')`` is the expected time of perfect information at ``z'`` with doors
available independently with probabilities ``α_k``:

    V = Σ_i [Π_{i' < i} (1 − α_{k_i'})]·α_{k_i}·door_{k_i}(z') + [Π_i (1 − α_{k_i})]·S(z', B)

over the doors ``k_1, k_2, …`` of ``U(B)`` with ``door_k(z') < S(z', B)``,
ascending in ``door_k(z')`` (ties by index).

Why it is a lower bound. Every outcome's cost is at least its ``LB`` (``T ≥ LB``,
and ``S = LB`` when decided), and ``LB(z', B')`` is at least the expected minimum
route time over the doors that are available in ``B'`` (its normalisation only
removes doors, which raises a minimum). Doors are independent in every outcome
and across outcomes, so averaging that minimum over the joint outcomes is the
same minimum with door ``k`` available with its marginal probability ``α_k``:
``Σ_o P_o·LB_o ≥ (Π M_k)·V``. The improvement estimate of a candidate is
``ΔC = Σ P·ρ·(T − LB)`` with ``ρ ∈ [0, 1]``, so ``C − ΔC ≥ |x z'|/v + t_obs + Σ P·LB``
as well: the bound is below both the option's cost (what a one-step search
compares) and its optimistic cost (what the pruning of candidates compares).
``BOUND_MARGIN`` covers the rounding of both sides (its relative size, 1e-7,
is about a million times the rounding of a sum of a few thousand products).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pacs.core.geometry import Point, segment_distance
from pacs.core.jit import njit
from pacs.core.legs import LegTime
from pacs.doors.batch import Tables
from pacs.doors.rules import safe_time
from pacs.doors.scenario import TIME_TOL

#: Relative margin taken off every lower bound (see the module's docstring).
BOUND_MARGIN = 1e-7

__all__ = [
    "BOUND_MARGIN",
    "commit_needed",
    "incumbent",
    "lower_bounds",
    "option_betas",
    "probe",
    "root_bounds",
    "root_needed",
]


@njit(cache=True, nogil=True)
def _beta_loop(  # the Numba kernel of option_betas
    succ: Any,
    u: Any,
    status: Any,
    off: Any,
    cnt: Any,
    codes: Any,
    probs: Any,
    ab: Any,
    dt: Any,
    fb: Any,
    t_obs: Any,
    w_r: Any,
) -> Any:
    ns = succ.shape[0]
    nu = u.shape[0]
    out = np.empty(ns)
    alpha = np.empty(nu)
    time = np.empty(nu)
    order = np.empty(nu, dtype=np.int64)
    for j in range(ns):
        z = succ[j]
        safe = safe_time(fb[z], dt[z], status)
        mass_all = 1.0
        n = 0
        for i in range(nu):
            mass = 0.0
            avail = 0.0
            first = off[j, i]
            for r in range(first, first + cnt[j, i]):
                p = probs[r]
                mass += p
                c = codes[r]
                if c == -1:
                    avail += p
                elif c >= 0:
                    a, b = ab[r, 0], ab[r, 1]
                    q = (b - w_r) / (b - a)
                    avail += p * min(1.0, max(0.0, q))
            mass_all *= mass
            t = dt[z, u[i]]
            if t < safe and mass > 0.0:
                # insert door i by (time, index): doors come in index order
                pos = n
                while pos > 0 and time[pos - 1] > t:
                    time[pos] = time[pos - 1]
                    alpha[pos] = alpha[pos - 1]
                    order[pos] = order[pos - 1]
                    pos -= 1
                time[pos] = t
                alpha[pos] = avail / mass
                order[pos] = i
                n += 1
        value, rest = 0.0, 1.0
        for m in range(n):
            value += rest * alpha[m] * time[m]
            rest *= 1.0 - alpha[m]
        value += rest * safe
        out[j] = t_obs + mass_all * value
    return out


def option_betas(
    succ: NDArray[np.int64],
    u: NDArray[np.int64],
    status: NDArray[np.int64],
    off: NDArray[np.int64],
    cnt: NDArray[np.int64],
    tab: Tables,
) -> NDArray[np.float64]:
    """``β(z')`` (s) of every successor: ``t_obs + (Π M_k)·V(z')`` (module docstring).

    Arguments as in :func:`pacs.doors.batch.search_batch_numba` (the per-door
    tables must be filled, as :meth:`~pacs.doors.search.Searcher.count` leaves them).
    """
    return np.asarray(
        _beta_loop(
            succ, u, status, off, cnt, tab.codes, tab.probs, tab.ab, tab.dt, tab.fb,
            tab.t_obs, tab.w_r,
        )
    )  # fmt: skip


def lower_bounds(travel: NDArray[np.float64], betas: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(travel + β)·(1 − BOUND_MARGIN)`` (s), ``travel`` the time to reach each ``z'``."""
    return (travel + betas) * (1.0 - BOUND_MARGIN)


def probe(lower: NDArray[np.float64], needed: NDArray[np.bool_]) -> int:
    """The option searched first: the least bound among ``needed`` (ties: the first), or −1."""
    if not needed.any():
        return -1
    masked = np.where(needed, lower, np.inf)
    return int(np.argmin(masked))


def commit_needed(
    first: float, lower: NDArray[np.float64], probe_at: int, probe_cost: float
) -> NDArray[np.bool_]:
    """The options a one-step search must cost to commit exactly as without pruning.

    The search commits by scanning its options in order and switching only to an
    option cheaper by more than 1e-9 s than the running best ``r``. With ``r₀``
    the running best after *safe route now* and *tour now* (``first``), and the
    probe (option ``probe_at``, cost ``probe_cost``) already costed, option
    ``j`` is needed unless ``lower_j ≥ θ_j``, where ``θ_j = r₀ − 1e-9``, or
    ``min(r₀ − 1e-9, probe_cost)`` when the probe comes before it: when the scan
    reaches ``j``, ``r ≤ r₀`` and ``r ≤ probe_cost + 1e-9``, so an option costing at
    least ``θ_j`` is not cheaper than ``r`` by more than 1e-9 s and changes nothing.
    """
    theta = np.full(len(lower), first - TIME_TOL)
    if probe_at >= 0:
        after = np.arange(len(lower)) > probe_at
        theta[after] = np.minimum(theta[after], probe_cost)
    needed: NDArray[np.bool_] = lower < theta
    if probe_at >= 0:
        needed[probe_at] = False
    return needed


def root_bounds(
    x0: Point, e: Point, xy: NDArray[np.float64], dx: NDArray[np.float64],
    betas: NDArray[np.float64], leg: LegTime,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # fmt: skip
    """The root's options' bounds for :func:`root_needed`, and with the robot at ``e`` (s).

    ``xy`` are the successors, ``dx`` their distances from ``x0`` (cm). The
    first is the bound with the robot at ``x0`` (the paper's robot, whose
    costs all fall by ``|x0 x|/v`` along the segment), or for a robot that
    drives (legs ``T(d)``, spec §2) the least anywhere on ``x0 → e``,
    ``T(dist(z', x0 e)) + β``; the second (the probe's key) is at ``e``. At
    ``e == x0`` both are the bound at ``x0``.
    """
    lower = lower_bounds(leg.many(dx), betas)
    if e == x0:
        return lower, lower
    at_e = lower_bounds(leg.many(np.hypot(xy[:, 0] - e[0], xy[:, 1] - e[1])), betas)
    if not leg.ideal:
        lower = lower_bounds(leg.many(segment_distance(x0, e, xy)), betas)
    return lower, at_e


def incumbent(x0: Point, e: Point, y: Point, rest: float, leg: LegTime) -> float:
    """An upper bound of a costed candidate's ``C_q(x)`` anywhere on ``x0 → e`` (s).

    The paper's robot: ``(|x0 e| + |e y|)/v + rest``: at ``x``, ``|x y| ≤ |x e| +
    |e y|`` and ``|x e| = |x0 e| − |x0 x|``, so the bound falls along the
    segment as the options' bounds do. A robot that drives: ``T(max(|x0 y|,
    |e y|)) + rest``, the most anywhere on it (``|x y|`` is convex along a
    segment, ``T`` increasing).
    """
    if leg.ideal:
        return (math.dist(x0, e) + math.dist(e, y)) / leg.speed + rest
    return leg(max(math.dist(x0, y), math.dist(e, y))) + rest


def root_needed(lower: NDArray[np.float64], best: float) -> NDArray[np.bool_]:
    """The root's options that may survive the first pruning (spec §12).

    Args:
        lower: each option's bound with the robot at the root ``x0`` (s).
        best: the least :func:`incumbent` bound of the candidates costed so far (s).

    With the robot on the segment from ``x0`` to ``e`` (a point when it stands
    still), ``|x z'| ≥ |x0 z'| − |x0 x|`` and ``C_q(x) ≤ best − |x0 x|/v``, so an
    option with ``lower > best + 1e-9`` has an optimistic cost ``C − ΔC`` above a
    candidate's cost anywhere on the segment: the pruning drops it
    (``C_p − ΔC_p > C_fp*``) and it is never the best plan.
    """
    needed: NDArray[np.bool_] = lower <= best + TIME_TOL
    return needed
