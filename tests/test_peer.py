"""The pomdp_py peer (benchmarks/peers): its model reproduces pacs's execution times."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("pomdp_py")

PEERS = Path(__file__).resolve().parents[1] / "benchmarks" / "peers"
if str(PEERS) not in sys.path:
    sys.path.insert(0, str(PEERS))

import pomdp_gate as pg  # noqa: E402
import run_peer  # noqa: E402

SEEDS = range(1, 101)


@pytest.fixture(scope="module")
def model() -> pg.GateModel:
    return pg.GateModel(pg.GateDomain(pg.load_scenario("miura-shirai")))


@pytest.mark.parametrize("p0", [0.4, 0.8])
@pytest.mark.parametrize("estimator", ["learned", "optimistic"])
def test_replaying_pacs_observation_points_gives_pacs_execution_times(
    estimator: str, p0: float
) -> None:
    scenario = pg.load_scenario("miura-shirai").with_p0(p0)
    dom = pg.GateDomain(scenario.replace(planner={"improvement": estimator}))
    m = pg.GateModel(dom)
    routes = set()
    for seed in SEEDS:
        tr = pg.run_trial(dom, "sequential", seed)
        points = [(float(x), float(y)) for x, y in tr.observations]
        t, route = pg.replay(m, seed, points)
        assert route == tr.route, seed
        assert abs(t - (tr.t_arrive - tr.planning_time)) <= 1e-6, seed
        routes.add(route)
    assert routes == {"gate", "detour"}  # both endings exercised


def test_replay_is_sensitive_to_the_points(model: pg.GateModel) -> None:
    dom = model.domain
    tr = pg.run_trial(dom, "sequential", 1)
    points = [(float(x), float(y)) for x, y in tr.observations]
    t, _ = pg.replay(model, 1, points)
    other = [a.target for a in model.actions(model.scenario.start) if a.kind == "observe"]
    alt = next(z for z in other if z != points[0])
    assert abs(pg.replay(model, 1, [alt])[0] - t) > 1e-3


@pytest.mark.parametrize("algorithm", ["pouct", "pomcp"])
def test_peer_run_is_deterministic_and_follows_its_model(
    model: pg.GateModel, algorithm: pg.Algorithm
) -> None:
    runs = [run_peer.peer(model, algorithm, 200, 100.0, 7) for _ in range(2)]
    a, b = runs
    assert (a.time, a.route, a.observations, a.decisions) == (
        b.time,
        b.route,
        b.observations,
        b.decisions,
    )
    # Each observation point is a successor of the previous position (model §4).
    x = model.scenario.start
    for z in a.observations:
        assert pg.GateAction("observe", z) in model.actions(x)
        x = z
    t, route = pg.replay(model, 7, a.observations)
    assert abs(t - a.time) <= 1e-9
    assert route == a.route


def test_terminal_states_are_absorbing(model: pg.GateModel) -> None:
    s = pg.GateState(model.scenario.start, 70.0)
    s2, r = model.step(s, pg.GateAction("detour"), 0.5)
    assert s2.route == "detour"
    assert r == pytest.approx(-model.scenario.detour_time(model.scenario.start))
    for act in model.actions(model.scenario.start)[:3]:
        assert model.step(s2, act, 0.3) == (s2, 0.0)


def test_bad_input_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["--seeds", "0"], ["--constants", "nan"], ["--budgets", "0"]):
        with pytest.raises(SystemExit) as exc:
            run_peer.main(argv)
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("run_peer.py: error:")
