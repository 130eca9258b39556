"""The command line says what happened: headers, counts, noise, prefixes, help text.

In-process through ``pacs.cli.main`` (one subprocess for the documented
broken-pipe example).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from pacs import cli
from pacs.cli import build_parser, commands, error_line, main
from pacs.cli.common import plain_text
from pacs.cli.reports import NOISE_NOTE, within_noise
from pacs.core.sim import MODES
from pacs.core.trace import Trial

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# -- item: single-mode output -------------------------------------------------------------


def _documented_output(command: str) -> str:
    """The ```text block after ``<!-- output: COMMAND -->`` in docs/getting-started.md."""
    page = (DOCS / "getting-started.md").read_text("utf-8")
    m = re.search(rf"<!-- output: {re.escape(command)} -->\n```text\n(.*?)```", page, re.DOTALL)
    assert m is not None, command
    return m[1]


@pytest.mark.parametrize("command", ["pacs run", "pacs run --compare"])
def test_getting_started_shows_what_run_prints(capsys, command: str) -> None:
    code, out, _ = run(capsys, *command.split()[1:])
    assert code == 0
    assert out == _documented_output(command)


def test_single_run_has_a_header_and_readable_counts(capsys) -> None:
    code, out, _ = run(capsys, "run", "--seed", "2", "--p0", "0.7")
    assert code == 0
    first = out.splitlines()[0]
    assert first.startswith("scenario miura-shirai  p0 0.7  seed 2  width ")
    assert first.endswith("clock modelled")
    assert "<Case." not in out and "{" not in out and "'" not in out
    assert re.search(r"AWP cases 1:\d+ 2a:\d+ 2b:\d+ stop:\d+  PWA states predicted \d+", out)


def test_doors_run_header_names_every_door(capsys) -> None:
    code, out, _ = run(capsys, "run", "--scenario", "building-small", "--mode", "awp")
    assert code == 0
    assert out.startswith("scenario building-small  p0 0.5,0.5  seed 1  widths ")
    assert "mode awp  route " in out and "<Case." not in out


def test_live_has_the_header_too(capsys) -> None:
    code, out, _ = run(capsys, "live", "--time-scale", "2000", "--mode", "sequential")
    assert code == 0
    first = out.splitlines()[0]
    assert first.startswith("scenario miura-shirai  p0 0.4  seed 1  width ")
    assert first.endswith("clock measured  time scale 2000")
    assert "<Case." not in out and "AWP cases 1:0 2a:0" in out


# -- item: noise on the measured clock ----------------------------------------------------


def _trial(mode: str, t_decide: float, planning: float, hidden: float, nodes: int) -> Trial:
    return Trial(
        mode, 1, {"width": 50.0}, route="detour", t_decide=t_decide, t_arrive=t_decide + 10,
        planning_time=planning, hidden_planning_time=hidden,
        stopped_planning_time=planning - hidden, nodes=nodes, observations=[[0.0, 100.0]],
    )  # fmt: skip


def test_within_noise_rule() -> None:
    seq = _trial("sequential", 100.0, 2.0, 0.0, 10)
    # Same work, nothing hidden: the 1 s gained is the 1 s the planning times differ by.
    assert within_noise(seq, _trial("awp", 99.0, 1.0, 0.0, 10))
    # Also when it lost time (the mode's clock was slower).
    assert within_noise(seq, _trial("awp", 101.0, 3.0, 0.0, 10))
    # Same work, 5 s hidden behind motion with equal planning times: a real gain.
    assert not within_noise(seq, _trial("awp", 95.0, 2.0, 5.0, 10))
    # A gain larger than the jitter is not noise either.
    assert not within_noise(seq, _trial("awp", 96.0, 1.5, 1.5, 10))
    # Other work (more nodes, other observations) is not judged.
    assert not within_noise(seq, _trial("pwa", 99.0, 1.0, 0.0, 11))
    other = _trial("awp", 99.0, 1.0, 0.0, 10)
    other.observations = [[5.0, 100.0]]
    assert not within_noise(seq, other)
    assert not within_noise(seq, seq)


def _fake_trials(monkeypatch) -> None:
    fakes = {
        "sequential": _trial("sequential", 100.0, 2.0, 0.0, 10),
        "awp": _trial("awp", 99.0, 1.0, 0.0, 10),  # timing jitter only
        "pwa": _trial("pwa", 99.5, 1.5, 0.5, 20),  # other work
        "both": _trial("both", 94.0, 2.0, 6.0, 10),  # a real gain
        "overlap": _trial("overlap", 93.0, 2.0, 7.0, 10),  # a larger one
    }
    monkeypatch.setattr(commands, "run_trial", lambda domain, mode, *a, **k: fakes[mode])


def test_compare_measured_marks_noise(capsys, monkeypatch) -> None:
    _fake_trials(monkeypatch)
    code, out, _ = run(capsys, "run", "--compare", "--clock", "measured")
    assert code == 0
    rows = {line.split()[0]: line for line in out.splitlines()[2:7]}
    assert " 1.00%* " in rows["awp"]
    assert "*" not in rows["sequential"] + rows["pwa"] + rows["both"] + rows["overlap"]
    assert out.endswith(NOISE_NOTE + "\n")
    code, out, _ = run(capsys, "run", "--compare", "--clock", "measured", "--json")
    flags = [t["within_noise"] for t in json.loads(out)["trials"]]
    assert flags == [False, True, False, False, False]


def test_compare_modelled_marks_nothing(capsys, monkeypatch) -> None:
    _fake_trials(monkeypatch)
    code, out, _ = run(capsys, "run", "--compare")
    assert code == 0 and "*" not in out and NOISE_NOTE not in out
    code, out, _ = run(capsys, "run", "--compare", "--json")
    assert all("within_noise" not in t for t in json.loads(out)["trials"])


def test_compare_measured_for_real(capsys) -> None:
    code, out, _ = run(capsys, "run", "--compare", "--clock", "measured", "--json")
    assert code == 0
    rows = json.loads(out)["trials"]
    assert rows[0]["within_noise"] is False
    assert all(isinstance(r["within_noise"], bool) for r in rows)


# -- item: the resumed count --------------------------------------------------------------


def test_table1_says_how_many_it_resumed(capsys, tmp_path: Path) -> None:
    out_dir = tmp_path / "t"
    argv = ["table1", "--trials", "3", "--p0", "0.3", "--out", str(out_dir)]
    code, out, _ = run(capsys, *argv)
    assert code == 0
    assert re.fullmatch(
        rf"3 trials x 5 modes in \d+\.\d s -> {re.escape(str(out_dir))}", out.splitlines()[-1]
    )
    code, out, _ = run(capsys, *argv)
    assert code == 0
    assert out.splitlines()[-1].startswith(
        f"3 trials x 5 modes: 3 resumed from {out_dir}, 0 computed in "
    )
    trials = out_dir / "trials.jsonl"
    lines = trials.read_text().splitlines(keepends=True)
    trials.write_text("".join(lines[: 2 * len(MODES)]))  # two whole trials of three
    code, out, _ = run(capsys, *argv)
    assert code == 0
    assert out.splitlines()[-1].startswith(
        f"3 trials x 5 modes: 2 resumed from {out_dir}, 1 computed in "
    )


# -- item: small things -------------------------------------------------------------------


def test_no_arguments_is_one_line_and_exit_2(capsys) -> None:
    code, out, err = run(capsys)
    assert code == 2 and out == ""
    assert err == "pacs: a command is needed; 'pacs --help' describes them\n"


def test_scenario_without_subcommand_is_one_clean_line(capsys) -> None:
    code, _, err = run(capsys, "scenario")
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("pacs scenario: a subcommand is needed: show or list")
    assert "scenario_command" not in err


def _parsers() -> list[argparse.ArgumentParser]:
    out = [build_parser()]
    i = 0
    while i < len(out):
        for action in out[i]._actions:
            if isinstance(action, argparse._SubParsersAction):
                out += list(action.choices.values())
        i += 1
    return out


def test_help_is_plain_text_with_real_defaults() -> None:
    for parser in _parsers():
        text = parser.format_help()
        assert "``" not in text and not re.search(r":[a-z]+:`", text), parser.prog
        assert "(default: none)" not in " ".join(text.split()), parser.prog
    assert "The pacs command line" in build_parser().format_help()
    for parser in _parsers():
        if parser.prog in ("pacs table1", "pacs sweep"):
            flat = " ".join(parser.format_help().split())
            assert "improvement estimator (default: the scenario's)" in flat


def test_plain_text() -> None:
    assert plain_text("The ``pacs`` CLI") == "The pacs CLI"
    assert plain_text("see :class:`~pacs.core.trace.Trial`") == "see Trial"
    assert plain_text("see :func:`pacs.core.sim.run_trial`") == "see pacs.core.sim.run_trial"
    assert plain_text(":py:meth:`~a.B.c` and `kept`") == "c and `kept`"


def test_malformed_toml_names_the_file(capsys, tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("[robot\nmax_speed = 1\n")
    for argv in (["plan"], ["table1", "--out", str(tmp_path / "o")]):
        code, _, err = run(capsys, *argv, "--scenario", str(path))
        assert code == 2 and err.count("\n") == 1
        assert err.startswith(f"pacs {argv[0]}: {path}: malformed TOML"), err


@pytest.mark.parametrize(
    ("argv", "prefix"),
    [
        (["plan", "--iterations", "-1"], "pacs plan: --iterations"),
        (["plan", "--bogus"], "pacs plan: unrecognized arguments: --bogus"),
        (["--bogus"], "pacs: unrecognized arguments: --bogus"),
        (["run", "--width", "-3"], "pacs run: --width"),
        (["run", "--planner-workers", "2"], "pacs run: --planner-workers"),
        (["run", "--plot", "x.xyz"], "pacs run: --plot"),
        (["run", "--seed", "-1"], "pacs run: --seed"),
        (["run", "--mode", "fast"], "pacs run: argument --mode"),
        (["run", "--speed", "-5"], "pacs run: "),
        (["live", "--time-scale", "0"], "pacs live: --time-scale"),
        (["learn", "--cases", "5"], "pacs learn: --cases"),
        (["table1", "--seed", "-1"], "pacs table1: --seed"),
        (["table1", "--jobs", "0"], "pacs table1: --jobs"),
        (["sweep", "--node-times", "x"], "pacs sweep: --node-times"),
        (["scenario", "show", "nope"], "pacs scenario show: unknown built-in scenario"),
        (["run", "--model", "missing.json"], "pacs run: cannot read model"),
        (["run", "--trace", "/nonexistent/dir/t.jsonl"], "pacs run: cannot write"),
    ],
)
def test_every_error_starts_with_its_command(capsys, argv: list[str], prefix: str) -> None:
    code, _, err = run(capsys, *argv)
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(prefix), err
    assert "error:" not in err
    assert re.match(r"pacs( [a-z0-9]+)*: (?!pacs)", err), err  # one prefix, not two


def test_error_line_replaces_a_prefix_and_formats_os_errors() -> None:
    assert error_line(ValueError("pacs learn: no case"), "pacs learn") == "pacs learn: no case"
    assert error_line(ValueError("bad"), "pacs run") == "pacs run: bad"
    err = OSError(28, "No space left on device", "out/table.csv")
    assert error_line(err, "pacs table1") == "pacs table1: No space left on device: out/table.csv"


# -- item: docs ---------------------------------------------------------------------------


def test_docs_never_install_the_unrelated_pypi_pacs() -> None:
    """``pip install 'pacs[...]'`` would fetch PyPI's ``pacs``, another project."""
    bad = re.compile(r"pip install +['\"]?pacs(\[[^\]]*\])?['\"]?(?!\s*@)(\s|$)")  # @: a URL
    for page in sorted(DOCS.rglob("*.md")):
        assert not bad.search(page.read_text("utf-8")), page
    for source in (
        *sorted((ROOT / "src" / "pacs" / "cli").glob("*.py")),
        ROOT / "src" / "pacs" / "experiments" / "run.py",
    ):
        assert "'pacs[" not in source.read_text("utf-8"), source
    assert "pip install -e '/path/to/checkout[distributed]'" in (DOCS / "experiments.md").read_text(
        "utf-8"
    )


def test_the_documented_broken_pipe_example_exits_141(tmp_path: Path) -> None:
    example = "pacs run --trace t.jsonl | true; echo ${PIPESTATUS[0]}"
    assert example in (cli.__doc__ or "")
    assert example in (DOCS / "cli.md").read_text("utf-8")
    assert "| head -1`)" not in (DOCS / "cli.md").read_text("utf-8")
    pacs = f"{sys.executable} -m pacs.cli"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    proc = subprocess.run(
        ["bash", "-c", example.replace("pacs ", f"{pacs} ", 1)],
        cwd=tmp_path, capture_output=True, text=True, env=env, timeout=120, check=False,
    )  # fmt: skip
    assert proc.stdout == "141\n", proc.stderr
    assert (tmp_path / "t.jsonl").read_text().count("\n") > 5
