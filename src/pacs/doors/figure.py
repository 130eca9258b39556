"""How figures show the doors world (its :class:`~pacs.core.registry.Presentation`).

The drawing needs matplotlib (the ``plotting`` extra); it is imported when a
figure is drawn, so that the domain itself does not need it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

from pacs.core.drawing import draw_corridor, mark_points
from pacs.core.geometry import convex_hull
from pacs.core.scene import Route, Scene, corridor, truth_value, wall_scene
from pacs.doors.model import make_points
from pacs.doors.scenario import DoorsScenario

__all__ = ["draw_doors_world", "run_title", "scene", "sensors"]


def draw_doors_world(ax: Any, s: DoorsScenario, trial: Any, drawn: dict[str, Any]) -> None:
    """The doors world: lattice, each door by its true width's status, routes, named points."""
    from matplotlib.lines import Line2D  # the plotting extra, needed only to draw

    pts = make_points(s).xy
    ax.plot(pts[:, 0], pts[:, 1], ".", color="#c9bf9f", ms=4, zorder=1)
    drawn["lattice"] = Line2D(
        [], [], ls="none", marker=".", color="#c9bf9f", label="observation points (lattice)"
    )
    widths = trial.truth.get("widths") or [math.nan] * s.k
    for k, (d, w) in enumerate(zip(s.doors, widths, strict=True)):
        ok = w > s.robot_width
        col = "#2ca02c" if ok else "#d62728" if math.isfinite(w) else "#7f7f7f"
        ax.plot(*zip(d.position, s.destination, strict=True), "--", color="#888", lw=0.8)
        ax.plot(*d.position, "s", color=col, ms=10, mec="black", zorder=5)
        status = "passable" if ok else "too narrow" if math.isfinite(w) else "unknown"
        ax.annotate(
            f"door {k + 1}\nW = {w:.1f} cm\n{status}\nroute {d.route_length:g} cm",
            d.position, textcoords="offset points", xytext=(0, 9), fontsize=7,
            ha="center", va="bottom",
        )  # fmt: skip
        key = "door ok" if ok else "door bad"
        drawn.setdefault(
            key,
            Line2D(
                [], [], ls="none", marker="s", color=col, mec="black",
                label=f"door, true width {'>' if ok else '≤'} robot width {s.robot_width:g} cm",
            ),
        )  # fmt: skip
    drawn["door route"] = Line2D(
        [], [], color="#888", ls="--", lw=0.8, label="door → D (schematic)"
    )
    draw_corridor(ax, s.fallback_entrance, s.destination, f"fallback ({s.fallback_length:g} cm)")
    drawn["fallback"] = Line2D([], [], color="#444", ls=":", label="fallback route (schematic)")
    mark_points(
        ax,
        [
            ("start", s.start, "o"),
            ("destination", s.destination, "*"),
            ("fallback entrance", s.fallback_entrance, "D"),
        ],
    )


def run_title(s: DoorsScenario, trial: Any) -> str:
    """``p0 = …, mode M, seed N: W = … cm`` (one value per door) for a run's figure."""
    p0 = ", ".join(f"{d.p0:g}" for d in s.doors)
    truth = "W = " + ", ".join(f"{w:.1f}" for w in trial.truth["widths"]) + " cm"
    return f"p0 = {p0}, mode {trial.mode}, seed {trial.seed}: {truth}"


def sensors(s: DoorsScenario) -> list[tuple[str, Any]]:
    """One sensed width per door, each with its error ``e_k(y)`` (cm)."""
    return [(f"door {k + 1}", functools.partial(s.error, k)) for k in range(s.k)]


def scene(s: DoorsScenario, truth: Mapping[str, Any] | None = None) -> Scene:
    """The doors world as geometry: one wall through the doors, the fallback round its end.

    ``truth`` is a trial's ``{"widths": [W_1, …]}`` (cm); without it the widths are unknown.
    """
    widths = truth_value(truth, "widths", [math.nan] * s.k)
    openings = [
        (f"door {k + 1}", d.position, float(w))
        for k, (d, w) in enumerate(zip(s.doors, widths, strict=True))
    ]
    points = (
        ("start", s.start),
        ("destination", s.destination),
        ("fallback entrance", s.fallback_entrance),
    )
    routes = [
        Route(name, (d.position, s.destination), d.route_length)
        for (name, _, _), d in zip(openings, s.doors, strict=True)
    ]
    fallback = Route("fallback", corridor(s.fallback_entrance, s.destination), s.fallback_length)
    # The hull of S and the door points, and of every observation point: the spec's
    # tolerance admits lattice points just outside a sliver of a hull (doors spec §4).
    pts = [(float(x), float(y)) for x, y in make_points(s).xy]
    hull = convex_hull([s.start, *(d.position for d in s.doors), *pts])
    return wall_scene(
        openings, s.robot_width, points, routes, fallback,
        priors=[s.prior(k) for k in range(s.k)],
        observation_area=[(float(x), float(y)) for x, y in hull],
    )  # fmt: skip
