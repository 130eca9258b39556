"""The example door domain as a plug-in: scenario files and every ``pacs`` command.

``examples/door.py`` is a domain; this module adds what the commands need to
load its scenario files — a scenario value, its TOML form, a built-in scenario
and the options the CLI sets — in one :class:`pacs.DomainSpec`. A package
registers it under the entry-point group ``pacs.domains``, e.g. in its
``pyproject.toml``::

    [project.entry-points."pacs.domains"]
    door = "door_plugin:SPEC"

and then ``pacs scenario list`` lists ``door-demo``, and ``pacs run``, ``pacs
table1``, ``pacs sweep`` and ``pacs live`` take ``--scenario door-demo`` or a
file that starts with ``domain = "door"``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from door import DoorDomain

from pacs import (
    DomainSpec,
    PlanningConfig,
    ScenarioCodec,
    ScenarioError,
    SweptParameter,
    TruthSchema,
)

#: The built-in scenario, as a file of this domain would read.
DEMO = 'domain = "door"\nname = "door-demo"\np_open = 0.5\nnode_time = 0.05\n'


@dataclass(frozen=True, slots=True)
class DoorScenario:
    """A door scenario: the prior that the door is open, and the planning speed.

    Attributes:
        name: the scenario's name.
        p_open: prior probability that the door is open, in ``(0, 1)``.
        node_time: modelled planning time per node (s).
    """

    name: str = "door-demo"
    p_open: float = 0.5
    node_time: float = 0.05

    def __post_init__(self) -> None:
        if not 0.0 < self.p_open < 1.0:
            raise ScenarioError(f"p_open must be in (0, 1), got {self.p_open!r}")
        if not (math.isfinite(self.node_time) and 0.0 <= self.node_time <= 1.0):
            raise ScenarioError(f"node_time must be in [0, 1] s/node, got {self.node_time!r}")


def from_dict(data: dict[str, Any], name: str) -> DoorScenario:
    """A scenario from its parsed TOML (without ``domain``); one-line errors."""
    unknown = set(data) - {"name", "p_open", "node_time"}
    if unknown:
        raise ScenarioError(f"unknown key {sorted(unknown)[0]!r}")
    values = {k: data[k] for k in ("p_open", "node_time") if k in data}
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values.values()):
        raise ScenarioError("p_open and node_time must be numbers")
    return DoorScenario(str(data.get("name", name)), **{k: float(v) for k, v in values.items()})


def to_toml(s: DoorScenario) -> str:
    """The scenario as TOML (without the ``domain`` key: ``pacs`` adds it)."""
    return f'name = "{s.name}"\np_open = {s.p_open!r}\nnode_time = {s.node_time!r}\n'


def make(
    s: DoorScenario, planning: PlanningConfig, estimator: Any = None, model: Any = None
) -> DoorDomain:
    """The domain of a scenario planned with ``planning`` (no estimator or learned model)."""
    return DoorDomain(p_open=s.p_open, planning=planning)


def override(s: DoorScenario, p0: float | None = None, **ignored: Any) -> DoorScenario:
    """The CLI's ``--p0`` on a scenario; its other options about the world do not apply."""
    return s if p0 is None else dataclasses.replace(s, p_open=p0)


SPEC = DomainSpec(
    name="door",
    scenario_type=DoorScenario,
    codec=ScenarioCodec(
        from_dict=from_dict,
        to_toml=to_toml,
        builtins={"door-demo": lambda: DEMO},
        planning=lambda s: PlanningConfig(node_time=s.node_time),
    ),
    make=make,
    truth=TruthSchema(keys=("door_open",)),
    swept=SweptParameter(
        set=lambda s, p0: dataclasses.replace(s, p_open=p0), get=lambda s: s.p_open
    ),
    override=override,
    improvement=lambda s: "none",
)
