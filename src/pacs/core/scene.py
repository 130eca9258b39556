"""A domain's world as plain geometry: walls, openings, named points, routes.

Figures draw a domain with its own matplotlib code; a simulator that needs
walls to collide with (IR-SIM) and a recording that shows the map in another
tool (Foxglove) need the world as data instead. A domain's
:class:`~pacs.core.registry.Presentation` may give ``scene(scenario, truth)``
→ :class:`Scene`; everything here is a frozen value, in cm.

The worlds are partly schematic: a route's length beyond an opening, or the
long way round, is a number in the scenario, not a path through walls. A
scene says so: its ``routes`` are polylines to *draw*, each with the length
the planner charges for it, which may differ from the polyline's own length.

A body drives the drawing, so :func:`wall_scene` keeps the walls clear of it:
every point the planner can send the robot to, every move before the decision
and every drawn route is at least the robot's radius plus :data:`CLEARANCE`
from every wall, but for the passage through a passable opening itself (doors
spec §9, *The scene*). The planner never reads a scene.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from pacs.core.clearance import clear_pieces
from pacs.core.geometry import Point, convex_hull

__all__ = [
    "CLEARANCE",
    "CLEARANCE_TOL",
    "Opening",
    "Route",
    "Scene",
    "corridor",
    "truth_value",
    "wall_scene",
]

#: The margin (cm) a scene keeps, beyond the robot's radius, between every wall and
#: where the robot is sent (:func:`wall_scene`).
CLEARANCE = 10.0
#: Rounding allowed (cm) on that distance: a wall exactly at it stays.
CLEARANCE_TOL = 1e-6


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
    to the destination) and differs from it where the route is schematic:
    the long way round is charged more than its drawing, a door's route,
    drawn square through its door (:func:`wall_scene`), may be drawn longer.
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
        The wall's pieces between the openings' edges, in order along the wall,
        within ``span`` (an opening beyond the span's end does not extend it).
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
        if min(a, span[1]) > lo:
            pieces.append((at(lo), at(min(a, span[1]))))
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

    Each opening is given by its *front point* ``G`` (where the robot stands to
    measure it); the wall is drawn ``robot_width / 2 + CLEARANCE`` (cm) beyond
    the front points, on the side away from ``"start"``, so that a robot
    standing at ``G`` is :data:`CLEARANCE` from every wall whatever the
    opening's width. The wall's line is parallel to the line through the first
    front point and the one farthest from it (one opening: perpendicular to the
    direction from it to the destination). It reaches ``margin`` (cm) beyond
    every named point on one side, and on the other ends ``max(30 cm,
    robot_width)`` short of where ``long_way``'s drawn corridor crosses its
    line. An opening whose front point is more than 1 cm off that line gets a
    wall piece of its own, parallel, ``robot_width + margin`` either side.

    A route that starts at a front point is drawn square through its opening:
    ``G``, the exit point ``X = G + 2·(robot_width / 2 + CLEARANCE)·n`` (``n``
    the wall's unit normal away from the start), then the route's other points;
    ``X`` is left out when it lies on the route's first segment. Last, every
    wall is cut back where it comes closer than ``robot_width / 2 + CLEARANCE``
    to (a) the area the robot moves in before it decides: the convex hull of
    ``observation_area``, the front points, every named point but
    ``"destination"``, and ``long_way``'s first point; (b) any route from its
    exit point on, and the whole of ``long_way``; (c) a route's passage ``G X``
    through its opening, for the walls not cut for that opening (another
    opening's own piece). Only a passage through its own opening comes closer:
    to the opening's edges, half its width from the passage.

    Args:
        openings: ``(name, front point, true width)`` (cm; ``nan``: not known).
        robot_width: the robot's width (cm).
        points: named points, ``"start"`` and ``"destination"`` among them.
        routes: the routes after the openings (charged from their first point).
        long_way: the route round the wall's end.
        margin: how far the wall reaches beyond the named points (cm).
        priors: each opening's prior interval of widths (cm), in ``openings``' order.
        observation_area: the polygon the planner's observation points lie in (cm).
    """
    named = dict(points)
    fronts = [g for _, g, _ in openings]
    (gx, gy), (dx, dy) = fronts[0], named["destination"]
    norm = math.hypot(dx - gx, dy - gy) or 1.0
    along = ((dy - gy) / norm, -(dx - gx) / norm)
    far = max(fronts, key=lambda c: math.dist(c, (gx, gy)))
    if math.dist(far, (gx, gy)) > 1.0:  # several openings: the wall is parallel to their line
        fx, fy = far[0] - gx, far[1] - gy
        n = math.hypot(fx, fy)
        sign = 1.0 if fx * along[0] + fy * along[1] >= 0.0 else -1.0
        along = (sign * fx / n, sign * fy / n)
    normal = _away_from(named["start"], (dx, dy), (gx, gy), along)
    back = robot_width / 2.0 + CLEARANCE
    made = tuple(
        Opening(
            name, (g[0] + back * normal[0], g[1] + back * normal[1]), along, float(w),
            None if math.isnan(w) else bool(w > robot_width),
            None if priors is None else priors[k],
        )
        for k, (name, g, w) in enumerate(openings)
    )  # fmt: skip
    (ox, oy) = made[0].centre

    def coord(p: Point) -> float:
        return (p[0] - ox) * along[0] + (p[1] - oy) * along[1]

    def offset(p: Point) -> float:
        return (p[0] - ox) * along[1] - (p[1] - oy) * along[0]

    on_line = [k for k, o in enumerate(made) if abs(offset(o.centre)) <= 1.0]
    off_line = [k for k in range(len(made)) if k not in on_line]
    ts = [coord(p) for p in named.values()] + [coord(made[k].centre) for k in on_line]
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
    # Each group of wall pieces, with the openings it is cut for.
    groups = [(set(on_line), wall_with_openings([made[k] for k in on_line], span))]
    r = robot_width + margin
    groups += [({k}, wall_with_openings([made[k]], (-r, r))) for k in off_line]
    drawn, passages, beyond = _square_routes(routes, fronts, normal, 2.0 * back)
    area = convex_hull(
        [*observation_area, *fronts, long_way.points[0],
         *(p for name, p in points if name != "destination")]
    )  # fmt: skip
    keep_off = [area, *beyond, *itertools.pairwise(long_way.points)]
    walls: list[tuple[Point, Point]] = []
    for cut_for, pieces in groups:
        shapes = keep_off + [seg for k, seg in passages if k not in cut_for]
        for a, b in pieces:
            walls += clear_pieces(a, b, shapes, back - CLEARANCE_TOL)
    shown = tuple(observation_area)
    return Scene(tuple(walls), made, tuple(points), (*drawn, long_way), robot_width, shown)


def _away_from(start: Point, dest: Point, on: Point, along: Point) -> Point:
    """The unit normal of the line through ``on`` along ``along`` on the side away from
    ``start`` (towards ``dest`` when ``start`` is within 1 cm of the line)."""
    nx, ny = -along[1], along[0]
    side = (start[0] - on[0]) * nx + (start[1] - on[1]) * ny
    if abs(side) <= 1.0:
        side = -((dest[0] - on[0]) * nx + (dest[1] - on[1]) * ny)
    return (-nx, -ny) if side > 0.0 else (nx, ny)


def _square_routes(
    routes: Sequence[Route], fronts: Sequence[Point], normal: Point, depth: float
) -> tuple[list[Route], list[tuple[int, tuple[Point, Point]]], list[tuple[Point, Point]]]:
    """Routes drawn square through their openings (:func:`wall_scene`).

    Returns:
        ``(routes, passages, beyond)``: the routes as drawn; each passage ``G X``
        with its opening's index; every drawn segment from an exit point on.
    """
    drawn: list[Route] = []
    passages: list[tuple[int, tuple[Point, Point]]] = []
    beyond: list[tuple[Point, Point]] = []
    for route in routes:
        pts = route.points
        k = next((i for i, g in enumerate(fronts) if math.dist(g, pts[0]) <= 1.0), None)
        if k is None or len(pts) < 2:
            drawn.append(route)
            beyond += list(itertools.pairwise(pts))
            continue
        g = pts[0]
        x = (g[0] + depth * normal[0], g[1] + depth * normal[1])
        straight = _on_segment(x, g, pts[1])
        drawn.append(route if straight else Route(route.name, (g, x, *pts[1:]), route.length))
        passages.append((k, (g, x)))
        beyond += list(itertools.pairwise((x, *pts[1:])))
    return drawn, passages, beyond


def _on_segment(p: Point, a: Point, b: Point, tol: float = 1e-6) -> bool:
    """Whether ``p`` lies within ``tol`` (cm) of segment ``ab``."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    ll = ex * ex + ey * ey
    t = 0.0 if ll == 0.0 else max(0.0, min(1.0, ((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / ll))
    return math.dist(p, (a[0] + t * ex, a[1] + t * ey)) <= tol
