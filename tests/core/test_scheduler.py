"""model §6–7 decisions, knapsack and planning while acting, with fake planners.

The fakes implement only the :class:`pacs.core.scheduler.AnytimePlanner` protocol:
the scheduler needs nothing of the gate world.
"""

from __future__ import annotations

import itertools
import math
import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pacs.core.knapsack as knapsack_module
from helpers import FixedClock
from pacs.core.clocks import ModelledClock
from pacs.core.scheduler import (
    BRUTE_FORCE_MAX,
    FIT_TOL,
    VALUE_TOL,
    Prediction,
    decide,
    knapsack,
    plan_while_acting,
)
from pacs.core.sim import run_trial
from pacs.domains import load_scenario, make_domain
from pacs.doors.scenario import validate as validate_doors


@dataclass
class FakePlanner:
    """A planner with scripted costs and node counts."""

    fss_points: list[tuple[float, float]]
    target: tuple[float, float]
    cost: float
    new_cost: float
    open_levels: list[int] = field(default_factory=lambda: [100])
    init_nodes: int = 10
    iterations: int = 0
    generated: bool = False

    def initial_nodes(self) -> int:
        return self.init_nodes

    def generate(self) -> int:
        self.generated = True
        return self.init_nodes

    def iterate(self) -> int:
        n = self.open_levels[self.iterations]
        self.iterations += 1
        return n

    def prune(self, x) -> int:
        return 0

    def has_open(self) -> bool:
        return self.iterations < len(self.open_levels)

    def min_next_nodes(self) -> int:
        return 0  # no bound: the scheduler always asks for the exact count

    def next_nodes(self) -> int:
        return self.open_levels[self.iterations] if self.has_open() else 0

    def fss(self):
        return np.array(self.fss_points, dtype=float)

    def best_target(self, x):
        return self.target

    def best_cost(self, x) -> float:
        return self.cost

    def min_new_cost(self, x) -> float:
        return self.new_cost


def fake(**kw) -> FakePlanner:
    base = {"fss_points": [(0.0, 300.0)], "target": (0.0, 300.0), "cost": 100.0, "new_cost": 99.0}
    base.update(kw)
    return FakePlanner(**base)


def test_case_1_when_iteration_fits_in_the_segment() -> None:
    d = decide(fake(), (0.0, 0.0), awp=True, speed=5.0, r_min=100.0, clock=FixedClock(10.0))
    assert d.case == "1" and d.d_a == 300.0 and d.d_all == 50.0 and d.speed == 5.0


def test_case_2a_moves_slower_to_stay_consistent() -> None:
    p = fake(fss_points=[(0.0, 300.0), (100.0, 200.0)], new_cost=90.0)  # D_a* = 100
    d = decide(p, (0.0, 0.0), awp=True, speed=5.0, r_min=100.0, clock=FixedClock(25.0))
    assert d.case == "2a"  # 90 + (125 − 100)/5 ≤ 100
    assert d.d_a == pytest.approx(100.0) and d.speed == pytest.approx(4.0)


def test_case_2b_when_loss_exceeds_gain() -> None:
    p = fake(fss_points=[(0.0, 300.0), (100.0, 200.0)], new_cost=99.9)
    d = decide(p, (0.0, 0.0), awp=True, speed=5.0, r_min=100.0, clock=FixedClock(25.0))
    assert d.case == "2b"  # loss (125 − 100)/5 = 5 s > 0.1 s gain


@dataclass
class BoundedPlanner(FakePlanner):
    """A fake whose lower bound of the next iteration is known; exact counts are logged."""

    bound: int = 0
    asked: list[str] = field(default_factory=list)

    def min_next_nodes(self) -> int:
        return self.bound

    def next_nodes(self) -> int:
        self.asked.append("exact")
        return super().next_nodes()


def test_a_lower_bound_that_settles_executing_skips_the_exact_count() -> None:
    clock = ModelledClock(0.1)  # 100 open nodes at least: loss ≥ 10 s > the 1 s gain
    p = BoundedPlanner(**fake().__dict__ | {"bound": 100, "open_levels": [400]})
    d = decide(p, (0.0, 0.0), awp=False, speed=5.0, r_min=100.0, clock=clock)
    assert d.case == "2b" and p.asked == []
    # A bound too small to settle it: the exact count decides (and may differ).
    q = BoundedPlanner(**fake().__dict__ | {"bound": 1, "open_levels": [400]})
    e = decide(q, (0.0, 0.0), awp=False, speed=5.0, r_min=100.0, clock=clock)
    assert e.case == "2b" and q.asked == ["exact"] and e.t_exp == pytest.approx(40.0)
    r = BoundedPlanner(**fake().__dict__ | {"bound": 1, "open_levels": [5]})
    f = decide(r, (0.0, 0.0), awp=False, speed=5.0, r_min=100.0, clock=clock)
    assert f.case == "stop" and r.asked == ["exact"]


def test_stop_case_and_sequential_rule() -> None:
    p = fake(new_cost=90.0)
    d = decide(p, (0.0, 0.0), awp=False, speed=5.0, r_min=100.0, clock=FixedClock(5.0))
    assert d.case == "stop" and d.d_a == 0.0 and d.speed == 0.0
    d = decide(
        fake(new_cost=96.0), (0.0, 0.0), awp=False, speed=5.0, r_min=100.0, clock=FixedClock(5.0)
    )
    assert d.case == "2b"  # 96 + 5 > 100: sequential stops refining
    done = decide(
        fake(open_levels=[]), (0.0, 0.0), awp=True, speed=5.0, r_min=100.0, clock=FixedClock(0.0)
    )
    assert done.case == "done"


def _decisions() -> dict[str, tuple[FakePlanner, dict]]:
    two = [(0.0, 300.0), (100.0, 200.0)]  # D_a* = 100 towards (0, 300)
    return {
        "1": (fake(), {"awp": True, "t_exp": 10.0}),
        "2a": (fake(fss_points=two, new_cost=90.0), {"awp": True, "t_exp": 25.0}),
        "stop": (fake(new_cost=90.0), {"awp": False, "t_exp": 5.0}),
        "2b": (fake(fss_points=two, new_cost=99.9), {"awp": True, "t_exp": 25.0}),
    }


@pytest.mark.parametrize("case", ["1", "2a", "stop", "2b"])
def test_every_decision_reports_the_planner_and_its_motion(case: str) -> None:
    p, kw = _decisions()[case]
    d = decide(p, (0.0, 0.0), FixedClock(kw["t_exp"]), awp=kw["awp"], speed=5.0, r_min=100.0)
    assert d.case == case
    assert d.target == p.target and d.best_cost == p.cost and d.min_new_cost == p.new_cost
    np.testing.assert_array_equal(d.fss, p.fss())
    assert d.t_exp == kw["t_exp"] and d.d_all == 5.0 * kw["t_exp"]
    assert d.d_a == pytest.approx(300.0 if case == "1" else 100.0 if kw["awp"] else 0.0)
    want_speed = {"1": 5.0, "2a": d.d_a / d.t_exp, "stop": 0.0, "2b": 0.0}[case]
    assert d.speed == pytest.approx(want_speed)
    assert d.refines == (case != "2b")


def test_done_decision_predicts_nothing_and_does_not_move() -> None:
    p = fake(open_levels=[], cost=80.0, new_cost=70.0)
    d = decide(p, (0.0, 0.0), awp=True, speed=5.0, r_min=100.0, clock=FixedClock(3.0))
    assert d.case == "done" and not d.refines
    assert d.target == p.target and d.best_cost == 80.0 and d.min_new_cost == 70.0
    assert (d.d_a, d.d_all, d.t_exp, d.speed) == (0.0, 0.0, 0.0, 0.0)


def test_refining_is_worth_it_when_the_gain_equals_the_loss() -> None:
    """Case 2a/stop holds when C_p*^new + loss ≤ C_fp*, equality included."""
    p = fake(cost=100.0, new_cost=99.0)  # gain 1 s
    d = decide(p, (0.0, 0.0), awp=False, speed=4.0, r_min=100.0, clock=FixedClock(1.0))  # loss 1 s
    assert d.case == "stop"


def test_any_consistent_motion_is_case_2a_not_stop() -> None:
    """Only D_a* = 0 is 'stop'; a consistent segment of half a centimetre is Case 2a."""
    p = fake(fss_points=[(0.0, 0.5)], target=(0.0, 0.5), new_cost=90.0)
    d = decide(p, (0.0, 0.0), awp=True, speed=5.0, r_min=100.0, clock=FixedClock(1.0))
    assert d.case == "2a" and d.d_a == 0.5 and d.speed == 0.5


def _brute(values, times, nodes, keys, cap):
    best = None
    n = len(values)
    for r in range(n + 1):
        for combo in itertools.combinations(range(n), r):
            if sum(times[i] for i in combo) > cap + 1e-12:
                continue
            v = sum(values[i] for i in combo)
            key = (-v, sum(nodes[i] for i in combo), sorted(keys[i] for i in combo))
            if best is None or (
                v > best[0] + 1e-12 or (abs(v - best[0]) <= 1e-12 and key[1:] < best[1][1:])
            ):
                best = (v, key, list(combo))
    return best


@settings(max_examples=200)
@given(
    st.lists(st.tuples(st.floats(0.01, 1.0), st.integers(1, 60)), min_size=1, max_size=9),
    st.integers(0, 300),
)
def test_knapsack_is_optimal(items, cap_nodes) -> None:
    tau = 0.01
    probs = [p for p, _ in items]
    nodes = [n for _, n in items]
    times = [tau * n for n in nodes]
    values = [p * t for p, t in zip(probs, times, strict=True)]
    keys = list(range(len(items)))
    cap = tau * cap_nodes
    got = knapsack(values, times, nodes, keys, cap)
    want = _brute(values, times, nodes, keys, cap)
    assert sum(times[i] for i in got) <= cap + 1e-12
    assert sum(values[i] for i in got) == pytest.approx(want[0], abs=1e-12)
    assert sum(nodes[i] for i in got) == want[1][1]


def test_knapsack_ties_prefer_fewer_nodes_then_smaller_keys() -> None:
    # Two subsets worth 1.0: {0} (10 nodes) and {1, 2} (4 + 4 nodes): the latter.
    assert knapsack([1.0, 0.5, 0.5], [2.0, 1.0, 1.0], [10, 4, 4], [0, 1, 2], 2.0) == [1, 2]
    # Equal value and nodes: smaller sorted keys win.
    assert knapsack([1.0, 1.0], [1.0, 1.0], [5, 5], [7, 3], 1.0) == [1]


def _exact_optimum(values, times, nodes, cap) -> tuple[float, int]:
    """Best value and, among the subsets within VALUE_TOL of it, fewest nodes (vectorised)."""
    n = len(values)
    v, t, w = np.asarray(values), np.asarray(times), np.asarray(nodes)
    best_v, best_n = -np.inf, 0
    chunk = 1 << 16
    for start in range(0, 1 << n, chunk):
        masks = np.arange(start, min(start + chunk, 1 << n), dtype=np.int64)
        bits = ((masks[:, None] >> np.arange(n)) & 1).astype(float)
        ok = bits @ t <= cap + FIT_TOL
        val, cnt = (bits @ v)[ok], (bits @ w)[ok]
        top = val.max()
        if top > best_v + VALUE_TOL:
            best_v, best_n = top, int(cnt[val >= top - VALUE_TOL].min())
        elif top >= best_v - VALUE_TOL:
            best_n = min(best_n, int(cnt[val >= top - VALUE_TOL].min()))
    return float(best_v), best_n


def test_knapsack_branch_and_bound_is_optimal_beyond_brute_force() -> None:
    n = BRUTE_FORCE_MAX + 1  # the branch and bound's path
    rng = np.random.default_rng(1)
    nodes = rng.integers(1, 40, n).tolist()
    tau = 2.0**-10
    times = [tau * k for k in nodes]
    values = [float(p) * t for p, t in zip(rng.uniform(0, 1, n), times, strict=True)]
    cap = tau * 150
    got = knapsack(values, times, nodes, list(range(n)), cap)
    assert sum(times[i] for i in got) <= cap + FIT_TOL
    best_v, best_n = _exact_optimum(values, times, nodes, cap)
    assert sum(values[i] for i in got) == pytest.approx(best_v, abs=1e-12)
    assert sum(nodes[i] for i in got) == best_n


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0.01, 1.0), st.integers(1, 60)), min_size=1, max_size=8),
    st.integers(0, 300),
    st.sampled_from([2.0**-6, 0.01, 0.0]),
)
def test_knapsack_branch_and_bound_is_optimal_on_small_instances(items, cap_nodes, tau) -> None:
    """Branch and bound alone (brute force switched off) against brute force, τ = 0 included."""
    probs = [p for p, _ in items]
    nodes = [n for _, n in items]
    times = [tau * n for n in nodes]
    values = [p * t for p, t in zip(probs, times, strict=True)] if tau else probs
    keys = list(range(len(items)))
    cap = (tau or 0.01) * cap_nodes
    with mock.patch.object(knapsack_module, "BRUTE_FORCE_MAX", 0):
        got = knapsack(values, times, nodes, keys, cap)
    want = _brute(values, times, nodes, keys, cap)
    assert len(set(got)) == len(got) and all(0 <= i < len(items) for i in got)
    assert sum(times[i] for i in got) <= cap + FIT_TOL
    assert sum(values[i] for i in got) == pytest.approx(want[0], abs=1e-12)
    assert sum(nodes[i] for i in got) == want[1][1]


def test_knapsack_is_exact_up_to_the_brute_force_limit() -> None:
    """Up to BRUTE_FORCE_MAX options the optimum holds even if times are not ∝ nodes."""
    n = BRUTE_FORCE_MAX
    # One long option worth everything, n − 1 short ones worth little; one node each.
    times = [10.0] + [0.1] * (n - 1)
    values = [10.0] + [0.05] * (n - 1)
    got = knapsack(values, times, [1] * n, list(range(n)), 10.0)
    assert got == [0]


def test_knapsack_tolerances_are_inclusive() -> None:
    # Work that exceeds the capacity by exactly FIT_TOL still fits (model §7: τN ≤ rem + 1e-12).
    assert knapsack([1.0], [1.0 + FIT_TOL], [1], [0], 1.0) == [0]
    # Values exactly VALUE_TOL apart tie, and the tie goes to fewer nodes.
    assert knapsack([1.0, 1.0 - VALUE_TOL], [1.0, 1.0], [9, 3], [0, 1], 1.0) == [1]


def test_knapsack_ties_compare_the_sorted_keys_of_every_option() -> None:
    # Three equal singletons: the smallest key wins, wherever it sits.
    assert knapsack([1.0] * 3, [1.0] * 3, [5] * 3, [9, 7, 3], 1.0) == [2]
    assert knapsack([1.0] * 3, [1.0] * 3, [5] * 3, [9, 3, 7], 1.0) == [1]


def test_pwa_generates_by_probability_and_respects_budget() -> None:
    preds = [Prediction(0, 0.2, "a"), Prediction(1, 0.5, "b"), Prediction(2, 0.3, "c")]
    made: dict[str, FakePlanner] = {}

    def make(state):
        made[state] = fake(init_nodes=100, open_levels=[200, 50])
        return made[state]

    clock = ModelledClock(0.01)  # 1 s per generation, 2 s then 0.5 s per iteration
    res = plan_while_acting(preds, make, (0.0, 0.0), budget=4.5, clock=clock)
    # Generation order 1 (0.5), 2 (0.3), 0 (0.2): 3 s; then 1.5 s left: no 2 s option
    # fits -> stop.
    assert [s.key for s in res.steps] == [1, 2, 0]
    assert res.time_used == pytest.approx(3.0)
    res = plan_while_acting(preds, make, (0.0, 0.0), budget=6.0, clock=clock)
    # 3 s left after generation: the knapsack picks the most probable option (2 s).
    # Then 1 s left: its next level (0.5 s) fits as well.
    assert [(s.key, s.level) for s in res.steps][3:] == [(1, 1), (1, 2)]
    assert res.time_used == pytest.approx(5.5)
    assert res.time_used <= 6.0 + 1e-12
    res = plan_while_acting(preds, make, (0.0, 0.0), budget=1.5, clock=clock)
    assert [s.key for s in res.steps] == [1] and res.options_run == 0


def test_nearest_bin() -> None:
    from pacs.gate.domain import nearest_bin

    assert nearest_bin(5, [1, 2, 3]) == 3
    assert nearest_bin(0, [1, 2, 3]) == 1
    assert nearest_bin(2, [1, 3]) == 1
    assert nearest_bin(2, []) is None


@dataclass
class OverrunClock:
    """Predicts ``τ·nodes``; the work takes ``factor`` times as long (a slow measured run)."""

    tau: float
    factor: float = 1.0

    def predict(self, nodes: int) -> float:
        return self.tau * nodes

    def run(self, work: Callable[[], int]) -> tuple[int, float]:
        nodes = work()
        return nodes, self.tau * nodes * self.factor


def _maker(**kw) -> Callable[[object], FakePlanner]:
    def make(state) -> FakePlanner:
        return fake(**kw[state]) if state in kw else fake(init_nodes=0)

    return make


def test_pwa_stops_generating_at_the_first_state_that_does_not_fit() -> None:
    """model §7.1: stop at the first predicted state that does not fit; never skip it."""
    preds = [Prediction(0, 0.6, "big"), Prediction(1, 0.4, "small")]
    make = _maker(big={"init_nodes": 300}, small={"init_nodes": 50})
    res = plan_while_acting(preds, make, (0.0, 0.0), budget=2.0, clock=OverrunClock(0.01))
    assert res.steps == [] and res.planners == {} and res.time_used == 0.0
    assert res.states_predicted == 2


def test_pwa_runs_the_knapsack_choice_when_the_options_do_not_all_fit() -> None:
    """model §7.2: all options run only if their total fits; else the knapsack's subset."""
    preds = [Prediction(0, 0.3, "a"), Prediction(1, 0.7, "b")]
    levels = {"init_nodes": 0, "open_levels": [100]}  # one 1 s iteration each
    make = _maker(a=levels, b=levels)
    # 2 s of options, 1.5 s left (they would fit in 1.5× the time left): only one runs.
    res = plan_while_acting(preds, make, (0.0, 0.0), budget=1.5, clock=OverrunClock(0.01))
    run = [(s.key, s.level) for s in res.steps if s.level > 0]
    assert run == [(1, 1)], "the most valuable option, alone"
    assert res.time_used <= 1.5 + FIT_TOL
    # With 2 s left they all fit and all run.
    res = plan_while_acting(preds, make, (0.0, 0.0), budget=2.0, clock=OverrunClock(0.01))
    assert sorted((s.key, s.level) for s in res.steps if s.level > 0) == [(0, 1), (1, 1)]


def test_pwa_work_that_fits_to_the_slack_is_run() -> None:
    """Generation and options fit when their time is ≤ the time left + FIT_TOL, exactly."""
    tau = 1.0 + FIT_TOL  # one node takes exactly 1 s + FIT_TOL; budget 1 s
    preds = [Prediction(0, 1.0, "a")]
    res = plan_while_acting(
        preds, _maker(a={"init_nodes": 1}), (0.0, 0.0), budget=1.0, clock=OverrunClock(tau)
    )
    assert [(s.key, s.level) for s in res.steps] == [(0, 0)]
    res = plan_while_acting(
        preds,
        _maker(a={"init_nodes": 0, "open_levels": [1]}),
        (0.0, 0.0),
        budget=1.0,
        clock=OverrunClock(tau),
    )
    assert [(s.key, s.level) for s in res.steps] == [(0, 0), (0, 1)]


def test_pwa_runs_every_option_when_they_fit_together_even_one_worth_nothing() -> None:
    """'If the rest fit together, run them all' — also at the slack's edge."""
    preds = [Prediction(0, 0.5, "a"), Prediction(1, 1e-13, "b")]
    levels = {"init_nodes": 0, "open_levels": [1]}
    budget = 1.0 - FIT_TOL  # the two 0.5 s options fit exactly to the slack
    res = plan_while_acting(
        preds, _maker(a=levels, b=levels), (0.0, 0.0), budget=budget, clock=OverrunClock(0.5)
    )
    assert sorted(s.key for s in res.steps if s.level > 0) == [0, 1]


def test_pwa_probabilities_equal_to_12_decimals_tie_and_go_by_key() -> None:
    preds = [Prediction(0, 0.3, "a"), Prediction(1, 0.3 + 4e-13, "b")]
    levels = {"init_nodes": 1, "open_levels": [1]}
    res = plan_while_acting(
        preds, _maker(a=levels, b=levels), (0.0, 0.0), budget=10.0, clock=OverrunClock(0.01)
    )
    assert [(s.key, s.level) for s in res.steps] == [(0, 0), (1, 0), (0, 1), (1, 1)]


def test_pwa_accounts_for_every_second_of_an_overrun() -> None:
    """A measured run slower than predicted: nothing more is started, all time is counted."""
    preds = [Prediction(0, 0.6, "a"), Prediction(1, 0.4, "b")]
    levels = {"init_nodes": 10, "open_levels": [100, 100]}
    clock = OverrunClock(0.01, factor=3.0)  # generation 0.3 s, each iteration 3 s
    res = plan_while_acting(preds, _maker(a=levels, b=levels), (0.0, 0.0), budget=2.0, clock=clock)
    assert res.time_used == pytest.approx(sum(s.duration for s in res.steps))
    assert res.time_used > 2.0
    # Both 1 s options fit the 1.4 s left only one at a time: one ran, then nothing more.
    assert [(s.key, s.level) for s in res.steps] == [(0, 0), (1, 0), (0, 1)]


@pytest.mark.parametrize("name", ["miura-shirai", "building-small"])
def test_min_next_nodes_is_a_lower_bound_of_next_nodes(name: str) -> None:
    """The scheduler skips the exact count when the bound settles a decision."""
    for p0 in (0.3, 0.7):
        d = make_domain(load_scenario(name).with_p0(p0))
        planner = d.planner(d.start(), d.initial_state())
        planner.generate()
        steps = 0
        while planner.has_open() and steps < 4:
            assert 0 < planner.min_next_nodes() <= planner.next_nodes()
            planner.iterate()
            steps += 1
        assert steps > 0


@dataclass
class CountingPlanner(FakePlanner):
    """A fake that fails (instead of hanging) when asked for its count too often."""

    asked: int = 0
    forever: bool = False  # open nodes for ever, each iteration searching none

    def has_open(self) -> bool:
        return self.forever or super().has_open()

    def next_nodes(self) -> int:
        self.asked += 1
        assert self.asked < 1000, "planning while acting does not terminate"
        return 0 if self.forever else super().next_nodes()

    def iterate(self) -> int:
        return 0 if self.forever else super().iterate()


def test_pwa_stops_when_no_option_is_worth_running() -> None:
    """Options worth ≤ VALUE_TOL that do not fit together: the knapsack chooses none."""
    preds = [Prediction(0, 1e-14, "a"), Prediction(1, 1e-14, "b")]
    made: list[CountingPlanner] = []

    def make(state) -> CountingPlanner:
        made.append(CountingPlanner(**{**_FAKE, "init_nodes": 0, "open_levels": [100]}))
        return made[-1]

    res = plan_while_acting(preds, make, (0.0, 0.0), budget=1.5, clock=OverrunClock(0.01))
    assert res.options_run == 0 and res.time_used == 0.0
    assert all(p.asked == 1 for p in made)


def test_pwa_stops_when_a_round_searches_no_node() -> None:
    """A planner that keeps open nodes but whose iterations search nothing: one round."""
    preds = [Prediction(0, 0.5, "a")]

    def make(state) -> CountingPlanner:
        return CountingPlanner(**{**_FAKE, "init_nodes": 0}, forever=True)

    res = plan_while_acting(preds, make, (0.0, 0.0), budget=1.0, clock=OverrunClock(0.01))
    assert res.options_run == 1 and res.nodes == 0


_FAKE = {"fss_points": [(0.0, 300.0)], "target": (0.0, 300.0), "cost": 100.0, "new_cost": 99.0}


@contextmanager
def _time_limit(seconds: int) -> Iterator[None]:
    """Fail, instead of hanging, a block that runs longer than ``seconds`` (main thread)."""

    def expire(signum: int, frame: object) -> None:
        raise TimeoutError(f"did not finish within {seconds} s")

    old = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


_EXTREME = st.sampled_from([1e-9, 1e-6, 1e-3, 0.5, 1 - 1e-3, 1 - 1e-6, 1 - 1e-9])


@settings(max_examples=12, deadline=None)
@given(_EXTREME, _EXTREME, st.integers(1, 3), st.sampled_from(["pwa", "both"]))
def test_planning_while_acting_terminates_at_extreme_priors(a, b, seed, mode) -> None:
    """model §7.2: the refinement loop ends for every prior, also near 0 and 1."""
    doors = load_scenario("building-small")
    doors = replace(doors, doors=(replace(doors.doors[0], p0=a), replace(doors.doors[1], p0=b)))
    validate_doors(doors)
    gate = load_scenario("miura-shirai").with_p0(a)
    for s in (gate, doors):
        with _time_limit(60):
            trial = run_trial(make_domain(s), mode, seed)
        assert math.isfinite(trial.t_decide)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from([0.0, 0.125, 0.25, 0.5, 1.0]), st.integers(0, 8), st.integers(1, 9)
        ),
        min_size=1,
        max_size=10,
    ),
    st.integers(0, 30),
    st.permutations(range(10)),
)
def test_knapsack_branch_and_bound_breaks_ties_as_brute_force_does(items, cap, perm) -> None:
    """Many exact ties (dyadic values), times not proportional to nodes: the same indices."""
    values = [p * t for p, t, _ in items]
    times = [float(t) for _, t, _ in items]
    nodes = [k for *_, k in items]
    keys = [perm[i] for i in range(len(items))]
    want = knapsack(values, times, nodes, keys, float(cap))
    with mock.patch.object(knapsack_module, "BRUTE_FORCE_MAX", 0):
        assert knapsack(values, times, nodes, keys, float(cap)) == want


def test_knapsack_at_a_tiny_node_time_needs_no_table() -> None:
    """500 options at τ = 1e-6 s/node (a table over node counts held 3.8 GiB): fast, exact."""
    rng = np.random.default_rng(3)
    n, tau = 500, 1e-6
    nodes = rng.integers(10_000, 2_000_000, n).tolist()
    times = [tau * k for k in nodes]
    probs = rng.uniform(0, 1, n)
    values = [float(p) * t for p, t in zip(probs, times, strict=True)]
    cap = 0.3 * sum(times)
    got = knapsack(values, times, nodes, list(range(n)), cap)
    used = sum(times[i] for i in got)
    assert used <= cap + FIT_TOL
    # Optimal: no better value fits (the LP bound of the greedy order is within one item).
    order = sorted(range(n), key=lambda i: -probs[i])
    room, lp = cap, 0.0
    for i in order:
        take = min(1.0, room / times[i])
        lp += take * values[i]
        room -= take * times[i]
        if room <= 0:
            break
    assert sum(values[i] for i in got) <= lp + 1e-9
    assert sum(values[i] for i in got) >= lp - max(values)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(1, 60), min_size=2, max_size=9), st.integers(0, 200))
def test_knapsack_past_its_branch_limit_falls_back_exactly(nodes, cap_nodes) -> None:
    """Equal probabilities (a subset sum): the dynamic programme, exact in value and nodes;
    with no room for its table, the options by probability, feasible."""
    tau = 2.0**-7
    times = [tau * k for k in nodes]
    values = [0.25 * t for t in times]
    keys = list(range(len(nodes)))
    cap = tau * cap_nodes
    want = knapsack(values, times, nodes, keys, cap)
    with (
        mock.patch.object(knapsack_module, "BRUTE_FORCE_MAX", 0),
        mock.patch.object(knapsack_module, "MAX_BRANCHES", 3),
    ):
        got = knapsack(values, times, nodes, keys, cap)
        with mock.patch.object(knapsack_module, "MAX_TABLE_BYTES", 0):
            greedy = knapsack(values, times, nodes, keys, cap)
    assert sum(values[i] for i in got) == pytest.approx(sum(values[i] for i in want), abs=1e-12)
    assert sum(nodes[i] for i in got) == sum(nodes[i] for i in want)
    assert sum(times[i] for i in greedy) <= cap + FIT_TOL


def test_a_large_knapsack_gives_up_when_the_action_ends() -> None:
    """Equal probabilities (the slow, subset-sum case): stop() ends it with no choice."""
    n = 300
    nodes = np.random.default_rng(1).integers(100, 5000, n).tolist()
    times = [1e-4 * k for k in nodes]
    values = [0.01 * t for t in times]
    asked: list[int] = []

    def stop() -> bool:
        asked.append(1)
        return len(asked) > 3

    assert knapsack(values, times, nodes, list(range(n)), 0.3 * sum(times), stop) == []
    assert len(asked) == 4


def test_a_large_knapsack_never_builds_a_table_beyond_its_bound(monkeypatch) -> None:
    """The attack's case (building, PWA at τ = 1e-6 s: thousands of options and a
    capacity of 10⁷ nodes) once allocated a 3.8 GiB table; now the table is sized first
    and the greedy choice used beyond MAX_TABLE_BYTES."""
    import tracemalloc

    monkeypatch.setattr(knapsack_module, "MAX_BRANCHES", 10)  # the branch and bound gives up
    rng = np.random.default_rng(3)
    n = 2800
    nodes = rng.integers(5_000, 20_000, n).tolist()
    times = [1e-6 * k for k in nodes]
    values = (rng.uniform(0.0, 1e-3, n) * np.asarray(times)).tolist()
    tracemalloc.start()
    try:
        pick = knapsack(values, times, nodes, list(range(n)), 10.0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2 * knapsack_module.MAX_TABLE_BYTES
    assert sum(times[i] for i in pick) <= 10.0 + 1e-9 and pick
