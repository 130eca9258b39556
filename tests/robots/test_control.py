"""The stop-at-target controller and the pose-versus-segment check (pure, no simulator).

The controller is integrated here as IR-SIM integrates a differential-drive
robot (Euler, position from the heading at the start of the step).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pacs import load_scenario
from pacs.core.geometry import Segment
from pacs.core.scene import Route, corridor, wall_scene
from pacs.domains import spec_of
from pacs.robots.control import (
    POS_TOL,
    Command,
    Limits,
    Pose,
    Velocity,
    braking_distance,
    control,
    next_speed,
    path_stray,
    route_path,
    segment_distance,
    stray,
)

GATE = Limits(speed=5.0, accel=10.0, turn_rate=1.0, turn_accel=2.0, dt=0.1)
DOORS = Limits(speed=50.0, accel=100.0, turn_rate=1.0, turn_accel=2.0, dt=0.1)


def drive(pose: Pose, cmd: Command | None, lim: Limits, steps: int = 20_000, stop_after=None):
    """Integrate the controller; the poses, velocities and whether the command finished."""
    vel = Velocity()
    poses, vels = [pose], [vel]
    for i in range(steps):
        if stop_after is not None and i == stop_after:
            cmd = None
        vel, done = control(pose, vel, cmd, lim)
        if done or (cmd is None and vel.at_rest):
            return poses, vels, True
        pose = Pose(
            pose.x + vel.v * math.cos(pose.heading) * lim.dt,
            pose.y + vel.v * math.sin(pose.heading) * lim.dt,
            pose.heading + vel.w * lim.dt,
        )
        poses.append(pose)
        vels.append(vel)
    return poses, vels, False


def along_track(p, seg: Segment) -> float:
    (ax, ay), (bx, by) = seg.start, seg.end
    n = math.dist(seg.start, seg.end)
    return ((p[0] - ax) * (bx - ax) + (p[1] - ay) * (by - ay)) / n


CASES = [
    (GATE, (0.0, 0.0, 0.0), (-150.0, 450.0), 5.0),
    (GATE, (-25.0, 225.0, 1.9), (-100.0, 375.0), 5.0),
    (GATE, (0.0, 0.0, 1.0), (0.37, 0.11), 5.0),  # shorter than any ramp
    (GATE, (0.0, 0.0, 3.0), (10.0, -3.0), 2.5),  # a slow Case 2a speed, a half turn first
    (DOORS, (0.0, 0.0, math.pi / 2), (0.0, 300.0), 50.0),
    (DOORS, (0.0, 300.0, math.pi / 2), (600.0, 100.0), 50.0),
]


@pytest.mark.parametrize(("lim", "start", "target", "speed"), CASES)
def test_move_towards_stops_at_its_target_within_the_limits(lim, start, target, speed) -> None:
    poses, vels, done = drive(Pose(*start), Command(target, speed), lim)
    assert done, "the command never finished"
    end = poses[-1].point
    assert math.dist(end, target) <= POS_TOL
    seg = Segment(start[:2], target)
    length = math.dist(start[:2], target)
    assert max(along_track(p.point, seg) for p in poses) <= length + POS_TOL  # no overshoot
    assert stray([p.point for p in poses], seg) <= 1e-6  # on the straight line
    assert max(v.v for v in vels) <= speed + 1e-9
    assert min(v.v for v in vels) >= 0.0  # never reverses
    assert max(abs(v.w) for v in vels) <= lim.turn_rate + 1e-9
    dv = np.diff([v.v for v in vels]) / lim.dt
    dw = np.diff([v.w for v in vels]) / lim.dt
    assert np.all(np.abs(dv) <= lim.accel * (1 + 1e-9))
    assert np.all(np.abs(dw) <= lim.turn_accel * (1 + 1e-9))


def test_a_long_straight_move_takes_the_ideal_time_plus_one_ramp() -> None:
    poses, _, done = drive(Pose(0.0, 0.0, 0.0), Command((500.0, 0.0), 5.0), GATE)
    took = (len(poses) - 1) * GATE.dt
    # accelerating and braking each cost half a ramp over the ideal 100 s
    assert done and 100.0 + GATE.ramp - 0.15 <= took <= 100.0 + GATE.ramp + 0.25


def test_a_robot_told_to_stop_comes_to_rest_on_its_segment_before_the_target() -> None:
    target = (-150.0, 450.0)
    for k in (3, 25, 200, 900):
        poses, _, done = drive(
            Pose(0.0, 0.0, math.atan2(450.0, -150.0)), Command(target, 5.0), GATE, stop_after=k
        )
        assert done
        seg = Segment((0.0, 0.0), target)
        assert stray([p.point for p in poses], seg) <= 1e-6
        assert max(along_track(p.point, seg) for p in poses) <= math.dist((0, 0), target)


def test_braking_distance_is_what_braking_covers() -> None:
    for v in (0.0, 0.3, 1.0, 4.99, 5.0, 50.0):
        poses, _, _ = drive(Pose(0.0, 0.0, 0.0), None, GATE)  # at rest: nothing
        assert poses == [Pose(0.0, 0.0, 0.0)]
        x, speed = 0.0, v
        while speed > 0:
            speed = max(speed - GATE.accel * GATE.dt, 0.0)
            x += speed * GATE.dt
        assert braking_distance(v, GATE.accel, GATE.dt) == pytest.approx(x, abs=1e-12)


def test_next_speed_keeps_a_stop_possible_and_brakes_when_too_fast() -> None:
    s = next_speed(10.0, 5.0, 5.0, GATE.accel, GATE.dt)
    assert s * GATE.dt + braking_distance(s, GATE.accel, GATE.dt) <= 10.0
    assert next_speed(1e9, 0.0, 5.0, GATE.accel, GATE.dt) == pytest.approx(1.0)  # ramping
    assert next_speed(0.01, 5.0, 5.0, GATE.accel, GATE.dt) == pytest.approx(4.0)  # hard brake


@pytest.mark.parametrize(
    ("pose", "vel", "cmd"),
    [
        (Pose(math.nan, 0.0, 0.0), Velocity(3.0, 0.0), Command((10.0, 0.0), 5.0)),
        (Pose(0.0, 0.0, 0.0), Velocity(3.0, 0.0), Command((math.inf, 0.0), 5.0)),
        (Pose(0.0, 0.0, 0.0), Velocity(3.0, 0.0), Command((10.0, 0.0), math.nan)),
    ],
)
def test_a_value_that_is_not_finite_brakes(pose, vel, cmd) -> None:
    out, done = control(pose, vel, cmd, GATE)
    assert not done and out.v == pytest.approx(2.0) and math.isfinite(out.w)


def test_a_new_direction_while_moving_brakes_along_the_old_heading_first() -> None:
    out, _ = control(Pose(0.0, 0.0, 0.0), Velocity(5.0, 0.0), Command((0.0, 100.0), 5.0), GATE)
    assert out == Velocity(4.0, 0.0)


def test_stray_is_the_distance_to_the_segment() -> None:
    seg = Segment((0.0, 0.0), (10.0, 0.0))
    assert segment_distance((5.0, 3.0), seg) == 3.0
    assert segment_distance((13.0, 4.0), seg) == 5.0  # past the end: to the end
    assert segment_distance((-3.0, 4.0), seg) == 5.0
    assert segment_distance((1.0, 1.0), Segment((0.0, 0.0), (0.0, 0.0))) == math.sqrt(2.0)
    assert stray([(1.0, 0.0), (5.0, 0.2), (9.0, -0.1)], seg) == pytest.approx(0.2)
    assert stray([], seg) == 0.0
    assert stray([(1.0, math.nan)], seg) == math.inf
    path = ((0.0, 0.0), (10.0, 0.0), (10.0, 10.0))
    assert path_stray([(10.5, 5.0), (5.0, -0.25)], path) == pytest.approx(0.5)
    assert path_stray([(0.0, 2.0)], ((0.0, 0.0),)) == 2.0


def test_route_path_drives_the_drawn_route_and_reports_the_charged_length() -> None:
    """The gate route goes on square to the wall: no exit point, G then D."""
    s = load_scenario("miura-shirai")
    scene = spec_of(s).scene(s, {"width": 61.0})
    at = (-25.0, 225.0)
    waypoints, drawn, charged = route_path(scene, at, "gate")
    assert waypoints == (s.gate, s.destination)  # G is 30 + 10 cm before the wall
    assert charged == pytest.approx(math.dist(at, s.gate) + 200.0) == drawn
    waypoints, drawn, charged = route_path(scene, s.gate, "gate")
    assert waypoints == (s.destination,) and drawn == charged == pytest.approx(200.0)
    waypoints, drawn, charged = route_path(scene, at, "detour")
    assert waypoints[-1] == s.destination and charged > drawn  # schematic
    assert charged == pytest.approx(math.dist(at, s.detour_entrance) + s.detour_length)


@pytest.mark.parametrize("start", [(0.0, 0.0), (0.0, 800.0)])
def test_a_route_that_turns_beyond_its_opening_leaves_it_square_first(start) -> None:
    """An exit point 2·(25 + 10) cm beyond the front point, on the side away from the
    start, before the route turns; charged as the planner charges it: to the front
    point, then the route's length."""
    gate, turn, goal = (0.0, 400.0), (300.0, 550.0), (0.0, 700.0)
    route = Route("gate", (gate, turn, goal), math.dist(gate, turn) + math.dist(turn, goal))
    long_way = Route("fallback", corridor((500.0, start[1]), goal), 1500.0)
    points = (("start", start), ("destination", goal))
    scene = wall_scene([("gate", gate, 90.0)], 50.0, points, [route], long_way)
    away = 1.0 if start[1] < gate[1] else -1.0
    (opening,) = scene.openings
    assert opening.centre == pytest.approx((0.0, 400.0 + away * 35.0))
    at = (0.0, 300.0 if away > 0 else 500.0)
    waypoints, drawn, charged = route_path(scene, at, "gate")
    assert waypoints[0] == gate and waypoints[1] == pytest.approx((0.0, 400.0 + away * 70.0))
    assert waypoints[2:] == (turn, goal)
    assert charged == pytest.approx(100.0 + route.length) and drawn > charged
