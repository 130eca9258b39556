"""The robot a live run drives: what the executor needs of it, and the ideal one.

:class:`Robot` is what :class:`~pacs.core.live.LiveExecutor` commands (its
clock, position, motions, observations); :class:`SimulatedRobot` is the ideal
robot of the paper — a point that starts and stops at once — moving in wall
time, ``time_scale`` robot seconds per second. A simulator's or a real robot's
driver (``pacs.robots``) implements the same protocol.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any, Protocol

import numpy as np

from pacs.core.consistency import along
from pacs.core.geometry import Point
from pacs.core.scheduler import Domain, Measurement


class Cancelled(Exception):
    """The run was cancelled (its ``cancel`` event was set)."""


class Robot(Protocol):
    """What the live executor needs from a robot (simulated or real).

    Positions in cm, speeds in cm/s, times in the robot's seconds.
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


class SimulatedRobot:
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
