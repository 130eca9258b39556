"""Runs recorded for Foxglove (``--record run.mcap``): read back with the ``mcap`` reader.

Each recording is checked against the trace the same run wrote: its channels
and schemas, how many messages each topic has, their timestamps (robot time in
ns), and what they carry (positions in m, beliefs that contain the true width).
"""

from __future__ import annotations

import dataclasses
import errno
import importlib.util
import itertools
import json
import math
import os
import subprocess
import sys
import threading
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap.records import Footer
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

from helpers import example
from pacs import cli
from pacs.cli import commands
from pacs.core.trace import Trial
from pacs.domains import load_scenario, spec_of

SCENARIOS = {"miura-shirai": ["gate"], "building-small": ["door 1", "door 2"]}
#: The topics every recording of a built-in world has (``/planner/pwa`` only with PWA).
ALWAYS = {
    "/map": "foxglove.SceneUpdate",
    "/openings": "foxglove.SceneUpdate",
    "/robot/pose": "foxglove.PoseInFrame",
    "/robot/path": "foxglove.PosesInFrame",
    "/planner/fss": "foxglove.SceneUpdate",
    "/planner/step": "pacs.PlanningStep",
    "/log": "foxglove.Log",
}


@dataclass
class Recording:
    """A file read back: its channels, metadata and messages in file order."""

    schemas: dict[str, tuple[str, str, str]]  # topic → (schema, schema encoding, encoding)
    counts: dict[str, int]  # from the summary's statistics
    start: int
    end: int
    metadata: dict[str, dict[str, str]]
    messages: list[tuple[str, int, int, Any]]  # (topic, log time, publish time, decoded)

    def of(self, topic: str) -> list[tuple[int, Any]]:
        return [(t, m) for top, t, _, m in self.messages if top == topic]


def read(path: Path) -> Recording:
    """Read ``path`` with the mcap reader (CRCs checked) and decode every message."""
    with path.open("rb") as f:
        records = list(StreamReader(f, validate_crcs=True).records)
    assert isinstance(records[-1], Footer)  # the file is finished, not cut short
    decoders: dict[int, Any] = {}
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        stats = summary.statistics
        schemas = {
            c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].encoding,
                      c.message_encoding)
            for c in summary.channels.values()
        }  # fmt: skip
        counts = {summary.channels[i].topic: n for i, n in stats.channel_message_counts.items()}
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        messages = []
        for schema, channel, msg in reader.iter_messages(log_time_order=False):
            if channel.message_encoding == "json":
                body: Any = json.loads(msg.data)
            else:
                if channel.id not in decoders:
                    decoders[channel.id] = DecoderFactory().decoder_for("protobuf", schema)
                body = decoders[channel.id](msg.data)
            messages.append((channel.topic, msg.log_time, msg.publish_time, body))
    return Recording(
        schemas, counts, stats.message_start_time, stats.message_end_time, metadata, messages
    )


def ns(t: float) -> int:
    return round(t * 1e9)


def logged_at(ev: dict[str, Any]) -> float:
    """The documented rule: an observation, an initial computation, a PWA step when it ends."""
    ends = ev["event"] == "observe" or (ev["event"] == "plan" and ev["case"] in ("initial", "pwa"))
    return ev["t"] + (ev["duration"] if ends else 0.0)


def stamp_ns(msg: Any) -> int:
    return int(msg.timestamp.seconds) * 1_000_000_000 + int(msg.timestamp.nanos)


def yaw(msg: Any) -> float:
    """The heading (rad) of a decoded ``PoseInFrame``."""
    q = msg.pose.orientation
    return 2.0 * math.atan2(q.z, q.w)


def load_trace(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text("utf-8").splitlines()]


def check_against_trace(rec: Recording, events: list[dict[str, Any]], scenario: str) -> None:
    """Channels, schemas, counts and timestamps of ``rec`` against the run's trace."""
    kinds = Counter(e["event"] for e in events)
    plans = [e for e in events if e["event"] == "plan" and e["case"] != "pwa"]
    pwa = [e for e in events if e["event"] == "plan" and e["case"] == "pwa"]
    observes = [e for e in events if e["event"] == "observe"]
    moves = [e for e in events if e["event"] == "move"]
    beliefs = {"/belief/" + n.replace(" ", "_"): "pacs.Belief" for n in SCENARIOS[scenario]}
    expected = {**ALWAYS, **beliefs, **({"/planner/pwa": "pacs.PwaStep"} if pwa else {})}
    # Channels and schemas: the well-known ones in protobuf, ours in JSON with a JSON Schema.
    assert {t: s for t, (s, _, _) in rec.schemas.items()} == expected
    for schema, schema_encoding, encoding in rec.schemas.values():
        wanted = (
            ("protobuf", "protobuf") if schema.startswith("foxglove.") else ("jsonschema", "json")
        )
        assert (schema_encoding, encoding) == wanted
    # Message counts, from the trace.
    want = {
        "/map": 1,
        "/openings": 1 + len(observes),
        "/robot/path": 1 + len(moves),
        "/planner/fss": len(plans) + kinds["commit"] + len(observes) + kinds["decide"],
        "/planner/step": len(plans),
        "/log": len(events),
        **dict.fromkeys(beliefs, 1 + len(observes)),
        **({"/planner/pwa": len(pwa)} if pwa else {}),
    }
    got = Counter(topic for topic, *_ in rec.messages)
    assert {t: got[t] for t in want} == want
    assert rec.counts == dict(got)
    # Timestamps: robot time in ns, written in time order, header stamps equal to log times.
    times = [t for _, t, _, _ in rec.messages]
    assert times == sorted(times) and all(p == t for _, t, p, _ in rec.messages)
    ends = [ns(logged_at(e)) for e in events] + [ns(m["t"] + m["duration"]) for m in moves]
    assert rec.start == 0 and rec.end == max(ends)
    for topic, t, _, msg in rec.messages:
        if topic in ("/robot/pose", "/robot/path", "/log"):
            assert stamp_ns(msg) == t
    logs = rec.of("/log")
    assert [t for t, _ in logs] == sorted(ns(logged_at(e)) for e in events)
    assert Counter(m.name for _, m in logs) == Counter(f"pacs.{e['event']}" for e in events)
    assert sum(m.level == 1 for _, m in logs) == len(moves) + len(pwa)  # Debug
    # What they carry: planning steps, the FSS of each step, the robot's poses (m).
    steps = [m for _, m in rec.of("/planner/step")]
    assert [(s["iteration"], s["case"], s["nodes"]) for s in steps] == [
        (e["iteration"], e["case"], e["nodes"]) for e in plans
    ]
    fss_at: dict[int, list[list[tuple[float, float]]]] = defaultdict(list)
    for t, upd in rec.of("/planner/fss"):
        for ent in upd.entities:
            if ent.id == "fss":
                fss_at[t].append(
                    sorted(
                        (round(s.pose.position.x * 100, 6), round(s.pose.position.y * 100, 6))
                        for s in ent.spheres
                    )
                )
    want_fss: dict[int, list[list[tuple[float, float]]]] = defaultdict(list)
    for e in [*plans, *(e for e in events if e["event"] == "commit")]:
        shown = e["t"] + e["duration"] if e.get("case") == "initial" else e["t"]
        want_fss[ns(shown)].append(sorted((round(x, 6), round(y, 6)) for x, y in e["fss"]))
    assert {k: sorted(v) for k, v in fss_at.items()} == {k: sorted(v) for k, v in want_fss.items()}
    poses = rec.of("/robot/pose")
    at = {t: (m.pose.position.x * 100, m.pose.position.y * 100) for t, m in poses}
    assert poses[0][0] == 0 and at[0] == pytest.approx(tuple(events[0]["position"]))
    for mv in moves:
        assert at[ns(mv["t"] + mv["duration"])] == pytest.approx(tuple(mv["to"]), abs=1e-6)
        assert ns(mv["t"]) in at
    for mv in moves:  # a straight move: the robot heads along it all the way
        (x0, y0), (x1, y1) = mv["position"], mv["to"]
        straight = math.isclose(math.dist((x0, y0), (x1, y1)), mv["speed"] * mv["duration"])
        if straight and mv["duration"] > 0.2:  # (two pose periods: poses inside it)
            yaws = [yaw(m) for t, m in poses if ns(mv["t"]) < t < ns(mv["t"] + mv["duration"])]
            assert yaws and yaws == pytest.approx([math.atan2(y1 - y0, x1 - x0)] * len(yaws))
    last = moves[-1]  # (a live run's arrive event comes a moment after its last move ends)
    end = next(e for e in reversed(events) if e["event"] in ("arrive", "cancel"))
    assert poses[-1][0] == ns(last["t"] + last["duration"])
    assert at[poses[-1][0]] == pytest.approx(tuple(end["position"]), abs=1e-6)
    last_path = rec.of("/robot/path")[-1][1].poses[-1].position
    assert (last_path.x * 100, last_path.y * 100) == pytest.approx(tuple(end["position"]))


def check_beliefs(rec: Recording, scenario: str, truth: dict[str, Any]) -> None:
    """Each belief starts at the prior, only narrows, and always holds the true width."""
    s = load_scenario(scenario)
    hook = spec_of(s).scene
    assert hook is not None
    widths = truth.get("widths", [truth.get("width")])
    for o, w in zip(hook(s, None).openings, widths, strict=True):
        assert o.prior is not None
        seq = [m for _, m in rec.of("/belief/" + o.name.replace(" ", "_"))]
        assert (seq[0]["lo"], seq[0]["hi"]) == pytest.approx((o.prior[0] / 100, o.prior[1] / 100))
        for a, b in itertools.pairwise(seq):
            assert b["lo"] >= a["lo"] - 1e-12 and b["hi"] <= a["hi"] + 1e-12
        for m in seq:
            assert m["lo"] - 1e-9 <= w / 100 <= m["hi"] + 1e-9 and m["width"] == pytest.approx(
                w / 100
            )
            r = m["robot_width"]
            assert m["status"] == (
                "pass" if m["lo"] >= r else "impassable" if m["hi"] <= r else "undecided"
            )
        assert [m["observations"] for m in seq] == sorted(m["observations"] for m in seq)
    final = rec.of("/openings")[-1][1]
    assert {e.id for e in final.entities} == {f"opening/{n}" for n in SCENARIOS[scenario]}


@pytest.fixture(
    scope="module", params=[(s, m) for s in SCENARIOS for m in ("sequential", "both")], ids=str
)
def recorded(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> tuple[str, str, Path, Path]:
    scenario, mode = request.param
    out = tmp_path_factory.mktemp("rec")
    trace, record = out / "t.jsonl", out / "r.mcap"
    argv = ["run", "--scenario", scenario, "--mode", mode, "--seed", "2", "--json"]
    assert cli.main([*argv, "--trace", str(trace), "--record", str(record)]) == 0
    return scenario, mode, trace, record


def test_a_run_s_recording_matches_its_trace(recorded: tuple[str, str, Path, Path]) -> None:
    scenario, mode, trace, record = recorded
    events = load_trace(trace)
    rec = read(record)
    check_against_trace(rec, events, scenario)
    meta = rec.metadata["pacs"]
    assert (meta["mode"], meta["seed"], meta["scenario"]) == (mode, "2", scenario)
    assert meta["clock"] == "modelled" and float(meta["node_time"]) > 0
    check_beliefs(rec, scenario, json.loads(meta["truth"]))
    assert ("/planner/pwa" in rec.schemas) == (mode == "both")


def test_the_trace_is_the_same_with_a_recording(
    recorded: tuple[str, str, Path, Path], tmp_path: Path
) -> None:
    scenario, mode, trace, _ = recorded
    plain = tmp_path / "plain.jsonl"
    assert (
        cli.main(
            [
                "run",
                "--scenario",
                scenario,
                "--mode",
                mode,
                "--seed",
                "2",
                "--json",
                "--trace",
                str(plain),
            ]
        )
        == 0
    )
    assert plain.read_bytes() == trace.read_bytes()


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_a_live_run_s_recording_matches_its_trace(scenario: str, tmp_path: Path) -> None:
    trace, record = tmp_path / "t.jsonl", tmp_path / "r.mcap"
    argv = ["live", "--scenario", scenario, "--time-scale", "500", "--json"]
    assert cli.main([*argv, "--trace", str(trace), "--record", str(record)]) == 0
    rec = read(record)
    check_against_trace(rec, load_trace(trace), scenario)
    check_beliefs(rec, scenario, json.loads(rec.metadata["pacs"]["truth"]))
    assert rec.metadata["pacs"]["clock"] == "measured"


def test_the_same_seed_gives_the_same_bytes_in_another_process(tmp_path: Path) -> None:
    here, there, other = tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "c.mcap"
    argv = ["run", "--scenario", "miura-shirai", "--seed", "3", "--json", "--record"]
    assert cli.main([*argv, str(here)]) == 0
    proc = subprocess.run(
        [sys.executable, "-m", "pacs.cli", *argv, str(there)],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert here.read_bytes() == there.read_bytes()
    assert cli.main([*argv[:4], "4", "--json", "--record", str(other)]) == 0
    assert other.read_bytes() != here.read_bytes()  # another seed, another run


def _no_trial(*args: Any, **kwargs: Any) -> Any:
    raise AssertionError("the run was computed before the output was refused")


@pytest.mark.parametrize("command", ["run", "live"])
@pytest.mark.parametrize(
    ("where", "needle"),
    [
        ("missing/r.mcap", "no directory"),
        (".", "it is a directory"),
        ("r.bag", "a recording is an MCAP file (.mcap), not .bag"),
        ("r", "a recording is an MCAP file (.mcap), and this path has no suffix"),
    ],
)
def test_an_unwritable_record_path_is_one_line_exit_2_before_the_run(
    command: str,
    where: str,
    needle: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(commands, "run_trial", _no_trial)
    monkeypatch.setattr(commands, "drive", _no_trial)
    trace = tmp_path / "t.jsonl"
    code = cli.main([command, "--trace", str(trace), "--record", str(tmp_path / where)])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1 and needle in err, err
    assert err.startswith(f"pacs {command}: ") and not trace.exists()


@pytest.mark.parametrize(
    ("command", "module", "package"),
    [
        ("run", "foxglove", "foxglove-sdk"),
        ("live", "foxglove", "foxglove-sdk"),
        ("run", "mcap", "mcap"),
    ],
)
def test_without_the_record_extra_record_is_one_line_exit_2(
    command: str, module: str, package: str, tmp_path: Path
) -> None:
    trace, record = tmp_path / "t.jsonl", tmp_path / "r.mcap"
    code = (
        f"import sys; sys.modules[{module!r}] = None\n"  # as if it were not installed
        "from pacs.cli import main\n"
        f"argv = [{command!r}, '--trace', {str(trace)!r}, '--record', {str(record)!r}]\n"
        "raise SystemExit(main(argv))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"pacs {command}: --record needs {package} ("), proc.stderr
    assert "pip install -e '.[record]'" in proc.stderr
    assert not trace.exists() and not record.exists()


def test_a_recording_that_fails_leaves_no_file_and_the_trace_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A disk filling up as the file is written: one line, exit 2, no half-written file."""

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)  # the recording's write, after the trace's
    trace, record = tmp_path / "t.jsonl", tmp_path / "r.mcap"
    code = cli.main(["run", "--trace", str(trace), "--record", str(record)])
    _, err = capsys.readouterr()
    assert code == 2 and err == f"pacs run: --record {record}: No space left on device\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.jsonl"]  # no temporary left
    assert load_trace(trace)[-1]["event"] == "arrive"


def test_a_writer_that_drops_messages_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The SDK reports a failed log on stderr only: the summary read back must count it."""
    from pacs import recording

    real = recording._channel

    class Dropping:
        def __init__(self, ch: Any) -> None:
            self.ch = ch

        def log(self, body: Any, log_time: int) -> None:
            if not isinstance(body, dict):  # every JSON message is lost
                self.ch.log(body, log_time=log_time)

    monkeypatch.setattr(recording, "_channel", lambda ctx, m: Dropping(real(ctx, m)))
    trial = Trial("both", 1, {"width": 50.0})
    with pytest.raises(ValueError, match="lost 1 of 3 messages"):
        recording.record_run(trial, tmp_path / "r.mcap", load_scenario("miura-shirai"))
    assert list(tmp_path.iterdir()) == []


def test_a_trace_with_nothing_in_time_records_the_world_and_its_events(tmp_path: Path) -> None:
    from pacs import recording

    s = load_scenario("building-small")
    trial = Trial("both", 1, {"widths": [60.0, 70.0]})
    path = tmp_path / "empty.mcap"
    counts = recording.record_run(trial, path, s)
    assert counts == {"/map": 1, "/openings": 1, "/belief/door_1": 1, "/belief/door_2": 1}
    assert read(path).counts == counts
    no_world = recording.record_run(trial, tmp_path / "none.mcap", None)
    assert no_world == {}
    trial.events.append({"t": math.nan, "event": "arrive", "position": [0.0, 0.0]})
    with pytest.raises(ValueError, match="not finite"):
        recording.record_run(trial, tmp_path / "bad.mcap", s)
    assert not (tmp_path / "bad.mcap").exists()


ROOT = Path(__file__).resolve().parent.parent


def test_the_docs_page_lists_every_topic_with_its_schema() -> None:
    from pacs import recording

    text = (ROOT / "docs" / "recording.md").read_text("utf-8")
    for topic, (schema, _) in recording.TOPICS.items():
        assert f"| `{topic}` | `{schema}` |" in text, topic


def _picture_script() -> Any:
    spec = importlib.util.spec_from_file_location(
        "recording_picture", ROOT / "scripts" / "recording_picture.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_picture_is_drawn_from_the_file_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    record, png = tmp_path / "r.mcap", tmp_path / "r.png"
    assert (
        cli.main(["run", "--mode", "both", "--seed", "1", "--json", "--record", str(record)]) == 0
    )
    script = _picture_script()
    messages = script.read(record)
    at = script.default_time(messages)
    shown = script.scene_at(messages, at)
    assert {e.id for e in shown["/planner/fss"].values()} >= {
        "fss",
        "best subgoal",
        "consistent segment",
    }
    end = script.scene_at(messages, max(t for _, t, _ in messages))
    assert "/planner/fss" not in end or not end["/planner/fss"]  # cleared at the decision
    (gate,) = end["/openings"].values()
    assert "impassable" in gate.texts[0].text  # seed 1: W = 56.5 cm < 60 cm, told by the belief
    assert script.main([str(record), str(png)]) == 0 and png.stat().st_size > 10_000
    assert f"at t = {at / 1e9:.3f} s" in capsys.readouterr().out


def test_compare_records_the_both_run(tmp_path: Path) -> None:
    record = tmp_path / "r.mcap"
    assert cli.main(["run", "--compare", "--seed", "2", "--json", "--record", str(record)]) == 0
    assert read(record).metadata["pacs"]["mode"] == "both"


def test_a_cancelled_live_run_is_recorded_as_far_as_it_went(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = commands.drive

    def cancelled_at_once(spec: Any, request: Any) -> Any:
        cancel = threading.Event()
        cancel.set()
        return real(spec, dataclasses.replace(request, cancel=cancel))

    monkeypatch.setattr(commands, "drive", cancelled_at_once)
    trace, record = tmp_path / "t.jsonl", tmp_path / "r.mcap"
    argv = ["live", "--time-scale", "400", "--json", "--trace", str(trace), "--record", str(record)]
    assert cli.main(argv) == 130
    events = load_trace(trace)
    assert events[-1]["event"] == "cancel"
    rec = read(record)
    logs = rec.of("/log")
    assert len(logs) == len(events) and logs[-1][1].level == 3  # the cancel, as a warning
    assert rec.metadata["pacs"]["t_decide"] == "nan"


def test_the_robot_heads_where_it_moves_even_along_x(tmp_path: Path) -> None:
    """Heading 0 (along +x) is a heading, not a missing one."""
    from pacs import recording

    trial = Trial("sequential", 1, {})
    trial.events += [
        {"t": 0.0, "event": "move", "position": [0.0, -100.0], "to": [0.0, 0.0], "speed": 50.0,
         "duration": 2.0},
        {"t": 2.0, "event": "move", "position": [0.0, 0.0], "to": [100.0, 0.0], "speed": 50.0,
         "duration": 2.0},
        {"t": 4.0, "event": "arrive", "position": [100.0, 0.0], "route": "x"},
    ]  # fmt: skip
    recording.record_run(trial, tmp_path / "r.mcap")
    poses = read(tmp_path / "r.mcap").of("/robot/pose")
    up = [m.pose.orientation for t, m in poses if t < 2_000_000_000]
    along = [m.pose.orientation for t, m in poses if t >= 2_000_000_000]
    assert len(poses) == 41 and up and along
    assert all(q.z == pytest.approx(math.sin(math.pi / 4)) for q in up)
    assert all(q.z == 0.0 and q.w == 1.0 for q in along)


def test_a_domain_without_a_scene_records_its_trace_alone(tmp_path: Path) -> None:
    """The example domain (examples/door.py) gives no scene: no map, openings or beliefs."""
    from pacs import recording
    from pacs.core.sim import run_trial

    trial = run_trial(example("door").DoorDomain(), "both", seed=1)
    counts = recording.record_run(trial, tmp_path / "door.mcap")
    assert set(counts) == set(ALWAYS) - {"/map", "/openings"} | {"/planner/pwa"}
    assert counts["/log"] == len(trial.events)
    assert read(tmp_path / "door.mcap").counts == counts


@pytest.mark.parametrize("t", [2.0**32, 1e300, -1.0])
def test_a_time_a_recording_cannot_hold_is_one_line(tmp_path: Path, t: float) -> None:
    """Timestamps' seconds are 32-bit: a later (or negative) robot time is refused in
    one line, nothing is left at the path (an OverflowError traceback before)."""
    from pacs import recording

    trial = Trial("both", 1, {"width": 50.0})
    trial.events.append({"t": t, "event": "arrive", "position": [0.0, 0.0]})
    with pytest.raises(ValueError, match="a recording's times run from 0 to 4294967295 s"):
        recording.record_run(trial, tmp_path / "r.mcap", load_scenario("miura-shirai"))
    assert list(tmp_path.iterdir()) == []
