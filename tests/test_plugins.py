"""A third-party domain, installed as a distribution with an entry point, works in every command.

The test builds a throw-away distribution in a temporary directory: the example
domain (``examples/door.py``), its plug-in spec (``examples/door_plugin.py``)
and a ``door_plugin-0.1.dist-info`` whose ``entry_points.txt`` registers
``door = door_plugin:SPEC`` under ``pacs.domains``. With that directory on
``PYTHONPATH``, ``importlib.metadata`` finds the distribution as it finds any
installed one, and a fresh ``pacs`` process registers the domain.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def distribution(
    site: Path, name: str, group: str, entry: str, top_level: tuple[str, ...] = ()
) -> None:
    """An installed distribution ``name`` 0.1 in ``site`` with one entry point of ``group``."""
    info = site / f"{name.replace('-', '_')}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{group}]\n{entry}\n")
    if top_level:
        (info / "top_level.txt").write_text("".join(f"{m}\n" for m in top_level))


#: The example door domain's distribution.
DOOR = ("door-plugin", "pacs.domains", "door = door_plugin:SPEC", ("door", "door_plugin"))


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    site = tmp_path_factory.mktemp("site")
    for name in ("door.py", "door_plugin.py"):
        shutil.copy(ROOT / "examples" / name, site / name)
    distribution(site, *DOOR)
    return site


def pacs(site: Path, *argv: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT / "src")])}
    return subprocess.run(
        [sys.executable, "-c", "from pacs_main import main; raise SystemExit(main())", *argv],
        capture_output=True, text=True, env=env, cwd=cwd, timeout=600,
    )  # fmt: skip


def test_the_entry_point_registers_the_domain(site: Path) -> None:
    out = pacs(site, "scenario", "list")
    assert out.returncode == 0, out.stderr
    assert "door-demo" in out.stdout and "miura-shirai" in out.stdout
    shown = pacs(site, "scenario", "show", "door-demo")
    assert shown.returncode == 0 and 'domain = "door"' in shown.stdout


def test_run_compare_and_json(site: Path) -> None:
    out = pacs(site, "run", "--scenario", "door-demo", "--compare")
    assert out.returncode == 0, out.stderr
    for mode in ("sequential", "awp", "pwa", "both", "overlap"):
        assert mode in out.stdout
    doc = json.loads(pacs(site, "run", "--scenario", "door-demo", "--json").stdout)
    assert doc["mode"] == "both" and doc["route"] in ("door", "detour")


def test_table1_on_the_plug_in(site: Path, tmp_path: Path) -> None:
    out = pacs(
        site, "table1", "--scenario", "door-demo", "--trials", "3", "--p0", "0.3,0.7",
        "--out", str(tmp_path / "t1"),
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "t1" / "table.md").read_text().count("\n| 0.") == 2
    lines = (tmp_path / "t1" / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 2 * 3 * 5
    assert {json.loads(x)["door_open"] for x in lines} <= {0.0, 1.0}


def test_live_on_the_plug_in(site: Path, tmp_path: Path) -> None:
    trace = tmp_path / "live.jsonl"
    out = pacs(
        site, "live", "--scenario", "door-demo", "--time-scale", "200", "--trace", str(trace),
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    events = [json.loads(x)["event"] for x in trace.read_text().splitlines()]
    assert events[0] == "plan" and "decide" in events


def test_a_file_of_the_plug_in_domain_loads(site: Path, tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text('domain = "door"\nname = "mine"\np_open = 0.8\n')
    out = pacs(site, "run", "--scenario", str(path), "--json")
    assert out.returncode == 0, out.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text('domain = "door"\np_open = 2.0\n')
    refused = pacs(site, "run", "--scenario", str(bad))
    assert refused.returncode == 2
    assert refused.stderr.count("\n") == 1 and "p_open" in refused.stderr


def test_a_broken_plug_in_is_left_out_with_one_warning(tmp_path: Path) -> None:
    distribution(tmp_path, "broken", "pacs.domains", "broken = no_such_module:SPEC")
    out = pacs(tmp_path, "scenario", "list")
    assert out.returncode == 0
    assert "miura-shirai" in out.stdout
    assert "broken" in out.stderr and out.stderr.count("\n") == 1


def faulty(
    tmp_path: Path, old: str, new: str, module: str = "door.py", **more: tuple[str, str]
) -> Path:
    """A site with the example plug-in, ``old`` replaced by ``new`` in ``module`` (and
    each further ``(old, new)`` of ``more``)."""
    site = tmp_path / "site"
    site.mkdir()
    for name in ("door.py", "door_plugin.py"):
        text = (ROOT / "examples" / name).read_text("utf-8")
        if name == module:
            for a, b in [(old, new), *more.values()]:
                assert a in text, a
                text = text.replace(a, b)
        (site / name).write_text(text, "utf-8")
    distribution(site, *DOOR)
    return site


def test_a_strict_run_catches_a_plug_in_s_wrong_node_count(tmp_path: Path) -> None:
    """The example domain whose iterate() returns next_nodes() + 5: exit 2 and one line
    under --strict (without it, the wrong planning time is charged silently)."""
    site = faulty(
        tmp_path,
        "        self.done += 1\n        return 1\n",
        "        self.done += 1\n        return 6\n",
    )
    argv = ("run", "--scenario", "door-demo", "--mode", "awp", "--seed", "2")
    assert pacs(site, *argv).returncode == 0
    out = pacs(site, *argv, "--strict")
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.splitlines() == [
        "pacs run: rule 'step-count' broken: iterate() searched 6 nodes, 1 were counted"
    ]


ITERATE = "        self.done += 1\n        return 1\n"
GENERATE = "        self.done = 2\n        return 2\n"


@pytest.mark.parametrize("mode", ["pwa", "both"])
def test_a_strict_live_run_ends_at_a_rule_broken_in_planning_while_acting(
    tmp_path: Path, mode: str
) -> None:
    """The planners of planning while acting (made away from the start) miscount
    generate(): without --strict unseen; with it the robot falls back, the trace is
    written, exit 2 and one line naming the rule."""
    site = faulty(
        tmp_path,
        GENERATE,
        "        self.done = 2\n        return 2 if self.points[0] == (0, 0) else 9\n",
    )
    trace = tmp_path / "live.jsonl"
    argv = ("live", "--scenario", "door-demo", "--mode", mode, "--seed", "2", "--time-scale")
    argv += ("200", "--trace", str(trace))
    assert pacs(site, *argv).returncode == 0
    out = pacs(site, *argv, "--strict")
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.splitlines() == [
        "pacs live: rule 'step-count' broken: generate() searched 9 nodes, 2 were counted "
        "(planning while acting); the robot took the tentative plan"
    ]
    events = [json.loads(x) for x in trace.read_text().splitlines()]
    assert events[-1]["event"] == "arrive"
    assert [e["case"] for e in events if e["event"] == "commit"][-1] == "fallback"


def test_a_strict_live_run_stops_at_a_rule_interpret_breaks(tmp_path: Path) -> None:
    """interpret() (which the fallback needs too) returns None for an unsure look: the
    robot stops there, the trace is written, exit 2 and one line naming the rule."""
    site = faulty(
        tmp_path,
        'return Observation(measurement, "unsure", key=0, state=state)',
        "return None  # type: ignore[return-value]",
    )
    trace = tmp_path / "live.jsonl"
    argv = ("live", "--scenario", "door-demo", "--mode", "sequential", "--seed", "2")
    out = pacs(site, *argv, "--time-scale", "200", "--trace", str(trace), "--strict")
    assert out.returncode == 2 and out.stdout == ""
    (line,) = out.stderr.splitlines()
    assert line.startswith(
        "pacs live: rule 'interpretation' broken: interpret() returned None; robot stopped at "
    )
    events = [json.loads(x) for x in trace.read_text().splitlines()]
    assert events[-1]["event"] == "cancel" and events[-1]["reason"].startswith("RuleBroken")


@pytest.mark.parametrize(
    ("old", "new", "module", "line"),
    [
        (
            ITERATE,
            '        raise RuntimeError("planner exploded in iterate")\n',
            "door.py",
            "pacs run: plug-in domain 'door' failed in DoorPlanner.iterate: "
            "RuntimeError: planner exploded in iterate",
        ),
        (
            "    def measure(self, at: Point, truth: bool, rng: np.random.Generator) -> float:\n",
            "    def measure(self, at: Point, truth: bool, rng: np.random.Generator) -> float:\n"
            '        raise MemoryError("no room")\n',
            "door.py",
            "pacs run: plug-in domain 'door' failed in DoorDomain.measure: MemoryError: no room",
        ),
    ],
    ids=["iterate-raises", "measure-raises"],
)
def test_a_plug_in_s_exception_is_one_line_naming_it(
    tmp_path: Path, old: str, new: str, module: str, line: str
) -> None:
    site = faulty(tmp_path, old, new, module)
    out = pacs(site, "run", "--scenario", "door-demo", "--mode", "awp", "--seed", "2")
    assert out.returncode == 3, out.stderr
    assert out.stderr.splitlines() == [line]
    verbose = pacs(site, "run", "--scenario", "door-demo", "--mode", "awp", "-v")
    assert verbose.returncode == 3 and "Traceback" in verbose.stderr
    assert verbose.stderr.splitlines()[-1] == line


def test_a_plug_in_s_unusable_value_is_one_line(tmp_path: Path) -> None:
    """best_cost returning None fails inside pacs: still one line, blaming the plug-in."""
    old = "    def best_cost(self, x: Point) -> float:\n"
    text = (ROOT / "examples" / "door.py").read_text("utf-8")
    body = text[text.index(old) + len(old) :].split("\n")[0]
    site = faulty(tmp_path, old + body + "\n", old + "        return None  # type: ignore\n")
    out = pacs(site, "run", "--scenario", "door-demo", "--seed", "2")
    assert out.returncode == 3, out.stderr
    (only,) = out.stderr.splitlines()
    assert only.startswith("pacs run: plug-in domain 'door' gave pacs something it cannot use (")


def test_a_plug_in_s_reader_raising_is_one_line_naming_the_file(tmp_path: Path) -> None:
    site = faulty(
        tmp_path,
        '    unknown = set(data) - {"name", "p_open", "node_time"}\n',
        '    data["missing"]\n',
        "door_plugin.py",
    )
    f = tmp_path / "d.toml"
    f.write_text('domain = "door"\np_open = 0.4\n')
    out = pacs(site, "run", "--scenario", str(f))
    assert out.returncode == 2
    assert out.stderr.splitlines() == [
        f"pacs run: {f}: plug-in domain 'door' could not read it: KeyError: 'missing'"
    ]


@pytest.mark.parametrize(
    ("code", "why"),
    [
        ("raise SystemExit(3)\n", "SystemExit: 3"),
        ("print('hello from a plug-in')\n", "it writes to standard output when imported"),
        ("import time\ntime.sleep(60)\n", "its import did not finish within 5 s"),
    ],
    ids=["exits", "prints", "hangs"],
)
def test_a_plug_in_that_misbehaves_at_import_is_left_out(
    tmp_path: Path, code: str, why: str
) -> None:
    site = faulty(tmp_path, "from door import DoorDomain\n", code, "door_plugin.py")
    assert pacs(site, "--version").returncode == 0  # no command that needs no plug-in loads one
    out = pacs(site, "scenario", "list")
    assert out.returncode == 0 and "miura-shirai" in out.stdout
    assert "door-demo" not in out.stdout and "hello" not in out.stdout
    assert out.stderr.splitlines() == [
        f"WARNING pacs.core.plugins: pacs: domain plug-in 'door' left out: {why}"
    ]


HANG = "        while True:  # a planner that never returns\n            pass\n"


@pytest.mark.parametrize("command", ["run", "live"])
def test_a_step_that_never_returns_ends_the_run_at_the_time_limit(
    tmp_path: Path, command: str
) -> None:
    site = faulty(tmp_path, ITERATE, HANG)
    trace = tmp_path / "t.jsonl"
    argv = [command, "--scenario", "door-demo", "--mode", "awp", "--seed", "2", "--time-limit", "1"]
    if command == "live":
        argv += ["--time-scale", "50", "--trace", str(trace)]
    out = pacs(site, *argv)
    assert out.returncode == 2, out.stderr
    line = "a planning step ran for more than the time limit 1 s"
    assert len(out.stderr.splitlines()) == 1 and line in out.stderr
    if command == "live":  # the robot was stopped and took the tentative plan; trace written
        assert "tentative plan" in out.stderr and trace.stat().st_size > 0


def test_a_measurement_that_is_not_a_number_shows_in_every_output(tmp_path: Path) -> None:
    """The protocols allow any JSON value as a measurement: figures, animation, recording
    and plan print it as the domain words it (here by str())."""
    site = faulty(
        tmp_path,
        "        return 0.5 if rng.uniform() < unsure(at) else float(truth)\n",
        '        return "unsure" if rng.uniform() < unsure(at) else '
        '("open" if truth else "shut")\n',
        interpret=("        if measurement == 0.5:\n", '        if measurement == "unsure":\n'),
        opened=(
            "        is_open = measurement == 1.0\n",
            '        is_open = measurement == "open"\n',
        ),
    )
    argv = ["run", "--scenario", "door-demo", "--seed", "1", "--plot", str(tmp_path / "p.png")]
    argv += ["--animate", str(tmp_path / "a.gif"), "--trace", str(tmp_path / "t.jsonl")]
    out = pacs(site, *argv)
    assert out.returncode == 0 and out.stderr == "", out.stderr
    assert (tmp_path / "p.png").stat().st_size > 0 and (tmp_path / "a.gif").stat().st_size > 0
    assert '"measurement": "' in (tmp_path / "t.jsonl").read_text()
    plan = pacs(site, "plan", "--scenario", "door-demo", "--iterations", "1")
    assert plan.returncode == 0 and plan.stderr == "", plan.stderr
    assert "–" in plan.stdout  # the planner has no open_nodes(): optional


def test_truth_fixes_a_plug_in_s_truth(site: Path) -> None:
    """A plug-in with one truth key takes that key's value as its truth (--truth)."""
    for value in ("1", "0"):
        doc = json.loads(
            pacs(
                site, "run", "--scenario", "door-demo", "--truth", f"door_open={value}", "--json"
            ).stdout
        )
        assert doc["door_open"] == float(value)
    out = pacs(site, "run", "--scenario", "door-demo", "--truth", "width=3")
    assert out.returncode == 2
    assert out.stderr.splitlines() == [
        "pacs run: --truth of domain 'door' takes door_open=... (not 'width')"
    ]


@pytest.mark.parametrize(
    ("old", "new", "said"),
    [
        (ITERATE, "        return -5\n", "a planning step returned -5 nodes"),
        (
            "        return [leg for leg in legs if leg[1] > 0.0]\n",
            "        return [(GOAL, -1.0)]\n",
            "route_legs gave",
        ),
        (
            "        return DETOUR if self.detour_cost(x) < self.cost(y, x) else y\n",
            "        return (math.nan, math.nan)\n",
            "an action's target must be two finite numbers",
        ),
    ],
    ids=["negative-count", "negative-leg", "nan-target"],
)
def test_a_plug_in_s_nonsense_is_refused_in_one_line(
    tmp_path: Path, old: str, new: str, said: str
) -> None:
    site = faulty(tmp_path, old, new)
    out = pacs(site, "run", "--scenario", "door-demo", "--mode", "awp", "--truth", "door_open=0")
    assert out.returncode == 3 and out.stdout == "", out.stderr
    assert "Traceback" not in out.stderr
    line = out.stderr.splitlines()[-1]  # (a NaN target also warns that the robot stays)
    assert line.startswith("pacs run: plug-in domain 'door' ") and said in line


def test_a_plug_in_whose_body_cannot_move_is_left_out_at_import(tmp_path: Path) -> None:
    """A speed of 0 (a ZeroDivisionError traceback before): Body refuses it when built,
    here at the plug-in's import, so the plug-in is left out with one warning."""
    site = faulty(
        tmp_path,
        "DETOUR_LEN, SPEED, T_OBS = 700.0, 20.0, 1.0",
        "DETOUR_LEN, SPEED, T_OBS = 700.0, 0.0, 1.0",
    )
    out = pacs(site, "run", "--scenario", "door-demo")
    assert out.returncode == 2 and "Traceback" not in out.stderr
    warning, line = out.stderr.splitlines()
    assert "left out: ValueError: Body.speed must be a positive number of cm/s" in warning
    assert line.startswith("pacs run: no built-in scenario or file named 'door-demo'")


FAKE_ROBOT = '''
from pacs.core.robot import LiveObserver, SimulatedRobot
from pacs.robots.registry import RobotSpec


class Counting(SimulatedRobot):
    """The ideal robot, counting its motion commands (a third robot, from a plug-in)."""

    def __init__(self, request, rng):
        super().__init__(request.domain, rng, request.time_scale, request.truth)
        self.moves = 0
        self.options = dict(request.options)

    def move_towards(self, target, speed):
        self.moves += 1
        super().move_towards(target, speed)

    def report(self):
        return {"name": "counting", "moves": self.moves, **self.options}


class Steps(LiveObserver):
    """Told of every planning step (the plug-in's observer)."""

    def __init__(self, robot):
        self.steps = 0

    def step_started(self, step, allowed):
        self.steps += 1

    def report(self):
        return {"steps": self.steps}


SPEC = RobotSpec("counting", "the ideal robot, counting its commands", make=Counting,
                 observers=lambda robot: [Steps(robot)])
'''


def test_a_robot_registered_by_a_plug_in_runs_live(tmp_path: Path) -> None:
    site = tmp_path / "site"
    site.mkdir()
    (site / "fake_robot.py").write_text(FAKE_ROBOT, "utf-8")
    distribution(site, "fake-robot", "pacs.robots", "counting = fake_robot:SPEC")
    trace = tmp_path / "t.jsonl"
    argv = ["live", "--robot", "counting", "--time-scale", "200", "--trace", str(trace)]
    out = pacs(site, *argv, "--robot-option", "colour=blue", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["route"] in ("gate", "detour") and doc["width"] > 0  # its truth, drawn by seed
    # Its hook's report and its observer's: the summary's robot fields.
    assert doc["robot"]["name"] == "counting" and doc["robot"]["colour"] == "blue"
    assert doc["robot"]["moves"] > 0 and doc["robot"]["steps"] >= 1
    ideal = json.loads(pacs(site, "live", "--time-scale", "200", "--json").stdout)
    assert doc["width"] == ideal["width"]  # the same seed, the same world
    assert '"event": "arrive"' in trace.read_text()
    bad = pacs(site, "live", "--robot", "roomba")
    assert bad.returncode == 2
    assert bad.stderr.splitlines() == [
        "pacs live: unknown robot 'roomba' (choose from ideal, irsim, counting)"
    ]
    refused = pacs(site, "live", "--robot-option", "x=1")
    assert refused.stderr.splitlines() == ["pacs live: --robot-option is for plug-in robots"]
