"""Where the planning time of a trial goes: initial FSS computations, iterations, PWA.

Run:  .venv/bin/python benchmarks/planning_breakdown.py [--scenario miura-shirai]
      [--trials 100] [--clock modelled|measured] [--node-time T] [--p0 0.1,...]
      [--estimators learned,optimistic,exhaustive] [--seconds] [--prune-by-bound]

Works for every registered domain. For each estimator and p0, over trials on
common seeds:

* the sequential mode's planning split into the *initial FSS computations*
  (done standing still in every mode: acting while planning cannot hide them,
  only planning while acting can, for a state it predicted and prepared) and
  the *refinement iterations* (what acting while planning hides), as nodes —
  and with ``--seconds`` as seconds of the chosen clock;
* with ``--seconds``, the planning-while-acting options run during motion and
  observation (mode ``pwa``) and the initial computations still done standing
  still in that mode, whose difference from the sequential mode's is what PWA's
  preparation saved;
* the reductions of the time to decision by AWP, PWA and both over sequential.

With the measured clock (``--clock measured``) the seconds are this machine's:
run it on a quiet machine, one process.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from pacs.core.config import Clock, PlanningConfig
from pacs.core.sim import TrialCache, run_trial
from pacs.core.trace import reduction
from pacs.domains import load_scenario, make_domain, override, planning_defaults, vary

ESTIMATORS = ("learned", "optimistic", "exhaustive")
P0S = (0.1, 0.3, 0.5, 0.7, 0.9)


def _durations(events: Sequence[dict[str, Any]], cases: set[str] | None, negate: bool) -> float:
    """Sum of plan durations (s) whose case is (``negate``: is not) in ``cases``."""
    return sum(
        e["duration"]
        for e in events
        if e["event"] == "plan" and (cases is None or ((e["case"] in cases) != negate))
    )


def _nodes(events: Sequence[dict[str, Any]], case: str, negate: bool) -> int:
    return sum(
        e["nodes"] for e in events if e["event"] == "plan" and ((e["case"] == case) != negate)
    )


def cell(
    scenario: Any, estimator: str, p0: float, trials: int, planning: PlanningConfig
) -> dict[str, float]:
    """The breakdown of one (estimator, p0) cell: means over seeds ``1 … trials``."""
    cell_scenario = vary(override(scenario, improvement=estimator), p0)
    domain = make_domain(cell_scenario, planning)
    modelled = planning.clock == Clock.MODELLED
    caches = {m: TrialCache() for m in ("sequential", "awp", "pwa", "both")}
    cols: dict[str, list[float]] = {}

    def add(key: str, value: float) -> None:
        cols.setdefault(key, []).append(value)

    for seed in range(1, trials + 1):
        runs = {
            m: run_trial(
                # A measured run starts cold, with planner tables of its own, as in
                # pacs table1 (a shared domain would let the first mode pay for all).
                domain if modelled else make_domain(cell_scenario, planning),
                m,
                seed,
                cache=caches[m] if modelled else None,
            )
            for m in caches
        }
        seq, pwa = runs["sequential"].events, runs["pwa"].events
        add("initial_nodes", _nodes(seq, "initial", False))
        add("iteration_nodes", _nodes(seq, "initial", True))
        add("initial_s", _durations(seq, {"initial"}, False))
        add("iteration_s", _durations(seq, {"initial"}, True))
        add("pwa_options_s", _durations(pwa, {"pwa"}, False))
        add("pwa_initial_s", _durations(pwa, {"initial"}, False))
        add("t_decide", runs["sequential"].t_decide)
        add("share", runs["sequential"].planning_time / runs["sequential"].t_decide)
        for m in ("awp", "pwa", "both"):
            add(f"{m}_reduction", reduction(runs["sequential"].t_decide, runs[m].t_decide))
    return {k: float(np.mean(v)) for k, v in cols.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="miura-shirai", help="built-in name or TOML path")
    ap.add_argument("--trials", type=int, default=100, help="seeds 1 … N per cell")
    ap.add_argument("--clock", choices=("modelled", "measured"), default="modelled")
    ap.add_argument("--node-time", type=float, default=None, help="τ (s/node), modelled clock")
    ap.add_argument("--p0", default=",".join(map(str, P0S)), help="comma-separated p0 values")
    ap.add_argument("--estimators", default=",".join(ESTIMATORS), help="comma-separated")
    ap.add_argument(
        "--seconds", action="store_true", help="add the seconds columns and PWA's options"
    )
    ap.add_argument(
        "--prune-by-bound", action="store_true", help="the planner's exact bound pruning on"
    )
    args = ap.parse_args(argv)
    scenario = load_scenario(args.scenario)
    planning = planning_defaults(scenario).with_options(
        clock=args.clock,
        node_time=args.node_time,
        prune_by_bound=True if args.prune_by_bound else None,
    )
    p0s = [float(p) for p in args.p0.split(",")]
    estimators = args.estimators.split(",")
    head = ["estimator", "p0", "initial nodes", "iteration nodes", "iteration share"]
    if args.seconds:
        head += [
            "sequential t_decide (s)",
            "initial (s)",
            "iterations (s)",
            "planning share",
            "PWA options (s)",
            "initial with PWA (s)",
            "AWP (%)",
            "PWA (%)",
            "both (%)",
        ]
    else:
        head += ["AWP reduction (%)"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for est in estimators:
        for p0 in p0s:
            c = cell(scenario, est, p0, args.trials, planning)
            i0, i1 = c["initial_nodes"], c["iteration_nodes"]
            row = [est, f"{p0:g}", f"{i0:.0f}", f"{i1:.0f}", f"{100 * i1 / (i0 + i1):.1f} %"]
            if args.seconds:
                row += [
                    f"{c['t_decide']:.2f}",
                    f"{c['initial_s']:.3f}",
                    f"{c['iteration_s']:.3f}",
                    f"{100 * c['share']:.1f} %",
                    f"{c['pwa_options_s']:.3f}",
                    f"{c['pwa_initial_s']:.3f}",
                    f"{c['awp_reduction']:.2f}",
                    f"{c['pwa_reduction']:.2f}",
                    f"{c['both_reduction']:.2f}",
                ]
            else:
                row += [f"{c['awp_reduction']:.2f}"]
            print("| " + " | ".join(row) + " |")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
