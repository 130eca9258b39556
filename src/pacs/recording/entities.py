"""Foxglove's 3D primitives of a run: the map, the openings, the planner's state, poses.

Everything here turns plain values (positions in cm, as the trace and
:class:`~pacs.core.scene.Scene` give them) into Foxglove's well-known messages
in the frame :data:`FRAME`, in metres (:data:`M_PER_CM`), ``z = 0``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

from foxglove.messages import (
    Color,
    CubePrimitive,
    Duration,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    PoseInFrame,
    PosesInFrame,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from pacs.core.geometry import M_PER_CM, Point
from pacs.core.scene import Opening, Scene

#: The one coordinate frame of every message (Foxglove's 3D panel: display frame "map").
FRAME = "map"

#: Colours (r, g, b, a in [0, 1]).
WALL = (0.2, 0.2, 0.2, 1.0)
ROUTE = (0.35, 0.35, 0.35, 1.0)
SCHEMATIC = (0.6, 0.6, 0.6, 0.8)
AREA = (0.71, 0.65, 0.48, 1.0)
POINT = (0.1, 0.1, 0.1, 1.0)
FSS = (0.12, 0.47, 0.71, 1.0)
PRUNED = (0.6, 0.6, 0.6, 1.0)
BEST = (1.0, 0.5, 0.05, 1.0)
SEGMENT = (0.17, 0.63, 0.17, 0.5)
#: An opening's colour by what its belief says (:class:`pacs.sensing.Status` values).
STATUS = {
    "pass": (0.17, 0.63, 0.17, 1.0),
    "impassable": (0.84, 0.15, 0.16, 1.0),
    "undecided": (0.95, 0.7, 0.1, 1.0),
}

#: The longest an entity is shown (ns): a Duration holds at most 2³¹ − 1 seconds.
MAX_LIFETIME_NS = (2**31 - 1) * 1_000_000_000


def stamp(ns: int) -> Timestamp:
    """A Foxglove timestamp of ``ns`` nanoseconds since the epoch."""
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _colour(rgba: tuple[float, float, float, float]) -> Color:
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def point3(p: Point | Sequence[float]) -> Point3:
    """A point (cm) as a Foxglove point (m), on the floor."""
    return Point3(x=float(p[0]) * M_PER_CM, y=float(p[1]) * M_PER_CM, z=0.0)


def pose(p: Point | Sequence[float], yaw: float = 0.0) -> Pose:
    """A pose at ``p`` (cm), heading ``yaw`` (rad, anticlockwise from +x), in metres."""
    return Pose(
        position=Vector3(x=float(p[0]) * M_PER_CM, y=float(p[1]) * M_PER_CM, z=0.0),
        orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0)),
    )


def _line(
    points: Sequence[Point | Sequence[float]],
    rgba: tuple[float, float, float, float],
    thickness: float,
    kind: LinePrimitiveLineType = LinePrimitiveLineType.LineStrip,
) -> LinePrimitive:
    """A line (``thickness`` in m) through ``points`` (cm)."""
    return LinePrimitive(
        type=kind, thickness=thickness, points=[point3(p) for p in points], color=_colour(rgba)
    )


def _text(at: Point | Sequence[float], text: str, size: float = 0.18) -> TextPrimitive:
    """A label at ``at`` (cm), always facing the viewer, ``size`` m high."""
    x, y = float(at[0]), float(at[1])
    return TextPrimitive(
        pose=pose((x, y)), billboard=True, font_size=size, color=_colour(POINT), text=text
    )


def _spheres(
    points: Sequence[Sequence[float]], rgba: tuple[float, float, float, float], d: float
) -> list[SpherePrimitive]:
    """Spheres of diameter ``d`` (m) at ``points`` (cm)."""
    return [
        SpherePrimitive(pose=pose(p), size=Vector3(x=d, y=d, z=d), color=_colour(rgba))
        for p in points
    ]


def entity(ns: int, name: str, **primitives: object) -> SceneEntity:
    """A scene entity ``name`` at time ``ns`` in :data:`FRAME` (kept until replaced)."""
    return SceneEntity(timestamp=stamp(ns), frame_id=FRAME, id=name, **primitives)  # type: ignore[arg-type]


def _halfway(points: Sequence[Point]) -> Point:
    """The point half way along the polyline ``points`` (cm)."""
    legs = [math.dist(a, b) for a, b in itertools.pairwise(points)]
    left = sum(legs) / 2.0
    for (a, b), length in zip(itertools.pairwise(points), legs, strict=True):
        if left <= length and length > 0.0:
            f = left / length
            return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
        left -= length
    return points[-1]


def map_update(ns: int, scene: Scene) -> SceneUpdate:
    """The static world: walls, routes (schematic ones lighter), observation area, points."""
    walls = [p for wall in scene.walls for p in wall]
    entities = [
        entity(ns, "walls", lines=[_line(walls, WALL, 0.05, LinePrimitiveLineType.LineList)])
    ]
    for route in scene.routes:
        rgba = SCHEMATIC if route.schematic else ROUTE
        note = f"{route.name} ({'schematic, ' if route.schematic else ''}{route.length:g} cm)"
        mid = _halfway(route.points)
        drawn = {"lines": [_line(route.points, rgba, 0.02)], "texts": [_text(mid, note, 0.12)]}
        entities.append(entity(ns, f"route/{route.name}", **drawn))
    if scene.observation_area:
        area = _line(scene.observation_area, AREA, 0.015, LinePrimitiveLineType.LineLoop)
        entities.append(entity(ns, "observation area", lines=[area]))
    for name, p in scene.points:
        label = _text((p[0] + 20.0, p[1] - 20.0), name)
        entities.append(
            entity(ns, f"point/{name}", spheres=_spheres([p], POINT, 0.12), texts=[label])
        )
    return SceneUpdate(entities=entities)


def opening_update(
    ns: int, openings: Sequence[Opening], beliefs: dict[str, tuple[str, str]]
) -> SceneUpdate:
    """Each opening across its true width, coloured by its belief ``(status, words)``.

    The label is the opening's name and status, and the belief's words below
    (``W in [48.0, 66.0] cm``, ``P(open) = 0.82``) unless they are empty. An opening
    without a belief is drawn as undecided; one of unknown width as a small cube at
    its centre.
    """
    entities = []
    for o in openings:
        status, words = beliefs.get(o.name, ("undecided", ""))
        label = f"{o.name} ({status})" + (f"\n{words}" if words else "")
        (cx, cy), (ux, uy) = o.centre, o.along
        above = (cx - 40.0 * uy, cy + 40.0 * ux)  # beside the wall, on its left
        rgba = STATUS.get(status, STATUS["undecided"])
        if math.isnan(o.width):
            size = Vector3(x=0.1, y=0.1, z=0.1)
            shape: dict[str, object] = {
                "cubes": [CubePrimitive(pose=pose(o.centre), size=size, color=_colour(rgba))]
            }
        else:
            shape = {"lines": [_line(o.edges(), rgba, 0.1)]}
        entities.append(entity(ns, f"opening/{o.name}", texts=[_text(above, label)], **shape))
    return SceneUpdate(entities=entities)


def planner_update(
    ns: int,
    fss: Sequence[Sequence[float]],
    pruned: Sequence[Sequence[float]],
    best: Sequence[float],
    segment: tuple[Point, Point] | None,
    segment_ns: int,
) -> SceneUpdate:
    """One planning step: its FSS, the candidates pruned this episode, the best subgoal.

    The earlier step's entities are deleted first. ``segment`` (cm), the consistent
    segment ``D_a*``, is shown for ``segment_ns`` nanoseconds (the step's remaining time).
    """
    entities = [
        entity(ns, "fss", spheres=_spheres(fss, FSS, 0.1)),
        entity(ns, "best subgoal", spheres=_spheres([best], BEST, 0.2)),
    ]
    if pruned:
        d = Vector3(x=0.07, y=0.07, z=0.07)
        cubes = [CubePrimitive(pose=pose(p), size=d, color=_colour(PRUNED)) for p in pruned]
        entities.append(entity(ns, "pruned", cubes=cubes))
    if segment is not None and segment_ns > 0:
        life_ns = min(segment_ns, MAX_LIFETIME_NS)  # a Duration's seconds are 32-bit, signed
        life = Duration(sec=life_ns // 1_000_000_000, nsec=life_ns % 1_000_000_000)
        entities.append(
            entity(ns, "consistent segment", lifetime=life, lines=[_line(segment, SEGMENT, 0.12)])
        )
    return SceneUpdate(deletions=[clear(ns)], entities=entities)


def clear(ns: int) -> SceneEntityDeletion:
    """A deletion of every entity of the topic, at ``ns``."""
    return SceneEntityDeletion(timestamp=stamp(ns), type=SceneEntityDeletionType.All)


def heading(path: Sequence[Point], f: float) -> float | None:
    """The direction (rad) of the leg of polyline ``path`` at fraction ``f`` of its length.

    ``None`` when the path has no length.
    """
    legs = [math.dist(a, b) for a, b in itertools.pairwise(path)]
    total = sum(legs)
    if total <= 0.0:
        return None
    left = min(max(f, 0.0), 1.0) * total
    yaw = None
    for (a, b), length in zip(itertools.pairwise(path), legs, strict=True):
        if length > 0.0:
            yaw = math.atan2(b[1] - a[1], b[0] - a[0])
            if left <= length:
                break
        left -= length
    return yaw


def pose_in_frame(ns: int, p: Point, yaw: float) -> PoseInFrame:
    """The robot at ``p`` (cm) heading ``yaw`` (rad), at ``ns``."""
    return PoseInFrame(timestamp=stamp(ns), frame_id=FRAME, pose=pose(p, yaw))


def poses_in_frame(ns: int, points: Sequence[tuple[Point, float]]) -> PosesInFrame:
    """The path so far: ``(position in cm, heading in rad)`` at each vertex."""
    return PosesInFrame(
        timestamp=stamp(ns), frame_id=FRAME, poses=[pose(p, yaw) for p, yaw in points]
    )
