"""Planning while acting's counts on ``building``: the next iteration of every prepared planner.

Run:  .venv/bin/python benchmarks/pwa_counts.py [--states 1500] [--scenario building]

After the root's initial computation (pruned at the start), a planner is built
for each of the first ``--states`` predicted outcomes of the first
observation, generated and pruned as planning while acting prepares them;
then the next iteration of every one that has open nodes is counted as
``pacs.core.scheduler`` counts its options (64 planners a call,
:func:`~pacs.core.scheduler.next_nodes_of`). Prints the planners, the nodes
counted (the same on every version: counts are exact) and the counting's
wall time. Compare two versions by running each in turn (``farm-bench --vs``
times whole processes, the preparation included; this prints the phase).
"""

from __future__ import annotations

import argparse
import time

from pacs.core.config import PlanningConfig
from pacs.core.scheduler import COUNT_CHUNK, next_nodes_of
from pacs.domains import load_scenario, make_domain


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--scenario", default="building")
    ap.add_argument("--states", type=int, default=1500, help="predicted states prepared")
    args = ap.parse_args()
    d = make_domain(load_scenario(args.scenario), PlanningConfig())
    root = d.planner(d.start(), d.initial_state())
    root.generate()
    root.prune(d.start())
    target = d.action(root, d.start()).target
    print(f"{args.scenario}: preparing planners for {args.states} predicted states…", flush=True)
    planners = []
    for pred in d.predictions(root, d.start())[: args.states]:
        q = d.planner(target, pred.state)
        q.generate()
        q.prune(target)
        if q.has_open():
            planners.append(q)
    t0 = time.perf_counter()
    nodes = 0
    for lo in range(0, len(planners), COUNT_CHUNK):
        nodes += sum(next_nodes_of(planners[lo : lo + COUNT_CHUNK]))
    dt = time.perf_counter() - t0
    print(f"{len(planners)} planners, next iterations of {nodes} nodes, counted in {dt:.3f} s")


if __name__ == "__main__":
    main()
