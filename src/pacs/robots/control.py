"""The stop-at-target controller of a differential-drive robot, and the checks on it.

Pure functions over frozen values, in the scenario's units (cm, s, rad): the
simulator (:mod:`pacs.robots.irsim`) converts to its own at its boundary.

The controller drives the ideal robot's straight lines with a body that
cannot change speed at once. A command ``move_towards(target, speed)`` is
executed in three phases, one velocity ``(v, ω)`` per fixed step ``dt``:

1. *turn* in place until the heading points at the target (within
   :data:`ALIGN_TOL`), the robot at rest;
2. *drive* straight, correcting the heading, at the largest speed from which
   it can still stop at the target: every step's speed ``s`` satisfies
   ``s·dt + B(s) ≤ remaining`` where ``B`` is the distance braking at the
   acceleration limit takes in discrete steps (:func:`braking_distance`), so
   braking at any moment stops before the target;
3. *arrive* within :data:`POS_TOL` of it, at rest.

A command received while moving in another direction first brakes along the
current heading (the robot never reverses). Because of (2), a robot told to
stop anywhere on a commanded segment comes to rest on that segment: this is
what keeps it inside the consistent segment of model §6 although it cannot
stop instantly.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from pacs.core.geometry import Point, Segment
from pacs.core.motion import Pose
from pacs.core.scene import Scene

__all__ = [
    "ALIGN_TOL",
    "POS_TOL",
    "Command",
    "Limits",
    "Pose",
    "Velocity",
    "braking_distance",
    "control",
    "next_speed",
    "path_stray",
    "route_path",
    "segment_distance",
    "stray",
]

#: Heading error (rad) under which a robot at rest starts driving.
ALIGN_TOL = 1e-4
#: Distance (cm) to the target under which the robot has arrived.
POS_TOL = 1e-3
#: Heading error (rad) over which a moving robot brakes before turning.
DRIVE_TOL = 1e-3
#: Within this distance (cm) of the target the heading is held, not corrected.
HOLD_HEADING = 1.0


@dataclass(frozen=True, slots=True)
class Limits:
    """A differential-drive robot's limits and its controller's step.

    Attributes:
        speed: maximum linear speed (cm/s).
        accel: maximum linear acceleration and deceleration (cm/s²).
        turn_rate: maximum angular speed (rad/s).
        turn_accel: maximum angular acceleration (rad/s²).
        dt: the control and simulation step (s).
    """

    speed: float
    accel: float
    turn_rate: float
    turn_accel: float
    dt: float

    def __post_init__(self) -> None:
        values = (self.speed, self.accel, self.turn_rate, self.turn_accel, self.dt)
        if not all(math.isfinite(v) and v > 0.0 for v in values):
            raise ValueError(f"robot limits must be positive and finite: {values}")

    @property
    def ramp(self) -> float:
        """Time (s) to reach full speed from rest, ``speed / accel``."""
        return self.speed / self.accel


@dataclass(frozen=True, slots=True)
class Velocity:
    """Linear (cm/s, forward positive) and angular (rad/s, counter-clockwise) velocity."""

    v: float = 0.0
    w: float = 0.0

    @property
    def at_rest(self) -> bool:
        return self.v == 0.0 and self.w == 0.0


@dataclass(frozen=True, slots=True)
class Command:
    """Drive in a straight line to ``target`` (cm) at most at ``speed`` (cm/s), stop there."""

    target: Point
    speed: float


def braking_distance(v: float, accel: float, dt: float) -> float:
    """Distance (cm) covered braking from ``v`` (cm/s) at ``accel`` in steps of ``dt``.

    Each step first lowers the speed by ``accel·dt`` (not below 0), then moves
    at it for ``dt``: ``Σ_k max(v − k·accel·dt, 0)·dt``.
    """
    if v <= 0.0:
        return 0.0
    u = accel * dt
    n = math.ceil(v / u) - 1
    return dt * (n * v - u * n * (n + 1) / 2.0)


def next_speed(remaining: float, v: float, cap: float, accel: float, dt: float) -> float:
    """The next step's speed: the largest that can still stop within ``remaining`` (cm).

    The speed stays within ``accel·dt`` of ``v`` and in ``[0, cap]``; the largest
    ``s`` with ``s·dt + braking_distance(s) ≤ remaining`` is found by bisection
    (the left side grows with ``s``). When even the slowest allowed speed
    overruns (the robot was going too fast for this target), that speed: the
    robot brakes as hard as it can.
    """
    u = accel * dt
    lo, hi = max(v - u, 0.0), min(v + u, cap)
    if hi <= lo:
        return max(min(lo, cap), 0.0) if v - u > cap else lo

    def fits(s: float) -> bool:
        return s * dt + braking_distance(s, accel, dt) <= remaining

    if not fits(lo):
        return lo
    if fits(hi):
        return hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if fits(mid):
            lo = mid
        else:
            hi = mid
    return lo


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def _toward(w: float, goal: float, limit: float) -> float:
    """``goal`` if within ``limit`` of ``w``, else ``w`` moved ``limit`` towards it."""
    return goal if abs(goal - w) <= limit else w + math.copysign(limit, goal - w)


def _brake(vel: Velocity, lim: Limits) -> Velocity:
    return Velocity(
        max(vel.v - lim.accel * lim.dt, 0.0), _toward(vel.w, 0.0, lim.turn_accel * lim.dt)
    )


def control(pose: Pose, vel: Velocity, cmd: Command | None, lim: Limits) -> tuple[Velocity, bool]:
    """One step of the stop-at-target controller.

    Args:
        pose: the robot's pose now.
        vel: its velocity now (what the simulator reports).
        cmd: the motion command, or ``None`` to stop (brake to rest).
        lim: the robot's limits.

    Returns:
        The velocity for the next step, within the limits of ``vel``, and whether
        ``cmd`` is done (the robot at rest within :data:`POS_TOL` of its target).
        A value that is not finite anywhere brakes the robot.
    """
    finite = all(math.isfinite(c) for c in (pose.x, pose.y, pose.heading, vel.v, vel.w))
    if cmd is None or not finite:
        return _brake(vel, lim), False
    tx, ty = cmd.target
    cap = min(cmd.speed, lim.speed)
    if not (math.isfinite(tx) and math.isfinite(ty) and math.isfinite(cap)):
        return _brake(vel, lim), False
    dx, dy = tx - pose.x, ty - pose.y
    d = math.hypot(dx, dy)
    if d <= POS_TOL:
        out = _brake(vel, lim)
        return out, out.at_rest
    err = _wrap(math.atan2(dy, dx) - pose.heading)
    if vel.v > 0.0 and abs(err) > DRIVE_TOL and d > HOLD_HEADING:
        return _brake(vel, lim), False  # a new direction: stop first, never reverse
    if vel.v == 0.0 and abs(err) > ALIGN_TOL:
        # Turn in place, landing on the heading (the same rule as driving, in rad).
        rate = next_speed(
            abs(err), math.copysign(1.0, err) * vel.w, lim.turn_rate, lim.turn_accel, lim.dt
        )
        return Velocity(0.0, math.copysign(rate, err)), False
    ahead = d * math.cos(err)
    if ahead <= 0.0:
        return _brake(vel, lim), False  # past the target: stop (the checks see it)
    v = next_speed(ahead, vel.v, cap, lim.accel, lim.dt)
    want = 0.0 if d <= HOLD_HEADING else err / lim.dt
    w = _toward(vel.w, max(-lim.turn_rate, min(lim.turn_rate, want)), lim.turn_accel * lim.dt)
    return Velocity(v, w), False


def segment_distance(p: Point, seg: Segment) -> float:
    """Distance (cm) from ``p`` to the segment ``seg`` (to its point when degenerate)."""
    (ax, ay), (bx, by) = seg.start, seg.end
    vx, vy = bx - ax, by - ay
    n2 = vx * vx + vy * vy
    f = 0.0 if n2 == 0.0 else max(0.0, min(1.0, ((p[0] - ax) * vx + (p[1] - ay) * vy) / n2))
    return math.hypot(p[0] - (ax + f * vx), p[1] - (ay + f * vy))


def stray(points: list[Point], seg: Segment) -> float:
    """How far (cm) the farthest of ``points`` lies from ``seg``; 0 without points.

    A point that is not finite strays infinitely far.
    """
    worst = 0.0
    for p in points:
        if not (math.isfinite(p[0]) and math.isfinite(p[1])):
            return math.inf
        worst = max(worst, segment_distance(p, seg))
    return worst


def path_stray(points: list[Point], path: tuple[Point, ...]) -> float:
    """How far (cm) the farthest of ``points`` lies from the polyline ``path``.

    ``path`` of one point is that point; a point that is not finite strays
    infinitely far; 0 without points.
    """
    segs = [Segment(a, b) for a, b in itertools.pairwise(path)] or [Segment(path[0], path[0])]
    worst = 0.0
    for p in points:
        if not (math.isfinite(p[0]) and math.isfinite(p[1])):
            return math.inf
        worst = max(worst, min(segment_distance(p, s) for s in segs))
    return worst


def _polyline_length(points: tuple[Point, ...]) -> float:
    return sum(math.dist(a, b) for a, b in itertools.pairwise(points))


def route_path(scene: Scene, at: Point, route: str) -> tuple[tuple[Point, ...], float, float]:
    """The waypoints the robot drives for ``route`` from ``at`` after the decision.

    The scene's drawn polyline of ``route`` (which a scene drawn by
    :func:`~pacs.core.scene.wall_scene` takes square through its opening); a
    route the scene does not have is the straight line to the destination.

    Returns:
        ``(waypoints, drawn, charged)``: the waypoints in order (the first after
        ``at``), the length (cm) of the path from ``at`` through them, and the
        length the planner charges from ``at``: the straight line to the route's
        first point and the route's charged length (which a schematic route's
        drawing falls short of).
    """
    found = next((r for r in scene.routes if r.name == route), None)
    if found is None:
        dest = scene.point("destination")
        return (dest,), math.dist(at, dest), math.dist(at, dest)
    waypoints = found.points
    if math.dist(at, waypoints[0]) <= POS_TOL:
        waypoints = waypoints[1:]
    drawn = _polyline_length((at, *waypoints))
    return waypoints, drawn, math.dist(at, found.points[0]) + found.length
