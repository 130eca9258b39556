"""The live executor on the IR-SIM robot: every planning step checked, collisions fail a run.

:class:`IrSimExecutor` is :class:`pacs.core.live.LiveExecutor` with three
additions, none of which changes the ideal robot's runs:

* per planning step (an initial FSS computation or a refinement iteration)
  the simulator's positions during the step, braking to rest included, are
  compared with the segment the robot was allowed: the consistent segment
  ``x → z(D_a*)`` of the decision (model §6), or the pre-FSS segment of an
  initial computation under ``overlap`` (model §6.1), a point when it had to
  stand. The largest distance is the step's *stray* (cm), written into its
  ``plan`` event and summarised in the trial's ``robot`` fields;
  :data:`STRAY_TOL` is the tolerance the safety claim states;
* a run whose robot touches a wall stops there and ends as failed: the
  trace's ``cancel`` event gives the collision as its ``reason``;
* after the decision the robot drives the scene's drawing of the route
  (:func:`pacs.robots.control.route_path`); a schematic route's charged
  length beyond its drawing is waited out at the destination, so that
  ``t_arrive`` charges what the planner charges (both lengths are reported).
"""

from __future__ import annotations

import itertools
import math
import threading
from typing import Any

import numpy as np

from pacs.core.consistency import along
from pacs.core.geometry import Point, Segment
from pacs.core.live import LiveExecutor, PwaRun
from pacs.core.overlap import OverlapMotion
from pacs.core.scheduler import AnytimePlanner, Decision, Domain, Key, Observation
from pacs.core.trace import Trial
from pacs.domains import spec_of
from pacs.robots.control import path_stray, route_path
from pacs.robots.irsim import IrSimConfig, IrSimRobot

__all__ = ["STRAY_TOL", "IrSimExecutor", "NoScene", "run_irsim"]

#: The stated tolerance (cm) of the safety claim: no planning step's positions stray
#: farther than this from the segment the step allowed.
STRAY_TOL = 0.1


class NoScene(ValueError):
    """The scenario's domain gives no scene (``DomainSpec.scene``) to simulate."""


class IrSimExecutor(LiveExecutor):
    """A live trial on an :class:`~pacs.robots.irsim.IrSimRobot` (see the module).

    Args:
        domain: the world.
        robot: the IR-SIM robot (built on the same domain).
        mode: a key of :data:`pacs.core.modes.MODES`.
        time_scale: robot seconds per wall second (the robot's and the planning clock's).
        cancel: set it to stop the run; the robot sets it when it touches a wall.

    The first estimate of ``τ`` (s/node) is the domain's planning configuration's.
    """

    def __init__(
        self,
        domain: Domain[Any, Any, Any],
        robot: IrSimRobot,
        mode: str = "both",
        time_scale: float = 10.0,
        cancel: threading.Event | None = None,
    ) -> None:
        super().__init__(domain, robot, mode, time_scale, cancel, None)
        self.ir = robot
        #: One entry per planning step: ``{"t", "step", "stray", "length"}`` (s, cm).
        self.steps: list[dict[str, Any]] = []
        self.charged = math.nan  # cm, the route from the decision
        self.driven = math.nan  # cm, what the robot drove of it
        self.keep_moving = robot.config.keep_moving
        self._decided_at: Point | None = None  # the last decision's point (keep_moving)
        self._open: tuple[dict[str, Any], dict[str, Any] | None, tuple[Point, ...], int] | None
        self._open = None  # the last step, while the robot goes on along its path

    def run(self) -> Trial:
        """The trial; a collision turns its ``cancel`` into a failure with the reason."""
        self.trial.truth = self.d.truth_fields(self.ir.truth)
        try:
            tr = super().run()
        finally:
            self.ir.close()
        hit = self.ir.collision
        if hit is not None:
            stop = next((e for e in reversed(tr.events) if e["event"] == "cancel"), None)
            if stop is None:  # touched while the run was ending: still a failure
                self.emit("cancel")
                stop = tr.events[-1]
            stop["reason"] = hit.describe()
            tr.cancelled = True
        tr.robot = self.report()
        return tr

    def report(self) -> dict[str, Any]:
        """The ``robot`` fields of the trial summary."""
        strays = [s["stray"] for s in self.steps]
        worst = max(strays, default=0.0)
        return {
            "name": "irsim",
            **self.ir.report(),
            "steps_checked": len(strays),
            "max_stray": worst,
            "stray_tolerance": STRAY_TOL,
            "within_tolerance": bool(worst <= STRAY_TOL),
            "route_charged": self.charged,
            "route_driven": self.driven,
        }

    def _checked(
        self, step: str, path: tuple[Point, ...], mark: int, t0: float, first_event: int
    ) -> None:
        """Record the stray from ``path`` of the step that started at ``t0`` (track ``mark``).

        Under ``keep_moving`` the robot goes on along the step's path until the next
        command: :meth:`_refresh` checks those positions too, when that command comes.
        """
        s = path_stray(self.ir.points_since(mark), path)
        length = sum(math.dist(a, b) for a, b in itertools.pairwise(path))
        entry = {"t": t0, "step": step, "stray": s, "length": length}
        self.steps.append(entry)
        plan = next((e for e in self.trial.events[first_event:] if e["event"] == "plan"), None)
        if plan is not None:
            plan["stray"] = s
        self._open = (entry, plan, path, mark) if self.keep_moving else None

    def _refresh(self) -> None:
        """Re-check the last step with the positions since it ended (``keep_moving``)."""
        if self._open is None:
            return
        entry, plan, path, mark = self._open
        self._open = None
        s = max(entry["stray"], path_stray(self.ir.points_since(mark), path))
        entry["stray"] = s
        if plan is not None:
            plan["stray"] = s

    def act(
        self, y: Point, state: Any, pwa: PwaRun | None
    ) -> tuple[Observation, dict[Key, AnytimePlanner]]:
        self._refresh()
        return super().act(y, state, pwa)

    def generate(self, planner: AnytimePlanner, motion: OverlapMotion | None = None) -> None:
        x, t0, mark, n = self._before()
        seg = motion.segment(x) if motion is not None and motion.distance > 0.0 else Segment(x, x)
        try:
            super().generate(planner, motion)
        finally:
            self._checked("initial", (seg.start, seg.end), mark, t0, n)

    def iterate(self, planner: AnytimePlanner, dec: Decision, iteration: int) -> None:
        x, t0, mark, n = self._before()
        moves = dec.speed > 0 and dec.d_a > 0
        if not self.keep_moving:
            path: tuple[Point, ...] = (x, along(x, dec.target, dec.d_a) if moves else x)
            try:
                super().iterate(planner, dec, iteration)
            finally:
                self._checked("iteration", path, mark, t0, n)
            return
        # Decided from the stopping point z0: the robot may be anywhere on its way
        # there (braking along its old segment), then on the new segment from z0.
        z0 = self._decided_at or x
        path = (x, z0, along(z0, dec.target, dec.d_a) if moves else z0)
        try:
            self._iterate_from(planner, dec, iteration, x, t0, z0, keep_moving=True)
        finally:
            self._checked("iteration", path, mark, t0, n)

    def position(self) -> Point:
        """Where the scheduler decides from: with ``keep_moving``, the stopping point.

        The robot is committed to it (it brakes to rest there unless the decision's
        command, issued a moment later, goes on in its direction).
        """
        if not self.keep_moving:
            return self.robot.position()
        self._decided_at = self.ir.stopping_point(commit=True)
        return self._decided_at

    def _brake(self) -> None:
        """Brake towards the stopping point, not waiting for rest."""
        self.ir.halt()

    def _before(self) -> tuple[Point, float, int, int]:
        """Where and when a planning step starts, its track mark and first event's index."""
        self._refresh()
        return self.ir.position(), self.ir.clock(), self.ir.mark(), len(self.trial.events)

    def finish(self, route: str) -> None:
        """Drive the scene's drawing of ``route``; wait out what is schematic of it."""
        self.agent.waited()
        self._refresh()
        tr = self.trial
        tr.route = route
        tr.t_decide = self.robot.clock()
        self.emit("decide", route=route)
        at = self.robot.position()
        waypoints, drawn, charged = route_path(self.ir.scene, at, route)
        self.charged, self.driven = charged, drawn
        for p in waypoints:
            self._drive(p, self.d.body.speed, route=route)
        if charged > drawn:  # the schematic rest of the route, at full speed
            self.robot.sleep((charged - drawn) / self.d.body.speed)
            self.checkpoint()
        tr.t_arrive = self.robot.clock()
        self.emit("arrive", route=route)


def scene_builder(scenario: Any) -> Any:
    """``truth fields → Scene`` of ``scenario``'s domain (raises :class:`NoScene`)."""
    sp = spec_of(scenario)
    make = sp.scene
    if make is None:
        raise NoScene(f"the {sp.name} world gives no scene for a simulator")
    return lambda truth: make(scenario, truth)


def run_irsim(
    domain: Domain[Any, Any, Any],
    scenario: Any,
    mode: str = "both",
    seed: int = 1,
    time_scale: float = 20.0,
    truth: Any = None,
    cancel: threading.Event | None = None,
    config: IrSimConfig | None = None,
) -> Trial:
    """A live trial of ``domain`` (built from ``scenario``) on the IR-SIM robot.

    The robot draws the trial's truth from ``seed`` as the ideal robot of
    :func:`pacs.core.live.run_live` does, so the two meet the same world.
    """
    cancel = cancel or threading.Event()
    robot = IrSimRobot(
        domain, scene_builder(scenario), np.random.default_rng(seed), time_scale, truth,
        config, on_collision=lambda _: cancel.set(),
    )  # fmt: skip
    trial = IrSimExecutor(domain, robot, mode, time_scale, cancel).run()
    trial.seed = seed
    return trial
