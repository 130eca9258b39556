"""How figures show the gate world (its :class:`~pacs.core.registry.Presentation`).

The drawing needs matplotlib (the ``plotting`` extra); it is imported when a
figure is drawn, so that the domain itself does not need it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from pacs.core.drawing import draw_corridor, mark_points
from pacs.core.geometry import lattice_in_triangle
from pacs.core.scene import Route, Scene, corridor, truth_value, wall_scene
from pacs.gate.scenario import Scenario

__all__ = ["draw_gate_world", "run_title", "scene", "sensors"]


def draw_gate_world(ax: Any, s: Scenario, trial: Any, drawn: dict[str, Any]) -> None:
    """The gate world: triangle lattice, gate route, detour corridor, named points."""
    from matplotlib.lines import Line2D  # the plotting extra, needed only to draw
    from matplotlib.patches import Polygon

    tri = Polygon([s.start, s.gate, s.detour_entrance], closed=True, fc="#f4f1e8", ec="#b5a77a")
    ax.add_patch(tri)
    grid = lattice_in_triangle(s.start, s.gate, s.detour_entrance, s.planner.grid_spacing)
    ax.plot(grid[:, 0], grid[:, 1], ".", color="#c9bf9f", ms=3, zorder=1)
    # Routes: the gate route and the detour corridor (drawn schematically).
    ax.plot(*zip(s.gate, s.destination, strict=True), "-", color="#444", lw=1)
    drawn["gate route"] = Line2D([], [], color="#444", lw=1, label="gate route")
    draw_corridor(ax, s.detour_entrance, s.destination, f"detour corridor ({s.detour_length:g} cm)")
    drawn["detour"] = Line2D([], [], color="#444", ls=":", label="detour corridor (schematic)")
    mark_points(
        ax,
        [
            ("start", s.start, "o"),
            ("gate", s.gate, "s"),
            ("destination", s.destination, "*"),
            ("detour entrance", s.detour_entrance, "D"),
        ],
    )


def run_title(s: Scenario, trial: Any) -> str:
    """``p0 = …, mode M, seed N: W = … cm`` for a run's figure."""
    truth = f"W = {trial.truth['width']:.1f} cm"
    return f"p0 = {s.gate_width.p0:g}, mode {trial.mode}, seed {trial.seed}: {truth}"


def sensors(s: Scenario) -> list[tuple[str, Any]]:
    """The one sensed quantity: the gate's width, with error ``e(y)`` (cm)."""
    return [("gate", s.error)]


def scene(s: Scenario, truth: Mapping[str, Any] | None = None) -> Scene:
    """The gate world as geometry: a wall through the gate, the detour round its end.

    ``truth`` is a trial's ``{"width": W}`` (cm); without it the gate's width is unknown.
    """
    width = float(truth_value(truth, "width", math.nan))
    points = (
        ("start", s.start),
        ("gate", s.gate),
        ("destination", s.destination),
        ("detour entrance", s.detour_entrance),
    )
    gate_route = Route("gate", (s.gate, s.destination), math.dist(s.gate, s.destination))
    detour = Route("detour", corridor(s.detour_entrance, s.destination), s.detour_length)
    return wall_scene(
        [("gate", s.gate, width)], s.robot.width, points, [gate_route], detour,
        priors=[s.prior()], observation_area=(s.start, s.gate, s.detour_entrance),
    )  # fmt: skip
