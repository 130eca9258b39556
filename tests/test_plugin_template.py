"""The plug-in template (``examples/plugin-template``) works in every command, as installed.

As in ``tests/test_plugins.py``, nothing is installed: a temporary directory holds a
``pacs_passages-0.1.dist-info`` whose ``entry_points.txt`` registers
``passages = pacs_passages.spec:SPEC`` under ``pacs.domains``, and ``PYTHONPATH``
puts it and the template's ``src`` before pacs's own. Each command runs in a fresh
process, as a user runs it, and must exit 0 without a traceback. The recording is
read back: the template's categorical beliefs (P(open) of each passage, through its
``Presentation.belief`` hook) are on ``/openings`` and ``/belief/NAME`` as they change.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from test_plugins import distribution
from test_recording import Recording, read

ROOT = Path(__file__).resolve().parent.parent
TEMPLATE = ROOT / "examples" / "plugin-template"
#: The template's distribution, as ``pip install -e`` would record it.
PASSAGES = (
    "pacs-passages",
    "pacs.domains",
    "passages = pacs_passages.spec:SPEC",
    ("pacs_passages",),
)


@pytest.fixture(scope="module")
def env(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    site = tmp_path_factory.mktemp("site")
    distribution(site, *PASSAGES)
    path = os.pathsep.join([str(site), str(TEMPLATE / "src"), str(ROOT / "src")])
    return {**os.environ, "PYTHONPATH": path}


def run(
    env: dict[str, str], *argv: str, cwd: Path | None = None
) -> subprocess.CompletedProcess[str]:
    """``argv`` in a fresh Python process; it must exit 0 without a traceback."""
    out = subprocess.run(
        [sys.executable, *argv], capture_output=True, text=True, env=env, cwd=cwd, timeout=600
    )
    assert out.returncode == 0 and "Traceback" not in out.stderr, out.stderr
    return out


def pacs(env: dict[str, str], *argv: str) -> subprocess.CompletedProcess[str]:
    """The ``pacs`` command in a fresh process."""
    return run(env, "-c", "from pacs_main import main; raise SystemExit(main())", *argv)


def test_check_domain_passes_on_the_installed_plug_in(env: dict[str, str]) -> None:
    """There is no ``pacs check`` command: the checker through the registry, in Python."""
    code = (
        "import pacs; s = pacs.load_scenario('two-passages'); "
        "print(pacs.check_domain(pacs.make_domain(s)))"
    )
    assert run(env, "-c", code).stdout == "[]\n"


def test_scenario_list_and_show(env: dict[str, str]) -> None:
    listed = pacs(env, "scenario", "list").stdout
    assert "two-passages" in listed and "miura-shirai" in listed
    shown = pacs(env, "scenario", "show", "two-passages").stdout
    assert 'domain = "passages"' in shown and "false_reading = 0.2" in shown


def test_run_compare_plot_animate_record(
    env: dict[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    png, gif, mcap, trace = (tmp_path / n for n in ("p.png", "a.gif", "r.mcap", "t.jsonl"))
    argv = ["run", "--scenario", "two-passages", "--compare", "--seed", "1", "--plot", str(png)]
    argv += ["--animate", str(gif), "--record", str(mcap), "--trace", str(trace)]
    out = pacs(env, *argv)
    assert out.stderr == ""
    for mode in ("sequential", "awp", "pwa", "both", "overlap"):
        assert mode in out.stdout
    for f in (png, gif, mcap, trace):
        assert f.stat().st_size > 0, f
    monkeypatch.syspath_prepend(str(TEMPLATE / "src"))  # the hook, to compute what is wanted
    check_categorical_beliefs(read(mcap), [json.loads(x) for x in trace.read_text().splitlines()])


def check_categorical_beliefs(rec: Recording, events: list[dict[str, Any]]) -> None:
    """``/openings`` and ``/belief/NAME`` say P(open) at 0 and after each observation,
    as the hook computes it from the trace's readings, and it changes."""
    from pacs_passages.scenario import PassagesScenario
    from pacs_passages.spec import belief

    observes = [e for e in events if e["event"] == "observe"]
    assert len(observes) >= 2  # seed 1: a far reading from the hall, then a door's
    seen = [((e["position"][0], e["position"][1]), e["measurement"]) for e in observes]
    wanted = [belief(PassagesScenario(), seen[:n]) for n in range(len(seen) + 1)]
    assert rec.schemas["/belief/left"][0] == "pacs.OpeningBelief"
    for name in ("left", "right"):
        got = [m for _, m in rec.of(f"/belief/{name}")]
        assert [m["value"] for m in got] == [w[name].value for w in wanted]
        assert [m["belief"] for m in got] == [w[name].text for w in wanted]
        assert [m["observations"] for m in got] == list(range(len(seen) + 1))
        assert got[0]["value"] == 0.5 and len({m["value"] for m in got}) > 1
    said = {n: [m["belief"] for _, m in rec.of(f"/belief/{n}")] for n in ("left", "right")}
    assert said == {  # seed 1, as docs/recording.md tells it
        "left": ["P(open) = 0.50", "P(open) = 0.85", "P(open) = 0.00"],
        "right": ["P(open) = 0.50", "P(open) = 0.15", "P(open) = 0.03"],
    }
    labels = [{e.id: e.texts[0].text for e in upd.entities} for _, upd in rec.of("/openings")]
    assert labels[0]["opening/left"] == "left (undecided)\nP(open) = 0.50"
    assert len({lab["opening/left"] for lab in labels}) > 1  # it changes as readings come


def test_plan(env: dict[str, str]) -> None:
    out = pacs(env, "plan", "--scenario", "two-passages", "--iterations", "2")
    assert "5 observation points" in out.stdout and "total 16 nodes searched" in out.stdout


def test_table1(env: dict[str, str], tmp_path: Path) -> None:
    pacs(env, "table1", "--scenario", "two-passages", "--trials", "2", "--out", str(tmp_path))
    assert (tmp_path / "table.md").read_text().count("\n| 0.") >= 1


def test_live_with_a_recording(env: dict[str, str], tmp_path: Path) -> None:
    trace, mcap = tmp_path / "live.jsonl", tmp_path / "live.mcap"
    argv = ["live", "--scenario", "two-passages", "--time-scale", "1000", "--json"]
    out = pacs(env, *argv, "--trace", str(trace), "--record", str(mcap))
    assert json.loads(out.stdout)["route"] in ("left", "right", "fallback")
    events = [json.loads(x)["event"] for x in trace.read_text().splitlines()]
    assert events[0] == "plan" and events[-1] == "arrive"
    assert read(mcap).counts["/belief/left"] == 1 + events.count("observe")


def test_the_template_s_own_tests_pass(env: dict[str, str]) -> None:
    """Its tests, as a user runs them in the copied package (its own pytest config)."""
    out = run(env, "-m", "pytest", "-q", "-p", "no:cacheprovider", cwd=TEMPLATE)
    assert " passed" in out.stdout and "failed" not in out.stdout
