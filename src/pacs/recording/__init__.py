"""Runs recorded for Foxglove: a trial's trace and its world as one MCAP file.

:func:`record_run` writes what ``pacs run --record run.mcap`` and ``pacs live
--record run.mcap`` record (docs/recording.md), through ``foxglove-sdk`` (the
``record`` extra) and Foxglove's well-known schemas, so that the Foxglove app
opens the file as it is. Every topic is listed in :data:`TOPICS`.

Units: positions and lengths in metres (the trace's cm / 100, frame
:data:`~pacs.recording.entities.FRAME`, ``z = 0``), times in seconds; the
text of labels and log lines keeps the trace's cm. Time: a message's log
time is the run's robot time (the trace's ``t``, s) in nanoseconds after
:data:`EPOCH_NS`, so that the same seed gives the same messages; with one
compression thread the whole file is byte-identical for the same trace.

What is recorded is read from the trace (through :class:`~pacs.animation.story.Story`,
as the animation reads it) and from the domain's
:attr:`~pacs.core.registry.DomainSpec.scene` and
:attr:`~pacs.core.registry.Presentation.sensors` hooks (or its
:attr:`~pacs.core.registry.Presentation.belief` hook, for beliefs that are not
intervals of widths): nothing is recomputed by the planner.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import foxglove
from foxglove.channels import (
    LogChannel,
    PoseInFrameChannel,
    PosesInFrameChannel,
    SceneUpdateChannel,
)
from foxglove.mcap import MCAPWriteOptions
from foxglove.messages import Log, PoseInFrame, PosesInFrame, SceneUpdate
from mcap.reader import make_reader

from pacs.animation.story import Story, beliefs_over, consistent_segment
from pacs.core.config import PlanningConfig
from pacs.core.files import atomic_write
from pacs.core.geometry import M_PER_CM, Point
from pacs.core.registry import OpeningBelief, presentation_of, scene_of
from pacs.core.scene import Scene
from pacs.core.trace import Trial
from pacs.domains import planning_defaults, spec_of
from pacs.recording import entities as fx
from pacs.recording.logs import Sensors, known_at, log_level, log_text
from pacs.sensing import Belief

__all__ = ["EPOCH_NS", "TOPICS", "check_record_path", "record_run"]

#: Log time (ns since the Unix epoch) of the run's ``t = 0``: fixed, so that a run's
#: messages do not depend on when it was recorded.
EPOCH_NS = 0
#: Period (s of robot time) of the robot's pose while it moves, and the most poses
#: recorded (a longer run is sampled more sparsely).
POSE_PERIOD = 0.1
MAX_POSES = 20_000

#: Every topic: ``topic → (schema name, what it carries)``; ``NAME`` is an opening's
#: name with spaces as underscores (``/belief/door_1``).
TOPICS: dict[str, tuple[str, str]] = {
    "/map": ("foxglove.SceneUpdate", "walls, routes, observation area, named points; at t = 0"),
    "/openings": (
        "foxglove.SceneUpdate",
        "each gate or door across its true width, coloured by what its belief says, "
        "labelled with it; at t = 0 and when each observation ends",
    ),
    "/belief/NAME": (
        "pacs.Belief",
        "the interval of widths still possible (m): the prior narrowed by each "
        "measurement M ± e(y) (a domain with a belief hook: pacs.OpeningBelief, what "
        "the hook says); at t = 0 and when each observation ends",
    ),
    "/robot/pose": ("foxglove.PoseInFrame", f"the robot, every {POSE_PERIOD:g} s while it moves"),
    "/robot/path": ("foxglove.PosesInFrame", "the path driven so far; when each move ends"),
    "/planner/fss": (
        "foxglove.SceneUpdate",
        "each planning step's FSS, the candidates pruned this episode, the best subgoal "
        "and, while the robot acts while planning, the consistent segment D_a*",
    ),
    "/planner/step": ("pacs.PlanningStep", "each planning step's numbers (for the Plot panel)"),
    "/planner/pwa": ("pacs.PwaStep", "each step of planning while acting: predicted state, level"),
    "/log": ("foxglove.Log", "every trace event in words: decisions, moves, observations"),
}

_NUMBER = {"type": "number"}
#: JSON Schemas of the topics no well-known schema fits (numbers for the Plot panel).
SCHEMAS: dict[str, dict[str, Any]] = {
    "pacs.Belief": {
        "title": "pacs.Belief",
        "description": "An opening's belief: the widths still possible (m).",
        "type": "object",
        "properties": {
            "opening": {"type": "string"},
            "lo": _NUMBER,
            "hi": _NUMBER,
            "width": {"type": ["number", "null"], "description": "true width (m)"},
            "robot_width": _NUMBER,
            "status": {"type": "string", "enum": ["pass", "impassable", "undecided"]},
            "observations": {"type": "integer"},
        },
    },
    "pacs.OpeningBelief": {
        "title": "pacs.OpeningBelief",
        "description": "An opening's belief as its domain's belief hook says it.",
        "type": "object",
        "properties": {
            "opening": {"type": "string"},
            "belief": {"type": "string", "description": "the belief in words"},
            "value": {"type": ["number", "null"], "description": "a number to plot"},
            "status": {"type": "string", "enum": ["pass", "impassable", "undecided"]},
            "passable": {"type": ["boolean", "null"], "description": "the truth"},
            "observations": {"type": "integer"},
        },
    },
    "pacs.PlanningStep": {
        "title": "pacs.PlanningStep",
        "description": "One planning step (times in s, distances in m).",
        "type": "object",
        "properties": {
            "iteration": {"type": "integer"},
            "case": {"type": "string"},
            "nodes": {"type": "integer"},
            "duration": _NUMBER,
            "predicted": {"type": ["number", "null"]},
            "best_cost": {"type": ["number", "null"], "description": "expected cost (s)"},
            "d_a": _NUMBER,
            "d_all": _NUMBER,
            "candidates": {"type": "integer"},
            "best_subgoal": {"type": "object", "properties": {"x": _NUMBER, "y": _NUMBER}},
        },
    },
    "pacs.PwaStep": {
        "title": "pacs.PwaStep",
        "description": "One step of planning while acting (time in s).",
        "type": "object",
        "properties": {
            "state": {"type": "string", "description": "the predicted state, as JSON"},
            "level": {"type": "integer"},
            "nodes": {"type": "integer"},
            "duration": _NUMBER,
        },
    },
}

_CHANNELS: dict[type, Any] = {
    SceneUpdate: SceneUpdateChannel,
    PoseInFrame: PoseInFrameChannel,
    PosesInFrame: PosesInFrameChannel,
    Log: LogChannel,
}


@dataclass(frozen=True, slots=True)
class _Msg:
    """One message: log time (ns), order among equal times, topic, body, JSON schema."""

    ns: int
    rank: int
    topic: str
    body: Any
    schema: str = ""


def check_record_path(path: str | Path) -> None:
    """Refuse a recording path without the ``.mcap`` suffix Foxglove opens.

    Raises:
        ValueError: with a one-line reason.
    """
    suffix = Path(path).suffix.lower()
    if suffix != ".mcap":
        shown = f"not {suffix}" if suffix else "and this path has no suffix"
        raise ValueError(f"{path}: a recording is an MCAP file (.mcap), {shown}")


#: The latest robot time a recording can hold (s): its timestamps' seconds are 32-bit.
MAX_RECORD_SECONDS = 2**32 - 1


def _ns(t: float) -> int:
    """Robot time ``t`` (s), in ``[0, MAX_RECORD_SECONDS]`` (checked by :func:`_story`), in ns."""
    return EPOCH_NS + round(t * 1e9)


def _m(v: float) -> float:
    """A length in cm as metres."""
    return float(v) * M_PER_CM


def _num(v: Any) -> float | None:
    """A number for a JSON message: ``None`` for a missing or non-finite one (JSON has no NaN)."""
    return float(v) if v is not None and math.isfinite(v) else None


def _belief_msgs(scene: Scene, sensors: Sensors, observes: Sequence[dict[str, Any]]) -> list[_Msg]:
    """``/openings`` and ``/belief/NAME`` at 0 and as each observation ends."""
    truth = {o.name: o.width for o in scene.openings}
    now: dict[str, tuple[float, float]] = {
        o.name: o.prior for o in scene.openings if o.prior is not None
    }
    seen = dict.fromkeys(now, 0)
    out: list[_Msg] = []

    def emit(t: float) -> None:
        ns = _ns(t)
        shown = {
            name: (lo, hi, Belief(lo, hi).status(scene.robot_width).value)
            for name, (lo, hi) in now.items()
        }
        labels = {n: (st, f"W in [{lo:.1f}, {hi:.1f}] cm") for n, (lo, hi, st) in shown.items()}
        out.append(_Msg(ns, 1, "/openings", fx.opening_update(ns, scene.openings, labels)))
        for name, (lo, hi, status) in shown.items():
            w = truth.get(name, math.nan)
            body = {
                "opening": name, "lo": _m(lo), "hi": _m(hi),
                "width": None if math.isnan(w) else _m(w), "robot_width": _m(scene.robot_width),
                "status": status, "observations": seen[name],
            }  # fmt: skip
            topic = "/belief/" + name.replace(" ", "_")
            out.append(_Msg(ns, 1, topic, body, "pacs.Belief"))

    emit(0.0)
    for ev in observes:
        m = ev.get("measurement")
        values: list[Any] = list(m) if isinstance(m, list | tuple) else [m]
        y = (float(ev["position"][0]), float(ev["position"][1]))
        numbers = all(isinstance(v, int | float) for v in values)
        if numbers and len(values) == len(sensors):
            for (name, err), v in zip(sensors, values, strict=True):
                e = err(y)
                lo, hi = float(v) - e, float(v) + e
                if name in now and max(lo, now[name][0]) <= min(hi, now[name][1]):
                    lo, hi = max(lo, now[name][0]), min(hi, now[name][1])
                now[name] = (lo, hi)  # (an empty intersection: the latest measurement)
                seen[name] = seen.get(name, 0) + 1
        emit(known_at(ev))
    return out


def _hook_belief_msgs(
    scene: Scene, said: list[dict[str, OpeningBelief]], observes: Sequence[dict[str, Any]]
) -> list[_Msg]:
    """``/openings`` and ``/belief/NAME`` from the domain's ``belief`` hook: what it
    ``said`` of each opening at 0 and as each observation ends."""
    passable = {o.name: o.passable for o in scene.openings}
    out: list[_Msg] = []
    for n, (t, now) in enumerate(zip([0.0, *map(known_at, observes)], said, strict=True)):
        ns = _ns(t)
        labels = {name: (b.status, b.text) for name, b in now.items()}
        out.append(_Msg(ns, 1, "/openings", fx.opening_update(ns, scene.openings, labels)))
        for name, b in now.items():
            body = {
                "opening": name, "belief": b.text, "value": _num(b.value), "status": b.status,
                "passable": passable.get(name), "observations": n,
            }  # fmt: skip
            out.append(_Msg(ns, 1, "/belief/" + name.replace(" ", "_"), body, "pacs.OpeningBelief"))
    return out


def _pose_msgs(story: Story) -> list[_Msg]:
    """``/robot/pose`` every :data:`POSE_PERIOD` while moving, ``/robot/path`` after each move."""
    moving = sum(mv.t1 - mv.t0 for mv in story.moves)
    dt = max(POSE_PERIOD, moving / MAX_POSES)
    first = next((y for mv in story.moves if (y := fx.heading(mv.path, 0.0)) is not None), 0.0)
    samples: list[tuple[int, Point, float]] = [(_ns(0.0), story.start, first)]
    path: list[tuple[Point, float]] = [(story.start, first)]
    out = [_Msg(_ns(0.0), 1, "/robot/path", fx.poses_in_frame(_ns(0.0), path))]
    yaw = first
    for mv in story.moves:
        n = max(1, math.ceil((mv.t1 - mv.t0) / dt - 1e-9))
        for k in range(n + 1):
            t = mv.t0 + (mv.t1 - mv.t0) * k / n
            h = fx.heading(mv.path, mv.done(t) if k < n else 1.0)
            yaw = yaw if h is None else h
            sample = (_ns(t), mv.at(t), yaw)
            if samples[-1][0] == sample[0]:
                samples[-1] = sample  # a move begun where the last ended: its heading
            else:
                samples.append(sample)
        for i in range(1, len(mv.path)):
            leg = fx.heading(mv.path[i - 1 : i + 1], 1.0)
            path.append((mv.path[i], yaw if leg is None else leg))
        ns = _ns(mv.t1)
        out.append(_Msg(ns, 1, "/robot/path", fx.poses_in_frame(ns, path)))
    out += [_Msg(ns, 1, "/robot/pose", fx.pose_in_frame(ns, p, a)) for ns, p, a in samples]
    return out


def _planner_msgs(story: Story) -> list[_Msg]:
    """``/planner/fss``, ``/planner/step`` and ``/planner/pwa``."""
    out: list[_Msg] = []
    for ep in story.episodes():
        first = {tuple(q) for q in ep[0]["fss"]}
        for e in ep:
            ns = _ns(story.shown_at(e))
            pruned = sorted(first - {tuple(q) for q in e["fss"]})
            best = e["best_subgoal"] if "best_subgoal" in e else e["subgoal"]
            end = _ns(e["t"] + e.get("duration", 0.0))
            update = fx.planner_update(ns, e["fss"], pruned, best, consistent_segment(e), end - ns)
            out.append(_Msg(ns, 1, "/planner/fss", update))
    ends = [known_at(o) for o in story.observes]
    if story.decided is not None:
        ends.append(float(story.decided["t"]))
    for t in ends:  # what was planned before an observation or the decision no longer holds
        out.append(_Msg(_ns(t), 0, "/planner/fss", SceneUpdate(deletions=[fx.clear(_ns(t))])))
    for e in story.plans:
        best = e["best_subgoal"]
        body = {
            "iteration": e["iteration"], "case": str(e["case"]), "nodes": e["nodes"],
            "duration": e["duration"], "predicted": _num(e.get("predicted")),
            "best_cost": _num(e.get("best_cost")), "d_a": _m(e.get("d_a", 0.0)),
            "d_all": _m(e.get("d_all", 0.0)), "candidates": len(e["fss"]),
            "best_subgoal": {"x": _m(best[0]), "y": _m(best[1])},
        }  # fmt: skip
        out.append(_Msg(_ns(known_at(e)), 1, "/planner/step", body, "pacs.PlanningStep"))
    for e in story.pwa:
        body = {
            "state": json.dumps(e.get("state")), "level": e["iteration"], "nodes": e["nodes"],
            "duration": e["duration"],
        }  # fmt: skip
        out.append(_Msg(_ns(known_at(e)), 1, "/planner/pwa", body, "pacs.PwaStep"))
    return out


def _story(trial: Trial) -> Story | None:
    """The trace sorted out, or ``None`` for one with nothing to show in time.

    Raises:
        ValueError: an event with a time or position that is not finite.
    """
    for ev in trial.events:
        vals = [ev["t"], *ev["position"], ev.get("duration", 0.0), *ev.get("to", ())]
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"a {ev['event']} event has a time or position that is not finite")
        t, end = ev["t"], ev["t"] + ev.get("duration", 0.0)
        if not (0.0 <= t and end <= MAX_RECORD_SECONDS):  # every message's time lies inside
            raise ValueError(
                f"cannot hold robot time {t if t < 0 else end:.6g} s: a recording's times run "
                f"from 0 to {MAX_RECORD_SECONDS} s (the trace, written first, has the whole run)"
            )
    try:
        return Story.of(trial)
    except ValueError:  # no events, or none spanning time
        return None


def messages(trial: Trial, scenario: Any = None) -> list[_Msg]:
    """Every message of ``trial``'s recording, in the order written (by log time)."""
    look = presentation_of(scenario)
    sensors: Sensors = look.sensors(scenario) if look and look.sensors else []
    story = _story(trial)
    out: list[_Msg] = []
    scene = scene_of(scenario, trial.truth)
    if scene is not None:
        out.append(_Msg(_ns(0.0), 0, "/map", fx.map_update(_ns(0.0), scene)))
        observes = story.observes if story else ()
        said = beliefs_over(look, scenario, observes)
        if said:
            out += _hook_belief_msgs(scene, said, observes)
        else:
            out += _belief_msgs(scene, sensors, observes)
    if story is not None:
        out += _pose_msgs(story) + _planner_msgs(story)
    for ev in trial.events:
        ns = _ns(known_at(ev))
        log = Log(
            timestamp=fx.stamp(ns), level=log_level(ev), message=log_text(ev, sensors),
            name=f"pacs.{ev['event']}",
        )  # fmt: skip
        out.append(_Msg(ns, 1, "/log", log))
    order = sorted(range(len(out)), key=lambda i: (out[i].ns, out[i].rank, i))
    return [out[i] for i in order]


def _metadata(trial: Trial, scenario: Any, planning: PlanningConfig | None) -> dict[str, str]:
    """The run's parameters as the MCAP file's ``pacs`` metadata record.

    ``planning`` (default: the scenario file's) gives ``clock``, ``node_time`` (s/node),
    ``workers``, ``share_searches`` and ``prune_by_bound``.
    """
    meta = {"mode": trial.mode, "seed": str(trial.seed)}
    if scenario is not None and presentation_of(scenario) is not None:
        meta |= {"scenario": str(scenario.name), "domain": spec_of(scenario).name}
        planning = planning or planning_defaults(scenario)
    if planning is not None:
        meta |= {f.name: str(getattr(planning, f.name)) for f in dataclasses.fields(planning)}
    meta |= {
        "truth": json.dumps(trial.truth), "route": trial.route,
        "t_decide": repr(trial.t_decide), "t_arrive": repr(trial.t_arrive),
        "units": "m and s; labels and log text in cm", "epoch_ns": str(EPOCH_NS),
    }  # fmt: skip
    return meta


def record_run(
    trial: Trial, path: str | Path, scenario: Any = None, planning: PlanningConfig | None = None
) -> dict[str, int]:
    """Write ``trial``'s recording to ``path`` (``.mcap``), whole or not at all.

    Args:
        trial: the run (simulated or live).
        path: the output file, written through a temporary file renamed onto it.
        scenario: the run's scenario (its domain gives the map and the sensing
            errors); ``None``: no map, openings or beliefs.
        planning: the run's planning configuration (clock, ``τ``, …), kept in the
            file's metadata (default: the scenario file's).

    Returns:
        The number of messages of each topic.

    Raises:
        ValueError: a bad suffix, a trace with a time or position that is not finite,
            or a writer that dropped messages.
        OSError: the file cannot be written (a full disk); nothing is left at ``path``.
    """
    check_record_path(path)
    msgs = messages(trial, scenario)
    meta = _metadata(trial, scenario, planning)
    counts: dict[str, int] = {}
    # Written in memory first: the SDK reports a failing write once per message on
    # stderr rather than raising, so the disk is written by atomic_write, whose
    # OSError (a full disk) says what went wrong, and no half-written file stays.
    buf = io.BytesIO()
    ctx = foxglove.Context()
    channels: dict[str, Any] = {}
    # One compression thread: the same messages give the same bytes.
    options = MCAPWriteOptions(compression_threads=0)
    with foxglove.open_mcap(buf, context=ctx, writer_options=options) as w:
        w.write_metadata("pacs", meta)
        for m in msgs:
            ch = channels.get(m.topic)
            if ch is None:
                ch = channels[m.topic] = _channel(ctx, m)
            ch.log(m.body, log_time=m.ns)
            counts[m.topic] = counts.get(m.topic, 0) + 1
    data = buf.getvalue()
    _check_written(data, counts)
    atomic_write(Path(path), data)
    return counts


def _check_written(data: bytes, counts: dict[str, int]) -> None:
    """Read the file's summary back: every message logged must be in it.

    Raises:
        ValueError: the writer dropped messages (it says so only on stderr).
    """
    summary = make_reader(io.BytesIO(data)).get_summary()
    stats = summary.statistics if summary is not None else None
    got: dict[str, int] = {}
    if summary is not None and stats is not None:
        got = {summary.channels[i].topic: n for i, n in stats.channel_message_counts.items()}
    if got != {t: n for t, n in counts.items() if n}:
        lost = sum(counts.values()) - sum(got.values())
        raise ValueError(f"the MCAP writer lost {lost} of {sum(counts.values())} messages")


def _channel(ctx: foxglove.Context, m: _Msg) -> Any:
    """The channel of ``m``'s topic: a well-known schema's, or JSON with its JSON Schema."""
    if m.schema:
        data = json.dumps(SCHEMAS[m.schema]).encode("utf-8")
        schema = foxglove.Schema(name=m.schema, encoding="jsonschema", data=data)
        return foxglove.Channel(m.topic, schema=schema, message_encoding="json", context=ctx)
    return _CHANNELS[type(m.body)](m.topic, context=ctx)
