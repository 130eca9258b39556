"""Live execution: a real worker thread beside a robot moving in wall-clock time.

Time scales are high (a run lasts about a second) and the bounds generous, so
the tests hold on a loaded two-core machine.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pacs import load_scenario
from pacs.gate import GateDomain
from pacs.live import LiveExecutor, SimulatedRobot, run_live

SCALE = 400.0
SCEN = load_scenario()


class Wrapped:
    """A real planner with injectable faults."""

    def __init__(self, inner, fail_on_iterate: int | None = None, delay: float = 0.0):
        self.inner = inner
        self.fail_on = fail_on_iterate
        self.delay = delay
        self.calls = 0

    def iterate(self) -> int:
        self.calls += 1
        if self.fail_on is not None and self.calls >= self.fail_on:
            raise RuntimeError("injected planner crash")
        if self.delay:
            time.sleep(self.delay)
        return self.inner.iterate()

    def __getattr__(self, name):
        return getattr(self.inner, name)


def live(mode="both", seed=1, width=None, factory=None, cancel=None, scenario=SCEN):
    domain = GateDomain(scenario)
    robot = SimulatedRobot(scenario, np.random.default_rng(seed), SCALE, width)
    ex = LiveExecutor(domain, robot, mode, SCALE, cancel, factory)
    return ex.run(), robot


@pytest.mark.parametrize(("width", "route"), [(80.0, "gate"), (40.0, "detour")])
def test_live_run_reaches_the_destination_by_the_right_route(width, route) -> None:
    trial, robot = live(width=width)
    assert trial.route == route
    assert robot.position() == pytest.approx(SCEN.destination)
    assert not robot.moving()
    assert trial.t_decide < trial.t_arrive
    times = [e["t"] for e in trial.events]
    assert times == sorted(times)
    assert robot.max_commanded_speed <= SCEN.robot.max_speed


def test_planning_really_overlaps_motion() -> None:
    trial, _ = live(mode="awp", seed=2)
    assert trial.cases["1"] + trial.cases["2a"] > 0
    assert trial.hidden_planning_time > 0.0
    assert trial.planning_time == pytest.approx(
        trial.hidden_planning_time + trial.stopped_planning_time, rel=1e-9, abs=1e-9
    )
    moves = [e for e in trial.events if e["event"] == "move" and e.get("planning")]
    assert moves


def test_injected_crash_falls_back_to_the_tentative_plan() -> None:
    domain = GateDomain(SCEN)

    def factory(x, state):
        return Wrapped(domain.planner(x, state), fail_on_iterate=1)

    trial, robot = live(width=70.0, factory=factory)
    assert "injected planner crash" in trial.fallback
    assert trial.observations[-1] == list(SCEN.gate)
    assert trial.route == "gate"  # W = 70 > 60, seen exactly at the gate
    assert robot.position() == pytest.approx(SCEN.destination)
    assert trial.summary()["fallback"] == trial.fallback


def test_slow_planner_overruns_and_the_robot_waits_on_the_segment() -> None:
    domain = GateDomain(SCEN)

    def factory(x, state):
        return Wrapped(domain.planner(x, state), delay=0.05)  # ≈ 20 robot-seconds a step

    trial, _ = live(mode="awp", seed=3, factory=factory)
    plans = [e for e in trial.events if e["event"] == "plan" and e["case"] in ("1", "2a")]
    moves = [e for e in trial.events if e["event"] == "move" and e.get("planning")]
    assert plans
    for mv in moves:
        plan = next(p for p in plans if p["t"] == mv["t"])
        assert math.dist(mv["position"], mv["to"]) <= plan["d_a"] + 1e-6
    assert trial.stopped_planning_time > 0.0
    assert trial.route in ("gate", "detour")


def test_cancel_stops_the_robot_and_keeps_the_trace() -> None:
    cancel = threading.Event()
    threading.Timer(0.3, cancel.set).start()
    trial, robot = live(mode="both", cancel=cancel)
    assert trial.cancelled
    assert not robot.moving()
    assert trial.events and trial.events[-1]["event"] in ("cancel", "move", "observe")
    assert any(e["event"] == "cancel" for e in trial.events)


def test_live_draws_match_the_simulation() -> None:
    """Same seed, same width and same first measurement as ``pacs run``."""
    from pacs.sim import run_trial

    sim = run_trial(GateDomain(SCEN), "sequential", 4)
    trial = run_live(SCEN, "sequential", 4, time_scale=SCALE)
    assert trial.width == sim.width
    first = next(e for e in trial.events if e["event"] == "observe")
    first_sim = next(e for e in sim.events if e["event"] == "observe")
    if trial.observations[0] == sim.observations[0]:
        assert first["measurement"] == pytest.approx(first_sim["measurement"], abs=1e-9)


def test_cli_live_and_ctrl_c(tmp_path: Path) -> None:
    trace = tmp_path / "t.jsonl"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "pacs.cli",
            "-v",
            "live",
            "--time-scale",
            "5",
            "--trace",
            str(trace),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stderr is not None
    for line in proc.stderr:  # wait until the run (not the imports) is under way
        if b"live run started" in line:
            break
    time.sleep(0.5)
    os.kill(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    assert b"Traceback" not in err and b"robot stopped" in err
    lines = trace.read_text().splitlines()
    assert lines and '"cancel"' in lines[-1]
