"""The doors world: scenario values, TOML loading and validation (doors spec §2).

A :class:`DoorsScenario` is an immutable value read from a TOML file::

    domain = "doors"
    name = "building-small"            # optional
    start = [x, y]                     # cm
    destination = [x, y]               # cm
    [fallback]   entrance, length
    [[doors]]    position, route_length, p0, prior_range     (2 to 6 of them)
    [robot]      width, max_speed, min_turning_radius,
                 accel, turn_rate, turn_accel (optional, inf: the paper's robot)
    [sensor]     observation_time, error_coefficient
    [planner]    grid_spacing, granularity, reobserve_ratio, improvement, share_searches,
                 prune_by_bound (optional, false), workers (optional, 1)

Every problem raises :class:`pacs.core.resources.ScenarioError` with one line naming the
key; every number is finite and bounded (:data:`RANGES`) and the planner's
tables are estimated from the scenario before anything is allocated
(:func:`estimate_memory`), against :func:`pacs.core.resources.memory_limit`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pacs.core.config import MAX_WORKERS, PlanningConfig
from pacs.core.estimators import ESTIMATOR_NAMES as IMPROVEMENTS
from pacs.core.geometry import Point, dist
from pacs.core.legs import LegTime
from pacs.core.motion import DYNAMICS_KEYS, IDEAL, Dynamics, limit_value, limits_table
from pacs.core.resources import (
    MAX_NAME,
    ResourceLimitError,
    ScenarioError,
    finite_number,
    format_bytes,
    memory_limit,
)
from pacs.doors.geometry import lattice_box, observation_points

DOMAIN = "doors"
#: Fewest and most doors (spec §2).
MIN_DOORS, MAX_DOORS = 2, 6
#: Smallest distance (cm) between door points, and from a door point to ``S`` and ``F``.
MIN_SEPARATION = 1.0
#: Slack (cm) on "a route is at least as long as the straight line".
ROUTE_SLACK = 1e-9
#: Slack (s) of "worth trying" (spec §3: validation from the start and every
#: normalisation) and of the tour minimum's switching rule; the one definition,
#: imported by :mod:`pacs.doors.model` and the kernels.
TIME_TOL = 1e-9
#: Largest lattice bounding box (cells) examined to find the observation points.
MAX_LATTICE_CELLS = 2_000_000
#: Most observation points accepted.
MAX_POINTS = 20_000
#: Bytes per lattice cell examined; per layout element (point × mask × successor: the
#: successor's index and distance, 8 B each); per layout (point × mask: its cache entry
#: and two array headers); and per joint outcome (the kernels' signature, index and
#: probability arrays for up to 6 doors, with the temporaries of the NumPy path: about
#: 10 arrays of ``8·|U|`` B).
LATTICE_CELL_BYTES = 128
LAYOUT_BYTES = 16
LAYOUT_HEADER_BYTES = 512
OUTCOME_BYTES = 512

#: ``(low, high, low exclusive, high exclusive, unit)`` of every number; points per coordinate.
RANGES: dict[str, tuple[float, float, bool, bool, str]] = {
    "start": (-1e6, 1e6, False, False, "cm"),
    "destination": (-1e6, 1e6, False, False, "cm"),
    "fallback.entrance": (-1e6, 1e6, False, False, "cm"),
    "fallback.length": (0.0, 1e7, False, False, "cm"),
    "position": (-1e6, 1e6, False, False, "cm"),
    "route_length": (0.0, 1e7, False, False, "cm"),
    "p0": (0.0, 1.0, True, True, ""),
    "prior_range": (1e-6, 1e6, False, False, "cm"),
    "robot.width": (1e-3, 1e6, False, False, "cm"),
    "robot.max_speed": (1e-6, 1e6, False, False, "cm/s"),
    "robot.min_turning_radius": (0.0, 1e6, False, False, "cm"),
    "sensor.observation_time": (0.0, 1e6, False, False, "s"),
    "sensor.error_coefficient": (1e-12, 1e3, False, False, "1/cm"),
    "planner.grid_spacing": (1e-6, 1e6, False, False, "cm"),
    "planner.granularity": (1e-6, 1e6, False, False, "cm"),
    "planner.reobserve_ratio": (0.0, 1.0, True, True, ""),
}


@dataclass(frozen=True, slots=True)
class Door:
    """One door (spec §2).

    Attributes:
        position: ``G_k`` (cm), where the width is measured exactly.
        route_length: ``ℓ_k`` (cm), from ``G_k`` through the door to ``D``.
        p0: prior probability that the door is passable.
        prior_range: ``R_k`` (cm), width of the uniform prior.
    """

    position: Point
    route_length: float
    p0: float
    prior_range: float


@dataclass(frozen=True, slots=True)
class DoorsScenario:
    """A complete doors-world problem (spec §2). Units: cm, s.

    Attributes:
        name: scenario name.
        start: ``S``; destination: ``D``; fallback_entrance: ``F`` (cm).
        fallback_length: ``L_F`` (cm).
        doors: the doors, in file order.
        robot_width: ``w_r`` (cm); max_speed: ``v`` (cm/s);
        min_turning_radius: ``r_min`` (cm).
        observation_time: ``t_obs`` (s); error_coefficient: ``c`` (1/cm),
            ``e_k(y) = c·|y G_k|²``.
        grid_spacing: ``h``; granularity: ``δ`` (cm); reobserve_ratio: ``γ``.
        improvement: estimator name; share_searches: reuse one-step searches.
        prune_by_bound: skip options an admissible bound proves useless (spec §12;
            changes nothing but the nodes searched).
        workers: threads sharing a planning step's one-step searches (speed only).
        dynamics: the robot's acceleration and turn limits (``[robot]`` ``accel``,
            ``turn_rate``, ``turn_accel``; absent: the paper's robot, model §6.3).
    """

    name: str
    start: Point
    destination: Point
    fallback_entrance: Point
    fallback_length: float
    doors: tuple[Door, ...]
    robot_width: float
    max_speed: float
    min_turning_radius: float
    observation_time: float
    error_coefficient: float
    grid_spacing: float
    granularity: float
    reobserve_ratio: float
    improvement: str = "learned"
    share_searches: bool = False
    workers: int = 1
    prune_by_bound: bool = False
    dynamics: Dynamics = IDEAL

    @property
    def leg(self) -> LegTime:
        """What a leg of the plans costs (spec §2): ``d/v``, or the driving robot's ``T(d)``."""
        return LegTime.of(self.max_speed, self.dynamics)

    @property
    def k(self) -> int:
        """Number of doors ``K``."""
        return len(self.doors)

    def door_time(self, k: int, p: Point) -> float:
        """``door_k(p) = T(|p G_k|) + T(ℓ_k)`` (s), ``k`` 0-based; ``(|p G_k| + ℓ_k)/v`` ideally."""
        d = self.doors[k]
        return self.leg.route(dist(p, d.position), d.route_length)

    def fallback_time(self, p: Point) -> float:
        """``fallback(p) = T(|p F|) + T(L_F)`` (s); ``(|p F| + L_F)/v`` ideally."""
        return self.leg.route(dist(p, self.fallback_entrance), self.fallback_length)

    def error(self, k: int, p: Point) -> float:
        """``e_k(p) = c·|p G_k|²`` (cm)."""
        d = dist(p, self.doors[k].position)
        return self.error_coefficient * d * d

    def prior(self, k: int) -> tuple[float, float]:
        """``[a0_k, b0_k] = [w_r − (1 − p0_k)R_k, w_r + p0_k R_k]`` (cm)."""
        d = self.doors[k]
        return (
            self.robot_width - (1.0 - d.p0) * d.prior_range,
            self.robot_width + d.p0 * d.prior_range,
        )

    def with_p0(self, p0: float) -> DoorsScenario:
        """This scenario with every door's ``p0`` set to ``p0`` (validated)."""
        s = replace(self, doors=tuple(replace(d, p0=p0) for d in self.doors))
        validate(s)
        return s

    def planning_defaults(self) -> PlanningConfig:
        """The planning defaults this file carries (``[planner]``; ``τ`` is the default one)."""
        return PlanningConfig(
            workers=self.workers,
            share_searches=self.share_searches,
            prune_by_bound=self.prune_by_bound,
        )


# -- parsing --------------------------------------------------------------------

_TOP = {"domain", "name", "start", "destination", "fallback", "doors", "robot", "sensor", "planner"}
_SECTIONS: dict[str, tuple[str, ...]] = {
    "fallback": ("entrance", "length"),
    "robot": ("width", "max_speed", "min_turning_radius", *DYNAMICS_KEYS),
    "sensor": ("observation_time", "error_coefficient"),
    "planner": (
        "grid_spacing",
        "granularity",
        "reobserve_ratio",
        "improvement",
        "share_searches",
        "prune_by_bound",
        "workers",
    ),
}
_DOOR_KEYS = ("position", "route_length", "p0", "prior_range")
_OPTIONAL = {
    "planner.improvement": "learned",
    "planner.share_searches": False,
    "planner.prune_by_bound": False,
}


def _number(where: str, value: Any, rng: str) -> float:
    x = finite_number(where, value)
    lo, hi, open_lo, open_hi, unit = RANGES[rng]
    if x < lo or x > hi or (open_lo and x == lo) or (open_hi and x == hi):
        left, right = "(" if open_lo else "[", ")" if open_hi else "]"
        u = f" {unit}" if unit else ""
        raise ScenarioError(f"{where} must be in {left}{lo:g}, {hi:g}{right}{u}, got {x:g}")
    return x


def _point(where: str, value: Any, rng: str) -> Point:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ScenarioError(f"{where} must be a point [x, y] of two numbers, got {value!r:.60}")
    x, y = (_number(where, v, rng) for v in value)
    return (x, y)


def _table(where: str, value: Any, keys: tuple[str, ...]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ScenarioError(f"{where} must be a table")
    for key in value:
        if key not in keys:
            raise ScenarioError(f"unknown key {str(key)[:40]!r} in {where}")
    return value


def _required(where: str, table: dict[str, Any], key: str) -> Any:
    if key not in table:
        raise ScenarioError(" ".join(w for w in ("missing value", where, key) if w))
    return table[key]


def scenario_from_dict(data: dict[str, Any], name: str = "custom") -> DoorsScenario:
    """Build and validate a scenario from parsed TOML ``data``.

    Raises:
        ScenarioError: one line naming the key.
    """
    for key in data:
        if key not in _TOP:
            raise ScenarioError(f"unknown key {str(key)[:40]!r}")
    if data.get("domain") != DOMAIN:
        raise ScenarioError(f'domain must be "{DOMAIN}", got {data.get("domain")!r:.40}')
    if "name" in data:
        given = data["name"]
        if not isinstance(given, str) or not given.isprintable() or not 0 < len(given) <= MAX_NAME:
            raise ScenarioError(f"name must be a string of 1 to {MAX_NAME} printable characters")
        name = given
    else:
        name = "".join(c if c.isprintable() else "?" for c in str(name))[:MAX_NAME]
    sec = {
        s: _table(f"[{s}]", _required("", data, s) if s != "planner" else data.get(s, {}), k)
        for s, k in _SECTIONS.items()
    }
    raw_doors = _required("", data, "doors")
    if not isinstance(raw_doors, list):
        raise ScenarioError("doors must be an array of tables [[doors]]")
    if not MIN_DOORS <= len(raw_doors) <= MAX_DOORS:
        raise ScenarioError(
            f"doors: need {MIN_DOORS} to {MAX_DOORS} doors (K), got {len(raw_doors)}"
        )
    doors = []
    for i, raw in enumerate(raw_doors, start=1):
        where = f"doors[{i}]"
        t = _table(where, raw, _DOOR_KEYS)
        doors.append(
            Door(
                _point(f"{where}.position", _required(where, t, "position"), "position"),
                _number(
                    f"{where}.route_length", _required(where, t, "route_length"), "route_length"
                ),
                _number(f"{where}.p0", _required(where, t, "p0"), "p0"),
                _number(f"{where}.prior_range", _required(where, t, "prior_range"), "prior_range"),
            )
        )

    def num(s: str, k: str) -> float:
        return _number(f"{s}.{k}", _required(f"[{s}]", sec[s], k), f"{s}.{k}")

    planner = sec["planner"]
    improvement = planner.get("improvement", _OPTIONAL["planner.improvement"])
    if improvement not in IMPROVEMENTS:
        raise ScenarioError(
            f"planner.improvement must be one of {', '.join(IMPROVEMENTS)}, got {improvement!r:.40}"
        )
    share = planner.get("share_searches", False)
    if not isinstance(share, bool):
        raise ScenarioError(f"planner.share_searches must be true or false, got {share!r:.40}")
    bound = planner.get("prune_by_bound", False)
    if not isinstance(bound, bool):
        raise ScenarioError(f"planner.prune_by_bound must be true or false, got {bound!r:.40}")
    workers = planner.get("workers", 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS:
        raise ScenarioError(
            f"planner.workers must be an integer 1 to {MAX_WORKERS}, got {workers!r:.40}"
        )
    s = DoorsScenario(
        name=name,
        start=_point("start", _required("", data, "start"), "start"),
        destination=_point("destination", _required("", data, "destination"), "destination"),
        fallback_entrance=_point(
            "fallback.entrance",
            _required("[fallback]", sec["fallback"], "entrance"),
            "fallback.entrance",
        ),
        fallback_length=num("fallback", "length"),
        doors=tuple(doors),
        robot_width=num("robot", "width"),
        max_speed=num("robot", "max_speed"),
        min_turning_radius=num("robot", "min_turning_radius"),
        observation_time=num("sensor", "observation_time"),
        error_coefficient=num("sensor", "error_coefficient"),
        grid_spacing=num("planner", "grid_spacing"),
        granularity=num("planner", "granularity"),
        reobserve_ratio=num("planner", "reobserve_ratio"),
        improvement=str(improvement),
        share_searches=share,
        workers=workers,
        prune_by_bound=bound,
        dynamics=Dynamics(
            **{
                k: limit_value(f"robot.{k}", sec["robot"][k])
                for k in DYNAMICS_KEYS
                if k in sec["robot"]
            }
        ),
    )
    _check_geometry(s)
    return s


def scenario_to_dict(s: DoorsScenario) -> dict[str, Any]:
    """The scenario as nested plain data (the TOML layout)."""
    return {
        "domain": DOMAIN,
        "name": s.name,
        "start": list(s.start),
        "destination": list(s.destination),
        "fallback": {"entrance": list(s.fallback_entrance), "length": s.fallback_length},
        "doors": [
            {
                "position": list(d.position),
                "route_length": d.route_length,
                "p0": d.p0,
                "prior_range": d.prior_range,
            }
            for d in s.doors
        ],
        "robot": {
            "width": s.robot_width,
            "max_speed": s.max_speed,
            "min_turning_radius": s.min_turning_radius,
            **limits_table(s.dynamics),  # only when finite: the paper's files read back equal
        },
        "sensor": {
            "observation_time": s.observation_time,
            "error_coefficient": s.error_coefficient,
        },
        "planner": {
            "grid_spacing": s.grid_spacing,
            "granularity": s.granularity,
            "reobserve_ratio": s.reobserve_ratio,
            "improvement": s.improvement,
            "share_searches": s.share_searches,
            **({"prune_by_bound": True} if s.prune_by_bound else {}),
            **({"workers": s.workers} if s.workers != 1 else {}),
        },
    }


def validate(s: DoorsScenario) -> None:
    """The checks of loading, for a value built in code.

    Raises:
        ScenarioError: one line naming the key.
    """
    scenario_from_dict(scenario_to_dict(s), s.name)


# -- geometry and size ---------------------------------------------------------------


def _check_geometry(s: DoorsScenario) -> None:
    w = s.robot_width
    for i, d in enumerate(s.doors, start=1):
        a0, b0 = s.prior(i - 1)
        if a0 < 0:
            raise ScenarioError(
                f"doors[{i}].prior_range {d.prior_range:g} with p0 {d.p0:g} gives negative "
                f"widths; need (1 - p0)·R ≤ robot.width"
            )
        if not (a0 < w < b0 and abs((b0 - w) / (b0 - a0) - d.p0) <= 1e-6):
            raise ScenarioError(
                f"doors[{i}].prior_range {d.prior_range:g} and p0 {d.p0:g} are too small to "
                f"resolve against robot.width {w:g} cm"
            )
    pts = [d.position for d in s.doors]
    for i, p in enumerate(pts, start=1):
        for j in range(i, len(pts)):
            if dist(p, pts[j]) < MIN_SEPARATION:
                raise ScenarioError(
                    f"doors coincide: doors[{i}].position and doors[{j + 1}].position are less "
                    f"than {MIN_SEPARATION:g} cm apart"
                )
        for other, key in ((s.start, "start"), (s.fallback_entrance, "fallback.entrance")):
            if dist(p, other) < MIN_SEPARATION:
                raise ScenarioError(
                    f"doors coincide: doors[{i}].position is less than {MIN_SEPARATION:g} cm "
                    f"from {key}"
                )
    for i, d in enumerate(s.doors, start=1):
        if d.route_length < dist(d.position, s.destination) - ROUTE_SLACK:
            raise ScenarioError(
                f"D unreachable: doors[{i}].route_length {d.route_length:g} cm is shorter than "
                f"the straight line {dist(d.position, s.destination):.6g} cm to destination"
            )
    if s.fallback_length < dist(s.fallback_entrance, s.destination) - ROUTE_SLACK:
        raise ScenarioError(
            f"D unreachable: fallback.length {s.fallback_length:g} cm is shorter than the "
            f"straight line {dist(s.fallback_entrance, s.destination):.6g} cm to destination"
        )
    fb = s.fallback_time(s.start)
    for i in range(s.k):
        # the normalisation's test at the root (spec §3), so the root belief is undecided
        t = s.door_time(i, s.start) + s.observation_time
        if not t < fb - TIME_TOL:
            raise ScenarioError(
                f"door no shorter than the fallback: doors[{i + 1}] takes {t:.12g} s with one "
                f"observation from start, the fallback {fb:.12g} s (a door must be shorter by "
                f"more than {TIME_TOL:g} s)"
            )
    check_memory(s)


def _hull_box(s: DoorsScenario) -> tuple[int, int, int, int]:
    return lattice_box([s.start, *(d.position for d in s.doors)], s.grid_spacing)


@dataclass(frozen=True, slots=True)
class MemoryEstimate:
    """Upper bounds on the planner's tables (spec §2 "fit the memory limit").

    Attributes:
        lattice_cells: cells of the lattice bounding box examined.
        points: observation points (lattice points in the hull plus door points).
        layout_elements: ``points · 2^K · points``: per (point, undecided-door
            mask) successor layouts, one element per successor.
        outcomes: joint outcomes of observing once at every observation point
            with every door undecided, ``Σ_z Π_k (2 + n_k(z))``: the initial FSS
            computation from the start is bounded by it, and so is the largest
            single observation the kernels enumerate (errors only shrink below).
        total: bytes of all of these together.
    """

    lattice_cells: float
    points: int
    layout_elements: float
    outcomes: float
    total: float


def estimate_memory(s: DoorsScenario) -> MemoryEstimate:
    """Bounds on the planner's tables, computed before the planner allocates them.

    Raises:
        ScenarioError: the lattice bounding box or the point count is too large,
            or the lattice is empty.
        ResourceLimitError: the tables exceed :func:`pacs.core.resources.memory_limit`.
    """
    i0, i1, j0, j1 = _hull_box(s)
    cells = float(i1 - i0 + 1) * float(j1 - j0 + 1)
    if cells > MAX_LATTICE_CELLS:
        raise ScenarioError(
            f"planner.grid_spacing {s.grid_spacing:g} gives a lattice of {cells:.3g} cells "
            f"around the doors (at most {MAX_LATTICE_CELLS}); use a larger spacing"
        )
    from_lattice = _lattice_points(s)  # the bounding box is bounded above
    n_lattice = len(from_lattice)
    if n_lattice == 0:
        raise ScenarioError(
            f"empty lattice: planner.grid_spacing {s.grid_spacing:g} leaves no observation "
            f"point other than the door points in the hull of start and the doors"
        )
    n = n_lattice + s.k
    if n > MAX_POINTS:
        raise ScenarioError(
            f"planner.grid_spacing {s.grid_spacing:g} gives {n} observation points "
            f"(at most {MAX_POINTS}); use a larger spacing"
        )
    allp = np.array([*from_lattice, *(d.position for d in s.doors)], dtype=np.float64)
    log_outcomes = np.zeros(len(allp))
    for d in s.doors:
        d2 = np.sum(np.square(allp - np.asarray(d.position)), axis=1)
        e = s.error_coefficient * d2
        bins = np.where(e > 0.0, np.maximum(1.0, np.ceil(2.0 * e / s.granularity - 1e-9)), 0.0)
        log_outcomes += np.log(2.0 + bins)
    with np.errstate(over="ignore"):
        outcomes = float(np.sum(np.exp(log_outcomes)))
    layouts = float(n) * float(2**s.k)
    layout = layouts * float(n)
    total = (
        cells * LATTICE_CELL_BYTES
        + layout * LAYOUT_BYTES
        + layouts * LAYOUT_HEADER_BYTES
        + outcomes * OUTCOME_BYTES
    )
    return MemoryEstimate(cells, n, layout, outcomes, total)


def check_memory(s: DoorsScenario) -> MemoryEstimate:
    """Refuse a scenario whose planner tables may exceed the memory limit.

    Raises:
        ResourceLimitError: naming the keys that drive the size and the limit.
    """
    est = estimate_memory(s)
    limit = memory_limit()
    if not est.total <= limit:
        key = (
            f"planner.granularity {s.granularity:g} with sensor.error_coefficient "
            f"{s.error_coefficient:g}"
            if est.outcomes * OUTCOME_BYTES > est.layout_elements * LAYOUT_BYTES
            else f"planner.grid_spacing {s.grid_spacing:g} with {s.k} doors"
        )
        raise ResourceLimitError(
            f"{key} needs planner tables of about {format_bytes(est.total)}, more than the "
            f"memory limit {format_bytes(limit)} (raise it with --memory-limit or "
            f"PACS_MEMORY_LIMIT)"
        )
    return est


def _lattice_points(s: DoorsScenario) -> NDArray[np.float64]:
    """Lattice points of spec §4 that are not door points (call after bounding the box)."""
    pts, door = observation_points(s.start, [d.position for d in s.doors], s.grid_spacing)
    return np.asarray(pts[door < 0])


__all__ = [
    "Door",
    "DoorsScenario",
    "MemoryEstimate",
    "ResourceLimitError",
    "ScenarioError",
    "check_memory",
    "estimate_memory",
    "scenario_from_dict",
    "validate",
]
