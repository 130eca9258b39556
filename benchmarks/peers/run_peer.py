"""A peer: pomdp_py's PO-UCT and POMCP against pacs's sequential planner.

Run (``pip install -e '.[peers]'``):

    nice -n 19 .venv/bin/python benchmarks/peers/run_peer.py [--budgets 100 1000 10000 100000]
        [--seeds 50] [--seeds-large 10] [--large 100000] [--tune-seeds 20]
        [--constants 10 30 100 300 1000] [--scenario miura-shirai] [--json peer.json]

The gate world is modelled in pomdp_py by :mod:`pomdp_gate` (its docstring lists
every modelling difference). For each budget (simulations per decision) and
algorithm the UCB1 exploration constant is first tuned on held-out seeds
``1001 … 1000+tune_seeds`` (the constant with the lowest mean execution time;
budgets of ``--large`` and above reuse the constant tuned at the largest
smaller budget). Then, on seeds ``1 … N`` (``N = --seeds``, or ``--seeds-large``
at budgets ≥ ``--large``), the peer and ``pacs run --mode sequential`` (estimators
``learned`` and ``optimistic``) run on the same draws (model §9). Reported:
mean execution time (travel + observation; pacs: ``t_arrive − planning_time``,
since sequential mode plans standing still), the paired difference
peer − pacs with its 95 % CI (Student's t), and CPU seconds per decision.

Prints a markdown table and writes every number as JSON. Bad input: one line
on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import time
from collections.abc import Sequence
from typing import Any, NoReturn

import numpy as np
from pomdp_gate import GateDomain, GateModel, PeerRun, load_scenario, run_peer, run_trial

from pacs.experiments.run import stat

ALGORITHMS = ("pouct", "pomcp")
ESTIMATORS = ("learned", "optimistic")
MAX_SEEDS = 10_000
MAX_BUDGET = 1_000_000
TUNE_BASE = 1001


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        print(f"run_peer.py: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def mean_ci(values: Sequence[float]) -> tuple[float, float]:
    """Mean and 95 % CI half-width (Student's t) of ``values``, as the experiments report."""
    st = stat(values)
    return st.mean, st.ci95


def peer(model: GateModel, alg: str, sims: int, c: float, seed: int) -> PeerRun:
    """One peer trial, with pomdp_py's progress prints (particle reinvigoration) swallowed."""
    with contextlib.redirect_stdout(io.StringIO()):
        return run_peer(model, alg, sims, c, seed)  # type: ignore[arg-type]


def pacs_runs(scenario: Any, seeds: list[int]) -> dict[str, dict[str, Any]]:
    """pacs's sequential mode per estimator: execution times and CPU s per decision."""
    out = {}
    for est in ESTIMATORS:
        dom = GateDomain(scenario.replace(planner={"improvement": est}))
        run_trial(dom, "sequential", 0)  # warm-up (compilation), not reported
        times, cpu, decisions = [], 0.0, 0
        for s in seeds:
            t0 = time.process_time()
            tr = run_trial(dom, "sequential", s)
            cpu += time.process_time() - t0
            times.append(tr.t_arrive - tr.planning_time)
            decisions += sum(1 for ev in tr.events if ev["event"] == "commit")
        out[est] = {"exec": times, "cpu_per_decision": cpu / max(decisions, 1)}
    return out


def tune(model: GateModel, alg: str, sims: int, constants: list[float], n: int) -> dict[str, Any]:
    """Mean execution time per exploration constant on held-out seeds; the best."""
    seeds = range(TUNE_BASE, TUNE_BASE + n)
    means = {
        c: float(np.mean([peer(model, alg, sims, c, s).time for s in seeds])) for c in constants
    }
    best = min(constants, key=lambda c: means[c])  # ties to the first
    return {"best": best, "means": {str(c): m for c, m in means.items()}}


def table(rows: list[dict[str, Any]], pacs: dict[int, dict[str, dict[str, Any]]]) -> str:
    head = (
        "| peer | sims/decision | c (tuned) | seeds | exec peer (s) | peer − pacs learned (s) | "
        "peer − pacs optimistic (s) | CPU s/decision peer | POMCP deprivations |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in rows:
        lines.append(
            f"| {r['algorithm']} | {r['sims']:,} | {r['c']:g} | {r['n']} | {r['exec']:.2f} | "
            f"{r['diff_learned']:+.2f} ± {r['ci_learned']:.2f} | "
            f"{r['diff_optimistic']:+.2f} ± {r['ci_optimistic']:.2f} | "
            f"{r['cpu_per_decision']:.4f} | {r['deprivations']} |"
        )
    lines.append("")
    lines.append("| pacs sequential | seeds | exec (s) | CPU s/decision |\n|---|---|---|---|")
    for n, by_est in sorted(pacs.items()):
        for est, p in by_est.items():
            lines.append(
                f"| {est} | {n} | {mean_ci(p['exec'])[0]:.2f} | {p['cpu_per_decision']:.4f} |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = _Parser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--budgets", type=int, nargs="+", default=[100, 1000, 10000, 100000])
    ap.add_argument("--seeds", type=int, default=50, help="reported seeds 1 … N")
    ap.add_argument("--seeds-large", type=int, default=10, help="reported seeds at large budgets")
    ap.add_argument("--large", type=int, default=100000, help="budgets from here are 'large'")
    ap.add_argument("--tune-seeds", type=int, default=20, help="held-out seeds 1001 …")
    ap.add_argument("--constants", type=float, nargs="+", default=[10, 30, 100, 300, 1000])
    ap.add_argument("--algorithms", nargs="+", choices=ALGORITHMS, default=list(ALGORITHMS))
    ap.add_argument("--scenario", default="miura-shirai", help="built-in name or TOML file")
    ap.add_argument("--json", default="peer.json", help="output file (JSON)")
    args = ap.parse_args(argv)
    for name in ("seeds", "seeds_large", "tune_seeds"):
        if not 1 <= getattr(args, name) <= MAX_SEEDS:
            ap.error(f"--{name.replace('_', '-')} must be in [1, {MAX_SEEDS}]")
    if any(not 1 <= b <= MAX_BUDGET for b in args.budgets):
        ap.error(f"--budgets must be in [1, {MAX_BUDGET}]")
    if any(not (0.0 < c < 1e9) for c in args.constants):  # also rejects NaN and inf
        ap.error("--constants must be positive and finite (s)")
    t_start = time.perf_counter()
    try:
        scenario = load_scenario(args.scenario)
        model = GateModel(GateDomain(scenario))
    except (ValueError, OSError) as exc:  # ScenarioError is a ValueError
        ap.error(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    budgets = sorted(set(args.budgets))
    rows: list[dict[str, Any]] = []
    pacs: dict[int, dict[str, dict[str, Any]]] = {}
    tuned: dict[str, dict[int, Any]] = {a: {} for a in args.algorithms}
    for sims in budgets:
        n = args.seeds_large if sims >= args.large else args.seeds
        seeds = list(range(1, n + 1))
        if n not in pacs:
            pacs[n] = pacs_runs(scenario, seeds)
        for alg in args.algorithms:
            smaller = [b for b in tuned[alg] if b < sims]
            if sims >= args.large and smaller:
                src = max(smaller)
                tuned[alg][sims] = {**tuned[alg][src], "from_budget": src}
            else:
                tuned[alg][sims] = tune(model, alg, sims, args.constants, args.tune_seeds)
            c = tuned[alg][sims]["best"]
            t0 = time.perf_counter()
            runs = [peer(model, alg, sims, c, s) for s in seeds]
            print(f"{alg} {sims}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)  # progress
            times = [r.time for r in runs]
            row: dict[str, Any] = {
                "algorithm": alg,
                "sims": sims,
                "c": c,
                "n": n,
                "exec": mean_ci(times)[0],
                "cpu_per_decision": sum(r.cpu for r in runs) / sum(r.decisions for r in runs),
                "deprivations": sum(r.deprivations for r in runs),
                "routes": [r.route for r in runs],
                "times": times,
                "observations": [[list(p) for p in r.observations] for r in runs],
                "seconds": time.perf_counter() - t0,
            }
            for est in ESTIMATORS:
                d = [a - b for a, b in zip(times, pacs[n][est]["exec"], strict=True)]
                row[f"diff_{est}"], row[f"ci_{est}"] = mean_ci(d)
            rows.append(row)
    total = time.perf_counter() - t_start
    print(table(rows, pacs))
    print(f"\n{len(rows)} rows, {total:.1f} s wall")
    out = {
        "scenario": args.scenario,
        "tuning": {"seeds": [TUNE_BASE, TUNE_BASE + args.tune_seeds - 1], "by": tuned},
        "pacs": {str(n): v for n, v in pacs.items()},
        "rows": rows,
        "seconds": total,
    }
    with open(args.json, "w", encoding="utf-8") as f:
        json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
