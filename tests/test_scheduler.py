"""SPEC §6–7 decisions, knapsack and planning while acting, with fake planners.

The fakes implement only the :class:`pacs.scheduler.AnytimePlanner` protocol:
the scheduler needs nothing of the gate world.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pacs.scheduler import Prediction, decide, knapsack, nearest_key, plan_while_acting
from pacs.sim import ModelledClock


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
    d = decide(fake(), (0.0, 0.0), awp=True, speed=5.0, r_min=100.0, t_exp=10.0)
    assert d.case == "1" and d.d_a == 300.0 and d.d_all == 50.0 and d.speed == 5.0


def test_case_2a_moves_slower_to_stay_consistent() -> None:
    p = fake(fss_points=[(0.0, 300.0), (100.0, 200.0)], new_cost=90.0)  # D_a* = 100
    d = decide(p, (0.0, 0.0), awp=True, speed=5.0, r_min=100.0, t_exp=25.0)
    assert d.case == "2a"  # 90 + (125 − 100)/5 ≤ 100
    assert d.d_a == pytest.approx(100.0) and d.speed == pytest.approx(4.0)


def test_case_2b_when_loss_exceeds_gain() -> None:
    p = fake(fss_points=[(0.0, 300.0), (100.0, 200.0)], new_cost=99.9)
    d = decide(p, (0.0, 0.0), awp=True, speed=5.0, r_min=100.0, t_exp=25.0)
    assert d.case == "2b"  # loss (125 − 100)/5 = 5 s > 0.1 s gain


def test_stop_case_and_sequential_rule() -> None:
    p = fake(new_cost=90.0)
    d = decide(p, (0.0, 0.0), awp=False, speed=5.0, r_min=100.0, t_exp=5.0)
    assert d.case == "stop" and d.d_a == 0.0 and d.speed == 0.0
    d = decide(fake(new_cost=96.0), (0.0, 0.0), awp=False, speed=5.0, r_min=100.0, t_exp=5.0)
    assert d.case == "2b"  # 96 + 5 > 100: sequential stops refining
    done = decide(fake(open_levels=[]), (0.0, 0.0), awp=True, speed=5.0, r_min=100.0, t_exp=0.0)
    assert done.case == "done"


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


def test_knapsack_dynamic_programme_for_many_options() -> None:
    rng = np.random.default_rng(1)
    nodes = rng.integers(1, 40, 24).tolist()
    tau = 0.001
    times = [tau * n for n in nodes]
    values = [float(p) * t for p, t in zip(rng.uniform(0, 1, 24), times, strict=True)]
    cap = tau * 150
    got = knapsack(values, times, nodes, list(range(24)), cap)
    assert sum(times[i] for i in got) <= cap + 1e-12
    # Compare with the brute-force path on the first 16 options only.
    sub = knapsack(values[:16], times[:16], nodes[:16], list(range(16)), cap)
    assert sum(values[i] for i in got) >= sum(values[i] for i in sub) - 1e-12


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


def test_nearest_key() -> None:
    assert nearest_key(5, [1, 2, 3]) == 3
    assert nearest_key(0, [1, 2, 3]) == 1
    assert nearest_key(2, [1, 3]) == 1
    assert nearest_key(2, []) is None
