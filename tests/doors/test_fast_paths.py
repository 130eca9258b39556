"""The planner's fast paths equal the plain Python they replace, bit for bit."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from golden_traces import doors_building
from pacs.doors import rules, tours
from pacs.doors.batch import fixed_parts, running_sum
from pacs.doors.counting import merged_count
from pacs.doors.learning import make_estimator
from pacs.doors.model import door_outcomes, normalise, prior_belief, undecided
from pacs.doors.opens import OpenNodes
from pacs.doors.planner import DoorsPlanner, pts_point
from pacs.doors.tables import door_rows
from pacs.sensing import Belief


def test_door_rows_equal_door_outcomes_exactly():
    s = doors_building()
    rng = np.random.default_rng(3)
    errors = np.concatenate([[0.0], rng.uniform(0.0, 40.0, 60), [1e-9, s.granularity / 2]])
    checked = 0
    for _ in range(40):
        a = float(rng.uniform(s.robot_width - 40.0, s.robot_width))
        b = float(rng.uniform(s.robot_width, s.robot_width + 40.0))
        cnt, codes, probs, ab = door_rows(a, b, errors, s.robot_width, s.granularity)
        at = np.cumsum(cnt) - cnt
        for i, e in enumerate(errors.tolist()):
            want = door_outcomes(s, Belief(a, b), e)
            rows = slice(int(at[i]), int(at[i] + cnt[i]))
            assert codes[rows].tolist() == [o.code for o in want]
            assert probs[rows].tolist() == [o.probability for o in want]
            got_ab = ab[rows].tolist()
            for o, (lo, hi) in zip(want, got_ab, strict=True):
                if isinstance(o.entry, Belief):
                    assert (lo, hi) == (o.entry.a, o.entry.b)
                else:
                    assert np.isnan(lo) and np.isnan(hi)
            checked += len(want)
    assert checked > 1000


def test_running_sums_add_in_order():
    rng = np.random.default_rng(1)
    a, b = rng.uniform(0, 1, 1000) * 10.0 ** rng.integers(-8, 8, 1000), rng.uniform(0, 1, 1000)
    total, dot = 0.5, 0.5
    for x, y in zip(a.tolist(), b.tolist(), strict=True):
        total += x
        dot += x * y
    assert running_sum(0.5, a) == total
    assert running_sum(0.5, a, b) == dot
    start = np.array([0, 3, 3, 1000])
    decided = rng.uniform(size=1000) < 0.5
    first = np.array([1.0, 2.0, 3.0])
    got = fixed_parts(start, a, b, decided, first)
    for j in range(3):
        want = float(first[j])
        for g in range(int(start[j]), int(start[j + 1])):
            if decided[g]:
                want += float(a[g]) * float(b[g])
        assert got[j] == want


@pytest.mark.parametrize("n", range(6))
def test_tour_links_find_each_prefix(n):
    u = list(range(0, 2 * n, 2))
    table = tours.tour_table(u)
    pos = np.full(max(u, default=0) + 1, -1, dtype=np.int64)
    pos[u] = np.arange(n)
    if n == 0:
        return
    parent, last, need = tours.tour_links(table, pos)
    rows = [tuple(int(k) for k in t[t >= 0]) for t in table]
    for t, row in enumerate(rows):
        assert last[t] == row[-1]
        assert need[t] == sum(1 << int(pos[k]) for k in row)
        assert parent[t] == (rows.index(row[:-1]) if len(row) > 1 else -1)


def _planner(share=False):
    s = doors_building()
    est = make_estimator("learned", scenario=s.name)
    return DoorsPlanner(s, s.start, prior_belief(s), est, share_searches=share)


def test_min_next_nodes_of_the_columns_equals_the_loop():
    p = _planner()
    p.generate()
    p.prune(p.x0)
    got = p.min_next_nodes()
    want = 0
    for ci in p.active:
        for node in p.candidates[ci].open:
            per = 1 + (1 << len(undecided(node.belief)))
            want += 2 + per * p.searcher.successor_count(pts_point(p, node.point), node.belief)
    assert got == want
    assert p.next_nodes() >= got
    assert p.min_next_nodes() == p.next_nodes()  # every node counted: exact


def test_open_nodes_are_built_once_and_slice():
    p = _planner()
    p.generate()
    c = next(c for c in p.candidates if len(c.open) > 3)
    nodes = list(c.open)
    assert [id(n) for n in c.open] == [id(n) for n in nodes]
    part = c.open[1:3]
    assert isinstance(part, OpenNodes) and list(part) == nodes[1:3]
    assert part.weighted_cost(0.0) == nodes[1].probability * nodes[1].tentative + (
        nodes[2].probability * nodes[2].tentative
    )
    z, m = part.points_and_masks()
    assert z.tolist() == [n.point for n in nodes[1:3]]
    assert m.tolist() == [sum(1 << k for k in undecided(n.belief)) for n in nodes[1:3]]
    for n in nodes:  # each belief is its outcome's, normalised
        assert normalise(p.s, pts_point(p, n.point), n.belief) == n.belief


def test_every_tour_prefix_pruning_keeps_the_numpy_costs():
    s = doors_building()
    p = _planner()
    b = p.belief
    for z in itertools.islice(p.searcher.successors(s.start, b).tolist(), 0, 60, 7):
        a = p.searcher.observe(s.start, b, z)
        ref = type(p.searcher)(s, "numpy").observe(s.start, b, z)
        assert a.merged == ref.merged and a.cost == ref.cost


def test_merged_count_equals_the_sum_over_every_passable_set():
    rng = np.random.default_rng(5)
    for _ in range(300):
        nk = int(rng.integers(1, 7))
        u = np.flatnonzero(rng.uniform(size=nk) < 0.7).astype(np.int64)
        status = np.where(rng.uniform(size=nk) < 0.5, 1, 2).astype(np.int64)
        status[u] = 0
        dt = np.round(rng.uniform(10, 20, (1, nk)), 1)  # ties too
        fb = rng.uniform(15, 25, 1)
        distinct = rng.integers(0, 6, len(u)).astype(np.int64)
        t_obs = float(rng.uniform(0, 3))
        want = 0
        for passed in range(1 << len(u)):
            safe = rules.safe_time(fb[0], dt[0], status)
            for i, k in enumerate(u.tolist()):
                if passed >> i & 1 and dt[0, k] < safe:
                    safe = dt[0, k]
            prod = 1
            for i, k in enumerate(u.tolist()):
                if not passed >> i & 1 and rules.worth_trying(dt[0, k], t_obs, safe):
                    prod *= 1 + int(distinct[i])
            want += prod
        assert merged_count(0, u, status, distinct, dt, fb, t_obs) == want


def test_features_without_numba_equal_the_compiled_ones(monkeypatch):
    from pacs.doors import features

    p = _planner()
    p.generate()
    dz, ez = p.searcher.feature_tables()
    opts = [c.option for c in p.candidates if c.option is not None][:40]
    u = undecided(p.belief)
    for o in opts:
        rows = o.open_rows()
        m = o.merged
        z = np.full(len(rows), o.point, dtype=np.intp)
        args = (p.s, z, u, m.state[rows], m.a[rows], m.b[rows], dz, ez)
        got = features.features_at(*args).matrix()
        monkeypatch.setattr(features, "AVAILABLE", False)
        want = features.features_at(*args).matrix()
        monkeypatch.setattr(features, "AVAILABLE", True)
        assert np.array_equal(got, want, equal_nan=True)


def test_the_next_iterations_of_many_planners_counted_together_equal_each_counted_alone():
    """Planning while acting counts its prepared planners in one call
    (DoorsPlanner.next_nodes_many); the counts are those of next_nodes() one by one,
    each counted in a fresh searcher so that no table is shared between the two."""
    from pacs.core.config import PlanningConfig
    from pacs.core.scheduler import next_nodes_of
    from pacs.domains import load_scenario, make_domain

    def prepared():
        d = make_domain(load_scenario("building-small"), PlanningConfig())
        root = d.planner(d.start(), d.initial_state())
        root.generate()
        root.prune(d.start())
        target = d.action(root, d.start()).target
        out = []
        for pr in d.predictions(root, d.start()):
            q = d.planner(target, pr.state)
            q.generate()
            q.prune(target)
            out.append(q)
        return out

    together, alone = prepared(), prepared()
    assert len(together) > 3
    assert next_nodes_of(together) == [q.next_nodes() for q in alone]
