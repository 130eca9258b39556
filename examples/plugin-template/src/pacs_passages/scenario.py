"""A scenario of the two-passages world, and its TOML form.

A file of this domain reads::

    domain = "passages"
    name = "two-passages"
    p_open = 0.5         # prior probability that each passage is open
    false_reading = 0.2  # probability of a false reading from sensor_range or farther
    sensor_range = 400.0 # cm
    speed = 25.0         # cm/s
    node_time = 0.25     # s of planning per search node
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from importlib.resources import files
from typing import Any

from pacs import Point, ScenarioError

from pacs_passages.world import NEAR, PASSAGES

#: The value of a scenario file's ``domain`` key.
DOMAIN = "passages"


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
    """

    name: str = "two-passages"
    p_open: float = 0.5
    false_reading: float = 0.2
    sensor_range: float = 400.0
    speed: float = 25.0
    node_time: float = 0.25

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
    lines += [f"{key} = {getattr(s, key)!r}" for key in KEYS[1:]]
    return "\n".join(lines) + "\n"


def _quoted(text: str) -> str:
    """A TOML basic string."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def builtin(name: str) -> str:
    """The TOML text of the built-in scenario ``name`` (a file shipped in the package)."""
    return files("pacs_passages").joinpath("scenarios", f"{name}.toml").read_text("utf-8")
