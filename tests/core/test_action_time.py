"""Planning while acting on the action's clock (model §9): all of it counts, it ends with it."""

from __future__ import annotations

import threading
import time

import pytest
from tests.core.test_scheduler import FakePlanner, fake

from pacs.core import cancel
from pacs.core.action_time import ActionDeadline, Countdown
from pacs.core.clocks import MeasuredClock, ModelledClock
from pacs.core.scheduler import Prediction, plan_while_acting


class Ticks:
    """A fake wall clock moved by the fakes' work (s)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _preds(n: int) -> list[Prediction]:
    return [Prediction(k, 1.0 / n, f"s{k}") for k in range(n)]


def _timed(ticks: Ticks, build: float, step: float, iteration: float | None = None):
    """Planners built in ``build`` s, whose initial step takes ``step`` s, iterations
    ``iteration`` s (default ``step``), in fake time."""

    class Timed(FakePlanner):
        def generate(self) -> int:
            ticks.now += step
            return super().generate()

        def iterate(self) -> int:
            ticks.now += step if iteration is None else iteration
            return super().iterate()

    def make(state) -> FakePlanner:
        ticks.now += build
        base = fake(init_nodes=10, open_levels=[10, 10, 10])
        return Timed(**{f: getattr(base, f) for f in base.__dataclass_fields__})

    return make


def test_a_countdown_is_the_paper_s_budget_and_charges_only_steps() -> None:
    ticks = Ticks()
    res = plan_while_acting(
        _preds(10), _timed(ticks, build=1.0, step=0.0), (0.0, 0.0), 3.5, ModelledClock(0.01)
    )
    assert len(res.planners) == 10, "building planners is free on the modelled clock"
    c = Countdown(2.0)
    c.spend(0.5)
    assert (c.left(), c.elapsed(), c.expired()) == (1.5, 0.5, False)


def test_on_the_action_s_clock_building_planners_counts_against_the_budget() -> None:
    ticks = Ticks()
    clock = MeasuredClock(0.01, timer=ticks)
    deadline = ActionDeadline(3.5, ticks)
    res = plan_while_acting(
        _preds(10), _timed(ticks, build=1.0, step=0.0), (0.0, 0.0), 3.5, clock, deadline
    )
    # Three planners built by 3.0 s; the fourth is built by 4.0 s, past the action.
    assert len(res.planners) == 3
    assert res.time_used == pytest.approx(4.0) and res.step_time == 0.0


def test_a_step_that_outlasts_the_action_is_abandoned_and_its_planner_dropped() -> None:
    ticks = Ticks()
    clock = MeasuredClock(1e-3, timer=ticks)
    deadline = ActionDeadline(1.0, ticks)
    make = _timed(ticks, build=0.0, step=0.1, iteration=2.0)  # iterations: 20 times τ·N
    res = plan_while_acting(_preds(2), make, (0.0, 0.0), 1.0, clock, deadline)
    # Steps: s0 initial (0-0.1), s1 initial (0.1-0.2), s0 iteration (0.2-2.2): past the end.
    assert [(s.key, s.level) for s in res.steps] == [(0, 0), (1, 0)]
    assert res.abandoned == 0 and sorted(res.planners) == [1]
    assert res.nodes == 20 and res.options_run == 0
    assert res.time_used == 1.0, "the robot does not wait for an abandoned step"


def test_stop_abandons_the_step_in_flight_and_snapshots_what_finished() -> None:
    """Live: the control thread stops planning while acting while a step runs."""
    started, release = threading.Event(), threading.Event()

    class Blocking(FakePlanner):
        def iterate(self) -> int:
            started.set()
            release.wait(5.0)
            return super().iterate()

    made: dict[str, FakePlanner] = {}

    def make(state) -> FakePlanner:
        made[state] = Blocking(**{**vars(fake(init_nodes=10, open_levels=[10]))})
        return made[state]

    deadline = ActionDeadline(1e6, time.perf_counter)
    out: list = []
    worker = threading.Thread(
        target=lambda: out.append(
            plan_while_acting(_preds(2), make, (0.0, 0.0), 1e6, ModelledClock(0.01), deadline)
        )
    )
    worker.start()
    assert started.wait(5.0)
    abandoned, snap = deadline.stop(lambda: (sorted(made), len(out)))
    assert abandoned == 0, "the most probable state's iteration was in flight"
    assert snap == (["s0", "s1"], 0)
    release.set()
    worker.join(5.0)
    res = out[0]
    assert res.abandoned == 0 and sorted(res.planners) == [1], "the abandoned planner is dropped"
    assert [(s.key, s.level) for s in res.steps] == [(0, 0), (1, 0)]
    assert deadline.left() == float("-inf") and deadline.expired()


def test_a_step_with_checkpoints_is_cancelled_when_the_action_ends() -> None:
    """A planner that calls pacs.core.cancel.checkpoint() stops within a few ms of the end."""
    ended: list[float] = []

    class Checkpointing(FakePlanner):
        def iterate(self) -> int:
            try:
                for _ in range(5000):  # 5 s of work, 1 ms a piece
                    time.sleep(0.001)
                    cancel.checkpoint()
            finally:
                ended.append(time.perf_counter())
            return super().iterate()

    def make(state) -> FakePlanner:
        return Checkpointing(**{**vars(fake(init_nodes=10, open_levels=[10]))})

    deadline = ActionDeadline(0.2, time.perf_counter)
    res = plan_while_acting(_preds(1), make, (0.0, 0.0), 0.2, ModelledClock(1e-4), deadline)
    assert res.abandoned == 0 and not res.planners
    assert ended[0] - (deadline.t0 + 0.2) < 0.010, "stopped within 10 ms of the action's end"
    cancel.checkpoint()  # outside a step's scope it never raises
