"""The root of the doors planner: its pre-FSS and its search (doors spec §5, §6.1, §12).

Before the initial FSS computation, :func:`pre_fss` bounds the first subgoals
of every candidate it may make (what the robot may move towards while it
runs); under bound pruning the computation costs only the root's options that
may survive the first pruning (:func:`root_pruned`). :func:`safe_leg` and
:func:`tour_rest` are the parts of the *safe route now* and *tour now*
candidates' costs the planner keeps.
"""

from __future__ import annotations

import math

import numpy as np

from pacs.core.geometry import Point, Segment
from pacs.core.overlap import PreFss, terminal_cap
from pacs.doors.bounds import incumbent, probe, root_bounds, root_needed
from pacs.doors.model import (
    FALLBACK,
    RULED_OUT,
    JointBelief,
    best_tour,
    safe_route,
    tour_cost,
    undecided,
)
from pacs.doors.scenario import DoorsScenario
from pacs.doors.search import Searcher, SearchResult

__all__ = ["pre_fss", "root_pruned", "safe_leg", "tour_rest"]


def pre_fss(s: DoorsScenario, sr: Searcher, x: Point, b: JointBelief, prunes: bool) -> PreFss:
    """A superset of the first subgoals of the initial FSS computation at ``(x, B)`` (spec §6.1).

    In order: *safe route now* (its subgoal and exact cost ``S(x, B)``), every
    undecided door point ``G_k`` (the tour's first subgoal is one of them),
    bounded by ``|x G_k|/v + R(G_k)``, and *observe at z* for every successor
    ``z`` of the root, bounded by ``|x z|/v + t_obs + R(z)``, where ``R(q)`` is
    the least route time from ``q``: ``min(fallback(q), min door_k(q))`` over
    the doors not ruled out. Under a pruning estimator (``prunes``) the terminal
    candidate whose exact cost exceeds the other's (*safe route now* against
    *tour now*, ``T_tour(x, B)``) by more than :data:`~pacs.core.overlap.CAP_TOL`
    is left out (the doors' entries for the tour), with the motion capped so that
    it is surely pruned (:func:`~pacs.core.overlap.terminal_cap`).
    """
    leg = s.leg
    open_doors = [k for k, e in enumerate(b) if e is not RULED_OUT]
    # R at the observation points, from the searcher's route times (door points are
    # observation points too).
    least = np.minimum(sr.fallback_times, sr.door_times[:, open_doors].min(axis=1, initial=np.inf))

    safe_cost, route = safe_route(s, x, b)
    safe_at = s.fallback_entrance if route == FALLBACK else s.doors[route].position
    g_idx = np.array([sr.points.index(s.doors[k].position) for k in undecided(b)], np.intp)
    z_idx = sr.successors(x, b)
    gs, zs = sr.points.xy[g_idx], sr.points.xy[z_idx]
    door_lb = leg.many(np.hypot(gs[:, 0] - x[0], gs[:, 1] - x[1])) + least[g_idx]
    obs_lb = leg.many(np.hypot(zs[:, 0] - x[0], zs[:, 1] - x[1])) + s.observation_time
    obs_lb = obs_lb + least[z_idx]
    parts = [(np.array([safe_at], dtype=np.float64), np.array([safe_cost])), (gs, door_lb)]
    cap = math.inf
    if prunes:
        tour_cost_x = best_tour(s, x, b)[0]
        if (c := terminal_cap(safe_cost, tour_cost_x, leg)) > 0.0:
            parts, cap = parts[1:], c
        elif (c := terminal_cap(tour_cost_x, safe_cost, leg)) > 0.0:
            parts, cap = parts[:1], c
    parts.append((zs, obs_lb))
    return PreFss(np.vstack([p for p, _ in parts]), np.concatenate([c for _, c in parts]), cap)


def root_pruned(
    s: DoorsScenario, sr: Searcher, x0: Point, b: JointBelief, near: Segment, workers: int = 1
) -> SearchResult:
    """The root's search, costing only its options that may survive the first pruning (spec §12).

    With the robot anywhere on ``near`` (from the root ``x0`` to ``e``) when
    the candidates are pruned, each costed candidate bounds every other
    (:func:`~pacs.doors.bounds.incumbent`). *Safe route now* and *tour now*
    first, then the probe — of the options that may survive, the one of
    least bound with the robot at ``e`` — then every option
    :func:`~pacs.doors.bounds.root_needed` keeps against the least bounds
    (costed on ``workers`` threads).
    """
    leg = s.leg
    e = near.end
    job = sr.prepare(x0, b)
    tour = sr.tour(job)
    sub, length = safe_leg(s, job.safe[1])
    g1 = s.doors[tour[1][0]].position
    best = min(
        incumbent(x0, e, sub, leg(length), leg),
        incumbent(x0, e, g1, tour_rest(s, b, tour[1]), leg),
    )
    succ = job.arrays[0]
    lower, at_e = root_bounds(x0, e, sr.points.xy[succ], job.dx, sr.betas(job), leg)
    at = probe(at_e, root_needed(lower, best))
    if at >= 0:
        got = sr.cost_options(job, np.array([at], dtype=np.intp))
        rest = float(got.cost[0]) - leg(float(job.dx[at]))
        best = min(best, incumbent(x0, e, sr.points.point(int(succ[at])), rest, leg))
    needed = root_needed(lower, best)
    if at >= 0:
        needed[at] = True
    # the probe is costed again with the others: one batch, in successor order,
    # rather than a copy of a large batch to insert it (it counts once)
    idx = np.flatnonzero(needed)
    return sr.assemble(job, tour, [(idx, sr.cost_options(job, idx, workers))])


def safe_leg(s: DoorsScenario, route: int) -> tuple[Point, float]:
    """The safe candidate's first subgoal and route length (cm) for ``route`` (−1: fallback)."""
    if route == FALLBACK:
        return s.fallback_entrance, s.fallback_length
    return s.doors[route].position, s.doors[route].route_length


def tour_rest(s: DoorsScenario, b: JointBelief, seq: tuple[int, ...]) -> float:
    """The tour candidate's ``rest_p`` (s): its cost from ``G_σ1`` onwards (spec §5)."""
    return tour_cost(s, s.doors[seq[0]].position, b, seq)
