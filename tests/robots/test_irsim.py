"""The IR-SIM robot (``pacs live --robot irsim``): the simulator, its checks, the command line.

IR-SIM is in the ``dev`` extra, so CI runs these headless. Time scales are large
(a run lasts about a second of wall time); the simulator steps 0.1 robot s.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from pacs import load_scenario, make_domain
from pacs.cli import main
from pacs.core.geometry import Segment
from pacs.core.live import LiveExecutor, SimulatedRobot, run_live
from pacs.core.motion import Dynamics
from pacs.core.scene import Route, Scene, corridor, wall_scene
from pacs.core.scheduler import Case, Decision
from pacs.core.sim import MODES
from pacs.domains import builtin_text, override, spec_of
from pacs.robots import executor, irsim, registry
from pacs.robots.control import POS_TOL, stray
from pacs.robots.executor import STRAY_TOL, IrSimCheck, run_irsim, scene_builder
from pacs.robots.irsim import IrSimConfig, IrSimRobot

GATE = load_scenario("miura-shirai")
SMALL = load_scenario("building-small")
SCALE = 400.0


def robot(scene: Scene | None = None, scenario=GATE, seed=1, config=None, **kw) -> IrSimRobot:
    domain = make_domain(scenario)
    builder = scene_builder(scenario) if scene is None else (lambda truth: scene)
    return IrSimRobot(
        domain, builder, np.random.default_rng(seed), kw.pop("scale", SCALE), kw.pop("truth", None),
        config or IrSimConfig(), **kw,
    )  # fmt: skip


def wait(r: IrSimRobot, timeout: float = 20.0) -> None:
    end = time.perf_counter() + timeout
    while r.moving():
        assert time.perf_counter() < end, "the robot never finished its command"
        time.sleep(0.001)


def test_the_simulated_robot_stops_at_its_target_within_the_limits() -> None:
    r = robot(truth=80.0)
    target = (-25.0, 225.0)
    r.move_towards(target, 5.0)
    wait(r)
    assert math.dist(r.position(), target) <= POS_TOL
    seg = Segment((0.0, 0.0), target)
    pts = [(x, y) for _, x, y in r.track]
    assert stray(pts, seg) <= 1e-6  # turned in place, then straight
    length = math.dist((0.0, 0.0), target)
    assert max(math.dist((0.0, 0.0), p) for p in pts) <= length + POS_TOL  # no overshoot
    assert r.max_speed <= 5.0 + 1e-9 and r.max_accel <= r.limits.accel * (1 + 1e-6)
    assert r.collision is None
    # the ideal robot takes length / v; this one turns and ramps
    arrived = r.track[-1][0]
    assert length / 5.0 < arrived < length / 5.0 + 5.0


def test_stop_returns_at_rest_on_the_segment_short_of_the_target() -> None:
    r = robot(truth=80.0, scale=20.0)
    target = (-45.0, 135.0)  # 28 robot s away: 1.4 wall s
    r.move_towards(target, 5.0)
    time.sleep(0.1)  # 2 robot s: turning, then driving
    r.stop()
    assert not r.moving()
    here = r.position()
    assert 0.0 < math.dist((0.0, 0.0), here) < math.dist((0.0, 0.0), target)
    assert stray([(x, y) for _, x, y in r.track], Segment((0.0, 0.0), target)) <= 1e-6


def test_the_same_commands_give_the_same_poses() -> None:
    tracks = []
    for _ in range(2):
        r = robot(truth=80.0)
        r.move_towards((40.0, 120.0), 5.0)
        wait(r)
        tracks.append([(x, y) for _, x, y in r.track])
    assert tracks[0] == tracks[1]


def test_it_meets_the_ideal_robots_world_and_measures_at_its_own_pose(monkeypatch) -> None:
    for seed in (1, 2, 3):
        ideal = SimulatedRobot(make_domain(SMALL), np.random.default_rng(seed), SCALE)
        r = robot(scenario=SMALL, seed=seed)
        assert list(r.truth) == list(ideal.truth)  # the same draws: the same doors
        assert [o.width for o in r.scene.openings] == list(ideal.truth)
    seen = []
    real = r.domain.measure
    monkeypatch.setattr(r.domain, "measure", lambda at, t, g: seen.append(at) or real(at, t, g))
    r.move_towards((37.0, 210.0), 50.0)
    wait(r)
    r.observe()
    assert seen == [r.position()]


def test_a_non_finite_command_is_refused_and_the_robot_does_not_move() -> None:
    r = robot(truth=80.0)
    r.move_towards((math.nan, 10.0), 5.0)
    r.sleep(2.0)
    assert r.position() == (0.0, 0.0) and r.refused == 1 and not r.moving()


def test_a_robot_committed_to_its_stopping_point_comes_to_rest_exactly_there() -> None:
    r = robot(truth=80.0, scale=20.0)
    r.move_towards((-45.0, 135.0), 5.0)  # 28 robot s away
    end = time.perf_counter() + 10.0
    while r.position() and r._vel.v < 5.0 and time.perf_counter() < end:  # to full speed
        time.sleep(0.005)
    here = r.position()
    z0 = r.stopping_point(commit=True)
    assert 0.0 < math.dist(here, z0) <= 5.0**2 / (2 * r.limits.accel) + 1e-9
    wait(r)
    assert math.dist(r.position(), z0) <= POS_TOL
    assert r.stopping_point() == r.position()  # at rest: here


def _blocked_scene(width: float) -> Scene:
    """A wall at y = 100 cm with an opening of ``width`` at x = 0; start below, goal above.

    The opening's front point is 30 + 10 cm before it (:func:`wall_scene`).
    """
    pts = [("start", (0.0, 0.0)), ("destination", (0.0, 250.0))]
    return wall_scene([("gate", (0.0, 60.0), width)], 60.0, pts, [], _far_route(), margin=200.0)


def _far_route() -> Route:
    return Route("detour", corridor((900.0, 0.0), (0.0, 250.0)), 2000.0)


def test_driving_into_a_wall_is_a_collision_reported_once() -> None:
    seen: list[irsim.RobotCollision] = []
    r = robot(_blocked_scene(20.0), on_collision=seen.append)
    r.move_towards((-100.0, 200.0), 5.0)  # through the wall beside the opening
    end = time.perf_counter() + 10.0
    while r.collision is None and time.perf_counter() < end:
        r.position()
        time.sleep(0.001)
    assert r.collision is not None and seen == [r.collision]
    assert r.collision.obstacles and "wall" in r.collision.describe()
    assert r.moving()  # the command never finished: the executor keeps waiting for a cancel
    y = r.position()[1]
    assert y < 100.0 - 30.0 + 1.0  # stopped where the body touched the wall
    r.stop()
    assert r.report()["collision"]["t"] == r.collision.t


@pytest.mark.parametrize(("width", "passes"), [(50.0, False), (59.9, False), (62.0, True)])
def test_an_opening_narrower_than_the_robot_cannot_be_passed(width, passes) -> None:
    r = robot(_blocked_scene(width))
    r.move_towards((0.0, 200.0), 5.0)  # square through the opening's centre
    end = time.perf_counter() + 20.0
    while r.moving() and r.collision is None and time.perf_counter() < end:
        time.sleep(0.001)
    ys = [y for _, _, y in r.track]
    if passes:
        assert r.collision is None and math.dist(r.position(), (0.0, 200.0)) <= POS_TOL
    else:
        assert r.collision is not None
        assert max(ys) < 100.0  # its centre never reached the wall's line


def test_every_planning_step_is_checked_against_its_segment() -> None:
    for config in (IrSimConfig(), IrSimConfig(keep_moving=True)):
        trial = run_irsim(make_domain(SMALL), SMALL, "overlap", 1, 100.0, config=config)
        rb = trial.summary()["robot"]
        plans = [e for e in trial.events if e["event"] == "plan" and e["case"] != "pwa"]
        assert rb["steps_checked"] == len(plans) >= 1
        assert all("stray" in e for e in plans)
        assert rb["max_stray"] <= STRAY_TOL and rb["within_tolerance"]
        assert rb["collision"] is None and trial.t_arrive > trial.t_decide > 0


class _SlowPlanner:
    """A planning step that takes ``seconds`` of wall time (the robot drives meanwhile)."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    def iterate(self) -> int:
        time.sleep(self.seconds)
        return 1


def _one_iteration(slip: float, keep_moving: bool = False) -> tuple[LiveExecutor, IrSimCheck]:
    """One refinement iteration of 0.1 wall s at x100 (10 robot s), Case 1 towards (0, 300).

    On the core's live executor itself, the IR-SIM check attached as an observer.
    """
    r = robot(scenario=SMALL, scale=100.0, truth=[70.0, 70.0],
              config=IrSimConfig(keep_moving=keep_moving))  # fmt: skip
    if slip:
        real = r._step

        def slipping() -> None:
            real()
            if r._vel.v > 0:
                r._body.state[0, 0] += slip * irsim.M_PER_CM

        r._step = slipping
    check = IrSimCheck(r)
    ex = LiveExecutor(make_domain(SMALL), r, "awp", 100.0, observers=[check])
    assert type(ex) is LiveExecutor  # no executor of its own
    dec = Decision(Case.PLAN, (0.0, 300.0), 200.0, 100.0, 2.0, 50.0, 10.0, 10.0,
                   np.array([[0.0, 300.0]]))  # fmt: skip
    ex.iterate(_SlowPlanner(0.1), dec, 1)
    return ex, check


@pytest.mark.parametrize("keep_moving", [False, True])
def test_a_planning_step_on_its_segment_strays_nothing(keep_moving) -> None:
    ex, check = _one_iteration(0.0, keep_moving)
    (step,) = check.steps
    assert step["length"] == pytest.approx(200.0) and step["stray"] <= 1e-9
    plan = next(e for e in ex.trial.events if e["event"] == "plan")
    assert plan["stray"] == step["stray"]
    moved = math.dist((0.0, 0.0), ex.robot.position())
    assert 100.0 < moved <= 200.0 + POS_TOL  # it drove, and not past z(D_a*)


def test_a_robot_that_leaves_its_segment_is_caught() -> None:
    """A robot that slips sideways 0.05 cm a step while it drives: the check sees it."""
    _, check = _one_iteration(0.05)
    (step,) = check.steps
    assert step["stray"] > STRAY_TOL
    rb = check.report()
    assert rb["max_stray"] == step["stray"] and not rb["within_tolerance"]


def test_pacs_live_fails_a_run_that_strays_beyond_the_tolerance(monkeypatch, capsys) -> None:
    monkeypatch.setattr(executor, "path_stray", lambda points, path: 0.5)
    code = main(["live", "--robot", "irsim", "--scenario", "building-small", "--time-scale",
                 "200"])  # fmt: skip
    _, err = capsys.readouterr()
    assert code == 1
    assert err == (
        "pacs live: the robot strayed 0.500 cm from a planning step's segment (tolerance 0.1 cm)\n"
    )


def _collide_on_the_way(monkeypatch) -> None:
    """The scenario's world with a wall across the start (x from -500 to 500 cm at y = 50)."""
    real = executor.scene_builder

    def blocked(scenario):
        make = real(scenario)

        def scene(truth):
            sc = make(truth)
            wall = ((-500.0, 50.0), (500.0, 50.0))
            return Scene((*sc.walls, wall), sc.openings, sc.points, sc.routes, sc.robot_width)

        return scene

    monkeypatch.setattr(executor, "scene_builder", blocked)


def test_a_collision_fails_the_run_and_keeps_the_trace(monkeypatch, capsys, tmp_path) -> None:
    _collide_on_the_way(monkeypatch)
    trace = tmp_path / "t.jsonl"
    code = main(["live", "--robot", "irsim", "--scenario", "building-small", "--time-scale",
                 "200", "--trace", str(trace)])  # fmt: skip
    _, err = capsys.readouterr()
    assert code == 1
    assert err.startswith("pacs live: stopped (collision with wall ") and err.count("\n") == 1
    assert "robot stopped" in err
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    assert events[-1]["event"] == "cancel" and events[-1]["reason"].startswith("collision")
    code = main(["live", "--robot", "irsim", "--scenario", "building-small", "--time-scale",
                 "200", "--json"])  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    assert code == 1 and doc["cancelled"] and doc["robot"]["collision"]["obstacles"]


@pytest.mark.parametrize("mode", list(MODES))
@pytest.mark.parametrize(("scenario", "width"), [("miura-shirai", "80"), ("building-small", "75")])
def test_pacs_live_on_the_irsim_robot_every_mode(capsys, scenario, width, mode) -> None:
    code = main(["live", "--robot", "irsim", "--scenario", scenario, "--mode", mode,
                 "--width", width, "--time-scale", str(SCALE), "--json"])  # fmt: skip
    out, err = capsys.readouterr()
    assert code == 0, err
    doc = json.loads(out)
    assert doc["mode"] == mode and doc["route"] != "" and doc["t_arrive"] > doc["t_decide"] > 0
    rb = doc["robot"]
    assert rb["name"] == "irsim" and rb["collision"] is None and rb["within_tolerance"]
    assert rb["steps_checked"] >= 1
    assert rb["max_speed"] <= make_domain(load_scenario(scenario)).body.speed + 1e-9
    assert rb["route_driven"] > 0 and rb["route_charged"] > 0


def test_pacs_live_irsim_prints_the_robot_line_and_animates(capsys, tmp_path) -> None:
    gif = tmp_path / "run.gif"
    code = main(["live", "--robot", "irsim", "--scenario", "building-small", "--keep-moving",
                 "--time-scale", str(SCALE), "--animate", str(gif), "--fps", "2"])  # fmt: skip
    out, _ = capsys.readouterr()
    assert code == 0
    assert "robot irsim: max stray" in out and "tolerance 0.1 cm" in out
    assert gif.stat().st_size > 0


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--robot", "roomba"], "unknown robot 'roomba' (choose from ideal, irsim"),
        (["--render"], "--render is for --robot irsim"),
        (["--keep-moving"], "--keep-moving is for --robot irsim"),
        (["--robot", "irsim", "--ramp", "0"], "--ramp must be in [0.001, 60] s, got 0"),
        (["--robot", "irsim", "--ramp", "1e6"], "--ramp must be in [0.001, 60] s, got 1e+06"),
        (["--robot", "irsim", "--ramp", "1e-320"], "--ramp must be in [0.001, 60] s"),
        (["--robot", "irsim", "--ramp", "nan"], "--ramp must be in [0.001, 60] s"),
        (
            ["--robot", "irsim", "--time-scale", "1e6"],
            "--robot irsim runs at most 1000 robot seconds per wall second",
        ),
        (
            ["--robot", "irsim", "--speed", "1e-6", "--time-scale", "1000"],
            "this run would take at least 3.38e+06 s of wall time",
        ),
        (["--speed", "1e-6"], "this run would take at least 1.69e+08 s of wall time"),
    ],
)
def test_bad_robot_options_are_one_line_and_exit_2(capsys, argv, says) -> None:
    code = main(["live", *argv])
    _, err = capsys.readouterr()
    assert code == 2 and err.startswith("pacs live: ") and says in err
    assert err.count("\n") == 1


def test_render_without_a_display_is_refused(capsys, monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code = main(["live", "--robot", "irsim", "--render"])
    assert code == 2 and "--render needs a display" in capsys.readouterr().err


def test_without_the_sim_extra_one_line_and_exit_2(capsys, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "irsim", None)  # `import irsim` raises ImportError
    code = main(["live", "--robot", "irsim"])
    _, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("pacs live: --robot irsim needs IR-SIM (pip install ir-sim")


def test_a_domain_without_a_scene_is_refused(capsys, monkeypatch) -> None:
    monkeypatch.setattr(executor, "scene_builder", _no_scene)
    code = main(["live", "--robot", "irsim", "--time-scale", str(SCALE)])
    assert code == 2 and "gives no scene" in capsys.readouterr().err


def _no_scene(scenario):
    raise executor.NoScene(f"the {spec_of(scenario).name} world gives no scene for a simulator")


def test_sigterm_stops_the_irsim_robot_and_writes_the_trace(tmp_path) -> None:
    trace = tmp_path / "t.jsonl"
    proc = subprocess.Popen(
        [sys.executable, "-m", "pacs.cli", "-v", "live", "--robot", "irsim", "--time-scale",
         "5", "--trace", str(trace)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stderr is not None
    for line in proc.stderr:  # wait until the run (not the imports) is under way
        if "live run started" in line:
            break
    time.sleep(1.0)  # 5 robot s: turning and driving
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "cancelled by SIGTERM" in err and "robot stopped" in err
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    assert events[-1]["event"] == "cancel" and events[-1]["signal"] == "SIGTERM"
    assert "reason" not in events[-1]  # a signal, not a failure


def test_the_executor_reports_nothing_for_the_ideal_robot() -> None:
    trial = run_live(make_domain(GATE), "both", 1, SCALE)
    assert "robot" not in trial.summary()
    assert not any("stray" in e for e in trial.events)


@pytest.mark.parametrize(
    ("p", "q", "hit"),
    [
        ((-50.0, 0.0), (50.0, 0.0), True),  # straight through, both poses clear of it
        ((-50.0, 0.0), (-20.0, 0.0), False),
        ((-50.0, 0.0), (-9.0, 0.0), True),  # ends within the robot's radius
        ((-50.0, 150.0), (50.0, 150.0), False),  # past its end
        ((-50.0, 109.0), (50.0, 109.0), True),  # the disc clips its end
    ],
)
def test_a_wall_crossed_between_two_contact_checks_is_a_collision(p, q, hit) -> None:
    """IR-SIM checks contact at the poses after each step; the segment swept between
    them is checked too, so no speed steps over a wall unseen."""
    from pacs.core.scene import Scene
    from pacs.robots.irsim import swept_walls

    scene = Scene((((0.0, -100.0), (0.0, 100.0)),), (), (), (), 20.0)
    assert swept_walls(scene, p, q) == (("wall 1",) if hit else ())


def _drive(r: IrSimRobot, target, speed: float, timeout: float = 20.0) -> None:
    """Drive to ``target``; return when there or when the robot touched a wall."""
    r.move_towards(target, speed)
    end = time.perf_counter() + timeout
    while r.moving() and r.collision is None:
        assert time.perf_counter() < end, "the robot never finished its command"
        time.sleep(0.001)


def test_observing_at_a_door_narrower_than_the_robot_touches_no_wall() -> None:
    """Seed 11 of ``building-small`` (docs/robots.md, *Collisions*): door 2 is 59.97 cm
    wide, the robot 60 cm. From the observation at (200, 500) the robot drove at a
    slant to the door point G_2, which was the opening's centre, and its body touched
    the wall's end 20 cm before it. G_2 now stands 40 cm in front of the wall."""
    r = robot(scenario=SMALL, seed=11)
    g2 = SMALL.doors[1].position
    assert r.truth[1] < SMALL.robot_width  # narrower than the robot
    for target in ((200.0, 500.0), g2):
        _drive(r, target, 50.0)
    assert r.collision is None and math.dist(r.position(), g2) <= POS_TOL


def test_seed_11_of_building_small_observes_at_the_narrow_door_and_collides_nowhere() -> None:
    trial = run_irsim(make_domain(SMALL), SMALL, "sequential", 11, SCALE)
    sm = trial.summary()
    at = [tuple(e["position"]) for e in trial.events if e["event"] == "observe"]
    assert sm["robot"]["collision"] is None and not sm.get("cancelled")
    assert any(math.dist(p, SMALL.doors[1].position) <= POS_TOL for p in at)  # at G_2
    assert sm["route"] == "fallback" and trial.t_arrive > trial.t_decide > 0


@pytest.mark.parametrize("ramp", [0.5, 1.0])
def test_pacs_live_plans_for_the_robot_that_drives(tmp_path, capsys, ramp) -> None:
    """The planner charges IR-SIM's robot, ``a = v/ramp`` (model §6.4), not the paper's."""
    trace = tmp_path / "t.jsonl"
    code = main(["live", "--robot", "irsim", "--scenario", "building-small", "--time-scale",
                 "200", "--ramp", str(ramp), "--trace", str(trace)])  # fmt: skip
    capsys.readouterr()
    assert code == 0
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    first = next(e for e in events if e.get("event") == "plan")

    def first_cost(scenario) -> float:
        d = make_domain(scenario)
        p = d.planner(d.start(), d.initial_state())
        p.generate()
        p.prune(d.start())
        return float(p.best_cost(d.start()))

    driving = override(SMALL, robot=Dynamics(SMALL.max_speed / ramp, 1.0, 2.0))
    assert first["best_cost"] == pytest.approx(first_cost(driving), abs=1e-9)
    assert first["best_cost"] > first_cost(SMALL) + 0.1
    assert registry.robot_spec("irsim").limits is not None


def test_the_file_s_limits_bound_the_run_and_are_not_overridden_by_ramp(tmp_path, capsys) -> None:
    """A scenario's accel is what IR-SIM drives with: --ramp is refused against it, and the
    wall-time bound counts its ramps (a new user's findings)."""
    text = builtin_text("building-small").replace("[robot]\n", "[robot]\naccel = 1e-6\n", 1)
    slow = tmp_path / "slow.toml"
    slow.write_text(text, encoding="utf-8")
    code = main(["live", "--robot", "irsim", "--scenario", str(slow), "--time-scale", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "this run would take at least" in err and err.count("\n") == 1
    code = main(["live", "--robot", "irsim", "--scenario", str(slow), "--ramp", "1.0"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("pacs live: --ramp: the scenario gives [robot] accel")
    assert err.count("\n") == 1
