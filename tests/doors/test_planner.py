"""The fast doors planner against the naive reference, and its kernels against each other."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from doors.reference import OUT, PASS_, Ref, RefPlanner, learned_rho
from golden_traces import doors_building
from pacs.core.jit import AVAILABLE
from pacs.core.motion import Dynamics
from pacs.domains import load_scenario
from pacs.doors.learning import load_default, make_estimator
from pacs.doors.model import PASSABLE, RULED_OUT, normalise, prior_belief
from pacs.doors.planner import DoorsPlanner, pts_point
from pacs.doors.search import Searcher
from pacs.sensing import Belief


def to_ref(b):
    return tuple(PASS_ if e is PASSABLE else OUT if e is RULED_OUT else (e.a, e.b) for e in b)


def root(s, name):
    b = prior_belief(s)
    if name == "start":
        return s.start, b
    return s.doors[0].position, (RULED_OUT, *b[1:])


def _planners(s, x, b, improvement):
    """The planner and the naive reference (with its ``Ref``) from ``(x, b)``."""
    fast = DoorsPlanner(s, x, b, make_estimator(improvement))
    r = Ref(s)
    if improvement == "learned":
        r.rho = learned_rho(r, load_default())
    return fast, r, RefPlanner(r, x, to_ref(b), improvement)


def _advance(fast, ref, step):
    """Generate (step 0) or iterate both; their node counts, ``None`` when nothing is open."""
    if step == 0:
        return fast.generate(), ref.generate()
    if not fast.has_open():
        return None
    return fast.iterate(), ref.iterate()


@pytest.mark.parametrize("p0", [0.3, 0.5, 0.8])
@pytest.mark.parametrize("where", ["start", "G1-ruled-out"])
@pytest.mark.parametrize("improvement", ["exhaustive", "optimistic", "learned"])
def test_planner_matches_reference(p0, where, improvement):
    s = load_scenario("building-small").with_p0(p0)
    x, b = root(s, where)
    fast, _, ref = _planners(s, x, b, improvement)
    steps = 3
    for step in range(steps + 1):
        if (counts := _advance(fast, ref, step)) is None:
            break
        n_fast, n_ref = counts
        fast.prune(x)
        ref.prune(x)
        assert n_fast == n_ref
        assert len(fast.active) == len(ref.active)
        cost, sub = ref.best(x)
        assert fast.best_cost(x) == pytest.approx(cost, abs=1e-9)
        assert fast.best_target(x) == sub
        assert np.allclose(fast.costs(x), ref.costs(x), atol=1e-9, rtol=0)


#: Roots for the driving robot: the start, a lattice point, a point off the lattice
#: (after motion), and each door point with its door ruled out (one door left: the
#: exact tie of tour now and observe at its door, spec §5).
DRIVING_ROOTS = {
    "start": lambda s, b: (s.start, b),
    "lattice": lambda s, b: ((0.0, 300.0), b),
    "off-lattice": lambda s, b: ((37.5, 123.25), b),
    "G1-ruled-out": lambda s, b: (s.doors[0].position, (RULED_OUT, *b[1:])),
    "G2-ruled-out": lambda s, b: (s.doors[1].position, (b[0], RULED_OUT)),
}
#: Where costs are also compared after each step (a cost is T(|x y_p|) + rest_p).
ELSEWHERE = [(0.0, 0.0), (-150.0, 450.0), (250.0, 600.0), (600.0, 100.0), (10.0, 5.0)]


@pytest.mark.parametrize("accel", [100.0, 10.0, 2.0])
@pytest.mark.parametrize("p0", [0.3, 0.5, 0.8])
@pytest.mark.parametrize("where", sorted(DRIVING_ROOTS))
@pytest.mark.parametrize("improvement", ["exhaustive", "optimistic"])
def test_planner_matches_reference_for_a_robot_that_drives(accel, p0, where, improvement):
    """Doors spec §2, model §6.4: every leg of length d is charged T(d), rest to rest."""
    _compare_driving(accel, p0, where, improvement)


@pytest.mark.parametrize("accel", [10.0, 2.0])
@pytest.mark.parametrize("p0", [0.3, 0.8])
@pytest.mark.parametrize("where", ["start", "G2-ruled-out"])
def test_learned_planner_matches_reference_for_a_robot_that_drives(accel, p0, where):
    _compare_driving(accel, p0, where, "learned")


def _compare_driving(accel, p0, where, improvement):
    s = dataclasses.replace(
        load_scenario("building-small").with_p0(p0), dynamics=Dynamics(accel, 1.0, 2.0)
    )
    x, b = DRIVING_ROOTS[where](s, prior_belief(s))
    fast, r, ref = _planners(s, x, b, improvement)
    assert not r.ideal
    for step in range(4):
        if (counts := _advance(fast, ref, step)) is None:
            break
        n_fast, n_ref = counts
        assert np.allclose(fast.costs(x), ref.costs(x), atol=1e-9, rtol=0), f"step {step}"
        fast.prune(x)
        ref.prune(x)
        assert n_fast == n_ref, f"step {step}"
        assert len(fast.active) == len(ref.active), f"step {step}"
        cost, sub = ref.best(x)
        assert fast.best_cost(x) == pytest.approx(cost, abs=1e-9)
        assert fast.best_target(x) == sub
        for y in [x, *ELSEWHERE]:
            assert np.allclose(fast.costs(y), ref.costs(y), atol=1e-9, rtol=0), (step, y)
        assert [tuple(q) for q in fast.fss().tolist()] == [ref.cands[i][0] for i in ref.active]


@pytest.mark.parametrize("accel", [math.inf, 20.0, 2.0])
def test_collinear_doors_lattice_is_the_segment_in_both(accel):
    """Spec §4: S and both door points on a line; the region is the segment, not the line."""
    from pacs.doors.scenario import scenario_from_dict, scenario_to_dict

    d = scenario_to_dict(load_scenario("building-small"))
    d["doors"][0].update(position=[-300.0, 300.0], route_length=862.0, p0=0.6)
    d["doors"][1].update(position=[-400.0, 400.0], route_length=722.0, p0=0.85)
    d["fallback"]["length"] = 3000.0
    if accel != math.inf:
        d["robot"]["accel"] = accel
    s = scenario_from_dict(d, "collinear")
    x, b = (0.0, 300.0), prior_belief(s)
    r = Ref(s)
    assert [p[:2] for p in r.points] == [
        (-400.0, 400.0),
        (-300.0, 300.0),
        *[(-200.0, 200.0), (-100.0, 100.0), (0.0, 0.0)],
    ]
    fast = DoorsPlanner(s, x, b, make_estimator("optimistic"))
    ref = RefPlanner(r, x, to_ref(b), "optimistic")
    assert fast.generate() == ref.generate()
    fast.prune(x)
    ref.prune(x)
    assert np.allclose(fast.costs(x), ref.costs(x), atol=1e-9, rtol=0)


def test_the_reference_trapezoid_is_model_6_3():
    """T(d) = d/c + c/a beyond c²/a, 2·sqrt(d/a) below (and at c = ∞), d/c at a = ∞, 0 at d ≤ 0."""
    from doors.reference import trapezoid

    assert trapezoid(0.0, 50.0, 2.0) == 0.0 == trapezoid(-1.0, 50.0, 2.0)
    assert trapezoid(100.0, 50.0, math.inf) == 2.0
    assert trapezoid(1250.0, 50.0, 2.0) == pytest.approx(50.0)  # the switch: 2·sqrt(625) = 25 + 25
    assert trapezoid(5000.0, 50.0, 2.0) == 100.0 + 25.0
    assert trapezoid(200.0, 50.0, 2.0) == 2 * math.sqrt(100.0)
    assert trapezoid(200.0, math.inf, 2.0) == 20.0


@pytest.mark.parametrize("accel", [math.inf, 100.0, 10.0, 2.0])
@pytest.mark.parametrize("p0", [0.1, 0.3, 0.5, 0.8, 0.95])
@pytest.mark.parametrize("where", sorted(DRIVING_ROOTS))
@pytest.mark.parametrize("improvement", ["exhaustive", "optimistic"])
def test_pre_fss_matches_the_spec_for_a_robot_that_drives(accel, p0, where, improvement):
    """Spec §12 (pre-FSS): its entries, their bounds and the cap, T⁻¹ of half the margin."""
    from doors.reference import pre_fss

    s = dataclasses.replace(
        load_scenario("building-small").with_p0(p0), dynamics=Dynamics(accel, 1.0, 2.0)
    )
    x, b = DRIVING_ROOTS[where](s, prior_belief(s))
    pre = DoorsPlanner(s, x, b, make_estimator(improvement)).pre_fss()
    points, bounds, cap = pre_fss(Ref(s), x, to_ref(b), improvement)
    assert [tuple(q) for q in pre.points.tolist()] == points
    assert np.allclose(pre.bounds, bounds, atol=1e-9, rtol=0)
    assert pre.cap == pytest.approx(cap, rel=1e-12, abs=1e-9)


def test_numba_and_numpy_searches_are_identical():
    s = load_scenario("building-small").with_p0(0.5)
    b = normalise(s, s.start, prior_belief(s))
    a, n = Searcher(s, "numba"), Searcher(s, "numpy")
    ra, rn = a.search(s.start, b), n.search(s.start, b)
    assert ra == rn
    # and one level deeper, on every open node of every option
    for opt in ra.observe:
        z = a.points.point(opt.point)
        for o in opt.outcomes:
            if not o.decided:
                assert a.search(z, o.belief) == n.search(z, o.belief)


def test_kernel_available_flag_matches_import():
    assert AVAILABLE in (True, False)
    if not AVAILABLE:  # pragma: no cover
        pytest.skip("Numba is not installed")


def test_interpret_lands_in_an_outcome():
    s = load_scenario("building-small")
    b = normalise(s, s.start, prior_belief(s))
    p = DoorsPlanner(s, s.start, b, make_estimator("optimistic"))
    z = (0.0, 300.0)
    keys = [o.key for o in p.searcher.observe(s.start, b, p.searcher.points.index(z)).outcomes]
    rng = np.random.default_rng(3)
    for _ in range(50):
        m = rng.uniform(20, 100, size=2)
        key, belief, _decided = p.interpret(z, b, m.tolist())
        assert key in keys
        assert len(belief) == 2
    with pytest.raises(ValueError):
        p.interpret(z, b, [float("nan"), 60.0])
    assert isinstance(b[0], Belief)


def test_share_searches_counts_each_search_once_and_changes_no_cost():
    s = load_scenario("building-small").with_p0(0.5)
    plain = DoorsPlanner(s, s.start, prior_belief(s), make_estimator("exhaustive"))
    share = DoorsPlanner(
        s, s.start, prior_belief(s), make_estimator("exhaustive"), share_searches=True
    )
    assert plain.generate() == share.generate()
    saved = 0
    for _ in range(3):
        predicted = share.next_nodes()
        n_plain, n_share = plain.iterate(), share.iterate()
        assert n_share == predicted <= n_plain
        saved += n_plain - n_share
        assert np.array_equal(plain.costs(s.start), share.costs(s.start))
    assert saved > 0


def test_best_action_and_predicted_outcomes():
    s = load_scenario("building-small").with_p0(0.5)
    p = DoorsPlanner(s, s.start, prior_belief(s), make_estimator("optimistic"))
    p.generate()
    p.prune(s.start)
    act = p.best_action(s.start)
    assert act.kind == "observe" and act.target == p.best_target(s.start)
    outs = p.best_outcomes(s.start)
    assert outs and all(o.probability > 0 for o in outs)
    assert all(any(isinstance(e, Belief) for e in o.belief) for o in outs)
    # a door known passable at hand: nothing left to plan
    with pytest.raises(ValueError, match="decided"):
        DoorsPlanner(
            s, s.doors[0].position, (PASSABLE, prior_belief(s)[1]), make_estimator("optimistic")
        )
    # door 2 known passable, door 1 unlikely (p0 = 0.1): driving door 2 wins
    s = s.with_p0(0.1)
    x = (0.0, 300.0)
    p = DoorsPlanner(s, x, (prior_belief(s)[0], PASSABLE), make_estimator("optimistic"))
    p.generate()
    p.prune(x)
    act = p.best_action(x)
    assert (act.kind, act.route, act.target) == ("route", 1, s.doors[1].position)
    assert p.best_outcomes(x) == []


def test_numba_and_numpy_agree_with_four_doors():
    s = doors_building()  # the four-door building the golden traces keep
    b = normalise(s, s.start, prior_belief(s))
    ra = Searcher(s, "numba").search(s.start, b)
    rn = Searcher(s, "numpy").search(s.start, b)
    assert ra == rn and ra.nodes == rn.nodes > 1000


@pytest.mark.parametrize("share", [False, True])
@pytest.mark.parametrize("p0", [0.3, 0.7])
def test_next_nodes_counts_without_searching_and_the_bound_needs_no_table(share, p0):
    """The bound fills no table; the exact count searches nothing and is what iterate searches."""
    s = load_scenario("building-small").with_p0(p0)
    est = make_estimator("optimistic")
    p = DoorsPlanner(s, s.start, prior_belief(s), est, share_searches=share)
    p.generate()
    steps = 0
    while p.has_open() and steps < 3:
        rows = p.searcher._rows
        bound = p.min_next_nodes()
        assert p.searcher._rows == rows  # no outcome table computed
        exact = p.next_nodes()
        assert not p._pending  # counted, not searched
        assert bound <= exact
        assert p.min_next_nodes() == exact  # nodes already counted count exactly
        if not share:
            # at least 1 + 2^|U| nodes per successor: above the cruder 2 + 2·|succ|
            crude = sum(
                2 + 2 * p.searcher.successor_count(pts_point(p, n.point), n.belief)
                for ci in p.active
                for n in p.candidates[ci].open
            )
            assert bound > crude
        assert p.iterate() == exact
        steps += 1
    assert steps > 0


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("p0", [0.2, 0.5, 0.9])
def test_count_equals_the_search_count_at_every_open_node(backend, p0):
    """``Searcher.count`` (no outcome costed) equals the one-step search's node count."""
    s = doors_building().with_p0(p0)
    p = DoorsPlanner(s, s.start, prior_belief(s), make_estimator("exhaustive"))
    p.generate()
    nodes = [n for ci in p.active for n in p.candidates[ci].open]
    assert len(nodes) > 50
    fresh = Searcher(s, backend)  # counts first, from empty tables
    for n in nodes[:: max(1, len(nodes) // 60)]:
        z = pts_point(p, n.point)
        counted = fresh.count(z, n.belief)
        assert counted == fresh.search(z, n.belief).nodes


def test_building_uses_its_own_shipped_model():
    small = load_default("building-small")
    big = load_default("building")
    assert big.meta["training"]["scenario"] == "building"
    assert small.meta["training"]["scenario"] == "building-small"
    assert load_default("some-other-name").coefficients == small.coefficients


def test_planning_steps_pause_the_garbage_collector_and_restore_it():
    import gc

    from pacs.doors.planner import _gc_paused

    seen = []

    @_gc_paused
    def step(fail=False):
        seen.append(gc.isenabled())
        if fail:
            raise RuntimeError("boom")
        return 7

    assert gc.isenabled()
    assert step() == 7 and seen == [False] and gc.isenabled()
    with pytest.raises(RuntimeError):
        step(fail=True)
    assert gc.isenabled()
    gc.disable()
    try:
        step()
        assert not gc.isenabled()  # a paused collector is left paused
    finally:
        gc.enable()
    # the planner's own steps run with it paused: the estimator sees it so
    inner = make_estimator("learned")

    class Spy:
        prunes = inner.prunes
        name = inner.name

        def ratio(self, x):
            seen.append(gc.isenabled())
            return inner.ratio(x)

    seen.clear()
    s = load_scenario("building-small")
    p = DoorsPlanner(s, s.start, prior_belief(s), Spy())
    p.generate()
    p.iterate()
    assert seen and not any(seen) and gc.isenabled()


def test_an_iteration_beyond_the_limits_is_refused_before_it_searches():
    """Spec §12: the step is counted, checked, and refused with nothing searched."""
    from pacs.core.budget import set_time_limit
    from pacs.core.resources import ResourceLimitError

    s = load_scenario("building-small")
    p = DoorsPlanner(s, s.start, prior_belief(s), make_estimator("learned"))
    p.generate()
    n = p.next_nodes()
    before = p.nodes_searched
    try:
        set_time_limit(n / p.searcher.rate.rate() * 0.5)
        with pytest.raises(ResourceLimitError, match=f"iteration 1 would search {n:,} nodes"):
            p.iterate()
        assert p.nodes_searched == before and not p._pending
        set_time_limit(None)
        assert p.iterate() == n  # nothing was lost: the refused step can still run
    finally:
        set_time_limit(None)


def test_step_bytes_per_node_bounds_what_a_search_keeps():
    """The estimate covers the arrays a one-step search returns, per node it counts."""
    from pacs.doors.planner import step_bytes_per_node

    s = load_scenario("building-small")
    p = DoorsPlanner(s, s.start, prior_belief(s), make_estimator("learned"))
    p.generate()
    r = p._root
    kept = sum(a.nbytes for a in dataclasses.astuple(r.batch) if isinstance(a, np.ndarray))
    assert kept <= r.nodes * step_bytes_per_node(s.k) / 2
