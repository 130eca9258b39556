"""Each trace event as one line of Foxglove's ``Log``: what the scheduler did, in words.

The text uses the trace's units (positions and widths in cm, times in s), as
``pacs run`` prints them; the numbers of the other topics are in metres.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from foxglove.messages import LogLevel

from pacs.plotting import CASE_LABELS

__all__ = ["known_at", "log_level", "log_text"]

Sensors = list[tuple[str, Callable[[tuple[float, float]], float]]]


def known_at(ev: dict[str, Any]) -> float:
    """When an event's result is known (s): when it is recorded.

    An observation (its measurement), an initial FSS computation (its candidates)
    and a step of planning while acting (the level it prepared) when they end;
    every other event (a refinement iteration's decision, a move, a commit) when
    it begins.
    """
    ends = ev["event"] == "observe" or (
        ev["event"] == "plan" and ev.get("case") in ("initial", "pwa")
    )
    return float(ev["t"]) + (float(ev.get("duration", 0.0)) if ends else 0.0)


def _at(p: Any) -> str:
    return f"({float(p[0]):g}, {float(p[1]):g}) cm"


def _plan(ev: dict[str, Any]) -> str:
    work = f"{ev['nodes']} nodes in {ev['duration']:.4g} s"
    case = str(ev.get("case"))
    if case == "pwa":
        state = json.dumps(ev.get("state"))
        return f"planning while acting: state {state} to level {ev['iteration']} ({work})"
    fss = ev.get("fss", [])
    best = ev.get("best_subgoal")
    head = (
        "initial FSS computation"
        if case == "initial"
        else f"iteration {ev['iteration']}, {CASE_LABELS.get(case, f'case {case}')}"
    )
    parts = [f"{head}: {len(fss)} candidates"]
    if best is not None:
        parts.append(f"best subgoal {_at(best)}, expected cost {ev.get('best_cost', 0.0):.4g} s")
    if case not in ("initial", "stop") and ev.get("d_a", 0.0) > 0:
        parts.append(f"consistent segment D_a* {ev['d_a']:.4g} cm")
    if "moving_to" in ev:
        parts.append(f"moving towards {_at(ev['moving_to'])}")
    return ", ".join(parts) + f" ({work})"


def _move(ev: dict[str, Any]) -> str:
    why = (
        f"on route {ev['route']}"
        if ev.get("route")
        else "while planning"
        if ev.get("planning")
        else "to observe"
    )
    return (
        f"move {why} from {_at(ev['position'])} to {_at(ev['to'])} "
        f"at {ev['speed']:g} cm/s for {ev['duration']:.4g} s"
    )


def _observe(ev: dict[str, Any], sensors: Sensors) -> str:
    m = ev.get("measurement")
    values = list(m) if isinstance(m, list | tuple) else [m]
    y = (float(ev["position"][0]), float(ev["position"][1]))
    if len(sensors) == len(values) and all(isinstance(v, int | float) for v in values):
        said = ", ".join(
            f"{name}: M = {v:.1f} ± {err(y):.1f} cm"
            for (name, err), v in zip(sensors, values, strict=True)
        )
    else:
        said = f"M = {json.dumps(m)}"
    bin_ = f" (bin {json.dumps(ev['bin'])})" if "bin" in ev else ""
    took = f"{ev.get('duration', 0.0):g} s"
    return f"observed at {_at(y)} for {took}: {said} → {ev.get('outcome')}{bin_}"


def log_text(ev: dict[str, Any], sensors: Sensors) -> str:
    """One line saying what event ``ev`` of the trace was (cm, s)."""
    kind = ev["event"]
    if kind == "plan":
        return _plan(ev)
    if kind == "move":
        return _move(ev)
    if kind == "observe":
        return _observe(ev, sensors)
    if kind == "commit":
        what = "observe at" if ev.get("action") == "observe" else "take the route to"
        return f"commit: {what} {_at(ev['subgoal'])}, expected cost {ev.get('cost', 0.0):.4g} s"
    if kind == "decide":
        return f"route decided: {ev.get('route')} at {_at(ev['position'])}"
    if kind == "arrive":
        return f"arrived at {_at(ev['position'])} by {ev.get('route')}"
    if kind == "cancel":
        why = ev.get("reason") or ev.get("signal") or "by the user"
        return f"cancelled ({why}) at {_at(ev['position'])}; robot stopped"
    rest = {k: v for k, v in ev.items() if k not in ("t", "event")}
    return f"{kind}: {json.dumps(rest)}"


def log_level(ev: dict[str, Any]) -> LogLevel:
    """Debug for moves and planning while acting, a warning for a cancel, else info."""
    if ev["event"] == "move" or ev.get("case") == "pwa":
        return LogLevel.Debug
    if ev["event"] == "cancel":
        return LogLevel.Warning
    return LogLevel.Info
