"""Planner threads (``workers``) and the batched search: the same results, only faster."""

from __future__ import annotations

import dataclasses
import pickle
import threading

import numpy as np
import pytest

from golden_traces import doors_building, trial_text
from pacs.core.sim import MODES, run_trial
from pacs.domains import load_scenario
from pacs.doors.domain import DoorsDomain
from pacs.doors.learning import make_estimator
from pacs.doors.model import normalise, prior_belief
from pacs.doors.planner import DoorsPlanner
from pacs.doors.search import Searcher


def _steps(s, workers, searcher, estimator="learned", iterations=3):
    """Everything a planner reports over its first steps (costs, counts, choices)."""
    p = DoorsPlanner(s, s.start, prior_belief(s), make_estimator(estimator), searcher, workers)
    out = [p.generate(), p.costs(s.start).tolist(), p.improvements().tolist()]
    for _ in range(iterations):
        p.prune(s.start)
        if not p.has_open():
            break
        out += [p.next_nodes(), p.iterate(), p.costs(s.start).tolist()]
        out += [p.improvements().tolist(), p.min_new_cost(s.start), list(p.active)]
    out.append([(o.key, o.probability, o.belief) for o in p.best_outcomes(s.start)])
    return out


@pytest.mark.parametrize("estimator", ["learned", "optimistic"])
def test_any_number_of_workers_plans_identically(estimator):
    s = load_scenario("building-small").with_p0(0.4)
    want = _steps(s, 1, Searcher(s), estimator)
    shared = Searcher(s)  # threads filling one searcher's tables concurrently
    for workers in (2, 3, 8):
        assert _steps(s, workers, Searcher(s), estimator) == want
        assert _steps(s, workers, shared, estimator) == want


def test_four_doors_with_two_workers_plans_identically():
    s = doors_building().with_p0(0.7)
    assert _steps(s, 2, Searcher(s), iterations=1) == _steps(s, 1, Searcher(s), iterations=1)


def test_search_many_is_search_in_order():
    s = load_scenario("building-small").with_p0(0.5)
    a = Searcher(s)
    root = a.search(s.start, normalise(s, s.start, prior_belief(s)))
    jobs = [
        (a.points.point(o.point), x.belief)
        for o in root.observe
        for x in o.outcomes
        if not x.decided
    ]
    assert len(jobs) > 20
    want = [Searcher(s).search(x, b) for x, b in jobs]
    assert a.search_many(jobs, 2) == want
    assert a.search_many(jobs, 5) == want
    assert a.search_many(jobs[:1], 4) == want[:1]
    with pytest.raises(ValueError, match="workers"):
        a.search_many(jobs, 0)
    a.close()
    assert a.search_many(jobs, 2) == want  # threads start again after close
    a.close()


def test_search_threads_end_with_close_and_searcher_pickles():
    s = load_scenario("building-small")
    a = Searcher(s)
    b = normalise(s, s.start, prior_belief(s))
    a.search_many([(s.start, b)] * 4, 2)
    assert any(t.name.startswith("pacs-doors-search") for t in threading.enumerate())
    a.close()
    assert not any(t.name.startswith("pacs-doors-search") for t in threading.enumerate())
    copy = pickle.loads(pickle.dumps(a))
    assert copy.search(s.start, b) == a.search(s.start, b)


def test_planner_refuses_bad_workers():
    s = load_scenario("building-small")
    with pytest.raises(ValueError, match="workers"):
        DoorsPlanner(s, s.start, prior_belief(s), make_estimator("learned"), workers=0)


def test_options_are_built_on_demand_and_match():
    s = load_scenario("building-small").with_p0(0.5)
    a = Searcher(s)
    b = normalise(s, s.start, prior_belief(s))
    r = a.search(s.start, b)
    assert [r.option(i) for i in range(len(r.observe))] == list(r.observe)
    for o in r.observe:
        assert a.observe(s.start, b, o.point) == o
    assert np.array_equal(r.costs()[2:], [o.cost for o in r.observe])
    assert r.nodes == 2 + sum(1 + o.count for o in r.observe)


def test_a_trial_with_workers_has_the_same_trace():
    s = load_scenario("building-small").with_p0(0.3)
    one = DoorsDomain(s, estimator=make_estimator("optimistic"))
    two = DoorsDomain(dataclasses.replace(s, workers=2), estimator=make_estimator("optimistic"))
    for mode in MODES:
        assert trial_text(run_trial(two, mode, 2)) == trial_text(run_trial(one, mode, 2))


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_one_large_search_split_over_threads_is_the_same(backend):
    s = load_scenario("building-small").with_p0(0.5)
    a = Searcher(s, backend)
    b = normalise(s, s.start, prior_belief(s))
    want = Searcher(s, backend).search(s.start, b)
    assert len(want.observe) > 4
    for workers in (2, 3, len(want.observe) + 5):
        assert a.search(s.start, b, workers) == want
    a.close()
