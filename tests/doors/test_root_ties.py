"""The exact tie of *tour now* and *observe at G_k* at a root with one undecided door.

In exact arithmetic the two cost the same; in floating point the last bit decides
which one pruning drops (a few per cent of roots, either way). Doors spec §5 "Exact
ties" fixes both sums and the tie rule; this test recomputes them from the spec's
words alone (plain floats, no pacs arithmetic) on random single-door roots and
checks the planner's costs bit for bit and its pruning decision.
"""

from __future__ import annotations

import math

import numpy as np

from pacs.core.estimators import Optimistic
from pacs.domains import load_scenario
from pacs.doors.model import PASSABLE, RULED_OUT, normalise, undecided
from pacs.doors.planner import DoorsPlanner
from pacs.doors.scenario import DoorsScenario
from pacs.doors.search import Searcher
from pacs.sensing import Belief


def _d(p: tuple[float, float], q: tuple[float, float]) -> float:
    return math.hypot(q[0] - p[0], q[1] - p[1])


def _safe(s: DoorsScenario, p: tuple[float, float], passable: list[int]) -> float:
    """§3: fallback first, then the passable doors by index, switching only when smaller."""
    v = s.max_speed
    best = (_d(p, s.fallback_entrance) + s.fallback_length) / v
    for j in passable:
        t = (_d(p, s.doors[j].position) + s.doors[j].route_length) / v
        if t < best:
            best = t
    return best


def spec_costs(
    s: DoorsScenario, x: tuple[float, float], k: int, ab: tuple[float, float], passable: list[int]
) -> tuple[float, float]:
    """``C_tour`` and ``C_observe`` at ``G_k`` as doors spec §5 "Exact ties" writes them."""
    v, t_obs, ell, w = s.max_speed, s.observation_time, s.doors[k].route_length, s.robot_width
    a, b = ab
    pi = min(1.0, max(0.0, (b - w) / (b - a)))
    g = s.doors[k].position
    safe = _safe(s, g, passable)
    safe_pass = _safe(s, g, sorted([*passable, k]))
    rest_tour = (t_obs + pi * ell / v) + (1.0 - pi) * safe
    rest_observe = (t_obs + (1.0 - pi) * safe) + pi * safe_pass
    first = _d(x, g) / v
    return first + rest_tour, first + rest_observe


def _roots(s: DoorsScenario, searcher: Searcher, n: int, seed: int):
    """Random roots ``(x0, B)`` with exactly one undecided door after normalisation."""
    rng = np.random.default_rng(seed)
    pts, w = searcher.points, s.robot_width
    found = 0
    while found < n:
        i = int(rng.integers(len(pts.xy)))
        if pts.door[i] >= 0:  # a door point: G_k is then not a successor
            continue
        x0, k = pts.point(i), int(rng.integers(s.k))
        r = s.doors[k].prior_range
        entries: list = [PASSABLE if rng.uniform() < 0.5 else RULED_OUT for _ in range(s.k)]
        entries[k] = Belief(
            float(w - r * rng.uniform(0.01, 1)), float(w + r * rng.uniform(0.01, 1))
        )
        b = normalise(s, x0, tuple(entries))
        if undecided(b) != [k]:
            continue
        found += 1
        yield x0, k, b


def test_tour_and_observe_at_the_door_follow_the_spec_bit_for_bit() -> None:
    differ = {"tour": 0, "observe": 0}
    for s in (load_scenario("building-small"), load_scenario("building-small").with_p0(0.3)):
        searcher = Searcher(s)
        for x0, k, b in _roots(s, searcher, 150, seed=7):
            planner = DoorsPlanner(s, x0, b, Optimistic(), searcher=searcher)
            planner.generate()
            g = s.doors[k].position
            (obs,) = [
                i
                for i, c in enumerate(planner.candidates)
                if c.kind == "observe" and c.subgoal == g
            ]
            assert planner.candidates[1].kind == "tour" and planner.candidates[1].tour == (k,)
            passable = [j for j, e in enumerate(b) if e is PASSABLE]
            tour_cost, observe_cost = spec_costs(s, x0, k, (b[k].a, b[k].b), passable)
            costs = planner.costs(x0).tolist()
            assert costs[1] == tour_cost and costs[obs] == observe_cost  # exactly
            if tour_cost != observe_cost:
                differ["tour" if tour_cost < observe_cost else "observe"] += 1
            # The tie rule: the best plan is the first minimum in candidate order; a
            # candidate p ≠ fp* is dropped exactly when C_p − ΔC_p > C_fp* (ΔC = 0 here:
            # neither has open nodes).
            costs[1], costs[obs] = tour_cost, observe_cost
            best = min(range(len(costs)), key=lambda i: (costs[i], i))
            kept = {i for i in (1, obs) if i == best or not costs[i] > costs[best]}
            assert not planner.candidates[1].open and not planner.candidates[obs].open
            planner.prune(x0)
            assert {i for i in (1, obs) if i in planner.active} == kept
            if tour_cost == observe_cost and best in (1, obs):
                assert best == 1  # the earlier candidate wins an exact tie
    # rounding separates the two, either way, on some of these roots: the rule matters
    assert differ["tour"] > 0 and differ["observe"] > 0, differ
