"""The robot a live run drives: what the executor needs of it, its hooks, and the ideal one.

:class:`Robot` is what :class:`~pacs.core.live.LiveExecutor` commands (its
clock, position, motions, observations), plus a few **hooks** with defaults
for what differs between robots: where a decision is taken from, braking, how
a decided route is driven, the hidden truth a simulator drew, a report at the
end, releasing the robot. A robot subclasses :class:`Robot` explicitly to
inherit the defaults and overrides what it needs (SimPy's and py_trees' style:
one fixed loop, variants plugged in). :class:`LiveObserver` is the other plug:
an object attached to the executor that is told of every planning step's
allowed path and of every action, and reports at the end (the IR-SIM robot's
stray and collision check, :mod:`pacs.robots.executor`).

:class:`SimulatedRobot` is the ideal robot of the paper — a point that starts
and stops at once — moving in wall time, ``time_scale`` robot seconds per
second. A simulator's or a real robot's driver (``pacs.robots``) implements
the same protocol.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from pacs.core.consistency import along
from pacs.core.geometry import Point
from pacs.core.scheduler import Domain, Measurement

if TYPE_CHECKING:
    from pacs.core.trace import Trial

__all__ = ["Cancelled", "LiveObserver", "Robot", "RouteDrive", "SimulatedRobot"]


class Cancelled(Exception):
    """The run was cancelled (its ``cancel`` event was set)."""


#: A leg of a route as a robot drives it: its end (cm) and the length (cm) of the
#: path to it, or ``None`` for the straight line.
Leg = tuple[Point, float | None]


@dataclass(frozen=True, slots=True)
class RouteDrive:
    """How a robot drives a decided route to the destination.

    Attributes:
        legs: the legs in order, each driven to its end and waited for.
        rest: robot seconds to wait at the end (s): a route charged longer than
            what the robot drives of it waits out the rest, so that the arrival
            charges what the planner charges.
    """

    legs: tuple[Leg, ...]
    rest: float = 0.0


class Robot(Protocol):
    """What the live executor needs from a robot (simulated or real), and its hooks.

    Positions in cm, speeds in cm/s, times in the robot's seconds. The first
    eight methods are required; the hooks after them have defaults, which a
    robot inherits by subclassing this class explicitly
    (``class MyRobot(Robot): ...``) and overrides as it needs.
    """

    def position(self) -> Point:
        """Current position."""
        ...

    def clock(self) -> float:
        """Seconds since the run started, on the robot's clock."""
        ...

    def move_towards(self, target: Point, speed: float) -> None:
        """Start moving in a straight line to ``target`` at ``speed``; stop there."""
        ...

    def follow(self, target: Point, length: float, speed: float) -> None:
        """Start driving a known path (e.g. the detour corridor) of ``length`` to ``target``."""
        ...

    def stop(self) -> None:
        """Stop now."""
        ...

    def moving(self) -> bool:
        """Whether a motion command is still being executed."""
        ...

    def observe(self) -> Measurement:
        """Observe (blocks for the observation time); return the domain's measurement."""
        ...

    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` of robot time pass (used while waiting)."""
        ...

    # -- hooks, with defaults -------------------------------------------------------
    @property
    def keeps_moving(self) -> bool:
        """Whether the robot keeps driving between refinement iterations (model §6.2).

        Default ``False``: the executor stops the robot at the end of every
        planning step, and each decision is taken at rest. A robot that cannot
        stop at once may say ``True``: it is then not stopped between
        iterations, each decision is taken from :meth:`decision_point` and a
        decision not to move calls :meth:`brake`.
        """
        return False

    def decision_point(self) -> Point:
        """Where the scheduler decides from (cm); default :meth:`position`.

        A robot that keeps moving gives where it would come to rest, and is
        committed to it (it must not pass it while the decision is made).
        """
        return self.position()

    def brake(self) -> None:
        """Start braking without waiting for rest; default :meth:`stop`."""
        self.stop()

    def route_drive(self, route: str, legs: Sequence[tuple[Point, float]]) -> RouteDrive:
        """How to drive the decided ``route`` from here.

        Args:
            route: the route's name.
            legs: the domain's legs of it (``Agent.route_legs``, checked): end
                points (cm) and the lengths charged for them (cm).

        Returns:
            By default the domain's legs, each driven as it is charged.
        """
        return RouteDrive(tuple(legs))

    def drawn_truth(self) -> Any:
        """The hidden truth a simulated robot drew (``None``, the default: unknown)."""
        return None

    def report(self) -> dict[str, Any]:
        """What the robot did, for the trial summary's ``robot`` fields; default none."""
        return {}

    def close(self) -> None:
        """Release the robot after the run (a simulator's window); default nothing."""
        return None


class LiveObserver:
    """Told what a live run commands, step by step; reports at the end.

    Attached to :class:`~pacs.core.live.LiveExecutor` (``observers=``); every
    hook does nothing by default, so an observer overrides what it needs. The
    executor calls them from its control thread.
    """

    def step_started(self, step: str, allowed: tuple[Point, ...]) -> None:
        """A planning step begins, before the robot is commanded.

        Args:
            step: ``initial`` (an initial FSS computation) or ``iteration``.
            allowed: the polyline (cm) the robot may be on until the step ends: the
                consistent segment ``x → z(D_a*)``, ``x → z0 → z(D_a*)`` from the
                decision point ``z0`` of a robot that keeps moving, the pre-FSS
                segment of an ``overlap`` computation; a point when it stands.
        """

    def step_ended(self, plan: dict[str, Any] | None) -> None:
        """The step ended: its ``plan`` trace event (which it may annotate), or ``None``
        if it recorded none (it failed)."""

    def action_started(self, action: str) -> None:
        """The robot is about to drive to observe (``observe``) or the decided route
        (``route``)."""

    def run_ended(self, trial: Trial) -> None:
        """The run is over (the robot stopped, the trace sorted): amend ``trial``."""

    def report(self) -> dict[str, Any]:
        """Fields for the trial summary's ``robot`` object; default none."""
        return {}


class SimulatedRobot(Robot):
    """A robot that moves in wall-clock time, ``time_scale`` robot seconds per second.

    Its measurements are the domain's (:meth:`Domain.measure`), with the draws
    in the domain's order: the truth first (replaced if ``truth`` is given),
    then what each observation draws (model §9 for the gate world).

    Args:
        domain: the world.
        rng: the trial's generator.
        time_scale: robot seconds per wall second (10 → ten times faster).
        truth: fix the hidden truth (e.g. the gate width in cm).
    """

    def __init__(
        self,
        domain: Domain[Any, Any, Any],
        rng: np.random.Generator,
        time_scale: float = 10.0,
        truth: Any = None,
    ) -> None:
        if not time_scale > 0:
            raise ValueError("time scale must be positive")
        self.domain = domain
        self.rng = rng
        self.scale = time_scale
        self.truth = domain.draw_truth(rng, truth)
        self._lock = threading.Lock()
        self._wall0 = time.perf_counter()
        self._pos = domain.start()
        self._target: Point | None = None
        self._speed = 0.0
        self._t_cmd = 0.0
        self.max_commanded_speed = 0.0

    def clock(self) -> float:
        return (time.perf_counter() - self._wall0) * self.scale

    def _advance(self, now: float) -> None:
        if self._target is None:
            return
        length = math.dist(self._pos, self._target)
        travelled = self._speed * (now - self._t_cmd)
        if travelled >= length:
            self._pos = self._target
            self._target = None
        else:
            self._pos = along(self._pos, self._target, travelled)
        self._t_cmd = now

    def position(self) -> Point:
        with self._lock:
            self._advance(self.clock())
            return self._pos

    def move_towards(self, target: Point, speed: float) -> None:
        if speed < 0 or speed > self.domain.body.speed * (1 + 1e-9):
            raise ValueError(f"speed {speed} outside [0, max_speed]")
        with self._lock:
            now = self.clock()
            self._advance(now)
            self._target = (float(target[0]), float(target[1]))
            self._speed = speed
            self._t_cmd = now
            self.max_commanded_speed = max(self.max_commanded_speed, speed)

    def follow(self, target: Point, length: float, speed: float) -> None:
        """A path of ``length``: drawn as the straight line, timed by its length."""
        straight = math.dist(self.position(), target)
        scale = straight / length if length > 0 else 1.0
        self.move_towards(target, speed)
        with self._lock:
            self._speed = speed * scale

    def stop(self) -> None:
        with self._lock:
            self._advance(self.clock())
            self._target = None
            self._speed = 0.0

    def moving(self) -> bool:
        with self._lock:
            self._advance(self.clock())
            return self._target is not None

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds / self.scale)

    def observe(self) -> Measurement:
        pos = self.position()
        self.sleep(self.domain.body.observation_time)
        return self.domain.measure(pos, self.truth, self.rng)

    def drawn_truth(self) -> Any:
        """The truth drawn (or fixed) for the trial."""
        return self.truth
