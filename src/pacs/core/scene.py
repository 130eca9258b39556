"""A domain's world as plain geometry: walls, openings, named points, routes.

Figures draw a domain with its own matplotlib code; a simulator that needs
walls to collide with (IR-SIM) and a recording that shows the map in another
tool (Foxglove) need the world as data instead. A domain's
:class:`~pacs.core.registry.Presentation` may give ``scene(scenario, truth)``
→ :class:`Scene`; everything here is a frozen value, in cm.

The worlds are partly schematic: a route's length beyond an opening, or the
long way round, is a number in the scenario, not a path through walls. A
scene says so: its ``routes`` are polylines to *draw*, each with the length
the planner charges for it, which may exceed the polyline's own length.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from pacs.core.geometry import Point

__all__ = ["Opening", "Route", "Scene", "corridor", "truth_value", "wall_scene"]


@dataclass(frozen=True, slots=True)
class Opening:
    """An opening in a wall (a gate or a door) whose width the robot senses.

    Attributes:
        name: how the trace and the figures call it (``"gate"``, ``"door 1"``).
        centre: its centre (cm).
        along: unit vector along the wall.
        width: its true width (cm) in this trial; ``nan`` when not known.
        passable: whether the robot fits through (``None`` when not known).
        prior: the interval ``(lo, hi)`` (cm) of widths possible before any
            observation (``None`` when the domain does not say).
    """

    name: str
    centre: Point
    along: Point
    width: float
    passable: bool | None
    prior: tuple[float, float] | None = None

    def edges(self) -> tuple[Point, Point]:
        """The opening's two edges (cm); its centre twice when the width is unknown."""
        h = 0.0 if math.isnan(self.width) else self.width / 2.0
        (cx, cy), (ux, uy) = self.centre, self.along
        return (cx - h * ux, cy - h * uy), (cx + h * ux, cy + h * uy)


@dataclass(frozen=True, slots=True)
class Route:
    """A route to draw, and the length (cm) the planner charges for it.

    ``length`` equals the polyline's length where the route is real (a gate
    to the destination) and exceeds it where the route is schematic (the
    long way round).
    """

    name: str
    points: tuple[Point, ...]
    length: float

    @property
    def schematic(self) -> bool:
        """Whether the charged length differs from the polyline's by more than 1 cm."""
        drawn = sum(math.dist(a, b) for a, b in itertools.pairwise(self.points))
        return abs(drawn - self.length) > 1.0


@dataclass(frozen=True, slots=True)
class Scene:
    """One trial's world.

    Attributes:
        walls: wall segments ``(a, b)`` (cm), the openings already cut out.
        openings: the gates or doors, with this trial's true widths.
        points: named points (``"start"``, ``"destination"``, …).
        routes: the routes after an opening or round the walls.
        robot_width: the robot's width (cm): an opening is passable iff wider.
        observation_area: the polygon (cm) the planner's observation points lie in
            (empty when the domain does not say).
    """

    walls: tuple[tuple[Point, Point], ...]
    openings: tuple[Opening, ...]
    points: tuple[tuple[str, Point], ...]
    routes: tuple[Route, ...]
    robot_width: float
    observation_area: tuple[Point, ...] = ()

    def point(self, name: str) -> Point:
        """The named point ``name`` (raises ``KeyError``)."""
        return dict(self.points)[name]

    def bounds(self) -> tuple[Point, Point]:
        """``(lower-left, upper-right)`` of everything in the scene (cm)."""
        xs: list[float] = []
        ys: list[float] = []
        for a, b in self.walls:
            xs += [a[0], b[0]]
            ys += [a[1], b[1]]
        for p in [p for _, p in self.points] + [p for r in self.routes for p in r.points]:
            xs.append(p[0])
            ys.append(p[1])
        return (min(xs), min(ys)), (max(xs), max(ys))


def wall_with_openings(
    openings: Sequence[Opening], span: tuple[float, float]
) -> tuple[tuple[Point, Point], ...]:
    """The wall through collinear ``openings``, over ``span`` along it, with them cut out.

    Args:
        openings: openings sharing one ``along`` direction and one wall line.
        span: the wall's extent ``(lo, hi)`` (cm), measured along ``along``
            from the first opening's centre.

    Returns:
        The wall's pieces between the openings' edges, in order along the wall.
        An opening of unknown width cuts nothing.
    """
    if not openings:
        return ()
    o0 = openings[0]
    (cx, cy), (ux, uy) = o0.centre, o0.along

    def at(t: float) -> Point:
        return (cx + t * ux, cy + t * uy)

    def coord(p: Point) -> float:
        return (p[0] - cx) * ux + (p[1] - cy) * uy

    cuts = sorted((coord(a), coord(b)) for a, b in (o.edges() for o in openings))
    pieces: list[tuple[Point, Point]] = []
    lo = span[0]
    for a, b in cuts:
        if a > lo:
            pieces.append((at(lo), at(a)))
        lo = max(lo, b)
    if span[1] > lo:
        pieces.append((at(lo), at(span[1])))
    return tuple(pieces)


def truth_value(truth: Mapping[str, Any] | None, key: str, default: Any) -> Any:
    """``truth[key]`` when a trial's truth gives it, else ``default``."""
    return default if not truth or truth.get(key) is None else truth[key]


def corridor(entrance: Point, destination: Point) -> tuple[Point, ...]:
    """The long way round as the figures draw it: right of ``entrance``, up, to ``destination``."""
    (ex, ey), (dx, dy) = entrance, destination
    return ((ex, ey), (ex + 60.0, ey), (ex + 60.0, dy + 40.0), (dx + 60.0, dy + 40.0), (dx, dy))


def wall_scene(
    openings: Sequence[tuple[str, Point, float]],
    robot_width: float,
    points: Sequence[tuple[str, Point]],
    routes: Sequence[Route],
    long_way: Route,
    margin: float = 300.0,
    priors: Sequence[tuple[float, float]] | None = None,
    observation_area: Sequence[Point] = (),
) -> Scene:
    """One straight wall through ``openings`` that the long way round passes at its end.

    The wall runs through the first opening and the one farthest from it (one
    opening: perpendicular to the direction from it to the destination;
    ``points`` must name ``"destination"``). It
    reaches ``margin`` (cm) beyond every named point on one side, and on the
    other ends ``max(30 cm, robot_width)`` short of where ``long_way``'s drawn
    corridor crosses its line, so that a robot driving the corridor clears it.
    Openings off that line (more
    than 1 cm) get a wall stub of their own, ``robot_width + margin`` either side.

    Args:
        openings: ``(name, centre, true width)`` (cm; ``nan``: not known).
        robot_width: the robot's width (cm).
        points: named points, ``"destination"`` among them.
        routes: the routes after the openings.
        long_way: the route round the wall's end.
        margin: how far the wall reaches beyond the named points (cm).
        priors: each opening's prior interval of widths (cm), in ``openings``' order.
        observation_area: the polygon the planner's observation points lie in (cm).
    """
    named = dict(points)
    (gx, gy), (dx, dy) = openings[0][1], named["destination"]
    norm = math.hypot(dx - gx, dy - gy) or 1.0
    along = ((dy - gy) / norm, -(dx - gx) / norm)
    far = max((c for _, c, _ in openings), key=lambda c: math.dist(c, (gx, gy)))
    if math.dist(far, (gx, gy)) > 1.0:  # several openings: the wall is their line
        fx, fy = far[0] - gx, far[1] - gy
        n = math.hypot(fx, fy)
        sign = 1.0 if fx * along[0] + fy * along[1] >= 0.0 else -1.0
        along = (sign * fx / n, sign * fy / n)
    made = tuple(
        Opening(
            n, c, along, float(w), None if math.isnan(w) else bool(w > robot_width),
            None if priors is None else priors[k],
        )
        for k, (n, c, w) in enumerate(openings)
    )  # fmt: skip

    def coord(p: Point) -> float:
        return (p[0] - gx) * along[0] + (p[1] - gy) * along[1]

    def offset(p: Point) -> float:
        return (p[0] - gx) * along[1] - (p[1] - gy) * along[0]

    on_line = [o for o in made if abs(offset(o.centre)) <= 1.0]
    off_line = [o for o in made if abs(offset(o.centre)) > 1.0]
    ts = [coord(p) for p in named.values()] + [coord(o.centre) for o in on_line]
    # Where the corridor crosses the wall's line (its first segment whose ends lie on
    # both sides), else its second point's coordinate.
    pts = long_way.points
    cross = coord(pts[min(1, len(pts) - 1)])
    for a, b in itertools.pairwise(pts):
        fa, fb = offset(a), offset(b)
        if fa * fb <= 0.0 and fa != fb:
            s = fa / (fa - fb)
            cross = coord((a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])))
            break
    # A robot driving the corridor clears the wall's end by half its width.
    short = max(30.0, robot_width)
    if cross >= 0.0:
        span = (min(ts) - margin, cross - short)
    else:
        span = (cross + short, max(ts) + margin)
    walls = wall_with_openings(on_line, span)
    for o in off_line:
        r = robot_width + margin
        walls += wall_with_openings([o], (-r, r))
    area = tuple(observation_area)
    return Scene(walls, made, tuple(points), (*routes, long_way), robot_width, area)
