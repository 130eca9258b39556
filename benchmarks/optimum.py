"""How far from optimal: pacs's sequential planner against the exact optimum.

Run:  .venv/bin/python benchmarks/optimum.py [--p0 0.1 0.3 ...] [--seeds 100]
      [--base-seed 1] [--scenario miura-shirai] [--json optimum.json]

For each p0 and each improvement estimator, on the planning model of
``docs/model.md`` §2–4 (see :mod:`optimum_dp`):

- ``V*``: the exact optimal expected time to ``D`` from the start (s);
- ``C_fp*``: the expected cost of the plan ``pacs run --mode sequential``
  commits to at the start (after its stopping rule), and the exact expected cost
  of the whole policy sequential mode executes (replanning at every undecided
  outcome), both under the model;
- the first move's regret ``Q*(pacs's first action) − V*``;
- on seeds ``s … s+n−1`` (the draws of ``pacs run``, model §9): the execution
  time — travel plus observation time to ``D``, i.e. ``t_arrive`` minus the
  planning time (sequential mode plans standing still) — of pacs's sequential
  mode (from :func:`pacs.sim.run_trial`) and of the optimal policy on the same
  draws, with the mean paired difference (pacs − optimal) and its 95 % CI
  (Student's t); and, for reference, pacs's mean planning time (modelled
  clock), which the execution times leave out.

Prints a markdown table and writes every number as JSON. Bad input: one line
on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from typing import Any, NoReturn

from optimum_dp import (
    Action,
    Belief,
    GateDomain,
    Optimum,
    PacsSequentialPolicy,
    execute,
    load_scenario,
    policy_value,
    run_trial,
)

from pacs.experiments.run import stat

ESTIMATORS = ("learned", "optimistic", "exhaustive")
MAX_SEEDS = 100_000


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        print(f"optimum.py: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def mean_ci(values: Sequence[float]) -> tuple[float, float]:
    """Mean and 95 % CI half-width (Student's t) of ``values``, as the experiments report."""
    st = stat(values)
    return st.mean, st.ci95


def _name(a: Action) -> str:
    return "detour" if a.kind == "detour" else f"obs({a.target[0]:g},{a.target[1]:g})"


def evaluate(scenario_name: str, p0: float, seeds: list[int]) -> list[dict[str, Any]]:
    """One row per estimator at ``p0``."""
    base = load_scenario(scenario_name).with_p0(p0)
    root, prior = base.start, Belief(*base.prior())
    t0 = time.perf_counter()
    opt = Optimum(GateDomain(base))
    v_star = opt.value(root, prior)
    q_star = opt.q_values(root, prior)
    t_dp = time.perf_counter() - t0
    opt_exec = [execute(GateDomain(base), opt.action, s) for s in seeds]
    rows = []
    for est in ESTIMATORS:
        t1 = time.perf_counter()
        dom = GateDomain(base.replace(planner={"improvement": est}))
        pol = PacsSequentialPolicy(dom)
        first = pol.choice(root, prior)
        pv = policy_value(dom, pol, root, prior)
        q_first = next(c for a, c in q_star if a == first.action)
        trials = [run_trial(dom, "sequential", s) for s in seeds]
        pacs_t = [tr.t_arrive - tr.planning_time for tr in trials]
        replay = [execute(dom, pol, s).time for s in seeds]
        mismatch = max((abs(a - b) for a, b in zip(pacs_t, replay, strict=True)), default=0.0)
        if mismatch > 1e-6:
            raise AssertionError(f"policy replica differs from pacs run by {mismatch} s")
        diff = [a - b.time for a, b in zip(pacs_t, opt_exec, strict=True)]
        d_mean, d_ci = mean_ci(diff)
        rows.append(
            {
                "p0": p0,
                "estimator": est,
                "v_star": v_star,
                "plan_cost": first.plan_cost,
                "policy_cost": pv,
                "policy_gap_pct": 100.0 * (pv - v_star) / v_star,
                "first_action": _name(first.action),
                "optimal_action": _name(opt.action(root, prior)),
                "regret": q_first - v_star,
                "nodes_first_plan": first.nodes,
                "states_optimum": opt.states,
                "states_policy": len(pol.choices),
                "exec_pacs": mean_ci(pacs_t)[0],
                "exec_optimal": mean_ci([e.time for e in opt_exec])[0],
                "planning_pacs": mean_ci([tr.planning_time for tr in trials])[0],
                "diff_mean": d_mean,
                "diff_ci95": d_ci,
                "diff_min": min(diff, default=math.nan),
                "diff_max": max(diff, default=math.nan),
                "replica_max_abs_diff": mismatch,
                "seconds_optimum": t_dp,
                "seconds_estimator": time.perf_counter() - t1,
            }
        )
    return rows


def table(rows: list[dict[str, Any]], n: int) -> str:
    head = (
        "| p0 | estimator | V* (s) | C_fp* plan (s) | policy (s) | policy gap | "
        "first move pacs / optimal | regret (s) | "
        f"exec pacs (s) | exec optimal (s) | pacs − optimal, {n} seeds (s) | planning pacs (s) |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in rows:
        lines.append(
            f"| {r['p0']:g} | {r['estimator']} | {r['v_star']:.2f} | {r['plan_cost']:.2f} | "
            f"{r['policy_cost']:.2f} | {r['policy_gap_pct']:.2f} % | "
            f"{r['first_action']} / {r['optimal_action']} | {r['regret']:.2f} | "
            f"{r['exec_pacs']:.2f} | {r['exec_optimal']:.2f} | "
            f"{r['diff_mean']:+.2f} ± {r['diff_ci95']:.2f} | {r['planning_pacs']:.2f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = _Parser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--p0", type=float, nargs="+", default=[0.1, 0.3, 0.5, 0.7, 0.9])
    ap.add_argument("--seeds", type=int, default=100, help="trials per p0 (seeds s … s+n−1)")
    ap.add_argument("--base-seed", type=int, default=1)
    ap.add_argument("--scenario", default="miura-shirai", help="built-in name or TOML file")
    ap.add_argument("--json", default="optimum.json", help="output file (JSON)")
    args = ap.parse_args(argv)
    if not 1 <= args.seeds <= MAX_SEEDS:
        ap.error(f"--seeds must be in [1, {MAX_SEEDS}]")
    if not 0 <= args.base_seed <= 2**63 - MAX_SEEDS:
        ap.error("--base-seed must be a non-negative integer below 2**63 - 100000")
    if any(not (0.0 < p < 1.0) for p in args.p0):  # also rejects NaN
        ap.error("--p0 values must be in (0, 1)")
    seeds = list(range(args.base_seed, args.base_seed + args.seeds))
    t0 = time.perf_counter()
    rows: list[dict[str, Any]] = []
    try:
        for p0 in args.p0:
            rows.extend(evaluate(args.scenario, p0, seeds))
    except (ValueError, OSError) as exc:  # ScenarioError is a ValueError
        ap.error(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    total = time.perf_counter() - t0
    print(table(rows, len(seeds)))
    print(f"\n{len(rows)} rows, {len(seeds)} seeds from {args.base_seed}, {total:.1f} s")
    out = {"scenario": args.scenario, "seeds": seeds, "seconds": total, "rows": rows}
    with open(args.json, "w", encoding="utf-8") as f:
        json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
