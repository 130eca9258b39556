"""Bound pruning of the gate world's one-step searches (model §5): fewer nodes, same plans."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import tiny
from pacs import Belief, GateDomain, Planner, SearchSpace, load_scenario, make_estimator
from pacs.core.sim import run_trial
from pacs.gate import kernels


def pruned(s):
    return s.replace(planner={"prune_by_bound": True})


def state(p, x):
    return {
        "fss": p.fss().tolist(),
        "costs": p.costs(x).tolist(),
        "gains": p.improvements().tolist(),
        "best": (p.best_subgoal(x), p.best_cost(x)),
        "open": sorted(
            zip(
                p.nodes.pt[p._open()].tolist(),
                p.nodes.a[p._open()].tolist(),
                p.nodes.b[p._open()].tolist(),
                p.nodes.prob[p._open()].tolist(),
                strict=True,
            )
        ),
    }


def steps(s, improvement, iterations, use_kernel=None):
    space = SearchSpace(s, prune_by_bound=s.planner.prune_by_bound)
    if use_kernel is not None:
        space.use_kernel = use_kernel
    p = Planner(space, s.start, Belief(*s.prior()), make_estimator(improvement))
    x = s.start
    out = [(p.generate(), p.prune(x), state(p, x))]
    for _ in range(iterations):
        if not p.has_open():
            break
        predicted = p.next_nodes()
        n = p.iterate()
        assert n == predicted  # the gate world searches ahead: its count stays exact
        out.append((n, p.prune(x), state(p, x)))
    return out


def assert_same(s, improvement, iterations, use_kernel=None):
    off = steps(s, improvement, iterations, use_kernel)
    on = steps(pruned(s), improvement, iterations, use_kernel)
    assert len(on) == len(off)
    for i, (a, b) in enumerate(zip(off, on, strict=True)):
        assert a[1:] == b[1:], f"step {i} differs"
        assert b[0] <= a[0]
    return sum(a[0] for a in off), sum(b[0] for b in on)


@pytest.mark.parametrize("improvement", ["learned", "optimistic", "exhaustive"])
@pytest.mark.parametrize("p0", [0.2, 0.5, 0.8])
def test_every_step_is_the_same_with_fewer_nodes(improvement, p0):
    s = load_scenario("miura-shirai").replace(gate_width={"p0": p0})
    before, after = assert_same(s, improvement, 3)
    assert after <= before


def test_the_fine_scenario_saves_nodes():
    s = load_scenario("miura-shirai-fine").replace(gate_width={"p0": 0.2})
    before, after = assert_same(s, "learned", 2)
    assert after < 0.99 * before


@pytest.mark.skipif(not kernels.AVAILABLE, reason="needs Numba")
@pytest.mark.parametrize("p0", [0.3, 0.7])
def test_the_numpy_path_counts_what_the_kernel_skips(p0):
    s = pruned(load_scenario("miura-shirai").replace(gate_width={"p0": p0}))
    a = steps(s, "learned", 3, use_kernel=True)
    b = steps(s, "learned", 3, use_kernel=False)
    assert [x[0] for x in a] == [x[0] for x in b]
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x[2]["costs"], y[2]["costs"], rtol=0, atol=1e-9)
        assert x[2]["fss"] == y[2]["fss"]


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from([0.1, 0.35, 0.6, 0.9]),
    st.sampled_from([50.0, 75.0]),
    st.sampled_from(["learned", "optimistic", "exhaustive"]),
)
def test_random_small_scenarios_are_the_same(p0, spacing, improvement):
    s = tiny(grid_spacing=spacing).replace(gate_width={"p0": p0})
    assert_same(s, improvement, 4)


@pytest.mark.parametrize("mode", ["sequential", "both", "overlap"])
def test_a_trial_decides_the_same_in_sequential_and_runs_in_every_mode(mode):
    s = load_scenario("miura-shirai")
    a = run_trial(GateDomain(s), mode, 4)
    b = run_trial(GateDomain(pruned(s)), mode, 4)
    assert b.summary()["nodes"] <= a.summary()["nodes"]
    if mode == "sequential":
        assert a.summary()["route"] == b.summary()["route"]
        assert a.summary()["observations"] == b.summary()["observations"]
