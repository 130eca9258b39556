"""Regenerate the README's numbers from the commands that produce them.

Run:  .venv/bin/python scripts/readme_tables.py [NAME ...] [--check] [--list] [--out DIR]

Every block of ``README.md`` and ``docs/results.md`` between a line
``<!-- table:NAME -->`` and a line ``<!-- /table:NAME -->`` is the output of the
generator ``NAME`` below, which runs the same code as the command the page
names (``pacs table1``, ``pacs sweep``, ``pacs run --compare``, the
benchmarks), so neither page can drift from what the commands print. Without
names, every block is regenerated (about a minute on two cores: the Table 1
campaigns and a sweep); ``--check`` writes nothing and exits 1 if a block
differs. Experiments run in a fresh temporary directory unless ``--out`` keeps
them (then reruns resume what is there).

A block whose generator needs an optional extra that is not installed (the
``peer`` block: ``pomdp_py``, the ``peers`` extra) is skipped, and said so;
every other block is still regenerated or checked, and the script prints which.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import io
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

from pacs import load_scenario
from pacs.cli import main as pacs_main
from pacs.core.sim import PAPER_MODES, run_trial
from pacs.experiments.run import stat
from pacs.gate.domain import GateDomain

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
#: The pages whose blocks are generated: the README's headline, and the results.
PAGES = (README, ROOT / "docs" / "results.md")
#: Committed results of runs on the measured clock (or too long to rerun here); each
#: folder is an experiment directory or a file with the command that wrote it.
RESULTS = ROOT / "results"
MARKER = re.compile(r"^<!-- (/?)table:([a-z0-9-]+) -->$")


class MarkerError(ValueError):
    """The README's marker lines are not well formed."""


def blocks(text: str) -> dict[str, tuple[int, int]]:
    """Block name → (index of its opening line, index of its closing line).

    Raises:
        MarkerError: a block opened twice, nested, closed without being opened
            or never closed.
    """
    found: dict[str, tuple[int, int]] = {}
    open_name: str | None = None
    start = 0
    for i, line in enumerate(text.splitlines()):
        m = MARKER.match(line.strip())
        if m is None:
            if line.lstrip().startswith("<!--") and "table:" in line:
                raise MarkerError(f"line {i + 1}: malformed marker {line.strip()!r}")
            continue
        closing, name = m.group(1) == "/", m.group(2)
        if not closing:
            if open_name is not None:
                raise MarkerError(f"line {i + 1}: table:{name} opened inside table:{open_name}")
            if name in found:
                raise MarkerError(f"line {i + 1}: table:{name} appears twice")
            open_name, start = name, i
        else:
            if open_name != name:
                raise MarkerError(f"line {i + 1}: /table:{name} closes nothing open")
            found[name] = (start, i)
            open_name = None
    if open_name is not None:
        raise MarkerError(f"table:{open_name} is never closed")
    return found


def block_text(text: str, name: str) -> str:
    """The current content of block ``name`` (without its marker lines)."""
    a, b = blocks(text)[name]
    lines = text.splitlines()
    return "\n".join(lines[a + 1 : b]) + "\n"


def replace_block(text: str, name: str, body: str) -> str:
    """``text`` with block ``name``'s content replaced by ``body``."""
    a, b = blocks(text)[name]
    lines = text.splitlines()
    new = [*lines[: a + 1], *body.rstrip("\n").splitlines(), *lines[b:]]
    return "\n".join(new) + ("\n" if text.endswith("\n") else "")


# -- running the commands ----------------------------------------------------------------


@dataclass
class Context:
    """Where experiments are written, and results shared between generators."""

    out: Path
    cache: dict[str, Any] = field(default_factory=dict)


def pacs(*argv: str) -> str:
    """Run ``pacs ARGV`` in-process (the command's own code); its standard output."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = pacs_main(list(argv))
    if code != 0:
        raise SystemExit(f"pacs {' '.join(argv)} exited with status {code}")
    return buf.getvalue()


def _benchmark(name: str) -> ModuleType:
    return _benchmark_at(name)


def _benchmark_at(path: str) -> ModuleType:
    """The module ``benchmarks/PATH.py``, its folder importable as when run as a script."""
    name = path.replace("/", "_")
    file = ROOT / "benchmarks" / f"{path}.py"
    if str(file.parent) not in sys.path:
        sys.path.insert(0, str(file.parent))
    spec = importlib.util.spec_from_file_location(name, file)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _experiment(ctx: Context, key: str, *argv: str) -> Path:
    """``pacs table1|sweep ARGV --out DIR`` once per run of this script; the directory."""
    if key not in ctx.cache:
        out = ctx.out / key
        pacs(*argv, "--out", str(out))
        ctx.cache[key] = out
    path: Path = ctx.cache[key]
    return path


def _md_rows(md: str) -> list[list[str]]:
    """Cells of a markdown table's body rows."""
    rows = [line.strip().strip("|").split("|") for line in md.splitlines()[2:] if line.strip()]
    return [[c.strip() for c in r] for r in rows]


def _md_named(md: str) -> list[dict[str, str]]:
    """Body rows of a markdown table, by column header (columns may be added)."""
    head = [c.strip() for c in md.splitlines()[0].strip().strip("|").split("|")]
    return [dict(zip(head, r, strict=True)) for r in _md_rows(md)]


def _num(cell: str) -> float:
    return float(cell.split("±")[0].strip().rstrip("%").replace(" ", ""))


def _sci(x: float) -> str:
    """``9.3·10⁻³``."""
    mantissa, exp = f"{x:.1e}".split("e")
    mantissa = mantissa.removesuffix(".0")
    sup = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
    return f"{mantissa}·10{str(int(exp)).translate(sup)}"


def _span(values: list[float], digits: int = 0) -> str:
    """``lo–hi`` (or one value) with ``digits`` decimals."""
    lo, hi = f"{min(values):.{digits}f}", f"{max(values):.{digits}f}"
    return lo if lo == hi else f"{lo}–{hi}"


# -- generators (one per README block) ---------------------------------------------------


def table1(ctx: Context, improvement: str | None) -> str:
    extra = ("--improvement", improvement) if improvement else ()
    out = _experiment(ctx, f"table1-{improvement or 'default'}", "table1", *extra)
    return (out / "table.md").read_text("utf-8")


def table1_learned(ctx: Context) -> str:
    """``pacs table1`` (the default learned estimator)."""
    return table1(ctx, None)


def table1_dynamic(ctx: Context) -> str:
    """``pacs table1 --robot dynamic`` (the driving robot of model §6.3)."""
    out = _experiment(ctx, "table1-dynamic", "table1", "--robot", "dynamic")
    return (out / "table.md").read_text("utf-8")


def table1_dynamic_keep(ctx: Context) -> str:
    """``pacs table1 --robot dynamic --keep-moving`` (not braked between iterations, §6.3)."""
    out = _experiment(ctx, "table1-dynamic-keep", "table1", "--robot", "dynamic", "--keep-moving")
    return (out / "table.md").read_text("utf-8")


def table1_optimistic(ctx: Context) -> str:
    """``pacs table1 --improvement optimistic``."""
    return table1(ctx, "optimistic")


def table1_exhaustive(ctx: Context) -> str:
    """``pacs table1 --improvement exhaustive``."""
    return table1(ctx, "exhaustive")


def learned_summary(ctx: Context) -> str:
    """How much planning the default (learned) Table 1 has to hide."""
    rows = _md_named(table1(ctx, None))
    tau = load_scenario().planner.node_time
    planning = [_num(r["sequential planning (s)"]) for r in rows]
    share = [_num(r["planning share"]) for r in rows]
    decide = [_num(r["sequential t_decide (s)"]) for r in rows]
    return (
        f"Little refinement is left: a sequential trial plans {_span(planning, 1)} s in "
        f"all at τ = {_sci(tau)} s/node, {_span(share, 1)} % of a {_span(decide)} s decision.\n"
    )


def table1_summary(ctx: Context) -> str:
    """The ranges the prose quotes from the optimistic and exhaustive Table 1."""
    rows = {e: _md_named(table1(ctx, e)) for e in ("optimistic", "exhaustive")}
    opt = rows["optimistic"]
    awp = [_num(r["by AWP (%)"]) for r in opt]
    pwa = [_num(r["by PWA (%)"]) for r in opt]
    pwa_max = [_num(r["PWA max (%)"]) for r in opt + rows["exhaustive"]]
    paper_pwa = [_num(r["paper PWA"]) for r in opt]
    paper_max = [_num(r["paper PWA max"]) for r in opt]
    share = [_num(r["planning share"]) for r in opt]
    planning = [_num(r["sequential planning (s)"]) for r in opt]
    peak = opt[awp.index(max(awp))]
    return (
        f"With the optimistic estimator the planner plans {_span(planning, 1)} s per "
        f"sequential trial ({_span(share)} % of the decision time, the order the paper's "
        f"planner must have had), and the gains have the paper's shape: AWP "
        f"{_span(awp, 1)} %, peaking at p0 = {peak['p0']} ({_num(peak['by AWP (%)']):.1f} %); PWA "
        f"{_span(pwa, 2)} % on average, its best single trial at most {max(pwa_max):.2f} % "
        f"with either estimator (the paper: {_span(paper_pwa, 2)} %, maxima "
        f"{_span(paper_max, 2)} %).\n"
    )


def breakdown(ctx: Context) -> str:
    """``python benchmarks/planning_breakdown.py`` (100 trials)."""
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "planning_breakdown.py")],
        capture_output=True,
        text=True,
        check=True,
    )
    return proc.stdout


def table_lines(text: str) -> str:
    """The Markdown table rows of a command's output (lines starting with ``|``)."""
    return "".join(line + "\n" for line in text.splitlines() if line.startswith("|"))


def optimum(ctx: Context) -> str:
    """``python benchmarks/optimum.py`` (100 seeds): the sequential planner against the optimum."""
    with tempfile.TemporaryDirectory(prefix="pacs-optimum-") as tmp:
        proc = subprocess.run(
            [
                sys.executable,
                str(ROOT / "benchmarks" / "optimum.py"),
                "--json",
                str(Path(tmp) / "optimum.json"),
            ],
            capture_output=True,
            text=True,
            check=True,
        )
    return table_lines(proc.stdout)


def peer(ctx: Context) -> str:
    """The pomdp_py peer's table, from ``benchmarks/peers/peer.json`` (``run_peer.py``, ~15 min)."""
    run_peer = _benchmark_at("peers/run_peer")
    doc = json.loads((ROOT / "benchmarks" / "peers" / "peer.json").read_text("utf-8"))
    pacs_rows = {int(n): by_est for n, by_est in doc["pacs"].items()}
    return str(run_peer.table(doc["rows"], pacs_rows)) + "\n"


SWEEP_SHOWN = ("1e-05", "0.0005", "0.002", "0.01", "0.03")


def sweep(ctx: Context) -> str:
    """``pacs sweep``: every p0 at τ = 1e-2 and 3e-2, p0 = 0.5 at the other τ shown."""
    md = (_experiment(ctx, "sweep", "sweep") / "sweep.md").read_text("utf-8").splitlines()
    keep = md[:2]
    for line in md[2:]:
        tau, p0 = (c.strip() for c in line.strip("|").split("|")[:2])
        if tau in ("0.01", "0.03") or (p0 == "0.5" and tau in SWEEP_SHOWN):
            keep.append(line)
    return "\n".join(keep) + "\n"


def sweep_summary(ctx: Context) -> str:
    """What the sweep says about τ = 2e-3 and 1e-2."""
    md = (_experiment(ctx, "sweep", "sweep") / "sweep.md").read_text("utf-8")
    rows = _md_rows(md)

    def at(tau: str) -> list[list[str]]:
        return [r for r in rows if r[0] == tau]

    fast = [_num(r[8]) for r in rows if float(r[0]) <= 1e-4]
    mid = [_num(r[8]) for r in at("0.002")]
    slow = at("0.01")
    by_p0 = ", ".join(f"{_num(r[8]):.1f} % at p0 = {r[1]}" for r in slow)
    share = [_num(r[4]) for r in slow]
    return (
        f"`both` gains at most {max(fast):.2f} % for τ ≤ 10⁻⁴ s/node, {_span(mid, 1)} % at "
        f"2·10⁻³, and at 10⁻² s/node (20× the default) {by_p0}, where planning is "
        f"{_span(share)} % of the sequential decision time.\n"
    )


RUNS = [
    (0.4, 1, "learned"),
    (0.4, 1, "optimistic"),
    (0.4, 2, "optimistic"),
    (0.7, 1, "learned"),
    (0.7, 2, "optimistic"),
]


def runs(ctx: Context) -> str:
    """``pacs run --compare --json --p0 P --seed N --improvement E`` for a few cases."""
    lines = [
        "| p0 | seed | W (cm) | estimator | sequential | awp | pwa | both |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for p0, seed, est in RUNS:
        doc = json.loads(pacs("run", "--compare", "--json", "--p0", f"{p0}", "--seed", f"{seed}",
                         "--improvement", est))  # fmt: skip
        trials = {t["mode"]: t for t in doc["trials"]}
        seq = trials["sequential"]
        cells = [
            f"{trials[m]['t_decide']:.2f} ({trials[m]['reduction_decide']:.1f} %)"
            for m in ("awp", "pwa", "both")
        ]
        lines.append(
            f"| {p0} | {seed} | {seq['width']:.1f} | {est} | {seq['t_decide']:.2f} | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(lines) + "\n"


#: τ grid (s/node) on which Case 2a's first appearance is looked for.
CASE2A_GRID = [round(k * 1e-4, 10) for k in range(1, 101)]


def case2a(ctx: Context) -> str:
    """Smallest τ (grid step 1e-4) where Case 2a appears, p0 = 0.4, seeds 1–20, awp."""
    s = load_scenario().with_p0(0.4)
    v = s.robot.max_speed
    first = None
    slowest_at_1e2 = math.inf
    for tau in CASE2A_GRID:
        d = GateDomain(s.replace(planner={"node_time": tau}))
        for seed in range(1, 21):
            trial = run_trial(d, "awp", seed)
            if trial.cases["2a"] == 0:
                continue
            first = tau if first is None else first
            if tau == 1e-2:
                plans = {e["t"]: e for e in trial.events if e["event"] == "plan"}
                for mv in (e for e in trial.events if e["event"] == "move" and e.get("planning")):
                    if plans[mv["t"]]["case"] == "2a":
                        slowest_at_1e2 = min(slowest_at_1e2, mv["speed"] / v)
    speeds = {}
    for est in ("learned", "optimistic"):
        speeds[est] = next(
            (
                k
                for k in (1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
                if _has_2a(s.replace(robot={"max_speed": k * v}, planner={"improvement": est}))
            ),
            None,
        )
    appear = [f"with `{e}` from {k:g}× v" for e, k in speeds.items() if k is not None]
    never = [f"`{e}`" for e, k in speeds.items() if k is None]
    faster = (
        "With the default τ and a faster robot (1.5–4× v in steps of 0.5), Case 2a appears "
        + (" and ".join(appear) or "with neither estimator")
        + (f" (never with {' or '.join(never)})" if never and appear else "")
        + ".\n"
    )
    if first is None:
        return f"Case 2a does not appear for τ ≤ 10⁻² s/node over seeds 1–20 at p0 = 0.4. {faster}"
    return (
        f"Over seeds 1–20 at p0 = 0.4 (τ on a grid of step 10⁻⁴) Case 2a first appears at "
        f"τ = {_sci(first)} s/node, and at τ = 10⁻² the robot moves at "
        f"{100 * slowest_at_1e2:.1f} % of v to stay in the consistent space — the paper "
        f'reports "about 92 %". {faster}'
    )


def _has_2a(s: Any) -> bool:
    d = GateDomain(s)
    return any(run_trial(d, "awp", seed).cases["2a"] for seed in range(1, 21))


def estimators(ctx: Context) -> str:
    """``benchmarks/bench_planner.py``'s comparison of the estimators (3 iterations)."""
    rows = _estimator_rows(ctx)
    lines = [
        "| scenario | p0 | estimator | best cost (s) | nodes (step 0 + 3 it.) | FSS size "
        "| nearest FSS point (cm) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scenario']} | {r['p0']} | {r['improvement']} | {r['best_cost']:.4f} "
            f"| {r['nodes']:,} | {r['fss']} | {r['fss_nearest_cm']} |".replace(",", " ")
        )
    return "\n".join(lines) + "\n"


def _estimator_rows(ctx: Context) -> list[dict[str, Any]]:
    if "estimators" not in ctx.cache:
        compare = _benchmark("bench_planner").compare
        ctx.cache["estimators"] = [
            compare(sc, p0, est)
            for sc in ("miura-shirai", "miura-shirai-fine")
            for p0 in (0.1, 0.5, 0.9)
            for est in ("exhaustive", "optimistic", "learned")
        ]
    rows: list[dict[str, Any]] = ctx.cache["estimators"]
    return rows


def estimators_summary(ctx: Context) -> str:
    """The ratios the prose quotes from the estimator comparison."""
    rows = _estimator_rows(ctx)
    by = {(r["scenario"], r["p0"], r["improvement"]): r for r in rows}
    ratios, costs, near_l, near_e, fss_e = [], [], [], [], set()
    for (sc, p0, est), r in by.items():
        if est == "learned":
            o = by[(sc, p0, "optimistic")]
            ratios.append(o["nodes"] / r["nodes"])
            costs.append(100 * (r["best_cost"] - o["best_cost"]) / o["best_cost"])
            near_l.append(r["fss_nearest_cm"])
        if est == "exhaustive":
            near_e.append(r["fss_nearest_cm"])
            fss_e.add(r["fss"])
    sizes = " or ".join(str(n) for n in sorted(fss_e))
    return (
        f"`learned` searches {_span(ratios)}× fewer nodes than `optimistic` for plans "
        f"within {_span(costs, 1)} % of the cost, and its FSS is compact and far from the "
        f"robot (nearest point {_span(near_l)} cm away): the scheduler can move while "
        f"planning. `exhaustive` keeps the whole FSS ({sizes} points, the nearest "
        f"{_span(near_e)} cm away).\n"
    )


# -- the doors world's showcase (committed results: see results/README.md) -----------


def _stored(name: str, command: str, *argv: str) -> str:
    """``pacs COMMAND ARGV`` on a copy of the committed experiment ``results/NAME``.

    Every trial is there, so the command runs none: it summarises the records
    and prints its table, which is returned (the last line, the run's wall
    time, is left out).
    """
    modes = json.loads((RESULTS / name / "config.json").read_text()).get("modes", PAPER_MODES)
    with tempfile.TemporaryDirectory(prefix="pacs-results-") as tmp:
        copy = Path(tmp) / name
        shutil.copytree(RESULTS / name, copy)
        # the modes it ran (the paper's four when config.json names none), as given then
        text = pacs(command, *argv, "--modes", ",".join(modes), "--out", str(copy))
    return table_lines(text)


def doors_measured(ctx: Context) -> str:
    """``pacs table1 --scenario building --clock measured --trials 30 --p0 0.3,0.5,0.7``."""
    return _stored(
        "building-table1-measured", "table1", "--scenario", "building", "--clock", "measured",
        "--trials", "30", "--p0", DOORS_P0,
    )  # fmt: skip


def doors_overlap_measured(ctx: Context) -> str:
    """``pacs table1 --scenario building --clock measured --trials 10`` with every mode."""
    return _stored(
        "building-table1-overlap-measured", "table1", "--scenario", "building", "--clock",
        "measured", "--trials", "10", "--p0", DOORS_P0,
    )  # fmt: skip


def doors_overlap_modelled(ctx: Context) -> str:
    """``pacs table1 --scenario building --trials 30 --modes sequential,both,overlap``."""
    return _stored(
        "building-table1-overlap-modelled", "table1", "--scenario", "building", "--trials",
        "30", "--p0", DOORS_P0,
    )  # fmt: skip


def doors_modelled(ctx: Context) -> str:
    """``pacs table1 --scenario building --trials 30 --p0 0.3,0.5,0.7`` (modelled)."""
    return _stored(
        "building-table1-modelled", "table1", "--scenario", "building", "--trials", "30",
        "--p0", DOORS_P0,
    )  # fmt: skip


def doors_overlap_prune_measured(ctx: Context) -> str:
    """``pacs table1 --scenario building --clock measured --trials 30 --prune-by-bound``."""
    return _stored(
        "building-table1-overlap-prune-measured", "table1", "--scenario", "building",
        "--clock", "measured", "--trials", "30", "--p0", DOORS_P0, "--prune-by-bound",
    )  # fmt: skip


def doors_overlap_prune_modelled(ctx: Context) -> str:
    """``pacs table1 --scenario building --trials 30 --prune-by-bound`` (modelled clock)."""
    return _stored(
        "building-table1-overlap-prune-modelled", "table1", "--scenario", "building",
        "--trials", "30", "--p0", DOORS_P0, "--prune-by-bound",
    )  # fmt: skip


def doors_breakdown_prune(ctx: Context) -> str:
    """``planning_breakdown.py --scenario building --seconds --prune-by-bound`` (results/)."""
    return _stored_text("building-breakdown-prune.md")


def doors_breakdown_noprune(ctx: Context) -> str:
    """``planning_breakdown.py --scenario building --seconds --trials 10`` (results/)."""
    return _stored_text("building-breakdown-noprune.md")


def doors_sweep_overlap(ctx: Context) -> str:
    """``pacs sweep --scenario building --prune-by-bound`` with ``overlap``, three speeds."""
    return _speed_sweep("building-sweep-overlap", DOORS_OVERLAP_NODE_TIMES, "--prune-by-bound")


def _records(name: str) -> dict[tuple[float, int], dict[str, dict[str, Any]]]:
    """The committed records of ``results/NAME``: (p0, seed) → mode → record."""
    by: dict[tuple[float, int], dict[str, dict[str, Any]]] = {}
    for line in (RESULTS / name / "trials.jsonl").read_text("utf-8").splitlines():
        rec = json.loads(line)
        by.setdefault((rec["p0"], rec["seed"]), {})[rec["mode"]] = rec
    return by


def doors_overlap_vs_both(ctx: Context) -> str:
    """``overlap`` with bound pruning against the paper's ``both`` as it was, trial by trial.

    The same seeds (the same draws) in two committed measured runs: ``both``
    without bound pruning (``building-table1-overlap-measured``) and ``overlap``
    with it (``building-table1-overlap-prune-measured``).
    """
    old = _records("building-table1-overlap-measured")
    new = _records("building-table1-overlap-prune-measured")
    out = [
        "| p0 | trials | `both` t_decide (s) | `overlap` + pruning t_decide (s) "
        "| reduction (%) | least reduction (%) |",
        "|---|---|---|---|---|---|",
    ]
    for p0 in sorted({p for p, _ in new}):
        seeds = sorted(s for p, s in new if p == p0 and (p, s) in old)
        both = [old[(p0, s)]["both"]["t_decide"] for s in seeds]
        ours = [new[(p0, s)]["overlap"]["t_decide"] for s in seeds]
        red = stat([100 * (b - o) / b for b, o in zip(both, ours, strict=True)])
        least = min(100 * (b - o) / b for b, o in zip(both, ours, strict=True))
        out.append(
            f"| {p0:g} | {len(seeds)} | {sum(both) / len(both):.2f} | {sum(ours) / len(ours):.2f} "
            f"| {red.mean:.2f} ± {red.ci95:.2f} | {least:.2f} |"
        )
    return "\n".join(out) + "\n"


def headline(ctx: Context) -> str:
    """The README's headline: planning share, ``both`` and ``overlap``, in both worlds."""
    rows = [
        ("gate world (`miura-shirai`), the paper's computer", _md_named(table1(ctx, None))),
        (
            "`building`, this computer, `--prune-by-bound`",
            _md_named(doors_overlap_prune_measured(ctx)),
        ),
        (
            "`building`, the paper's computer, `--prune-by-bound`",
            _md_named(doors_overlap_prune_modelled(ctx)),
        ),
    ]
    out = [
        "| world, planning speed | p0 | sequential: planning share | paper's method (`both`) "
        "| ours (`overlap`) |",
        "|---|---|---|---|---|",
    ]
    for label, table in rows:
        for r in table:
            if r["p0"] not in ("0.3", "0.5", "0.7"):
                continue
            out.append(
                f"| {label} | {r['p0']} | {r['planning share']} | {r['both (%)']} % "
                f"| {r['by overlap (%)']} % |"
            )
    return "\n".join(out) + "\n"


def live_vs_sim(ctx: Context) -> str:
    """``benchmarks/live_vs_sim.py --table``: live against the measured simulation (results/)."""
    bench = _benchmark("live_vs_sim")
    parts = []
    for name in ("building", "miura-shirai"):
        path = RESULTS / "live-vs-sim" / f"{name}.jsonl"
        if path.exists():
            parts.append(f"`{name}`:\n\n{bench.table(path)}\n")
    return "\n".join(parts)


def _stored_text(name: str) -> str:
    """A committed benchmark output: its table lines (the command is in results/README.md)."""
    text = (RESULTS / name).read_text("utf-8")
    return table_lines(text)


def doors_breakdown(ctx: Context) -> str:
    """``planning_breakdown.py --scenario building --seconds`` (modelled clock; results/)."""
    return _stored_text("building-breakdown.md")


def _speed_sweep(prefix: str, node_times: str, *extra: str) -> str:
    """The committed sweeps ``results/PREFIX-vV`` at every robot speed, as one table."""
    rows: list[str] = []
    head = ""
    for speed in DOORS_SPEEDS:
        table = _stored(
            f"{prefix}-v{speed}", "sweep", "--scenario", "building", "--p0", "0.5",
            "--trials", str(DOORS_SWEEP_TRIALS), "--node-times", node_times,
            "--speed", str(speed), *extra,
        ).splitlines()  # fmt: skip
        head = "| v (cm/s) " + table[0] + "\n|---" + table[1] + "\n"
        rows += [f"| {speed} {line}" for line in table[2:]]
    return head + "".join(line + "\n" for line in rows)


def doors_sweep(ctx: Context) -> str:
    """``pacs sweep --scenario building`` at three robot speeds (results/, one per speed)."""
    return _speed_sweep("building-sweep", DOORS_NODE_TIMES)


#: p0 of the doors world's Table 1 runs.
DOORS_P0 = "0.3,0.5,0.7"
#: The doors sweep: robot speeds (cm/s), trials per cell, planning times per node (s).
DOORS_SPEEDS = (25, 50, 100)
DOORS_SWEEP_TRIALS = 10
DOORS_NODE_TIMES = "3e-6,1e-5,2e-5,1e-4,5e-4,2e-3"
#: The doors sweep with ``overlap`` and bound pruning: planning times per node (s).
DOORS_OVERLAP_NODE_TIMES = "2e-5,1e-4,5e-4"


#: Blocks whose generator imports an optional extra: block → (module, extra).
NEEDS: dict[str, tuple[str, str]] = {"peer": ("pomdp_py", "peers")}


def missing_extra(name: str) -> str | None:
    """Why block ``name`` cannot be generated here (an extra not installed), or ``None``."""
    if name not in NEEDS:
        return None
    module, extra = NEEDS[name]
    try:
        importlib.import_module(module)
    except ImportError:
        return f"needs the {extra} extra ({module} is not installed)"
    return None


GENERATORS: dict[str, Callable[[Context], str]] = {
    "table1-learned": table1_learned,
    "table1-dynamic": table1_dynamic,
    "table1-dynamic-keep": table1_dynamic_keep,
    "table1-optimistic": table1_optimistic,
    "table1-exhaustive": table1_exhaustive,
    "table1-summary": table1_summary,
    "learned-summary": learned_summary,
    "breakdown": breakdown,
    "optimum": optimum,
    "peer": peer,
    "sweep": sweep,
    "sweep-summary": sweep_summary,
    "runs": runs,
    "case2a": case2a,
    "estimators": estimators,
    "estimators-summary": estimators_summary,
    "doors-measured": doors_measured,
    "doors-overlap-measured": doors_overlap_measured,
    "doors-modelled": doors_modelled,
    "doors-overlap-modelled": doors_overlap_modelled,
    "doors-breakdown": doors_breakdown,
    "doors-overlap-prune-measured": doors_overlap_prune_measured,
    "doors-overlap-prune-modelled": doors_overlap_prune_modelled,
    "doors-breakdown-prune": doors_breakdown_prune,
    "doors-breakdown-noprune": doors_breakdown_noprune,
    "doors-sweep-overlap": doors_sweep_overlap,
    "doors-overlap-vs-both": doors_overlap_vs_both,
    "headline": headline,
    "live-vs-sim": live_vs_sim,
    "doors-sweep": doors_sweep,
}


def regenerate(text: str, names: list[str], ctx: Context) -> str:
    """``text`` with the named blocks regenerated."""
    for name in names:
        text = replace_block(text, name, GENERATORS[name](ctx))
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="blocks to regenerate (default: all)")
    ap.add_argument(
        "--readme",
        type=Path,
        action="append",
        help="a file to rewrite (repeatable; default: README.md and docs/results.md)",
    )
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 on a difference")
    ap.add_argument("--list", action="store_true", help="list the blocks and exit")
    ap.add_argument("--out", type=Path, help="keep the experiments here (default: a temp dir)")
    args = ap.parse_args(argv)
    if args.list:
        for name, gen in GENERATORS.items():
            print(f"{name:<24} {(gen.__doc__ or '').splitlines()[0]}")
        return 0
    pages = args.readme or list(PAGES)
    texts = {page: page.read_text("utf-8") for page in pages}
    where: dict[str, Path] = {}
    for page, text in texts.items():
        try:
            found = blocks(text)
        except MarkerError as exc:
            print(f"readme_tables: {page}: {exc}", file=sys.stderr)
            return 2
        for name in found:
            if name in where:
                print(
                    f"readme_tables: table:{name} is in {where[name]} and {page}", file=sys.stderr
                )
                return 2
            where[name] = page
    names = args.names or [n for n in GENERATORS if n in where]
    unknown = [n for n in names if n not in GENERATORS or n not in where]
    if unknown:
        print(f"readme_tables: unknown or absent block(s): {', '.join(unknown)}", file=sys.stderr)
        return 2
    skipped = {n: why for n in names if (why := missing_extra(n)) is not None}
    names = [n for n in names if n not in skipped]
    new = dict(texts)
    with tempfile.TemporaryDirectory(prefix="pacs-readme-") as tmp:
        ctx = Context(args.out or Path(tmp))
        for n in names:
            new[where[n]] = replace_block(new[where[n]], n, GENERATORS[n](ctx))
    for n, why in skipped.items():
        print(f"skipped block {n}: {why}")
    if args.check:
        changed = [
            n for n in names if block_text(new[where[n]], n) != block_text(texts[where[n]], n)
        ]
        for n in changed:
            print(f"block {n} differs from what the commands print", file=sys.stderr)
        same = [n for n in names if n not in changed]
        print(f"checked {len(names)} block(s), {len(same)} as printed: {', '.join(names) or '-'}")
        return 1 if changed else 0
    for page in pages:
        if new[page] != texts[page]:
            page.write_text(new[page], "utf-8")
    files = ", ".join(
        sorted(
            {
                str(where[n].relative_to(ROOT)) if where[n].is_relative_to(ROOT) else str(where[n])
                for n in names
            }
        )
    )
    print(f"regenerated {len(names)} block(s) of {files or '-'}: {', '.join(names) or '-'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
