"""Live equals simulation? ``pacs live --time-scale 1`` against ``pacs run --clock measured``.

Run:  .venv/bin/python benchmarks/live_vs_sim.py [--scenario building] [--seeds 1-10]
      [--modes sequential,awp,pwa,both,overlap] [--out results/live-vs-sim/building.jsonl]
      [--table]

For each seed and mode, the two run one after the other, each in a process of
its own, on the same seed (the same truth and measurements), as the two
commands run them (the scenario's planning defaults on the measured clock):
the measured-clock simulation (model §9: everything the robot waits for on the
clock) and the ideal robot live in real time, stopped once it has decided
(the drive to the destination plans nothing and would double the wall time).
Each run's summary is appended to ``--out`` as one line (``"kind"`` is
``"sim"`` or ``"live"``) as soon as it ends, so an interrupted campaign
resumes where it stopped (runs already there are skipped). ``--table``
prints, per mode, the mean ``t_decide`` of both, the paired difference
live − simulation with its 95 % confidence interval (Student's t), the same
as a share of the simulation's mean, and each mode's reduction of
``t_decide`` against sequential, simulated and live (for sequential, the
share of planning in its ``t_decide``: what parallel scheduling can hide).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from pacs.core.config import Clock
from pacs.core.live import LiveExecutor, SimulatedRobot
from pacs.core.sim import run_trial
from pacs.domains import load_scenario, make_domain, planning_defaults

MODES = ("sequential", "awp", "pwa", "both", "overlap")


def _seeds(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def one(kind: str, scenario: str, mode: str, seed: int) -> dict[str, Any]:
    """One run in this process: its summary, with ``kind`` and its wall time (s)."""
    s = load_scenario(scenario)
    domain = make_domain(s, planning_defaults(s).with_options(clock=Clock.MEASURED))
    t0 = time.perf_counter()
    if kind == "sim":
        trial = run_trial(domain, mode, seed)
    else:
        cancel = threading.Event()
        robot = SimulatedRobot(domain, np.random.default_rng(seed), 1.0)
        ex = LiveExecutor(domain, robot, mode, 1.0, cancel)

        def stop_once_decided() -> None:
            while not cancel.is_set():
                if not math.isnan(ex.trial.t_decide):
                    cancel.set()
                time.sleep(0.01)

        watcher = threading.Thread(target=stop_once_decided, daemon=True)
        watcher.start()
        trial = ex.run()
        cancel.set()
        trial.seed = seed
    rec = trial.summary()
    rec.update(kind=kind, wall=time.perf_counter() - t0, scenario=scenario)
    return rec


def _run(kind: str, scenario: str, mode: str, seed: int) -> dict[str, Any]:
    """:func:`one` in a fresh process (its own kernels' loading, heap and collector)."""
    cmd = [sys.executable, __file__, "--one", kind, mode, str(seed), "--scenario", scenario]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    rec: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return rec


def _read(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text("utf-8").splitlines() if line.strip()]


def campaign(args: argparse.Namespace) -> None:
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    done = {(r["kind"], r["mode"], r["seed"]) for r in _read(path)}
    todo = [(m, s) for s in _seeds(args.seeds) for m in args.modes.split(",")]
    print(f"{len(todo)} pairs of runs on {args.scenario}, into {path}", flush=True)
    for i, (mode, seed) in enumerate(todo, 1):
        for kind in ("sim", "live"):
            if (kind, mode, seed) in done:
                continue
            rec = _run(kind, args.scenario, mode, seed)
            with path.open("a", encoding="utf-8") as f:
                f.write(json.dumps(rec) + "\n")
            print(
                f"[{i}/{len(todo)}] {kind:4} {mode:10} seed {seed}: t_decide "
                f"{rec['t_decide']:.3f} s, waited {rec.get('scheduler_time', 0.0):.3f} s "
                f"({rec['wall']:.0f} s wall)",
                flush=True,
            )


def _pct(x: float) -> str:
    """``x`` (%) to one decimal, without a negative zero."""
    text = f"{x:.1f}"
    return "0.0" if text == "-0.0" else text


def _ci(xs: list[float]) -> float:
    """Half-width of the 95 % confidence interval of the mean (Student's t)."""
    if len(xs) < 2:
        return math.nan
    return float(stats.t.ppf(0.975, len(xs) - 1)) * statistics.stdev(xs) / math.sqrt(len(xs))


def table(path: Path) -> str:
    """The Markdown table of a campaign's records."""
    recs = _read(path)
    by = {(r["kind"], r["mode"], r["seed"]): r["t_decide"] for r in recs}
    share = {
        (r["kind"], r["seed"]): r["planning_time"] / r["t_decide"]
        for r in recs
        if r["mode"] == "sequential"
    }
    modes = [m for m in MODES if any(k[1] == m for k in by)]
    lines = [
        "| mode | pairs | simulation t_decide (s) | live t_decide (s) | live − simulation (s) "
        "| relative | reduction vs sequential: simulation / live |",
        "|---|---|---|---|---|---|---|",
    ]
    seq = {s: (by.get(("sim", "sequential", s)), by.get(("live", "sequential", s))) for *_, s in by}
    for m in modes:
        seeds = sorted(s for k, mm, s in by if k == "sim" and mm == m and ("live", m, s) in by)
        if not seeds:
            continue
        sim = [by[("sim", m, s)] for s in seeds]
        live = [by[("live", m, s)] for s in seeds]
        diff = [b - a for a, b in zip(sim, live, strict=True)]
        mean_sim = statistics.fmean(sim)
        red = "–"
        if m == "sequential":
            sh = [statistics.fmean(share[(k, s)] for s in seeds) for k in ("sim", "live")]
            red = f"planning share {_pct(100 * sh[0])} % / {_pct(100 * sh[1])} %"
        paired = [s for s in seeds if None not in seq.get(s, (None, None))]
        if m != "sequential" and paired:
            r_sim = statistics.fmean(
                100 * (seq[s][0] - by[("sim", m, s)]) / seq[s][0] for s in paired
            )
            r_live = statistics.fmean(
                100 * (seq[s][1] - by[("live", m, s)]) / seq[s][1] for s in paired
            )
            red = f"{_pct(r_sim)} % / {_pct(r_live)} %"
        lines.append(
            f"| {m} | {len(seeds)} | {mean_sim:.2f} | {statistics.fmean(live):.2f} | "
            f"{statistics.fmean(diff):+.2f} ± {_ci(diff):.2f} | "
            f"{'+' if statistics.fmean(diff) >= 0 else ''}"
            f"{_pct(100 * statistics.fmean(diff) / mean_sim)} % | {red} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--scenario", default="building")
    ap.add_argument("--seeds", default="1-10", help="a seed or a range, e.g. 1-10")
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--out", default=None, help="JSON lines (default results/live-vs-sim/NAME)")
    ap.add_argument("--table", action="store_true", help="print the table of --out and stop")
    ap.add_argument("--one", nargs=3, metavar=("KIND", "MODE", "SEED"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        kind, mode, seed = args.one
        print(json.dumps(one(kind, args.scenario, mode, int(seed))))
        return
    name = Path(args.scenario).stem
    args.out = args.out or f"results/live-vs-sim/{name}.jsonl"
    if args.table:
        print(table(Path(args.out)))
        return
    campaign(args)
    print(table(Path(args.out)))


if __name__ == "__main__":
    main()
