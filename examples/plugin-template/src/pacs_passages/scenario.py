"""A scenario of the two-passages world, and its TOML form.

A file of this domain reads::

    domain = "passages"
    name = "two-passages"
    p_open = 0.5         # prior probability that each passage is open
    false_reading = 0.2  # probability of a false reading from sensor_range or farther
    sensor_range = 400.0 # cm
    speed = 25.0         # cm/s
    node_time = 0.25     # s of planning per search node
    accel = 50.0         # optional: cm/s², braking alike (absent: inf, the paper's robot)
    turn_rate = 1.0      # optional: rad/s
    turn_accel = 2.0     # optional: rad/s²
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from importlib.resources import files
from typing import Any

from pacs import Dynamics, Point, ScenarioError

from pacs_passages.world import NEAR, PASSAGES

#: The value of a scenario file's ``domain`` key.
DOMAIN = "passages"
#: The keys of the robot's limits, optional (absent: ``inf``).
LIMITS = ("accel", "turn_rate", "turn_accel")


@dataclass(frozen=True, slots=True)
class PassagesScenario:
    """The parameters of a two-passages world.

    Attributes:
        name: the scenario's name.
        p_open: prior probability that each passage is open, in ``(0, 1)``.
        false_reading: probability that a reading of a passage is false when the
            passage is ``sensor_range`` or farther away, in ``[0, 0.5)``; nearer it
            falls linearly, and within :data:`~pacs_passages.world.NEAR` of the passage it is 0.
        sensor_range: the distance (cm) from which readings are least reliable, > 0.
        speed: the robot's speed (cm/s), > 0.
        node_time: modelled planning time per search node (s/node), in ``[0, 1]``.
        accel: the robot's acceleration and braking (cm/s², ``inf``: at once).
        turn_rate: its turn rate (rad/s, ``inf``: turns in no time).
        turn_accel: its angular acceleration (rad/s², ``inf``).
    """

    name: str = "two-passages"
    p_open: float = 0.5
    false_reading: float = 0.2
    sensor_range: float = 400.0
    speed: float = 25.0
    node_time: float = 0.25
    accel: float = math.inf
    turn_rate: float = math.inf
    turn_accel: float = math.inf

    def __post_init__(self) -> None:
        """Refuse a world no robot could be in (one line naming the value).

        Raises:
            ScenarioError: a value outside its range.
        """
        checks = (
            ("p_open", 0.0 < self.p_open < 1.0, "in (0, 1)"),
            ("false_reading", 0.0 <= self.false_reading < 0.5, "in [0, 0.5)"),
            ("sensor_range", self.sensor_range > 0.0, "> 0 cm"),
            ("speed", self.speed > 0.0, "> 0 cm/s"),
            ("node_time", 0.0 <= self.node_time <= 1.0, "in [0, 1] s/node"),
        )
        for key, ok, wanted in checks:
            value = getattr(self, key)
            if not (math.isfinite(value) and ok):
                raise ScenarioError(f"{key} must be {wanted}, got {value!r}")
        for key in LIMITS:  # the robot that drives (pacs run --robot dynamic): inf allowed
            if not getattr(self, key) > 0.0:
                raise ScenarioError(f"{key} must be > 0 or inf, got {getattr(self, key)!r}")

    @property
    def dynamics(self) -> Dynamics:
        """The robot's acceleration and turn limits (all ``inf``: the paper's robot)."""
        return Dynamics(self.accel, self.turn_rate, self.turn_accel)

    def false_reading_at(self, at: Point) -> tuple[float, ...]:
        """The probability that a reading from ``at`` is false, for each passage."""
        out = []
        for _, centre in PASSAGES:
            d = math.dist(at, centre)
            out.append(0.0 if d <= NEAR else self.false_reading * min(1.0, d / self.sensor_range))
        return tuple(out)


#: The TOML keys of a scenario, in the order they are written.
KEYS = tuple(f.name for f in fields(PassagesScenario))


def from_dict(data: dict[str, Any], name: str) -> PassagesScenario:
    """A scenario from its parsed TOML (without the ``domain`` key).

    Args:
        data: the file's table.
        name: the scenario's name when the file gives none (the file's stem).

    Raises:
        ScenarioError: an unknown key, a value of the wrong type or out of range.
    """
    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise ScenarioError(f"unknown key {unknown[0]!r} (known: {', '.join(KEYS)})")
    values: dict[str, Any] = {"name": str(data.get("name", name))}
    for key in KEYS[1:]:
        if key in data:
            v = data[key]
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ScenarioError(f"{key} must be a number, got {v!r}")
            values[key] = float(v)
    return PassagesScenario(**values)


def to_toml(s: PassagesScenario) -> str:
    """The scenario as TOML that :func:`from_dict` reads back equal (with its ``domain``)."""
    lines = [f'domain = "{DOMAIN}"', f"name = {_quoted(s.name)}"]
    lines += [
        f"{key} = {getattr(s, key)!r}"
        for key in KEYS[1:]
        if key not in LIMITS or getattr(s, key) != math.inf  # a limit only when it is one
    ]
    return "\n".join(lines) + "\n"


def _quoted(text: str) -> str:
    """A TOML basic string."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def builtin(name: str) -> str:
    """The TOML text of the built-in scenario ``name`` (a file shipped in the package)."""
    return files("pacs_passages").joinpath("scenarios", f"{name}.toml").read_text("utf-8")
