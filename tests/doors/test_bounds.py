"""Bound pruning of the doors world (doors spec §12): fewer nodes, nothing else changed."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from golden_traces import doors_building
from pacs.core.geometry import Segment
from pacs.core.legs import LegTime
from pacs.core.motion import Dynamics
from pacs.core.resources import ScenarioError
from pacs.core.sim import run_trial
from pacs.domains import load_scenario
from pacs.doors.bounds import BOUND_MARGIN, commit_needed, incumbent, lower_bounds, root_bounds
from pacs.doors.domain import DoorsDomain
from pacs.doors.learning import make_estimator
from pacs.doors.model import prior_belief
from pacs.doors.planner import DoorsPlanner, pts_point
from pacs.doors.scenario import scenario_from_dict, scenario_to_dict
from pacs.doors.search import Searcher

SMALL = load_scenario("building-small")
#: The driving robot (model §6.3): legs cost ``T(d)``, not ``d/v`` (model §6.4).
DRIVING = Dynamics(100.0, 1.0, 2.0)


def driving(s):
    return dataclasses.replace(s, dynamics=DRIVING)


def pruned(s):
    return dataclasses.replace(s, prune_by_bound=True)


def state(p, x):
    """Everything a planning step leaves for the scheduler, with the robot at ``x``."""
    active = [p.candidates[i] for i in p.active]
    return {
        "fss": p.fss().tolist(),
        "costs": p.costs(x).tolist(),
        "gains": p.improvements().tolist(),
        "optimistic": p.improvements(optimistic=True).tolist(),
        "open": [
            [(n.point, n.belief, n.probability, n.tentative, n.lower, n.gain) for n in c.open]
            for c in active
        ],
        "kinds": [(c.kind, c.subgoal, c.route, c.tour) for c in active],
        "best": (p.best_target(x), p.best_cost(x)),
    }


def steps(s, improvement, iterations, near=None, node_cap=200_000):
    """Generate (pruned at the end of ``near``) and iterate; the state and nodes of each step."""
    searcher = Searcher(s, prune_by_bound=s.prune_by_bound)
    p = DoorsPlanner(s, s.start, prior_belief(s), make_estimator(improvement), searcher)
    x = s.start if near is None else near.end
    out = [(p.generate(near), *_pruned_at(p, x))]
    for _ in range(iterations):
        if not p.has_open() or p.next_nodes() > node_cap:
            break
        n = p.iterate()
        out.append((n, *_pruned_at(p, x)))
    return out


def _pruned_at(p, x):
    p.prune(x)
    return (state(p, x),)


def assert_same_steps(s, improvement, iterations, near=None):
    off = steps(s, improvement, iterations, near)
    on = steps(pruned(s), improvement, iterations, near)
    assert len(on) == len(off)
    for i, ((n_off, a), (n_on, b)) in enumerate(zip(off, on, strict=True)):
        assert a == b, f"step {i} differs"
        assert n_on <= n_off
    return sum(n for n, _ in off), sum(n for n, _ in on)


@pytest.mark.parametrize("improvement", ["learned", "optimistic", "exhaustive"])
@pytest.mark.parametrize("p0", [0.2, 0.5, 0.8])
@pytest.mark.parametrize("robot", [None, DRIVING])
def test_every_step_is_the_same_with_fewer_nodes(improvement, p0, robot):
    s = SMALL.with_p0(p0) if robot is None else driving(SMALL.with_p0(p0))
    before, after = assert_same_steps(s, improvement, 4)
    assert after < before


@pytest.mark.parametrize("p0", [0.3, 0.6])
def test_the_four_door_building_is_the_same_step_by_step(p0):
    before, after = assert_same_steps(doors_building().with_p0(p0), "learned", 2)
    assert after < 0.9 * before


@pytest.mark.parametrize("robot", [None, DRIVING])
def test_the_root_pruned_for_a_segment_is_the_same_anywhere_on_it(robot):
    """In mode overlap the first pruning happens wherever the robot stopped on its segment."""
    s = doors_building().with_p0(0.5)
    s = s if robot is None else driving(s)
    base = DoorsPlanner(s, s.start, prior_belief(s), make_estimator("learned"))
    base.generate()
    target = base.candidates[2].subgoal
    end = (s.start[0] + 0.4 * (target[0] - s.start[0]), s.start[1] + 0.4 * (target[1] - s.start[1]))
    seg = Segment(s.start, end)
    p = DoorsPlanner(
        s, s.start, prior_belief(s), make_estimator("learned"), Searcher(s, prune_by_bound=True)
    )
    n = p.generate(seg)
    assert n < base.nodes_searched
    kept = list(p.active)
    for f in (0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0):
        x = (s.start[0] + f * (end[0] - s.start[0]), s.start[1] + f * (end[1] - s.start[1]))
        a = DoorsPlanner(s, s.start, prior_belief(s), make_estimator("learned"))
        a.generate()
        a.prune(x)
        p.active = list(kept)
        p.prune(x)
        assert state(p, x) == state(a, x), f"at {f} of the segment"


def test_the_root_search_of_building_saves_at_least_forty_percent():
    """The showcase's initial computation at p0 = 0.5: same FSS, ≥ 40 % fewer nodes."""
    s = load_scenario("building")
    a = DoorsPlanner(s, s.start, prior_belief(s), DoorsDomain(s).estimator)
    b = DoorsPlanner(s, s.start, prior_belief(s), a.estimator, Searcher(s, prune_by_bound=True))
    na, nb = a.generate(), b.generate()
    a.prune(s.start)
    b.prune(s.start)
    assert state(a, s.start) == state(b, s.start)
    assert nb <= 0.6 * na


def random_scenario(data):
    d = scenario_to_dict(SMALL)
    for door in d["doors"]:
        door["position"] = [
            data.draw(st.integers(-8, 8)) * 50.0,
            data.draw(st.integers(6, 10)) * 50.0,
        ]
        gd = np.hypot(
            door["position"][0] - d["destination"][0], door["position"][1] - d["destination"][1]
        )
        door["route_length"] = float(np.ceil(gd)) + data.draw(st.integers(0, 8)) * 50.0
        door["p0"] = data.draw(st.sampled_from([0.15, 0.4, 0.6, 0.85]))
    try:
        return scenario_from_dict(d, "random")
    except ScenarioError:
        assume(False)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data(), st.sampled_from(["learned", "optimistic", "exhaustive"]), st.booleans())
def test_random_small_scenarios_are_the_same_step_by_step(data, improvement, drives):
    s = random_scenario(data)
    if drives:
        s = dataclasses.replace(
            s, dynamics=Dynamics(data.draw(st.sampled_from([5.0, 25.0, 100.0, 1000.0])), 1.0, 2.0)
        )
    assert_same_steps(s, improvement, 3)


@settings(max_examples=30, deadline=None)
@given(st.sampled_from([0.2, 0.5, 0.8]), st.data(), st.booleans())
def test_the_bound_is_below_the_cost_and_the_optimistic_cost(p0, data, drives):
    s = doors_building().with_p0(p0)
    s = driving(s) if drives else s
    p = DoorsPlanner(s, s.start, prior_belief(s), make_estimator("exhaustive"))
    p.generate()
    nodes = [n for c in p.candidates for n in c.open]
    n = data.draw(st.sampled_from(nodes))
    sr = Searcher(s)
    z = pts_point(p, n.point)
    job = sr.prepare(z, n.belief)
    full = sr.search(z, n.belief, every=True)
    leg = s.leg.many(job.dx)
    lower = lower_bounds(leg, sr.betas(job))
    bt = full.batch
    for j in range(len(bt.points)):
        m = bt.merged(j)
        optimistic = leg[j] + s.observation_time + float(m.prob @ m.lower)
        assert lower[j] <= optimistic <= bt.cost[j] + 1e-9
        # tight: within a few per cent of Σ P·LB at most successors
    ratio = lower / (leg + s.observation_time + _sum_p_lower(bt))
    assert np.median(ratio) > 0.95 and ratio.max() <= 1.0 - BOUND_MARGIN / 2


def _sum_p_lower(bt):
    return np.array([float(bt.merged(j).prob @ bt.merged(j).lower) for j in range(len(bt.points))])


def test_commit_needed_keeps_what_the_scan_could_choose():
    lower = np.array([5.0, 3.0, 1.0, 2.0, 4.0])
    # running best 4.5 after the terminal options; probe is option 2 costing 2.5
    need = commit_needed(4.5, lower, 2, 2.5)
    # before the probe: needed when below 4.5 − 1e-9; after it: below 2.5
    assert need.tolist() == [False, True, False, True, False]
    assert commit_needed(1.0, lower, -1, np.inf).tolist() == [False] * 5


@pytest.mark.parametrize("seed", [1, 2])
def test_a_sequential_run_makes_the_same_decisions(seed):
    a = run_trial(DoorsDomain(SMALL), "sequential", seed)
    b = run_trial(DoorsDomain(pruned(SMALL)), "sequential", seed)
    sa, sb = a.summary(), b.summary()
    assert sa["route"] == sb["route"] and sa["observations"] == sb["observations"]
    assert sb["nodes"] < sa["nodes"] and sb["t_decide"] <= sa["t_decide"]


@pytest.mark.parametrize("mode", ["awp", "pwa", "both", "overlap"])
@pytest.mark.parametrize("robot", [None, DRIVING])
def test_every_mode_runs_with_pruning_and_holds_every_rule(mode, robot):
    """Strict: under pruning ``next_nodes`` is an upper bound (``counts_exactly`` false)."""
    s = pruned(SMALL.with_p0(0.4))
    s = s if robot is None else driving(s)
    t = run_trial(DoorsDomain(s), mode, 3, strict=True)
    assert t.summary()["route"] is not None


@pytest.mark.parametrize("p0", [0.3, 0.7])
def test_the_numpy_backend_prunes_as_the_compiled_one(p0):
    s = pruned(doors_building().with_p0(p0))
    p = DoorsPlanner(s, s.start, prior_belief(s), make_estimator("exhaustive"))
    p.generate()
    nodes = [n for c in p.candidates for n in c.open][::40]
    a, b = Searcher(s, "numba", prune_by_bound=True), Searcher(s, "numpy", prune_by_bound=True)
    for n in nodes:
        z = pts_point(p, n.point)
        assert a.search(z, n.belief) == b.search(z, n.belief)


COORD = st.floats(-300.0, 300.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    st.tuples(COORD, COORD),
    st.tuples(COORD, COORD),
    st.tuples(COORD, COORD),
    st.floats(0.0, 100.0),
    st.sampled_from([math.inf, 1.0, 100.0, 1e4]),
    st.floats(0.0, 1.0),
)
def test_the_root_bounds_hold_anywhere_on_the_segment(x0, e, y, rest, accel, f):
    """What root pruning under motion needs (spec §12): with the robot at any ``x`` of
    ``x0 → e``, an option's bound is at most its optimistic cost ``T(|x z'|) + β`` and the
    incumbent at least a candidate's cost ``T(|x y|) + rest``. The paper's robot's bounds
    both fall by ``|x0 x|/v`` along the segment; a robot that drives has no such coupling.
    """
    leg = LegTime(50.0, accel)
    xy = np.array([y])
    dx = np.hypot(xy[:, 0] - x0[0], xy[:, 1] - x0[1])
    lower, _ = root_bounds(x0, e, xy, dx, np.array([rest]), leg)
    top = incumbent(x0, e, y, rest, leg)
    x = (x0[0] + f * (e[0] - x0[0]), x0[1] + f * (e[1] - x0[1]))
    cost = leg(math.dist(x, y)) + rest
    slack = 1e-9 * (1.0 + cost)
    if leg.ideal:
        moved = math.dist(x0, x) / leg.speed
        assert lower[0] - moved <= cost + slack and top - moved >= cost - slack
    else:
        assert lower[0] <= cost + slack and top >= cost - slack


def _root_pruned_on_segment_matches(s, x0, end, improvement, fractions):
    """Spec §12 (the root): generate(near) pruned at x ≡ an unpruned generate pruned at x."""
    b = prior_belief(s)
    seg = Segment(x0, end)
    p = DoorsPlanner(s, x0, b, make_estimator(improvement), Searcher(s, prune_by_bound=True))
    n = p.generate(seg)
    a = DoorsPlanner(s, x0, b, make_estimator(improvement))
    assert n <= a.generate()
    kept, every = list(p.active), list(a.active)
    for f in fractions:
        x = (x0[0] + f * (end[0] - x0[0]), x0[1] + f * (end[1] - x0[1]))
        a.active = list(every)
        a.prune(x)
        p.active = list(kept)
        p.prune(x)
        assert state(p, x) == state(a, x), f"at {f} of the segment {x0} → {end}"


ROOTS = [(0.0, 0.0), (0.0, 300.0), (37.5, 123.25), (-100.0, 400.0)]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(ROOTS),
    st.floats(-math.pi, math.pi),
    st.floats(0.0, 900.0),
    st.sampled_from([math.inf, 1000.0, 100.0, 10.0, 2.0, 0.5]),
    st.sampled_from([0.2, 0.5, 0.8]),
    st.sampled_from(["learned", "optimistic"]),
    st.lists(st.floats(0.0, 1.0), min_size=1, max_size=4),
)
def test_the_root_pruned_for_a_random_segment_is_the_same_anywhere_on_it(
    x0, heading, length, accel, p0, improvement, fractions
):
    """Random segments from random roots, random accelerations (the driving robot's form)."""
    s = dataclasses.replace(SMALL.with_p0(p0), dynamics=Dynamics(accel, 1.0, 2.0))
    end = (x0[0] + length * math.cos(heading), x0[1] + length * math.sin(heading))
    _root_pruned_on_segment_matches(s, x0, end, improvement, [0.0, 1.0, *fractions])


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.data(),
    st.floats(-math.pi, math.pi),
    st.floats(0.0, 600.0),
    st.sampled_from([math.inf, 100.0, 5.0, 1.0]),
)
def test_random_scenarios_root_pruned_on_a_segment_is_the_same_anywhere_on_it(
    data, heading, length, accel
):
    s = random_scenario(data)
    s = dataclasses.replace(s, dynamics=Dynamics(accel, 1.0, 2.0))
    x0 = s.start
    end = (x0[0] + length * math.cos(heading), x0[1] + length * math.sin(heading))
    _root_pruned_on_segment_matches(s, x0, end, "optimistic", [0.0, 0.25, 0.5, 0.75, 1.0])


def test_a_segment_that_does_not_start_at_the_root_is_refused():
    """Found by an independent check: ``near.start`` was read as the root whatever it was."""
    s = pruned(SMALL)
    p = DoorsPlanner(
        s, s.start, prior_belief(s), make_estimator("learned"), Searcher(s, prune_by_bound=True)
    )
    with pytest.raises(ValueError, match="not the root"):
        p.generate(Segment((400.0, 700.0), s.start))
