"""The frames of an animated run: map, planner state, robot, observations, PWA, time bar.

:class:`Frames` builds the figure once (the domain's map, from its registered
:class:`~pacs.core.registry.Presentation`, and the lanes of the time bar) and
:meth:`Frames.draw` moves its parts to a time.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import FixedLocator, NullLocator

from pacs.animation.story import (
    Move,
    MoveKind,
    Story,
    TimeWarp,
    beliefs_over,
    consistent_segment,
    state_key,
)
from pacs.core.config import PlanningConfig
from pacs.core.geometry import Point
from pacs.core.registry import describe_measurement, presentation_of
from pacs.core.resources import is_number
from pacs.core.trace import Trial
from pacs.plotting import CASE_COLOURS, CASE_LABELS, describe

#: Figure size (in) and resolution (dots per inch) of the frames: 800 × 512 pixels.
FIGSIZE = (10.0, 6.4)
DPI = 80
#: Lines of planning-while-acting states listed in the side panel.
MAX_PWA_LINES = 6
#: Observations listed in the side panel (the latest), and lines of the panel.
MAX_OBS_LINES = 4
MAX_TEXT_LINES = 21

ACT_COLOURS = {
    MoveKind.PLANNING: ("#8fd18f", "moving while planning"),
    MoveKind.FP: ("#555555", "moving to observe (fp*)"),
    MoveKind.ROUTE: ("#9467bd", "driving the decided route"),
}
OBSERVE_COLOUR = ("#e377c2", "observing")


def move_style(mv: Move) -> tuple[str, str]:
    """Colour and lane label of a move: its AWP case's, or its kind's."""
    if mv.case in CASE_COLOURS:
        return CASE_COLOURS[mv.case], mv.case
    return ACT_COLOURS[mv.kind]


# -- the domain's map -------------------------------------------------------------------


def generic_map(ax: Any, story: Story, drawn: dict[str, Any]) -> None:
    """A map from the trace alone: start, every candidate the planner kept, the destination."""
    seen = {tuple(q) for ev in (*story.plans, *story.commits) for q in ev.get("fss", [])}
    if seen:
        pts = np.array(sorted(seen), dtype=float)
        ax.plot(pts[:, 0], pts[:, 1], ".", color="#c9bf9f", ms=4, zorder=1)
        drawn["seen"] = Line2D(
            [], [], ls="none", marker=".", color="#c9bf9f", label="candidates (from the trace)"
        )
    named = [("start", story.start, "o")]
    if story.moves:
        named.append(("destination", story.moves[-1].path[-1], "*"))
    for name, p, mk in named:
        ax.plot(*p, mk, color="black", ms=8, zorder=5)
        ax.annotate(name, p, textcoords="offset points", xytext=(6, -12), fontsize=8)


# -- the frames -----------------------------------------------------------------------


def _fmt(p: Any) -> str:
    return f"({p[0]:g}, {p[1]:g})"


def _observation_lines(
    ev: dict[str, Any],
    n: int,
    sensors: list[tuple[str, Callable[[Point], float]]],
    now: float,
    say: Callable[[Any], str] = describe_measurement,
    belief: str = "",
) -> list[str]:
    """Side-panel lines of observation ``n`` (from 1): ``M ± e = [lo, hi]`` per sensor.

    ``belief``: what is believed after it, in words (the domain's ``belief`` hook), if any.
    """
    y = (ev["position"][0], ev["position"][1])
    head = f"{n}. at {_fmt(y)}, t = {ev['t']:.2f} s"
    if now < ev["t"] + ev["duration"]:
        return [f"{head}: observing…"]
    m = ev["measurement"]
    values = list(m) if isinstance(m, list | tuple) else [m]
    lines = [f"{head} → {ev['outcome']}"]
    if len(sensors) == len(values) and all(is_number(v) for v in values):
        for (name, err), v in zip(sensors, values, strict=True):
            e = err(y)
            lines.append(f"   {name}: M = {v:.1f} ± {e:.1f} cm = [{v - e:.1f}, {v + e:.1f}]")
    else:
        lines.append("   M = " + say(m))
    if belief:
        lines.append("   belief: " + belief)
    return lines


class Frames:
    """The figure and its moving parts; :meth:`draw` shows the run at time ``t``.

    Args:
        story: the run's trace, sorted out.
        warp: the time axis of the time bar.
        trial: the run (its mode, seed and truth are named in the title).
        scenario: the run's scenario, or ``None`` (a generic map, no sensing model).
        planning: the run's planning configuration, named in the title.
        live: the title's note on a live run (``""`` for a simulated one).
    """

    def __init__(
        self,
        story: Story,
        warp: TimeWarp,
        trial: Trial,
        scenario: Any,
        planning: PlanningConfig | None,
        live: str,
    ) -> None:
        self.story, self.warp, self.trial = story, warp, trial
        look = presentation_of(scenario)
        self.sensors = look.sensors(scenario) if look and look.sensors else []
        self.say = look.describe if look is not None else describe_measurement
        #: After each observation, what the domain's belief hook says, in words.
        self.believed = [
            ", ".join(f"{name} {b.text}" for name, b in now.items())
            for now in beliefs_over(look, scenario, story.observes)[1:]
        ]
        fig = plt.figure(figsize=FIGSIZE, dpi=DPI)
        gs = fig.add_gridspec(
            3, 2, width_ratios=(1.1, 1.0), height_ratios=(2.9, 1.4, 1.0), hspace=0.35
        )
        self.fig = fig
        ax = self.ax = fig.add_subplot(gs[:2, 0])
        self.side = fig.add_subplot(gs[0, 1])
        keys = fig.add_subplot(gs[1, 1])
        self.bar = fig.add_subplot(gs[2, :])
        drawn: dict[str, Any] = {}
        if look is not None and look.draw_map is not None:
            look.draw_map(ax, scenario, trial, drawn)
        else:
            generic_map(ax, story, drawn)
        self.drawn = drawn
        self._dynamic(ax)
        self._time_bar()
        self._frame_limits()
        head = f"{describe(scenario, planning)}\n" if look is not None else ""
        fig.suptitle(
            f"{head}mode {trial.mode}, seed {trial.seed}{live}", fontsize=9, parse_math=False
        )
        self.side.axis("off")
        self.text = self.side.text(
            0.0, 1.02, "", va="top", ha="left", fontsize=7.5, family="monospace",
            transform=self.side.transAxes, parse_math=False,
        )  # fmt: skip
        keys.axis("off")
        keys.legend(
            handles=list(drawn.values()), loc="upper left", fontsize=6, ncol=2, frameon=False,
            bbox_to_anchor=(-0.02, 1.05), handlelength=1.6, columnspacing=0.8, labelspacing=0.3,
        )  # fmt: skip
        fig.subplots_adjust(left=0.08, right=0.99, top=0.91, bottom=0.08, wspace=0.12)
        #: What :meth:`draw` changes, in drawing order (the veil over the bars, then the cursor).
        self.dynamic: list[Any] = [
            self.segment, self.pruned, self.fss, self.best, self.trail, self.obs,
            *self.obs_labels, self.robot, self.text, self.veil, self.cursor,
        ]  # fmt: skip

    def _dynamic(self, ax: Any) -> None:
        """The artists each frame updates, and their legend entries."""
        d = self.drawn
        self.pruned = ax.scatter([], [], s=18, marker="x", color="#9a9a9a", zorder=3, lw=0.9)
        self.fss = ax.scatter(
            [], [], s=46, facecolors="none", edgecolors="#ff7f0e", lw=1.4, zorder=4
        )
        self.best = ax.scatter([], [], s=140, marker="*", color="#ff7f0e", ec="black", zorder=6)
        (self.segment,) = ax.plot(
            [], [], "-", color="#2ca02c", lw=7, alpha=0.3, solid_capstyle="butt", zorder=2
        )
        self.trail = LineCollection([], lw=2.2, zorder=5)
        ax.add_collection(self.trail)
        self.obs = ax.scatter([], [], s=110, marker="X", color="#e377c2", ec="black", zorder=7)
        self.obs_labels = [
            ax.annotate(
                str(i + 1), ev["position"], textcoords="offset points", xytext=(7, 5), fontsize=8,
                visible=False,
            )
            for i, ev in enumerate(self.story.observes)
        ]  # fmt: skip
        self.robot = ax.scatter([], [], s=90, marker="o", ec="black", lw=1.2, zorder=8)
        d["fss"] = Line2D(
            [], [], ls="none", marker="o", mfc="none", mec="#ff7f0e", label="FSS (candidates left)"
        )
        if self.story.prunes():
            d["pruned"] = Line2D(
                [], [], ls="none", marker="x", color="#9a9a9a", label="pruned this episode"
            )
        d["best"] = Line2D(
            [], [], ls="none", marker="*", color="#ff7f0e", mec="black", label="best subgoal y*"
        )
        if any(p.get("d_a", 0.0) > 0 for p in self.story.plans):
            d["segment"] = Line2D(
                [], [], color="#2ca02c", lw=6, alpha=0.3, label="consistent segment D_a*"
            )
        d["robot"] = Line2D(
            [],
            [],
            ls="none",
            marker="o",
            color="white",
            mec="black",
            label="robot (trail coloured as its lane)",
        )
        if self.story.observes:
            d["observe"] = Line2D(
                [], [], ls="none", marker="X", color="#e377c2", mec="black", label="observation"
            )

    def _frame_limits(self) -> None:
        """Keep every place the robot goes in view, with an equal aspect."""
        ax = self.ax
        pts = [p for mv in self.story.moves for p in mv.path] + [self.story.start]
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        xs = [x0, x1, *(p[0] for p in pts)]
        ys = [y0, y1, *(p[1] for p in pts)]
        pad = 0.04 * max(max(xs) - min(xs), max(ys) - min(ys), 1.0)
        ax.set_xlim(min(xs) - pad, max(xs) + pad)
        ax.set_ylim(min(ys) - pad, max(ys) + pad)
        ax.set_aspect("equal", adjustable="box")
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x (cm)", fontsize=8)
        ax.set_ylabel("y (cm)", fontsize=8)

    def _time_bar(self) -> None:
        """The two lanes (planning, acting) on the compressed time axis, and the cursor."""
        ax, s, w = self.bar, self.story, self.warp
        ax.set_xscale("function", functions=(w.forward, w.inverse))
        lanes = {"planning": 1.0, "acting": 0.0}
        drawn: dict[str, Patch] = {}

        def bar(lane: str, t0: float, t1: float, col: str, label: str) -> None:
            ax.broken_barh([(t0, t1 - t0)], (lanes[lane] - 0.35, 0.7), color=col, lw=0)
            drawn.setdefault(label, Patch(color=col, label=label))

        for p in (*s.plans, *s.pwa):
            bar("planning", p["t"], p["t"] + p["duration"], CASE_COLOURS[p["case"]], p["case"])
        for mv in s.moves:
            bar("acting", mv.t0, mv.t1, *move_style(mv))
        for ev in s.observes:
            bar("acting", ev["t"], ev["t"] + ev["duration"], *OBSERVE_COLOUR)
        if s.decided is not None:
            ax.axvline(s.decided["t"], color="black", ls="--", lw=1)
        for key, patch in drawn.items():
            label = CASE_LABELS[key] if key in CASE_LABELS else key
            self.drawn.setdefault(f"lane {key}", Patch(color=patch.get_facecolor(), label=label))
        self.veil = Rectangle((0.0, -0.6), s.end, 2.2, color="white", alpha=0.65, lw=0, zorder=3)
        ax.add_patch(self.veil)
        self.cursor = ax.axvline(0.0, color="#d62728", lw=1.5, zorder=4)
        ax.set_xlim(0.0, s.end)
        ax.set_ylim(-0.6, 1.6)
        ax.set_yticks(list(lanes.values()), list(lanes), fontsize=8)
        ax.xaxis.set_major_locator(FixedLocator(self._ticks()))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.xaxis.set_major_formatter(lambda v, pos: f"{v:.3g}")
        ax.tick_params(axis="x", labelsize=7)
        ax.set_xlabel(
            "time (s) — planning steps at one rate, the rest compressed (log)", fontsize=8
        )

    def _ticks(self) -> list[float]:
        """Tick times (s): milestones of the run, spaced at least 6 % of the bar apart."""
        s, w = self.story, self.warp
        marks = [0.0, s.end, *(c["t"] for c in s.commits), *(o["t"] for o in s.observes)]
        if s.decided is not None:
            marks.append(s.decided["t"])
        gap = 0.06 * float(w.u[-1])
        out: list[float] = []
        for t in sorted(set(marks), key=lambda v: (v not in (0.0, s.end), v)):
            if all(abs(float(w.forward(t)) - float(w.forward(o))) >= gap for o in out):
                out.append(t)
        return sorted(out)

    def draw(self, t: float) -> None:
        """Show the run at time ``t`` (s)."""
        s = self.story
        x = s.position(t)
        self.cursor.set_xdata([t, t])
        self.veil.set_x(t)
        self.veil.set_width(max(s.end - t, 0.0))
        # The latest planning state: FSS, pruned candidates, best subgoal, segment.
        observed = [o for o in s.observes if o["t"] + o["duration"] <= t]
        since = observed[-1]["t"] + observed[-1]["duration"] if observed else -math.inf
        steps = [e for e in (*s.plans, *s.commits) if since <= s.shown_at(e) <= t]
        decided = s.decided is not None and s.decided["t"] <= t
        lines = [f"t = {t:7.2f} s", self._doing(t, x)]
        if steps and not decided:
            last = steps[-1]
            fss = last["fss"]
            first = {tuple(q) for q in steps[0]["fss"]}
            gone = sorted(first - {tuple(q) for q in fss})
            self.fss.set_offsets(np.array(fss, dtype=float).reshape(-1, 2))
            self.pruned.set_offsets(np.array(gone, dtype=float).reshape(-1, 2))
            best = last.get("best_subgoal", last.get("subgoal"))
            self.best.set_offsets(np.array([best], dtype=float))
            seg = self._segment(last, t)
            self.segment.set_data(*seg)
            cost = last.get("best_cost", last.get("cost"))
            lines.append(f"FSS: {len(fss)} left, {len(gone)} pruned this episode")
            lines.append(f"best subgoal y* {_fmt(best)}, expected {cost:.1f} s")
        else:
            for art in (self.fss, self.pruned, self.best):
                art.set_offsets(np.zeros((0, 2)))
            self.segment.set_data([], [])
        self._trail(t, x)
        self._observations(t, lines)
        self._pwa(t, lines)
        if decided and s.decided is not None:
            lines.append(f"route decided: {s.decided['route']} at {s.decided['t']:.2f} s")
        if len(lines) > MAX_TEXT_LINES:
            lines = [*lines[: MAX_TEXT_LINES - 1], "…"]
        self.text.set_text("\n".join(lines))

    def _segment(self, step: dict[str, Any], t: float) -> tuple[list[float], list[float]]:
        """The consistent segment of the latest step while the robot acts while planning."""
        seg = consistent_segment(step)
        if seg is None or t > step["t"] + step["duration"]:
            return [], []
        (x0, y0), (x1, y1) = seg
        return [x0, x1], [y0, y1]

    def _doing(self, t: float, x: Point) -> str:
        """What the robot and the planner are doing at ``t`` (s)."""
        s = self.story
        mv = s.move_at(t)
        plan = next((p for p in s.plans if p["t"] <= t < p["t"] + p["duration"]), None)
        pwa = any(p["t"] <= t < p["t"] + p["duration"] for p in s.pwa)
        obs = any(o["t"] <= t < o["t"] + o["duration"] for o in s.observes)
        v = f"{mv.speed:.3g} cm/s" if mv is not None else "0 cm/s"
        if plan is not None:
            label = CASE_LABELS[plan["case"]]
            doing = f"{label}; v = {v}"
        elif mv is not None:
            doing = f"{ACT_COLOURS[mv.kind][1]}, v = {v}"
        elif obs:
            doing = "observing (standing)"
        else:
            doing = "at the destination" if t >= s.end else "standing"
        if pwa:
            doing += "\n  + planning while acting"
        colour = self._colour(mv, plan, obs)
        self.robot.set_offsets(np.array([x], dtype=float))
        self.robot.set_facecolors([colour])
        return f"now: {doing}"

    def _colour(self, mv: Move | None, plan: dict[str, Any] | None, obs: bool) -> str:
        if mv is not None:
            return move_style(mv)[0]
        if plan is not None:
            return CASE_COLOURS[plan["case"]]
        return OBSERVE_COLOUR[0] if obs else "white"

    def _trail(self, t: float, x: Point) -> None:
        segs, cols = [], []
        for mv in self.story.moves:
            if mv.t0 > t:
                break
            pts = mv.upto(t)
            col = move_style(mv)[0]
            for a, b in itertools.pairwise(pts):
                segs.append([a, b])
                cols.append(col)
        self.trail.set_segments(segs)
        self.trail.set_color(cols)

    def _observations(self, t: float, lines: list[str]) -> None:
        s = self.story
        seen = [o for o in s.observes if o["t"] <= t]
        self.obs.set_offsets(np.array([o["position"] for o in seen], dtype=float).reshape(-1, 2))
        for i, label in enumerate(self.obs_labels):
            label.set_visible(i < len(seen))
        if seen:
            lines.append("observations:")
            first = max(0, len(seen) - MAX_OBS_LINES)
            for i, o in enumerate(seen[first:], start=first + 1):
                after = self.believed[i - 1] if self.believed else ""
                lines.extend(_observation_lines(o, i, self.sensors, t, self.say, after))
                lines.extend(self._resumed(o, t))

    def _resumed(self, obs: dict[str, Any], t: float) -> list[str]:
        """Whether planning while acting had prepared the state an observation led to."""
        commit = self.story.commit_before(obs["t"])
        end = obs["t"] + obs["duration"]
        if obs.get("bin") is None or commit is None or t < end or not self.story.pwa_of(commit):
            return []
        key = state_key(obs["bin"])
        level = self.story.prepared(commit, end).get(key)
        if level is None:
            return [f"   state {key}: not prepared, planned anew"]
        return [f"   state {key}: resumes its planner prepared to level {level}"]

    def _pwa(self, t: float, lines: list[str]) -> None:
        """The states planning while acting prepares during the current action, by level."""
        commit = self.story.commit_before(t)
        steps = [p for p in self.story.pwa_of(commit) if p["t"] <= t] if commit else []
        seen = commit is not None and any(
            commit["t"] <= o["t"] and o["t"] + o["duration"] <= t for o in self.story.observes
        )
        if not steps or seen:  # after its observation, the observation's lines say what came of it
            return
        states: dict[str, tuple[int, bool]] = {}
        for p in steps:
            done = p["t"] + p["duration"] <= t
            level = p["iteration"] if done else states.get(state_key(p["state"]), (-1, True))[0]
            states[state_key(p["state"])] = (level, done)
        lines.append(f"planning while acting: {len(states)} predicted states")
        for key, (level, done) in list(states.items())[:MAX_PWA_LINES]:
            status = f"level {level} prepared" if level >= 0 else "not yet prepared"
            lines.append(f"   state {key}: {status}{'' if done else ', planning…'}")
        if len(states) > MAX_PWA_LINES:
            lines.append(f"   … {len(states) - MAX_PWA_LINES} more")
