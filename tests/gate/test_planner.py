"""model §4–5: successors, counting, refinement, pruning — against a naive reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import tiny
from pacs import Belief, Planner, SearchSpace, load_scenario, make_estimator
from pacs.core import resources
from pacs.gate import kernels
from pacs.gate.search import OPEN
from reference import RefPlanner, RefWorld


def _pair(scen, improvement="exhaustive", root=None, belief=None):
    space = SearchSpace(scen)
    root = root or scen.start
    belief = belief or Belief(*scen.prior())
    p = Planner(space, root, belief, make_estimator(improvement), share_searches=False)
    r = RefPlanner(RefWorld(scen), root, (belief.a, belief.b), improvement)
    return space, p, r


def _assert_same(p: Planner, r: RefPlanner, x) -> None:
    act = [c for c in r.cands if c["active"]]
    assert p.n_candidates == len(act)
    np.testing.assert_allclose(p.fss(), np.array([c["subgoal"] for c in act]))
    assert p.best_cost(x) == pytest.approx(r.cost(r.best(x), x), abs=1e-9)
    assert p.best_subgoal(x) == (None if r.best(x)["detour"] else r.best(x)["subgoal"])
    assert p.next_nodes() == r.next_nodes()


def test_observation_points_and_successors(base) -> None:
    space = SearchSpace(base)
    ref = RefWorld(base)
    assert [tuple(p) for p in space.points.tolist()] == ref.points
    for x in [base.start, *ref.points[::7]]:
        got = [space.point(i) for i in space.successors(x)]
        assert got == ref.successors(x)
    # On the line G-E the triangle is degenerate: G is the only successor.
    assert [space.point(i) for i in space.successors((25.0, 350.0))] == [base.gate]
    assert [space.point(i) for i in space.successors(base.detour_entrance)] == [base.gate]


@pytest.mark.parametrize("improvement", ["exhaustive", "optimistic"])
@pytest.mark.parametrize("p0", [0.2, 0.4, 0.8])
@pytest.mark.parametrize("accel", [math.inf, 10.0, 0.5])
def test_matches_reference_step_by_step(improvement: str, p0: float, accel: float) -> None:
    """Also for a robot that drives (legs ``T(d)``, model §6.4): full speed after 0.5 s, 10 s."""
    scen = tiny(grid_spacing=50.0).with_p0(p0).replace(robot={"accel": accel})
    _, p, r = _pair(scen, improvement)
    x = scen.start
    assert p.generate() == r.generate()
    p.prune(x)
    r.prune(x)
    _assert_same(p, r, x)
    for _ in range(3):
        assert p.iterate() == r.iterate()
        p.prune(x)
        r.prune(x)
        _assert_same(p, r, x)


def test_costs_from_another_robot_position(small) -> None:
    _, p, r = _pair(small, "exhaustive")
    p.generate()
    r.generate()
    p.iterate()
    r.iterate()
    # Consecutive positions share a coordinate: costs follow the robot, not a stale cache.
    for x in [(10.0, 40.0), (-30.0, 40.0), (-30.0, 120.0), (10.0, 40.0)]:
        got = p.costs(x)
        want = [r.cost(c, x) for c in r.cands]
        np.testing.assert_allclose(got, want, atol=1e-9)


def test_planning_from_an_observation_point_with_narrow_belief(small) -> None:
    space = SearchSpace(small)
    root = space.point(int(np.argmax(space.error * (space.error < 12))))
    _, p, r = _pair(small, "optimistic", root=root, belief=Belief(50.0, 68.0))
    assert p.generate() == r.generate()
    for _ in range(2):
        p.prune(root)
        r.prune(root)
        _assert_same(p, r, root)
        assert p.iterate() == r.iterate()


def test_hand_computed_initial_search() -> None:
    """h = 150: the lattice, the start's successors and the node count by hand.

    Lattice points in triangle S(0, 0), G(-150, 450), E(200, 250): S, G, (0, 150),
    (0, 300); E is off the lattice and added. Successors of S need
    e(z) ≤ 0.5·e(S) = 11.25: (0, 150) has e = 1e-4·(150² + 300²) = 11.25 (on
    the bound), (0, 300) has 4.5, E has 16.25 (excluded); G is always one.
    Count: 1 (detour) + G (1 + 2) + (0, 150): 2e/δ = 4.5 → 5 bins, all kept
    under the prior [36, 76] → 1 + 2 + 5 + (0, 300): 2e/δ = 1.8 → 2 bins → 1 + 2 + 2.
    """
    scen = load_scenario("miura-shirai").replace(planner={"grid_spacing": 150.0})
    space = SearchSpace(scen)
    pts = [space.point(i) for i in range(space.n_points)]
    assert pts == [(-150.0, 450.0), (0.0, 0.0), (0.0, 150.0), (0.0, 300.0), (200.0, 250.0)]
    succ = [space.point(i) for i in space.successors(scen.start)]
    assert succ == [(-150.0, 450.0), (0.0, 150.0), (0.0, 300.0)]
    planner = Planner(space, scen.start, Belief(*scen.prior()), make_estimator("exhaustive"))
    assert planner.generate() == 1 + 3 + 8 + 5
    # "Observe at G" from S: |SG|/v + t_obs + P·|GD|/v + (1 − P)(|GE| + L)/v, P = 0.4.
    sg, gd, ge = math.dist((0, 0), (-150, 450)), 200.0, math.dist((-150, 450), (200, 250))
    want = sg / 5 + 4 + 0.4 * gd / 5 + 0.6 * (ge + 2500) / 5
    costs = planner.costs(scen.start)
    assert costs[1] == pytest.approx(want, abs=1e-12)
    assert costs[0] == pytest.approx((math.dist((0, 0), (200, 250)) + 2500) / 5, abs=1e-12)
    # From (0, 300) the only successor is G: one expansion of its open nodes
    # costs 1 + (1 + 2) nodes each.
    lay = space.layout((0.0, 300.0))
    assert [space.point(int(i)) for i in lay.pair_z] == [(-150.0, 450.0)]


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    p0=st.floats(0.05, 0.95), iterations=st.integers(1, 4), spacing=st.sampled_from([50.0, 75.0])
)
def test_refinement_never_raises_costs(p0: float, iterations: int, spacing: float) -> None:
    scen = tiny(grid_spacing=spacing).with_p0(round(p0, 4))
    p = Planner(SearchSpace(scen), scen.start, Belief(*scen.prior()), make_estimator("exhaustive"))
    p.generate()
    prev = p.costs(scen.start)
    for _ in range(iterations):
        p.iterate()
        cur = p.costs(scen.start)
        assert np.all(cur <= prev + 1e-9)
        prev = cur


def test_exhaustive_never_prunes(small) -> None:
    p = Planner(
        SearchSpace(small), small.start, Belief(*small.prior()), make_estimator("exhaustive")
    )
    p.generate()
    n = p.n_candidates
    for _ in range(4):
        assert p.prune(small.start) == 0, "nothing removed, and it says so"
        assert p.n_candidates == n
        p.iterate()


def test_pruning_keeps_best_and_is_monotone(base) -> None:
    for name in ("optimistic", "learned"):
        p = Planner(SearchSpace(base), base.start, Belief(*base.prior()), make_estimator(name))
        p.generate()
        sizes = []
        for _ in range(4):
            best = p.best_index(base.start)
            p.prune(base.start)
            assert p.c_active[best]
            sizes.append(p.n_candidates)
            p.iterate()
        assert sizes == sorted(sizes, reverse=True)


def test_optimistic_bounds_one_expansion() -> None:
    """T − LB is at least the improvement T − g of one expansion.

    the model allows for discretisation error (bins are represented by their
    midpoints, so children's P_pass need not average to the parent's). Measured
    over every open node after one iteration (both built-in scenarios, p0 = 0.1,
    0.4, 0.7, 0.9; 20 699 nodes) the largest ratio (T − g)/(T − LB) is 0.898:
    no violation at all, so none is tolerated here.
    """
    worst = 0.0
    for name, p0s in (("miura-shirai", (0.1, 0.4, 0.7, 0.9)), ("miura-shirai-fine", (0.4,))):
        for p0 in p0s:
            scen = load_scenario(name).with_p0(p0)
            space = SearchSpace(scen)
            p = Planner(space, scen.start, Belief(*scen.prior()), make_estimator("exhaustive"))
            p.generate()
            p.iterate()
            n = p.nodes
            ids = np.flatnonzero(n.choice == OPEN)
            lays = [space.layout(space.point(i)) for i in n.pt[ids].tolist()]
            res = space.search(lays, n.a[ids], n.b[ids])
            pp = (n.b[ids] - space.w_r) / (n.b[ids] - n.a[ids])
            gap = space.t_obs + (1 - pp) * space.gap_slope[n.pt[ids]]
            gain = n.tent[ids] - res.cost
            assert np.all(gain >= -1e-9)
            worst = max(worst, float(np.max(gain / gap)))
    assert 0.5 < worst <= 1.0


def test_same_inputs_same_outputs(base) -> None:
    def run():
        p = Planner(SearchSpace(base), base.start, Belief(*base.prior()), make_estimator("learned"))
        out = [p.generate()]
        for _ in range(3):
            p.prune(base.start)
            out.append((p.next_nodes(), p.iterate(), p.best_cost(base.start)))
        return out, p.tree(base.start)

    assert run() == run()


def test_share_searches_reuses_results(base) -> None:
    space = SearchSpace(base)
    plain = Planner(space, base.start, Belief(*base.prior()), make_estimator("exhaustive"), False)
    shared = Planner(space, base.start, Belief(*base.prior()), make_estimator("exhaustive"), True)
    assert plain.generate() == shared.generate()
    for _ in range(3):
        predicted = shared.next_nodes()
        a, b = plain.iterate(), shared.iterate()
        assert b == predicted
        assert b <= a
        np.testing.assert_allclose(plain.costs(base.start), shared.costs(base.start), atol=1e-9)
    assert shared.nodes_searched < plain.nodes_searched


def test_tree_of_best_plan(base) -> None:
    p = Planner(SearchSpace(base), base.start, Belief(*base.prior()), make_estimator("optimistic"))
    p.generate()
    p.iterate()
    tree = p.tree(base.start)
    assert tree["action"] == "observe"
    assert list(tree["at"]) == list(p.best_subgoal(base.start))
    total = tree["p_pass"] + tree["p_impassable"] + sum(k["p"] for k in tree["undecided"])
    assert total == pytest.approx(1.0, abs=1e-9)
    assert all(k["plan"]["action"] in {"observe", "detour", "tentative"} for k in tree["undecided"])


# -- a perfect sensor (error_coefficient = 0): every observation decides at once ----------


def _perfect(**planner: float | str | bool):
    return tiny(grid_spacing=50.0, **planner).replace(sensor={"error_coefficient": 0.0})


@pytest.mark.parametrize("improvement", ["exhaustive", "optimistic", "learned"])
@pytest.mark.parametrize("p0", [0.1, 0.4, 0.9])
def test_perfect_sensor_decides_at_once(improvement: str, p0: float) -> None:
    scen = _perfect().with_p0(p0)
    space, p, r = _pair(scen, "exhaustive" if improvement == "learned" else improvement)
    p = Planner(space, scen.start, Belief(*scen.prior()), make_estimator(improvement))
    x = scen.start
    assert p.generate() == r.generate()
    p.prune(x)
    costs = p.costs(x)
    assert np.all(np.isfinite(costs))
    assert not p.has_open() and p.next_nodes() == 0
    # Every candidate's cost matches the naive reference (no bins: pass or impassable).
    np.testing.assert_allclose(costs, [r.cost(c, x) for c in r.cands], rtol=0, atol=1e-9)
    # Hand-computed: observing exactly at z costs |xz|/v + t_obs + P·gate(z) + (1 − P)·detour(z),
    # P = p0; the best plan observes at the cheapest such z.
    pts = [space.point(i) for i in space.successors(x)]
    want = min(
        math.dist(x, z) / 5.0 + 4.0 + p0 * scen.gate_time(z) + (1 - p0) * scen.detour_time(z)
        for z in pts
    )
    assert p.best_cost(x) == pytest.approx(min(want, scen.detour_time(x)), abs=1e-9)


@pytest.mark.parametrize("use_kernel", [False, True] if kernels.AVAILABLE else [False])
def test_perfect_sensor_one_step_searches_match_reference(use_kernel: bool) -> None:
    scen = _perfect()
    space = SearchSpace(scen)
    space.use_kernel = use_kernel
    ref = RefPlanner(RefWorld(scen), scen.start, scen.prior())
    # Every point but G (an observation at G decides: nothing is planned from there).
    roots = [space.point(i) for i in range(space.n_points) if i != space.gate_index]
    beliefs = [(40.0, 70.0), (59.0, 61.0), (36.0, 76.0)]
    lays, a, b, nodes = [], [], [], []
    for z in roots:
        for lo, hi in beliefs:
            lays.append(space.layout(z))
            a.append(lo)
            b.append(hi)
            nodes.append({"z": z, "a": lo, "b": hi, "p": 1.0, "bin": 0, "plan": None})
    res = space.search(lays, np.array(a), np.array(b))
    assert np.all(np.isfinite(res.cost)) and np.all(np.diff(res.child_ptr) == 0)
    for i, node in enumerate(nodes):
        assert res.count[i] == ref.expand(node)
        plan = node["plan"]
        if plan.get("detour"):
            assert res.choice[i] == -1
            assert res.cost[i] == pytest.approx(plan["cost"], abs=1e-9)
        else:
            assert space.point(int(res.choice[i])) == plan["z"]
            assert res.cost[i] == pytest.approx(ref.option_value(plan), abs=1e-9)


def test_perfect_sensor_trial_observes_once() -> None:
    from pacs.core.sim import run_trial
    from pacs.gate.domain import GateDomain

    scen = _perfect()
    domain = GateDomain(scen)
    for mode in ("sequential", "both"):
        t = run_trial(domain, mode, 3)
        assert len(t.observations) == 1 and t.route in ("gate", "detour")
        assert math.isfinite(t.t_decide) and math.isfinite(t.t_arrive)
        assert t.route == ("gate" if t.truth["width"] > scen.robot.width else "detour")


def test_iteration_that_would_outgrow_the_memory_limit_is_refused(monkeypatch) -> None:
    from pacs.gate import scenario as world

    scen = load_scenario("miura-shirai").replace(planner={"granularity": 0.05})
    p = Planner(SearchSpace(scen), scen.start, Belief(*scen.prior()), make_estimator("exhaustive"))
    p.generate()
    monkeypatch.setattr(resources, "_memory_limit", len(p.nodes) * world.NODE_BYTES * 2)
    with pytest.raises(resources.ResourceLimitError, match="memory limit") as info:
        p.next_nodes()
    assert "\n" not in str(info.value)
    monkeypatch.setattr(resources, "_memory_limit", None)
    assert p.next_nodes() > 0


def test_search_space_validates_a_directly_built_scenario() -> None:
    import dataclasses

    from pacs import ScenarioError
    from pacs.gate.scenario import PlannerConfig

    s = load_scenario("miura-shirai")
    bad = dataclasses.replace(s, planner=PlannerConfig(granularity=1e-9))
    with pytest.raises(ScenarioError, match="granularity"):
        SearchSpace(bad)


# -- numerics audit: every accepted scenario gives finite costs ---------------------------

_SCALE = st.sampled_from([1e-3, 0.1, 0.5, 2.0, 10.0, 1e3])


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(
    width=_SCALE,
    speed=_SCALE,
    r_min=st.sampled_from([0.0, 1.0, 1e6]),
    k=st.sampled_from([0.0, 1e-12, 1e-6, 1e-4, 1e-2]),
    prior=_SCALE,
    p0=st.sampled_from([1e-4, 0.1, 0.5, 0.9, 1 - 1e-4]),
    t_obs=st.sampled_from([0.0, 4.0, 1e6]),
    gamma=st.sampled_from([1e-300, 0.5, 1.0, 10.0]),
    delta=st.sampled_from([1.0, 5.0, 1e6]),
)
def test_accepted_scenarios_give_finite_costs(width, speed, r_min, k, prior, p0, t_obs, gamma,
                                              delta) -> None:  # fmt: skip
    from pacs import ScenarioError

    base = tiny(grid_spacing=50.0)
    resources.set_memory_limit(64 << 20)  # bounds the work of heavy (but valid) scenarios
    try:
        s = base.replace(
            robot={"width": 60.0 * width, "max_speed": 5.0 * speed, "min_turning_radius": r_min},
            sensor={"error_coefficient": k, "observation_time": t_obs},
            gate_width={"prior_range": min(40.0 * prior, 60.0 * width), "p0": p0},
            planner={"reobserve_ratio": gamma, "granularity": delta, "improvement": "optimistic"},
        )
        _finite_planning(s)
    except ScenarioError as exc:  # refused up front, or a tree outgrowing the limit
        assert "\n" not in str(exc)
    finally:
        resources.set_memory_limit(None)


def _finite_planning(s) -> None:
    from pacs.core.sim import run_trial
    from pacs.gate.domain import GateDomain

    space = SearchSpace(s)
    p = Planner(space, s.start, Belief(*s.prior()), make_estimator("optimistic"))
    p.generate()
    for _ in range(2):
        p.prune(s.start)
        assert np.all(np.isfinite(p.costs(s.start))) and np.all(np.isfinite(p.improvements()))
        if p.has_open():
            p.iterate()
    assert np.all(np.isfinite(p.nodes.prob)) and np.all(np.isfinite(p.nodes.tent))
    assert np.all(p.nodes.b > p.nodes.a)
    t = run_trial(GateDomain(s), "both", 1)
    for value in (t.t_decide, t.t_arrive, t.planning_time, t.hidden_planning_time):
        assert math.isfinite(value) and value >= 0


class _ScriptedCosts(Planner):
    """A real planner whose candidate costs ``C_p`` and improvements ``ΔC_p`` are set."""

    def script(self, costs: list[float], deltas: list[float]) -> None:
        self.scripted = (np.array(costs), np.array(deltas))

    def costs(self, x):
        return self.scripted[0]

    def improvements(self):
        return self.scripted[1]


def test_pruning_removes_only_candidates_that_cannot_beat_the_best(small) -> None:
    """model §5: remove p iff C_p − ΔC_p > C_fp*; a tie with the best cost stays."""
    p = _ScriptedCosts(
        SearchSpace(small), small.start, Belief(*small.prior()), make_estimator("optimistic")
    )
    p.generate()
    n = len(p.c_active)
    assert n >= 6
    costs = [10.5, 10.0, 10.0, 12.0, 12.0, 11.0] + [20.0] * (n - 6)
    deltas = [0.0, 0.0, 0.0, 2.0, 1.5, 0.0] + [0.0] * (n - 6)
    p.script(costs, deltas)
    assert p.best_index(small.start) == 1  # the first of the tied best
    removed = p.prune(small.start)
    # Kept: fp* (1), its tie (2), and 3, whose C^new = 12 − 2 equals C_fp*.
    assert p.c_active.tolist() == [False, True, True, True, False, False] + [False] * (n - 6)
    assert removed == n - 3


def test_pruning_never_removes_the_best_plan_even_if_its_new_cost_is_higher(small) -> None:
    p = _ScriptedCosts(
        SearchSpace(small), small.start, Belief(*small.prior()), make_estimator("optimistic")
    )
    p.generate()
    n = len(p.c_active)
    # Whatever the estimator says (here ΔC < 0 for fp* alone, so C_fp*^new > C_fp*).
    p.script([5.0] + [9.0] * (n - 1), [-1.0] + [0.0] * (n - 1))
    p.prune(small.start)
    assert p.c_active.tolist() == [True] + [False] * (n - 1)


def test_tentative_cost_is_the_spec_formula(base) -> None:
    """T(z, [a, b]) = |zG|/v + t_obs + P_pass·|GD|/v + (1 − P_pass)·(|GE| + L)/v."""
    space, ref = SearchSpace(base), RefWorld(base)
    for i in range(0, space.n_points, 11):
        z = space.point(i)
        for a, b in [(44.0, 84.0), (55.0, 61.0), (59.0, 90.0)]:
            assert space.tentative(i, a, b) == pytest.approx(ref.tentative(z, a, b), abs=1e-9)
