"""Golden traces: what the simulator produced when they were recorded, byte for byte.

Four settings, each stored as one gzipped JSON-lines file in ``tests/golden/``
(one record per run: ``{"key": ..., "text": ...}``, ``text`` being the run's
``pacs run --json`` summary line followed by its trace lines, or the
``pacs plan --json`` document without its wall-clock ``seconds``):

- ``default``: the built-in scenario (τ = 5·10⁻⁴ s/node, granularity 5) for
  :data:`DEFAULT_SEEDS` × the four modes × :data:`DEFAULT_P0` × every estimator,
  plus ``pacs plan --json`` per estimator;
- ``pressure``: planning under time pressure (granularity 2.5, τ = 2·10⁻³
  s/node, p0 = 0.3) for :data:`PRESSURE_SEEDS` × the four modes × the
  estimators of :data:`PRESSURE_VARIANTS` — the setting where planning while
  acting runs short of time; with ``optimistic`` the knapsack chooses a strict
  subset in every seed and Cases 2a, 2b and stop occur (``tests/test_golden.py``
  asserts that it still does);
- ``fakeclock``: the measured clock's code path driven by a deterministic fake
  wall clock (:class:`FakeTimer`) in the time-pressure setting;
- ``doors``: the doors world (modelled clock): ``building-small`` for
  :data:`DOORS_SEEDS` × the four modes × :data:`DOORS_P0` × the estimators of
  :data:`DOORS_ESTIMATORS` (and with ``share_searches``), and ``building`` (a
  frozen copy, :data:`DOORS_BUILDING_TOML`, so that resizing the shipped file
  does not move the guard) for the runs of :data:`DOORS_BUILDING_RUNS`.

Regenerate (only when a change of behaviour is intended, never in CI)::

    .venv/bin/python tests/golden_traces.py --update

Without ``--update`` the script compares and prints the first differing key.
"""

from __future__ import annotations

import argparse
import contextlib
import gzip
import io
import json
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import pacs.core.scheduler as scheduler
import pacs.core.sim as sim
from pacs import ESTIMATORS, Scenario, load_scenario
from pacs.cli import main as cli_main
from pacs.core.clocks import MeasuredClock
from pacs.core.config import Clock
from pacs.core.sim import PAPER_MODES, run_trial
from pacs.core.trace import Trial
from pacs.domains import load_scenario as load_doors
from pacs.domains import parse_scenario
from pacs.doors.domain import DoorsDomain
from pacs.doors.learning import make_estimator
from pacs.doors.scenario import DoorsScenario
from pacs.gate.domain import GateDomain

GOLDEN_DIR = Path(__file__).with_name("golden")
DEFAULT_SEEDS = (1, 2, 3, 4, 5)
DEFAULT_P0 = (0.1, 0.4, 0.7)
PRESSURE_SEEDS = (1, 2, 3, 4, 5, 6)
#: (estimator, τ in s/node); the exhaustive one at τ = 10⁻³ is where running every
#: option whenever they fit in 1.5× the time left would change the traces.
PRESSURE_VARIANTS = (("optimistic", 2e-3), ("learned", 2e-3), ("exhaustive", 1e-3))
FAKECLOCK_SEEDS = (1, 2)
PLAN_ITERATIONS = 3
DOORS_SEEDS = (1, 2, 3)
DOORS_P0 = (0.3, 0.5, 0.7)
DOORS_ESTIMATORS = ("learned", "optimistic")
#: (estimator, p0, seed, modes) of the ``building`` runs (each takes seconds).
DOORS_BUILDING_RUNS = (
    ("learned", 0.7, 1, PAPER_MODES),
    ("optimistic", 0.7, 2, ("sequential", "awp")),
)
#: ``building`` as it was when the doors set was recorded (K = 4).
DOORS_BUILDING_TOML = """\
domain = "doors"
# Candidate showcase (doors spec §9), K = 4: an indoor robot at 50 cm/s, 1 s per
# observation, a stereo width error of ±10 cm at 10 m (c = 10 / 1000² = 1e-5 1/cm).
# Its final sizing comes with the scheduler integration. Units: cm, s.
name = "building"
start = [0.0, 0.0]
destination = [0.0, 2000.0]

[fallback]
entrance = [1000.0, 200.0]
length = 4000.0

[[doors]]
position = [-600.0, 1200.0]
route_length = 1050.0
p0 = 0.5
prior_range = 40.0

[[doors]]
position = [-200.0, 1200.0]
route_length = 860.0
p0 = 0.5
prior_range = 40.0

[[doors]]
position = [200.0, 1200.0]
route_length = 880.0
p0 = 0.5
prior_range = 40.0

[[doors]]
position = [600.0, 1200.0]
route_length = 1080.0
p0 = 0.5
prior_range = 40.0

[robot]
width = 60.0
max_speed = 50.0
min_turning_radius = 50.0

[sensor]
observation_time = 1.0
error_coefficient = 1e-5

[planner]
grid_spacing = 100.0
granularity = 5.0
reobserve_ratio = 0.5
improvement = "learned"
share_searches = false
"""


def pressure_scenario(improvement: str, node_time: float = 2e-3) -> Scenario:
    """Granularity 2.5, τ = 2·10⁻³ s/node, p0 = 0.3: planning runs short of time."""
    return load_scenario().replace(
        gate_width={"p0": 0.3},
        planner={"granularity": 2.5, "node_time": node_time, "improvement": improvement},
    )


def trial_text(trial: Trial) -> str:
    """The summary line, then the trace lines, newline-terminated."""
    lines = [json.dumps(trial.summary()), *trial.trace_lines()]
    return "".join(line + "\n" for line in lines)


class FakeTimer:
    """A deterministic wall clock: each reading advances it by the next step (s).

    :meth:`MeasuredClock.run` reads the timer twice per piece of work, so the
    k-th piece lasts ``steps[2k+1 mod len]`` seconds; the steps straddle the
    modelled τ·nodes so that predictions (the running τ) both over- and
    under-estimate.
    """

    STEPS = (0.0, 0.004, 0.0, 0.09, 0.0, 0.02, 0.0, 0.5, 0.0, 0.001, 0.0, 0.2, 0.0, 0.05)

    def __init__(self) -> None:
        self.now = 0.0
        self.calls = 0

    def __call__(self) -> float:
        self.now += self.STEPS[self.calls % len(self.STEPS)]
        self.calls += 1
        return self.now


@dataclass
class KnapsackSpy:
    """Records (options offered, options chosen) of every knapsack call."""

    calls: list[tuple[int, int]] = field(default_factory=list)

    def __call__(
        self,
        values: Sequence[float],
        times: Sequence[float],
        nodes: Sequence[int],
        keys: Sequence[int],
        capacity: float,
        stop: Callable[[], bool] | None = None,
    ) -> list[int]:
        chosen = _KNAPSACK(values, times, nodes, keys, capacity, stop)
        self.calls.append((len(values), len(chosen)))
        return chosen


_KNAPSACK = scheduler.knapsack


@contextlib.contextmanager
def patched(obj: object, name: str, value: object) -> Iterator[None]:
    old = getattr(obj, name)
    setattr(obj, name, value)
    try:
        yield
    finally:
        setattr(obj, name, old)


@dataclass
class Coverage:
    """What the time-pressure runs exercised (checked by the golden test)."""

    cases: dict[str, int] = field(default_factory=lambda: dict.fromkeys(scheduler.CASES, 0))
    knapsack_calls: int = 0
    strict_subsets: int = 0
    seeds_with_strict_subset: set[int] = field(default_factory=set)

    def add(self, trial: Trial, spy: KnapsackSpy) -> None:
        for k, n in trial.cases.items():
            self.cases[k] += n
        self.knapsack_calls += len(spy.calls)
        strict = sum(1 for offered, chosen in spy.calls if 0 < chosen < offered)
        self.strict_subsets += strict
        if strict:
            self.seeds_with_strict_subset.add(trial.seed)


def default_runs() -> Iterator[tuple[str, str]]:
    for est in sorted(ESTIMATORS):
        for p0 in DEFAULT_P0:
            d = GateDomain(
                load_scenario().replace(gate_width={"p0": p0}, planner={"improvement": est})
            )
            for seed in DEFAULT_SEEDS:
                for mode in PAPER_MODES:
                    yield (
                        f"run {est} p0={p0} {mode} seed={seed}",
                        trial_text(run_trial(d, mode, seed)),
                    )
    for est in sorted(ESTIMATORS):
        yield f"plan {est}", plan_text(est)


def plan_text(improvement: str) -> str:
    """``pacs plan --json`` at the default scenario, wall-clock seconds removed."""
    out = io.StringIO()
    argv = ["plan", "--json", "--improvement", improvement, "--iterations", str(PLAN_ITERATIONS)]
    with contextlib.redirect_stdout(out):
        rc = cli_main(argv)
    if rc != 0:
        raise RuntimeError(f"pacs {' '.join(argv)} exited {rc}")
    doc = json.loads(out.getvalue())
    for step in doc["steps"]:
        del step["seconds"], step["count_seconds"]
    return json.dumps(doc) + "\n"


def pressure_runs(coverage: Coverage | None = None) -> Iterator[tuple[str, str]]:
    for est, node_time in PRESSURE_VARIANTS:
        d = GateDomain(pressure_scenario(est, node_time))
        for seed in PRESSURE_SEEDS:
            for mode in PAPER_MODES:
                spy = KnapsackSpy()
                with patched(scheduler, "knapsack", spy):
                    trial = run_trial(d, mode, seed)
                if coverage is not None and (est, node_time) == PRESSURE_VARIANTS[0]:
                    coverage.add(trial, spy)
                yield f"run {est} tau={node_time:g} {mode} seed={seed}", trial_text(trial)


def measured(s: Scenario) -> GateDomain:
    """The gate domain of ``s`` planned on the measured clock (with its ``τ`` as prior)."""
    return GateDomain(s, replace(s.planning_defaults(), clock=Clock.MEASURED))


def fakeclock_runs() -> Iterator[tuple[str, str]]:
    d = measured(pressure_scenario("optimistic"))
    for seed in FAKECLOCK_SEEDS:
        for mode in PAPER_MODES:

            def fake_measured(node_time: float) -> MeasuredClock:
                return MeasuredClock(node_time, timer=FakeTimer())

            with patched(sim, "CLOCKS", {**sim.CLOCKS, "measured": fake_measured}):
                trial = run_trial(d, mode, seed)
            yield f"run optimistic {mode} seed={seed} clock=fake", trial_text(trial)


def doors_building() -> DoorsScenario:
    """The frozen ``building`` scenario of the doors set."""
    return parse_scenario(DOORS_BUILDING_TOML, "building")


def doors_runs() -> Iterator[tuple[str, str]]:
    small = load_doors("building-small")
    for est in DOORS_ESTIMATORS:
        for p0 in DOORS_P0:
            d = DoorsDomain(small.with_p0(p0), estimator=make_estimator(est))
            for seed in DOORS_SEEDS:
                for mode in PAPER_MODES:
                    yield (
                        f"doors building-small {est} p0={p0} {mode} seed={seed}",
                        trial_text(run_trial(d, mode, seed)),
                    )
    shared = DoorsDomain(replace(small, share_searches=True), estimator=make_estimator("learned"))
    for mode in PAPER_MODES:
        yield (
            f"doors building-small shared learned {mode} seed=1",
            trial_text(run_trial(shared, mode, 1)),
        )
    big = doors_building()
    for est, p0, seed, modes in DOORS_BUILDING_RUNS:
        d = DoorsDomain(big.with_p0(p0), estimator=make_estimator(est))
        for mode in modes:
            yield (
                f"doors building {est} p0={p0} {mode} seed={seed}",
                trial_text(run_trial(d, mode, seed)),
            )


def overlap_runs() -> Iterator[tuple[str, str]]:
    """Mode ``overlap`` (model §6.1): the gate world, under pressure, measured, and doors."""
    for p0 in DEFAULT_P0:
        d = GateDomain(load_scenario().replace(gate_width={"p0": p0}))
        for seed in DEFAULT_SEEDS[:3]:
            yield (
                f"run learned p0={p0} overlap seed={seed}",
                trial_text(run_trial(d, "overlap", seed)),
            )
    d = GateDomain(pressure_scenario("optimistic"))
    for seed in PRESSURE_SEEDS[:3]:
        yield (
            f"run optimistic tau=0.002 overlap seed={seed}",
            trial_text(run_trial(d, "overlap", seed)),
        )

    def fake_measured(node_time: float) -> MeasuredClock:
        return MeasuredClock(node_time, timer=FakeTimer())

    d = measured(pressure_scenario("optimistic"))
    for seed in FAKECLOCK_SEEDS:
        with patched(sim, "CLOCKS", {**sim.CLOCKS, "measured": fake_measured}):
            trial = run_trial(d, "overlap", seed)
        yield f"run optimistic overlap seed={seed} clock=fake", trial_text(trial)
    small = load_doors("building-small")
    for est in DOORS_ESTIMATORS:
        for p0 in DOORS_P0:
            dd = DoorsDomain(small.with_p0(p0), estimator=make_estimator(est))
            for seed in DOORS_SEEDS:
                yield (
                    f"doors building-small {est} p0={p0} overlap seed={seed}",
                    trial_text(run_trial(dd, "overlap", seed)),
                )
    big = DoorsDomain(doors_building().with_p0(0.7), estimator=make_estimator("learned"))
    yield "doors building learned p0=0.7 overlap seed=1", trial_text(run_trial(big, "overlap", 1))


SETTINGS: dict[str, Callable[[], Iterator[tuple[str, str]]]] = {
    "default": default_runs,
    "pressure": pressure_runs,
    "fakeclock": fakeclock_runs,
    "doors": doors_runs,
    "overlap": overlap_runs,
}


def golden_path(setting: str) -> Path:
    return GOLDEN_DIR / f"{setting}.jsonl.gz"


def load(setting: str) -> dict[str, str]:
    """The stored runs of a setting: key → text."""
    with gzip.open(golden_path(setting), "rt", encoding="utf-8") as f:
        return {rec["key"]: rec["text"] for rec in map(json.loads, f)}


def save(setting: str, runs: dict[str, str]) -> None:
    body = "".join(json.dumps({"key": k, "text": v}) + "\n" for k, v in runs.items())
    GOLDEN_DIR.mkdir(exist_ok=True)
    with open(golden_path(setting), "wb") as raw:
        with gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0, compresslevel=9) as f:
            f.write(body.encode("utf-8"))


def first_difference(want: str, got: str) -> str:
    """A readable account of where two texts first differ."""
    w, g = want.splitlines(), got.splitlines()
    for i, (a, b) in enumerate(zip(w, g, strict=False)):
        if a != b:
            return f"line {i + 1}:\n  golden: {a}\n  now:    {b}"
    return f"golden has {len(w)} lines, now {len(g)}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--update", action="store_true", help="rewrite the golden files")
    ap.add_argument("settings", nargs="*", help=f"some of {', '.join(SETTINGS)} (default: all)")
    args = ap.parse_args(argv)
    unknown = set(args.settings) - set(SETTINGS)
    if unknown:
        ap.error(f"unknown setting(s) {', '.join(sorted(unknown))}")
    status = 0
    for setting in args.settings or list(SETTINGS):
        runs = dict(SETTINGS[setting]())
        if args.update:
            save(setting, runs)
            print(f"{golden_path(setting)}: {len(runs)} runs written")
            continue
        want = load(setting)
        bad = [k for k in want.keys() | runs.keys() if want.get(k) != runs.get(k)]
        print(f"{setting}: {len(runs)} runs, {len(bad)} differ")
        for k in sorted(bad)[:5]:
            print(f"  {k}: {first_difference(want.get(k, ''), runs.get(k, ''))}")
        status |= bool(bad)
    return status


if __name__ == "__main__":
    sys.exit(main())
