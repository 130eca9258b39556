"""Acting during the initial FSS computation (model §6.1): the pre-FSS, the target, the motion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pacs.core.consistency import along, consistent_distance, is_consistent
from pacs.core.legs import LegTime
from pacs.core.overlap import (
    BOUND_TOL,
    CAP_TOL,
    OverlapMotion,
    PreFss,
    overlap_motion,
    terminal_cap,
)
from pacs.core.sim import PAPER_MODES, run_trial
from pacs.domains import load_scenario, make_domain, override


def test_the_target_is_the_least_bound_and_ties_go_to_the_farthest() -> None:
    pts = np.array([[0.0, 100.0], [0.0, 300.0], [50.0, 200.0]])
    # entries 0 and 1 tie within BOUND_TOL: the farther (1) is the target
    pre = PreFss(pts, np.array([10.0, 10.0 + BOUND_TOL / 2, 11.0]))
    m = overlap_motion((0.0, 0.0), pre, 10.0)
    assert m.target == (0.0, 300.0)
    assert m.distance == pytest.approx(consistent_distance((0.0, 0.0), (0.0, 300.0), pts, 10.0))
    # outside the tolerance the least bound wins, however near
    pre = PreFss(pts, np.array([10.0, 10.0 + 2 * BOUND_TOL, 11.0]))
    assert overlap_motion((0.0, 0.0), pre, 10.0).target == (0.0, 100.0)


def test_equal_distances_tie_to_the_first_entry() -> None:
    pts = np.array([[100.0, 100.0], [-100.0, 100.0]])
    m = overlap_motion((0.0, 0.0), PreFss(pts, np.array([1.0, 1.0])), 10.0)
    assert m.target == (100.0, 100.0)


def test_the_cap_bounds_the_motion_and_non_finite_values_mean_no_motion() -> None:
    pts = np.array([[0.0, 1000.0]])
    assert overlap_motion((0.0, 0.0), PreFss(pts, np.array([1.0]), cap=40.0), 1.0).distance == 40.0
    for bad in (np.array([math.nan]), np.array([math.inf])):
        assert overlap_motion((0.0, 0.0), PreFss(pts, bad), 1.0) == OverlapMotion((0.0, 0.0), 0.0)
    nan_pts = np.array([[math.nan, 1.0]])
    assert overlap_motion((0.0, 0.0), PreFss(nan_pts, np.array([1.0])), 1.0).distance == 0.0
    assert overlap_motion((0.0, 0.0), PreFss(np.zeros((0, 2)), np.zeros(0)), 1.0).distance == 0.0


def test_terminal_cap_is_half_the_margin_at_speed() -> None:
    assert terminal_cap(10.0, 4.0, LegTime(50.0)) == pytest.approx(0.5 * 50.0 * (6.0 - CAP_TOL))
    assert terminal_cap(4.0, 10.0, LegTime(50.0)) == 0.0
    assert terminal_cap(4.0 + CAP_TOL / 2, 4.0, LegTime(50.0)) == 0.0
    assert terminal_cap(math.nan, 4.0, LegTime(50.0)) == 0.0


def _roots(name: str, p0: float, robot: str = "ideal"):
    d = make_domain(override(load_scenario(name).with_p0(p0), robot=robot))
    return d, d.planner(d.start(), d.initial_state())


@settings(max_examples=40, deadline=None)
@given(
    st.sampled_from(["miura-shirai", "building-small"]),
    st.sampled_from([0.05, 0.3, 0.5, 0.7, 0.95]),
    st.floats(0.0, 1.0),
    st.sampled_from(["ideal", "dynamic"]),
)
def test_the_fss_after_pruning_anywhere_on_the_segment_is_in_the_pre_fss(
    name, p0, f, robot
) -> None:
    """The safety claim: wherever the computation ends on the segment, FSS ⊆ pre-FSS."""
    d, planner = _roots(name, p0, robot)
    x = d.start()
    pre = planner.pre_fss()
    m = overlap_motion(x, pre, d.body.min_turning_radius)
    end = along(x, m.target, f * m.distance)
    planner.generate()
    planner.prune(end)
    pts = {tuple(q) for q in pre.points.tolist()}
    assert {tuple(q) for q in planner.fss().tolist()} <= pts
    # and the whole motion is consistent with that FSS
    if m.distance > 0:
        u = np.subtract(m.target, x) / math.dist(x, m.target)
        for s in np.linspace(0.0, m.distance, 7):
            assert is_consistent(
                along(x, m.target, s), tuple(u), planner.fss(), d.body.min_turning_radius
            )


@pytest.mark.parametrize("name", ["miura-shirai", "building-small"])
@pytest.mark.parametrize("robot", ["ideal", "dynamic"])
def test_the_pre_fss_holds_every_candidate_but_the_left_out_terminal_ones(name, robot) -> None:
    _, planner = _roots(name, 0.5, robot)
    pre = planner.pre_fss()
    planner.generate()
    pts = {tuple(q) for q in pre.points.tolist()}
    missing = [q for q in planner.fss().tolist() if tuple(q) not in pts]
    if math.isinf(pre.cap):
        assert not missing
    else:
        assert len(missing) == 1  # safe route now or the tour, pruned wherever x' is


@pytest.mark.parametrize("name", ["miura-shirai", "building-small"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_overlap_hides_the_initial_computation_and_stays_in_the_segment(name, seed) -> None:
    d = make_domain(load_scenario(name))
    both, ov = run_trial(d, "both", seed), run_trial(d, "overlap", seed)
    assert ov.hidden_planning_time >= both.hidden_planning_time - 1e-9
    first = next(e for e in ov.events if e["event"] == "plan")
    assert "moving_to" in first and first["d_a"] > 0
    moves = [e for e in ov.events if e["event"] == "move" and e["t"] == first["t"]]
    assert moves and math.dist(moves[0]["position"], moves[0]["to"]) <= first["d_a"] + 1e-9
    for paper in PAPER_MODES:
        t = run_trial(d, paper, seed)
        assert all("moving_to" not in e for e in t.events)


@pytest.mark.parametrize("name", ["miura-shirai", "building-small"])
def test_live_overlap_drives_during_the_initial_computation_within_its_segment(name) -> None:
    from pacs.core.live import LiveExecutor, SimulatedRobot

    d = make_domain(load_scenario(name))
    robot = SimulatedRobot(d, np.random.default_rng(1), 400.0, None)
    trial = LiveExecutor(d, robot, "overlap", 400.0).run()
    assert trial.route is not None and not trial.cancelled and not trial.fallback
    first = next(e for e in trial.events if e["event"] == "plan")
    assert first["case"] == "initial" and "moving_to" in first
    x, target = first["position"], first["moving_to"]
    moves = [e for e in trial.events if e["event"] == "move" and e["t"] == first["t"]]
    assert moves and moves[0].get("planning"), "the robot drove while it planned"
    for mv in moves:  # on the segment x → z(D°), never beyond it
        end = mv["to"]
        assert math.dist(x, end) <= first["d_a"] + 1e-6
        ux, uy = np.subtract(target, x) / math.dist(x, target)
        ex, ey = np.subtract(end, x)
        assert abs(ux * ey - uy * ex) <= 1e-6  # on the line towards the target
    assert trial.planning_time == pytest.approx(
        trial.hidden_planning_time + trial.stopped_planning_time, abs=1e-9
    )
