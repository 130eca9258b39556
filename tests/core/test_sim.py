"""model §6–9 end to end: invariants of simulated trials in every mode."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pacs import load_scenario
from pacs.core.clocks import MeasuredClock
from pacs.core.config import Clock, PlanningConfig
from pacs.core.consistency import is_consistent
from pacs.core.sim import MODES, TrialCache, run_trial
from pacs.gate.domain import GateDomain

_DOMAINS: dict[tuple[float, float, float], GateDomain] = {}


def domain(p0: float = 0.4, speed: float = 5.0, node_time: float = 5e-4) -> GateDomain:
    key = (p0, speed, node_time)
    if key not in _DOMAINS:
        s = load_scenario().replace(
            gate_width={"p0": p0}, robot={"max_speed": speed}, planner={"node_time": node_time}
        )
        _DOMAINS[key] = GateDomain(s)
    return _DOMAINS[key]


def check_invariants(d: GateDomain, t) -> None:
    s = d.scenario
    v = s.robot.max_speed
    evs = t.events
    times = [e["t"] for e in evs]
    assert times == sorted(times), "the clock never goes back"
    assert all(e.get("duration", 0.0) >= 0 for e in evs)
    for e in evs:
        if e["event"] == "move":
            assert e["speed"] <= v + 1e-12
            length = math.dist(e["position"], e["to"])
            if e.get("route") != "detour" or e["to"] != list(s.destination):
                assert length == pytest.approx(e["speed"] * e["duration"], abs=1e-6)
    plans = [e for e in evs if e["event"] == "plan" and e["case"] not in ("initial", "pwa")]
    moves_while_planning = [e for e in evs if e["event"] == "move" and e.get("planning")]
    if not MODES[t.mode].awp:
        assert not moves_while_planning, "without AWP the robot stands still while planning"
        assert t.cases["1"] + t.cases["2a"] == 0 or s.planner.node_time == 0
    # overlap (model §6.1): an initial computation run while moving, towards moving_to
    plans += [e for e in evs if e["event"] == "plan" and "moving_to" in e]
    for mv in moves_while_planning:
        plan = next(p for p in reversed(plans) if p["t"] == mv["t"])
        assert math.dist(mv["position"], mv["to"]) <= plan["d_a"] + 1e-9
        heading = plan.get("moving_to", plan["best_subgoal"])
        u = np.subtract(heading, mv["position"])
        u = tuple(u / np.linalg.norm(u))
        assert is_consistent(tuple(mv["to"]), u, plan["fss"], s.robot.min_turning_radius, 1e-4)
    for c in (e for e in evs if e["event"] == "commit"):
        assert c["subgoal"] in c["fss"], "the committed subgoal is in the FSS"
    assert t.route in ("gate", "detour")
    if t.route == "gate":
        assert t.truth["width"] > s.robot.width, "never through an impassable gate"
    assert evs[-1]["event"] == "arrive" and evs[-1]["position"] == list(s.destination)
    assert t.t_decide <= t.t_arrive
    assert t.planning_time == pytest.approx(
        t.hidden_planning_time + t.stopped_planning_time, abs=1e-9
    )
    assert t.nodes * s.planner.node_time == pytest.approx(t.planning_time, rel=1e-9)
    assert len(t.observations) == sum(1 for e in evs if e["event"] == "observe")


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(1, 10_000),
    p0=st.sampled_from([0.1, 0.4, 0.7, 0.9]),
    mode=st.sampled_from(list(MODES)),
)
def test_invariants_hold_for_random_trials(seed: int, p0: float, mode: str) -> None:
    d = domain(p0)
    check_invariants(d, run_trial(d, mode, seed))


@pytest.mark.parametrize("speed,node_time", [(10.0, 5e-4), (5.0, 5e-3), (5.0, 0.0)])
@pytest.mark.parametrize("mode", list(MODES))
def test_invariants_when_planning_is_expensive_or_free(mode: str, speed: float, node_time: float):
    d = domain(0.5, speed, node_time)
    for seed in (1, 2, 3):
        check_invariants(d, run_trial(d, mode, seed))


def test_same_seed_same_trace_byte_for_byte() -> None:
    d1, d2 = domain(0.4), GateDomain(load_scenario().with_p0(0.4))
    for mode in MODES:
        a, b = run_trial(d1, mode, 7), run_trial(d2, mode, 7)
        assert a.trace_lines() == b.trace_lines()
        assert a.summary() == b.summary()


def _first_draws(d: GateDomain, t) -> float:
    """``2u₁ − 1`` of the first observation: ``(M − W)/e(y₁)`` (model §9)."""
    first = next(e for e in t.events if e["event"] == "observe")
    e = d.space.error_at(tuple(first["position"]))
    assert e > 0, "the first observation is not at the gate point"
    return (first["measurement"] - t.truth["width"]) / e


def test_common_random_numbers_across_modes() -> None:
    """The same seed gives the same width and the same u₁, wherever each mode observes."""
    d = domain(0.5)
    trials = [run_trial(d, m, 11) for m in MODES]
    assert len({t.truth["width"] for t in trials}) == 1
    draws = [_first_draws(d, t) for t in trials]
    assert draws == pytest.approx([draws[0]] * len(draws), abs=1e-9)


def test_fixed_width_replaces_the_draw() -> None:
    d = domain(0.4)
    wide = run_trial(d, "both", 3, truth=90.0)
    narrow = run_trial(d, "both", 3, truth=30.0)
    assert wide.truth["width"] == 90.0 and wide.route == "gate"
    assert narrow.route == "detour"
    # The draw is made and replaced: the first observation's u₁ is unchanged.
    drawn = run_trial(d, "both", 3)
    assert _first_draws(d, wide) == pytest.approx(_first_draws(d, drawn), abs=1e-9)
    assert _first_draws(d, narrow) == pytest.approx(_first_draws(d, drawn), abs=1e-9)


def test_awp_moves_while_planning_and_hides_time() -> None:
    d = domain(0.5)
    t = run_trial(d, "awp", 1)
    assert t.cases["1"] > 0
    assert t.hidden_planning_time > 0
    seq = run_trial(d, "sequential", 1)
    assert seq.hidden_planning_time == 0 and seq.stopped_planning_time == seq.planning_time


def test_pwa_plans_ahead_and_resumes() -> None:
    """Each episode starts with an initial FSS computation unless PWA prepared it."""
    d = domain(0.5)
    resumed = 0
    for seed in range(1, 30):
        t = run_trial(d, "pwa", seed)
        resumed += t.pwa["resumed"]
        plans0 = [e for e in t.events if e["event"] == "plan" and e["case"] == "initial"]
        undecided = [e for e in t.events if e["event"] == "observe" and e["outcome"] == "undecided"]
        assert len(plans0) == 1 + len(undecided) - t.pwa["resumed"]
    assert resumed > 0


def test_case_2a_appears_when_planning_is_slow() -> None:
    """With τ = 1e-2 s/node an iteration outlasts the consistent segment (Fig. 12)."""
    seen = []
    d = domain(0.4, node_time=1e-2)
    for seed in range(1, 21):
        t = run_trial(d, "awp", seed)
        seen += [e for e in t.events if e["event"] == "plan" and e["case"] == "2a"]
    assert seen
    for e in seen:
        assert e["d_all"] > e["d_a"] > 0


@pytest.mark.parametrize("mode", list(MODES))
def test_replaying_episodes_changes_nothing(mode: str) -> None:
    fresh = GateDomain(load_scenario().with_p0(0.5))
    cached = GateDomain(load_scenario().with_p0(0.5))
    cache = TrialCache()
    for seed in range(1, 40):
        a = run_trial(fresh, mode, seed)
        b = run_trial(cached, mode, seed, cache=cache)
        assert a.trace_lines() == b.trace_lines()
        assert a.summary() == b.summary()
    assert cache.hits > cache.misses


def test_cache_refuses_measured_clock() -> None:
    with pytest.raises(ValueError, match="modelled"):
        measured = GateDomain(domain(0.4).scenario, PlanningConfig(clock=Clock.MEASURED))
        run_trial(measured, "both", 1, cache=TrialCache())


# -- the measured clock: every computation the robot waits for is on it (model §9) ------


class _Ticks:
    """A fake wall clock: only the fakes below move it (s)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class _Costly:
    """A real planner whose work takes fake time: ``step`` per step, ``fss`` per FSS read."""

    def __init__(self, inner, ticks: _Ticks, step: float, fss: float) -> None:
        self.inner, self.ticks, self.step, self.fss_cost = inner, ticks, step, fss
        self.fss_reads = 0

    def generate(self, *near):
        self.ticks.now += self.step
        return self.inner.generate(*near)

    def iterate(self):
        self.ticks.now += self.step
        return self.inner.iterate()

    def fss(self):
        self.ticks.now += self.fss_cost
        self.fss_reads += 1
        return self.inner.fss()

    def __getattr__(self, name):
        return getattr(self.inner, name)


def _measured_trial(monkeypatch, mode: str, *, fss: float = 0.0, predict: float = 0.0, seed=1):
    """A gate-world trial on the measured clock read from a fake timer.

    Planning steps take 0.01 s each; reading a planner's FSS (the AWP decision
    does) takes ``fss`` s; the action's predictions take ``predict`` s.
    """
    import pacs.core.sim as sim

    ticks = _Ticks()
    monkeypatch.setitem(sim.CLOCKS, Clock.MEASURED, lambda tau: MeasuredClock(tau, timer=ticks))
    d = GateDomain(domain(0.4).scenario, PlanningConfig(clock=Clock.MEASURED))
    made: list[_Costly] = []
    real_planner, real_predictions = d.planner, d.predictions

    def planner(x, state):
        made.append(_Costly(real_planner(x, state), ticks, 0.01, fss))
        return made[-1]

    def predictions(p, x):
        ticks.now += predict
        return real_predictions(p.inner if isinstance(p, _Costly) else p, x)

    monkeypatch.setattr(d, "planner", planner)
    monkeypatch.setattr(d, "predictions", predictions)
    return run_trial(d, mode, seed), made


def test_measured_clock_charges_the_decisions_the_robot_waits_for(monkeypatch) -> None:
    """A decision's work is robot time: t_decide grows by exactly what it took."""
    free, _ = _measured_trial(monkeypatch, "awp")
    costly, made = _measured_trial(monkeypatch, "awp", fss=1.0)
    reads = sum(p.fss_reads for p in made)
    assert reads > 0
    assert free.scheduler_time == 0.0 and costly.scheduler_time == pytest.approx(reads * 1.0)
    assert costly.t_decide - free.t_decide == pytest.approx(reads * 1.0)
    assert costly.planning_time == pytest.approx(free.planning_time), "steps unchanged"


def test_measured_clock_charges_an_action_s_predictions_before_it_starts(monkeypatch) -> None:
    trial, _ = _measured_trial(monkeypatch, "pwa", predict=2.0)
    evs = trial.events
    commits = [i for i, e in enumerate(evs) if e["event"] == "commit" and e["action"] == "observe"]
    assert commits
    for i in commits:
        move = next(e for e in evs[i:] if e["event"] == "move")
        assert move["t"] - evs[i]["t"] == pytest.approx(2.0), "the robot waits for them"
    assert trial.scheduler_time >= 2.0 * len(commits)


def test_measured_clock_charges_real_work_that_sleeps() -> None:
    """The same with a real clock: a decision that sleeps 50 ms delays the decision."""
    d = GateDomain(domain(0.4).scenario, PlanningConfig(clock=Clock.MEASURED))
    real = d.planner

    class Sleepy:
        def __init__(self, inner) -> None:
            self.inner = inner

        def best_cost(self, x):
            time.sleep(0.05)
            return self.inner.best_cost(x)

        def __getattr__(self, name):
            return getattr(self.inner, name)

    d.planner = lambda x, s: Sleepy(real(x, s))  # type: ignore[method-assign]
    trial = run_trial(d, "sequential", 1)
    decisions = sum(trial.cases.values())
    assert trial.scheduler_time >= 0.05 * decisions
    assert trial.t_decide >= trial.planning_time + trial.scheduler_time
