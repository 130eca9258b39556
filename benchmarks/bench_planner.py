"""Planner benchmarks: throughput and a comparison of the improvement estimators.

Run:  .venv/bin/python benchmarks/bench_planner.py [--repeat 5] [--json FILE]

1. Throughput of ``pacs plan --scenario miura-shirai-fine --iterations 2
   --improvement exhaustive`` (the initial FSS computation and two iterations),
   best of N runs in one process, for the compiled kernel and the NumPy path.
   Each run builds a fresh search space, so layout construction is included.
2. ``exhaustive`` vs ``optimistic`` vs ``learned`` after 3 iterations at
   p0 = 0.1, 0.5, 0.9 on both built-in scenarios: best cost, nodes searched, and
   how compact the FSS is (size, distance of its nearest point from the robot).
"""

from __future__ import annotations

import argparse
import json
import math
import time

from pacs import Belief, Planner, SearchSpace, load_scenario, make_estimator
from pacs.core.planning import plan_steps
from pacs.gate import kernels


def throughput(repeat: int, use_kernel: bool) -> dict[str, float]:
    s = load_scenario("miura-shirai-fine")
    best = math.inf
    nodes = 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        space = SearchSpace(s)
        space.use_kernel = use_kernel
        p = Planner(space, s.start, Belief(*s.prior()), make_estimator("exhaustive"))
        nodes = sum(step.nodes for step in plan_steps(p, s.start, 2))
        best = min(best, time.perf_counter() - t0)
    return {"nodes": nodes, "seconds": best, "mnodes_per_s": nodes / best / 1e6}


def compare(scenario: str, p0: float, estimator: str) -> dict[str, object]:
    s = load_scenario(scenario).with_p0(p0)
    space = SearchSpace(s)
    p = Planner(space, s.start, Belief(*s.prior()), make_estimator(estimator))
    for _ in plan_steps(p, s.start, 3):
        pass
    fss = p.fss()
    near = min(math.dist(s.start, tuple(q)) for q in fss)
    sub = p.best_subgoal(s.start)
    return {
        "scenario": scenario,
        "p0": p0,
        "improvement": estimator,
        "best_cost": round(p.best_cost(s.start), 4),
        "best_subgoal": "detour" if sub is None else list(sub),
        "nodes": p.nodes_searched,
        "fss": len(fss),
        "fss_nearest_cm": round(near, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args()
    kernels.warm_up()
    out: dict[str, object] = {}
    paths = [("kernel", True), ("numpy", False)] if kernels.AVAILABLE else [("numpy", False)]
    for name, flag in paths:
        r = throughput(args.repeat, flag)
        out[f"throughput_{name}"] = r
        print(
            f"miura-shirai-fine, exhaustive, step 0 + 2 iterations [{name}]: "
            f"{r['nodes']} nodes in {r['seconds']:.3f} s = {r['mnodes_per_s']:.1f} M nodes/s"
        )
    rows = [
        compare(sc, p0, est)
        for sc in ("miura-shirai", "miura-shirai-fine")
        for p0 in (0.1, 0.5, 0.9)
        for est in ("exhaustive", "optimistic", "learned")
    ]
    out["estimators"] = rows
    print()
    print(
        "| scenario | p0 | improvement | best cost (s) | best subgoal | nodes | FSS"
        " | nearest (cm) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['scenario']} | {r['p0']} | {r['improvement']} | {r['best_cost']:.4f} | "
            f"{r['best_subgoal']} | {r['nodes']} | {r['fss']} | {r['fss_nearest_cm']} |"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
