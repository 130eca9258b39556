"""The driving robot in simulation (model §6.3): ramps, turns, braking at each step's end."""

from __future__ import annotations

import json
import math

import pytest

from pacs import TrialCache, load_scenario, make_domain, run_trial
from pacs.cli import main
from pacs.core.motion import IDEAL, Dynamics, Pose, heading_of, rest_to_rest, turn_angle
from pacs.domains import override

DYN = Dynamics(accel=10.0, turn_rate=1.0, turn_accel=2.0)  # the gate world's v = 5: 0.5 s ramps


def _gate(dynamics: Dynamics = DYN, p0: float = 0.4):
    s = load_scenario("miura-shirai").with_p0(p0)
    return s.replace(robot={"accel": dynamics.accel, "turn_rate": dynamics.turn_rate,
                            "turn_accel": dynamics.turn_accel})  # fmt: skip


def _moves(trial):
    return [e for e in trial.events if e["event"] == "move"]


@pytest.mark.parametrize("mode", ["sequential", "awp", "pwa", "both", "overlap"])
def test_a_driving_robot_is_slower_and_as_deterministic(mode: str) -> None:
    ideal = run_trial(make_domain(_gate(IDEAL)), mode, 3)
    dyn_domain = make_domain(_gate())
    a, b = run_trial(dyn_domain, mode, 3), run_trial(dyn_domain, mode, 3)
    assert json.dumps(a.summary()) == json.dumps(b.summary())
    assert a.truth == ideal.truth
    assert a.t_decide > ideal.t_decide and a.t_arrive > ideal.t_arrive
    assert a.hidden_planning_time <= a.planning_time + 1e-12


def test_the_cache_replays_a_driving_robot_exactly() -> None:
    d = make_domain(_gate())
    cache = TrialCache()
    for seed in range(1, 5):
        plain = run_trial(d, "both", seed)
        cached = run_trial(d, "both", seed, cache=cache)
        assert json.dumps(plain.summary()) == json.dumps(cached.summary())
        assert plain.events == cached.events


def test_the_decided_route_is_charged_by_the_motion_model() -> None:
    s = _gate()
    d = make_domain(s)
    tr = run_trial(d, "sequential", 2)
    decide = next(e for e in tr.events if e["event"] == "decide")
    x = tuple(decide["position"])
    before = [m for m in _moves(tr) if m["t"] < decide["t"]]
    heading = math.atan2(before[-1]["to"][1] - before[-1]["position"][1],
                         before[-1]["to"][0] - before[-1]["position"][0])  # fmt: skip
    t, pose = 0.0, Pose(*x, heading)
    for end, length in d.route_legs(x, tr.route):
        if math.dist(pose.point, end) > 0:
            t += DYN.turn(turn_angle(pose.heading, heading_of(pose.point, end)))
        t += rest_to_rest(length, s.robot.max_speed, 10.0)
        pose = Pose(*end, math.atan2(end[1] - pose.y, end[0] - pose.x))
    assert tr.t_arrive - tr.t_decide == pytest.approx(t, rel=1e-12)


def test_planning_steps_stop_inside_their_consistent_segment() -> None:
    """Every move made while planning ends on its step's segment, at most D_a* along it."""
    d = make_domain(_gate(p0=0.5))
    for seed in range(1, 6):
        tr = run_trial(d, "both", seed)
        plans = {e["t"]: e for e in tr.events if e["event"] == "plan"}
        for m in _moves(tr):
            if not m.get("planning"):
                continue
            plan = plans[m["t"]]
            start, end = m["position"], m["to"]
            assert math.dist(start, end) <= plan["d_a"] * (1 + 1e-12) + 1e-9
            target = plan.get("moving_to", plan["best_subgoal"])
            cross = (end[0] - start[0]) * (target[1] - start[1]) - (end[1] - start[1]) * (
                target[0] - start[0]
            )
            assert abs(cross) <= 1e-6 * max(1.0, math.dist(start, target)) ** 2


def test_the_cli_runs_the_driving_robot(capsys) -> None:
    assert main(["run", "--scenario", "miura-shirai", "--robot", "dynamic", "--json"]) == 0
    dyn = json.loads(capsys.readouterr().out)
    s = override(load_scenario("miura-shirai"), robot="dynamic")
    # The decided route, from the last observation point, takes the driving robot
    # longer than the paper's robot would take on it (its plan may differ from
    # the paper's robot's: its planner charges T(d), model §6.4).
    x = tuple(dyn["observations"][-1]) if dyn["observations"] else s.start
    paper = s.detour_time(x) if dyn["route"] == "detour" else s.gate_time(x)
    assert dyn["t_arrive"] - dyn["t_decide"] > paper
    assert s.robot.dynamics == Dynamics(10.0, 1.0, 2.0)
    assert override(s, robot="ideal").robot.dynamics == IDEAL


# -- keeping moving between refinement iterations (model §6.3) --------------------------


def _building(dynamic: bool = True):
    s = load_scenario("building-small")
    return override(s, robot="dynamic") if dynamic else s


def test_keeping_moving_changes_nothing_for_the_papers_robot() -> None:
    d = make_domain(_building(dynamic=False))
    for mode in ("awp", "overlap"):
        plain, keep = run_trial(d, mode, 2), run_trial(d, mode, 2, keep_moving=True)
        assert plain.events == keep.events


def test_keeping_moving_is_deterministic_and_replays_exactly() -> None:
    d = make_domain(_building())
    cache = TrialCache()
    for seed in (1, 2, 3):
        a = run_trial(d, "both", seed, keep_moving=True)
        b = run_trial(d, "both", seed, cache=cache, keep_moving=True)
        assert a.events == b.events and json.dumps(a.summary()) == json.dumps(b.summary())


def test_keeping_moving_recovers_what_braking_after_every_step_loses() -> None:
    d = make_domain(_building())
    seeds = range(1, 9)
    for mode in ("awp", "both"):
        rest = [run_trial(d, mode, s).t_decide for s in seeds]
        keep = [run_trial(d, mode, s, keep_moving=True).t_decide for s in seeds]
        assert sum(keep) < sum(rest)
        assert all(k <= r + 1e-9 for k, r in zip(keep, rest, strict=True))


def test_a_robot_that_keeps_moving_stays_on_the_path_each_step_allowed() -> None:
    """Each step's motion ends on ``x → z0`` (braking) or on ``z0 → z(D_a*)`` from ``z0``."""
    d = make_domain(_building())
    checked = 0
    for seed in range(1, 7):
        tr = run_trial(d, "awp", seed, keep_moving=True)
        plans = {e["t"]: e for e in tr.events if e["event"] == "plan" and "decided_at" in e}
        for m in _moves(tr):
            plan = plans.get(m["t"])
            if plan is None or not m.get("planning"):
                continue
            x, end, z0 = m["position"], m["to"], plan["decided_at"]
            y = plan["best_subgoal"]
            on_brake = _on_segment(end, x, z0)
            reach = math.dist(z0, end) <= plan["d_a"] + 1e-6 and _on_segment(end, z0, y)
            assert on_brake or reach, (seed, m, plan)
            checked += 1
    assert checked > 10


def _on_segment(p, a, b, tol: float = 1e-6) -> bool:
    ab = math.dist(a, b)
    return math.dist(a, p) + math.dist(p, b) <= ab + tol * max(1.0, ab)


def test_the_cli_refuses_keeping_the_papers_robot_moving(capsys) -> None:
    assert main(["run", "--keep-moving"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--robot dynamic" in err
    assert main(["run", "--scenario", "building-small", "--robot", "dynamic", "--keep-moving"]) == 0
