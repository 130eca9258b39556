"""Animated runs (``pacs run/live --animate``): drawn from the trace, for every domain."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar

import matplotlib.animation
import numpy as np
import pytest
from PIL import Image

from helpers import example, tiny
from pacs import cli
from pacs.animation import (
    MAX_FPS,
    MAX_FRAMES,
    animate_run,
    check_animation_path,
    figure_at,
    frame_count,
)
from pacs.animation.frames import Frames
from pacs.animation.story import PLANNING_SHARE, MoveKind, Story, TimeWarp
from pacs.cli import commands, reports
from pacs.core.sim import run_trial
from pacs.core.trace import Trial
from pacs.domains import load_scenario, make_domain, registered, scenario_to_toml, spec

#: A small scenario per registered domain (a new domain's first built-in otherwise).
SMALL = {"gate": tiny, "doors": lambda: load_scenario("building-small")}


def small(domain: str) -> Any:
    if domain in SMALL:
        return SMALL[domain]()
    return load_scenario(next(iter(spec(domain).builtins)))


def gif_frames(path: Path) -> int:
    with Image.open(path) as im:
        assert im.format == "GIF"
        return int(im.n_frames)


def ev(t: float, event: str, at: tuple[float, float], **fields: Any) -> dict[str, Any]:
    return {"t": t, "event": event, "position": list(at), **fields}


def plan(t: float, case: str, at: tuple[float, float], fss: list[list[float]], d_a: float) -> Any:
    return ev(
        t, "plan", at, iteration=0, nodes=10, duration=1.0, case=case, fss=fss,
        best_subgoal=[0.0, 100.0], d_a=d_a, d_all=1.0, predicted=1.0, best_cost=20.0,
    )  # fmt: skip


def synthetic() -> Trial:
    """A hand-made trace: initial FSS, Case 1 at 10 cm/s, Case 2a at 5 cm/s, PWA, a long route."""
    pwa = {"nodes": 5, "duration": 0.5, "case": "pwa"}
    events = [
        plan(0.0, "initial", (0, 0), [[0, 100], [50, 100], [100, 100]], 0.0),
        plan(1.0, "1", (0, 0), [[0, 100], [50, 100]], 50.0),
        ev(1.0, "move", (0, 0), to=[0, 10], speed=10.0, duration=1.0, planning=True),
        plan(2.0, "2a", (0, 10), [[0, 100]], 40.0),
        ev(2.0, "move", (0, 10), to=[0, 15], speed=5.0, duration=1.0, planning=True),
        ev(3.0, "commit", (0, 15), action="observe", subgoal=[0, 100], case="done", cost=20.0,
           fss=[[0, 100]]),
        ev(3.0, "plan", (0, 15), iteration=0, state=0, **pwa),
        ev(3.0, "move", (0, 15), to=[0, 100], speed=10.0, duration=8.5),
        ev(3.5, "plan", (0, 15), iteration=0, state=1, **pwa),
        ev(4.0, "plan", (0, 15), iteration=1, state=0, **pwa),
        ev(11.5, "observe", (0, 100), duration=1.0, measurement=3.0, outcome="undecided", bin=0),
        ev(12.5, "commit", (0, 100), action="commit", subgoal=[300, 300], case="done", cost=1.0,
           fss=[[300, 300]]),
        ev(12.5, "decide", (0, 100), route="detour"),
        ev(12.5, "move", (0, 100), to=[300, 300], speed=10.0, duration=100.0, route="detour"),
        ev(112.5, "arrive", (300, 300), route="detour"),
    ]  # fmt: skip
    return Trial(mode="both", seed=0, truth={"open": True}, events=events)


# -- the trace, sorted out --------------------------------------------------------------


def test_story_reads_moves_cases_and_a_schematic_route() -> None:
    s = Story.of(synthetic())
    assert [(m.kind, m.case) for m in s.moves] == [
        (MoveKind.PLANNING, "1"),
        (MoveKind.PLANNING, "2a"),
        (MoveKind.FP, ""),
        (MoveKind.ROUTE, ""),
    ]
    route = s.moves[-1]
    assert len(route.path) == 5 and route.path[-1] == (300.0, 300.0)  # a corridor, not a chord
    assert s.position(1.5) == pytest.approx((0.0, 5.0))
    assert s.position(112.5) == pytest.approx((300.0, 300.0))
    assert s.end == 112.5
    assert [len(ep) for ep in s.episodes()] == [4, 1] and s.prunes()


def test_a_trace_value_that_is_not_finite_is_refused() -> None:
    tr = synthetic()
    tr.events[2]["to"] = [math.nan, 0.0]
    with pytest.raises(ValueError, match="not finite"):
        Story.of(tr)
    with pytest.raises(ValueError, match="no events"):
        Story.of(Trial(mode="both", seed=0, truth={}))
    still = Trial(mode="both", seed=0, truth={}, events=[ev(0.0, "arrive", (0, 0), route="r")])
    with pytest.raises(ValueError, match="spans no time"):
        Story.of(still)


def test_time_warp_one_rate_while_planning_compressed_driving_and_slower_2a() -> None:
    s = Story.of(synthetic())
    w = TimeWarp.of(s)
    assert np.all(np.diff(w.u) > 0) and w.t[0] == 0.0 and w.t[-1] == s.end
    rate = [float(np.diff(w.forward([a, b]))[0]) / (b - a) for a, b in ((0, 1), (1, 2), (2, 3))]
    assert rate == pytest.approx([rate[0]] * 3)  # every planning step at one rate
    busy = sum(float(np.diff(w.forward([a, b]))[0]) for a, b in ((0, 3.0), (3.0, 4.5)))
    assert busy / float(w.u[-1]) == pytest.approx(PLANNING_SHARE, rel=1e-6)
    assert float(np.diff(w.forward([12.5, 112.5]))[0]) < 100.0 * rate[0]  # the drive compressed

    def shown_speed(a: float, b: float) -> float:  # cm per unit of display time
        ua, ub = w.forward([a, b])
        return math.dist(s.position(a), s.position(b)) / float(ub - ua)

    assert shown_speed(1.0, 2.0) == pytest.approx(2 * shown_speed(2.0, 3.0))  # Case 2a: half v
    times = w.frame_times(40, hold=5)
    assert times[0] == 0.0 and np.all(np.diff(times) >= 0) and np.all(times[-5:] == s.end)


def test_no_compression_when_planning_already_fills_the_run() -> None:
    tr = synthetic()
    tr.events = tr.events[:5]  # planning only, moving while planning
    w = TimeWarp.of(Story.of(tr))
    assert w.u == pytest.approx(w.t)


# -- the frames ---------------------------------------------------------------------------


def frame(t: float) -> Frames:
    tr = synthetic()
    story = Story.of(tr)
    fr = Frames(story, TimeWarp.of(story), tr, None, "modelled", "")
    fr.draw(t)
    return fr


def test_frame_shows_fss_pruned_segment_and_slower_robot_in_case_2a() -> None:
    fr = frame(2.5)
    assert fr.fss.get_offsets().tolist() == [[0.0, 100.0]]
    assert sorted(map(tuple, fr.pruned.get_offsets().tolist())) == [(50.0, 100.0), (100.0, 100.0)]
    xs, ys = fr.segment.get_data()
    assert math.dist((xs[0], ys[0]), (xs[1], ys[1])) == pytest.approx(40.0)  # D_a*
    assert fr.robot.get_offsets().tolist() == [[0.0, 12.5]]
    text = fr.text.get_text()
    assert "Case 2a" in text and "v = 5 cm/s" in text
    assert fr.cursor.get_xdata()[0] == 2.5
    assert len(fr.trail.get_segments()) == 2  # the two moves made while planning


def test_frame_hides_the_fss_until_the_initial_computation_ends() -> None:
    fr = frame(0.5)
    assert len(fr.fss.get_offsets()) == 0
    assert "initial FSS computation" in fr.text.get_text()


def test_frame_lists_the_pwa_states_and_the_resumed_one() -> None:
    text = frame(4.2).text.get_text()
    assert "2 predicted states" in text
    assert "state 0: level 0 prepared, planning…" in text and "state 1: level 0 prepared" in text
    after = frame(60.0)
    text = after.text.get_text()
    assert "state 0: resumes its planner prepared to level 1" in text
    assert "predicted states" not in text  # the action is over: no stale PWA panel
    assert "route decided: detour" in text and len(after.fss.get_offsets()) == 0
    assert "M = 3.0" in text  # the generic domain: no sensing model, no ± e
    assert after.obs.get_offsets().tolist() == [[0.0, 100.0]]


def test_generic_map_for_a_domain_without_a_drawing(tmp_path: Path) -> None:
    door = example("door")
    trial = run_trial(door.DoorDomain(), "both", seed=1)
    fig = figure_at(trial, 0.5)
    labels = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts]
    assert "candidates (from the trace)" in labels
    out = tmp_path / "door.gif"
    assert animate_run(trial, out, fps=2, frames=6) == 6
    assert 1 < gif_frames(out) <= 6


# -- files ---------------------------------------------------------------------------------


def test_the_domains_listed_here_are_the_registered_ones() -> None:
    assert set(SMALL) <= set(registered())


@pytest.mark.parametrize("domain", registered())
def test_every_registered_domain_animates_to_a_gif(domain: str, tmp_path: Path) -> None:
    s = small(domain)
    trial = run_trial(make_domain(s), "both", seed=2)
    out = tmp_path / "run.gif"
    assert animate_run(trial, out, s, fps=4, frames=8) == 8
    assert 1 < gif_frames(out) <= 8
    with Image.open(out) as im:
        assert im.size == (800, 512)
    again = tmp_path / "again.gif"
    animate_run(trial, again, s, fps=4, frames=8)
    assert again.read_bytes() == out.read_bytes()  # deterministic
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again.gif", "run.gif"]  # no temporary


def test_frame_count_is_bounded() -> None:
    assert frame_count(1) >= 2
    assert frame_count(MAX_FPS) == MAX_FRAMES  # 30 fps × 13.5 s would be 405
    assert all(frame_count(f) <= MAX_FRAMES for f in range(1, MAX_FPS + 1))
    with pytest.raises(ValueError, match="fps"):
        frame_count(MAX_FPS + 1)
    with pytest.raises(ValueError, match="frames"):
        animate_run(synthetic(), "x.gif", frames=MAX_FRAMES + 1)
    assert (reports.DEFAULT_FPS, reports.MAX_FPS) == (10, MAX_FPS)


def test_mp4_without_ffmpeg_is_refused(monkeypatch) -> None:
    monkeypatch.setattr(matplotlib.animation.writers, "is_available", lambda name: False)
    with pytest.raises(ValueError, match="needs ffmpeg"):
        check_animation_path("run.mp4")
    check_animation_path("run.gif")


class FakeFFMpeg:
    """Stands in for matplotlib's ffmpeg writer: counts the frames, writes their count."""

    frames: ClassVar[list[tuple[int, int]]] = []

    def __init__(self, fps: int, **kwargs: Any) -> None:
        self.fps = fps

    @contextlib.contextmanager
    def saving(self, fig: Any, path: str, dpi: float) -> Iterator[None]:
        self.fig, self.path = fig, path
        yield
        Path(path).write_text(str(len(FakeFFMpeg.frames)), "utf-8")

    def grab_frame(self) -> None:
        self.fig.canvas.draw()  # what the real writer does: the whole figure, every frame
        FakeFFMpeg.frames.append(self.fig.canvas.get_width_height())


def test_mp4_goes_through_the_ffmpeg_writer_frame_by_frame(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setattr(matplotlib.animation.writers, "is_available", lambda name: True)
    monkeypatch.setattr(matplotlib.animation, "FFMpegWriter", FakeFFMpeg)
    FakeFFMpeg.frames = []
    out = tmp_path / "run.mp4"
    assert animate_run(synthetic(), out, fps=3, frames=5) == 5
    assert FakeFFMpeg.frames == [(800, 512)] * 5 and out.read_text("utf-8") == "5"


@pytest.mark.skipif(not matplotlib.animation.writers.is_available("ffmpeg"), reason="no ffmpeg")
def test_mp4_with_ffmpeg(tmp_path: Path) -> None:
    out = tmp_path / "run.mp4"
    animate_run(synthetic(), out, fps=3, frames=5)
    assert out.read_bytes()[4:8] == b"ftyp"


# -- the command line ----------------------------------------------------------------------


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _no_trial(*args: Any, **kwargs: Any) -> Any:
    raise AssertionError("the run was computed before the output was refused")


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["run", "--animate", "run.png"], "unsupported animation format .png"),
        (["run", "--animate", "run"], "unsupported animation format no suffix"),
        (["live", "--animate", "run.avi"], "unsupported animation format .avi"),
        (["run", "--animate", "run.gif", "--fps", "0"], "--fps must be an integer"),
        (["live", "--fps", str(MAX_FPS + 1)], "--fps must be an integer"),
        (["run", "--animate", "/nonexistent/dir/run.gif"], "cannot write"),
    ],
)
def test_bad_animation_options_are_one_line_exit_2(
    capsys, monkeypatch, argv: list[str], needle: str
) -> None:
    monkeypatch.setattr(commands, "run_trial", _no_trial)
    monkeypatch.setattr(commands, "drive", _no_trial)
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and needle in err and err.count("\n") == 1


@pytest.mark.parametrize("command", ["run", "live"])
def test_mp4_without_ffmpeg_exits_2_before_computing(capsys, monkeypatch, command: str) -> None:
    monkeypatch.setattr(matplotlib.animation.writers, "is_available", lambda name: False)
    monkeypatch.setattr(commands, "run_trial", _no_trial)
    monkeypatch.setattr(commands, "drive", _no_trial)
    code, out, err = run(capsys, command, "--animate", "run.mp4")
    assert code == 2 and out == "" and err.count("\n") == 1 and "needs ffmpeg" in err


def scenario_file(tmp_path: Path) -> str:
    path = tmp_path / "tiny.toml"
    path.write_text(scenario_to_toml(tiny()), "utf-8")
    return str(path)


def test_run_animate_writes_a_gif_and_leaves_the_trace_unchanged(capsys, tmp_path: Path) -> None:
    scen = scenario_file(tmp_path)
    plain, animated, gif = tmp_path / "a.jsonl", tmp_path / "b.jsonl", tmp_path / "run.gif"
    assert run(capsys, "run", "--scenario", scen, "--trace", str(plain))[0] == 0
    argv = ["run", "--scenario", scen, "--trace", str(animated), "--animate", str(gif)]
    assert run(capsys, *argv, "--fps", "1")[0] == 0
    assert animated.read_bytes() == plain.read_bytes()
    assert 1 < gif_frames(gif) <= frame_count(1)


def test_live_animate_writes_a_gif(capsys, tmp_path: Path) -> None:
    gif = tmp_path / "live.gif"
    argv = ["live", "--scenario", scenario_file(tmp_path), "--time-scale", "500"]
    code, out, _ = run(capsys, *argv, "--animate", str(gif), "--fps", "1")
    assert code == 0 and "route" in out
    assert 1 < gif_frames(gif) <= frame_count(1)


def legend_labels(fr: Frames) -> list[str]:
    return [t.get_text() for ax in fr.fig.axes if ax.get_legend() for t in ax.get_legend().texts]


def test_the_legend_lists_only_what_is_drawn() -> None:
    assert "pruned this episode" in legend_labels(frame(2.5))
    tr = synthetic()
    for e in tr.events:
        if "fss" in e:
            e["fss"] = [[0.0, 100.0]]  # nothing is ever pruned
    story = Story.of(tr)
    labels = legend_labels(Frames(story, TimeWarp.of(story), tr, None, "modelled", ""))
    assert "pruned this episode" not in labels and "FSS (candidates left)" in labels
    assert "Case 2a: refine while moving slower" in labels  # a lane drawn in the time bar


def test_a_failing_ffmpeg_is_one_line_exit_2_and_leaves_no_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """An ffmpeg that exits 1 (a broken install, an unknown codec): no traceback, no file."""
    fake = tmp_path / "ffmpeg"
    fake.write_text('#!/bin/sh\necho "first line" >&2\necho "cannot encode h264" >&2\nexit 1\n')
    fake.chmod(0o755)
    monkeypatch.setitem(matplotlib.rcParams, "animation.ffmpeg_path", str(fake))
    out = tmp_path / "run.mp4"
    code = cli.main(["run", "--animate", str(out), "--fps", "2"])
    err = capsys.readouterr().err
    assert code == 2
    assert err == "pacs run: --animate ffmpeg failed (exit status 1): cannot encode h264\n"
    assert list(tmp_path.iterdir()) == [fake]  # neither run.mp4 nor a temporary file
