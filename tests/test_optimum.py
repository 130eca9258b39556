"""The exact optimum of benchmarks/optimum_dp.py against brute force and pacs's planner."""

from __future__ import annotations

import itertools
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
if str(BENCH) not in sys.path:
    sys.path.insert(0, str(BENCH))

import optimum  # noqa: E402
import optimum_dp as dp  # noqa: E402

from pacs import Planner, make_estimator, outcomes  # noqa: E402

# A coarse lattice: S (0,0) → (0,150) → (0,300) → G, plus E; 3, 2 and 1 bins.
TINY = """
name = "tiny"
[world]
start = [0.0, 0.0]
gate = [-150.0, 450.0]
destination = [-150.0, 650.0]
detour_entrance = [200.0, 250.0]
detour_length = 2500.0
[robot]
width = 60.0
max_speed = 5.0
min_turning_radius = 100.0
[sensor]
observation_time = 4.0
error_coefficient = 1e-4
[gate_width]
prior_range = 40.0
p0 = 0.4
[planner]
grid_spacing = 150.0
granularity = 15.0
reobserve_ratio = 0.5
node_time = 5e-4
improvement = "exhaustive"
share_searches = false
"""

P0S = (0.1, 0.3, 0.5, 0.7, 0.9)


def tiny(p0: float) -> dp.Scenario:
    return dp.parse_scenario(TINY, "tiny").with_p0(p0)


def all_policy_costs(s: dp.Scenario, x: tuple[float, float], bel: dp.Belief) -> list[float]:
    """Expected cost of EVERY deterministic policy from (x, I), enumerated explicitly.

    Costs from the formulas of model §2 and §4 written out here; successors and
    outcomes from pacs (the model itself).
    """
    space = dp.GateDomain(s).space
    v, t_obs = s.robot.max_speed, s.sensor.observation_time

    def gate(p: tuple[float, float]) -> float:
        return (math.dist(p, s.gate) + math.dist(s.gate, s.destination)) / v

    def detour(p: tuple[float, float]) -> float:
        return (math.dist(p, s.detour_entrance) + s.detour_length) / v

    def costs(x: tuple[float, float], bel: dp.Belief) -> list[float]:
        out_costs = [detour(x)]
        for i in space.successors(x):
            z = space.point(int(i))
            e = math.dist(z, s.gate) ** 2 * s.sensor.error_coefficient if z != s.gate else 0.0
            o = outcomes(bel, e, s.robot.width, s.planner.granularity)
            base = math.dist(x, z) / v + t_obs + o.p_impassable * detour(z) + o.p_pass * gate(z)
            kid_sets = [
                [p * c for c in costs(z, dp.Belief(lo, hi))]
                for p, (lo, hi) in zip(o.p_bins.tolist(), o.beliefs.tolist(), strict=True)
            ]
            out_costs.extend(base + sum(combo) for combo in itertools.product(*kid_sets))
        return out_costs

    return costs(x, bel)


@pytest.mark.parametrize("p0", P0S)
def test_optimum_equals_brute_force_on_tiny(p0: float) -> None:
    s = tiny(p0)
    root, prior = s.start, dp.Belief(*s.prior())
    every = all_policy_costs(s, root, prior)
    # detour, G, (0,300) with 1 bin × {detour, G}, (0,150) with 2 bins × 4 each.
    assert len(every) == 1 + 1 + 2 + 16
    assert dp.optimum(s) == pytest.approx(min(every), abs=1e-9)
    # The worst policy is far from the best: the minimum is not trivially reached.
    assert max(every) - min(every) > 1.0


def test_optimum_is_attained_by_its_policy() -> None:
    s = dp.load_scenario("miura-shirai").with_p0(0.4)
    d = dp.GateDomain(s)
    opt = dp.Optimum(d)
    root, prior = s.start, dp.Belief(*s.prior())
    v = opt.value(root, prior)
    assert dp.policy_value(d, opt.action, root, prior) == pytest.approx(v, abs=1e-9)
    q = [c for _, c in opt.q_values(root, prior)]
    assert min(q) == v
    # Bellman at a reachable child: V*(z, I_j) is its own minimum over options.
    z = opt.action(root, prior).target
    fixed, kids = dp._Model(d).observe_terms(root, z, prior)
    assert fixed + sum(p * opt.value(z, b) for p, b in kids) == v


def test_option_costs_match_pacs_candidates() -> None:
    """With tentative costs below, the model's option costs are pacs's candidate costs."""
    s = dp.load_scenario("miura-shirai").with_p0(0.3)
    d = dp.GateDomain(s)
    m = dp._Model(d)
    root, prior = s.start, dp.Belief(*s.prior())
    pl = Planner(d.space, root, prior, make_estimator("exhaustive"))
    pl.generate()
    ours = [m.detour(root)]
    for z in m.successors(root):
        fixed, kids = m.observe_terms(root, z, prior)
        zi = d.space.nearest_index(z)
        ours.append(fixed + sum(p * d.space.tentative(zi, b.a, b.b) for p, b in kids))
    theirs = pl.costs(root)
    assert len(theirs) == len(ours) > 10
    np.testing.assert_allclose(theirs, ours, rtol=0, atol=1e-9)


def _completed_exhaustive(s: dp.Scenario, root: tuple[float, float], bel: dp.Belief) -> float:
    d = dp.GateDomain(s)
    pl = Planner(d.space, root, bel, make_estimator("exhaustive"))
    pl.generate()
    while pl.has_open():
        pl.iterate()
    return pl.best_cost(root)


@pytest.mark.parametrize("p0", P0S)
def test_exhaustive_to_completion_is_optimal_on_tiny(p0: float) -> None:
    s = tiny(p0)
    assert _completed_exhaustive(s, s.start, dp.Belief(*s.prior())) == pytest.approx(
        dp.optimum(s), abs=1e-9
    )


def test_exhaustive_to_completion_is_not_optimal_in_general() -> None:
    """Expanded nodes commit by one-step lookahead (model §5): no optimality in general."""
    s = dp.load_scenario("miura-shirai").with_p0(0.1)
    gap = _completed_exhaustive(s, s.start, dp.Belief(*s.prior())) - dp.optimum(s)
    assert gap > 1.0


@settings(max_examples=12, deadline=None)
@given(
    p0=st.floats(0.05, 0.95),
    root=st.integers(0, 10_000),
    est=st.sampled_from(optimum.ESTIMATORS),
)
def test_optimum_never_worse_than_pacs(p0: float, root: int, est: str) -> None:
    s = dp.load_scenario("miura-shirai").with_p0(p0).replace(planner={"improvement": est})
    d = dp.GateDomain(s)
    pts = [d.space.point(i) for i in range(d.space.n_points)]
    pts = [p for p in pts if len(d.space.successors(p)) > 1]  # a real choice to make
    x = pts[root % len(pts)]
    bel = dp.Belief(*s.prior())
    v = dp.Optimum(d).value(x, bel)
    pol = dp.PacsSequentialPolicy(d)
    assert v <= pol.choice(x, bel).plan_cost + 1e-9
    assert v <= dp.policy_value(d, pol, x, bel) + 1e-9


def test_execute_replays_pacs_sequential_runs() -> None:
    s = dp.load_scenario("miura-shirai").with_p0(0.4)
    d = dp.GateDomain(s)
    pol = dp.PacsSequentialPolicy(d)
    for seed in range(1, 6):
        tr = dp.run_trial(d, "sequential", seed)
        ex = dp.execute(d, pol, seed)
        assert ex.route == tr.route
        assert ex.observations == len(tr.observations)
        assert ex.time == pytest.approx(tr.t_arrive - tr.planning_time, abs=1e-9)


def test_benchmark_writes_table_and_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o.json"
    assert optimum.main(["--p0", "0.5", "--seeds", "3", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| 0.5 | learned |" in text
    data = json.loads(out.read_text())
    assert data["seeds"] == [1, 2, 3]
    assert [r["estimator"] for r in data["rows"]] == list(optimum.ESTIMATORS)
    for r in data["rows"]:
        assert r["v_star"] <= r["policy_cost"] + 1e-9
        assert r["v_star"] <= r["plan_cost"] + 1e-9
        assert r["regret"] >= -1e-9


@pytest.mark.parametrize(
    "argv",
    [["--p0", "1.5"], ["--p0", "nan"], ["--seeds", "0"], ["--seeds", "x"], ["--scenario", "nope"]],
)
def test_benchmark_bad_input_one_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        optimum.main([*argv, "--json", "/nonexistent/never-written.json"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
