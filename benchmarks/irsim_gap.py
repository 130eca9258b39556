"""The gap the dynamics open: the ideal robot against the IR-SIM robot, every mode.

Run (both worlds, 20 seeds; about 12 minutes on 2 cores, the two worlds in parallel):

    .venv/bin/python benchmarks/irsim_gap.py --scenario miura-shirai --time-scale 200 \\
        --seeds 20 --out results/irsim/miura-shirai.jsonl &
    .venv/bin/python benchmarks/irsim_gap.py --scenario building-small --time-scale 100 \\
        --seeds 20 --out results/irsim/building-small.jsonl
    .venv/bin/python benchmarks/irsim_gap.py --table results/irsim/*.jsonl

Per seed and mode it runs ``pacs live`` three times on the same draws (the same
seed: the same truth and measurements): the ideal robot, the IR-SIM robot
braking to rest after every planning step, and the IR-SIM robot with
``keep_moving`` (decisions from the stopping point). One JSON line per run;
``--table`` prints the markdown table of docs/robots.md from those lines:
means of ``t_decide`` and ``t_arrive`` (robot s) over the seeds on which no
robot's run failed, the paired gap to the ideal robot with its 95 %
confidence interval, the runs that collided, the largest stray.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path
from typing import Any

from pacs import MODES, load_scenario, make_domain
from pacs.core.live import run_live
from pacs.domains import warm_up
from pacs.robots.executor import run_irsim
from pacs.robots.irsim import IrSimConfig

ROBOTS = {"ideal": None, "irsim": IrSimConfig(), "irsim-keep": IrSimConfig(keep_moving=True)}


def one(name: str, robot: str, mode: str, seed: int, scale: float) -> dict[str, Any]:
    """One live run's row."""
    s = load_scenario(name)
    domain = make_domain(s)
    config = ROBOTS[robot]
    if config is None:
        tr = run_live(domain, mode, seed, scale)
    else:
        tr = run_irsim(domain, s, mode, seed, scale, config=config)
    sm = _nulls(tr.summary())
    rb = sm.get("robot", {})
    return {
        "scenario": name,
        "robot": robot,
        "mode": mode,
        "seed": seed,
        "time_scale": scale,
        "route": sm["route"],
        "t_decide": sm["t_decide"],
        "t_arrive": sm["t_arrive"],
        "planning_time": sm["planning_time"],
        "observations": len(sm["observations"]),
        "cancelled": bool(sm.get("cancelled", False)),
        "collision": rb.get("collision"),
        "max_stray": rb.get("max_stray"),
    }


def _nulls(doc: Any) -> Any:
    """``doc`` with its numbers that are not finite (a failed run's times) as ``None``."""
    if isinstance(doc, float) and not math.isfinite(doc):
        return None
    if isinstance(doc, dict):
        return {k: _nulls(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [_nulls(v) for v in doc]
    return doc


def measure(args: argparse.Namespace) -> None:
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    s = load_scenario(args.scenario)
    warm_up(s)
    for robot in ROBOTS:  # a throwaway run each: first-call costs out of the measurement
        one(args.scenario, robot, "both", 10_000, args.time_scale)
    with out.open("w", encoding="utf-8") as f:
        for seed in range(1, args.seeds + 1):
            for mode in MODES:
                for robot in ROBOTS:
                    row = one(args.scenario, robot, mode, seed, args.time_scale)
                    f.write(json.dumps(row, allow_nan=False) + "\n")
                    f.flush()
            print(f"{args.scenario}: seed {seed} done", file=sys.stderr, flush=True)


def _ci(xs: list[float]) -> float:
    """Half-width of the 95 % confidence interval of the mean (normal approximation)."""
    return 1.96 * statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else math.nan


def table(paths: list[str]) -> str:
    """The markdown table: per world, mode and robot, over the seeds every robot finished."""
    rows = [json.loads(line) for p in paths for line in Path(p).read_text("utf-8").splitlines()]
    lines = [
        "| world (time scale) | mode | robot | t_decide s | gap s (%) | t_arrive s | gap s (%) "
        "| collided | max stray cm |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in dict.fromkeys(r["scenario"] for r in rows):
        for mode in MODES:
            cell = [r for r in rows if r["scenario"] == name and r["mode"] == mode]
            failed = {r["seed"] for r in cell if r["cancelled"]}
            ok = [r for r in cell if r["seed"] not in failed]
            ideal = {r["seed"]: r for r in ok if r["robot"] == "ideal"}
            for robot in ROBOTS:
                mine = [r for r in cell if r["robot"] == robot]
                done = [r for r in ok if r["robot"] == robot]
                if not mine:
                    continue
                scale = mine[0]["time_scale"]
                hit = sum(r["collision"] is not None for r in mine)
                strays = [r["max_stray"] for r in mine if r["max_stray"] is not None]
                out = [f"`{name}` (×{scale:g})", mode, robot]
                for key in ("t_decide", "t_arrive"):
                    xs = [r[key] for r in done]
                    out.append(f"{statistics.fmean(xs):.2f}" if xs else "–")
                    if robot == "ideal":
                        out.append("")
                        continue
                    gap = [r[key] - ideal[r["seed"]][key] for r in done]
                    base = statistics.fmean(ideal[r["seed"]][key] for r in done)
                    m = statistics.fmean(gap)
                    out.append(f"{m:+.2f} ± {_ci(gap):.2f} ({100 * m / base:+.0f} %)")
                out.append(f"{hit}/{len(mine)}" if robot != "ideal" else "")
                out.append(f"{max(strays):.1e}" if strays else "")
                lines.append("| " + " | ".join(out) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="miura-shirai")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--time-scale", type=float, default=100.0)
    ap.add_argument("--out", default="results/irsim/run.jsonl")
    ap.add_argument("--table", nargs="+", metavar="JSONL", help="print the table of these runs")
    args = ap.parse_args()
    if args.table:
        print(table(args.table))
    else:
        measure(args)


if __name__ == "__main__":
    main()
