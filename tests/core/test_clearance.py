"""Where the robot is sent, no wall is within its radius (pacs.core.clearance, wall_scene).

The scenes of both worlds keep every wall ``w_r/2 + CLEARANCE`` from every
observation point, every straight move between them or to the long way's
entrance, and every drawn route vertex (doors spec §9, *The scene*); a route's
passage through its own opening comes closer, to half the opening's width.
Checked on the built-in scenarios and on random doors layouts, doors narrower
than the robot among them; and the interval arithmetic against sampling.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from pacs.core.clearance import clear_pieces, near_interval
from pacs.core.geometry import convex_hull
from pacs.core.resources import ScenarioError
from pacs.core.scene import CLEARANCE, Scene
from pacs.domains import load_scenario, spec_of
from pacs.doors.model import make_points
from pacs.doors.scenario import Door, validate
from pacs.gate.lattice import Lattice

TOL = 1e-5  # cm: rounding (the scene cuts walls back to the clearance less 1e-6 cm)


def seg_dist(p: np.ndarray, q: np.ndarray, a, b) -> np.ndarray:
    """Least distances (cm) between segments ``p[i] q[i]`` and the segment ``ab``."""
    a, b = np.asarray(a, float), np.asarray(b, float)

    def to_seg(x: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        e = v - u
        ll = np.sum(e * e, axis=-1)
        t = np.where(ll > 0, np.sum((x - u) * e, axis=-1) / np.where(ll > 0, ll, 1.0), 0.0)
        t = np.clip(t, 0.0, 1.0)
        return np.hypot(*np.moveaxis(x - (u + t[..., None] * e), -1, 0))

    def orient(o, u, x):
        return (u[..., 0] - o[..., 0]) * (x[..., 1] - o[..., 1]) - (u[..., 1] - o[..., 1]) * (
            x[..., 0] - o[..., 0]
        )

    aa, bb = np.broadcast_to(a, p.shape), np.broadcast_to(b, p.shape)
    crossing = (orient(aa, bb, p) * orient(aa, bb, q) < 0) & (
        orient(p, q, aa) * orient(p, q, bb) < 0
    )
    d = np.minimum.reduce(
        [to_seg(p, aa, bb), to_seg(q, aa, bb), to_seg(aa, p, q), to_seg(bb, p, q)]
    )
    return np.where(crossing, 0.0, d)


def least_to_walls(scene: Scene, p, q=None) -> float:
    """The least distance (cm) from the segments ``p[i] q[i]`` (points: ``q`` None) to a wall."""
    p = np.atleast_2d(np.asarray(p, float))
    q = p if q is None else np.atleast_2d(np.asarray(q, float))
    return min((float(seg_dist(p, q, a, b).min()) for a, b in scene.walls), default=math.inf)


def observation_points(s) -> np.ndarray:
    """The planner's observation points of either world (cm)."""
    if spec_of(s).name == "doors":
        return make_points(s).xy
    return Lattice(s).points


def entrance(s):
    return s.fallback_entrance if spec_of(s).name == "doors" else s.detour_entrance


def check_clear(s, scene: Scene, widths) -> None:
    """The clearance claims of doors spec §9 (*The scene*) on one trial's scene."""
    need = scene.robot_width / 2.0 + CLEARANCE - TOL
    pts = observation_points(s)
    assert least_to_walls(scene, pts) >= need  # standing to observe
    i, j = np.triu_indices(len(pts), 1)
    assert least_to_walls(scene, pts[i], pts[j]) >= need  # every move between them
    f = np.broadcast_to(np.asarray(entrance(s), float), pts.shape)
    assert least_to_walls(scene, pts, f) >= need  # and to the long way's entrance
    passable = {o.name: o.passable for o in scene.openings}
    half = {o.name: o.width / 2.0 for o in scene.openings}
    for route in scene.routes:
        assert least_to_walls(scene, route.points) >= need  # every drawn vertex
        segs = list(itertools.pairwise(route.points))
        if route.name in passable:  # the first segment passes the opening itself
            (g, x), segs = segs[0], segs[1:]
            if passable[route.name]:
                d = least_to_walls(scene, [g], [x])
                assert d > scene.robot_width / 2.0 and d >= min(need, half[route.name] - TOL)
        for a, b in segs:
            assert least_to_walls(scene, [a], [b]) >= need
    assert widths is None or [o.width for o in scene.openings] == list(widths)


BUILT_IN = ["miura-shirai", "miura-shirai-fine", "building-small", "building"]


@pytest.mark.parametrize("name", BUILT_IN)
@pytest.mark.parametrize("share", [0.5, 0.98, 0.995, 1.01, 1.3])
def test_the_built_in_scenes_keep_every_wall_off_where_the_robot_is_sent(name, share) -> None:
    """Doors narrower than the robot (as seed 11's 59.97 cm), barely wider, and wide."""
    s = load_scenario(name)
    spec = spec_of(s)
    w = s.robot_width if spec.name == "doors" else s.robot.width
    if spec.name == "doors":
        widths = [w * (share + 0.01 * k) for k in range(s.k)]
        truth = {"widths": widths}
    else:
        widths, truth = [w * share], {"width": w * share}
    assert spec.scene is not None
    check_clear(s, spec.scene(s, truth), widths)


def test_the_built_in_walls_are_not_cut_back() -> None:
    """Where doors stand in one line and the entrance before it, the clearance is the
    wall's distance from the door points: nothing is cut but the openings."""
    s = load_scenario("building-small")
    sc = spec_of(s).scene(s, {"widths": [50.0, 70.0]})
    total = sum(math.dist(a, b) for a, b in sc.walls)
    assert len(sc.walls) == 3 and total == pytest.approx(1100.0 - 50.0 - 70.0)


SMALL = load_scenario("building-small")


@st.composite
def layouts(draw):
    """A valid doors scenario of 2–4 doors near one line (tilted, some off it), and widths."""
    w = draw(st.floats(30.0, 90.0))
    k = draw(st.integers(2, 4))
    y = draw(st.floats(250.0, 700.0))
    tilt = draw(st.floats(-0.5, 0.5))
    along, normal = (math.cos(tilt), math.sin(tilt)), (-math.sin(tilt), math.cos(tilt))
    ts = draw(st.lists(st.floats(-600.0, 600.0), min_size=k, max_size=k, unique=True))
    off = draw(st.lists(st.one_of(st.just(0.0), st.floats(-150.0, 150.0)), min_size=k, max_size=k))
    base = (0.0, y)

    def at(t: float, h: float):
        return (base[0] + t * along[0] + h * normal[0], base[1] + t * along[1] + h * normal[1])

    dest = at(draw(st.floats(-400.0, 400.0)), draw(st.floats(150.0, 600.0)))
    fallback = (draw(st.floats(-800.0, 800.0)), draw(st.floats(-200.0, 1000.0)))
    doors = []
    for t, h in zip(ts, off, strict=True):
        g = at(t, h)
        extra = draw(st.floats(0.0, 300.0))
        doors.append(Door(g, math.dist(g, dest) + extra, 0.5, 40.0))
    s = dataclasses.replace(
        SMALL, start=(0.0, 0.0), destination=dest, fallback_entrance=fallback,
        fallback_length=20000.0, doors=tuple(doors), robot_width=w, grid_spacing=100.0,
    )  # fmt: skip
    try:
        validate(s)
    except ScenarioError:
        assume(False)
    widths = [w * draw(st.floats(0.5, 1.5)) for _ in range(k)]
    return s, widths


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(layouts())
def test_random_doors_layouts_keep_every_wall_off_where_the_robot_is_sent(case) -> None:
    s, widths = case
    check_clear(s, spec_of(s).scene(s, {"widths": widths}), widths)


def _dist_to_shape(p, shape) -> float:
    """Brute force: the distance from ``p`` to a point, segment or convex polygon."""
    if len(shape) > 2 and all(
        (v[0] - u[0]) * (p[1] - u[1]) - (v[1] - u[1]) * (p[0] - u[0]) >= 0
        for u, v in zip(shape, [*shape[1:], shape[0]], strict=True)
    ):
        return 0.0
    edges = list(zip(shape, [*shape[1:], shape[0]], strict=True)) if len(shape) > 1 else []
    best = math.dist(p, shape[0])
    for u, v in edges:
        best = min(best, float(seg_dist(np.asarray([p], float), np.asarray([p], float), u, v)[0]))
    return best


coord = st.floats(-100.0, 100.0)
points = st.tuples(coord, coord)


@settings(max_examples=300, deadline=None)
@given(points, points, st.lists(points, min_size=1, max_size=6), st.floats(0.5, 40.0))
def test_the_near_interval_is_where_sampled_points_are_near(a, b, cloud, c) -> None:
    assume(math.dist(a, b) > 1e-3)
    shape = convex_hull(cloud)
    found = near_interval(a, b, shape, c)
    for t in np.linspace(0.0, 1.0, 201):
        p = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
        d = _dist_to_shape(p, shape)
        inside = found is not None and found[0] <= t <= found[1]
        if d < c - 1e-6:
            assert inside
        elif d > c + 1e-6:
            assert not inside
    kept = clear_pieces(a, b, [shape], c)
    for u, v in kept:
        for t in np.linspace(0.0, 1.0, 21):
            p = (u[0] + t * (v[0] - u[0]), u[1] + t * (v[1] - u[1]))
            assert _dist_to_shape(p, shape) >= c - 1e-6
