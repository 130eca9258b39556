"""Draw a recording (``pacs run --record run.mcap``) from its messages, as Foxglove would.

There is no Foxglove app here to take a screenshot in, so this reads the MCAP
file back (``mcap`` and its protobuf decoder, the ``record`` extra) and draws
what its messages say at one time: the 3D panel's scene from above (every
``foxglove.SceneUpdate`` topic replayed up to that time, deletions and
lifetimes applied; the robot's ``PoseInFrame`` and ``PosesInFrame``), a Plot
panel of the ``/belief/NAME`` intervals over the run and a Log panel of the
last ``/log`` lines. Nothing comes from pacs itself: only from the file.

Usage::

    pacs run --scenario building-small --mode both --seed 1 --record run.mcap
    python scripts/recording_picture.py run.mcap docs/figures/recording.png

``--at SECONDS`` picks the time shown (robot time; default: the last planning
step that shows a consistent segment, else the first planning step).
"""

from __future__ import annotations

import argparse
import json
import math
import textwrap
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.lines import Line2D
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

NS = 1_000_000_000
#: Log lines shown in the Log panel.
LOG_LINES = 9


def read(path: Path) -> list[tuple[str, int, Any]]:
    """Every message of ``path``: ``(topic, log time in ns, decoded body)``, by log time."""
    out = []
    decoders: dict[int, Any] = {}
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for schema, channel, msg in reader.iter_messages():
            if channel.message_encoding == "json":
                body: Any = json.loads(msg.data)
            else:
                if channel.id not in decoders:
                    decoders[channel.id] = DecoderFactory().decoder_for("protobuf", schema)
                body = decoders[channel.id](msg.data)
            out.append((channel.topic, msg.log_time, body))
    return out


def _ns(stamp: Any) -> int:
    return int(stamp.seconds) * NS + int(stamp.nanos)


def scene_at(messages: list[tuple[str, int, Any]], at: int) -> dict[str, dict[str, Any]]:
    """The entities of every ``SceneUpdate`` topic at ``at`` (ns): topic → id → entity."""
    topics: dict[str, dict[str, Any]] = {}
    for topic, t, body in messages:
        if t > at or not hasattr(body, "entities"):
            continue
        shown = topics.setdefault(topic, {})
        for d in body.deletions:
            if d.type == 1:  # ALL
                shown.clear()
            else:
                shown.pop(d.id, None)
        for e in body.entities:
            shown[e.id] = e
    for shown in topics.values():
        for key, e in list(shown.items()):
            life = _ns(e.lifetime)
            if life > 0 and _ns(e.timestamp) + life < at:
                del shown[key]
    return topics


def _rgba(c: Any) -> tuple[float, float, float, float]:
    return (c.r, c.g, c.b, c.a)


def draw_entity(ax: Any, e: Any, z: int) -> None:
    """One entity's lines, spheres, cubes and texts, seen from above (m)."""
    for line in e.lines:
        xs, ys = [p.x for p in line.points], [p.y for p in line.points]
        lw = max(0.8, 40.0 * line.thickness)
        if line.type == 2:  # LINE_LIST: pairs of points
            for i in range(0, len(xs) - 1, 2):
                ax.plot(xs[i : i + 2], ys[i : i + 2], color=_rgba(line.color), lw=lw, zorder=z)
        else:
            if line.type == 1:  # LINE_LOOP
                xs, ys = [*xs, xs[0]], [*ys, ys[0]]
            ax.plot(xs, ys, color=_rgba(line.color), lw=lw, zorder=z, solid_capstyle="butt")
    for s in e.spheres:
        ax.scatter(
            [s.pose.position.x], [s.pose.position.y], s=400 * s.size.x, color=_rgba(s.color),
            zorder=z + 1,
        )  # fmt: skip
    for c in e.cubes:
        ax.scatter(
            [c.pose.position.x], [c.pose.position.y], s=300 * c.size.x, marker="s",
            color=_rgba(c.color), zorder=z + 1,
        )  # fmt: skip
    for t in e.texts:
        ax.annotate(
            t.text, (t.pose.position.x, t.pose.position.y), fontsize=6.5, color=_rgba(t.color),
            zorder=z + 2,
        )  # fmt: skip


def legend_key(e: Any) -> Line2D:
    """A legend entry for entity ``e``: its id, in its first primitive's colour and shape."""
    if e.lines:
        return Line2D([], [], color=_rgba(e.lines[0].color), lw=5, label=e.id)
    marker, prims = ("o", e.spheres) if e.spheres else ("s", e.cubes)
    colour = _rgba(prims[0].color) if prims else (0, 0, 0, 1)
    return Line2D([], [], ls="none", marker=marker, color=colour, label=e.id)


def default_time(messages: list[tuple[str, int, Any]]) -> int:
    """The last planning step showing a consistent segment, else the first one (ns)."""
    steps = [(t, b) for topic, t, b in messages if topic == "/planner/fss" and b.entities]
    with_segment = [t for t, b in steps if any(e.id == "consistent segment" for e in b.entities)]
    if with_segment:
        return with_segment[-1]
    return steps[0][0] if steps else 0


def latest(messages: list[tuple[str, int, Any]], topic: str, at: int) -> Any:
    """The last message of ``topic`` at or before ``at`` (ns), or ``None``."""
    found = None
    for top, t, body in messages:
        if top == topic and t <= at:
            found = body
    return found


def draw(messages: list[tuple[str, int, Any]], at: int, out: Path) -> None:
    """The three panels at time ``at`` (ns) to ``out``."""
    fig = plt.figure(figsize=(12.0, 6.6), dpi=100, layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(1.25, 1.0), height_ratios=(1.0, 1.0))
    ax, plot, logs = (
        fig.add_subplot(grid[:, 0]),
        fig.add_subplot(grid[0, 1]),
        fig.add_subplot(grid[1, 1]),
    )
    order = {"/map": 1, "/openings": 3, "/planner/fss": 5}
    keys: list[Line2D] = []
    for topic, shown in sorted(scene_at(messages, at).items(), key=lambda kv: order.get(kv[0], 7)):
        for e in shown.values():
            draw_entity(ax, e, order.get(topic, 7))
            if topic == "/planner/fss":  # a key in the colour the file gives the entity
                keys.append(legend_key(e))
    whole = latest(messages, "/robot/path", math.inf)  # type: ignore[arg-type]
    so_far = latest(messages, "/robot/path", at)
    for path, style in (
        (whole, {"color": "#9467bd", "lw": 1, "ls": ":"}),
        (so_far, {"color": "#9467bd", "lw": 2}),
    ):
        if path is not None:
            ax.plot(
                [p.position.x for p in path.poses],
                [p.position.y for p in path.poses],
                zorder=8,
                **style,
            )
    pose = latest(messages, "/robot/pose", at)
    if pose is not None:
        p, q = pose.pose.position, pose.pose.orientation
        yaw = 2.0 * math.atan2(q.z, q.w)
        ax.annotate(
            "", (p.x + 0.35 * math.cos(yaw), p.y + 0.35 * math.sin(yaw)), (p.x, p.y),
            arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 1.5}, zorder=9,
        )  # fmt: skip
    keys += [
        Line2D([], [], color="#9467bd", lw=2, label="/robot/path (so far)"),
        Line2D([], [], color="#9467bd", lw=1, ls=":", label="/robot/path (whole run)"),
    ]
    ax.legend(handles=keys, fontsize=6.5, loc="lower left")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"3D panel from above, frame map, t = {at / NS:.2f} s", fontsize=9)
    # The Plot panel: each opening's belief over time.
    beliefs: dict[str, list[tuple[float, dict[str, Any]]]] = {}
    for topic, t, b in messages:
        if topic.startswith("/belief/"):
            beliefs.setdefault(b["opening"], []).append((t / NS, b))
    end = max(t for _, t, _ in messages) / NS
    if all("lo" in seq[0][1] for seq in beliefs.values()):
        _plot_intervals(plot, beliefs, end)
    else:
        _plot_values(plot, beliefs, end)
    plot.axvline(at / NS, color="grey", lw=1)
    plot.set_xlabel("t (s, robot time)")
    plot.legend(fontsize=6, loc="upper right")
    # The Log panel: the last lines at the time shown.
    lines = [(t, b) for topic, t, b in messages if topic == "/log" and t <= at][-LOG_LINES:]
    text = "\n".join(
        textwrap.shorten(f"{t / NS:8.3f}  {b.message}", 92, placeholder="…") for t, b in lines
    )
    logs.text(
        0.0,
        1.0,
        text,
        va="top",
        ha="left",
        family="monospace",
        fontsize=6.2,
        transform=logs.transAxes,
    )
    logs.set_axis_off()
    logs.set_title("Log panel: /log", fontsize=9)
    fig.suptitle("Drawn from the recording's messages (not a Foxglove screenshot)", fontsize=10)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)


def _plot_intervals(
    plot: Any, beliefs: dict[str, list[tuple[float, dict[str, Any]]]], end: float
) -> None:
    """``pacs.Belief`` messages: the interval of widths still possible, and the robot's width."""
    for i, (name, seq) in enumerate(sorted(beliefs.items())):
        ts = [t for t, _ in seq] + [end]
        lo = [b["lo"] for _, b in seq] + [seq[-1][1]["lo"]]
        hi = [b["hi"] for _, b in seq] + [seq[-1][1]["hi"]]
        colour = f"C{i}"
        plot.fill_between(
            ts, lo, hi, step="post", alpha=0.3, color=colour, label=f"{name}: widths still possible"
        )
        if seq[-1][1]["width"] is not None:
            plot.axhline(
                seq[-1][1]["width"], color=colour, ls=":", lw=1, label=f"{name}: true width"
            )
    if beliefs:
        robot = next(iter(beliefs.values()))[0][1]["robot_width"]
        plot.axhline(robot, color="black", ls="--", lw=1, label="robot width")
    plot.set_ylabel("width (m)")
    plot.set_title("Plot panel: /belief/NAME.lo and .hi", fontsize=9)


def _plot_values(
    plot: Any, beliefs: dict[str, list[tuple[float, dict[str, Any]]]], end: float
) -> None:
    """``pacs.OpeningBelief`` messages (a domain's belief hook): the number each follows."""
    for i, (name, seq) in enumerate(sorted(beliefs.items())):
        shown = [(t, b["value"]) for t, b in seq if b["value"] is not None]
        if shown:
            ts = [t for t, _ in shown] + [end]
            vs = [v for _, v in shown] + [shown[-1][1]]
            plot.step(ts, vs, where="post", color=f"C{i}", label=f"{name}: {seq[-1][1]['belief']}")
    plot.set_ylabel("belief (the hook's number)")
    plot.set_title("Plot panel: /belief/NAME.value", fontsize=9)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path, help="an MCAP file written by --record")
    parser.add_argument("out", type=Path, help="the picture (.png, .svg, …)")
    parser.add_argument("--at", type=float, help="robot time shown (s); default: see above")
    args = parser.parse_args(argv)
    messages = read(args.recording)
    at = default_time(messages) if args.at is None else round(args.at * NS)
    draw(messages, at, args.out)
    print(f"drew {args.recording} at t = {at / NS:.3f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
