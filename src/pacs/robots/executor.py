"""The IR-SIM robot on the live executor: every planning step checked, collisions fail a run.

The IR-SIM robot runs through the core's one :class:`pacs.core.live.LiveExecutor`
(what is its own is the robot's hooks, :class:`~pacs.robots.irsim.IrSimRobot`)
with :class:`IrSimCheck` attached, an observer that adds two things, neither
of which changes the ideal robot's runs:

* per planning step (an initial FSS computation or a refinement iteration)
  the simulator's positions during the step, braking to rest included, are
  compared with the path the step allowed, as the executor tells it: the
  consistent segment ``x → z(D_a*)`` of the decision (model §6), from the
  stopping point under ``keep_moving`` (model §6.2), or the pre-FSS segment
  of an initial computation under ``overlap`` (model §6.1), a point when it
  had to stand. The largest distance is the step's *stray* (cm), written into
  its ``plan`` event and summarised in the trial's ``robot`` fields;
  :data:`STRAY_TOL` is the tolerance the safety claim states;
* a run whose robot touches a wall stops there and ends as failed: the
  trace's ``cancel`` event gives the collision as its ``reason``.
"""

from __future__ import annotations

import itertools
import math
import threading
from typing import Any

import numpy as np

from pacs.core.geometry import Point
from pacs.core.live import LiveExecutor
from pacs.core.robot import LiveObserver
from pacs.core.scheduler import Domain
from pacs.core.trace import Trial, trace_event
from pacs.domains import spec_of
from pacs.robots.control import path_stray
from pacs.robots.irsim import IrSimConfig, IrSimRobot

__all__ = ["STRAY_TOL", "IrSimCheck", "NoScene", "run_irsim", "scene_builder"]

#: The stated tolerance (cm) of the safety claim: no planning step's positions stray
#: farther than this from the segment the step allowed.
STRAY_TOL = 0.1


class NoScene(ValueError):
    """The scenario's domain gives no scene (``DomainSpec.scene``) to simulate."""


class IrSimCheck(LiveObserver):
    """The checks of a live run on an :class:`~pacs.robots.irsim.IrSimRobot` (see the module).

    Args:
        robot: the robot whose track is checked.

    Attributes:
        steps: one entry per planning step: ``{"t", "step", "stray", "length"}``
            (s, ``initial`` or ``iteration``, cm, cm).
    """

    def __init__(self, robot: IrSimRobot) -> None:
        self.robot = robot
        self.steps: list[dict[str, Any]] = []
        self._started: tuple[str, tuple[Point, ...], int, float] | None = None
        # The last step, while the robot goes on along its path (keep_moving).
        self._open: tuple[dict[str, Any], dict[str, Any] | None, tuple[Point, ...], int] | None
        self._open = None

    def step_started(self, step: str, allowed: tuple[Point, ...]) -> None:
        """Mark the robot's track where the step starts."""
        self._refresh()
        self._started = (step, allowed, self.robot.mark(), self.robot.clock())

    def step_ended(self, plan: dict[str, Any] | None) -> None:
        """Record the step's stray from its allowed path (and in its ``plan`` event).

        Under ``keep_moving`` the robot goes on along the step's path until the
        next command: those positions are checked too, when that command comes.
        """
        assert self._started is not None
        step, path, mark, t0 = self._started
        s = path_stray(self.robot.points_since(mark), path)
        length = sum(math.dist(a, b) for a, b in itertools.pairwise(path))
        entry = {"t": t0, "step": step, "stray": s, "length": length}
        self.steps.append(entry)
        if plan is not None:
            plan["stray"] = s
        self._open = (entry, plan, path, mark) if self.robot.keeps_moving else None

    def action_started(self, action: str) -> None:
        """A new command comes: the last step's check is complete."""
        self._refresh()

    def _refresh(self) -> None:
        """Re-check the last step with the positions since it ended (``keep_moving``)."""
        if self._open is None:
            return
        entry, plan, path, mark = self._open
        self._open = None
        s = max(entry["stray"], path_stray(self.robot.points_since(mark), path))
        entry["stray"] = s
        if plan is not None:
            plan["stray"] = s

    def run_ended(self, trial: Trial) -> None:
        """A collision turns the run's ``cancel`` into a failure with the collision as reason."""
        hit = self.robot.collision
        if hit is None:
            return
        stop = next((e for e in reversed(trial.events) if e["event"] == "cancel"), None)
        if stop is None:  # touched while the run was ending: still a failure
            stop = trace_event(self.robot.clock(), "cancel", self.robot.position())
            trial.events.append(stop)
        stop["reason"] = hit.describe()
        trial.cancelled = True

    def report(self) -> dict[str, Any]:
        """The checks' fields of the trial summary's ``robot`` object (cm)."""
        strays = [s["stray"] for s in self.steps]
        worst = max(strays, default=0.0)
        return {
            "steps_checked": len(strays),
            "max_stray": worst,
            "stray_tolerance": STRAY_TOL,
            "within_tolerance": bool(worst <= STRAY_TOL),
            "route_charged": self.robot.route_charged,
            "route_driven": self.robot.route_driven,
        }


def scene_builder(scenario: Any) -> Any:
    """``truth fields → Scene`` of ``scenario``'s domain (raises :class:`NoScene`)."""
    sp = spec_of(scenario)
    make = sp.scene
    if make is None:
        raise NoScene(f"the {sp.name} world gives no scene for a simulator")
    return lambda truth: make(scenario, truth)


def irsim_robot(
    domain: Domain[Any, Any, Any],
    scenario: Any,
    rng: np.random.Generator,
    time_scale: float,
    truth: Any,
    config: IrSimConfig | None,
    cancel: threading.Event,
) -> IrSimRobot:
    """The IR-SIM robot in ``scenario``'s world; touching a wall sets ``cancel``."""
    return IrSimRobot(
        domain, scene_builder(scenario), rng, time_scale, truth, config,
        on_collision=lambda _: cancel.set(),
    )  # fmt: skip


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
    rng = np.random.default_rng(seed)
    robot = irsim_robot(domain, scenario, rng, time_scale, truth, config, cancel)
    ex = LiveExecutor(domain, robot, mode, time_scale, cancel, observers=[IrSimCheck(robot)])
    trial = ex.run()
    trial.seed = seed
    return trial
