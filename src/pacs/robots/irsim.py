"""An IR-SIM differential-drive robot for ``pacs live --robot irsim``.

The world is the domain's :class:`~pacs.core.scene.Scene` for the trial's
drawn truth: every wall (the openings cut out at their true widths) is an
IR-SIM line obstacle, the robot a disc as wide as the scenario's robot,
starting at the scene's ``start`` facing its ``destination``. IR-SIM's
collision mode ``stop`` halts the robot where it touches a wall, so an
opening narrower than the robot cannot be passed: that is the simulator's
geometry, not a rule of ours.

Time: the simulator advances in fixed steps of ``dt`` robot seconds, locked
to the wall clock scaled by ``time_scale`` (as the ideal robot's): before the
robot is read or commanded, the world is stepped until its time reaches
``(wall seconds since the start) × time_scale``, the controller choosing each
step's velocity. :meth:`IrSimRobot.clock` is that simulator time. Between two
calls nothing changes the command, so stepping late gives the trajectory
stepping on time would; the planner's thread never waits on the simulator.

Units: cm, s and rad here, as everywhere in pacs; IR-SIM works in metres, and
:data:`M_PER_CM` converts at the one boundary (:meth:`IrSimRobot._step` and
:func:`world_config`).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pacs.core.geometry import M_PER_CM, Point, Segment
from pacs.core.motion import (
    DEFAULT_RAMP,
    DEFAULT_TURN_ACCEL,
    DEFAULT_TURN_RATE,
    IDEAL,
    Dynamics,
)
from pacs.core.robot import Robot, RouteDrive
from pacs.core.scene import Scene
from pacs.core.scheduler import Domain, Measurement
from pacs.robots.control import (
    POS_TOL,
    Command,
    Limits,
    Pose,
    Velocity,
    braking_distance,
    control,
    route_path,
    segment_distance,
)

__all__ = [
    "M_PER_CM",
    "IrSimConfig",
    "IrSimRobot",
    "IrSimUnavailable",
    "RobotCollision",
    "load_irsim",
    "world_config",
]


class IrSimUnavailable(RuntimeError):
    """IR-SIM is not installed (the ``sim`` extra)."""


@dataclass(frozen=True, slots=True)
class IrSimConfig:
    """The simulated robot's dynamics beyond the scenario's speed.

    The scenario's own ``[robot]`` limits (model §6.3: ``accel``, ``turn_rate``,
    ``turn_accel``) are the robot's; these stand for those it does not give, so
    that ``pacs run --robot dynamic`` simulates the same robot by default.

    Attributes:
        ramp: time (s) to reach the scenario's speed from rest; the acceleration
            limit is ``speed / ramp`` (cm/s²), braking alike.
        turn_rate: maximum angular speed (rad/s).
        turn_accel: maximum angular acceleration (rad/s²).
        dt: the simulator's and the controller's step (robot s).
        render: show IR-SIM's window (needs a display).
        keep_moving: the scheduler's account of braking (docs/model.md §6.2): the
            robot is not stopped between refinement iterations, and each AWP
            decision is made from where it would come to rest
            (:meth:`IrSimRobot.stopping_point`); without it, the robot brakes to
            rest at the end of every planning step, as the ideal robot stops.
    """

    ramp: float = DEFAULT_RAMP
    turn_rate: float = DEFAULT_TURN_RATE
    turn_accel: float = DEFAULT_TURN_ACCEL
    dt: float = 0.1
    render: bool = False
    keep_moving: bool = False

    def dynamics(self, speed: float, given: Dynamics = IDEAL) -> Dynamics:
        """The limits this robot drives with (cm/s², rad/s, rad/s²): ``given``'s finite
        ones, ``a = speed/ramp``, the turn rate and acceleration for the others."""
        return given.filled(Dynamics(speed / self.ramp, self.turn_rate, self.turn_accel))

    def limits(self, speed: float, given: Dynamics = IDEAL) -> Limits:
        """The controller's limits for a robot of maximum ``speed`` (cm/s).

        Args:
            speed: the top speed (cm/s).
            given: the scenario's limits; each finite one is kept.
        """
        d = self.dynamics(speed, given)
        return Limits(speed, d.accel, d.turn_rate, d.turn_accel, self.dt)


@dataclass(frozen=True, slots=True)
class RobotCollision:
    """Where and when the robot touched a wall.

    Attributes:
        t: simulator time (s).
        position: the robot's centre (cm).
        obstacles: the names of what it touched.
    """

    t: float
    position: Point
    obstacles: tuple[str, ...]

    def describe(self) -> str:
        """One line: ``collision with wall 2 at (x, y) cm, t = T s``."""
        what = ", ".join(self.obstacles) or "an obstacle"
        x, y = self.position
        return f"collision with {what} at ({x:.1f}, {y:.1f}) cm, t = {self.t:.2f} s"


def load_irsim(render: bool = False) -> Any:
    """The ``irsim`` module (optional extra ``sim``); raises :class:`IrSimUnavailable`.

    Importing IR-SIM picks an interactive matplotlib backend and prints what it
    could not load; that noise is swallowed, and unless ``render`` the backend is
    put back to Agg (headless).
    """
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            import irsim  # the optional extra, imported only when this robot is asked for
    except ImportError:
        raise IrSimUnavailable(
            "--robot irsim needs IR-SIM (pip install ir-sim, or install the checkout with "
            "its sim extra: pip install -e '.[sim]')"
        ) from None
    if not render:
        import matplotlib

        matplotlib.use("Agg")
    return irsim


def world_config(scene: Scene, limits: Limits, heading: float) -> dict[str, Any]:
    """The IR-SIM world of ``scene`` (its YAML as a mapping, in metres).

    Args:
        scene: the trial's world (cm).
        limits: the robot's limits (cm, s, rad).
        heading: the robot's initial heading (rad).
    """
    (x0, y0), (x1, y1) = scene.bounds()
    pad = 100.0 + scene.robot_width
    start = scene.point("start")
    return {
        "world": {
            "width": (x1 - x0 + 2 * pad) * M_PER_CM,
            "height": (y1 - y0 + 2 * pad) * M_PER_CM,
            "offset": [(x0 - pad) * M_PER_CM, (y0 - pad) * M_PER_CM],
            "step_time": limits.dt,
            "collision_mode": "stop",
        },
        "robot": [
            {
                "name": "pacs robot",
                "kinematics": {"name": "diff", "noise": False},
                "shape": {"name": "circle", "radius": scene.robot_width / 2.0 * M_PER_CM},
                "state": [start[0] * M_PER_CM, start[1] * M_PER_CM, heading],
                "vel_min": [0.0, -limits.turn_rate],
                "vel_max": [limits.speed * M_PER_CM, limits.turn_rate],
                # IR-SIM enforces the same limits (a little slack for rounding).
                "acce": [limits.accel * M_PER_CM * 1.001, limits.turn_accel * 1.001],
                "goal_threshold": POS_TOL * M_PER_CM,
            }
        ],
        "obstacle": [
            {
                "name": f"wall {i + 1}",
                "shape": {
                    "name": "linestring",
                    "vertices": [
                        [a[0] * M_PER_CM, a[1] * M_PER_CM],
                        [b[0] * M_PER_CM, b[1] * M_PER_CM],
                    ],
                },
                "state": [0.0, 0.0, 0.0],
                "static": True,
            }
            for i, (a, b) in enumerate(scene.walls)
        ],
    }


def _segments_distance(a: Point, b: Point, c: Point, d: Point) -> float:
    """The least distance (cm) between segments ``ab`` and ``cd``."""

    def orient(p: Point, q: Point, r: Point) -> float:
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return 0.0  # they cross
    ab, cd = Segment(a, b), Segment(c, d)
    return min(
        segment_distance(c, ab), segment_distance(d, ab),
        segment_distance(a, cd), segment_distance(b, cd),
    )  # fmt: skip


def swept_walls(scene: Scene, p: Point, q: Point) -> tuple[str, ...]:
    """The walls the robot's disc touches anywhere on its way from ``p`` to ``q`` (names)."""
    r = scene.robot_width / 2.0
    return tuple(
        f"wall {i + 1}"
        for i, (a, b) in enumerate(scene.walls)
        if _segments_distance(p, q, a, b) < r
    )


class IrSimRobot(Robot):
    """The :class:`pacs.core.robot.Robot` protocol on an IR-SIM differential-drive robot.

    Its measurements are the domain's, taken at the simulator's pose, with the
    draws in the domain's order (the truth first, then each observation's), as
    the ideal robot's: the same seed gives the same truth. IR-SIM's own noise is
    off, so the same seed and the same commands give the same poses.

    Its hooks: with ``config.keep_moving`` it keeps moving between refinement
    iterations, decides from its stopping point and brakes without waiting for
    rest (model §6.2); it drives the scene's drawing of the decided route and
    waits out what is schematic of it (:meth:`route_drive`); it reports its
    dynamics. The checks of its runs are :class:`pacs.robots.executor.IrSimCheck`.

    Args:
        domain: the world (speed, observation time, measurements).
        scene_of: the domain's scene for a trial's truth fields
            (``Presentation.scene`` with the scenario bound).
        rng: the trial's generator.
        time_scale: robot seconds per wall second.
        truth: fix the hidden truth (e.g. the gate width in cm).
        config: the dynamics beyond the scenario's speed.
        on_collision: called once (from the thread that stepped) when the robot
            first touches a wall.
    """

    def __init__(
        self,
        domain: Domain[Any, Any, Any],
        scene_of: Callable[[Mapping[str, Any] | None], Scene],
        rng: np.random.Generator,
        time_scale: float = 10.0,
        truth: Any = None,
        config: IrSimConfig | None = None,
        on_collision: Callable[[RobotCollision], None] | None = None,
    ) -> None:
        if not (math.isfinite(time_scale) and time_scale > 0):
            raise ValueError("time scale must be positive")
        self.domain = domain
        self.rng = rng
        self.scale = time_scale
        self.config = config or IrSimConfig()
        self.limits = self.config.limits(domain.body.speed, domain.body.dynamics)
        self.truth = domain.draw_truth(rng, truth)
        self.scene = scene_of(domain.truth_fields(self.truth))
        self.on_collision = on_collision
        irsim = load_irsim(self.config.render)
        start, dest = self.scene.point("start"), self.scene.point("destination")
        heading = math.atan2(dest[1] - start[1], dest[0] - start[0])
        self.env = _make_env(irsim, world_config(self.scene, self.limits, heading), self.config)
        self._body = self.env.robot
        self._lock = threading.RLock()
        self._t = 0.0
        self._steps = 0
        self._cmd: Command | None = None
        self._cmd_start: Point = start
        self._queue: list[Command] = []
        self._pose = Pose(start[0], start[1], heading)
        self._vel = Velocity()
        #: ``(t, x, y)`` after every step (s, cm).
        self.track: list[tuple[float, float, float]] = [(0.0, start[0], start[1])]
        self.collision: RobotCollision | None = None
        self.max_speed = 0.0  # cm/s, reached
        self.max_accel = 0.0  # cm/s², used
        self.max_command_stray = 0.0  # cm: farthest from a commanded straight line
        self.refused = 0  # commands with a value that is not finite
        self.route_charged = math.nan  # cm, the decided route as the planner charges it
        self.route_driven = math.nan  # cm, what the robot drives of it
        self._last_render = 0.0
        self._wall0 = time.perf_counter()

    # -- stepping ----------------------------------------------------------------------
    def _catch_up(self) -> None:
        """Step the world until its time reaches the scaled wall clock (lock held)."""
        target = (time.perf_counter() - self._wall0) * self.scale
        dt = self.limits.dt
        while self._t + dt <= target + 1e-12:
            self._step()
        if self.config.render:
            self._render()

    def _step(self) -> None:
        """One simulator step under the controller; the one place metres become cm.

        A robot at rest with nothing to do leaves the (static) world as it is: its
        step only advances time (IR-SIM's step costs about 0.2 ms of CPU, which
        at a large time scale would take the planner's share).
        """
        if self._cmd is None and self._vel.at_rest:
            self._steps += 1
            self._t = self._steps * self.limits.dt
            return
        out, done = control(self._pose, self._vel, self._cmd, self.limits)
        if done:
            self._cmd = self._queue.pop(0) if self._queue else None
            self._cmd_start = self._pose.point
        self.env.step(np.array([[out.v * M_PER_CM], [out.w]]))
        state = np.asarray(self._body.state, dtype=float).reshape(-1)
        vel = np.asarray(self._body.velocity, dtype=float).reshape(-1)
        before = self._vel.v
        self._pose = Pose(state[0] / M_PER_CM, state[1] / M_PER_CM, float(state[2]))
        self._vel = Velocity(float(vel[0]) / M_PER_CM, float(vel[1]))
        self._steps += 1
        self._t = self._steps * self.limits.dt
        self.track.append((self._t, self._pose.x, self._pose.y))
        self.max_speed = max(self.max_speed, self._vel.v)
        self.max_accel = max(self.max_accel, abs(self._vel.v - before) / self.limits.dt)
        if self._cmd is not None:
            seg = Segment(self._cmd_start, self._cmd.target)
            self.max_command_stray = max(
                self.max_command_stray, segment_distance(self._pose.point, seg)
            )
        if self.collision is None and bool(self._body.collision):
            names = tuple(sorted(str(o.name) for o in self._body.collision_obj))
            # IR-SIM holds the robot where it touched; its command stays unfinished.
            self.collision = RobotCollision(self._t, self._pose.point, names)
        elif self.collision is None:
            # IR-SIM checks the pose after the step only: a wall crossed between two
            # poses is found here, on the segment swept (so no speed steps over one).
            crossed = swept_walls(self.scene, self.track[-2][1:], self._pose.point)
            if crossed:  # reported where the step ended (the run stops the robot there)
                self.collision = RobotCollision(self._t, self._pose.point, crossed)
        if self.collision is not None and self.collision.t == self._t:
            if self.on_collision is not None:
                self.on_collision(self.collision)

    def _render(self) -> None:
        now = time.perf_counter()
        if now - self._last_render >= 0.05:
            self._last_render = now
            self.env.render(0.001)

    def mark(self) -> int:
        """A place in :attr:`track`, for :meth:`points_since`."""
        with self._lock:
            self._catch_up()
            return len(self.track) - 1

    def points_since(self, mark: int) -> list[Point]:
        """The robot's positions (cm) from ``mark`` on, after every step."""
        with self._lock:
            self._catch_up()
            return [(x, y) for _, x, y in self.track[mark:]]

    # -- pacs.core.robot.Robot --------------------------------------------------------
    def clock(self) -> float:
        with self._lock:
            self._catch_up()
            return self._t

    def position(self) -> Point:
        with self._lock:
            self._catch_up()
            return self._pose.point

    def heading(self) -> float:
        """The simulator's heading (rad)."""
        with self._lock:
            self._catch_up()
            return self._pose.heading

    def stopping_point(self, commit: bool = False) -> Point:
        """Where the robot comes to rest if it brakes now (cm): ahead by its braking distance.

        Exact for the controller's discrete braking along the current heading; the
        position itself when at rest or turning in place. With ``commit`` the robot
        is commanded to that point (it brakes to rest there unless a new command
        comes first), so that it does not pass it while a decision is made from it.
        """
        with self._lock:
            self._catch_up()
            p, v = self._pose, self._vel.v
            b = braking_distance(v, self.limits.accel, self.limits.dt)
            z = (p.x + b * math.cos(p.heading), p.y + b * math.sin(p.heading))
            if commit and self.collision is None:
                speed = self._cmd.speed if self._cmd is not None else self.limits.speed
                self._cmd, self._queue = Command(z, speed), []
                self._cmd_start = p.point
            return z

    def halt(self) -> None:
        """Start braking at the acceleration limit and return (the robot rests on its line)."""
        with self._lock:
            self._catch_up()
            self._cmd, self._queue = None, []

    def _command(self, targets: list[Point], speed: float) -> None:
        cmds = [Command((float(p[0]), float(p[1])), speed) for p in targets]
        with self._lock:
            self._catch_up()
            if self.collision is not None:
                return  # it stays where it touched the wall
            self._cmd, self._queue = cmds[0], cmds[1:]
            self._cmd_start = self._pose.point

    def move_towards(self, target: Point, speed: float) -> None:
        """Drive straight to ``target`` at most at ``speed`` (cm/s) and stop there by itself.

        A value that is not finite is refused: the robot stops instead.
        """
        if not (math.isfinite(target[0]) and math.isfinite(target[1]) and math.isfinite(speed)):
            self.refused += 1
            self.stop()
            return
        if speed < 0 or speed > self.domain.body.speed * (1 + 1e-9):
            raise ValueError(f"speed {speed} outside [0, max_speed]")
        self._command([target], speed)

    def follow(self, target: Point, length: float, speed: float) -> None:
        """Drive the scene's route that ends at ``target``, its drawn corridor, stopping there.

        The drawn polyline may be shorter than ``length`` (a schematic route): the
        robot drives what is drawn. Without such a route, the straight line.
        """
        here = self.position()
        route = next(
            (
                r
                for r in self.scene.routes
                if math.dist(r.points[-1], target) <= 1.0 and math.dist(r.points[0], here) <= 1.0
            ),
            None,
        )
        points = [target] if route is None else list(route.points[1:])
        self._command(points, min(speed, self.domain.body.speed))

    def stop(self) -> None:
        """Brake at the acceleration limit; returns once the robot is at rest.

        A robot moving on a commanded segment comes to rest on it (its controller
        keeps every speed one it can stop from before the target).
        """
        with self._lock:
            self._catch_up()
            self._cmd, self._queue = None, []
        deadline = time.perf_counter() + 10.0 + 2.0 * self.limits.ramp / self.scale
        while True:
            with self._lock:
                self._catch_up()
                if self._vel.at_rest or self.collision is not None:
                    return
            if time.perf_counter() > deadline:  # the simulator does not brake: say so
                raise RuntimeError("the simulated robot did not come to rest")
            time.sleep(max(self.limits.dt / self.scale / 2.0, 1e-4))

    def moving(self) -> bool:
        """Whether a command is still running (a robot stopped by a wall is still on it)."""
        with self._lock:
            self._catch_up()
            return self._cmd is not None or not self._vel.at_rest

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            end = time.perf_counter() + seconds / self.scale
            while (left := end - time.perf_counter()) > 0:
                time.sleep(min(left, 0.05))
                if self.config.render:
                    with self._lock:
                        self._catch_up()

    def observe(self) -> Measurement:
        """The domain's measurement at the simulator's pose (blocks for the observation time)."""
        pos = self.position()
        self.sleep(self.domain.body.observation_time)
        return self.domain.measure(pos, self.truth, self.rng)

    # -- the hooks of pacs.core.robot.Robot ---------------------------------------------
    @property
    def keeps_moving(self) -> bool:
        """``config.keep_moving``: not stopped between refinement iterations (model §6.2)."""
        return self.config.keep_moving

    def decision_point(self) -> Point:
        """Where the scheduler decides from: with ``keep_moving``, the stopping point.

        The robot is committed to it (it brakes to rest there unless the decision's
        command, issued a moment later, goes on in its direction).
        """
        if not self.config.keep_moving:
            return self.position()
        return self.stopping_point(commit=True)

    def brake(self) -> None:
        """Brake towards the stopping point, not waiting for rest (:meth:`halt`)."""
        self.halt()

    def route_drive(self, route: str, legs: Sequence[tuple[Point, float]]) -> RouteDrive:
        """Drive the scene's drawing of ``route`` (:func:`~pacs.robots.control.route_path`).

        A schematic route's charged length beyond its drawing is waited out at the
        destination at full speed, so that the arrival charges what the planner
        charges; both lengths (cm) are kept for the report.
        """
        waypoints, drawn, charged = route_path(self.scene, self.position(), route)
        self.route_charged, self.route_driven = charged, drawn
        speed = self.domain.body.speed
        rest = (charged - drawn) / speed if charged > drawn else 0.0
        return RouteDrive(tuple((p, None) for p in waypoints), rest)

    def drawn_truth(self) -> Any:
        """The truth drawn (or fixed) for the trial, which the scene shows."""
        return self.truth

    def close(self) -> None:
        """Release the simulator (its window, when rendered)."""
        with contextlib.suppress(Exception):
            self.env._env_param.logger.close()
        if self.config.render:
            with contextlib.suppress(Exception):
                import matplotlib.pyplot as plt

                plt.close("all")

    def report(self) -> dict[str, Any]:
        """What the robot did, for the trial summary (cm, s)."""
        return {
            "name": "irsim",
            "dt": self.limits.dt,
            "accel": self.limits.accel,
            "turn_rate": self.limits.turn_rate,
            "turn_accel": self.limits.turn_accel,
            "max_speed": self.max_speed,
            "max_accel": self.max_accel,
            "max_command_stray": self.max_command_stray,
            "refused_commands": self.refused,
            "collision": None
            if self.collision is None
            else {
                "t": self.collision.t,
                "position": list(self.collision.position),
                "obstacles": list(self.collision.obstacles),
            },
        }


def _make_env(irsim: Any, world: dict[str, Any], config: IrSimConfig) -> Any:
    """An IR-SIM environment of ``world``, headless unless ``config.render``."""
    import yaml  # IR-SIM's own dependency

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "pacs-world.yaml"
        path.write_text(yaml.safe_dump(world), "utf-8")
        with contextlib.redirect_stdout(io.StringIO()):
            return irsim.make(
                os.fspath(path),
                display=config.render,
                headless=not config.render,
                log_file=None,
                log_level="ERROR",
                seed=0,
            )
