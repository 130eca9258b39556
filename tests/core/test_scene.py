"""The worlds as geometry (pacs.core.scene and each domain's ``scene`` hook)."""

from __future__ import annotations

import math

import pytest

from pacs.core.scene import CLEARANCE, Opening, wall_with_openings
from pacs.domains import load_scenario, spec_of


def _scene(name: str, truth: dict[str, object] | None):
    s = load_scenario(name)
    hook = spec_of(s).scene
    assert hook is not None
    return s, hook(s, truth)


def test_gate_wall_leaves_exactly_the_true_width_beyond_the_gate_point() -> None:
    """The wall stands 30 + 10 cm beyond G (the robot's radius and the clearance)."""
    s, sc = _scene("miura-shirai", {"width": 47.5})
    (a, b), (c, d) = sc.walls
    assert b[0] == pytest.approx(s.gate[0] - 47.5 / 2) and c[0] == pytest.approx(
        s.gate[0] + 47.5 / 2
    )
    assert {a[1], b[1], c[1], d[1]} == {s.gate[1] + 30.0 + CLEARANCE}
    (gate,) = sc.openings
    assert gate.passable is False  # 47.5 cm < the robot's 60 cm
    assert gate.centre == (s.gate[0], s.gate[1] + 40.0)


def test_the_detour_passes_round_the_wall_end() -> None:
    _, sc = _scene("miura-shirai", {"width": 70.0})
    end = max(p[0] for w in sc.walls for p in w)
    detour = next(r for r in sc.routes if r.name == "detour")
    crossing = next(p for p in detour.points if p[1] > 450.0)
    assert crossing[0] > end
    assert detour.schematic and not next(r for r in sc.routes if r.name == "gate").schematic


def test_doors_lie_in_one_wall_with_their_widths_cut_out() -> None:
    s, sc = _scene("building-small", {"widths": [50.0, 80.0]})
    assert [o.passable for o in sc.openings] == [False, True]
    gaps = [(b[0], c[0]) for (_, b), (c, _) in zip(sc.walls, sc.walls[1:], strict=False)]
    assert gaps == [pytest.approx((-225.0, -175.0)), pytest.approx((210.0, 290.0))]
    assert all(p[1] == 640.0 for w in sc.walls for p in w)  # 40 cm beyond the door points
    assert [o.centre for o in sc.openings] == [(-200.0, 640.0), (250.0, 640.0)]
    assert sc.point("start") == s.start and len(sc.observation_area) >= 3


def test_an_unknown_width_cuts_nothing() -> None:
    _, sc = _scene("building", None)
    assert all(o.passable is None and math.isnan(o.width) for o in sc.openings)
    total = sum(math.dist(a, b) for a, b in sc.walls)
    (lo, _), (hi, _) = sc.bounds()
    assert total == pytest.approx(
        max(p[0] for w in sc.walls for p in w) - min(p[0] for w in sc.walls for p in w)
    )
    assert lo <= -1000.0 < hi


def test_overlapping_openings_merge_their_cuts() -> None:
    a = Opening("a", (0.0, 0.0), (1.0, 0.0), 40.0, True)
    b = Opening("b", (10.0, 0.0), (1.0, 0.0), 40.0, True)
    assert wall_with_openings([a, b], (-100.0, 100.0)) == (
        ((-100.0, 0.0), (-20.0, 0.0)),
        ((30.0, 0.0), (100.0, 0.0)),
    )


@pytest.mark.parametrize("name", ["miura-shirai", "building-small"])
def test_every_opening_carries_its_prior_interval(name: str) -> None:
    """The prior ``[w_r − (1 − p0)R, w_r + p0 R]`` (cm): a recording narrows it."""
    s, sc = _scene(name, None)
    priors = [o.prior for o in sc.openings]
    assert all(p is not None and p[0] < sc.robot_width < p[1] for p in priors)
    p0 = spec_of(s).swept.get(s)
    for (lo, hi), p in zip(priors, p0 if isinstance(p0, list) else [p0], strict=True):
        assert (sc.robot_width - lo) / (hi - lo) == pytest.approx(1.0 - p)
