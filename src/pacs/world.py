"""The gate world: scenario values, route times and TOML loading (SPEC §2).

A :class:`Scenario` is an immutable value. Scenarios are read from TOML files
whose sections and keys are named as in SPEC §2::

    [world]      start, gate, destination, detour_entrance, detour_length
    [robot]      width, max_speed, min_turning_radius
    [sensor]     observation_time, error_coefficient
    [gate_width] prior_range, p0
    [planner]    grid_spacing, granularity, reobserve_ratio, node_time,
                 improvement, share_searches

Every problem with a file raises :class:`ScenarioError` with one line that
names the problem.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from pacs.geometry import Point, cross, dist

#: Largest observation-point lattice accepted (the planner's work grows with its square).
MAX_POINTS = 20_000


class ScenarioError(ValueError):
    """A scenario file or value is invalid (one-line message)."""


@dataclass(frozen=True, slots=True)
class Robot:
    """Robot parameters.

    Attributes:
        width: robot width ``w_r`` (cm); the gate is passable iff wider.
        max_speed: maximum speed ``v`` (cm/s).
        min_turning_radius: ``r_min`` (cm), used only by the consistency criterion.
    """

    width: float = 60.0
    max_speed: float = 5.0
    min_turning_radius: float = 100.0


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
        improvement: name of the plan-improvement estimator (SPEC §5).
        share_searches: reuse one-step searches between candidates.
    """

    grid_spacing: float = 25.0
    granularity: float = 5.0
    reobserve_ratio: float = 0.5
    node_time: float = 5e-4
    improvement: str = "learned"
    share_searches: bool = False


@dataclass(frozen=True, slots=True)
class Scenario:
    """A complete gate-world problem (SPEC §2). Units: cm, s."""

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
        """``gate(p) = (|pG| + |GD|)/v`` (s)."""
        return (dist(p, self.gate) + dist(self.gate, self.destination)) / self.robot.max_speed

    def detour_time(self, p: Point) -> float:
        """``detour(p) = (|pE| + L)/v`` (s)."""
        return (dist(p, self.detour_entrance) + self.detour_length) / self.robot.max_speed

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
        pt = (float(value[0]), float(value[1]))
        if not all(math.isfinite(v) for v in pt):
            raise ScenarioError(f"{where} must be finite, got {value!r}")
        return pt
    if kind == "float":
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise ScenarioError(f"{where} must be a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ScenarioError(f"{where} must be finite, got {value!r}")
        return float(value)
    if kind == "bool":
        if not isinstance(value, bool):
            raise ScenarioError(f"{where} must be true or false, got {value!r}")
        return value
    if not isinstance(value, str):
        raise ScenarioError(f"{where} must be a string, got {value!r}")
    return value


def _check_values(s: Scenario) -> None:
    """Range and geometry checks (SPEC §2). Raises :class:`ScenarioError`."""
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
    # Avoid a circular import: the registry lives with the estimators.
    from pacs.improvement import ESTIMATORS

    if s.planner.improvement not in ESTIMATORS:
        names = ", ".join(sorted(ESTIMATORS))
        raise ScenarioError(
            f"[planner] improvement must be one of {names}, got {s.planner.improvement!r}"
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


def scenario_from_dict(data: dict[str, Any], name: str = "custom") -> Scenario:
    """Build and validate a scenario from parsed TOML ``data``."""
    for section in data:
        if section not in _SCHEMA:
            if section == "name":
                continue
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
    if "name" in data and not isinstance(data["name"], str):
        raise ScenarioError("name must be a string")
    scenario = Scenario(
        name=str(data.get("name", name)),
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
        "robot": dataclasses.asdict(s.robot),
        "sensor": dataclasses.asdict(s.sensor),
        "gate_width": dataclasses.asdict(s.gate_width),
        "planner": dataclasses.asdict(s.planner),
    }


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, float) and v.is_integer() and abs(v) < 1e15:
        return f"{v:.1f}"
    return repr(v)


def scenario_to_toml(s: Scenario) -> str:
    """The scenario as a TOML document that :func:`load_scenario` reads back."""
    data = scenario_to_dict(s)
    lines = [f"name = {_toml_value(data.pop('name'))}"]
    for section, keys in data.items():
        lines.append("")
        lines.append(f"[{section}]")
        lines.extend(f"{key} = {_toml_value(value)}" for key, value in keys.items())
    return "\n".join(lines) + "\n"


#: Built-in scenario names → TOML files shipped in ``pacs/scenarios``.
BUILTIN_SCENARIOS: dict[str, str] = {
    "miura-shirai": "miura-shirai.toml",
    "miura-shirai-fine": "miura-shirai-fine.toml",
}


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario."""
    if name not in BUILTIN_SCENARIOS:
        names = ", ".join(BUILTIN_SCENARIOS)
        raise ScenarioError(f"unknown built-in scenario {name!r} (choose from {names})")
    return resources.files("pacs.scenarios").joinpath(BUILTIN_SCENARIOS[name]).read_text("utf-8")


def parse_scenario(text: str, name: str = "custom") -> Scenario:
    """Parse and validate TOML ``text``."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"malformed TOML: {exc}") from None
    return scenario_from_dict(data, name)


def load_scenario(name_or_path: str | Path = "miura-shirai") -> Scenario:
    """Load a built-in scenario by name, or a TOML file by path."""
    key = str(name_or_path)
    if key in BUILTIN_SCENARIOS:
        return parse_scenario(builtin_text(key), key)
    path = Path(key)
    if not path.exists():
        names = ", ".join(BUILTIN_SCENARIOS)
        raise ScenarioError(f"no built-in scenario or file named {key!r} (built-ins: {names})")
    try:
        text = path.read_text("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"cannot read {key}: {exc}") from None
    return parse_scenario(text, path.stem)
