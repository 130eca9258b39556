"""Where the planning time of a trial goes: initial FSS computations vs iterations.

Run:  .venv/bin/python benchmarks/planning_breakdown.py [--trials 100]

For each estimator and p0, mean over trials of the sequential mode: nodes of
initial FSS computations (always done standing still, in every mode), nodes of
refinement iterations (what acting while planning can hide), and the AWP
reduction of t_decide on the same seeds.
"""

from __future__ import annotations

import argparse

import numpy as np

from pacs import load_scenario, make_estimator
from pacs.core.sim import TrialCache, run_trial
from pacs.core.trace import reduction
from pacs.gate.domain import GateDomain


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--node-time", type=float, default=None)
    args = ap.parse_args()
    print(
        "| estimator | p0 | initial nodes | iteration nodes | iteration share | AWP reduction (%) |"
    )
    print("|---|---|---|---|---|---|")
    for est in ("learned", "optimistic", "exhaustive"):
        for p0 in (0.1, 0.3, 0.5, 0.7, 0.9):
            s = load_scenario().with_p0(p0)
            if args.node_time is not None:
                s = s.replace(planner={"node_time": args.node_time})
            d = GateDomain(s, make_estimator(est))
            cs, ca = TrialCache(), TrialCache()
            init, iters, red = [], [], []
            for seed in range(1, args.trials + 1):
                t = run_trial(d, "sequential", seed, cache=cs)
                a = run_trial(d, "awp", seed, cache=ca)
                plans = [e for e in t.events if e["event"] == "plan"]
                init.append(sum(e["nodes"] for e in plans if e["case"] == "initial"))
                iters.append(sum(e["nodes"] for e in plans if e["case"] != "initial"))
                red.append(reduction(t.t_decide, a.t_decide))
            i0, i1 = float(np.mean(init)), float(np.mean(iters))
            print(
                f"| {est} | {p0} | {i0:.0f} | {i1:.0f} | {100 * i1 / (i0 + i1):.1f} % "
                f"| {np.mean(red):.2f} |"
            )


if __name__ == "__main__":
    main()
