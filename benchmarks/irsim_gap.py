"""The gap the dynamics open: the ideal robot against the IR-SIM robot, every mode.

Run (both worlds, 20 seeds; about 3 and 11 minutes on 2 cores, one after the other):

    .venv/bin/python benchmarks/irsim_gap.py --scenario building-small --time-scale 100 \\
        --seeds 20 --robots ideal,irsim,irsim-keep --out results/irsim/building-small.jsonl
    .venv/bin/python benchmarks/irsim_gap.py --scenario miura-shirai --time-scale 200 \\
        --seeds 20 --robots ideal,irsim,irsim-keep --out results/irsim/miura-shirai.jsonl
    .venv/bin/python benchmarks/irsim_gap.py --table results/irsim/miura-shirai.jsonl \\
        results/irsim/building-small.jsonl

Per seed and mode it runs ``pacs live`` three times on the same draws (the same
seed: the same truth and measurements): the ideal robot, the IR-SIM robot
braking to rest after every planning step, and the IR-SIM robot with
``keep_moving`` (decisions from the stopping point); and the simulation of
the driving robot (``pacs run --robot dynamic``, docs/model.md §6.3: the
IR-SIM robot's limits, on the measured clock at the same time scale), which
is to predict the IR-SIM robot. One JSON line per run; ``--table`` prints the
markdown table of docs/robots.md from those lines: means of ``t_decide`` and
``t_arrive`` (robot s) over the seeds on which no robot's run failed, the
paired gap to the ideal robot with its 95 % confidence interval, the runs
that collided, the largest stray; ``--agreement`` the table of how well the
simulated driving robot predicts IR-SIM's (paired, per mode): the gaps of
``t_decide`` and ``t_arrive``, each mode's reduction against sequential under
both, and the route's time as charged against as driven.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path
from typing import Any

from pacs import MODES, load_scenario, make_domain, run_trial
from pacs.core.config import Clock
from pacs.core.legs import LegTime
from pacs.core.live import run_live
from pacs.domains import override, planning_defaults, warm_up
from pacs.robots.executor import run_irsim
from pacs.robots.irsim import IrSimConfig

ROBOTS = {
    "ideal": None,
    "irsim": IrSimConfig(),
    "irsim-keep": IrSimConfig(keep_moving=True),
    "dynamic": None,  # the simulation of the driving robot: pacs run --robot dynamic
    "dynamic-keep": None,  # ... with --keep-moving, to predict irsim-keep
}
#: Each simulated driving robot and the IR-SIM robot it is to predict.
PAIRS = (("dynamic", "irsim"), ("dynamic-keep", "irsim-keep"))


def one(name: str, robot: str, mode: str, seed: int, scale: float) -> dict[str, Any]:
    """One run's row (live, or the driving robot's simulation on the measured clock)."""
    s = load_scenario(name)
    config = ROBOTS[robot]
    if config is not None:  # the planner charges the robot that drives (model §6.4)
        plain = make_domain(s).body
        s = override(s, robot=config.dynamics(plain.speed, plain.dynamics))
    domain = make_domain(s)
    if robot.startswith("dynamic"):
        driving = override(s, robot="dynamic")
        domain = make_domain(driving)  # its planner charges the driving robot's legs
        measured = planning_defaults(driving).with_options(clock=Clock.MEASURED)
        keep = robot == "dynamic-keep"
        tr = run_trial(
            make_domain(driving, measured), mode, seed, time_scale=scale, keep_moving=keep
        )
    elif config is None:
        tr = run_live(domain, mode, seed, scale)
    else:
        tr = run_irsim(domain, s, mode, seed, scale, config=config)
    decide = next((e for e in tr.events if e["event"] == "decide"), None)
    charged = None
    if decide is not None and tr.route:  # what the planner charges for the route (s)
        legs = domain.route_legs(tuple(decide["position"]), tr.route)
        # as the planner charges it (model §6.4): T(d) per leg, d/v for the paper's robot
        charged = LegTime.of(domain.body.speed, domain.body.dynamics).route(
            *(length for _, length in legs)
        )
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
        "route_charged": charged,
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
    robots = args.robots.split(",")
    for robot in robots:  # a throwaway run each: first-call costs out of the measurement
        one(args.scenario, robot, "both", 10_000, args.time_scale)
    with out.open("w", encoding="utf-8") as f:
        for seed in range(1, args.seeds + 1):
            for mode in MODES:
                for robot in robots:
                    row = one(args.scenario, robot, mode, seed, args.time_scale)
                    f.write(json.dumps(row, allow_nan=False) + "\n")
                    f.flush()
            print(f"{args.scenario}: seed {seed} done", file=sys.stderr, flush=True)


def _ci(xs: list[float]) -> float:
    """Half-width of the 95 % confidence interval of the mean (normal approximation)."""
    return 1.96 * statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else math.nan


def _rows(paths: list[str]) -> list[dict[str, Any]]:
    """The runs written to ``paths`` (one JSON object a line)."""
    return [json.loads(line) for p in paths for line in Path(p).read_text("utf-8").splitlines()]


def table(paths: list[str]) -> str:
    """The markdown table: per world, mode and robot, over the seeds every robot finished."""
    rows = _rows(paths)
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
                    paired = [r for r in done if r["seed"] in ideal]
                    if not paired:  # no ideal run of these seeds to pair with
                        out.append("–")
                        continue
                    gap = [r[key] - ideal[r["seed"]][key] for r in paired]
                    base = statistics.fmean(ideal[r["seed"]][key] for r in paired)
                    m = statistics.fmean(gap)
                    out.append(f"{m:+.2f} ± {_ci(gap):.2f} ({100 * m / base:+.0f} %)")
                out.append(f"{hit}/{len(mine)}" if robot != "ideal" else "")
                out.append(f"{max(strays):.1e}" if strays else "")
                lines.append("| " + " | ".join(out) + " |")
    return "\n".join(lines)


def _paired(rows: list[dict[str, Any]], key: str, a: str, b: str) -> list[tuple[float, float]]:
    """``(a's, b's)`` values of ``key`` on the seeds both finished."""
    by = {(r["robot"], r["seed"]): r for r in rows if not r["cancelled"] and r[key] is not None}
    seeds = sorted({s for (rb, s) in by if rb == a} & {s for (rb, s) in by if rb == b})
    return [(by[a, s][key], by[b, s][key]) for s in seeds]


def agreement(paths: list[str]) -> str:
    """How well the simulated driving robot predicts the IR-SIM robot (per world and mode).

    Columns: the seeds paired, the mean gap of ``t_decide`` and ``t_arrive``
    (simulation − IR-SIM, % of IR-SIM's mean), each mode's reduction of ``t_decide``
    against sequential under both robots (mean of the paired per-seed reductions),
    and the decided route's time charged by the planner against IR-SIM's driven
    time (``t_arrive − t_decide``).
    """
    rows = _rows(paths)
    lines = [
        "| world (time scale) | mode | robots | seeds | t_decide gap | t_arrive gap | "
        "reduction (simulated) | reduction (IR-SIM) | route charged / driven |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in dict.fromkeys(r["scenario"] for r in rows):
        world = [r for r in rows if r["scenario"] == name]
        seq = {
            (r["robot"], r["seed"]): r["t_decide"]
            for r in world
            if r["mode"] == "sequential" and not r["cancelled"]
        }
        for sim, real in PAIRS:
            for mode in MODES:
                cell = [r for r in world if r["mode"] == mode]
                if not any(r["robot"] == sim for r in cell):
                    continue
                lines.append(_agreement_row(name, mode, cell, seq, sim, real))
    return "\n".join(lines)


def _agreement_row(
    name: str,
    mode: str,
    cell: list[dict[str, Any]],
    seq: dict[tuple[str, int], float],
    sim: str,
    real: str,
) -> str:
    """One row of :func:`agreement`: simulated robot ``sim`` against IR-SIM's ``real``."""
    out = [f"`{name}` (×{cell[0]['time_scale']:g})", mode, f"{sim} / {real}"]
    dec = _paired(cell, "t_decide", sim, real)
    arr = _paired(cell, "t_arrive", sim, real)
    out.append(str(len(dec)))
    for pairs in (dec, arr):
        gap = statistics.fmean(a - b for a, b in pairs) if pairs else math.nan
        base = statistics.fmean(b for _, b in pairs) if pairs else math.nan
        out.append(f"{100 * gap / base:+.1f} %")
    for robot in (sim, real):
        red = [
            1 - r["t_decide"] / seq[robot, r["seed"]]
            for r in cell
            if r["robot"] == robot and not r["cancelled"] and (robot, r["seed"]) in seq
        ]
        out.append(f"{100 * statistics.fmean(red):+.1f} %" if red else "–")
    drive = [
        (r["route_charged"], r["t_arrive"] - r["t_decide"])
        for r in cell
        if r["robot"] == real and not r["cancelled"] and r["route_charged"] is not None
    ]
    if drive:
        charged = statistics.fmean(c for c, _ in drive)
        out.append(f"{charged / statistics.fmean(d for _, d in drive):.3f}")
    else:
        out.append("–")
    return "| " + " | ".join(out) + " |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="miura-shirai")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--time-scale", type=float, default=100.0)
    ap.add_argument("--out", default="results/irsim/run.jsonl")
    ap.add_argument(
        "--robots", default=",".join(ROBOTS), help="comma-separated, of " + ", ".join(ROBOTS)
    )
    ap.add_argument("--table", nargs="+", metavar="JSONL", help="print the table of these runs")
    ap.add_argument(
        "--agreement", nargs="+", metavar="JSONL", help="print how dynamic predicts IR-SIM"
    )
    args = ap.parse_args()
    if args.agreement:
        print(agreement(args.agreement))
    elif args.table:
        print(table(args.table))
    else:
        measure(args)


if __name__ == "__main__":
    main()
