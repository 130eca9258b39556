"""The doors world's rules on small hand-made cases, and Hypothesis properties."""

from __future__ import annotations

import itertools
import json
import math
from importlib import resources

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from helpers import model_differences
from pacs.core.estimators import make_estimator
from pacs.domains import load_scenario
from pacs.doors.features import feature_row
from pacs.doors.learning import learn_model, load_default, model_json, shipped_model
from pacs.doors.learning import make_estimator as doors_estimator
from pacs.doors.model import (
    PASSABLE,
    RULED_OUT,
    best_tour,
    door_outcomes,
    joint_outcomes,
    lower_bound,
    normalise,
    prior_belief,
    safe_route,
    tentative,
    tour_cost,
    undecided,
)
from pacs.doors.planner import DoorsPlanner
from pacs.doors.scenario import scenario_from_dict, scenario_to_dict
from pacs.doors.search import Searcher
from pacs.sensing import Belief

SMALL = load_scenario("building-small")
SEARCH = Searcher(SMALL)


def three_doors():
    d = scenario_to_dict(SMALL)
    d["doors"].append({"position": [0.0, 650.0], "route_length": 400.0, "p0": 0.4,
                       "prior_range": 30.0})  # fmt: skip
    return scenario_from_dict(d, "three")


def test_safe_route_and_normalisation():
    s = SMALL
    b = prior_belief(s)
    assert safe_route(s, s.start, b) == (s.fallback_time(s.start), -1)
    # door 1 known passable: door 2 is no longer worth trying at the start
    nb = normalise(s, s.start, (PASSABLE, b[1]))
    assert nb == (PASSABLE, RULED_OUT)
    assert safe_route(s, s.start, nb) == (s.door_time(0, s.start), 0)
    # with door 1 impassable both stay as they are (door 2 still worth trying)
    assert normalise(s, s.start, (RULED_OUT, b[1])) == (RULED_OUT, b[1])


def test_joint_outcomes_merge_and_sum_to_one():
    s = SMALL
    b = normalise(s, s.start, prior_belief(s))
    outs = joint_outcomes(s, (0.0, 300.0), b)
    assert math.isclose(sum(o.probability for o in outs), 1.0, abs_tol=1e-12)
    keys = [o.key for o in outs]
    assert keys == sorted(keys)  # enumeration order of the first members
    assert len({o.belief for o in outs}) == len(outs)
    # "door 1 passes" merges every outcome of door 2 except "door 2 passes"
    merged = next(o for o in outs if o.key == (-1, -2))
    assert merged.belief == (PASSABLE, RULED_OUT) and merged.decided
    per1 = door_outcomes(s, b[0], s.error(0, (0.0, 300.0)))
    per2 = door_outcomes(s, b[1], s.error(1, (0.0, 300.0)))
    p_pass1 = per1[1].probability
    expect = 0.0
    for o2 in per2:
        if o2.code != -1:
            expect += p_pass1 * o2.probability
    assert merged.probability == pytest.approx(expect, abs=1e-15)
    # at a door point the door is decided: only pass / impassable for it
    at_door = joint_outcomes(s, s.doors[0].position, b)
    assert {o.key[0] for o in at_door} <= {-2, -1}


def test_tour_minimum_against_brute_force():
    s = three_doors()
    rng = np.random.default_rng(0)
    for _ in range(20):
        b = []
        for _k in range(3):
            a = float(rng.uniform(40, 59))
            b.append(Belief(a, float(rng.uniform(61, 80))))
        z = (float(rng.uniform(-200, 250)), float(rng.uniform(0, 600)))
        b = tuple(b)
        brute = min(
            tour_cost(s, z, b, t) for n in (1, 2, 3) for t in itertools.permutations(range(3), n)
        )
        got, seq = best_tour(s, z, b)
        assert got == pytest.approx(brute, abs=1e-9)
        assert tour_cost(s, z, b, seq) == got
        assert lower_bound(s, z, b) < tentative(s, z, b)


def test_lower_bound_below_tentative_at_every_open_node():
    for p0 in (0.2, 0.5, 0.9):
        s = SMALL.with_p0(p0)
        pl = DoorsPlanner(s, s.start, prior_belief(s), make_estimator("exhaustive"))
        pl.generate()
        pl.iterate()
        nodes = [n for c in pl.candidates for n in c.open]
        assert nodes
        assert all(n.lower < n.tentative for n in nodes)


def _shipped(name: str) -> dict:
    return json.loads(resources.files("pacs.doors.data").joinpath(name).read_text("utf-8"))


def test_learned_model_refits_to_the_shipped_file():
    # Not byte for byte: the 15 least-squares coefficients (and the held-out errors
    # computed from them) differ in their last bits between machines (BLAS/LAPACK and
    # SIMD width); every other field is compared exactly (helpers.FIT_RTOL says why 1e-8).
    shipped = _shipped("learned-building-small.json")
    assert model_differences(json.loads(shipped_model()), shipped) == []
    m = load_default()
    assert m.meta["domain"] == "doors" and len(m.terms) == 15
    # The comparison can fail: another seed's fit, with every field but the floats
    # the shipped file's, is far outside the tolerance ...
    other = json.loads(model_json(learn_model(SMALL, 300, 1)))
    moved = {**shipped, "coefficients": other["coefficients"], "held_out": other["held_out"]}
    assert any("coefficients" in d for d in model_differences(moved, shipped))
    # ... and so is one coefficient moved by 1e-7 relative, while a last-bit change is not.
    for rel, differs in ((1e-7, True), (4e-16, False)):
        coef = list(shipped["coefficients"])
        coef[7] *= 1 + rel
        assert bool(model_differences({**shipped, "coefficients": coef}, shipped)) is differs
    for seed in (1, 0.0):  # the other fields exactly, JSON type included
        assert model_differences(
            {**shipped, "training": {**shipped["training"], "seed": seed}}, shipped
        )


@pytest.mark.slow
def test_building_model_refits_to_the_shipped_file():
    shipped = _shipped("learned-building.json")
    assert model_differences(json.loads(shipped_model("building")), shipped) == []


beliefs = st.tuples(st.floats(40.0, 59.9), st.floats(60.1, 80.0)).map(lambda t: Belief(*t))
entries = st.one_of(beliefs, st.just(PASSABLE), st.just(RULED_OUT))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, len(SEARCH.points.xy) - 1), entries, entries)
def test_expansion_never_raises_cost_and_counts_add_up(i, e1, e2):
    s = SMALL
    z = SEARCH.points.point(i)
    b = normalise(s, z, (e1, e2))
    if not undecided(b):
        return
    r = SEARCH.search(z, b)
    assert r.cost <= tentative(s, z, b) + 1e-9
    assert r.nodes == 2 + sum(1 + len(o.outcomes) for o in r.observe)
    assert r.cost == min(r.costs()) or r.cost - min(r.costs()) <= 1e-9 * len(r.costs())
    for o in r.observe:
        assert math.isclose(sum(x.probability for x in o.outcomes), 1.0, abs_tol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, len(SEARCH.points.xy) - 1), beliefs, beliefs)
def test_learned_ratio_in_unit_interval(i, b1, b2):
    m = load_default()
    row = np.array([feature_row(SMALL, SEARCH.points.point(i), (b1, b2))])
    rho = m.predict(row)
    assert 0.0 <= rho[0] <= 1.0


_searchers: dict[float, Searcher] = {}


@settings(max_examples=10, deadline=None)
@given(st.sampled_from([0.2, 0.4, 0.6, 0.85]), st.sampled_from(["optimistic", "learned"]))
def test_iteration_counts_are_the_sum_of_their_searches(p0, name):
    s = SMALL.with_p0(p0)
    pl = DoorsPlanner(s, s.start, prior_belief(s), doors_estimator(name))
    pl.generate()
    pl.prune(s.start)
    opens = [(n.point, n.belief) for i in pl.active for n in pl.candidates[i].open]
    searcher = _searchers.setdefault(p0, Searcher(s))
    expect = sum(searcher.search(SEARCH.points.point(z), b).nodes for z, b in opens)
    assert pl.next_nodes() == expect
    assert pl.iterate() == expect
