"""The planning configuration: how the computer that plans is set up, apart from the world.

A scenario describes a world (geometry, robot, sensor, prior) and may carry
defaults for planning in its ``[planner]`` table; the runner (the CLI, an
experiment, a test) builds one :class:`PlanningConfig` from those defaults and
its own options, once, and passes it down: to the domain, which builds its
planners with it, and to the timeline, which builds its planning clock from
``clock`` and ``node_time``. Nothing writes it back into a scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import Any

from pacs.core.resources import ScenarioError

__all__ = [
    "DEFAULT_NODE_TIME",
    "MAX_NODE_TIME",
    "MAX_WORKERS",
    "Clock",
    "PlanningConfig",
]

#: ``τ`` (s/node) when nothing sets it: the paper's computer (model §9).
DEFAULT_NODE_TIME = 5e-4
#: The largest ``τ`` (s/node) a configuration accepts.
MAX_NODE_TIME = 1e3
#: The most worker threads a planner may search with.
MAX_WORKERS = 64


class Clock(StrEnum):
    """How planning time is charged (model §9)."""

    #: ``τ`` seconds per node searched: deterministic, machine-independent.
    MODELLED = "modelled"
    #: The wall time the search took on this computer.
    MEASURED = "measured"


@dataclass(frozen=True, slots=True)
class PlanningConfig:
    """The computer that plans and how its planner searches.

    Attributes:
        clock: how planning time is charged.
        node_time: ``τ`` (s/node): the modelled clock's time per node, and the
            measured clock's first estimate before it has measured any.
        workers: threads a planner searches with (a domain whose planner has
            none ignores it; only the speed changes).
        share_searches: reuse one-step searches of equal (point, belief) nodes
            (only the nodes counted change).
        prune_by_bound: skip the options an admissible bound proves cannot be
            chosen (model §5, doors spec §12; only the nodes searched change).

    Raises:
        ScenarioError: a value out of range (``node_time`` not finite or outside
            ``[0, MAX_NODE_TIME]``, ``workers`` not an integer in ``[1, MAX_WORKERS]``).
    """

    clock: Clock = Clock.MODELLED
    node_time: float = DEFAULT_NODE_TIME
    workers: int = 1
    share_searches: bool = False
    prune_by_bound: bool = False

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "clock", Clock(self.clock))
        except ValueError:
            names = ", ".join(c.value for c in Clock)
            raise ScenarioError(f"unknown clock {self.clock!r:.40} (choose from {names})") from None
        tau = self.node_time
        if isinstance(tau, bool) or not isinstance(tau, int | float) or not math.isfinite(tau):
            raise ScenarioError(f"node_time must be finite, got {tau!r:.40}")
        if tau < 0.0:
            raise ScenarioError(f"node_time must be non-negative, got {tau:g}")
        if tau > MAX_NODE_TIME:
            raise ScenarioError(f"node_time must be in [0, {MAX_NODE_TIME:g}] s/node, got {tau:g}")
        object.__setattr__(self, "node_time", float(tau))
        w = self.workers
        if isinstance(w, bool) or not isinstance(w, int) or not 1 <= w <= MAX_WORKERS:
            raise ScenarioError(
                f"planner.workers must be an integer 1 to {MAX_WORKERS}, got {w!r:.40}"
            )
        for name in ("share_searches", "prune_by_bound"):
            if not isinstance(getattr(self, name), bool):
                v = getattr(self, name)
                raise ScenarioError(f"{name} must be true or false, got {v!r:.40}")

    def with_options(self, **options: Any) -> PlanningConfig:
        """This configuration with the options that are not ``None`` set (validated)."""
        return replace(self, **{k: v for k, v in options.items() if v is not None})
