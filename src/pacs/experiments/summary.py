"""What an experiment's records say: per-cell statistics and the tables (model §9).

:func:`summarise` turns the records of ``trials.jsonl`` into one row per cell:
each mode's reduction of the time to decision against ``sequential`` with its
95 % confidence interval over trials on common random numbers, and the
paper's Table 1 beside it where it applies; the writers make ``table.md`` and
``table.csv`` (or ``sweep.md``/``sweep.csv``) from the rows.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pacs.core.files import atomic_write
from pacs.core.trace import reduction

#: The paper's Table 1 (100 trials each): p0 → (AWP %, PWA %, PWA maximum %).
PAPER_TABLE1: dict[float, tuple[float, float, float]] = {
    0.1: (13.46, 0.01, 1.07),
    0.3: (14.81, 0.16, 3.00),
    0.5: (16.01, 0.16, 3.29),
    0.7: (16.48, 0.20, 3.04),
    0.9: (10.87, 0.15, 2.58),
}

# -- summaries -----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Stat:
    """Mean, 95 % confidence half-width (t distribution) and maximum."""

    mean: float
    ci95: float
    max: float
    n: int


def stat(values: Sequence[float]) -> Stat:
    from scipy.special import stdtrit  # Student t quantile; lighter than scipy.stats

    x = np.asarray(values, dtype=float)
    n = len(x)
    if n == 0:
        return Stat(math.nan, math.nan, math.nan, 0)
    mean = float(np.mean(x))
    half = float(stdtrit(n - 1, 0.975) * np.std(x, ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    return Stat(mean, half, float(np.max(x)), n)


def summarise(records: Sequence[dict[str, Any]], paper: bool = True) -> list[dict[str, Any]]:
    """Per (node_time, p0): reductions of each mode over sequential on ``t_decide``.

    Args:
        records: the trial records.
        paper: fill the paper's Table 1 columns (the gate world); otherwise they are
            NaN (the columns stay, so one reader serves every domain).
    """
    cells: dict[tuple[float, float], dict[int, dict[str, dict[str, Any]]]] = {}
    for r in records:
        cells.setdefault((r["node_time"], r["p0"]), {}).setdefault(r["seed"], {})[r["mode"]] = r
    rows = []
    for (tau, p0), by_seed in sorted(cells.items()):
        seeds = sorted(by_seed)
        row: dict[str, Any] = {"node_time": tau, "p0": p0, "trials": len(seeds)}
        seq = [by_seed[s]["sequential"] for s in seeds]
        row["t_decide_sequential"] = stat([r["t_decide"] for r in seq]).mean
        present = set(by_seed[seeds[0]])
        for mode in ("awp", "pwa", "both", "overlap"):
            if mode not in present:
                if mode != "overlap":  # the paper's columns stay, empty
                    for k in ("mean", "ci95", "max", "hidden_share"):
                        row[f"{mode}_{k}"] = math.nan
                continue
            red = [
                reduction(by_seed[s]["sequential"]["t_decide"], by_seed[s][mode]["t_decide"])
                for s in seeds
            ]
            st = stat(red)
            row[f"{mode}_mean"] = st.mean
            row[f"{mode}_ci95"] = st.ci95
            row[f"{mode}_max"] = st.max
            runs = [by_seed[s][mode] for s in seeds]
            plan = sum(r["planning_time"] for r in runs)
            hidden = sum(r["hidden_planning_time"] for r in runs)
            row[f"{mode}_hidden_share"] = hidden / plan if plan > 0 else math.nan
            if mode == "overlap":
                row["overlap_stopped_planning"] = stat(
                    [r["stopped_planning_time"] for r in runs]
                ).mean
                moved = [
                    r["observations"][:1] != by_seed[s]["sequential"]["observations"][:1]
                    for s, r in zip(seeds, runs, strict=True)
                ]
                row["overlap_first_point_changed"] = sum(moved) / len(moved)
                row.update(_overlap_limits(runs, seq))
        row["planning_time_sequential"] = stat([r["planning_time"] for r in seq]).mean
        row["planning_share_sequential"] = stat(
            [r["planning_time"] / r["t_decide"] for r in seq]
        ).mean
        theirs = PAPER_TABLE1.get(round(p0, 6)) if paper else None
        row["paper_awp"], row["paper_pwa"], row["paper_pwa_max"] = (
            theirs if theirs else (math.nan,) * 3
        )
        rows.append(row)
    return rows


def _overlap_limits(
    runs: Sequence[dict[str, Any]], seq: Sequence[dict[str, Any]]
) -> dict[str, Any]:
    """What limited acting during the initial computations (records' ``overlap`` fields).

    ``overlap_bound``: the reduction the motion during the initial computations can
    give at most, ``Σ min(t_gen, D°/v)`` over the sequential ``t_decide`` (%, mean
    over trials); ``overlap_segment_limited``: the share of those computations that
    outlasted their segment; ``overlap_detour``: the distance the motion added
    (cm, mean). NaN for records written before these fields existed.
    """
    if not all("overlap" in r for r in runs):
        return dict.fromkeys(
            ("overlap_bound", "overlap_segment_limited", "overlap_detour"), math.nan
        )
    fields = [r["overlap"] for r in runs]
    n = sum(f["initial"] for f in fields)
    return {
        "overlap_bound": stat(
            [100 * f["hidden"] / s["t_decide"] for f, s in zip(fields, seq, strict=True)]
        ).mean,
        "overlap_segment_limited": sum(f["segment_limited"] for f in fields) / n if n else math.nan,
        "overlap_detour": stat([f["detour"] for f in fields]).mean,
    }


def _fmt(x: float, digits: int = 2) -> str:
    return "–" if x != x else f"{x:.{digits}f}"


TABLE1_COLUMNS = [
    "p0", "trials", "awp_mean", "awp_ci95", "pwa_mean", "pwa_ci95", "pwa_max", "both_mean",
    "both_ci95", "both_max", "t_decide_sequential", "planning_time_sequential",
    "planning_share_sequential", "awp_hidden_share", "paper_awp", "paper_pwa", "paper_pwa_max",
]  # fmt: skip


def _pct(x: float) -> str:
    """A share as a whole percentage, ``–`` when unknown."""
    return "–" if x != x else f"{100 * x:.0f} %"


def _csv(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> str:
    """Rows as CSV, floats at full precision (``repr``); an undefined one (NaN) empty."""

    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(columns)
    for r in rows:
        w.writerow([_csv_cell(r[c]) for c in columns])
    return buf.getvalue()


def _csv_cell(v: Any) -> Any:
    """A CSV cell: a float at full precision, NaN (no value, e.g. no paper figure) empty."""
    if isinstance(v, float):
        return "" if v != v else repr(v)
    return v


#: Columns added when the experiment ran mode ``overlap`` (model §6.1).
OVERLAP_COLUMNS = [
    "overlap_mean", "overlap_ci95", "overlap_max", "overlap_hidden_share",
    "overlap_stopped_planning", "overlap_first_point_changed", "overlap_bound",
    "overlap_segment_limited", "overlap_detour",
]  # fmt: skip


def _with_overlap(rows: Sequence[dict[str, Any]], columns: list[str]) -> list[str]:
    return columns + OVERLAP_COLUMNS if rows and "overlap_mean" in rows[0] else columns


def write_table1(rows: Sequence[dict[str, Any]], out: Path) -> None:
    """``table.csv`` and ``table.md`` with the paper's columns, ours beside theirs."""
    atomic_write(out / "table.csv", _csv(rows, _with_overlap(rows, TABLE1_COLUMNS)).encode())
    atomic_write(out / "table.md", table1_markdown(rows).encode())


def table1_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The Table 1 rows as a Markdown table (with ``overlap``'s columns if it ran)."""
    ours = bool(rows) and "overlap_mean" in rows[0]
    head = (
        "| p0 | trials | by AWP (%) | by PWA (%) | PWA max (%) | both (%) | both max (%) "
        + (
            "| by overlap (%) | overlap max (%) | hidden by overlap | overlap's first point moved "
            "| overlap bound (%) | segment-limited | detour (cm) "
            if ours
            else ""
        )
        + "| sequential t_decide (s) | sequential planning (s) | planning share "
        "| paper AWP | paper PWA | paper PWA max |"
    )
    lines = [head, "|" + "---|" * (13 + 7 * ours)]
    for r in rows:
        extra = (
            f"| {_fmt(r['overlap_mean'])} ± {_fmt(r['overlap_ci95'])} | {_fmt(r['overlap_max'])} "
            f"| {_fmt(100 * r['overlap_hidden_share'], 1)} % "
            f"| {_fmt(100 * r['overlap_first_point_changed'], 0)} % "
            f"| {_fmt(r['overlap_bound'])} | {_pct(r['overlap_segment_limited'])} "
            f"| {_fmt(r['overlap_detour'], 1)} "
            if ours
            else ""
        )
        lines.append(
            f"| {r['p0']:g} | {r['trials']} | {_fmt(r['awp_mean'])} ± {_fmt(r['awp_ci95'])} "
            f"| {_fmt(r['pwa_mean'])} ± {_fmt(r['pwa_ci95'])} | {_fmt(r['pwa_max'])} "
            f"| {_fmt(r['both_mean'])} ± {_fmt(r['both_ci95'])} | {_fmt(r['both_max'])} "
            f"{extra}"
            f"| {_fmt(r['t_decide_sequential'])} | {r['planning_time_sequential']:.3g} "
            f"| {100 * r['planning_share_sequential']:.3g} % "
            f"| {_fmt(r['paper_awp'])} | {_fmt(r['paper_pwa'])} | {_fmt(r['paper_pwa_max'])} |"
        )
    return "\n".join(lines) + "\n"


SWEEP_COLUMNS = [
    "node_time", "p0", "trials", "awp_mean", "awp_ci95", "pwa_mean", "pwa_max", "both_mean",
    "both_ci95", "both_max", "t_decide_sequential", "planning_time_sequential",
    "planning_share_sequential", "awp_hidden_share", "pwa_hidden_share", "both_hidden_share",
]  # fmt: skip


def write_sweep(rows: Sequence[dict[str, Any]], out: Path) -> None:
    """``sweep.csv`` and ``sweep.md``: gains and hidden planning against ``τ`` and p0."""
    atomic_write(out / "sweep.csv", _csv(rows, _with_overlap(rows, SWEEP_COLUMNS)).encode())
    atomic_write(out / "sweep.md", sweep_markdown(rows).encode())


def sweep_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The sweep rows as a Markdown table (with ``overlap``'s columns if it ran)."""
    ours = bool(rows) and "overlap_mean" in rows[0]
    lines = [
        "| τ (s/node) | p0 | trials | sequential planning (s) | planning share "
        "| AWP (%) | PWA (%) | PWA max (%) | both (%) | hidden by both |"
        + (
            " overlap (%) | hidden by overlap | overlap bound (%) | segment-limited |"
            if ours
            else ""
        ),
        "|" + "---|" * (10 + 4 * ours),
    ]
    for r in rows:
        extra = (
            f" {_fmt(r['overlap_mean'])} ± {_fmt(r['overlap_ci95'])} "
            f"| {_fmt(100 * r['overlap_hidden_share'], 1)} % "
            f"| {_fmt(r['overlap_bound'])} | {_pct(r['overlap_segment_limited'])} |"
            if ours
            else ""
        )
        lines.append(
            f"| {r['node_time']:g} | {r['p0']:g} | {r['trials']} "
            f"| {_fmt(r['planning_time_sequential'], 3)} "
            f"| {_fmt(100 * r['planning_share_sequential'])} % "
            f"| {_fmt(r['awp_mean'])} ± {_fmt(r['awp_ci95'])} | {_fmt(r['pwa_mean'])} "
            f"| {_fmt(r['pwa_max'])} | {_fmt(r['both_mean'])} ± {_fmt(r['both_ci95'])} "
            f"| {_fmt(100 * r['both_hidden_share'], 1)} % |{extra}"
        )
    return "\n".join(lines) + "\n"
