"""The command line end to end (in-process, through ``pacs.cli.main``)."""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import os
import signal
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

from pacs.cli import build_parser, commands, main
from pacs.core.sim import MODES
from pacs.domains import parse_scenario
from pacs.gate.scenario import BUILTIN_SCENARIOS


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_plan_json(capsys) -> None:
    code, out, _ = run(capsys, "plan", "--iterations", "2", "--improvement", "exhaustive", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["scenario"] == "miura-shirai" and doc["p0"] == 0.4
    assert doc["improvement"] == "exhaustive"
    steps = doc["steps"]
    assert [s["iteration"] for s in steps] == [0, 1, 2]
    keys = {
        "best_subgoal",
        "best_cost",
        "candidates",
        "open_nodes",
        "nodes",
        "next_nodes",
        "seconds",
    }
    assert keys <= set(steps[0])
    for prev, cur in itertools.pairwise(steps):
        assert cur["nodes"] == prev["next_nodes"]
        assert cur["best_cost"] <= prev["best_cost"] + 1e-9
    assert steps[0]["nodes"] == 388


def test_plan_table_and_p0(capsys) -> None:
    code, out, _ = run(capsys, "plan", "--p0", "0.9", "--iterations", "1")
    assert code == 0
    assert "p0 0.9" in out and "best subgoal" in out and "M nodes/s" in out


def test_plan_with_scenario_file(capsys, tmp_path) -> None:
    code, text, _ = run(capsys, "scenario", "show", "miura-shirai")
    assert code == 0
    parse_scenario(text)
    path = tmp_path / "s.toml"
    path.write_text(text.replace("p0 = 0.4", "p0 = 0.6"))
    code, out, _ = run(capsys, "plan", "--scenario", str(path), "--iterations", "0", "--json")
    assert code == 0 and json.loads(out)["p0"] == 0.6


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["plan", "--p0", "1.2"], "p0 must be in (0, 1)"),
        (["plan", "--improvement", "magic"], "invalid choice"),
        (["plan", "--scenario", "nowhere.toml"], "no built-in scenario or file"),
        (["plan", "--iterations", "-1"], "non-negative"),
        (["plan", "--bogus"], "unrecognized arguments"),
        (["scenario", "show", "nope"], "unknown built-in scenario"),
        (["plan", "--model", "missing.json", "--improvement", "learned"], "cannot read model"),
    ],
)
def test_bad_input_is_one_line_exit_2(capsys, argv: list[str], needle: str) -> None:
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert needle in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_bad_scenario_file(capsys, tmp_path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[robot]\nmax_speed = -1\n")
    code, _, err = run(capsys, "plan", "--scenario", str(path))
    assert code == 2 and "missing value" in err


def test_learn_command(capsys, tmp_path) -> None:
    out_file = tmp_path / "m.json"
    code, out, _ = run(capsys, "learn", "--cases", "600", "--seed", "3", "--out", str(out_file))
    assert code == 0 and "MAE" in out
    doc = json.loads(out_file.read_text())
    assert doc["training"]["seed"] == 3 and doc["training"]["cases"] == 600
    code, _, _ = run(capsys, "plan", "--model", str(out_file), "--iterations", "1")
    assert code == 0


def test_run_json(capsys) -> None:
    code, out, _ = run(capsys, "run", "--mode", "both", "--seed", "2", "--json")
    assert code == 0
    doc = json.loads(out)
    for key in (
        "mode", "seed", "width", "route", "t_decide", "t_arrive", "planning_time",
        "hidden_planning_time", "stopped_planning_time", "nodes", "observations", "cases", "pwa",
    ):  # fmt: skip
        assert key in doc
    assert set(doc["cases"]) == {"1", "2a", "2b", "stop"}
    assert set(doc["pwa"]) == {"states_predicted", "options_run", "resumed"}
    assert doc["route"] in ("gate", "detour") and doc["mode"] == "both"


def test_run_trace_is_deterministic_and_complete(capsys, tmp_path) -> None:
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    for path in (a, b):
        code, _, _ = run(capsys, "run", "--seed", "5", "--p0", "0.7", "--trace", str(path))
        assert code == 0
    assert a.read_bytes() == b.read_bytes()
    events = [json.loads(line) for line in a.read_text().splitlines()]
    kinds = {e["event"] for e in events}
    assert {"plan", "move", "observe", "commit", "decide", "arrive"} <= kinds
    for e in events:
        assert {"t", "event", "position"} <= set(e)
        if e["event"] == "move":
            assert {"to", "speed", "duration"} <= set(e)
        if e["event"] == "plan" and e["case"] != "pwa":
            assert {
                "iteration",
                "nodes",
                "duration",
                "case",
                "fss",
                "best_subgoal",
                "d_a",
                "d_all",
            } <= set(e)
        if e["event"] == "observe":
            assert {"measurement", "outcome"} <= set(e)


def test_run_compare_and_width(capsys) -> None:
    code, out, _ = run(capsys, "run", "--compare", "--width", "75")
    assert code == 0
    for mode in MODES:
        assert mode in out
    code, out, _ = run(capsys, "run", "--compare", "--json", "--width", "30")
    doc = json.loads(out)
    assert [t["mode"] for t in doc["trials"]] == list(MODES)
    assert all(t["route"] == "detour" and t["width"] == 30.0 for t in doc["trials"])
    assert doc["trials"][0]["reduction_decide"] == 0.0


def test_run_plots(capsys, tmp_path) -> None:
    plot, timing = tmp_path / "run.png", tmp_path / "timing.png"
    code, _, _ = run(
        capsys, "run", "--plot", str(plot), "--timing", str(timing), "--node-time", "0.01"
    )
    assert code == 0
    assert plot.read_bytes()[:4] == b"\x89PNG" and timing.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["run", "--mode", "fast"], "invalid choice"),
        (["run", "--speed", "-5"], "max_speed must be positive"),
        (["run", "--width", "-3"], "--width must be a positive"),
        (["run", "--node-time", "-1"], "node_time must be non-negative"),
        (["run", "--clock", "sundial"], "invalid choice"),
        (["run", "--seed", "-1"], "--seed must be non-negative"),
        (["run", "--trace", "/nonexistent/dir/t.jsonl"], "cannot write"),
        (["run", "--plot", "/"], "it is a directory"),
        (["learn", "--out", "/nonexistent/m.json"], "cannot write"),
        (["live", "--time-scale", "1e-6"], "--time-scale must be in [0.01, 1e+06]"),
        (["live", "--time-scale", "1e7"], "--time-scale must be in [0.01, 1e+06]"),
        (["live", "--ramp", "1"], "--ramp is for --robot irsim"),
        (["run", "--plot", "same.png", "--timing", "./same.png"], "name the same file"),
        (["live", "--time-scale", "0"], "--time-scale must be positive"),
    ],
)
def test_run_bad_input(capsys, argv: list[str], needle: str) -> None:
    code, _, err = run(capsys, *argv)
    assert code == 2 and needle in err and err.count("\n") == 1


def test_plan_share_searches_counts_fewer_nodes_same_plan(capsys) -> None:
    args = ["plan", "--improvement", "exhaustive", "--iterations", "3", "--json"]
    _, plain, _ = run(capsys, *args)
    _, shared, _ = run(capsys, *args, "--share-searches")
    a, b = json.loads(plain)["steps"], json.loads(shared)["steps"]
    assert [s["best_cost"] for s in a] == pytest.approx([s["best_cost"] for s in b], abs=1e-9)
    assert sum(s["nodes"] for s in b) < sum(s["nodes"] for s in a)
    assert a[0]["nodes"] == b[0]["nodes"]


def test_experiment_out_must_be_a_directory(capsys, tmp_path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    code, _, err = run(capsys, "table1", "--trials", "1", "--out", str(f))
    assert code == 2 and "not a directory" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--plot", "out.xyz"],
        ["run", "--timing", "noext"],
        ["live", "--plot", "noext"],
        ["live", "--timing", "t.docx"],
    ],
)
def test_figure_formats_are_checked_before_computing(capsys, monkeypatch, argv: list[str]) -> None:
    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("a trial ran before the output paths were checked")

    monkeypatch.setattr(commands, "run_trial", never)
    monkeypatch.setattr(commands, "drive", never)
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "suffix" in err or "unsupported image format" in err


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"pacs {version('pacs')}"


@pytest.mark.parametrize("where", ["before", "after"])
def test_verbose_before_or_after_the_subcommand(capsys, where: str) -> None:
    cmd = ["plan", "--iterations", "1", "--json"]
    argv = ["-v", *cmd] if where == "before" else [*cmd, "-v"]
    code, out, err = run(capsys, *argv)
    assert code == 0 and json.loads(out)["steps"]
    assert "DEBUG pacs.gate.planner" in err
    code, _, err = run(capsys, *cmd)
    assert code == 0 and err == ""


def _subparsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out += [sub, *_subparsers(sub)]
    return out


def test_help_shows_defaults_descriptions_and_working_examples() -> None:
    parser = build_parser()
    subs = _subparsers(parser)
    assert len(subs) == 9  # plan run table1 sweep live scenario(show list) learn
    for sub in subs:
        text = sub.format_help()
        assert sub.description and "example:\n  pacs " in text, sub.prog
        example = sub.epilog.split("example:\n  ", 1)[1].split(">")[0].split()
        assert example[0] == "pacs"
        parser.parse_args(example[1:])  # the example is a valid command
        formatter = sub._get_formatter()
        for action in sub._actions:
            if not action.option_strings or action.help == argparse.SUPPRESS:
                continue
            if action.dest in ("help", "verbose"):
                continue
            assert "default" in formatter._get_help_string(action), (sub.prog, action.dest)
    show = next(s for s in subs if s.prog.endswith("scenario show"))
    for name in BUILTIN_SCENARIOS:
        assert name in show.format_help()


def test_closed_stdout_exits_quietly_with_141(tmp_path) -> None:
    r, w = os.pipe()
    os.close(r)  # the reader is gone before pacs writes (``pacs table1 | head -1``)
    trace = tmp_path / "t.jsonl"
    proc = subprocess.run(
        [sys.executable, "-m", "pacs.cli", "run", "--trace", str(trace)],
        stdout=w,
        stderr=subprocess.PIPE,
        timeout=120,
        check=False,
    )
    os.close(w)
    assert proc.returncode == 141, proc.stderr
    assert proc.stderr == b""
    assert trace.read_text().count("\n") > 5  # the files are still written


def test_live_json_of_a_cancelled_run_is_strict_json(capsys, monkeypatch) -> None:
    """A cancelled run decided nothing (NaN times): its --json has null, never NaN."""
    import threading

    real = commands.drive

    def cancelled_at_once(spec, request):
        cancel = threading.Event()
        cancel.set()
        return real(spec, dataclasses.replace(request, cancel=cancel))

    monkeypatch.setattr(commands, "drive", cancelled_at_once)
    code, out, _ = run(capsys, "live", "--time-scale", "400", "--json")
    assert code == 130
    assert "NaN" not in out
    doc = json.loads(out)
    assert doc["cancelled"] is True and doc["t_decide"] is None and doc["t_arrive"] is None


def test_live_stopped_by_memory_outside_the_planner_is_one_line_exit_1(
    capsys, monkeypatch, tmp_path
) -> None:
    from pacs.core.trace import Trial

    def out_of_memory(spec, request):
        r = request
        t = Trial(mode=r.mode, seed=r.seed, truth=r.domain.truth_fields(None), cancelled=True)
        t.events.append({"t": 1.5, "event": "cancel", "position": [0.0, 0.0],
                         "reason": "MemoryError: out of memory"})  # fmt: skip
        return t

    monkeypatch.setattr(commands, "drive", out_of_memory)
    trace = tmp_path / "t.jsonl"
    code, _, err = run(capsys, "live", "--trace", str(trace))
    assert code == 1
    assert err == "pacs live: stopped (MemoryError: out of memory) at 1.500 s; robot stopped\n"
    assert trace.exists()


@pytest.mark.parametrize(
    ("option", "path", "needle"),
    [
        ("--animate", "/dev/full.gif", "/dev is a device or system directory"),
        ("--plot", "/dev/full.png", "/dev is a device or system directory"),
        ("--trace", "/dev/full", "not a regular file"),
        ("--timing", "/proc/timing.png", "/proc is a device or system directory"),
    ],
)
def test_outputs_in_device_directories_are_refused_first(
    capsys, monkeypatch, option: str, path: str, needle: str
) -> None:

    def never(*args, **kwargs):
        raise AssertionError("computed before the outputs were checked")

    monkeypatch.setattr(commands, "run_trial", never)
    code, _, err = run(capsys, "run", option, path)
    assert code == 2
    assert err == f"pacs run: cannot write {path}: {needle}\n"
    assert not Path(path).exists() or Path(path).is_char_device()


def test_a_failed_output_write_leaves_no_file(capsys, monkeypatch, tmp_path) -> None:
    from pacs import plotting

    def disk_full(scenario, trial, path, clock="modelled"):
        Path(path).write_bytes(b"half a figure")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plotting, "plot_run", disk_full)
    trace, plot = tmp_path / "t.jsonl", tmp_path / "p.png"
    code, _, err = run(capsys, "run", "--trace", str(trace), "--plot", str(plot))
    assert code == 2 and err == "pacs run: No space left on device\n"
    assert trace.exists()  # written whole before the figure failed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.jsonl"]


#: The child: the console script's entry, with a Ctrl-C arriving while ``pacs.cli`` is
#: being imported (before ``main`` and its handlers), as a user's early Ctrl-C does.
_EARLY_CTRL_C = """
import importlib.abc, os, signal, sys

# As from a terminal: a parent (a test runner's worker) may have left SIGINT ignored,
# which a child inherits, and then no Ctrl-C would arrive at all.
signal.signal(signal.SIGINT, signal.default_int_handler)

class CtrlC(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "pacs.core.scheduler":
            os.kill(os.getpid(), signal.SIGINT)
        return None

sys.meta_path.insert(0, CtrlC())
import pacs_main
sys.exit(pacs_main.main())
"""


def test_ctrl_c_during_start_up_exits_130_quietly() -> None:
    src = Path(__file__).resolve().parents[1] / "src"
    env = {**os.environ, "PYTHONPATH": f"{src}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.run(
        [sys.executable, "-c", _EARLY_CTRL_C, "plan"],
        capture_output=True, text=True, timeout=120, env=env, check=False,
    )  # fmt: skip
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr == "pacs: interrupted\n"


def test_console_script_entry_runs_the_cli(capsys, monkeypatch) -> None:
    import pacs_main

    monkeypatch.setattr(sys, "argv", ["pacs", "scenario", "list"])
    assert pacs_main.main() == 0
    assert "miura-shirai" in capsys.readouterr().out


def test_learn_without_held_out_cases_reports_no_errors(capsys, monkeypatch, tmp_path) -> None:
    """Too few situations to hold any out: "n/a", not a mean absolute error of 0."""
    import numpy as np

    from pacs.core.estimators import Cases, fit_learned

    def two_situations(s, n, seed):
        rng = np.random.default_rng(seed)
        cases = Cases(rng.random((40, 2)), rng.random(40), np.repeat(np.arange(2), 20))
        return fit_learned(cases, {"a": "a", "b": "b"}, scenario="x", seed=seed, command="c")

    monkeypatch.setattr(commands, "learn", two_situations)
    out_file = tmp_path / "m.json"
    code, out, _ = run(capsys, "learn", "--cases", "100", "--out", str(out_file))
    assert code == 0
    assert "held out 0" in out and "no held-out cases" in out and "MAE" not in out
    held = json.loads(out_file.read_text())["held_out"]
    assert held["model"] == {"mae": None, "rmse": None} and held["mean_rho"] is None


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["--truth", "width=61.2"], "width 61.200 cm"),
        (["--scenario", "building-small", "--truth", "widths=[60,70]"], "widths 60.000, 70.000"),
        (["--scenario", "building-small", "--truth", "widths=55"], "widths 55.000, 55.000"),
    ],
)
def test_truth_fixes_any_domain_s_truth(argv: list[str], said: str, capsys) -> None:
    assert main(["run", "--mode", "sequential", "--json", *argv]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert main(["run", "--mode", "sequential", *argv]) == 0
    assert said in capsys.readouterr().out
    assert doc["width" if "width=" in argv[-1] else "widths"] is not None


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["--truth", "w=3"], "pacs run: --truth of domain 'gate' takes width=... (not 'w')"),
        (["--truth", "width"], "pacs run: --truth takes KEY=VALUE, got 'width'"),
        (["--truth", "width=abc"], "pacs run: --truth: width (cm) must be a number, got 'abc'"),
        (["--truth", "width=nan"], "pacs run: --truth: width (cm) must be a number, got 'nan'"),
        (["--truth", "width=1", "--truth", "width=2"], "pacs run: --truth 'width' is given twice"),
        (
            ["--truth", "width=1", "--width", "2"],
            "pacs run: --width and --truth fix the same truth: give one",
        ),
        (
            ["--scenario", "building-small", "--truth", "widths=[1,2,3]"],
            "pacs run: --truth: widths must be one width or 2 (one per door), got 3",
        ),
    ],
)
def test_a_bad_truth_is_one_line(argv: list[str], line: str, capsys) -> None:
    assert main(["run", *argv]) == 2
    assert capsys.readouterr().err.splitlines() == [line]


def test_a_signal_while_live_writes_its_outputs_lets_them_finish(tmp_path, monkeypatch) -> None:
    """Signals are handled to the last byte written: the trace and the recording are
    whole, and the exit status still says the signal (128 + N)."""
    pytest.importorskip("mcap")
    real = commands._write_outputs

    def signalled(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        return real(*args, **kwargs)

    monkeypatch.setattr(commands, "_write_outputs", signalled)
    trace, rec = tmp_path / "t.jsonl", tmp_path / "r.mcap"
    argv = ["live", "--time-scale", "200", "--trace", str(trace), "--record", str(rec)]
    assert main(argv) == 128 + signal.SIGTERM
    assert '"event": "arrive"' in trace.read_text() and rec.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.mcap", "t.jsonl"]
