"""The one episode loop: both timelines write the same trace schema and the same metrics."""

from __future__ import annotations

from helpers import example
from pacs import run_live, run_trial
from pacs.core.config import Clock, PlanningConfig

door = example("door")


def _schema(events: list[dict]) -> dict[str, set[tuple[str, ...]]]:
    out: dict[str, set[tuple[str, ...]]] = {}
    for e in events:
        kind = e["event"] if e["event"] != "plan" else f"plan/{e['case'] in ('initial', 'pwa')}"
        out.setdefault(kind, set()).add(tuple(sorted(e)))
    return out


def test_simulated_and_real_time_timelines_share_the_event_schema() -> None:
    # The measured clock, as live: both report the robot's waiting (model §9).
    d = door.DoorDomain(planning=PlanningConfig(clock=Clock.MEASURED))
    for seed in (2, 4):
        sim = run_trial(d, "both", seed)
        live = run_live(d, "both", seed, time_scale=500.0)
        assert sim.truth == live.truth and sim.route == live.route
        s, r = _schema(sim.events), _schema(live.events)
        for kind in set(s) & set(r):
            assert s[kind] == r[kind], kind
        assert {"commit", "observe", "decide", "arrive"} <= set(s) & set(r)
        assert set(sim.summary()) == set(live.summary())
        assert sim.route == ("door" if sim.truth["door_open"] else "detour")
