"""How long the robot waits for the scheduler's own work, after a step and after an observation.

Run:  .venv/bin/python benchmarks/scheduler_overhead.py [--scenario building] [--seeds 3]
      [--modes sequential,both,overlap] [--live]

Each trial runs on the measured clock (model §9: the agent's work between two
robot events is on the robot's clock, the robot standing), or with ``--live``
on the ideal robot in real time (``time_scale`` 1). From each trace:

* **after a step**: from the end of a planning step (initial computation or
  refinement iteration) to the robot's next command (the next step, the
  action's first move, the decision): pruning, the AWP decision and its
  counts, the action's predictions, building the next planner;
* **after an observation**: from the end of an observation to the next
  command: interpreting it, planning while acting's work still running (a
  step in flight is never waited for), the look-up of a prepared planner, the
  next decision or planner;

printed as median, min and max (ms) with their count, per mode and for all;
and planning while acting's work outside its planner steps (counts, the
knapsack, building planners) as a share of its steps' time, over the calls
that abandoned no step.
"""

from __future__ import annotations

import argparse
import statistics
from typing import Any

import pacs.core.sim as sim_module
import pacs.core.worker as live_module  # the live executor runs planning while acting there
from pacs.core.config import Clock, PlanningConfig
from pacs.core.live import run_live
from pacs.core.scheduler import PwaResult
from pacs.core.sim import run_trial
from pacs.domains import load_scenario, make_domain

#: (time used, its steps' time) of each call of planning while acting that kept every step.
PWA_CALLS: list[tuple[float, float]] = []


def _spy(plan_while_acting: Any) -> Any:
    def spied(*args: Any, **kwargs: Any) -> PwaResult:
        res: PwaResult = plan_while_acting(*args, **kwargs)
        if res.abandoned is None:
            PWA_CALLS.append((res.time_used, res.step_time))
        return res

    return spied


COMMANDS = ("plan", "move", "decide")


def gaps(events: list[dict[str, Any]]) -> dict[str, list[float]]:
    """The waits (s) after each planning step and each observation of a trace."""
    evs = [e for e in events if not (e["event"] == "plan" and e.get("case") == "pwa")]
    out: dict[str, list[float]] = {"after a step": [], "after an observation": []}
    for i, e in enumerate(evs):
        if e["event"] == "plan":
            kind = "after a step"
        elif e["event"] == "observe":
            kind = "after an observation"
        else:
            continue
        end = e["t"] + (e["duration"] or 0.0)
        nxt = next(
            (
                f
                for f in evs[i + 1 :]
                if f["event"] in COMMANDS and f["t"] >= end - 1e-9 and f["t"] > e["t"]
            ),
            None,
        )
        if nxt is not None:
            out[kind].append(nxt["t"] - end)
    return out


def _summary(xs: list[float]) -> str:
    if not xs:
        return "–"
    ms = [1e3 * x for x in xs]
    return f"{statistics.median(ms):.2f} ms ({min(ms):.2f}–{max(ms):.2f}, n = {len(ms)})"


def _row(waits: dict[str, list[float]]) -> str:
    return f"{_summary(waits['after a step'])} | {_summary(waits['after an observation'])}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--scenario", default="building")
    ap.add_argument("--seeds", type=int, default=3, help="seeds 1…N")
    ap.add_argument("--modes", default="sequential,both,overlap")
    ap.add_argument("--live", action="store_true", help="the ideal robot in real time instead")
    args = ap.parse_args()
    for module in (sim_module, live_module):
        module.plan_while_acting = _spy(module.plan_while_acting)  # type: ignore[attr-defined]
    scenario = load_scenario(args.scenario)
    planning = PlanningConfig(clock=Clock.MEASURED)
    every: dict[str, list[float]] = {"after a step": [], "after an observation": []}
    where = "live, time scale 1" if args.live else "simulation, measured clock"
    print(f"{args.scenario}: {args.seeds} seeds × {args.modes} ({where})", flush=True)
    print("| mode | after a step | after an observation |\n|---|---|---|")
    for mode in args.modes.split(","):
        per: dict[str, list[float]] = {"after a step": [], "after an observation": []}
        for seed in range(1, args.seeds + 1):
            domain = make_domain(scenario, planning)  # a domain of its own (model §9)
            if args.live:
                trial = run_live(domain, mode, seed, time_scale=1.0)
            else:
                trial = run_trial(domain, mode, seed)
            for k, xs in gaps(trial.events).items():
                per[k] += xs
                every[k] += xs
        print(f"| {mode} | {_row(per)} |")
    print(f"| all | {_row(every)} |")
    used = sum(u for u, _ in PWA_CALLS)
    steps = sum(t for _, t in PWA_CALLS)
    if steps > 0:
        print(
            f"planning while acting: {used - steps:.3f} s outside its steps, "
            f"{100 * (used - steps) / steps:.1f} % of their {steps:.3f} s ({len(PWA_CALLS)} calls)"
        )


if __name__ == "__main__":
    main()
