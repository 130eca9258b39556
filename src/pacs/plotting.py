"""Figures of a simulated run, drawn from its trace (needs the ``plotting`` extra).

* :func:`plot_run` — the map like the paper's Fig. 10–12: start, gate,
  destination, detour, the triangle of observation points, the FSS at each
  decision, the consistent segments, the trajectory marked by what the planner
  was doing, and the observation points.
* :func:`plot_timing` — a timing chart like Fig. 6: planning and acting lanes
  over time, coloured by AWP case and PWA.

Each title names the scenario, the improvement estimator and ``τ``; text from
the user (a scenario's ``name``) is drawn literally, never parsed as mathtext.
Legends list only what is drawn, in the colours it is drawn with.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from PIL import Image

from pacs.core.config import Clock, PlanningConfig
from pacs.core.trace import Trial
from pacs.domains import planning_defaults, spec_of
from pacs.experiments.run import PAPER_TABLE1

CASE_COLOURS = {
    "initial": "#7f7f7f",
    "1": "#2ca02c",
    "2a": "#ff7f0e",
    "stop": "#d62728",
    "pwa": "#1f77b4",
}
CASE_LABELS = {
    "initial": "initial FSS computation (stopped)",
    "1": "Case 1: refine while moving at v",
    "2a": "Case 2a: refine while moving slower",
    "stop": "stop and refine (no consistent motion)",
    "pwa": "planning while acting",
}


#: Formats that matplotlib writes through Pillow (available if Pillow reads them).
_PILLOW_FORMATS = {"jpg", "jpeg", "tif", "tiff", "webp", "gif", "avif"}
#: Formats that need a LaTeX installation.
_LATEX_FORMATS = {"pgf"}


def image_formats() -> list[str]:
    """Image formats (file suffixes without the dot) figures can be saved in here."""
    pillow = {ext.lstrip(".") for ext in Image.registered_extensions()}
    latex = any(shutil.which(tex) for tex in ("pdflatex", "lualatex", "xelatex"))
    return sorted(
        fmt
        for fmt in FigureCanvasBase.get_supported_filetypes()
        if (fmt not in _PILLOW_FORMATS or fmt in pillow) and (fmt not in _LATEX_FORMATS or latex)
    )


def check_image_path(path: str | Path) -> None:
    """Refuse a figure path whose suffix is not a format :func:`image_formats` lists.

    A path without a suffix is refused too (matplotlib would silently add ``.png``).

    Raises:
        ValueError: with a one-line reason.
    """
    suffix = Path(path).suffix.lower().lstrip(".")
    formats = image_formats()
    if not suffix:
        raise ValueError(f"{path}: no image suffix (one of .{', .'.join(formats)})")
    if suffix not in formats:
        raise ValueError(
            f"{path}: unsupported image format .{suffix} (one of .{', .'.join(formats)})"
        )


def describe(scenario: Any, planning: PlanningConfig | None = None) -> str:
    """``name, estimator E, τ = … s/node`` for a figure title.

    ``planning`` is the run's configuration (default: the scenario file's).
    """
    planning = planning or planning_defaults(scenario)
    node_time = planning.node_time
    tau = (
        f"τ = {node_time:g} s/node"
        if planning.clock == Clock.MODELLED
        else f"τ measured (prior {node_time:g} s/node)"
    )
    return f"{scenario.name}, estimator {spec_of(scenario).improvement(scenario)}, {tau}"


#: Run-map labels of the trajectory drawn while refining, by AWP case.
MOVE_LABELS = {
    "1": "moving while refining at v (Case 1)",
    "2a": "moving slower while refining (Case 2a)",
    "initial": "moving during the initial FSS computation (overlap)",
}
#: The colour of that motion (the initial computation's own colour means standing still).
OVERLAP_COLOUR = "#17becf"


def _plans(trial: Trial) -> list[dict[str, Any]]:
    return [e for e in trial.events if e["event"] == "plan" and e["case"] != "pwa"]


def plot_run(
    scenario: Any, trial: Trial, path: str | Path, planning: PlanningConfig | None = None
) -> None:
    """Draw the run on the map and save it to ``path`` (format from the suffix)."""
    fig = run_figure(scenario, trial, planning)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _fmt_measurement(s: Any, m: Any) -> str:
    """``M=61.2`` (one width), ``M=61.2, 55.0`` (one per door), or the domain's words."""
    return "M=" + spec_of(s).presentation.describe(m)


def _run_title(s: Any, trial: Trial) -> str:
    """The run's parameters and truth for its title (the domain's, else mode and seed)."""
    title = spec_of(s).presentation.run_title
    return title(s, trial) if title is not None else f"mode {trial.mode}, seed {trial.seed}"


def run_figure(scenario: Any, trial: Trial, planning: PlanningConfig | None = None) -> Figure:
    """The map of the run (see :func:`plot_run`); ``planning`` is named in the title.

    The world is drawn by its domain (the gate world, or the doors world with each
    door coloured by whether its true width lets the robot pass); the FSS, the
    consistent segments, the trajectory and the observations are drawn alike.
    """
    fig, ax = plt.subplots(figsize=(7.5, 9.5))
    drawn: dict[str, Any] = {}  # legend entries of what is drawn, in order
    look = spec_of(scenario).presentation
    if look.draw_map is not None:
        look.draw_map(ax, scenario, trial, drawn)
    corridor = look.corridor
    s = scenario
    # FSS at each decision and the consistent segments.
    plans = _plans(trial)
    cmap = plt.get_cmap("viridis")
    n = max(len(plans), 1)
    for i, ev in enumerate(plans):
        shade = cmap(i / max(n - 1, 1))
        fss = ev["fss"]
        if fss:
            xs, ys = zip(*fss, strict=True)
            ax.scatter(xs, ys, s=28, facecolors="none", edgecolors=[shade], lw=1.0, zorder=3)
            drawn.setdefault(
                "fss",
                Line2D(
                    [], [], ls="none", marker="o", mfc="none", mec=shade,
                    label="FSS at each decision (viridis: first → last)",
                ),
            )  # fmt: skip
        if ev.get("d_a", 0.0) > 0:
            x0, y0 = ev["position"]
            bx, by = ev.get("moving_to", ev["best_subgoal"])  # overlap: towards its target
            length = math.hypot(bx - x0, by - y0)
            f = ev["d_a"] / length if length else 0.0
            ax.plot(
                [x0, x0 + f * (bx - x0)],
                [y0, y0 + f * (by - y0)],
                "-",
                color=shade,
                lw=6,
                alpha=0.25,
                solid_capstyle="butt",
                zorder=2,
            )
            drawn.setdefault(
                "segment",
                Line2D(
                    [], [], color=shade, lw=6, alpha=0.25,
                    label="consistent segment D_a* (viridis: first → last)",
                ),
            )  # fmt: skip
    # Trajectory, marked by what the planner was doing.
    moves = [e for e in trial.events if e["event"] == "move"]
    goal = moves[-1]["to"] if moves else None  # the destination: where the run's last move ends
    for mv in moves:
        (x0, y0), (x1, y1) = mv["position"], mv["to"]
        if mv.get("route") == corridor and mv["to"] == goal:
            continue  # the corridor, drawn above
        if mv.get("planning"):
            plan = next(p for p in reversed(plans) if p["t"] == mv["t"])
            col = OVERLAP_COLOUR if plan["case"] == "initial" else CASE_COLOURS[plan["case"]]
            lw, z = 4.0, 7
            key = f"move {plan['case']}"
            label = MOVE_LABELS.get(plan["case"], CASE_LABELS[plan["case"]])
        elif mv.get("route"):
            col, lw, z = "#9467bd", 1.8, 4
            key, label = "route", "driving the decided route"
        else:
            col, lw, z = "black", 1.2, 4
            key, label = "fp", "executing fp* (to the observation point)"
        ax.plot([x0, x1], [y0, y1], "-", color=col, lw=lw, zorder=z, solid_capstyle="butt")
        drawn.setdefault(key, Line2D([], [], color=col, lw=lw, label=label))
    for ev in trial.events:
        if ev["event"] == "observe":
            ax.plot(*ev["position"], "X", color="#e377c2", ms=11, mec="black", zorder=6)
            drawn["observe"] = Line2D(
                [], [], ls="none", marker="X", color="#e377c2", mec="black", label="observation"
            )
            ax.annotate(
                f"{_fmt_measurement(s, ev['measurement'])} ({ev['outcome']})",
                ev["position"],
                textcoords="offset points",
                xytext=(8, 4),
                fontsize=8,
            )
        if ev["event"] == "plan" and ev["case"] in ("stop", "initial"):
            col = CASE_COLOURS[ev["case"]]
            ax.plot(*ev["position"], "o", color=col, ms=5, zorder=6)
            drawn[f"plan {ev['case']}"] = Line2D(
                [], [], ls="none", marker="o", color=col, label=CASE_LABELS[ev["case"]]
            )
    ax.legend(
        handles=list(drawn.values()), loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=2,
        fontsize=8,
    )  # fmt: skip
    ax.set_aspect("equal")
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    ax.set_title(
        f"{describe(s, planning)}\n{_run_title(s, trial)}, route {trial.route}, "
        f"decided at {trial.t_decide:.1f} s",
        fontsize=9,
        parse_math=False,
    )
    fig.tight_layout()
    return fig


def plot_timing(
    trial: Trial,
    path: str | Path,
    until: float | None = None,
    scenario: Any | None = None,
    planning: PlanningConfig | None = None,
) -> None:
    """Timing chart: planning lane and acting lane over time (Fig. 6), to ``path``.

    Args:
        trial: the run.
        path: output image.
        until: end of the time axis (s; default: the decision time plus 5 %).
        scenario: the run's scenario, named in the title with its estimator and ``τ``.
        planning: the run's planning configuration (clock and ``τ``, for the title).
    """
    fig = timing_figure(trial, until, scenario, planning)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def timing_figure(
    trial: Trial,
    until: float | None = None,
    scenario: Any | None = None,
    planning: PlanningConfig | None = None,
) -> Figure:
    """The timing chart of :func:`plot_timing`."""
    end = until if until is not None else trial.t_decide * 1.05
    fig, ax = plt.subplots(figsize=(10, 3.2))
    lanes = {"planning": 1.0, "acting": 0.0}
    drawn: dict[str, Patch] = {}
    acting = {
        "route": ("#9467bd", "driving the decided route"),
        "planning": ("#8fd18f", "moving while planning"),
        "fp": ("#555", "moving to observe"),
        "observe": ("#e377c2", "observing"),
    }

    def bar(lane: str, start: float, length: float, key: str, col: str, label: str) -> None:
        ax.broken_barh([(start, length)], (lanes[lane] - 0.35, 0.7), color=col)
        drawn.setdefault(key, Patch(color=col, label=label))

    for ev in trial.events:
        if ev["event"] == "plan":
            case = ev["case"]
            length = max(ev["duration"], end * 1e-3)
            bar("planning", ev["t"], length, case, CASE_COLOURS[case], CASE_LABELS[case])
        elif ev["event"] == "move":
            kind = "route" if ev.get("route") else ("planning" if ev.get("planning") else "fp")
            bar("acting", ev["t"], ev["duration"], kind, *acting[kind])
        elif ev["event"] == "observe":
            bar("acting", ev["t"], ev["duration"], "observe", *acting["observe"])
        elif ev["event"] == "decide":
            ax.axvline(ev["t"], color="black", ls="--", lw=1)
            ax.annotate(f"route decided ({ev['route']})", (ev["t"], 1.45), fontsize=8, ha="right")
    ax.set_yticks(list(lanes.values()), list(lanes))
    ax.set_ylim(-0.6, 1.6)
    ax.set_xlim(0, end)
    ax.set_xlabel("time (s)")
    order = [*CASE_COLOURS, *acting]
    handles = sorted(drawn.items(), key=lambda kv: order.index(kv[0]))
    ax.legend(
        handles=[h for _, h in handles], fontsize=7, ncol=3, loc="upper center",
        bbox_to_anchor=(0.5, -0.3),
    )  # fmt: skip
    head = f"{describe(scenario, planning)}\n" if scenario is not None else ""
    ax.set_title(
        f"{head}mode {trial.mode}, seed {trial.seed}: planning {trial.planning_time:.2f} s, "
        f"hidden {trial.hidden_planning_time:.2f} s, stopped {trial.stopped_planning_time:.2f} s",
        fontsize=9,
        parse_math=False,
    )
    fig.tight_layout()
    return fig


def plot_table1(
    rows: list[dict[str, Any]],
    path: str | Path,
    title: str = "",
    scenario: Any | None = None,
) -> None:
    """Reduction of ``t_decide`` against p0, ours (95 % CI) beside the paper's Table 1.

    Args:
        rows: the summary rows (:func:`pacs.experiments.summarise`).
        path: output image.
        title: the title's second part (e.g. trials and clock).
        scenario: the scenario, named in the title with its estimator and ``τ``.
    """

    fig, ax = plt.subplots(figsize=(7, 4.2))
    p0 = [r["p0"] for r in rows]
    styles = {"awp": ("#2ca02c", "o"), "pwa": ("#1f77b4", "s"), "both": ("#9467bd", "^")}
    for mode, (col, mk) in styles.items():
        ax.errorbar(
            p0,
            [r[f"{mode}_mean"] for r in rows],
            yerr=[r[f"{mode}_ci95"] for r in rows],
            color=col,
            marker=mk,
            capsize=3,
            label=f"{mode} (ours, mean ± 95 % CI)",
        )
    if scenario is None or spec_of(scenario).paper:  # the paper measured the gate world
        _paper_lines(ax)
    ax.plot(p0, [r["pwa_max"] for r in rows], ":x", color="#1f77b4", label="pwa maximum (ours)")
    ax.set_xlabel("initial probability p0 that the gate (every door) is passable")
    ax.set_ylabel("reduction of time to decision (%)")
    ax.axhline(0, color="black", lw=0.6)
    ax.legend(fontsize=7, ncol=2)
    head = describe(scenario) if scenario is not None else "Table 1: gain by parallel scheduling"
    ax.set_title(f"{head}\n{title}" if title else head, fontsize=9, parse_math=False)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _paper_lines(ax: Any) -> None:
    """The paper's Table 1 (gate world) as dashed lines."""
    pp = sorted(PAPER_TABLE1)
    ax.plot(
        pp,
        [PAPER_TABLE1[p][0] for p in pp],
        "--o",
        color="#2ca02c",
        mfc="none",
        label="awp (paper)",
    )
    ax.plot(
        pp,
        [PAPER_TABLE1[p][1] for p in pp],
        "--s",
        color="#1f77b4",
        mfc="none",
        label="pwa (paper)",
    )
    ax.plot(
        pp, [PAPER_TABLE1[p][2] for p in pp], ":s", color="#1f77b4", mfc="none",
        label="pwa maximum (paper)",
    )  # fmt: skip


def plot_sweep(
    rows: list[dict[str, Any]], path: str | Path, scenario: Any | None = None, note: str = ""
) -> None:
    """Gain and hidden share of planning against ``τ`` (log axis), one line per p0.

    Args:
        rows: the summary rows (:func:`pacs.experiments.summarise`).
        path: output image.
        scenario: the scenario, named in the title with its estimator (``τ`` is the axis).
        note: appended to the title (e.g. the robot simulated); nothing by default.
    """
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(13, 4))
    p0s = sorted({r["p0"] for r in rows})
    cmap = plt.get_cmap("viridis")
    for i, p0 in enumerate(p0s):
        sub = sorted((r for r in rows if r["p0"] == p0), key=lambda r: r["node_time"])
        tau = [r["node_time"] for r in sub]
        col = cmap(i / max(len(p0s) - 1, 1))
        ax1.errorbar(
            tau, [r["both_mean"] for r in sub], yerr=[r["both_ci95"] for r in sub],
            color=col, marker="o", capsize=2, label=f"p0 = {p0:g}",
        )  # fmt: skip
        ax1.plot(tau, [r["awp_mean"] for r in sub], "--", color=col, lw=0.8)
        ax2.plot(tau, [100 * r["both_hidden_share"] for r in sub], "-o", color=col)
        ax3.plot(tau, [100 * r["planning_share_sequential"] for r in sub], "-o", color=col)
    ax1.set_ylabel("reduction of time to decision (%)\n(solid: both, dashed: awp)")
    ax2.set_ylabel("planning time hidden by 'both' (%)")
    ax3.set_ylabel("planning share of sequential t_decide (%)")
    for ax in (ax1, ax2, ax3):
        ax.set_xscale("log")
        ax.set_xlabel("planning time per node τ (s)")
        ax.grid(alpha=0.3)
    ax1.legend(fontsize=7)
    head = (
        f"{scenario.name}, estimator {spec_of(scenario).improvement(scenario)}, τ swept: "
        if scenario is not None
        else ""
    )
    fig.suptitle(
        f"{head}where parallel scheduling pays: planning speed against gain{note}",
        fontsize=10,
        parse_math=False,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
