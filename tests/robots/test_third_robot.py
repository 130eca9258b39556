"""A third robot needs a Robot and a RobotSpec only: the core's one live executor drives it.

:class:`Shuttle` is written from scratch against :class:`pacs.core.robot.Robot`
(no ideal robot underneath), overrides two hooks (the route it drives, its
report) and is watched by an observer (:class:`Watch`); it runs through
:func:`pacs.robots.registry.drive` and ``pacs live --robot shuttle`` with no
executor of its own.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest

import pacs.robots.executor
from pacs import load_scenario, make_domain
from pacs.cli import main
from pacs.core.consistency import along
from pacs.core.geometry import Point
from pacs.core.live import LiveExecutor, run_live
from pacs.core.robot import LiveObserver, Robot, RouteDrive
from pacs.core.trace import Trial
from pacs.robots import registry
from pacs.robots.control import path_stray
from pacs.robots.registry import LiveRequest, RobotSpec, drive

SCALE = 400.0
GATE = load_scenario("miura-shirai")


class Shuttle(Robot):
    """A point on its own clock that drives straight lines (a third robot, from scratch).

    It draws the truth first, as every robot must, so that it meets the ideal
    robot's world for a seed; it drives every route as straight legs and waits
    out the rest of the charged length (:meth:`route_drive`), and reports how
    many motion commands it took.
    """

    def __init__(self, request: LiveRequest, rng: np.random.Generator) -> None:
        d = request.domain
        self.domain, self.rng, self.scale = d, rng, request.time_scale
        self.truth = d.draw_truth(rng, request.truth)
        self.commands = 0
        self._wall0 = time.perf_counter()
        self._lock = threading.Lock()
        self._from: Point = d.start()
        self._to: Point | None = None
        self._speed, self._t_cmd = 0.0, 0.0

    def clock(self) -> float:
        return (time.perf_counter() - self._wall0) * self.scale

    def _here(self) -> Point:
        if self._to is None:
            return self._from
        length = math.dist(self._from, self._to)
        gone = self._speed * (self.clock() - self._t_cmd)
        if gone >= length:
            self._from, self._to = self._to, None
            return self._from
        return along(self._from, self._to, gone)

    def position(self) -> Point:
        with self._lock:
            return self._here()

    def move_towards(self, target: Point, speed: float) -> None:
        with self._lock:
            self._from = self._here()
            self._to, self._speed, self._t_cmd = target, speed, self.clock()
            self.commands += 1

    def follow(self, target: Point, length: float, speed: float) -> None:
        straight = math.dist(self.position(), target)
        self.move_towards(target, speed * straight / length if length > 0 else speed)

    def stop(self) -> None:
        with self._lock:
            self._from, self._to = self._here(), None

    def moving(self) -> bool:
        with self._lock:
            self._here()
            return self._to is not None

    def observe(self) -> Any:
        at = self.position()
        self.sleep(self.domain.body.observation_time)
        return self.domain.measure(at, self.truth, self.rng)

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds / self.scale)

    # -- hooks -------------------------------------------------------------------------
    def drawn_truth(self) -> Any:
        return self.truth

    def route_drive(self, route: str, legs: Sequence[tuple[Point, float]]) -> RouteDrive:
        """Straight legs; the rest of the charged length waited out at the end."""
        here, straight = self.position(), 0.0
        for end, _ in legs:
            straight += math.dist(here, end)
            here = end
        charged = sum(length for _, length in legs)
        rest = max(charged - straight, 0.0) / self.domain.body.speed
        return RouteDrive(tuple((end, None) for end, _ in legs), rest)

    def report(self) -> dict[str, Any]:
        return {"name": "shuttle", "commands": self.commands}


class Watch(LiveObserver):
    """Told of every step and action: checks each step ends on the path it allowed."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.steps: list[tuple[str, tuple[Point, ...]]] = []
        self.actions: list[str] = []
        self.worst = 0.0
        self.plans: list[dict[str, Any]] = []
        self.ended: Trial | None = None

    def step_started(self, step: str, allowed: tuple[Point, ...]) -> None:
        assert allowed[0] == pytest.approx(self.robot.position(), abs=1e-6)
        self.steps.append((step, allowed))

    def step_ended(self, plan: dict[str, Any] | None) -> None:
        _, allowed = self.steps[-1]
        self.worst = max(self.worst, path_stray([self.robot.position()], allowed))
        assert plan is not None and plan["event"] == "plan"
        plan["watched"] = True
        self.plans.append(plan)

    def action_started(self, action: str) -> None:
        self.actions.append(action)

    def run_ended(self, trial: Trial) -> None:
        self.ended = trial

    def report(self) -> dict[str, Any]:
        return {"steps_watched": len(self.steps), "worst": self.worst}


WATCHES: list[Watch] = []


def _watch(robot: Robot) -> Sequence[LiveObserver]:
    WATCHES.append(Watch(robot))
    return WATCHES[-1:]


SPEC = RobotSpec("shuttle", "a point on its own clock (a third robot)", Shuttle, _watch)


def _request(mode: str, seed: int = 1, truth: Any = None) -> LiveRequest:
    return LiveRequest(make_domain(GATE), GATE, mode, seed, SCALE, truth, threading.Event(), {})


def test_no_module_needs_an_executor_of_its_own() -> None:
    assert pacs.robots.executor is not None  # every robot of pacs imported
    assert LiveExecutor.__subclasses__() == []


@pytest.mark.parametrize("mode", ["both", "overlap"])
def test_a_third_robot_runs_through_its_spec_on_the_one_executor(mode: str) -> None:
    trial = drive(SPEC, _request(mode))
    watch = WATCHES[-1]
    assert trial.route in ("gate", "detour") and trial.t_arrive > trial.t_decide > 0
    assert not trial.cancelled and not trial.fallback
    ideal = run_live(make_domain(GATE), mode, 1, SCALE)
    assert trial.truth == ideal.truth  # the same seed, the same world
    # The observer saw every planning step (not planning while acting's) and annotated it.
    plans = [e for e in trial.events if e["event"] == "plan" and e["case"] != "pwa"]
    assert plans == watch.plans and all(e["watched"] for e in plans)
    assert [k for k, _ in watch.steps] == ["initial" if e["case"] == "initial" else "iteration"
                                           for e in plans]  # fmt: skip
    if mode == "overlap":  # the initial computation drove along its pre-FSS segment
        first = watch.steps[0][1]
        assert math.dist(*first) == pytest.approx(plans[0]["d_a"])
    assert watch.worst <= 1e-6  # every step ended on the path it allowed
    assert watch.actions[-1] == "route" and watch.actions.count("observe") == len(
        trial.observations
    )
    assert watch.ended is trial
    # The trial's robot fields: the robot's report, then the observer's.
    assert list(trial.robot) == ["name", "commands", "steps_watched", "worst"]
    assert trial.robot["name"] == "shuttle" and trial.robot["worst"] == watch.worst
    assert trial.robot["steps_watched"] == len(plans)
    assert trial.robot["commands"] >= len(trial.observations) + 1


def test_its_route_hook_drives_straight_legs_and_waits_out_the_charged_rest() -> None:
    trial = drive(SPEC, _request("sequential", truth=40.0))  # narrow: the long way round
    assert trial.route == "detour"
    d = make_domain(GATE)
    decide = next(e for e in trial.events if e["event"] == "decide")
    charged = sum(length for _, length in d.route_legs(tuple(decide["position"]), "detour"))
    moves = [e for e in trial.events if e["event"] == "move" and e.get("route") == "detour"]
    assert moves and all("cancelled" not in m for m in moves)
    driven = sum(math.dist(m["position"], m["to"]) for m in moves)
    assert driven < charged  # straight legs, shorter than the corridor charged
    # Arriving takes the charged length at full speed, as the planner charges it.
    elapsed = trial.t_arrive - trial.t_decide
    assert elapsed == pytest.approx(charged / d.body.speed, rel=0.05)


def test_a_cancel_reaches_the_observer_with_the_trace_complete() -> None:
    request = _request("awp", seed=2)
    threading.Timer(0.2, request.cancel.set).start()
    trial = drive(SPEC, request)
    watch = WATCHES[-1]
    assert trial.cancelled and trial.events[-1]["event"] == "cancel"
    assert watch.ended is trial and trial.robot["steps_watched"] == len(watch.steps)
    assert len(watch.plans) == len(watch.steps) and watch.worst <= 1e-6


def test_pacs_live_drives_a_registered_third_robot(monkeypatch, capsys) -> None:
    monkeypatch.setitem(registry._ROBOTS, SPEC.name, SPEC)  # removed again after the test
    code = main(["live", "--robot", "shuttle", "--time-scale", str(SCALE), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    doc = json.loads(out)
    assert doc["robot"]["name"] == "shuttle" and doc["robot"]["steps_watched"] >= 1
    assert doc["route"] in ("gate", "detour")
    code = main(["live", "--robot", "shuttle", "--time-scale", str(SCALE)])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    line = next(x for x in out.splitlines() if x.startswith("  robot shuttle: "))
    assert "commands " in line and "steps_watched " in line and "worst " in line
