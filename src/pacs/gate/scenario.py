"""The gate world: scenario values, route times and TOML loading (model §2).

A :class:`Scenario` is an immutable value. Scenarios are read from TOML files
whose sections and keys are named as in model §2::

    [world]      start, gate, destination, detour_entrance, detour_length
    [robot]      width, max_speed, min_turning_radius,
                 accel, turn_rate, turn_accel (optional, inf: the paper's robot)
    [sensor]     observation_time, error_coefficient
    [gate_width] prior_range, p0
    [planner]    grid_spacing, granularity, reobserve_ratio, node_time,
                 improvement, share_searches, prune_by_bound (optional, false)

Every problem with a file raises :class:`ScenarioError` with one line that
names the problem. Every number has a bounded range (:data:`RANGES`) so that
no formula of the planner, the sensing model or the consistency criterion can
overflow or lose all precision, and validation estimates the memory of the
planner's tables before anything is allocated (:func:`estimate_memory`),
refusing a scenario that would need more than :func:`memory_limit`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from pacs.core.config import DEFAULT_NODE_TIME, MAX_NODE_TIME, PlanningConfig
from pacs.core.estimators import ESTIMATOR_NAMES as IMPROVEMENTS
from pacs.core.geometry import Point, cross, dist
from pacs.core.legs import LegTime
from pacs.core.motion import DYNAMICS_KEYS, Dynamics, limit_value, limits_table
from pacs.core.registry import ScenarioCodec
from pacs.core.resources import (
    MAX_NAME,
    MEMORY_LIMIT_ENV,
    ResourceLimitError,
    ScenarioError,
    finite_number,
    format_bytes,
    memory_limit,
    packaged_texts,
)
from pacs.core.tomlout import toml_value
from pacs.gate.memory import (
    EDGE_BYTES,
    LATTICE_CELL_BYTES,
    LAYOUT_BYTES,
    NODE_BYTES,
    MemoryEstimate,
    lattice_cells,
    table_sizes,
)

#: Largest observation-point lattice accepted (the planner's work grows with its square).
MAX_POINTS = 20_000
#: Largest lattice bounding box (cells) examined to find the observation points.
MAX_LATTICE_CELLS = 2_000_000
#: Smallest non-zero sensing error (cm), relative to ``max(1, w_r, R)``, that the
#: posterior intervals can resolve; a smaller one is refused (0 means a perfect sensor).
ERROR_RESOLUTION = 1e-9
#: Largest sensing error accepted, as a multiple of the prior range ``R``.
MAX_ERROR_RATIO = 1e6


#: Accepted range of every number: ``(low, high, low is exclusive, unit)``.
#: Points: each coordinate in ``[-high, high]``.
RANGES: dict[tuple[str, str], tuple[float, float, bool, str]] = {
    ("world", "start"): (-1e6, 1e6, False, "cm"),
    ("world", "gate"): (-1e6, 1e6, False, "cm"),
    ("world", "destination"): (-1e6, 1e6, False, "cm"),
    ("world", "detour_entrance"): (-1e6, 1e6, False, "cm"),
    ("world", "detour_length"): (0.0, 1e7, False, "cm"),
    ("robot", "width"): (1e-3, 1e6, False, "cm"),
    ("robot", "max_speed"): (1e-6, 1e6, False, "cm/s"),
    ("robot", "min_turning_radius"): (0.0, 1e6, False, "cm"),
    ("sensor", "observation_time"): (0.0, 1e6, False, "s"),
    ("sensor", "error_coefficient"): (0.0, 1e3, False, "1/cm"),
    ("gate_width", "prior_range"): (1e-6, 1e6, False, "cm"),
    ("gate_width", "p0"): (0.0, 1.0, True, ""),
    ("planner", "grid_spacing"): (1e-6, 1e6, False, "cm"),
    ("planner", "granularity"): (1e-6, 1e6, False, "cm"),
    ("planner", "reobserve_ratio"): (1e-300, 1e3, False, ""),
    ("planner", "node_time"): (0.0, MAX_NODE_TIME, False, "s/node"),
}


@dataclass(frozen=True, slots=True)
class Robot:
    """Robot parameters.

    Attributes:
        width: robot width ``w_r`` (cm); the gate is passable iff wider.
        max_speed: maximum speed ``v`` (cm/s).
        min_turning_radius: ``r_min`` (cm), used only by the consistency criterion.
        accel: linear acceleration and braking ``a`` (cm/s², ``inf``: the paper's).
        turn_rate: angular speed ``ω`` (rad/s, ``inf``: turns in no time).
        turn_accel: angular acceleration ``α`` (rad/s², ``inf``).
    """

    width: float = 60.0
    max_speed: float = 5.0
    min_turning_radius: float = 100.0
    accel: float = math.inf
    turn_rate: float = math.inf
    turn_accel: float = math.inf

    @property
    def dynamics(self) -> Dynamics:
        """The limits of its motion (model §6.3); the paper's robot has none."""
        return Dynamics(self.accel, self.turn_rate, self.turn_accel)

    @property
    def leg(self) -> LegTime:
        """What a leg of the plans costs (model §6.4): ``d/v``, or ``T(d)`` when it drives."""
        return LegTime.of(self.max_speed, self.dynamics)


@dataclass(frozen=True, slots=True)
class Sensor:
    """Stereo sensor.

    Attributes:
        observation_time: ``t_obs`` (s) of one observation.
        error_coefficient: ``k`` (1/cm); error half-width ``e(y) = k·|yG|²`` (cm).
    """

    observation_time: float = 4.0
    error_coefficient: float = 1e-4


@dataclass(frozen=True, slots=True)
class GateWidth:
    """Prior on the gate width.

    Attributes:
        prior_range: width ``R`` (cm) of the uniform prior.
        p0: initial probability that the gate is passable.
    """

    prior_range: float = 40.0
    p0: float = 0.4


@dataclass(frozen=True, slots=True)
class PlannerConfig:
    """Planner parameters.

    Attributes:
        grid_spacing: observation-point lattice spacing ``h`` (cm).
        granularity: discretisation step ``δ`` (cm) of predicted measurements.
        reobserve_ratio: ``γ``; a new observation needs ``e(z) ≤ γ·e(x)``.
        node_time: ``τ`` (s) of modelled planning time per searched node.
        improvement: name of the plan-improvement estimator (model §5).
        share_searches: reuse one-step searches between candidates.
        prune_by_bound: one-step searches skip the options an admissible bound
            proves useless (model §5; changes nothing but the nodes searched).
    """

    grid_spacing: float = 25.0
    granularity: float = 5.0
    reobserve_ratio: float = 0.5
    node_time: float = DEFAULT_NODE_TIME
    improvement: str = "learned"
    share_searches: bool = False
    prune_by_bound: bool = False


@dataclass(frozen=True, slots=True)
class Scenario:
    """A complete gate-world problem (model §2). Units: cm, s."""

    name: str
    start: Point
    gate: Point
    destination: Point
    detour_entrance: Point
    detour_length: float
    robot: Robot = Robot()
    sensor: Sensor = Sensor()
    gate_width: GateWidth = GateWidth()
    planner: PlannerConfig = PlannerConfig()

    # -- route times -------------------------------------------------------
    def gate_time(self, p: Point) -> float:
        """``gate(p) = (|pG| + |GD|)/v`` (s); ``T(|pG|) + T(|GD|)`` for a robot that drives."""
        return self.robot.leg.route(dist(p, self.gate), dist(self.gate, self.destination))

    def detour_time(self, p: Point) -> float:
        """``detour(p) = (|pE| + L)/v`` (s); ``T(|pE|) + T(L)`` for a robot that drives."""
        return self.robot.leg.route(dist(p, self.detour_entrance), self.detour_length)

    def error(self, p: Point) -> float:
        """Error half-width ``e(p) = k·|pG|²`` (cm) of an observation at ``p``."""
        d = dist(p, self.gate)
        return self.sensor.error_coefficient * d * d

    def prior(self) -> tuple[float, float]:
        """Prior interval ``[a0, b0] = [w_r − (1−p0)R, w_r + p0 R]`` (cm)."""
        r = self.gate_width.prior_range
        w = self.robot.width
        p0 = self.gate_width.p0
        return (w - (1.0 - p0) * r, w + p0 * r)

    def planning_defaults(self) -> PlanningConfig:
        """The planning defaults this file carries (``[planner]`` ``node_time``, ...)."""
        p = self.planner
        return PlanningConfig(
            node_time=p.node_time, share_searches=p.share_searches, prune_by_bound=p.prune_by_bound
        )

    # -- variants ----------------------------------------------------------
    def with_p0(self, p0: float) -> Scenario:
        """This scenario with ``gate_width.p0`` replaced (validated)."""
        return self.replace(gate_width={"p0": p0})

    def replace(self, **sections: dict[str, Any]) -> Scenario:
        """A copy with some keys replaced, e.g. ``replace(robot={"max_speed": 10})``.

        The result is validated like a loaded file.
        """
        data = scenario_to_dict(self)
        for section, values in sections.items():
            if section not in data or not isinstance(data[section], dict):
                raise ScenarioError(f"unknown section [{section}]")
            data[section].update(values)
        return scenario_from_dict(data, self.name)


# -- schema and validation ----------------------------------------------------

_POINT = "point"
_SCHEMA: dict[str, dict[str, tuple[str, Any]]] = {
    # key: (type, default or ... when required)
    "world": {
        "start": (_POINT, ...),
        "gate": (_POINT, ...),
        "destination": (_POINT, ...),
        "detour_entrance": (_POINT, ...),
        "detour_length": ("float", ...),
    },
    "robot": {
        "width": ("float", ...),
        "max_speed": ("float", ...),
        "min_turning_radius": ("float", ...),
        **{key: ("limit", math.inf) for key in DYNAMICS_KEYS},
    },
    "sensor": {
        "observation_time": ("float", ...),
        "error_coefficient": ("float", ...),
    },
    "gate_width": {
        "prior_range": ("float", ...),
        "p0": ("float", ...),
    },
    "planner": {
        "grid_spacing": ("float", ...),
        "granularity": ("float", ...),
        "reobserve_ratio": ("float", ...),
        "node_time": ("float", ...),
        "improvement": ("str", "learned"),
        "share_searches": ("bool", False),
        "prune_by_bound": ("bool", False),
    },
}


def _coerce(section: str, key: str, kind: str, value: Any) -> Any:
    where = f"[{section}] {key}"
    if kind == _POINT:
        if (
            not isinstance(value, list | tuple)
            or len(value) != 2
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        ):
            raise ScenarioError(f"{where} must be a point [x, y] of two numbers, got {value!r}")
        return (finite_number(where, value[0]), finite_number(where, value[1]))
    if kind == "float":
        return finite_number(where, value)
    if kind == "limit":
        return limit_value(where, value)
    if kind == "bool":
        if not isinstance(value, bool):
            raise ScenarioError(f"{where} must be true or false, got {value!r}")
        return value
    if not isinstance(value, str):
        raise ScenarioError(f"{where} must be a string, got {value!r}")
    if len(value) > 200:
        raise ScenarioError(f"{where} must be at most 200 characters")
    return value


def _check_ranges(s: Scenario) -> None:
    """Every number within :data:`RANGES` (after the sign checks of the old messages)."""
    data = scenario_to_dict(s)
    for (section, key), (lo, hi, open_lo, unit) in RANGES.items():
        value = data[section][key]
        where = f"[{section}] {key}"
        for x in value if isinstance(value, list) else [value]:
            low = -hi if isinstance(value, list) else lo
            if x > hi or x < low or (open_lo and x == low):
                left = "(" if open_lo else "["
                u = f" {unit}" if unit else ""
                raise ScenarioError(f"{where} must be in {left}{low:g}, {hi:g}]{u}, got {x:g}")


def validate(s: Scenario) -> None:
    """Check a scenario built without :func:`scenario_from_dict` (e.g. ``Scenario(...)``).

    The same checks as loading: types, ranges, geometry and the memory estimate.

    Raises:
        ScenarioError: with one line naming the problem.
    """
    scenario_from_dict(scenario_to_dict(s), s.name)


def _check_values(s: Scenario) -> None:
    """Range and geometry checks (model §2). Raises :class:`ScenarioError`."""
    checks = [
        (s.robot.width > 0, "[robot] width must be positive"),
        (s.robot.max_speed > 0, "[robot] max_speed must be positive"),
        (s.robot.min_turning_radius >= 0, "[robot] min_turning_radius must be non-negative"),
        (s.sensor.observation_time >= 0, "[sensor] observation_time must be non-negative"),
        (s.sensor.error_coefficient >= 0, "[sensor] error_coefficient must be non-negative"),
        (s.gate_width.prior_range > 0, "[gate_width] prior_range must be positive"),
        (0 < s.gate_width.p0 < 1, f"[gate_width] p0 must be in (0, 1), got {s.gate_width.p0}"),
        (s.detour_length >= 0, "[world] detour_length must be non-negative"),
        (s.planner.grid_spacing > 0, "[planner] grid_spacing must be positive"),
        (s.planner.granularity > 0, "[planner] granularity must be positive"),
        (s.planner.reobserve_ratio > 0, "[planner] reobserve_ratio must be positive"),
        (s.planner.node_time >= 0, "[planner] node_time must be non-negative"),
    ]
    for ok, message in checks:
        if not ok:
            raise ScenarioError(message)
    _check_ranges(s)
    if s.planner.improvement not in IMPROVEMENTS:
        names = ", ".join(sorted(IMPROVEMENTS))
        raise ScenarioError(
            f"[planner] improvement must be one of {names}, got {s.planner.improvement!r}"
        )
    a0, b0 = s.prior()
    w = s.robot.width
    if a0 < 0:
        raise ScenarioError(
            f"[gate_width] prior_range {s.gate_width.prior_range:g} with p0 {s.gate_width.p0:g} "
            f"gives a prior [{a0:g}, {b0:g}] cm with negative widths; need (1 - p0)·R ≤ w_r"
        )
    if not (a0 < w < b0 and abs((b0 - w) / (b0 - a0) - s.gate_width.p0) <= 1e-6):
        raise ScenarioError(
            f"[gate_width] prior_range {s.gate_width.prior_range:g} and p0 "
            f"{s.gate_width.p0:g} are too small to resolve against the robot width {w:g} cm"
        )
    area2 = abs(float(cross(s.start, s.gate, s.detour_entrance)))
    scale = max(dist(s.start, s.gate), dist(s.gate, s.detour_entrance), 1.0)
    if area2 <= 1e-9 * scale:
        raise ScenarioError("degenerate geometry: start, gate and detour_entrance are collinear")
    if not s.gate_time(s.start) < s.detour_time(s.start):
        raise ScenarioError(
            f"the gate route ({s.gate_time(s.start):.3f} s) must be shorter than the detour "
            f"({s.detour_time(s.start):.3f} s) from the start"
        )
    spacing = s.planner.grid_spacing
    points = area2 / 2.0 / (spacing * spacing)
    if points > MAX_POINTS:
        raise ScenarioError(
            f"[planner] grid_spacing {spacing:g} gives about {points:.0f} observation points "
            f"(at most {MAX_POINTS}); use a larger spacing"
        )
    check_memory(s)


# -- bounded work: the planner's tables before they exist ------------------------


def estimate_memory(s: Scenario) -> MemoryEstimate:
    """Upper bounds on the planner's tables, computed without building them.

    Raises:
        ScenarioError: the lattice bounding box alone exceeds :data:`MAX_LATTICE_CELLS`.
    """
    cells = lattice_cells(s.start, s.gate, s.detour_entrance, s.planner.grid_spacing)
    if cells > MAX_LATTICE_CELLS:
        raise ScenarioError(
            f"[planner] grid_spacing {s.planner.grid_spacing:g} gives a lattice of {cells:.3g} "
            f"cells around the triangle (at most {MAX_LATTICE_CELLS}); use a larger spacing"
        )
    n, edges, layouts, tree, min_error, max_error = table_sizes(
        s.start,
        s.gate,
        s.detour_entrance,
        s.sensor.error_coefficient,
        s.planner.grid_spacing,
        s.planner.granularity,
        s.planner.reobserve_ratio,
    )
    total = (
        cells * LATTICE_CELL_BYTES + edges * EDGE_BYTES + layouts * LAYOUT_BYTES + tree * NODE_BYTES
    )
    return MemoryEstimate(cells, n, edges, layouts, tree, min_error, max_error, total)


def check_memory(s: Scenario) -> MemoryEstimate:
    """Refuse a scenario whose planner tables may exceed :func:`memory_limit`.

    Raises:
        ResourceLimitError: naming the keys that drive the size and the limit.
        ScenarioError: a sensing error too small to resolve.
    """
    est = estimate_memory(s)
    resolution = ERROR_RESOLUTION * max(1.0, s.robot.width, s.gate_width.prior_range)
    if est.min_error < resolution:
        raise ScenarioError(
            f"[sensor] error_coefficient {s.sensor.error_coefficient:g} gives an error of "
            f"{est.min_error:.3g} cm at an observation point, too small to resolve "
            f"(at least {resolution:.3g} cm, or error_coefficient = 0 for a perfect sensor)"
        )
    # Bin edges near w_r are computed from w_r − e: keep their rounding far below R.
    largest = MAX_ERROR_RATIO * s.gate_width.prior_range
    if est.max_error > largest:
        raise ScenarioError(
            f"[sensor] error_coefficient {s.sensor.error_coefficient:g} gives errors up to "
            f"{est.max_error:.3g} cm, too large against [gate_width] prior_range "
            f"{s.gate_width.prior_range:g} cm (at most {largest:.3g} cm)"
        )
    limit = memory_limit()
    if not est.total <= limit:
        if not est.edge_elements * EDGE_BYTES + est.tree_nodes * NODE_BYTES <= limit / 2:
            key = (
                f"[planner] granularity {s.planner.granularity:g} with [sensor] "
                f"error_coefficient {s.sensor.error_coefficient:g}"
            )
        else:
            key = (
                f"[planner] grid_spacing {s.planner.grid_spacing:g} (with granularity "
                f"{s.planner.granularity:g}, reobserve_ratio {s.planner.reobserve_ratio:g})"
            )
        raise ResourceLimitError(
            f"{key} needs planner tables of about {format_bytes(est.total)}, more than the "
            f"memory limit {format_bytes(limit)} (raise it with --memory-limit or "
            f"{MEMORY_LIMIT_ENV})"
        )
    return est


def scenario_from_dict(data: dict[str, Any], name: str = "custom") -> Scenario:
    """Build and validate a scenario from parsed TOML ``data``."""
    for section in data:
        if section not in _SCHEMA:
            if section == "name":
                continue
            if section == "domain":  # the registry's key (pacs.domains): this is the gate world
                if data[section] != "gate":
                    raise ScenarioError(f"domain {data[section]!r} is not the gate world")
                continue
            if not isinstance(data[section], dict):  # a value at the top, not a table
                raise ScenarioError(f"unknown key {section!r}")
            raise ScenarioError(f"unknown section [{section}]")
    values: dict[str, dict[str, Any]] = {}
    for section, keys in _SCHEMA.items():
        given = data.get(section, {})
        if not isinstance(given, dict):
            raise ScenarioError(f"[{section}] must be a table")
        for key in given:
            if key not in keys:
                raise ScenarioError(f"unknown key {key!r} in [{section}]")
        values[section] = {}
        for key, (kind, default) in keys.items():
            if key not in given:
                if default is ...:
                    raise ScenarioError(f"missing value [{section}] {key}")
                values[section][key] = default
            else:
                values[section][key] = _coerce(section, key, kind, given[key])
    if "name" in data:
        given_name = data["name"]
        if (
            not isinstance(given_name, str)
            or not given_name.isprintable()
            or not 0 < len(given_name) <= MAX_NAME
        ):
            raise ScenarioError(f"name must be a string of 1 to {MAX_NAME} printable characters")
    else:  # e.g. a file name: keep messages and titles on one line
        given_name = "".join(c if c.isprintable() else "?" for c in str(name))[:MAX_NAME]
    scenario = Scenario(
        name=given_name,
        **values["world"],
        robot=Robot(**values["robot"]),
        sensor=Sensor(**values["sensor"]),
        gate_width=GateWidth(**values["gate_width"]),
        planner=PlannerConfig(**values["planner"]),
    )
    _check_values(scenario)
    return scenario


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """The scenario as nested plain data (the TOML layout)."""
    return {
        "name": s.name,
        "world": {
            "start": list(s.start),
            "gate": list(s.gate),
            "destination": list(s.destination),
            "detour_entrance": list(s.detour_entrance),
            "detour_length": s.detour_length,
        },
        "robot": {  # the dynamics only when finite: the paper's files read back equal
            **{k: getattr(s.robot, k) for k in ("width", "max_speed", "min_turning_radius")},
            **limits_table(s.robot.dynamics),
        },
        "sensor": dataclasses.asdict(s.sensor),
        "gate_width": dataclasses.asdict(s.gate_width),
        "planner": {
            k: v
            for k, v in dataclasses.asdict(s.planner).items()
            if k != "prune_by_bound" or v  # written when set: older files read back equal
        },
    }


def to_toml(s: Scenario) -> str:
    """The scenario as a TOML document that :func:`scenario_from_dict` reads back equal.

    Without a ``domain`` key: the gate world is the default domain.
    """
    data = scenario_to_dict(s)
    lines = [f"name = {toml_value(data.pop('name'))}"]
    for section, keys in data.items():
        lines.append("")
        lines.append(f"[{section}]")
        lines.extend(f"{key} = {toml_value(value)}" for key, value in keys.items())
    return "\n".join(lines) + "\n"


#: Built-in scenario names → TOML files shipped in ``pacs/scenarios``.
BUILTIN_SCENARIOS: dict[str, str] = {
    "miura-shirai": "miura-shirai.toml",
    "miura-shirai-fine": "miura-shirai-fine.toml",
}


#: How the gate world's scenarios are read and written (the registry's road).
CODEC: ScenarioCodec[Scenario] = ScenarioCodec(
    from_dict=scenario_from_dict,
    to_toml=to_toml,
    builtins=packaged_texts("pacs.scenarios", BUILTIN_SCENARIOS),
    planning=Scenario.planning_defaults,
)
