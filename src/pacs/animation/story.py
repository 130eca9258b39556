"""A trial's trace sorted out for drawing, and the compressed time it is shown in.

Pure (no matplotlib): :class:`Story` reads the trace's events (times in s,
positions in cm); :class:`TimeWarp` maps run time to display time so that the
planning steps are seen at one common rate and long drives are compressed.
"""

from __future__ import annotations

import bisect
import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pacs.core.geometry import Point
from pacs.core.registry import OpeningBelief, Presentation
from pacs.core.trace import Trial

#: Share of the display time given to the intervals in which the planner works (if compressed).
PLANNING_SHARE = 0.45
#: Offset (cm) of the schematic corridor of a long route leg, as :mod:`pacs.plotting` draws it.
CORRIDOR_DX, CORRIDOR_DY = 60.0, 40.0


class MoveKind(Enum):
    """What the robot's move was for."""

    PLANNING = "planning"  # acting while planning, at the case's speed
    FP = "fp"  # executing fp*: driving to the observation point
    ROUTE = "route"  # driving the decided route


@dataclass(frozen=True, slots=True)
class Move:
    """One move: from ``t0`` to ``t1`` (s) along ``path`` (cm) at ``speed`` (cm/s)."""

    t0: float
    t1: float
    path: tuple[Point, ...]
    speed: float
    kind: MoveKind
    case: str = ""  # the AWP case of a move made while planning

    def done(self, t: float) -> float:
        """The fraction of the move made by time ``t`` (s), in ``[0, 1]``."""
        return (
            1.0 if self.t1 <= self.t0 else min(1.0, max(0.0, (t - self.t0) / (self.t1 - self.t0)))
        )

    def at(self, t: float) -> Point:
        """Position (cm) at time ``t`` (s), clipped to the move."""
        return _along(self.path, self.done(t))

    def upto(self, t: float) -> list[Point]:
        """The path driven by time ``t`` (s), as a polyline."""
        end = self.at(t)
        f = self.done(t)
        lengths = np.cumsum([0.0, *(math.dist(a, b) for a, b in itertools.pairwise(self.path))])
        reached = f * lengths[-1]
        return [p for p, s in zip(self.path, lengths, strict=True) if s < reached] + [end]


def _along(path: tuple[Point, ...], f: float) -> Point:
    """The point a fraction ``f`` of the way along the polyline ``path``."""
    legs = [math.dist(a, b) for a, b in itertools.pairwise(path)]
    left = f * sum(legs)
    for (a, b), length in zip(itertools.pairwise(path), legs, strict=True):
        if left <= length and length > 0:
            g = left / length
            return (a[0] + g * (b[0] - a[0]), a[1] + g * (b[1] - a[1]))
        left -= length
    return path[-1]


def corridor(start: Point, end: Point) -> tuple[Point, ...]:
    """The schematic corridor of a long route leg (cm), as :mod:`pacs.plotting` draws it."""
    (sx, sy), (ex, ey) = start, end
    x, y = sx + CORRIDOR_DX, ey + CORRIDOR_DY
    return (start, (x, sy), (x, y), (ex + CORRIDOR_DX, y), end)


def consistent_segment(step: dict[str, Any]) -> tuple[Point, Point] | None:
    """The consistent segment ``D_a*`` (cm) of a planning step, if it allowed motion.

    From where the step began towards its best subgoal, ``d_a`` long (at most up
    to the subgoal); ``None`` for a commit or a step that allowed none (``d_a = 0``).
    """
    d_a = step.get("d_a", 0.0)
    if step["event"] != "plan" or d_a <= 0:
        return None
    (x0, y0), (bx, by) = step["position"], step["best_subgoal"]
    length = math.hypot(bx - x0, by - y0)
    f = min(d_a / length, 1.0) if length else 0.0
    return (x0, y0), (x0 + f * (bx - x0), y0 + f * (by - y0))


def beliefs_over(
    look: Presentation | None, scenario: Any, observes: Sequence[dict[str, Any]]
) -> list[dict[str, OpeningBelief]]:
    """What the domain's ``belief`` hook says of each opening before and after each
    observation of the trace (``1 + len(observes)`` mappings); empty without the hook."""
    if look is None or look.belief is None:
        return []
    seen: list[tuple[Point, Any]] = []
    out = [look.beliefs(scenario, seen) or {}]
    for ev in observes:
        seen.append(((float(ev["position"][0]), float(ev["position"][1])), ev.get("measurement")))
        out.append(look.beliefs(scenario, seen) or {})
    return out


def state_key(value: Any) -> str:
    """A trace value (a PWA state, an observation's bin) as a comparable text."""
    return json.dumps(value)


@dataclass(frozen=True, slots=True)
class Story:
    """The trace of one trial, sorted out for drawing (times in s, positions in cm).

    Attributes:
        start: the robot's first position.
        end: the time of the last thing that happens.
        plans: the planning steps of acting while planning (``plan`` events, not ``pwa``).
        pwa: the steps of planning while acting (``plan`` events of case ``pwa``).
        commits: the ``commit`` events.
        observes: the ``observe`` events.
        moves: the robot's moves.
        decided: the ``decide`` event, if any.
    """

    start: Point
    end: float
    plans: tuple[dict[str, Any], ...]
    pwa: tuple[dict[str, Any], ...]
    commits: tuple[dict[str, Any], ...]
    observes: tuple[dict[str, Any], ...]
    moves: tuple[Move, ...]
    decided: dict[str, Any] | None

    @classmethod
    def of(cls, trial: Trial) -> Story:
        """Read ``trial``'s trace.

        Raises:
            ValueError: the trace is empty, spans no time, or has a time or position
                that is not finite.
        """
        events = trial.events
        if not events:
            raise ValueError("the trace has no events: nothing to animate")
        for ev in events:
            vals = [ev["t"], *ev["position"], ev.get("duration", 0.0), *ev.get("to", ())]
            if not all(math.isfinite(v) for v in vals):
                raise ValueError(f"a {ev['event']} event has a time or position that is not finite")
        plans = tuple(e for e in events if e["event"] == "plan" and e["case"] != "pwa")
        plan_t = [p["t"] for p in plans]
        moves = []
        for e in events:
            if e["event"] != "move":
                continue
            a, b = (e["position"][0], e["position"][1]), (e["to"][0], e["to"][1])
            length = e["speed"] * e["duration"]
            schematic = e.get("route") and length > 1.01 * math.dist(a, b) + 1e-6
            kind = (
                MoveKind.ROUTE
                if e.get("route")
                else MoveKind.PLANNING
                if e.get("planning")
                else MoveKind.FP
            )
            case = ""
            if kind is MoveKind.PLANNING:  # the step it moves under: the latest begun
                i = bisect.bisect_right(plan_t, e["t"]) - 1
                case = plans[i]["case"] if i >= 0 else ""
            path = corridor(a, b) if schematic else (a, b)
            moves.append(Move(e["t"], e["t"] + e["duration"], path, e["speed"], kind, case))
        ends = [e["t"] + e.get("duration", 0.0) for e in events]
        if max(ends) <= 0.0:
            raise ValueError("the trace spans no time: nothing to animate")
        decided = next((e for e in events if e["event"] == "decide"), None)
        first = events[0]["position"]
        return cls(
            start=(first[0], first[1]),
            end=max(ends),
            plans=plans,
            pwa=tuple(e for e in events if e["event"] == "plan" and e["case"] == "pwa"),
            commits=tuple(e for e in events if e["event"] == "commit"),
            observes=tuple(e for e in events if e["event"] == "observe"),
            moves=tuple(moves),
            decided=decided,
        )

    def planning_intervals(self) -> list[tuple[float, float]]:
        """When the planner works (s): every planning step, of either kind."""
        return [(e["t"], e["t"] + e["duration"]) for e in (*self.plans, *self.pwa)]

    def shown_at(self, step: dict[str, Any]) -> float:
        """When a planning step's FSS and best subgoal are known (s).

        An initial FSS computation's are its result (known when it ends); a
        refinement iteration's and a commit's are those of the decision it starts from.
        """
        return step["t"] + step["duration"] if step.get("case") == "initial" else step["t"]

    def episodes(self) -> list[list[dict[str, Any]]]:
        """The planning steps and commits carrying an FSS, by episode (split at observations)."""
        ends = [o["t"] + o["duration"] for o in self.observes]
        out: dict[int, list[dict[str, Any]]] = {}
        for e in sorted((*self.plans, *self.commits), key=self.shown_at):
            out.setdefault(bisect.bisect_right(ends, self.shown_at(e)), []).append(e)
        return list(out.values())

    def prunes(self) -> bool:
        """Whether any episode's FSS loses a candidate it began with."""
        return any(
            {tuple(q) for q in ep[0]["fss"]} - {tuple(q) for q in e["fss"]}
            for ep in self.episodes()
            for e in ep
        )

    def commit_before(self, t: float) -> dict[str, Any] | None:
        """The latest ``commit`` event at or before ``t`` (s)."""
        return next((c for c in reversed(self.commits) if c["t"] <= t), None)

    def pwa_of(self, commit: dict[str, Any]) -> tuple[dict[str, Any], ...]:
        """The planning-while-acting steps run during the action ``commit`` committed to."""
        c0 = commit["t"]
        end = min((e["t"] for e in (*self.plans, *self.commits) if e["t"] > c0), default=math.inf)
        return tuple(p for p in self.pwa if c0 <= p["t"] < end)

    def prepared(self, commit: dict[str, Any], t: float) -> dict[str, int]:
        """Predicted state → the last level planning while acting finished for it by ``t``."""
        out: dict[str, int] = {}
        for p in self.pwa_of(commit):
            if p["t"] + p["duration"] <= t:
                out[state_key(p["state"])] = p["iteration"]
        return out

    def position(self, t: float) -> Point:
        """Where the robot is at time ``t`` (s)."""
        x = self.start
        for mv in self.moves:
            if mv.t0 > t:
                break
            x = mv.at(t)
        return x

    def move_at(self, t: float) -> Move | None:
        """The move in progress at time ``t`` (s), if any."""
        return next((mv for mv in self.moves if mv.t0 <= t < mv.t1), None)


# -- compressed time -----------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class TimeWarp:
    """A monotone map between run time ``t`` (s) and display time ``u`` (piecewise linear).

    Attributes:
        t: breakpoints in run time (s), increasing, from 0 to the end of the run.
        u: the display time at each breakpoint, increasing, from 0.
    """

    t: NDArray[np.float64]
    u: NDArray[np.float64]

    @classmethod
    def of(cls, story: Story, share: float = PLANNING_SHARE) -> TimeWarp:
        """Planning intervals at one rate; the others compressed so planning gets ``share``.

        An interval of ``L`` s in which the planner does not work is shown as
        ``c·(1 + ln(L/c))`` if ``L > c``, as ``L`` otherwise, with ``c`` (s) chosen
        by bisection so that planning takes ``share`` of the display time (or
        ``c`` = ∞, no compression, if planning takes at least that anyway).
        """
        cuts = {0.0, story.end}
        busy = story.planning_intervals()
        for a, b in busy:
            cuts |= {a, b}
        for ev in (*story.observes, *story.commits):
            cuts |= {ev["t"], ev["t"] + ev.get("duration", 0.0)}
        for mv in story.moves:
            cuts |= {mv.t0, mv.t1}
        t = np.array(sorted(c for c in cuts if 0.0 <= c <= story.end), dtype=np.float64)
        lengths = np.diff(t)
        mid = (t[:-1] + t[1:]) / 2.0
        planning = np.zeros(len(lengths), dtype=bool)
        for a, b in busy:
            planning |= (mid >= a) & (mid <= b)
        p_len = float(lengths[planning].sum())
        idle = lengths[~planning]

        def shown(c: float) -> NDArray[np.float64]:
            out = lengths.copy()
            long = ~planning & (lengths > c)
            out[long] = c * (1.0 + np.log(lengths[long] / c))
            return out

        total_idle = float(idle.sum())
        if p_len <= 0.0 or total_idle <= 0.0 or p_len / (p_len + total_idle) >= share:
            weights = lengths
        else:
            lo, hi = 1e-12, float(idle.max())
            for _ in range(100):
                c = math.sqrt(lo * hi)
                idle_shown = float(shown(c)[~planning].sum())
                lo, hi = (c, hi) if p_len / (p_len + idle_shown) > share else (lo, c)
            weights = shown(hi)
        u = np.concatenate([[0.0], np.cumsum(weights)])
        return cls(t, u)

    def forward(self, t: Any) -> NDArray[np.float64]:
        """Display time of run time ``t`` (s; array-like)."""
        return np.asarray(np.interp(t, self.t, self.u), dtype=np.float64)

    def inverse(self, u: Any) -> NDArray[np.float64]:
        """Run time (s) of display time ``u`` (array-like)."""
        return np.asarray(np.interp(u, self.u, self.t), dtype=np.float64)

    def frame_times(self, n: int, hold: int = 0) -> NDArray[np.float64]:
        """Run times (s) of ``n`` frames: ``n − hold`` evenly in display time, then the end."""
        moving = max(n - hold, 2)
        times = self.inverse(np.linspace(0.0, float(self.u[-1]), moving))
        return np.concatenate([times, np.full(n - moving, self.t[-1])])
