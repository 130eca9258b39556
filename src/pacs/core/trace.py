"""A trial's metrics and its trace: one event schema for both timelines (model §9).

Events: ``plan`` (initial, iteration, pwa), ``move``, ``observe``, ``commit``,
``decide``, ``arrive`` (and, live, ``cancel``); each has ``t`` (s),
``event``, ``position`` (cm), then its own fields.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pacs.core.geometry import Point
from pacs.core.overlap import OverlapMotion
from pacs.core.scheduler import CASES, AnytimePlanner, Decision, PwaResult


@dataclass
class Trial:
    """Metrics and trace of one trial (model §9). Times in s, positions in cm."""

    mode: str
    seed: int
    truth: dict[str, Any]  # the domain's hidden truth as JSON fields, e.g. {"width": W}
    route: str = ""
    t_decide: float = math.nan
    t_arrive: float = math.nan
    planning_time: float = 0.0
    hidden_planning_time: float = 0.0
    stopped_planning_time: float = 0.0
    #: Robot seconds spent waiting for the agent's work outside planning steps (its
    #: decisions, predictions, interpretations, look-ups): 0 on the modelled clock.
    scheduler_time: float = 0.0
    nodes: int = 0
    observations: list[list[float]] = field(default_factory=list)
    cases: dict[str, int] = field(default_factory=lambda: dict.fromkeys(CASES, 0))
    pwa: dict[str, int] = field(
        default_factory=lambda: {"states_predicted": 0, "options_run": 0, "resumed": 0}
    )
    events: list[dict[str, Any]] = field(default_factory=list, repr=False)
    fallback: str = ""  # live runs: why the planner was abandoned, if it was
    cancelled: bool = False  # live runs: stopped by the user
    robot: dict[str, Any] = field(default_factory=dict)  # live runs: what a simulated robot did

    def summary(self) -> dict[str, Any]:
        """Every metric (the ``pacs run --json`` object), without the trace."""
        extra: dict[str, Any] = {}
        if self.fallback:
            extra["fallback"] = self.fallback
        if self.cancelled:
            extra["cancelled"] = True
        if self.mode == "overlap":
            extra["overlap"] = overlap_fields(self.events)
        if self.robot:
            extra["robot"] = self.robot
        if self.scheduler_time:
            extra["scheduler_time"] = self.scheduler_time
        return {
            "mode": self.mode,
            "seed": self.seed,
            **self.truth,
            "route": self.route,
            "t_decide": self.t_decide,
            "t_arrive": self.t_arrive,
            "planning_time": self.planning_time,
            "hidden_planning_time": self.hidden_planning_time,
            "stopped_planning_time": self.stopped_planning_time,
            "nodes": self.nodes,
            "observations": self.observations,
            "cases": dict(self.cases),
            "pwa": dict(self.pwa),
            **extra,
        }

    def trace_lines(self) -> list[str]:
        """The trace as JSON lines (deterministic)."""
        return [json.dumps(ev) for ev in self.events]

    def write_trace(self, path: str | Path) -> None:
        Path(path).write_text("".join(line + "\n" for line in self.trace_lines()), "utf-8")


def overlap_fields(events: list[dict[str, Any]]) -> dict[str, Any]:
    """What acting during the initial computations did (model §6.1), from the trace.

    Returns:
        ``initial``: initial FSS computations run while moving; ``hidden``: their
        time hidden by motion, ``Σ min(t_gen, D°/v)`` (s); ``segment_limited``:
        how many of them outlasted their segment (``v·t_gen > D°``); ``detour``:
        the distance the motion added (cm), ``Σ |x x'| + |x' y| − |x y|`` with
        ``x`` where a computation began, ``x'`` where the robot stopped and ``y``
        the best plan's first subgoal there.
    """
    out: dict[str, Any] = {"initial": 0, "hidden": 0.0, "segment_limited": 0, "detour": 0.0}
    for i, ev in enumerate(events):
        if ev["event"] != "plan" or ev.get("case") != "initial" or "moving_to" not in ev:
            continue
        out["initial"] += 1
        x, y = ev["position"], ev["best_subgoal"]
        nxt = events[i + 1] if i + 1 < len(events) else {}
        if nxt.get("event") == "move" and nxt.get("planning"):
            end, moving = nxt["to"], nxt["duration"]
            out["hidden"] += moving
            if moving < ev["duration"] - 1e-9:
                out["segment_limited"] += 1
            out["detour"] += math.dist(x, end) + math.dist(end, y) - math.dist(x, y)
    return out


def point_list(p: Point) -> list[float]:
    return [float(p[0]), float(p[1])]


def trace_event(t: float, event: str, position: Point, **fields: Any) -> dict[str, Any]:
    """One trace event: ``t``, ``event``, ``position``, then its own fields."""
    return {"t": t, "event": event, "position": point_list(position), **fields}


def initial_plan_fields(
    planner: AnytimePlanner, x: Point, nodes: int, dur: float, motion: OverlapMotion | None = None
) -> dict[str, Any]:
    """Trace fields of an initial FSS computation (after its pruning at ``x``).

    Run while moving (``motion``, model §6.1), ``x`` is where the robot is when it
    ends, ``d_a`` the distance the pre-FSS allowed and ``moving_to`` the target.
    """
    fields = {
        "iteration": 0,
        "nodes": nodes,
        "duration": dur,
        "case": "initial",
        "fss": [point_list(q) for q in planner.fss().tolist()],
        "best_subgoal": point_list(planner.best_target(x)),
        "d_a": 0.0 if motion is None else motion.distance,
        "d_all": 0.0,
        "predicted": dur,
        "best_cost": planner.best_cost(x),
    }
    if motion is not None:
        fields["moving_to"] = point_list(motion.target)
    return fields


def iteration_plan_fields(dec: Decision, iteration: int, nodes: int, dur: float) -> dict[str, Any]:
    """Trace fields of a refinement iteration run under decision ``dec``."""
    return {
        "iteration": iteration,
        "nodes": nodes,
        "duration": dur,
        "case": dec.case,
        "fss": [point_list(q) for q in dec.fss.tolist()],
        "best_subgoal": point_list(dec.target),
        "d_a": dec.d_a,
        "d_all": dec.d_all,
        "predicted": dec.t_exp,
        "best_cost": dec.best_cost,
    }


def pwa_plan_events(res: PwaResult, t0: float, x: Point) -> list[dict[str, Any]]:
    """Trace events of the work planning while acting did, from time ``t0``."""
    return [
        {
            "t": t0 + st.offset,
            "event": "plan",
            "position": point_list(x),
            "iteration": st.level,
            "nodes": st.nodes,
            "duration": st.duration,
            "case": "pwa",
            "state": st.key,
        }
        for st in res.steps
    ]


def move_event(
    t: float, start: Point, end: Point, speed: float, duration: float, **extra: Any
) -> dict[str, Any]:
    """A ``move`` event from ``start`` to ``end`` at ``speed`` (cm/s) for ``duration`` (s)."""
    return trace_event(
        t, "move", start, to=point_list(end), speed=speed, duration=duration, **extra
    )


def reduction(t_seq: float, t_mode: float) -> float:
    """Reduction (%) of ``t_mode`` over the sequential ``t_seq``: ``100 (t_seq − t)/t_seq``."""
    return 100.0 * (t_seq - t_mode) / t_seq
