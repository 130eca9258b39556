"""An oversized planning step is refused in one line before it allocates (doors spec §12)."""

from __future__ import annotations

import re
import resource
import subprocess
import sys

import pytest

from golden_traces import DOORS_BUILDING_TOML
from pacs.domains import builtin_text

#: A four-door building whose first iteration searches 37.7 M nodes: its results alone
#: would hold about 5.5 GB (146 B per node measured), far beyond the cap below.
FOUR_DOORS = (  # not named "building", whose own learned model would be chosen
    DOORS_BUILDING_TOML.replace('name = "building"', 'name = "four-doors"')
    .replace("start = [0.0, 0.0]", "start = [100.0, 0.0]")
    .replace("destination = [0.0, 2000.0]", "destination = [0.0, 1800.0]")
    .replace(", 1200.0]", ", 1050.0]")
    .replace("grid_spacing = 100.0", "grid_spacing = 60.0")
    .replace("granularity = 5.0", "granularity = 3.0")
    .replace("error_coefficient = 1e-5", "error_coefficient = 1.2e-5")
)
#: Address space of the capped process (B): enough to import, compile and plan the
#: initial computation, far too little for the iteration.
CAP = 3 << 30


def _capped() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (CAP, CAP))


def _pacs(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "pacs.cli", *argv],
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=_capped,
        check=False,
    )


def test_plan_refuses_the_iteration_under_a_memory_cap(tmp_path) -> None:
    path = tmp_path / "four.toml"
    path.write_text(FOUR_DOORS)
    proc = _pacs("plan", "--scenario", str(path), "--iterations", "1")
    assert proc.returncode == 2, proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("pacs plan: the planner")]
    assert len(errors) == 1 and "Traceback" not in proc.stderr
    assert "iteration 1 would search 37,749,748 nodes" in errors[0]
    assert proc.stderr.count("\n") == 1  # a refused step is not announced
    assert "memory limit 4 GiB" in errors[0]
    # the initial computation's row was printed before the refusal
    assert proc.stdout.splitlines()[2].split()[0] == "0"


@pytest.mark.parametrize("command", ["plan", "run"])
def test_the_time_limit_refuses_a_step_before_it_starts(command: str, tmp_path) -> None:
    path = tmp_path / "small.toml"
    path.write_text(builtin_text("building-small"))
    argv = [command, "--scenario", str(path), "--time-limit", "1e-6"]
    proc = _pacs(*argv)
    assert proc.returncode == 2, proc.stderr
    assert "time limit 1e-06 s" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("bad", ["0", "-5", "nan", "inf", "soon"])
def test_a_bad_time_limit_is_one_line(bad: str) -> None:
    proc = _pacs("plan", "--scenario", "building-small", "--time-limit", bad)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1


def test_live_takes_the_tentative_plan_and_exits_2_when_a_step_is_refused(tmp_path) -> None:
    trace = tmp_path / "t.jsonl"
    proc = _pacs(
        "live", "--scenario", "building-small", "--time-limit", "1e-6", "--time-scale", "1000",
        "--trace", str(trace),
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "time limit 1e-06 s" in proc.stderr
    assert "tentative plan" in proc.stderr
    assert trace.exists() and '"event": "arrive"' in trace.read_text()


@pytest.mark.parametrize(
    "argv",
    [
        ["plan", "--scenario", "building", "--iterations", "1"],
        ["learn", "--scenario", "building-small", "--cases", "100", "--time-limit", "1e-6"],
    ],
)
def test_the_showcase_and_learning_are_refused_in_one_line(argv: list[str], tmp_path) -> None:
    """The reported case: iteration 1 of ``building`` (3.2e9 nodes) grew past 9 GB."""
    proc = _pacs(*argv, *(["--out", str(tmp_path / "m.json")] if argv[0] == "learn" else []))
    assert proc.returncode == 2, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith(f"pacs {argv[0]}: the planner's ") and "Traceback" not in proc.stderr


def test_a_long_step_is_announced_before_it_runs() -> None:
    """``pacs run`` says what the initial computation of ``building`` costs before it runs."""
    proc = _pacs("run", "--scenario", "building", "--mode", "sequential")
    assert proc.returncode == 0, proc.stderr
    assert re.fullmatch(
        r"pacs run: the planner's initial FSS computation searches 954,185 nodes, "
        r"about \S+ s at \S+ M nodes/s\n",
        proc.stderr,
    )
