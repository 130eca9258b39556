"""Live execution: a real worker thread beside a robot moving in wall-clock time.

Time scales are high (a run lasts about a second) and the bounds generous, so
the tests hold on a loaded two-core machine.
"""

from __future__ import annotations

import json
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
from pacs.core.live import LiveExecutor, SimulatedRobot, run_live
from pacs.gate.domain import GateDomain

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
    robot = SimulatedRobot(domain, np.random.default_rng(seed), SCALE, width)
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


def assert_trace_complete(trial) -> None:
    """Every move starts where the robot was; every planning step is in the trace.

    Planning steps: the ``plan`` events' durations add up to the planning time,
    which splits into hidden and stopped; each planning move starts with the
    ``plan`` event of its step, at the same time and position (as in the simulation).
    """
    events = trial.events
    assert [e["t"] for e in events] == sorted(e["t"] for e in events)
    here = list(SCEN.start)
    for e in events:
        if e["event"] == "move":
            assert e["position"] == pytest.approx(here, abs=1e-9), e
            here = e["to"]
        elif e["event"] in ("cancel", "arrive", "decide", "commit", "observe"):
            assert e["position"] == pytest.approx(here, abs=1e-9), e
    plans = [e for e in events if e["event"] == "plan"]
    assert sum(p["duration"] for p in plans) == pytest.approx(trial.planning_time, abs=1e-9)
    assert trial.planning_time == pytest.approx(
        trial.hidden_planning_time + trial.stopped_planning_time, abs=1e-9
    )
    assert trial.nodes == sum(p["nodes"] or 0 for p in plans)
    for mv in (e for e in events if e["event"] == "move" and e.get("planning")):
        assert any(p["t"] == mv["t"] and p["position"] == mv["position"] for p in plans), mv


@pytest.mark.parametrize("at", [0.05, 0.3, 0.8])
def test_cancel_stops_the_robot_and_keeps_the_whole_trace(at: float) -> None:
    cancel = threading.Event()
    threading.Timer(at, cancel.set).start()
    trial, robot = live(mode="both", cancel=cancel)
    assert trial.cancelled
    assert not robot.moving()
    assert trial.events[-1]["event"] == "cancel"
    assert trial.events[-1]["position"] == pytest.approx(list(robot.position()), abs=1e-9)
    assert_trace_complete(trial)


@pytest.mark.parametrize(("mode", "seed"), [("awp", 2), ("both", 1), ("pwa", 3)])
def test_finished_live_trace_is_complete_and_means_what_the_simulation_means(
    mode: str, seed: int
) -> None:
    from pacs.core.sim import run_trial

    trial, _ = live(mode=mode, seed=seed)
    assert not trial.cancelled
    assert_trace_complete(trial)
    sim = run_trial(GateDomain(SCEN), mode, seed)
    assert_trace_complete(sim)
    # Same fields on the shared events (the simulation's commit carries cost and FSS).
    for kind in ("commit", "observe", "decide", "arrive"):
        live_keys = {frozenset(e) for e in trial.events if e["event"] == kind}
        sim_keys = {frozenset(e) for e in sim.events if e["event"] == kind}
        assert live_keys <= sim_keys or not live_keys, kind


def test_live_draws_match_the_simulation() -> None:
    """Same seed, same width and same first measurement as ``pacs run``."""
    from pacs.core.sim import run_trial

    sim = run_trial(GateDomain(SCEN), "sequential", 4)
    trial = run_live(GateDomain(SCEN), "sequential", 4, time_scale=SCALE)
    assert trial.truth["width"] == sim.truth["width"]
    first = next(e for e in trial.events if e["event"] == "observe")
    first_sim = next(e for e in sim.events if e["event"] == "observe")

    # The measured clock may choose another point than the simulation: compare the
    # draw itself, (M − W)/e(y) = 2u − 1, which does not depend on the point.
    def draw(ev: dict) -> float:
        e = SCEN.sensor.error_coefficient * math.dist(ev["position"], SCEN.gate) ** 2
        assert e > 0, "the first observation is not at the gate"
        return (ev["measurement"] - trial.truth["width"]) / e

    assert draw(first) == pytest.approx(draw(first_sim), abs=1e-9)


@pytest.mark.parametrize(
    ("sig", "code"),
    [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)],
)
def test_cli_live_stops_cleanly_on_each_signal(tmp_path: Path, sig: int, code: int) -> None:
    """The real CLI: the robot stops, the trace is written whole, exit 128 + signal."""
    trace = tmp_path / "t.jsonl"
    proc = subprocess.Popen(
        [
            sys.executable, "-m", "pacs.cli", "-v", "live", "--time-scale", "5",
            "--trace", str(trace), "--plot", str(tmp_path / "p.png"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )  # fmt: skip
    assert proc.stderr is not None
    for line in proc.stderr:  # wait until the run (not the imports) is under way
        if b"live run started" in line:
            break
    time.sleep(0.5)
    t_sent = time.monotonic()
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - t_sent < 10  # stops within the grace of one planning step
    assert proc.returncode == code, err.decode()
    name = signal.Signals(sig).name
    assert b"Traceback" not in err
    assert f"cancelled by {name}".encode() in err and b"robot stopped" in err
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    assert events[-1]["event"] == "cancel" and events[-1]["signal"] == name
    here = list(SCEN.start)
    for e in events:  # no gap: the move in flight is there up to where the robot stopped
        if e["event"] == "move":
            assert e["position"] == pytest.approx(here, abs=1e-9), e
            here = e["to"]
    assert events[-1]["position"] == pytest.approx(here, abs=1e-9)
    assert not (tmp_path / "p.png").exists()  # an unfinished run draws no figure


def test_cancel_during_a_long_planning_step_records_it_as_interrupted(monkeypatch) -> None:
    monkeypatch.setattr("pacs.core.worker.GRACE", 0.05)
    domain = GateDomain(SCEN)

    def factory(x, state):
        return Wrapped(domain.planner(x, state), delay=1.0)  # every iteration outlasts the grace

    cancel = threading.Event()
    threading.Timer(0.3, cancel.set).start()
    t0 = time.perf_counter()
    trial, robot = live(mode="awp", factory=factory, cancel=cancel)
    assert time.perf_counter() - t0 < 1.0  # the robot does not wait for the planner
    assert trial.cancelled and not robot.moving()
    last_plan = [e for e in trial.events if e["event"] == "plan"][-1]
    assert last_plan["interrupted"] is True and last_plan["nodes"] is None
    assert last_plan["duration"] > 0
    assert_trace_complete(trial)


class _Tables:
    """Stands for a planner's tables (weakly referable, to see when they are freed)."""


def _memory_tight_domain(domain, tables):
    """``domain`` whose fallback has no memory while ``tables`` (a weakref) are alive."""

    class Tight(type(domain)):  # type: ignore[misc]
        def fallback_target(self):
            if tables() is not None:
                raise MemoryError("the planner's tables still hold the memory")
            return super().fallback_target()

    tight = object.__new__(Tight)
    tight.__dict__.update(domain.__dict__)
    return tight


@pytest.mark.parametrize("where", ["generate", "prune"])
def test_memory_error_frees_the_planner_then_falls_back(where: str) -> None:
    """A MemoryError in the worker (or in pruning, in this thread) falls back, memory freed."""
    import weakref

    base = GateDomain(SCEN)
    refs: list[weakref.ref[_Tables]] = []

    class Greedy(Wrapped):
        def __init__(self, inner):
            super().__init__(inner)
            self.tables = _Tables()
            refs.append(weakref.ref(self.tables))

        def generate(self) -> int:
            if where == "generate":
                raise MemoryError
            return self.inner.generate()

        def prune(self, x) -> None:
            if where == "prune":
                raise MemoryError
            self.inner.prune(x)

    domain = _memory_tight_domain(base, lambda: refs[-1]() if refs else None)
    robot = SimulatedRobot(domain, np.random.default_rng(1), SCALE, 70.0)
    ex = LiveExecutor(domain, robot, "both", SCALE, None, lambda x, s: Greedy(base.planner(x, s)))
    trial = ex.run()
    assert trial.fallback == "MemoryError"
    assert not trial.cancelled
    assert trial.route == "gate" and robot.position() == pytest.approx(SCEN.destination)
    assert trial.events[-1]["event"] == "arrive"


def test_memory_error_outside_the_planner_stops_the_robot() -> None:
    """Out of memory in the fallback itself: the robot stops, the run ends as cancelled."""
    base = GateDomain(SCEN)
    domain = _memory_tight_domain(base, lambda: True)  # never freed

    def factory(x, state):
        return Wrapped(base.planner(x, state), fail_on_iterate=1)

    robot = SimulatedRobot(domain, np.random.default_rng(1), SCALE, 70.0)
    trial = LiveExecutor(domain, robot, "both", SCALE, None, factory).run()
    assert trial.cancelled and not robot.moving()
    assert trial.events[-1]["event"] == "cancel"
    assert trial.events[-1]["reason"].startswith("MemoryError")


#: ``pacs live`` whose planner fills a hard address-space cap (``RLIMIT_AS``, set once
#: the interpreter is loaded) and raises ``MemoryError``; the fallback then needs 64 MiB
#: (as a domain building its fallback might): only there if the planner's are freed.
_GREEDY_LIVE = """
import resource, sys
import numpy as np
from pacs import cli
from pacs.core import live
from pacs.gate.domain import GateDomain

new_planner, target = live.LiveExecutor.new_planner, GateDomain.fallback_target

class Greedy:
    def __init__(self, inner):
        self.inner, self.tables = inner, []
    def generate(self):
        for chunk in (1 << 26, 1 << 20, 1 << 14):
            try:
                while True:
                    self.tables.append(np.ones(chunk // 8))
            except MemoryError:
                pass
        raise MemoryError
    def __getattr__(self, name):
        return getattr(self.inner, name)

def fallback_target(self):
    np.ones(1 << 23)[-1] = 0.0
    return target(self)

live.LiveExecutor.new_planner = lambda self, x, s: Greedy(new_planner(self, x, s))
GateDomain.fallback_target = fallback_target
with open("/proc/self/status") as f:
    size = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmSize:"))
resource.setrlimit(resource.RLIMIT_AS, (size + (512 << 20), size + (512 << 20)))
sys.exit(cli.main(sys.argv[1:]))
"""


def test_cli_live_falls_back_when_the_planner_exhausts_memory(tmp_path: Path) -> None:
    """The real process under a memory cap: fallback taken, trace written, one warning line."""
    trace = tmp_path / "t.jsonl"
    proc = subprocess.run(
        [
            sys.executable, "-c", _GREEDY_LIVE, "live", "--time-scale", "400", "--width", "70",
            "--trace", str(trace), "--json",
        ],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert "planner failed (MemoryError)" in proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["fallback"] == "MemoryError" and summary["route"] == "gate"
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    assert events[-1]["event"] == "arrive"


class _SlowWhileActing(Wrapped):
    """A planner for a predicted state whose steps run long (wall seconds)."""

    def generate(self, *near) -> int:
        time.sleep(self.delay)
        return self.inner.generate(*near)


@pytest.mark.parametrize(("width", "decided"), [(30.0, True), (57.0, False)])
def test_planning_while_acting_ends_with_the_action(width: float, decided: bool) -> None:
    """The robot goes on within 10 ms (wall) of the observation's end: it never waits
    for a step of planning while acting still running, decided or not (model §9)."""
    domain = GateDomain(SCEN)
    real = domain.planner
    domain.planner = lambda x, s: _SlowWhileActing(real(x, s), delay=1.5)  # type: ignore[method-assign]
    robot = SimulatedRobot(domain, np.random.default_rng(1), SCALE, width)
    factory = real  # the robot's own planners are fast; PWA's (domain.planner) are slow
    t0 = time.perf_counter()
    trial = LiveExecutor(domain, robot, "pwa", SCALE, None, factory).run()
    assert not trial.cancelled and not trial.fallback
    evs = trial.events
    first = next(i for i, e in enumerate(evs) if e["event"] == "observe")
    end = evs[first]["t"] + evs[first]["duration"]
    after = next(e for e in evs[first + 1 :] if e["event"] != "plan" or e["case"] != "pwa")
    assert (after["event"] == "decide") == decided
    assert after["t"] - end <= 0.010 * SCALE, "the robot waited for planning while acting"
    assert trial.pwa["resumed"] == 0, "the state in flight was not prepared"
    assert time.perf_counter() - t0 < 30.0
